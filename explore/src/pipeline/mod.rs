//! The run pipeline: one [`process::Pipeline`] from sensor frames to a [`record::RunRecord`],
//! fed by the simulator with the explorer closing the loop ([`run`]) or by a log reader with its
//! update-spacing policy ([`logrun`]); odometry preprocessing any source can use ([`odometry`]);
//! the scanners' range offsets learnt online ([`calibration`]); the per-step record ([`recorder`]); batches of runs ([`batch`]); and the search of the
//! real-log defaults on the relation error of tuning logs ([`tune`]).

pub mod batch;
pub mod calibration;
pub mod logrun;
pub mod odometry;
pub mod process;
pub mod record;
pub mod recorder;
pub mod run;
pub mod tune;
