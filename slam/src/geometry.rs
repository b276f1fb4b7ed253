//! Planar poses, angle wrapping, pose compounding ⊕ / inversion ⊖ with their Jacobians, and the
//! (α, r) line model moved between frames, and finite segments. Entry points: [`Pose2`],
//! [`Line`], [`Segment`], [`wrap_angle`].
//!
//! Compounding follows R. Smith, M. Self, P. Cheeseman, *Estimating uncertain spatial
//! relationships in robotics* (1990): for poses `a` and `b`, `a ⊕ b` is `b` expressed in the frame
//! that `a` is expressed in, and `⊖a` is the pose of that frame seen from `a`.

use nalgebra::{Matrix2, Matrix2x3, Matrix3, Point2, Unit, Vector2};
use std::f64::consts::{PI, TAU};

/// Wraps an angle into (-π, π], in radians. Every angle difference in this crate goes through it.
#[must_use]
pub fn wrap_angle(angle: f64) -> f64 {
    if angle > -PI && angle <= PI {
        return angle;
    }
    let wrapped = (angle + PI).rem_euclid(TAU) - PI;
    if wrapped <= -PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

/// A planar pose (x, y in metres, φ in radians, wrapped to (-π, π]): the pose of a child frame
/// expressed in a parent frame, so `pose_map_robot` maps robot-frame points into the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// x of the child origin in the parent frame, metres.
    pub x: f64,
    /// y of the child origin in the parent frame, metres.
    pub y: f64,
    /// Heading of the child x axis in the parent frame, radians in (-π, π].
    pub phi: f64,
}

impl Pose2 {
    /// The identity pose.
    pub const IDENTITY: Pose2 = Pose2 { x: 0.0, y: 0.0, phi: 0.0 };

    /// A pose from its parts; the heading is wrapped.
    #[must_use]
    pub fn new(x: f64, y: f64, phi: f64) -> Self {
        Pose2 { x, y, phi: wrap_angle(phi) }
    }

    /// The pose as the column (x, y, φ).
    #[must_use]
    pub fn to_vector(self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.x, self.y, self.phi)
    }

    /// True when every component is finite.
    #[must_use]
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.phi.is_finite()
    }

    /// Compounding `self ⊕ other` (Smith, Self & Cheeseman 1990, eq. 3).
    #[must_use]
    pub fn compose(self, other: Pose2) -> Pose2 {
        let (s, c) = self.phi.sin_cos();
        Pose2::new(self.x + c * other.x - s * other.y, self.y + s * other.x + c * other.y, self.phi + other.phi)
    }

    /// Jacobians of `self ⊕ other` with respect to `self` (J₁⊕) and `other` (J₂⊕).
    #[must_use]
    pub fn compose_jacobians(self, other: Pose2) -> (Matrix3<f64>, Matrix3<f64>) {
        let (s, c) = self.phi.sin_cos();
        let j1 = Matrix3::new(
            1.0,
            0.0,
            -s * other.x - c * other.y, //
            0.0,
            1.0,
            c * other.x - s * other.y, //
            0.0,
            0.0,
            1.0,
        );
        let j2 = Matrix3::new(
            c, -s, 0.0, //
            s, c, 0.0, //
            0.0, 0.0, 1.0,
        );
        (j1, j2)
    }

    /// Inversion `⊖self` (Smith, Self & Cheeseman 1990, eq. 4): the parent frame seen from the child.
    #[must_use]
    pub fn inverse(self) -> Pose2 {
        let (s, c) = self.phi.sin_cos();
        Pose2::new(-c * self.x - s * self.y, s * self.x - c * self.y, -self.phi)
    }

    /// Jacobian of `⊖self` with respect to `self`.
    #[must_use]
    pub fn inverse_jacobian(self) -> Matrix3<f64> {
        let (s, c) = self.phi.sin_cos();
        Matrix3::new(
            -c,
            -s,
            s * self.x - c * self.y, //
            s,
            -c,
            c * self.x + s * self.y, //
            0.0,
            0.0,
            -1.0,
        )
    }

    /// The relative pose `⊖self ⊕ other`: `other` seen from `self` (both in one parent frame).
    #[must_use]
    pub fn between(self, other: Pose2) -> Pose2 {
        self.inverse().compose(other)
    }

    /// Maps a point from the child frame into the parent frame.
    #[must_use]
    pub fn transform_point(self, p: Point2<f64>) -> Point2<f64> {
        let (s, c) = self.phi.sin_cos();
        Point2::new(self.x + c * p.x - s * p.y, self.y + s * p.x + c * p.y)
    }

    /// Maps a point from the parent frame into the child frame.
    #[must_use]
    pub fn inverse_transform_point(self, p: Point2<f64>) -> Point2<f64> {
        let (s, c) = self.phi.sin_cos();
        let (dx, dy) = (p.x - self.x, p.y - self.y);
        Point2::new(c * dx + s * dy, -s * dx + c * dy)
    }

    /// The 2×2 rotation by φ.
    #[must_use]
    pub fn rotation(self) -> Matrix2<f64> {
        let (s, c) = self.phi.sin_cos();
        Matrix2::new(c, -s, s, c)
    }
}

impl std::ops::Mul for Pose2 {
    type Output = Pose2;
    /// `a * b` is `a ⊕ b`, so `world_from_robot * robot_from_laser` is `world_from_laser`.
    fn mul(self, rhs: Pose2) -> Pose2 {
        self.compose(rhs)
    }
}

/// An infinite line in Hessian normal form ρ·cos(θ − α) − r = 0 (points at polar (ρ, θ) lie on
/// it), with r ≥ 0 the distance from the frame origin and α ∈ (-π, π] the direction of its normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// Direction of the normal from the origin to the line, radians in (-π, π].
    pub alpha: f64,
    /// Distance of the line from the origin, metres, ≥ 0.
    pub r: f64,
}

/// Jacobians of a line moved between frames: with respect to the pose (2×3) and to the line (2×2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineTransformJacobians {
    /// ∂(α', r') / ∂(x, y, φ).
    pub wrt_pose: Matrix2x3<f64>,
    /// ∂(α', r') / ∂(α, r).
    pub wrt_line: Matrix2<f64>,
}

impl Line {
    /// A line from (α, r), normalised so that r ≥ 0 and α ∈ (-π, π].
    #[must_use]
    pub fn new(alpha: f64, r: f64) -> Self {
        if r < 0.0 {
            Line { alpha: wrap_angle(alpha + PI), r: -r }
        } else {
            Line { alpha: wrap_angle(alpha), r }
        }
    }

    /// The line through two distinct points; `None` when they coincide.
    #[must_use]
    pub fn through(a: Point2<f64>, b: Point2<f64>) -> Option<Self> {
        let d = b - a;
        let len = d.norm();
        if len < 1e-12 || !len.is_finite() {
            return None;
        }
        let normal = Vector2::new(-d.y, d.x) / len;
        Some(Line::new(normal.y.atan2(normal.x), normal.dot(&a.coords)))
    }

    /// Unit normal (cos α, sin α).
    #[must_use]
    pub fn normal(self) -> Vector2<f64> {
        Vector2::new(self.alpha.cos(), self.alpha.sin())
    }

    /// Unit direction along the line (−sin α, cos α).
    #[must_use]
    pub fn direction(self) -> Vector2<f64> {
        Vector2::new(-self.alpha.sin(), self.alpha.cos())
    }

    /// Signed distance of a point from the line (positive on the far side from the origin).
    #[must_use]
    pub fn signed_distance(self, p: Point2<f64>) -> f64 {
        self.normal().dot(&p.coords) - self.r
    }

    /// The foot of the perpendicular from `p` onto the line.
    #[must_use]
    pub fn project(self, p: Point2<f64>) -> Point2<f64> {
        p - self.normal() * self.signed_distance(p)
    }

    /// Position of the projection of `p` along [`Line::direction`], measured from the foot of the
    /// normal.
    #[must_use]
    pub fn abscissa(self, p: Point2<f64>) -> f64 {
        self.direction().dot(&p.coords)
    }

    /// The point at abscissa `s` on the line.
    #[must_use]
    pub fn point_at(self, s: f64) -> Point2<f64> {
        Point2::from(self.normal() * self.r + self.direction() * s)
    }

    /// This line (given in a child frame) expressed in the parent frame of `pose_parent_child`,
    /// with Jacobians. Keeps r ≥ 0 by flipping the normal when needed (the Jacobians follow).
    #[must_use]
    pub fn to_parent(self, pose_parent_child: Pose2) -> (Line, LineTransformJacobians) {
        let p = pose_parent_child;
        let alpha = self.alpha + p.phi;
        let (s, c) = alpha.sin_cos();
        let r = self.r + p.x * c + p.y * s;
        let dr_dalpha = -p.x * s + p.y * c;
        let mut wrt_pose = Matrix2x3::new(0.0, 0.0, 1.0, c, s, dr_dalpha);
        let mut wrt_line = Matrix2::new(1.0, 0.0, dr_dalpha, 1.0);
        if r < 0.0 {
            wrt_pose.row_mut(1).neg_mut();
            wrt_line.row_mut(1).neg_mut();
        }
        (Line::new(alpha, r), LineTransformJacobians { wrt_pose, wrt_line })
    }

    /// This line (given in the parent frame) expressed in the child frame of `pose_parent_child`:
    /// the observation model of a map line seen from the robot, with Jacobians.
    #[must_use]
    pub fn to_child(self, pose_parent_child: Pose2) -> (Line, LineTransformJacobians) {
        let p = pose_parent_child;
        let (s, c) = self.alpha.sin_cos();
        let alpha = self.alpha - p.phi;
        let r = self.r - (p.x * c + p.y * s);
        let dr_dalpha = p.x * s - p.y * c;
        let mut wrt_pose = Matrix2x3::new(0.0, 0.0, -1.0, -c, -s, 0.0);
        let mut wrt_line = Matrix2::new(1.0, 0.0, dr_dalpha, 1.0);
        if r < 0.0 {
            wrt_pose.row_mut(1).neg_mut();
            wrt_line.row_mut(1).neg_mut();
        }
        (Line::new(alpha, r), LineTransformJacobians { wrt_pose, wrt_line })
    }

    /// Where this line crosses `other`, with the sine of the angle from this line's normal to
    /// `other`'s (its sign says which way `other` turns); `None` for parallel lines.
    #[must_use]
    pub fn intersection(self, other: Line) -> Option<(Point2<f64>, f64)> {
        let (na, nb) = (self.normal(), other.normal());
        let det = na.x * nb.y - na.y * nb.x;
        if det == 0.0 {
            return None;
        }
        let x = (self.r * nb.y - other.r * na.y) / det;
        let y = (na.x * other.r - nb.x * self.r) / det;
        Some((Point2::new(x, y), det))
    }

    /// The difference `self − other` as (wrapped Δα, Δr), for innovations.
    #[must_use]
    pub fn difference(self, other: Line) -> Vector2<f64> {
        Vector2::new(wrap_angle(self.alpha - other.alpha), self.r - other.r)
    }
}

/// A finite segment between two endpoints. Indexing (`segment[0]`, `segment[1]`) and iteration
/// give the endpoints in order, as for a `[Point2<f64>; 2]`; a map segment's endpoints are
/// ordered by abscissa along its line's [`Line::direction`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Segment {
    /// First endpoint.
    pub start: Point2<f64>,
    /// Second endpoint.
    pub end: Point2<f64>,
}

impl Segment {
    /// The segment from `start` to `end`.
    #[must_use]
    pub const fn new(start: Point2<f64>, end: Point2<f64>) -> Self {
        Segment { start, end }
    }

    /// The two endpoints, in order.
    #[must_use]
    pub const fn points(self) -> [Point2<f64>; 2] {
        [self.start, self.end]
    }

    /// Length, metres.
    #[must_use]
    pub fn length(self) -> f64 {
        (self.end - self.start).norm()
    }

    /// Unit vector from `start` to `end`; `None` for a zero-length (or non-finite) segment.
    #[must_use]
    pub fn direction(self) -> Option<Unit<Vector2<f64>>> {
        let d = self.end - self.start;
        let len = d.norm();
        (len > 0.0 && len.is_finite()).then(|| Unit::new_unchecked(d / len))
    }

    /// The middle point.
    #[must_use]
    pub fn midpoint(self) -> Point2<f64> {
        nalgebra::center(&self.start, &self.end)
    }

    /// Euclidean distance from `p` to the nearest point of the segment (to the endpoint for a
    /// zero-length segment).
    #[must_use]
    pub fn distance_to_point(self, p: Point2<f64>) -> f64 {
        (p - self.closest_point(p)).norm()
    }

    /// The point of the segment nearest to `p`.
    #[must_use]
    pub fn closest_point(self, p: Point2<f64>) -> Point2<f64> {
        let d = self.end - self.start;
        let len2 = d.norm_squared();
        if len2 <= 0.0 || !len2.is_finite() {
            return self.start;
        }
        let t = ((p - self.start).dot(&d) / len2).clamp(0.0, 1.0);
        self.start + d * t
    }

    /// Both endpoints moved by `f` (for example into another frame).
    #[must_use]
    pub fn map(self, mut f: impl FnMut(Point2<f64>) -> Point2<f64>) -> Segment {
        Segment { start: f(self.start), end: f(self.end) }
    }

    /// The same segment with its endpoints swapped.
    #[must_use]
    pub const fn reversed(self) -> Segment {
        Segment { start: self.end, end: self.start }
    }

    /// References to the endpoints, in order (as `[Point2<f64>; 2]::iter`).
    pub fn iter(&self) -> std::array::IntoIter<&Point2<f64>, 2> {
        [&self.start, &self.end].into_iter()
    }
}

impl std::ops::Index<usize> for Segment {
    type Output = Point2<f64>;
    /// Endpoint 0 (`start`) or 1 (`end`); panics on any other index, as an array would.
    fn index(&self, i: usize) -> &Point2<f64> {
        match i {
            0 => &self.start,
            1 => &self.end,
            _ => panic!("segment endpoint index {i} out of range (0 or 1)"),
        }
    }
}

impl IntoIterator for Segment {
    type Item = Point2<f64>;
    type IntoIter = std::array::IntoIter<Point2<f64>, 2>;
    fn into_iter(self) -> Self::IntoIter {
        self.points().into_iter()
    }
}

impl<'a> IntoIterator for &'a Segment {
    type Item = &'a Point2<f64>;
    type IntoIter = std::array::IntoIter<&'a Point2<f64>, 2>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl From<[Point2<f64>; 2]> for Segment {
    fn from([start, end]: [Point2<f64>; 2]) -> Self {
        Segment { start, end }
    }
}

impl From<Segment> for [Point2<f64>; 2] {
    fn from(s: Segment) -> Self {
        s.points()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn numeric_jacobian_pose<const M: usize>(
        f: impl Fn(Pose2) -> [f64; M],
        at: Pose2,
        angle_rows: &[usize],
    ) -> nalgebra::SMatrix<f64, M, 3> {
        let h = 1e-6;
        let mut j = nalgebra::SMatrix::<f64, M, 3>::zeros();
        for k in 0..3 {
            let mut v_plus = at.to_vector();
            let mut v_minus = at.to_vector();
            v_plus[k] += h;
            v_minus[k] -= h;
            let (fp, fm) = (
                f(Pose2 { x: v_plus[0], y: v_plus[1], phi: v_plus[2] }),
                f(Pose2 { x: v_minus[0], y: v_minus[1], phi: v_minus[2] }),
            );
            for i in 0..M {
                let d = if angle_rows.contains(&i) { wrap_angle(fp[i] - fm[i]) } else { fp[i] - fm[i] };
                j[(i, k)] = d / (2.0 * h);
            }
        }
        j
    }

    const POSES: [Pose2; 4] = [
        Pose2 { x: 0.3, y: -1.2, phi: 0.7 },
        Pose2 { x: -2.0, y: 0.5, phi: 3.0 },
        Pose2 { x: 4.0, y: 3.0, phi: -2.5 },
        Pose2 { x: 0.0, y: 0.0, phi: 0.0 },
    ];

    #[test]
    fn lines_cross_where_both_pass_and_parallel_lines_do_not() {
        // x = 2 and the line through (0, 1) and (1, 2) (y = x + 1) cross at (2, 3).
        let vertical = Line::new(0.0, 2.0);
        let diagonal = Line::through(Point2::new(0.0, 1.0), Point2::new(1.0, 2.0)).unwrap();
        let (p, sine) = vertical.intersection(diagonal).expect("they cross");
        assert!((p - Point2::new(2.0, 3.0)).norm() < 1e-12, "{p}");
        assert!(vertical.signed_distance(p).abs() < 1e-12 && diagonal.signed_distance(p).abs() < 1e-12);
        assert!((sine.abs() - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12, "45° apart: {sine}");
        assert_eq!(vertical.intersection(Line::new(0.0, 5.0)), None);
    }

    #[test]
    fn wrap_angle_lands_in_half_open_interval() {
        for k in -20..=20 {
            let a = f64::from(k) * 0.77;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} wrapped to {w}");
            assert_relative_eq!(w.sin(), a.sin(), epsilon = 1e-9);
            assert_relative_eq!(w.cos(), a.cos(), epsilon = 1e-9);
        }
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(PI), PI);
    }

    #[test]
    fn compose_and_inverse_cancel() {
        for a in POSES {
            for b in POSES {
                let back = a.inverse().compose(a.compose(b));
                assert_relative_eq!(back.x, b.x, epsilon = 1e-12);
                assert_relative_eq!(back.y, b.y, epsilon = 1e-12);
                assert_relative_eq!(wrap_angle(back.phi - b.phi), 0.0, epsilon = 1e-12);
            }
            let p = Point2::new(1.5, -0.25);
            let q = a.inverse_transform_point(a.transform_point(p));
            assert_relative_eq!(p, q, epsilon = 1e-12);
        }
    }

    #[test]
    fn compose_jacobians_match_finite_differences() {
        for a in POSES {
            for b in POSES {
                let (j1, j2) = a.compose_jacobians(b);
                let f1 = |p: Pose2| {
                    let c = p.compose(b);
                    [c.x, c.y, c.phi]
                };
                let f2 = |p: Pose2| {
                    let c = a.compose(p);
                    [c.x, c.y, c.phi]
                };
                assert_relative_eq!(j1, numeric_jacobian_pose(f1, a, &[2]), epsilon = 1e-6);
                assert_relative_eq!(j2, numeric_jacobian_pose(f2, b, &[2]), epsilon = 1e-6);
            }
        }
    }

    #[test]
    fn inverse_jacobian_matches_finite_differences() {
        for a in POSES {
            let f = |p: Pose2| {
                let i = p.inverse();
                [i.x, i.y, i.phi]
            };
            assert_relative_eq!(a.inverse_jacobian(), numeric_jacobian_pose(f, a, &[2]), epsilon = 1e-6);
        }
    }

    fn lines() -> Vec<Line> {
        vec![Line::new(0.3, 2.0), Line::new(-2.9, 0.4), Line::new(1.6, 5.0), Line::new(3.1, 0.05)]
    }

    #[test]
    fn line_transforms_round_trip_and_keep_points_on_line() {
        for pose in POSES {
            for line in lines() {
                let (parent, _) = line.to_parent(pose);
                let (child, _) = parent.to_child(pose);
                assert_relative_eq!(wrap_angle(child.alpha - line.alpha), 0.0, epsilon = 1e-9);
                assert_relative_eq!(child.r, line.r, epsilon = 1e-9);
                assert!(parent.r >= 0.0);
                for s in [-3.0, 0.0, 2.5] {
                    let p_child = line.point_at(s);
                    let p_parent = pose.transform_point(p_child);
                    assert_relative_eq!(parent.signed_distance(p_parent), 0.0, epsilon = 1e-9);
                }
            }
        }
    }

    #[test]
    fn line_transform_jacobians_match_finite_differences() {
        let h = 1e-6;
        for pose in POSES {
            for line in lines() {
                for to_parent in [true, false] {
                    let apply = |l: Line, p: Pose2| {
                        if to_parent {
                            l.to_parent(p)
                        } else {
                            l.to_child(p)
                        }
                    };
                    let (out, jac) = apply(line, pose);
                    // Skip configurations within reach of the r = 0 flip, where the map is not smooth.
                    if out.r < 1e-3 {
                        continue;
                    }
                    let f = |p: Pose2| {
                        let l = apply(line, p).0;
                        [l.alpha, l.r]
                    };
                    let numeric = numeric_jacobian_pose(f, pose, &[0]);
                    assert_relative_eq!(jac.wrt_pose, numeric, epsilon = 1e-5);
                    let mut wrt_line = Matrix2::zeros();
                    for k in 0..2 {
                        let (mut lp, mut lm) = (line, line);
                        if k == 0 {
                            lp.alpha += h;
                            lm.alpha -= h;
                        } else {
                            lp.r += h;
                            lm.r -= h;
                        }
                        let (op, om) = (apply(lp, pose).0, apply(lm, pose).0);
                        wrt_line[(0, k)] = wrap_angle(op.alpha - om.alpha) / (2.0 * h);
                        wrt_line[(1, k)] = (op.r - om.r) / (2.0 * h);
                    }
                    assert_relative_eq!(jac.wrt_line, wrt_line, epsilon = 1e-5);
                }
            }
        }
    }

    #[test]
    fn line_through_points_has_nonnegative_r() {
        let l = Line::through(Point2::new(1.0, -5.0), Point2::new(1.0, 5.0)).unwrap();
        assert_relative_eq!(l.r, 1.0, epsilon = 1e-12);
        assert_relative_eq!(l.alpha, 0.0, epsilon = 1e-12);
        let l = Line::through(Point2::new(-3.0, 2.0), Point2::new(4.0, 2.0)).unwrap();
        assert_relative_eq!(l.r, 2.0, epsilon = 1e-12);
        assert_relative_eq!(l.alpha, PI / 2.0, epsilon = 1e-12);
        assert!(Line::through(Point2::new(1.0, 1.0), Point2::new(1.0, 1.0)).is_none());
    }

    #[test]
    fn segment_length_direction_midpoint() {
        let s = Segment::new(Point2::new(1.0, 1.0), Point2::new(4.0, 5.0));
        assert_relative_eq!(s.length(), 5.0);
        let d = s.direction().expect("non-zero length");
        assert_relative_eq!(d.into_inner(), Vector2::new(0.6, 0.8));
        assert_relative_eq!(s.midpoint(), Point2::new(2.5, 3.0));
        assert_eq!(s[0], s.start);
        assert_eq!(s[1], s.end);
        assert_eq!(s.iter().copied().collect::<Vec<_>>(), vec![s.start, s.end]);
        assert_eq!(s.into_iter().collect::<Vec<_>>(), vec![s.start, s.end]);
        assert_eq!(s.reversed().direction().map(|u| -u.into_inner()), Some(d.into_inner()));
        assert_eq!(Segment::from(s.points()), s);
        let zero = Segment::new(Point2::new(2.0, -1.0), Point2::new(2.0, -1.0));
        assert_eq!(zero.length(), 0.0);
        assert!(zero.direction().is_none());
        assert!(Segment::new(Point2::origin(), Point2::new(f64::NAN, 0.0)).direction().is_none());
    }

    #[test]
    fn segment_distance_to_point_inside_and_beyond_the_ends() {
        let s = Segment::new(Point2::new(0.0, 0.0), Point2::new(4.0, 0.0));
        // Beside the segment: the perpendicular distance.
        assert_relative_eq!(s.distance_to_point(Point2::new(1.5, 2.0)), 2.0);
        assert_relative_eq!(s.distance_to_point(Point2::new(3.0, -0.5)), 0.5);
        // Beyond an end: the distance to that endpoint.
        assert_relative_eq!(s.distance_to_point(Point2::new(7.0, 4.0)), 5.0);
        assert_relative_eq!(s.distance_to_point(Point2::new(-3.0, -4.0)), 5.0);
        // On it.
        assert_relative_eq!(s.distance_to_point(Point2::new(2.0, 0.0)), 0.0);
        // Zero length: the distance to the point.
        let z = Segment::new(Point2::new(1.0, 1.0), Point2::new(1.0, 1.0));
        assert_relative_eq!(z.distance_to_point(Point2::new(4.0, 5.0)), 5.0);
        // Transformation keeps the distance.
        let pose = Pose2::new(0.3, -2.0, 1.1);
        let moved = s.map(|p| pose.transform_point(p));
        assert_relative_eq!(moved.distance_to_point(pose.transform_point(Point2::new(7.0, 4.0))), 5.0, epsilon = 1e-12);
    }

    #[test]
    #[should_panic(expected = "out of range")]
    fn segment_index_beyond_one_panics() {
        let s = Segment::default();
        let _ = s[2];
    }
}
