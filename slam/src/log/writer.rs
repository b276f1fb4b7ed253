//! The CARMEN writer for record and replay: [`LogWriter`].

use super::{MSG_FRAME, MSG_LASER_INFO};
use crate::geometry::Pose2;
use crate::sensor::{LaserScan, SensorFrame};
use std::fmt::Write as _;
use std::io::{self, Write};

/// Host name written in every message.
const HOST: &str = "smartrob";

/// Writes [`SensorFrame`]s as a CARMEN log that [`super::LogReader`] reads back bit for bit
/// (see the module docs for the messages). Floats are written in Rust's shortest round-trip
/// form; non-finite values are refused, since a CARMEN log cannot hold them.
pub struct LogWriter<W: Write> {
    out: W,
    header_written: bool,
    /// Extra `PARAM` lines of the header.
    params: Vec<(String, String)>,
    frames: usize,
    line: String,
}

impl<W: Write> std::fmt::Debug for LogWriter<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogWriter").field("frames", &self.frames).finish_non_exhaustive()
    }
}

/// A float check with the name of the value for the error.
fn finite(value: f64, what: &str) -> io::Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("cannot write non-finite {what} ({value}) to a CARMEN log"),
        ))
    }
}

/// Appends ` value` in shortest round-trip form.
fn push(line: &mut String, value: f64, what: &str) -> io::Result<()> {
    let v = finite(value, what)?;
    // Writing into a String cannot fail.
    let _ = write!(line, " {v:?}");
    Ok(())
}

fn push_pose(line: &mut String, pose: Pose2, what: &str) -> io::Result<()> {
    push(line, pose.x, what)?;
    push(line, pose.y, what)?;
    push(line, pose.phi, what)
}

/// Appends the ` ipc_timestamp host logger_timestamp` trailer and the newline.
fn trailer(line: &mut String, timestamp: f64) -> io::Result<()> {
    let ts = finite(timestamp, "timestamp")?;
    let _ = writeln!(line, " {ts:?} {HOST} {ts:?}");
    Ok(())
}

/// The value written for a no-return beam: the scan's `range_max` (what CARMEN tools expect)
/// unless a real reading equals it exactly, then the first of −1, −2, … that none equals.
fn no_return_marker(scan: &LaserScan) -> f64 {
    let taken = |v: f64| scan.ranges.contains(&Some(v));
    std::iter::once(scan.range_max)
        .chain((1..=scan.ranges.len() + 1).map(|k| -(k as f64)))
        .find(|v| !taken(*v))
        .unwrap_or(scan.range_max)
}

impl<W: Write> LogWriter<W> {
    /// A writer into `out`; the header is written with the first frame (or by
    /// [`LogWriter::finish`]).
    pub fn new(out: W) -> Self {
        LogWriter { out, header_written: false, frames: 0, line: String::new(), params: Vec::new() }
    }

    /// Also writes `PARAM name value` in the header (each a single token without whitespace,
    /// for the reader's [`crate::log::LogReader::params`]).
    ///
    /// # Errors
    /// [`io::ErrorKind::InvalidInput`] for an empty name or value, or one with whitespace.
    pub fn with_param(mut self, name: &str, value: &str) -> io::Result<Self> {
        let token = |t: &str| !t.is_empty() && !t.chars().any(char::is_whitespace);
        if !token(name) || !token(value) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("PARAM `{name}` `{value}`: not one token each"),
            ));
        }
        self.params.push((name.to_string(), value.to_string()));
        Ok(self)
    }

    /// Frames written so far.
    #[must_use]
    pub fn frames_written(&self) -> usize {
        self.frames
    }

    fn header(&mut self) -> io::Result<()> {
        if self.header_written {
            return Ok(());
        }
        self.header_written = true;
        let text = format!(
            "# CARMEN Logfile written by smartrob {version}\n\
             # file format is one message per line\n\
             # message_name [message contents] ipc_timestamp ipc_hostname logger_timestamp\n\
             # message formats defined: PARAM ODOM ROBOTLASER1 TRUEPOS {MSG_FRAME} {MSG_LASER_INFO}\n\
             # PARAM param_name param_value\n\
             # ODOM x y theta tv rv accel\n\
             # ROBOTLASER1 laser_type start_angle field_of_view angular_resolution maximum_range \
             accuracy remission_mode num_readings [range_readings] num_remissions [remissions] \
             laser_pose_x laser_pose_y laser_pose_theta robot_pose_x robot_pose_y robot_pose_theta \
             laser_tv laser_rv forward_safety_dist side_safety_dist turn_axis\n\
             # TRUEPOS true_x true_y true_theta odom_x odom_y odom_theta\n\
             # {MSG_FRAME} n_scans frame_ts scans_ts bumper odom_x odom_y odom_theta odometry_ts \
             dx dy dphi c00 c01 c02 c10 c11 c12 c20 c21 c22 (exact odometry increment and covariance)\n\
             # {MSG_LASER_INFO} sensor_x sensor_y sensor_phi angle_min angle_increment range_min \
             range_max sigma_range sigma_bearing no_return (exact parameters of the next ROBOTLASER1)\n\
             PARAM smartrob_log_version 1 0.0 {HOST} 0.0\n",
            version = env!("CARGO_PKG_VERSION"),
        );
        let mut text = text;
        for (name, value) in &self.params {
            text.push_str(&format!("PARAM {name} {value} 0.0 {HOST} 0.0\n"));
        }
        self.out.write_all(text.as_bytes())
    }

    /// Writes one frame: `TRUEPOS` (when `ground_truth` is known), `ODOM`, `SMARTROB_FRAME`, and
    /// per scan `SMARTROB_LASER` + `ROBOTLASER1`. `pose_odom` is the raw dead-reckoning robot
    /// pose at the frame. Nothing is written for a frame that fails.
    ///
    /// # Errors
    ///
    /// [`io::ErrorKind::InvalidInput`] for a NaN or infinite value in the frame (nothing of the
    /// frame is written), or the error of the underlying writer.
    pub fn write_frame(
        &mut self,
        frame: &SensorFrame,
        pose_odom: Pose2,
        ground_truth: Option<Pose2>,
    ) -> io::Result<()> {
        let mut line = std::mem::take(&mut self.line);
        line.clear();
        let result = Self::format_frame(&mut line, frame, pose_odom, ground_truth);
        let result = result.and_then(|()| {
            self.header()?;
            self.out.write_all(line.as_bytes())
        });
        self.line = line;
        if result.is_ok() {
            self.frames += 1;
        }
        result
    }

    fn format_frame(
        line: &mut String,
        frame: &SensorFrame,
        pose_odom: Pose2,
        ground_truth: Option<Pose2>,
    ) -> io::Result<()> {
        let ts = frame.timestamp;
        if let Some(truth) = ground_truth {
            line.push_str("TRUEPOS");
            push_pose(line, truth, "ground-truth pose")?;
            push_pose(line, pose_odom, "odometry pose")?;
            trailer(line, ts)?;
        }
        line.push_str("ODOM");
        push_pose(line, pose_odom, "odometry pose")?;
        line.push_str(" 0.0 0.0 0.0");
        trailer(line, ts)?;

        let odo = &frame.odometry;
        let _ = write!(line, "{MSG_FRAME} {}", frame.scans.scans.len());
        push(line, ts, "frame timestamp")?;
        push(line, frame.scans.timestamp, "scan-set timestamp")?;
        line.push_str(if frame.bumper { " 1" } else { " 0" });
        push_pose(line, pose_odom, "odometry pose")?;
        push(line, odo.timestamp, "odometry timestamp")?;
        push_pose(line, odo.delta, "odometry increment")?;
        for i in 0..3 {
            for j in 0..3 {
                push(line, odo.covariance[(i, j)], "odometry covariance")?;
            }
        }
        trailer(line, ts)?;

        for scan in &frame.scans.scans {
            let no_return = no_return_marker(scan);
            line.push_str(MSG_LASER_INFO);
            push_pose(line, scan.robot_from_sensor, "sensor pose")?;
            push(line, scan.angle_min, "angle_min")?;
            push(line, scan.angle_increment, "angle_increment")?;
            push(line, scan.range_min, "range_min")?;
            push(line, scan.range_max, "range_max")?;
            push(line, scan.sigma_range, "sigma_range")?;
            push(line, scan.sigma_bearing, "sigma_bearing")?;
            push(line, no_return, "no-return marker")?;
            trailer(line, scan.timestamp)?;

            let n = scan.ranges.len();
            let fov = scan.angle_increment * n.saturating_sub(1) as f64;
            line.push_str("ROBOTLASER1 0");
            push(line, scan.angle_min, "angle_min")?;
            push(line, fov, "field of view")?;
            push(line, scan.angle_increment, "angle_increment")?;
            push(line, scan.range_max, "range_max")?;
            push(line, scan.sigma_range, "sigma_range")?;
            let _ = write!(line, " 0 {n}");
            for r in &scan.ranges {
                push(line, r.unwrap_or(no_return), "range")?;
            }
            line.push_str(" 0");
            push_pose(line, pose_odom.compose(scan.robot_from_sensor), "laser pose")?;
            push_pose(line, pose_odom, "odometry pose")?;
            line.push_str(" 0.0 0.0 0.0 0.0 0.0");
            trailer(line, scan.timestamp)?;
        }
        Ok(())
    }

    /// Writes the header if no frame was written, flushes, and returns the inner writer.
    ///
    /// # Errors
    ///
    /// The error of the underlying writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.header()?;
        self.out.flush()?;
        Ok(self.out)
    }
}
