"""
The robust variant under heavy attack
=====================================

With 20 % of packets arriving (``BernoulliDoS(0.2)``), the paper's IMFAPC diverges on
most seeds: during a gap its hold-last receiver freezes the error and the law applies
the same increment at every lost step. ``IMFAPC.robust()`` holds its input while no
packet arrives and updates its estimate over the whole gap; the :doc:`/robustness`
page has the mechanism and the measurements (100 seeds, every attack rate).

Here: the paper's scenario (no disturbance), 10 seeds.
"""

import dataclasses
import warnings

import numpy as np
import pandas as pd

import toolbox
from toolbox.controllers import IMFAPC
from toolbox.errors import TheoremConditionWarning
from toolbox.network import BernoulliDoS
from toolbox.plotting import plot_signal_comparison

# The paper's mu breaks Theorem 2's condition (the theory page): said once, not per run.
warnings.simplefilter("ignore", TheoremConditionWarning)


def with_attack(scenario, attack):
    """The scenario with another attack model on its network."""
    network = dataclasses.replace(scenario.network, attack=attack)
    return dataclasses.replace(scenario, network=network)


base = toolbox.scenarios.paper()
heavy = with_attack(base, BernoulliDoS(0.2))
seeds = range(10)
paper = toolbox.simulate(heavy, IMFAPC.paper(label="IMFAPC"), seeds=seeds)
robust = toolbox.simulate(heavy, IMFAPC.robust(label="IMFAPC.robust()"), seeds=seeds)
for res in (paper, robust):
    print(f"{res.controller:16s} diverged on {res.diverged.sum()} of {len(seeds)} seeds")

# %%
# The metrics, seed by seed
# -------------------------
#
# A run that left the divergence bound has its step in ``diverged_at`` (-1: never).

table = pd.DataFrame({
    "seed": paper.seeds,
    "IMFAPC: diverged at": paper.diverged_at,
    "robust: diverged at": robust.diverged_at,
    "robust: MAE": robust.metrics()["mae"].round(3),
}).set_index("seed")
table

# %%
# One realization on which IMFAPC diverges
# ----------------------------------------
#
# The same attack realization for both (same seed); a symmetric log scale shows the
# divergence and the tracking together.

index = int(np.flatnonzero(paper.diverged)[0]) if paper.diverged.any() else 0
seed = int(paper.seeds[index])
fig = plot_signal_comparison([paper, robust], "y", realization=index, reference=True,
                             title=f"output y, h̄ = 0.2, seed {seed}")
fig.axes[0].set_yscale("symlog")

# %%
# With every packet arriving, the robust variant is IMFAPC
# --------------------------------------------------------
#
# At a fresh step after a fresh step both evaluate the paper's expressions: on an
# attack-free network the two runs agree bit for bit.

free = with_attack(base, BernoulliDoS(1.0))
a = toolbox.simulate(free, IMFAPC.paper(), seeds=range(3))
b = toolbox.simulate(free, IMFAPC.robust(), seeds=range(3))
print("identical outputs:", np.array_equal(a.y, b.y))
print("identical inputs:", np.array_equal(a.u, b.u))
