"""Tune the data-driven laws of the process-plant studies on design seeds (never the test seeds).

    python comparisons/process_plants/tune.py [--out DIR] [--only NAME[,NAME]]

For each study (``plants.STUDIES``) and each data-driven law (CFDL-MFAC, PFDL-MFAC,
FFDL-MFAC, IMFAPC), every point of the grid ``kappa x mu`` (``plants.KAPPA_GRID``,
``plants.MU_GRID``; ``lam_j = kappa |phi0[:, j]|^2``) runs on the ideal network (one run:
it is deterministic) and on the attacked network at the design seeds 100-109. DeePC's
data-matrix rank runs the same way over ``plants.DEEPC_GRID``. The score of a point is the
mean over the two networks of the sum over the outputs of ``MAE / scale``
(``plants.SCALES``: the CSTR's outputs are in mol/l and °C); a point with a diverged
design run is not a candidate. The lowest score is chosen; ``edge`` flags a choice at an
end of a grid axis.

Writes ``design.csv`` (every point), ``chosen.csv`` and ``tune.md`` to DIR (default
``results/process_plants/tuning``) and says whether ``plants.TUNED`` and
``plants.TUNED_DEEPC`` hold the chosen numbers.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import toolbox

sys.path.insert(0, str(Path(__file__).resolve().parent))
import plants  # noqa: E402  (the studies' shared setups, beside this file)

from toolbox.errors import TheoremConditionWarning  # noqa: E402
from toolbox.studies.tables import to_markdown  # noqa: E402


def score(setup: plants.Setup, controller, seeds=plants.DESIGN_SEEDS) -> dict:
    """The design runs of one controller: per network the scaled MAE sum and the diverged count."""
    scales = np.asarray(plants.SCALES[setup.name])
    out = {}
    for net, scenario, run_seeds in (("ideal", setup.ideal, seeds[:1]), ("attacked", setup.attacked, seeds)):
        res = toolbox.simulate(scenario, controller, seeds=run_seeds)
        m = res.metrics()
        per_channel = np.array([m[m.channel == str(c)].mae.mean() for c in range(len(scales))])
        out[f"{net}_score"] = float(np.sum(per_channel / scales))
        out[f"{net}_diverged"] = int(np.sum(res.diverged))
    out["score"] = 0.5 * (out["ideal_score"] + out["attacked_score"])
    out["candidate"] = out["ideal_diverged"] == 0 and out["attacked_diverged"] == 0 and np.isfinite(out["score"])
    return out


def tune(name: str) -> pd.DataFrame:
    setup = plants.SETUPS[name]()
    rows = []
    for label in plants.DATA_DRIVEN[name]:
        for kappa, mu in itertools.product(plants.KAPPA_GRID, plants.MU_GRID):
            rows.append({"study": name, "controller": label, "kappa": kappa, "mu": mu,
                         **score(setup, plants.data_driven(setup, label, kappa, mu))})
    for rank in plants.DEEPC_GRID[name]:
        rows.append({"study": name, "controller": "DeePC", "rank": rank, **score(setup, plants.deepc(setup, rank))})
    return pd.DataFrame(rows)


def choose(design: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (study, label), group in design.groupby(["study", "controller"], sort=False):
        cands = group[group.candidate]
        if cands.empty:
            rows.append({"study": study, "controller": label, "chosen": "none (every point diverged)"})
            continue
        best = cands.loc[cands.score.idxmin()]
        if label == "DeePC":
            grid = plants.DEEPC_GRID[study]
            chosen = {"rank": int(best["rank"])}
            edge = best["rank"] in (grid[0], grid[-1])
        else:
            chosen = {"kappa": float(best.kappa), "mu": float(best.mu)}
            edge = best.kappa in (plants.KAPPA_GRID[0], plants.KAPPA_GRID[-1])
        rows.append({"study": study, "controller": label, "chosen": chosen, "score": best.score,
                     "ideal_score": best.ideal_score, "attacked_score": best.attacked_score, "edge": bool(edge),
                     "candidates": int(len(cands)), "points": int(len(group))})
    return pd.DataFrame(rows)


def held(chosen: pd.DataFrame) -> list[str]:
    """Where plants.TUNED / TUNED_DEEPC differ from the chosen numbers."""
    diffs = []
    for _, r in chosen.iterrows():
        if not isinstance(r.chosen, dict):
            continue
        have = ({"rank": plants.TUNED_DEEPC[r.study]} if r.controller == "DeePC"
                else plants.TUNED[r.study].get(r.controller))  # None: a law plants.py has no numbers for yet
        if have != r.chosen:
            diffs.append(f"{r.study} {r.controller}: plants.py holds {have}, chosen {r.chosen}")
    return diffs


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/process_plants/tuning"))
    p.add_argument("--only", default=",".join(plants.STUDIES), help="studies to tune, comma-separated")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    args.out.mkdir(parents=True, exist_ok=True)
    frames = []
    for name in args.only.split(","):
        start, cpu = time.perf_counter(), time.process_time()
        frames.append(tune(name))
        print(f"{name}: {len(frames[-1])} points, {time.perf_counter() - start:.0f} s wall, "
              f"{time.process_time() - cpu:.0f} s CPU", file=sys.stderr)
    design = pd.concat(frames, ignore_index=True)
    design.to_csv(args.out / "design.csv", index=False)
    chosen = choose(design)
    chosen.to_csv(args.out / "chosen.csv", index=False)
    diffs = held(chosen)
    text = ("Chosen on design seeds " f"{plants.DESIGN_SEEDS[0]}-{plants.DESIGN_SEEDS[-1]}\n\n" + to_markdown(
        chosen.assign(chosen=chosen.chosen.astype(str))) + "\n\n" + (
        "plants.py holds the chosen numbers." if not diffs else "plants.py differs:\n" + "\n".join(diffs)))
    (args.out / "tune.md").write_text(text + "\n", encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
