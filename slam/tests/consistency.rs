//! Consistency of the filters on a synthetic sequence (a robot looping among known walls, only
//! this crate's own types, no simulator): over 50 seeded runs the full EKF's mean pose NEES lies
//! inside the 95% χ² band, and the simplified EKF's figure is reported (it is optimistic: the
//! paper's simplified filter neglects every cross-covariance). A second test measures nearest
//! neighbour against JCBB on a harder sequence (more odometry noise, fewer scans), which is how
//! the default association was chosen.
//!
//! Run with `cargo test -p smartrob-slam --release --test consistency -- --nocapture` to see
//! the figures.

mod line_world;

use line_world::{observe, odometry, path, Scanner, World};
use rand::rngs::StdRng;
use rand::SeedableRng;
use smartrob_slam::association::chi2_quantile;
use smartrob_slam::filter::{Association, FilterKind, Slam, SlamConfig};
use smartrob_slam::map::{LineId, MapLine, SegmentExtent};
use smartrob_slam::sensor::OdometryNoiseModel;
use smartrob_slam::{wrap_angle, Pose2};
use statrs::distribution::{ChiSquared, ContinuousCDF};
use std::collections::HashMap;

const RUNS: u64 = 50;

/// A 10 m × 8 m room with two boxes; the robot starts at the world origin, so the map frame is
/// the world frame.
fn world() -> World {
    World::default()
        .rectangle((-2.0, -2.0), (8.0, 6.0))
        .rectangle((1.5, 1.2), (2.7, 2.6))
        .rectangle((6.4, 4.3), (7.2, 5.1))
}

/// The same room with clutter that makes association hard: a thin shelf (two parallel faces
/// 0.3 m apart) and two boxes whose south faces are collinear with a 0.8 m gap.
fn cluttered_world() -> World {
    world().rectangle((2.0, -1.3), (4.5, -1.0)).rectangle((-1.5, 4.6), (-0.5, 5.0)).rectangle((0.3, 4.6), (1.3, 5.0))
}

fn waypoints() -> Vec<Pose2> {
    vec![
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(4.0, 0.0, 0.0),
        Pose2::new(5.5, 2.0, 1.57),
        Pose2::new(4.0, 4.0, 3.1),
        Pose2::new(0.0, 4.0, 3.1),
        Pose2::new(-1.0, 2.0, -1.57),
        Pose2::new(0.0, 0.0, 0.0),
    ]
}

#[derive(Debug, Default)]
struct RunStats {
    /// NEES of the pose at every step after the first.
    nees: Vec<f64>,
    /// Matched observations whose map line was created from (or merged from) another wall.
    wrong: usize,
    matched: usize,
    lines: usize,
    /// Map lines at the end that overlap an older line of the same wall (ghost walls).
    ghosts: usize,
}

/// One run: drive the loop, update every `every` steps, and score against the truth.
fn run(config: SlamConfig, world: &World, seed: u64, noise_scale: f64, every: usize) -> RunStats {
    let mut rng = StdRng::seed_from_u64(seed);
    let truth = path(&waypoints(), 0.2, 0.15);
    let base = OdometryNoiseModel::default();
    let model = OdometryNoiseModel {
        sigma_per_metre: base.sigma_per_metre * noise_scale,
        sigma_turn_per_metre: base.sigma_turn_per_metre * noise_scale,
        sigma_per_radian: base.sigma_per_radian * noise_scale,
        sigma_floor: base.sigma_floor,
    };
    let scanner = Scanner::default();
    let mut slam = Slam::new(config);
    let mut source: HashMap<LineId, usize> = HashMap::new();
    let mut stats = RunStats::default();
    for (k, w) in truth.windows(2).enumerate() {
        slam.predict(&odometry(w[0].between(w[1]), &model, &mut rng));
        if k % every == 0 {
            let seen = observe(world, w[1], &scanner, &mut rng);
            let report = slam.update(&seen.extraction);
            for o in &report.observations {
                let wall = seen.sources[o.index];
                if let Some(id) = o.created {
                    source.insert(id, wall);
                }
                if let Some(id) = o.matched {
                    stats.matched += 1;
                    if source.get(&id) != Some(&wall) {
                        stats.wrong += 1;
                    }
                }
            }
        }
        let pose = slam.pose();
        let e = nalgebra::Vector3::new(w[1].x - pose.x, w[1].y - pose.y, wrap_angle(w[1].phi - pose.phi));
        let p = slam.pose_covariance();
        let nees = p.cholesky().map(|c| e.dot(&c.solve(&e))).unwrap_or(f64::INFINITY);
        stats.nees.push(nees);
    }
    stats.lines = slam.lines().len();
    // A ghost: a line whose extent overlaps that of an older line from the same wall.
    let lines = slam.lines();
    stats.ghosts = lines
        .iter()
        .enumerate()
        .filter(|(k, l)| {
            lines[..*k].iter().any(|older| {
                source.contains_key(&older.id) && source.get(&older.id) == source.get(&l.id) && {
                    let extent = |m: &MapLine| SegmentExtent::of_points(older.line, m.segment[0], m.segment[1]);
                    extent(older).gap(extent(l)) < 0.0
                }
            })
        })
        .count();
    stats
}

struct Summary {
    /// Mean over steps of the mean-over-runs NEES.
    mean_nees: f64,
    /// Fraction of steps whose mean-over-runs NEES lies inside the band.
    inside: f64,
    band: (f64, f64),
    wrong: usize,
    matched: usize,
    mean_lines: f64,
    ghosts: usize,
}

fn summarise(config: SlamConfig, world: &World, noise_scale: f64, every: usize) -> Summary {
    let runs: Vec<RunStats> = (0..RUNS).map(|seed| run(config, world, seed, noise_scale, every)).collect();
    let steps = runs[0].nees.len();
    let n = RUNS as f64;
    let band = (chi2_quantile(3 * RUNS as usize, 0.025) / n, chi2_quantile(3 * RUNS as usize, 0.975) / n);
    let per_step: Vec<f64> = (0..steps).map(|k| runs.iter().map(|r| r.nees[k]).sum::<f64>() / n).collect();
    let inside = per_step.iter().filter(|v| **v >= band.0 && **v <= band.1).count() as f64 / steps as f64;
    Summary {
        mean_nees: per_step.iter().sum::<f64>() / steps as f64,
        inside,
        band,
        wrong: runs.iter().map(|r| r.wrong).sum(),
        matched: runs.iter().map(|r| r.matched).sum(),
        mean_lines: runs.iter().map(|r| r.lines as f64).sum::<f64>() / n,
        ghosts: runs.iter().map(|r| r.ghosts).sum(),
    }
}

fn config(filter: FilterKind, association: Association) -> SlamConfig {
    SlamConfig { filter, association, ..SlamConfig::default() }
}

#[test]
fn chi2_quantiles_agree_with_statrs() {
    for dof in [1usize, 2, 3, 6, 20, 150] {
        let dist = ChiSquared::new(dof as f64).unwrap();
        for p in [0.025, 0.5, 0.95, 0.975, 0.99, 0.9999] {
            let ours = chi2_quantile(dof, p);
            let theirs = dist.inverse_cdf(p);
            assert!(
                (ours - theirs).abs() <= 1e-6 * theirs.max(1.0),
                "χ²({dof}) quantile at {p}: ours {ours}, statrs {theirs}"
            );
        }
    }
}

#[test]
fn full_ekf_pose_nees_is_inside_the_95_percent_band() {
    let world = world();
    let full = summarise(config(FilterKind::Full, Association::Jcbb), &world, 1.0, 1);
    let simplified = summarise(config(FilterKind::Simplified, Association::Jcbb), &world, 1.0, 1);
    for (name, s) in [("full", &full), ("simplified", &simplified)] {
        println!(
            "{name:>10}: mean pose NEES {:.2} (95% band over {RUNS} runs [{:.2}, {:.2}], 3 dof), \
             steps inside the band {:.0}%, wrong pairings {}/{}, lines {:.1} (12 walls), ghosts {}",
            s.mean_nees,
            s.band.0,
            s.band.1,
            100.0 * s.inside,
            s.wrong,
            s.matched,
            s.mean_lines,
            s.ghosts
        );
    }
    assert!(
        full.mean_nees >= full.band.0 && full.mean_nees <= full.band.1,
        "full EKF mean pose NEES {:.2} outside the 95% band [{:.2}, {:.2}]",
        full.mean_nees,
        full.band.0,
        full.band.1
    );
    assert!(full.inside >= 0.8, "full EKF: only {:.0}% of the steps inside the band", 100.0 * full.inside);
    assert!(
        simplified.mean_nees > full.band.1,
        "the simplified EKF was expected to be optimistic, its mean NEES is {:.2}",
        simplified.mean_nees
    );
}

#[test]
fn jcbb_pairs_no_worse_than_nearest_neighbour_on_a_hard_sequence() {
    // Clutter, six times the odometry noise and one scan every sixth step (1.2 m apart).
    let world = cluttered_world();
    let nn = summarise(config(FilterKind::Full, Association::NearestNeighbour), &world, 6.0, 6);
    let jcbb = summarise(config(FilterKind::Full, Association::Jcbb), &world, 6.0, 6);
    for (name, s) in [("nn", &nn), ("jcbb", &jcbb)] {
        println!(
            "{name:>10}: wrong pairings {}/{} ({:.2}%), mean pose NEES {:.2}, lines {:.1} (24 walls)",
            s.wrong,
            s.matched,
            100.0 * s.wrong as f64 / s.matched.max(1) as f64,
            s.mean_nees,
            s.mean_lines
        );
    }
    assert!(jcbb.wrong <= nn.wrong, "JCBB made {} wrong pairings, NN {}", jcbb.wrong, nn.wrong);
}

#[test]
fn simplified_filter_leaves_ghost_walls() {
    // Three times the odometry noise: the simplified filter's overconfidence makes true
    // re-observations fail the gate, and each failure leaves a duplicate wall.
    let world = world();
    let full = summarise(config(FilterKind::Full, Association::Jcbb), &world, 3.0, 1);
    let simplified = summarise(config(FilterKind::Simplified, Association::Jcbb), &world, 3.0, 1);
    for (name, s) in [("full", &full), ("simplified", &simplified)] {
        println!(
            "{name:>10}: ghost walls {} over {RUNS} runs, mean pose NEES {:.2}, wrong pairings {}/{}",
            s.ghosts, s.mean_nees, s.wrong, s.matched
        );
    }
    assert!(simplified.ghosts > full.ghosts, "ghost walls: simplified {}, full {}", simplified.ghosts, full.ghosts);
}
