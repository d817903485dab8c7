"""The ODE plant's integration error on the benchmark plants at their default substeps,
against a tight adaptive reference, one sample and a closed-loop study's length; and the
plant's step computing the same bits as RK4 on its checked derivative.

The bound is derived, not tuned: RK4's global error over a fixed span is ``C h^4 +
O(h^5)``, so with ``n`` and ``2 n`` substeps the errors are ``e_n`` and ``e_n / 16``, and
the plant's own two runs estimate ``e_n`` without the reference (Richardson):
``e_n = (16 / 15) |y_n - y_2n|`` up to the ``O(h^5)`` term. The tests check the measured
error against that estimate within 25 % (the ``O(h)`` relative correction; measured
0.1 % here) and the ratio ``e_n / e_2n`` against 16 within 11 ... 23. The errors are
truncation errors, 100 times the reference's (DOP853 at ``rtol = 1e-13``, which agrees
with Radau at ``rtol = 1e-12`` to 1e-14 of each state's scale), so they are the same on
every machine up to round-off; the figures the docs state (``docs/extending.md``, ODE
plants) are checked as upper bounds, each the next 1 or 5 times a power of ten at least
20 % above the measured value.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from toolbox.plants import CSTR, ODEPlant, QuadrupleTank
from toolbox.plants.ode import rk4_step


def _reference(plant, inputs):
    """The states after each held input, from solve_ivp (DOP853, rtol = 1e-13)."""
    x, out = np.asarray(plant.x0, dtype=float), []
    for u in inputs:
        def held(t, s, u=u):
            return np.asarray(plant.rhs(list(s), list(u), plant.params, np), dtype=float)

        x = solve_ivp(held, (0.0, plant.dt), x, method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]
        out.append(x)
    return np.array(out)


def _states(plant, inputs):
    """The plant's states after each sample, stepped as the loop steps it (one realization)."""
    run = plant.start(1)
    u = np.zeros((len(inputs) + 2, 1, plant.nu))
    u[1:-1, 0] = inputs
    out = np.empty((len(inputs), plant.nx))
    for t in range(1, len(inputs) + 1):
        run.step(t, None, u)
        out[t - 1] = run.x[:, 0]
    return out


def _inputs(base, steps, seed):
    """Piecewise-constant inputs within 20 % of the operating point, a new level every 10 samples
    (a closed loop's moves, without a controller in the way)."""
    levels = np.asarray(base) * (1.0 + 0.2 * np.random.default_rng(seed).uniform(-1.0, 1.0, (steps // 10, 2)))
    return np.repeat(levels, 10, axis=0)


# (plant, inputs, documented bound of one sample, of the whole run): the scenario presets' lengths,
# 600 samples of 1 s (quadruple tank) and 100 of 0.005 h (CSTR). Measured: 1.1e-12 and 2.6e-11
# (quadruple tank, 4 substeps), 4.1e-9 and 4.8e-9 (CSTR, 10 substeps), relative to each state's
# largest magnitude over the run.
CASES = {
    "quadruple tank": (QuadrupleTank(), _inputs((3.0, 3.0), 600, 0), 5e-12, 5e-11),
    "CSTR": (CSTR(), _inputs((18.8, -4500.0), 100, 1), 5e-9, 1e-8),
}


@pytest.fixture(scope="module", params=list(CASES))
def errors(request):
    plant, inputs, one_bound, run_bound = CASES[request.param]
    reference = _reference(plant, inputs)
    scale = np.abs(reference).max(axis=0)
    fine = dataclasses.replace(plant, substeps=2 * plant.substeps)
    coarse_x, fine_x = _states(plant, inputs), _states(fine, inputs)
    return dict(coarse=np.abs(coarse_x - reference) / scale, fine=np.abs(fine_x - reference) / scale,
                richardson=(16.0 / 15.0) * np.abs(coarse_x - fine_x) / scale, bounds=(one_bound, run_bound))


def test_the_error_of_one_sample_and_of_a_run_is_within_the_documented_bounds(errors):
    one_bound, run_bound = errors["bounds"]
    assert errors["coarse"][0].max() < one_bound
    assert errors["coarse"].max() < run_bound


def test_the_error_is_the_fourth_order_estimate_of_the_plant_s_own_two_runs(errors):
    for span in (slice(0, 1), slice(None)):  # one sample, the whole run
        measured, estimate = errors["coarse"][span].max(), errors["richardson"][span].max()
        assert 0.8 < measured / estimate < 1.25
        assert 11.0 < measured / errors["fine"][span].max() < 23.0  # halving h divides it by about 16


@pytest.mark.parametrize("plant, base", [
    (QuadrupleTank(), (3.0, 3.0)),
    (QuadrupleTank(operating_point="non_minimum_phase"), (3.15, 3.15)),
    (CSTR(), (18.8, -4500.0)),
    (ODEPlant(rhs=lambda x, u, p, xp: [x[1], 1.0 + u], output=lambda x, p, xp: x[0], x0=[0.0, 0.0], dt=1.0,
              substeps=3), 1.0),
], ids=["quadruple tank", "non-minimum phase", "CSTR", "constant component"])
def test_the_step_is_rk4_on_the_checked_derivative_bit_for_bit(plant, base):
    """The run takes an (nx, B) float derivative as it is and calls rhs with inputs made once
    a sample; that is the same arithmetic as RK4 on :meth:`ODEPlant.derivative` (every result
    checked and broadcast), so the trajectories are equal to the bit."""
    batch, steps = 5, 30
    shape = (steps + 2, batch) if plant.nu == 1 else (steps + 2, batch, plant.nu)
    u = np.asarray(base) * (1.0 + 0.2 * np.random.default_rng(7).standard_normal(shape))
    run = plant.start(batch)
    x = np.tile(np.asarray(plant.x0).reshape(-1, 1), (1, batch))
    h = plant.dt / plant.substeps
    for t in range(1, steps + 1):
        y = run.step(t, None, u)
        x = rk4_step(lambda _, s, u_t=u[t]: plant.derivative(s, u_t), x, h, plant.substeps)
        np.testing.assert_array_equal(run.x, x)
        np.testing.assert_array_equal(y, plant.measure(x))


def test_results_of_a_process_plant_report_time_in_its_unit():
    """The CSTR's time unit is the hour: t = k 0.005 in the results, their tables and datasets,
    and the time integrals of the metrics are sums times 0.005 (ITAE weighs by t = k dt)."""
    import toolbox
    from toolbox.controllers import MFAC

    scenario = dataclasses.replace(toolbox.scenarios.cstr(), steps=20)
    res = toolbox.simulate(scenario, MFAC(eta=0.5, mu=1.0, lam=1.0, rho=0.1, phi0=0.2, eps=1e-5), seeds=[0, 1])
    assert res.dt == 0.005 and res.metadata["sample_time"] == 0.005
    np.testing.assert_array_equal(res.t, 0.005 * np.arange(21))
    np.testing.assert_array_equal(res.to_dataframe()["time"].to_numpy()[:21], res.t)
    np.testing.assert_array_equal(res.to_xarray()["time"].to_numpy(), res.t)
    row = res.metrics().query("channel == '0'").iloc[0]
    e = np.abs(res.y_star[0, 1:, 0] - res.y[0, 1:, 0])
    np.testing.assert_allclose([row["iae"], row["itae"]], [0.005 * e.sum(), 0.005 * (res.t[1:] * e).sum()],
                               rtol=1e-12)


@pytest.mark.parametrize("plant", [QuadrupleTank(), QuadrupleTank(operating_point="non_minimum_phase"), CSTR()],
                         ids=["quadruple tank", "non-minimum phase", "CSTR"])
def test_each_realization_of_a_process_plant_is_the_same_bits_in_any_batch(plant):
    import toolbox

    toolbox.check_plant(plant, batch=4, steps=20)  # rtol = 0: a row of the batch equals the row run alone
