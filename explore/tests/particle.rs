//! An exploration of `worlds/lab_simple.toml` with the particle filter (`--filter particle`,
//! the default 30 particles): the explorer closes every chain on the best particle's map, the
//! map has no ghost segment, and the trajectory stays accurate. Debug builds of this crate run
//! at opt-level 2 with the physics crates at 3, so one run takes seconds.

use smartrob_explore::{run_exploration, EndReason, RunConfig};
use smartrob_sim::World;
use smartrob_slam::filter::FilterKind;
use std::path::PathBuf;

#[test]
fn particle_filter_explores_lab_simple_and_closes_its_chains() {
    let world = World::from_file(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds/lab_simple.toml")).unwrap();
    let run = run_exploration(&world, &RunConfig::new(1, FilterKind::Particle), &mut |_, _| {}).unwrap();
    let verdict = run.verdict.as_ref().expect("a simulated run has a verdict");
    println!(
        "lab_simple, particle filter, seed 1: ended {} after {:.0} s simulated; precision {:.3}, recall {:.3}, ghosts {}, ATE {:.3} m",
        run.ended,
        run.duration,
        verdict.map.precision,
        verdict.map.recall,
        verdict.map.ghost_segments,
        verdict.ate_rmse.unwrap_or(f64::NAN),
    );
    assert_eq!(run.ended, EndReason::AllChainsClosed, "the run ended {}", run.ended);
    assert_eq!(verdict.map.ghost_segments, 0, "ghost segments in the best particle's map");
    assert!(verdict.ate_rmse.is_some_and(|e| e < 0.05), "ATE {:?} m", verdict.ate_rmse);
}
