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
//!
//! With the realism effects of [`SimConfig`] on: the wheels' ground travel falls short of the rim
//! travel the encoders read by the slip fraction; the odometry has the run's UMBmark E_d and E_b;
//! each beam is cast from the true pose at its own time within the sweep, the sweep ending the
//! latency before the frame (the robot's poses over the last period are kept for this); and the
//! LMS200 model of [`LaserModel::measure_realistic`] turns the exact hits into readings. Movers
//! walk their waypoints as rapier kinematic bodies and are seen by the scanners.

use crate::config::{ConfigError, SimConfig};
use crate::laser::{BeamFan, BeamHits, BeamRay, Hit, LaserModel, RayScene, SweepContext};
use crate::noise::{effect_rng, rng_from_seed, uniform_symmetric, SimRng};
use crate::odometry::Odometer;
use crate::physics::Physics;
use crate::robot::{Drive, WheelCommand};
use crate::world::{Mover, World};
use nalgebra::{Point2, Vector2};
use smartrob_slam::{LaserScan, OdometryIncrement, Pose2, ScanSet, SensorFrame};

/// Extra clearance, metres, kept beyond the largest possible motion of the body in a period
/// before the physics engine is skipped (covers rapier's contact prediction distance).
const FREE_MOTION_MARGIN: f64 = 0.03;

/// Streams of [`effect_rng`]: one generator per kind of draw.
const STREAM_RUN_DRAWS: u64 = 1;
const STREAM_DROPOUTS: u64 = 2;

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
    /// Segment hit by each beam of the last ideal cast.
    hit_ids: Vec<u32>,
    /// Per edge of [`World::edges`]: whether a beam has returned from it so far.
    observed_edges: Vec<bool>,
    /// The people walking by.
    movers: Vec<Mover>,
    /// Range bias of the front and rear scanner for this run, metres.
    range_bias: [f64; 2],
    /// This run's UMBmark (E_d, E_b), if drawn.
    umbmark: Option<(f64, f64)>,
    /// Draws of the dropout effect.
    dropout_rng: SimRng,
    /// True poses at the ends of the recent physics steps, `(time, pose)`, oldest first.
    history: std::collections::VecDeque<(f64, Pose2)>,
    hits: BeamHits,
    beams: Vec<BeamRay>,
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
        // Once-per-run draws, from their own stream so that they leave the main noise unchanged.
        let mut run_rng = effect_rng(seed, STREAM_RUN_DRAWS);
        let range_bias = match config.laser.range_bias {
            Some(b) => [uniform_symmetric(&mut run_rng, b.max), uniform_symmetric(&mut run_rng, b.max)],
            None => [0.0; 2],
        };
        let umbmark = config.odometry.systematic.map(|u| {
            let e_d = 1.0 + uniform_symmetric(&mut run_rng, u.max_ed);
            let e_b = 1.0 + uniform_symmetric(&mut run_rng, u.max_eb);
            (e_d, e_b)
        });
        let b = config.robot.wheel_separation;
        let odometer = match umbmark {
            Some((e_d, e_b)) => Odometer::with_umbmark(config.odometry, b, e_d, e_b),
            None => Odometer::new(config.odometry, b),
        };
        Ok(Simulator {
            scene: RayScene::new(world),
            fan: BeamFan::new(&config.laser),
            physics: Physics::new(world, &config.robot, start, dt),
            laser: LaserModel::new(config.laser),
            odometer,
            drive: Drive::new(config.robot),
            rng: rng_from_seed(seed),
            frames: 0,
            pose_world_robot: start,
            bumper: false,
            integration: Integration::Auto,
            physics_steps: 0,
            ranges: Vec::with_capacity(config.laser.beam_count),
            hit_ids: Vec::with_capacity(config.laser.beam_count),
            observed_edges: vec![false; world.edges().len()],
            movers: world.movers.clone(),
            range_bias,
            umbmark,
            dropout_rng: effect_rng(seed, STREAM_DROPOUTS),
            history: std::collections::VecDeque::from([(0.0, start)]),
            hits: BeamHits::default(),
            beams: Vec::with_capacity(config.laser.beam_count),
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

    /// This run's systematic range bias of the front and rear scanner, metres (zero with
    /// [`crate::LaserConfig::range_bias`] off).
    #[must_use]
    pub fn range_bias(&self) -> [f64; 2] {
        self.range_bias
    }

    /// This run's UMBmark wheel-diameter ratio E_d and wheelbase error E_b, if
    /// [`crate::OdometryConfig::systematic`] is on.
    #[must_use]
    pub fn umbmark_errors(&self) -> Option<(f64, f64)> {
        self.umbmark
    }

    /// The true centre of every mover now (world frame), in the order of the world file's
    /// `[[movers]]`; their radii are in [`Simulator::movers`]. Only evaluation and tests may read
    /// this.
    #[must_use]
    pub fn mover_positions(&self) -> Vec<Point2<f64>> {
        self.mover_positions_at(self.time())
    }

    /// The movers of the world.
    #[must_use]
    pub fn movers(&self) -> &[Mover] {
        &self.movers
    }

    fn mover_positions_at(&self, t: f64) -> Vec<Point2<f64>> {
        self.movers.iter().map(|m| m.position_at(t)).collect()
    }

    fn mover_circles_at(&self, t: f64) -> Vec<(Point2<f64>, f64)> {
        self.movers.iter().map(|m| (m.position_at(t), m.radius)).collect()
    }

    /// The true robot pose at time `t` within the kept history (linear between physics steps;
    /// the oldest or newest pose outside it). Without sweep and latency no history is kept and
    /// this is the current pose.
    #[must_use]
    pub fn true_pose_at(&self, t: f64) -> Pose2 {
        // Without sweep or latency no history is kept: the current pose is the only one known.
        if t >= self.time() || self.history.len() < 2 {
            return self.pose_world_robot;
        }
        let h = &self.history;
        let Some(&(t_last, p_last)) = h.back() else { return self.pose_world_robot };
        if t >= t_last {
            return p_last;
        }
        let k = h.partition_point(|(ti, _)| *ti <= t);
        if k == 0 {
            return h[0].1;
        }
        let (t0, p0) = h[k - 1];
        let (t1, p1) = h[k];
        let u = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        Pose2::new(
            p0.x + u * (p1.x - p0.x),
            p0.y + u * (p1.y - p0.y),
            smartrob_slam::wrap_angle(p0.phi + u * smartrob_slam::wrap_angle(p1.phi - p0.phi)),
        )
    }

    /// Per edge of the world ([`World::edges`] order): whether any beam of the scans so far
    /// returned a reading from it (the ground truth of observed recall).
    #[must_use]
    pub fn observed_edges(&self) -> &[bool] {
        &self.observed_edges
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
            scans: self.frame_scans(),
            bumper: self.bumper,
        }
    }

    /// Advances one scan period: physics steps, the odometry accumulated since the last frame,
    /// then both scans from the new pose. All timestamps are the simulated time at the end.
    pub fn step(&mut self) -> SensorFrame {
        let (odometry, bumper) = self.advance();
        SensorFrame { timestamp: odometry.timestamp, odometry, scans: self.frame_scans(), bumper }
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
        let t_start = self.time();
        let mut clearance = self.scene.distance_to(centre);
        for m in &self.movers {
            // A mover may walk towards the robot during the period.
            let d = (m.position_at(t_start) - centre).norm() - m.radius - m.speed * period;
            clearance = clearance.min(d.max(0.0));
        }
        let free = self.integration == Integration::Auto
            && clearance - radius > reach + FREE_MOTION_MARGIN + robot.bumper_distance;
        let slip = self.config.odometry.slip;

        let mut bumper = false;
        let mut touching = self.bumper;
        for step in 0..n {
            let before = self.drive.actual();
            let wheels = self.drive.advance(dt);
            let (left, right) = (wheels.left * dt, wheels.right * dt);
            self.odometer.add_step(left, right, &mut self.rng);
            // What the wheels move over the ground: the rim travel less the slip.
            let (left, right) = match slip {
                None => (left, right),
                Some(sl) => {
                    let contact = if touching { sl.contact_slip } else { 0.0 };
                    let fraction = |a: f64| (sl.per_accel * a.abs() + contact).min(1.0);
                    let (a_l, a_r) = ((wheels.left - before.left) / dt, (wheels.right - before.right) / dt);
                    (left * (1.0 - fraction(a_l)), right * (1.0 - fraction(a_r)))
                }
            };
            // The exact arc of this travel, in the robot frame at the start of the step.
            let ds = 0.5 * (left + right);
            let dth = (right - left) / b;
            let (chord_x, chord_y) =
                if dth.abs() > 1e-12 { (ds * dth.sin() / dth, ds * (1.0 - dth.cos()) / dth) } else { (ds, 0.0) };
            let t_end = t_start + dt * (step + 1) as f64;
            if free {
                self.pose_world_robot = self.pose_world_robot.compose(Pose2::new(chord_x, chord_y, dth));
            } else {
                if !self.movers.is_empty() {
                    let next = self.mover_positions_at(t_end);
                    self.physics.move_movers_to(&next);
                }
                let (s, c) = self.pose_world_robot.phi.sin_cos();
                let linvel = Vector2::new(c * chord_x - s * chord_y, s * chord_x + c * chord_y) / dt;
                touching = self.physics.step(linvel, dth / dt);
                bumper |= touching;
                self.physics_steps += 1;
                self.pose_world_robot = self.physics.pose();
            }
            self.record_pose(t_end);
        }
        if free {
            self.physics.set_pose(self.pose_world_robot);
            if !self.movers.is_empty() {
                let now = self.mover_positions_at(t_start + period);
                self.physics.place_movers(&now);
            }
        }
        self.bumper = bumper;
        self.frames += 1;
        let t = self.time();
        (self.odometer.take(t), bumper)
    }

    /// Keeps the true pose at `t` for the sweep and latency (as long as they reach back).
    fn record_pose(&mut self, t: f64) {
        if self.config.laser.sweep.is_none() && self.config.laser.latency.is_none() {
            return;
        }
        self.history.push_back((t, self.pose_world_robot));
        let keep = self.config.laser.latency.map_or(0.0, |l| l.seconds)
            + self.config.laser.sweep.map_or(0.0, |s| s.duration(self.config.laser.field_of_view()))
            + self.config.scan_period();
        while self.history.len() > 2 && self.history[1].0 < t - keep {
            self.history.pop_front();
        }
    }

    /// Both scans of the frame at the current time, as [`Simulator::step`] delivers them: from the
    /// current pose (ideal), or each beam from the true pose at its time within the sweep that
    /// ended the latency ago. Draws from the simulation's generators.
    pub fn frame_scans(&mut self) -> ScanSet {
        let laser = self.config.laser;
        if laser.is_ideal() {
            return self.scan_from(self.pose_world_robot);
        }
        let t = self.time();
        let t_last = t - laser.latency.map_or(0.0, |l| l.seconds);
        let duration = laser.sweep.map_or(0.0, |s| s.duration(laser.field_of_view()));
        let movers = self.mover_circles_at(t_last - 0.5 * duration);
        let pose_last = self.true_pose_at(t_last);
        let mut scans = Vec::with_capacity(2);
        for (k, robot_from_sensor) in [laser.robot_from_front(), laser.robot_from_rear()].into_iter().enumerate() {
            let pose_world_sensor = pose_last.compose(robot_from_sensor);
            let mut beams = std::mem::take(&mut self.beams);
            beams.clear();
            let (mut max_offset, mut max_turn) = (0.0f64, 0.0f64);
            if duration > 0.0 {
                // The sensor at the first beam relative to the last; in between the pose is
                // interpolated linearly in time (the sweep lasts a fraction of a physics step), and
                // the beam directions turn by a fixed rotation from one beam to the next.
                let first = pose_world_sensor.between(self.true_pose_at(t_last - duration).compose(robot_from_sensor));
                max_offset = first.x.hypot(first.y);
                max_turn = first.phi.abs();
                let (s1, c1) = (-first.phi / self.fan.sweep_intervals()).sin_cos();
                let (mut s, mut c) = first.phi.sin_cos();
                beams.extend(self.fan.dirs().iter().zip(self.fan.sweep_left()).map(|(dir, &u)| {
                    let origin = Vector2::new(first.x * u, first.y * u);
                    let ray = BeamRay { origin, dir: Vector2::new(c * dir.x - s * dir.y, s * dir.x + c * dir.y) };
                    (s, c) = (s * c1 + c * s1, c * c1 - s * s1);
                    ray
                }));
            } else {
                beams.extend(self.fan.dirs().iter().map(|&dir| BeamRay { origin: Vector2::zeros(), dir }));
            }
            let scan = self.realistic_scan(
                k,
                (pose_world_sensor, robot_from_sensor),
                &beams,
                (max_offset, max_turn),
                &movers,
                t,
            );
            scans.push(scan);
            self.beams = beams;
        }
        ScanSet { timestamp: t, scans }
    }

    /// One realistic scan of scanner `k` (0 front, 1 rear) from `poses` = (world ← sensor,
    /// robot ← sensor), its beams `beams` and the sensor's largest motion during the sweep
    /// `motion` = (offset in metres, turn in radians): cast, then measure with every effect the
    /// laser configuration switches on.
    fn realistic_scan(
        &mut self,
        k: usize,
        (pose_world_sensor, robot_from_sensor): (Pose2, Pose2),
        beams: &[BeamRay],
        motion: (f64, f64),
        movers: &[(Point2<f64>, f64)],
        t: f64,
    ) -> LaserScan {
        let laser = self.config.laser;
        let edges = laser.mixed_pixels.map(|_| laser.footprint);
        self.scene.cast_realistic(
            pose_world_sensor,
            &self.fan,
            beams,
            motion,
            movers,
            (laser.surfaces.is_some(), laser.incidence.is_some()),
            edges,
            &mut self.hits,
        );
        let ctx = SweepContext { scene: &self.scene, pose_world_sensor, beams, movers };
        let scan = self.laser.measure_realistic(
            &self.hits,
            &ctx,
            self.range_bias[k],
            robot_from_sensor,
            t,
            &mut self.rng,
            &mut self.dropout_rng,
        );
        for (hit, range) in self.hits.hit.iter().zip(&scan.ranges) {
            if let (Hit::Segment(k), Some(_)) = (hit, range) {
                if let Some(seen) = self.observed_edges.get_mut(*k as usize) {
                    *seen = true;
                }
            }
        }
        scan
    }

    /// Chooses when the physics engine integrates the motion (default [`Integration::Auto`]).
    pub fn set_integration(&mut self, integration: Integration) {
        self.integration = integration;
    }

    /// Both scans (front, rear) with noise, as if the robot stood still at `pose_world` now
    /// (no sweep motion, no latency; the other effects as configured); the robot is not moved.
    /// Draws from the simulation's generators, so interleaving it changes later noise
    /// (deterministically). For teaching views and sensor checks.
    pub fn scan_from(&mut self, pose_world: Pose2) -> ScanSet {
        let t = self.time();
        let laser = self.config.laser;
        let movers = self.mover_circles_at(t);
        let mut scans = Vec::with_capacity(2);
        for (k, robot_from_sensor) in [laser.robot_from_front(), laser.robot_from_rear()].into_iter().enumerate() {
            let pose_world_sensor = pose_world.compose(robot_from_sensor);
            if laser.is_ideal() {
                self.scene.cast_fan(pose_world_sensor, &self.fan, &movers, &mut self.ranges, Some(&mut self.hit_ids));
                let scan = self.laser.measure(&self.ranges, robot_from_sensor, t, &mut self.rng);
                for (&k, range) in self.hit_ids.iter().zip(&scan.ranges) {
                    if let (Some(seen), Some(_)) = (self.observed_edges.get_mut(k as usize), range) {
                        *seen = true;
                    }
                }
                scans.push(scan);
            } else {
                let beams = self.fan.rays_at_rest();
                let scan =
                    self.realistic_scan(k, (pose_world_sensor, robot_from_sensor), &beams, (0.0, 0.0), &movers, t);
                scans.push(scan);
            }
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
                let movers = self.mover_circles_at(self.time());
                self.scene.cast_fan(pose_world_sensor, &self.fan, &movers, &mut ranges, None);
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
        self.history.clear();
        self.history.push_back((self.time(), pose_world));
    }
}
