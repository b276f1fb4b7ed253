//! The one pipeline from sensor frames to a [`RunRecord`]: odometry preprocessing, the update
//! policy (every frame, or once the robot has moved or turned enough), prediction, extraction,
//! conditioning of the extracted segments, the filter update, and the record (and, with
//! `--steps`, the per-step record). It never knows where the frames come from: the simulator loop
//! ([`crate::pipeline::run`]) and the log loop ([`crate::pipeline::logrun`]) both feed it.
//! Entry points: [`PipelineConfig`], [`Pipeline::process`], [`Pipeline::finish`].

use crate::output::steps::StepsHeader;
use crate::output::OutputError;
use crate::pipeline::calibration::RangeOffsetCalibration;
use crate::pipeline::odometry::{OdometryAccumulator, OdometryPreprocessor};
use crate::pipeline::record::{Ended, RunRecord, Source, UpdateRecord};
use crate::pipeline::recorder::StepRecorder;
use crate::policy::explorer::ExplorerStats;
use nalgebra::{Matrix2, Point2};
use smartrob_slam::extraction::{ExtractionConfig, Extractor};
use smartrob_slam::features::Extraction;
use smartrob_slam::filter::{Slam, SlamConfig, UpdateReport};
use smartrob_slam::scanmatch::{ReferenceScan, ScanMatchConfig};
use smartrob_slam::{OdometryIncrement, OdometryNoiseModel, Pose2, ScanSet, SensorFrame};
use std::path::Path;

/// When the filter is updated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateSpacing {
    /// With every frame, predicting with each frame's own odometry increment and covariance.
    EveryFrame,
    /// Once the robot has moved `distance` metres or turned `angle` radians since the last update
    /// (odometry), and at the first frame; the increments in between are compounded into one,
    /// whose covariance is `noise` of the compounded increment.
    Motion {
        /// Metres.
        distance: f64,
        /// Radians.
        angle: f64,
        /// Odometry noise model applied to the compounded increment.
        noise: OdometryNoiseModel,
    },
}

/// Conditioning of the extracted segments before the update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditioning {
    /// Segments with fewer supporting points are dropped.
    pub min_points: usize,
    /// Standard deviations (α in radians, r in metres) added in quadrature to every segment's
    /// covariance (the model error of real walls).
    pub sigma_floor: [f64; 2],
}

/// Settings of the pipeline.
#[derive(Debug, Clone)]
pub struct PipelineConfig {
    /// Extraction settings.
    pub extraction: ExtractionConfig,
    /// Filter settings.
    pub slam: SlamConfig,
    /// When to update.
    pub spacing: UpdateSpacing,
    /// Conditioning of the extracted segments, if any.
    pub conditioning: Option<Conditioning>,
    /// Odometry preprocessing (latency, self-calibration), if any.
    pub odometry: Option<OdometryPreprocessor>,
    /// With [`UpdateSpacing::EveryFrame`]: this model's covariance of each increment is added to
    /// the frame's own covariance (the systematic errors and slip that a source's random-error
    /// covariance does not describe). Ignored with [`UpdateSpacing::Motion`], which has its own.
    pub extra_odometry_noise: Option<OdometryNoiseModel>,
    /// Online calibration of the scanners' range offsets, with this gain per update, if any
    /// ([`RangeOffsetCalibration`]).
    pub range_calibration: Option<f64>,
    /// With a range calibration: whether its offsets are first estimated from the first frame
    /// alone, before the first update ([`RangeOffsetCalibration::bootstrap`]; true wherever a
    /// calibration is set up by [`crate::pipeline::run::SensorCompensation::pipeline`]).
    pub range_bootstrap: bool,
    /// Keep scan points at the estimated poses (every third update, every second point) for the
    /// figure.
    pub keep_scan_points: bool,
    /// Scan matching against the last update's scan, if any ([`smartrob_slam::scanmatch`]): at
    /// an update its motion, fused with the odometry's increment, is the prediction's (the
    /// odometry's where a match is refused); between updates a frame's pose is the last
    /// estimate ⊕ the matched motion since (with [`UpdateSpacing::Motion`]).
    pub scan_matching: Option<ScanMatchConfig>,
}

/// What the frame source knows about a frame besides its sensor data.
#[derive(Debug, Clone, Copy, Default)]
pub struct FrameTruth {
    /// Dead-reckoning pose in the map frame.
    pub odometry: Pose2,
    /// True pose in the map frame, where known.
    pub truth: Option<Pose2>,
}

/// The figure's scan points come from every this many updates.
const POINT_EVERY: usize = 3;

/// The pipeline: owns the extractor and the filter, fills the record.
#[derive(Debug)]
pub struct Pipeline {
    config: PipelineConfig,
    extractor: Extractor,
    slam: Slam,
    extraction: Extraction,
    report: UpdateReport,
    pending: OdometryAccumulator,
    calibration: Option<RangeOffsetCalibration>,
    record: RunRecord,
    steps: Option<StepRecorder>,
    first_time: Option<f64>,
    last_time: f64,
    /// The last update's scan, for scan matching.
    reference: Option<ReferenceScan>,
    /// The extraction of a frame between updates (scan matching only).
    between: Extraction,
}

impl Pipeline {
    /// A pipeline that fills a record named `name` from `source` (its source-specific parts are
    /// finished by [`Pipeline::finish`]). With `steps`, it also writes the per-step record there,
    /// with `header`.
    ///
    /// # Errors
    /// The steps file cannot be created.
    pub fn new(
        config: PipelineConfig,
        name: &str,
        source: Source,
        steps: Option<(&Path, StepsHeader)>,
    ) -> Result<Self, OutputError> {
        let steps = match steps {
            Some((path, header)) => Some(StepRecorder::create(path, header, config.slam.chain)?),
            None => None,
        };
        let filter = config.slam.filter;
        let calibration = config.range_calibration.map(RangeOffsetCalibration::new);
        Ok(Pipeline {
            extractor: Extractor::new(config.extraction.clone()),
            slam: Slam::new(config.slam),
            config,
            extraction: Extraction::default(),
            report: UpdateReport::default(),
            pending: OdometryAccumulator::default(),
            calibration,
            record: RunRecord {
                name: name.to_string(),
                source,
                filter,
                ended: Ended::EndOfLog,
                duration: 0.0,
                wall_time: 0.0,
                frames: 0,
                trajectory: Vec::new(),
                covariances: Vec::new(),
                ground_truth: Vec::new(),
                odometry: Vec::new(),
                updates: Vec::new(),
                lines: Vec::new(),
                chains: Vec::new(),
                final_pose: (Pose2::IDENTITY, nalgebra::Matrix3::zeros()),
                last_scan: Vec::new(),
                points: Vec::new(),
                explorer: ExplorerStats::default(),
                verdict: None,
            },
            steps,
            first_time: None,
            last_time: 0.0,
            reference: None,
            between: Extraction::default(),
        })
    }

    /// The filter (its estimate and map after the last frame).
    #[must_use]
    pub fn slam(&self) -> &Slam {
        &self.slam
    }

    /// The scanners' range offsets learnt so far, metres per scan index (empty without
    /// [`PipelineConfig::range_calibration`] or before its first update).
    #[must_use]
    pub fn range_offsets(&self) -> &[f64] {
        self.calibration.as_ref().map_or(&[], RangeOffsetCalibration::offsets)
    }

    /// The last update's extraction.
    #[must_use]
    pub fn extraction(&self) -> &Extraction {
        &self.extraction
    }

    /// The last update's report.
    #[must_use]
    pub fn report(&self) -> &UpdateReport {
        &self.report
    }

    /// The learnt systematic heading error of the odometry preprocessing (zero without one).
    #[must_use]
    pub fn calibration(&self) -> [f64; 2] {
        self.config.odometry.as_ref().map_or([0.0; 2], OdometryPreprocessor::calibration)
    }

    /// The record so far.
    #[must_use]
    pub fn record(&self) -> &RunRecord {
        &self.record
    }

    /// Notes what the explorer does after the last update, for the per-step record.
    ///
    /// # Errors
    /// Writing the per-step record failed.
    pub fn note_explorer(&mut self, mode: &'static str, goal: Option<Point2<f64>>) -> Result<(), OutputError> {
        match &mut self.steps {
            Some(steps) => steps.note_explorer(mode, goal),
            None => Ok(()),
        }
    }

    /// Whether the per-step record is being written.
    #[must_use]
    pub fn records_steps(&self) -> bool {
        self.steps.is_some()
    }

    /// Builds the last step's chains in the per-step record with the explorer's side coverage
    /// (the chains the explorer sees) instead of from the map lines alone.
    ///
    /// # Errors
    /// Writing the per-step record failed.
    pub fn note_sides(&mut self, sides: &smartrob_slam::chain::SideCoverage) -> Result<(), OutputError> {
        match &mut self.steps {
            Some(steps) => steps.note_sides(sides),
            None => Ok(()),
        }
    }

    /// Processes one frame: preprocesses its odometry, predicts, and when an update is due
    /// extracts, conditions and updates. Records the frame's estimate. Returns whether the filter
    /// was updated.
    ///
    /// # Errors
    /// Writing the per-step record failed.
    pub fn process(&mut self, frame: &SensorFrame, known: FrameTruth) -> Result<bool, OutputError> {
        let t = frame.timestamp;
        let n = self.record.frames;
        let odo = &frame.odometry;
        let delta = match &mut self.config.odometry {
            Some(pre) => pre.apply(t, odo.delta),
            None => odo.delta,
        };
        let due = match self.config.spacing {
            UpdateSpacing::EveryFrame => true,
            UpdateSpacing::Motion { distance, angle, .. } => {
                self.pending.add(delta, &odo.covariance);
                let (moved, turned) = self.pending.motion();
                n == 0 || moved >= distance || turned >= angle
            }
        };
        let (pose, covariance) = if due {
            if self.record.updates.is_empty() && self.config.range_bootstrap {
                if let Some(calibration) = &mut self.calibration {
                    let (extractor, conditioning) = (&mut self.extractor, self.config.conditioning);
                    calibration.bootstrap(&frame.scans, &self.config.slam, &mut |scans, extraction| {
                        extract_conditioned(extractor, conditioning, scans, extraction);
                    });
                }
            }
            let corrected = self.calibration.as_ref().map(|c| c.correct(&frame.scans));
            let scans = corrected.as_ref().unwrap_or(&frame.scans);
            extract_conditioned(&mut self.extractor, self.config.conditioning, scans, &mut self.extraction);
            let mut motion = match self.config.spacing {
                UpdateSpacing::EveryFrame => {
                    let covariance = match self.config.extra_odometry_noise {
                        Some(model) => odo.covariance + model.covariance(delta),
                        None => odo.covariance,
                    };
                    OdometryIncrement { delta, covariance, ..*odo }
                }
                UpdateSpacing::Motion { noise, .. } => {
                    let pending = self.pending.take();
                    OdometryIncrement {
                        timestamp: t,
                        delta: pending.delta,
                        covariance: noise.covariance(pending.delta),
                    }
                }
            };
            let mut scan_matched = false;
            if let (Some(config), Some(reference)) = (&self.config.scan_matching, &self.reference) {
                if let Some(m) = reference.match_scan(&self.extraction.points, motion.delta, &motion.covariance, config)
                {
                    motion.delta = m.delta;
                    motion.covariance = m.covariance;
                    scan_matched = true;
                }
            }
            self.slam.predict(&motion);
            let predicted = self.slam.pose();
            self.report = self.slam.update(&self.extraction);
            if let Some(config) = &self.config.scan_matching {
                self.reference = Some(ReferenceScan::new(&self.extraction.points, config));
            }
            let pose = self.slam.pose();
            if let (Some(calibration), Some(scans)) = (&mut self.calibration, &corrected) {
                calibration.learn(scans, &self.extraction, &self.report, &self.slam.lines(), pose);
            }
            let correction = predicted.between(pose);
            if let Some(pre) = &mut self.config.odometry {
                pre.learn(correction, self.report.recovered);
            }
            self.record.updates.push(UpdateRecord {
                frame: n,
                timestamp: t,
                observations: self.extraction.segments.len(),
                matched: self.report.num_matched(),
                created: self.report.new_lines.len(),
                recovered: self.report.recovered,
                scan_matched,
                correction,
                lines: self.slam.num_lines(),
            });
            if self.config.keep_scan_points && self.record.updates.len() % POINT_EVERY == 1 {
                self.record.points.extend(self.extraction.points.iter().step_by(2).map(|p| pose.transform_point(*p)));
            }
            if let Some(steps) = &mut self.steps {
                steps.update(t, &self.slam, &self.extraction, &self.report, known)?;
            }
            (pose, self.slam.pose_covariance())
        } else {
            // Between updates: the last estimate ⊕ the odometry since (or its scan-matched
            // motion since).
            let mut pending = self.pending.delta;
            let mut noise = match self.config.spacing {
                UpdateSpacing::Motion { noise, .. } => noise.covariance(pending),
                UpdateSpacing::EveryFrame => nalgebra::Matrix3::zeros(),
            };
            if let (Some(config), Some(reference)) = (&self.config.scan_matching, &self.reference) {
                let corrected = self.calibration.as_ref().map(|c| c.correct(&frame.scans));
                self.extractor.extract_into(corrected.as_ref().unwrap_or(&frame.scans), &mut self.between);
                if let Some(m) = reference.match_scan(&self.between.points, pending, &noise, config) {
                    pending = m.delta;
                    noise = m.covariance;
                }
            }
            let base = self.slam.pose();
            let (j1, j2) = base.compose_jacobians(pending);
            let p = self.slam.pose_covariance();
            (base.compose(pending), j1 * p * j1.transpose() + j2 * noise * j2.transpose())
        };
        self.record.trajectory.push((t, pose));
        self.record.covariances.push((t, covariance));
        self.record.odometry.push((t, known.odometry));
        if let Some(truth) = known.truth {
            self.record.ground_truth.push((t, truth));
        }
        self.first_time.get_or_insert(t);
        self.last_time = t;
        self.record.frames += 1;
        Ok(due)
    }

    /// Ends the run: the final map, the last scan's matched flags, the source's final parts and
    /// how it ended; closes the per-step record.
    ///
    /// # Errors
    /// Writing the per-step record failed.
    pub fn finish(mut self, ended: Ended, source: Source, duration: Option<f64>) -> Result<RunRecord, OutputError> {
        let mut matched = vec![false; self.extraction.segments.len()];
        for o in &self.report.observations {
            if o.matched.is_some() {
                if let Some(flag) = matched.get_mut(o.index) {
                    *flag = true;
                }
            }
        }
        self.record.last_scan = self
            .extraction
            .points
            .iter()
            .zip(&self.extraction.point_segment)
            .map(|(p, seg)| (*p, seg.is_some_and(|i| matched.get(i).copied().unwrap_or(false))))
            .collect();
        self.record.lines = self.slam.lines();
        self.record.chains = self.slam.chains();
        self.record.final_pose = (self.slam.pose(), self.slam.pose_covariance());
        self.record.ended = ended;
        self.record.source = source;
        self.record.duration = duration.unwrap_or_else(|| self.first_time.map_or(0.0, |t0| self.last_time - t0));
        if let Some(steps) = self.steps.take() {
            steps.finish(&self.slam)?;
        }
        Ok(self.record)
    }
}

/// Drops the segments with too few points and adds the model-error floor to the covariance of
/// the others.
/// `scans` extracted into `out`, then conditioned where `conditioning` says: the segments an
/// update sees.
pub(crate) fn extract_conditioned(
    extractor: &mut Extractor,
    conditioning: Option<Conditioning>,
    scans: &ScanSet,
    out: &mut Extraction,
) {
    extractor.extract_into(scans, out);
    if let Some(c) = conditioning {
        condition(out, c);
    }
}

pub(crate) fn condition(extraction: &mut Extraction, conditioning: Conditioning) {
    let [sa, sr] = conditioning.sigma_floor;
    let floor = Matrix2::new(sa * sa, 0.0, 0.0, sr * sr);
    let keep: Vec<bool> = extraction.segments.iter().map(|s| s.num_points >= conditioning.min_points).collect();
    retain_segments(extraction, &keep);
    for s in &mut extraction.segments {
        s.covariance += floor;
    }
}

/// Keeps the segments whose `keep` entry is true, renumbering the corners and point labels.
fn retain_segments(extraction: &mut Extraction, keep: &[bool]) {
    if keep.iter().all(|&k| k) {
        return;
    }
    let mut renumber = vec![None; keep.len()];
    let mut next = 0;
    for (i, &k) in keep.iter().enumerate() {
        if k {
            renumber[i] = Some(next);
            next += 1;
        }
    }
    let mut i = 0;
    extraction.segments.retain(|_| {
        i += 1;
        keep.get(i - 1).copied().unwrap_or(true)
    });
    extraction.corners.retain_mut(|c| {
        match (renumber.get(c.first).copied().flatten(), renumber.get(c.second).copied().flatten()) {
            (Some(a), Some(b)) => {
                c.first = a;
                c.second = b;
                true
            }
            _ => false,
        }
    });
    for label in &mut extraction.point_segment {
        *label = label.and_then(|s| renumber.get(s).copied().flatten());
    }
}
