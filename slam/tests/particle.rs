//! The particle filter (`FilterKind::Particle`) through the public [`Slam`] interface, on the
//! synthetic line world: the wrong-association trap (two parallel walls closer than the gate)
//! against the full EKF, the map-change replay, determinism for a seed, covariance outputs,
//! and invalid observations.

mod line_world;

use line_world::{observe, odometry, path, Scanner, World};
use nalgebra::{Matrix2, Point2};
use rand::rngs::StdRng;
use rand::SeedableRng;
use smartrob_slam::filter::{FilterKind, MapChange, ParticleConfig, RejectReason, Slam, SlamConfig};
use smartrob_slam::map::{LineId, MapLine};
use smartrob_slam::sensor::OdometryNoiseModel;
use smartrob_slam::{Extraction, Line, LineObservation, Pose2};
use std::collections::BTreeMap;

fn config(filter: FilterKind, seed: u64) -> SlamConfig {
    SlamConfig { filter, particle: ParticleConfig { seed, ..ParticleConfig::default() }, ..SlamConfig::default() }
}

/// Odometry noise `factor` times the default model's.
fn noisy(factor: f64) -> OdometryNoiseModel {
    let base = OdometryNoiseModel::default();
    OdometryNoiseModel {
        sigma_per_metre: base.sigma_per_metre * factor,
        sigma_turn_per_metre: base.sigma_turn_per_metre * factor,
        sigma_per_radian: base.sigma_per_radian * factor,
        sigma_floor: base.sigma_floor,
    }
}

/// The share of a map segment (sampled every 2 cm) within `tolerance` of a true wall of
/// direction within 5°.
fn correct_share(line: &MapLine, world: &World, tolerance: f64) -> f64 {
    let [a, b] = line.segment.points();
    let n = ((b - a).norm() / 0.02).ceil().max(1.0) as usize;
    let direction = (b - a).normalize();
    let ok = (0..=n)
        .filter(|&k| {
            let p = a + (b - a) * (k as f64 / n as f64);
            world.walls.iter().any(|[u, v]| {
                let d = (v - u).normalize();
                let parallel = d.dot(&direction).abs() >= 5f64.to_radians().cos();
                let s = (p - u).dot(&d).clamp(0.0, (v - u).norm());
                parallel && (u + d * s - p).norm() <= tolerance
            })
        })
        .count();
    ok as f64 / (n + 1) as f64
}

/// Map segments of at least 0.3 m less than half of whose length lies on a true wall.
fn ghosts(slam: &Slam, world: &World, tolerance: f64) -> Vec<MapLine> {
    slam.lines().into_iter().filter(|l| l.length() >= 0.3 && correct_share(l, world, tolerance) < 0.5).collect()
}

/// **The wrong-association trap.** A room whose north side is two parallel walls 0.12 m apart,
/// one on each half (a step in the wall, its 0.12 m face too short to extract), closer than the
/// gate once the pose has drifted. The robot drives around the room three times with four
/// times the default odometry noise, updating every third step. Each particle gates with its
/// own, small pose uncertainty against its own map, so the two walls stay two lines; the
/// best particle's map has no ghost (no map segment off every true wall by more than 5 cm). The
/// full EKF on the same data is printed beside it.
#[test]
fn parallel_walls_closer_than_the_gate_leave_no_ghost_in_the_best_particle() {
    let world = World::default()
        .polyline(&[(-2.0, -2.0), (8.0, -2.0), (8.0, 3.0), (3.0, 3.0)], false)
        .polyline(&[(3.0, 3.12), (-2.0, 3.12), (-2.0, -2.0)], false)
        .rectangle((2.0, -0.5), (3.5, 0.8));
    let lap = [
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(5.5, -0.8, 0.0),
        Pose2::new(6.5, 1.5, 1.57),
        Pose2::new(5.0, 2.0, 3.1),
        Pose2::new(0.0, 2.0, 3.1),
        Pose2::new(-1.0, 0.5, -1.57),
        Pose2::new(0.0, -1.0, 0.0),
    ];
    let waypoints: Vec<Pose2> = (0..3).flat_map(|_| lap).collect();
    let truth = path(&waypoints, 0.2, 0.15);
    let model = noisy(4.0);
    let scanner = Scanner::default();
    let mut particle_ghosts = 0;
    for seed in 0..3 {
        let mut filters = [Slam::new(config(FilterKind::Particle, seed)), Slam::new(config(FilterKind::Full, seed))];
        for (f, slam) in filters.iter_mut().enumerate() {
            let mut rng = StdRng::seed_from_u64(seed);
            slam.update(&observe(&world, truth[0], &scanner, &mut rng).extraction);
            for (k, w) in truth.windows(2).enumerate() {
                slam.predict(&odometry(w[0].between(w[1]), &model, &mut rng));
                if k % 3 == 0 {
                    slam.update(&observe(&world, w[1], &scanner, &mut rng).extraction);
                }
            }
            let g = ghosts(slam, &world, 0.05);
            let end = *truth.last().unwrap();
            let pose = slam.pose();
            println!(
                "seed {seed}, {}: {} lines, {} ghosts {:?}, final position error {:.3} m",
                slam.config().filter,
                slam.num_lines(),
                g.len(),
                g.iter().map(|l| (l.id, l.line.alpha, l.line.r, l.observations)).collect::<Vec<_>>(),
                (pose.x - end.x).hypot(pose.y - end.y),
            );
            if f == 0 {
                particle_ghosts += g.len();
                assert!((pose.x - end.x).hypot(pose.y - end.y) < 0.15, "seed {seed}: particle filter lost the pose");
            }
        }
    }
    assert_eq!(particle_ghosts, 0, "the best particle's map has ghost walls");
}

/// Replaying each update's map changes on the previous map gives `lines()` bit for bit, even
/// when another particle becomes the best.
#[test]
fn replaying_the_map_changes_reproduces_the_best_particles_map() {
    let world = World::default().rectangle((-2.0, -2.0), (8.0, 6.0)).rectangle((1.5, 1.2), (2.7, 2.6));
    let waypoints = [
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(4.0, 0.0, 0.0),
        Pose2::new(5.5, 2.0, 1.57),
        Pose2::new(4.0, 4.0, 3.1),
        Pose2::new(0.0, 4.0, 3.1),
        Pose2::new(0.0, 0.0, -1.57),
    ];
    let truth = path(&waypoints, 0.2, 0.15);
    let model = noisy(4.0);
    let scanner = Scanner { min_length: 0.1, min_beams: 4, ..Scanner::default() };
    let mut rng = StdRng::seed_from_u64(4);
    let mut slam = Slam::new(SlamConfig {
        particle: ParticleConfig { particles: 10, ..ParticleConfig::default() },
        ..config(FilterKind::Particle, 4)
    });
    let mut replay: BTreeMap<LineId, MapLine> = BTreeMap::new();
    let bits = |l: &MapLine| {
        let mut v = vec![l.id.0 as u64, l.line.alpha.to_bits(), l.line.r.to_bits(), u64::from(l.observations)];
        v.extend(l.covariance.iter().map(|c| c.to_bits()));
        v.extend(l.segment.iter().flat_map(|p| [p.x.to_bits(), p.y.to_bits()]));
        v
    };
    for (k, w) in truth.windows(2).enumerate() {
        slam.predict(&odometry(w[0].between(w[1]), &model, &mut rng));
        let report = slam.update(&observe(&world, w[1], &scanner, &mut rng).extraction);
        for change in &report.changes {
            match *change {
                MapChange::Created(id) | MapChange::Updated(id) => {
                    replay.insert(id, slam.line(id).expect("a changed line exists"));
                }
                MapChange::Merged { from, .. } | MapChange::Dropped(from) => {
                    replay.remove(&from);
                }
            }
        }
        let replayed: Vec<_> = replay.values().map(bits).collect();
        let actual: Vec<_> = slam.lines().iter().map(bits).collect();
        assert_eq!(replayed, actual, "step {k}");
        for o in &report.observations {
            if let (Some(id), Some(nis)) = (o.matched, o.nis) {
                assert!(o.candidates.contains(&(id, nis)), "{o:?}");
            }
        }
    }
}

/// The same seed gives the same run bit for bit; the pose and state covariances are symmetric
/// PSD, and the cloud's weights are normalised.
#[test]
fn deterministic_for_a_seed_with_symmetric_psd_covariances() {
    let world = World::default().rectangle((-2.0, -2.0), (6.0, 4.0));
    let truth = path(&[Pose2::new(0.0, 0.0, 0.0), Pose2::new(3.0, 1.0, 1.0)], 0.2, 0.15);
    let run = |seed: u64| {
        let mut rng = StdRng::seed_from_u64(1);
        let mut slam = Slam::new(config(FilterKind::Particle, seed));
        for w in truth.windows(2) {
            slam.predict(&odometry(w[0].between(w[1]), &noisy(2.0), &mut rng));
            slam.update(&observe(&world, w[1], &Scanner::default(), &mut rng).extraction);
        }
        slam
    };
    let (a, b) = (run(9), run(9));
    assert_eq!(a.particle_cloud(), b.particle_cloud());
    assert_eq!(a.pose(), b.pose());
    assert_eq!(a.particle_cloud().len(), ParticleConfig::default().particles);
    let sum: f64 = a.particle_cloud().iter().map(|(_, w)| w).sum();
    assert!((sum - 1.0).abs() < 1e-9, "weights sum to {sum}");
    let c = a.pose_covariance();
    assert_eq!(c, c.transpose());
    assert!(c.symmetric_eigen().eigenvalues.min() >= -1e-15, "{c}");
    let p = a.state_covariance();
    assert_eq!(p.nrows(), 3 + 2 * a.num_lines());
    assert_eq!(p, p.transpose());
    assert!(p.symmetric_eigen().eigenvalues.min() >= -1e-15);
    assert!(a.num_lines() >= 4, "{} lines", a.num_lines());
}

/// NaN and non-positive-definite observations are rejected and never fused or made lines.
#[test]
fn invalid_observations_are_rejected_not_fused() {
    let mut slam = Slam::new(config(FilterKind::Particle, 1));
    let bad = |line: Line, covariance: Matrix2<f64>| LineObservation {
        line,
        covariance,
        endpoints: [Point2::new(1.0, 0.0), Point2::new(1.0, 1.0)].into(),
        num_points: 10,
    };
    let scan = Extraction {
        segments: vec![
            bad(Line { alpha: f64::NAN, r: 1.0 }, Matrix2::identity() * 1e-4),
            bad(Line { alpha: 0.0, r: 1.0 }, Matrix2::new(1e-4, 0.0, 0.0, f64::NAN)),
            bad(Line { alpha: 0.0, r: 1.0 }, Matrix2::new(1e-4, 1e-3, 1e-3, 1e-4)),
        ],
        ..Extraction::default()
    };
    let report = slam.update(&scan);
    assert!(report.observations.iter().all(|o| o.rejected == Some(RejectReason::InvalidObservation)), "{report:?}");
    assert!(slam.lines().is_empty());
    assert!(slam.pose().is_finite() && slam.pose_covariance().iter().all(|v| v.is_finite()));
}
