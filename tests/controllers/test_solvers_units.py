"""Direct unit tests of the solver-option check: the names a solver lists, the trial solve,
the remembered option sets, and the capture of what a solver prints."""

from __future__ import annotations

import ctypes
import os
import re
import sys
import warnings

import numpy as np
import pytest

from toolbox.controllers import solvers
from toolbox.controllers.solvers import _option_names, _solver_output, check_solver_options
from toolbox.errors import ParameterError


@pytest.fixture
def fresh(monkeypatch):
    """No option set remembered from an earlier test: every call below is judged anew."""
    accepted = set()
    monkeypatch.setattr(solvers, "_ACCEPTED_OPTIONS", accepted)
    return accepted


def test_clarabel_lists_its_settings_without_verbose_and_with_cvxpys_own_keywords():
    """Clarabel's names are its settings' public attributes (no ``_`` name, no method), less
    ``verbose`` (the solve call sets it), plus cvxpy's ``use_quad_obj`` and ``accept_unknown``;
    a solver whose interface lists nothing gives ``None`` (the trial solve decides)."""
    import clarabel

    names = _option_names("CLARABEL")
    settings = clarabel.DefaultSettings()
    assert {"max_iter", "tol_feas", "time_limit", "use_quad_obj", "accept_unknown"} <= names
    assert "verbose" not in names and hasattr(settings, "verbose")
    assert not any(n.startswith("_") for n in names)
    assert not any(callable(getattr(settings, n)) for n in names if hasattr(settings, n))
    assert names == {n for n in dir(settings) if not n.startswith("_") and not callable(getattr(settings, n))} \
        - {"verbose"} | {"use_quad_obj", "accept_unknown"}
    assert _option_names("OSQP") is None and _option_names("SCS") is None


def test_unknown_names_are_refused_sorted_with_every_allowed_name(fresh):
    """Two unknown names are listed sorted, then every allowed name sorted, joined by ``, ``;
    ``verbose`` is unknown to Clarabel here; nothing is remembered."""
    allowed = ", ".join(sorted(_option_names("CLARABEL")))
    message = (f"invalid qp_options={{'nope': 1, 'abc': 2}}: expected option names the cvxpy solver CLARABEL "
               f"accepts; unknown: abc, nope; allowed: {allowed}")
    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        check_solver_options("CLARABEL", {"nope": 1, "abc": 2}, name="qp_options")
    with pytest.raises(ParameterError, match=re.escape("unknown: verbose; allowed: accept_unknown, ")):
        check_solver_options("CLARABEL", {"verbose": True})
    assert fresh == set()


def test_only_the_options_are_checked_by_name_not_the_defaults(fresh):
    """The name check reads the options alone: a default Clarabel does not list is not
    named unknown (the trial solve, which gets the defaults too, then refuses it)."""
    with pytest.raises(ParameterError) as err:
        check_solver_options("CLARABEL", {"max_iter": 5}, {"eps_abs": 1e-8})
    assert "unknown" not in str(err.value)
    assert str(err.value) == ("invalid solver_options={'max_iter': 5}: expected options the cvxpy solver CLARABEL "
                              "accepts; it refused them (TypeError: Clarabel: unrecognized solver setting "
                              "'eps_abs'.)")


def test_a_refusal_without_solver_output_ends_with_the_exception(fresh):
    """Clarabel refuses ``max_iter=-1`` by a Python exception and prints nothing: the reason
    is the exception's type and text alone, no ``; `` after it."""
    with pytest.raises(ParameterError) as err:
        check_solver_options("CLARABEL", {"max_iter": -1})
    assert str(err.value) == ("invalid solver_options={'max_iter': -1}: expected options the cvxpy solver CLARABEL "
                              "accepts; it refused them (OverflowError: out of range integral type conversion "
                              "attempted)")


def test_what_the_solver_prints_is_joined_into_the_reason_line_by_line(fresh):
    """OSQP says why on its own stdout (two lines): they follow the exception, stripped and
    joined by single spaces."""
    with pytest.raises(ParameterError) as err:
        check_solver_options("OSQP", {"max_iter": 0})
    assert re.fullmatch(
        r"invalid solver_options=\{'max_iter': 0\}: expected options the cvxpy solver OSQP accepts; it refused "
        r"them \(SolverError: [^;]*; ERROR in validate_settings: max_iter must be positive ERROR in osqp_setup: "
        r"[^()]*\)", str(err.value)), str(err.value)


def test_an_inaccurate_trial_solve_accepts_the_options_without_a_warning(fresh):
    """``max_iter=1`` stops OSQP before it converges (cvxpy warns *Solution may be
    inaccurate*): the options are still accepted, the warning hidden even when warnings
    are errors, and the set remembered under the solver and the merged options."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_solver_options("OSQP", {"max_iter": 1}, {"eps_abs": 1e-3})
    assert fresh == {("OSQP", (("eps_abs", 1e-3), ("max_iter", 1)))}


def test_a_remembered_set_is_not_solved_again(fresh, monkeypatch):
    """An accepted set is remembered: the second call with the same options and defaults
    makes no trial problem; other options do."""
    import cvxpy as cp

    check_solver_options("OSQP", {"eps_abs": 1e-5})
    made = []
    real = cp.Problem

    def counting(*args, **kw):
        made.append(1)
        return real(*args, **kw)

    monkeypatch.setattr(cp, "Problem", counting)
    check_solver_options("OSQP", {"eps_abs": 1e-5})
    assert made == []
    check_solver_options("OSQP", {"eps_abs": 1e-5}, {"max_iter": 50})
    assert made == [1]
    assert len(fresh) == 2


def test_options_that_cannot_be_hashed_are_judged_and_not_remembered(fresh):
    """A value that cannot be hashed (a list) leaves nothing to remember: the trial solve
    still judges it (OSQP refuses a list where it wants a number)."""
    with pytest.raises(ParameterError, match=re.escape("invalid solver_options={'eps_abs': [1e-05]}")):
        check_solver_options("OSQP", {"eps_abs": [1e-5]})
    assert fresh == set()


def test_the_capture_takes_python_prints_descriptor_writes_and_c_stdio(capfd):
    """Inside the capture, Python's ``print`` (to stdout and stderr), a write to descriptor
    1 or 2 and C's buffered ``printf`` all land in the lines, in that order of sources (the
    Python text first), and none reaches the terminal; the descriptors work again after."""
    libc = ctypes.CDLL(None)
    with _solver_output() as output:
        print("from python")
        print("from python stderr", file=sys.stderr)
        os.write(1, b"from fd 1\n")
        os.write(2, b"from fd 2\n")
        libc.printf(b"from printf\n")
    lines = output()
    assert lines[:2] == ["from python", "from python stderr"]
    assert sorted(lines[2:]) == ["from fd 1", "from fd 2", "from printf"]
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    os.write(1, b"after\n")
    assert capfd.readouterr().out == "after\n"


class _Problem:
    """What solve_problem reads of a cvxpy problem, with the solve's outcome set by hand."""

    def __init__(self, *, raises=None, status="optimal", num_iters=7, compilation_time=0.25, warn=()):
        import types

        self.raises, self.warn, self.calls = raises, warn, []
        self.status, self.compilation_time = None, compilation_time
        self._status = status
        self.solver_stats = None
        self._stats = types.SimpleNamespace(num_iters=num_iters)

    def solve(self, **kw):
        self.calls.append(kw)
        for message, category in self.warn:
            warnings.warn(message, category, stacklevel=2)
        if self.raises is not None:
            raise self.raises
        self.status, self.solver_stats = self._status, self._stats


def test_solve_problem_hands_the_solver_its_options_and_reads_the_outcome():
    """One call: the solver, DPP enforced, warm start, quiet, then the options; the status,
    statistics, iterations (an int) and cvxpy's compile time (a float) come back."""
    problem = _Problem(num_iters=7, compilation_time=0.25)
    status, stats, wall, iterations, compile_time = solvers.solve_problem(problem, "OSQP", {"eps_abs": 1e-5})
    assert problem.calls == [dict(solver="OSQP", enforce_dpp=True, warm_start=True, verbose=False, eps_abs=1e-5)]
    assert status == "optimal" and stats is problem._stats and wall >= 0.0
    assert iterations == 7 and type(iterations) is int
    assert compile_time == 0.25 and type(compile_time) is float


def test_a_solver_error_is_a_status_without_statistics():
    """A cvxpy SolverError is not raised: the status is ``solver_error``, no statistics (the
    problem's would be the previous solve's), iterations -1."""
    import cvxpy as cp

    problem = _Problem(raises=cp.error.SolverError("boom"), compilation_time=None)
    status, stats, wall, iterations, compile_time = solvers.solve_problem(problem, "OSQP", {})
    assert (status, stats, iterations) == ("solver_error", None, -1) and np.isnan(compile_time)


def test_unknown_iterations_are_minus_one():
    """A solver that does not count its iterations (``num_iters`` None) gives -1."""
    _, _, _, iterations, _ = solvers.solve_problem(_Problem(num_iters=None), "OSQP", {})
    assert iterations == -1


def test_only_cvxpys_inaccurate_solution_user_warning_is_hidden():
    """The *Solution may be inaccurate* UserWarning is hidden; the same text as another
    category, and any other UserWarning, pass through."""
    problem = _Problem(warn=[("Solution may be inaccurate. Try another solver.", UserWarning),
                             ("Solution may be inaccurate. Try another solver.", RuntimeWarning),
                             ("another warning", UserWarning)])
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        solvers.solve_problem(problem, "OSQP", {})
    assert [(str(w.message), w.category) for w in seen] == [
        ("Solution may be inaccurate. Try another solver.", RuntimeWarning), ("another warning", UserWarning)]


def test_an_accepted_set_that_cannot_be_hashed_is_not_remembered(fresh):
    """Clarabel accepts ``pardiso_iparm`` as a list: the set is accepted and, having no hash,
    nothing (no placeholder key either) is remembered."""
    check_solver_options("CLARABEL", {"pardiso_iparm": [-1] * 64})
    assert fresh == set()


@pytest.mark.parametrize("name", ["solver", "enforce_dpp", "warm_start", "verbose"])
def test_an_option_that_the_solve_call_sets_itself_is_refused(fresh, name):
    """The trial solve is the run's call (``solver``, ``enforce_dpp``, ``warm_start`` and
    ``verbose`` given by the toolbox): an option of one of those names is refused now, as
    the run's solve would raise on it."""
    with pytest.raises(ParameterError) as err:
        check_solver_options("OSQP", {name: False})
    assert str(err.value) == (
        f"invalid solver_options={{'{name}': False}}: expected options the cvxpy solver OSQP accepts; it refused them "
        f"(TypeError: cvxpy.problems.problem.Problem.solve() got multiple values for keyword argument '{name}')")


def test_a_solver_error_is_logged_at_debug_level_with_the_solver_and_the_reason(caplog):
    """The failure is kept out of the run's output but logged (DEBUG, this module's logger):
    the solver's name and cvxpy's message."""
    import logging

    import cvxpy as cp

    with caplog.at_level(logging.DEBUG, logger="toolbox.controllers.solvers"):
        solvers.solve_problem(_Problem(raises=cp.error.SolverError("boom")), "OSQP", {})
    assert [(r.name, r.levelno, r.getMessage()) for r in caplog.records] == [
        ("toolbox.controllers.solvers", logging.DEBUG, "cvxpy solver OSQP failed: boom")]
