//! CARMEN log files: a streaming reader of the old line format ([`open_log`], [`LogReader`]) that
//! yields exactly the [`crate::sensor`] types the simulator yields, and a writer
//! ([`LogWriter`]) that records a simulated run so that reading it back gives the same frames
//! bit for bit.
//!
//! # Format (old CARMEN, one message per line, space separated)
//!
//! ```text
//! PARAM  name value  ipc_timestamp ipc_hostname logger_timestamp
//! ODOM   x y theta tv rv accel  ipc_timestamp ipc_hostname logger_timestamp
//! FLASER n r_0 … r_{n-1}  x y theta  odom_x odom_y odom_theta  ipc_timestamp ipc_hostname logger_timestamp
//! RLASER (as FLASER, for the rear scanner)
//! ROBOTLASER1 laser_type start_angle fov resolution max_range accuracy remission_mode
//!             n r_0 … r_{n-1} m rem_0 … rem_{m-1} laser_x laser_y laser_theta
//!             robot_x robot_y robot_theta tv rv forward_safety side_safety turn_axis
//!             ipc_timestamp ipc_hostname logger_timestamp
//! TRUEPOS true_x true_y true_theta odom_x odom_y odom_theta  ipc_timestamp ipc_hostname logger_timestamp
//! # comment
//! ```
//!
//! `FLASER`/`RLASER` beam angles are CARMEN's own guess from the beam count
//! ([`carmen_beam_angles`]): beam `i` at −90° + i·Δ, counter-clockwise, with Δ = 1° for 180 or
//! 181 beams and 0.5° for 360 or 361. The sensor pose in the robot frame is the laser pose of
//! the line seen from its odometry pose (fr079: 0.04 m behind the axle). Readings at or beyond
//! the no-return threshold ([`LogOptions::max_range_threshold`]) become `None`.
//!
//! # Recorded runs
//!
//! [`LogWriter`] writes, per frame, `TRUEPOS` (ground truth, when known), `ODOM`, and two
//! smartrob messages that carry what the CARMEN messages cannot hold exactly:
//!
//! ```text
//! SMARTROB_FRAME n_scans frame_ts scans_ts bumper odom_x odom_y odom_theta odometry_ts
//!                dx dy dphi c00 c01 c02 c10 c11 c12 c20 c21 c22  ipc_timestamp ipc_hostname logger_timestamp
//! SMARTROB_LASER sensor_x sensor_y sensor_phi angle_min angle_increment range_min range_max
//!                sigma_range sigma_bearing no_return  ipc_timestamp ipc_hostname logger_timestamp
//! ROBOTLASER1 …  (one SMARTROB_LASER + ROBOTLASER1 pair per scan of the frame)
//! ```
//!
//! Every float is written in Rust's shortest round-trip form, so the reader restores each value
//! bit for bit. Other CARMEN tools see ordinary `ODOM`, `TRUEPOS` and `ROBOTLASER1` messages
//! and pass over the `SMARTROB_*` ones.

mod error;
mod reader;
mod writer;

#[cfg(test)]
mod tests;

pub use error::{LogError, Malformed};
pub use reader::{open_log, read_log, LogOptions, LogReader, LogRecord};
pub use writer::LogWriter;

use std::f64::consts::{FRAC_PI_2, PI};

/// Readings at or beyond this many metres are no return unless a `PARAM` or option says less.
pub const AUTO_NO_RETURN_M: f64 = 50.0;

/// Default one-sigma radial error of a logged reading, metres.
pub const DEFAULT_SIGMA_RANGE_M: f64 = 0.03;

/// Default shortest valid reading, metres.
pub const DEFAULT_RANGE_MIN_M: f64 = 0.05;

/// Keyword of the recorded-frame header.
pub const MSG_FRAME: &str = "SMARTROB_FRAME";

/// Keyword of the exact scan parameters that precede each recorded `ROBOTLASER1`.
pub const MSG_LASER_INFO: &str = "SMARTROB_LASER";

/// CARMEN's guess of the beam angles of an `FLASER`/`RLASER` line from its beam count
/// (`carmen_laser_guess_*` in CARMEN): returns (bearing of beam 0, step), radians,
/// counter-clockwise, 0 = sensor forward.
///
/// 180 or 181 beams: −90° and 1°; 360 or 361: −90° and 0.5°; 400 or 401: −50° and 0.25°; any
/// other count spreads the beams over 180° from −90° (1° for fewer than two beams).
#[must_use]
pub fn carmen_beam_angles(num_beams: usize) -> (f64, f64) {
    match num_beams {
        180 | 181 => (-FRAC_PI_2, PI / 180.0),
        360 | 361 => (-FRAC_PI_2, PI / 360.0),
        400 | 401 => (-50.0 * PI / 180.0, PI / 720.0),
        n if n >= 2 => (-FRAC_PI_2, PI / (n - 1) as f64),
        _ => (-FRAC_PI_2, PI / 180.0),
    }
}
