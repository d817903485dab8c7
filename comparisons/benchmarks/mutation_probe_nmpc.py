#!/usr/bin/env python3
"""Closed-loop probe of NMPC mutants: does a surviving mutant change a closed-loop number?

Run inside a mutmut work dir's ``mutants/`` copy (see MUTATION.md), once without a mutant
and once per survivor, then compare::

    cd results/mutation/runs/nmpc_solver/mutants
    MUTANT_UNDER_TEST=none python .../mutation_probe_nmpc.py record base.pkl
    MUTANT_UNDER_TEST=<mutant name> python .../mutation_probe_nmpc.py record m.pkl
    python .../mutation_probe_nmpc.py compare base.pkl m.pkl

``record`` simulates 19 short cases (two attacked realizations each) that reach every NMPC
path the toolbox has: the paper model nominal / oracle with binding bounds under sqp, ipopt,
rti, batch="loop" and single shooting; the IPOPT rescue (sqp and rti with too few
iterations); plan and hold fallbacks (a reference with a NaN); an infeasible start; IPOPT
solutions outside relaxed bounds (projection); an LTI model with input delay 2 (sqp, rti with
single shooting, ipopt with du_max); a nonlinear state-space model with its EKF (sqp, rti,
delay 1 with single shooting). ``compare`` prints one verdict: ``CLOSED-LOOP`` (y or u moved
by more than 1e-9, with the cases), ``RAISES`` (a case raised), ``records`` (only the solver
records or the EKF innovations changed) or ``no-change``. Solve times are not compared.
``mutation_probe_qp.py`` uses the same ``record`` / ``compare`` with the QP step's cases.
"""

from __future__ import annotations

import dataclasses
import pickle
import sys
import warnings

import numpy as np

#: Wall-clock records: they differ between any two runs, so they are never compared.
TIMING = ("solve_time", "qp_compile_time", "qp_step_time")


def nan_square_wave(amplitude: float, half_period: int, nan_at: int):
    """A square wave (+amplitude first) with one NaN at ``nan_at``: the steps whose reference
    window holds it take the fallback paths."""
    from toolbox.plants.references import Reference

    class NanReference(Reference):
        def values(self, length):
            v = np.where((np.arange(length) // half_period) % 2, -amplitude, amplitude)
            v[nan_at] = np.nan
            return v

    return NanReference()


def _cases() -> dict:
    import control

    import toolbox
    from toolbox.controllers import NMPC
    from toolbox.controllers.nmpc.law import LTIModel, StateSpaceModel
    from toolbox.network import BernoulliDoS, Network, UniformQuantizer
    from toolbox.plants import ControlSystemPlant, NoDisturbance, SquareWave

    def pendulum(x, u, xp):
        return [x[0] + 0.2 * x[1], x[1] - 0.2 * xp.sin(x[0]) - 0.1 * x[1] + 0.2 * u]

    def angle(x, xp):
        return x[0]

    paper = dataclasses.replace(toolbox.scenarios.paper(), steps=40)
    ideal = toolbox.scenarios.ideal(paper)
    nan_ref = dataclasses.replace(paper, reference=nan_square_wave(3.0, 12, 22))  # its windows fail
    lti2 = control.tf([0.5, 0.25], [1.0, -1.1, 0.3, 0.0, 0.0], True)  # input delay 2
    lti = dataclasses.replace(paper, plant=ControlSystemPlant(lti2), reference=SquareWave(1.0, 12.0),
                              disturbance=NoDisturbance(),
                              network=Network(attack=BernoulliDoS(0.6), quantizer=UniformQuantizer(step=0.05)))
    plant = ControlSystemPlant(control.nlsys(lambda t, x, u, params: np.array(pendulum(x, u[0], np)),
                                             lambda t, x, u, params: np.array([angle(x, np)]),
                                             states=2, inputs=1, outputs=1, dt=True))
    pend = dataclasses.replace(lti, plant=plant, reference=SquareWave(0.4, 10.0))
    ss = StateSpaceModel(transition=pendulum, output=angle, nx=2, x0=[0.4, 0.1], measurement_noise=1e-2)
    ss_delay = dataclasses.replace(ss, delay=1)
    b = dict(u_min=-4.0, u_max=4.0, du_max=1.0)
    w = dict(q=2.0, w=0.3)
    return {
        "paper-sqp": (paper, lambda: NMPC.nominal(N=5, **b)),
        "paper-oracle-ipopt": (paper, lambda: NMPC.oracle(N=4, solver="ipopt", **b)),
        "paper-rti": (paper, lambda: NMPC.oracle(N=5, solver="rti", **b)),
        "paper-sqp-loop": (paper, lambda: NMPC.oracle(N=5, batch="loop", **b)),
        "paper-sqp-single": (paper, lambda: NMPC.oracle(N=5, shooting="single", **b)),
        "rescue": (paper, lambda: NMPC.oracle(N=5, solver_options={"max_iter": 1}, **b)),
        "rescue-rti": (paper, lambda: NMPC.oracle(N=5, solver="rti", solver_options={"max_iter": 1}, **b)),
        "fallback": (nan_ref, lambda: NMPC.oracle(N=4, ipopt_fallback=False, **b)),
        "fallback-rescue": (nan_ref, lambda: NMPC.oracle(N=4, solver="rti", **b)),
        "fallback-single": (nan_ref, lambda: NMPC.oracle(N=4, shooting="single", solver="ipopt", **b)),
        "fallback-ipopt": (paper, lambda: NMPC.oracle(N=3, solver="ipopt", solver_options={"ipopt.max_iter": 2})),
        "infeasible-start": (ideal, lambda: NMPC.nominal(u_min=1.0, u_max=2.0, du_max=0.1, N=3)),
        "projected": (paper, lambda: NMPC.oracle(N=4, solver="ipopt", u_min=-1.0, u_max=1.0,
                                                 solver_options={"ipopt.bound_relax_factor": 0.05})),
        "lti-delay": (lti, lambda: NMPC(model=LTIModel(lti2), N=4, u_min=-0.8, u_max=0.8, **w)),
        "lti-delay-single-rti": (lti, lambda: NMPC(model=LTIModel(lti2), N=4, shooting="single", solver="rti", **w)),
        "lti-delay-ipopt": (lti, lambda: NMPC(model=LTIModel(lti2), N=4, du_max=0.2, solver="ipopt", **w)),
        "ss": (pend, lambda: NMPC(model=ss, N=6, u_min=-2, u_max=2, **w)),
        "ss-delay-single": (pend, lambda: NMPC(model=ss_delay, N=6, shooting="single", **w)),
        "ss-rti": (pend, lambda: NMPC(model=ss, N=6, solver="rti", du_max=0.3, **w)),
    }


def record(path: str, cases=None) -> None:
    """Simulate every case (default: this file's NMPC cases) on seeds 0 and 1 and pickle y, u, records.

    ``cases`` maps a name to ``(scenario, make)``, ``make()`` building a fresh controller.
    """
    import toolbox

    warnings.simplefilter("ignore")
    out = {}
    for name, (scenario, make) in (_cases() if cases is None else cases).items():
        try:
            res = toolbox.simulate(scenario, make(), seeds=[0, 1])
            out[name] = dict(y=res.y, u=res.u, signals={k: np.asarray(v) for k, v in res.signals.items()
                                                        if k not in TIMING})
        except Exception as exc:  # a raising mutant is a verdict, not a crash of the probe
            out[name] = f"raised {type(exc).__name__}: {str(exc)[:200]}"
    with open(path, "wb") as fh:
        pickle.dump(out, fh)


def compare(base_path: str, other_path: str) -> str:
    with open(base_path, "rb") as fh:
        base = pickle.load(fh)
    with open(other_path, "rb") as fh:
        other = pickle.load(fh)
    closed, records, raised = [], [], []
    for name, a in base.items():
        b = other.get(name)
        if isinstance(a, str) or isinstance(b, str) or b is None:
            raised.append(f"{name}: {b if isinstance(b, str) else a}")
            continue
        moved = 0.0
        for key in ("y", "u"):
            same_nan = np.array_equal(np.isnan(a[key]), np.isnan(b[key]))
            moved = max(moved, float(np.nanmax(np.abs(a[key] - b[key]))) if same_nan else np.inf)
        if moved > 1e-9:
            closed.append(f"{name} ({moved:.1e})")
            continue
        changed = [k for k in a["signals"] if k not in b["signals"] or a["signals"][k].shape != b["signals"][k].shape
                   or not np.array_equal(a["signals"][k], b["signals"][k], equal_nan=True)]
        if changed:
            records.append(f"{name}: {','.join(changed)}")
    if raised:
        return "RAISES " + "; ".join(raised)
    if closed:
        return "CLOSED-LOOP " + "; ".join(closed) + (" | records " + "; ".join(records) if records else "")
    return "records " + "; ".join(records) if records else "no-change"


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "record":
        record(sys.argv[2])
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        print(compare(sys.argv[2], sys.argv[3]))
    else:
        sys.exit(__doc__)
