//! Ground-truth map metrics of DESIGN.md: precision, recall, ghost segments, line error, ATE RMSE
//! and pose NEES. Entry points: [`evaluate_map`], [`ate_rmse`], [`nees_summary`].
//!
//! Everything is computed from plain data (the true edges, the map segments and the trajectories),
//! so `smartrob eval` can recompute a run's verdict from its files alone.

use nalgebra::{Matrix3, Point2, Vector3};
use serde::{Deserialize, Serialize};
use smartrob_slam::{wrap_angle, Line, Pose2};
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Distance within which a map point counts as lying on a true edge, metres.
pub const MATCH_DISTANCE: f64 = 0.10;
/// Largest direction difference between a map segment and the true edge it lies on, radians (5°).
pub const MATCH_ANGLE: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// Sampling step along segments and edges, metres.
pub const SAMPLE_STEP: f64 = 0.01;
/// Shortest true edge counted in recall, and shortest map segment that can be a ghost, metres.
pub const MIN_SEGMENT_LENGTH: f64 = 0.30;

/// The ground truth a map is compared with, in the world frame.
#[derive(Debug, Clone, Default)]
pub struct GroundTruth {
    /// Every straight edge of every wall, box and polygon.
    pub edges: Vec<[Point2<f64>; 2]>,
    /// Pillars: centre and radius.
    pub circles: Vec<(Point2<f64>, f64)>,
}

/// One map segment to evaluate, in the map frame.
#[derive(Debug, Clone, Copy)]
pub struct MapSegment {
    /// Stable id of the map line it belongs to.
    pub id: u32,
    /// Endpoints, map frame.
    pub endpoints: [Point2<f64>; 2],
}

/// Per-edge verdict, for failure messages that list every wall.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EdgeReport {
    /// Index into [`GroundTruth::edges`].
    pub edge: usize,
    /// Endpoints in the world frame.
    pub endpoints: [[f64; 2]; 2],
    /// Edge length, metres.
    pub length: f64,
    /// Fraction of the edge covered by a map segment of similar direction within 0.10 m.
    pub covered: f64,
    /// |Δα| of the best map line on this edge, degrees (None when no line lies on it).
    pub alpha_error_deg: Option<f64>,
    /// |Δr| of that line, metres.
    pub r_error: Option<f64>,
}

impl std::fmt::Display for EdgeReport {
    /// One line: the edge, its length, how much of it the map covers and the line error of the
    /// map line on it, against the tolerances of the metrics.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [a, b] = self.endpoints;
        write!(
            f,
            "edge {:>2} ({:.2},{:.2})–({:.2},{:.2}) {:.2} m: covered {:5.1}%, line error ",
            self.edge,
            a[0],
            a[1],
            b[0],
            b[1],
            self.length,
            100.0 * self.covered
        )?;
        match (self.alpha_error_deg, self.r_error) {
            (Some(alpha), Some(r)) => write!(f, "{alpha:.2}° / {r:.3} m")?,
            _ => f.write_str("none")?,
        }
        write!(f, " (tolerance {:.0}° / {:.2} m)", MATCH_ANGLE.to_degrees(), MATCH_DISTANCE)
    }
}

/// Per-map-line verdict.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LineReport {
    /// Map line id.
    pub id: u32,
    /// Segment length, metres.
    pub length: f64,
    /// Fraction of the segment lying on a true edge or pillar.
    pub correct: f64,
    /// The true edge it mostly lies on.
    pub edge: Option<usize>,
    /// |Δα| to that edge's line, degrees.
    pub alpha_error_deg: Option<f64>,
    /// |Δr| to that edge's line (both in the world frame), metres.
    pub r_error: Option<f64>,
    /// True when this is a ghost segment (≥ 0.30 m, less than half correct).
    pub ghost: bool,
}

/// The map part of the verdict.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MapMetrics {
    /// Correct map length / map length (1 for an empty map).
    pub precision: f64,
    /// Covered length of true edges ≥ 0.30 m / their length.
    pub recall: f64,
    /// Recall over only the true edges ≥ 0.30 m that some beam returned from during the run
    /// (set by [`MapMetrics::set_observed`]; `None` where that is not known, as for logs). Low
    /// recall with high observed recall: the robot did not go there; both low: it went there
    /// and mapped it badly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recall_observed: Option<f64>,
    /// Map segments ≥ 0.30 m with less than half of their length correct.
    pub ghost_segments: usize,
    /// Mean |Δα| over lines that lie on an edge, degrees.
    pub mean_alpha_error_deg: f64,
    /// Largest |Δα|, degrees.
    pub max_alpha_error_deg: f64,
    /// Mean |Δr|, metres.
    pub mean_r_error: f64,
    /// Largest |Δr|, metres.
    pub max_r_error: f64,
    /// Total map segment length, metres.
    pub map_length: f64,
    /// Each true edge.
    pub edges: Vec<EdgeReport>,
    /// Each map line.
    pub lines: Vec<LineReport>,
}

impl MapMetrics {
    /// Sets [`MapMetrics::recall_observed`] from `observed`, one flag per edge of the ground
    /// truth the metrics were computed on ([`GroundTruth::edges`] order): whether a beam
    /// returned from it. 1 when no counted edge was observed.
    pub fn set_observed(&mut self, observed: &[bool]) {
        let (mut total, mut covered) = (0.0, 0.0);
        for e in &self.edges {
            if e.length >= MIN_SEGMENT_LENGTH && observed.get(e.edge).copied().unwrap_or(false) {
                total += e.length;
                covered += e.covered * e.length;
            }
        }
        self.recall_observed = Some(if total > 0.0 { covered / total } else { 1.0 });
    }
}

fn undirected_angle_difference(a: f64, b: f64) -> f64 {
    let d = wrap_angle(a - b).abs();
    d.min(std::f64::consts::PI - d)
}

fn direction_of(seg: &[Point2<f64>; 2]) -> Option<f64> {
    let d = seg[1] - seg[0];
    (d.norm() > 1e-12).then(|| d.y.atan2(d.x))
}

fn distance_to_segment(p: Point2<f64>, seg: &[Point2<f64>; 2]) -> f64 {
    smartrob_slam::Segment::from(*seg).distance_to_point(p)
}

/// Slack on the bounding-box tests, metres: sample points lie on their segment up to rounding.
const BOX_MARGIN: f64 = 1e-6;

/// The axis-aligned bounding box of a segment, to skip pairs that are far apart.
#[derive(Debug, Clone, Copy)]
struct BoundingBox {
    min: Point2<f64>,
    max: Point2<f64>,
}

impl BoundingBox {
    fn of(seg: &[Point2<f64>; 2]) -> Self {
        BoundingBox {
            min: Point2::new(seg[0].x.min(seg[1].x), seg[0].y.min(seg[1].y)),
            max: Point2::new(seg[0].x.max(seg[1].x), seg[0].y.max(seg[1].y)),
        }
    }

    /// A lower bound of the distance between any point of this box and any point of `other`.
    fn gap(&self, other: &BoundingBox) -> f64 {
        let dx = (other.min.x - self.max.x).max(self.min.x - other.max.x).max(0.0);
        let dy = (other.min.y - self.max.y).max(self.min.y - other.max.y).max(0.0);
        dx.hypot(dy)
    }

    /// The distance from `p` to the box (0 inside).
    fn distance_to(&self, p: Point2<f64>) -> f64 {
        let dx = (self.min.x - p.x).max(p.x - self.max.x).max(0.0);
        let dy = (self.min.y - p.y).max(p.y - self.max.y).max(0.0);
        dx.hypot(dy)
    }
}

/// Sample points every [`SAMPLE_STEP`] along a segment (centres of equal pieces); each carries
/// the length it stands for.
fn samples(seg: &[Point2<f64>; 2]) -> (Vec<Point2<f64>>, f64) {
    let len = (seg[1] - seg[0]).norm();
    let n = ((len / SAMPLE_STEP).ceil() as usize).max(1);
    let step = len / n as f64;
    let pts = (0..n).map(|i| seg[0] + (seg[1] - seg[0]) * ((i as f64 + 0.5) / n as f64)).collect();
    (pts, step)
}

/// Compares a map (segments in the map frame, placed in the world by `map_to_world`) with the
/// ground truth, as defined in DESIGN.md.
#[must_use]
pub fn evaluate_map(truth: &GroundTruth, map: &[MapSegment], map_to_world: Pose2) -> MapMetrics {
    let edge_dirs: Vec<Option<f64>> = truth.edges.iter().map(direction_of).collect();
    let map_world: Vec<[Point2<f64>; 2]> = map
        .iter()
        .map(|s| [map_to_world.transform_point(s.endpoints[0]), map_to_world.transform_point(s.endpoints[1])])
        .collect();
    let map_dirs: Vec<Option<f64>> = map_world.iter().map(direction_of).collect();
    let edge_boxes: Vec<BoundingBox> = truth.edges.iter().map(BoundingBox::of).collect();
    let map_boxes: Vec<BoundingBox> = map_world.iter().map(BoundingBox::of).collect();

    // Precision and ghosts: walk along each map segment.
    let mut map_length = 0.0;
    let mut correct_length = 0.0;
    let mut lines = Vec::with_capacity(map.len());
    for (k, seg) in map_world.iter().enumerate() {
        let len = (seg[1] - seg[0]).norm();
        map_length += len;
        let (pts, step) = samples(seg);
        let mut votes = vec![0usize; truth.edges.len()];
        let mut correct = 0usize;
        // The edges of similar direction near enough to matter, and the pillars near the segment:
        // the others fail the test at every sample point.
        let seg_box = BoundingBox::of(seg);
        let candidates: Vec<usize> = match map_dirs[k] {
            Some(dir) => (0..truth.edges.len())
                .filter(|&e| {
                    edge_dirs[e].is_some_and(|edir| undirected_angle_difference(dir, edir) < MATCH_ANGLE)
                        && seg_box.gap(&edge_boxes[e]) <= MATCH_DISTANCE + BOX_MARGIN
                })
                .collect(),
            None => Vec::new(),
        };
        let pillars: Vec<&(Point2<f64>, f64)> =
            truth.circles.iter().filter(|(c, r)| seg_box.distance_to(*c) <= r + MATCH_DISTANCE + BOX_MARGIN).collect();
        for p in &pts {
            let mut best: Option<(usize, f64)> = None;
            for &e in &candidates {
                let d = distance_to_segment(*p, &truth.edges[e]);
                if d <= MATCH_DISTANCE && best.is_none_or(|(_, bd)| d < bd) {
                    best = Some((e, d));
                }
            }
            let on_pillar = pillars.iter().any(|(c, r)| ((p - c).norm() - r).abs() <= MATCH_DISTANCE);
            if let Some((e, _)) = best {
                votes[e] += 1;
            }
            if best.is_some() || on_pillar {
                correct += 1;
            }
        }
        let fraction = if pts.is_empty() { 0.0 } else { correct as f64 / pts.len() as f64 };
        correct_length += fraction * len;
        let _ = step;
        let edge = votes.iter().enumerate().filter(|(_, v)| **v > 0).max_by_key(|(_, v)| **v).map(|(e, _)| e);
        let (alpha_error_deg, r_error) = match (edge, Line::through(seg[0], seg[1])) {
            (Some(e), Some(line_world)) => match Line::through(truth.edges[e][0], truth.edges[e][1]) {
                Some(edge_line) => line_error(line_world, edge_line),
                None => (None, None),
            },
            _ => (None, None),
        };
        lines.push(LineReport {
            id: map[k].id,
            length: len,
            correct: fraction,
            edge,
            alpha_error_deg,
            r_error,
            ghost: len >= MIN_SEGMENT_LENGTH && fraction < 0.5,
        });
    }

    // Recall: walk along each true edge of at least the minimum length.
    let mut edges = Vec::with_capacity(truth.edges.len());
    let mut total = 0.0;
    let mut covered_total = 0.0;
    for (e, edge) in truth.edges.iter().enumerate() {
        let len = (edge[1] - edge[0]).norm();
        let (pts, _) = samples(edge);
        let covered = match edge_dirs[e] {
            Some(edir) => {
                let near: Vec<&[Point2<f64>; 2]> = map_world
                    .iter()
                    .zip(&map_dirs)
                    .zip(&map_boxes)
                    .filter(|((_, dir), b)| {
                        dir.is_some_and(|d| undirected_angle_difference(d, edir) < MATCH_ANGLE)
                            && b.gap(&edge_boxes[e]) <= MATCH_DISTANCE + BOX_MARGIN
                    })
                    .map(|((seg, _), _)| seg)
                    .collect();
                let n = pts
                    .iter()
                    .filter(|p| near.iter().any(|seg| distance_to_segment(**p, seg) <= MATCH_DISTANCE))
                    .count();
                n as f64 / pts.len() as f64
            }
            None => 0.0,
        };
        if len >= MIN_SEGMENT_LENGTH {
            total += len;
            covered_total += covered * len;
        }
        let best = lines
            .iter()
            .filter(|l| l.edge == Some(e))
            .max_by(|a, b| (a.correct * a.length).total_cmp(&(b.correct * b.length)));
        edges.push(EdgeReport {
            edge: e,
            endpoints: [[edge[0].x, edge[0].y], [edge[1].x, edge[1].y]],
            length: len,
            covered,
            alpha_error_deg: best.and_then(|l| l.alpha_error_deg),
            r_error: best.and_then(|l| l.r_error),
        });
    }

    let on_edges: Vec<&LineReport> = lines.iter().filter(|l| l.alpha_error_deg.is_some()).collect();
    let mean = |f: &dyn Fn(&LineReport) -> f64| {
        if on_edges.is_empty() {
            0.0
        } else {
            on_edges.iter().map(|l| f(l)).sum::<f64>() / on_edges.len() as f64
        }
    };
    let max = |f: &dyn Fn(&LineReport) -> f64| on_edges.iter().map(|l| f(l)).fold(0.0, f64::max);
    let alpha = |l: &LineReport| l.alpha_error_deg.unwrap_or(0.0);
    let r = |l: &LineReport| l.r_error.unwrap_or(0.0);
    MapMetrics {
        precision: if map_length > 0.0 { correct_length / map_length } else { 1.0 },
        recall: if total > 0.0 { covered_total / total } else { 1.0 },
        recall_observed: None,
        ghost_segments: lines.iter().filter(|l| l.ghost).count(),
        mean_alpha_error_deg: mean(&alpha),
        max_alpha_error_deg: max(&alpha),
        mean_r_error: mean(&r),
        max_r_error: max(&r),
        map_length,
        edges,
        lines,
    }
}

/// |Δα| (degrees) and |Δr| (metres) between two lines in one frame, comparing undirected lines.
fn line_error(a: Line, b: Line) -> (Option<f64>, Option<f64>) {
    let d_alpha = wrap_angle(a.alpha - b.alpha);
    if d_alpha.abs() <= std::f64::consts::FRAC_PI_2 {
        (Some(d_alpha.abs().to_degrees()), Some((a.r - b.r).abs()))
    } else {
        // Same line with the normal flipped (only near r = 0): compare (α + π, −r).
        let flipped = wrap_angle(d_alpha - std::f64::consts::PI);
        (Some(flipped.abs().to_degrees()), Some((a.r + b.r).abs()))
    }
}

/// Root mean square position error between two trajectories at equal timestamps (no alignment),
/// metres, and the number of poses compared. `None` when they share no timestamp.
#[must_use]
pub fn ate_rmse(estimate: &[(f64, Pose2)], truth: &[(f64, Pose2)]) -> Option<(f64, usize)> {
    let mut sum = 0.0;
    let mut n = 0usize;
    let mut j = 0usize;
    for (t, est) in estimate {
        // Both are in time order for a run; fall back to a search otherwise.
        while j < truth.len() && truth[j].0 < *t {
            j += 1;
        }
        let found = if j < truth.len() && truth[j].0 == *t {
            Some(truth[j].1)
        } else {
            truth.iter().find(|(tt, _)| tt == t).map(|(_, p)| *p)
        };
        if let Some(gt) = found {
            sum += (est.x - gt.x).powi(2) + (est.y - gt.y).powi(2);
            n += 1;
        }
    }
    (n > 0).then(|| ((sum / n as f64).sqrt(), n))
}

/// Mean pose NEES over a run with its two-sided 95% χ² band.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct NeesSummary {
    /// Mean of e·P⁻¹·e over the poses used (3 degrees of freedom each).
    pub mean: f64,
    /// Lower end of the 95% band for the mean of `samples` independent χ²(3) values.
    pub lower: f64,
    /// Upper end of the band.
    pub upper: f64,
    /// Number of poses used (those with a positive-definite covariance).
    pub samples: usize,
    /// True when `mean` lies inside the band.
    pub consistent: bool,
    /// Fraction of poses whose own NEES lies inside the two-sided 95% bounds of χ²(3)
    /// (0.216 to 9.35): about 0.95 for a consistent filter, and, unlike the band of the mean,
    /// not narrowed by the temporal correlation of a run's errors.
    pub fraction_inside: f64,
}

/// NEES of the pose estimate: `(estimate, covariance, truth)` per step, all in the map frame.
/// Steps whose covariance is not positive definite (the start) are skipped.
#[must_use]
pub fn nees_summary(steps: &[(Pose2, Matrix3<f64>, Pose2)]) -> Option<NeesSummary> {
    let values: Vec<f64> = steps
        .iter()
        .filter_map(|(est, cov, truth)| {
            let e = Vector3::new(est.x - truth.x, est.y - truth.y, wrap_angle(est.phi - truth.phi));
            let chol = nalgebra::Cholesky::new(*cov)?;
            let v = e.dot(&chol.solve(&e));
            v.is_finite().then_some(v)
        })
        .collect();
    if values.is_empty() {
        return None;
    }
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let (lower, upper) = chi2_mean_band(3 * n, n as f64)?;
    let (step_lower, step_upper) = chi2_mean_band(3, 1.0)?;
    let inside = values.iter().filter(|v| **v >= step_lower && **v <= step_upper).count();
    Some(NeesSummary {
        mean,
        lower,
        upper,
        samples: n,
        consistent: mean >= lower && mean <= upper,
        fraction_inside: inside as f64 / n as f64,
    })
}

/// Two-sided 95% band for the mean of `count` χ² values whose degrees of freedom add to `dof`.
fn chi2_mean_band(dof: usize, count: f64) -> Option<(f64, f64)> {
    let chi2 = ChiSquared::new(dof as f64).ok()?;
    Some((chi2.inverse_cdf(0.025) / count, chi2.inverse_cdf(0.975) / count))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> GroundTruth {
        let p = |x, y| Point2::new(x, y);
        GroundTruth {
            edges: vec![
                [p(0.0, 0.0), p(4.0, 0.0)],
                [p(4.0, 0.0), p(4.0, 3.0)],
                [p(4.0, 3.0), p(0.0, 3.0)],
                [p(0.0, 3.0), p(0.0, 0.0)],
            ],
            circles: vec![(p(2.0, 1.5), 0.2)],
        }
    }

    fn seg(id: u32, a: (f64, f64), b: (f64, f64)) -> MapSegment {
        MapSegment { id, endpoints: [Point2::new(a.0, a.1), Point2::new(b.0, b.1)] }
    }

    #[test]
    fn perfect_map_scores_one() {
        let truth = room();
        let map: Vec<MapSegment> =
            truth.edges.iter().enumerate().map(|(i, e)| MapSegment { id: i as u32, endpoints: *e }).collect();
        let m = evaluate_map(&truth, &map, Pose2::IDENTITY);
        assert!((m.precision - 1.0).abs() < 1e-9, "precision {}", m.precision);
        assert!((m.recall - 1.0).abs() < 1e-9, "recall {}", m.recall);
        assert_eq!(m.ghost_segments, 0);
        assert!(m.max_r_error < 1e-9 && m.max_alpha_error_deg < 1e-9);
    }

    #[test]
    fn map_frame_is_placed_with_map_to_world() {
        let truth = room();
        let start = Pose2::new(1.0, 1.0, 0.5);
        let map: Vec<MapSegment> = truth
            .edges
            .iter()
            .enumerate()
            .map(|(i, e)| MapSegment {
                id: i as u32,
                endpoints: [start.inverse_transform_point(e[0]), start.inverse_transform_point(e[1])],
            })
            .collect();
        let m = evaluate_map(&truth, &map, start);
        assert!(m.precision > 0.999 && m.recall > 0.999, "{} {}", m.precision, m.recall);
        // Placed without the transform, the same map is mostly wrong.
        let wrong = evaluate_map(&truth, &map, Pose2::IDENTITY);
        assert!(wrong.precision < 0.5, "precision {}", wrong.precision);
    }

    #[test]
    fn ghost_wall_and_partial_recall_are_counted() {
        let truth = room();
        let map = vec![
            seg(0, (0.0, 0.0), (2.0, 0.0)),   // half the bottom wall
            seg(1, (1.0, 2.0), (3.0, 2.0)),   // a ghost across the room
            seg(2, (4.0, 0.0), (4.0, 3.0)),   // right wall exact
            seg(3, (0.0, 2.95), (4.0, 3.05)), // top wall, tilted by 1.4°, within 0.10 m
        ];
        let m = evaluate_map(&truth, &map, Pose2::IDENTITY);
        assert_eq!(m.ghost_segments, 1);
        assert!(m.lines[1].ghost && !m.lines[0].ghost);
        let expected_recall = (2.0 + 3.0 + 4.0) / 14.0;
        assert!((m.recall - expected_recall).abs() < 0.01, "recall {} vs {expected_recall}", m.recall);
        let expected_precision = (2.0 + 3.0 + (16.0f64 + 0.01).sqrt()) / (2.0 + 2.0 + 3.0 + (16.0f64 + 0.01).sqrt());
        assert!((m.precision - expected_precision).abs() < 0.01, "precision {}", m.precision);
        assert!(m.lines[3].alpha_error_deg.unwrap() > 1.0);
    }

    /// Observed recall leaves out the edges no beam returned from: the unmapped left wall
    /// counts against recall but, unobserved, not against observed recall.
    #[test]
    fn observed_recall_counts_only_observed_edges() {
        let truth = room();
        let map = vec![seg(0, (0.0, 0.0), (2.0, 0.0)), seg(1, (4.0, 0.0), (4.0, 3.0)), seg(2, (4.0, 3.0), (0.0, 3.0))];
        let mut m = evaluate_map(&truth, &map, Pose2::IDENTITY);
        assert!(m.recall_observed.is_none());
        assert!((m.recall - 9.0 / 14.0).abs() < 0.01, "recall {}", m.recall);
        m.set_observed(&[true, true, true, false]);
        let observed = m.recall_observed.expect("set");
        assert!((observed - 9.0 / 11.0).abs() < 0.01, "observed recall {observed}");
        // Seen but not mapped: observed recall falls with recall.
        m.set_observed(&[true; 4]);
        assert!((m.recall_observed.expect("set") - m.recall).abs() < 1e-12);
        m.set_observed(&[false; 4]);
        assert_eq!(m.recall_observed, Some(1.0));
    }

    #[test]
    fn wrong_direction_is_not_correct() {
        let truth = room();
        // Short stubs across the bottom wall: close to it but perpendicular.
        let map = vec![seg(0, (1.0, -0.05), (1.0, 0.05))];
        let m = evaluate_map(&truth, &map, Pose2::IDENTITY);
        assert!(m.precision < 0.01);
    }

    #[test]
    fn ate_and_nees_of_known_errors() {
        let truth: Vec<(f64, Pose2)> = (0..100).map(|i| (f64::from(i), Pose2::new(f64::from(i), 0.0, 0.0))).collect();
        let est: Vec<(f64, Pose2)> = truth.iter().map(|(t, p)| (*t, Pose2::new(p.x + 0.03, p.y - 0.04, 0.0))).collect();
        let (rmse, n) = ate_rmse(&est, &truth).unwrap();
        assert_eq!(n, 100);
        assert!((rmse - 0.05).abs() < 1e-12);
        let cov = Matrix3::from_diagonal(&Vector3::new(0.03f64.powi(2), 0.04f64.powi(2), 1.0));
        let steps: Vec<_> = est.iter().zip(&truth).map(|(e, t)| (e.1, cov, t.1)).collect();
        let s = nees_summary(&steps).unwrap();
        assert!((s.mean - 2.0).abs() < 1e-9, "nees {}", s.mean);
        assert!(s.lower < 3.0 && s.upper > 3.0);
        assert!(!s.consistent, "mean 2 over 100 samples is below the band [{}, {}]", s.lower, s.upper);
        // Every step has NEES 2, inside the per-step bounds [0.216, 9.35].
        assert!((s.fraction_inside - 1.0).abs() < 1e-12, "fraction inside {}", s.fraction_inside);
        let far: Vec<_> = steps.iter().map(|(e, _, t)| (Pose2::new(e.x + 1.0, e.y, 0.0), cov, *t)).collect();
        assert!(nees_summary(&far).unwrap().fraction_inside < 1e-12);
    }
}
