//! The CARMEN old-format reader: turns `FLASER`, `RLASER` and `ROBOTLASER1` lines (and the
//! smartrob record messages written by [`super::LogWriter`]) into [`SensorFrame`]s.

use super::error::{shown, LogError, Malformed};
use super::{
    carmen_beam_angles, AUTO_NO_RETURN_M, DEFAULT_RANGE_MIN_M, DEFAULT_SIGMA_RANGE_M, MSG_FRAME, MSG_LASER_INFO,
};
use crate::geometry::{wrap_angle, Pose2};
use crate::sensor::{LaserScan, OdometryIncrement, OdometryNoiseModel, ScanSet, SensorFrame};
use nalgebra::Matrix3;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

/// How a log is read. `LogOptions::default()` suits the three Freiburg benchmark logs.
#[derive(Debug, Clone, PartialEq)]
pub struct LogOptions {
    /// Skip (and count, see [`LogReader::skipped`]) malformed lines instead of stopping at the
    /// first one with an error. Default `false`.
    pub skip_malformed: bool,
    /// The error model that gives each odometry increment its covariance (the logs carry none).
    pub odometry_noise: OdometryNoiseModel,
    /// One-sigma radial error given to every reading, metres. Default
    /// [`DEFAULT_SIGMA_RANGE_M`] = 0.03 m: the SICK LMS200 in its 80 m (cm resolution) mode, as in
    /// these logs, is specified to a few centimetres, and the logs round ranges to 1 cm.
    pub sigma_range: f64,
    /// One-sigma bearing error of a beam, radians. Default 0.
    pub sigma_bearing: f64,
    /// Readings shorter than this are invalid (kept in the scan, dropped by
    /// [`LaserScan::valid_range`]), metres. Default [`DEFAULT_RANGE_MIN_M`] = 0.05 m, below the
    /// shortest real reading of all three logs (0.12 m in fr079).
    pub range_min: f64,
    /// Readings at or beyond this range become no return (`None`), metres. `None` (the default)
    /// picks it per line: for `FLASER` the smaller of `PARAM robot_front_laser_max` (if present)
    /// and [`AUTO_NO_RETURN_M`] = 50 m, for `RLASER` the same with `robot_rear_laser_max`, for a
    /// `ROBOTLASER1` its own `maximum_range` field (or 50 m where that is not positive). This
    /// makes no-return of Intel's 81.83, fr079's 81.91 and ACES's 50.00 readings; the next
    /// largest real readings are 26.37 m, 36.62 m and below 50 m.
    pub max_range_threshold: Option<f64>,
}

impl Default for LogOptions {
    fn default() -> Self {
        LogOptions {
            skip_malformed: false,
            odometry_noise: OdometryNoiseModel::default(),
            sigma_range: DEFAULT_SIGMA_RANGE_M,
            sigma_bearing: 0.0,
            range_min: DEFAULT_RANGE_MIN_M,
            max_range_threshold: None,
        }
    }
}

/// One frame of a log with where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    /// The frame: its scans and the odometry increment since the previous frame of the log.
    pub frame: SensorFrame,
    /// The 1-based line where the frame starts (its first laser line, or its `SMARTROB_FRAME`).
    pub line: usize,
    /// The raw dead-reckoning robot pose at the frame (odometry frame, never corrected).
    pub pose_odom: Pose2,
    /// The true robot pose, where the log has a `TRUEPOS` message before the frame (a recorded
    /// simulation); `None` for real logs.
    pub ground_truth: Option<Pose2>,
    /// Mean (tv, rv) of the `ODOM` lines between the previous frame and this one (m/s, rad/s),
    /// as logged; `None` when there were none (and for recorded frames).
    pub velocity: Option<[f64; 2]>,
}

/// A streaming reader of a CARMEN log: an iterator of [`LogRecord`]s in file order.
///
/// Each `FLASER`, `RLASER` or `ROBOTLASER1` line gives one [`LaserScan`]; consecutive laser lines
/// with the same ipc timestamp form one [`ScanSet`] (one frame). The frame's odometry increment
/// is `⊖pose_odom_{k-1} ⊕ pose_odom_k` (zero for the first frame) with the covariance of
/// [`LogOptions::odometry_noise`]; timestamps are the ipc timestamps, taken in file order and
/// not assumed monotonic. `PARAM` lines are collected ([`LogReader::params`]); `ODOM` and
/// `TRUEPOS` lines are checked; comments, blank lines and other messages are passed over.
///
/// Frames recorded by [`super::LogWriter`] (a `SMARTROB_FRAME` line, then per scan a
/// `SMARTROB_LASER` and a `ROBOTLASER1` line) are read back bit for bit, with their own
/// odometry increment, covariance and sensor parameters; the options do not apply to them.
///
/// After an error the iterator ends; with [`LogOptions::skip_malformed`] a malformed line is
/// dropped and counted instead. It never panics on bad input.
pub struct LogReader<R: BufRead> {
    input: R,
    path: PathBuf,
    options: LogOptions,
    line_no: usize,
    buf: Vec<u8>,
    params: BTreeMap<String, String>,
    skipped: usize,
    ignored: usize,
    done: bool,
    prev_pose_odom: Option<Pose2>,
    pending: Option<Pending>,
    recorded: Option<Recorded>,
    laser_info: Option<(usize, LaserInfo)>,
    truth: Option<Pose2>,
    /// Sums of tv and rv and the count of the `ODOM` lines since the last laser group began.
    velocity_sum: ([f64; 2], usize),
    ready: Option<LogRecord>,
    deferred_error: Option<LogError>,
}

impl<R: BufRead> std::fmt::Debug for LogReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogReader")
            .field("path", &self.path)
            .field("line", &self.line_no)
            .field("skipped", &self.skipped)
            .field("ignored", &self.ignored)
            .field("options", &self.options)
            .finish_non_exhaustive()
    }
}

/// Opens a CARMEN log, plain or gzip-compressed (recognised by its magic bytes, not its name).
///
/// # Errors
///
/// [`LogError::Open`] when the file cannot be opened or its first bytes cannot be read.
pub fn open_log(path: &Path, options: LogOptions) -> Result<LogReader<Box<dyn BufRead>>, LogError> {
    let open_error = |source| LogError::Open { path: path.to_path_buf(), source };
    let file = std::fs::File::open(path).map_err(open_error)?;
    let mut raw = BufReader::with_capacity(1 << 16, file);
    let is_gzip = raw.fill_buf().map_err(open_error)?.starts_with(&[0x1f, 0x8b]);
    let input: Box<dyn BufRead> = if is_gzip {
        Box::new(BufReader::with_capacity(1 << 16, flate2::bufread::MultiGzDecoder::new(raw)))
    } else {
        Box::new(raw)
    };
    Ok(LogReader::new(input, path, options))
}

/// Opens a log as [`open_log`] and reads it whole, skipping nothing.
///
/// # Errors
///
/// The first [`LogError`] of [`open_log`] or of the reader.
pub fn read_log(path: &Path, options: LogOptions) -> Result<Vec<LogRecord>, LogError> {
    open_log(path, options)?.collect()
}

/// A group of laser lines with one timestamp, not yet returned.
#[derive(Debug)]
struct Pending {
    line: usize,
    timestamp: f64,
    pose_odom: Pose2,
    scans: Vec<LaserScan>,
    truth: Option<Pose2>,
    velocity: Option<[f64; 2]>,
}

/// A recorded smartrob frame whose laser lines are still being read.
#[derive(Debug)]
struct Recorded {
    line: usize,
    expected_scans: usize,
    frame: SensorFrame,
    pose_odom: Pose2,
    truth: Option<Pose2>,
}

/// The exact scan parameters of a `SMARTROB_LASER` line.
#[derive(Debug, Clone, Copy)]
struct LaserInfo {
    robot_from_sensor: Pose2,
    angle_min: f64,
    angle_increment: f64,
    range_min: f64,
    range_max: f64,
    sigma_range: f64,
    sigma_bearing: f64,
    no_return: f64,
    timestamp: f64,
}

/// The tokens of one line, with the message keyword for error messages.
struct Tokens<'a> {
    message: &'static str,
    tok: Vec<&'a str>,
}

impl Tokens<'_> {
    fn expect_len(&self, expected: usize) -> Result<(), Malformed> {
        if self.tok.len() == expected {
            Ok(())
        } else {
            Err(Malformed::TokenCount { message: self.message, expected, found: self.tok.len() })
        }
    }

    /// Token `i` as a finite number; `field` names it in an error.
    fn num(&self, i: usize, field: impl FnOnce() -> String) -> Result<f64, Malformed> {
        let token = self.tok.get(i).copied().unwrap_or("");
        match token.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(Malformed::NotFinite { message: self.message, field: field(), token: shown(token) }),
            Err(_) => Err(Malformed::NotANumber { message: self.message, field: field(), token: shown(token) }),
        }
    }

    fn field(&self, i: usize, name: &str) -> Result<f64, Malformed> {
        self.num(i, || name.to_string())
    }

    /// Token `i` as a count (a non-negative integer).
    fn count(&self, i: usize, name: &str) -> Result<usize, Malformed> {
        let token = self.tok.get(i).copied().unwrap_or("");
        token.parse::<usize>().map_err(|_| Malformed::NotANumber {
            message: self.message,
            field: name.to_string(),
            token: shown(token),
        })
    }

    /// The ipc timestamp, host and logger timestamp that end every message; returns the ipc
    /// timestamp. The caller has checked that there are at least three tokens.
    fn trailer(&self) -> Result<f64, Malformed> {
        let n = self.tok.len();
        let ts = self.field(n - 3, "ipc_timestamp")?;
        self.field(n - 1, "logger_timestamp")?;
        Ok(ts)
    }

    /// Three tokens from `i` as a pose, kept bit for bit (no wrapping).
    fn pose_exact(&self, i: usize, names: [&str; 3]) -> Result<Pose2, Malformed> {
        Ok(Pose2 { x: self.field(i, names[0])?, y: self.field(i + 1, names[1])?, phi: self.field(i + 2, names[2])? })
    }

    /// Three tokens from `i` as a pose with wrapped heading.
    fn pose(&self, i: usize, names: [&str; 3]) -> Result<Pose2, Malformed> {
        let p = self.pose_exact(i, names)?;
        Ok(Pose2::new(p.x, p.y, p.phi))
    }
}

/// The keyword of a known message as a `'static` name.
fn keyword(word: &str) -> Option<&'static str> {
    const KNOWN: [&str; 8] = ["PARAM", "ODOM", "FLASER", "RLASER", "ROBOTLASER1", "TRUEPOS", MSG_FRAME, MSG_LASER_INFO];
    KNOWN.into_iter().find(|k| *k == word)
}

impl<R: BufRead> LogReader<R> {
    /// A reader over `input`; `source` names it in errors (a path, or e.g. `"<memory>"`).
    pub fn new(input: R, source: impl Into<PathBuf>, options: LogOptions) -> Self {
        LogReader {
            input,
            path: source.into(),
            options,
            line_no: 0,
            buf: Vec::new(),
            params: BTreeMap::new(),
            skipped: 0,
            ignored: 0,
            done: false,
            prev_pose_odom: None,
            pending: None,
            recorded: None,
            laser_info: None,
            truth: None,
            velocity_sum: ([0.0; 2], 0),
            ready: None,
            deferred_error: None,
        }
    }

    /// Malformed lines (and incomplete recorded frames) dropped so far under
    /// [`LogOptions::skip_malformed`].
    #[must_use]
    pub fn skipped(&self) -> usize {
        self.skipped
    }

    /// Well-formed lines of messages this reader does not use (`SYNC`, `NMEA-GGA`, ...) so far.
    #[must_use]
    pub fn ignored(&self) -> usize {
        self.ignored
    }

    /// The `PARAM name value` pairs read so far (the last value of a repeated name wins).
    #[must_use]
    pub fn params(&self) -> &BTreeMap<String, String> {
        &self.params
    }

    /// The name errors give for the input.
    #[must_use]
    pub fn source(&self) -> &Path {
        &self.path
    }

    /// The options in use.
    #[must_use]
    pub fn options(&self) -> &LogOptions {
        &self.options
    }

    fn malformed(&self, line: usize, kind: Malformed) -> LogError {
        LogError::Malformed { path: self.path.clone(), line, kind }
    }

    /// Reads the next line into `self.buf`; `Ok(None)` at the end, else whether it ended with a
    /// newline.
    fn read_line(&mut self) -> std::io::Result<Option<bool>> {
        self.buf.clear();
        let n = self.input.read_until(b'\n', &mut self.buf)?;
        if n == 0 {
            return Ok(None);
        }
        self.line_no += 1;
        let terminated = self.buf.last() == Some(&b'\n');
        Ok(Some(terminated))
    }

    /// Turns a finished group of laser lines into a record.
    fn finish_pending(&mut self, p: Pending) -> LogRecord {
        let odometry = match self.prev_pose_odom {
            None => OdometryIncrement::zero(p.timestamp),
            Some(prev) => {
                let delta = prev.between(p.pose_odom);
                OdometryIncrement {
                    timestamp: p.timestamp,
                    delta,
                    covariance: self.options.odometry_noise.covariance(delta),
                }
            }
        };
        self.prev_pose_odom = Some(p.pose_odom);
        LogRecord {
            frame: SensorFrame {
                timestamp: p.timestamp,
                odometry,
                scans: ScanSet { timestamp: p.timestamp, scans: p.scans },
                bumper: false,
            },
            line: p.line,
            pose_odom: p.pose_odom,
            ground_truth: p.truth,
            velocity: p.velocity,
        }
    }

    fn finish_recorded(&mut self, r: Recorded) -> LogRecord {
        self.prev_pose_odom = Some(r.pose_odom);
        LogRecord { frame: r.frame, line: r.line, pose_odom: r.pose_odom, ground_truth: r.truth, velocity: None }
    }

    /// Adds one laser line of a real log to the current group; returns the previous group when
    /// this line starts a new one.
    fn push_laser(&mut self, timestamp: f64, pose_odom: Pose2, scan: LaserScan) -> Option<LogRecord> {
        if let Some(p) = self.pending.as_mut() {
            if p.timestamp == timestamp {
                p.scans.push(scan);
                return None;
            }
        }
        let (sum, n) = std::mem::take(&mut self.velocity_sum);
        let velocity = (n > 0).then(|| sum.map(|v| v / n as f64));
        let new =
            Pending { line: self.line_no, timestamp, pose_odom, scans: vec![scan], truth: self.truth.take(), velocity };
        let old = self.pending.replace(new);
        old.map(|p| self.finish_pending(p))
    }

    /// Parses one line and advances the state; returns a finished record, if any.
    fn process_line(&mut self, text: &str) -> Result<Option<LogRecord>, Malformed> {
        let tok: Vec<&str> = text.split_ascii_whitespace().collect();
        let Some(first) = tok.first() else {
            return Ok(None);
        };
        if first.starts_with('#') {
            return Ok(None);
        }
        let Some(message) = keyword(first) else {
            self.ignored += 1;
            return Ok(None);
        };
        let t = Tokens { message, tok };
        match message {
            "PARAM" => {
                if t.tok.len() < 3 {
                    return Err(Malformed::TooFewTokens { message, at_least: 3, found: t.tok.len() });
                }
                self.params.insert(t.tok[1].to_string(), t.tok[2].to_string());
                Ok(None)
            }
            "ODOM" => {
                t.expect_len(10)?;
                t.pose(1, ["x", "y", "theta"])?;
                let (tv, rv) = (t.field(4, "tv")?, t.field(5, "rv")?);
                t.field(6, "accel")?;
                t.trailer()?;
                let (sum, n) = &mut self.velocity_sum;
                *sum = [sum[0] + tv, sum[1] + rv];
                *n += 1;
                Ok(None)
            }
            "TRUEPOS" => {
                t.expect_len(10)?;
                let truth = t.pose_exact(1, ["true_x", "true_y", "true_theta"])?;
                t.pose_exact(4, ["odom_x", "odom_y", "odom_theta"])?;
                t.trailer()?;
                self.truth = Some(truth);
                Ok(None)
            }
            "FLASER" | "RLASER" => {
                if self.recorded.is_some() {
                    return Err(Malformed::Frame(format!("{message} inside a recorded frame")));
                }
                let (timestamp, pose_odom, scan) = self.parse_flaser(&t)?;
                Ok(self.push_laser(timestamp, pose_odom, scan))
            }
            "ROBOTLASER1" => self.robotlaser(&t),
            MSG_FRAME => self.frame_header(&t),
            MSG_LASER_INFO => {
                t.expect_len(14)?;
                let robot_from_sensor = t.pose_exact(1, ["sensor_x", "sensor_y", "sensor_phi"])?;
                let f = |i: usize, name: &str| t.field(i, name);
                let info = LaserInfo {
                    robot_from_sensor,
                    angle_min: f(4, "angle_min")?,
                    angle_increment: f(5, "angle_increment")?,
                    range_min: f(6, "range_min")?,
                    range_max: f(7, "range_max")?,
                    sigma_range: f(8, "sigma_range")?,
                    sigma_bearing: f(9, "sigma_bearing")?,
                    no_return: f(10, "no_return")?,
                    timestamp: t.trailer()?,
                };
                if self.recorded.is_none() {
                    return Err(Malformed::Frame(format!("{MSG_LASER_INFO} outside a {MSG_FRAME}")));
                }
                if let Some((line, _)) = self.laser_info.replace((self.line_no, info)) {
                    return Err(Malformed::Frame(format!("{MSG_LASER_INFO} of line {line} has no ROBOTLASER1")));
                }
                Ok(None)
            }
            _ => Ok(None),
        }
    }

    /// `FLASER n r_0 … r_{n-1} x y theta odom_x odom_y odom_theta ts host logger_ts`.
    fn parse_flaser(&self, t: &Tokens<'_>) -> Result<(f64, Pose2, LaserScan), Malformed> {
        if t.tok.len() < 2 {
            return Err(Malformed::TooFewTokens { message: t.message, at_least: 11, found: t.tok.len() });
        }
        let n = t.count(1, "num_readings")?;
        t.expect_len(n.saturating_add(11))?;
        let mut raw = Vec::with_capacity(n);
        for i in 0..n {
            raw.push(t.num(2 + i, || format!("range[{i}]"))?);
        }
        let pose_laser = t.pose(2 + n, ["x", "y", "theta"])?;
        let pose_odom = t.pose(5 + n, ["odom_x", "odom_y", "odom_theta"])?;
        let timestamp = t.trailer()?;
        let front = t.message == "FLASER";
        let (offset_key, max_key, nominal_phi) = if front {
            ("robot_frontlaser_offset", "robot_front_laser_max", 0.0)
        } else {
            ("robot_rearlaser_offset", "robot_rear_laser_max", std::f64::consts::PI)
        };
        let robot_from_sensor = self.sensor_pose(pose_odom, pose_laser, offset_key, nominal_phi);
        let threshold = self.options.max_range_threshold.unwrap_or_else(|| {
            self.param_f64(max_key).filter(|m| *m > 0.0).map_or(AUTO_NO_RETURN_M, |m| m.min(AUTO_NO_RETURN_M))
        });
        let (angle_min, angle_increment) = carmen_beam_angles(n);
        let scan = LaserScan {
            timestamp,
            robot_from_sensor,
            angle_min,
            angle_increment,
            range_min: self.options.range_min,
            range_max: threshold,
            sigma_range: self.options.sigma_range,
            sigma_bearing: self.options.sigma_bearing,
            ranges: raw.into_iter().map(|r| (r < threshold).then_some(r)).collect(),
        };
        Ok((timestamp, pose_odom, scan))
    }

    fn param_f64(&self, key: &str) -> Option<f64> {
        self.params.get(key).and_then(|v| v.parse::<f64>().ok()).filter(|v| v.is_finite())
    }

    /// The sensor pose in the robot frame from the laser and odometry poses of one line. The log
    /// rounds poses to 6 decimals, so where the result agrees within 1 mm and 1 mrad with the
    /// `PARAM` offset along the heading (`offset_key`), the exact nominal pose is used instead,
    /// and every scan of the log gets the same sensor pose.
    fn sensor_pose(&self, pose_odom: Pose2, pose_laser: Pose2, offset_key: &str, nominal_phi: f64) -> Pose2 {
        if pose_odom == pose_laser {
            return Pose2::IDENTITY;
        }
        let measured = pose_odom.between(pose_laser);
        let nominal = Pose2::new(self.param_f64(offset_key).unwrap_or(0.0), 0.0, nominal_phi);
        let close = (measured.x - nominal.x).abs() < 1e-3
            && (measured.y - nominal.y).abs() < 1e-3
            && wrap_angle(measured.phi - nominal.phi).abs() < 1e-3;
        if close {
            nominal
        } else {
            measured
        }
    }

    /// `ROBOTLASER1 laser_type start_angle fov resolution max_range accuracy remission_mode
    /// n r_0 … r_{n-1} m rem_0 … rem_{m-1} laser_x laser_y laser_theta robot_x robot_y
    /// robot_theta tv rv forward_safety_dist side_safety_dist turn_axis ts host logger_ts`.
    fn robotlaser(&mut self, t: &Tokens<'_>) -> Result<Option<LogRecord>, Malformed> {
        if t.tok.len() < 9 {
            return Err(Malformed::TooFewTokens { message: t.message, at_least: 24, found: t.tok.len() });
        }
        let n = t.count(8, "num_readings")?;
        let m_at = n.saturating_add(9);
        if t.tok.len() <= m_at {
            return Err(Malformed::TooFewTokens {
                message: t.message,
                at_least: n.saturating_add(24),
                found: t.tok.len(),
            });
        }
        let m = t.count(m_at, "num_remissions")?;
        t.expect_len(n.saturating_add(m).saturating_add(24))?;
        t.field(1, "laser_type")?;
        let start_angle = t.field(2, "start_angle")?;
        t.field(3, "fov")?;
        let resolution = t.field(4, "resolution")?;
        let max_range = t.field(5, "maximum_range")?;
        t.field(6, "accuracy")?;
        t.field(7, "remission_mode")?;
        let mut raw = Vec::with_capacity(n);
        for i in 0..n {
            raw.push(t.num(9 + i, || format!("range[{i}]"))?);
        }
        for i in 0..m {
            t.num(m_at + 1 + i, || format!("remission[{i}]"))?;
        }
        let k = m_at + 1 + m;
        let pose_laser = t.pose_exact(k, ["laser_x", "laser_y", "laser_theta"])?;
        let pose_robot = t.pose_exact(k + 3, ["robot_x", "robot_y", "robot_theta"])?;
        for (i, name) in ["tv", "rv", "forward_safety_dist", "side_safety_dist", "turn_axis"].into_iter().enumerate() {
            t.field(k + 6 + i, name)?;
        }
        let timestamp = t.trailer()?;

        if let Some(rec) = self.recorded.as_mut() {
            // A recorded smartrob frame: the exact parameters come from SMARTROB_LASER.
            let Some((_, info)) = self.laser_info.take() else {
                return Err(Malformed::Frame(format!("ROBOTLASER1 without its {MSG_LASER_INFO} line")));
            };
            if info.timestamp.to_bits() != timestamp.to_bits() {
                return Err(Malformed::Frame(format!(
                    "ROBOTLASER1 timestamp {timestamp:?} differs from its {MSG_LASER_INFO} \
                     timestamp {:?}",
                    info.timestamp
                )));
            }
            rec.frame.scans.scans.push(LaserScan {
                timestamp,
                robot_from_sensor: info.robot_from_sensor,
                angle_min: info.angle_min,
                angle_increment: info.angle_increment,
                range_min: info.range_min,
                range_max: info.range_max,
                sigma_range: info.sigma_range,
                sigma_bearing: info.sigma_bearing,
                ranges: raw.into_iter().map(|r| (r != info.no_return).then_some(r)).collect(),
            });
            if rec.frame.scans.scans.len() == rec.expected_scans {
                let done = self.recorded.take();
                return Ok(done.map(|r| self.finish_recorded(r)));
            }
            return Ok(None);
        }

        let pose_odom = Pose2::new(pose_robot.x, pose_robot.y, pose_robot.phi);
        let pose_laser = Pose2::new(pose_laser.x, pose_laser.y, pose_laser.phi);
        let robot_from_sensor = if pose_odom == pose_laser { Pose2::IDENTITY } else { pose_odom.between(pose_laser) };
        let threshold =
            self.options.max_range_threshold.unwrap_or(if max_range > 0.0 { max_range } else { AUTO_NO_RETURN_M });
        let scan = LaserScan {
            timestamp,
            robot_from_sensor,
            angle_min: start_angle,
            angle_increment: resolution,
            range_min: self.options.range_min,
            range_max: threshold,
            sigma_range: self.options.sigma_range,
            sigma_bearing: self.options.sigma_bearing,
            ranges: raw.into_iter().map(|r| (r < threshold).then_some(r)).collect(),
        };
        Ok(self.push_laser(timestamp, pose_odom, scan))
    }

    /// `SMARTROB_FRAME n_scans frame_ts scans_ts bumper odom_x odom_y odom_theta odometry_ts
    /// dx dy dphi c00 c01 c02 c10 c11 c12 c20 c21 c22 ts host logger_ts`: the start of a recorded
    /// frame. Returns the group of real-log laser lines before it, if any.
    fn frame_header(&mut self, t: &Tokens<'_>) -> Result<Option<LogRecord>, Malformed> {
        t.expect_len(24)?;
        let expected_scans = t.count(1, "n_scans")?;
        let frame_ts = t.field(2, "frame_timestamp")?;
        let scans_ts = t.field(3, "scans_timestamp")?;
        let bumper = match t.tok[4] {
            "0" => false,
            "1" => true,
            other => {
                return Err(Malformed::NotANumber {
                    message: t.message,
                    field: "bumper (0 or 1)".to_string(),
                    token: shown(other),
                })
            }
        };
        let pose_odom = t.pose_exact(5, ["odom_x", "odom_y", "odom_theta"])?;
        let odometry_ts = t.field(8, "odometry_timestamp")?;
        let delta = t.pose_exact(9, ["dx", "dy", "dphi"])?;
        let mut c = [0.0; 9];
        for (i, ci) in c.iter_mut().enumerate() {
            *ci = t.num(12 + i, || format!("covariance[{}][{}]", i / 3, i % 3))?;
        }
        t.trailer()?;
        let frame = SensorFrame {
            timestamp: frame_ts,
            odometry: OdometryIncrement { timestamp: odometry_ts, delta, covariance: Matrix3::from_row_slice(&c) },
            scans: ScanSet { timestamp: scans_ts, scans: Vec::with_capacity(expected_scans.min(16)) },
            bumper,
        };
        let new = Recorded { line: self.line_no, expected_scans, frame, pose_odom, truth: self.truth.take() };
        let stray_info = self.laser_info.take();
        let unfinished = self.recorded.replace(new);
        let before = self.pending.take().map(|p| self.finish_pending(p));
        if unfinished.is_some() || stray_info.is_some() {
            // Under skip_malformed the real-log group before this line still comes out.
            self.ready = before.clone();
        }
        if let Some(old) = unfinished {
            return Err(Malformed::Frame(format!(
                "frame of line {} has {} of its {} scans",
                old.line,
                old.frame.scans.scans.len(),
                old.expected_scans
            )));
        }
        if let Some((line, _)) = stray_info {
            return Err(Malformed::Frame(format!("{MSG_LASER_INFO} of line {line} has no ROBOTLASER1")));
        }
        if expected_scans == 0 {
            let done = self.recorded.take();
            // A frame without scans is complete at once; a pending real-log group (never
            // mixed with recorded frames in practice) comes first.
            if let Some(b) = before {
                self.ready = done.map(|r| self.finish_recorded(r));
                return Ok(Some(b));
            }
            return Ok(done.map(|r| self.finish_recorded(r)));
        }
        Ok(before)
    }

    /// Ends the input: the last group of laser lines, or an error for an unfinished frame.
    fn finish_input(&mut self) -> Option<Result<LogRecord, LogError>> {
        if let Some(p) = self.pending.take() {
            return Some(Ok(self.finish_pending(p)));
        }
        if let Some(r) = self.recorded.take() {
            let kind = Malformed::TruncatedLastLine(Box::new(Malformed::Frame(format!(
                "file ends inside the frame of line {} ({} of {} scans)",
                r.line,
                r.frame.scans.scans.len(),
                r.expected_scans
            ))));
            if self.options.skip_malformed {
                self.skipped += 1;
                return None;
            }
            return Some(Err(self.malformed(self.line_no, kind)));
        }
        None
    }
}

impl<R: BufRead> LogReader<R> {
    /// Ends the iteration with `err`; the frames completed before it come out first.
    fn fail(&mut self, err: LogError) -> Result<LogRecord, LogError> {
        self.done = true;
        if self.ready.is_none() {
            self.ready = self.pending.take().map(|p| self.finish_pending(p));
        }
        match self.ready.take() {
            Some(r) => {
                self.deferred_error = Some(err);
                Ok(r)
            }
            None => Err(err),
        }
    }
}

impl<R: BufRead> Iterator for LogReader<R> {
    type Item = Result<LogRecord, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(r) = self.ready.take() {
            return Some(Ok(r));
        }
        if let Some(err) = self.deferred_error.take() {
            return Some(Err(err));
        }
        if self.done {
            return None;
        }
        loop {
            let terminated = match self.read_line() {
                Ok(Some(terminated)) => terminated,
                Ok(None) => {
                    self.done = true;
                    return self.finish_input();
                }
                Err(source) => {
                    let err = LogError::Read { path: self.path.clone(), line: self.line_no + 1, source };
                    return Some(self.fail(err));
                }
            };
            let buf = std::mem::take(&mut self.buf);
            let result = match std::str::from_utf8(&buf) {
                Ok(text) => self.process_line(text),
                Err(_) => Err(Malformed::InvalidUtf8),
            };
            self.buf = buf;
            match result {
                Ok(Some(record)) => return Some(Ok(record)),
                Ok(None) => {}
                Err(kind) => {
                    let kind = if terminated { kind } else { Malformed::TruncatedLastLine(Box::new(kind)) };
                    if self.options.skip_malformed {
                        self.skipped += 1;
                        if let Some(r) = self.ready.take() {
                            return Some(Ok(r));
                        }
                        continue;
                    }
                    let err = self.malformed(self.line_no, kind);
                    return Some(self.fail(err));
                }
            }
        }
    }
}
