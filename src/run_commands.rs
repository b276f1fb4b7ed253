//! The run subcommands: `explore`, `eval`, `batch`, `batch-merge`, `slam` and `relations`, one
//! function each, with their arguments.

use crate::FilterArg;
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use smartrob_explore::evaluation::relations;
use smartrob_explore::evaluation::relations::read_tum;
use smartrob_explore::output::steps::STEPS_FILE;
use smartrob_explore::output::{parse_covariances, write_atomic, MapFile};
use smartrob_explore::pipeline::batch::{jsonl, markdown_table, merge_rows, read_jsonl, run_batch, BatchRow, Shard};
use smartrob_explore::pipeline::logrun::{run_log, LogRunConfig, LOG_SCAN_MATCHING};
use smartrob_explore::pipeline::record::{ground_truth, verdict};
use smartrob_explore::{run_exploration, EndReason, ExplorerConfig, RunConfig, RunResult, TimeLimit};
use smartrob_sim::generate::{generate_world, GenerateConfig, WorldKind};
use smartrob_sim::{Effect, Realism, SimConfig, Switch, World};
use smartrob_slam::extraction::ExtractionConfig;
use smartrob_slam::filter::{FilterKind, ParticleConfig, SlamConfig};
use smartrob_slam::log::LogOptions;
use smartrob_slam::scanmatch::ScanMatchConfig;
use smartrob_slam::{OdometryNoiseModel, Pose2};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Filters for a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BatchFilterArg {
    /// Full EKF only.
    Full,
    /// Simplified EKF only.
    Simplified,
    /// Particle filter only.
    Particle,
    /// Full and simplified EKF, on the same worlds and seeds.
    Both,
    /// All three filters, on the same worlds and seeds.
    All,
}

/// `--particles N`: the particle count of `--filter particle`.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct ParticleArgs {
    /// Particles of `--filter particle` (ignored by the EKFs).
    #[arg(long, default_value_t = ParticleConfig::default().particles)]
    particles: usize,
}

impl ParticleArgs {
    fn check(self) -> Result<()> {
        if self.particles == 0 || self.particles > 100_000 {
            bail!("--particles must be between 1 and 100000, got {}", self.particles);
        }
        Ok(())
    }

    /// The particle count, and the filter's seed from the run's.
    fn apply(self, slam: &mut SlamConfig, seed: Option<u64>) {
        slam.particle.particles = self.particles;
        if let Some(seed) = seed {
            slam.particle.seed = seed;
        }
    }
}

/// "full EKF", "simplified EKF", "particle filter".
fn filter_words(filter: FilterKind) -> String {
    match filter {
        FilterKind::Particle => "particle filter".to_string(),
        f => format!("{f} EKF"),
    }
}

/// Odometry error of the simulated robot (for runs harder than the defaults).
#[derive(clap::Args, Debug, Clone)]
pub struct OdometryArgs {
    /// Sensor and odometry realism preset: `ideal` (truncated Gaussian ranges, random wheel
    /// noise only) or `lms200` (mixed pixels, incidence, surfaces, range bias, dropouts, sweep
    /// timing, 20 ms latency, UMBmark systematic odometry errors, slip; the SLAM side then
    /// compensates the documented latency, sweep, range bias and odometry error bounds).
    #[arg(long, default_value = "lms200")]
    realism: Realism,
    /// Switch one effect of the preset on or off alone, as NAME=on|off (repeatable): mixed_pixels,
    /// incidence, surfaces, range_bias, dropouts, sweep, latency, odometry_systematic, slip.
    #[arg(long = "effect", value_name = "NAME=on|off", value_parser = parse_effect)]
    effects: Vec<(Effect, Switch)>,
    /// Wheel-encoder noise k (m^½): each wheel's travel error has variance k²·|travel|.
    #[arg(long, default_value_t = SimConfig::default().odometry.wheel_noise)]
    wheel_noise: f64,
    /// Systematic error: the left wheel's radius is off by this fraction (e.g. 0.01).
    #[arg(long, default_value_t = SimConfig::default().odometry.left_scale_error, allow_hyphen_values = true)]
    wheel_scale_error: f64,
    /// The extractor's model of the range noise's growth towards grazing incidence, from the
    /// simulated laser's beam spot (`ExtractionConfig::incidence_spot`): `on`, `off`, or (without
    /// the flag) on wherever the simulated laser has the incidence effect, as under the default
    /// `lms200`. `--incidence-model` alone is `on`. A `--record`ed log carries it.
    #[arg(long, value_name = "on|off", num_args = 0..=1, default_missing_value = "on", value_parser = parse_on_off)]
    incidence_model: Option<bool>,
}

impl OdometryArgs {
    fn check(&self) -> Result<()> {
        if !(self.wheel_noise.is_finite() && self.wheel_noise >= 0.0) {
            bail!("--wheel-noise must be a non-negative number, got {}", self.wheel_noise);
        }
        if !(self.wheel_scale_error.is_finite() && self.wheel_scale_error.abs() < 0.5) {
            bail!("--wheel-scale-error must be a fraction between -0.5 and 0.5, got {}", self.wheel_scale_error);
        }
        Ok(())
    }

    fn apply(&self, config: &mut RunConfig) {
        config.sim = SimConfig::preset(self.realism);
        for &(effect, switch) in &self.effects {
            config.sim = config.sim.with_effect(effect, switch);
        }
        config.sim.odometry.wheel_noise = self.wheel_noise;
        config.sim.odometry.left_scale_error = self.wheel_scale_error;
        config.incidence_model = self.incidence_model;
    }
}

/// `on` or `off`.
fn parse_on_off(text: &str) -> Result<bool, String> {
    match text.trim() {
        "on" => Ok(true),
        "off" => Ok(false),
        other => Err(format!("expected on or off, got `{other}`")),
    }
}

/// One `--effect NAME=on|off`.
fn parse_effect(text: &str) -> Result<(Effect, Switch), String> {
    let (name, state) = text.split_once('=').ok_or_else(|| format!("expected NAME=on|off, got `{text}`"))?;
    let effect: Effect = name.trim().parse().map_err(|e: smartrob_sim::UnknownName| e.to_string())?;
    let switch = match state.trim() {
        "on" => Switch::On,
        "off" => Switch::Off,
        other => return Err(format!("expected on or off after `{name}=`, got `{other}`")),
    };
    Ok((effect, switch))
}

/// The explorer's settings (for worlds unlike the bundled ones).
#[derive(clap::Args, Debug, Clone)]
pub struct ExplorerArgs {
    /// Explorer settings from a TOML file: each key an `ExplorerConfig` field (`speed = 0.5`),
    /// every key left out at its default.
    #[arg(long, value_name = "FILE.toml")]
    explorer_config: Option<PathBuf>,
}

impl ExplorerArgs {
    /// The settings the flag names, or the defaults.
    fn load(&self) -> Result<ExplorerConfig> {
        let Some(path) = &self.explorer_config else { return Ok(ExplorerConfig::default()) };
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("--explorer-config: cannot read {}", path.display()))?;
        ExplorerConfig::from_toml(&text).with_context(|| format!("--explorer-config {}", path.display()))
    }
}

/// `smartrob explore`.
#[derive(clap::Args, Debug)]
pub struct ExploreArgs {
    /// The world file (TOML).
    world: PathBuf,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Filter for the whole run.
    #[arg(long, value_enum, default_value_t = FilterArg::Full)]
    filter: FilterArg,
    /// Output folder [default: runs/<world>-<filter>-<seed>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Simulated seconds after which the run ends with `timeout`, or `auto`: 16 s per metre of the
    /// world's surfaces, from 1200 to 3600 s.
    #[arg(long, default_value = "auto", allow_negative_numbers = true)]
    max_time: TimeLimit,
    /// Also record the sensor stream as a CARMEN log.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Also write the per-step record steps.jsonl.gz into the output folder.
    #[arg(long)]
    steps: bool,
    #[command(flatten)]
    odometry: OdometryArgs,
    #[command(flatten)]
    explorer: ExplorerArgs,
    #[command(flatten)]
    particles: ParticleArgs,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `smartrob eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// The world file the run explored.
    world: PathBuf,
    /// The run's output folder.
    run_dir: PathBuf,
}

/// `smartrob batch`.
#[derive(clap::Args, Debug)]
pub struct BatchArgs {
    /// World files or folders.
    worlds: Vec<PathBuf>,
    /// Generated worlds as KIND:SEEDS (e.g. mixed:1..200), besides the files.
    #[arg(long)]
    generate: Vec<String>,
    /// Seeds, as A..B (inclusive) or a single number.
    #[arg(long, default_value = "1..3")]
    seeds: String,
    /// Filters to compare.
    #[arg(long, value_enum, default_value_t = BatchFilterArg::Both)]
    filter: BatchFilterArg,
    /// Run only the K-th of N disjoint slices of the worlds × seeds × filters (e.g. 2/8).
    #[arg(long, default_value = "1/1")]
    shard: Shard,
    /// Simulated seconds per run, or `auto`: 16 s per metre of each world's surfaces, from 1200
    /// to 3600 s.
    #[arg(long, default_value = "auto", allow_negative_numbers = true)]
    max_time: TimeLimit,
    /// Also write the table to this file, and one JSON line per run beside it (T.md → T.jsonl).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    odometry: OdometryArgs,
    #[command(flatten)]
    explorer: ExplorerArgs,
    #[command(flatten)]
    particles: ParticleArgs,
    /// No per-run lines on stderr.
    #[arg(long)]
    quiet: bool,
}

/// `smartrob batch-merge`.
#[derive(clap::Args, Debug)]
pub struct BatchMergeArgs {
    /// The shards' JSON lines.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// The merged table (T.md); the merged rows go to T.jsonl beside it.
    #[arg(long)]
    out: PathBuf,
}

/// `smartrob slam`.
#[derive(clap::Args, Debug)]
pub struct SlamArgs {
    /// The log (.clf, optionally gzip-compressed).
    log: PathBuf,
    /// Filter.
    #[arg(long, value_enum, default_value_t = FilterArg::Full)]
    filter: FilterArg,
    /// Output folder [default: runs/<log>-<filter>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Skip malformed lines (and count them) instead of stopping at the first.
    #[arg(long)]
    skip_malformed: bool,
    /// Process only the first N scans.
    #[arg(long)]
    max_scans: Option<usize>,
    /// One-sigma range error given to every reading, metres.
    #[arg(long, default_value_t = LogRunConfig::default().log.sigma_range)]
    sigma_range: f64,
    /// Odometry: translational sigma per metre travelled (m/m).
    #[arg(long, default_value_t = LogRunConfig::default().log.odometry_noise.sigma_per_metre)]
    odom_sigma_per_metre: f64,
    /// Odometry: rotational sigma per metre travelled (rad/m).
    #[arg(long, default_value_t = LogRunConfig::default().log.odometry_noise.sigma_turn_per_metre)]
    odom_sigma_turn_per_metre: f64,
    /// Odometry: rotational sigma per radian turned (rad/rad).
    #[arg(long, default_value_t = LogRunConfig::default().log.odometry_noise.sigma_per_radian)]
    odom_sigma_per_radian: f64,
    /// Also write the per-step record steps.jsonl.gz into the output folder.
    #[arg(long)]
    steps: bool,
    /// Trim a segment's corner samples even below the extractor's point minimum, as simulated
    /// runs do (`ExtractionConfig::trim_below_min_points`; off for logs: README, "Real laser logs").
    #[arg(long)]
    trim_below_min_points: bool,
    /// Match each scan against the last update's scan (point-to-line ICP fused with the
    /// odometry) for the prediction's motion and the poses between updates; off by default
    /// (README, "Scan matching").
    #[arg(long)]
    scan_matching: bool,
    /// With --scan-matching: the σ of one point-to-line residual, metres.
    #[arg(long, default_value_t = LOG_SCAN_MATCHING.point_sigma, requires = "scan_matching")]
    scan_match_sigma: f64,
    /// With --scan-matching: the radius within which a point finds its partner, metres.
    #[arg(long, default_value_t = LOG_SCAN_MATCHING.max_distance, requires = "scan_matching")]
    scan_match_radius: f64,
    #[command(flatten)]
    particles: ParticleArgs,
    /// Seed of the particle filter's sampling and resampling (the EKFs draw nothing).
    #[arg(long, default_value_t = ParticleConfig::default().seed)]
    seed: u64,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `smartrob relations`.
#[derive(clap::Args, Debug)]
pub struct RelationsArgs {
    /// A run folder (its trajectory.tum is used) or a TUM file.
    run_dir: PathBuf,
    /// The relations file.
    relations: PathBuf,
    /// Evaluate the run's odometry.tum instead of its trajectory.
    #[arg(long)]
    odometry: bool,
}

/// A progress bar on stderr (hidden with `--quiet`); a spinner when `len` is 0.
fn progress_bar(quiet: bool, len: u64, template: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = if len > 0 { ProgressBar::new(len) } else { ProgressBar::new_spinner() };
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

fn file_names(files: &[PathBuf]) -> String {
    files.iter().filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned())).collect::<Vec<_>>().join(", ")
}

/// One exploration with a progress bar of simulated seconds (hidden when `quiet`); `label` goes
/// before the clock (e.g. "full EKF ").
pub(crate) fn explore_with_progress(world: &World, config: &RunConfig, quiet: bool, label: &str) -> Result<RunResult> {
    let template = format!("{{spinner}} {label}{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} s simulated  {{msg}}");
    let bar = progress_bar(quiet, config.max_time.seconds(world).ceil() as u64, &template);
    let mut last = u64::MAX;
    let run = run_exploration(world, config, &mut |t, mode| {
        let s = t as u64;
        if s != last {
            last = s;
            bar.set_position(s);
            bar.set_message(mode.to_string());
        }
    });
    bar.finish_and_clear();
    Ok(run?)
}

/// `A..B` (inclusive) or `N`.
fn parse_seeds(text: &str) -> Result<Vec<u64>> {
    let parse =
        |s: &str| s.trim().parse::<u64>().with_context(|| format!("--seeds: {s:?} is not a seed (expected A..B or N)"));
    match text.split_once("..") {
        Some((a, b)) => {
            let (a, b) = (parse(a)?, parse(b.trim_start_matches('='))?);
            if b < a {
                bail!("--seeds: the range {text:?} is empty");
            }
            Ok((a..=b).collect())
        }
        None => Ok(vec![parse(text)?]),
    }
}

/// `smartrob explore`: one exploration run and its files.
pub fn explore(args: &ExploreArgs) -> Result<ExitCode> {
    let world = World::from_file(&args.world)?;
    args.odometry.check()?;
    let explorer = args.explorer.load()?;
    let filter = FilterKind::from(args.filter);
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-{filter}-{}", world.name, args.seed)));
    args.particles.check()?;
    let mut config = RunConfig::new(args.seed, filter);
    args.particles.apply(&mut config.slam, Some(args.seed));
    config.max_time = args.max_time;
    config.explorer = explorer;
    config.record.clone_from(&args.record);
    config.steps = args.steps.then(|| out.join(STEPS_FILE));
    args.odometry.apply(&mut config);
    let run = explore_with_progress(&world, &config, args.quiet, "")?;
    let mut files = run.write(&out)?;
    if let Some(steps) = &config.steps {
        files.push(steps.clone());
    }
    say!(
        "{}: {}, seed {}: ended {} after {:.0} s simulated in {:.2} s ({:.0}× real time)",
        world.name,
        filter_words(filter),
        args.seed,
        run.ended,
        run.duration,
        run.wall_time,
        run.realtime_factor()
    );
    if let Some(v) = &run.verdict {
        let m = &v.map;
        say!(
            "map: {} lines, precision {:.3}, recall {:.3}{}, {} ghost segments, line error mean {:.2}° / {:.3} m",
            run.lines.len(),
            m.precision,
            m.recall,
            m.recall_observed.map_or(String::new(), |r| format!(" ({r:.3} of what the scans saw)")),
            m.ghost_segments,
            m.mean_alpha_error_deg,
            m.mean_r_error
        );
        say!("pose: {}; ATE RMSE {}", v.nees_sentence(), v.ate_rmse.map_or("n/a".into(), |a| format!("{a:.3} m")));
    }
    say!("outputs written to {}/ ({})", out.display(), file_names(&files));
    if let Some(record) = &args.record {
        say!("sensor stream recorded to {}", record.display());
    }
    Ok(if run.ended == EndReason::AllChainsClosed { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// `smartrob eval`: the verdict of a run recomputed from its files, as the `metrics` of
/// `summary.json`, then one line per true edge.
pub fn eval(args: &EvalArgs) -> Result<ExitCode> {
    let world = World::from_file(&args.world)?;
    // A run of another world would be scored against the wrong walls without a word.
    let summary_path = args.run_dir.join("summary.json");
    if let Ok(text) = std::fs::read_to_string(&summary_path) {
        let summary: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", summary_path.display()))?;
        if let Some(run_world) = summary.get("world").and_then(serde_json::Value::as_str) {
            if run_world != world.name {
                bail!(
                    "{} is a run of the world `{run_world}`, but {} is `{}`",
                    args.run_dir.display(),
                    args.world.display(),
                    world.name
                );
            }
        }
    }
    let map_path = args.run_dir.join("map.json");
    let map = MapFile::read(&map_path)?;
    let Some(m2w) = map.map_to_world else {
        bail!("{}: map_to_world is null (a real log has no ground truth to evaluate against)", map_path.display());
    };
    let trajectory = read_tum(args.run_dir.join("trajectory.tum"))?;
    let truth = read_tum(args.run_dir.join("ground_truth.tum"))?;
    let cov_path = args.run_dir.join("covariance.txt");
    let covariances = if cov_path.exists() { parse_covariances(&cov_path)? } else { Vec::new() };
    let v = verdict(
        &ground_truth(&world),
        Pose2::new(m2w[0], m2w[1], m2w[2]),
        &map.segments(),
        &trajectory,
        &covariances,
        &truth,
    );
    say!("{}", serde_json::to_string_pretty(&v)?);
    for e in &v.map.edges {
        say!("{e}");
    }
    Ok(ExitCode::SUCCESS)
}

/// The world files named on the command line, folders expanded to their `.toml` files (sorted);
/// a folder without one is an error (a mistyped folder would give an empty table).
fn world_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for w in paths {
        if w.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(w)
                .with_context(|| format!("cannot read the folder {}", w.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "toml"))
                .collect();
            if found.is_empty() {
                bail!("the folder {} holds no world file (*.toml)", w.display());
            }
            found.sort();
            files.extend(found);
        } else {
            files.push(w.clone());
        }
    }
    Ok(files)
}

/// Worlds from `--generate KIND:SEEDS` (e.g. `mixed:1..200`): one named in-memory world per
/// seed, at the kind's default size.
fn generated_worlds(specs: &[String]) -> Result<Vec<World>> {
    let mut worlds = Vec::new();
    for spec in specs {
        let Some((kind, seeds)) = spec.split_once(':') else {
            bail!("--generate {spec:?}: expected KIND:SEEDS, e.g. mixed:1..20");
        };
        let kind: WorldKind = kind.parse().map_err(|e| anyhow::anyhow!("--generate {spec:?}: {e}"))?;
        for seed in parse_seeds(seeds).with_context(|| format!("--generate {spec:?}"))? {
            let (_, world) = generate_world(&GenerateConfig::new(kind, seed))
                .with_context(|| format!("--generate {spec:?}: seed {seed}"))?;
            worlds.push(world);
        }
    }
    Ok(worlds)
}

/// `T.md` → `T.jsonl`.
fn jsonl_path(table: &Path) -> PathBuf {
    table.with_extension("jsonl")
}

fn write_table(out: &Path, rows: &[BatchRow]) -> Result<()> {
    write_atomic(out, markdown_table(rows).as_bytes())?;
    let rows_path = jsonl_path(out);
    write_atomic(&rows_path, jsonl(rows).as_bytes())?;
    eprintln!("table written to {}, rows to {}", out.display(), rows_path.display());
    Ok(())
}

/// `smartrob batch`: many runs in parallel (every core), the table and the rows.
pub fn batch(args: &BatchArgs) -> Result<ExitCode> {
    args.odometry.check()?;
    let seeds = parse_seeds(&args.seeds)?;
    if args.worlds.is_empty() && args.generate.is_empty() {
        bail!("no worlds: name world files or folders, or --generate KIND:SEEDS");
    }
    let mut worlds: Vec<World> =
        world_files(&args.worlds)?.iter().map(|f| World::from_file(f)).collect::<Result<_, _>>()?;
    worlds.extend(generated_worlds(&args.generate)?);
    let filters = match args.filter {
        BatchFilterArg::Full => vec![FilterKind::Full],
        BatchFilterArg::Simplified => vec![FilterKind::Simplified],
        BatchFilterArg::Particle => vec![FilterKind::Particle],
        BatchFilterArg::Both => vec![FilterKind::Full, FilterKind::Simplified],
        BatchFilterArg::All => FilterKind::ALL.to_vec(),
    };
    args.particles.check()?;
    let explorer = args.explorer.load()?;
    let configure = |seed: u64, filter: FilterKind| {
        let mut c = RunConfig::new(seed, filter);
        args.particles.apply(&mut c.slam, Some(seed));
        c.max_time = args.max_time;
        c.explorer = explorer;
        args.odometry.apply(&mut c);
        c
    };
    let quiet = args.quiet;
    let done = |row: &BatchRow| {
        if !quiet {
            eprintln!("done: {} {} seed {}: {}", row.world, row.filter, row.seed, row.ended);
        }
    };
    let outcome = run_batch(&worlds, &seeds, &filters, args.shard, &configure, &done)?;
    say_raw!("{}", markdown_table(&outcome.rows));
    eprintln!(
        "{} runs in {:.1} s: {:.2} runs/s on {} threads",
        outcome.rows.len(),
        outcome.wall_time,
        outcome.runs_per_second(),
        rayon::current_num_threads()
    );
    if let Some(out) = &args.out {
        write_table(out, &outcome.rows)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// `smartrob batch-merge`: the shards' rows joined in job order.
pub fn batch_merge(args: &BatchMergeArgs) -> Result<ExitCode> {
    let shards = args.shards.iter().map(|p| read_jsonl(p)).collect::<Result<Vec<_>, _>>()?;
    let rows = merge_rows(shards)?;
    say_raw!("{}", markdown_table(&rows));
    write_table(&args.out, &rows)?;
    Ok(ExitCode::SUCCESS)
}

/// `smartrob slam`: SLAM over a log and its files.
pub fn slam(args: &SlamArgs) -> Result<ExitCode> {
    for (flag, value) in [
        ("--sigma-range", args.sigma_range),
        ("--odom-sigma-per-metre", args.odom_sigma_per_metre),
        ("--odom-sigma-turn-per-metre", args.odom_sigma_turn_per_metre),
        ("--odom-sigma-per-radian", args.odom_sigma_per_radian),
        ("--scan-match-sigma", args.scan_match_sigma),
        ("--scan-match-radius", args.scan_match_radius),
    ] {
        if !(value.is_finite() && value > 0.0) {
            bail!("{flag} must be a positive number, got {value}");
        }
    }
    args.particles.check()?;
    let defaults = LogRunConfig::default();
    let odometry_noise = OdometryNoiseModel {
        sigma_per_metre: args.odom_sigma_per_metre,
        sigma_turn_per_metre: args.odom_sigma_turn_per_metre,
        sigma_per_radian: args.odom_sigma_per_radian,
        ..defaults.log.odometry_noise
    };
    let filter = FilterKind::from(args.filter);
    let stem = args
        .log
        .file_name()
        .map_or_else(|| "log".to_string(), |n| n.to_string_lossy().split('.').next().unwrap_or("log").to_string());
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("{stem}-{filter}")));
    let config = LogRunConfig {
        log: LogOptions {
            skip_malformed: args.skip_malformed,
            sigma_range: args.sigma_range,
            odometry_noise,
            ..defaults.log
        },
        slam: {
            let mut slam = SlamConfig { filter, ..defaults.slam };
            args.particles.apply(&mut slam, Some(args.seed));
            slam
        },
        extraction: ExtractionConfig { trim_below_min_points: args.trim_below_min_points, ..defaults.extraction },
        max_scans: args.max_scans,
        steps: args.steps.then(|| out.join(STEPS_FILE)),
        scan_matching: args.scan_matching.then_some(ScanMatchConfig {
            point_sigma: args.scan_match_sigma,
            max_distance: args.scan_match_radius,
            ..LOG_SCAN_MATCHING
        }),
        ..defaults
    };
    let bar = progress_bar(
        args.quiet,
        args.max_scans.unwrap_or(0) as u64,
        "{spinner} {elapsed_precise} {pos} scans  {per_sec}",
    );
    let run = run_log(&args.log, &config, &mut |n| {
        if n % 50 == 0 {
            bar.set_position(n as u64);
        }
    })?;
    bar.finish_and_clear();
    let mut files = run.write(&out)?;
    if let Some(steps) = &config.steps {
        files.push(steps.clone());
    }
    let matched = run.updates.iter().filter(|u| u.scan_matched).count();
    let matched = match config.scan_matching {
        Some(_) => format!(", {matched} predicted by scan matching"),
        None => String::new(),
    };
    let skipped = match &run.source {
        smartrob_explore::Source::Log { skipped_lines, .. } if *skipped_lines > 0 => {
            format!(", {skipped_lines} malformed lines skipped")
        }
        _ => String::new(),
    };
    say!(
        "{}: {} over {} scans in {:.1} s ({:.0} scans/s, {} filter updates{matched}): {} lines{skipped}",
        args.log.display(),
        filter_words(filter),
        run.frames,
        run.wall_time,
        run.frames as f64 / run.wall_time.max(1e-9),
        run.updates.len(),
        run.lines.len(),
    );
    say!("outputs written to {}/ ({})", out.display(), file_names(&files));
    Ok(ExitCode::SUCCESS)
}

/// `smartrob relations`: the relation error of a trajectory.
pub fn relations(args: &RelationsArgs) -> Result<ExitCode> {
    let tum = if args.run_dir.is_dir() {
        args.run_dir.join(if args.odometry { "odometry.tum" } else { "trajectory.tum" })
    } else {
        args.run_dir.clone()
    };
    let trajectory = read_tum(&tum)?;
    let rels = relations::read_relations(&args.relations)?;
    let report = relations::relation_errors(&trajectory, &rels);
    say!("{}: {report}", tum.display());
    Ok(ExitCode::SUCCESS)
}
