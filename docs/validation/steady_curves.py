#!/usr/bin/env python3
"""Steady-shear curves from `run_curves.sh` runs (docs/VALIDATION.md §2, issue 11).

For each run directory: detect the steady state from timeseries.csv, average φ, Z, σ_yy and the
shear-stress readings over it with block-averaging errors, write one row per run to a CSV, fit
the paper's constitutive forms φ = φ_c − a_φ J^{1/n_φ}, Z = Z_c − a_Z J^{1/n_Z},
μ = μ_c + a_μ J^{n_μ} (weighted least squares, parameter errors from the covariance) over the
runs that reached a steady state at N = 300 — one point per J, its error that of a mean of runs
each off by its block error and by a run-to-run scatter σ_b pooled over the J values with
several runs (`between_run_variance`) — and, for μ, the saturating form μ1 + (μ2 − μ1)/(1 + J0/J)
(`fit` with form "saturating", dotted) — and draw data and fits against log J (N = 100 runs
are drawn, not fitted: they show the N-dependence).

Steady state: the earliest start s0 (on a grid of 2 % of the run) such that over [s0, end]
(at least a quarter of the run) the means of φ, S2, σ_yy/P and the wall gap h in the first and
second half agree within 2 standard errors (block-averaged): no drift beyond the errors, and
the mean σ_yy/P within 0.1 of 1 (a column still creeping open holds σ_yy above P by its drag). Only finished runs (with summary.json)
are analysed. A run with no such s0 is "not steady" and is reported but not fitted.

Usage: steady_curves.py RUNS_DIR OUT_CSV OUT_PNG [--drag LAW [--compare FITS_JSON --shift S]]
(needs numpy, scipy, matplotlib). By default the runs of the default model (`model.drag =
"as-printed"`, vorticity rotation) are fitted; `--drag chwang-wu-minor-axis` fits that drag law's
runs instead, and `--compare` draws the laws of FITS_JSON taken at S·J beside them (dashed: the
prediction "this model at J is the other one at S·J", docs/MODEL-NOTES.md "The J scale").
"""
import csv
import functools
import gzip
import json
import sys
import tomllib
from pathlib import Path

import numpy as np


def block_se(x):
    """Standard error of the mean of correlated data (Flyvbjerg–Petersen: the largest estimate
    over blockings with at least 8 blocks)."""
    x = np.asarray(x, float)
    best = x.std(ddof=1) / np.sqrt(len(x)) if len(x) > 1 else np.nan
    while len(x) >= 16:
        x = 0.5 * (x[: len(x) // 2 * 2 : 2] + x[1 : len(x) // 2 * 2 : 2])
        best = max(best, x.std(ddof=1) / np.sqrt(len(x)))
    return best


def steady_start(strain, phi, syy, gap, s2):
    """Earliest s0 on a 2 % grid such that over [s0, end] (at least a quarter of the run and 64
    samples) the first- and second-half means of φ, S2, σ_yy and the wall gap h agree within 2
    standard errors (√2 × the second half's block error), and the mean σ_yy/P is within 0.1 of 1. A column that still creeps open,
    however slowly, has σ_yy above P by the drag of the whole column (docs/MODEL-NOTES.md,
    "J ≥ 0.3": at J = 1, h growing 1 % per unit strain holds σ_yy at 1.2–1.6 P), and at N = 300
    the drift of h is often within its noise over a run while σ_yy shows it."""
    end = strain[-1]
    for s0 in np.arange(0.0, 0.75 * end + 1e-9, 0.02 * end):
        keep = strain >= s0
        n = keep.sum()
        if n < 64:
            break
        half = n // 2
        ok = True
        for x in (phi[keep], s2[keep], syy[keep], gap[keep]):
            a, b = x[:half], x[half:]
            # The second half's noise for both: a trend in the first half would inflate its
            # own block error and hide itself.
            se = np.sqrt(2.0) * block_se(b)
            if abs(a.mean() - b.mean()) > 2 * se:
                ok = False
        if ok and abs(syy[keep].mean() - 1.0) <= 0.1:
            return s0
    return None


def read_timeseries(run):
    """The columns of a run's timeseries.csv (or timeseries.csv.gz) as arrays, by name; empty
    cells (quantities a run did not measure) are NaN."""
    run = Path(run)
    path = run / "timeseries.csv"
    with open(path) if path.exists() else gzip.open(run / "timeseries.csv.gz", "rt") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) if r[k] else np.nan for r in rows]) for k in rows[0]}


@functools.cache
def read_preset(run):
    """The run's preset.toml (as `arrest run` wrote it), parsed (once per run directory)."""
    return tomllib.loads((run / "preset.toml").read_text())


def analyse(run):
    columns = read_timeseries(run)
    col = lambda k: columns[k]
    strain = col("accumulated_strain")
    phi, z, syy = col("packing_fraction"), col("contact_number"), col("sigma_yy")
    sxy, syx = col("sigma_xy"), col("sigma_yx")
    wb, wt = col("wall_shear_bottom"), col("wall_shear_top")
    preset = read_preset(run)
    friction = float(preset["particles"]["friction"])
    count = int(preset["particles"]["count"])
    start = "continued" if preset.get("preparation", {}).get("kind") == "load" else "random"
    j = float(col("shear_rate")[0])
    gap = col("wall_gap")
    s0 = steady_start(strain, phi, syy, gap, col("nematic_order"))
    steady = s0 is not None
    keep = strain >= (s0 if steady else strain[-1] / 2)
    out = {
        "run": run.name,
        "friction": friction,
        "J": j,
        "N": count,
        "start": start,
        "strain_run": round(strain[-1], 3),
        "steady": steady,
        "steady_from_strain": round(s0, 3) if steady else "",
        "samples": int(keep.sum()),
    }
    quantities = {
        "phi": phi,
        "Z": z,
        "Z_nonrattler": col("contact_number_nonrattler"),
        "S2": col("nematic_order"),
        "theta_deg": col("mean_angle_deg"),
        "sigma_yy": syy,
        "wall_gap": gap,
        "mu_xy": -sxy,
        "mu_yx": -syx,
        "mu_sym": -0.5 * (sxy + syx),
        "mu_wall": 0.5 * (wb + wt),
    }
    for k, x in quantities.items():
        out[k] = x[keep].mean()
        out[k + "_err"] = block_se(x[keep])
    return out


def fit(rows, key, form):
    from scipy.optimize import curve_fit

    js = np.array([r["J"] for r in rows])
    y = np.array([r[key] for r in rows])
    e = np.array([max(r[key + "_err"], 1e-4) for r in rows])
    if form == "minus":  # y = c − a J^{1/n}
        f = lambda J, c, a, n: c - a * J ** (1.0 / n)
        p0 = (y.max() + 0.02, (y.max() - y.min()) * 2, 2.0)
        bounds = ([y.max() - 0.05, 0.0, 0.3], [y.max() + 2.0, 100.0, 10.0])
    elif form == "plus":  # y = c + a J^{n}
        f = lambda J, c, a, n: c + a * J**n
        p0 = (y.min() * 0.8, (y.max() - y.min()) * 2, 0.5)
        bounds = ([-0.5, 0.0, 0.05], [y.min() + 0.05, 100.0, 3.0])
    else:  # "saturating": μ = μ1 + (μ2 − μ1)/(1 + J0/J), the contact part of Boyer,
        # Guazzelli & Pouliquen's law (PRL 107, 188301, 2011), which levels off at μ2 where the
        # power law keeps rising: our μ is the contact stress alone (docs/MODEL.md), and
        # frictional μ flattens above J ≈ 0.2.
        f = lambda J, m1, m2, j0: m1 + (m2 - m1) / (1.0 + j0 / J)
        p0 = (y.min(), y.max(), 0.05)
        bounds = ([0.0, 0.0, 1e-5], [5.0, 5.0, 10.0])
    try:
        p, cov = curve_fit(f, js, y, p0=p0, sigma=e, absolute_sigma=True, bounds=bounds,
                           maxfev=20000)
        chi2 = float((((f(js, *p) - y) / e) ** 2).sum() / max(len(js) - 3, 1))
        # χ²/dof > 1 beyond the run-to-run scatter already in the points' errors is the form
        # missing the data: scale the parameter errors by √(χ²/dof) when it exceeds 1.
        err = np.sqrt(np.diag(cov)) * np.sqrt(max(chi2, 1.0))
        # A parameter on its bound is not determined by the data: its error means nothing.
        at_bound = [bool(min(abs(v - lo), abs(hi - v)) < 1e-6 * max(1.0, abs(v)))
                    for v, lo, hi in zip(p, *bounds)]
        if any(at_bound):
            err = np.where(at_bound, np.nan, err)
        return f, p, err, chi2
    except Exception as exc:  # too few points or no convergence
        print(f"fit of {key}: {exc}", file=sys.stderr)
        return None


def between_run_variance(rows, key):
    """σ_b², the run-to-run variance beyond the runs' own block errors, pooled over every J
    with more than one steady run (one-way random effects, method of moments):
    σ_b² = max(0, Σ_J Σ_i (y_i − ȳ_J)² / Σ_J (n_J − 1) − mean e_i²). Runs of one J from other
    seeds or histories (from above, from below) differ by more than one run's block error: a
    packing of N = 300 keeps a structure (frictionless ellipses order into domains) over a run.
    Returns (σ_b², the number of degrees of freedom it rests on)."""
    ss, dof, e2 = 0.0, 0, []
    for j in sorted({r["J"] for r in rows}):
        sel = [r for r in rows if r["J"] == j]
        if len(sel) < 2:
            continue
        y = np.array([r[key] for r in sel])
        ss += ((y - y.mean()) ** 2).sum()
        dof += len(sel) - 1
        e2 += [r[key + "_err"] ** 2 for r in sel]
    if dof == 0:
        return 0.0, 0
    return max(0.0, ss / dof - float(np.mean(e2))), dof


def by_viscous_number(rows, key):
    """One fit point per J: the mean over the steady runs at that J (seeds, continued runs),
    with the error of a mean of n runs each carrying its block error and the run-to-run
    scatter σ_b of between_run_variance: err² = (σ_b² + mean e_i²)/n. σ_b applies to a J with
    a single run too: its block error alone understates how far another seed would land."""
    var_b, _ = between_run_variance(rows, key)
    out = []
    for j in sorted({r["J"] for r in rows}):
        sel = [r for r in rows if r["J"] == j]
        y = np.array([r[key] for r in sel])
        e = np.array([r[key + "_err"] for r in sel])
        err = np.sqrt((var_b + (e**2).mean()) / len(sel))
        out.append({"J": j, key: y.mean(), key + "_err": err, "runs": len(sel)})
    return out


def option(name, default=None):
    if name in sys.argv:
        return sys.argv[sys.argv.index(name) + 1]
    return default


def main():
    runs_dir, out_csv, out_png = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
    drag = option("--drag", "as-printed")
    compare, shift = option("--compare"), float(option("--shift", "1"))
    runs = [d for d in sorted(runs_dir.iterdir()) if (d / "summary.json").exists()]
    # The laws are of one model; runs of another one (another drag law, docs/MODEL-NOTES.md
    # "The J scale"; the literal fluid rotation, "The sign of the fluid's rotation"; the fluid
    # dilating with the cell, a device for reaching a steady state, "Reaching a steady state at
    # high J") are a different model, not a point of it.
    def other_model(d):
        model = read_preset(d).get("model", {})
        return (model.get("drag", "as-printed") != drag
                or model.get("fluid_rotation", "vorticity") != "vorticity"
                or model.get("fluid_dilation") == "affine")
    other = [d for d in runs if other_model(d)]
    for d in other:
        print(f"skipped {d.name}: another model")
    rows = [analyse(d) for d in runs if d not in other]
    rows.sort(key=lambda r: (r["friction"], r["N"], r["J"], r["start"]))
    with open(out_csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.5g}" if isinstance(v, float) else v) for k, v in r.items()})
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("phi", "minus", "φ"), ("Z", "minus", "Z"), ("mu_sym", "plus", "μ (symmetric τ)"),
              ("mu_xy", "plus", "μ (τ = −σ_xy)")]
    fig, axes = plt.subplots(1, 4, figsize=(16, 4))
    fits = {}
    reference = json.loads(Path(compare).read_text()) if compare else {}
    for ax, (key, form, label) in zip(axes, panels):
        for mu, colour in ((0.4, "C3"), (0.0, "C0")):
            small = [r for r in rows if r["friction"] == mu and r["N"] != 300 and r["steady"]]
            if small:
                ax.plot([r["J"] for r in small], [r[key] for r in small], "s", mfc="none",
                        color=colour, label=f"μp = {mu}, N = 100 (not fitted)")
            sel = [r for r in rows if r["friction"] == mu and r["N"] == 300]
            st = [r for r in sel if r["steady"]]
            ns = [r for r in sel if not r["steady"]]
            ax.errorbar([r["J"] for r in st], [r[key] for r in st],
                        [r[key + "_err"] for r in st], fmt="o", color=colour,
                        label=f"μp = {mu} (steady)")
            if ns:
                ax.plot([r["J"] for r in ns], [r[key] for r in ns], "x", color=colour,
                        label=f"μp = {mu} (not steady)")
            points = by_viscous_number(st, key)
            if len(points) >= 4:
                jj = np.logspace(np.log10(min(r["J"] for r in points)),
                                 np.log10(max(r["J"] for r in points)), 100)
                res = fit(points, key, form)
                if res:
                    f, p, err, chi2 = res
                    var_b, dof_b = between_run_variance(st, key)
                    fits[f"{key}, μp = {mu:g}"] = {
                        "c": [p[0], err[0]], "a": [p[1], err[1]], "n": [p[2], err[2]],
                        "chi2_per_dof": chi2, "points": len(points), "runs": len(st),
                        "between_run_sd": [float(np.sqrt(var_b)), dof_b],
                    }
                    ax.plot(jj, f(jj, *p), "-", color=colour, lw=1)
                sat = fit(points, key, "saturating") if key == "mu_sym" else None
                if sat:
                    f, p, err, chi2 = sat
                    fits[f"{key} saturating, μp = {mu:g}"] = {
                        "mu1": [p[0], err[0]], "mu2": [p[1], err[1]], "J0": [p[2], err[2]],
                        "chi2_per_dof": chi2, "points": len(points), "runs": len(st),
                    }
                    ax.plot(jj, f(jj, *p), ":", color=colour, lw=1.5,
                            label=f"μp = {mu}: μ1 + (μ2 − μ1)/(1 + J0/J)")
            law = reference.get(f"{key}, μp = {mu:g}")
            if law and points:
                jj = np.logspace(np.log10(min(r["J"] for r in points)),
                                 np.log10(max(r["J"] for r in points)), 100)
                c, a, n = law["c"][0], law["a"][0], law["n"][0]
                y = c - a * (shift * jj) ** (1 / n) if form == "minus" else c + a * (shift * jj) ** n
                ax.plot(jj, y, "--", color=colour, lw=1,
                        label=f"μp = {mu}: {Path(compare).stem} at {shift:g} J")
        ax.set_xscale("log")
        if key.startswith("mu"):
            # Runs still opening hold μ far above the curve: keep the steady range in view.
            top = max(r[key] for r in rows if r["steady"])
            ax.set_ylim(0.0, 1.4 * top)
        ax.set_xlabel("J")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"steady shear, model.drag = {drag}, N = 300, k_n/P = 10³ "
                 "(docs/validation/run_curves.sh); solid: the paper's forms fitted; "
                 "dotted (μ): μ1 + (μ2 − μ1)/(1 + J0/J)")
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    (out_csv.with_suffix(".fits.json")).write_text(json.dumps(fits, indent=1))
    for r in rows:
        print(r["run"], r["friction"], r["J"], "steady" if r["steady"] else "NOT steady",
              r["steady_from_strain"], f"phi {r['phi']:.4f}±{r['phi_err']:.4f}",
              f"Z {r['Z']:.3f}", f"syy {r['sigma_yy']:.3f}", f"mu_xy {r['mu_xy']:.3f}",
              f"mu_sym {r['mu_sym']:.3f}", f"mu_wall {r['mu_wall']:.3f}")
    print(json.dumps(fits, indent=1))
    md = ["| run | μp | J | N | start | strain | steady from | φ | Z | σ_yy/P | μ (symmetric) "
          "| μ (τ_xy) | μ (walls) |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        v = lambda k, d=3: f"{r[k]:.{d}f} ± {r[k + '_err']:.{d}f}"
        paren = (lambda t: t) if r["steady"] else (lambda t: f"({t})")
        md.append(f"| {r['run']} | {r['friction']:g} | {r['J']:g} | {r['N']} | {r['start']} | "
                  f"{r['strain_run']:g} | "
                  f"{r['steady_from_strain'] if r['steady'] else 'not steady'} | "
                  f"{paren(v('phi'))} | {paren(v('Z', 2))} | {r['sigma_yy']:.2f} | "
                  f"{paren(v('mu_sym'))} | {paren(v('mu_xy'))} | {paren(v('mu_wall'))} |")
    laws = ["| law | c (φ_c, Z_c, μ_c) | a | n | χ²/dof | J values (steady runs) "
            "| run-to-run σ_b (dof) |", "|---|---|---|---|---|---|---|"]
    for k, v in fits.items():
        if "saturating" in k:
            continue
        f = lambda p: f"{p[0]:.3g} ± {p[1]:.2g}" if p[1] == p[1] else f"{p[0]:.3g} (at its bound)"
        laws.append(f"| {k} | {f(v['c'])} | {f(v['a'])} | {f(v['n'])} | "
                    f"{v['chi2_per_dof']:.2f} | {v['points']} ({v['runs']}) | "
                    f"{v['between_run_sd'][0]:.2g} ({v['between_run_sd'][1]}) |")
    sat = {k: v for k, v in fits.items() if "saturating" in k}
    if sat:
        laws += ["", "| law μ = μ1 + (μ2 − μ1)/(1 + J0/J) | μ1 | μ2 | J0 | χ²/dof | J values "
                 "(steady runs) |", "|---|---|---|---|---|---|"]
        for k, v in sat.items():
            pm = lambda p: f"{p[0]:.3g} ± {p[1]:.2g}"
            laws.append(f"| {k} | {pm(v['mu1'])} | {pm(v['mu2'])} | {pm(v['J0'])} | "
                        f"{v['chi2_per_dof']:.2f} | {v['points']} ({v['runs']}) |")
    md += [""] + laws
    # The fitted points, one per J: the curves in numbers.
    laws += ["", "| μp | J | steady runs | φ | Z | μ (symmetric) |", "|---|---|---|---|---|---|"]
    for mu in (0.4, 0.0):
        st = [r for r in rows if r["friction"] == mu and r["N"] == 300 and r["steady"]]
        cols = [by_viscous_number(st, k) for k in ("phi", "Z", "mu_sym")]
        for p_phi, p_z, p_mu in zip(*cols):
            laws.append(f"| {mu:g} | {p_phi['J']:.3g} | {p_phi['runs']} | "
                        f"{p_phi['phi']:.3f} ± {p_phi['phi_err']:.3f} | "
                        f"{p_z['Z']:.2f} ± {p_z['Z_err']:.2f} | "
                        f"{p_mu['mu_sym']:.3f} ± {p_mu['mu_sym_err']:.3f} |")
    out_csv.with_suffix(".md").write_text("\n".join(md) + "\n")
    # The laws alone, for the head of docs/VALIDATION.md §2.
    out_csv.with_suffix(".laws.md").write_text("\n".join(laws) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
