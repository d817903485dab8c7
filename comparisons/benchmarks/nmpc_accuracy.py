"""NMPC's solver paths against the converged solution, on a study's own scenarios.

    python comparisons/benchmarks/nmpc_accuracy.py [--study FILE] [--seeds K] [--quick] [--out DIR]

Every NMPC row of the study file (default ``comparisons/model_based/model_based.toml``)
is run on each of its scenarios with ``solver="ipopt"`` (the converged reference),
``"sqp"`` and ``"rti"``, the same seeds for all three (a deterministic scenario, one
seed). Per row and solver the table gives the closed-loop cost
``J = Σ_t q (y*(t) - y(t))² + w Δu(t)²`` on the true output over the computed steps,
its difference to IPOPT's (sum over seeds, and the worst seed), the largest
``|u - u_ipopt|``, how often the primary solve failed (``solver_method`` IPOPT: the
fallback solved it; ``fallback`` plan/hold: nothing did) and the time per
realization-step of the whole run (``toolbox.simulate``, the batch of seeds at once),
all measured side by side in this run. Writes ``nmpc_accuracy.json`` to ``--out``
(default ``results/benchmarks``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import warnings
from pathlib import Path

import numpy as np

import toolbox
from toolbox.controllers.nmpc.run import SolvedBy
from toolbox.controllers.solvers import Fallback
from toolbox.errors import TheoremConditionWarning
from toolbox.network import Network
from toolbox.plants import NoDisturbance
from toolbox.studies.files import load_study

SOLVERS = ("ipopt", "sqp", "rti")


def closed_loop_cost(res, law, first):
    """``Σ q e² + w Δu²`` per realization over ``t >= first``."""
    e = res.error[:, first:]
    du = np.diff(res.u, axis=1)[:, first - 1:]
    return law.q * (e * e).sum(axis=1) + law.w * (du * du).sum(axis=1)


def measure(study, seeds):
    rows = []
    for entry in study.entries:
        ctrl = entry.controller
        if type(ctrl.law).__name__ != "NMPCLaw":
            continue
        for name in entry.scenarios:
            scenario = study.scenarios[name]
            deterministic = scenario.network == Network.ideal() and isinstance(scenario.disturbance, NoDisturbance)
            use = seeds[:1] if deterministic else seeds
            runs = {}
            for solver in SOLVERS:
                law = dataclasses.replace(ctrl.law, solver=solver)
                start = time.perf_counter()
                res = toolbox.simulate(scenario, dataclasses.replace(ctrl, law=law), seeds=use)
                runs[solver] = (res, time.perf_counter() - start, law)
            ref = closed_loop_cost(runs["ipopt"][0], ctrl.law, scenario.first_step)
            for solver, (res, wall, law) in runs.items():
                first = scenario.first_step
                J = closed_loop_cost(res, law, first)
                method = res.signals["solver_method"][:, first:]
                fallback = res.signals["fallback"][:, first:]
                steps = method.size
                rows.append({
                    "controller": ctrl.label, "scenario": name, "solver": solver, "seeds": len(use),
                    "cost": float(J.sum()), "cost_vs_ipopt_pct": 100 * float(J.sum() / ref.sum() - 1),
                    "worst_seed_pct": 100 * float(np.max(np.abs(J / ref - 1))),
                    "max_du_vs_ipopt": float(np.max(np.abs(res.u - runs["ipopt"][0].u))),
                    "primary_failed_pct": 100 * float(np.mean(method == SolvedBy.IPOPT)),
                    "converged_starts": int(np.sum(method == SolvedBy.START)),
                    "plan_or_hold": int(np.sum(fallback >= Fallback.PLAN)),
                    "ms_per_realization_step": 1e3 * wall / steps,
                })
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--study", type=Path, default=Path("comparisons/model_based/model_based.toml"))
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    p.add_argument("--quick", action="store_true", help="2 seeds and 200 steps")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    study = load_study(args.study)
    if args.quick:
        args.seeds = 2
        study = dataclasses.replace(study, scenarios={k: dataclasses.replace(v, steps=200)
                                                      for k, v in study.scenarios.items()})
    rows = measure(study, list(range(args.seeds)))
    head = (f"{'controller':14} {'scenario':10} {'solver':6} {'seeds':>5} {'cost':>12} {'vs ipopt':>9} "
            f"{'worst seed':>10} {'max|du|':>8} {'failed':>7} {'starts':>6} {'plan/hold':>9} {'ms/step':>8}")
    print(f"NMPC solver paths on {args.study} ({args.seeds} seeds)")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['controller']:14} {r['scenario']:10} {r['solver']:6} {r['seeds']:5d} {r['cost']:12.2f} "
              f"{r['cost_vs_ipopt_pct']:+8.4f}% {r['worst_seed_pct']:9.4f}% {r['max_du_vs_ipopt']:8.1e} "
              f"{r['primary_failed_pct']:6.2f}% {r['converged_starts']:6d} {r['plan_or_hold']:9d} "
              f"{r['ms_per_realization_step']:8.3f}")
    print("vs ipopt: total cost over the seeds against IPOPT's; worst seed: max |J/J_ipopt - 1|; failed: "
          "realization-steps whose primary solve failed (IPOPT solved them); starts: RTI's converged cold starts.")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "nmpc_accuracy.json"
    path.write_text(json.dumps({"study": str(args.study), "seeds": args.seeds, "rows": rows}, indent=2))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
