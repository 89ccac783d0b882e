#!/usr/bin/env python3
"""The settling after the pre-shear at the paper's stiffness (docs/MODEL-NOTES.md, "The settling
after the pre-shear"): for each run of docs/validation/run_resettle.sh, the steps of the
preparation's stages after the pre-shear, whether each settled, the wall gap h, and the
prepared state (the first row of the run <dir>_w1 loaded from it and measured with a wall
exclusion of 1 d̄; the run's own first row, in the preset's thin window, is kept as *_thin).
Standard library only.
Usage: resettle_table.py RUNS_DIR OUT.csv"""
import csv, json, os, re, sys

runs, out = sys.argv[1], sys.argv[2]
rows = []
for name in sorted(os.listdir(runs)):
    d = os.path.join(runs, name)
    m = re.fullmatch(r"mu([\d.]+)_(\w+?)_n(\d+)_seed(\d+)", name)
    if not m or not os.path.exists(os.path.join(d + "_w1", "timeseries.csv")):
        continue
    s = json.load(open(os.path.join(d, "summary.json")))
    stages = s["preparation"]["stages"]
    k = next(i for i, x in enumerate(stages) if "pre-shear" in x["stage"]["label"])
    after = stages[k + 1:]
    thin = next(csv.DictReader(open(os.path.join(d, "timeseries.csv"))))
    first = next(csv.DictReader(open(os.path.join(d + "_w1", "timeseries.csv"))))
    rows.append({
        "friction": m.group(1), "variant": m.group(2), "particles": m.group(3),
        "seed": m.group(4), "preshear_strain": round(stages[k].get("strain", 0.0), 2),
        "preshear_steps": stages[k]["steps"],
        "settle_steps": sum(x["steps"] for x in after),
        "stages_after": " + ".join(f'{x["stage"]["label"].split("= ")[-1]}: {x["steps"]}'
                                   f'{"" if x["settled"] else " (cap)"}' for x in after),
        "all_settled": all(x["settled"] for x in after),
        "wall_gap": round(float(first["wall_gap"]), 4),
        **{c: round(float(first[c]), 4) for c in
           ["packing_fraction", "contact_number", "nematic_order", "mean_angle_deg", "sigma_yy"]},
        **{c + "_thin": round(float(thin[c]), 4) for c in ["packing_fraction", "contact_number"]},
    })
rows.sort(key=lambda r: (r["friction"], r["seed"], r["variant"]))
with open(out, "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
print("| μp | seed | settling | steps after the pre-shear (by stage) | h | φ | Z | S2 | θ (°) | σ_yy/P |")
print("|---|---|---|---|---|---|---|---|---|---|")
for r in rows:
    print(f"| {r['friction']} | {r['seed']} | {r['variant']} | {r['settle_steps']:,} "
          f"({r['stages_after']}) | {r['wall_gap']:.3f} | {r['packing_fraction']:.3f} | {r['contact_number']:.2f} | "
          f"{r['nematic_order']:.3f} | {r['mean_angle_deg']:.1f} | {r['sigma_yy']:.2f} |")
