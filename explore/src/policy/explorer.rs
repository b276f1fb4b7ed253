//! The chain-closing explorer of the paper: follow walls on one side until the chain of features
//! around the current contour closes, then go to the nearest reachable open end of any chain
//! (islands included) and follow that contour, until no open end is left. Entry points:
//! [`Explorer`], [`ExplorerConfig`], [`EndReason`].
//!
//! The explorer sees only what a real robot has: the scan points of this step (robot frame), the
//! bumper, and a [`MapSnapshot`] of the SLAM estimate and map. It commands a twist (v, ω) that the
//! run loop turns into wheel speeds. It never reads the simulator's ground truth.
//!
//! The start: the robot stands still until the first lines fix the map's heading (at most
//! [`ExplorerConfig::still_time`]): the start pose is the map's frame, and a heading error of the
//! first lines stays in the map for the whole run.
//!
//! Thin walls: the explorer records which side of each map line its scans saw
//! ([`SideCoverage`]), so that the tip of a zero-thickness wall closes once both of its sides are
//! mapped (see `smartrob_slam::chain`). Narrow places: paths keep [`ExplorerConfig::clearance`]
//! where space allows and shrink to the body's half width plus
//! [`ExplorerConfig::min_clearance_margin`] only where they must (doors); wall following keeps to
//! the middle and slows down where the free width across the robot is small. Something new in the
//! way (a person walking by): the robot stops and waits up to [`ExplorerConfig::block_wait`]
//! seconds, then goes around it (follows it as a wall). An open end that one pass round its
//! contour left open is followed once more with the wall on the other side before it is set
//! aside. The end: when every chain is closed while
//! the map holds a young line (seen fewer than [`ExplorerConfig::settle_observations`] times), the
//! robot first stands still until none is left, at most [`ExplorerConfig::settle_time`]: a person
//! seen by the last scans walks on and is seen through (the drop rule removes the line), a real
//! wall seen again joins a chain, and exploration goes on if that chain is open.

use crate::policy::grid::OccupancyGrid;
use crate::policy::snapshot::MapSnapshot;
use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};
use smartrob_sim::RobotConfig;
use smartrob_slam::chain::{Chain, OpenEnd, SideCoverage};
use smartrob_slam::{wrap_angle, Pose2};
use std::f64::consts::FRAC_PI_2;

/// Which side the followed wall is kept on (`"Left"` or `"Right"` in an explorer settings file).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Side {
    /// Wall on the robot's left (the robot goes clockwise around obstacles, counter-clockwise
    /// around a room).
    Left,
    /// Wall on the robot's right.
    Right,
}

impl Side {
    fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }

    fn opposite(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// How a run ended (the `ended` field of `summary.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// Every chain in the map is closed and no open end is left.
    AllChainsClosed,
    /// Open ends remain, but every one was set aside as unreachable.
    NoReachableOpenEnds,
    /// The time limit was reached.
    Timeout,
    /// The robot stopped making progress.
    Stuck,
}

impl std::fmt::Display for EndReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            EndReason::AllChainsClosed => "all_chains_closed",
            EndReason::NoReachableOpenEnds => "no_reachable_open_ends",
            EndReason::Timeout => "timeout",
            EndReason::Stuck => "stuck",
        })
    }
}

/// Explorer parameters. Distances in metres, times in seconds, angles in radians, speeds in m/s
/// and rad/s. The robot's body size comes from the robot configuration ([`Explorer::new`]).
/// [`ExplorerConfig::from_toml`] reads one from a settings file (`--explorer-config`): each key a
/// field's name, every key left out at its default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExplorerConfig {
    /// Side the wall is kept on.
    pub side: Side,
    /// Distance from the robot centre to the followed wall, m (default 0.70: the 0.30 m
    /// half-width + 0.40 m).
    pub follow_distance: f64,
    /// Cruise speed, m/s (default 0.40).
    pub speed: f64,
    /// Largest turn rate commanded, rad/s (default 1.2).
    pub max_turn_rate: f64,
    /// Distance ahead (from the front of the body) below which the robot stops and turns, m
    /// (default 0.30).
    pub stop_distance: f64,
    /// Points this far beside the body's width still count as ahead, m (default 0.08).
    pub front_margin: f64,
    /// The same on a planned path, which keeps the robot off the sides already, m (default 0.02:
    /// a door's jambs beside the body must not stop it).
    pub travel_front_margin: f64,
    /// Preferred clearance from obstacles for planned paths, m (default 0.45: the body's
    /// circumradius ≈ 0.35 m + margin); kept wherever space allows.
    pub clearance: f64,
    /// Least clearance of a planned path beyond the body's half width, m (default 0.04: a 0.90 m
    /// door leaves 0.15 m each side of the 0.60 m body, minus grid cell and noise).
    pub min_clearance_margin: f64,
    /// Paths closer than this to an obstacle pay extra, m (default 0.75).
    pub soft_clearance: f64,
    /// Distance the robot must travel along a contour before meeting its own trail again can
    /// close it, m (default 2.5).
    pub leave_distance: f64,
    /// Wall following ends once the map has been finished (every chain closed, no open end
    /// left) for this much following, m (default 10), instead of going on round the contour
    /// until the robot meets its trail: the outer contour of a floor runs through every room,
    /// and on generated worlds a run whose map was finished on the way to an open end, which
    /// then closed, followed on for hundreds of metres and ended `timeout` (mixed 149, 170, 245
    /// at b2dca43). The 10 m let the map settle: ending at once left a ghost that later scans
    /// remove in 2 of the tuning runs (mixed 1–40 × run seeds 1–3: 116 → 114 of 120 meeting
    /// every floor; 10 m and 25 m: 117).
    pub finish_distance: f64,
    /// At the start of a run the robot stands still until its map's lines fix the map's heading
    /// to [`ExplorerConfig::still_heading_sigma`], for at most this long, s, counted in the run's
    /// time from 0 (default 2; 0: it drives off at once; a bump ends it). The start pose is the
    /// map's frame, and the heading the first lines give is the map's heading for the whole run;
    /// the scans of a standing robot, whose pose is exact, refine those lines at no odometry
    /// cost. In the bundled rooms the first scan fixes the heading to 0.02–0.04° and the robot
    /// drives off at once; in big_hall, whose islands stand 6–8 m from the start, to 0.29°, and
    /// driving off at once left the whole map rotated by 0.17–0.37° (its lines' mean α error) in
    /// 4 of seeds 1–20: walls up to 7–11 cm off, ATE above 0.05 m. (The full EKF knew: its own σ
    /// of the robot's heading, which carries the map's, was 0.14° there.) With the still start
    /// and [`ExplorerConfig::nearest_band`], ATE ≤ 0.05 m at every one of seeds 1–40.
    pub still_time: f64,
    /// The σ of the map's heading ([`MapSnapshot::heading_sigma`]) below which the robot drives
    /// off before the still time is up, rad (default 0.05°).
    pub still_heading_sigma: f64,
    /// Distance to the earlier trail that counts as having come round, m (default 0.35).
    pub return_distance: f64,
    /// Spacing of the remembered trail, m (default 0.2).
    pub trail_spacing: f64,
    /// Contour length after which following is given up as stuck, m (default 400).
    pub max_follow_length: f64,
    /// Time without [`ExplorerConfig::progress_distance`] of progress after which the robot is
    /// stuck, s (default 40).
    pub stuck_time: f64,
    /// Times the robot gets out of being stuck before the run ends `stuck` (default 3): it
    /// backs away, sets aside the open end it was after and those within
    /// [`ExplorerConfig::stuck_set_aside_radius`], and goes to the nearest other one. A wall
    /// follower wedged in a pocket of clutter (turning back and forth on the spot) otherwise
    /// ended the whole run there, with most of the building unseen.
    pub stuck_recoveries: usize,
    /// Open ends this close to where the robot got stuck are set aside with it, m (default 1.0).
    pub stuck_set_aside_radius: f64,
    /// Movement that counts as progress, m (default 0.25).
    pub progress_distance: f64,
    /// After a bump: back away (reverse, or forward when the contact is behind) for this long,
    /// s (default 1.0) ...
    pub backoff_time: f64,
    /// ... at this speed, m/s (default 0.15) ...
    pub backoff_speed: f64,
    /// ... then turn away for this long, s (default 0.8) ...
    pub backoff_turn_time: f64,
    /// ... at this rate, rad/s (default 0.8).
    pub backoff_turn_rate: f64,
    /// Finding a wall: the speed falls from cruise to [`ExplorerConfig::approach_min_speed`]
    /// (fraction) over this distance ahead, m (default 1.0).
    pub approach_distance: f64,
    /// Least fraction of the cruise speed when approaching a wall (default 0.2).
    pub approach_min_speed: f64,
    /// Wall following: gain of the heading error (nearest point abeam), 1/s (default 1.6).
    pub heading_gain: f64,
    /// Wall following: gain of the distance error, rad/(s·m) (default 1.8).
    pub distance_gain: f64,
    /// Wall following: the distance error is clamped to ± this, m (default 0.35), so that far
    /// from the wall the robot approaches it at a bounded angle.
    pub distance_error_limit: f64,
    /// Wall following: the speed falls over this distance ahead of the stop distance, m
    /// (default 0.8) ...
    pub slow_distance: f64,
    /// ... to at least this fraction of the cruise speed (default 0.15).
    pub min_speed_fraction: f64,
    /// Wall following with an obstacle ahead: turn at this fraction of the largest rate
    /// (default 0.6).
    pub turn_in_place_fraction: f64,
    /// Wall following: after turning away from an obstacle ahead, keep turning until it is this
    /// much beyond the stop distance, m (default 0.2).
    pub turn_hysteresis: f64,
    /// Wall following with no wall near on the followed side: speed fraction (default 0.8) ...
    pub drift_speed_fraction: f64,
    /// ... and turn rate towards that side, rad/s (default 0.35).
    pub drift_turn_rate: f64,
    /// Points farther than this are not followed, m (default 2.5).
    pub side_range: f64,
    /// Points this far round to the other side ahead still count as on the followed side, rad
    /// (default 30°) ...
    pub side_ahead_angle: f64,
    /// ... and behind, points within this of straight back are ignored, rad (default 0.2).
    pub side_behind_angle: f64,
    /// Wall following steers by the mean direction of the side points within this of the
    /// nearest distance `d` and within `2·√((d + band)² − d²)` of the nearest point (the stretch
    /// of a flat wall inside the band), m (default 0.02, 2σ of the LMS200's range noise; 0: by
    /// the nearest point's own bearing). The distance kept is the nearest point's. On a flat wall 0.7 m away the beams 10° off
    /// abeam read only 1.5% (11 mm) farther, so the nearest single reading jumped by ±10° from
    /// scan to scan with the range noise, the turn command with it (±0.3 rad/s), and the wheels'
    /// slip, which grows with their acceleration, made the odometry over-read the travel by 1%
    /// along big_hall's walls (10 cm in 10 m, seen by the filter as 1.3 cm of random error).
    pub nearest_band: f64,
    /// Narrow places: the free width across the robot (nearest points abeam on both sides) is
    /// measured within ± this of abeam, rad (default 40°).
    pub abeam_angle: f64,
    /// Narrow places: the least distance kept to either side beyond the half width, m
    /// (default 0.1); the follow distance shrinks to the middle of a narrow place but not below.
    pub min_side_margin: f64,
    /// Narrow places: the speed falls to [`ExplorerConfig::narrow_min_speed`] (fraction) as the
    /// free width beyond the body's width falls below this, m (default 0.8).
    pub narrow_width: f64,
    /// Least fraction of the cruise speed in a narrow place (default 0.35).
    pub narrow_min_speed: f64,
    /// Travel: a waypoint this close is passed, m (default 0.35).
    pub waypoint_reach: f64,
    /// Travel: the last waypoint this close is reached, m (default 0.3).
    pub goal_reach: f64,
    /// Travel: gain of the heading error, 1/s (default 1.8).
    pub travel_heading_gain: f64,
    /// Travel: with a heading error beyond this the robot turns on the spot, rad (default 0.8).
    pub travel_turn_in_place: f64,
    /// Travel: something this much beyond the stop distance ahead blocks the way, m
    /// (default 0.1).
    pub travel_block_margin: f64,
    /// Travel: blocked ahead while facing more than this away from the path, the robot first
    /// turns onto it, rad (default 0.2) ...
    pub travel_align_angle: f64,
    /// ... unless the obstacle is nearer than this fraction of the stop distance (default 0.5).
    pub travel_turn_clearance: f64,
    /// Travel: a path not done in this long is given up, s (default 120).
    pub travel_timeout: f64,
    /// Travel: blocked by a known obstacle with the path's end still farther than
    /// `replan_min_distance`, the robot plans again with a wider least clearance, up to this
    /// many times per travel (default 2; 0: it follows the obstacle at once) ...
    pub travel_replans: usize,
    /// ... (m, default 1.5) ...
    pub replan_min_distance: f64,
    /// ... each time wider by this, m (default 0.1: a door little wider than the body that
    /// stopped it, 0.9 m for the SmartROB-2, is closed to the new path; a wider way in is taken).
    pub replan_clearance_step: f64,
    /// Something new in the way: wait this long for it to clear before going around, s
    /// (default 4).
    pub block_wait: f64,
    /// Something new that stayed in a travel's way through the wait and fits in a square this
    /// size (metres; default 0.25: table legs, not a person) is held occupied in the planning
    /// grid and the travel planned again around it.
    pub pin_max_size: f64,
    /// A travel blocked by a known obstacle, with no replan left and its path's end farther than
    /// `replan_min_distance`, follows the obstacle from there; blocked again within this distance
    /// of where an earlier travel was, m (default 0.5) ...
    pub blocked_repeat_radius: f64,
    /// ... the way the planner took there is one the robot does not get through (a ragged
    /// doorway of an imported map, say): the path's
    /// next this many metres from the stop distance beyond the body's front on are closed in the
    /// planning grid ([`OccupancyGrid::close`], opened again once no open end is left reachable)
    /// and the robot goes to the next open end instead of following the same contour round
    /// again (default 0.5).
    pub blocked_pin_length: f64,
    /// Every chain closed while a young line is in the map: stand still at most this long before
    /// ending (or going on), s (default 3; 0 ends at once) ...
    pub settle_time: f64,
    /// ... young: seen fewer times than this (default 5: the simulated runs' drop rule removes
    /// lines seen up to 4 times at the first scan that sees through them).
    pub settle_observations: u32,
    /// Something new within this distance ahead of the body (and the caution half width to
    /// either side) slows the robot to the caution speed, m (default 1.2) ...
    pub caution_range: f64,
    /// ... half width, m (default 0.9) ...
    pub caution_half_width: f64,
    /// ... speed, m/s (default 0.15).
    pub caution_speed: f64,
    /// The controller also keeps clear of the map's segments within this distance of the robot
    /// centre, m (default 1.0; 0 turns it off). A zero-thickness wall seen end-on returns no
    /// beam, so a robot turning round a thin wall's tip, or passing a door beside it, does not
    /// see the tip it is about to touch: every run of 200 generated floors that ended `stuck`
    /// ended with a thin wall's tip against the body's front. The map has the wall from when
    /// it was seen from the side.
    pub map_obstacle_range: f64,
    /// ... sampled this densely along each segment, m (default 0.05).
    pub map_obstacle_spacing: f64,
    /// The goal near an open end lies this far beyond it, m (default 0.6) ...
    pub goal_beyond_end: f64,
    /// ... and any free cell within this of it will do, m (default 0.9).
    pub goal_radius: f64,
    /// Where a mapped segment crosses the way sooner, that goal lies halfway to it instead,
    /// unless it crosses within this distance of the end (the end's own corner), m (default 0.1).
    pub own_corner_distance: f64,
    /// A thin-wall tip seen from one side only is looked at from a goal this far from the tip
    /// on the unseen side, m (default 0.8; where no path leads there, the goal beyond the end) ...
    pub tip_goal_distance: f64,
    /// ... reached within this, m (default 0.3).
    pub tip_goal_radius: f64,
    /// The end of a face seen from one side only whose wall goes on (a thick wall: its other
    /// face runs on beyond the end): the goal beyond the end lies this far out on the seen side,
    /// m (default 0.7, the follow distance) ...
    pub face_goal_offset: f64,
    /// ... reached within this, m (default 0.45; where no path leads there, the goal beyond the
    /// end). Without it, the goal beyond the end, on the wall's line, was often reached on the
    /// far side of a thin wall: 0.15 m walls in generated floors left a face's end open.
    pub face_goal_radius: f64,
    /// Open ends this close to a set-aside one are set aside too, m (default 0.5).
    pub set_aside_radius: f64,
    /// After a contour closes, its open ends this close to where it was joined are set aside
    /// once they had their second pass with the wall on the other side, m (default 1.0).
    pub joined_radius: f64,
    /// A new keyframe enters the planning grid after this much movement, m (default 0.3) ...
    pub keyframe_distance: f64,
    /// ... or this much turn, rad (default 0.3).
    pub keyframe_angle: f64,
    /// Cell size of the planning grid, m (default 0.05).
    pub grid_resolution: f64,
    /// Before the run ends, something the scans hit again and again where the map has no line
    /// (an island seen only from afar: a 0.35 m pillar 3.5 m away gives three readings a face,
    /// too few for a segment, so it is in no chain and has no open end) is looked at from
    /// nearby: at least this many planning-grid cells hit by two scans more than cleared
    /// ([`OccupancyGrid::hit_cells`]), within [`ExplorerConfig::unexplained_radius`] of each
    /// other and farther than [`ExplorerConfig::unexplained_distance`] from every map segment
    /// (default 4; 0 turns it off) ...
    pub unexplained_min_cells: usize,
    /// ... m (default 0.5) ...
    pub unexplained_radius: f64,
    /// ... m (default 0.3). Each such place is looked at once, from a goal
    /// [`ExplorerConfig::look_distance`] from its nearest cell towards the robot, reached
    /// within [`ExplorerConfig::face_goal_radius`]; from there the run goes on as the map then
    /// says (new lines and their open ends, or the next place, or the end). Where lines lie at
    /// the place once the robot got there (a box's near faces: faces all shorter than
    /// [`ChainConfig::min_contour_segment`](smartrob_slam::chain::ChainConfig::min_contour_segment)
    /// are no contour, so no open end leads round it), it is looked at from the other two thirds
    /// of the way round as well, at the same distance. Places within twice the radius of one
    /// looked at count as looked at. On generated halls (`hall`, seeds 1–100, run seed 1) the
    /// runs meeting every floor went from 84 to 89 with the one look and to 93 with the three.
    pub unexplained_distance: f64,
    /// m (default 1.0).
    pub look_distance: f64,
}

/// A bad explorer settings file ([`ExplorerConfig::from_toml`]).
#[derive(Debug, thiserror::Error)]
pub enum ExplorerConfigError {
    /// Not TOML, an unknown key, or a value of the wrong type (the message names the key).
    #[error("{0}")]
    Parse(String),
    /// A number out of its range.
    #[error("`{key}` = {value}: {reason}")]
    Value {
        /// The field's name.
        key: String,
        /// The value given.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
}

impl ExplorerConfig {
    /// The settings of a TOML text: each key the name of a field (`speed = 0.5`), `side` as
    /// `"Left"` or `"Right"`; keys left out keep their defaults. Every number must be finite and
    /// non-negative, and `speed` positive.
    ///
    /// # Errors
    /// Not TOML, an unknown key, a value of the wrong type, or a number out of its range.
    pub fn from_toml(text: &str) -> Result<ExplorerConfig, ExplorerConfigError> {
        let config: ExplorerConfig = toml::from_str(text).map_err(|e| ExplorerConfigError::Parse(e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every number: finite and non-negative, `speed` positive.
    ///
    /// # Errors
    /// The first field out of its range.
    pub fn validate(&self) -> Result<(), ExplorerConfigError> {
        let value = serde_json::to_value(self).map_err(|e| ExplorerConfigError::Parse(e.to_string()))?;
        let fields = value.as_object().into_iter().flatten();
        for (key, v) in fields {
            let Some(x) = v.as_f64() else {
                if v.is_null() {
                    // serde_json writes a non-finite f64 as null.
                    return Err(ExplorerConfigError::Value {
                        key: key.clone(),
                        value: f64::NAN,
                        reason: "must be finite",
                    });
                }
                continue;
            };
            if x < 0.0 {
                return Err(ExplorerConfigError::Value { key: key.clone(), value: x, reason: "must not be negative" });
            }
        }
        if self.speed <= 0.0 {
            return Err(ExplorerConfigError::Value {
                key: "speed".into(),
                value: self.speed,
                reason: "must be positive",
            });
        }
        Ok(())
    }
}

impl Default for ExplorerConfig {
    fn default() -> Self {
        ExplorerConfig {
            side: Side::Left,
            follow_distance: 0.70,
            speed: 0.40,
            max_turn_rate: 1.2,
            stop_distance: 0.30,
            front_margin: 0.08,
            travel_front_margin: 0.02,
            clearance: 0.45,
            min_clearance_margin: 0.04,
            soft_clearance: 0.75,
            leave_distance: 2.5,
            finish_distance: 10.0,
            still_time: 2.0,
            still_heading_sigma: 0.05f64.to_radians(),
            return_distance: 0.35,
            trail_spacing: 0.2,
            max_follow_length: 400.0,
            stuck_time: 40.0,
            stuck_recoveries: 3,
            stuck_set_aside_radius: 1.0,
            progress_distance: 0.25,
            backoff_time: 1.0,
            backoff_speed: 0.15,
            backoff_turn_time: 0.8,
            backoff_turn_rate: 0.8,
            approach_distance: 1.0,
            approach_min_speed: 0.2,
            heading_gain: 1.6,
            distance_gain: 1.8,
            distance_error_limit: 0.35,
            slow_distance: 0.8,
            min_speed_fraction: 0.15,
            turn_in_place_fraction: 0.6,
            turn_hysteresis: 0.2,
            drift_speed_fraction: 0.8,
            drift_turn_rate: 0.35,
            side_range: 2.5,
            side_ahead_angle: 30f64.to_radians(),
            side_behind_angle: 0.2,
            nearest_band: 0.02,
            abeam_angle: 40f64.to_radians(),
            min_side_margin: 0.1,
            narrow_width: 0.8,
            narrow_min_speed: 0.35,
            waypoint_reach: 0.35,
            goal_reach: 0.3,
            travel_heading_gain: 1.8,
            travel_turn_in_place: 0.8,
            travel_block_margin: 0.1,
            travel_align_angle: 0.2,
            travel_turn_clearance: 0.5,
            travel_timeout: 120.0,
            travel_replans: 2,
            replan_min_distance: 1.5,
            replan_clearance_step: 0.1,
            block_wait: 4.0,
            pin_max_size: 0.25,
            blocked_repeat_radius: 0.5,
            blocked_pin_length: 0.5,
            settle_time: 3.0,
            settle_observations: 5,
            caution_range: 1.2,
            caution_half_width: 0.9,
            caution_speed: 0.15,
            map_obstacle_range: 1.0,
            map_obstacle_spacing: 0.05,
            goal_beyond_end: 0.6,
            own_corner_distance: 0.1,
            goal_radius: 0.9,
            tip_goal_distance: 0.8,
            tip_goal_radius: 0.3,
            face_goal_offset: 0.70,
            face_goal_radius: 0.45,
            set_aside_radius: 0.5,
            joined_radius: 1.0,
            keyframe_distance: 0.3,
            keyframe_angle: 0.3,
            grid_resolution: 0.05,
            unexplained_min_cells: 4,
            unexplained_radius: 0.5,
            unexplained_distance: 0.3,
            look_distance: 1.0,
        }
    }
}

/// The robot's body as the explorer needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Body {
    /// Half the length along robot x, m.
    half_length: f64,
    /// Half the width along robot y, m.
    half_width: f64,
}

/// How a run ends where the robot is stuck: [`EndReason::AllChainsClosed`] when the map is
/// finished all the same (every chain closed, no open end left: a robot wedged while following
/// on after its map was finished, `ExplorerConfig::finish_distance`, generated mixed 506, 526
/// and 624), [`EndReason::Stuck`] otherwise.
fn stuck_or_finished(map: &MapSnapshot, sides: &SideCoverage) -> EndReason {
    let chains = map.chains_with(sides);
    if !chains.is_empty() && finished(chains) {
        EndReason::AllChainsClosed
    } else {
        EndReason::Stuck
    }
}

/// Whether a map with `chains` is finished: every chain closed and no open end left (an empty
/// map too).
fn finished(chains: &[Chain]) -> bool {
    chains.iter().all(|ch| ch.closed) && open_ends(chains).next().is_none()
}

/// A velocity command: forward speed (m/s) and turn rate (rad/s, counter-clockwise).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Forward speed, m/s.
    pub v: f64,
    /// Turn rate, rad/s.
    pub omega: f64,
}

/// What the explorer is doing.
#[derive(Debug, Clone, PartialEq)]
enum Mode {
    /// Drive straight until a wall is close, then start following it.
    FindWall,
    /// Follow the contour joined at `joined` (map frame); `trail` holds the path so far (a point
    /// every 0.2 m with the distance travelled when it was passed).
    /// `target` is the open end that the robot travelled to before joining, if any.
    Follow { joined: Point2<f64>, travelled: f64, trail: Vec<(Point2<f64>, f64)>, target: Option<Point2<f64>> },
    /// Drive along a planned path to an open end; `replans` counts the paths planned again after
    /// a known obstacle blocked this travel (each with a wider least clearance).
    Travel {
        path: Vec<Point2<f64>>,
        next: usize,
        target: Point2<f64>,
        started: f64,
        replans: usize,
        /// A look at a place the map does not explain ([`Explorer::look_at_unexplained`]),
        /// `target` the place, not an open end.
        look: bool,
    },
    /// Back off after a bump, then resume.
    /// `direction` is -1 to reverse, +1 to drive forward (contact behind).
    Backoff { until: f64, turn_until: f64, direction: f64, resume: Box<Mode> },
    /// Something new blocks the way: stand still until it clears (then resume) or until `until`
    /// (then go around it).
    Wait { until: f64, resume: Box<Mode> },
    /// Every chain was closed with a young line in the map: stand still until none is left or
    /// until `until`, then until a step that creates no line (at most one second more);
    /// `newest` is the largest line id seen while settling.
    Settle { until: f64, newest: u32 },
    /// The run is over.
    Done(EndReason),
}

/// An open end set aside, with the reason.
#[derive(Debug, Clone, Serialize)]
pub struct Blacklisted {
    /// Where it was (map frame).
    pub point: [f64; 2],
    /// Why it was set aside.
    pub reason: String,
}

/// Counters for `summary.json`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ExplorerStats {
    /// Contours followed to closure.
    pub contours_closed: usize,
    /// Paths planned to open ends.
    pub paths_planned: usize,
    /// Bumps recovered from.
    pub bumps: usize,
    /// Times the robot got out of being stuck ([`ExplorerConfig::stuck_recoveries`]).
    pub stuck_recoveries: usize,
    /// Travels planned again with a wider clearance after a known obstacle blocked them
    /// ([`ExplorerConfig::travel_replans`]).
    pub travel_replans: usize,
    /// Ways closed in the planning grid where travels were blocked twice
    /// ([`ExplorerConfig::blocked_repeat_radius`]).
    pub ways_closed: usize,
    /// Open ends set aside as unreachable.
    pub blacklisted: Vec<Blacklisted>,
}

/// The chain-closing wall follower.
#[derive(Debug, Clone)]
pub struct Explorer {
    config: ExplorerConfig,
    body: Body,
    mode: Mode,
    /// Which sides of which map lines the scans have seen (thin-wall tips).
    sides: SideCoverage,
    /// Scratch buffer: this step's scan points in the map frame.
    points_in_map: Vec<Point2<f64>>,
    /// Scratch buffer: this step's scan points and the nearby map segments' samples, robot frame.
    points_for_control: Vec<Point2<f64>>,
    /// Wall following is turning away from an obstacle ahead (until the front is clear by the
    /// stop distance and the turn hysteresis).
    turning_away: bool,
    /// When the current turn away began; after a whole turn on the spot without the front
    /// clearing, the front is judged within the body's width and the travel margin only
    /// (`narrow_front`), until it is clear with the front margin again.
    turning_since: Option<f64>,
    narrow_front: bool,
    /// Standing still at the start ([`ExplorerConfig::still_time`]).
    standing: bool,
    /// No new wait before this time (after a wait that did not clear, the robot goes around).
    no_wait_until: f64,
    /// The new points ahead (map frame) of the last step that found the way blocked by
    /// something new: pinned in the grid when a travel's wait does not clear.
    blocking: Vec<Point2<f64>>,
    /// Occupancy grid of the keyframes seen so far, at their estimated poses.
    grid: OccupancyGrid,
    /// Where travels were blocked by a known obstacle and the robot followed it instead
    /// ([`ExplorerConfig::blocked_repeat_radius`]).
    blocked_travels: Vec<Point2<f64>>,
    /// The ways closed were opened again, for good: no open end was left reachable without them.
    ways_reopened: bool,
    /// Pose of the last scan inserted into the grid.
    last_keyframe: Option<Pose2>,
    last_pose: Option<Pose2>,
    progress_anchor: (Point2<f64>, f64),
    stats: ExplorerStats,
    /// The open ends set aside, with the reason ([`Explorer::set_aside`]).
    blacklist: Vec<(Point2<f64>, &'static str)>,
    /// The side the wall is kept on now: [`ExplorerConfig::side`], or the other one while an
    /// open end that one pass round its contour left open is followed again.
    side: Side,
    /// Open ends already followed again with the other side.
    retried: Vec<Point2<f64>>,
    /// Every travel's open end and where its path ended: what
    /// [`Explorer::reconsider_set_aside`] compares the goals the map gives now with.
    travelled_goals: Vec<(Point2<f64>, Point2<f64>)>,
    /// Open ends taken back from the set-aside list once.
    reconsidered: Vec<Point2<f64>>,
    /// Places the map did not explain that were looked at ([`Explorer::look_at_unexplained`]).
    looked: Vec<Point2<f64>>,
    /// Goals still to look from at a place that lines appeared at after its first look, each
    /// with its place ([`Explorer::look_at_unexplained`]).
    pending_views: Vec<(Point2<f64>, Point2<f64>)>,
    /// Places whose first look ended.
    viewed: Vec<Point2<f64>>,
    /// Inside [`Explorer::recover_from_stuck`]: no look is started.
    recovering: bool,
    /// Distance followed since the map was first seen finished (every chain closed, no open end
    /// left) at a trail point; `None` while it was unfinished at the last one
    /// ([`ExplorerConfig::finish_distance`]).
    followed_finished: Option<f64>,
}

impl Explorer {
    /// A new explorer at the start of a run, for a robot with the body of `robot`.
    #[must_use]
    pub fn new(config: ExplorerConfig, robot: &RobotConfig) -> Self {
        let [half_length, half_width] = robot.half_extents();
        Explorer {
            config,
            body: Body { half_length, half_width },
            mode: Mode::FindWall,
            sides: SideCoverage::default(),
            points_in_map: Vec::new(),
            points_for_control: Vec::new(),
            no_wait_until: f64::NEG_INFINITY,
            blocking: Vec::new(),
            turning_away: false,
            turning_since: None,
            standing: config.still_time > 0.0,
            narrow_front: false,
            grid: OccupancyGrid::empty(config.grid_resolution),
            blocked_travels: Vec::new(),
            ways_reopened: false,
            last_keyframe: None,
            last_pose: None,
            progress_anchor: (Point2::origin(), 0.0),
            stats: ExplorerStats::default(),
            blacklist: Vec::new(),
            side: config.side,
            retried: Vec::new(),
            travelled_goals: Vec::new(),
            reconsidered: Vec::new(),
            looked: Vec::new(),
            pending_views: Vec::new(),
            viewed: Vec::new(),
            recovering: false,
            followed_finished: None,
        }
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &ExplorerConfig {
        &self.config
    }

    /// Counters so far.
    #[must_use]
    pub fn stats(&self) -> &ExplorerStats {
        &self.stats
    }

    /// How the run ended, once it has.
    #[must_use]
    pub fn ended(&self) -> Option<EndReason> {
        match self.mode {
            Mode::Done(reason) => Some(reason),
            _ => None,
        }
    }

    /// A short name of the current mode, for progress displays.
    #[must_use]
    pub fn mode_name(&self) -> &'static str {
        match self.mode {
            Mode::FindWall if self.standing => "standing still",
            Mode::FindWall => "finding a wall",
            Mode::Follow { .. } => "following",
            Mode::Travel { .. } => "travelling to an open end",
            Mode::Backoff { .. } => "backing off",
            Mode::Wait { .. } => "waiting for the way to clear",
            Mode::Settle { .. } => "settling",
            Mode::Done(_) => "done",
        }
    }

    /// Where the explorer is heading, map frame: the end of the path planned to an open end
    /// while it travels there (also while it backs off or waits on the way); `None` while it
    /// finds or follows a wall and once it is done.
    #[must_use]
    pub fn goal(&self) -> Option<Point2<f64>> {
        fn of(mode: &Mode) -> Option<Point2<f64>> {
            match mode {
                Mode::Travel { path, .. } => path.last().copied(),
                Mode::Backoff { resume, .. } | Mode::Wait { resume, .. } => of(resume),
                Mode::FindWall | Mode::Follow { .. } | Mode::Settle { .. } | Mode::Done(_) => None,
            }
        }
        of(&self.mode)
    }

    /// One control step: the time, the bumper, the scan points of this step (robot frame), and
    /// the SLAM estimate and map of this update. Returns the command for the next period.
    pub fn step(&mut self, time: f64, bumper: bool, points_in_robot: &[Point2<f64>], map: &MapSnapshot) -> Twist {
        if let Mode::Done(_) = self.mode {
            return Twist::default();
        }
        let c = self.config;
        let pose = map.pose;
        let here = Point2::new(pose.x, pose.y);
        self.see_sides(pose, points_in_robot, map);
        let moved = self.last_pose.map_or(0.0, |p| (Point2::new(p.x, p.y) - here).norm());
        self.last_pose = Some(pose);
        if self.standing {
            if !bumper && time < c.still_time && map.heading_sigma() > c.still_heading_sigma {
                self.progress_anchor = (here, time);
                return Twist::default();
            }
            self.standing = false;
        }
        if (here - self.progress_anchor.0).norm() > c.progress_distance {
            self.progress_anchor = (here, time);
        } else if time - self.progress_anchor.1 > c.stuck_time {
            if self.stats.stuck_recoveries >= c.stuck_recoveries {
                self.mode = Mode::Done(stuck_or_finished(map, &self.sides));
                return Twist::default();
            }
            return self.recover_from_stuck(time, map);
        }

        self.gather_control_points(pose, points_in_robot, map);
        let scan = ScanView::new(&self.points_for_control, &c, self.side, self.body);
        if bumper && !matches!(self.mode, Mode::Backoff { .. }) {
            self.stats.bumps += 1;
            let resume = match std::mem::replace(&mut self.mode, Mode::FindWall) {
                // A bump while waiting: what blocked the way touched the robot; go around it.
                Mode::Wait { resume, .. } => resume,
                other => Box::new(other),
            };
            // Back away from the contact: the point nearest the body's outline. Forward when it
            // is behind the axle (pushed from behind, or against a wall while backing); back
            // when it is ahead, also where it touches a front corner from the side (a thin
            // wall's tip in a door), which the clearances within the body's width miss.
            let direction = match scan.contact_ahead {
                Some(true) => -1.0,
                Some(false) => 1.0,
                None if scan.rear_clearance < scan.front_clearance => 1.0,
                None => -1.0,
            };
            self.mode = Mode::Backoff {
                until: time + c.backoff_time,
                turn_until: time + c.backoff_time + c.backoff_turn_time,
                direction,
                resume,
            };
        }

        // Something new ahead: points in front of the body where the grid knows free space.
        let blocking = (time >= self.no_wait_until && scan.front_clearance < c.stop_distance + c.travel_block_margin)
            .then(|| self.new_obstacle_ahead(pose, points_in_robot, c.stop_distance + c.travel_block_margin))
            .flatten();
        let blocked_by_new = blocking.is_some();
        if let Some(blocking) = blocking {
            self.blocking = blocking;
        }
        // Something new near ahead (it may step into the way): slow down.
        let caution = self.new_obstacle_near(pose, points_in_robot);
        self.keep_keyframe(pose, points_in_robot);
        let twist = self.act(time, here, pose, moved, &scan, blocked_by_new, map);
        if caution && twist.v > c.caution_speed {
            return Twist { v: c.caution_speed, omega: twist.omega };
        }
        twist
    }

    /// The mode's command for this step.
    #[allow(clippy::too_many_arguments)]
    fn act(
        &mut self,
        time: f64,
        here: Point2<f64>,
        pose: Pose2,
        moved: f64,
        scan: &ScanView,
        blocked_by_new: bool,
        map: &MapSnapshot,
    ) -> Twist {
        let c = self.config;
        match &mut self.mode {
            Mode::Backoff { until, turn_until, direction, resume } => {
                if time < *until {
                    return Twist { v: *direction * c.backoff_speed, omega: 0.0 };
                }
                if time < *turn_until {
                    return Twist { v: 0.0, omega: -self.side.sign() * c.backoff_turn_rate };
                }
                self.mode = std::mem::replace(resume.as_mut(), Mode::FindWall);
                Twist::default()
            }
            Mode::Wait { until, resume } => {
                if scan.front_clearance >= c.stop_distance + c.travel_block_margin {
                    // It cleared: carry on.
                    self.mode = std::mem::replace(resume.as_mut(), Mode::FindWall);
                    return Twist::default();
                }
                if time < *until {
                    return Twist::default();
                }
                // It did not clear: it stays. On a travel, something thin (table legs, which the
                // beams passing beside them keep sweeping free in the grid) is held in the grid
                // from now on and the travel planned again around it; else, or where no way
                // around is found, go around it following it as a wall.
                self.no_wait_until = time + 3.0 * c.block_wait;
                let resumed = std::mem::replace(resume.as_mut(), Mode::FindWall);
                if let Mode::Travel { target, started, replans, .. } = &resumed {
                    let (target, started, replans) = (*target, *started, *replans);
                    let blocking = std::mem::take(&mut self.blocking);
                    if thin(&blocking, c.pin_max_size) {
                        self.grid.pin_occupied(&blocking);
                        if self.replan_travel(time, here, map, scan, target, started, replans) {
                            return Twist::default();
                        }
                    }
                }
                let target = match &resumed {
                    Mode::Travel { target, .. } => Some(*target),
                    Mode::Follow { target, .. } => *target,
                    _ => None,
                };
                self.mode = match resumed {
                    follow @ Mode::Follow { .. } => follow,
                    _ => Mode::Follow { joined: here, travelled: 0.0, trail: vec![(here, 0.0)], target },
                };
                self.follow(time, scan)
            }
            Mode::FindWall => {
                if scan.front_clearance < c.follow_distance {
                    self.mode = Mode::Follow { joined: here, travelled: 0.0, trail: vec![(here, 0.0)], target: None };
                    return self.follow(time, scan);
                }
                let v = c.speed
                    * ((scan.front_clearance - c.stop_distance) / c.approach_distance).clamp(c.approach_min_speed, 1.0);
                Twist { v, omega: 0.0 }
            }
            Mode::Follow { joined, travelled, trail, target } => {
                *travelled += moved;
                let mut came_round = false;
                if let Some(followed) = &mut self.followed_finished {
                    *followed += moved;
                }
                if trail.last().is_none_or(|(p, _)| (here - p).norm() > c.trail_spacing) {
                    // Every chain closed and no open end anywhere: the map is finished (looked
                    // at once per trail point). Following on round the contour (the outer one
                    // of a floor runs through every room) only waits for the trail; after
                    // `finish_distance` the run ends.
                    let chains = map.chains_with(&self.sides);
                    let finished = finished(chains);
                    match self.followed_finished {
                        _ if !finished => self.followed_finished = None,
                        None => self.followed_finished = Some(0.0),
                        Some(followed) if followed > c.finish_distance => return self.choose_next(time, map),
                        Some(_) => {}
                    }
                    // The contour is closed once the robot meets the trail it left at least
                    // `leave_distance` of travel ago: wall following has come round.
                    let horizon = *travelled - c.leave_distance;
                    came_round = trail
                        .iter()
                        .take_while(|(_, s)| *s < horizon)
                        .any(|(p, _)| (here - p).norm() < c.return_distance);
                    trail.push((here, *travelled));
                }
                if came_round {
                    self.stats.contours_closed += 1;
                    let (joined, target) = (*joined, *target);
                    // The open end the robot came for is still open after going around its
                    // contour: following it again the same way would loop. It gets a second
                    // pass with the wall on the other side first: keeping to one side, the robot
                    // leaves an open end by the way it came when the unseen part lies the other
                    // way (a dead-end slot beside it). Open ends near where the contour was
                    // joined are set aside once they had that second pass; before, they stay
                    // goals: one never travelled to may be a tip whose goal lies on its unseen
                    // side, off this contour (a jamb stub beside the start, generated mixed 254).
                    let ends: Vec<OpenEnd> = open_ends(map.chains_with(&self.sides)).copied().collect();
                    let mut again = None;
                    for end in ends {
                        let came_for = target.is_some_and(|t| (end.point - t).norm() < c.set_aside_radius);
                        let retried = self.retried.iter().any(|r| (r - end.point).norm() < c.set_aside_radius);
                        if came_for && !retried && again.is_none() {
                            again = Some(end);
                        } else if came_for || (retried && (end.point - joined).norm() < c.joined_radius) {
                            self.set_aside(end.point, FOLLOWED_OPEN);
                        }
                    }
                    if let Some(end) = again {
                        self.retried.push(end.point);
                        if self.travel_to(time, here, map, &end) {
                            self.side = c.side.opposite();
                            return Twist::default();
                        }
                    }
                    return self.choose_next(time, map);
                }
                if *travelled > c.max_follow_length {
                    self.mode = Mode::Done(EndReason::Stuck);
                    return Twist::default();
                }
                if blocked_by_new && scan.front_clearance < c.stop_distance {
                    let resume = Box::new(std::mem::replace(&mut self.mode, Mode::FindWall));
                    self.mode = Mode::Wait { until: time + c.block_wait, resume };
                    return Twist::default();
                }
                self.follow(time, scan)
            }
            Mode::Travel { path, next, target, started, replans, look } => {
                let target = *target;
                let join = |here: Point2<f64>| Mode::Follow {
                    joined: here,
                    travelled: 0.0,
                    trail: vec![(here, 0.0)],
                    target: Some(target),
                };
                if time - *started > c.travel_timeout {
                    self.set_aside(target, "travel took too long");
                    return self.choose_next(time, map);
                }
                while *next + 1 < path.len() && (path[*next] - here).norm() < c.waypoint_reach {
                    *next += 1;
                }
                let goal = path[*next];
                if *next + 1 == path.len() && (goal - here).norm() < c.goal_reach {
                    if *look {
                        // A look at what the map did not explain: it has been seen from close
                        // by; go on as the map now says (never follow it: a pillar too round
                        // for lines would be followed for ever). Where lines now lie at it (a
                        // box's faces, too short to be a contour of the chains), its far faces
                        // are looked at from the other two thirds of the way round, once.
                        if !self.viewed.contains(&target) {
                            self.viewed.push(target);
                            let lined = !unexplained(map, target, c.unexplained_distance);
                            let from = here - target;
                            if lined {
                                for turn in [2.0 * std::f64::consts::FRAC_PI_3, -2.0 * std::f64::consts::FRAC_PI_3] {
                                    let goal = target + nalgebra::Rotation2::new(turn) * from;
                                    self.pending_views.push((target, goal));
                                }
                            }
                        }
                        return self.choose_next(time, map);
                    }
                    self.mode = join(here);
                    return self.follow(time, scan);
                }
                if scan.travel_front_clearance < c.stop_distance + c.travel_block_margin {
                    if blocked_by_new {
                        // Something the grid did not know (a person walking by): wait for it.
                        let resume = Box::new(std::mem::replace(&mut self.mode, Mode::FindWall));
                        self.mode = Mode::Wait { until: time + c.block_wait, resume };
                        return Twist::default();
                    }
                    let to_goal = goal - here;
                    let heading_error = wrap_angle(to_goal.y.atan2(to_goal.x) - pose.phi);
                    if heading_error.abs() > c.travel_align_angle
                        && scan.travel_front_clearance > c.stop_distance * c.travel_turn_clearance
                    {
                        // Not facing the path (a corner cut at a door): turn onto it first.
                        let omega = (c.travel_heading_gain * heading_error).clamp(-c.max_turn_rate, c.max_turn_rate);
                        return Twist { v: 0.0, omega };
                    }
                    // A known obstacle in the way. Far from the path's end, plan again with more
                    // clearance (a door the body does not clear off-centre, where a wider way in
                    // exists); else follow it from here.
                    let end_of_path = path.last().copied().unwrap_or(goal);
                    // Blocked here before (the contour was followed from here then): the way ahead,
                    // to be closed below (taken now: the path is borrowed from the mode).
                    let far = (end_of_path - here).norm() > c.replan_min_distance;
                    let repeated = !self.ways_reopened
                        && far
                        && self.blocked_travels.iter().any(|p| (p - here).norm() < c.blocked_repeat_radius);
                    let from = self.body.half_length + c.stop_distance;
                    let barrier = repeated.then(|| {
                        along_path(here, &path[*next..], from, from + c.blocked_pin_length, c.grid_resolution)
                    });
                    if *replans < c.travel_replans && far {
                        let (started, replans) = (*started, *replans + 1);
                        if self.replan_travel(time, here, map, scan, target, started, replans) {
                            return Twist::default();
                        }
                    }
                    if let Some(barrier) = barrier {
                        // Close this way for the planner and go elsewhere.
                        self.grid.close(&barrier);
                        self.stats.ways_closed += 1;
                        let twist = self.choose_next(time, map);
                        if matches!(self.mode, Mode::Travel { .. }) && scan.rear_clearance > c.stop_distance {
                            // As after a replan: the new path may start the other way.
                            self.back_away(time, -1.0);
                        }
                        return twist;
                    }
                    if far && !self.ways_reopened {
                        self.blocked_travels.push(here);
                    }
                    self.mode = join(here);
                    return self.follow(time, scan);
                }
                let to_goal = goal - here;
                let heading_error = wrap_angle(to_goal.y.atan2(to_goal.x) - pose.phi);
                let omega = (c.travel_heading_gain * heading_error).clamp(-c.max_turn_rate, c.max_turn_rate);
                let v = if heading_error.abs() > c.travel_turn_in_place {
                    0.0
                } else {
                    c.speed * heading_error.cos() * scan.narrow_speed_fraction(&c, self.body)
                };
                Twist { v, omega }
            }
            Mode::Settle { until, newest } => {
                let until = *until;
                let latest = newest_line(map);
                let fresh = latest > *newest;
                *newest = (*newest).max(latest);
                // A line created by this very scan is judged by the next ones.
                if !self.has_young(map) || (time >= until && !fresh) || time >= until + 1.0 {
                    return self.choose_next(time, map);
                }
                Twist::default()
            }
            Mode::Done(_) => Twist::default(),
        }
    }

    /// The chains of `map` with the thin-wall tips this explorer has seen from both sides.
    #[must_use]
    pub fn chains(&self, map: &MapSnapshot) -> Vec<Chain> {
        map.chains_with(&self.sides).to_vec()
    }

    /// Which sides of which map lines the scans have seen so far.
    #[must_use]
    pub fn side_coverage(&self) -> &SideCoverage {
        &self.sides
    }

    fn set_aside(&mut self, point: Point2<f64>, reason: &'static str) {
        self.blacklist.push((point, reason));
        self.stats.blacklisted.push(Blacklisted { point: [point.x, point.y], reason: reason.to_string() });
    }

    /// The points the controller keeps clear of: the scan's, and samples of the map segments
    /// within [`ExplorerConfig::map_obstacle_range`] (robot frame).
    fn gather_control_points(&mut self, pose: Pose2, points_in_robot: &[Point2<f64>], map: &MapSnapshot) {
        let (range, spacing) = (self.config.map_obstacle_range, self.config.map_obstacle_spacing);
        self.points_for_control.clear();
        self.points_for_control.extend_from_slice(points_in_robot);
        if range <= 0.0 || spacing <= 0.0 {
            return;
        }
        let here = Point2::new(pose.x, pose.y);
        let min_observations = map.chain_config.min_observations;
        for line in map.lines.iter().filter(|l| l.observations >= min_observations) {
            let segment = line.segment;
            let closest = segment.closest_point(here);
            let offset = here - closest;
            if offset.norm() > range {
                continue;
            }
            // The part of the segment within range: around the point nearest the robot.
            let Some(direction) = segment.direction() else { continue };
            let a = segment[0];
            let nearest = (closest - a).dot(&direction);
            let half = (range * range - offset.norm_squared()).max(0.0).sqrt();
            let (from, to) = ((nearest - half).max(0.0), (nearest + half).min(segment.length()));
            let steps = ((to - from) / spacing).ceil().max(1.0) as usize;
            for k in 0..=steps {
                let s = from + (to - from) * k as f64 / steps as f64;
                self.points_for_control.push(pose.inverse_transform_point(a + direction.into_inner() * s));
            }
        }
    }

    /// Records the sides of the map lines this scan saw (every step: a thin wall's far side may
    /// be in view only briefly).
    fn see_sides(&mut self, pose: Pose2, points: &[Point2<f64>], map: &MapSnapshot) {
        self.points_in_map.clear();
        self.points_in_map.extend(points.iter().map(|p| pose.transform_point(*p)));
        if self.sides.len() > map.lines.len() + 64 {
            self.sides.retain(&map.lines);
        }
        self.sides.observe(&map.lines, Point2::new(pose.x, pose.y), &self.points_in_map, &map.chain_config);
    }

    /// The scan points within `reach` ahead of the body's front (within its width) that lie in
    /// cells the grid has seen free, in the map frame, when they are at least half of the points
    /// there: something that was not there before (kept to be pinned if it stays, see
    /// [`ExplorerConfig::pin_max_size`]). `None` when nothing new blocks the way.
    fn new_obstacle_ahead(&self, pose: Pose2, points: &[Point2<f64>], reach: f64) -> Option<Vec<Point2<f64>>> {
        let b = self.body;
        let mut new = Vec::new();
        let mut ahead = 0;
        for p in points {
            if p.x > 0.0 && p.x - b.half_length < reach && p.y.abs() < b.half_width + self.config.front_margin {
                ahead += 1;
                let in_map = pose.transform_point(*p);
                if self.grid.cell_of(in_map).is_some_and(|c| self.grid.seen_free_around(c, 1)) {
                    new.push(in_map);
                }
            }
        }
        (ahead > 0 && 2 * new.len() >= ahead).then_some(new)
    }

    /// True when a scan point within the caution range ahead (and the caution half width to
    /// either side) lies where the grid has seen free space: something new, perhaps moving.
    fn new_obstacle_near(&self, pose: Pose2, points: &[Point2<f64>]) -> bool {
        let c = &self.config;
        points.iter().any(|p| {
            p.x > 0.0
                && p.x - self.body.half_length < c.caution_range
                && p.y.abs() < c.caution_half_width
                && self.grid.cell_of(pose.transform_point(*p)).is_some_and(|cell| self.grid.seen_free_around(cell, 1))
        })
    }

    /// Inserts the scan into the planning grid when the robot has moved or turned enough since
    /// the last one (a keyframe).
    fn keep_keyframe(&mut self, pose: Pose2, points: &[Point2<f64>]) {
        let c = &self.config;
        let far = self.last_keyframe.is_none_or(|k| {
            (k.x - pose.x).hypot(k.y - pose.y) > c.keyframe_distance
                || wrap_angle(k.phi - pose.phi).abs() > c.keyframe_angle
        });
        if far && !points.is_empty() {
            self.grid.insert_scan_growing(pose, points);
            self.last_keyframe = Some(pose);
        }
    }

    /// The occupancy grid of everything seen so far, at the poses estimated when it was seen.
    #[must_use]
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// The map holds a line seen fewer than [`ExplorerConfig::settle_observations`] times.
    fn has_young(&self, map: &MapSnapshot) -> bool {
        map.lines.iter().any(|l| l.observations < self.config.settle_observations)
    }

    /// Out of being stuck: set aside the open end the robot was after and those near it, back
    /// away towards the more open side, then go to the nearest other open end (the run ends
    /// `stuck` when no other is reachable).
    fn recover_from_stuck(&mut self, time: f64, map: &MapSnapshot) -> Twist {
        let c = self.config;
        self.stats.stuck_recoveries += 1;
        let here = Point2::new(map.pose.x, map.pose.y);
        self.progress_anchor = (here, time);
        fn target_of(mode: &Mode) -> Option<Point2<f64>> {
            match mode {
                Mode::Follow { target, .. } => *target,
                Mode::Travel { target, .. } => Some(*target),
                Mode::Backoff { resume, .. } | Mode::Wait { resume, .. } => target_of(resume),
                Mode::FindWall | Mode::Settle { .. } | Mode::Done(_) => None,
            }
        }
        if let Some(target) = target_of(&self.mode) {
            self.set_aside(target, "stuck on the way to it");
        }
        let near: Vec<Point2<f64>> = open_ends(map.chains_with(&self.sides))
            .map(|e| e.point)
            .filter(|p| (p - here).norm() < c.stuck_set_aside_radius)
            .collect();
        for point in near {
            self.set_aside(point, "near where the robot got stuck");
        }
        // A travel planned by `choose_next` keeps the wall on the default side again. No look at
        // what the map does not explain from here: with no open end left to go to, the run
        // ends where the robot is stuck.
        self.recovering = true;
        let _ = self.choose_next(time, map);
        self.recovering = false;
        if matches!(self.mode, Mode::Done(_) | Mode::Settle { .. }) {
            // Nowhere else to go: the run ends where the robot is stuck.
            self.mode = Mode::Done(stuck_or_finished(map, &self.sides));
            return Twist::default();
        }
        let scan = ScanView::new(&self.points_for_control, &c, self.side, self.body);
        let direction = if scan.rear_clearance < scan.front_clearance { 1.0 } else { -1.0 };
        self.back_away(time, direction);
        Twist::default()
    }

    /// Drives straight (`direction` −1: in reverse) for [`ExplorerConfig::backoff_time`], without
    /// the turn after a bump, then resumes the current mode.
    fn back_away(&mut self, time: f64, direction: f64) {
        let until = time + self.config.backoff_time;
        let resume = Box::new(std::mem::replace(&mut self.mode, Mode::FindWall));
        self.mode = Mode::Backoff { until, turn_until: until, direction, resume };
    }

    /// After a contour closed (or a travel failed): go to the nearest reachable open end, or end.
    fn choose_next(&mut self, time: f64, map: &MapSnapshot) -> Twist {
        let c = self.config;
        let pose = map.pose;
        let here = Point2::new(pose.x, pose.y);
        let chains = map.chains_with(&self.sides);
        loop {
            let mut candidates: Vec<OpenEnd> = open_ends(chains)
                .filter(|e| self.blacklist.iter().all(|(b, _)| (b - e.point).norm() > c.set_aside_radius))
                .copied()
                .collect();
            if candidates.is_empty() {
                let all_closed = finished(chains);
                if !all_closed && self.reconsider_set_aside(time, here, map) {
                    return Twist::default();
                }
                let settled = matches!(self.mode, Mode::Settle { .. });
                if all_closed && !settled && c.settle_time > 0.0 && self.has_young(map) {
                    self.mode = Mode::Settle { until: time + c.settle_time, newest: newest_line(map) };
                    return Twist::default();
                }
                if self.look_at_unexplained(time, here, map) {
                    return Twist::default();
                }
                if !all_closed && self.grid.reopen() {
                    // The ways closed after blocked travels may be all that keeps the robot
                    // from the open ends left: open them again, for good, and try those ends.
                    self.ways_reopened = true;
                    self.blacklist.retain(|(_, why)| *why != NO_PATH);
                    continue;
                }
                self.mode =
                    Mode::Done(if all_closed { EndReason::AllChainsClosed } else { EndReason::NoReachableOpenEnds });
                return Twist::default();
            }
            candidates.sort_by(|a, b| (a.point - here).norm().total_cmp(&(b.point - here).norm()));
            if self.travel_to(time, here, map, &candidates[0]) {
                return Twist::default();
            }
            self.set_aside(candidates[0].point, NO_PATH);
        }
    }

    /// Plans a path to `end` and travels along it (true), or leaves the mode alone (false: no
    /// path on the known grid). The wall is kept on [`ExplorerConfig::side`] at the end.
    fn travel_to(&mut self, time: f64, here: Point2<f64>, map: &MapSnapshot, end: &OpenEnd) -> bool {
        self.travel_with(time, here, map, end, 0, None)
    }

    /// Plans the travel to the open end near `target` again (the end as the map has it now: its
    /// estimate moves a little each step), counting as started at `started` and planned for the
    /// `replans`-th time, keeping the side to follow at the end (a second pass's), and backs away
    /// first from what blocked it (the new path may start the other way, and the robot cannot turn
    /// on the spot this close). False where no open end is near `target` or no path is found.
    #[allow(clippy::too_many_arguments)]
    fn replan_travel(
        &mut self,
        time: f64,
        here: Point2<f64>,
        map: &MapSnapshot,
        scan: &ScanView,
        target: Point2<f64>,
        started: f64,
        replans: usize,
    ) -> bool {
        let c = self.config;
        let end = open_ends(map.chains_with(&self.sides))
            .filter(|e| (e.point - target).norm() < c.set_aside_radius)
            .min_by(|a, b| (a.point - target).norm().total_cmp(&(b.point - target).norm()))
            .copied();
        let side = self.side;
        let Some(end) = end else { return false };
        if !self.travel_with(started, here, map, &end, replans, None) {
            return false;
        }
        self.stats.travel_replans += 1;
        self.side = side;
        if scan.rear_clearance > c.stop_distance {
            self.back_away(time, -1.0);
        }
        true
    }

    /// As [`Explorer::travel_to`], the travel counting as started at `started` and planned for
    /// the `replans`-th time: the least clearance wider by `replans` ×
    /// [`ExplorerConfig::replan_clearance_step`]. With `only`, to that goal (and radius) alone.
    #[allow(clippy::too_many_arguments)]
    fn travel_with(
        &mut self,
        started: f64,
        here: Point2<f64>,
        map: &MapSnapshot,
        end: &OpenEnd,
        replans: usize,
        only: Option<(Point2<f64>, f64)>,
    ) -> bool {
        let c = self.config;
        // Stand beyond the open end, on the free side, where the unseen continuation of the
        // wall will come into view; at a thin-wall tip seen from one side, first beside the
        // tip on the unseen side (from the door's middle, beyond the end, the tip's far side
        // is not in view).
        let beyond = (end.point + end.outward * c.goal_beyond_end, c.goal_radius);
        let clearance = self.travel_clearance(replans);
        // Where neither goal was ever swept by a scan (an end farther from every pose so far
        // than the scanner's range), stand there all the same: the path may cross unseen space
        // already, and the end comes into view on the way.
        let (tip, unseen) = (self.tip_goal(map, end), crate::policy::grid::GoalCells::NotOccupied);
        let (tip, beyond) = match only {
            Some(goal) => (Some(goal), None),
            None => (tip, Some(beyond)),
        };
        let path = tip
            .and_then(|(goal, radius)| self.grid.plan(here, goal, clearance, radius))
            .or_else(|| beyond.and_then(|(goal, radius)| self.grid.plan(here, goal, clearance, radius)))
            .or_else(|| tip.and_then(|(goal, radius)| self.grid.plan_to(here, goal, clearance, radius, unseen)))
            .or_else(|| beyond.and_then(|(goal, radius)| self.grid.plan_to(here, goal, clearance, radius, unseen)));
        let Some(path) = path else { return false };
        if let Some(&last) = path.last() {
            self.travelled_goals.push((end.point, last));
        }
        self.start_travel(path, end.point, started, replans, false);
        true
    }

    /// The planning clearance of a travel planned for the `replans`-th time: the least
    /// clearance wider by `replans` × [`ExplorerConfig::replan_clearance_step`].
    fn travel_clearance(&self, replans: usize) -> crate::policy::grid::Clearance {
        let c = &self.config;
        let least = self.body.half_width + c.min_clearance_margin + c.replan_clearance_step * replans as f64;
        crate::policy::grid::Clearance { least, preferred: c.clearance.max(least), soft: c.soft_clearance }
    }

    /// Travels along `path` to `target` (an open end, or with `look` a place looked at), the
    /// wall kept on [`ExplorerConfig::side`] at the end.
    fn start_travel(&mut self, path: Vec<Point2<f64>>, target: Point2<f64>, started: f64, replans: usize, look: bool) {
        self.stats.paths_planned += 1;
        self.side = self.config.side;
        self.mode = Mode::Travel { path, next: 0, target, started, replans, look };
    }

    /// The goal (and its radius) from which the unseen side of a thin-wall tip comes into view,
    /// when `end` is such a tip: its line was seen near the end from one side only.
    /// When the end is that of a thick wall's face instead (its other face, parallel on the
    /// unseen side, runs on beyond the end), the goal beyond the end on the seen side.
    fn tip_goal(&self, map: &MapSnapshot, end: &OpenEnd) -> Option<(Point2<f64>, f64)> {
        let c = &self.config;
        let line = map.lines.iter().find(|l| l.id == end.line)?;
        let index = usize::from((line.segment[1] - end.point).norm() < (line.segment[0] - end.point).norm());
        let unseen = self.sides.unseen_side_near(line, index, map.chain_config.thin_tip_tolerance)?;
        let chain = &map.chain_config;
        let direction = line.line.direction();
        // Beyond the end, but short of a mapped wall across the way (a face that stops short of
        // the wall it meets at a concave corner: the unseen piece lies between them, and the
        // point beyond would lie in that wall or past it, on its far side).
        let reach = crossing_ahead(map, end, c.goal_beyond_end, c.own_corner_distance)
            .map_or(c.goal_beyond_end, |t| (t / 2.0).min(c.goal_beyond_end));
        let beyond = end.point + end.outward * reach;
        let other_face = map.lines.iter().any(|other| {
            if other.id == line.id || other.observations < chain.min_observations {
                return false;
            }
            let parallel = other.line.direction().dot(&direction).abs() >= chain.max_parallel_angle.cos();
            // Across the wall, on the unseen side, beside the end (not the face of the next
            // wall beyond a door: a 0.3 m jamb stub's own far face too short to map yet) ...
            let to_other = other.segment.closest_point(end.point) - end.point;
            let across = to_other.dot(&unseen);
            // ... and running on past the end: beside the point beyond it.
            parallel
                && across > chain.min_wall_thickness
                && across < chain.max_wall_thickness
                && to_other.norm() < chain.max_wall_thickness
                && (other.segment.closest_point(beyond) - beyond).norm() < chain.max_wall_thickness
        });
        if other_face {
            return Some((beyond - unseen * c.face_goal_offset, c.face_goal_radius));
        }
        Some((end.point + unseen * c.tip_goal_distance, c.tip_goal_radius))
    }

    /// Before the run ends with open ends left, each end set aside after following its contour
    /// gets one more travel, to its tip or face goal ([`Explorer::tip_goal`]) or else to the
    /// point beyond it, within [`ExplorerConfig::tip_goal_radius`] (not the wider
    /// [`ExplorerConfig::goal_radius`]), where no travel to it ended yet (none within
    /// [`ExplorerConfig::set_aside_radius`]). The wide radius of the point beyond an end reaches
    /// across a thick wall: at a thick wall's face end in a dead-end corridor (generated mixed
    /// 59) the planner found it from the room behind the wall before any path into the
    /// corridor, and the robot followed the room's contour, the corridor never entered. True
    /// when such a travel started.
    fn reconsider_set_aside(&mut self, time: f64, here: Point2<f64>, map: &MapSnapshot) -> bool {
        let c = self.config;
        let ends: Vec<OpenEnd> = open_ends(map.chains_with(&self.sides)).copied().collect();
        for end in ends {
            let near = |p: &Point2<f64>| (p - end.point).norm() <= c.set_aside_radius;
            let set_aside_after_following = self.blacklist.iter().any(|(b, why)| *why == FOLLOWED_OPEN && near(b));
            if !set_aside_after_following || self.reconsidered.iter().any(near) {
                continue;
            }
            let goal = self.tip_goal(map, &end).map_or(end.point + end.outward * c.goal_beyond_end, |(goal, _)| goal);
            let goals = [
                Some((goal, c.tip_goal_radius)),
                gap_goal(map, &self.sides, &end, c.follow_distance).map(|g| (g, c.face_goal_radius)),
            ];
            self.reconsidered.push(end.point);
            for (goal, radius) in goals.into_iter().flatten() {
                let tried = self
                    .travelled_goals
                    .iter()
                    .filter(|(e, _)| near(e))
                    .any(|(_, g)| (g - goal).norm() <= c.set_aside_radius);
                if !tried && self.travel_with(time, here, map, &end, 0, Some((goal, radius))) {
                    self.blacklist.retain(|(b, _)| !near(b));
                    return true;
                }
            }
        }
        false
    }

    /// Before the run ends: travels to the nearest of the far views queued at a place's first
    /// look, else to look from nearby at the nearest place the scans hit repeatedly but no map
    /// line explains ([`ExplorerConfig::unexplained_min_cells`]), if a path leads there. True
    /// when such a travel started. Every place tried counts as looked at, reached or not; never
    /// while recovering from being stuck.
    fn look_at_unexplained(&mut self, time: f64, here: Point2<f64>, map: &MapSnapshot) -> bool {
        let c = self.config;
        if c.unexplained_min_cells == 0 || self.recovering {
            return false;
        }
        let clearance = self.travel_clearance(0);
        while !self.pending_views.is_empty() {
            let k = (0..self.pending_views.len())
                .min_by(|&a, &b| {
                    (self.pending_views[a].1 - here).norm().total_cmp(&(self.pending_views[b].1 - here).norm())
                })
                .unwrap_or(0);
            let (place, goal) = self.pending_views.swap_remove(k);
            if let Some(path) = self.grid.plan(here, goal, clearance, c.face_goal_radius) {
                self.start_travel(path, place, time, 0, true);
                return true;
            }
        }
        let looked_radius = 2.0 * c.unexplained_radius;
        let mut cells: Vec<Point2<f64>> = self
            .grid
            .hit_cells(2)
            .map(|cell| self.grid.centre(cell))
            .filter(|p| self.looked.iter().all(|q| (q - p).norm() > looked_radius))
            .filter(|p| unexplained(map, *p, c.unexplained_distance))
            .collect();
        cells.sort_by(|a, b| (a - here).norm().total_cmp(&(b - here).norm()));
        for &nearest in &cells {
            // Every cell is far from the places looked at before this call: this skips those
            // tried in it.
            if self.looked.iter().any(|q| (q - nearest).norm() <= looked_radius) {
                continue;
            }
            let members = cells.iter().filter(|p| (*p - nearest).norm() <= c.unexplained_radius).count();
            if members < c.unexplained_min_cells {
                continue;
            }
            self.looked.push(nearest);
            let away = here - nearest;
            let Some(direction) = away.try_normalize(1e-9) else { continue };
            let goal = nearest + direction * c.look_distance;
            if let Some(path) = self.grid.plan(here, goal, clearance, c.face_goal_radius) {
                self.start_travel(path, nearest, time, 0, true);
                return true;
            }
        }
        false
    }

    /// The wall-following controller: keeps the wall beside the robot at the follow distance,
    /// by the distance of the nearest point on the followed side and the bearing of the points
    /// near it ([`ExplorerConfig::nearest_band`]). In a narrow place it keeps to the middle and
    /// slows down.
    fn follow(&mut self, time: f64, scan: &ScanView) -> Twist {
        let c = &self.config;
        let sign = self.side.sign();
        // Turn away from an obstacle ahead until it is clear by a margin (no dithering between
        // turning away and turning back towards a wall behind, as in a concave corner).
        // Off-centre in a gap little wider than the body (a 0.9 m passage between a box and a
        // wall), the side beside the body lies within the front margin at every heading: after
        // a whole turn without the front clearing, only what is within the body's width and
        // the travel margin counts as ahead (narrow_door seed 11 turned on the spot until
        // `stuck`).
        let whole_turn = std::f64::consts::TAU / (c.max_turn_rate * c.turn_in_place_fraction);
        if self.turning_away && self.turning_since.is_some_and(|since| time - since > whole_turn) {
            self.narrow_front = true;
        }
        if scan.front_clearance >= c.stop_distance + c.turn_hysteresis {
            self.narrow_front = false;
        }
        let front = if self.narrow_front { scan.travel_front_clearance } else { scan.front_clearance };
        self.turning_away =
            front < c.stop_distance || (self.turning_away && front < c.stop_distance + c.turn_hysteresis);
        self.turning_since = if self.turning_away { self.turning_since.or(Some(time)) } else { None };
        if self.turning_away {
            return Twist { v: 0.0, omega: -sign * c.max_turn_rate * c.turn_in_place_fraction };
        }
        let Some((distance, bearing)) = scan.nearest_on_side else {
            // No wall near on that side: drift towards it.
            return Twist { v: c.speed * c.drift_speed_fraction, omega: sign * c.drift_turn_rate };
        };
        // In a narrow place, keep to the middle (but at least the margin from either side).
        let target = match scan.width_across {
            Some(width) => c.follow_distance.min((width / 2.0).max(self.body.half_width + c.min_side_margin)),
            None => c.follow_distance,
        };
        // Keep the nearest point abeam (bearing ±90°) at the follow distance.
        let heading_error = wrap_angle(bearing - sign * FRAC_PI_2);
        let distance_error = (distance - target).clamp(-c.distance_error_limit, c.distance_error_limit);
        let omega = (c.heading_gain * heading_error + sign * c.distance_gain * distance_error)
            .clamp(-c.max_turn_rate, c.max_turn_rate);
        let slow_front = ((front - c.stop_distance) / c.slow_distance).clamp(0.0, 1.0);
        let v = c.speed
            * heading_error.cos().max(0.0).powi(2)
            * slow_front.max(c.min_speed_fraction)
            * scan.narrow_speed_fraction(c, self.body);
        Twist { v, omega }
    }
}

/// Where the face missing between `end` and the other open end of its chain would be seen
/// from, when the chain has just those two ends and they lie within 2 m of each other (a box's
/// or an island's unseen face, a gap in a contour): `distance` out from the gap's middle, on
/// the side away from the chain's other segments (the contour's inside).
fn gap_goal(map: &MapSnapshot, sides: &SideCoverage, end: &OpenEnd, distance: f64) -> Option<Point2<f64>> {
    let chains = map.chains_with(sides);
    let chain = chains.iter().find(|ch| ch.open_ends.iter().any(|e| e.line == end.line && e.point == end.point))?;
    let [a, b] = chain.open_ends.as_slice() else { return None };
    let gap = b.point - a.point;
    let length = gap.norm();
    if !(1e-6..=2.0).contains(&length) {
        return None;
    }
    let middle = a.point + gap * 0.5;
    let points: Vec<Point2<f64>> = chain
        .lines
        .iter()
        .filter_map(|id| map.lines.iter().find(|l| l.id == *id))
        .flat_map(|l| [l.segment[0], l.segment[1]])
        .collect();
    if points.is_empty() {
        return None;
    }
    let centroid = points.iter().fold(Vector2::zeros(), |acc, p| acc + p.coords) / points.len() as f64;
    let mut normal = Vector2::new(-gap.y, gap.x) / length;
    if normal.dot(&(middle.coords - centroid)) < 0.0 {
        normal = -normal;
    }
    Some(middle + normal * distance)
}

/// The set-aside reason of an open end still open after the robot went round its contour.
const FOLLOWED_OPEN: &str = "still open after following its contour";

/// The reason an open end is set aside when no path to it is found.
const NO_PATH: &str = "no collision-free path on the known grid";

/// How far along `end.outward` from the open end, within `reach`, the first other mapped segment
/// crosses the way (lines seen at least the chains' `min_observations` times; a crossing within
/// `own_corner` of the end is the end's own corner, not a wall across the way).
fn crossing_ahead(map: &MapSnapshot, end: &OpenEnd, reach: f64, own_corner: f64) -> Option<f64> {
    let ray = end.outward * reach;
    map.lines
        .iter()
        .filter(|l| l.id != end.line && l.observations >= map.chain_config.min_observations)
        .filter_map(|l| {
            let along = l.segment.end - l.segment.start;
            let denominator = ray.perp(&along);
            if denominator.abs() < 1e-12 {
                return None; // parallel
            }
            let to_start = l.segment.start - end.point;
            let t = to_start.perp(&along) / denominator; // fraction of the ray
            let u = to_start.perp(&ray) / denominator; // fraction of the segment
            ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u) && t * reach > own_corner).then_some(t * reach)
        })
        .min_by(f64::total_cmp)
}

/// Points every `step` metres along the polyline from `start` through `path`, from arc length
/// `from` to `to`.
fn along_path(start: Point2<f64>, path: &[Point2<f64>], from: f64, to: f64, step: f64) -> Vec<Point2<f64>> {
    let mut points = Vec::new();
    let (mut a, mut travelled) = (start, 0.0);
    let mut s = from;
    for &b in path {
        let length = (b - a).norm();
        while s <= to && s <= travelled + length {
            if length > 0.0 {
                points.push(a + (b - a) * ((s - travelled) / length));
            }
            s += step.max(1e-3);
        }
        if s > to {
            break;
        }
        (a, travelled) = (b, travelled + length);
    }
    points
}

/// The largest line id of the map (0 when empty): a larger one later means a new line.
fn newest_line(map: &MapSnapshot) -> u32 {
    map.lines.iter().map(|l| l.id.0).max().unwrap_or(0)
}

/// Every open end of the chains.
fn open_ends(chains: &[Chain]) -> impl Iterator<Item = &OpenEnd> {
    chains.iter().flat_map(|c| c.open_ends.iter())
}

/// What the controller needs from one scan.
#[derive(Debug, Clone, Copy)]
struct ScanView {
    /// Free distance ahead of the body's front face within its width (and the front margin),
    /// metres.
    front_clearance: f64,
    /// The same within the width and the travel front margin, metres.
    travel_front_clearance: f64,
    /// Free distance behind the body's rear face within its width (and the front margin),
    /// metres.
    rear_clearance: f64,
    /// The wall on the followed side (or ahead), robot frame: the distance of the nearest point
    /// and the mean bearing of the points within [`ExplorerConfig::nearest_band`] of it (its own
    /// bearing with the band at 0).
    nearest_on_side: Option<(f64, f64)>,
    /// The point nearest the body's outline (the contact after a bump, or next to it) lies
    /// ahead of the axle (`Some(true)`) or behind it (`None` without points).
    contact_ahead: Option<bool>,
    /// Free width across the robot: the nearest points abeam on both sides, added, metres
    /// (`None` unless both sides have a point within the side range).
    width_across: Option<f64>,
}

impl ScanView {
    fn new(points: &[Point2<f64>], config: &ExplorerConfig, side: Side, body: Body) -> Self {
        let sign = side.sign();
        let mut front = f64::INFINITY;
        let mut travel_front = f64::INFINITY;
        let mut rear = f64::INFINITY;
        // The nearest point on the side: the point, its distance and its bearing.
        let mut nearest: Option<(Point2<f64>, f64, f64)> = None;
        let mut abeam = [f64::INFINITY; 2];
        let mut outline = (f64::INFINITY, None);
        let (cos_abeam, pi) = (config.abeam_angle.cos(), std::f64::consts::PI);
        // The followed side, ahead, and behind on that side; never the other side.
        let on_side = |bearing: f64| {
            let side_bearing = sign * bearing;
            side_bearing >= -config.side_ahead_angle || side_bearing <= -pi + config.side_behind_angle
        };
        for p in points {
            // Squared distance to the body's rectangle (0 inside it).
            let (ox, oy) = ((p.x.abs() - body.half_length).max(0.0), (p.y.abs() - body.half_width).max(0.0));
            let to_outline = ox * ox + oy * oy;
            if to_outline < outline.0 {
                outline = (to_outline, Some(p.x > 0.0));
            }
            if p.x > 0.0 && p.y.abs() < body.half_width + config.front_margin {
                front = front.min(p.x - body.half_length);
                if p.y.abs() < body.half_width + config.travel_front_margin {
                    travel_front = travel_front.min(p.x - body.half_length);
                }
            }
            if p.x < 0.0 && p.y.abs() < body.half_width + config.front_margin {
                rear = rear.min(-p.x - body.half_length);
            }
            let d = p.coords.norm();
            if d > config.side_range {
                continue;
            }
            // Abeam on either side: within the abeam angle of ±90°.
            if d > 0.0 && p.y.abs() / d >= cos_abeam {
                let k = usize::from(p.y < 0.0);
                abeam[k] = abeam[k].min(d);
            }
            // Only a point nearer than the nearest so far can change it: its bearing is needed
            // only then (one arctangent per candidate, not per point).
            if nearest.is_some_and(|(_, nd, _)| d >= nd) {
                continue;
            }
            let bearing = p.y.atan2(p.x);
            if !on_side(bearing) {
                continue;
            }
            nearest = Some((*p, d, bearing));
        }
        let nearest_on_side = nearest.map(|(point, d, bearing)| {
            let band = config.nearest_band;
            (d, if band > 0.0 { band_bearing(points, point, d, band, on_side).unwrap_or(bearing) } else { bearing })
        });
        let width_across = (abeam[0].is_finite() && abeam[1].is_finite()).then(|| abeam[0] + abeam[1]);
        ScanView {
            front_clearance: front,
            travel_front_clearance: travel_front,
            rear_clearance: rear,
            nearest_on_side,
            contact_ahead: outline.1,
            width_across,
        }
    }

    /// Fraction of the cruise speed allowed by the free width across the robot.
    fn narrow_speed_fraction(&self, config: &ExplorerConfig, body: Body) -> f64 {
        match self.width_across {
            Some(width) if config.narrow_width > 0.0 => {
                ((width - 2.0 * body.half_width) / config.narrow_width).clamp(config.narrow_min_speed, 1.0)
            }
            _ => 1.0,
        }
    }
}

/// The mean direction of the `points` on the followed side (`on_side` of their bearing) within
/// `band` of the nearest distance `distance` and within the stretch of a flat wall inside the
/// band of the `nearest` point, `2·√((d + band)² − d²)`; `None` where their directions cancel.
/// One arctangent per point in the band. (The points are the scan's and the nearby map
/// segments' samples.)
fn band_bearing(
    points: &[Point2<f64>],
    nearest: Point2<f64>,
    distance: f64,
    band: f64,
    on_side: impl Fn(f64) -> bool,
) -> Option<f64> {
    let far = distance + band;
    let reach = 2.0 * (far * far - distance * distance).sqrt();
    let mut direction = Vector2::zeros();
    for p in points {
        let d = p.coords.norm();
        if d > far || d <= 0.0 || (p - nearest).norm() > reach {
            continue;
        }
        if on_side(p.y.atan2(p.x)) {
            direction += p.coords / d;
        }
    }
    (direction.norm_squared() > 1e-12).then(|| direction.y.atan2(direction.x))
}

/// Whether `points` are some and fit in a square of side `size` (metres).
fn thin(points: &[Point2<f64>], size: f64) -> bool {
    let Some(first) = points.first() else { return false };
    let (mut lo, mut hi) = (*first, *first);
    for p in points {
        lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    hi.x - lo.x <= size && hi.y - lo.y <= size
}

/// No map segment lies within `distance` of `p`: the map does not explain what the scans hit
/// there ([`Explorer::look_at_unexplained`]).
fn unexplained(map: &MapSnapshot, p: Point2<f64>, distance: f64) -> bool {
    map.lines.iter().all(|l| l.segment.distance_to_point(p) > distance)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector2};
    use smartrob_slam::chain::ChainConfig;
    use smartrob_slam::filter::{Slam, SlamConfig};
    use smartrob_slam::Segment;

    /// A wall 0.5 m ahead of the robot, across its whole field of view.
    fn wall_ahead() -> Vec<Point2<f64>> {
        (-20..=20).map(|i| Point2::new(0.5 + 0.175, f64::from(i) * 0.05)).collect()
    }

    /// `n` points evenly round a circle of `radius` about the origin.
    fn circle(radius: f64, n: u32) -> Vec<Point2<f64>> {
        let step = std::f64::consts::TAU / f64::from(n);
        (0..n)
            .map(|k| Point2::new(radius * (f64::from(k) * step).cos(), radius * (f64::from(k) * step).sin()))
            .collect()
    }

    fn empty_map() -> MapSnapshot {
        MapSnapshot::from_slam(&Slam::new(SlamConfig::default()))
    }

    /// An explorer that drives off at once: these tests are about what comes after the start's
    /// still time ([`ExplorerConfig::still_time`], tested on its own).
    fn explorer(config: ExplorerConfig) -> Explorer {
        Explorer::new(ExplorerConfig { still_time: 0.0, ..config }, &RobotConfig::default())
    }

    /// A 4 × 4 m room of four walls seen 50 times each, corner-linked (one closed chain), with
    /// `extra` lines on top.
    fn closed_room(extra: &[(u32, [f64; 4], u32)]) -> MapSnapshot {
        closed_room_at(Pose2::new(0.0, 0.0, 0.0), extra)
    }

    /// A map line through `[ax, ay]` and `[bx, by]`, known to a micrometre.
    fn map_line(id: u32, [ax, ay, bx, by]: [f64; 4], observations: u32) -> smartrob_slam::map::MapLine {
        let (a, b) = (Point2::new(ax, ay), Point2::new(bx, by));
        let l = smartrob_slam::Line::through(a, b).unwrap();
        let segment = if l.abscissa(a) <= l.abscissa(b) { Segment::new(a, b) } else { Segment::new(b, a) };
        smartrob_slam::map::MapLine {
            id: smartrob_slam::map::LineId(id),
            line: l,
            covariance: nalgebra::Matrix2::identity() * 1e-6,
            segment,
            observations,
        }
    }

    /// [`closed_room`] with the robot at `pose`.
    fn closed_room_at(pose: Pose2, extra: &[(u32, [f64; 4], u32)]) -> MapSnapshot {
        let corners = [[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]];
        let mut lines: Vec<_> = (0..4)
            .map(|k| {
                let (a, b) = (corners[k], corners[(k + 1) % 4]);
                map_line(k as u32, [a[0], a[1], b[0], b[1]], 50)
            })
            .collect();
        lines.extend(extra.iter().map(|&(id, ends, n)| map_line(id, ends, n)));
        let id = smartrob_slam::map::LineId;
        let links = vec![(id(0), id(1)), (id(1), id(2)), (id(2), id(3)), (id(0), id(3))];
        MapSnapshot::new(pose, Matrix3::identity() * 1e-6, lines, links, ChainConfig::default())
    }

    /// A box seen on three faces, the fourth (its top, y = 0.6) never: the face would be seen
    /// from the follow distance above the gap's middle, outside the box; no such goal for a
    /// chain whose two ends lie farther apart than 2 m.
    #[test]
    fn the_missing_face_of_a_box_is_looked_at_from_outside_the_box() {
        let line = |id: u32, a: [f64; 2], b: [f64; 2]| map_line(id, [a[0], a[1], b[0], b[1]], 50);
        let id = smartrob_slam::map::LineId;
        let links = vec![(id(0), id(1)), (id(0), id(2))];
        let box_of = |width: f64| {
            let lines = vec![
                line(0, [0.0, 0.0], [width, 0.0]),
                line(1, [width, 0.0], [width, 0.6]),
                line(2, [0.0, 0.6], [0.0, 0.0]),
            ];
            MapSnapshot::new(
                Pose2::new(3.0, 3.0, 0.0),
                Matrix3::identity() * 1e-6,
                lines,
                links.clone(),
                ChainConfig::default(),
            )
        };
        let sides = SideCoverage::default();
        let map = box_of(0.7);
        let ends: Vec<OpenEnd> = open_ends(map.chains_with(&sides)).copied().collect();
        assert_eq!(ends.len(), 2, "{ends:?}");
        for end in &ends {
            let goal = gap_goal(&map, &sides, end, 0.7).expect("a gap between the two ends");
            assert!((goal - Point2::new(0.35, 1.3)).norm() < 1e-9, "{goal}");
        }
        let wide = box_of(2.5);
        let end = open_ends(wide.chains_with(&sides)).copied().next().expect("an open end");
        assert_eq!(gap_goal(&wide, &sides, &end, 0.7), None);
    }

    /// Following a contour whose trail the robot never meets again: once the map is finished
    /// (every chain closed, no open end) the run ends after `finish_distance` of following, not
    /// before; with an open end left (a free-standing wall seen from one side) it follows on.
    #[test]
    fn following_ends_once_the_map_has_been_finished_for_the_finish_distance() {
        let config = ExplorerConfig::default();
        let wall = [(7, [0.5, 1.0, 1.5, 1.0], 50)];
        for (extra, ends) in [(&[][..], true), (&wall[..], false)] {
            let mut explorer = explorer(config);
            let start = Point2::new(-1.0, 0.0);
            explorer.mode = Mode::Follow { joined: start, travelled: 0.0, trail: vec![(start, 0.0)], target: None };
            let mut ended_at = None;
            for k in 0..600 {
                // 0.05 m per step along y = 0, away from the trail's start.
                let x = -1.0 + 0.05 * f64::from(k);
                let map = closed_room_at(Pose2::new(x, 0.0, 0.0), extra);
                explorer.step(10.0 + 0.1 * f64::from(k), false, &[], &map);
                if explorer.ended().is_some() {
                    ended_at = Some(x + 1.0);
                    break;
                }
            }
            if ends {
                let followed = ended_at.expect("the run ends once the map is finished");
                assert_eq!(explorer.ended(), Some(EndReason::AllChainsClosed));
                let window = config.finish_distance..config.finish_distance + 2.0 * config.trail_spacing;
                assert!(window.contains(&followed), "ended after {followed:.2} m of following");
            } else {
                assert_eq!(ended_at, None, "an open end is left: the robot follows on");
            }
        }
    }

    /// Every chain closed, with a small pillar in the room that the scans hit again and again
    /// but no map line explains (too few readings a face from afar): the robot travels to look
    /// at it from nearby before the run ends, once; a pillar the map explains, or scans that
    /// hit it only once, end the run at once.
    #[test]
    fn a_pillar_the_map_does_not_explain_is_looked_at_once_before_the_end() {
        let config = ExplorerConfig::default();
        let pose = Pose2::new(-1.0, -1.0, 0.0);
        // Readings in the robot frame: the room's walls every 0.1 m and the near faces of a
        // 0.3 m pillar at (1.0, 1.0)–(1.3, 1.3).
        let mut walls = Vec::new();
        for k in 0..40 {
            let t = -2.0 + 0.1 * f64::from(k) + 0.05;
            walls.extend([[t, -1.98], [t, 1.98], [-1.98, t], [1.98, t]]);
        }
        let pillar: Vec<[f64; 2]> =
            (0..7).flat_map(|k| [[1.0 + 0.05 * f64::from(k), 1.0], [1.0, 1.0 + 0.05 * f64::from(k)]]).collect();
        let in_robot = |points: &[[f64; 2]]| -> Vec<Point2<f64>> {
            points.iter().map(|p| Point2::new(p[0] - pose.x, p[1] - pose.y)).collect()
        };
        let with_pillar: Vec<Point2<f64>> = in_robot(&[walls.clone(), pillar.clone()].concat());
        let room = closed_room_at(pose, &[]);
        let looks = |scans: usize, map: &MapSnapshot| {
            let mut explorer = explorer(config);
            for _ in 0..scans {
                explorer.grid.insert_scan_growing(pose, &with_pillar);
            }
            explorer.choose_next(10.0, map);
            explorer
        };

        let mut looking = looks(3, &room);
        assert_eq!(looking.ended(), None, "the pillar is looked at first");
        let Mode::Travel { path, target, .. } = &looking.mode else { panic!("{}", looking.mode_name()) };
        let (end, target) = (*path.last().unwrap(), *target);
        assert!((target - Point2::new(1.0, 1.0)).norm() < 0.1, "the look is at the pillar's nearest cell: {target}");
        let from_pillar = (end - target).norm();
        assert!(
            (from_pillar - config.look_distance).abs() <= config.face_goal_radius + config.grid_resolution,
            "the goal lies the look distance from it: {from_pillar:.2} m"
        );
        // Arrived, nothing new in the map: the place was looked at, the run ends.
        let mut arrived = looks(3, &room);
        let arrive = |explorer: &mut Explorer, time: f64, map: &dyn Fn(Pose2) -> MapSnapshot| {
            let Mode::Travel { path, next, .. } = &mut explorer.mode else { panic!("{}", explorer.mode_name()) };
            let end = *path.last().unwrap();
            *next = path.len() - 1;
            let at = Pose2::new(end.x, end.y, 0.0);
            explorer.progress_anchor = (end, time);
            explorer.step(time, false, &[], &map(at));
            end
        };
        arrive(&mut arrived, 20.0, &|at| closed_room_at(at, &[]));
        assert_eq!(arrived.ended(), Some(EndReason::AllChainsClosed));
        // Arrived, and the look made lines at it (two faces of a box): its far faces are looked
        // at from the other two thirds of the way round, each once, then the run ends.
        let faces = [(7, [1.0, 1.0, 1.3, 1.0], 10), (8, [1.0, 1.0, 1.0, 1.3], 10)];
        let boxed = |at: Pose2| closed_room_at(at, &faces);
        let first = arrive(&mut looking, 20.0, &boxed);
        let mut views = vec![first];
        for time in [30.0, 40.0] {
            let Mode::Travel { path, target: place, .. } = &looking.mode else { panic!("{}", looking.mode_name()) };
            assert_eq!(*place, target, "the same place");
            let end = *path.last().unwrap();
            let turn = (first - target).angle(&(end - target)).to_degrees();
            assert!((turn - 120.0).abs() < 30.0, "a view {turn:.0}° round from the first");
            views.push(arrive(&mut looking, time, &boxed));
        }
        assert!((views[1] - views[2]).norm() > config.look_distance, "two different far views: {views:?}");
        assert_eq!(looking.ended(), Some(EndReason::AllChainsClosed));

        // Hit once only (a person passing by, a mixed pixel): no look.
        assert_eq!(looks(1, &room).ended(), Some(EndReason::AllChainsClosed));
        // The map explains it: no look.
        let explained = closed_room_at(pose, &[(7, [1.0, 1.0, 1.3, 1.0], 50), (8, [1.0, 1.0, 1.0, 1.3], 50)]);
        assert_eq!(looks(3, &explained).ended(), Some(EndReason::AllChainsClosed));
        // Switched off: no look.
        let mut off = explorer(ExplorerConfig { unexplained_min_cells: 0, ..config });
        for _ in 0..3 {
            off.grid.insert_scan_growing(pose, &with_pillar);
        }
        off.choose_next(10.0, &room);
        assert_eq!(off.ended(), Some(EndReason::AllChainsClosed));
    }

    /// Every chain closed: with no young line the run ends at once; with a line seen once
    /// (a person seen by the last scan) the robot stands still until it is gone or the settle
    /// time is up, and not at a step whose scan created a line.
    #[test]
    fn every_chain_closed_with_a_young_line_left_settles_before_ending() {
        let config = ExplorerConfig::default();
        let room = closed_room(&[]);
        let closed = room.chains_with(&SideCoverage::default()).iter().all(|c| c.closed);
        assert!(closed, "the test room must be one closed chain");
        let mut explorer = explorer(config);
        explorer.choose_next(10.0, &room);
        assert_eq!(explorer.ended(), Some(EndReason::AllChainsClosed));

        let person = closed_room(&[(7, [0.0, 0.5, 0.3, 0.5], 1)]);
        let mut explorer = explorer_with_settle(config);
        let still = explorer.choose_next(10.0, &person);
        assert_eq!(explorer.mode_name(), "settling");
        assert!(still.v == 0.0 && still.omega == 0.0, "{still:?}");
        explorer.step(11.0, false, &[], &person);
        assert_eq!(explorer.mode_name(), "settling", "the young line is still there");
        // It was seen through and dropped: the run ends.
        explorer.step(11.1, false, &[], &room);
        assert_eq!(explorer.ended(), Some(EndReason::AllChainsClosed));

        // A line that stays young: the settle time is up, but the step's scan created one.
        let mut explorer = explorer_with_settle(config);
        explorer.choose_next(10.0, &person);
        let newer = closed_room(&[(7, [0.0, 0.5, 0.3, 0.5], 1), (8, [1.0, 0.5, 1.3, 0.5], 1)]);
        explorer.step(10.0 + config.settle_time + 0.1, false, &[], &newer);
        assert_eq!(explorer.mode_name(), "settling", "a line born at this step is judged by the next");
        explorer.step(10.0 + config.settle_time + 0.2, false, &[], &newer);
        assert_eq!(explorer.ended(), Some(EndReason::AllChainsClosed));
    }

    /// The end of a face seen from one side: a thin wall's tip is looked at from its unseen
    /// side; a thick wall's face whose other face runs on beyond the end (the wall goes on
    /// unseen) is approached beyond the end on the seen side, not across the wall.
    #[test]
    fn a_thick_walls_face_end_is_approached_on_its_seen_side_a_thin_tip_from_its_unseen_side() {
        let config = ExplorerConfig::default();
        let line = |id: u32, a: [f64; 2], b: [f64; 2]| {
            let (a, b) = (Point2::new(a[0], a[1]), Point2::new(b[0], b[1]));
            smartrob_slam::map::MapLine {
                id: smartrob_slam::map::LineId(id),
                line: smartrob_slam::Line::through(a, b).unwrap(),
                covariance: nalgebra::Matrix2::identity() * 1e-6,
                segment: Segment::new(a, b),
                observations: 50,
            }
        };
        // The face y = 0 from x = -3 to 0, seen from below; its end at x = 0 is open.
        let face = line(0, [-3.0, 0.0], [0.0, 0.0]);
        let end = OpenEnd { line: face.id, point: Point2::new(0.0, 0.0), outward: Vector2::new(1.0, 0.0) };
        let snapshot = |lines: Vec<smartrob_slam::map::MapLine>| {
            MapSnapshot::new(
                Pose2::new(-1.0, -1.0, 0.0),
                Matrix3::identity() * 1e-6,
                lines,
                vec![],
                ChainConfig::default(),
            )
        };
        let mut explorer = explorer(config);
        explorer.sides.record(&face, Point2::new(-1.0, -1.0), Point2::new(-3.0, 0.0), Point2::new(0.0, 0.0));

        let (tip, radius) = explorer.tip_goal(&snapshot(vec![face.clone()]), &end).expect("one side seen");
        assert!((tip - Point2::new(0.0, config.tip_goal_distance)).norm() < 1e-9, "a thin tip: {tip}");
        assert_eq!(radius, config.tip_goal_radius);

        // The other face 0.15 m above runs on to x = 5: a 0.15 m wall going on beyond the end.
        let thick = snapshot(vec![face.clone(), line(1, [-3.0, 0.15], [5.0, 0.15])]);
        let (goal, radius) = explorer.tip_goal(&thick, &end).expect("one side seen");
        let expected = Point2::new(config.goal_beyond_end, -config.face_goal_offset);
        assert!((goal - expected).norm() < 1e-9, "beyond the end on the seen side: {goal}");
        assert_eq!(radius, config.face_goal_radius);

        // The other face ends where this one does: the two faces of a door jamb, no wall goes on.
        let jamb = snapshot(vec![face.clone(), line(1, [-3.0, 0.15], [0.0, 0.15])]);
        let (tip, _) = explorer.tip_goal(&jamb, &end).expect("one side seen");
        assert!(tip.y > 0.0, "not a face whose wall goes on: {tip}");

        // The face is a jamb stub's, its far face unmapped; beyond a door 0.85 m wide the next
        // jamb's far face, 0.2 m across, passes beside the point beyond the end but not beside
        // the end: not this wall's other face (generated mixed 254).
        let door = snapshot(vec![face.clone(), line(1, [0.85, 0.2], [1.35, 0.2])]);
        let (tip, radius) = explorer.tip_goal(&door, &end).expect("one side seen");
        assert!((tip - Point2::new(0.0, config.tip_goal_distance)).norm() < 1e-9, "the stub's far side: {tip}");
        assert_eq!(radius, config.tip_goal_radius);

        // The face stops 0.36 m short of a wall across the way (a concave corner it has not been
        // seen into), its other face running on to that wall: the goal lies in front of the
        // unseen piece, short of the wall, not 0.6 m beyond the end on the wall's far side
        // (generated mixed 40).
        let wall_across = line(2, [0.36, -3.0], [0.36, 0.5]);
        let corner = snapshot(vec![face.clone(), line(1, [-3.0, 0.2], [0.36, 0.2]), wall_across]);
        let (goal, radius) = explorer.tip_goal(&corner, &end).expect("one side seen");
        assert!((goal - Point2::new(0.18, -config.face_goal_offset)).norm() < 1e-9, "short of the wall: {goal}");
        assert_eq!(radius, config.face_goal_radius);
        // A segment meeting the end itself (within 0.1 m) is the end's own corner, not in the way.
        let own_corner =
            snapshot(vec![face.clone(), line(1, [-3.0, 0.15], [5.0, 0.15]), line(2, [0.05, -1.0], [0.05, 0.1])]);
        let (goal, _) = explorer.tip_goal(&own_corner, &end).expect("one side seen");
        assert!((goal - Point2::new(config.goal_beyond_end, -config.face_goal_offset)).norm() < 1e-9, "{goal}");
    }

    /// In a gap 0.9 m wide, 0.37 m from one side and 0.53 m from the other, the near side lies
    /// within the front margin beside the 0.60 m body at every heading: the follower turns on
    /// the spot for a whole turn, then judges the front within the travel margin and drives on.
    #[test]
    fn off_centre_in_a_narrow_gap_a_whole_turn_on_the_spot_lets_it_drive_on() {
        let config = ExplorerConfig::default();
        let map = empty_map();
        let mut explorer = explorer(config);
        let gap: Vec<Point2<f64>> = (-20..=20)
            .flat_map(|i| {
                let x = f64::from(i) * 0.05;
                [Point2::new(x, 0.37), Point2::new(x, -0.53)]
            })
            .collect();
        let whole_turn = std::f64::consts::TAU / (config.max_turn_rate * config.turn_in_place_fraction);
        let mut drove_at = None;
        for k in 0..200 {
            let t = f64::from(k) * 0.1;
            let twist = explorer.step(t, false, &gap, &map);
            if twist.v > 0.0 {
                drove_at = Some(t);
                break;
            }
            assert!(twist.omega != 0.0 || k == 0, "turning on the spot at {t}: {twist:?}");
        }
        let t = drove_at.expect("it drives on after a whole turn");
        assert!(t > whole_turn && t < whole_turn + 1.0, "drove on at {t} s (a whole turn: {whole_turn:.1} s)");
    }

    /// An explorer whose progress clock starts at the settle test's time (no `stuck` end).
    fn explorer_with_settle(config: ExplorerConfig) -> Explorer {
        let mut e = explorer(config);
        e.progress_anchor = (Point2::origin(), 10.0);
        e
    }

    #[test]
    fn bump_backs_off_turns_away_and_resumes() {
        let map = empty_map();
        let mut explorer = explorer(ExplorerConfig::default());
        let points = wall_ahead();
        let before = explorer.step(0.0, false, &points, &map);
        assert_eq!(explorer.mode_name(), "following", "a wall 0.5 m ahead is joined at once");
        assert!(before.v >= 0.0);
        let bumped = explorer.step(0.1, true, &points, &map);
        assert_eq!(explorer.mode_name(), "backing off");
        assert!(bumped.v < 0.0 && bumped.omega == 0.0, "first it reverses: {bumped:?}");
        let turning = explorer.step(1.5, false, &points, &map);
        assert!(turning.v == 0.0 && turning.omega < 0.0, "then it turns away from the wall on its left: {turning:?}");
        explorer.step(2.0, false, &points, &map);
        assert_eq!(explorer.mode_name(), "following", "then it resumes what it was doing");
        assert_eq!(explorer.stats().bumps, 1);
    }

    #[test]
    fn a_thin_wall_seen_end_on_is_kept_clear_of_from_the_map() {
        // A zero-thickness wall from a tip 0.2 m ahead of the front face, within the body's
        // width, running away ahead-left: beams along it return nothing, so the scan is empty,
        // but the map has the wall from when it was seen from the side.
        let (tip, far) = (Point2::new(0.375, 0.15), Point2::new(0.375 + 1.0, 0.15 + 1.7));
        let line = smartrob_slam::Line::through(tip, far).unwrap();
        let along = |p: Point2<f64>| line.abscissa(p);
        let segment = if along(tip) <= along(far) { Segment::new(tip, far) } else { Segment::new(far, tip) };
        let wall = smartrob_slam::map::MapLine {
            id: smartrob_slam::map::LineId(0),
            line,
            covariance: nalgebra::Matrix2::identity() * 1e-6,
            segment,
            observations: 40,
        };
        let map = MapSnapshot::new(Pose2::IDENTITY, Matrix3::zeros(), vec![wall], Vec::new(), ChainConfig::default());
        let blind = ExplorerConfig { map_obstacle_range: 0.0, ..ExplorerConfig::default() };
        let unaware = explorer(blind).step(0.0, false, &[], &map);
        assert!(unaware.v >= 0.2, "with the scan alone it drives on towards the tip: {unaware:?}");
        let mut aware = explorer(ExplorerConfig::default());
        let twist = aware.step(0.0, false, &[], &map);
        assert_eq!(aware.mode_name(), "following", "the wall from the map is joined: {twist:?}");
        assert!(twist.v < 0.1, "it does not drive into the tip: {twist:?}");
        // A segment beyond the range changes nothing.
        let moved = |x: f64| Point2::new(x, 0.0);
        let away = smartrob_slam::map::MapLine {
            segment: Segment::new(moved(3.0), moved(3.0) + Vector2::new(0.0, 1.0)),
            line: smartrob_slam::Line::through(moved(3.0), moved(3.0) + Vector2::new(0.0, 1.0)).unwrap(),
            ..map.lines[0]
        };
        let far_map =
            MapSnapshot::new(Pose2::IDENTITY, Matrix3::zeros(), vec![away], Vec::new(), ChainConfig::default());
        let free = explorer(ExplorerConfig::default()).step(0.0, false, &[], &far_map);
        assert_eq!(free, unaware, "a wall 3 m away does not enter the controller");
    }

    #[test]
    fn bump_at_a_front_corner_backs_away_from_it() {
        // In a door: a thin wall's tip touches the front-left corner from the side (a wall runs
        // from it ahead to the left), and the other jamb lies beside the rear half, nearer the
        // rear face's band than the tip is to the front face's. Driving forward would push into
        // the tip (seen stuck in thin_offices' doors): the robot backs away from the contact.
        let map = empty_map();
        let mut explorer = explorer(ExplorerConfig::default());
        let mut points: Vec<Point2<f64>> =
            (0..20).map(|i| Point2::new(0.19, 0.31) + Vector2::new(0.18, 0.98) * (0.05 * f64::from(i))).collect();
        points.extend((0..10).map(|i| Point2::new(-0.17 - 0.05 * f64::from(i), -0.36)));
        let scan = ScanView::new(&points, &ExplorerConfig::default(), Side::Left, explorer.body);
        assert!(scan.rear_clearance < scan.front_clearance, "the clearances alone would say forward: {scan:?}");
        assert_eq!(scan.contact_ahead, Some(true));
        explorer.step(0.0, false, &points, &map);
        let bumped = explorer.step(0.1, true, &points, &map);
        assert_eq!(explorer.mode_name(), "backing off");
        assert!(bumped.v < 0.0, "away from the tip: {bumped:?}");
        // Pushed from behind (the nearest point is behind the axle): forward.
        let behind: Vec<Point2<f64>> = (-5..=5).map(|i| Point2::new(-0.18, 0.05 * f64::from(i))).collect();
        assert_eq!(
            ScanView::new(&behind, &ExplorerConfig::default(), Side::Left, explorer.body).contact_ahead,
            Some(false)
        );
        assert_eq!(ScanView::new(&[], &ExplorerConfig::default(), Side::Left, explorer.body).contact_ahead, None);
    }

    /// Stuck with an open end elsewhere (a free-standing wall across the room): the robot backs
    /// off and travels there, up to `stuck_recoveries` times, each time setting aside the end it
    /// was after; then the run ends `stuck`.
    #[test]
    fn stuck_with_an_open_end_elsewhere_backs_off_and_goes_there() {
        let map = closed_room(&[(7, [0.5, 1.2, 1.5, 1.2], 50)]);
        let config = ExplorerConfig::default();
        let mut stuck = explorer(config);
        let points = wall_ahead();
        let mut t = 0.0;
        while stuck.stats().stuck_recoveries == 0 && t < 2.0 * config.stuck_time {
            stuck.step(t, false, &points, &map);
            t += 0.1;
        }
        assert!(t > config.stuck_time && t < config.stuck_time + 1.0, "stuck after {t:.1} s");
        assert_eq!(stuck.stats().stuck_recoveries, 1);
        assert_eq!(stuck.mode_name(), "backing off");
        assert!(stuck.ended().is_none());
        assert!(stuck.goal().is_some(), "a path to the wall's open end waits after backing off");
        while stuck.ended().is_none() && t < 10.0 * config.stuck_time {
            stuck.step(t, false, &points, &map);
            t += 0.1;
        }
        assert_eq!(stuck.ended(), Some(EndReason::Stuck));
        assert!(stuck.stats().stuck_recoveries <= config.stuck_recoveries);
        let reasons: Vec<&str> = stuck.stats().blacklisted.iter().map(|b| b.reason.as_str()).collect();
        assert!(reasons.contains(&"stuck on the way to it"), "{reasons:?}");
        // With none allowed, the first time ends the run.
        let mut once = explorer(ExplorerConfig { stuck_recoveries: 0, ..config });
        let mut t = 0.0;
        while once.ended().is_none() && t < 2.0 * config.stuck_time {
            once.step(t, false, &points, &map);
            t += 0.1;
        }
        assert_eq!(once.ended(), Some(EndReason::Stuck));
        assert!(t < config.stuck_time + 1.0);
    }

    /// Wedged where the map is finished all the same (every chain closed, no open end): the run
    /// ends `all_chains_closed`, with or without a recovery first; with an unfinished or empty
    /// map it ends `stuck` (the tests above and below).
    #[test]
    fn stuck_once_the_map_is_finished_ends_with_every_chain_closed() {
        let map = closed_room(&[]);
        let config = ExplorerConfig::default();
        for recoveries in [0, config.stuck_recoveries] {
            let mut wedged = explorer(ExplorerConfig { stuck_recoveries: recoveries, ..config });
            let points = wall_ahead();
            let mut t = 0.0;
            while wedged.ended().is_none() && t < 10.0 * config.stuck_time {
                wedged.step(t, false, &points, &map);
                t += 0.1;
            }
            assert_eq!(wedged.ended(), Some(EndReason::AllChainsClosed), "{recoveries} recoveries allowed");
            assert!(t > config.stuck_time, "ended by the stuck rule, after {t:.1} s");
        }
    }

    #[test]
    fn no_progress_for_too_long_ends_stuck() {
        let map = empty_map();
        let config = ExplorerConfig::default();
        let mut explorer = explorer(config);
        let points = wall_ahead();
        let mut t = 0.0;
        while explorer.ended().is_none() && t < 2.0 * config.stuck_time {
            explorer.step(t, false, &points, &map);
            t += 0.1;
        }
        assert_eq!(explorer.ended(), Some(EndReason::Stuck), "the estimate never moved, so the run must end stuck");
        assert!(t > config.stuck_time);
    }

    /// Scan points: a wall 3 m ahead, and optionally something 0.25 m in front of the body (and
    /// the part of the wall it hides left out).
    fn scene(obstacle: bool) -> Vec<Point2<f64>> {
        let mut points: Vec<Point2<f64>> = (-60..=60).map(|i| Point2::new(3.175, f64::from(i) * 0.05)).collect();
        if obstacle {
            // It hides the wall behind it.
            points.retain(|p| p.y.abs() > 0.2 * 3.175 / 0.425 + 0.05);
            points.extend((-4..=4).map(|i| Point2::new(0.175 + 0.25, f64::from(i) * 0.05)));
        }
        points
    }

    /// A travel blocked by a known obstacle, its replans spent, follows the obstacle the first
    /// time; blocked again at the same place, the way ahead is closed to the planner and the
    /// robot goes elsewhere instead of following the same contour round again.
    #[test]
    fn a_travel_blocked_twice_at_the_same_place_closes_that_way_and_goes_elsewhere() {
        let pose = Pose2::new(-1.5, 0.0, 0.0);
        let here = Point2::new(pose.x, pose.y);
        // An open end 2.7 m off, beyond a known obstacle 0.5 m ahead of the body.
        let map = closed_room_at(pose, &[(7, [1.0, 1.0, 1.5, 1.0], 50)]);
        let config = ExplorerConfig::default();
        let mut e = explorer(config);
        // A known obstacle within the stop distance and its margin ahead of the body.
        let front = e.body.half_length + config.stop_distance;
        let points: Vec<Point2<f64>> = (-20..=20).map(|i| Point2::new(front, f64::from(i) * 0.05)).collect();
        e.grid.insert_scan_growing(pose, &points);
        // The room beyond it seen free from its middle (a ring 1.4 m round it).
        let middle = Pose2::new(0.5, 0.0, 0.0);
        let ring = circle(1.4, 72);
        e.grid.insert_scan_growing(middle, &ring);
        let target = Point2::new(1.0, 1.0);
        let travel_along = |path: Vec<Point2<f64>>| Mode::Travel {
            path,
            next: 0,
            target,
            started: 0.0,
            replans: config.travel_replans,
            look: false,
        };
        let travel = || travel_along(vec![Point2::new(-0.5, 0.1), Point2::new(1.2, 0.4)]);
        e.mode = travel();
        e.step(1.0, false, &points, &map);
        assert_eq!(e.mode_name(), "following", "the first time it follows what blocked it");
        assert_eq!(e.stats().ways_closed, 0);
        e.mode = travel();
        e.step(2.0, false, &points, &map);
        assert_eq!(e.stats().ways_closed, 1);
        assert_ne!(e.mode_name(), "following", "the second time it does not");
        // The way ahead is closed: the cells along the path beyond the body's front.
        let ahead = here + (Point2::new(-0.5, 0.1) - here).normalize() * (front + 0.2);
        assert_eq!(e.grid.cell(e.grid.cell_of(ahead).expect("in the grid")), crate::policy::grid::Cell::Occupied);
        // Blocked somewhere else, it follows again.
        let elsewhere = Pose2::new(-1.5, -0.9, 0.0);
        let map = closed_room_at(elsewhere, &[(7, [1.0, 1.0, 1.5, 1.0], 50)]);
        let mut other = explorer(config);
        other.grid.insert_scan_growing(pose, &points);
        other.blocked_travels.push(here);
        other.grid.insert_scan_growing(elsewhere, &points);
        other.mode = travel_along(vec![Point2::new(1.2, -0.5)]);
        other.step(1.0, false, &points, &map);
        assert_eq!(other.mode_name(), "following");
        assert_eq!(other.stats().ways_closed, 0);
    }

    /// Closed ways all round the robot, every open end behind them: rather than end the run,
    /// they are opened again, for good, and the ends tried again.
    #[test]
    fn closed_ways_are_opened_again_before_the_run_would_end() {
        let config = ExplorerConfig::default();
        let centre = Pose2::new(0.0, 0.0, 0.0);
        let map = closed_room_at(centre, &[(7, [1.0, 1.0, 1.5, 1.0], 50)]);
        let mut e = explorer(config);
        let walls = circle(1.8, 144);
        e.grid.insert_scan_growing(centre, &walls);
        let round = circle(0.6, 400);
        e.grid.close(&round);
        e.choose_next(0.0, &map);
        assert!(e.ended().is_none(), "{:?}", e.ended());
        assert_eq!(e.mode_name(), "travelling to an open end");
        assert!(e.ways_reopened);
        assert!(!e.grid.reopen(), "nothing is closed any more");
    }

    #[test]
    fn points_along_a_path_start_and_stop_at_the_arc_lengths_given() {
        let path = [Point2::new(1.0, 0.0), Point2::new(1.0, 2.0)];
        let points = along_path(Point2::origin(), &path, 0.5, 1.5, 0.25);
        let expected = [(0.5, 0.0), (0.75, 0.0), (1.0, 0.0), (1.0, 0.25), (1.0, 0.5)].map(|(x, y)| Point2::new(x, y));
        assert_eq!(points.len(), expected.len(), "{points:?}");
        for (p, q) in points.iter().zip(&expected) {
            assert!((p - q).norm() < 1e-12, "{p} against {q}");
        }
        // Beyond the path's end, nothing; an empty path, nothing.
        assert!(along_path(Point2::origin(), &path, 3.5, 4.0, 0.1).is_empty());
        assert!(along_path(Point2::origin(), &[], 0.0, 1.0, 0.1).is_empty());
    }

    #[test]
    fn something_new_in_the_way_makes_the_robot_wait_then_go_around() {
        let map = empty_map();
        let config = ExplorerConfig::default();
        let mut explorer = explorer(config);
        // Free space ahead enters the grid; then something appears in it.
        explorer.step(0.0, false, &scene(false), &map);
        assert_eq!(explorer.mode_name(), "finding a wall");
        explorer.step(0.1, false, &scene(true), &map);
        let stop = explorer.step(0.2, false, &scene(true), &map);
        assert_eq!(explorer.mode_name(), "waiting for the way to clear");
        assert_eq!(stop, Twist::default(), "it stands still");
        let still = explorer.step(0.2 + config.block_wait - 0.5, false, &scene(true), &map);
        assert_eq!(still, Twist::default());
        assert_eq!(explorer.mode_name(), "waiting for the way to clear");
        // It does not clear: go around it.
        let around = explorer.step(0.3 + config.block_wait, false, &scene(true), &map);
        assert_eq!(explorer.mode_name(), "following");
        assert!(around.omega != 0.0, "it turns to go around: {around:?}");

        // When it clears in time, the robot carries on with what it was doing.
        let mut explorer = self::explorer(config);
        explorer.step(0.0, false, &scene(false), &map);
        explorer.step(0.1, false, &scene(true), &map);
        explorer.step(0.2, false, &scene(true), &map);
        assert_eq!(explorer.mode_name(), "waiting for the way to clear");
        explorer.step(1.0, false, &scene(false), &map);
        assert_eq!(explorer.mode_name(), "following");

        // A wall that was there all along (seen occupied, not free) is followed at once.
        let mut explorer = self::explorer(config);
        explorer.step(0.0, false, &scene(true), &map);
        explorer.step(0.1, false, &scene(true), &map);
        explorer.step(0.2, false, &scene(true), &map);
        assert_eq!(explorer.mode_name(), "following");
    }

    /// At the start the robot stands still while its map fixes the heading worse than
    /// `still_heading_sigma`, for at most `still_time`; a map that fixes it well lets it drive
    /// off at once.
    #[test]
    fn the_robot_stands_still_at_the_start_until_the_map_fixes_its_heading() {
        // One wall 5 m ahead whose α is known to `sigma`.
        let wall = |sigma: f64| {
            let (a, b) = (Point2::new(5.0, -2.0), Point2::new(5.0, 2.0));
            let line = smartrob_slam::map::MapLine {
                id: smartrob_slam::map::LineId(0),
                line: smartrob_slam::Line::through(a, b).unwrap(),
                covariance: nalgebra::Matrix2::new(sigma * sigma, 0.0, 0.0, 1e-6),
                segment: Segment::new(a, b),
                observations: 1,
            };
            MapSnapshot::new(Pose2::IDENTITY, Matrix3::zeros(), vec![line], Vec::new(), ChainConfig::default())
        };
        let config = ExplorerConfig::default();
        let (vague, sharp) = (wall(4.0 * config.still_heading_sigma), wall(0.5 * config.still_heading_sigma));
        assert!(
            vague.heading_sigma() > config.still_heading_sigma && sharp.heading_sigma() < config.still_heading_sigma
        );
        assert_eq!(empty_map().heading_sigma(), f64::INFINITY);
        let starting = || Explorer::new(config, &RobotConfig::default());
        let mut standing = starting();
        for k in 0..20 {
            let t = 0.1 * f64::from(k);
            assert_eq!(standing.step(t, false, &[], &vague), Twist::default(), "at {t} s");
            assert_eq!(standing.mode_name(), "standing still");
        }
        let off = standing.step(config.still_time, false, &[], &vague);
        assert!(off.v > 0.0, "drives off at {} s: {off:?}", config.still_time);
        assert_eq!(standing.mode_name(), "finding a wall");
        // Once off, never standing again, even where the map's heading grows vague.
        let mut off_once = starting();
        assert!(off_once.step(0.0, false, &[], &sharp).v > 0.0, "a sharp map: off at once");
        assert!(off_once.step(0.1, false, &[], &vague).v > 0.0);
        // A bump ends the still start.
        let mut bumped = starting();
        bumped.step(0.0, false, &[], &vague);
        bumped.step(0.1, true, &[], &vague);
        assert_eq!(bumped.mode_name(), "backing off");
        let mut at_once = Explorer::new(ExplorerConfig { still_time: 0.0, ..config }, &RobotConfig::default());
        assert_eq!(at_once.mode_name(), "finding a wall");
        assert!(at_once.step(0.0, false, &[], &empty_map()).v > 0.0);
        // Two lines each known to σ: the heading to σ/√2.
        let sigma = 4.0 * config.still_heading_sigma;
        let mut two = vague.clone();
        two.lines.push(smartrob_slam::map::MapLine { id: smartrob_slam::map::LineId(1), ..vague.lines[0].clone() });
        let two = MapSnapshot::new(two.pose, two.covariance, two.lines, Vec::new(), ChainConfig::default());
        assert!((two.heading_sigma() - sigma / 2f64.sqrt()).abs() < 1e-12 * sigma);
    }

    /// A flat wall 0.7 m to the left, read at every 2° from 60° to 120° with the range noise's
    /// worst case: the reading 10° ahead of abeam 12 mm short, the nearest of all. Its own bearing
    /// would say the wall turns away by 10°; the readings within the band of it say abeam, and a
    /// leg as near elsewhere does not count with them.
    #[test]
    fn one_short_reading_beside_the_wall_does_not_turn_the_follower() {
        let config = ExplorerConfig::default();
        let body = Body { half_length: 0.175, half_width: 0.30 };
        let wall: Vec<Point2<f64>> = (30..=60)
            .map(|k| {
                let bearing = f64::from(2 * k).to_radians();
                let range = 0.7 / bearing.sin() - if 2 * k == 100 { 0.012 } else { 0.0 };
                Point2::new(range * bearing.cos(), range * bearing.sin())
            })
            .collect();
        let nearest_bearing = |band: f64| {
            let view = ScanView::new(&wall, &ExplorerConfig { nearest_band: band, ..config }, Side::Left, body);
            view.nearest_on_side.expect("a wall on the side").1.to_degrees()
        };
        assert!((nearest_bearing(0.0) - 100.0).abs() < 1e-9, "the single nearest reading: 10° ahead of abeam");
        assert!((nearest_bearing(config.nearest_band) - 90.0).abs() < 1.0, "{}", nearest_bearing(config.nearest_band));
        let mut explorer = explorer(config);
        let turn = explorer.follow(0.0, &ScanView::new(&wall, &config, Side::Left, body)).omega;
        assert!(turn.abs() < 0.05, "about straight on along the wall: {turn} rad/s");
        // A table leg ahead on the left, as near as the wall: not part of the wall's bearing.
        let mut cluttered = wall.clone();
        cluttered.push(Point2::new(0.6995 * 40f64.to_radians().cos(), 0.6995 * 40f64.to_radians().sin()));
        let view = ScanView::new(&cluttered, &config, Side::Left, body);
        let bearing = view.nearest_on_side.expect("a wall on the side").1.to_degrees();
        assert!((bearing - 90.0).abs() < 1.0, "the leg pulls the bearing to {bearing}°");
    }

    #[test]
    fn wall_following_keeps_to_the_middle_and_slows_down_in_a_narrow_place() {
        let config = ExplorerConfig::default();
        let body = Body { half_length: 0.175, half_width: 0.30 };
        // Walls on both sides, parallel to the robot, `left` and `right` metres away.
        let corridor = |left: f64, right: f64| -> Vec<Point2<f64>> {
            (-30..=30)
                .flat_map(|i| {
                    let x = f64::from(i) * 0.05;
                    [Point2::new(x, left), Point2::new(x, -right)]
                })
                .collect()
        };
        let wide = ScanView::new(&corridor(0.7, 2.0), &config, config.side, body);
        let narrow = ScanView::new(&corridor(0.45, 0.45), &config, config.side, body);
        assert!((narrow.width_across.unwrap() - 0.9).abs() < 1e-9);
        assert!(narrow.narrow_speed_fraction(&config, body) < 0.5);
        assert_eq!(wide.narrow_speed_fraction(&config, body), 1.0);
        let mut explorer = explorer(config);
        let (w, n) = (explorer.follow(0.0, &wide), explorer.follow(0.0, &narrow));
        assert!(w.omega.abs() < 1e-9, "at the follow distance in the open: straight on {w:?}");
        assert!(n.omega.abs() < 1e-9, "in the middle of a 0.9 m door: straight on, not towards a side {n:?}");
        assert!(n.v < 0.5 * w.v, "slower in the door: {n:?} vs {w:?}");
    }

    #[test]
    fn end_reasons_are_the_summary_names() {
        let names: Vec<String> =
            [EndReason::AllChainsClosed, EndReason::NoReachableOpenEnds, EndReason::Timeout, EndReason::Stuck]
                .iter()
                .map(|r| serde_json::to_string(r).unwrap())
                .collect();
        assert_eq!(names, ["\"all_chains_closed\"", "\"no_reachable_open_ends\"", "\"timeout\"", "\"stuck\""]);
        assert_eq!(EndReason::NoReachableOpenEnds.to_string(), "no_reachable_open_ends");
    }

    #[test]
    fn a_settings_file_sets_the_keys_it_names_and_keeps_the_defaults_of_the_others() {
        let default = ExplorerConfig::default();
        assert!(default.validate().is_ok(), "the defaults pass their own checks");
        let c = ExplorerConfig::from_toml("speed = 0.5\nside = \"Right\"\nmax_follow_length = 40\n").unwrap();
        assert_eq!(c.speed, 0.5);
        assert_eq!(c.side, Side::Right);
        assert_eq!(c.max_follow_length, 40.0, "an integer is read as a number of metres");
        assert_eq!(
            ExplorerConfig {
                speed: default.speed,
                side: default.side,
                max_follow_length: default.max_follow_length,
                ..c
            },
            default
        );
        assert_eq!(ExplorerConfig::from_toml("").unwrap(), default);
    }

    #[test]
    fn a_bad_settings_file_names_the_key_and_what_is_wrong() {
        let message = |text: &str| ExplorerConfig::from_toml(text).unwrap_err().to_string();
        assert!(message("sped = 0.5").contains("sped"), "unknown key: {}", message("sped = 0.5"));
        assert!(message("speed = \"fast\"").contains("speed"), "{}", message("speed = \"fast\""));
        assert!(message("speed = 0.0").contains("`speed` = 0: must be positive"), "{}", message("speed = 0.0"));
        assert!(message("stop_distance = -0.1").contains("`stop_distance` = -0.1: must not be negative"));
        assert!(message("speed = nan").contains("`speed` = NaN: must be finite"), "{}", message("speed = nan"));
        assert!(message("side = \"Up\"").contains("Up"), "{}", message("side = \"Up\""));
        assert!(message("speed = 0.4 0.5").contains("line 1"), "{}", message("speed = 0.4 0.5"));
    }
}
