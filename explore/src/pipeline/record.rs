//! The run record: what one pass of the [`crate::pipeline::process::Pipeline`] over a stream of
//! sensor frames holds at the end, whatever the frames came from (the simulator with the explorer
//! closing the loop, or a log) — trajectory, covariances, odometry, ground truth where there is
//! one, one entry per filter update, the final map — and its verdict against the ground truth.
//! One [`RunRecord::summary`], one [`RunRecord::figure`] and one [`RunRecord::write`] serve every
//! run kind. Entry points: [`RunRecord`], [`Source`], [`Ended`], [`Verdict`], [`verdict`].

use crate::evaluation::metrics::{
    ate_rmse, evaluate_map, nees_summary, GroundTruth, MapMetrics, MapSegment, NeesSummary,
};
use crate::output::render::MapFigure;
use crate::output::{covariance_string, tum_string, write_files, MapFile, OutputError};
use crate::policy::explorer::{EndReason, ExplorerStats};
use nalgebra::{Matrix3, Point2};
use serde::{Deserialize, Serialize, Serializer};
use smartrob_sim::World;
use smartrob_slam::chain::Chain;
use smartrob_slam::filter::FilterKind;
use smartrob_slam::map::MapLine;
use smartrob_slam::Pose2;
use std::path::{Path, PathBuf};

/// How a run ended (the `ended` field of `summary.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// The explorer ended a simulated run.
    Explorer(EndReason),
    /// Every frame of the log was processed.
    EndOfLog,
    /// The frame limit ([`crate::pipeline::logrun::LogRunConfig::max_scans`]) was reached.
    FrameLimit,
}

impl PartialEq<EndReason> for Ended {
    fn eq(&self, other: &EndReason) -> bool {
        *self == Ended::Explorer(*other)
    }
}

impl std::fmt::Display for Ended {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Ended::Explorer(reason) => reason.fmt(f),
            Ended::EndOfLog => f.write_str("end_of_log"),
            Ended::FrameLimit => f.write_str("frame_limit"),
        }
    }
}

impl Serialize for Ended {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

/// Where the frames of a run came from, with what only that source knows.
#[derive(Debug, Clone)]
pub enum Source {
    /// A simulated exploration.
    Simulated {
        /// Seed of every random draw.
        seed: u64,
        /// True start pose: the map frame in the world.
        map_to_world: Pose2,
        /// The world's true edges and pillars (world frame).
        truth: GroundTruth,
        /// True distance driven, metres.
        distance: f64,
    },
    /// A CARMEN log.
    Log {
        /// The log file.
        path: PathBuf,
        /// Malformed lines skipped.
        skipped_lines: usize,
        /// The learnt systematic heading error of the odometry (rad per metre, rad per radian).
        odometry_calibration: [f64; 2],
        /// The seed of a filter that draws samples (the particle filter); `None` for the EKFs.
        seed: Option<u64>,
    },
}

/// What one filter update did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct UpdateRecord {
    /// Index of the frame (0-based, in stream order).
    pub frame: usize,
    /// Its timestamp, seconds.
    pub timestamp: f64,
    /// Extracted segments given to the filter.
    pub observations: usize,
    /// Segments fused into map lines.
    pub matched: usize,
    /// Lines created.
    pub created: usize,
    /// Whether the update recovered from an odometry failure.
    pub recovered: bool,
    /// Whether its motion came from scan matching ([`crate::pipeline::process::PipelineConfig::scan_matching`]).
    #[serde(skip)]
    pub scan_matched: bool,
    /// The correction of the update: the predicted pose to the updated one, in the predicted
    /// pose's frame.
    #[serde(skip)]
    pub correction: Pose2,
    /// Map lines after the update.
    pub lines: usize,
}

/// The measured verdict of a run against its ground truth, serialised as the `metrics` of
/// `summary.json` and printed by `smartrob eval`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Verdict {
    /// Map accuracy.
    #[serde(flatten)]
    pub map: MapMetrics,
    /// ATE RMSE, metres.
    pub ate_rmse: Option<f64>,
    /// Pose NEES with its 95% bounds.
    pub nees: Option<NeesSummary>,
}

impl Verdict {
    /// The pose-consistency sentence of the end-of-run message: the share of steps inside the
    /// per-step 95% χ²(3) bounds first (about 95% for a consistent filter), then the mean.
    #[must_use]
    pub fn nees_sentence(&self) -> String {
        match self.nees {
            // No ground truth, or a run too short for any step to have a positive-definite
            // pose covariance (a robot that stood still from its exactly known start).
            None => "pose NEES n/a (no step with a true pose and a positive-definite covariance)".to_string(),
            Some(n) => format!(
                "{:.0}% of steps inside the per-step 95% NEES bounds (a consistent filter has about 95%; far fewer means an overconfident one); mean NEES {:.2} (3 for a consistent filter)",
                100.0 * n.fraction_inside,
                n.mean
            ),
        }
    }
}

/// Computes the verdict of a run from its parts (all in the map frame but `truth`).
#[must_use]
pub fn verdict(
    truth: &GroundTruth,
    map_to_world: Pose2,
    lines: &[MapSegment],
    trajectory: &[(f64, Pose2)],
    covariances: &[(f64, Matrix3<f64>)],
    ground_truth_map: &[(f64, Pose2)],
) -> Verdict {
    let map = evaluate_map(truth, lines, map_to_world);
    let ate = ate_rmse(trajectory, ground_truth_map).map(|(rmse, _)| rmse);
    let steps: Vec<(Pose2, Matrix3<f64>, Pose2)> = trajectory
        .iter()
        .zip(covariances)
        .zip(ground_truth_map)
        .filter(|(((t, _), (tc, _)), (tg, _))| t == tc && t == tg)
        .map(|(((_, est), (_, cov)), (_, truth))| (*est, *cov, *truth))
        .collect();
    Verdict { map, ate_rmse: ate, nees: nees_summary(&steps) }
}

/// The true edges and pillars of a world, for the metrics.
#[must_use]
///
/// Edges no beam can see (`surface = "glass"`) are left out, so recall counts only what the
/// scanners could have mapped (DESIGN.md's metrics).
pub fn ground_truth(world: &World) -> GroundTruth {
    let edges =
        world.edges().into_iter().zip(world.edges_visible_to_laser()).filter(|(_, v)| *v).map(|(e, _)| e).collect();
    GroundTruth { edges, circles: world.circles.iter().map(|c| (c.center, c.radius)).collect() }
}

/// The map segments of map lines, for the metrics.
#[must_use]
pub fn map_segments(lines: &[MapLine]) -> Vec<MapSegment> {
    lines.iter().map(|l| MapSegment { id: l.id.0, endpoints: l.segment.points() }).collect()
}

/// What a finished run holds, whatever its frames came from.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// World name or log file stem.
    pub name: String,
    /// Where the frames came from.
    pub source: Source,
    /// Filter used.
    pub filter: FilterKind,
    /// How the run ended.
    pub ended: Ended,
    /// Seconds of data processed: simulated time, or the log's time span.
    pub duration: f64,
    /// Wall-clock seconds of the run.
    pub wall_time: f64,
    /// Frames processed.
    pub frames: usize,
    /// Estimated poses (map frame), one per frame.
    pub trajectory: Vec<(f64, Pose2)>,
    /// Pose covariances, one per frame.
    pub covariances: Vec<(f64, Matrix3<f64>)>,
    /// True poses in the map frame, where known.
    pub ground_truth: Vec<(f64, Pose2)>,
    /// Dead-reckoning poses in the map frame.
    pub odometry: Vec<(f64, Pose2)>,
    /// One entry per filter update.
    pub updates: Vec<UpdateRecord>,
    /// Final map lines.
    pub lines: Vec<MapLine>,
    /// Final chains.
    pub chains: Vec<Chain>,
    /// Final pose estimate and covariance.
    pub final_pose: (Pose2, Matrix3<f64>),
    /// The last update's scan points in the robot frame, each with whether its segment matched a
    /// map line.
    pub last_scan: Vec<(Point2<f64>, bool)>,
    /// Scan points at the estimated poses (map frame, subsampled) where the run keeps them (logs,
    /// for the figure).
    pub points: Vec<Point2<f64>>,
    /// Explorer counters (all zero without an explorer).
    pub explorer: ExplorerStats,
    /// Ground-truth verdict (simulated runs).
    pub verdict: Option<Verdict>,
}

/// `summary.json`, version 1.
#[derive(Serialize)]
struct Summary<'a> {
    format: &'static str,
    version: u32,
    kind: &'static str,
    name: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    world: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    source: Option<String>,
    filter: String,
    seed: Option<u64>,
    ended: Ended,
    sim_time: f64,
    wall_time: f64,
    realtime_factor: f64,
    frames: usize,
    frames_per_second: f64,
    steps: usize,
    recoveries: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    distance: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    skipped_lines: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    odometry_calibration: Option<[f64; 2]>,
    lines: usize,
    chains: usize,
    closed_chains: usize,
    open_ends: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    explorer: Option<&'a ExplorerStats>,
    metrics: Option<&'a Verdict>,
}

impl RunRecord {
    /// Seed of a simulated run, or of a log run's particle filter.
    #[must_use]
    pub fn seed(&self) -> Option<u64> {
        match self.source {
            Source::Simulated { seed, .. } => Some(seed),
            Source::Log { seed, .. } => seed,
        }
    }

    /// The true start pose of a simulated run (the map frame in the world).
    #[must_use]
    pub fn map_to_world(&self) -> Option<Pose2> {
        match self.source {
            Source::Simulated { map_to_world, .. } => Some(map_to_world),
            Source::Log { .. } => None,
        }
    }

    /// Seconds of data per wall-clock second.
    #[must_use]
    pub fn realtime_factor(&self) -> f64 {
        if self.wall_time > 0.0 {
            self.duration / self.wall_time
        } else {
            0.0
        }
    }

    /// The `summary.json` document.
    #[must_use]
    pub fn summary(&self) -> String {
        let (kind, world, source, distance, skipped, calibration) = match &self.source {
            Source::Simulated { distance, .. } => {
                ("explore", Some(self.name.as_str()), None, Some(*distance), None, None)
            }
            Source::Log { path, skipped_lines, odometry_calibration, .. } => (
                "slam",
                None,
                Some(path.display().to_string()),
                None,
                Some(*skipped_lines),
                Some(*odometry_calibration),
            ),
        };
        let summary = Summary {
            format: "smartrob-summary",
            version: 1,
            kind,
            name: &self.name,
            world,
            source,
            filter: self.filter.to_string(),
            seed: self.seed(),
            ended: self.ended,
            sim_time: self.duration,
            wall_time: self.wall_time,
            realtime_factor: self.realtime_factor(),
            frames: self.frames,
            frames_per_second: if self.wall_time > 0.0 { self.frames as f64 / self.wall_time } else { 0.0 },
            steps: self.updates.len(),
            recoveries: self.updates.iter().filter(|u| u.recovered).count(),
            distance,
            skipped_lines: skipped,
            odometry_calibration: calibration,
            lines: self.lines.len(),
            chains: self.chains.len(),
            closed_chains: self.chains.iter().filter(|c| c.closed).count(),
            open_ends: self.chains.iter().map(|c| c.open_ends.len()).sum(),
            explorer: matches!(self.source, Source::Simulated { .. }).then_some(&self.explorer),
            metrics: self.verdict.as_ref(),
        };
        serde_json::to_string_pretty(&summary).expect("a summary always serialises") + "\n"
    }

    /// The map figure: a simulated run in the world frame over the true walls and path, a log in
    /// the map frame with the scan points at the estimated poses.
    #[must_use]
    pub fn figure(&self) -> MapFigure {
        let (map_to_world, truth) = match &self.source {
            Source::Simulated { map_to_world, truth, .. } => (*map_to_world, Some(truth)),
            Source::Log { .. } => (Pose2::IDENTITY, None),
        };
        let to_world = |p: Point2<f64>| map_to_world.transform_point(p);
        let path = |poses: &[(f64, Pose2)]| poses.iter().map(|(_, p)| to_world(Point2::new(p.x, p.y))).collect();
        let ghost = |id: u32| self.verdict.as_ref().is_some_and(|v| v.map.lines.iter().any(|l| l.id == id && l.ghost));
        let (pose, cov) = self.final_pose;
        let rot = map_to_world.rotation();
        let world_from_robot = map_to_world.compose(pose);
        let cov_xy = rot * cov.fixed_view::<2, 2>(0, 0).into_owned() * rot.transpose();
        let scan = |matched: bool| {
            self.last_scan
                .iter()
                .filter(|(_, m)| *m == matched)
                .map(|(p, _)| world_from_robot.transform_point(*p))
                .collect()
        };
        let title = match &self.source {
            Source::Simulated { seed, .. } => {
                format!("{} — {} EKF, seed {seed}: {}", self.name, self.filter, self.ended)
            }
            Source::Log { path, .. } => format!(
                "{} — {} EKF, {} scans",
                path.file_name().map_or_else(|| "log".into(), |n| n.to_string_lossy()),
                self.filter,
                self.frames
            ),
        };
        let mut notes = Vec::new();
        if let Some(v) = &self.verdict {
            let m = &v.map;
            notes.push(format!(
                "precision {:.3}  recall {:.3}  ghosts {}  ATE RMSE {}  steps in NEES bounds {}",
                m.precision,
                m.recall,
                m.ghost_segments,
                v.ate_rmse.map_or("n/a".to_string(), |a| format!("{a:.3} m")),
                v.nees
                    .map_or("n/a".to_string(), |n| format!("{:.0}% (95% when consistent)", 100.0 * n.fraction_inside)),
            ));
        }
        match &self.source {
            Source::Simulated { distance, .. } => notes.push(format!(
                "{} lines, {} chains ({} closed), {:.0} s simulated, {distance:.1} m driven",
                self.lines.len(),
                self.chains.len(),
                self.chains.iter().filter(|c| c.closed).count(),
                self.duration,
            )),
            Source::Log { skipped_lines, .. } => notes.push(format!(
                "{} lines, {} filter updates ({} recoveries), {skipped_lines} malformed lines skipped",
                self.lines.len(),
                self.updates.len(),
                self.updates.iter().filter(|s| s.recovered).count(),
            )),
        }
        MapFigure {
            title,
            true_edges: truth.map(|t| t.edges.clone()).unwrap_or_default(),
            true_circles: truth.map(|t| t.circles.clone()).unwrap_or_default(),
            segments: self
                .lines
                .iter()
                .map(|l| ([to_world(l.segment[0]), to_world(l.segment[1])], ghost(l.id.0)))
                .collect(),
            open_ends: self
                .chains
                .iter()
                .flat_map(|c| c.open_ends.iter())
                .map(|e| (to_world(e.point), rot * e.outward))
                .collect(),
            path: path(&self.trajectory),
            true_path: path(&self.ground_truth),
            odometry_path: path(&self.odometry),
            points: self.points.iter().map(|p| to_world(*p)).collect(),
            matched_points: if truth.is_some() { scan(true) } else { Vec::new() },
            unmatched_points: if truth.is_some() { scan(false) } else { Vec::new() },
            final_pose: Some((world_from_robot, cov_xy)),
            notes,
        }
    }

    /// The `map.json` of the run.
    #[must_use]
    pub fn map_file(&self) -> MapFile {
        MapFile::new(self.filter, self.map_to_world(), self.final_pose.0, &self.final_pose.1, &self.lines, &self.chains)
    }

    /// Writes the files of DESIGN.md into `dir`, each atomically: `map.json`, the TUM
    /// trajectories (`ground_truth.tum` where there is ground truth), `covariance.txt` (the
    /// per-step pose covariances that `smartrob eval` needs for NEES), `map.svg`, `summary.json`.
    ///
    /// # Errors
    /// Any I/O error, naming the file.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, OutputError> {
        let width = if matches!(self.source, Source::Log { .. }) { 1000.0 } else { 900.0 };
        let mut files: Vec<(&str, String)> = vec![
            ("map.json", self.map_file().to_json()),
            ("trajectory.tum", tum_string(&self.trajectory)),
            ("odometry.tum", tum_string(&self.odometry)),
        ];
        if !self.ground_truth.is_empty() {
            files.push(("ground_truth.tum", tum_string(&self.ground_truth)));
        }
        files.push(("covariance.txt", covariance_string(&self.covariances)));
        files.push(("map.svg", self.figure().to_svg(width)));
        files.push(("summary.json", self.summary()));
        write_files(dir, &files)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glass_edges_are_not_ground_truth() {
        let text = "[robot]\nx = 1.0\ny = 1.0\n[[walls]]\npoints = [[0, 0], [6, 0], [6, 4], [0, 4]]\nclosed = true\n\
                    [[boxes]]\ncenter = [4.0, 2.0]\nsize = [1.0, 0.5]\nsurface = \"glass\"\n";
        let world = World::from_toml_str(text, "glass.toml").expect("valid world");
        assert_eq!(world.edges().len(), 8, "four walls and four box edges");
        assert_eq!(ground_truth(&world).edges.len(), 4, "the glass box is left out");
    }
}
