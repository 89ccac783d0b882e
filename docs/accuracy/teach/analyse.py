#!/usr/bin/env python3
"""One row per run of run.sh: S2 near γ_acc = 0.4, 5, 10, 15, 20, 29 (mean of the cycles within
±1), the steady φ, Z, |μ*| (summary.json), steps per unit strain and the largest overlap.
Usage: analyse.py OUTDIR > teach-vs-demo.csv  (standard library only)."""
import csv, glob, json, os, sys

STRAINS = (0.4, 5, 10, 15, 20, 29)
w = csv.writer(sys.stdout)
w.writerow(["scene", "friction", "seed"] + [f"s2_at_{g}" for g in STRAINS]
           + ["packing_fraction", "contact_number", "stress_ratio", "steps_per_strain",
              "max_overlap_seen"])
for d in sorted(glob.glob(os.path.join(sys.argv[1], "*-mu*-s*"))):
    if not os.path.exists(os.path.join(d, "summary.json")):
        continue
    scene, mu, seed = os.path.basename(d).split("-")
    rows = list(csv.DictReader(open(os.path.join(d, "cycles.csv"))))
    x = [float(r["accumulated_strain"]) for r in rows]
    y = [float(r["nematic_order"]) for r in rows]
    at = []
    for g in STRAINS:
        v = [b for a, b in zip(x, y) if abs(a - g) <= 1.0]
        at.append(f"{sum(v) / len(v):.4f}" if v else "")
    s = json.load(open(os.path.join(d, "summary.json")))
    r, st = s["run"], s["steady"]
    w.writerow([scene, mu[2:], seed[1:]] + at
               + [f"{st['packing_fraction']:.4f}", f"{st['contact_number']:.3f}",
                  f"{st['stress_ratio']:.4f}", round(r["steps"] / r["accumulated_strain"]),
                  f"{r['max_overlap_seen']:.4f}"])
