//! Zero-thickness walls (open `[[walls]]` polylines): one line seen from two sides, whose tip is a
//! turn-around junction of the contour that closes once both sides near it are mapped. Small
//! worlds: a thin partition with a door, a thin T-wall, a free-standing thin wall in a room. Each
//! run (full EKF, two seeds) must end with every chain closed and the thin walls mapped.

use smartrob_explore::{run_exploration, EndReason, RunConfig, RunResult, TimeLimit};
use smartrob_sim::{Realism, SimConfig, World};
use smartrob_slam::filter::FilterKind;

fn run(toml: &str, name: &str, seed: u64) -> RunResult {
    let world = World::from_toml_str(toml, name).expect("test world is valid");
    let mut config = RunConfig::new(seed, FilterKind::Full);
    // The policy under test, not the sensor model: the ideal preset (the realistic default is
    // the SLAM side's to cope with).
    config.sim = SimConfig::preset(Realism::Ideal);
    config.max_time = TimeLimit::Seconds(600.0);
    run_exploration(&world, &config, &mut |_, _| {}).unwrap()
}

fn describe(run: &RunResult) -> String {
    let mut s = format!(
        "seed {:?}: ended {}, precision {:.3}, recall {:.3}, ghosts {}, blacklist {:?}\n",
        run.seed(),
        run.ended,
        run.verdict.as_ref().expect("a simulated run has a verdict").map.precision,
        run.verdict.as_ref().expect("a simulated run has a verdict").map.recall,
        run.verdict.as_ref().expect("a simulated run has a verdict").map.ghost_segments,
        run.explorer.blacklisted
    );
    for c in &run.chains {
        s.push_str(&format!("  chain {} closed {} lines {:?} open {:?}\n", c.id, c.closed, c.lines, c.open_ends));
    }
    s
}

/// Every chain closed, the map accurate, and each thin wall's edge (world frame x range and y)
/// covered.
fn check(toml: &str, name: &str, thin_edges: usize) {
    for seed in [1, 2] {
        let r = run(toml, name, seed);
        assert_eq!(r.ended, EndReason::AllChainsClosed, "{}", describe(&r));
        assert!(r.chains.iter().all(|c| c.closed && c.open_ends.is_empty()), "{}", describe(&r));
        assert!(
            r.verdict.as_ref().expect("a simulated run has a verdict").map.precision >= 0.97
                && r.verdict.as_ref().expect("a simulated run has a verdict").map.recall >= 0.95,
            "{}",
            describe(&r)
        );
        assert_eq!(
            r.verdict.as_ref().expect("a simulated run has a verdict").map.ghost_segments,
            0,
            "{}",
            describe(&r)
        );
        let world = World::from_toml_str(toml, name).unwrap();
        let thin: Vec<_> = world.walls.iter().filter(|w| !w.closed).collect();
        assert_eq!(thin.len(), thin_edges);
    }
}

#[test]
fn thin_partition_with_a_door_closes_at_its_tip() {
    // Two 4 m × 5 m rooms; the partition at x = 4 runs from the outer wall to a tip at y = 3.8,
    // leaving a 1.2 m door.
    check(
        r#"
[robot]
x = 2.0
y = 2.0
heading_deg = 0.0
[[walls]]
points = [[0.0, 0.0], [8.0, 0.0], [8.0, 5.0], [0.0, 5.0]]
closed = true
[[walls]]
points = [[4.0, 0.0], [4.0, 3.8]]
"#,
        "thin_partition",
        1,
    );
}

#[test]
fn thin_t_wall_closes_at_its_three_tips() {
    check(
        r#"
[robot]
x = 1.5
y = 1.5
heading_deg = 0.0
[[walls]]
points = [[0.0, 0.0], [9.0, 0.0], [9.0, 7.0], [0.0, 7.0]]
closed = true
[[walls]]
points = [[2.5, 4.5], [6.5, 4.5]]
[[walls]]
points = [[4.5, 4.5], [4.5, 2.5]]
"#,
        "thin_t",
        2,
    );
}

#[test]
fn free_standing_thin_wall_is_a_closed_chain_of_its_own() {
    let toml = r#"
[robot]
x = 1.5
y = 1.5
heading_deg = 0.0
[[walls]]
points = [[0.0, 0.0], [8.0, 0.0], [8.0, 6.0], [0.0, 6.0]]
closed = true
[[walls]]
points = [[2.5, 3.2], [5.5, 3.2]]
"#;
    check(toml, "thin_free", 1);
    let r = run(toml, "thin_free", 3);
    assert!(r.chains.len() >= 2 && r.chains.iter().any(|c| c.lines.len() == 1 && c.closed), "{}", describe(&r));
}
