//! Faces whose wall goes on where the robot has not been: two generated floors in which a 0.15 m
//! wall's face ended open at the mouth of a dead-end corridor beside it. The goal beyond such an
//! end lay on the wall's line and was reached on the wall's far side, and one pass round the
//! contour with the wall on the left left it open by the way it came; both runs ended
//! `no_reachable_open_ends` (recall 0.99). Now the goal lies on the seen side and an end left
//! open gets a second pass with the wall on the other side. The default sensor (`lms200`), full
//! EKF, seed 1. And ends that no scan has come near (the corner of a hall beyond the scanner's
//! range), and a robot wedged on the spot that used to end the run.
//!
//! Each situation was found without the extractor's incidence model, the default until it
//! became the compensation's under `lms200`, and is run as found (`incidence_model:
//! Some(false)`): with the model the robot takes other paths, and in mixed 250 never gets wedged.

use smartrob_explore::{run_exploration, EndReason, RunConfig, RunResult};
use smartrob_sim::generate::{generate_world, GenerateConfig, WorldKind};
use smartrob_slam::filter::FilterKind;

fn run(world_seed: u64) -> RunResult {
    run_with(world_seed, RunConfig { incidence_model: Some(false), ..RunConfig::new(1, FilterKind::Full) })
}

fn run_with(world_seed: u64, config: RunConfig) -> RunResult {
    let (_, world) = generate_world(&GenerateConfig::new(WorldKind::Mixed, world_seed)).expect("the generator works");
    run_exploration(&world, &config, &mut |_, _| {}).expect("the run works")
}

fn check(world_seed: u64) {
    check_run(world_seed, &run(world_seed));
}

fn check_run(world_seed: u64, r: &RunResult) {
    let map = &r.verdict.as_ref().expect("a simulated run has a verdict").map;
    let what = format!(
        "mixed {world_seed}: ended {}, recall {:.3}, set aside {:?}",
        r.ended, map.recall, r.explorer.blacklisted
    );
    assert_eq!(r.ended, EndReason::AllChainsClosed, "{what}");
    assert!(map.recall >= 0.95 && map.precision >= 0.97, "{what}");
}

#[test]
fn a_face_open_beside_a_dead_end_corridor_is_closed_mixed_10() {
    check(10);
}

#[test]
fn a_face_open_beside_a_dead_end_corridor_is_closed_mixed_31() {
    check(31);
}

/// A 0.4 m jamb stub beside the start and a 0.3 m one at a 0.9 m door, each with its far face
/// unmapped (too short to extract from where the robot passed): the first was set aside when the
/// first contour came round (it lay near where that contour was joined) before it was ever a
/// goal; the second was approached on its seen side, the next jamb's far face across the door
/// taken for its own wall's other face. Both ended `no_reachable_open_ends` (recall 0.996) at
/// cce359a. Found on held-out seed 254.
#[test]
fn a_jamb_stubs_unmapped_far_face_is_looked_at_from_its_side_mixed_254() {
    check(254);
}

/// A thick wall's face that stops 0.36 m short of the wall it meets at a concave corner, at the
/// end of a slot the robot had not been into: the goal 0.6 m beyond the end lay past that wall,
/// on its far side, was reached there and the end set aside (`no_reachable_open_ends`, recall
/// 0.998, at a8e576c). Now the goal stops short of a mapped wall across the way.
#[test]
fn a_face_short_of_a_wall_across_the_way_is_looked_at_from_its_side_mixed_40() {
    check(40);
}

/// A 24 × 16 m floor whose hall corner lies farther from every pose the robot had reached than
/// the scanner's range: both walls' ends there were open, the goals beyond them in cells no scan
/// had swept, and the planner, which wanted a goal cell seen free, set both aside
/// (`no_reachable_open_ends`, recall 0.95, at 142da42). Now a goal never swept is planned to
/// when no seen one is reachable. Found on mixed 1–200.
#[test]
fn a_hall_corner_beyond_the_scanners_range_is_reached_mixed_52() {
    check(52);
}

/// A wall follower wedged on the spot (no 0.25 m of progress in 40 s, at 270–310 s) ended the run
/// `stuck` with recall 0.45 at 142da42. Now it backs away, sets aside the open end it was after
/// and goes to another; the floor is explored and every chain closes. Found on mixed 201–400.
/// Run as found, with the extractor's split at 5 cm (simulated runs split at 2.5 cm since; then
/// the robot takes other paths and never gets wedged), without the nearest point's band
/// (`ExplorerConfig::nearest_band`), the start's still time (`ExplorerConfig::still_time`) and
/// the range offsets' first-frame estimate (`RunConfig::range_bootstrap`).
#[test]
fn a_robot_wedged_on_the_spot_gets_out_and_closes_every_chain_mixed_250() {
    let mut config =
        RunConfig { incidence_model: Some(false), range_bootstrap: false, ..RunConfig::new(1, FilterKind::Full) };
    config.extraction.split_distance = 0.05;
    config.explorer.nearest_band = 0.0;
    config.explorer.still_time = 0.0;
    let r = run_with(250, config);
    assert!(r.explorer.stuck_recoveries >= 1, "the robot was never stuck: the test no longer tests this");
    check_run(250, &r);
}

/// A travel to the tips of a thin wall's 1.3 m door, inside a room the robot had left, was
/// stopped each time at the same 0.9 m door into that room (the body does not clear its jamb
/// off-centre) and the robot followed the wall from there round the wrong contour: both tips were
/// set aside and the run ended `no_reachable_open_ends` (recall 0.958, at 0745eb5, the default
/// sensor with the extractor's incidence model). Now the travel backs away and plans again with
/// a wider clearance, through the room's 1.55 m door. Found on mixed 201–400. Run as found,
/// without the map's end trim (`DropConfig::end_trim`; with it the robot takes another way and
/// no travel is stopped there), without the corner's overshoot limit
/// (`ChainConfig::max_corner_overshoot`, `corner_overshoot_offset`), without the vertex-bridge rule
/// (`MergeConfig::vertex_bridge_max_turn`), without the nearest point's band
/// (`ExplorerConfig::nearest_band`), the start's still time (`ExplorerConfig::still_time`) and
/// the range offsets' first-frame estimate (`RunConfig::range_bootstrap`), and with the
/// extractor's split at 5 cm (now 2.5 cm in simulated runs).
#[test]
fn a_travel_stopped_at_a_door_the_body_does_not_clear_takes_a_wider_way_in_mixed_258() {
    // Without the trim but with the overshoot limit a face that runs 0.35 m on into a door is
    // no longer joined to the jamb's end face; only the trim would bring it back.
    let mut config = RunConfig { range_bootstrap: false, ..RunConfig::new(1, FilterKind::Full) };
    config.slam.drop.end_trim = 0.0;
    config.slam.chain.max_corner_overshoot = f64::INFINITY;
    config.slam.chain.corner_overshoot_offset = 0.0;
    config.slam.merge.vertex_bridge_max_turn = 0.0;
    config.extraction.split_distance = 0.05;
    config.explorer.nearest_band = 0.0;
    config.explorer.still_time = 0.0;
    let r = run_with(258, config);
    assert!(r.explorer.travel_replans >= 1, "no travel was planned again: the test no longer tests this");
    check_run(258, &r);
}

/// A 0.25 m thick wall's face, seen edge-on from afar, was mapped 0.22 m past the wall's end
/// into the door beside it (readings spaced as widely as the door), so the door looked too
/// narrow to pass and the faces beyond it stayed unseen: `no_reachable_open_ends`, recall 0.940
/// at 970dca0. Now the beams that later pass through the door at a fair angle trim the segment
/// back (`DropConfig::end_trim`, on in simulated runs). Found on mixed 201–400; default config.
#[test]
fn a_face_mapped_past_its_wall_into_a_door_is_trimmed_back_in_mixed_283() {
    let r = run_with(283, RunConfig::new(1, FilterKind::Full));
    check_run(283, &r);
}

/// A room's wall met the floor's outer wall 0.3–0.6 m short of a door in it, and the two were
/// joined as a corner (an extracted corner link allows 0.6 m), so the door's jamb never became
/// an open end: `all_chains_closed` with the hall behind the door unexplored (recall 0.620 at
/// 64d9b68; mixed 312 likewise, 0.574). Now an end that runs on past the corner by more than
/// `ChainConfig::max_corner_overshoot` makes a T-junction and stays open. Found on mixed
/// 601–800; default config.
#[test]
fn a_wall_running_on_past_a_corner_to_a_door_leaves_the_door_open_mixed_722() {
    let r = run_with(722, RunConfig::new(1, FilterKind::Full));
    check_run(722, &r);
}
