//! How smoothly the replay page plays (issue 11 asks for at least 30 frames/s), measured in
//! headless Chromium on this machine's CPU (`enable_gpu: false`: software rasterisation, a
//! lower bound for a laptop with a GPU). Not a criterion bench: the figures come from the
//! browser's clock.
//!
//! By default it records `lab_complex` (seed 1) with the full and the simplified EKF, writes
//! their side-by-side replay (as `smartrob compare` does) and loads it. `REPLAY_BENCH_RUNS=DIR[,DIR…]`
//! replays run folders recorded with `--steps` instead (for example a whole Intel log).
//!
//! Printed for the page, on a 1600 × 1000 window:
//! - `draw`: mean milliseconds of one synchronous redraw of every panel (`window.smartrob.seek`
//!   over 100 steps spread over the run, each followed by a pixel read-back of every canvas so
//!   that the drawing is rasterised, not only recorded);
//! - `playing`: frames per second while the page plays at 250 steps/s (every animation frame
//!   shows a new step), counted by the page over 5 s.
//!
//! Skipped with a message where `/usr/bin/chromium` is absent. Run with
//! `cargo bench -p smartrob-explore --bench replay`.

use headless_chrome::{Browser, LaunchOptions, Tab};
use smartrob_explore::output::figures::record::RunSteps;
use smartrob_explore::output::replay::{replay_html, ReplayOptions};
use smartrob_explore::output::steps::STEPS_FILE;
use smartrob_explore::{run_exploration, RunConfig};
use smartrob_sim::World;
use smartrob_slam::filter::FilterKind;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const CHROMIUM: &str = "/usr/bin/chromium";
/// Seconds of playback counted for the frame rate.
const PLAY_SECONDS: f64 = 5.0;

fn main() {
    if !Path::new(CHROMIUM).exists() {
        eprintln!("skipped: {CHROMIUM} is absent (`apt-get install -y chromium`)");
        return;
    }
    let scratch = std::env::temp_dir().join(format!("smartrob-replay-bench-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("scratch folder");
    let folders: Vec<PathBuf> = match std::env::var("REPLAY_BENCH_RUNS") {
        Ok(list) => list.split(',').map(PathBuf::from).collect(),
        Err(_) => record_lab_complex(&scratch),
    };
    let runs: Vec<RunSteps> =
        folders.iter().map(|dir| RunSteps::read(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()))).collect();
    let steps: usize = runs.iter().map(|r| r.steps.len()).max().unwrap_or(0);
    let page = scratch.join("replay.html");
    let html = replay_html(&runs, &ReplayOptions::default());
    std::fs::write(&page, &html).expect("write the page");
    println!("replay of {} run(s), {steps} steps, {:.1} MB of HTML", runs.len(), html.len() as f64 / 1e6);

    let browser = launch();
    let tab = browser.new_tab().expect("a tab");
    let url = format!("file://{}", std::fs::canonicalize(&page).expect("page path").display());
    tab.navigate_to(&url).expect("navigate").wait_until_navigated().expect("page loads");
    let start = Instant::now();
    while eval(&tab, "window.smartrob && window.smartrob.ready === true") != serde_json::Value::Bool(true) {
        assert!(start.elapsed() < Duration::from_secs(120), "the page did not become ready in 120 s");
        std::thread::sleep(Duration::from_millis(100));
    }
    println!("ready after {:.1} s (parse and first draw)", start.elapsed().as_secs_f64());

    let draw_ms = eval(
        &tab,
        "(() => { const s = window.smartrob, n = s.steps, canvases = [...document.querySelectorAll('canvas')];
           const t0 = performance.now();
           for (let k = 0; k < 100; k++) {
             s.seek(Math.round(k * (n - 1) / 99));
             for (const c of canvases) if (c.width > 0 && c.height > 0) c.getContext('2d').getImageData(0, 0, 1, 1);
           }
           return (performance.now() - t0) / 100; })()",
    );
    println!("draw: {:.1} ms per redraw of every panel", draw_ms.as_f64().unwrap_or(f64::NAN));

    eval(
        &tab,
        "(() => { window.smartrob.seek(0); const sel = document.getElementById('speed'); sel.value = '250';
           sel.dispatchEvent(new Event('change')); document.getElementById('play').click(); return true; })()",
    );
    let (f0, t0) = frames(&tab);
    std::thread::sleep(Duration::from_secs_f64(PLAY_SECONDS));
    let (f1, t1) = frames(&tab);
    let seconds = (t1 - t0) / 1000.0;
    println!(
        "playing: {:.1} frames/s ({} frames in {seconds:.1} s, now at step {})",
        (f1 - f0) / seconds,
        f1 - f0,
        eval(&tab, "window.smartrob.step")
    );
    let _ = std::fs::remove_dir_all(&scratch);
}

/// Records lab_complex, seed 1, with both EKFs (`--steps`), into `scratch`; returns the folders.
fn record_lab_complex(scratch: &Path) -> Vec<PathBuf> {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds/lab_complex.toml");
    let world = World::from_file(&file).expect("bundled world");
    [FilterKind::Full, FilterKind::Simplified]
        .into_iter()
        .map(|filter| {
            let out = scratch.join(filter.to_string());
            std::fs::create_dir_all(&out).expect("run folder");
            let mut config = RunConfig::new(1, filter);
            config.steps = Some(out.join(STEPS_FILE));
            let run = run_exploration(&world, &config, &mut |_, _| {}).expect("run");
            run.write(&out).expect("write outputs");
            out
        })
        .collect()
}

fn launch() -> Browser {
    let args: Vec<&OsStr> =
        ["--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]
            .iter()
            .map(OsStr::new)
            .collect();
    Browser::new(LaunchOptions {
        path: Some(PathBuf::from(CHROMIUM)),
        headless: true,
        sandbox: false,
        enable_gpu: false,
        window_size: Some((1600, 1000)),
        args,
        idle_browser_timeout: Duration::from_secs(300),
        ..LaunchOptions::default()
    })
    .expect("chromium starts")
}

fn eval(tab: &Tab, js: &str) -> serde_json::Value {
    tab.evaluate(js, false).unwrap_or_else(|e| panic!("{js}: {e}")).value.unwrap_or(serde_json::Value::Null)
}

/// The page's frame count and clock (ms).
fn frames(tab: &Tab) -> (f64, f64) {
    let v = eval(tab, "JSON.stringify([window.smartrob.frames, performance.now()])");
    let pair: Vec<f64> = serde_json::from_str(v.as_str().unwrap_or("[]")).unwrap_or_default();
    (pair.first().copied().unwrap_or(f64::NAN), pair.get(1).copied().unwrap_or(f64::NAN))
}
