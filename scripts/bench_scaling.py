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

With `--ceiling`, each round instead runs a one-thread bench alone on core 0, two at once (one
on each core, separate processes) and one alone on core 1, and prints the sum of the two together
over the mean of the two alone: what the host gives two processes that share nothing, the bound
for the two-thread scaling (docs/BENCHMARKS.md, "Issue 13, sixteenth step"). The first run fills
the packing cache that the two simultaneous runs then only read.
"""
import argparse
import json
import statistics
import subprocess
import sys


def bench_command(binary, threads, cache, bench_args, cores=None):
    """The `arrest bench` command line, pinned to `cores` (a list) if given."""
    pin = ["taskset", "-c", ",".join(str(c) for c in cores)] if cores is not None else []
    return pin + [binary, "bench", "--threads", str(threads), "--cache", cache] + bench_args


def parse_throughput(stdout):
    """Million particle-steps per second (the bench's median) from its JSON output."""
    return json.loads(stdout.strip().splitlines()[-1])["particle_steps_per_sec"] / 1e6


def throughput(binary, threads, cache, bench_args, cores=None):
    """Million particle-steps per second (the bench's median), pinned to `cores` if given."""
    out = subprocess.run(bench_command(binary, threads, cache, bench_args, cores),
                         capture_output=True, text=True, check=True).stdout
    return parse_throughput(out)


def ceiling_round(binary, cache, bench_args):
    """One round of `--ceiling`: (alone on core 0, alone on core 1, together on 0, on 1)."""
    alone = lambda core: throughput(binary, 1, cache, bench_args, [core])
    a0 = alone(0)
    procs = [subprocess.Popen(bench_command(binary, 1, cache, bench_args, [core]),
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
             for core in (0, 1)]
    together = []
    for p in procs:
        out, _ = p.communicate()
        if p.returncode != 0:
            sys.exit(f"bench failed (exit {p.returncode})")
        together.append(parse_throughput(out))
    return a0, alone(1), together[0], together[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rounds", type=int)
    ap.add_argument("binary")
    ap.add_argument("--cache", default=".arrest-cache", help="packing cache of the bench")
    ap.add_argument("--pin", action="store_true",
                    help="pin the one-thread run to core 0 and the two-thread run to cores 0, 1")
    ap.add_argument("--ceiling", action="store_true",
                    help="measure the host's two-core ceiling with independent one-thread runs")
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)
    a = ap.parse_args(argv[:cut])
    if a.rounds < 1:
        sys.exit("rounds must be at least 1")
    bench_args = argv[cut + 1:]
    ratios = []
    if a.ceiling:
        for r in range(a.rounds):
            a0, a1, t0, t1 = ceiling_round(a.binary, a.cache, bench_args)
            ratios.append((t0 + t1) / (0.5 * (a0 + a1)))
            print(f"round {r}: alone {a0:.3f} {a1:.3f}, together {t0:.3f} {t1:.3f} M/s; "
                  f"ceiling {ratios[-1]:.3f}", flush=True)
        sd = statistics.stdev(ratios) if len(ratios) > 1 else 0.0
        print(f"ceiling median {statistics.median(ratios):.3f}, sd {sd:.3f} over {a.rounds} rounds")
        return
    for r in range(a.rounds):
        order = (1, 2) if r % 2 == 0 else (2, 1)
        # With --pin, t threads on cores 0 … t − 1.
        pin = lambda t: list(range(t)) if a.pin else None
        v = {t: throughput(a.binary, t, a.cache, bench_args, pin(t)) for t in order}
        ratios.append(v[2] / v[1])
        print(f"round {r}: one thread {v[1]:.3f}, two {v[2]:.3f} M/s; scaling {ratios[-1]:.3f}",
              flush=True)
    sd = statistics.stdev(ratios) if len(ratios) > 1 else 0.0
    print(f"scaling median {statistics.median(ratios):.3f}, sd {sd:.3f} over {a.rounds} rounds")


if __name__ == "__main__":
    main()
