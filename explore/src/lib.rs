//! Exploration end to end: the chain-closing wall-following explorer of the SmartROB-2 paper,
//! paths to open ends on an occupancy grid, the run loop tying the simulator, SLAM and the
//! explorer together, the run outputs, and the ground-truth evaluation.
//!
//! Frames: `world` (simulator truth: only the run loop's evaluation reads it), `map` (the robot's
//! start pose, the paper's {W}), `robot`. Units: metres, seconds, radians.
//!
//! Data flow of one step ([`pipeline::run::run_exploration`]): simulator → sensor frame → SLAM predict,
//! extraction, update → [`policy::explorer::Explorer::step`] (scan points, bumper, SLAM estimate and map)
//! → twist → wheel command → simulator.

//!
//! Modules by concern: [`policy`] (the explorer and its grid), [`pipeline`] (the run loop over
//! simulated or logged frames, batches), [`evaluation`] (ground-truth metrics, relation error),
//! [`output`] (run files and figures).

pub mod evaluation;
pub mod output;
pub mod pipeline;
pub mod policy;

pub use pipeline::record::{Ended, RunRecord, Source, Verdict};
pub use pipeline::run::{run_exploration, RunConfig, RunResult, SensorCompensation, TimeLimit};
pub use policy::explorer::{EndReason, Explorer, ExplorerConfig, ExplorerConfigError, Side, Twist};
pub use policy::snapshot::MapSnapshot;
