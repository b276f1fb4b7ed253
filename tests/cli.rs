//! The command line as a user meets it: exit codes, error messages, and the files each command
//! writes.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn smartrob() -> Command {
    Command::cargo_bin("smartrob").expect("the smartrob binary is built for integration tests")
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("smartrob-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

pub const WORLDS: [&str; 5] = ["lab_simple", "lab_complex", "corridor_loop", "two_rooms", "angled"];

pub fn world_path(name: &str) -> PathBuf {
    repo().join("worlds").join(format!("{name}.toml"))
}

#[test]
fn check_accepts_every_bundled_world() {
    for name in WORLDS {
        let out = smartrob().arg("check").arg(world_path(name)).output().unwrap();
        assert!(out.status.success(), "{name}: {}", stderr_of(&out));
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains(name), "{name}: summary does not name the world:\n{text}");
    }
}

#[test]
fn check_rejects_a_bad_world_with_exit_2_and_the_place() {
    let dir = temp_dir("badworld");
    let path = dir.join("bad.toml");
    std::fs::write(&path, "[robot]\nx = 1.0\ny = 1.0\nheading_deg = 0.0\ncolour = \"red\"\n").unwrap();
    let out = smartrob().arg("check").arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "stderr: {}", stderr_of(&out));
    let err = stderr_of(&out);
    assert!(err.contains("bad.toml") && err.contains("colour"), "error must name the file and the key: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn unknown_flag_and_missing_file_exit_2() {
    let out = smartrob().args(["explore", "--no-such-flag"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = smartrob()
        .arg("explore")
        .arg(world_path("lab_simple"))
        .args(["--wheel-noise", "nan", "--quiet"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr_of(&out).contains("--wheel-noise"), "{}", stderr_of(&out));
    let out = smartrob().args(["batch", "worlds", "--seeds", "5..1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr_of(&out).contains("--seeds"), "{}", stderr_of(&out));
    let out = smartrob().args(["check", "/no/such/world.toml"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr_of(&out).contains("/no/such/world.toml"), "{}", stderr_of(&out));
}

#[test]
fn scan_writes_a_figure() {
    let dir = temp_dir("scan");
    let svg = dir.join("scan.svg");
    let out = smartrob().arg("scan").arg(world_path("lab_simple")).arg("--out").arg(&svg).output().unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") || text.contains("<svg"), "not an SVG");
    assert!(String::from_utf8_lossy(&out.stdout).contains("scan.svg"));
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn explore_writes_every_output_and_eval_recomputes_the_verdict() {
    let dir = temp_dir("explore");
    let run = dir.join("run");
    let record = dir.join("run.clf");
    let out = smartrob()
        .arg("explore")
        .arg(world_path("lab_simple"))
        .args(["--seed", "3", "--quiet", "--out"])
        .arg(&run)
        .arg("--record")
        .arg(&record)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.code() == Some(0) || out.status.code() == Some(1), "{}", stderr_of(&out));
    assert!(stdout.contains("outputs written to"), "{stdout}");
    for f in ["map.json", "trajectory.tum", "ground_truth.tum", "odometry.tum", "summary.json", "map.svg"] {
        assert!(run.join(f).is_file(), "{f} missing");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&run)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    let summary = read_json(&run.join("summary.json"));
    let map = read_json(&run.join("map.json"));
    assert_eq!(map["format"], "smartrob-map");
    assert_eq!(map["version"], 1);
    assert_eq!(map["filter"], "full");

    let out = smartrob().arg("eval").arg(world_path("lab_simple")).arg(&run).output().unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    let json_end = text.find("\nedge").unwrap_or(text.len());
    let eval: serde_json::Value = serde_json::from_str(&text[..json_end]).unwrap();
    for key in ["precision", "recall", "ghost_segments", "ate_rmse"] {
        let a = eval[key].as_f64().unwrap();
        let b = summary["metrics"][key].as_f64().unwrap();
        assert!((a - b).abs() < 1e-9, "{key}: eval {a} vs run {b}");
    }

    // Replaying the recorded stream reproduces the online map bit for bit.
    let replay = dir.join("replay");
    let out = smartrob().arg("slam").arg(&record).args(["--quiet", "--out"]).arg(&replay).output().unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let replayed = read_json(&replay.join("map.json"));
    assert_eq!(replayed["lines"], map["lines"], "the replayed map differs from the online one");
    assert_eq!(replayed["robot"], map["robot"]);
    assert_eq!(
        std::fs::read_to_string(replay.join("trajectory.tum")).unwrap(),
        std::fs::read_to_string(run.join("trajectory.tum")).unwrap()
    );
}

#[test]
fn slam_reports_a_corrupt_log_line() {
    let dir = temp_dir("corrupt");
    let log = dir.join("bad.clf");
    std::fs::write(&log, "# a log\nODOM 0 0 0 0 0 0 1.0 host 1.0\nFLASER 3 1.0 1.0 1.0 0 0 0 0 0 0 2.0 host 2.0\nFLASER 3 1.0 x 1.0 0 0 0 0 0 0 3.0 host 3.0\n").unwrap();
    let out = smartrob().arg("slam").arg(&log).args(["--quiet", "--out"]).arg(dir.join("out")).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr_of(&out));
    let err = stderr_of(&out);
    assert!(err.contains("bad.clf") && err.contains('4'), "error must name the file and line 4: {err}");
    assert!(!err.contains("panicked"), "{err}");
}
