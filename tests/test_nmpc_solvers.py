"""NMPC's solver layer: the mapped solve against one call per realization, silence, the status map."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import toolbox
from toolbox.controllers import NMPC
from toolbox.controllers.nmpc_solver import status_of
from toolbox.controllers.optimizer import SolverStatus

BOUNDS = dict(u_min=-4.0, u_max=4.0, du_max=1.0)


@pytest.fixture(scope="module")
def attacked():
    return dataclasses.replace(toolbox.scenarios.paper(disturbance=True), steps=60)


@pytest.mark.parametrize("options", [{}, {"max_iter": 2}], ids=["converged", "rescued"])
def test_the_mapped_sqp_solve_is_one_call_per_realization_bit_for_bit(attacked, options):
    """batch="map" calls one mapped Function (sqpmethod plus the toolbox's own success test);
    batch="loop" calls sqpmethod per realization through its buffer and reads its statistics.
    The same start points and parameters must give the same plans, bit for bit; with two
    iterations the solves fail alike and the IPOPT rescues are the same."""
    runs = [toolbox.simulate(attacked, NMPC.oracle(N=5, batch=batch, solver_options=options, **BOUNDS),
                             seeds=[0, 1]) for batch in ("map", "loop")]
    mapped, looped = runs
    np.testing.assert_array_equal(mapped.u, looped.u)
    for name in ("solver_status", "fallback", "solver_method"):
        np.testing.assert_array_equal(mapped.signals[name], looped.signals[name])
    rescued = (mapped.signals["solver_method"] == 1).sum()
    assert (rescued > 0) == bool(options)


@pytest.mark.parametrize("kw", [dict(solver="sqp"), dict(solver="sqp", batch="loop"), dict(solver="ipopt"),
                                dict(solver="rti"), dict(solver="sqp", solver_options={"max_iter": 1})],
                         ids=["sqp", "sqp-loop", "ipopt", "rti", "ipopt-rescue"])
def test_solving_prints_nothing(capfd, kw):
    """No solver writes to stdout or stderr: not IPOPT's banner, not the timings CasADi prints
    unless told not to."""
    sc = dataclasses.replace(toolbox.scenarios.paper(), steps=12)
    capfd.readouterr()
    toolbox.simulate(sc, NMPC.oracle(N=4, **BOUNDS, **kw), seeds=[0, 1])
    out, err = capfd.readouterr()
    assert out == "" and err == ""


@pytest.mark.parametrize("stats, status", [
    ({"return_status": "Solve_Succeeded", "success": True}, SolverStatus.OPTIMAL),
    ({"return_status": "Solved_To_Acceptable_Level", "success": True}, SolverStatus.INACCURATE),
    ({"return_status": "Maximum_Iterations_Exceeded", "success": False}, SolverStatus.ITERATION_LIMIT),
    ({"return_status": "Infeasible_Problem_Detected"}, SolverStatus.INFEASIBLE),
    ({"return_status": "Invalid_Number_Detected", "success": False}, SolverStatus.NUMERICAL_ERROR),
    # sqpmethod and other plugins have their own strings: their success flag decides.
    ({"return_status": "SUCCESS", "success": True}, SolverStatus.OPTIMAL),
    ({"return_status": "Maximum_Iterations_Exceeded", "success": True}, SolverStatus.OPTIMAL),
    ({"return_status": "Search_Direction_Becomes_Too_Small", "success": False}, SolverStatus.NUMERICAL_ERROR),
    ({"return_status": "some_new_status", "success": False}, SolverStatus.OTHER),
    ({"return_status": "some_new_status"}, SolverStatus.OTHER),
    ({}, SolverStatus.OTHER),
])
def test_the_solver_status_map(stats, status):
    assert status_of(stats) is status
