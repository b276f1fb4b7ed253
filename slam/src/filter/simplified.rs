//! The paper's simplified EKF: the robot pose has its own 3×3 covariance and every map line its
//! own 2×2; all robot–line and line–line cross-covariances are neglected (SmartROB-2 paper,
//! section on the stochastic map). An update first localises the robot from the matched lines,
//! with the map lines' uncertainty added to the observation noise, then fuses each matched map
//! line with its re-observation moved into the map frame, in model space.
//!
//! Its failure modes are kept on purpose: the same observation is used twice (to localise and
//! to map), correlations are lost, so uncertainties shrink too fast, matching fails and
//! duplicate ("ghost") walls appear. Nothing here patches that.

use super::{observation_model, Estimator, NotPositiveDefinite, Pairing};
use crate::geometry::{wrap_angle, Line, Pose2};
use crate::map::{flip_covariance, line_difference};
use nalgebra::{DMatrix, DVector, Matrix2, Matrix3, Matrix3x2};

/// Robot pose with its covariance, lines each with their own covariance.
#[derive(Debug, Clone)]
pub(crate) struct SimplifiedEkf {
    pose: Pose2,
    p_rr: Matrix3<f64>,
    lines: Vec<(Line, Matrix2<f64>)>,
}

impl SimplifiedEkf {
    /// Robot at the map origin, exactly known; no lines.
    pub fn new() -> Self {
        SimplifiedEkf { pose: Pose2::IDENTITY, p_rr: Matrix3::zeros(), lines: Vec::new() }
    }

    /// A line observed in the robot frame moved into the map frame with the current pose, and
    /// its covariance G_r P_rr G_rᵀ + G_z R G_zᵀ (no cross terms kept).
    fn observation_in_map(&self, observed: Line, noise: &Matrix2<f64>) -> (Line, Matrix2<f64>) {
        let (in_map, jac) = observed.to_parent(self.pose);
        let c = jac.wrt_pose * self.p_rr * jac.wrt_pose.transpose() + jac.wrt_line * noise * jac.wrt_line.transpose();
        (in_map, (c + c.transpose()) * 0.5)
    }
}

/// Normalises a line to r ≥ 0 together with its covariance.
fn normalised(line: Line, c: Matrix2<f64>) -> (Line, Matrix2<f64>) {
    if line.r < 0.0 {
        (Line::new(line.alpha, line.r), flip_covariance(c))
    } else {
        (Line::new(line.alpha, line.r), c)
    }
}

impl Estimator for SimplifiedEkf {
    fn clone_box(&self) -> Box<dyn Estimator> {
        Box::new(self.clone())
    }

    fn predict(&mut self, delta: Pose2, q: &Matrix3<f64>) {
        let (j1, j2) = self.pose.compose_jacobians(delta);
        self.pose = self.pose.compose(delta);
        let p = j1 * self.p_rr * j1.transpose() + j2 * q * j2.transpose();
        self.p_rr = (p + p.transpose()) * 0.5;
    }

    fn pose(&self) -> Pose2 {
        self.pose
    }

    fn pose_covariance(&self) -> Matrix3<f64> {
        self.p_rr
    }

    fn num_lines(&self) -> usize {
        self.lines.len()
    }

    fn line(&self, slot: usize) -> Line {
        self.lines[slot].0
    }

    fn line_covariance(&self, slot: usize) -> Matrix2<f64> {
        self.lines[slot].1
    }

    fn robot_line_covariance(&self, _slot: usize) -> Matrix3x2<f64> {
        Matrix3x2::zeros()
    }

    fn line_line_covariance(&self, a: usize, b: usize) -> Matrix2<f64> {
        if a == b {
            self.lines[a].1
        } else {
            Matrix2::zeros()
        }
    }

    fn update(&mut self, pairings: &[Pairing]) -> Result<(), NotPositiveDefinite> {
        if pairings.is_empty() {
            return Ok(());
        }
        // 1. Localisation: the robot alone, map-line uncertainty as extra observation noise
        //    R' = R + H_l C_l H_lᵀ (stacked, block diagonal), Joseph-form covariance update.
        let d = 2 * pairings.len();
        let mut h = DMatrix::<f64>::zeros(d, 3);
        let mut r = DMatrix::<f64>::zeros(d, d);
        let mut nu = DVector::<f64>::zeros(d);
        for (a, pair) in pairings.iter().enumerate() {
            let (line, c_line) = self.lines[pair.slot];
            let m = observation_model(self.pose, line, pair.observed, pair.noise);
            h.fixed_view_mut::<2, 3>(2 * a, 0).copy_from(&m.h_pose);
            let extra = m.noise + m.h_line * c_line * m.h_line.transpose();
            r.fixed_view_mut::<2, 2>(2 * a, 2 * a).copy_from(&extra);
            nu.fixed_rows_mut::<2>(2 * a).copy_from(&m.innovation);
        }
        let p = DMatrix::<f64>::from_column_slice(3, 3, self.p_rr.as_slice());
        let s = &h * &p * h.transpose() + &r;
        let s = (&s + s.transpose()) * 0.5;
        let chol = s.cholesky().ok_or(NotPositiveDefinite)?;
        // K = P Hᵀ S⁻¹.
        let k = chol.solve(&(&h * &p)).transpose();
        let dx = &k * &nu;
        self.pose = Pose2::new(self.pose.x + dx[0], self.pose.y + dx[1], self.pose.phi + dx[2]);
        let i_kh = DMatrix::<f64>::identity(3, 3) - &k * &h;
        let p_new = &i_kh * &p * i_kh.transpose() + &k * &r * k.transpose();
        let p_new = (&p_new + p_new.transpose()) * 0.5;
        self.p_rr = Matrix3::from_column_slice(p_new.as_slice());

        // 2. Mapping: each matched line fused with its re-observation in the map frame (the
        //    same observation again, with the updated pose): K = C (C + C_z)⁻¹, Joseph form.
        for pair in pairings {
            let (z_map, c_z) = self.observation_in_map(pair.observed, &pair.noise);
            let (line, c) = self.lines[pair.slot];
            let (difference, flipped) = line_difference(line, z_map);
            let c_z = if flipped { flip_covariance(c_z) } else { c_z };
            let innovation = -difference;
            let Some(inv) = (c + c_z).try_inverse() else {
                return Err(NotPositiveDefinite);
            };
            let gain = c * inv;
            let i_k = Matrix2::identity() - gain;
            let fused =
                Line { alpha: wrap_angle(line.alpha + (gain * innovation)[0]), r: line.r + (gain * innovation)[1] };
            let c_new = i_k * c * i_k.transpose() + gain * c_z * gain.transpose();
            self.lines[pair.slot] = normalised(fused, (c_new + c_new.transpose()) * 0.5);
        }
        Ok(())
    }

    fn add_lines(&mut self, observations: &[(Line, Matrix2<f64>)]) {
        for (line, noise) in observations {
            let entry = self.observation_in_map(*line, noise);
            self.lines.push(entry);
        }
    }

    fn remove_line(&mut self, slot: usize) {
        self.lines.remove(slot);
    }

    /// Two lines fused as independent estimates of one wall (information-weighted mean).
    fn merge_lines(&mut self, keep: usize, drop: usize) -> Result<(), NotPositiveDefinite> {
        let (a, ca) = self.lines[keep];
        let (b, cb) = self.lines[drop];
        let (difference, flipped) = line_difference(a, b);
        let cb = if flipped { flip_covariance(cb) } else { cb };
        let inv = (ca + cb).try_inverse().ok_or(NotPositiveDefinite)?;
        let gain = ca * inv;
        let step = gain * (-difference);
        let fused = Line { alpha: wrap_angle(a.alpha + step[0]), r: a.r + step[1] };
        let i_k = Matrix2::identity() - gain;
        let c = i_k * ca * i_k.transpose() + gain * cb * gain.transpose();
        self.lines[keep] = normalised(fused, (c + c.transpose()) * 0.5);
        self.lines.remove(drop);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    /// The localisation step is the robot-only EKF update with the map line's uncertainty added
    /// to the observation noise, and the mapping step the fusion of two independent estimates.
    #[test]
    fn update_follows_the_papers_two_steps() {
        let mut ekf = SimplifiedEkf::new();
        ekf.pose = Pose2::new(0.5, -0.2, 0.3);
        ekf.p_rr = Matrix3::new(4e-3, 1e-3, 2e-4, 1e-3, 3e-3, -1e-4, 2e-4, -1e-4, 1e-3);
        let c_line = Matrix2::new(2e-4, 5e-5, 5e-5, 3e-4);
        ekf.lines.push((Line::new(0.4, 3.0), c_line));
        let r = Matrix2::new(1e-4, 0.0, 0.0, 1e-4);
        let observed = Line::new(0.12, 2.3);
        let (pose0, p0) = (ekf.pose, ekf.p_rr);
        let m = observation_model(pose0, ekf.lines[0].0, observed, r);
        ekf.update(&[Pairing { slot: 0, observed, noise: r }]).unwrap();

        let r_loc = m.noise + m.h_line * c_line * m.h_line.transpose();
        let s = m.h_pose * p0 * m.h_pose.transpose() + r_loc;
        let k = p0 * m.h_pose.transpose() * s.try_inverse().unwrap();
        let dx = k * m.innovation;
        let expected = Pose2::new(pose0.x + dx[0], pose0.y + dx[1], pose0.phi + dx[2]);
        assert!((ekf.pose.to_vector() - expected.to_vector()).norm() < 1e-12);
        let p_expected = (Matrix3::identity() - k * m.h_pose) * p0;
        assert!((ekf.p_rr - p_expected).norm() < 1e-12);

        // Mapping: the observation moved into the map with the updated pose, fused.
        let mut reference = SimplifiedEkf::new();
        reference.pose = ekf.pose;
        reference.p_rr = ekf.p_rr;
        let (z_map, c_z) = reference.observation_in_map(observed, &r);
        let (l0, _) = (Line::new(0.4, 3.0), c_line);
        let gain = c_line * (c_line + c_z).try_inverse().unwrap();
        let step = gain * Vector2::new(wrap_angle(z_map.alpha - l0.alpha), z_map.r - l0.r);
        let (line, c) = ekf.lines[0];
        assert!((line.alpha - (l0.alpha + step[0])).abs() < 1e-12);
        assert!((line.r - (l0.r + step[1])).abs() < 1e-12);
        assert!(c.determinant() < c_line.determinant());
        assert_eq!(ekf.robot_line_covariance(0), Matrix3x2::zeros());
    }
}
