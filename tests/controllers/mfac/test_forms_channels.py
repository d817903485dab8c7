"""The partial and full forms with several channels: the stacked estimate and law against
a plain matrix computation, one channel as the single-channel law, the resets, bad
input, and closed-loop tracking on a coupled two-input two-output plant.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from channel_parts import COUPLED_LAGGED

import toolbox
from toolbox.controllers import Controller, FullFormLaw, PartialFormLaw
from toolbox.controllers.mfac.pseudo_gradient import PseudoGradientEstimator
from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, Network, Receiver, UniformQuantizer
from toolbox.plants import ChannelReference, Constant, HistoryPlant, SquareWave
from toolbox.serialization import from_dict, to_dict


@dataclasses.dataclass(frozen=True)
class Wide(HistoryPlant):
    """One output, two inputs: not square."""

    @property
    def nu(self):
        return 2

    def step(self, t, y, u):
        return 0.5 * y[t] + u[t, :, 0] + u[t, :, 1]


def _scenario(steps=400, network=None):
    return toolbox.Scenario(plant=COUPLED_LAGGED, reference=ChannelReference((SquareWave(1.0, 100), Constant(0.5))),
                            network=network or Network(BernoulliDoS(1.0), UniformQuantizer(step=(1e-3, 1e-3))),
                            steps=steps)


# --------------------------------------------------------------------------- one step against plain matrices
def _histories(rng, steps, batch, m):
    y = rng.normal(size=(steps + 1, batch, m))
    return y, np.diff(y, axis=0, prepend=0.0), rng.normal(size=(steps + 2, batch, m)), rng.normal(size=(steps + 3, m))


def _by_matrices(law, phi, t, y, dy, u, y_star, m):  # noqa: PLR0913 - one realization's whole step
    """One realization's step written with matrix products: ``phi`` is its ``(m, n m)`` stack before the step."""
    ly, lu = law.orders
    n = ly + lu
    dU = [u[max(t - j, 0)] - u[max(t - j - 1, 0)] for j in range(1, lu + 1)]  # Δu(t-1) ... Δu(t-lu)
    dY = [dy[max(t - j, 0)] for j in range(0, ly + 1)]  # Δy(t) ... Δy(t-ly)
    dH = np.concatenate(dY[1:] + dU)  # ΔH(t-1)
    phi = phi + law.eta * np.outer(dy[t] - phi @ dH, dH) / (law.mu + dH @ dH)
    blocks = [phi[:, i * m:(i + 1) * m] for i in range(n)]
    rho = law.step_factors
    k = ly
    history = dY[:-1] + [dY[-1]] + dU[:-1]  # what block i multiplies in the law (the key's slot unused)
    inner = rho[k] * (y_star[t + 1] - y[t]) - sum(rho[i] * blocks[i] @ history[i] for i in range(n) if i != k)
    norm2 = np.linalg.norm(blocks[k], 2) ** 2 if law.norm == "spectral" else np.sum(blocks[k] ** 2)
    u_t = u[t - 1] + blocks[k].T @ inner / (law.lam + norm2)
    return u_t, phi


@pytest.mark.parametrize("law", [
    PartialFormLaw(L=3, eta=0.7, mu=0.5, lam=2.0, eps=1e-9, phi0=(1.5, 0.2, -0.1), rho=(0.9, 0.6, 0.3)),
    FullFormLaw(Ly=2, Lu=2, eta=0.5, mu=1.0, lam=0.5, eps=1e-9, phi0=(0.3, -0.2, 1.2, 0.4), rho=(0.5, 0.4, 1.0, 0.7)),
], ids=["pfdl-3", "ffdl-2-2"])
@pytest.mark.parametrize("m", [2, 3])
@pytest.mark.parametrize("norm", ["frobenius", "spectral"])
def test_a_step_is_the_matrix_law(law, m, norm):
    # Random histories, a stack with off-diagonal terms: estimator and law as matrix products, to round-off
    # (the run adds its sums in a fixed order, the products here in BLAS's: 1e-12 of the values' scale, ~1).
    rng = np.random.default_rng(5)
    batch, steps, t = 3, 12, 9
    stack = law.stacked_estimate(m) + 0.05 * rng.normal(size=(m, law.size * m))
    law = dataclasses.replace(law, phi0=stack.tolist(), norm=norm)
    y, dy, u, y_star = _histories(rng, steps, batch, m)
    run = law.start(batch, steps, ny=m, nu=m)
    got = run.step(t, y, dy, u, y_star)
    assert got.shape == (batch, m)
    for b in range(batch):
        want, phi = _by_matrices(law, stack, t, y[:, b], dy[:, b], u[:, b], y_star, m)
        np.testing.assert_allclose(run.estimator.phi[b], phi, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got[b], want, rtol=0, atol=1e-12)
    assert not run.estimator.reset.any()  # no reset blurred the comparison


def test_one_channel_through_channel_axes_is_the_single_channel_step_bit_for_bit():
    # The same run code with a channel axis of one: histories (time, B, 1), a (1, n) stack, output (B, 1).
    law = FullFormLaw(Ly=1, Lu=2, eta=0.5, mu=1.0, lam=2.0, phi0=(0.4, 1.0, 0.2), rho=(1.0, 0.5, 0.25))
    matrix = dataclasses.replace(law, phi0=[[0.4, 1.0, 0.2]])
    rng = np.random.default_rng(1)
    y, dy, u, y_star = _histories(rng, 30, 4, 1)
    flat, axis = law.start(4, 30), matrix.start(4, 30)
    for t in range(3, 30):
        a = flat.step(t, y[..., 0], dy[..., 0], u[..., 0], y_star[:, 0])
        b = axis.step(t, y, dy, u, y_star)
        assert b.shape == (4, 1)
        np.testing.assert_array_equal(b[:, 0], a)
    np.testing.assert_array_equal(axis.phi_log, flat.phi_log)


# --------------------------------------------------------------------------- resets
def _stack_estimator(rule, **kw):
    # m = 2, PFDL L = 2: key block 0 (columns 0, 1), diagonal phi0 [1.0, 0.5]
    phi0 = np.array([[1.0, 0.1, 0.2, 0.0], [-0.1, 0.5, 0.0, 0.3]])
    return PseudoGradientEstimator(2, eta=1.0, mu=1.0, eps=1e-3, phi0=phi0, key=0, reset=rule, **kw), phi0


def test_vector_reset_of_a_stack_on_a_diagonal_sign_change_only():
    est, phi0 = _stack_estimator("vector")
    dh = np.array([[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])  # realization 0 moves column 1, realization 1 column 0
    # Realization 0: Δy = [-5, -5] moves column 1: phi_01 (off-diagonal) goes negative, phi_11 (diagonal) too.
    # Realization 1: Δy = [-5, 0] moves column 0: phi_00 = 1 + (-5 - 1) / 2 = -2 (diagonal): reset;
    est.update(np.array([[-5.0, -5.0], [0.0, -5.0]]), dh)
    assert est.reset.tolist() == [True, False]
    np.testing.assert_array_equal(est.phi[0], phi0)
    # realization 1: Δy = [0, -5] on column 0: phi_00 = 1 - 1/2 = 0.5 > 0 and phi_10 = -0.1 - 4.9 / 2 (off-diagonal)
    np.testing.assert_allclose(est.phi[1][:, 0], [0.5, -0.1 + (-5.0 + 0.1) / 2.0], atol=1e-15)


def test_vector_reset_of_a_stack_on_a_small_regressor():
    est, phi0 = _stack_estimator("vector")
    est.update(np.array([[0.3, 0.0], [0.3, 0.0]]), np.array([[1e-4, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0]]))
    assert est.reset.tolist() == [True, False]
    np.testing.assert_array_equal(est.phi[0], phi0)


def test_component_reset_per_diagonal_element_with_a_value_per_channel():
    est, phi0 = _stack_estimator("component", phi_reset=(0.7, 0.4))
    # Column 1 moves: phi_11 = 0.5 + (-5 - 0.5) / 2 < 0: channel 1 resets to 0.4; phi_00 untouched.
    est.update(np.array([[0.0, -5.0]]).repeat(2, 0), np.array([[0.0, 1.0, 0.0, 0.0]]).repeat(2, 0))
    assert est.reset.tolist() == [[False, True], [False, True]]
    assert est.phi[0][1, 1] == 0.4 and est.phi[0][0, 0] == 1.0
    assert est.phi[0][0, 1] == pytest.approx(0.1 + (0.0 - 0.1) / 2.0, abs=1e-15)  # off-diagonal: updated, kept


def test_dominance_reset_element_by_element_of_the_key_block():
    # b1 = 0.3, b2 = 0.5, alpha = 4: diagonal in [0.5, 2], off-diagonal |.| <= 0.3, signs kept where nonzero.
    phi0 = np.array([[1.0, 0.1, 0.2, 0.0], [0.0, 1.0, 0.0, 0.3]])
    est = PseudoGradientEstimator(1, eta=1.0, mu=1.0, eps=1e-3, phi0=phi0, key=0, reset="dominance", b1=0.3,
                                  b2=0.5, alpha=4.0)
    est.phi = np.array([[[2.5, -0.05, 9.0, 9.0], [0.4, 0.7, 9.0, 9.0]]])  # before the update
    est.update(np.zeros((1, 2)), np.zeros((1, 4)))  # no regressor: the update leaves the estimate as it is
    # phi_00 = 2.5 > alpha b2 = 2: reset; phi_01 = -0.05 changed sign: reset; phi_10 = 0.4 > b1 (started at 0,
    # no sign test): reset; phi_11 = 0.7 inside [0.5, 2]: kept; the lag-2 block (9.0) is never reset.
    assert est.reset.tolist() == [[[True, True], [True, False]]]
    np.testing.assert_array_equal(est.phi[0], [[1.0, 0.1, 9.0, 9.0], [0.0, 0.7, 9.0, 9.0]])


# --------------------------------------------------------------------------- bad input
_EYE2 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]


@pytest.mark.parametrize("kw, name, text", [
    ({"phi0": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]}, "phi0", "shape (m, 2 m); got shape (2, 3)"),
    ({"phi0": [[0.0, 0.0, 0.1, 0.0], [0.0, 1.0, 0.0, 0.1]]}, "phi0", "nonzero diagonal"),
    ({"phi0": [[1.0, 0.0, np.nan, 0.0], [0.0, 1.0, 0.0, 0.1]]}, "phi0", "finite"),
    ({"phi0": _EYE2, "reset": "component", "phi_reset": -0.5}, "phi_reset", "signs"),
    ({"phi0": [[1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0]], "reset": "component", "phi_reset": (0.5, 0.5)},
     "phi_reset", "signs"),
    ({"phi0": _EYE2, "reset": "component", "phi_reset": (0.5, 0.5, 0.5)}, "phi_reset", "one per channel (2)"),
    ({"reset": "dominance", "b2": 0.5, "alpha": 2.0}, "b1", "needs b1, b2 and alpha"),
    ({"reset": "dominance", "b1": 0.3, "b2": 0.5}, "alpha", "needs b1, b2 and alpha"),
    ({"reset": "dominance", "b1": 0.3, "b2": 0.5, "alpha": 0.5}, "alpha", ">= 1"),
    ({"b1": 0.3}, "b1", 'only reset="dominance"'),
    ({"norm": "nuclear"}, "norm", "frobenius"),
])
def test_a_bad_stacked_parameter_is_refused_on_construction(kw, name, text):
    with pytest.raises(ParameterError) as err:
        PartialFormLaw(L=2, **kw)
    assert err.value.name == name and text in str(err.value)


@pytest.mark.parametrize("law, plant, name, text", [
    (PartialFormLaw(L=2, phi0=[[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]), None, "phi0", "shape (1, 2)"),
    (PartialFormLaw(L=2, phi0=[[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
                               [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]]), COUPLED_LAGGED, "phi0", "shape (2, 4)"),
    (PartialFormLaw(L=2, reset="component", phi_reset=(0.5, 0.5, 0.5)), COUPLED_LAGGED, "phi_reset", "(2,)"),
    (FullFormLaw(Ly=1, Lu=1), Wide(), "plant channels", "square plant"),
])
def test_channels_the_law_cannot_take_are_refused_before_the_first_step(law, plant, name, text):
    # A 2 × 4 stack in a single-channel loop, a 3-channel stack or 3 reset values on a 2 × 2 plant, a
    # non-square plant: refused when the run starts, naming the parameter and the shape it needs.
    scenario = toolbox.scenarios.ideal(dataclasses.replace(toolbox.scenarios.paper(), steps=20)) if plant is None \
        else dataclasses.replace(_scenario(20), plant=plant) if plant.ny == 2 \
        else dataclasses.replace(toolbox.scenarios.ideal(_scenario(20)), plant=plant, reference=Constant(1.0))
    with pytest.raises(ParameterError) as err:
        toolbox.simulate(scenario, Controller(law), seeds=1)
    assert err.value.name == name and text in str(err.value)


def test_a_stacked_phi0_round_trips_through_files():
    law = PartialFormLaw(L=2, phi0=[[1, 0.1, 0.2, 0], [0, 0.5, 0, 0.3]], reset="component", phi_reset=[0.5, 0.2])
    assert law.phi0 == ((1.0, 0.1, 0.2, 0.0), (0.0, 0.5, 0.0, 0.3)) and law.phi_reset == (0.5, 0.2)
    assert from_dict(to_dict(Controller(law))).law == law


def test_a_number_or_a_vector_phi0_fills_each_blocks_diagonal():
    law = FullFormLaw(Ly=1, Lu=2, phi0=(0.1, 1.5, -0.2))
    stack = law.stacked_estimate(2)
    np.testing.assert_array_equal(stack, np.hstack([0.1 * np.eye(2), 1.5 * np.eye(2), -0.2 * np.eye(2)]))
    np.testing.assert_array_equal(PartialFormLaw(L=2, phi0=0.8).stacked_estimate(3),
                                  np.hstack([0.8 * np.eye(3), np.zeros((3, 3))]))


# --------------------------------------------------------------------------- closed loop
TRACKING = [
    ("pfdl-2", PartialFormLaw(L=2, phi0=1.0, mu=1.0, lam=1.0, eta=0.5)),
    ("pfdl-3-component", PartialFormLaw(L=3, phi0=1.0, mu=1.0, lam=1.0, eta=0.5, reset="component",
                                        phi_reset=0.5)),
    ("ffdl-1-2", FullFormLaw(Ly=1, Lu=2, phi0=(0.1, 1.0, 0.1), mu=1.0, lam=1.0, eta=0.5)),
]


@pytest.mark.parametrize("name, law", TRACKING, ids=[c[0] for c in TRACKING])
def test_closed_loop_tracking_on_a_coupled_two_by_two_plant(name, law):
    # Square wave of amplitude 1 (half period 100) on channel 0, 0.5 on channel 1, ideal network but a
    # fine quantizer (step 1e-3). Settled error: mean |e| over the last 30 steps of each half period;
    # measured 1.7e-4 ... 6.3e-4 on either channel (bound 2e-3). The estimate sees the coupling: its
    # key block's off-diagonal elements reach 0.018 ... 0.17 in magnitude (bound 0.01).
    res = toolbox.simulate(_scenario(), Controller(law, receiver=Receiver()), seeds=2)
    assert res.y.shape == (2, 401, 2) and res.u.shape == (2, 401, 2)
    assert (res.diverged_at == -1).all()
    e = np.abs(res.y - res.y_star)
    settled = np.concatenate([np.arange(h - 30, h) for h in (100, 200, 300, 400)])
    assert e[:, settled].mean(axis=(0, 1)).max() < 2e-3, e[:, settled].mean(axis=(0, 1))
    off_diagonal = res.signals["phi"][..., [0, 1], [1, 0]]  # phi_01, phi_10 of the key block
    assert np.nanmin(np.nanmax(np.abs(off_diagonal), axis=(0, 1))) > 1e-2
    assert np.abs(np.diff(res.u[:, 5:, 1], axis=1)).max() > 1e-2  # the second input acts
    for key in ("phi", "phi_1"):
        assert res.signals[key].shape == (2, 401, 2, 2)
    np.testing.assert_array_equal(res.signals["phi"], res.signals[f"phi_{law.key + 1}"])
