//! Exploration end to end: the chain-closing wall-following explorer of the SmartROB-2 paper,
//! paths to open ends on an occupancy grid, the run loop tying the simulator, SLAM and the
//! explorer together, the run outputs, and the ground-truth evaluation.
//!
//! Frames: `world` (simulator truth: only the run loop's evaluation reads it), `map` (the robot's
//! start pose, the paper's {W}), `robot`. Units: metres, seconds, radians.
//!
//! Data flow of one step ([`run::run_exploration`]): simulator → sensor frame → SLAM predict,
//! extraction, update → [`explorer::Explorer::step`] (scan points, bumper, SLAM estimate and map)
//! → twist → wheel command → simulator.

pub mod batch;
pub mod explorer;
pub mod grid;
pub mod logrun;
pub mod metrics;
pub mod output;
pub mod relations;
pub mod render;
pub mod run;

pub use explorer::{EndReason, Explorer, ExplorerConfig, Side, Twist};
pub use run::{run_exploration, RunConfig, RunResult};
