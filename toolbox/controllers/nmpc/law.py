"""Model-based NMPC through CasADi: the toolbox's model-based reference.

Each step ``t`` and each realization, :class:`NMPCLaw` solves

.. math::

    \\min_{u_0 \\dots u_{N-1}} \\; q \\sum_{k=1}^{N} (y^*(t+d+k) - y_{d+k})^2
        + w \\sum_{k=0}^{N-1} (u_k - u_{k-1})^2

subject to the prediction model, ``u_min <= u_k <= u_max`` and
``|u_k - u_{k-1}| <= du_max``, where ``u_{-1} = u(t-1)``, ``d`` is the model's input
delay (0: ``u(t)`` reaches ``y(t+1)``) and the model starts from the *received*
measurements ``y_hat`` (what the data-driven controllers see) or, for a
state-space model, from the state its extended Kalman filter estimates from them.
It applies ``u(t) = u_0``. A state-space model adds the state terms: state weights, a
terminal weight, hard and soft state bounds and scaling (``q_x``, ``q_x_terminal``,
``x_min`` ... ``x_scale``; docs/continuous_nmpc.md).

The NLP (:mod:`~toolbox.controllers.nmpc.problem`) is described once per
controller with parameters for everything that changes per step, and its solvers
(:mod:`~toolbox.controllers.nmpc.solver`) are built once; every step starts from
the previous plan shifted by one stage (primal values and multipliers) and the
whole batch is solved in one call (:mod:`~toolbox.controllers.nmpc.run`). When a
solve does not succeed, IPOPT tries from the same start (for ``solver="sqp"`` and
``"rti"``); if that fails too, the run applies the next input of the last
successful plan while it lasts, else holds ``u(t-1)`` — always clipped into the
bounds (:func:`~toolbox.controllers.solvers.clip_to_feasible`) — records which,
and goes on.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ...channels import channel_values, channel_weight, per_channel_field
from ...errors import ParameterError
from ...registry import register
from ...validation import check_choice, check_int, check_real, check_window, set_field
from ..base import Law, LawRun
from .models import FunctionModel, HistoryModel, LTIModel, PaperModel, PredictionModel
from .problem import build_problem
from .solver import IPOPT_DEFAULTS, IPOPT_WARM_START, SOLVER_DEFAULTS, Solvers
from .states import STATE_FIELDS, as_state_array, state_values
from .statespace import StateSpaceModel

__all__ = ["NMPCLaw", "PAPER_TUNING", "METHODS", "BATCH_MODES", "SOLVER_DEFAULTS", "IPOPT_DEFAULTS",
           "IPOPT_WARM_START", "PredictionModel", "PaperModel", "FunctionModel", "HistoryModel", "LTIModel",
           "StateSpaceModel"]

#: The solvers by their ``solver`` name (any other ``casadi.nlpsol`` plugin works like "ipopt").
METHODS = ("sqp", "rti", "ipopt", "dense")
#: How a batch is solved: one mapped call, or one call per realization (with statistics).
BATCH_MODES = ("map", "loop")

#: Tuning shared by the paper-plant presets ``NMPC.nominal`` and ``NMPC.oracle`` (see
#: docs/model_based.md for how it was chosen).
PAPER_TUNING: dict[str, Any] = {"N": 10, "q": 1.0, "w": 0.1, "u_min": -10.0, "u_max": 10.0}


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class NMPCLaw(Law):
    """Nonlinear model predictive control with a known prediction model.

    Parameters
    ----------
    model : PredictionModel
        A :class:`~toolbox.controllers.nmpc.models.HistoryModel` (``PaperModel``,
        ``FunctionModel``, ``LTIModel``) or a
        :class:`~toolbox.controllers.nmpc.statespace.StateSpaceModel`; default the
        paper plant's first regime (:class:`PaperModel`).
    N : int
        Prediction horizon (number of future inputs and weighted outputs), in [1, 1000].
    q : float, sequence or matrix
        Weight on the squared tracking error, > 0; with several outputs a number (the
        same on each), one weight per output (> 0 each) or an ``ny × ny`` symmetric positive
        definite matrix ``Q``: the cost is ``sum_k e_k' Q e_k``.
    w : float, sequence or matrix
        Weight on the squared input change ``Δu``, >= 0; with several inputs a number, one
        per input (>= 0 each) or an ``nu × nu`` symmetric positive semidefinite matrix ``R``.
    u_min, u_max : float or sequence of float
        Input bounds, ``u_min < u_max`` (default unbounded): a number, or one per input.
    du_max : float or sequence of float
        Bound on ``|Δu|``, > 0 (default unbounded): a number, or one per input.
    shooting : {"multiple", "single"}
        ``"multiple"``: inputs and predicted outputs (or states) are variables, the
        model an equality constraint per stage; ``"single"``: inputs only.
    solver : str
        ``"sqp"`` (default) — CasADi's sqpmethod with the exact Hessian and the QP
        solver ``qpsol``, the batch in one mapped call (chosen by measurement: the
        fastest path whose closed-loop cost stays within 1 % of IPOPT's on the
        model-based study, there within 4e-6 % per seed; see docs/model_based.md);
        ``"ipopt"`` — IPOPT, one call per realization; ``"rti"`` — the real-time
        iteration, one QP per step; ``"dense"`` — for a linear model (``LTIModel``,
        a linear ``StateSpaceModel``): the condensed QP (single shooting, whatever
        ``shooting``) factored once, each realization's previous working set checked
        for the batch at once, DAQP where it is no longer optimal
        (:mod:`~toolbox.controllers.nmpc.dense`; exact at the vertex, and a realization
        in a batch is bit for bit the realization alone; ``qpsol``, ``tol``, ``batch``
        and ``threads`` do not apply). Any other ``casadi.nlpsol`` plugin is called
        like IPOPT.
    qpsol : str
        The CasADi QP plugin of ``"sqp"`` and ``"rti"``, default ``"daqp"``
        (measured fastest here, ``"qrqp"`` within a few per cent; see
        docs/model_based.md).
    tol : float
        Success test of ``"sqp"`` (bound/constraint violation and Lagrangian
        gradient, inf-norms, unscaled) and of the QP of ``"rti"``, > 0; default 1e-6.
    solver_options : mapping
        Options of the nlpsol of ``solver`` (IPOPT's prefixed ``"ipopt."``,
        sqpmethod's flat, e.g. ``{"max_iter": 5}``; for ``"rti"`` the sqpmethod of
        its converged starts); they override the toolbox's defaults.
    warm_start : bool
        Start each solve from the shifted previous plan and its multipliers
        (``False``: from ``u(t-1)`` and the measurement held over the horizon).
    ipopt_fallback : bool
        ``"sqp"`` and ``"rti"``: solve a realization whose solve failed again with
        IPOPT from the same start before falling back to the plan; default True.
    batch : {"map", "loop"}
        ``"sqp"``: one mapped call for the batch (default; iterations are not
        reported, -1) or one call per realization with the solver's statistics.
    threads : int
        Threads of the mapped call (CasADi's thread map), >= 1; default 1.
    u_scale : float or sequence of float
        Input scaling, > 0 (default 1), as do-mpc's ``scaling['_u']``: ``w`` weighs the
        moves of the scaled inputs, ``Δ(u / u_scale)`` (do-mpc's ``rterm``), and the NLP's
        input variables are ``u / u_scale`` (the same optimum, better conditioned when
        inputs differ by orders of magnitude); bounds stay in the inputs' own units.
    x_scale : float, sequence or mapping
        State scaling, > 0 (default 1; a :class:`StateSpaceModel` only), as do-mpc's
        ``scaling['_x']``: the lifted states are NLP variables ``x / x_scale``; the cost and
        the bounds are unchanged.
    x_min, x_max : float, sequence or mapping
        Hard bounds on the predicted states (a :class:`StateSpaceModel` only; default
        none): a number for every state, one per state (``±inf``: none) or a mapping
        ``{state index: bound}``. They hold at the predicted states of stages 1 ... N
        and, with collocation, at every collocation point.
    x_soft_min, x_soft_max : float, sequence or mapping
        Soft bounds on the predicted states of stages 1 ... N (default none), as do-mpc's
        ``set_nl_cons(..., soft_constraint=True)``: each bounded state and stage gets a
        slack ``ε >= 0`` with ``x - ε <= x_soft_max`` (``x + ε >= x_soft_min``), and the
        cost ``soft_penalty · Σ ε`` (an exact penalty: no violation when the bound can be
        met and the penalty exceeds the bound's multiplier).
    soft_penalty : float, sequence or mapping
        The slacks' weight per state, > 0 (default 1, do-mpc's ``penalty_term_cons``).
    q_x : float, sequence or matrix
        Weight on the predicted states' error ``x_k - x_ref`` at stages 1 ... N-1, >= 0
        (default 0: none): a number, one per state or an ``nx × nx`` symmetric positive
        semidefinite matrix. With ``q_x`` nonzero ``q`` may be 0 (no output cost).
    x_ref : float, sequence or mapping
        The state reference (default 0).
    q_x_terminal : float, sequence or matrix, optional
        The state weight at the terminal stage ``N`` (default ``q_x``): do-mpc's
        ``mterm`` when it is the same expression as its ``lterm``.

    Notes
    -----
    **Channels.** The model declares its channels (``n_outputs``, ``n_inputs``); the plant
    must have them (:meth:`check_channels`). With one output and one input the problem is
    the single-channel one, the same numbers.

    Raises
    ------
    ParameterError
        For any invalid parameter (a weight or bound of another size than the model's
        channels included), for a model CasADi cannot trace, or when the solver cannot be
        built from ``solver``/``solver_options``.
    """

    model: PredictionModel = dataclasses.field(default_factory=PaperModel)
    N: int = 10
    q: float = 1.0
    w: float = 1.0
    u_min: float = -math.inf
    u_max: float = math.inf
    du_max: float = math.inf
    shooting: str = "multiple"
    solver: str = "sqp"
    qpsol: str = "daqp"
    tol: float = 1e-6
    solver_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    warm_start: bool = True
    ipopt_fallback: bool = True
    batch: str = "map"
    threads: int = 1
    u_scale: float = 1.0
    x_min: Any = -math.inf
    x_max: Any = math.inf
    x_soft_min: Any = -math.inf
    x_soft_max: Any = math.inf
    soft_penalty: Any = 1.0
    q_x: Any = 0.0
    x_ref: Any = 0.0
    q_x_terminal: Any = None
    x_scale: Any = 1.0

    #: Why :meth:`~toolbox.controllers.Controller.to_iosys` refuses the law (it declares no lookback).
    iosys_missing: ClassVar[str] = (
        "NMPC cannot become a python-control I/O system yet: its run keeps the warm start (the last plan and its "
        "multipliers) and, with a state-space model, the Kalman filter inside CasADi solver objects, and reads its "
        "stage parameters at the absolute time t; neither is carried as a state vector. Run it with toolbox.simulate "
        "(or wrap control.create_mpc_iosystem for a linear model)")

    def __post_init__(self):
        import casadi

        super().__post_init__()
        if not isinstance(self.model, PredictionModel):
            raise ParameterError("model", self.model, "a HistoryModel or a StateSpaceModel of "
                                                      "toolbox.controllers.nmpc.law")
        set_field(self, "N", check_window("N", self.N, low=1))
        ny, nu = self.model.n_outputs, self.model.n_inputs
        state_cost = self._check_state_terms()
        set_field(self, "q", channel_weight("q", self.q, ny, "output channel", definite=not state_cost))
        set_field(self, "w", channel_weight("w", self.w, nu, "input", definite=False))
        for name in ("u_min", "u_max"):
            set_field(self, name, _bound(name, getattr(self, name), nu, allow_inf=True))
        if not np.all(np.asarray(self.u_min) < np.asarray(self.u_max)):
            raise ParameterError("u_min", self.u_min, f"< u_max = {self.u_max} (on every input)")
        set_field(self, "du_max", _bound("du_max", self.du_max, nu, low=0.0, low_open=True, allow_inf=True))
        set_field(self, "u_scale", _bound("u_scale", self.u_scale, nu, low=0.0, low_open=True))
        check_choice("shooting", self.shooting, ("multiple", "single"))
        check_choice("batch", self.batch, BATCH_MODES)
        for name in ("warm_start", "ipopt_fallback"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(name, getattr(self, name), "True or False")
        if not (isinstance(self.solver, str)
                and (self.solver in ("sqp", "rti", "dense") or casadi.has_nlpsol(self.solver))):
            raise ParameterError("solver", self.solver, "'sqp', 'rti', 'dense', 'ipopt' or another available "
                                                        "casadi.nlpsol plugin")
        if not (isinstance(self.qpsol, str) and casadi.has_conic(self.qpsol)):
            raise ParameterError("qpsol", self.qpsol, "an available casadi conic plugin, e.g. 'daqp' or 'qrqp'")
        set_field(self, "tol", check_real("tol", self.tol, low=0.0, low_open=True))
        set_field(self, "threads", check_int("threads", self.threads, low=1))
        if not isinstance(self.solver_options, Mapping) or not all(isinstance(k, str) for k in self.solver_options):
            raise ParameterError("solver_options", self.solver_options, "a mapping from option names to values")
        set_field(self, "solver_options", dict(self.solver_options))
        self._check_state_options()
        # Built once here: validates model and options, reused by every run.
        object.__setattr__(self, "_solvers", self._build())

    def _check_state_terms(self) -> bool:
        """Check the state terms against the model's state; True when a state weight is set."""
        fields = {name: getattr(self, name) for name in STATE_FIELDS}
        if not isinstance(self.model, StateSpaceModel):
            for name, default in STATE_FIELDS.items():
                if not _is_default(fields[name], default):
                    raise ParameterError(name, fields[name], f"its default ({default}): {type(self.model).__name__} "
                                                             f"has no state (use a StateSpaceModel)")
            return False
        nx = self.model.nx
        for name in ("x_min", "x_max", "x_soft_min", "x_soft_max"):
            set_field(self, name, state_values(name, fields[name], nx, STATE_FIELDS[name], allow_inf=True))
        lo, hi = as_state_array(self.x_min, nx), as_state_array(self.x_max, nx)
        if not np.all(lo < hi):
            raise ParameterError("x_min", self.x_min, f"< x_max = {self.x_max} (on every state)")
        soft_lo, soft_hi = as_state_array(self.x_soft_min, nx), as_state_array(self.x_soft_max, nx)
        if not np.all(soft_lo < soft_hi):
            raise ParameterError("x_soft_min", self.x_soft_min, f"< x_soft_max = {self.x_soft_max} (on every state)")
        set_field(self, "soft_penalty", state_values("soft_penalty", self.soft_penalty, nx, 1.0, low=0.0,
                                                     low_open=True))
        set_field(self, "x_ref", state_values("x_ref", self.x_ref, nx, 0.0))
        set_field(self, "x_scale", state_values("x_scale", self.x_scale, nx, 1.0, low=0.0, low_open=True))
        set_field(self, "q_x", channel_weight("q_x", self.q_x, nx, "state", definite=False))
        if self.q_x_terminal is not None:
            set_field(self, "q_x_terminal", channel_weight("q_x_terminal", self.q_x_terminal, nx, "state",
                                                           definite=False))
        terminal = self.q_x if self.q_x_terminal is None else self.q_x_terminal
        return bool(np.any(np.asarray(self.q_x, dtype=float)) or np.any(np.asarray(terminal, dtype=float)))

    def _check_state_options(self) -> None:
        """Options that do not combine: collocation needs lifted states; the condensed QP no slacks."""
        model = self.model
        if isinstance(model, StateSpaceModel) and model.collocation is not None and \
                (self.shooting != "multiple" or self.solver == "dense"):
            raise ParameterError("shooting", self.shooting if self.solver != "dense" else "single (solver='dense')",
                                 "'multiple' with a collocation model (its collocation points are NLP variables)")
        if self.solver == "dense" and not all(_is_default(getattr(self, name), STATE_FIELDS[name])
                                              for name in ("x_min", "x_max", "x_soft_min", "x_soft_max")):
            raise ParameterError("solver", "dense", "'sqp', 'ipopt' or 'rti' with state bounds (the condensed QP "
                                                    "takes input bounds only)")

    def _build(self) -> Solvers:
        extra = {name: getattr(self, name) for name in STATE_FIELDS} if isinstance(self.model, StateSpaceModel) \
            else {}
        pb = build_problem(self.model, N=self.N, q=self.q, w=self.w, u_min=self.u_min, u_max=self.u_max,
                           du_max=self.du_max, multiple=self.shooting == "multiple" and self.solver != "dense",
                           u_scale=self.u_scale, **extra)
        try:
            solvers = Solvers(pb, self.solver, qpsol=self.qpsol, tol=self.tol, options=self.solver_options,
                              warm_start=self.warm_start, ipopt_fallback=self.ipopt_fallback)
        except RuntimeError as exc:
            raise ParameterError("solver_options", self.solver_options,
                                 f"options casadi.nlpsol accepts ({exc})") from None
        # One solve at zero: an option IPOPT rejects only when solving (a bad value, a missing
        # linear solver) fails here instead of at every step.
        try:
            solvers.nlpsol(x0=np.zeros(pb.n_x), p=np.zeros(pb.n_p), lbx=pb.lbx, ubx=pb.ubx, lbg=pb.lbg, ubg=pb.ubg)
            status = solvers.nlpsol.stats().get("return_status")
        except RuntimeError:
            status = None  # an evaluation error of the model at zero is a per-step matter
        if status == "Invalid_Option":
            raise ParameterError("solver_options", self.solver_options, "option values the solver accepts (it "
                                 "returned Invalid_Option; e.g. a linear solver that is not installed)")
        return solvers

    # -- contract ----------------------------------------------------------------------------
    @property
    def horizon(self) -> int:
        return self.N + self.model.delay

    def check_channels(self, ny: int, nu: int) -> None:
        """Refuse a plant whose channels are not the model's.

        Raises
        ------
        ParameterError
            Naming the plant's channels and the model's.
        """
        model = self.model
        if (ny, nu) != (model.n_outputs, model.n_inputs):
            raise ParameterError("plant channels", f"{ny} output(s), {nu} input(s)",
                                 f"the model's channels, {model.n_outputs} output(s) and {model.n_inputs} input(s) "
                                 f"({type(model).__name__}'s n_outputs and n_inputs)")

    def start(self, batch: int, steps: int, ny: int = 1, nu: int = 1) -> LawRun:
        from .run import NMPCRun

        self.check_channels(ny, nu)
        return NMPCRun(self, self._solvers, batch, steps)

    def __getstate__(self):  # the built solvers are not plain data: rebuilt on unpickling
        state = dict(self.__dict__)
        state.pop("_solvers", None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        object.__setattr__(self, "_solvers", self._build())


def _is_default(value: Any, default: Any) -> bool:
    """``value`` is the field's default (a number equal to it, or None for None)."""
    if default is None or value is None:
        return value is default
    return isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool) \
        and float(value) == default


def _bound(name: str, value: Any, n: int, **limits: Any) -> float | tuple:
    """A bound as a number or one number per input (``n``)."""
    checked = per_channel_field(name, value, **limits)
    if isinstance(checked, tuple):
        return tuple(channel_values(name, checked, n, what="input").tolist())
    return checked
