//! Line and segment extraction against scans ray-cast here from known walls: accuracy and
//! consistency of the (α, r) covariance, corners, breakpoints at occlusions, the 360° seam, short
//! walls, resolutions, invalid readings, degenerate input, and one real CARMEN scan.
//!
//! The scanner pair mirrors the simulator's: two LMS200s at (±0.12 m, 0, 0 / π), 91 beams at 2°
//! each, 8 m range, radial noise N(0, 10 mm) truncated at ±20 mm by resampling. The scans carry
//! the σ of that truncated distribution (8.80 mm), as the simulator's do.

use nalgebra::{Matrix2, Point2, Vector2};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use smartrob_slam::extraction::{extract, ExtractionConfig, Extractor, Rejection};
use smartrob_slam::{wrap_angle, Extraction, LaserScan, Line, LineObservation, Pose2, ScanSet};
use std::f64::consts::{FRAC_PI_2, PI};

const SIGMA: f64 = 0.010;
const BOUND: f64 = 0.020;

/// σ of N(0, SIGMA²) truncated at ±BOUND = 2σ: σ·√(1 − 2aφ(a)/(2Φ(a) − 1)) with a = 2.
fn effective_sigma() -> f64 {
    let a = BOUND / SIGMA;
    let phi = (-0.5 * a * a).exp() / (2.0 * PI).sqrt();
    let big_phi = 0.977_249_868_051_820_8; // Φ(2)
    SIGMA * (1.0 - 2.0 * a * phi / (2.0 * big_phi - 1.0)).sqrt()
}

#[derive(Debug, Clone, Copy)]
struct Wall {
    a: Point2<f64>,
    b: Point2<f64>,
}

fn wall(ax: f64, ay: f64, bx: f64, by: f64) -> Wall {
    Wall { a: Point2::new(ax, ay), b: Point2::new(bx, by) }
}

/// Closed polygon as walls.
fn polygon(points: &[(f64, f64)]) -> Vec<Wall> {
    (0..points.len())
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % points.len()]);
            wall(a.0, a.1, b.0, b.1)
        })
        .collect()
}

fn rectangle(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<Wall> {
    polygon(&[(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
}

fn room() -> Vec<Wall> {
    rectangle(0.0, 0.0, 6.0, 4.0)
}

fn room_with_box() -> Vec<Wall> {
    let mut walls = room();
    walls.extend(rectangle(3.5, 1.0, 4.5, 1.6));
    walls
}

#[derive(Debug, Clone, Copy)]
struct Scanner {
    robot_from_sensor: Pose2,
    angle_min: f64,
    angle_increment: f64,
    beams: usize,
}

fn lms_pair() -> Vec<Scanner> {
    let step = 2f64.to_radians();
    vec![
        Scanner {
            robot_from_sensor: Pose2::new(0.12, 0.0, 0.0),
            angle_min: -FRAC_PI_2,
            angle_increment: step,
            beams: 91,
        },
        Scanner {
            robot_from_sensor: Pose2::new(-0.12, 0.0, PI),
            angle_min: -FRAC_PI_2,
            angle_increment: step,
            beams: 91,
        },
    ]
}

fn front_only(resolution_deg: f64) -> Vec<Scanner> {
    let step = resolution_deg.to_radians();
    vec![Scanner {
        robot_from_sensor: Pose2::new(0.12, 0.0, 0.0),
        angle_min: -FRAC_PI_2,
        angle_increment: step,
        beams: (180.0 / resolution_deg).round() as usize + 1,
    }]
}

/// Nearest hit of the ray `origin + t·dir` (t > 0) on `walls`, with the wall's index.
fn cast(walls: &[Wall], origin: Point2<f64>, dir: Vector2<f64>) -> Option<(f64, usize)> {
    let mut best: Option<(f64, usize)> = None;
    for (index, w) in walls.iter().enumerate() {
        let e = w.b - w.a;
        let denom = dir.x * e.y - dir.y * e.x;
        if denom.abs() < 1e-12 {
            continue;
        }
        let q = w.a - origin;
        let t = (q.x * e.y - q.y * e.x) / denom;
        let s = (q.x * dir.y - q.y * dir.x) / denom;
        if t > 1e-9 && (-1e-12..=1.0 + 1e-12).contains(&s) && best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, index));
        }
    }
    best
}

/// A ray-cast scene: the scan set in the robot frame, and per scan and beam the wall hit.
struct Scene {
    set: ScanSet,
    hits: Vec<Vec<Option<usize>>>,
    /// The walls in the robot frame.
    walls_in_robot: Vec<Wall>,
}

fn truncated_noise(rng: &mut StdRng) -> f64 {
    let normal = Normal::new(0.0, SIGMA).unwrap();
    loop {
        let e: f64 = normal.sample(rng);
        if e.abs() <= BOUND {
            return e;
        }
    }
}

/// Ray-casts `walls_in_world` from `pose_world_robot` with `scanners`; noisy when `rng` is given.
fn scene(walls_in_world: &[Wall], pose_world_robot: Pose2, scanners: &[Scanner], rng: Option<&mut StdRng>) -> Scene {
    scene_with_bearing_noise(walls_in_world, pose_world_robot, scanners, rng, 0.0)
}

/// As [`scene`], each beam also cast `N(0, sigma_bearing²)` off its nominal bearing (reported at
/// the nominal one, with `sigma_bearing` in the scan).
fn scene_with_bearing_noise(
    walls_in_world: &[Wall],
    pose_world_robot: Pose2,
    scanners: &[Scanner],
    mut rng: Option<&mut StdRng>,
    sigma_bearing: f64,
) -> Scene {
    let walls_in_robot: Vec<Wall> = walls_in_world
        .iter()
        .map(|w| Wall {
            a: pose_world_robot.inverse_transform_point(w.a),
            b: pose_world_robot.inverse_transform_point(w.b),
        })
        .collect();
    let mut scans = Vec::new();
    let mut hits = Vec::new();
    for sc in scanners {
        let origin = Point2::new(sc.robot_from_sensor.x, sc.robot_from_sensor.y);
        let mut ranges = Vec::with_capacity(sc.beams);
        let mut beam_hits = Vec::with_capacity(sc.beams);
        for i in 0..sc.beams {
            let mut bearing = sc.robot_from_sensor.phi + sc.angle_min + sc.angle_increment * i as f64;
            if sigma_bearing > 0.0 {
                if let Some(r) = rng.as_deref_mut() {
                    bearing += Normal::new(0.0, sigma_bearing).unwrap().sample(r);
                }
            }
            let dir = Vector2::new(bearing.cos(), bearing.sin());
            match cast(&walls_in_robot, origin, dir) {
                Some((t, index)) if t <= 8.0 => {
                    let noise = rng.as_deref_mut().map_or(0.0, truncated_noise);
                    ranges.push(Some(t + noise));
                    beam_hits.push(Some(index));
                }
                _ => {
                    ranges.push(None);
                    beam_hits.push(None);
                }
            }
        }
        scans.push(LaserScan {
            timestamp: 0.0,
            robot_from_sensor: sc.robot_from_sensor,
            angle_min: sc.angle_min,
            angle_increment: sc.angle_increment,
            range_min: 0.1,
            range_max: 8.5,
            sigma_range: effective_sigma(),
            sigma_bearing,
            ranges,
        });
        hits.push(beam_hits);
    }
    Scene { set: ScanSet { timestamp: 0.0, scans }, hits, walls_in_robot }
}

fn true_line(w: &Wall) -> Line {
    Line::through(w.a, w.b).unwrap()
}

fn distance_to_wall(p: Point2<f64>, w: &Wall) -> f64 {
    let e = w.b - w.a;
    let s = ((p - w.a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
    (p - (w.a + e * s)).norm()
}

/// (Δα, Δr) of an extracted line against the true one, comparing in the flipped form when the
/// normals point opposite ways (a line through the origin).
fn line_error(seg: &LineObservation, truth: Line) -> (Vector2<f64>, Matrix2<f64>) {
    let mut d = seg.line.difference(truth);
    let mut cov = seg.covariance;
    if d.x.abs() > FRAC_PI_2 {
        d = Vector2::new(wrap_angle(d.x - PI), -seg.line.r - truth.r);
        cov[(0, 1)] = -cov[(0, 1)];
        cov[(1, 0)] = -cov[(1, 0)];
    }
    (d, cov)
}

fn nees(seg: &LineObservation, truth: Line) -> f64 {
    let (d, cov) = line_error(seg, truth);
    (d.transpose() * cov.try_inverse().expect("invertible covariance") * d)[(0, 0)]
}

/// The segments whose both endpoints lie within 0.1 m of `w` and whose direction is within 5°.
fn segments_on(ex: &Extraction, w: &Wall) -> Vec<usize> {
    let truth = true_line(w);
    ex.segments
        .iter()
        .enumerate()
        .filter(|(_, s)| {
            let (d, _) = line_error(s, truth);
            d.x.abs() < 5f64.to_radians() && s.endpoints.iter().all(|&p| distance_to_wall(p, w) < 0.1)
        })
        .map(|(i, _)| i)
        .collect()
}

fn check_invariants(ex: &Extraction) {
    assert_eq!(ex.points.len(), ex.point_segment.len());
    for (i, s) in ex.segments.iter().enumerate() {
        let c = s.covariance;
        assert!(c.iter().all(|v| v.is_finite()), "segment {i}: {c}");
        assert_eq!(c[(0, 1)], c[(1, 0)], "segment {i} covariance not symmetric");
        assert!(c[(0, 0)] >= 0.0 && c[(1, 1)] >= 0.0 && c.determinant() >= -1e-30);
        assert!(s.line.r >= 0.0 && s.line.alpha > -PI && s.line.alpha <= PI);
        for p in s.endpoints {
            assert!(s.line.signed_distance(p).abs() < 1e-9, "endpoint off its line");
        }
        let labelled = ex.point_segment.iter().filter(|&&l| l == Some(i)).count();
        assert_eq!(labelled, s.num_points, "segment {i} point count");
    }
    for c in &ex.corners {
        assert!(c.first < ex.segments.len() && c.second < ex.segments.len());
        assert_ne!(c.first, c.second);
    }
}

/// A readable dump of an extraction for failure messages: segments, then the point labels with
/// the wall each point lies nearest to.
fn describe(ex: &Extraction, walls_in_robot: &[Wall]) -> String {
    let mut text = String::new();
    for (i, seg) in ex.segments.iter().enumerate() {
        text += &format!(
            "segment {i}: α {:.4} r {:.4} n {} from ({:.2}, {:.2}) to ({:.2}, {:.2})\n",
            seg.line.alpha,
            seg.line.r,
            seg.num_points,
            seg.endpoints[0].x,
            seg.endpoints[0].y,
            seg.endpoints[1].x,
            seg.endpoints[1].y
        );
    }
    let mut previous = None;
    for (i, (p, label)) in ex.points.iter().zip(&ex.point_segment).enumerate() {
        let nearest = (0..walls_in_robot.len()).min_by(|&a, &b| {
            distance_to_wall(*p, &walls_in_robot[a]).total_cmp(&distance_to_wall(*p, &walls_in_robot[b]))
        });
        if previous != Some((nearest, *label)) {
            text += &format!("  point {i} ({:.3}, {:.3}): wall {nearest:?}, segment {label:?}\n", p.x, p.y);
            previous = Some((nearest, *label));
        }
    }
    text
}

fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

/// Random poses inside the room with the box, at least 0.4 m from every wall.
fn free_poses(seed: u64, count: usize) -> Vec<Pose2> {
    let mut r = rng(seed);
    let walls = room_with_box();
    let mut poses = Vec::new();
    while poses.len() < count {
        let p = Point2::new(r.random_range(0.4..5.6), r.random_range(0.4..3.6));
        let inside_box = (3.5..=4.5).contains(&p.x) && (1.0..=1.6).contains(&p.y);
        if inside_box || walls.iter().any(|w| distance_to_wall(p, w) < 0.4) {
            continue;
        }
        poses.push(Pose2::new(p.x, p.y, r.random_range(-PI..PI)));
    }
    poses
}

#[test]
fn noise_free_scan_recovers_every_wall_exactly() {
    let s = scene(&room(), Pose2::new(2.2, 1.7, 0.3), &lms_pair(), None);
    let ex = extract(&s.set, &ExtractionConfig::default());
    check_invariants(&ex);
    assert_eq!(ex.segments.len(), 4, "{:#?}", ex.segments);
    for w in &s.walls_in_robot {
        let on = segments_on(&ex, w);
        assert_eq!(on.len(), 1, "wall {w:?}: segments {on:?}");
        let (d, cov) = line_error(&ex.segments[on[0]], true_line(w));
        assert!(d.x.abs() < 1e-9 && d.y.abs() < 1e-9, "error {d}");
        assert!(cov[(0, 0)] > 0.0 && cov[(1, 1)] > 0.0);
    }
}

#[test]
fn noisy_lines_lie_within_three_sigma() {
    let mut r = rng(1);
    let (mut inside, mut total) = (0, 0);
    let mut extractor = Extractor::default();
    for pose in free_poses(2, 60) {
        let s = scene(&room_with_box(), pose, &lms_pair(), Some(&mut r));
        let ex = extractor.extract(&s.set);
        check_invariants(&ex);
        for w in &s.walls_in_robot {
            for i in segments_on(&ex, w) {
                let (d, cov) = line_error(&ex.segments[i], true_line(w));
                total += 2;
                inside += usize::from(d.x.abs() <= 3.0 * cov[(0, 0)].sqrt());
                inside += usize::from(d.y.abs() <= 3.0 * cov[(1, 1)].sqrt());
            }
        }
    }
    let fraction = inside as f64 / total as f64;
    // A consistent estimate lies within 3σ per component 99.7 % of the time.
    assert!(total > 300, "only {total} components");
    assert!(fraction >= 0.99, "{inside}/{total} components within 3σ ({fraction:.4})");
}

/// Over 1000 noisy scans from one pose the sample covariance of the (α, r) error equals the
/// reported covariance (ratio in [0.8, 1.25] on the diagonal), and the mean NEES is 2.
#[test]
fn reported_covariance_matches_monte_carlo() {
    let runs = 1000;
    let pose = Pose2::new(2.2, 1.7, 0.3);
    let walls = room();
    let mut r = rng(3);
    let mut extractor = Extractor::default();
    let mut errors: Vec<Vec<Vector2<f64>>> = vec![Vec::new(); walls.len()];
    let mut reported: Vec<Matrix2<f64>> = vec![Matrix2::zeros(); walls.len()];
    let mut nees_sum = 0.0;
    let mut nees_count = 0;
    for _ in 0..runs {
        let s = scene(&walls, pose, &lms_pair(), Some(&mut r));
        let ex = extractor.extract(&s.set);
        for (k, w) in s.walls_in_robot.iter().enumerate() {
            let on = segments_on(&ex, w);
            assert_eq!(on.len(), 1, "wall {k} seen as {} segments\n{}", on.len(), describe(&ex, &s.walls_in_robot));
            let (d, cov) = line_error(&ex.segments[on[0]], true_line(w));
            errors[k].push(d);
            reported[k] += cov;
            nees_sum += nees(&ex.segments[on[0]], true_line(w));
            nees_count += 1;
        }
    }
    for k in 0..walls.len() {
        let n = errors[k].len() as f64;
        let mean: Vector2<f64> = errors[k].iter().sum::<Vector2<f64>>() / n;
        let sample: Matrix2<f64> =
            errors[k].iter().map(|e| (e - mean) * (e - mean).transpose()).sum::<Matrix2<f64>>() / (n - 1.0);
        let model = reported[k] / n;
        for (i, name) in [(0, "alpha"), (1, "r")] {
            let ratio = sample[(i, i)] / model[(i, i)];
            println!(
                "wall {k} {name}: sample σ {:.3e}, reported σ {:.3e}, ratio {ratio:.3}, bias {:.2e}",
                sample[(i, i)].sqrt(),
                model[(i, i)].sqrt(),
                mean[i]
            );
            assert!((0.8..=1.25).contains(&ratio), "wall {k} {name}: sample/reported variance {ratio:.3}");
        }
    }
    // Mean of N χ²(2) draws: mean 2, σ = 2/√N; allow 4σ.
    let mean_nees = nees_sum / nees_count as f64;
    let band = 4.0 * 2.0 / (nees_count as f64).sqrt();
    println!("mean NEES {mean_nees:.3} over {nees_count} lines (band 2 ± {band:.3})");
    assert!((mean_nees - 2.0).abs() <= band, "mean NEES {mean_nees:.3}");
}

/// With bearing noise as well (σ_θ = 0.2°, about the LMS200 beam width), the tangential part of
/// each point's covariance is propagated too: on walls seen obliquely it dominates.
#[test]
fn bearing_noise_is_propagated() {
    let runs = 1000;
    let sigma_bearing = 0.2f64.to_radians();
    // Two walls seen at 30°–70° incidence from the front scanner only.
    let walls = vec![wall(1.5, -4.0, 4.5, -0.5), wall(1.0, 2.5, 4.0, 0.5)];
    let mut r = rng(18);
    let mut errors: Vec<Vec<Vector2<f64>>> = vec![Vec::new(); walls.len()];
    let mut reported = vec![Matrix2::zeros(); walls.len()];
    let mut extractor = Extractor::default();
    for _ in 0..runs {
        let s = scene_with_bearing_noise(&walls, Pose2::IDENTITY, &front_only(1.0), Some(&mut r), sigma_bearing);
        let ex = extractor.extract(&s.set);
        for (k, w) in s.walls_in_robot.iter().enumerate() {
            let on = segments_on(&ex, w);
            assert_eq!(on.len(), 1, "wall {k}\n{}", describe(&ex, &s.walls_in_robot));
            let (d, cov) = line_error(&ex.segments[on[0]], true_line(w));
            errors[k].push(d);
            reported[k] += cov;
        }
    }
    for k in 0..walls.len() {
        let n = errors[k].len() as f64;
        let mean: Vector2<f64> = errors[k].iter().sum::<Vector2<f64>>() / n;
        let sample: Matrix2<f64> =
            errors[k].iter().map(|e| (e - mean) * (e - mean).transpose()).sum::<Matrix2<f64>>() / (n - 1.0);
        let model = reported[k] / n;
        for (i, name) in [(0, "alpha"), (1, "r")] {
            let ratio = sample[(i, i)] / model[(i, i)];
            println!("bearing noise, wall {k} {name}: sample/reported variance {ratio:.3}");
            assert!((0.8..=1.25).contains(&ratio), "wall {k} {name}: sample/reported variance {ratio:.3}");
        }
    }
}

/// NEES of every extracted line against the wall it lies on, over many poses in a room with a
/// box: the mean lies in the χ²(2) band and about 5 % exceed the 95 % quantile.
#[test]
fn nees_against_true_lines_is_chi2_2() {
    let mut r = rng(4);
    let mut extractor = Extractor::default();
    let mut values = Vec::new();
    for pose in free_poses(5, 300) {
        let s = scene(&room_with_box(), pose, &lms_pair(), Some(&mut r));
        let ex = extractor.extract(&s.set);
        for w in &s.walls_in_robot {
            for i in segments_on(&ex, w) {
                values.push(nees(&ex.segments[i], true_line(w)));
            }
        }
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let above = values.iter().filter(|&&v| v > 5.991).count() as f64 / n;
    // The mean of n χ²(2) values has σ = 2/√n; 4σ keeps a false alarm below 1e-4. Lines from
    // different poses are independent, so the band is honest.
    let band = 4.0 * 2.0 / n.sqrt();
    println!("NEES mean {mean:.3} over {n} lines (band ±{band:.3}), {above:.3} above χ²₀.₉₅");
    assert!(n > 1000.0, "only {n} lines");
    assert!((mean - 2.0).abs() <= band, "mean NEES {mean:.3}");
    assert!((0.03..=0.07).contains(&above), "fraction above 5.991: {above:.3}");
}

#[test]
fn rectangle_room_corners_are_found() {
    let mut r = rng(6);
    let true_corners = [(0.0, 0.0), (6.0, 0.0), (6.0, 4.0), (0.0, 4.0)];
    for (k, pose) in
        [Pose2::new(2.2, 1.7, 0.3), Pose2::new(4.0, 2.5, -2.0), Pose2::new(1.0, 3.0, 2.8)].into_iter().enumerate()
    {
        for noisy in [false, true] {
            let s = scene(&room(), pose, &lms_pair(), if noisy { Some(&mut r) } else { None });
            let ex = extract(&s.set, &ExtractionConfig::default());
            check_invariants(&ex);
            assert_eq!(ex.segments.len(), 4, "pose {k}\n{}", describe(&ex, &s.walls_in_robot));
            assert_eq!(ex.corners.len(), 4, "pose {k}: corners {:?}", ex.corners);
            for &(x, y) in &true_corners {
                let truth = pose.inverse_transform_point(Point2::new(x, y));
                let nearest = ex.corners.iter().map(|c| (c.point - truth).norm()).fold(f64::INFINITY, f64::min);
                assert!(nearest < 0.05, "pose {k}: corner ({x}, {y}) missed by {nearest:.3} m");
            }
            // Each corner joins the end of one segment to the start of the next one.
            for c in &ex.corners {
                assert_eq!(c.second, (c.first + 1) % 4);
            }
        }
    }
}

/// Behind a box the range jumps: the box faces and the walls are never one segment, and no
/// segment holds points of two different walls.
#[test]
fn breakpoints_at_occlusions() {
    let mut r = rng(7);
    for pose in free_poses(8, 40) {
        let s = scene(&room_with_box(), pose, &lms_pair(), Some(&mut r));
        let ex = extract(&s.set, &ExtractionConfig::default());
        check_invariants(&ex);
        for (i, seg) in ex.segments.iter().enumerate() {
            let walls_hit: Vec<usize> = ex
                .points
                .iter()
                .zip(&ex.point_segment)
                .filter(|(_, l)| **l == Some(i))
                .map(|(p, _)| {
                    (0..s.walls_in_robot.len())
                        .min_by(|&a, &b| {
                            distance_to_wall(*p, &s.walls_in_robot[a])
                                .total_cmp(&distance_to_wall(*p, &s.walls_in_robot[b]))
                        })
                        .unwrap()
                })
                .collect();
            let count = |w: usize| walls_hit.iter().filter(|&&v| v == w).count();
            let main = *walls_hit.iter().max_by_key(|&&w| count(w)).unwrap();
            // A corner sample may lie nearer the other wall, but never off the segment's own
            // wall by more than the split distance plus noise.
            for (p, _) in ex.points.iter().zip(&ex.point_segment).filter(|(_, l)| **l == Some(i)) {
                let off = distance_to_wall(*p, &s.walls_in_robot[main]);
                assert!(
                    off < 0.07,
                    "pose {pose:?}: segment {i} ({} points, on wall {main}) holds a point {off:.3} m off it\n{}",
                    seg.num_points,
                    describe(&ex, &s.walls_in_robot)
                );
            }
        }
    }
}

#[test]
fn occluded_wall_gives_two_segments_on_one_line() {
    // Robot facing the far wall y = 4 with a 1.0 × 0.4 m box between: the wall shows on both
    // sides of the box's shadow, x < 1.85 and x > 4.15.
    let mut walls = room();
    walls.extend(rectangle(2.5, 2.3, 3.5, 2.7));
    let pose = Pose2::new(3.0, 1.0, FRAC_PI_2);
    let mut r = rng(9);
    for noisy in [false, true] {
        let s = scene(&walls, pose, &lms_pair(), if noisy { Some(&mut r) } else { None });
        let ex = extract(&s.set, &ExtractionConfig::default());
        check_invariants(&ex);
        let far = &s.walls_in_robot[2];
        let on = segments_on(&ex, far);
        assert_eq!(on.len(), 2, "far wall as {} segments", on.len());
        for i in on {
            let seg = &ex.segments[i];
            assert!(nees(seg, true_line(far)) < 13.8);
            for p in seg.endpoints {
                let x = pose.transform_point(p).x;
                assert!(!(1.9..=4.1).contains(&x), "segment {i} reaches into the shadow at x = {x:.2}");
            }
        }
        // The box's face towards the robot is its own segment.
        assert_eq!(segments_on(&ex, &s.walls_in_robot[4]).len(), 1);
    }
}

/// The wall behind the robot crosses the bearing ±180° where the merged sequence starts, and the
/// side walls cross ±90° where the front and rear scans meet: each is still one segment, with and
/// without other breakpoints in the scene.
#[test]
fn seam_wall_is_one_segment() {
    let mut r = rng(10);
    for walls in [room(), room_with_box()] {
        for heading in [0.0, 0.4, -0.7, PI, 2.0] {
            let pose = Pose2::new(1.5, 2.4, heading);
            for noisy in [false, true] {
                let s = scene(&walls, pose, &lms_pair(), if noisy { Some(&mut r) } else { None });
                let ex = extract(&s.set, &ExtractionConfig::default());
                check_invariants(&ex);
                for (k, w) in s.walls_in_robot.iter().enumerate().take(4) {
                    let count = segments_on(&ex, w).len();
                    assert_eq!(
                        count,
                        1,
                        "heading {heading}: room wall {k} as {count} segments\n{}",
                        describe(&ex, &s.walls_in_robot)
                    );
                }
            }
        }
    }
}

/// One 360° scanner (360 beams at 1°, off the robot origin): its sweep crosses the seam inside
/// the scan, and the wall behind is still one segment.
#[test]
fn single_full_circle_scanner_wraps() {
    let scanner = [Scanner {
        robot_from_sensor: Pose2::new(0.1, -0.05, 0.0),
        angle_min: -PI + 0.5f64.to_radians(),
        angle_increment: 1f64.to_radians(),
        beams: 360,
    }];
    let mut r = rng(16);
    for walls in [room(), room_with_box()] {
        for heading in [0.0, 1.0, -2.5] {
            let s = scene(&walls, Pose2::new(2.0, 2.2, heading), &scanner, Some(&mut r));
            let ex = extract(&s.set, &ExtractionConfig::default());
            check_invariants(&ex);
            for (k, w) in s.walls_in_robot.iter().enumerate().take(4) {
                let count = segments_on(&ex, w).len();
                assert_eq!(
                    count,
                    1,
                    "heading {heading}: wall {k} as {count} segments\n{}",
                    describe(&ex, &s.walls_in_robot)
                );
            }
        }
    }
}

/// A scanner sweeping clockwise (negative increment) gives the same segments as the same beams
/// listed counter-clockwise.
#[test]
fn clockwise_sweep_gives_the_same_segments() {
    let mut r = rng(17);
    let s = scene(&room_with_box(), Pose2::new(1.5, 1.2, 0.4), &lms_pair(), Some(&mut r));
    let mut reversed = s.set.clone();
    for scan in &mut reversed.scans {
        let n = scan.ranges.len() as f64;
        scan.angle_min += (n - 1.0) * scan.angle_increment;
        scan.angle_increment = -scan.angle_increment;
        scan.ranges.reverse();
    }
    let (a, b) = (extract(&s.set, &ExtractionConfig::default()), extract(&reversed, &ExtractionConfig::default()));
    assert_eq!(a.segments.len(), b.segments.len());
    for (x, y) in a.segments.iter().zip(&b.segments) {
        assert!(x.line.difference(y.line).norm() < 1e-9, "{:?} vs {:?}", x.line, y.line);
        assert!((x.endpoints[0] - y.endpoints[0]).norm() < 1e-9 && (x.endpoints[1] - y.endpoints[1]).norm() < 1e-9);
    }
    assert_eq!(a.corners.len(), b.corners.len());
}

/// A wall (here every wall and box face) seen by at least 6 beams over at least 0.3 m is
/// extracted in at least 95 % of noisy scans.
#[test]
fn short_walls_are_found() {
    let mut r = rng(11);
    let mut extractor = Extractor::default();
    let (mut eligible, mut found) = (0, 0);
    let (mut short_eligible, mut short_found) = (0, 0);
    for pose in free_poses(12, 400) {
        let s = scene(&room_with_box(), pose, &lms_pair(), Some(&mut r));
        let ex = extractor.extract(&s.set);
        for (k, w) in s.walls_in_robot.iter().enumerate() {
            // Hit points of wall k, ordered along it.
            let mut along: Vec<f64> = Vec::new();
            for (scan, hits) in s.set.scans.iter().zip(&s.hits) {
                for (i, hit) in hits.iter().enumerate() {
                    if *hit == Some(k) {
                        let b = scan.robot_from_sensor.phi + scan.bearing(i);
                        let range = scan.ranges[i].unwrap();
                        let o = Point2::new(scan.robot_from_sensor.x, scan.robot_from_sensor.y);
                        let p = o + Vector2::new(b.cos(), b.sin()) * range;
                        along.push((p - w.a).dot(&(w.b - w.a).normalize()));
                    }
                }
            }
            if along.len() < 6 {
                continue;
            }
            let span = along.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                - along.iter().cloned().fold(f64::INFINITY, f64::min);
            if span < 0.3 {
                continue;
            }
            let hit = !segments_on(&ex, w).is_empty();
            eligible += 1;
            found += usize::from(hit);
            if along.len() <= 14 {
                short_eligible += 1;
                short_found += usize::from(hit);
            }
        }
    }
    let rate = found as f64 / eligible as f64;
    let short_rate = short_found as f64 / short_eligible as f64;
    println!("found {found}/{eligible} ({rate:.3}); with 6–14 beams {short_found}/{short_eligible} ({short_rate:.3})");
    assert!(short_eligible > 100, "only {short_eligible} short walls");
    assert!(rate >= 0.95, "found {rate:.3}");
    assert!(short_rate >= 0.95, "short walls found {short_rate:.3}");
}

#[test]
fn single_visible_wall() {
    let walls = vec![wall(2.0, -3.0, 2.0, 3.0)];
    let mut r = rng(13);
    for scanners in [lms_pair(), front_only(1.0)] {
        let s = scene(&walls, Pose2::new(0.0, 0.0, 0.2), &scanners, None);
        let ex = extract(&s.set, &ExtractionConfig::default());
        check_invariants(&ex);
        assert_eq!(ex.segments.len(), 1, "{:?}", ex.segments);
        assert!(nees(&ex.segments[0], true_line(&s.walls_in_robot[0])) < 1e-12);
        // Noisy: always one segment holding every point, and NEES consistent with χ²(2).
        let runs = 200;
        let mut sum = 0.0;
        for _ in 0..runs {
            let s = scene(&walls, Pose2::new(0.0, 0.0, 0.2), &scanners, Some(&mut r));
            let ex = extract(&s.set, &ExtractionConfig::default());
            check_invariants(&ex);
            assert_eq!(ex.segments.len(), 1, "{}", describe(&ex, &s.walls_in_robot));
            assert!(ex.corners.is_empty());
            assert!(ex.point_segment.iter().all(|l| *l == Some(0)));
            sum += nees(&ex.segments[0], true_line(&s.walls_in_robot[0]));
        }
        let mean = sum / f64::from(runs);
        let band = 4.0 * 2.0 / f64::from(runs).sqrt();
        assert!((mean - 2.0).abs() < band, "mean NEES {mean:.3}");
    }
}

#[test]
fn works_at_half_one_and_two_degrees() {
    let mut r = rng(14);
    let pose = Pose2::new(2.0, 2.0, 0.1);
    for resolution in [0.5, 1.0, 2.0] {
        let s = scene(&room_with_box(), pose, &front_only(resolution), Some(&mut r));
        let ex = extract(&s.set, &ExtractionConfig::default());
        check_invariants(&ex);
        assert_eq!(ex.points.len(), s.set.scans[0].ranges.iter().flatten().count());
        // Visible from (2, 2) facing +x: the walls y = 0 (right), x = 6 (ahead, behind the box in
        // part), y = 4 (left), and the box face x = 3.5 (10 beams at 2°; its top y = 1.6 is seen
        // at grazing incidence by fewer than 3 beams at 2°).
        for k in [0, 1, 2, 7] {
            let count = segments_on(&ex, &s.walls_in_robot[k]).len();
            assert!(count >= 1, "{resolution}°: wall {k} missing");
        }
        let fraction = ex.point_segment.iter().flatten().count() as f64 / ex.points.len() as f64;
        assert!(fraction > 0.9, "{resolution}°: only {fraction:.2} of points on segments");
    }
}

#[test]
fn invalid_readings_are_dropped_without_breaking_walls() {
    let walls = vec![wall(2.0, -3.0, 2.0, 3.0)];
    let mut s = scene(&walls, Pose2::IDENTITY, &front_only(1.0), None);
    let scan = &mut s.set.scans[0];
    // Scatter NaN, ±inf, negative, below-minimum and beyond-maximum readings over the wall.
    let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0, 0.05, 9.0, 81.83];
    for (j, i) in (60..120).step_by(9).enumerate() {
        scan.ranges[i] = Some(bad[j % bad.len()]);
    }
    scan.ranges[90] = None;
    let valid = (0..scan.ranges.len()).filter(|&i| scan.valid_range(i).is_some()).count();
    let ex = extract(&s.set, &ExtractionConfig::default());
    check_invariants(&ex);
    assert_eq!(ex.points.len(), valid);
    assert!(ex.points.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
    assert_eq!(ex.segments.len(), 1, "{:?}", ex.segments);
    // Max-range everywhere but a few beams: no segment, no panic.
    let scan = &mut s.set.scans[0];
    for (i, range) in scan.ranges.iter_mut().enumerate() {
        if i % 40 != 0 {
            *range = Some(9.0);
        }
    }
    let ex = extract(&s.set, &ExtractionConfig::default());
    check_invariants(&ex);
    assert!(ex.segments.is_empty());
}

fn scan_of(ranges: Vec<Option<f64>>) -> ScanSet {
    ScanSet {
        timestamp: 0.0,
        scans: vec![LaserScan {
            timestamp: 0.0,
            robot_from_sensor: Pose2::IDENTITY,
            angle_min: -FRAC_PI_2,
            angle_increment: 1f64.to_radians(),
            range_min: 0.1,
            range_max: 8.0,
            sigma_range: 0.01,
            sigma_bearing: 0.0,
            ranges,
        }],
    }
}

#[test]
fn degenerate_inputs_do_not_panic() {
    let config = ExtractionConfig::default();
    let empty = ScanSet { timestamp: 0.0, scans: vec![] };
    assert_eq!(extract(&empty, &config), Extraction::default());
    assert_eq!(extract(&scan_of(vec![]), &config), Extraction::default());
    let ex = extract(&scan_of(vec![None; 181]), &config);
    assert!(ex.points.is_empty() && ex.segments.is_empty());
    let mut one = vec![None; 181];
    one[40] = Some(2.0);
    // A lone return is dropped as isolated, and kept with the rejection off.
    let ex = extract(&scan_of(one.clone()), &config);
    assert!(ex.points.is_empty() && ex.segments.is_empty());
    let keep_all = ExtractionConfig { max_isolated_run: 0, veil_angle: 0.0, ..config.clone() };
    let ex = extract(&scan_of(one), &keep_all);
    assert_eq!(ex.points.len(), 1);
    assert!(ex.segments.is_empty());
    // The same point many times over (zero increment), and a zero-range burst.
    let mut set = scan_of(vec![Some(2.0); 50]);
    set.scans[0].angle_increment = 0.0;
    let ex = extract(&set, &config);
    check_invariants(&ex);
    assert!(ex.segments.is_empty());
    let mut set = scan_of(vec![Some(2.0); 50]);
    set.scans[0].angle_increment = 1e-12;
    let ex = extract(&set, &config);
    check_invariants(&ex);
    assert!(ex.segments.is_empty());
    // Non-finite pose, non-finite noise, and a full-circle set of duplicates.
    let mut set = scan_of(vec![Some(2.0); 181]);
    set.scans[0].robot_from_sensor.x = f64::NAN;
    set.scans[0].sigma_range = f64::NAN;
    check_invariants(&extract(&set, &config));
    let mut set = scan_of(vec![Some(1.0); 361]);
    set.scans[0].angle_min = -PI;
    check_invariants(&extract(&set, &config));
    let mut set = scan_of(vec![Some(1.0); 3]);
    set.scans[0].angle_increment = 2.0;
    check_invariants(&extract(&set, &config));
    // Zero noise: still finite.
    let mut s = scene(&room(), Pose2::new(2.0, 2.0, 0.0), &lms_pair(), None);
    for scan in &mut s.set.scans {
        scan.sigma_range = 0.0;
    }
    let ex = extract(&s.set, &config);
    check_invariants(&ex);
    assert_eq!(ex.segments.len(), 4);
}

#[test]
fn extractor_reuse_gives_the_same_result() {
    let mut r = rng(15);
    let mut extractor = Extractor::default();
    let a = scene(&room_with_box(), Pose2::new(1.0, 1.0, 0.5), &lms_pair(), Some(&mut r));
    let b = scene(&room(), Pose2::new(4.0, 3.0, -1.0), &front_only(0.5), Some(&mut r));
    let first = extractor.extract(&a.set);
    let _ = extractor.extract(&b.set);
    assert_eq!(extractor.extract(&a.set), first);
    assert_eq!(extract(&a.set, &ExtractionConfig::default()), first);
}

/// The first scan of the Intel Research Lab log (CARMEN, 180 beams at 1°, 81.83 m = no return):
/// the robot stands in a corridor with walls about 1.05 m to either side.
#[test]
fn real_carmen_scan_gives_plausible_segments() {
    use std::io::{BufRead, BufReader};
    let path = "/work/shared/data/intel/intel.clf.gz";
    let Ok(file) = std::fs::File::open(path) else {
        eprintln!("skipping: {path} not found");
        return;
    };
    let reader = BufReader::new(flate2::read::GzDecoder::new(file));
    let lines: Vec<String> =
        reader.lines().map_while(Result::ok).filter(|l| l.starts_with("FLASER ")).take(300).collect();
    let line = lines.first().expect("a FLASER line").clone();
    let fields: Vec<&str> = line.split_whitespace().collect();
    let count: usize = fields[1].parse().unwrap();
    assert_eq!(count, 180);
    let ranges: Vec<Option<f64>> = fields[2..2 + count].iter().map(|f| f.parse::<f64>().ok()).collect();
    let set = ScanSet {
        timestamp: 0.0,
        scans: vec![LaserScan {
            timestamp: 0.0,
            robot_from_sensor: Pose2::IDENTITY,
            angle_min: -FRAC_PI_2,
            angle_increment: 1f64.to_radians(),
            range_min: 0.05,
            range_max: 81.0,
            sigma_range: 0.01,
            sigma_bearing: 0.0,
            ranges,
        }],
    };
    let ex = extract(&set, &ExtractionConfig::default());
    check_invariants(&ex);
    for (i, s) in ex.segments.iter().enumerate() {
        println!(
            "segment {i}: α {:.1}°, r {:.3} m, length {:.2} m, {} points, σ_α {:.2}°, σ_r {:.1} mm",
            s.line.alpha.to_degrees(),
            s.line.r,
            s.length(),
            s.num_points,
            s.covariance[(0, 0)].sqrt().to_degrees(),
            s.covariance[(1, 1)].sqrt() * 1e3
        );
    }
    assert!(ex.points.len() < 180, "81.83 readings must be dropped");
    assert!(ex.segments.len() >= 2);
    // The two corridor walls: normals to the right and to the left, about 1.05 m away.
    for side in [-FRAC_PI_2, FRAC_PI_2] {
        let wall = ex
            .segments
            .iter()
            .find(|s| wrap_angle(s.line.alpha - side).abs() < 10f64.to_radians())
            .unwrap_or_else(|| panic!("no corridor wall at α = {side:.2}"));
        assert!((wall.line.r - 1.06).abs() < 0.05, "wall at {:.3} m", wall.line.r);
        assert!(wall.length() > 1.0, "wall only {:.2} m", wall.length());
    }
    // Over the first 300 scans (the robot driving down the corridor and into rooms): never a
    // panic, every point on a segment close to its line, and segments on almost every scan.
    let mut extractor = Extractor::default();
    let mut total = 0;
    for line in &lines {
        let fields: Vec<&str> = line.split_whitespace().collect();
        let count: usize = fields[1].parse().unwrap();
        let mut set = set.clone();
        set.scans[0].ranges = fields[2..2 + count].iter().map(|f| f.parse::<f64>().ok()).collect();
        let ex = extractor.extract(&set);
        check_invariants(&ex);
        total += ex.segments.len();
        for (p, label) in ex.points.iter().zip(&ex.point_segment) {
            if let Some(i) = label {
                let d = ex.segments[*i].line.signed_distance(*p).abs();
                assert!(d < 0.1, "point {p} is {d:.3} m off segment {i}");
            }
        }
    }
    let mean = total as f64 / lines.len() as f64;
    println!("{} scans, {mean:.1} segments per scan", lines.len());
    assert!(mean >= 2.0, "only {mean:.1} segments per scan");
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    fn reading() -> impl Strategy<Value = Option<f64>> {
        prop_oneof![
            3 => (0.0..9.0f64).prop_map(Some),
            1 => Just(None),
            1 => prop_oneof![
                Just(f64::NAN),
                Just(f64::INFINITY),
                Just(-1.0),
                Just(0.0),
                Just(2.0)
            ]
            .prop_map(Some),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// Arbitrary readings, scanner poses and steps: never a panic, always consistent output.
        #[test]
        fn arbitrary_scans_give_consistent_output(
            front in proptest::collection::vec(reading(), 0..200),
            rear in proptest::collection::vec(reading(), 0..200),
            step in 0.001..0.1f64,
            offset in -0.5..0.5f64,
            phi in -PI..PI,
        ) {
            let make = |ranges: Vec<Option<f64>>, pose: Pose2| LaserScan {
                timestamp: 0.0,
                robot_from_sensor: pose,
                angle_min: -FRAC_PI_2,
                angle_increment: step,
                range_min: 0.1,
                range_max: 8.0,
                sigma_range: 0.01,
                sigma_bearing: 0.001,
                ranges,
            };
            let set = ScanSet {
                timestamp: 0.0,
                scans: vec![make(front, Pose2::new(offset, 0.0, phi)), make(rear, Pose2::new(-offset, 0.1, phi + PI))],
            };
            let ex = extract(&set, &ExtractionConfig::default());
            check_invariants(&ex);
        }
    }
}

/// Mixed pixels (issue 10): where a beam's footprint straddles the box's silhouette the LMS200
/// reads a value between the box and the wall behind it. Such phantom points are dropped before
/// extraction (and reported), the segments are those of the clean scan, and without the
/// rejection the phantoms reach the point list.
#[test]
fn phantom_points_between_a_box_and_the_wall_behind_are_rejected() {
    let walls = room_with_box();
    let mut phantoms_seen = 0;
    for (k, pose) in free_poses(31, 12).into_iter().enumerate() {
        let mut sc = scene(&walls, pose, &lms_pair(), Some(&mut rng(100 + k as u64)));
        let clean = sc.set.clone();
        // At every box-to-wall depth step (consecutive beams on the box and on a room wall, more
        // than 0.3 m apart), the beam on the far side reads an energy-weighted mix instead.
        let mut phantoms = Vec::new();
        for (s, scan) in sc.set.scans.iter_mut().enumerate() {
            for i in 1..scan.ranges.len() {
                let (Some(a), Some(b)) = (sc.hits[s][i - 1], sc.hits[s][i]) else { continue };
                let on_box = |w: usize| w >= 4;
                if on_box(a) == on_box(b) {
                    continue;
                }
                let (Some(ra), Some(rb)) = (scan.ranges[i - 1], scan.ranges[i]) else { continue };
                if (ra - rb).abs() < 0.3 {
                    continue;
                }
                let (near_beam, far_beam) = if ra < rb { (i - 1, i) } else { (i, i - 1) };
                let (near, far) = (ra.min(rb), ra.max(rb));
                let f = 0.3 + 0.4 * ((i * 7 + k) % 10) as f64 / 10.0; // spot fraction on the box
                let mixed = f * near + (1.0 - f) * far;
                let _ = near_beam;
                scan.ranges[far_beam] = Some(mixed);
                let bearing = scan.robot_from_sensor.phi + scan.bearing(far_beam);
                let origin = scan.robot_from_sensor;
                phantoms.push(Point2::new(origin.x + mixed * bearing.cos(), origin.y + mixed * bearing.sin()));
            }
        }
        if phantoms.is_empty() {
            continue;
        }
        phantoms_seen += phantoms.len();
        let mut extractor = Extractor::new(ExtractionConfig::default());
        let ex = extractor.extract(&sc.set);
        check_invariants(&ex);
        let rejected: Vec<_> = extractor.rejected().to_vec();
        for p in &phantoms {
            assert!(
                !ex.points.iter().any(|q| (q - p).norm() < 1e-9),
                "pose {k}: phantom point {p:?} kept\n{}",
                describe(&ex, &sc.walls_in_robot)
            );
            assert!(
                rejected.iter().any(|(q, _)| (q - p).norm() < 1e-9),
                "pose {k}: phantom point {p:?} not reported: {rejected:?}"
            );
        }
        // The segments are those of the clean scan less what the replaced beams carried: every
        // segment lies on a true wall.
        let reference = Extractor::new(ExtractionConfig::default()).extract(&clean);
        for seg in &ex.segments {
            let on_a_wall = sc.walls_in_robot.iter().any(|w| {
                let t = true_line(w);
                wrap_angle(seg.line.alpha - t.alpha).abs() < 0.05 && (seg.line.r - t.r).abs() < 0.05
            });
            assert!(on_a_wall, "pose {k}: segment {:?} on no wall\n{}", seg.line, describe(&ex, &sc.walls_in_robot));
        }
        assert!(
            ex.segments.len() + 1 >= reference.segments.len(),
            "pose {k}: {} segments with phantoms, {} without",
            ex.segments.len(),
            reference.segments.len()
        );
        // Without the rejection the phantoms are points of the scan.
        let keep_all = ExtractionConfig { max_isolated_run: 0, veil_angle: 0.0, ..ExtractionConfig::default() };
        let raw = extract(&sc.set, &keep_all);
        assert!(phantoms.iter().all(|p| raw.points.iter().any(|q| (q - p).norm() < 1e-9)));
    }
    assert!(phantoms_seen >= 10, "only {phantoms_seen} phantom points made");
}

#[test]
fn isolated_returns_are_dropped_and_walls_kept() {
    // A lone return in the middle of nothing, and a pair; a dropout inside a wall splits nothing.
    let mut ranges = vec![None; 181];
    ranges[20] = Some(5.0);
    ranges[60] = Some(3.0);
    ranges[61] = Some(3.01);
    for (i, r) in ranges.iter_mut().enumerate().take(170).skip(100) {
        let b = (-90.0 + i as f64).to_radians();
        *r = Some(2.0 / (b - 1.2).cos().max(0.3));
    }
    ranges[130] = None;
    let set = scan_of(ranges);
    let mut extractor = Extractor::new(ExtractionConfig::default());
    let ex = extractor.extract(&set);
    let rejected = extractor.rejected();
    assert_eq!(rejected.len(), 3, "{rejected:?}");
    assert!(rejected.iter().all(|(_, why)| *why == Rejection::Isolated));
    assert_eq!(ex.points.len(), 69, "the wall's points stay");
    let three = ExtractionConfig { max_isolated_run: 1, ..ExtractionConfig::default() };
    let mut extractor = Extractor::new(three);
    let _ = extractor.extract(&set);
    assert_eq!(extractor.rejected().len(), 1, "a run of two is kept with max_isolated_run = 1");
}

/// A short face seen with a handful of beams, and one more reading 6 cm behind its line just
/// past its end (a corner sample of the next face, or a mixed pixel there): the sample must be
/// trimmed even where that leaves fewer than `min_points`, and the face then gives no segment
/// from this view. Kept, it tilts the line by degrees at every view from about there, and a
/// filter that sees the face only so becomes sure of the wrong direction (small boxes and blunt
/// polygon vertices of generated worlds were mapped 5–7° off, as ghosts, that way).
#[test]
fn a_short_face_is_not_tilted_by_a_corner_sample_past_its_end() {
    let face_x = 3.0;
    let step = 2f64.to_radians();
    for on_face in [4usize, 5, 6, 8] {
        let mut ranges = vec![None; 91];
        for k in 0..on_face {
            ranges[45 + k] = Some(face_x / (k as f64 * step).cos());
        }
        let past = on_face as f64 * step;
        ranges[45 + on_face] = Some((face_x + 0.06) / past.cos());
        let mut set = scan_of(ranges);
        set.scans[0].angle_increment = step;
        let ex = extract(&set, &ExtractionConfig::default());
        check_invariants(&ex);
        let truth = Line { alpha: 0.0, r: face_x };
        for seg in &ex.segments {
            let error = wrap_angle(seg.line.alpha - truth.alpha).to_degrees();
            assert!(error.abs() < 0.5, "{on_face} readings on the face: its line is {error:.2}° off");
            assert_eq!(seg.num_points, on_face, "the corner sample is part of the segment");
        }
        // Fewer readings than `min_points` on the face once the sample is trimmed: no segment.
        assert_eq!(ex.segments.len(), usize::from(on_face >= 5), "{on_face} readings: {:?}", ex.segments);
        // Trimmed only down to `min_points` (the real-log setting), four readings and the sample
        // make a segment, tilted.
        let kept = extract(&set, &ExtractionConfig { trim_below_min_points: false, ..ExtractionConfig::default() });
        if on_face == 4 {
            assert_eq!(kept.segments.len(), 1);
            let error = wrap_angle(kept.segments[0].line.alpha - truth.alpha).to_degrees();
            assert!(error.abs() > 3.0, "the sample tilts the line: {error:.2}°");
        } else {
            assert_eq!(kept.segments, ex.segments, "{on_face} readings: trimmed either way");
        }
    }
}
