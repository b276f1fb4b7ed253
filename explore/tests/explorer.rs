//! The explorer on small worlds: a single box room, two rooms joined by a door, and an island
//! that the robot can only map by leaving the wall it follows.

use smartrob_explore::{run_exploration, EndReason, RunConfig, RunResult, TimeLimit};
use smartrob_sim::World;
use smartrob_slam::filter::FilterKind;

fn run(toml: &str, name: &str) -> RunResult {
    let world = World::from_toml_str(toml, name).expect("test world is valid");
    let mut config = RunConfig::new(11, FilterKind::Full);
    config.max_time = TimeLimit::Seconds(900.0);
    run_exploration(&world, &config, &mut |_, _| {}).unwrap()
}

fn metrics(run: &RunResult) -> &smartrob_explore::evaluation::metrics::MapMetrics {
    &run.verdict.as_ref().expect("a simulated run has a verdict").map
}

fn describe(run: &RunResult) -> String {
    let mut s = format!(
        "ended {}, precision {:.3}, recall {:.3}, ghosts {}, {} paths planned, blacklist {:?}\n",
        run.ended,
        metrics(run).precision,
        metrics(run).recall,
        metrics(run).ghost_segments,
        run.explorer.paths_planned,
        run.explorer.blacklisted
    );
    for e in &metrics(run).edges {
        s.push_str(&format!("  edge {} {:?} covered {:.0}%\n", e.edge, e.endpoints, 100.0 * e.covered));
    }
    s
}

#[test]
fn single_box_room_closes_its_one_chain() {
    let r = run(
        r#"
[robot]
x = 2.5
y = 2.0
heading_deg = 30.0
[[walls]]
points = [[0.0, 0.0], [5.0, 0.0], [5.0, 4.0], [0.0, 4.0]]
closed = true
"#,
        "box_room",
    );
    assert_eq!(r.ended, EndReason::AllChainsClosed, "{}", describe(&r));
    assert!(metrics(&r).recall > 0.95, "{}", describe(&r));
    assert_eq!(r.chains.iter().filter(|c| c.closed).count(), 1, "{}", describe(&r));
}

/// A sealed room 20 m away, beyond the scanners' range: it lowers recall, but observed recall
/// leaves it out, since no beam ever returned from it.
#[test]
fn observed_recall_leaves_out_what_no_beam_reached() {
    let r = run(
        r#"
[robot]
x = 2.5
y = 2.0
heading_deg = 30.0
[[walls]]
points = [[0.0, 0.0], [5.0, 0.0], [5.0, 4.0], [0.0, 4.0]]
closed = true
[[walls]]
points = [[25.0, 0.0], [30.0, 0.0], [30.0, 4.0], [25.0, 4.0]]
closed = true
"#,
        "sealed_room",
    );
    let m = metrics(&r);
    assert!(m.recall < 0.6, "the sealed room is never mapped: {}", describe(&r));
    let observed = m.recall_observed.expect("a simulated run knows what the beams hit");
    assert!(observed > 0.95, "observed recall {observed}: {}", describe(&r));
}

#[test]
fn door_leads_into_the_second_room() {
    // Two 5 m × 4 m rooms; the dividing wall at x = 5 has a 1.6 m door from y = 1.2 to 2.8.
    let r = run(
        r#"
[robot]
x = 2.0
y = 2.0
heading_deg = 0.0
[[walls]]
points = [[5.0, 1.2], [5.0, 0.0], [0.0, 0.0], [0.0, 4.0], [5.0, 4.0], [5.0, 2.8]]
[[walls]]
points = [[5.0, 2.8], [5.0, 4.0], [10.0, 4.0], [10.0, 0.0], [5.0, 0.0], [5.0, 1.2]]
"#,
        "door",
    );
    let far_wall = metrics(&r).edges.iter().find(|e| e.endpoints[0][0] == 10.0 && e.endpoints[1][0] == 10.0).unwrap();
    assert!(far_wall.covered > 0.9, "the far wall of the second room must be mapped:\n{}", describe(&r));
    assert!(metrics(&r).recall > 0.9, "{}", describe(&r));
    assert!(metrics(&r).precision > 0.95, "{}", describe(&r));
}

#[test]
fn island_is_mapped_all_around() {
    // A long room with a box in the middle, far from every wall: the wall follower never touches
    // it, so its chain is closed only by travelling to it.
    let r = run(
        r#"
[robot]
x = 1.5
y = 1.5
heading_deg = 0.0
[[walls]]
points = [[0.0, 0.0], [12.0, 0.0], [12.0, 7.0], [0.0, 7.0]]
closed = true
[[boxes]]
center = [6.0, 3.5]
size = [1.6, 1.2]
"#,
        "island",
    );
    let island: Vec<_> = metrics(&r).edges.iter().filter(|e| e.length < 2.0).collect();
    assert_eq!(island.len(), 4);
    for e in &island {
        assert!(e.covered > 0.9, "island side {:?} covered {:.0}%:\n{}", e.endpoints, 100.0 * e.covered, describe(&r));
    }
    assert_eq!(r.ended, EndReason::AllChainsClosed, "{}", describe(&r));
    assert!(
        r.chains.iter().filter(|c| c.closed).count() >= 2,
        "room and island are two closed chains:\n{}",
        describe(&r)
    );
}
