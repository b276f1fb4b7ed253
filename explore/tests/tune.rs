//! The search of the real-log defaults (`smartrob tune`, issue 12 "Defaults chosen honestly") on
//! a short prefix of the tuning logs: it writes tune.json and tune.md, never chooses a
//! configuration worse than the start, keeps the validation log out of the objective, and
//! names what is wrong with bad settings. The runs on data skip, with a message, where
//! `../shared/data` is absent.

use smartrob_explore::pipeline::tune::{
    benchmark_log, select_parameters, tune, TuneError, TuneEvent, TuneSettings, TUNE_JSON, TUNE_MD,
};
use std::path::{Path, PathBuf};

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("smartrob-tune-tests-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn search_on_a_prefix_writes_its_files_and_never_ends_worse_than_the_start() {
    let data = data();
    if !data.join("intel").is_dir() || !data.join("aces").is_dir() || !data.join("fr079").is_dir() {
        eprintln!("skipping the tuning search test: {} is absent", data.display());
        return;
    }
    let tuning = vec![benchmark_log(&data, "intel").unwrap(), benchmark_log(&data, "aces").unwrap()];
    let validation = vec![benchmark_log(&data, "fr079").unwrap()];
    let mut settings = TuneSettings::new(tuning, validation);
    settings.parameters =
        select_parameters(&["update_distance".into(), "gating_probability".into(), "new_line_min_length".into()])
            .unwrap();
    settings.max_scans = Some(300);
    settings.rounds = 1;
    let mut trials = 0;
    let mut validated = 0;
    let outcome = tune(&settings, &mut |event| match event {
        TuneEvent::Trial(t) if !t.incumbent => trials += 1,
        TuneEvent::Validation(_) => validated += 1,
        _ => {}
    })
    .expect("the search runs");
    eprint!("{}", outcome.markdown());
    // Every grid value but the incumbent's was run once: 6 − 1 + 4 − 1 + 4 − 1.
    assert_eq!(trials, 11, "values tried");
    assert_eq!(validated, 1, "fr079 is validated once");
    assert!((outcome.start.objective - 1.0).abs() < 1e-12, "the start scores 1: {}", outcome.start.objective);
    assert!(
        outcome.best.objective <= outcome.start.objective,
        "chosen objective {} above the start's {}",
        outcome.best.objective,
        outcome.start.objective
    );
    let best_tried = outcome.trials.iter().map(|t| t.score.objective).fold(f64::INFINITY, f64::min);
    assert!(outcome.best.objective <= best_tried + settings.min_gain + 1e-12, "the best value found is kept");
    assert!(outcome.start.errors.iter().all(|e| e.is_finite() && *e > 0.0), "errors {:?}", outcome.start.errors);
    // The validation log never enters the objective: its runs come after the search.
    assert_eq!(outcome.start.errors.len(), 2, "two tuning logs in the objective");

    let dir = temp_dir("prefix");
    let files = outcome.write(&dir).expect("write the results");
    assert_eq!(files, vec![dir.join(TUNE_JSON), dir.join(TUNE_MD)]);
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join(TUNE_JSON)).unwrap()).unwrap();
    assert_eq!(json["format"], "smartrob-tune");
    assert_eq!(json["tuning_logs"], serde_json::json!(["intel", "aces"]));
    assert_eq!(json["trials"].as_array().map(Vec::len), Some(14), "11 values and 3 incumbents");
    assert_eq!(json["validation"][0]["log"], "fr079");
    let chosen = json["best"]["objective"].as_f64().unwrap();
    assert!(chosen <= json["start"]["objective"].as_f64().unwrap());
    let md = std::fs::read_to_string(dir.join(TUNE_MD)).unwrap();
    for needle in ["update_distance", "gating_probability", "new_line_min_length", "Validation", "fr079"] {
        assert!(md.contains(needle), "tune.md lacks {needle}:\n{md}");
    }

    // Deterministic: the same settings give the same search.
    let again = tune(&settings, &mut |_| {}).unwrap();
    assert_eq!(again.trials, outcome.trials, "the same search, trial for trial");
}

#[test]
fn bad_settings_name_what_is_wrong() {
    let err = benchmark_log(&data(), "killian").unwrap_err();
    assert!(matches!(err, TuneError::UnknownLog { .. }), "{err:?}");
    assert_eq!(err.to_string(), "unknown log 'killian' (valid: intel, aces, fr079)");
    let empty = temp_dir("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let err = benchmark_log(&empty, "intel").unwrap_err().to_string();
    assert!(err.contains("log file of log 'intel' not found") && err.contains("intel.clf.gz"), "{err}");
    let err = select_parameters(&["gate".into()]).unwrap_err().to_string();
    assert!(err.starts_with("unknown parameter 'gate'") && err.contains("update_distance"), "{err}");
    let err = tune(&TuneSettings::new(Vec::new(), Vec::new()), &mut |_| {}).unwrap_err().to_string();
    assert_eq!(err, "no tuning log");
    let data = data();
    if data.join("intel").is_dir() {
        let intel = benchmark_log(&data, "intel").unwrap();
        let err = tune(&TuneSettings::new(vec![intel.clone()], vec![intel]), &mut |_| {}).unwrap_err().to_string();
        assert!(err.contains("both a tuning and a validation log"), "{err}");
    }
}
