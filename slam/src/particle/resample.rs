//! Selective resampling (Grisetti, Stachniss & Burgard 2007): the effective sample size
//! N_eff = 1 / Σ wᵢ² of the normalised weights ([`effective_sample_size`]) and low-variance
//! (systematic) resampling ([`systematic`]; Thrun, Burgard & Fox, *Probabilistic Robotics*,
//! table 4.4), which draws one uniform number for the whole set.

/// Normalised weights from log-weights: wᵢ = exp(ℓᵢ − max ℓ) / Σ. Non-finite log-weights count
/// as zero weight; when none is finite every weight is 1/N.
#[must_use]
pub(crate) fn normalised(log_weights: &[f64]) -> Vec<f64> {
    let n = log_weights.len();
    let max = log_weights.iter().copied().filter(|l| l.is_finite()).fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return vec![1.0 / n.max(1) as f64; n];
    }
    let w: Vec<f64> = log_weights.iter().map(|l| if l.is_finite() { (l - max).exp() } else { 0.0 }).collect();
    let sum: f64 = w.iter().sum();
    w.into_iter().map(|v| v / sum).collect()
}

/// N_eff = 1 / Σ wᵢ² of normalised weights (N for equal weights, 1 when one particle has all).
#[must_use]
pub(crate) fn effective_sample_size(weights: &[f64]) -> f64 {
    let s: f64 = weights.iter().map(|w| w * w).sum();
    if s > 0.0 {
        1.0 / s
    } else {
        0.0
    }
}

/// Low-variance resampling: `weights.len()` parent indices, in increasing order, particle i
/// chosen ⌊N wᵢ⌋ or ⌈N wᵢ⌉ times. `u` in [0, 1) is the one uniform draw.
#[must_use]
pub(crate) fn systematic(weights: &[f64], u: f64) -> Vec<usize> {
    let n = weights.len();
    let mut parents = Vec::with_capacity(n);
    if n == 0 {
        return parents;
    }
    let step = 1.0 / n as f64;
    let mut target = u.clamp(0.0, 1.0 - f64::EPSILON) * step;
    let mut cumulative = weights[0];
    let mut i = 0;
    for _ in 0..n {
        while target >= cumulative && i + 1 < n {
            i += 1;
            cumulative += weights[i];
        }
        parents.push(i);
        target += step;
    }
    parents
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn systematic_resampling_keeps_the_count_and_follows_the_weights() {
        let w = normalised(&[0.0, (0.5f64).ln(), f64::NEG_INFINITY, (1.5f64).ln()]);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        for u in [0.0, 0.3, 0.999] {
            let p = systematic(&w, u);
            assert_eq!(p.len(), 4);
            assert!(p.windows(2).all(|x| x[0] <= x[1]), "{p:?}");
            assert!(!p.contains(&2), "a zero-weight particle was drawn: {p:?}");
            // Particle 3 has weight 0.5: drawn exactly twice of four.
            assert_eq!(p.iter().filter(|&&i| i == 3).count(), 2, "{p:?}");
        }
        assert!((effective_sample_size(&[0.25; 4]) - 4.0).abs() < 1e-12);
        assert!((effective_sample_size(&[1.0, 0.0, 0.0]) - 1.0).abs() < 1e-12);
        assert_eq!(normalised(&[f64::NAN, f64::NAN]), vec![0.5, 0.5]);
    }
}
