//! Which realism effects make the full EKF inconsistent: NEES share inside the 95% bounds with
//! every effect on, with each effect off alone, and with each on alone, on every bundled world
//! (seeds 1–2). Run: `cargo run --release -p smartrob-explore --example nees_effects`.
//!
//! Before the SLAM side compensated the documented errors (16 Dec 2026, 5 worlds × seeds 1–2):
//! lms200 1.4 % inside, mean NEES 958;
//! ideal 94.1 %, 3.6; every effect off alone stays near 1–2 % inside (NEES 930–1520) except
//! latency: off, 5.6 % inside and mean NEES 121. The scan latency against the odometry is the
//! main cause; the rest (sweep, systematic odometry, slip, range bias) share the remainder.
//!
//! With the compensation and the range-offset calibration (`-- 2 lab_simple two_rooms`): lms200
//! 39.2 % inside, mean NEES 16.4; only range bias 15.4, only incidence 11.7, only sweep 7.5, only
//! latency 4.2, ideal 3.7.
//!
//! With the extractor's incidence model in the compensation (17 Dec 2026, same arguments):
//! lms200 79.3 % inside, mean NEES 6.5; all but range bias 94.3 %, 3.7; only incidence 97.4 %,
//! 2.9; only range bias 38.7 %, 15.5; ideal 96.2 %, 3.4. The range bias common to both scanners
//! is the main cause left.
//! Arguments: `[SEEDS] [WORLD…]` (seeds 1–SEEDS).

use smartrob_explore::{run_exploration, RunConfig};
use smartrob_sim::{Effect, Realism, SimConfig, Switch, World};
use smartrob_slam::filter::FilterKind;

fn measure(label: &str, sim: SimConfig, worlds: &[String], seeds: u64) {
    let mut inside = 0.0;
    let mut mean = 0.0;
    let mut ate: f64 = 0.0;
    let mut n = 0.0;
    let mut closed = 0;
    for name in worlds {
        let world = World::from_file(std::path::Path::new(&format!("worlds/{name}.toml"))).expect("world");
        for seed in 1..=seeds {
            let mut config = RunConfig::new(seed, FilterKind::Full);
            config.sim = sim;
            let run = run_exploration(&world, &config, &mut |_, _| {}).expect("run");
            let v = run.verdict.as_ref().expect("verdict");
            let nees = v.nees.as_ref().expect("nees");
            inside += nees.fraction_inside;
            mean += nees.mean;
            ate = ate.max(v.ate_rmse.unwrap_or(f64::NAN));
            closed += usize::from(run.ended.to_string() == "all_chains_closed");
            n += 1.0;
        }
    }
    println!(
        "{label:32} inside {:5.1}%  mean NEES {:8.1}  worst ATE {ate:.3}  closed {closed}/{n}",
        100.0 * inside / n,
        mean / n
    );
}

fn main() {
    let mut args = std::env::args().skip(1);
    let seeds: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(2);
    let mut worlds: Vec<String> = args.collect();
    if worlds.is_empty() {
        worlds = ["lab_simple", "lab_complex", "two_rooms", "corridor_loop", "angled"].map(String::from).to_vec();
    }
    let m = |label: &str, sim: SimConfig| measure(label, sim, &worlds, seeds);
    m("lms200 (all on)", SimConfig::default());
    m("ideal", SimConfig::preset(Realism::Ideal));
    for e in Effect::ALL {
        m(&format!("all but {e}"), SimConfig::default().with_effect(e, Switch::Off));
    }
    for e in Effect::ALL {
        m(&format!("only {e}"), SimConfig::preset(Realism::Ideal).with_effect(e, Switch::On));
    }
}
