//! Line and segment features as extracted from one scan set, in the robot frame. Entry points:
//! [`LineObservation`], [`Corner`], [`Extraction`].

use crate::geometry::{Line, Segment};
use nalgebra::{Matrix2, Point2};

/// One extracted wall segment, in the robot frame: the fitted line with its (α, r) covariance and
/// the two endpoints (the first and last supporting points projected onto the line, in scan order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineObservation {
    /// The fitted line in the robot frame.
    pub line: Line,
    /// Covariance of (α, r): rad², rad·m, m².
    pub covariance: Matrix2<f64>,
    /// Endpoints on the line, in scan (counter-clockwise) order.
    pub endpoints: Segment,
    /// Number of scan points that support the fit.
    pub num_points: usize,
}

impl LineObservation {
    /// Length of the segment, metres.
    #[must_use]
    pub fn length(&self) -> f64 {
        (self.endpoints[1] - self.endpoints[0]).norm()
    }
}

/// Two consecutive segments that meet: the end of `first` and the start of `second` are close and
/// their lines intersect near them. This adjacency is what builds chains in the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corner {
    /// Index into [`Extraction::segments`] of the segment whose end meets the other.
    pub first: usize,
    /// Index of the segment whose start meets `first`'s end.
    pub second: usize,
    /// The intersection of the two lines, robot frame.
    pub point: Point2<f64>,
}

/// The result of extracting features from one scan set.
#[derive(Debug, PartialEq, Default)]
pub struct Extraction {
    /// The segments, in scan order.
    pub segments: Vec<LineObservation>,
    /// Adjacencies between segments.
    pub corners: Vec<Corner>,
    /// All valid scan points in the robot frame, in the merged 360° order (for figures and for the
    /// explorer's occupancy grid).
    pub points: Vec<Point2<f64>>,
    /// For each point, the index of the segment it supports, or `None` (clutter, too short).
    pub point_segment: Vec<Option<usize>>,
    /// For each point, the robot-frame position of the scanner that measured it (the drop rule
    /// follows each beam from its own scanner); empty: every point as seen from the robot origin.
    pub origins: Vec<Point2<f64>>,
}

impl Clone for Extraction {
    fn clone(&self) -> Self {
        Extraction {
            segments: self.segments.clone(),
            corners: self.corners.clone(),
            points: self.points.clone(),
            point_segment: self.point_segment.clone(),
            origins: self.origins.clone(),
        }
    }

    /// Reuses every list's allocation (the per-step record copies every extraction).
    fn clone_from(&mut self, source: &Self) {
        // Destructured, so that a new field cannot be forgotten here.
        let Extraction { segments, corners, points, point_segment, origins } = source;
        self.segments.clone_from(segments);
        self.corners.clone_from(corners);
        self.points.clone_from(points);
        self.point_segment.clone_from(point_segment);
        self.origins.clone_from(origins);
    }
}
