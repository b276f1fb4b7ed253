//! The teaching view: one scan pair drawn over the true world as SVG, like figure 4b of the
//! SmartROB-2 paper. Entry point: [`render_scan_svg`].

use crate::config::RobotConfig;
use crate::world::World;
use nalgebra::Point2;
use smartrob_slam::{Pose2, ScanSet};
use std::fmt::Write;

/// Pixels per metre of the drawing.
const SCALE: f64 = 60.0;
/// Margin around the world, metres.
const MARGIN: f64 = 0.5;

/// Colours of the scanners' beams and hits, in scan order (front, rear, then repeating).
const SCAN_COLOURS: [&str; 4] = ["#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];

/// An SVG picture of `world` (walls black, solid obstacles grey), the default SmartROB-2
/// footprint at `pose_world` (blue, with a heading tick), and every scan of `scans` drawn from
/// that pose: a thin line per returning beam from its scanner to the hit point and a dot at the
/// hit (front red, rear green). The picture is in metres with y up; a caption states the pose
/// and the number of returns.
#[must_use]
pub fn render_scan_svg(world: &World, pose_world: Pose2, scans: &ScanSet) -> String {
    let (mut lo, mut hi) = world.bounding_box();
    let mut hits: Vec<Vec<(Point2<f64>, Point2<f64>)>> = Vec::new();
    for scan in &scans.scans {
        let sensor = pose_world.compose(scan.robot_from_sensor);
        let origin = Point2::new(sensor.x, sensor.y);
        let pts: Vec<_> = scan.points_in_robot().map(|p| (origin, pose_world.transform_point(p))).collect();
        for (_, p) in &pts {
            lo = [lo[0].min(p.x), lo[1].min(p.y)];
            hi = [hi[0].max(p.x), hi[1].max(p.y)];
        }
        hits.push(pts);
    }
    lo = [lo[0].min(pose_world.x) - MARGIN, lo[1].min(pose_world.y) - MARGIN];
    hi = [hi[0].max(pose_world.x) + MARGIN, hi[1].max(pose_world.y) + MARGIN];
    let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
    let caption_h = 0.5;
    // World (x, y) → picture (x, y): flip y so that it points up.
    let px = |p: Point2<f64>| ((p.x - lo[0]) * SCALE, (hi[1] - p.y) * SCALE);
    let poly = |pts: &[Point2<f64>]| {
        pts.iter()
            .map(|p| {
                let (x, y) = px(*p);
                format!("{x:.1},{y:.1}")
            })
            .collect::<Vec<_>>()
            .join(" ")
    };

    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" viewBox="0 0 {:.1} {:.1}">"#,
        w * SCALE,
        (h + caption_h) * SCALE,
        w * SCALE,
        (h + caption_h) * SCALE
    );
    let _ = writeln!(
        s,
        r#"<title>{} scan from x {:.2} m, y {:.2} m, heading {:.1}°</title>"#,
        escape(&world.name),
        pose_world.x,
        pose_world.y,
        pose_world.phi.to_degrees()
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);

    let _ = writeln!(s, r##"<g fill="#bbbbbb" stroke="#555555" stroke-width="1">"##);
    for b in &world.boxes {
        let _ = writeln!(s, r#"<polygon points="{}"/>"#, poly(&b.corners()));
    }
    for p in &world.polygons {
        let _ = writeln!(s, r#"<polygon points="{}"/>"#, poly(&p.points));
    }
    for c in &world.circles {
        let (x, y) = px(c.center);
        let _ = writeln!(s, r#"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}"/>"#, c.radius * SCALE);
    }
    let _ = writeln!(s, "</g>");

    let _ = writeln!(s, r#"<g fill="none" stroke="black" stroke-width="3" stroke-linejoin="round">"#);
    for wall in &world.walls {
        let tag = if wall.closed { "polygon" } else { "polyline" };
        let _ = writeln!(s, r#"<{tag} points="{}"/>"#, poly(&wall.points));
    }
    let _ = writeln!(s, "</g>");

    for (k, pts) in hits.iter().enumerate() {
        let colour = SCAN_COLOURS[k % SCAN_COLOURS.len()];
        let _ = writeln!(s, r#"<g stroke="{colour}" stroke-width="0.6" stroke-opacity="0.5">"#);
        for (o, p) in pts {
            let (x1, y1) = px(*o);
            let (x2, y2) = px(*p);
            let _ = writeln!(s, r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}"/>"#);
        }
        let _ = writeln!(s, "</g>");
        let _ = writeln!(s, r#"<g fill="{colour}">"#);
        for (_, p) in pts {
            let (x, y) = px(*p);
            let _ = writeln!(s, r#"<circle cx="{x:.1}" cy="{y:.1}" r="2.5"/>"#);
        }
        let _ = writeln!(s, "</g>");
    }

    let body = RobotConfig::default().footprint(pose_world);
    let _ = writeln!(
        s,
        r##"<polygon points="{}" fill="#1f77b4" fill-opacity="0.4" stroke="#1f77b4" stroke-width="2"/>"##,
        poly(&body)
    );
    let tip = pose_world.transform_point(Point2::new(0.3, 0.0));
    let (x1, y1) = px(Point2::new(pose_world.x, pose_world.y));
    let (x2, y2) = px(tip);
    let _ = writeln!(
        s,
        r##"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="#1f77b4" stroke-width="3"/>"##
    );

    let returns: usize = hits.iter().map(Vec::len).sum();
    let beams: usize = scans.scans.iter().map(|s| s.ranges.len()).sum();
    let _ = writeln!(
        s,
        r#"<text x="8" y="{:.1}" font-family="sans-serif" font-size="14">{}: pose x {:.2} m, y {:.2} m, heading {:.1}°; {} of {} beams returned (front red, rear green)</text>"#,
        (h + caption_h) * SCALE - 10.0,
        escape(&world.name),
        pose_world.x,
        pose_world.y,
        pose_world.phi.to_degrees(),
        returns,
        beams
    );
    let _ = writeln!(s, "</svg>");
    s
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
