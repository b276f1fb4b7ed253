//! The realism effects of issue 10, each alone against its documented model: mixed pixels at a
//! box edge, incidence, dark and glass surfaces, range bias, dropouts, the sweep of a turning
//! robot, latency, slip, and movers; switching one effect on leaves the others' noise unchanged.

#![allow(clippy::needless_range_loop)] // beams are compared by index across several arrays

use super::rectangle_room;
use smartrob_sim::{
    Effect, MixedPixels, RayCaster, Realism, SimConfig, Simulator, Surface, Switch, WheelCommand, World,
};
use smartrob_slam::{LaserScan, Pose2};

/// The ideal model with `effect` on alone, and with no random radial error (σ = 0) so that
/// readings can be compared with exact ranges.
fn only(effect: Effect) -> SimConfig {
    let mut c = SimConfig::preset(Realism::Ideal).with_effect(effect, Switch::On);
    c.laser.sigma_range = 0.0;
    c
}

fn world(text: &str) -> World {
    World::from_toml_str(text, "test.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// A box whose edge a beam can graze, with a far wall behind it: the room [-1, 7] × [-3, 4], the
/// box [2.5, 3.5] × [0.5, 1.5], the robot at the origin facing +x. Seen from the front scanner
/// the box's lower face y = 0.5 ends at the corner (3.5, 0.5), where the far wall x = 7 appears.
const BOX_BEFORE_WALL: &str = "[robot]\nx = 0.0\ny = 0.0\n\
    [[walls]]\npoints = [[-1, -3], [7, -3], [7, 4], [-1, 4]]\nclosed = true\n\
    [[boxes]]\ncenter = [3.0, 1.0]\nsize = [1.0, 1.0]\n";

#[test]
fn a_beam_grazing_a_box_edge_reads_near_far_or_between_at_the_documented_rate() {
    let w = world(BOX_BEFORE_WALL);
    let config = only(Effect::MixedPixels);
    let mp: MixedPixels = config.laser.mixed_pixels.expect("on");
    let footprint = config.laser.footprint;
    let mut sim = Simulator::new(&w, config, 5);
    let x_off = config.laser.x_offset;
    let corner = nalgebra::Point2::new(3.5, 0.5);
    let (mut near_n, mut far_n, mut between_n, mut straddling) = (0, 0, 0, 0);
    // 600 headings spread over one beam spacing move the corner uniformly across the beams.
    for k in 0..600 {
        let heading = (2.0 * k as f64 / 600.0).to_radians();
        let pose = Pose2::new(0.0, 0.0, heading);
        let scan = sim.scan_from(pose).scans.remove(0);
        let sensor = pose.compose(scan.robot_from_sensor);
        let exact = sim.exact_ranges(sensor, RayCaster::Segments);
        let to_corner = corner - nalgebra::Point2::new(sensor.x, sensor.y);
        let corner_bearing = to_corner.y.atan2(to_corner.x) - sensor.phi;
        for i in 0..scan.ranges.len() {
            let offset = corner_bearing - scan.bearing(i);
            let theta = sensor.phi + scan.bearing(i);
            let (c, s) = (theta.cos(), theta.sin());
            // Near: the box's lower face y = 0.5, grazed; far: the wall x = 7 (for these beams).
            let near = (0.5 - sensor.y) / s;
            let far = (7.0 - sensor.x) / c;
            let h = footprint.half_angle(near);
            let reading = scan.ranges[i].expect("everything within 8 m");
            if offset.abs() > 1.5f64.to_radians() {
                continue; // other edges (the box's other corners)
            }
            if (offset.abs() - h).abs() < 0.05 * h {
                continue; // on the footprint's rim: the spot's exact size decides
            }
            if offset.abs() >= h {
                let e = exact[i].expect("in range");
                assert!((reading - e).abs() < 1e-9, "heading {k}, beam {i} away from the edge: {reading} vs {e} m");
                continue;
            }
            assert!((sensor.x + near * c - 3.5).abs() < 0.2, "beam {i} misses the corner");
            straddling += 1;
            // Fraction of the footprint on the box (bearings above the corner's).
            let f_near = (h - offset) / (2.0 * h);
            // The lower face is grazed, so its range changes by centimetres across the spot.
            if (reading - near).abs() < 0.15 {
                near_n += 1;
                assert!(
                    f_near >= 1.0 - mp.pure_fraction - 0.02,
                    "near reading with only {f_near:.2} of the spot on the box"
                );
            } else if (reading - far).abs() < 0.15 {
                far_n += 1;
                assert!(f_near <= mp.pure_fraction + 0.02, "far reading with {f_near:.2} of the spot on the box");
            } else {
                assert!(reading > near && reading < far, "reading {reading:.3} m outside [{near:.3}, {far:.3}] m");
                let expected = f_near * near + (1.0 - f_near) * far;
                assert!((reading - expected).abs() < 0.15, "mixed {reading:.3} m, energy-weighted {expected:.3} m");
                between_n += 1;
            }
        }
        let _ = x_off;
    }
    let rate = between_n as f64 / straddling as f64;
    let expected = 1.0 - 2.0 * mp.pure_fraction;
    println!(
        "{straddling} straddling readings: {near_n} near, {far_n} far, {between_n} between ({rate:.3}, model {expected:.3})"
    );
    assert!(straddling > 30, "only {straddling} beams straddled the edge");
    assert!((rate - expected).abs() < 0.1, "in-between rate {rate:.3}, documented {expected:.3}");
    assert!(near_n > 0 && far_n > 0);
}

#[test]
fn without_mixed_pixels_the_edge_is_sharp() {
    let w = world(BOX_BEFORE_WALL);
    let mut config = SimConfig::preset(Realism::Ideal);
    config.laser.sigma_range = 0.0;
    let mut sim = Simulator::new(&w, config, 5);
    for k in 0..100 {
        let pose = Pose2::new(0.0, 0.0, (0.02 * k as f64).to_radians());
        let scan = sim.scan_from(pose).scans.remove(0);
        let exact = sim.exact_ranges(pose.compose(scan.robot_from_sensor), RayCaster::Segments);
        for (r, e) in scan.ranges.iter().zip(&exact) {
            assert_eq!(r, e);
        }
    }
}

/// A 12 m × 3 m hall made of separate walls, the end wall x = 12 of `surface`.
fn hall_with_end(surface: &str, robot_x: f64) -> World {
    world(&format!(
        "[robot]\nx = {robot_x}\ny = 1.5\n\
         [[walls]]\npoints = [[12, 0], [0, 0], [0, 3], [12, 3]]\n\
         [[walls]]\npoints = [[12, 0], [12, 3]]\nsurface = \"{surface}\"\n"
    ))
}

#[test]
fn a_dark_wall_beyond_its_range_gives_no_return() {
    let config = only(Effect::Surfaces);
    let dark_max = config.laser.surfaces.expect("on").dark_range_max;
    for robot_x in [4.0, 6.0, 9.0] {
        let mut sim = Simulator::new(&hall_with_end("dark", robot_x), config, 1);
        let front = sim.initial_frame().scans.scans.remove(0);
        let sensor_x = robot_x + config.laser.x_offset;
        let end = 12.0 - sensor_x;
        let centre = front.ranges[45];
        if end > dark_max {
            assert_eq!(centre, None, "dark wall {end:.2} m away (beyond {dark_max} m) returned");
        } else {
            let r = centre.expect("dark wall within its range");
            assert!((r - end).abs() < 1e-9, "{r} vs {end} m");
        }
        // The matte side walls return at every distance.
        assert!(front.ranges[0].is_some() && front.ranges[90].is_some());
        // Matte, the same end wall returns from everywhere within 8 m.
        let mut matte = Simulator::new(&hall_with_end("matte", robot_x), config, 1);
        let r = matte.initial_frame().scans.scans[0].ranges[45];
        assert_eq!(r.is_some(), end <= 8.0, "matte end wall at {end:.2} m");
    }
}

#[test]
fn glass_lets_the_beam_through_and_the_robot_still_collides() {
    let text = "[robot]\nx = 1.0\ny = 1.5\n\
        [[walls]]\npoints = [[0, 0], [6, 0], [6, 3], [0, 3]]\nclosed = true\n\
        [[boxes]]\ncenter = [3.0, 1.5]\nsize = [0.1, 1.0]\nsurface = \"glass\"\n";
    let w = world(text);
    assert_eq!(w.boxes[0].surface, Surface::Glass);
    let sensor_x = 1.0 + SimConfig::default().laser.x_offset;
    // Surfaces on: the centre beam passes the glass and hits the wall x = 6.
    let mut sim = Simulator::new(&w, only(Effect::Surfaces), 1);
    let r = sim.initial_frame().scans.scans[0].ranges[45].expect("wall behind the glass");
    assert!((r - (6.0 - sensor_x)).abs() < 1e-9, "read {r} m");
    // Surfaces off: glass is an ordinary box.
    let mut off = SimConfig::preset(Realism::Ideal);
    off.laser.sigma_range = 0.0;
    let r = Simulator::new(&w, off, 1).initial_frame().scans.scans[0].ranges[45].expect("box");
    assert!((r - (2.95 - sensor_x)).abs() < 1e-9, "read {r} m");
    // The robot drives into the glass and stops there.
    let mut sim = Simulator::new(&w, only(Effect::Surfaces), 1);
    sim.set_command(WheelCommand { left: 0.4, right: 0.4 });
    let mut bumped = false;
    for _ in 0..80 {
        bumped |= sim.step().bumper;
    }
    let front = sim.true_pose().x + sim.config().robot.length / 2.0;
    assert!(bumped, "never touched the glass");
    assert!((front - 2.95).abs() < 0.01, "body front at {front:.3} m, glass at 2.95 m");
    // Recall leaves the glass out.
    let visible = w.edges_visible_to_laser();
    assert_eq!(visible.iter().filter(|v| !**v).count(), 4);
}

/// Readings minus exact ranges, per scanner, from `sim` at `pose` (beams with a return).
fn errors(sim: &mut Simulator, pose: Pose2) -> [Vec<f64>; 2] {
    let scans = sim.scan_from(pose);
    let mut out = [Vec::new(), Vec::new()];
    for (k, scan) in scans.scans.iter().enumerate() {
        let exact = sim.exact_ranges(pose.compose(scan.robot_from_sensor), RayCaster::Segments);
        for (r, e) in scan.ranges.iter().zip(&exact) {
            if let (Some(r), Some(e)) = (r, e) {
                out[k].push(r - e);
            }
        }
    }
    out
}

#[test]
fn bias_shifts_every_range_of_one_scanner() {
    let w = rectangle_room(7.0, 5.0, 3.5, 2.5, 10.0);
    let config = only(Effect::RangeBias);
    let max = config.laser.range_bias.expect("on").max;
    let mut all = Vec::new();
    for seed in 0..200 {
        let mut sim = Simulator::new(&w, config, seed);
        let bias = sim.range_bias();
        let errs = errors(&mut sim, w.robot_start);
        for k in 0..2 {
            assert_eq!(errs[k].len(), 91);
            for e in &errs[k] {
                assert!((e - bias[k]).abs() < 1e-9, "seed {seed} scanner {k}: error {e} m, bias {} m", bias[k]);
            }
        }
        assert!(bias.iter().all(|b| b.abs() <= max));
        assert_ne!(bias[0], bias[1], "each scanner draws its own bias");
        // Drawn once per run: the next scans have the same bias.
        assert_eq!(sim.step().scans.scans.len(), 2);
        assert_eq!(sim.range_bias(), bias);
        all.extend(bias);
    }
    let mean = all.iter().sum::<f64>() / all.len() as f64;
    let top = all.iter().fold(0.0f64, |m, b| m.max(b.abs()));
    assert!(mean.abs() < 0.1 * max, "mean bias {mean:.5} m");
    assert!(top > 0.9 * max, "largest bias {top:.5} m of ±{max} m");
}

#[test]
fn dropouts_come_at_the_documented_rate() {
    let w = rectangle_room(7.0, 5.0, 3.5, 2.5, 0.0);
    let config = only(Effect::Dropouts);
    let rate = config.laser.dropouts.expect("on").rate;
    let mut sim = Simulator::new(&w, config, 99);
    let (mut beams, mut dropped) = (0usize, 0usize);
    for _ in 0..1000 {
        for scan in sim.scan_from(w.robot_start).scans {
            beams += scan.ranges.len();
            dropped += scan.ranges.iter().filter(|r| r.is_none()).count();
        }
    }
    let expected = rate * beams as f64;
    let sd = (expected * (1.0 - rate)).sqrt();
    println!("{dropped} of {beams} beams dropped, expected {expected:.0} ± {sd:.0}");
    assert!((dropped as f64 - expected).abs() < 4.0 * sd, "{dropped} dropouts, expected {expected:.0} ± {sd:.0}");
}

#[test]
fn dropouts_leave_the_radial_noise_unchanged() {
    // Effects draw from their own streams: with dropouts on, every beam that still returns reads
    // exactly what the ideal model reads.
    let w = rectangle_room(7.0, 5.0, 3.5, 2.5, 0.0);
    let ideal = SimConfig::preset(Realism::Ideal);
    let mut a = Simulator::new(&w, ideal, 4);
    let mut b = Simulator::new(&w, ideal.with_effect(Effect::Dropouts, Switch::On), 4);
    let mut compared = 0;
    for _ in 0..50 {
        for (sa, sb) in a.scan_from(w.robot_start).scans.iter().zip(b.scan_from(w.robot_start).scans.iter()) {
            for (ra, rb) in sa.ranges.iter().zip(&sb.ranges) {
                if let Some(rb) = rb {
                    assert_eq!(Some(*rb), *ra);
                    compared += 1;
                }
            }
        }
    }
    assert!(compared > 9000);
}

#[test]
fn noise_grows_towards_grazing_incidence_and_ends_beyond_the_angle() {
    // A 1.6 m wide corridor along x, 20 m long: the side walls are hit at every incidence.
    let w = rectangle_room(20.0, 1.6, 2.0, 0.8, 0.0);
    let mut config = SimConfig::preset(Realism::Ideal).with_effect(Effect::Incidence, Switch::On);
    config.laser.noise_bound = f64::INFINITY; // plain Gaussian: compare σ directly
    let max_angle = config.laser.incidence.expect("on").max_angle;
    let sigma = config.laser.sigma_range;
    let footprint = config.laser.footprint;
    let mut sim = Simulator::new(&w, config, 8);
    let pose = w.robot_start;
    let front_pose = pose.compose(config.laser.robot_from_front());
    let exact = sim.exact_ranges(front_pose, RayCaster::Segments);
    let scans: Vec<LaserScan> = (0..400).map(|_| sim.scan_from(pose).scans.remove(0)).collect();
    let mut checked = 0;
    for i in 0..91 {
        let Some(e) = exact[i] else { continue };
        let bearing = scans[0].bearing(i);
        // The side walls are parallel to the beam axis at 0: angle from their normal = 90° − |bearing|.
        let incidence = std::f64::consts::FRAC_PI_2 - bearing.abs();
        let readings: Vec<f64> = scans.iter().filter_map(|s| s.ranges[i]).collect();
        if (incidence - max_angle).abs() < 1e-6 {
            continue; // on the limit itself
        }
        if incidence > max_angle {
            assert!(readings.is_empty(), "beam {i} at {:.0}° incidence returned", incidence.to_degrees());
            continue;
        }
        if incidence < 0.2 || bearing.abs() > 1.4 {
            continue; // the end wall or a corner
        }
        assert_eq!(readings.len(), 400, "beam {i}");
        let n = readings.len() as f64;
        let mean = readings.iter().sum::<f64>() / n;
        let sd = (readings.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let spread = footprint.diameter(e) * incidence.tan();
        let predicted = (sigma * sigma + spread * spread / 12.0).sqrt();
        assert!(
            (sd - predicted).abs() < 0.15 * predicted,
            "beam {i} at {:.0}°: sd {sd:.4} m, model {predicted:.4} m",
            incidence.to_degrees()
        );
        checked += 1;
    }
    assert!(checked > 20, "{checked} beams checked");
}

#[test]
fn incidence_without_radial_error_reads_exact_ranges() {
    // σ = 0 with the incidence model on: the error's bound (k·σ) is zero at every incidence, so
    // each returning beam reads its exact range. The bound used to be zero while the widened σ
    // was not, and the resampling never ended at the first grazing beam.
    let w = rectangle_room(20.0, 1.6, 2.0, 0.8, 0.0);
    let config = only(Effect::Incidence);
    let mut sim = Simulator::new(&w, config, 3);
    let front_pose = w.robot_start.compose(config.laser.robot_from_front());
    let exact = sim.exact_ranges(front_pose, RayCaster::Segments);
    let scan = sim.scan_from(w.robot_start).scans.remove(0);
    let mut returned = 0;
    for (reading, exact) in scan.ranges.iter().zip(&exact) {
        if let Some(r) = reading {
            let e = exact.expect("a beam that returns has a surface");
            assert!((r - e).abs() < 1e-9, "read {r} m, exact {e} m");
            returned += 1;
        }
    }
    assert!(returned > 40, "{returned} beams returned");
}

#[test]
fn a_turning_robot_scan_is_skewed_by_the_sweep_as_predicted() {
    let (w, h) = (8.0, 6.0);
    let room = rectangle_room(w, h, 4.0, 3.0, 0.0);
    let config = only(Effect::Sweep);
    let sweep = config.laser.sweep.expect("on");
    let mut sim = Simulator::new(&room, config, 2);
    sim.set_command(WheelCommand { left: -0.3, right: 0.3 });
    for _ in 0..15 {
        sim.step(); // past the acceleration: ω = 0.6 / 0.5 = 1.2 rad/s
    }
    let before = sim.true_pose();
    let frame = sim.step();
    let after = sim.true_pose();
    let omega = smartrob_slam::wrap_angle(after.phi - before.phi) / 0.1;
    assert!((omega - 1.2).abs() < 1e-9, "ω = {omega} rad/s");
    let n = 91;
    let duration = sweep.duration(config.laser.field_of_view());
    assert!((duration - 1.0 / 150.0).abs() < 1e-12, "180° at 75 Hz take 6.7 ms");
    let mut largest_skew = 0.0f64;
    for scan in &frame.scans.scans {
        let unskewed = sim.exact_ranges(after.compose(scan.robot_from_sensor), RayCaster::Segments);
        for i in 0..n {
            // Beam i was measured (n − 1 − i)/(n − 1) of the sweep before the frame.
            let dt = duration * (n - 1 - i) as f64 / (n - 1) as f64;
            let robot_then = Pose2::new(after.x, after.y, after.phi - omega * dt);
            let sensor = robot_then.compose(scan.robot_from_sensor);
            let theta = sensor.phi + scan.bearing(i);
            let predicted = super::laser::analytic_rectangle_range(w, h, sensor.x, sensor.y, theta);
            let r = scan.ranges[i].expect("in range");
            // The simulator interpolates the sensor pose linearly over the 6.7 ms sweep: within 10 µm.
            assert!((r - predicted).abs() < 1e-5, "beam {i}: read {r:.6} m, predicted {predicted:.6} m");
            largest_skew = largest_skew.max((r - unskewed[i].expect("in range")).abs());
        }
    }
    println!("largest skew against an instantaneous scan: {largest_skew:.4} m");
    assert!(largest_skew > 0.01, "the sweep should visibly skew the scan ({largest_skew} m)");
}

#[test]
fn the_scan_lags_the_odometry_by_the_latency() {
    let room = rectangle_room(10.0, 4.0, 2.0, 2.0, 0.0);
    let config = only(Effect::Latency);
    let latency = config.laser.latency.expect("on").seconds;
    let mut sim = Simulator::new(&room, config, 2);
    sim.set_command(WheelCommand { left: 0.5, right: 0.5 });
    for _ in 0..10 {
        sim.step();
    }
    let frame = sim.step();
    let now = sim.true_pose();
    let then = Pose2::new(now.x - 0.5 * latency, now.y, now.phi);
    assert!((sim.true_pose_at(frame.timestamp - latency).x - then.x).abs() < 1e-9);
    let front = &frame.scans.scans[0];
    assert_eq!(front.timestamp, frame.timestamp, "stamped at arrival");
    let r = front.ranges[45].expect("end wall");
    let sensor_then = then.x + config.laser.x_offset;
    assert!((r - (10.0 - sensor_then)).abs() < 1e-9, "read {r} m: the wall from {sensor_then:.4} m");
}

#[test]
fn slip_while_accelerating_makes_the_odometry_overestimate_the_travel() {
    // Wheels from rest to 0.5 m/s and back at 1 m/s²: 0.125 m of travel in each ramp, every
    // physics step at |a| = 1 m/s², so the ground travel falls 1 % short there.
    let room = rectangle_room(40.0, 40.0, 20.0, 20.0, 0.0);
    let mut config = SimConfig::preset(Realism::Ideal).with_effect(Effect::Slip, Switch::On);
    config.odometry.wheel_noise = 0.0;
    let per_accel = config.odometry.slip.expect("on").per_accel;
    let mut sim = Simulator::new(&room, config, 1);
    let mut odometry = 0.0;
    sim.set_command(WheelCommand { left: 0.5, right: 0.5 });
    for _ in 0..20 {
        odometry += sim.step().odometry.delta.x;
    }
    sim.set_command(WheelCommand::STOP);
    for _ in 0..10 {
        odometry += sim.step().odometry.delta.x;
    }
    let truth = sim.true_pose().x - 20.0;
    let predicted = per_accel * 1.0 * (0.125 + 0.125);
    assert!((odometry - 1.0).abs() < 1e-9, "odometry {odometry} m");
    assert!(
        (odometry - truth - predicted).abs() < 1e-9,
        "odometry − truth {:.6} m, predicted {predicted:.6} m",
        odometry - truth
    );
}

#[test]
fn slip_on_contact_slows_the_body_along_a_wall() {
    // Curving left into the wall y = 4 from beside it, the body is pressed against the wall and
    // slides along it; with contact slip it slides less far.
    let room = rectangle_room(12.0, 4.0, 2.0, 3.6, 0.0);
    let run = |config: SimConfig| {
        let mut sim = Simulator::new(&room, config, 3);
        sim.set_command(WheelCommand { left: 0.38, right: 0.42 });
        let mut touching = 0;
        for _ in 0..60 {
            touching += usize::from(sim.step().bumper);
        }
        assert!(touching > 20, "touched the wall in only {touching} frames");
        sim.true_pose().x - 2.0
    };
    let ideal = SimConfig::preset(Realism::Ideal);
    let slipping = ideal.with_effect(Effect::Slip, Switch::On);
    let (x_ideal, x_slip) = (run(ideal), run(slipping));
    assert!(x_slip < 0.9 * x_ideal, "slid {x_slip:.3} m with slip, {x_ideal:.3} m without");
}

#[test]
fn movers_are_seen_collide_and_are_not_ground_truth() {
    let text = "[robot]\nx = 1.0\ny = 2.0\n\
        [[walls]]\npoints = [[0, 0], [8, 0], [8, 4], [0, 4]]\nclosed = true\n\
        [[movers]]\nwaypoints = [[5, 0.5], [5, 3.5]]\nspeed = 1.0\n";
    let w = world(text);
    assert_eq!(w.edges().len(), 4, "a mover is no ground-truth edge");
    let mut sim = Simulator::new(&w, SimConfig::preset(Realism::Ideal), 1);
    // At t = 1.5 s the person stands at (5, 2), straight ahead.
    for _ in 0..15 {
        sim.step();
    }
    let p = sim.mover_positions()[0];
    assert!((p - nalgebra::Point2::new(5.0, 2.0)).norm() < 1e-9, "{p:?}");
    let frame = sim.step(); // t = 1.6: at (5, 2.1)
    let r = frame.scans.scans[0].ranges[45].expect("the person");
    let sensor_x = 1.0 + sim.config().laser.x_offset;
    let expected = 5.0 - sensor_x - (0.25f64 * 0.25 - 0.1 * 0.1).sqrt();
    assert!((r - expected).abs() < 0.021, "read {r:.3} m, the person's front at {expected:.3} m");

    // A person walking into the standing robot pushes it (and the bumper fires).
    let text = "[robot]\nx = 4.0\ny = 2.0\n\
        [[walls]]\npoints = [[0, 0], [8, 0], [8, 4], [0, 4]]\nclosed = true\n\
        [[movers]]\nwaypoints = [[7, 2], [1, 2]]\nspeed = 0.5\n";
    let w = world(text);
    let mut sim = Simulator::new(&w, SimConfig::preset(Realism::Ideal), 1);
    let mut bumped = false;
    for _ in 0..80 {
        bumped |= sim.step().bumper;
    }
    assert!(bumped, "the person never touched the robot");
    assert!(sim.true_pose().x < 3.5, "robot not pushed: {:?}", sim.true_pose());
}

#[test]
fn the_realistic_caster_agrees_with_one_ray_per_beam() {
    // Beams from slightly different origins and directions (a moving sensor) through the fast
    // caster's culling give the same ranges as one brute-force ray per beam.
    use smartrob_sim::{BeamFan, BeamHits, BeamRay, RayScene};
    let w = super::bundled("lab_complex");
    let scene = RayScene::new(&w);
    let cfg = SimConfig::default().laser;
    let fan = BeamFan::new(&cfg);
    let mut hits = BeamHits::default();
    let mut checked = 0;
    for k in 0..40 {
        let t = k as f64;
        let pose = Pose2::new(w.robot_start.x + 0.05 * (t * 0.7).sin(), w.robot_start.y + 0.05 * t.cos(), 0.16 * t);
        let (offset, turn) = (0.004 * (t * 1.3).sin(), 0.016 * (t * 0.9).cos());
        let beams: Vec<BeamRay> = (0..cfg.beam_count)
            .map(|i| {
                let u = 1.0 - i as f64 / 90.0;
                let (s, c) = (turn * u).sin_cos();
                let d = fan.dir(i);
                BeamRay {
                    origin: nalgebra::Vector2::new(offset * u, -offset * u),
                    dir: nalgebra::Vector2::new(c * d.x - s * d.y, s * d.x + c * d.y),
                }
            })
            .collect();
        scene.cast_realistic(
            pose,
            &fan,
            &beams,
            (offset.abs() * 2f64.sqrt(), turn.abs()),
            &[],
            (true, true),
            None,
            &mut hits,
        );
        for (i, b) in beams.iter().enumerate() {
            let origin = pose.transform_point(nalgebra::Point2::from(b.origin));
            let (s, c) = pose.phi.sin_cos();
            let dir = nalgebra::Vector2::new(c * b.dir.x - s * b.dir.y, s * b.dir.x + c * b.dir.y);
            let (r, _) = scene.cast_ray(origin, dir, cfg.range_max, &[], true);
            assert!(
                r == hits.range[i] || (r - hits.range[i]).abs() < 1e-9,
                "pose {k} beam {i}: caster {} m, ray {r} m",
                hits.range[i]
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 40 * 91);
}

/// The simulator flags the edges some beam returned from: every room wall and the box's face
/// towards the robot, never the face behind the box; the same under both presets.
#[test]
fn observed_edges_flag_the_edges_beams_return_from() {
    let w = world(BOX_BEFORE_WALL);
    let edges = w.edges();
    for realism in [Realism::Ideal, Realism::Lms200] {
        let mut sim = Simulator::new(&w, SimConfig::preset(realism), 3);
        assert!(sim.observed_edges().iter().all(|seen| !seen), "{realism:?}: nothing seen before a scan");
        let _ = sim.initial_frame();
        let observed = sim.observed_edges();
        assert_eq!(observed.len(), edges.len());
        for (e, seen) in edges.iter().zip(observed) {
            let mid = nalgebra::center(&e[0], &e[1]);
            let box_back = (mid.x - 3.5).abs() < 1e-9 && (mid.y - 1.0).abs() < 1e-9;
            let box_front = (mid.x - 2.5).abs() < 1e-9 && (mid.y - 1.0).abs() < 1e-9;
            let room_wall = mid.x <= -1.0 + 1e-9 || mid.x >= 7.0 - 1e-9 || mid.y <= -3.0 + 1e-9 || mid.y >= 4.0 - 1e-9;
            if box_back {
                assert!(!seen, "{realism:?}: the face behind the box is hidden");
            }
            if box_front || room_wall {
                assert!(seen, "{realism:?}: edge at {mid:?} is in view");
            }
        }
    }
}
