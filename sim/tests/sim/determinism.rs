//! Determinism: the same world, seed and commands give the same frames bit for bit; another
//! seed gives other noise.

use super::bundled;
use smartrob_sim::{SimConfig, Simulator, WheelCommand};
use smartrob_slam::SensorFrame;

/// A scripted drive with turns, a wall contact and stops.
fn run(seed: u64) -> (Vec<SensorFrame>, Vec<smartrob_slam::Pose2>) {
    let world = bundled("lab_simple");
    let mut sim = Simulator::new(&world, SimConfig::default(), seed);
    let mut frames = vec![sim.initial_frame()];
    let mut truth = vec![sim.true_pose()];
    for k in 0..150 {
        let cmd = match k / 30 {
            0 => WheelCommand { left: 0.5, right: 0.5 },
            1 => WheelCommand { left: -0.2, right: 0.3 },
            2 => WheelCommand { left: 0.6, right: 0.55 },
            3 => WheelCommand::STOP,
            _ => WheelCommand { left: 0.3, right: -0.3 },
        };
        sim.set_command(cmd);
        frames.push(sim.step());
        truth.push(sim.true_pose());
    }
    (frames, truth)
}

#[test]
fn same_seed_gives_identical_runs() {
    let (fa, ta) = run(42);
    let (fb, tb) = run(42);
    assert_eq!(fa, fb);
    assert_eq!(ta, tb);
    // Compare bits, not just values (PartialEq would accept −0.0 == 0.0).
    for (a, b) in fa.iter().zip(&fb) {
        for (sa, sb) in a.scans.scans.iter().zip(&b.scans.scans) {
            for (ra, rb) in sa.ranges.iter().zip(&sb.ranges) {
                assert_eq!(ra.map(f64::to_bits), rb.map(f64::to_bits));
            }
        }
        assert_eq!(a.odometry.delta.x.to_bits(), b.odometry.delta.x.to_bits());
    }
}

#[test]
fn another_seed_gives_other_noise() {
    let (fa, _) = run(42);
    let (fb, _) = run(43);
    assert_ne!(fa[1].scans, fb[1].scans);
    assert_ne!(fa[10].odometry, fb[10].odometry);
}

#[test]
fn timestamps_are_the_simulated_time() {
    let (frames, _) = run(7);
    for (k, f) in frames.iter().enumerate() {
        let t = k as f64 * 0.1;
        assert!((f.timestamp - t).abs() < 1e-12, "frame {k} at {} s", f.timestamp);
        assert_eq!(f.odometry.timestamp, f.timestamp);
        assert_eq!(f.scans.timestamp, f.timestamp);
        assert!(f.scans.scans.iter().all(|s| s.timestamp == f.timestamp));
    }
}
