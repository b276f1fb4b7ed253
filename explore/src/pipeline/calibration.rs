//! Online calibration of the range offsets between the scanners of a frame, a step any frame
//! source can use before extraction. Each LMS200 has its own systematic range error (up to
//! ±15 mm); with two scanners back to back, one scanner's walls then sit up to 30 mm from the
//! other's, the same in every scan, so neither a per-observation noise floor nor the filter can
//! explain it: the map's walls come out doubled by a few centimetres and a wall follower sees the
//! wall beside it in two pieces. Entry point: [`RangeOffsetCalibration`].
//!
//! After every update, each point that supports a matched segment is compared with the map line
//! it was fused into, at the updated pose: its radial residual `e / (n·u)` (its signed distance
//! `e` from the line over the cosine between the beam `u` and the line's normal `n`) is how much
//! farther than the wall its scanner read it. The mean residual of each scanner, less the mean over
//! the scanners, is that scanner's offset relative to the others (a common offset of all scanners
//! is unobservable: it scales the map and the pose alike, and stays). Each scanner's estimate moves
//! towards it by `gain` per update and is subtracted from its ranges before extraction.
//!
//! Before the first update the offsets are estimated from the first frame alone
//! ([`RangeOffsetCalibration::bootstrap`], the pipeline's first update), so that a robot at its
//! start pose maps its first lines from calibrated ranges. Learnt online only, the first seconds'
//! lines were built from the raw ranges while the estimate settled, and the pose absorbed the
//! difference: the whole map came out turned by about 0.2° (`smartrob explore
//! worlds/lab_complex.toml --seed 6`: ATE 0.010 m online only, 0.004 m with the bootstrap; over
//! the hand-drawn worlds' seeds 1–20 the median ATE halves and the mean NEES comes to about 3,
//! README "Realism presets"). A first frame with no wall seen by both scanners leaves the offsets
//! at zero, to be learnt online as before.

use nalgebra::{Point2, Vector2};
use smartrob_slam::features::Extraction;
use smartrob_slam::filter::{FilterKind, Slam, SlamConfig, UpdateReport};
use smartrob_slam::map::MapLine;
use smartrob_slam::{Pose2, ScanSet};

/// Residuals farther than this from the line (metres) are clutter, not range error.
const MAX_RESIDUAL: f64 = 0.10;
/// Beams closer to grazing than this |cos| to the line's normal are not used (their radial
/// residual amplifies the distance error).
const MIN_COS_INCIDENCE: f64 = 0.3;
/// Fewest residuals per scanner for an update of the estimate.
const MIN_RESIDUALS: usize = 8;
/// Most passes of [`RangeOffsetCalibration::bootstrap`].
pub const BOOTSTRAP_ITERATIONS: usize = 40;
/// [`RangeOffsetCalibration::bootstrap`] stops once no offset moves by more than this, metres.
pub const BOOTSTRAP_TOLERANCE: f64 = 5e-5;

/// The range offset of each scanner relative to the mean of all, learnt online.
#[derive(Debug, Clone, Default)]
pub struct RangeOffsetCalibration {
    /// Fraction of the measured offset taken per update (0 disables learning).
    gain: f64,
    /// Current estimate per scan index of a frame, metres (subtracted from that scan's ranges).
    offsets: Vec<f64>,
}

impl RangeOffsetCalibration {
    /// A calibration that learns with `gain` per update, from zero offsets.
    #[must_use]
    pub fn new(gain: f64) -> Self {
        RangeOffsetCalibration { gain, offsets: Vec::new() }
    }

    /// The current offsets, metres, per scan index (empty before the first update).
    #[must_use]
    pub fn offsets(&self) -> &[f64] {
        &self.offsets
    }

    /// `scans` with each scan's offset subtracted from its readings (no-return beams stay so).
    #[must_use]
    pub fn correct(&self, scans: &ScanSet) -> ScanSet {
        let mut out = scans.clone();
        for (scan, offset) in out.scans.iter_mut().zip(&self.offsets) {
            if *offset != 0.0 {
                for r in scan.ranges.iter_mut().flatten() {
                    *r -= offset;
                }
            }
        }
        out
    }

    /// Learns from one update: `scans` as given to the extractor, its `extraction`, the update's
    /// `report`, the map `lines` after it and the updated `pose`.
    pub fn learn(
        &mut self,
        scans: &ScanSet,
        extraction: &Extraction,
        report: &UpdateReport,
        lines: &[MapLine],
        pose: Pose2,
    ) {
        self.learn_with_gain(scans, extraction, report, lines, pose, (self.gain, false));
    }

    /// The offsets from one frame `scans` seen from the start pose, before any map: up to
    /// [`BOOTSTRAP_ITERATIONS`] times, the frame's ranges corrected by the current offsets are
    /// extracted (`extract`: scans to conditioned segments) and mapped into a scratch filter of
    /// `config` (lines created, then the same frame matched to them), and the offsets take the
    /// whole difference measured on the lines that more than one scanner sees (a line only one
    /// scanner sees was fitted to that scanner's points and shows no offset), until they move by
    /// less than [`BOOTSTRAP_TOLERANCE`]. Does nothing with a zero gain or a single scanner.
    pub fn bootstrap(
        &mut self,
        scans: &ScanSet,
        config: &SlamConfig,
        extract: &mut dyn FnMut(&ScanSet, &mut Extraction),
    ) {
        if self.gain <= 0.0 || scans.scans.len() < 2 {
            return;
        }
        let config = SlamConfig { filter: FilterKind::Full, ..*config };
        let mut extraction = Extraction::default();
        for _ in 0..BOOTSTRAP_ITERATIONS {
            let corrected = self.correct(scans);
            extract(&corrected, &mut extraction);
            let mut slam = Slam::new(config);
            slam.update(&extraction);
            let report = slam.update(&extraction);
            let before = self.offsets.clone();
            self.learn_with_gain(&corrected, &extraction, &report, &slam.lines(), Pose2::IDENTITY, (1.0, true));
            let moved =
                self.offsets.iter().zip(before.iter().chain(std::iter::repeat(&0.0))).map(|(a, b)| (a - b).abs());
            if moved.fold(0.0, f64::max) < BOOTSTRAP_TOLERANCE {
                break;
            }
        }
    }

    fn learn_with_gain(
        &mut self,
        scans: &ScanSet,
        extraction: &Extraction,
        report: &UpdateReport,
        lines: &[MapLine],
        pose: Pose2,
        (gain, shared_only): (f64, bool),
    ) {
        let n = scans.scans.len();
        if gain <= 0.0 || n < 2 {
            return;
        }
        self.offsets.resize(n, 0.0);
        // Each scanner's origin and forward direction in the robot frame: a point belongs to the
        // scanner whose forward half-plane holds it (fields of at most 180°, back to back).
        let sensors: Vec<(Point2<f64>, Vector2<f64>)> = scans
            .scans
            .iter()
            .map(|s| {
                let p = s.robot_from_sensor;
                (Point2::new(p.x, p.y), Vector2::new(p.phi.cos(), p.phi.sin()))
            })
            .collect();
        // The slot in `lines`, normal and r of the map line each segment was fused into (sines
        // computed once).
        let matched: Vec<Option<(usize, Vector2<f64>, f64)>> = (0..extraction.segments.len())
            .map(|i| {
                let id = report.observations.iter().find(|o| o.index == i)?.matched?;
                let j = lines.iter().position(|l| l.id == id)?;
                Some((j, lines[j].line.normal(), lines[j].line.r))
            })
            .collect();
        let owner = |p: &Point2<f64>| {
            let mut owners = sensors.iter().enumerate().filter(|(_, (o, d))| (p - o).dot(d) > 0.0);
            match (owners.next(), owners.next()) {
                (Some((k, (origin, _))), None) => Some((k, *origin)),
                _ => None,
            }
        };
        // With `shared_only`, the lines whose points come from more than one scanner (bit k:
        // scanner k): on a line only one scanner sees, that scanner's offset cannot show.
        let mut scanners_of_line = vec![0u64; if shared_only { lines.len() } else { 0 }];
        if shared_only {
            for (p, seg) in extraction.points.iter().zip(&extraction.point_segment) {
                if let (Some((j, ..)), Some((k, _))) = (seg.and_then(|i| matched.get(i).copied().flatten()), owner(p)) {
                    scanners_of_line[j] |= 1 << k.min(63);
                }
            }
        }
        let (s, c) = pose.phi.sin_cos();
        let mut sums = vec![(0.0, 0usize); n];
        // Online, every second point: enough for the means, at half the cost; every point for
        // the bootstrap's one frame.
        for (p, seg) in extraction.points.iter().zip(&extraction.point_segment).step_by(if shared_only { 1 } else { 2 })
        {
            let Some((j, normal, r)) = seg.and_then(|i| matched.get(i).copied().flatten()) else { continue };
            if shared_only && scanners_of_line[j].count_ones() < 2 {
                continue;
            }
            let Some((k, origin)) = owner(p) else { continue };
            let beam = p - origin;
            let Some(u) = beam.try_normalize(1e-9) else { continue };
            // The beam direction and the point in the map frame.
            let u_map = Vector2::new(c * u.x - s * u.y, s * u.x + c * u.y);
            let q = Vector2::new(c * p.x - s * p.y + pose.x, s * p.x + c * p.y + pose.y);
            let cos = normal.dot(&u_map);
            if cos.abs() < MIN_COS_INCIDENCE {
                continue;
            }
            let radial = (normal.dot(&q) - r) / cos;
            if radial.is_finite() && radial.abs() <= MAX_RESIDUAL {
                sums[k].0 += radial;
                sums[k].1 += 1;
            }
        }
        if sums.iter().any(|&(_, count)| count < MIN_RESIDUALS) {
            return;
        }
        let means: Vec<f64> = sums.iter().map(|&(sum, count)| sum / count as f64).collect();
        let common = means.iter().sum::<f64>() / n as f64;
        for (offset, mean) in self.offsets.iter_mut().zip(&means) {
            *offset += gain * (mean - common);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::pipeline::process::{FrameTruth, Pipeline};
    use crate::pipeline::record::Source;
    use crate::pipeline::run::SensorCompensation;
    use smartrob_sim::{Effect, Realism, SimConfig, Simulator, Switch, WheelCommand, World};
    use smartrob_slam::extraction::ExtractionConfig;
    use smartrob_slam::filter::SlamConfig;
    use smartrob_slam::Pose2;

    /// A 6 m × 4 m room with the robot in its middle, and the ideal sensor with only the range
    /// bias on.
    fn room_with_range_bias() -> (World, SimConfig) {
        let world = World::from_toml_str(
            "[robot]\nx = 3.0\ny = 2.0\n[[walls]]\npoints = [[0, 0], [6, 0], [6, 4], [0, 4]]\nclosed = true\n",
            "room.toml",
        )
        .expect("valid world");
        (world, SimConfig::preset(Realism::Ideal).with_effect(Effect::RangeBias, Switch::On))
    }

    /// A robot turning slowly in a 6 m × 4 m room with only the range bias on: the learnt offset
    /// between the front and the rear scanner comes within 3 mm of the drawn biases' difference
    /// (seeds whose two biases differ by 5–25 mm), and the common part is not learnt.
    #[test]
    fn learnt_offsets_match_the_drawn_bias_difference() {
        let (world, config) = room_with_range_bias();
        for seed in [2, 5, 16] {
            let mut sim = Simulator::new(&world, config, seed);
            let bias = sim.range_bias();
            let compensation = SensorCompensation::from_sim(&config);
            assert!(compensation.range_offset_gain > 0.0);
            let pipeline_config = compensation.pipeline(ExtractionConfig::default(), SlamConfig::default(), false);
            let source = Source::Simulated {
                seed,
                map_to_world: Pose2::IDENTITY,
                truth: crate::pipeline::record::ground_truth(&world),
                distance: 0.0,
            };
            let mut pipeline = Pipeline::new(pipeline_config, "room", source, None).expect("no steps file");
            let mut frame = sim.initial_frame();
            let separation = config.robot.wheel_separation;
            for _ in 0..300 {
                pipeline.process(&frame, FrameTruth { odometry: Pose2::IDENTITY, truth: None }).expect("no steps file");
                sim.set_command(WheelCommand::from_twist(0.0, 0.3, separation));
                frame = sim.step();
            }
            let offsets = pipeline.range_offsets();
            assert_eq!(offsets.len(), 2);
            let (learnt, drawn) = (offsets[0] - offsets[1], bias[0] - bias[1]);
            assert!((learnt - drawn).abs() < 0.003, "seed {seed}: learnt {learnt:.4} m, drawn {drawn:.4} m");
            assert!((offsets[0] + offsets[1]).abs() < 1e-9, "the common offset stays: {offsets:?}");
        }
    }

    /// The first frame alone, before any map, in a 6 m × 4 m room whose side walls both scanners
    /// see: over seeds 1–20 the bootstrap's offset between the front and the rear scanner is off
    /// the drawn biases' difference by less than a third of that difference (RMS; 3.0 mm against
    /// 13 mm when written), and by at most 8 mm in any seed (one frame's noise, and a line through
    /// both halves of a side wall takes part of their offset as a tilt).
    #[test]
    fn the_first_frame_gives_the_offsets_before_any_map() {
        let (world, config) = room_with_range_bias();
        let compensation = SensorCompensation::from_sim(&config);
        let pipeline_config = compensation.pipeline(ExtractionConfig::default(), SlamConfig::default(), false);
        let (mut error2, mut drawn2) = (0.0, 0.0);
        for seed in 1..=20 {
            let mut sim = Simulator::new(&world, config, seed);
            let bias = sim.range_bias();
            let frame = sim.initial_frame();
            let mut calibration = super::RangeOffsetCalibration::new(compensation.range_offset_gain);
            let mut extractor = smartrob_slam::extraction::Extractor::new(pipeline_config.extraction.clone());
            let conditioning = pipeline_config.conditioning;
            calibration.bootstrap(&frame.scans, &pipeline_config.slam, &mut |scans, extraction| {
                crate::pipeline::process::extract_conditioned(&mut extractor, conditioning, scans, extraction);
            });
            let offsets = calibration.offsets();
            assert_eq!(offsets.len(), 2, "seed {seed}");
            let (learnt, drawn) = (offsets[0] - offsets[1], bias[0] - bias[1]);
            assert!((learnt - drawn).abs() < 0.008, "seed {seed}: learnt {learnt:.4} m, drawn {drawn:.4} m");
            assert!((offsets[0] + offsets[1]).abs() < 1e-9, "the common offset stays: {offsets:?}");
            error2 += (learnt - drawn) * (learnt - drawn);
            drawn2 += drawn * drawn;
        }
        assert!(
            error2 < drawn2 / 9.0,
            "RMS error {:.4} m against RMS difference {:.4} m",
            (error2 / 20.0).sqrt(),
            (drawn2 / 20.0).sqrt()
        );
    }

    /// No range bias documented, nothing learnt: the ideal preset's runs stay bit for bit.
    #[test]
    fn no_calibration_without_a_documented_bias() {
        let c = SensorCompensation::from_sim(&SimConfig::preset(Realism::Ideal));
        assert_eq!(c, SensorCompensation::NONE);
        assert!(c.pipeline(ExtractionConfig::default(), SlamConfig::default(), false).range_calibration.is_none());
    }
}
