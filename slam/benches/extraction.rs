//! Extraction of one 182-beam scan pair (two LMS200s, 91 beams at 2°, front and rear) in a
//! 6 × 4 m room with a box, with the simulator's noise. Target: ≤ 5 µs on one core.
//!
//! `cargo bench -p smartrob-slam --bench extraction`; with `EXTRACTION_CPU_SECONDS=2` it prints
//! the process CPU time per extraction instead (steadier than wall time on a shared machine).

use criterion::{criterion_group, Criterion};
use nalgebra::{Point2, Vector2};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use smartrob_slam::extraction::{ExtractionConfig, Extractor};
use smartrob_slam::{Extraction, LaserScan, Pose2, ScanSet};
use std::f64::consts::{FRAC_PI_2, PI};
use std::hint::black_box;

fn walls() -> Vec<(Point2<f64>, Point2<f64>)> {
    let rect = |x0: f64, y0: f64, x1: f64, y1: f64| {
        let c = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)];
        (0..4)
            .map(move |i| {
                let (a, b) = (c[i], c[(i + 1) % 4]);
                (Point2::new(a.0, a.1), Point2::new(b.0, b.1))
            })
            .collect::<Vec<_>>()
    };
    let mut w = rect(0.0, 0.0, 6.0, 4.0);
    w.extend(rect(3.5, 1.0, 4.5, 1.6));
    w
}

fn cast(walls: &[(Point2<f64>, Point2<f64>)], o: Point2<f64>, d: Vector2<f64>) -> Option<f64> {
    let mut best: Option<f64> = None;
    for (a, b) in walls {
        let e = b - a;
        let denom = d.x * e.y - d.y * e.x;
        if denom.abs() < 1e-12 {
            continue;
        }
        let q = a - o;
        let t = (q.x * e.y - q.y * e.x) / denom;
        let s = (q.x * d.y - q.y * d.x) / denom;
        if t > 1e-9 && (0.0..=1.0).contains(&s) && best.is_none_or(|bt| t < bt) {
            best = Some(t);
        }
    }
    best
}

/// The scan pair seen from `pose_world_robot`, ray-cast with truncated Gaussian noise.
fn scan_pair(pose_world_robot: Pose2, seed: u64) -> ScanSet {
    let mut rng = StdRng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 0.010).unwrap();
    let walls = walls();
    let scans = [Pose2::new(0.12, 0.0, 0.0), Pose2::new(-0.12, 0.0, PI)]
        .into_iter()
        .map(|robot_from_sensor| {
            let world_from_sensor = pose_world_robot * robot_from_sensor;
            let origin = Point2::new(world_from_sensor.x, world_from_sensor.y);
            let ranges = (0..91)
                .map(|i| {
                    let b = world_from_sensor.phi - FRAC_PI_2 + (2.0 * i as f64).to_radians();
                    cast(&walls, origin, Vector2::new(b.cos(), b.sin())).filter(|t| *t <= 8.0).map(|t| {
                        let noise: f64 = loop {
                            let e: f64 = normal.sample(&mut rng);
                            if e.abs() <= 0.02 {
                                break e;
                            }
                        };
                        t + noise
                    })
                })
                .collect();
            LaserScan {
                timestamp: 0.0,
                robot_from_sensor,
                angle_min: -FRAC_PI_2,
                angle_increment: 2f64.to_radians(),
                range_min: 0.1,
                range_max: 8.0,
                sigma_range: 0.0088,
                sigma_bearing: 0.0,
                ranges,
            }
        })
        .collect();
    ScanSet { timestamp: 0.0, scans }
}

/// Three scan pairs from different poses, cycled so that branch predictors do not learn one.
fn scenes() -> Vec<ScanSet> {
    [Pose2::new(2.2, 1.7, 0.3), Pose2::new(1.2, 3.0, -2.0), Pose2::new(5.0, 0.8, 1.4)]
        .into_iter()
        .enumerate()
        .map(|(k, pose)| scan_pair(pose, k as u64))
        .collect()
}

fn bench_extraction(c: &mut Criterion) {
    let sets = scenes();
    let mut extractor = Extractor::new(ExtractionConfig::default());
    let mut out = Extraction::default();
    for set in &sets {
        extractor.extract_into(set, &mut out);
        assert!(out.segments.len() >= 4, "bench scene extracts {} segments", out.segments.len());
    }
    let mut group = c.benchmark_group("extraction");
    group.bench_function("scan_pair_182_beams_extract_into", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % sets.len();
            extractor.extract_into(black_box(&sets[k]), &mut out);
            black_box(out.segments.len())
        });
    });
    group.bench_function("scan_pair_182_beams_extract", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % sets.len();
            black_box(extractor.extract(black_box(&sets[k])))
        });
    });
    group.finish();
}

/// User + system CPU time of this process, seconds (Linux; `None` elsewhere).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let after_name = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = after_name.split_whitespace().collect();
    // Fields 14 and 15 of stat(5) (utime, stime) are 11 and 12 after the name; ticks of 1/100 s.
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// CPU time per extraction over at least `seconds` of CPU time: on a shared machine the wall
/// clock that criterion reports also counts the time other processes hold the core.
fn cpu_time(seconds: f64) {
    let sets = scenes();
    let mut extractor = Extractor::new(ExtractionConfig::default());
    let mut out = Extraction::default();
    let Some(start) = cpu_seconds() else {
        println!("CPU time unavailable");
        return;
    };
    let (mut iterations, mut spent) = (0usize, 0.0);
    while spent < seconds && iterations < 100_000_000 {
        for k in 0..1000 {
            extractor.extract_into(black_box(&sets[k % sets.len()]), &mut out);
            black_box(out.segments.len());
        }
        iterations += 1000;
        spent = cpu_seconds().unwrap_or(f64::INFINITY) - start;
    }
    println!(
        "extract_into, 182-beam scan pair: {:.2} µs CPU time per call ({iterations} calls)",
        1e6 * spent / iterations as f64
    );
}

criterion_group!(benches, bench_extraction);

fn main() {
    if let Some(seconds) = std::env::var("EXTRACTION_CPU_SECONDS").ok().and_then(|v| v.parse().ok()) {
        cpu_time(seconds);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
