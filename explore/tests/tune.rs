//! The search of the real-log defaults (`smartrob tune`, issue 12 "Defaults chosen honestly") on
//! a short prefix of the tuning logs: it writes tune.json and tune.md, never chooses a
//! configuration worse than the start, keeps the validation log out of the objective, and
//! names what is wrong with bad settings. The runs on data skip, with a message, where
//! `../shared/data` is absent.

use smartrob_explore::pipeline::tune::{
    benchmark_log, select_parameters, tune, Objective, Smoothing, TuneError, TuneEvent, TuneSettings, TUNE_JSON,
    TUNE_MD,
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
    // Unsmoothed, the worst log's relative error can only go down.
    settings.objective = Objective::Worst;
    settings.smoothing = Smoothing::None;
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
    assert_eq!(json["objective"], "worst");
    assert_eq!(json["smoothing"], "none");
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

/// The robust search (issue 12, "Defaults chosen honestly"): under `worst` the kept score is
/// the largest relative error; with neighbour smoothing every kept value was judged no worse
/// than the value it replaced, and under `all` a change lowers every tuning log's error.
#[test]
fn robust_objectives_keep_only_values_that_help_every_log_or_the_worse_one() {
    let data = data();
    if !data.join("intel").is_dir() || !data.join("aces").is_dir() {
        eprintln!("skipping the robust tuning test: {} is absent", data.display());
        return;
    }
    let tuning = vec![benchmark_log(&data, "intel").unwrap(), benchmark_log(&data, "aces").unwrap()];
    let mut settings = TuneSettings::new(tuning, Vec::new());
    settings.parameters = select_parameters(&["update_distance".into(), "new_line_min_length".into()]).unwrap();
    settings.max_scans = Some(300);
    settings.rounds = 1;
    assert_eq!((settings.objective, settings.smoothing), (Objective::Worst, Smoothing::Neighbours), "defaults");
    let outcome = tune(&settings, &mut |_| {}).expect("the search runs");
    eprint!("{}", outcome.markdown());
    let worst = |r: &[f64]| r.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!((outcome.best.objective - worst(&outcome.best.relative)).abs() < 1e-12, "worst is the largest");
    for name in ["update_distance", "new_line_min_length"] {
        let sweep: Vec<_> = outcome.trials.iter().filter(|t| t.parameter == name).collect();
        let incumbent = sweep.iter().find(|t| t.incumbent).unwrap();
        let kept = sweep.iter().min_by(|a, b| a.judged.total_cmp(&b.judged)).unwrap();
        // The kept value (printed in `kept`) is the lowest judged one, or the incumbent.
        let (_, _, shown, _) = outcome.kept.iter().find(|(_, n, _, _)| *n == name).unwrap();
        if *shown != incumbent.shown {
            assert_eq!(*shown, kept.shown, "{name}: kept the best judged value");
            assert!(kept.judged < incumbent.judged - settings.min_gain, "{name}: judged better than the incumbent");
        }
        // Smoothed: a judged objective is never below the smallest raw one of the sweep and at
        // least one value's differs from its own (a grid of four or more values).
        let raw_min = sweep.iter().map(|t| t.score.objective).fold(f64::INFINITY, f64::min);
        assert!(sweep.iter().all(|t| t.judged >= raw_min - 1e-12), "{name}: smoothing averages");
        assert!(sweep.iter().any(|t| t.judged.to_bits() != t.score.objective.to_bits()), "{name}: smoothed");
    }

    settings.objective = Objective::All;
    settings.smoothing = Smoothing::None;
    let all = tune(&settings, &mut |_| {}).expect("the search runs");
    for (a, s) in all.best.relative.iter().zip(&all.start.relative) {
        assert!(a <= s, "under all no log gets worse: {:?} from {:?}", all.best.relative, all.start.relative);
    }
    if !all.changes().is_empty() {
        assert!(
            all.best.relative.iter().all(|r| *r < 1.0 - settings.min_gain),
            "a change lowers every log: {:?}",
            all.best.relative
        );
    }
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
