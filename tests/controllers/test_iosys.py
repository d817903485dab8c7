"""Controller.to_iosys: a law as a python-control NonlinearIOSystem, closed with control.interconnect.

The closed loop of python-control (the LTI plant as a ``control.ss`` system, the law's system,
``control.input_output_response``) must give what :func:`toolbox.simulate` gives on the ideal
network with the same plant (``ControlSystemPlant`` of the same ``control.ss``).

Tolerance: round-off, 1e-12. Both sides run the law's own run code on one realization, and
interconnect's 0/1 connection matrices move values exactly; what differs is the plant's
``A x + B u``: python-control's matrix product against the toolbox's sum of the products in a
fixed order (which keeps a realization's bits independent of its batch), a rounding of an ulp
or two per step. Measured: at most 1.8e-15 over the runs here (values of order 1); the
tolerance leaves more than two orders of magnitude for a stable loop to carry it. Law (22)
with ``Nu = 1`` on a sinusoid also sums the ``N`` future references as a difference of prefix
sums, over the whole reference in the loop and over the preview window in the system (about
1e-16 relative per step).
"""


import dataclasses
import math

import control
import numpy as np
import pytest

import toolbox
from toolbox.controllers import (
    FFDLMFAC,
    IMFAPC,
    LQI,
    MFAC,
    NMPC,
    PFDLMFAC,
    PID,
    ConstrainedIMFAPC,
    Controller,
    DeePC,
    Experiment,
    Law,
    LawRun,
)
from toolbox.controllers.iosys import reference_preview
from toolbox.errors import ParameterError
from toolbox.plants import ControlSystemPlant, Sinusoid, SquareWave

#: Round-off of the plant's matrix product, carried by a stable loop (see the module docs).
TOL = 1e-12


def _agree(actual, desired):
    np.testing.assert_allclose(actual, desired, rtol=TOL, atol=TOL)


# Two states, strictly proper (the toolbox's plant puts u(t) into y(t+1); with D = 0 python-control's
# y[k] = C x[k] is the same convention), poles 0.6 and 0.5.
PLANT = control.ss([[0.6, 0.2], [0.0, 0.5]], [[0.0], [1.0]], [[1.0, 0.5]], [[0.0]], dt=1, inputs="u", outputs="y",
                   name="plant")
SQUARE = SquareWave(1.0, 50.0)  # values ±1: every partial sum is exact
SINE = Sinusoid(0.7, 60.0, 0.3, 0.1)


def scenario(reference=SQUARE, steps=150, first_step=5, plant=PLANT):
    return toolbox.scenarios.ideal(toolbox.Scenario(ControlSystemPlant(plant), reference, steps=steps,
                                                    first_step=first_step))


def closed_loop(sc, controller, plant=PLANT):
    """``(y, u)`` of the python-control closed loop over the scenario's steps."""
    N = controller.horizon
    law = controller.to_iosys(plant.dt, first_step=sc.first_step, name="ctrl")
    refs = [f"y_star[{j}]" for j in range(N + 1)]
    loop = control.interconnect([plant, law], inplist=[f"ctrl.{r}" for r in refs], inputs=refs,
                                outlist=["plant.y", "ctrl.u"], outputs=["y", "u"])
    T = sc.plant.sample_time * np.arange(sc.steps + 1)
    U = reference_preview(sc.reference.values(sc.steps + N + 1), N)
    r = control.input_output_response(loop, T, U)
    return r.outputs[0], r.outputs[1]


CONTROLLERS = {
    "MFAC": lambda: MFAC.paper(),
    "IMFAPC Nu=1": lambda: IMFAPC.paper(),
    "IMFAPC Nu=2": lambda: IMFAPC.paper(Nu=2),
    "IMFAPC robust (stale options)": lambda: IMFAPC.robust(),
    "IMFAPC rate-bounded": lambda: IMFAPC.paper(du_max=0.05, u_min=-1.5, u_max=1.5),
    "PFDLMFAC": lambda: PFDLMFAC.paper(),
    "FFDLMFAC": lambda: FFDLMFAC.paper(),
    "PID": lambda: PID(model=PLANT),
    "LQI": lambda: LQI(model=PLANT),
}


@pytest.mark.parametrize("name", CONTROLLERS)
def test_interconnect_equals_simulate_to_round_off(name):
    ctl = CONTROLLERS[name]()
    sc = scenario()
    res = toolbox.simulate(sc, ctl, seeds=1)
    y, u = closed_loop(sc, ctl)
    assert np.abs(res.y[0]).max() > 0.5  # the loop tracks: not a trivially zero run
    _agree(y, res.y[0])
    _agree(u, res.u[0])


@pytest.mark.parametrize("name", CONTROLLERS)
def test_on_a_sinusoid_too(name):
    ctl = CONTROLLERS[name]()
    sc = scenario(SINE)
    res = toolbox.simulate(sc, ctl, seeds=1)
    y, u = closed_loop(sc, ctl)
    _agree(y, res.y[0])
    _agree(u, res.u[0])


def test_the_optimizer_laws_too():
    # One seed: the toolbox stacks a batch's QPs in one problem, whose stopping test is joint.
    plant = ControlSystemPlant(PLANT)
    for ctl in (ConstrainedIMFAPC.paper(u_min=-2.0, u_max=2.0, du_max=0.5),
                DeePC(data=Experiment(plant=plant, signal="prbs", length=300, seed=1), T_ini=4, N=8)):
        sc = scenario(steps=60)
        res = toolbox.simulate(sc, ctl, seeds=1)
        y, u = closed_loop(sc, ctl)
        _agree(y, res.y[0])
        _agree(u, res.u[0])


@pytest.mark.parametrize("first_step", [2, 9])
def test_the_law_acts_from_first_step_with_u_zero_before(first_step):
    sc = scenario(first_step=first_step, steps=60)
    res = toolbox.simulate(sc, IMFAPC.paper(Nu=2), seeds=1)
    y, u = closed_loop(sc, IMFAPC.paper(Nu=2))
    assert (u[:first_step] == 0).all() and u[first_step] != 0
    _agree(u, res.u[0])
    _agree(y, res.y[0])


def test_a_sample_time_other_than_1():
    plant = control.ss(PLANT.A, PLANT.B, PLANT.C, PLANT.D, dt=0.25, inputs="u", outputs="y", name="plant")
    sc = scenario(steps=80, plant=plant)
    res = toolbox.simulate(sc, MFAC.paper(), seeds=1)
    y, u = closed_loop(sc, MFAC.paper(), plant=plant)
    _agree(y, res.y[0])
    _agree(u, res.u[0])
    assert MFAC.paper().to_iosys(0.25).dt == 0.25


def test_open_loop_replay_of_a_simulated_run_gives_its_inputs():
    # The system alone, fed the measured outputs: it computes the inputs the loop applied.
    sc = scenario(SINE, steps=100)
    ctl = PFDLMFAC.paper()
    res = toolbox.simulate(sc, ctl, seeds=1)
    U = np.vstack([res.y[0], reference_preview(sc.reference.values(sc.steps + 2), 1)])
    r = control.input_output_response(ctl.to_iosys(1, first_step=sc.first_step), np.arange(sc.steps + 1), U)
    np.testing.assert_array_equal(r.outputs[0], res.u[0])


def test_signals_state_and_purity():
    sys = IMFAPC.paper(Nu=2).to_iosys(1, first_step=2)
    assert sys.input_labels == ["y"] + [f"y_star[{j}]" for j in range(6)]
    assert sys.output_labels == ["u"] and sys.isdtime(strict=True) and sys.name == "IMFAPC"
    labels = sys.state_labels
    assert labels[0] == "k" and "u(k-1)" in labels and "y_hat(k-2)" in labels and "estimator.phi" in labels
    assert "predictor.theta[2]" in labels and "predictor.history[0]" in labels
    assert "last_fresh.y" not in labels  # no stale-data option: no memory of the last fresh step
    x = np.zeros(sys.nstates)
    x1 = sys.dynamics(0, x, np.ones(7))  # the zero state starts the law: its initial state is written
    assert x1[0] == 1 and x1[labels.index("estimator.phi")] == 1.5
    np.testing.assert_array_equal(x1[labels.index("predictor.theta[0]"):labels.index("predictor.theta[2]") + 1],
                                  [0.3, 0.3, 0.3])
    x2 = sys.dynamics(1, x1, np.array([0.2, 1.0, 1, 1, 1, 1, 1]))
    before = x2.copy()
    first = sys.output(2, x2, np.array([0.3, 1.0, 1, 1, 1, 1, 1]))
    sys.output(2, x2, np.array([-4.0, 2.0, 0, 0, 0, 0, 0]))  # another input in between (interconnect does so)
    assert sys.output(2, x2, np.array([0.3, 1.0, 1, 1, 1, 1, 1])) == first
    np.testing.assert_array_equal(x2, before)
    assert first != 0 and sys.output(1, x1, np.ones(7)) == 0  # acts from k = first_step = 2


def test_name_and_bad_arguments():
    assert PID(model=PLANT).to_iosys(name="pid").name == "pid"
    with pytest.raises(ParameterError, match="dt"):
        MFAC.paper().to_iosys(0)
    with pytest.raises(ParameterError, match="first_step"):
        MFAC.paper().to_iosys(1, first_step=1)


def test_reference_preview_rows_are_the_shifted_reference():
    values = np.arange(10.0)
    np.testing.assert_array_equal(reference_preview(values, 2), [np.arange(8.0), np.arange(1.0, 9), np.arange(2.0, 10)])
    with pytest.raises(ParameterError, match="values"):
        reference_preview(np.arange(2.0), 2)


def test_nmpc_says_what_is_missing():
    with pytest.raises(NotImplementedError, match="warm start.*absolute time"):
        NMPC.nominal(N=3).to_iosys()


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Gain(Law):
    """A proportional law of a test.

    Parameters
    ----------
    k : float
        The gain.
    """

    k: float = 0.5

    def start(self, batch, steps):
        return _GainRun(self.k)


class _GainRun(LawRun):
    def __init__(self, k):
        self.k = k

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        return self.k * (y_star[t + 1] - y_hat[t])


@dataclasses.dataclass(frozen=True, kw_only=True)
class _DeclaredGain(_Gain):
    """The same law, with its lookback declared.

    Parameters
    ----------
    k : float
        The gain.
    """

    @property
    def lookback(self):
        return 0


def test_a_law_of_ones_own_needs_lookback_and_carried():
    with pytest.raises(NotImplementedError, match="lookback"):
        Controller(law=_Gain()).to_iosys()
    with pytest.raises(NotImplementedError, match="carried"):
        Controller(law=_DeclaredGain()).to_iosys()
    _GainRun.carried = ()  # no state of its own: declared empty
    try:
        sc = scenario(SINE, steps=40)
        ctl = Controller(law=_DeclaredGain())
        res = toolbox.simulate(sc, ctl, seeds=1)
        y, u = closed_loop(sc, ctl)
        _agree(u, res.u[0])
        assert not math.isnan(y[-1])
    finally:
        del _GainRun.carried
