//! Behaviour of [`Slam`] on hand-made observations and on synthetic line worlds, for both
//! filters: the update report, collinear walls across a doorway, segment growth, merging of
//! duplicates, the drop rule, lines through the map origin, and corner links.

mod line_world;

use line_world::{observe, odometry, path, Scanner, World};
use nalgebra::{Matrix2, Matrix3, Point2};
use rand::rngs::StdRng;
use rand::SeedableRng;
use smartrob_slam::filter::{
    FilterKind, MapChange, NewLineConfig, RecoveryConfig, RejectReason, Slam, SlamConfig, UpdateReport,
};
use smartrob_slam::map::{LineId, MapLine};
use smartrob_slam::sensor::OdometryNoiseModel;
use smartrob_slam::{Corner, Extraction, Line, LineObservation, OdometryIncrement, Pose2, Segment};
use std::collections::BTreeMap;

const FILTERS: [FilterKind; 2] = [FilterKind::Full, FilterKind::Simplified];

fn slam(filter: FilterKind) -> Slam {
    Slam::new(SlamConfig { filter, ..SlamConfig::default() })
}

/// The noise-free observation of the map segment `a`–`b` from `pose_map_robot`.
fn seen(a: (f64, f64), b: (f64, f64), pose_map_robot: Pose2) -> LineObservation {
    let [a, b] = [a, b].map(|p| pose_map_robot.inverse_transform_point(Point2::new(p.0, p.1)));
    let line = Line::through(a, b).unwrap();
    LineObservation {
        line,
        covariance: Matrix2::new(1e-5, 0.0, 0.0, 1e-4),
        endpoints: Segment::new(line.project(a), line.project(b)),
        num_points: 30,
    }
}

fn extraction(segments: Vec<LineObservation>) -> Extraction {
    Extraction { segments, ..Extraction::default() }
}

fn still() -> OdometryIncrement {
    OdometryIncrement {
        timestamp: 0.0,
        delta: Pose2::IDENTITY,
        covariance: Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-6, 1e-6, 1e-7)),
    }
}

/// Lines whose normal is within 0.1 rad of `alpha` (either sign of the normal) and r of `r`.
fn lines_near(slam: &Slam, alpha: f64, r: f64) -> Vec<MapLine> {
    slam.lines()
        .into_iter()
        .filter(|l| {
            let d = smartrob_slam::wrap_angle(l.line.alpha - alpha).abs();
            (d < 0.1 && (l.line.r - r).abs() < 0.1)
                || ((d - std::f64::consts::PI).abs() < 0.1 && (l.line.r + r).abs() < 0.1)
        })
        .collect()
}

#[test]
fn update_report_explains_every_observation() {
    for filter in FILTERS {
        let mut slam = slam(filter);
        let pose = Pose2::IDENTITY;
        let mut bad = seen((1.0, -1.0), (1.0, 1.0), pose);
        bad.covariance[(1, 1)] = -1.0;
        let first = slam.update(&extraction(vec![
            seen((2.0, -1.0), (2.0, 1.0), pose),
            seen((-1.0, 3.0), (1.0, 3.0), pose),
            seen((-3.0, 0.0), (-3.0, 0.1), pose), // 0.1 m: too short for a new line
            bad,
        ]));
        assert_eq!(first.new_lines.len(), 2, "{filter}: {first:?}");
        for o in &first.observations[..2] {
            assert_eq!(o.rejected, Some(RejectReason::NoCandidate), "{filter}");
            assert!(o.created.is_some() && o.matched.is_none());
        }
        assert_eq!(first.observations[2].rejected, Some(RejectReason::TooShort));
        assert_eq!(first.observations[3].rejected, Some(RejectReason::InvalidObservation));
        slam.predict(&still());
        let second = slam.update(&extraction(vec![
            seen((2.0, -0.5), (2.0, 1.5), pose),
            seen((-1.0, 3.0), (1.0, 3.0), pose),
            seen((0.5, -4.0), (3.0, -4.0), pose),
        ]));
        for (o, id) in second.observations[..2].iter().zip(&first.new_lines) {
            assert_eq!(o.matched, Some(*id), "{filter}: {o:?}");
            let nis = o.nis.unwrap();
            assert!((0.0..9.21).contains(&nis), "{filter}: NIS {nis}");
            assert!(o.innovation.unwrap().norm() < 1e-3);
        }
        assert_eq!(second.observations[2].rejected.map(|r| matches!(r, RejectReason::OutsideGate { .. })), Some(true));
        assert_eq!(second.new_lines.len(), 1);
        assert_eq!(slam.lines().len(), 3);
        // Ids are stable and sorted.
        let ids: Vec<u32> = slam.lines().iter().map(|l| l.id.0).collect();
        assert_eq!(ids, vec![0, 1, 2]);
    }
}

#[test]
fn collinear_walls_across_a_doorway_stay_two_lines() {
    // Two walls on y = 2 with a 0.9 m doorway, and walls around to localise against.
    let world = World::default()
        .polyline(&[(-2.0, 2.0), (3.0, 2.0)], false)
        .polyline(&[(3.9, 2.0), (9.0, 2.0)], false)
        .polyline(&[(-2.0, -1.5), (9.0, -1.5)], false)
        .polyline(&[(-2.0, -1.5), (-2.0, 2.0)], false);
    for filter in FILTERS {
        let mut rng = StdRng::seed_from_u64(21);
        let mut slam = slam(filter);
        let truth = path(&[Pose2::IDENTITY, Pose2::new(6.0, 0.0, 0.0)], 0.2, 0.1);
        for w in truth.windows(2) {
            slam.predict(&odometry(w[0].between(w[1]), &OdometryNoiseModel::default(), &mut rng));
            slam.update(&observe(&world, w[1], &Scanner::default(), &mut rng).extraction);
        }
        let on_wall = lines_near(&slam, std::f64::consts::FRAC_PI_2, 2.0);
        assert_eq!(on_wall.len(), 2, "{filter}: {on_wall:#?}");
        let (l, r) = (&on_wall[0], &on_wall[1]);
        let xs = |m: &MapLine| (m.segment[0].x.min(m.segment[1].x), m.segment[0].x.max(m.segment[1].x));
        let (a, b) = if xs(l).0 < xs(r).0 { (xs(l), xs(r)) } else { (xs(r), xs(l)) };
        let gap = b.0 - a.1;
        assert!((gap - 0.9).abs() < 0.15, "{filter}: doorway {gap:.3} m wide, expected 0.9 m");
    }
}

#[test]
fn segment_grows_as_more_of_the_wall_is_seen() {
    let world = World::default().polyline(&[(-10.0, 2.0), (10.0, 2.0)], false);
    let scanner = Scanner { max_range: 4.0, ..Scanner::default() };
    for filter in FILTERS {
        let mut rng = StdRng::seed_from_u64(2);
        let mut slam = slam(filter);
        let truth = path(&[Pose2::IDENTITY, Pose2::new(4.0, 0.0, 0.0)], 0.25, 0.1);
        let mut last_length = 0.0;
        for (k, w) in truth.windows(2).enumerate() {
            if k > 0 {
                slam.predict(&odometry(w[0].between(w[1]), &OdometryNoiseModel::default(), &mut rng));
            }
            slam.update(&observe(&world, w[1], &scanner, &mut rng).extraction);
            let lines = slam.lines();
            assert_eq!(lines.len(), 1, "{filter}: {lines:#?}");
            let wall = &lines[0];
            for p in wall.segment {
                assert!(wall.line.signed_distance(p).abs() < 1e-9, "endpoints lie on the line");
            }
            assert!(wall.length() >= last_length - 0.05, "{filter}: the segment shrank");
            last_length = wall.length();
        }
        // Seen from x = 0 to x = 4 within 4 m: about [−3.46, 7.46].
        assert!((last_length - 10.9).abs() < 0.4, "{filter}: length {last_length:.2} m, expected ≈ 10.9 m");
    }
}

#[test]
fn two_pieces_of_one_wall_are_merged_once_seen_whole() {
    for filter in FILTERS {
        let mut slam = slam(filter);
        let pose = Pose2::IDENTITY;
        // An occluder hid the middle of the wall y = 2: two pieces 1.2 m apart, two lines.
        let first =
            slam.update(&extraction(vec![seen((-3.0, 2.0), (-0.6, 2.0), pose), seen((0.6, 2.0), (3.0, 2.0), pose)]));
        assert_eq!(first.new_lines.len(), 2, "{filter}");
        slam.predict(&still());
        let second = slam.update(&extraction(vec![seen((-2.5, 2.0), (2.5, 2.0), pose)]));
        assert_eq!(second.merged.len(), 1, "{filter}: {second:?}");
        assert_eq!(second.merged[0].0, first.new_lines[0], "the older line is kept");
        let lines = slam.lines();
        assert_eq!(lines.len(), 1, "{filter}: {lines:#?}");
        assert!((lines[0].length() - 6.0).abs() < 1e-6, "{filter}: {:?}", lines[0].segment);
        assert_eq!(lines[0].observations, 3);
        assert!(slam.line(second.merged[0].1).is_none());
    }
}

#[test]
fn a_line_seen_once_and_then_seen_through_is_dropped() {
    for filter in FILTERS {
        let mut slam = slam(filter);
        let pose = Pose2::IDENTITY;
        // A real wall at y = 3 and a spurious segment at y = 1.
        let first =
            slam.update(&extraction(vec![seen((-4.0, 3.0), (4.0, 3.0), pose), seen((-0.5, 1.0), (0.5, 1.0), pose)]));
        let mut replay = Replay::default();
        replay.apply(&first, &slam);
        let spurious = first.new_lines[1];
        // The next scan's beams pass y = 1 and hit y = 3.
        let points: Vec<Point2<f64>> = (20..=160)
            .map(|deg| {
                let t = f64::from(deg).to_radians();
                Point2::new(3.0 * t.cos() / t.sin(), 3.0)
            })
            .collect();
        slam.predict(&still());
        let mut next = extraction(vec![seen((-4.0, 3.0), (4.0, 3.0), pose)]);
        next.point_segment = vec![Some(0); points.len()];
        next.points = points.clone();
        let second = slam.update(&next);
        assert_eq!(second.removed, vec![spurious], "{filter}: {second:?}");
        assert!(second.changes.contains(&MapChange::Dropped(spurious)), "{filter}: {second:?}");
        replay.apply(&second, &slam);
        replay.assert_matches(&slam, "after the drop");
        assert_eq!(slam.lines().len(), 1);

        // A line seen once that is merely hidden now (beams stop short of it) stays.
        let mut slam = self::slam(filter);
        slam.update(&extraction(vec![seen((-4.0, 3.0), (4.0, 3.0), pose)]));
        let blocked: Vec<Point2<f64>> = points.iter().map(|p| Point2::from(p.coords * 0.3)).collect();
        slam.predict(&still());
        let mut next = extraction(vec![]);
        next.points = blocked;
        next.point_segment = vec![None; next.points.len()];
        let report = slam.update(&next);
        assert!(report.removed.is_empty(), "{filter}: {report:?}");
        assert_eq!(slam.lines().len(), 1);
    }
}

/// A person who stood still while the robot saw them three times, then walked away: with the
/// repeated drop rule the segment goes at the third scan that sees through its place (not
/// before), a match in between starts the count again, and scans of a lost robot (no
/// observation matched) never count. Without the rule (the default) it stays.
#[test]
fn a_line_seen_a_few_times_goes_after_repeated_contradictions_of_a_healthy_association() {
    let pose = Pose2::IDENTITY;
    let wall = || seen((-4.0, 3.0), (4.0, 3.0), pose);
    let person = || seen((-0.3, 1.0), (0.3, 1.0), pose);
    // Beams that pass y = 1 and hit the wall at y = 3.
    let through: Vec<Point2<f64>> = (20..=160)
        .map(|deg| {
            let t = f64::from(deg).to_radians();
            Point2::new(3.0 * t.cos() / t.sin(), 3.0)
        })
        .collect();
    let scan = |segments: Vec<LineObservation>| {
        let mut e = extraction(segments);
        e.points = through.clone();
        e.point_segment = vec![None; through.len()];
        e
    };
    for filter in FILTERS {
        let mut config = SlamConfig { filter, ..SlamConfig::default() };
        config.drop.max_observations_repeated = 30;
        config.drop.repeat = 3;
        let setup = |config: SlamConfig| {
            let mut slam = Slam::new(config);
            let first = slam.update(&extraction(vec![wall(), person()]));
            let id = first.new_lines[1];
            for _ in 0..2 {
                slam.predict(&still());
                let r = slam.update(&extraction(vec![wall(), person()]));
                assert_eq!(r.num_matched(), 2, "{filter}: {r:?}");
            }
            (slam, id)
        };
        let alive = |slam: &Slam, id: LineId| slam.lines().iter().any(|l| l.id == id);

        let (mut slam, id) = setup(config);
        for k in 1..=3 {
            slam.predict(&still());
            let r = slam.update(&scan(vec![wall()]));
            assert_eq!(r.removed.contains(&id), k == 3, "{filter}, contradicting scan {k}: {r:?}");
            assert_eq!(alive(&slam, id), k < 3, "{filter}, contradicting scan {k}");
        }

        // Two contradictions, a match, two more: the count started again.
        let (mut slam, id) = setup(config);
        for segments in [vec![wall()], vec![wall()], vec![wall(), person()], vec![wall()], vec![wall()]] {
            slam.predict(&still());
            slam.update(&scan(segments));
        }
        assert!(alive(&slam, id), "{filter}: a match in between restarts the count");

        // A lost robot: its one observation matches nothing (a wall in a new place each time)
        // while the scan sees through the person; five such scans drop nothing.
        let (mut slam, id) = setup(config);
        for k in 0..5 {
            slam.predict(&still());
            let x = 6.0 + f64::from(k);
            let r = slam.update(&scan(vec![seen((x, -4.0), (x, 4.0), pose)]));
            assert_eq!(r.num_matched(), 0, "{filter}: {r:?}");
        }
        assert!(alive(&slam, id), "{filter}: an unhealthy association must not drop lines seen three times");

        // The default has no repeated rule.
        let (mut slam, id) = setup(SlamConfig { filter, ..SlamConfig::default() });
        for _ in 0..5 {
            slam.predict(&still());
            slam.update(&scan(vec![wall()]));
        }
        assert!(alive(&slam, id), "{filter}: the default keeps lines seen three times");
    }
}

#[test]
fn a_wall_through_the_map_origin_is_one_line() {
    // The wall y = 0, x ∈ [2, 6] passes through the start pose's extension: its map r is ≈ 0
    // and the sign of r flips with the noise; it must still be one line.
    let world = World::default().polyline(&[(2.0, 0.0), (6.0, 0.0)], false).polyline(&[(-1.0, 4.0), (7.0, 4.0)], false);
    for filter in FILTERS {
        let mut rng = StdRng::seed_from_u64(9);
        let mut slam = slam(filter);
        let truth = path(
            &[Pose2::IDENTITY, Pose2::new(0.0, 1.5, 0.0), Pose2::new(4.0, 1.5, 0.0), Pose2::new(4.0, -1.5, 0.0)],
            0.2,
            0.1,
        );
        for w in truth.windows(2) {
            slam.predict(&odometry(w[0].between(w[1]), &OdometryNoiseModel::default(), &mut rng));
            slam.update(&observe(&world, w[1], &Scanner::default(), &mut rng).extraction);
        }
        let near_origin: Vec<MapLine> = slam.lines().into_iter().filter(|l| l.line.r < 0.3).collect();
        assert_eq!(near_origin.len(), 1, "{filter}: {:#?}", slam.lines());
        let wall = &near_origin[0];
        assert!(wall.line.r >= 0.0);
        assert!(wall.line.alpha.sin().abs() > 0.99, "{filter}: normal along ±y, α = {}", wall.line.alpha);
        assert!(wall.length() > 3.5, "{filter}: {wall:?}");
        assert_eq!(slam.lines().len(), 2, "{filter}: {:#?}", slam.lines());
    }
}

#[test]
fn corners_link_map_lines() {
    for filter in FILTERS {
        let mut slam = slam(filter);
        let pose = Pose2::IDENTITY;
        let mut first = extraction(vec![seen((3.0, -2.0), (3.0, 2.0), pose), seen((3.0, 2.0), (-2.0, 2.0), pose)]);
        first.corners = vec![Corner { first: 0, second: 1, point: Point2::new(3.0, 2.0) }];
        let report = slam.update(&first);
        let (a, b) = (report.new_lines[0], report.new_lines[1]);
        assert_eq!(slam.corner_links(), vec![(a, b)]);
        // Corners naming segments out of range are ignored.
        let mut junk = extraction(vec![seen((3.0, -2.0), (3.0, 2.0), pose)]);
        junk.corners = vec![Corner { first: 0, second: 7, point: Point2::new(3.0, 2.0) }];
        slam.predict(&still());
        slam.update(&junk);
        assert_eq!(slam.corner_links(), vec![(a, b)]);
        slam.predict(&still());
        slam.update(&first);
        let chains = slam.chains();
        assert_eq!(chains.len(), 1, "{filter}: {chains:?}");
        assert_eq!(chains[0].open_ends.len(), 2);
    }
}

#[test]
fn bad_odometry_is_ignored() {
    for filter in FILTERS {
        let mut slam = slam(filter);
        let mut odo = still();
        odo.delta.x = f64::NAN;
        slam.predict(&odo);
        assert_eq!(slam.pose(), Pose2::IDENTITY);
        assert_eq!(slam.pose_covariance(), Matrix3::zeros());
        assert_eq!(slam.config().filter, filter);
    }
}

#[test]
fn recovers_from_an_unseen_turn_instead_of_doubling_the_walls() {
    // The robot is knocked 0.12 rad and 0.1 m sideways (a collision) while odometry reports
    // nothing: every observation fails the gate. With recovery the filter finds the pose again
    // and adds no line; without it, every wall is doubled.
    let world = World::default().rectangle((-2.0, -2.0), (5.0, 3.0)).rectangle((1.0, 0.8), (1.8, 1.4));
    for filter in FILTERS {
        for recovery in [true, false] {
            let mut rng = StdRng::seed_from_u64(4);
            let config = SlamConfig {
                filter,
                recovery: RecoveryConfig {
                    sigma: if recovery { RecoveryConfig::default().sigma } else { None },
                    ..RecoveryConfig::default()
                },
                ..SlamConfig::default()
            };
            let mut slam = Slam::new(config);
            let scanner = Scanner::default();
            let truth = path(&[Pose2::IDENTITY, Pose2::new(1.0, 0.0, 0.0)], 0.2, 0.1);
            for w in truth.windows(2) {
                slam.predict(&odometry(w[0].between(w[1]), &OdometryNoiseModel::default(), &mut rng));
                slam.update(&observe(&world, w[1], &scanner, &mut rng).extraction);
            }
            let lines_before = slam.lines().len();
            let knocked = truth.last().unwrap().compose(Pose2::new(0.0, 0.1, 0.12));
            slam.predict(&still());
            let report = slam.update(&observe(&world, knocked, &scanner, &mut rng).extraction);
            let pose = slam.pose();
            let error = (pose.x - knocked.x).hypot(pose.y - knocked.y);
            if recovery {
                assert!(report.recovered, "{filter}: {report:#?}");
                assert!(report.new_lines.is_empty(), "{filter}: {report:#?}");
                assert!(error < 0.03, "{filter}: position error {error:.3} m after recovery");
                assert!(smartrob_slam::wrap_angle(pose.phi - knocked.phi).abs() < 0.01);
                assert_eq!(slam.lines().len(), lines_before);
            } else {
                assert!(!report.recovered);
                assert!(report.new_lines.len() >= 3, "{filter}: without recovery the walls double: {report:#?}");
            }
        }
    }
}

#[test]
fn a_cluttered_scan_with_hundreds_of_segments_is_handled() {
    // 300 short segments on a circle (1.2° apart, not merged), seen twice: all are matched the
    // second time (past `jcbb_max_observations`, by nearest neighbour); an empty scan is fine.
    for filter in FILTERS {
        let segments: Vec<LineObservation> = (0..300)
            .map(|k| {
                let t = f64::from(k) * std::f64::consts::TAU / 300.0;
                let (c, s) = (5.0 * t.cos(), 5.0 * t.sin());
                let d = (-t.sin() * 0.04, t.cos() * 0.04);
                seen((c - d.0, s - d.1), (c + d.0, s + d.1), Pose2::IDENTITY)
            })
            .collect();
        let mut slam =
            Slam::new(SlamConfig { filter, new_lines: NewLineConfig { min_length: 0.05 }, ..SlamConfig::default() });
        slam.update(&extraction(segments.clone()));
        assert_eq!(slam.lines().len(), 300, "{filter}");
        slam.predict(&still());
        let report = slam.update(&extraction(segments));
        assert_eq!(report.num_matched(), 300, "{filter}");
        slam.predict(&still());
        assert!(slam.update(&Extraction::default()).observations.is_empty());
        assert_eq!(slam.lines().len(), 300);
    }
}

/// Points every 5 cm on the map segment `a`–`b`, in the frame of `pose_map_robot`.
fn points_on(a: (f64, f64), b: (f64, f64), pose_map_robot: Pose2) -> Vec<Point2<f64>> {
    let (a, b) = (Point2::new(a.0, a.1), Point2::new(b.0, b.1));
    let n = ((b - a).norm() / 0.05).ceil() as usize;
    (0..=n).map(|k| pose_map_robot.inverse_transform_point(a + (b - a) * (k as f64 / n as f64))).collect()
}

/// The x range of a map segment.
fn x_extent(line: &MapLine) -> [f64; 2] {
    let [a, b] = line.segment.points().map(|p| p.x);
    [a.min(b), a.max(b)]
}

/// Regression (lab_complex, the notch): a wall and a pillar lined up with it, with no returns
/// between them, were extracted as one segment; the map segment of the wall grew 2.3 m across
/// the gap to the pillar. The extent now grows only over the stretches the segment's points
/// cover.
#[test]
fn segment_fitted_across_a_gap_in_its_support_does_not_grow_the_map_segment_over_the_gap() {
    for filter in FILTERS {
        let pose = Pose2::IDENTITY;
        let mut slam = slam(filter);
        let mut first = extraction(vec![seen((0.0, 2.0), (2.0, 2.0), pose)]);
        first.points = points_on((0.0, 2.0), (2.0, 2.0), pose);
        first.point_segment = vec![Some(0); first.points.len()];
        let wall = slam.update(&first).new_lines[0];
        // The same line observed from 0 to 4.5 m, with points only on [0, 2.2] and [4.3, 4.5].
        let mut points = points_on((0.0, 2.0), (2.2, 2.0), pose);
        points.extend(points_on((4.3, 2.0), (4.5, 2.0), pose));
        let mut gapped = extraction(vec![seen((0.0, 2.0), (4.5, 2.0), pose)]);
        gapped.point_segment = vec![Some(0); points.len()];
        gapped.points = points;
        slam.predict(&still());
        let report = slam.update(&gapped);
        assert_eq!(report.observations[0].matched, Some(wall), "{filter}: {report:?}");
        let xs = x_extent(&slam.line(wall).unwrap());
        assert!(xs[0].abs() < 0.01 && (xs[1] - 2.2).abs() < 0.01, "{filter}: extent x {xs:?}, expected [0, 2.2] m");
        // Points that cover the whole observed segment grow it all the way.
        let mut full = extraction(vec![seen((0.0, 2.0), (4.5, 2.0), pose)]);
        full.points = points_on((0.0, 2.0), (4.5, 2.0), pose);
        full.point_segment = vec![Some(0); full.points.len()];
        slam.predict(&still());
        slam.update(&full);
        let xs = x_extent(&slam.line(wall).unwrap());
        assert!((xs[1] - 4.5).abs() < 0.01, "{filter}: extent x {xs:?}, expected [0, 4.5] m");
        // A new line from a gapped observation takes its longest covered stretch.
        let mut slam = self::slam(filter);
        let mut points = points_on((0.0, 2.0), (0.2, 2.0), pose);
        points.extend(points_on((1.0, 2.0), (3.0, 2.0), pose));
        let mut gapped = extraction(vec![seen((0.0, 2.0), (3.0, 2.0), pose)]);
        gapped.point_segment = vec![Some(0); points.len()];
        gapped.points = points;
        let id = slam.update(&gapped).new_lines[0];
        let xs = x_extent(&slam.line(id).unwrap());
        assert!((xs[0] - 1.0).abs() < 0.01 && (xs[1] - 3.0).abs() < 0.01, "{filter}: new line x {xs:?}");
    }
}

/// Regression (angled, lab_complex): an observation a degree or two off a confidently known
/// wall fails the match gate and the merge test, and became a second line on the wall; its end
/// in the middle of the wall stayed an open end that no exploration could close. A worse
/// estimate within 5 cm of a better one is now removed; one farther off (a ghost wall) is kept.
#[test]
fn a_worse_estimate_of_a_known_wall_is_removed_and_a_ghost_farther_off_is_kept() {
    for filter in FILTERS {
        for (offset, removed) in [(0.0, true), (0.08, false)] {
            let pose = Pose2::IDENTITY;
            let mut slam = slam(filter);
            let wall = slam.update(&extraction(vec![seen((-3.0, 2.0), (3.0, 2.0), pose)])).new_lines[0];
            for _ in 0..20 {
                slam.predict(&still());
                slam.update(&extraction(vec![seen((-3.0, 2.0), (3.0, 2.0), pose)]));
            }
            // 2° off the wall, ends 3.5 cm from it (plus the offset).
            let tilt = 2f64.to_radians().tan();
            let duplicate = seen((-1.0, 2.0 + offset - tilt), (1.0, 2.0 + offset + tilt), pose);
            slam.predict(&still());
            let report = slam.update(&extraction(vec![duplicate]));
            assert_eq!(report.new_lines.len(), 1, "{filter}, offset {offset} m: {report:?}");
            let created = report.new_lines[0];
            let lines = slam.lines();
            if removed {
                assert_eq!(report.removed, vec![created], "{filter}: {report:?}");
                assert_eq!(lines.len(), 1, "{filter}: {lines:#?}");
                assert_eq!(lines[0].id, wall);
            } else {
                assert!(report.removed.is_empty(), "{filter}, offset {offset} m: {report:?}");
                assert_eq!(lines.len(), 2, "{filter}, offset {offset} m: {lines:#?}");
            }
        }
    }
}

/// Regression (lab_complex, the alcove and notch corners): segments fitted across a corner, or
/// overshooting it at 8–10°, were created once, never matched again and stayed as short ghost
/// walls. A line seen once whose place the next scan explains by a better-known wall is dropped;
/// a real wall seen once, whose place the scan shows as its own, stays.
#[test]
fn a_line_seen_once_whose_place_the_next_scan_explains_by_a_known_wall_is_dropped() {
    for filter in FILTERS {
        let pose = Pose2::IDENTITY;
        let mut slam = slam(filter);
        let wall = seen((-4.0, 3.0), (4.0, 3.0), pose);
        slam.update(&extraction(vec![wall]));
        slam.predict(&still());
        // A bad fit 8.5° off the wall, crossing it, and a real short wall at y = 2.5.
        let tilt = 8.5f64.to_radians().tan() * 0.2;
        let ghost = seen((0.0, 3.0 - tilt), (0.4, 3.0 + tilt), pose);
        let real = seen((1.0, 2.5), (1.5, 2.5), pose);
        let report = slam.update(&extraction(vec![wall, ghost, real]));
        assert_eq!(report.new_lines.len(), 2, "{filter}: {report:?}");
        let (ghost_id, real_id) = (report.new_lines[0], report.new_lines[1]);
        // The next scan: beams every 0.5° hit y = 3, except where the short wall stands.
        let points: Vec<Point2<f64>> = (40..=280)
            .map(|k| {
                let t = (f64::from(k) * 0.5).to_radians();
                let x_near = 2.5 * t.cos() / t.sin();
                if (1.0..=1.5).contains(&x_near) {
                    Point2::new(x_near, 2.5)
                } else {
                    Point2::new(3.0 * t.cos() / t.sin(), 3.0)
                }
            })
            .collect();
        let mut next = extraction(vec![wall]);
        next.point_segment = points.iter().map(|p| (p.y > 2.9).then_some(0)).collect();
        next.points = points;
        slam.predict(&still());
        let report = slam.update(&next);
        assert_eq!(report.removed, vec![ghost_id], "{filter}: {report:?}");
        assert!(slam.line(real_id).is_some(), "{filter}: the real wall stays");
    }
}

/// A reader of the per-step record: the map replayed from each update's changes, reading the
/// state of every created or updated line from the filter after the update.
#[derive(Default)]
struct Replay {
    lines: BTreeMap<LineId, MapLine>,
}

impl Replay {
    fn apply(&mut self, report: &UpdateReport, slam: &Slam) {
        let mut read = Vec::new();
        for change in &report.changes {
            match *change {
                MapChange::Created(id) | MapChange::Updated(id) => read.push(id),
                MapChange::Merged { from, .. } => {
                    self.lines.remove(&from);
                    read.retain(|&r| r != from);
                }
                MapChange::Dropped(id) => {
                    self.lines.remove(&id);
                    read.retain(|&r| r != id);
                }
            }
        }
        for id in read {
            let line = slam.line(id).unwrap_or_else(|| panic!("{id} named by the changes does not exist"));
            self.lines.insert(id, line);
        }
    }

    /// Bit for bit the same lines as the filter's.
    fn assert_matches(&self, slam: &Slam, what: &str) {
        let bits = |l: &MapLine| {
            let mut v = vec![l.line.alpha.to_bits(), l.line.r.to_bits(), u64::from(l.observations)];
            v.extend(l.covariance.iter().map(|c| c.to_bits()));
            v.extend(l.segment.iter().flat_map(|p| [p.x.to_bits(), p.y.to_bits()]));
            (l.id, v)
        };
        let replayed: Vec<_> = self.lines.values().map(bits).collect();
        let actual: Vec<_> = slam.lines().iter().map(bits).collect();
        assert_eq!(replayed, actual, "{what}");
    }
}

/// Replaying the map changes of every update reproduces `lines()` exactly, on a noisy loop with
/// sparse updates (creations, updates, merges and drops all happen), for both filters; and the
/// candidates of each observation hold its matched line with the reported NIS.
#[test]
fn replaying_the_map_changes_reproduces_the_map() {
    let world = World::default()
        .rectangle((-2.0, -2.0), (8.0, 6.0))
        .rectangle((1.5, 1.2), (2.7, 2.6))
        .rectangle((2.0, -1.3), (4.5, -1.0))
        .rectangle((0.3, 4.6), (1.3, 5.0));
    let waypoints = [
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(4.0, 0.0, 0.0),
        Pose2::new(5.5, 2.0, 1.57),
        Pose2::new(4.0, 4.0, 3.1),
        Pose2::new(0.0, 4.0, 3.1),
        Pose2::new(-1.0, 2.0, -1.57),
        Pose2::new(0.0, 0.0, 0.0),
    ];
    let truth = path(&waypoints, 0.2, 0.15);
    let base = OdometryNoiseModel::default();
    let model = OdometryNoiseModel {
        sigma_per_metre: base.sigma_per_metre * 4.0,
        sigma_turn_per_metre: base.sigma_turn_per_metre * 4.0,
        sigma_per_radian: base.sigma_per_radian * 4.0,
        sigma_floor: base.sigma_floor,
    };
    let scanner = Scanner { min_length: 0.1, min_beams: 4, ..Scanner::default() };
    for filter in FILTERS {
        let mut counts = [0usize; 4];
        for seed in 0..3 {
            let mut rng = StdRng::seed_from_u64(seed);
            let mut slam = slam(filter);
            let mut replay = Replay::default();
            for (k, w) in truth.windows(2).enumerate() {
                slam.predict(&odometry(w[0].between(w[1]), &model, &mut rng));
                if k % 3 != 0 {
                    continue;
                }
                let seen = observe(&world, w[1], &scanner, &mut rng);
                let report = slam.update(&seen.extraction);
                replay.apply(&report, &slam);
                replay.assert_matches(&slam, &format!("{filter}, seed {seed}, step {k}"));
                for change in &report.changes {
                    counts[match change {
                        MapChange::Created(_) => 0,
                        MapChange::Updated(_) => 1,
                        MapChange::Merged { .. } => 2,
                        MapChange::Dropped(_) => 3,
                    }] += 1;
                }
                for o in &report.observations {
                    if let (Some(id), Some(nis)) = (o.matched, o.nis) {
                        assert!(o.candidates.contains(&(id, nis)), "{o:?}");
                    }
                    assert!(o.candidates.windows(2).all(|w| w[0].1 <= w[1].1), "{o:?}");
                }
            }
        }
        // Drops need scan points, which this world's extraction does not carry: the drop test
        // below replays them.
        assert!(counts[..3].iter().all(|&c| c > 0), "{filter}: created, updated, merged = {counts:?}");
    }
}

/// The noisy loop of [`replaying_the_map_changes_reproduces_the_map`], one seed: the final pose,
/// the line count and the sum of the lines' (α, r), and an FNV-1a digest of the bits of every
/// pose and of the final map.
fn fingerprint(filter: FilterKind) -> (Pose2, usize, f64, u64) {
    let world = World::default()
        .rectangle((-2.0, -2.0), (8.0, 6.0))
        .rectangle((1.5, 1.2), (2.7, 2.6))
        .rectangle((2.0, -1.3), (4.5, -1.0));
    let waypoints = [
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(4.0, 0.0, 0.0),
        Pose2::new(5.5, 2.0, 1.57),
        Pose2::new(4.0, 4.0, 3.1),
        Pose2::new(0.0, 4.0, 3.1),
        Pose2::new(0.0, 0.0, -1.57),
    ];
    let truth = path(&waypoints, 0.2, 0.15);
    let base = OdometryNoiseModel::default();
    let model = OdometryNoiseModel { sigma_per_metre: base.sigma_per_metre * 3.0, ..base };
    let mut rng = StdRng::seed_from_u64(7);
    let mut slam = slam(filter);
    let mut digest = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |v: f64| {
        for b in v.to_bits().to_le_bytes() {
            digest = (digest ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for w in truth.windows(2) {
        slam.predict(&odometry(w[0].between(w[1]), &model, &mut rng));
        slam.update(&observe(&world, w[1], &Scanner::default(), &mut rng).extraction);
        let p = slam.pose();
        [p.x, p.y, p.phi].into_iter().chain(slam.pose_covariance().iter().copied()).for_each(&mut eat);
    }
    let lines = slam.lines();
    for l in &lines {
        [l.line.alpha, l.line.r, l.segment[0].x, l.segment[0].y, l.segment[1].x, l.segment[1].y]
            .into_iter()
            .chain(l.covariance.iter().copied())
            .for_each(&mut eat);
    }
    let sum = lines.iter().map(|l| l.line.alpha.abs() + l.line.r).sum();
    (slam.pose(), lines.len(), sum, digest)
}

/// A regression guard for refactorings that must not change behaviour: the noisy loop ends
/// where it ended when the guard was written (to 1e-9; the digest, printed with
/// `--nocapture`, is bit-exact on one machine but may differ across CPUs through the BLAS
/// kernels' runtime dispatch).
#[test]
fn a_fixed_noisy_loop_ends_where_it_always_did() {
    let expected = [
        (FilterKind::Full, [-0.034876013595, -0.007434943978, -1.573367133964], 10, 41.505673539815),
        (FilterKind::Simplified, [-0.031702764237, -0.001630477632, -1.574153052272], 13, 57.245261991497),
    ];
    for (filter, pose, lines, sum) in expected {
        let (p, n, s, digest) = fingerprint(filter);
        println!(
            "{filter}: pose [{:.12}, {:.12}, {:.12}], {n} lines, sum {s:.12}, digest {digest:016x}",
            p.x, p.y, p.phi
        );
        assert_eq!(n, lines, "{filter}");
        assert!(
            (p.x - pose[0]).abs() < 1e-9 && (p.y - pose[1]).abs() < 1e-9 && (p.phi - pose[2]).abs() < 1e-9,
            "{filter}: {p:?}"
        );
        assert!((s - sum).abs() < 1e-9, "{filter}: {s}");
    }
}

/// Two faces `a_len` and `b_len` long turning by `turn_deg` at the vertex (0, 2): face A along
/// y = 2 up to the vertex, face B on from it. Returns (A's ends, B's ends, the bridge's ends):
/// the chord from A's far end to B's, moved halfway towards the vertex (as a least-squares fit
/// of both faces' points lies).
fn blunt_vertex(turn_deg: f64, a_len: f64, b_len: f64) -> [((f64, f64), (f64, f64)); 3] {
    let t = turn_deg.to_radians();
    let (a0, v, b1) = ((-a_len, 2.0), (0.0, 2.0), (b_len * t.cos(), 2.0 - b_len * t.sin()));
    // Offset of the vertex from the chord, split in two.
    let chord = Line::through(Point2::new(a0.0, a0.1), Point2::new(b1.0, b1.1)).unwrap();
    let h = 0.5 * chord.signed_distance(Point2::new(v.0, v.1));
    let n = chord.normal();
    let shift = |p: (f64, f64)| (p.0 + h * n.x, p.1 + h * n.y);
    [(a0, v), (v, b1), (shift(a0), shift(b1))]
}

fn bridge_slam(filter: FilterKind, max_turn_deg: f64) -> Slam {
    let mut config = SlamConfig { filter, ..SlamConfig::default() };
    config.merge.vertex_bridge_max_turn = max_turn_deg.to_radians();
    Slam::new(config)
}

/// Regression (generated worlds, the ghost-only runs: mixed 2, 9, 15, 38): a segment fitted
/// across the blunt vertex of two short polygon faces from afar, where the scan does not
/// resolve the vertex, is matched scan after scan, while nearer scans make a line of each face.
/// It is 6° from both faces and within 5 cm of them: a ghost wall. With the vertex-bridge rule
/// it goes once both faces are map lines; a turn beyond the rule's limit, a bridge within 4° of
/// one face, a bridge that a face does not cover, and the default configuration (rule off) keep
/// it.
#[test]
fn a_segment_fitted_across_a_blunt_vertex_goes_once_both_faces_are_mapped() {
    let pose = Pose2::IDENTITY;
    for filter in FILTERS {
        // (turn, face lengths, the rule's limit, removed): the last but one bridge lies 2° from
        // its long face, which it stands for.
        let cases = [
            (12.0, [0.45, 0.45], 30.0, true),
            (20.0, [0.45, 0.45], 30.0, true),
            (40.0, [0.45, 0.45], 30.0, false),
            (12.0, [1.5, 0.3], 30.0, false),
            (12.0, [0.45, 0.45], 0.0, false),
        ];
        for (turn, [a_len, b_len], max_turn, removed) in cases {
            let [a, b, bridge] = blunt_vertex(turn, a_len, b_len);
            let mut slam = bridge_slam(filter, max_turn);
            let first = slam.update(&extraction(vec![seen(bridge.0, bridge.1, pose)]));
            let bridge_id = first.new_lines[0];
            slam.predict(&still());
            let report = slam.update(&extraction(vec![seen(a.0, a.1, pose), seen(b.0, b.1, pose)]));
            assert_eq!(report.new_lines.len(), 2, "{filter}, turn {turn}°: {report:?}");
            let kept: Vec<LineId> = slam.lines().iter().map(|l| l.id).collect();
            if removed {
                assert_eq!(report.removed, vec![bridge_id], "{filter}, turn {turn}°: {report:?}");
                assert!(report.changes.contains(&MapChange::Dropped(bridge_id)));
                assert_eq!(kept, report.new_lines, "{filter}, turn {turn}°");
            } else {
                assert!(report.removed.is_empty(), "{filter}, turn {turn}°, limit {max_turn}°: {report:?}");
                assert_eq!(kept.len(), 3, "{filter}, turn {turn}°");
            }
        }

        // Where the second face is seen for only 0.3 m of the 0.7 m the bridge spans past the
        // vertex, nothing covers the bridge's last 0.4 m (more than the merge gap): it stays.
        let [a, _, bridge] = blunt_vertex(12.0, 0.45, 0.7);
        let [_, b, _] = blunt_vertex(12.0, 0.45, 0.3);
        let mut slam = bridge_slam(filter, 30.0);
        slam.update(&extraction(vec![seen(bridge.0, bridge.1, pose)]));
        slam.predict(&still());
        let report = slam.update(&extraction(vec![seen(a.0, a.1, pose), seen(b.0, b.1, pose)]));
        assert_eq!(report.new_lines.len(), 2, "{filter}: {report:?}");
        assert!(report.removed.is_empty(), "{filter}: {report:?}");
    }
}
