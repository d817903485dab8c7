"""NMPCLaw's checks and its built solvers (toolbox/controllers/nmpc/law.py) read directly, without
a closed loop: the open and closed lower limits of the state terms, a mapping's default per
state, the state weights' messages, an option CasADi refuses, and the solvers the law builds from
its own settings.

Messages are compared whole (they are what a user reads); the stored values are exact.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("casadi")

from toolbox.controllers.nmpc.law import FunctionModel, NMPCLaw, StateSpaceModel  # noqa: E402
from toolbox.errors import ParameterError  # noqa: E402


def _f(x, u, xp):  # two states, the input entering the second
    return [0.9 * x[0] + 0.2 * x[1], 0.7 * x[1] + u]


def _model():
    return StateSpaceModel(transition=_f, output=lambda x, xp: x[0], nx=2, x0=(0.0, 0.0))


def _message(**kw):
    with pytest.raises(ParameterError) as info:
        NMPCLaw(model=_model(), N=3, solver="ipopt", **kw)
    return str(info.value)


@pytest.mark.parametrize("kw, message", [
    (dict(soft_penalty=0.0), "invalid soft_penalty=0.0: expected > 0"),
    (dict(soft_penalty={1: -2.0}), "invalid soft_penalty[1]=-2.0: expected > 0"),
    (dict(x_scale=0.0), "invalid x_scale=0.0: expected > 0"),
    (dict(x_scale=(1.0, 0.0)), "invalid x_scale[1]=0.0: expected > 0"),
    (dict(q_x=(1.0, -1.0)), "invalid q_x[1]=-1.0: expected >= 0"),
    (dict(q_x_terminal=-1.0), "invalid q_x_terminal=-1.0: expected >= 0"),
    (dict(q_x=(1.0, 2.0, 3.0)), "invalid q_x=(1.0, 2.0, 3.0): expected a real number or a sequence of 2 (one per "
                                "state), shape (2,); got shape (3,)"),
    (dict(q_x_terminal=(1.0, 2.0, 3.0)), "invalid q_x_terminal=(1.0, 2.0, 3.0): expected a real number or a "
                                         "sequence of 2 (one per state), shape (2,); got shape (3,)"),
    (dict(q_x=[[1.0, 2.0], [2.0, 1.0]]), "invalid q_x=[[1.0, 2.0], [2.0, 1.0]]: expected a symmetric positive "
                                         "semidefinite 2 × 2 matrix"),
])
def test_a_state_weight_penalty_or_scale_out_of_range_is_named_whole(kw, message):
    """The slack penalty and the state scale must be > 0 (0 itself refused), the state weights
    >= 0 and of the model's nx; each message whole, with the state wording of the weights."""
    assert _message(**kw) == message


def test_the_limits_of_the_state_terms_let_their_edge_values_through():
    """A state weight of 0 on one state and a tiny positive penalty and scale are accepted."""
    law = NMPCLaw(model=_model(), N=3, solver="ipopt", q_x=(0.0, 1.0), soft_penalty=1e-9, x_scale=(1e-9, 1.0))
    assert (law.q_x, law.soft_penalty, law.x_scale) == ((0.0, 1.0), 1e-9, (1e-9, 1.0))


def test_a_mappings_unnamed_states_take_each_fields_own_default():
    """{state index: value}: the other states get the field's default — 0 for x_ref, 1 for the
    penalty and the scale, ±inf for the bounds."""
    law = NMPCLaw(model=_model(), N=3, solver="ipopt", x_ref={1: 2}, soft_penalty={0: 3}, x_scale={1: 4},
                  x_min={0: -1}, x_soft_max={1: 5})
    assert law.x_ref == (0.0, 2.0) and law.soft_penalty == (3.0, 1.0) and law.x_scale == (1.0, 4.0)
    assert law.x_min == (-1.0, -np.inf) and law.x_soft_max == (np.inf, 5.0)


@pytest.mark.parametrize("solver", ["sqp", "ipopt"])
def test_an_option_casadi_refuses_is_named_with_casadis_reason(solver):
    """An unknown option: a ParameterError naming solver_options and its value, the expectation,
    and CasADi's own reason in parentheses (sqpmethod does not know the "ipopt" prefix, IPOPT not
    the option)."""
    options = {"ipopt.not_an_option": 1}
    with pytest.raises(ParameterError) as info:
        NMPCLaw(model=FunctionModel(lambda y, u, xp: 0.8 * y[0] + 0.1 * u[0]), N=2, solver=solver,
                solver_options=options)
    assert (info.value.name, info.value.value) == ("solver_options", options)
    text = str(info.value)
    assert text.startswith("invalid solver_options={'ipopt.not_an_option': 1}: expected options casadi.nlpsol "
                           "accepts (") and text.endswith(")")
    reason = {"sqp": "Unknown option: ipopt", "ipopt": "No such IPOPT option: not_an_option"}[solver]
    assert reason in text


@pytest.mark.parametrize("solver, fallback", [("sqp", True), ("sqp", False), ("rti", True), ("ipopt", True)])
def test_the_solvers_are_built_from_the_laws_own_settings(solver, fallback):
    """The built solvers carry the law's method and tolerance, a mapped primary solve for sqp and
    rti only, and the IPOPT fallback exactly when ipopt_fallback is set on sqp or rti."""
    law = NMPCLaw(model=FunctionModel(lambda y, u, xp: 0.8 * y[0] + 0.1 * u[0]), N=2, solver=solver, tol=1e-7,
                  ipopt_fallback=fallback)
    s = law._solvers
    assert (s.method, s.tol) == (solver, 1e-7)
    assert (s.primary is not None) == (solver in ("sqp", "rti"))
    assert (s.ipopt is not None) == (fallback and solver != "ipopt")
    assert s.pb.N == 2 and s.pb.n_x == 2 * 2  # multiple shooting: the inputs and the lifted outputs
