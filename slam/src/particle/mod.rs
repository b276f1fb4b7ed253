//! The Rao-Blackwellised particle filter over line maps behind
//! [`FilterKind::Particle`](crate::filter::FilterKind::Particle): the SmartROB-2 paper's outlook
//! (Condensation, Meier & Ade 1999) in its SLAM form, FastSLAM 2.0 (Montemerlo, Thrun, Koller &
//! Wegbreit 2003) with selective resampling (Grisetti, Stachniss & Burgard 2007).
//!
//! Each [`Particle`] is a pose and its own [`LineMap`]: every line a 2×2 EKF in (α, r) with its
//! seen extent and observation count. One update, per particle:
//! 1. association of the observations with the particle's lines near them (spatial index,
//!    χ²(2) gate and segment overlap, nearest neighbour; [`proposal::associate`]), retried
//!    with the pose uncertainty inflated after an odometry failure as in the EKF
//!    ([`RecoveryConfig`](crate::filter::RecoveryConfig));
//! 2. the proposal N(μ', Σ') from the prediction updated with the matched lines, a pose
//!    sampled from it, and the weight multiplied by the observations' likelihood
//!    ([`proposal::propose`]);
//! 3. from the sampled pose: the matched lines' EKF updates, new lines from the unmatched,
//!    long enough observations, corner links, merges and the drop rule ([`maintenance`]).
//!
//! Then, when N_eff < [`ParticleConfig::resample_threshold`]·N, low-variance resampling
//! ([`resample`]). Maps are persistent (`rpds` trees, [`map`]): a resampled copy shares every
//! node with its parent, and an update copies only the paths to the lines it changes.
//!
//! What [`Slam`](crate::filter::Slam) reports is the best particle's (largest weight): pose,
//! lines, links; the pose covariance is the weighted spread of the cloud (a mixture: each
//! particle's own prediction covariance plus its offset from the weighted mean). Line ids are
//! unique over all particles, so a line keeps its id in every descendant.

mod cloud;
mod maintenance;
mod map;
mod proposal;
mod resample;

use crate::association::chi2_quantile;
use crate::chain::{build_chains, Chain};
use crate::features::Extraction;
use crate::filter::{
    observation_is_valid, support_points, BeamIndex, MapChange, ObservationOutcome, ParticleConfig, RejectReason,
    SlamConfig, UpdateReport,
};
use crate::geometry::{wrap_angle, Pose2};
use crate::map::{LineId, MapLine};
use crate::sensor::OdometryIncrement;
use cloud::{sample_pose, Particle};
use map::LineMap;
use nalgebra::{DMatrix, Matrix3, Vector3};
use proposal::{associate, new_feature_log_likelihood, propose, Gates, ObservationMatch, ProposalFloor};
use rand::rngs::Xoshiro256PlusPlus;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardUniform};
use std::collections::BTreeSet;

/// What one particle did in one update, for the report of the best one.
#[derive(Debug, Clone, Default)]
struct ParticleOutcome {
    matches: Vec<ObservationMatch>,
    created: Vec<Option<LineId>>,
    too_short: Vec<bool>,
    merged: Vec<(LineId, LineId)>,
    recovered: bool,
}

/// The particle filter (module documentation).
#[derive(Debug, Clone)]
pub(crate) struct ParticleSlam {
    config: SlamConfig,
    particles: Vec<Particle>,
    /// Index of the particle with the largest weight.
    best: usize,
    rng: Xoshiro256PlusPlus,
    next_id: u32,
    step: u64,
    gates: Gates,
    merge_gate: f64,
    floor: ProposalFloor,
    /// ln p₀ of each observation of the current update (the same for every particle).
    new_feature: Vec<f64>,
    resamplings: u64,
}

/// A probability clamped into (0, 1); `fallback` when NaN.
fn probability(p: f64, fallback: f64) -> f64 {
    if p.is_nan() {
        fallback
    } else {
        p.clamp(1e-6, 1.0 - 1e-12)
    }
}

impl ParticleSlam {
    /// [`ParticleConfig::particles`] particles (at least one) at the origin with equal weights.
    pub fn new(config: SlamConfig) -> Self {
        let pc: ParticleConfig = config.particle;
        let n = pc.particles.max(1);
        let map = LineMap::new(pc.cell_size, config.drop.max_observations);
        let particle = Particle {
            pose: Pose2::IDENTITY,
            pose_covariance: Matrix3::zeros(),
            sampled_from: Matrix3::zeros(),
            map,
            log_weight: 0.0,
        };
        let matched = chi2_quantile(2, probability(config.gating.probability, 0.99));
        ParticleSlam {
            particles: vec![particle; n],
            best: 0,
            rng: Xoshiro256PlusPlus::seed_from_u64(pc.seed),
            next_id: 0,
            step: 0,
            gates: Gates {
                matched,
                new_line: matched.max(chi2_quantile(2, probability(config.gating.new_line_probability, 0.9999))),
                max_gap: config.gating.max_gap,
                max_slack: config.gating.max_slack,
                max_support_gap: config.gating.max_support_gap,
            },
            merge_gate: chi2_quantile(2, probability(config.merge.probability, 0.99)),
            floor: ProposalFloor::new(pc.proposal_floor),
            new_feature: Vec::new(),
            resamplings: 0,
            config,
        }
    }

    pub fn config(&self) -> &SlamConfig {
        &self.config
    }

    pub fn step(&self) -> u64 {
        self.step
    }

    /// How many times the cloud was resampled.
    #[cfg(test)]
    pub fn resamplings(&self) -> u64 {
        self.resamplings
    }

    #[cfg(test)]
    fn particles(&self) -> &[Particle] {
        &self.particles
    }

    fn best(&self) -> &Particle {
        &self.particles[self.best]
    }

    pub fn num_lines(&self) -> usize {
        self.best().map.len()
    }

    /// Moves every particle by the increment (already checked finite and symmetrised).
    pub fn predict(&mut self, odometry: &OdometryIncrement, q: &Matrix3<f64>) {
        for p in &mut self.particles {
            p.predict(odometry.delta, q);
        }
    }

    pub fn pose(&self) -> Pose2 {
        self.best().pose
    }

    fn weights(&self) -> Vec<f64> {
        resample::normalised(&self.particles.iter().map(|p| p.log_weight).collect::<Vec<_>>())
    }

    /// The mixture covariance of the cloud: Σᵢ wᵢ (Σᵢ + dᵢ dᵢᵀ), Σᵢ the particle's covariance
    /// from the predictions since its last draw plus that of the proposal it was drawn from, dᵢ
    /// its offset from the weighted mean (headings relative to the best particle's, wrapped).
    /// Symmetric PSD.
    pub fn pose_covariance(&self) -> Matrix3<f64> {
        let w = self.weights();
        let reference = self.pose();
        let offset = |p: &Particle| {
            Vector3::new(p.pose.x - reference.x, p.pose.y - reference.y, wrap_angle(p.pose.phi - reference.phi))
        };
        let mean: Vector3<f64> = self.particles.iter().zip(&w).map(|(p, w)| offset(p) * *w).sum();
        let mut c = Matrix3::zeros();
        for (p, w) in self.particles.iter().zip(&w) {
            let d = offset(p) - mean;
            c += (p.pose_covariance + p.sampled_from + d * d.transpose()) * *w;
        }
        (c + c.transpose()) * 0.5
    }

    /// The pose block, then each line's own 2×2 on the diagonal (lines in id order); zero
    /// elsewhere: given the trajectory the lines are independent.
    pub fn state_covariance(&self) -> DMatrix<f64> {
        let lines = self.lines();
        let n = 3 + 2 * lines.len();
        let mut p = DMatrix::zeros(n, n);
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.pose_covariance());
        for (k, l) in lines.iter().enumerate() {
            let c = (l.covariance + l.covariance.transpose()) * 0.5;
            p.fixed_view_mut::<2, 2>(3 + 2 * k, 3 + 2 * k).copy_from(&c);
        }
        p
    }

    pub fn particle_cloud(&self) -> Vec<(Pose2, f64)> {
        self.particles.iter().map(|p| p.pose).zip(self.weights()).collect()
    }

    pub fn lines(&self) -> Vec<MapLine> {
        self.map_lines().collect()
    }

    /// The best particle's map lines, one by one.
    pub fn map_lines(&self) -> impl Iterator<Item = MapLine> + '_ {
        self.best().map.iter().map(|(id, e)| e.to_map_line(id))
    }

    pub fn line(&self, id: LineId) -> Option<MapLine> {
        self.best().map.get(id).map(|e| e.to_map_line(id))
    }

    pub fn corner_links(&self) -> Vec<(LineId, LineId)> {
        let map = &self.best().map;
        let mut links = BTreeSet::new();
        for (id, e) in map.iter() {
            for &other in &e.links {
                if other != id && map.get(other).is_some() {
                    links.insert((id.min(other), id.max(other)));
                }
            }
        }
        links.into_iter().collect()
    }

    pub fn chains(&self) -> Vec<Chain> {
        build_chains(&self.lines(), &self.corner_links(), &self.config.chain)
    }

    /// One update of every particle, then selective resampling (module documentation).
    pub fn update(&mut self, extraction: &Extraction) -> UpdateReport {
        self.step += 1;
        let segments = &extraction.segments;
        let valid: Vec<bool> = segments.iter().map(observation_is_valid).collect();
        let support = support_points(extraction);
        let beams = BeamIndex::new(&extraction.points, &extraction.origins);
        let max_range = beams.max_range();
        let before = self.best().map.clone();
        // The new-feature likelihood of each observation, once for all particles (at the best
        // particle's predicted pose and covariance; the prediction covariance is the same for
        // every particle up to its rotation, which H_x undoes).
        let (reference, reference_sigma) = (self.best().pose, self.best().pose_covariance);
        self.new_feature = segments
            .iter()
            .zip(&valid)
            .map(|(obs, &ok)| {
                if ok {
                    new_feature_log_likelihood(reference, &reference_sigma, obs, self.gates.matched)
                } else {
                    0.0
                }
            })
            .collect();
        let mut outcomes = Vec::with_capacity(self.particles.len());
        let mut scratch = Vec::new();
        let particles = std::mem::take(&mut self.particles);
        let mut updated = Vec::with_capacity(particles.len());
        for mut p in particles {
            let outcome = self.update_particle(&mut p, extraction, &valid, &support, &beams, max_range, &mut scratch);
            outcomes.push(outcome);
            updated.push(p);
        }
        self.particles = updated;
        let weights = self.weights();
        self.best = (0..weights.len()).fold(0, |b, i| if weights[i] > weights[b] { i } else { b });
        let outcome = outcomes.swap_remove(self.best);
        self.resample_if_degenerate(&weights);
        self.report(segments.len(), outcome, &before)
    }

    /// Low-variance resampling when N_eff < threshold·N (always at a threshold ≥ 1); otherwise
    /// the log-weights are shifted to a maximum of 0. The copies of a parent share its map.
    fn resample_if_degenerate(&mut self, weights: &[f64]) {
        let threshold = self.config.particle.resample_threshold;
        let n_eff = resample::effective_sample_size(weights);
        if n_eff < threshold * self.particles.len() as f64 || threshold >= 1.0 {
            let u: f64 = StandardUniform.sample(&mut self.rng);
            let parents = resample::systematic(weights, u);
            self.particles = parents.iter().map(|&i| self.particles[i].clone()).collect();
            for p in &mut self.particles {
                p.log_weight = 0.0;
            }
            let best = self.best;
            self.best = parents.iter().position(|&i| i == best).unwrap_or(0);
            self.resamplings += 1;
        } else {
            let max = self.particles.iter().map(|p| p.log_weight).fold(f64::NEG_INFINITY, f64::max);
            if max.is_finite() {
                for p in &mut self.particles {
                    p.log_weight -= max;
                }
            }
        }
    }

    /// Steps 1–3 of the module documentation for one particle.
    #[allow(clippy::too_many_arguments)]
    fn update_particle(
        &mut self,
        p: &mut Particle,
        extraction: &Extraction,
        valid: &[bool],
        support: &[Vec<nalgebra::Point2<f64>>],
        beams: &BeamIndex,
        max_range: f64,
        scratch: &mut Vec<LineId>,
    ) -> ParticleOutcome {
        let segments = &extraction.segments;
        let sigma = p.pose_covariance;
        let mut matches = associate(&p.map, p.pose, &sigma, segments, valid, &self.gates, scratch);
        let mut proposal =
            propose(&p.map, p.pose, &sigma, segments, &mut matches, &self.gates, &self.new_feature, &self.floor);
        let mut log_likelihood = proposal.log_likelihood;
        // Recovery from an odometry failure: the motion model is the mixture (1 − ε) N(Σ) +
        // ε N(Σ + Σ_r) of a normal step and a failed one (ε = [`ParticleConfig::failure_probability`],
        // Σ_r from [`RecoveryConfig::sigma`]). The failed component is only evaluated when the
        // normal one pairs fewer than a third of the observations (its likelihood elsewhere is
        // negligible); the weight is the mixture's predictive likelihood and the pose is drawn
        // from the component chosen with its posterior probability.
        let mut recovered = false;
        let num_valid = valid.iter().filter(|v| **v).count();
        let paired = matches.iter().filter(|m| m.matched.is_some()).count();
        let recovery = self.config.recovery;
        let epsilon = self.config.particle.failure_probability;
        let recovery_sigma = if epsilon > 0.0 && epsilon < 1.0 { recovery.sigma } else { None };
        if let Some(s) = recovery_sigma {
            if p.map.len() > 0 && num_valid >= recovery.min_observations && 3 * paired < num_valid {
                let inflated = sigma + Matrix3::from_diagonal(&Vector3::new(s[0] * s[0], s[1] * s[1], s[2] * s[2]));
                let mut retry = associate(&p.map, p.pose, &inflated, segments, valid, &self.gates, scratch);
                let failed = propose(
                    &p.map,
                    p.pose,
                    &inflated,
                    segments,
                    &mut retry,
                    &self.gates,
                    &self.new_feature,
                    &self.floor,
                );
                let retry_paired = retry.iter().filter(|m| m.matched.is_some()).count();
                let normal = (1.0 - epsilon).ln() + proposal.log_likelihood;
                let other = epsilon.ln() + failed.log_likelihood;
                let top = normal.max(other);
                let mixture = top + ((normal - top).exp() + (other - top).exp()).ln();
                if mixture.is_finite() {
                    log_likelihood = mixture;
                    let u: f64 = StandardUniform.sample(&mut self.rng);
                    if retry_paired >= recovery.min_observations && u < (other - mixture).exp() {
                        matches = retry;
                        proposal = failed;
                        recovered = true;
                    }
                }
            }
        }
        let pose = sample_pose(proposal.mean, &proposal.covariance, &mut self.rng);
        p.pose = pose;
        p.pose_covariance = Matrix3::zeros();
        p.sampled_from = proposal.covariance;
        p.log_weight += self.config.particle.likelihood_exponent * log_likelihood;

        // The matched lines, from the sampled pose.
        let mut touched = Vec::new();
        for (i, m) in matches.iter_mut().enumerate() {
            let Some((id, _, _)) = m.matched else { continue };
            let Some(entry) = p.map.get(id) else { continue };
            let Some((line, c)) = maintenance::fuse_observation(entry, pose, &segments[i]) else {
                m.matched = None;
                m.rejected = Some(RejectReason::NumericalFailure);
                continue;
            };
            let mut e = entry.clone();
            e.set_line(line, c);
            e.segment = maintenance::grow_extent(
                &e,
                pose,
                &segments[i],
                &support[i],
                self.gates.max_gap,
                self.gates.max_support_gap,
            );
            e.observations += 1;
            e.last_seen_step = self.step;
            p.map.insert(id, e);
            touched.push(id);
        }
        // New lines from the unmatched, long enough observations.
        let mut created = vec![None; segments.len()];
        let mut too_short = vec![false; segments.len()];
        for (i, m) in matches.iter().enumerate() {
            let creates = matches!(
                m.rejected,
                Some(RejectReason::NoCandidate | RejectReason::OutsideGate { .. } | RejectReason::NoOverlap { .. })
            );
            if !creates {
                continue;
            }
            if segments[i].length() < self.config.new_lines.min_length {
                too_short[i] = true;
                continue;
            }
            let id = LineId(self.next_id);
            self.next_id = self.next_id.wrapping_add(1);
            let entry = maintenance::new_line(
                pose,
                &segments[i],
                &support[i],
                self.gates.max_gap,
                self.gates.max_support_gap,
                self.step,
            );
            p.map.insert(id, entry);
            created[i] = Some(id);
            touched.push(id);
        }
        // Corner links between lines this particle knows the observations as.
        let line_of =
            |i: usize| matches.get(i).and_then(|m| m.matched.map(|x| x.0)).or(created.get(i).copied().flatten());
        for corner in &extraction.corners {
            if let (Some(a), Some(b)) = (line_of(corner.first), line_of(corner.second)) {
                maintenance::link(&mut p.map, a, b);
            }
        }
        let merged = maintenance::merge_touched(&mut p.map, &touched, &self.config.merge, self.merge_gate, scratch);
        if self.config.drop.max_observations > 0 && !extraction.points.is_empty() {
            maintenance::drop_seen_through(
                &mut p.map,
                pose,
                beams,
                max_range,
                self.step,
                &self.config.drop,
                self.config.merge.duplicate_distance,
                scratch,
            );
        }
        ParticleOutcome { matches, created, too_short, merged, recovered }
    }

    /// The report of the best particle; its changes are the difference between the best map
    /// before the update (`before`) and the best map now, so that replaying them gives
    /// [`ParticleSlam::lines`] even when another particle became the best.
    fn report(&self, n: usize, outcome: ParticleOutcome, before: &LineMap) -> UpdateReport {
        let mut report = UpdateReport { recovered: outcome.recovered, ..UpdateReport::default() };
        report.observations = (0..n)
            .map(|index| {
                let m = &outcome.matches[index];
                let created = outcome.created[index];
                let rejected = if outcome.too_short[index] { Some(RejectReason::TooShort) } else { m.rejected };
                ObservationOutcome {
                    index,
                    matched: m.matched.map(|x| x.0),
                    innovation: m.matched.map(|x| x.1),
                    nis: m.matched.map(|x| x.2),
                    rejected,
                    created,
                    candidates: m.candidates(),
                }
            })
            .collect();
        report.new_lines = outcome.created.iter().flatten().copied().collect();
        report.merged = outcome.merged.iter().copied().filter(|(_, from)| before.get(*from).is_some()).collect();
        let after = &self.best().map;
        let same = |a: &map::MapEntry, b: &map::MapEntry| {
            let bits = |x: f64, y: f64| x.to_bits() == y.to_bits();
            a.observations == b.observations
                && bits(a.line.alpha, b.line.alpha)
                && bits(a.line.r, b.line.r)
                && a.segment.iter().zip(&b.segment).all(|(p, q)| bits(p.x, q.x) && bits(p.y, q.y))
                && a.covariance.iter().zip(b.covariance.iter()).all(|(x, y)| bits(*x, *y))
        };
        for (id, old) in before.iter() {
            match after.get(id) {
                None => {
                    report.changes.push(MapChange::Dropped(id));
                    if !report.merged.iter().any(|m| m.1 == id) {
                        report.removed.push(id);
                    }
                }
                Some(new) if !same(old, new) => report.changes.push(MapChange::Updated(id)),
                Some(_) => {}
            }
        }
        for (id, _) in after.iter() {
            if before.get(id).is_none() {
                report.changes.push(MapChange::Created(id));
            }
        }
        report
    }
}

#[cfg(test)]
mod tests;
