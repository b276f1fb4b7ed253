//! World files: the TOML format of DESIGN.md parsed into a validated [`World`] (walls, boxes,
//! polygons, circles, movers, robot start pose, the optical [`Surface`] of every wall, box and
//! polygon), with errors that name the file, the place and the problem.
//! Entry points: [`World::from_file`], [`World::from_toml_str`], [`WorldError`], [`Mover`].
//!
//! Everything here is in the `world` frame, metres and radians (degrees only in the file keys
//! `heading_deg` and `angle_deg`, converted on reading).

use crate::config::RobotConfig;
use crate::geom;
use nalgebra::Point2;
use serde::Deserialize;
use smartrob_slam::Pose2;
use std::fmt;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

/// Largest coordinate, size or radius magnitude a world file may hold, metres. Anything larger is
/// almost certainly a unit mistake and would ruin `f32` physics precision.
pub const MAX_COORDINATE: f64 = 10_000.0;

/// Shortest edge a wall or polygon may have, metres; shorter ones count as repeated points.
pub const MIN_EDGE_LENGTH: f64 = 1e-6;

/// Smallest size (box side) or radius (pillar, mover) a world file may hold, metres: below a
/// millimetre an obstacle is neither seen (the LMS200's spot is about a centimetre) nor held by
/// the `f32` physics, so a smaller one is almost certainly a unit mistake.
pub const MIN_SIZE: f64 = 1e-3;

/// Largest magnitude of an angle in a world file (`heading_deg`, `angle_deg`), degrees: ten
/// turns. A larger one is almost certainly a mistake, and far beyond it the angle itself is lost
/// to rounding (at 1e15° one unit in the last place is an eighth of a degree).
pub const MAX_ANGLE_DEG: f64 = 3600.0;

/// How a wall, box or polygon reflects the LMS200's 905 nm beam (world-file key `surface`,
/// default `matte`). Only the laser model reads it, and only with
/// [`crate::LaserConfig::surfaces`] switched on; collisions ignore it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Surface {
    /// A light, diffuse surface (painted wall, cardboard): the datasheet range.
    #[default]
    Matte,
    /// Low remission (black paint, dark fabric): returns only up to
    /// [`crate::Surfaces::dark_range_max`].
    Dark,
    /// Clear glass: the beam passes through and hits what lies behind; the robot still collides.
    /// No beam ever sees a glass edge, so map recall leaves glass edges out.
    Glass,
}

impl Surface {
    /// The world-file spelling (`matte`, `dark`, `glass`).
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Surface::Matte => "matte",
            Surface::Dark => "dark",
            Surface::Glass => "glass",
        }
    }
}

/// A zero-thickness wall: a polyline through `points`, joined last to first when `closed`.
#[derive(Debug, Clone, PartialEq)]
pub struct Wall {
    /// Vertices in the world frame, metres (at least two; at least three when closed).
    pub points: Vec<Point2<f64>>,
    /// Whether the last point joins the first.
    pub closed: bool,
    /// Optical surface of every edge of the wall.
    pub surface: Surface,
}

impl Wall {
    /// The straight edges of the wall, in order (including the closing edge when closed).
    #[must_use]
    pub fn edges(&self) -> Vec<[Point2<f64>; 2]> {
        let n = self.points.len();
        let mut edges: Vec<[Point2<f64>; 2]> = self.points.windows(2).map(|w| [w[0], w[1]]).collect();
        if self.closed && n >= 3 {
            edges.push([self.points[n - 1], self.points[0]]);
        }
        edges
    }

    /// Total length of the wall's edges, metres.
    #[must_use]
    pub fn length(&self) -> f64 {
        self.edges().iter().map(|[a, b]| (b - a).norm()).sum()
    }
}

/// A solid rectangle.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxObstacle {
    /// Centre in the world frame, metres.
    pub center: Point2<f64>,
    /// Full size along the box's own x and y axes, metres (both positive).
    pub size: [f64; 2],
    /// Rotation of the box's x axis from the world x axis, radians.
    pub angle: f64,
    /// Optical surface of its four sides.
    pub surface: Surface,
}

impl BoxObstacle {
    /// The four corners, counter-clockwise, in the world frame.
    #[must_use]
    pub fn corners(&self) -> [Point2<f64>; 4] {
        geom::rectangle_corners(self.center, [self.size[0] / 2.0, self.size[1] / 2.0], self.angle)
    }
}

/// A solid simple polygon (convex or concave).
#[derive(Debug, Clone, PartialEq)]
pub struct PolygonObstacle {
    /// Vertices in the world frame, counter-clockwise (reordered on reading if the file gave
    /// them clockwise), at least three, no edge crossing another.
    pub points: Vec<Point2<f64>>,
    /// Optical surface of its sides.
    pub surface: Surface,
}

impl PolygonObstacle {
    /// The polygon's sides, in order, the last joining the last vertex to the first.
    #[must_use]
    pub fn edges(&self) -> Vec<[Point2<f64>; 2]> {
        let n = self.points.len();
        (0..n).map(|i| [self.points[i], self.points[(i + 1) % n]]).collect()
    }
}

/// A solid round pillar. Not a line feature: map metrics exclude it from recall.
#[derive(Debug, Clone, PartialEq)]
pub struct Circle {
    /// Centre in the world frame, metres.
    pub center: Point2<f64>,
    /// Radius, metres (positive).
    pub radius: f64,
}

/// How a mover walks its waypoints (world-file key `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MoverMode {
    /// First to last waypoint, then back, and again (the default).
    #[default]
    BackAndForth,
    /// First to last waypoint, then straight back to the first, and again.
    Loop,
}

/// A person walking through the world: a circle moving along a polyline of waypoints at constant
/// speed. The scanners see it and the robot collides with it (a rapier kinematic body); it is not
/// ground truth, so a map segment made from it counts as a ghost.
#[derive(Debug, Clone, PartialEq)]
pub struct Mover {
    /// Waypoints in the world frame, metres (at least two, no two consecutive equal).
    pub waypoints: Vec<Point2<f64>>,
    /// Walking speed, m/s (positive).
    pub speed: f64,
    /// Radius of the body circle, metres. Default 0.25.
    pub radius: f64,
    /// Back and forth (default) or loop.
    pub mode: MoverMode,
    /// Time before it starts walking, seconds (it stands at the first waypoint). Default 0.
    pub delay: f64,
}

/// Default radius of a mover, metres: a person's shoulder half-width.
pub const DEFAULT_MOVER_RADIUS: f64 = 0.25;

impl Mover {
    /// The straight legs walked in one cycle, in order: the polyline, then back along it
    /// (back and forth) or the closing leg (loop).
    fn legs(&self) -> Vec<[Point2<f64>; 2]> {
        let w = &self.waypoints;
        let mut legs: Vec<[Point2<f64>; 2]> = w.windows(2).map(|p| [p[0], p[1]]).collect();
        match self.mode {
            MoverMode::BackAndForth => {
                let back: Vec<_> = legs.iter().rev().map(|[a, b]| [*b, *a]).collect();
                legs.extend(back);
            }
            MoverMode::Loop => legs.push([w[w.len() - 1], w[0]]),
        }
        legs
    }

    /// Length of one cycle, metres.
    #[must_use]
    pub fn cycle_length(&self) -> f64 {
        self.legs().iter().map(|[a, b]| (b - a).norm()).sum()
    }

    /// Position of the mover's centre at simulated time `t` seconds (world frame): at the first
    /// waypoint until `delay`, then walking its cycle at `speed`, forever.
    #[must_use]
    pub fn position_at(&self, t: f64) -> Point2<f64> {
        let walked = (t - self.delay).max(0.0) * self.speed;
        let cycle = self.cycle_length();
        if walked.is_nan() || walked <= 0.0 || cycle.is_nan() || cycle <= 0.0 {
            return self.waypoints[0];
        }
        let mut left = walked % cycle;
        for [a, b] in self.legs() {
            let len = (b - a).norm();
            if left <= len {
                return a + (b - a) * (left / len);
            }
            left -= len;
        }
        self.waypoints[0]
    }
}

/// A validated world: the ground truth the simulator builds its physics and sensors from.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// The world's name (the file's `name`, or else the file stem).
    pub name: String,
    /// Free-text description from the file.
    pub description: Option<String>,
    /// Start pose of the robot in the world frame.
    pub robot_start: Pose2,
    /// Zero-thickness walls.
    pub walls: Vec<Wall>,
    /// Solid rectangles.
    pub boxes: Vec<BoxObstacle>,
    /// Solid polygons.
    pub polygons: Vec<PolygonObstacle>,
    /// Solid pillars.
    pub circles: Vec<Circle>,
    /// People walking by (not ground truth).
    pub movers: Vec<Mover>,
}

/// What is wrong with a world-file item; part of [`WorldError::Invalid`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Problem {
    /// The file has no `[robot]` table.
    MissingRobot,
    /// The file holds no walls and no obstacles.
    Empty,
    /// A point or size is not a pair of numbers.
    NotAPoint {
        /// Numbers given.
        got: usize,
    },
    /// A number is NaN or infinite.
    NotFinite,
    /// A number's magnitude exceeds [`MAX_COORDINATE`].
    TooLarge,
    /// A size or radius is zero or negative.
    NotPositive,
    /// A size or radius is positive but below [`MIN_SIZE`].
    TooSmall,
    /// An angle's magnitude exceeds [`MAX_ANGLE_DEG`].
    AngleTooLarge,
    /// Too few points for the item.
    TooFewPoints {
        /// Points given.
        got: usize,
        /// Points needed.
        need: usize,
    },
    /// Two consecutive points coincide (the edge from point `index` has zero length).
    ZeroLengthEdge {
        /// Index of the edge's first point.
        index: usize,
    },
    /// Two non-adjacent polygon sides touch or cross.
    SelfIntersecting {
        /// First side (from vertex `first` to `first + 1`).
        first: usize,
        /// Second side.
        second: usize,
    },
    /// The polygon has (almost) no area.
    ZeroArea,
    /// A number that must not be negative is.
    Negative,
    /// The robot's footprint at the start pose overlaps a wall or obstacle.
    StartOverlaps {
        /// The item it overlaps, e.g. `walls[0]`.
        item: String,
    },
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::MissingRobot => write!(f, "missing [robot] table with the start pose"),
            Problem::Empty => write!(f, "the world holds no walls and no obstacles"),
            Problem::NotAPoint { got } => {
                write!(f, "expected two numbers [x, y], found {got}")
            }
            Problem::NotFinite => write!(f, "number is NaN or infinite"),
            Problem::TooLarge => write!(f, "number is absurdly large (magnitude above {MAX_COORDINATE} m)"),
            Problem::NotPositive => write!(f, "must be positive"),
            Problem::TooSmall => write!(f, "is below {MIN_SIZE} m: too small to be seen or hit (a unit mistake?)"),
            Problem::AngleTooLarge => {
                write!(f, "angle is absurdly large (magnitude above {MAX_ANGLE_DEG}°, ten turns)")
            }
            Problem::TooFewPoints { got, need } => {
                write!(f, "needs at least {need} points, has {got}")
            }
            Problem::ZeroLengthEdge { index } => {
                write!(f, "zero-length edge: point {index} repeats the point before it")
            }
            Problem::SelfIntersecting { first, second } => {
                write!(f, "polygon intersects itself (sides {first} and {second})")
            }
            Problem::ZeroArea => write!(f, "polygon has zero area"),
            Problem::Negative => write!(f, "must not be negative"),
            Problem::StartOverlaps { item } => write!(f, "the robot footprint at the start pose overlaps {item}"),
        }
    }
}

/// Why a world file could not be read. Every variant names the file; the parse and validation
/// variants also name the line and column and, for validation, the item path
/// (`walls[2].points[3]`).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WorldError {
    /// The file could not be read.
    #[error("{file}: cannot read world file")]
    Io {
        /// The file.
        file: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file is not UTF-8 text.
    #[error("{file}:{line}:{column}: not UTF-8 text")]
    NotUtf8 {
        /// The file.
        file: String,
        /// Line of the first invalid byte (1-based).
        line: usize,
        /// Column of the first invalid byte (1-based, in characters).
        column: usize,
    },
    /// TOML syntax error, unknown key, wrong type or missing key.
    #[error("{file}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// Line (1-based).
        line: usize,
        /// Column (1-based, in characters).
        column: usize,
        /// What the TOML reader said.
        message: String,
    },
    /// The file parses but an item is invalid.
    #[error("{file}:{line}:{column}: {item}: {problem}")]
    Invalid {
        /// The file.
        file: String,
        /// Line (1-based).
        line: usize,
        /// Column (1-based, in characters).
        column: usize,
        /// Path of the item, e.g. `walls[2].points[3]`.
        item: String,
        /// What is wrong.
        problem: Problem,
    },
}

impl WorldError {
    /// The validation problem, if this is a validation error.
    #[must_use]
    pub fn problem(&self) -> Option<&Problem> {
        match self {
            WorldError::Invalid { problem, .. } => Some(problem),
            _ => None,
        }
    }

    /// The (line, column) the error points at, if any (1-based).
    #[must_use]
    pub fn location(&self) -> Option<(usize, usize)> {
        match self {
            WorldError::NotUtf8 { line, column, .. }
            | WorldError::Parse { line, column, .. }
            | WorldError::Invalid { line, column, .. } => Some((*line, *column)),
            WorldError::Io { .. } => None,
        }
    }
}

// ---- raw file layout (serde) -------------------------------------------------------------

/// `[x, y]`; read as a list so that a wrong length is reported (serde's fixed arrays
/// silently ignore extra elements in TOML).
type RawPoint = Spanned<Vec<f64>>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWorld {
    name: Option<String>,
    description: Option<String>,
    robot: Option<Spanned<RawRobot>>,
    #[serde(default)]
    walls: Vec<Spanned<RawWall>>,
    #[serde(default)]
    boxes: Vec<Spanned<RawBox>>,
    #[serde(default)]
    polygons: Vec<Spanned<RawPolygon>>,
    #[serde(default)]
    circles: Vec<Spanned<RawCircle>>,
    #[serde(default)]
    movers: Vec<Spanned<RawMover>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    x: Spanned<f64>,
    y: Spanned<f64>,
    #[serde(default)]
    heading_deg: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWall {
    points: Spanned<Vec<RawPoint>>,
    #[serde(default)]
    closed: bool,
    #[serde(default)]
    surface: Surface,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBox {
    center: RawPoint,
    size: RawPoint,
    #[serde(default)]
    angle_deg: Option<Spanned<f64>>,
    #[serde(default)]
    surface: Surface,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPolygon {
    points: Spanned<Vec<RawPoint>>,
    #[serde(default)]
    surface: Surface,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMover {
    waypoints: Spanned<Vec<RawPoint>>,
    speed: Spanned<f64>,
    #[serde(default)]
    radius: Option<Spanned<f64>>,
    #[serde(default)]
    mode: MoverMode,
    #[serde(default)]
    delay: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCircle {
    center: RawPoint,
    radius: Spanned<f64>,
}

/// Byte offset → (line, column), both 1-based, column counted in characters.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

/// Builds validation errors for one file.
struct Checker<'a> {
    file: &'a str,
    text: &'a str,
}

impl Checker<'_> {
    fn err(&self, span: Range<usize>, item: impl Into<String>, problem: Problem) -> WorldError {
        let (line, column) = line_column(self.text, span.start);
        WorldError::Invalid { file: self.file.to_string(), line, column, item: item.into(), problem }
    }

    /// An angle in degrees: finite and within ±[`MAX_ANGLE_DEG`].
    fn angle_deg(&self, v: &Spanned<f64>, item: &str) -> Result<f64, WorldError> {
        self.bounded(v, item, MAX_ANGLE_DEG, Problem::AngleTooLarge)
    }

    /// Sizes or a radius given at `span`: each positive and at least [`MIN_SIZE`].
    fn sizes(&self, values: &[f64], span: Range<usize>, item: &str) -> Result<(), WorldError> {
        if values.iter().any(|&v| v <= 0.0) {
            return Err(self.err(span, item, Problem::NotPositive));
        }
        if values.iter().any(|&v| v < MIN_SIZE) {
            return Err(self.err(span, item, Problem::TooSmall));
        }
        Ok(())
    }

    /// A coordinate, size or radius: finite and within ±[`MAX_COORDINATE`].
    fn number(&self, v: &Spanned<f64>, item: &str) -> Result<f64, WorldError> {
        self.bounded(v, item, MAX_COORDINATE, Problem::TooLarge)
    }

    /// A finite number of magnitude at most `max` (`too_large` beyond it).
    fn bounded(&self, v: &Spanned<f64>, item: &str, max: f64, too_large: Problem) -> Result<f64, WorldError> {
        let x = *v.get_ref();
        if !x.is_finite() {
            return Err(self.err(v.span(), item, Problem::NotFinite));
        }
        if x.abs() > max {
            return Err(self.err(v.span(), item, too_large));
        }
        Ok(x)
    }

    fn pair(&self, v: &RawPoint, item: &str) -> Result<[f64; 2], WorldError> {
        let &[x, y] = v.get_ref().as_slice() else {
            let got = v.get_ref().len();
            return Err(self.err(v.span(), item, Problem::NotAPoint { got }));
        };
        if !x.is_finite() || !y.is_finite() {
            return Err(self.err(v.span(), item, Problem::NotFinite));
        }
        if x.abs() > MAX_COORDINATE || y.abs() > MAX_COORDINATE {
            return Err(self.err(v.span(), item, Problem::TooLarge));
        }
        Ok([x, y])
    }

    fn point(&self, v: &RawPoint, item: &str) -> Result<Point2<f64>, WorldError> {
        let [x, y] = self.pair(v, item)?;
        Ok(Point2::new(x, y))
    }

    /// Checks a point list: finite, bounded, at least `need` points, no zero-length edge
    /// (including the closing edge when `closed`).
    fn points(
        &self,
        raw: &Spanned<Vec<RawPoint>>,
        item: &str,
        need: usize,
        closed: bool,
    ) -> Result<Vec<Point2<f64>>, WorldError> {
        self.point_list(raw, item, "points", need, closed)
    }

    /// [`Checker::points`] for a list under key `key` (`points`, `waypoints`).
    fn point_list(
        &self,
        raw: &Spanned<Vec<RawPoint>>,
        item: &str,
        key: &str,
        need: usize,
        closed: bool,
    ) -> Result<Vec<Point2<f64>>, WorldError> {
        let list = raw.get_ref();
        if list.len() < need {
            return Err(self.err(raw.span(), format!("{item}.{key}"), Problem::TooFewPoints { got: list.len(), need }));
        }
        let mut points: Vec<Point2<f64>> = Vec::with_capacity(list.len());
        for (i, p) in list.iter().enumerate() {
            let here = format!("{item}.{key}[{i}]");
            let point = self.point(p, &here)?;
            if let Some(prev) = points.last() {
                if (point - prev).norm() < MIN_EDGE_LENGTH {
                    return Err(self.err(p.span(), here, Problem::ZeroLengthEdge { index: i }));
                }
            }
            points.push(point);
        }
        if closed && (points[points.len() - 1] - points[0]).norm() < MIN_EDGE_LENGTH {
            let last = list.len() - 1;
            return Err(self.err(
                list[last].span(),
                format!("{item}.{key}[{last}]"),
                Problem::ZeroLengthEdge { index: last },
            ));
        }
        Ok(points)
    }
}

impl World {
    /// Reads, parses and validates a world file. The world's name defaults to the file stem.
    ///
    /// # Errors
    /// [`WorldError::Io`] if the file cannot be read, [`WorldError::NotUtf8`] if it is not
    /// text, and every error of [`World::from_toml_str`].
    pub fn from_file(path: &Path) -> Result<World, WorldError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| WorldError::Io { file: file.clone(), source })?;
        let text = match String::from_utf8(bytes) {
            Ok(text) => text,
            Err(e) => {
                let valid = e.utf8_error().valid_up_to();
                let bytes = e.as_bytes();
                // The prefix up to the first bad byte is valid UTF-8 by construction.
                let prefix = std::str::from_utf8(&bytes[..valid]).unwrap_or("");
                let (line, column) = line_column(prefix, prefix.len());
                return Err(WorldError::NotUtf8 { file, line, column });
            }
        };
        World::from_toml_str(&text, &file)
    }

    /// Parses and validates world-file text. `source_name` names the text in error messages
    /// (usually the file path); its stem is the default world name.
    ///
    /// # Errors
    /// [`WorldError::Parse`] for TOML syntax errors, unknown keys, wrong types and missing keys;
    /// [`WorldError::Invalid`] for a missing `[robot]`, non-finite or absurdly large numbers,
    /// zero-length edges, too few points, self-intersecting or zero-area polygons, non-positive
    /// sizes or radii, an empty world, and a start pose whose footprint (the default SmartROB-2
    /// body, [`RobotConfig::default`]) overlaps a wall or obstacle.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<World, WorldError> {
        let raw: RawWorld = toml::from_str(text).map_err(|e| {
            let (line, column) = line_column(text, e.span().map_or(0, |s| s.start));
            WorldError::Parse { file: source_name.to_string(), line, column, message: e.message().trim().to_string() }
        })?;
        let ck = Checker { file: source_name, text };

        let Some(robot) = raw.robot.as_ref() else {
            return Err(ck.err(0..0, "robot", Problem::MissingRobot));
        };
        let r = robot.get_ref();
        let x = ck.number(&r.x, "robot.x")?;
        let y = ck.number(&r.y, "robot.y")?;
        let heading_deg = match &r.heading_deg {
            Some(h) => ck.angle_deg(h, "robot.heading_deg")?,
            None => 0.0,
        };
        let robot_start = Pose2::new(x, y, heading_deg.to_radians());

        let mut walls = Vec::with_capacity(raw.walls.len());
        for (i, w) in raw.walls.iter().enumerate() {
            let item = format!("walls[{i}]");
            let wr = w.get_ref();
            let need = if wr.closed { 3 } else { 2 };
            let points = ck.points(&wr.points, &item, need, wr.closed)?;
            walls.push(Wall { points, closed: wr.closed, surface: wr.surface });
        }

        let mut boxes = Vec::with_capacity(raw.boxes.len());
        for (i, b) in raw.boxes.iter().enumerate() {
            let item = format!("boxes[{i}]");
            let br = b.get_ref();
            let center = ck.point(&br.center, &format!("{item}.center"))?;
            let size = ck.pair(&br.size, &format!("{item}.size"))?;
            ck.sizes(&size, br.size.span(), &format!("{item}.size"))?;
            let angle = match &br.angle_deg {
                Some(a) => smartrob_slam::wrap_angle(ck.angle_deg(a, &format!("{item}.angle_deg"))?.to_radians()),
                None => 0.0,
            };
            boxes.push(BoxObstacle { center, size, angle, surface: br.surface });
        }

        let mut polygons = Vec::with_capacity(raw.polygons.len());
        for (i, p) in raw.polygons.iter().enumerate() {
            let item = format!("polygons[{i}]");
            let pr = p.get_ref();
            let mut points = ck.points(&pr.points, &item, 3, true)?;
            if let Some((first, second)) = geom::first_self_intersection(&points) {
                return Err(ck.err(
                    pr.points.span(),
                    format!("{item}.points"),
                    Problem::SelfIntersecting { first, second },
                ));
            }
            let area2 = geom::signed_area2(&points);
            let scale: f64 = points.iter().map(|q| q.coords.norm_squared()).fold(1.0, f64::max);
            if area2.abs() <= 1e-12 * scale {
                return Err(ck.err(pr.points.span(), format!("{item}.points"), Problem::ZeroArea));
            }
            if area2 < 0.0 {
                points.reverse();
            }
            polygons.push(PolygonObstacle { points, surface: pr.surface });
        }

        let mut circles = Vec::with_capacity(raw.circles.len());
        for (i, c) in raw.circles.iter().enumerate() {
            let item = format!("circles[{i}]");
            let cr = c.get_ref();
            let center = ck.point(&cr.center, &format!("{item}.center"))?;
            let radius = ck.number(&cr.radius, &format!("{item}.radius"))?;
            ck.sizes(&[radius], cr.radius.span(), &format!("{item}.radius"))?;
            circles.push(Circle { center, radius });
        }

        let mut movers = Vec::with_capacity(raw.movers.len());
        for (i, m) in raw.movers.iter().enumerate() {
            let item = format!("movers[{i}]");
            let mr = m.get_ref();
            let closed = mr.mode == MoverMode::Loop;
            let waypoints = ck.point_list(&mr.waypoints, &item, "waypoints", 2, closed)?;
            let speed = ck.number(&mr.speed, &format!("{item}.speed"))?;
            if speed <= 0.0 {
                return Err(ck.err(mr.speed.span(), format!("{item}.speed"), Problem::NotPositive));
            }
            let radius = match &mr.radius {
                Some(r) => {
                    let v = ck.number(r, &format!("{item}.radius"))?;
                    ck.sizes(&[v], r.span(), &format!("{item}.radius"))?;
                    v
                }
                None => DEFAULT_MOVER_RADIUS,
            };
            let delay = match &mr.delay {
                Some(d) => {
                    let v = ck.number(d, &format!("{item}.delay"))?;
                    if v < 0.0 {
                        return Err(ck.err(d.span(), format!("{item}.delay"), Problem::Negative));
                    }
                    v
                }
                None => 0.0,
            };
            movers.push(Mover { waypoints, speed, radius, mode: mr.mode, delay });
        }

        if walls.is_empty() && boxes.is_empty() && polygons.is_empty() && circles.is_empty() {
            return Err(ck.err(0..0, "world", Problem::Empty));
        }

        let name = raw.name.clone().unwrap_or_else(|| {
            Path::new(source_name).file_stem().map_or_else(|| source_name.to_string(), |s| s.to_string_lossy().into())
        });
        let body = RobotConfig::default().footprint(robot_start);
        for (i, m) in movers.iter().enumerate() {
            if geom::polygon_point_distance(&body, m.position_at(0.0)) <= m.radius {
                return Err(ck.err(robot.span(), "robot", Problem::StartOverlaps { item: format!("movers[{i}]") }));
            }
        }
        let world =
            World { name, description: raw.description.clone(), robot_start, walls, boxes, polygons, circles, movers };

        if let Some(hit) = world.first_overlap(robot_start, &RobotConfig::default()) {
            return Err(ck.err(robot.span(), "robot", Problem::StartOverlaps { item: hit }));
        }
        Ok(world)
    }

    /// Every ground-truth straight edge in the world frame: wall edges, box sides, polygon
    /// sides, in that order. Circles are not edges.
    #[must_use]
    pub fn edges(&self) -> Vec<[Point2<f64>; 2]> {
        let mut edges = Vec::new();
        for w in &self.walls {
            edges.extend(w.edges());
        }
        for b in &self.boxes {
            let c = b.corners();
            edges.extend((0..4).map(|i| [c[i], c[(i + 1) % 4]]));
        }
        for p in &self.polygons {
            edges.extend(p.edges());
        }
        edges
    }

    /// The optical surface of every edge of [`World::edges`], in the same order.
    #[must_use]
    pub fn edge_surfaces(&self) -> Vec<Surface> {
        let mut out = Vec::new();
        for w in &self.walls {
            out.extend(std::iter::repeat_n(w.surface, w.edges().len()));
        }
        for b in &self.boxes {
            out.extend([b.surface; 4]);
        }
        for p in &self.polygons {
            out.extend(std::iter::repeat_n(p.surface, p.points.len()));
        }
        out
    }

    /// For every edge of [`World::edges`], in the same order: whether a laser beam can see it
    /// (false for `glass`). Map recall counts only the visible ones.
    #[must_use]
    pub fn edges_visible_to_laser(&self) -> Vec<bool> {
        self.edge_surfaces().into_iter().map(|s| s != Surface::Glass).collect()
    }

    /// Axis-aligned bounding box `(min, max)` of all walls and obstacles in the world frame,
    /// metres.
    #[must_use]
    pub fn bounding_box(&self) -> ([f64; 2], [f64; 2]) {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut add = |p: Point2<f64>, pad: f64| {
            lo[0] = lo[0].min(p.x - pad);
            lo[1] = lo[1].min(p.y - pad);
            hi[0] = hi[0].max(p.x + pad);
            hi[1] = hi[1].max(p.y + pad);
        };
        for [a, b] in self.edges() {
            add(a, 0.0);
            add(b, 0.0);
        }
        for c in &self.circles {
            add(c.center, c.radius);
        }
        if lo[0] > hi[0] {
            let p = Point2::new(self.robot_start.x, self.robot_start.y);
            return ([p.x, p.y], [p.x, p.y]);
        }
        (lo, hi)
    }

    /// Total length of all walls, metres (obstacle sides not included).
    #[must_use]
    pub fn total_wall_length(&self) -> f64 {
        // A fold from +0 (an empty `f64` sum is −0, which prints as "-0.00").
        self.walls.iter().map(Wall::length).fold(0.0, |total, length| total + length)
    }

    /// Whether the world has closed walls and the robot starts outside all of them: a start pose
    /// with swapped or mistyped coordinates, most often (a closed wall may also be a free-standing
    /// island, so this is a note, not an error).
    #[must_use]
    pub fn start_outside_every_closed_wall(&self) -> bool {
        let start = Point2::new(self.robot_start.x, self.robot_start.y);
        let mut closed = self.walls.iter().filter(|w| w.closed).peekable();
        closed.peek().is_some() && closed.all(|w| !geom::point_in_polygon(start, &w.points))
    }

    /// A few lines saying what the world holds: name, start pose, counts, bounding box, total
    /// wall length. This is what `smartrob check` prints.
    #[must_use]
    pub fn summary(&self) -> String {
        let (lo, hi) = self.bounding_box();
        let wall_edges: usize = self.walls.iter().map(|w| w.edges().len()).sum();
        let mut s = format!("world {}\n", self.name);
        if let Some(d) = &self.description {
            s += &format!("  description: {}\n", d.trim());
        }
        s += &format!(
            "  start pose: x {:.3} m, y {:.3} m, heading {:.1}°\n",
            self.robot_start.x,
            self.robot_start.y,
            self.robot_start.phi.to_degrees()
        );
        s += &format!(
            "  walls: {} ({} edges, {} closed), total wall length {:.2} m\n",
            self.walls.len(),
            wall_edges,
            self.walls.iter().filter(|w| w.closed).count(),
            self.total_wall_length()
        );
        s += &format!(
            "  boxes: {}, polygons: {}, circles: {}, movers: {}\n",
            self.boxes.len(),
            self.polygons.len(),
            self.circles.len(),
            self.movers.len()
        );
        let surfaces = self.edge_surfaces();
        let dark = surfaces.iter().filter(|s| **s == Surface::Dark).count();
        let glass = surfaces.iter().filter(|s| **s == Surface::Glass).count();
        if dark + glass > 0 {
            s += &format!("  surfaces: {dark} dark edges, {glass} glass edges (invisible to the laser)\n");
        }
        s += &format!("  ground-truth straight edges: {}\n", self.edges().len());
        if self.start_outside_every_closed_wall() {
            s += "  note: the start pose lies outside every closed wall; unless open walls or shapes \
                  enclose it, the robot explores an unbounded space (check x and y)\n";
        }
        s += &format!(
            "  bounding box: [{:.2}, {:.2}] to [{:.2}, {:.2}] m ({:.2} m × {:.2} m)\n",
            lo[0],
            lo[1],
            hi[0],
            hi[1],
            hi[0] - lo[0],
            hi[1] - lo[1]
        );
        s
    }

    /// Distance from the robot footprint (`robot`'s body rectangle, centred on the axle) at
    /// `pose_world` to the nearest wall or obstacle, metres; zero when it touches or overlaps.
    #[must_use]
    pub fn clearance(&self, pose_world: Pose2, robot: &RobotConfig) -> f64 {
        let body = robot.footprint(pose_world);
        let mut best = f64::INFINITY;
        for [a, b] in self.wall_edges_iter() {
            best = best.min(geom::polygon_segment_distance(&body, a, b));
        }
        for b in &self.boxes {
            best = best.min(polygon_polygon_distance(&body, &b.corners()));
        }
        for p in &self.polygons {
            best = best.min(polygon_polygon_distance(&body, &p.points));
        }
        for c in &self.circles {
            best = best.min((geom::polygon_point_distance(&body, c.center) - c.radius).max(0.0));
        }
        best
    }

    /// The first item (path such as `walls[0]`) that the footprint at `pose_world` touches.
    fn first_overlap(&self, pose_world: Pose2, robot: &RobotConfig) -> Option<String> {
        let body = robot.footprint(pose_world);
        for (i, w) in self.walls.iter().enumerate() {
            if w.edges().iter().any(|[a, b]| geom::polygon_segment_distance(&body, *a, *b) <= 0.0) {
                return Some(format!("walls[{i}]"));
            }
        }
        for (i, b) in self.boxes.iter().enumerate() {
            if polygon_polygon_distance(&body, &b.corners()) <= 0.0 {
                return Some(format!("boxes[{i}]"));
            }
        }
        for (i, p) in self.polygons.iter().enumerate() {
            if polygon_polygon_distance(&body, &p.points) <= 0.0 {
                return Some(format!("polygons[{i}]"));
            }
        }
        for (i, c) in self.circles.iter().enumerate() {
            if geom::polygon_point_distance(&body, c.center) <= c.radius {
                return Some(format!("circles[{i}]"));
            }
        }
        None
    }

    fn wall_edges_iter(&self) -> impl Iterator<Item = [Point2<f64>; 2]> + '_ {
        self.walls.iter().flat_map(Wall::edges)
    }
}

/// Distance between two polygon regions (zero when they overlap or one holds the other).
fn polygon_polygon_distance(p: &[Point2<f64>], q: &[Point2<f64>]) -> f64 {
    if q.iter().any(|v| geom::point_in_polygon(*v, p)) || p.iter().any(|v| geom::point_in_polygon(*v, q)) {
        return 0.0;
    }
    let n = q.len();
    (0..n).map(|i| geom::polygon_segment_distance(p, q[i], q[(i + 1) % n])).fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::{line_column, World};

    /// A start pose outside the only closed wall gets a note in the summary; one inside it,
    /// or a world without closed walls, none.
    #[test]
    fn a_start_outside_every_closed_wall_is_noted() {
        let world = |x: f64, closed: bool| {
            let text = format!(
                "name = \"room\"\n[robot]\nx = {x}\ny = 1\nheading_deg = 0\n[[walls]]\npoints = [[0, 0], [4, 0], [4, 4], [0, 4]]\nclosed = {closed}\n"
            );
            World::from_toml_str(&text, "room.toml").expect("valid")
        };
        for (x, closed, noted) in [(10.0, true, true), (1.0, true, false), (10.0, false, false)] {
            let w = world(x, closed);
            assert_eq!(w.start_outside_every_closed_wall(), noted, "x {x}, closed {closed}");
            assert_eq!(w.summary().contains("outside every closed wall"), noted, "{}", w.summary());
        }
    }

    /// A world without walls (a circle only) has 0.00 m of walls, not "-0.00" (an empty `f64`
    /// sum is −0).
    #[test]
    fn a_world_without_walls_has_zero_wall_length() {
        let text =
            "name = \"pillar\"\n[robot]\nx = 1\ny = 1\nheading_deg = 0\n[[circles]]\ncenter = [3, 3]\nradius = 0.5\n";
        let world = World::from_toml_str(text, "pillar.toml").expect("valid");
        assert!(world.total_wall_length().is_sign_positive());
        assert!(world.summary().contains("total wall length 0.00 m"), "{}", world.summary());
    }

    #[test]
    fn columns_count_characters_not_bytes() {
        let text = "aé\nbé x";
        let offset = text.find('x').expect("x");
        assert_eq!(line_column(text, offset), (2, 4));
        assert_eq!(line_column(text, 0), (1, 1));
        assert_eq!(line_column(text, 10_000), (2, 5));
    }
}
