#!/usr/bin/env python3
"""Closed-loop probe of mutants of the constrained QP step (``qp.py``, ``qp_batch.py``).

Used like ``mutation_probe_nmpc.py`` (same ``record`` / ``compare`` and verdicts), inside a
mutmut work dir's ``mutants/`` copy::

    cd results/mutation/runs/qp/mutants
    MUTANT_UNDER_TEST=none python .../mutation_probe_qp.py record base.pkl
    MUTANT_UNDER_TEST=<mutant name> python .../mutation_probe_qp.py record m.pkl
    python .../mutation_probe_qp.py compare base.pkl m.pkl

``record`` simulates short cases of ``ConstrainedIMFAPC`` on the paper scenario (two
attacked realizations, so one stacked QP of two blocks per step) that reach every path of
the step: no bounds; input bounds that bind with ``Nu`` 1 and 3; each input bound alone;
``du_max`` alone; soft output bounds (``y_max``, ``y_min``, both); OSQP; an infeasible start
(law (22) clipped); an iteration limit that fails every solve (the realization-by-realization
QPs, then law (22)); an OSQP limit under which some stacked solves fail and some single QPs
succeed; a reference with a NaN (hold); a small ``lam``; the disturbance. Steps where only
some realizations are solved, which these closed loops do not reach, are tested in
``tests/controllers/mfac/test_qp_stacked.py``. ``check`` prints how often the ``stack-fails`` case took its path.
"""

from __future__ import annotations

import dataclasses
import sys

from mutation_probe_nmpc import compare, nan_square_wave, record  # beside this file: its directory is on sys.path


def _cases() -> dict:
    import toolbox
    from toolbox.controllers import ConstrainedIMFAPC

    paper = dataclasses.replace(toolbox.scenarios.paper(), steps=120)
    short = dataclasses.replace(paper, steps=40)
    disturbed = dataclasses.replace(toolbox.scenarios.paper(disturbance=True), steps=120)
    nan_ref = dataclasses.replace(short, reference=nan_square_wave(5.0, 50, 30))  # +5 over 40 steps, NaN at 30
    b = dict(u_min=-2.0, u_max=1.5, du_max=0.5)  # all three bind on the paper scenario

    def c(**kw):
        return lambda: ConstrainedIMFAPC.paper(**kw)

    return {
        "free": (short, c(Nu=3)),
        "bounds-Nu1": (paper, c(Nu=1, **b)),
        "bounds-Nu3": (paper, c(Nu=3, **b)),
        "u_min-only": (paper, c(Nu=3, u_min=-2.0)),
        "u_max-only": (paper, c(Nu=3, u_max=1.5)),
        "du_max-only": (paper, c(Nu=2, du_max=0.4)),
        "y_max": (paper, c(Nu=3, y_max=4.5, **b)),
        "y_min": (paper, c(Nu=3, y_min=-4.0, slack_weight=1.0, **b)),
        "y-both": (paper, c(Nu=3, y_min=-4.8, y_max=4.6, slack_weight=200.0, du_max=0.8)),
        "osqp": (paper, c(Nu=3, solver="OSQP", **b)),
        "osqp-y": (short, c(Nu=2, solver="OSQP", y_max=4.5, **b)),
        "infeasible-start": (short, c(Nu=3, u_min=0.5, u_max=4.0, du_max=0.1)),
        "max_iter=1": (short, c(Nu=3, max_iter=1, **b)),
        "stack-fails": (short, c(Nu=3, solver="OSQP", max_iter=STACK_FAILS_MAX_ITER, u_min=-4.0, u_max=4.0,
                                  du_max=1.0)),
        "nan-reference": (nan_ref, c(Nu=3, **b)),
        "small-lam": (short, c(Nu=2, lam=1e-6, **b)),
        "disturbance": (disturbed, c(Nu=3, **b)),
    }


#: An OSQP iteration limit under which some stacked solves fail and some of the single QPs
#: of those steps succeed (``check`` counts both; at 25: 18 stacked failures, 10 of their
#: 36 single QPs solved).
STACK_FAILS_MAX_ITER = 25


def check() -> None:
    """Print how often the ``stack-fails`` case's stacked and single solves failed."""
    import logging

    import toolbox

    messages = []

    class Collect(logging.Handler):
        def emit(self, rec):
            messages.append(rec.getMessage())

    logger = logging.getLogger("toolbox.controllers.mfac.qp_batch")
    logger.addHandler(Collect())
    logger.setLevel(logging.INFO)
    scenario, make = _cases()["stack-fails"]
    toolbox.simulate(scenario, make(), seeds=[0, 1])
    stacked = sum("stacked QP" in m for m in messages)
    print(f"stacked solves failed: {stacked}; single QPs solved: "
          f"{2 * stacked - sum('fell back' in m for m in messages)} of {2 * stacked}")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "record":
        record(sys.argv[2], _cases())
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        print(compare(sys.argv[2], sys.argv[3]))
    elif sys.argv[1:] == ["check"]:
        check()
    else:
        sys.exit(__doc__)
