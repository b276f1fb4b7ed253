//! `smartrob`: map building with laser scanners after the SmartROB-2 paper. A thin command line
//! over the `smartrob-sim`, `smartrob-slam` and `smartrob-explore` crates: [`Cli`] lists the
//! subcommands, each handled by one function (`run_commands` for runs and their evaluation).
//! A new group of subcommands goes in its own `src/*_commands.rs` with its `Args` structs and
//! one `Command` variant each.
//!
//! Exit codes: 0 success, 1 a run that failed its own checks, 2 bad input (file, flag).

use anyhow::{bail, Result};
use clap::{Parser, Subcommand, ValueEnum};
use smartrob_sim::{render_scan_svg, SimConfig, Simulator, World};
use smartrob_slam::filter::FilterKind;
use smartrob_slam::Pose2;
use std::path::PathBuf;
use std::process::ExitCode;

/// `println!` that ends the process quietly when stdout is closed (`smartrob eval … | head`)
/// instead of panicking.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout(), $($arg)*).is_err() {
            std::process::exit(0);
        }
    }};
}

/// `print!` with the same behaviour as [`say!`].
macro_rules! say_raw {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if write!(std::io::stdout(), $($arg)*).is_err() {
            std::process::exit(0);
        }
    }};
}

mod run_commands;
mod teach_commands;
mod tune_commands;
mod world_commands;

#[derive(Parser, Debug)]
#[command(
    name = "smartrob",
    version,
    about = "Map building with laser scanners and a simulated SmartROB-2 (line features, full and simplified EKF, chain-closing exploration)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Which filter to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum FilterArg {
    /// Full EKF: one joint covariance of the robot and every line.
    Full,
    /// The paper's simplified EKF: no cross-covariances.
    Simplified,
    /// Rao-Blackwellised particle filter over line maps (FastSLAM 2.0; --particles).
    Particle,
}

impl From<FilterArg> for FilterKind {
    fn from(f: FilterArg) -> Self {
        match f {
            FilterArg::Full => FilterKind::Full,
            FilterArg::Simplified => FilterKind::Simplified,
            FilterArg::Particle => FilterKind::Particle,
        }
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Validate a world file and print what it holds.
    Check(CheckArgs),
    /// One scan pair from a pose, drawn over the true walls as SVG (the paper's figure 4b).
    Scan(ScanArgs),
    /// A whole exploration run: simulator + SLAM + explorer, headless.
    Explore(run_commands::ExploreArgs),
    /// Recompute the ground-truth metrics of a run from its files.
    Eval(run_commands::EvalArgs),
    /// Many runs, one markdown table and one JSON line per run (worlds may be folders of .toml files).
    Batch(run_commands::BatchArgs),
    /// Join the JSON lines of a batch's shards into the table and rows an unsharded batch gives.
    BatchMerge(run_commands::BatchMergeArgs),
    /// SLAM over a real (or recorded) CARMEN log.
    Slam(run_commands::SlamArgs),
    /// A random world (office, hall or mixed floor) that validates and is connected; the same
    /// seed gives the same file.
    Generate(world_commands::GenerateArgs),
    /// A world from a ROS map_server occupancy map (YAML and PGM/PNG image).
    ImportMap(world_commands::ImportMapArgs),
    /// The relation error of Kümmerle et al. 2009 of a run's trajectory.
    Relations(run_commands::RelationsArgs),
    /// The paper's figures 5–7 (SVG, PNG with --png) from a run's per-step record.
    Figures(teach_commands::FiguresArgs),
    /// One self-contained HTML page that plays one run or several side by side.
    Replay(teach_commands::ReplayArgs),
    /// Every filter on the same world and seed, and their side-by-side replay.
    Compare(teach_commands::CompareArgs),
    /// The README's teaching gallery (figures and replays of both filters) in docs/gallery.
    Gallery(teach_commands::GalleryArgs),
    /// Search the real-log defaults on the relation error of tuning logs (coordinate descent over
    /// a documented grid), checked on validation logs; writes tune.json and tune.md.
    Tune(tune_commands::TuneArgs),
}

/// `smartrob check`.
#[derive(clap::Args, Debug)]
struct CheckArgs {
    /// The world file (TOML).
    world: PathBuf,
}

/// `smartrob scan`.
#[derive(clap::Args, Debug)]
struct ScanArgs {
    /// The world file (TOML).
    world: PathBuf,
    /// Robot x in the world frame, metres [default: the world's start pose].
    #[arg(long, allow_hyphen_values = true)]
    x: Option<f64>,
    /// Robot y in the world frame, metres [default: the start pose].
    #[arg(long, allow_hyphen_values = true)]
    y: Option<f64>,
    /// Robot heading in the world frame, degrees [default: the start pose].
    #[arg(long, allow_hyphen_values = true)]
    heading_deg: Option<f64>,
    /// Seed of the range noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output SVG.
    #[arg(long, default_value = "scan.svg")]
    out: PathBuf,
}

fn main() -> ExitCode {
    match try_main() {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::from(2)
        }
    }
}

fn try_main() -> Result<ExitCode> {
    match Cli::parse().command {
        Command::Check(args) => check(&args),
        Command::Scan(args) => scan(&args),
        Command::Explore(args) => run_commands::explore(&args),
        Command::Eval(args) => run_commands::eval(&args),
        Command::Batch(args) => run_commands::batch(&args),
        Command::BatchMerge(args) => run_commands::batch_merge(&args),
        Command::Slam(args) => run_commands::slam(&args),
        Command::Relations(args) => run_commands::relations(&args),
        Command::Generate(args) => {
            world_commands::generate(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::ImportMap(args) => {
            world_commands::import_map(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Figures(args) => teach_commands::figures(&args),
        Command::Replay(args) => teach_commands::replay(&args),
        Command::Compare(args) => teach_commands::compare(&args),
        Command::Gallery(args) => teach_commands::gallery(&args),
        Command::Tune(args) => tune_commands::run(&args),
    }
}

/// `smartrob check`: validate a world file and print its summary.
fn check(args: &CheckArgs) -> Result<ExitCode> {
    let world = World::from_file(&args.world)?;
    say!("{}", world.summary());
    Ok(ExitCode::SUCCESS)
}

/// `smartrob scan`: one scan pair from a pose, as SVG.
fn scan(args: &ScanArgs) -> Result<ExitCode> {
    let world = World::from_file(&args.world)?;
    let start = world.robot_start;
    let pose = Pose2::new(
        args.x.unwrap_or(start.x),
        args.y.unwrap_or(start.y),
        args.heading_deg.map_or(start.phi, f64::to_radians),
    );
    if !pose.is_finite() {
        bail!("the pose ({}, {}, {}) is not finite", pose.x, pose.y, pose.phi);
    }
    let mut sim = Simulator::new(&world, SimConfig::default(), args.seed);
    let scans = sim.scan_from(pose);
    let svg = render_scan_svg(&world, pose, &scans);
    smartrob_explore::output::write_atomic(&args.out, svg.as_bytes())?;
    let hits: usize = scans.scans.iter().map(|s| s.ranges.iter().filter(|r| r.is_some()).count()).sum();
    let beams: usize = scans.scans.iter().map(|s| s.ranges.len()).sum();
    say!("{hits} of {beams} beams returned; figure written to {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}
