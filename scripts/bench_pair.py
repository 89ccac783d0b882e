#!/usr/bin/env python3
"""Paired benchmark on a noisy two-core host (docs/BENCHMARKS.md, "Issue 13, ninth step").

Runs A and B at the same time, one on each core (taskset -c 0 / -c 1), swapping the cores every
round, and prints the ratio B/A of their throughputs per round and its median, so that the
host's slow minutes and the difference between the two cores fall on both sides of the ratio;
or, with `--same-core`, one after the other on core 0 (see below: the mode for ratios to LAMMPS). A and B are `arrest` binaries (each runs `arrest bench --threads
1` with the options given after `--`) or the word `lammps` (`lmp -in in.discs2d -var nsteps
100000`, throughput = 1024 × 10⁵ / loop time).

    scripts/bench_pair.py 6 /tmp/arrest-before target/release/arrest -- \
        --particles 1000 --aspect-ratio 3 --friction 0.4 --steps 4000 --repeat 5
    scripts/bench_pair.py 4 lammps target/release/arrest -- --steps 10000 --repeat 5
    scripts/bench_pair.py --cache-dir /tmp/bench 4 lammps target/release/arrest -- --steps 10000
    scripts/bench_pair.py --same-core 6 lammps target/release/arrest -- \
        --particles 1000 --aspect-ratio 3 --friction 0.4 --steps 4000 --repeat 5

`--same-core` runs A and B one after the other on core 0 instead (A B, then B A, …), the other
core idle: "LAMMPS run beside it on the same core" of issue 13. (Two-thread scaling:
scripts/bench_scaling.py.) Side by side, the two programs
slow each other (session 29: LAMMPS 5–9 M particle-steps/s beside arrest, 10 M alone), and by
different amounts, so the side-by-side ratio to LAMMPS is biased; use --same-core for it. Keep
LAMMPS at its reference length (--lammps-steps, default 100000): its throughput depends on the
run's length (13 M/s over 20 000 steps, 10 M/s over 10⁵ on the same core).

On a host whose cores change speed within seconds (session 29: one binary's rounds scattered
0.50–1.71) neither mode resolves a few per cent between two arrest binaries; time a change to
the core in one process with `arrest bench --ab` (feature `ab`, docs/BENCHMARKS.md "Issue 13,
thirteenth step").

The two packing caches (.arrest-cache-core0 and -core1) are in the working directory unless
`--cache-dir` (given before the rounds) names another.
"""
import argparse
import atexit
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

# The bench's command line and its JSON, written once (scripts/bench_scaling.py).
from bench_scaling import bench_command, parse_throughput

LAMMPS_INPUT = Path(__file__).resolve().parents[2] / "shared/bench/lammps/in.discs2d"
# LAMMPS writes its compressed packing (discs_phi0.84.data) into its working directory: a
# scratch directory, not the caller's (the repository).
LAMMPS_DIR = tempfile.mkdtemp(prefix="bench_pair-lammps-")
atexit.register(shutil.rmtree, LAMMPS_DIR, ignore_errors=True)


def command(what, core, bench_args, cache_dir, lammps_steps=100000):
    if what == "lammps":
        return ["taskset", "-c", str(core), "lmp", "-in", str(LAMMPS_INPUT), "-var", "nsteps",
                str(lammps_steps), "-log", "none"]
    # Each core its own packing cache, so that two runs never write one file.
    cache = str(Path(cache_dir) / f".arrest-cache-core{core}")
    return bench_command(what, 1, cache, bench_args, [core])


def throughput(what, out, lammps_steps=100000):
    """Million particle-steps per second."""
    if what == "lammps":
        loop = float(re.findall(r"Loop time of ([0-9.]+)", out)[-1])
        return 1024 * lammps_steps / loop / 1e6
    return parse_throughput(out)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("rounds", type=int)
    p.add_argument("a", help="an arrest binary, or 'lammps'")
    p.add_argument("b", help="an arrest binary, or 'lammps'")
    p.add_argument("--cache-dir", default=".",
                   help="where the two packing caches .arrest-cache-core0/1 live (default: here)")
    p.add_argument("--same-core", action="store_true",
                   help="run A and B one after the other on core 0 (A B, then B A, …) instead "
                        "of side by side on the two cores")
    p.add_argument("--lammps-steps", type=int, default=100000,
                   help="LAMMPS steps per run (default: the reference 100000; LAMMPS's "
                        "throughput depends on the run's length)")
    p.add_argument("bench_args", nargs="*", help="options of `arrest bench` (after --)")
    args = p.parse_args()
    if args.rounds < 1:
        sys.exit("rounds must be at least 1")
    if args.lammps_steps < 1:
        sys.exit("--lammps-steps must be at least 1")
    if args.same_core:
        same_core(args)
        return
    ratios = []
    for r in range(args.rounds):
        core_a, core_b = (0, 1) if r % 2 == 0 else (1, 0)
        procs = [
            subprocess.Popen(command(w, c, args.bench_args, args.cache_dir, args.lammps_steps),
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                             cwd=LAMMPS_DIR if w == "lammps" else None)
            for w, c in ((args.a, core_a), (args.b, core_b))
        ]
        outs = [proc.communicate()[0] for proc in procs]
        for proc, w in zip(procs, (args.a, args.b)):
            if proc.returncode != 0:
                sys.exit(f"{w} failed (exit {proc.returncode})")
        ta = throughput(args.a, outs[0], args.lammps_steps)
        tb = throughput(args.b, outs[1], args.lammps_steps)
        ratios.append(tb / ta)
        print(f"round {r}: A on core {core_a} {ta:.3f}, B on core {core_b} {tb:.3f} M/s; "
              f"B/A {tb / ta:.3f}", flush=True)
    spread = f", sd {statistics.stdev(ratios):.3f}" if len(ratios) > 1 else ""
    print(f"B/A median {statistics.median(ratios):.3f}, mean {statistics.mean(ratios):.3f}{spread}"
          f" over {len(ratios)} rounds")


def same_core(args):
    """A and B one after the other on core 0, the order swapped every round; B/A per round from
    the two consecutive runs, and the ratio of the two medians."""
    ratios, ta_all, tb_all = [], [], []
    for r in range(args.rounds):
        runs = [(0, args.a), (1, args.b)]
        # Keyed by side, not by name: A and B may be the same binary (a null comparison).
        got = {}
        for side, w in runs if r % 2 == 0 else runs[::-1]:
            out = subprocess.run(command(w, 0, args.bench_args, args.cache_dir, args.lammps_steps),
                                 capture_output=True, text=True,
                                 cwd=LAMMPS_DIR if w == "lammps" else None)
            if out.returncode != 0:
                sys.exit(f"{w} failed (exit {out.returncode})")
            got[side] = throughput(w, out.stdout, args.lammps_steps)
        ta, tb = got[0], got[1]
        ta_all.append(ta)
        tb_all.append(tb)
        ratios.append(tb / ta)
        print(f"round {r} (core 0, {'A B' if r % 2 == 0 else 'B A'}): A {ta:.3f}, B {tb:.3f} M/s; "
              f"B/A {tb / ta:.3f}", flush=True)
    spread = f", sd {statistics.stdev(ratios):.3f}" if len(ratios) > 1 else ""
    print(f"B/A median {statistics.median(ratios):.3f}, mean {statistics.mean(ratios):.3f}{spread}"
          f" over {len(ratios)} rounds; median B / median A "
          f"{statistics.median(tb_all) / statistics.median(ta_all):.3f}")


if __name__ == "__main__":
    main()
