//! Uncertainty geometry drawn by the figures and the replay: the k-σ ellipse of a 2×2 position
//! covariance and the k-σ band of a line's (α, r) uncertainty along its segment. Both are
//! computed in the map frame and only then mapped to the picture, so the picture's flipped y
//! axis cannot turn an ellipse the wrong way. Entry points: [`Ellipse::from_covariance`],
//! [`line_band`], [`line_offset_sigma`], [`line_band_half_width`], [`band_exaggeration`].

/// The k-σ ellipse of a 2×2 covariance: semi-axes and the direction of the major axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipse {
    /// Major semi-axis, metres.
    pub major: f64,
    /// Minor semi-axis, metres.
    pub minor: f64,
    /// Angle of the major axis from the map x axis, radians in (-π/2, π/2].
    pub angle: f64,
}

impl Ellipse {
    /// The `k`-σ ellipse of the covariance `[xx, xy, yy]` (the set of d with dᵀ Σ⁻¹ d = k²).
    /// Negative eigenvalues from rounding count as zero; `None` when an entry is not finite.
    #[must_use]
    pub fn from_covariance(cov: [f64; 3], k: f64) -> Option<Ellipse> {
        let [a, b, c] = cov;
        if !(a.is_finite() && b.is_finite() && c.is_finite()) {
            return None;
        }
        // Eigenvalues of [[a, b], [b, c]].
        let mean = 0.5 * (a + c);
        let half_diff = 0.5 * (a - c);
        let root = half_diff.hypot(b);
        let l1 = (mean + root).max(0.0);
        let l2 = (mean - root).max(0.0);
        // The major eigenvector makes the angle θ with tan 2θ = 2b / (a − c).
        let mut angle = 0.5 * (2.0 * b).atan2(a - c);
        if angle <= -std::f64::consts::FRAC_PI_2 {
            angle += std::f64::consts::PI;
        }
        Some(Ellipse { major: k * l1.sqrt(), minor: k * l2.sqrt(), angle })
    }

    /// `n` points of the ellipse around `center`, map frame.
    #[must_use]
    pub fn polygon(&self, center: [f64; 2], n: usize) -> Vec<[f64; 2]> {
        let (s, c) = self.angle.sin_cos();
        (0..n)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / n as f64;
                let (u, v) = (self.major * t.cos(), self.minor * t.sin());
                [center[0] + c * u - s * v, center[1] + s * u + c * v]
            })
            .collect()
    }
}

/// The standard deviation, metres, of the line's position along its normal at the point `p` on
/// the line: with `s` the coordinate of `p` along the line's direction (−sin α, cos α) from the
/// foot of the normal, the line moves by δr − s·δα there, so σ² = σ_rr − 2s·σ_αr + s²·σ_αα.
#[must_use]
pub fn line_offset_sigma(alpha: f64, cov: [f64; 3], p: [f64; 2]) -> f64 {
    let s = -alpha.sin() * p[0] + alpha.cos() * p[1];
    let [aa, ar, rr] = cov;
    (rr - 2.0 * s * ar + s * s * aa).max(0.0).sqrt()
}

/// The k-σ band of a line's (α, r) uncertainty along its segment: a closed polygon (map frame)
/// of `n + 1` points on the side +normal from the first end to the second, then `n + 1` points
/// back on the other side.
#[must_use]
pub fn line_band(alpha: f64, cov: [f64; 3], segment: [[f64; 2]; 2], k: f64, n: usize) -> Vec<[f64; 2]> {
    let n = n.max(1);
    let (sa, ca) = alpha.sin_cos();
    let normal = [ca, sa];
    let along = |i: usize| {
        let u = i as f64 / n as f64;
        [segment[0][0] + u * (segment[1][0] - segment[0][0]), segment[0][1] + u * (segment[1][1] - segment[0][1])]
    };
    let mut out = Vec::with_capacity(2 * n + 2);
    for i in 0..=n {
        let p = along(i);
        let d = k * line_offset_sigma(alpha, cov, p);
        out.push([p[0] + d * normal[0], p[1] + d * normal[1]]);
    }
    for i in (0..=n).rev() {
        let p = along(i);
        let d = k * line_offset_sigma(alpha, cov, p);
        out.push([p[0] - d * normal[0], p[1] - d * normal[1]]);
    }
    out
}

/// The widest k-σ half-width, metres, of a line's band along its segment (at one of its ends:
/// σ² is a convex quadratic along the line).
#[must_use]
pub fn line_band_half_width(alpha: f64, cov: [f64; 3], segment: [[f64; 2]; 2], k: f64) -> f64 {
    k * line_offset_sigma(alpha, cov, segment[0]).max(line_offset_sigma(alpha, cov, segment[1]))
}

/// The factor by which a figure widens the bands of its lines so that they show: the smallest
/// of 1, 2, 5, 10, 20, 50, … (at most 10⁶) that makes the median of `half_widths` (metres) at
/// least `min_px` pixels at `px_per_m`. 1 without lines, when every half-width is 0, or for a
/// scale that is not positive. A map line's 3σ is often a few millimetres: without it the
/// bands of a whole-room figure are below a pixel.
#[must_use]
pub fn band_exaggeration(half_widths: &[f64], px_per_m: f64, min_px: f64) -> f64 {
    let mut w: Vec<f64> = half_widths.iter().copied().filter(|v| v.is_finite() && *v > 0.0).collect();
    if w.is_empty() || px_per_m.is_nan() || px_per_m <= 0.0 {
        return 1.0;
    }
    w.sort_by(f64::total_cmp);
    let median_px = w[w.len() / 2] * px_per_m;
    let mut decade = 1.0;
    while decade <= 1e6 {
        for f in [1.0, 2.0, 5.0] {
            let factor = f * decade;
            if median_px * factor >= min_px || factor >= 1e6 {
                return factor;
            }
        }
        decade *= 10.0;
    }
    1e6
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_6};

    /// Σ = R(θ) diag(λ1, λ2) R(θ)ᵀ.
    fn rotated(l1: f64, l2: f64, theta: f64) -> [f64; 3] {
        let (s, c) = theta.sin_cos();
        [c * c * l1 + s * s * l2, s * c * (l1 - l2), s * s * l1 + c * c * l2]
    }

    #[test]
    fn ellipse_axes_and_orientation_from_a_known_covariance() {
        // 3σ of variances 4 m² and 1 m² turned by 30°: semi-axes 6 m and 3 m at 30°.
        let e = Ellipse::from_covariance(rotated(4.0, 1.0, FRAC_PI_6), 3.0).unwrap();
        assert!((e.major - 6.0).abs() < 1e-12, "major {} m, expected 6 m", e.major);
        assert!((e.minor - 3.0).abs() < 1e-12, "minor {} m, expected 3 m", e.minor);
        assert!((e.angle - FRAC_PI_6).abs() < 1e-12, "angle {}°, expected 30°", e.angle.to_degrees());
        // Turned by −60°: the major axis points down to the right, not up.
        let e = Ellipse::from_covariance(rotated(4.0, 1.0, -std::f64::consts::FRAC_PI_3), 1.0).unwrap();
        assert!((e.angle + std::f64::consts::FRAC_PI_3).abs() < 1e-12, "angle {}°", e.angle.to_degrees());
        // Axis-aligned with the larger variance along y: the major axis is vertical.
        let e = Ellipse::from_covariance([1.0, 0.0, 9.0], 1.0).unwrap();
        assert!((e.angle - FRAC_PI_2).abs() < 1e-12 && (e.major - 3.0).abs() < 1e-12 && (e.minor - 1.0).abs() < 1e-12);
        assert!(Ellipse::from_covariance([f64::NAN, 0.0, 1.0], 1.0).is_none());
    }

    #[test]
    fn ellipse_points_lie_on_the_k_sigma_contour() {
        let cov = rotated(0.09, 0.01, 1.1);
        let (a, b, c) = (cov[0], cov[1], cov[2]);
        let det = a * c - b * b;
        for p in Ellipse::from_covariance(cov, 3.0).unwrap().polygon([2.0, -1.0], 24) {
            let (dx, dy) = (p[0] - 2.0, p[1] + 1.0);
            // dᵀ Σ⁻¹ d with Σ⁻¹ = [[c, −b], [−b, a]] / det.
            let m = (c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / det;
            assert!((m - 9.0).abs() < 1e-9, "Mahalanobis² {m}, expected 9");
        }
    }

    #[test]
    fn bands_are_widened_until_the_median_shows() {
        // Half-widths 1, 3, 20 mm at 100 px/m: the median is 0.3 px; ×10 gives 3 px.
        assert_eq!(band_exaggeration(&[0.001, 0.003, 0.02], 100.0, 3.0), 10.0);
        assert_eq!(band_exaggeration(&[0.001, 0.003, 0.02], 100.0, 6.0), 20.0);
        assert_eq!(band_exaggeration(&[0.05], 100.0, 3.0), 1.0, "already visible");
        assert_eq!(band_exaggeration(&[], 100.0, 3.0), 1.0);
        assert_eq!(band_exaggeration(&[0.0, f64::NAN], 100.0, 3.0), 1.0);
        assert_eq!(band_exaggeration(&[1e-12], 100.0, 3.0), 1e6, "capped");
        // σ_r = 1 mm only: 3 mm at both ends; with σ_α the far end is wider.
        let seg = [[1.0, 0.0], [1.0, 2.0]];
        assert!((line_band_half_width(0.0, [0.0, 0.0, 1e-6], seg, 3.0) - 0.003).abs() < 1e-12);
        let w = line_band_half_width(0.0, [1e-6, 0.0, 0.0], seg, 3.0);
        assert!((w - 0.006).abs() < 1e-12, "3 · 2 m · 1 mrad = {w}");
    }

    #[test]
    fn band_width_follows_the_alpha_r_covariance() {
        // A wall x = 2 (α = 0, r = 2) from y = −1 to y = 3. Its direction is (0, 1), so s = y.
        let seg = [[2.0, -1.0], [2.0, 3.0]];
        // Only σ_r = 0.1 m: a band of constant half-width 0.3 m at 3σ.
        let band = line_band(0.0, [0.0, 0.0, 0.01], seg, 3.0, 4);
        assert_eq!(band.len(), 10);
        for p in &band[..5] {
            assert!((p[0] - 2.3).abs() < 1e-12, "+normal side at x = {} m, expected 2.3 m", p[0]);
        }
        for p in &band[5..] {
            assert!((p[0] - 1.7).abs() < 1e-12, "−normal side at x = {} m, expected 1.7 m", p[0]);
        }
        // Only σ_α = 0.01 rad: the line pivots about the foot of its normal (y = 0), so the band
        // is zero there and 3·0.01·|y| elsewhere.
        let cov = [1e-4, 0.0, 0.0];
        assert!(line_offset_sigma(0.0, cov, [2.0, 0.0]).abs() < 1e-15);
        assert!((line_offset_sigma(0.0, cov, [2.0, 3.0]) - 0.03).abs() < 1e-12);
        assert!((line_offset_sigma(0.0, cov, [2.0, -1.0]) - 0.01).abs() < 1e-12);
        // Correlated: σ² = σ_rr − 2yσ_αr + y²σ_αα is smallest at y = σ_αr/σ_αα.
        let cov = [1e-4, 2e-4, 1e-3];
        let at = |y: f64| line_offset_sigma(0.0, cov, [2.0, y]);
        assert!(at(2.0) < at(1.9) && at(2.0) < at(2.1), "the band's waist must be at y = 2 m");
        assert!((at(2.0) - (1e-3f64 - 4e-4).sqrt()).abs() < 1e-12);
        // A wall along the x axis seen from above (α = π/2, r = 1): direction (−1, 0), s = −x.
        let cov = [1e-4, 0.0, 0.0];
        assert!((line_offset_sigma(FRAC_PI_2, cov, [-2.0, 1.0]) - 0.02).abs() < 1e-12);
        let band = line_band(FRAC_PI_2, [0.0, 0.0, 0.04], [[0.0, 1.0], [1.0, 1.0]], 1.0, 1);
        assert!((band[0][1] - 1.2).abs() < 1e-12 && (band[3][1] - 0.8).abs() < 1e-12, "{band:?}");
    }
}
