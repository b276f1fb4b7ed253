//! One predict + update of the particle filter (`FilterKind::Particle`) on a typical scan: 12
//! observed walls of an office-like map of 200 short walls (0.8 m, on a 1.5 m grid), for 10,
//! 30 (the default) and 100 particles. The map is built first by driving along a row of walls,
//! so every particle holds its own, partly shared map; each iteration clones the filter (O(1)
//! per particle: persistent maps), then predicts and updates it.
//!
//! `cargo bench -p smartrob-slam --bench particle`

use criterion::{criterion_group, BatchSize, BenchmarkId, Criterion};
use nalgebra::{Matrix2, Matrix3, Point2, Vector3};
use smartrob_slam::filter::{FilterKind, ParticleConfig, Slam, SlamConfig};
use smartrob_slam::{Extraction, Line, LineObservation, OdometryIncrement, Pose2, Segment};
use std::hint::black_box;

fn walls(n: usize) -> Vec<[Point2<f64>; 2]> {
    let side = (n as f64).sqrt().ceil() as usize;
    (0..n)
        .map(|k| {
            let (i, j) = (k % side, k / side);
            let centre = Point2::new(1.5 * i as f64 - 0.75 * side as f64, 1.5 * j as f64 - 0.75 * side as f64 + 0.4);
            let theta = k as f64 * 2.399_963; // golden angle
            let half = nalgebra::Vector2::new(theta.cos(), theta.sin()) * 0.4;
            [centre - half, centre + half]
        })
        .collect()
}

/// The 12 walls nearest the robot, noise-free.
fn scan(walls: &[[Point2<f64>; 2]], pose: Pose2) -> Extraction {
    let mut near: Vec<&[Point2<f64>; 2]> = walls.iter().collect();
    let distance = |w: &[Point2<f64>; 2]| (nalgebra::center(&w[0], &w[1]) - Point2::new(pose.x, pose.y)).norm();
    near.sort_by(|a, b| distance(a).total_cmp(&distance(b)));
    let segments = near
        .iter()
        .take(12)
        .map(|w| {
            let [a, b] = w.map(|p| pose.inverse_transform_point(p));
            let line = Line::through(a, b).expect("walls have length");
            LineObservation {
                line,
                covariance: Matrix2::new(1e-4, 0.0, 0.0, 1e-4),
                endpoints: Segment::new(line.project(a), line.project(b)),
                num_points: 20,
            }
        })
        .collect();
    Extraction { segments, ..Extraction::default() }
}

fn odometry(delta: Pose2) -> OdometryIncrement {
    OdometryIncrement { timestamp: 0.0, delta, covariance: Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 4e-5)) }
}

fn setup(particles: usize) -> (Slam, OdometryIncrement, Extraction) {
    let mut slam = Slam::new(SlamConfig {
        filter: FilterKind::Particle,
        particle: ParticleConfig { particles, ..ParticleConfig::default() },
        ..SlamConfig::default()
    });
    let walls = walls(200);
    let step = Pose2::new(0.1, 0.0, 0.0);
    let mut truth = Pose2::new(0.0, 0.0, 0.0);
    for _ in 0..40 {
        slam.predict(&odometry(step));
        truth = truth.compose(step);
        slam.update(&scan(&walls, truth));
    }
    truth = truth.compose(step);
    (slam, odometry(step), scan(&walls, truth))
}

fn bench_particle(c: &mut Criterion) {
    let mut group = c.benchmark_group("particle_predict_update_12_obs");
    for particles in [10, 30, 100] {
        let (slam, odo, obs) = setup(particles);
        let mut check = slam.clone();
        check.predict(&odo);
        assert!(check.update(&obs).num_matched() >= 8, "the bench scan should match the map");
        group.bench_with_input(BenchmarkId::from_parameter(particles), &particles, |b, _| {
            b.iter_batched_ref(
                || slam.clone(),
                |s| {
                    s.predict(black_box(&odo));
                    black_box(s.update(black_box(&obs)))
                },
                BatchSize::LargeInput,
            );
        });
    }
    group.finish();
}

criterion_group!(benches, bench_particle);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
