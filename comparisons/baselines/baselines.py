"""The baselines study: both plants, every controller, and the paired differences against IMFAPC.

    python comparisons/baselines/baselines.py [--out DIR] [--seeds K] [--quick]

Runs ``paper.toml`` and ``lti.toml`` (the same simulations as ``python -m toolbox run``
on each, resumable from their results stores) and writes to DIR (default
``results/baselines``), per plant:

* ``<plant>/table.{md,tex,csv}``, ``<plant>/runs.csv`` and figures (as ``toolbox run``);
* ``<plant>/paired.{md,tex,csv}``: per scenario, each controller's per-seed difference
  from IMFAPC (mean, 95 % interval, paired t-test, Wilcoxon signed-rank test;
  :func:`toolbox.studies.paired.paired_differences`);

and ``baselines.md``: the MAE table of both plants, both networks, with the paired
difference from IMFAPC beside each row (what README.md shows).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import warnings
from pathlib import Path

import pandas as pd

from toolbox.errors import TheoremConditionWarning
from toolbox.plugins import import_plugin
from toolbox.studies import load_study, run_study
from toolbox.studies.paired import paired_differences
from toolbox.studies.tables import to_latex, to_markdown

HERE = Path(__file__).resolve().parent
BASELINE = "IMFAPC"


def paired_tables(runs: pd.DataFrame, metrics) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Numbers and display of the paired differences against IMFAPC, per scenario."""
    numbers = paired_differences(runs, BASELINE, metrics, by=("scenario",), layout="long")
    display = pd.DataFrame({
        "scenario": numbers["scenario"], "controller - IMFAPC": numbers["controller"], "metric": numbers["metric"],
        "difference": [f"{d:+.3g} ± {c:.2g}" for d, c in zip(numbers["difference"], numbers["ci"])],
        "relative": [f"{r:+.0%}" for r in numbers["relative"]],
        "p (paired t)": [_p(v) for v in numbers["p_t"]], "p (Wilcoxon)": [_p(v) for v in numbers["p_wilcoxon"]],
        "pairs": numbers["pairs"]})
    return numbers, display


def mae_table(plant: str, summary: pd.DataFrame, numbers: pd.DataFrame) -> pd.DataFrame:
    """One row per controller: MAE on each network, and its paired difference from IMFAPC."""
    rows = []
    for ctl in dict.fromkeys(summary["controller"]):
        row = {"plant": plant, "controller": ctl}
        for sname in dict.fromkeys(summary["scenario"]):
            s = summary[(summary.scenario == sname) & (summary.controller == ctl)].iloc[0]
            row[f"MAE {sname}"] = f"{s['mae_mean']:.3g} ± {s['mae_ci']:.2g}" + (
                f" ({int(s['diverged'])} diverged)" if s["diverged"] else "")
            d = numbers[(numbers.scenario == sname) & (numbers.controller == ctl) & (numbers.metric == "mae")]
            row[f"vs IMFAPC {sname}"] = "—" if d.empty else f"{d['relative'].iloc[0]:+.0%} (p {_p(d['p_t'].iloc[0])})"
        rows.append(row)
    return pd.DataFrame(rows)


def _p(value: float) -> str:
    if value != value:  # NaN
        return "n/a"
    return "< 1e-4" if value < 1e-4 else f"{value:.2g}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/baselines"))
    p.add_argument("--seeds", type=int, default=None, help="override the studies' seed count")
    p.add_argument("--quick", action="store_true", help="3 seeds, 200 steps (a smoke run)")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    import_plugin(str(HERE / "lti_model.py"))
    tables = []
    for plant in ("paper", "lti"):
        study = load_study(HERE / f"{plant}.toml")
        if args.quick or args.seeds is not None:
            study = dataclasses.replace(study, seeds=tuple(range(3 if args.quick else args.seeds)))
        if args.quick:
            study = dataclasses.replace(study, scenarios={k: dataclasses.replace(s, steps=200)
                                                          for k, s in study.scenarios.items()})
        start = time.perf_counter()
        out = run_study(study, args.out / plant, progress=sys.stderr.isatty())
        print(f"{study.name}: {out.computed} chunks run, {out.reused} reused, {time.perf_counter() - start:.0f} s",
              file=sys.stderr)
        numbers, display = paired_tables(out.runs, study.metrics)
        caption = (f"{study.name}: per-seed differences from IMFAPC (the same realizations), mean ± 95 % interval "
                   f"over {len(study.seeds)} seeds")
        (args.out / plant / "paired.md").write_text(f"{caption}\n\n" + to_markdown(display), encoding="utf-8")
        (args.out / plant / "paired.tex").write_text(to_latex(display, caption), encoding="utf-8")
        numbers.to_csv(args.out / plant / "paired.csv", index=False)
        tables.append(mae_table(plant, out.summary, numbers))
    text = to_markdown(pd.concat(tables, ignore_index=True))
    (args.out / "baselines.md").write_text(text, encoding="utf-8")
    print(text)
    print(f"wrote {args.out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
