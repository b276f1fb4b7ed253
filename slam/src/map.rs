//! The stochastic map's features: line handles ([`LineId`]), the public snapshot of a map line
//! ([`MapLine`]), and the segment-extent helpers shared by association and maintenance
//! ([`SegmentExtent`]). The estimates themselves (mean and covariance) live in the filters.
//!
//! A map line is the Hessian line (α, r) in the map frame with its 2×2 covariance, plus the part
//! of it seen so far: two endpoints lying on the line, grown as more of the wall is observed.

use crate::geometry::{wrap_angle, Line, Segment};
use nalgebra::{Matrix2, Point2};
use std::f64::consts::PI;

/// Stable handle of a map line. Ids are handed out in creation order and never reused; removing
/// or merging a line never changes the id of another.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LineId(pub u32);

impl std::fmt::Display for LineId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "L{}", self.0)
    }
}

/// A snapshot of one map line: estimate, covariance, seen extent and observation count.
#[derive(Clone, Debug)]
pub struct MapLine {
    /// The line's handle.
    pub id: LineId,
    /// The line in the map frame.
    pub line: Line,
    /// Marginal covariance of (α, r): rad², rad·m, m².
    pub covariance: Matrix2<f64>,
    /// Endpoints of the seen extent, on the line, map frame; ordered by increasing abscissa
    /// along [`Line::direction`].
    pub segment: Segment,
    /// How many observations were fused into the line (the creating one included).
    pub observations: u32,
}

impl MapLine {
    /// Length of the seen extent, metres.
    #[must_use]
    pub fn length(&self) -> f64 {
        (self.segment[1] - self.segment[0]).norm()
    }
}

/// The seen extent of a line as an abscissa interval along [`Line::direction`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentExtent {
    /// Smaller abscissa, metres.
    pub start: f64,
    /// Larger abscissa, metres.
    pub end: f64,
}

impl SegmentExtent {
    /// The extent covered by two points projected onto `line` (in either order).
    #[must_use]
    pub fn of_points(line: Line, a: Point2<f64>, b: Point2<f64>) -> Self {
        let (sa, sb) = (line.abscissa(a), line.abscissa(b));
        SegmentExtent { start: sa.min(sb), end: sa.max(sb) }
    }

    /// The smallest extent holding both.
    #[must_use]
    pub fn union(self, other: SegmentExtent) -> Self {
        SegmentExtent { start: self.start.min(other.start), end: self.end.max(other.end) }
    }

    /// Length of the free stretch between the two extents, metres; negative when they overlap
    /// (minus the length of the overlap).
    #[must_use]
    pub fn gap(self, other: SegmentExtent) -> f64 {
        (other.start - self.end).max(self.start - other.end)
    }

    /// Length, metres.
    #[must_use]
    pub fn length(self) -> f64 {
        self.end - self.start
    }

    /// The two endpoints on `line`, ordered by abscissa.
    #[must_use]
    pub fn endpoints(self, line: Line) -> Segment {
        Segment::new(line.point_at(self.start), line.point_at(self.end))
    }
}

/// Book-keeping of one map line outside the filter state: handle, seen extent, counters.
#[derive(Clone, Debug)]
pub(crate) struct Feature {
    pub id: LineId,
    /// Endpoints on the current line estimate (re-projected after every update).
    pub segment: Segment,
    pub observations: u32,
    /// Update step at which the line was created.
    pub created_step: u64,
    /// Last update step at which it was matched (or created).
    pub last_seen_step: u64,
    /// Updates since the last match in which the scan saw through the line
    /// ([`DropConfig::repeat`](crate::filter::DropConfig::repeat)).
    pub contradicted: u32,
}

impl Feature {
    /// Re-projects the endpoints onto `line` (after the estimate moved), keeping them ordered
    /// by abscissa. One `sin_cos` per call: this runs for every line after every update.
    pub fn reproject(&mut self, line: Line) {
        let (s, c) = line.alpha.sin_cos();
        let normal = nalgebra::Vector2::new(c, s);
        let direction = nalgebra::Vector2::new(-s, c);
        let [a, b] = self.segment.map(|p| p - normal * (normal.dot(&p.coords) - line.r)).points();
        self.segment =
            if direction.dot(&a.coords) <= direction.dot(&b.coords) { Segment::new(a, b) } else { Segment::new(b, a) };
    }

    /// The seen extent on `line`.
    pub fn extent(&self, line: Line) -> SegmentExtent {
        SegmentExtent::of_points(line, self.segment[0], self.segment[1])
    }
}

/// The difference `a − b` between two lines, with `b` first flipped to (α + π, −r) when the
/// normals point more than 90° apart: near r = 0 the two representations of one line are far
/// apart in (α, r) and the flip keeps the difference continuous. Returns the difference and
/// whether `b` was flipped (its covariance then changes the sign of the α–r term).
#[must_use]
pub(crate) fn line_difference(a: Line, b: Line) -> (nalgebra::Vector2<f64>, bool) {
    let d_alpha = wrap_angle(a.alpha - b.alpha);
    if d_alpha.abs() > PI / 2.0 {
        (nalgebra::Vector2::new(wrap_angle(a.alpha - (b.alpha + PI)), a.r + b.r), true)
    } else {
        (nalgebra::Vector2::new(d_alpha, a.r - b.r), false)
    }
}

/// Flips the sign of the α–r covariance term (the Jacobian of (α, r) ↦ (α + π, −r) is diag(1, −1)).
#[must_use]
pub(crate) fn flip_covariance(c: Matrix2<f64>) -> Matrix2<f64> {
    Matrix2::new(c[(0, 0)], -c[(0, 1)], -c[(1, 0)], c[(1, 1)])
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn extents_union_and_gap() {
        let a = SegmentExtent { start: 0.0, end: 2.0 };
        let b = SegmentExtent { start: 2.5, end: 4.0 };
        assert_relative_eq!(a.gap(b), 0.5);
        assert_relative_eq!(b.gap(a), 0.5);
        let c = SegmentExtent { start: 1.0, end: 3.0 };
        assert_relative_eq!(a.gap(c), -1.0);
        assert_eq!(a.union(b), SegmentExtent { start: 0.0, end: 4.0 });
    }

    #[test]
    fn line_difference_is_continuous_across_r_zero() {
        let a = Line::new(0.3, 0.01);
        let b = Line::new(0.3 + PI, 0.02); // the same line family, r of the other sign
        let (d, flipped) = line_difference(a, b);
        assert!(flipped);
        assert_relative_eq!(d[0], 0.0, epsilon = 1e-12);
        assert_relative_eq!(d[1], 0.03, epsilon = 1e-12);
        let (d, flipped) = line_difference(Line::new(3.1, 2.0), Line::new(-3.1, 2.1));
        assert!(!flipped);
        assert_relative_eq!(d[0], wrap_angle(3.1 + 3.1), epsilon = 1e-12);
    }

    #[test]
    fn reproject_keeps_points_on_line_and_ordered() {
        let line = Line::new(PI / 2.0, 1.0); // y = 1
        let mut f = Feature {
            id: LineId(0),
            segment: [Point2::new(3.0, 1.2), Point2::new(-1.0, 0.9)].into(),
            observations: 1,
            created_step: 0,
            last_seen_step: 0,
            contradicted: 0,
        };
        f.reproject(line);
        for p in f.segment {
            assert_relative_eq!(line.signed_distance(p), 0.0, epsilon = 1e-12);
        }
        assert!(line.abscissa(f.segment[0]) < line.abscissa(f.segment[1]));
    }
}
