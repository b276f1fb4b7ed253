//! SLAM over a recorded or real laser log (CARMEN): read, extract, predict and update for every
//! scan, keep the trajectory, and draw the map with the scan points at the estimated poses.
//! Entry points: [`LogRunConfig`], [`run_log`], [`LogRun::write`].

use crate::output::{covariance_string, tum_string, write_atomic, MapFile, OutputError};
use crate::render::MapFigure;
use nalgebra::{Matrix3, Point2};
use smartrob_slam::chain::Chain;
use smartrob_slam::extraction::{ExtractionConfig, Extractor};
use smartrob_slam::filter::{Slam, SlamConfig};
use smartrob_slam::log::{open_log, LogError, LogOptions};
use smartrob_slam::map::MapLine;
use smartrob_slam::Pose2;
use std::path::{Path, PathBuf};

/// Settings of a log run.
#[derive(Debug, Clone)]
pub struct LogRunConfig {
    /// Reader settings (noise model for the log's odometry, range noise, malformed-line policy).
    pub log: LogOptions,
    /// Extraction settings.
    pub extraction: ExtractionConfig,
    /// Filter settings.
    pub slam: SlamConfig,
    /// Stop after this many scans (all when `None`).
    pub max_scans: Option<usize>,
}

impl Default for LogRunConfig {
    /// Settings suited to the real logs of `../shared/data` (Intel, ACES, Freiburg 079).
    fn default() -> Self {
        LogRunConfig {
            log: LogOptions::default(),
            extraction: ExtractionConfig::default(),
            slam: SlamConfig::default(),
            max_scans: None,
        }
    }
}

/// The result of a log run.
#[derive(Debug, Clone)]
pub struct LogRun {
    /// The log read.
    pub source: PathBuf,
    /// Settings used.
    pub config: LogRunConfig,
    /// Estimated poses (map frame = the first scan's robot pose), one per scan.
    pub trajectory: Vec<(f64, Pose2)>,
    /// Pose covariances, one per scan.
    pub covariances: Vec<(f64, Matrix3<f64>)>,
    /// Dead-reckoning poses in the map frame.
    pub odometry: Vec<(f64, Pose2)>,
    /// Ground truth in the map frame when the log carries it (a recorded simulation).
    pub ground_truth: Vec<(f64, Pose2)>,
    /// Final map.
    pub lines: Vec<MapLine>,
    /// Final chains.
    pub chains: Vec<Chain>,
    /// Final estimate.
    pub final_pose: (Pose2, Matrix3<f64>),
    /// Scan points at the estimated poses (subsampled), for the figure.
    pub points: Vec<Point2<f64>>,
    /// Malformed lines skipped.
    pub skipped_lines: usize,
    /// Wall-clock seconds.
    pub wall_time: f64,
}

/// Runs the line-feature EKF over a whole log. `progress` gets the number of scans done.
///
/// # Errors
/// A log that cannot be opened, or a malformed line when not skipping them.
pub fn run_log(path: &Path, config: &LogRunConfig, progress: &mut dyn FnMut(usize)) -> Result<LogRun, LogError> {
    let clock = std::time::Instant::now();
    let mut reader = open_log(path, config.log.clone())?;
    let mut extractor = Extractor::new(config.extraction.clone());
    let mut slam = Slam::new(config.slam);
    let mut run = LogRun {
        source: path.to_path_buf(),
        config: config.clone(),
        trajectory: Vec::new(),
        covariances: Vec::new(),
        odometry: Vec::new(),
        ground_truth: Vec::new(),
        lines: Vec::new(),
        chains: Vec::new(),
        final_pose: (Pose2::IDENTITY, Matrix3::zeros()),
        points: Vec::new(),
        skipped_lines: 0,
        wall_time: 0.0,
    };
    let mut odom_start: Option<Pose2> = None;
    let mut truth_start: Option<Pose2> = None;
    let mut n = 0usize;
    for record in reader.by_ref() {
        let record = record?;
        let frame = &record.frame;
        slam.predict(&frame.odometry);
        let extraction = extractor.extract(&frame.scans);
        slam.update(&extraction);
        let t = frame.timestamp;
        let pose = slam.pose();
        run.trajectory.push((t, pose));
        run.covariances.push((t, slam.pose_covariance()));
        let start = *odom_start.get_or_insert(record.pose_odom);
        run.odometry.push((t, start.between(record.pose_odom)));
        if let Some(gt) = record.ground_truth {
            let start = *truth_start.get_or_insert(gt);
            run.ground_truth.push((t, start.between(gt)));
        }
        if n % 5 == 0 {
            run.points.extend(extraction.points.iter().step_by(2).map(|p| pose.transform_point(*p)));
        }
        n += 1;
        progress(n);
        if config.max_scans.is_some_and(|m| n >= m) {
            break;
        }
    }
    run.skipped_lines = reader.skipped();
    run.lines = slam.lines();
    run.chains = slam.chains();
    run.final_pose = (slam.pose(), slam.pose_covariance());
    run.wall_time = clock.elapsed().as_secs_f64();
    Ok(run)
}

impl LogRun {
    /// The map figure in the map frame, with the scan points.
    #[must_use]
    pub fn figure(&self) -> MapFigure {
        let (pose, cov) = self.final_pose;
        MapFigure {
            title: format!(
                "{} — {} EKF, {} scans",
                self.source.file_name().map_or_else(|| "log".into(), |n| n.to_string_lossy()),
                self.config.slam.filter,
                self.trajectory.len()
            ),
            segments: self.lines.iter().map(|l| (l.segment, false)).collect(),
            open_ends: self.chains.iter().flat_map(|c| c.open_ends.iter()).map(|e| (e.point, e.outward)).collect(),
            path: self.trajectory.iter().map(|(_, p)| Point2::new(p.x, p.y)).collect(),
            odometry_path: self.odometry.iter().map(|(_, p)| Point2::new(p.x, p.y)).collect(),
            true_path: self.ground_truth.iter().map(|(_, p)| Point2::new(p.x, p.y)).collect(),
            points: self.points.clone(),
            final_pose: Some((pose, cov.fixed_view::<2, 2>(0, 0).into_owned())),
            notes: vec![format!("{} lines, {} malformed lines skipped", self.lines.len(), self.skipped_lines)],
            ..MapFigure::default()
        }
    }

    /// The `summary.json` document.
    #[must_use]
    pub fn summary_json(&self) -> serde_json::Value {
        serde_json::json!({
            "format": "smartrob-summary",
            "version": 1,
            "source": self.source.display().to_string(),
            "filter": self.config.slam.filter.to_string(),
            "scans": self.trajectory.len(),
            "skipped_lines": self.skipped_lines,
            "wall_time": self.wall_time,
            "scans_per_second": if self.wall_time > 0.0 { self.trajectory.len() as f64 / self.wall_time } else { 0.0 },
            "lines": self.lines.len(),
            "chains": self.chains.len(),
        })
    }

    /// Writes `map.json` (map_to_world null), the TUM trajectories, `summary.json`, `map.svg`.
    ///
    /// # Errors
    /// Any I/O error, naming the file.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, OutputError> {
        std::fs::create_dir_all(dir).map_err(|source| OutputError::Io { path: dir.to_path_buf(), source })?;
        let map = MapFile::new(
            self.config.slam.filter,
            None,
            self.final_pose.0,
            &self.final_pose.1,
            &self.lines,
            &self.chains,
        );
        let mut files: Vec<(&str, String)> = vec![
            ("map.json", map.to_json()),
            ("trajectory.tum", tum_string(&self.trajectory)),
            ("odometry.tum", tum_string(&self.odometry)),
            ("covariance.txt", covariance_string(&self.covariances)),
            ("map.svg", self.figure().to_svg(1000.0)),
            ("summary.json", serde_json::to_string_pretty(&self.summary_json()).expect("serialises") + "\n"),
        ];
        if !self.ground_truth.is_empty() {
            files.push(("ground_truth.tum", tum_string(&self.ground_truth)));
        }
        let mut written = Vec::new();
        for (name, text) in files {
            let path = dir.join(name);
            write_atomic(&path, text.as_bytes())?;
            written.push(path);
        }
        Ok(written)
    }
}
