//! Log throughput on the Intel Research Lab log (13,631 scans of 180 beams,
//! `shared/data/intel/intel.clf.gz`, read from outside the repository): reading and parsing
//! alone, and read → line extraction → EKF predict/update, in scans per second.
//!
//! `cargo bench -p smartrob-slam --bench log` runs the criterion groups (the whole log for
//! reading; a 1,000-scan prefix for the pipeline, both filters) and then times the pipeline
//! once over the whole log with each filter. Without `--bench` (`cargo test --benches`) each
//! criterion benchmark runs once and the whole-log timing is left out. Skips with a message when
//! the data are absent.

use criterion::{Criterion, Throughput};
use smartrob_slam::extraction::Extractor;
use smartrob_slam::filter::{FilterKind, Slam, SlamConfig};
use smartrob_slam::log::{open_log, LogOptions};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Scans of the pipeline prefix measured by criterion.
const PREFIX_SCANS: usize = 1_000;

fn intel_log() -> Option<PathBuf> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/intel/intel.clf.gz");
    path.is_file().then_some(path)
}

/// Reads and parses the whole log; returns the number of scans.
fn read_parse(path: &Path) -> usize {
    let reader = open_log(path, LogOptions::default()).expect("open the Intel log");
    let mut scans = 0;
    for record in reader {
        let record = record.expect("a well-formed Intel log");
        scans += black_box(&record.frame.scans.scans).len();
    }
    scans
}

/// Read → extract → predict/update over the first `limit` scans (all when `None`); returns
/// the number of scans and the final number of map lines.
fn pipeline(path: &Path, filter: FilterKind, limit: Option<usize>) -> (usize, usize) {
    pipeline_with_progress(path, filter, limit, &mut |_, _| {})
}

/// As [`pipeline`], calling `progress(scans, lines)` after every scan.
fn pipeline_with_progress(
    path: &Path,
    filter: FilterKind,
    limit: Option<usize>,
    progress: &mut dyn FnMut(usize, usize),
) -> (usize, usize) {
    let reader = open_log(path, LogOptions::default()).expect("open the Intel log");
    let mut extractor = Extractor::default();
    let mut slam = Slam::new(SlamConfig { filter, ..SlamConfig::default() });
    let mut scans = 0;
    for record in reader.take(limit.unwrap_or(usize::MAX)) {
        let record = record.expect("a well-formed Intel log");
        slam.predict(&record.frame.odometry);
        let extraction = extractor.extract(&record.frame.scans);
        black_box(slam.update(&extraction));
        scans += 1;
        progress(scans, slam.num_lines());
    }
    (scans, slam.num_lines())
}

fn main() {
    let Some(path) = intel_log() else {
        eprintln!("skipping the log benchmarks: shared/data/intel/intel.clf.gz is absent");
        return;
    };
    let benchmark_mode = std::env::args().any(|a| a == "--bench");
    let scans = read_parse(&path);

    let mut c = Criterion::default().sample_size(10).configure_from_args();
    {
        let mut group = c.benchmark_group("log");
        group.throughput(Throughput::Elements(scans as u64));
        group.bench_function("intel_read_parse", |b| b.iter(|| read_parse(&path)));
        group.throughput(Throughput::Elements(PREFIX_SCANS as u64));
        for (name, filter) in [("full", FilterKind::Full), ("simplified", FilterKind::Simplified)] {
            group.bench_function(format!("intel_read_extract_{name}_ekf_first_{PREFIX_SCANS}"), |b| {
                b.iter(|| pipeline(&path, filter, Some(PREFIX_SCANS)))
            });
        }
        group.finish();
    }
    c.final_summary();

    if benchmark_mode {
        // The simplified filter first: the full one slows down as the map grows (O(n²) per update).
        for filter in [FilterKind::Simplified, FilterKind::Full] {
            let clock = Instant::now();
            let mut report = |n: usize, lines: usize| {
                if n % 1000 == 0 {
                    let seconds = clock.elapsed().as_secs_f64();
                    println!(
                        "  {filter:?}: {n} scans in {seconds:.1} s ({:.0} scans/s so far), {lines} lines",
                        n as f64 / seconds
                    );
                }
            };
            let (n, lines) = pipeline_with_progress(&path, filter, None, &mut report);
            let seconds = clock.elapsed().as_secs_f64();
            println!(
                "whole Intel log, read + extract + {filter:?} EKF: {n} scans in {seconds:.2} s = {:.0} scans/s \
                 ({lines} map lines at the end)",
                n as f64 / seconds
            );
        }
    }
}
