//! EKF predict + update with 10 observations against maps of 10, 50, 100, 200 and 500 lines,
//! for the full and the simplified filter (target: ≤ 0.3 ms at 200 lines for the full EKF).
//!
//! The map: short walls (0.8 m) on a 1.5 m grid with varied orientations, created from a pose
//! that already carries uncertainty, so the full covariance is dense. One iteration: a small
//! odometry increment, then an update with 10 noise-free re-observations of 10 map lines
//! (gating against every line, association, the update and map maintenance all included).
//!
//! `cargo bench -p smartrob-slam --bench ekf`

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use nalgebra::{Matrix2, Matrix3, Point2, Vector3};
use smartrob_slam::filter::{Association, FilterKind, Slam, SlamConfig};
use smartrob_slam::{Extraction, Line, LineObservation, OdometryIncrement, Pose2};
use std::hint::black_box;

const SIZES: [usize; 5] = [10, 50, 100, 200, 500];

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

fn observation(wall: &[Point2<f64>; 2], pose_map_robot: Pose2) -> LineObservation {
    let [a, b] = wall.map(|p| pose_map_robot.inverse_transform_point(p));
    let line = Line::through(a, b).expect("walls have length");
    LineObservation {
        line,
        covariance: Matrix2::new(1e-4, 0.0, 0.0, 1e-4),
        endpoints: [line.project(a), line.project(b)],
        num_points: 20,
    }
}

fn odometry(delta: Pose2) -> OdometryIncrement {
    OdometryIncrement { timestamp: 0.0, delta, covariance: Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 4e-5)) }
}

/// A map of `n` lines and the workload: one increment and 10 observations.
fn setup(filter: FilterKind, n: usize) -> (Slam, OdometryIncrement, Extraction) {
    let mut slam = Slam::new(SlamConfig { filter, association: Association::Jcbb, ..SlamConfig::default() });
    let walls = walls(n);
    let step = Pose2::new(0.05, 0.0, 0.01);
    slam.predict(&odometry(step));
    let mut truth = step;
    let all = Extraction { segments: walls.iter().map(|w| observation(w, truth)).collect(), ..Extraction::default() };
    let report = slam.update(&all);
    assert_eq!(slam.lines().len(), n, "{report:?}");
    // A few rounds of the workload itself so that the robot–map correlations are realistic.
    for _ in 0..5 {
        truth = truth.compose(step);
        slam.predict(&odometry(step));
        let ten = Extraction {
            segments: walls.iter().step_by(n / 10).take(10).map(|w| observation(w, truth)).collect(),
            ..Extraction::default()
        };
        let report = slam.update(&ten);
        assert_eq!(report.num_matched(), 10, "{report:?}");
    }
    truth = truth.compose(step);
    let ten = Extraction {
        segments: walls.iter().step_by(n / 10).take(10).map(|w| observation(w, truth)).collect(),
        ..Extraction::default()
    };
    (slam, odometry(step), ten)
}

fn bench_ekf(c: &mut Criterion) {
    let mut group = c.benchmark_group("ekf_predict_update_10_obs");
    for filter in [FilterKind::Full, FilterKind::Simplified] {
        for n in SIZES {
            let (slam, odo, ten) = setup(filter, n);
            let mut check = slam.clone();
            check.predict(&odo);
            assert_eq!(check.update(&ten).num_matched(), 10);
            group.bench_with_input(BenchmarkId::new(filter.to_string(), n), &n, |b, _| {
                b.iter_batched_ref(
                    || slam.clone(),
                    |s| {
                        s.predict(black_box(&odo));
                        black_box(s.update(black_box(&ten)))
                    },
                    BatchSize::LargeInput,
                );
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_ekf);
criterion_main!(benches);
