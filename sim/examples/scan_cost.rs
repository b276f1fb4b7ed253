//! The cost of one frame's scan pair under each realism preset (and, with `--effects`, each
//! effect alone on the ideal model), from a robot that drives and turns, as in the
//! `realism_scan_pair` bench: the best of `REPS` (default 7) timings of `ITERS` (default 5000)
//! frames, and the ratio to the ideal model.
//!
//! ```sh
//! cargo run --release -p smartrob-sim --example scan_cost -- lab_complex angled --effects
//! ```
//!
//! Wall time on a shared machine is noisy; instruction counts are not. Under valgrind, one
//! configuration at a time, with the frames alone counted:
//!
//! ```sh
//! cargo build --release -p smartrob-sim --example scan_cost
//! ONLY=lms200 ITERS=1000 REPS=1 valgrind --tool=callgrind --toggle-collect='*frame_scans*' \
//!     target/release/examples/scan_cost lab_complex
//! ```
//!
//! (the total it reports, divided by `ITERS` + 5 — the five frames of the warm-up drive count
//! too — is the instructions per frame).

use smartrob_sim::{Effect, Realism, SimConfig, Simulator, Switch, WheelCommand, World};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

fn env_count(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let effects = args.iter().any(|a| a == "--effects");
    let mut worlds: Vec<&str> = args.iter().filter(|a| !a.starts_with("--")).map(String::as_str).collect();
    if worlds.is_empty() {
        worlds = vec!["lab_simple", "lab_complex", "corridor_loop", "two_rooms", "angled"];
    }
    let (iters, reps) = (env_count("ITERS", 5000).max(1), env_count("REPS", 7).max(1));
    let only = std::env::var("ONLY").ok();
    let mut configs: Vec<(String, SimConfig)> =
        Realism::ALL.iter().map(|&r| (r.to_string(), SimConfig::preset(r))).collect();
    if effects {
        configs.extend(
            Effect::ALL.iter().map(|&e| (e.to_string(), SimConfig::preset(Realism::Ideal).with_effect(e, Switch::On))),
        );
    }
    for name in worlds {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds").join(format!("{name}.toml"));
        let world = match World::from_file(&path) {
            Ok(w) => w,
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(2);
            }
        };
        let mut ideal = None;
        for (label, config) in &configs {
            if only.as_deref().is_some_and(|o| o != label) {
                continue;
            }
            let mut sim = Simulator::new(&world, *config, 1);
            sim.set_command(WheelCommand { left: 0.2, right: 0.4 });
            for _ in 0..5 {
                sim.step();
            }
            let mut best = f64::INFINITY;
            for _ in 0..reps {
                let start = Instant::now();
                for _ in 0..iters {
                    black_box(sim.frame_scans());
                }
                best = best.min(start.elapsed().as_secs_f64() / iters as f64);
            }
            let base = *ideal.get_or_insert(best);
            println!(
                "{name:>14} {label:>20}: {:6.2} µs per scan pair, {:.2}× the ideal model",
                best * 1e6,
                best / base
            );
        }
    }
}
