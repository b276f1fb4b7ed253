//! Tests of the CARMEN reader and writer: each malformed-line case, plain and gzip input, the
//! sensor conventions of the Freiburg logs, the bit-exact record round trip, and the real logs.

use super::*;
use crate::geometry::Pose2;
use crate::sensor::{LaserScan, OdometryIncrement, OdometryNoiseModel, ScanSet, SensorFrame};
use nalgebra::Matrix3;
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};
use std::io::{Cursor, Write as _};
use std::path::{Path, PathBuf};

/// A fresh file path in the system temp dir, unique per process and test.
fn temp_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("smartrob-log-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn reader(text: &str, options: LogOptions) -> LogReader<Cursor<Vec<u8>>> {
    LogReader::new(Cursor::new(text.as_bytes().to_vec()), "test.clf", options)
}

fn read_all(text: &str) -> Result<Vec<LogRecord>, LogError> {
    reader(text, LogOptions::default()).collect()
}

/// An FLASER line with `n` ranges all equal to `range`.
fn flaser(n: usize, range: &str, laser: [f64; 3], odom: [f64; 3], ts: f64) -> String {
    let ranges = vec![range; n].join(" ");
    format!(
        "FLASER {n} {ranges} {} {} {} {} {} {} {ts} nohost 0.1\n",
        laser[0], laser[1], laser[2], odom[0], odom[1], odom[2]
    )
}

fn simple_flaser(ts: f64, x: f64) -> String {
    flaser(180, "1.50", [x, 0.0, 0.0], [x, 0.0, 0.0], ts)
}

/// The malformed error of reading `text`, with its line.
fn malformed(text: &str) -> (usize, Malformed, String) {
    let err = read_all(text).expect_err("log should be rejected");
    let message = err.to_string();
    match err {
        LogError::Malformed { line, kind, path } => {
            assert_eq!(path, Path::new("test.clf"));
            (line, kind, message)
        }
        other => panic!("expected a malformed-line error, got {other:?}"),
    }
}

#[test]
fn wrong_token_count_names_file_line_and_counts() {
    // One range missing: 179 ranges where 180 are announced.
    let bad = flaser(179, "1.0", [0.0; 3], [0.0; 3], 2.0).replacen("FLASER 179", "FLASER 180", 1);
    let text = format!("# comment\n{}{bad}", simple_flaser(1.0, 0.0));
    let (line, kind, message) = malformed(&text);
    assert_eq!(line, 3);
    assert_eq!(kind, Malformed::TokenCount { message: "FLASER", expected: 191, found: 190 });
    assert!(message.starts_with("test.clf:3: FLASER line has 190 tokens"), "{message}");

    let (line, kind, _) = malformed("ODOM 0 0 0 0 0 0 1.0 nohost\n");
    assert_eq!(line, 1);
    assert!(matches!(kind, Malformed::TokenCount { message: "ODOM", expected: 10, found: 9 }));

    let (_, kind, _) = malformed("PARAM lonely\n");
    assert!(matches!(kind, Malformed::TooFewTokens { message: "PARAM", .. }));

    let (_, kind, _) = malformed("FLASER\n");
    assert!(matches!(kind, Malformed::TooFewTokens { message: "FLASER", .. }));
}

#[test]
fn non_number_is_reported_with_its_field() {
    let text = flaser(180, "1.0", [0.0; 3], [0.0; 3], 1.0).replacen(" 1.0 ", " 1.0x ", 1);
    let (line, kind, message) = malformed(&text);
    assert_eq!(line, 1);
    assert_eq!(kind, Malformed::NotANumber { message: "FLASER", field: "range[0]".into(), token: "1.0x".into() });
    assert!(message.contains("range[0]") && message.contains("1.0x"), "{message}");

    let (_, kind, _) = malformed("ODOM 0 zero 0 0 0 0 1.0 nohost 0\n");
    assert!(matches!(kind, Malformed::NotANumber { ref field, .. } if field == "y"));

    let (_, kind, _) = malformed("FLASER many 1.0\n");
    assert!(matches!(kind, Malformed::NotANumber { ref field, .. } if field == "num_readings"));

    let (_, kind, _) = malformed("FLASER -3 1.0\n");
    assert!(matches!(kind, Malformed::NotANumber { ref field, .. } if field == "num_readings"));
}

#[test]
fn nan_and_infinity_are_rejected() {
    for token in ["nan", "NaN", "inf", "-inf"] {
        let text = flaser(180, "1.0", [0.0; 3], [0.0; 3], 1.0).replacen(" 1.0 ", &format!(" {token} "), 1);
        let (_, kind, _) = malformed(&text);
        assert!(matches!(kind, Malformed::NotFinite { ref field, .. } if field == "range[0]"), "{token}: {kind:?}");
    }
    let (_, kind, _) = malformed(&simple_flaser(1.0, 0.0).replacen(" 1 nohost", " NaN nohost", 1));
    assert!(matches!(kind, Malformed::NotFinite { ref field, .. } if field == "ipc_timestamp"));
}

#[test]
fn truncated_last_line_is_reported() {
    let full = simple_flaser(2.0, 0.1);
    let cut = &full[..full.len() / 2];
    let text = format!("{}{cut}", simple_flaser(1.0, 0.0));
    let (line, kind, message) = malformed(&text);
    assert_eq!(line, 2);
    assert!(matches!(kind, Malformed::TruncatedLastLine(_)), "{kind:?}");
    assert!(message.contains("truncated"), "{message}");

    // A complete last line without its newline is fine.
    let text = format!("{}{}", simple_flaser(1.0, 0.0), simple_flaser(2.0, 0.1).trim_end());
    assert_eq!(read_all(&text).expect("complete lines").len(), 2);
}

#[test]
fn invalid_utf8_is_malformed_not_a_panic() {
    let mut bytes = simple_flaser(1.0, 0.0).into_bytes();
    bytes.extend_from_slice(b"FLASER \xff\xfe\n");
    let err = LogReader::new(Cursor::new(bytes), "bin.clf", LogOptions::default())
        .collect::<Result<Vec<_>, _>>()
        .expect_err("invalid utf-8");
    assert_eq!(err.line(), Some(2));
    assert_eq!(err.malformed(), Some(&Malformed::InvalidUtf8));
}

#[test]
fn skip_malformed_drops_and_counts_bad_lines() {
    let text = [
        simple_flaser(1.0, 0.0),
        "ODOM 0 0 0 0 0 0 1.0 nohost\n".to_string(),
        simple_flaser(2.0, 0.1).replacen(" 1.50 ", " nan ", 1),
        simple_flaser(3.0, 0.2),
        "FLASER 3 1 2\n".to_string(),
        simple_flaser(4.0, 0.3),
        "SYNC tag 1.0 nohost 0\n".to_string(),
        simple_flaser(5.0, 0.4)[..40].to_string(),
    ]
    .concat();
    let options = LogOptions { skip_malformed: true, ..LogOptions::default() };
    let mut r = reader(&text, options);
    let records: Vec<LogRecord> = r.by_ref().collect::<Result<_, _>>().expect("skipping");
    assert_eq!(r.skipped(), 4);
    assert_eq!(r.ignored(), 1);
    let times: Vec<f64> = records.iter().map(|r| r.frame.timestamp).collect();
    assert_eq!(times, vec![1.0, 3.0, 4.0]);
    assert_eq!(records.iter().map(|r| r.line).collect::<Vec<_>>(), vec![1, 4, 6]);
    // The increment after a skipped scan spans it: from x = 0 to x = 0.2.
    assert!((records[1].frame.odometry.delta.x - 0.2).abs() < 1e-12);

    // Without the flag the same log stops at line 2, and the iterator ends there.
    let mut strict = reader(&text, LogOptions::default());
    assert!(strict.next().expect("first").is_ok());
    assert_eq!(strict.next().expect("second").expect_err("odom").line(), Some(2));
    assert!(strict.next().is_none());
}

#[test]
fn odometry_increments_compound_consecutive_poses() {
    let poses = [[1.0, 2.0, 0.5], [1.3, 2.2, 0.7], [1.3, 2.2, -3.1], [1.0, 2.5, 3.0]];
    let text: String = poses.iter().enumerate().map(|(k, p)| flaser(180, "2.0", *p, *p, 10.0 - k as f64)).collect();
    let records = read_all(&text).expect("valid");
    assert_eq!(records.len(), 4);
    let model = OdometryNoiseModel::default();
    assert_eq!(records[0].frame.odometry, OdometryIncrement::zero(10.0));
    for k in 1..4 {
        let prev = Pose2::new(poses[k - 1][0], poses[k - 1][1], poses[k - 1][2]);
        let cur = Pose2::new(poses[k][0], poses[k][1], poses[k][2]);
        let odo = records[k].frame.odometry;
        assert_eq!(odo.delta, prev.between(cur));
        assert_eq!(odo.covariance, model.covariance(odo.delta));
        assert_eq!(records[k].pose_odom, cur);
        // Timestamps decrease here: accepted in file order.
        assert_eq!(records[k].frame.timestamp, 10.0 - k as f64);
        assert_eq!(odo.timestamp, 10.0 - k as f64);
        // Compounding the increments gives back the pose.
        let back = records[k - 1].pose_odom.compose(odo.delta);
        assert!((back.x - cur.x).abs() < 1e-12 && (back.y - cur.y).abs() < 1e-12);
        assert!(crate::geometry::wrap_angle(back.phi - cur.phi).abs() < 1e-12);
    }
    assert!(records.iter().all(|r| !r.frame.bumper && r.ground_truth.is_none()));
}

#[test]
fn beams_follow_carmen_conventions_and_max_range_is_no_return() {
    let mut ranges: Vec<String> = (0..180).map(|i| format!("{:.2}", 1.0 + i as f64 * 0.01)).collect();
    ranges[3] = "81.83".into();
    ranges[4] = "50.00".into();
    ranges[5] = "49.99".into();
    let text = format!("FLASER 180 {} 0 0 0 0 0 0 7.5 nohost 0\n", ranges.join(" "));
    let records = read_all(&text).expect("valid");
    let scan = &records[0].frame.scans.scans[0];
    assert_eq!(scan.angle_min, -FRAC_PI_2);
    assert!((scan.bearing(179) - 89f64.to_radians()).abs() < 1e-12);
    assert_eq!(scan.ranges[3], None);
    assert_eq!(scan.ranges[4], None);
    assert_eq!(scan.ranges[5], Some(49.99));
    assert_eq!(scan.ranges[0], Some(1.0));
    assert_eq!(scan.robot_from_sensor, Pose2::IDENTITY);
    assert_eq!(scan.sigma_range, DEFAULT_SIGMA_RANGE_M);
    assert_eq!(scan.timestamp, 7.5);
    assert_eq!(records[0].frame.scans.timestamp, 7.5);

    // A PARAM below the automatic threshold and an explicit option both take over.
    let with_param = format!("PARAM robot_front_laser_max 8.0 0 nohost 0\n{text}");
    let scan = read_all(&with_param).expect("valid").remove(0).frame.scans.scans.remove(0);
    assert_eq!(scan.ranges[5], None);
    assert_eq!(scan.ranges[0], Some(1.0));
    let options = LogOptions { max_range_threshold: Some(1.5), ..LogOptions::default() };
    let scan = reader(&text, options).next().expect("one").expect("valid").frame.scans.scans.remove(0);
    assert_eq!(scan.ranges[49], Some(1.49));
    assert_eq!(scan.ranges[50], None);

    let (start, step) = carmen_beam_angles(360);
    assert_eq!((start, step), (-FRAC_PI_2, PI / 360.0));
}

#[test]
fn laser_offset_of_fr079_becomes_the_sensor_pose() {
    // fr079: laser 0.04 m behind the axle, poses rounded to 6 decimals.
    let odom = [-3.034287, 8.291214, -3.120965];
    let laser = [-2.994295, 8.292039, -3.120965];
    let line = flaser(360, "1.00", laser, odom, 1211.520329);
    let with_param = format!("PARAM robot_frontlaser_offset -0.04 0 nohost 0\n{line}");
    let scan = read_all(&with_param).expect("valid").remove(0).frame.scans.scans.remove(0);
    assert_eq!(scan.robot_from_sensor, Pose2::new(-0.04, 0.0, 0.0));
    assert_eq!(scan.angle_increment, PI / 360.0);
    // Without the PARAM the measured offset is used as it is.
    let scan = read_all(&line).expect("valid").remove(0).frame.scans.scans.remove(0);
    assert!((scan.robot_from_sensor.x + 0.04).abs() < 1e-5, "{:?}", scan.robot_from_sensor);
    assert!(scan.robot_from_sensor.y.abs() < 1e-5);
}

#[test]
fn front_and_rear_lines_with_one_timestamp_form_one_frame() {
    let front = flaser(180, "2.0", [0.1, 0.0, 0.0], [0.0; 3], 1.0);
    let rear = flaser(180, "3.0", [-0.1, 0.0, PI], [0.0; 3], 1.0).replacen("FLASER", "RLASER", 1);
    let text = format!("{front}ODOM 0 0 0 0 0 0 1.0 nohost 0\n{rear}{}", simple_flaser(1.2, 0.0));
    let records = read_all(&text).expect("valid");
    assert_eq!(records.len(), 2);
    let scans = &records[0].frame.scans.scans;
    assert_eq!(scans.len(), 2);
    assert_eq!(scans[0].robot_from_sensor, Pose2::new(0.1, 0.0, 0.0));
    assert!((scans[1].robot_from_sensor.x + 0.1).abs() < 1e-12);
    assert_eq!(scans[1].robot_from_sensor.phi, PI);
    assert_eq!(scans[1].ranges[0], Some(3.0));
}

#[test]
fn gzip_and_plain_files_read_the_same() {
    let text: String = (0..20).map(|k| simple_flaser(k as f64 * 0.2, k as f64 * 0.05)).collect();
    let plain = temp_path("plain.clf");
    let gz = temp_path("compressed.log"); // detected by magic bytes, not by the name
    std::fs::write(&plain, &text).expect("write plain");
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(text.as_bytes()).expect("compress");
    std::fs::write(&gz, enc.finish().expect("compress")).expect("write gz");

    let a = read_log(&plain, LogOptions::default()).expect("plain");
    let b = read_log(&gz, LogOptions::default()).expect("gzip");
    assert_eq!(a.len(), 20);
    assert_eq!(a, b);

    let missing = temp_path("does-not-exist.clf");
    let err = open_log(&missing, LogOptions::default()).expect_err("missing");
    assert!(matches!(err, LogError::Open { .. }));
    assert!(err.to_string().contains("does-not-exist.clf"), "{err}");

    // A corrupt gzip stream is a read error with a line number, not a panic.
    let mut bytes = std::fs::read(&gz).expect("gz");
    let len = bytes.len();
    bytes.truncate(len / 2);
    let cut = temp_path("cut.clf.gz");
    std::fs::write(&cut, bytes).expect("write");
    let result: Result<Vec<_>, _> = open_log(&cut, LogOptions::default()).expect("opens").collect();
    let err = result.expect_err("cut gzip");
    assert!(err.line().is_some(), "{err}");
    for p in [plain, gz, cut] {
        let _ = std::fs::remove_file(p);
    }
}

/// A frame as the simulator makes it: front and rear LMS200, 91 beams at 2°.
fn sim_frame(k: usize, pose_odom: Pose2, prev: Pose2) -> SensorFrame {
    let t = 0.1 * k as f64 + 1.0 / 3.0;
    let scan = |robot_from_sensor: Pose2, seed: usize| LaserScan {
        timestamp: t,
        robot_from_sensor,
        angle_min: -FRAC_PI_2,
        angle_increment: 2f64.to_radians(),
        range_min: 0.05,
        range_max: 8.0,
        sigma_range: 0.01,
        sigma_bearing: 0.0,
        ranges: (0..91)
            .map(|i| {
                let v = ((i * 7919 + seed * 104_729 + k * 31) % 1000) as f64 / 117.0;
                (v < 8.0).then_some(v + 1e-9 * i as f64)
            })
            .collect(),
    };
    let delta = prev.between(pose_odom);
    let mut covariance = OdometryNoiseModel::default().covariance(delta);
    covariance[(0, 1)] += 1e-17; // not symmetric on purpose: must survive as written
    SensorFrame {
        timestamp: t,
        odometry: OdometryIncrement { timestamp: t, delta, covariance },
        scans: ScanSet {
            timestamp: t,
            scans: vec![scan(Pose2::new(0.15, 0.0, 0.0), 1), scan(Pose2::new(-0.15, 0.0, PI), 2)],
        },
        bumper: k % 7 == 3,
    }
}

/// Bit-exact equality: `Debug` prints every float in round-trip form, and tells −0.0 from 0.0.
fn assert_bit_exact(a: &LogRecord, frame: &SensorFrame, pose_odom: Pose2, truth: Option<Pose2>) {
    assert_eq!(&a.frame, frame);
    assert_eq!(format!("{:?}", a.frame), format!("{frame:?}"));
    assert_eq!(format!("{:?}", a.pose_odom), format!("{pose_odom:?}"));
    assert_eq!(format!("{:?}", a.ground_truth), format!("{truth:?}"));
}

#[test]
fn recorded_run_replays_bit_for_bit() {
    let mut writer = LogWriter::new(Vec::new());
    let mut recorded = Vec::new();
    let mut prev = Pose2::new(1.0 / 7.0, -2.0 / 3.0, 0.1);
    for k in 0..25 {
        let pose_odom = Pose2::new(prev.x + 0.031 * k as f64, prev.y - 0.017, prev.phi + 0.3);
        let mut frame = sim_frame(k, pose_odom, prev);
        if k == 0 {
            frame.odometry = OdometryIncrement::zero(frame.timestamp);
            frame.odometry.delta.y = -0.0;
        }
        if k == 5 {
            frame.scans.scans.clear(); // a frame without scans
        }
        if k == 6 {
            frame.scans.scans[0].ranges[0] = Some(8.0); // a reading equal to range_max
        }
        let truth = (k % 4 != 1).then(|| Pose2::new(k as f64 * 0.1, 0.5, -0.2 * k as f64));
        writer.write_frame(&frame, pose_odom, truth).expect("write");
        recorded.push((frame, pose_odom, truth));
        prev = pose_odom;
    }
    assert_eq!(writer.frames_written(), 25);
    let bytes = writer.finish().expect("finish");
    let text = String::from_utf8(bytes.clone()).expect("utf-8");
    assert!(text.lines().any(|l| l.starts_with("TRUEPOS ")));
    assert_eq!(text.lines().filter(|l| l.starts_with("ROBOTLASER1 ")).count(), 48);

    let replayed: Vec<LogRecord> =
        LogReader::new(Cursor::new(bytes), "run.clf", LogOptions::default()).collect::<Result<_, _>>().expect("replay");
    assert_eq!(replayed.len(), recorded.len());
    for (a, (frame, pose_odom, truth)) in replayed.iter().zip(&recorded) {
        assert_bit_exact(a, frame, *pose_odom, *truth);
    }
    assert_eq!(replayed[6].frame.scans.scans[0].ranges[0], Some(8.0));
    assert_eq!(
        replayed[7].frame.scans.scans[0].ranges.iter().filter(|r| r.is_none()).count(),
        recorded[7].0.scans.scans[0].ranges.iter().filter(|r| r.is_none()).count()
    );
}

#[test]
fn recorded_run_reads_as_a_plain_carmen_log_without_the_smartrob_lines() {
    // What another CARMEN tool sees: ODOM, TRUEPOS and ROBOTLASER1 only.
    let mut writer = LogWriter::new(Vec::new());
    let mut recorded = Vec::new();
    let mut prev = Pose2::new(0.2, 0.1, -0.3);
    for k in 0..6 {
        let pose_odom = prev.compose(Pose2::new(0.05, 0.01, 0.02));
        let frame = sim_frame(k, pose_odom, prev);
        let truth = Pose2::new(k as f64, 0.0, 0.0);
        writer.write_frame(&frame, pose_odom, Some(truth)).expect("write");
        recorded.push((frame, pose_odom, truth));
        prev = pose_odom;
    }
    let text = String::from_utf8(writer.finish().expect("finish")).expect("utf-8");
    let plain: String = text.lines().filter(|l| !l.starts_with("SMARTROB_")).map(|l| format!("{l}\n")).collect();
    let records = read_all(&plain).expect("plain CARMEN");
    assert_eq!(records.len(), recorded.len());
    for (r, (frame, pose_odom, truth)) in records.iter().zip(&recorded) {
        assert_eq!(r.pose_odom, *pose_odom);
        assert_eq!(r.ground_truth, Some(*truth));
        assert_eq!(r.frame.scans.scans.len(), 2, "front and rear share a timestamp: one frame");
        for (a, b) in r.frame.scans.scans.iter().zip(&frame.scans.scans) {
            assert_eq!(a.ranges, b.ranges, "no-return is written as range_max");
            assert_eq!((a.angle_min, a.angle_increment, a.range_max), (b.angle_min, b.angle_increment, b.range_max));
            let d = a.robot_from_sensor.between(b.robot_from_sensor);
            assert!(d.x.abs() < 1e-12 && d.y.abs() < 1e-12 && d.phi.abs() < 1e-12, "{d:?}");
        }
    }
}

#[test]
fn writer_refuses_non_finite_values_and_writes_nothing() {
    let pose = Pose2::new(0.0, 0.0, 0.0);
    let mut frame = sim_frame(1, pose, pose);
    frame.scans.scans[1].ranges[3] = Some(f64::NAN);
    let mut writer = LogWriter::new(Vec::new());
    let err = writer.write_frame(&frame, pose, None).expect_err("NaN range");
    assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
    assert_eq!(writer.frames_written(), 0);
    let bytes = writer.finish().expect("finish");
    let replayed: Vec<LogRecord> = LogReader::new(Cursor::new(bytes), "empty.clf", LogOptions::default())
        .collect::<Result<_, _>>()
        .expect("header only");
    assert!(replayed.is_empty());
}

#[test]
fn broken_recorded_frames_are_malformed() {
    let pose = Pose2::new(0.5, 0.5, 0.5);
    let mut writer = LogWriter::new(Vec::new());
    for k in 0..3 {
        writer.write_frame(&sim_frame(k, pose, pose), pose, None).expect("write");
    }
    let text = String::from_utf8(writer.finish().expect("finish")).expect("utf-8");
    let lines: Vec<&str> = text.lines().collect();
    let robotlaser: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].starts_with("ROBOTLASER1")).collect();

    // A missing ROBOTLASER1: the next frame header finds the frame incomplete.
    let mut without = lines.clone();
    without.remove(robotlaser[1]);
    let err = read_all(&(without.join("\n") + "\n")).expect_err("incomplete frame");
    assert!(matches!(err.malformed(), Some(Malformed::Frame(_))), "{err}");

    // The file ends inside a frame.
    let cut = lines[..robotlaser[5]].join("\n") + "\n";
    let err = read_all(&cut).expect_err("cut frame");
    assert!(matches!(err.malformed(), Some(Malformed::TruncatedLastLine(_))), "{err}");
    let mut skipping = reader(&cut, LogOptions { skip_malformed: true, ..LogOptions::default() });
    assert_eq!(skipping.by_ref().filter(Result::is_ok).count(), 2);
    assert_eq!(skipping.skipped(), 1);
}

#[test]
#[allow(clippy::approx_constant)] // ACES starts at −1.570796 rad as logged, not −π/2
fn real_logs_read_to_the_end() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    if !data.is_dir() {
        eprintln!("skipping real_logs_read_to_the_end: {} is absent", data.display());
        return;
    }
    // (log, scans, beams, no-return readings, first odometry pose) from the data README.
    let cases = [
        ("intel/intel.clf.gz", 13_631, 180, 68_313, [0.0, 0.0, -0.002458]),
        ("aces/aces.clf.gz", 7_374, 180, 11_139, [-0.000602, 0.012727, -1.570796]),
        ("fr079/fr079.clf.gz", 4_934, 360, 36_881, [-3.034287, 8.291214, -3.120965]),
    ];
    for (file, scans, beams, no_return, first) in cases {
        let mut reader = open_log(&data.join(file), LogOptions::default()).expect("open");
        let mut count = 0usize;
        let mut nones = 0usize;
        let mut backwards = 0usize;
        let mut last_t = f64::NEG_INFINITY;
        for record in reader.by_ref() {
            let record = record.unwrap_or_else(|e| panic!("{file}: {e}"));
            if count == 0 {
                assert_eq!(record.pose_odom, Pose2::new(first[0], first[1], first[2]), "{file}");
            }
            let scans_here = &record.frame.scans.scans;
            assert_eq!(scans_here.len(), 1, "{file} line {}", record.line);
            assert_eq!(scans_here[0].ranges.len(), beams);
            nones += scans_here[0].ranges.iter().filter(|r| r.is_none()).count();
            if record.frame.timestamp < last_t {
                backwards += 1;
            }
            last_t = record.frame.timestamp;
            count += 1;
        }
        assert_eq!(reader.skipped(), 0);
        assert_eq!(count, scans, "{file}: scans");
        assert_eq!(nones, no_return, "{file}: no-return readings");
        if file.starts_with("intel") {
            assert_eq!(backwards, 631, "intel: scans earlier than the previous one");
        }
        if file.starts_with("fr079") {
            assert_eq!(reader.params().get("robot_frontlaser_offset").map(String::as_str), Some("-0.04"));
        }
        eprintln!("{file}: {count} scans, {nones} no-return readings");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Any finite values survive the record round trip bit for bit.
    #[test]
    fn round_trip_is_bit_exact_for_any_finite_values(
        values in proptest::collection::vec(proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL | proptest::num::f64::ZERO, 40),
        ranges in proptest::collection::vec(proptest::option::of(0.0f64..100.0), 0..50),
        bumper in any::<bool>(),
    ) {
        let v = |i: usize| values[i % values.len()];
        let scan = LaserScan {
            timestamp: v(0),
            robot_from_sensor: Pose2 { x: v(1), y: v(2), phi: v(3) },
            angle_min: v(4),
            angle_increment: v(5),
            range_min: v(6),
            range_max: v(7),
            sigma_range: v(8),
            sigma_bearing: v(9),
            ranges: ranges.clone(),
        };
        let frame = SensorFrame {
            timestamp: v(10),
            odometry: OdometryIncrement {
                timestamp: v(11),
                delta: Pose2 { x: v(12), y: v(13), phi: v(14) },
                covariance: Matrix3::from_fn(|i, j| v(15 + 3 * i + j)),
            },
            scans: ScanSet { timestamp: v(24), scans: vec![scan.clone(), LaserScan { timestamp: v(25), ..scan }] },
            bumper,
        };
        let pose_odom = Pose2 { x: v(26) * 1e-300, y: v(27), phi: v(28) };
        let truth = Some(Pose2 { x: v(29), y: v(30), phi: v(31) });
        let mut writer = LogWriter::new(Vec::new());
        // compose() of extreme values may overflow to inf in the laser pose: that is refused.
        if writer.write_frame(&frame, pose_odom, truth).is_ok() {
            let bytes = writer.finish().expect("finish");
            let replayed: Vec<LogRecord> = LogReader::new(Cursor::new(bytes), "p.clf", LogOptions::default())
                .collect::<Result<_, _>>()
                .expect("replay");
            prop_assert_eq!(replayed.len(), 1);
            assert_bit_exact(&replayed[0], &frame, pose_odom, truth);
        }
    }

    /// Arbitrary bytes and mangled lines give errors or records, never a panic.
    #[test]
    fn arbitrary_input_never_panics(
        bytes in proptest::collection::vec(any::<u8>(), 0..400),
        cut in 0usize..400,
        skip in any::<bool>(),
    ) {
        let options = LogOptions { skip_malformed: skip, ..LogOptions::default() };
        let _ = LogReader::new(Cursor::new(bytes), "fuzz", options.clone()).count();
        let mut text = simple_flaser(1.0, 0.0);
        text.push_str("FLASER 3 1 2 3 0 0 0 0 0 0 2.0 h 0\nROBOTLASER1 0 0 0 0 8 0 0 2 1 1 1 5 0 0 0 0 0 0 0 0 0 0 0 3.0 h 0\n");
        let cut = cut.min(text.len());
        let _ = LogReader::new(Cursor::new(text.as_bytes()[..cut].to_vec()), "fuzz", options).count();
    }
}
