//! The plain data every source delivers (the simulator, a CARMEN log, a recorded run): laser scans
//! with their sensor pose in the robot frame, odometry increments with covariance, timestamps.
//! Entry points: [`LaserScan`], [`ScanSet`], [`OdometryIncrement`], [`SensorFrame`].
//!
//! Nothing here knows where the data came from: the SLAM side treats simulated and real data alike.

use crate::geometry::Pose2;
use nalgebra::{Matrix3, Point2};

/// One sweep of one laser scanner. Beam `i` points at bearing `angle_min + i·angle_increment`
/// (radians, counter-clockwise, in the sensor frame); its reading is a range in metres or `None`
/// for no return (beyond range, or dropped as invalid by the source).
#[derive(Debug, Clone, PartialEq)]
pub struct LaserScan {
    /// Time of the sweep, seconds (any epoch; not assumed monotonic across a log).
    pub timestamp: f64,
    /// Pose of the sensor frame in the robot frame.
    pub robot_from_sensor: Pose2,
    /// Bearing of beam 0 in the sensor frame, radians.
    pub angle_min: f64,
    /// Bearing step between consecutive beams, radians (positive: counter-clockwise).
    pub angle_increment: f64,
    /// Smallest valid range, metres; shorter readings are treated as invalid.
    pub range_min: f64,
    /// Largest valid range, metres; longer readings are no return.
    pub range_max: f64,
    /// One-sigma radial error of a reading, metres.
    pub sigma_range: f64,
    /// One-sigma bearing error of a beam, radians (often 0).
    pub sigma_bearing: f64,
    /// Per-beam reading: `Some(range)` in metres or `None` for no return.
    pub ranges: Vec<Option<f64>>,
}

impl LaserScan {
    /// Bearing of beam `i` in the sensor frame, radians.
    #[must_use]
    pub fn bearing(&self, i: usize) -> f64 {
        self.angle_min + self.angle_increment * i as f64
    }

    /// The valid reading of beam `i`: `None` for no return, NaN, ±inf, or a range outside
    /// `[range_min, range_max]`.
    #[must_use]
    pub fn valid_range(&self, i: usize) -> Option<f64> {
        self.ranges.get(i).copied().flatten().filter(|r| r.is_finite() && *r >= self.range_min && *r <= self.range_max)
    }

    /// Hit points of the valid beams in the robot frame, in beam order.
    pub fn points_in_robot(&self) -> impl Iterator<Item = Point2<f64>> + '_ {
        (0..self.ranges.len()).filter_map(move |i| {
            let range = self.valid_range(i)?;
            let bearing = self.bearing(i);
            let hit_in_sensor = Point2::new(range * bearing.cos(), range * bearing.sin());
            Some(self.robot_from_sensor.transform_point(hit_in_sensor))
        })
    }
}

/// The scans taken at one instant: the simulator's front and rear LMS200 pair, or a log's single
/// scanner. Together they are processed as one 360° (or narrower) point sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanSet {
    /// Time of the set, seconds.
    pub timestamp: f64,
    /// The scans, each with its own sensor pose.
    pub scans: Vec<LaserScan>,
}

/// The motion of the robot between two instants as measured by odometry: the pose at the later
/// instant expressed in the robot frame at the earlier one, with the covariance a filter should use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryIncrement {
    /// Time at the end of the increment, seconds.
    pub timestamp: f64,
    /// `⊖pose_{k-1} ⊕ pose_k` as measured.
    pub delta: Pose2,
    /// Covariance of `delta` (x, y, φ), m² and rad².
    pub covariance: Matrix3<f64>,
}

impl OdometryIncrement {
    /// No motion, no uncertainty, at time `timestamp`.
    #[must_use]
    pub fn zero(timestamp: f64) -> Self {
        OdometryIncrement { timestamp, delta: Pose2::IDENTITY, covariance: Matrix3::zeros() }
    }
}

/// A simple odometry error model for sources that do not provide a covariance (real logs):
/// standard deviations grow with the distance travelled and the angle turned in the increment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryNoiseModel {
    /// Translational σ per metre travelled (m/m).
    pub sigma_per_metre: f64,
    /// Rotational σ per metre travelled (rad/m).
    pub sigma_turn_per_metre: f64,
    /// Rotational σ per radian turned (rad/rad).
    pub sigma_per_radian: f64,
    /// Floor on each σ so that a standing robot is never certain (m, m, rad).
    pub sigma_floor: [f64; 3],
}

impl Default for OdometryNoiseModel {
    fn default() -> Self {
        OdometryNoiseModel {
            sigma_per_metre: 0.05,
            sigma_turn_per_metre: 0.02,
            sigma_per_radian: 0.05,
            sigma_floor: [1e-3, 1e-3, 2e-3],
        }
    }
}

impl OdometryNoiseModel {
    /// The covariance of an increment `delta` under this model, in the frame of `delta`.
    #[must_use]
    pub fn covariance(&self, delta: Pose2) -> Matrix3<f64> {
        let dist = delta.x.hypot(delta.y);
        let turn = delta.phi.abs();
        let s_along = (self.sigma_per_metre * dist).max(self.sigma_floor[0]);
        let s_across = (self.sigma_per_metre * dist * 0.5 + self.sigma_floor[1]).max(self.sigma_floor[1]);
        let s_phi = (self.sigma_turn_per_metre * dist + self.sigma_per_radian * turn).max(self.sigma_floor[2]);
        // Along/across the direction of travel, rotated into the increment frame.
        let heading = if dist > 1e-9 { delta.y.atan2(delta.x) } else { 0.0 };
        let (s, c) = heading.sin_cos();
        let rot = nalgebra::Matrix2::new(c, -s, s, c);
        let local = nalgebra::Matrix2::new(s_along * s_along, 0.0, 0.0, s_across * s_across);
        let xy = rot * local * rot.transpose();
        Matrix3::new(
            xy[(0, 0)],
            xy[(0, 1)],
            0.0, //
            xy[(1, 0)],
            xy[(1, 1)],
            0.0, //
            0.0,
            0.0,
            s_phi * s_phi,
        )
    }
}

/// Everything the robot senses at one SLAM step: the odometry since the previous step, the scans,
/// and the bumper (contact) flag. This is the whole interface from a robot (simulated or real) to
/// SLAM and the explorer.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFrame {
    /// Time of the frame, seconds.
    pub timestamp: f64,
    /// Odometry since the previous frame.
    pub odometry: OdometryIncrement,
    /// The scans of this instant.
    pub scans: ScanSet,
    /// True while the body touches something.
    pub bumper: bool,
}
