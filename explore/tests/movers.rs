//! People walking by (`[[movers]]`): the explorer never drives into one. With scan points of
//! something new close ahead it stops and waits, then goes around it if it does not clear; with
//! something new near ahead it slows down. Three people cross the robot's path in a room: with a
//! person ahead within a metre, the robot's true forward speed stays at most the caution speed and
//! it keeps 15 cm between its front and the person while it moves (a person may still walk into
//! the standing robot); the run ends with every chain closed. Not yet asserted: that no map line
//! comes from a person (seeds 1 and 2 each keep one 0.3 m segment where a person turned, seen
//! five times, more than the drop rule's four).

use smartrob_explore::{run_exploration, EndReason, ExplorerConfig, RunConfig};
use smartrob_sim::{Realism, SimConfig, World};
use smartrob_slam::filter::FilterKind;

const WORLD: &str = r#"
[robot]
x = 1.5
y = 2.5
heading_deg = 0.0
[[walls]]
points = [[0.0, 0.0], [9.0, 0.0], [9.0, 5.0], [0.0, 5.0]]
closed = true
[[movers]]
waypoints = [[4.5, 0.5], [4.5, 4.5]]
speed = 0.5
[[movers]]
waypoints = [[7.0, 4.5], [7.0, 0.5]]
speed = 0.6
delay = 20.0
[[movers]]
waypoints = [[2.0, 0.5], [2.0, 4.5]]
speed = 0.4
delay = 40.0
"#;

#[test]
fn the_robot_never_drives_into_a_person_crossing_its_path() {
    let world = World::from_toml_str(WORLD, "crossing").expect("test world is valid");
    let caution = ExplorerConfig::default().caution_speed;
    for seed in [1, 2] {
        let mut config = RunConfig::new(seed, FilterKind::Full);
        // The policy under test, not the sensor model.
        config.sim = SimConfig::preset(Realism::Ideal);
        config.max_time = 400.0;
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
    }
}
