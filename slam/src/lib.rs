//! Line-feature SLAM for a robot with laser scanners, after the SmartROB-2 map-building paper.
//!
//! Frames: `map` (the robot's pose at start, the paper's {W}), `robot` (x forward, y left, origin
//! at the axle centre), and one frame per scanner. Units: metres, seconds, radians. A line is the
//! Hessian model ρ·cos(θ − α) − r = 0 with r ≥ 0 and α ∈ (-π, π], always with its 2×2 covariance.
//!
//! Data flow: a [`sensor::SensorFrame`] (from the simulator or a [`log`] reader) gives an odometry
//! increment and a [`sensor::ScanSet`]; [`extraction`] turns the scans into
//! [`features::LineObservation`]s; a filter ([`filter`]) predicts with the odometry, associates
//! ([`association`]) and updates the stochastic [`map`]; [`chain`] links map segments into chains
//! and reports open ends. This crate never depends on the simulator.

pub mod association;
pub mod chain;
pub mod extraction;
pub mod features;
pub mod filter;
pub mod geometry;
pub mod log;
pub mod map;
mod particle;
pub mod scanmatch;
pub mod sensor;

pub use features::{Corner, Extraction, LineObservation};
pub use geometry::{wrap_angle, Line, Pose2, Segment};
pub use sensor::{LaserScan, OdometryIncrement, OdometryNoiseModel, ScanSet, SensorFrame};
