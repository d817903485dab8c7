"""
Baselines: the MFAC family, PID, LQI and DeePC beside IMFAPC
============================================================

:func:`toolbox.compare` runs every controller on the same realizations (the same
attack, quantizer and disturbance for a given seed) and compares each with a
baseline: a summary per controller and the paired differences. The
:doc:`/baselines` page describes the controllers; ``comparisons/baselines/`` has the
full study (100 seeds, every controller, two plants).

Here: the paper's plant with its disturbance, 3 seeds and 400 steps. PFDL-MFAC runs
with ``mu = 1``: with the paper's estimator parameters it is unstable on this plant
(``comparisons/baselines/README.md``).
"""

import dataclasses
import warnings

import toolbox
from toolbox.controllers import IMFAPC, LQI, MFAC, PFDLMFAC, PID, DeePC
from toolbox.errors import TheoremConditionWarning

# The paper's mu breaks Theorem 2's condition (the theory page): said once, not per run.
warnings.simplefilter("ignore", TheoremConditionWarning)

paper = toolbox.scenarios.paper(disturbance=True)
scenario = dataclasses.replace(paper, steps=400)
controllers = {
    "IMFAPC": IMFAPC.paper(),
    "MFAC": MFAC.paper(),
    "PFDL (mu = 1)": PFDLMFAC.paper(mu=1.0),
    "PID": PID.paper(),
    "LQI": LQI.paper(),
    "DeePC": DeePC.paper(),
}
cmp = toolbox.compare(scenario, controllers, seeds=3, baseline="IMFAPC")

# %%
# Mean ± interval per controller
# ------------------------------
#
# A few of the metrics (``cmp.summary_table()`` has them all: IAE, ISE, ITAE, the
# signed mean error, the bits used).

columns = ["controller", "mae", "rmse", "max_abs_error", "tv_u", "runs", "diverged"]
cmp.summary_table()[columns].set_index("controller")

# %%
# Each controller minus IMFAPC, seed by seed
# ------------------------------------------
#
# The difference's mean with its interval, the relative difference and the p-values
# of the paired tests (with 3 pairs they say little; the study uses 100).

paired = cmp.paired_table()
paired[paired["metric"] == "mae"].set_index("controller - baseline")

# %%
# One realization, every controller
# ---------------------------------

fig_y = cmp.plot("y", title="output y, seed 0")

# %%
# The paired differences of the MAE
# ---------------------------------

fig_mae = cmp.plot_differences("mae")
