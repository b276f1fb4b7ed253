//! Weighted least-squares fit of a line in polar form (α, r) to scan points, with the 2×2 (α, r)
//! covariance propagated to first order from each point's own 2×2 covariance. Entry points:
//! [`fit_line`], [`collinearity_chi2`].
//!
//! The estimator is the weighted orthogonal fit of K. Arras, R. Siegwart, *Feature extraction and
//! scene interpretation for map-based navigation and map building* (SPIE 1997, eqs. 6–7), with the
//! per-point weights of S. Pfister et al., *Weighted line fitting algorithms for mobile robot map
//! building and efficient data representation* (ICRA 2003): each point is weighted by the inverse
//! variance of its distance to the line, which for a range reading is dominated by the range error
//! projected on the line normal. Points may come from different sensors: each carries its own beam
//! direction, so the radial direction of its error is right even when the sensor is not at the
//! robot origin.

use crate::geometry::wrap_angle;
use std::f64::consts::PI;

/// One valid reading turned into a robot-frame point, with what its covariance needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ScanPoint {
    /// Robot-frame position, metres.
    pub x: f64,
    pub y: f64,
    /// Robot-frame unit beam direction from the point's own sensor (the radial error direction).
    pub ux: f64,
    pub uy: f64,
    /// Measured range from the point's own sensor, metres.
    pub range: f64,
    /// Radial variance σ_ρ², m².
    pub var_radial: f64,
    /// Tangential variance (ρ·σ_θ)², m².
    pub var_tangential: f64,
    /// Index of the scan in the set.
    pub scan: u32,
    /// Beam index in its scan.
    pub beam: u32,
}

impl ScanPoint {
    /// Variance of the point's displacement along the unit normal (nx, ny): nᵀ C n with
    /// C = σ_ρ² u uᵀ + (ρσ_θ)² u⊥ u⊥ᵀ, floored so that a reading at grazing incidence cannot take
    /// all the weight (the floor only changes the weights; the propagated covariance stays exact).
    #[inline]
    pub fn normal_variance(&self, nx: f64, ny: f64) -> f64 {
        let c = nx * self.ux + ny * self.uy;
        let c2 = c * c;
        let total = self.var_radial + self.var_tangential;
        (self.var_radial * c2 + self.var_tangential * (1.0 - c2))
            .max(MIN_NORMAL_VARIANCE_RATIO * total)
            .max(MIN_NORMAL_VARIANCE)
    }
}

/// Smallest normal variance relative to the point's total variance (a reading at grazing
/// incidence gets at most 100× the weight of one seen head-on).
const MIN_NORMAL_VARIANCE_RATIO: f64 = 0.01;
/// Absolute floor on a point's normal variance, m² (keeps σ = 0 scans finite).
const MIN_NORMAL_VARIANCE: f64 = 1e-14;

/// A fitted line with its covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LineFit {
    /// Normal direction, radians in (-π, π].
    pub alpha: f64,
    /// Distance from the robot origin, metres, ≥ 0.
    pub r: f64,
    /// Covariance entries (σ_αα, σ_αr, σ_rr).
    pub cov: [f64; 3],
    /// Unit normal (cos α, sin α).
    pub nx: f64,
    pub ny: f64,
}

impl LineFit {
    /// The foot of the perpendicular from (x, y) onto the line.
    #[inline]
    pub fn project(&self, x: f64, y: f64) -> (f64, f64) {
        let d = self.nx * x + self.ny * y - self.r;
        (x - d * self.nx, y - d * self.ny)
    }
}

/// Weighted least-squares line through `points` with its first-order (α, r) covariance; `None`
/// when there are fewer than two points or the points do not define a direction (all coincide).
///
/// Fit (Arras & Siegwart 1997, eq. 6–7): with weights wᵢ, weighted mean p̄ and centred scatter
/// M = Σ wᵢ (pᵢ − p̄)(pᵢ − p̄)ᵀ, α = ½·atan2(−2M_xy, M_yy − M_xx) and r = (cos α, sin α)·p̄
/// (flipped to r ≥ 0). Weights wᵢ = 1 / (n₀ᵀ Cᵢ n₀) use the normal n₀ of the chord through the
/// first and last point (Pfister et al. 2003, eq. 14, with the chord as the initial guess).
///
/// Covariance: C_αr = Σᵢ Jᵢ Cᵢ Jᵢᵀ with Jᵢ = ∂(α, r)/∂pᵢ from the implicit-function theorem on
/// the normal equation G(α) = Σ wᵢ dᵢ eᵢ = 0 (dᵢ, eᵢ the normal and tangential offsets of pᵢ
/// from p̄): ∂α/∂pᵢ = −wᵢ (eᵢ n + dᵢ t) / R with R = Σ wᵢ (eᵢ² − dᵢ²) = √((M_xx − M_yy)² + 4M_xy²),
/// and ∂r/∂pᵢ = (wᵢ / W) n + (t·p̄) ∂α/∂pᵢ. Weights are held fixed in the derivative.
pub(crate) fn fit_line(points: &[ScanPoint]) -> Option<LineFit> {
    let (first, last) = (points.first()?, points.last()?);
    if points.len() < 2 {
        return None;
    }
    let (dx, dy) = (last.x - first.x, last.y - first.y);
    let chord2 = dx * dx + dy * dy;
    let (n0x, n0y) = if chord2 > 1e-18 {
        let inv = 1.0 / chord2.sqrt();
        (-dy * inv, dx * inv)
    } else {
        // No usable chord: weight as if seen head-on along the first beam.
        (first.ux, first.uy)
    };

    // Pass 1: weighted moments about the first point (shifted for numerical stability).
    let (ox, oy) = (first.x, first.y);
    let (mut w_sum, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for p in points {
        let w = 1.0 / p.normal_variance(n0x, n0y);
        let (qx, qy) = (p.x - ox, p.y - oy);
        let (wx, wy) = (w * qx, w * qy);
        w_sum += w;
        sx += wx;
        sy += wy;
        sxx += wx * qx;
        syy += wy * qy;
        sxy += wx * qy;
    }
    let (mx, my) = (sx / w_sum, sy / w_sum);
    let m_xx = sxx - sx * mx;
    let m_yy = syy - sy * my;
    let m_xy = sxy - sx * my;
    // R = λ_max − λ_min of M: the curvature of the objective in α. Zero when all points coincide
    // (or are spread isotropically, which no line explains).
    let spread = (m_xx - m_yy).hypot(2.0 * m_xy);
    if !spread.is_finite() || spread <= 1e-12 * (m_xx + m_yy) || spread <= 1e-300 {
        return None;
    }
    let mut alpha = 0.5 * (-2.0 * m_xy).atan2(m_yy - m_xx);
    let (mut s, mut c) = alpha.sin_cos();
    let (cx, cy) = (ox + mx, oy + my);
    let mut r = c * cx + s * cy;
    if r < 0.0 {
        r = -r;
        alpha += PI;
        s = -s;
        c = -c;
    }
    alpha = wrap_angle(alpha);
    let (tx, ty) = (-s, c);
    let m_t = tx * cx + ty * cy;

    // Pass 2: first-order propagation of each point's covariance.
    let inv_spread = 1.0 / spread;
    let inv_w = 1.0 / w_sum;
    let (mut s_gg, mut s_gh, mut s_hh) = (0.0, 0.0, 0.0);
    for p in points {
        let w = 1.0 / p.normal_variance(n0x, n0y);
        let (qx, qy) = (p.x - cx, p.y - cy);
        let d = c * qx + s * qy;
        let e = tx * qx + ty * qy;
        // Beam direction u and its normal u⊥ in the (n, t) basis: n·u⊥ = −t·u, t·u⊥ = n·u.
        let nu = c * p.ux + s * p.uy;
        let tu = tx * p.ux + ty * p.uy;
        let k = w * inv_spread;
        let g_u = -k * (e * nu + d * tu);
        let g_v = -k * (d * nu - e * tu);
        let h = w * inv_w;
        let h_u = h * nu;
        let h_v = -h * tu;
        s_gg += p.var_radial * g_u * g_u + p.var_tangential * g_v * g_v;
        s_gh += p.var_radial * g_u * h_u + p.var_tangential * g_v * h_v;
        s_hh += p.var_radial * h_u * h_u + p.var_tangential * h_v * h_v;
    }
    let cov = [s_gg, s_gh + m_t * s_gg, s_hh + 2.0 * m_t * s_gh + m_t * m_t * s_gg];
    Some(LineFit { alpha, r, cov, nx: c, ny: s })
}

/// The χ² statistic (2 dof) of the hypothesis that two independently fitted lines are the same:
/// Δᵀ (C₁ + C₂)⁻¹ Δ with Δ = (wrapped Δα, Δr). A line near the origin may come out with its
/// normal flipped; the second line is then compared in its (α + π, −r) form. `INFINITY` when the
/// summed covariance is singular.
pub(crate) fn collinearity_chi2(a: &LineFit, b: &LineFit) -> f64 {
    let mut d_alpha = wrap_angle(a.alpha - b.alpha);
    let mut d_r = a.r - b.r;
    let mut b_ar = b.cov[1];
    if d_alpha.abs() > 0.5 * PI {
        d_alpha = wrap_angle(d_alpha - PI);
        d_r = a.r + b.r;
        b_ar = -b_ar;
    }
    let s_aa = a.cov[0] + b.cov[0];
    let s_ar = a.cov[1] + b_ar;
    let s_rr = a.cov[2] + b.cov[2];
    let det = s_aa * s_rr - s_ar * s_ar;
    if !det.is_finite() || det <= 0.0 {
        return f64::INFINITY;
    }
    (s_rr * d_alpha * d_alpha - 2.0 * s_ar * d_alpha * d_r + s_aa * d_r * d_r) / det
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(x: f64, y: f64, sensor: (f64, f64), var_radial: f64, var_tangential: f64) -> ScanPoint {
        let (dx, dy) = (x - sensor.0, y - sensor.1);
        let range = dx.hypot(dy);
        ScanPoint { x, y, ux: dx / range, uy: dy / range, range, var_radial, var_tangential, scan: 0, beam: 0 }
    }

    #[test]
    fn exact_points_give_the_true_line() {
        // Line x·cos(2.0) + y·sin(2.0) = 1.5.
        let (alpha, r) = (2.0_f64, 1.5_f64);
        let (n, t) = ((alpha.cos(), alpha.sin()), (-alpha.sin(), alpha.cos()));
        let pts: Vec<_> = (0..7)
            .map(|i| {
                let s = -0.8 + 0.3 * f64::from(i);
                point(r * n.0 + s * t.0, r * n.1 + s * t.1, (0.2, 0.0), 1e-4, 1e-6)
            })
            .collect();
        let fit = fit_line(&pts).expect("fit");
        assert!((wrap_angle(fit.alpha - alpha)).abs() < 1e-12, "{}", fit.alpha);
        assert!((fit.r - r).abs() < 1e-12, "{}", fit.r);
        assert!(fit.cov[0] > 0.0 && fit.cov[2] > 0.0);
        assert!(fit.cov[0] * fit.cov[2] >= fit.cov[1] * fit.cov[1]);
    }

    /// The analytic Jacobian behind the covariance matches finite differences of the fit. With
    /// isotropic point covariances the weights do not depend on the chord, so the derivative
    /// with weights held fixed is the exact one.
    #[test]
    fn covariance_matches_finite_difference_propagation() {
        let sensor = (-0.3, 0.1);
        let var = 4e-4;
        let base: Vec<ScanPoint> = [(2.0, -1.0), (2.05, -0.5), (1.98, 0.1), (2.03, 0.6), (1.97, 1.2), (2.01, 1.5)]
            .iter()
            .map(|&(x, y)| point(x, y, sensor, var, var))
            .collect();
        let fit = fit_line(&base).unwrap();
        let h = 1e-7;
        let mut cov = [0.0; 3];
        for i in 0..base.len() {
            for axis in 0..2 {
                let mut plus = base.clone();
                let mut minus = base.clone();
                if axis == 0 {
                    plus[i].x += h;
                    minus[i].x -= h;
                } else {
                    plus[i].y += h;
                    minus[i].y -= h;
                }
                let (fp, fm) = (fit_line(&plus).unwrap(), fit_line(&minus).unwrap());
                let da = wrap_angle(fp.alpha - fm.alpha) / (2.0 * h);
                let dr = (fp.r - fm.r) / (2.0 * h);
                cov[0] += var * da * da;
                cov[1] += var * da * dr;
                cov[2] += var * dr * dr;
            }
        }
        let scale = fit.cov[0].abs().max(fit.cov[2].abs());
        for (k, (numeric, analytic)) in cov.iter().zip(fit.cov).enumerate() {
            assert!(
                (numeric - analytic).abs() < 1e-6 * scale,
                "entry {k}: finite differences {numeric} vs analytic {analytic}"
            );
        }
    }

    #[test]
    fn coincident_points_have_no_line() {
        let p = point(1.0, 1.0, (0.0, 0.0), 1e-4, 0.0);
        assert!(fit_line(&[p, p, p]).is_none());
        assert!(fit_line(&[p]).is_none());
        assert!(fit_line(&[]).is_none());
    }

    #[test]
    fn collinearity_handles_flipped_normals() {
        let a = LineFit { alpha: 0.5 * PI, r: 0.01, cov: [1e-4, 0.0, 1e-4], nx: 0.0, ny: 1.0 };
        // The same line seen with the opposite normal: (α + π, −r) ≈ (−π/2, 0.01 − 0.02).
        let b = LineFit { alpha: -0.5 * PI + 0.001, r: 0.0, ..a };
        assert!(collinearity_chi2(&a, &b) < 9.0);
        let c = LineFit { alpha: 0.0, ..a };
        assert!(collinearity_chi2(&a, &c) > 1e3);
    }
}
