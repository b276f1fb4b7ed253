//! The per-step record `steps.jsonl.gz`, version 2 (schema in README and DESIGN.md):
//! gzip-compressed JSON lines, a [`StepsHeader`] then one [`StepRecord`] per SLAM step. Entry
//! points: [`StepsWriter`] (writes a run's record atomically), [`read_steps`] (reads version 1
//! or 2 back, naming the line of any error), [`replay_changes`] (the map lines after replaying
//! the steps' changes from an empty map), [`Correlation::from_covariance`] and
//! [`round4`]/[`round_sig4`]/[`round3`] (the rounding of every number written).
//!
//! Version 2 differs from version 1 in three things: every (α, r) covariance (segments,
//! changes, snapshot lines) is written to 4 significant digits instead of 4 decimals (version 1
//! wrote the typical 1e-6 variances as 0); the scan points are `points_mm`, integer millimetres
//! (version 1: `points_robot`, metres: the same values, a quarter fewer bytes and cheaper to
//! write); and a snapshot's correlation matrix is written as its lower triangle (`lower`),
//! which version 1 never wrote.

use crate::output::OutputError;
use flate2::read::MultiGzDecoder;
use flate2::write::GzEncoder;
use flate2::Compression;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

/// The `format` of the header line.
pub const STEPS_FORMAT: &str = "smartrob-steps";
/// The `version` of the header line that [`StepsWriter`] writes.
pub const STEPS_VERSION: u32 = 2;
/// The oldest `version` that [`read_steps`] reads.
pub const STEPS_OLDEST_VERSION: u32 = 1;
/// The file name in a run folder.
pub const STEPS_FILE: &str = "steps.jsonl.gz";
/// The most particles a step keeps.
pub const MAX_PARTICLES: usize = 100;

/// A number rounded to 4 decimals, as every number of the record is written but points (see
/// [`round3`]) and covariances (see [`round_sig4`]).
#[must_use]
pub fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

/// A number rounded to 4 significant digits, as every covariance is written (pose and (α, r):
/// their entries are often below 1e-4, which 4 decimals would write as 0). Zero and
/// non-finite values are returned unchanged.
#[must_use]
pub fn round_sig4(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(3 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

/// A number rounded to 3 decimals (millimetres), as points are written.
#[must_use]
pub fn round3(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

/// The scan points of a step as integer millimetres (`[[x, y, seg], …]`), metres in memory.
mod points_mm {
    use serde::{Deserialize, Deserializer, Serializer};

    fn mm(v: f64) -> i64 {
        // Finite by construction (scan returns); clamp what is not.
        if v.is_finite() {
            (v * 1e3).round() as i64
        } else {
            0
        }
    }

    pub(super) fn serialize<S: Serializer>(points: &[(f64, f64, i32)], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(points.iter().map(|&(x, y, seg)| (mm(x), mm(y), seg)))
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<(f64, f64, i32)>, D::Error> {
        let raw = Vec::<(i64, i64, i32)>::deserialize(d)?;
        Ok(raw.into_iter().map(|(x, y, seg)| (x as f64 / 1e3, y as f64 / 1e3, seg)).collect())
    }
}

/// A version 1 step line as version 2 reads it: `points_robot` (metres) becomes `points_mm`.
fn upgrade_v1(mut value: serde_json::Value) -> serde_json::Value {
    if let Some(step) = value.as_object_mut() {
        if let Some(points) = step.remove("points_robot") {
            let mm = |v: &serde_json::Value| {
                v.as_f64().map_or(serde_json::Value::Null, |m| ((m * 1e3).round() as i64).into())
            };
            let converted = match points {
                serde_json::Value::Array(list) => serde_json::Value::Array(
                    list.iter()
                        .map(|p| match p.as_array().map(Vec::as_slice) {
                            Some([x, y, seg]) => serde_json::json!([mm(x), mm(y), seg]),
                            _ => p.clone(),
                        })
                        .collect(),
                ),
                other => other,
            };
            step.insert("points_mm".to_string(), converted);
        }
    }
    value
}

/// What produced the record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepsKind {
    /// A simulated exploration (`smartrob explore`).
    Explore,
    /// SLAM over a log (`smartrob slam`).
    Slam,
}

/// Line 1 of the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepsHeader {
    /// Always [`STEPS_FORMAT`].
    pub format: String,
    /// [`STEPS_VERSION`] when written; 1 or 2 when read.
    pub version: u32,
    /// What produced it.
    pub kind: StepsKind,
    /// World name or log file stem.
    pub name: String,
    /// `"full"`, `"simplified"` or `"particle"`.
    pub filter: String,
    /// Seed of a simulated run; `None` for a log.
    pub seed: Option<u64>,
    /// True start pose in the world (x, y, φ); `None` for a real log.
    pub map_to_world: Option<[f64; 3]>,
    /// A full map snapshot every this many steps (and at step 0 and the last step).
    pub snapshot_every: usize,
    /// Every ground-truth edge, map frame; `None` without ground truth.
    pub truth_segments: Option<Vec<[[f64; 2]; 2]>>,
    /// Pillars (x, y, radius), map frame; `None` without ground truth.
    pub truth_circles: Option<Vec<[f64; 3]>>,
    /// The run configuration (free-form object).
    pub config: serde_json::Value,
}

/// One extracted segment of a step, robot frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepSegment {
    /// Normal direction, radians.
    pub alpha: f64,
    /// Distance from the robot, metres.
    pub r: f64,
    /// Covariance of (α, r) as `[a, b, c]` for [[a, b], [b, c]].
    pub cov: [f64; 3],
    /// Endpoints, robot frame.
    pub ends_robot: [[f64; 2]; 2],
    /// Whether it was fused into a map line.
    pub matched: bool,
}

/// What happened to an observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Fused into a map line.
    Matched,
    /// Made a new map line.
    New,
    /// Neither.
    Rejected,
}

/// The association of one observation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepAssociation {
    /// Index into the step's `segments`.
    pub obs: usize,
    /// The map line it was fused into (matched) or created (new).
    pub line: Option<u32>,
    /// NIS against the matched line, or the best NIS seen when rejected (where known).
    pub nis: Option<f64>,
    /// What happened.
    pub outcome: Outcome,
    /// Why it was rejected (`no_candidate`, `outside_gate`, `no_overlap`, `near_miss`,
    /// `not_jointly_compatible`, `short`, `invalid`, `numerical_failure`).
    pub reason: Option<String>,
    /// Gated candidates considered, `[line id, NIS]` (may be empty).
    pub candidates: Vec<(u32, f64)>,
}

/// A kind of map change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChangeOp {
    /// A new line.
    Created,
    /// A line's estimate or extent changed.
    Updated,
    /// `id` was fused into `into` and no longer exists.
    Merged,
    /// `id` was removed.
    Dropped,
}

/// One map change of a step; the state is the line's after the change (dropped: its last state).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepChange {
    /// What happened.
    pub op: ChangeOp,
    /// The line.
    pub id: u32,
    /// The line it was merged into (merged only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub into: Option<u32>,
    /// Normal direction, radians, map frame.
    pub alpha: f64,
    /// Distance from the map origin, metres.
    pub r: f64,
    /// Covariance of (α, r) as `[a, b, c]`.
    pub cov: [f64; 3],
    /// Seen extent, map frame.
    pub segment: [[f64; 2]; 2],
}

/// A chain of map lines.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepChain {
    /// Chain id.
    pub id: u32,
    /// Line ids in chain order.
    pub lines: Vec<u32>,
    /// Whether it is a cycle around a contour.
    pub closed: bool,
    /// Open-end points, map frame.
    pub open_ends: Vec<[f64; 2]>,
}

/// What the explorer is doing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepExplorer {
    /// `stand_still`, `find_wall`, `follow_wall`, `go_to_open_end`, `back_off`,
    /// `waiting_for_the_way_to_clear`, `settling` or `done`.
    pub mode: String,
    /// Where it is heading, map frame, if anywhere.
    pub goal: Option<[f64; 2]>,
}

/// A map line of a snapshot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SnapshotLine {
    /// Line id.
    pub id: u32,
    /// Normal direction, radians.
    pub alpha: f64,
    /// Distance from the map origin, metres.
    pub r: f64,
    /// Covariance of (α, r) as `[a, b, c]`.
    pub cov: [f64; 3],
    /// Seen extent, map frame.
    pub segment: [[f64; 2]; 2],
    /// Observations fused.
    pub observations: u32,
}

/// A state-row label of the correlation matrix: `"x"`, `"y"`, `"phi"` or a line id.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum StateRow {
    /// A line id (two rows per line: α then r).
    Line(u32),
    /// A pose component.
    Pose(String),
}

/// The correlation matrix of the state (x, y, φ, then α and r of every line in id order), in
/// integer percent (−100…100), stored as its lower triangle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Correlation {
    /// Row labels: `"x"`, `"y"`, `"phi"`, then each line id twice (its α row, then its r row).
    pub ids: Vec<StateRow>,
    /// The lower triangle with the diagonal, row by row: entry (i, j), j ≤ i, at i(i+1)/2 + j.
    pub lower: Vec<i8>,
}

impl Correlation {
    /// The correlation matrix of a joint covariance `p` of the pose and the lines `line_ids`
    /// (in the order of `p`'s rows: x, y, φ, then α and r per line): ρᵢⱼ = Pᵢⱼ / √(Pᵢᵢ Pⱼⱼ),
    /// rounded to integer percent. An entry of a row with a variance that is not positive is
    /// 0 (also on the diagonal).
    ///
    /// # Errors
    /// `p` is not square of size 3 + 2 × `line_ids.len()` (names both sizes).
    pub fn from_covariance(p: &nalgebra::DMatrix<f64>, line_ids: &[u32]) -> Result<Correlation, String> {
        let n = 3 + 2 * line_ids.len();
        if p.nrows() != n || p.ncols() != n {
            return Err(format!(
                "a state covariance of {}×{} for {} lines (expected {n}×{n})",
                p.nrows(),
                p.ncols(),
                line_ids.len()
            ));
        }
        let sd: Vec<f64> = (0..n).map(|i| if p[(i, i)] > 0.0 { p[(i, i)].sqrt() } else { 0.0 }).collect();
        let mut lower = Vec::with_capacity(n * (n + 1) / 2);
        for i in 0..n {
            for j in 0..=i {
                let d = sd[i] * sd[j];
                let rho = if d > 0.0 { p[(i, j)] / d } else { 0.0 };
                lower.push(if rho.is_finite() { (100.0 * rho).round().clamp(-100.0, 100.0) as i8 } else { 0 });
            }
        }
        let mut ids =
            vec![StateRow::Pose("x".to_string()), StateRow::Pose("y".to_string()), StateRow::Pose("phi".to_string())];
        for &id in line_ids {
            ids.extend([StateRow::Line(id), StateRow::Line(id)]);
        }
        Ok(Correlation { ids, lower })
    }

    /// The number of state rows.
    #[must_use]
    pub fn size(&self) -> usize {
        self.ids.len()
    }

    /// Entry (i, j) in percent; `None` outside the matrix or the stored triangle.
    #[must_use]
    pub fn get(&self, i: usize, j: usize) -> Option<i8> {
        let (a, b) = if j <= i { (i, j) } else { (j, i) };
        if a >= self.size() {
            return None;
        }
        self.lower.get(a * (a + 1) / 2 + b).copied()
    }
}

/// A full map snapshot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Every map line.
    pub lines: Vec<SnapshotLine>,
    /// Every chain.
    pub chains: Vec<StepChain>,
    /// The state's correlation matrix, where the filter exposes it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corr: Option<Correlation>,
}

/// One SLAM step (lines 2… of the file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Step index, from 0.
    pub step: usize,
    /// Time, seconds.
    pub t: f64,
    /// Estimated pose (x, y, φ), map frame.
    pub pose: [f64; 3],
    /// Pose covariance, row-major.
    pub cov: [f64; 9],
    /// True pose, map frame, where known.
    pub truth: Option<[f64; 3]>,
    /// Dead-reckoning pose, map frame.
    pub odom: [f64; 3],
    /// Pose NEES against the truth.
    pub nees: Option<f64>,
    /// Mean NIS of the matched observations.
    pub nis: Option<f64>,
    /// Every valid scan return `(x, y, seg)`, robot frame, metres; `seg` indexes `segments` or
    /// is −1. Written as `"points_mm": [[x, y, seg], …]` with x, y in integer millimetres
    /// (version 1: `"points_robot"`, metres to 3 decimals).
    #[serde(rename = "points_mm", with = "points_mm")]
    pub points_robot: Vec<(f64, f64, i32)>,
    /// The extracted segments, robot frame.
    pub segments: Vec<StepSegment>,
    /// One association per segment.
    pub associations: Vec<StepAssociation>,
    /// The map changes of the step.
    pub changes: Vec<StepChange>,
    /// The chains, only when they changed since the previous step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chains: Option<Vec<StepChain>>,
    /// The explorer's state (explore runs).
    pub explorer: Option<StepExplorer>,
    /// People (x, y, radius), map frame, truth (explore runs with movers only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub movers: Option<Vec<[f64; 3]>>,
    /// Particles (x, y, φ, weight), map frame, at most [`MAX_PARTICLES`]: every k-th of the
    /// filter's cloud with k = ⌈n / 100⌉, weights renormalised over the kept ones; x, y in mm,
    /// φ in mrad, the weight to 4 significant digits (particle filter only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub particles: Option<Vec<[f64; 4]>>,
    /// A full map snapshot (every `snapshot_every` steps, step 0 and the last step).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub snapshot: Option<Snapshot>,
}

/// Writes `steps.jsonl.gz` through a temporary file renamed by [`StepsWriter::finish`], so an
/// interrupted run leaves no record that looks complete (a writer dropped unfinished removes its
/// temporary file). The pipeline drives it from a worker thread
/// ([`crate::pipeline::recorder::StepRecorder`]).
#[derive(Debug)]
pub struct StepsWriter {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<GzEncoder<BufWriter<std::fs::File>>>,
    line: Vec<u8>,
}

impl StepsWriter {
    /// Creates the file (and its folder) and writes the header.
    ///
    /// # Errors
    /// Any I/O error, naming the file.
    pub fn create(path: &Path, header: &StepsHeader) -> Result<Self, OutputError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| OutputError::Io { path: dir.to_path_buf(), source })?;
        }
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(format!(".tmp-{}", std::process::id()));
        let tmp = PathBuf::from(tmp);
        let file = std::fs::File::create(&tmp).map_err(|source| OutputError::Io { path: tmp.clone(), source })?;
        let mut writer = StepsWriter {
            path: path.to_path_buf(),
            tmp,
            out: Some(GzEncoder::new(BufWriter::with_capacity(1 << 16, file), Compression::fast())),
            line: Vec::with_capacity(1 << 14),
        };
        writer.write_line(header)?;
        Ok(writer)
    }

    fn write_line<T: Serialize>(&mut self, value: &T) -> Result<(), OutputError> {
        self.line.clear();
        serde_json::to_writer(&mut self.line, value).expect("a step record always serialises");
        self.line.push(b'\n');
        let out = self.out.as_mut().expect("an unfinished writer has its stream");
        out.write_all(&self.line).map_err(|source| OutputError::Io { path: self.tmp.clone(), source })
    }

    /// Appends one step.
    ///
    /// # Errors
    /// Any I/O error, naming the file.
    pub fn write_step(&mut self, step: &StepRecord) -> Result<(), OutputError> {
        self.write_line(step)
    }

    /// Ends the gzip stream and gives the file its name (no `fsync`, as
    /// [`crate::output::write_atomic`]); returns the path.
    ///
    /// # Errors
    /// Any I/O error, naming the file.
    pub fn finish(mut self) -> Result<PathBuf, OutputError> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| OutputError::Io { path, source }
        };
        let out = self.out.take().expect("an unfinished writer has its stream");
        let buffered = out.finish().map_err(io(&self.tmp))?;
        buffered.into_inner().map_err(|e| OutputError::Io { path: self.tmp.clone(), source: e.into_error() })?;
        std::fs::rename(&self.tmp, &self.path).map_err(io(&self.path))?;
        Ok(std::mem::take(&mut self.path))
    }
}

impl Drop for StepsWriter {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Reads a `steps.jsonl.gz` (or an uncompressed `.jsonl`) of version 1 or 2: the header and
/// every step (a version 1 file reads the same, with its coarser covariances).
///
/// # Errors
/// I/O and gzip errors, a header of another format or version, or a line that is not a step
/// record, each naming the file and the 1-based line.
pub fn read_steps(path: &Path) -> Result<(StepsHeader, Vec<StepRecord>), OutputError> {
    let file = std::fs::File::open(path).map_err(|source| OutputError::Io { path: path.to_path_buf(), source })?;
    let mut magic = [0u8; 2];
    let gzip = {
        use std::io::Read as _;
        let mut probe =
            std::fs::File::open(path).map_err(|source| OutputError::Io { path: path.to_path_buf(), source })?;
        probe.read(&mut magic).map_err(|source| OutputError::Io { path: path.to_path_buf(), source })? == 2
            && magic == [0x1f, 0x8b]
    };
    let reader: Box<dyn BufRead> = if gzip {
        Box::new(BufReader::new(MultiGzDecoder::new(BufReader::new(file))))
    } else {
        Box::new(BufReader::new(file))
    };
    let malformed = |line: usize, what: String| OutputError::Malformed { path: path.to_path_buf(), line, what };
    let mut header: Option<StepsHeader> = None;
    let mut steps = Vec::new();
    for (i, text) in reader.lines().enumerate() {
        let n = i + 1;
        let text = text.map_err(|e| malformed(n, format!("cannot read: {e}")))?;
        if text.trim().is_empty() {
            continue;
        }
        match &header {
            None => {
                let h: StepsHeader =
                    serde_json::from_str(&text).map_err(|e| malformed(n, format!("not a steps header: {e}")))?;
                if h.format != STEPS_FORMAT || !(STEPS_OLDEST_VERSION..=STEPS_VERSION).contains(&h.version) {
                    return Err(malformed(
                        n,
                        format!(
                            "format {:?} version {} (expected {STEPS_FORMAT:?} version {STEPS_OLDEST_VERSION} to {STEPS_VERSION})",
                            h.format, h.version
                        ),
                    ));
                }
                header = Some(h);
            }
            Some(h) => {
                let s: StepRecord = if h.version == 1 {
                    serde_json::from_str(&text)
                        .map(upgrade_v1)
                        .and_then(serde_json::from_value)
                        .map_err(|e| malformed(n, format!("not a step record: {e}")))?
                } else {
                    serde_json::from_str(&text).map_err(|e| malformed(n, format!("not a step record: {e}")))?
                };
                steps.push(s);
            }
        }
    }
    let header = header.ok_or_else(|| malformed(1, "empty file: no header".to_string()))?;
    Ok((header, steps))
}

/// The map lines after replaying every step's `changes` from an empty map, by id: `created`,
/// `updated` and `merged` set a line's (α, r, covariance, segment); `merged` and `dropped` then
/// remove `id`. The result equals the final map's lines (rounded as the record rounds).
#[must_use]
pub fn replay_changes(steps: &[StepRecord]) -> BTreeMap<u32, StepChange> {
    let mut lines = BTreeMap::new();
    for change in steps.iter().flat_map(|s| &s.changes) {
        match change.op {
            ChangeOp::Created | ChangeOp::Updated => {
                lines.insert(change.id, change.clone());
            }
            ChangeOp::Merged | ChangeOp::Dropped => {
                lines.remove(&change.id);
            }
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_significant_digits_keep_small_variances() {
        assert_eq!(round_sig4(1.234567e-6), 1.235e-6);
        assert_eq!(round_sig4(3.0e-7), 3.0e-7);
        assert!((round_sig4(2.718_281_8e-9) / 2.718e-9 - 1.0).abs() < 1e-12);
        assert_eq!(round4(3.0e-7), 0.0, "4 decimals would lose it");
        assert_eq!(round_sig4(-0.012345), -0.01235);
        assert_eq!(round_sig4(123456.0), 123500.0);
        assert_eq!(round_sig4(0.0), 0.0);
    }

    fn header() -> StepsHeader {
        StepsHeader {
            format: STEPS_FORMAT.to_string(),
            version: STEPS_VERSION,
            kind: StepsKind::Explore,
            name: "box".to_string(),
            filter: "full".to_string(),
            seed: Some(3),
            map_to_world: Some([1.0, 2.0, 0.5]),
            snapshot_every: 50,
            truth_segments: Some(vec![[[0.0, 0.0], [4.0, 0.0]]]),
            truth_circles: Some(vec![[1.0, 1.0, 0.15]]),
            config: serde_json::json!({"max_time": 10.0}),
        }
    }

    fn change(op: ChangeOp, id: u32, into: Option<u32>, r: f64) -> StepChange {
        StepChange { op, id, into, alpha: 1.25, r, cov: [1e-4, 0.0, 2e-4], segment: [[0.0, r], [1.0, r]] }
    }

    fn step(k: usize, changes: Vec<StepChange>) -> StepRecord {
        StepRecord {
            step: k,
            t: 0.2 * k as f64,
            pose: [0.1, 0.2, -0.3],
            cov: [1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 1e-5],
            truth: (k % 2 == 0).then_some([0.1, 0.2, -0.3]),
            odom: [0.1, 0.2, -0.31],
            nees: Some(1.2),
            nis: None,
            points_robot: vec![(1.0, 0.5, 0), (2.0, -1.0, -1)],
            segments: vec![StepSegment {
                alpha: 0.1,
                r: 1.0,
                cov: [1e-4, 1e-5, 1e-4],
                ends_robot: [[1.0, 0.0], [1.0, 1.0]],
                matched: true,
            }],
            associations: vec![StepAssociation {
                obs: 0,
                line: Some(2),
                nis: Some(0.8),
                outcome: Outcome::Matched,
                reason: None,
                candidates: vec![(2, 0.8), (5, 7.1)],
            }],
            changes,
            chains: (k == 0)
                .then(|| vec![StepChain { id: 0, lines: vec![0, 1], closed: false, open_ends: vec![[1.0, 2.0]] }]),
            explorer: Some(StepExplorer { mode: "follow_wall".to_string(), goal: None }),
            movers: None,
            particles: None,
            snapshot: (k == 0).then(|| Snapshot {
                lines: vec![],
                chains: vec![],
                corr: Some(Correlation {
                    ids: vec![StateRow::Pose("x".to_string()), StateRow::Line(4)],
                    lower: vec![100, -3, 100],
                }),
            }),
        }
    }

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("smartrob-steps-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("steps.jsonl.gz")
    }

    #[test]
    fn round_trip_and_replay() {
        let path = temp("round-trip");
        let steps = vec![
            step(0, vec![change(ChangeOp::Created, 0, None, 1.0), change(ChangeOp::Created, 1, None, 2.0)]),
            step(1, vec![change(ChangeOp::Updated, 0, None, 1.1), change(ChangeOp::Created, 2, None, 3.0)]),
            step(2, vec![change(ChangeOp::Merged, 2, Some(0), 3.0), change(ChangeOp::Updated, 0, None, 1.2)]),
            step(3, vec![change(ChangeOp::Dropped, 1, None, 2.0)]),
        ];
        let mut w = StepsWriter::create(&path, &header()).unwrap();
        for s in &steps {
            w.write_step(s).unwrap();
        }
        assert_eq!(w.finish().unwrap(), path);
        let (h, back) = read_steps(&path).unwrap();
        assert_eq!(h, header());
        assert_eq!(back, steps);
        let text = {
            use std::io::Read as _;
            let mut s = String::new();
            MultiGzDecoder::new(std::fs::File::open(&path).unwrap()).read_to_string(&mut s).unwrap();
            s
        };
        let second: serde_json::Value = serde_json::from_str(text.lines().nth(1).unwrap()).unwrap();
        assert!(second.get("chains").is_some() && second.get("snapshot").is_some(), "{second}");
        let third: serde_json::Value = serde_json::from_str(text.lines().nth(2).unwrap()).unwrap();
        assert!(third.get("chains").is_none() && third.get("movers").is_none(), "absent keys: {third}");
        assert!(third["truth"].is_null() && third["nis"].is_null(), "null keys: {third}");
        assert_eq!(second["points_mm"][1], serde_json::json!([2000, -1000, -1]), "points in integer mm");
        assert!(second.get("points_robot").is_none());
        let map = replay_changes(&back);
        assert_eq!(map.keys().copied().collect::<Vec<_>>(), vec![0]);
        assert_eq!(map[&0].r, 1.2);
        let names: Vec<_> =
            std::fs::read_dir(path.parent().unwrap()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "no temporary left: {names:?}");
    }

    #[test]
    fn errors_name_the_line() {
        let path = temp("errors").with_extension("");
        let good_header = serde_json::to_string(&header()).unwrap();
        std::fs::write(&path, format!("{good_header}\n{{\"step\": 0}}\n")).unwrap();
        let err = read_steps(&path).unwrap_err().to_string();
        assert!(err.contains(":2:") && err.contains("not a step record"), "{err}");
        std::fs::write(&path, "{\"format\": \"smartrob-map\", \"version\": 1}\n").unwrap();
        let err = read_steps(&path).unwrap_err().to_string();
        assert!(err.contains(":1:") && err.contains("steps header"), "{err}");
        let other = serde_json::to_string(&StepsHeader { version: STEPS_VERSION + 1, ..header() }).unwrap();
        std::fs::write(&path, format!("{other}\n")).unwrap();
        let err = read_steps(&path).unwrap_err().to_string();
        assert!(err.contains(":1:") && err.contains(&format!("version {}", STEPS_VERSION + 1)), "{err}");
        std::fs::write(&path, "").unwrap();
        assert!(read_steps(&path).unwrap_err().to_string().contains("no header"));
        // A truncated gzip stream is an error naming the line, not a panic.
        let gz = temp("truncated");
        let mut w = StepsWriter::create(&gz, &header()).unwrap();
        for k in 0..200 {
            w.write_step(&step(k, vec![])).unwrap();
        }
        w.finish().unwrap();
        let bytes = std::fs::read(&gz).unwrap();
        std::fs::write(&gz, &bytes[..bytes.len() / 2]).unwrap();
        let err = read_steps(&gz).unwrap_err().to_string();
        assert!(err.contains("steps.jsonl.gz:"), "{err}");
        let err = read_steps(Path::new("/no/such/steps.jsonl.gz")).unwrap_err().to_string();
        assert!(err.contains("/no/such/steps.jsonl.gz"), "{err}");
    }

    #[test]
    fn version_1_files_still_read() {
        let path = temp("version-1").with_extension("");
        let v1 = serde_json::to_string(&StepsHeader { version: 1, ..header() }).unwrap();
        let v2 = step(1, vec![change(ChangeOp::Created, 0, None, 1.0)]);
        let mut record = serde_json::to_value(&v2).unwrap();
        // Version 1 wrote covariances to 4 decimals, points in metres, never a correlation matrix.
        record["changes"][0]["cov"] = serde_json::json!([0.0001, 0.0, 0.0002]);
        let points = record.as_object_mut().unwrap().remove("points_mm").unwrap();
        assert_eq!(points, serde_json::json!([[1000, 500, 0], [2000, -1000, -1]]));
        record["points_robot"] = serde_json::json!([[1.0, 0.5, 0], [2.0, -1.0, -1]]);
        std::fs::write(&path, format!("{v1}\n{record}\n")).unwrap();
        let (h, steps) = read_steps(&path).unwrap();
        assert_eq!((h.version, steps.len()), (1, 1));
        assert_eq!(steps[0], v2, "a version 1 line reads as the version 2 record");
    }

    #[test]
    fn correlation_of_a_known_covariance() {
        // x, y, φ and one line (α, r): σ = 0.1, 0.2, 0.01, 0.001, 0.002.
        let sd = [0.1, 0.2, 0.01, 0.001, 0.002];
        let rho = |i: usize, j: usize| match (i.min(j), i.max(j)) {
            (a, b) if a == b => 1.0,
            (0, 1) => 0.5,
            (2, 3) => -0.254,
            (3, 4) => 0.996,
            _ => 0.0,
        };
        let p = nalgebra::DMatrix::from_fn(5, 5, |i, j| rho(i, j) * sd[i] * sd[j]);
        let c = Correlation::from_covariance(&p, &[7]).unwrap();
        assert_eq!(c.ids.len(), 5);
        assert_eq!(c.ids[3], StateRow::Line(7));
        assert_eq!(c.ids[4], StateRow::Line(7));
        assert_eq!(c.lower.len(), 15, "the lower triangle of 5 × 5 with the diagonal");
        for i in 0..5 {
            for j in 0..5 {
                let want = (100.0 * rho(i, j)).round() as i8;
                assert_eq!(c.get(i, j), Some(want), "({i}, {j})");
            }
        }
        assert_eq!(c.get(5, 0), None);
        // A row without variance is 0, diagonal included; a wrong size is an error.
        let mut q = p.clone();
        q[(1, 1)] = 0.0;
        let c = Correlation::from_covariance(&q, &[7]).unwrap();
        assert_eq!((c.get(1, 1), c.get(1, 0), c.get(0, 0)), (Some(0), Some(0), Some(100)));
        let err = Correlation::from_covariance(&p, &[7, 8]).unwrap_err();
        assert!(err.contains("5×5") && err.contains("7×7"), "{err}");
    }

    #[test]
    fn rounding() {
        assert_eq!(round4(1.234_56), 1.2346);
        assert_eq!(round3(-0.000_4), -0.0);
        assert_eq!(round3(2.0006), 2.001);
    }
}
