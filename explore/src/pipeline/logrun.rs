//! The log source of the pipeline: SLAM over a recorded or real laser log (CARMEN), with the
//! update-spacing policy of real logs. Entry points: [`LogRunConfig`], [`run_log`] (a
//! [`LogRun`], written by [`RunRecord::write`]).
//!
//! On a real log the filter is updated once the robot has moved or turned enough since the last
//! update (as GMapping does with its `linearUpdate`/`angularUpdate`), not with every scan: at 5 Hz
//! consecutive scans of a slow robot see the same walls with the same systematic errors (walls
//! that are not quite flat, clutter), and fusing each as an independent measurement makes the
//! map overconfident. The odometry in between is compounded into one increment, and the noise
//! model is applied to that increment, so that its parameters mean "σ per metre (per radian)
//! between two updates", whatever the scan rate of the log.

use crate::output::steps::{StepsHeader, StepsKind, STEPS_FORMAT, STEPS_VERSION};
use crate::output::OutputError;
use crate::pipeline::odometry::OdometryPreprocessor;
use crate::pipeline::process::{Conditioning, FrameTruth, Pipeline, PipelineConfig, UpdateSpacing};
use crate::pipeline::record::{Ended, RunRecord, Source};
use crate::pipeline::run::{SensorCompensation, DEFAULT_SNAPSHOT_EVERY};
use smartrob_slam::extraction::ExtractionConfig;
use smartrob_slam::filter::{
    DropConfig, FilterKind, GatingConfig, MergeConfig, NewLineConfig, RecoveryConfig, SlamConfig,
};
use smartrob_slam::log::{open_log, LogError, LogOptions};
use smartrob_slam::scanmatch::ScanMatchConfig;
use smartrob_slam::{OdometryNoiseModel, Pose2};
use std::path::{Path, PathBuf};

/// Settings of a log run.
#[derive(Debug, Clone)]
pub struct LogRunConfig {
    /// Reader settings (noise model for the log's odometry, range noise, malformed-line policy).
    /// On a real log the noise model is applied to the odometry between two updates (see the
    /// module documentation).
    pub log: LogOptions,
    /// Extraction settings.
    pub extraction: ExtractionConfig,
    /// Filter settings.
    pub slam: SlamConfig,
    /// Stop after this many scans (all when `None`).
    pub max_scans: Option<usize>,
    /// The filter is updated with a scan only once the robot has moved this far since the last
    /// update (odometry), metres; the increments in between are compounded into one prediction.
    pub update_distance: f64,
    /// …or turned this much, radians.
    pub update_angle: f64,
    /// Standard deviations (α in radians, r in metres) added in quadrature to the covariance of
    /// every extracted line before the update: the model error of real walls (not flat, not
    /// straight, clutter against them), which the per-beam range noise does not describe.
    pub observation_sigma_floor: [f64; 2],
    /// Extracted segments with fewer supporting points are not given to the filter.
    pub min_observation_points: usize,
    /// Seconds by which the odometry pose of a scan is ahead of the scan: the pose used is
    /// moved back by this along the last odometry increment (linear interpolation).
    pub odometry_latency: f64,
    /// Gain of the odometry self-calibration (0 disables it): the heading corrections of the
    /// updates are regressed, by normalised least mean squares, on the path driven and the angle
    /// turned since the previous update, and the systematic heading error so learnt
    /// (rad per metre, rad per radian) is added to every later increment.
    pub odometry_calibration_gain: f64,
    /// Take the direction of travel from the logged velocity: a frame whose `ODOM` lines since
    /// the previous frame have a mean tv below −[`BACKWARD_TV`] while its odometry increment
    /// moves forward has the increment's translation negated (its rotation kept). The Freiburg
    /// 079 log integrates its odometry pose with |tv|: in its 513 `ODOM` lines with tv < 0 the
    /// pose moves forward along the heading while the relations show the robot backing up by
    /// as much (scans 1400–1434: odometry +0.41 to +0.56 m, true −0.40 to −0.53 m per four
    /// scans). Logs whose tv is 0 throughout (Intel, ACES) are unchanged. Default on.
    pub odometry_sign_from_velocity: bool,
    /// Scan matching against the last update's scan: the prediction's motion at an update
    /// (fused with the compounded odometry) and the poses of the scans in between
    /// ([`PipelineConfig::scan_matching`](crate::pipeline::process::PipelineConfig::scan_matching)).
    /// Off by default: on the tuning logs it moves the relation error both ways, with no
    /// setting better on both (README, "Scan matching"); `slam --scan-matching` turns
    /// [`LOG_SCAN_MATCHING`] on.
    pub scan_matching: Option<ScanMatchConfig>,
    /// Where to write the per-step record (`steps.jsonl.gz`), if anywhere.
    pub steps: Option<PathBuf>,
}

/// The scan matcher of `slam --scan-matching`: [`ScanMatchConfig::default`] with each point's
/// residual σ at 0.4 m, so that a scan's 180–360 correlated residuals weigh about as much as
/// the odometry over 0.25 m (at the default's 0.05 m the match alone decides and the filter's
/// gates tighten around it). Of σ ∈ {0.1, 0.2, 0.3, 0.4, 0.6, 0.8} × search radius
/// ∈ {0.2, 0.3, 0.5} m on the tuning logs, the one whose worse log is farthest below its floor
/// (Intel < 0.220 m, ACES < 0.173 m: 0.180 and 0.153 m).
pub const LOG_SCAN_MATCHING: ScanMatchConfig = ScanMatchConfig {
    max_distance: 0.3,
    point_sigma: 0.4,
    iterations: 20,
    min_matches: 30,
    prior_gate: 16.27,
    normal_radius: 0.25,
};

/// Mean tv below minus this (m/s) means the robot was backing up (see
/// [`LogRunConfig::odometry_sign_from_velocity`]).
pub const BACKWARD_TV: f64 = 0.01;

/// The odometry error model of [`LogRunConfig::first_search`], applied to the odometry between
/// two filter updates. Measured on the relations of the three benchmark logs (odometry against
/// the true relation, scans about 0.3 m apart): the heading errs by 0.01–0.06 rad per 0.3 m,
/// with a systematic part in Intel (its odometry turns −0.063 rad per metre driven), the position
/// by 1–5 cm per 0.3 m, in-place turns by 3–10 %. Larger values let the gates accept more wrong
/// pairings in clutter; smaller ones make the filter lose the walls after a turn. The
/// translational σ (0.035 m/m, was 0.05) was chosen by the first `smartrob tune` on Intel and
/// ACES (see [`LogRunConfig::first_search`]); [`LogRunConfig::default`] uses
/// [`REAL_LOG_ODOMETRY_NOISE_UPDATE`], for its sparser updates.
pub const REAL_LOG_ODOMETRY_NOISE: OdometryNoiseModel = OdometryNoiseModel {
    sigma_per_metre: 0.035,
    sigma_turn_per_metre: 0.15,
    sigma_per_radian: 0.1,
    sigma_floor: [1e-3, 1e-3, 2e-3],
};

/// The odometry error model of [`LogRunConfig::default`] (chosen by the robust search, see
/// there): 0.05 m per metre, 0.05 rad per metre driven, 0.05 rad per radian turned, between
/// updates 0.5 m or 10° apart.
pub const REAL_LOG_ODOMETRY_NOISE_UPDATE: OdometryNoiseModel = OdometryNoiseModel {
    sigma_per_metre: 0.05,
    sigma_turn_per_metre: 0.05,
    sigma_per_radian: 0.05,
    sigma_floor: [1e-3, 1e-3, 2e-3],
};

impl Default for LogRunConfig {
    /// Settings for real logs, chosen on the tuning logs Intel and ACES only; Freiburg 079 is the
    /// validation log and chose nothing. Of every configuration that the two searches of
    /// `smartrob tune` ran on this code's tuning logs, the one that meets both tuning floors of
    /// issue 12 (Intel < 0.220 m and ACES < 0.173 m, scan matching's errors in Kümmerle et al.
    /// 2009) with the lowest worst relative error: a configuration the robust search
    /// (`smartrob tune --out docs/tune/robust`: objective `worst`, neighbour smoothing, from
    /// [`LogRunConfig::hand_searched`]) ran in its second round (objective 0.671: Intel
    /// 0.135 m, ACES 0.072 m), where its smoothed judgement moved on to a configuration worse on
    /// its own (1.239). The first search's choice ([`LogRunConfig::first_search`]: Intel
    /// 0.084 m, ACES 0.226 m on this code) misses the ACES floor. Against the hand-searched start
    /// it changes:
    /// - an update every 0.5 m (was 0.25 m) or 10° (was 2.9°) of odometry motion;
    /// - the odometry σs between updates ([`REAL_LOG_ODOMETRY_NOISE_UPDATE`]): 0.05 rad per
    ///   metre driven (was 0.15) and per radian turned (was 0.1);
    /// - a 20 ms latency of the scans against the odometry, and odometry self-calibration with
    ///   gain 0.02 (was 0);
    /// - σ floors of 0.01 rad and 0.03 m on every observed segment's (α, r) (were 0 and 0.01 m);
    /// - gates at 0.999 (was 0.99) with the near-miss band at 0.999 (was 0.9999);
    /// - the merge test at 0.95 (was 0.99), the duplicate rule at 0.10 m (was 0.05);
    /// - no drop rule (it dropped lines seen once that a later scan saw through);
    /// - recovery from odometry failures with σ = 0.1 m, 0.1 m, 10° (was 0.2 m, 0.2 m, 20°).
    ///
    /// Kept: 0.5 m (and 5 points) extracted segments, new lines from segments of at least 0.6 m,
    /// no point minimum, JCBB, the joint-test-only merge of new lines off. The objective is rough
    /// (neighbouring grid values differ by a factor of two or more): read these as the best point
    /// found, not a smooth optimum.
    ///
    /// Not searched, off: the extractor's trim of corner samples below the point minimum
    /// (`ExtractionConfig::trim_below_min_points`, on in simulated runs, `slam
    /// --trim-below-min-points`).
    fn default() -> Self {
        let first = LogRunConfig::first_search();
        LogRunConfig {
            log: LogOptions { odometry_noise: REAL_LOG_ODOMETRY_NOISE_UPDATE, ..first.log },
            slam: SlamConfig {
                new_lines: NewLineConfig { min_length: 0.6 },
                gating: GatingConfig { probability: 0.999, new_line_probability: 0.999, ..first.slam.gating },
                merge: MergeConfig { probability: 0.95, duplicate_distance: 0.1, ..first.slam.merge },
                drop: DropConfig { max_observations: 0, ..first.slam.drop },
                recovery: RecoveryConfig { sigma: Some([0.1, 0.1, 10f64.to_radians()]), ..first.slam.recovery },
                ..first.slam
            },
            update_distance: 0.5,
            update_angle: 0.175,
            observation_sigma_floor: [0.01, 0.03],
            odometry_latency: 0.02,
            odometry_calibration_gain: 0.02,
            ..first
        }
    }
}

impl LogRunConfig {
    /// The settings that the first `smartrob tune` chose (coordinate descent, objective the mean
    /// of the two tuning logs' relative errors, two rounds, 114 configurations;
    /// `docs/tune/tune.md`), the default for real logs until the robust search: relative to the
    /// hand search it started from (objective 1.000: Intel 0.178 m, ACES 0.314 m at the time),
    /// - `update_angle` 0.05 → 0.105 rad (2.9° → 6°): objective 0.742;
    /// - [`REAL_LOG_ODOMETRY_NOISE`]'s `sigma_per_metre` 0.05 → 0.035 m/m: 0.688;
    /// - `odometry_calibration_gain` 0 → 0.1: 0.664;
    /// - new lines only from segments of at least 1.0 m (was 0.6 m): 0.612;
    /// - merge test probability 0.99 → 0.95: 0.516 (Intel 0.120 m, ACES 0.113 m).
    ///
    /// Kept by that search: an update every 0.25 m, the other odometry σs, no latency, 1 cm
    /// added to every segment's σ_r, no α floor, no point minimum, 0.5 m (and 5 points)
    /// extracted segments, gates at 0.99 (near-miss band 0.9999), the duplicate rule at 5 cm,
    /// the drop rule for lines seen once, recovery from odometry failures with σ = 0.2 m, 0.2 m,
    /// 20°, JCBB, and the joint-test-only merge of new lines off.
    #[must_use]
    pub fn first_search() -> Self {
        LogRunConfig {
            log: LogOptions { odometry_noise: REAL_LOG_ODOMETRY_NOISE, ..LogOptions::default() },
            extraction: ExtractionConfig {
                min_length: 0.5,
                min_points: 5,
                trim_below_min_points: false,
                ..ExtractionConfig::default()
            },
            slam: SlamConfig {
                new_lines: NewLineConfig { min_length: 1.0 },
                // No cap on unseen support gaps: what the search saw (the cap came after it, for
                // the simulated worlds' thin-wall doors, and is not yet searched on the logs).
                gating: GatingConfig { probability: 0.99, max_support_gap: f64::INFINITY, ..GatingConfig::default() },
                merge: MergeConfig { probability: 0.95, ..MergeConfig::default() },
                recovery: RecoveryConfig { sigma: Some([0.2, 0.2, 20f64.to_radians()]), ..RecoveryConfig::default() },
                ..SlamConfig::default()
            },
            max_scans: None,
            update_distance: 0.25,
            update_angle: 0.105,
            observation_sigma_floor: [0.0, 0.01],
            min_observation_points: 0,
            odometry_latency: 0.0,
            odometry_calibration_gain: 0.1,
            odometry_sign_from_velocity: true,
            scan_matching: None,
            steps: None,
        }
    }

    /// The hand-searched settings that the first `smartrob tune` started from before it chose
    /// [`LogRunConfig::first_search`]: those with an update every 0.05 rad (2.9°) turned, the
    /// odometry's translational σ at 0.05 m/m, no odometry self-calibration (gain 0), new lines
    /// only from segments of at least 0.6 m, and the merge test at 0.99; every other value as in
    /// the first search. Their hand search looked at all three benchmark logs, Freiburg 079
    /// included, so an error on fr079 with these settings is not a validation figure. The start
    /// of `smartrob tune --start hand`.
    #[must_use]
    pub fn hand_searched() -> Self {
        let first = LogRunConfig::first_search();
        LogRunConfig {
            log: LogOptions {
                odometry_noise: OdometryNoiseModel { sigma_per_metre: 0.05, ..REAL_LOG_ODOMETRY_NOISE },
                ..first.log
            },
            slam: SlamConfig {
                new_lines: NewLineConfig { min_length: 0.6 },
                merge: MergeConfig { probability: 0.99, ..first.slam.merge },
                ..first.slam
            },
            update_angle: 0.05,
            odometry_calibration_gain: 0.0,
            ..first
        }
    }
}

/// The result of a log run: the pipeline's record ([`Source::Log`]).
pub type LogRun = RunRecord;

/// The `PARAM` that marks a log recorded by smartrob.
const RECORDED_PARAM: &str = "smartrob_log_version";

impl LogRunConfig {
    /// The run configuration as JSON, for the per-step record's header.
    #[must_use]
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "log": format!("{:?}", self.log),
            "extraction": format!("{:?}", self.extraction),
            "slam": format!("{:?}", self.slam),
            "max_scans": self.max_scans,
            "update_distance": self.update_distance,
            "update_angle": self.update_angle,
            "observation_sigma_floor": self.observation_sigma_floor,
            "min_observation_points": self.min_observation_points,
            "odometry_latency": self.odometry_latency,
            "odometry_calibration_gain": self.odometry_calibration_gain,
            "odometry_sign_from_velocity": self.odometry_sign_from_velocity,
        })
    }

    /// The pipeline settings for a real log, or for a log recorded by `smartrob explore --record`
    /// (`recorded`): the online run's settings, so that the replay reproduces it bit for bit.
    /// A recorded log's `compensation` comes from its `PARAM`s.
    fn pipeline(&self, recorded: Option<SensorCompensation>) -> PipelineConfig {
        if let Some(compensation) = recorded {
            let slam = super::run::simulated_slam(self.slam.filter);
            compensation.pipeline(super::run::simulated_extraction(), slam, true)
        } else {
            PipelineConfig {
                extraction: self.extraction.clone(),
                slam: self.slam,
                spacing: UpdateSpacing::Motion {
                    distance: self.update_distance,
                    angle: self.update_angle,
                    noise: self.log.odometry_noise,
                },
                conditioning: Some(Conditioning {
                    min_points: self.min_observation_points,
                    sigma_floor: self.observation_sigma_floor,
                }),
                odometry: Some(OdometryPreprocessor::new(self.odometry_latency, self.odometry_calibration_gain)),
                extra_odometry_noise: None,
                range_calibration: None,
                range_bootstrap: false,
                keep_scan_points: true,
                scan_matching: self.scan_matching,
            }
        }
    }
}

/// An error of a log run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogRunError {
    /// Reading the log failed.
    #[error(transparent)]
    Log(#[from] LogError),
    /// Writing the per-step record failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A recorded log's `PARAM` cannot be used.
    #[error("{path}: {reason}")]
    Param {
        /// The log.
        path: PathBuf,
        /// What is wrong with which parameter.
        reason: String,
    },
    /// The log holds no laser scan: not a laser log, or every scan line was malformed and
    /// skipped. An empty map from it would read as a result.
    #[error("{path}: no laser scan in the log (no FLASER, RLASER or ROBOTLASER1 line{})", skipped_note(*.skipped))]
    NoScans {
        /// The log.
        path: PathBuf,
        /// Malformed lines skipped (with `skip_malformed`).
        skipped: usize,
    },
}

fn skipped_note(skipped: usize) -> String {
    match skipped {
        0 => String::new(),
        1 => "; 1 malformed line skipped".to_string(),
        n => format!("; {n} malformed lines skipped"),
    }
}

/// Runs the line-feature EKF over a whole log. `progress` gets the number of scans done.
///
/// A real log runs with `config` as given: the odometry of the scans between two filter
/// updates ([`LogRunConfig::update_distance`], [`LogRunConfig::update_angle`]) is compounded
/// into one increment whose covariance is [`LogOptions::odometry_noise`] of that increment, the
/// extracted segments are conditioned ([`LogRunConfig::min_observation_points`],
/// [`LogRunConfig::observation_sigma_floor`]), and the poses of the scans in between are the
/// last estimate ⊕ the odometry since. A log recorded by `smartrob explore --record` (it has
/// `PARAM smartrob_log_version`) runs as the online run did, so that it reproduces its map bit
/// for bit: default extraction and SLAM settings (the filter of `config`), an update with every
/// frame and the recorded covariances.
///
/// # Errors
/// A log that cannot be opened, a malformed line when not skipping them, a log without a laser
/// scan, or a per-step record that cannot be written.
pub fn run_log(path: &Path, config: &LogRunConfig, progress: &mut dyn FnMut(usize)) -> Result<LogRun, LogRunError> {
    let clock = std::time::Instant::now();
    let mut reader = open_log(path, config.log.clone())?;
    let name = path
        .file_name()
        .map_or_else(|| "log".to_string(), |n| n.to_string_lossy().split('.').next().unwrap_or("log").to_string());
    // The seed of a filter that draws samples, recorded with the run.
    let seed = (config.slam.filter == FilterKind::Particle).then_some(config.slam.particle.seed);
    let source = |skipped_lines, odometry_calibration| Source::Log {
        path: path.to_path_buf(),
        skipped_lines,
        odometry_calibration,
        seed,
    };
    // Settled at the first frame, once the header's PARAM lines are read.
    let mut pipeline: Option<Pipeline> = None;
    let mut odom_start: Option<Pose2> = None;
    let mut truth_start: Option<Pose2> = None;
    let mut n = 0usize;
    let mut ended = Ended::EndOfLog;
    while let Some(record) = reader.next() {
        let record = record?;
        let pipeline = match &mut pipeline {
            Some(p) => p,
            None => {
                let recorded = match reader.params().contains_key(RECORDED_PARAM) {
                    true => Some(
                        SensorCompensation::from_params(reader.params())
                            .map_err(|reason| LogRunError::Param { path: path.to_path_buf(), reason })?,
                    ),
                    false => None,
                };
                let header = config.steps.as_ref().map(|steps| {
                    let header = StepsHeader {
                        format: STEPS_FORMAT.to_string(),
                        version: STEPS_VERSION,
                        kind: StepsKind::Slam,
                        name: name.clone(),
                        filter: config.slam.filter.to_string(),
                        seed,
                        map_to_world: None,
                        snapshot_every: DEFAULT_SNAPSHOT_EVERY,
                        truth_segments: None,
                        truth_circles: None,
                        config: config.to_json(),
                    };
                    (steps.as_path(), header)
                });
                pipeline.insert(Pipeline::new(config.pipeline(recorded), &name, source(0, [0.0; 2]), header)?)
            }
        };
        let start = *odom_start.get_or_insert(record.pose_odom);
        let truth = record.ground_truth.map(|gt| truth_start.get_or_insert(gt).between(gt));
        let mut frame = record.frame;
        let backing_up = record.velocity.is_some_and(|[tv, _]| tv < -BACKWARD_TV);
        if config.odometry_sign_from_velocity && backing_up && frame.odometry.delta.x > 0.0 {
            let d = &mut frame.odometry.delta;
            (d.x, d.y) = (-d.x, -d.y);
            frame.odometry.covariance = config.log.odometry_noise.covariance(*d);
        }
        // The raw odometry (odometry.tum) stays as logged.
        pipeline.process(&frame, FrameTruth { odometry: start.between(record.pose_odom), truth })?;
        n += 1;
        progress(n);
        if config.max_scans.is_some_and(|m| n >= m) {
            ended = Ended::FrameLimit;
            break;
        }
    }
    let skipped = reader.skipped();
    let Some(pipeline) = pipeline else {
        return Err(LogRunError::NoScans { path: path.to_path_buf(), skipped });
    };
    let calibration = pipeline.calibration();
    let mut run = pipeline.finish(ended, source(skipped, calibration), None)?;
    run.wall_time = clock.elapsed().as_secs_f64();
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::process::condition;
    use nalgebra::{Matrix2, Point2};
    use smartrob_slam::features::Extraction;
    use smartrob_slam::features::{Corner, LineObservation};
    use smartrob_slam::geometry::Line;
    use std::fmt::Write as _;

    /// A CARMEN log of a robot in a straight corridor (walls y = ±1.5 m in the true frame)
    /// whose true pose at scan k is `truth(k)` and whose odometry reads `odometry(k)`.
    fn corridor_log(
        name: &str,
        scans: usize,
        truth: &dyn Fn(usize) -> Pose2,
        odometry: &dyn Fn(usize) -> Pose2,
    ) -> PathBuf {
        let mut text = String::from("# synthetic corridor\n");
        for k in 0..scans {
            let pose = truth(k);
            let ranges: Vec<String> = (0..180)
                .map(|i| {
                    let bearing = pose.phi + (i as f64 - 90.0).to_radians();
                    let s = bearing.sin();
                    let wall = if s > 0.0 { 1.5 - pose.y } else { -1.5 - pose.y };
                    let r = if s.abs() > 1e-6 { wall / s } else { f64::INFINITY };
                    if r.is_finite() && r > 0.0 && r < 20.0 {
                        format!("{r:.4}")
                    } else {
                        "81.83".to_string()
                    }
                })
                .collect();
            let odo = odometry(k);
            let t = 100.0 + 0.2 * k as f64;
            let (x, y, phi) = (odo.x, odo.y, odo.phi);
            writeln!(text, "FLASER 180 {} {x} {y} {phi} {x} {y} {phi} {t} host {t}", ranges.join(" ")).unwrap();
        }
        let dir = std::env::temp_dir().join(format!("smartrob-logrun-tests-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    fn calibration_of(run: &LogRun) -> [f64; 2] {
        match run.source {
            Source::Log { odometry_calibration, .. } => odometry_calibration,
            Source::Simulated { .. } => panic!("a log run"),
        }
    }

    fn straight(k: usize) -> Pose2 {
        Pose2::new(0.05 * k as f64, 0.0, 0.0)
    }

    // The mechanism tests below run with the first search's settings (an update every 0.25 m, no
    // latency), the numbers they were written for; the defaults update every 0.5 m and shift the
    // scans by 20 ms.
    #[test]
    fn updates_follow_the_motion_and_scans_between_follow_odometry() {
        let path = corridor_log("straight.clf", 41, &straight, &straight);
        let config = LogRunConfig::first_search();
        let run = run_log(&path, &config, &mut |_| {}).unwrap();
        assert_eq!(run.trajectory.len(), 41);
        // 2 m at one update per 0.25 m, plus the first scan.
        assert_eq!(run.updates.len(), 9, "{:?}", run.updates.iter().map(|s| s.frame).collect::<Vec<_>>());
        assert!(run.updates.windows(2).all(|w| w[1].frame - w[0].frame == 5));
        assert!(run.lines.len() >= 2, "both walls mapped: {}", run.lines.len());
        for (k, (_, pose)) in run.trajectory.iter().enumerate() {
            let err = straight(k).between(*pose);
            assert!(err.x.hypot(err.y) < 1e-3 && err.phi.abs() < 1e-4, "scan {k}: {err:?}");
        }
    }

    #[test]
    fn latency_moves_the_odometry_back_along_the_motion() {
        let path = corridor_log("latency.clf", 30, &straight, &straight);
        let config = LogRunConfig { odometry_latency: 0.04, ..LogRunConfig::first_search() };
        let run = run_log(&path, &config, &mut |_| {}).unwrap();
        // 0.25 m/s × 0.04 s = 1 cm behind the raw odometry from the second scan on; the walls
        // do not see along the corridor, so the estimate keeps it.
        for (k, (_, pose)) in run.trajectory.iter().enumerate().skip(1) {
            let expected = 0.05 * k as f64 - 0.01;
            assert!((pose.x - expected).abs() < 1e-3, "scan {k}: x {} expected {expected}", pose.x);
        }
    }

    /// A log whose odometry pose moves forward while its `ODOM` velocity says the robot backs
    /// up (as Freiburg 079's does): the estimate follows the velocity's direction, the raw
    /// odometry stays as logged, and with the option off the estimate follows the pose.
    #[test]
    fn backing_up_takes_the_direction_from_the_logged_velocity() {
        let path = corridor_log("backing.clf", 30, &straight, &straight);
        let text = std::fs::read_to_string(&path).unwrap();
        let mut with_odom = String::new();
        for line in text.lines() {
            if line.starts_with("FLASER") {
                let tok: Vec<&str> = line.split_whitespace().collect();
                let n = tok.len();
                // x y theta of the odometry pose, then the timestamps.
                let (x, y, th, t) = (tok[n - 6], tok[n - 5], tok[n - 4], tok[n - 3]);
                writeln!(with_odom, "ODOM {x} {y} {th} -0.25 0 0 {t} host {t}").unwrap();
            }
            writeln!(with_odom, "{line}").unwrap();
        }
        std::fs::write(&path, with_odom).unwrap();
        let run = run_log(&path, &LogRunConfig::first_search(), &mut |_| {}).unwrap();
        let (_, last) = run.trajectory.last().copied().unwrap();
        let (_, raw) = run.odometry.last().copied().unwrap();
        assert!((last.x + 0.05 * 29.0).abs() < 1e-3, "backing up: x {} m, expected -1.45 m", last.x);
        assert!((raw.x - 0.05 * 29.0).abs() < 1e-9, "the raw odometry stays as logged: x {} m", raw.x);
        let off = LogRunConfig { odometry_sign_from_velocity: false, ..LogRunConfig::first_search() };
        let (_, last) = run_log(&path, &off, &mut |_| {}).unwrap().trajectory.last().copied().unwrap();
        assert!((last.x - 0.05 * 29.0).abs() < 1e-3, "option off: x {} m, expected +1.45 m", last.x);
    }

    /// The odometry's heading jitters by 0.01 rad from scan to scan while the robot drives
    /// straight down the corridor: with scan matching the poses between updates follow the
    /// walls, without it the jitter.
    #[test]
    fn scan_matching_takes_the_poses_between_updates_from_the_walls() {
        let jitter = |k: usize| Pose2::new(0.05 * k as f64, 0.0, if k % 2 == 1 { 0.01 } else { 0.0 });
        let path = corridor_log("jitter.clf", 41, &straight, &jitter);
        let worst_heading = |run: &LogRun| run.trajectory.iter().map(|(_, p)| p.phi.abs()).fold(0.0, f64::max);
        let plain = run_log(&path, &LogRunConfig::first_search(), &mut |_| {}).unwrap();
        assert!(plain.updates.iter().all(|u| !u.scan_matched));
        assert!(worst_heading(&plain) > 0.009, "the jitter shows: {}", worst_heading(&plain));
        let config = LogRunConfig { scan_matching: Some(LOG_SCAN_MATCHING), ..LogRunConfig::first_search() };
        let matched = run_log(&path, &config, &mut |_| {}).unwrap();
        assert_eq!(matched.trajectory.len(), 41);
        // Every update after the first has a reference scan to match.
        assert!(matched.updates.iter().skip(1).all(|u| u.scan_matched), "{:?}", matched.updates);
        // The log matcher weighs a scan about as much as the odometry: the jitter shrinks.
        let mean_heading = |run: &LogRun| run.trajectory.iter().map(|(_, p)| p.phi.abs()).sum::<f64>() / 41.0;
        assert!(
            mean_heading(&matched) < 0.7 * mean_heading(&plain),
            "{} against {}",
            mean_heading(&matched),
            mean_heading(&plain)
        );
        // With the scan matcher's own default σ (5 cm) the walls decide.
        let tight = LogRunConfig { scan_matching: Some(ScanMatchConfig::default()), ..LogRunConfig::first_search() };
        let walls = run_log(&path, &tight, &mut |_| {}).unwrap();
        assert!(worst_heading(&walls) < 0.003, "the walls decide: {}", worst_heading(&walls));
        // Along the corridor the walls say nothing: the odometry's 5 cm per scan is kept.
        for (k, (_, pose)) in walls.trajectory.iter().enumerate() {
            assert!((pose.x - 0.05 * k as f64).abs() < 0.01 && pose.y.abs() < 0.01, "scan {k}: {pose:?}");
        }
        // Same bits on a second run.
        let again = run_log(&path, &config, &mut |_| {}).unwrap();
        assert_eq!(format!("{:?}", again.trajectory), format!("{:?}", matched.trajectory));
    }

    #[test]
    fn self_calibration_learns_a_heading_drift_of_the_odometry() {
        // The odometry turns by −0.05 rad per metre driven; the robot drives straight.
        let drift = -0.05;
        let odometry = |k: usize| {
            let mut pose = Pose2::IDENTITY;
            for _ in 0..k {
                let step = Pose2::new(0.05, 0.0, drift * 0.05);
                pose = pose.compose(step);
            }
            pose
        };
        let path = corridor_log("drift.clf", 400, &straight, &odometry);
        let config = LogRunConfig { odometry_calibration_gain: 0.05, ..LogRunConfig::default() };
        let run = run_log(&path, &config, &mut |_| {}).unwrap();
        let learnt = calibration_of(&run)[0];
        assert!((learnt + drift).abs() < 0.3 * drift.abs(), "learnt {learnt} rad/m, drift {drift} rad/m");
        let off = LogRunConfig { odometry_calibration_gain: 0.0, ..LogRunConfig::default() };
        assert_eq!(calibration_of(&run_log(&path, &off, &mut |_| {}).unwrap()), [0.0, 0.0]);
    }

    #[test]
    fn retained_segments_renumber_corners_and_point_labels() {
        let seg = |n: usize| LineObservation {
            line: Line::new(0.0, 1.0),
            covariance: Matrix2::identity() * 1e-4,
            endpoints: [Point2::new(1.0, 0.0), Point2::new(1.0, 1.0)].into(),
            num_points: n,
        };
        let corner = |first, second| Corner { first, second, point: Point2::origin() };
        let mut extraction = Extraction {
            segments: vec![seg(10), seg(3), seg(12)],
            corners: vec![corner(0, 1), corner(1, 2), corner(2, 0)],
            points: vec![Point2::origin(); 4],
            point_segment: vec![Some(0), Some(1), Some(2), None],
            origins: Vec::new(),
        };
        condition(&mut extraction, Conditioning { min_points: 5, sigma_floor: [0.01, 0.02] });
        assert_eq!(extraction.segments.iter().map(|s| s.num_points).collect::<Vec<_>>(), vec![10, 12]);
        assert_eq!(extraction.corners.len(), 1);
        assert_eq!((extraction.corners[0].first, extraction.corners[0].second), (1, 0));
        assert_eq!(extraction.point_segment, vec![Some(0), None, Some(1), None]);
        let c = extraction.segments[0].covariance;
        assert!((c[(0, 0)] - (1e-4 + 1e-4)).abs() < 1e-15 && (c[(1, 1)] - (1e-4 + 4e-4)).abs() < 1e-15);
    }
}
