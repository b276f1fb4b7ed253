//! The replay page: one self-contained HTML file (script, style and data inlined; no network)
//! that plays one run's per-step record or several side by side in synchronised panels. The
//! page is `replay/replay.html`, `replay.css` and `replay.js` (included at compile time) with
//! every run's data as JSON in a `<script type="application/json">` tag. Entry points:
//! [`replay_html`], [`ReplayOptions`], [`run_data`].
//!
//! What the page gets per run: the header (truth edges and pillars in the map frame), per-step
//! columns (time, pose, 3σ ellipse, standard deviations, truth, odometry, NEES, NIS, line count,
//! matched share, explorer mode), the map changes with a ghost flag judged against the truth,
//! snapshots, chains, observations and their association, events, and the scan points.
//!
//! Size: scan points are the bulk. Each step keeps at most `max(60, max_points / steps)` of its
//! points, every k-th by beam order (so both scanners and every class stay represented),
//! packed as little-endian `i16` triples (x cm, y cm, class) in base64. Correlation matrices
//! (their lower triangle in integer percent, packed as `i8` in base64) are kept for evenly
//! spaced snapshots up to `max_corr_values` entries per run, the last one always; the page
//! shows the latest kept one at or before the current step and says which step it is from.
//! Particles (at most 100 per step in the record) are kept as `[x, y, φ, weight]`.
//!
//! A full EKF updates every correlated line a little at every step, and the chains' open ends
//! move with them: a line's update is kept only once the line on the page would be more than
//! `line_tolerance` (1 cm) off the record's (ends and r; α by 1 mrad; variances by 10 %), a
//! chain state only once a chain changed its lines or an open end moved more than
//! `chain_tolerance` (5 cm). Created, merged and dropped lines are always kept, and every
//! snapshot (every 50 steps) carries the exact state, so what the page draws is never more
//! than the tolerance off, and exact at each snapshot.

use crate::output::figures::analysis::{events, GhostJudge};
use crate::output::figures::geometry::Ellipse;
use crate::output::figures::record::{matched_share, point_matched, RunSteps};
use crate::output::steps::{ChangeOp, Outcome, StateRow, StepChain};
use serde_json::{json, Value};

const HTML: &str = include_str!("replay/replay.html");
const CSS: &str = include_str!("replay/replay.css");
const JS: &str = include_str!("replay/replay.js");

/// Size limits of the page.
#[derive(Debug, Clone, Copy)]
pub struct ReplayOptions {
    /// Scan points kept per run (at least 60 per step are always kept).
    pub max_points: usize,
    /// Correlation entries kept per run, over all kept snapshots.
    pub max_corr_values: usize,
    /// A line's update is left out while the line drawn (its last kept state) is within this
    /// many metres of the record's (both ends, and r), and within `tolerance / 10 m` radians
    /// in α and 10 % in each variance; 0 keeps every update that changes anything. Metres
    /// (default 0.01).
    pub line_tolerance: f64,
    /// A chain state is left out while no chain changed its lines or closed, and no open end
    /// moved more than this many metres from the one drawn; 0 keeps every change. Metres
    /// (default 0.05).
    pub chain_tolerance: f64,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions { max_points: 300_000, max_corr_values: 1_500_000, line_tolerance: 0.01, chain_tolerance: 0.05 }
    }
}

/// A line's state as the page draws it: α, r, covariance, segment.
type Shown = (f64, f64, [f64; 3], [[f64; 2]; 2]);

/// Whether the page must carry a line's update from `shown` (its state on the page) to `now`
/// (see [`ReplayOptions::line_tolerance`]).
fn line_moved(shown: &Shown, now: &Shown, tolerance: f64) -> bool {
    let (a0, r0, c0, s0) = shown;
    let (a1, r1, c1, s1) = now;
    let far = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]) > tolerance;
    let var = |x: f64, y: f64| (x - y).abs() > 0.1 * x.abs().max(y.abs());
    far(s0[0], s1[0])
        || far(s0[1], s1[1])
        || (r0 - r1).abs() > tolerance
        || smartrob_slam::wrap_angle(a0 - a1).abs() > tolerance / 10.0
        || var(c0[0], c1[0])
        || var(c0[2], c1[2])
        || (c0[1] - c1[1]).abs() > 0.1 * (c0[0] * c0[2]).abs().sqrt()
}

/// Whether the page must carry a chain state `now` after `shown` (see
/// [`ReplayOptions::chain_tolerance`]).
fn chains_moved(shown: &[StepChain], now: &[StepChain], tolerance: f64) -> bool {
    shown.len() != now.len()
        || shown.iter().zip(now).any(|(a, b)| {
            a.id != b.id
                || a.lines != b.lines
                || a.closed != b.closed
                || a.open_ends.len() != b.open_ends.len()
                || a.open_ends.iter().zip(&b.open_ends).any(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]) > tolerance)
        })
}

fn r4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

/// Rounds to 4 significant digits (covariances span many decades).
fn sig4(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return 0.0;
    }
    let e = v.abs().log10().floor() as i32 - 3;
    let f = 10f64.powi(-e);
    (v * f).round() / f
}

fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        out.push(T[(n >> 18) as usize & 63] as char);
        out.push(T[(n >> 12) as usize & 63] as char);
        out.push(if chunk.len() > 1 { T[(n >> 6) as usize & 63] as char } else { '=' });
        out.push(if chunk.len() > 2 { T[n as usize & 63] as char } else { '=' });
    }
    out
}

fn chains_json(chains: &[StepChain]) -> Value {
    Value::Array(
        chains
            .iter()
            .map(|c| json!({"id": c.id, "lines": c.lines, "closed": c.closed, "open_ends": c.open_ends}))
            .collect(),
    )
}

/// The page's data of one run, and the number of scan points kept.
#[must_use]
pub fn run_data(run: &RunSteps, options: &ReplayOptions) -> (Value, usize) {
    let n = run.steps.len();
    let mut judge = GhostJudge::new(run);
    let evs = events(run, judge.as_mut());
    // Judge again from the start for the per-change flags (the judge caches by line).
    let mut judge = GhostJudge::new(run);
    let has_truth = run.has_truth();

    let mut t = Vec::with_capacity(n);
    let mut step = Vec::with_capacity(n);
    let mut pose = Vec::with_capacity(3 * n);
    let mut ell = Vec::with_capacity(3 * n);
    let mut sd = Vec::with_capacity(3 * n);
    let mut truth = Vec::with_capacity(3 * n);
    let mut odom = Vec::with_capacity(3 * n);
    let mut nees = Vec::with_capacity(n);
    let mut nis = Vec::with_capacity(n);
    let mut nlines = Vec::with_capacity(n);
    let mut share = Vec::with_capacity(n);
    let mut modes: Vec<String> = Vec::new();
    let mut mode = Vec::with_capacity(n);
    let mut changes = Vec::with_capacity(n);
    let mut obs = Vec::with_capacity(n);
    let mut assoc = Vec::with_capacity(n);
    let mut movers = Vec::new();
    let mut particles = Vec::new();
    let mut goal: Vec<Option<[f64; 2]>> = Vec::with_capacity(n);
    // The lines and chains as the page draws them, to leave out what would not show.
    let mut shown: std::collections::BTreeMap<u32, Shown> = std::collections::BTreeMap::new();
    let mut shown_chains: Vec<StepChain> = Vec::new();
    let mut snaps = Vec::new();
    let mut chains = Vec::new();
    let mut pts: Vec<u8> = Vec::new();
    let mut pts_at = Vec::with_capacity(n + 1);
    let per_step = (options.max_points / n.max(1)).max(60);
    let mut kept_points = 0usize;
    let mut count = 0usize;
    let corr_sizes: Vec<usize> = run
        .steps
        .iter()
        .map(|s| s.snapshot.as_ref().and_then(|sn| sn.corr.as_ref()).map_or(0, |c| c.lower.len()))
        .collect();
    let corr_total: usize = corr_sizes.iter().sum();
    let corr_stride = corr_total.div_ceil(options.max_corr_values.max(1)).max(1);
    let mut corr_seen = 0usize;
    let last_with_corr = corr_sizes.iter().rposition(|&c| c > 0);

    for (i, s) in run.steps.iter().enumerate() {
        t.push(r4(s.t));
        step.push(s.step);
        pose.extend(s.pose.map(r4));
        let e = Ellipse::from_covariance([s.cov[0], 0.5 * (s.cov[1] + s.cov[3]), s.cov[4]], 3.0).unwrap_or(Ellipse {
            major: 0.0,
            minor: 0.0,
            angle: 0.0,
        });
        ell.extend([r4(e.major), r4(e.minor), r4(e.angle)]);
        sd.extend([s.cov[0], s.cov[4], s.cov[8]].map(|v| sig4(v.max(0.0).sqrt())));
        if let Some(tp) = s.truth {
            truth.extend(tp.map(r4));
        } else {
            truth.extend([0.0; 3]);
        }
        odom.extend(s.odom.map(r4));
        nees.push(s.nees.map(sig4));
        nis.push(s.nis.map(sig4));
        for c in &s.changes {
            match c.op {
                ChangeOp::Created => count += 1,
                ChangeOp::Merged | ChangeOp::Dropped => count = count.saturating_sub(1),
                ChangeOp::Updated => {}
            }
        }
        nlines.push(count);
        share.push(matched_share(s).map(r4));
        let m = s.explorer.as_ref().map_or("", |e| e.mode.as_str());
        let k = modes.iter().position(|x| x == m).unwrap_or_else(|| {
            modes.push(m.to_string());
            modes.len() - 1
        });
        mode.push(k);
        let ch: Vec<Value> = s
            .changes
            .iter()
            .filter(|c| {
                if c.op != ChangeOp::Updated {
                    match c.op {
                        ChangeOp::Created => shown.insert(c.id, (c.alpha, c.r, c.cov, c.segment)),
                        _ => shown.remove(&c.id),
                    };
                    return true;
                }
                let now = (c.alpha, c.r, c.cov, c.segment);
                let keep = shown.get(&c.id).is_none_or(|was| line_moved(was, &now, options.line_tolerance));
                if keep {
                    shown.insert(c.id, now);
                }
                keep
            })
            .map(|c| {
                let op = match c.op {
                    ChangeOp::Created => 0,
                    ChangeOp::Updated => 1,
                    ChangeOp::Merged => 2,
                    ChangeOp::Dropped => 3,
                };
                let ghost = match (&mut judge, c.op) {
                    (Some(j), ChangeOp::Created | ChangeOp::Updated) => u8::from(j.judge(c.id, c.segment).0),
                    _ => 0,
                };
                json!([
                    op,
                    c.id,
                    c.into,
                    c.alpha,
                    c.r,
                    sig4(c.cov[0]),
                    sig4(c.cov[1]),
                    sig4(c.cov[2]),
                    c.segment[0][0],
                    c.segment[0][1],
                    c.segment[1][0],
                    c.segment[1][1],
                    ghost
                ])
            })
            .collect();
        changes.push(Value::Array(ch));
        obs.push(Value::Array(
            s.segments
                .iter()
                .map(|o| {
                    json!([
                        o.ends_robot[0][0],
                        o.ends_robot[0][1],
                        o.ends_robot[1][0],
                        o.ends_robot[1][1],
                        u8::from(o.matched)
                    ])
                })
                .collect(),
        ));
        assoc.push(Value::Array(
            s.associations
                .iter()
                .map(|a| {
                    let outcome = match a.outcome {
                        Outcome::Matched => "matched",
                        Outcome::New => "new",
                        Outcome::Rejected => "rejected",
                    };
                    let cands: Vec<Value> = a.candidates.iter().map(|(l, v)| json!([l, sig4(*v)])).collect();
                    json!([a.obs, a.line, a.nis.map(sig4), outcome, a.reason, cands])
                })
                .collect(),
        ));
        if let Some(m) = &s.movers {
            movers.push(json!([i, m]));
        }
        if let Some(p) = &s.particles {
            let stride = p.len().div_ceil(crate::output::steps::MAX_PARTICLES).max(1);
            let kept: Vec<[f64; 4]> =
                p.iter().step_by(stride).map(|q| [r4(q[0]), r4(q[1]), r4(q[2]), sig4(q[3])]).collect();
            particles.push(json!([i, kept]));
        }
        goal.push(s.explorer.as_ref().and_then(|e| e.goal));
        if let Some(sn) = &s.snapshot {
            // Ghost flags of the snapshot's lines, with a judge of its own so the change flags
            // above stay in step order.
            let mut sj = GhostJudge::new(run);
            let lines: Vec<Value> = sn
                .lines
                .iter()
                .map(|l| {
                    let ghost = sj.as_mut().map_or(0, |j| u8::from(j.judge(l.id, l.segment).0));
                    json!([
                        l.id,
                        l.alpha,
                        l.r,
                        sig4(l.cov[0]),
                        sig4(l.cov[1]),
                        sig4(l.cov[2]),
                        l.segment[0][0],
                        l.segment[0][1],
                        l.segment[1][0],
                        l.segment[1][1],
                        ghost
                    ])
                })
                .collect();
            let corr = sn.corr.as_ref().and_then(|c| {
                corr_seen += 1;
                let keep = (corr_seen - 1) % corr_stride == 0 || Some(i) == last_with_corr;
                if !keep {
                    return None;
                }
                let ids: Vec<Value> = c
                    .ids
                    .iter()
                    .map(|r| match r {
                        StateRow::Line(id) => json!(id),
                        StateRow::Pose(p) => json!(p),
                    })
                    .collect();
                let bytes: Vec<u8> = c.lower.iter().map(|v| v.to_le_bytes()[0]).collect();
                Some(json!({"ids": ids, "lower": base64(&bytes)}))
            });
            snaps.push(json!({"i": i, "lines": lines, "corr": corr, "chains": chains_json(&sn.chains)}));
            // From a snapshot on, the page draws its exact state.
            shown = sn.lines.iter().map(|l| (l.id, (l.alpha, l.r, l.cov, l.segment))).collect();
            shown_chains.clone_from(&sn.chains);
        } else if let Some(c) = &s.chains {
            if chains_moved(&shown_chains, c, options.chain_tolerance) {
                chains.push(json!({"i": i, "chains": chains_json(c)}));
                shown_chains.clone_from(c);
            }
        }
        // Scan points: every k-th, robot frame, cm.
        pts_at.push(kept_points);
        let stride = s.points_robot.len().div_ceil(per_step).max(1);
        for (k, p) in s.points_robot.iter().enumerate().step_by(stride) {
            let class: i16 = match point_matched(s, k) {
                Some(true) => 2,
                Some(false) => 1,
                None => 0,
            };
            let cm = |v: f64| (v * 100.0).round().clamp(-32767.0, 32767.0) as i16;
            for v in [cm(p.0), cm(p.1), class] {
                pts.extend(v.to_le_bytes());
            }
            kept_points += 1;
        }
    }
    pts_at.push(kept_points);
    let (nees_lo, nees_hi) = chi2_band(3.0);
    let (nis_lo, nis_hi) = chi2_band(2.0);
    let header = &run.header;
    let data = json!({
        "title": run.title(),
        "name": header.name,
        "filter": header.filter,
        "kind": header.kind,
        "seed": header.seed,
        "has_truth": has_truth,
        "truth_segments": header.truth_segments,
        "truth_circles": header.truth_circles,
        "n": n,
        "step": step,
        "t": t,
        "pose": pose,
        "ell": ell,
        "sd": sd,
        "truth": if has_truth { Value::from(truth) } else { Value::Null },
        "odom": odom,
        "nees": nees,
        "nis": nis,
        "lines": nlines,
        "share": share,
        "modes": modes,
        "mode": mode,
        "changes": changes,
        "obs": obs,
        "assoc": assoc,
        "movers": movers,
        "particles": particles,
        "goal": goal,
        "snaps": snaps,
        "chains": chains,
        "events": evs,
        "pts": base64(&pts),
        "pts_at": pts_at,
        "points_per_step": per_step,
        "nees_bounds": [r4(nees_lo), r4(nees_hi)],
        "nis_bounds": [r4(nis_lo), r4(nis_hi)],
    });
    (data, kept_points)
}

/// The two-sided 95% interval of χ²(dof).
fn chi2_band(dof: f64) -> (f64, f64) {
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    match ChiSquared::new(dof) {
        Ok(c) => (c.inverse_cdf(0.025), c.inverse_cdf(0.975)),
        Err(_) => (0.0, f64::INFINITY),
    }
}

/// The replay page of one or more runs (side by side, synchronised by step index).
#[must_use]
pub fn replay_html(runs: &[RunSteps], options: &ReplayOptions) -> String {
    let data: Vec<Value> = runs.iter().map(|r| run_data(r, options).0).collect();
    let title = runs.iter().map(RunSteps::title).collect::<Vec<_>>().join(" | ");
    let json = serde_json::to_string(&json!({"format": "smartrob-replay", "version": 1, "runs": data}))
        .expect("replay data serialises")
        // A JSON string may not close the script tag it sits in.
        .replace("</", "<\\/");
    HTML.replace("{{TITLE}}", &crate::output::figures::svg::escape(&format!("smartrob replay — {title}")))
        .replace("/*{{CSS}}*/", CSS)
        .replace("/*{{JS}}*/", JS)
        .replace("{{DATA}}", &json)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    use crate::output::figures::record::LineState;
    use crate::output::steps::{
        Snapshot, SnapshotLine, StepChange, StepRecord, StepsHeader, StepsKind, STEPS_FORMAT, STEPS_VERSION,
    };
    use std::collections::BTreeMap;

    /// A record of `n` steps: line 0 slides 1 mm per step along its normal, line 1 stays and
    /// is updated every step, line 2 is created at step 10 and dropped at step 80; a snapshot
    /// every 50 steps.
    fn drifting(n: usize) -> RunSteps {
        let line0 = |k: usize| {
            let r = 2.0 + 0.001 * k as f64;
            (FRAC_PI_2, r, [1e-6, 0.0, 1e-6], [[0.0, r], [3.0, r]])
        };
        let line1 = (0.0, 1.0, [2e-6, 0.0, 4e-6], [[1.0, 0.0], [1.0, 1.5]]);
        let change = |op, id, l: (f64, f64, [f64; 3], [[f64; 2]; 2])| StepChange {
            op,
            id,
            into: None,
            alpha: l.0,
            r: l.1,
            cov: l.2,
            segment: l.3,
        };
        let steps = (0..n)
            .map(|k| {
                let op = if k == 0 { ChangeOp::Created } else { ChangeOp::Updated };
                let mut changes = vec![change(op, 0, line0(k)), change(op, 1, line1)];
                if k == 10 {
                    changes.push(change(ChangeOp::Created, 2, line1));
                }
                if k == 80 {
                    changes.push(change(ChangeOp::Dropped, 2, line1));
                }
                let lines: Vec<SnapshotLine> = [(0, line0(k)), (1, line1)]
                    .into_iter()
                    .chain((10..80).contains(&k).then_some((2, line1)))
                    .map(|(id, l)| SnapshotLine { id, alpha: l.0, r: l.1, cov: l.2, segment: l.3, observations: 1 })
                    .collect();
                StepRecord {
                    step: k,
                    t: k as f64,
                    pose: [0.0; 3],
                    cov: [1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 1e-4],
                    truth: None,
                    odom: [0.0; 3],
                    nees: None,
                    nis: None,
                    points_robot: vec![],
                    segments: vec![],
                    associations: vec![],
                    changes,
                    chains: None,
                    explorer: None,
                    movers: None,
                    particles: None,
                    snapshot: (k % 50 == 0).then(|| Snapshot { lines, chains: vec![], corr: None }),
                }
            })
            .collect();
        let header = StepsHeader {
            format: STEPS_FORMAT.to_string(),
            version: STEPS_VERSION,
            kind: StepsKind::Slam,
            name: "drift".to_string(),
            filter: "full".to_string(),
            seed: None,
            map_to_world: None,
            snapshot_every: 50,
            truth_segments: None,
            truth_circles: None,
            config: json!({}),
        };
        RunSteps { path: "drift".into(), header, steps }
    }

    /// The lines the page draws at step `i`, rebuilt from its data as `linesAt` in replay.js.
    fn page_lines(data: &Value, i: usize) -> BTreeMap<u64, Vec<f64>> {
        let snap = data["snaps"].as_array().unwrap().iter().rfind(|s| s["i"].as_u64().unwrap() as usize <= i);
        let mut lines = BTreeMap::new();
        let mut from = 0;
        if let Some(s) = snap {
            for l in s["lines"].as_array().unwrap() {
                let v: Vec<f64> = l.as_array().unwrap().iter().map(|x| x.as_f64().unwrap_or(0.0)).collect();
                lines.insert(v[0] as u64, v[1..].to_vec());
            }
            from = s["i"].as_u64().unwrap() as usize + 1;
        }
        for k in from..=i {
            for c in data["changes"][k].as_array().unwrap() {
                let v: Vec<f64> = c.as_array().unwrap().iter().map(|x| x.as_f64().unwrap_or(0.0)).collect();
                if v[0] >= 2.0 {
                    lines.remove(&(v[1] as u64));
                } else {
                    lines.insert(v[1] as u64, v[3..].to_vec());
                }
            }
        }
        lines
    }

    #[test]
    fn line_updates_are_kept_once_they_would_show_and_the_page_stays_within_the_tolerance() {
        let run = drifting(120);
        let options = ReplayOptions::default();
        let (data, _) = run_data(&run, &options);
        let kept: usize = data["changes"].as_array().unwrap().iter().map(|c| c.as_array().unwrap().len()).sum();
        let all: usize = run.steps.iter().map(|s| s.changes.len()).sum();
        // Line 0 moves 1 mm a step: about one update in 10 (after each snapshot again); line 1
        // never moves: only its creation; line 2: created and dropped.
        assert!(kept < all / 5, "kept {kept} of {all} changes");
        for i in 0..run.steps.len() {
            let exact: BTreeMap<u32, LineState> = run.lines_at(i);
            let page = page_lines(&data, i);
            assert_eq!(
                page.keys().map(|&k| k as u32).collect::<Vec<_>>(),
                exact.keys().copied().collect::<Vec<_>>(),
                "step {i}"
            );
            for (id, l) in &exact {
                let p = &page[&u64::from(*id)];
                let off = (p[1] - l.r).abs().max((p[6] - l.segment[0][1]).abs()).max((p[8] - l.segment[1][1]).abs());
                assert!(off <= options.line_tolerance + 1e-9, "step {i}, line {id}: {off} m off");
                if i % 50 == 0 {
                    assert_eq!(off, 0.0, "step {i}: a snapshot is exact");
                }
            }
        }
        // A zero tolerance keeps every change.
        let (data, _) = run_data(&run, &ReplayOptions { line_tolerance: 0.0, ..options });
        let kept: usize = data["changes"].as_array().unwrap().iter().map(|c| c.as_array().unwrap().len()).sum();
        assert_eq!(kept, all - 119, "every change but line 1's 119 updates that change nothing");
    }

    #[test]
    fn chain_states_are_kept_when_the_chains_change_or_an_open_end_moves() {
        let chain =
            |end: f64, closed: bool| StepChain { id: 0, lines: vec![0, 1], closed, open_ends: vec![[end, 0.0]] };
        assert!(!chains_moved(&[chain(1.0, false)], &[chain(1.04, false)], 0.05));
        assert!(chains_moved(&[chain(1.0, false)], &[chain(1.06, false)], 0.05));
        assert!(chains_moved(&[chain(1.0, false)], &[chain(1.0, true)], 0.05));
        assert!(chains_moved(&[chain(1.0, false)], &[], 0.05));
        let mut other = chain(1.0, false);
        other.lines.push(2);
        assert!(chains_moved(&[chain(1.0, false)], &[other], 0.05));
    }

    #[test]
    fn base64_matches_the_standard_alphabet() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
    }

    #[test]
    fn four_significant_digits() {
        assert_eq!(sig4(1.234_567e-5), 1.235e-5);
        assert_eq!(sig4(-98_765.4), -98_770.0);
        assert_eq!(sig4(0.0), 0.0);
        let (lo, hi) = chi2_band(3.0);
        assert!((lo - 0.2158).abs() < 1e-3 && (hi - 9.348).abs() < 1e-3, "{lo} {hi}");
    }
}
