"""Tune the ``paper`` presets that diverge on the paper scenarios, then check every preset.

    python comparisons/tuning/paper_presets.py [--out DIR] [--quick]

``PFDLMFAC.paper_literal()`` and ``FFDLMFAC.paper_literal()`` (Section 4.1's estimator
parameters with ``mu = 1e-4``, ``L = 3`` and ``(Ly, Lu) = (1, 2)``) diverge on most seeds
of ``toolbox.scenarios.paper()``. ``mu`` is the one of the paper's numbers that breaks
Theorem 2's ``mu > eta**2 / 16`` (stated for law (22)), so it is the one tuned; ``eta``,
``lam``, ``eps``, ``phi0``, ``rho`` and the orders stay as they are. Four stages:

1. **Design** on seeds 1000-1049, on both paper scenarios (``paper(disturbance=False)``
   and ``paper(disturbance=True)``), each preset behind its own receiver (zero on loss,
   plain quantizer): ``mu`` over the decades of :data:`MU_GRID`, from the paper's 1e-4 to
   10. The grid stops at 10: for larger ``mu`` the estimate barely moves from ``phi0``
   (``mu`` much larger than ``||ΔH||^2`` freezes it) and the law is no longer adaptive.
2. **Selection**: per preset, among the grid points with no diverged design run in
   either scenario, the lowest mean MAE (the mean of the two scenarios' mean MAEs).
   ``edge`` flags a choice at either end of the grid. :data:`BEYOND` is run on the design
   seeds as information (what the grid's upper end leaves out), never as a candidate.
3. **Measurement** of the chosen and the literal settings on seeds 0-99 (disjoint from
   the design seeds), on both paper scenarios, on the ideal network
   (``ideal(paper(disturbance=True))``, as the baselines study) and behind IMFAPC's
   receiver (hold-last + encoder/decoder, the baselines study's receiver for them).
   Only these numbers are quoted.
4. **Check** of every registered preset's ``paper`` variant (NMPC: ``nominal`` and
   ``oracle``; IMFAPC also ``robust``) on the same 100 measurement seeds of both paper
   scenarios: diverged runs and MAE. ``--quick`` leaves out the slow optimizer-based
   presets (NMPC, DeePC, ConstrainedIMFAPC: several minutes on two cores; the test
   suite checks them at fewer seeds, ``tests/controllers/test_paper_presets.py``).

The script also says whether the ``paper`` variants in ``toolbox/controllers/presets.py``
hold the selected ``mu``. Writes ``design.csv``, ``beyond.csv``, ``chosen.csv``,
``measured.csv``, ``check.csv`` and ``paper_presets.md`` (all tables) to DIR (default
``results/tuning``) and prints the tables.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import toolbox
from toolbox.controllers import FFDLMFAC, PFDLMFAC, ControllerPreset
from toolbox.errors import TheoremConditionWarning
from toolbox.metrics import summarize
from toolbox.network import Receiver
from toolbox.registry import kinds
from toolbox.studies.tables import to_markdown

DESIGN_SEEDS = tuple(range(1000, 1050))
MEASUREMENT_SEEDS = tuple(range(100))
#: The design grid of ``mu`` (decades from the paper's 1e-4).
MU_GRID = (1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0)
#: Beyond the grid, run on the design seeds for information only.
BEYOND = (100.0, 1e4)
TUNED = (PFDLMFAC, FFDLMFAC)
#: Presets whose 100-seed check takes minutes (left out by --quick).
SLOW = ("ConstrainedIMFAPC", "NMPC", "DeePC")


def scenarios() -> dict[str, toolbox.Scenario]:
    """The two paper scenarios, by the names the tables use."""
    return {"paper": toolbox.scenarios.paper(disturbance=False),
            "disturbed": toolbox.scenarios.paper(disturbance=True)}


def runs(controller, scenario, seeds, columns) -> pd.DataFrame:
    """One row per seed (``Results.metrics()``) with the ``columns`` mapping's values added."""
    table = toolbox.simulate(scenario, controller, seeds).metrics()
    return table.assign(**columns)


def design(mus, seeds) -> pd.DataFrame:
    """Mean MAE and diverged runs per preset, ``mu`` and scenario on ``seeds``."""
    tables = [runs(preset.paper_literal(mu=mu), scenario, seeds, dict(preset=preset.name, mu=mu, scenario=name))
              for preset in TUNED for mu in mus for name, scenario in scenarios().items()]
    return summarize(pd.concat(tables, ignore_index=True), by=("preset", "mu", "scenario"), metrics=("mae",))


def wide(summary: pd.DataFrame) -> pd.DataFrame:
    """One row per preset and ``mu``: each scenario's diverged count and MAE, and their mean."""
    rows = []
    for (preset, mu), group in summary.groupby(["preset", "mu"], sort=False):
        row = {"preset": preset, "mu": mu}
        for _, r in group.iterrows():
            row[f"{r['scenario']} diverged"] = int(r["diverged"])
            row[f"{r['scenario']} MAE"] = _cell(r["mae_mean"], r["mae_ci"])
        row["diverged"] = int(group["diverged"].sum())
        row["mean MAE"] = float(group["mae_mean"].mean()) if row["diverged"] == 0 else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


def select(table: pd.DataFrame) -> pd.DataFrame:
    """Per preset, the ``mu`` with the lowest mean MAE among those with no diverged design run."""
    chosen = []
    for preset, group in table.groupby("preset", sort=False):
        ok = group[group["diverged"] == 0]
        if ok.empty:
            raise SystemExit(f"{preset}: every grid point diverged on some design seed")
        best = ok.loc[ok["mean MAE"].idxmin()]
        chosen.append({"preset": preset, "mu": float(best["mu"]), "design mean MAE": float(best["mean MAE"]),
                       "edge": best["mu"] in (min(MU_GRID), max(MU_GRID))})
    return pd.DataFrame(chosen)


def measure(chosen: pd.DataFrame, seeds) -> pd.DataFrame:
    """The chosen and the literal settings on ``seeds``: both paper scenarios, the ideal
    network, and behind IMFAPC's receiver."""
    imfapc_receiver = Receiver("hold", "encoder")
    settings = {"paper": toolbox.scenarios.paper(disturbance=False),
                "disturbed": toolbox.scenarios.paper(disturbance=True),
                "ideal": toolbox.scenarios.ideal(toolbox.scenarios.paper(disturbance=True))}
    tables = []
    for _, c in chosen.iterrows():
        preset = kinds("controller")[c["preset"]]
        for variant, mu in (("tuned", c["mu"]), ("paper_literal", preset.variants["paper_literal"]["mu"])):
            for receiver, extra in (("own", {}), ("IMFAPC's", {"receiver": imfapc_receiver})):
                for name, scenario in settings.items():
                    if receiver != "own" and name == "ideal":
                        continue  # the receiver does nothing on the ideal network
                    tables.append(runs(preset.paper_literal(mu=mu, **extra), scenario, seeds,
                                       dict(preset=c["preset"], variant=variant, mu=mu, receiver=receiver,
                                            scenario=name)))
    return summarize(pd.concat(tables, ignore_index=True), by=("preset", "variant", "mu", "receiver", "scenario"),
                     metrics=("mae",))


def check(seeds, quick: bool) -> pd.DataFrame:
    """Every registered preset's ``paper`` variant (NMPC: ``nominal``, ``oracle``; IMFAPC also
    ``robust``; PFDL/FFDL also ``paper_literal``) on ``seeds`` of both paper scenarios."""
    tables = []
    for name, preset in kinds("controller").items():
        if not isinstance(preset, ControllerPreset) or (quick and name in SLOW):
            continue
        for variant in preset.variants:
            if variant not in ("paper", "paper_literal", "robust", "nominal", "oracle"):
                continue  # the book examples' presets are for the book's plants
            for scenario_name, scenario in scenarios().items():
                start = time.perf_counter()
                table = runs(preset.variant(variant), scenario, seeds,
                             dict(preset=name, variant=variant, scenario=scenario_name))
                table["seconds"] = time.perf_counter() - start
                tables.append(table)
                print(f"  {name}.{variant} on {scenario_name}: {int(table['diverged'].sum())} diverged, "
                      f"{table['seconds'].iloc[0]:.1f} s", flush=True)
    frame = pd.concat(tables, ignore_index=True)
    summary = summarize(frame, by=("preset", "variant", "scenario"), metrics=("mae",))
    seconds = frame.groupby(["preset", "variant", "scenario"], sort=False)["seconds"].first().to_numpy()
    return summary.assign(seconds=seconds)


def _display(frame: pd.DataFrame) -> pd.DataFrame:
    """``mu`` as ``%g``, the mean MAEs to four digits (the CSV files keep full precision)."""
    out = frame.copy()
    out["mu"] = [f"{mu:g}" for mu in out["mu"]]
    for column in ("mean MAE", "design mean MAE"):
        if column in out:
            out[column] = ["n/a" if not np.isfinite(x) else f"{x:.4g}" for x in out[column]]
    return out


def _cell(mean: float, half: float) -> str:
    if not np.isfinite(mean):
        return "n/a"
    return f"{mean:.3g} ± {half:.2g}" if np.isfinite(half) else f"{mean:.3g}"


def _measured_table(summary: pd.DataFrame) -> pd.DataFrame:
    frame = summary.assign(MAE=[_cell(m, h) for m, h in zip(summary["mae_mean"], summary["mae_ci"])])
    return _display(frame)[["preset", "variant", "mu", "receiver", "scenario", "diverged", "runs", "MAE"]]


def _check_table(summary: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (preset, variant), group in summary.groupby(["preset", "variant"], sort=False):
        row = {"preset": preset, "variant": variant}
        for _, r in group.iterrows():
            row[f"{r['scenario']} diverged"] = f"{int(r['diverged'])} / {int(r['runs'])}"
            row[f"{r['scenario']} MAE"] = _cell(r["mae_mean"], r["mae_ci"])
        row["seconds"] = f"{group['seconds'].sum():.1f}"
        rows.append(row)
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/tuning"))
    p.add_argument("--quick", action="store_true", help="leave the slow presets out of the check (stage 4)")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)  # the literal mu = 1e-4 breaks it, on purpose
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    text = []

    grid = wide(design(MU_GRID, DESIGN_SEEDS))
    chosen = select(grid)
    beyond = wide(design(BEYOND, DESIGN_SEEDS))
    grid.to_csv(out / "design.csv", index=False)
    chosen.to_csv(out / "chosen.csv", index=False)
    beyond.to_csv(out / "beyond.csv", index=False)
    text += [f"### design: seeds {DESIGN_SEEDS[0]}-{DESIGN_SEEDS[-1]}, each preset behind its own receiver "
             "(MAE mean ± 95 % interval over the runs that did not diverge)", "", to_markdown(_display(grid)), "",
             "### chosen (no diverged design run, lowest mean MAE of the two scenarios)", "",
             to_markdown(_display(chosen)), "",
             "### beyond the grid (design seeds; information, not candidates)", "", to_markdown(_display(beyond)), ""]
    for _, c in chosen.iterrows():
        have = kinds("controller")[c["preset"]].variants["paper"]["mu"]
        note = "holds it" if have == c["mu"] else f"holds mu = {have:g}, not the selected {c['mu']:g}"
        text.append(f"- presets.py: {c['preset']}.paper() {note}")
    text.append("")

    measured = measure(chosen, MEASUREMENT_SEEDS)
    measured.to_csv(out / "measured.csv", index=False)
    text += [f"### measured: seeds {MEASUREMENT_SEEDS[0]}-{MEASUREMENT_SEEDS[-1]}", "",
             to_markdown(_measured_table(measured)), ""]

    print("check: every preset's paper variant", flush=True)
    checked = check(MEASUREMENT_SEEDS, args.quick)
    checked.to_csv(out / "check.csv", index=False)
    text += [f"### check: every preset on seeds {MEASUREMENT_SEEDS[0]}-{MEASUREMENT_SEEDS[-1]} of both paper "
             "scenarios, behind its own receiver (seconds: both scenarios, on this machine)"
             + (" (--quick: without " + ", ".join(SLOW) + ")" if args.quick else ""), "",
             to_markdown(_check_table(checked))]

    (out / "paper_presets.md").write_text("\n".join(text) + "\n", encoding="utf-8")
    print("\n".join(text))
    print(f"wrote {out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
