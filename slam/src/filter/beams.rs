//! The scan points of one update indexed by bearing from the robot origin ([`BeamIndex`]), for
//! "what does the beam toward this map point hit" queries of the drop rule.

use nalgebra::Point2;

/// The scan points sorted by bearing from the robot origin, for "what does the beam toward
/// this point hit" queries.
pub(crate) struct BeamIndex {
    /// (bearing, range), sorted by bearing.
    beams: Vec<(f64, f64)>,
}

impl BeamIndex {
    pub(crate) fn new(points: &[Point2<f64>]) -> Self {
        let mut beams: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.x.is_finite() && p.y.is_finite())
            .map(|p| (p.y.atan2(p.x), p.coords.norm()))
            .collect();
        beams.sort_by(|a, b| a.0.total_cmp(&b.0));
        BeamIndex { beams }
    }

    /// The range of the point nearest in bearing to `bearing`, if within `tolerance`.
    pub(crate) fn range_at(&self, bearing: f64, tolerance: f64) -> Option<f64> {
        if self.beams.is_empty() {
            return None;
        }
        let n = self.beams.len();
        let i = self.beams.partition_point(|b| b.0 < bearing);
        let neighbours = [i % n, (i + n - 1) % n];
        neighbours
            .iter()
            .map(|&j| {
                let (b, r) = self.beams[j];
                (crate::geometry::wrap_angle(b - bearing).abs(), r)
            })
            .filter(|(d, _)| *d <= tolerance)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, r)| r)
    }
}
