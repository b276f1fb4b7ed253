//! A synthetic line world for the filter, chain and consistency tests (no simulator): true wall
//! segments, a 360° ray-cast scanner at the robot origin, and observations whose (α, r) noise is
//! drawn from exactly the covariance they report (that of a least-squares fit of the hit points
//! with perpendicular noise σ), plus corners where two visible walls meet at a shared vertex,
//! and noisy odometry from a motion model.

#![allow(dead_code)]

use nalgebra::{Matrix2, Point2, Vector2};
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use smartrob_slam::sensor::{OdometryIncrement, OdometryNoiseModel};
use smartrob_slam::{Corner, Extraction, Line, LineObservation, Pose2, Segment};

/// True walls: zero-thickness segments in the world frame.
#[derive(Debug, Clone, Default)]
pub struct World {
    pub walls: Vec<[Point2<f64>; 2]>,
}

impl World {
    pub fn polyline(mut self, points: &[(f64, f64)], closed: bool) -> Self {
        let n = points.len();
        let edges = if closed { n } else { n - 1 };
        for i in 0..edges {
            let (a, b) = (points[i], points[(i + 1) % n]);
            self.walls.push([Point2::new(a.0, a.1), Point2::new(b.0, b.1)]);
        }
        self
    }

    /// An axis-aligned rectangle (room outline or box) from its corners.
    pub fn rectangle(self, min: (f64, f64), max: (f64, f64)) -> Self {
        self.polyline(&[(min.0, min.1), (max.0, min.1), (max.0, max.1), (min.0, max.1)], true)
    }

    pub fn line_of(&self, wall: usize) -> Line {
        let [a, b] = self.walls[wall];
        Line::through(a, b).expect("walls have length")
    }
}

/// The scanner model.
#[derive(Debug, Clone, Copy)]
pub struct Scanner {
    pub beams: usize,
    pub max_range: f64,
    /// Perpendicular σ of a hit point, metres.
    pub sigma: f64,
    pub min_beams: usize,
    pub min_length: f64,
}

impl Default for Scanner {
    fn default() -> Self {
        Scanner { beams: 360, max_range: 8.0, sigma: 0.01, min_beams: 6, min_length: 0.3 }
    }
}

/// One synthetic extraction and, per segment, the wall it comes from.
#[derive(Debug, Clone)]
pub struct Observed {
    pub extraction: Extraction,
    pub sources: Vec<usize>,
}

pub fn normal(rng: &mut StdRng) -> f64 {
    StandardNormal.sample(rng)
}

fn cast(world: &World, origin: Point2<f64>, dir: Vector2<f64>, max_range: f64) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for (i, [a, b]) in world.walls.iter().enumerate() {
        let e = b - a;
        let denom = dir.x * (-e.y) - dir.y * (-e.x);
        if denom.abs() < 1e-12 {
            continue;
        }
        let w = a - origin;
        // origin + t·dir = a + u·e
        let t = (w.x * (-e.y) - w.y * (-e.x)) / denom;
        let u = (dir.x * w.y - dir.y * w.x) / denom;
        if t > 1e-9 && t <= max_range && (-1e-9..=1.0 + 1e-9).contains(&u) && best.is_none_or(|(_, bt)| t < bt) {
            best = Some((i, t));
        }
    }
    best
}

/// Scans `world` from `pose_world_robot`: runs of consecutive beams on one wall become
/// observations (if long enough) with noise drawn from their own covariance.
pub fn observe(world: &World, pose_world_robot: Pose2, scanner: &Scanner, rng: &mut StdRng) -> Observed {
    let n = scanner.beams;
    let step = std::f64::consts::TAU / n as f64;
    let origin = Point2::new(pose_world_robot.x, pose_world_robot.y);
    // Per beam: (wall, hit point in the robot frame).
    let hits: Vec<Option<(usize, Point2<f64>)>> = (0..n)
        .map(|k| {
            let bearing = -std::f64::consts::PI + (k as f64 + 0.5) * step;
            let heading = pose_world_robot.phi + bearing;
            let dir = Vector2::new(heading.cos(), heading.sin());
            cast(world, origin, dir, scanner.max_range)
                .map(|(w, t)| (w, Point2::new(t * bearing.cos(), t * bearing.sin())))
        })
        .collect();
    // Runs of equal walls, in beam order, joined across the seam.
    let mut runs: Vec<(usize, Vec<usize>)> = Vec::new();
    for (k, hit) in hits.iter().enumerate() {
        let Some((w, _)) = *hit else { continue };
        match runs.last_mut() {
            Some((rw, beams)) if *rw == w && *beams.last().unwrap() == k - 1 => beams.push(k),
            _ => runs.push((w, vec![k])),
        }
    }
    if runs.len() > 1 {
        let (first_wall, first_start) = (runs[0].0, runs[0].1[0]);
        let last = runs.last().unwrap();
        if first_start == 0 && last.0 == first_wall && *last.1.last().unwrap() == n - 1 {
            let (_, mut tail) = runs.pop().unwrap();
            tail.extend(runs[0].1.iter().copied());
            runs[0].1 = tail;
        }
    }
    let mut points = Vec::new();
    for h in hits.iter().flatten() {
        let p = h.1;
        let range = p.coords.norm();
        let noisy = range + scanner.sigma * normal(rng);
        points.push(Point2::from(p.coords * (noisy / range)));
    }
    let mut segments = Vec::new();
    let mut sources = Vec::new();
    let mut run_segment = Vec::new();
    for (wall, beams) in &runs {
        let pts: Vec<Point2<f64>> = beams.iter().map(|&k| hits[k].unwrap().1).collect();
        let (first, last) = (pts[0], *pts.last().unwrap());
        if beams.len() < scanner.min_beams || (last - first).norm() < scanner.min_length {
            run_segment.push(None);
            continue;
        }
        let true_in_robot = world.line_of(*wall).to_child(pose_world_robot).0;
        let t: Vec<f64> = pts.iter().map(|p| true_in_robot.abscissa(*p)).collect();
        let m = t.len() as f64;
        let mean = t.iter().sum::<f64>() / m;
        let spread: f64 = t.iter().map(|v| (v - mean).powi(2)).sum();
        let s2 = scanner.sigma * scanner.sigma;
        let var_alpha = s2 / spread;
        let cov = Matrix2::new(var_alpha, mean * var_alpha, mean * var_alpha, s2 / m + mean * mean * var_alpha);
        let l = cov.cholesky().expect("fit covariance is positive definite").l();
        let noise = l * Vector2::new(normal(rng), normal(rng));
        let line = Line::new(true_in_robot.alpha + noise[0], true_in_robot.r + noise[1]);
        run_segment.push(Some(segments.len()));
        segments.push(LineObservation {
            line,
            covariance: cov,
            endpoints: Segment::new(line.project(first), line.project(last)),
            num_points: beams.len(),
        });
        sources.push(*wall);
    }
    // Corners: consecutive runs on adjacent beams whose walls share a vertex near both hits.
    let mut corners = Vec::new();
    let r = runs.len();
    for i in 0..r {
        let j = (i + 1) % r;
        if i == j {
            break;
        }
        let (Some(si), Some(sj)) = (run_segment[i], run_segment[j]) else {
            continue;
        };
        let (wi, wj) = (runs[i].0, runs[j].0);
        let (ki, kj) = (*runs[i].1.last().unwrap(), runs[j].1[0]);
        if (ki + 1) % n != kj {
            continue;
        }
        let shared = world.walls[wi].iter().find(|p| world.walls[wj].iter().any(|q| (*p - *q).norm() < 1e-9));
        if let Some(vertex) = shared {
            let in_robot = pose_world_robot.inverse_transform_point(*vertex);
            let near = |p: Point2<f64>| (p - in_robot).norm() < 0.3;
            if near(hits[ki].unwrap().1) && near(hits[kj].unwrap().1) {
                corners.push(Corner { first: si, second: sj, point: in_robot });
            }
        }
    }
    let point_segment = vec![None; points.len()];
    Observed { extraction: Extraction { segments, corners, points, point_segment, origins: Vec::new() }, sources }
}

/// The odometry a robot measures for the true motion `delta`: delta plus noise drawn from the
/// model's covariance, reported with the model's covariance of the measured increment.
pub fn odometry(delta: Pose2, model: &OdometryNoiseModel, rng: &mut StdRng) -> OdometryIncrement {
    let cov = model.covariance(delta);
    let l = cov.cholesky().map(|c| c.l()).unwrap_or_else(nalgebra::Matrix3::zeros);
    let w = l * nalgebra::Vector3::new(normal(rng), normal(rng), normal(rng));
    let measured = Pose2::new(delta.x + w[0], delta.y + w[1], delta.phi + w[2]);
    OdometryIncrement { timestamp: 0.0, delta: measured, covariance: model.covariance(measured) }
}

/// Increments that take the robot through `poses` (world frame), in steps of at most
/// `max_step` metres and `max_turn` radians.
pub fn path(poses: &[Pose2], max_step: f64, max_turn: f64) -> Vec<Pose2> {
    let mut out = vec![poses[0]];
    for w in poses.windows(2) {
        let (a, b) = (w[0], w[1]);
        let rel = a.between(b);
        let steps = ((rel.x.hypot(rel.y) / max_step).ceil()).max((rel.phi.abs() / max_turn).ceil()).max(1.0) as usize;
        for k in 1..=steps {
            let t = k as f64 / steps as f64;
            out.push(Pose2::new(
                a.x + (b.x - a.x) * t,
                a.y + (b.y - a.y) * t,
                a.phi + smartrob_slam::wrap_angle(b.phi - a.phi) * t,
            ));
        }
    }
    out
}
