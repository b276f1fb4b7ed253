//! Configuration of [`Slam`](super::Slam): the estimator and association kinds
//! ([`FilterKind`], [`Association`]) and [`SlamConfig`], grouped by the step of the update it
//! tunes — gating ([`GatingConfig`]), new lines ([`NewLineConfig`]), merging and duplicates
//! ([`MergeConfig`]), the drop rule ([`DropConfig`]), recovery from odometry failures
//! ([`RecoveryConfig`]), JCBB limits ([`JcbbConfig`]) and chains. Every `Default` gives the
//! documented values.

use crate::chain::ChainConfig;
use std::fmt;
use std::str::FromStr;

/// Which estimator runs the stochastic map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum FilterKind {
    /// Full EKF: full covariance with all robot–line and line–line correlations.
    #[default]
    Full,
    /// The paper's simplified EKF: robot 3×3 and one 2×2 per line, no cross terms.
    Simplified,
    /// Rao-Blackwellised particle filter (FastSLAM 2.0): each particle a pose and its own map
    /// of independent 2×2 line EKFs, with its own data association ([`ParticleConfig`]).
    Particle,
}

impl FilterKind {
    /// Every kind, in the order of tables and comparisons.
    pub const ALL: [FilterKind; 3] = [FilterKind::Full, FilterKind::Simplified, FilterKind::Particle];
}

/// Which data association runs in [`Slam::update`](super::Slam::update).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Association {
    /// Each observation takes its individually compatible map line with the smallest NIS.
    NearestNeighbour,
    /// Joint compatibility branch and bound (Neira & Tardós 2001).
    #[default]
    Jcbb,
}

/// A name that is not one of the valid values of a [`FilterKind`] or [`Association`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{given}' (valid: {valid})")]
pub struct ParseKindError {
    what: &'static str,
    given: String,
    valid: &'static str,
}

impl FromStr for FilterKind {
    type Err = ParseKindError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "full" => Ok(FilterKind::Full),
            "simplified" => Ok(FilterKind::Simplified),
            "particle" => Ok(FilterKind::Particle),
            _ => Err(ParseKindError { what: "filter", given: s.to_owned(), valid: "full, simplified, particle" }),
        }
    }
}

impl fmt::Display for FilterKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FilterKind::Full => "full",
            FilterKind::Simplified => "simplified",
            FilterKind::Particle => "particle",
        })
    }
}

impl FromStr for Association {
    type Err = ParseKindError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "nn" => Ok(Association::NearestNeighbour),
            "jcbb" => Ok(Association::Jcbb),
            _ => Err(ParseKindError { what: "association", given: s.to_owned(), valid: "nn, jcbb" }),
        }
    }
}

impl fmt::Display for Association {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Association::NearestNeighbour => "nn",
            Association::Jcbb => "jcbb",
        })
    }
}

/// Everything [`Slam`](super::Slam) can be tuned with, grouped by the step it tunes. `Default`
/// gives the documented values.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SlamConfig {
    /// The estimator (default [`FilterKind::Full`]).
    pub filter: FilterKind,
    /// The association (default [`Association::Jcbb`]). Measured on the crate's synthetic
    /// sequences (`tests/consistency.rs`, 50 seeded runs each, full EKF): on the nominal loop
    /// both make no wrong pairing; on the cluttered room with 6× the odometry noise and a scan
    /// every 1.2 m, nearest neighbour paired 149 of 5911 observations with the wrong wall
    /// (2.5%) and JCBB 120 of 5885 (2.0%), at a similar pose NEES (7.7 and 7.6). JCBB costs
    /// more only when observations have several candidates.
    pub association: Association,
    /// Individual and joint gates, segment overlap (step 1).
    pub gating: GatingConfig,
    /// When an unmatched observation becomes a map line.
    pub new_lines: NewLineConfig,
    /// When two map lines are one wall (merge) or one is a worse copy of the other (duplicate).
    pub merge: MergeConfig,
    /// When a little-observed line that the scan contradicts is removed.
    pub drop: DropConfig,
    /// Recovery from odometry failures (collisions, wheel slip).
    pub recovery: RecoveryConfig,
    /// Limits of the JCBB search.
    pub jcbb: JcbbConfig,
    /// Rules for [`Slam::chains`](super::Slam::chains).
    pub chain: ChainConfig,
    /// The particle filter ([`FilterKind::Particle`] only).
    pub particle: ParticleConfig,
}

/// The particle filter of [`FilterKind::Particle`]. It reads the gates, new-line, merge, drop
/// and recovery settings of [`SlamConfig`] as the EKF does, per particle; association is
/// always nearest neighbour (the particles carry the alternatives that JCBB would weigh).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleConfig {
    /// Number of particles (default 30; at least 1 is used).
    pub particles: usize,
    /// Seed of the filter's random draws (pose samples, resampling; rand's xoshiro256++,
    /// which is reproducible across platforms), default 1: the same seed and inputs give the
    /// same estimate, bit for bit, on the same build.
    pub seed: u64,
    /// Resample when the effective sample size N_eff = 1/Σw² falls below this fraction of the
    /// particle count (default 0.5; 0 never resamples, 1 resamples at every update).
    pub resample_threshold: f64,
    /// Cell of the per-particle spatial index of lines, metres (default 2.0).
    pub cell_size: f64,
    /// Share of the prediction covariance added to the proposal's covariance after the
    /// observations sharpened it (default 0), for more spread among the samples of one parent.
    /// A 1 mm, 1 mm, 0.01° floor is always added, so the covariance stays positive definite.
    /// Measured on the tuning logs (30 particles, seed 1, ε 0.3): 0.01 gave Intel 0.518 m and
    /// ACES 0.265 m against 0.078 m and 0.198 m at 0; 0.1 gave 1.423 m and 0.616 m.
    pub proposal_floor: f64,
    /// Exponent of the observation likelihood in the weight (default 1: the plain FastSLAM 2.0
    /// weight). Below 1 it tempers the weights (for errors of the lines of one scan that are
    /// correlated while their covariances treat them as independent); on the tuning logs 0.5
    /// did worse (Intel 0.997 m, ACES 0.310 m at ε 0.3, seed 1).
    pub likelihood_exponent: f64,
    /// Probability ε that the odometry failed between two updates, given that the normal
    /// step pairs fewer than a third of the observations (when [`RecoveryConfig`] tries its
    /// retry; default 0.5): the motion model is then the mixture (1 − ε) N(Σ) + ε N(Σ + Σ_r),
    /// Σ_r from [`RecoveryConfig::sigma`], each particle weighed by the mixture's predictive
    /// likelihood and its pose drawn from a component chosen by its posterior probability.
    /// 0 (or 1) disables the failed component. Chosen on Intel and ACES at 30 particles, mean
    /// relation error over seeds 1–4 (Intel, ACES): ε 0 gave 1.260 m and 0.513 m (seed 1 only),
    /// 0.1 gave 0.419 m and 0.264 m, 0.3 gave 0.510 m and 0.226 m, 0.5 gave 0.357 m and 0.287 m
    /// (lowest mean of the two); single seeds vary by a factor of four.
    pub failure_probability: f64,
}

impl Default for ParticleConfig {
    fn default() -> Self {
        ParticleConfig {
            particles: 30,
            seed: 1,
            resample_threshold: 0.5,
            cell_size: 2.0,
            proposal_floor: 0.0,
            likelihood_exponent: 1.0,
            failure_probability: 0.5,
        }
    }
}

/// Gating of observations against map lines (step 1 of the update).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GatingConfig {
    /// Probability of the individual χ²(2) gate and of the joint χ²(2k) gate (default 0.99:
    /// 9.21 for one observation). Probabilities are clamped into (0, 1); NaN means the default.
    pub probability: f64,
    /// Largest gap along the line between an observed segment and a map segment for them to be
    /// matched, metres (default 0.25), widened by twice the along-line σ of the observed
    /// endpoints from the pose uncertainty (at most [`GatingConfig::max_slack`]). Together
    /// smaller than a doorway.
    pub max_gap: f64,
    /// Cap on the widening of [`GatingConfig::max_gap`] by the pose uncertainty, metres
    /// (default 0.25). The absolute pose uncertainty overstates how far the robot is off
    /// relative to the map it is correlated with; uncapped, the two collinear walls on either
    /// side of a doorway end up matched to one line after a long drive.
    pub max_slack: f64,
    /// An unmatched observation whose NIS against a map line it overlaps is below the χ²(2)
    /// quantile at this probability (default 0.9999: 18.4) is a near miss: neither fused nor
    /// made a new line ([`RejectReason::NearMiss`](super::RejectReason::NearMiss)). A true
    /// observation fails the match gate now and then (1% of them at 0.99); without this band
    /// each failure would duplicate a wall.
    pub new_line_probability: f64,
    /// Two neighbouring supporting points of an observed segment farther apart than this, along
    /// the line, leave the stretch between them unseen however sparse the scan is there:
    /// it never grows a map segment (metres, default 0.8). A far or grazing view spaces the
    /// points of a wall by a metre and more, as wide as a door: without this cap the sparse
    /// points on both sides of a door in a thin wall make one segment across the door.
    /// Smaller than the narrowest door the robot passes (0.9 m).
    pub max_support_gap: f64,
}

impl Default for GatingConfig {
    fn default() -> Self {
        GatingConfig {
            probability: 0.99,
            max_gap: 0.25,
            max_slack: 0.25,
            new_line_probability: 0.9999,
            max_support_gap: 0.8,
        }
    }
}

/// When an unmatched observation becomes a new map line (state augmentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewLineConfig {
    /// Shorter unmatched observations do not create lines, metres (default 0.25).
    pub min_length: f64,
}

impl Default for NewLineConfig {
    fn default() -> Self {
        NewLineConfig { min_length: 0.25 }
    }
}

/// Merging of map lines that became the same wall, and removal of worse duplicates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MergeConfig {
    /// Probability of the χ²(2) test on the difference of two map lines for a merge
    /// (default 0.99).
    pub probability: f64,
    /// Largest gap between the extents of two map lines that are merged, metres (default 0.25).
    pub max_gap: f64,
    /// Largest angle between two merged lines, radians (default 5°): a guard for very uncertain
    /// lines.
    pub max_angle: f64,
    /// Largest distance of either endpoint of one merged segment from the other's line, metres
    /// (default 0.15): the same guard.
    pub max_distance: f64,
    /// Two overlapping lines within this angle (radians, default 1°) and whose endpoints lie
    /// within [`MergeConfig::close_distance`] of the other line are merged whatever their
    /// covariance says: two very certain estimates of one wall can disagree by a few millimetres
    /// more than their χ² test allows.
    pub close_angle: f64,
    /// See [`MergeConfig::close_angle`], metres (default 0.03).
    pub close_distance: f64,
    /// Duplicate rule, metres (default 0.05: the LMS200's ±20 mm worst-case range error on each
    /// of two estimates, and a little): a map line whose two endpoints lie within this distance
    /// of a line with more observations, within [`MergeConfig::max_angle`] of it and inside
    /// its extent (grown by [`MergeConfig::max_gap`] at each end) is a second, worse estimate
    /// of that wall that the merge test refused (its χ² test fails between two confident
    /// estimates a degree apart); it is removed, and its corner links pass to the other. The
    /// same distance says when a scan point is explained by a map line in the drop rule
    /// ([`DropConfig`]). A duplicate farther off (a ghost wall of an inconsistent filter) is
    /// not touched. 0 disables both.
    pub duplicate_distance: f64,
    /// A line created in the current update merges into another only under the joint χ²
    /// test of the two (the new line's covariance holds the observation's noise and its
    /// correlation with the pose), never by the closeness rule or the marginal test (default
    /// true). Without it, an observation that the gate refused against a line becomes a new
    /// line and is merged into that line at once: a wrong pairing by the back door (seen on the
    /// Intel log, scans 1852–1859).
    pub new_line_joint_test: bool,
    /// The vertex-bridge rule, radians (0: off; default): a map line whose one end lies on
    /// one map line and whose other end lies on another (within
    /// [`MergeConfig::duplicate_distance`] of each), the two turning by at most this angle,
    /// meeting inside it and each covering its side of it (within [`MergeConfig::max_gap`]),
    /// with its direction between theirs and at least [`VERTEX_BRIDGE_MIN_OFFSET`] from each, is
    /// one segment fitted across the blunt vertex of two short faces (a scan from farther off,
    /// which does not resolve the vertex) and is removed: the two faces describe the place.
    /// Within 0.10 m of both faces but more than 5° from either, it would be a ghost wall.
    pub vertex_bridge_max_turn: f64,
}

/// Least angle between a vertex bridge and each of its two faces, radians (4°): a line closer
/// to one face stands for that face (the metrics match within 5°), and is kept. Without it the
/// rule removed thousands of lines a run on building maps imported at one pixel's tolerance,
/// lines fitted along walls whose pixel-traced edges zigzag by a few degrees, and the pose was
/// lost more often (g4s_office and intel imported with the defaults, seeds 1–2: mean precision
/// 0.53 without the rule, at a3c6d4b; 0.26 with it and no such limit; 0.50 with 4°, and the
/// explorer's finish distance); on the generated
/// tuning runs it changes nothing (117 of 120 meeting every floor either way).
pub const VERTEX_BRIDGE_MIN_OFFSET: f64 = 4.0 * std::f64::consts::PI / 180.0;

impl Default for MergeConfig {
    fn default() -> Self {
        MergeConfig {
            probability: 0.99,
            max_gap: 0.25,
            max_angle: 5f64.to_radians(),
            max_distance: 0.15,
            close_angle: 1f64.to_radians(),
            close_distance: 0.03,
            duplicate_distance: 0.05,
            new_line_joint_test: false,
            vertex_bridge_max_turn: 0.0,
        }
    }
}

/// The drop rule: a line with at most [`DropConfig::max_observations`] observations, not
/// matched in the current update, is removed when the current scan sees through it: of its
/// sample points (every 0.1 m along the segment) that a beam points at (within 1.5°), at least
/// [`DropConfig::min_samples`] and at least [`DropConfig::fraction`] of them are contradicted:
/// the beam's hit is farther than the segment by more than [`DropConfig::margin`] (the scan
/// sees through it), or it is at the segment (within the margin) but lies within
/// [`MergeConfig::duplicate_distance`] of another map segment with more observations, nearer to
/// that one than to the suspect (the scan explains the place by a known wall: the suspect was a
/// bad fit, e.g. a segment cutting a corner or overshooting it at an angle).
///
/// Lines seen more often, up to [`DropConfig::max_observations_repeated`], go when the scan
/// contradicts them in [`DropConfig::repeat`] updates since they were last matched: a person
/// who stood still while the robot passed, then walked away, or a box that was moved. Only
/// updates whose association is healthy count (no recovery, at least half of the valid
/// observations matched): a robot that lost its pose sees through every wall at once and must
/// not erase its map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DropConfig {
    /// Lines with at most this many observations are suspects (default 1: seen once). Set to
    /// 0 to never drop.
    pub max_observations: u32,
    /// Metres (default 0.2).
    pub margin: f64,
    /// Share of the looked-at samples that must be contradicted (default 0.5).
    pub fraction: f64,
    /// Contradicted samples needed at least (default 3).
    pub min_samples: usize,
    /// Lines with more than [`DropConfig::max_observations`] and at most this many
    /// observations go after [`DropConfig::repeat`] contradicting updates (default 0: off;
    /// simulated runs use 30).
    pub max_observations_repeated: u32,
    /// Contradicting updates since the last match that drop a line of the repeated rule
    /// (default 3).
    pub repeat: u32,
    /// [`DropConfig::fraction`] of the repeated rule, which counts only beams
    /// that pass through the line (default 0.8: the ends of a short map segment that overshoots
    /// its wall by a beam spacing are seen past).
    pub repeated_fraction: f64,
    /// At most this much (metres) is trimmed off each end of a map segment per update where
    /// the scan sees through it (default 0: off; simulated runs use 0.5). A wall seen edge-on
    /// from far gives readings spaced as widely as a door beside it, so a segment fitted there
    /// runs into the door; once a beam at a fair incidence passes where the segment's end lies,
    /// the end comes back to the last stretch no beam passes. Only in updates whose association
    /// is healthy, on lines seen at least ten times, never below 0.3 m of segment.
    pub end_trim: f64,
}

impl Default for DropConfig {
    fn default() -> Self {
        DropConfig {
            max_observations: 1,
            margin: 0.2,
            fraction: 0.5,
            min_samples: 3,
            max_observations_repeated: 0,
            repeat: 3,
            repeated_fraction: 0.8,
            end_trim: 0.0,
        }
    }
}

/// Recovery from odometry failures (collisions, wheel slip): when the map is not empty, at
/// least [`RecoveryConfig::min_observations`] observations are valid and fewer than a third of
/// them pair, the association is retried after adding [`RecoveryConfig::sigma`] to the pose
/// uncertainty; the retry is kept, and the inflation with it, if it pairs at least that many
/// observations and at least twice as many as before.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveryConfig {
    /// Standard deviations added to the pose (x and y in metres, φ in radians, map frame),
    /// default `Some([0.1, 0.1, 10°])`; `None` disables the recovery.
    pub sigma: Option<[f64; 3]>,
    /// Valid observations needed to try, and pairings the retry must reach (default 3).
    pub min_observations: usize,
}

impl Default for RecoveryConfig {
    fn default() -> Self {
        RecoveryConfig { sigma: Some([0.1, 0.1, 10f64.to_radians()]), min_observations: 3 }
    }
}

/// Limits of the JCBB search (Neira & Tardós 2001).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JcbbConfig {
    /// JCBB runs only when at most this many observations have a candidate (default 40);
    /// beyond that (a cluttered scan) nearest neighbour is used for the update, since each JCBB
    /// node costs O(k²) in the k pairings so far.
    pub max_observations: usize,
    /// Node budget of one search (default 20 000); the best hypothesis found so far is used
    /// when it runs out.
    pub node_budget: usize,
}

impl Default for JcbbConfig {
    fn default() -> Self {
        JcbbConfig { max_observations: 40, node_budget: 20_000 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_parse_and_print() {
        for kind in FilterKind::ALL {
            assert_eq!(kind.to_string().parse::<FilterKind>(), Ok(kind));
        }
        for a in [Association::NearestNeighbour, Association::Jcbb] {
            assert_eq!(a.to_string().parse::<Association>(), Ok(a));
        }
        let err = "ekf".parse::<FilterKind>().unwrap_err().to_string();
        assert_eq!(err, "unknown filter 'ekf' (valid: full, simplified, particle)");
        let err = "x".parse::<Association>().unwrap_err().to_string();
        assert!(err.contains("nn, jcbb"), "{err}");
    }
}
