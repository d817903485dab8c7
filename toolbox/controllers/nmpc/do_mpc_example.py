"""do-mpc's CSTR example set up with the toolbox's NMPC, and the plant with full state feedback.

:func:`full_state_plant` turns an :class:`~toolbox.plants.ODEPlant` into the same ODE
whose outputs are its state, so that a :class:`~toolbox.controllers.nmpc.statespace.StateSpaceModel`
with ``state_feedback=True`` receives the exact state through the ordinary loop (the
plant measures it; the network carries it; NMPC takes it as ``x_hat``): how do-mpc's
``estimator.StateFeedback`` hands ``mpc.make_step`` the simulator's state.

:func:`do_mpc_cstr` is do-mpc's nominal controller of its CSTR example
(``examples/CSTR/template_mpc.py`` with ``n_robust = 0`` and ``alpha = beta = 1``) on
the toolbox's :class:`~toolbox.plants.CSTR`: horizon 20, Radau collocation of degree 2
on one element per sample of 0.005 h, the cost ``(C_b - 0.6)^2`` at every stage and at
the terminal one, the move weights 0.1 and 1e-3 on ``F / 100`` and ``Q_dot / 2000``, the
input before the first step 0, the state bounds ``0.1 <= C_a, C_b <= 2``, ``T_R >= 50``,
``50 <= T_K <= 140``, the input bounds ``5 <= F <= 100``, ``-8500 <= Q_dot <= 0`` and
the soft bound ``T_R <= 140`` with penalty 100; state feedback. :func:`closed_loop_cost`
is do-mpc's objective along a closed-loop trajectory. ``tests/fixtures/do_mpc`` holds
do-mpc's own closed loop, ``comparisons/benchmarks/bench_do_mpc_cstr.py`` compares them.

Where the two problems differ (read in do-mpc's ``controller/_mpc.py``): do-mpc's stage
cost and soft bound act at the states ``x_0 ... x_{N-1}`` (the current state a constant
there) and its ``mterm`` at ``x_N``; here the state weight acts at ``x_1 ... x_N`` (the
last with ``q_x_terminal``, the same weight) and the soft bound at ``x_1 ... x_N`` (one
stage more at the end); do-mpc's hard state bounds hold at the collocation points
of the intervals ``0 ... N-2`` and at ``x_1 ... x_{N-1}``, here also in
the last interval and at ``x_N``. Its scaling (``F / 100``, ``Q_dot / 2000``,
``T_R / 100``, ``T_K / 100``) is ``u_scale`` and ``x_scale`` here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import ParameterError
from ...registry import register

__all__ = ["full_state_plant", "do_mpc_cstr", "closed_loop_cost", "trajectory", "DO_MPC_CSTR", "DO_MPC_CSTR_SOLVER"]

#: The do-mpc example's tuning (template_mpc.py), in the toolbox's names.
DO_MPC_CSTR: dict[str, Any] = dict(
    N=20, q=0.0, q_x=(0.0, 1.0, 0.0, 0.0), x_ref=(0.0, 0.6, 0.0, 0.0), w=(0.1, 1e-3), u_scale=(100.0, 2000.0),
    u_min=(5.0, -8500.0), u_max=(100.0, 0.0), x_min=(0.1, 0.1, 50.0, 50.0), x_max=(2.0, 2.0, np.inf, 140.0),
    x_soft_max={2: 140.0}, soft_penalty=100.0, x_scale=(1.0, 1.0, 100.0, 100.0))

#: The solver :func:`do_mpc_cstr` uses unless told another: the fastest measured on this
#: problem (``comparisons/benchmarks/bench_do_mpc_cstr.py``). sqpmethod with the sparse QP
#: solver qrqp, one call per realization (the dense daqp is slow on the 260 equality
#: constraints), and the exact Hessian of the Lagrangian as it is (``convexify_strategy =
#: "none"``): the toolbox's default shift by a Gershgorin bound is large on this Hessian
#: (temperatures in the hundreds, Q_dot in the thousands) and cut the steps short, 5-7
#: iterations per step where the soft bound comes near and 23-33 on the cold first steps,
#: against 1-2 and 4 unshifted. qrqp solves the QP only where its reduced Hessian is
#: positive definite; where it is not, the step fails and IPOPT rescues it (never on do-mpc's
#: 50 steps). ``solver="ipopt"`` is do-mpc's own.
DO_MPC_CSTR_SOLVER: dict[str, Any] = dict(solver="sqp", qpsol="qrqp", batch="loop",
                                          solver_options={"convexify_strategy": "none"})


def ode_full_state(x, p, xp):
    """The full state as the plant's outputs."""
    return list(x) if len(x) > 1 else x[0]


register(ode_full_state, slot="function", name="ode_full_state")


def full_state_plant(plant: Any) -> Any:
    """The ODE of ``plant`` with its state as the outputs (``ny = nx``), the rest the same.

    Returns an :class:`~toolbox.plants.ODEPlant` (the input before the first step is 0,
    ODEPlant's).

    Raises
    ------
    ParameterError
        ``plant`` is not an ODEPlant.
    """
    from ...plants.ode import ODEPlant

    if not isinstance(plant, ODEPlant):
        raise ParameterError("plant", type(plant).__name__, "a toolbox.plants.ODEPlant")
    return ODEPlant(rhs=plant.rhs, output="ode_full_state", x0=plant.x0, dt=plant.dt, params=plant.params,
                    substeps=plant.substeps, ny=plant.nx, nu=plant.nu)


def do_mpc_cstr(steps: int = 50, *, substeps: int = 10, **overrides: Any) -> tuple[Any, Any]:
    """``(scenario, controller)``: do-mpc's nominal CSTR controller (module docs) over ``steps`` steps.

    The scenario runs the CSTR with full state outputs from do-mpc's initial state on an
    ideal network; the controller's first input is at ``t = 2`` (the scenario's first
    step), so row ``2 + k`` of the results is do-mpc's step ``k`` (the run has ``steps + 2``
    steps, so that it holds the state after the last: :func:`trajectory` cuts it). The
    solver is :data:`DO_MPC_CSTR_SOLVER`, sqpmethod with qrqp, unless ``overrides`` name a
    ``solver`` (``solver="ipopt"``: do-mpc's; then none of its settings apply). ``overrides`` replace
    fields of the law (e.g. ``solver="ipopt"``, ``collocation``'s model via ``model=``).
    """
    from ...network import Network
    from ...plants import CSTR, ChannelReference, Constant
    from ...scenarios import Scenario
    from ..base import Controller
    from .law import NMPCLaw
    from .statespace import StateSpaceModel

    plant = full_state_plant(CSTR(substeps=substeps))
    scenario = Scenario(plant=plant, reference=ChannelReference(tuple(Constant(0.0) for _ in range(plant.nx))),
                        network=Network.ideal(), steps=steps + 2, first_step=2, divergence_bound=1e6)
    model = overrides.pop("model", None) or StateSpaceModel.from_ode(plant, discretization="radau", degree=2,
                                                                     elements=1, state_feedback=True)
    solver = {} if "solver" in overrides else DO_MPC_CSTR_SOLVER
    law = NMPCLaw(model=model, **(DO_MPC_CSTR | solver | overrides))
    return scenario, Controller(law=law, label="NMPC (do-mpc's CSTR)")


def closed_loop_cost(x: np.ndarray, u: np.ndarray, u_before: Any = (0.0, 0.0)) -> float:
    """do-mpc's objective along a closed loop: ``sum_k l(x_k) + r(Δu_k) + 100 max(T_R,k - 140, 0)``
    over the ``K`` steps plus ``m(x_K)``, with ``l = m = (C_b - 0.6)^2`` and ``r`` the move
    weights on the scaled inputs.

    Parameters
    ----------
    x : ndarray, shape (K + 1, 4)
        The states ``x_0 ... x_K``.
    u : ndarray, shape (K, 2)
        The inputs applied at steps ``0 ... K-1``.
    u_before : pair of float
        The input before step 0 (do-mpc's ``u0``, 0).
    """
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    if x.ndim != 2 or u.ndim != 2 or x.shape[1] != 4 or u.shape[1] != 2 or x.shape[0] != u.shape[0] + 1:
        raise ParameterError("x, u", (x.shape, u.shape), "shapes (K + 1, 4) and (K, 2)")
    tuning = DO_MPC_CSTR
    du = np.diff(np.vstack([np.asarray(u_before, dtype=float), u]), axis=0) / np.asarray(tuning["u_scale"])
    stage = (x[:-1, 1] - 0.6) ** 2 + du**2 @ np.asarray(tuning["w"]) + 100.0 * np.maximum(x[:-1, 2] - 140.0, 0.0)
    return float(stage.sum() + (x[-1, 1] - 0.6) ** 2)


def trajectory(results: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(x, u)`` of realization 0 of :func:`do_mpc_cstr`'s results in do-mpc's indexing
    (``x_0 ... x_K``, ``u_0 ... u_{K-1}``)."""
    K = results.y.shape[1] - 3
    x = np.asarray(results.y[0, 2:], dtype=float)
    u = np.asarray(results.u[0, 2:2 + K], dtype=float)
    return x, u

