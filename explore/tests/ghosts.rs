//! Ghost walls of the full EKF on generated worlds: a segment fitted across the blunt vertex of
//! two short polygon faces, seen from where the scan does not resolve the vertex, was matched
//! for tens of scans beside the two faces' own lines and stayed, 6° from both (most of the
//! ghost-only runs on mixed 1–800 at a3c6d4b). The vertex-bridge rule
//! (`MergeConfig::vertex_bridge_max_turn`, on in simulated runs) removes it once both faces are
//! map lines. The default sensor (`lms200`), full EKF, run seed 1.

use smartrob_explore::{run_exploration, EndReason, RunConfig, RunResult};
use smartrob_sim::generate::{generate_world, GenerateConfig, WorldKind};
use smartrob_slam::filter::FilterKind;

fn run_with(world_seed: u64, config: RunConfig) -> RunResult {
    let (_, world) = generate_world(&GenerateConfig::new(WorldKind::Mixed, world_seed)).expect("the generator works");
    run_exploration(&world, &config, &mut |_, _| {}).expect("the run works")
}

/// mixed 38: an island's faces of 0.47 m and 0.42 m turning by 12.5°; the bridge across them
/// was matched 64 times.
#[test]
fn a_segment_across_an_islands_blunt_vertex_is_removed_mixed_38() {
    let mut without = RunConfig::new(1, FilterKind::Full);
    without.slam.merge.vertex_bridge_max_turn = 0.0;
    let before = run_with(38, without);
    let before = &before.verdict.as_ref().expect("a simulated run has a verdict").map;
    assert!(before.ghost_segments >= 1, "no ghost without the rule: the test no longer tests this");

    let r = run_with(38, RunConfig::new(1, FilterKind::Full));
    let verdict = r.verdict.as_ref().expect("a simulated run has a verdict");
    let map = &verdict.map;
    let what = format!(
        "ended {}, precision {:.3}, recall {:.3}, ghosts {}, ATE {:?}",
        r.ended, map.precision, map.recall, map.ghost_segments, verdict.ate_rmse
    );
    assert_eq!(r.ended, EndReason::AllChainsClosed, "{what}");
    assert_eq!(map.ghost_segments, 0, "{what}");
    assert!(map.precision >= 0.97 && map.recall >= 0.95, "{what}");
    assert!(verdict.ate_rmse.is_some_and(|e| e <= 0.05), "{what}");
}
