#!/usr/bin/env python3
"""The approach to the steady state at high J with and without the fluid dilating with the cell
(docs/MODEL-NOTES.md, "Reaching a steady state at high J"): φ, the wall gap h and σ_yy/P against
the accumulated strain for chains of runs, each chain a list of run directories continued one
from the other (timeseries.csv or timeseries.csv.gz; the strain axis adds up along a chain).

Usage: approach_figure.py OUT_PNG "LABEL=DIR[:affine],DIR,..." ["LABEL=DIR,..." ...]
(timeseries read as steady_curves.py reads them; `:affine` marks the runs under
`model.fluid_dilation = "affine"`, drawn dashed; needs numpy and matplotlib).
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from steady_curves import read_timeseries  # same folder


def block(x, y, width):
    """Means of y over consecutive strain blocks of the given width."""
    edges = np.arange(x[0], x[-1] + width, width)
    idx = np.digitize(x, edges)
    xs, ys = [], []
    for k in np.unique(idx):
        m = idx == k
        if m.sum() > 3:
            xs.append(x[m].mean())
            ys.append(y[m].mean())
    return np.array(xs), np.array(ys)


def main():
    out = sys.argv[1]
    fig, ax = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for n, spec in enumerate(sys.argv[2:]):
        label, dirs = spec.rsplit("=", 1)
        off = 0.0
        colour = f"C{n}"
        for k, d in enumerate(dirs.split(",")):
            affine = d.endswith(":affine")
            d = d.removesuffix(":affine")
            t = read_timeseries(d)
            g = t["accumulated_strain"] + off
            width = max(10.0, (g[-1] - g[0]) / 40)
            for a, key in zip(ax, ("packing_fraction", "wall_gap", "sigma_yy")):
                x, y = block(g, t[key], width)
                a.plot(x, y, "--" if affine else "-", color=colour,
                       label=label if (k == 0 and key == "packing_fraction") else None)
            off = g[-1]
    ax[0].set_ylabel("φ")
    ax[1].set_ylabel("wall gap h (d̄)")
    ax[2].set_ylabel("σ_yy / P")
    ax[2].axhline(1.0, color="grey", lw=0.5)
    ax[2].set_xlabel("accumulated strain")
    ax[0].legend(fontsize=8)
    ax[0].set_title("approach to the steady state (dashed: fluid dilating with the cell)",
                    fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
