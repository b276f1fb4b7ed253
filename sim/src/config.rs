//! Simulator parameters with documented defaults: the SmartROB-2 body and drive
//! ([`RobotConfig`]), the two LMS200 scanners ([`LaserConfig`]), the wheel encoders
//! ([`OdometryConfig`]) and the time steps ([`SimConfig`]).

use crate::geom;
use nalgebra::Point2;
use smartrob_slam::Pose2;
use std::f64::consts::FRAC_PI_2;

/// The SmartROB-2 body and differential drive. Wheel speeds are rim speeds (m/s), so the wheel
/// radius never enters: encoder errors are expressed per metre of rim travel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotConfig {
    /// Body width across the robot (robot-frame y), metres. Default 0.60.
    pub width: f64,
    /// Body length along the robot (robot-frame x), metres. Default 0.35. The rectangle is
    /// centred on the axle centre (the robot-frame origin).
    pub length: f64,
    /// Distance between the two wheels' contact points, metres. Default 0.50.
    pub wheel_separation: f64,
    /// Largest wheel rim speed, m/s. Default 0.6.
    pub max_wheel_speed: f64,
    /// Largest wheel rim acceleration, m/s². Default 1.0.
    pub max_wheel_accel: f64,
    /// The bumper reports contact when a contact point is closer than this, metres.
    /// Default 0.005.
    pub bumper_distance: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            width: 0.60,
            length: 0.35,
            wheel_separation: 0.50,
            max_wheel_speed: 0.6,
            max_wheel_accel: 1.0,
            bumper_distance: 0.005,
        }
    }
}

impl RobotConfig {
    /// Half extents of the body rectangle (along robot x, along robot y), metres.
    #[must_use]
    pub fn half_extents(&self) -> [f64; 2] {
        [self.length / 2.0, self.width / 2.0]
    }

    /// Radius of the circle around the axle centre that holds the whole body, metres.
    #[must_use]
    pub fn bounding_radius(&self) -> f64 {
        let [hx, hy] = self.half_extents();
        hx.hypot(hy)
    }

    /// The body's four corners in the world frame (counter-clockwise) at `pose_world_robot`.
    #[must_use]
    pub fn footprint(&self, pose_world_robot: Pose2) -> [Point2<f64>; 4] {
        geom::rectangle_corners(
            Point2::new(pose_world_robot.x, pose_world_robot.y),
            self.half_extents(),
            pose_world_robot.phi,
        )
    }
}

/// One SICK LMS200 model, used for both scanners. The front scanner sits at
/// `(+x_offset, 0, 0)` in the robot frame, the rear one at `(−x_offset, 0, π)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserConfig {
    /// Distance of each scanner origin from the axle centre along the robot axis, metres.
    /// Default 0.12 (inside the body, which the beams never hit).
    pub x_offset: f64,
    /// Beams per scan. Default 91 (180° at 2°, both ends included).
    pub beam_count: usize,
    /// Bearing of beam 0 in the sensor frame, radians. Default −π/2.
    pub angle_min: f64,
    /// Bearing step between beams, radians. Default 2° (π/90).
    pub angle_increment: f64,
    /// Shortest reading, metres; closer readings are dropped. Default 0.1.
    pub range_min: f64,
    /// Longest reading, metres; farther surfaces give no return. Default 8.0.
    pub range_max: f64,
    /// σ of the Gaussian radial error before truncation, metres. Default 0.010.
    pub sigma_range: f64,
    /// The radial error never exceeds ±this, metres (the Gaussian is truncated by
    /// resampling). Default 0.020, the paper's bound. `f64::INFINITY` disables truncation.
    pub noise_bound: f64,
}

impl Default for LaserConfig {
    fn default() -> Self {
        LaserConfig {
            x_offset: 0.12,
            beam_count: 91,
            angle_min: -FRAC_PI_2,
            angle_increment: 2f64.to_radians(),
            range_min: 0.1,
            range_max: 8.0,
            sigma_range: 0.010,
            noise_bound: 0.020,
        }
    }
}

impl LaserConfig {
    /// Pose of the front scanner in the robot frame.
    #[must_use]
    pub fn robot_from_front(&self) -> Pose2 {
        Pose2::new(self.x_offset, 0.0, 0.0)
    }

    /// Pose of the rear scanner in the robot frame.
    #[must_use]
    pub fn robot_from_rear(&self) -> Pose2 {
        Pose2::new(-self.x_offset, 0.0, std::f64::consts::PI)
    }

    /// Standard deviation of the radial error actually produced: σ of the Gaussian truncated
    /// at ±`noise_bound` (about 0.88·σ for the default 2σ bound). This is the `sigma_range`
    /// written into every [`smartrob_slam::LaserScan`].
    #[must_use]
    pub fn effective_sigma(&self) -> f64 {
        crate::noise::truncated_gaussian_sigma(self.sigma_range, self.noise_bound)
    }
}

/// Wheel-encoder odometry. Each wheel's measured rim travel over a physics step is
/// `true·(1 + scale_error) + n` with `n ~ N(0, wheel_noise²·|true|)`, independent per wheel and
/// step, so the variance grows linearly with the distance each wheel rolls (driving and
/// turning alike). The pose increment is dead-reckoned with the odometry's wheel separation
/// `wheel_separation·(1 + wheelbase_error)`. Systematic errors are not in the covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryConfig {
    /// Random error k, m^½: σ of a wheel's travel over distance d is k·√d. Default 0.01
    /// (1 cm after 1 m).
    pub wheel_noise: f64,
    /// Relative error of the left encoder scale (unequal wheel radii). Default 0.
    pub left_scale_error: f64,
    /// Relative error of the right encoder scale. Default 0.
    pub right_scale_error: f64,
    /// Relative error of the wheel separation the odometry assumes. Default 0.
    pub wheelbase_error: f64,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        OdometryConfig { wheel_noise: 0.01, left_scale_error: 0.0, right_scale_error: 0.0, wheelbase_error: 0.0 }
    }
}

/// Everything the simulator needs besides the world and the seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Body and drive.
    pub robot: RobotConfig,
    /// Both scanners.
    pub laser: LaserConfig,
    /// Wheel encoders.
    pub odometry: OdometryConfig,
    /// Scans (and SLAM frames) per second, Hz. Default 10. One [`crate::Simulator::step`]
    /// advances `1 / scan_rate_hz`.
    pub scan_rate_hz: f64,
    /// Longest physics step, seconds. Default 0.025: a scan period is split into
    /// `ceil(period / physics_dt)` equal steps (4 at 10 Hz).
    pub physics_dt: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            robot: RobotConfig::default(),
            laser: LaserConfig::default(),
            odometry: OdometryConfig::default(),
            scan_rate_hz: 10.0,
            physics_dt: 0.025,
        }
    }
}

/// An invalid simulator parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// A parameter is out of its range.
    #[error("simulator parameter {name} = {value} is invalid: {reason}")]
    Invalid {
        /// The parameter, e.g. `laser.range_max`.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// The configured robot body overlaps a wall or obstacle at the world's start pose (world
    /// files are checked with the default body; a larger one may not fit).
    #[error("the configured robot body ({length} m × {width} m) overlaps the world at its start pose")]
    StartOverlaps {
        /// Body length, metres.
        length: f64,
        /// Body width, metres.
        width: f64,
    },
}

fn positive(name: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid { name, value, reason: "must be positive and finite" })
    }
}

fn non_negative(name: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid { name, value, reason: "must be zero or positive and finite" })
    }
}

impl SimConfig {
    /// Checks every parameter.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the first bad parameter.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let r = &self.robot;
        positive("robot.width", r.width)?;
        positive("robot.length", r.length)?;
        positive("robot.wheel_separation", r.wheel_separation)?;
        positive("robot.max_wheel_speed", r.max_wheel_speed)?;
        positive("robot.max_wheel_accel", r.max_wheel_accel)?;
        non_negative("robot.bumper_distance", r.bumper_distance)?;
        let l = &self.laser;
        non_negative("laser.x_offset", l.x_offset)?;
        if l.beam_count == 0 || l.beam_count > 100_000 {
            return Err(ConfigError::Invalid {
                name: "laser.beam_count",
                value: l.beam_count as f64,
                reason: "must be between 1 and 100000",
            });
        }
        if !l.angle_min.is_finite() {
            return Err(ConfigError::Invalid { name: "laser.angle_min", value: l.angle_min, reason: "must be finite" });
        }
        positive("laser.angle_increment", l.angle_increment)?;
        let fov = l.angle_increment * (l.beam_count - 1) as f64;
        if l.angle_min < -std::f64::consts::PI - 1e-9 || l.angle_min + fov > std::f64::consts::PI + 1e-9 {
            return Err(ConfigError::Invalid {
                name: "laser.angle_increment",
                value: l.angle_increment,
                reason: "the beams must lie within [-π, π] of the sensor axis",
            });
        }
        non_negative("laser.range_min", l.range_min)?;
        positive("laser.range_max", l.range_max)?;
        if l.range_min >= l.range_max {
            return Err(ConfigError::Invalid {
                name: "laser.range_min",
                value: l.range_min,
                reason: "must be below laser.range_max",
            });
        }
        non_negative("laser.sigma_range", l.sigma_range)?;
        if l.noise_bound.is_nan() || l.noise_bound <= 0.0 {
            return Err(ConfigError::Invalid {
                name: "laser.noise_bound",
                value: l.noise_bound,
                reason: "must be positive (or infinite)",
            });
        }
        let o = &self.odometry;
        non_negative("odometry.wheel_noise", o.wheel_noise)?;
        for (name, v) in [
            ("odometry.left_scale_error", o.left_scale_error),
            ("odometry.right_scale_error", o.right_scale_error),
            ("odometry.wheelbase_error", o.wheelbase_error),
        ] {
            if !v.is_finite() || v.abs() >= 0.5 {
                return Err(ConfigError::Invalid { name, value: v, reason: "must be finite and within ±0.5" });
            }
        }
        positive("scan_rate_hz", self.scan_rate_hz)?;
        positive("physics_dt", self.physics_dt)?;
        if self.scan_rate_hz > 1000.0 {
            return Err(ConfigError::Invalid {
                name: "scan_rate_hz",
                value: self.scan_rate_hz,
                reason: "must be at most 1000 Hz",
            });
        }
        if 1.0 / (self.scan_rate_hz * self.physics_dt) > 1000.0 {
            return Err(ConfigError::Invalid {
                name: "physics_dt",
                value: self.physics_dt,
                reason: "more than 1000 physics steps per scan period",
            });
        }
        Ok(())
    }

    /// Duration of one scan period, seconds.
    #[must_use]
    pub fn scan_period(&self) -> f64 {
        1.0 / self.scan_rate_hz
    }

    /// Physics steps per scan period (at least one).
    #[must_use]
    pub fn substeps(&self) -> usize {
        ((self.scan_period() / self.physics_dt) - 1e-9).ceil().max(1.0) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_documented() {
        let c = SimConfig::default();
        c.validate().expect("defaults valid");
        assert_eq!(c.substeps(), 4);
        assert_eq!(c.laser.beam_count, 91);
        let last = c.laser.angle_min + c.laser.angle_increment * 90.0;
        assert!((last - FRAC_PI_2).abs() < 1e-12, "last beam at {last} rad");
    }

    #[test]
    fn bad_parameters_are_rejected() {
        let c = SimConfig { scan_rate_hz: 0.0, ..SimConfig::default() };
        assert!(c.validate().is_err());
        let mut c = SimConfig::default();
        c.laser.range_min = 9.0;
        assert!(c.validate().is_err());
        let mut c = SimConfig::default();
        c.robot.width = f64::NAN;
        assert!(c.validate().is_err());
        let mut c = SimConfig::default();
        c.laser.noise_bound = 0.0;
        assert!(c.validate().is_err());
    }
}
