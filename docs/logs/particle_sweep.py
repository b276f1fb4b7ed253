#!/usr/bin/env python3
"""The particle filter's error and speed against its particle count on the Intel log.

Runs `smartrob slam intel.clf.gz --filter particle --particles N --seed S` for every count and
seed, scores each run with `smartrob relations`, and writes beside this script:
- particles.tsv: one row per run (log, particles, seed, scans/s, translational error, lines);
- particles.svg: mean translational error (each seed as a dot) and median scans/s per count.

    python3 docs/logs/particle_sweep.py [--smartrob target/release/smartrob] [--data ../shared/data]
    python3 docs/logs/particle_sweep.py --plot-only     # redraw particles.svg from particles.tsv

Only the standard library; the whole sweep (10, 30, 100 particles at seeds 1-4, 300 at seeds
1-2) takes about 10 minutes on one core.
"""

import argparse
import math
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SWEEP = [(10, [1, 2, 3, 4]), (30, [1, 2, 3, 4]), (100, [1, 2, 3, 4]), (300, [1, 2])]


def run_one(smartrob, data, log, particles, seed, scratch):
    out = Path(scratch) / f"{log}-n{particles}-s{seed}"
    clf = Path(data) / log / f"{log}.clf.gz"
    rel = Path(data) / log / f"{log}.relations"
    run = subprocess.run(
        [smartrob, "slam", str(clf), "--filter", "particle", "--particles", str(particles),
         "--seed", str(seed), "--quiet", "--out", str(out)],
        capture_output=True, text=True, check=True)
    rate = float(re.search(r"\((\d+) scans/s", run.stdout + run.stderr).group(1))
    lines = int(re.search(r"(\d+) lines", run.stdout + run.stderr).group(1))
    score = subprocess.run([smartrob, "relations", str(out), str(rel)], capture_output=True, text=True, check=True)
    error = float(re.search(r"translational ([0-9.]+)", score.stdout + score.stderr).group(1))
    return rate, error, lines


def sweep(smartrob, data):
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for particles, seeds in SWEEP:
            for seed in seeds:
                rate, error, lines = run_one(smartrob, data, "intel", particles, seed, scratch)
                print(f"intel n={particles} seed={seed}: {error:.3f} m, {rate:.0f} scans/s, {lines} lines", flush=True)
                rows.append(("intel", particles, seed, rate, error, lines))
    with open(HERE / "particles.tsv", "w") as f:
        f.write("log\tparticles\tseed\tscans_per_s\ttranslational_m\tlines\n")
        for r in rows:
            f.write("\t".join(str(v) for v in r) + "\n")


def read_rows():
    rows = []
    with open(HERE / "particles.tsv") as f:
        next(f)
        for line in f:
            log, n, seed, rate, error, lines = line.split("\t")
            rows.append((log, int(n), int(seed), float(rate), float(error), int(lines)))
    return rows


def plot(rows):
    """Two panels side by side, log-scaled particle axis: error (m) and speed (scans/s)."""
    counts = sorted({r[1] for r in rows})
    w, h, pad = 360, 260, 50
    lx = lambda n, x0: x0 + pad + (math.log10(n) - 1) / (math.log10(300) - 1) * (w - 2 * pad)
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{2 * w}" height="{h + 30}" '
             'font-family="sans-serif" font-size="12">', '<rect width="100%" height="100%" fill="white"/>']

    def panel(x0, title, values, top, fmt, log_y):
        ly = (lambda v: h - pad - (math.log10(v) - math.log10(top[0])) / (math.log10(top[1]) - math.log10(top[0])) * (h - 2 * pad)) \
            if log_y else (lambda v: h - pad - v / top[1] * (h - 2 * pad))
        parts.append(f'<text x="{x0 + w / 2}" y="20" text-anchor="middle" font-size="14">{title}</text>')
        parts.append(f'<line x1="{x0 + pad}" y1="{h - pad}" x2="{x0 + w - pad}" y2="{h - pad}" stroke="black"/>')
        parts.append(f'<line x1="{x0 + pad}" y1="{pad}" x2="{x0 + pad}" y2="{h - pad}" stroke="black"/>')
        for n in counts:
            parts.append(f'<text x="{lx(n, x0)}" y="{h - pad + 16}" text-anchor="middle">{n}</text>')
        parts.append(f'<text x="{x0 + w / 2}" y="{h - 12}" text-anchor="middle">particles</text>')
        for t in top[2]:
            parts.append(f'<text x="{x0 + pad - 6}" y="{ly(t) + 4}" text-anchor="end">{fmt(t)}</text>')
            parts.append(f'<line x1="{x0 + pad}" y1="{ly(t)}" x2="{x0 + w - pad}" y2="{ly(t)}" stroke="#ddd"/>')
        line = " ".join(f"{lx(n, x0):.1f},{ly(values[n][0]):.1f}" for n in counts)
        parts.append(f'<polyline points="{line}" fill="none" stroke="#0072B2" stroke-width="2"/>')
        for n in counts:
            for v in values[n][1]:
                parts.append(f'<circle cx="{lx(n, x0):.1f}" cy="{ly(v):.1f}" r="3" fill="#E69F00"/>')
            parts.append(f'<circle cx="{lx(n, x0):.1f}" cy="{ly(values[n][0]):.1f}" r="4" fill="#0072B2"/>')

    err = {n: (statistics.mean(r[4] for r in rows if r[1] == n), [r[4] for r in rows if r[1] == n]) for n in counts}
    rate = {n: (statistics.median(r[3] for r in rows if r[1] == n), [r[3] for r in rows if r[1] == n]) for n in counts}
    top_err = max(max(v[1]) for v in err.values())
    ticks = [t for t in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0) if t <= top_err * 1.1]
    panel(0, "Intel: translational error (m), mean and seeds", err, (0, top_err * 1.1, [0.0] + ticks),
          lambda t: f"{t:.1f}", False)
    panel(w, "Intel: scans per second (median)", rate, (50, 10000, [100, 200, 1000, 10000]),
          lambda t: f"{t:,.0f}", True)
    parts.append("</svg>")
    (HERE / "particles.svg").write_text("\n".join(parts) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--smartrob", default="target/release/smartrob")
    ap.add_argument("--data", default="../shared/data")
    ap.add_argument("--plot-only", action="store_true")
    a = ap.parse_args()
    if not a.plot_only:
        if not (Path(a.data) / "intel" / "intel.clf.gz").exists():
            sys.exit(f"{a.data}/intel/intel.clf.gz is absent")
        sweep(a.smartrob, a.data)
    plot(read_rows())
    print(f"wrote {HERE / 'particles.tsv'} and {HERE / 'particles.svg'}")


if __name__ == "__main__":
    main()
