//! Chains of map segments joined at corners, and their open ends: the frontiers where the
//! explorer gathers new information (the SmartROB-2 paper, figure 2). Entry points:
//! [`build_chains`], [`build_chains_with_sides`], [`SideCoverage`], [`Chain`], [`OpenEnd`],
//! [`ChainConfig`].
//!
//! An end of a map segment is joined when one of these holds:
//! - **Corner**: its line and another's intersect (at an angle of at least
//!   [`ChainConfig::min_corner_angle`]) near an endpoint of both segments: an end falling short
//!   of the intersection by at most [`ChainConfig::link_tolerance`] when an extracted corner
//!   linked them, by at most the tighter [`ChainConfig::corner_tolerance`] on geometry alone, an
//!   end running on past it by at most [`ChainConfig::max_corner_overshoot`] (more at shallow
//!   angles: [`ChainConfig::corner_overshoot_offset`], even where that is more than the
//!   tolerance). Both ends are joined. A segment that runs on
//!   past another's end by more is the bar of a T-junction (below), its own end still open: a
//!   wall that goes on beyond a room's corner to a door jamb.
//! - **Shallow continuation**: lines at less than [`ChainConfig::min_corner_angle`] (where their
//!   intersection is too uncertain to place a corner) whose ends lie within
//!   [`ChainConfig::corner_tolerance`] of each other, each end within
//!   [`ChainConfig::continuation_offset`] of the other's line, the segments running away from
//!   each other: one contour bending slightly (a blunt vertex of a polygon, a wall seen as two
//!   pieces), the short stretch between them too short to extract and too narrow to explore.
//!   Both ends are joined.
//! - **Shallow overlap**: an end that nothing above joined, lying on another segment (within
//!   [`ChainConfig::continuation_offset`] of it, farther than that inside its ends) whose line is less than
//!   [`ChainConfig::min_corner_angle`] from its own: the same contour fitted twice across a
//!   blunt vertex, the pieces overlapping instead of meeting. Only this end is joined, as at a
//!   T-junction.
//! - **T-junction**: the intersection lies within [`ChainConfig::corner_tolerance`] of the end
//!   and inside the other segment (between its ends), at the same least angle: a wall that ends
//!   against the side of another (the faces of a dividing wall meeting the outer wall). Only
//!   this end is joined; the other segment's ends are not affected.
//! - **Thin-wall end**: another segment runs parallel (within [`ChainConfig::max_parallel_angle`])
//!   on the same side of its end, at most [`ChainConfig::max_wall_thickness`] (and at least
//!   [`ChainConfig::min_wall_thickness`]) away, and its end lies beside this one (within
//!   [`ChainConfig::corner_tolerance`] along the line): the two faces of a wall too thin for the
//!   end face (a door jamb) to be extracted as a segment of its own. Both ends are joined. The gap
//!   between them is narrower than the extractor's shortest segment and than any robot: there is
//!   nothing to explore there. A pair of faces may join at both ends (a piece of wall between
//!   two doors, or a face from a door to the outer wall beside its twin).
//!
//! - **Thin-wall tip** (a zero-thickness wall: one line seen from both sides): an end with none
//!   of the joins above is a *turn-around junction* of the contour — the contour comes along one
//!   side of the wall, turns around its tip and goes back along the other — once both sides near
//!   the tip have been seen: the [`SideCoverage`] given to [`build_chains_with_sides`] holds, on
//!   each side of the line, scan points within [`ChainConfig::thin_tip_tolerance`] of the end
//!   (along the line). Only then is the tip closed; while one side near it is unseen it stays an
//!   open end (the wall may go on, or turn, where the robot has not looked). A T-junction of
//!   thin walls is a thin wall whose end meets the side of another (the T-junction rule; the bar
//!   closes by its own tips or corners), and at a crossing of thin walls no segment ends, so
//!   nothing is left open there: each thin wall closes by its tips. A free-standing thin wall is
//!   a closed chain of one line once both of its tips are closed.
//!
//! **Weak duplicates are not contours.** A line seen at most a tenth as often
//! ([`ChainConfig::duplicate_ratio`]) as another, whose segment lies along the other's (both of
//! its ends within [`ChainConfig::duplicate_distance`] of the other's segment, directions within
//! [`ChainConfig::duplicate_angle`]; a segment shorter than twice
//! [`ChainConfig::duplicate_distance`], whose direction is within its own noise, at any angle), is a second, poor estimate of the same wall (a segment
//! fitted across a corner, say). It is left out of the chains: its ends lie on the wall it
//! duplicates, and no viewpoint could ever close them. The map keeps the line all the same.
//!
//! A chain is a connected set of joined lines; it is closed when no end is left open (every line
//! then lies on a cycle around a contour, ends against one, or turns around at a thin-wall tip).
//!
//! **Curved obstacles are not contours of line features.** A pillar is seen as a ring of short
//! chords whose split points move with the viewpoint, so parts of the ring stay open however
//! often it is seen. A connected set in which every segment is shorter than
//! [`ChainConfig::min_contour_segment`] (0.45 m: the longest chord of a circle of radius 0.5 m
//! within the extractor's 5 cm split distance) is therefore no chain: it is left out, with its
//! open ends. Short segments joined to a longer one (a jamb, a step, the side of a box) stay in
//! its chain; what is left out is an obstacle narrower than the robot, whose segments the map
//! keeps all the same.

use crate::geometry::Line;
use crate::map::{LineId, MapLine, SegmentExtent};
use nalgebra::{Point2, Vector2};
use std::collections::{BTreeMap, BTreeSet};

/// Rules for joining map segments into chains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainConfig {
    /// Largest distance along each line between the intersection and the joined segment end,
    /// when only geometry supports the corner, metres (default 0.3).
    pub corner_tolerance: f64,
    /// The same when an extracted corner linked the two lines, metres (default 0.6).
    pub link_tolerance: f64,
    /// Farthest a joined end may run on past the corner, metres (default 0.15; the tolerances
    /// above are for ends that fall short of it, as extracted segments do, and bound this too),
    /// or, at a shallow corner, [`ChainConfig::corner_overshoot_offset`] / sin(angle) where that
    /// is more (even more than the tolerance). A
    /// segment that runs on past another's end by more is the bar of a T-junction, its own end
    /// a frontier: a wall that goes on beyond the room's corner to a door jamb (mixed 312: a
    /// partition running 0.57 m past the corner into a 0.96 m door was taken for the corner,
    /// and the hall behind the door was never entered).
    pub max_corner_overshoot: f64,
    /// At a shallow corner the other face's first readings past the vertex lie within this of
    /// the line's extension and are fitted with it, so its segment runs on past the vertex by
    /// up to this / sin(angle), metres (default 0.1: 0.29 m at a polygon's 20° vertex; at 0.06,
    /// the 0.16–0.21 m of 21–23° vertices in mixed 5 and 21 stayed open).
    pub corner_overshoot_offset: f64,
    /// Smallest angle between two lines joined at their intersection, radians (default 10°; at
    /// 20°, the 13–20° vertices of generated furniture and islands stayed open, their corners
    /// being too short to extract). Below it, ends join as a shallow continuation.
    pub min_corner_angle: f64,
    /// Largest distance of each end of a shallow continuation from the other's line, metres
    /// (default 0.08: the ends at 10–20° vertices lie 0.02–0.06 m off, the side step of a jog
    /// in a wall more than 0.1 m).
    pub continuation_offset: f64,
    /// Lines with fewer observations are left out of chains (default 2: a line seen once is
    /// not yet a contour).
    pub min_observations: u32,
    /// Largest angle between the two faces of a thin wall, radians (default 5°).
    pub max_parallel_angle: f64,
    /// Largest distance between the two faces of a thin wall whose ends are joined, metres
    /// (default 0.35: the extractor's shortest segment, 0.25 m, and a margin, since the
    /// extracted part of an end face falls short of its corners; the end face of a thicker wall
    /// is long enough to be extracted, and joins the faces at two corners. At 0.25, the 0.25 m
    /// walls of generated floors kept their door jambs open: 2 of 24 generated worlds closed,
    /// 6 at 0.35).
    pub max_wall_thickness: f64,
    /// Smallest distance between the two faces of a thin wall, metres (default 0.05: closer
    /// parallel segments are two estimates of one wall, not two faces).
    pub min_wall_thickness: f64,
    /// A connected set of segments that are all shorter than this is not a contour of line
    /// features (a pillar) and is left out of the chains, metres (default 0.45; 0 keeps all).
    pub min_contour_segment: f64,
    /// A thin-wall tip is closed when scan points on each side of its line reach within this
    /// distance of the end, along the line, metres (default 0.3).
    pub thin_tip_tolerance: f64,
    /// [`SideCoverage::observe`] takes scan points within this distance of a line as seen on it,
    /// metres (default 0.04: twice the scanner's largest range error).
    pub side_point_distance: f64,
    /// [`SideCoverage::observe`] ignores a line when the viewpoint is closer to it than this
    /// (the side it is seen from is then not clear), metres (default 0.15).
    pub side_min_view_distance: f64,
    /// Fewest points of one scan on one line and side that count as seeing it, (default 3).
    pub side_min_points: usize,
    /// A weak duplicate's ends lie within this of the other line's segment, metres (default 0.08).
    pub duplicate_distance: f64,
    /// ... its direction within this of the other's, radians (default 10°) ...
    pub duplicate_angle: f64,
    /// ... and the other line has at least this many times its observations (default 10; 0
    /// turns the rule off).
    pub duplicate_ratio: u32,
}

impl Default for ChainConfig {
    fn default() -> Self {
        ChainConfig {
            corner_tolerance: 0.3,
            link_tolerance: 0.6,
            max_corner_overshoot: 0.15,
            corner_overshoot_offset: 0.1,
            min_corner_angle: 10f64.to_radians(),
            continuation_offset: 0.08,
            min_observations: 2,
            max_parallel_angle: 5f64.to_radians(),
            max_wall_thickness: 0.35,
            min_wall_thickness: 0.05,
            min_contour_segment: 0.45,
            thin_tip_tolerance: 0.3,
            side_point_distance: 0.04,
            side_min_view_distance: 0.15,
            side_min_points: 3,
            duplicate_distance: 0.08,
            duplicate_angle: 10f64.to_radians(),
            duplicate_ratio: 10,
        }
    }
}

/// A set of map segments joined end to end at corners.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// The smallest line id in the chain (stable while the chain keeps that line).
    pub id: u32,
    /// The lines, in walking order along the chain where it is a simple path or cycle.
    pub lines: Vec<LineId>,
    /// True when the chain forms a cycle around a contour: no open ends.
    pub closed: bool,
    /// The segment ends with no neighbour.
    pub open_ends: Vec<OpenEnd>,
}

/// A segment end with no neighbour: a frontier of the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenEnd {
    /// The line the end belongs to.
    pub line: LineId,
    /// The end point, map frame.
    pub point: Point2<f64>,
    /// Unit vector along the segment pointing away from the chain (out of the segment).
    pub outward: Vector2<f64>,
}

/// One end of one line: (index into the line list, 0 = start / 1 = end of the segment).
type End = (usize, usize);

/// Builds the chains of `lines` (a map snapshot, any order) given the pairs of lines that an
/// extracted corner linked (`links`, in any order; pairs naming unknown lines are ignored).
/// Chains come sorted by id.
///
/// No thin-wall tip is closed (no side coverage is known): see [`build_chains_with_sides`].
#[must_use]
pub fn build_chains(lines: &[MapLine], links: &[(LineId, LineId)], config: &ChainConfig) -> Vec<Chain> {
    build_chains_with_sides(lines, links, &SideCoverage::default(), config)
}

/// Like [`build_chains`], with the sides of each line seen so far: an end with no join whose
/// line was seen from both sides near it is a closed thin-wall tip (module documentation).
#[must_use]
pub fn build_chains_with_sides(
    lines: &[MapLine],
    links: &[(LineId, LineId)],
    sides: &SideCoverage,
    config: &ChainConfig,
) -> Vec<Chain> {
    let mut kept: Vec<&MapLine> =
        lines.iter().filter(|l| l.observations >= config.min_observations && l.length() > 0.0).collect();
    kept.sort_by_key(|l| l.id);
    if config.duplicate_ratio > 0 {
        let weak: Vec<bool> = kept.iter().map(|l| kept.iter().any(|o| weak_duplicate(l, o, config))).collect();
        let mut flags = weak.into_iter();
        kept.retain(|_| !flags.next().unwrap_or(false));
    }
    let linked: BTreeSet<(LineId, LineId)> = links.iter().map(|&(a, b)| if a <= b { (a, b) } else { (b, a) }).collect();
    let n = kept.len();
    // End-to-end joins (corners, thin-wall ends) and ends joined to the side of another segment.
    let mut joins: Vec<(End, End)> = Vec::new();
    let mut tees: Vec<(End, usize)> = Vec::new();
    let mut overlaps: Vec<(End, usize)> = Vec::new();
    let sin_min = config.min_corner_angle.sin();
    let reach = config.link_tolerance.max(config.corner_tolerance).max(config.max_wall_thickness);
    for a in 0..n {
        for b in (a + 1)..n {
            let (la, lb) = (kept[a], kept[b]);
            if !boxes_near(la, lb, reach) {
                continue;
            }
            let tolerance =
                if linked.contains(&(la.id, lb.id)) { config.link_tolerance } else { config.corner_tolerance };
            match junction(la, lb, tolerance, config, sin_min) {
                Some(Junction::Corner(ea, eb)) => joins.push(((a, ea), (b, eb))),
                Some(Junction::Tee { end, of_first: true }) => tees.push(((a, end), b)),
                Some(Junction::Tee { end, of_first: false }) => tees.push(((b, end), a)),
                None => {
                    for (ea, eb) in thin_wall_ends(la, lb, config).into_iter().flatten() {
                        joins.push(((a, ea), (b, eb)));
                    }
                    if let Some((ea, eb)) = shallow_continuation(la, lb, config) {
                        joins.push(((a, ea), (b, eb)));
                    }
                    for (end, of_first) in shallow_overlaps(la, lb, config) {
                        overlaps.push(if of_first { ((a, end), b) } else { ((b, end), a) });
                    }
                }
            }
        }
    }

    // A shallow overlap counts only for an end that nothing else joined.
    let joined: BTreeSet<End> = joins.iter().flat_map(|&(x, y)| [x, y]).chain(tees.iter().map(|&(e, _)| e)).collect();
    tees.extend(overlaps.into_iter().filter(|(end, _)| !joined.contains(end)));

    // Components by union-find.
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let pairs = joins.iter().map(|&((a, _), (b, _))| (a, b)).chain(tees.iter().map(|&((a, _), b)| (a, b)));
    for (a, b) in pairs.collect::<Vec<_>>() {
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    let mut neighbours: Vec<[Vec<End>; 2]> = vec![[Vec::new(), Vec::new()]; n];
    for &((a, ea), (b, eb)) in &joins {
        neighbours[a][ea].push((b, eb));
        neighbours[b][eb].push((a, ea));
    }
    let mut against_side = vec![[false; 2]; n];
    for &((a, ea), _) in &tees {
        against_side[a][ea] = true;
    }
    let mut chains = Vec::new();
    let mut done = vec![false; n];
    for start in 0..n {
        let root = find(&mut parent, start);
        if done[root] {
            continue;
        }
        done[root] = true;
        let members: Vec<usize> = (0..n).filter(|&i| find(&mut parent, i) == root).collect();
        if members.iter().all(|&i| kept[i].length() < config.min_contour_segment) {
            continue;
        }
        let mut open_ends = Vec::new();
        for &i in &members {
            for (end, joined) in neighbours[i].iter().enumerate() {
                if joined.is_empty() && !against_side[i][end] {
                    let line = kept[i];
                    if sides.both_sides_near(line, end, config.thin_tip_tolerance) {
                        continue; // a closed thin-wall tip
                    }
                    let (point, other) = (line.segment[end], line.segment[1 - end]);
                    let outward =
                        (point - other).try_normalize(1e-12).unwrap_or_else(|| direction_of_end(line.line, end));
                    open_ends.push(OpenEnd { line: line.id, point, outward });
                }
            }
        }
        let order = walk(&members, &neighbours);
        chains.push(Chain {
            id: kept[members[0]].id.0,
            lines: order.into_iter().map(|i| kept[i].id).collect(),
            // Every end joined: a cycle, a thin wall's tips, or the two faces of a piece of
            // thick wall joined at both its jambs.
            closed: open_ends.is_empty(),
            open_ends,
        });
    }
    chains.sort_by_key(|c| c.id);
    chains
}

/// The parts of map lines seen from each of their two sides (the evidence for thin-wall tips,
/// see the module documentation). Kept by whoever sees the scans (the explorer) and given to
/// [`build_chains_with_sides`]. Sides are remembered by a map-frame normal fixed when a line is
/// first seen and the seen parts by map-frame points, so a line whose (α, r) flips its normal
/// (r through 0) keeps its record.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SideCoverage {
    lines: BTreeMap<LineId, Sides>,
}

/// What one line's two sides have shown.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sides {
    /// The normal that tells the sides apart: side 0 is where it points.
    normal: Vector2<f64>,
    /// Per side, the two seen points farthest apart along the line.
    seen: [Option<[Point2<f64>; 2]>; 2],
}

impl SideCoverage {
    /// Records that `line` was seen from `viewpoint` between `a` and `b` (points on or near it,
    /// map frame). A viewpoint on the line itself records nothing.
    pub fn record(&mut self, line: &MapLine, viewpoint: Point2<f64>, a: Point2<f64>, b: Point2<f64>) {
        let d = line.line.signed_distance(viewpoint);
        if d == 0.0 || !d.is_finite() {
            return;
        }
        let normal = line.line.normal();
        let entry = self.lines.entry(line.id).or_insert(Sides { normal, seen: [None, None] });
        let side = usize::from((d > 0.0) != (normal.dot(&entry.normal) > 0.0));
        let direction = line.line.direction();
        let s = |p: Point2<f64>| direction.dot(&p.coords);
        let [lo, hi] = if s(a) <= s(b) { [a, b] } else { [b, a] };
        entry.seen[side] = Some(match entry.seen[side] {
            None => [lo, hi],
            Some([l, h]) => [if s(lo) < s(l) { lo } else { l }, if s(hi) > s(h) { hi } else { h }],
        });
    }

    /// Adds one scan: `points` (map frame) seen from `viewpoint`. Each line farther than
    /// [`ChainConfig::side_min_view_distance`] from the viewpoint records the span of the points
    /// that lie within [`ChainConfig::side_point_distance`] of it and inside its segment, when
    /// there are at least [`ChainConfig::side_min_points`] of them.
    pub fn observe(&mut self, lines: &[MapLine], viewpoint: Point2<f64>, points: &[Point2<f64>], config: &ChainConfig) {
        if points.is_empty() {
            return;
        }
        let (mut min, mut max) = (points[0], points[0]);
        for p in points {
            min = Point2::new(min.x.min(p.x), min.y.min(p.y));
            max = Point2::new(max.x.max(p.x), max.y.max(p.y));
        }
        let reach = config.side_point_distance;
        for line in lines {
            let (lmin, lmax) = bbox(line);
            if lmin.x - reach > max.x || min.x - reach > lmax.x || lmin.y - reach > max.y || min.y - reach > lmax.y {
                continue;
            }
            if line.line.signed_distance(viewpoint).abs() < config.side_min_view_distance {
                continue;
            }
            let extent = SegmentExtent::of_points(line.line, line.segment[0], line.segment[1]);
            let (mut count, mut lo, mut hi) = (0, (f64::INFINITY, points[0]), (f64::NEG_INFINITY, points[0]));
            for &p in points {
                if line.line.signed_distance(p).abs() > reach {
                    continue;
                }
                let s = line.line.abscissa(p);
                if s < extent.start - reach || s > extent.end + reach {
                    continue;
                }
                count += 1;
                if s < lo.0 {
                    lo = (s, p);
                }
                if s > hi.0 {
                    hi = (s, p);
                }
            }
            if count >= config.side_min_points {
                self.record(line, viewpoint, lo.1, hi.1);
            }
        }
    }

    /// Forgets lines that are not in `lines` (dropped or merged away).
    pub fn retain(&mut self, lines: &[MapLine]) {
        let ids: BTreeSet<LineId> = lines.iter().map(|l| l.id).collect();
        self.lines.retain(|id, _| ids.contains(id));
    }

    /// Number of lines with a record.
    #[must_use]
    pub fn len(&self) -> usize {
        self.lines.len()
    }

    /// True when no line has a record.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }

    /// Both sides of `line` were seen within `tolerance` (along the line) of its end `end`
    /// (0: the end with the smaller abscissa, as in [`MapLine::segment`]).
    #[must_use]
    pub fn both_sides_near(&self, line: &MapLine, end: usize, tolerance: f64) -> bool {
        self.seen_near(line, end, tolerance).is_some_and(|seen| seen.iter().all(|&s| s))
    }

    /// When exactly one side of `line` was seen within `tolerance` of its end `end`: the unit
    /// normal (map frame) pointing to the other, unseen side. Where to look from to close a
    /// thin-wall tip (the explorer's goal for it).
    #[must_use]
    pub fn unseen_side_near(&self, line: &MapLine, end: usize, tolerance: f64) -> Option<Vector2<f64>> {
        let seen = self.seen_near(line, end, tolerance)?;
        let normal = self.lines.get(&line.id)?.normal;
        match seen {
            [true, false] => Some(-normal),
            [false, true] => Some(normal),
            _ => None,
        }
    }

    /// Per side (0: where the recorded normal points), whether it was seen within `tolerance`
    /// of the end; `None` for a line with no record.
    fn seen_near(&self, line: &MapLine, end: usize, tolerance: f64) -> Option<[bool; 2]> {
        let sides = self.lines.get(&line.id)?;
        let s_end = line.line.abscissa(line.segment[end]);
        Some(sides.seen.map(|seen| {
            seen.is_some_and(|[lo, hi]| {
                let (a, b) = (line.line.abscissa(lo), line.line.abscissa(hi));
                let (a, b) = (a.min(b), a.max(b));
                if end == 0 {
                    a <= s_end + tolerance
                } else {
                    b >= s_end - tolerance
                }
            })
        }))
    }
}

/// `line` is a weak duplicate of `other` (module documentation).
fn weak_duplicate(line: &MapLine, other: &MapLine, config: &ChainConfig) -> bool {
    if other.id == line.id || other.observations < line.observations.saturating_mul(config.duplicate_ratio) {
        return false;
    }
    // A segment shorter than twice the distance has no direction worth comparing (mixed 743:
    // a 6 cm piece 19° off a box's face seen 1,801 times, left at the face's end by the end
    // trim): its ends lying along the other's segment say enough.
    let short = line.length() < 2.0 * config.duplicate_distance;
    if !short && line.line.direction().dot(&other.line.direction()).abs() < config.duplicate_angle.cos() {
        return false;
    }
    line.segment.points().iter().all(|&p| other.segment.distance_to_point(p) <= config.duplicate_distance)
}

/// The direction along `line` pointing out of the segment at `end`.
fn direction_of_end(line: Line, end: usize) -> Vector2<f64> {
    if end == 0 {
        -line.direction()
    } else {
        line.direction()
    }
}

/// Cheap rejection: the segments' bounding boxes, grown by `reach`, overlap.
fn boxes_near(a: &MapLine, b: &MapLine, reach: f64) -> bool {
    let (amin, amax) = bbox(a);
    let (bmin, bmax) = bbox(b);
    amin.x - reach <= bmax.x && bmin.x - reach <= amax.x && amin.y - reach <= bmax.y && bmin.y - reach <= amax.y
}

fn bbox(l: &MapLine) -> (Point2<f64>, Point2<f64>) {
    let [p, q] = l.segment.points();
    (Point2::new(p.x.min(q.x), p.y.min(q.y)), Point2::new(p.x.max(q.x), p.y.max(q.y)))
}

/// How two segments meet.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Junction {
    /// End `.0` of the first and end `.1` of the second meet at their lines' intersection.
    Corner(usize, usize),
    /// One end of one segment (the first when `of_first`) meets the side of the other.
    Tee { end: usize, of_first: bool },
}

/// How `a` and `b` meet, if they do: a corner when one end of each segment falls short of their
/// lines' intersection by at most `tolerance` (along its line) or runs on past it by at most
/// [`ChainConfig::max_corner_overshoot`] (more at a shallow corner); else a T-junction when it
/// lies within [`ChainConfig::corner_tolerance`] of an end of one and inside the other.
fn junction(a: &MapLine, b: &MapLine, tolerance: f64, config: &ChainConfig, sin_min_angle: f64) -> Option<Junction> {
    let tee_tolerance = config.corner_tolerance;
    // det: the sine of the angle between the lines.
    let (corner, det) = a.line.intersection(b.line)?;
    if det.abs() < sin_min_angle {
        return None;
    }
    // An end that falls short of the corner may lie up to `tolerance` from it, one that runs
    // on past it up to the overshoot limit (never more than the tolerance, but at a shallow
    // corner, where the other face's first readings are fitted with this one).
    let max_overshoot = config.max_corner_overshoot.min(tolerance).max(config.corner_overshoot_offset / det.abs());
    let near = |l: &MapLine| {
        let past = past_point(l, corner);
        nearest_of(past, tolerance.max(max_overshoot))
            .filter(|&end| past[end] <= max_overshoot && (past[end] >= 0.0 || -past[end] <= tolerance))
    };
    match (near(a), near(b)) {
        (Some(ea), Some(eb)) => Some(Junction::Corner(ea, eb)),
        (Some(_), None) if inside(b, corner) => {
            nearest_end(a, corner, tee_tolerance).map(|end| Junction::Tee { end, of_first: true })
        }
        (None, Some(_)) if inside(a, corner) => {
            nearest_end(b, corner, tee_tolerance).map(|end| Junction::Tee { end, of_first: false })
        }
        _ => None,
    }
}

/// How far each end of the segment (0: `segment[0]`, the smaller abscissa, see
/// [`MapLine::segment`]) runs on past `point` on its line, metres; negative where it falls short
/// of it. Both are ≥ 0 when the point lies between the ends.
fn past_point(l: &MapLine, point: Point2<f64>) -> [f64; 2] {
    let extent = SegmentExtent::of_points(l.line, l.segment[0], l.segment[1]);
    let s = l.line.abscissa(point);
    [s - extent.start, extent.end - s]
}

/// The point (on the line) lies between the segment's ends.
fn inside(l: &MapLine, point: Point2<f64>) -> bool {
    let [a, b] = past_point(l, point);
    a >= 0.0 && b >= 0.0
}

/// The ends of `a` and `b` that are the two faces' ends of one thin wall (see the module
/// documentation): for each end of `a`, the nearest end of `b` beside it, if any. A piece of
/// wall between two doors has a jamb at each end, and a face running from a door to the outer
/// wall meets its twin at both ends: every such pair is joined, not only the nearest one.
fn thin_wall_ends(a: &MapLine, b: &MapLine, config: &ChainConfig) -> [Option<(usize, usize)>; 2] {
    let (da, db) = (a.line.direction(), b.line.direction());
    let cos = da.dot(&db);
    if cos.abs() < config.max_parallel_angle.cos() {
        return [None, None];
    }
    let mut best: [Option<(f64, (usize, usize))>; 2] = [None, None];
    for (ea, best) in best.iter_mut().enumerate() {
        for eb in 0..2 {
            let (pa, pb) = (a.segment[ea], b.segment[eb]);
            // Each face runs away from its end in the same direction.
            let (ua, ub) = (a.segment[1 - ea] - pa, b.segment[1 - eb] - pb);
            if ua.dot(&ub) <= 0.0 {
                continue;
            }
            let offset = pb - pa;
            let along = offset.dot(&da).abs();
            let across = [a.line.signed_distance(pb).abs(), b.line.signed_distance(pa).abs()];
            let thick = across.iter().all(|&d| d >= config.min_wall_thickness && d <= config.max_wall_thickness);
            if thick && along <= config.corner_tolerance && best.is_none_or(|(d, _)| offset.norm() < d) {
                *best = Some((offset.norm(), (ea, eb)));
            }
        }
    }
    // The two ends of `a` never pick the same end of `b`: from its two ends, `a` runs in
    // opposite directions, and only one of them is the way `b` runs from a given end.
    best.map(|pair| pair.map(|(_, ends)| ends))
}

/// The ends of `a` and `b` that continue one contour at a shallow angle (module documentation).
fn shallow_continuation(a: &MapLine, b: &MapLine, config: &ChainConfig) -> Option<(usize, usize)> {
    if a.line.direction().dot(&b.line.direction()).abs() < config.min_corner_angle.cos() {
        return None;
    }
    let mut best: Option<(f64, (usize, usize))> = None;
    for ea in 0..2 {
        for eb in 0..2 {
            let (pa, pb) = (a.segment[ea], b.segment[eb]);
            // The segments run away from each other from these ends.
            let (ua, ub) = (a.segment[1 - ea] - pa, b.segment[1 - eb] - pb);
            let gap = (pb - pa).norm();
            if ua.dot(&ub) >= 0.0 || gap > config.corner_tolerance {
                continue;
            }
            let off = a.line.signed_distance(pb).abs().max(b.line.signed_distance(pa).abs());
            if off <= config.continuation_offset && best.is_none_or(|(d, _)| gap < d) {
                best = Some((gap, (ea, eb)));
            }
        }
    }
    best.map(|(_, ends)| ends)
}

/// The ends of `a` (`true`) or `b` (`false`) that lie on the other segment at a shallow angle
/// (module documentation): within [`ChainConfig::continuation_offset`] of it and farther than
/// that inside its ends, the lines less than [`ChainConfig::min_corner_angle`] apart.
fn shallow_overlaps(a: &MapLine, b: &MapLine, config: &ChainConfig) -> Vec<(usize, bool)> {
    if a.line.direction().dot(&b.line.direction()).abs() < config.min_corner_angle.cos() {
        return Vec::new();
    }
    let mut found = Vec::new();
    for (this, other, of_first) in [(a, b, true), (b, a, false)] {
        for end in 0..2 {
            let p = this.segment[end];
            // Well inside the other (more than the offset from its ends): two estimates of one
            // wall ending together are not one contour's overlapping pieces.
            let extent = SegmentExtent::of_points(other.line, other.segment[0], other.segment[1]);
            let s = other.line.abscissa(p);
            let within = s > extent.start + config.continuation_offset && s < extent.end - config.continuation_offset;
            if within && other.line.signed_distance(p).abs() <= config.continuation_offset {
                found.push((end, of_first));
            }
        }
    }
    found
}

/// The end of the segment within `tolerance` of `corner` along the line (on either side).
fn nearest_end(l: &MapLine, corner: Point2<f64>, tolerance: f64) -> Option<usize> {
    nearest_of(past_point(l, corner), tolerance)
}

/// [`nearest_end`] from the ends' [`past_point`] offsets.
fn nearest_of(past: [f64; 2], tolerance: f64) -> Option<usize> {
    let [d0, d1] = past.map(f64::abs);
    let (end, d) = if d0 <= d1 { (0, d0) } else { (1, d1) };
    (d <= tolerance).then_some(end)
}

/// Walking order: from an open end (or the first member of a cycle) follow joins end to end;
/// members the walk does not reach (branches) follow in id order.
fn walk(members: &[usize], neighbours: &[[Vec<End>; 2]]) -> Vec<usize> {
    let start = members
        .iter()
        .copied()
        .find(|&i| neighbours[i][0].is_empty() || neighbours[i][1].is_empty())
        .unwrap_or(members[0]);
    let mut seen = BTreeSet::new();
    let mut order = vec![start];
    seen.insert(start);
    // Leave through the end that has a neighbour (prefer end 1 on a cycle).
    let mut current = start;
    let mut exit = if neighbours[start][1].is_empty() { 0 } else { 1 };
    loop {
        let next = neighbours[current][exit].iter().find(|(j, _)| !seen.contains(j)).copied();
        let Some((j, entered)) = next else { break };
        seen.insert(j);
        order.push(j);
        current = j;
        exit = 1 - entered;
    }
    for &i in members {
        if !seen.contains(&i) {
            order.push(i);
        }
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    fn segment(id: u32, a: (f64, f64), b: (f64, f64)) -> MapLine {
        let (pa, pb) = (Point2::new(a.0, a.1), Point2::new(b.0, b.1));
        let line = Line::through(pa, pb).unwrap();
        let ext = SegmentExtent::of_points(line, pa, pb);
        MapLine {
            id: LineId(id),
            line,
            covariance: Matrix2::identity() * 1e-4,
            segment: ext.endpoints(line),
            observations: 5,
        }
    }

    #[test]
    fn rectangle_with_short_segments_is_one_closed_chain() {
        // Segment ends stop 0.1 m short of the corners, as extracted segments do.
        let lines = vec![
            segment(0, (0.1, 0.0), (3.9, 0.0)),
            segment(1, (4.0, 0.1), (4.0, 2.9)),
            segment(2, (3.9, 3.0), (0.1, 3.0)),
            segment(3, (0.0, 2.9), (0.0, 0.1)),
        ];
        let chains = build_chains(&lines, &[], &ChainConfig::default());
        assert_eq!(chains.len(), 1, "{chains:?}");
        assert!(chains[0].closed);
        assert_eq!(chains[0].lines.len(), 4);
        assert!(chains[0].open_ends.is_empty());
    }

    #[test]
    fn l_shape_has_two_open_ends_pointing_away() {
        let lines = vec![segment(0, (0.0, 0.0), (2.0, 0.0)), segment(7, (2.05, 0.05), (2.0, 1.5))];
        let chains = build_chains(&lines, &[], &ChainConfig::default());
        assert_eq!(chains.len(), 1);
        let chain = &chains[0];
        assert!(!chain.closed);
        assert_eq!(chain.id, 0);
        assert_eq!(chain.open_ends.len(), 2);
        for end in &chain.open_ends {
            if end.line == LineId(0) {
                assert!((end.point - Point2::new(0.0, 0.0)).norm() < 1e-9);
                assert!((end.outward - Vector2::new(-1.0, 0.0)).norm() < 1e-9);
            } else {
                assert!(end.point.y > 1.4);
                assert!(end.outward.y > 0.99);
            }
        }
    }

    /// A partition that runs on past a room's corner to a door jamb (mixed 312: 0.57 m, then a
    /// 0.96 m door into an unexplored hall) is the bar of a T-junction: the room's wall joins its
    /// side and the jamb stays a frontier, even where an extracted corner linked the two lines.
    #[test]
    fn a_wall_running_on_past_the_corner_is_a_t_junction_with_its_end_open() {
        let lines = vec![segment(0, (0.0, 0.0), (2.98, 0.0)), segment(1, (3.0, -4.0), (3.0, 0.57))];
        let links = [(LineId(0), LineId(1))];
        let chains = build_chains(&lines, &links, &ChainConfig::default());
        assert_eq!(chains.len(), 1, "{chains:?}");
        let ends: Vec<(LineId, Point2<f64>)> = chains[0].open_ends.iter().map(|e| (e.line, e.point)).collect();
        assert_eq!(ends.len(), 3, "{ends:?}");
        assert!(ends.iter().any(|&(l, p)| l == LineId(1) && (p - Point2::new(3.0, 0.57)).norm() < 1e-9), "{ends:?}");
        assert!(!ends.iter().any(|&(l, p)| l == LineId(0) && p.x > 2.9), "the room wall joins the partition: {ends:?}");
        // The same corner with the partition ending 0.1 m past it (an extraction's overshoot).
        let lines = vec![segment(0, (0.0, 0.0), (2.98, 0.0)), segment(1, (3.0, -4.0), (3.0, 0.1))];
        let chains = build_chains(&lines, &links, &ChainConfig::default());
        let ends: Vec<LineId> = chains[0].open_ends.iter().map(|e| e.line).collect();
        assert_eq!(ends, vec![LineId(0), LineId(1)], "a corner: only the far ends are open");
        assert!(chains[0].open_ends.iter().all(|e| e.point.y < -3.9 || e.point.x < 0.1));
    }

    /// At a shallow corner a segment's end runs on past the vertex by more (the other face's
    /// first readings lie near its line's extension): mixed 21, 0.21 m past a 21° vertex.
    #[test]
    fn a_shallow_corner_allows_a_longer_overshoot() {
        let turn = 21f64.to_radians();
        let (c, s) = (turn.cos(), turn.sin());
        // The first face along +x to the vertex at the origin, running 0.21 m on past it; the
        // second turning by 21° from there.
        let lines = vec![segment(0, (-3.0, 0.0), (0.21, 0.0)), segment(1, (0.0, 0.0), (3.0 * c, 3.0 * s))];
        let chains = build_chains(&lines, &[], &ChainConfig::default());
        assert_eq!(chains.len(), 1, "{chains:?}");
        assert_eq!(chains[0].open_ends.len(), 2, "joined at the vertex: {chains:?}");
        // At a right angle the same overshoot is a T-junction.
        let lines = vec![segment(0, (-3.0, 0.0), (0.21, 0.0)), segment(1, (0.0, 0.0), (0.0, 3.0))];
        let chains = build_chains(&lines, &[], &ChainConfig::default());
        assert_eq!(chains[0].open_ends.len(), 3, "{chains:?}");
        // A polygon's 11.5° vertex (mixed 754): both faces fitted on past it, one by 0.34 m,
        // more than the 0.3 m an end may fall short of a corner, less than the 0.50 m overshoot
        // allowed at that angle. Joined; at 0.55 m the bar of a T-junction.
        let turn = 11.5f64.to_radians();
        let (c, s) = (turn.cos(), turn.sin());
        for (past, joined) in [(0.34, true), (0.55, false)] {
            let lines =
                vec![segment(0, (-1.0, 0.0), (past, 0.0)), segment(1, (-0.2 * c, -0.2 * s), (1.7 * c, 1.7 * s))];
            let chains = build_chains(&lines, &[], &ChainConfig::default());
            let open = chains.iter().map(|c| c.open_ends.len()).sum::<usize>();
            assert_eq!(open, if joined { 2 } else { 3 }, "{past} m past: {chains:?}");
        }
    }

    #[test]
    fn far_corner_needs_an_extracted_link() {
        // Ends 0.45 m from the intersection: joined only when a corner linked them.
        let lines = vec![segment(0, (0.0, 0.0), (1.55, 0.0)), segment(1, (2.0, 0.45), (2.0, 2.0))];
        let config = ChainConfig::default();
        assert_eq!(build_chains(&lines, &[], &config).len(), 2);
        let chains = build_chains(&lines, &[(LineId(1), LineId(0))], &config);
        assert_eq!(chains.len(), 1);
        assert_eq!(chains[0].lines, vec![LineId(0), LineId(1)]);
    }

    #[test]
    fn parallel_and_collinear_segments_are_not_joined_and_rare_lines_are_left_out() {
        let mut lines = vec![
            segment(0, (0.0, 0.0), (2.0, 0.0)),
            // Collinear, a gap longer than the corner tolerance (a 0.2 m gap joins: see
            // `blunt_vertex_joins_as_a_shallow_continuation`).
            segment(1, (2.4, 0.0), (4.0, 0.0)),
            // Parallel, farther off than the thickest wall whose end face may go unextracted.
            segment(2, (0.0, 0.5), (2.0, 0.5)),
        ];
        let chains = build_chains(&lines, &[], &ChainConfig::default());
        assert_eq!(chains.len(), 3);
        assert!(chains.iter().all(|c| c.open_ends.len() == 2 && !c.closed));
        lines[2].observations = 1;
        assert_eq!(build_chains(&lines, &[], &ChainConfig::default()).len(), 2);
    }

    /// Two rooms (like `worlds/two_rooms.toml`): the outer rectangle, and a 0.2 m thick dividing
    /// wall with a door whose faces meet the long outer walls in their interior (T-junctions)
    /// and whose jambs are too short to be extracted (thin-wall ends).
    fn two_rooms() -> Vec<MapLine> {
        vec![
            segment(0, (0.0, 0.0), (12.2, 0.0)),
            segment(1, (12.2, 0.0), (12.2, 6.0)),
            segment(2, (12.2, 6.0), (0.0, 6.0)),
            segment(3, (0.0, 6.0), (0.0, 0.0)),
            // Faces of the lower part, ending 2 cm past the outer wall and at the jamb.
            segment(4, (6.0, -0.02), (6.0, 2.21)),
            segment(5, (6.2, 0.01), (6.2, 2.22)),
            // Faces of the upper part.
            segment(6, (6.0, 3.79), (6.0, 6.02)),
            segment(7, (6.2, 3.8), (6.2, 5.98)),
        ]
    }

    #[test]
    fn dividing_wall_with_door_joins_the_outer_walls_at_t_junctions_and_its_faces_at_the_jambs() {
        let chains = build_chains(&two_rooms(), &[], &ChainConfig::default());
        assert_eq!(chains.len(), 1, "{chains:#?}");
        assert!(chains[0].closed, "{chains:#?}");
        assert_eq!(chains[0].lines.len(), 8);
        // The outer walls' own corners are unaffected: without the dividing wall they still close.
        let outer: Vec<MapLine> = two_rooms().into_iter().take(4).collect();
        assert!(build_chains(&outer, &[], &ChainConfig::default())[0].closed);
    }

    #[test]
    fn t_junction_needs_the_end_near_the_side_and_inside_the_segment() {
        // A face ending 0.2 m short of the wall joins it; 0.5 m short it stays open.
        let config = ChainConfig::default();
        for (gap, joined) in [(0.2, true), (0.5, false)] {
            let lines = vec![segment(0, (0.0, 0.0), (4.0, 0.0)), segment(1, (2.0, gap), (2.0, 2.0))];
            let chains = build_chains(&lines, &[], &config);
            let open: usize = chains.iter().map(|c| c.open_ends.len()).sum();
            assert_eq!(open, if joined { 3 } else { 4 }, "gap {gap} m: {chains:#?}");
            assert_eq!(chains.len(), if joined { 1 } else { 2 }, "gap {gap} m");
            if joined {
                // The wall keeps both of its ends open; the face only its far one.
                let face_ends: Vec<_> = chains[0].open_ends.iter().filter(|e| e.line == LineId(1)).collect();
                assert_eq!(face_ends.len(), 1);
                assert!(face_ends[0].point.y > 1.9);
            }
        }
        // The intersection beyond the other segment's end (and far from it) is no junction.
        let lines = vec![segment(0, (0.0, 0.0), (1.0, 0.0)), segment(1, (2.0, 0.1), (2.0, 2.0))];
        assert_eq!(build_chains(&lines, &[], &config).len(), 2);
    }

    /// A convex polygon with one blunt vertex turning by `turn_deg`, its two sides stopping
    /// `short` before the vertex (as extracted segments stop short of a corner too blunt to fit).
    fn polygon_with_blunt_vertex(turn_deg: f64, short: f64) -> Vec<MapLine> {
        let turn = turn_deg.to_radians();
        // Base 0-1 along x, vertex v at (2, 0) turning up by `turn`, then on to w.
        let v = (2.0, 0.0);
        let w = (v.0 + 2.0 * turn.cos(), v.1 + 2.0 * turn.sin());
        let before = (v.0 - short, v.1);
        let after = (v.0 + short * turn.cos(), v.1 + short * turn.sin());
        vec![
            segment(0, (0.1, 0.0), before),
            segment(1, after, (w.0 - 0.1 * turn.cos(), w.1 - 0.1 * turn.sin())),
            segment(2, (w.0 - 0.05, w.1 + 0.1), (0.1, 2.0)),
            segment(3, (0.0, 1.9), (0.0, 0.1)),
        ]
    }

    #[test]
    fn blunt_vertex_joins_as_a_shallow_continuation() {
        let config = ChainConfig::default();
        for turn in [3.0, 8.0, 12.0, 15.0, 19.0] {
            let chains = build_chains(&polygon_with_blunt_vertex(turn, 0.14), &[], &config);
            assert!(chains.len() == 1 && chains[0].closed, "turn {turn}°: {chains:#?}");
        }
        // Sides stopping farther from the vertex than the corner tolerance stay open: something
        // may be there.
        for turn in [5.0, 15.0] {
            let wide = build_chains(&polygon_with_blunt_vertex(turn, 0.35), &[], &config);
            assert_eq!(wide[0].open_ends.len(), 2, "turn {turn}°: {wide:#?}");
        }
        // A jog: nearly parallel pieces whose ends are 0.15 m apart across the lines.
        let jog = [segment(0, (0.0, 0.0), (-2.0, 0.0)), segment(1, (0.05, 0.15), (2.0, 0.15))];
        let chains = build_chains(&jog, &[], &config);
        assert_eq!(chains.iter().map(|c| c.open_ends.len()).sum::<usize>(), 4, "{chains:#?}");
        // Two estimates of one wall, shifted along it: one piece of contour with its two ends
        // open; ending together, not joined (each end stays open).
        let overlap = [segment(0, (0.0, 0.0), (2.0, 0.0)), segment(1, (0.1, 0.02), (2.1, 0.04))];
        let chains = build_chains(&overlap, &[], &config);
        assert!(chains.len() == 1 && chains[0].open_ends.len() == 2, "{chains:#?}");
        let together = [segment(0, (0.0, 0.0), (2.0, 0.0)), segment(1, (0.0, 0.02), (2.0, 0.04))];
        let chains = build_chains(&together, &[], &config);
        assert_eq!(chains.iter().map(|c| c.open_ends.len()).sum::<usize>(), 4, "{chains:#?}");
        // Pieces fitted across a blunt vertex overlap instead of meeting: joined where each
        // lies on the other.
        for turn in [3.0, 8.0] {
            let chains = build_chains(&polygon_with_blunt_vertex(turn, -0.12), &[], &config);
            assert!(chains.len() == 1 && chains[0].closed, "overlap at {turn}°: {chains:#?}");
        }
        // One wall seen as two collinear pieces, 0.2 m apart: joined.
        let pieces = [segment(0, (0.0, 0.0), (2.0, 0.0)), segment(1, (2.2, 0.0), (4.0, 0.0))];
        let chains = build_chains(&pieces, &[], &config);
        assert!(chains.len() == 1 && chains[0].open_ends.len() == 2, "{chains:#?}");
    }

    #[test]
    fn thin_wall_ends_need_parallel_faces_side_by_side_and_a_thin_gap() {
        let config = ChainConfig::default();
        let open =
            |lines: &[MapLine]| -> usize { build_chains(lines, &[], &config).iter().map(|c| c.open_ends.len()).sum() };
        // Faces 0.2 m apart, ends beside each other: the jamb ends are joined.
        let jamb = [segment(0, (0.0, 0.0), (0.0, 2.0)), segment(1, (0.2, 0.03), (0.2, 2.6))];
        assert_eq!(open(&jamb), 2);
        // A piece of thick wall between two doors: a jamb at each end, both joined (a closed
        // chain of two faces, once the corners elsewhere are known: here no end is left open).
        let piece = [segment(0, (0.0, 0.0), (0.0, 2.0)), segment(1, (0.15, 0.02), (0.15, 1.98))];
        assert_eq!(open(&piece), 0);
        let chains = build_chains(&piece, &[], &config);
        assert!(chains.len() == 1 && chains[0].closed, "a piece of wall is a closed contour: {chains:#?}");
        // Ends 0.5 m apart along the wall: not one wall end.
        let staggered = [segment(0, (0.0, 0.0), (0.0, 2.0)), segment(1, (0.2, 0.5), (0.2, 2.6))];
        assert_eq!(open(&staggered), 4);
        // Running away from each other (two collinear-ish pieces across a door): not joined.
        let door = [segment(0, (0.0, 0.0), (0.0, -2.0)), segment(1, (0.2, 0.05), (0.2, 2.0))];
        assert_eq!(open(&door), 4);
        // Two estimates of one wall 2 cm apart: not two faces.
        let duplicate = [segment(0, (0.0, 0.0), (0.0, 2.0)), segment(1, (0.02, 0.0), (0.02, 2.0))];
        assert_eq!(open(&duplicate), 4);
        // A gap wider than an extractable end face.
        let wide = [segment(0, (0.0, 0.0), (0.0, 2.0)), segment(1, (0.4, 0.0), (0.4, 2.0))];
        assert_eq!(open(&wide), 4);
    }

    #[test]
    fn ring_of_short_chords_around_a_pillar_is_not_a_chain() {
        // Six 0.3 m chords of a 0.39 m circle, two missing: an open ring of short segments.
        let radius = 0.39;
        let corner = |k: usize| {
            let a = k as f64 * std::f64::consts::TAU / 8.0;
            (5.0 + radius * a.cos(), 2.0 + radius * a.sin())
        };
        let mut lines: Vec<MapLine> = (0..6).map(|k| segment(k as u32, corner(k), corner(k + 1))).collect();
        assert!(lines.iter().all(|l| l.length() < 0.45));
        let config = ChainConfig::default();
        assert!(build_chains(&lines, &[], &config).is_empty());
        // With the rule off, it is one open chain.
        let off = ChainConfig { min_contour_segment: 0.0, ..config };
        let chains = build_chains(&lines, &[], &off);
        assert_eq!(chains.len(), 1);
        assert_eq!(chains[0].open_ends.len(), 2);
        // A short wall joined to a long one stays in the chain, open ends and all.
        lines.clear();
        lines.push(segment(0, (0.0, 0.0), (2.0, 0.0)));
        lines.push(segment(1, (2.0, 0.0), (2.0, 0.3)));
        let chains = build_chains(&lines, &[], &config);
        assert_eq!(chains.len(), 1);
        assert_eq!(chains[0].lines.len(), 2);
        assert_eq!(chains[0].open_ends.len(), 2);
        // A short wall alone is left out.
        assert!(build_chains(&lines[1..], &[], &config).is_empty());
    }

    /// Records both sides of `line` as seen between abscissae `from` and `to` (map frame points on
    /// the line), from viewpoints 1 m off each side.
    fn see(sides: &mut SideCoverage, line: &MapLine, side: f64, from: Point2<f64>, to: Point2<f64>) {
        let mid = from + (to - from) * 0.5;
        sides.record(line, mid + line.line.normal() * side, from, to);
    }

    #[test]
    fn thin_wall_tip_closes_once_both_sides_near_it_are_seen() {
        // A thin partition from the outer wall (x = 0) to a tip at (3, 0), the outer wall being
        // part of a closed room so that only the tip can stay open.
        let room = [
            segment(0, (0.0, -3.0), (0.0, 3.0)),
            segment(1, (0.0, 3.0), (6.0, 3.0)),
            segment(2, (6.0, 3.0), (6.0, -3.0)),
            segment(3, (6.0, -3.0), (0.0, -3.0)),
            segment(4, (0.1, 0.0), (3.0, 0.0)),
        ];
        let config = ChainConfig::default();
        let partition = &room[4];
        let tip_end = if partition.segment[0].x > 2.0 { 0 } else { 1 };
        let open_at_tip = |sides: &SideCoverage| {
            let chains = build_chains_with_sides(&room, &[], sides, &config);
            assert_eq!(chains.len(), 1, "{chains:#?}");
            let open = &chains[0].open_ends;
            assert!(open.iter().all(|e| (e.point - Point2::new(3.0, 0.0)).norm() < 1e-9), "only the tip: {open:?}");
            assert_eq!(chains[0].closed, open.is_empty());
            !open.is_empty()
        };
        let mut sides = SideCoverage::default();
        let tolerance = config.thin_tip_tolerance;
        assert!(open_at_tip(&sides), "nothing seen: the tip is open");
        assert_eq!(sides.unseen_side_near(partition, tip_end, tolerance), None, "no side seen: none to name");
        // One side all along, up to the tip: still open (the wall may go on behind).
        see(&mut sides, partition, 1.0, Point2::new(0.1, 0.0), Point2::new(3.0, 0.0));
        assert!(!sides.both_sides_near(partition, tip_end, tolerance));
        assert!(open_at_tip(&sides), "one side seen: the tip is open");
        // The unseen side is the other one: where to look from.
        let unseen = sides.unseen_side_near(partition, tip_end, tolerance).expect("one side seen");
        assert!((unseen + partition.line.normal()).norm() < 1e-12, "{unseen:?}");
        // The other side, but only up to 0.5 m short of the tip: still open.
        see(&mut sides, partition, -1.0, Point2::new(0.3, 0.0), Point2::new(2.5, 0.0));
        assert!(open_at_tip(&sides), "other side not near the tip: open");
        assert!(sides
            .unseen_side_near(partition, tip_end, tolerance)
            .is_some_and(|n| (n + partition.line.normal()).norm() < 1e-12));
        // The other side up to 0.2 m of the tip: closed.
        see(&mut sides, partition, -1.0, Point2::new(2.0, 0.0), Point2::new(2.8, 0.0));
        assert!(sides.both_sides_near(partition, tip_end, tolerance));
        assert!(!open_at_tip(&sides), "both sides near the tip: closed");
        assert_eq!(sides.unseen_side_near(partition, tip_end, tolerance), None, "both seen: none unseen");
        // The end at the outer wall is a T-junction, not a tip: the other end needs no sides.
        assert!(!sides.both_sides_near(partition, 1 - tip_end, 0.0) || partition.segment[1 - tip_end].x < 0.2);
        // Without side coverage the old rule holds.
        assert!(!build_chains(&room, &[], &config)[0].closed);
    }

    #[test]
    fn free_standing_thin_wall_is_a_closed_chain_of_one_line_once_both_tips_are_seen_from_both_sides() {
        let wall = [segment(3, (1.0, 1.0), (3.0, 2.0))];
        let config = ChainConfig::default();
        let mut sides = SideCoverage::default();
        let (a, b) = (wall[0].segment[0], wall[0].segment[1]);
        see(&mut sides, &wall[0], 1.0, a, b);
        let chains = build_chains_with_sides(&wall, &[], &sides, &config);
        assert_eq!(chains[0].open_ends.len(), 2, "one side seen: both tips open");
        assert!(!chains[0].closed);
        // The other side only near one tip.
        see(&mut sides, &wall[0], -1.0, a, a + (b - a) * 0.3);
        let chains = build_chains_with_sides(&wall, &[], &sides, &config);
        assert_eq!(chains[0].open_ends.len(), 1);
        assert!((chains[0].open_ends[0].point - b).norm() < 1e-9, "the far tip stays open");
        see(&mut sides, &wall[0], -1.0, a + (b - a) * 0.7, b);
        let chains = build_chains_with_sides(&wall, &[], &sides, &config);
        assert!(chains[0].open_ends.is_empty() && chains[0].closed, "{chains:#?}");
    }

    #[test]
    fn thin_t_wall_closes_with_the_stem_against_the_bar_and_tips_seen_from_both_sides() {
        // Bar from (0, 0) to (4, 0), stem from the bar's middle up to (2, 2): three tips.
        let lines = [segment(0, (0.0, 0.0), (4.0, 0.0)), segment(1, (2.0, 0.05), (2.0, 2.0))];
        let config = ChainConfig::default();
        let mut sides = SideCoverage::default();
        let chains = build_chains_with_sides(&lines, &[], &sides, &config);
        assert_eq!(chains.len(), 1, "the stem joins the bar at a T-junction");
        assert_eq!(chains[0].open_ends.len(), 3, "two bar tips and the stem tip: {chains:#?}");
        for line in &lines {
            let (a, b) = (line.segment[0], line.segment[1]);
            see(&mut sides, line, 1.0, a, b);
            see(&mut sides, line, -1.0, a, b);
        }
        let chains = build_chains_with_sides(&lines, &[], &sides, &config);
        assert!(chains[0].closed, "{chains:#?}");
        // A crossing: no segment ends at the crossing, each wall closes by its tips.
        let cross = [segment(0, (0.0, 0.0), (4.0, 0.0)), segment(1, (2.0, -2.0), (2.0, 2.0))];
        let mut sides = SideCoverage::default();
        for line in &cross {
            let (a, b) = (line.segment[0], line.segment[1]);
            see(&mut sides, line, 1.0, a, b);
        }
        assert!(build_chains_with_sides(&cross, &[], &sides, &config).iter().all(|c| !c.closed));
        for line in &cross {
            let (a, b) = (line.segment[0], line.segment[1]);
            see(&mut sides, line, -1.0, a, b);
        }
        assert!(build_chains_with_sides(&cross, &[], &sides, &config)
            .iter()
            .all(|c| c.closed && c.open_ends.is_empty()));
    }

    #[test]
    fn side_coverage_from_scan_points_and_a_flipped_normal() {
        let config = ChainConfig::default();
        let wall = segment(0, (-1.0, 2.0), (1.0, 2.0));
        let points: Vec<Point2<f64>> = (0..=20).map(|i| Point2::new(-1.0 + 0.1 * f64::from(i), 2.01)).collect();
        let mut sides = SideCoverage::default();
        // Too few points, or a viewpoint on the line: nothing recorded.
        sides.observe(std::slice::from_ref(&wall), Point2::new(0.0, 0.0), &points[..2], &config);
        sides.observe(std::slice::from_ref(&wall), Point2::new(3.0, 2.05), &points, &config);
        assert!(sides.is_empty());
        // Points off the line (another wall 10 cm away) do not count.
        let off: Vec<Point2<f64>> = points.iter().map(|p| p + Vector2::new(0.0, 0.1)).collect();
        sides.observe(std::slice::from_ref(&wall), Point2::new(0.0, 0.0), &off, &config);
        assert!(sides.is_empty());
        sides.observe(std::slice::from_ref(&wall), Point2::new(0.0, 0.0), &points, &config);
        assert_eq!(sides.len(), 1);
        assert!(!sides.both_sides_near(&wall, 0, 0.3));
        // A line through the origin whose estimate flips its normal (r passing through 0), seen
        // from one side before and from the other after the flip: both sides are known.
        let before = segment(1, (-1.0, 0.01), (1.0, 0.01));
        let after = segment(1, (1.0, -0.01), (-1.0, -0.01));
        assert!(before.line.normal().dot(&after.line.normal()) < -0.99, "{:?} {:?}", before.line, after.line);
        let on_axis: Vec<Point2<f64>> = (0..=20).map(|i| Point2::new(-1.0 + 0.1 * f64::from(i), 0.0)).collect();
        sides.observe(std::slice::from_ref(&before), Point2::new(0.5, 2.0), &on_axis, &config);
        assert!(!sides.both_sides_near(&after, 0, 0.3));
        sides.observe(std::slice::from_ref(&after), Point2::new(0.5, -2.0), &on_axis, &config);
        assert!(sides.both_sides_near(&after, 0, 0.3) && sides.both_sides_near(&before, 1, 0.3));
        assert_eq!(sides.len(), 2);
        sides.retain(std::slice::from_ref(&wall));
        assert_eq!(sides.len(), 1);
        sides.retain(&[]);
        assert!(sides.is_empty());
    }

    #[test]
    fn weak_duplicate_along_a_well_seen_wall_is_left_out_of_the_chains() {
        // The alcove of lab_complex, seed 18: a 0.6 m segment fitted across the corner, 6.6° off
        // the wall it lies along, seen twice; the wall seen 665 times.
        let mut lines = vec![
            segment(0, (0.0, 0.0), (4.0, 0.0)),
            segment(1, (4.0, 0.0), (4.0, 3.0)),
            segment(2, (4.0, 3.0), (0.0, 3.0)),
            segment(3, (0.0, 3.0), (0.0, 0.0)),
            segment(4, (0.0, 0.05), (0.61, -0.02)),
        ];
        lines[0].observations = 665;
        lines[4].observations = 2;
        let config = ChainConfig::default();
        let chains = build_chains(&lines, &[], &config);
        assert_eq!(chains.len(), 1, "{chains:#?}");
        assert!(chains[0].closed && !chains[0].lines.contains(&LineId(4)), "{chains:#?}");
        // Seen often enough, or off the wall, or at an angle: a line of its own.
        let often = {
            let mut l = lines.clone();
            l[4].observations = 100;
            l
        };
        let off = {
            let mut l = lines.clone();
            l[4] = segment(4, (0.0, 0.15), (0.61, 0.1));
            l[4].observations = 2;
            l
        };
        let steep = {
            let mut l = lines.clone();
            l[4] = segment(4, (0.0, 0.05), (0.3, -0.05));
            l[4].observations = 2;
            l
        };
        // A 6 cm piece at 19° on the wall, seen twice, has no direction to speak of: left out.
        let stub = {
            let mut l = lines.clone();
            l[4] = segment(4, (2.0, 0.01), (2.057, -0.01));
            l[4].observations = 2;
            l
        };
        let chains = build_chains(&stub, &[], &config);
        assert!(chains.len() == 1 && chains[0].closed && !chains[0].lines.contains(&LineId(4)), "stub: {chains:#?}");
        for (what, case) in [("often", often), ("off", off), ("steep", steep)] {
            let chains = build_chains(&case, &[], &config);
            assert!(chains.iter().any(|c| c.lines.contains(&LineId(4))), "{what}: {chains:#?}");
        }
        // The rule off.
        let off_rule = ChainConfig { duplicate_ratio: 0, ..config };
        assert!(build_chains(&lines, &[], &off_rule).iter().any(|c| c.lines.contains(&LineId(4))));
    }
}
