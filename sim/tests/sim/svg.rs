//! The teaching view: the SVG holds the walls, the obstacles, the footprint and one dot per
//! returned beam.

use super::bundled;
use smartrob_sim::{render_scan_svg, SimConfig, Simulator};
use smartrob_slam::Pose2;

#[test]
fn scan_svg_draws_world_robot_and_every_return() {
    let world = bundled("two_rooms");
    let mut sim = Simulator::new(&world, SimConfig::default(), 5);
    let pose = Pose2::new(3.0, 2.0, 0.4);
    let scans = sim.scan_from(pose);
    let svg = render_scan_svg(&world, pose, &scans);
    assert!(svg.starts_with("<svg ") && svg.trim_end().ends_with("</svg>"));
    let returns: usize = scans.scans.iter().map(|s| s.ranges.iter().flatten().count()).sum();
    assert!(returns > 150, "only {returns} returns");
    // One dot per return plus one circle per pillar.
    let dots = svg.matches(r#" r="2.5"/>"#).count();
    assert_eq!(dots, returns);
    assert_eq!(svg.matches("<circle").count(), returns + world.circles.len());
    // One beam line per return, plus the heading tick.
    assert_eq!(svg.matches("<line ").count(), returns + 1);
    // Walls (3 polylines/polygons), boxes (2) and the footprint.
    assert_eq!(svg.matches("<polyline ").count() + svg.matches("<polygon ").count(), 3 + 2 + 1);
    assert!(svg.contains("heading 22.9°"), "caption lacks the pose");
}
