//! People walking by (`[[movers]]`): the explorer never drives into one. With scan points of
//! something new close ahead it stops and waits, then goes around it if it does not clear; with
//! something new near ahead it slows down. Three people cross the robot's path in a room: with a
//! person ahead within a metre, the robot's true forward speed stays at most the caution speed and
//! it keeps 15 cm between its front and the person while it moves (a person may still walk into
//! the standing robot); the run ends with every chain closed, and no map line comes from a person:
//! no ghost segment, and every line seen more than once lies on a true wall. A person who stood
//! still while the robot passed (the third one waits 40 s) is seen more often than the drop rule
//! for young lines allows, and goes by the repeated rule once the scans see through the place it
//! left; a person seen by the last scans goes while the robot settles before it ends. Not asserted:
//! lines seen once in the last seconds (a person walking towards the standing robot is never seen
//! through), shorter than 0.30 m and outside every chain, may remain.

use smartrob_explore::{run_exploration, EndReason, ExplorerConfig, RunConfig, TimeLimit};
use smartrob_sim::{Realism, SimConfig, World};
use smartrob_slam::filter::FilterKind;

/// Three people in a 9 × 5 m room; also the world of README's movers figures
/// (`smartrob batch explore/tests/worlds/ …`).
const WORLD: &str = include_str!("worlds/crossing.toml");

#[test]
fn the_robot_never_drives_into_a_person_crossing_its_path() {
    let world = World::from_toml_str(WORLD, "crossing").expect("test world is valid");
    let caution = ExplorerConfig::default().caution_speed;
    for seed in 1..=4 {
        let mut config = RunConfig::new(seed, FilterKind::Full);
        // The policy under test, not the sensor model.
        config.sim = SimConfig::preset(Realism::Ideal);
        config.max_time = TimeLimit::Seconds(400.0);
        let r = run_exploration(&world, &config, &mut |_, _| {}).unwrap();
        assert_eq!(r.ended, EndReason::AllChainsClosed, "seed {seed}: {:?}", r.explorer);
        let truth: Vec<_> =
            r.ground_truth.iter().map(|(t, p)| (*t, r.map_to_world().expect("a simulated run").compose(*p))).collect();
        let mut close = 0;
        for w in truth.windows(2) {
            let ((t0, p0), (t1, p1)) = (w[0], w[1]);
            let forward = ((p1.x - p0.x) * p0.phi.cos() + (p1.y - p0.y) * p0.phi.sin()) / (t1 - t0);
            for m in &world.movers {
                let at = m.position_at(t0);
                let (dx, dy) = (at.x - p0.x, at.y - p0.y);
                let distance = dx.hypot(dy);
                let bearing = smartrob_slam::wrap_angle(dy.atan2(dx) - p0.phi);
                // A person ahead within a metre of the body's front.
                if bearing.abs() > 40f64.to_radians() || distance > 0.175 + m.radius + 1.0 {
                    continue;
                }
                close += 1;
                // Driving on towards them, the robot keeps 15 cm between its front and them.
                assert!(
                    forward <= caution + 0.02 && (forward <= 0.03 || distance >= 0.175 + m.radius + 0.15),
                    "seed {seed}, t = {t0:.1} s: driving at {forward:.2} m/s with a person {distance:.2} m ahead"
                );
            }
        }
        assert!(close > 0, "seed {seed}: the people must cross the robot's path for the test to mean anything");
        let verdict = r.verdict.as_ref().expect("a simulated run has a verdict");
        assert_eq!(verdict.map.ghost_segments, 0, "seed {seed}: ghost segments (a person left in the map)");
        for line in &verdict.map.lines {
            let seen = r.lines.iter().find(|l| l.id.0 == line.id).map_or(0, |l| l.observations);
            assert!(
                seen < 2 || line.correct >= 0.5,
                "seed {seed}: map line {} ({:.2} m, seen {seen} times) is not on a wall: a person left in the map",
                line.id,
                line.length
            );
        }
    }
}
