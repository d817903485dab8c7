"""Data-driven against model-based control on the field's process plants: three studies.

    python comparisons/process_plants/process_plants.py [--out DIR] [--seeds K] [--steps T]
                                                        [--only NAME[,NAME]] [--workers W] [--quick]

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

Writes, per study, ``<study>/{ideal,attacked}/{data_driven,model_based}/`` (the toolbox's
tables ``table.{md,tex,csv}``, ``runs.csv``, figures and a results store, per controller
and channel and ``all``; the two groups are separate studies so that re-tuning the
data-driven laws reruns only theirs), ``<study>/{ideal,attacked}/runs.csv`` (both groups),
``<study>/paired.{md,csv}`` (per-seed differences on the attacked network against
IMFAPC, per channel: :func:`toolbox.studies.paired.paired_differences`),
``<study>/table.md`` (IAE and MAE per channel on both networks) and ``timing_<groups>.json``
(CPU and wall seconds per study); prints the tables.

``--workers W`` runs each part's seed chunks in ``W`` local processes (the toolbox's
``joblib`` backend, the ``distributed`` extra): the attacked network's seeds are two
chunks (``W`` with more workers), each with every row, so two workers halve the wall time;
the rows are the same bits as a serial run (a seed's result does not depend on its chunk).
The CPU seconds in the timing are then this process's only (the workers' are not
counted); the wall seconds are the study's.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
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


#: The rows of a study in two groups, each its own :class:`Study` (and results store), so that
#: re-tuning the data-driven laws reruns only their group.
GROUPS = ("data_driven", "model_based")


def studies(name: str, seeds: int, steps: int | None = None, parts: int = 2) -> dict[tuple[str, str], Study]:
    """The study ``name`` as :class:`Study` objects by (network, group): the ideal network
    (seed 0) and the attacked one (seeds 0 ... seeds-1), the data-driven rows (the MFAC
    family, IMFAPC, DeePC) and the model-based ones (NMPC exact and mismatched, PID, LQI).

    The attacked network's seeds run in ``parts`` chunks (a chunk holds every row of its
    seeds, so chunks are what workers share out); two by default, so that a serial run and
    one on two workers are the same study and share a results store."""
    setup = plants.SETUPS[name]()
    rows = {"data_driven": plants.data_driven_rows(setup), "model_based": plants.model_based(setup)}
    bounds = {"u_min": setup.u_min, "u_max": setup.u_max}
    out = {}
    for net, scenario, run_seeds in (("ideal", setup.ideal, (0,)), ("attacked", setup.attacked,
                                                                     tuple(range(seeds)))):
        if steps is not None:
            scenario = dataclasses.replace(scenario, steps=steps)
        for group in GROUPS:
            out[net, group] = Study(name=f"{name}_{net}_{group}", scenarios={net: scenario},
                                    entries=tuple(StudyEntry(c, (net,)) for c in rows[group]), seeds=run_seeds,
                                    chunk_seeds=max(math.ceil(len(run_seeds) / parts), 1), metrics=METRICS,
                                    bounds=bounds)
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


def run(name: str, out: Path, seeds: int, steps: int | None, figures: bool = True, store: bool = True,
        groups=GROUPS, workers: int = 1) -> dict:
    """Run one study (both networks, both groups), write its tables; returns its timing. With
    ``store`` each part resumes from its results store (a part whose controllers, scenario and
    seeds are unchanged is read back, not rerun: the timing is then the reading's); ``workers``
    above 1 runs each part's controllers in that many local processes."""
    start, cpu = time.perf_counter(), time.process_time()
    parts = {key: study for key, study in studies(name, seeds, steps, parts=max(2, workers)).items()
             if key[1] in groups}
    outputs, part_times = {}, []
    for key, study in parts.items():
        t0, c0 = time.perf_counter(), time.process_time()
        backend = dict(backend="joblib", workers=workers) if workers > 1 else {}
        outputs[key] = run_study(study, out / name / key[0] / key[1], figures=figures, store=store, **backend)
        part_times.append({"network": key[0], "group": key[1], "computed": outputs[key].computed > 0,
                           "wall_s": round(time.perf_counter() - t0, 1), "cpu_s": round(time.process_time() - c0, 1)})
    if set(groups) != set(GROUPS):
        return {"study": name, "seeds": seeds, "parts": part_times}
    runs = {net: pd.concat([outputs[net, g].runs for g in GROUPS], ignore_index=True) for net in ("ideal", "attacked")}
    summaries = {net: pd.concat([outputs[net, g].summary for g in GROUPS], ignore_index=True)
                 for net in ("ideal", "attacked")}
    for net, frame in runs.items():
        frame.to_csv(out / name / net / "runs.csv", index=False)
    numbers, display = paired_table(runs["attacked"])
    caption = (f"{name}, attacked network: per-seed IAE differences from {BASELINE} (the same attack and quantizer "
               f"realization for every controller), mean ± 95 % interval over {seeds} seeds")
    (out / name / "paired.md").write_text(f"{caption}\n\n{to_markdown(display)}\n", encoding="utf-8")
    numbers.to_csv(out / name / "paired.csv", index=False)
    table = summary_table(summaries["ideal"], summaries["attacked"])
    text = (f"{name}: IAE and MAE per output channel (`all`: the channels together), the ideal network (deterministic) "
            f"and the attacked one (mean ± 95 % interval over {seeds} seeds)\n\n{to_markdown(table)}\n")
    (out / name / "table.md").write_text(text, encoding="utf-8")
    timing = {"study": name, "seeds": seeds, "wall_s": round(time.perf_counter() - start, 1),
              "cpu_s": round(time.process_time() - cpu, 1), "parts": part_times}
    print(text + "\n" + caption + "\n\n" + to_markdown(display) + "\n")
    print(f"{name}: {timing['wall_s']} s wall, {timing['cpu_s']} s CPU", file=sys.stderr)
    return timing


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/process_plants"))
    p.add_argument("--seeds", type=int, default=100)
    p.add_argument("--steps", type=int, default=None, help="override the presets' steps (a shorter run)")
    p.add_argument("--only", default=",".join(plants.STUDIES), help="studies to run, comma-separated")
    p.add_argument("--quick", action="store_true", help="3 seeds, 60 steps, no figures, no store (a smoke run)")
    p.add_argument("--no-store", action="store_true", help="recompute every part (time a full run)")
    p.add_argument("--groups", default=",".join(GROUPS), help="run only these groups of rows (no tables unless both)")
    p.add_argument("--workers", type=int, default=1,
                   help="local processes per part (joblib, the distributed extra; default 1: this process)")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    seeds, steps = (3, 60) if args.quick else (args.seeds, args.steps)
    names = args.only.split(",")
    unknown = [n for n in names if n not in plants.STUDIES]
    if unknown:
        p.error(f"unknown study {unknown[0]!r}; the studies: {', '.join(plants.STUDIES)}")
    groups = tuple(args.groups.split(","))
    if not set(groups) <= set(GROUPS):
        p.error(f"--groups: one or more of {', '.join(GROUPS)}")
    if args.workers < 1:
        p.error(f"--workers: a whole number >= 1, not {args.workers}")
    timings = [run(name, args.out, seeds, steps, figures=not args.quick, store=not args.quick and not args.no_store,
                   groups=groups, workers=args.workers) for name in names]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"timing_{'_'.join(groups)}.json").write_text(json.dumps(timings, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
