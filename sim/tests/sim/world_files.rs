//! World files: the bundled worlds are valid and drivable, and every malformed input is an error
//! naming the file, the place and the problem (never a panic).

use super::{bundled, bundled_path, BUNDLED};
use proptest::prelude::*;
use smartrob_sim::{Mover, MoverMode, Problem, RobotConfig, Surface, World, WorldError, DEFAULT_MOVER_RADIUS};

const VALID: &str = r#"# a valid world
name = "t"
[robot]
x = 1.0
y = 1.0
heading_deg = 0.0

[[walls]]
points = [[0.0, 0.0], [6.0, 0.0], [6.0, 4.0], [0.0, 4.0]]
closed = true

[[boxes]]
center = [4.0, 2.5]
size = [1.0, 0.5]
angle_deg = 30.0

[[polygons]]
points = [[4.5, 0.6], [5.5, 0.6], [5.0, 1.2]]

[[circles]]
center = [2.0, 3.0]
radius = 0.15
"#;

fn parse(text: &str) -> Result<World, WorldError> {
    World::from_toml_str(text, "bad.toml")
}

/// The error for `text`, which must be one.
fn error(text: &str) -> WorldError {
    match parse(text) {
        Ok(_) => panic!("accepted an invalid world:\n{text}"),
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.starts_with("bad.toml:"), "message lacks the file: {msg}");
            e
        }
    }
}

/// Asserts a validation error with `problem` at item `item` on line `line`.
fn invalid(text: &str, item: &str, line: usize, problem: &Problem) {
    let e = error(text);
    let msg = e.to_string();
    match &e {
        WorldError::Invalid { item: got_item, line: got_line, problem: got, .. } => {
            assert_eq!(got_item, item, "item in {msg}");
            assert_eq!(*got_line, line, "line in {msg}");
            assert_eq!(got, problem, "problem in {msg}");
            assert!(msg.contains(item), "message lacks the item: {msg}");
        }
        other => panic!("expected a validation error, got {other:?}: {msg}"),
    }
}

/// Asserts a parse error (syntax, unknown key, type) at `line` whose message contains `needle`.
fn parse_error(text: &str, line: usize, needle: &str) {
    let e = error(text);
    let msg = e.to_string();
    match &e {
        WorldError::Parse { line: got, .. } => {
            assert_eq!(*got, line, "line in {msg}");
            assert!(msg.contains(needle), "message lacks {needle:?}: {msg}");
        }
        other => panic!("expected a parse error, got {other:?}: {msg}"),
    }
}

const ROBOT: &str = "[robot]\nx = 1.0\ny = 1.0\n";

#[test]
fn valid_world_parses_with_all_item_kinds() {
    let w = parse(VALID).expect("valid");
    assert_eq!(w.name, "t");
    assert_eq!((w.walls.len(), w.boxes.len(), w.polygons.len(), w.circles.len()), (1, 1, 1, 1));
    assert_eq!(w.edges().len(), 4 + 4 + 3);
    assert!((w.total_wall_length() - 20.0).abs() < 1e-12);
    let (lo, hi) = w.bounding_box();
    assert_eq!((lo, hi), ([0.0, 0.0], [6.0, 4.0]));
    let s = w.summary();
    for needle in ["walls: 1", "boxes: 1, polygons: 1, circles: 1", "20.00 m", "6.00 m × 4.00 m"] {
        assert!(s.contains(needle), "summary lacks {needle:?}:\n{s}");
    }
    assert!((w.boxes[0].angle - 30f64.to_radians()).abs() < 1e-12);
}

#[test]
fn name_defaults_to_file_stem_and_polygons_become_counter_clockwise() {
    let text = format!("{ROBOT}[[polygons]]\npoints = [[3.0, 3.0], [3.0, 4.0], [4.0, 4.0], [4.0, 3.0]]\n");
    let w = World::from_toml_str(&text, "some/dir/my_world.toml").expect("valid");
    assert_eq!(w.name, "my_world");
    let p = &w.polygons[0].points;
    let area2: f64 = (0..p.len()).map(|i| p[i].x * p[(i + 1) % p.len()].y - p[(i + 1) % p.len()].x * p[i].y).sum();
    assert!(area2 > 0.0, "polygon not counter-clockwise: {p:?}");
}

#[test]
fn bundled_worlds_are_valid_and_drivable() {
    let robot = RobotConfig::default();
    for name in BUNDLED {
        let w = bundled(name);
        assert_eq!(w.name, name);
        let clearance = w.clearance(w.robot_start, &robot);
        assert!(clearance >= 0.8 - 1e-9, "{name}: start footprint only {clearance:.3} m from the nearest item");
        let (lo, hi) = w.bounding_box();
        let (dx, dy) = (hi[0] - lo[0], hi[1] - lo[1]);
        assert!((6.0..=14.0).contains(&dx) && (6.0..=14.0).contains(&dy), "{name}: {dx:.1} m × {dy:.1} m");
        // Obstacles keep 1.2 m from the walls and from each other, so that the 0.6 m wide
        // robot can drive around each one.
        let obstacles: Vec<Vec<[nalgebra::Point2<f64>; 2]>> = w
            .boxes
            .iter()
            .map(|b| {
                let c = b.corners();
                (0..4).map(|i| [c[i], c[(i + 1) % 4]]).collect()
            })
            .chain(w.polygons.iter().map(|p| p.edges()))
            .collect();
        let wall_edges: Vec<_> = w.walls.iter().flat_map(|x| x.edges()).collect();
        let seg_dist =
            |a: &[nalgebra::Point2<f64>; 2], b: &[nalgebra::Point2<f64>; 2]| segment_distance(a[0], a[1], b[0], b[1]);
        for (i, o) in obstacles.iter().enumerate() {
            for e in o {
                for wall in &wall_edges {
                    let d = seg_dist(e, wall);
                    assert!(d >= 1.2, "{name}: obstacle {i} {d:.2} m from a wall");
                }
                for (j, other) in obstacles.iter().enumerate().skip(i + 1) {
                    for f in other {
                        let d = seg_dist(e, f);
                        assert!(d >= 1.2, "{name}: obstacles {i} and {j} {d:.2} m apart");
                    }
                }
                for c in &w.circles {
                    let d = point_segment(c.center, e[0], e[1]) - c.radius;
                    assert!(d >= 1.2, "{name}: obstacle {i} {d:.2} m from a pillar");
                }
            }
        }
        for c in &w.circles {
            for wall in &wall_edges {
                let d = point_segment(c.center, wall[0], wall[1]) - c.radius;
                assert!(d >= 1.2, "{name}: pillar {d:.2} m from a wall");
            }
        }
        let text = std::fs::read_to_string(bundled_path(name)).expect("readable");
        assert!(text.starts_with('#'), "{name} does not start with a comment");
    }
}

#[test]
fn two_rooms_door_is_at_least_1_5_m_wide() {
    let w = bundled("two_rooms");
    // The two dividing-wall polylines: the door is the gap between them.
    let lower = &w.walls[1];
    let upper = &w.walls[2];
    let gap = lower
        .edges()
        .iter()
        .flat_map(|a| upper.edges().into_iter().map(move |b| segment_distance(a[0], a[1], b[0], b[1])))
        .fold(f64::INFINITY, f64::min);
    assert!(gap >= 1.5, "door only {gap:.2} m wide");
}

fn point_segment(p: nalgebra::Point2<f64>, a: nalgebra::Point2<f64>, b: nalgebra::Point2<f64>) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

fn segment_distance(
    a: nalgebra::Point2<f64>,
    b: nalgebra::Point2<f64>,
    c: nalgebra::Point2<f64>,
    d: nalgebra::Point2<f64>,
) -> f64 {
    // Non-crossing segments in these worlds: the distance is attained at an endpoint.
    point_segment(a, c, d).min(point_segment(b, c, d)).min(point_segment(c, a, b)).min(point_segment(d, a, b))
}

#[test]
fn unknown_keys_are_rejected_with_their_line() {
    parse_error(&format!("colour = 1\n{ROBOT}"), 1, "colour");
    parse_error(&format!("{ROBOT}[[walls]]\npoints = [[0, 0], [1, 0]]\nthickness = 0.1\n"), 6, "thickness");
    parse_error("[robot]\nx = 1\ny = 1\nz = 3\n", 4, "z");
}

#[test]
fn wrong_types_are_rejected() {
    parse_error("[robot]\nx = \"one\"\ny = 1.0\n", 2, "");
    parse_error(&format!("{ROBOT}[[walls]]\npoints = [[0, 0], [1, 0]]\nclosed = \"yes\"\n"), 6, "");
    invalid(
        &format!("{ROBOT}[[circles]]\ncenter = [5, 2, 3]\nradius = 1\n"),
        "circles[0].center",
        5,
        &Problem::NotAPoint { got: 3 },
    );
    invalid(
        &format!("{ROBOT}[[walls]]\npoints = [[0, 0], [1]]\n"),
        "walls[0].points[1]",
        5,
        &Problem::NotAPoint { got: 1 },
    );
}

#[test]
fn syntax_errors_are_rejected() {
    parse_error("[robot\nx = 1\n", 1, "");
    parse_error("[robot]\nx = 1\ny = \n", 3, "");
    parse_error(&format!("{ROBOT}[[walls]]\npoints = [[0, 0], [1, 0]\n"), 5, "");
}

#[test]
fn missing_robot_and_missing_keys_are_rejected() {
    invalid("[[walls]]\npoints = [[0, 0], [1, 0]]\n", "robot", 1, &Problem::MissingRobot);
    parse_error("[robot]\nx = 1.0\n[[walls]]\npoints = [[0, 0], [1, 0]]\n", 1, "y");
    invalid(ROBOT, "world", 1, &Problem::Empty);
}

#[test]
fn non_finite_numbers_are_rejected() {
    invalid("[robot]\nx = nan\ny = 1\n[[circles]]\ncenter = [5, 5]\nradius = 1\n", "robot.x", 2, &Problem::NotFinite);
    invalid(&format!("{ROBOT}[[walls]]\npoints = [[0, 0], [inf, 0]]\n"), "walls[0].points[1]", 5, &Problem::NotFinite);
    invalid(
        &format!("{ROBOT}[[circles]]\ncenter = [5, 5]\nradius = -inf\n"),
        "circles[0].radius",
        6,
        &Problem::NotFinite,
    );
    invalid(
        &format!("{ROBOT}[[boxes]]\ncenter = [5, 5]\nsize = [1, 1]\nangle_deg = nan\n"),
        "boxes[0].angle_deg",
        7,
        &Problem::NotFinite,
    );
    invalid(
        "[robot]\nx = 1\ny = 1\nheading_deg = inf\n[[circles]]\ncenter = [5, 5]\nradius = 1\n",
        "robot.heading_deg",
        4,
        &Problem::NotFinite,
    );
}

#[test]
fn absurdly_large_coordinates_are_rejected() {
    invalid(&format!("{ROBOT}[[walls]]\npoints = [[0, 0], [1e9, 0]]\n"), "walls[0].points[1]", 5, &Problem::TooLarge);
    invalid(
        &format!("{ROBOT}[[circles]]\ncenter = [5, 5]\nradius = 1e6\n"),
        "circles[0].radius",
        6,
        &Problem::TooLarge,
    );
}

#[test]
fn zero_length_edges_are_rejected() {
    invalid(
        &format!("{ROBOT}[[walls]]\npoints = [[0, 0], [5, 0],\n  [5, 0], [5, 5]]\n"),
        "walls[0].points[2]",
        6,
        &Problem::ZeroLengthEdge { index: 2 },
    );
    // A closed wall that repeats its first point at the end.
    invalid(
        &format!("{ROBOT}[[walls]]\npoints = [[0, 0], [5, 0], [5, 5], [0, 0]]\nclosed = true\n"),
        "walls[0].points[3]",
        5,
        &Problem::ZeroLengthEdge { index: 3 },
    );
    invalid(
        &format!("{ROBOT}[[polygons]]\npoints = [[3, 3], [4, 3], [4, 3], [4, 4]]\n"),
        "polygons[0].points[2]",
        5,
        &Problem::ZeroLengthEdge { index: 2 },
    );
}

#[test]
fn too_few_points_are_rejected() {
    invalid(
        &format!("{ROBOT}[[walls]]\npoints = [[0, 0]]\n"),
        "walls[0].points",
        5,
        &Problem::TooFewPoints { got: 1, need: 2 },
    );
    invalid(
        &format!("{ROBOT}[[walls]]\npoints = [[0, 0], [5, 0]]\nclosed = true\n"),
        "walls[0].points",
        5,
        &Problem::TooFewPoints { got: 2, need: 3 },
    );
    invalid(
        &format!("{ROBOT}[[polygons]]\npoints = [[3, 3], [4, 3]]\n"),
        "polygons[0].points",
        5,
        &Problem::TooFewPoints { got: 2, need: 3 },
    );
}

#[test]
fn self_intersecting_and_flat_polygons_are_rejected() {
    invalid(
        &format!("{ROBOT}[[polygons]]\npoints = [[3, 3], [4, 4], [4, 3], [3, 4]]\n"),
        "polygons[0].points",
        5,
        &Problem::SelfIntersecting { first: 0, second: 2 },
    );
    invalid(
        &format!("{ROBOT}[[polygons]]\npoints = [[3, 3], [4, 3], [5, 3]]\n"),
        "polygons[0].points",
        5,
        &Problem::ZeroArea,
    );
    // Concave is fine.
    parse(&format!("{ROBOT}[[polygons]]\npoints = [[3, 3], [5, 3], [5, 4], [4, 4], [4, 5], [3, 5]]\n"))
        .expect("concave polygon is valid");
}

#[test]
fn non_positive_sizes_and_radii_are_rejected() {
    invalid(&format!("{ROBOT}[[boxes]]\ncenter = [5, 5]\nsize = [0, 1]\n"), "boxes[0].size", 6, &Problem::NotPositive);
    invalid(&format!("{ROBOT}[[boxes]]\ncenter = [5, 5]\nsize = [1, -1]\n"), "boxes[0].size", 6, &Problem::NotPositive);
    invalid(
        &format!("{ROBOT}[[circles]]\ncenter = [5, 5]\nradius = 0\n"),
        "circles[0].radius",
        6,
        &Problem::NotPositive,
    );
}

#[test]
fn sizes_below_a_millimetre_and_angles_beyond_ten_turns_are_rejected() {
    // A radius of 1e-300 m would be invisible to every beam and zero in the f32 physics; a
    // heading of 1e300° has no angle left after rounding.
    invalid(
        &format!("{ROBOT}[[circles]]\ncenter = [5, 5]\nradius = 1e-300\n"),
        "circles[0].radius",
        6,
        &Problem::TooSmall,
    );
    invalid(
        &format!("{ROBOT}[[boxes]]\ncenter = [5, 5]\nsize = [1, 0.0004]\n"),
        "boxes[0].size",
        6,
        &Problem::TooSmall,
    );
    invalid(
        "[robot]\nx = 1\ny = 1\nheading_deg = 1e300\n[[walls]]\npoints = [[0, 0], [9, 0], [9, 9], [0, 9]]\nclosed = true\n",
        "robot.heading_deg",
        4,
        &Problem::AngleTooLarge,
    );
    invalid(
        &format!("{ROBOT}[[boxes]]\ncenter = [5, 5]\nsize = [1, 1]\nangle_deg = -7200\n"),
        "boxes[0].angle_deg",
        7,
        &Problem::AngleTooLarge,
    );
    // At the limits: accepted.
    parse(&format!("{ROBOT}[[circles]]\ncenter = [5, 5]\nradius = 0.001\n")).expect("a 1 mm pillar");
    parse(&format!("{ROBOT}[[boxes]]\ncenter = [5, 5]\nsize = [1, 1]\nangle_deg = 3600\n")).expect("ten turns");
    let msg = error(&format!("{ROBOT}[[circles]]\ncenter = [5, 5]\nradius = 1e-9\n")).to_string();
    assert!(msg.contains("below 0.001 m"), "{msg}");
}

#[test]
fn start_pose_overlapping_anything_is_rejected() {
    // The footprint is 0.35 m long and 0.60 m wide around (1, 1).
    let cases = [
        ("[[walls]]\npoints = [[0, 1.25], [3, 1.25]]\n", "walls[0]"),
        ("[[walls]]\npoints = [[1.1, 0], [1.1, 3]]\n", "walls[0]"),
        ("[[boxes]]\ncenter = [1.5, 1.0]\nsize = [0.8, 0.2]\n", "boxes[0]"),
        // a box wholly inside the footprint
        ("[[boxes]]\ncenter = [1.0, 1.0]\nsize = [0.1, 0.1]\n", "boxes[0]"),
        ("[[polygons]]\npoints = [[1.1, 1.1], [2, 1.1], [2, 2]]\n", "polygons[0]"),
        // the footprint wholly inside a polygon
        ("[[polygons]]\npoints = [[0, 0], [3, 0], [3, 3], [0, 3]]\n", "polygons[0]"),
        ("[[circles]]\ncenter = [1.0, 1.5]\nradius = 0.25\n", "circles[0]"),
    ];
    for (items, what) in cases {
        invalid(&format!("{ROBOT}{items}"), "robot", 1, &Problem::StartOverlaps { item: what.to_string() });
    }
    // Rotating the robot by 90° turns its 0.30 m half-width along x: now it touches x = 1.25.
    parse("[robot]\nx = 1\ny = 1\n[[walls]]\npoints = [[1.25, 0], [1.25, 3]]\n")
        .expect("0.175 m half-length clears 1.25");
    invalid(
        "[robot]\nx = 1\ny = 1\nheading_deg = 90\n[[walls]]\npoints = [[1.25, 0], [1.25, 3]]\n",
        "robot",
        1,
        &Problem::StartOverlaps { item: "walls[0]".into() },
    );
}

#[test]
fn files_that_are_missing_or_not_utf8_are_errors() {
    let dir = std::env::temp_dir().join(format!("smartrob-sim-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("latin1.toml");
    std::fs::write(&path, b"# caf\xe9\n[robot]\nx = 1\ny = 1\n").expect("write");
    let e = World::from_file(&path).expect_err("not UTF-8");
    assert!(matches!(e, WorldError::NotUtf8 { line: 1, column: 6, .. }), "{e:?}");
    assert!(e.to_string().contains("latin1.toml:1:6"), "{e}");
    let missing = dir.join("missing.toml");
    let e = World::from_file(&missing).expect_err("missing");
    assert!(matches!(e, WorldError::Io { .. }) && e.to_string().contains("missing.toml"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn error_location_points_at_the_value() {
    let text = "[robot]\nx = 1\ny =    nan\n[[circles]]\ncenter = [5, 5]\nradius = 1\n";
    let e = error(text);
    assert_eq!(e.location(), Some((3, 8)), "{e}");
    assert!(e.to_string().starts_with("bad.toml:3:8: robot.y: "), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Fuzz-style: arbitrary text never panics the reader.
    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
        let _ = World::from_toml_str(&text, "fuzz.toml");
    }

    /// Fuzz-style: a valid file with one byte changed never panics, and an accepted result
    /// still satisfies the validated invariants.
    #[test]
    fn mutated_valid_file_never_panics(pos in 0usize..VALID.len(), byte in 0u8..128) {
        let mut bytes = VALID.as_bytes().to_vec();
        bytes[pos] = byte;
        if let Ok(text) = String::from_utf8(bytes) {
            if let Ok(w) = World::from_toml_str(&text, "fuzz.toml") {
                for [a, b] in w.edges() {
                    prop_assert!((b - a).norm() > 0.0);
                    prop_assert!(a.x.is_finite() && a.y.is_finite());
                }
                prop_assert!(w.robot_start.is_finite());
            }
        }
    }
}

const ROOM: &str = "[robot]\nx = 1.0\ny = 1.0\n[[walls]]\npoints = [[0, 0], [8, 0], [8, 5], [0, 5]]\nclosed = true\n";

#[test]
fn surfaces_are_read_and_default_to_matte() {
    let text = format!(
        "{ROOM}surface = \"dark\"\n[[boxes]]\ncenter = [4, 2.5]\nsize = [1, 1]\nsurface = \"glass\"\n\
         [[polygons]]\npoints = [[6, 1], [7, 1], [6.5, 2]]\n"
    );
    let w = parse(&text).expect("valid");
    assert_eq!(w.walls[0].surface, Surface::Dark);
    assert_eq!(w.boxes[0].surface, Surface::Glass);
    assert_eq!(w.polygons[0].surface, Surface::Matte);
    let surfaces = w.edge_surfaces();
    assert_eq!(surfaces.len(), w.edges().len());
    assert_eq!(surfaces, [[Surface::Dark; 4].as_slice(), &[Surface::Glass; 4], &[Surface::Matte; 3]].concat());
    let visible = w.edges_visible_to_laser();
    assert_eq!(visible.iter().filter(|v| !**v).count(), 4, "the four glass box sides are invisible");
    assert!(w.summary().contains("4 glass edges"), "{}", w.summary());
}

#[test]
fn unknown_surfaces_are_rejected_with_their_line() {
    parse_error(&format!("{ROOM}surface = \"mirror\"\n"), 7, "unknown variant `mirror`");
    parse_error(&format!("{ROOM}[[boxes]]\ncenter = [4, 2]\nsize = [1, 1]\nsurface = 3\n"), 10, "wanted string");
    parse_error("[robot]\nx = 1\ny = 1\n[[circles]]\ncenter = [5, 5]\nradius = 1\nsurface = \"dark\"\n", 7, "surface");
}

#[test]
fn movers_are_read_with_their_defaults() {
    let text = format!(
        "{ROOM}[[movers]]\nwaypoints = [[2, 3], [6, 3]]\nspeed = 0.8\n\
         [[movers]]\nwaypoints = [[2, 4], [6, 4], [6, 2]]\nspeed = 1.0\nradius = 0.3\nmode = \"loop\"\ndelay = 2.5\n"
    );
    let w = parse(&text).expect("valid");
    assert_eq!(w.movers.len(), 2);
    let (a, b) = (&w.movers[0], &w.movers[1]);
    assert_eq!((a.radius, a.mode, a.delay), (DEFAULT_MOVER_RADIUS, MoverMode::BackAndForth, 0.0));
    assert_eq!((b.radius, b.mode, b.delay), (0.3, MoverMode::Loop, 2.5));
    // Back and forth: 4 m out at 0.8 m/s (5 s), then back.
    let at = |m: &Mover, t: f64| m.position_at(t);
    assert!((at(a, 0.0) - nalgebra::Point2::new(2.0, 3.0)).norm() < 1e-12);
    assert!((at(a, 2.5) - nalgebra::Point2::new(4.0, 3.0)).norm() < 1e-12);
    assert!((at(a, 7.5) - nalgebra::Point2::new(4.0, 3.0)).norm() < 1e-12, "on the way back");
    assert!((at(a, 10.0) - nalgebra::Point2::new(2.0, 3.0)).norm() < 1e-9, "one cycle: 8 m");
    // Loop with delay: stands 2.5 s, then 4 m + 2 m + closing √20 m.
    assert!((at(b, 2.0) - nalgebra::Point2::new(2.0, 4.0)).norm() < 1e-12);
    assert!((at(b, 2.5 + 5.0) - nalgebra::Point2::new(6.0, 3.0)).norm() < 1e-12);
    let cycle = 6.0 + 20f64.sqrt();
    assert!((b.cycle_length() - cycle).abs() < 1e-12);
    assert!((at(b, 2.5 + cycle) - nalgebra::Point2::new(2.0, 4.0)).norm() < 1e-9);
    assert!(w.summary().contains("movers: 2"));
    // Movers are not ground truth.
    assert_eq!(w.edges().len(), 4);
}

#[test]
fn bad_movers_are_rejected_with_their_item() {
    let m = |body: &str| format!("{ROOM}[[movers]]\n{body}");
    invalid(
        &m("waypoints = [[2, 3]]\nspeed = 1\n"),
        "movers[0].waypoints",
        8,
        &Problem::TooFewPoints { got: 1, need: 2 },
    );
    invalid(
        &m("waypoints = [[2, 3], [2, 3]]\nspeed = 1\n"),
        "movers[0].waypoints[1]",
        8,
        &Problem::ZeroLengthEdge { index: 1 },
    );
    invalid(
        &m("waypoints = [[2, 3], [4, 3], [2, 3]]\nspeed = 1\nmode = \"loop\"\n"),
        "movers[0].waypoints[2]",
        8,
        &Problem::ZeroLengthEdge { index: 2 },
    );
    invalid(&m("waypoints = [[2, 3], [nan, 3]]\nspeed = 1\n"), "movers[0].waypoints[1]", 8, &Problem::NotFinite);
    invalid(&m("waypoints = [[2, 3], [4, 3]]\nspeed = 0\n"), "movers[0].speed", 9, &Problem::NotPositive);
    invalid(&m("waypoints = [[2, 3], [4, 3]]\nspeed = inf\n"), "movers[0].speed", 9, &Problem::NotFinite);
    invalid(
        &m("waypoints = [[2, 3], [4, 3]]\nspeed = 1\nradius = -0.2\n"),
        "movers[0].radius",
        10,
        &Problem::NotPositive,
    );
    invalid(&m("waypoints = [[2, 3], [4, 3]]\nspeed = 1\nradius = 1e-5\n"), "movers[0].radius", 10, &Problem::TooSmall);
    invalid(&m("waypoints = [[2, 3], [4, 3]]\nspeed = 1\ndelay = -1\n"), "movers[0].delay", 10, &Problem::Negative);
    invalid(
        &m("waypoints = [[1.2, 1], [4, 3]]\nspeed = 1\n"),
        "robot",
        1,
        &Problem::StartOverlaps { item: "movers[0]".into() },
    );
    parse_error(&m("waypoints = [[2, 3], [4, 3]]\nspeed = 1\nmode = \"random\"\n"), 10, "unknown variant `random`");
    parse_error(&m("waypoints = [[2, 3], [4, 3]]\n"), 7, "speed");
    parse_error(&m("waypoints = [[2, 3], [4, 3]]\nspeed = 1\nheight = 1.8\n"), 10, "height");
}

#[test]
fn an_unreadable_file_names_its_cause_once() {
    let missing = std::env::temp_dir().join("smartrob-no-such-dir").join("missing.toml");
    let e = World::from_file(&missing).expect_err("missing");
    let mut chain = e.to_string();
    let mut source = std::error::Error::source(&e);
    while let Some(s) = source {
        chain += &format!(": {s}");
        source = s.source();
    }
    let cause = std::io::Error::from(std::io::ErrorKind::NotFound).to_string();
    let io_text = std::fs::read(&missing).expect_err("missing").to_string();
    assert_eq!(
        chain.matches(&io_text).count(),
        1,
        "cause printed {} times in {chain:?} ({cause})",
        chain.matches(&io_text).count()
    );
    assert!(!e.to_string().contains(&io_text), "the Display repeats its source: {e}");
}
