"""check_plant and check_law: the shipped parts pass, and each breach of the per-step
contract is named (one ContractError listing every breach found)."""

from __future__ import annotations

import dataclasses
import warnings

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
    QDDMFAPC,
    ConstrainedIMFAPC,
    Controller,
    DeePC,
    Law,
    LawRun,
)
from toolbox.errors import ContractError
from toolbox.plants import ControlSystemPlant, CubicPlant, HistoryPlant, PaperPlant, Plant, PlantRun


@pytest.mark.parametrize("plant", [PaperPlant(), PaperPlant(switch_time=5), CubicPlant(),
                                   ControlSystemPlant(control.tf([0.5], [1, -0.8], dt=True)),
                                   ControlSystemPlant(control.ss([[0.5, 0.1], [0.0, 0.3]], [[1.0], [0.5]], [[1.0, 0.0]],
                                                                 [[0.0]], dt=True), x0=[0.2, -0.1])],
                         ids=["paper", "paper-switched", "cubic", "tf", "ss-x0"])
def test_the_shipped_plants_keep_the_contract(plant):
    toolbox.check_plant(plant)


def _shipped_laws():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {"MFAC": (MFAC.paper(), 0.0), "IMFAPC": (IMFAPC.paper(), 0.0), "IMFAPC-Nu3": (IMFAPC.paper(Nu=3), 0.0),
                "IMFAPC-robust": (IMFAPC.robust(), 0.0), "QDDMFAPC": (QDDMFAPC.paper(), 0.0),
                "PID": (PID.paper(), 0.0), "LQI": (LQI.paper(), 0.0),
                # Optimizer-based rows agree to the solvers' tolerances, not bit for bit; DeePC's dense path solves
                # each row on its own (bounds that act included), so bit for bit.
                "ConstrainedIMFAPC": (ConstrainedIMFAPC.paper(u_max=2.0), 1e-9),
                "NMPC": (NMPC.nominal(), 1e-9), "DeePC": (DeePC.paper(), 0.0),
                "DeePC-bounded": (DeePC.paper(u_min=-0.5, u_max=0.5, du_max=0.2), 0.0),
                "DeePC-cvxpy": (DeePC.paper(qp="cvxpy"), 1e-9)}


@pytest.mark.parametrize("name", sorted(_shipped_laws()))
def test_the_shipped_laws_keep_the_contract(name):
    controller, rtol = _shipped_laws()[name]
    toolbox.check_law(controller, rtol=rtol)


# --- plants that break it -----------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Broadcasting(HistoryPlant):
    def step(self, t, y, u):
        return np.array([0.5 * y[t].mean()])  # one value for the whole batch


@dataclasses.dataclass(frozen=True)
class _Writer(HistoryPlant):
    def step(self, t, y, u):
        u[t] = 0.0  # writes into the loop's history
        return 0.5 * y[t]


@dataclasses.dataclass(frozen=True)
class _Mixer(HistoryPlant):
    def step(self, t, y, u):
        return 0.5 * y[t] + 1e-3 * u[t].sum()  # a row depends on the others


@dataclasses.dataclass(frozen=True)
class _Exploding(HistoryPlant):
    def step(self, t, y, u):
        return np.full(u.shape[1], np.inf)


@dataclasses.dataclass(frozen=True)
class _EarlierContract(Plant):
    def step(self, t, y, u, state):
        return 0.5 * y[t] + u[t]


@dataclasses.dataclass(frozen=True)
class _BadSampleTime(HistoryPlant):
    @property
    def sample_time(self):
        return -1.0

    def step(self, t, y, u):
        return 0.5 * y[t] + u[t]


@pytest.mark.parametrize("plant, says", [
    (_Broadcasting(), "returned shape (1,): expected (3,)"),
    (_Writer(), "changed the histories"),
    (_Mixer(), "realization 0 gets other outputs in a batch of 3 than alone"),
    (_Exploding(), "non-finite"),
    (_EarlierContract(), "the earlier step(t, y, u, state) contract"),
    (_BadSampleTime(), "sample_time is -1.0"),
])
def test_each_breach_of_the_plant_contract_is_named(plant, says):
    with pytest.raises(ContractError) as info:
        toolbox.check_plant(plant)
    assert any(says in v for v in info.value.violations), info.value.violations
    assert type(plant).__name__ in str(info.value)


def test_check_plant_refuses_what_is_not_a_plant():
    with pytest.raises(ContractError, match="not a toolbox.plants.Plant"):
        toolbox.check_plant(object())


# --- laws that break it -------------------------------------------------------------------

class _Run(LawRun):
    def __init__(self, batch, mode):
        self.batch, self.mode = batch, mode

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        if self.mode == "future":
            return y_star[t + 1] - y_hat[t + 1]  # reads y_hat one step ahead
        if self.mode == "mixer":
            return np.full(self.batch, y_hat[t].sum())
        if self.mode == "writer":
            y_hat[t] = 0.0
        if self.mode == "shape":
            return 0.0
        return y_star[t + 1] - y_hat[t]

    def signals(self):
        return {"bad": np.zeros(3)} if self.mode == "signals" else {}


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Law(Law):
    mode: str = "ok"

    def start(self, batch, steps):
        return _Run(batch, self.mode)


class _FiveArguments(LawRun):
    def step(self, t, y_hat, dy_hat, u, y_star):
        return np.zeros(u.shape[1])


@dataclasses.dataclass(frozen=True, kw_only=True)
class _OldLaw(Law):
    def start(self, batch, steps):
        return _FiveArguments()


def test_a_law_that_keeps_the_contract_passes():
    toolbox.check_law(_Law())
    toolbox.check_law(Controller(_Law()))


@pytest.mark.parametrize("law, says", [
    (_Law(mode="future"), "it may read y_hat, dy_hat or u past time t"),
    (_Law(mode="mixer"), "realization 0 gets other inputs in a batch of 3 than alone"),
    (_Law(mode="writer"), "changed the histories it was handed"),
    (_Law(mode="shape"), "returned shape float: expected (3,)"),
    (_Law(mode="signals"), "signals()['bad'] has shape (3,)"),
    (_OldLaw(), "takes no 'arrived' argument"),
])
def test_each_breach_of_the_law_contract_is_named(law, says):
    with pytest.raises(ContractError) as info:
        toolbox.check_law(law)
    assert any(says in v for v in info.value.violations), info.value.violations


def test_the_partial_and_full_forms_keep_each_row_to_itself():
    # PFDL / FFDL keep each realization's numbers apart (window sums, not batched BLAS).
    # paper_literal: its mu = 1e-4 brings the last-bit differences out within the check's
    # 20 steps; with the tuned paper()'s mu = 10 they happen not to show there.
    toolbox.check_law(PFDLMFAC.paper_literal())
    toolbox.check_law(FFDLMFAC.paper_literal())


def test_a_contract_error_lists_every_breach_and_survives_pickling():
    import pickle

    err = ContractError("MyPlant", ["one", "two"])
    assert "2 place(s)" in str(err) and "  - one" in str(err) and "  - two" in str(err)
    back = pickle.loads(pickle.dumps(err))
    assert back.violations == ["one", "two"] and str(back) == str(err)


# --- the earlier contracts still run, with a DeprecationWarning ----------------------------

def test_an_earlier_contract_plant_and_law_run_with_a_deprecation_warning():
    sc = dataclasses.replace(toolbox.scenarios.ideal(toolbox.scenarios.paper()), plant=_EarlierContract(), steps=30)
    with pytest.warns(DeprecationWarning, match="_EarlierContract follows the earlier plant contract"):
        res_plant = toolbox.simulate(sc, Controller(_Law()), seeds=[0])
    new = dataclasses.replace(sc, plant=_NewContract())
    np.testing.assert_array_equal(res_plant.y, toolbox.simulate(new, Controller(_Law()), seeds=[0]).y)
    with pytest.warns(DeprecationWarning, match="_FiveArguments.step takes no 'arrived' argument"):
        res_law = toolbox.simulate(new, Controller(_OldLaw()), seeds=[0])
    np.testing.assert_array_equal(res_law.u, 0.0)


@dataclasses.dataclass(frozen=True)
class _NewContract(HistoryPlant):
    def step(self, t, y, u):
        return 0.5 * y[t] + u[t]


def test_a_plant_run_of_its_own_carries_its_state():
    @dataclasses.dataclass(frozen=True)
    class Integrator(Plant):
        def start(self, batch):
            return IntegratorRun(batch)

    class IntegratorRun(PlantRun):
        def __init__(self, batch):
            self.x = np.ones(batch)

        def initial_output(self, t):
            return self.x.copy()

        def step(self, t, y, u):
            self.x = self.x + u[t]
            return self.x.copy()

    toolbox.check_plant(Integrator())
    sc = dataclasses.replace(toolbox.scenarios.ideal(toolbox.scenarios.paper()), plant=Integrator(), steps=20)
    res = toolbox.simulate(sc, Controller(_Law()), seeds=[0, 1])
    assert res.y[0, 0] == 1.0
    np.testing.assert_allclose(res.y[:, 1:], 1.0 + np.cumsum(res.u, axis=1)[:, :-1], rtol=1e-12)


def test_a_plant_and_a_law_with_channels_pass_the_checks_for_their_channels():
    from channel_parts import FirstOrder, Integral, TwoFirstOrder

    toolbox.check_plant(TwoFirstOrder())
    toolbox.check_plant(FirstOrder())  # a run that takes channel axes, with one channel
    toolbox.check_law(Integral(), ny=2, nu=2)
    toolbox.check_law(Integral())


@dataclasses.dataclass(frozen=True, kw_only=True)
class OneChannelLaw(toolbox.controllers.Law):
    """A law that keeps the base's check_channels: one output and one input only."""

    def start(self, batch, steps):
        raise AssertionError("never started on a plant with channels")


def test_a_law_is_checked_against_the_channels_it_refuses():
    from channel_parts import Integral

    with pytest.raises(ContractError, match=r"check_channels\(2, 3\) refused the channels: .*a square plant"):
        toolbox.check_law(Integral(), ny=2, nu=3)
    with pytest.raises(ContractError, match="single-channel law"):
        toolbox.check_law(OneChannelLaw(), ny=2, nu=2)


def test_a_plant_with_channels_returning_one_channel_is_named():
    from channel_parts import TwoFirstOrder

    @dataclasses.dataclass(frozen=True)
    class OneOut(TwoFirstOrder):
        def step(self, t, y, u):
            return y[t, :, 0]

    with pytest.raises(ContractError, match=r"step\(1, y, u\) for the batch returned shape \(3,\): expected \(3, 2\)"):
        toolbox.check_plant(OneOut())
