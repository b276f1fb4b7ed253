//! The SLAM front door: one [`Slam`] interface over three estimators of the map, the full EKF
//! ([`FilterKind::Full`]), the SmartROB-2 paper's simplified EKF ([`FilterKind::Simplified`])
//! and a Rao-Blackwellised particle filter over line maps ([`FilterKind::Particle`], the
//! paper's outlook; see [`ParticleConfig`]), with data association ([`Association`]), map
//! maintenance and an [`UpdateReport`] per update. Configuration: [`SlamConfig`].
//!
//! The particle filter runs the same steps per particle, without cross-covariances, and
//! reports its best particle (crate-private module `particle`). One EKF update
//! ([`Slam::update`]) does, in order:
//! 1. **Gating.** For every observation and map line, the innovation of the observed (α, r)
//!    against the predicted line-in-robot (observation model [`Line::to_child`](crate::geometry::Line::to_child)), its covariance
//!    S = H P Hᵀ + R (with the robot–line cross term in the full filter) and the NIS νᵀS⁻¹ν,
//!    against the χ²(2) gate at [`GatingConfig::probability`]; then the segment-overlap
//!    test: the observed segment moved into the map and projected on the map line must overlap
//!    the map segment or leave a gap of at most [`GatingConfig::max_gap`] (widened by
//!    twice the along-line σ of the endpoints from the pose uncertainty). Two collinear walls
//!    with a doorway between them are different features.
//! 2. **Association**: nearest neighbour or JCBB (Neira & Tardós 2001) over the gated pairs. When
//!    fewer than a third of the observations pair, the pose covariance is inflated once and the
//!    association retried (recovery from collisions and wheel slip, [`RecoveryConfig`]).
//! 3. **Update** of the estimator with all pairings at once.
//! 4. **Maintenance**: endpoints re-projected on the updated lines and extended by the
//!    observed segments, over the stretches their scan points cover (a segment fitted across a
//!    gap in its points does not grow a map segment over the gap); unmatched observations (long
//!    enough) become new lines; lines that now are the same wall are merged, and a worse
//!    estimate lying within a few centimetres of a better one is removed
//!    ([`MergeConfig::duplicate_distance`]); lines seen only a few times that the scan sees
//!    through, or explains by a better-known wall, are dropped (see
//!    [`DropConfig`]).
//! 5. Corner links from the extraction are recorded for [`Slam::chains`].
//!
//! Layout: `config` (kinds and [`SlamConfig`] with its sub-structs), `report` ([`UpdateReport`],
//! [`MapChange`]), `gating` (steps 1–2), `maintenance` (step 4: create, merge, duplicate, drop),
//! `estimator` (the trait every filter implements, and the observation model), `beams` (the
//! bearing index of the drop rule), and the filters `full` and `simplified`.

mod beams;
mod config;
mod estimator;
mod full;
mod gating;
mod maintenance;
mod report;
mod simplified;

pub use config::*;
pub use report::{MapChange, ObservationOutcome, RejectReason, UpdateReport};

pub(crate) use beams::{seen_through, BeamIndex};
pub(crate) use estimator::{observation_model, Estimator, NotPositiveDefinite, ObservationModel, Pairing};
pub(crate) use gating::{along_line_sigma, observation_is_valid};
pub(crate) use maintenance::{grow_by_pieces, new_line_extent, support_pieces, support_points};

use crate::association::chi2_quantile;
use crate::chain::{build_chains, Chain};
use crate::features::Extraction;
use crate::geometry::Pose2;
use crate::map::{Feature, LineId, MapLine, SegmentExtent};
use crate::particle::ParticleSlam;
use crate::sensor::OdometryIncrement;
use nalgebra::Matrix3;
use std::collections::BTreeSet;

/// SLAM over line features: pose and map, one interface over the three filters.
#[derive(Debug, Clone)]
pub struct Slam {
    backend: Backend,
}

/// The filter behind a [`Slam`].
#[derive(Debug, Clone)]
enum Backend {
    Ekf(Box<EkfSlam>),
    Particle(Box<ParticleSlam>),
}

/// Calls `$method` on whichever filter runs.
macro_rules! dispatch {
    ($self:ident . $method:ident ( $($arg:expr),* )) => {
        match &$self.backend {
            Backend::Ekf(f) => f.$method($($arg),*),
            Backend::Particle(f) => f.$method($($arg),*),
        }
    };
}

impl Slam {
    /// A map with the robot at its origin with zero covariance, and no lines.
    #[must_use]
    pub fn new(config: SlamConfig) -> Slam {
        let backend = match config.filter {
            FilterKind::Full | FilterKind::Simplified => Backend::Ekf(Box::new(EkfSlam::new(config))),
            FilterKind::Particle => Backend::Particle(Box::new(ParticleSlam::new(config))),
        };
        Slam { backend }
    }

    /// The configuration it runs with.
    #[must_use]
    pub fn config(&self) -> &SlamConfig {
        match &self.backend {
            Backend::Ekf(f) => &f.config,
            Backend::Particle(f) => f.config(),
        }
    }

    /// Number of updates so far.
    #[must_use]
    pub fn step(&self) -> u64 {
        dispatch!(self.step())
    }

    /// Number of map lines (of the best particle, for the particle filter).
    #[must_use]
    pub fn num_lines(&self) -> usize {
        dispatch!(self.num_lines())
    }

    /// Moves the robot by an odometry increment (the pose at the later instant in the robot
    /// frame at the earlier one) with its covariance. An increment with non-finite numbers is
    /// ignored; the covariance is symmetrised.
    pub fn predict(&mut self, odometry: &OdometryIncrement) {
        let q = odometry.covariance;
        if !odometry.delta.is_finite() || q.iter().any(|v| !v.is_finite()) {
            return;
        }
        let q = (q + q.transpose()) * 0.5;
        match &mut self.backend {
            Backend::Ekf(f) => f.estimator.predict(odometry.delta, &q),
            Backend::Particle(f) => f.predict(odometry, &q),
        }
    }

    /// The robot pose in the map frame (the best particle's, for the particle filter).
    #[must_use]
    pub fn pose(&self) -> Pose2 {
        dispatch!(self.pose())
    }

    /// The robot pose covariance (x, y, φ). For the particle filter, the weighted spread of the
    /// cloud (each particle's prediction covariance plus its offset from the weighted mean).
    #[must_use]
    pub fn pose_covariance(&self) -> Matrix3<f64> {
        dispatch!(self.pose_covariance())
    }

    /// The joint covariance of the state (x, y, φ, then α and r of every line in id order),
    /// symmetric, `3 + 2·num_lines` square. The simplified filter's robot–line and line–line
    /// blocks are zero: it neglects them. The particle filter's are zero too (given the
    /// trajectory its lines are independent): its pose block and each line's own 2×2.
    #[must_use]
    pub fn state_covariance(&self) -> nalgebra::DMatrix<f64> {
        dispatch!(self.state_covariance())
    }

    /// The particle cloud behind the estimate, as (pose, normalised weight): empty for the EKF
    /// filters, which keep one Gaussian.
    #[must_use]
    pub fn particle_cloud(&self) -> Vec<(Pose2, f64)> {
        match &self.backend {
            Backend::Ekf(_) => Vec::new(),
            Backend::Particle(f) => f.particle_cloud(),
        }
    }

    /// All map lines, sorted by id (the best particle's, for the particle filter).
    #[must_use]
    pub fn lines(&self) -> Vec<MapLine> {
        dispatch!(self.lines())
    }

    /// [`Slam::lines`] into `out` (cleared first), reusing its allocation.
    pub fn lines_into(&self, out: &mut Vec<MapLine>) {
        out.clear();
        match &self.backend {
            Backend::Ekf(f) => out.extend(f.map_lines()),
            Backend::Particle(f) => out.extend(f.map_lines()),
        }
    }

    /// [`Slam::corner_links`] into `out` (cleared first), reusing its allocation.
    pub fn corner_links_into(&self, out: &mut Vec<(LineId, LineId)>) {
        out.clear();
        match &self.backend {
            Backend::Ekf(f) => out.extend(f.corner_links.iter().copied()),
            Backend::Particle(f) => out.extend(f.corner_links()),
        }
    }

    /// One map line, `None` if the id does not (or no longer) exist.
    #[must_use]
    pub fn line(&self, id: LineId) -> Option<MapLine> {
        dispatch!(self.line(id))
    }

    /// The pairs of lines that extracted corners linked (smaller id first).
    #[must_use]
    pub fn corner_links(&self) -> Vec<(LineId, LineId)> {
        dispatch!(self.corner_links())
    }

    /// The chains of map segments and their open ends ([`build_chains`] with
    /// [`SlamConfig::chain`] and the corner links).
    #[must_use]
    pub fn chains(&self) -> Vec<Chain> {
        dispatch!(self.chains())
    }

    /// Associates the extraction with the map, updates the filter and maintains the map.
    /// See the module documentation for the steps.
    pub fn update(&mut self, extraction: &Extraction) -> UpdateReport {
        match &mut self.backend {
            Backend::Ekf(f) => f.update(extraction),
            Backend::Particle(f) => f.update(extraction),
        }
    }
}

/// The EKF behind [`Slam`] for [`FilterKind::Full`] and [`FilterKind::Simplified`].
#[derive(Debug, Clone)]
pub(crate) struct EkfSlam {
    config: SlamConfig,
    estimator: Box<dyn Estimator>,
    /// Parallel to the estimator's slots, sorted by id.
    features: Vec<Feature>,
    next_id: u32,
    step: u64,
    /// Pairs (smaller id, larger id) of lines that an extracted corner linked.
    corner_links: BTreeSet<(LineId, LineId)>,
    /// χ² gate thresholds by degrees of freedom (index 0 unused).
    gates: Vec<f64>,
    merge_gate: f64,
    new_line_gate: f64,
}

/// A configured probability clamped into (0, 1); `fallback` when it is NaN.
fn probability(p: f64, fallback: f64) -> f64 {
    if p.is_nan() {
        fallback
    } else {
        p.clamp(1e-6, 1.0 - 1e-12)
    }
}

impl EkfSlam {
    fn new(config: SlamConfig) -> EkfSlam {
        let estimator: Box<dyn Estimator> = match config.filter {
            FilterKind::Simplified => Box::new(simplified::SimplifiedEkf::new()),
            FilterKind::Full | FilterKind::Particle => Box::new(full::FullEkf::new()),
        };
        let p = probability(config.gating.probability, 0.99);
        EkfSlam {
            config,
            estimator,
            features: Vec::new(),
            next_id: 0,
            step: 0,
            corner_links: BTreeSet::new(),
            gates: (0..=2).map(|k| chi2_quantile(k, p)).collect(),
            merge_gate: chi2_quantile(2, probability(config.merge.probability, 0.99)),
            new_line_gate: chi2_quantile(2, probability(config.gating.new_line_probability, 0.9999)),
        }
    }

    /// Number of updates so far.
    #[must_use]
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Number of map lines.
    #[must_use]
    pub fn num_lines(&self) -> usize {
        self.features.len()
    }

    /// The robot pose in the map frame.
    #[must_use]
    pub fn pose(&self) -> Pose2 {
        self.estimator.pose()
    }

    /// The robot pose covariance (x, y, φ).
    #[must_use]
    pub fn pose_covariance(&self) -> Matrix3<f64> {
        self.estimator.pose_covariance()
    }

    /// The joint covariance of the state (x, y, φ, then α and r of every line in id order),
    /// symmetric, `3 + 2·num_lines` square. The simplified filter's robot–line and line–line
    /// blocks are zero: it neglects them.
    #[must_use]
    pub fn state_covariance(&self) -> nalgebra::DMatrix<f64> {
        let n = self.features.len();
        let e = &*self.estimator;
        let mut p = nalgebra::DMatrix::zeros(3 + 2 * n, 3 + 2 * n);
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&e.pose_covariance());
        for a in 0..n {
            let ra = e.robot_line_covariance(a);
            p.fixed_view_mut::<3, 2>(0, 3 + 2 * a).copy_from(&ra);
            p.fixed_view_mut::<2, 3>(3 + 2 * a, 0).copy_from(&ra.transpose());
            p.fixed_view_mut::<2, 2>(3 + 2 * a, 3 + 2 * a).copy_from(&e.line_covariance(a));
            for b in (a + 1)..n {
                let ab = e.line_line_covariance(a, b);
                p.fixed_view_mut::<2, 2>(3 + 2 * a, 3 + 2 * b).copy_from(&ab);
                p.fixed_view_mut::<2, 2>(3 + 2 * b, 3 + 2 * a).copy_from(&ab.transpose());
            }
        }
        (&p + p.transpose()) * 0.5
    }

    /// All map lines, sorted by id.
    #[must_use]
    pub fn lines(&self) -> Vec<MapLine> {
        self.map_lines().collect()
    }

    /// The map lines of [`EkfSlam::lines`], one by one.
    fn map_lines(&self) -> impl Iterator<Item = MapLine> + '_ {
        (0..self.features.len()).map(|s| self.map_line(s))
    }

    /// One map line, `None` if the id does not (or no longer) exist.
    #[must_use]
    pub fn line(&self, id: LineId) -> Option<MapLine> {
        self.slot_of(id).map(|s| self.map_line(s))
    }

    /// The pairs of lines that extracted corners linked (smaller id first).
    #[must_use]
    pub fn corner_links(&self) -> Vec<(LineId, LineId)> {
        self.corner_links.iter().copied().collect()
    }

    /// The chains of map segments and their open ends ([`build_chains`] with
    /// [`SlamConfig::chain`] and the corner links).
    #[must_use]
    pub fn chains(&self) -> Vec<Chain> {
        build_chains(&self.lines(), &self.corner_links(), &self.config.chain)
    }

    fn slot_of(&self, id: LineId) -> Option<usize> {
        self.features.binary_search_by_key(&id, |f| f.id).ok()
    }

    fn map_line(&self, slot: usize) -> MapLine {
        let f = &self.features[slot];
        MapLine {
            id: f.id,
            line: self.estimator.line(slot),
            covariance: self.estimator.line_covariance(slot),
            segment: f.segment,
            observations: f.observations,
        }
    }

    /// The χ² gate for `k` pairings (2k degrees of freedom).
    fn gate(&mut self, k: usize) -> f64 {
        while self.gates.len() <= 2 * k {
            let dof = self.gates.len();
            let p = probability(self.config.gating.probability, 0.99);
            self.gates.push(chi2_quantile(dof, p));
        }
        self.gates[2 * k]
    }

    /// Associates the extraction with the map, updates the filter and maintains the map.
    /// See the module documentation for the steps.
    pub fn update(&mut self, extraction: &Extraction) -> UpdateReport {
        self.step += 1;
        let segments = &extraction.segments;
        // Built again (not cloned) for a retry, which few updates need.
        let fresh_report = || UpdateReport {
            observations: (0..segments.len())
                .map(|index| ObservationOutcome {
                    index,
                    matched: None,
                    innovation: None,
                    nis: None,
                    rejected: None,
                    created: None,
                    candidates: Vec::new(),
                })
                .collect(),
            ..UpdateReport::default()
        };
        let mut report = fresh_report();
        // The lines before the update, to report those that changed (MapChange::Updated).
        let before: Vec<MapLine> = self.lines();

        // 1. Gating and 2. association.
        let (mut candidates, mut choice) = self.associate(segments, &mut report);
        // Recovery from an odometry failure (a collision, wheel slip): when most observations
        // fail against a map that should explain them, retry with the pose covariance inflated
        // and keep the retry if it pairs clearly more.
        let valid = report.num_valid();
        let paired = choice.iter().flatten().count();
        if let Some(sigma) = self.config.recovery.sigma {
            if !self.features.is_empty() && valid >= self.config.recovery.min_observations && 3 * paired < valid {
                let backup = self.estimator.clone();
                let q = Matrix3::from_diagonal(&nalgebra::Vector3::new(
                    sigma[0] * sigma[0],
                    sigma[1] * sigma[1],
                    sigma[2] * sigma[2],
                ));
                self.estimator.predict(Pose2::IDENTITY, &q);
                let mut retry_report = fresh_report();
                let (retry_candidates, retry_choice) = self.associate(segments, &mut retry_report);
                let retry_paired = retry_choice.iter().flatten().count();
                if retry_paired >= self.config.recovery.min_observations && retry_paired >= 2 * paired.max(1) {
                    report = retry_report;
                    report.recovered = true;
                    candidates = retry_candidates;
                    choice = retry_choice;
                } else {
                    self.estimator = backup;
                }
            }
        }
        let mut pairings = Vec::new();
        let mut paired_obs = Vec::new();
        for (i, c) in choice.iter().enumerate() {
            match c {
                Some(k) => {
                    let cand = &candidates[i][*k];
                    pairings.push(Pairing {
                        slot: cand.slot,
                        observed: segments[i].line,
                        noise: segments[i].covariance,
                    });
                    paired_obs.push((i, cand.slot));
                    let out = &mut report.observations[i];
                    out.matched = Some(self.features[cand.slot].id);
                    out.innovation = Some(cand.innovation);
                    out.nis = Some(cand.nis);
                }
                None => {
                    if let Some(best) = candidates[i].first() {
                        report.observations[i].rejected =
                            Some(RejectReason::NotJointlyCompatible { best_nis: best.nis });
                    }
                }
            }
        }

        // 3. Update.
        if self.estimator.update(&pairings).is_err() {
            // Fall back to one pairing at a time, skipping those that fail.
            let mut kept = Vec::new();
            for (pair, &(i, slot)) in pairings.iter().zip(&paired_obs) {
                if self.estimator.update(std::slice::from_ref(pair)).is_ok() {
                    kept.push((i, slot));
                } else {
                    let out = &mut report.observations[i];
                    out.matched = None;
                    out.innovation = None;
                    out.nis = None;
                    out.rejected = Some(RejectReason::NumericalFailure);
                }
            }
            paired_obs = kept;
        }

        // 4. Maintenance: extents on the moved lines, extension by the observed segments.
        for slot in 0..self.features.len() {
            let line = self.estimator.line(slot);
            self.features[slot].reproject(line);
        }
        let pose = self.estimator.pose();
        let support = support_points(extraction);
        let mut touched: Vec<LineId> = Vec::new();
        for &(i, slot) in &paired_obs {
            let line = self.estimator.line(slot);
            let obs = &segments[i];
            let f = &mut self.features[slot];
            let known = f.extent(line);
            let grown = match support_pieces(
                &support[i],
                line,
                pose,
                self.config.gating.max_gap,
                self.config.gating.max_support_gap,
            ) {
                Some(pieces) => grow_by_pieces(known, &pieces, self.config.gating.max_gap),
                None => known.union(SegmentExtent::of_points(
                    line,
                    pose.transform_point(obs.endpoints[0]),
                    pose.transform_point(obs.endpoints[1]),
                )),
            };
            f.segment = grown.endpoints(line);
            f.observations += 1;
            f.last_seen_step = self.step;
            f.contradicted = 0;
            touched.push(f.id);
        }
        self.create_lines(segments, &support, &mut report, &mut touched);
        self.record_corner_links(extraction, &report);
        self.merge_touched(&touched, &mut report);
        self.drop_vertex_bridges(&touched, &mut report);
        // The scan's beam index, built once for the drop rule and the end trim.
        let mut beams = None;
        self.drop_contradicted(extraction, &mut report, &mut beams);
        self.trim_seen_through_ends(extraction, &report, &mut beams);
        self.report_updated(&before, &mut report);
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::LineObservation;
    use crate::geometry::Line;
    use nalgebra::{Matrix2, Point2};

    /// An observation of the line (α, r) from `a` to `b` (robot frame), 20 points, σ 1 cm.
    fn wall(alpha: f64, r: f64, a: [f64; 2], b: [f64; 2]) -> LineObservation {
        LineObservation {
            line: Line { alpha, r },
            covariance: Matrix2::new(1e-4, 0.0, 0.0, 1e-4),
            endpoints: [Point2::new(a[0], a[1]), Point2::new(b[0], b[1])].into(),
            num_points: 20,
        }
    }

    #[test]
    fn invalid_observations_are_rejected_not_fused() {
        let mut slam = Slam::new(SlamConfig::default());
        let bad = LineObservation {
            line: Line { alpha: f64::NAN, r: 1.0 },
            covariance: Matrix2::identity(),
            endpoints: [Point2::new(1.0, 0.0), Point2::new(1.0, 1.0)].into(),
            num_points: 10,
        };
        let report = slam.update(&Extraction { segments: vec![bad], ..Extraction::default() });
        assert_eq!(report.observations[0].rejected, Some(RejectReason::InvalidObservation));
        assert!(slam.lines().is_empty());
    }

    /// Two walls seen from a moving robot: the full filter's joint covariance is symmetric
    /// positive semi-definite with robot–line correlation; the simplified one has zero
    /// off-diagonal blocks.
    #[test]
    fn state_covariance_shows_the_cross_terms_only_of_the_full_filter() {
        for filter in [FilterKind::Full, FilterKind::Simplified] {
            let mut slam = Slam::new(SlamConfig { filter, ..SlamConfig::default() });
            let odometry = OdometryIncrement {
                timestamp: 0.1,
                delta: Pose2::new(0.1, 0.0, 0.0),
                covariance: Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-4, 1e-4, 1e-4)),
            };
            slam.predict(&odometry);
            let scan = Extraction {
                segments: vec![
                    wall(0.0, 2.0, [2.0, -1.0], [2.0, 1.0]),
                    wall(std::f64::consts::FRAC_PI_2, 1.5, [-1.0, 1.5], [1.0, 1.5]),
                ],
                ..Extraction::default()
            };
            slam.update(&scan);
            let p = slam.state_covariance();
            assert_eq!(p.nrows(), 3 + 2 * slam.num_lines());
            assert!(slam.num_lines() == 2, "{filter}: {} lines", slam.num_lines());
            assert!((&p - p.transpose()).amax() < 1e-15);
            let min_eigen = p.clone().symmetric_eigen().eigenvalues.min();
            assert!(min_eigen > -1e-12, "{filter}: eigenvalue {min_eigen}");
            let cross = p.view((0, 3), (3, 4)).amax();
            match filter {
                FilterKind::Full => assert!(cross > 1e-6, "full filter: cross block {cross}"),
                _ => assert_eq!(cross, 0.0, "{filter}: cross block {cross}"),
            }
            assert!(slam.particle_cloud().is_empty());
        }
    }

    /// The allocation-reusing copies (`clone_from`, `lines_into`, `corner_links_into`) give
    /// what the plain ones give, into a destination that held something else.
    #[test]
    fn reusing_copies_equal_fresh_ones() {
        for filter in [FilterKind::Full, FilterKind::Particle] {
            let mut slam = Slam::new(SlamConfig { filter, ..SlamConfig::default() });
            let first = Extraction {
                segments: vec![wall(0.0, 2.0, [2.0, -1.0], [2.0, 1.0])],
                points: vec![Point2::new(2.0, 0.0); 7],
                point_segment: vec![Some(0); 7],
                ..Extraction::default()
            };
            let second = Extraction {
                segments: vec![
                    wall(0.0, 2.0, [2.0, -1.2], [2.0, 0.8]),
                    wall(std::f64::consts::FRAC_PI_2, 1.5, [-1.0, 1.5], [1.0, 1.5]),
                    wall(std::f64::consts::PI, 3.0, [-3.0, 1.0], [-3.0, -1.0]),
                ],
                points: vec![Point2::new(-3.0, 0.0); 3],
                point_segment: vec![None, Some(2), Some(1)],
                origins: vec![Point2::new(0.1, 0.0); 3],
                ..Extraction::default()
            };
            let r1 = slam.update(&first);
            let r2 = slam.update(&second);
            assert!(r2.observations.len() > r1.observations.len());
            for (dirty, source) in [(&r1, &r2), (&r2, &r1)] {
                let mut copy = dirty.clone();
                copy.clone_from(source);
                assert_eq!(&copy, source, "{filter}");
            }
            for (dirty, source) in [(&first, &second), (&second, &first)] {
                let mut copy = dirty.clone();
                copy.clone_from(source);
                assert_eq!(&copy, source);
            }
            let mut lines = vec![slam.lines()[0].clone(); 5];
            slam.lines_into(&mut lines);
            let fresh = slam.lines();
            assert_eq!(lines.len(), fresh.len(), "{filter}");
            for (a, b) in lines.iter().zip(&fresh) {
                assert_eq!(
                    (a.id, a.line, a.covariance, a.segment, a.observations),
                    (b.id, b.line, b.covariance, b.segment, b.observations)
                );
            }
            let mut links = vec![(LineId(9), LineId(10)); 4];
            slam.corner_links_into(&mut links);
            assert_eq!(links, slam.corner_links(), "{filter}");
        }
    }
}
