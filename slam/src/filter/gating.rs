//! Gating and association (steps 1 and 2 of [`Slam::update`]): every observation against
//! every map line — the χ²(2) test of the innovation and the segment-overlap test — then nearest
//! neighbour or JCBB over the gated pairs.

use super::estimator::CovarianceView;
use super::{Association, EkfSlam, RejectReason, UpdateReport};
use crate::association::{self, Candidate};
use crate::features::LineObservation;
use crate::geometry::{Line, Pose2, Segment};
use crate::map::{flip_covariance, line_difference, SegmentExtent};
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Vector2};

/// A map line predicted into the robot frame for gating: ẑ, its Jacobians and H P Hᵀ.
#[derive(Debug, Clone, Copy)]
struct PredictedLine {
    line: Line,
    z_hat: Line,
    h_pose: Matrix2x3<f64>,
    h_line: Matrix2<f64>,
    hph: Matrix2<f64>,
}

pub(crate) fn observation_is_valid(obs: &LineObservation) -> bool {
    let c = obs.covariance;
    obs.line.alpha.is_finite()
        && obs.line.r.is_finite()
        && obs.line.r >= 0.0
        && c.iter().all(|v| v.is_finite())
        && c[(0, 0)] > 0.0
        && c[(1, 1)] > 0.0
        && c[(0, 0)] * c[(1, 1)] - c[(0, 1)] * c[(1, 0)] > 0.0
        && obs.endpoints.iter().all(|p| p.x.is_finite() && p.y.is_finite())
}

impl EkfSlam {
    /// Gating (step 1) and association (step 2): the candidates of every observation and the
    /// chosen one (an index into its candidates) or none.
    pub(super) fn associate(
        &mut self,
        segments: &[LineObservation],
        report: &mut UpdateReport,
    ) -> (Vec<Vec<Candidate>>, Vec<Option<usize>>) {
        let candidates = self.gate_all(segments, report);
        let with_candidates = candidates.iter().filter(|c| !c.is_empty()).count();
        let association = if with_candidates > self.config.jcbb.max_observations {
            Association::NearestNeighbour
        } else {
            self.config.association
        };
        let choice = match association {
            Association::NearestNeighbour => association::nearest_neighbour(&candidates),
            Association::Jcbb => {
                let max_k = candidates.iter().filter(|c| !c.is_empty()).count();
                for k in 1..=max_k {
                    self.gate(k);
                }
                let gates = self.gates.clone();
                let gate = move |k: usize| gates[2 * k];
                association::jcbb(
                    &candidates,
                    &CovarianceView(self.estimator.as_ref()),
                    &gate,
                    self.config.jcbb.node_budget,
                )
                .choice
            }
        };
        (candidates, choice)
    }

    /// Individual gating of every observation against every map line (step 1).
    fn gate_all(&mut self, segments: &[LineObservation], report: &mut UpdateReport) -> Vec<Vec<Candidate>> {
        let gate = self.gate(1);
        let pose = self.estimator.pose();
        let p_rr = self.estimator.pose_covariance();
        let new_line_gate = gate.max(self.new_line_gate);
        // Per map line, once per update: the predicted line in the robot frame, its Jacobians
        // and H P Hᵀ (the innovation covariance without the observation noise).
        let predicted: Vec<PredictedLine> = (0..self.features.len())
            .map(|slot| {
                let line = self.estimator.line(slot);
                let (z_hat, jac) = line.to_child(pose);
                let p_rl = self.estimator.robot_line_covariance(slot);
                let cross = jac.wrt_pose * p_rl * jac.wrt_line.transpose();
                let hph = jac.wrt_pose * p_rr * jac.wrt_pose.transpose()
                    + cross
                    + cross.transpose()
                    + jac.wrt_line * self.estimator.line_covariance(slot) * jac.wrt_line.transpose();
                PredictedLine { line, z_hat, h_pose: jac.wrt_pose, h_line: jac.wrt_line, hph }
            })
            .collect();
        let mut all = Vec::with_capacity(segments.len());
        for (i, obs) in segments.iter().enumerate() {
            let mut candidates = Vec::new();
            if !observation_is_valid(obs) {
                report.observations[i].rejected = Some(RejectReason::InvalidObservation);
                all.push(candidates);
                continue;
            }
            let ends_in_map = obs.endpoints.map(|p| pose.transform_point(p));
            let mut best_nis = f64::INFINITY;
            let mut best_no_overlap = f64::INFINITY;
            let mut near_miss = f64::INFINITY;
            for (slot, PredictedLine { line, z_hat, h_pose, h_line, hph }) in predicted.iter().enumerate() {
                // ν = z − ẑ, with z flipped to (α + π, −r) when the normals disagree.
                let (difference, flipped) = line_difference(*z_hat, obs.line);
                let innovation = -difference;
                let noise = if flipped { flip_covariance(obs.covariance) } else { obs.covariance };
                let s = hph + noise;
                // The NIS is at least the α part alone: skip lines far off in angle cheaply.
                if innovation[0] * innovation[0] > new_line_gate * s[(0, 0)] {
                    best_nis = best_nis.min(innovation[0] * innovation[0] / s[(0, 0)]);
                    continue;
                }
                let s = (s + s.transpose()) * 0.5;
                let Some(s_inv) = s.try_inverse() else {
                    continue;
                };
                let nis = innovation.dot(&(s_inv * innovation));
                if !nis.is_finite() || nis < 0.0 {
                    continue;
                }
                best_nis = best_nis.min(nis);
                if nis > new_line_gate {
                    continue;
                }
                let seen = SegmentExtent::of_points(*line, ends_in_map[0], ends_in_map[1]);
                let known = self.features[slot].extent(*line);
                let slack =
                    (2.0 * along_line_sigma(pose, &p_rr, line, &obs.endpoints)).min(self.config.gating.max_slack);
                let overlaps = seen.gap(known) <= self.config.gating.max_gap + slack;
                if nis > gate {
                    if overlaps {
                        near_miss = near_miss.min(nis);
                    }
                    continue;
                }
                if !overlaps {
                    best_no_overlap = best_no_overlap.min(nis);
                    continue;
                }
                candidates.push(Candidate {
                    slot,
                    innovation,
                    h_pose: *h_pose,
                    h_line: *h_line,
                    noise,
                    covariance: s,
                    nis,
                });
            }
            candidates.sort_by(|a, b| a.nis.total_cmp(&b.nis));
            report.observations[i].candidates = candidates.iter().map(|c| (self.features[c.slot].id, c.nis)).collect();
            if candidates.is_empty() {
                report.observations[i].rejected = Some(if near_miss.is_finite() {
                    RejectReason::NearMiss { best_nis: near_miss }
                } else if best_no_overlap.is_finite() {
                    RejectReason::NoOverlap { best_nis: best_no_overlap }
                } else if best_nis.is_finite() {
                    RejectReason::OutsideGate { best_nis }
                } else {
                    RejectReason::NoCandidate
                });
            }
            all.push(candidates);
        }
        all
    }
}

/// σ along `line` of the observed endpoints moved into the map, from the pose uncertainty
/// alone (the larger of the two ends): ∂p_map/∂pose = [I₂ | R·(−y, x)ᵀ].
pub(crate) fn along_line_sigma(pose: Pose2, p_rr: &Matrix3<f64>, line: &Line, endpoints_in_robot: &Segment) -> f64 {
    let d = line.direction();
    let rot = pose.rotation();
    endpoints_in_robot
        .iter()
        .map(|p| {
            let dphi = rot * Vector2::new(-p.y, p.x);
            let g = nalgebra::RowVector3::new(d.x, d.y, d.dot(&dphi));
            (g * p_rr * g.transpose())[0].max(0.0).sqrt()
        })
        .fold(0.0, f64::max)
}
