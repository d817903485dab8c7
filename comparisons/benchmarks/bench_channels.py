"""What channels cost: a 2 × 2 law against the same law on one channel, and the SISO paper
runs of this tree against another tree's, measured side by side in one run.

1. **Per closed-loop step at B = 1000**: CFDL-MFAC and IMFAPC on a coupled 2 × 2 plant
   and on the single-channel plant of its first loop, 300 steps, repeats interleaved;
   the ratio of the medians (the target: at most 3).
2. **The paper's runs, before and after** (``--baseline DIR``, a worktree of the commit
   to compare with): IMFAPC and MFAC on ``scenarios.paper()`` at 100 seeds, each run in
   a fresh interpreter of either tree, interleaved, timing the simulation only (not the
   import); the ratio of the medians (the target: within ±5 %).

Writes ``results/benchmarks/channels.json`` (or ``--out DIR``).

Usage: ``python comparisons/benchmarks/bench_channels.py [--repeats K] [--baseline DIR] [--out DIR]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
BATCH, STEPS = 1000, 300

#: One paper run in a fresh interpreter; prints the seconds the simulation took.
PAPER_RUN = """
import time, warnings
import toolbox
from toolbox.controllers import {law}
warnings.simplefilter("ignore")
sc, ctl = toolbox.scenarios.paper(), {law}.paper()
toolbox.simulate(sc, ctl, seeds=2)  # warm: first-call costs out of the timing
start = time.perf_counter()
toolbox.simulate(sc, ctl, seeds=100)
print(time.perf_counter() - start)
"""


def _plants():
    import toolbox
    from toolbox.plants import HistoryPlant

    @dataclasses.dataclass(frozen=True)
    class Coupled(HistoryPlant):
        """``y_i(t+1) = 0.6 y_i(t) + 0.1 sin(y_i(t)) + u_i(t) + 0.3 u_j(t)``, the sums written out."""

        @property
        def ny(self):
            return 2

        @property
        def nu(self):
            return 2

        def step(self, t, y, u):
            cross = np.stack([u[t, :, 1], u[t, :, 0]], axis=1)
            return 0.6 * y[t] + 0.1 * np.sin(y[t]) + u[t] + 0.3 * cross

    @dataclasses.dataclass(frozen=True)
    class Single(HistoryPlant):
        """The first loop alone: ``y(t+1) = 0.6 y(t) + 0.1 sin(y(t)) + u(t)``."""

        def step(self, t, y, u):
            return 0.6 * y[t] + 0.1 * np.sin(y[t]) + u[t]

    from toolbox.plants import ChannelReference, SquareWave

    two = toolbox.Scenario(plant=Coupled(), reference=ChannelReference((SquareWave(1.0, 50.0), SquareWave(0.5, 80.0))),
                           steps=STEPS)
    one = toolbox.Scenario(plant=Single(), reference=SquareWave(1.0, 50.0), steps=STEPS)
    return one, two


def per_step(repeats: int) -> list[dict]:
    import toolbox
    from toolbox.controllers import IMFAPC, MFAC

    one, two = _plants()
    rows = []
    for name, controller in (("CFDL-MFAC", MFAC.paper()), ("IMFAPC", IMFAPC.paper())):
        times = {"1 x 1": [], "2 x 2": []}
        for scenario in (one, two):  # warm
            toolbox.simulate(scenario, controller, seeds=8)
        for _ in range(repeats):
            for label, scenario in (("1 x 1", one), ("2 x 2", two)):
                start = time.perf_counter()
                toolbox.simulate(scenario, controller, seeds=BATCH)
                times[label].append((time.perf_counter() - start) / STEPS)
        med = {k: statistics.median(v) for k, v in times.items()}
        rows.append({"law": name, "ms_per_step_1x1": med["1 x 1"] * 1e3, "ms_per_step_2x2": med["2 x 2"] * 1e3,
                     "ratio": med["2 x 2"] / med["1 x 1"], "repeats": repeats})
    return rows


def before_after(baseline: Path, repeats: int) -> list[dict]:
    rows = []
    for law in ("IMFAPC", "MFAC"):
        times = {"this tree": [], "baseline": []}
        for _ in range(repeats):
            for label, tree in (("this tree", ROOT), ("baseline", baseline)):
                env = dict(os.environ, PYTHONPATH=str(tree))
                out = subprocess.run([sys.executable, "-c", PAPER_RUN.format(law=law)], env=env, cwd="/",
                                     capture_output=True, text=True, check=True)
                times[label].append(float(out.stdout.strip().splitlines()[-1]))
        med = {k: statistics.median(v) for k, v in times.items()}
        rows.append({"law": law, "this_tree_s": med["this tree"], "baseline_s": med["baseline"],
                     "ratio": med["this tree"] / med["baseline"], "repeats": repeats})
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--baseline", type=Path, default=None, help="a source tree to time the paper runs against")
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = p.parse_args(argv)
    warnings.simplefilter("ignore")
    steps = per_step(args.repeats)
    print(f"Per closed-loop step at B = {BATCH} ({STEPS} steps, median of {args.repeats}); "
          f"machine: {platform.processor() or platform.machine()}")
    print(f"{'law':<10} {'1 x 1 ms':>10} {'2 x 2 ms':>10} {'ratio':>7}")
    for r in steps:
        print(f"{r['law']:<10} {r['ms_per_step_1x1']:>10.3f} {r['ms_per_step_2x2']:>10.3f} {r['ratio']:>7.2f}")
    result = {"name": "channels", "batch": BATCH, "steps": STEPS, "per_step": steps, "numpy": np.__version__,
              "python": platform.python_version()}
    if args.baseline is not None:
        paper = before_after(args.baseline.resolve(), args.repeats)
        print(f"\nThe paper's runs at 100 seeds, this tree against {args.baseline} (median of {args.repeats}, "
              "fresh interpreters, interleaved)")
        print(f"{'law':<8} {'this tree s':>12} {'baseline s':>11} {'ratio':>7}")
        for r in paper:
            print(f"{r['law']:<8} {r['this_tree_s']:>12.3f} {r['baseline_s']:>11.3f} {r['ratio']:>7.3f}")
        result["paper_before_after"] = paper
        result["baseline"] = str(args.baseline)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "channels.json").write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
