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
