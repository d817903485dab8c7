"""The robust variant against IMFAPC across the arrival probability, seed by seed.

    python comparisons/robust/robust_vs_imfapc.py [--out DIR] [--store DIR] [--backend joblib]

Runs ``comparisons/sweeps/attack_rate_robust.toml`` (reusing its results store: by
default the one ``python -m toolbox run`` writes, ``results/attack_rate_robust/store``)
and writes ``robust_vs_imfapc.{md,csv}`` to DIR (default ``results/robust``): per
scenario and h̄, the diverged runs and MAE of IMFAPC and of the robust variant (both
``stale`` laws), the ratio of the means (only where no IMFAPC run diverged) and the per-seed difference robust − IMFAPC
over the seeds where neither diverged (mean ± 95 % interval, Wilcoxon p). The table
is printed.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import pandas as pd

from toolbox.errors import TheoremConditionWarning
from toolbox.studies import load_study, run_study
from toolbox.studies.paired import paired_differences
from toolbox.studies.tables import to_markdown

STUDY = Path(__file__).resolve().parents[1] / "sweeps" / "attack_rate_robust.toml"
KEY = "network.attack.arrival_prob"
VARIANTS = ("IMFAPC robust", "IMFAPC robust (predict)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/robust"))
    p.add_argument("--store", type=Path, default=Path("results/attack_rate_robust/store"))
    p.add_argument("--backend", default="serial", choices=["serial", "joblib", "dask"])
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    study = load_study(STUDY)
    runs = run_study(study, None, store=args.store, backend=args.backend).runs
    runs = runs[runs["controller"].isin(("IMFAPC", *VARIANTS))]
    paired = paired_differences(runs, "IMFAPC", ["mae"], by=("scenario", KEY))
    rows = []
    for (scenario, hbar), group in runs.groupby(["scenario", KEY], sort=False):
        base = group[group["controller"] == "IMFAPC"]
        row = {"scenario": scenario, "h̄": hbar, "IMFAPC diverged": int(base["diverged"].sum()),
               "IMFAPC MAE": _mean(base)}
        for v in VARIANTS:
            runs_v = group[group["controller"] == v]
            d = paired[(paired["scenario"] == scenario) & (paired[KEY] == hbar) & (paired["controller"] == v)].iloc[0]
            row[f"{v} diverged"] = int(runs_v["diverged"].sum())
            row[f"{v} MAE"] = _mean(runs_v)
            ratio = runs_v.loc[~runs_v["diverged"], "mae"].mean() / base.loc[~base["diverged"], "mae"].mean()
            # a ratio over IMFAPC's survivors only would flatter it: none where any IMFAPC run diverged
            row[f"{v} / IMFAPC"] = f"{ratio:.2f}" if not base["diverged"].any() else "n/a"
            row[f"{v} − IMFAPC, paired"] = (f"{d.mae_diff:+.3g} ± {d.mae_ci:.2g} (p {d.mae_wilcoxon_p:.1g}, "
                                            f"{d.pairs} pairs)" if d.pairs else "no pair")
        rows.append(row)
    table = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out / "robust_vs_imfapc.csv", index=False)
    text = to_markdown(table)
    (args.out / "robust_vs_imfapc.md").write_text(text, encoding="utf-8")
    print(text)
    return 0


def _mean(group: pd.DataFrame) -> str:
    ok = group.loc[~group["diverged"], "mae"].to_numpy()
    if ok.size == 0:
        return "n/a"
    from toolbox.metrics import mean_interval

    mean, half, _ = mean_interval(ok)
    return f"{mean:.3g} ± {half:.2g}"


if __name__ == "__main__":
    raise SystemExit(main())
