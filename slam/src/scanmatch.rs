//! Scan matching: the motion between two scans by point-to-line ICP, fused with the odometry's
//! increment as a prior. Entry points: [`ScanMatchConfig`], [`ReferenceScan::new`] (the earlier
//! scan, with a normal at every point that lies on a locally straight surface) and
//! [`ReferenceScan::match_scan`].
//!
//! The estimate is the maximum a posteriori motion under the odometry prior and the
//! point-to-line residuals of the later scan's points against the earlier scan's surfaces
//! (Gauss–Newton, correspondences found again at every iteration, Huber weights). In a corridor
//! the points fix the motion across the walls and the prior the motion along them, and the
//! covariance (the inverse of the final normal matrix) says so. A match with too few
//! correspondences, or one the prior finds implausible (its Mahalanobis distance beyond
//! [`ScanMatchConfig::prior_gate`]), is refused: the caller keeps its odometry.

use crate::geometry::{wrap_angle, Pose2};
use nalgebra::{Matrix2, Matrix3, Point2, SymmetricEigen, Vector2, Vector3};
use std::collections::HashMap;

/// Settings of the scan matcher.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanMatchConfig {
    /// A point of the later scan pairs with the nearest point of the earlier one within this
    /// distance (metres), after the current motion estimate is applied.
    pub max_distance: f64,
    /// Standard deviation of one point-to-line residual (metres): range noise and the walls'
    /// roughness, and, since neighbouring residuals are not independent, larger than either.
    pub point_sigma: f64,
    /// Gauss–Newton iterations at most.
    pub iterations: usize,
    /// A match needs at least this many correspondences (at every iteration).
    pub min_matches: usize,
    /// A match whose motion lies farther from the prior than this squared Mahalanobis distance
    /// (χ² with 3 degrees of freedom) is refused.
    pub prior_gate: f64,
    /// A point's normal is fitted to its scan neighbours (up to 3 on each side) within this
    /// distance (metres).
    pub normal_radius: f64,
}

impl Default for ScanMatchConfig {
    fn default() -> Self {
        ScanMatchConfig {
            max_distance: 0.3,
            point_sigma: 0.05,
            iterations: 20,
            min_matches: 30,
            prior_gate: 16.27,
            normal_radius: 0.25,
        }
    }
}

/// The earlier scan of a match: its points with a surface normal, and a grid over them.
#[derive(Debug, Clone)]
pub struct ReferenceScan {
    points: Vec<Point2<f64>>,
    normals: Vec<Vector2<f64>>,
    cells: HashMap<(i64, i64), Vec<u32>>,
    cell: f64,
}

/// The result of a match.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanMatch {
    /// The motion from the earlier scan's frame to the later's (the later frame's pose in the
    /// earlier one).
    pub delta: Pose2,
    /// Its covariance (x, y, φ).
    pub covariance: Matrix3<f64>,
    /// Correspondences at the last iteration.
    pub matches: usize,
    /// Root mean square of their point-to-line residuals (metres).
    pub rms: f64,
}

/// Neighbours on each side whose positions fit a point's normal.
const NORMAL_NEIGHBOURS: usize = 3;

impl ReferenceScan {
    /// The earlier scan from its points in scan order (neighbouring indices are neighbouring
    /// beams). A point gets a normal where it and at least three neighbours within
    /// [`ScanMatchConfig::normal_radius`] lie on a line (the smaller spread at most a tenth of
    /// the larger); the others take no part.
    #[must_use]
    pub fn new(points: &[Point2<f64>], config: &ScanMatchConfig) -> Self {
        let cell = config.max_distance.max(1e-3);
        let mut kept = Vec::new();
        let mut normals = Vec::new();
        for (i, p) in points.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite()) {
                continue;
            }
            let lo = i.saturating_sub(NORMAL_NEIGHBOURS);
            let hi = (i + NORMAL_NEIGHBOURS + 1).min(points.len());
            let near: Vec<Point2<f64>> =
                points[lo..hi].iter().filter(|q| (*q - p).norm() <= config.normal_radius).copied().collect();
            if near.len() < 4 {
                continue;
            }
            let n = near.len() as f64;
            let mean = near.iter().fold(Vector2::zeros(), |s, q| s + q.coords) / n;
            let spread = near.iter().fold(Matrix2::zeros(), |s, q| {
                let d = q.coords - mean;
                s + d * d.transpose()
            }) / n;
            let eigen = SymmetricEigen::new(spread);
            let (small, large) = if eigen.eigenvalues[0] <= eigen.eigenvalues[1] { (0, 1) } else { (1, 0) };
            if eigen.eigenvalues[large] <= 0.0 || eigen.eigenvalues[small] > 0.1 * eigen.eigenvalues[large] {
                continue;
            }
            let normal = eigen.eigenvectors.column(small).into_owned();
            kept.push(*p);
            normals.push(normal);
        }
        let mut cells: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (i, p) in kept.iter().enumerate() {
            cells.entry(Self::key(*p, cell)).or_default().push(i as u32);
        }
        ReferenceScan { points: kept, normals, cells, cell }
    }

    /// How many points have a normal (take part in a match).
    #[must_use]
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no point has a normal.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn key(p: Point2<f64>, cell: f64) -> (i64, i64) {
        ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64)
    }

    /// The nearest point within `max_distance` of `p`.
    fn nearest(&self, p: Point2<f64>, max_distance: f64) -> Option<usize> {
        let (cx, cy) = Self::key(p, self.cell);
        let mut best = None;
        let mut best_d2 = max_distance * max_distance;
        for dx in -1..=1 {
            for dy in -1..=1 {
                let Some(indices) = self.cells.get(&(cx + dx, cy + dy)) else { continue };
                for &i in indices {
                    let d2 = (self.points[i as usize] - p).norm_squared();
                    if d2 <= best_d2 {
                        best_d2 = d2;
                        best = Some(i as usize);
                    }
                }
            }
        }
        best
    }

    /// Matches the later scan's `points` (in its own frame) against this one, starting from
    /// and fused with the odometry's `prior` motion and its `prior_covariance`. `None` where
    /// the match is refused (see the module documentation) or the numbers are not finite.
    #[must_use]
    pub fn match_scan(
        &self,
        points: &[Point2<f64>],
        prior: Pose2,
        prior_covariance: &Matrix3<f64>,
        config: &ScanMatchConfig,
    ) -> Option<ScanMatch> {
        if !prior.is_finite() || self.points.len() < config.min_matches {
            return None;
        }
        let prior_information = (prior_covariance + Matrix3::from_diagonal_element(1e-12)).try_inverse()?;
        let information = 1.0 / (config.point_sigma * config.point_sigma);
        let huber = 2.0 * config.point_sigma;
        let mut x = prior.to_vector();
        let mut normal_matrix = prior_information;
        let mut matches = 0;
        let mut sum_sq = 0.0;
        for _ in 0..config.iterations.max(1) {
            let d = Vector3::new(x[0] - prior.x, x[1] - prior.y, wrap_angle(x[2] - prior.phi));
            let mut h = prior_information;
            let mut g = prior_information * d;
            let (s, c) = x[2].sin_cos();
            let pose = Pose2::new(x[0], x[1], x[2]);
            matches = 0;
            sum_sq = 0.0;
            for p in points {
                let q = pose.transform_point(*p);
                let Some(j) = self.nearest(q, config.max_distance) else { continue };
                let n = self.normals[j];
                let r = n.dot(&(q - self.points[j]));
                let w = if r.abs() <= huber { 1.0 } else { huber / r.abs() };
                let turn = Vector2::new(-s * p.x - c * p.y, c * p.x - s * p.y);
                let jac = Vector3::new(n.x, n.y, n.dot(&turn));
                h += jac * jac.transpose() * (w * information);
                g += jac * (w * information * r);
                matches += 1;
                sum_sq += r * r;
            }
            if matches < config.min_matches {
                return None;
            }
            normal_matrix = h;
            let step = -h.try_inverse()? * g;
            x += step;
            x[2] = wrap_angle(x[2]);
            if step[0].hypot(step[1]) < 1e-6 && step[2].abs() < 1e-7 {
                break;
            }
        }
        let delta = Pose2::new(x[0], x[1], x[2]);
        let d = Vector3::new(delta.x - prior.x, delta.y - prior.y, wrap_angle(delta.phi - prior.phi));
        if !delta.is_finite() || (d.transpose() * prior_information * d)[0] > config.prior_gate {
            return None;
        }
        let covariance = normal_matrix.try_inverse()?;
        let covariance = (covariance + covariance.transpose()) * 0.5;
        Some(ScanMatch { delta, covariance, matches, rms: (sum_sq / matches as f64).sqrt() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on the walls of a 6 × 4 m room around the origin, seen from `pose`, in its frame:
    /// one ray per degree.
    fn room_scan(pose: Pose2) -> Vec<Point2<f64>> {
        let (hx, hy) = (3.0, 2.0);
        (0..360)
            .filter_map(|i| {
                let b = pose.phi + f64::from(i).to_radians();
                let (s, c) = b.sin_cos();
                let tx = if c > 1e-9 {
                    (hx - pose.x) / c
                } else if c < -1e-9 {
                    (-hx - pose.x) / c
                } else {
                    f64::INFINITY
                };
                let ty = if s > 1e-9 {
                    (hy - pose.y) / s
                } else if s < -1e-9 {
                    (-hy - pose.y) / s
                } else {
                    f64::INFINITY
                };
                let t = tx.min(ty);
                t.is_finite().then(|| pose.inverse_transform_point(Point2::new(pose.x + t * c, pose.y + t * s)))
            })
            .collect()
    }

    /// Points on two parallel walls y = ±1 (a corridor), seen from `pose`.
    fn corridor_scan(pose: Pose2) -> Vec<Point2<f64>> {
        (0..360)
            .filter_map(|i| {
                let b = pose.phi + f64::from(i).to_radians();
                let (s, c) = b.sin_cos();
                let t = if s > 1e-3 {
                    (1.0 - pose.y) / s
                } else if s < -1e-3 {
                    (-1.0 - pose.y) / s
                } else {
                    return None;
                };
                (t < 8.0).then(|| pose.inverse_transform_point(Point2::new(pose.x + t * c, pose.y + t * s)))
            })
            .collect()
    }

    #[test]
    fn a_room_fixes_the_motion_that_the_odometry_got_wrong() {
        let config = ScanMatchConfig::default();
        let a = Pose2::new(0.2, -0.1, 0.1);
        let truth = Pose2::new(0.25, 0.04, 0.08);
        let b = a.compose(truth);
        let reference = ReferenceScan::new(&room_scan(a), &config);
        assert!(reference.len() > 300, "most points on straight walls: {}", reference.len());
        // The odometry is 5 cm and 3° off; its prior allows that.
        let prior = Pose2::new(0.30, 0.0, 0.08 + 3f64.to_radians());
        let prior_covariance = Matrix3::from_diagonal(&Vector3::new(0.05f64.powi(2), 0.05f64.powi(2), 0.06f64.powi(2)));
        let m = reference.match_scan(&room_scan(b), prior, &prior_covariance, &config).expect("a match");
        let err = truth.between(m.delta);
        assert!(err.x.hypot(err.y) < 2e-3 && err.phi.abs() < 2e-4, "error {err:?}");
        assert!(m.rms < 5e-3, "noise-free walls (corners aside): rms {}", m.rms);
        assert!(m.covariance[(0, 0)] < prior_covariance[(0, 0)] && m.covariance[(2, 2)] < prior_covariance[(2, 2)]);
        let sym = m.covariance - m.covariance.transpose();
        assert!(sym.abs().max() == 0.0 && m.covariance.symmetric_eigenvalues().min() > 0.0);
    }

    #[test]
    fn a_corridor_leaves_the_motion_along_it_to_the_odometry() {
        let config = ScanMatchConfig::default();
        let a = Pose2::new(0.0, 0.1, 0.0);
        let truth = Pose2::new(0.3, 0.05, 0.02);
        let reference = ReferenceScan::new(&corridor_scan(a), &config);
        let prior = Pose2::new(0.36, 0.0, 0.0);
        let prior_covariance = Matrix3::from_diagonal(&Vector3::new(0.05f64.powi(2), 0.05f64.powi(2), 0.05f64.powi(2)));
        let m =
            reference.match_scan(&corridor_scan(a.compose(truth)), prior, &prior_covariance, &config).expect("a match");
        // Across the corridor and in heading the walls decide; along it, the prior.
        assert!((m.delta.y - truth.y).abs() < 3e-3 && (m.delta.phi - truth.phi).abs() < 1e-3, "{:?}", m.delta);
        assert!((m.delta.x - prior.x).abs() < 0.01, "along the corridor: {} (prior {})", m.delta.x, prior.x);
        assert!(m.covariance[(0, 0)] > 0.5 * prior_covariance[(0, 0)], "along: {}", m.covariance[(0, 0)]);
        assert!(m.covariance[(1, 1)] < 0.01 * prior_covariance[(1, 1)], "across: {}", m.covariance[(1, 1)]);
    }

    #[test]
    fn a_match_far_from_the_prior_or_without_surfaces_is_refused() {
        let config = ScanMatchConfig::default();
        let a = Pose2::IDENTITY;
        let scan = room_scan(a);
        let reference = ReferenceScan::new(&scan, &config);
        let tight = Matrix3::from_diagonal_element(1e-6);
        // The walls say "no motion"; a prior of 0.2 m ± 1 mm disagrees by 200 σ.
        assert!(reference.match_scan(&scan, Pose2::new(0.2, 0.0, 0.0), &tight, &config).is_none());
        // Scattered points (no straight surface) give no normals.
        let scattered: Vec<Point2<f64>> =
            (0..100).map(|i| Point2::new(f64::from(i % 10) * 0.7, f64::from(i / 10) * 0.7)).collect();
        let sparse = ReferenceScan::new(&scattered, &config);
        assert!(sparse.is_empty());
        assert!(sparse.match_scan(&scan, a, &tight, &config).is_none());
        // A non-finite prior or reading.
        assert!(reference.match_scan(&scan, Pose2::new(f64::NAN, 0.0, 0.0), &tight, &config).is_none());
        let mut with_nan = scan.clone();
        with_nan[5] = Point2::new(f64::NAN, 1.0);
        assert_eq!(ReferenceScan::new(&with_nan, &config).len(), reference.len() - 1);
    }

    #[test]
    fn the_match_is_deterministic() {
        let config = ScanMatchConfig::default();
        let a = Pose2::new(0.1, 0.1, 0.3);
        let b = a.compose(Pose2::new(0.2, 0.0, 0.1));
        let prior_covariance = Matrix3::from_diagonal_element(0.01);
        let run = || {
            ReferenceScan::new(&room_scan(a), &config).match_scan(
                &room_scan(b),
                Pose2::new(0.2, 0.0, 0.1),
                &prior_covariance,
                &config,
            )
        };
        assert_eq!(run(), run());
    }
}
