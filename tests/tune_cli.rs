//! `smartrob tune` as a user meets it (issue 12): bad input exits 2 with one clear message. The
//! search itself is tested in `explore/tests/tune.rs`.

use assert_cmd::Command;

fn tune_with(args: &[&str]) -> std::process::Output {
    Command::cargo_bin("smartrob").expect("the smartrob binary is built").arg("tune").args(args).output().unwrap()
}

#[test]
fn tune_rejects_an_unknown_log_and_a_missing_file_with_exit_2() {
    let out = tune_with(&["--logs", "intel,killian", "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown log 'killian' (valid: intel, aces, fr079)"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    let empty = std::env::temp_dir().join(format!("smartrob-tune-cli-{}", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    let out = tune_with(&["--data", empty.to_str().unwrap(), "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("log file of log 'intel' not found") && err.contains("intel.clf.gz"), "{err}");

    let out = tune_with(&["--params", "update_distance,nope", "--data", empty.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown parameter 'nope'") && err.contains("update_distance"), "{err}");

    let out = tune_with(&["--objective", "best", "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("'best'") && err.contains("worst") && err.contains("mean") && err.contains("all"), "{err}");

    let out = tune_with(&["--min-gain=-1", "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--min-gain must be a finite number ≥ 0"), "{err}");
}
