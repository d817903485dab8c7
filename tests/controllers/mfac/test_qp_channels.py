"""The constrained predictive step with several inputs and outputs: the QP against law (22)
with channels, per-input bounds (the Nu = 1 clip, bounds on some inputs only), the
batched problem against the per-realization one, bad input, and the closed loop on a
coupled two-input two-output plant.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from channel_parts import COUPLED_LAGGED

import toolbox
from toolbox.controllers import ConstrainedIMFAPC, ConstrainedPredictiveLaw, PredictiveLaw
from toolbox.controllers.mfac.prediction import prediction_matrix, predictive_increments
from toolbox.controllers.mfac.qp import PredictiveQP
from toolbox.controllers.mfac.qp_batch import BatchedPredictiveQP
from toolbox.controllers.solvers import Fallback, SolverStatus, clip_to_feasible
from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, Network, UniformQuantizer
from toolbox.plants import ChannelReference, Constant, SquareWave

#: As the single-channel tests (test_qp.py): the QP's step within 1e-6 of law (22) when no bound is
#: active (Clarabel at 1e-10), and a solution at most 1e-7 outside a hard bound.
LAW_TOL, BOUND_TOL = 1e-6, 1e-7





def _scenario(steps=200, network=None):
    return toolbox.Scenario(plant=COUPLED_LAGGED, reference=ChannelReference((SquareWave(1.0, 100), Constant(0.5))),
                            network=network or Network(BernoulliDoS(1.0), UniformQuantizer(step=(1e-3, 1e-3))),
                            steps=steps)


def _instance(rng, N, Nu, ny, nu, batch=1):
    """A block lower-triangular G1 from a random pseudo-Jacobian sequence, and a tracking error."""
    phi = rng.uniform(-1.5, 1.5, size=(batch, Nu, ny, nu)) + 2.0 * np.eye(ny, nu)
    return prediction_matrix(phi, N), rng.uniform(-3.0, 3.0, size=(batch, N * ny))


# --------------------------------------------------------------------------- no active bound
@pytest.mark.parametrize("N, Nu, ny, nu", [(4, 2, 2, 2), (5, 3, 2, 3), (3, 1, 3, 2)])
@pytest.mark.parametrize("lam", [0.7, (0.5, 2.0, 1.5)], ids=["one-lam", "lam-per-input"])
def test_no_active_bound_gives_law_22_with_channels(N, Nu, ny, nu, lam):
    rng = np.random.default_rng(N * 10 + Nu)
    lam = lam if np.ndim(lam) == 0 else lam[:nu]
    G, E = _instance(rng, N, Nu, ny, nu, batch=3)
    columns = np.tile(np.broadcast_to(lam, (nu,)), Nu)
    law = predictive_increments(G, E, columns)  # (3, Nu nu)
    u_prev = rng.uniform(-1.0, 1.0, size=(3, nu))
    # Bounds 0.5 beyond what law (22) reaches, on every input and output: present but inactive.
    reach = u_prev[:, None, :] + np.cumsum(law.reshape(3, Nu, nu), axis=1)
    bounds = dict(u_min=reach.min(axis=(0, 1)) - 0.5, u_max=reach.max(axis=(0, 1)) + 0.5,
                  du_max=np.abs(law).reshape(3, Nu, nu).max(axis=(0, 1)) + 0.5, y_min=-1e3, y_max=1e3)
    qp = PredictiveQP(N, Nu, lam, ny=ny, nu=nu, **bounds)
    for b in range(3):
        res = qp.solve(G[b], E[b], u_prev[b], np.zeros(ny))
        assert res.status == "optimal" and res.du.shape == (Nu * nu,)
        np.testing.assert_allclose(res.du, law[b], rtol=0, atol=LAW_TOL)
    du, status, *_ = BatchedPredictiveQP(3, qp).solve(G, E, u_prev, np.zeros((3, ny)))
    assert status == "optimal"
    np.testing.assert_allclose(du, law, rtol=0, atol=LAW_TOL)


def test_a_constrained_step_without_bounds_is_the_step_of_law_22_with_channels():
    # The same estimator, AR predictor and data in both runs (Nu = 2: the prediction matrix has two moves);
    # only the increment differs: the QP's against (22)'s closed form, to LAW_TOL, step after step.
    params = dict(N=4, Nu=2, phi0=[[1.0, 0.2], [0.1, 0.8]], mu=1.0, lam=(0.5, 1.5), eta=0.5, eps=1e-6)
    qp_run = ConstrainedPredictiveLaw(**params).start(3, 30, ny=2, nu=2)
    law_run = PredictiveLaw(**params).start(3, 30, ny=2, nu=2)
    rng = np.random.default_rng(2)
    y = np.cumsum(rng.normal(scale=0.3, size=(31, 3, 2)), axis=0)
    dy, u, y_star = np.diff(y, axis=0, prepend=0.0), np.zeros((32, 3, 2)), rng.normal(size=(40, 2))
    for t in range(2, 30):
        a = qp_run.step(t, y, dy, u, y_star)
        b = law_run.step(t, y, dy, u, y_star)
        assert a.shape == (3, 2)
        np.testing.assert_allclose(a, b, rtol=0, atol=LAW_TOL, err_msg=f"t={t}")
        u[t] = b + 0.1 * rng.normal(size=(3, 2))  # excitation, so that the estimate moves
    assert np.ptp(qp_run.phi_log[2:30, :, 0, 1]) > 0.05  # an off-diagonal element moved: a coupled test
    assert np.all(qp_run.records.status[2:30] == SolverStatus.OPTIMAL)


# --------------------------------------------------------------------------- per-input bounds
@pytest.mark.parametrize("u_prev", [(0.9, -0.2), (-0.9, 0.45), (0.0, 0.0)])
def test_nu1_with_a_diagonal_problem_clips_each_inputs_step_into_its_interval(u_prev):
    # Nu = 1 and a diagonal pseudo-Jacobian: the QP separates into one problem per input, each (22)'s
    # step for that input alone clipped into its own feasible interval.
    N, phi, lam = 5, np.array([1.5, -0.8]), 1.0
    G = prediction_matrix(np.diag(phi)[None, None], N)[0]  # (N 2, 2)
    E = np.tile([5.0, 2.0], N)
    u_min, u_max, du_max = np.array([-1.0, -0.5]), np.array([1.0, 0.5]), np.array([0.25, 0.4])
    u_prev = np.array(u_prev)
    alone = phi * (N * E[:2]) / (N * phi * phi + lam)  # each input's law (22), Nu = 1
    expected = clip_to_feasible(u_prev + alone, u_prev, u_min, u_max, du_max) - u_prev
    res = PredictiveQP(N, 1, lam, ny=2, nu=2, u_min=u_min, u_max=u_max, du_max=du_max).solve(G, E, u_prev)
    assert res.status == "optimal"
    np.testing.assert_allclose(res.du, expected, rtol=0, atol=LAW_TOL)
    assert np.any(np.abs(expected - alone) > 0.1)  # a bound binds on some input: the clip is not the identity


def test_a_bound_on_one_input_only_leaves_the_other_free():
    # u_max only on input 0 (inf on input 1), du_max only on input 1: input 0 stops at its bound, input 1's
    # move is its Δu bound; without the bounds both move further.
    N, phi = 4, np.array([[1.0, 0.0], [0.0, 2.0]])
    G, E = prediction_matrix(phi[None, None], N)[0], np.tile([4.0, 4.0], N)
    free = PredictiveQP(N, 1, 1.0, ny=2, nu=2).solve(G, E, (0.0, 0.0)).du
    qp = PredictiveQP(N, 1, 1.0, ny=2, nu=2, u_max=(0.3, math.inf), du_max=(math.inf, 0.2))
    res = qp.solve(G, E, (0.0, 0.0))
    assert free[0] > 0.5 and free[1] > 0.5
    np.testing.assert_allclose(res.du, [0.3, 0.2], rtol=0, atol=LAW_TOL)
    # One row per finite side: u_max on input 0, +-du_max on input 1; the infinite sides are left out.
    assert [c.size for c in qp.problem.constraints] == [1, 1, 1]


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw, name, text", [
    ({"u_max": (1.0, 2.0, 3.0)}, "u_max", "shape (2,)"),
    ({"du_max": (0.5,) * 3}, "du_max", "one per input"),
    ({"y_min": (-1.0, -1.0, -1.0)}, "y_min", "one per output"),
    ({"u_min": (0.0, 1.0), "u_max": (1.0, 0.5)}, "u_min", "(entry 1)"),
    ({"du_max": (0.1, -1.0)}, "du_max[1]", "> 0"),
    ({"lam": (1.0, 0.0)}, "lam[1]", "> 0"),
])
def test_bad_bounds_name_themselves(kw, name, text):
    kw = dict(kw)  # the parameter's own dict stays whole: the test runs the same a second time
    with pytest.raises(ParameterError) as err:
        PredictiveQP(3, 1, kw.pop("lam", 1.0), ny=2, nu=2, **kw)
    assert err.value.name == name and text in str(err.value)


@pytest.mark.parametrize("kw, name, text", [
    ({"u_max": (1.0, 2.0, 3.0)}, "u_max", "shape (2,)"),
    ({"du_max": (0.1, 0.2, 0.3)}, "du_max", "shape (2,)"),
    ({"y_max": (1.0, 2.0, 3.0)}, "y_max", "shape (2,)"),
])
def test_bounds_of_the_wrong_length_are_refused_before_the_first_step(kw, name, text):
    with pytest.raises(ParameterError) as err:
        toolbox.simulate(_scenario(10), ConstrainedIMFAPC(**kw), seeds=1)
    assert err.value.name == name and text in str(err.value)
    with pytest.raises(ParameterError) as err:  # one input: one value
        toolbox.simulate(dataclasses.replace(toolbox.scenarios.paper(), steps=10),
                         ConstrainedIMFAPC(u_max=(1.0, 2.0)), seeds=1)
    assert err.value.name == "u_max" and "shape (1,)" in str(err.value)


def test_contradictory_bounds_are_refused_on_construction():
    with pytest.raises(ParameterError) as err:
        ConstrainedPredictiveLaw(u_min=(-1.0, 0.5), u_max=(1.0, 0.5))
    assert err.value.name == "u_min" and "(entry 1)" in str(err.value)


# --------------------------------------------------------------------------- closed loop
BOUNDS = {"u_min": -0.6, "u_max": (0.6, 0.5), "du_max": (0.3, 0.2)}


@pytest.mark.parametrize("Nu", [1, 2])
def test_closed_loop_on_a_two_by_two_plant_never_breaks_a_hard_bound(Nu):
    # Attacked network (h = 0.8, packets per channel), the bounds of BOUNDS. Measured: every step optimal,
    # no fallback, the largest excess over a bound 3e-12 (bound BOUND_TOL); every bound reached on its input;
    # the settled error (mean |e| over the last 30 steps of each half period) 0.006 ... 0.033 on either
    # channel under the attack (bound 0.05).
    network = Network(BernoulliDoS(0.8), UniformQuantizer(step=(1e-3, 1e-3)), packets="independent")
    controller = ConstrainedIMFAPC(N=5, Nu=Nu, phi0=[[1.0, 0.2], [0.1, 0.8]], mu=1.0, lam=1.0, **BOUNDS)
    res = toolbox.simulate(_scenario(200, network), controller, seeds=[0, 1])
    s, first = res.signals, 5
    assert not res.diverged.any() and res.u.shape == (2, 201, 2)
    assert np.all(s["solver_status"][:, first:] == SolverStatus.OPTIMAL)
    assert np.all(s["fallback"][:, first:] == Fallback.NONE)
    u, du = res.u[:, first:], np.diff(res.u[:, first - 1:], axis=1)
    u_max, du_max = np.array(BOUNDS["u_max"]), np.array(BOUNDS["du_max"])
    assert np.all(u <= u_max + BOUND_TOL) and np.all(u >= BOUNDS["u_min"] - BOUND_TOL)
    assert np.all(np.abs(du) <= du_max + BOUND_TOL)
    assert np.nanmax(s["qp_violation"]) <= BOUND_TOL
    # The bounds bind (else this proves nothing): each input reaches its u_max and its Δu bound.
    np.testing.assert_allclose(u.max(axis=(0, 1)), u_max, atol=1e-6)
    np.testing.assert_allclose(np.abs(du).max(axis=(0, 1)), du_max, atol=1e-6)
    e = np.abs(res.y - res.y_star)[:, np.r_[70:100, 170:200]]
    assert e.mean(axis=(0, 1)).max() < 0.05, e.mean(axis=(0, 1))
