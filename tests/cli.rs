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
fn max_time_takes_auto_or_a_positive_number_and_names_itself_otherwise() {
    for bad in ["-5", "0", "nan", "inf", "soon"] {
        for command in ["explore", "compare"] {
            let out = smartrob()
                .arg(command)
                .arg(world_path("lab_simple"))
                .args(["--max-time", bad, "--quiet"])
                .output()
                .unwrap();
            assert_eq!(out.status.code(), Some(2), "{command} --max-time {bad}");
            let err = stderr_of(&out);
            assert!(err.contains("--max-time") && err.contains("auto"), "{command} --max-time {bad}: {err}");
        }
    }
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
    // The same run against another world: an error naming both, not a score.
    let out = smartrob().arg("eval").arg(world_path("two_rooms")).arg(&run).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr_of(&out));
    let err = stderr_of(&out);
    assert!(err.contains("lab_simple") && err.contains("two_rooms.toml"), "{err}");
    assert!(out.stdout.is_empty(), "no verdict printed");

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

/// A log without a laser scan (empty, not a laser log, or every scan line malformed and
/// skipped) is an error naming the file, not an empty map.
#[test]
fn slam_refuses_a_log_without_a_laser_scan() {
    let dir = temp_dir("noscans");
    let cases = [
        ("empty.clf", "", &[][..], ""),
        ("odometry.clf", "# odometry only\nODOM 0 0 0 0 0 0 1.0 host 1.0\nSOMETHING else\n", &[][..], ""),
        (
            "broken.clf",
            "FLASER 3 1.0 x 1.0 0 0 0 0 0 0 3.0 host 3.0\n",
            &["--skip-malformed"][..],
            "1 malformed line skipped",
        ),
    ];
    for (name, text, flags, note) in cases {
        let log = dir.join(name);
        std::fs::write(&log, text).unwrap();
        let out_dir = dir.join(format!("out-{name}"));
        let out =
            smartrob().arg("slam").arg(&log).args(flags).args(["--quiet", "--out"]).arg(&out_dir).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{name}: {}", stderr_of(&out));
        let err = stderr_of(&out);
        assert!(err.contains(name) && err.contains("no laser scan") && err.contains(note), "{name}: {err}");
        assert!(!out_dir.join("map.json").exists(), "{name}: no map is written");
    }
}

/// The table without its timing column (× real time) and the rows without `wall_time`.
fn without_timings(table: &str, rows: &str) -> (Vec<String>, Vec<serde_json::Value>) {
    let table = table
        .lines()
        .map(|l| {
            let cells: Vec<&str> = l.split('|').collect();
            // Per-run lines end with the × real time cell: drop it (12 columns → 14 pieces).
            if cells.len() == 14 {
                cells[..12].join("|")
            } else {
                l.to_string()
            }
        })
        .collect();
    let rows = rows
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("wall_time");
            v
        })
        .collect();
    (table, rows)
}

#[test]
fn sharded_batch_merges_into_the_unsharded_table() {
    let dir = temp_dir("shards");
    let batch = |extra: &[&str], out: &Path| {
        let out = smartrob()
            .arg("batch")
            .arg(world_path("lab_simple"))
            .arg(world_path("two_rooms"))
            .args(["--seeds", "1..2", "--filter", "full", "--max-time", "20", "--quiet", "--out"])
            .arg(out)
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr_of(&out));
        assert!(stderr_of(&out).contains("runs/s"), "runs per second reported: {}", stderr_of(&out));
    };
    batch(&[], &dir.join("all.md"));
    batch(&["--shard", "1/3"], &dir.join("s1.md"));
    batch(&["--shard", "2/3"], &dir.join("s2.md"));
    batch(&["--shard", "3/3"], &dir.join("s3.md"));
    let out = smartrob()
        .arg("batch-merge")
        .args([dir.join("s3.jsonl"), dir.join("s1.jsonl"), dir.join("s2.jsonl")])
        .arg("--out")
        .arg(dir.join("merged.md"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).unwrap();
    let all = without_timings(&read("all.md"), &read("all.jsonl"));
    assert_eq!(all.1.len(), 4, "2 worlds × 2 seeds × 1 filter");
    assert_eq!(without_timings(&read("merged.md"), &read("merged.jsonl")), all);
    let shard_rows: usize = ["s1.jsonl", "s2.jsonl", "s3.jsonl"].iter().map(|s| read(s).lines().count()).sum();
    assert_eq!(shard_rows, 4, "the shards are disjoint and cover the batch");

    // The same shard twice is an error naming the job.
    let out = smartrob()
        .arg("batch-merge")
        .args([dir.join("s1.jsonl"), dir.join("s1.jsonl")])
        .arg("--out")
        .arg(dir.join("bad.md"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr_of(&out).contains("more than one shard"), "{}", stderr_of(&out));
    // A corrupt row names the file and line.
    std::fs::write(dir.join("corrupt.jsonl"), format!("{}\n{{not json\n", read("s1.jsonl").lines().next().unwrap()))
        .unwrap();
    let out = smartrob()
        .arg("batch-merge")
        .arg(dir.join("corrupt.jsonl"))
        .arg("--out")
        .arg(dir.join("c.md"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr_of(&out).contains("corrupt.jsonl:2"), "{}", stderr_of(&out));
    let out = smartrob().args(["batch", "worlds", "--shard", "4/3"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr_of(&out).contains("--shard"), "{}", stderr_of(&out));
}

#[test]
fn explore_and_slam_write_steps_on_request() {
    let dir = temp_dir("steps");
    let run = dir.join("run");
    let out = smartrob()
        .arg("explore")
        .arg(world_path("lab_simple"))
        .args(["--max-time", "20", "--quiet", "--steps", "--record"])
        .arg(dir.join("run.clf"))
        .arg("--out")
        .arg(&run)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "a 20 s run times out: {}", stderr_of(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("steps.jsonl.gz") && stdout.contains("of steps inside the per-step 95% NEES bounds"),
        "{stdout}"
    );
    assert!(run.join("steps.jsonl.gz").is_file());
    let slam = dir.join("slam");
    let out = smartrob()
        .arg("slam")
        .arg(dir.join("run.clf"))
        .args(["--quiet", "--steps", "--out"])
        .arg(&slam)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    assert!(slam.join("steps.jsonl.gz").is_file());
    let svg = std::fs::read_to_string(slam.join("map.svg")).unwrap();
    assert!(!svg.contains("true walls"), "a log's figure draws no true walls");
    let summary = read_json(&slam.join("summary.json"));
    assert_eq!(summary["ended"], "end_of_log");
    assert_eq!(summary["kind"], "slam");
    assert!(summary["seed"].is_null(), "the EKF draws nothing: no seed");
    // The particle filter's seed is the run's, recorded in the summary and the record's header.
    let particle = dir.join("particle");
    let out = smartrob()
        .arg("slam")
        .arg(dir.join("run.clf"))
        .args(["--quiet", "--steps", "--filter", "particle", "--particles", "5", "--seed", "7", "--out"])
        .arg(&particle)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    assert_eq!(read_json(&particle.join("summary.json"))["seed"], 7);
}

#[test]
fn an_unwritable_output_names_the_path_and_its_cause_once() {
    let dir = temp_dir("unwritable");
    let file = dir.join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let out = smartrob()
        .arg("explore")
        .arg(world_path("lab_simple"))
        .args(["--max-time", "2", "--quiet", "--out"])
        .arg(file.join("run"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr_of(&out));
    let err = stderr_of(&out);
    assert!(err.contains("a-file/run") && err.contains("caused by"), "{err}");
    let cause = err.lines().find_map(|l| l.trim().strip_prefix("caused by: ")).unwrap().to_string();
    assert_eq!(err.matches(cause.as_str()).count(), 1, "the cause is printed once: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// `batch` on a folder without a world file (a mistyped folder) is an error, not an empty table.
#[test]
fn batch_on_a_folder_without_worlds_says_so() {
    let dir = temp_dir("batch-empty");
    std::fs::write(dir.join("notes.txt"), "no worlds here").unwrap();
    let out = smartrob().arg("batch").arg(&dir).arg("--quiet").output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr_of(&out));
    let err = stderr_of(&out);
    assert!(err.contains("holds no world file") && err.contains("batch-empty"), "{err}");
    assert!(String::from_utf8_lossy(&out.stdout).trim().is_empty(), "no table is printed");
}

/// A map whose image is missing, and a map YAML that is missing: the file and the cause, the
/// cause once, exit code 2, nothing written.
#[test]
fn import_map_names_a_missing_image_or_yaml_and_its_cause_once() {
    let dir = temp_dir("import-missing");
    let yaml = dir.join("map.yaml");
    std::fs::write(&yaml, "image: nothere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    for (input, named) in [(yaml.clone(), "nothere.pgm"), (dir.join("none.yaml"), "none.yaml")] {
        let world = dir.join("world.toml");
        let out = smartrob().arg("import-map").arg(&input).arg("--out").arg(&world).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{}", stderr_of(&out));
        let err = stderr_of(&out);
        assert!(err.contains(named) && err.contains("caused by"), "{err}");
        let cause = err.lines().find_map(|l| l.trim().strip_prefix("caused by: ")).unwrap().to_string();
        assert_eq!(err.matches(cause.as_str()).count(), 1, "the cause is printed once: {err}");
        assert!(!world.exists(), "nothing is written");
    }
}

#[test]
fn compare_writes_both_runs_and_their_replay_and_takes_quiet() {
    let dir = temp_dir("compare");
    let out = smartrob()
        .arg("compare")
        .arg(world_path("lab_simple"))
        .args(["--max-time", "15", "--quiet", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("full EKF") && stdout.contains("simplified EKF"), "{stdout}");
    assert!(stdout.contains(&format!("written to {}", dir.join("replay.html").display())), "{stdout}");
    assert!(!stderr_of(&out).contains("s simulated"), "--quiet shows no progress bar");
    // 15 s of lab_simple leave no ghost: the teacher is pointed to a run that has one.
    assert!(
        stdout.contains("no ghost wall in this run") && stdout.contains("worlds/teaching/open_hall.toml"),
        "{stdout}"
    );
    for filter in ["full", "simplified"] {
        assert!(dir.join(format!("lab_simple-{filter}-1")).join("steps.jsonl.gz").is_file(), "{filter}");
    }
    let html = std::fs::read_to_string(dir.join("replay.html")).unwrap();
    assert!(html.contains("\"format\":\"smartrob-replay\""));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The `map.json` that `cmd` writes with `--out out` and `flag` (where given) appended; its exit
/// code must be one of `ok`.
fn map_json(mut cmd: Command, out: &Path, flag: Option<&str>, ok: &[i32]) -> String {
    cmd.arg("--out").arg(out);
    if let Some(flag) = flag {
        cmd.arg(flag);
    }
    let run = cmd.output().unwrap();
    assert!(run.status.code().is_some_and(|code| ok.contains(&code)), "{}", stderr_of(&run));
    std::fs::read_to_string(out.join("map.json")).unwrap()
}

#[test]
fn explore_takes_the_incidence_model_on_by_default_under_lms200_and_off_changes_the_map() {
    let dir = temp_dir("incidence");
    let map = |flags: &[&str], name: &str| {
        let mut cmd = smartrob();
        cmd.arg("explore").arg(world_path("lab_simple")).args(["--max-time", "15", "--quiet"]).args(flags);
        // 1: the 15 s run ends before its chains close.
        map_json(cmd, &dir.join(name), None, &[0, 1])
    };
    let default = map(&[], "default");
    assert_eq!(default, map(&["--incidence-model", "on"], "on"), "lms200 has the incidence effect: modelled");
    assert_eq!(default, map(&["--incidence-model"], "bare"), "the bare flag is on");
    let off = map(&["--incidence-model", "off"], "off");
    assert_ne!(default, off, "the extractor's incidence model weighs grazing readings less");
    let ideal = map(&["--realism", "ideal"], "ideal");
    assert_eq!(ideal, map(&["--realism", "ideal", "--incidence-model", "off"], "ideal-off"), "ideal: not modelled");
    let bad =
        smartrob().arg("explore").arg(world_path("lab_simple")).args(["--incidence-model", "maybe"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2), "{}", stderr_of(&bad));
    assert!(stderr_of(&bad).contains("expected on or off, got `maybe`"), "{}", stderr_of(&bad));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn slam_takes_the_trim_below_the_point_minimum_and_it_changes_the_map() {
    let log = repo().join("../shared/data/intel/intel.clf.gz");
    if !log.is_file() {
        eprintln!("skipped: {} is absent", log.display());
        return;
    }
    let dir = temp_dir("trim");
    let map = |flag: Option<&str>, name: &str| {
        let mut cmd = smartrob();
        cmd.arg("slam").arg(&log).args(["--max-scans", "2000", "--quiet"]);
        map_json(cmd, &dir.join(name), flag, &[0])
    };
    let plain = map(None, "plain");
    let trimmed = map(Some("--trim-below-min-points"), "trimmed");
    assert_ne!(plain, trimmed, "short pieces lose their corner samples and some of them their segment");
    assert_eq!(plain, map(None, "again"), "without it the run is the default one");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn slam_takes_scan_matching_and_says_how_many_updates_it_predicted() {
    let log = repo().join("../shared/data/intel/intel.clf.gz");
    if !log.is_file() {
        eprintln!("skipped: {} is absent", log.display());
        return;
    }
    let dir = temp_dir("scan-matching");
    let run = |flag: Option<&str>, name: &str| {
        let mut cmd = smartrob();
        cmd.arg("slam").arg(&log).args(["--max-scans", "1000", "--quiet", "--out"]).arg(dir.join(name));
        cmd.args(flag.into_iter().flat_map(str::split_whitespace));
        let out = cmd.output().unwrap();
        assert!(out.status.success(), "{}", stderr_of(&out));
        (
            String::from_utf8_lossy(&out.stdout).into_owned(),
            std::fs::read_to_string(dir.join(name).join("map.json")).unwrap(),
        )
    };
    let (said, plain) = run(None, "plain");
    assert!(!said.contains("scan matching"), "{said}");
    let (said, matched) = run(Some("--scan-matching"), "matched");
    let predicted: usize = said
        .split_once(" predicted by scan matching")
        .and_then(|(before, _)| before.rsplit(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("the count is said: {said}"));
    assert!(predicted > 100, "most updates have a reference scan to match: {said}");
    assert_ne!(plain, matched, "the predictions differ, and so does the map");
    let (_, loose) = run(Some("--scan-matching --scan-match-sigma 2"), "loose");
    assert_ne!(loose, matched, "the residual σ weighs the scan against the odometry");
    for bad in [["--scan-match-sigma", "0"], ["--scan-match-radius", "NaN"]] {
        let out = smartrob().arg("slam").arg(&log).arg("--scan-matching").args(bad).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{}", stderr_of(&out));
        assert!(stderr_of(&out).contains(&format!("{} must be a positive number", bad[0])), "{}", stderr_of(&out));
    }
    let out = smartrob().arg("slam").arg(&log).args(["--scan-match-sigma", "0.2"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "needs --scan-matching: {}", stderr_of(&out));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn explore_and_batch_take_explorer_settings_from_a_file_and_name_a_bad_key() {
    let dir = temp_dir("explorer-config");
    let settings = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let map = |file: Option<&Path>, name: &str| {
        let mut cmd = smartrob();
        cmd.arg("explore").arg(world_path("lab_simple")).args(["--max-time", "15", "--quiet"]);
        if let Some(file) = file {
            cmd.arg("--explorer-config").arg(file);
        }
        // 1: the 15 s run ends before its chains close.
        map_json(cmd, &dir.join(name), None, &[0, 1])
    };
    let default = map(None, "default");
    assert_eq!(default, map(Some(&settings("empty.toml", "")), "empty"), "an empty file keeps every default");
    assert_ne!(default, map(Some(&settings("fast.toml", "speed = 0.55\n")), "fast"), "a faster robot maps otherwise");
    for command in ["explore", "batch"] {
        let bad = settings("bad.toml", "speed = 0.5\nsped = 0.5\n");
        let out = dir.join(format!("bad-{command}"));
        let run = smartrob()
            .arg(command)
            .arg(world_path("lab_simple"))
            .arg("--explorer-config")
            .arg(&bad)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(run.status.code(), Some(2), "{command}: {}", stderr_of(&run));
        let message = stderr_of(&run);
        assert!(message.contains("bad.toml") && message.contains("unknown field `sped`"), "{command}: {message}");
        assert!(!out.exists(), "{command}: nothing written for a bad settings file");
    }
    let negative = smartrob()
        .arg("explore")
        .arg(world_path("lab_simple"))
        .arg("--explorer-config")
        .arg(settings("negative.toml", "follow_distance = -0.7\n"))
        .output()
        .unwrap();
    assert_eq!(negative.status.code(), Some(2), "{}", stderr_of(&negative));
    assert!(
        stderr_of(&negative).contains("`follow_distance` = -0.7: must not be negative"),
        "{}",
        stderr_of(&negative)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
