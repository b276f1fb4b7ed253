//! The simulated source of the pipeline: the one place where the simulator, SLAM and the
//! explorer meet. Steps the simulator at the scan rate, hands each sensor frame to the
//! [`Pipeline`], the filter's estimate and the scan to the explorer, and the explorer's command
//! back to the robot. Entry points: [`RunConfig`], [`run_exploration`] (a [`RunResult`], written by
//! [`RunRecord::write`]).

use crate::output::steps::{StepsHeader, StepsKind, STEPS_FORMAT, STEPS_VERSION};
use crate::output::OutputError;
use crate::pipeline::odometry::OdometryPreprocessor;
use crate::pipeline::process::{Conditioning, FrameTruth, Pipeline, PipelineConfig, UpdateSpacing};
use crate::pipeline::record::{ground_truth, map_segments, verdict, Ended, RunRecord, Source};
use crate::policy::explorer::{EndReason, Explorer, ExplorerConfig};
use crate::policy::snapshot::MapSnapshot;
use smartrob_sim::{LaserConfig, Realism, SimConfig, Simulator, WheelCommand, World};
use smartrob_slam::extraction::{BeamSpot, ExtractionConfig};
use smartrob_slam::filter::{FilterKind, SlamConfig};
use smartrob_slam::log::LogWriter;
use smartrob_slam::{OdometryNoiseModel, Pose2};
use std::path::PathBuf;

/// A finished exploration run: the pipeline's record, with its verdict.
pub type RunResult = RunRecord;

/// The per-step record's default snapshot interval, steps.
pub const DEFAULT_SNAPSHOT_EVERY: usize = 50;

/// When an exploration run ends with `timeout`, in simulated seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeLimit {
    /// Scaled with the world: [`TimeLimit::AUTO_S_PER_METRE`] simulated seconds per metre of
    /// its surfaces (every edge, and every pillar's circumference), within
    /// [`TimeLimit::AUTO_MIN_S`]..=[`TimeLimit::AUTO_MAX_S`]. Wall following covers a contour at
    /// about 0.25 m/s and goes round most of them on both sides, so a large floor needs longer
    /// than a fixed limit chosen for a lab; the cap bounds the wall time on a whole imported
    /// building (the full EKF's update grows with the square of the map's lines).
    Auto,
    /// This many simulated seconds (positive), whatever the world.
    Seconds(f64),
}

impl TimeLimit {
    /// The shortest automatic limit, simulated seconds.
    pub const AUTO_MIN_S: f64 = 1200.0;
    /// Simulated seconds per metre of the world's surfaces in the automatic limit (16). On the
    /// generated tuning worlds (`mixed` 1–40, run seeds 1–3, `--max-time 5000`) the runs that
    /// closed every chain took at most 6.2 s per metre (median 4.0), but floors with a large
    /// hall, where the travel between islands and walls beyond the scanner's range takes more
    /// of the run, need more: the three runs of `mixed` 1–800 (run seed 1) that timed out under
    /// the earlier 8 s/m (157, 183, 775) closed every chain at 9.2, 12.6 and 9.5 s per metre,
    /// meeting every floor. The limit stops a run that never ends (a lost pose, a robot
    /// circling); a run still making progress should not be cut.
    pub const AUTO_S_PER_METRE: f64 = 16.0;
    /// The longest automatic limit, simulated seconds (one hour).
    pub const AUTO_MAX_S: f64 = 3600.0;

    /// The limit in simulated seconds for a run in `world`.
    #[must_use]
    pub fn seconds(self, world: &World) -> f64 {
        match self {
            TimeLimit::Seconds(s) => s,
            TimeLimit::Auto => {
                let edges: f64 = world.edges().iter().map(|[a, b]| (b - a).norm()).sum();
                let circles: f64 = world.circles.iter().map(|c| std::f64::consts::TAU * c.radius).sum();
                (Self::AUTO_S_PER_METRE * (edges + circles)).clamp(Self::AUTO_MIN_S, Self::AUTO_MAX_S)
            }
        }
    }
}

impl std::fmt::Display for TimeLimit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TimeLimit::Auto => f.write_str("auto"),
            TimeLimit::Seconds(s) => write!(f, "{s}"),
        }
    }
}

impl std::str::FromStr for TimeLimit {
    type Err = String;

    /// `auto` or a positive, finite number of seconds.
    fn from_str(text: &str) -> Result<Self, String> {
        if text.trim().eq_ignore_ascii_case("auto") {
            return Ok(TimeLimit::Auto);
        }
        match text.trim().parse::<f64>() {
            Ok(s) if s.is_finite() && s > 0.0 => Ok(TimeLimit::Seconds(s)),
            _ => Err(format!("{text:?} is not `auto` or a positive number of seconds")),
        }
    }
}

/// Everything that fixes a run: with the same world and config, the same bits come out.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// Seed of every random draw in the simulator.
    pub seed: u64,
    /// When the run ends with `timeout` (default [`TimeLimit::Auto`]: scaled with the world).
    pub max_time: TimeLimit,
    /// Simulator settings.
    pub sim: SimConfig,
    /// Feature extraction settings.
    pub extraction: ExtractionConfig,
    /// Filter settings (the filter kind applies to the whole run).
    pub slam: SlamConfig,
    /// Explorer settings.
    pub explorer: ExplorerConfig,
    /// Where to record the sensor stream as a CARMEN log, if anywhere.
    pub record: Option<PathBuf>,
    /// Where to write the per-step record (`steps.jsonl.gz`), if anywhere.
    pub steps: Option<PathBuf>,
    /// A full map snapshot in the per-step record every this many steps.
    pub snapshot_every: usize,
    /// Whether the SLAM side models the simulated sensors' documented errors, as a user of the
    /// real LMS200 and SmartROB-2 would from their data sheets and a UMBmark test (default
    /// true; see [`SensorCompensation::from_sim`]). False: it takes every scan as measured at its
    /// frame's time and the odometry's random-error covariance as complete (the naive filter of
    /// the consistency study). No effect under the `ideal` preset.
    pub compensate: bool,
    /// The extractor's incidence model ([`SensorCompensation::incidence_spot`]): `None` (the
    /// default) as the compensation has it, on where the simulated laser's noise grows towards
    /// grazing incidence; `Some(true)` always, `Some(false)` never (`--incidence-model on|off`).
    pub incidence_model: Option<bool>,
    /// Whether the scanners' range offsets, where calibrated, are first estimated from the first
    /// frame ([`crate::pipeline::calibration::RangeOffsetCalibration::bootstrap`]; default true).
    /// False reproduces runs from before the bootstrap (a `--record`ed log's replay always
    /// bootstraps).
    pub range_bootstrap: bool,
}

/// What the SLAM side of a simulated run knows about the sensors' documented errors, derived
/// from the simulator's configuration (never from its per-run draws).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorCompensation {
    /// Seconds from the scan's reference instant (the middle of the sweep) to the frame that
    /// delivers it: the latency plus half the sweep. The odometry pose of each frame is moved back
    /// by this ([`OdometryPreprocessor`]), so the filter estimates the pose at the scan's time,
    /// and the truth it is scored against is the true pose at that time.
    pub scan_delay: f64,
    /// Odometry error per increment beyond the random wheel noise the simulator's covariance
    /// describes: the UMBmark systematic errors at their documented bounds and wheel slip.
    pub odometry_noise: Option<OdometryNoiseModel>,
    /// σ of the range bias (uniform within ±max: max/√3), added in quadrature to every
    /// extracted line's r: one scanner's walls sit the bias away from the other's.
    pub range_bias_sigma: f64,
    /// The beam's spot for the extractor's incidence model
    /// ([`ExtractionConfig::incidence_spot`]), where the laser's noise grows towards grazing
    /// incidence; `None`: every reading has the nominal σ.
    pub incidence_spot: Option<BeamSpot>,
    /// Gain of the online calibration of the scanners' range offsets
    /// ([`crate::pipeline::calibration`]; 0: none), where a range bias is documented.
    pub range_offset_gain: f64,
}

impl SensorCompensation {
    /// No compensation: what an ideal sensor needs.
    pub const NONE: SensorCompensation = SensorCompensation {
        scan_delay: 0.0,
        odometry_noise: None,
        range_bias_sigma: 0.0,
        incidence_spot: None,
        range_offset_gain: 0.0,
    };

    /// The compensation for a simulator configuration: the scan delay from the laser's latency
    /// and sweep; for the odometry, `E_d` at its bound gives a heading error of
    /// `max_ed/b` rad per metre driven (the wheels' travel differs by `max_ed`), `E_b` at its
    /// bound `max_eb` rad per radian turned, and slip `2·per_accel` of the travel (a wheel
    /// accelerating at the drive's limit); the σ of each is taken at that bound. Where the laser's
    /// noise grows towards grazing incidence, the extractor weighs each reading by its spot
    /// there ([`incidence_spot`]).
    #[must_use]
    pub fn from_sim(sim: &SimConfig) -> SensorCompensation {
        let laser = &sim.laser;
        let scan_delay = laser.latency.map_or(0.0, |l| l.seconds)
            + laser.sweep.map_or(0.0, |s| 0.5 * s.duration(laser.field_of_view()));
        let odometry = &sim.odometry;
        let systematic = odometry.systematic.map_or((0.0, 0.0), |u| (u.max_ed, u.max_eb));
        let slip = odometry.slip.map_or(0.0, |s| 2.0 * s.per_accel * sim.robot.max_wheel_accel);
        let odometry_noise = (systematic != (0.0, 0.0) || slip > 0.0).then(|| OdometryNoiseModel {
            sigma_per_metre: slip,
            sigma_turn_per_metre: (systematic.0 + slip) / sim.robot.wheel_separation,
            sigma_per_radian: systematic.1 + slip,
            sigma_floor: [0.0; 3],
        });
        let range_bias_sigma = laser.range_bias.map_or(0.0, |b| b.max / 3f64.sqrt());
        let range_offset_gain = if laser.range_bias.is_some() { RANGE_OFFSET_GAIN } else { 0.0 };
        let incidence_spot = laser.incidence.map(|_| incidence_spot(laser));
        SensorCompensation { scan_delay, odometry_noise, range_bias_sigma, incidence_spot, range_offset_gain }
    }

    /// The `PARAM`s a recorded log carries so that its replay compensates as the online run did
    /// (numbers in Rust's round-trip form; none for [`SensorCompensation::NONE`]).
    #[must_use]
    pub fn to_params(&self) -> Vec<(&'static str, String)> {
        let mut params = Vec::new();
        if self.scan_delay != 0.0 {
            params.push((PARAM_SCAN_DELAY, format!("{:?}", self.scan_delay)));
        }
        if let Some(m) = self.odometry_noise {
            let v = [m.sigma_per_metre, m.sigma_turn_per_metre, m.sigma_per_radian];
            params.push((PARAM_ODOMETRY_NOISE, v.map(|x| format!("{x:?}")).join(",")));
        }
        if self.range_bias_sigma != 0.0 {
            params.push((PARAM_RANGE_BIAS_SIGMA, format!("{:?}", self.range_bias_sigma)));
        }
        if self.range_offset_gain != 0.0 {
            params.push((PARAM_RANGE_OFFSET_GAIN, format!("{:?}", self.range_offset_gain)));
        }
        if let Some(spot) = self.incidence_spot {
            params.push((PARAM_INCIDENCE_SPOT, format!("{:?},{:?}", spot.exit_diameter, spot.divergence)));
        }
        params
    }

    /// The compensation a recorded log's `PARAM`s give ([`SensorCompensation::to_params`]);
    /// [`SensorCompensation::NONE`] where they are absent.
    ///
    /// # Errors
    /// A value that is not a finite non-negative number (or three of them, for the odometry
    /// noise): the parameter's name and the value.
    pub fn from_params(params: &std::collections::BTreeMap<String, String>) -> Result<SensorCompensation, String> {
        let number = |name: &str, text: &str| {
            text.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| format!("PARAM {name} `{text}` is not a non-negative number"))
        };
        let mut c = SensorCompensation::NONE;
        if let Some(v) = params.get(PARAM_SCAN_DELAY) {
            c.scan_delay = number(PARAM_SCAN_DELAY, v)?;
        }
        if let Some(v) = params.get(PARAM_RANGE_BIAS_SIGMA) {
            c.range_bias_sigma = number(PARAM_RANGE_BIAS_SIGMA, v)?;
        }
        if let Some(v) = params.get(PARAM_RANGE_OFFSET_GAIN) {
            c.range_offset_gain = number(PARAM_RANGE_OFFSET_GAIN, v)?;
        }
        if let Some(v) = params.get(PARAM_INCIDENCE_SPOT) {
            let parts: Vec<&str> = v.split(',').collect();
            let [d, div] = parts[..] else {
                return Err(format!("PARAM {PARAM_INCIDENCE_SPOT} `{v}` is not two comma-separated numbers"));
            };
            c.incidence_spot = Some(BeamSpot {
                exit_diameter: number(PARAM_INCIDENCE_SPOT, d)?,
                divergence: number(PARAM_INCIDENCE_SPOT, div)?,
            });
        }
        if let Some(v) = params.get(PARAM_ODOMETRY_NOISE) {
            let parts: Vec<&str> = v.split(',').collect();
            let [a, b, t] = parts[..] else {
                return Err(format!("PARAM {PARAM_ODOMETRY_NOISE} `{v}` is not three comma-separated numbers"));
            };
            c.odometry_noise = Some(OdometryNoiseModel {
                sigma_per_metre: number(PARAM_ODOMETRY_NOISE, a)?,
                sigma_turn_per_metre: number(PARAM_ODOMETRY_NOISE, b)?,
                sigma_per_radian: number(PARAM_ODOMETRY_NOISE, t)?,
                sigma_floor: [0.0; 3],
            });
        }
        Ok(c)
    }

    /// The pipeline of a simulated run (or of its recorded log's replay) with this compensation
    /// (an extraction that has its own incidence model keeps it).
    #[must_use]
    pub fn pipeline(&self, extraction: ExtractionConfig, slam: SlamConfig, keep_scan_points: bool) -> PipelineConfig {
        let incidence_spot = extraction.incidence_spot.or(self.incidence_spot);
        PipelineConfig {
            extraction: ExtractionConfig { incidence_spot, ..extraction },
            slam,
            spacing: UpdateSpacing::EveryFrame,
            conditioning: (self.range_bias_sigma > 0.0)
                .then_some(Conditioning { min_points: 0, sigma_floor: [0.0, self.range_bias_sigma] }),
            odometry: (self.scan_delay > 0.0).then(|| OdometryPreprocessor::new(self.scan_delay, 0.0)),
            extra_odometry_noise: self.odometry_noise,
            range_calibration: (self.range_offset_gain > 0.0).then_some(self.range_offset_gain),
            range_bootstrap: true,
            keep_scan_points,
            scan_matching: None,
        }
    }
}

/// The simulated laser's documented beam spot, for the extractor's incidence model
/// ([`ExtractionConfig::incidence_spot`], `--incidence-model`).
#[must_use]
pub fn incidence_spot(laser: &LaserConfig) -> BeamSpot {
    BeamSpot { exit_diameter: laser.footprint.exit_diameter, divergence: laser.footprint.divergence }
}

/// `PARAM` of a recorded log: [`SensorCompensation::scan_delay`].
const PARAM_SCAN_DELAY: &str = "smartrob_scan_delay";
/// `PARAM` of a recorded log: [`SensorCompensation::odometry_noise`] (three σ rates).
const PARAM_ODOMETRY_NOISE: &str = "smartrob_odometry_noise";
/// `PARAM` of a recorded log: [`SensorCompensation::range_bias_sigma`].
const PARAM_RANGE_BIAS_SIGMA: &str = "smartrob_range_bias_sigma";
/// `PARAM` of a recorded log: [`SensorCompensation::incidence_spot`] (exit diameter, divergence).
const PARAM_INCIDENCE_SPOT: &str = "smartrob_incidence_spot";
/// `PARAM` of a recorded log: [`SensorCompensation::range_offset_gain`].
const PARAM_RANGE_OFFSET_GAIN: &str = "smartrob_range_offset_gain";

/// Gain per update of the scanners' range-offset calibration: the estimate settles within about
/// 1/gain = 20 updates (2 s at 10 Hz), slow enough that one update's clutter moves it little.
pub const RANGE_OFFSET_GAIN: f64 = 0.05;

/// The extraction settings of a simulated run (and of its recorded log's replay): the defaults,
/// with a piece split where a reading lies 2.5 cm from its chord (and 3 σ of its offset: with the
/// LMS200's 10 mm, the larger of the two but at grazing incidence) instead of 5 cm. A segment fitted across a polygon's blunt vertex
/// (two 0.3 m faces that turn by 16° lie 4 cm from the chord at the vertex) is a ghost: within
/// 0.10 m of the faces but more than 5° from either, seen the same way scan after scan. Chosen on
/// the tuning runs (mixed 1–40 × run seeds 1–3: 102 → 105 of 120 meeting every floor, runs
/// without a ghost 102 → 110; 3.5 cm gave 104, 1.5 cm 99) and measured on the held-out sets (see
/// README, "Generated worlds"). Real logs keep 5 cm (their defaults were searched with it).
#[must_use]
pub fn simulated_extraction() -> ExtractionConfig {
    ExtractionConfig { split_distance: SIMULATED_SPLIT_DISTANCE, ..ExtractionConfig::default() }
}

/// [`MergeConfig::vertex_bridge_max_turn`](smartrob_slam::filter::MergeConfig::vertex_bridge_max_turn)
/// of simulated runs, radians (45°). Most ghost-only runs on generated worlds were one segment
/// fitted across the blunt vertex of two short polygon faces (0.3–0.5 m, turning by 8–16°), seen
/// from where the scan does not resolve the vertex, matched for tens of scans next to the two
/// faces' own lines. Chosen on the tuning runs (mixed 1–40 × run seeds 1–3: 105 → 112 of 120
/// meeting every floor at 20°, 114 at 30°, 116 at 45° and 60°, before the rule's least offset
/// from each face, [`VERTEX_BRIDGE_MIN_OFFSET`](smartrob_slam::filter::VERTEX_BRIDGE_MIN_OFFSET);
/// 117 with it and the explorer's finish distance) and measured on the held-out sets (README,
/// "Generated worlds").
pub const SIMULATED_VERTEX_BRIDGE_MAX_TURN: f64 = 45.0 * std::f64::consts::PI / 180.0;

/// [`ExtractionConfig::split_distance`] of simulated runs, metres ([`simulated_extraction`]).
pub const SIMULATED_SPLIT_DISTANCE: f64 = 0.025;

/// The SLAM settings of a simulated run (and of its recorded log's replay): the defaults, with
/// the EKF's drop rule on lines seen up to 4 times (not only once). Furniture and islands
/// (small boxes, blob-shaped polygons) give segments fitted across a corner or a bend that are
/// seen a few times before the beams passing them show them up: on 24 generated worlds
/// (`mixed`, seeds 1–24, run seed 1) the rule for lines seen once left 97 such ghost segments
/// in 19 of the runs, this one 3 in 3, with precision ≥ 0.989 (was ≥ 0.725). The particle
/// filter keeps the rule for lines seen once (its per-particle maps lose the trap test's pose
/// with the wider rule); the real-log defaults ([`LogRunConfig`](super::logrun::LogRunConfig))
/// were searched with it too.
///
/// And the EKFs trim map segments' ends back where beams pass through them
/// ([`DropConfig::end_trim`](smartrob_slam::filter::DropConfig::end_trim), up to 0.5 m per end
/// and update): a thin wall or a jamb seen edge-on from afar gives a segment that runs on into
/// the door beside it, and the door then looks narrower than the robot. Chosen on the tuning runs
/// (mixed 1–40 × run seeds 1–3: 100 → 102 of 120 meeting every floor) and measured on the four
/// held-out sets of 200 (1–200: 174 → 175, 201–400: 163 → 174, 401–600: 176 → 173, 601–800:
/// 170 → 174; `no_reachable_open_ends` 28 → 12 over the 800). Real logs keep it off (not
/// searched there).
///
/// And the EKFs remove a map line fitted across the blunt vertex of two faces once both faces
/// are lines of their own ([`MergeConfig::vertex_bridge_max_turn`](smartrob_slam::filter::MergeConfig::vertex_bridge_max_turn),
/// [`SIMULATED_VERTEX_BRIDGE_MAX_TURN`]). Real logs keep it off (not searched there).
#[must_use]
pub fn simulated_slam(filter: FilterKind) -> SlamConfig {
    let mut slam = SlamConfig { filter, ..SlamConfig::default() };
    if filter != FilterKind::Particle {
        slam.drop.max_observations = 4;
        slam.drop.max_observations_repeated = 30;
        slam.drop.end_trim = 0.5;
    }
    slam.merge.vertex_bridge_max_turn = SIMULATED_VERTEX_BRIDGE_MAX_TURN;
    slam
}

impl RunConfig {
    /// Defaults with the given seed and filter: the `lms200` realism preset, which the SLAM side
    /// compensates as documented ([`SensorCompensation`]); `sim: SimConfig::preset(Realism::Ideal)`
    /// gives the ideal sensor and odometry (`--realism ideal`).
    #[must_use]
    pub fn new(seed: u64, filter: FilterKind) -> Self {
        RunConfig {
            seed,
            max_time: TimeLimit::Auto,
            sim: SimConfig::preset(Realism::Lms200),
            extraction: simulated_extraction(),
            slam: simulated_slam(filter),
            explorer: ExplorerConfig::default(),
            record: None,
            steps: None,
            snapshot_every: DEFAULT_SNAPSHOT_EVERY,
            compensate: true,
            incidence_model: None,
            range_bootstrap: true,
        }
    }
}

/// An error of a run (not of its verdict).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// Writing an output failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Recording the sensor stream failed.
    #[error("cannot record the sensor stream to {path}")]
    Record {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

impl RunConfig {
    /// The run configuration as JSON, for the per-step record's header; `max_time` is the limit
    /// in seconds for `world`.
    #[must_use]
    pub fn to_json(&self, world: &World) -> serde_json::Value {
        serde_json::json!({
            "seed": self.seed,
            "max_time": self.max_time.seconds(world),
            "sim": format!("{:?}", self.sim),
            "extraction": format!("{:?}", self.extraction),
            "slam": format!("{:?}", self.slam),
            "explorer": format!("{:?}", self.explorer),
            "compensate": self.compensate,
            "incidence_model": self.incidence_model,
            "range_bootstrap": self.range_bootstrap,
        })
    }
}

/// Runs one exploration: the robot starts at the world's start pose (the map frame) and explores
/// until the explorer ends the run or `max_time` passes. `progress` is called after every step
/// with the simulated time and the explorer's mode.
///
/// # Errors
/// Recording the sensor stream or the per-step record failed; the run itself always ends with a
/// reason.
pub fn run_exploration(
    world: &World,
    config: &RunConfig,
    progress: &mut dyn FnMut(f64, &str),
) -> Result<RunResult, RunError> {
    let clock = std::time::Instant::now();
    let max_time = config.max_time.seconds(world);
    let mut sim = Simulator::new(world, config.sim, config.seed);
    let mut explorer = Explorer::new(config.explorer, &config.sim.robot);
    let map_to_world = sim.true_pose();
    let world_to_map = map_to_world.inverse();
    let wheel_separation = sim.config().robot.wheel_separation;
    let truth = ground_truth(world);
    let mut compensation =
        if config.compensate { SensorCompensation::from_sim(&config.sim) } else { SensorCompensation::NONE };
    match config.incidence_model {
        Some(true) => compensation.incidence_spot = Some(incidence_spot(&config.sim.laser)),
        Some(false) => compensation.incidence_spot = None,
        None => {}
    }
    let mut recorder = match &config.record {
        Some(path) => {
            let record_error = |source| RunError::Record { path: path.clone(), source };
            let file = std::fs::File::create(path).map_err(record_error)?;
            let mut writer = LogWriter::new(std::io::BufWriter::new(file));
            for (name, value) in compensation.to_params() {
                writer = writer.with_param(name, &value).map_err(record_error)?;
            }
            Some((path.clone(), writer))
        }
        None => None,
    };
    let steps_header = config.steps.as_ref().map(|path| {
        let to_map = |p: nalgebra::Point2<f64>| {
            let q = world_to_map.transform_point(p);
            [q.x, q.y]
        };
        let header = StepsHeader {
            format: STEPS_FORMAT.to_string(),
            version: STEPS_VERSION,
            kind: StepsKind::Explore,
            name: world.name.clone(),
            filter: config.slam.filter.to_string(),
            seed: Some(config.seed),
            map_to_world: Some([map_to_world.x, map_to_world.y, map_to_world.phi]),
            snapshot_every: config.snapshot_every.max(1),
            truth_segments: Some(truth.edges.iter().map(|e| [to_map(e[0]), to_map(e[1])]).collect()),
            truth_circles: Some(
                truth
                    .circles
                    .iter()
                    .map(|(c, r)| {
                        let [x, y] = to_map(*c);
                        [x, y, *r]
                    })
                    .collect(),
            ),
            config: config.to_json(world),
        };
        (path.as_path(), header)
    });
    let pipeline_config = PipelineConfig {
        range_bootstrap: config.range_bootstrap,
        ..compensation.pipeline(config.extraction.clone(), config.slam, false)
    };
    let source = |distance| Source::Simulated { seed: config.seed, map_to_world, truth: truth.clone(), distance };
    let mut pipeline = Pipeline::new(pipeline_config, &world.name, source(0.0), steps_header)?;

    let mut dead_reckoning = Pose2::IDENTITY;
    let mut distance = 0.0;
    let mut previous_true = map_to_world;
    let mut frame = sim.initial_frame();
    let ended = loop {
        dead_reckoning = dead_reckoning.compose(frame.odometry.delta);
        // The filter estimates the pose at the scan's reference instant: score it against that.
        let pose_true = if compensation.scan_delay > 0.0 {
            sim.true_pose_at(frame.timestamp - compensation.scan_delay)
        } else {
            sim.true_pose()
        };
        distance += (pose_true.x - previous_true.x).hypot(pose_true.y - previous_true.y);
        previous_true = pose_true;
        let truth_in_map = world_to_map.compose(pose_true);
        pipeline.process(&frame, FrameTruth { odometry: dead_reckoning, truth: Some(truth_in_map) })?;
        let t = frame.timestamp;
        if let Some((path, writer)) = recorder.as_mut() {
            writer
                .write_frame(&frame, dead_reckoning, Some(truth_in_map))
                .map_err(|source| RunError::Record { path: path.clone(), source })?;
        }
        let snapshot = MapSnapshot::from_slam(pipeline.slam());
        let twist = explorer.step(t, frame.bumper, &pipeline.extraction().points, &snapshot);
        pipeline.note_explorer(explorer.mode_name(), explorer.goal())?;
        if pipeline.records_steps() {
            // The record's chains are the explorer's, like map.json's (built on the recorder's
            // thread with the explorer's side coverage).
            pipeline.note_sides(explorer.side_coverage())?;
        }
        progress(t, explorer.mode_name());
        if let Some(reason) = explorer.ended() {
            break reason;
        }
        if t >= max_time {
            break EndReason::Timeout;
        }
        sim.set_command(WheelCommand::from_twist(twist.v, twist.omega, wheel_separation));
        frame = sim.step();
    };
    if let Some((path, writer)) = recorder {
        writer.finish().map_err(|source| RunError::Record { path, source })?;
    }
    // The explorer's chains know which sides of thin walls the scans have seen.
    let chains = explorer.chains(&MapSnapshot::from_slam(pipeline.slam()));
    let mut run = pipeline.finish(Ended::Explorer(ended), source(distance), Some(sim.time()))?;
    run.chains = chains;
    run.explorer = explorer.stats().clone();
    run.verdict = Some(verdict(
        &truth,
        map_to_world,
        &map_segments(&run.lines),
        &run.trajectory,
        &run.covariances,
        &run.ground_truth,
    ));
    if let Some(v) = run.verdict.as_mut() {
        // The simulator's per-edge flags, on the edges the ground truth keeps (glass left out).
        let visible = world.edges_visible_to_laser();
        let observed: Vec<bool> =
            sim.observed_edges().iter().zip(&visible).filter(|(_, v)| **v).map(|(seen, _)| *seen).collect();
        v.map.set_observed(&observed);
    }
    run.wall_time = clock.elapsed().as_secs_f64();
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::TimeLimit;
    use smartrob_sim::World;

    fn square_room(side: f64, pillar: Option<f64>) -> World {
        let mut text = format!(
            "name = \"room\"\n[robot]\nx = 1.0\ny = 1.0\nheading_deg = 0.0\n[[walls]]\npoints = [[0.0, 0.0], [{side}, 0.0], [{side}, {side}], [0.0, {side}]]\nclosed = true\n"
        );
        if let Some(r) = pillar {
            text.push_str(&format!("[[circles]]\ncenter = [{c}, {c}]\nradius = {r}\n", c = side / 2.0));
        }
        World::from_toml_str(&text, "room.toml").unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn the_automatic_limit_grows_with_the_surfaces_and_never_falls_below_its_minimum() {
        assert_eq!(TimeLimit::Auto.seconds(&square_room(8.0, None)), TimeLimit::AUTO_MIN_S);
        let hall = TimeLimit::Auto.seconds(&square_room(40.0, None));
        assert!((hall - TimeLimit::AUTO_S_PER_METRE * 160.0).abs() < 1e-9, "{hall}");
        let with_pillar = TimeLimit::Auto.seconds(&square_room(40.0, Some(1.0)));
        let pillar = TimeLimit::AUTO_S_PER_METRE * std::f64::consts::TAU;
        assert!((with_pillar - hall - pillar).abs() < 1e-9, "{with_pillar} vs {hall} + {pillar}");
        assert_eq!(TimeLimit::Auto.seconds(&square_room(200.0, None)), TimeLimit::AUTO_MAX_S);
        assert_eq!(TimeLimit::Seconds(30.0).seconds(&square_room(200.0, None)), 30.0);
    }

    #[test]
    fn a_time_limit_parses_from_auto_or_a_positive_number() {
        assert_eq!("auto".parse::<TimeLimit>(), Ok(TimeLimit::Auto));
        assert_eq!(" AUTO ".parse::<TimeLimit>(), Ok(TimeLimit::Auto));
        assert_eq!("900".parse::<TimeLimit>(), Ok(TimeLimit::Seconds(900.0)));
        assert_eq!("0.5".parse::<TimeLimit>(), Ok(TimeLimit::Seconds(0.5)));
        for bad in ["0", "-3", "nan", "inf", "", "soon"] {
            let err = bad.parse::<TimeLimit>().expect_err(bad);
            assert!(err.contains("auto"), "{bad}: {err}");
        }
        assert_eq!(TimeLimit::Auto.to_string(), "auto");
        assert_eq!(TimeLimit::Seconds(12.5).to_string(), "12.5");
    }

    /// The incidence model follows the laser's incidence effect, travels in a recorded log's
    /// `PARAM`s with the rest of the compensation, and a malformed value names its parameter.
    #[test]
    fn the_incidence_model_follows_the_lasers_effect_and_round_trips_through_params() {
        use super::{incidence_spot, SensorCompensation, PARAM_INCIDENCE_SPOT};
        use smartrob_sim::{Effect, Realism, SimConfig, Switch};
        let lms200 = SimConfig::preset(Realism::Lms200);
        let c = SensorCompensation::from_sim(&lms200);
        assert_eq!(c.incidence_spot, Some(incidence_spot(&lms200.laser)));
        let without = SensorCompensation::from_sim(&lms200.with_effect(Effect::Incidence, Switch::Off));
        assert_eq!(without.incidence_spot, None);
        assert_eq!(SensorCompensation::from_sim(&SimConfig::preset(Realism::Ideal)).incidence_spot, None);

        let params: std::collections::BTreeMap<String, String> =
            c.to_params().into_iter().map(|(k, v)| (k.to_string(), v)).collect();
        assert!(params.contains_key(PARAM_INCIDENCE_SPOT), "{params:?}");
        assert_eq!(SensorCompensation::from_params(&params), Ok(c));

        let mut bad = params.clone();
        bad.insert(PARAM_INCIDENCE_SPOT.to_string(), "0.01".to_string());
        let err = SensorCompensation::from_params(&bad).expect_err("one number");
        assert!(err.contains(PARAM_INCIDENCE_SPOT) && err.contains("two comma-separated"), "{err}");
        bad.insert(PARAM_INCIDENCE_SPOT.to_string(), "0.01,-1".to_string());
        let err = SensorCompensation::from_params(&bad).expect_err("negative");
        assert!(err.contains(PARAM_INCIDENCE_SPOT) && err.contains("-1"), "{err}");
    }
}
