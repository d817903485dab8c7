"""Closed-loop throughput of the batched simulation (IMFAPC on the paper scenario).

Prints closed-loop steps per second (realizations x steps / wall time, median of
repeats) at B = 1, 100, 1000, 10000, and the ratio of 1000 runs of one seed each
to one batched run of the same 1000 seeds, both through ``toolbox.simulate``.
Writes the figures to ``results/benchmarks/batch.json`` (or ``--out DIR``).

Usage: ``python comparisons/benchmarks/bench_batch.py [--out DIR] [--quick]``
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
import warnings
from pathlib import Path

import numpy as np

import toolbox
from toolbox.controllers import IMFAPC
from toolbox.errors import TheoremConditionWarning


def _timed(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    p.add_argument("--quick", action="store_true", help="fewer repeats, 100 instead of 1000 single runs")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    scenario, controller = toolbox.scenarios.paper(), IMFAPC.paper()
    steps = scenario.steps
    rows = []
    for batch in (1, 100, 1000, 10000):
        repeats = 3 if batch == 10000 else (5 if args.quick else 11)
        times = _timed(lambda b=batch: toolbox.simulate(scenario, controller, seeds=range(b)), repeats)
        med = statistics.median(times)
        rows.append({"batch": batch, "median_s": med, "repeats": repeats, "steps_per_s": batch * steps / med})
    n_single = 100 if args.quick else 1000
    batched = _timed(lambda: toolbox.simulate(scenario, controller, seeds=range(n_single)), 5 if args.quick else 11)
    single = []
    for s in range(n_single):
        start = time.perf_counter()
        toolbox.simulate(scenario, controller, seeds=[s])
        single.append(time.perf_counter() - start)
    ratio = sum(single) / statistics.median(batched)

    print(f"IMFAPC, paper scenario (T = {steps}); machine: {platform.processor() or platform.machine()}")
    print(f"{'B':>6} {'median s':>10} {'steps/s':>14} {'repeats':>8}")
    for r in rows:
        print(f"{r['batch']:>6} {r['median_s']:>10.4f} {r['steps_per_s']:>14,.0f} {r['repeats']:>8}")
    print(f"\n{n_single} single-seed runs: total {sum(single):.2f} s (median {statistics.median(single) * 1e3:.1f} ms "
          f"per run); one batched run of {n_single} seeds: median {statistics.median(batched):.3f} s")
    print(f"ratio (sum of single runs / batched run): {ratio:.0f}x")
    result = {
        "name": "batch",
        "scenario": "paper", "controller": "IMFAPC", "steps": steps,
        "throughput": rows,
        "single_runs": {"count": n_single, "total_s": sum(single), "median_s": statistics.median(single)},
        "batched_run": {"seeds": n_single, "median_s": statistics.median(batched), "repeats": len(batched)},
        "ratio_single_to_batched": ratio,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "batch.json").write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
