"""PID and LQI through python-control: hand-worked steps, the tuning rule, the design, closed loops."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import toolbox
from toolbox.controllers import LQI, PID, Controller, LQILaw, PIDLaw
from toolbox.controllers.classic.lti import PAPER_LINEARIZATION, first_order_fit, state_space, step_response
from toolbox.controllers.classic.pid import amigo_gains
from toolbox.errors import ParameterError
from toolbox.network import Network, Receiver
from toolbox.plants import ControlSystemPlant, SquareWave, StateSpace, TransferFunction
from toolbox.scenarios import ideal
from toolbox.serialization import from_dict, to_dict

LTI = TransferFunction(num=(0.2, 0.1), den=(1.0, -1.1, 0.3), dt=1)  # poles 0.6, 0.5; DC gain 1.5


def lti_scenario(steps=400, **kw):
    return toolbox.Scenario(plant=ControlSystemPlant(LTI, **kw), reference=SquareWave(1.0, 100), network=Network(),
                            steps=steps)


def run_law(law, y, y_star, t_range):
    """Drive a law open loop on given received outputs; returns its inputs and the run."""
    T = len(y) - 1
    y_hat = np.asarray(y, float)[:, None]
    dy_hat = np.diff(y_hat, axis=0, prepend=0.0)
    u = np.zeros((T + 2, 1))
    run = law.start(1, T)
    for t in t_range:
        u[t] = run.step(t, y_hat, dy_hat, u, np.asarray(y_star, float))
    return u[:, 0], run


# --------------------------------------------------------------------------- PID
def test_pid_steps_by_hand():
    law = PIDLaw(kp=0.5, ki=0.2, kd=0.3, tf=1.0, b=0.8, kt=0.5, u_min=-1.0, u_max=1.0)
    y = [0.0, 0.0, 0.0, 0.5, 0.6, 0.6]
    y_star = [0.0, 0.0, 0.0, 1.0, 1.0, 4.0, 4.0]  # r(t) = y*(t + 1)
    u, run = run_law(law, y, y_star, range(2, 6))
    # t=2: P = 0.5 (0.8 - 0) = 0.4, D = 0, I = 0 -> u = 0.4; I <- 0 + 0.2 * 1 = 0.2
    # t=3: D = 0.5 * 0 - 0.15 * 0.5 = -0.075; P = 0.15 -> u = 0.275; I <- 0.3
    # t=4: D = -0.0375 - 0.015 = -0.0525; P = 0.5 (3.2 - 0.6) = 1.3 -> v = 1.5475, u = 1 (saturated);
    #      I <- 0.3 + 0.2 * 3.4 + 0.5 (1 - 1.5475) = 0.70625
    # t=5: D = -0.02625; v = 1.3 + 0.70625 - 0.02625 = 1.98 -> u = 1
    np.testing.assert_allclose(u[2:6], [0.4, 0.275, 1.0, 1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(run.integral_log[2:6, 0], [0.0, 0.2, 0.3, 0.70625], rtol=0, atol=1e-15)
    # without back-calculation the integrator winds up: I(5) = 0.3 + 0.68 = 0.98
    plain_law = PIDLaw(kp=0.5, ki=0.2, kd=0.3, tf=1.0, b=0.8, kt=0.0, u_min=-1.0, u_max=1.0)
    _, plain = run_law(plain_law, y, y_star, range(2, 6))
    assert plain.integral_log[5, 0] == pytest.approx(0.98, abs=1e-15)


def test_pid_defaults_follow_the_documented_rules():
    g = PIDLaw(kp=2.0, ki=0.5, kd=1.0).gains
    assert g["tf"] == pytest.approx(1.0 / (2.0 * 10))  # T_d / N, T_d = kd / kp
    assert g["kt"] == pytest.approx(1.0 / math.sqrt(4.0 * 0.5))  # 1 / sqrt(T_i T_d), T_i = kp / ki
    assert PIDLaw(kp=2.0, ki=0.5).gains["kt"] == pytest.approx(0.25)  # PI: 1 / T_i
    assert PIDLaw(kp=2.0).gains["kt"] == 0.0 and PIDLaw(kp=2.0).gains["ki"] == 0.0


def test_first_order_fit_by_hand():
    # y(k+1) = 0.5 y(k) + 0.5 K u(k): step response K (1 - 0.5^k); A0 = K (1 + 0.5 + ...) = 2K -> T_ar = 2;
    # A1 = y(0) + y(1) = K / 2 -> T = e / 2, L = 2 - e / 2.
    K = 3.0
    sys = StateSpace(A=[[0.5]], B=[[1.0]], C=[[0.5 * K]], D=[[0.0]])
    k, T, L = first_order_fit(*state_space(sys))
    assert k == pytest.approx(K, rel=1e-12)
    assert T == pytest.approx(math.e / 2, rel=1e-9)
    assert L == pytest.approx(2 - math.e / 2, rel=1e-9)


def test_dc_gain_includes_the_feedthrough_and_is_infinite_with_a_pole_at_one():
    from toolbox.controllers.classic.lti import dc_gain

    one = np.array([[1.0]])
    assert dc_gain(np.array([[0.5]]), one, one, np.array([[0.25]])) == 2.25  # 1 / (1 - 0.5) + D
    assert dc_gain(one, one, one, np.array([[0.0]])) == math.inf


@pytest.mark.parametrize("pole, message", [
    (1.0, "invalid model='poles on or outside the unit circle': expected a stable model (the step response rule "
          "needs a settled response)"),
    (-1.0, "invalid model='poles on or outside the unit circle': expected a stable model (the step response rule "
           "needs a settled response)"),
])
def test_the_fit_needs_every_pole_strictly_inside_the_unit_circle(pole, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        first_order_fit(np.array([[pole]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.0]]))


def test_the_fit_needs_a_nonzero_static_gain():
    with pytest.raises(ParameterError, match="^" + re.escape(
            "invalid model='static gain 0.0': expected a nonzero finite static gain") + "$"):
        first_order_fit(np.array([[0.5]]), np.array([[1.0]]), np.array([[0.0]]), np.array([[0.0]]))


@pytest.mark.parametrize("radius, steps", [(0.5, 50), (0.9, 263)])  # max(50, ceil(log 1e-12 / log r))
def test_the_fit_reads_the_response_until_it_has_settled_to_1e_12(radius, steps):
    """Default length: the pole radius r^k reaches 1e-12 (at least 50 samples); the fit is the one of
    that many samples, to the last bit."""
    A, B, C, D = np.array([[radius]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.0]])
    assert first_order_fit(A, B, C, D) == first_order_fit(A, B, C, D, steps=steps)
    assert first_order_fit(A, B, C, D) != first_order_fit(A, B, C, D, steps=steps + 1)


def test_an_inverse_response_longer_than_the_window_integrates_up_to_its_last_sample():
    """y(t+1) = -u(t) + 2 u(t-1): the response 0, -1, 1 (K = 1) starts the wrong way, so
    T + L = 1 + 2 = 3 exceeds a window of 2 samples; the second area stops at sample 1."""
    A, B, C, D = state_space(TransferFunction(num=(-1.0, 2.0), den=(1.0, 0.0, 0.0)))
    K, T, L = first_order_fit(A, B, C, D, steps=2)
    assert K == pytest.approx(1.0, rel=1e-15)
    # A0 = (1 - 0) + (1 + 1) = 3, A1 = y(0) + (3 - 1) y(1) = -2
    assert T == pytest.approx(-2.0 * math.e, rel=1e-14)
    assert L == pytest.approx(3.0 + 2.0 * math.e, rel=1e-14)


def test_a_slow_response_is_read_for_at_most_100000_samples():
    A, B, C, D = np.array([[0.9999]]), np.array([[1.0]]), np.array([[1e-4]]), np.array([[0.0]])  # 1e-12 after 276 300
    fit = first_order_fit(A, B, C, D)
    assert fit == first_order_fit(A, B, C, D, steps=100000)
    assert fit != first_order_fit(A, B, C, D, steps=100001)


def test_the_step_response_adds_the_feedthrough_after_time_zero():
    A, B, C, D = np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.25]])
    np.testing.assert_array_equal(step_response(A, B, C, D, 3), [0.0, 1.25, 1.75, 2.0])


def test_a_short_response_integrates_up_to_its_last_sample():
    """With fewer samples than T + L the second area stops at the last sample (no index past it)."""
    A, B, C, D = state_space(StateSpace(A=[[0.95]], B=[[1.0]], C=[[0.05]], D=[[0.0]]))  # K = 1, slow
    K, T, L = first_order_fit(A, B, C, D, steps=5)
    y = step_response(A, B, C, D, 5)
    t_ar = float(np.sum(K - y[:-1])) / K  # > 4: m = min(floor(t_ar), 4) = 4
    assert t_ar > 4
    assert T == pytest.approx(math.e * (np.sum(y[:4]) + (t_ar - 4) * y[4]) / K, rel=1e-14)
    assert L == pytest.approx(t_ar - T, rel=1e-14)


@pytest.mark.parametrize("model, message", [
    ("x", "invalid plant='str': expected a python-control LTI system (ss or tf) or its data form (StateSpace, "
          "TransferFunction)"),
    (TransferFunction(num=(1.0,), den=(1.0, 0.5), dt=0.5), None),
])
def test_state_space_names_the_parameter_it_checks(model, message):
    if message is None:
        A, B, C, D = state_space(model, name="plant")
        assert (A.shape, B.shape, C.shape, D.shape) == ((1, 1), (1, 1), (1, 1), (1, 1))
        assert A.dtype == B.dtype == C.dtype == D.dtype == np.float64
        return
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        state_space(model, name="plant")


def test_state_space_messages():
    import control

    cases = [
        (control.tf([1.0], [1.0, 1.0]), "invalid plant.dt=0: expected a discrete-time system (dt True or > 0)"),
        # an unspecified timebase is not a sample time
        (control.ss(0.5, 1.0, 1.0, 0.0, None),
         "invalid plant.dt=None: expected a discrete-time system (dt True or > 0)"),
        (control.ss(np.zeros((1, 1)), np.ones((1, 2)), np.ones((1, 1)), np.zeros((1, 2)), 1),
         "invalid plant='2 inputs, 1 outputs': expected a SISO system"),
        (control.ss([], [], [], [[2.0]], 1),
         "invalid plant='a static gain': expected a system with at least one state"),
    ]
    for model, message in cases:
        with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
            state_space(model, name="plant")


def test_a_pure_delay_adds_to_the_fitted_dead_time_only():
    base = first_order_fit(*state_space(LTI))
    delayed = first_order_fit(*state_space(TransferFunction(num=(0.2, 0.1), den=(1.0, -1.1, 0.3, 0.0, 0.0))))
    assert delayed[0] == pytest.approx(base[0], rel=1e-12)
    assert delayed[1] == pytest.approx(base[1], rel=1e-9)
    assert delayed[2] == pytest.approx(base[2] + 2.0, rel=1e-9)


def test_amigo_gains_are_the_published_formulas():
    K, T, L = first_order_fit(*state_space(PAPER_LINEARIZATION))
    g = amigo_gains(PAPER_LINEARIZATION)
    kc = (0.2 + 0.45 * T / L) / K
    ti = (0.4 * L + 0.8 * T) / (L + 0.1 * T) * L
    td = 0.5 * L * T / (0.3 * L + T)
    assert (g["kp"], g["ki"], g["kd"], g["tf"]) == pytest.approx((kc, kc / ti, kc * td, td / 10), rel=1e-12)
    pi = amigo_gains(LTI, "amigo_pi")
    K, T, L = first_order_fit(*state_space(LTI))
    kc = 0.15 / K + (0.35 - L * T / (L + T) ** 2) * T / (K * L)
    ti = 0.35 * L + 13 * L * T**2 / (T**2 + 12 * L * T + 7 * L**2)
    assert (pi["kp"], pi["ki"], pi["kd"]) == pytest.approx((kc, kc / ti, 0.0), rel=1e-12)
    assert PID.paper().law.gains["kp"] == pytest.approx(amigo_gains(PAPER_LINEARIZATION)["kp"])


def test_the_paper_linearization_is_the_first_regimes_gradient_at_the_origin():
    from toolbox.plants import PaperPlant

    h = 1e-6
    grads = [(PaperPlant.regime_one(*(h * np.eye(4)[i])) - PaperPlant.regime_one(*(-h * np.eye(4)[i]))) / (2 * h)
             for i in range(4)]  # d/dy(t), d/dy(t-1), d/du(t), d/du(t-1)
    np.testing.assert_allclose(grads, [0.35, 0.35, 1.2, 1.4], atol=1e-9)
    A, B, C, D = state_space(PAPER_LINEARIZATION)
    y = step_response(A, B, C, D, 3)
    # y(1) = 1.2, y(2) = 0.35 * 1.2 + 1.2 + 1.4, y(3) = 0.35 y(2) + 0.35 y(1) + 2.6
    np.testing.assert_allclose(y, [0.0, 1.2, 3.02, 0.35 * 3.02 + 0.35 * 1.2 + 2.6], atol=1e-12)


def test_anti_windup_helps_when_the_input_saturates():
    scenario = lti_scenario()
    gains = amigo_gains(LTI)
    common = dict(kp=gains["kp"], ki=gains["ki"], kd=gains["kd"], u_min=-0.8, u_max=0.8)
    with_aw = toolbox.simulate(scenario, Controller(law=PIDLaw(**common), receiver=Receiver()), [0])
    without = toolbox.simulate(scenario, Controller(law=PIDLaw(kt=0.0, **common), receiver=Receiver()), [0])
    assert np.all(np.abs(with_aw.u) <= 0.8 + 1e-12)
    overshoot = [np.max(r.y[0, 100:200]) - 1.0 for r in (with_aw, without)]  # the step from -1 to +1 at t = 100
    assert overshoot[0] < 0.7 * overshoot[1], overshoot  # measured 0.11 against 0.20
    assert with_aw.metrics().mae[0] < without.metrics().mae[0]


@pytest.mark.parametrize("kw, name", [
    ({}, "kp"),
    ({"kp": -1.0}, "kp"),
    ({"kp": 1.0, "ki": -0.1}, "ki"),
    ({"kp": 1.0, "kd": -0.1}, "kd"),
    ({"kp": 1.0, "tf": -1.0}, "tf"),
    ({"kp": 1.0, "b": 1.5}, "b"),
    ({"kp": 1.0, "kt": -1.0}, "kt"),
    ({"kp": 1.0, "u_min": 2.0, "u_max": 1.0}, "u_min"),
    ({"kp": 1.0, "model": LTI}, "kp"),
    ({"kp": math.nan}, "kp"),
    ({"model": LTI, "rule": "ziegler"}, "rule"),
    ({"model": TransferFunction(num=(1.0,), den=(1.0, -1.5))}, "model"),  # unstable: no step-response fit
    ({"model": "a string"}, "model"),
])
def test_pid_bad_parameters(kw, name):
    with pytest.raises(ParameterError) as err:
        PIDLaw(**kw)
    assert err.value.name == name


def test_pid_tracks_the_lti_plant_without_offset():
    res = toolbox.simulate(lti_scenario(), PID(model=LTI), seeds=[0])
    e = res.error[0]
    for end in (99, 199, 299, 399):  # the last step of each half period (measured |e| <= 3e-5)
        assert abs(e[end]) < 1e-3, (end, e[end])
    assert res.metrics().mae[0] < 0.1  # measured 0.081


PID_MESSAGES = [  # (keywords, the whole message)
    ({}, "invalid kp=None: expected a proportional gain (or a model to tune the gains from)"),
    ({"kp": 1.0, "model": LTI}, "invalid kp=1.0: expected None when model is given (the gains are tuned from it)"),
    ({"ki": 0.2, "model": LTI}, "invalid ki=0.2: expected None when model is given (the gains are tuned from it)"),
    ({"kp": 1.0, "tf": -0.5}, "invalid tf=-0.5: expected >= 0"),
    ({"kp": 1.0, "b": -0.5}, "invalid b=-0.5: expected in [0, 1]"),
    ({"kp": 1.0, "b": 1.5}, "invalid b=1.5: expected in [0, 1]"),
    ({"kp": 1.0, "kt": -1.0}, "invalid kt=-1.0: expected >= 0"),
    ({"kp": 1.0, "u_min": math.nan}, "invalid u_min=nan: expected a finite real number"),
    ({"kp": 1.0, "u_max": math.nan}, "invalid u_max=nan: expected a finite real number"),
    ({"kp": 1.0, "u_min": 1.0, "u_max": 1.0}, "invalid u_min=1.0: expected < u_max = 1.0"),
    ({"kp": 0.0, "ki": 0.5}, "invalid kt=None: expected a back-calculation gain >= 0 when kp = 0 and ki > 0 (the "
                             "default 1 / T_i is infinite there, T_i = kp / ki = 0)"),
]


@pytest.mark.parametrize("kw, message", PID_MESSAGES)
def test_pid_bad_parameters_get_their_whole_message(kw, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        PIDLaw(**kw)


#: y(t+1) = 2 u(t) - u(t-1): the step response 0, 2, 1, 1, ... (K = 1) has A0 = 1 - 1 = 0, so T + L = 0.
OVERSHOOT = TransferFunction(num=(2.0, -1.0), den=(1.0, 0.0, 0.0), dt=1)


def test_the_tuning_rule_refuses_a_fit_without_dead_time():
    """L = 0 exactly (and any L < 0) has no AMIGO gains (the formulas divide by L)."""
    with pytest.raises(ParameterError, match="^" + re.escape(
            "invalid model='fitted dead time L = 0': expected a response the rule can fit with L > 0") + "$"):
        amigo_gains(OVERSHOOT)
    with pytest.raises(ParameterError, match=re.escape("expected one of 'amigo_pid', 'amigo_pi'")) as err:
        amigo_gains(LTI, "ziegler")
    assert err.value.name == "rule"


@pytest.mark.parametrize("rule", ["amigo_pid", "amigo_pi"])
def test_amigo_gains_report_the_fit_they_come_from(rule):
    K, T, L = first_order_fit(*state_space(LTI))
    g = amigo_gains(LTI, rule)
    assert (g["K"], g["T"], g["L"]) == (K, T, L)
    law = PIDLaw(model=LTI, rule=rule)  # the law tunes with its own rule
    assert {k: law.gains[k] for k in ("kp", "ki", "kd", "tf")} == {k: g[k] for k in ("kp", "ki", "kd", "tf")}


def test_pid_defaults_without_proportional_gain_or_with_a_small_one():
    """``tf = T_d / 10 = kd / (10 kp)`` for any kp > 0 (also below 1), and 0 without a kp to divide by."""
    assert PIDLaw(kp=0.5, kd=0.2).gains["tf"] == pytest.approx(0.04, rel=1e-15)
    assert PIDLaw(kp=0.5, kd=0.2).gains["kt"] == 0.0  # no integral action, nothing to unwind
    g = PIDLaw(kp=0.0, kd=0.5).gains  # pure derivative action: no T_d = kd / kp, no filter, no integrator
    assert (g["tf"], g["kt"]) == (0.0, 0.0)
    pure_i = PIDLaw(kp=0.0, ki=0.5, kt=1.0).gains  # pure integral action with its back-calculation gain
    assert (pure_i["tf"], pure_i["kt"]) == (0.0, 1.0)
    assert PIDLaw(kp=0.5, ki=0.5).gains["kt"] == 1.0  # T_i = 1 sample: 1 / T_i
    assert PIDLaw(kp=1.0, tf=0.5).gains["tf"] == 0.5  # a filter shorter than one sample is allowed
    assert PIDLaw(kp=1.0, b=0.0).b == 0.0  # no set-point weight at all


def test_pid_parameters_are_stored_as_the_floats_they_were_checked_as():
    """Every number as a float (so equal laws compare, hash and round-trip alike); a given ``tf`` or
    ``kt`` is kept (a file written from the law must give the same law back)."""
    law = PIDLaw(kp=1, ki=np.float32(0.5), kd=0, tf=1, b=1, kt=2, u_min=-3, u_max=np.int64(3))
    for name in ("kp", "ki", "kd", "tf", "b", "kt", "u_min", "u_max"):
        assert type(getattr(law, name)) is float, name
    assert (law.tf, law.kt, law.b, law.u_min, law.u_max) == (1.0, 2.0, 1.0, -3.0, 3.0)
    assert from_dict(to_dict(law)).gains == law.gains
    assert PIDLaw(model=LTI, rule="amigo_pi").rule == "amigo_pi"


def test_pid_records_its_integral_state_per_step():
    """``pid_integral`` is ``(steps + 1, B)`` like every signal, and reaches the results by that name."""
    run = PIDLaw(kp=0.5, ki=0.2).start(3, 10)
    assert set(run.signals()) == {"pid_integral"} and run.signals()["pid_integral"].shape == (11, 3)
    res = toolbox.simulate(lti_scenario(steps=30), PID(kp=0.5, ki=0.2), seeds=[0, 1])
    z = res.signals["pid_integral"]
    assert z.shape == res.u.shape
    assert np.all(np.isnan(z[:, :5])) and np.all(np.isfinite(z[:, 5:30]))


# --------------------------------------------------------------------------- LQI
def test_lqi_gains_solve_the_riccati_equations():
    from scipy.linalg import solve_discrete_are

    law = LQI.paper()
    d = law.design
    A, B, C = d["A"], d["B"][:, None], d["C"][None, :]
    n = A.shape[0]
    A_a = np.block([[A, np.zeros((n, 1))], [-C, np.ones((1, 1))]])
    B_a = np.vstack([B, [[0.0]]])
    Q_a = np.diag(np.r_[np.zeros(n), law.q_i]) + np.pad(law.q_y * C.T @ C, ((0, 1), (0, 1)))
    R = np.array([[law.r]])
    P = solve_discrete_are(A_a, B_a, Q_a, R)
    K = np.linalg.solve(R + B_a.T @ P @ B_a, B_a.T @ P @ A_a).reshape(-1)
    np.testing.assert_allclose(np.r_[d["K_x"], d["K_z"]], K, rtol=1e-9)
    assert np.max(np.abs(np.linalg.eigvals(A_a - B_a @ K[None, :]))) < 1.0
    # observer: the current-estimate gain M and dlqe's predictor gain L = A M
    Pe = solve_discrete_are(A.T, C.T, law.process_noise * B @ B.T, np.array([[law.measurement_noise]]))
    M = (Pe @ C.T / (C @ Pe @ C.T + law.measurement_noise)).reshape(-1)
    np.testing.assert_allclose(d["M"], M, rtol=1e-9)
    np.testing.assert_allclose(d["L"], A @ M, rtol=1e-9)


def test_lqi_observer_recovers_an_unknown_initial_state():
    # The plant starts away from rest (x0), the observer at 0: the innovation must die out.
    system = StateSpace(A=[[1.1, -0.3], [1.0, 0.0]], B=[[1.0], [0.0]], C=[[0.2, 0.1]], D=[[0.0]])
    scenario = toolbox.Scenario(plant=ControlSystemPlant(system, x0=[2.0, -1.0]), reference=SquareWave(1.0, 100),
                                network=Network(), steps=300)
    law = LQILaw(model=system, q_i=0.5)
    res = toolbox.simulate(scenario, Controller(law=law, receiver=Receiver()), seeds=[0])
    e = res.error[0]
    assert abs(e[5]) > 0.1  # the start is off ...
    for end in (99, 199, 299):
        assert abs(e[end]) < 1e-6  # ... and the integral action and the observer remove it


def test_lqi_tracks_the_lti_plant_without_offset():
    res = toolbox.simulate(lti_scenario(), LQI(model=LTI, q_i=1.0), seeds=[0])
    e = res.error[0]
    for end in (99, 199, 299, 399):
        assert abs(e[end]) < 1e-6, (end, e[end])
    assert res.metrics().mae[0] < 0.11  # measured 0.0815


def test_lqi_saturation_holds_the_integrator():
    scenario = lti_scenario()
    bounded = toolbox.simulate(scenario, LQI(model=LTI, q_i=1.0, u_min=-0.75, u_max=0.75), seeds=[0])
    assert np.all(np.abs(bounded.u) <= 0.75 + 1e-12)
    z = bounded.signals["lqi_integral"][0]
    free = toolbox.simulate(scenario, LQI(model=LTI, q_i=1.0), seeds=[0]).signals["lqi_integral"][0]
    assert np.nanmax(np.abs(z)) < 2.0 * np.nanmax(np.abs(free))  # no wind-up beyond what the free loop needs
    assert abs(bounded.error[0][199]) < 1e-4  # and it still settles (u = 0.667 is inside the bounds)


@pytest.mark.parametrize("kw, name", [
    ({"q_y": -1.0}, "q_y"),
    ({"q_i": 0.0}, "q_i"),
    ({"r": 0.0}, "r"),
    ({"process_noise": 0.0}, "process_noise"),
    ({"measurement_noise": -1.0}, "measurement_noise"),
    ({"u_min": 1.0, "u_max": 0.0}, "u_min"),
    ({"model": StateSpace(A=[[0.5]], B=[[1.0]], C=[[1.0]], D=[[0.3]])}, "model.D"),
    ({"model": StateSpace(A=[[0.5]], B=[[1.0]], C=[[1.0], [2.0]], D=[[0.0], [0.0]])}, "model"),  # ny > nu
    ({"model": 3.0}, "model"),
])
def test_lqi_bad_parameters(kw, name):
    with pytest.raises(ParameterError) as err:
        LQILaw(**kw)
    assert err.value.name == name


def test_lqi_rejects_a_continuous_model():
    import control

    with pytest.raises(ParameterError) as err:
        LQILaw(model=control.tf([1.0], [1.0, 1.0]))
    assert err.value.name == "model.dt"


FIRST_ORDER = StateSpace(A=[[0.5]], B=[[1.0]], C=[[1.0]], D=[[0.0]])


def test_lqi_holds_the_integral_only_at_a_bound_it_would_push_further():
    """Conditional integration: z(t+1) = z(t) where u(t) is at a bound and the error would move
    u further past it (u = -K_z z moves by -K_z e); everywhere else z(t+1) = z(t) + e(t),
    also at a bound where the error leads back inside, and for a push below 1 in size."""
    law = LQILaw(model=FIRST_ORDER, u_min=-1.0, u_max=1.0)
    K_z = law.design["K_z"]
    assert K_z < 0 and abs(0.1 * K_z) < 1.0  # u rises with z; a small push
    run = law.start(batch=5, steps=3)
    # columns: high & pushing up, high & pushing down, low & pushing down, low & pushing up, inside the bounds
    z0 = np.array([100.0, 100.0, -100.0, -100.0, 0.0])
    y = np.array([-0.1, 0.1, 0.1, -0.1, -0.1])  # e = y*(t+1) - y(t) with y* = 0: +0.1, -0.1, -0.1, +0.1, +0.1
    run.z = z0.reshape(run.z.shape).copy()  # the run keeps one integrator per output: (B, 1) here
    y_hat = np.zeros((4, 5))
    y_hat[1] = y
    u = run.step(1, y_hat, np.diff(y_hat, axis=0, prepend=0.0), np.zeros((5, 5)), np.zeros(6))
    np.testing.assert_array_equal(u[:4], [1.0, 1.0, -1.0, -1.0])
    assert -1.0 < u[4] < 1.0
    error = -y
    np.testing.assert_array_equal(run.z.reshape(-1),
                                  [z0[0], z0[1] + error[1], z0[2], z0[3] + error[3], z0[4] + error[4]])
    np.testing.assert_array_equal(run.z_log[1], z0)


LQI_MESSAGES = [
    ({"q_y": -1.0}, "invalid q_y=-1.0: expected >= 0"),
    ({"q_i": 0.0}, "invalid q_i=0.0: expected > 0"),
    ({"u_min": math.nan}, "invalid u_min=nan: expected a finite real number"),
    ({"u_max": math.nan}, "invalid u_max=nan: expected a finite real number"),
    ({"u_min": 1.0, "u_max": 1.0}, "invalid u_min=1.0: expected < u_max = 1.0"),
    ({"model": StateSpace(A=[[0.5]], B=[[1.0]], C=[[1.0]], D=[[0.3]])},
     "invalid model.D=0.3: expected 0 (a strictly proper model)"),
]


@pytest.mark.parametrize("kw, message", LQI_MESSAGES)
def test_lqi_bad_parameters_get_their_whole_message(kw, message):
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        LQILaw(**kw)


def test_lqi_refuses_a_model_it_cannot_design_for():
    """An unstabilizable model (an unstable mode the input cannot reach): dlqr fails, the error names the model."""
    unreachable = StateSpace(A=[[2.0]], B=[[0.0]], C=[[1.0]], D=[[0.0]])
    with pytest.raises(ParameterError, match=r"^invalid model='\(A, B, C\)': expected a stabilizable, detectable "
                                             r"model \(.+\)$") as err:
        LQILaw(model=unreachable)
    assert err.value.name == "model"


def test_lqi_parameters_are_stored_as_floats_and_any_weight_on_y_is_allowed():
    law = LQILaw(q_y=0, q_i=1, r=2, process_noise=1, measurement_noise=np.float32(0.5), u_min=-2, u_max=np.int64(2))
    for name in ("q_y", "q_i", "r", "process_noise", "measurement_noise", "u_min", "u_max"):
        assert type(getattr(law, name)) is float, name
    assert LQILaw(q_y=0.5).q_y == 0.5  # q_y in [0, 1) is a weight like any other
    d = law.design
    assert d["K_x"].dtype == d["M"].dtype == d["L"].dtype == np.float64 and type(d["K_z"]) is float


def test_lqi_records_its_integral_state_per_step():
    run = LQILaw(model=FIRST_ORDER).start(3, 10)
    assert set(run.signals()) == {"lqi_integral"} and run.signals()["lqi_integral"].shape == (11, 3)


# --------------------------------------------------------------------------- both
@pytest.mark.parametrize("controller", [PID.paper(), LQI.paper()], ids=["PID", "LQI"])
def test_batch_equals_single_runs(short_paper, controller):
    batch = toolbox.simulate(short_paper, controller, seeds=[1, 4, 9])
    for i, s in enumerate([1, 4, 9]):
        one = toolbox.simulate(short_paper, controller, seeds=[s])
        assert np.array_equal(batch.u[i], one.u[0], equal_nan=True)
    assert np.ptp(batch.u[:, 100]) > 0  # the realizations differ (the attack), so the check is not trivial


@pytest.mark.parametrize("controller, bound", [(PID.paper(), 0.25), (LQI.paper(), 0.6)], ids=["PID", "LQI"])
def test_paper_plant_ideal_network(controller, bound):
    # Measured over T = 1000 (deterministic): PID 0.19, LQI 0.52 (the linear model misses the plant's
    # 2.5 y y1 / (1 + y^2 + y1^2) gain at +-5 and the switch at t = 500).
    m = toolbox.simulate(ideal(toolbox.scenarios.paper()), controller, seeds=[0]).metrics()
    assert not m.diverged[0] and m.mae[0] < bound, m.mae[0]


@pytest.mark.parametrize("controller", [PID.paper(), LQI.paper(), PID(kp=0.3, ki=0.1), LQI(model=LTI, r=2.0)])
def test_round_trip_through_files(controller):
    back = from_dict(to_dict(controller))
    assert back == controller
    if isinstance(controller.law, PIDLaw):
        assert back.law.gains == controller.law.gains
    else:
        np.testing.assert_array_equal(back.law.design["K_x"], controller.law.design["K_x"])
