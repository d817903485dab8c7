"""Direct unit tests of the classic laws' pieces: the linear models, LQI's design, PID's step."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from toolbox.controllers.classic.lti import state_space
from toolbox.errors import ParameterError
from toolbox.plants.control_system import state_space_form


def _tf_matrix():
    """A 2 × 2 transfer-function matrix: python-control realizes it only with Slycot."""
    import control

    return control.tf([[[0.5], [0.2]], [[0.1], [1.0]]], [[[1.0, -0.5], [1.0, -0.2]], [[1.0, -0.3], [1.0, -0.6]]], 1)


def test_a_transfer_function_matrix_is_realized_by_the_toolbox_and_kept_when_asked():
    """``siso=False`` takes a 2 × 2 transfer-function matrix: its matrices are those of
    ``state_space_form`` (one state per first-order element, so A is 4 × 4), float arrays."""
    G = _tf_matrix()
    A, B, C, D = state_space(G, siso=False)
    ref = state_space_form(G)
    assert (A.shape, B.shape, C.shape, D.shape) == ((4, 4), (4, 2), (2, 4), (2, 2))
    for got, want in zip((A, B, C, D), (ref.A, ref.B, ref.C, ref.D)):
        np.testing.assert_array_equal(got, np.asarray(want, dtype=float))
        assert got.dtype == np.float64
    # the poles are the elements' own
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A).real), [0.2, 0.3, 0.5, 0.6], atol=1e-12)


@pytest.mark.parametrize("shape, text", [((2, 2), "2 inputs, 2 outputs"), ((1, 2), "2 inputs, 1 outputs"),
                                         ((2, 1), "1 inputs, 2 outputs")])
def test_a_model_of_several_channels_is_refused_by_default(shape, text):
    """By default (``siso=True``) a model with more than one input or more than one output
    (either alone) is refused with the whole message; ``siso=False`` takes the same model."""
    import control

    ny, nu = shape
    sys = control.ss(0.5 * np.eye(2), np.ones((2, nu)), np.ones((ny, 2)), np.zeros((ny, nu)), 1)
    message = f"invalid model='{text}': expected a SISO system"
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        state_space(sys)
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        state_space(sys, siso=True)
    A, B, C, D = state_space(sys, siso=False)
    assert (B.shape, C.shape, D.shape) == ((2, nu), (ny, 2), (ny, nu))


def test_a_static_gain_of_several_channels_is_still_refused_without_the_siso_check():
    """``siso=False`` drops only the SISO check: a model without states is still refused."""
    import control

    with pytest.raises(ParameterError, match="^" + re.escape(
            "invalid plant='a static gain': expected a system with at least one state") + "$"):
        state_space(control.ss([], [], [], np.eye(2), 1), name="plant", siso=False)


# --------------------------------------------------------------------------- LQI's checks and design
def _tank():
    from toolbox.plants import QuadrupleTank

    return QuadrupleTank().linearized(5.0)  # 2 outputs, 2 inputs, 4 states


def _one():
    import control

    return control.ss([[0.5]], [[1.0]], [[1.0]], 0, 1)


@pytest.mark.parametrize("kw, message", [
    (dict(u_min=(0.0, 1.0), u_max=0.5), "invalid u_min=(0.0, 1.0): expected < u_max = 0.5 (on every input)"),
    (dict(model="one", u_min=1.0, u_max=0.5), "invalid u_min=1.0: expected < u_max = 0.5"),
    (dict(model="one", u_min=1.0, u_max=1.0), "invalid u_min=1.0: expected < u_max = 1.0"),
    (dict(model="one-D"), "invalid model.D=0.5: expected 0 (a strictly proper model)"),
    (dict(model="tank-D"), "invalid model.D=[[0.0, 0.1], [0.0, 0.0]]: expected 0 (a strictly proper model)"),
    (dict(model="tank-one-input"), "invalid model='2 outputs, 1 inputs': expected at least as many inputs as "
                                   "outputs (an integrator per output, each driven to 0)"),
], ids=["bounds-mimo", "bounds-siso", "bounds-equal", "D-siso", "D-mimo", "more-outputs"])
def test_lqi_refuses_a_model_or_bounds_with_the_whole_message(kw, message):
    """Each refusal of LQILaw's construction, whole: the bounds (``(on every input)`` only
    with several inputs; equal bounds refused too), a feedthrough (the number for a SISO
    model, the matrix otherwise), more outputs than inputs."""
    import control

    tank = _tank()
    models = {"one": _one(), "one-D": control.ss([[0.5]], [[1.0]], [[1.0]], 0.5, 1),
              "tank-D": control.ss(tank.A, tank.B, tank.C, [[0.0, 0.1], [0.0, 0.0]], dt=tank.dt),
              "tank-one-input": control.ss(tank.A, tank.B[:, :1], tank.C, 0, dt=tank.dt)}
    kw = dict(kw, model=models.get(kw.get("model"), tank))
    from toolbox.controllers import LQILaw

    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        LQILaw(**kw)


def test_lqi_of_several_channels_names_them_where_it_refuses():
    """A 2 × 2 model: its channels, no lookback, the reason it is no I/O system and the
    refusal of a plant of other channels, each in full; a SISO model's lookback is 0."""
    from toolbox.controllers import LQILaw

    law = LQILaw(model=_tank())
    assert law.channels == (2, 2) and law.lookback is None
    assert law.iosys_missing == ("LQILaw on a model of 2 outputs and 2 inputs: Controller.to_iosys builds a system "
                                 "of one measurement and one input (the law of a SISO model); simulate runs this one")
    law.check_channels(2, 2)
    for ny, nu in ((1, 2), (2, 1)):
        with pytest.raises(ParameterError, match="^" + re.escape(
                f"invalid plant channels='{ny} output(s), {nu} input(s)': expected the model's 2 output(s) and 2 "
                "input(s): LQI is designed on it") + "$"):
            law.start(3, 10, ny=ny, nu=nu)
    siso = LQILaw(model=_one())
    assert siso.channels == (1, 1) and siso.lookback == 0
    with pytest.raises(ParameterError, match=re.escape("the model's 1 output(s) and 1 input(s)")):
        siso.start(3, 10, ny=2, nu=2)


def test_lqi_design_of_a_siso_model_is_in_single_channel_form_and_a_copy():
    """For a SISO model ``design`` gives ``B``, ``C``, ``K_x``, ``M``, ``L`` as vectors and
    ``K_z`` as a float (the matrices' entries); for a 2 × 2 model the matrices; editing
    the returned arrays leaves the law's own untouched."""
    from toolbox.controllers import LQILaw
    from toolbox.controllers.classic.lqi import lqi_design

    law = LQILaw(model=_one(), q_i=0.5)
    d = law.design
    K_x, K_z, M, L = lqi_design(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]]), q_y=1.0, q_i=0.5, r=1.0,
                                process_noise=1.0, measurement_noise=1.0)
    assert d["A"].shape == (1, 1) and all(d[k].shape == (1,) for k in ("B", "C", "K_x", "M", "L"))
    assert type(d["K_z"]) is float and d["K_z"] == K_z[0, 0]
    np.testing.assert_array_equal(d["K_x"], K_x[0])
    np.testing.assert_array_equal(d["M"], M[:, 0])
    np.testing.assert_array_equal(d["L"], L[:, 0])
    d["K_x"][0] = 99.0
    assert law.design["K_x"][0] == K_x[0, 0]
    big = LQILaw(model=_tank()).design
    assert (big["B"].shape, big["C"].shape, big["K_x"].shape, big["K_z"].shape, big["M"].shape, big["L"].shape) == (
        (4, 2), (2, 4), (2, 4), (2, 2), (4, 2), (4, 2))
    assert set(big) == {"A", "B", "C", "K_x", "K_z", "M", "L"}


# --------------------------------------------------------------------------- PID's checks, defaults and loops
def _siso_model():
    import control

    return control.tf([0.2, 0.1], [1.0, -1.1, 0.3], 1)  # poles 0.6, 0.5; DC gain 1.5


@pytest.mark.parametrize("kw, message", [
    (dict(model="one", kp=1.0), "invalid kp=1.0: expected None when model is given (the gains are tuned from it)"),
    (dict(model="one", ki=1.0), "invalid ki=1.0: expected None when model is given (the gains are tuned from it)"),
    (dict(model="one", kd=1.0), "invalid kd=1.0: expected None when model is given (the gains are tuned from it)"),
    (dict(), "invalid kp=None: expected a proportional gain (or a model to tune the gains from)"),
    (dict(model="one", b=(0.5, 1.0)),
     "invalid b=(0.5, 1.0): expected a number or one value: the model has one output and one input"),
    (dict(kp=(1.0, 2.0), ki=(0.1, 0.2, 0.3)), "invalid ki=(0.1, 0.2, 0.3): expected a number or 2 values, one per "
                                              "loop (as the pairing, the model or the other per-loop values have)"),
    (dict(kp=(1.0, 2.0, 3.0), pairing=(1, 0)), "invalid kp=(1.0, 2.0, 3.0): expected a number or 2 values, one per "
                                               "loop (as the pairing, the model or the other per-loop values have)"),
    (dict(kp=1.0, u_min=(0.0, 1.0), u_max=(1.0, 0.5)),
     "invalid u_min=(0.0, 1.0): expected < u_max = (1.0, 0.5) (in every loop; not in loop 1)"),
    (dict(kp=1.0, u_min=1.0, u_max=0.5), "invalid u_min=1.0: expected < u_max = 0.5"),
    (dict(kp=1.0, u_min=0.5, u_max=0.5), "invalid u_min=0.5: expected < u_max = 0.5"),
    (dict(kp=0.0, ki=0.5), "invalid kt=None: expected a back-calculation gain >= 0 when kp = 0 and ki > 0 (the "
                           "default 1 / T_i is infinite there, T_i = kp / ki = 0)"),
    (dict(model="tank-one-input"), "invalid pairing=None: expected the loops of the model's 2 outputs and 1 inputs "
                                   "(one input per output, or (output, input) pairs): without one it must be square"),
    (dict(model="tank", pairing=((0, 0), (1, 3))), "invalid pairing=[(0, 0), (1, 3)]: expected outputs in 0 ... 1 "
                                                   "and inputs in 0 ... 1 (the model's); (1, 3) is not"),
    (dict(model="tank", pairing=((2, 0),)), "invalid pairing=[(2, 0)]: expected outputs in 0 ... 1 and inputs in 0 "
                                            "... 1 (the model's); (2, 0) is not"),
    (dict(model="tank-one-output"), "invalid pairing=None: expected the loops of the model's 1 outputs and 2 "
                                    "inputs (one input per output, or (output, input) pairs): without one it must be "
                                    "square"),
    (dict(model="tank", pairing=((0, 0), (1, 2))), "invalid pairing=[(0, 0), (1, 2)]: expected outputs in 0 ... 1 "
                                                   "and inputs in 0 ... 1 (the model's); (1, 2) is not"),
    (dict(model="unstable-one"), "invalid model='poles on or outside the unit circle': expected a stable model (the "
                                 "step response rule needs a settled response)"),
    (dict(model="unstable"), "invalid model='the element output 0 / input 0: poles on or outside the unit circle': "
                             "expected a stable model (the step response rule needs a settled response)"),
], ids=["model-kp", "model-ki", "model-kd", "no-kp", "siso-model-two-values", "lengths", "pairing-length",
        "bounds-loops", "bounds-one", "bounds-equal", "pure-integral", "model-not-square", "model-pairing-input",
        "model-pairing-output", "model-not-square-wide", "model-pairing-input-edge", "unstable-siso",
        "unstable-element"])
def test_pid_refuses_with_the_whole_message(kw, message):
    """Each refusal of PIDLaw's construction, whole: gains beside a model, no gain, per-loop
    values against a SISO model, the pairing or each other, bounds (the loop named only
    with several loops), pure integral action without ``kt``, a model's pairing, and an
    element that cannot be tuned (named by its output and input)."""
    import control

    from toolbox.controllers import PIDLaw

    tank = _tank()
    models = {"one": _siso_model(), "tank": tank,
              "tank-one-input": control.ss(tank.A, tank.B[:, :1], tank.C, 0, dt=tank.dt),
              "tank-one-output": control.ss(tank.A, tank.B, tank.C[:1], 0, dt=tank.dt),
              "unstable-one": control.tf([1.0], [1.0, -1.2], 1),
              "unstable": control.ss(np.diag([0.5, 1.2]), np.eye(2), np.eye(2), 0, dt=1)}
    if "model" in kw:
        kw = dict(kw, model=models[kw["model"]])
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        PIDLaw(**kw)


@pytest.mark.parametrize("law, ny, nu, message", [
    (dict(kp=1.0), 2, 3, "invalid pairing=None: expected the loops of this plant of 2 outputs and 3 inputs: one input "
                         "per output, or (output, input) pairs, e.g. pairing = [[0, 0], [1, 1]] (without one, output "
                         "k goes with input k, which needs a square plant)"),
    (dict(kp=1.0, pairing=(0, 2)), 2, 2, "invalid pairing=(0, 2): expected outputs in 0 ... 1 and inputs in 0 ... 1 "
                                         "(the plant's); (1, 2) is not"),
    (dict(kp=1.0, pairing=((2, 0),)), 2, 2, "invalid pairing=((2, 0),): expected outputs in 0 ... 1 and inputs in 0 "
                                            "... 1 (the plant's); (2, 0) is not"),
    (dict(model="tank"), 1, 1, "invalid plant channels='1 output(s), 1 input(s)': expected the model's 2 output(s) "
                               "and 2 input(s): the gains were tuned on it"),
    (dict(model="tank"), 2, 3, "invalid plant channels='2 output(s), 3 input(s)': expected the model's 2 output(s) "
                               "and 2 input(s): the gains were tuned on it"),
    (dict(kp=(1.0, 2.0)), 3, 3, "invalid kp=(1.0, 2.0): expected a real number or a sequence of 3 (one per loop: "
                                "output k with input k), shape (3,); got shape (2,)"),
    (dict(kp=1.0, b=(0.5, 1.0)), 3, 3, "invalid b=(0.5, 1.0): expected a real number or a sequence of 3 (one per "
                                       "loop: output k with input k), shape (3,); got shape (2,)"),
    (dict(kp=1.0, u_min=(-1.0, -2.0)), 3, 3, "invalid u_min=(-1.0, -2.0): expected a real number or a sequence of 3 "
                                             "(one per loop: output k with input k), shape (3,); got shape (2,)"),
    (dict(kp=1.0, u_max=(1.0, 2.0)), 3, 3, "invalid u_max=(1.0, 2.0): expected a real number or a sequence of 3 (one "
                                           "per loop: output k with input k), shape (3,); got shape (2,)"),
    (dict(model="wide", pairing=((0, 0),)), 2, 2, "invalid plant channels='2 output(s), 2 input(s)': expected the "
                                                  "model's 1 output(s) and 2 input(s): the gains were tuned on it"),
], ids=["not-square", "pairing-input", "pairing-output", "model-siso-plant", "model-wide-plant", "loops-kp",
        "loops-b", "loops-u_min", "loops-u_max", "model-one-output"])
def test_pid_refuses_a_plant_it_does_not_fit_with_the_whole_message(law, ny, nu, message):
    """The checks at the start of a run (``check_channels`` and ``start`` alike), whole: a
    non-square plant without a pairing, a pair outside the plant (input or output), a plant
    of other channels than the model's, per-loop values of another length than the plant's
    loops (the first such parameter named)."""
    from toolbox.controllers import PIDLaw

    if law.get("model") == "tank":
        law = dict(law, model=_tank())
    elif law.get("model") == "wide":
        import control

        tank = _tank()
        law = dict(law, model=control.ss(tank.A, tank.B, tank.C[:1], 0, dt=tank.dt))
    pid = PIDLaw(**law)
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        pid.check_channels(ny, nu)
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        pid.start(2, 5, ny=ny, nu=nu)


@pytest.mark.parametrize("kw, expected", [
    # T_i = 5, T_d = 0.5: kt = 1 / sqrt(2.5), tf = T_d / 10
    (dict(kp=1.0, ki=0.2, kd=0.5), dict(kd=0.5, tf=0.05, kt=1.0 / math.sqrt(2.5))),
    # the mirror: every gain negative, T_i and T_d positive, kt and tf the same
    (dict(kp=-1.0, ki=-0.2, kd=-0.5), dict(kd=-0.5, tf=0.05, kt=1.0 / math.sqrt(2.5))),
    (dict(kp=1.0, ki=0.2), dict(kd=0.0, tf=0.0, kt=0.2)),  # no derivative: kt = 1 / T_i
    (dict(kp=1.0), dict(ki=0.0, kd=0.0, tf=0.0, kt=0.0)),  # no integral: no anti-windup
    (dict(kp=1.0, kd=0.5), dict(ki=0.0, kd=0.5, tf=0.05, kt=0.0)),
    (dict(kp=0.0, ki=0.5, kt=0.3), dict(kd=0.0, tf=0.0, kt=0.3)),  # pure integral with its kt
    (dict(kp=1.0, ki=-0.2), dict(kt=0.0)),  # T_i < 0 (mixed signs): no back-calculation
    (dict(kp=2.0, ki=0.5, kd=1.0, tf=0.3, kt=0.7, b=0.4), dict(tf=0.3, kt=0.7, b=0.4)),  # given, kept
], ids=["pid", "reverse", "pi", "p", "pd", "i", "mixed", "given"])
def test_pid_default_filter_and_back_calculation_gains(kw, expected):
    """The defaults of one loop: ``tf = kd / (kp N)`` with ``N = 10`` where ``kp kd > 0``,
    else 0; ``kt = 1 / sqrt(T_i T_d)``, or ``1 / T_i`` without derivative, 0 without
    integral action or for ``T_i < 0``; ``b`` 1; given values kept. Negative gains come
    only from tuning on a reverse-acting model, so the loop's rule is called directly; a law
    of non-negative gains lists the same floats."""
    from toolbox.controllers import PIDLaw
    from toolbox.controllers.classic.pid import _loop_gains

    gains = _loop_gains(0, kw, None)
    full = {"kp": kw["kp"], "ki": kw.get("ki", 0.0), "b": 1.0, "u_min": -math.inf, "u_max": math.inf} | expected
    assert set(gains) == {"kp", "ki", "kd", "tf", "b", "kt", "u_min", "u_max"}
    for name, value in full.items():
        assert gains[name] == pytest.approx(value, rel=1e-15, abs=0.0), name
    if min(kw.values()) >= 0:
        law = PIDLaw(**kw)
        assert law.gains == {k: gains[k] for k in ("kp", "ki", "kd", "tf", "b", "kt")}
        assert all(type(v) is float for v in law.gains.values()) and law.lookback == 1


def test_pid_per_loop_values_fill_each_loop_with_its_defaults():
    """Two loops from per-loop values: each loop gets its own defaults (the second has no
    derivative, so ``kt = 1 / T_i`` and ``tf = 0``), ``gains`` lists tuples, the law has
    no lookback and says why it is no I/O system; the run holds one value per loop."""
    from toolbox.controllers import PIDLaw

    law = PIDLaw(kp=(1.0, 2.0), ki=(0.2, 0.5), kd=(0.5, 0.0), u_max=(1.0, 3.0))
    g = law.gains
    assert g["kp"] == (1.0, 2.0) and g["ki"] == (0.2, 0.5) and g["kd"] == (0.5, 0.0) and g["b"] == (1.0, 1.0)
    assert g["tf"] == pytest.approx((0.05, 0.0), abs=1e-16) and g["kt"] == pytest.approx((1 / math.sqrt(2.5), 0.25))
    assert law.lookback is None
    assert law.iosys_missing == (
        "PIDLaw with 2 loops: Controller.to_iosys builds a system of one measurement and one input; a PID whose "
        "parameters hold for every loop becomes one (the single-loop law), and a multi-loop system is a set of those "
        "(one per pairing), or the toolbox's simulate")
    run = law.start(3, 4, ny=2, nu=2)
    np.testing.assert_array_equal(run.kp, [1.0, 2.0])
    np.testing.assert_array_equal(run.high, [1.0, 3.0])
    np.testing.assert_array_equal(run.low, [-np.inf, -np.inf])
    np.testing.assert_allclose(run.ad, [0.05 / 1.05, 0.0], rtol=1e-15)
    np.testing.assert_allclose(run.bd, [0.5 / 1.05, 0.0], rtol=1e-15)
    assert run.integral.shape == (3, 2) and run.integral_log.shape == (5, 3, 2)
    one = PIDLaw(kp=1.0, ki=0.2, kd=0.5).start(3, 4)
    assert type(one.kp) is float and one.ad == pytest.approx(0.05 / 1.05, rel=1e-15)
    assert one.integral_log.shape == (5, 3) and not one._bounded


def test_one_pid_step_of_crossed_loops_by_hand():
    """Two loops, pairing ``(1, 0)`` (output 0 drives input 1, output 1 input 0), a bound
    on the first loop: one step from a zero state is ``u = sat(kp (b r - y) - bd (y - y_prev))``
    per loop, delivered on the paired input; the integral after it is
    ``ki (r - y) + kt (u - v)``."""
    from toolbox.controllers import PIDLaw

    law = PIDLaw(kp=(1.0, 2.0), ki=(0.2, 0.5), kd=(0.5, 0.0), b=(0.5, 1.0), u_max=(0.1, 10.0), pairing=(1, 0))
    run = law.start(1, 3, ny=2, nu=2)
    assert not run._direct and run._bounded
    y_hat = np.array([[[0.0, 0.0]], [[0.2, -0.1]], [[0.3, 0.4]], [[0.0, 0.0]]])  # (T + 2, B, ny)
    y_star = np.array([[0.0, 0.0], [1.0, 2.0], [1.0, 2.0], [1.0, 2.0]])
    u = run.step(1, y_hat, None, np.zeros((4, 1, 2)), y_star)
    r, y, dy = np.array([1.0, 2.0]), np.array([0.2, -0.1]), np.array([0.2, -0.1])
    bd = np.array([0.5 / 1.05, 0.0])
    v = np.array([1.0, 2.0]) * (np.array([0.5, 1.0]) * r - y) - bd * dy
    sat = np.minimum(v, [0.1, 10.0])
    assert sat[0] == 0.1 < v[0]  # the first loop saturates
    np.testing.assert_allclose(u[0], sat[::-1], rtol=1e-15)  # loop k on input pairing[k]
    kt = np.array([1 / math.sqrt(2.5), 0.25])
    np.testing.assert_allclose(run.integral[0], [0.2, 0.5] * (r - y) + kt * (sat - v), rtol=1e-14)


def _lqi_step_by_hand(d, x_prior, z, y, r, low, high):
    """One LQI step in matrix form: the observer's update, the law, the saturation, the
    conditional integration (``z_l`` held where some saturated input would be pushed further
    by error ``l``) and the prediction."""
    x = x_prior + (y - x_prior @ d["C"].T) @ d["M"].T
    v = -x @ d["K_x"].T - z @ d["K_z"].T
    u = np.clip(v, low, high)
    error = r - y
    held = np.zeros_like(z, dtype=bool)
    for j in range(u.shape[1]):
        push = -d["K_z"][j] * error  # (B, ny)
        held |= ((u[:, j : j + 1] >= high[j]) & (push > 0)) | ((u[:, j : j + 1] <= low[j]) & (push < 0))
    return u, np.where(held, z, z + error), x @ d["A"].T + u @ d["B"].T, held


def test_one_lqi_step_of_a_two_by_two_model_by_hand():
    """Eight realizations of one step of LQI on the 2 × 2 tank model with bounds on both
    inputs, from states chosen so that inputs saturate at either bound: the input, the
    integrals (held per output where a saturated input is pushed further) and the next
    state estimate equal the matrix form to round-off; some integrals are held, some not."""
    from toolbox.controllers import LQILaw

    law = LQILaw(model=_tank(), q_i=1.0, r=0.1, u_min=(-0.2, -0.3), u_max=(0.25, 0.15))
    d = law.design
    rng = np.random.default_rng(3)
    B = 8
    run = law.start(B, 4, ny=2, nu=2)
    run.x = rng.uniform(-0.3, 0.3, (B, 4))
    run.z = rng.uniform(-0.5, 0.5, (B, 2))
    x_prior, z = run.x.copy(), run.z.copy()
    t = 1
    y_hat = np.zeros((t + 2, B, 2))
    y_hat[t] = rng.uniform(-0.3, 0.3, (B, 2))
    y_star = np.zeros((t + 3, 2))
    y_star[t + 1] = [0.4, -0.2]
    u = run.step(t, y_hat, None, np.zeros((t + 3, B, 2)), y_star)
    u_ref, z_ref, x_ref, held = _lqi_step_by_hand(d, x_prior, z, y_hat[t], y_star[t + 1], np.array([-0.2, -0.3]),
                                                  np.array([0.25, 0.15]))
    np.testing.assert_allclose(u, u_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(run.z, z_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(run.x, x_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(run.z_log[t], z)
    assert held.any() and not held.all()
    assert (u_ref == 0.25).any() or (u_ref == 0.15).any()
    assert ((u_ref == -0.2) | (u_ref == -0.3)).any()


def test_one_lqi_step_of_a_siso_model_by_hand_in_single_channel_shapes():
    """A SISO model called with single-channel histories ``(T, B)``: the input comes back as
    ``(B,)``, the integral log is ``(T, B)``, and the numbers are the matrix form's."""
    from toolbox.controllers import LQILaw

    law = LQILaw(model=_one(), q_i=0.5, u_max=0.3)
    d = law._design
    run = law.start(3, 4)
    run.z = np.array([[0.2], [-0.1], [0.0]])
    z = run.z.copy()
    y_hat = np.array([[0.0, 0.0, 0.0], [0.5, -0.2, 0.1], [0.0, 0.0, 0.0]])
    y_star = np.array([0.0, 0.0, 1.0, 1.0])
    u = run.step(1, y_hat, None, np.zeros((4, 3)), y_star)
    u_ref, z_ref, x_ref, _ = _lqi_step_by_hand(d, np.zeros((3, 1)), z, y_hat[1][:, None], np.ones((1, 1)),
                                               np.array([-np.inf]), np.array([0.3]))
    assert u.shape == (3,) and run.z_log.shape == (5, 3)
    np.testing.assert_allclose(u, u_ref[:, 0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(run.z, z_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(run.x, x_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(run.z_log[1], z[:, 0])


def test_pid_tuned_per_pair_on_the_element_of_each_pair():
    """With a pairing each loop is tuned on its own element, output ``o`` / input ``i`` (the
    off-diagonal ones for pairing ``(1, 0)``); a SISO model with the one pair ``(0, 0)`` is
    one loop of the single-channel gains, listed per loop."""
    from toolbox.controllers import PIDLaw
    from toolbox.controllers.classic.pid import amigo_gains
    from toolbox.plants import StateSpace

    tank = _tank()
    law = PIDLaw(model=tank, pairing=(1, 0), rule="amigo_pi")
    for k, (o, i) in enumerate(((0, 1), (1, 0))):
        element = StateSpace(A=tank.A, B=tank.B[:, [i]], C=tank.C[[o]], D=0.0, dt=tank.dt)
        want = amigo_gains(element, "amigo_pi")
        assert law.gains["kp"][k] == want["kp"] and law.gains["ki"][k] == want["ki"]
        assert law.gains["kd"][k] == 0.0
    one = PIDLaw(model=_siso_model(), pairing=((0, 0),))
    want = amigo_gains(_siso_model())
    assert one.gains["kp"] == (want["kp"],) and one.gains["tf"] == (want["tf"],)
    assert one.lookback == 1
    assert PIDLaw(model=_siso_model()).gains["kp"] == want["kp"]


def test_a_saturated_input_holds_only_the_integrals_that_push_it():
    """A decoupled 2 × 2 model (``K_z`` diagonal, its off-diagonal gains exactly 0): input 0
    saturated at its upper bound (realization 0) or its lower one (realization 1) holds
    integral 0 where the error pushes it further, and never integral 1, which does not move
    input 0 at all; realization 2 has no error on output 0 (nothing to hold, no division by
    it: warnings are errors here)."""
    import warnings

    import control

    from toolbox.controllers import LQILaw

    law = LQILaw(model=control.ss(np.diag([0.5, 0.8]), np.eye(2), np.eye(2), 0, 1), u_min=-0.1, u_max=0.1)
    d = law.design
    assert d["K_z"][0, 1] == 0.0 == d["K_z"][1, 0] and d["K_z"][0, 0] < 0
    run = law.start(3, 4, ny=2, nu=2)
    run.z = np.array([[5.0, 0.1], [-5.0, 0.1], [0.0, 0.1]])  # v = -K_z z: input 0 at +0.95, -0.95, 0
    z = run.z.copy()
    y_hat = np.zeros((3, 3, 2))
    y_hat[1, 2, 0] = 0.3  # realization 2: output 0 on its reference
    y_star = np.array([[0.0, 0.0], [0.0, 0.0], [0.3, 0.4], [0.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        u = run.step(1, y_hat, None, np.zeros((4, 3, 2)), y_star)
    np.testing.assert_array_equal(u[:2, 0], [0.1, -0.1])
    error = y_star[2] - y_hat[1]
    # realization 0: error 0.3 pushes input 0 up (-K_z[0, 0] > 0) at its upper bound: held;
    # realization 1: at the lower bound the same push frees it: integrates
    np.testing.assert_array_equal(run.z[:, 0], [z[0, 0], z[1, 0] + error[1, 0], z[2, 0]])
    np.testing.assert_array_equal(run.z[:, 1], z[:, 1] + error[:, 1])  # never held by input 0
    _, z_ref, _, _ = _lqi_step_by_hand(d, np.zeros((3, 2)), z, y_hat[1], y_star[2], np.full(2, -0.1), np.full(2, 0.1))
    np.testing.assert_array_equal(run.z, z_ref)


def test_a_saturated_input_at_its_lower_bound_holds_an_integral_pushing_it_down():
    """The lower bound's side: input 0 at -0.1 and an error that pushes it further down
    (a negative error, ``-K_z[0, 0] > 0``) holds integral 0; integral 1 integrates."""
    import control

    from toolbox.controllers import LQILaw

    law = LQILaw(model=control.ss(np.diag([0.5, 0.8]), np.eye(2), np.eye(2), 0, 1), u_min=-0.1, u_max=0.1)
    run = law.start(1, 4, ny=2, nu=2)
    run.z = np.array([[-5.0, 0.1]])
    y_star = np.array([[0.0, 0.0], [0.0, 0.0], [-0.3, 0.4], [0.0, 0.0]])
    u = run.step(1, np.zeros((3, 1, 2)), None, np.zeros((4, 1, 2)), y_star)
    assert u[0, 0] == -0.1
    np.testing.assert_array_equal(run.z, [[-5.0, 0.5]])


@pytest.mark.parametrize("name, per", [("q_y", "output"), ("q_i", "output"), ("measurement_noise", "output"),
                                       ("r", "input"), ("process_noise", "input"), ("u_min", "input"),
                                       ("u_max", "input")])
def test_lqi_per_channel_weights_of_the_wrong_length_name_their_channels(name, per):
    """A weight, noise variance or bound of three values for the 2 × 2 model: refused whole,
    saying whether it is one per output or one per input."""
    from toolbox.controllers import LQILaw

    message = (f"invalid {name}=(1.0, 1.0, 1.0): expected a real number or a sequence of 2 (one per {per}), shape "
               "(2,); got shape (3,)")
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        LQILaw(model=_tank(), **{name: (1.0, 1.0, 1.0)})


def test_lqi_of_a_model_of_one_output_and_two_inputs_names_each_count():
    """A model of 1 output and 2 inputs refuses a 2 × 2 plant naming the model's 1 output
    and 2 inputs (not one count twice)."""
    import control

    from toolbox.controllers import LQILaw

    tank = _tank()
    law = LQILaw(model=control.ss(tank.A, tank.B, tank.C[:1], 0, dt=tank.dt))
    assert law.channels == (1, 2)
    with pytest.raises(ParameterError, match="^" + re.escape(
            "invalid plant channels='2 output(s), 2 input(s)': expected the model's 1 output(s) and 2 input(s): LQI "
            "is designed on it") + "$"):
        law.check_channels(2, 2)


@pytest.mark.parametrize("bounds, expected", [(dict(u_max=0.3), 0.3), (dict(u_min=-0.3), -0.3)])
def test_lqi_with_one_bound_only_saturates_at_it(bounds, expected):
    """Only an upper (or only a lower) bound: the run is bounded and a law's input beyond it
    is clipped to it (an integral of ±5 asks for far more)."""
    from toolbox.controllers import LQILaw

    law = LQILaw(model=_one(), **bounds)
    run = law.start(1, 4)
    assert run._bounded
    run.z = np.array([[5.0 if expected > 0 else -5.0]])  # K_z < 0: v = -K_z z
    u = run.step(1, np.zeros((3, 1)), None, np.zeros((4, 1)), np.zeros(4))
    assert u[0] == expected


@pytest.mark.parametrize("model", ["one", "paper"])
def test_the_observer_gain_of_one_output_is_a_division_bit_for_bit(model):
    """With one output ``S = C P C^T + R_n`` is a number and ``M = P C^T / S`` is a
    division (the single-channel equations, operation for operation; a linear solve
    differs in the last bits): equal bit for bit to the division done here on ``dlqe``'s
    ``P``."""
    import control

    from toolbox.controllers.classic.lqi import PAPER_LINEARIZATION, lqi_design
    from toolbox.controllers.classic.lti import state_space

    A, B, C, _ = state_space(_one() if model == "one" else PAPER_LINEARIZATION)
    _, _, M, _ = lqi_design(A, B, C, q_y=1.0, q_i=0.1, r=1.0, process_noise=0.7, measurement_noise=0.3)
    _, P, _ = control.dlqe(A, B, C, np.diag([0.7]), np.diag([0.3]))
    np.testing.assert_array_equal(M, P @ C.T / (C @ P @ C.T + np.diag([0.3])))



def _pid_step(law, y_hat, y_star, ny, nu, **run):
    """One step at ``t = 1`` of a PID run of the plant's channels, from a zero state."""
    from toolbox.controllers.classic.pid import PIDRun

    r = PIDRun(law, y_hat.shape[1], 3, ny=ny, nu=nu, **run) if run.pop("direct", False) else law.start(
        y_hat.shape[1], 3, ny=ny, nu=nu)
    return r.step(1, y_hat, None, np.zeros((4, y_hat.shape[1], nu)), y_star), r


def test_a_pid_run_made_directly_sets_its_loops_up_itself():
    """``PIDRun(law, batch, steps)`` without the pairs and gains (or with the pairs only)
    sets them up from the law as ``start`` does: the same numbers, the same step."""
    from toolbox.controllers import PIDLaw

    law = PIDLaw(kp=(1.0, 2.0), ki=(0.2, 0.5), kd=(0.5, 0.0), u_max=(0.1, 10.0), pairing=(1, 0))
    y_hat = np.array([[[0.0, 0.0]], [[0.2, -0.1]], [[0.0, 0.0]]])
    y_star = np.array([[0.0, 0.0], [1.0, 2.0], [1.0, 2.0], [1.0, 2.0]])
    u, ref = _pid_step(law, y_hat, y_star, 2, 2)
    for run in (dict(), dict(pairs=[(0, 1), (1, 0)])):
        got, r = _pid_step(law, y_hat, y_star, 2, 2, direct=True, **run)
        np.testing.assert_array_equal(got, u)
        np.testing.assert_array_equal(r.integral, ref.integral)
        assert (r.outputs, r.inputs) == ([0, 1], [1, 0])
    one = PIDLaw(kp=1.0, ki=0.2)
    from toolbox.controllers.classic.pid import PIDRun

    assert PIDRun(one, 2, 3).integral.shape == (2, 1)  # a single-channel plant by default


@pytest.mark.parametrize("pairing, ny, nu", [(((1, 0), (0, 1)), 2, 2), (((1, 0),), 2, 1), (((0, 0),), 2, 1),
                                             (((0, 0),), 1, 2), (((0, 1),), 2, 2)])
def test_each_loop_reads_its_output_and_drives_its_input(pairing, ny, nu):
    """Loop ``k`` reads output ``o_k`` and drives input ``i_k``; an input no loop drives is 0:
    the loops crossed, one loop on output 1 (or output 0) of a two-output plant with one
    input, one loop on a plant with a spare input, one loop on the other input. Each input is the
    single-loop law on its output, by hand."""
    from toolbox.controllers import PIDLaw

    kp, ki = (1.0, 2.0)[: len(pairing)], (0.2, 0.5)[: len(pairing)]
    law = PIDLaw(kp=kp if len(pairing) > 1 else kp[0], ki=ki if len(pairing) > 1 else ki[0], pairing=pairing)
    y = np.array([[0.2, -0.1], [0.4, 0.3]])[:, :ny]  # (B, ny)
    y_hat = np.stack([np.zeros((2, ny)), y, np.zeros((2, ny))])
    r = np.array([1.0, 2.0])[:ny]
    y_star = np.stack([np.zeros(ny), r, r, r])
    u, _ = _pid_step(law, y_hat, y_star, ny, nu)
    assert u.shape == (2, nu)
    expected = np.zeros((2, nu))
    for k, (o, i) in enumerate(pairing):
        expected[:, i] = kp[k] * (r[o] - y[:, o])  # zero state: P only (no derivative gain)
    np.testing.assert_allclose(u, expected, rtol=1e-15, atol=0.0)


def test_a_pairing_is_kept_in_its_normal_form():
    """A pairing given as lists is kept as tuples: one input per output as a tuple of ints,
    pairs as a tuple of pairs (what equality, hashing and the files see)."""
    from toolbox.controllers import PIDLaw

    assert PIDLaw(kp=1.0, pairing=[1, 0]).pairing == (1, 0)
    assert type(PIDLaw(kp=1.0, pairing=[1, 0]).pairing) is tuple
    pairs = PIDLaw(kp=1.0, pairing=[[0, 1], [1, 0]]).pairing
    assert pairs == ((0, 1), (1, 0)) and type(pairs) is tuple and type(pairs[0]) is tuple
