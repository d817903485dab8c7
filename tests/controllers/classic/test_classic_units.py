"""Direct unit tests of the classic laws' pieces: the linear models, LQI's design, PID's step."""

from __future__ import annotations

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
