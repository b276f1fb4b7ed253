//! Map maintenance (step 4 of [`Slam::update`]): new lines from unmatched observations, corner
//! links, merging of lines that became the same wall and removal of worse duplicates, the drop
//! rule for lines the scan sees through, and the map changes of the update
//! ([`MapChange`](super::MapChange)). Also the helpers that grow a map segment only over the
//! stretches its scan points cover.

use super::beams::{seen_through, BeamIndex};
use super::{DropConfig, EkfSlam, MapChange, RejectReason, UpdateReport, VERTEX_BRIDGE_MIN_OFFSET};
use crate::features::{Extraction, LineObservation};
use crate::geometry::{Line, Pose2, Segment};
use crate::map::{line_difference, Feature, LineId, MapLine, SegmentExtent};
use nalgebra::{Matrix2, Point2, Vector2};
use std::collections::HashSet;

impl EkfSlam {
    /// Appends [`MapChange::Updated`] for every line that existed before the update, still
    /// exists and whose state differs (bit for bit) from `before`.
    pub(super) fn report_updated(&self, before: &[MapLine], report: &mut UpdateReport) {
        for old in before {
            let Some(slot) = self.slot_of(old.id) else { continue };
            let f = &self.features[slot];
            let line = self.estimator.line(slot);
            let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
            let unchanged = f.observations == old.observations
                && same(line.alpha, old.line.alpha)
                && same(line.r, old.line.r)
                && f.segment.iter().zip(&old.segment).all(|(p, q)| same(p.x, q.x) && same(p.y, q.y))
                && self.estimator.line_covariance(slot).iter().zip(old.covariance.iter()).all(|(a, b)| same(*a, *b));
            if !unchanged {
                report.changes.push(MapChange::Updated(old.id));
            }
        }
    }

    /// Unmatched, long enough observations become new lines (state augmentation).
    pub(super) fn create_lines(
        &mut self,
        segments: &[LineObservation],
        support: &[Vec<Point2<f64>>],
        report: &mut UpdateReport,
        touched: &mut Vec<LineId>,
    ) {
        let mut new = Vec::new();
        for out in &mut report.observations {
            let creates = matches!(
                out.rejected,
                Some(RejectReason::NoCandidate | RejectReason::OutsideGate { .. } | RejectReason::NoOverlap { .. })
            );
            if !creates {
                continue;
            }
            let obs = &segments[out.index];
            if obs.length() < self.config.new_lines.min_length {
                out.rejected = Some(RejectReason::TooShort);
                continue;
            }
            new.push(out.index);
        }
        if new.is_empty() {
            return;
        }
        let first_slot = self.features.len();
        let batch: Vec<(Line, Matrix2<f64>)> =
            new.iter().map(|&i| (segments[i].line, segments[i].covariance)).collect();
        self.estimator.add_lines(&batch);
        let pose = self.estimator.pose();
        for (k, &i) in new.iter().enumerate() {
            let line = self.estimator.line(first_slot + k);
            let obs = &segments[i];
            let gating = &self.config.gating;
            let extent = new_line_extent(&support[i], line, pose, obs, gating.max_gap, gating.max_support_gap);
            let id = LineId(self.next_id);
            self.next_id += 1;
            self.features.push(Feature {
                id,
                segment: extent.endpoints(line),
                observations: 1,
                created_step: self.step,
                last_seen_step: self.step,
                contradicted: 0,
            });
            report.observations[i].created = Some(id);
            report.new_lines.push(id);
            report.changes.push(MapChange::Created(id));
            touched.push(id);
        }
    }

    /// Corners between two segments that both ended up in map lines link those lines.
    pub(super) fn record_corner_links(&mut self, extraction: &Extraction, report: &UpdateReport) {
        let line_of = |i: usize| report.observations.get(i).and_then(|o| o.matched.or(o.created));
        for corner in &extraction.corners {
            if let (Some(a), Some(b)) = (line_of(corner.first), line_of(corner.second)) {
                if a != b {
                    self.corner_links.insert((a.min(b), a.max(b)));
                }
            }
        }
    }

    /// Merges lines touched in this update with any line that became the same wall: the
    /// angle and distance guards, extents that overlap or leave at most
    /// [`MergeConfig::max_gap`], and either the χ²(2) test on the difference of the two
    /// estimates at [`MergeConfig::probability`] or the closeness rule of
    /// [`MergeConfig::close_angle`]. The χ² test passes with the difference's full
    /// covariance (cross term included) or with the two marginals alone: a duplicate is born
    /// when the filter was overconfident, and the same overconfidence in the cross term would
    /// otherwise keep it alive. The line with more
    /// observations (the older on a tie) is kept.
    pub(super) fn merge_touched(&mut self, touched: &[LineId], report: &mut UpdateReport) {
        let mut queue: Vec<LineId> = touched.to_vec();
        queue.sort();
        queue.dedup();
        while let Some(id) = queue.pop() {
            let Some(a) = self.slot_of(id) else { continue };
            // Both rules need a point of one segment within max_merge_gap along and
            // max_merge_distance (or duplicate_distance) across of the other: a cheap box test
            // first.
            let reach =
                self.config.merge.max_gap + self.config.merge.max_distance.max(self.config.merge.duplicate_distance);
            let near = |b: usize| segments_near(self.features[a].segment, self.features[b].segment, reach);
            let partner = (0..self.features.len())
                .find(|&b| b != a && near(b) && (self.same_wall(a, b) || self.duplicate(a, b) || self.duplicate(b, a)));
            let Some(b) = partner else { continue };
            if !self.same_wall(a, b) {
                // The duplicate rule: the less observed line goes.
                let (keep, drop) = if self.duplicate(a, b) { (a, b) } else { (b, a) };
                let (keep_id, drop_id) = (self.features[keep].id, self.features[drop].id);
                self.estimator.remove_line(drop);
                self.features.remove(drop);
                self.relabel_links(drop_id, keep_id);
                report.removed.push(drop_id);
                report.changes.push(MapChange::Dropped(drop_id));
                queue.push(keep_id);
                continue;
            }
            let (fa, fb) = (&self.features[a], &self.features[b]);
            let a_wins = fa.observations > fb.observations || (fa.observations == fb.observations && fa.id < fb.id);
            let (keep, drop) = if a_wins { (a, b) } else { (b, a) };
            let (keep_id, drop_id) = (self.features[keep].id, self.features[drop].id);
            let drop_feature = self.features[drop].clone();
            if self.estimator.merge_lines(keep, drop).is_err() {
                continue;
            }
            self.features.remove(drop);
            let keep = self.slot_of(keep_id).unwrap_or(keep);
            // The merge moved correlated lines: re-project every extent.
            for slot in 0..self.features.len() {
                let line = self.estimator.line(slot);
                self.features[slot].reproject(line);
            }
            let line = self.estimator.line(keep);
            let f = &mut self.features[keep];
            let union = f.extent(line).union(drop_feature.extent(line));
            f.segment = union.endpoints(line);
            f.observations += drop_feature.observations;
            f.last_seen_step = f.last_seen_step.max(drop_feature.last_seen_step);
            f.created_step = f.created_step.min(drop_feature.created_step);
            f.contradicted = 0;
            self.relabel_links(drop_id, keep_id);
            report.merged.push((keep_id, drop_id));
            report.changes.push(MapChange::Merged { from: drop_id, into: keep_id });
            queue.push(keep_id);
        }
    }

    /// Removes the line in `slot` from the state, with its corner links, and reports it
    /// dropped.
    fn remove_line(&mut self, slot: usize, report: &mut UpdateReport) {
        let id = self.features[slot].id;
        self.estimator.remove_line(slot);
        self.features.remove(slot);
        self.corner_links.retain(|&(a, b)| a != id && b != id);
        report.removed.push(id);
        report.changes.push(MapChange::Dropped(id));
    }

    /// The vertex-bridge rule of [`MergeConfig::vertex_bridge_max_turn`] for the lines touched
    /// in this update and those near them: each such line spanned by two others goes.
    pub(super) fn drop_vertex_bridges(&mut self, touched: &[LineId], report: &mut UpdateReport) {
        let max_turn = self.config.merge.vertex_bridge_max_turn;
        if max_turn.is_nan() || max_turn <= 2.0 * VERTEX_BRIDGE_MIN_OFFSET || self.features.len() < 3 {
            return;
        }
        let reach = self.config.merge.max_gap + self.config.merge.duplicate_distance;
        let mut suspects: Vec<LineId> = Vec::new();
        for id in touched {
            let Some(a) = self.slot_of(*id) else { continue };
            suspects.push(*id);
            let near = (0..self.features.len())
                .filter(|&b| b != a && segments_near(self.features[a].segment, self.features[b].segment, reach));
            suspects.extend(near.map(|b| self.features[b].id));
        }
        suspects.sort();
        suspects.dedup();
        for id in suspects {
            let Some(slot) = self.slot_of(id) else { continue };
            if !self.bridges_a_vertex(slot, max_turn, reach) {
                continue;
            }
            self.remove_line(slot, report);
        }
    }

    /// Whether the line in `slot` is spanned by two other lines as the vertex-bridge rule says
    /// ([`MergeConfig::vertex_bridge_max_turn`]); `reach`: how near (bounding boxes) the two
    /// faces must be.
    fn bridges_a_vertex(&self, slot: usize, max_turn: f64, reach: f64) -> bool {
        let tolerance = self.config.merge.duplicate_distance;
        let max_gap = self.config.merge.max_gap;
        let bridge = self.estimator.line(slot);
        let undirected = |a: Line, b: Line| line_difference(a, b).0[0].abs();
        // Candidate faces: near lines that turn from the bridge by less than the limit and by
        // at least the offset (a line closer than that, a collinear piece of the same wall, is
        // no face). Two at least, or no trigonometry is spent on the bridge's ends.
        let candidates: Vec<(usize, Line, f64)> = (0..self.features.len())
            .filter(|&other| {
                other != slot && segments_near(self.features[slot].segment, self.features[other].segment, reach)
            })
            .map(|other| {
                let line = self.estimator.line(other);
                (other, line, undirected(bridge, line))
            })
            .filter(|&(_, _, off)| off < max_turn && off >= VERTEX_BRIDGE_MIN_OFFSET)
            .collect();
        if candidates.len() < 2 {
            return false;
        }
        let extent = self.features[slot].extent(bridge);
        let ends = [bridge.point_at(extent.start), bridge.point_at(extent.end)];
        // The candidates through each of the bridge's ends: (slot, line, offset from the bridge).
        let mut faces: [Vec<(usize, Line, f64)>; 2] = [Vec::new(), Vec::new()];
        for &(other, line, off) in &candidates {
            for (k, end) in ends.iter().enumerate() {
                if line.signed_distance(*end).abs() <= tolerance {
                    faces[k].push((other, line, off));
                }
            }
        }
        for &(a, la, off_a) in &faces[0] {
            for &(b, lb, off_b) in &faces[1] {
                // The bridge's direction lies between the faces'.
                let turn = undirected(la, lb);
                if a == b || turn > max_turn || off_a >= turn || off_b >= turn {
                    continue;
                }
                // The vertex: inside the bridge, near its line, and each face covering its side.
                let Some((vertex, _)) = la.intersection(lb) else { continue };
                let s = bridge.abscissa(vertex);
                if bridge.signed_distance(vertex).abs() > tolerance || s <= extent.start || s >= extent.end {
                    continue;
                }
                let (ea, eb) = (self.features[a].extent(bridge), self.features[b].extent(bridge));
                let covers_start = ea.start <= extent.start + max_gap && ea.end >= s - max_gap;
                let covers_end = eb.end >= extent.end - max_gap && eb.start <= s + max_gap;
                if covers_start && covers_end {
                    return true;
                }
            }
        }
        false
    }

    /// The duplicate rule of [`MergeConfig::duplicate_distance`]: `b` is a worse estimate of
    /// the wall of `a`.
    fn duplicate(&self, a: usize, b: usize) -> bool {
        let (fa, fb) = (&self.features[a], &self.features[b]);
        let tolerance = self.config.merge.duplicate_distance;
        if fb.observations >= fa.observations || tolerance <= 0.0 {
            return false;
        }
        let (la, lb) = (self.estimator.line(a), self.estimator.line(b));
        if line_difference(la, lb).0[0].abs() > self.config.merge.max_angle
            || fb.segment.iter().any(|p| la.signed_distance(*p).abs() > tolerance)
        {
            return false;
        }
        let (known, other) = (fa.extent(la), fb.extent(la));
        other.start >= known.start - self.config.merge.max_gap && other.end <= known.end + self.config.merge.max_gap
    }

    fn same_wall(&self, a: usize, b: usize) -> bool {
        let (la, lb) = (self.estimator.line(a), self.estimator.line(b));
        let (d, flipped) = line_difference(la, lb);
        if d[0].abs() > self.config.merge.max_angle {
            return false;
        }
        let (fa, fb) = (&self.features[a], &self.features[b]);
        if fb.segment.iter().any(|p| la.signed_distance(*p).abs() > self.config.merge.max_distance)
            || fa.segment.iter().any(|p| lb.signed_distance(*p).abs() > self.config.merge.max_distance)
        {
            return false;
        }
        if fa.extent(la).gap(fb.extent(la)) > self.config.merge.max_gap {
            return false;
        }
        // A line created in this update from an observation that the gate refused against the
        // other line must pass the joint test (its covariance holds the observation's noise and
        // the pose correlation); the closeness rule and the marginal test, meant for two
        // long-lived estimates, would undo the gate's decision.
        let fresh =
            self.config.merge.new_line_joint_test && (fa.created_step == self.step || fb.created_step == self.step);
        if !fresh
            && d[0].abs() <= self.config.merge.close_angle
            && fb.segment.iter().all(|p| la.signed_distance(*p).abs() <= self.config.merge.close_distance)
            && fa.segment.iter().all(|p| lb.signed_distance(*p).abs() <= self.config.merge.close_distance)
        {
            return true;
        }
        // ∂d/∂l_b: −I, or −diag(1, −1) when l_b was flipped.
        let g = if flipped { Matrix2::new(-1.0, 0.0, 0.0, 1.0) } else { -Matrix2::identity() };
        let p_ab = self.estimator.line_line_covariance(a, b);
        let marginal = self.estimator.line_covariance(a) + g * self.estimator.line_covariance(b) * g.transpose();
        let joint = marginal + p_ab * g.transpose() + g * p_ab.transpose();
        let passes = |c: Matrix2<f64>| {
            let c = (c + c.transpose()) * 0.5;
            c.try_inverse().is_some_and(|inv| d.dot(&(inv * d)) <= self.merge_gate)
        };
        passes(joint) || (!fresh && passes(marginal))
    }

    fn relabel_links(&mut self, from: LineId, to: LineId) {
        let links = std::mem::take(&mut self.corner_links);
        self.corner_links = links
            .into_iter()
            .filter_map(|(a, b)| {
                let a = if a == from { to } else { a };
                let b = if b == from { to } else { b };
                (a != b).then(|| (a.min(b), a.max(b)))
            })
            .collect();
    }

    /// The drop rule of [`DropConfig`]: lines seen at most `max_observations` times go at the
    /// first update that sees through them, lines seen up to `max_observations_repeated` times
    /// after `repeat` such updates of a healthy association since their last match.
    /// `beams` is the update's scan index, built here if not yet (and kept for the end trim).
    pub(super) fn drop_contradicted(
        &mut self,
        extraction: &Extraction,
        report: &mut UpdateReport,
        beams: &mut Option<BeamIndex>,
    ) {
        let rule = self.config.drop;
        if extraction.points.is_empty() {
            return;
        }
        let healthy = report.healthy();
        let limit =
            if healthy { rule.max_observations.max(rule.max_observations_repeated) } else { rule.max_observations };
        if limit == 0 {
            return;
        }
        let suspects: Vec<LineId> = self
            .features
            .iter()
            .filter(|f| f.observations <= limit && f.last_seen_step < self.step)
            .map(|f| f.id)
            .collect();
        if suspects.is_empty() {
            return;
        }
        let beams = beams.get_or_insert_with(|| BeamIndex::new(&extraction.points, &extraction.origins));
        let pose = self.estimator.pose();
        let robot = Point2::new(pose.x, pose.y);
        let matched_now: HashSet<LineId> = report.observations.iter().filter_map(|o| o.matched).collect();
        for id in suspects {
            if matched_now.contains(&id) {
                continue;
            }
            let Some(slot) = self.slot_of(id) else {
                continue;
            };
            // No beam reaches a segment farther than the farthest hit by more than the margin.
            if self.features[slot].segment.distance_to_point(robot) > beams.max_range() + rule.margin {
                continue;
            }
            if !self.contradicted(slot, beams, pose) {
                continue;
            }
            let f = &mut self.features[slot];
            let gone = f.observations <= rule.max_observations || {
                f.contradicted += 1;
                f.contradicted >= rule.repeat
            };
            if gone {
                self.remove_line(slot, report);
            }
        }
    }

    /// [`DropConfig::end_trim`]: trims each map segment's ends back over the stretch, from the
    /// tip inward, where beams pass through it.
    /// `beams` is the update's scan index, built here if the drop rule did not.
    pub(super) fn trim_seen_through_ends(
        &mut self,
        extraction: &Extraction,
        report: &UpdateReport,
        beams: &mut Option<BeamIndex>,
    ) {
        let rule = self.config.drop;
        if rule.end_trim.is_nan() || rule.end_trim <= 0.0 || extraction.points.is_empty() {
            return;
        }
        if !report.healthy() {
            return;
        }
        let beams = beams.get_or_insert_with(|| BeamIndex::new(&extraction.points, &extraction.origins));
        let pose = self.estimator.pose();
        let robot = Point2::new(pose.x, pose.y);
        for slot in 0..self.features.len() {
            let f = &self.features[slot];
            if f.observations < END_TRIM_MIN_OBSERVATIONS
                || f.segment.distance_to_point(robot) > beams.max_range() + rule.margin
            {
                continue;
            }
            let line = self.estimator.line(slot);
            let extent = f.extent(line);
            let room = (extent.length() - END_TRIM_KEEP).min(rule.end_trim);
            if room <= 0.0 {
                continue;
            }
            let from_start = seen_through_from_tip(beams, pose, line, extent.start, 1.0, room, rule.margin);
            let from_end = seen_through_from_tip(beams, pose, line, extent.end, -1.0, room, rule.margin);
            if from_start + from_end <= 0.0 || from_start + from_end > extent.length() - END_TRIM_KEEP {
                continue;
            }
            let trimmed = SegmentExtent { start: extent.start + from_start, end: extent.end - from_end };
            self.features[slot].segment = trimmed.endpoints(line);
        }
    }

    /// The contradiction test of [`DropConfig`] for the line in `slot` against the scan seen
    /// from `pose` ([`seen_through`]). Lines of the first rule (seen at most `max_observations`
    /// times) also count hits that a better-observed line near them explains; lines of the
    /// repeated rule only beams that pass through them: the far face of a small box seen from
    /// behind has its near face's hits within the margin, and they must not erase it.
    fn contradicted(&self, slot: usize, beams: &BeamIndex, pose: Pose2) -> bool {
        let rule = self.config.drop;
        let [p, q] = self.features[slot].segment.points();
        let suspect_line = self.estimator.line(slot);
        let young = self.features[slot].observations <= rule.max_observations;
        let explain_distance = if young { self.config.merge.duplicate_distance } else { 0.0 };
        // Better-observed segments near the suspect that could explain its scan points.
        let reach = rule.margin + explain_distance;
        let explainers: Vec<(Line, SegmentExtent)> = if explain_distance > 0.0 {
            (0..self.features.len())
                .filter(|&o| {
                    let f = &self.features[o];
                    o != slot
                        && f.observations > self.features[slot].observations
                        && segments_near(f.segment, Segment::new(p, q), reach)
                })
                .map(|o| {
                    let line = self.estimator.line(o);
                    (line, self.features[o].extent(line))
                })
                .collect()
        } else {
            Vec::new()
        };
        let rule = if young { rule } else { DropConfig { fraction: rule.repeated_fraction, ..rule } };
        seen_through(beams, pose, Segment::new(p, q), suspect_line, &explainers, &rule, explain_distance)
    }
}

/// Map lines seen fewer times keep their ends ([`DropConfig::end_trim`]).
const END_TRIM_MIN_OBSERVATIONS: u32 = 10;
/// No end trim leaves less segment than this, metres.
const END_TRIM_KEEP: f64 = 0.3;
/// Step of the end trim's samples, metres.
const END_TRIM_STEP: f64 = 0.02;
/// Beams crossing the line at more than this incidence say nothing to the end trim (cosine).
const END_TRIM_MIN_COS: f64 = std::f64::consts::FRAC_1_SQRT_2;
/// Samples whose beams cross the trimmed stretch needed for a trim.
const END_TRIM_MIN_CROSSINGS: usize = 3;

/// How far (metres, at most `max`) from the tip at abscissa `tip` on `line`, going in
/// `direction` (±1 along the line), the scan `beams` (seen from `pose`) shows the segment is not
/// there: walking samples inward from the tip, the beam nearest in bearing to each crosses the
/// line between the tip and `max` inward and returns from beyond the crossing by more than
/// `margin`. The walk stops at the first beam that returns at its crossing or nearer (the
/// segment, or something in front of it), at a sample no beam points at, and at one seen beyond
/// 78° of incidence.
fn seen_through_from_tip(
    beams: &BeamIndex,
    pose: Pose2,
    line: Line,
    tip: f64,
    direction: f64,
    max: f64,
    margin: f64,
) -> f64 {
    let normal_in_robot = pose.rotation().transpose() * line.normal();
    let r_in_robot = line.r - line.normal().dot(&Vector2::new(pose.x, pose.y));
    let mut through = 0.0f64;
    let mut crossings = 0;
    let mut s = 0.0;
    while s <= max {
        let sample = pose.inverse_transform_point(line.point_at(tip + direction * s));
        let Some(hit) = beams.beam_toward(sample, 1.5f64.to_radians()) else { break };
        let beam = hit.beam_direction();
        let cos = beam.dot(&normal_in_robot);
        if cos.abs() < END_TRIM_MIN_COS || hit.target_range < 0.1 {
            break;
        }
        // Where the beam crosses the line, and how far inward from the tip that is.
        let t = (r_in_robot - normal_in_robot.dot(&hit.origin.coords)) / cos;
        if t <= 0.0 || hit.range <= t + margin {
            break;
        }
        let crossing = line.abscissa(pose.transform_point(hit.origin + beam * t));
        let inward = (crossing - tip) * direction;
        if (0.0..=max).contains(&inward) {
            through = through.max(inward);
            crossings += 1;
        }
        s += END_TRIM_STEP;
    }
    if crossings >= END_TRIM_MIN_CROSSINGS {
        through
    } else {
        0.0
    }
}

/// The bounding boxes of two segments, grown by `reach`, overlap.
fn segments_near(a: Segment, b: Segment, reach: f64) -> bool {
    let lo = |s: Segment| Point2::new(s[0].x.min(s[1].x), s[0].y.min(s[1].y));
    let hi = |s: Segment| Point2::new(s[0].x.max(s[1].x), s[0].y.max(s[1].y));
    let (alo, ahi, blo, bhi) = (lo(a), hi(a), lo(b), hi(b));
    alo.x - reach <= bhi.x && blo.x - reach <= ahi.x && alo.y - reach <= bhi.y && blo.y - reach <= ahi.y
}

/// The scan points supporting each extracted segment (robot frame), from
/// [`Extraction::point_segment`]; empty lists when the extraction did not label its points.
pub(crate) fn support_points(extraction: &Extraction) -> Vec<Vec<Point2<f64>>> {
    // Count first so that each list is allocated once at its final size.
    let mut counts = vec![0usize; extraction.segments.len()];
    for label in extraction.point_segment.iter().take(extraction.points.len()).flatten() {
        if let Some(count) = counts.get_mut(*label) {
            *count += 1;
        }
    }
    let mut support: Vec<Vec<Point2<f64>>> = counts.into_iter().map(Vec::with_capacity).collect();
    for (p, label) in extraction.points.iter().zip(&extraction.point_segment) {
        if let Some(list) = label.and_then(|i| support.get_mut(i)) {
            list.push(*p);
        }
    }
    support
}

/// The stretches of `line` (map frame) that an observed segment's supporting points cover: the
/// points' abscissae, cut wherever two neighbours are more than `min_gap` and more than three
/// times the median spacing apart, and always where they are more than `max_cut` apart
/// ([`GatingConfig::max_support_gap`](super::GatingConfig::max_support_gap)). A gap in the support is a stretch that the scan did not see
/// (beams that returned nothing, or hit something nearer); a segment fitted across it (two
/// collinear objects, or a wall and a pillar lined up with it) must not grow a map segment over
/// it. `None` when fewer than two points are known (the extraction did not label them).
pub(crate) fn support_pieces(
    points_in_robot: &[Point2<f64>],
    line: Line,
    pose_map_robot: Pose2,
    min_gap: f64,
    max_cut: f64,
) -> Option<Vec<SegmentExtent>> {
    if points_in_robot.len() < 2 {
        return None;
    }
    // Abscissa along the map line of a robot-frame point: d·(R p + t) = (Rᵀd)·p + d·t.
    let d = line.direction();
    let d_in_robot = pose_map_robot.rotation().transpose() * d;
    let offset = d.x * pose_map_robot.x + d.y * pose_map_robot.y;
    let mut s: Vec<f64> = points_in_robot.iter().map(|p| d_in_robot.dot(&p.coords) + offset).collect();
    // The points come in scan order: usually already monotonic along the line.
    if s.windows(2).all(|w| w[0] >= w[1]) {
        s.reverse();
    } else if !s.windows(2).all(|w| w[0] <= w[1]) {
        s.sort_by(f64::total_cmp);
    }
    let (first, last) = (s[0], s[s.len() - 1]);
    if s.windows(2).all(|w| w[1] - w[0] <= min_gap) {
        return Some(vec![SegmentExtent { start: first, end: last }]);
    }
    let mut spacing: Vec<f64> = s.windows(2).map(|w| w[1] - w[0]).collect();
    let (_, median, _) = spacing.select_nth_unstable_by(s.len() / 2 - 1, f64::total_cmp);
    let cut = min_gap.max((3.0 * *median).min(max_cut));
    let mut pieces = Vec::new();
    let mut start = s[0];
    for w in s.windows(2) {
        if w[1] - w[0] > cut {
            pieces.push(SegmentExtent { start, end: w[0] });
            start = w[1];
        }
    }
    pieces.push(SegmentExtent { start, end: last });
    Some(pieces)
}

/// The extent of a new map line (map frame) from its observation seen at `pose`: the longest
/// stretch its supporting points cover ([`support_pieces`]), or the observed segment where the
/// points are not known.
pub(crate) fn new_line_extent(
    points_in_robot: &[Point2<f64>],
    line: Line,
    pose: Pose2,
    obs: &LineObservation,
    min_gap: f64,
    max_cut: f64,
) -> SegmentExtent {
    support_pieces(points_in_robot, line, pose, min_gap, max_cut)
        .and_then(|pieces| pieces.into_iter().max_by(|a, b| a.length().total_cmp(&b.length())))
        .unwrap_or_else(|| {
            SegmentExtent::of_points(
                line,
                pose.transform_point(obs.endpoints[0]),
                pose.transform_point(obs.endpoints[1]),
            )
        })
}

/// `known` grown by the pieces that overlap it or leave at most `max_gap`, and by those next
/// to what was added.
pub(crate) fn grow_by_pieces(known: SegmentExtent, pieces: &[SegmentExtent], max_gap: f64) -> SegmentExtent {
    let mut grown = known;
    let mut used = vec![false; pieces.len()];
    loop {
        let next = pieces.iter().enumerate().find(|(k, p)| !used[*k] && grown.gap(**p) <= max_gap);
        let Some((k, piece)) = next else { return grown };
        used[k] = true;
        grown = grown.union(*piece);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scan from one scanner at `robot` (map frame, robot axes along the map's) of a wall on
    /// y = 1 from x = −3 to x = `wall_end`, with a far wall at y = 4 behind the door beyond it:
    /// one beam per degree. Returns the beams' index and the robot pose.
    fn door_scan(robot: Point2<f64>, wall_end: f64) -> (BeamIndex, Pose2) {
        let mut points = Vec::new();
        for deg in 0..360 {
            let b = f64::from(deg).to_radians() + 0.003;
            let (s, c) = b.sin_cos();
            if s <= 0.05 {
                continue;
            }
            let t = (1.0 - robot.y) / s;
            let x = robot.x + t * c;
            let t = if (-3.0..=wall_end).contains(&x) { t } else { (4.0 - robot.y) / s };
            points.push(Point2::new(t * c, t * s));
        }
        (BeamIndex::new(&points, &[]), Pose2::new(robot.x, robot.y, 0.0))
    }

    /// The line y = 1 and the abscissa of (x, 1) on it.
    fn wall_line() -> (Line, impl Fn(f64) -> f64) {
        let line = Line::new(std::f64::consts::FRAC_PI_2, 1.0);
        (line, move |x| line.abscissa(Point2::new(x, 1.0)))
    }

    #[test]
    fn an_end_that_runs_into_a_door_is_seen_through_back_to_the_walls_end() {
        let (line, at) = wall_line();
        // The wall ends at x = 1.6; the map segment runs on to x = 2.0.
        let (beams, pose) = door_scan(Point2::new(1.2, -1.0), 1.6);
        let tip = at(2.0);
        let inward = if at(1.0) > tip { 1.0 } else { -1.0 };
        let trimmed = seen_through_from_tip(&beams, pose, line, tip, inward, 0.5, 0.2);
        assert!((trimmed - 0.4).abs() < 0.06, "back to x ≈ 1.6: trimmed {trimmed:.3} m");
        // An end at the wall's own end is not trimmed (beyond it, beams through the door do not
        // count: they cross outside the segment).
        assert_eq!(seen_through_from_tip(&beams, pose, line, at(1.6), inward, 0.5, 0.2), 0.0);
        // The other end, on the wall, is confirmed by its beams.
        assert_eq!(seen_through_from_tip(&beams, pose, line, at(-2.0), -inward, 0.5, 0.2), 0.0);
    }

    #[test]
    fn an_end_seen_at_a_grazing_angle_or_past_the_trim_limit_keeps_its_length() {
        let (line, at) = wall_line();
        // From x = 5, 0.5 m off the wall's line: the beams toward x = 1.6…2.0 make 80° and more
        // with the normal.
        let (beams, pose) = door_scan(Point2::new(5.0, 0.5), 1.6);
        let tip = at(2.0);
        let inward = if at(1.0) > tip { 1.0 } else { -1.0 };
        assert_eq!(seen_through_from_tip(&beams, pose, line, tip, inward, 0.5, 0.2), 0.0);
        // Seen well, but a trim limit of 0.1 m: only the first 0.1 m.
        let (beams, pose) = door_scan(Point2::new(1.2, -1.0), 1.6);
        let trimmed = seen_through_from_tip(&beams, pose, line, tip, inward, 0.1, 0.2);
        assert!(trimmed <= 0.1 + 1e-9 && trimmed > 0.05, "{trimmed}");
    }

    /// Robot at the map origin, the line y = 1 (α = 90°, r = 1), points on it at these x.
    fn pieces_at(xs: &[f64], min_gap: f64, max_cut: f64) -> Vec<(f64, f64)> {
        let line = Line::new(std::f64::consts::FRAC_PI_2, 1.0);
        let points: Vec<Point2<f64>> = xs.iter().map(|&x| Point2::new(x, 1.0)).collect();
        let pieces = support_pieces(&points, line, Pose2::new(0.0, 0.0, 0.0), min_gap, max_cut).unwrap();
        let mut spans: Vec<(f64, f64)> = pieces.iter().map(|p| (p.start.min(p.end), p.start.max(p.end))).collect();
        spans.sort_by(|a, b| a.0.total_cmp(&b.0));
        spans
    }

    #[test]
    fn support_is_cut_at_gaps_wider_than_three_spacings_and_always_past_the_cap() {
        // Dense points with a 1 m hole: two pieces, whatever the cap.
        let mut dense: Vec<f64> = (0..=10).map(|i| 0.1 * f64::from(i)).collect();
        dense.extend((0..=10).map(|i| 2.0 + 0.1 * f64::from(i)));
        assert_eq!(pieces_at(&dense, 0.25, f64::INFINITY).len(), 2);
        assert_eq!(pieces_at(&dense, 0.25, 0.8).len(), 2);
        // Sparse points a metre apart (a far, grazing view across a door): one piece when only
        // the spacing counts, none of the unseen stretches kept under the cap.
        let sparse = [0.0, 1.0, 2.0, 3.0, 3.1, 3.2];
        assert_eq!(pieces_at(&sparse, 0.25, f64::INFINITY).len(), 1);
        let capped = pieces_at(&sparse, 0.25, 0.8);
        assert_eq!(capped.len(), 4, "{capped:?}");
        assert!(capped.iter().all(|&(a, b)| b - a <= 0.2 + 1e-9), "{capped:?}");
        // Neighbours within the gap always stay together, even under a cap below it.
        assert_eq!(pieces_at(&[0.0, 0.2, 0.4, 0.6], 0.25, 0.1).len(), 1);
    }
}
