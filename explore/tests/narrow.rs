//! Narrow passages: the 0.60 m wide robot passes doors of 0.90, 1.0 and 1.2 m, in a 0.15 m thick
//! wall and in a zero-thickness one, at several seeds (full EKF), and maps the room behind.

use smartrob_explore::{run_exploration, EndReason, RunConfig, RunResult, TimeLimit};
use smartrob_sim::{Realism, SimConfig, World};
use smartrob_slam::filter::FilterKind;

/// Two 5 m × 5 m rooms; the dividing wall at x = 5 (thick: 5 to 5.15) has a door of `width`
/// centred at y = 2.5.
fn door_world(width: f64, thick: bool) -> String {
    let (lo, hi) = (2.5 - width / 2.0, 2.5 + width / 2.0);
    let head = "[robot]\nx = 1.5\ny = 1.5\nheading_deg = 0.0\n";
    if thick {
        format!(
            "{head}[[walls]]\npoints = [[0.0, 0.0], [10.15, 0.0], [10.15, 5.0], [0.0, 5.0]]\nclosed = true\n\
             [[walls]]\npoints = [[5.0, 0.0], [5.0, {lo}], [5.15, {lo}], [5.15, 0.0]]\n\
             [[walls]]\npoints = [[5.0, 5.0], [5.0, {hi}], [5.15, {hi}], [5.15, 5.0]]\n"
        )
    } else {
        format!(
            "{head}[[walls]]\npoints = [[0.0, 0.0], [10.0, 0.0], [10.0, 5.0], [0.0, 5.0]]\nclosed = true\n\
             [[walls]]\npoints = [[5.0, 0.0], [5.0, {lo}]]\n[[walls]]\npoints = [[5.0, 5.0], [5.0, {hi}]]\n"
        )
    }
}

fn run(width: f64, thick: bool, seed: u64) -> RunResult {
    let world = World::from_toml_str(&door_world(width, thick), "door").expect("test world is valid");
    let mut config = RunConfig::new(seed, FilterKind::Full);
    // The policy under test, not the sensor model: the ideal preset (the realistic default is
    // the SLAM side's to cope with).
    config.sim = SimConfig::preset(Realism::Ideal);
    config.max_time = TimeLimit::Seconds(600.0);
    run_exploration(&world, &config, &mut |_, _| {}).unwrap()
}

fn check(width: f64, thick: bool) {
    for seed in [1, 2, 3] {
        let r = run(width, thick, seed);
        let what = format!(
            "{width} m door, {} wall, seed {seed}: ended {}, recall {:.3}, precision {:.3}, blacklist {:?}",
            if thick { "thick" } else { "thin" },
            r.ended,
            r.verdict.as_ref().expect("a simulated run has a verdict").map.recall,
            r.verdict.as_ref().expect("a simulated run has a verdict").map.precision,
            r.explorer.blacklisted
        );
        // The far wall of the second room (x = 10 or 10.15) is mapped only from inside it.
        let far = r
            .verdict
            .as_ref()
            .expect("a simulated run has a verdict")
            .map
            .edges
            .iter()
            .find(|e| e.endpoints[0][0] >= 10.0 && e.endpoints[1][0] >= 10.0)
            .unwrap();
        assert!(far.covered > 0.9, "far wall covered {:.0}%: {what}", 100.0 * far.covered);
        assert_eq!(r.ended, EndReason::AllChainsClosed, "{what}");
        assert!(
            r.verdict.as_ref().expect("a simulated run has a verdict").map.recall >= 0.95
                && r.verdict.as_ref().expect("a simulated run has a verdict").map.precision >= 0.97,
            "{what}"
        );
        assert!(r.explorer.bumps == 0, "{what}: {} bumps", r.explorer.bumps);
    }
}

#[test]
fn door_of_0_90_m_in_a_thick_wall() {
    check(0.90, true);
}

#[test]
fn door_of_1_0_m_in_a_thick_wall() {
    check(1.0, true);
}

#[test]
fn door_of_1_2_m_in_a_thick_wall() {
    check(1.2, true);
}

#[test]
fn door_of_0_90_m_in_a_thin_wall() {
    check(0.90, false);
}

#[test]
fn door_of_1_0_m_in_a_thin_wall() {
    check(1.0, false);
}

#[test]
fn door_of_1_2_m_in_a_thin_wall() {
    check(1.2, false);
}
