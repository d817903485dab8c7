"""The partial and full forms of MFAC: equivalences, hand-worked steps, resets, validation.

The book examples' published code is in ``test_reference_forms.py``.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from same_results import assert_same_results

import toolbox
from toolbox.controllers import FFDLMFAC, MFAC, PFDLMFAC, Controller, FullFormLaw, MFACLaw, PartialFormLaw
from toolbox.controllers.mfac.forms import PseudoGradientEstimator
from toolbox.controllers.presets import controller_from_mapping
from toolbox.errors import ParameterError
from toolbox.network import Receiver
from toolbox.scenarios import ideal
from toolbox.serialization import from_dict, to_dict

ESTIMATOR = ("eta", "mu", "lam", "eps", "phi0", "rho", "u_min", "u_max")
RECEIVERS = [Receiver("zero", "plain"), Receiver("hold", "encoder")]


def _same(a, b):
    assert_same_results(a, b, ("y", "u", "y_received", "phi"), bits=False)


# --------------------------------------------------------------------------- equivalences
@pytest.mark.parametrize("receiver", RECEIVERS, ids=["naive", "imfapc"])
@pytest.mark.parametrize("params", [
    {},                                                   # the paper's (MFAC.paper)
    {"rho": 0.5, "mu": 1.0, "lam": 2.0, "phi0": 0.8},
    {"u_min": -3.0, "u_max": 3.0},                        # output saturation active
    {"phi0": -1.5},                                       # a negative gain's sign is kept
])
def test_pfdl_with_length_one_is_cfdl_bit_for_bit(short_paper, receiver, params):
    cfdl = MFAC.paper(receiver=receiver, **params)
    pfdl = Controller(law=PartialFormLaw(L=1, **{k: getattr(cfdl.law, k) for k in ESTIMATOR}), receiver=receiver)
    seeds = range(12)
    a, b = toolbox.simulate(short_paper, cfdl, seeds), toolbox.simulate(short_paper, pfdl, seeds)
    _same(a, b)
    assert np.ptp(a.phi[np.isfinite(a.phi)]) > 0.1  # the estimate moved: a nontrivial comparison


@pytest.mark.parametrize("L", [1, 2, 3, 5])
@pytest.mark.parametrize("reset", ["vector", "component"])
def test_ffdl_without_output_terms_is_pfdl(short_paper, L, reset):
    common = dict(eta=0.7, mu=1.0, lam=15.0, eps=1e-3, phi0=1.5, rho=tuple(np.linspace(1.0, 0.5, L)), reset=reset)
    pfdl = Controller(law=PartialFormLaw(L=L, **common), receiver=Receiver("hold", "encoder"))
    ffdl = Controller(law=FullFormLaw(Ly=0, Lu=L, **common), receiver=Receiver("hold", "encoder"))
    a, b = toolbox.simulate(short_paper, pfdl, range(6)), toolbox.simulate(short_paper, ffdl, range(6))
    _same(a, b)
    if L > 1:
        for i in range(1, L + 1):
            assert np.array_equal(a.signals[f"phi_{i}"], b.signals[f"phi_{i}"], equal_nan=True)


def test_a_longer_form_is_not_the_compact_form(short_paper):
    # The equivalence tests above could pass with a law that ignores L: here L matters.
    a = toolbox.simulate(short_paper, PFDLMFAC.paper(L=1, mu=1.0, receiver=Receiver()), range(3))
    b = toolbox.simulate(short_paper, PFDLMFAC.paper(L=3, mu=1.0, receiver=Receiver()), range(3))
    assert np.nanmax(np.abs(a.u - b.u)) > 1e-2


def test_batch_equals_single_runs_and_is_deterministic(short_paper):
    ctl = FFDLMFAC.paper(mu=1.0, receiver=Receiver())
    batch = toolbox.simulate(short_paper, ctl, seeds=[3, 8, 11])
    for i, s in enumerate([3, 8, 11]):
        one = toolbox.simulate(short_paper, ctl, seeds=[s])
        assert np.array_equal(batch.u[i], one.u[0], equal_nan=True)
    again = toolbox.simulate(short_paper, ctl, seeds=[3, 8, 11])
    assert np.array_equal(batch.u, again.u, equal_nan=True)


# --------------------------------------------------------------------------- hand-worked steps
def _step(law, t, y, u, y_star, dy=None):
    """One step of a fresh run at time t, histories as 1-realization columns."""
    y_hat = np.asarray(y, float)[:, None]
    dy_hat = np.diff(y_hat, axis=0, prepend=0.0) if dy is None else np.asarray(dy, float)[:, None]
    run = law.start(1, len(y) - 1)
    out = run.step(t, y_hat, dy_hat, np.asarray(u, float)[:, None], np.asarray(y_star, float))
    return float(out[0]), run.estimator.phi[0].copy()


def test_ffdl_step_by_hand():
    # Ly = 1, Lu = 2 at t = 4: Phi(3) = phi0 = [0.4, 1.0, 0.2], eta = 0.5, mu = 1, lam = 2, rho = [1, 0.5, 0.25].
    law = FullFormLaw(Ly=1, Lu=2, eta=0.5, mu=1.0, lam=2.0, eps=1e-6, phi0=(0.4, 1.0, 0.2), rho=(1.0, 0.5, 0.25))
    y = [0.0, 0.0, 0.5, 1.0, 1.8]          # y(0..4): Δy(3) = 0.5, Δy(4) = 0.8
    u = [0.0, 0.0, 1.0, 1.5, 0.0, 0.0]     # u(0..3): Δu(3) = 0.5, Δu(2) = 1.0
    y_star = [0.0] * 5 + [3.0, 3.0]        # y*(5) = 3
    u4, phi = _step(law, 4, y, u, y_star)
    # ΔH(3) = [Δy(3), Δu(3), Δu(2)] = [0.5, 0.5, 1.0]; ||ΔH||^2 = 1.5; Phi(3)·ΔH = 0.2 + 0.5 + 0.2 = 0.9
    # innovation Δy(4) - 0.9 = -0.1; Phi(4) = Phi(3) + 0.5 ΔH (-0.1) / 2.5 = Phi(3) - 0.02 ΔH
    expected_phi = np.array([0.4 - 0.01, 1.0 - 0.01, 0.2 - 0.02])
    np.testing.assert_allclose(phi, expected_phi, rtol=0, atol=1e-15)
    p1, p2, p3 = expected_phi
    a = p2 / (2.0 + p2**2)
    # u(4) = u(3) + a [rho_2 (y*(5) - y(4)) - rho_1 p1 Δy(4) - rho_3 p3 Δu(3)]
    expected_u = 1.5 + a * (0.5 * (3.0 - 1.8) - 1.0 * p1 * 0.8 - 0.25 * p3 * 0.5)
    assert u4 == pytest.approx(expected_u, abs=1e-15)
    # the wrong readings give other numbers: y*(t) for y*(t+1), Δy(t-1) in the law, Δu(t-2) for Δu(t-1)
    for wrong in (1.5 + a * (0.5 * (0.0 - 1.8) - p1 * 0.8 - 0.25 * p3 * 0.5),
                  1.5 + a * (0.5 * 1.2 - p1 * 0.5 - 0.25 * p3 * 0.5),
                  1.5 + a * (0.5 * 1.2 - p1 * 0.8 - 0.25 * p3 * 1.0)):
        assert abs(u4 - wrong) > 1e-3


def test_pfdl_step_by_hand():
    # L = 3 at t = 5: ΔU(4) = [Δu(4), Δu(3), Δu(2)]; the law's history terms use Δu(4), Δu(3).
    law = PartialFormLaw(L=3, eta=1.0, mu=0.5, lam=1.0, eps=1e-6, phi0=(2.0, 0.5, -0.5), rho=0.5)
    y = [0.0, 0.0, 0.0, 0.2, 0.4, 1.0]
    u = [0.0, 0.0, 0.0, 1.0, 0.5, 0.0, 0.0]   # Δu(2) = 0, Δu(3) = 1, Δu(4) = -0.5
    y_star = [0.0] * 6 + [2.0, 2.0]
    u5, phi = _step(law, 5, y, u, y_star)
    dU = np.array([-0.5, 1.0, 0.0])
    phi_prev = np.array([2.0, 0.5, -0.5])
    expected_phi = phi_prev + dU * (0.6 - phi_prev @ dU) / (0.5 + dU @ dU)
    np.testing.assert_allclose(phi, expected_phi, atol=1e-15)
    p = expected_phi
    expected_u = 0.5 + p[0] / (1.0 + p[0] ** 2) * (0.5 * (2.0 - 1.0) - (0.5 * p[1] * -0.5 + 0.5 * p[2] * 1.0))
    assert u5 == pytest.approx(expected_u, abs=1e-15)


# --------------------------------------------------------------------------- resets
def _estimator(rule, **kw):
    base = dict(eta=1.0, mu=1.0, eps=1e-3, phi0=(1.0, 0.3, 0.2), key=1, reset=rule)
    return PseudoGradientEstimator(2, **(base | kw))


def test_vector_reset_returns_the_whole_estimate_to_phi0():
    est = _estimator("vector")
    est.phi = np.array([[5.0, 2.0, 7.0], [5.0, 2.0, 7.0]])
    # row 0: a regressor below eps (tiny step, the estimate barely moves); row 1: a regular step
    phi = est.update(np.array([0.0, 0.1]), np.array([[1e-4, 1e-4, 1e-4], [0.1, 0.1, 0.1]]))
    assert est.reset.tolist() == [True, False]
    np.testing.assert_array_equal(phi[0], [1.0, 0.3, 0.2])
    assert phi[1, 0] != 1.0


def test_vector_reset_on_a_sign_change_of_the_key_component():
    est = _estimator("vector")
    # dy = -5 with ΔH = [0, 1, 0] drives the key component (0.3) negative: the sign rule fires
    phi = est.update(np.array([-5.0, 0.5]), np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]]))
    assert est.reset.tolist() == [True, False]
    np.testing.assert_array_equal(phi[0], [1.0, 0.3, 0.2])
    assert phi[1, 1] == pytest.approx(0.3 + 1.0 * (0.5 - 0.3) / 2.0)


def test_vector_reset_on_a_small_estimate():
    est = PseudoGradientEstimator(1, eta=1.0, mu=1.0, eps=0.5, phi0=(0.2, 1.0), key=1)
    # Phi(t-1) = [0.2, 1.0], ΔH = [0, 1], dy = 0 -> key 1 + (0 - 1) / 2 = 0.5; ||Phi|| = sqrt(0.04 + 0.25) > 0.5
    est.update(np.array([0.0]), np.array([[0.0, 1.0]]))
    assert not est.reset[0]
    est.phi = np.array([[0.1, 0.3]])
    est.update(np.array([0.3]), np.array([[0.0, 1.0]]))  # innovation 0: ||[0.1, 0.3]|| = 0.32 <= 0.5
    assert est.reset[0]
    np.testing.assert_array_equal(est.phi[0], [0.2, 1.0])


def test_component_reset_touches_the_key_component_only():
    est = _estimator("component", phi_reset=0.5)
    phi = est.update(np.array([-5.0, 0.5]), np.array([[0.0, 1.0, 0.0], [1e-9, 1e-9, 1e-9]]))
    assert est.reset.tolist() == [True, False]  # row 1: a tiny regressor is no reason to reset under this rule
    assert phi[0, 1] == 0.5 and phi[0, 0] == 1.0 and phi[0, 2] == 0.2
    assert phi[1, 1] == pytest.approx(0.3, abs=1e-8)


def test_component_reset_keeps_a_negative_sign():
    est = PseudoGradientEstimator(1, eta=1.0, mu=1.0, eps=1e-3, phi0=(-1.0,), key=0, reset="component",
                                  phi_reset=-0.5)
    est.update(np.array([5.0]), np.array([[1.0]]))  # -1 + (5 + 1) / 2 = 2 > 0: wrong sign, reset
    assert est.reset[0] and est.phi[0, 0] == -0.5


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("law, kw, name", [
    (PartialFormLaw, {"L": 0}, "L"),
    (PartialFormLaw, {"L": 2.5}, "L"),
    (FullFormLaw, {"Ly": -1}, "Ly"),
    (FullFormLaw, {"Lu": 0}, "Lu"),
    (PartialFormLaw, {"eta": 1.5}, "eta"),
    (PartialFormLaw, {"mu": 0.0}, "mu"),
    (PartialFormLaw, {"lam": -1.0}, "lam"),
    (PartialFormLaw, {"eps": 0.0}, "eps"),
    (PartialFormLaw, {"phi0": 0.0}, "phi0"),
    (PartialFormLaw, {"L": 2, "phi0": (0.0, 1.0)}, "phi0"),
    (PartialFormLaw, {"L": 2, "phi0": (1.0, 1.0, 1.0)}, "phi0"),
    (FullFormLaw, {"Ly": 1, "Lu": 1, "phi0": (1.0, 0.0)}, "phi0"),
    (PartialFormLaw, {"rho": 1.5}, "rho"),
    (PartialFormLaw, {"L": 2, "rho": (0.5, 0.0)}, "rho[1]"),
    (PartialFormLaw, {"L": 2, "rho": (0.5,)}, "rho"),
    (PartialFormLaw, {"rho": True}, "rho"),
    (PartialFormLaw, {"reset": "textbook"}, "reset"),
    (PartialFormLaw, {"phi_reset": 0.5}, "phi_reset"),
    (PartialFormLaw, {"reset": "component", "phi_reset": -0.5}, "phi_reset"),
    (PartialFormLaw, {"u_min": 1.0, "u_max": 1.0}, "u_min"),
])
def test_bad_parameters_name_themselves(law, kw, name):
    with pytest.raises(ParameterError) as err:
        law(**kw)
    assert err.value.name == name
    assert "expected" in str(err.value) and name in str(err.value)


@pytest.mark.parametrize("make, name", [
    (lambda: PFDLMFAC.paper(L=10**12), "L"),  # 10**12, not 10**9: were the cap gone, this fails fast, not slowly
    (lambda: PartialFormLaw(L=1001), "L"),
    (lambda: FullFormLaw(Ly=10**12), "Ly"),
    (lambda: FFDLMFAC.paper(Lu=1001), "Lu"),
])
def test_a_linearization_length_above_the_cap_is_refused_before_any_vector_is_built(make, name):
    with pytest.raises(ParameterError) as err:
        make()
    low = 0 if name == "Ly" else 1
    assert err.value.name == name
    assert str(err.value).startswith(f"invalid {name}={err.value.value}: expected an integer in [{low}, 1000] "
                                     "(the pseudo-gradient estimate it records has this length: at ")
    assert "per realization and step" in str(err.value)
    assert PartialFormLaw(L=1000).size == 1000  # the cap itself is allowed


def test_scalar_phi0_fills_the_key_component_and_scalar_rho_all():
    law = FullFormLaw(Ly=2, Lu=2, phi0=0.7, rho=0.4)
    np.testing.assert_array_equal(law.initial_estimate, [0.0, 0.0, 0.7, 0.0])
    np.testing.assert_array_equal(law.step_factors, [0.4] * 4)
    assert law.phi0 == 0.7 and isinstance(law.phi0, float)
    assert FullFormLaw(Ly=1, Lu=1, phi0=[1, 2]).phi0 == (1.0, 2.0)


# --------------------------------------------------------------------------- presets and files
def test_presets_are_data_and_round_trip_through_files():
    for preset in (PFDLMFAC, FFDLMFAC):
        for variant, params in preset.variants.items():
            ctl = preset.variant(variant)
            for key, value in params.items():
                got = getattr(ctl.law, key)
                assert got == (tuple(value) if isinstance(value, list) else value), (preset.name, variant, key)
            assert from_dict(to_dict(ctl)) == ctl
    ctl = controller_from_mapping({"kind": "FFDLMFAC", "preset": "hou_4_7", "lam": 5.0, "label": "F"})
    assert ctl.law.lam == 5.0 and ctl.law.phi0 == (-2.0, 0.5, 0.2) and ctl.label == "F"


def test_paper_variants_share_the_compact_forms_parameters():
    # paper_literal: all of MFAC.paper()'s; paper: the same but mu (tuned, comparisons/tuning/).
    cfdl = MFAC.paper().law
    for variant, mu in (("paper_literal", cfdl.mu), ("paper", 10.0)):
        pfdl, ffdl = PFDLMFAC.variant(variant).law, FFDLMFAC.variant(variant).law
        for law in (pfdl, ffdl):
            for key in ("eta", "lam", "eps"):
                assert getattr(law, key) == getattr(cfdl, key)
            assert law.mu == mu and law.initial_estimate[law.key] == cfdl.phi0
        assert (pfdl.L, ffdl.Ly, ffdl.Lu) == (3, 1, 2)
    assert isinstance(cfdl, MFACLaw)


def test_forms_on_the_paper_plant_behind_imfapcs_receiver(short_paper):
    # Closed loop on the paper's plant, ideal network (deterministic): both forms track the square wave.
    # Measured (300 steps): PFDL L = 3 MAE 0.33, FFDL (1, 2) 0.42 with mu = 1e-4; bound 0.6.
    scenario = ideal(short_paper)
    for ctl in (PFDLMFAC.paper_literal(receiver=Receiver()), FFDLMFAC.paper_literal(receiver=Receiver())):
        m = toolbox.simulate(scenario, ctl, seeds=[0]).metrics()
        assert not m.diverged[0] and m.mae[0] < 0.6, (ctl.law, m.mae[0])


def test_saturation_clips_the_output(short_paper):
    res = toolbox.simulate(short_paper, PFDLMFAC.paper(mu=1.0, u_min=-2.0, u_max=2.0, receiver=Receiver()), range(3))
    assert np.nanmax(res.u) <= 2.0 and np.nanmin(res.u) >= -2.0
    assert np.any(np.isclose(np.abs(res.u), 2.0))


# --------------------------------------------------------------------------- edges of the rules
def test_before_time_zero_the_histories_are_zero():
    """A step at t = Ly reads Δy(0) = 0 (before time 0 every history is 0), whatever y(1) is.

    The same law one step later on the histories with a zero step put in front has
    nothing before time 0 to read: both steps must give the same input and estimate.
    """
    law = FullFormLaw(Ly=2, Lu=1, eta=0.5, mu=1.0, lam=2.0, eps=1e-6, phi0=(0.4, 0.3, 1.0), rho=(0.5, 1.0, 0.25))
    y = [0.0, 0.5, 0.7]  # the plant has moved at t = 1
    u = [0.0, 1.0, 0.0]
    y_star = [0.0, 0.0, 0.0, 2.0]
    u2, phi2 = _step(law, 2, y, u, y_star)
    u3, phi3 = _step(law, 3, [0.0] + y, [0.0] + u, [0.0] + y_star)
    assert u2 == u3
    np.testing.assert_array_equal(phi2, phi3)
    # by hand: ΔH(1) = [Δy(1), Δy(0), Δu(1)] = [0.5, 0, 1], Phi·ΔH = 1.2, innovation Δy(2) - 1.2 = -1
    expected_phi = np.array([0.4, 0.3, 1.0]) + 0.5 * np.array([0.5, 0.0, 1.0]) * -1.0 / (1.0 + 1.25)
    np.testing.assert_allclose(phi2, expected_phi, rtol=0, atol=1e-15)


def _one_step_estimator(eps, phi, dh, dy, rule="vector", phi0=(0.2, 1.0)):
    est = PseudoGradientEstimator(1, eta=1.0, mu=1.0, eps=eps, phi0=phi0, key=1, reset=rule)
    est.phi = np.array([phi], dtype=float)
    est.update(np.array([dy]), np.array([dh], dtype=float))
    return est


def test_vector_reset_fires_at_an_estimate_norm_exactly_eps():
    """``||Phi|| <= eps`` resets, equality included (the compact form's rule (17))."""
    # innovation 0 (dy = Phi·ΔH): the estimate stays [0, 0.5], norm exactly 0.5
    assert _one_step_estimator(0.5, [0.0, 0.5], [0.0, 1.0], 0.5).reset[0]
    assert not _one_step_estimator(0.25, [0.0, 0.5], [0.0, 1.0], 0.5).reset[0]


def test_vector_reset_fires_at_a_regressor_norm_exactly_eps():
    """``||ΔH(t-1)|| <= eps`` resets, equality included."""
    est = _one_step_estimator(0.5, [0.0, 2.0], [0.0, 0.5], 1.0)  # ||ΔH|| = 0.5, innovation 0
    assert est.reset[0]
    np.testing.assert_array_equal(est.phi[0], [0.2, 1.0])
    assert not _one_step_estimator(0.25, [0.0, 2.0], [0.0, 0.5], 1.0).reset[0]


def test_component_reset_fires_below_eps_not_at_it():
    """``sign(phi0_k) phi_k < eps`` resets the key component: strictly below, of either sign."""
    below = _one_step_estimator(0.5, [0.0, 0.25], [0.0, 1.0], 0.25, rule="component")  # key stays 0.25
    assert below.reset[0] and below.phi[0, 1] == 1.0  # reset to phi0's key component (the default phi_reset)
    at = _one_step_estimator(0.5, [0.0, 0.5], [0.0, 1.0], 0.5, rule="component")
    assert not at.reset[0] and at.phi[0, 1] == 0.5
    negative = _one_step_estimator(0.5, [0.0, -0.25], [0.0, 1.0], -0.25, rule="component", phi0=(0.2, -1.0))
    assert negative.reset[0] and negative.phi[0, 1] == -1.0
    assert not _one_step_estimator(0.5, [0.0, -0.5], [0.0, 1.0], -0.5, rule="component", phi0=(0.2, -1.0)).reset[0]


def test_the_component_rule_resets_to_phi0_without_phi_reset():
    """Without ``phi_reset`` the key component returns to its initial value, in a closed loop too."""
    law = PartialFormLaw(L=2, phi0=(0.8, 0.1), reset="component", eps=0.5)
    run = law.start(1, 3)
    assert run.estimator.phi_reset == 0.8
    phi = run.estimator.update(np.array([-4.0]), np.array([[1.0, 0.0]]))  # key: 0.8 + (-4 - 0.8) / 2 < 0.5
    assert run.estimator.reset[0] and phi[0, 0] == 0.8 and phi[0, 1] == 0.1


def test_the_estimate_is_a_float_array_from_the_start():
    """An integer ``phi0`` gives a float estimate: the run's carried state (``estimator.phi``) is float."""
    est = PseudoGradientEstimator(2, eta=1.0, mu=1.0, eps=1e-3, phi0=(0, 1), key=1)
    assert est.phi.dtype == np.float64 and est.phi0.dtype == np.float64
    np.testing.assert_array_equal(est.phi, [[0.0, 1.0], [0.0, 1.0]])


@pytest.mark.parametrize("law, names", [
    (PartialFormLaw(L=1), {"phi"}),  # n = 1: the compact form's one record
    (PartialFormLaw(L=2), {"phi", "phi_1", "phi_2"}),
    (FullFormLaw(Ly=1, Lu=1), {"phi", "phi_1", "phi_2"}),
])
def test_a_run_records_the_components_only_when_there_are_several(law, names):
    assert set(law.start(2, 4).signals()) == names


FORM_MESSAGES = [  # (law, keywords, the whole message)
    (FullFormLaw, {"Ly": 1, "Lu": 1, "phi0": (1.0, 0.0)},
     "invalid phi0=(1.0, 0.0): expected a value whose component 2 (the Δu(t) coefficient) is nonzero"),
    (FullFormLaw, {"Ly": 2, "Lu": 1, "phi0": (1.0, 1.0, 0.0)},
     "invalid phi0=(1.0, 1.0, 0.0): expected a value whose component 3 (the Δu(t) coefficient) is nonzero"),
    (PartialFormLaw, {"phi0": float("nan")}, "invalid phi0=nan: expected a finite real number"),
    (PartialFormLaw, {"phi0": True}, "invalid phi0=True: expected a real number or a sequence of 3 real numbers"),
    (PartialFormLaw, {"phi_reset": 0.5}, "invalid phi_reset=0.5: expected None unless reset='component'"),
    (PartialFormLaw, {"reset": "component", "phi_reset": 0.0},
     "invalid phi_reset=0.0: expected a nonzero real number"),
    (PartialFormLaw, {"reset": "component", "phi_reset": "a"},
     "invalid phi_reset='a': expected a nonzero real number (or one per channel)"),
    (FullFormLaw, {"reset": "component", "phi_reset": -0.5},
     "invalid phi_reset=-0.5: expected a value of the sign of phi0's component 2"),
    (PartialFormLaw, {"u_min": float("nan")}, "invalid u_min=nan: expected a finite real number"),
    (PartialFormLaw, {"u_max": float("nan")}, "invalid u_max=nan: expected a finite real number"),
    (PartialFormLaw, {"u_min": 1.0, "u_max": 1.0}, "invalid u_min=1.0: expected < u_max = 1.0"),
    (PartialFormLaw, {"L": 0}, "invalid L=0: expected an integer >= 1"),
    (FullFormLaw, {"Lu": 0}, "invalid Lu=0: expected an integer >= 1"),
    (FullFormLaw, {"Ly": -1}, "invalid Ly=-1: expected an integer >= 0"),
]


@pytest.mark.parametrize("law, kw, message", FORM_MESSAGES)
def test_bad_parameters_get_their_whole_message(law, kw, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        law(**kw)


def test_parameters_are_stored_as_the_types_they_were_checked_as():
    """Ints as ``int``, numbers as ``float``, sequences as tuples of floats: equal laws compare,
    hash and round-trip through files alike whatever types the caller used."""
    full = FullFormLaw(Ly=np.int64(1), Lu=np.int64(2), rho=[0.5, 1, 1], u_min=-2, u_max=np.float32(2.0),
                       reset="component", phi_reset=1)
    assert (type(full.Ly), type(full.Lu)) == (int, int)
    assert full.rho == (0.5, 1.0, 1.0) and isinstance(full.rho, tuple)
    assert (type(full.u_min), type(full.u_max), type(full.phi_reset)) == (float, float, float)
    assert full == FullFormLaw(Ly=1, Lu=2, rho=(0.5, 1.0, 1.0), u_min=-2.0, u_max=2.0, reset="component",
                               phi_reset=1.0)
    partial = PartialFormLaw(L=np.int64(2), rho=1)
    assert type(partial.L) is int and type(partial.rho) is float
    assert hash(partial) == hash(PartialFormLaw(L=2, rho=1.0))
