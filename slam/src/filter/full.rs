//! The full EKF over the stochastic map (Smith, Self & Cheeseman 1990; Castellanos & Tardós
//! 1999): one state vector x = (robot pose, line₁, …, lineₙ) with its full covariance P, so the
//! robot–line and line–line correlations are kept. Measurement updates exploit the sparsity of H
//! (only the robot block and one line block are non-zero per observation): U = P Hᵀ is formed
//! column pair by column pair from five columns of P, and P is updated with one symmetric
//! rank-2m product P ← P − V Vᵀ with V = U L⁻ᵀ (S = L Lᵀ), never with dense K H P products; P is
//! symmetric entry for entry by construction and explicitly symmetrised every 16 updates.

use super::{observation_model, Estimator, NotPositiveDefinite, Pairing};
use crate::geometry::{wrap_angle, Line, Pose2};
use crate::map::line_difference;
use nalgebra::{DMatrix, DVector, Matrix2, Matrix2x3, Matrix3, Matrix3x2, Vector2};

/// Index of the first state component of line `slot`.
const fn line_index(slot: usize) -> usize {
    3 + 2 * slot
}

/// One two-row block of a stacked measurement: non-zero Jacobian blocks, innovation, noise.
#[derive(Debug, Clone)]
struct SparseRows {
    pose: Option<Matrix2x3<f64>>,
    lines: Vec<(usize, Matrix2<f64>)>,
    innovation: Vector2<f64>,
    noise: Matrix2<f64>,
}

/// Full-covariance EKF state.
#[derive(Debug, Clone)]
pub(crate) struct FullEkf {
    x: DVector<f64>,
    p: DMatrix<f64>,
    /// Updates since the last explicit symmetrisation of P.
    since_symmetrised: u32,
}

/// P is explicitly symmetrised every this many updates. In between it stays symmetric entry for
/// entry by construction: P − V Vᵀ subtracts from (i, j) and (j, i) the same products in the
/// same order (the covariance tests check exact symmetry after every operation).
const SYMMETRISE_EVERY: u32 = 16;

impl FullEkf {
    /// Robot at the map origin, exactly known; no lines.
    pub fn new() -> Self {
        FullEkf { x: DVector::zeros(3), p: DMatrix::zeros(3, 3), since_symmetrised: 0 }
    }

    /// Batch EKF update with stacked sparse measurement rows (Bar-Shalom, Li & Kirubarajan 2001,
    /// eq. 5.2.3-5.2.4 in square-root form): S = H P Hᵀ + R = L Lᵀ, V = P Hᵀ L⁻ᵀ,
    /// x ← x + V L⁻¹ ν, P ← P − V Vᵀ (explicitly symmetrised every [`SYMMETRISE_EVERY`] updates).
    fn update_rows(&mut self, rows: &[SparseRows]) -> Result<(), NotPositiveDefinite> {
        if rows.is_empty() {
            return Ok(());
        }
        let n = self.p.nrows();
        let d = 2 * rows.len();
        // U = P Hᵀ, built from the non-zero column blocks of H only.
        let mut u = DMatrix::<f64>::zeros(n, d);
        for (a, row) in rows.iter().enumerate() {
            let mut ua = u.columns_mut(2 * a, 2);
            if let Some(hp) = row.pose {
                ua.gemm(1.0, &self.p.columns(0, 3), &hp.transpose(), 1.0);
            }
            for (slot, hl) in &row.lines {
                ua.gemm(1.0, &self.p.columns(line_index(*slot), 2), &hl.transpose(), 1.0);
            }
        }
        // S = H U + R, again from the non-zero blocks.
        let mut s = DMatrix::<f64>::zeros(d, d);
        let mut nu = DVector::<f64>::zeros(d);
        for (a, row) in rows.iter().enumerate() {
            nu.fixed_rows_mut::<2>(2 * a).copy_from(&row.innovation);
            for b in 0..rows.len() {
                let mut block = Matrix2::zeros();
                if let Some(hp) = row.pose {
                    block += hp * u.fixed_view::<3, 2>(0, 2 * b);
                }
                for (slot, hl) in &row.lines {
                    block += hl * u.fixed_view::<2, 2>(line_index(*slot), 2 * b);
                }
                if a == b {
                    block += row.noise;
                }
                s.fixed_view_mut::<2, 2>(2 * a, 2 * b).copy_from(&block);
            }
        }
        let s = (&s + s.transpose()) * 0.5;
        let chol = s.cholesky().ok_or(NotPositiveDefinite)?;
        // L⁻¹ is only d×d: V = U L⁻ᵀ is then one matrix product instead of N triangular solves.
        let l = chol.l();
        // Column j of L⁻¹ is zero above row j: solve L₍ⱼ..,ⱼ..₎ x = eⱼ for its lower part only. The
        // rows above add exact zeros in a solve of the whole column, so the bits are the same.
        let mut l_inv = DMatrix::<f64>::identity(d, d);
        for j in 0..d {
            if !l.view_range(j.., j..).solve_lower_triangular_mut(&mut l_inv.view_range_mut(j.., j..j + 1)) {
                return Err(NotPositiveDefinite);
            }
        }
        let mut v = DMatrix::<f64>::zeros(n, d);
        v.gemm(1.0, &u, &l_inv.transpose(), 0.0);
        let w = &l_inv * nu;
        self.x.gemv(1.0, &v, &w, 1.0);
        let vt = v.transpose();
        self.p.gemm(-1.0, &v, &vt, 1.0);
        self.since_symmetrised += 1;
        if self.since_symmetrised >= SYMMETRISE_EVERY {
            symmetrise(&mut self.p);
            self.since_symmetrised = 0;
        }
        self.normalise_state();
        Ok(())
    }

    /// Wraps every angle and flips lines whose r became negative to (α + π, −r), with the sign
    /// of the r row and column of P (the Jacobian of the flip is diag(1, −1)).
    fn normalise_state(&mut self) {
        self.x[2] = wrap_angle(self.x[2]);
        for slot in 0..self.num_lines() {
            let i = line_index(slot);
            if self.x[i + 1] < 0.0 {
                self.x[i] += std::f64::consts::PI;
                self.x[i + 1] = -self.x[i + 1];
                self.p.row_mut(i + 1).neg_mut();
                self.p.column_mut(i + 1).neg_mut();
            }
            self.x[i] = wrap_angle(self.x[i]);
        }
    }
}

/// Makes P exactly symmetric, P ← (P + Pᵀ)/2, walking 32×32 tiles of the column-major storage
/// so that both triangles stay in cache.
fn symmetrise(p: &mut DMatrix<f64>) {
    const TILE: usize = 32;
    let n = p.nrows();
    let data = p.as_mut_slice();
    for jt in (0..n).step_by(TILE) {
        let j_end = (jt + TILE).min(n);
        for it in (jt..n).step_by(TILE) {
            let i_end = (it + TILE).min(n);
            for j in jt..j_end {
                let start = if it == jt { j + 1 } else { it };
                for i in start..i_end {
                    // (i, j) is data[i + j n], (j, i) is data[j + i n].
                    let m = 0.5 * (data[i + j * n] + data[j + i * n]);
                    data[i + j * n] = m;
                    data[j + i * n] = m;
                }
            }
        }
    }
}

impl Estimator for FullEkf {
    fn clone_box(&self) -> Box<dyn Estimator> {
        Box::new(self.clone())
    }

    /// Prediction through the ⊕ Jacobians (Smith, Self & Cheeseman 1990, eq. 6):
    /// P_rr ← J₁ P_rr J₁ᵀ + J₂ Q J₂ᵀ, P_rL ← J₁ P_rL; the lines do not move.
    fn predict(&mut self, delta: Pose2, q: &Matrix3<f64>) {
        let pose = self.pose();
        let (j1, j2) = pose.compose_jacobians(delta);
        let moved = pose.compose(delta);
        self.x[0] = moved.x;
        self.x[1] = moved.y;
        self.x[2] = moved.phi;
        let p_rr: Matrix3<f64> = self.p.fixed_view::<3, 3>(0, 0).into_owned();
        let p_rr = j1 * p_rr * j1.transpose() + j2 * q * j2.transpose();
        let p_rr = (p_rr + p_rr.transpose()) * 0.5;
        self.p.fixed_view_mut::<3, 3>(0, 0).copy_from(&p_rr);
        let n = self.p.nrows();
        if n > 3 {
            let cross = j1 * self.p.view((0, 3), (3, n - 3));
            self.p.view_mut((0, 3), (3, n - 3)).copy_from(&cross);
            self.p.view_mut((3, 0), (n - 3, 3)).copy_from(&cross.transpose());
        }
    }

    fn pose(&self) -> Pose2 {
        Pose2::new(self.x[0], self.x[1], self.x[2])
    }

    fn pose_covariance(&self) -> Matrix3<f64> {
        self.p.fixed_view::<3, 3>(0, 0).into_owned()
    }

    fn num_lines(&self) -> usize {
        (self.x.len() - 3) / 2
    }

    fn line(&self, slot: usize) -> Line {
        let i = line_index(slot);
        Line { alpha: self.x[i], r: self.x[i + 1] }
    }

    fn line_covariance(&self, slot: usize) -> Matrix2<f64> {
        let i = line_index(slot);
        self.p.fixed_view::<2, 2>(i, i).into_owned()
    }

    fn robot_line_covariance(&self, slot: usize) -> Matrix3x2<f64> {
        self.p.fixed_view::<3, 2>(0, line_index(slot)).into_owned()
    }

    fn line_line_covariance(&self, a: usize, b: usize) -> Matrix2<f64> {
        self.p.fixed_view::<2, 2>(line_index(a), line_index(b)).into_owned()
    }

    fn update(&mut self, pairings: &[Pairing]) -> Result<(), NotPositiveDefinite> {
        let pose = self.pose();
        let rows: Vec<SparseRows> = pairings
            .iter()
            .map(|pair| {
                let m = observation_model(pose, self.line(pair.slot), pair.observed, pair.noise);
                SparseRows {
                    pose: Some(m.h_pose),
                    lines: vec![(pair.slot, m.h_line)],
                    innovation: m.innovation,
                    noise: m.noise,
                }
            })
            .collect();
        self.update_rows(&rows)
    }

    /// State augmentation (Castellanos & Tardós 1999, ch. 5): the new line g(x_r, z) = z
    /// moved into the map frame, with P_nn = G_r P_rr G_rᵀ + G_z R G_zᵀ and P_n· = G_r P_r·.
    fn add_lines(&mut self, observations: &[(Line, Matrix2<f64>)]) {
        if observations.is_empty() {
            return;
        }
        let pose = self.pose();
        let n = self.p.nrows();
        let k = observations.len();
        let p_r_all: DMatrix<f64> = self.p.rows(0, 3).into_owned();
        let p_rr = self.pose_covariance();
        let new: Vec<(Line, Matrix2x3<f64>, Matrix2<f64>)> = observations
            .iter()
            .map(|(line, noise)| {
                let (in_map, jac) = line.to_parent(pose);
                let own = jac.wrt_line * noise * jac.wrt_line.transpose();
                (in_map, jac.wrt_pose, own)
            })
            .collect();
        let old = std::mem::replace(&mut self.p, DMatrix::zeros(0, 0));
        self.p = old.resize(n + 2 * k, n + 2 * k, 0.0);
        let old_x = std::mem::replace(&mut self.x, DVector::zeros(0));
        self.x = old_x.resize_vertically(n + 2 * k, 0.0);
        for (a, (line, g_r, own)) in new.iter().enumerate() {
            let ia = n + 2 * a;
            self.x[ia] = line.alpha;
            self.x[ia + 1] = line.r;
            let cross = g_r * &p_r_all; // 2×n
            self.p.view_mut((ia, 0), (2, n)).copy_from(&cross);
            self.p.view_mut((0, ia), (n, 2)).copy_from(&cross.transpose());
            for (b, (_, g_rb, _)) in new.iter().enumerate().take(a + 1) {
                let ib = n + 2 * b;
                let mut block = g_r * p_rr * g_rb.transpose();
                if a == b {
                    block += own;
                    block = (block + block.transpose()) * 0.5;
                }
                self.p.fixed_view_mut::<2, 2>(ia, ib).copy_from(&block);
                self.p.fixed_view_mut::<2, 2>(ib, ia).copy_from(&block.transpose());
            }
        }
    }

    fn remove_line(&mut self, slot: usize) {
        let i = line_index(slot);
        let p = std::mem::replace(&mut self.p, DMatrix::zeros(0, 0));
        self.p = p.remove_rows(i, 2).remove_columns(i, 2);
        let x = std::mem::replace(&mut self.x, DVector::zeros(0));
        self.x = x.remove_rows(i, 2);
    }

    /// Merging as a perfect constraint l_keep − l_drop = 0 (a measurement with H = [I, −F] and
    /// negligible noise, F the flip Jacobian when the two are stored with opposite normals),
    /// which moves every correlated estimate correctly; then `drop` leaves the state.
    fn merge_lines(&mut self, keep: usize, drop: usize) -> Result<(), NotPositiveDefinite> {
        let (difference, flipped) = line_difference(self.line(keep), self.line(drop));
        let f = if flipped { Matrix2::new(-1.0, 0.0, 0.0, 1.0) } else { -Matrix2::identity() };
        let row = SparseRows {
            pose: None,
            lines: vec![(keep, Matrix2::identity()), (drop, f)],
            innovation: -difference,
            noise: Matrix2::identity() * 1e-10,
        };
        self.update_rows(&[row])?;
        self.remove_line(drop);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flipped_merge_jacobian_is_minus_flip() {
        // d = l_keep − flip(l_drop) with flip(α, r) = (α + π, −r): ∂d/∂l_drop = −diag(1, −1).
        let keep = Line::new(0.2, 0.01);
        let drop = Line::new(0.2 + std::f64::consts::PI, 0.03);
        let (d0, flipped) = line_difference(keep, drop);
        assert!(flipped);
        let h = 1e-7;
        let bumped = Line { alpha: drop.alpha, r: drop.r + h };
        let (d1, _) = line_difference(keep, bumped);
        assert!(((d1 - d0) / h - Vector2::new(0.0, 1.0)).norm() < 1e-6);
    }
}

#[cfg(test)]
mod covariance_tests {
    use super::*;

    fn min_eigenvalue(p: &DMatrix<f64>) -> f64 {
        p.clone().symmetric_eigen().eigenvalues.min()
    }

    /// Predictions, augmentations, updates, merges and removals keep P exactly symmetric and
    /// positive semi-definite, and the update shrinks the observed uncertainty.
    #[test]
    fn covariance_stays_symmetric_psd_through_every_operation() {
        let mut ekf = FullEkf::new();
        let q = Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-3, 5e-4, 2e-4));
        let r = Matrix2::new(1e-4, 1e-5, 1e-5, 4e-4);
        let walls = [
            Line::new(0.0, 3.0),
            Line::new(1.57, 2.0),
            Line::new(3.1, 1.0),
            Line::new(-1.6, 2.5),
            Line::new(0.8, 0.02), // close to the map origin: r may cross zero
        ];
        let mut pose_true = Pose2::IDENTITY;
        let check = |ekf: &FullEkf, what: &str| {
            let p = &ekf.p;
            assert_eq!(p, &p.transpose(), "{what}: P not exactly symmetric");
            let min = min_eigenvalue(p);
            assert!(min > -1e-12, "{what}: min eigenvalue {min}");
        };
        ekf.add_lines(&walls.map(|w| (w.to_child(pose_true).0, r)));
        check(&ekf, "augmentation");
        for step in 0..40 {
            let delta = Pose2::new(0.1, 0.02, 0.05 * (step as f64).sin());
            pose_true = pose_true.compose(delta);
            ekf.predict(delta, &q);
            check(&ekf, "prediction");
            let before = ekf.pose_covariance().trace();
            let pairings: Vec<Pairing> = walls
                .iter()
                .enumerate()
                .map(|(slot, w)| Pairing { slot, observed: w.to_child(pose_true).0, noise: r })
                .collect();
            ekf.update(&pairings).unwrap();
            check(&ekf, "update");
            assert!(ekf.pose_covariance().trace() <= before + 1e-15);
        }
        // A duplicate of wall 1 seen now, then merged into the original.
        ekf.add_lines(&[(walls[1].to_child(pose_true).0, r)]);
        let n = ekf.num_lines();
        ekf.merge_lines(1, n - 1).unwrap();
        check(&ekf, "merge");
        assert_eq!(ekf.num_lines(), n - 1);
        ekf.remove_line(0);
        check(&ekf, "removal");
        assert_eq!(ekf.num_lines(), n - 2);
        let err = ekf.pose().between(pose_true);
        assert!(err.x.hypot(err.y) < 0.05, "pose error {err:?}");
    }
}

#[cfg(test)]
mod jacobian_tests {
    use super::*;

    /// A symmetric positive definite matrix with correlations.
    fn spd(n: usize) -> DMatrix<f64> {
        let a = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 11) as f64 * 0.01 - 0.05);
        &a * a.transpose() + DMatrix::identity(n, n) * 1e-3
    }

    /// Central differences of `f` at `x` (angle rows wrapped).
    fn numeric(f: &dyn Fn(&DVector<f64>) -> DVector<f64>, x: &DVector<f64>, angle_rows: &[usize]) -> DMatrix<f64> {
        let h = 1e-6;
        let m = f(x).len();
        let mut j = DMatrix::zeros(m, x.len());
        for k in 0..x.len() {
            let (mut up, mut down) = (x.clone(), x.clone());
            up[k] += h;
            down[k] -= h;
            let (fu, fd) = (f(&up), f(&down));
            for i in 0..m {
                let d = fu[i] - fd[i];
                j[(i, k)] = if angle_rows.contains(&i) { wrap_angle(d) } else { d } / (2.0 * h);
            }
        }
        j
    }

    fn ekf_with(x: DVector<f64>, p: DMatrix<f64>) -> FullEkf {
        FullEkf { x, p, since_symmetrised: 0 }
    }

    /// Prediction equals first-order propagation through numerically differentiated ⊕:
    /// P' = F P Fᵀ + G Q Gᵀ with F = ∂(x ⊕ u, lines)/∂(x, lines), G = ∂/∂u.
    #[test]
    fn prediction_matches_numerical_linearisation() {
        let x = DVector::from_vec(vec![0.4, -0.7, 2.9, 0.3, 2.0, -1.9, 1.2]);
        let p = spd(7);
        let u = Pose2::new(0.3, -0.05, 0.2);
        let q = Matrix3::new(1e-3, 2e-4, 0.0, 2e-4, 5e-4, 1e-5, 0.0, 1e-5, 3e-4);
        let mut ekf = ekf_with(x.clone(), p.clone());
        ekf.predict(u, &q);
        let motion = |s: &DVector<f64>, u: Pose2| {
            let moved = Pose2::new(s[0], s[1], s[2]).compose(u);
            let mut out = s.clone();
            out[0] = moved.x;
            out[1] = moved.y;
            out[2] = moved.phi;
            out
        };
        let f = numeric(&|s| motion(s, u), &x, &[2, 3, 5]);
        let uv = DVector::from_vec(vec![u.x, u.y, u.phi]);
        let g = numeric(&|w| motion(&x, Pose2::new(w[0], w[1], w[2])), &uv, &[2, 3, 5]);
        let q_dyn = DMatrix::from_column_slice(3, 3, q.as_slice());
        let expected = &f * &p * f.transpose() + &g * q_dyn * g.transpose();
        assert!((&ekf.p - &expected).abs().max() < 1e-8, "{}", &ekf.p - &expected);
        let expected_x = motion(&x, u);
        assert!((&ekf.x - expected_x).abs().max() < 1e-12);
    }

    /// Augmentation equals first-order propagation through numerically differentiated
    /// g(x_r, z) = z moved into the map frame.
    #[test]
    fn augmentation_matches_numerical_linearisation() {
        let x = DVector::from_vec(vec![1.0, 0.5, -0.6, 1.0, 3.0]);
        let p = spd(5);
        let z = Line::new(0.7, 1.5);
        let r = Matrix2::new(2e-4, 3e-5, 3e-5, 1e-4);
        let mut ekf = ekf_with(x.clone(), p.clone());
        ekf.add_lines(&[(z, r)]);
        // Stacked input (state, z) with block-diagonal covariance.
        let mut input = DVector::zeros(7);
        input.rows_mut(0, 5).copy_from(&x);
        input[5] = z.alpha;
        input[6] = z.r;
        let mut cov = DMatrix::zeros(7, 7);
        cov.view_mut((0, 0), (5, 5)).copy_from(&p);
        cov.view_mut((5, 5), (2, 2)).copy_from(&DMatrix::from_column_slice(2, 2, r.as_slice()));
        let augment = |s: &DVector<f64>| {
            let pose = Pose2::new(s[0], s[1], s[2]);
            let (line, _) = Line { alpha: s[5], r: s[6] }.to_parent(pose);
            let mut out = DVector::zeros(7);
            out.rows_mut(0, 5).copy_from(&s.rows(0, 5));
            out[5] = line.alpha;
            out[6] = line.r;
            out
        };
        let j = numeric(&augment, &input, &[2, 3, 5]);
        let expected = &j * cov * j.transpose();
        assert!((&ekf.p - &expected).abs().max() < 1e-8, "{}", &ekf.p - &expected);
    }

    /// The sparse batch update equals the textbook dense EKF update
    /// K = P Hᵀ (H P Hᵀ + R)⁻¹, x ← x + K ν, P ← (I − K H) P, with H from numerical
    /// differentiation of the observation model.
    #[test]
    fn sparse_update_matches_dense_textbook_update() {
        let x = DVector::from_vec(vec![0.2, -0.3, 0.4, 0.5, 2.0, 2.0, 1.5, -2.5, 3.0]);
        let p = spd(9);
        let r = Matrix2::new(1e-4, 1e-5, 1e-5, 2e-4);
        let pose = Pose2::new(x[0], x[1], x[2]);
        // Observations of lines 0, 2 and 0 again, slightly off the prediction.
        let slots = [0usize, 2, 0];
        let observed: Vec<Line> = slots
            .iter()
            .enumerate()
            .map(|(k, &slot)| {
                let l = Line { alpha: x[3 + 2 * slot], r: x[4 + 2 * slot] };
                let z = l.to_child(pose).0;
                Line::new(z.alpha + 0.01 * k as f64, z.r - 0.02)
            })
            .collect();
        let h_of = |s: &DVector<f64>| {
            let pose = Pose2::new(s[0], s[1], s[2]);
            let mut out = DVector::zeros(6);
            for (k, &slot) in slots.iter().enumerate() {
                let l = Line { alpha: s[3 + 2 * slot], r: s[4 + 2 * slot] };
                let z = l.to_child(pose).0;
                out[2 * k] = z.alpha;
                out[2 * k + 1] = z.r;
            }
            out
        };
        let h = numeric(&h_of, &x, &[0, 2, 4]);
        let predicted = h_of(&x);
        let nu = DVector::from_fn(6, |i, _| {
            let z = observed[i / 2];
            let d = if i % 2 == 0 { z.alpha - predicted[i] } else { z.r - predicted[i] };
            if i % 2 == 0 {
                wrap_angle(d)
            } else {
                d
            }
        });
        let mut big_r = DMatrix::zeros(6, 6);
        for k in 0..3 {
            big_r.view_mut((2 * k, 2 * k), (2, 2)).copy_from(&DMatrix::from_column_slice(2, 2, r.as_slice()));
        }
        let s = &h * &p * h.transpose() + big_r;
        let k = &p * h.transpose() * s.try_inverse().unwrap();
        let x_expected = &x + &k * nu;
        let p_expected = (DMatrix::identity(9, 9) - &k * &h) * &p;

        let mut ekf = ekf_with(x.clone(), p.clone());
        let pairings: Vec<Pairing> =
            slots.iter().zip(&observed).map(|(&slot, &z)| Pairing { slot, observed: z, noise: r }).collect();
        ekf.update(&pairings).unwrap();
        assert!((&ekf.x - &x_expected).abs().max() < 1e-7, "{}", &ekf.x - &x_expected);
        assert!((&ekf.p - &p_expected).abs().max() < 1e-7, "{}", &ekf.p - &p_expected);
    }
}
