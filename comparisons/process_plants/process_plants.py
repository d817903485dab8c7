"""Data-driven against model-based control on the field's process plants: three studies.

    python comparisons/process_plants/process_plants.py [--out DIR] [--seeds K] [--steps T]
                                                        [--only NAME[,NAME]] [--quick]

* ``tank_minimum_phase``, ``tank_non_minimum_phase``: Johansson's quadruple tank
  (``toolbox.scenarios.quadruple_tank``) at P- and P+, 600 s sampled every second;
* ``cstr``: do-mpc's CSTR (``toolbox.scenarios.cstr``), 0.5 h sampled every 0.005 h.

Each on the ideal network and on the preset's attacked one (DoS, each output's packet
arriving with probability 0.8, and a quantizer); every controller within the inputs'
range (the pumps' [0, v_max]; the CSTR's F in [5, 100], Q_dot in [-8500, 0]), measured
for every row. The controllers and their numbers are in ``plants.py`` (the data-driven
ones tuned by ``tune.py`` on design seeds 100-109); the seeds measured are 0 ... K-1.
The ideal network is deterministic (no random draw anywhere in it), so every seed is the
same run: it runs once, seed 0, and its rows stand for every seed (the smoke test checks
that seeds 0-2 agree).

Writes, per study, ``<study>/{ideal,attacked}/`` (the toolbox's tables
``table.{md,tex,csv}``, ``runs.csv`` and figures, per controller and channel and ``all``),
``<study>/paired.{md,csv}`` (per-seed differences on the attacked network against
IMFAPC, per channel: :func:`toolbox.studies.paired.paired_differences`),
``<study>/table.md`` (IAE and MAE per channel on both networks) and ``timing.json``
(CPU and wall seconds per study); prints the tables.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
import warnings
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import plants  # noqa: E402  (the studies' shared setups, beside this file)

from toolbox.errors import TheoremConditionWarning  # noqa: E402
from toolbox.studies import Study, StudyEntry, run_study  # noqa: E402
from toolbox.studies.paired import paired_differences  # noqa: E402
from toolbox.studies.tables import to_markdown  # noqa: E402

METRICS = ("iae", "ise", "mae", "max_abs_error", "tv_u", "bits", "time_at_bound", "violations")
BASELINE = "IMFAPC"


def studies(name: str, seeds: int, steps: int | None = None) -> dict[str, Study]:
    """The study ``name`` as two :class:`Study` objects: the ideal network (seed 0) and the attacked one."""
    setup = plants.SETUPS[name]()
    entries = plants.controllers(setup)
    bounds = {"u_min": setup.u_min, "u_max": setup.u_max}
    out = {}
    for net, scenario, run_seeds in (("ideal", setup.ideal, (0,)), ("attacked", setup.attacked,
                                                                     tuple(range(seeds)))):
        if steps is not None:
            scenario = dataclasses.replace(scenario, steps=steps)
        out[net] = Study(name=f"{name}_{net}", scenarios={net: scenario},
                         entries=tuple(StudyEntry(c, (net,)) for c in entries), seeds=run_seeds,
                         chunk_seeds=max(len(run_seeds), 1), metrics=METRICS, bounds=bounds)
    return out


def _p(value: float) -> str:
    if value != value:  # NaN
        return "n/a"
    return "< 1e-4" if value < 1e-4 else f"{value:.2g}"


def paired_table(runs: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The attacked network's per-seed differences from IMFAPC in IAE, per channel."""
    numbers = paired_differences(runs, BASELINE, ("iae", "mae"), by=("scenario", "channel"), layout="long")
    numbers = numbers[numbers.metric == "iae"]
    display = pd.DataFrame({
        "channel": numbers["channel"], f"controller - {BASELINE}": numbers["controller"],
        "IAE difference": [f"{d:+.3g} ± {c:.2g}" for d, c in zip(numbers["difference"], numbers["ci"])],
        "relative": [f"{r:+.0%}" for r in numbers["relative"]],
        "p (paired t)": [_p(v) for v in numbers["p_t"]], "p (Wilcoxon)": [_p(v) for v in numbers["p_wilcoxon"]],
        "pairs": numbers["pairs"]})
    return numbers, display


def summary_table(ideal: pd.DataFrame, attacked: pd.DataFrame) -> pd.DataFrame:
    """Per controller and channel: IAE and MAE on both networks (attacked: mean ± 95 % interval),
    the attacked network's time at an input bound and bound violations."""
    rows = []
    for (ctl, ch), a in attacked.groupby(["controller", "channel"], sort=False):
        i = ideal[(ideal.controller == ctl) & (ideal.channel == ch)].iloc[0]
        a = a.iloc[0]
        div = (f" ({int(a['diverged'])} diverged)" if a["diverged"] else "")
        rows.append({"controller": ctl, "channel": ch, "IAE ideal": f"{i['iae_mean']:.4g}",
                     "IAE attacked": f"{a['iae_mean']:.4g} ± {a['iae_ci']:.2g}{div}",
                     "MAE ideal": f"{i['mae_mean']:.3g}", "MAE attacked": f"{a['mae_mean']:.3g} ± {a['mae_ci']:.2g}",
                     "at bound (attacked)": f"{a['time_at_bound_mean']:.0%}",
                     "violations": f"{a['violations_mean']:.3g}"})
    return pd.DataFrame(rows)


def run(name: str, out: Path, seeds: int, steps: int | None, figures: bool = True) -> dict:
    """Run one study (both networks), write its tables; returns its timing."""
    start, cpu = time.perf_counter(), time.process_time()
    parts = studies(name, seeds, steps)
    outputs = {net: run_study(study, out / name / net, store=False, figures=figures) for net, study in parts.items()}
    numbers, display = paired_table(outputs["attacked"].runs)
    caption = (f"{name}, attacked network: per-seed IAE differences from {BASELINE} (the same attack and quantizer "
               f"realization for every controller), mean ± 95 % interval over {seeds} seeds")
    (out / name / "paired.md").write_text(f"{caption}\n\n{to_markdown(display)}\n", encoding="utf-8")
    numbers.to_csv(out / name / "paired.csv", index=False)
    table = summary_table(outputs["ideal"].summary, outputs["attacked"].summary)
    text = (f"{name}: IAE and MAE per output channel (`all`: the channels together), the ideal network (deterministic) "
            f"and the attacked one (mean ± 95 % interval over {seeds} seeds)\n\n{to_markdown(table)}\n")
    (out / name / "table.md").write_text(text, encoding="utf-8")
    timing = {"study": name, "seeds": seeds, "wall_s": round(time.perf_counter() - start, 1),
              "cpu_s": round(time.process_time() - cpu, 1)}
    print(text + "\n" + caption + "\n\n" + to_markdown(display) + "\n")
    print(f"{name}: {timing['wall_s']} s wall, {timing['cpu_s']} s CPU", file=sys.stderr)
    return timing


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/process_plants"))
    p.add_argument("--seeds", type=int, default=100)
    p.add_argument("--steps", type=int, default=None, help="override the presets' steps (a shorter run)")
    p.add_argument("--only", default=",".join(plants.STUDIES), help="studies to run, comma-separated")
    p.add_argument("--quick", action="store_true", help="3 seeds, 60 steps, no figures (a smoke run)")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    seeds, steps = (3, 60) if args.quick else (args.seeds, args.steps)
    names = args.only.split(",")
    unknown = [n for n in names if n not in plants.STUDIES]
    if unknown:
        p.error(f"unknown study {unknown[0]!r}; the studies: {', '.join(plants.STUDIES)}")
    timings = [run(name, args.out, seeds, steps, figures=not args.quick) for name in names]
    (args.out / "timing.json").write_text(json.dumps(timings, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
