//! The random-number source of a simulation (one seeded generator for everything) and the
//! truncated Gaussian of the laser's radial error. Entry points: [`SimRng`],
//! [`truncated_gaussian_sigma`].

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal, StandardUniform};

/// The one generator every random draw of a simulation comes from: xoshiro256++, a portable
/// algorithm, so a seed gives the same bits on every platform and rand version that keeps it.
pub type SimRng = rand::rngs::Xoshiro256PlusPlus;

/// The generator for `seed`.
#[must_use]
pub fn rng_from_seed(seed: u64) -> SimRng {
    SimRng::seed_from_u64(seed)
}

/// One standard normal draw.
#[inline]
pub(crate) fn standard_normal(rng: &mut SimRng) -> f64 {
    StandardNormal.sample(rng)
}

/// One uniform draw in [0, 1).
#[inline]
pub(crate) fn uniform01(rng: &mut SimRng) -> f64 {
    StandardUniform.sample(rng)
}

/// One uniform draw in [−max, max].
#[inline]
pub(crate) fn uniform_symmetric(rng: &mut SimRng, max: f64) -> f64 {
    (2.0 * uniform01(rng) - 1.0) * max
}

/// A generator for the realism effects' draws, derived from the run's seed but independent of
/// the main stream, so that switching an effect on or off leaves the other noise unchanged.
/// `stream` tells apart the effects' generators.
#[must_use]
pub(crate) fn effect_rng(seed: u64, stream: u64) -> SimRng {
    // SplitMix64 of the seed and the stream: well-spread seeds for nearby inputs.
    let mut z = seed ^ stream.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    SimRng::seed_from_u64(z ^ (z >> 31))
}

/// A draw from N(0, σ²) truncated to [−bound, bound] by resampling (bound at 2σ accepts 95 % of
/// draws). `sigma = 0` gives 0; an infinite bound gives a plain Gaussian.
#[inline]
pub(crate) fn truncated_gaussian(rng: &mut SimRng, sigma: f64, bound: f64) -> f64 {
    if sigma <= 0.0 {
        return 0.0;
    }
    truncated_gaussian_k(rng, sigma, bound / sigma)
}

/// [`truncated_gaussian`] with the bound given in units of σ (`k` = bound/σ, for callers that
/// have it already). `k = 0` gives 0 (a zero bound: no error), where resampling would never end.
#[inline]
pub(crate) fn truncated_gaussian_k(rng: &mut SimRng, sigma: f64, k: f64) -> f64 {
    if sigma <= 0.0 || k <= 0.0 {
        return 0.0;
    }
    loop {
        let z = standard_normal(rng);
        if z.abs() <= k {
            return z * sigma;
        }
    }
}

/// Standard deviation of N(0, σ²) truncated to [−bound, bound]:
/// σ·√(1 − 2kφ(k)/(2Φ(k) − 1)) with k = bound/σ, evaluated by Simpson's rule
/// (relative error below 1e-10). Returns σ for an infinite bound and 0 for σ = 0.
#[must_use]
pub fn truncated_gaussian_sigma(sigma: f64, bound: f64) -> f64 {
    if sigma <= 0.0 {
        return 0.0;
    }
    let k = bound / sigma;
    if !k.is_finite() || k > 12.0 {
        return sigma;
    }
    // ∫ z²φ(z) dz / ∫ φ(z) dz over [−k, k]; φ's constant cancels.
    let n = 4000; // even
    let h = 2.0 * k / n as f64;
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..=n {
        let z = -k + h * i as f64;
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let phi = (-0.5 * z * z).exp();
        num += w * z * z * phi;
        den += w * phi;
    }
    sigma * (num / den).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncation_at_two_sigma_shrinks_sigma_to_0_88() {
        // Known value: for k = 2, var = 1 − 2·2·φ(2)/(2Φ(2) − 1) = 0.7737413.
        let s = truncated_gaussian_sigma(1.0, 2.0);
        assert!((s * s - 0.773_741_3).abs() < 1e-6, "variance {}", s * s);
        assert_eq!(truncated_gaussian_sigma(0.01, f64::INFINITY), 0.01);
    }

    #[test]
    fn truncated_draws_stay_in_bound() {
        let mut rng = rng_from_seed(7);
        for _ in 0..10_000 {
            let e = truncated_gaussian(&mut rng, 0.01, 0.02);
            assert!(e.abs() <= 0.02, "draw {e} m beyond ±0.02 m");
        }
    }
}
