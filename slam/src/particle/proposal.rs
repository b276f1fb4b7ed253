//! Per-particle data association and the FastSLAM 2.0 proposal (Montemerlo, Thrun, Koller &
//! Wegbreit 2003).
//!
//! **Association** ([`associate`]): every valid observation against the lines of the
//! particle's map near it (the spatial index), with the innovation covariance
//! S = H_x Σ H_xᵀ + H_l P_l H_lᵀ + R at the particle's predicted pose (Σ the prediction's
//! covariance since the last update, P_l the line's own 2×2), the χ²(2) gate and the
//! segment-overlap test of the EKF (filter/gating.rs); nearest neighbour by NIS.
//!
//! **Proposal** ([`propose`]): the pose Gaussian N(μ, Σ) updated with the matched lines one by
//! one, an EKF step on the pose alone with the line's uncertainty as extra noise,
//! Q = H_l P_l H_lᵀ + R ('Q_t' in the paper, eq. 12–14 for the proposal mean and covariance).
//! The association is decided along the way: unambiguous observations first, and each further
//! one against its gated candidates at the sharper proposal, so two parallel walls closer than
//! the prior's gate are told apart by the walls already fused. The proposal's covariance gets a
//! floor (a share of the prior's plus a tiny absolute one, [`ProposalFloor`]) so that it never
//! collapses to zero: the line observations' covariances are fitted from one scan and overstate
//! how well a pose is known; without it all the samples from one parent would be one pose.
//!
//! **Weight** (the paper's eq. 19, chained over the observations): the predictive likelihood of
//! each pairing N(ν; 0, S) with S = H_x Σ_k H_xᵀ + H_l P_l H_lᵀ + R, Σ_k the pose covariance
//! of the proposal after the pairings before it (the chain rule gives the joint likelihood of
//! the pairings under the prior: the pose uncertainty the proposal integrates over); every
//! valid observation that paired nothing contributes the new-feature likelihood p₀, a constant
//! per observation that is the same for every particle ([`new_feature_log_likelihood`]), so an
//! observation no particle pairs changes no relative weight.

use super::map::LineMap;
use crate::features::LineObservation;
use crate::filter::{along_line_sigma, observation_model, ObservationModel, RejectReason};
use crate::geometry::{wrap_angle, Pose2};
use crate::map::{flip_covariance, line_difference, LineId, SegmentExtent};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use std::f64::consts::PI;

/// Gate thresholds and overlap tolerances of the association.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Gates {
    /// χ²(2) match gate.
    pub matched: f64,
    /// χ²(2) new-line gate (≥ the match gate): above it an observation is a new wall.
    pub new_line: f64,
    /// [`GatingConfig::max_gap`](crate::filter::GatingConfig::max_gap), metres.
    pub max_gap: f64,
    /// [`GatingConfig::max_slack`](crate::filter::GatingConfig::max_slack), metres.
    pub max_slack: f64,
    /// [`GatingConfig::max_support_gap`](crate::filter::GatingConfig::max_support_gap), metres.
    pub max_support_gap: f64,
}

/// What one observation paired with in one particle.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ObservationMatch {
    /// The line, innovation and NIS of the pairing.
    pub matched: Option<(LineId, Vector2<f64>, f64)>,
    /// Why it paired nothing.
    pub rejected: Option<RejectReason>,
    /// The gated lines (χ² and overlap) with their innovation and NIS at the prior, smallest
    /// NIS first.
    pub gated: Vec<(LineId, Vector2<f64>, f64)>,
}

impl ObservationMatch {
    /// The gated lines with their NIS, smallest first.
    pub fn candidates(&self) -> Vec<(LineId, f64)> {
        self.gated.iter().map(|c| (c.0, c.2)).collect()
    }
}

impl ObservationMatch {
    fn invalid() -> Self {
        ObservationMatch { matched: None, rejected: Some(RejectReason::InvalidObservation), gated: Vec::new() }
    }
}

/// Nearest-neighbour association of every observation (`valid[i]` false: rejected as
/// invalid) with the particle's map at pose `pose` with covariance `sigma`.
pub(crate) fn associate(
    map: &LineMap,
    pose: Pose2,
    sigma: &Matrix3<f64>,
    observations: &[LineObservation],
    valid: &[bool],
    gates: &Gates,
    scratch: &mut Vec<LineId>,
) -> Vec<ObservationMatch> {
    // Reach of the index query: the overlap tolerance plus the lateral pose uncertainty.
    let position_sigma = sigma[(0, 0)].max(sigma[(1, 1)]).max(0.0).sqrt();
    let reach = gates.max_gap + gates.max_slack + 3.0 * position_sigma.min(2.0) + 0.3;
    observations
        .iter()
        .zip(valid)
        .map(|(obs, &ok)| {
            if !ok {
                return ObservationMatch::invalid();
            }
            let ends_in_map = obs.endpoints.map(|p| pose.transform_point(p));
            map.near(ends_in_map, reach, scratch);
            let mut candidates: Vec<(LineId, Vector2<f64>, f64)> = Vec::new();
            let (mut best_nis, mut best_no_overlap, mut near_miss) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
            for &id in scratch.iter() {
                let Some(entry) = map.get(id) else { continue };
                let (z_hat, jac) = entry.line.to_child(pose);
                let (difference, flipped) = line_difference(z_hat, obs.line);
                let innovation = -difference;
                let noise = if flipped { flip_covariance(obs.covariance) } else { obs.covariance };
                let s = jac.wrt_pose * sigma * jac.wrt_pose.transpose()
                    + jac.wrt_line * entry.covariance * jac.wrt_line.transpose()
                    + noise;
                if innovation[0] * innovation[0] > gates.new_line * s[(0, 0)] {
                    best_nis = best_nis.min(innovation[0] * innovation[0] / s[(0, 0)]);
                    continue;
                }
                let s = (s + s.transpose()) * 0.5;
                let Some(s_inv) = s.try_inverse() else { continue };
                let nis = innovation.dot(&(s_inv * innovation));
                if !nis.is_finite() || nis < 0.0 {
                    continue;
                }
                best_nis = best_nis.min(nis);
                if nis > gates.new_line {
                    continue;
                }
                let seen = SegmentExtent::of_points(entry.line, ends_in_map[0], ends_in_map[1]);
                let slack = (2.0 * along_line_sigma(pose, sigma, &entry.line, &obs.endpoints)).min(gates.max_slack);
                let overlaps = seen.gap(entry.extent()) <= gates.max_gap + slack;
                if nis > gates.matched {
                    if overlaps {
                        near_miss = near_miss.min(nis);
                    }
                    continue;
                }
                if !overlaps {
                    best_no_overlap = best_no_overlap.min(nis);
                    continue;
                }
                candidates.push((id, innovation, nis));
            }
            candidates.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)));
            let rejected = if !candidates.is_empty() {
                None
            } else if near_miss.is_finite() {
                Some(RejectReason::NearMiss { best_nis: near_miss })
            } else if best_no_overlap.is_finite() {
                Some(RejectReason::NoOverlap { best_nis: best_no_overlap })
            } else if best_nis.is_finite() {
                Some(RejectReason::OutsideGate { best_nis })
            } else {
                Some(RejectReason::NoCandidate)
            };
            ObservationMatch { matched: candidates.first().copied(), rejected, gated: candidates }
        })
        .collect()
}

/// The proposal distribution of one particle and its log-likelihood.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Proposal {
    pub mean: Pose2,
    pub covariance: Matrix3<f64>,
    /// log p(z | x_{t−1}, map, u): the weight increment.
    pub log_likelihood: f64,
}

/// The floor added to the proposal's covariance: `share` × the prior's (the prediction
/// covariance) plus `absolute`, so the covariance stays positive definite.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ProposalFloor {
    pub share: f64,
    pub absolute: Matrix3<f64>,
}

impl ProposalFloor {
    /// 1 mm, 1 mm and 0.01° standard deviations: far below any odometry noise, only there to keep
    /// the covariance positive definite when the prior is zero (the first update).
    pub fn new(share: f64) -> Self {
        let share = if share.is_finite() { share.max(0.0) } else { 0.0 };
        let a = 0.01f64.to_radians();
        ProposalFloor { share, absolute: Matrix3::from_diagonal(&Vector3::new(1e-6, 1e-6, a * a)) }
    }
}

/// ln N(ν; 0, S) for a 2-vector.
fn log_gaussian(nis: f64, s: &Matrix2<f64>) -> f64 {
    -0.5 * nis - (2.0 * PI).ln() - 0.5 * s.determinant().max(1e-300).ln()
}

/// The FastSLAM 2.0 proposal from the prior N(`pose`, `sigma`) and the gated candidates in
/// `matches`, associating as it goes: observations with one candidate first, then by their
/// best NIS; each takes, among its candidates, the one with the smallest NIS at the proposal so
/// far, if it passes the match gate there (else
/// [`RejectReason::NotJointlyCompatible`]: neither fused nor a new line), and updates it.
/// `new_feature[i]` is ln p₀ of observation i ([`new_feature_log_likelihood`]), added for each
/// valid observation that paired nothing; `floor` is added to the final covariance.
#[allow(clippy::too_many_arguments)]
pub(crate) fn propose(
    map: &LineMap,
    pose: Pose2,
    sigma: &Matrix3<f64>,
    observations: &[LineObservation],
    matches: &mut [ObservationMatch],
    gates: &Gates,
    new_feature: &[f64],
    floor: &ProposalFloor,
) -> Proposal {
    // Unambiguous observations first (one candidate), then by their best NIS at the prior.
    let mut order: Vec<usize> = (0..matches.len()).filter(|&i| !matches[i].gated.is_empty()).collect();
    order.sort_by(|&a, &b| {
        let key = |i: usize| (matches[i].gated.len(), matches[i].gated[0].2);
        let (ka, kb) = (key(a), key(b));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1)).then(a.cmp(&b))
    });
    let mut mean = pose;
    let mut p = *sigma;
    let mut log_likelihood = 0.0;
    for i in order {
        let obs = &observations[i];
        // Every candidate again at the proposal so far: the smallest NIS wins.
        // (candidate, NIS, linearisation, Q, S)
        type Best = (usize, f64, ObservationModel, Matrix2<f64>, Matrix2<f64>);
        let mut best: Option<Best> = None;
        for (k, &(id, _, _)) in matches[i].gated.iter().enumerate() {
            let Some(entry) = map.get(id) else { continue };
            let m = observation_model(mean, entry.line, obs.line, obs.covariance);
            let q = m.h_line * entry.covariance * m.h_line.transpose() + m.noise;
            let s = m.h_pose * p * m.h_pose.transpose() + q;
            let s = (s + s.transpose()) * 0.5;
            let Some(nis) = s.try_inverse().map(|inv| m.innovation.dot(&(inv * m.innovation))) else { continue };
            if nis.is_finite() && best.as_ref().is_none_or(|b| nis < b.1) {
                best = Some((k, nis, m, q, s));
            }
        }
        let first_nis = matches[i].gated[0].2;
        let Some((k, nis, m, q, s)) = best.filter(|b| b.1 <= gates.matched) else {
            matches[i].matched = None;
            matches[i].rejected = Some(RejectReason::NotJointlyCompatible { best_nis: first_nis });
            continue;
        };
        let Some(s_inv) = s.try_inverse() else { continue };
        matches[i].matched = Some(matches[i].gated[k]);
        matches[i].rejected = None;
        log_likelihood += log_gaussian(nis, &s);
        let gain = p * m.h_pose.transpose() * s_inv;
        let step = gain * m.innovation;
        mean = Pose2::new(mean.x + step[0], mean.y + step[1], wrap_angle(mean.phi + step[2]));
        let i_kh = Matrix3::identity() - gain * m.h_pose;
        let next = i_kh * p * i_kh.transpose() + gain * q * gain.transpose();
        p = (next + next.transpose()) * 0.5;
    }
    for (i, out) in matches.iter().enumerate() {
        if out.matched.is_none() && out.rejected != Some(RejectReason::InvalidObservation) {
            log_likelihood += new_feature.get(i).copied().unwrap_or(0.0);
        }
    }
    let floored = p + sigma * floor.share + floor.absolute;
    Proposal { mean, covariance: (floored + floored.transpose()) * 0.5, log_likelihood }
}

/// ln p₀ of an observation that pairs nothing (the new-feature likelihood): ln N at NIS =
/// `gate` (an unpaired observation counts as much as a pairing at the edge of the match gate)
/// with S₀ = H_x Σ H_xᵀ + R of the observed line itself moved into the map from `pose`. The
/// filter computes it once per update, from one reference pose and covariance, and gives the
/// same value to every particle. A non-finite result (a degenerate observation) gives 0.
pub(crate) fn new_feature_log_likelihood(pose: Pose2, sigma: &Matrix3<f64>, obs: &LineObservation, gate: f64) -> f64 {
    let (in_map, _) = obs.line.to_parent(pose);
    let (_, jac) = in_map.to_child(pose);
    let s = jac.wrt_pose * sigma * jac.wrt_pose.transpose() + obs.covariance;
    let l = log_gaussian(gate, &((s + s.transpose()) * 0.5));
    if l.is_finite() {
        l
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Line, Segment};
    use crate::particle::map::MapEntry;
    use nalgebra::Point2;

    fn gates() -> Gates {
        Gates { matched: 9.21, new_line: 18.4, max_gap: 0.25, max_slack: 0.25, max_support_gap: 0.5 }
    }

    fn observe(wall: [Point2<f64>; 2], pose: Pose2) -> LineObservation {
        let [a, b] = wall.map(|p| pose.inverse_transform_point(p));
        let line = Line::through(a, b).unwrap();
        LineObservation {
            line,
            covariance: Matrix2::new(1e-4, 0.0, 0.0, 1e-4),
            endpoints: Segment::new(line.project(a), line.project(b)),
            num_points: 20,
        }
    }

    /// Three walls around the origin (east, north, west) and a map of them, each line with
    /// `variance` on its α and r.
    fn three_walls(variance: f64) -> ([[Point2<f64>; 2]; 3], LineMap) {
        let walls = [
            [Point2::new(3.0, -2.0), Point2::new(3.0, 2.0)],
            [Point2::new(-2.0, 2.0), Point2::new(3.0, 2.0)],
            [Point2::new(-2.0, -2.0), Point2::new(-2.0, 2.0)],
        ];
        let mut map = LineMap::new(2.0, 1);
        for (k, w) in walls.iter().enumerate() {
            let line = Line::through(w[0], w[1]).unwrap();
            map.insert(
                LineId(k as u32),
                MapEntry::new(line, Matrix2::identity() * variance, Segment::new(w[0], w[1]), 0),
            );
        }
        (walls, map)
    }

    /// Two perpendicular walls pull a proposal started 10 cm and 3° off back to the true pose,
    /// and shrink its covariance.
    #[test]
    fn the_proposal_moves_the_pose_toward_the_observations() {
        let (walls, map) = three_walls(1e-6);
        let truth = Pose2::new(0.2, 0.1, 0.05);
        let prior = Pose2::new(0.3, 0.0, 0.1);
        let sigma = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.01, 0.01, 0.003));
        let obs: Vec<_> = walls.iter().map(|w| observe(*w, truth)).collect();
        let mut matches = associate(&map, prior, &sigma, &obs, &[true; 3], &gates(), &mut Vec::new());
        assert!(matches.iter().all(|m| m.matched.is_some()), "{matches:?}");
        let p = propose(&map, prior, &sigma, &obs, &mut matches, &gates(), &[0.0; 3], &ProposalFloor::new(0.0));
        let error = (p.mean.x - truth.x).hypot(p.mean.y - truth.y);
        assert!(error < 0.01 && (p.mean.phi - truth.phi).abs() < 0.003, "proposal mean {:?}", p.mean);
        assert!(p.covariance.trace() < 0.01 * sigma.trace(), "{}", p.covariance);
        assert!(p.log_likelihood.is_finite());
        let min_eigen = p.covariance.symmetric_eigen().eigenvalues.min();
        assert!(min_eigen > -1e-15, "{min_eigen}");
    }

    /// Ten very precise observations of three walls sharpen the proposal, but its covariance
    /// keeps the floor: symmetric, positive definite, at least the floor's share of the prior
    /// in every direction.
    #[test]
    fn the_proposal_covariance_stays_positive_definite() {
        let (walls, map) = three_walls(1e-12);
        let pose = Pose2::new(0.2, 0.1, 0.05);
        let sigma = Matrix3::new(0.01, 0.002, 0.0, 0.002, 0.02, 0.001, 0.0, 0.001, 0.003);
        let mut obs: Vec<_> = walls.iter().cycle().take(10).map(|w| observe(*w, pose)).collect();
        for o in &mut obs {
            o.covariance = Matrix2::identity() * 1e-12;
        }
        for share in [0.0, 0.05] {
            let floor = ProposalFloor::new(share);
            let mut matches = associate(&map, pose, &sigma, &obs, &[true; 10], &gates(), &mut Vec::new());
            let p = propose(&map, pose, &sigma, &obs, &mut matches, &gates(), &[0.0; 10], &floor);
            assert!(matches.iter().all(|m| m.matched.is_some()));
            let c = p.covariance;
            assert_eq!(c, c.transpose());
            assert!(c.cholesky().is_some(), "not positive definite: {c}");
            let lower = sigma * share + floor.absolute;
            let margin = (c - lower).symmetric_eigen().eigenvalues.min();
            assert!(margin > -1e-12, "below the floor by {margin}: {c}");
        }
    }

    /// A NaN observation pairs nothing and adds no likelihood term.
    #[test]
    fn invalid_observations_pair_nothing() {
        let map = LineMap::new(2.0, 1);
        let obs = observe([Point2::new(1.0, -1.0), Point2::new(1.0, 1.0)], Pose2::IDENTITY);
        let mut bad = obs;
        bad.line.alpha = f64::NAN;
        let mut matches =
            associate(&map, Pose2::IDENTITY, &Matrix3::zeros(), &[bad], &[false], &gates(), &mut Vec::new());
        assert_eq!(matches[0].rejected, Some(RejectReason::InvalidObservation));
        let p = propose(
            &map,
            Pose2::IDENTITY,
            &Matrix3::zeros(),
            &[bad],
            &mut matches,
            &gates(),
            &[-3.0],
            &ProposalFloor::new(0.0),
        );
        assert_eq!(p.log_likelihood, 0.0);
        assert_eq!(p.mean, Pose2::IDENTITY);
    }
}
