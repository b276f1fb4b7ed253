//! The simulated SICK LMS200 pair: exact ranges by one pass over the world's segments and
//! circles per scan (the fast path), then the truncated-Gaussian radial error and the range
//! limits; with the realism effects of [`LaserConfig`] on, a second pass that also records what
//! each beam hit ([`RayScene::cast_realistic`]) and the LMS200 model of mixed pixels, incidence,
//! surfaces, bias and dropouts ([`LaserModel::measure_realistic`]). Entry points: [`RayScene`],
//! [`LaserModel`], [`BeamRay`].
//!
//! The fast path works in the sensor frame in `f64`: each candidate segment is culled by
//! distance and half-plane, its angular extent seen from the sensor picks the few beams that
//! can hit it, and only those beams are intersected with it. A test checks it against
//! rapier's query pipeline (the plain path, [`crate::Simulator::exact_ranges`]).

use crate::config::{BeamFootprint, LaserConfig};
use crate::geom::cross;
use crate::noise::{truncated_gaussian, truncated_gaussian_k, uniform01, SimRng};
use crate::world::Surface;
use crate::world::World;
use nalgebra::{Point2, Vector2};
use smartrob_slam::{LaserScan, Pose2};
use std::f64::consts::TAU;

/// The world's ray-visible geometry as plain `f64` segments and circles, for the fast path.
#[derive(Debug, Clone)]
pub struct RayScene {
    segments: Vec<[Point2<f64>; 2]>,
    surfaces: Vec<Surface>,
    circles: Vec<(Point2<f64>, f64)>,
    /// Per segment, per endpoint (a, b): the neighbouring segment sharing it and that segment's
    /// other endpoint (`None` at a free wall end). Decides which endpoints are silhouettes.
    neighbours: Vec<[Neighbour; 2]>,
    /// Unit direction of each segment, world frame.
    units: Vec<Vector2<f64>>,
}

/// The segment next to a segment's endpoint and that segment's far endpoint (`None` at a free
/// wall end).
type Neighbour = Option<(u32, Point2<f64>)>;

/// What a beam hit, from [`RayScene::cast_realistic`]: `Segment(i)` is edge `i` of
/// [`World::edges`], `Circle(i)` pillar `i`, `Mover(i)` mover `i`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hit {
    /// Nothing within range.
    Nothing,
    /// A wall, box or polygon edge.
    Segment(u32),
    /// A pillar.
    Circle(u32),
    /// A person.
    Mover(u32),
}

/// One beam of a sweep in the reference sensor frame (the sensor at the scan's reference time):
/// where its origin lies and where it points, when the sensor moved during the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamRay {
    /// Origin of the beam in the reference sensor frame, metres.
    pub origin: Vector2<f64>,
    /// Unit direction in the reference sensor frame.
    pub dir: Vector2<f64>,
}

/// The output of [`RayScene::cast_realistic`]: per beam the exact range (`f64::INFINITY` for
/// none), what it hit and the cosine of its incidence angle; and the beams whose footprint may
/// hold a silhouette edge (with the edge's bearing offset from the beam, radians).
#[derive(Debug, Clone, Default)]
pub struct BeamHits {
    /// Exact range per beam, metres.
    pub range: Vec<f64>,
    /// What each beam hit.
    pub hit: Vec<Hit>,
    /// |cos| of the angle between each beam and the normal of what it hit (1 for none); empty
    /// unless asked for.
    pub cos_incidence: Vec<f64>,
    /// `(beam, edge offset, edge distance, silhouette)` for beams whose footprint may straddle
    /// an edge: the edge's bearing from the beam (radians), its distance from the sensor (metres)
    /// and what it is the silhouette of.
    pub edge_candidates: Vec<(usize, f64, f64, Hit)>,
    /// Silhouette points (bearing, distance, of what) of the last cast, reused between calls.
    silhouettes: Vec<(f64, f64, Hit)>,
}

impl RayScene {
    /// Every wall edge, box side and polygon side, and every pillar, of `world`.
    #[must_use]
    pub fn new(world: &World) -> Self {
        let segments = world.edges();
        // Neighbours along each wall polyline and around each box and polygon, in the order of
        // `World::edges`.
        let mut neighbours = Vec::with_capacity(segments.len());
        let mut chain = |start: usize, count: usize, closed: bool| {
            for j in 0..count {
                let prev = if j > 0 { Some(start + j - 1) } else { closed.then_some(start + count - 1) };
                let next = if j + 1 < count { Some(start + j + 1) } else { closed.then_some(start) };
                let prev = prev.filter(|&p| p != start + j).map(|p| (p as u32, segments[p][0]));
                let next = next.filter(|&q| q != start + j).map(|q| (q as u32, segments[q][1]));
                neighbours.push([prev, next]);
            }
        };
        let mut start = 0;
        for w in &world.walls {
            let count = w.edges().len();
            chain(start, count, w.closed && count >= 3);
            start += count;
        }
        for _ in &world.boxes {
            chain(start, 4, true);
            start += 4;
        }
        for p in &world.polygons {
            chain(start, p.points.len(), true);
            start += p.points.len();
        }
        RayScene {
            surfaces: world.edge_surfaces(),
            circles: world.circles.iter().map(|c| (c.center, c.radius)).collect(),
            neighbours,
            units: segments.iter().map(|[a, b]| (b - a).normalize()).collect(),
            segments,
        }
    }

    /// The surface of segment `i`.
    #[must_use]
    pub fn surface(&self, hit: Hit) -> Surface {
        match hit {
            Hit::Segment(i) => self.surfaces[i as usize],
            _ => Surface::Matte,
        }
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
        self.cast_fan(pose_world_sensor, &BeamFan::new(cfg), &[], ranges, None);
    }

    /// [`RayScene::cast`] with a precomputed beam fan, and `movers` (centre, radius in the world
    /// frame) seen like pillars. With `hits`, also which segment each beam hit (its index in
    /// [`World::edges`] order; `u32::MAX` for nothing, a pillar or a mover).
    pub fn cast_fan(
        &self,
        pose_world_sensor: Pose2,
        fan: &BeamFan,
        movers: &[(Point2<f64>, f64)],
        ranges: &mut Vec<f64>,
        mut hits: Option<&mut Vec<u32>>,
    ) {
        let cfg = &fan.cfg;
        let n = cfg.beam_count;
        ranges.clear();
        ranges.resize(n, f64::INFINITY);
        if let Some(h) = hits.as_deref_mut() {
            h.clear();
            h.resize(n, u32::MAX);
        }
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
        let beam_dir = |i: usize| fan.dirs[i];
        let index = BeamIndex::new(cfg);
        let candidate_beams = |lo: f64, hi: f64| index.ranges(lo, hi);

        for (k, &[a, b]) in self.segments.iter().enumerate() {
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
                        if let Some(h) = hits.as_deref_mut() {
                            h[i] = k as u32;
                        }
                    }
                }
            }
        }

        for &(center, radius) in self.circles.iter().chain(movers) {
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
                    let Some(dist) = ray_circle_distance(pc, d2, beam_dir(i), radius) else {
                        continue;
                    };
                    if dist < *range {
                        *range = dist;
                        if let Some(h) = hits.as_deref_mut() {
                            h[i] = u32::MAX;
                        }
                    }
                }
            }
        }

        for (i, r) in ranges.iter_mut().enumerate() {
            if *r > max {
                *r = f64::INFINITY;
                if let Some(h) = hits.as_deref_mut() {
                    h[i] = u32::MAX;
                }
            }
        }
    }
}

impl RayScene {
    /// Exact ranges of a sweep whose beams `beams` (in the frame of `pose_world_sensor`, the
    /// sensor at the reference time) start at slightly different origins and point in slightly
    /// different directions, at most `max_offset` metres and `max_turn` radians from the nominal
    /// fan of `fan`. Records what each beam hit and its incidence; skips glass segments when
    /// `skip_glass`; lists edge candidates for mixed pixels when `footprint_edges` is given (the
    /// beam's footprint); computes the incidence when `incidence`.
    /// With zero offsets this gives the same ranges as [`RayScene::cast_fan`].
    #[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
    pub fn cast_realistic(
        &self,
        pose_world_sensor: Pose2,
        fan: &BeamFan,
        beams: &[BeamRay],
        (max_offset, max_turn): (f64, f64),
        movers: &[(Point2<f64>, f64)],
        (skip_glass, incidence): (bool, bool),
        footprint_edges: Option<BeamFootprint>,
        out: &mut BeamHits,
    ) {
        let cfg = &fan.cfg;
        let n = cfg.beam_count;
        debug_assert_eq!(beams.len(), n);
        out.range.clear();
        out.range.resize(n, f64::INFINITY);
        out.hit.clear();
        out.hit.resize(n, Hit::Nothing);
        out.cos_incidence.clear();
        out.edge_candidates.clear();
        let origin = Point2::new(pose_world_sensor.x, pose_world_sensor.y);
        let (s, c) = pose_world_sensor.phi.sin_cos();
        let to_sensor = |p: Point2<f64>| {
            let d = p - origin;
            Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
        };
        let max = cfg.range_max;
        let fov_lo = cfg.angle_min;
        let fov_hi = cfg.angle_min + cfg.angle_increment * (n - 1) as f64;
        let moving = max_offset > 0.0 || max_turn > 0.0;
        let half_plane =
            fov_lo >= -std::f64::consts::FRAC_PI_2 - 1e-12 && fov_hi <= std::f64::consts::FRAC_PI_2 + 1e-12;
        // Beams of a moving sensor start up to `max_offset` off the origin and point up to
        // `max_turn` past ±90°: they reach x down to −(max_offset + range_max·sin max_turn).
        let behind = -(max_offset + max * max_turn.min(std::f64::consts::FRAC_PI_2).sin());
        let index = BeamIndex::new(cfg);
        let candidate_beams = |lo: f64, hi: f64| index.ranges(lo, hi);
        // Angular slack for a segment or circle at distance `d` from the reference origin.
        let slack = |d: f64| {
            if moving {
                max_turn + if d > max_offset { (max_offset / d).asin() } else { std::f64::consts::PI }
            } else {
                0.0
            }
        };
        let mut edges = std::mem::take(&mut out.silhouettes); // (bearing, distance) of silhouettes
        edges.clear();

        for (k, &[a, b]) in self.segments.iter().enumerate() {
            if skip_glass && self.surfaces[k] == Surface::Glass {
                continue;
            }
            let pa = to_sensor(a);
            let pb = to_sensor(b);
            if half_plane && pa.x < behind && pb.x < behind {
                continue;
            }
            let e = pb - pa;
            let len2 = e.norm_squared();
            let t0 = (-pa.dot(&e) / len2).clamp(0.0, 1.0);
            let closest = pa + e * t0;
            let dist_closest = closest.norm();
            if dist_closest > max + max_offset {
                continue;
            }
            let through_origin = dist_closest * dist_closest < 1e-24;
            let ta = pa.y.atan2(pa.x);
            let sweep = cross(pa, pb).atan2(pa.dot(&pb));
            let (lo, hi) = if through_origin || dist_closest <= max_offset {
                (fov_lo - TAU, fov_hi + TAU)
            } else if sweep >= 0.0 {
                (ta, ta + sweep)
            } else {
                (ta + sweep, ta)
            };
            if let Some(footprint) = footprint_edges {
                // An endpoint is a silhouette when the segment's other end and the neighbour's
                // lie on the same side of the sight line through it (or it is a free end).
                let silhouette = |v: Vector2<f64>, own: Vector2<f64>, side: usize| match self.neighbours[k][side] {
                    Some((j, _)) if skip_glass && self.surfaces[j as usize] == Surface::Glass => true,
                    Some((_, w)) => {
                        let w = to_sensor(w);
                        cross(v, own - v) * cross(v, w - v) > 0.0
                    }
                    None => true,
                };
                // Only an endpoint within some beam's footprint can make a mixed pixel: most lie
                // between two beams, and need no silhouette test.
                let in_reach = |bearing: f64, dist: f64| {
                    dist > 0.0 && dist <= max && {
                        let h = footprint_reach(footprint, dist, max_turn);
                        index.covers_any(bearing - h, bearing + h)
                    }
                };
                let (da, db) = (pa.norm(), pb.norm());
                if in_reach(ta, da) && silhouette(pa, pb, 0) {
                    edges.push((ta, da, Hit::Segment(k as u32)));
                }
                if in_reach(ta + sweep, db) && silhouette(pb, pa, 1) {
                    edges.push((ta + sweep, db, Hit::Segment(k as u32)));
                }
            }
            let m = slack(dist_closest);
            let (lo, hi) = if lo < fov_lo - 1.0 { (fov_lo, fov_hi) } else { (lo - m, hi + m) };
            for (i_lo, i_hi) in candidate_beams(lo, hi) {
                for i in i_lo..=i_hi {
                    let BeamRay { origin: o, dir: d } = beams[i];
                    let denom = cross(d, e);
                    if denom == 0.0 {
                        continue;
                    }
                    let po = pa - o;
                    let dist = cross(po, e) / denom;
                    let t = cross(po, d) / denom;
                    if (-1e-12..=1.0 + 1e-12).contains(&t) && dist >= 0.0 && dist < out.range[i] {
                        out.range[i] = dist;
                        out.hit[i] = Hit::Segment(k as u32);
                    }
                }
            }
        }

        let n_circles = self.circles.len();
        for (k, &(center, radius)) in self.circles.iter().chain(movers).enumerate() {
            let pc = to_sensor(center);
            let d2 = pc.norm_squared();
            let d = d2.sqrt();
            if d - radius > max + max_offset {
                continue;
            }
            let id = if k < n_circles { Hit::Circle(k as u32) } else { Hit::Mover((k - n_circles) as u32) };
            let (lo, hi) = if d <= radius + max_offset {
                (fov_lo, fov_hi)
            } else {
                let tc = pc.y.atan2(pc.x);
                let w = (radius / d).asin();
                if footprint_edges.is_some() {
                    let tangent = (d2 - radius * radius).max(0.0).sqrt();
                    edges.push((tc - w, tangent, id));
                    edges.push((tc + w, tangent, id));
                }
                let m = slack(d - radius);
                (tc - w - m, tc + w + m)
            };
            for (i_lo, i_hi) in candidate_beams(lo, hi) {
                for i in i_lo..=i_hi {
                    let BeamRay { origin: o, dir } = beams[i];
                    let rel = pc - o;
                    let Some(dist) = ray_circle_distance(rel, rel.norm_squared(), dir, radius) else {
                        continue;
                    };
                    if dist < out.range[i] {
                        out.range[i] = dist;
                        out.hit[i] = id;
                    }
                }
            }
        }

        for (range, hit) in out.range.iter_mut().zip(out.hit.iter_mut()) {
            if *range > max {
                *range = f64::INFINITY;
                *hit = Hit::Nothing;
            }
        }
        if incidence {
            let (range, hit) = (&out.range, &out.hit);
            out.cos_incidence.extend(beams.iter().zip(range.iter().zip(hit)).map(
                |(&BeamRay { origin: o, dir }, (&range, &hit))| match hit {
                    Hit::Nothing => 1.0,
                    Hit::Segment(k) => {
                        // The segment's unit direction in the sensor frame.
                        let u = self.units[k as usize];
                        (cross(dir, Vector2::new(c * u.x + s * u.y, -s * u.x + c * u.y))).abs()
                    }
                    Hit::Circle(_) | Hit::Mover(_) => {
                        let (center, radius) = match hit {
                            Hit::Circle(k) => self.circles[k as usize],
                            Hit::Mover(k) => movers[k as usize],
                            _ => unreachable!("matched above"),
                        };
                        let p = o + dir * range;
                        let normal = (p - to_sensor(center)) / radius;
                        dir.dot(&normal).abs().min(1.0)
                    }
                },
            ));
        }

        if let Some(footprint) = footprint_edges {
            for &(bearing, dist, of) in &edges {
                if !(dist > 0.0 && dist <= max) {
                    continue;
                }
                let h = footprint.half_angle(dist) + max_turn;
                for (i_lo, i_hi) in candidate_beams(bearing - h, bearing + h) {
                    for i in i_lo..=i_hi {
                        // A silhouette behind what the beam hits is hidden.
                        if out.range[i] < dist - 0.05 {
                            continue;
                        }
                        let BeamRay { dir, .. } = beams[i];
                        let offset = smartrob_slam::wrap_angle(bearing - dir.y.atan2(dir.x));
                        if offset.abs() <= h && !out.edge_candidates.iter().any(|(j, ..)| *j == i) {
                            out.edge_candidates.push((i, offset, dist, of));
                        }
                    }
                }
            }
        }
        out.silhouettes = edges;
    }

    /// The distance along the ray from `origin` along `dir` (world frame) to `hit`, if the ray
    /// meets it.
    fn ray_to(&self, origin: Point2<f64>, dir: Vector2<f64>, hit: Hit, movers: &[(Point2<f64>, f64)]) -> Option<f64> {
        let circle = |(center, radius): (Point2<f64>, f64)| {
            let rel = center - origin;
            ray_circle_distance(rel, rel.norm_squared(), dir, radius)
        };
        match hit {
            Hit::Nothing => None,
            Hit::Segment(k) => {
                let [a, b] = self.segments[k as usize];
                let e = b - a;
                let denom = cross(dir, e);
                if denom == 0.0 {
                    return None;
                }
                let po = a - origin;
                let dist = cross(po, e) / denom;
                let t = cross(po, dir) / denom;
                ((-1e-12..=1.0 + 1e-12).contains(&t) && dist >= 0.0).then_some(dist)
            }
            Hit::Circle(k) => circle(self.circles[k as usize]),
            Hit::Mover(k) => circle(movers[k as usize]),
        }
    }

    /// The first hit of one ray among `near` (the surfaces around a footprint: what the beam and
    /// its neighbours hit, the silhouette and its neighbour segment), falling back to the whole
    /// scene when the ray meets none of them.
    pub(crate) fn cast_ray_near(
        &self,
        origin: Point2<f64>,
        dir: Vector2<f64>,
        max: f64,
        movers: &[(Point2<f64>, f64)],
        skip_glass: bool,
        near: &[Hit],
    ) -> (f64, Hit) {
        let mut best = (f64::INFINITY, Hit::Nothing);
        for &h in near {
            if let Some(d) = self.ray_to(origin, dir, h, movers) {
                if d < best.0 {
                    best = (d, h);
                }
            }
        }
        if best.0.is_finite() {
            if best.0 > max {
                return (f64::INFINITY, Hit::Nothing);
            }
            return best;
        }
        self.cast_ray(origin, dir, max, movers, skip_glass)
    }

    /// The segment next to segment `k` at its endpoint nearer to `p`, if any.
    fn neighbour_at(&self, k: u32, p: Point2<f64>) -> Hit {
        let [a, b] = self.segments[k as usize];
        let side = usize::from((p - b).norm_squared() < (p - a).norm_squared());
        self.neighbours[k as usize][side].map_or(Hit::Nothing, |(j, _)| Hit::Segment(j))
    }

    /// The first hit of one ray from `origin` along `dir` (unit), both in the world frame:
    /// range (`f64::INFINITY` beyond `max`) and what it hit. A brute-force pass over the scene.
    #[must_use]
    pub fn cast_ray(
        &self,
        origin: Point2<f64>,
        dir: Vector2<f64>,
        max: f64,
        movers: &[(Point2<f64>, f64)],
        skip_glass: bool,
    ) -> (f64, Hit) {
        let mut best = (f64::INFINITY, Hit::Nothing);
        for (k, &[a, b]) in self.segments.iter().enumerate() {
            if skip_glass && self.surfaces[k] == Surface::Glass {
                continue;
            }
            let e = b - a;
            let denom = cross(dir, e);
            if denom == 0.0 {
                continue;
            }
            let po = a - origin;
            let dist = cross(po, e) / denom;
            let t = cross(po, dir) / denom;
            if (-1e-12..=1.0 + 1e-12).contains(&t) && dist >= 0.0 && dist < best.0 {
                best = (dist, Hit::Segment(k as u32));
            }
        }
        let n_circles = self.circles.len();
        for (k, &(center, radius)) in self.circles.iter().chain(movers).enumerate() {
            let rel = center - origin;
            let Some(dist) = ray_circle_distance(rel, rel.norm_squared(), dir, radius) else {
                continue;
            };
            if dist < best.0 {
                let id = if k < n_circles { Hit::Circle(k as u32) } else { Hit::Mover((k - n_circles) as u32) };
                best = (dist, id);
            }
        }
        if best.0 > max {
            (f64::INFINITY, Hit::Nothing)
        } else {
            best
        }
    }
}

/// Beams − 1 (at least 1) of `cfg`, as a float: see [`BeamFan::sweep_intervals`].
fn sweep_intervals(cfg: &LaserConfig) -> f64 {
    cfg.beam_count.saturating_sub(1).max(1) as f64
}

/// An upper bound of the angle within which a beam's footprint reaches an edge `dist` metres
/// away (half the spot's angle, at most its tangent, plus the sensor's turn during the sweep).
#[inline]
fn footprint_reach(footprint: BeamFootprint, dist: f64, max_turn: f64) -> f64 {
    0.5 * footprint.diameter(dist) / dist.max(1e-3) + max_turn
}

/// Which beams of a fan an angular interval covers (bearings in the sensor frame, radians).
#[derive(Debug, Clone, Copy)]
struct BeamIndex {
    fov_lo: f64,
    fov_hi: f64,
    increment: f64,
    inv_inc: f64,
    /// Index of the last beam, as a float.
    last: f64,
}

impl BeamIndex {
    fn new(cfg: &LaserConfig) -> Self {
        let last = cfg.beam_count.saturating_sub(1) as f64;
        BeamIndex {
            fov_lo: cfg.angle_min,
            fov_hi: cfg.angle_min + cfg.angle_increment * last,
            increment: cfg.angle_increment,
            inv_inc: 1.0 / cfg.angle_increment,
            last,
        }
    }

    /// The first and last beam within [lo, hi] (with a billionth of a beam of slack), if any.
    fn range(&self, lo: f64, hi: f64) -> Option<(usize, usize)> {
        // Clamping to [−1, last + 1] first changes neither result: below 0 and past the last
        // beam both mean "none".
        let bound = self.last + 1.0;
        let lo = ceil_small(((lo - self.fov_lo) * self.inv_inc - 1e-9).clamp(-1.0, bound)).max(0.0);
        let hi = floor_small(((hi - self.fov_lo) * self.inv_inc + 1e-9).clamp(-1.0, bound)).min(self.last);
        (lo <= hi).then_some((lo as usize, hi as usize))
    }

    /// Whether [lo, hi] covers a beam: `ranges(lo, hi)` is not empty.
    fn covers_any(&self, lo: f64, hi: f64) -> bool {
        [0.0, -TAU, TAU].iter().any(|&shift| self.shifted(lo, hi, shift).is_some())
    }

    /// The beam index ranges [lo, hi] covers, trying it as given and shifted by ±2π (an
    /// interval may cross the ±π cut); a shift that leaves the interval a whole beam outside
    /// the field is not tried (it covers no beam).
    fn ranges(self, lo: f64, hi: f64) -> impl Iterator<Item = (usize, usize)> {
        [0.0, -TAU, TAU].into_iter().filter_map(move |shift| self.shifted(lo, hi, shift))
    }

    /// [lo, hi] shifted by `shift`: its beams, if any.
    #[inline]
    fn shifted(&self, lo: f64, hi: f64, shift: f64) -> Option<(usize, usize)> {
        if hi + shift < self.fov_lo - self.increment || lo + shift > self.fov_hi + self.increment {
            None
        } else {
            self.range(lo + shift, hi + shift)
        }
    }
}

/// `x.ceil()` for |x| ≤ 2⁵², without a library call (the baseline x86-64 target has no
/// rounding instruction, and `ceil` becomes a software routine); NaN stays NaN.
#[inline]
fn ceil_small(x: f64) -> f64 {
    let t = x as i64 as f64;
    if x.is_nan() {
        x
    } else if t < x {
        t + 1.0
    } else {
        t
    }
}

/// `x.floor()` for |x| ≤ 2⁵², as [`ceil_small`].
#[inline]
fn floor_small(x: f64) -> f64 {
    let t = x as i64 as f64;
    if x.is_nan() {
        x
    } else if t > x {
        t - 1.0
    } else {
        t
    }
}

/// The unit directions of a scanner's beams in its own frame, computed once per configuration.
#[derive(Debug, Clone)]
pub struct BeamFan {
    cfg: LaserConfig,
    dirs: Vec<Vector2<f64>>,
    /// Per beam the share of the sweep still to come: 1 at the first beam, 0 at the last.
    sweep_left: Vec<f64>,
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
        let steps = sweep_intervals(cfg);
        let sweep_left = (0..cfg.beam_count).map(|i| 1.0 - i as f64 / steps).collect();
        BeamFan { cfg: *cfg, dirs, sweep_left }
    }

    /// Unit direction of beam `i` in the sensor frame.
    #[must_use]
    pub fn dir(&self, i: usize) -> Vector2<f64> {
        self.dirs[i]
    }

    /// Every beam's unit direction in the sensor frame, in beam order.
    #[must_use]
    pub fn dirs(&self) -> &[Vector2<f64>] {
        &self.dirs
    }

    /// The steps from one beam to the next over the sweep (beams − 1, at least 1): the beam
    /// directions turn by 1/this of the sweep's rotation per beam.
    #[must_use]
    pub fn sweep_intervals(&self) -> f64 {
        sweep_intervals(&self.cfg)
    }

    /// Per beam, in beam order, the share of the sweep still to come after it: 1 at the first
    /// beam, 0 at the last.
    #[must_use]
    pub fn sweep_left(&self) -> &[f64] {
        &self.sweep_left
    }

    /// The beams of a sensor at rest: every origin at the sensor, the nominal directions.
    #[must_use]
    pub fn rays_at_rest(&self) -> Vec<BeamRay> {
        self.dirs.iter().map(|&dir| BeamRay { origin: Vector2::zeros(), dir }).collect()
    }
}

/// Where a sweep was taken from, for [`LaserModel::measure_realistic`]: the scene, the sensor at
/// the reference time, the beams relative to it and the movers at the scan's time.
#[derive(Debug, Clone, Copy)]
pub struct SweepContext<'a> {
    /// The world's ray geometry.
    pub scene: &'a RayScene,
    /// The sensor at the reference time, world frame.
    pub pose_world_sensor: Pose2,
    /// Each beam in the reference sensor frame.
    pub beams: &'a [BeamRay],
    /// Movers (centre, radius), world frame.
    pub movers: &'a [(Point2<f64>, f64)],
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
        self.scan(ranges, robot_from_sensor, timestamp)
    }

    fn scan(&self, ranges: Vec<Option<f64>>, robot_from_sensor: Pose2, timestamp: f64) -> LaserScan {
        let cfg = &self.cfg;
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

    /// The exact range a beam reads where its footprint straddles an edge (the mixed-pixel
    /// model of [`crate::MixedPixels`]), or `None` when nothing changes: `offset` is the edge's
    /// bearing from the beam centre and `edge_distance` its distance: the spot's angular size is
    /// taken there, where the near surface cuts it. Returns the range (or no return) and what it
    /// comes from.
    fn mixed_pixel(
        &self,
        ctx: &SweepContext<'_>,
        hits: &BeamHits,
        i: usize,
        (offset, edge_distance, silhouette): (f64, f64, Hit),
    ) -> Option<(f64, Hit)> {
        let centre = (hits.range[i], hits.hit[i]);
        let cfg = &self.cfg;
        let mp = cfg.mixed_pixels?;
        let skip_glass = cfg.surfaces.is_some();
        let h = cfg.footprint.half_angle(edge_distance);
        if offset.abs() >= h {
            return None;
        }
        let BeamRay { origin, dir } = ctx.beams[i];
        let p = ctx.pose_world_sensor;
        let origin_world = p.transform_point(Point2::from(origin));
        let (s, c) = p.phi.sin_cos();
        let dir_world = Vector2::new(c * dir.x - s * dir.y, s * dir.x + c * dir.y);
        // The surfaces around the footprint: the beam's and its neighbours' hits, the silhouette
        // and the segment next to it.
        let n = hits.hit.len();
        let mut near = [Hit::Nothing; 5];
        near[0] = hits.hit[i];
        near[1] = if i > 0 { hits.hit[i - 1] } else { Hit::Nothing };
        near[2] = if i + 1 < n { hits.hit[i + 1] } else { Hit::Nothing };
        near[3] = silhouette;
        if let Hit::Segment(k) = silhouette {
            let (s, c) = (ctx.pose_world_sensor.phi + dir.y.atan2(dir.x) + offset).sin_cos();
            near[4] = ctx.scene.neighbour_at(k, origin_world + Vector2::new(c, s) * edge_distance);
        }
        let side = |angle: f64| {
            let (sa, ca) = angle.sin_cos();
            let d = Vector2::new(ca * dir_world.x - sa * dir_world.y, sa * dir_world.x + ca * dir_world.y);
            ctx.scene.cast_ray_near(origin_world, d, cfg.range_max, ctx.movers, skip_glass, &near)
        };
        let lo = side(-h);
        let hi = side(h);
        // Fraction of the footprint on the low side of the edge.
        let f_lo = (offset + h) / (2.0 * h);
        let (near, far, f_near) = if lo.0 <= hi.0 { (lo, hi, f_lo) } else { (hi, lo, 1.0 - f_lo) };
        if !near.0.is_finite() || far.0 - near.0 < mp.min_step {
            return None;
        }
        // A pure reading of the surface under the beam's centre is the centre's own range.
        let pure = |side: (f64, Hit)| if side.1 == centre.1 { centre } else { side };
        if !far.0.is_finite() {
            return Some(if f_near >= 0.5 { pure(near) } else { (f64::INFINITY, Hit::Nothing) });
        }
        Some(if f_near >= 1.0 - mp.pure_fraction {
            pure(near)
        } else if f_near <= mp.pure_fraction {
            pure(far)
        } else {
            (f_near * near.0 + (1.0 - f_near) * far.0, near.1)
        })
    }

    /// A scan from a realistic sweep ([`RayScene::cast_realistic`]): mixed pixels, dark and glass
    /// surfaces, incidence, the truncated Gaussian error (one draw from `rng` per beam that
    /// returns), the scanner's `bias`, dropouts (one draw from `dropout_rng` per such beam) and the
    /// range limits, each as its [`LaserConfig`] field says.
    #[allow(clippy::too_many_arguments)]
    pub fn measure_realistic(
        &self,
        hits: &BeamHits,
        ctx: &SweepContext<'_>,
        bias: f64,
        robot_from_sensor: Pose2,
        timestamp: f64,
        rng: &mut SimRng,
        dropout_rng: &mut SimRng,
    ) -> LaserScan {
        let cfg = &self.cfg;
        let n = hits.range.len();
        // The beams a mixed pixel changes, by beam index (few per scan).
        let mut mixed: Vec<(usize, (f64, Hit))> = hits
            .edge_candidates
            .iter()
            .filter_map(|&(i, offset, edge_distance, of)| {
                self.mixed_pixel(ctx, hits, i, (offset, edge_distance, of)).map(|m| (i, m))
            })
            .collect();
        mixed.sort_unstable_by_key(|m| m.0);
        let mut next_mixed = 0;
        let k = if cfg.sigma_range > 0.0 { cfg.noise_bound / cfg.sigma_range } else { 0.0 };
        // The incidence cut-off as a cosine, once per scan rather than once per beam.
        let cos_max_incidence = cfg.incidence.map(|inc| inc.max_angle.cos());
        // First pass, without a random draw: per beam the range it reads before the error, its
        // error's σ (its bound scales with it: k·σ), or no return. The beams are independent here, so
        // their divisions and square roots overlap; the draws then follow in beam order.
        let mut beams: Vec<Option<(f64, f64)>> = Vec::with_capacity(n);
        beams.extend((0..n).map(|i| {
            let (mut r, mut hit) = (hits.range[i], hits.hit[i]);
            let mut is_mixed = false;
            while next_mixed < mixed.len() && mixed[next_mixed].0 <= i {
                if mixed[next_mixed].0 == i {
                    (r, hit) = mixed[next_mixed].1;
                    is_mixed = true;
                }
                next_mixed += 1;
            }
            if !r.is_finite() {
                return None;
            }
            if let Some(sf) = cfg.surfaces {
                if ctx.scene.surface(hit) == Surface::Dark && r > sf.dark_range_max {
                    return None;
                }
            }
            let mut sigma = cfg.sigma_range;
            if let Some(cos_max) = cos_max_incidence {
                let cos = if is_mixed { 1.0 } else { hits.cos_incidence.get(i).copied().unwrap_or(1.0) };
                if cos < cos_max {
                    return None;
                }
                let tan2 = (1.0 - cos * cos).max(0.0) / (cos * cos);
                let w = cfg.footprint.diameter(r);
                sigma = (sigma * sigma + w * w * tan2 / 12.0).sqrt();
            }
            Some((r, sigma))
        }));
        let ranges = beams
            .into_iter()
            .map(|beam| {
                let (r, sigma) = beam?;
                let reading = r + truncated_gaussian_k(rng, sigma, k) + bias;
                if let Some(d) = cfg.dropouts {
                    if uniform01(dropout_rng) < d.rate {
                        return None;
                    }
                }
                (reading >= cfg.range_min && reading <= cfg.range_max).then_some(reading)
            })
            .collect();
        self.scan(ranges, robot_from_sensor, timestamp)
    }
}

/// Distance along a ray with unit direction `dir` to a circle of `radius` whose centre lies at
/// `rel` from the ray's origin (`rel_norm2` = |rel|², passed in where the caller has it), or
/// `None` if the ray misses it. An origin inside the circle gives 0: a solid shape reports
/// contact at once.
fn ray_circle_distance(rel: Vector2<f64>, rel_norm2: f64, dir: Vector2<f64>, radius: f64) -> Option<f64> {
    let along = dir.dot(&rel);
    let disc = along * along - (rel_norm2 - radius * radius);
    if disc < 0.0 {
        return None;
    }
    let root = disc.sqrt();
    if along - root >= 0.0 {
        Some(along - root)
    } else {
        (along + root >= 0.0).then_some(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::{rng_from_seed, uniform_symmetric};

    #[test]
    fn small_ceil_and_floor_match_the_library() {
        let mut rng = rng_from_seed(11);
        let mut values =
            vec![0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 1.0 - 1e-16, -1.0 + 1e-16, 2f64.powi(52), -(2f64.powi(52))];
        values.extend((0..20_000).map(|i| uniform_symmetric(&mut rng, if i % 2 == 0 { 200.0 } else { 1e6 })));
        values.extend((-300..300).map(|i| f64::from(i) * 0.25));
        for x in values {
            assert_eq!(ceil_small(x), x.ceil(), "ceil {x}");
            assert_eq!(floor_small(x), x.floor(), "floor {x}");
        }
        assert!(ceil_small(f64::NAN).is_nan() && floor_small(f64::NAN).is_nan());
    }

    #[test]
    fn beam_index_covers_the_same_beams_as_the_plain_formula() {
        // The plain formula: library ceil and floor, every shift tried.
        let plain = |cfg: &LaserConfig, lo: f64, hi: f64| -> Vec<(usize, usize)> {
            let n = cfg.beam_count;
            [0.0, -TAU, TAU]
                .into_iter()
                .filter_map(|shift| {
                    let a = ((lo + shift - cfg.angle_min) * (1.0 / cfg.angle_increment) - 1e-9).ceil().max(0.0);
                    let b =
                        ((hi + shift - cfg.angle_min) * (1.0 / cfg.angle_increment) + 1e-9).floor().min((n - 1) as f64);
                    (a <= b).then_some((a as usize, b as usize))
                })
                .collect()
        };
        let mut rng = rng_from_seed(5);
        let mut rear = LaserConfig::default();
        rear.angle_min = -3.0;
        rear.angle_increment = 6.0 / (rear.beam_count - 1) as f64;
        for cfg in [LaserConfig::default(), rear] {
            let index = BeamIndex::new(&cfg);
            for _ in 0..20_000 {
                let lo = uniform_symmetric(&mut rng, 8.0);
                let hi =
                    lo + uniform_symmetric(&mut rng, 1.0).abs() * if uniform01(&mut rng) < 0.1 { 7.0 } else { 0.3 };
                assert_eq!(index.ranges(lo, hi).collect::<Vec<_>>(), plain(&cfg, lo, hi), "[{lo}, {hi}]");
            }
            // On beam bearings exactly, and NaN (a degenerate segment) as the formula has it.
            for i in 0..cfg.beam_count {
                let b = cfg.angle_min + cfg.angle_increment * i as f64;
                assert_eq!(index.ranges(b, b).collect::<Vec<_>>(), plain(&cfg, b, b));
            }
            assert_eq!(index.ranges(f64::NAN, f64::NAN).collect::<Vec<_>>(), plain(&cfg, f64::NAN, f64::NAN));
        }
    }
}
