//! A particle's map after its pose was sampled: the matched lines' 2×2 EKF updates
//! ([`fuse_observation`]) with their extents grown by the observed segment, new lines from
//! unmatched observations ([`new_line`]), corner links, merging of lines that became one wall
//! ([`merge_touched`]) and the drop rule for little-seen lines the scan sees through
//! ([`drop_seen_through`]), each the per-particle form of the EKF's rule (filter/maintenance.rs)
//! without cross-covariances: given the trajectory, the lines are independent.

use super::map::{LineMap, MapEntry};
use crate::features::LineObservation;
use crate::filter::{
    grow_by_pieces, new_line_extent, observation_model, seen_through, support_pieces, BeamIndex, DropConfig,
    MergeConfig,
};
use crate::geometry::{wrap_angle, Line, Pose2, Segment};
use crate::map::{flip_covariance, line_difference, LineId, SegmentExtent};
use nalgebra::{Matrix2, Point2};

/// A line estimate normalised to r ≥ 0, the covariance's α–r term flipped with it.
fn normalised(alpha: f64, r: f64, covariance: Matrix2<f64>) -> (Line, Matrix2<f64>) {
    let c = (covariance + covariance.transpose()) * 0.5;
    if r < 0.0 {
        (Line::new(alpha, r), flip_covariance(c))
    } else {
        (Line { alpha: wrap_angle(alpha), r }, c)
    }
}

/// The EKF update of one line (2×2) with an observation from a known pose:
/// S = H_l P Hₗᵀ + R, K = P H_lᵀ S⁻¹, l ← l + K ν, P ← (I − K H_l) P (I − K H_l)ᵀ + K R Kᵀ.
/// `None` when S is singular or the result is not finite.
pub(crate) fn fuse_observation(entry: &MapEntry, pose: Pose2, obs: &LineObservation) -> Option<(Line, Matrix2<f64>)> {
    let m = observation_model(pose, entry.line, obs.line, obs.covariance);
    let s = m.h_line * entry.covariance * m.h_line.transpose() + m.noise;
    let s_inv = ((s + s.transpose()) * 0.5).try_inverse()?;
    let gain = entry.covariance * m.h_line.transpose() * s_inv;
    let step = gain * m.innovation;
    let i_kh = Matrix2::identity() - gain * m.h_line;
    let p = i_kh * entry.covariance * i_kh.transpose() + gain * m.noise * gain.transpose();
    let (line, p) = normalised(entry.line.alpha + step[0], entry.line.r + step[1], p);
    (line.alpha.is_finite() && line.r.is_finite() && p.iter().all(|v| v.is_finite())).then_some((line, p))
}

/// The extent of `entry` grown by an observed segment (its supporting points where known).
pub(crate) fn grow_extent(
    entry: &MapEntry,
    pose: Pose2,
    obs: &LineObservation,
    support: &[Point2<f64>],
    max_gap: f64,
    max_cut: f64,
) -> Segment {
    let known = entry.extent();
    let grown = match support_pieces(support, entry.line, pose, max_gap, max_cut) {
        Some(pieces) => grow_by_pieces(known, &pieces, max_gap),
        None => known.union(SegmentExtent::of_points(
            entry.line,
            pose.transform_point(obs.endpoints[0]),
            pose.transform_point(obs.endpoints[1]),
        )),
    };
    grown.endpoints(entry.line)
}

/// A new map line from an observation seen from a known pose: the line moved into the map,
/// with covariance J R Jᵀ (J = ∂ line_in_map / ∂ line_in_robot, [`Line::to_parent`]), over the
/// longest stretch its supporting points cover.
pub(crate) fn new_line(
    pose: Pose2,
    obs: &LineObservation,
    support: &[Point2<f64>],
    max_gap: f64,
    max_cut: f64,
    step: u64,
) -> MapEntry {
    let (line, jac) = obs.line.to_parent(pose);
    let c = jac.wrt_line * obs.covariance * jac.wrt_line.transpose();
    let extent = new_line_extent(support, line, pose, obs, max_gap, max_cut);
    MapEntry::new(line, (c + c.transpose()) * 0.5, extent.endpoints(line), step)
}

/// Links `a` and `b` (both must be in the map).
pub(crate) fn link(map: &mut LineMap, a: LineId, b: LineId) {
    if a == b {
        return;
    }
    for (x, y) in [(a, b), (b, a)] {
        if let Some(e) = map.get(x) {
            if !e.links.contains(&y) {
                let mut e = e.clone();
                e.links.push(y);
                map.insert(x, e);
            }
        }
    }
}

/// The bounding boxes of two segments, grown by `reach`, overlap.
fn segments_near(a: Segment, b: Segment, reach: f64) -> bool {
    let lo = |s: Segment| Point2::new(s[0].x.min(s[1].x), s[0].y.min(s[1].y));
    let hi = |s: Segment| Point2::new(s[0].x.max(s[1].x), s[0].y.max(s[1].y));
    let (alo, ahi, blo, bhi) = (lo(a), hi(a), lo(b), hi(b));
    alo.x - reach <= bhi.x && blo.x - reach <= ahi.x && alo.y - reach <= bhi.y && blo.y - reach <= ahi.y
}

/// The EKF's same-wall test (filter/maintenance.rs) on two independent estimates: angle and
/// distance guards, extents at most [`MergeConfig::max_gap`] apart, then the closeness rule or
/// the χ²(2) test of the difference with covariance P_a + P_b.
fn same_wall(a: &MapEntry, b: &MapEntry, config: &MergeConfig, gate: f64) -> bool {
    let (d, flipped) = line_difference(a.line, b.line);
    if d[0].abs() > config.max_angle
        || b.segment.iter().any(|p| a.line.signed_distance(*p).abs() > config.max_distance)
        || a.segment.iter().any(|p| b.line.signed_distance(*p).abs() > config.max_distance)
        || a.extent().gap(SegmentExtent::of_points(a.line, b.segment[0], b.segment[1])) > config.max_gap
    {
        return false;
    }
    if d[0].abs() <= config.close_angle
        && b.segment.iter().all(|p| a.line.signed_distance(*p).abs() <= config.close_distance)
        && a.segment.iter().all(|p| b.line.signed_distance(*p).abs() <= config.close_distance)
    {
        return true;
    }
    let cb = if flipped { flip_covariance(b.covariance) } else { b.covariance };
    let c = a.covariance + cb;
    let c = (c + c.transpose()) * 0.5;
    c.try_inverse().is_some_and(|inv| d.dot(&(inv * d)) <= gate)
}

/// `drop` fused into `keep` as two independent estimates of one wall (information-weighted
/// mean), with the union of extents, summed counts and both links.
fn fused(keep: &MapEntry, drop: &MapEntry) -> Option<MapEntry> {
    let (difference, flipped) = line_difference(keep.line, drop.line);
    let cd = if flipped { flip_covariance(drop.covariance) } else { drop.covariance };
    let gain = keep.covariance * (keep.covariance + cd).try_inverse()?;
    let step = gain * (-difference);
    let i_k = Matrix2::identity() - gain;
    let c = i_k * keep.covariance * i_k.transpose() + gain * cd * gain.transpose();
    let (line, c) = normalised(keep.line.alpha + step[0], keep.line.r + step[1], c);
    if !(line.alpha.is_finite() && line.r.is_finite()) {
        return None;
    }
    let mut out = keep.clone();
    let union = keep.extent().union(SegmentExtent::of_points(keep.line, drop.segment[0], drop.segment[1]));
    out.segment = union.endpoints(keep.line);
    out.set_line(line, c);
    out.observations += drop.observations;
    out.created_step = keep.created_step.min(drop.created_step);
    out.last_seen_step = keep.last_seen_step.max(drop.last_seen_step);
    for l in &drop.links {
        if !out.links.contains(l) {
            out.links.push(*l);
        }
    }
    Some(out)
}

/// Merges each touched line with a line that became the same wall; returns the merges as
/// (kept, removed). The line with more observations (the older on a tie) is kept; links to
/// the removed line pass to the kept one.
pub(crate) fn merge_touched(
    map: &mut LineMap,
    touched: &[LineId],
    config: &MergeConfig,
    gate: f64,
    scratch: &mut Vec<LineId>,
) -> Vec<(LineId, LineId)> {
    let mut merges = Vec::new();
    let mut queue: Vec<LineId> = touched.to_vec();
    queue.sort_unstable();
    queue.dedup();
    let reach = config.max_gap + config.max_distance;
    while let Some(id) = queue.pop() {
        let Some(a) = map.get(id) else { continue };
        map.near(a.segment, reach, scratch);
        let partner = scratch.iter().copied().find(|&o| {
            o != id
                && map
                    .get(o)
                    .is_some_and(|b| segments_near(a.segment, b.segment, reach) && same_wall(a, b, config, gate))
        });
        let Some(other) = partner else { continue };
        let (ea, eb) = (a.clone(), map.get(other).cloned().unwrap_or_else(|| a.clone()));
        let a_wins = ea.observations > eb.observations || (ea.observations == eb.observations && id < other);
        let ((keep_id, keep), (drop_id, drop)) = if a_wins { ((id, ea), (other, eb)) } else { ((other, eb), (id, ea)) };
        let Some(mut merged) = fused(&keep, &drop) else { continue };
        merged.links.retain(|&l| l != keep_id && l != drop_id);
        let relinked: Vec<LineId> = drop.links.clone();
        map.remove(drop_id);
        map.insert(keep_id, merged);
        for l in relinked {
            if let Some(e) = map.get(l) {
                let mut e = e.clone();
                e.links.retain(|&x| x != drop_id);
                if l != keep_id && !e.links.contains(&keep_id) {
                    e.links.push(keep_id);
                }
                map.insert(l, e);
            }
        }
        merges.push((keep_id, drop_id));
        queue.push(keep_id);
    }
    merges
}

/// The drop rule of [`DropConfig`]: a young line not matched in this update is removed when at
/// least [`DropConfig::min_samples`] and [`DropConfig::fraction`] of its sample points that a
/// beam points at are contradicted: seen through (the beam's hit lies farther by more than
/// [`DropConfig::margin`]), or hit within the margin but within `explain_distance`
/// ([`MergeConfig::duplicate_distance`]) of a better-observed line, nearer to it than to the
/// suspect. Returns the removed ids.
#[allow(clippy::too_many_arguments)]
pub(crate) fn drop_seen_through(
    map: &mut LineMap,
    pose: Pose2,
    beams: &BeamIndex,
    max_range: f64,
    step: u64,
    config: &DropConfig,
    explain_distance: f64,
    scratch: &mut Vec<LineId>,
) -> Vec<LineId> {
    let suspects: Vec<LineId> = map
        .young()
        .filter(|id| {
            map.get(*id).is_some_and(|e| {
                e.last_seen_step < step
                    && e.observations <= config.max_observations
                    && Segment::new(
                        pose.inverse_transform_point(e.segment[0]),
                        pose.inverse_transform_point(e.segment[1]),
                    )
                    .distance_to_point(Point2::origin())
                        < max_range
            })
        })
        .collect();
    let mut removed = Vec::new();
    for id in suspects {
        let Some(e) = map.get(id) else { continue };
        let [p, q] = e.segment.points();
        // Better-observed lines near the suspect that could explain its scan points.
        let mut explainers: Vec<(Line, SegmentExtent)> = Vec::new();
        if explain_distance > 0.0 {
            map.near(e.segment, config.margin + explain_distance, scratch);
            for &o in scratch.iter() {
                if let Some(f) = map.get(o) {
                    if o != id && f.observations > e.observations {
                        explainers.push((f.line, f.extent()));
                    }
                }
            }
        }
        if seen_through(beams, pose, Segment::new(p, q), e.line, &explainers, config, explain_distance) {
            let links = e.links.clone();
            map.remove(id);
            for l in links {
                if let Some(other) = map.get(l) {
                    let mut other = other.clone();
                    other.links.retain(|&x| x != id);
                    map.insert(l, other);
                }
            }
            removed.push(id);
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The new-line covariance J R Jᵀ uses J = ∂(line in map)/∂(line in robot): checked against
    /// central finite differences of [`Line::to_parent`], in both sign branches of r.
    #[test]
    fn new_line_jacobian_matches_finite_differences() {
        for (pose, line) in [
            (Pose2::new(1.0, -0.5, 0.7), Line::new(0.3, 2.0)),
            (Pose2::new(3.0, 2.0, -2.0), Line::new(2.5, 0.4)),
            (Pose2::new(-1.0, 0.3, 0.1), Line::new(-1.2, 0.05)),
        ] {
            let (_, jac) = line.to_parent(pose);
            let h = 1e-6;
            for k in 0..2 {
                let mut up = [line.alpha, line.r];
                let mut down = up;
                up[k] += h;
                down[k] -= h;
                let f = |v: [f64; 2]| Line { alpha: v[0], r: v[1] }.to_parent(pose).0;
                let (a, b) = (f(up), f(down));
                let numeric = nalgebra::Vector2::new(wrap_angle(a.alpha - b.alpha), a.r - b.r) / (2.0 * h);
                let analytic = jac.wrt_line.column(k).into_owned();
                assert!((numeric - analytic).norm() < 1e-6, "column {k}: numeric {numeric:?} analytic {analytic:?}");
            }
        }
    }

    /// A line seen 100 times from known poses converges to the wall, its covariance stays
    /// symmetric positive definite and shrinks.
    #[test]
    fn repeated_fusion_converges_and_stays_positive_definite() {
        let wall = Line::new(0.4, 3.0);
        let pose = Pose2::new(0.5, 0.2, 0.3);
        let (z, _) = wall.to_child(pose);
        let obs = LineObservation {
            line: Line::new(z.alpha + 0.01, z.r - 0.02),
            covariance: Matrix2::new(1e-4, 1e-5, 1e-5, 4e-4),
            endpoints: Segment::new(Point2::new(z.r, -1.0), Point2::new(z.r, 1.0)),
            num_points: 30,
        };
        let mut e = new_line(pose, &obs, &[], 0.25, 0.5, 0);
        let exact = LineObservation { line: z, ..obs };
        for _ in 0..100 {
            let (line, c) = fuse_observation(&e, pose, &exact).unwrap();
            e.set_line(line, c);
        }
        assert!(
            (wrap_angle(e.line.alpha - wall.alpha)).abs() < 2e-3 && (e.line.r - wall.r).abs() < 5e-3,
            "{:?}",
            e.line
        );
        assert!((e.covariance - e.covariance.transpose()).amax() < 1e-18);
        assert!(e.covariance.symmetric_eigen().eigenvalues.min() > 0.0);
        assert!(e.covariance[(1, 1)] < 1e-5, "{}", e.covariance);
    }
}
