//! The full and simplified EKF under the `lms200` preset, with and without the SLAM side's
//! compensation of the documented sensor errors ([`smartrob_explore::SensorCompensation`]):
//! NEES share inside the per-step 95% bounds, mean NEES, worst ATE, chains closed, ghosts.
//! Run: `cargo run --release -p smartrob-explore --example consistency -- [SEEDS] [WORLD…]`
//! (SEEDS: a count N for seeds 1–N, or a list like 5,15,16; default seeds 1–2 on the five
//! teaching worlds).

use smartrob_explore::{run_exploration, RunConfig};
use smartrob_sim::{Realism, SimConfig, World};
use smartrob_slam::filter::FilterKind;

fn main() {
    let mut args = std::env::args().skip(1);
    // SEEDS: a count N (seeds 1–N) or a comma-separated list.
    let seed_arg = args.next().unwrap_or_else(|| "2".to_string());
    let seed_list: Vec<u64> = if seed_arg.contains(',') {
        seed_arg.split(',').filter_map(|s| s.trim().parse().ok()).collect()
    } else {
        (1..=seed_arg.parse().unwrap_or(2)).collect()
    };
    let seeds = seed_list.len();
    let mut worlds: Vec<String> = args.collect();
    if worlds.is_empty() {
        worlds = ["lab_simple", "lab_complex", "two_rooms", "corridor_loop", "angled"].map(String::from).to_vec();
    }
    for filter in [FilterKind::Full, FilterKind::Simplified] {
        for compensate in [true, false] {
            for name in &worlds {
                let world = World::from_file(std::path::Path::new(&format!("worlds/{name}.toml"))).expect("world");
                let (mut inside, mut mean, mut ate, mut closed, mut ghosts, mut precision) =
                    (0.0, 0.0, 0.0f64, 0, 0, 1.0f64);
                for &seed in &seed_list {
                    let mut config = RunConfig::new(seed, filter);
                    config.sim = SimConfig::preset(Realism::Lms200);
                    config.compensate = compensate;
                    let run = run_exploration(&world, &config, &mut |_, _| {}).expect("run");
                    let v = run.verdict.as_ref().expect("verdict");
                    let nees = v.nees.as_ref().expect("nees");
                    inside += nees.fraction_inside;
                    mean += nees.mean;
                    ate = ate.max(v.ate_rmse.unwrap_or(f64::NAN));
                    closed += usize::from(run.ended.to_string() == "all_chains_closed");
                    ghosts += v.map.ghost_segments;
                    precision = precision.min(v.map.precision);
                }
                let n = seeds as f64;
                println!(
                    "{filter:10} compensate={compensate:5} {name:14} inside {:5.1}%  mean NEES {:8.1}  worst ATE {ate:.3}  closed {closed}/{seeds}  ghosts {ghosts}  min precision {precision:.3}",
                    100.0 * inside / n,
                    mean / n
                );
            }
        }
    }
}
