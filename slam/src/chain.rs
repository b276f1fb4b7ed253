//! Chains of map segments joined at corners, and their open ends: the frontiers where the
//! explorer gathers new information (the SmartROB-2 paper, figure 2). Entry points:
//! [`build_chains`], [`Chain`], [`OpenEnd`], [`ChainConfig`].
//!
//! Two map lines are joined at one end each when their lines intersect (at an angle of at least
//! [`ChainConfig::min_corner_angle`]) near an endpoint of both segments: within
//! [`ChainConfig::link_tolerance`] when an extracted corner linked them, within the tighter
//! [`ChainConfig::corner_tolerance`] on geometry alone. A chain is a connected set of joined lines;
//! it is closed when no end is left open (every line then lies on a cycle around a contour).

use crate::geometry::Line;
use crate::map::{LineId, MapLine, SegmentExtent};
use nalgebra::{Point2, Vector2};
use std::collections::BTreeSet;

/// Rules for joining map segments into chains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainConfig {
    /// Largest distance along each line between the intersection and the joined segment end,
    /// when only geometry supports the corner, metres (default 0.3).
    pub corner_tolerance: f64,
    /// The same when an extracted corner linked the two lines, metres (default 0.6).
    pub link_tolerance: f64,
    /// Smallest angle between two joined lines, radians (default 20°).
    pub min_corner_angle: f64,
    /// Lines with fewer observations are left out of chains (default 2: a line seen once is
    /// not yet a contour).
    pub min_observations: u32,
}

impl Default for ChainConfig {
    fn default() -> Self {
        ChainConfig {
            corner_tolerance: 0.3,
            link_tolerance: 0.6,
            min_corner_angle: 20f64.to_radians(),
            min_observations: 2,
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
#[must_use]
pub fn build_chains(lines: &[MapLine], links: &[(LineId, LineId)], config: &ChainConfig) -> Vec<Chain> {
    let mut kept: Vec<&MapLine> =
        lines.iter().filter(|l| l.observations >= config.min_observations && l.length() > 0.0).collect();
    kept.sort_by_key(|l| l.id);
    let linked: BTreeSet<(LineId, LineId)> = links.iter().map(|&(a, b)| if a <= b { (a, b) } else { (b, a) }).collect();
    let n = kept.len();
    let mut joins: Vec<(End, End)> = Vec::new();
    let sin_min = config.min_corner_angle.sin();
    let reach = config.link_tolerance.max(config.corner_tolerance);
    for a in 0..n {
        for b in (a + 1)..n {
            let (la, lb) = (kept[a], kept[b]);
            if !boxes_near(la, lb, reach) {
                continue;
            }
            let tolerance =
                if linked.contains(&(la.id, lb.id)) { config.link_tolerance } else { config.corner_tolerance };
            if let Some((ea, eb)) = corner_between(la, lb, tolerance, sin_min) {
                joins.push(((a, ea), (b, eb)));
            }
        }
    }

    // Components by union-find.
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for &((a, _), (b, _)) in &joins {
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
    let mut chains = Vec::new();
    let mut done = vec![false; n];
    for start in 0..n {
        let root = find(&mut parent, start);
        if done[root] {
            continue;
        }
        done[root] = true;
        let members: Vec<usize> = (0..n).filter(|&i| find(&mut parent, i) == root).collect();
        let mut open_ends = Vec::new();
        for &i in &members {
            for (end, joined) in neighbours[i].iter().enumerate() {
                if joined.is_empty() {
                    let line = kept[i];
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
            closed: open_ends.is_empty() && members.len() >= 3,
            open_ends,
        });
    }
    chains.sort_by_key(|c| c.id);
    chains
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
    let [p, q] = l.segment;
    (Point2::new(p.x.min(q.x), p.y.min(q.y)), Point2::new(p.x.max(q.x), p.y.max(q.y)))
}

/// The ends of `a` and `b` that meet at their lines' intersection, if the intersection lies
/// within `tolerance` (along each line) of one end of each segment.
fn corner_between(a: &MapLine, b: &MapLine, tolerance: f64, sin_min_angle: f64) -> Option<(usize, usize)> {
    let (na, nb) = (a.line.normal(), b.line.normal());
    let det = na.x * nb.y - na.y * nb.x; // sin of the angle between the lines
    if det.abs() < sin_min_angle {
        return None;
    }
    let x = (a.line.r * nb.y - b.line.r * na.y) / det;
    let y = (na.x * b.line.r - nb.x * a.line.r) / det;
    let corner = Point2::new(x, y);
    let ea = nearest_end(a, corner, tolerance)?;
    let eb = nearest_end(b, corner, tolerance)?;
    Some((ea, eb))
}

/// The end of the segment within `tolerance` of `corner` along the line (on either side).
fn nearest_end(l: &MapLine, corner: Point2<f64>, tolerance: f64) -> Option<usize> {
    let extent = SegmentExtent::of_points(l.line, l.segment[0], l.segment[1]);
    let s = l.line.abscissa(corner);
    let (d0, d1) = ((s - extent.start).abs(), (s - extent.end).abs());
    // segment[0] has the smaller abscissa (see MapLine::segment).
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
            segment(1, (2.2, 0.0), (4.0, 0.0)),
            segment(2, (0.0, 0.3), (2.0, 0.3)),
        ];
        let chains = build_chains(&lines, &[], &ChainConfig::default());
        assert_eq!(chains.len(), 3);
        assert!(chains.iter().all(|c| c.open_ends.len() == 2 && !c.closed));
        lines[2].observations = 1;
        assert_eq!(build_chains(&lines, &[], &ChainConfig::default()).len(), 2);
    }
}
