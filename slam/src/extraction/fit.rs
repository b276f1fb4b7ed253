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
    /// Beam index in its scan.
    pub beam: u32,
    /// Index of the scan in the set.
    pub scan: u16,
    /// Breakpoint between this point and the previous valid reading of the same scan.
    pub break_before: bool,
}

impl ScanPoint {
    /// Variance of the point's displacement along the unit normal (nx, ny): nᵀ C n with
    /// C = σ_ρ² u uᵀ + (ρσ_θ)² u⊥ u⊥ᵀ, floored so that a reading at grazing incidence cannot take
    /// all the weight (the floor only changes the weights; the propagated covariance stays exact).
    #[inline]
    pub fn normal_variance(&self, nx: f64, ny: f64) -> f64 {
        self.normal_variance_with::<true>(nx, ny)
    }

    /// [`ScanPoint::normal_variance`], skipping the bearing term when `BEARING` is false (every
    /// scan has σ_θ = 0, the usual case).
    #[inline(always)]
    fn normal_variance_with<const BEARING: bool>(&self, nx: f64, ny: f64) -> f64 {
        let c = nx * self.ux + ny * self.uy;
        let c2 = c * c;
        if BEARING {
            let total = self.var_radial + self.var_tangential;
            (self.var_radial * c2 + self.var_tangential * (1.0 - c2))
                .max(MIN_NORMAL_VARIANCE_RATIO * total)
                .max(MIN_NORMAL_VARIANCE)
        } else {
            (self.var_radial * c2.max(MIN_NORMAL_VARIANCE_RATIO)).max(MIN_NORMAL_VARIANCE)
        }
    }
}

/// Smallest normal variance relative to the point's total variance (a reading at grazing
/// incidence gets at most 100× the weight of one seen head-on).
const MIN_NORMAL_VARIANCE_RATIO: f64 = 0.01;
/// Absolute floor on a point's normal variance, m² (keeps σ = 0 scans finite).
const MIN_NORMAL_VARIANCE: f64 = 1e-14;

/// A fitted line: what later steps need to use it, and to propagate its covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LineFit {
    /// Unit normal (cos α, sin α).
    pub nx: f64,
    pub ny: f64,
    /// Distance from the robot origin, metres, ≥ 0.
    pub r: f64,
    /// The normal the weights were computed with (the chord's).
    weight_nx: f64,
    weight_ny: f64,
    /// Weighted centroid p̄.
    cx: f64,
    cy: f64,
    /// Σ wᵢ.
    w_sum: f64,
    /// R = λ_max − λ_min of the weighted scatter: Σ wᵢ (eᵢ² − dᵢ²).
    spread: f64,
}

impl LineFit {
    /// The foot of the perpendicular from (x, y) onto the line.
    #[inline]
    pub fn project(&self, x: f64, y: f64) -> (f64, f64) {
        let d = self.nx * x + self.ny * y - self.r;
        (x - d * self.nx, y - d * self.ny)
    }

    /// Whether `p`, a point not in the fit, lies on the line: its distance d passes
    /// d² ≤ gate²·(σ_n² + 1/W + e²/R), the point's own normal variance plus that of the line at
    /// the point's abscissa e from the centroid (information form).
    pub fn accepts(&self, p: &ScanPoint, gate2: f64) -> bool {
        let d = self.nx * p.x + self.ny * p.y - self.r;
        let e = -self.ny * (p.x - self.cx) + self.nx * (p.y - self.cy);
        let variance = p.normal_variance(self.nx, self.ny) + 1.0 / self.w_sum + e * e / self.spread;
        d * d <= gate2 * variance
    }

    /// Whether `p`, one of the points of the fit, is an outlier: its externally studentised
    /// residual t² = d² / (σ²(1 − h)) exceeds `gate2`, with σ² = 1/w its normal variance and
    /// h = w·(1/W + e²/R) its leverage (the information form of the line's variance at the
    /// point's abscissa e). With σ known this equals testing the point against the line of the
    /// other points, without refitting. `false` when the point alone fixes the line (h ≥ 1).
    pub fn rejects_own_point(&self, p: &ScanPoint, gate2: f64) -> bool {
        let w = 1.0 / p.normal_variance(self.weight_nx, self.weight_ny);
        let d = self.nx * p.x + self.ny * p.y - self.r;
        let e = -self.ny * (p.x - self.cx) + self.nx * (p.y - self.cy);
        let leverage = w * (1.0 / self.w_sum + e * e / self.spread);
        leverage < 1.0 && d * d * w > gate2 * (1.0 - leverage)
    }

    /// α, radians in (-π, π].
    pub fn alpha(&self) -> f64 {
        self.ny.atan2(self.nx)
    }

    /// t·p̄ with t = (−sin α, cos α): the abscissa of the centroid along the line.
    #[inline]
    fn centroid_abscissa(&self) -> f64 {
        -self.ny * self.cx + self.nx * self.cy
    }

    /// The information-form covariance (σ_αα, σ_αr, σ_rr) = (1/R, m/R, 1/W + m²/R), m = t·p̄:
    /// what [`line_covariance`] gives when each weight is exactly the inverse normal variance and
    /// the points' tangential offsets are neglected. Costs nothing; used for the merge tests.
    pub fn approximate_covariance(&self) -> [f64; 3] {
        let m = self.centroid_abscissa();
        let inv = 1.0 / self.spread;
        [inv, m * inv, 1.0 / self.w_sum + m * m * inv]
    }
}

/// Weighted least-squares line through `points`; `None` when there are fewer than two points or
/// they do not define a direction (all coincide, or spread isotropically).
///
/// Fit (Arras & Siegwart 1997, eq. 6–7): with weights wᵢ, weighted mean p̄ and centred scatter
/// M = Σ wᵢ (pᵢ − p̄)(pᵢ − p̄)ᵀ, α = ½·atan2(−2M_xy, M_yy − M_xx) and r = (cos α, sin α)·p̄
/// (flipped to r ≥ 0). Weights wᵢ = 1 / (n₀ᵀ Cᵢ n₀) use the normal n₀ of the chord through the
/// first and last point (Pfister et al. 2003, eq. 14, with the chord as the initial guess).
/// The normal comes from the half-angle formulas, without trigonometric calls.
/// `bearing_noise` false promises that every point has `var_tangential == 0`.
pub(crate) fn fit_line(points: &[ScanPoint], bearing_noise: bool) -> Option<LineFit> {
    if bearing_noise {
        fit_line_with::<true>(points)
    } else {
        fit_line_with::<false>(points)
    }
}

fn fit_line_with<const BEARING: bool>(points: &[ScanPoint]) -> Option<LineFit> {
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

    // Weighted moments about the first point (shifted for numerical stability).
    let (ox, oy) = (first.x, first.y);
    let (mut w_sum, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for p in points {
        let w = 1.0 / p.normal_variance_with::<BEARING>(n0x, n0y);
        let (qx, qy) = (p.x - ox, p.y - oy);
        let (wx, wy) = (w * qx, w * qy);
        w_sum += w;
        sx += wx;
        sy += wy;
        sxx += wx * qx;
        syy += wy * qy;
        sxy += wx * qy;
    }
    let moments = Moments { w_sum, sx, sy, sxx, syy, sxy };
    line_from_moments(&moments, (ox, oy), (n0x, n0y), 1e-12 * (moments.sxx + moments.syy).max(0.0))
}

/// Weighted sums Σw, Σwx, Σwy, Σwx², Σwy², Σwxy about some origin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Moments {
    w_sum: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    syy: f64,
    sxy: f64,
}

/// The line of weighted moments taken about `origin` (Arras & Siegwart 1997, eq. 6–7); `None`
/// when the centred scatter has no direction (spread ≤ `tolerance`). `weight_normal` is recorded
/// for [`line_covariance`].
fn line_from_moments(
    moments: &Moments,
    origin: (f64, f64),
    weight_normal: (f64, f64),
    tolerance: f64,
) -> Option<LineFit> {
    let Moments { w_sum, sx, sy, sxx, syy, sxy } = *moments;
    if w_sum.is_nan() || w_sum <= 0.0 {
        return None;
    }
    let (ox, oy) = origin;
    let (n0x, n0y) = weight_normal;
    let (mx, my) = (sx / w_sum, sy / w_sum);
    let m_xx = sxx - sx * mx;
    let m_yy = syy - sy * my;
    let m_xy = sxy - sx * my;
    // R = λ_max − λ_min of M: the curvature of the objective in α. Zero when all points coincide
    // (or are spread isotropically, which no line explains).
    let (a, b) = (m_yy - m_xx, -2.0 * m_xy); // R·(cos 2α, sin 2α)
    let spread = (a * a + b * b).sqrt();
    if !spread.is_finite() || spread <= tolerance || spread <= 1e-300 {
        return None;
    }
    // α = ½·atan2(b, a) ∈ (−π/2, π/2]: cos α = √((1 + cos 2α)/2) ≥ 0, sin α from sin 2α.
    let (cos2, sin2) = (a / spread, b / spread);
    let (mut c, mut s) = if cos2 >= 0.0 {
        let c = (0.5 * (1.0 + cos2)).sqrt();
        (c, 0.5 * sin2 / c)
    } else {
        let s = (0.5 * (1.0 - cos2)).sqrt().copysign(sin2);
        let s = if sin2 == 0.0 { 1.0 } else { s };
        (0.5 * sin2 / s, s)
    };
    let (cx, cy) = (ox + mx, oy + my);
    let mut r = c * cx + s * cy;
    if r < 0.0 {
        r = -r;
        c = -c;
        s = -s;
    }
    Some(LineFit { nx: c, ny: s, r, weight_nx: n0x, weight_ny: n0y, cx, cy, w_sum, spread })
}

/// First-order covariance (σ_αα, σ_αr, σ_rr) of `fit` over the same `points`, propagated from
/// each point's own covariance Cᵢ = σ_ρ² uᵢuᵢᵀ + (ρσ_θ)² uᵢ⊥uᵢ⊥ᵀ (uᵢ its beam direction):
/// C_αr = Σᵢ Jᵢ Cᵢ Jᵢᵀ with Jᵢ = ∂(α, r)/∂pᵢ from the implicit-function theorem on the normal
/// equation G(α) = Σ wᵢ dᵢ eᵢ = 0 (dᵢ, eᵢ the normal and tangential offsets of pᵢ from p̄):
/// ∂α/∂pᵢ = −wᵢ (eᵢ n + dᵢ t) / R with R = Σ wᵢ (eᵢ² − dᵢ²) = √((M_xx − M_yy)² + 4M_xy²), and
/// ∂r/∂pᵢ = (wᵢ / W) n + (t·p̄) ∂α/∂pᵢ (Arras & Siegwart 1997, eq. 8–9, here for arbitrary
/// per-point covariances). Weights are held fixed in the derivative.
/// `bearing_noise` false promises that every point has `var_tangential == 0`.
pub(crate) fn line_covariance(points: &[ScanPoint], fit: &LineFit, bearing_noise: bool) -> [f64; 3] {
    if bearing_noise {
        line_covariance_with::<true>(points, fit)
    } else {
        line_covariance_with::<false>(points, fit)
    }
}

fn line_covariance_with<const BEARING: bool>(points: &[ScanPoint], fit: &LineFit) -> [f64; 3] {
    let (c, s) = (fit.nx, fit.ny);
    let (tx, ty) = (-s, c);
    // With xᵤ = e·(n·u) + d·(t·u): σ_ρ²(Jᵢu)(Jᵢu)ᵀ has g = −(w/R)·xᵤ and h = (w/W)·(n·u); the
    // factors 1/R and 1/W come out of the sums (likewise for u⊥ with x_v = d·(n·u) − e·(t·u)).
    let (mut a1, mut a2, mut a3) = (0.0, 0.0, 0.0);
    for p in points {
        let inv = 1.0 / p.normal_variance_with::<BEARING>(fit.weight_nx, fit.weight_ny);
        let w2 = inv * inv;
        let (qx, qy) = (p.x - fit.cx, p.y - fit.cy);
        let d = c * qx + s * qy;
        let e = tx * qx + ty * qy;
        // Beam direction u and its normal u⊥ in the (n, t) basis: n·u⊥ = −t·u, t·u⊥ = n·u.
        let nu = c * p.ux + s * p.uy;
        let tu = tx * p.ux + ty * p.uy;
        let x_u = e * nu + d * tu;
        let a = p.var_radial * w2;
        a1 += a * x_u * x_u;
        a2 -= a * x_u * nu;
        a3 += a * nu * nu;
        if BEARING {
            let x_v = d * nu - e * tu;
            let b = p.var_tangential * w2;
            a1 += b * x_v * x_v;
            a2 += b * x_v * tu;
            a3 += b * tu * tu;
        }
    }
    let (inv_r, inv_w) = (1.0 / fit.spread, 1.0 / fit.w_sum);
    let (s_gg, s_gh, s_hh) = (a1 * inv_r * inv_r, a2 * inv_r * inv_w, a3 * inv_w * inv_w);
    let m_t = fit.centroid_abscissa();
    [s_gg, s_gh + m_t * s_gg, s_hh + 2.0 * m_t * s_gh + m_t * m_t * s_gg]
}

/// The χ² statistic (2 dof) of the hypothesis that two independently fitted lines are the same:
/// Δᵀ (C₁ + C₂)⁻¹ Δ with Δ = (wrapped Δα, Δr), on the approximate covariances. When the normals
/// point opposite ways (a line near the origin) the second line is compared in its (α + π, −r)
/// form. `INFINITY` when the summed covariance is singular.
pub(crate) fn collinearity_chi2(a: &LineFit, b: &LineFit) -> f64 {
    let (ca, cb) = (a.approximate_covariance(), b.approximate_covariance());
    let cross = a.nx * b.ny - a.ny * b.nx; // sin(α_b − α_a)
    let dot = a.nx * b.nx + a.ny * b.ny;
    let (d_alpha, d_r, b_ar) =
        if dot >= 0.0 { (-cross.atan2(dot), a.r - b.r, cb[1]) } else { (-(-cross).atan2(-dot), a.r + b.r, -cb[1]) };
    let s_aa = ca[0] + cb[0];
    let s_ar = ca[1] + b_ar;
    let s_rr = ca[2] + cb[2];
    let det = s_aa * s_rr - s_ar * s_ar;
    if !det.is_finite() || det <= 0.0 {
        return f64::INFINITY;
    }
    (s_rr * d_alpha * d_alpha - 2.0 * s_ar * d_alpha * d_r + s_aa * d_r * d_r) / det
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::wrap_angle;
    use std::f64::consts::PI;

    fn point(x: f64, y: f64, sensor: (f64, f64), var_radial: f64, var_tangential: f64) -> ScanPoint {
        let (dx, dy) = (x - sensor.0, y - sensor.1);
        let range = dx.hypot(dy);
        ScanPoint {
            x,
            y,
            ux: dx / range,
            uy: dy / range,
            range,
            var_radial,
            var_tangential,
            scan: 0,
            beam: 0,
            break_before: false,
        }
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
        let fit = fit_line(&pts, true).expect("fit");
        assert!((wrap_angle(fit.alpha() - alpha)).abs() < 1e-12, "{}", fit.alpha());
        assert!((fit.r - r).abs() < 1e-12, "{}", fit.r);
        let cov = line_covariance(&pts, &fit, true);
        assert!(cov[0] > 0.0 && cov[2] > 0.0);
        assert!(cov[0] * cov[2] >= cov[1] * cov[1]);
        // With negligible tangential noise the information form is nearly the exact one.
        let approx = fit.approximate_covariance();
        for k in 0..3 {
            assert!((approx[k] - cov[k]).abs() <= 0.05 * cov[0].max(cov[2]), "{approx:?} vs {cov:?}");
        }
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
        let fit = fit_line(&base, true).unwrap();
        let analytic = line_covariance(&base, &fit, true);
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
                let (fp, fm) = (fit_line(&plus, true).unwrap(), fit_line(&minus, true).unwrap());
                let da = wrap_angle(fp.alpha() - fm.alpha()) / (2.0 * h);
                let dr = (fp.r - fm.r) / (2.0 * h);
                cov[0] += var * da * da;
                cov[1] += var * da * dr;
                cov[2] += var * dr * dr;
            }
        }
        let scale = analytic[0].abs().max(analytic[2].abs());
        for (k, (numeric, analytic)) in cov.iter().zip(analytic).enumerate() {
            assert!(
                (numeric - analytic).abs() < 1e-6 * scale,
                "entry {k}: finite differences {numeric} vs analytic {analytic}"
            );
        }
    }

    #[test]
    fn coincident_points_have_no_line() {
        let p = point(1.0, 1.0, (0.0, 0.0), 1e-4, 0.0);
        assert!(fit_line(&[p, p, p], false).is_none());
        assert!(fit_line(&[p], false).is_none());
        assert!(fit_line(&[], false).is_none());
    }

    #[test]
    fn collinearity_handles_flipped_normals() {
        let sensor = (0.0, -1.0);
        let line = |alpha: f64, r: f64| {
            let (n, t) = ((alpha.cos(), alpha.sin()), (-alpha.sin(), alpha.cos()));
            let pts: Vec<_> = (0..6)
                .map(|i| {
                    let s = -1.0 + 0.4 * f64::from(i);
                    point(r * n.0 + s * t.0, r * n.1 + s * t.1, sensor, 1e-4, 0.0)
                })
                .collect();
            fit_line(&pts, true).unwrap()
        };
        // A line through the origin seen as (π/2, 0.001) and as (−π/2 + 0.001, 0.0005).
        let a = line(0.5 * PI, 0.001);
        let b = line(-0.5 * PI + 0.0005, 0.0);
        assert!(b.ny < 0.0 || b.r < 1e-9);
        assert!(collinearity_chi2(&a, &b) < 9.0, "{}", collinearity_chi2(&a, &b));
        let c = line(0.0, 0.001);
        assert!(collinearity_chi2(&a, &c) > 1e3);
        let d = line(0.5 * PI, 0.1);
        assert!(collinearity_chi2(&a, &d) > 100.0);
    }

    #[test]
    fn outlier_test_rejects_a_corner_sample_and_keeps_good_points() {
        let sensor = (0.0, 0.0);
        let var = 1e-4; // σ = 1 cm
        let mut pts: Vec<_> = (0..10).map(|i| point(2.0, -0.9 + 0.2 * f64::from(i), sensor, var, 0.0)).collect();
        // Alternate ±5 mm so the fit is not exact.
        for (i, p) in pts.iter_mut().enumerate() {
            p.x += if i % 2 == 0 { 0.005 } else { -0.005 };
        }
        let good = fit_line(&pts, false).unwrap();
        assert!(!good.rejects_own_point(&pts[0], 9.0));
        assert!(!good.rejects_own_point(&pts[9], 9.0));
        pts[9].x += 0.1; // 10 σ off the wall
        let bad = fit_line(&pts, false).unwrap();
        assert!(bad.rejects_own_point(&pts[9], 9.0));
        assert!(!bad.rejects_own_point(&pts[0], 9.0));
        // A point beyond the end, on the line, is accepted; one 10 cm off is not.
        let on = point(2.0, 1.3, sensor, var, 0.0);
        let off = point(2.1, 1.3, sensor, var, 0.0);
        assert!(good.accepts(&on, 9.0) && !good.accepts(&off, 9.0));
    }
}
