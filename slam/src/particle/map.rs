//! One particle's line map, persistent and shared copy-on-write between particles
//! ([`LineMap`]): the lines by id in an `rpds` red-black tree (each a 2×2 EKF in (α, r) with
//! its seen extent, counters and corner links, [`MapEntry`]), a spatial index of grid cells
//! (cell, id) in a second tree, and the set of lines seen few enough times to be dropped.
//!
//! Cloning a map is O(1) (three reference-counted roots); changing one line copies the
//! O(log n) tree nodes on its path and nothing else, so particles that descend from one
//! ancestor share every line neither of them changed since. The trees are ordered, so every
//! iteration is deterministic (lines in id order).

use crate::geometry::{Line, Segment};
use crate::map::{LineId, MapLine, SegmentExtent};
use nalgebra::{Matrix2, Point2};
use rpds::{RedBlackTreeMapSync, RedBlackTreeSetSync};

/// A grid cell of the spatial index: (⌊x / cell⌋, ⌊y / cell⌋).
pub(crate) type Cell = (i32, i32);

/// One map line of one particle.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MapEntry {
    /// The line in the map frame.
    pub line: Line,
    /// Its covariance of (α, r), given the particle's trajectory.
    pub covariance: Matrix2<f64>,
    /// Seen extent: endpoints on `line`, ordered by abscissa.
    pub segment: Segment,
    /// Observations fused (the creating one included).
    pub observations: u32,
    /// Update step of creation and of the last match.
    pub created_step: u64,
    pub last_seen_step: u64,
    /// Lines an extracted corner linked to this one (possibly ids no longer in the map).
    pub links: Vec<LineId>,
    /// The index cells it is registered in.
    cells: Vec<Cell>,
}

impl MapEntry {
    /// A new entry (not yet registered in any cell).
    pub fn new(line: Line, covariance: Matrix2<f64>, segment: Segment, step: u64) -> Self {
        MapEntry {
            line,
            covariance,
            segment,
            observations: 1,
            created_step: step,
            last_seen_step: step,
            links: Vec::new(),
            cells: Vec::new(),
        }
    }

    /// The seen extent as an abscissa interval on `line`.
    pub fn extent(&self) -> SegmentExtent {
        SegmentExtent::of_points(self.line, self.segment[0], self.segment[1])
    }

    /// Sets the line estimate and re-projects the endpoints onto it.
    pub fn set_line(&mut self, line: Line, covariance: Matrix2<f64>) {
        self.line = line;
        self.covariance = covariance;
        let [a, b] = self.segment.map(|p| line.project(p)).points();
        self.segment = if line.abscissa(a) <= line.abscissa(b) { Segment::new(a, b) } else { Segment::new(b, a) };
    }

    /// The public snapshot.
    pub fn to_map_line(&self, id: LineId) -> MapLine {
        MapLine {
            id,
            line: self.line,
            covariance: self.covariance,
            segment: self.segment,
            observations: self.observations,
        }
    }
}

/// A particle's map: lines, spatial index and young lines, all persistent.
#[derive(Debug, Clone)]
pub(crate) struct LineMap {
    lines: RedBlackTreeMapSync<LineId, MapEntry>,
    index: RedBlackTreeSetSync<(i32, i32, LineId)>,
    /// Lines with at most `young_limit` observations (suspects of the drop rule).
    young: RedBlackTreeSetSync<LineId>,
    young_limit: u32,
    cell: f64,
}

impl LineMap {
    /// An empty map with index cells of `cell` metres (clamped to at least 0.1 m) whose lines
    /// with at most `young_limit` observations are kept in the young set.
    pub fn new(cell: f64, young_limit: u32) -> Self {
        LineMap {
            lines: RedBlackTreeMapSync::new_sync(),
            index: RedBlackTreeSetSync::new_sync(),
            young: RedBlackTreeSetSync::new_sync(),
            young_limit,
            cell: if cell.is_finite() { cell.max(0.1) } else { 2.0 },
        }
    }

    pub fn len(&self) -> usize {
        self.lines.size()
    }

    pub fn get(&self, id: LineId) -> Option<&MapEntry> {
        self.lines.get(&id)
    }

    /// Lines in id order.
    pub fn iter(&self) -> impl Iterator<Item = (LineId, &MapEntry)> {
        self.lines.iter().map(|(id, e)| (*id, e))
    }

    /// Lines with at most the young limit of observations, in id order.
    pub fn young(&self) -> impl Iterator<Item = LineId> + '_ {
        self.young.iter().copied()
    }

    /// True when both maps share the same line tree root (no line differs, nothing copied).
    #[cfg(test)]
    pub fn shares_lines_with(&self, other: &LineMap) -> bool {
        self.lines.ptr_eq(&other.lines) && self.index.ptr_eq(&other.index)
    }

    fn cell_of(&self, p: Point2<f64>) -> Cell {
        let f = |v: f64| (v / self.cell).floor().clamp(-1e9, 1e9) as i32;
        (f(p.x), f(p.y))
    }

    /// The cells a segment passes through (sampled at a quarter cell), sorted, deduplicated.
    fn cells_of(&self, segment: Segment) -> Vec<Cell> {
        let [a, b] = segment.points();
        let length = (b - a).norm();
        if !length.is_finite() {
            return Vec::new();
        }
        let n = ((length / (0.25 * self.cell)).ceil() as usize).clamp(1, 4000);
        let mut cells: Vec<Cell> = (0..=n).map(|k| self.cell_of(a + (b - a) * (k as f64 / n as f64))).collect();
        cells.sort_unstable();
        cells.dedup();
        cells
    }

    /// Inserts or replaces a line, keeping the index and the young set in step.
    pub fn insert(&mut self, id: LineId, mut entry: MapEntry) {
        let cells = self.cells_of(entry.segment);
        let old_cells = self.lines.get(&id).map(|e| e.cells.clone()).unwrap_or_default();
        if old_cells != cells {
            for c in &old_cells {
                if cells.binary_search(c).is_err() {
                    self.index.remove_mut(&(c.0, c.1, id));
                }
            }
            for c in &cells {
                if old_cells.binary_search(c).is_err() {
                    self.index.insert_mut((c.0, c.1, id));
                }
            }
        }
        entry.cells = cells;
        let young = entry.observations <= self.young_limit;
        if young {
            if !self.young.contains(&id) {
                self.young.insert_mut(id);
            }
        } else if self.young.contains(&id) {
            self.young.remove_mut(&id);
        }
        self.lines.insert_mut(id, entry);
    }

    /// Removes a line; `None` when it was not there.
    pub fn remove(&mut self, id: LineId) -> Option<MapEntry> {
        let entry = self.lines.get(&id)?.clone();
        for c in &entry.cells {
            self.index.remove_mut(&(c.0, c.1, id));
        }
        self.young.remove_mut(&id);
        self.lines.remove_mut(&id);
        Some(entry)
    }

    /// The ids of lines registered in a cell within `reach` metres of the segment's bounding
    /// box (every line with a point that near), sorted and deduplicated into `out`.
    pub fn near(&self, segment: Segment, reach: f64, out: &mut Vec<LineId>) {
        out.clear();
        let [a, b] = segment.points();
        let reach = if reach.is_finite() { reach.clamp(0.0, 1e4) } else { 0.0 };
        let lo = self.cell_of(Point2::new(a.x.min(b.x) - reach, a.y.min(b.y) - reach));
        let hi = self.cell_of(Point2::new(a.x.max(b.x) + reach, a.y.max(b.y) + reach));
        // A degenerate (huge) box would walk millions of cells: cap it.
        if (i64::from(hi.0) - i64::from(lo.0) + 1) * (i64::from(hi.1) - i64::from(lo.1) + 1) > 10_000 {
            out.extend(self.lines.keys().copied());
            return;
        }
        for cx in lo.0..=hi.0 {
            for cy in lo.1..=hi.1 {
                out.extend(self.index.range((cx, cy, LineId(0))..=(cx, cy, LineId(u32::MAX))).map(|k| k.2));
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(a: [f64; 2], b: [f64; 2]) -> MapEntry {
        let (a, b) = (Point2::new(a[0], a[1]), Point2::new(b[0], b[1]));
        let line = Line::through(a, b).unwrap();
        MapEntry::new(line, Matrix2::identity() * 1e-4, Segment::new(line.project(a), line.project(b)), 0)
    }

    #[test]
    fn index_finds_near_lines_and_forgets_removed_ones() {
        let mut map = LineMap::new(1.0, 1);
        map.insert(LineId(0), entry([0.0, 0.0], [5.0, 0.0]));
        map.insert(LineId(1), entry([0.0, 10.0], [5.0, 10.0]));
        let mut out = Vec::new();
        map.near(Segment::new(Point2::new(2.0, 0.5), Point2::new(3.0, 0.5)), 0.6, &mut out);
        assert_eq!(out, vec![LineId(0)]);
        map.near(Segment::new(Point2::new(0.0, 0.5), Point2::new(0.0, 9.5)), 0.6, &mut out);
        assert_eq!(out, vec![LineId(0), LineId(1)]);
        map.remove(LineId(0));
        map.near(Segment::new(Point2::new(2.0, 0.5), Point2::new(3.0, 0.5)), 0.6, &mut out);
        assert!(out.is_empty(), "{out:?}");
        assert_eq!(map.young().collect::<Vec<_>>(), vec![LineId(1)]);
    }

    #[test]
    fn a_moved_line_is_reindexed() {
        let mut map = LineMap::new(1.0, 1);
        map.insert(LineId(3), entry([0.0, 0.0], [1.0, 0.0]));
        let mut e = map.get(LineId(3)).unwrap().clone();
        e.segment = Segment::new(Point2::new(0.0, 0.0), Point2::new(6.0, 0.0));
        e.observations = 2;
        map.insert(LineId(3), e);
        let mut out = Vec::new();
        map.near(Segment::new(Point2::new(5.5, 0.2), Point2::new(5.8, 0.2)), 0.1, &mut out);
        assert_eq!(out, vec![LineId(3)]);
        assert_eq!(map.young().count(), 0);
    }

    #[test]
    fn clones_share_until_written() {
        let mut map = LineMap::new(1.0, 1);
        for k in 0..50 {
            map.insert(LineId(k), entry([f64::from(k), 0.0], [f64::from(k), 1.0]));
        }
        let mut copy = map.clone();
        assert!(copy.shares_lines_with(&map));
        let mut e = copy.get(LineId(7)).unwrap().clone();
        e.observations += 1;
        copy.insert(LineId(7), e);
        assert!(!copy.shares_lines_with(&map));
        assert_eq!(map.get(LineId(7)).unwrap().observations, 1);
        assert_eq!(copy.get(LineId(7)).unwrap().observations, 2);
    }
}
