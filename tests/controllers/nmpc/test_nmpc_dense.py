"""NMPC with a linear model as a parametric QP (``solver="dense"``): exact, and each row its own.

Measured over 120 steps of a third-order LTI plant: the dense path is within 9.7e-15 of
IPOPT at tolerance 1e-12 (bound relaxation off) without bounds and 1.8e-10 with them on
an ideal network, 2.9e-11 with them under DoS (4 seeds; without bounds that loop
diverges); ``"sqp"`` at its default tolerance 1e-6 stays up to 3e-7 from both.
"""

from __future__ import annotations

import numpy as np
import pytest

import toolbox
from toolbox.controllers.nmpc.law import NMPCLaw, PaperModel
from toolbox.controllers.nmpc.models import LTIModel
from toolbox.controllers.nmpc.run import SolvedBy
from toolbox.controllers.solvers import SolverStatus
from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, Network, Receiver
from toolbox.plants import ControlSystemPlant, SquareWave, TransferFunction

SYS3 = TransferFunction(num=(0.2, 0.1, 0.05), den=tuple(np.poly([0.9, 0.6 + 0.3j, 0.6 - 0.3j]).real), dt=1)
BOUNDS = dict(u_min=-0.4, u_max=0.4, du_max=0.15)
TIGHT_IPOPT = {"ipopt.tol": 1e-12, "ipopt.bound_relax_factor": 0.0}


def scenario(network=None, steps=120):
    return toolbox.Scenario(plant=ControlSystemPlant(SYS3), reference=SquareWave(1.0, 40.0),
                            network=network or Network(), steps=steps)


def nmpc(solver, **kw):
    options = {"solver_options": TIGHT_IPOPT} if solver == "ipopt" else {}
    return toolbox.Controller(law=NMPCLaw(model=LTIModel(SYS3), N=10, q=1.0, w=0.1, solver=solver, **options, **kw),
                              receiver=Receiver("hold", "none"))


@pytest.mark.parametrize("bounds", [{}, BOUNDS], ids=["free", "bounded"])
def test_dense_equals_ipopt_at_a_tight_tolerance(bounds):
    runs = {s: toolbox.simulate(scenario(), nmpc(s, **bounds), seeds=[0]) for s in ("dense", "ipopt", "sqp")}
    d = runs["dense"]
    assert np.all(d.solver_status[0, 5:] == SolverStatus.OPTIMAL)
    assert np.all(d.signals["solver_method"][0, 5:] == SolvedBy.PRIMARY)
    assert np.max(np.abs(d.u - runs["ipopt"].u)) < 1e-8
    assert np.max(np.abs(d.u - runs["sqp"].u)) < 1e-6  # sqp's own tolerance
    if bounds:
        assert np.sum(np.isclose(np.abs(np.diff(d.u[0])), 0.15) | np.isclose(np.abs(d.u[0, 1:]), 0.4)) >= 5


def test_under_dos_every_realization_is_its_own_and_exact():
    sc = scenario(Network(attack=BernoulliDoS(0.3)))
    batch = toolbox.simulate(sc, nmpc("dense", **BOUNDS), seeds=range(4))
    assert not np.allclose(batch.u[0], batch.u[1])
    calls = batch.solver_iterations[:, 5:] > 0
    assert calls.any() and not calls.all()  # DAQP where the working set changed, the check elsewhere
    ipopt = toolbox.simulate(sc, nmpc("ipopt", **BOUNDS), seeds=range(4))
    assert np.max(np.abs(batch.u - ipopt.u)) < 1e-8
    # The law keeps each row bit for bit (the LTI plant's own batched products do not: test_checks.py), with and
    # without bounds that act.
    toolbox.check_law(nmpc("dense", **BOUNDS), rtol=0.0)
    toolbox.check_law(nmpc("dense"), rtol=0.0)


def test_a_nonlinear_model_is_refused():
    with pytest.raises(ParameterError) as err:
        NMPCLaw(model=PaperModel(), solver="dense")
    assert err.value.name == "solver" and "linear" in err.value.allowed
    with pytest.raises(ParameterError) as err:
        NMPCLaw(model=LTIModel(SYS3), solver="qp")
    assert err.value.name == "solver"


def test_an_infeasible_step_falls_back_and_is_recorded():
    law = NMPCLaw(model=LTIModel(SYS3), N=10, q=1.0, w=0.1, solver="dense", ipopt_fallback=False, **BOUNDS)
    run = law.start(1, 20)
    y_hat, u, y_star = np.zeros((21, 1)), np.zeros((22, 1)), np.ones(40)
    u[5] = run.step(5, y_hat, None, u, y_star)
    seen = u.copy()
    seen[5] = 1.0  # u(t-1) further than du_max above u_max: no input keeps both bounds
    u[6] = run.step(6, y_hat, None, seen, y_star)
    assert run.records.status[5, 0] == SolverStatus.OPTIMAL and run.records.status[6, 0] == SolverStatus.INFEASIBLE
    assert run.records.fallback[6, 0] == toolbox.controllers.solvers.Fallback.PLAN


def test_the_batch_solver_solves_the_rows_asked_for_and_leaves_the_others():
    """``solve(rows)`` and ``solve_single(b)`` (the retries after a failed step) touch only those rows,
    each to what a full solve of its parameters gives; ``ok`` says optimal and finite."""
    law = NMPCLaw(model=LTIModel(SYS3), N=10, q=1.0, w=0.1, solver="dense", **BOUNDS)
    sv = law.start(3, 20).sv
    assert sv.method == "dense"
    rng = np.random.default_rng(1)
    sv.P[:] = rng.normal(0.0, 0.2, sv.P.shape)
    sv.solve()
    first = sv.X.copy()
    assert sv.ok.all() and (sv.status == SolverStatus.OPTIMAL).all()
    sv.P[1] += 0.1
    sv.P[2] -= 0.1
    sv.solve(np.array([1]))
    np.testing.assert_array_equal(sv.X[[0, 2]], first[[0, 2]])
    assert not np.array_equal(sv.X[1], first[1])
    sv.solve_single(2)
    assert not np.array_equal(sv.X[2], first[2])
    np.testing.assert_array_equal(sv.X[0], first[0])
    again = law.start(3, 20).sv
    again.P[:] = sv.P
    again.solve()
    np.testing.assert_allclose(again.X, sv.X, rtol=1e-12, atol=1e-12)
    assert sv.ok.all()


def test_the_condensed_qp_refuses_with_the_whole_message():
    import re

    from toolbox.controllers.nmpc.dense import condensed_qp

    message = ("invalid solver='dense': expected a model linear in its inputs and measurements (LTIModel, a linear "
               "StateSpaceModel): this model makes the problem nonlinear")
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        NMPCLaw(model=PaperModel(), solver="dense")
    multiple = NMPCLaw(model=LTIModel(SYS3), N=5, solver="ipopt", shooting="multiple").start(1, 10).pb
    with pytest.raises(ParameterError, match="^" + re.escape(
            "invalid shooting='multiple': expected 'single' for solver='dense' (a condensed QP)") + "$"):
        condensed_qp(multiple)


@pytest.mark.parametrize("bound", [{"u_max": 0.4}, {"u_min": -0.4}], ids=["upper", "lower"])
def test_a_bound_on_one_side_only_holds_on_the_dense_path(bound):
    """An input bound given on one side (the other infinite) is a row of the condensed QP like two are."""
    res = toolbox.simulate(scenario(steps=60), nmpc("dense", **bound), seeds=[0])
    u = res.u[0, 5:]
    side = u.max() if "u_max" in bound else -u.min()
    assert side <= 0.4 + 1e-12
    assert np.isclose(side, 0.4)  # the bound is reached: it acts
    ipopt = toolbox.simulate(scenario(steps=60), nmpc("ipopt", **bound), seeds=[0])
    assert np.max(np.abs(res.u - ipopt.u)) < 1e-8  # constrained, not clipped afterwards
