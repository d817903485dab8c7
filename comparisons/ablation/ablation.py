"""The receiver ablation with paired differences against IMFAPC.

    python comparisons/ablation/ablation.py [--out DIR] [--seeds K] [--backend joblib]

Runs ``ablation.toml`` (the same chunks and results store as ``python -m toolbox run
comparisons/ablation/ablation.toml``) and writes to DIR (default ``results/ablation``):

* ``table.{md,csv,tex}``, ``runs.csv``: mean ± 95 % interval per scenario and receiver;
* ``paired.{md,csv}``: per-seed differences receiver − IMFAPC (same attack and
  disturbance realizations), mean ± 95 % interval, paired t-test and Wilcoxon p.

Both tables are printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings
from pathlib import Path

from toolbox.errors import TheoremConditionWarning
from toolbox.studies import load_study, run_study
from toolbox.studies.paired import paired_differences, paired_table
from toolbox.studies.tables import to_markdown

HERE = Path(__file__).resolve().parent
BASELINE = "IMFAPC (hold, encoder)"
METRICS = ("mae", "rmse", "max_abs_error", "bits")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/ablation"))
    p.add_argument("--seeds", type=int, default=None, help="run seeds 0 ... K-1 instead of the study's")
    p.add_argument("--backend", default="serial", choices=["serial", "joblib", "dask"])
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    study = load_study(HERE / "ablation.toml")
    if args.seeds is not None:
        study = dataclasses.replace(study, seeds=tuple(range(args.seeds)))
    out = run_study(study, args.out, figures=False, backend=args.backend)
    paired = paired_differences(out.runs, BASELINE, METRICS)
    display = paired_table(paired, METRICS, tests=("mae", "rmse"))
    paired.to_csv(args.out / "paired.csv", index=False)
    (args.out / "paired.md").write_text(to_markdown(display), encoding="utf-8")
    print(f"{study.name}: mean ± 95 % interval over {len(study.seeds)} seeds\n")
    print(to_markdown(out.display))
    print(f"per-seed differences: controller − {BASELINE}\n")
    print(to_markdown(display))
    print(f"wrote {args.out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
