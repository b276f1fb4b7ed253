//! Chains and open ends on synthetic line worlds, for both filters: a rectangular room seen from
//! several poses closes into one chain, a box in the room becomes its own chain that closes once
//! seen from all sides, and a room with a door leaves two open ends at the door.

mod line_world;

use line_world::{observe, odometry, path, Scanner, World};
use nalgebra::Point2;
use rand::rngs::StdRng;
use rand::SeedableRng;
use smartrob_slam::filter::{FilterKind, Slam, SlamConfig};
use smartrob_slam::sensor::OdometryNoiseModel;
use smartrob_slam::Pose2;

/// Drives through `waypoints` (world frame, the first is the start and so the map origin),
/// updating at every step.
fn drive(slam: &mut Slam, world: &World, waypoints: &[Pose2], rng: &mut StdRng) {
    let truth = path(waypoints, 0.25, 0.2);
    let model = OdometryNoiseModel::default();
    let scanner = Scanner::default();
    for w in truth.windows(2) {
        let odo = odometry(w[0].between(w[1]), &model, rng);
        slam.predict(&odo);
        let seen = observe(world, w[1], &scanner, rng);
        slam.update(&seen.extraction);
    }
}

/// One line per map line and chain, for assertion messages.
fn describe(slam: &Slam) -> String {
    let mut out = String::new();
    for l in slam.lines() {
        out += &format!(
            "  {} α {:+.3} r {:.3} [{:.2},{:.2}]-[{:.2},{:.2}] n {}\n",
            l.id,
            l.line.alpha,
            l.line.r,
            l.segment[0].x,
            l.segment[0].y,
            l.segment[1].x,
            l.segment[1].y,
            l.observations
        );
    }
    for c in slam.chains() {
        out += &format!("  chain {} closed {} lines {:?} open {}\n", c.id, c.closed, c.lines, c.open_ends.len());
    }
    out
}

fn slam_for(filter: FilterKind) -> Slam {
    Slam::new(SlamConfig { filter, ..SlamConfig::default() })
}

#[test]
fn rectangular_room_closes_into_one_chain() {
    let world = World::default().rectangle((0.0, 0.0), (6.0, 4.0));
    for filter in [FilterKind::Full, FilterKind::Simplified] {
        let mut rng = StdRng::seed_from_u64(11);
        let mut slam = slam_for(filter);
        let poses = [
            Pose2::new(1.0, 1.0, 0.0),
            Pose2::new(3.0, 2.0, 0.8),
            Pose2::new(5.0, 3.0, 2.0),
            Pose2::new(2.0, 3.0, -2.5),
        ];
        drive(&mut slam, &world, &poses, &mut rng);
        let chains = slam.chains();
        assert_eq!(slam.lines().len(), 4, "{filter}: lines {:#?}", slam.lines());
        assert_eq!(chains.len(), 1, "{filter}: chains {chains:#?}");
        assert!(chains[0].closed, "{filter}: {chains:#?}");
        assert_eq!(chains[0].lines.len(), 4);
    }
}

#[test]
fn box_in_room_is_its_own_chain_closed_once_seen_from_all_sides() {
    let world = World::default().rectangle((0.0, 0.0), (8.0, 6.0)).rectangle((3.5, 2.5), (4.7, 3.3));
    for filter in [FilterKind::Full, FilterKind::Simplified] {
        let mut rng = StdRng::seed_from_u64(5);
        let mut slam = slam_for(filter);
        // First only the south-west of the box.
        let first = [Pose2::new(1.5, 1.2, 0.0), Pose2::new(2.5, 1.0, 0.3)];
        drive(&mut slam, &world, &first, &mut rng);
        // Box faces are the short lines (< 1.5 m); the room walls are longer.
        let is_box = |slam: &Slam, id| slam.line(id).is_some_and(|l| l.length() < 1.5);
        let chains = slam.chains();
        let box_chains: Vec<_> = chains.iter().filter(|c| c.lines.iter().any(|id| is_box(&slam, *id))).collect();
        assert!(!box_chains.is_empty(), "{filter}: box unseen:\n{}", describe(&slam));
        assert!(
            box_chains.iter().all(|c| !c.closed && c.lines.iter().all(|id| is_box(&slam, *id))),
            "{filter}: box seen from one side only:\n{}",
            describe(&slam)
        );
        // Then all around it.
        let around = [
            Pose2::new(2.5, 1.0, 0.3),
            Pose2::new(6.0, 1.2, 1.2),
            Pose2::new(6.3, 4.8, 2.5),
            Pose2::new(2.0, 4.8, -2.5),
            Pose2::new(1.6, 1.5, -1.0),
        ];
        drive(&mut slam, &world, &around, &mut rng);
        let chains = slam.chains();
        assert_eq!(slam.lines().len(), 8, "{filter}:\n{}", describe(&slam));
        assert_eq!(chains.len(), 2, "{filter}:\n{}", describe(&slam));
        assert!(chains.iter().all(|c| c.closed && c.lines.len() == 4), "{filter}: {chains:#?}");
        let box_chain =
            chains.iter().find(|c| c.lines.iter().all(|id| is_box(&slam, *id))).expect("one chain is the box");
        assert_eq!(box_chain.lines.len(), 4);
    }
}

#[test]
fn room_with_a_door_leaves_two_open_ends_at_the_door() {
    // Door from x = 3 to x = 4 in the south wall.
    let world =
        World::default().polyline(&[(3.0, 0.0), (0.0, 0.0), (0.0, 4.0), (6.0, 4.0), (6.0, 0.0), (4.0, 0.0)], false);
    let start = Pose2::new(1.0, 2.0, 0.0);
    for filter in [FilterKind::Full, FilterKind::Simplified] {
        let mut rng = StdRng::seed_from_u64(3);
        let mut slam = slam_for(filter);
        let poses = [start, Pose2::new(3.5, 1.5, -0.5), Pose2::new(5.0, 2.5, 1.5), Pose2::new(2.0, 3.0, 3.0)];
        drive(&mut slam, &world, &poses, &mut rng);
        let chains = slam.chains();
        assert_eq!(chains.len(), 1, "{filter}:\n{}", describe(&slam));
        let chain = &chains[0];
        assert!(!chain.closed);
        assert_eq!(chain.lines.len(), 5, "{filter}:\n{}", describe(&slam));
        assert_eq!(chain.open_ends.len(), 2, "{filter}: {chain:#?}");
        let map_from_world = start.inverse();
        let door = [Point2::new(3.0, 0.0), Point2::new(4.0, 0.0)].map(|p| map_from_world.transform_point(p));
        let door_middle = Point2::from((door[0].coords + door[1].coords) / 2.0);
        for end in &chain.open_ends {
            let nearest = door.iter().map(|d| (end.point - d).norm()).fold(f64::INFINITY, f64::min);
            assert!(nearest < 0.25, "{filter}: open end {end:?} is {nearest:.3} m from the door posts");
            // Outward points into the doorway.
            let to_middle = (door_middle - end.point).normalize();
            assert!(end.outward.dot(&to_middle) > 0.95, "{filter}: {end:?}");
            assert!((end.outward.norm() - 1.0).abs() < 1e-9);
        }
    }
}
