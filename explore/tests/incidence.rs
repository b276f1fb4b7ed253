//! The extractor's covariance where the range noise grows towards grazing incidence: the
//! simulated LMS200 with only its `incidence` effect on, 300 scans from one pose of a corridor's
//! walls, which the scanners see from head-on to within a few degrees of grazing. The (α, r)
//! error of each wall's segment against the true wall, normalised by its reported covariance
//! (NEES, χ² with 2 degrees of freedom: mean 2), is consistent when the extractor knows the
//! beam's spot ([`ExtractionConfig::incidence_spot`], here the simulator's documented LMS200
//! footprint) and overconfident without.

use nalgebra::{Matrix2, Vector2};
use smartrob_explore::pipeline::run::incidence_spot;
use smartrob_sim::{Effect, Realism, SimConfig, Simulator, Switch, World};
use smartrob_slam::extraction::{ExtractionConfig, Extractor};
use smartrob_slam::{wrap_angle, Line, Pose2};
use std::f64::consts::PI;

const CORRIDOR: &str = r#"
[robot]
x = 1.0
y = 0.9
heading_deg = 0.0

[[walls]]
points = [[0.0, 0.0], [16.0, 0.0], [16.0, 1.8], [0.0, 1.8]]
closed = true
"#;

/// Mean NEES of the segments on the two long walls (robot frame), and their count.
fn mean_nees(extraction: ExtractionConfig, sim: &mut Simulator, pose: Pose2) -> (f64, usize) {
    let mut extractor = Extractor::new(extraction);
    // The walls y = 0 and y = 1.8 (world) as robot-frame lines through two of their points.
    let to_robot = |x: f64, y: f64| pose.inverse_transform_point(nalgebra::Point2::new(x, y));
    let walls = [0.0, 1.8].map(|y| Line::through(to_robot(0.0, y), to_robot(16.0, y)).expect("two distinct points"));
    let (mut sum, mut count) = (0.0, 0);
    for _ in 0..300 {
        let scans = sim.scan_from(pose);
        let ex = extractor.extract(&scans);
        for segment in &ex.segments {
            // The error against the wall it lies on (same direction, within 0.1 m), in the
            // flipped form where the normals point opposite ways.
            let mut errors = walls.iter().flat_map(|w| {
                let flipped = Vector2::new(wrap_angle(segment.line.alpha - w.alpha - PI), segment.line.r + w.r);
                [segment.line.difference(*w), flipped]
            });
            let Some(e) = errors.find(|e| e.x.abs() < 0.05 && e.y.abs() < 0.1) else {
                continue;
            };
            let c: Matrix2<f64> = segment.covariance;
            let Some(inverse) = c.try_inverse() else { continue };
            sum += (e.transpose() * inverse * e)[(0, 0)];
            count += 1;
        }
    }
    (sum / count.max(1) as f64, count)
}

#[test]
fn segment_covariance_is_consistent_where_noise_grows_towards_grazing_incidence() {
    let world = World::from_toml_str(CORRIDOR, "corridor").expect("valid world");
    let sim_config = SimConfig::preset(Realism::Ideal).with_effect(Effect::Incidence, Switch::On);
    let spot = incidence_spot(&sim_config.laser);
    let pose = Pose2::new(1.0, 0.9, 0.0);

    let mut sim = Simulator::new(&world, sim_config, 7);
    let with = ExtractionConfig { incidence_spot: Some(spot), ..ExtractionConfig::default() };
    let (nees, n) = mean_nees(with, &mut sim, pose);
    eprintln!("with the spot: mean NEES {nees:.3} over {n} segments");
    assert!(n >= 500, "only {n} wall segments");
    assert!((1.6..2.6).contains(&nees), "with the spot: mean NEES {nees:.2} over {n} segments (2 if consistent)");

    let mut sim = Simulator::new(&world, sim_config, 7);
    let (nees, n) = mean_nees(ExtractionConfig::default(), &mut sim, pose);
    eprintln!("without: mean NEES {nees:.3} over {n} segments");
    assert!(nees > 4.0, "without the spot the walls seen towards grazing should be overconfident: {nees:.2} over {n}");
}
