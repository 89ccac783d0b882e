#!/usr/bin/env python3
"""The pre-shear comparison (docs/MODEL-NOTES.md, "The pre-shear"): for each run of
docs/validation/run_preshear.sh, the strain the pre-shear took (summary.json's preparation
stages) and the prepared state (the first row of timeseries.csv). Standard library only.
Usage: preshear_table.py RUNS_DIR OUT.csv"""
import csv, json, os, re, sys

runs, out = sys.argv[1], sys.argv[2]
rows = []
for name in sorted(os.listdir(runs)):
    d = os.path.join(runs, name)
    m = re.fullmatch(r"mu([\d.]+)_k([\de]+)_(steady|\d+)(?:_seed(\d+))?", name)
    if not m or not os.path.exists(os.path.join(d, "summary.json")):
        continue
    s = json.load(open(os.path.join(d, "summary.json")))
    stage = next(x for x in s["preparation"]["stages"] if "pre-shear" in x["stage"]["label"])
    first = next(csv.DictReader(open(os.path.join(d, "timeseries.csv"))))
    rows.append({
        "friction": m.group(1), "preshear_stiffness": m.group(2), "rule": m.group(3),
        "seed": m.group(4) or "1", "preshear_strain": round(stage.get("strain", 0.0), 2),
        "steady": stage["settled"] if m.group(3) == "steady" else "",
        **{k: round(float(first[k]), 4) for k in
           ["packing_fraction", "contact_number", "nematic_order", "mean_angle_deg"]},
    })
rows.sort(key=lambda r: (r["friction"], r["rule"], r["preshear_stiffness"], r["seed"]))
with open(out, "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
print("| μp | rule | pre-shear k_n/P | seed | strain taken | φ | Z | S2 | θ (°) |")
print("|---|---|---|---|---|---|---|---|---|")
for r in rows:
    rule = "until steady" if r["rule"] == "steady" else f"fixed {r['rule']}"
    print(f"| {r['friction']} | {rule} | {r['preshear_stiffness']} | {r['seed']} | "
          f"{r['preshear_strain']} | {r['packing_fraction']:.3f} | {r['contact_number']:.2f} | "
          f"{r['nematic_order']:.3f} | {r['mean_angle_deg']:.1f} |")
