"""DeePC with several inputs and outputs: block-Hankel data, the equivalence with exact-model
MPC, the dense path against the cvxpy path, tracking, and bad input.

The plant is the coupled two-input two-output LTI plant of ``tests/mimo_lti.py``, and the
reference MPC knows its exact model (DAQP on the condensed QP). Measured over 120 steps
with per-output weights (1, 2), per-input weights (0.1, 0.05) and, bounded, ``u_1`` at its
bound at 19 steps, ``u_2`` at 2, ``Δu`` at its bound at 9 and 20: without bounds <= 5e-15 on
every path; with bounds 2.8e-15 on the dense path, 1.2e-11 on the cvxpy path at Clarabel's
tolerance 1e-14, 6.1e-13 with the active-set polish.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from mimo_lti import A2, B2, C2, D2, ExactMIMOMPCLaw, MIMOPlant

import toolbox
from toolbox.controllers import DeePC, DeePCLaw, Experiment, RecordedData
from toolbox.controllers.deepc.data import HankelData, hankel, persistency_of_excitation
from toolbox.controllers.solvers import SolverStatus
from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, Network, Receiver, UniformQuantizer
from toolbox.plants import ChannelReference, Constant, SquareWave

TIGHT = dict(tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-14)
BOUNDS = dict(u_min=(-1.0, -np.inf), u_max=(1.0, 0.8), du_max=(0.5, 0.3))
WEIGHTS = dict(q=(1.0, 2.0), w=(0.1, 0.05))
RECEIVER = Receiver("hold", "none")
PLANT = MIMOPlant()
DATA = Experiment(plant=PLANT, length=400, seed=1)


def scenario(steps=120, network=None, reference=None):
    ref = reference or ChannelReference((SquareWave(1.0, 40.0), SquareWave(0.5, 30.0)))
    return toolbox.Scenario(plant=PLANT, reference=ref, network=network or Network(), steps=steps)


def deepc(**kw):
    return DeePC(data=kw.pop("data", DATA), receiver=RECEIVER, **({"T_ini": 4, "N": 10} | WEIGHTS | kw))


# --------------------------------------------------------------------------- data
def test_block_hankel_layout_puts_the_channels_of_a_sample_in_consecutive_rows():
    x = np.arange(14.0).reshape(7, 2)
    H = hankel(x, 3)
    assert H.shape == (6, 5)
    assert all(H[2 * i + c, j] == x[i + j, c] for i in range(3) for c in range(2) for j in range(5))


def test_one_channel_of_the_block_hankel_matrix_is_the_scalar_one():
    x = np.linspace(-1.0, 2.0, 9)
    assert np.array_equal(hankel(x[:, None], 4), hankel(x, 4))


def test_the_experiment_on_a_plant_of_two_channels_pairs_u_k_with_y_k_plus_1():
    u_d, y_d = Experiment(plant=PLANT, length=60, seed=3).samples()
    assert u_d.shape == (60, 2) and y_d.shape == (60, 2)
    A, B, C, D = (np.asarray(m) for m in (A2, B2, C2, D2))
    x = np.zeros(4)
    for k in range(60):
        x = A @ x + B @ u_d[k]
        np.testing.assert_allclose(y_d[k], C @ x + D @ u_d[k], rtol=0, atol=1e-13)
    assert len({tuple(np.sign(u_d[:, c])) for c in range(2)}) == 2  # each input its own draws


def test_hankel_data_rows_and_rank():
    u_d, y_d = DATA.samples()
    data = HankelData.from_data(u_d, y_d, 4, 10)
    assert (data.nu, data.ny) == (2, 2) and data.H.shape == (4 * 14, 400 - 14 + 1)
    s = np.linalg.svd(data.H, compute_uv=False)
    assert int(np.sum(s > 1e-10 * s[0])) == 2 * 14 + 4  # nu L + n (Willems' lemma)
    assert persistency_of_excitation(u_d, 14 + 4) == (36, True)


def test_recorded_data_of_two_channels_equal_the_experiment():
    u_d, y_d = DATA.samples()
    a = toolbox.simulate(scenario(60), deepc(), seeds=[0])
    b = toolbox.simulate(scenario(60), deepc(data=RecordedData(u=u_d, y=y_d)), seeds=[0])
    assert np.array_equal(a.u, b.u)


# --------------------------------------------------------------------------- the trust test
@pytest.mark.parametrize("bounds", [{}, BOUNDS], ids=["free", "bounded"])
@pytest.mark.parametrize("how, tol", [("dense", 1e-13), ("tight", 5e-11), ("polish", 5e-12)])
def test_deepc_equals_exact_model_mpc_with_channels(bounds, how, tol):
    options = {"dense": dict(qp="dense"), "tight": dict(qp="cvxpy", solver_options=TIGHT),
               "polish": dict(qp="cvxpy", polish=True)}[how]
    sc = scenario()
    d = toolbox.simulate(sc, deepc(**options, **bounds), seeds=[0])
    m = toolbox.simulate(sc, toolbox.Controller(ExactMIMOMPCLaw(plant=PLANT, T_ini=4, N=10, **WEIGHTS, **bounds),
                                                receiver=RECEIVER), seeds=[0])
    assert np.all(d.solver_status[0, 5:] == SolverStatus.OPTIMAL) and np.all(m.mpc_success[0, 5:] == 1)
    if bounds:  # every bound acts
        assert np.all(np.sum(np.isclose(m.u[0], [1.0, 0.8], atol=1e-12), axis=0) >= 2)
        assert np.all(np.sum(np.isclose(np.abs(np.diff(m.u[0], axis=0)), [0.5, 0.3], atol=1e-12), axis=0) >= 5)
        assert np.all(d.u[0] <= np.array([1.0, 0.8]) + 1e-12) and np.all(d.u[0, :, 0] >= -1.0 - 1e-12)
    assert np.max(np.abs(d.u - m.u)) < (tol if bounds else 1e-13)
    assert np.all(np.max(np.abs(d.u[0]), axis=0) > 0.3)  # both inputs move


def test_deepc_tracks_steps_on_both_outputs():
    ref = ChannelReference((SquareWave(1.0, 60.0), Constant(-0.5)))
    r = toolbox.simulate(scenario(180, reference=ref), deepc(**BOUNDS), seeds=[0])
    err = np.abs(r.y[0] - r.y_star[0])
    for end in (59, 119, 179):  # the last samples of each plateau of output 1; output 2 is constant
        assert np.all(err[end - 4 : end + 1] < 1e-3), (end, err[end - 4 : end + 1])


# --------------------------------------------------------------------------- dense against cvxpy
NOISY = Experiment(plant=PLANT, length=400, seed=2, noise_std=0.01)


@pytest.mark.parametrize("bounds", [{}, BOUNDS], ids=["free", "bounded"])
@pytest.mark.parametrize("setting", [dict(), dict(incremental=True),
                                     dict(data=NOISY, lambda_g=5.0, lambda_y=100.0),
                                     dict(data=NOISY, lambda_g=5.0, regularizer="projection", lambda_y=100.0)],
                         ids=["exact", "incremental", "norm", "projection"])
def test_dense_equals_cvxpy_with_channels(bounds, setting):
    # Packet loss with held values makes the unbounded incremental form diverge on this plant (on both paths):
    # it gets the quantizer alone.
    loss = BernoulliDoS(0.0 if setting.get("incremental") else 0.3)
    sc = scenario(80, network=Network(loss, UniformQuantizer(step=(0.02, 0.05)), packets="independent"))
    dense = toolbox.simulate(sc, deepc(qp="dense", **setting, **bounds), seeds=[0, 1])
    ref = toolbox.simulate(sc, deepc(qp="cvxpy", polish=True, **setting, **bounds), seeds=[0, 1])
    assert np.all(dense.diverged_at == -1)
    assert all(SolverStatus(s).solved for s in np.unique(dense.solver_status[:, 5:]))
    assert np.max(np.abs(dense.u - ref.u)) < 1e-8


def test_a_weight_given_per_channel_as_the_same_number_is_that_number():
    sc = scenario(60)
    a = toolbox.simulate(sc, deepc(q=2.0, w=0.1, u_max=1.0, du_max=0.5), seeds=[0])
    b = toolbox.simulate(sc, deepc(q=(2.0, 2.0), w=(0.1, 0.1), u_max=(1.0, 1.0), du_max=(0.5, 0.5)), seeds=[0])
    assert np.array_equal(a.u, b.u)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw, name", [
    (dict(q=(1.0, 2.0, 3.0)), "q"),
    (dict(w=(0.1,)), "w"),
    (dict(u_max=(1.0, 2.0, 3.0)), "u_max"),
    (dict(du_max=(0.5, -0.5)), "du_max[1]"),
    (dict(u_min=(0.0, 0.0), u_max=(1.0, -1.0)), "u_min"),
    (dict(q=((1.0, 0.0), (0.0, 1.0))), "q"),
])
def test_per_channel_parameters_of_the_wrong_size_are_refused(kw, name):
    with pytest.raises(ParameterError, match=rf"invalid {re.escape(name)}="):
        DeePCLaw(data=DATA, T_ini=4, N=10, **kw)


def test_the_message_names_the_expected_shape():
    with pytest.raises(ParameterError, match=r"shape \(2,\); got shape \(3,\)"):
        DeePCLaw(data=DATA, T_ini=4, N=10, q=(1.0, 2.0, 3.0))


@pytest.mark.parametrize("u, y, name", [
    (np.zeros((100, 2, 1)), np.zeros((100, 2)), "data.u"),
    (np.zeros((100, 2)), np.zeros((99, 2)), "data.y"),
    (np.zeros((100, 2)), np.zeros((100, 0)), "data.y"),
])
def test_data_of_the_wrong_shape_are_refused(u, y, name):
    with pytest.raises(ParameterError, match=rf"invalid {name}\b"):
        RecordedData(u=u, y=y)


def test_a_plant_whose_channels_are_not_the_datas_is_refused_before_the_first_step():
    siso = toolbox.scenarios.paper()
    with pytest.raises(ParameterError, match=r"plant channels.*2 output\(s\) and 2 input\(s\)"):
        toolbox.simulate(siso, deepc(), seeds=[0])
    with pytest.raises(ParameterError, match=r"plant channels.*1 output\(s\) and 1 input\(s\)"):
        toolbox.simulate(scenario(20), DeePC.paper(), seeds=[0])


def test_too_few_samples_for_the_channels_are_refused():
    u_d, y_d = DATA.samples()
    with pytest.raises(ParameterError, match=r"at least \(4 \+ 1\) \(T_ini \+ N\) - 1 = 69"):
        DeePCLaw(data=RecordedData(u=u_d[:60], y=y_d[:60]), T_ini=4, N=10)
