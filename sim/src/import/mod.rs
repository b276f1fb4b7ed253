//! Worlds from real buildings: a ROS map_server occupancy map (YAML with `image`, `resolution`,
//! `origin`, `negate`, `occupied_thresh`, `free_thresh`; the image a PGM or PNG) turned into a
//! world file. Entry points: [`import_map`], [`world_from_grid`], [`OccupancyGrid`],
//! [`ImportOptions`].
//!
//! The steps, each a documented choice:
//! 1. **Classify** every pixel as map_server's trinary mode does: gray level v (mean of the colour
//!    channels), p = (255 − v)/255 (v/255 with `negate: 1`); occupied if p > `occupied_thresh`,
//!    free if p < `free_thresh`, unknown otherwise.
//! 2. **Close unknown space**: unknown pixels and everything outside the image count as
//!    occupied, so every world is closed. (Where walls are drawn anti-aliased gray, as in the
//!    Willow Garage map, the wall is then the free/unknown border.)
//! 3. **Drop specks**: occupied pieces (8-connected) of fewer than
//!    [`ImportOptions::min_obstacle_cells`] pixels (default 30) that do not touch the image border
//!    become free. Then ([`ImportOptions::open_cells`] = N > 0, default 2) the free space is
//!    *opened* by a (2N + 1)-pixel square: free pixels that no such square of free pixels covers
//!    become occupied. This removes laser-ray spikes and slivers narrower than the square while
//!    keeping axis-aligned corners exact.
//! 4. **Keep one free region** (4-connected): the one holding `--start` if given, else the
//!    largest. All other free pixels count as occupied: they are out of the robot's reach. Free
//!    space reaching the image border is closed by the border (a map painted free outside the
//!    building, as MIT Building 31 is, keeps that outside up to the image edge).
//! 5. **Remove pinch points**: where two free pixels touch only at a corner, one more pixel is
//!    made occupied, so that every contour is a simple closed curve apart from every other.
//! 6. **Trace contours** along pixel edges between the kept region and the rest: one outer
//!    contour (written as a closed `[[walls]]` polyline) and one per hole (written as a solid
//!    `[[polygons]]` obstacle).
//! 7. **Simplify** each contour by Douglas–Peucker with a tolerance of
//!    [`ImportOptions::tolerance_cells`] pixels (default 2: every vertex kept lies on the traced
//!    border, and the walls between them stay within two cells of it), halving it for any
//!    contour that would then touch itself or another, down to the exact staircase.
//!
//! Why these defaults (30-pixel specks, opening by 2, 2 cells): the borders of a map built by a
//! SLAM system from real scans wander a cell or two off a straight wall, and its rooms hold
//! specks of clutter. Traced at one cell, a straight wall of the map becomes a zigzag of short
//! faces a few degrees apart, and the simulated scans of it a string of short, tilted segments
//! that the filter associates badly. Explored with the full EKF at seeds 1–4, the five shared
//! building maps gave a mean precision of 0.92 with these defaults (15 of 20 runs ≥ 0.95)
//! against 0.75 (1 of 20) with 30-pixel specks and opening by 2 but one cell, and 0.54 (seeds
//! 1–2, none) with 3-pixel specks, no opening and one cell, the defaults before (README,
//! "Generated worlds and imported building maps").
//! `--tolerance-cells 1 --min-obstacle-cells 3 --open-cells 0` keeps the map closest to its
//! pixels.
//! 8. **Start pose**: `--start` if given, else the free pixel farthest from any wall (heading 0),
//!    which lies in the biggest open space of the kept region.

mod image;

pub use image::{read_gray, GrayImage};

use crate::config::RobotConfig;
use crate::generate::{label_components, label_regions, squared_distance_transform};
use crate::world::{World, WorldError};
use serde::Deserialize;
use smartrob_slam::Pose2;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What a pixel of the map says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Occupancy {
    /// Free space.
    Free,
    /// Occupied by a wall or an obstacle.
    Occupied,
    /// Never observed.
    Unknown,
}

/// A classified occupancy map.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Side of a pixel, metres.
    pub resolution: f64,
    /// World pose of the lower-left corner of the image: x, y (metres), yaw (radians).
    pub origin: [f64; 3],
    /// Pixels row-major, the top image row first (as in the image file).
    pub cells: Vec<Occupancy>,
}

impl OccupancyGrid {
    /// Classifies gray levels with map_server's trinary rule (module docs, step 1).
    #[must_use]
    pub fn from_gray(image: &GrayImage, meta: &MapMetadata) -> Self {
        let cells = image
            .gray
            .iter()
            .map(|&v| {
                let p = if meta.negate { v / 255.0 } else { (255.0 - v) / 255.0 };
                if p > meta.occupied_thresh {
                    Occupancy::Occupied
                } else if p < meta.free_thresh {
                    Occupancy::Free
                } else {
                    Occupancy::Unknown
                }
            })
            .collect();
        OccupancyGrid {
            width: image.width,
            height: image.height,
            resolution: meta.resolution,
            origin: meta.origin,
            cells,
        }
    }
}

/// The map's YAML, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct MapMetadata {
    /// The image file, resolved against the YAML's folder.
    pub image: PathBuf,
    /// Metres per pixel.
    pub resolution: f64,
    /// Pose of the lower-left pixel corner: x, y (metres), yaw (radians).
    pub origin: [f64; 3],
    /// Whether white means occupied.
    pub negate: bool,
    /// Occupancy probability above which a pixel is occupied.
    pub occupied_thresh: f64,
    /// Occupancy probability below which a pixel is free.
    pub free_thresh: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawYaml {
    image: String,
    resolution: f64,
    origin: Vec<f64>,
    #[serde(default)]
    negate: Option<RawFlag>,
    occupied_thresh: f64,
    free_thresh: f64,
    /// map_server's `trinary` (default), `scale` or `raw`; read, and imported as trinary.
    #[serde(default)]
    mode: Option<String>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RawFlag {
    Int(i64),
    Bool(bool),
}

/// How to import.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// Start pose in the world frame (x, y metres, heading radians); `None` picks one (module
    /// docs, step 8).
    pub start: Option<Pose2>,
    /// Douglas–Peucker tolerance, in pixels (default 2; module docs, step 7).
    pub tolerance_cells: f64,
    /// Occupied specks smaller than this many pixels are dropped (default 30).
    pub min_obstacle_cells: usize,
    /// Half-size N of the square that opens the free space (default 2; 0: no opening; module
    /// docs, step 3).
    pub open_cells: usize,
    /// The world's name; `None` takes the YAML's file stem.
    pub name: Option<String>,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions { start: None, tolerance_cells: 2.0, min_obstacle_cells: 30, open_cells: 2, name: None }
    }
}

/// The world made from a map, with what the import did.
#[derive(Debug, Clone)]
pub struct ImportedWorld {
    /// The world file's text (header comments, then the world).
    pub toml: String,
    /// The same world, parsed and validated.
    pub world: World,
    /// Counts of the import.
    pub stats: ImportStats,
}

/// Counts of an import.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImportStats {
    /// Image size, pixels.
    pub width: usize,
    /// Image size, pixels.
    pub height: usize,
    /// Occupied, free and unknown pixels by the map's thresholds.
    pub occupied: usize,
    /// Free pixels.
    pub free: usize,
    /// Unknown pixels.
    pub unknown: usize,
    /// Specks dropped.
    pub specks: usize,
    /// Pixels of the kept free region.
    pub region_cells: usize,
    /// Contours written (one outer wall plus holes).
    pub contours: usize,
    /// Straight edges written.
    pub edges: usize,
    /// Contours left less simplified to keep them apart.
    pub refined: usize,
}

/// Why a map could not be imported. Each names the file it is about.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImportError {
    /// A file could not be read.
    #[error("{file}: cannot read")]
    Io {
        /// The file.
        file: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The YAML is not YAML or has missing, unknown or mistyped keys.
    #[error("{file}: {message}")]
    Yaml {
        /// The YAML file.
        file: String,
        /// What the YAML reader said (with line and column).
        message: String,
    },
    /// A key has a value out of range.
    #[error("{file}: {key}: {problem}")]
    BadValue {
        /// The YAML file.
        file: String,
        /// The key.
        key: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// The image named by the YAML cannot be read.
    #[error("{file}: cannot read the image {image} the map names")]
    MissingImage {
        /// The YAML file.
        file: String,
        /// The image path.
        image: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The image is not a PGM or PNG we can decode.
    #[error("{file}: {message}")]
    Image {
        /// The image file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// Nothing in the map is free.
    #[error("{file}: the map holds no free space")]
    NoFreeSpace {
        /// The map.
        file: String,
    },
    /// `--start` is not in free space.
    #[error("{file}: the start ({x}, {y}) is not on a free pixel of the map")]
    StartNotFree {
        /// The map.
        file: String,
        /// Start x, metres.
        x: f64,
        /// Start y, metres.
        y: f64,
    },
    /// No place in the kept region gives the robot room to turn.
    #[error("{file}: no free place with room for the robot ({clearance:.2} m clearance)")]
    NoRoom {
        /// The map.
        file: String,
        /// Clearance looked for, metres.
        clearance: f64,
    },
    /// The written world does not validate (for a given start: it overlaps a wall).
    #[error("the imported world is invalid")]
    Invalid(#[source] WorldError),
}

/// Reads and checks a map's YAML (the image path is resolved against the YAML's folder).
///
/// # Errors
/// [`ImportError::Io`], [`ImportError::Yaml`] (syntax, unknown or missing keys, wrong types) and
/// [`ImportError::BadValue`] (resolution not positive, origin not three numbers, thresholds not in
/// [0, 1] or free not below occupied, negate not 0 or 1).
pub fn read_map_yaml(path: &Path) -> Result<MapMetadata, ImportError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ImportError::Io { file: file.clone(), source })?;
    let raw: RawYaml =
        serde_yaml_ng::from_str(&text).map_err(|e| ImportError::Yaml { file: file.clone(), message: e.to_string() })?;
    let bad = |key: &'static str, problem: String| ImportError::BadValue { file: file.clone(), key, problem };
    if !(raw.resolution.is_finite() && raw.resolution > 0.0) {
        return Err(bad(
            "resolution",
            format!("must be a positive number of metres per pixel, got {}", raw.resolution),
        ));
    }
    let origin: [f64; 3] = match raw.origin.as_slice() {
        &[x, y, yaw] if x.is_finite() && y.is_finite() && yaw.is_finite() => [x, y, yaw],
        other => return Err(bad("origin", format!("must be three finite numbers [x, y, yaw], got {other:?}"))),
    };
    for (key, v) in [("occupied_thresh", raw.occupied_thresh), ("free_thresh", raw.free_thresh)] {
        if !(0.0..=1.0).contains(&v) {
            return Err(bad(key, format!("must be between 0 and 1, got {v}")));
        }
    }
    if raw.free_thresh >= raw.occupied_thresh {
        return Err(bad(
            "free_thresh",
            format!("must be below occupied_thresh ({} ≥ {})", raw.free_thresh, raw.occupied_thresh),
        ));
    }
    let negate = match raw.negate {
        None | Some(RawFlag::Int(0)) | Some(RawFlag::Bool(false)) => false,
        Some(RawFlag::Int(1)) | Some(RawFlag::Bool(true)) => true,
        Some(RawFlag::Int(n)) => return Err(bad("negate", format!("must be 0 or 1, got {n}"))),
    };
    if let Some(mode) = &raw.mode {
        if !["trinary", "scale", "raw"].contains(&mode.as_str()) {
            return Err(bad("mode", format!("must be trinary, scale or raw, got {mode:?}")));
        }
    }
    let image = path.parent().unwrap_or(Path::new("")).join(&raw.image);
    Ok(MapMetadata {
        image,
        resolution: raw.resolution,
        origin,
        negate,
        occupied_thresh: raw.occupied_thresh,
        free_thresh: raw.free_thresh,
    })
}

/// Imports a ROS map_server map (module docs) into a world that validates.
///
/// # Errors
/// Every error of [`read_map_yaml`]; [`ImportError::MissingImage`] and [`ImportError::Image`] for
/// the image; and every error of [`world_from_grid`].
pub fn import_map(yaml: &Path, options: &ImportOptions) -> Result<ImportedWorld, ImportError> {
    let meta = read_map_yaml(yaml)?;
    let file = yaml.display().to_string();
    let bytes = std::fs::read(&meta.image).map_err(|source| ImportError::MissingImage {
        file: file.clone(),
        image: meta.image.display().to_string(),
        source,
    })?;
    let image =
        read_gray(&bytes).map_err(|message| ImportError::Image { file: meta.image.display().to_string(), message })?;
    let grid = OccupancyGrid::from_gray(&image, &meta);
    let name = match &options.name {
        Some(n) => n.clone(),
        None => yaml.file_stem().map_or_else(|| "imported".to_string(), |s| s.to_string_lossy().into_owned()),
    };
    let source = format!(
        "{} ({} × {} px, {} m/px, origin [{}, {}, {}], negate {}, occupied_thresh {}, free_thresh {})",
        yaml.file_name().map_or_else(|| file.clone(), |n| n.to_string_lossy().into_owned()),
        image.width,
        image.height,
        meta.resolution,
        meta.origin[0],
        meta.origin[1],
        meta.origin[2],
        u8::from(meta.negate),
        meta.occupied_thresh,
        meta.free_thresh
    );
    world_from_grid(&grid, &name, &source, &file, options)
}

/// Builds the world from a classified grid (module docs, steps 2–8). `name` becomes the world's
/// name, `source` is quoted in the header, `file` names the map in errors.
///
/// # Errors
/// [`ImportError::NoFreeSpace`], [`ImportError::StartNotFree`], [`ImportError::NoRoom`], and
/// [`ImportError::Invalid`] if the world does not validate (a given start overlapping a wall).
pub fn world_from_grid(
    grid: &OccupancyGrid,
    name: &str,
    source: &str,
    file: &str,
    options: &ImportOptions,
) -> Result<ImportedWorld, ImportError> {
    let mut stats = ImportStats { width: grid.width, height: grid.height, ..ImportStats::default() };
    for c in &grid.cells {
        match c {
            Occupancy::Free => stats.free += 1,
            Occupancy::Occupied => stats.occupied += 1,
            Occupancy::Unknown => stats.unknown += 1,
        }
    }
    // Work on a grid padded by one blocked cell all round, y up: cell (x, y) is image pixel
    // (x − 1, height − y).
    let (w, h) = (grid.width + 2, grid.height + 2);
    let mut blocked = vec![true; w * h];
    for row in 0..grid.height {
        for col in 0..grid.width {
            if grid.cells[row * grid.width + col] == Occupancy::Free {
                blocked[(grid.height - row) * w + col + 1] = false;
            }
        }
    }
    stats.specks = drop_specks(&mut blocked, w, h, options.min_obstacle_cells);
    if options.open_cells > 0 {
        open_free_space(&mut blocked, w, h, options.open_cells);
    }

    let frame = Frame { resolution: grid.resolution, origin: grid.origin };
    let start_cell = match options.start {
        Some(s) => {
            let Some(c) = frame.cell_of(s.x, s.y, w, h) else {
                return Err(ImportError::StartNotFree { file: file.to_string(), x: s.x, y: s.y });
            };
            if blocked[c] {
                return Err(ImportError::StartNotFree { file: file.to_string(), x: s.x, y: s.y });
            }
            Some(c)
        }
        None => None,
    };
    // Keep one region; pinch points removed until none is left (each pass only blocks cells).
    let mut keep = keep_region(&mut blocked, w, h, start_cell)
        .ok_or_else(|| ImportError::NoFreeSpace { file: file.to_string() })?;
    loop {
        let changed = remove_pinches(&mut blocked, w, h);
        if changed == 0 {
            break;
        }
        let anchor = start_cell.or(Some(keep)).filter(|c| !blocked[*c]);
        keep = keep_region(&mut blocked, w, h, anchor)
            .ok_or_else(|| ImportError::NoFreeSpace { file: file.to_string() })?;
    }
    if let Some(c) = start_cell {
        if blocked[c] {
            let s = options.start.unwrap_or_default();
            return Err(ImportError::StartNotFree { file: file.to_string(), x: s.x, y: s.y });
        }
    }
    stats.region_cells = blocked.iter().filter(|b| !**b).count();

    let contours = trace_contours(&blocked, w, h);
    let tolerance = options.tolerance_cells.max(0.0);
    let (loops, refined) = simplify_apart(&contours, tolerance);
    stats.refined = refined;
    stats.contours = loops.len();
    stats.edges = loops.iter().map(Vec::len).sum();

    // Start pose.
    let robot = RobotConfig::default();
    let start = match options.start {
        Some(s) => s,
        None => {
            let d2 = squared_distance_transform(&blocked, w, h);
            let (best, d2max) = d2
                .iter()
                .enumerate()
                .filter(|(i, _)| !blocked[*i])
                .fold((0usize, -1.0f64), |acc, (i, &d)| if d > acc.1 { (i, d) } else { acc });
            let need = robot.bounding_radius() + (tolerance + 1.5) * grid.resolution;
            if d2max < 0.0 || d2max.sqrt() * grid.resolution < need {
                return Err(ImportError::NoRoom { file: file.to_string(), clearance: need });
            }
            let (x, y) = frame.to_world((best % w) as f64 + 0.5, (best / w) as f64 + 0.5);
            Pose2::new(x, y, 0.0)
        }
    };

    let mut text = String::new();
    let _ = writeln!(text, "# Imported by `smartrob import-map` from {source}.");
    let _ = writeln!(
        text,
        "# Unknown pixels and the image's outside count as occupied; occupied specks under {} px dropped; free space \
         opened by {} px; the {} kept ({} px); pinch points closed;",
        options.min_obstacle_cells,
        options.open_cells,
        if options.start.is_some() { "free region holding the given start" } else { "largest free region" },
        stats.region_cells
    );
    let _ = writeln!(
        text,
        "# contours along pixel edges simplified by Douglas–Peucker at {tolerance} px ({:.3} m), {} of them less where \
         they would touch; {} contours, {} edges.",
        tolerance * grid.resolution,
        refined,
        stats.contours,
        stats.edges
    );
    let _ = writeln!(text, "name = \"{}\"", name.replace(['"', '\\'], "_"));
    let map_name = source.split(" (").next().unwrap_or(source);
    let _ =
        writeln!(text, "description = \"Imported from the ROS occupancy map {}\"", map_name.replace(['"', '\\'], "_"));
    let _ = writeln!(
        text,
        "\n[robot]\nx = {:.4}\ny = {:.4}\nheading_deg = {:.3}",
        start.x,
        start.y,
        smartrob_slam::wrap_angle(start.phi).to_degrees()
    );
    let pts = |l: &[(i64, i64)]| {
        l.iter()
            .map(|&(x, y)| {
                let (wx, wy) = frame.to_world(x as f64, y as f64);
                format!("[{wx:.4}, {wy:.4}]")
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    for (i, l) in loops.iter().enumerate() {
        if i == 0 {
            let _ = writeln!(text, "\n# outer contour\n[[walls]]\npoints = [{}]\nclosed = true", pts(l));
        } else {
            let _ = writeln!(text, "\n[[polygons]]\npoints = [{}]", pts(l));
        }
    }
    let world = World::from_toml_str(&text, &format!("{name}.toml")).map_err(ImportError::Invalid)?;
    Ok(ImportedWorld { toml: text, world, stats })
}

/// Pixel lattice ↔ world frame.
#[derive(Debug, Clone, Copy)]
struct Frame {
    resolution: f64,
    origin: [f64; 3],
}

impl Frame {
    /// World point of padded-lattice coordinates (x, y) (the padding cell shifts by one).
    fn to_world(self, x: f64, y: f64) -> (f64, f64) {
        let (lx, ly) = ((x - 1.0) * self.resolution, (y - 1.0) * self.resolution);
        let (s, c) = self.origin[2].sin_cos();
        (self.origin[0] + c * lx - s * ly, self.origin[1] + s * lx + c * ly)
    }

    /// Padded cell holding a world point.
    fn cell_of(self, x: f64, y: f64, w: usize, h: usize) -> Option<usize> {
        let (dx, dy) = (x - self.origin[0], y - self.origin[1]);
        let (s, c) = self.origin[2].sin_cos();
        let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
        let (cx, cy) = ((lx / self.resolution).floor() + 1.0, (ly / self.resolution).floor() + 1.0);
        if !(cx.is_finite() && cy.is_finite()) || cx < 1.0 || cy < 1.0 || cx >= (w - 1) as f64 || cy >= (h - 1) as f64 {
            return None;
        }
        Some(cy as usize * w + cx as usize)
    }
}

/// Frees 8-connected blocked pieces smaller than `min_cells` that do not touch the border.
/// Returns how many pieces were dropped.
fn drop_specks(blocked: &mut [bool], w: usize, h: usize, min_cells: usize) -> usize {
    if min_cells <= 1 {
        return 0;
    }
    let (labels, sizes, border) = label_components(blocked, w, h, true);
    let small: Vec<bool> = sizes.iter().zip(&border).map(|(s, b)| !b && *s < min_cells).collect();
    for (b, l) in blocked.iter_mut().zip(&labels) {
        if *l > 0 && small[*l as usize - 1] {
            *b = false;
        }
    }
    small.iter().filter(|s| **s).count()
}

/// Opens the free space by a (2n + 1)-cell square: erosion then dilation of the free cells, each
/// separable into a row pass and a column pass over running counts.
fn open_free_space(blocked: &mut [bool], w: usize, h: usize, n: usize) {
    // Erode free: a cell stays free only if the whole square around it is free.
    let eroded = square_filter(blocked, w, h, n, true);
    // Dilate free: a cell is free if some eroded-free cell lies in the square around it (and it
    // was free before, which opening implies).
    let free_eroded: Vec<bool> = eroded.iter().map(|b| !b).collect();
    let dilated = square_filter(&free_eroded, w, h, n, false);
    for (b, d) in blocked.iter_mut().zip(dilated) {
        *b = *b || !d;
    }
}

/// For each cell: whether any cell of `set` lies in the (2n + 1)-cell square around it (cells
/// off the grid count as in `set` when `outside_in`).
fn square_filter(set: &[bool], w: usize, h: usize, n: usize, outside_in: bool) -> Vec<bool> {
    let pass = |src: &[bool], len: usize, count: usize, at: &dyn Fn(usize, usize) -> usize| {
        let mut out = vec![false; src.len()];
        let mut prefix = vec![0usize; len + 1];
        for line in 0..count {
            for k in 0..len {
                prefix[k + 1] = prefix[k] + usize::from(src[at(line, k)]);
            }
            for k in 0..len {
                let (lo, hi) = (k.saturating_sub(n), (k + n + 1).min(len));
                let off_grid = outside_in && (k < n || k + n + 1 > len);
                out[at(line, k)] = off_grid || prefix[hi] > prefix[lo];
            }
        }
        out
    };
    let rows = pass(set, w, h, &|y, x| y * w + x);
    pass(&rows, h, w, &|x, y| y * w + x)
}

/// Keeps one free region (see module docs, step 4), blocking every other free cell. Returns a
/// cell of the kept region, or `None` when nothing is free.
fn keep_region(blocked: &mut [bool], w: usize, h: usize, anchor: Option<usize>) -> Option<usize> {
    let free: Vec<bool> = blocked.iter().map(|b| !b).collect();
    let (labels, sizes, _) = label_regions(&free, w, h);
    if sizes.is_empty() {
        return None;
    }
    let label = match anchor {
        Some(c) => labels[c],
        None => (0..sizes.len()).max_by(|&a, &b| sizes[a].cmp(&sizes[b]).then(b.cmp(&a)))? as u32 + 1,
    };
    let mut any = None;
    for (i, b) in blocked.iter_mut().enumerate() {
        if labels[i] != label {
            *b = true;
        } else if any.is_none() {
            any = Some(i);
        }
    }
    any
}

/// Blocks one free cell of every 2 × 2 block whose free cells touch only at a corner. Returns
/// how many cells it blocked.
fn remove_pinches(blocked: &mut [bool], w: usize, h: usize) -> usize {
    let mut changed = 0;
    for y in 0..h - 1 {
        for x in 0..w - 1 {
            let (a, b, c, d) = (y * w + x, y * w + x + 1, (y + 1) * w + x, (y + 1) * w + x + 1);
            // a b on the lower row, c d above: free a and d with blocked b and c, or the mirror.
            if !blocked[a] && !blocked[d] && blocked[b] && blocked[c] {
                blocked[a] = true;
                changed += 1;
            } else if !blocked[b] && !blocked[c] && blocked[a] && blocked[d] {
                blocked[b] = true;
                changed += 1;
            }
        }
    }
    changed
}

/// Closed contours along the pixel edges between free and blocked cells, each a list of lattice
/// corners with the free side on the left (the outer contour counter-clockwise, holes
/// clockwise), straight runs reduced to their ends. The outer contour (largest area) comes
/// first.
fn trace_contours(blocked: &[bool], w: usize, h: usize) -> Vec<Vec<(i64, i64)>> {
    let vw = w + 1;
    let mut next = vec![u32::MAX; vw * (h + 1)];
    let vid = |x: usize, y: usize| y * vw + x;
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            if blocked[y * w + x] {
                continue;
            }
            if blocked[(y - 1) * w + x] {
                next[vid(x, y)] = vid(x + 1, y) as u32;
            }
            if blocked[y * w + x + 1] {
                next[vid(x + 1, y)] = vid(x + 1, y + 1) as u32;
            }
            if blocked[(y + 1) * w + x] {
                next[vid(x + 1, y + 1)] = vid(x, y + 1) as u32;
            }
            if blocked[y * w + x - 1] {
                next[vid(x, y + 1)] = vid(x, y) as u32;
            }
        }
    }
    let mut loops = Vec::new();
    for s in 0..next.len() {
        if next[s] == u32::MAX {
            continue;
        }
        let mut raw = Vec::new();
        let mut v = s;
        while next[v] != u32::MAX {
            raw.push(((v % vw) as i64, (v / vw) as i64));
            let n = next[v] as usize;
            next[v] = u32::MAX;
            v = n;
        }
        // Corners only.
        let n = raw.len();
        let corners: Vec<(i64, i64)> = (0..n)
            .filter(|&i| {
                let (p, c, q) = (raw[(i + n - 1) % n], raw[i], raw[(i + 1) % n]);
                (c.0 - p.0) * (q.1 - c.1) - (c.1 - p.1) * (q.0 - c.0) != 0
            })
            .map(|i| raw[i])
            .collect();
        loops.push(corners);
    }
    let area = |l: &Vec<(i64, i64)>| {
        let n = l.len();
        (0..n).map(|i| l[i].0 * l[(i + 1) % n].1 - l[(i + 1) % n].0 * l[i].1).sum::<i64>()
    };
    if let Some(outer) = (0..loops.len()).max_by_key(|&i| (area(&loops[i]), std::cmp::Reverse(i))) {
        loops.swap(0, outer);
    }
    loops
}

/// Douglas–Peucker of a closed lattice contour at `tolerance` cells: split at the first vertex
/// and the vertex farthest from it, simplify both halves. Keeps at least three vertices
/// (returns the contour unchanged if simplification would leave fewer).
fn simplify_closed(l: &[(i64, i64)], tolerance: f64) -> Vec<(i64, i64)> {
    let n = l.len();
    if n <= 4 || tolerance <= 0.0 {
        return l.to_vec();
    }
    let d2 = |a: (i64, i64), b: (i64, i64)| ((a.0 - b.0).pow(2) + (a.1 - b.1).pow(2)) as f64;
    let far = (1..n).max_by(|&i, &j| d2(l[0], l[i]).total_cmp(&d2(l[0], l[j])).then(j.cmp(&i))).unwrap_or(n / 2);
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[far] = true;
    let ring: Vec<(i64, i64)> = l.iter().copied().chain(std::iter::once(l[0])).collect();
    dp(&ring, 0, far, tolerance, &mut keep);
    dp(&ring, far, n, tolerance, &mut keep);
    let out: Vec<(i64, i64)> = (0..n).filter(|&i| keep[i]).map(|i| l[i]).collect();
    if out.len() < 3 {
        l.to_vec()
    } else {
        out
    }
}

fn dp(p: &[(i64, i64)], a: usize, b: usize, tol: f64, keep: &mut [bool]) {
    if b <= a + 1 {
        return;
    }
    let (ax, ay) = (p[a].0 as f64, p[a].1 as f64);
    let (bx, by) = (p[b].0 as f64, p[b].1 as f64);
    let (dx, dy) = (bx - ax, by - ay);
    let len = dx.hypot(dy);
    let mut worst = (a, -1.0);
    for (i, q) in p.iter().enumerate().take(b).skip(a + 1) {
        let (qx, qy) = (q.0 as f64 - ax, q.1 as f64 - ay);
        let d = if len > 0.0 { (dx * qy - dy * qx).abs() / len } else { qx.hypot(qy) };
        if d > worst.1 {
            worst = (i, d);
        }
    }
    if worst.1 > tol {
        keep[worst.0 % keep.len()] = true;
        dp(p, a, worst.0, tol, keep);
        dp(p, worst.0, b, tol, keep);
    }
}

/// Simplifies every contour, then halves the tolerance of any contour that touches itself or
/// another (first the contour, then its neighbour) until none does; the exact staircases never
/// touch. Returns the contours and how many were refined.
fn simplify_apart(contours: &[Vec<(i64, i64)>], tolerance: f64) -> (Vec<Vec<(i64, i64)>>, usize) {
    let mut tol: Vec<f64> = vec![tolerance; contours.len()];
    let mut out: Vec<Vec<(i64, i64)>> = contours.iter().map(|c| simplify_closed(c, tolerance)).collect();
    let mut refined = vec![false; contours.len()];
    for _ in 0..12 {
        let bad = touching_contours(&out);
        if bad.is_empty() {
            break;
        }
        for i in bad {
            tol[i] = if tol[i] > 0.3 { tol[i] / 2.0 } else { 0.0 };
            out[i] = simplify_closed(&contours[i], tol[i]);
            refined[i] = true;
        }
    }
    // Whatever still touches is left exact.
    for i in touching_contours(&out) {
        out[i] = contours[i].clone();
        refined[i] = true;
    }
    (out, refined.iter().filter(|r| **r).count())
}

/// Indices of contours with an edge touching a non-adjacent edge of itself or any edge of
/// another contour (a bucket grid over the lattice finds the candidates).
fn touching_contours(loops: &[Vec<(i64, i64)>]) -> Vec<usize> {
    const BUCKET: i64 = 16;
    let mut buckets: std::collections::HashMap<(i64, i64), Vec<(usize, usize)>> = std::collections::HashMap::new();
    for (li, l) in loops.iter().enumerate() {
        let n = l.len();
        for ei in 0..n {
            let (a, b) = (l[ei], l[(ei + 1) % n]);
            for bx in a.0.min(b.0).div_euclid(BUCKET)..=a.0.max(b.0).div_euclid(BUCKET) {
                for by in a.1.min(b.1).div_euclid(BUCKET)..=a.1.max(b.1).div_euclid(BUCKET) {
                    buckets.entry((bx, by)).or_default().push((li, ei));
                }
            }
        }
    }
    let mut bad = vec![false; loops.len()];
    let mut keys: Vec<&(i64, i64)> = buckets.keys().collect();
    keys.sort_unstable();
    for key in keys {
        let list = &buckets[key];
        for (k, &(la, ea)) in list.iter().enumerate() {
            for &(lb, eb) in &list[k + 1..] {
                if la == lb {
                    let n = loops[la].len();
                    if ea == eb || (ea + 1) % n == eb || (eb + 1) % n == ea {
                        continue;
                    }
                }
                if bad[la] && bad[lb] {
                    continue;
                }
                let (a1, a2) = edge(&loops[la], ea);
                let (b1, b2) = edge(&loops[lb], eb);
                if segments_touch(a1, a2, b1, b2) {
                    bad[la] = true;
                    bad[lb] = true;
                }
            }
        }
    }
    (0..loops.len()).filter(|&i| bad[i]).collect()
}

fn edge(l: &[(i64, i64)], i: usize) -> ((i64, i64), (i64, i64)) {
    (l[i], l[(i + 1) % l.len()])
}

/// Exact integer test: do the closed segments share a point?
fn segments_touch(p1: (i64, i64), p2: (i64, i64), q1: (i64, i64), q2: (i64, i64)) -> bool {
    let orient = |a: (i64, i64), b: (i64, i64), c: (i64, i64)| {
        let v = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        v.signum()
    };
    let on = |a: (i64, i64), b: (i64, i64), c: (i64, i64)| {
        c.0 >= a.0.min(b.0) && c.0 <= a.0.max(b.0) && c.1 >= a.1.min(b.1) && c.1 <= a.1.max(b.1)
    };
    let (d1, d2, d3, d4) = (orient(q1, q2, p1), orient(q1, q2, p2), orient(p1, p2, q1), orient(p1, p2, q2));
    if d1 * d2 < 0 && d3 * d4 < 0 {
        return true;
    }
    (d1 == 0 && on(q1, q2, p1))
        || (d2 == 0 && on(q1, q2, p2))
        || (d3 == 0 && on(p1, p2, q1))
        || (d4 == 0 && on(p1, p2, q2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_staircase_simplifies_to_its_diagonal_and_a_square_stays() {
        // A right triangle with a staircase hypotenuse: corners (0,0) (10,0) then steps back.
        let mut l = vec![(0, 0), (10, 0)];
        for k in (0..10).rev() {
            l.push((k + 1, 10 - k));
            l.push((k, 10 - k));
        }
        l.dedup();
        l.pop(); // back at (0, 10) → (0, 0) closes it
        let s = simplify_closed(&l, 1.0);
        assert!(s.len() <= 4, "{s:?}");
        let sq = vec![(0, 0), (1, 0), (1, 1), (0, 1)];
        assert_eq!(simplify_closed(&sq, 1.0), sq);
    }

    #[test]
    fn touching_is_exact() {
        assert!(segments_touch((0, 0), (4, 0), (2, 0), (2, 3)));
        assert!(segments_touch((0, 0), (4, 4), (0, 4), (4, 0)));
        assert!(!segments_touch((0, 0), (4, 0), (0, 1), (4, 1)));
        assert!(segments_touch((0, 0), (4, 0), (4, 0), (6, 0)));
    }
}
