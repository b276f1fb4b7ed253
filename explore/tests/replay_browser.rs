//! The replay page in a real browser (issue 11): headless Chromium loads a two-run replay of the
//! synthetic record, shows no console error or exception, opens the step of its `#step=N`
//! fragment, seeks through `window.smartrob` and reads the step back, toggles a layer from its
//! checkbox, and its screenshots are not blank and differ between steps and layers. The
//! correlation heat map is drawn (with its legend), blank off the blocks for the simplified
//! filter and not for the full one, and marks a hovered wall's rows; the explorer's goal and a
//! particle filter's cloud are layers that change the picture. Skipped
//! with a message where `/usr/bin/chromium` is absent (CI installs it). Also, without a
//! browser: the page is self-contained (no network reference) and its size follows the points
//! budget.

mod fixture;

use headless_chrome::protocol::cdp::Page::CaptureScreenshotFormatOption;
use headless_chrome::{Browser, LaunchOptions, Tab};
use smartrob_explore::output::figures::record::RunSteps;
use smartrob_explore::output::replay::{replay_html, run_data, ReplayOptions};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const CHROMIUM: &str = "/usr/bin/chromium";

fn two_runs(name: &str) -> (PathBuf, Vec<RunSteps>) {
    let dir = fixture::temp_dir(name);
    let full = fixture::write(&dir.join("full"), "full", true);
    let simplified = fixture::write(&dir.join("simplified"), "simplified", true);
    let runs = vec![RunSteps::read(&full).unwrap(), RunSteps::read(&simplified).unwrap()];
    (dir, runs)
}

#[test]
fn the_page_is_self_contained_and_follows_its_points_budget() {
    let (dir, runs) = two_runs("replay-static");
    let html = replay_html(&runs, &ReplayOptions::default());
    for bad in ["http://", "https://", "<script src", "<link", "@import", "url("] {
        assert!(!html.contains(bad), "the page must not reference anything outside it: found {bad:?}");
    }
    assert!(html.contains("\"format\":\"smartrob-replay\""));
    // 120 points per step at most when the budget allows 60 × 60 steps = 3600 points in all
    // (the floor of 60 per step applies): every 3rd of the ~180 returns.
    let (data, kept) =
        run_data(&runs[0], &ReplayOptions { max_points: 3600, max_corr_values: 1_000_000, ..ReplayOptions::default() });
    let all: usize = runs[0].steps.iter().map(|s| s.points_robot.len()).sum();
    assert!(kept < all / 2 && kept >= 60 * runs[0].steps.len() / 2, "kept {kept} of {all} points");
    assert_eq!(data["points_per_step"], 60);
    let (_, kept_all) = run_data(&runs[0], &ReplayOptions::default());
    assert_eq!(kept_all, all, "a generous budget keeps every point");
    // A too small correlation budget keeps fewer snapshots' matrices, but the last one always.
    let (data, _) =
        run_data(&runs[0], &ReplayOptions { max_points: 1 << 20, max_corr_values: 1, ..ReplayOptions::default() });
    let snaps = data["snaps"].as_array().unwrap();
    let with_corr = snaps.iter().filter(|s| !s["corr"].is_null()).count();
    assert!(with_corr < snaps.len() && !snaps.last().unwrap()["corr"].is_null(), "{with_corr} of {}", snaps.len());
    std::fs::remove_dir_all(&dir).unwrap();
}

fn eval(tab: &Tab, js: &str) -> serde_json::Value {
    tab.evaluate(js, false).unwrap_or_else(|e| panic!("{js}: {e}")).value.unwrap_or(serde_json::Value::Null)
}

fn shot(tab: &Tab) -> resvg::tiny_skia::Pixmap {
    let png = tab.capture_screenshot(CaptureScreenshotFormatOption::Png, None, None, true).unwrap();
    resvg::tiny_skia::Pixmap::decode_png(&png).unwrap()
}

fn non_white(p: &resvg::tiny_skia::Pixmap) -> usize {
    p.pixels().iter().filter(|c| c.red() < 240 || c.green() < 240 || c.blue() < 240).count()
}

fn differing(a: &resvg::tiny_skia::Pixmap, b: &resvg::tiny_skia::Pixmap) -> usize {
    a.pixels().iter().zip(b.pixels()).filter(|(x, y)| x != y).count()
}

#[test]
fn the_replay_plays_in_a_real_browser() {
    if !Path::new(CHROMIUM).exists() {
        eprintln!("skipped: {CHROMIUM} is absent (CI installs Debian's chromium)");
        return;
    }
    let (dir, runs) = two_runs("replay-browser");
    let page = dir.join("replay.html");
    std::fs::write(&page, replay_html(&runs, &ReplayOptions::default())).unwrap();
    let args: Vec<&OsStr> = [
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--hide-scrollbars",
    ]
    .iter()
    .map(OsStr::new)
    .collect();
    let browser = Browser::new(LaunchOptions {
        path: Some(PathBuf::from(CHROMIUM)),
        headless: true,
        sandbox: false,
        enable_gpu: false,
        window_size: Some((1400, 1400)),
        args,
        idle_browser_timeout: Duration::from_secs(120),
        ..LaunchOptions::default()
    })
    .expect("chromium starts");
    let tab = browser.new_tab().unwrap();
    let problems: Arc<Mutex<Vec<String>>> = Arc::default();
    let sink = problems.clone();
    tab.add_event_listener(Arc::new(move |event: &headless_chrome::protocol::cdp::types::Event| {
        let text = format!("{event:?}");
        let bad = text.starts_with("RuntimeExceptionThrown")
            || text.starts_with("RuntimeConsoleAPICalled")
            || (text.starts_with("LogEntryAdded") && text.contains("Error"));
        if bad {
            sink.lock().unwrap().push(text.chars().take(600).collect());
        }
    }))
    .unwrap();
    tab.enable_runtime().unwrap();
    tab.enable_log().unwrap();
    let url = format!("file://{}#step=12", std::fs::canonicalize(&page).unwrap().display());
    tab.navigate_to(&url).unwrap().wait_until_navigated().unwrap();
    let start = Instant::now();
    while eval(&tab, "window.smartrob && window.smartrob.ready === true") != serde_json::Value::Bool(true) {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the page did not become ready: {:?}",
            problems.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    assert_eq!(eval(&tab, "window.smartrob.steps"), fixture::STEPS, "steps");
    assert_eq!(eval(&tab, "window.smartrob.step"), 12, "the #step=12 fragment opens step 12");
    assert_eq!(eval(&tab, "window.smartrob.runs.length"), 2);
    assert_eq!(eval(&tab, "document.querySelectorAll('canvas.map').length"), 2, "one map per run");

    let mut shots = Vec::new();
    for n in [5, 30, 45] {
        assert_eq!(eval(&tab, &format!("window.smartrob.seek({n})")), n);
        assert_eq!(eval(&tab, "window.smartrob.step"), n, "the step read back after seek({n})");
        assert!(eval(&tab, "location.hash").as_str().unwrap().ends_with(&format!("step={n}")), "the fragment follows");
        let s = shot(&tab);
        let ink = non_white(&s);
        assert!(ink > s.pixels().len() / 50, "step {n}: the screenshot is blank ({ink} non-white pixels)");
        shots.push(s);
    }
    for (k, pair) in shots.windows(2).enumerate() {
        let d = differing(&pair[0], &pair[1]);
        assert!(d > 1000, "screenshots {k} and {} differ in only {d} pixels", k + 1);
    }
    // Seeking past the end clamps.
    assert_eq!(eval(&tab, "window.smartrob.seek(100000)"), fixture::STEPS - 1);
    eval(&tab, "window.smartrob.seek(45)");
    let before = shot(&tab);
    // Toggle a layer from its checkbox, as a user would.
    assert_eq!(eval(&tab, "window.smartrob.layers.points"), true);
    tab.find_element("#layer-points").unwrap().click().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(eval(&tab, "window.smartrob.layers.points"), false, "the checkbox turns the scan points off");
    let after = shot(&tab);
    let d = differing(&before, &after);
    assert!(d > 200, "hiding the scan points changed only {d} pixels");
    // The simplified run's snapshot has zero cross-correlation blocks; the full one has none zero.
    let notes =
        eval(&tab, "JSON.stringify(Array.from(document.querySelectorAll('.corrbox div')).map(d => d.textContent))");
    let notes: Vec<String> = serde_json::from_str(notes.as_str().unwrap()).unwrap();
    assert!(notes[0].contains(" 0% of the off-block entries are zero"), "full: {}", notes[0]);
    assert!(notes[1].contains("100% of the off-block entries are zero"), "simplified: {}", notes[1]);
    // The heat maps: drawn, with a legend; off the blocks blank for the simplified filter only.
    eval(&tab, "window.smartrob.seek(45)");
    let ink = |sel: &str, k: usize| -> u64 {
        let js = format!(
            "(() => {{ const c = document.querySelectorAll('{sel}')[{k}]; const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i] < 240 || d[i + 1] < 240 || d[i + 2] < 240) n++; return n; }})()"
        );
        eval(&tab, &js).as_u64().unwrap()
    };
    for k in 0..2 {
        let (map, legend) = (ink("canvas.corr", k), ink("canvas.corrlegend", k));
        assert!(map > 10_000, "run {k}: the heat map is blank ({map} non-white pixels)");
        assert!(legend > 2_000, "run {k}: the heat map legend is blank ({legend} non-white pixels)");
    }
    // Row 5 (line 1, α) against column 0 (x), the cell's centre: 600 px over n rows.
    let cross = |k: usize| -> Vec<u64> {
        let js = format!(
            "(() => {{ const P = document.querySelectorAll('canvas.corr')[{k}]; const n = window.smartrob.corrRows({k}); const c = P.width / n; return JSON.stringify(Array.from(P.getContext('2d').getImageData(Math.floor(0.5 * c), Math.floor(5.5 * c), 1, 1).data)); }})()"
        );
        serde_json::from_str(eval(&tab, &js).as_str().unwrap()).unwrap()
    };
    assert_ne!(cross(0)[..3], [255, 255, 255], "full: the pose–line cell is coloured");
    assert_eq!(cross(1)[..3], [255, 255, 255], "simplified: the pose–line cell is blank");
    let sum = |k: usize| {
        eval(&tab, &format!("(() => {{ const c = document.querySelectorAll('canvas.corr')[{k}]; const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let s = 0; for (let i = 0; i < d.length; i += 7) s += d[i] * (i % 13 + 1); return s; }})()"))
    };
    let plain = sum(0);
    eval(&tab, "window.smartrob.hover(0, 2)");
    assert_ne!(sum(0), plain, "hovering wall 2 marks its rows in the heat map");
    eval(&tab, "window.smartrob.hover(0, null)");
    assert_eq!(sum(0), plain, "leaving the wall unmarks them");
    // The explorer's goal (the fixture heads for [-1, -0.5] from step 20) is a layer.
    assert_eq!(eval(&tab, "window.smartrob.layers.goal"), true);
    let with_goal = shot(&tab);
    eval(&tab, "window.smartrob.setLayer('goal', false)");
    let d = differing(&with_goal, &shot(&tab));
    assert!(d > 100, "hiding the explorer's goal changed only {d} pixels");
    eval(&tab, "window.smartrob.setLayer('goal', true)");
    // Drawing speed (printed, not asserted: speed targets live in benches).
    let ms = eval(&tab, "(() => { const t = performance.now(); for (let i = 0; i < 50; i++) window.smartrob.seek(i); return (performance.now() - t) / 50; })()");
    eprintln!("one frame of two panels: {ms} ms");
    // A particle filter's record: its cloud is a layer of dots.
    let particle = fixture::write(&dir.join("particle"), "particle", true);
    let page = dir.join("particle.html");
    std::fs::write(&page, replay_html(&[RunSteps::read(&particle).unwrap()], &ReplayOptions::default())).unwrap();
    let url = format!("file://{}#step=30", std::fs::canonicalize(&page).unwrap().display());
    tab.navigate_to(&url).unwrap().wait_until_navigated().unwrap();
    let start = Instant::now();
    while eval(&tab, "window.smartrob && window.smartrob.ready === true") != serde_json::Value::Bool(true) {
        assert!(start.elapsed() < Duration::from_secs(30), "the particle page did not become ready");
        std::thread::sleep(Duration::from_millis(100));
    }
    assert_eq!(eval(&tab, "window.smartrob.step"), 30);
    eval(&tab, "window.smartrob.setLayer('points', false)");
    let with_particles = shot(&tab);
    eval(&tab, "window.smartrob.setLayer('particles', false)");
    let d = differing(&with_particles, &shot(&tab));
    assert!(d > 200, "hiding the particles changed only {d} pixels");
    let problems = problems.lock().unwrap();
    assert!(problems.is_empty(), "console errors or exceptions: {problems:#?}");
    drop(tab);
    drop(browser);
    std::fs::remove_dir_all(&dir).unwrap();
}
