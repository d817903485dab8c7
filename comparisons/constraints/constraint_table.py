"""The constraint study's full table: tracking metrics plus time at a bound and violations.

    python comparisons/constraints/constraint_table.py [--out DIR] [--seeds K] [--quick]

Runs every entry of ``constraints.toml`` on its scenarios (the same simulations as
``python -m toolbox run comparisons/constraints/constraints.toml``), adds the columns
of :func:`toolbox.metrics.constraint_metrics` measured against the study's bounds (for every
row, the unconstrained ones included), and writes to DIR (default
``results/constraints``):

* ``constraint_table.{md,csv,tex}``: mean ± 95 % interval per scenario and controller;
* ``constraint_runs.csv``: one row per realization;
* ``peaks.md``: the unconstrained input peaks the bounds were chosen from;
* ``paired.md``: per-seed differences constrained - saturated / unconstrained (same realizations), with the
  paired t-test's p-value (:func:`toolbox.studies.paired.paired_differences`);
* ``<scenario>_u_nu3.png`` and ``<scenario>_u_zoom.png``: inputs of the Nu = 3 rows
  (first seed), the zoom around the unconstrained run's largest input.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from toolbox.controllers import ConstrainedPredictiveLaw
from toolbox.errors import TheoremConditionWarning
from toolbox.metrics import CONSTRAINT_METRICS, constraint_metrics, fallback_counts, summarize
from toolbox.plotting import plot_signal_comparison, save_figure
from toolbox.simulate import simulate
from toolbox.studies import load_study
from toolbox.studies.paired import paired_differences
from toolbox.studies.tables import interval_table, to_markdown, write_tables

HERE = Path(__file__).resolve().parent
TRACKING = ["mae", "rmse", "itae", "max_abs_error", "tv_u"]
COLUMNS = TRACKING + list(CONSTRAINT_METRICS) + ["fallbacks"]


def study_bounds(study) -> dict:
    """The bounds of the study's ConstrainedIMFAPC entries (they must all agree)."""
    found = {(e.controller.u_min, e.controller.u_max, e.controller.du_max)
             for e in study.entries if isinstance(e.controller.law, ConstrainedPredictiveLaw)}
    if len(found) != 1:
        raise SystemExit(f"constraints.toml: the ConstrainedIMFAPC entries must share one set of bounds, got {found}")
    u_min, u_max, du_max = found.pop()
    return dict(u_min=u_min, u_max=u_max, du_max=du_max)


def peaks(res) -> dict:
    """Input peaks of an unconstrained run (the bound choice is made from these)."""
    u = np.abs(res.u)
    du = np.abs(np.diff(res.u, axis=1))
    return {
        "controller": res.controller,
        "max |u| (median over seeds)": np.median(u.max(axis=1)),
        "max |u| (min .. max)": f"{u.max(axis=1).min():.2f} .. {u.max(axis=1).max():.2f}",
        "99th pct |u|": np.percentile(u, 99),
        "max |du| (median over seeds)": np.median(du.max(axis=1)),
        "99th pct |du|": np.percentile(du, 99),
    }


#: Paired comparisons (same seeds, so the same attack and disturbance realizations).
PAIRS = (("ConstrainedIMFAPC", "IMFAPC saturated"), ("ConstrainedIMFAPC Nu=3", "IMFAPC Nu=3 saturated"),
         ("ConstrainedIMFAPC", "IMFAPC (unconstrained)"), ("ConstrainedIMFAPC Nu=3", "IMFAPC Nu=3 (unconstrained)"))


def paired(runs: pd.DataFrame, metrics=("mae", "rmse", "itae")) -> pd.DataFrame:
    """Mean and 95 % interval of the per-seed difference ``a - b`` for each pair of :data:`PAIRS`, and the
    paired t-test's p-value (:func:`toolbox.studies.paired.paired_differences`)."""
    rows = []
    for sname, group in runs.groupby("scenario", sort=False):
        names = set(group["controller"])
        for a, b in PAIRS:
            if a in names and b in names:
                diff = paired_differences(group, b, metrics, by=(), controllers=[a],
                                          layout="long").set_index("metric")
                row = {"scenario": sname, "difference": f"{a} - {b}"}
                for m in metrics:
                    row[m] = f"{diff.loc[m, 'difference']:.3g} ± {diff.loc[m, 'ci']:.2g}"
                    row[f"p ({m})"] = f"{diff.loc[m, 'p_t']:.2g}"
                row["pairs"] = int(diff["pairs"].min())
                rows.append(row)
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/constraints"))
    p.add_argument("--seeds", type=int, default=None, help="override the study's seed count")
    p.add_argument("--quick", action="store_true",
                   help="3 seeds, 300 steps (a smoke run: it ends before the disturbance window and the regime "
                        "switch, so the attacked and disturbed rows, and NMPC nominal and oracle, coincide)")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    study = load_study(HERE / "constraints.toml")
    seeds = study.seeds
    if args.quick:
        seeds = (0, 1, 2)
    elif args.seeds is not None:
        seeds = tuple(range(args.seeds))
    bounds = study_bounds(study)
    frames, peak_rows, by_scenario = [], [], {}
    for sname, scenario in study.scenarios.items():
        if args.quick:
            scenario = dataclasses.replace(scenario, steps=300)
        for entry in study.entries:
            if sname not in entry.scenarios:
                continue
            start = time.perf_counter()
            res = simulate(scenario, entry.controller, seeds=seeds)
            table = res.metrics()
            for name, values in constraint_metrics(res.u, **bounds).items():
                table[name] = values
            table["fallbacks"] = fallback_counts(res)
            table.insert(0, "scenario", sname)
            frames.append(table)
            by_scenario.setdefault(sname, []).append(res)
            if "unconstrained" in entry.label:
                peak_rows.append({"scenario": sname, **peaks(res)})
            print(f"{sname:10s} {entry.label:30s} {time.perf_counter() - start:6.1f} s", file=sys.stderr)
    runs = pd.concat(frames, ignore_index=True)
    summary = summarize(runs, by=("scenario", "controller"), metrics=COLUMNS)
    display = interval_table(summary, ("scenario", "controller"), COLUMNS, digits=3)
    out = args.out
    caption = (f"constraints: |u| <= {bounds['u_max']:g}, |du| <= {bounds['du_max']:g}; "
               f"mean ± 95 % interval over {len(seeds)} seeds")
    write_tables(summary, display, out, "constraint_table", caption=caption)
    runs.to_csv(out / "constraint_runs.csv", index=False)
    peak_frame = pd.DataFrame(peak_rows).round(3)
    (out / "peaks.md").write_text(to_markdown(peak_frame), encoding="utf-8")
    pairs = paired(runs)
    (out / "paired.md").write_text(to_markdown(pairs), encoding="utf-8")
    for sname, results in by_scenario.items():
        nu3 = [r for r in results if "Nu=3" in r.controller]
        if nu3:
            fig = plot_signal_comparison(nu3, "u", title=f"{sname}: input u, Nu = 3 (seed {seeds[0]})")
            for ax in fig.axes:
                for b in (bounds["u_min"], bounds["u_max"]):
                    ax.axhline(b, color="grey", lw=0.6, ls=":")
            save_figure(fig, out / f"{sname}_u_nu3.png")
            # Zoom on the unconstrained run's largest input (first seed): where the bounds matter.
            peak = int(np.nanargmax(np.abs(nu3[0].u[0])))
            fig.axes[0].set_xlim(peak - 20, peak + 40)
            fig.axes[0].set_title(f"{sname}: input u around the unconstrained peak (t = {peak}), Nu = 3")
            save_figure(fig, out / f"{sname}_u_zoom.png")
    print("\nunconstrained input peaks\n")
    print(to_markdown(peak_frame))
    print(f"\n{caption}\n")
    print(to_markdown(display))
    print("\npaired differences (same seeds), mean ± 95 % interval\n")
    print(to_markdown(pairs))
    print(f"wrote {out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
