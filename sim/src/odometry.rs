//! Wheel-encoder odometry: per physics step each wheel's measured travel gets its scale error and
//! a random error with variance proportional to the distance rolled; the steps are dead-reckoned
//! into the increment since the last frame, with its covariance propagated to first order.
//! Entry point: [`Odometer`].
//!
//! Model (after Chong & Kleeman 1997, *Accurate odometry and error modelling for a mobile
//! robot*): measured travel `ŝ_w = s_w·(1 + ε_w) + n_w`, `n_w ~ N(0, k²·|s_w|)`; the step is
//! `Δs = (ŝ_L + ŝ_R)/2`, `Δθ = (ŝ_R − ŝ_L)/b̂`, `(Δs·cos(Δθ/2), Δs·sin(Δθ/2), Δθ)` in the robot
//! frame at the start of the step (`b̂` the wheel separation the odometry assumes).

use crate::config::OdometryConfig;
use crate::noise::{standard_normal, SimRng};
use nalgebra::{Matrix2, Matrix3, Matrix3x2};
use smartrob_slam::{OdometryIncrement, Pose2};

/// Accumulates the measured motion since the last frame.
#[derive(Debug, Clone)]
pub struct Odometer {
    cfg: OdometryConfig,
    /// Wheel separation the odometry assumes, metres.
    wheel_separation: f64,
    /// Measured motion since the last frame (the pose now in the robot frame at the last frame).
    delta: Pose2,
    /// Covariance of `delta`.
    covariance: Matrix3<f64>,
}

impl Odometer {
    /// An odometer for a robot with true wheel separation `wheel_separation`.
    #[must_use]
    pub fn new(cfg: OdometryConfig, wheel_separation: f64) -> Self {
        Odometer {
            cfg,
            wheel_separation: wheel_separation * (1.0 + cfg.wheelbase_error),
            delta: Pose2::IDENTITY,
            covariance: Matrix3::zeros(),
        }
    }

    /// Adds one physics step in which the wheels truly rolled `left` and `right` metres.
    pub fn add_step(&mut self, left: f64, right: f64, rng: &mut SimRng) {
        let k = self.cfg.wheel_noise;
        let var_l = k * k * left.abs();
        let var_r = k * k * right.abs();
        let mut meas_l = left * (1.0 + self.cfg.left_scale_error);
        let mut meas_r = right * (1.0 + self.cfg.right_scale_error);
        if var_l > 0.0 {
            meas_l += var_l.sqrt() * standard_normal(rng);
        }
        if var_r > 0.0 {
            meas_r += var_r.sqrt() * standard_normal(rng);
        }
        let b = self.wheel_separation;
        let ds = 0.5 * (meas_l + meas_r);
        let dth = (meas_r - meas_l) / b;
        let (s, c) = (0.5 * dth).sin_cos();
        let step = Pose2::new(ds * c, ds * s, dth);
        // ∂(x, y, θ)/∂(ŝ_L, ŝ_R) of the step.
        let j_wheels = Matrix3x2::new(
            0.5 * c + ds * s / (2.0 * b),
            0.5 * c - ds * s / (2.0 * b),
            0.5 * s - ds * c / (2.0 * b),
            0.5 * s + ds * c / (2.0 * b),
            -1.0 / b,
            1.0 / b,
        );
        let q_step = j_wheels * Matrix2::new(var_l, 0.0, 0.0, var_r) * j_wheels.transpose();
        let (j1, j2) = self.delta.compose_jacobians(step);
        let p = j1 * self.covariance * j1.transpose() + j2 * q_step * j2.transpose();
        self.covariance = 0.5 * (p + p.transpose());
        self.delta = self.delta.compose(step);
    }

    /// The increment since the last call (stamped `timestamp`), and a fresh start.
    pub fn take(&mut self, timestamp: f64) -> OdometryIncrement {
        let inc = OdometryIncrement { timestamp, delta: self.delta, covariance: self.covariance };
        self.delta = Pose2::IDENTITY;
        self.covariance = Matrix3::zeros();
        inc
    }
}
