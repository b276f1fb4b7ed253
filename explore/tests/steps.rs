//! The per-step record (`steps.jsonl.gz`, issue 8): recording does not change a run (same bits
//! with and without it), and replaying the recorded map changes from an empty map gives the final
//! `map.json` lines (at the record's rounding), for an exploration and for SLAM over its log.
//! Every snapshot carries the state's correlation matrix (the simplified filter's with zero
//! robot–line and line–line blocks), the (α, r) covariances keep 4 significant digits, and the
//! explorer's goal is recorded while it travels to an open end.

use smartrob_explore::output::steps::{
    read_steps, replay_changes, round3, round4, round_sig4, Snapshot, StateRow, StepRecord, StepsKind,
};
use smartrob_explore::output::MapFile;
use smartrob_explore::pipeline::logrun::{run_log, LogRunConfig};
use smartrob_explore::{run_exploration, RunConfig, RunRecord, TimeLimit};
use smartrob_sim::World;
use smartrob_slam::filter::FilterKind;
use std::path::PathBuf;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("smartrob-steps-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn world() -> World {
    World::from_file(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds/lab_simple.toml")).unwrap()
}

/// Every line of `map.json` equals the replayed one at the record's rounding.
fn assert_replay_gives_the_map(run: &RunRecord, steps: &std::path::Path) {
    let (_, records) = read_steps(steps).unwrap();
    assert_eq!(records.len(), run.updates.len(), "one record per update");
    assert!(records.windows(2).all(|w| w[1].step == w[0].step + 1), "steps numbered in order");
    assert!(records.last().unwrap().snapshot.is_some(), "the last step carries a snapshot");
    let replayed = replay_changes(&records);
    let map =
        MapFile::new(run.filter, run.map_to_world(), run.final_pose.0, &run.final_pose.1, &run.lines, &run.chains);
    assert_eq!(replayed.keys().copied().collect::<Vec<_>>(), map.lines.iter().map(|l| l.id).collect::<Vec<_>>());
    for line in &map.lines {
        let r = &replayed[&line.id];
        let c = line.covariance;
        assert_eq!((r.alpha, r.r), (round4(line.alpha), round4(line.r)), "line {}", line.id);
        assert_eq!(r.cov, [round_sig4(c[0][0]), round_sig4(c[0][1]), round_sig4(c[1][1])], "line {}", line.id);
        let s = line.segment;
        assert_eq!(
            r.segment,
            [[round3(s[0][0]), round3(s[0][1])], [round3(s[1][0]), round3(s[1][1])]],
            "line {}",
            line.id
        );
    }
    let last = records.last().unwrap().snapshot.as_ref().unwrap();
    assert_eq!(last.lines.len(), map.lines.len());
    // The record's last chains (and its last snapshot's) are map.json's: the same lines in the
    // same order, closed alike (for explore runs, the explorer's thin-wall-aware chains).
    let key = |id: u32, lines: &[u32], closed: bool| (id, lines.to_vec(), closed);
    let in_map: Vec<_> = map.chains.iter().map(|c| key(c.id, &c.lines, c.closed)).collect();
    let recorded = records.iter().rev().find_map(|s| s.chains.as_ref()).expect("step 0 has chains");
    assert_eq!(recorded.iter().map(|c| key(c.id, &c.lines, c.closed)).collect::<Vec<_>>(), in_map, "last chains");
    assert_eq!(last.chains.iter().map(|c| key(c.id, &c.lines, c.closed)).collect::<Vec<_>>(), in_map, "snapshot");
    for s in &records {
        if let Some(snapshot) = &s.snapshot {
            check_correlation(s, snapshot);
        }
    }
}

/// A snapshot's correlation matrix labels its rows by the snapshot's lines, has 100 % on the
/// diagonal (every variance is positive) and entries within ±100 %.
fn check_correlation(step: &StepRecord, snapshot: &Snapshot) {
    let corr =
        snapshot.corr.as_ref().unwrap_or_else(|| panic!("step {}: a snapshot without a correlation matrix", step.step));
    let mut want = vec![StateRow::Pose("x".into()), StateRow::Pose("y".into()), StateRow::Pose("phi".into())];
    for l in &snapshot.lines {
        want.extend([StateRow::Line(l.id), StateRow::Line(l.id)]);
    }
    assert_eq!(corr.ids, want, "step {}: rows", step.step);
    let n = corr.size();
    assert_eq!(corr.lower.len(), n * (n + 1) / 2, "step {}: the lower triangle", step.step);
    // Step 0 has no odometry yet: its pose variances may be zero.
    let from = if step.step == 0 { 3 } else { 0 };
    for i in from..n {
        assert_eq!(corr.get(i, i), Some(100), "step {}: diagonal entry {i}", step.step);
    }
    assert!(corr.lower.iter().all(|v| (-100..=100).contains(v)), "step {}: within ±100 %", step.step);
}

/// The share of entries off the pose block and the lines' own 2×2 blocks that are not zero.
fn cross_share(snapshot: &Snapshot) -> f64 {
    let corr = snapshot.corr.as_ref().unwrap();
    let block = |k: usize| if k < 3 { 0 } else { 1 + (k - 3) / 2 };
    let (mut nonzero, mut all) = (0usize, 0usize);
    for i in 0..corr.size() {
        for j in 0..i {
            if block(i) != block(j) {
                all += 1;
                nonzero += usize::from(corr.get(i, j) != Some(0));
            }
        }
    }
    nonzero as f64 / all.max(1) as f64
}

#[test]
fn recording_steps_changes_nothing_and_replays_to_the_final_map() {
    let dir = temp_dir("explore");
    let world = world();
    let mut config = RunConfig::new(4, FilterKind::Full);
    config.max_time = TimeLimit::Seconds(90.0);
    let plain = run_exploration(&world, &config, &mut |_, _| {}).unwrap();
    config.steps = Some(dir.join("steps.jsonl.gz"));
    config.record = Some(dir.join("run.clf"));
    let recorded = run_exploration(&world, &config, &mut |_, _| {}).unwrap();
    let bits = |r: &RunRecord| {
        r.trajectory
            .iter()
            .map(|(t, p)| (t.to_bits(), p.x.to_bits(), p.y.to_bits(), p.phi.to_bits()))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&plain), bits(&recorded), "the trajectory changed with --steps");
    assert_eq!(plain.map_file(), recorded.map_file(), "the map changed with --steps");

    let steps = dir.join("steps.jsonl.gz");
    let (header, records) = read_steps(&steps).unwrap();
    assert_eq!(header.kind, StepsKind::Explore);
    assert_eq!(header.seed, Some(4));
    assert!(header.truth_segments.as_ref().is_some_and(|t| !t.is_empty()));
    assert!(records.iter().all(|s| s.truth.is_some() && s.explorer.is_some()));
    assert!(records.iter().any(|s| s.nees.is_some()) && records.iter().any(|s| s.nis.is_some()));
    let first = &records[0];
    assert!(first.chains.is_some() && first.snapshot.is_some(), "step 0 has chains and a snapshot");
    assert!(first.points_robot.iter().all(|p| p.2 < first.segments.len() as i32));
    assert_eq!(first.associations.len(), first.segments.len());
    assert_replay_gives_the_map(&recorded, &steps);
    // The full filter correlates the pose with the walls it has seen.
    let last = records.last().unwrap().snapshot.as_ref().unwrap();
    assert!(
        cross_share(last) > 0.2,
        "full filter: only {:.0} % of the cross entries non-zero",
        100.0 * cross_share(last)
    );
    // The (α, r) variances (~1e-6) keep 4 significant digits instead of rounding to 0.
    let variances: Vec<f64> = last.lines.iter().flat_map(|l| [l.cov[0], l.cov[2]]).collect();
    assert!(variances.iter().all(|v| *v > 0.0 && round_sig4(*v) == *v), "line variances: {variances:?}");
    assert!(variances.iter().any(|v| *v < 5e-5), "some variances are below what 4 decimals keep: {variances:?}");
    // The explorer's goal: while travelling to an open end, and only then.
    for s in &records {
        let e = s.explorer.as_ref().unwrap();
        let travelling = e.mode == "go_to_open_end";
        if !travelling && (e.mode == "find_wall" || e.mode == "follow_wall") {
            assert!(e.goal.is_none(), "step {}: {} with a goal {:?}", s.step, e.mode, e.goal);
        }
        if travelling {
            assert!(e.goal.is_some(), "step {}: travelling without a goal", s.step);
        }
    }

    // SLAM over the recorded log: same map, and its own record replays to it.
    let log_steps = dir.join("log-steps.jsonl.gz");
    let log_config = LogRunConfig { steps: Some(log_steps.clone()), ..LogRunConfig::default() };
    let log_run = run_log(&dir.join("run.clf"), &log_config, &mut |_| {}).unwrap();
    assert_eq!(log_run.map_file().lines, recorded.map_file().lines);
    let (header, _) = read_steps(&log_steps).unwrap();
    assert_eq!((header.kind, header.seed, header.map_to_world), (StepsKind::Slam, None, None));
    assert_replay_gives_the_map(&log_run, &log_steps);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_simplified_filter_records_zero_cross_correlations() {
    let dir = temp_dir("simplified");
    let mut config = RunConfig::new(4, FilterKind::Simplified);
    config.max_time = TimeLimit::Seconds(30.0);
    config.steps = Some(dir.join("steps.jsonl.gz"));
    let run = run_exploration(&world(), &config, &mut |_, _| {}).unwrap();
    let (_, records) = read_steps(&dir.join("steps.jsonl.gz")).unwrap();
    assert_eq!(records.len(), run.updates.len());
    let snapshots: Vec<(&StepRecord, &Snapshot)> =
        records.iter().filter_map(|s| Some((s, s.snapshot.as_ref()?))).collect();
    assert!(snapshots.len() >= 2, "{} snapshots", snapshots.len());
    for (s, snapshot) in snapshots {
        check_correlation(s, snapshot);
        assert_eq!(cross_share(snapshot), 0.0, "step {}: the simplified filter keeps no cross-covariance", s.step);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
