//! The teaching subcommands: `figures` (the paper's figures 5–7 from a run's per-step record),
//! `replay` (one self-contained HTML page playing one or more runs side by side), `compare`
//! (every filter on the same world and seed, and their side-by-side replay) and `gallery` (the
//! README's teaching gallery in `docs/gallery/`), one function each, with their arguments.

use crate::run_commands::explore_with_progress;
use anyhow::{bail, Context, Result};
use smartrob_explore::output::figures::record::RunSteps;
use smartrob_explore::output::figures::{write_figures, FigureOptions, Raster};
use smartrob_explore::output::replay::{replay_html, ReplayOptions};
use smartrob_explore::output::steps::STEPS_FILE;
use smartrob_explore::output::write_atomic;
use smartrob_explore::{RunConfig, TimeLimit};
use smartrob_sim::World;
use smartrob_slam::filter::FilterKind;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Every filter `compare` runs, in panel order.
const FILTERS: [FilterKind; 2] = [FilterKind::Full, FilterKind::Simplified];

/// `smartrob figures`.
#[derive(clap::Args, Debug)]
pub struct FiguresArgs {
    /// A run folder holding steps.jsonl.gz (explore or slam with --steps), or the file itself.
    run_dir: PathBuf,
    /// Output folder [default: RUN_DIR/figures].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Step numbers for fig5 (each a panel) and fig7 (the last), e.g. 10,200,450 [default: at
    /// the run's events].
    #[arg(long, value_delimiter = ',')]
    steps: Option<Vec<usize>>,
    /// Also write a PNG of each figure.
    #[arg(long)]
    png: bool,
}

/// `smartrob replay`.
#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// Run folders (each with steps.jsonl.gz), shown side by side in this order.
    #[arg(required = true)]
    run_dirs: Vec<PathBuf>,
    /// The HTML file to write.
    #[arg(long, default_value = "replay.html")]
    out: PathBuf,
    /// Scan points kept per run (at least 60 per step are always kept).
    #[arg(long, default_value_t = ReplayOptions::default().max_points)]
    max_points: usize,
}

/// `smartrob compare`.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// The world file (TOML).
    world: PathBuf,
    /// Seed of every random draw (the same for every filter).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder: one run folder per filter and replay.html [default: runs/compare-<world>-<seed>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Simulated seconds after which each run ends with `timeout`, or `auto` (as for `explore`).
    #[arg(long, default_value = "auto", allow_negative_numbers = true)]
    max_time: TimeLimit,
    /// Also write each run's figures (SVG and PNG) into RUN/figures.
    #[arg(long)]
    figures: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `smartrob gallery`.
#[derive(clap::Args, Debug)]
pub struct GalleryArgs {
    /// Worlds to show, each as PATH or PATH@SEED [default: worlds/lab_complex.toml,
    /// worlds/big_hall.toml and worlds/teaching/open_hall.toml@1, those that exist].
    worlds: Vec<String>,
    /// Output folder (emptied first: it holds only what this command writes).
    #[arg(long, default_value = "docs/gallery")]
    out: PathBuf,
    /// Seed of the runs of the worlds given without @SEED.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulated seconds per run, or `auto` (as for `explore`).
    #[arg(long, default_value = "auto", allow_negative_numbers = true)]
    max_time: TimeLimit,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// The gallery's worlds when none is named: the paper's lab, the open hall where the simplified
/// EKF is at its most overconfident, and the teaching hall at the seed where it leaves ghost walls
/// (the test `the_teaching_hall_shows_the_simplified_ekfs_ghost_walls_and_none_with_the_full_ekf`).
const GALLERY_WORLDS: [&str; 3] =
    ["worlds/lab_complex.toml", "worlds/big_hall.toml", "worlds/teaching/open_hall.toml@1"];

/// A gallery world `PATH[@SEED]`: the path and its seed (`default` without one). A path that
/// exists as given is taken whole, `@` and all.
fn world_and_seed(spec: &str, default: u64) -> Result<(PathBuf, u64)> {
    if Path::new(spec).exists() {
        return Ok((PathBuf::from(spec), default));
    }
    match spec.rsplit_once('@') {
        Some((path, seed)) => {
            let seed = seed
                .parse()
                .with_context(|| format!("{spec}: the seed after @ must be a whole number, not `{seed}`"))?;
            Ok((PathBuf::from(path), seed))
        }
        None => Ok((PathBuf::from(spec), default)),
    }
}

fn read_run(dir: &Path) -> Result<RunSteps> {
    RunSteps::read(dir).with_context(|| {
        format!(
            "cannot read the per-step record of {} (run `smartrob explore … --steps` or `smartrob slam … --steps`)",
            dir.display()
        )
    })
}

/// `smartrob figures`: fig5-sequence, fig6-final and fig7-step of a run.
pub fn figures(args: &FiguresArgs) -> Result<ExitCode> {
    let run = read_run(&args.run_dir)?;
    let base = if args.run_dir.is_dir() {
        args.run_dir.clone()
    } else {
        args.run_dir.parent().map(Path::to_path_buf).unwrap_or_default()
    };
    let out = args.out.clone().unwrap_or_else(|| base.join("figures"));
    let raster = if args.png { Raster::SvgAndPng } else { Raster::SvgOnly };
    let (figs, written) = write_figures(&run, &FigureOptions { steps: args.steps.clone() }, &out, raster)?;
    say!(
        "{}: fig5 at steps {:?}, fig7 at step {}; written to {}/ ({} files)",
        run.title(),
        figs.fig5_steps,
        figs.fig7_step,
        out.display(),
        written.len()
    );
    Ok(ExitCode::SUCCESS)
}

/// `smartrob replay`: the replay page of one or more runs.
pub fn replay(args: &ReplayArgs) -> Result<ExitCode> {
    if args.max_points == 0 {
        bail!("--max-points must be at least 1");
    }
    let runs = args.run_dirs.iter().map(|d| read_run(d)).collect::<Result<Vec<_>>>()?;
    write_replay(&runs, &args.out, args.max_points)?;
    Ok(ExitCode::SUCCESS)
}

fn write_replay(runs: &[RunSteps], out: &Path, max_points: usize) -> Result<()> {
    let options = ReplayOptions { max_points, ..ReplayOptions::default() };
    let html = replay_html(runs, &options);
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    write_atomic(out, html.as_bytes())?;
    say!(
        "replay of {} run(s), {} steps, {:.1} MB written to {}",
        runs.len(),
        runs.iter().map(|r| r.steps.len()).max().unwrap_or(0),
        html.len() as f64 / 1e6,
        out.display()
    );
    Ok(())
}

/// Where the paper's figure 6 shows (the simplified EKF's ghost walls, none with the full EKF),
/// for the hint `compare` prints when its simplified run leaves none.
const GHOST_WALL_DEMO: &str = "worlds/teaching/open_hall.toml";

/// Runs every filter of [`FILTERS`] on `world_file` at `seed`, each into its own folder under
/// `out` with its per-step record and a progress bar unless `quiet`; returns the folders and
/// each run's ghost segments (where the run has ground truth).
fn run_filters(
    world_file: &Path,
    seed: u64,
    max_time: TimeLimit,
    out: &Path,
    quiet: bool,
) -> Result<Vec<(PathBuf, Option<usize>)>> {
    let world = World::from_file(world_file)?;
    let mut dirs = Vec::new();
    for filter in FILTERS {
        let dir = out.join(format!("{}-{filter}-{seed}", world.name));
        let mut config = RunConfig::new(seed, filter);
        config.max_time = max_time;
        config.steps = Some(dir.join(STEPS_FILE));
        let run = explore_with_progress(&world, &config, quiet, &format!("{filter} EKF "))?;
        run.write(&dir)?;
        let verdict = run.verdict.as_ref().map_or(String::new(), |v| {
            format!(
                "; {} ghost segments, precision {:.3}; {}",
                v.map.ghost_segments,
                v.map.precision,
                v.nees_sentence()
            )
        });
        say!("{}: {filter} EKF, seed {seed}: ended {} after {:.0} s{verdict}", world.name, run.ended, run.duration);
        dirs.push((dir, run.verdict.as_ref().map(|v| v.map.ghost_segments)));
    }
    Ok(dirs)
}

/// `smartrob compare`: every filter on the same world and seed, then their replay side by side.
pub fn compare(args: &CompareArgs) -> Result<ExitCode> {
    let stem = args.world.file_stem().map_or("world".into(), |s| s.to_string_lossy().into_owned());
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("compare-{stem}-{}", args.seed)));
    let results = run_filters(&args.world, args.seed, args.max_time, &out, args.quiet)?;
    let dirs: Vec<&PathBuf> = results.iter().map(|(d, _)| d).collect();
    let runs = dirs.iter().map(|d| read_run(d)).collect::<Result<Vec<_>>>()?;
    let simplified = FILTERS.iter().position(|&f| f == FilterKind::Simplified);
    if simplified.and_then(|i| results[i].1) == Some(0) {
        // A teacher who came for the ghost wall should not be left with a clean map and no word.
        say!(
            "the simplified EKF left no ghost wall in this run (compare the two NEES lines above); \
             `smartrob compare {GHOST_WALL_DEMO}` (seed 1) shows the paper's figure 6, README \"Teaching\""
        );
    }
    if args.figures {
        for (run, dir) in runs.iter().zip(&dirs) {
            write_figures(run, &FigureOptions::default(), &dir.join("figures"), Raster::SvgAndPng)?;
        }
    }
    write_replay(&runs, &out.join("replay.html"), ReplayOptions::default().max_points)?;
    Ok(ExitCode::SUCCESS)
}

/// `smartrob gallery`: for each world, both filters' figures (PNG) and replay, and a screenshot
/// of the replay where Chromium is installed; `docs/gallery/` holds only what this writes.
pub fn gallery(args: &GalleryArgs) -> Result<ExitCode> {
    let worlds: Vec<(PathBuf, u64)> = if args.worlds.is_empty() {
        GALLERY_WORLDS
            .iter()
            .map(|spec| world_and_seed(spec, args.seed))
            .collect::<Result<Vec<_>>>()?
            .into_iter()
            .filter(|(p, _)| p.exists())
            .collect()
    } else {
        args.worlds.iter().map(|spec| world_and_seed(spec, args.seed)).collect::<Result<_>>()?
    };
    if worlds.is_empty() {
        bail!("no world to show (run from the repository root or name the worlds)");
    }
    if args.out.exists() {
        std::fs::remove_dir_all(&args.out).with_context(|| format!("cannot empty {}", args.out.display()))?;
    }
    let work = std::env::temp_dir().join(format!("smartrob-gallery-{}", std::process::id()));
    for (world, seed) in &worlds {
        let dirs = run_filters(world, *seed, args.max_time, &work, args.quiet)?;
        let runs = dirs.iter().map(|(d, _)| read_run(d)).collect::<Result<Vec<_>>>()?;
        for run in &runs {
            let dir = args.out.join(format!("{}-{}", run.header.name, run.header.filter));
            let (_, written) = write_figures(run, &FigureOptions::default(), &dir, Raster::SvgAndPng)?;
            // Keep the PNGs (the README shows them); the SVGs stay in the run folder.
            for path in written.iter().filter(|p| p.extension().is_some_and(|e| e == "svg")) {
                std::fs::remove_file(path).with_context(|| format!("cannot remove {}", path.display()))?;
            }
        }
        let name = &runs[0].header.name;
        let html = args.out.join(format!("{name}-replay.html"));
        write_replay(&runs, &html, ReplayOptions::default().max_points)?;
        let last = runs.iter().map(|r| r.steps.len()).max().unwrap_or(1) - 1;
        screenshot(&html, &args.out.join(format!("{name}-replay.png")), last * 3 / 4);
    }
    std::fs::remove_dir_all(&work).ok();
    say!("gallery written to {}/", args.out.display());
    Ok(ExitCode::SUCCESS)
}

/// A screenshot of a replay page at a step with headless Chromium, where installed.
fn screenshot(html: &Path, png: &Path, step: usize) {
    let Some(chromium) = ["/usr/bin/chromium", "/usr/bin/chromium-browser"].into_iter().find(|p| Path::new(p).exists())
    else {
        eprintln!("no Chromium found: the replay screenshot {} is not made", png.display());
        return;
    };
    let (Ok(html), Ok(dir)) = (std::fs::canonicalize(html), std::env::current_dir()) else { return };
    let status = std::process::Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--hide-scrollbars",
            "--window-size=1600,1500",
            "--virtual-time-budget=4000",
        ])
        .arg(format!("--screenshot={}", dir.join(png).display()))
        .arg(format!("file://{}#step={step}", html.display()))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status();
    match status {
        Ok(s) if s.success() => say!("replay screenshot written to {}", png.display()),
        _ => eprintln!("chromium could not take the screenshot {}", png.display()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gallery_world_may_name_its_seed() {
        assert_eq!(world_and_seed("worlds/a.toml@7", 1).unwrap(), (PathBuf::from("worlds/a.toml"), 7));
        assert_eq!(world_and_seed("worlds/a.toml", 3).unwrap(), (PathBuf::from("worlds/a.toml"), 3));
        let err = world_and_seed("worlds/a.toml@seven", 1).unwrap_err();
        assert!(format!("{err:#}").contains("the seed after @ must be a whole number, not `seven`"), "{err:#}");
        // A file whose name holds an @ is itself.
        let dir = std::env::temp_dir().join(format!("smartrob-at-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let odd = dir.join("hall@2.toml");
        std::fs::write(&odd, "").unwrap();
        let spec = odd.to_str().unwrap();
        assert_eq!(world_and_seed(spec, 5).unwrap(), (odd.clone(), 5));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
