//! The search of the real-log defaults ([`LogRunConfig`]): a deterministic coordinate descent
//! over a documented grid per parameter, scored on the relation error of tuning logs and checked
//! on validation logs that never enter the score. Entry points: [`parameters`] (the grid),
//! [`benchmark_log`] (a log of `../shared/data` by name), [`tune`] (the search, a
//! [`TuneOutcome`] with [`TuneOutcome::to_json`] and [`TuneOutcome::markdown`]).
//!
//! **Relative errors.** For a configuration c and tuning logs L₁…Lₙ, e_L(c) / e_L(c₀), where e_L
//! is the mean translational relation error of Kümmerle et al. 2009 ([`relation_errors`]) of
//! the run over L and c₀ the starting configuration: 1 at the start, and each log weighs the
//! same whatever its absolute error (ACES's 0.3 m would otherwise count twice Intel's 0.18 m).
//!
//! **Objective** ([`Objective`], `--objective`). `worst` (the default): the largest relative
//! error over the tuning logs, so that a change must help the log it helps least (the worse
//! log) and cannot buy a gain on one log with a loss on the other. `mean`: their mean, the
//! objective of the first search, which chose defaults that gave Intel 0.120 m and ACES
//! 0.113 m but 2.668 m on the validation log Freiburg 079: it accepted changes that made one
//! tuning log much worse as long as the other gained more (`docs/tune/tune.md` of that search:
//! update angle 6° took ACES from 0.314 to 0.196 m and Intel from 0.178 to 0.153 m, but 2° had
//! made Intel 0.746 m). `all`: a value is accepted only if it lowers the relative error of
//! every tuning log by more than [`TuneSettings::min_gain`]; among such values the lowest mean
//! wins (the objective printed is the mean).
//!
//! **Smoothing** ([`Smoothing`], `--smooth`). The landscape is rough: neighbouring grid values
//! often differ by a factor of two, because a few decisive associations go right or wrong. With
//! `neighbours` (the default), a value of a parameter whose grid has three values or more is
//! judged by the mean, log by log, of its relative errors and those of its grid neighbours (the
//! next lower and higher values, with the other parameters where they are), so that a lucky
//! isolated point is not chosen: the value must sit in a good region. The neighbours are runs
//! the coordinate sweep makes anyway, so smoothing costs no run. Switches and choices (two
//! values) are judged unsmoothed. `none` judges each value by its own runs.
//!
//! **Search.** Coordinate descent: for each parameter in the order of [`parameters`], every
//! value of its grid is run with the other parameters at the current best; the value with the
//! best (smoothed) objective is kept if it beats the current value's (smoothed) objective by
//! more than [`TuneSettings::min_gain`] (for `all`: on every log), else the current value stays,
//! before the next parameter. A round visits every parameter; rounds repeat until one changes
//! nothing or [`TuneSettings::rounds`] are done. Every run is deterministic (the EKF draws no
//! random numbers), and a configuration already scored is not run again, so the same settings
//! give the same search, trial for trial.
//!
//! **Start** ([`TuneSettings::start`], `--start`). `hand` ([`LogRunConfig::hand_searched`], the
//! default of the command) or `default` ([`LogRunConfig::default`]).
//!
//! **Validation.** The chosen configuration and the starting one are run on each validation log
//! and reported in metres; these runs are made after the search and never change it.

use crate::evaluation::relations::{read_relations, relation_errors, Relation, RelationsError};
use crate::output::{write_atomic, OutputError};
use crate::pipeline::logrun::{run_log, LogRunConfig, LogRunError};
use smartrob_slam::filter::Association;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The logs of the benchmark in `../shared/data` (Kümmerle et al. 2009), each in
/// `NAME/NAME.clf.gz` with its relations in `NAME/NAME.relations`.
pub const BENCHMARK_LOGS: [&str; 3] = ["intel", "aces", "fr079"];

/// The default tuning logs.
pub const DEFAULT_TUNING_LOGS: [&str; 2] = ["intel", "aces"];

/// The default validation log: never used to choose a value.
pub const DEFAULT_VALIDATION_LOGS: [&str; 1] = ["fr079"];

/// A log and its relations.
#[derive(Debug, Clone, PartialEq)]
pub struct LogPair {
    /// Short name (`intel`).
    pub name: String,
    /// The CARMEN log.
    pub log: PathBuf,
    /// Its relations file.
    pub relations: PathBuf,
}

/// A failure of the search, naming the log, file or parameter.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TuneError {
    /// A log name that is not one of [`BENCHMARK_LOGS`].
    #[error("unknown log '{name}' (valid: {})", BENCHMARK_LOGS.join(", "))]
    UnknownLog {
        /// The name given.
        name: String,
    },
    /// A log or relations file that does not exist.
    #[error("{what} of log '{name}' not found: {}", path.display())]
    MissingFile {
        /// The log.
        name: String,
        /// `log file` or `relations file`.
        what: &'static str,
        /// The path looked at.
        path: PathBuf,
    },
    /// A parameter name that is not in [`parameters`].
    #[error("unknown parameter '{name}' (valid: {valid})")]
    UnknownParameter {
        /// The name given.
        name: String,
        /// The valid names.
        valid: String,
    },
    /// Settings that cannot give a search (no tuning log, a log both tuned and validated on…).
    #[error("{0}")]
    Settings(String),
    /// The relations of a log could not be read.
    #[error("log '{name}'")]
    Relations {
        /// The log.
        name: String,
        /// The cause.
        #[source]
        source: Box<RelationsError>,
    },
    /// A run failed.
    #[error("log '{name}': the run failed")]
    Run {
        /// The log.
        name: String,
        /// The cause.
        #[source]
        source: Box<LogRunError>,
    },
    /// No relation has both its scans in the run (a prefix too short for any relation).
    #[error("log '{name}': no relation has both scans within the {scans} scans run")]
    NoRelations {
        /// The log.
        name: String,
        /// Scans run.
        scans: usize,
    },
    /// Writing the results failed.
    #[error(transparent)]
    Output(#[from] Box<OutputError>),
}

/// The benchmark log `name` of the data folder `data` (`data/NAME/NAME.clf.gz` and
/// `data/NAME/NAME.relations`).
///
/// # Errors
/// [`TuneError::UnknownLog`] for a name not in [`BENCHMARK_LOGS`], [`TuneError::MissingFile`]
/// when a file is absent.
pub fn benchmark_log(data: &Path, name: &str) -> Result<LogPair, TuneError> {
    if !BENCHMARK_LOGS.contains(&name) {
        return Err(TuneError::UnknownLog { name: name.to_string() });
    }
    let folder = data.join(name);
    let pair = LogPair {
        name: name.to_string(),
        log: folder.join(format!("{name}.clf.gz")),
        relations: folder.join(format!("{name}.relations")),
    };
    for (what, path) in [("log file", &pair.log), ("relations file", &pair.relations)] {
        if !path.is_file() {
            return Err(TuneError::MissingFile { name: name.to_string(), what, path: path.clone() });
        }
    }
    Ok(pair)
}

/// One searched parameter of [`LogRunConfig`]: its grid, how to read and set it, how to print
/// a value. Values are `f64`; a switch is 0 or 1, a choice its index.
#[derive(Debug, Clone, Copy)]
pub struct Parameter {
    /// Name used on the command line and in the tables.
    pub name: &'static str,
    /// What it is, with its unit.
    pub description: &'static str,
    /// The values tried (besides the current one, which is always the incumbent).
    pub grid: &'static [f64],
    get: fn(&LogRunConfig) -> f64,
    set: fn(&mut LogRunConfig, f64),
    show: fn(f64) -> String,
}

impl Parameter {
    /// The parameter's value in `config`.
    #[must_use]
    pub fn value(&self, config: &LogRunConfig) -> f64 {
        (self.get)(config)
    }

    /// `config` with the parameter set to `value`.
    #[must_use]
    pub fn with(&self, config: &LogRunConfig, value: f64) -> LogRunConfig {
        let mut c = config.clone();
        (self.set)(&mut c, value);
        c
    }

    /// A value as the tables print it.
    #[must_use]
    pub fn show(&self, value: f64) -> String {
        (self.show)(value)
    }
}

fn plain(v: f64) -> String {
    format!("{v}")
}

fn degrees(v: f64) -> String {
    format!("{:.1}°", v.to_degrees())
}

fn switch(v: f64) -> String {
    if v > 0.5 { "on" } else { "off" }.to_string()
}

/// Every searched parameter with its grid, in the order the search visits them: the update
/// spacing, the odometry model and preprocessing, the observation conditioning and extraction,
/// then the SLAM knobs (gates, new lines, merge, drop, recovery, association). Each grid
/// brackets the value in use by a factor of two to four each way, finer near it.
#[must_use]
pub fn parameters() -> Vec<Parameter> {
    vec![
        Parameter {
            name: "update_distance",
            description: "update once the robot has moved this far since the last update, m",
            grid: &[0.1, 0.15, 0.2, 0.25, 0.35, 0.5],
            get: |c| c.update_distance,
            set: |c, v| c.update_distance = v,
            show: plain,
        },
        Parameter {
            name: "update_angle",
            description: "…or turned this much, rad",
            grid: &[0.0175, 0.035, 0.05, 0.07, 0.105, 0.175],
            get: |c| c.update_angle,
            set: |c, v| c.update_angle = v,
            show: degrees,
        },
        Parameter {
            name: "odom_sigma_per_metre",
            description: "odometry noise: translational σ per metre between updates, m/m",
            grid: &[0.02, 0.035, 0.05, 0.075, 0.1],
            get: |c| c.log.odometry_noise.sigma_per_metre,
            set: |c, v| c.log.odometry_noise.sigma_per_metre = v,
            show: plain,
        },
        Parameter {
            name: "odom_sigma_turn_per_metre",
            description: "odometry noise: heading σ per metre driven, rad/m",
            grid: &[0.05, 0.1, 0.15, 0.2, 0.3],
            get: |c| c.log.odometry_noise.sigma_turn_per_metre,
            set: |c, v| c.log.odometry_noise.sigma_turn_per_metre = v,
            show: plain,
        },
        Parameter {
            name: "odom_sigma_per_radian",
            description: "odometry noise: heading σ per radian turned, rad/rad",
            grid: &[0.05, 0.1, 0.15, 0.2, 0.3],
            get: |c| c.log.odometry_noise.sigma_per_radian,
            set: |c, v| c.log.odometry_noise.sigma_per_radian = v,
            show: plain,
        },
        Parameter {
            name: "odometry_latency",
            description: "seconds the odometry pose is ahead of the scan, s",
            grid: &[0.0, 0.02, 0.05, 0.1],
            get: |c| c.odometry_latency,
            set: |c, v| c.odometry_latency = v,
            show: plain,
        },
        Parameter {
            name: "odometry_calibration_gain",
            description: "gain of the odometry heading self-calibration (0: off)",
            grid: &[0.0, 0.02, 0.05, 0.1],
            get: |c| c.odometry_calibration_gain,
            set: |c, v| c.odometry_calibration_gain = v,
            show: plain,
        },
        Parameter {
            name: "sigma_floor_r",
            description: "σ of r added in quadrature to every observed line, m",
            grid: &[0.0, 0.005, 0.01, 0.02, 0.03],
            get: |c| c.observation_sigma_floor[1],
            set: |c, v| c.observation_sigma_floor[1] = v,
            show: plain,
        },
        Parameter {
            name: "sigma_floor_alpha",
            description: "σ of α added in quadrature to every observed line, rad",
            grid: &[0.0, 0.005, 0.01, 0.02],
            get: |c| c.observation_sigma_floor[0],
            set: |c, v| c.observation_sigma_floor[0] = v,
            show: degrees,
        },
        Parameter {
            name: "min_observation_points",
            description: "segments with fewer points are not given to the filter",
            grid: &[0.0, 8.0, 12.0, 20.0],
            get: |c| c.min_observation_points as f64,
            set: |c, v| c.min_observation_points = v as usize,
            show: plain,
        },
        Parameter {
            name: "extraction_min_length",
            description: "shortest extracted segment, m",
            grid: &[0.3, 0.4, 0.5, 0.6, 0.8],
            get: |c| c.extraction.min_length,
            set: |c, v| c.extraction.min_length = v,
            show: plain,
        },
        Parameter {
            name: "gating_probability",
            description: "probability of the individual and joint χ² gates",
            grid: &[0.95, 0.99, 0.995, 0.999],
            get: |c| c.slam.gating.probability,
            set: |c, v| c.slam.gating.probability = v,
            show: plain,
        },
        Parameter {
            name: "near_miss_probability",
            description: "χ²(2) probability below which a refused observation is a near miss (no new line)",
            grid: &[0.999, 0.9999, 0.99999],
            get: |c| c.slam.gating.new_line_probability,
            set: |c, v| c.slam.gating.new_line_probability = v,
            show: plain,
        },
        Parameter {
            name: "new_line_min_length",
            description: "shortest unmatched observation that becomes a map line, m",
            grid: &[0.4, 0.6, 0.8, 1.0],
            get: |c| c.slam.new_lines.min_length,
            set: |c, v| c.slam.new_lines.min_length = v,
            show: plain,
        },
        Parameter {
            name: "merge_probability",
            description: "probability of the χ²(2) test that merges two map lines",
            grid: &[0.95, 0.99, 0.999],
            get: |c| c.slam.merge.probability,
            set: |c, v| c.slam.merge.probability = v,
            show: plain,
        },
        Parameter {
            name: "new_line_joint_test",
            description: "a line created in this update merges only under the joint χ² test (off/on)",
            grid: &[0.0, 1.0],
            get: |c| f64::from(u8::from(c.slam.merge.new_line_joint_test)),
            set: |c, v| c.slam.merge.new_line_joint_test = v > 0.5,
            show: switch,
        },
        Parameter {
            name: "duplicate_distance",
            description: "a worse estimate within this of a better line is removed, m (0: off)",
            grid: &[0.0, 0.05, 0.1],
            get: |c| c.slam.merge.duplicate_distance,
            set: |c, v| c.slam.merge.duplicate_distance = v,
            show: plain,
        },
        Parameter {
            name: "drop_max_observations",
            description: "lines seen at most this often are dropped when the scan sees through them (0: never)",
            grid: &[0.0, 1.0, 2.0, 3.0],
            get: |c| f64::from(c.slam.drop.max_observations),
            set: |c, v| c.slam.drop.max_observations = v as u32,
            show: plain,
        },
        Parameter {
            name: "recovery_sigma",
            description: "pose σ added on an association failure, m (with 100° per metre in heading; 0: off)",
            grid: &[0.0, 0.1, 0.2, 0.3, 0.5],
            get: |c| c.slam.recovery.sigma.map_or(0.0, |s| s[0]),
            set: |c, v| {
                c.slam.recovery.sigma = (v > 0.0).then(|| [v, v, (100.0 * v).to_radians()]);
            },
            show: plain,
        },
        Parameter {
            name: "association",
            description: "data association: 0 nearest neighbour, 1 JCBB",
            grid: &[0.0, 1.0],
            get: |c| match c.slam.association {
                Association::NearestNeighbour => 0.0,
                Association::Jcbb => 1.0,
            },
            set: |c, v| {
                c.slam.association = if v > 0.5 { Association::Jcbb } else { Association::NearestNeighbour };
            },
            show: |v| if v > 0.5 { "jcbb" } else { "nn" }.to_string(),
        },
    ]
}

/// The parameters named in `names` (all of [`parameters`] when empty), in the search order.
///
/// # Errors
/// [`TuneError::UnknownParameter`] for a name not in [`parameters`].
pub fn select_parameters(names: &[String]) -> Result<Vec<Parameter>, TuneError> {
    let all = parameters();
    if names.is_empty() {
        return Ok(all);
    }
    for name in names {
        if !all.iter().any(|p| p.name == name) {
            let valid = all.iter().map(|p| p.name).collect::<Vec<_>>().join(", ");
            return Err(TuneError::UnknownParameter { name: name.clone(), valid });
        }
    }
    Ok(all.into_iter().filter(|p| names.iter().any(|n| n == p.name)).collect())
}

/// Settings of a search.
#[derive(Debug, Clone)]
pub struct TuneSettings {
    /// Logs the objective is computed on.
    pub tuning: Vec<LogPair>,
    /// Logs the chosen configuration is checked on afterwards (never in the objective).
    pub validation: Vec<LogPair>,
    /// Parameters searched, in order.
    pub parameters: Vec<Parameter>,
    /// The starting configuration (its filter is the one tuned).
    pub start: LogRunConfig,
    /// Most rounds of coordinate descent (default 2).
    pub rounds: usize,
    /// Only the first this many scans of every log (tuning and validation).
    pub max_scans: Option<usize>,
    /// A value replaces the current one only if it lowers the objective by more than this
    /// (default 0.002, i.e. 0.2 % of the starting error): smaller differences are within what
    /// one wrong pairing more or less changes.
    pub min_gain: f64,
    /// How a value is scored (default [`Objective::Worst`]).
    pub objective: Objective,
    /// Whether a value is judged with its grid neighbours (default [`Smoothing::Neighbours`]).
    pub smoothing: Smoothing,
    /// What the start is, for the report (`hand-searched`, `default`).
    pub start_label: String,
}

/// How a configuration's relative errors over the tuning logs (see the module documentation)
/// become the number the search lowers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// The mean relative error (the first search's objective).
    Mean,
    /// The largest relative error: a change must help the worse tuning log.
    Worst,
    /// A change must lower every log's relative error by more than the minimum gain; the mean
    /// ranks the changes that do.
    All,
}

impl Objective {
    /// The name on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Objective::Mean => "mean",
            Objective::Worst => "worst",
            Objective::All => "all",
        }
    }

    /// What it is, in words.
    #[must_use]
    pub fn description(self) -> &'static str {
        match self {
            Objective::Mean => "mean over the tuning logs of each log's relation error relative to the start's",
            Objective::Worst => "largest over the tuning logs of each log's relation error relative to the start's",
            Objective::All => {
                "a value is accepted only if it lowers every tuning log's relation error relative to the \
                 start's by more than the minimum gain; the mean of the relative errors ranks those that do"
            }
        }
    }

    /// The objective of relative errors `relative` (one per tuning log): their mean, or largest.
    #[must_use]
    pub fn value(self, relative: &[f64]) -> f64 {
        match self {
            Objective::Worst => relative.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Objective::Mean | Objective::All => relative.iter().sum::<f64>() / relative.len().max(1) as f64,
        }
    }

    /// Whether relative errors `candidate` beat `incumbent` by more than `min_gain`: in the
    /// objective, or for [`Objective::All`] on every log.
    #[must_use]
    pub fn improves(self, candidate: &[f64], incumbent: &[f64], min_gain: f64) -> bool {
        match self {
            Objective::Mean | Objective::Worst => self.value(candidate) < self.value(incumbent) - min_gain,
            Objective::All => candidate.iter().zip(incumbent).all(|(c, i)| *c < *i - min_gain),
        }
    }
}

/// Whether a value is judged by its own runs or with its grid neighbours' (see the module
/// documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Smoothing {
    /// Each value by its own runs.
    None,
    /// The mean, log by log, of the value's relative errors and its grid neighbours', for a
    /// parameter with three values or more.
    Neighbours,
}

impl Smoothing {
    /// The name on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Smoothing::None => "none",
            Smoothing::Neighbours => "neighbours",
        }
    }
}

/// The relative errors a value is judged by: `relative[i]` (one vector per value, the values in
/// ascending order), or with [`Smoothing::Neighbours`] and three values or more, the mean, log
/// by log, of `relative[i − 1]`, `relative[i]` and `relative[i + 1]` where they exist.
#[must_use]
pub fn judged(relative: &[Vec<f64>], smoothing: Smoothing) -> Vec<Vec<f64>> {
    if smoothing == Smoothing::None || relative.len() < 3 {
        return relative.to_vec();
    }
    (0..relative.len())
        .map(|i| {
            let window = &relative[i.saturating_sub(1)..(i + 2).min(relative.len())];
            (0..relative[i].len()).map(|log| window.iter().map(|r| r[log]).sum::<f64>() / window.len() as f64).collect()
        })
        .collect()
}

/// The index of the value the search keeps among values judged by `judged` (see [`judged`]),
/// the current one at `incumbent`: the lowest objective among those that improve on the
/// incumbent by more than `min_gain` (the first in order on a tie), or `incumbent`.
#[must_use]
pub fn choose(judged: &[Vec<f64>], incumbent: usize, objective: Objective, min_gain: f64) -> usize {
    let mut chosen = incumbent;
    for (i, candidate) in judged.iter().enumerate() {
        if i != incumbent
            && objective.improves(candidate, &judged[incumbent], min_gain)
            && (chosen == incumbent || objective.value(candidate) < objective.value(&judged[chosen]))
        {
            chosen = i;
        }
    }
    chosen
}

impl TuneSettings {
    /// Every parameter, two rounds, whole logs, from [`LogRunConfig::hand_searched`], the
    /// [`Objective::Worst`] objective with [`Smoothing::Neighbours`].
    #[must_use]
    pub fn new(tuning: Vec<LogPair>, validation: Vec<LogPair>) -> Self {
        TuneSettings {
            tuning,
            validation,
            parameters: parameters(),
            start: LogRunConfig::hand_searched(),
            rounds: 2,
            max_scans: None,
            min_gain: 0.002,
            objective: Objective::Worst,
            smoothing: Smoothing::Neighbours,
            start_label: "hand-searched".to_string(),
        }
    }
}

/// The score of one configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    /// Mean translational relation error per tuning log, metres (in the order of the logs).
    pub errors: Vec<f64>,
    /// Each error relative to the starting configuration's (1 at the start).
    pub relative: Vec<f64>,
    /// The [`Objective`] of the relative errors (unsmoothed).
    pub objective: f64,
}

/// One run of the search: a parameter set to a value, the others at the best so far.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// The round (1-based).
    pub round: usize,
    /// The parameter.
    pub parameter: &'static str,
    /// Its value.
    pub value: f64,
    /// The value as printed.
    pub shown: String,
    /// Its score.
    pub score: Score,
    /// The objective it was judged by: its own, or with [`Smoothing::Neighbours`] that of the
    /// mean of its and its grid neighbours' relative errors.
    pub judged: f64,
    /// Whether this was the incumbent (the value before the parameter was searched).
    pub incumbent: bool,
}

/// A configuration run on a validation log.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    /// The log.
    pub log: String,
    /// Relations used.
    pub used: usize,
    /// Mean ± std translational error of the starting configuration, metres.
    pub start: [f64; 2],
    /// Mean ± std translational error of the chosen configuration, metres.
    pub chosen: [f64; 2],
}

/// What a search found.
#[derive(Debug, Clone)]
pub struct TuneOutcome {
    /// Tuning log names.
    pub tuning: Vec<String>,
    /// The objective.
    pub objective: Objective,
    /// The smoothing.
    pub smoothing: Smoothing,
    /// What the start was.
    pub start_label: String,
    /// Scans per log (all when `None`).
    pub max_scans: Option<usize>,
    /// The parameters searched with their grids.
    pub parameters: Vec<Parameter>,
    /// Score of the starting configuration (objective 1).
    pub start: Score,
    /// The starting configuration.
    pub start_config: LogRunConfig,
    /// Score of the chosen configuration.
    pub best: Score,
    /// The chosen configuration.
    pub best_config: LogRunConfig,
    /// Every scored value, in search order (a value met again is reported with its stored score).
    pub trials: Vec<Trial>,
    /// The value kept at the end of each parameter's search: (round, parameter, value as
    /// printed, objective after it).
    pub kept: Vec<(usize, &'static str, String, f64)>,
    /// Rounds run.
    pub rounds: usize,
    /// Distinct configurations run on the tuning logs.
    pub runs: usize,
    /// Results on the validation logs.
    pub validation: Vec<Validation>,
    /// Wall-clock seconds of the whole search.
    pub wall_time: f64,
}

/// Progress of a search, for a caller that prints as it goes.
#[derive(Debug, Clone)]
pub enum TuneEvent<'a> {
    /// The starting configuration was scored.
    Start(&'a Score),
    /// A value was scored (its `judged` objective is its own until the parameter's sweep is
    /// done; the judged trials are in [`TuneOutcome::trials`]).
    Trial(&'a Trial),
    /// A parameter was searched: the value kept.
    Chosen {
        /// The parameter.
        parameter: &'a Parameter,
        /// The value kept.
        value: f64,
        /// The objective after it.
        objective: f64,
    },
    /// A validation log was run.
    Validation(&'a Validation),
}

/// Loaded tuning logs and the scores already computed.
struct Scorer<'a> {
    logs: &'a [LogPair],
    relations: Vec<Vec<Relation>>,
    max_scans: Option<usize>,
    reference: Option<Vec<f64>>,
    cache: Vec<(Vec<u64>, Score)>,
    keys: Vec<Parameter>,
    objective: Objective,
}

impl Scorer<'_> {
    /// The configuration's key: every parameter's value, bit for bit.
    fn key(&self, config: &LogRunConfig) -> Vec<u64> {
        self.keys.iter().map(|p| p.value(config).to_bits()).collect()
    }

    fn score(&mut self, config: &LogRunConfig) -> Result<Score, TuneError> {
        let key = self.key(config);
        if let Some((_, s)) = self.cache.iter().find(|(k, _)| *k == key) {
            return Ok(s.clone());
        }
        let mut errors = Vec::with_capacity(self.logs.len());
        for (pair, relations) in self.logs.iter().zip(&self.relations) {
            errors.push(relation_error(pair, relations, config, self.max_scans)?[0]);
        }
        let reference = self.reference.get_or_insert_with(|| errors.clone());
        let relative: Vec<f64> = errors.iter().zip(reference.iter()).map(|(e, r)| e / r.max(1e-9)).collect();
        let objective = self.objective.value(&relative);
        let score = Score { errors, relative, objective };
        self.cache.push((key, score.clone()));
        Ok(score)
    }
}

/// Mean and std of the translational relation error of `config` over a log, and relations used.
fn relation_error(
    pair: &LogPair,
    relations: &[Relation],
    config: &LogRunConfig,
    max_scans: Option<usize>,
) -> Result<[f64; 3], TuneError> {
    let config = LogRunConfig { max_scans, steps: None, ..config.clone() };
    let run = run_log(&pair.log, &config, &mut |_| {})
        .map_err(|source| TuneError::Run { name: pair.name.clone(), source: Box::new(source) })?;
    let report = relation_errors(&run.trajectory, relations);
    if report.used == 0 {
        return Err(TuneError::NoRelations { name: pair.name.clone(), scans: run.frames });
    }
    Ok([report.translation.mean, report.translation.std, report.used as f64])
}

fn load_relations(pair: &LogPair) -> Result<Vec<Relation>, TuneError> {
    read_relations(&pair.relations)
        .map_err(|source| TuneError::Relations { name: pair.name.clone(), source: Box::new(source) })
}

/// Runs the search of the module documentation.
///
/// # Errors
/// [`TuneError::Settings`] without tuning logs or parameters, or with a log both in the tuning
/// and the validation set; any failure to read a log or its relations; a prefix with no
/// relation ([`TuneError::NoRelations`]).
pub fn tune(settings: &TuneSettings, progress: &mut dyn FnMut(TuneEvent<'_>)) -> Result<TuneOutcome, TuneError> {
    let clock = std::time::Instant::now();
    if settings.tuning.is_empty() {
        return Err(TuneError::Settings("no tuning log".to_string()));
    }
    if settings.parameters.is_empty() {
        return Err(TuneError::Settings("no parameter to search".to_string()));
    }
    if let Some(v) = settings.validation.iter().find(|v| settings.tuning.iter().any(|t| t.name == v.name)) {
        return Err(TuneError::Settings(format!(
            "log '{}' is both a tuning and a validation log: a validation log must never choose a value",
            v.name
        )));
    }
    if settings.max_scans == Some(0) {
        return Err(TuneError::Settings("max scans must be at least 1".to_string()));
    }
    let relations = settings.tuning.iter().map(load_relations).collect::<Result<Vec<_>, _>>()?;
    let validation_relations = settings.validation.iter().map(load_relations).collect::<Result<Vec<_>, _>>()?;
    let mut scorer = Scorer {
        logs: &settings.tuning,
        relations,
        max_scans: settings.max_scans,
        reference: None,
        cache: Vec::new(),
        keys: parameters(),
        objective: settings.objective,
    };
    let start = scorer.score(&settings.start)?;
    progress(TuneEvent::Start(&start));
    let mut best_config = settings.start.clone();
    let mut best = start.clone();
    let mut trials = Vec::new();
    let mut kept = Vec::new();
    let mut rounds = 0;
    for round in 1..=settings.rounds.max(1) {
        rounds = round;
        let mut changed = false;
        for parameter in &settings.parameters {
            let current = parameter.value(&best_config);
            let trial = |value: f64, score: Score, incumbent: bool| Trial {
                round,
                parameter: parameter.name,
                value,
                shown: parameter.show(value),
                judged: score.objective,
                score,
                incumbent,
            };
            let incumbent = trial(current, best.clone(), true);
            progress(TuneEvent::Trial(&incumbent));
            let mut sweep = vec![incumbent];
            for &value in parameter.grid.iter().filter(|v| v.to_bits() != current.to_bits()) {
                let score = scorer.score(&parameter.with(&best_config, value))?;
                let t = trial(value, score, false);
                progress(TuneEvent::Trial(&t));
                sweep.push(t);
            }
            // Judge the values in ascending order (the neighbours of smoothing), then keep one.
            let mut order: Vec<usize> = (0..sweep.len()).collect();
            order.sort_by(|&a, &b| sweep[a].value.total_cmp(&sweep[b].value));
            let relative: Vec<Vec<f64>> = order.iter().map(|&i| sweep[i].score.relative.clone()).collect();
            let by_value = judged(&relative, settings.smoothing);
            for (k, &i) in order.iter().enumerate() {
                sweep[i].judged = settings.objective.value(&by_value[k]);
            }
            let at = order.iter().position(|&i| i == 0).unwrap_or(0);
            let chosen = order[choose(&by_value, at, settings.objective, settings.min_gain)];
            if chosen != 0 {
                best_config = parameter.with(&best_config, sweep[chosen].value);
                best = sweep[chosen].score.clone();
                changed = true;
            }
            trials.extend(sweep);
            let value = parameter.value(&best_config);
            kept.push((round, parameter.name, parameter.show(value), best.objective));
            progress(TuneEvent::Chosen { parameter, value, objective: best.objective });
        }
        if !changed {
            break;
        }
    }
    let mut validation = Vec::new();
    for (pair, relations) in settings.validation.iter().zip(&validation_relations) {
        let s = relation_error(pair, relations, &settings.start, settings.max_scans)?;
        let c = relation_error(pair, relations, &best_config, settings.max_scans)?;
        let v = Validation { log: pair.name.clone(), used: c[2] as usize, start: [s[0], s[1]], chosen: [c[0], c[1]] };
        progress(TuneEvent::Validation(&v));
        validation.push(v);
    }
    Ok(TuneOutcome {
        tuning: settings.tuning.iter().map(|t| t.name.clone()).collect(),
        objective: settings.objective,
        smoothing: settings.smoothing,
        start_label: settings.start_label.clone(),
        max_scans: settings.max_scans,
        parameters: settings.parameters.clone(),
        start,
        start_config: settings.start.clone(),
        best,
        best_config,
        trials,
        kept,
        rounds,
        runs: scorer.cache.len(),
        validation,
        wall_time: clock.elapsed().as_secs_f64(),
    })
}

/// Names of the output files in the folder given to [`TuneOutcome::write`].
pub const TUNE_JSON: &str = "tune.json";
/// See [`TUNE_JSON`].
pub const TUNE_MD: &str = "tune.md";

impl TuneOutcome {
    /// The parameters whose chosen value differs from the start: (name, start, chosen), printed.
    #[must_use]
    pub fn changes(&self) -> Vec<(&'static str, String, String)> {
        self.parameters
            .iter()
            .filter(|p| p.value(&self.start_config).to_bits() != p.value(&self.best_config).to_bits())
            .map(|p| (p.name, p.show(p.value(&self.start_config)), p.show(p.value(&self.best_config))))
            .collect()
    }

    /// The whole search as JSON: settings, grids, every trial, the chosen values, validation.
    #[must_use]
    pub fn to_json(&self) -> serde_json::Value {
        let score =
            |s: &Score| serde_json::json!({"errors_m": s.errors, "relative": s.relative, "objective": s.objective});
        serde_json::json!({
            "format": "smartrob-tune",
            "version": 2,
            "objective": self.objective.name(),
            "objective_description": self.objective.description(),
            "smoothing": self.smoothing.name(),
            "start_label": self.start_label,
            "tuning_logs": self.tuning,
            "max_scans": self.max_scans,
            "rounds": self.rounds,
            "runs": self.runs,
            "wall_time_s": self.wall_time,
            "start": score(&self.start),
            "best": score(&self.best),
            "parameters": self.parameters.iter().map(|p| serde_json::json!({
                "name": p.name,
                "description": p.description,
                "grid": p.grid,
                "start": p.value(&self.start_config),
                "chosen": p.value(&self.best_config),
            })).collect::<Vec<_>>(),
            "trials": self.trials.iter().map(|t| serde_json::json!({
                "round": t.round,
                "parameter": t.parameter,
                "value": t.value,
                "shown": t.shown,
                "incumbent": t.incumbent,
                "errors_m": t.score.errors,
                "relative": t.score.relative,
                "objective": t.score.objective,
                "judged": t.judged,
            })).collect::<Vec<_>>(),
            "validation": self.validation.iter().map(|v| serde_json::json!({
                "log": v.log,
                "relations": v.used,
                "start_m": v.start,
                "chosen_m": v.chosen,
            })).collect::<Vec<_>>(),
            "start_config": self.start_config.to_json(),
            "chosen_config": self.best_config.to_json(),
        })
    }

    /// The table of the search (parameter, values tried with their objective, value kept), one
    /// row per parameter and round.
    #[must_use]
    pub fn table(&self) -> String {
        let mut out = String::from(
            "| round | parameter | values tried: objective [judged] (error per log, m) | kept |\n|---|---|---|---|\n",
        );
        for (round, name, shown, objective) in &self.kept {
            let cells: Vec<String> = self
                .trials
                .iter()
                .filter(|t| t.round == *round && t.parameter == *name)
                .map(|t| {
                    let errors = t.score.errors.iter().map(|e| format!("{e:.3}")).collect::<Vec<_>>().join("/");
                    let mark = if t.incumbent { "*" } else { "" };
                    let judged =
                        if self.smoothing == Smoothing::None || t.judged.to_bits() == t.score.objective.to_bits() {
                            String::new()
                        } else {
                            format!(" [{:.3}]", t.judged)
                        };
                    format!("{}{mark}: {:.3}{judged} ({errors})", t.shown, t.score.objective)
                })
                .collect();
            let _ = writeln!(out, "| {round} | {name} | {} | {shown} ({objective:.3}) |", cells.join(", "));
        }
        out
    }

    /// `tune.md`: how the search was run, its table, the values changed and the validation.
    #[must_use]
    pub fn markdown(&self) -> String {
        let mut out = String::from("# Search of the real-log defaults (`smartrob tune`)\n\n");
        let scans = self.max_scans.map_or("whole logs".to_string(), |n| format!("first {n} scans of each log"));
        let smoothing = match self.smoothing {
            Smoothing::None => "each value judged by its own runs".to_string(),
            Smoothing::Neighbours => "each value of a parameter with three values or more judged by the mean, log by \
                                      log, of its relative errors and its grid neighbours' (in brackets)"
                .to_string(),
        };
        let _ = writeln!(
            out,
            "Tuning logs: {} ({scans}). Start: {}. Objective `{}`: {} (Kümmerle et al. 2009 translational \
             relation error; 1 = start); {smoothing}. Coordinate descent over the grid of each parameter, {} \
             round(s), {} distinct configurations run, {:.1} s. `*` marks the incumbent value when the parameter \
             was searched.\n",
            self.tuning.join(", "),
            self.start_label,
            self.objective.name(),
            self.objective.description(),
            self.rounds,
            self.runs,
            self.wall_time
        );
        let errors = |s: &Score| {
            self.tuning.iter().zip(&s.errors).map(|(n, e)| format!("{n} {e:.3} m")).collect::<Vec<_>>().join(", ")
        };
        let _ = writeln!(out, "Start: objective {:.3} ({}).", self.start.objective, errors(&self.start));
        let _ = writeln!(out, "Chosen: objective {:.3} ({}).\n", self.best.objective, errors(&self.best));
        out.push_str(&self.table());
        out.push_str("\n## Values changed\n\n");
        let changes = self.changes();
        if changes.is_empty() {
            out.push_str("None: no value beat the starting configuration by the minimum gain.\n");
        } else {
            out.push_str("| parameter | start | chosen |\n|---|---|---|\n");
            for (name, a, b) in changes {
                let _ = writeln!(out, "| {name} | {a} | {b} |");
            }
        }
        out.push_str("\n## Validation (never in the objective)\n\n");
        if self.validation.is_empty() {
            out.push_str("No validation log.\n");
        } else {
            out.push_str("| log | relations | start (m) | chosen (m) |\n|---|---|---|---|\n");
            for v in &self.validation {
                let _ = writeln!(
                    out,
                    "| {} | {} | {:.3} ± {:.3} | {:.3} ± {:.3} |",
                    v.log, v.used, v.start[0], v.start[1], v.chosen[0], v.chosen[1]
                );
            }
        }
        out
    }

    /// Writes [`TUNE_JSON`] and [`TUNE_MD`] into `dir` (created if needed); returns their paths.
    ///
    /// # Errors
    /// Any I/O error, naming the file.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, TuneError> {
        std::fs::create_dir_all(dir).map_err(|source| Box::new(OutputError::Io { path: dir.to_path_buf(), source }))?;
        let json = dir.join(TUNE_JSON);
        let text = serde_json::to_string_pretty(&self.to_json()).unwrap_or_default();
        write_atomic(&json, text.as_bytes()).map_err(Box::new)?;
        let md = dir.join(TUNE_MD);
        write_atomic(&md, self.markdown().as_bytes()).map_err(Box::new)?;
        Ok(vec![json, md])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worst_refuses_a_gain_on_one_log_bought_with_a_loss_on_the_other() {
        // Relative errors (intel, aces) of three values; the incumbent is the middle one.
        let values = vec![vec![0.5, 1.3], vec![1.0, 1.0], vec![0.9, 0.95]];
        // The mean prefers the first value (0.9), which makes aces 30 % worse.
        assert_eq!(choose(&values, 1, Objective::Mean, 0.002), 0);
        // The worst log decides: the first value's worst is 1.3; the third helps both.
        assert_eq!(choose(&values, 1, Objective::Worst, 0.002), 2);
        assert_eq!(choose(&values, 1, Objective::All, 0.002), 2);
        // All refuses a value that leaves one log unchanged, worst refuses a gain below min_gain.
        let flat = vec![vec![0.5, 1.0], vec![1.0, 1.0]];
        assert_eq!(choose(&flat, 1, Objective::All, 0.002), 1);
        assert_eq!(choose(&flat, 1, Objective::Worst, 0.002), 1);
        assert_eq!(choose(&flat, 1, Objective::Mean, 0.002), 0);
    }

    #[test]
    fn smoothing_passes_over_a_lucky_isolated_value() {
        // One log; values in ascending order. Value 1 is a lucky dip between two bad values,
        // values 3 and 4 form a good region. The incumbent is value 0.
        let raw: Vec<Vec<f64>> = [1.0, 0.3, 2.0, 0.6, 0.6].iter().map(|&r| vec![r]).collect();
        assert_eq!(choose(&raw, 0, Objective::Worst, 0.002), 1, "unsmoothed, the lucky dip wins");
        let smooth = judged(&raw, Smoothing::Neighbours);
        let means = [0.65, 1.1, 2.9 / 3.0, 3.2 / 3.0, 0.6];
        for (s, m) in smooth.iter().zip(means) {
            assert!((s[0] - m).abs() < 1e-12, "smoothed {s:?}, expected {m}");
        }
        assert_eq!(choose(&smooth, 0, Objective::Worst, 0.002), 4, "smoothed, the good region wins");
        // Two values (a switch) are never smoothed.
        let switch = vec![vec![1.0], vec![0.2]];
        assert_eq!(judged(&switch, Smoothing::Neighbours), switch);
    }

    #[test]
    fn objective_values() {
        let r = [0.8, 1.2, 0.7];
        assert!((Objective::Mean.value(&r) - 0.9).abs() < 1e-12);
        assert!((Objective::All.value(&r) - 0.9).abs() < 1e-12);
        assert!((Objective::Worst.value(&r) - 1.2).abs() < 1e-12);
    }

    #[test]
    fn hand_searched_differs_from_the_first_search_in_the_five_documented_values() {
        let differ = differing(&LogRunConfig::hand_searched(), &LogRunConfig::first_search());
        assert_eq!(
            differ,
            vec![
                ("update_angle", 0.05),
                ("odom_sigma_per_metre", 0.05),
                ("odometry_calibration_gain", 0.0),
                ("new_line_min_length", 0.6),
                ("merge_probability", 0.99),
            ]
        );
    }

    /// The default is the robust search's configuration of `docs/tune/robust/tune.md` (round 2,
    /// `sigma_floor_r` = 0.03): these values against the hand-searched start, every other
    /// parameter as there.
    #[test]
    fn the_default_differs_from_the_hand_searched_start_in_the_documented_values() {
        let differ = differing(&LogRunConfig::default(), &LogRunConfig::hand_searched());
        assert_eq!(
            differ,
            vec![
                ("update_distance", 0.5),
                ("update_angle", 0.175),
                ("odom_sigma_turn_per_metre", 0.05),
                ("odom_sigma_per_radian", 0.05),
                ("odometry_latency", 0.02),
                ("odometry_calibration_gain", 0.02),
                ("sigma_floor_r", 0.03),
                ("sigma_floor_alpha", 0.01),
                ("gating_probability", 0.999),
                ("near_miss_probability", 0.999),
                ("merge_probability", 0.95),
                ("duplicate_distance", 0.1),
                ("drop_max_observations", 0.0),
                ("recovery_sigma", 0.1),
            ]
        );
        let recovery = LogRunConfig::default().slam.recovery.sigma.expect("recovery on");
        let searched = parameters().into_iter().find(|p| p.name == "recovery_sigma").expect("a parameter");
        let set = searched.with(&LogRunConfig::hand_searched(), 0.1).slam.recovery.sigma.expect("recovery on");
        assert_eq!(recovery.map(f64::to_bits), set.map(f64::to_bits), "the search's heading σ, bit for bit");
    }

    /// The searched parameters whose value in `a` differs from `b`'s, with `a`'s value.
    fn differing(a: &LogRunConfig, b: &LogRunConfig) -> Vec<(&'static str, f64)> {
        parameters()
            .iter()
            .filter(|p| p.value(a).to_bits() != p.value(b).to_bits())
            .map(|p| (p.name, p.value(a)))
            .collect()
    }
}
