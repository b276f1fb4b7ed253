//! `smartrob tune`: the search of the real-log defaults ([`smartrob_explore::pipeline::tune`])
//! on the relation error of tuning logs, checked on validation logs.

use crate::FilterArg;
use anyhow::{bail, Result};
use smartrob_explore::pipeline::logrun::LogRunConfig;
use smartrob_explore::pipeline::tune::{
    benchmark_log, select_parameters, tune, LogPair, Objective, Smoothing, TuneError, TuneEvent, TuneSettings,
    BENCHMARK_LOGS, DEFAULT_TUNING_LOGS, DEFAULT_VALIDATION_LOGS,
};
use smartrob_slam::filter::{FilterKind, SlamConfig};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `smartrob tune`.
#[derive(clap::Args, Debug)]
pub struct TuneArgs {
    /// Tuning logs (comma-separated names of the benchmark: intel, aces, fr079): the objective is
    /// computed from their relation errors, each relative to the starting configuration's.
    #[arg(long, value_delimiter = ',', default_values_t = DEFAULT_TUNING_LOGS.map(String::from))]
    logs: Vec<String>,
    /// Validation logs, run with the chosen configuration after the search and never in the
    /// objective ("none" for none).
    #[arg(long, value_delimiter = ',', default_values_t = DEFAULT_VALIDATION_LOGS.map(String::from))]
    validation: Vec<String>,
    /// The folder of the logs: NAME/NAME.clf.gz and NAME/NAME.relations.
    #[arg(long, default_value = "../shared/data")]
    data: PathBuf,
    /// Only the first N scans of every log.
    #[arg(long)]
    max_scans: Option<usize>,
    /// Parameters to search (comma-separated) [default: all, in the documented order].
    #[arg(long, value_delimiter = ',')]
    params: Vec<String>,
    /// Most rounds of coordinate descent (it stops earlier when a round changes nothing).
    #[arg(long, default_value_t = 2)]
    rounds: usize,
    /// How the per-log relative errors are scored: worst (the largest: a change must help the
    /// worse tuning log), mean (their mean, the first search's), all (a change must lower every
    /// log's error by more than the minimum gain; the mean ranks those that do).
    #[arg(long, value_enum, default_value_t = ObjectiveArg::Worst)]
    objective: ObjectiveArg,
    /// neighbours: a value of a parameter with three values or more is judged by the mean of its
    /// and its grid neighbours' relative errors, so that a lucky isolated point is not chosen;
    /// none: each value by its own runs.
    #[arg(long, value_enum, default_value_t = SmoothArg::Neighbours)]
    smooth: SmoothArg,
    /// The starting configuration: hand (the hand-searched values the first search started from,
    /// `LogRunConfig::hand_searched`) or default (`LogRunConfig::default`).
    #[arg(long, value_enum, default_value_t = StartArg::Hand)]
    start: StartArg,
    /// A value replaces the current one only if it lowers the objective by more than this.
    #[arg(long, default_value_t = 0.002)]
    min_gain: f64,
    /// The filter tuned.
    #[arg(long, value_enum, default_value_t = FilterArg::Full)]
    filter: FilterArg,
    /// Folder for tune.json and tune.md.
    #[arg(long, default_value = "runs/tune")]
    out: PathBuf,
    /// No line per trial.
    #[arg(long)]
    quiet: bool,
}

/// `--objective`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum ObjectiveArg {
    Worst,
    Mean,
    All,
}

/// `--smooth`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum SmoothArg {
    Neighbours,
    None,
}

/// `--start`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum StartArg {
    Hand,
    Default,
}

fn logs(data: &Path, names: &[String]) -> Result<Vec<LogPair>> {
    let names: Vec<&str> = names.iter().map(|n| n.trim()).filter(|n| !n.is_empty() && *n != "none").collect();
    // A misspelt name is reported before a missing file, whatever the order on the line.
    if let Some(unknown) = names.iter().find(|n| !BENCHMARK_LOGS.contains(n)) {
        return Err(TuneError::UnknownLog { name: unknown.to_string() }.into());
    }
    names.into_iter().map(|name| Ok(benchmark_log(data, name)?)).collect()
}

/// `smartrob tune`: the search, its table on stdout, tune.json and tune.md.
pub fn run(args: &TuneArgs) -> Result<ExitCode> {
    if args.rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    if args.max_scans == Some(0) {
        bail!("--max-scans must be at least 1");
    }
    if !(args.min_gain.is_finite() && args.min_gain >= 0.0) {
        bail!("--min-gain must be a finite number ≥ 0, not {}", args.min_gain);
    }
    let parameters = select_parameters(&args.params)?;
    let tuning = logs(&args.data, &args.logs)?;
    if tuning.is_empty() {
        bail!("--logs names no tuning log");
    }
    let validation = logs(&args.data, &args.validation)?;
    let (start, start_label) = match args.start {
        StartArg::Hand => (LogRunConfig::hand_searched(), "hand-searched (LogRunConfig::hand_searched)"),
        StartArg::Default => (LogRunConfig::default(), "default (LogRunConfig::default)"),
    };
    let filter = FilterKind::from(args.filter);
    let mut settings = TuneSettings::new(tuning, validation);
    settings.start = LogRunConfig { slam: SlamConfig { filter, ..start.slam }, ..start };
    settings.start_label = start_label.to_string();
    settings.objective = match args.objective {
        ObjectiveArg::Worst => Objective::Worst,
        ObjectiveArg::Mean => Objective::Mean,
        ObjectiveArg::All => Objective::All,
    };
    settings.smoothing = match args.smooth {
        SmoothArg::Neighbours => Smoothing::Neighbours,
        SmoothArg::None => Smoothing::None,
    };
    settings.min_gain = args.min_gain;
    settings.parameters = parameters;
    settings.rounds = args.rounds;
    settings.max_scans = args.max_scans;
    let quiet = args.quiet;
    let names: Vec<String> = settings.tuning.iter().map(|t| t.name.clone()).collect();
    let outcome = tune(&settings, &mut |event| {
        if quiet {
            return;
        }
        let errors =
            |e: &[f64]| names.iter().zip(e).map(|(n, e)| format!("{n} {e:.3} m")).collect::<Vec<_>>().join(", ");
        match event {
            TuneEvent::Start(s) => eprintln!("start: objective {:.4} ({})", s.objective, errors(&s.errors)),
            TuneEvent::Trial(t) if !t.incumbent => eprintln!(
                "round {} {} = {}: objective {:.4} ({})",
                t.round,
                t.parameter,
                t.shown,
                t.score.objective,
                errors(&t.score.errors)
            ),
            TuneEvent::Trial(_) => {}
            TuneEvent::Chosen { parameter, value, objective } => {
                eprintln!("  {} kept at {} (objective {objective:.4})", parameter.name, parameter.show(value));
            }
            TuneEvent::Validation(v) => eprintln!(
                "validation {}: start {:.3} ± {:.3} m, chosen {:.3} ± {:.3} m",
                v.log, v.start[0], v.start[1], v.chosen[0], v.chosen[1]
            ),
        }
    })?;
    say_raw!("{}", outcome.markdown());
    let files = outcome.write(&args.out)?;
    let names = files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ");
    say!("search written to {names}");
    Ok(ExitCode::SUCCESS)
}
