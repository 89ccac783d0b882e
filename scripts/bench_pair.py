#!/usr/bin/env python3
"""Paired benchmark on a noisy two-core host (docs/BENCHMARKS.md, "Issue 13, ninth step").

Runs A and B at the same time, one on each core (taskset -c 0 / -c 1), swapping the cores every
round, and prints the ratio B/A of their throughputs per round and its median: the host's slow
minutes and the difference between the two cores fall on both sides of the ratio, which
sequential runs cannot arrange. A and B are `arrest` binaries (each runs `arrest bench --threads
1` with the options given after `--`) or the word `lammps` (`lmp -in in.discs2d -var nsteps
100000`, throughput = 1024 × 10⁵ / loop time).

    scripts/bench_pair.py 6 /tmp/arrest-before target/release/arrest -- \
        --particles 1000 --aspect-ratio 3 --friction 0.4 --steps 4000 --repeat 5
    scripts/bench_pair.py 4 lammps target/release/arrest -- --steps 10000 --repeat 5
    scripts/bench_pair.py --cache-dir /tmp/bench 4 lammps target/release/arrest -- --steps 10000

On a host whose cores change speed within seconds (session 29: one binary's rounds scattered
0.50–1.71) these rounds cannot resolve a few per cent; time a change to the core in one process
with `arrest bench --ab` (feature `ab`, docs/BENCHMARKS.md "Issue 13, thirteenth step") and
keep this script for ratios to LAMMPS, which runs as another process anyway.

The two packing caches (.arrest-cache-core0 and -core1) are in the working directory unless
`--cache-dir` (given before the rounds) names another.
"""
import argparse
import json
import re
import statistics
import subprocess
import sys
from pathlib import Path

LAMMPS_INPUT = Path(__file__).resolve().parents[2] / "shared/bench/lammps/in.discs2d"


def command(what, core, bench_args, cache_dir):
    pin = ["taskset", "-c", str(core)]
    if what == "lammps":
        return pin + ["lmp", "-in", str(LAMMPS_INPUT), "-var", "nsteps", "100000", "-log", "none"]
    # Each core its own packing cache, so that two runs never write one file.
    cache = str(Path(cache_dir) / f".arrest-cache-core{core}")
    return pin + [what, "bench", "--threads", "1", "--cache", cache] + bench_args


def throughput(what, out):
    """Million particle-steps per second."""
    if what == "lammps":
        loop = float(re.findall(r"Loop time of ([0-9.]+)", out)[-1])
        return 1024 * 1e5 / loop / 1e6
    return json.loads(out.strip().splitlines()[-1])["particle_steps_per_sec"] / 1e6


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("rounds", type=int)
    p.add_argument("a", help="an arrest binary, or 'lammps'")
    p.add_argument("b", help="an arrest binary, or 'lammps'")
    p.add_argument("--cache-dir", default=".",
                   help="where the two packing caches .arrest-cache-core0/1 live (default: here)")
    p.add_argument("bench_args", nargs="*", help="options of `arrest bench` (after --)")
    args = p.parse_args()
    if args.rounds < 1:
        sys.exit("rounds must be at least 1")
    ratios = []
    for r in range(args.rounds):
        core_a, core_b = (0, 1) if r % 2 == 0 else (1, 0)
        procs = [
            subprocess.Popen(command(w, c, args.bench_args, args.cache_dir), stdout=subprocess.PIPE,
                             stderr=subprocess.DEVNULL, text=True)
            for w, c in ((args.a, core_a), (args.b, core_b))
        ]
        outs = [proc.communicate()[0] for proc in procs]
        for proc, w in zip(procs, (args.a, args.b)):
            if proc.returncode != 0:
                sys.exit(f"{w} failed (exit {proc.returncode})")
        ta, tb = throughput(args.a, outs[0]), throughput(args.b, outs[1])
        ratios.append(tb / ta)
        print(f"round {r}: A on core {core_a} {ta:.3f}, B on core {core_b} {tb:.3f} M/s; "
              f"B/A {tb / ta:.3f}", flush=True)
    spread = f", sd {statistics.stdev(ratios):.3f}" if len(ratios) > 1 else ""
    print(f"B/A median {statistics.median(ratios):.3f}, mean {statistics.mean(ratios):.3f}{spread}"
          f" over {len(ratios)} rounds")


if __name__ == "__main__":
    main()
