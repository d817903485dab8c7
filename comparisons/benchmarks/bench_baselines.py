"""Per-step cost of the baselines beside IMFAPC, measured side by side in one run.

* Batched laws (MFAC, PFDL-MFAC, FFDL-MFAC, PID, LQI, and IMFAPC as the reference):
  closed-loop steps per second (realizations x steps / wall time of ``toolbox.simulate``)
  at B = 1 and B = 1000 on the paper scenario, the median of repeats in which the
  controllers take turns, and the ratio to IMFAPC's.
* Optimizer-based (DeePC on its default dense path and with ``qp="cvxpy"``, and
  ConstrainedIMFAPC: one stacked cvxpy problem per step for the batch): wall time per
  realization-step, both of the whole run (problem build and compilation included) and
  the median over steps of the step itself (the ``solve_time`` record: the batch's solve
  divided by B, or a realization's own solve).

Writes ``results/benchmarks/baselines.json`` (or ``--out DIR``).

Usage: ``python comparisons/benchmarks/bench_baselines.py [--out DIR] [--quick]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import time
import warnings
from pathlib import Path

import numpy as np

import toolbox
from toolbox.controllers import FFDLMFAC, IMFAPC, LQI, MFAC, PFDLMFAC, PID, ConstrainedIMFAPC, DeePC
from toolbox.errors import TheoremConditionWarning
from toolbox.network import Receiver

RECEIVER = Receiver("hold", "encoder")  # every law behind the same receiver: the laws' cost, not the receivers'


def batched_laws():
    return {
        "IMFAPC": IMFAPC.paper(),
        "MFAC": MFAC.paper(receiver=RECEIVER),
        "PFDLMFAC (L=3)": PFDLMFAC.paper(receiver=RECEIVER),
        "FFDLMFAC (Ly=1, Lu=2)": FFDLMFAC.paper(receiver=RECEIVER),
        "PID": PID.paper(),
        "LQI": LQI.paper(),
    }


def bench_batched(scenario, batches, repeats):
    laws = batched_laws()
    times = {(name, b): [] for name in laws for b in batches}
    for _ in range(repeats):
        for b in batches:
            for name, ctl in laws.items():  # the controllers take turns: drift of the machine hits all alike
                start = time.perf_counter()
                toolbox.simulate(scenario, ctl, seeds=range(b))
                times[name, b].append(time.perf_counter() - start)
    rows = []
    for b in batches:
        ref = statistics.median(times["IMFAPC", b])
        for name in laws:
            med = statistics.median(times[name, b])
            rows.append({"controller": name, "batch": b, "median_s": med, "repeats": repeats,
                         "steps_per_s": b * scenario.steps / med, "time_ratio_to_imfapc": med / ref})
    return rows


def bench_optimizers(scenario, batches):
    deepc = DeePC.paper()  # built once (the experiment and the reduction), as a study would
    laws = {"DeePC": deepc, "DeePC (cvxpy)": DeePC.paper(qp="cvxpy"),
            "ConstrainedIMFAPC": ConstrainedIMFAPC.paper(u_min=-10.0, u_max=10.0)}
    rows = []
    for b in batches:
        for name, ctl in laws.items():
            start = time.perf_counter()
            res = toolbox.simulate(scenario, ctl, seeds=range(b))
            wall = time.perf_counter() - start
            first = scenario.first_step
            acting = scenario.steps - first + 1
            per_step = res.signals["solve_time"][:, first + 1:]
            if name == "DeePC (cvxpy)":
                step_ms = float(np.median(per_step[0])) * 1e3  # the batch's solve / B, the same for every row
            else:  # a realization solved on its own (DAQP, or the QP step's own solve) records its own time
                step_ms = float(np.median(per_step)) * 1e3
            status = res.signals["solver_status"][:, first:]
            rows.append({"controller": name, "batch": b, "steps": scenario.steps, "wall_s": wall,
                         "ms_per_realization_step_run": wall / (b * acting) * 1e3,
                         "ms_per_realization_step_solve": step_ms,
                         "optimal_share": float(np.mean(status == 1))})
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    p.add_argument("--quick", action="store_true", help="fewer repeats and steps, smaller optimizer batches")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    paper = toolbox.scenarios.paper()
    scenario = dataclasses.replace(paper, steps=200) if args.quick else paper
    batched = bench_batched(scenario, (1, 1000), 3 if args.quick else 7)
    opt_scenario = dataclasses.replace(paper, steps=30 if args.quick else 60)
    optimizers = bench_optimizers(opt_scenario, (1, 20) if args.quick else (1, 100, 1000))

    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    print(f"paper scenario, T = {scenario.steps}; machine: {platform.processor() or platform.machine()}, "
          f"load average {load}")
    print(f"\n{'controller':24s} {'B':>5} {'median s':>9} {'steps/s':>12} {'time / IMFAPC':>14}")
    for r in batched:
        print(f"{r['controller']:24s} {r['batch']:>5} {r['median_s']:>9.3f} {r['steps_per_s']:>12,.0f} "
              f"{r['time_ratio_to_imfapc']:>14.2f}")
    print(f"\noptimizer-based, T = {opt_scenario.steps} (ms per realization-step)")
    print(f"{'controller':20s} {'B':>5} {'whole run':>10} {'step':>8} {'optimal':>8}")
    for r in optimizers:
        print(f"{r['controller']:20s} {r['batch']:>5} {r['ms_per_realization_step_run']:>10.3f} "
              f"{r['ms_per_realization_step_solve']:>8.3f} {r['optimal_share']:>8.1%}")
    result = {"name": "baselines", "scenario": "paper", "steps": scenario.steps, "batched": batched,
              "optimizer_steps": opt_scenario.steps, "optimizers": optimizers, "load_average": load,
              "numpy": np.__version__, "python": platform.python_version(), "quick": args.quick}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "baselines.json").write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
