#!/usr/bin/env python3
"""The steady state against the contact stiffness k_n/P and the particle count N
(docs/VALIDATION.md §2, issue 11). The stiffness runs of docs/validation/curves-convergence
continue a committed k_n/P = 10³ steady state of docs/validation/curves at another stiffness
(their preset's `preparation.path` names the state), a control continues it at 10³; the N = 1000
run starts from its own random packing. The steady state is detected and averaged as in
steady_curves.py.

Usage: convergence_table.py RUNS_DIR OUT_MD   (numpy; the table also goes to stdout)
"""
import sys
from pathlib import Path

import steady_curves as sc


def stiffness(run):
    return float(sc.read_preset(run)["contact"]["stiffness"])


def main():
    runs_dir, out_md = Path(sys.argv[1]), Path(sys.argv[2])
    rows = []
    for d in sorted(runs_dir.iterdir()):
        # A preparation's record (preset and summary, no time series) is not a run to table.
        if not (d / "summary.json").exists() or not any(d.glob("timeseries.csv*")):
            continue
        r = sc.analyse(d)
        r["k"] = stiffness(d)
        rows.append(r)
    rows.sort(key=lambda r: (r["friction"], r["J"], r["N"], r["k"], r["run"]))
    md = ["| run | μp | J | N | k_n/P | strain | steady from | φ | Z | μ (symmetric) | S2 | σ_yy/P "
          "| h |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        v = lambda k, d=3: f"{r[k]:.{d}f} ± {r[k + '_err']:.{d}f}"
        md.append(f"| {r['run']} | {r['friction']:g} | {r['J']:g} | {r['N']} | {r['k']:g} | "
                  f"{r['strain_run']:g} | "
                  f"{r['steady_from_strain'] if r['steady'] else 'not steady'} | {v('phi', 4)} | "
                  f"{v('Z', 2)} | {v('mu_sym')} | {v('S2')} | {r['sigma_yy']:.2f} | "
                  f"{r['wall_gap']:.2f} |")
    out_md.write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
