//! Scan-set geometry cached between calls (beam directions in the robot frame, angular coverage,
//! breakpoint factors, merge keys) and the merge of several scans into one bearing-ordered point
//! sequence.
//! Entry points: [`SetGeometry`], [`pseudo_angle`], [`merge_runs`].

use super::fit::ScanPoint;
use crate::sensor::{LaserScan, ScanSet};
use std::f64::consts::{PI, TAU};

/// What does not change while a scanner's geometry does not: one `sin_cos` per beam, ever.
#[derive(Debug, Clone, Default)]
pub(crate) struct ScanGeometry {
    /// Bit patterns of (angle_min, angle_increment, beam count, x, y, φ) this entry was built for.
    key: [u64; 6],
    /// False when the scan's pose or angles are not finite: it contributes no points.
    pub usable: bool,
    /// Sensor origin in the robot frame.
    pub origin: (f64, f64),
    /// |angle_increment|, radians.
    pub increment: f64,
    /// Beam count when the beams go full circle (the last one is next to the first), else 0.
    pub circle_beams: usize,
    /// Robot-frame unit direction (cos, sin) of each beam, in beam order.
    pub directions: Vec<(f64, f64)>,
    /// Pseudo-angle of each beam direction measured from the set's seam: the merge key.
    pub keys: Vec<f64>,
    /// Borges & Aldon factor sin(gΔφ) / sin(λ − gΔφ) for a beam gap g (index g); past the end
    /// (gΔφ ≥ λ) a gap is always a breakpoint.
    pub break_factor: Vec<f64>,
}

impl ScanGeometry {
    fn key_of(scan: &LaserScan) -> [u64; 6] {
        [
            scan.angle_min.to_bits(),
            scan.angle_increment.to_bits(),
            scan.ranges.len() as u64,
            scan.robot_from_sensor.x.to_bits(),
            scan.robot_from_sensor.y.to_bits(),
            scan.robot_from_sensor.phi.to_bits(),
        ]
    }

    fn rebuild(&mut self, scan: &LaserScan, lambda: f64) {
        self.key = Self::key_of(scan);
        let pose = scan.robot_from_sensor;
        self.usable = pose.is_finite()
            && scan.angle_min.is_finite()
            && scan.angle_increment.is_finite()
            && scan.angle_increment != 0.0;
        self.origin = (pose.x, pose.y);
        self.increment = scan.angle_increment.abs();
        let n = scan.ranges.len();
        self.circle_beams = if (n as f64 * self.increment - TAU).abs() <= 0.5 * self.increment { n } else { 0 };
        self.directions.clear();
        self.break_factor.clear();
        if !self.usable {
            self.circle_beams = 0;
            return;
        }
        let start = pose.phi + scan.angle_min;
        self.directions.extend((0..scan.ranges.len()).map(|i| {
            let (s, c) = (start + scan.angle_increment * i as f64).sin_cos();
            (c, s)
        }));
        self.break_factor.push(0.0);
        let mut gap = 1.0;
        while gap * self.increment < lambda && self.break_factor.len() <= scan.ranges.len() {
            let dphi = gap * self.increment;
            self.break_factor.push(dphi.sin() / (lambda - dphi).sin());
            gap += 1.0;
        }
    }

    /// Beams between beam `a` and beam `b`, going round when the scan is a full circle.
    pub fn beam_gap(&self, a: u32, b: u32) -> usize {
        let d = a.abs_diff(b) as usize;
        if self.circle_beams > 0 {
            d.min(self.circle_beams - d)
        } else {
            d
        }
    }

    /// Robot-frame angular interval [start, start + len] swept by the scan, half a step wider on
    /// each side.
    fn interval(&self, scan: &LaserScan) -> (f64, f64) {
        let n = scan.ranges.len() as f64;
        let sweep = (n - 1.0).max(0.0) * self.increment;
        let first = scan.robot_from_sensor.phi + scan.angle_min;
        let low = if scan.angle_increment > 0.0 { first } else { first - sweep };
        (low - 0.5 * self.increment, sweep + self.increment)
    }
}

/// The cached geometry of a whole scan set.
#[derive(Debug, Clone, Default)]
pub(crate) struct SetGeometry {
    pub scans: Vec<ScanGeometry>,
    /// True when the scans together cover the full circle: the point sequence is cyclic.
    pub cyclic: bool,
    /// Rotation (cos ψ, sin ψ) applied before the pseudo-angle so that the sequence starts at the
    /// seam: the middle of the widest uncovered gap (or behind the robot for a cyclic set).
    seam_rotation: (f64, f64),
}

impl SetGeometry {
    /// Brings the cache up to date with `set`; cheap when nothing changed. True when something
    /// changed.
    pub fn update(&mut self, set: &ScanSet, lambda: f64) -> bool {
        let mut changed = self.scans.len() != set.scans.len();
        self.scans.resize_with(set.scans.len(), ScanGeometry::default);
        for (geometry, scan) in self.scans.iter_mut().zip(&set.scans) {
            if geometry.key != ScanGeometry::key_of(scan) || geometry.directions.len() != scan.ranges.len() {
                geometry.rebuild(scan, lambda);
                changed = true;
            }
        }
        if changed {
            self.update_coverage(set);
        }
        changed
    }

    fn update_coverage(&mut self, set: &ScanSet) {
        let mut intervals: Vec<(f64, f64)> = self
            .scans
            .iter()
            .zip(&set.scans)
            .filter(|(g, s)| g.usable && !s.ranges.is_empty())
            .map(|(g, s)| {
                let (low, len) = g.interval(s);
                (low.rem_euclid(TAU), len)
            })
            .collect();
        let tolerance = self.scans.iter().filter(|g| g.usable).map(|g| g.increment).fold(1e-9, f64::max);
        intervals.sort_by(|a, b| a.0.total_cmp(&b.0));
        let Some(&(first_start, first_len)) = intervals.first() else {
            self.cyclic = false;
            self.seam_rotation = (1.0, 0.0);
            for g in &mut self.scans {
                g.keys.clear();
            }
            return;
        };
        // Sweep the sorted arcs once around, recording the widest gap.
        let mut reach = first_start + first_len;
        let mut widest = (0.0, 0.0); // (width, middle)
        for &(start, len) in &intervals[1..] {
            if start > reach + tolerance && start - reach > widest.0 {
                widest = (start - reach, 0.5 * (start + reach));
            }
            reach = reach.max(start + len);
        }
        let end = first_start + TAU;
        if end > reach + tolerance && end - reach > widest.0 {
            widest = (end - reach, 0.5 * (end + reach));
        }
        self.cyclic = widest.0 == 0.0;
        let seam = if self.cyclic { PI } else { widest.1 };
        // Rotate by −(seam − π) so that the seam lands on the pseudo-angle discontinuity at ±π.
        let (s, c) = (seam - PI).sin_cos();
        self.seam_rotation = (c, s);
        for g in &mut self.scans {
            g.keys.clear();
            g.keys.extend(g.directions.iter().map(|&(x, y)| pseudo_angle(c * x + s * y, c * y - s * x)));
        }
    }
}

/// A monotone stand-in for atan2(y, x) ∈ (−π, π], in (−2, 2]: one division, no trigonometry.
#[inline]
pub(crate) fn pseudo_angle(x: f64, y: f64) -> f64 {
    let l1 = x.abs() + y.abs();
    if l1.is_nan() || l1 <= 0.0 {
        return 0.0;
    }
    let p = y / l1;
    if x >= 0.0 {
        p
    } else if y >= 0.0 {
        2.0 - p
    } else {
        -2.0 - p
    }
}

/// Two merge keys closer than this are a tie (beams of two scanners along one direction).
const KEY_TIE: f64 = 1e-9;

/// True when point `a` comes before point `b` in the merged order: by beam-direction key, and on
/// a tie (the front and rear scanner both looking sideways) counter-clockwise around the robot
/// origin.
#[inline]
fn before(points: &[ScanPoint], keys: &[f64], a: usize, b: usize) -> bool {
    let (ka, kb) = (keys[a], keys[b]);
    if (ka - kb).abs() > KEY_TIE {
        return ka < kb;
    }
    let (pa, pb) = (&points[a], &points[b]);
    pa.x * pb.y - pa.y * pb.x > 0.0
}

/// Merges the per-scan point runs (each already in its own sweep order) into one sequence ordered
/// by beam direction, preserving the order inside each run. `runs` holds half-open index ranges
/// into `points`/`keys`; it is consumed. The merged indices are appended to `order`.
pub(crate) fn merge_runs(points: &[ScanPoint], keys: &[f64], runs: &mut [(usize, usize)], order: &mut Vec<u32>) {
    if let [(start, end)] = runs {
        order.extend(*start as u32..*end as u32);
        return;
    }
    loop {
        let mut best: Option<usize> = None;
        for (j, &(start, end)) in runs.iter().enumerate() {
            if start < end && best.is_none_or(|b| before(points, keys, start, runs[b].0)) {
                best = Some(j);
            }
        }
        let Some(j) = best else { break };
        // Take from run j while it stays before every other head: long stretches in one go.
        // Keys clearly below the smallest other head need no closer look.
        let limit = runs
            .iter()
            .enumerate()
            .filter(|&(k, &(s, e))| k != j && s < e)
            .map(|(_, &(s, _))| keys[s])
            .fold(f64::INFINITY, f64::min);
        let (mut start, end) = runs[j];
        let from = start;
        start += 1;
        loop {
            start += keys[start..end].iter().take_while(|&&key| key < limit - KEY_TIE).count();
            if start < end
                && keys[start] <= limit + KEY_TIE
                && runs.iter().enumerate().all(|(k, &(s, e))| k == j || s >= e || before(points, keys, start, s))
            {
                start += 1;
            } else {
                break;
            }
        }
        order.extend(from as u32..start as u32);
        runs[j].0 = start;
    }
}

/// Splits the sweep-ordered points `[start, end)` of one scan into runs at every pseudo-angle
/// drop of more than half a turn (the sweep crossing the seam), appending them to `runs`.
pub(crate) fn push_runs(keys: &[f64], start: usize, end: usize, runs: &mut Vec<(usize, usize)>) {
    let mut run_start = start;
    for (offset, pair) in keys[start..end].windows(2).enumerate() {
        if pair[1] < pair[0] - 2.0 {
            let i = start + offset + 1;
            runs.push((run_start, i));
            run_start = i;
        }
    }
    if run_start < end {
        runs.push((run_start, end));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pseudo_angle_is_monotone_in_bearing() {
        let mut previous = f64::NEG_INFINITY;
        for i in 1..=720 {
            let theta = -PI + f64::from(i) * PI / 360.0;
            let key = pseudo_angle(3.0 * theta.cos(), 3.0 * theta.sin());
            assert!(key > previous, "not monotone at {theta} rad");
            previous = key;
        }
        assert_eq!(pseudo_angle(0.0, 0.0), 0.0);
    }
}
