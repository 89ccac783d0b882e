"""Observables of an A/B of two sides (run.sh; run directories SIDE-muX-sY): means over
accumulated strain 20–40 ± block error (10 blocks) per run, then per side and μp the mean over
seeds ± its standard error, and the difference of the two sides in units of its standard error.
usage: python3 stats.py OUTDIR [SIDE_A SIDE_B]  (default: the skin A/B's skin0.1 skin0.03)"""
import csv
import math
import os
import statistics
import sys

KEYS = [("nematic_order", "S2", "%.3f"), ("mean_angle_deg", "θ (°)", "%.1f"),
        ("packing_fraction", "φ", "%.4f"), ("contact_number", "Z", "%.2f"),
        ("sigma_xy", "−σxy/P", "%.3f")]


def block_mean(rows, k):
    v = [float(r[k]) for r in rows]
    if k == "sigma_xy":
        v = [-x for x in v]
    n, nb = len(v), 10
    blocks = [statistics.mean(v[i * n // nb:(i + 1) * n // nb]) for i in range(nb)]
    return statistics.mean(v), statistics.stdev(blocks) / math.sqrt(nb)


def main(out, sides=("skin0.1", "skin0.03")):
    runs = {}
    print("run | " + " | ".join(k[1] for k in KEYS))
    print("|".join(["---"] * (len(KEYS) + 1)))
    for d in sorted(os.listdir(out)):
        path = os.path.join(out, d, "timeseries.csv")
        if not os.path.exists(os.path.join(out, d, "summary.json")):
            continue
        rows = [r for r in csv.DictReader(open(path))
                if 20 <= float(r["accumulated_strain"]) <= 40]
        stats = [block_mean(rows, k) for k, _, _ in KEYS]
        skin, mu, seed = d.split("-")
        runs.setdefault((mu, skin), []).append([m for m, _ in stats])
        print(d + " | " + " | ".join(f"{f % m} ± {f % e}" for (m, e), (_, _, f) in zip(stats, KEYS)))
    print()
    print("μp, side (seeds) | " + " | ".join(k[1] for k in KEYS))
    print("|".join(["---"] * (len(KEYS) + 1)))
    for mu in sorted({m for m, _ in runs}, reverse=True):
        means = {}
        for skin in sides:
            vals = runs.get((mu, skin), [])
            if len(vals) < 2:
                continue
            cols = list(zip(*vals))
            means[skin] = [(statistics.mean(c), statistics.stdev(c) / math.sqrt(len(c))) for c in cols]
            print(f"{mu}, {skin} ({len(vals)}) | " + " | ".join(
                f"{f % m} ± {f % e}" for (m, e), (_, _, f) in zip(means[skin], KEYS)))
        if len(means) == 2:
            z = [(b[0] - a[0]) / math.hypot(a[1], b[1]) if math.hypot(a[1], b[1]) > 0 else float("nan")
                 for a, b in zip(means[sides[0]], means[sides[1]])]
            print(f"{mu}, difference / its error | " + " | ".join(f"{x:+.1f}" for x in z))


if __name__ == "__main__":
    main(sys.argv[1], tuple(sys.argv[2:4]) if len(sys.argv) > 3 else ("skin0.1", "skin0.03"))
