"""Equal bandwidth: MAE against total bits per sample for every receiver of the ablation.

    python comparisons/bandwidth/equal_bits.py [--out DIR] [--backend joblib] [--workers 2]

A bounded quantizer with ``L_q = 2**(b - 1) - 1`` levels costs exactly ``b`` bits per
sample and channel; a plain receiver has one channel, an encoder receiver two (``y`` and
``Δy``), so the total budget is ``B = b`` or ``B = 2 b``. At each budget the quantizer step
(and for the encoders the scaling shape) is a nuisance parameter that decides whether
the quantizer saturates or wastes resolution, so comparing receivers at one fixed step
would compare a tuned receiver with a mistuned one. Hence three stages:

1. **Tuning** on design seeds 0-49, paper scenario without disturbance:
   ``tune_plain.toml`` (L_q × step) and ``tune_encoder.toml`` (L_q × step × scaling),
   run as ordinary studies (results store in DIR/tune_plain, DIR/tune_encoder: an
   interrupted run resumes).
2. **Selection**: per controller and budget, the grid point with the lowest mean MAE
   among those where no design run diverged.
3. **Validation** of every chosen configuration on the disjoint seeds 1000-1099, on both
   paper scenarios (without and with the disturbance), beside the same controllers with
   the paper's unbounded unit quantizer (υ = 1/t) on the same seeds. Only these numbers
   are quoted.

Writes to DIR (default ``results/bandwidth``): ``design.csv`` (every grid point),
``chosen.csv``, ``validation_runs.csv``, ``equal_bits.{md,csv}`` (with the per-seed
differences at equal bits) and ``equal_bits_<scenario>.png`` (MAE against total bits
with 95 % bands; the unbounded quantizer's points as markers); prints the tables.
``docs/figures/equal_bits_paper.png`` is the figure of the default run.
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import toolbox
from toolbox.errors import TheoremConditionWarning
from toolbox.metrics import summarize
from toolbox.plotting import save_figure
from toolbox.studies import Study, StudyEntry, load_study, run_study
from toolbox.studies.paired import paired_differences
from toolbox.studies.sweep_figures import plot_metric_sweep
from toolbox.studies.tables import to_markdown

HERE = Path(__file__).resolve().parent
VALIDATION_SEEDS = tuple(range(1000, 1100))
#: Display order: the four receivers of the ablation, then the robust law on the hold receivers.
ORDER = ("QDDMFAPC", "MFAPC", "EncodedMFAPC", "IMFAPC", "MFAPC robust", "IMFAPC robust")


def tune(name: str, out: Path, backend: str, workers: int | None):
    """Run one design grid; returns the study and its summary (one row per point and controller)."""
    study = load_study(HERE / f"{name}.toml")
    result = run_study(study, out / name, figures=False, backend=backend, workers=workers)
    return study, result.summary


def select(study, summary: pd.DataFrame) -> list[dict]:
    """The best point per controller and total budget (lowest mean MAE, no divergence).

    ``edge`` flags a chosen step at either end of the grid (the optimum may lie outside).
    """
    steps = next(a.values for a in study.grid if a.key == "network.quantizer.step")
    ok = summary[(summary["diverged"] == 0) & np.isfinite(summary["mae_mean"])]
    chosen = []
    for (label, bits), group in ok.groupby(["controller", "bits_mean"], sort=False):
        best = group.loc[group["mae_mean"].idxmin()]
        scenario, controllers = study.resolved("paper", int(best["point"]))
        controller = next(c for c in controllers if c.label == label)
        scaling = type(controller.receiver.scaling).__name__ if controller.receiver.coding == "encoder" else "-"
        if scaling == "GeometricScaling":
            s = controller.receiver.scaling
            scaling = f"max({s.floor:g}, {s.ratio:g}^t)"
        step = scenario.network.quantizer.step
        chosen.append(dict(controller=label, bits=int(bits), step=step, edge=step in (min(steps), max(steps)),
                           levels=int(scenario.network.quantizer.levels), scaling=scaling,
                           design_mae=float(best["mae_mean"]), design_ci=float(best["mae_ci"]),
                           quantizer=scenario.network.quantizer, built=controller))
    return chosen


def validation_study(chosen: list[dict]) -> tuple[Study, dict]:
    """One study: every chosen configuration on its own pair of scenarios, plus the unbounded references."""
    paper = {False: toolbox.scenarios.paper(disturbance=False), True: toolbox.scenarios.paper(disturbance=True)}
    scenarios, entries, where = {}, [], {}
    for i, c in enumerate(chosen):
        names = []
        for dist, base in paper.items():
            name = f"c{i:03d}-{'disturbed' if dist else 'paper'}"
            network = dataclasses.replace(base.network, quantizer=c["quantizer"])
            scenarios[name] = dataclasses.replace(base, network=network)
            names.append(name)
            where[name] = "disturbed" if dist else "paper"
        label = f"{c['controller']} @ {c['bits']} bits"
        entries.append(StudyEntry(c["built"].replace(label=label), tuple(names)))
    references = {}
    for dist, base in paper.items():
        name = f"unbounded-{'disturbed' if dist else 'paper'}"
        scenarios[name] = base
        where[name] = "disturbed" if dist else "paper"
    for label in ORDER:
        references[label] = _reference(label).replace(label=f"{label} @ unbounded")
        entries.append(StudyEntry(references[label], ("unbounded-paper", "unbounded-disturbed")))
    study = Study(name="bandwidth_validation", scenarios=scenarios, entries=tuple(entries), seeds=VALIDATION_SEEDS,
                  metrics=("mae", "rmse", "bits"))
    return study, where


def _reference(label: str):
    from toolbox.controllers import IMFAPC, MFAPC, QDDMFAPC, EncodedMFAPC

    return {"QDDMFAPC": QDDMFAPC.paper(), "MFAPC": MFAPC.paper(), "EncodedMFAPC": EncodedMFAPC.paper(),
            "IMFAPC": IMFAPC.paper(), "MFAPC robust": MFAPC.paper(stale="hold", gate_estimator=True),
            "IMFAPC robust": IMFAPC.robust()}[label]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/bandwidth"))
    p.add_argument("--backend", default="serial", choices=["serial", "joblib", "dask"])
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--dpi", type=int, default=90, help="figure resolution (default 90)")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    out = args.out
    chosen, design = [], []
    for name in ("tune_plain", "tune_encoder"):
        study, summary = tune(name, out, args.backend, args.workers)
        design.append(summary.assign(grid=name))
        chosen += select(study, summary)
    out.mkdir(parents=True, exist_ok=True)
    pd.concat(design, ignore_index=True).to_csv(out / "design.csv", index=False)
    pd.DataFrame([{k: v for k, v in c.items() if k not in ("quantizer", "built")} for c in chosen]).to_csv(
        out / "chosen.csv", index=False)

    study, where = validation_study(chosen)
    result = run_study(study, out / "validation", figures=False, backend=args.backend, workers=args.workers)
    runs = result.runs.copy()
    runs["setting"] = runs["scenario"]
    runs["scenario"] = runs["setting"].map(where)
    runs["budget"] = runs["controller"].str.split(" @ ").str[1]
    runs["controller"] = runs["controller"].str.split(" @ ").str[0]
    runs.to_csv(out / "validation_runs.csv", index=False)
    bounded = runs[runs["budget"] != "unbounded"]
    summary = summarize(bounded, by=("scenario", "controller", "bits"), metrics=("mae", "rmse"))
    refs = summarize(runs[runs["budget"] == "unbounded"], by=("scenario", "controller"), metrics=("mae", "bits"))
    info = {(c["controller"], c["bits"]): c for c in chosen}
    summary["step"] = [info[c, int(b)]["step"] for c, b in zip(summary["controller"], summary["bits"])]
    summary["scaling"] = [info[c, int(b)]["scaling"] for c, b in zip(summary["controller"], summary["bits"])]
    summary["design_mae"] = [info[c, int(b)]["design_mae"] for c, b in zip(summary["controller"], summary["bits"])]
    summary.to_csv(out / "equal_bits.csv", index=False)
    refs.to_csv(out / "unbounded.csv", index=False)

    text = [f"MAE on validation seeds {VALIDATION_SEEDS[0]}-{VALIDATION_SEEDS[-1]} (mean ± 95 % interval; "
            "k div.: k of 100 diverged) at each total budget, with the step and scaling chosen on design "
            "seeds 0-49", ""]
    for scenario in ("paper", "disturbed"):
        rows, ref = summary[summary["scenario"] == scenario], refs[refs["scenario"] == scenario]
        text += [f"### {scenario}", "", _wide(rows, ref)]
        save_figure(_figure(rows, ref, scenario), out / f"equal_bits_{scenario}.png", dpi=args.dpi)
    text += ["### per-seed differences at equal total bits (validation seeds; mean ± 95 % interval, Wilcoxon p)", "",
             to_markdown(_paired(bounded))]
    columns = ("controller", "bits", "levels", "step", "edge", "scaling", "design_mae")
    text += ["### chosen configurations (step; scaling for the encoders)", "",
             to_markdown(pd.DataFrame([{k: c[k] for k in columns} for c in chosen]))]
    (out / "equal_bits.md").write_text("\n".join(text), encoding="utf-8")
    print("\n".join(text))
    print(f"wrote {out}/")
    return 0


#: Differences a − b at the budgets both can use: the encoder against one plain channel, and the robust law.
PAIRS = (("IMFAPC", "MFAPC"), ("IMFAPC robust", "MFAPC robust"), ("IMFAPC robust", "IMFAPC"),
         ("MFAPC robust", "MFAPC"))


def _paired(runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for a, b in PAIRS:
        sub = runs[runs["controller"].isin((a, b))]
        paired = paired_differences(sub, b, ["mae"], by=("scenario", "bits"))
        for _, r in paired[paired["controller"] == a].iterrows():
            if r["pairs"] + r["excluded"] == 0:
                continue
            rows.append({"scenario": r["scenario"], "total bits": int(r["bits"]), "difference": f"{a} − {b}",
                         "ΔMAE": f"{r['mae_diff']:+.3g} ± {r['mae_ci']:.2g}",
                         "Wilcoxon p": f"{r['mae_wilcoxon_p']:.1g}", "pairs": int(r["pairs"])})
    return pd.DataFrame(rows).sort_values(["scenario", "difference", "total bits"], kind="stable")


def _cell(mean, half, diverged) -> str:
    if not np.isfinite(mean):
        return "n/a"
    return f"{mean:.3g} ± {half:.2g}" + (f" ({diverged} div.)" if diverged else "")


def _wide(summary: pd.DataFrame, refs: pd.DataFrame) -> str:
    labels = [c for c in ORDER if c in set(summary["controller"])]
    rows = []
    for bits in sorted(summary["bits"].unique()):
        row = {"total bits": int(bits)}
        for label in labels:
            r = summary[(summary["controller"] == label) & (summary["bits"] == bits)]
            row[label] = "—" if r.empty else _cell(r["mae_mean"].item(), r["mae_ci"].item(), int(r["diverged"].item()))
        rows.append(row)
    row = {"total bits": "unbounded, step 1, υ = 1/t"}
    for label in labels:
        r = refs[refs["controller"] == label]
        if r.empty:
            row[label] = "—"
            continue
        cell = _cell(r["mae_mean"].item(), r["mae_ci"].item(), int(r["diverged"].item()))
        row[label] = f"{cell} at {r['bits_mean'].item():.3g} bits"
    rows.append(row)
    return to_markdown(pd.DataFrame(rows))


def _figure(summary: pd.DataFrame, refs: pd.DataFrame, scenario: str):
    frame = summary.rename(columns={"bits": "total bits per sample"})
    frame["order"] = frame["controller"].map({c: i for i, c in enumerate(ORDER)})
    frame = frame.sort_values(["order", "total bits per sample"]).reset_index(drop=True)
    fig = plot_metric_sweep(frame, "total bits per sample", "mae", logy=True,
                            title=f"{scenario}: MAE at equal bandwidth (validation seeds, step tuned per budget)")
    ax = fig.axes[0]
    colors = {line.get_label(): line.get_color() for line in ax.get_lines()}
    for _, r in refs.iterrows():
        ax.errorbar(r["bits_mean"], r["mae_mean"], yerr=r["mae_ci"], fmt="*", ms=9, capsize=2,
                    color=colors.get(r["controller"], "k"))
    ax.plot([], [], "k*", ms=9, label="unbounded quantizer (υ = 1/t)")
    ax.legend(fontsize=7, ncols=2)
    return fig


if __name__ == "__main__":
    raise SystemExit(main())
