//! Line and segment extraction with covariance from one scan set, in the robot frame. Entry
//! points: [`Extractor`] (reusable buffers), [`extract`] (one-shot), [`ExtractionConfig`].
//!
//! Pipeline, per scan set:
//! 0. **Reject** mixed pixels and isolated returns, per scan in beam order. Where an LMS200's
//!    footprint straddles a depth step it reads a value between the near and the far surface
//!    (mixed pixels: Ye & Borenstein, ICRA 2002): a phantom point on the beam, in the "veil"
//!    between the two. A reading is a [`Rejection::MixedPixel`] when the line to an adjacent
//!    reading makes less than `veil_angle` with its beam (a surface seen beyond 90° − 10° = 80° of
//!    incidence, which the LMS200 does not return from) and it lies off the line of the two
//!    readings on its other side by more than `split_distance` (so the last point of a surface
//!    next to a depth step, and a wall seen at a glancing angle, stay), or when its range lies
//!    between its two neighbours' and it lies off the lines of both sides. Then a run of at most
//!    `max_isolated_run` consecutive readings (adjacent beams, or one dropout apart) that no
//!    neighbouring reading joins under the breakpoint test of step 2 is a
//!    [`Rejection::Isolated`] return (spurious echoes, far thin objects, phantoms in the middle
//!    of a step). Such points rarely make a segment (`min_points`, the end-point trim), but
//!    without this they bias segment ends and enter [`Extraction::points`] (the explorer's
//!    occupancy grid) as phantom obstacles. Read them with [`Extractor::rejected`].
//! 1. **Merge.** Every valid reading of every scan (no return, NaN, ±inf, and ranges outside
//!    `[range_min, range_max]` are dropped, as [`crate::sensor::LaserScan::valid_range`] does)
//!    becomes a robot-frame point that remembers its own beam direction and range. The scans are
//!    merged into one sequence ordered by the robot-frame bearing of the beams, keeping each
//!    scan's own beam order; where two scanners look along the same direction (the front and
//!    rear LMS200 at ±90°) the points are ordered counter-clockwise around the robot origin.
//!    When the scans together cover the full circle the sequence is cyclic: the last point is
//!    followed by the first, so the wall behind the robot, where the sequence starts, is not cut
//!    in two. Trigonometry is cached per scanner geometry: no `sin`/`cos` per beam per call.
//! 2. **Breakpoints** (G. A. Borges, M.-J. Aldon, *Line extraction in 2D range images for mobile
//!    robotics*, J. Intell. Robot. Syst. 40, 2004, eq. 14): consecutive points pₙ₋₁, pₙ are in
//!    different clusters when ‖pₙ − pₙ₋₁‖ > ρₙ₋₁·sin Δφ / sin(λ − Δφ) + k·σ_ρ, Δφ being the beam
//!    step (a multiple of it when beams in between are invalid; Δφ ≥ λ always breaks). Between
//!    points of two scanners Δφ is the angle between their beams, and the baseline between the
//!    sensors adds baseline / sin λ.
//! 3. **Split** each cluster by iterative end-point fit (split-and-merge, Pavlidis & Horowitz 1974)
//!    at the point farthest from the chord while it is farther than `split_distance`. The split
//!    point goes to the side whose chord it lies closer to, and after fitting the points next to
//!    each boundary move to the line they lie closer to: no point is thrown away at a split.
//! 4. **Fit** each piece by weighted least squares in polar form (Arras & Siegwart 1997, with the
//!    weights of Pfister et al. 2003) and **merge** adjacent pieces of a cluster whose lines pass
//!    the χ² collinearity test (2 dof). Up to two end points more than `trim_sigma`·σ off
//!    the line of the other points are trimmed (and may join the neighbouring segment), by
//!    default even where fewer than `min_points` are left and the piece is dropped
//!    (`trim_below_min_points`): a corner sample of the next wall would otherwise bias a line
//!    known to millimetres, or tilt a short face's by degrees.
//! 5. Keep segments with at least `min_points` points and `min_length` metres between their
//!    endpoints (first and last point projected on the line), each with its (α, r) covariance
//!    propagated from every point's own radial/bearing covariance; record **corners** between
//!    consecutive segments whose endpoints are close and whose lines intersect near both.
//!
//! Frames: everything in and out is in the robot frame. Units: metres, radians.
//!
//! ```
//! use smartrob_slam::extraction::{ExtractionConfig, Extractor};
//! use smartrob_slam::{LaserScan, Pose2, ScanSet};
//!
//! // One 181-beam scanner at the robot origin facing a wall 2 m ahead (x = 2).
//! let bearings = (0..181).map(|i| (-90.0 + i as f64).to_radians());
//! let ranges = bearings.map(|b: f64| (b.cos() > 0.3).then(|| 2.0 / b.cos())).collect();
//! let scan = LaserScan {
//!     timestamp: 0.0,
//!     robot_from_sensor: Pose2::IDENTITY,
//!     angle_min: -std::f64::consts::FRAC_PI_2,
//!     angle_increment: 1f64.to_radians(),
//!     range_min: 0.1,
//!     range_max: 8.0,
//!     sigma_range: 0.01,
//!     sigma_bearing: 0.0,
//!     ranges,
//! };
//! let mut extractor = Extractor::new(ExtractionConfig::default());
//! let extraction = extractor.extract(&ScanSet { timestamp: 0.0, scans: vec![scan] });
//! assert_eq!(extraction.segments.len(), 1);
//! let wall = &extraction.segments[0];
//! assert!(wall.line.alpha.abs() < 1e-9 && (wall.line.r - 2.0).abs() < 1e-9);
//! assert!(wall.covariance[(1, 1)] > 0.0); // (α, r) covariance, rad² … m²
//! ```

mod fit;
mod order;

use crate::features::{Corner, Extraction, LineObservation};
use crate::geometry::Line;
use crate::sensor::ScanSet;
use fit::{collinearity_chi2, fit_line, line_covariance, LineFit, ScanPoint};
use nalgebra::{Matrix2, Point2};
use order::{merge_runs, push_runs, SetGeometry};

/// Parameters of the extractor. The defaults suit two SICK LMS200s (σ_ρ ≈ 10 mm, 0.5°–2°) and
/// the 1° CARMEN logs of indoor robots.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtractionConfig {
    /// Borges & Aldon λ: the most grazing beam-to-surface angle at which consecutive points of
    /// one surface still belong together, radians. Default 10°.
    pub breakpoint_lambda: f64,
    /// Multiple of σ_ρ added to the adaptive breakpoint distance. Default 3.
    pub breakpoint_sigma_factor: f64,
    /// Split a piece when a point lies farther than this from its chord, metres. Default 0.05 m:
    /// above the ±20 mm worst-case range error at both chord ends plus the point's own.
    pub split_distance: f64,
    /// …and farther than this many standard deviations of its offset from the chord (its own
    /// normal σ and the chord ends', so that noisier scans, e.g. with bearing noise, are not cut
    /// at their noise). Default 3: below `split_distance` for σ_ρ ≤ 9 mm.
    pub split_sigma: f64,
    /// Fewest points for a segment. Default 5.
    pub min_points: usize,
    /// Shortest segment kept, metres (endpoint to endpoint). Default 0.25 m, so that a 0.30 m wall
    /// survives the endpoints falling inside its ends.
    pub min_length: f64,
    /// χ² gate (2 dof) on (α, r) for merging adjacent collinear pieces. Default 9.21 (99 %).
    pub merge_chi2: f64,
    /// A segment's first or last point farther than this many σ from the line of its other
    /// points (σ: the point's own normal σ combined with the line's uncertainty there) is trimmed,
    /// at most two per end, and may join the neighbouring segment instead. Default 3.
    pub trim_sigma: f64,
    /// Two consecutive segments meet at a corner when the end of the first and the start of the
    /// second are within this distance of each other and of their lines' intersection, metres.
    /// Default 0.30 m (a 2° beam step at 6 m, seen at 45°, is 0.30 m).
    pub corner_distance: f64,
    /// Least angle between two lines for their intersection to count as a corner, radians.
    /// Default 20°.
    pub corner_min_angle: f64,
    /// A reading whose line to an adjacent reading lies closer than this to its beam is a mixed
    /// pixel unless it lies on the line of its other side (step 0), radians; 0 switches the test
    /// off. Default 10° (the LMS200 returns nothing beyond 80° of incidence).
    pub veil_angle: f64,
    /// Longest run of readings that is dropped as isolated (step 0); 0 keeps every reading.
    /// Default 2: one or two phantom points at a depth step (the LMS200's spot is narrower than
    /// its 0.5°–2° beam step beyond a few decimetres).
    pub max_isolated_run: usize,
    /// The beam's spot, where the range noise grows towards grazing incidence (`None`: every
    /// reading has its scan's σ_ρ; default). With a spot of diameter `w` at range ρ, a reading
    /// that meets its segment's line at angle θ from the normal gets σ_ρ² + (w·tan θ)²/12 (the
    /// spread of ranges over a uniform spot), θ from the line first fitted; the segment is then
    /// fitted again with those weights and its covariance propagated from them. Without it, the
    /// (α, r) of walls seen at grazing incidence are overconfident wherever the sensor behaves
    /// like that: with the simulated LMS200's `incidence` effect alone, 11–47 % of a lab_complex
    /// run's steps lie inside the pose's NEES bounds, 94–98 % with the spot. A simulated run
    /// sets it where its laser has the incidence effect (`SensorCompensation` in
    /// `smartrob-explore`: the median share of steps inside the bounds on generated worlds goes
    /// from about 0.4 to 0.6); real-log runs leave it off.
    pub incidence_spot: Option<BeamSpot>,
    /// End points that `trim_sigma` rejects are trimmed even where fewer than `min_points` are
    /// left, and the piece is then dropped (`false`: a piece is trimmed down to `min_points`
    /// and no further). A short face seen with a handful of beams (a 0.35 m box face at 1.5 m, a
    /// 0.4 m polygon edge at 3 m) otherwise keeps the corner sample of the next face, tilted by
    /// degrees at every view from about there, and the filter grows sure of the wrong direction.
    /// Default true: on generated worlds (mixed 1–40 × run seeds 1–3) the runs with a ghost went
    /// from 36 to 19 of 120. The real-log runs set it false (`LogRunConfig`): there it took the
    /// Intel log's relation error from 0.084 m to 0.433 m (ACES 0.226 → 0.145 m).
    pub trim_below_min_points: bool,
}

/// A laser beam's spot: diameter `exit_diameter + divergence · ρ` at range ρ
/// ([`ExtractionConfig::incidence_spot`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamSpot {
    /// Spot diameter at the scanner, metres.
    pub exit_diameter: f64,
    /// Full divergence angle of the beam, radians.
    pub divergence: f64,
}

/// Incidence beyond which [`ExtractionConfig::incidence_spot`] grows the variance no more
/// (cos θ = 0.1, θ ≈ 84°: a reading there, if one returns, weighs as if seen at that angle).
const MIN_INCIDENCE_COS: f64 = 0.1;

impl Default for ExtractionConfig {
    fn default() -> Self {
        ExtractionConfig {
            breakpoint_lambda: 10f64.to_radians(),
            breakpoint_sigma_factor: 3.0,
            split_distance: 0.05,
            split_sigma: 3.0,
            min_points: 5,
            min_length: 0.25,
            merge_chi2: 9.21,
            trim_sigma: 3.0,
            corner_distance: 0.30,
            corner_min_angle: 20f64.to_radians(),
            veil_angle: 10f64.to_radians(),
            max_isolated_run: 2,
            incidence_spot: None,
            trim_below_min_points: true,
        }
    }
}

/// `points` with the incidence spread of `spot` added to each radial variance, the incidence
/// taken against `fit` ([`ExtractionConfig::incidence_spot`]), written to `out`.
fn with_incidence_spread(points: &[ScanPoint], fit: &LineFit, spot: BeamSpot, out: &mut Vec<ScanPoint>) {
    out.clear();
    out.extend(points.iter().map(|p| {
        let cos = (fit.nx * p.ux + fit.ny * p.uy).abs().max(MIN_INCIDENCE_COS);
        let tan2 = (1.0 - cos * cos) / (cos * cos);
        let w = spot.exit_diameter + spot.divergence * p.range;
        ScanPoint { var_radial: p.var_radial + w * w * tan2 / 12.0, ..*p }
    }));
}

/// Why [`Extractor`] dropped a reading before extraction (step 0 of the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Rejection {
    /// A short run between a nearer and a farther neighbour: the footprint straddled a depth
    /// step.
    MixedPixel,
    /// A short run with no neighbour it joins (and not between a nearer and a farther one).
    Isolated,
}

/// One piece of the point sequence: half-open point range and its fit (`None` when the points do
/// not define a line).
#[derive(Debug, Clone, Copy)]
struct Piece {
    lo: usize,
    hi: usize,
    fit: Option<LineFit>,
    /// The range changed since `fit` was computed.
    stale: bool,
}

/// Neighbouring pieces whose normals differ by less than this sine (≈ 11.5°) may be merged when
/// one line explains all their points, whatever the χ² test says.
const MERGE_MAX_SINE: f64 = 0.2;

/// Most points [`Extractor`] trims from each end of a segment as outliers.
const MAX_TRIM: usize = 2;

/// Placeholder for buffer slots about to be written.
const UNSET_POINT: ScanPoint = ScanPoint {
    x: 0.0,
    y: 0.0,
    ux: 0.0,
    uy: 0.0,
    range: 0.0,
    var_radial: 0.0,
    var_tangential: 0.0,
    beam: 0,
    scan: 0,
    break_before: false,
};

/// Per-scan noise, looked up by [`ScanPoint::scan`].
#[derive(Debug, Clone, Copy, Default)]
struct ScanNoise {
    sigma_range: f64,
}

/// The extractor: configuration plus every buffer it needs, reused from call to call, so that
/// after the first scan set of a given size no call allocates except for the returned
/// [`Extraction`] (use [`Extractor::extract_into`] to reuse that as well).
#[derive(Debug, Clone)]
pub struct Extractor {
    config: ExtractionConfig,
    geometry: SetGeometry,
    noise: Vec<ScanNoise>,
    /// Points per scan in sweep order, before merging, with their merge keys (beam bearings).
    raw: Vec<ScanPoint>,
    keys: Vec<f64>,
    runs: Vec<(usize, usize)>,
    /// Indices into `raw` in merged (bearing) order.
    order: Vec<u32>,
    /// The merged, bearing-ordered sequence (rotated to start at a breakpoint when cyclic).
    points: Vec<ScanPoint>,
    /// `breaks[i]`: a breakpoint between point i − 1 (cyclically) and point i.
    breaks: Vec<bool>,
    stack: Vec<(usize, usize)>,
    pieces: Vec<Piece>,
    /// Point ranges of the segments written out.
    kept: Vec<(usize, usize, LineFit)>,
    /// sin(corner_min_angle).
    min_corner_sine: f64,
    /// Some scan of the current set has σ_θ > 0 (points carry a tangential variance).
    bearing_noise: bool,
    /// Breakpoint geometry of beam pairs of two different scanners met so far (the same few
    /// pairs every call: where the scanners' sweeps meet), valid while the geometry is.
    pair_cache: Vec<(BeamPair, Option<(f64, f64)>)>,
    /// Per beam of the scan being collected: dropped in step 0.
    reject: Vec<bool>,
    /// Readings dropped in step 0 of the last call: robot-frame point and why.
    rejected: Vec<(Point2<f64>, Rejection)>,
    /// Scratch: one segment's points with the incidence spread in their variance.
    spread: Vec<ScanPoint>,
}

/// (scan, beam) of two points of different scans, consecutive in the merged order.
type BeamPair = (u16, u32, u16, u32);

/// Most beam pairs [`Extractor`] remembers the breakpoint geometry of.
const MAX_CACHED_PAIRS: usize = 16;

impl Default for Extractor {
    fn default() -> Self {
        Extractor::new(ExtractionConfig::default())
    }
}

/// Extracts segments from `scans` with a throw-away [`Extractor`]. Prefer an [`Extractor`] kept
/// across calls in a loop.
#[must_use]
pub fn extract(scans: &ScanSet, config: &ExtractionConfig) -> Extraction {
    Extractor::new(config.clone()).extract(scans)
}

impl Extractor {
    /// An extractor with `config`. Nonsensical values are clamped: `min_points` to at least 2,
    /// negative distances and gates to 0.
    #[must_use]
    pub fn new(config: ExtractionConfig) -> Self {
        let mut config = config;
        config.min_points = config.min_points.max(2);
        for v in [
            &mut config.breakpoint_sigma_factor,
            &mut config.split_distance,
            &mut config.split_sigma,
            &mut config.min_length,
            &mut config.merge_chi2,
            &mut config.trim_sigma,
            &mut config.corner_distance,
            &mut config.corner_min_angle,
            &mut config.veil_angle,
        ] {
            if v.is_nan() || *v < 0.0 {
                *v = 0.0;
            }
        }
        let lambda = config.breakpoint_lambda;
        if lambda.is_nan() || lambda <= 0.0 || lambda >= std::f64::consts::FRAC_PI_2 {
            config.breakpoint_lambda = ExtractionConfig::default().breakpoint_lambda;
        }
        let min_corner_sine = config.corner_min_angle.min(std::f64::consts::FRAC_PI_2).sin();
        Extractor {
            config,
            geometry: SetGeometry::default(),
            noise: Vec::new(),
            raw: Vec::new(),
            keys: Vec::new(),
            runs: Vec::new(),
            order: Vec::new(),
            points: Vec::new(),
            breaks: Vec::new(),
            stack: Vec::new(),
            pieces: Vec::new(),
            kept: Vec::new(),
            bearing_noise: false,
            min_corner_sine,
            pair_cache: Vec::new(),
            reject: Vec::new(),
            rejected: Vec::new(),
            spread: Vec::new(),
        }
    }

    /// The readings dropped as isolated returns or mixed pixels by the last extraction (step 0),
    /// robot frame, in scan and beam order.
    #[must_use]
    pub fn rejected(&self) -> &[(Point2<f64>, Rejection)] {
        &self.rejected
    }

    /// The configuration in use (after clamping).
    #[must_use]
    pub fn config(&self) -> &ExtractionConfig {
        &self.config
    }

    /// Extracts segments, corners and points from `scans`, everything in the robot frame.
    #[must_use]
    pub fn extract(&mut self, scans: &ScanSet) -> Extraction {
        let mut out = Extraction::default();
        self.extract_into(scans, &mut out);
        out
    }

    /// As [`Extractor::extract`], writing into `out` (cleared first) so that its buffers are
    /// reused.
    pub fn extract_into(&mut self, scans: &ScanSet, out: &mut Extraction) {
        out.segments.clear();
        out.corners.clear();
        out.points.clear();
        out.point_segment.clear();
        out.origins.clear();
        self.collect_points(scans);
        let n = self.order.len();
        if n == 0 {
            return;
        }
        let cyclic = self.geometry.cyclic && n >= 3;
        self.find_breaks(cyclic);

        self.pieces.clear();
        if cyclic && !self.breaks.iter().any(|&b| b) {
            self.gather_points(0);
            self.extract_closed_loop();
        } else {
            // Start the sequence at a breakpoint so that every cluster is a plain range.
            let first_break = if cyclic { self.breaks.iter().position(|&b| b).unwrap_or(0) } else { 0 };
            self.gather_points(first_break);
            self.breaks.rotate_left(first_break);
            self.breaks[0] = true;
            // Clustering does not read the flags: iterate over them without bounds checks.
            let breaks = std::mem::take(&mut self.breaks);
            let mut start = 0;
            for (i, &flag) in breaks.iter().enumerate().skip(1) {
                if flag {
                    self.process_cluster(start, i, None);
                    start = i;
                }
            }
            self.process_cluster(start, n, None);
            self.breaks = breaks;
        }
        self.write_output(cyclic, out);
    }

    /// Step 1: valid readings to robot-frame points (per scan, in sweep order, each with the
    /// same-scan breakpoint test against the previous valid reading), and their merged order.
    fn collect_points(&mut self, scans: &ScanSet) {
        if self.geometry.update(scans, self.config.breakpoint_lambda) {
            self.pair_cache.clear();
        }
        self.noise.clear();
        self.raw.clear();
        self.keys.clear();
        self.runs.clear();
        self.order.clear();
        self.rejected.clear();
        self.bearing_noise = false;
        let sigma_factor = self.config.breakpoint_sigma_factor;
        for (index, (scan, geometry)) in scans.scans.iter().zip(&self.geometry.scans).enumerate() {
            let sigma_range = if scan.sigma_range.is_finite() { scan.sigma_range.abs() } else { 0.0 };
            let sigma_bearing = if scan.sigma_bearing.is_finite() { scan.sigma_bearing.abs() } else { 0.0 };
            self.noise.push(ScanNoise { sigma_range });
            if !geometry.usable || index > usize::from(u16::MAX) {
                continue;
            }
            let var_radial = sigma_range * sigma_range;
            let var_bearing = sigma_bearing * sigma_bearing;
            self.bearing_noise |= var_bearing > 0.0;
            let noise_margin = sigma_factor * sigma_range;
            let (ox, oy) = geometry.origin;
            let (range_min, range_max) = (scan.range_min, scan.range_max);
            mark_rejected(
                scan,
                geometry,
                RejectionTest {
                    noise_margin,
                    max_run: self.config.max_isolated_run,
                    veil_sine: self.config.veil_angle.min(std::f64::consts::FRAC_PI_2).sin(),
                    off_line: self.config.split_distance,
                },
                &mut self.reject,
                &mut self.rejected,
            );
            let reject = &self.reject[..];
            let run_start = self.raw.len();
            // The previous valid reading of this scan: (x, y, range, beam).
            let mut previous: Option<(f64, f64, f64, usize)> = None;
            // Written by index into pre-sized buffers (no length update per point), truncated to
            // the points kept after the sweep.
            self.raw.resize(run_start + scan.ranges.len(), UNSET_POINT);
            self.keys.resize(run_start + scan.ranges.len(), 0.0);
            let mut count = run_start;
            let (raw, keys) = (&mut self.raw[..], &mut self.keys[..]);
            let mut push = |beam: usize, reading: Option<f64>, (c, s): (f64, f64), key: f64| {
                let Some(range) = reading else { return };
                // NaN fails both comparisons; ±inf fails one of them.
                if !(range >= range_min && range <= range_max && range.is_finite()) || reject[beam] {
                    return;
                }
                let (x, y) = (ox + range * c, oy + range * s);
                // Borges & Aldon (2004): break when ‖pₙ − pₙ₋₁‖ > ρₙ₋₁·sin Δφ / sin(λ − Δφ) + kσ.
                let break_before = previous.is_none_or(|(px, py, prange, pbeam)| {
                    geometry.break_factor.get(beam.abs_diff(pbeam)).is_none_or(|&factor| {
                        let d_max = prange * factor + noise_margin;
                        (x - px) * (x - px) + (y - py) * (y - py) > d_max * d_max
                    })
                });
                previous = Some((x, y, range, beam));
                raw[count] = ScanPoint {
                    x,
                    y,
                    ux: c,
                    uy: s,
                    range,
                    var_radial,
                    var_tangential: range * range * var_bearing,
                    beam: beam as u32,
                    scan: index as u16,
                    break_before,
                };
                keys[count] = key;
                count += 1;
            };
            // Zipped slices: no bounds checks per beam; reversed for a clockwise sweep.
            let beams = scan.ranges.iter().zip(&geometry.directions).zip(&geometry.keys).enumerate();
            if scan.angle_increment > 0.0 {
                for (beam, ((&reading, &direction), &key)) in beams {
                    push(beam, reading, direction, key);
                }
            } else {
                for (beam, ((&reading, &direction), &key)) in beams.rev() {
                    push(beam, reading, direction, key);
                }
            }
            self.raw.truncate(count);
            self.keys.truncate(count);
            push_runs(&self.keys, run_start, self.raw.len(), &mut self.runs);
        }
        merge_runs(&self.raw, &self.keys, &mut self.runs, &mut self.order);
    }

    /// The merged sequence as points, starting at merged position `start`.
    fn gather_points(&mut self, start: usize) {
        self.points.clear();
        let (head, tail) = self.order.split_at(start);
        let raw = &self.raw;
        for part in [tail, head] {
            // Copy stretches of consecutive indices (a scan's sweep) as slices.
            let mut rest = part;
            while let Some(&first) = rest.first() {
                let len = 1 + rest.windows(2).take_while(|w| w[1] == w[0] + 1).count();
                let from = first as usize;
                self.points.extend_from_slice(&raw[from..from + len]);
                rest = &rest[len..];
            }
        }
    }

    /// The fit of points `[lo, hi)` used while deciding splits, merges and trims.
    #[inline]
    fn fast_fit(&self, lo: usize, hi: usize) -> Option<LineFit> {
        fit_line(&self.points[lo..hi], self.bearing_noise)
    }

    /// Step 2: the breakpoint flag between every consecutive pair of the merged order (and the
    /// wrap pair when cyclic). Consecutive readings of one scan were tested while collecting.
    fn find_breaks(&mut self, cyclic: bool) {
        let n = self.order.len();
        self.breaks.clear();
        self.breaks.resize(n, true);
        let mut breaks = std::mem::take(&mut self.breaks);
        let mut cache = std::mem::take(&mut self.pair_cache);
        let raw = &self.raw;
        for (flag, window) in breaks[1..].iter_mut().zip(self.order.windows(2)) {
            let (a, b) = (window[0] as usize, window[1] as usize);
            let (pa, pb) = (&raw[a], &raw[b]);
            *flag = if b == a + 1 && pa.scan == pb.scan { pb.break_before } else { self.is_break(pa, pb, &mut cache) };
        }
        if cyclic {
            breaks[0] = self.is_break(&raw[self.order[n - 1] as usize], &raw[self.order[0] as usize], &mut cache);
        }
        self.breaks = breaks;
        self.pair_cache = cache;
    }

    /// Borges & Aldon (2004) adaptive breakpoint test between consecutive points `a` → `b`.
    #[cold]
    #[inline(never)]
    fn is_break(&self, a: &ScanPoint, b: &ScanPoint, cache: &mut Vec<(BeamPair, Option<(f64, f64)>)>) -> bool {
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let dist2 = dx * dx + dy * dy;
        let geometry = &self.geometry.scans[a.scan as usize];
        let (factor, baseline) = if a.scan == b.scan {
            match geometry.break_factor.get(geometry.beam_gap(a.beam, b.beam)) {
                Some(&f) => (f, 0.0),
                None => return true,
            }
        } else {
            // The factors depend on the two beams only (cached with the scanners' geometry).
            let pair = (a.scan, a.beam, b.scan, b.beam);
            let factors = match cache.iter().find(|(key, _)| *key == pair) {
                Some(&(_, factors)) => factors,
                None => {
                    let factors = self.pair_factors(a, b);
                    if cache.len() >= MAX_CACHED_PAIRS {
                        cache.clear();
                    }
                    cache.push((pair, factors));
                    factors
                }
            };
            match factors {
                Some(f) => f,
                None => return true,
            }
        };
        let sigma = self.noise[a.scan as usize].sigma_range.max(self.noise[b.scan as usize].sigma_range);
        let d_max = a.range * factor + baseline + self.config.breakpoint_sigma_factor * sigma;
        dist2 > d_max * d_max
    }

    /// Borges & Aldon factors (range factor, baseline term) between points `a` → `b` of two
    /// different scanners; `None` when their beams are λ or more apart (always a breakpoint).
    /// Δφ is the angle between the two beam directions, and the baseline between the sensors
    /// (across a's beam) adds what a surface inclined at λ to the beams stretches it to,
    /// baseline / sin λ. Where the front and rear LMS200 meet at ±90° the beams are parallel
    /// and 0.24 m apart.
    fn pair_factors(&self, a: &ScanPoint, b: &ScanPoint) -> Option<(f64, f64)> {
        let lambda = self.config.breakpoint_lambda;
        let dphi = (a.ux * b.uy - a.uy * b.ux).abs().atan2(a.ux * b.ux + a.uy * b.uy);
        if dphi >= lambda {
            return None;
        }
        let (ox, oy) = self.geometry.scans[a.scan as usize].origin;
        let (px, py) = self.geometry.scans[b.scan as usize].origin;
        let across = ((px - ox) * a.uy - (py - oy) * a.ux).abs();
        Some((dphi.sin() / (lambda - dphi).sin(), across / lambda.sin()))
    }

    /// A cyclic sequence without any breakpoint (a room seen whole, nothing in the way): cut it
    /// at the point farthest from the first one (an extreme point of the contour, in practice a
    /// corner) and again at the point farthest from that, then split and merge as usual. If the
    /// last and first pieces still turn out collinear (the cut fell inside a wall), rotate to the
    /// start of the last piece and do it once more.
    fn extract_closed_loop(&mut self) {
        let n = self.points.len();
        let far = farthest_from(&self.points, 0);
        self.points.rotate_left(far);
        let (mut rotated_to_merge, mut rotated_corner) = (false, false);
        loop {
            self.pieces.clear();
            let opposite = farthest_from(&self.points, 0);
            let split = (opposite > 0 && opposite < n - 1).then_some(opposite);
            self.process_cluster(0, n, split);
            let (Some(first), Some(last)) = (self.pieces.first(), self.pieces.last()) else {
                break;
            };
            let (Some(a), Some(b)) = (first.fit, last.fit) else {
                break;
            };
            if self.pieces.len() < 2 {
                break;
            }
            if !rotated_to_merge && collinearity_chi2(&a, &b) <= self.config.merge_chi2 {
                rotated_to_merge = true;
                self.points.rotate_left(last.lo);
                continue;
            }
            // The cut point is shared by the last and the first piece, as a split point would
            // be: move it to the end when it lies closer to the last piece's line.
            let p = &self.points[0];
            let to_first = (a.nx * p.x + a.ny * p.y - a.r).abs();
            let to_last = (b.nx * p.x + b.ny * p.y - b.r).abs();
            if !rotated_corner && to_last < to_first {
                rotated_corner = true;
                self.points.rotate_left(1);
                continue;
            }
            break;
        }
    }

    /// Steps 3–4 on the cluster `[lo, hi)`: split, fit, merge; pieces appended to `self.pieces`.
    fn process_cluster(&mut self, lo: usize, hi: usize, initial_split: Option<usize>) {
        if hi - lo < self.config.min_points {
            return;
        }
        let last = hi - 1;
        self.stack.clear();
        match initial_split {
            Some(m) if m > lo && m < last => {
                let (left, right) = divide(&self.points, lo, m, last, self.config.split_distance);
                self.stack.push(right);
                self.stack.push(left);
            }
            _ => self.stack.push((lo, last)),
        }
        // Iterative end-point fit on inclusive spans, leftmost first so that pieces come out in
        // order. The split point goes to the side it fits better, so spans stay disjoint.
        let first_piece = self.pieces.len();
        while let Some((s, e)) = self.stack.pop() {
            if e - s >= 2 {
                if let Some(k) = split_point(&self.points, s, e, self.config.split_distance, self.config.split_sigma) {
                    let (left, right) = divide(&self.points, s, k, e, self.config.split_distance);
                    self.stack.push(right);
                    self.stack.push(left);
                    continue;
                }
            }
            let fit = self.fast_fit(s, e + 1);
            self.pieces.push(Piece { lo: s, hi: e + 1, fit, stale: false });
        }

        self.adjust_boundaries(first_piece);

        // Merge adjacent collinear pieces (χ², 2 dof), greedily from the left. Only pieces that
        // stand for a line take part: a two-point fit is consistent with almost any line. A split
        // made at the noise (an end point and an interior point off in opposite directions) leaves
        // pieces whose lines fail the χ² test by selection; near-parallel neighbours are merged
        // too when one line explains all their points as the split test would have wanted.
        let min_line = self.config.min_points.max(3);
        let mut write = first_piece;
        for read in first_piece + 1..self.pieces.len() {
            let (current, next) = (self.pieces[write], self.pieces[read]);
            let lines = current.hi - current.lo >= min_line && next.hi - next.lo >= min_line;
            let merged = match (current.fit, next.fit) {
                (Some(a), Some(b)) if lines => {
                    let collinear = collinearity_chi2(&a, &b) <= self.config.merge_chi2;
                    let parallel = (a.nx * b.ny - a.ny * b.nx).abs() < MERGE_MAX_SINE;
                    if collinear || parallel {
                        self.fast_fit(current.lo, next.hi)
                            .filter(|fit| collinear || self.explains(current.lo, next.hi, fit))
                            .map(|fit| Piece { lo: current.lo, hi: next.hi, fit: Some(fit), stale: false })
                    } else {
                        None
                    }
                }
                _ => None,
            };
            match merged {
                Some(piece) => self.pieces[write] = piece,
                None => {
                    write += 1;
                    self.pieces[write] = next;
                }
            }
        }
        self.pieces.truncate(write + 1);
        self.trim_ends(first_piece, lo, hi);
    }

    /// Whether `fit` explains every point of `[lo, hi)` by the split test: no point both farther
    /// than `split_distance` and than `split_sigma` of its normal σ from the line.
    fn explains(&self, lo: usize, hi: usize, fit: &LineFit) -> bool {
        let (limit, sigmas2) = (self.config.split_distance, self.config.split_sigma * self.config.split_sigma);
        self.points[lo..hi].iter().all(|p| {
            let d = fit.nx * p.x + fit.ny * p.y - fit.r;
            d.abs() <= limit || d * d <= sigmas2 * p.normal_variance(fit.nx, fit.ny)
        })
    }

    /// Moves the points next to each boundary between adjacent pieces (from `first` on) to the
    /// side whose fitted line they lie closer to, when within `split_distance` of it; a piece
    /// too small to stand for a line counts as infinitely far. This hands the odd points left
    /// between split points (a corner sample, a two-point piece) to the walls they belong to
    /// instead of losing them. Changed pieces are refitted; emptied ones removed.
    fn adjust_boundaries(&mut self, first: usize) {
        let threshold = self.config.split_distance;
        let min_line = self.config.min_points.max(3);
        let usable = |piece: &Piece| piece.fit.filter(|_| piece.hi - piece.lo >= min_line);
        let distance =
            |fit: Option<LineFit>, p: &ScanPoint| fit.map_or(f64::INFINITY, |f| (f.nx * p.x + f.ny * p.y - f.r).abs());
        let mut changed = false;
        for j in first..self.pieces.len().saturating_sub(1) {
            let (left, right) = (self.pieces[j], self.pieces[j + 1]);
            let (left_fit, right_fit) = (usable(&left), usable(&right));
            let mut boundary = right.lo;
            // The right piece's first points to the left line...
            while left_fit.is_some() && boundary < right.hi {
                let p = &self.points[boundary];
                let to_left = distance(left_fit, p);
                if to_left > threshold || to_left >= distance(right_fit, p) {
                    break;
                }
                boundary += 1;
            }
            // ...or the left piece's last points to the right line.
            if boundary == right.lo {
                while right_fit.is_some() && boundary > left.lo {
                    let p = &self.points[boundary - 1];
                    let to_right = distance(right_fit, p);
                    if to_right > threshold || to_right >= distance(left_fit, p) {
                        break;
                    }
                    boundary -= 1;
                }
            }
            if boundary != right.lo {
                self.pieces[j].hi = boundary;
                self.pieces[j + 1].lo = boundary;
                self.pieces[j].stale = true;
                self.pieces[j + 1].stale = true;
                changed = true;
            }
        }
        if !changed {
            return;
        }
        let mut write = first;
        for read in first..self.pieces.len() {
            let mut piece = self.pieces[read];
            if piece.hi <= piece.lo {
                continue;
            }
            if piece.stale {
                piece.fit = self.fast_fit(piece.lo, piece.hi);
                piece.stale = false;
            }
            self.pieces[write] = piece;
            write += 1;
        }
        self.pieces.truncate(write);
    }

    /// Drops up to [`MAX_TRIM`] points from each end of every piece (from `first` on, inside the
    /// cluster `[lo, hi)`) that the line of the piece's other points rejects at `trim_sigma`
    /// (an externally studentised residual: the point's normal σ and the line's own uncertainty
    /// at that abscissa), then lets every piece take the free points next to it that its line
    /// accepts. A corner sample of the neighbouring wall a few centimetres off the line would
    /// otherwise bias a line known to a few millimetres.
    fn trim_ends(&mut self, first: usize, lo: usize, hi: usize) {
        let gate2 = self.config.trim_sigma * self.config.trim_sigma;
        // Below `min_points` the piece is dropped in step 5 (`trim_below_min_points`).
        let min_line = if self.config.trim_below_min_points { 3 } else { self.config.min_points.max(3) };
        for j in first..self.pieces.len() {
            let piece = self.pieces[j];
            let (mut start, mut end) = (piece.lo, piece.hi);
            let mut fit = piece.fit;
            while let Some(f) = fit {
                if start < piece.lo + MAX_TRIM
                    && end - start > min_line
                    && f.rejects_own_point(&self.points[start], gate2)
                {
                    start += 1;
                } else if end + MAX_TRIM > piece.hi
                    && end - start > min_line
                    && f.rejects_own_point(&self.points[end - 1], gate2)
                {
                    end -= 1;
                } else {
                    break;
                }
                fit = self.fast_fit(start, end);
            }
            if (start, end) != (piece.lo, piece.hi) {
                self.pieces[j] = Piece { lo: start, hi: end, fit, stale: false };
            }
        }
        for j in first..self.pieces.len() {
            let piece = self.pieces[j];
            let Some(fit) = piece.fit else { continue };
            let floor = if j > first { self.pieces[j - 1].hi } else { lo };
            let ceiling = self.pieces.get(j + 1).map_or(hi, |next| next.lo);
            let (mut start, mut end) = (piece.lo, piece.hi);
            while start > floor && fit.accepts(&self.points[start - 1], gate2) {
                start -= 1;
            }
            while end < ceiling && fit.accepts(&self.points[end], gate2) {
                end += 1;
            }
            if (start, end) != (piece.lo, piece.hi) {
                self.pieces[j] = Piece { lo: start, hi: end, fit: self.fast_fit(start, end), stale: false };
            }
        }
    }

    /// Step 5: filter pieces into segments, label points, find corners.
    fn write_output(&mut self, cyclic: bool, out: &mut Extraction) {
        out.points.extend(self.points.iter().map(|p| Point2::new(p.x, p.y)));
        out.origins.extend(self.points.iter().map(|p| Point2::new(p.x - p.range * p.ux, p.y - p.range * p.uy)));
        out.point_segment.resize(self.points.len(), None);
        self.kept.clear();
        for piece in &self.pieces {
            let count = piece.hi - piece.lo;
            if piece.fit.is_none() || count < self.config.min_points {
                continue;
            }
            let Some(fit) = piece.fit else { continue };
            let (first, last) = (&self.points[piece.lo], &self.points[piece.hi - 1]);
            let a = fit.project(first.x, first.y);
            let b = fit.project(last.x, last.y);
            if (b.0 - a.0).powi(2) + (b.1 - a.1).powi(2) < self.config.min_length * self.config.min_length {
                continue;
            }
            let (fit, cov, a, b) = match self.config.incidence_spot {
                Some(spot) => {
                    with_incidence_spread(&self.points[piece.lo..piece.hi], &fit, spot, &mut self.spread);
                    let refit = fit_line(&self.spread, self.bearing_noise).unwrap_or(fit);
                    let cov = line_covariance(&self.spread, &refit, self.bearing_noise);
                    (refit, cov, refit.project(first.x, first.y), refit.project(last.x, last.y))
                }
                None => (fit, line_covariance(&self.points[piece.lo..piece.hi], &fit, self.bearing_noise), a, b),
            };
            let index = out.segments.len();
            self.kept.push((piece.lo, piece.hi, fit));
            for label in &mut out.point_segment[piece.lo..piece.hi] {
                *label = Some(index);
            }
            out.segments.push(LineObservation {
                line: Line::new(fit.alpha(), fit.r),
                covariance: Matrix2::new(cov[0], cov[1], cov[1], cov[2]),
                endpoints: [Point2::new(a.0, a.1), Point2::new(b.0, b.1)].into(),
                num_points: count,
            });
        }
        let m = out.segments.len();
        let pairs = if cyclic && m >= 2 { m } else { m.saturating_sub(1) };
        for i in 0..pairs {
            let j = (i + 1) % m;
            let (end_of_first, start_of_second) = (self.kept[i].1 - 1, self.kept[j].0);
            // Segments that follow each other in the sequence without a breakpoint may meet
            // farther apart than `corner_distance` when the beams are far apart there.
            let n = self.points.len();
            let gap = (start_of_second + n - end_of_first) % n;
            let continuous = (1..=gap).all(|k| !self.breaks[(end_of_first + k) % n]);
            let limit = if gap <= 1 + MAX_TRIM && continuous {
                let (a, b) = (&self.points[end_of_first], &self.points[start_of_second]);
                self.config.corner_distance.max(1.5 * ((b.x - a.x).powi(2) + (b.y - a.y).powi(2)).sqrt())
            } else {
                self.config.corner_distance
            };
            if let Some(point) =
                self.corner_between(&out.segments[i], &out.segments[j], &self.kept[i].2, &self.kept[j].2, limit)
            {
                out.corners.push(Corner { first: i, second: j, point });
            }
        }
    }

    /// The corner where `first`'s end meets `second`'s start, if they meet: the endpoints within
    /// `limit` of each other, the lines at least `corner_min_angle` apart, and their intersection
    /// within `limit` of both endpoints.
    fn corner_between(
        &self,
        first: &LineObservation,
        second: &LineObservation,
        first_fit: &LineFit,
        second_fit: &LineFit,
        limit: f64,
    ) -> Option<Point2<f64>> {
        let (end, start) = (first.endpoints[1], second.endpoints[0]);
        if (end - start).norm_squared() > limit * limit {
            return None;
        }
        let (n1, n2) = (first_fit, second_fit);
        let det = n1.nx * n2.ny - n1.ny * n2.nx; // sin of the angle between the lines
        if det.abs() < self.min_corner_sine {
            return None;
        }
        let (r1, r2) = (n1.r, n2.r);
        let point = Point2::new((r1 * n2.ny - r2 * n1.ny) / det, (n1.nx * r2 - n2.nx * r1) / det);
        ((point - end).norm_squared() <= limit * limit && (point - start).norm_squared() <= limit * limit)
            .then_some(point)
    }
}

/// Splits the inclusive span `[s, e]` at the interior point `k` into two disjoint inclusive
/// spans. `k` goes to the side whose chord (without `k`) it lies within `threshold` of, the
/// closer one if both; if neither, to a side too short for a chord (a lone point), else the
/// closer one.
fn divide(points: &[ScanPoint], s: usize, k: usize, e: usize, threshold: f64) -> ((usize, usize), (usize, usize)) {
    let left = if k - 1 > s { chord_distance(points, s, k - 1, k) } else { f64::INFINITY };
    let right = if e > k + 1 { chord_distance(points, k + 1, e, k) } else { f64::INFINITY };
    let go_left = match (left <= threshold, right <= threshold) {
        (true, true) => left <= right,
        (true, false) => true,
        (false, true) => false,
        (false, false) => left.is_infinite() || (right.is_finite() && left <= right),
    };
    if go_left {
        ((s, k), (k + 1, e))
    } else {
        ((s, k - 1), (k, e))
    }
}

/// The thresholds of step 0.
#[derive(Debug, Clone, Copy)]
struct RejectionTest {
    /// k·σ_ρ of the breakpoint test, metres.
    noise_margin: f64,
    /// Longest isolated run dropped.
    max_run: usize,
    /// sin of the veil angle (0: no mixed-pixel test at all).
    veil_sine: f64,
    /// How far off its other side's line a veiled reading may lie, metres.
    off_line: f64,
}

/// Step 0: marks in `reject` (one flag per beam of `scan`) the mixed pixels and the isolated
/// runs (see the module docs), and lists them in `rejected`.
#[allow(clippy::needless_range_loop)] // each beam looks at its neighbours by index
fn mark_rejected(
    scan: &crate::sensor::LaserScan,
    geometry: &order::ScanGeometry,
    test: RejectionTest,
    reject: &mut Vec<bool>,
    rejected: &mut Vec<(Point2<f64>, Rejection)>,
) {
    let n = scan.ranges.len();
    reject.clear();
    reject.resize(n, false);
    if (test.max_run == 0 && test.veil_sine <= 0.0) || geometry.directions.len() != n {
        return;
    }
    let (ox, oy) = geometry.origin;
    let valid = |i: usize| scan.valid_range(i);
    let point = |i: usize, r: f64| {
        let (c, s) = geometry.directions[i];
        (ox + r * c, oy + r * s)
    };
    let valid_point = |i: usize| valid(i).map(|r| point(i, r));

    // Mixed pixels: veiled towards one neighbour, off the line of the other side.
    if test.veil_sine > 0.0 {
        let points: Vec<Option<(f64, f64)>> = (0..n).map(valid_point).collect();
        let at = |j: Option<usize>| j.and_then(|j| points[j]);
        let veil2 = test.veil_sine * test.veil_sine;
        let off2 = test.off_line * test.off_line;
        for i in 0..n {
            let Some(p) = points[i] else { continue };
            let (ux, uy) = geometry.directions[i];
            // The step to q runs within the veil angle of the beam (|cross| < sin·len, squared:
            // no square root in the hot loop).
            let veiled = |q: Option<(f64, f64)>| {
                q.is_some_and(|q| {
                    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
                    let (len2, cross) = (dx * dx + dy * dy, ux * dy - uy * dx);
                    len2 > 0.0 && cross * cross < veil2 * len2
                })
            };
            // p within `off_line` of the line through the readings a and b.
            let on_line = |a: Option<(f64, f64)>, b: Option<(f64, f64)>| match (a, b) {
                (Some(a), Some(b)) => {
                    let (ex, ey) = (b.0 - a.0, b.1 - a.1);
                    let (len2, cross) = (ex * ex + ey * ey, ex * (p.1 - a.1) - ey * (p.0 - a.0));
                    len2 > 0.0 && cross * cross <= off2 * len2
                }
                _ => false,
            };
            let back = |d: usize| i.checked_sub(d);
            let fwd = |d: usize| (i + d < n).then_some(i + d);
            let (b1, b2, f1, f2) = (at(back(1)), at(back(2)), at(fwd(1)), at(fwd(2)));
            // Between a nearer and a farther neighbour, on the surface of neither.
            let r = valid(i).unwrap_or(0.0);
            let between = match (back(1).and_then(valid), fwd(1).and_then(valid)) {
                (Some(a), Some(b)) => a.min(b) < r && r < a.max(b),
                _ => false,
            };
            if (veiled(b1) && !on_line(f1, f2))
                || (veiled(f1) && !on_line(b1, b2))
                || (between && !on_line(b1, b2) && !on_line(f1, f2))
            {
                reject[i] = true;
            }
        }
        for (i, &flag) in reject.iter().enumerate() {
            if let (true, Some(p)) = (flag, valid_point(i)) {
                rejected.push((Point2::new(p.0, p.1), Rejection::MixedPixel));
            }
        }
    }
    if test.max_run == 0 {
        return;
    }

    // Isolated runs among the readings left.
    let kept = |i: usize| if reject[i] { None } else { valid(i) };
    // Whether readings i < j (j − i ≤ 2) are one surface.
    let joined = |i: usize, ri: f64, j: usize, rj: f64| {
        geometry.break_factor.get(j - i).is_some_and(|&factor| {
            let (a, b) = (point(i, ri), point(j, rj));
            let d_max = ri.max(rj) * factor + test.noise_margin;
            (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2) <= d_max * d_max
        })
    };
    let next_kept = |i: usize| (i + 1..(i + 3).min(n)).find_map(|j| kept(j).map(|r| (j, r)));
    let mut isolated = Vec::new();
    let mut i = 0;
    while i < n {
        let Some(ri) = kept(i) else {
            i += 1;
            continue;
        };
        let mut members = 1;
        let (mut last, mut r_last) = (i, ri);
        while let Some((j, rj)) = next_kept(last) {
            if !joined(last, r_last, j, rj) {
                break;
            }
            members += 1;
            (last, r_last) = (j, rj);
        }
        if members <= test.max_run {
            isolated.extend((i..=last).filter(|&k| kept(k).is_some()));
        }
        i = last + 1;
    }
    for k in isolated {
        reject[k] = true;
        if let Some(p) = valid_point(k) {
            rejected.push((Point2::new(p.0, p.1), Rejection::Isolated));
        }
    }
}

/// Index of the point farthest from point `from`.
fn farthest_from(points: &[ScanPoint], from: usize) -> usize {
    let (x0, y0) = (points[from].x, points[from].y);
    let mut best = (from, 0.0);
    for (i, p) in points.iter().enumerate() {
        let d2 = (p.x - x0) * (p.x - x0) + (p.y - y0) * (p.y - y0);
        if d2 > best.1 {
            best = (i, d2);
        }
    }
    best.0
}

/// Distance of point `k` from the line through points `a` and `b` (from point `a` when they
/// coincide).
fn chord_distance(points: &[ScanPoint], a: usize, b: usize, k: usize) -> f64 {
    let (pa, pb, pk) = (&points[a], &points[b], &points[k]);
    let (dx, dy) = (pb.x - pa.x, pb.y - pa.y);
    let (qx, qy) = (pk.x - pa.x, pk.y - pa.y);
    let len2 = dx * dx + dy * dy;
    if len2 > 1e-24 {
        (dx * qy - dy * qx).abs() / len2.sqrt()
    } else {
        (qx * qx + qy * qy).sqrt()
    }
}

/// Iterative end-point fit step on the inclusive span `[s, e]` (e ≥ s + 2): the interior point
/// farthest from the chord, if farther than `threshold` and than `sigmas` standard deviations of
/// its offset (its own normal variance and those of the two chord ends, for noisier scans).
#[inline]
fn split_point(points: &[ScanPoint], s: usize, e: usize, threshold: f64, sigmas: f64) -> Option<usize> {
    let (ps, pe) = (&points[s], &points[e]);
    let (dx, dy) = (pe.x - ps.x, pe.y - ps.y);
    let len2 = dx * dx + dy * dy;
    let mut best = (0, 0.0);
    if len2 > 1e-18 {
        // Compare |cross| against threshold·|chord|: no division or root per point.
        let offset = dx * ps.y - dy * ps.x;
        for (k, p) in points[s + 1..e].iter().enumerate() {
            let cross = (dx * p.y - dy * p.x - offset).abs();
            if cross > best.1 {
                best = (k, cross);
            }
        }
        let k = s + 1 + best.0;
        if best.1 <= threshold * len2.sqrt() {
            return None;
        }
        let len = len2.sqrt();
        let (nx, ny) = (-dy / len, dx / len);
        let variance = points[k].normal_variance(nx, ny) + ps.normal_variance(nx, ny) + pe.normal_variance(nx, ny);
        let deviation = best.1 / len;
        (deviation * deviation > sigmas * sigmas * variance).then_some(k)
    } else {
        // Chord ends coincide: split at the point farthest from them.
        for (k, p) in points.iter().enumerate().take(e).skip(s + 1) {
            let d2 = (p.x - ps.x) * (p.x - ps.x) + (p.y - ps.y) * (p.y - ps.y);
            if d2 > best.1 {
                best = (k, d2);
            }
        }
        (best.1 > threshold * threshold).then_some(best.0)
    }
}
