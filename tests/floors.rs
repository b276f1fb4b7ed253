//! The floors of issue 4 on every bundled world: the full EKF closes every chain with an accurate
//! map. Failure messages list each wall with its coverage and line error against the tolerance.

use crate::cli::WORLDS;
use crate::exploration::{explore, verdict, SEEDS};
use smartrob_explore::{EndReason, RunResult};
use smartrob_sim::generate::WorldKind;
use smartrob_slam::filter::FilterKind;

/// Every true edge with its coverage and line error, and every ghost, for failure messages.
fn wall_report(run: &RunResult) -> String {
    let mut s = String::new();
    for e in &verdict(run).map.edges {
        s.push_str(&format!("  {e} (recall floor 95%)\n"));
    }
    for l in verdict(run).map.lines.iter().filter(|l| l.ghost) {
        s.push_str(&format!("  ghost: line {} {:.2} m, {:.0}% correct\n", l.id, l.length, 100.0 * l.correct));
    }
    s
}

/// One line of the run's figures against the floors of issue 4 (all chains closed, precision
/// ≥ 0.97, recall ≥ 0.95, no ghost, ATE ≤ 0.05 m), and whether it meets them all.
fn against_floors(label: &str, run: &RunResult) -> (String, bool) {
    let m = &verdict(run).map;
    let ate = verdict(run).ate_rmse.unwrap_or(f64::INFINITY);
    let line = format!(
        "{label}: ended {}, precision {:.3} (≥ 0.97), recall {:.3} (≥ 0.95), ghosts {} (0), ATE RMSE {ate:.3} m (≤ 0.05 m)",
        run.ended, m.precision, m.recall, m.ghost_segments
    );
    let met = run.ended == EndReason::AllChainsClosed
        && m.precision >= 0.97
        && m.recall >= 0.95
        && m.ghost_segments == 0
        && ate <= 0.05;
    (line, met)
}

#[test]
fn full_ekf_explores_and_closes_every_bundled_world() {
    let mut failures = Vec::new();
    for name in WORLDS {
        for seed in SEEDS {
            let run = explore(name, seed, FilterKind::Full);
            let (line, met) = against_floors(&format!("{name} seed {seed}"), &run);
            println!("{line}");
            if !met {
                failures.push(format!("{line}\n{}", wall_report(&run)));
            }
        }
    }
    assert!(failures.is_empty(), "runs below the floors:\n{}", failures.join("\n"));
}

/// big_hall's start sees only islands 6–8 m away: driving off at once, the map's heading came out
/// 0.37° off at seed 3 and 0.35° at seed 5 (ATE 0.082 and 0.053 m at a662360), and the chattering
/// turn command of the wall follower (the nearest single reading's bearing) made the wheels slip
/// by 1% along the walls. Now the robot stands still until the map fixes its heading
/// (`ExplorerConfig::still_time`) and steers by the readings near the nearest one
/// (`ExplorerConfig::nearest_band`).
#[test]
fn big_hall_fixes_its_heading_before_it_drives_off_and_meets_the_floors() {
    let mut failures = Vec::new();
    for seed in [3, 5] {
        let run = explore("big_hall", seed, FilterKind::Full);
        let (line, met) = against_floors(&format!("big_hall seed {seed}"), &run);
        println!("{line}");
        if !met {
            failures.push(format!("{line}\n{}", wall_report(&run)));
        }
    }
    assert!(failures.is_empty(), "runs below the floors:\n{}", failures.join("\n"));
}

/// The paper's figure 6 on the teaching world (`worlds/teaching/open_hall.toml`), at the seed that
/// `smartrob compare` runs by default: the full EKF meets every floor; the simplified EKF, whose
/// pose grows overconfident in the open hall, fails to match walls it has mapped and leaves
/// ghost walls beside them. Should a change to the filters, the map maintenance or the explorer
/// remove those ghosts, the world no longer shows the finding: pick another as its header says.
#[test]
fn the_teaching_hall_shows_the_simplified_ekfs_ghost_walls_and_none_with_the_full_ekf() {
    let full = explore("teaching/open_hall", 1, FilterKind::Full);
    let (line, met) = against_floors("open_hall seed 1, full EKF", &full);
    println!("{line}");
    assert!(met, "{line}\n{}", wall_report(&full));
    let simplified = explore("teaching/open_hall", 1, FilterKind::Simplified);
    let (line, _) = against_floors("open_hall seed 1, simplified EKF", &simplified);
    println!("{line}");
    let m = &verdict(&simplified).map;
    assert!(m.ghost_segments >= 10 && m.precision < 0.9, "no ghost walls: {line}");
}

#[test]
fn narrow_door_closes_both_jambs_of_its_thick_wall() {
    // Seeds 1 and 3 once ended `no_reachable_open_ends` with every wall mapped: each face of the
    // 0.15 m wall meets its twin at the door (a jamb too short to extract) and at the outer wall,
    // and only the nearer of the two pairs was joined, leaving the door's jamb ends open.
    for seed in [1, 3] {
        let run = explore("narrow_door", seed, FilterKind::Full);
        let m = &verdict(&run).map;
        assert_eq!(
            run.ended,
            EndReason::AllChainsClosed,
            "narrow_door seed {seed}: ended {} (precision {:.3}, recall {:.3})\n{}",
            run.ended,
            m.precision,
            m.recall,
            wall_report(&run)
        );
        assert!(
            m.precision >= 0.97 && m.recall >= 0.95 && m.ghost_segments == 0,
            "narrow_door seed {seed}\n{}",
            wall_report(&run)
        );
    }
}

#[test]
fn thin_offices_passes_its_thin_wall_doors_and_maps_no_segment_across_them() {
    // Seed 12 once ended `stuck` in a 1.0 m door (a thin wall's tip against the front corner,
    // the back-off driving into it); seed 8 mapped the corridor wall as one segment across its
    // three doors (precision 0.966); seed 1, with that fixed, ended `no_reachable_open_ends`
    // with the office side of a door's tips unseen.
    for seed in [1, 8, 12] {
        let run = explore("thin_offices", seed, FilterKind::Full);
        let m = &verdict(&run).map;
        let ate = verdict(&run).ate_rmse.unwrap_or(f64::INFINITY);
        let line = format!(
            "thin_offices seed {seed}: ended {}, precision {:.3}, recall {:.3}, ghosts {}, ATE {ate:.3} m",
            run.ended, m.precision, m.recall, m.ghost_segments
        );
        assert!(
            run.ended == EndReason::AllChainsClosed
                && m.precision >= 0.97
                && m.recall >= 0.95
                && m.ghost_segments == 0
                && ate <= 0.05,
            "{line}\n{}",
            wall_report(&run)
        );
    }
}

#[test]
fn generated_floors_close_their_wall_pieces_blunt_corners_and_thin_wall_tips() {
    // Generated `mixed` floors (`smartrob generate --kind mixed --seed N`), run seed 1. Seed 1
    // once ended `no_reachable_open_ends` at an island's 17° vertex (too blunt for a corner at
    // the old 20°), seed 5 at two pieces of thick wall between doors (their two faces joined at
    // both jambs, yet not counted closed), seed 3 `stuck` with a thin wall's tip, seen end-on
    // and so invisible to the scanners, against the body's front.
    assert_generated_floors(WorldKind::Mixed, &[1, 3, 5]);
}

#[test]
fn open_ends_left_at_the_end_get_a_last_look_a_dead_end_corridor_and_a_box_face_beside_a_wall() {
    // Generated mixed floors, run seed 1, that ended `no_reachable_open_ends` with walls unmapped.
    // 59: a 1.65 m corridor between two thick walls, seen into from its open end only; its two
    // face ends were first taken for thin tips (the walls' other faces not yet mapped past them)
    // and the planner reached the point beyond each from the rooms behind the walls (recall
    // 0.971). 43: a rotated 0.7 × 0.6 m box 1.0–1.3 m from the outer wall, the face towards the
    // wall never seen: the goals of its two corners lay at the ends of the gap, whence the face
    // is seen edge-on. Before a run ends, each end set aside after following its contour now
    // gets one travel to the goal the map gives it then, within the tip goal's radius, or to
    // where a chain's missing face between its two ends would be seen from (`gap_goal`).
    assert_generated_floors(WorldKind::Mixed, &[43, 59]);
}

#[test]
fn pillars_in_the_middle_of_a_hall_are_looked_at_and_mapped() {
    // Generated halls, run seed 1, that closed every chain with a grid of 0.35 m (3) and 0.30 m
    // (88) square pillars 3.5 m or more from the walls never mapped (recall 0.841 and 0.895):
    // from afar a face gives three readings, too few for a segment, and a box of faces shorter
    // than `min_contour_segment` is no contour. Before the run ends, what the scans hit but no
    // line explains is now looked at from nearby, a box from three sides
    // (`Explorer::look_at_unexplained`).
    assert_generated_floors(WorldKind::Hall, &[3, 88]);
}

#[test]
fn a_blunt_vertex_fitted_past_and_a_stub_on_a_face_leave_nothing_open() {
    // Generated mixed floors, run seed 1, that ended `no_reachable_open_ends` with every wall
    // mapped. 754: an island's 11.5° vertex, both faces fitted on past it, one by 0.34 m: more
    // than the 0.3 m an end may fall short of a corner, less than the 0.50 m overshoot allowed
    // at that angle, which the corner test now applies to an end past the vertex. 743: a 6 cm
    // piece 19° off a box's face seen 1,801 times, its end open; a segment that short has no
    // direction to compare, and is now a weak duplicate of the face it lies along.
    assert_generated_floors(WorldKind::Mixed, &[743, 754]);
}

/// Generated floors of `kind` and these seeds (`smartrob generate --kind KIND --seed N`), run
/// seed 1, full EKF, each against the floors.
fn assert_generated_floors(kind: WorldKind, world_seeds: &[u64]) {
    use smartrob_explore::{run_exploration, RunConfig};
    use smartrob_sim::generate::{generate_world, GenerateConfig};
    let mut failures = Vec::new();
    for &world_seed in world_seeds {
        let (_, world) = generate_world(&GenerateConfig::new(kind, world_seed)).unwrap();
        let run = run_exploration(&world, &RunConfig::new(1, FilterKind::Full), &mut |_, _| {}).unwrap();
        let (line, met) = against_floors(&format!("generated {kind:?} {world_seed}"), &run);
        println!("{line}");
        if !met {
            failures.push(format!("{line}\n{}", wall_report(&run)));
        }
    }
    assert!(failures.is_empty(), "generated floors below the floors:\n{}", failures.join("\n"));
}
