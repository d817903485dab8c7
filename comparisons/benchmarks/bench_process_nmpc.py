"""Where NMPC's seconds go on the process plants, and RTI against the full SQP there.

    python comparisons/benchmarks/bench_process_nmpc.py [--seeds B] [--steps T] [--repeats R] [--out DIR]

For each process-plant study (``comparisons/process_plants``) the exact-model NMPC row on
the attacked network: the CPU time per step and realization of ``solver="rti"`` (the
studies' choice) and ``solver="sqp"`` side by side (median over ``--repeats``), their
closed-loop MAE per channel (the same seeds: how far RTI's one QP per step is from the
converged SQP), and a cProfile of one RTI run: the share of the solver call (CasADi's
mapped linearization and QP), the extended Kalman filter, the plant's integration and the
rest. Prints a table; writes ``results/benchmarks/process_nmpc.json`` (or ``--out DIR``).
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import json
import pstats
import statistics
import sys
import time
import warnings
from pathlib import Path

import toolbox

HERE = Path(__file__).resolve().parents[1] / "process_plants"
sys.path.insert(0, str(HERE))
import plants  # noqa: E402

from toolbox.studies.tables import to_markdown  # noqa: E402

#: Profile entries by where they are, summed by their own time (tottime).
PARTS = {"solver call (CasADi: linearization + QP)": ("nmpc/solver.py",),
         "extended Kalman filter": ("nmpc/statespace.py",),
         "plant integration (numpy RK4)": ("plants/ode.py", "plants/process.py", "_stride_tricks"),
         }


def nmpc(setup, solver):
    row = plants.model_based(setup)[0]
    return row.replace(solver=solver)


def timed(scenario, controller, seeds):
    c0 = time.process_time()
    res = toolbox.simulate(scenario, controller, seeds=seeds)
    return time.process_time() - c0, res


def profile(scenario, controller, seeds) -> dict[str, float]:
    prof = cProfile.Profile()
    prof.enable()
    toolbox.simulate(scenario, controller, seeds=seeds)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())
    shares = dict.fromkeys(PARTS, 0.0)
    for (filename, _, _), v in stats.items():
        for part, keys in PARTS.items():
            if any(k in filename for k in keys):
                shares[part] += v[2]
                break
    shares["rest"] = total - sum(shares.values())
    return {k: v / total for k, v in shares.items()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = p.parse_args(argv)
    warnings.simplefilter("ignore")
    rows, record = [], {}
    seeds = list(range(args.seeds))
    for name in plants.STUDIES:
        setup = plants.SETUPS[name]()
        scenario = dataclasses.replace(setup.attacked, steps=min(args.steps, setup.attacked.steps))
        per_step, mae = {}, {}
        for solver in ("rti", "sqp"):
            controller = nmpc(setup, solver)
            times = []
            for _ in range(args.repeats):
                cpu, res = timed(scenario, controller, seeds)
                times.append(cpu)
            per_step[solver] = 1e3 * statistics.median(times) / (len(seeds) * scenario.steps)
            m = res.metrics()
            mae[solver] = [float(m[m.channel == str(c)].mae.mean()) for c in (0, 1)]
        shares = profile(scenario, nmpc(setup, "rti"), seeds)
        record[name] = {"ms_per_step_rti": per_step["rti"], "ms_per_step_sqp": per_step["sqp"],
                        "mae_rti": mae["rti"], "mae_sqp": mae["sqp"], "profile_rti": shares,
                        "seeds": len(seeds), "steps": scenario.steps, "repeats": args.repeats}
        rows.append({"study": name, "RTI ms/step/run": f"{per_step['rti']:.3f}",
                     "SQP ms/step/run": f"{per_step['sqp']:.3f}", "SQP/RTI": f"{per_step['sqp'] / per_step['rti']:.2f}",
                     "MAE RTI (ch 0, 1)": ", ".join(f"{v:.4g}" for v in mae["rti"]),
                     "MAE SQP (ch 0, 1)": ", ".join(f"{v:.4g}" for v in mae["sqp"]),
                     **{k: f"{v:.0%}" for k, v in shares.items()}})
    import pandas as pd

    print(to_markdown(pd.DataFrame(rows)))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "process_nmpc.json").write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
