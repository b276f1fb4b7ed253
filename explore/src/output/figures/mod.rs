//! The paper's figures drawn from any run's per-step record (`steps.jsonl.gz`): `fig5-sequence`
//! (a grid of exploration steps with the map so far, the robot, the scan points matched and
//! unmatched, chains and open ends), `fig6-final` (the final map over the truth with the ghost
//! segments highlighted and a detail inset of the worst ghost) and `fig7-step` (one step in
//! detail: raw points, map walls labelled by id, matched walls, the 3σ pose ellipse and each
//! line's 3σ (α, r) band). Real-log runs have no truth: their figures leave out the truth layers.
//! Entry points: [`draw_figures`], [`FigureOptions`], [`Figures`]; [`record::RunSteps`] reads a
//! record, [`geometry`] holds the uncertainty shapes, [`png`] rasterises.

pub mod analysis;
pub mod geometry;
pub mod png;
pub mod record;
pub mod svg;

use crate::output::steps::{ChangeOp, StepChain};
use analysis::{events, Event, EventKind, GhostJudge};
use geometry::{band_exaggeration, line_band, line_band_half_width, Ellipse};

/// A band's median half-width on a figure, pixels, at the least (see [`band_exaggeration`]): wider
/// than half the 9 px stroke of a matched wall, which would hide it.
const BAND_MIN_PX: f64 = 8.0;
use record::{cov_xy, matched_lines, point_matched, LineState, RunSteps};
use smartrob_slam::geometry::Segment;
use std::collections::BTreeMap;
use svg::{colour, escape, Canvas, Panel};

/// An error drawing figures.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FigureError {
    /// A requested step is not in the record.
    #[error("step {step} is not in the record {path} (it holds steps {first} to {last})")]
    NoSuchStep {
        /// The step asked for.
        step: usize,
        /// The record.
        path: std::path::PathBuf,
        /// First step number.
        first: usize,
        /// Last step number.
        last: usize,
    },
    /// Rasterising failed.
    #[error("PNG of {figure}: {what}")]
    Png {
        /// The figure.
        figure: String,
        /// What went wrong.
        what: String,
    },
}

/// What to draw.
#[derive(Debug, Clone, Default)]
pub struct FigureOptions {
    /// Step numbers for fig5 (all of them) and fig7 (the last of them); chosen at the run's
    /// events when `None`.
    pub steps: Option<Vec<usize>>,
}

/// The three figures as SVG text, and the steps they show.
#[derive(Debug, Clone)]
pub struct Figures {
    /// `fig5-sequence.svg`.
    pub fig5: String,
    /// `fig6-final.svg`.
    pub fig6: String,
    /// `fig7-step.svg`.
    pub fig7: String,
    /// Steps of the fig5 panels.
    pub fig5_steps: Vec<usize>,
    /// Step of fig7.
    pub fig7_step: usize,
}

impl Figures {
    /// `(file stem, SVG)` of each figure.
    #[must_use]
    pub fn named(&self) -> [(&'static str, &str); 3] {
        [("fig5-sequence", &self.fig5), ("fig6-final", &self.fig6), ("fig7-step", &self.fig7)]
    }
}

/// Scan points in the map frame at the estimated pose, with their class: matched, unmatched
/// (on a segment that found no map line) or on no segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointClass {
    /// On a segment matched to a map line.
    Matched,
    /// On a segment that matched nothing.
    Unmatched,
    /// On no segment.
    Loose,
}

/// The map state and the scan of one step, map frame.
struct Scene<'a> {
    record: &'a RunSteps,
    index: usize,
    lines: BTreeMap<u32, LineState>,
    ghosts: BTreeMap<u32, (bool, f64)>,
    chains: Vec<StepChain>,
}

#[derive(Clone, Copy, Default)]
struct Layers {
    truth: bool,
    points: bool,
    chains: bool,
    path: bool,
    robot: bool,
    ellipse: bool,
    bands: bool,
    labels: bool,
    matched_walls: bool,
    ghosts: bool,
    particles: bool,
}

impl<'a> Scene<'a> {
    fn new(record: &'a RunSteps, index: usize, judge: Option<&mut GhostJudge>) -> Scene<'a> {
        let lines = record.lines_at(index);
        let ghosts = judge.map(|j| j.judge_all(&lines)).unwrap_or_default();
        Scene { record, index, lines, ghosts, chains: record.chains_at(index) }
    }

    /// How much wider than 3σ the bands are drawn on `panel` (see [`band_exaggeration`]).
    fn band_factor(&self, panel: &Panel) -> f64 {
        let widths: Vec<f64> =
            self.lines.values().map(|l| line_band_half_width(l.alpha, l.cov, l.segment, 3.0)).collect();
        band_exaggeration(&widths, panel.scale, BAND_MIN_PX)
    }

    fn points(&self) -> Vec<([f64; 2], PointClass)> {
        let s = &self.record.steps[self.index];
        let [x, y, phi] = s.pose;
        let (sn, cs) = phi.sin_cos();
        s.points_robot
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let class = match point_matched(s, i) {
                    Some(true) => PointClass::Matched,
                    Some(false) => PointClass::Unmatched,
                    None => PointClass::Loose,
                };
                ([x + cs * p.0 - sn * p.1, y + sn * p.0 + cs * p.1], class)
            })
            .collect()
    }

    /// Map-frame bounds of everything the scene can show.
    fn bounds(&self, with_points: bool) -> ([f64; 2], [f64; 2]) {
        let mut b = Bounds::default();
        for e in self.record.header.truth_segments.iter().flatten() {
            b.add(e[0]);
            b.add(e[1]);
        }
        for l in self.lines.values() {
            b.add(l.segment[0]);
            b.add(l.segment[1]);
        }
        for s in &self.record.steps[..=self.index] {
            b.add([s.pose[0], s.pose[1]]);
        }
        if with_points {
            for (p, _) in self.points() {
                b.add(p);
            }
        }
        b.padded(0.5)
    }

    fn draw(&self, c: &mut Canvas, panel: &Panel, layers: Layers, clip_id: &str) {
        c.raw(&format!("<defs>{}</defs>\n", panel.clip(clip_id)));
        c.open(None, "panel", &format!("clip-path=\"url(#{clip_id})\""));
        let step = &self.record.steps[self.index];
        if layers.truth {
            c.open(None, "truth", &format!("stroke=\"{}\" stroke-width=\"5\" fill=\"none\"", colour::TRUTH));
            for e in self.record.header.truth_segments.iter().flatten() {
                c.raw(&panel.line(e[0], e[1], ""));
            }
            for p in self.record.header.truth_circles.iter().flatten() {
                let (x, y) = panel.px([p[0], p[1]]);
                c.raw(&format!("<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{:.1}\"/>\n", p[2] * panel.scale));
            }
            c.close();
        }
        if layers.path {
            let upto = &self.record.steps[..=self.index];
            if self.record.has_truth() {
                let truth: Vec<[f64; 2]> = upto.iter().filter_map(|s| s.truth.map(|t| [t[0], t[1]])).collect();
                c.raw(&format!(
                    "<polyline class=\"true-path\" points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.5\" stroke-dasharray=\"6 4\"/>\n",
                    panel.points(&decimate(&truth, 2000)),
                    colour::BLACK
                ));
            }
            let est: Vec<[f64; 2]> = upto.iter().map(|s| [s.pose[0], s.pose[1]]).collect();
            c.raw(&format!(
                "<polyline class=\"path\" points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.5\" opacity=\"0.7\"/>\n",
                panel.points(&decimate(&est, 2000)),
                colour::BLUE
            ));
        }
        if layers.bands {
            let factor = self.band_factor(panel);
            c.open(
                None,
                "bands",
                &format!("fill=\"{}\" fill-opacity=\"0.45\" stroke=\"none\" data-widened=\"{factor}\"", colour::PURPLE),
            );
            for (id, l) in &self.lines {
                let band = line_band(l.alpha, l.cov, l.segment, 3.0 * factor, 16);
                c.raw(&format!("<polygon data-line=\"{id}\" points=\"{}\"/>\n", panel.points(&band)));
            }
            c.close();
        }
        let matched = matched_lines(step);
        if layers.matched_walls {
            c.open(
                None,
                "matched-walls",
                &format!("stroke=\"{}\" stroke-width=\"9\" stroke-opacity=\"0.55\"", colour::GREEN),
            );
            for id in &matched {
                if let Some(l) = self.lines.get(id) {
                    c.raw(&panel.line(l.segment[0], l.segment[1], &format!("data-line=\"{id}\"")));
                }
            }
            c.close();
        }
        c.open(
            None,
            "map-segments",
            &format!("stroke=\"{}\" stroke-width=\"3\" stroke-linecap=\"round\"", colour::BLUE),
        );
        for (id, l) in &self.lines {
            c.raw(&panel.line(l.segment[0], l.segment[1], &format!("data-line=\"{id}\"")));
        }
        c.close();
        if layers.ghosts {
            c.open(
                Some(&format!("{clip_id}-ghosts")),
                "ghosts",
                &format!("stroke=\"{}\" stroke-width=\"6\" stroke-linecap=\"round\"", colour::VERMILION),
            );
            for (id, l) in &self.lines {
                if self.ghosts.get(id).is_some_and(|g| g.0) {
                    c.raw(&panel.line(l.segment[0], l.segment[1], &format!("class=\"ghost\" data-line=\"{id}\"")));
                }
            }
            c.close();
        }
        if layers.chains {
            c.open(
                None,
                "chains",
                &format!("stroke=\"{}\" stroke-width=\"2.5\" stroke-dasharray=\"4 3\"", colour::SKY),
            );
            for ch in &self.chains {
                let ids = &ch.lines;
                let pairs = ids.len().saturating_sub(if ch.closed { 0 } else { 1 });
                for k in 0..pairs.min(ids.len()) {
                    let (a, b) = (ids[k], ids[(k + 1) % ids.len()]);
                    if a == b {
                        continue;
                    }
                    if let (Some(la), Some(lb)) = (self.lines.get(&a), self.lines.get(&b)) {
                        let (p, q) = nearest_ends(la.segment, lb.segment);
                        c.raw(&panel.line(p, q, ""));
                    }
                }
            }
            c.close();
            c.open(None, "open-ends", &format!("fill=\"{}\" stroke=\"black\" stroke-width=\"1.5\"", colour::YELLOW));
            for ch in &self.chains {
                for e in &ch.open_ends {
                    c.raw(&panel.dot(*e, 6.0, ""));
                }
            }
            c.close();
        }
        if layers.points {
            let pts = self.points();
            for (class, col, name) in [
                (PointClass::Loose, "#7F7F7F", "points-loose"),
                (PointClass::Unmatched, colour::ORANGE, "points-unmatched"),
                (PointClass::Matched, colour::GREEN, "points-matched"),
            ] {
                c.open(None, name, &format!("fill=\"{col}\""));
                for (p, k) in &pts {
                    if *k == class {
                        c.raw(&panel.dot(*p, 2.2, ""));
                    }
                }
                c.close();
            }
        }
        if let (true, Some(cloud)) = (layers.particles, &step.particles) {
            // Dots with an area in proportion to the weight (equal weights: 2.5 px radius).
            c.open(None, "particles", "fill=\"#5A5A5A\" fill-opacity=\"0.75\"");
            let m = cloud.len() as f64;
            for p in cloud {
                let radius = (2.5 * (p[3].max(0.0) * m).sqrt()).min(8.0);
                if radius > 0.0 {
                    c.raw(&panel.dot([p[0], p[1]], (radius * 10.0).round() / 10.0, ""));
                }
            }
            c.close();
        }
        if layers.labels {
            c.open(None, "line-labels", "font-size=\"15\" font-weight=\"bold\" text-anchor=\"middle\"");
            for (id, l) in &self.lines {
                let mid = [(l.segment[0][0] + l.segment[1][0]) / 2.0, (l.segment[0][1] + l.segment[1][1]) / 2.0];
                // Offset the label towards the map origin's side by 14 px.
                let (x, y) = panel.px(mid);
                let (nx, ny) = (-l.alpha.cos(), l.alpha.sin());
                let fill = if matched.contains(id) { colour::GREEN } else { colour::BLUE };
                c.raw(&format!(
                    "<text x=\"{:.1}\" y=\"{:.1}\" fill=\"{fill}\" stroke=\"white\" stroke-width=\"3\" paint-order=\"stroke\" dominant-baseline=\"middle\">{id}</text>\n",
                    x + 14.0 * nx,
                    y + 14.0 * ny
                ));
            }
            c.close();
        }
        if layers.ellipse {
            if let Some(e) = Ellipse::from_covariance(cov_xy(step), 3.0) {
                let poly = e.polygon([step.pose[0], step.pose[1]], 72);
                c.raw(&format!(
                    "<polygon class=\"pose-ellipse\" points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"2\"/>\n",
                    panel.points(&poly),
                    colour::BLACK
                ));
            }
        }
        if layers.robot {
            c.raw(&robot_shape(panel, step.pose));
        }
        c.close();
        let [x, y, w, h] = panel.rect;
        c.raw(&format!(
            "<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{w:.1}\" height=\"{h:.1}\" fill=\"none\" stroke=\"#444\"/>\n"
        ));
        c.raw(&panel.scale_bar());
    }
}

/// The robot's body (0.35 m long, 0.60 m wide) and a heading arrow at a map-frame pose.
fn robot_shape(panel: &Panel, pose: [f64; 3]) -> String {
    let [x, y, phi] = pose;
    let (s, c) = phi.sin_cos();
    let at = |u: f64, v: f64| [x + c * u - s * v, y + s * u + c * v];
    let body = [at(0.175, 0.3), at(-0.175, 0.3), at(-0.175, -0.3), at(0.175, -0.3)];
    let arrow = [at(0.45, 0.0), at(0.2, 0.12), at(0.2, -0.12)];
    format!(
        "<g class=\"robot\"><polygon points=\"{}\" fill=\"white\" fill-opacity=\"0.7\" stroke=\"black\" stroke-width=\"2\"/><polygon points=\"{}\" fill=\"black\"/></g>\n",
        panel.points(&body),
        panel.points(&arrow)
    )
}

/// The closest pair of ends of two segments.
fn nearest_ends(a: [[f64; 2]; 2], b: [[f64; 2]; 2]) -> ([f64; 2], [f64; 2]) {
    let mut best = (a[0], b[0], f64::INFINITY);
    for p in a {
        for q in b {
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            if d < best.2 {
                best = (p, q, d);
            }
        }
    }
    (best.0, best.1)
}

/// At most `n` points of a polyline, evenly spaced by index, keeping the last.
fn decimate(pts: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    if pts.len() <= n {
        return pts.to_vec();
    }
    let stride = pts.len().div_ceil(n);
    let mut v: Vec<[f64; 2]> = pts.iter().step_by(stride).copied().collect();
    if let Some(last) = pts.last() {
        v.push(*last);
    }
    v
}

#[derive(Default)]
struct Bounds {
    min: Option<[f64; 2]>,
    max: [f64; 2],
}

impl Bounds {
    fn add(&mut self, p: [f64; 2]) {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return;
        }
        match self.min {
            None => {
                self.min = Some(p);
                self.max = p;
            }
            Some(m) => {
                self.min = Some([m[0].min(p[0]), m[1].min(p[1])]);
                self.max = [self.max[0].max(p[0]), self.max[1].max(p[1])];
            }
        }
    }

    fn padded(&self, pad: f64) -> ([f64; 2], [f64; 2]) {
        match self.min {
            None => ([-1.0, -1.0], [1.0, 1.0]),
            Some(m) => ([m[0] - pad, m[1] - pad], [self.max[0] + pad, self.max[1] + pad]),
        }
    }
}

/// The legend: one swatch per entry, in rows across the canvas from `y`.
fn legend(c: &mut Canvas, y: f64, entries: &[(&str, &str)]) {
    c.open(None, "legend", "font-size=\"16\"");
    let mut x = 20.0;
    let mut y = y;
    for (kind, label) in entries {
        let w = 44.0 + 9.0 * label.chars().count() as f64;
        if x + w > c.width - 10.0 {
            x = 20.0;
            y += 26.0;
        }
        let swatch = match *kind {
            "truth" => format!("<line x1=\"{x}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{}\" stroke-width=\"5\"/>", x + 26.0, colour::TRUTH),
            "map" => format!("<line x1=\"{x}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{}\" stroke-width=\"3\"/>", x + 26.0, colour::BLUE),
            "ghost" => format!("<line x1=\"{x}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{}\" stroke-width=\"6\"/>", x + 26.0, colour::VERMILION),
            "matched-wall" => format!("<line x1=\"{x}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{}\" stroke-width=\"9\" stroke-opacity=\"0.55\"/>", x + 26.0, colour::GREEN),
            "chain" => format!("<line x1=\"{x}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{}\" stroke-width=\"2.5\" stroke-dasharray=\"4 3\"/>", x + 26.0, colour::SKY),
            "path" => format!("<line x1=\"{x}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{}\" stroke-width=\"1.5\"/>", x + 26.0, colour::BLUE),
            "true-path" => format!("<line x1=\"{x}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"black\" stroke-width=\"1.5\" stroke-dasharray=\"6 4\"/>", x + 26.0),
            "band" => format!("<rect x=\"{x}\" y=\"{}\" width=\"26\" height=\"10\" fill=\"{}\" fill-opacity=\"0.45\"/>", y - 5.0, colour::PURPLE),
            "ellipse" => format!("<ellipse cx=\"{}\" cy=\"{y}\" rx=\"12\" ry=\"6\" fill=\"none\" stroke=\"black\" stroke-width=\"2\"/>", x + 13.0),
            "open-end" => format!("<circle cx=\"{}\" cy=\"{y}\" r=\"6\" fill=\"{}\" stroke=\"black\" stroke-width=\"1.5\"/>", x + 13.0, colour::YELLOW),
            "matched" => format!("<circle cx=\"{}\" cy=\"{y}\" r=\"4\" fill=\"{}\"/>", x + 13.0, colour::GREEN),
            "unmatched" => format!("<circle cx=\"{}\" cy=\"{y}\" r=\"4\" fill=\"{}\"/>", x + 13.0, colour::ORANGE),
            "loose" => format!("<circle cx=\"{}\" cy=\"{y}\" r=\"4\" fill=\"#7F7F7F\"/>", x + 13.0),
            "particle" => format!("<circle cx=\"{}\" cy=\"{y}\" r=\"3\" fill=\"#5A5A5A\" fill-opacity=\"0.75\"/>", x + 13.0),
            _ => format!("<rect x=\"{x}\" y=\"{}\" width=\"26\" height=\"12\" fill=\"white\" stroke=\"black\"/>", y - 6.0),
        };
        c.raw(&swatch);
        c.raw(&format!("<text x=\"{}\" y=\"{}\">{}</text>\n", x + 32.0, y + 5.0, escape(label)));
        x += w;
    }
    c.close();
}

/// Index of each requested step number, or an error naming the first missing one.
fn indices_of(record: &RunSteps, steps: &[usize]) -> Result<Vec<usize>, FigureError> {
    steps
        .iter()
        .map(|&n| {
            record.steps.iter().position(|s| s.step == n).ok_or_else(|| FigureError::NoSuchStep {
                step: n,
                path: record.path.clone(),
                first: record.steps[0].step,
                last: record.steps[record.steps.len() - 1].step,
            })
        })
        .collect()
}

/// Up to `n` step indices at the run's events: the first step with a map line, chain
/// closures, ghost births, association failures and recoveries, then explorer mode changes,
/// spread over the run, and the last step.
#[must_use]
pub fn choose_steps(record: &RunSteps, events: &[Event], n: usize) -> Vec<usize> {
    let last = record.steps.len() - 1;
    let mut chosen = vec![last];
    if let Some(first) = record.steps.iter().position(|s| s.changes.iter().any(|c| c.op == ChangeOp::Created)) {
        chosen.push(first);
    }
    let gap = (record.steps.len() / (2 * n.max(1))).max(1);
    let priority = [
        EventKind::GhostBorn,
        EventKind::ChainClosed,
        EventKind::AssociationFailure,
        EventKind::AssociationRecovery,
        EventKind::Mode,
        EventKind::Merged,
    ];
    for kind in priority {
        for e in events.iter().filter(|e| e.kind == kind) {
            if chosen.len() >= n {
                break;
            }
            if chosen.iter().all(|&c| c.abs_diff(e.index) >= gap) {
                chosen.push(e.index);
            }
        }
    }
    // Fill with evenly spaced steps.
    let mut k = 1;
    while chosen.len() < n.min(record.steps.len()) && k < 4 * n {
        let i = last * k / (n + 1);
        if chosen.iter().all(|&c| c.abs_diff(i) >= gap.min(last / (2 * n).max(1)).max(1)) {
            chosen.push(i);
        }
        k += 1;
    }
    chosen.sort_unstable();
    chosen.dedup();
    chosen.truncate(n);
    chosen
}

/// Draws the three figures of a run.
///
/// # Errors
/// A requested step that is not in the record.
pub fn draw_figures(record: &RunSteps, options: &FigureOptions) -> Result<Figures, FigureError> {
    let mut judge = GhostJudge::new(record);
    let events = events(record, judge.as_mut());
    let fig5_idx = match &options.steps {
        Some(list) if !list.is_empty() => indices_of(record, list)?,
        _ => choose_steps(record, &events, 6),
    };
    let fig7_idx = match &options.steps {
        Some(list) if !list.is_empty() => *indices_of(record, list)?.last().expect("not empty"),
        _ => events
            .iter()
            .find(|e| e.kind == EventKind::GhostBorn)
            .map(|e| e.index)
            .or_else(|| {
                // The step that matched the most walls, latest on ties.
                (0..record.steps.len()).rev().max_by_key(|&i| matched_lines(&record.steps[i]).len())
            })
            .unwrap_or(record.steps.len() - 1),
    };
    let fig5 = fig5(record, &fig5_idx, judge.as_mut());
    let fig6 = fig6(record, judge.as_mut());
    let fig7 = fig7(record, fig7_idx, judge.as_mut());
    Ok(Figures {
        fig5,
        fig6,
        fig7,
        fig5_steps: fig5_idx.iter().map(|&i| record.steps[i].step).collect(),
        fig7_step: record.steps[fig7_idx].step,
    })
}

fn header(c: &mut Canvas, title: &str, subtitle: &str) {
    c.text(20.0, 34.0, 26.0, "start", "bold", title);
    c.text(20.0, 62.0, 17.0, "start", "normal", subtitle);
}

fn fig5(record: &RunSteps, idx: &[usize], mut judge: Option<&mut GhostJudge>) -> String {
    let cols = idx.len().clamp(1, 3);
    let rows = idx.len().div_ceil(cols).max(1);
    let last = Scene::new(record, record.steps.len() - 1, None);
    let (min, max) = last.bounds(false);
    let cell_w = 420.0;
    let aspect = ((max[1] - min[1]) / (max[0] - min[0]).max(1e-6)).clamp(0.4, 1.6);
    let cell_h = cell_w * aspect;
    let top = 80.0;
    let width = cols as f64 * cell_w + (cols as f64 + 1.0) * 12.0;
    let height = top + rows as f64 * (cell_h + 40.0) + 70.0;
    let mut c = Canvas::new(width, height);
    header(
        &mut c,
        &format!("Exploration sequence — {}", record.title()),
        "map so far, robot, both scanners' points matched / unmatched, chains and open ends",
    );
    let truth = record.has_truth();
    for (k, &i) in idx.iter().enumerate() {
        let (r, col) = (k / cols, k % cols);
        let x = 12.0 + col as f64 * (cell_w + 12.0);
        let y = top + r as f64 * (cell_h + 40.0) + 28.0;
        let s = &record.steps[i];
        c.open(Some(&format!("step-{}", s.step)), "step", "");
        c.text(
            x,
            y - 8.0,
            17.0,
            "start",
            "bold",
            &format!("step {} — t = {:.1} s — {} lines", s.step, s.t, record.lines_at(i).len()),
        );
        let scene = Scene::new(record, i, judge.as_deref_mut());
        let panel = Panel::fit(min, max, [x, y, cell_w, cell_h]);
        let layers =
            Layers { truth, points: true, chains: true, path: true, robot: true, ghosts: truth, ..Layers::default() };
        scene.draw(&mut c, &panel, layers, &format!("clip5-{k}"));
        c.close();
    }
    let mut entries = vec![
        ("map", "map segment"),
        ("matched", "matched point"),
        ("unmatched", "unmatched point"),
        ("loose", "no segment"),
    ];
    entries.extend([("chain", "chain"), ("open-end", "open end"), ("path", "estimated path")]);
    if truth {
        entries.extend([("truth", "true walls"), ("true-path", "true path"), ("ghost", "ghost segment")]);
    }
    legend(&mut c, height - 50.0, &entries);
    c.finish()
}

fn fig6(record: &RunSteps, judge: Option<&mut GhostJudge>) -> String {
    let last = record.steps.len() - 1;
    let truth = record.has_truth();
    let scene = Scene::new(record, last, judge);
    let (min, max) = scene.bounds(false);
    let main_w = 820.0;
    let aspect = ((max[1] - min[1]) / (max[0] - min[0]).max(1e-6)).clamp(0.4, 1.6);
    let main_h = main_w * aspect;
    let worst = scene
        .ghosts
        .iter()
        .filter(|(_, g)| g.0)
        .filter_map(|(id, g)| scene.lines.get(id).map(|l| (*id, l, seg_len(l.segment) * (1.0 - g.1))))
        .max_by(|a, b| a.2.total_cmp(&b.2));
    let inset_w = if worst.is_some() { 360.0 } else { 0.0 };
    let top = 84.0;
    let width = 20.0 + main_w + if worst.is_some() { 20.0 + inset_w } else { 0.0 } + 20.0;
    let height = top + main_h.max(inset_w + 30.0) + 90.0;
    let mut c = Canvas::new(width, height);
    let n_ghosts = scene.ghosts.values().filter(|g| g.0).count();
    let subtitle = if truth {
        format!("final map ({} lines) over the true walls: {n_ghosts} ghost segments", scene.lines.len())
    } else {
        format!("final map ({} lines); a real log has no truth, so ghosts cannot be judged", scene.lines.len())
    };
    header(&mut c, &format!("Final map — {}", record.title()), &subtitle);
    let panel = Panel::fit(min, max, [20.0, top, main_w, main_h]);
    let layers =
        Layers { truth, chains: true, path: true, robot: true, ellipse: true, ghosts: truth, ..Layers::default() };
    scene.draw(&mut c, &panel, layers, "clip6-main");
    let mut band_label = String::new();
    if let Some((id, l, wrong)) = worst {
        let truth = record.header.truth_segments.as_deref().unwrap_or(&[]);
        let (imin, imax) = inset_window(l.segment, truth);
        // Mark the inset's region on the main map.
        let (x0, y0) = panel.px([imin[0], imax[1]]);
        let (x1, y1) = panel.px([imax[0], imin[1]]);
        c.raw(&format!(
            "<rect class=\"inset-region\" x=\"{x0:.1}\" y=\"{y0:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"none\" stroke=\"{}\" stroke-width=\"2\" stroke-dasharray=\"5 3\"/>\n",
            x1 - x0,
            y1 - y0,
            colour::VERMILION
        ));
        let ix = 40.0 + main_w;
        c.open(Some("inset"), "inset", "");
        // Title above the inset, what is wrong below it: one line of both would overrun the
        // inset's 360 px at a projector's font size.
        c.text(ix, top - 6.0, 17.0, "start", "bold", &format!("detail: ghost line {id}"));
        c.text(
            ix,
            top + inset_w + 20.0,
            14.0,
            "start",
            "normal",
            &format!("{wrong:.2} m of its length off the true walls"),
        );
        let inset = Panel::fit(imin, imax, [ix, top, inset_w, inset_w]);
        let layers = Layers { truth: true, chains: true, ghosts: true, labels: true, bands: true, ..Layers::default() };
        scene.draw(&mut c, &inset, layers, "clip6-inset");
        c.close();
        band_label = band_legend(scene.band_factor(&inset));
    }
    let mut entries = vec![
        ("map", "map segment"),
        ("chain", "chain"),
        ("open-end", "open end"),
        ("path", "estimated path"),
        ("ellipse", "3σ pose"),
    ];
    if truth {
        entries.extend([("truth", "true walls"), ("true-path", "true path"), ("ghost", "ghost segment")]);
    }
    if worst.is_some() {
        entries.push(("band", band_label.as_str()));
    }
    legend(&mut c, height - 56.0, &entries);
    c.finish()
}

/// The legend label of the bands, with the factor they are widened by.
fn band_legend(factor: f64) -> String {
    if factor > 1.0 {
        format!("3σ (α, r) band, drawn {factor}× wider")
    } else {
        "3σ (α, r) band".to_string()
    }
}

/// Longest side of fig6's detail inset, metres: a longer ghost (a whole wall mapped twice, turned
/// with a lost heading) is shown at its end farther from the true walls, where it is furthest off,
/// rather than shrunk with the whole map into the inset.
const INSET_MAX_SIDE: f64 = 6.0;

/// The square region (min, max corners) of fig6's inset for a ghost segment, given the true walls.
fn inset_window(ghost: [[f64; 2]; 2], truth: &[[[f64; 2]; 2]]) -> ([f64; 2], [f64; 2]) {
    let mut b = Bounds::default();
    b.add(ghost[0]);
    b.add(ghost[1]);
    let (bmin, bmax) = b.padded(0.6);
    let half = ((bmax[0] - bmin[0]).max(bmax[1] - bmin[1])) / 2.0;
    let (centre, half) = if 2.0 * half <= INSET_MAX_SIDE {
        ([(bmin[0] + bmax[0]) / 2.0, (bmin[1] + bmax[1]) / 2.0], half)
    } else {
        let off_truth = |p: [f64; 2]| {
            let p = nalgebra::Point2::new(p[0], p[1]);
            truth
                .iter()
                .map(|e| Segment::new(e[0].into(), e[1].into()).distance_to_point(p))
                .fold(f64::INFINITY, f64::min)
        };
        let (end, other) =
            if off_truth(ghost[1]) > off_truth(ghost[0]) { (ghost[1], ghost[0]) } else { (ghost[0], ghost[1]) };
        // Centred a third of the window inside the segment from that end, so the ghost crosses it.
        let half = INSET_MAX_SIDE / 2.0;
        let len = seg_len(ghost).max(1e-9);
        let t = (half / 1.5) / len;
        ([end[0] + (other[0] - end[0]) * t, end[1] + (other[1] - end[1]) * t], half)
    };
    ([centre[0] - half, centre[1] - half], [centre[0] + half, centre[1] + half])
}

fn seg_len(s: [[f64; 2]; 2]) -> f64 {
    (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1])
}

fn fig7(record: &RunSteps, index: usize, judge: Option<&mut GhostJudge>) -> String {
    let truth = record.has_truth();
    let scene = Scene::new(record, index, judge);
    let s = &record.steps[index];
    // Around the robot: its scan, clipped to at most 12 m × 9 m.
    let mut b = Bounds::default();
    b.add([s.pose[0], s.pose[1]]);
    for (p, _) in scene.points() {
        if (p[0] - s.pose[0]).abs() < 6.0 && (p[1] - s.pose[1]).abs() < 4.5 {
            b.add(p);
        }
    }
    let (min, max) = b.padded(0.6);
    let w = 1100.0;
    let aspect = ((max[1] - min[1]) / (max[0] - min[0]).max(1e-6)).clamp(0.45, 1.3);
    let h = w * aspect;
    let top = 84.0;
    let height = top + h + 150.0;
    let mut c = Canvas::new(w + 40.0, height);
    let matched = matched_lines(s);
    let sd = |i: usize| s.cov[i].max(0.0).sqrt();
    // The record rounds covariances to 1e-4: a variance below 5e-5 reads as zero.
    let rounded = if s.cov[0] == 0.0 || s.cov[4] == 0.0 || s.cov[8] == 0.0 {
        " (variances below 5e-5 are rounded to 0 in the record)"
    } else {
        ""
    };
    header(
        &mut c,
        &format!("One step in detail — {}", record.title()),
        &format!(
            "step {}, t = {:.1} s: {} walls matched of {} observations; pose σ x {:.1} cm, y {:.1} cm, φ {:.2}°{rounded}",
            s.step,
            s.t,
            matched.len(),
            s.segments.len(),
            100.0 * sd(0),
            100.0 * sd(4),
            sd(8).to_degrees()
        ),
    );
    let panel = Panel::fit(min, max, [20.0, top, w, h]);
    let layers = Layers {
        truth,
        points: true,
        robot: true,
        ellipse: true,
        bands: true,
        labels: true,
        matched_walls: true,
        ghosts: truth,
        particles: true,
        ..Layers::default()
    };
    scene.draw(&mut c, &panel, layers, "clip7");
    let band_label = band_legend(scene.band_factor(&panel));
    let mut y = top + h + 26.0;
    let list: Vec<String> = s
        .associations
        .iter()
        .filter(|a| a.outcome == crate::output::steps::Outcome::Matched)
        .filter_map(|a| Some(format!("obs {} → line {} (NIS {:.2})", a.obs, a.line?, a.nis.unwrap_or(f64::NAN))))
        .collect();
    c.text(
        20.0,
        y,
        15.0,
        "start",
        "normal",
        &format!("pairings: {}", if list.is_empty() { "none".to_string() } else { list.join(", ") }),
    );
    y += 24.0;
    let mut entries = vec![
        ("map", "map wall (id)"),
        ("matched-wall", "matched wall"),
        ("band", band_label.as_str()),
        ("ellipse", "3σ pose ellipse"),
        ("matched", "matched point"),
        ("unmatched", "unmatched point"),
        ("loose", "no segment"),
    ];
    if truth {
        entries.extend([("truth", "true walls"), ("ghost", "ghost segment")]);
    }
    if s.particles.as_ref().is_some_and(|p| !p.is_empty()) {
        entries.push(("particle", "particle (area ∝ weight)"));
    }
    legend(&mut c, y + 10.0, &entries);
    c.finish()
}

/// Which files [`write_figures`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Raster {
    /// SVG only.
    SvgOnly,
    /// SVG and a PNG of each.
    SvgAndPng,
}

/// Draws the three figures of a record and writes them into `dir` (created) as
/// `fig5-sequence.svg`, `fig6-final.svg`, `fig7-step.svg` (and `.png`); returns the figures and
/// the paths written.
///
/// # Errors
/// A requested step that is not in the record, rasterising, or writing a file.
pub fn write_figures(
    record: &RunSteps,
    options: &FigureOptions,
    dir: &std::path::Path,
    raster: Raster,
) -> Result<(Figures, Vec<std::path::PathBuf>), WriteError> {
    let figures = draw_figures(record, options)?;
    std::fs::create_dir_all(dir)
        .map_err(|source| crate::output::OutputError::Io { path: dir.to_path_buf(), source })?;
    let mut written = Vec::new();
    for (stem, svg) in figures.named() {
        let path = dir.join(format!("{stem}.svg"));
        crate::output::write_atomic(&path, svg.as_bytes())?;
        written.push(path);
        if raster == Raster::SvgAndPng {
            let (png, _, _) = png::svg_to_png(svg, stem)?;
            let path = dir.join(format!("{stem}.png"));
            crate::output::write_atomic(&path, &png)?;
            written.push(path);
        }
    }
    Ok((figures, written))
}

/// An error of [`write_figures`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WriteError {
    /// Drawing or rasterising failed.
    #[error(transparent)]
    Figure(#[from] FigureError),
    /// Writing failed.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_ghost_fills_the_inset_and_a_long_one_shows_its_end_farthest_off() {
        let truth = [[[0.0, 0.0], [20.0, 0.0]]];
        // A 2 m ghost: the window holds all of it, with 0.6 m around.
        let (lo, hi) = inset_window([[4.0, 0.3], [6.0, 0.3]], &truth);
        assert!((hi[0] - lo[0] - 3.2).abs() < 1e-9 && (hi[1] - lo[1] - 3.2).abs() < 1e-9);
        assert!((lo[0] - 3.4).abs() < 1e-9 && (hi[0] - 6.6).abs() < 1e-9, "window x {lo:?}–{hi:?}");
        // A 20 m ghost turned away from the wall: a 6 m window near its far-off end (x = 20,
        // 2 m from the wall), which lies inside it.
        let (lo, hi) = inset_window([[0.0, 0.1], [20.0, 2.0]], &truth);
        assert!((hi[0] - lo[0] - INSET_MAX_SIDE).abs() < 1e-9);
        assert!(lo[0] < 20.0 && hi[0] > 20.0 && lo[0] > 10.0, "window x {lo:?}–{hi:?}");
        assert!(lo[1] < 2.0 && hi[1] > 2.0);
    }
}
