#!/usr/bin/env python3
"""Two-thread scaling on a noisy host (docs/BENCHMARKS.md, "Issue 13, eleventh step").

Alternates `arrest bench --threads 1` and `--threads 2` runs of one binary (both cores free,
the order swapped every round) and prints per round the ratio of the two-thread run's
throughput to the adjacent one-thread run's, and the median over the rounds. Options after
`--` go to `arrest bench`; `--cache DIR` (before `--`) names the bench's packing cache.

    scripts/bench_scaling.py 8 target/release/arrest -- \
        --particles 1000 --aspect-ratio 3 --friction 0.4 --steps 10000 --repeat 5

With `--pin`, the one-thread run is pinned to core 0 and the two-thread run to cores 0 and 1
(`taskset`), as `scripts/bench_pair.py --same-core` pins its runs (docs/BENCHMARKS.md, "Issue
13, fourteenth step").
"""
import argparse
import json
import statistics
import subprocess
import sys


def throughput(binary, threads, cache, bench_args, pin=False):
    """Million particle-steps per second (the bench's median); with `pin`, on cores
    0 … threads − 1."""
    cores = ["taskset", "-c", ",".join(str(c) for c in range(threads))] if pin else []
    out = subprocess.run(
        cores + [binary, "bench", "--threads", str(threads), "--cache", cache] + bench_args,
        capture_output=True, text=True, check=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])["particle_steps_per_sec"] / 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rounds", type=int)
    ap.add_argument("binary")
    ap.add_argument("--cache", default=".arrest-cache", help="packing cache of the bench")
    ap.add_argument("--pin", action="store_true",
                    help="pin the one-thread run to core 0 and the two-thread run to cores 0, 1")
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)
    a = ap.parse_args(argv[:cut])
    if a.rounds < 1:
        sys.exit("rounds must be at least 1")
    bench_args = argv[cut + 1:]
    ratios = []
    for r in range(a.rounds):
        order = (1, 2) if r % 2 == 0 else (2, 1)
        v = {t: throughput(a.binary, t, a.cache, bench_args, a.pin) for t in order}
        ratios.append(v[2] / v[1])
        print(f"round {r}: one thread {v[1]:.3f}, two {v[2]:.3f} M/s; scaling {ratios[-1]:.3f}",
              flush=True)
    sd = statistics.stdev(ratios) if len(ratios) > 1 else 0.0
    print(f"scaling median {statistics.median(ratios):.3f}, sd {sd:.3f} over {a.rounds} rounds")


if __name__ == "__main__":
    main()
