//! One particle of the Rao-Blackwellised filter ([`Particle`]): a pose, the pose covariance
//! accumulated by the predictions since the last update (the proposal's prior), its own line
//! map, and its log-weight; with the motion model ([`Particle::predict`]) and Gaussian sampling
//! of a pose ([`sample_pose`]).

use super::map::LineMap;
use crate::geometry::{wrap_angle, Pose2};
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// A pose hypothesis with its own map.
#[derive(Debug, Clone)]
pub(crate) struct Particle {
    /// The pose: the sampled pose after an update, moved by the predictions since.
    pub pose: Pose2,
    /// Covariance of `pose` from the predictions since the last update (zero right after one).
    pub pose_covariance: Matrix3<f64>,
    /// Covariance of the proposal that `pose` was drawn from at the last update (zero before
    /// the first), moved along by the predictions since. Only reported (with the cloud's spread,
    /// [`super::ParticleSlam::pose_covariance`]), never used by the filter: a cloud that
    /// resampling has collapsed onto one parent still reports the uncertainty of its draw.
    pub sampled_from: Matrix3<f64>,
    /// The particle's map, shared copy-on-write with its relatives.
    pub map: LineMap,
    /// Logarithm of the unnormalised importance weight since the last resampling.
    pub log_weight: f64,
}

impl Particle {
    /// The motion model: pose ⊕ δ, Σ ← J₁ Σ J₁ᵀ + J₂ Q J₂ᵀ (Smith, Self & Cheeseman 1990).
    pub fn predict(&mut self, delta: Pose2, q: &Matrix3<f64>) {
        let (j1, j2) = self.pose.compose_jacobians(delta);
        self.pose = self.pose.compose(delta);
        self.pose.phi = wrap_angle(self.pose.phi);
        let s = j1 * self.pose_covariance * j1.transpose() + j2 * q * j2.transpose();
        self.pose_covariance = (s + s.transpose()) * 0.5;
        let d = j1 * self.sampled_from * j1.transpose();
        self.sampled_from = (d + d.transpose()) * 0.5;
    }
}

/// `mean + L ε` with L Lᵀ = `covariance` (eigen-decomposition, negative eigenvalues clamped
/// to zero) and ε standard normal; the heading wrapped. A zero covariance gives `mean`.
pub(crate) fn sample_pose<R: Rng + ?Sized>(mean: Pose2, covariance: &Matrix3<f64>, rng: &mut R) -> Pose2 {
    let eps = Vector3::new(StandardNormal.sample(rng), StandardNormal.sample(rng), StandardNormal.sample(rng));
    let c = (covariance + covariance.transpose()) * 0.5;
    if c.iter().any(|v| !v.is_finite()) || c.amax() == 0.0 {
        return mean;
    }
    let step = match c.cholesky() {
        Some(ch) => ch.l() * eps,
        None => {
            let eig = c.symmetric_eigen();
            let scale = eig.eigenvalues.map(|l| l.max(0.0).sqrt());
            eig.eigenvectors * eps.component_mul(&scale)
        }
    };
    Pose2::new(mean.x + step[0], mean.y + step[1], wrap_angle(mean.phi + step[2]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::SeedableRng;

    /// The sample covariance of many draws matches the requested one, also for a singular
    /// covariance (no spread in heading).
    #[test]
    fn samples_have_the_requested_covariance() {
        let mut rng = StdRng::seed_from_u64(3);
        for c in [
            Matrix3::new(4e-2, 1e-2, 0.0, 1e-2, 1e-2, 0.0, 0.0, 0.0, 0.0),
            Matrix3::new(1e-2, 0.0, 2e-3, 0.0, 2e-2, 0.0, 2e-3, 0.0, 1e-3),
        ] {
            let n = 40_000;
            let mean = Pose2::new(1.0, -2.0, 0.5);
            let mut acc = Matrix3::zeros();
            for _ in 0..n {
                let p = sample_pose(mean, &c, &mut rng);
                let d = Vector3::new(p.x - mean.x, p.y - mean.y, wrap_angle(p.phi - mean.phi));
                acc += d * d.transpose();
            }
            let est = acc / n as f64;
            assert!((est - c).amax() < 0.05 * c.amax(), "sample covariance {est} against {c}");
        }
        assert_eq!(sample_pose(Pose2::new(1.0, 2.0, 3.0), &Matrix3::zeros(), &mut rng), Pose2::new(1.0, 2.0, 3.0));
    }
}
