//! The scan points of one update indexed by bearing from the scanner that measured them
//! ([`BeamIndex`]), for "what does the beam toward this map point hit" queries of the drop rule.

use super::DropConfig;
use crate::geometry::{Line, Pose2, Segment};
use crate::map::SegmentExtent;
use nalgebra::{Point2, Vector2};

/// Points whose scanner origins lie within this distance are one scanner's, metres.
const SAME_ORIGIN: f64 = 1e-3;

/// The beams of one scanner: its origin (robot frame) and its beams sorted by bearing.
struct Scanner {
    origin: Point2<f64>,
    beams: Vec<Beam>,
}

/// One beam: the point it hit relative to its scanner and its [`pseudo_angle`] (the sort key:
/// the exact bearing and the range are computed only for the two beams beside a query).
#[derive(Clone, Copy)]
struct Beam {
    key: f64,
    d: Vector2<f64>,
}

/// A number in [0, 4) that grows with the direction's angle over [0, 2π), exactly where the angle
/// does (the position on the unit diamond |x| + |y| = 1): the order of bearings without `atan2`.
/// The zero vector gets 0.
fn pseudo_angle(d: Vector2<f64>) -> f64 {
    let l1 = d.x.abs() + d.y.abs();
    if l1 == 0.0 {
        return 0.0;
    }
    let t = d.y / l1;
    if d.x >= 0.0 {
        if d.y >= 0.0 {
            t
        } else {
            4.0 + t
        }
    } else {
        2.0 - t
    }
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
        let mut max_range2 = 0.0f64;
        // A scan's points come scanner by scanner: the last point's scanner is tried first.
        let mut last = 0;
        for (i, p) in points.iter().enumerate() {
            let origin = origins.get(i).copied().unwrap_or_else(Point2::origin);
            if !(p.x.is_finite() && p.y.is_finite() && origin.x.is_finite() && origin.y.is_finite()) {
                continue;
            }
            max_range2 = max_range2.max(p.coords.norm_squared());
            let same = |s: &Scanner| (s.origin - origin).norm_squared() <= SAME_ORIGIN * SAME_ORIGIN;
            let k = if scanners.get(last).is_some_and(same) {
                last
            } else if let Some(k) = scanners.iter().position(same) {
                k
            } else {
                scanners.push(Scanner { origin, beams: Vec::with_capacity(points.len() - i) });
                scanners.len() - 1
            };
            last = k;
            let d = p - scanners[k].origin;
            scanners[k].beams.push(Beam { key: pseudo_angle(d), d });
        }
        let max_range = max_range2.sqrt();
        for s in &mut scanners {
            sort_by_key_cyclic(&mut s.beams);
        }
        BeamIndex { scanners, max_range }
    }

    /// The largest distance of a point from the robot origin (0 without points).
    pub(crate) fn max_range(&self) -> f64 {
        self.max_range
    }

    /// The beam that points nearest in bearing at `target` (robot frame), of any scanner, if
    /// within `tolerance`: its bearing offset, its range, and the target's range, both from
    /// that scanner. The candidates (the two beams beside the target's bearing, of each scanner)
    /// are compared by the tangent of their offsets (cross over dot product): the bearings, two
    /// arctangents, are taken for the beam found only.
    pub(crate) fn beam_toward(&self, target: Point2<f64>, tolerance: f64) -> Option<BeamHit> {
        let max_tan = tolerance.min(std::f64::consts::FRAC_PI_2 - 1e-9).tan();
        let mut best: Option<(Candidate, &Scanner, Vector2<f64>)> = None;
        for s in &self.scanners {
            let d = target - s.origin;
            let Some(c) = nearest(&s.beams, d, max_tan) else { continue };
            if best.as_ref().is_none_or(|(b, _, _)| c.closer_than(b)) {
                best = Some((c, s, d));
            }
        }
        let (c, s, d) = best?;
        let bearing = d.y.atan2(d.x);
        let signed = crate::geometry::wrap_angle(c.beam.y.atan2(c.beam.x) - bearing);
        let target_range = d.norm();
        Some(BeamHit {
            offset: signed.abs(),
            range: c.beam.norm(),
            target_range,
            origin: s.origin,
            direction: d / target_range,
            bearing: bearing + signed,
        })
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

/// `beams` sorted by key, stably: a scanner's sweep comes in already sorted or rotated (one
/// descent, at the wrap of the bearings), which takes a rotation instead of a sort.
fn sort_by_key_cyclic(beams: &mut [Beam]) {
    let mut descents = (1..beams.len()).filter(|&i| beams[i].key < beams[i - 1].key);
    match (descents.next(), descents.next()) {
        (None, _) => {}
        (Some(i), None) if beams[beams.len() - 1].key < beams[0].key => beams.rotate_left(i),
        _ => beams.sort_by(|a, b| a.key.total_cmp(&b.key)),
    }
}

/// A beam beside a query direction `d`: its vector from the scanner, and the cross and dot
/// products of `d` with it (the offset's tangent is |cross| / dot).
#[derive(Clone, Copy)]
struct Candidate {
    beam: Vector2<f64>,
    cross: f64,
    dot: f64,
}

impl Candidate {
    /// A smaller bearing offset than `other`'s (both within 90° of their queries): |c₁|/d₁ <
    /// |c₂|/d₂ without the divisions.
    fn closer_than(&self, other: &Candidate) -> bool {
        self.cross.abs() * other.dot < other.cross.abs() * self.dot
    }
}

/// The beam of `beams` (sorted by [`pseudo_angle`]) nearest in bearing to the direction `d`,
/// if its offset's tangent is at most `max_tan` (an offset below 90°).
fn nearest(beams: &[Beam], d: Vector2<f64>, max_tan: f64) -> Option<Candidate> {
    if beams.is_empty() {
        return None;
    }
    let n = beams.len();
    let key = pseudo_angle(d);
    let i = beams.partition_point(|b| b.key < key);
    let mut best: Option<Candidate> = None;
    for j in [i % n, (i + n - 1) % n] {
        let beam = beams[j].d;
        let c = Candidate { beam, cross: d.x * beam.y - d.y * beam.x, dot: d.dot(&beam) };
        if c.dot > 0.0 && c.cross.abs() <= max_tan * c.dot && best.as_ref().is_none_or(|b| c.closer_than(b)) {
            best = Some(c);
        }
    }
    best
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

    /// The pseudo-angle orders directions as their angles over [0, 2π) do, all round the circle
    /// (the axes and the diagonals included).
    #[test]
    fn the_pseudo_angle_orders_directions_by_angle() {
        let mut last = -1.0;
        for k in 0..3600 {
            let a = f64::from(k) * std::f64::consts::TAU / 3600.0;
            let key = pseudo_angle(Vector2::new(a.cos(), a.sin()) * 2.5);
            assert!(key > last && (0.0..4.0).contains(&key), "angle {a}: {key} after {last}");
            last = key;
        }
        assert_eq!(pseudo_angle(Vector2::zeros()), 0.0);
    }

    /// The cyclic sort gives what a stable sort gives: sorted, rotated (ties included) and
    /// shuffled input.
    #[test]
    fn the_cyclic_sort_is_a_stable_sort() {
        let beam = |key: f64, tag: f64| Beam { key, d: Vector2::new(tag, 0.0) };
        let cases: [&[f64]; 6] =
            [&[0.1, 0.5, 0.5, 3.0], &[3.5, 3.9, 0.1, 0.1, 1.0], &[0.1, 3.9, 0.1], &[2.0, 1.0, 3.0, 0.5], &[], &[1.0]];
        for keys in cases {
            let mut got: Vec<Beam> = keys.iter().enumerate().map(|(i, &k)| beam(k, i as f64)).collect();
            let mut want = got.clone();
            want.sort_by(|a, b| a.key.total_cmp(&b.key));
            sort_by_key_cyclic(&mut got);
            let tags = |v: &[Beam]| v.iter().map(|b| b.d.x).collect::<Vec<_>>();
            assert_eq!(tags(&got), tags(&want), "keys {keys:?}");
        }
    }

    /// The nearest beam is found across the wrap of the bearings (−π/π and 0/2π alike).
    #[test]
    fn the_nearest_beam_is_found_across_the_wrap() {
        let origin = Point2::origin();
        for centre in [0.0f64, std::f64::consts::PI, -std::f64::consts::FRAC_PI_2] {
            let points: Vec<Point2<f64>> = [-2.0f64, 2.0, 6.0]
                .iter()
                .map(|deg| {
                    let a = centre + deg.to_radians();
                    Point2::new(3.0 * a.cos(), 3.0 * a.sin())
                })
                .collect();
            let index = BeamIndex::new(&points, &[origin; 3]);
            let toward = |deg: f64| {
                let a = centre + deg.to_radians();
                index.beam_toward(Point2::new(a.cos(), a.sin()), 1.5f64.to_radians())
            };
            let hit = toward(-1.0).expect("the beam at -2°");
            assert!((hit.offset - 1f64.to_radians()).abs() < 1e-9, "{hit:?}");
            let hit = toward(1.5).expect("the beam at 2°");
            assert!((hit.offset - 0.5f64.to_radians()).abs() < 1e-9, "{hit:?}");
            assert!(toward(4.0).is_none(), "no beam within 1.5° of 4°");
        }
    }
}
