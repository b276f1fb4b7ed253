//! An occupancy grid built from scans at the estimated poses, and collision-free paths on it with
//! the robot's clearance (A* over the cells). Entry points: [`OccupancyGrid`],
//! [`OccupancyGrid::plan`], [`Clearance`].
//!
//! The A* is the grid's own (`Search::astar`), not a general graph search's: it keeps the cost and
//! parent of each cell in arrays the size of the grid (stamped per search, so never cleared)
//! instead of a hash map, which made planning a fifth of a large building's run. It expands
//! cells in the same order as the `pathfinding` crate's `astar` (the same heap, ordered by
//! estimated cost then by the greater cost so far), so it finds the same path. The clearance
//! map the search reads is kept while the grid does not change (a travel tries up to four goals
//! in a row).
//!
//! Paths keep the preferred clearance wherever space allows and come down to the least one only
//! where they must (a door barely wider than the robot): cells closer than the preferred clearance
//! cost much more, cells closer than the soft clearance a little more.
//!
//! The grid is in the map frame and only ever built from what the robot knows: its own scans at
//! its own pose estimates. Unknown cells may be crossed at a higher cost; occupied cells, and
//! cells closer to one than the clearance, never.

use nalgebra::Point2;
use smartrob_slam::Pose2;
use std::cell::RefCell;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Log-odds added to a cell a beam ends in.
const HIT: i16 = 6;
/// Log-odds added to a cell a beam passes through.
const MISS: i16 = -2;
/// Saturation of the log-odds.
const LIMIT: i16 = 60;

/// How far planned paths keep from obstacles, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clearance {
    /// Never closer than this (the body's half width and a margin).
    pub least: f64,
    /// Closer than this only where the path must (each cell pays heavily for the shortfall).
    pub preferred: f64,
    /// Closer than this pays a little (keeps paths off walls in open space).
    pub soft: f64,
}

impl Clearance {
    /// One clearance for all three.
    #[must_use]
    pub fn uniform(clearance: f64) -> Self {
        Clearance { least: clearance, preferred: clearance, soft: clearance + 0.3 }
    }
}

/// A square-celled occupancy grid in the map frame.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    origin: Point2<f64>,
    resolution: f64,
    width: usize,
    height: usize,
    log_odds: Vec<i16>,
    seen: Vec<bool>,
    /// Scratch: the hit cells of the scan being inserted (kept to avoid an allocation per scan).
    hits: Vec<(i32, i32)>,
    /// Cells held occupied whatever the beams say ([`OccupancyGrid::pin_occupied`]).
    pinned: std::collections::HashSet<(i32, i32)>,
    /// Cells closed to planning until [`OccupancyGrid::reopen`] ([`OccupancyGrid::close`]).
    closed: std::collections::BTreeSet<(i32, i32)>,
    /// Changes so far (scans inserted, cells pinned or closed, growths): what the cached clearance map
    /// was computed for.
    version: u64,
    /// Scratch of the planner: the last clearance map and the A* arrays.
    planner: RefCell<Planner>,
}

/// The planner's scratch, reused from one search to the next.
#[derive(Debug, Clone, Default)]
struct Planner {
    /// The last clearance map: (grid version, cap's bits, distances).
    clearance: Option<(u64, u64, Vec<f64>)>,
    search: Search,
}

/// Which cells may end a planned path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalCells {
    /// Only cells a scan has swept free.
    SeenFree,
    /// Also cells never seen (never one seen occupied): for a goal beyond what the scans have
    /// swept, such as the corner of a hall farther from every pose so far than the scanner's
    /// range.
    NotOccupied,
}

/// The state of one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cell {
    /// Never seen.
    Unknown,
    /// Seen free more than occupied.
    Free,
    /// Seen occupied.
    Occupied,
}

impl OccupancyGrid {
    /// An unknown grid covering `[min, max]` at `resolution` metres per cell.
    #[must_use]
    pub fn new(min: Point2<f64>, max: Point2<f64>, resolution: f64) -> Self {
        let width = (((max.x - min.x) / resolution).ceil() as usize).max(1);
        let height = (((max.y - min.y) / resolution).ceil() as usize).max(1);
        OccupancyGrid {
            origin: min,
            resolution,
            width,
            height,
            log_odds: vec![0; width * height],
            seen: vec![false; width * height],
            hits: Vec::new(),
            pinned: std::collections::HashSet::new(),
            closed: std::collections::BTreeSet::new(),
            version: 0,
            planner: RefCell::default(),
        }
    }

    /// An empty grid that grows as scans are inserted (see [`OccupancyGrid::insert_scan_growing`]).
    #[must_use]
    pub fn empty(resolution: f64) -> Self {
        OccupancyGrid {
            origin: Point2::origin(),
            resolution,
            width: 0,
            height: 0,
            log_odds: Vec::new(),
            seen: Vec::new(),
            hits: Vec::new(),
            pinned: std::collections::HashSet::new(),
            closed: std::collections::BTreeSet::new(),
            version: 0,
            planner: RefCell::default(),
        }
    }

    /// Grows the grid (keeping its cells) so that it covers `[min, max]`, with a margin so that
    /// growing stays rare.
    fn cover(&mut self, min: Point2<f64>, max: Point2<f64>) {
        const MARGIN: f64 = 3.0;
        let res = self.resolution;
        let old_max = Point2::new(self.origin.x + self.width as f64 * res, self.origin.y + self.height as f64 * res);
        let empty = self.width == 0;
        if !empty && min.x >= self.origin.x && min.y >= self.origin.y && max.x <= old_max.x && max.y <= old_max.y {
            return;
        }
        let (mut new_min, mut new_max) =
            (min - nalgebra::Vector2::new(MARGIN, MARGIN), max + nalgebra::Vector2::new(MARGIN, MARGIN));
        if !empty {
            // Keep cell boundaries aligned with the old grid.
            new_min.x = self.origin.x - ((self.origin.x - new_min.x.min(self.origin.x)) / res).ceil() * res;
            new_min.y = self.origin.y - ((self.origin.y - new_min.y.min(self.origin.y)) / res).ceil() * res;
            new_max = Point2::new(new_max.x.max(old_max.x), new_max.y.max(old_max.y));
        }
        let mut grown = OccupancyGrid::new(new_min, new_max, res);
        if !empty {
            let dx = ((self.origin.x - grown.origin.x) / res).round() as usize;
            let dy = ((self.origin.y - grown.origin.y) / res).round() as usize;
            for y in 0..self.height {
                let src = y * self.width;
                let dst = (y + dy) * grown.width + dx;
                grown.log_odds[dst..dst + self.width].copy_from_slice(&self.log_odds[src..src + self.width]);
                grown.seen[dst..dst + self.width].copy_from_slice(&self.seen[src..src + self.width]);
            }
        }
        if !empty {
            let dx = ((self.origin.x - grown.origin.x) / res).round() as i32;
            let dy = ((self.origin.y - grown.origin.y) / res).round() as i32;
            grown.pinned = self.pinned.iter().map(|&(x, y)| (x + dx, y + dy)).collect();
            grown.closed = self.closed.iter().map(|&(x, y)| (x + dx, y + dy)).collect();
        }
        grown.hits = std::mem::take(&mut self.hits);
        grown.version = self.version + 1;
        grown.planner = std::mem::take(&mut self.planner);
        *self = grown;
    }

    /// Like [`OccupancyGrid::insert_scan`], growing the grid first so that every beam fits.
    pub fn insert_scan_growing(&mut self, pose_map_robot: Pose2, hits_in_robot: &[Point2<f64>]) {
        let origin = Point2::new(pose_map_robot.x, pose_map_robot.y);
        let (mut min, mut max) = (origin, origin);
        for hit in hits_in_robot {
            let p = pose_map_robot.transform_point(*hit);
            min = Point2::new(min.x.min(p.x), min.y.min(p.y));
            max = Point2::new(max.x.max(p.x), max.y.max(p.y));
        }
        if !(min.x.is_finite() && min.y.is_finite() && max.x.is_finite() && max.y.is_finite()) {
            return;
        }
        self.cover(min, max);
        self.insert_scan(pose_map_robot, hits_in_robot);
    }

    /// Cell index of a point, `None` outside.
    #[must_use]
    pub fn cell_of(&self, p: Point2<f64>) -> Option<(i32, i32)> {
        let cx = ((p.x - self.origin.x) / self.resolution).floor();
        let cy = ((p.y - self.origin.y) / self.resolution).floor();
        (cx >= 0.0 && cy >= 0.0 && (cx as usize) < self.width && (cy as usize) < self.height)
            .then_some((cx as i32, cy as i32))
    }

    /// Centre of a cell.
    #[must_use]
    pub fn centre(&self, c: (i32, i32)) -> Point2<f64> {
        Point2::new(
            self.origin.x + (f64::from(c.0) + 0.5) * self.resolution,
            self.origin.y + (f64::from(c.1) + 0.5) * self.resolution,
        )
    }

    fn index(&self, c: (i32, i32)) -> Option<usize> {
        (c.0 >= 0 && c.1 >= 0 && (c.0 as usize) < self.width && (c.1 as usize) < self.height)
            .then(|| c.1 as usize * self.width + c.0 as usize)
    }

    /// Holds the cells of these map-frame points occupied from now on, whatever later beams
    /// say: things too thin for the beams to keep them occupied (table legs a few centimetres
    /// across, which the rays passing beside them sweep free) that turned out to stay in the way.
    pub fn pin_occupied(&mut self, points: &[Point2<f64>]) {
        self.version += 1;
        for p in points {
            if let Some(c) = self.cell_of(*p) {
                self.pinned.insert(c);
                if let Some(i) = self.index(c) {
                    self.seen[i] = true;
                }
            }
        }
    }

    /// Closes the cells of these map-frame points to planning, as if occupied, until
    /// [`OccupancyGrid::reopen`]: a way the planner finds and the robot does not pass.
    pub fn close(&mut self, points: &[Point2<f64>]) {
        self.version += 1;
        let cells: Vec<(i32, i32)> = points.iter().filter_map(|p| self.cell_of(*p)).collect();
        self.closed.extend(cells);
    }

    /// Opens every closed cell again; false where none was closed.
    pub fn reopen(&mut self) -> bool {
        if self.closed.is_empty() {
            return false;
        }
        self.version += 1;
        self.closed.clear();
        true
    }

    /// The state of a cell (outside the grid: unknown).
    #[must_use]
    pub fn cell(&self, c: (i32, i32)) -> Cell {
        if (!self.pinned.is_empty() && self.pinned.contains(&c))
            || (!self.closed.is_empty() && self.closed.contains(&c))
        {
            return Cell::Occupied;
        }
        match self.index(c) {
            Some(i) if self.seen[i] => {
                if self.log_odds[i] > 0 {
                    Cell::Occupied
                } else {
                    Cell::Free
                }
            }
            _ => Cell::Unknown,
        }
    }

    /// Adds one scan: beams from `pose_map_robot` (the sensor origin is close enough to the robot
    /// origin for a planning grid) to each hit point given in the robot frame. Hits outside the
    /// grid are skipped.
    pub fn insert_scan(&mut self, pose_map_robot: Pose2, hits_in_robot: &[Point2<f64>]) {
        let Some(start) = self.cell_of(Point2::new(pose_map_robot.x, pose_map_robot.y)) else { return };
        self.version += 1;
        let mut hits = std::mem::take(&mut self.hits);
        hits.clear();
        hits.extend(hits_in_robot.iter().filter_map(|hit| self.cell_of(pose_map_robot.transform_point(*hit))));
        for &end in &hits {
            self.trace(start, end);
            let i = end.1 as usize * self.width + end.0 as usize;
            self.log_odds[i] = (self.log_odds[i] + HIT - MISS).min(LIMIT);
            self.seen[i] = true;
        }
        self.hits = hits;
    }

    /// Marks the cells from `a` to `b` (Bresenham, integer steps of the cell index) as passed
    /// through. Both ends lie in the grid, so every cell between them does.
    ///
    /// The two-test form (err += dy on a step in x, err += dx on a step in y) steps the major
    /// axis on every cell: 2·err stays ≥ dy when |dx| ≥ |dy| and ≤ dx when |dy| ≥ |dx|. So the
    /// line has exactly max(|dx|, |dy|) steps, each one major step and, where the test says so,
    /// one minor step: the same cells as the general loop, with one test per cell.
    fn trace(&mut self, a: (i32, i32), b: (i32, i32)) {
        let w = self.width as isize;
        let dx = (b.0 - a.0).abs();
        let dy = -(b.1 - a.1).abs();
        let step_x: isize = if a.0 < b.0 { 1 } else { -1 };
        let step_y: isize = if a.1 < b.1 { w } else { -w };
        let mut i = a.1 as isize * w + a.0 as isize;
        let mut err = dx + dy;
        // Both buffers cover the grid: one bounds check per cell serves the two.
        let log_odds = &mut self.log_odds[..];
        let seen = &mut self.seen[..log_odds.len()];
        let mut pass = |k: isize| {
            let k = k as usize;
            log_odds[k] = (log_odds[k] + MISS).max(-LIMIT);
            seen[k] = true;
        };
        if dx >= -dy {
            for _ in 0..dx {
                pass(i);
                let e2 = 2 * err;
                err += dy;
                i += step_x;
                if e2 <= dx {
                    err += dx;
                    i += step_y;
                }
            }
        } else {
            for _ in 0..-dy {
                pass(i);
                let e2 = 2 * err;
                if e2 >= dy {
                    err += dy;
                    i += step_x;
                }
                err += dx;
                i += step_y;
            }
        }
        pass(i);
    }

    /// The cells hit by at least `hits` scans more than the beams passing through them cleared
    /// (log-odds at least `hits` net hits), in index order: what the scans saw repeatedly.
    pub fn hit_cells(&self, hits: u8) -> impl Iterator<Item = (i32, i32)> + '_ {
        let least = i16::from(hits) * HIT;
        self.log_odds
            .iter()
            .enumerate()
            .filter(move |&(_, &l)| l >= least)
            .map(|(i, _)| ((i % self.width) as i32, (i / self.width) as i32))
    }

    /// True when the cell and every cell within `radius` cells of it (a square) were seen free.
    #[must_use]
    pub fn seen_free_around(&self, c: (i32, i32), radius: i32) -> bool {
        (-radius..=radius).all(|dy| (-radius..=radius).all(|dx| self.cell((c.0 + dx, c.1 + dy)) == Cell::Free))
    }

    /// Distance (metres, 8-neighbour chamfer) from each cell to the nearest occupied cell, capped
    /// at `cap`.
    fn obstacle_distance(&self, cap: f64, mut dist: Vec<f64>) -> Vec<f64> {
        dist.clear();
        dist.resize(self.width * self.height, cap);
        let mut queue = std::collections::VecDeque::new();
        for (i, d) in dist.iter_mut().enumerate() {
            if self.seen[i] && self.log_odds[i] > 0 {
                *d = 0.0;
                queue.push_back(i);
            }
        }
        for &c in self.pinned.iter().chain(&self.closed) {
            if let Some(i) = self.index(c) {
                if dist[i] > 0.0 {
                    dist[i] = 0.0;
                    queue.push_back(i);
                }
            }
        }
        let r = self.resolution;
        let steps = [
            (1i32, 0i32, r),
            (-1, 0, r),
            (0, 1, r),
            (0, -1, r),
            (1, 1, r * 1.5),
            (1, -1, r * 1.5),
            (-1, 1, r * 1.5),
            (-1, -1, r * 1.5),
        ];
        // A label-correcting sweep: cheap and exact enough for clearance checks.
        while let Some(i) = queue.pop_front() {
            let (x, y) = ((i % self.width) as i32, (i / self.width) as i32);
            for (dx, dy, c) in steps {
                if let Some(j) = self.index((x + dx, y + dy)) {
                    let d = dist[i] + c;
                    if d < dist[j] {
                        dist[j] = d;
                        queue.push_back(j);
                    }
                }
            }
        }
        dist
    }

    /// A collision-free path from `from` to the free cell nearest `to` (within `goal_radius`)
    /// that keeps at least `clearance.least` from every occupied cell, and the preferred
    /// clearance wherever it can. Waypoints in the map frame,
    /// starting at `from`. `None` when no such path exists.
    #[must_use]
    pub fn plan(
        &self,
        from: Point2<f64>,
        to: Point2<f64>,
        clearance: Clearance,
        goal_radius: f64,
    ) -> Option<Vec<Point2<f64>>> {
        self.plan_to(from, to, clearance, goal_radius, GoalCells::SeenFree)
    }

    /// As [`OccupancyGrid::plan`], with the goal cell taken from `goal`.
    #[must_use]
    pub fn plan_to(
        &self,
        from: Point2<f64>,
        to: Point2<f64>,
        clearance: Clearance,
        goal_radius: f64,
        goal: GoalCells,
    ) -> Option<Vec<Point2<f64>>> {
        let start = self.cell_of(from)?;
        let Clearance { least: clearance, preferred, soft } = clearance;
        let preferred = preferred.max(clearance);
        let cap = soft.max(preferred) + 0.5;
        let mut planner = self.planner.borrow_mut();
        let Planner { clearance: cached, search } = &mut *planner;
        let fresh =
            cached.as_ref().is_some_and(|(version, bits, _)| *version == self.version && *bits == cap.to_bits());
        if !fresh {
            let buffer = cached.take().map(|(_, _, d)| d).unwrap_or_default();
            *cached = Some((self.version, cap.to_bits(), self.obstacle_distance(cap, buffer)));
        }
        let dist = &cached.as_ref().expect("the clearance map was computed above").2[..];
        let passable = |c: (i32, i32), need: f64| self.index(c).is_some_and(|i| dist[i] >= need);
        // The start may lie inside the clearance band (the robot is following a wall): allow a
        // smaller clearance there.
        if !passable(start, clearance * 0.5) {
            return None;
        }
        let goal_cells_with = |need: f64| -> Option<Vec<(i32, i32)>> {
            let mut cells = Vec::new();
            let rad = (goal_radius / self.resolution).ceil() as i32;
            let g = self.cell_of(to)?;
            for dy in -rad..=rad {
                for dx in -rad..=rad {
                    let c = (g.0 + dx, g.1 + dy);
                    if f64::from(dx * dx + dy * dy).sqrt() * self.resolution <= goal_radius
                        && passable(c, need)
                        && match self.cell(c) {
                            Cell::Free => true,
                            Cell::Unknown => goal == GoalCells::NotOccupied,
                            Cell::Occupied => false,
                        }
                    {
                        cells.push(c);
                    }
                }
            }
            Some(cells)
        };
        // A goal with the preferred clearance if there is one, else with the least.
        let mut goal_cells = goal_cells_with(preferred)?;
        if goal_cells.is_empty() {
            goal_cells = goal_cells_with(clearance)?;
        }
        let goal = *goal_cells.iter().min_by_key(|c| {
            (c.0 - self.cell_of(to).map_or(0, |g| g.0)).pow(2) + (c.1 - self.cell_of(to).map_or(0, |g| g.1)).pow(2)
        })?;
        let near = (clearance / self.resolution) as i32 * 2;
        // Moving into cell `i` at `n`, `base` the step's length cost: its cost, `None` where
        // the cell is too close to an obstacle.
        let step_cost = |n: (i32, i32), i: usize, base: u32| -> Option<u32> {
            let near_start = (n.0 - start.0).abs() + (n.1 - start.1).abs() <= near;
            let need = if near_start { clearance * 0.5 } else { clearance };
            if dist[i] < need {
                return None;
            }
            let mut cost = base;
            if !self.seen[i] {
                cost *= 3;
            }
            if dist[i] < soft {
                cost += ((soft - dist[i]) / self.resolution) as u32 * 3;
            }
            if dist[i] < preferred {
                cost += ((preferred - dist[i]) / self.resolution).ceil() as u32 * 40;
            }
            Some(cost)
        };
        let heuristic = |c: (i32, i32)| {
            let (dx, dy) = ((c.0 - goal.0).unsigned_abs(), (c.1 - goal.1).unsigned_abs());
            10 * dx.max(dy) + 4 * dx.min(dy)
        };
        let cells = search.astar(self.width, self.height, start, goal, step_cost, heuristic)?;
        let mut path = vec![from];
        // Keep every fourth cell: the follower smooths the rest.
        for (k, c) in cells.iter().enumerate().skip(1) {
            if k % 4 == 0 || k + 1 == cells.len() {
                path.push(self.centre(*c));
            }
        }
        Some(path)
    }
}

/// One entry of the A* queue: a cell reached at `cost`, `estimated` with the heuristic added.
/// Ordered as the `pathfinding` crate orders its entries (the least estimate first, then the
/// greatest cost), so that both expand cells in the same order.
#[derive(Debug, Clone, Copy)]
struct Queued {
    estimated: u32,
    cost: u32,
    cell: u32,
}

impl PartialEq for Queued {
    fn eq(&self, other: &Self) -> bool {
        self.estimated == other.estimated && self.cost == other.cost
    }
}

impl Eq for Queued {}

impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Queued {
    fn cmp(&self, other: &Self) -> Ordering {
        other.estimated.cmp(&self.estimated).then_with(|| self.cost.cmp(&other.cost))
    }
}

/// The A* arrays over the grid's cells: the best cost so far and the parent of each cell
/// reached in the search stamped `epoch` (cells with another stamp are unreached).
#[derive(Debug, Clone, Default)]
struct Search {
    epoch: u32,
    stamp: Vec<u32>,
    cost: Vec<u32>,
    parent: Vec<u32>,
    queue: BinaryHeap<Queued>,
}

/// No parent (the start).
const NO_PARENT: u32 = u32::MAX;

/// The eight moves between cells, in the order they are tried, with their length costs
/// (10 straight, 14 diagonal).
const MOVES: [(i32, i32, u32); 8] =
    [(1, 0, 10), (-1, 0, 10), (0, 1, 10), (0, -1, 10), (1, 1, 14), (1, -1, 14), (-1, 1, 14), (-1, -1, 14)];

impl Search {
    /// The cheapest path of cells from `start` to `goal` on a `width` × `height` grid (both
    /// ends included), `step_cost(cell, index, length cost)` the cost of moving into a cell
    /// (`None`: impassable), `heuristic` a lower bound of the cost to the goal.
    fn astar(
        &mut self,
        width: usize,
        height: usize,
        start: (i32, i32),
        goal: (i32, i32),
        step_cost: impl Fn((i32, i32), usize, u32) -> Option<u32>,
        heuristic: impl Fn((i32, i32)) -> u32,
    ) -> Option<Vec<(i32, i32)>> {
        let cells = width * height;
        if self.stamp.len() != cells || self.epoch == u32::MAX {
            self.stamp.clear();
            self.stamp.resize(cells, 0);
            self.cost.resize(cells, 0);
            self.parent.resize(cells, NO_PARENT);
            self.epoch = 0;
        }
        self.epoch += 1;
        let epoch = self.epoch;
        let index = |c: (i32, i32)| {
            (c.0 >= 0 && c.1 >= 0 && (c.0 as usize) < width && (c.1 as usize) < height)
                .then(|| c.1 as usize * width + c.0 as usize)
        };
        let at = |i: usize| ((i % width) as i32, (i / width) as i32);
        let first = index(start)?;
        self.queue.clear();
        self.queue.push(Queued { estimated: 0, cost: 0, cell: first as u32 });
        self.stamp[first] = epoch;
        self.cost[first] = 0;
        self.parent[first] = NO_PARENT;
        while let Some(Queued { cost, cell, .. }) = self.queue.pop() {
            let i = cell as usize;
            let c = at(i);
            if c == goal {
                let mut path = vec![c];
                let mut k = self.parent[i];
                while k != NO_PARENT {
                    path.push(at(k as usize));
                    k = self.parent[k as usize];
                }
                path.reverse();
                return Some(path);
            }
            // A cell queued again on a cheaper way: only its cheapest entry expands it.
            if cost > self.cost[i] {
                continue;
            }
            for (dx, dy, base) in MOVES {
                let n = (c.0 + dx, c.1 + dy);
                let Some(j) = index(n) else { continue };
                let Some(step) = step_cost(n, j, base) else { continue };
                let new_cost = cost + step;
                if self.stamp[j] == epoch && self.cost[j] <= new_cost {
                    continue;
                }
                self.stamp[j] = epoch;
                self.cost[j] = new_cost;
                self.parent[j] = cell;
                self.queue.push(Queued { estimated: new_cost + heuristic(n), cost: new_cost, cell: j as u32 });
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The general two-test Bresenham loop (Zingl 2012), stopping at the end cell.
    fn bresenham_cells(a: (i32, i32), b: (i32, i32)) -> Vec<(i32, i32)> {
        let (dx, dy) = ((b.0 - a.0).abs(), -(b.1 - a.1).abs());
        let (sx, sy) = (if a.0 < b.0 { 1 } else { -1 }, if a.1 < b.1 { 1 } else { -1 });
        let (mut c, mut err, mut cells) = (a, dx + dy, Vec::new());
        loop {
            cells.push(c);
            if c == b {
                return cells;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                c.0 += sx;
            }
            if e2 <= dx {
                err += dx;
                c.1 += sy;
            }
        }
    }

    /// `trace` (one test per cell) passes through the cells of the general loop, once each,
    /// for every end cell within 40 cells of the start.
    #[test]
    fn trace_passes_the_cells_of_the_general_bresenham_loop() {
        let start = (40, 40);
        for x in 0..=80 {
            for y in 0..=80 {
                let mut grid = OccupancyGrid::new(Point2::new(0.0, 0.0), Point2::new(8.1, 8.1), 0.1);
                grid.trace(start, (x, y));
                let mut expected = vec![0i16; grid.log_odds.len()];
                for c in bresenham_cells(start, (x, y)) {
                    expected[c.1 as usize * grid.width + c.0 as usize] += MISS;
                }
                assert_eq!(grid.log_odds, expected, "line from {start:?} to {:?}", (x, y));
                let seen: Vec<bool> = expected.iter().map(|&v| v != 0).collect();
                assert_eq!(grid.seen, seen, "line from {start:?} to {:?}", (x, y));
            }
        }
    }

    /// A 6 m × 4 m room with a 1 m thick wall across the middle that leaves a 1.5 m gap at the top.
    fn room_scan_grid() -> OccupancyGrid {
        let mut grid = OccupancyGrid::new(Point2::new(-1.0, -1.0), Point2::new(7.0, 5.0), 0.05);
        let mut walls: Vec<Point2<f64>> = Vec::new();
        let mut k = 0.0;
        while k <= 6.0 {
            walls.push(Point2::new(k, 0.0));
            walls.push(Point2::new(k, 4.0));
            k += 0.02;
        }
        let mut k = 0.0;
        while k <= 4.0 {
            walls.push(Point2::new(0.0, k));
            walls.push(Point2::new(6.0, k));
            if k <= 2.5 {
                walls.push(Point2::new(3.0, k));
            }
            k += 0.02;
        }
        // Scans from several poses; the dividing wall occludes what lies behind it.
        let visible = |from: Point2<f64>, p: Point2<f64>| {
            if (from.x - 3.0) * (p.x - 3.0) >= 0.0 || (p.x - 3.0).abs() < 1e-9 {
                return true;
            }
            let t = (3.0 - from.x) / (p.x - from.x);
            from.y + t * (p.y - from.y) > 2.55
        };
        for pose in
            [Pose2::new(1.5, 2.0, 0.0), Pose2::new(4.5, 2.0, 0.0), Pose2::new(2.2, 3.4, 0.0), Pose2::new(3.8, 3.4, 0.0)]
        {
            let origin = Point2::new(pose.x, pose.y);
            let hits: Vec<Point2<f64>> =
                walls.iter().filter(|p| visible(origin, **p)).map(|p| pose.inverse_transform_point(*p)).collect();
            grid.insert_scan(pose, &hits);
        }
        grid
    }

    #[test]
    fn plan_goes_around_the_dividing_wall() {
        let grid = room_scan_grid();
        let path = grid
            .plan(Point2::new(1.5, 1.0), Point2::new(4.5, 1.0), Clearance::uniform(0.4), 0.3)
            .expect("a path through the gap");
        let top = path.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        assert!(top > 2.6, "path must pass the gap above y = 2.5, highest point {top:.2} m");
        for p in &path {
            assert!(p.x > 0.35 && p.x < 5.65 && p.y > 0.35 && p.y < 3.65, "waypoint {p} too close to a wall");
        }
        assert!((path.last().unwrap() - Point2::new(4.5, 1.0)).norm() < 0.35);
    }

    /// Closed cells across the only way between the two rooms: no plan until they are opened
    /// again; the grid's growth keeps them.
    #[test]
    fn closed_cells_keep_plans_out_until_reopened() {
        let mut grid = room_scan_grid();
        let (from, to) = (Point2::new(1.5, 1.0), Point2::new(4.5, 1.0));
        assert!(grid.plan(from, to, Clearance::uniform(0.4), 0.3).is_some());
        assert!(!grid.reopen(), "nothing closed yet");
        // Across the gap above the dividing wall at x = 3.
        let barrier: Vec<Point2<f64>> = (0..=24).map(|k| Point2::new(3.01, 2.5 + 0.05 * f64::from(k))).collect();
        grid.close(&barrier);
        assert!(grid.plan(from, to, Clearance::uniform(0.4), 0.3).is_none(), "the way is closed");
        grid.insert_scan_growing(Pose2::new(1.5, 1.0, 0.0), &[Point2::new(12.0, 0.0)]);
        assert!(grid.plan(from, to, Clearance::uniform(0.4), 0.3).is_none(), "closed after growth too");
        assert!(grid.reopen());
        assert!(grid.plan(from, to, Clearance::uniform(0.4), 0.3).is_some(), "open again");
        assert!(!grid.reopen());
    }

    /// A row of table legs across the left room, pinned: the beams passing through their
    /// cells do not free them, the grid's growth keeps them, and a plan goes round them.
    #[test]
    fn pinned_cells_stay_occupied_through_beams_and_growth_and_paths_go_round_them() {
        let mut grid = room_scan_grid();
        // Legs across the room at x = 1.5 from y = 0.3 to 2.4, every 0.3 m, 1.6 m left free at
        // the top.
        // (Off the cells' boundaries, which the growth's new origin may round either way.)
        let legs: Vec<Point2<f64>> = (1..=8).map(|k| Point2::new(1.52, 0.3 * f64::from(k) + 0.01)).collect();
        let from = Point2::new(0.7, 1.0);
        let free_path = grid.plan(from, Point2::new(2.3, 1.0), Clearance::uniform(0.3), 0.2).expect("a path");
        assert!(free_path.iter().all(|p| p.y < 1.6), "unpinned, the straight way: {free_path:?}");
        grid.pin_occupied(&legs);
        // A scan from the left whose beams run through the legs' cells to the wall at x = 3.
        let pose = Pose2::new(0.7, 1.0, 0.0);
        let hits: Vec<Point2<f64>> = (0..=20).map(|i| Point2::new(2.3, -1.0 + 0.1 * f64::from(i))).collect();
        grid.insert_scan_growing(pose, &hits);
        for leg in &legs {
            assert_eq!(grid.cell(grid.cell_of(*leg).unwrap()), Cell::Occupied, "leg at {leg}");
        }
        // Growing the grid (a scan far outside it) keeps them where they were.
        grid.insert_scan_growing(Pose2::new(0.7, 1.0, 0.0), &[Point2::new(12.0, 0.0)]);
        for leg in &legs {
            assert_eq!(grid.cell(grid.cell_of(*leg).unwrap()), Cell::Occupied, "after growth: leg at {leg}");
        }
        let path = grid.plan(from, Point2::new(2.3, 1.0), Clearance::uniform(0.3), 0.2).expect("a way round");
        let top = path.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        assert!(top > 2.6, "round the top of the row: highest point {top:.2} m");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]
        /// The grid's own A* finds exactly the path of the `pathfinding` crate's `astar` (the
        /// planner's results before it had its own) on random grids with walls, costly cells
        /// and ties, or no path where that finds none.
        #[test]
        fn the_grid_astar_finds_the_path_of_the_pathfinding_crate(
            width in 2usize..40,
            height in 2usize..40,
            seed in 0u64..u64::MAX,
            blocked in 0.0f64..0.5,
        ) {
            // A splitmix64 stream from the seed: uniform in [0, 1).
            let mut state = seed;
            let mut uniform = || {
                state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
                let mut z = state;
                z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
                (z ^ (z >> 31)) as f64 / 2f64.powi(64)
            };
            // Per cell: impassable, or an extra cost (mostly none, so that ties abound).
            let cells: Vec<Option<u32>> = (0..width * height)
                .map(|_| (uniform() >= blocked).then(|| if uniform() < 0.8 { 0 } else { (uniform() * 50.0) as u32 }))
                .collect();
            let mut pick = || ((uniform() * width as f64) as i32, (uniform() * height as f64) as i32);
            let (start, goal) = (pick(), pick());
            let index = |c: (i32, i32)| {
                (c.0 >= 0 && c.1 >= 0 && (c.0 as usize) < width && (c.1 as usize) < height)
                    .then(|| c.1 as usize * width + c.0 as usize)
            };
            let step_cost = |_: (i32, i32), i: usize, base: u32| cells[i].map(|extra| base + extra);
            let heuristic = |c: (i32, i32)| {
                let (dx, dy) = ((c.0 - goal.0).unsigned_abs(), (c.1 - goal.1).unsigned_abs());
                10 * dx.max(dy) + 4 * dx.min(dy)
            };
            let successors = |&c: &(i32, i32)| {
                MOVES
                    .iter()
                    .filter_map(|&(dx, dy, base)| {
                        let n = (c.0 + dx, c.1 + dy);
                        let i = index(n)?;
                        step_cost(n, i, base).map(|cost| (n, cost))
                    })
                    .collect::<Vec<_>>()
            };
            let expected = pathfinding::prelude::astar(&start, successors, |c| heuristic(*c), |c| *c == goal)
                .map(|(path, _)| path);
            let mut search = Search::default();
            // Twice with the same scratch: a second search must not see the first's cells.
            for _ in 0..2 {
                let found = search.astar(width, height, start, goal, step_cost, heuristic);
                proptest::prop_assert_eq!(&found, &expected);
            }
        }
    }

    #[test]
    fn no_path_when_the_gap_is_too_narrow() {
        let grid = room_scan_grid();
        // A clearance of 0.8 m does not fit through a 1.5 m gap.
        assert!(grid.plan(Point2::new(1.5, 1.0), Point2::new(4.5, 1.0), Clearance::uniform(0.8), 0.3).is_none());
    }

    /// A 2 m wide hall swept by scans only up to x = 4 m (the walls beyond were out of range):
    /// a goal at x = 7 m lies in cells never seen. `plan` wants a goal cell seen free;
    /// `plan_to` with `GoalCells::NotOccupied` takes the unseen one, but never one seen occupied.
    #[test]
    fn a_goal_never_swept_is_planned_to_only_into_unknown() {
        let mut grid = OccupancyGrid::new(Point2::new(-1.0, -1.0), Point2::new(9.0, 3.0), 0.05);
        let hits: Vec<Point2<f64>> = (0..=80)
            .flat_map(|i| {
                let x = 0.05 * f64::from(i);
                [Point2::new(x, 0.0), Point2::new(x, 2.0)]
            })
            .collect();
        let pose = Pose2::new(0.5, 1.0, 0.0);
        let in_robot: Vec<Point2<f64>> = hits.iter().map(|p| pose.inverse_transform_point(*p)).collect();
        for _ in 0..3 {
            grid.insert_scan(pose, &in_robot);
        }
        let (from, goal, clearance) = (Point2::new(0.5, 1.0), Point2::new(7.0, 1.0), Clearance::uniform(0.4));
        assert_eq!(grid.cell(grid.cell_of(goal).unwrap()), Cell::Unknown);
        assert!(grid.plan(from, goal, clearance, 0.3).is_none(), "the goal was never seen free");
        let path =
            grid.plan_to(from, goal, clearance, 0.3, GoalCells::NotOccupied).expect("a path into the unseen hall");
        assert!((path.last().unwrap() - goal).norm() < 0.35, "path ends at {}", path.last().unwrap());
        for p in &path {
            assert!(p.y > 0.35 && p.y < 1.65, "waypoint {p} too close to a wall");
        }
        // A goal on a wall seen occupied stays out of reach either way.
        let wall = Point2::new(2.0, 0.0);
        assert!(grid.plan_to(from, wall, Clearance::uniform(0.0), 0.02, GoalCells::NotOccupied).is_none());
    }

    #[test]
    fn growing_grid_equals_a_grid_built_at_full_size() {
        let poses = [Pose2::new(0.0, 0.0, 0.3), Pose2::new(6.0, -4.0, 2.0), Pose2::new(-9.0, 7.5, -1.0)];
        let hits: Vec<Point2<f64>> =
            (0..60).map(|i| Point2::new(2.0 + 0.1 * f64::from(i), -1.5 + 0.05 * f64::from(i))).collect();
        let mut growing = OccupancyGrid::empty(0.05);
        for pose in poses {
            growing.insert_scan_growing(pose, &hits);
        }
        let mut full = OccupancyGrid::new(
            growing.origin,
            growing.origin + nalgebra::Vector2::new(growing.width as f64 * 0.05, growing.height as f64 * 0.05),
            0.05,
        );
        for pose in poses {
            full.insert_scan(pose, &hits);
        }
        assert_eq!((growing.width, growing.height), (full.width, full.height));
        assert_eq!(growing.log_odds, full.log_odds);
        assert_eq!(growing.seen, full.seen);
    }

    #[test]
    fn cells_are_classified() {
        let grid = room_scan_grid();
        assert_eq!(grid.cell(grid.cell_of(Point2::new(1.0, 1.0)).unwrap()), Cell::Free);
        assert_eq!(grid.cell(grid.cell_of(Point2::new(3.0, 1.0)).unwrap()), Cell::Occupied);
        assert_eq!(grid.cell(grid.cell_of(Point2::new(6.5, 4.5)).unwrap()), Cell::Unknown);
    }
}
