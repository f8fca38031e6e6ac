#!/usr/bin/env python3
"""Summarise an `attmc run` output directory for docs/validation.md (standard library only).

Usage: scripts/validation_summary.py DIR [DIR ...]
       scripts/validation_summary.py --sweep SWEEP_DIR
       scripts/validation_summary.py --validate LABEL=FILE [LABEL=FILE ...]
Prints, per directory and estimator: steady-state attitude error (mean and p95 over runs of
the per-run RMS over the last 20 %), convergence time (median), divergences, misalignment
error per axis (thesis residual method and MEKF), and the fraction of logged times at which
the MEKF's ensemble-mean NEES lies inside the 95 % chi-square band. With --sweep, the SMO
gain table of an `attmc sweep` over smo.switching_gain and smo.luenberger_gain (points.csv).
With --validate, the f32-vs-f64 table of `attmc validate --precision f32` outputs: per metric
the larger of the mean's and the standard deviation's relative difference.
"""
import csv
import math
import statistics
import sys

ESTIMATORS = ["kf", "ekf", "mekf", "smo"]
MEKF_STATES = 27


def chi2_band(dof, runs):
    """95 % band of the mean of `runs` chi-square(dof) values (Wilson-Hilferty)."""
    k = dof * runs
    def q(z):
        return k * (1 - 2 / (9 * k) + z * math.sqrt(2 / (9 * k))) ** 3 / runs
    return q(-1.959964), q(1.959964)


def pct(values, p):
    v = sorted(values)
    return v[round((len(v) - 1) * p)] if v else float("nan")


def rms(values):
    values = [x for x in values if math.isfinite(x)]
    return math.sqrt(sum(x * x for x in values) / len(values)) if values else float("nan")


def summarise(d):
    with open(f"{d}/runs.csv") as f:
        runs = list(csv.DictReader(f))
    n = len(runs)
    print(f"## {d}: {n} runs")
    print("| estimator | diverged | att. error mean (\") | att. error p95 (\") | convergence median (s) | not converged | misalignment, thesis method, RMS/axis, head 1 / head 2 (\") | misalignment, MEKF, RMS/axis, head 1 / head 2 (\") |")
    print("|---|---|---|---|---|---|---|---|")
    for e in ESTIMATORS:
        ok = [r for r in runs if r[f"{e}_diverged"] == "0"]
        att = [float(r[f"{e}_att_rms_arcsec"]) for r in ok]
        conv = [float(r[f"{e}_convergence_s"]) for r in ok]
        not_conv = sum(1 for c in conv if math.isnan(c))
        conv_med = statistics.median([c if math.isfinite(c) else math.inf for c in conv]) if conv else float("nan")
        thesis = [rms([float(r[f"{e}_thesis_mis{h}_{a}_err_arcsec"]) for r in ok for a in "xyz"]) for h in (1, 2)]
        mekf = [rms([float(r[f"mekf_mis{h}_{a}_err_arcsec"]) for r in ok for a in "xyz"]) for h in (1, 2)]
        mean = sum(att) / len(att) if att else float("nan")
        mekf_txt = f"{mekf[0]:.2f} / {mekf[1]:.2f}" if e == "mekf" else ""
        print(f"| {e} | {n - len(ok)} | {mean:.3f} | {pct(att, 0.95):.3f} | {conv_med:.1f} | {not_conv} | {thesis[0]:.2f} / {thesis[1]:.2f} | {mekf_txt} |")
    lo, hi = chi2_band(MEKF_STATES, n)
    lo3, hi3 = chi2_band(3, n)
    inside = inside3 = total = 0
    last = {}
    with open(f"{d}/stats.csv") as f:
        for r in csv.DictReader(f):
            if r["estimator"] != "mekf" or r["metric"] not in ("nees", "nees_att", "att_err_arcsec"):
                continue
            t = float(r["t_s"])
            if r["metric"] == "att_err_arcsec":
                last["att_rms"] = float(r["rms"])
                continue
            if t < 60:
                continue
            m = float(r["mean"])
            if r["metric"] == "nees":
                total += 1
                inside += lo <= m <= hi
            else:
                inside3 += lo3 <= m <= hi3
    print()
    print(f"MEKF ensemble NEES (27 states) inside [{lo:.2f}, {hi:.2f}] at {100 * inside / max(total, 1):.1f} % of logged times after 60 s; "
          f"attitude-only NEES inside [{lo3:.2f}, {hi3:.2f}] at {100 * inside3 / max(total, 1):.1f} %. "
          f"MEKF attitude error RMS over the ensemble at the end: {last.get('att_rms', float('nan')):.3f}\".")
    print()


def fmt(x, digits):
    x = float(x)
    return "∞" if math.isinf(x) else f"{x:.{digits}f}"


def sweep_table(d):
    """The SMO gain sweep as a table: K rows, H columns within each row."""
    with open(f"{d}/points.csv") as f:
        points = list(csv.DictReader(f))
    print("| K (switching) | H (Luenberger) | diverged | steady error mean (\") | p95 (\") "
          "| convergence median (s) | chattering (\") |")
    print("|---|---|---|---|---|---|---|")
    for p in points:
        print(f"| {float(p['estimators.smo.switching_gain']):g} | {float(p['estimators.smo.luenberger_gain']):g} "
              f"| {100 * float(p['smo_divergence_rate']):.0f} % | {fmt(p['smo_att_rms_mean_arcsec'], 1)} "
              f"| {fmt(p['smo_att_rms_p95_arcsec'], 1)} | {fmt(p['smo_convergence_median_s'], 0)} "
              f"| {fmt(p['smo_chatter_mean_arcsec'], 3)} |")


def validate_table(args):
    """Rows (estimator, metric), one column per `attmc validate` output."""
    labels, cols, order = [], [], []
    for a in args:
        label, path = a.split("=", 1)
        labels.append(label)
        col = {}
        with open(path) as f:
            for line in f:
                p = line.split()
                if len(p) == 7 and p[0] in ESTIMATORS + ["control"] and p[-1] in ("ok", "FAIL"):
                    key = (p[0], p[1])
                    col[key] = (max(float(p[2]), float(p[3])), p[-1])
                    if key not in order:
                        order.append(key)
        cols.append(col)
    print("| estimator | metric | " + " | ".join(labels) + " |")
    print("|---|---|" + "---|" * len(labels))
    for key in order:
        cells = []
        for col in cols:
            if key not in col:
                cells.append("—")  # no run left to compare (every run diverged or not run)
                continue
            v, verdict = col[key]
            cells.append(f"{v:.1e}" + (" (fail)" if verdict == "FAIL" else ""))
        print(f"| {key[0]} | {key[1]} | " + " | ".join(cells) + " |")


if sys.argv[1:2] == ["--sweep"]:
    sweep_table(sys.argv[2])
elif sys.argv[1:2] == ["--validate"]:
    validate_table(sys.argv[2:])
else:
    for d in sys.argv[1:]:
        summarise(d)
