//! Builds the per-step record (`steps.jsonl.gz`, [`crate::output::steps`]) from what the pipeline
//! has after each filter update: the extraction, the update report, the map before and after
//! (map changes are the difference of the two by line id), the chains when they change, and the
//! explorer's state. It only reads the filter, so recording never changes a run. The run's
//! thread only copies what it needs (the maps, the extraction, the report, at snapshot steps
//! the joint state covariance, the particle cloud where there is one); turning that into
//! records (rounding, map differences, chains, correlations, particle decimation), serialising
//! and compressing run on a worker thread, so that recording costs the run little wall time.
//! The worker hands every batch back once it has read it, and the run's thread frees it: memory
//! is freed by the thread that allocated it, so the two threads never wait on each other's
//! allocator locks (a free across threads takes the other thread's arena lock: freeing the
//! batches on the worker made 3,018 `futex` calls in a lab_complex run, 23 now). A
//! step's chains are built once, on the worker: with the explorer's side coverage when the
//! explorer sends it after the update ([`StepRecorder::note_sides`]), from the map alone
//! otherwise (a log run).
//! Entry point: [`StepRecorder`].

use crate::output::steps::{
    round3, round4, round_sig4, ChangeOp, Correlation, Outcome, Snapshot, SnapshotLine, StepAssociation, StepChain,
    StepChange, StepExplorer, StepRecord, StepSegment, StepsHeader, StepsWriter, MAX_PARTICLES,
};
use crate::output::OutputError;
use crate::pipeline::process::FrameTruth;
use nalgebra::{DMatrix, Matrix2, Matrix3, Point2, Vector3};
use smartrob_slam::chain::{build_chains_with_sides, Chain, ChainConfig, SideCoverage};
use smartrob_slam::features::Extraction;
use smartrob_slam::filter::{RejectReason, Slam, UpdateReport};
use smartrob_slam::map::{LineId, MapLine};
use smartrob_slam::{wrap_angle, Pose2};
use std::path::Path;
use std::sync::mpsc::{channel, sync_channel, Receiver, Sender, SyncSender};
use std::thread::JoinHandle;

/// Records one [`StepRecord`] per update through a worker thread.
#[derive(Debug)]
pub struct StepRecorder {
    sender: Option<SyncSender<Vec<Message>>>,
    /// Messages not yet handed to the worker (sent [`BATCH`] at a time: one wake-up of the
    /// worker per batch instead of one per message).
    batch: Vec<Message>,
    /// Batches the worker has read, handed back to be freed (and their capacity reused) here.
    returned: Receiver<Vec<Message>>,
    /// Steps of returned batches, filled again by [`StepRecorder::update`] (their lists keep
    /// their allocations: a step copied costs no allocation once the pool is warm).
    #[allow(clippy::vec_box, reason = "the boxes go back into messages: kept, they are not allocated again")]
    spare: Vec<Box<RawStep>>,
    worker: Option<JoinHandle<Result<(), OutputError>>>,
    /// Updates recorded so far.
    steps: usize,
    snapshot_every: usize,
}

/// What the run's thread hands the worker.
#[derive(Debug)]
enum Message {
    /// One update: everything the record of the step is made of.
    Step(Box<RawStep>),
    /// The explorer's state after the last update.
    Explorer(&'static str, Option<Point2<f64>>),
    /// The explorer's side coverage after the last update (which sides of thin walls the scans
    /// have seen): the last step's chains are built with it, as the explorer builds its own.
    Sides(Box<SideCoverage>),
    /// The joint state covariance at the end of the run, for the last step's snapshot.
    Final(Box<DMatrix<f64>>),
}

/// The raw material of one step's record.
#[derive(Debug, Default)]
struct RawStep {
    t: f64,
    pose: Pose2,
    cov: Matrix3<f64>,
    /// The map after the update (the map before it is the previous step's `after`: between
    /// updates the filter's prediction moves only the pose).
    after: Vec<MapLine>,
    links: Vec<(LineId, LineId)>,
    extraction: Extraction,
    report: UpdateReport,
    known: FrameTruth,
    /// The joint state covariance (snapshot steps only).
    state: Option<DMatrix<f64>>,
    /// The particle cloud (particle filter only).
    particles: Vec<(Pose2, f64)>,
}

/// Messages handed to the worker at a time (two per update: the update and the explorer's state).
const BATCH: usize = 32;
/// Batches queued for the worker before the run waits for it (256 updates).
const QUEUE: usize = 16;
/// Steps kept for reuse (more come back only when the worker fell behind).
const SPARE: usize = 2 * BATCH;

fn pose3(p: Pose2) -> [f64; 3] {
    [round4(p.x), round4(p.y), round4(p.phi)]
}

/// An (α, r) covariance as the record writes it: `[a, b, c]`, 4 significant digits.
fn cov2(c: &Matrix2<f64>) -> [f64; 3] {
    [round_sig4(c[(0, 0)]), round_sig4(c[(0, 1)]), round_sig4(c[(1, 1)])]
}

/// The particles as the record writes them: every k-th of the cloud with k = ⌈n / 100⌉ (at
/// most [`MAX_PARTICLES`]), weights renormalised over the kept ones (equal weights when they
/// sum to zero or are not finite), x, y in mm, φ in mrad, weights to 4 significant digits.
pub(crate) fn decimate_particles(cloud: &[(Pose2, f64)]) -> Vec<[f64; 4]> {
    let stride = cloud.len().div_ceil(MAX_PARTICLES).max(1);
    let kept: Vec<&(Pose2, f64)> = cloud.iter().step_by(stride).collect();
    let total: f64 = kept.iter().map(|(_, w)| *w).sum();
    let equal = !(total > 0.0 && total.is_finite());
    kept.iter()
        .map(|(p, w)| {
            let w = if equal { 1.0 / kept.len() as f64 } else { w / total };
            [round3(p.x), round3(p.y), round3(p.phi), round_sig4(w)]
        })
        .collect()
}

fn point(p: Point2<f64>) -> [f64; 2] {
    [round3(p.x), round3(p.y)]
}

fn segment(s: &smartrob_slam::Segment) -> [[f64; 2]; 2] {
    [point(s.start), point(s.end)]
}

/// A line's state as the record writes it.
fn change(op: ChangeOp, line: &MapLine, into: Option<u32>) -> StepChange {
    StepChange {
        op,
        id: line.id.0,
        into,
        alpha: round4(line.line.alpha),
        r: round4(line.line.r),
        cov: cov2(&line.covariance),
        segment: segment(&line.segment),
    }
}

fn same_state(a: &StepChange, b: &StepChange) -> bool {
    a.alpha == b.alpha && a.r == b.r && a.cov == b.cov && a.segment == b.segment
}

/// The chains as the record writes them.
pub(crate) fn step_chains(chains: &[Chain]) -> Vec<StepChain> {
    chains
        .iter()
        .map(|c| StepChain {
            id: c.id,
            lines: c.lines.iter().map(|l| l.0).collect(),
            closed: c.closed,
            open_ends: c.open_ends.iter().map(|e| point(e.point)).collect(),
        })
        .collect()
}

fn reason_name(reason: RejectReason) -> (&'static str, Option<f64>) {
    match reason {
        RejectReason::NoCandidate => ("no_candidate", None),
        RejectReason::OutsideGate { best_nis } => ("outside_gate", Some(best_nis)),
        RejectReason::NoOverlap { best_nis } => ("no_overlap", Some(best_nis)),
        RejectReason::NearMiss { best_nis } => ("near_miss", Some(best_nis)),
        RejectReason::NotJointlyCompatible { best_nis } => ("not_jointly_compatible", Some(best_nis)),
        RejectReason::TooShort => ("short", None),
        RejectReason::InvalidObservation => ("invalid", None),
        RejectReason::NumericalFailure => ("numerical_failure", None),
        _ => ("other", None),
    }
}

/// Pose NEES e·P⁻¹·e (3 degrees of freedom); `None` when P is not positive definite.
fn nees(estimate: Pose2, covariance: &Matrix3<f64>, truth: Pose2) -> Option<f64> {
    let e = Vector3::new(estimate.x - truth.x, estimate.y - truth.y, wrap_angle(estimate.phi - truth.phi));
    let chol = nalgebra::Cholesky::new(*covariance)?;
    let v = e.dot(&chol.solve(&e));
    v.is_finite().then_some(v)
}

/// The mode names of the record for the explorer's display names.
fn mode_key(mode: &str) -> String {
    match mode {
        "standing still" => "stand_still".to_string(),
        "finding a wall" => "find_wall".to_string(),
        "following" => "follow_wall".to_string(),
        "travelling to an open end" => "go_to_open_end".to_string(),
        "backing off" => "back_off".to_string(),
        other => other.replace(' ', "_"),
    }
}

impl StepRecorder {
    /// Creates the file, writes the header and starts the worker; `chain` is the filter's chain
    /// configuration (chains are rebuilt from the maps on the worker).
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create(path: &Path, header: StepsHeader, chain: ChainConfig) -> Result<Self, OutputError> {
        let snapshot_every = header.snapshot_every.max(1);
        let writer = StepsWriter::create(path, &header)?;
        let (sender, receiver) = sync_channel(QUEUE);
        let (give_back, returned) = channel();
        let worker = std::thread::Builder::new()
            .name("steps-recorder".to_string())
            .spawn(move || {
                let worker = Worker {
                    writer,
                    chain,
                    snapshot_every,
                    pending: None,
                    previous_chains: Vec::new(),
                    last_lines: Vec::new(),
                    last_links: Vec::new(),
                    last_state: None,
                };
                worker.run(&receiver, &give_back)
            })
            .map_err(|source| OutputError::Io { path: path.to_path_buf(), source })?;
        Ok(StepRecorder {
            sender: Some(sender),
            batch: Vec::with_capacity(BATCH),
            returned,
            spare: Vec::new(),
            worker: Some(worker),
            steps: 0,
            snapshot_every,
        })
    }

    fn send(&mut self, message: Message) -> Result<(), OutputError> {
        self.batch.push(message);
        if self.batch.len() >= BATCH {
            self.flush()
        } else {
            Ok(())
        }
    }

    fn flush(&mut self) -> Result<(), OutputError> {
        // A batch the worker has read, emptied here (its messages freed on this thread), or a
        // new one.
        let mut next = None;
        while let Ok(mut old) = self.returned.try_recv() {
            for message in old.drain(..) {
                if let Message::Step(raw) = message {
                    if self.spare.len() < SPARE {
                        self.spare.push(raw);
                    }
                }
            }
            next.get_or_insert(old);
        }
        let next = next.unwrap_or_else(|| Vec::with_capacity(BATCH));
        let batch = std::mem::replace(&mut self.batch, next);
        if self.sender.as_ref().is_some_and(|s| s.send(batch).is_ok()) {
            Ok(())
        } else {
            // The worker stopped on an error: report it.
            self.join()
        }
    }

    fn join(&mut self) -> Result<(), OutputError> {
        self.sender = None;
        match self.worker.take() {
            Some(worker) => worker.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
            None => Ok(()),
        }
    }

    /// Notes the explorer's state after the last update.
    ///
    /// # Errors
    /// The worker stopped on an I/O error.
    pub fn note_explorer(&mut self, mode: &'static str, goal: Option<Point2<f64>>) -> Result<(), OutputError> {
        self.send(Message::Explorer(mode, goal))
    }

    /// Builds the last step's chains with the explorer's side coverage after the update (the
    /// chains the explorer sees, like those of `map.json`) instead of from the map lines alone.
    ///
    /// # Errors
    /// The worker stopped on an I/O error.
    pub fn note_sides(&mut self, sides: &SideCoverage) -> Result<(), OutputError> {
        self.send(Message::Sides(Box::new(sides.clone())))
    }

    /// Records one update: `slam` is the filter after it (the map before it is the one the
    /// previous update left, kept by the worker).
    ///
    /// # Errors
    /// The worker stopped on an I/O error.
    pub fn update(
        &mut self,
        t: f64,
        slam: &Slam,
        extraction: &Extraction,
        report: &UpdateReport,
        known: FrameTruth,
    ) -> Result<(), OutputError> {
        let snapshot = self.steps % self.snapshot_every == 0;
        let mut raw = self.spare.pop().unwrap_or_default();
        raw.t = t;
        raw.pose = slam.pose();
        raw.cov = slam.pose_covariance();
        slam.lines_into(&mut raw.after);
        slam.corner_links_into(&mut raw.links);
        raw.extraction.clone_from(extraction);
        raw.report.clone_from(report);
        raw.known = known;
        raw.state = snapshot.then(|| slam.state_covariance());
        raw.particles = slam.particle_cloud();
        self.steps += 1;
        self.send(Message::Step(raw))
    }

    /// Writes the last step, with a snapshot of `slam` (the filter after the last update),
    /// and closes the file.
    ///
    /// # Errors
    /// Writing or closing failed.
    pub fn finish(mut self, slam: &Slam) -> Result<(), OutputError> {
        self.send(Message::Final(Box::new(slam.state_covariance())))?;
        self.flush()?;
        self.join()
    }
}

/// The worker's state.
struct Worker {
    writer: StepsWriter,
    chain: ChainConfig,
    snapshot_every: usize,
    /// The last step's record, its chains not built yet.
    pending: Option<StepRecord>,
    /// The chains of the last step whose chains were built.
    previous_chains: Vec<StepChain>,
    /// The map lines and corner links after the last update (the pending step's).
    last_lines: Vec<MapLine>,
    last_links: Vec<(LineId, LineId)>,
    last_state: Option<DMatrix<f64>>,
}

impl Worker {
    fn run(mut self, receiver: &Receiver<Vec<Message>>, give_back: &Sender<Vec<Message>>) -> Result<(), OutputError> {
        let mut step = 0;
        // The pending record, and whether its chains are built.
        let mut chains_built = false;
        for batch in receiver {
            self.read(&batch, &mut step, &mut chains_built)?;
            // The run's thread frees it; where it has stopped listening, it is freed here.
            let _ = give_back.send(batch);
        }
        if let Some(mut record) = self.pending.take() {
            if !chains_built {
                self.build_chains(&mut record, &SideCoverage::default());
            }
            if record.snapshot.is_none() {
                let state = self.last_state.as_ref();
                record.snapshot = Some(snapshot(&self.last_lines, &self.previous_chains, state));
            }
            self.writer.write_step(&record)?;
        }
        self.writer.finish()?;
        Ok(())
    }

    /// Reads one batch of messages (left to the run's thread to free: what the worker keeps,
    /// it copies).
    fn read(&mut self, batch: &[Message], step: &mut usize, chains_built: &mut bool) -> Result<(), OutputError> {
        for message in batch {
            match message {
                Message::Explorer(mode, goal) => {
                    if let Some(record) = &mut self.pending {
                        record.explorer = Some(StepExplorer { mode: mode_key(mode), goal: goal.map(point) });
                    }
                }
                Message::Sides(sides) => {
                    if !*chains_built {
                        if let Some(mut record) = self.pending.take() {
                            self.build_chains(&mut record, sides);
                            *chains_built = true;
                            self.pending = Some(record);
                        }
                    }
                }
                Message::Step(raw) => {
                    if let Some(mut record) = self.pending.take() {
                        if !*chains_built {
                            self.build_chains(&mut record, &SideCoverage::default());
                        }
                        self.writer.write_step(&record)?;
                    }
                    let before = std::mem::take(&mut self.last_lines);
                    self.pending = Some(self.record(*step, raw, &before));
                    *chains_built = false;
                    self.last_lines = before;
                    self.last_lines.clone_from(&raw.after);
                    self.last_links.clone_from(&raw.links);
                    *step += 1;
                }
                Message::Final(state) => self.last_state = Some((**state).clone()),
            }
        }
        Ok(())
    }

    /// Builds the chains of the pending `record` (the map after its update, with `sides`):
    /// written when they differ from the previous step's, and into its snapshot.
    fn build_chains(&mut self, record: &mut StepRecord, sides: &SideCoverage) {
        let chains = step_chains(&build_chains_with_sides(&self.last_lines, &self.last_links, sides, &self.chain));
        let changed = record.step == 0 || chains != self.previous_chains;
        record.chains = changed.then(|| chains.clone());
        if let Some(snapshot) = &mut record.snapshot {
            snapshot.chains.clone_from(&chains);
        }
        self.previous_chains = chains;
    }

    fn record(&mut self, step: usize, raw: &RawStep, before: &[MapLine]) -> StepRecord {
        let RawStep { t, pose, cov, after, extraction, report, known, state, particles, .. } = raw;
        let (pose, cov, known) = (*pose, *cov, *known);
        // Map changes: the two maps by id (both sorted by id).
        let mut changes = Vec::new();
        let mut i = 0;
        for line in after {
            while i < before.len() && before[i].id < line.id {
                changes.push(removed(&before[i], report));
                i += 1;
            }
            let now = change(ChangeOp::Created, line, None);
            if i < before.len() && before[i].id == line.id {
                let was = change(ChangeOp::Updated, &before[i], None);
                if !same_state(&was, &now) {
                    changes.push(StepChange { op: ChangeOp::Updated, ..now });
                }
                i += 1;
            } else {
                changes.push(now);
            }
        }
        for line in &before[i..] {
            changes.push(removed(line, report));
        }

        let mut matched = vec![false; extraction.segments.len()];
        let mut nis_sum = 0.0;
        let mut nis_count = 0usize;
        let associations = report
            .observations
            .iter()
            .map(|o| {
                if let Some(flag) = matched.get_mut(o.index) {
                    *flag = o.matched.is_some();
                }
                let (outcome, line, nis, reason) = if let Some(id) = o.matched {
                    if let Some(v) = o.nis {
                        nis_sum += v;
                        nis_count += 1;
                    }
                    (Outcome::Matched, Some(id.0), o.nis, None)
                } else if let Some(id) = o.created {
                    (Outcome::New, Some(id.0), None, None)
                } else {
                    let (name, best) = o.rejected.map_or(("other", None), reason_name);
                    (Outcome::Rejected, None, best, Some(name.to_string()))
                };
                let candidates = o.candidates.iter().map(|&(id, nis)| (id.0, round4(nis))).collect();
                StepAssociation { obs: o.index, line, nis: nis.map(round4), outcome, reason, candidates }
            })
            .collect();
        let segments = extraction
            .segments
            .iter()
            .zip(&matched)
            .map(|(s, m)| StepSegment {
                alpha: round4(s.line.alpha),
                r: round4(s.line.r),
                cov: cov2(&s.covariance),
                ends_robot: segment(&s.endpoints),
                matched: *m,
            })
            .collect();
        let points_robot = extraction
            .points
            .iter()
            .zip(&extraction.point_segment)
            .map(|(p, s)| (round3(p.x), round3(p.y), s.map_or(-1, |s| s as i32)))
            .collect();
        // Chains are filled in by `build_chains` once the explorer's side coverage is known.
        let snapshot = (step % self.snapshot_every == 0).then(|| snapshot(after, &[], state.as_ref()));
        StepRecord {
            step,
            t: round4(*t),
            pose: pose3(pose),
            cov: [
                round_sig4(cov[(0, 0)]),
                round_sig4(cov[(0, 1)]),
                round_sig4(cov[(0, 2)]),
                round_sig4(cov[(1, 0)]),
                round_sig4(cov[(1, 1)]),
                round_sig4(cov[(1, 2)]),
                round_sig4(cov[(2, 0)]),
                round_sig4(cov[(2, 1)]),
                round_sig4(cov[(2, 2)]),
            ],
            truth: known.truth.map(pose3),
            odom: pose3(known.odometry),
            nees: known.truth.and_then(|truth| nees(pose, &cov, truth)).map(round4),
            nis: (nis_count > 0).then(|| round4(nis_sum / nis_count as f64)),
            points_robot,
            segments,
            associations,
            changes,
            chains: None,
            explorer: None,
            movers: None,
            particles: (!particles.is_empty()).then(|| decimate_particles(particles)),
            snapshot,
        }
    }
}

/// A full map snapshot, with the correlation matrix of `state` (the joint covariance of the
/// pose and `lines`) where given.
fn snapshot(lines: &[MapLine], chains: &[StepChain], state: Option<&DMatrix<f64>>) -> Snapshot {
    let ids: Vec<u32> = lines.iter().map(|l| l.id.0).collect();
    Snapshot {
        lines: lines
            .iter()
            .map(|l| SnapshotLine {
                id: l.id.0,
                alpha: round4(l.line.alpha),
                r: round4(l.line.r),
                cov: cov2(&l.covariance),
                segment: segment(&l.segment),
                observations: l.observations,
            })
            .collect(),
        chains: chains.to_vec(),
        // The filter's state and its lines come from the same update, so the sizes agree.
        corr: state.and_then(|p| Correlation::from_covariance(p, &ids).ok()),
    }
}

/// The change of a line that no longer exists: merged into another line, or dropped.
fn removed(line: &MapLine, report: &UpdateReport) -> StepChange {
    match report.merged.iter().find(|(_, gone)| *gone == line.id) {
        Some((kept, _)) => change(ChangeOp::Merged, line, Some(kept.0)),
        None => change(ChangeOp::Dropped, line, None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn particles_are_decimated_to_at_most_100_with_renormalised_weights() {
        let cloud: Vec<(Pose2, f64)> = (0..250)
            .map(|i| (Pose2::new(0.001_23 * i as f64, -0.5, 0.000_4 * i as f64), if i % 2 == 0 { 3.0 } else { 1.0 }))
            .collect();
        let kept = decimate_particles(&cloud);
        // k = ⌈250 / 100⌉ = 3: particles 0, 3, …, 249.
        assert_eq!(kept.len(), 84);
        assert_eq!(kept[1][0], 0.004, "x of particle 3 in mm (0.00369 m)");
        assert_eq!(kept[1][2], 0.001, "φ of particle 3 in mrad (0.0012 rad)");
        let sum: f64 = kept.iter().map(|p| p[3]).sum();
        assert!((sum - 1.0).abs() < 1e-3, "kept weights sum to {sum}");
        assert!(kept[0][3] > kept[1][3], "particle 0 (weight 3) outweighs particle 3 (weight 1)");
        let small = decimate_particles(&cloud[..40]);
        assert_eq!(small.len(), 40, "a cloud of at most 100 is kept whole");
        let zero: Vec<(Pose2, f64)> = cloud[..4].iter().map(|(p, _)| (*p, 0.0)).collect();
        assert!(decimate_particles(&zero).iter().all(|p| p[3] == 0.25), "zero weights become equal");
        assert!(decimate_particles(&[]).is_empty());
    }
}
