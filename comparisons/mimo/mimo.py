"""The two-input two-output study: the MFAC family and IMFAPC against NMPC, DeePC, PID and LQI.

    python comparisons/mimo/mimo.py [--out DIR] [--seeds K] [--quick]

Two plants, each over an ideal network and two attacked ones (Bernoulli DoS, each
packet arriving with probability 0.8, and a quantizer step per output), the attacked
ones with independent packets (each output its own) and joint packets (one per sample),
every controller under the same input bounds (``|u_i| <= U``, measured for every row):

* ``book``: the MFAC book's Example 5.2 plant (:class:`toolbox.plants.BookExample52Plant`,
  nonlinear, time-varying input gains), set points stepping on each output in turn;
* ``lti``: Johansson's quadruple tank linearized at its minimum-phase point and sampled
  every 5 s (python-control, ``control.sample_system``), in deviation variables, steps
  of +1 V and -0.5 V on the two levels.

Writes, per plant, ``<plant>/table.{md,tex,csv}`` (per controller and channel, ``all`` =
both channels together), ``<plant>/runs.csv`` and a figure per signal with a panel per
channel (seed 0), and ``mimo.md``: the MAE over both channels of every controller on
every network. Results stores under ``<plant>/store`` let a run resume.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import control
import pandas as pd

import toolbox
from toolbox.controllers import (
    FFDLMFAC,
    IMFAPC,
    LQI,
    MFAC,
    MFAPC,
    NMPC,
    PFDLMFAC,
    PID,
    QDDMFAPC,
    ConstrainedIMFAPC,
    DeePC,
    Experiment,
)
from toolbox.controllers.nmpc.statespace import StateSpaceModel
from toolbox.errors import TheoremConditionWarning
from toolbox.network import BernoulliDoS, Network, UniformQuantizer
from toolbox.plants import BookExample52Plant, ChannelReference, ControlSystemPlant, QuadrupleTank, Steps
from toolbox.studies import Study, StudyEntry, run_study
from toolbox.studies.tables import to_markdown

METRICS = ("mae", "rmse", "max_abs_error", "tv_u", "bits", "time_at_bound", "violations")


def networks(step: float) -> dict[str, Network]:
    """The ideal network and DoS at 0.8 arrival with a quantizer of ``step`` per output."""
    attacked = dict(attack=BernoulliDoS(0.8), quantizer=UniformQuantizer(step=(step, step)))
    return {"ideal": Network.ideal(), "dos_independent": Network(**attacked, packets="independent"),
            "dos_joint": Network(**attacked, packets="joint")}


def quadruple_tank_lti(dt: float = 5.0) -> control.StateSpace:
    """Johansson's quadruple tank (IEEE TCST 8(3), 2000) linearized at P-, sampled with a zero-order hold."""
    return QuadrupleTank().linearized(dt)


def book_study(seeds: int, steps: int) -> Study:
    """The book's Example 5.2 plant from its initial state, set points 0.5 -> 0.7 -> 0.4 and 0.5 -> 0.3 -> 0.6."""
    plant = BookExample52Plant(x0=(0.5, 0.0, 0.5, 0.0))
    reference = ChannelReference((Steps(0.5, (200, 500), (0.7, 0.4)), Steps(0.5, (350, 650), (0.3, 0.6))))
    bound = 1.5
    scenarios = {name: toolbox.Scenario(plant=plant, reference=reference, network=net, steps=steps, first_step=3)
                 for name, net in networks(0.01).items()}
    data = Experiment(plant=plant, length=400, seed=11, amplitude=0.3)
    tuned = dict(mu=1.0, lam=3.0, phi0=0.5)  # lam from 0.5, 1, 3 on design seeds 100-109 (README)
    controllers = [
        MFAC.hou_5_2(),
        PFDLMFAC(L=2, **tuned, label="PFDL-MFAC"),
        FFDLMFAC(Ly=1, Lu=1, **tuned, label="FFDL-MFAC"),
        MFAPC.paper(**tuned), QDDMFAPC.paper(**tuned), IMFAPC.paper(**tuned),
        IMFAPC.robust(**tuned, label="IMFAPC robust"),
        IMFAPC.paper(**tuned, u_min=-bound, u_max=bound, label="IMFAPC saturated"),
        ConstrainedIMFAPC.paper(**tuned, u_min=-bound, u_max=bound),
        DeePC(data=data, T_ini=3, N=8, lambda_g=1.0, lambda_y=100.0, u_min=-bound, u_max=bound, label="DeePC"),
        PID(kp=0.5, ki=0.4, u_min=-bound, u_max=bound, label="PID"),
    ]
    return _study("mimo_book", scenarios, controllers, seeds, bound)


def lti_study(seeds: int, steps: int) -> Study:
    """The linearized quadruple tank: +1 V on level 1 at t = 20 (back at 120), -0.5 V on level 2 at 60 (back at 160)."""
    system = quadruple_tank_lti()
    plant = ControlSystemPlant(system)
    reference = ChannelReference((Steps(0.0, (20, 120), (1.0, 0.0)), Steps(0.0, (60, 160), (-0.5, 0.0))))
    bound = 2.0
    scenarios = {name: toolbox.Scenario(plant=plant, reference=reference, network=net, steps=steps, first_step=3)
                 for name, net in networks(0.02).items()}
    tuned = dict(mu=1.0, lam=2.0, phi0=0.2)  # lam from 1, 2, 5 on design seeds 100-109 (README)
    controllers = [
        MFAC(**tuned, label="MFAC"),
        PFDLMFAC(L=2, **tuned, label="PFDL-MFAC"),
        FFDLMFAC(Ly=1, Lu=1, **tuned, label="FFDL-MFAC"),
        MFAPC.paper(**tuned), QDDMFAPC.paper(**tuned), IMFAPC.paper(**tuned),
        IMFAPC.robust(**tuned, label="IMFAPC robust"),
        IMFAPC.paper(**tuned, u_min=-bound, u_max=bound, label="IMFAPC saturated"),
        ConstrainedIMFAPC.paper(**tuned, u_min=-bound, u_max=bound),
        NMPC(model=StateSpaceModel.from_lti(system), N=10, solver="dense", u_min=-bound, u_max=bound,
             label="NMPC exact model"),
        DeePC(data=Experiment(plant=plant, length=300, seed=1), T_ini=4, N=10, u_min=-bound, u_max=bound,
              label="DeePC"),
        PID(model=system, u_min=-bound, u_max=bound, label="PID (AMIGO)"),
        LQI(model=system, u_min=-bound, u_max=bound, label="LQI"),
    ]
    return _study("mimo_lti", scenarios, controllers, seeds, bound)


def _study(name, scenarios, controllers, seeds, bound) -> Study:
    entries = tuple(StudyEntry(c, tuple(scenarios)) for c in controllers)
    return Study(name=name, scenarios=scenarios, entries=entries, seeds=seeds, chunk_seeds=100, metrics=METRICS,
                 bounds={"u_min": -bound, "u_max": bound})


def mae_table(plant: str, summary: pd.DataFrame) -> pd.DataFrame:
    """MAE over both channels (mean ± 95 % interval) of every controller on every network."""
    overall = summary[summary["channel"] == "all"]
    rows = []
    for ctl in dict.fromkeys(overall["controller"]):
        row = {"plant": plant, "controller": ctl}
        for sname in dict.fromkeys(overall["scenario"]):
            s = overall[(overall.scenario == sname) & (overall.controller == ctl)].iloc[0]
            row[sname] = f"{s['mae_mean']:.3g} ± {s['mae_ci']:.2g}" + (
                f" ({int(s['diverged'])} diverged)" if s["diverged"] else "")
        rows.append(row)
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/mimo"))
    p.add_argument("--seeds", type=int, default=100)
    p.add_argument("--quick", action="store_true", help="3 seeds, 120 steps (a smoke run)")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    seeds = 3 if args.quick else args.seeds
    tables = []
    for plant, make, steps in (("book", book_study, 800), ("lti", lti_study, 200)):
        start = time.perf_counter()
        study = make(seeds, 120 if args.quick else steps)
        out = run_study(study, args.out / plant, store=args.out / plant / "store")
        tables.append(mae_table(plant, out.summary))
        print(f"{plant}: {len(out.runs)} rows in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    table = pd.concat(tables, ignore_index=True)
    text = (f"MAE over both channels, mean ± 95 % interval over {seeds} seeds (the same realizations for every "
            "controller)\n\n" + to_markdown(table))
    (args.out / "mimo.md").write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
