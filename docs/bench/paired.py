#!/usr/bin/env python3
"""Paired whole-process timings: runs command A and command B in turn (A B A B ...), after one
warm-up run of each, and prints each one's median wall time and the median of the per-pair
ratios A/B. Pairing keeps a comparison valid while a shared machine's speed drifts.

    python3 docs/bench/paired.py -n 21 \
        --a 'target/release/smartrob explore worlds/lab_complex.toml --quiet --steps --out /tmp/a' \
        --b 'target/release/smartrob explore worlds/lab_complex.toml --quiet --out /tmp/b'

Without --b it times A alone. Each command is split as a shell splits words and run without a
shell, its output discarded; a command that exits with a code other than 0 or 1 (1: a run that
failed its own checks, still timed) stops the script.
"""

import argparse
import shlex
import statistics
import subprocess
import sys
import time


def wall(argv):
    start = time.perf_counter()
    code = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode
    elapsed = time.perf_counter() - start
    if code not in (0, 1):
        sys.exit(f"{shlex.join(argv)} exited with {code}")
    return elapsed


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-n", type=int, default=5, help="counted runs of each command (default 5)")
    parser.add_argument("--a", required=True, help="command A")
    parser.add_argument("--b", help="command B (optional)")
    args = parser.parse_args()
    commands = [shlex.split(args.a)] + ([shlex.split(args.b)] if args.b else [])
    for argv in commands:
        wall(argv)  # warm-up
    times = [[] for _ in commands]
    for _ in range(args.n):
        for k, argv in enumerate(commands):
            times[k].append(wall(argv))
    for name, t in zip("AB", times):
        print(f"{name} wall s: median {statistics.median(t):.4f} (min {min(t):.4f}, max {max(t):.4f}, {len(t)} runs)")
    if args.b:
        ratios = [a / b for a, b in zip(*times)]
        print(f"A/B wall: median {statistics.median(ratios):.4f} (min {min(ratios):.4f}, max {max(ratios):.4f})")


if __name__ == "__main__":
    main()
