//! Importing ROS map_server maps (issue 9, "Real building maps"): synthetic maps with known
//! answers, clear errors for broken input, and every real building map in
//! `../shared/data/maps/` (skipped with a message where absent).

use smartrob_sim::import::{import_map, read_map_yaml, ImportError, ImportOptions};
use smartrob_sim::{RobotConfig, World};
use std::path::{Path, PathBuf};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("smartrob-import-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes `map.pgm` (binary P5, top row first, 0 = occupied, 254 = free, 205 = unknown) and
/// `map.yaml` into `dir`; returns the YAML path.
fn write_map(dir: &Path, width: usize, height: usize, pixel: impl Fn(usize, usize) -> u8, yaml_extra: &str) -> PathBuf {
    let mut pgm = format!("P5\n{width} {height}\n255\n").into_bytes();
    for row in 0..height {
        for col in 0..width {
            pgm.push(pixel(col, row));
        }
    }
    std::fs::write(dir.join("map.pgm"), pgm).unwrap();
    let yaml = dir.join("map.yaml");
    std::fs::write(
        &yaml,
        format!(
            "image: map.pgm\nresolution: 0.05\norigin: [-1.0, 2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n{yaml_extra}"
        ),
    )
    .unwrap();
    yaml
}

/// A 200 × 120 px map (10 m × 6 m at 0.05 m): occupied border 4 px thick around free space,
/// unknown outside it from column 180 on.
fn rectangle_room(col: usize, row: usize) -> u8 {
    if col >= 180 {
        205
    } else if !(10..170).contains(&col) || !(10..110).contains(&row) {
        0
    } else {
        254
    }
}

#[test]
fn a_rectangle_room_gives_four_edges_at_known_places() {
    let dir = temp_dir("rect");
    let yaml = write_map(&dir, 200, 120, rectangle_room, "");
    let imported = import_map(&yaml, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let w = &imported.world;
    assert_eq!(w.walls.len(), 1, "one outer contour:\n{}", imported.toml);
    assert!(w.polygons.is_empty(), "no holes:\n{}", imported.toml);
    let edges = w.edges();
    assert_eq!(edges.len(), 4, "{edges:?}");
    // Free pixels are columns 10..170, rows 10..110 (top row 0). With origin (−1, 2) and
    // 0.05 m pixels the free rectangle is x ∈ [−0.5, 7.5], y ∈ [2.5, 7.5].
    let (lo, hi) = w.bounding_box();
    let cell = 0.05;
    for (got, want, what) in
        [(lo[0], -0.5, "x min"), (hi[0], 7.5, "x max"), (lo[1], 2.5, "y min"), (hi[1], 7.5, "y max")]
    {
        assert!((got - want).abs() <= cell, "{what}: {got:.3} m, expected {want} m within one cell");
    }
    for [a, b] in edges {
        assert!((a.x - b.x).abs() < 1e-9 || (a.y - b.y).abs() < 1e-9, "edge {a} – {b} not axis-aligned");
    }
    // The start has room to turn.
    assert!(w.clearance(w.robot_start, &RobotConfig::default()) > 0.3);
    assert_eq!(imported.stats.contours, 1);
    assert_eq!(imported.stats.edges, 4);
}

#[test]
fn a_pillar_becomes_a_polygon_and_specks_vanish() {
    let dir = temp_dir("pillar");
    // Room as above with a 10 × 10 px pillar (100 px), two 1-px specks and a 4 × 4 px piece of
    // clutter (16 px, under the default 30).
    let yaml = write_map(
        &dir,
        200,
        120,
        |c, r| {
            if (100..110).contains(&c) && (50..60).contains(&r)
                || (c, r) == (40, 40)
                || (c, r) == (41, 80)
                || (130..134).contains(&c) && (30..34).contains(&r)
            {
                0
            } else {
                rectangle_room(c, r)
            }
        },
        "",
    );
    let imported = import_map(&yaml, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let w = &imported.world;
    assert_eq!(w.polygons.len(), 1, "{}", imported.toml);
    assert_eq!(imported.stats.specks, 3);
    let p = &w.polygons[0];
    assert_eq!(p.points.len(), 4, "{:?}", p.points);
    let xs: Vec<f64> = p.points.iter().map(|q| q.x).collect();
    let ys: Vec<f64> = p.points.iter().map(|q| q.y).collect();
    let (x0, x1) =
        (xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    let (y0, y1) =
        (ys.iter().copied().fold(f64::INFINITY, f64::min), ys.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    // Columns 100..110 → x ∈ [4.0, 4.5]; rows 50..60 of 120 → y ∈ 2 + [60, 70]·0.05 = [5.0, 5.5].
    for (got, want) in [(x0, 4.0), (x1, 4.5), (y0, 5.0), (y1, 5.5)] {
        assert!((got - want).abs() <= 0.05 + 1e-9, "pillar side at {got:.3}, expected {want}");
    }
}

#[test]
fn a_diagonal_wall_simplifies_to_few_edges_within_one_cell() {
    let dir = temp_dir("diag");
    // Free below the line row = 20 + col/2 (a slanted wall), occupied above, inside a frame.
    let yaml = write_map(
        &dir,
        200,
        140,
        |c, r| {
            if !(5..195).contains(&c) || r >= 135 || (r as f64) < 20.0 + c as f64 / 2.0 {
                0
            } else {
                254
            }
        },
        "",
    );
    let imported = import_map(&yaml, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let edges = imported.world.edges();
    assert!(edges.len() <= 8, "{} edges for a triangle-ish room: {edges:?}", edges.len());
    // Every vertex of the slanted side lies within one cell of the true line.
    // Pixel row r (top 0) spans y = 2 + (140 − r − 1)·0.05 …; the line row = 20 + col/2 is
    // y = 2 + (140 − 20 − x_px/2)·0.05 with x_px = (x + 1)/0.05.
    for [a, _] in &edges {
        let x_px = (a.x + 1.0) / 0.05;
        let line_y = 2.0 + (140.0 - 20.0 - x_px / 2.0) * 0.05;
        if (a.y - line_y).abs() < 0.3 && x_px > 10.0 && x_px < 190.0 {
            assert!((a.y - line_y).abs() <= 0.05 + 0.025, "vertex {a} is {:.3} m off the wall", (a.y - line_y).abs());
        }
    }
}

#[test]
fn given_start_is_used_and_a_bad_one_is_an_error() {
    let dir = temp_dir("start");
    let yaml = write_map(&dir, 200, 120, rectangle_room, "");
    let start = smartrob_slam::Pose2::new(1.0, 4.0, 90f64.to_radians());
    let imported = import_map(&yaml, &ImportOptions { start: Some(start), ..ImportOptions::default() }).unwrap();
    assert!(
        (imported.world.robot_start.x - 1.0).abs() < 1e-9 && (imported.world.robot_start.phi - start.phi).abs() < 1e-6
    );
    for (x, y) in [(-0.8, 4.0), (8.5, 4.0), (100.0, 100.0)] {
        let s = smartrob_slam::Pose2::new(x, y, 0.0);
        let e = import_map(&yaml, &ImportOptions { start: Some(s), ..ImportOptions::default() }).unwrap_err();
        assert!(matches!(e, ImportError::StartNotFree { .. }), "({x}, {y}): {e}");
        assert!(e.to_string().contains("map.yaml"), "{e}");
    }
    // Free but touching a wall: the validator says so.
    let s = smartrob_slam::Pose2::new(-0.45, 4.0, 0.0);
    let e = import_map(&yaml, &ImportOptions { start: Some(s), ..ImportOptions::default() }).unwrap_err();
    assert!(matches!(e, ImportError::Invalid(_)), "{e}");
}

#[test]
fn broken_maps_give_clear_errors() {
    let dir = temp_dir("broken");
    let yaml = write_map(&dir, 20, 20, rectangle_room, "");
    let cases: [(&str, &str); 8] = [
        ("image: nothere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n", "nothere.pgm"),
        ("image: map.pgm\nresolution: [1\n", "map.yaml"),
        ("image: map.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\ncolour: red\n", "colour"),
        ("image: map.pgm\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n", "resolution"),
        ("image: map.pgm\nresolution: -1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n", "resolution"),
        ("image: map.pgm\nresolution: 0.05\norigin: [0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n", "origin"),
        ("image: map.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.1\nfree_thresh: 0.196\n", "free_thresh"),
        ("image: map.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 2\noccupied_thresh: 0.65\nfree_thresh: 0.196\n", "negate"),
    ];
    for (text, needle) in cases {
        std::fs::write(&yaml, text).unwrap();
        let e = import_map(&yaml, &ImportOptions::default()).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("map.yaml") && msg.contains(needle), "{text:?}: {msg}");
    }
    // A corrupt image.
    std::fs::write(
        &yaml,
        "image: map.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
    )
    .unwrap();
    std::fs::write(dir.join("map.pgm"), b"P5\n20 20\n255\n\x00\x00").unwrap();
    let e = import_map(&yaml, &ImportOptions::default()).unwrap_err();
    assert!(matches!(e, ImportError::Image { .. }) && e.to_string().contains("truncated"), "{e}");
    // All occupied.
    std::fs::write(dir.join("map.pgm"), [b"P5\n4 4\n255\n".as_slice(), &[0u8; 16]].concat()).unwrap();
    let e = import_map(&yaml, &ImportOptions::default()).unwrap_err();
    assert!(matches!(e, ImportError::NoFreeSpace { .. }), "{e}");
    assert!(matches!(read_map_yaml(&dir.join("none.yaml")), Err(ImportError::Io { .. })));
}

#[test]
fn negate_and_the_origin_yaw_are_honoured() {
    let dir = temp_dir("negate");
    // Negated: 255 is occupied, 0 free.
    let yaml = write_map(
        &dir,
        200,
        120,
        |c, r| match rectangle_room(c, r) {
            0 => 255,
            254 => 0,
            _ => 128,
        },
        "",
    );
    let text = std::fs::read_to_string(&yaml)
        .unwrap()
        .replace("negate: 0", "negate: 1")
        .replace("[-1.0, 2.0, 0.0]", "[0.0, 0.0, 1.5707963267948966]");
    std::fs::write(&yaml, text).unwrap();
    let imported = import_map(&yaml, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    // Rotated by 90°: the 8 m × 5 m room now spans 5 m along x and 8 m along y.
    let (lo, hi) = imported.world.bounding_box();
    assert!(((hi[0] - lo[0]) - 5.0).abs() <= 0.1 && ((hi[1] - lo[1]) - 8.0).abs() <= 0.1, "{lo:?} {hi:?}");
}

/// Every map of `../shared/data/maps/`: imports, the text validates again, and the counts are
/// printed (run with `--nocapture` to see them).
#[test]
fn every_shared_building_map_imports_and_validates() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/maps");
    let Ok(dirs) = std::fs::read_dir(&root) else {
        eprintln!("skipped: {} is absent", root.display());
        return;
    };
    let mut yamls: Vec<PathBuf> = dirs
        .filter_map(|d| d.ok())
        .filter(|d| d.path().is_dir())
        .flat_map(|d| std::fs::read_dir(d.path()).into_iter().flatten().filter_map(|e| e.ok().map(|e| e.path())))
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    yamls.sort();
    assert!(!yamls.is_empty(), "no map YAML under {}", root.display());
    for yaml in yamls {
        let imported =
            import_map(&yaml, &ImportOptions::default()).unwrap_or_else(|e| panic!("{}: {e}", yaml.display()));
        let again = World::from_toml_str(&imported.toml, "again.toml").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(again, imported.world);
        let s = imported.stats;
        eprintln!(
            "{}: {} × {} px, kept {} px, {} contours, {} edges ({} walls, {} polygons), {} specks dropped, {} refined",
            yaml.file_name().unwrap().to_string_lossy(),
            s.width,
            s.height,
            s.region_cells,
            s.contours,
            s.edges,
            again.walls.len(),
            again.polygons.len(),
            s.specks,
            s.refined
        );
    }
}

#[test]
fn opening_removes_a_narrow_spike_and_keeps_the_room_corners() {
    let dir = temp_dir("open");
    // The rectangle room with a 2 px wide, 30 px long free spike into the wall on the left.
    let yaml = write_map(
        &dir,
        200,
        120,
        |c, r| if (60..62).contains(&r) && (2..10).contains(&c) { 254 } else { rectangle_room(c, r) },
        "",
    );
    let plain =
        import_map(&yaml, &ImportOptions { open_cells: 0, tolerance_cells: 1.0, ..ImportOptions::default() }).unwrap();
    assert!(plain.world.edges().len() > 4, "the spike shows without opening");
    // The default opens by 2 px.
    let opened = import_map(&yaml, &ImportOptions::default()).unwrap();
    let edges = opened.world.edges();
    assert_eq!(edges.len(), 4, "{edges:?}");
    let (lo, hi) = opened.world.bounding_box();
    assert!(
        (lo[0] + 0.5).abs() <= 0.05
            && (hi[0] - 7.5).abs() <= 0.05
            && (lo[1] - 2.5).abs() <= 0.05
            && (hi[1] - 7.5).abs() <= 0.05,
        "{lo:?} {hi:?}"
    );
}

/// The bundled `worlds/intel_lab.toml` is what `smartrob import-map` makes of the shared Intel
/// Research Lab map with the options its header names, byte for byte.
#[test]
fn bundled_intel_lab_is_a_fresh_import_of_the_shared_map() {
    let bundled_path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds/intel_lab.toml");
    let bundled = std::fs::read_to_string(&bundled_path).unwrap();
    let world = World::from_toml_str(&bundled, "intel_lab.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(world.name, "intel_lab");
    assert!(bundled.starts_with("# Imported by `smartrob import-map` from intel.yaml"), "header missing");
    let yaml = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/maps/intel_lab/intel.yaml");
    if !yaml.exists() {
        eprintln!("skipped the re-import: {} is absent", yaml.display());
        return;
    }
    let options = ImportOptions {
        tolerance_cells: 2.0,
        min_obstacle_cells: 30,
        open_cells: 2,
        name: Some("intel_lab".into()),
        ..ImportOptions::default()
    };
    let fresh = import_map(&yaml, &options).unwrap_or_else(|e| panic!("{e}"));
    assert!(fresh.toml == bundled, "worlds/intel_lab.toml differs from a fresh import; regenerate it with\n  smartrob import-map ../shared/data/maps/intel_lab/intel.yaml --open-cells 2 --min-obstacle-cells 30 --tolerance-cells 2 --name intel_lab --out worlds/intel_lab.toml");
}
