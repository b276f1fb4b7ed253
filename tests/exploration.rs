//! Every bundled world explored end to end with both filters: the full EKF closes every chain
//! with an accurate map, and the paper's simplified EKF is measurably worse on the same runs.

use crate::cli::{world_path, WORLDS};
use smartrob_explore::{run_exploration, RunConfig, RunResult};
use smartrob_sim::{Realism, SimConfig, World};
use smartrob_slam::filter::FilterKind;

pub const SEEDS: [u64; 2] = [1, 2];

/// The verdict of a simulated run.
pub fn verdict(run: &RunResult) -> &smartrob_explore::Verdict {
    run.verdict.as_ref().expect("a simulated run has a verdict")
}

pub fn explore(name: &str, seed: u64, filter: FilterKind) -> RunResult {
    explore_with(name, seed, filter, RunConfig::new(seed, filter).sim)
}

/// [`explore`] under the given simulator settings.
pub fn explore_with(name: &str, seed: u64, filter: FilterKind, sim: SimConfig) -> RunResult {
    let world = World::from_file(&world_path(name)).unwrap();
    let config = RunConfig { sim, ..RunConfig::new(seed, filter) };
    run_exploration(&world, &config, &mut |_, _| {}).unwrap()
}

#[test]
fn simplified_filter_is_overconfident_where_the_full_one_is_not() {
    // The paper's finding, on the same worlds and seeds: neglecting the cross-covariances makes
    // the pose estimate overconfident. Measured over every world and seed: the simplified EKF's
    // mean NEES exceeds the full EKF's in every run, and far fewer of its steps lie inside the
    // per-step 95% bounds. ATE and ghosts are printed; at the default (accurate) odometry both
    // filters localise to millimetres, so their direction is not asserted. Under the `ideal`
    // preset, where the full EKF's noise models are exact (under `lms200` the range bias, which
    // no filter here models, makes both overconfident: see README).
    let mut runs = 0;
    let mut simplified_higher = 0;
    let mut full_inside = 0.0;
    let mut simplified_inside = 0.0;
    let mut lines = Vec::new();
    for name in WORLDS {
        for seed in SEEDS {
            let ideal = SimConfig::preset(Realism::Ideal);
            let full = explore_with(name, seed, FilterKind::Full, ideal);
            let simplified = explore_with(name, seed, FilterKind::Simplified, ideal);
            let (f, s) = (verdict(&full).nees.expect("full NEES"), verdict(&simplified).nees.expect("simplified NEES"));
            lines.push(format!(
                "{name} seed {seed}: mean NEES full {:.2} vs simplified {:.2}; steps inside bounds {:.0}% vs {:.0}%; ATE {:.3} vs {:.3} m; ghosts {} vs {}",
                f.mean,
                s.mean,
                100.0 * f.fraction_inside,
                100.0 * s.fraction_inside,
                verdict(&full).ate_rmse.unwrap_or(f64::NAN),
                verdict(&simplified).ate_rmse.unwrap_or(f64::NAN),
                verdict(&full).map.ghost_segments,
                verdict(&simplified).map.ghost_segments
            ));
            runs += 1;
            simplified_higher += usize::from(s.mean > f.mean);
            full_inside += f.fraction_inside;
            simplified_inside += s.fraction_inside;
        }
    }
    let report = lines.join("\n");
    println!("{report}");
    assert_eq!(simplified_higher, runs, "the simplified EKF's NEES must exceed the full EKF's in every run:\n{report}");
    let (full_inside, simplified_inside) = (full_inside / runs as f64, simplified_inside / runs as f64);
    assert!(
        full_inside > 0.85,
        "full EKF: {:.0}% of steps inside the 95% bounds (expected near 95%)\n{report}",
        100.0 * full_inside
    );
    assert!(
        simplified_inside < full_inside - 0.2,
        "simplified EKF: {:.0}% of steps inside vs full {:.0}%\n{report}",
        100.0 * simplified_inside,
        100.0 * full_inside
    );
}

#[test]
fn same_seed_same_bits() {
    let a = explore("lab_simple", 7, FilterKind::Full);
    let b = explore("lab_simple", 7, FilterKind::Full);
    assert_eq!(a.trajectory.len(), b.trajectory.len());
    for ((ta, pa), (tb, pb)) in a.trajectory.iter().zip(&b.trajectory) {
        assert_eq!(ta.to_bits(), tb.to_bits());
        assert_eq!(
            (pa.x.to_bits(), pa.y.to_bits(), pa.phi.to_bits()),
            (pb.x.to_bits(), pb.y.to_bits(), pb.phi.to_bits())
        );
    }
    assert_eq!(a.lines.len(), b.lines.len());
}
