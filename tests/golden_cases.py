"""Golden closed-loop runs: the cases, how they are made, and how they are compared.

Each case is a scenario, a controller and seeds; its fixture keeps the step-by-step
``y``, ``u`` and ``phi`` (the PPD estimate) as the reviewed code produced them. A change
that moves any of them must say so in its commit and regenerate the fixtures on purpose:

    python tests/make_golden.py

The fixtures live in ``tests/fixtures/`` (``golden.npz`` and the paper tables
``paper_table1.csv``, ``paper_table2.csv``); ``provenance.json`` says which commit made them.
They are compared at the tolerances of ``golden_tolerances.json``, measured per case and
signal by ``golden_sensitivity.py`` (``python tests/make_golden.py --tolerances-only``
measures them again without touching the fixtures).
"""

from __future__ import annotations

import dataclasses
import warnings

import toolbox
from toolbox.controllers import IMFAPC, MFAC, QDDMFAPC
from toolbox.errors import TheoremConditionWarning

#: Signals kept per case.
SIGNALS = ("y", "u", "phi")


def _paper(disturbance=False, steps=None):
    sc = toolbox.scenarios.paper(disturbance=disturbance)
    return sc if steps is None else dataclasses.replace(sc, steps=steps)


def cases():
    """``{name: (scenario, controller, seeds)}`` for every golden run."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)
        return {
            "imfapc_nu1": (_paper(), IMFAPC.paper(), (0, 1)),
            "imfapc_nu1_disturbed": (_paper(True), IMFAPC.paper(), (2,)),
            "imfapc_nu3": (_paper(True), IMFAPC.paper(Nu=3), (0,)),
            "mfac": (_paper(), MFAC.paper(), (0,)),
            "mfac_ideal": (toolbox.scenarios.ideal(_paper()), MFAC.paper(), (0,)),
            "qddmfapc": (_paper(), QDDMFAPC.paper(), (0,)),
            "imfapc_rho05": (_paper(), IMFAPC.paper(rho=0.5), (0,)),
        }


def run(case):
    """Simulate one case; returns ``{signal: array (B, T + 1)}``."""
    scenario, controller, seeds = case
    res = toolbox.simulate(scenario, controller, seeds=seeds)
    return {name: getattr(res, name) for name in SIGNALS}
