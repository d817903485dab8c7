"""What every optimizer-based law shares: status and fallback codes, per-step records,
and the one clip into the feasible input range.

NMPC, the constrained QP step and DeePC solve an optimization problem each step.
They record, per step and realization, the same four signals so that studies read
them the same way for every such controller:

``solver_status``
    :class:`SolverStatus` (int8);
``solver_iterations``
    iterations of the solve (int32; -1: no solve, or a solver that reports none for
    a batched call, e.g. NMPC's mapped SQP);
``solve_time``
    wall seconds of this realization's solve, its share of a batched solve (float;
    NaN: no solve);
``fallback``
    :class:`Fallback`: what was applied when the solution was not (int8).

Whatever a law applies goes through :func:`clip_to_feasible`, the fallbacks
included: an input that respects ``u_min <= u(t) <= u_max`` and
``|u(t) - u(t-1)| <= du_max`` whenever that set is not empty. A solution that
breaks a bound by more than :data:`BOUND_TOLERANCE` is recorded as
:attr:`Fallback.PROJECTED` (:func:`project`).

A law that takes a cvxpy solver's options checks them when it is made
(:func:`check_solver_options`), so a bad one fails before any run.
"""

from __future__ import annotations

import contextlib
import enum
import io
import logging
import math
import os
import sys
import time
import warnings

import numpy as np

log = logging.getLogger(__name__)

__all__ = ["solve_problem", "check_solver_options", "SolverStatus", "Fallback", "SIGNALS", "BOUND_TOLERANCE",
           "SolverRecords", "feasible_interval", "clip_to_feasible", "project"]

#: The names of the per-step records every optimizer-based law keeps.
SIGNALS = ("solver_status", "solver_iterations", "solve_time", "fallback")

#: A solution breaks a hard bound when it lies further than this (absolute) outside it;
#: within it (a solver's own tolerance) it counts as keeping the bound.
BOUND_TOLERANCE = 1e-6


class SolverStatus(enum.IntEnum):
    """Outcome of one solve, common to every solver (recorded as ``solver_status``)."""

    NOT_SOLVED = 0
    """No solve at this step (before the first computed input, or after a divergence)."""
    OPTIMAL = 1
    """Solved to the solver's tolerances."""
    INACCURATE = 2
    """Solved to a looser tolerance (IPOPT's acceptable level, cvxpy's optimal_inaccurate)."""
    INFEASIBLE = 3
    """The problem has no solution the solver could find (or it is proved infeasible)."""
    ITERATION_LIMIT = 4
    """The iteration or time limit was reached first."""
    NUMERICAL_ERROR = 5
    """The solver failed (an evaluation error, a failed step, invalid numbers)."""
    SKIPPED = 6
    """The data were not finite: nothing was solved."""
    OTHER = 7
    """Any other outcome the solver reported."""

    @property
    def solved(self) -> bool:
        """True for :attr:`OPTIMAL` and :attr:`INACCURATE`."""
        return self in (SolverStatus.OPTIMAL, SolverStatus.INACCURATE)


class Fallback(enum.IntEnum):
    """What a law applied at a step (recorded as ``fallback``)."""

    NONE = 0
    """The solution's first input, as it is."""
    PROJECTED = 1
    """The solution's first input broke a hard bound by more than the tolerance and was clipped."""
    PLAN = 2
    """The solve failed: the next input of the last successful plan, clipped."""
    LAW = 3
    """The solve failed: a simpler law's input (e.g. law (22)), clipped."""
    HOLD = 4
    """The solve failed or was skipped: ``u(t-1)``, clipped into the bounds."""


class SolverRecords:
    """The four per-step records of :data:`SIGNALS` over one batch, time-major ``(steps + 1, B)``.

    Steps without a solve keep :attr:`SolverStatus.NOT_SOLVED`, -1 iterations, a NaN
    time and fallback :attr:`Fallback.NONE`.
    """

    def __init__(self, batch: int, steps: int):
        shape = (steps + 1, batch)
        self.status = np.full(shape, SolverStatus.NOT_SOLVED, dtype=np.int8)
        self.iterations = np.full(shape, -1, dtype=np.int32)
        self.solve_time = np.full(shape, np.nan)
        self.fallback = np.full(shape, Fallback.NONE, dtype=np.int8)

    def signals(self) -> dict[str, np.ndarray]:
        """The records by their signal names (:data:`SIGNALS`)."""
        return dict(zip(SIGNALS, (self.status, self.iterations, self.solve_time, self.fallback)))


def feasible_interval(u_prev, u_min: float, u_max: float, du_max: float) -> tuple[np.ndarray, np.ndarray]:
    """The inputs ``u(t)`` the hard bounds allow:
    ``[max(u_min, u_prev - du_max), min(u_max, u_prev + du_max)]``.

    Empty (low > high) only when ``u_prev`` lies further than ``du_max`` outside
    ``[u_min, u_max]``.
    """
    return np.maximum(u_min, u_prev - du_max), np.minimum(u_max, u_prev + du_max)


def clip_to_feasible(u, u_prev, u_min: float, u_max: float, du_max: float) -> np.ndarray:
    """``u`` clipped into the feasible interval of :func:`feasible_interval`.

    When the interval is empty the absolute bounds win (the actuator's range is
    physical): ``u`` is clipped into ``[u_min, u_max]`` and breaks the ``du_max``
    bound, which a study's constraint metrics then count as a violation. Works on
    scalars and on arrays (one entry per realization).
    """
    low, high = feasible_interval(u_prev, u_min, u_max, du_max)
    return np.where(low <= high, np.clip(u, low, np.maximum(low, high)), np.clip(u, u_min, u_max))


def project(u, u_prev, u_min: float, u_max: float, du_max: float, *,
            clip_always: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A solution's input as applied, and where it had to be projected.

    Returns ``(applied, projected)``: ``projected`` (bool, per entry) marks the inputs
    that break the feasible interval of :func:`feasible_interval` by more than
    :data:`BOUND_TOLERANCE`; they are applied clipped (:func:`clip_to_feasible`).
    The others are applied as they are, or, with ``clip_always``, clipped too (which
    moves them by at most the tolerance: an interior-point solver's bound relaxation).
    Where the interval is empty every input counts as projected.
    """
    u = np.asarray(u, dtype=float)
    low, high = feasible_interval(u_prev, u_min, u_max, du_max)
    projected = ~((low - BOUND_TOLERANCE <= u) & (u <= high + BOUND_TOLERANCE))
    if clip_always or projected.any():
        clipped = clip_to_feasible(u, u_prev, u_min, u_max, du_max)
        applied = clipped if clip_always else np.where(projected, clipped, u)
    else:
        applied = u
    return applied, projected


def solve_problem(problem, solver: str, options) -> tuple[str, object, float, int, float]:
    """One quiet, warm-started DPP solve of a cvxpy problem that never raises on a solver failure.

    Parameters
    ----------
    problem : cvxpy.Problem
        The problem, its Parameters already set.
    solver : str
        The cvxpy solver name.
    options : mapping
        The solver's options.

    Returns
    -------
    status : str
        cvxpy's status, or ``"solver_error"`` when the solver raised.
    stats : cvxpy.problems.problem.SolverStats or None
        The solve's statistics (``None`` when the solver raised: cvxpy's would still be
        the previous solve's).
    wall_time : float
        Wall seconds of the solve call.
    iterations : int
        The solver's iterations, -1 if unknown.
    compile_time : float
        cvxpy's parameter application, s (NaN if unknown).
    """
    import cvxpy as cp

    start = time.perf_counter()
    try:
        with warnings.catch_warnings():  # an inaccurate or limited solve is recorded in the status
            warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
            problem.solve(solver=solver, enforce_dpp=True, warm_start=True, verbose=False, **options)
        status, stats = problem.status, problem.solver_stats
    except cp.error.SolverError as exc:
        log.debug("cvxpy solver %s failed: %s", solver, exc)
        status, stats = "solver_error", None
    wall_time = time.perf_counter() - start
    iterations = stats.num_iters if stats is not None and stats.num_iters is not None else -1
    compile_time = problem.compilation_time if problem.compilation_time is not None else math.nan
    return status, stats, wall_time, int(iterations), float(compile_time)


#: Option sets already accepted by a trial solve, by solver (a grid rebuilds the same law often).
_ACCEPTED_OPTIONS: set = set()


def check_solver_options(solver: str, options, defaults=None, *, name: str = "solver_options") -> None:
    """Refuse options the cvxpy solver does not accept, before any run.

    The options (over ``defaults``) go to one solve of a two-variable QP with the same
    call as :func:`solve_problem`: cvxpy and the solver then judge every name and value
    as they will at run time, where a bad one would raise from inside the solver (or,
    for OSQP, fail every step). Nothing is checked for empty ``options`` (the
    defaults are the toolbox's own); an accepted set is remembered.

    Raises
    ------
    ParameterError
        Naming ``name``, the options, the solver's reason and, for an unknown name,
        the names the solver accepts.
    """
    from ..errors import ParameterError

    if not options:
        return
    merged = dict(defaults or {}) | dict(options)
    try:
        key = (solver, tuple(sorted(merged.items())))
        hash(key)
    except TypeError:
        key = None
    if key is not None and key in _ACCEPTED_OPTIONS:
        return
    names = _option_names(solver)
    unknown = sorted(k for k in options if k not in names) if names else []
    if unknown:
        raise ParameterError(name, dict(options), f"option names the cvxpy solver {solver} accepts; unknown: "
                                                  f"{', '.join(unknown)}; allowed: {', '.join(sorted(names))}")
    import cvxpy as cp

    x = cp.Variable(2)
    trial = cp.Problem(cp.Minimize(cp.sum_squares(x - 1.0)), [x <= 2.0, x >= -2.0])
    with _solver_output() as output:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                trial.solve(solver=solver, enforce_dpp=True, warm_start=True, verbose=False, **merged)
            reason = None
        except Exception as exc:  # the solver's own exception types differ: anything it raises is a refusal
            reason = f"{type(exc).__name__}: {exc}"
    if reason is not None:
        said = " ".join(line.strip() for line in output() if line.strip())
        raise ParameterError(name, dict(options), f"options the cvxpy solver {solver} accepts; it refused them "
                                                  f"({reason}{'; ' + said if said else ''})")
    if key is not None:
        _ACCEPTED_OPTIONS.add(key)


def _option_names(solver: str) -> set[str] | None:
    """The option names a solver accepts, where its Python interface lists them (else ``None``)."""
    # cvxpy's own keyword arguments that a solver's options may hold
    extra = {"use_quad_obj", "accept_unknown"}
    try:
        if solver == "CLARABEL":
            import clarabel

            settings = clarabel.DefaultSettings()
            return {n for n in dir(settings) if not n.startswith("_") and not callable(getattr(settings, n))
                    and n != "verbose"} | extra
    except Exception:  # pragma: no cover - an interface without the listing: the trial solve decides
        return None
    return None


@contextlib.contextmanager
def _solver_output():
    """Capture what a solver prints while it runs (OSQP explains a refused setting only
    there), through Python's streams and the process's descriptors 1 and 2 alike;
    yields a function returning the lines."""
    import tempfile  # only when solver options are checked: it pulls in shutil, bz2, lzma, random

    lines: list[str] = []
    text = io.StringIO()
    try:
        saved = [(fd, os.dup(fd)) for fd in (1, 2)]
    except OSError:  # pragma: no cover - no such descriptors (an embedded interpreter)
        saved = []
    with tempfile.TemporaryFile(mode="w+b") as sink:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        for fd, _ in saved:
            os.dup2(sink.fileno(), fd)
        try:
            with contextlib.redirect_stdout(text), contextlib.redirect_stderr(text):
                yield lambda: lines
        finally:
            _flush_c_streams()  # C stdio buffers a pipe or file: flushed now, it lands in the sink
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)
            sink.seek(0)
            lines.extend(text.getvalue().splitlines())
            lines.extend(sink.read().decode(errors="replace").splitlines())


def _flush_c_streams() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except Exception:  # pragma: no cover - no C library to ask (the lines are then lost or printed)
        pass
