//! The scan points of one update indexed by bearing from the scanner that measured them
//! ([`BeamIndex`]), for "what does the beam toward this map point hit" queries of the drop rule.

use super::DropConfig;
use crate::geometry::{Line, Pose2, Segment};
use crate::map::SegmentExtent;
use nalgebra::{Point2, Vector2};

/// Points whose scanner origins lie within this distance are one scanner's, metres.
const SAME_ORIGIN: f64 = 1e-3;

/// The beams of one scanner: its origin (robot frame) and (bearing from it, range) sorted by
/// bearing.
struct Scanner {
    origin: Point2<f64>,
    beams: Vec<(f64, f64)>,
}

/// The scan points grouped by scanner and sorted by bearing from it. Two scanners 0.24 m apart
/// see a box 0.5 m away at bearings 25° apart: a beam of one scanner that passes beside the box
/// must not be taken for a beam through it.
pub(crate) struct BeamIndex {
    scanners: Vec<Scanner>,
    /// The largest distance of a point from the robot origin (0 without points).
    max_range: f64,
}

impl BeamIndex {
    /// `origins[i]` is the scanner origin of `points[i]` (robot frame); without origins every
    /// point counts as seen from the robot origin.
    pub(crate) fn new(points: &[Point2<f64>], origins: &[Point2<f64>]) -> Self {
        let mut scanners: Vec<Scanner> = Vec::new();
        let mut max_range = 0.0f64;
        for (i, p) in points.iter().enumerate() {
            let origin = origins.get(i).copied().unwrap_or_else(Point2::origin);
            if !(p.x.is_finite() && p.y.is_finite() && origin.x.is_finite() && origin.y.is_finite()) {
                continue;
            }
            max_range = max_range.max(p.coords.norm());
            let k = match scanners.iter().position(|s| (s.origin - origin).norm() <= SAME_ORIGIN) {
                Some(k) => k,
                None => {
                    scanners.push(Scanner { origin, beams: Vec::new() });
                    scanners.len() - 1
                }
            };
            let d = p - scanners[k].origin;
            scanners[k].beams.push((d.y.atan2(d.x), d.norm()));
        }
        for s in &mut scanners {
            s.beams.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        BeamIndex { scanners, max_range }
    }

    /// The largest distance of a point from the robot origin (0 without points).
    pub(crate) fn max_range(&self) -> f64 {
        self.max_range
    }

    /// The beam that points nearest in bearing at `target` (robot frame), of any scanner, if
    /// within `tolerance`: its bearing offset, its range, and the target's range, both from
    /// that scanner.
    pub(crate) fn beam_toward(&self, target: Point2<f64>, tolerance: f64) -> Option<BeamHit> {
        self.scanners
            .iter()
            .filter_map(|s| {
                let d = target - s.origin;
                let bearing = d.y.atan2(d.x);
                nearest(&s.beams, bearing, tolerance).map(|(signed, range)| BeamHit {
                    offset: signed.abs(),
                    range,
                    target_range: d.norm(),
                    origin: s.origin,
                    direction: d / d.norm(),
                    bearing: bearing + signed,
                })
            })
            .min_by(|a, b| a.offset.total_cmp(&b.offset))
    }
}

/// A beam found by [`BeamIndex::beam_toward`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct BeamHit {
    /// Bearing difference between the beam and the target, radians (≥ 0).
    pub offset: f64,
    /// The beam's range, metres.
    pub range: f64,
    /// The target's distance from the beam's scanner, metres.
    pub target_range: f64,
    /// The scanner's origin (robot frame).
    pub origin: Point2<f64>,
    /// Unit direction from the scanner to the target (robot frame).
    pub direction: Vector2<f64>,
    /// Bearing of the beam itself from its scanner (robot frame), radians.
    pub bearing: f64,
}

impl BeamHit {
    /// Unit direction of the beam itself (robot frame): computed on demand, since the drop
    /// rule's many queries need only the target's direction.
    pub(crate) fn beam_direction(&self) -> Vector2<f64> {
        let (sin, cos) = self.bearing.sin_cos();
        Vector2::new(cos, sin)
    }
}

/// The contradiction test of the drop rule ([`DropConfig`]) for the map segment `segment` on
/// `line` against the scan `beams` seen from `pose`: of its samples (every 0.1 m) that a beam
/// points at (within 1.5°, from the beam's own scanner), at least `min_samples` and `fraction`
/// are contradicted, i.e. the beam's hit lies farther than the sample by more than the margin
/// (the scan sees through it), or at the sample but within `explain_distance` of one of the
/// `explainers` (better-observed lines, with their extents), nearer to it than to `line`.
///
/// The beam found is up to 1.5° off the sample's bearing: on a line seen at incidence θ its hit
/// lies up to range·offset·tan θ nearer or farther than the sample, which widens the margin.
/// Samples seen beyond 78° (|cos θ| < 0.2) say nothing.
pub(crate) fn seen_through(
    beams: &BeamIndex,
    pose: Pose2,
    segment: Segment,
    line: Line,
    explainers: &[(Line, SegmentExtent)],
    rule: &DropConfig,
    explain_distance: f64,
) -> bool {
    let [p, q] = segment.points();
    let samples = (((q - p).norm() / 0.1).ceil() as usize).clamp(2, 50);
    let normal_in_robot = pose.rotation().transpose() * line.normal();
    let (mut through, mut looked) = (0usize, 0usize);
    for k in 0..=samples {
        let in_robot = pose.inverse_transform_point(p + (q - p) * (k as f64 / samples as f64));
        if in_robot.coords.norm() < 0.1 {
            continue;
        }
        let Some(hit) = beams.beam_toward(in_robot, 1.5f64.to_radians()) else { continue };
        let range = hit.target_range;
        let cos = hit.direction.dot(&normal_in_robot).abs();
        if cos < 0.2 || range < 0.1 {
            continue;
        }
        let spread = range * hit.offset * (1.0 - cos * cos).sqrt() / cos;
        looked += 1;
        if hit.range > range + rule.margin + spread {
            through += 1;
        } else if (hit.range - range).abs() <= rule.margin && !explainers.is_empty() {
            let hit_in_map = pose.transform_point(hit.origin + hit.direction * hit.range);
            let own = line.signed_distance(hit_in_map).abs();
            let explained = explainers.iter().any(|(other, extent)| {
                let d = other.signed_distance(hit_in_map).abs();
                let s = other.abscissa(hit_in_map);
                d <= explain_distance
                    && d < own
                    && s >= extent.start - explain_distance
                    && s <= extent.end + explain_distance
            });
            through += usize::from(explained);
        }
    }
    through >= rule.min_samples && through as f64 >= rule.fraction * looked as f64
}

/// (signed bearing offset of the beam from `bearing`, range) of the beam of `beams` (sorted by
/// bearing) nearest to `bearing`.
fn nearest(beams: &[(f64, f64)], bearing: f64, tolerance: f64) -> Option<(f64, f64)> {
    if beams.is_empty() {
        return None;
    }
    let n = beams.len();
    let i = beams.partition_point(|b| b.0 < bearing);
    [i % n, (i + n - 1) % n]
        .iter()
        .map(|&j| {
            let (b, r) = beams[j];
            (crate::geometry::wrap_angle(b - bearing), r)
        })
        .filter(|(d, _)| d.abs() <= tolerance)
        .min_by(|a, b| a.0.abs().total_cmp(&b.0.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two scanners 0.24 m apart; a box face 0.5 m to the robot's right seen by the rear one
    /// only, the front one's beams passing beside it to a wall 3 m away. Toward the face the
    /// index answers with the rear scanner's beam (the face), not the front one's (the wall).
    #[test]
    fn beams_are_followed_from_their_own_scanner() {
        let front = Point2::new(0.12, 0.0);
        let rear = Point2::new(-0.12, 0.0);
        let mut points = Vec::new();
        let mut origins = Vec::new();
        // The face: y = −0.5 for x in [−0.2, 0.0], from the rear scanner.
        for k in 0..=10 {
            points.push(Point2::new(-0.2 + 0.02 * f64::from(k), -0.5));
            origins.push(rear);
        }
        // The front scanner sees past the face's end, to y = −3, at bearings from it near −95°…−100°.
        for deg in [95.0f64, 97.0, 99.0, 101.0] {
            let t = (-deg).to_radians();
            let r = -3.0 / t.sin();
            points.push(front + nalgebra::Vector2::new(r * t.cos(), r * t.sin()));
            origins.push(front);
        }
        let index = BeamIndex::new(&points, &origins);
        let target = Point2::new(-0.1, -0.5);
        let hit = index.beam_toward(target, 1.5f64.to_radians()).expect("a beam toward the face");
        assert!((hit.range - hit.target_range).abs() < 0.05, "{hit:?}");
    }
}
