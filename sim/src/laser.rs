//! The simulated SICK LMS200 pair: exact ranges by one pass over the world's segments and
//! circles per scan (the fast path), then the truncated-Gaussian radial error and the range
//! limits. Entry points: [`RayScene`], [`LaserModel`].
//!
//! The fast path works in the sensor frame in `f64`: each candidate segment is culled by
//! distance and half-plane, its angular extent seen from the sensor picks the few beams that
//! can hit it, and only those beams are intersected with it. A test checks it against
//! rapier's query pipeline (the plain path, [`crate::Simulator::exact_ranges`]).

use crate::config::LaserConfig;
use crate::geom::cross;
use crate::noise::{truncated_gaussian, SimRng};
use crate::world::World;
use nalgebra::{Point2, Vector2};
use smartrob_slam::{LaserScan, Pose2};
use std::f64::consts::TAU;

/// The world's ray-visible geometry as plain `f64` segments and circles, for the fast path.
#[derive(Debug, Clone)]
pub struct RayScene {
    segments: Vec<[Point2<f64>; 2]>,
    circles: Vec<(Point2<f64>, f64)>,
}

impl RayScene {
    /// Every wall edge, box side and polygon side, and every pillar, of `world`.
    #[must_use]
    pub fn new(world: &World) -> Self {
        RayScene { segments: world.edges(), circles: world.circles.iter().map(|c| (c.center, c.radius)).collect() }
    }

    /// Distance from `p` (world frame) to the nearest segment or pillar surface, metres
    /// (zero inside a pillar; `f64::INFINITY` for an empty scene).
    #[must_use]
    pub fn distance_to(&self, p: Point2<f64>) -> f64 {
        let mut best = f64::INFINITY;
        for &[a, b] in &self.segments {
            best = best.min(crate::geom::point_segment_distance(p, a, b));
        }
        for &(c, r) in &self.circles {
            best = best.min(((p - c).norm() - r).max(0.0));
        }
        best
    }

    /// Exact range of every beam of a scanner at `pose_world_sensor`: beam `i` at bearing
    /// `angle_min + i·angle_increment`; `f64::INFINITY` where nothing lies within `range_max`.
    /// Writes into `ranges` (resized to `beam_count`). Builds the beam fan each call; use
    /// [`RayScene::cast_fan`] with a kept [`BeamFan`] in loops.
    pub fn cast(&self, pose_world_sensor: Pose2, cfg: &LaserConfig, ranges: &mut Vec<f64>) {
        self.cast_fan(pose_world_sensor, &BeamFan::new(cfg), ranges);
    }

    /// [`RayScene::cast`] with a precomputed beam fan.
    pub fn cast_fan(&self, pose_world_sensor: Pose2, fan: &BeamFan, ranges: &mut Vec<f64>) {
        let cfg = &fan.cfg;
        let n = cfg.beam_count;
        ranges.clear();
        ranges.resize(n, f64::INFINITY);
        let origin = Point2::new(pose_world_sensor.x, pose_world_sensor.y);
        let (s, c) = pose_world_sensor.phi.sin_cos();
        let to_sensor = |p: Point2<f64>| {
            let d = p - origin;
            Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
        };
        let max = cfg.range_max;
        let fov_lo = cfg.angle_min;
        let fov_hi = cfg.angle_min + cfg.angle_increment * (n - 1) as f64;
        // Beams can only reach the half-plane x ≥ 0 of the sensor when the field is within
        // ±90°; a wider field disables that cull.
        let half_plane =
            fov_lo >= -std::f64::consts::FRAC_PI_2 - 1e-12 && fov_hi <= std::f64::consts::FRAC_PI_2 + 1e-12;
        let inv_inc = 1.0 / cfg.angle_increment;
        let beam_dir = |i: usize| fan.dirs[i];
        let beam_range = |lo: f64, hi: f64| -> Option<(usize, usize)> {
            let lo = ((lo - fov_lo) * inv_inc - 1e-9).ceil().max(0.0);
            let hi = ((hi - fov_lo) * inv_inc + 1e-9).floor().min((n - 1) as f64);
            (lo <= hi).then_some((lo as usize, hi as usize))
        };
        // The beam index ranges an angular interval [lo, hi] covers, trying it as given and
        // shifted by ±2π (an interval may cross the ±π cut).
        let candidate_beams =
            |lo: f64, hi: f64| [0.0, -TAU, TAU].into_iter().filter_map(move |shift| beam_range(lo + shift, hi + shift));

        for &[a, b] in &self.segments {
            let pa = to_sensor(a);
            let pb = to_sensor(b);
            if half_plane && pa.x < 0.0 && pb.x < 0.0 {
                continue;
            }
            let e = pb - pa;
            // Distance from the sensor to the segment.
            let len2 = e.norm_squared();
            let t0 = (-pa.dot(&e) / len2).clamp(0.0, 1.0);
            let closest = pa + e * t0;
            if closest.norm_squared() > max * max {
                continue;
            }
            let through_origin = closest.norm_squared() < 1e-24;
            let (lo, hi) = if through_origin {
                (fov_lo, fov_hi)
            } else {
                let ta = pa.y.atan2(pa.x);
                let sweep = cross(pa, pb).atan2(pa.dot(&pb));
                if sweep >= 0.0 {
                    (ta, ta + sweep)
                } else {
                    (ta + sweep, ta)
                }
            };
            for (i_lo, i_hi) in candidate_beams(lo, hi) {
                for (i, range) in ranges.iter_mut().enumerate().take(i_hi + 1).skip(i_lo) {
                    let d = beam_dir(i);
                    let denom = cross(d, e);
                    if denom == 0.0 {
                        continue; // parallel: a grazing beam sees the neighbouring edges
                    }
                    let dist = cross(pa, e) / denom;
                    let t = cross(pa, d) / denom;
                    if (-1e-12..=1.0 + 1e-12).contains(&t) && dist >= 0.0 && dist < *range {
                        *range = dist;
                    }
                }
            }
        }

        for &(center, radius) in &self.circles {
            let pc = to_sensor(center);
            let d2 = pc.norm_squared();
            let d = d2.sqrt();
            if d - radius > max || (half_plane && pc.x < -radius) {
                continue;
            }
            let (lo, hi) = if d <= radius {
                (fov_lo, fov_hi)
            } else {
                let tc = pc.y.atan2(pc.x);
                let w = (radius / d).asin();
                (tc - w, tc + w)
            };
            for (i_lo, i_hi) in candidate_beams(lo, hi) {
                for (i, range) in ranges.iter_mut().enumerate().take(i_hi + 1).skip(i_lo) {
                    let dir = beam_dir(i);
                    let along = dir.dot(&pc);
                    let disc = along * along - (d2 - radius * radius);
                    if disc < 0.0 {
                        continue;
                    }
                    let root = disc.sqrt();
                    let dist = if along - root >= 0.0 {
                        along - root
                    } else if along + root >= 0.0 {
                        0.0 // inside the pillar: a solid shape reports contact at once
                    } else {
                        continue;
                    };
                    if dist < *range {
                        *range = dist;
                    }
                }
            }
        }

        for r in ranges.iter_mut() {
            if *r > max {
                *r = f64::INFINITY;
            }
        }
    }
}

/// The unit directions of a scanner's beams in its own frame, computed once per configuration.
#[derive(Debug, Clone)]
pub struct BeamFan {
    cfg: LaserConfig,
    dirs: Vec<Vector2<f64>>,
}

impl BeamFan {
    /// The fan of `cfg`'s beams.
    #[must_use]
    pub fn new(cfg: &LaserConfig) -> Self {
        let dirs = (0..cfg.beam_count)
            .map(|i| {
                let (s, c) = (cfg.angle_min + cfg.angle_increment * i as f64).sin_cos();
                Vector2::new(c, s)
            })
            .collect();
        BeamFan { cfg: *cfg, dirs }
    }
}

/// The LMS200 measurement model: exact ranges plus truncated Gaussian radial error, readings
/// outside `[range_min, range_max]` (after the error) reported as no return.
#[derive(Debug, Clone)]
pub struct LaserModel {
    cfg: LaserConfig,
    effective_sigma: f64,
}

impl LaserModel {
    /// The model for `cfg`.
    #[must_use]
    pub fn new(cfg: LaserConfig) -> Self {
        LaserModel { cfg, effective_sigma: cfg.effective_sigma() }
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &LaserConfig {
        &self.cfg
    }

    /// A scan from exact ranges: one error draw per beam that has a surface within range
    /// (beams with none draw nothing), then the range limits.
    pub fn measure(&self, exact: &[f64], robot_from_sensor: Pose2, timestamp: f64, rng: &mut SimRng) -> LaserScan {
        let cfg = &self.cfg;
        let ranges = exact
            .iter()
            .map(|&r| {
                if !r.is_finite() {
                    return None;
                }
                let reading = r + truncated_gaussian(rng, cfg.sigma_range, cfg.noise_bound);
                (reading >= cfg.range_min && reading <= cfg.range_max).then_some(reading)
            })
            .collect();
        LaserScan {
            timestamp,
            robot_from_sensor,
            angle_min: cfg.angle_min,
            angle_increment: cfg.angle_increment,
            range_min: cfg.range_min,
            range_max: cfg.range_max,
            sigma_range: self.effective_sigma,
            sigma_bearing: 0.0,
            ranges,
        }
    }
}
