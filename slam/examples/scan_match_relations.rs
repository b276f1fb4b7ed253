//! How well the scan matcher alone measures short motions of a real log, against the log's
//! benchmark relations: for every relation at most 2 s long, the odometry's motion and the
//! matched one (`ReferenceScan::match_scan`, with `LOG_SCAN_MATCHING`'s search radius and the
//! given point σ) against the relation's.
//!
//! `cargo run --release -p smartrob-slam --example scan_match_relations -- LOG.clf.gz LOG.relations [POINT_SIGMA]`

use nalgebra::{Matrix3, Point2, Vector3};
use smartrob_slam::log::{open_log, LogOptions};
use smartrob_slam::scanmatch::{ReferenceScan, ScanMatchConfig};
use smartrob_slam::Pose2;
use std::collections::HashMap;
use std::path::Path;

/// A motion error: metres, degrees.
type Error = (f64, f64);

fn summary(mut errors: Vec<Error>) -> String {
    let n = errors.len();
    if n == 0 {
        return "no relations".to_string();
    }
    errors.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (rot_median, rot_p90) = (errors[n / 2].1, errors[n * 9 / 10].1);
    let rot_big = errors.iter().filter(|e| e.1 > 2.0).count();
    errors.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (tr_median, tr_p90) = (errors[n / 2].0, errors[n * 9 / 10].0);
    let tr_big = errors.iter().filter(|e| e.0 > 0.1).count();
    format!(
        "{n} relations: rotation median {rot_median:.2}°, p90 {rot_p90:.2}°, {rot_big} above 2°; \
         translation median {tr_median:.3} m, p90 {tr_p90:.3} m, {tr_big} above 0.1 m"
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(log), Some(relations)) = (args.get(1), args.get(2)) else {
        return Err("usage: scan_match_relations LOG RELATIONS [POINT_SIGMA]".into());
    };
    let point_sigma = args.get(3).map_or(Ok(0.05), |s| s.parse::<f64>())?;
    let config = ScanMatchConfig { point_sigma, ..ScanMatchConfig::default() };
    // Every scan's points (robot frame, readings under 20 m) and odometry pose, by timestamp (ms).
    let mut scans: HashMap<i64, (Vec<Point2<f64>>, Pose2)> = HashMap::new();
    let reader = open_log(Path::new(log), LogOptions::default())?;
    for record in reader {
        let record = record?;
        let mut points = Vec::new();
        for scan in &record.frame.scans.scans {
            for (i, range) in scan.ranges.iter().enumerate() {
                if let Some(r) = range.filter(|r| *r < 20.0) {
                    let b = scan.angle_min + i as f64 * scan.angle_increment;
                    points.push(scan.robot_from_sensor.transform_point(Point2::new(r * b.cos(), r * b.sin())));
                }
            }
        }
        scans.insert((record.frame.timestamp * 1000.0).round() as i64, (points, record.pose_odom));
    }
    let (mut odometry, mut matched, mut refused) = (Vec::new(), Vec::new(), 0);
    let key = |t: f64| (t * 1000.0).round() as i64;
    for line in std::fs::read_to_string(relations)?.lines() {
        let v: Vec<f64> = line.split_whitespace().map(str::parse).collect::<Result<_, _>>()?;
        if v.len() < 8 || v[1] - v[0] > 2.0 {
            continue;
        }
        let (Some(a), Some(b)) = (scans.get(&key(v[0])), scans.get(&key(v[1]))) else { continue };
        let truth = Pose2::new(v[2], v[3], v[7]);
        let odo = a.1.between(b.1);
        let error = |p: Pose2| {
            let e = truth.between(p);
            (e.x.hypot(e.y), e.phi.abs().to_degrees())
        };
        odometry.push(error(odo));
        // A prior as loose as the log runs' odometry model over such a motion.
        let d = odo.x.hypot(odo.y);
        let sigma = Vector3::new(0.05 * d + 0.01, 0.05 * d + 0.01, 0.1 * odo.phi.abs() + 0.15 * d + 0.01);
        let prior = Matrix3::from_diagonal(&sigma.component_mul(&sigma));
        match ReferenceScan::new(&a.0, &config).match_scan(&b.0, odo, &prior, &config) {
            Some(m) => matched.push(error(m.delta)),
            None => refused += 1,
        }
    }
    println!("odometry:      {}", summary(odometry));
    println!("scan matching: {} ({refused} refused)", summary(matched));
    Ok(())
}
