//! Unit tests of the particle filter that look inside it: resampling keeps the count, shares
//! maps instead of copying them, and the whole filter is deterministic for a seed.

use super::*;
use crate::features::LineObservation;
use crate::filter::FilterKind;
use crate::geometry::{Line, Segment};
use nalgebra::{Matrix2, Point2};
use rand::rngs::StdRng;
use rand_distr::Normal;

/// A closed 8 m × 5 m room and a box, as wall segments in the map frame.
pub(super) fn room() -> Vec<[Point2<f64>; 2]> {
    let p = |x: f64, y: f64| Point2::new(x, y);
    vec![
        [p(-1.0, -2.0), p(7.0, -2.0)],
        [p(7.0, -2.0), p(7.0, 3.0)],
        [p(7.0, 3.0), p(-1.0, 3.0)],
        [p(-1.0, 3.0), p(-1.0, -2.0)],
        [p(3.0, 0.8), p(4.0, 0.8)],
        [p(4.0, 0.8), p(4.0, 1.4)],
    ]
}

/// The walls seen from `pose` (in front of the robot's position, at most 8 m), with noise.
pub(super) fn observe(walls: &[[Point2<f64>; 2]], pose: Pose2, rng: &mut StdRng, sigma: f64) -> Extraction {
    let noise = Normal::new(0.0, sigma).unwrap();
    let segments = walls
        .iter()
        .filter_map(|w| {
            let [a, b] = w.map(|q| pose.inverse_transform_point(q));
            if a.coords.norm().min(b.coords.norm()) > 8.0 {
                return None;
            }
            let line = Line::through(a, b)?;
            let line = Line::new(line.alpha + noise.sample(rng) * 0.1, line.r + noise.sample(rng));
            Some(LineObservation {
                line,
                covariance: Matrix2::new(0.01 * sigma * sigma, 0.0, 0.0, sigma * sigma),
                endpoints: Segment::new(line.project(a), line.project(b)),
                num_points: 30,
            })
        })
        .collect();
    Extraction { segments, ..Extraction::default() }
}

fn odometry(delta: Pose2) -> OdometryIncrement {
    OdometryIncrement { timestamp: 0.0, delta, covariance: Matrix3::from_diagonal(&Vector3::new(4e-4, 4e-4, 1e-4)) }
}

fn config(particles: usize, seed: u64) -> SlamConfig {
    SlamConfig {
        filter: FilterKind::Particle,
        particle: ParticleConfig { particles, seed, ..ParticleConfig::default() },
        ..SlamConfig::default()
    }
}

/// Runs `steps` updates along a straight drive with odometry that drifts in heading.
fn run(config: SlamConfig, steps: usize) -> ParticleSlam {
    let mut rng = StdRng::seed_from_u64(7);
    let mut slam = ParticleSlam::new(config);
    let walls = room();
    let mut truth = Pose2::IDENTITY;
    let step = Pose2::new(0.1, 0.0, 0.02);
    for k in 0..steps {
        truth = truth.compose(if k < 25 { step } else { Pose2::new(0.1, 0.0, -0.02) });
        let o = odometry(Pose2::new(0.1, 0.0, if k < 25 { 0.025 } else { -0.015 }));
        slam.predict(&o, &o.covariance);
        slam.update(&observe(&walls, truth, &mut rng, 0.01));
    }
    slam
}

#[test]
fn the_filter_is_deterministic_for_a_seed() {
    let a = run(config(20, 5), 30);
    let b = run(config(20, 5), 30);
    let c = run(config(20, 6), 30);
    assert_eq!(a.particle_cloud(), b.particle_cloud());
    assert_eq!(format!("{:?}", a.lines()), format!("{:?}", b.lines()));
    assert_ne!(a.particle_cloud(), c.particle_cloud(), "another seed gave the same cloud");
}

/// Resampling draws N particles, and the copies of one parent share its map (the tree roots
/// are the same pointers as the parent's before resampling): no map is copied. Two parents
/// with weight ¾ and ¼ give 12 and 4 copies.
#[test]
fn resampling_keeps_the_count_and_shares_maps() {
    for seed in [1, 2, 3] {
        let mut slam = run(config(16, seed), 12);
        let before: Vec<LineMap> = slam.particles.iter().map(|p| p.map.clone()).collect();
        for (i, p) in slam.particles.iter_mut().enumerate() {
            p.log_weight = match i {
                3 => 3f64.ln(),
                11 => 0.0,
                _ => f64::NEG_INFINITY,
            };
        }
        slam.best = 3;
        let resamplings = slam.resamplings();
        let weights = slam.weights();
        slam.resample_if_degenerate(&weights);
        assert_eq!(slam.resamplings(), resamplings + 1);
        assert_eq!(slam.particles().len(), 16);
        let of = |parent: usize| slam.particles().iter().filter(|c| c.map.shares_lines_with(&before[parent])).count();
        assert_eq!((of(3), of(11)), (12, 4), "copies of particles 3 and 11 sharing their maps");
        assert!(slam.best().map.shares_lines_with(&before[3]), "the best particle is a copy of the best parent");
        assert!(slam.particles().iter().all(|p| p.log_weight == 0.0));
    }
    // Equal weights at a threshold of 0.5: no resampling.
    let mut slam = run(config(8, 1), 3);
    for p in &mut slam.particles {
        p.log_weight = 0.0;
    }
    let r = slam.resamplings();
    let weights = slam.weights();
    slam.resample_if_degenerate(&weights);
    assert_eq!(slam.resamplings(), r);
}

/// A clone of the filter (as resampling makes of a particle) shares every map node until
/// written: the copy costs no allocation per line.
#[test]
fn a_cloned_particle_shares_its_map_until_updated() {
    let slam = run(config(4, 3), 10);
    let p = &slam.particles()[0];
    let copy = p.clone();
    assert!(copy.map.shares_lines_with(&p.map));
    assert!(p.map.len() >= 4, "{} lines", p.map.len());
}

/// The cloud's covariance and the state covariance are symmetric positive semi-definite.
#[test]
fn covariances_are_symmetric_psd() {
    let slam = run(config(30, 1), 40);
    let c = slam.pose_covariance();
    assert!((c - c.transpose()).amax() == 0.0);
    assert!(c.symmetric_eigen().eigenvalues.min() >= -1e-15, "{c}");
    let p = slam.state_covariance();
    assert_eq!(p.nrows(), 3 + 2 * slam.num_lines());
    assert!((&p - p.transpose()).amax() == 0.0);
    let min = p.clone().symmetric_eigen().eigenvalues.min();
    assert!(min >= -1e-15, "smallest eigenvalue {min}");
    let w: f64 = slam.particle_cloud().iter().map(|(_, w)| w).sum();
    assert!((w - 1.0).abs() < 1e-9, "weights sum to {w}");
}

/// A cloud of one particle has no spread: the reported pose covariance is the proposal's it was
/// drawn from (at least the proposal's 1 mm, 1 mm, 0.01° floor), not zero, after every update.
#[test]
fn a_collapsed_cloud_reports_the_covariance_of_its_draw() {
    for steps in [1, 10, 40] {
        let slam = run(config(1, 1), steps);
        let c = slam.pose_covariance();
        assert!((c - c.transpose()).amax() == 0.0);
        let min = c.symmetric_eigen().eigenvalues.min();
        let floor = 0.01f64.to_radians().powi(2);
        assert!(
            min >= 0.99 * floor,
            "after {steps} updates: smallest eigenvalue {min:e} below the floor {floor:e}\n{c}"
        );
    }
}

/// NaN observations are rejected and change no line in any particle.
#[test]
fn nan_observations_are_never_fused() {
    let mut slam = run(config(10, 1), 5);
    let lines = format!("{:?}", slam.particles().iter().map(|p| p.map.iter().count()).collect::<Vec<_>>());
    let mut scan = observe(&room(), slam.pose(), &mut StdRng::seed_from_u64(1), 0.01);
    for s in &mut scan.segments {
        s.line.r = f64::NAN;
    }
    let report = slam.update(&scan);
    assert!(report.observations.iter().all(|o| o.rejected == Some(RejectReason::InvalidObservation)));
    assert!(report.new_lines.is_empty() && report.num_matched() == 0);
    let after = format!("{:?}", slam.particles().iter().map(|p| p.map.iter().count()).collect::<Vec<_>>());
    assert_eq!(lines, after);
    assert!(slam.pose().is_finite());
}

/// `n` particles at `poses` (cycled), each with the prediction covariance `sigmas[i]` (cycled)
/// and the same map: the walls of [`room`] exactly, each line with a 1 mm / 0.06° covariance;
/// resampling off, so the weights after an update can be read.
fn in_known_room(poses: &[Pose2], sigmas: &[Matrix3<f64>]) -> ParticleSlam {
    let mut c = config(poses.len(), 1);
    c.particle.resample_threshold = 0.0;
    let mut slam = ParticleSlam::new(c);
    let mut map = LineMap::new(2.0, 1);
    for (k, w) in room().iter().enumerate() {
        let line = Line::through(w[0], w[1]).unwrap();
        let e = map::MapEntry::new(line, Matrix2::new(1e-6, 0.0, 0.0, 1e-6), Segment::new(w[0], w[1]), 0);
        let mut e = e;
        e.observations = 10;
        map.insert(LineId(k as u32), e);
    }
    slam.next_id = 100;
    for (i, p) in slam.particles.iter_mut().enumerate() {
        p.pose = poses[i % poses.len()];
        p.pose_covariance = sigmas[i % sigmas.len()];
        p.map = map.clone();
        p.log_weight = 0.0;
    }
    slam
}

fn small_sigma() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(4e-4, 4e-4, 1e-4))
}

/// On a scan of the known room taken at the true pose, the particle at the true pose weighs
/// more than one 8 cm / 2° off (still paired, at a larger NIS) and more than one 0.5 m off
/// (pairing nothing: the new-feature likelihood for every wall); the best particle reported is
/// the one with the largest weight.
#[test]
fn a_particle_at_a_wrong_pose_weighs_less_than_the_right_one() {
    let truth = Pose2::new(1.0, 0.5, 0.1);
    let near = Pose2::new(1.08, 0.5, 0.1 + 2f64.to_radians());
    let far = Pose2::new(1.5, 0.5, 0.1);
    let mut slam = in_known_room(&[far, near, truth], &[small_sigma()]);
    let scan = observe(&room(), truth, &mut StdRng::seed_from_u64(4), 0.005);
    let report = slam.update(&scan);
    let w: Vec<f64> = slam.particles().iter().map(|p| p.log_weight).collect();
    assert!(w[2] > w[1] + 1.0 && w[1] > w[0], "log-weights far, near, true: {w:?}");
    assert_eq!(slam.best, 2, "the best particle is the one with the largest weight");
    assert!(report.num_matched() >= 4, "{report:?}");
    let error = (slam.pose().x - truth.x).hypot(slam.pose().y - truth.y);
    assert!(error < 0.05, "best pose {:?}", slam.pose());
}

/// An observation of a wall that is in no particle's map adds the same new-feature likelihood
/// to every particle, whatever their pose covariances: the differences of the log-weights are
/// those of the scan without it.
#[test]
fn an_observation_no_particle_pairs_changes_no_relative_weight() {
    let truth = Pose2::new(2.0, 0.0, -0.2);
    let poses = [truth, Pose2::new(2.03, -0.02, -0.21), Pose2::new(1.97, 0.02, -0.19)];
    let sigmas = [small_sigma(), small_sigma() * 4.0, small_sigma() * 0.25];
    let scan = observe(&room(), truth, &mut StdRng::seed_from_u64(9), 0.005);
    let mut with_unknown = scan.clone();
    // A wall 1 m inside the room, in no map.
    let unknown =
        observe(&[[Point2::new(5.0, -1.5), Point2::new(5.0, 2.5)]], truth, &mut StdRng::seed_from_u64(1), 0.005);
    with_unknown.segments.extend(unknown.segments);
    let differences = |scan: &Extraction| {
        let mut slam = in_known_room(&poses, &sigmas);
        slam.update(scan);
        let w: Vec<f64> = slam.particles().iter().map(|p| p.log_weight).collect();
        [w[1] - w[0], w[2] - w[0]]
    };
    let (a, b) = (differences(&scan), differences(&with_unknown));
    assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9, "without {a:?}, with {b:?}");
}

/// Resampling happens only when N_eff falls below N/2: not at N_eff = 0.6 N, and at 0.4 N.
#[test]
fn resampling_only_below_half_the_particle_count() {
    let mut slam = run(config(10, 2), 3);
    let set = |slam: &mut ParticleSlam, heavy: usize| {
        // `heavy` particles of weight 1, the rest 0: N_eff = heavy.
        for (i, p) in slam.particles.iter_mut().enumerate() {
            p.log_weight = if i < heavy { 0.0 } else { f64::NEG_INFINITY };
        }
    };
    set(&mut slam, 6);
    let r = slam.resamplings();
    let w = slam.weights();
    slam.resample_if_degenerate(&w);
    assert_eq!(slam.resamplings(), r, "resampled at N_eff = 6 of 10");
    set(&mut slam, 4);
    let w = slam.weights();
    slam.resample_if_degenerate(&w);
    assert_eq!(slam.resamplings(), r + 1, "did not resample at N_eff = 4 of 10");
}
