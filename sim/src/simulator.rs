//! The simulated SmartROB-2 in its world: drive, rapier2d physics with real collisions, wheel
//! odometry and the two LMS200s, advanced one scan period at a time. Entry points:
//! [`Simulator`], [`RayCaster`].
//!
//! One step ([`Simulator::step`]) splits the scan period into [`SimConfig::substeps`] physics
//! steps. In each, the drive moves the wheel speeds toward the command within the acceleration
//! limit, the encoders measure the wheels' travel (odometry always follows the wheels), and the
//! body follows the exact differential-drive arc of that travel. When the body is farther from
//! every wall and obstacle than it can move in the whole period, the arc is applied directly;
//! otherwise rapier2d integrates it and resolves contacts, so a body pushed into a wall stops
//! (or slides along it, frictionless) while the wheels and the odometry run on, and the bumper
//! flag reports the contact. Then both scanners sweep from the final pose.

use crate::config::{ConfigError, SimConfig};
use crate::laser::{BeamFan, LaserModel, RayScene};
use crate::noise::{rng_from_seed, SimRng};
use crate::odometry::Odometer;
use crate::physics::Physics;
use crate::robot::{Drive, WheelCommand};
use crate::world::World;
use nalgebra::{Point2, Vector2};
use smartrob_slam::{OdometryIncrement, Pose2, ScanSet, SensorFrame};

/// Extra clearance, metres, kept beyond the largest possible motion of the body in a period
/// before the physics engine is skipped (covers rapier's contact prediction distance).
const FREE_MOTION_MARGIN: f64 = 0.03;

/// How exact ranges are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RayCaster {
    /// One pass over the world's segments and pillars per scan (what the simulator uses).
    Segments,
    /// One rapier query-pipeline ray cast per beam (the plain reference).
    QueryPipeline,
}

/// When the physics engine integrates the body's motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Integration {
    /// Rapier only in scan periods where the body could reach something; elsewhere the exact
    /// free arc (the default; same result when nothing is touched, much faster).
    #[default]
    Auto,
    /// Rapier in every physics step (for checks and benchmarks).
    AlwaysPhysics,
}

/// The simulated robot in its world. Everything random comes from the one seed.
#[derive(Debug)]
pub struct Simulator {
    config: SimConfig,
    scene: RayScene,
    fan: BeamFan,
    physics: Physics,
    laser: LaserModel,
    odometer: Odometer,
    drive: Drive,
    rng: SimRng,
    /// Scan periods simulated so far.
    frames: u64,
    /// Ground-truth pose of the robot in the world frame.
    pose_world_robot: Pose2,
    bumper: bool,
    integration: Integration,
    /// Physics steps that went through rapier (for benchmarks and tests).
    physics_steps: u64,
    ranges: Vec<f64>,
}

impl Simulator {
    /// A simulator for `world` with the robot at the world's start pose.
    ///
    /// # Panics
    /// If `config` is invalid ([`SimConfig::validate`]); use [`Simulator::try_new`] for
    /// parameters from users.
    #[must_use]
    pub fn new(world: &World, config: SimConfig, seed: u64) -> Simulator {
        match Simulator::try_new(world, config, seed) {
            Ok(sim) => sim,
            Err(e) => panic!("invalid simulator configuration: {e}"),
        }
    }

    /// A simulator for `world` with the robot at the world's start pose.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] if a parameter of `config` is invalid,
    /// [`ConfigError::StartOverlaps`] if the configured body does not fit at the start pose.
    pub fn try_new(world: &World, config: SimConfig, seed: u64) -> Result<Simulator, ConfigError> {
        config.validate()?;
        if world.clearance(world.robot_start, &config.robot) <= 0.0 {
            return Err(ConfigError::StartOverlaps { length: config.robot.length, width: config.robot.width });
        }
        let dt = config.scan_period() / config.substeps() as f64;
        let start = world.robot_start;
        Ok(Simulator {
            scene: RayScene::new(world),
            fan: BeamFan::new(&config.laser),
            physics: Physics::new(world, &config.robot, start, dt),
            laser: LaserModel::new(config.laser),
            odometer: Odometer::new(config.odometry, config.robot.wheel_separation),
            drive: Drive::new(config.robot),
            rng: rng_from_seed(seed),
            frames: 0,
            pose_world_robot: start,
            bumper: false,
            integration: Integration::Auto,
            physics_steps: 0,
            ranges: Vec::with_capacity(config.laser.beam_count),
            config,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Sets the wheel command, held until the next call. Speeds are limited to
    /// `robot.max_wheel_speed` at once (both scaled together, NaN read as 0); the actual wheel
    /// speeds follow within `robot.max_wheel_accel`.
    pub fn set_command(&mut self, cmd: WheelCommand) {
        self.drive.set_command(cmd);
    }

    /// The command in force, after the speed limit.
    #[must_use]
    pub fn command(&self) -> WheelCommand {
        self.drive.command()
    }

    /// The actual wheel speeds now.
    #[must_use]
    pub fn wheel_speeds(&self) -> WheelCommand {
        self.drive.actual()
    }

    /// Simulated time, seconds (a whole number of scan periods).
    #[must_use]
    pub fn time(&self) -> f64 {
        self.frames as f64 * self.config.scan_period()
    }

    /// Ground-truth pose of the robot in the world frame. Only evaluation may read this.
    #[must_use]
    pub fn true_pose(&self) -> Pose2 {
        self.pose_world_robot
    }

    /// Physics steps so far that went through rapier (the rest were free arcs).
    #[must_use]
    pub fn physics_steps(&self) -> u64 {
        self.physics_steps
    }

    /// The frame at the current time (t = 0 before any step) with zero odometry and both scans:
    /// what SLAM starts from.
    pub fn initial_frame(&mut self) -> SensorFrame {
        let t = self.time();
        SensorFrame {
            timestamp: t,
            odometry: OdometryIncrement::zero(t),
            scans: self.scan_from(self.pose_world_robot),
            bumper: self.bumper,
        }
    }

    /// Advances one scan period: physics steps, the odometry accumulated since the last frame,
    /// then both scans from the new pose. All timestamps are the simulated time at the end.
    pub fn step(&mut self) -> SensorFrame {
        let (odometry, bumper) = self.advance();
        SensorFrame { timestamp: odometry.timestamp, odometry, scans: self.scan_from(self.pose_world_robot), bumper }
    }

    /// Advances one scan period without scanning: the odometry increment since the last frame
    /// and whether the body touched anything during the period. [`Simulator::step`] is this
    /// followed by both scans.
    pub fn advance(&mut self) -> (OdometryIncrement, bool) {
        let period = self.config.scan_period();
        let n = self.config.substeps();
        let dt = period / n as f64;
        let robot = self.config.robot;
        let b = robot.wheel_separation;
        let radius = robot.bounding_radius();
        // Over the period each wheel speed stays between its current value and its command;
        // a body point moves at most |v| + |ω|·R, whose maximum over that box of wheel speeds
        // lies at a corner.
        let (now, goal) = (self.drive.actual(), self.drive.command());
        let point_speed = |l: f64, r: f64| 0.5 * (l + r).abs() + (r - l).abs() * radius / b;
        let top_speed = [now.left, goal.left]
            .iter()
            .flat_map(|&l| [now.right, goal.right].map(|r| point_speed(l, r)))
            .fold(0.0, f64::max);
        let reach = top_speed * period;
        let centre = Point2::new(self.pose_world_robot.x, self.pose_world_robot.y);
        let free = self.integration == Integration::Auto
            && self.scene.distance_to(centre) - radius > reach + FREE_MOTION_MARGIN + robot.bumper_distance;

        let mut bumper = false;
        for _ in 0..n {
            let wheels = self.drive.advance(dt);
            let (left, right) = (wheels.left * dt, wheels.right * dt);
            self.odometer.add_step(left, right, &mut self.rng);
            // The exact arc of this travel, in the robot frame at the start of the step.
            let ds = 0.5 * (left + right);
            let dth = (right - left) / b;
            let (chord_x, chord_y) =
                if dth.abs() > 1e-12 { (ds * dth.sin() / dth, ds * (1.0 - dth.cos()) / dth) } else { (ds, 0.0) };
            if free {
                self.pose_world_robot = self.pose_world_robot.compose(Pose2::new(chord_x, chord_y, dth));
            } else {
                let (s, c) = self.pose_world_robot.phi.sin_cos();
                let linvel = Vector2::new(c * chord_x - s * chord_y, s * chord_x + c * chord_y) / dt;
                bumper |= self.physics.step(linvel, dth / dt);
                self.physics_steps += 1;
                self.pose_world_robot = self.physics.pose();
            }
        }
        if free {
            self.physics.set_pose(self.pose_world_robot);
        }
        self.bumper = bumper;
        self.frames += 1;
        let t = self.time();
        (self.odometer.take(t), bumper)
    }

    /// Chooses when the physics engine integrates the motion (default [`Integration::Auto`]).
    pub fn set_integration(&mut self, integration: Integration) {
        self.integration = integration;
    }

    /// Both scans (front, rear) with noise, as if the robot stood at `pose_world` now; the
    /// robot is not moved. Draws from the simulation's generator, so interleaving it changes
    /// later noise (deterministically). For teaching views and sensor checks.
    pub fn scan_from(&mut self, pose_world: Pose2) -> ScanSet {
        let t = self.time();
        let laser = self.config.laser;
        let mut scans = Vec::with_capacity(2);
        for robot_from_sensor in [laser.robot_from_front(), laser.robot_from_rear()] {
            let pose_world_sensor = pose_world.compose(robot_from_sensor);
            self.scene.cast_fan(pose_world_sensor, &self.fan, &mut self.ranges);
            scans.push(self.laser.measure(&self.ranges, robot_from_sensor, t, &mut self.rng));
        }
        ScanSet { timestamp: t, scans }
    }

    /// Exact (noise-free) range of every beam of a scanner at `pose_world_sensor`, `None` where
    /// nothing lies within `range_max`, by the chosen method. The robot's own body is never hit.
    #[must_use]
    pub fn exact_ranges(&self, pose_world_sensor: Pose2, method: RayCaster) -> Vec<Option<f64>> {
        let laser = &self.config.laser;
        match method {
            RayCaster::Segments => {
                let mut ranges = Vec::with_capacity(laser.beam_count);
                self.scene.cast_fan(pose_world_sensor, &self.fan, &mut ranges);
                ranges.into_iter().map(|r| r.is_finite().then_some(r)).collect()
            }
            RayCaster::QueryPipeline => {
                let origin = Point2::new(pose_world_sensor.x, pose_world_sensor.y);
                (0..laser.beam_count)
                    .map(|i| {
                        let bearing = pose_world_sensor.phi + laser.angle_min + laser.angle_increment * i as f64;
                        let dir = Vector2::new(bearing.cos(), bearing.sin());
                        self.physics.cast_ray(origin, dir, laser.range_max)
                    })
                    .collect()
            }
        }
    }

    /// Moves the robot to `pose_world` at rest, without odometry (for tests and set-ups).
    pub fn teleport(&mut self, pose_world: Pose2) {
        self.pose_world_robot = pose_world;
        self.physics.set_pose(pose_world);
    }
}
