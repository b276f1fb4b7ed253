//! Real collisions: driving into a wall stops the body while the wheels (and the odometry) run
//! on and the bumper reports the contact; near walls the physics engine moves the body along the
//! same arc as free space when nothing is touched.

use super::rectangle_room;
use smartrob_sim::{SimConfig, Simulator, WheelCommand};
use smartrob_slam::Pose2;

#[test]
fn driving_into_a_wall_stops_the_body_but_not_the_odometry() {
    // Facing the wall x = 6 from 1.5 m away; drive 0.4 m/s for 8 s (3.2 m of wheel travel).
    let world = rectangle_room(6.0, 4.0, 4.5, 2.0, 0.0);
    let config = SimConfig::default();
    let half_length = config.robot.length / 2.0;
    let mut sim = Simulator::new(&world, config, 11);
    sim.set_command(WheelCommand { left: 0.4, right: 0.4 });
    let mut odometry_x = 0.0;
    let mut first_bump = None;
    for k in 0..80 {
        let frame = sim.step();
        odometry_x += frame.odometry.delta.x;
        let front = sim.true_pose().x + half_length;
        assert!(front < 6.0 + 0.01, "frame {k}: body front at {front:.4} m, wall at 6 m");
        if frame.bumper && first_bump.is_none() {
            first_bump = Some(k);
        }
        if k > 50 {
            assert!(frame.bumper, "frame {k}: pressed against the wall, bumper not set");
        }
    }
    let first_bump = first_bump.expect("the bumper never fired");
    // Free travel to the wall: 1.5 − 0.175 = 1.325 m at 0.4 m/s ≈ 3.4 s.
    assert!((30..=38).contains(&first_bump), "first contact at frame {first_bump}");
    let pose = sim.true_pose();
    assert!((pose.x + half_length - 6.0).abs() < 0.01, "body front ends at {:.4} m", pose.x + half_length);
    assert!((pose.y - 2.0).abs() < 0.01 && pose.phi.abs() < 0.02, "pushed aside: {pose:?}");
    assert!((odometry_x - 3.2).abs() < 0.1, "odometry says {odometry_x:.3} m, the wheels rolled 3.2 m");
    assert!(sim.physics_steps() > 0);
    // Backing off frees the bumper again.
    sim.set_command(WheelCommand { left: -0.3, right: -0.3 });
    for _ in 0..20 {
        sim.step();
    }
    assert!(!sim.step().bumper);
    let backed = pose.x - sim.true_pose().x;
    assert!((0.3..0.7).contains(&backed), "backed off {backed:.3} m");
}

#[test]
fn driving_into_a_wall_at_an_angle_slides_along_it() {
    let world = rectangle_room(6.0, 4.0, 3.0, 2.0, 45.0);
    let mut sim = Simulator::new(&world, SimConfig::default(), 3);
    sim.set_command(WheelCommand { left: 0.4, right: 0.4 });
    let mut bumped = false;
    for _ in 0..100 {
        bumped |= sim.step().bumper;
        let p = sim.true_pose();
        for c in sim.config().robot.footprint(p) {
            assert!(c.y < 4.0 + 0.01 && c.x < 6.0 + 0.01, "corner {c:?} through a wall");
        }
    }
    assert!(bumped);
}

#[test]
fn physics_near_walls_follows_the_free_arc_when_untouched() {
    // Two runs of one arc: one in open space (free arcs) and one close to, but never touching,
    // a wall (rapier integrates). The truth must agree.
    let cmd = WheelCommand { left: 0.35, right: 0.45 };
    let mut config = SimConfig::default();
    config.odometry.wheel_noise = 0.0;
    let open = rectangle_room(40.0, 40.0, 20.0, 20.0, 0.0);
    let near = rectangle_room(40.0, 40.0, 20.0, 0.4, 0.0);
    let mut a = Simulator::new(&open, config, 1);
    let mut b = Simulator::new(&near, config, 1);
    a.set_command(cmd);
    b.set_command(cmd);
    for _ in 0..15 {
        a.step();
        let frame = b.step();
        assert!(!frame.bumper);
    }
    assert_eq!(a.physics_steps(), 0);
    assert!(b.physics_steps() > 0, "the near run never used the physics engine");
    let da = Pose2::new(20.0, 20.0, 0.0).between(a.true_pose());
    let db = Pose2::new(20.0, 0.4, 0.0).between(b.true_pose());
    assert!(
        (da.x - db.x).abs() < 1e-4 && (da.y - db.y).abs() < 1e-4 && (da.phi - db.phi).abs() < 1e-4,
        "free arc {da:?}, physics {db:?}"
    );
}

#[test]
fn free_arcs_equal_rapier_integration_in_open_space() {
    // The shortcut (exact arcs when nothing is in reach) must not change the trajectory.
    let open = rectangle_room(40.0, 40.0, 20.0, 20.0, 0.0);
    let mut config = SimConfig::default();
    config.odometry.wheel_noise = 0.0;
    let mut auto = Simulator::new(&open, config, 1);
    let mut always = Simulator::new(&open, config, 1);
    always.set_integration(smartrob_sim::Integration::AlwaysPhysics);
    for k in 0..60 {
        let cmd = match k / 20 {
            0 => WheelCommand { left: 0.6, right: 0.6 },
            1 => WheelCommand { left: -0.3, right: 0.4 },
            _ => WheelCommand { left: 0.5, right: 0.2 },
        };
        auto.set_command(cmd);
        always.set_command(cmd);
        let (fa, fb) = (auto.step(), always.step());
        assert_eq!(fa.odometry, fb.odometry, "odometry follows the wheels, not the body");
        let (a, b) = (auto.true_pose(), always.true_pose());
        assert!(
            (a.x - b.x).abs() < 1e-4 && (a.y - b.y).abs() < 1e-4 && (a.phi - b.phi).abs() < 1e-4,
            "frame {k}: free arcs {a:?}, rapier {b:?}"
        );
    }
    assert_eq!(auto.physics_steps(), 0);
    assert_eq!(always.physics_steps(), 240);
}

#[test]
fn simulator_can_move_to_another_thread() {
    fn assert_send<T: Send>() {}
    assert_send::<Simulator>();
}

#[test]
fn clearance_measures_the_footprint_gap() {
    let world = rectangle_room(6.0, 4.0, 3.0, 1.0, 0.0);
    let robot = smartrob_sim::RobotConfig::default();
    // Heading 0: the 0.30 m half-width faces the wall y = 0 at 1 m.
    let c = world.clearance(world.robot_start, &robot);
    assert!((c - 0.7).abs() < 1e-12, "clearance {c} m");
    let c = world.clearance(Pose2::new(3.0, 1.0, std::f64::consts::FRAC_PI_2), &robot);
    assert!((c - 0.825).abs() < 1e-12, "clearance {c} m");
    assert_eq!(world.clearance(Pose2::new(3.0, 0.2, 0.0), &robot), 0.0);
}

#[test]
fn a_body_too_large_for_the_start_pose_is_a_config_error() {
    let world = rectangle_room(6.0, 4.0, 1.0, 1.0, 0.0);
    let mut config = SimConfig::default();
    config.robot.width = 2.5;
    let e = Simulator::try_new(&world, config, 1).expect_err("2.5 m body at 1 m from a wall");
    assert!(matches!(e, smartrob_sim::ConfigError::StartOverlaps { .. }), "{e}");
    config.robot.width = f64::NAN;
    assert!(matches!(Simulator::try_new(&world, config, 1), Err(smartrob_sim::ConfigError::Invalid { .. })));
}
