//! Data association of observed lines with map lines: the individual χ² gate on the (α, r)
//! innovation, nearest neighbour ([`nearest_neighbour`]) and joint compatibility branch and bound
//! ([`jcbb`], J. Neira & J. D. Tardós, *Data association in stochastic mapping using the joint
//! compatibility test*, IEEE T-RA 17(6), 2001), and χ² quantiles ([`chi2_quantile`]).
//!
//! The filters build one [`Candidate`] per individually compatible (observation, map line) pair;
//! JCBB asks a [`JointCovariance`] for the cross terms that make the joint test stronger than the
//! individual one.

use nalgebra::{DMatrix, DVector, Matrix2, Matrix2x3, Matrix3, Matrix3x2, Vector2};

/// One individually compatible pairing of an observation with a map line, with everything the
/// joint test needs: the innovation, the measurement Jacobians and the noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// The map line's slot in the filter state (not a [`crate::map::LineId`]).
    pub slot: usize,
    /// Innovation ν = z − h(x̂): (rad, m).
    pub innovation: Vector2<f64>,
    /// ∂h/∂(robot pose), 2×3.
    pub h_pose: Matrix2x3<f64>,
    /// ∂h/∂(map line), 2×2.
    pub h_line: Matrix2<f64>,
    /// Observation noise R (already in the sign convention of the innovation).
    pub noise: Matrix2<f64>,
    /// Individual innovation covariance S = H P Hᵀ + R.
    pub covariance: Matrix2<f64>,
    /// Normalised innovation squared νᵀ S⁻¹ ν (the Mahalanobis distance squared).
    pub nis: f64,
}

/// The state covariance blocks the joint compatibility test needs.
pub trait JointCovariance {
    /// P_rr, the robot pose covariance.
    fn pose_covariance(&self) -> Matrix3<f64>;
    /// P_r,j, the cross-covariance of the robot pose and map line `slot` (zero in the
    /// simplified filter).
    fn robot_line_covariance(&self, slot: usize) -> Matrix3x2<f64>;
    /// P_a,b, the covariance between map lines `a` and `b` (their own covariance when a = b;
    /// zero between different lines in the simplified filter).
    fn line_line_covariance(&self, a: usize, b: usize) -> Matrix2<f64>;
}

/// Nearest neighbour: each observation takes its individually compatible candidate with the
/// smallest NIS (`candidates[i]` must be sorted by increasing NIS). Several observations may take
/// one map line: the two visible pieces of an occluded wall are one feature.
#[must_use]
pub fn nearest_neighbour(candidates: &[Vec<Candidate>]) -> Vec<Option<usize>> {
    candidates.iter().map(|c| c.first().map(|_| 0)).collect()
}

/// Outcome of [`jcbb`].
#[derive(Debug, Clone, PartialEq)]
pub struct JcbbResult {
    /// For each observation, the index into its candidate list that was chosen, or `None`.
    pub choice: Vec<Option<usize>>,
    /// Joint NIS of the chosen hypothesis (0 when it pairs nothing).
    pub joint_nis: f64,
    /// Nodes of the interpretation tree that were visited.
    pub nodes: usize,
    /// True when the node budget ran out before the search finished (the best hypothesis found
    /// so far is returned).
    pub exhausted: bool,
}

/// Joint compatibility branch and bound (Neira & Tardós 2001, section III): the hypothesis
/// pairing the most observations whose joint innovation passes the χ² gate with 2k degrees of
/// freedom (`gate(k)` gives the threshold for k pairings); among those with as many pairings
/// the first found in NIS order, replaced by one with a smaller joint NIS when the search meets
/// it. `candidates[i]` must be sorted by increasing individual NIS. Several observations may
/// pair with one map line. The search visits at most `node_budget` nodes.
pub fn jcbb(
    candidates: &[Vec<Candidate>],
    covariance: &dyn JointCovariance,
    gate: &dyn Fn(usize) -> f64,
    node_budget: usize,
) -> JcbbResult {
    let m = candidates.len();
    // Observations with at least one candidate after index i (for the bound).
    let mut remaining = vec![0usize; m + 1];
    for i in (0..m).rev() {
        remaining[i] = remaining[i + 1] + usize::from(!candidates[i].is_empty());
    }
    let most_pairings = remaining[0];
    let mut search = Search {
        candidates,
        gate,
        remaining,
        current: vec![None; m],
        best: vec![None; m],
        best_pairs: 0,
        best_nis: 0.0,
        nodes: 0,
        budget: node_budget.max(1),
        joint: IncrementalJoint::with_capacity(covariance, most_pairings),
    };
    search.descend(0, 0, 0.0);
    JcbbResult {
        choice: search.best,
        joint_nis: search.best_nis,
        nodes: search.nodes,
        exhausted: search.nodes >= search.budget,
    }
}

struct Search<'a> {
    candidates: &'a [Vec<Candidate>],
    gate: &'a dyn Fn(usize) -> f64,
    remaining: Vec<usize>,
    current: Vec<Option<usize>>,
    best: Vec<Option<usize>>,
    best_pairs: usize,
    best_nis: f64,
    nodes: usize,
    budget: usize,
    joint: IncrementalJoint<'a>,
}

/// The Cholesky factor L of the joint innovation covariance of the current hypothesis and
/// w = L⁻¹ν, grown by two rows per added pairing (block Cholesky), so that the joint NIS |w|²
/// of each child node costs O(k²) instead of a fresh O(k³) factorisation. No allocation per
/// node: L is one packed buffer and the scratch is reused; each chosen pairing keeps its
/// robot–line covariance, so a push asks the filter for one P_r,j and k line–line blocks.
struct IncrementalJoint<'a> {
    covariance: &'a dyn JointCovariance,
    p_rr: Matrix3<f64>,
    /// The chosen pairings with their P_r,j.
    chosen: Vec<(&'a Candidate, Matrix3x2<f64>)>,
    /// Row r of L holds its r + 1 entries on and left of the diagonal, rows packed one after
    /// the other (row r starts at r(r + 1)/2).
    l: Vec<f64>,
    w: Vec<f64>,
    /// Scratch: X = L⁻¹B, one [column 0, column 1] pair per row of L.
    x: Vec<[f64; 2]>,
}

impl<'a> IncrementalJoint<'a> {
    #[cfg(test)]
    fn new(covariance: &'a dyn JointCovariance) -> Self {
        IncrementalJoint {
            covariance,
            p_rr: covariance.pose_covariance(),
            chosen: Vec::new(),
            l: Vec::new(),
            w: Vec::new(),
            x: Vec::new(),
        }
    }

    /// Room for `pairings` pairings, so that a search never grows the buffers.
    fn with_capacity(covariance: &'a dyn JointCovariance, pairings: usize) -> Self {
        let rows = 2 * pairings;
        IncrementalJoint {
            covariance,
            p_rr: covariance.pose_covariance(),
            chosen: Vec::with_capacity(pairings),
            l: Vec::with_capacity(rows * (rows + 1) / 2),
            w: Vec::with_capacity(rows),
            x: Vec::with_capacity(rows),
        }
    }

    /// Adds a pairing; returns its contribution to the joint NIS, or `None` (nothing added)
    /// when the joint covariance would not be positive definite.
    fn push(&mut self, c: &'a Candidate) -> Option<f64> {
        let m = self.w.len();
        // B = cross-covariance of the current innovations with the new one (m×2).
        let p_rc = self.covariance.robot_line_covariance(c.slot);
        let x = &mut self.x;
        x.clear();
        for (a, p_ra) in &self.chosen {
            let p_ac = self.covariance.line_line_covariance(a.slot, c.slot);
            let block = cross_block_of(&self.p_rr, a, p_ra, c, &p_rc, &p_ac);
            x.push([block[(0, 0)], block[(0, 1)]]);
            x.push([block[(1, 0)], block[(1, 1)]]);
        }
        // X = L⁻¹ B by forward substitution.
        for r in 0..m {
            let row = &self.l[r * (r + 1) / 2..][..=r];
            let (done, rest) = x.split_at_mut(r);
            for (col, v) in rest[0].iter_mut().enumerate() {
                let mut acc = *v;
                for (lq, xq) in row[..r].iter().zip(done.iter()) {
                    acc -= lq * xq[col];
                }
                *v = acc / row[r];
            }
        }
        // M Mᵀ = C − XᵀX, y = ν − Xᵀ w, z = M⁻¹ y.
        let mut c_schur = c.covariance;
        let mut y = c.innovation;
        for (xr, wr) in x.iter().zip(&self.w) {
            for i in 0..2 {
                y[i] -= xr[i] * wr;
                for j in 0..2 {
                    c_schur[(i, j)] -= xr[i] * xr[j];
                }
            }
        }
        let m00 = c_schur[(0, 0)];
        if m00.is_nan() || m00 <= 0.0 {
            return None;
        }
        let m00 = m00.sqrt();
        let m10 = 0.5 * (c_schur[(1, 0)] + c_schur[(0, 1)]) / m00;
        let m11 = c_schur[(1, 1)] - m10 * m10;
        if m11.is_nan() || m11 <= 0.0 {
            return None;
        }
        let m11 = m11.sqrt();
        let z0 = y[0] / m00;
        let z1 = (y[1] - m10 * z0) / m11;
        self.l.extend(x.iter().map(|r| r[0]));
        self.l.push(m00);
        self.l.extend(x.iter().map(|r| r[1]));
        self.l.push(m10);
        self.l.push(m11);
        self.w.push(z0);
        self.w.push(z1);
        self.chosen.push((c, p_rc));
        Some(z0 * z0 + z1 * z1)
    }

    fn pop(&mut self) {
        // The last two rows hold n − 1 and n entries (n = rows before the pop).
        let n = self.w.len();
        self.l.truncate(self.l.len() - (2 * n - 1));
        self.w.truncate(n - 2);
        self.chosen.pop();
    }
}

/// The joint innovation covariance block between two pairings (a ≠ b as pairings; they may
/// name the same map line).
fn cross_block(covariance: &dyn JointCovariance, p_rr: &Matrix3<f64>, a: &Candidate, b: &Candidate) -> Matrix2<f64> {
    let p_ra = covariance.robot_line_covariance(a.slot);
    let p_rb = covariance.robot_line_covariance(b.slot);
    let p_ab = covariance.line_line_covariance(a.slot, b.slot);
    cross_block_of(p_rr, a, &p_ra, b, &p_rb, &p_ab)
}

/// [`cross_block`] from the covariance blocks: H_a P H_bᵀ with H sparse (robot and own line).
fn cross_block_of(
    p_rr: &Matrix3<f64>,
    a: &Candidate,
    p_ra: &Matrix3x2<f64>,
    b: &Candidate,
    p_rb: &Matrix3x2<f64>,
    p_ab: &Matrix2<f64>,
) -> Matrix2<f64> {
    a.h_pose * p_rr * b.h_pose.transpose()
        + a.h_pose * p_rb * b.h_line.transpose()
        + a.h_line * p_ra.transpose() * b.h_pose.transpose()
        + a.h_line * p_ab * b.h_line.transpose()
}

impl Search<'_> {
    fn descend(&mut self, i: usize, pairs: usize, nis: f64) {
        if self.nodes >= self.budget {
            return;
        }
        self.nodes += 1;
        if i == self.candidates.len() {
            if pairs > self.best_pairs || (pairs == self.best_pairs && nis < self.best_nis) {
                self.best.clone_from(&self.current);
                self.best_pairs = pairs;
                self.best_nis = nis;
            }
            return;
        }
        let candidates = self.candidates;
        for (k, candidate) in candidates[i].iter().enumerate() {
            if let Some(added) = self.joint.push(candidate) {
                let joint = nis + added;
                if joint <= (self.gate)(pairs + 1) {
                    self.current[i] = Some(k);
                    self.descend(i + 1, pairs + 1, joint);
                    self.current[i] = None;
                }
                self.joint.pop();
            }
        }
        // The star branch: observation i left unpaired, explored only if it can still win (the
        // joint NIS of a hypothesis never decreases as pairings are added).
        let reachable = pairs + self.remaining[i + 1];
        if reachable > self.best_pairs || (reachable == self.best_pairs && self.best_pairs > 0 && nis < self.best_nis) {
            self.descend(i + 1, pairs, nis);
        }
    }
}

/// Joint NIS νᵀ S⁻¹ ν of a set of pairings, with S the full joint innovation covariance
/// (cross terms through the shared robot pose and the map-line correlations). `None` when S is
/// not positive definite.
#[must_use]
pub fn joint_nis(chosen: &[&Candidate], covariance: &dyn JointCovariance) -> Option<f64> {
    let k = chosen.len();
    if k == 0 {
        return Some(0.0);
    }
    let p_rr = covariance.pose_covariance();
    let mut s = DMatrix::<f64>::zeros(2 * k, 2 * k);
    let mut nu = DVector::<f64>::zeros(2 * k);
    for (a, ca) in chosen.iter().enumerate() {
        nu.fixed_rows_mut::<2>(2 * a).copy_from(&ca.innovation);
        for (b, cb) in chosen.iter().enumerate().skip(a) {
            let block = if a == b { ca.covariance } else { cross_block(covariance, &p_rr, ca, cb) };
            s.fixed_view_mut::<2, 2>(2 * a, 2 * b).copy_from(&block);
            s.fixed_view_mut::<2, 2>(2 * b, 2 * a).copy_from(&block.transpose());
        }
    }
    let chol = s.cholesky()?;
    let w = chol.l().solve_lower_triangular(&nu)?;
    Some(w.norm_squared())
}

/// The p-quantile of the χ² distribution with `dof` degrees of freedom: the gate threshold for a
/// test at probability `p` (e.g. 9.21 for dof = 2, p = 0.99). Returns NaN for `dof` = 0 or `p`
/// outside (0, 1). Solved by bisection on the regularised lower incomplete gamma function.
#[must_use]
pub fn chi2_quantile(dof: usize, p: f64) -> f64 {
    if dof == 0 || p.is_nan() || p <= 0.0 || p >= 1.0 {
        return f64::NAN;
    }
    let a = dof as f64 / 2.0;
    let cdf = |x: f64| regularized_gamma_p(a, x / 2.0);
    let mut hi = (dof as f64).max(1.0);
    while cdf(hi) < p {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// ln Γ(x) for x > 0 (Lanczos approximation, g = 7, n = 9).
fn ln_gamma(x: f64) -> f64 {
    const COEFFS: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut sum = COEFFS[0];
    for (i, c) in COEFFS.iter().enumerate().skip(1) {
        sum += c / (x + i as f64);
    }
    let t = x + 7.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The regularised lower incomplete gamma function P(a, x) (series for x < a + 1, Lentz's
/// continued fraction otherwise).
fn regularized_gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let ln_prefactor = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        let mut term = 1.0 / a;
        let mut sum = term;
        let mut n = a;
        for _ in 0..1000 {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (sum.ln() + ln_prefactor).exp().min(1.0)
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (1.0 - (ln_prefactor.exp() * h)).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn chi2_quantiles_match_tables() {
        // Closed form for 2 dof: −2 ln(1 − p).
        for p in [0.5, 0.9, 0.95, 0.99, 0.999] {
            assert_relative_eq!(chi2_quantile(2, p), -2.0 * (1.0 - p).ln(), epsilon = 1e-9);
        }
        // Table values.
        assert_relative_eq!(chi2_quantile(1, 0.95), 3.841_458_820_694_124, epsilon = 1e-8);
        assert_relative_eq!(chi2_quantile(3, 0.975), 9.348_403_604_496_145, epsilon = 1e-8);
        assert_relative_eq!(chi2_quantile(3, 0.025), 0.215_795_282_623_280_1, epsilon = 1e-8);
        assert_relative_eq!(chi2_quantile(20, 0.99), 37.566_234_786_625_02, epsilon = 1e-7);
        assert!(chi2_quantile(0, 0.5).is_nan());
        assert!(chi2_quantile(2, 1.0).is_nan());
    }

    /// A robot with an uncertain heading sees two parallel walls; one observation fits either
    /// wall individually, but only one assignment is consistent with the other observation.
    struct Blocks {
        p_rr: Matrix3<f64>,
    }

    impl JointCovariance for Blocks {
        fn pose_covariance(&self) -> Matrix3<f64> {
            self.p_rr
        }
        fn robot_line_covariance(&self, _slot: usize) -> Matrix3x2<f64> {
            Matrix3x2::zeros()
        }
        fn line_line_covariance(&self, a: usize, b: usize) -> Matrix2<f64> {
            if a == b {
                Matrix2::from_diagonal(&Vector2::new(1e-6, 1e-6))
            } else {
                Matrix2::zeros()
            }
        }
    }

    fn candidate(slot: usize, innovation: Vector2<f64>, p: &Blocks) -> Candidate {
        // Observation of a line: h depends on x (through r) and φ (through α).
        let h_pose = Matrix2x3::new(0.0, 0.0, -1.0, -1.0, 0.0, 0.0);
        let h_line = Matrix2::identity();
        let noise = Matrix2::from_diagonal(&Vector2::new(1e-4, 1e-4));
        let covariance: Matrix2<f64> = h_pose * p.p_rr * h_pose.transpose()
            + h_line * p.line_line_covariance(slot, slot) * h_line.transpose()
            + noise;
        let nis = innovation.dot(&(covariance.try_inverse().unwrap() * innovation));
        Candidate { slot, innovation, h_pose, h_line, noise, covariance, nis }
    }

    #[test]
    fn jcbb_rejects_the_individually_nearest_but_jointly_incompatible_pairing() {
        // x is uncertain (σ = 0.1 m): both observations see the x offset in r. Observation 0 is
        // +0.12 m from line 0 and −0.1 m from line 1; observation 1 is +0.12 m from line 2.
        let blocks = Blocks { p_rr: Matrix3::from_diagonal(&nalgebra::Vector3::new(0.01, 0.01, 1e-6)) };
        let mut c0 =
            vec![candidate(0, Vector2::new(0.0, 0.12), &blocks), candidate(1, Vector2::new(0.0, -0.10), &blocks)];
        c0.sort_by(|a, b| a.nis.total_cmp(&b.nis));
        let c1 = vec![candidate(2, Vector2::new(0.0, 0.12), &blocks)];
        let candidates = vec![c0, c1];
        let nn = nearest_neighbour(&candidates);
        assert_eq!(candidates[0][nn[0].unwrap()].slot, 1, "NN takes the nearer line");
        let gate = |k: usize| chi2_quantile(2 * k, 0.99);
        let result = jcbb(&candidates, &blocks, &gate, 1000);
        assert!(!result.exhausted);
        let slots: Vec<_> = result.choice.iter().enumerate().map(|(i, c)| c.map(|k| candidates[i][k].slot)).collect();
        assert_eq!(slots, vec![Some(0), Some(2)], "nodes {}", result.nodes);
        // Joint NIS of the chosen pair: both innovations explained by one x offset.
        assert!(result.joint_nis < gate(2));
    }

    #[test]
    fn incremental_joint_nis_equals_the_direct_factorisation() {
        let blocks = Blocks { p_rr: Matrix3::new(0.01, 0.002, 0.001, 0.002, 0.02, -0.001, 0.001, -0.001, 0.003) };
        let mut cands = Vec::new();
        for (slot, nu) in [(0, (0.01, 0.05)), (1, (-0.02, 0.1)), (0, (0.005, -0.03)), (2, (0.0, 0.2))] {
            let mut c = candidate(slot, Vector2::new(nu.0, nu.1), &blocks);
            c.h_pose = Matrix2x3::new(0.0, 0.0, -1.0, -(slot as f64).cos(), -(slot as f64).sin(), 0.3);
            c.covariance =
                c.h_pose * blocks.p_rr * c.h_pose.transpose() + blocks.line_line_covariance(slot, slot) + c.noise;
            cands.push(c);
        }
        let mut inc = IncrementalJoint::new(&blocks);
        let mut total = 0.0;
        for k in 0..cands.len() {
            total += inc.push(&cands[k]).unwrap();
            let chosen: Vec<&Candidate> = cands[..=k].iter().collect();
            let direct = joint_nis(&chosen, &blocks).unwrap();
            assert_relative_eq!(total, direct, max_relative = 1e-9);
        }
        inc.pop();
        assert_eq!(inc.w.len(), 6);
        // After a pop the packed factor continues as if the popped pairing was never added.
        inc.pop();
        let replaced = inc.push(&cands[3]).unwrap();
        let chosen: Vec<&Candidate> = vec![&cands[0], &cands[1], &cands[3]];
        let before: f64 = joint_nis(&chosen[..2], &blocks).unwrap();
        assert_relative_eq!(before + replaced, joint_nis(&chosen, &blocks).unwrap(), max_relative = 1e-9);
        assert_eq!(inc.l.len(), 6 * 7 / 2);
    }

    #[test]
    fn jcbb_drops_a_spurious_pairing_and_keeps_the_rest() {
        let blocks = Blocks { p_rr: Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-3, 1e-3, 1e-6)) };
        let good = candidate(0, Vector2::new(0.0, 0.02), &blocks);
        let good2 = candidate(1, Vector2::new(0.0, 0.02), &blocks);
        // Individually inside the gate (the x uncertainty allows it), jointly not with the others.
        let bad = candidate(2, Vector2::new(0.0, -0.09), &blocks);
        assert!(bad.nis < chi2_quantile(2, 0.99), "nis {}", bad.nis);
        let candidates = vec![vec![good], vec![bad], vec![good2]];
        let gate = |k: usize| chi2_quantile(2 * k, 0.99);
        let result = jcbb(&candidates, &blocks, &gate, 1000);
        assert_eq!(result.choice, vec![Some(0), None, Some(0)]);
        let empty: Vec<Vec<Candidate>> = vec![vec![], vec![]];
        let result = jcbb(&empty, &blocks, &gate, 1000);
        assert_eq!(result.choice, vec![None, None]);
    }
}
