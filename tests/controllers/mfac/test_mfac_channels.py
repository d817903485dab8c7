"""The MFAC family on plants with several channels.

* **Decoupling.** Two single-channel plants side by side make a diagonal 2 × 2 plant. With
  ``coupling="diagonal"`` (each output paired with its input, each pair its own estimate
  and law) the MIMO law must be the two single-channel laws run separately, each on its
  plant with its channel's network realization (the arrival schedule of that channel,
  its quantizer step), bit for bit: the same estimator, receiver and law arithmetic per
  channel. With ``coupling="full"`` this does not hold, and a test says why: the
  estimator divides by ``mu + ||Δu||^2`` over every input and the off-diagonal elements
  learn from the other channel's increments, so each channel's estimate depends on the
  other's inputs.
* **Tracking** on a coupled 2 × 2 plant (the full pseudo-Jacobian learns the coupling).
* **Bad input** before the first step: channel counts, shapes and square-only options.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from channel_parts import CoupledPair

import toolbox
from toolbox.controllers import IMFAPC, MFAC, MFAPC, QDDMFAPC, MFACLaw, PredictiveLaw
from toolbox.errors import ParameterError, TheoremConditionWarning
from toolbox.network import BernoulliDoS, Network, Receiver, ScheduleDoS, UniformQuantizer
from toolbox.plants import ChannelReference, Constant, HistoryPlant, PaperPlant, SquareWave

STEPS = 300
SEEDS = (0, 1, 2)


@dataclasses.dataclass(frozen=True)
class FirstOrder(HistoryPlant):
    """``y(t+1) = a y(t) + b u(t) + c u(t-1)``: a second single-channel plant."""

    a: float = 0.7
    b: float = 0.4
    c: float = 0.1

    def step(self, t, y, u):
        return self.a * y[t] + self.b * u[t] + self.c * u[t - 1]


@dataclasses.dataclass(frozen=True)
class SideBySide(HistoryPlant):
    """Two single-channel plants as one diagonal plant: output ``c`` of plant ``c`` on input ``c``."""

    first: HistoryPlant = PaperPlant()
    second: HistoryPlant = FirstOrder()

    @property
    def ny(self):
        return 2

    @property
    def nu(self):
        return 2

    def step(self, t, y, u):
        return np.stack([self.first.step(t, y[..., 0], u[..., 0]), self.second.step(t, y[..., 1], u[..., 1])],
                        axis=-1)


REFERENCES = (SquareWave(amplitude=2.0, half_period=60.0), SquareWave(amplitude=1.0, half_period=45.0))
STEP = (0.05, 0.02)
PARAMS = dict(eta=0.5, mu=0.5, eps=1e-4)
PHI0, LAM, RHO = (1.5, 0.8), (2.0, 1.0), (1.0, 0.6)


def _mimo_scenario(network):
    return toolbox.Scenario(plant=SideBySide(), reference=ChannelReference(REFERENCES), network=network,
                            steps=STEPS)


def _siso_scenario(c, h, quantized):
    plant = (SideBySide().first, SideBySide().second)[c]
    quantizer = UniformQuantizer(step=STEP[c]) if quantized else None
    return toolbox.Scenario(plant=plant, reference=REFERENCES[c], network=Network(ScheduleDoS(h), quantizer),
                            steps=STEPS)


#: (MIMO controller, the single-channel controller of channel c)
def _mfac(**kw):
    return (MFAC(phi0=np.diag(PHI0), lam=LAM, rho=RHO, coupling="diagonal", **PARAMS, **kw),
            lambda c: MFAC(phi0=PHI0[c], lam=LAM[c], rho=RHO[c], **PARAMS, **kw))


def _imfapc(preset=IMFAPC.paper, **kw):
    common = dict(mu=0.5, **kw)
    return (preset(phi0=np.diag(PHI0), lam=LAM, rho=RHO, coupling="diagonal", **common),
            lambda c: preset(phi0=PHI0[c], lam=LAM[c], rho=RHO[c], **common))


CONTROLLERS = {
    "MFAC": lambda: _mfac(),
    "MFAC-predict-gated": lambda: _mfac(stale="predict", gate_estimator=True),
    "MFAC-dominance": lambda: _mfac(reset="dominance", b1=0.5, b2=0.1, alpha=30.0),
    "IMFAPC-paper": lambda: _imfapc(),
    "IMFAPC-Nu3": lambda: _imfapc(Nu=3),
    "IMFAPC-robust": lambda: _imfapc(IMFAPC.robust, Nu=2),
    "QDDMFAPC": lambda: _imfapc(QDDMFAPC.paper),
    "MFAPC-rate-bound": lambda: _imfapc(MFAPC.paper, du_max=0.4, u_min=-3.0, u_max=3.0),
}
NETWORKS = {
    "ideal": Network(),
    "quantized-attacked": Network(BernoulliDoS(0.6), UniformQuantizer(step=STEP), packets="independent"),
    "quantized-attacked-joint": Network(BernoulliDoS(0.6), UniformQuantizer(step=STEP), packets="joint"),
}


def _simulate(scenario, controller):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)
        return toolbox.simulate(scenario, controller, seeds=list(SEEDS))


@pytest.mark.parametrize("network", sorted(NETWORKS))
@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_a_diagonal_law_on_a_diagonal_plant_is_the_single_channel_laws_bit_for_bit(name, network):
    mimo_controller, siso_controller = CONTROLLERS[name]()
    mimo = _simulate(_mimo_scenario(NETWORKS[network]), mimo_controller)
    assert (mimo.diverged_at == -1).all()
    if network != "ideal":
        assert 0.2 < mimo.h.mean() < 0.8
        # independent packets: each channel its own losses; joint: one packet per step
        assert np.array_equal(mimo.h[..., 0], mimo.h[..., 1]) == network.endswith("joint")
    for c in range(2):
        siso = _simulate(_siso_scenario(c, mimo.h[..., c].astype(int), network != "ideal"), siso_controller(c))
        for signal in ("y", "u", "y_received", "dy_received", "h"):
            np.testing.assert_array_equal(getattr(mimo, signal)[..., c], getattr(siso, signal),
                                          err_msg=f"channel {c}: {signal}")
        np.testing.assert_array_equal(mimo.phi[..., c, c], siso.phi, err_msg=f"channel {c}: phi")
        np.testing.assert_array_equal(mimo.phi[:, 5:, c, 1 - c], 0.0)  # NaN before the law starts
        if network != "ideal":
            np.testing.assert_array_equal(mimo.channel_bits[..., c], siso.bits)
    # the two channels' loops are not copies of each other (different plants, parameters, networks)
    assert not np.allclose(mimo.u[..., 0], mimo.u[..., 1])


def test_channel_0_of_independent_packets_is_the_single_channel_attack():
    # Channel 0 draws from the stream a single-output scenario uses; channel 1 from its own.
    mimo = _simulate(_mimo_scenario(NETWORKS["quantized-attacked"]), _mfac()[0])
    siso = _simulate(dataclasses.replace(_siso_scenario(0, np.ones(STEPS + 1, int), True),
                                         network=Network(BernoulliDoS(0.6), UniformQuantizer(step=STEP[0]))),
                     _mfac()[1](0))
    np.testing.assert_array_equal(mimo.h[..., 0], siso.h)
    np.testing.assert_array_equal(mimo.y[..., 0], siso.y)


@pytest.mark.parametrize("law", ["MFAC", "IMFAPC"])
def test_the_full_pseudo_jacobian_couples_the_channels_of_a_diagonal_plant(law):
    """What does not hold with ``coupling="full"``: the off-diagonal estimates move and the
    channels' inputs differ from the single-channel laws' (the ``||Δu||^2`` normalisation
    and the joint law couple them), though both still track."""
    full = (MFAC if law == "MFAC" else IMFAPC.paper)(phi0=np.diag(PHI0), lam=LAM, **PARAMS)
    diagonal = dataclasses.replace(full, law=dataclasses.replace(full.law, coupling="diagonal"))
    scenario = _mimo_scenario(Network())
    a, b = _simulate(scenario, full), _simulate(scenario, diagonal)
    assert np.abs(a.phi[:, 10:, 0, 1]).max() > 1e-3 and np.abs(a.phi[:, 10:, 1, 0]).max() > 1e-3
    np.testing.assert_array_equal(b.phi[:, 5:, 0, 1], 0.0)
    assert np.abs(a.u - b.u).max() > 1e-3
    # both track, about equally: the mean error over the last 20 steps before each switch of each channel's
    # reference (channel 0 switches at t = 30, 90, ..., channel 1 at 23, 68, ...). Measured: MFAC <= 0.015,
    # IMFAPC 0.06 and 0.25 (its lam = 2 on the paper plant is slow, coupled or not).
    settled = (np.r_[70:90, 130:150, 190:210, 250:270], np.r_[47:67, 92:112, 137:157, 182:202, 227:247, 272:292])
    for c in range(2):
        full, alone = (np.abs(r.y_star[:, settled[c], c] - r.y[:, settled[c], c]).mean() for r in (a, b))
        assert full < 0.3 and alone < 0.3 and abs(full - alone) < 0.05, (c, full, alone)


# --- tracking a coupled plant -----------------------------------------------------------------------------------

#: MFAC behind IMFAPC's receiver (hold-last, encoder): behind its preset's zero-on-loss receiver a lost
#: packet reads as a jump to 0, which a 20 % loss rate turns into a steady jitter of about 0.2.
_HOLD = Receiver("hold", "encoder")
TRACKING = {
    "MFAC": lambda: MFAC(phi0=[[1.0, 0.2], [0.2, 0.8]], lam=1.0, rho=0.6, eta=0.5, mu=1.0, eps=1e-4, receiver=_HOLD),
    "MFAC-spectral-dominance": lambda: MFAC(phi0=[[1.0, 0.2], [0.2, 0.8]], lam=1.0, rho=0.6, eta=0.5, mu=1.0,
                                            norm="spectral", reset="dominance", b1=0.6, b2=0.2, alpha=10.0,
                                            receiver=_HOLD),
    "IMFAPC": lambda: IMFAPC.paper(phi0=[[1.0, 0.2], [0.2, 0.8]], lam=2.0, mu=1.0),
    "IMFAPC-Nu2": lambda: IMFAPC.paper(phi0=[[1.0, 0.2], [0.2, 0.8]], lam=2.0, mu=1.0, Nu=2),
    "IMFAPC-robust": lambda: IMFAPC.robust(phi0=[[1.0, 0.2], [0.2, 0.8]], lam=2.0, mu=1.0),
}


@pytest.mark.parametrize("name", sorted(TRACKING))
def test_tracking_a_coupled_plant(name):
    reference = ChannelReference((SquareWave(amplitude=1.0, half_period=80.0), Constant(0.5)))
    network = Network(BernoulliDoS(0.8), UniformQuantizer(step=(0.01, 0.01)), packets="independent")
    scenario = toolbox.Scenario(plant=CoupledPair(), reference=reference, network=network, steps=320)
    res = _simulate(scenario, TRACKING[name]())
    assert (res.diverged_at == -1).all()
    # the last 30 steps of each stretch of the first reference (it switches at t = 40, 120, 200, 280): within
    # 0.1 on both outputs, on average (measured: 0.01 to 0.06)
    settled = np.r_[90:120, 170:200, 250:280]
    error = np.abs(res.y_star[:, settled] - res.y[:, settled]).mean(axis=(0, 1))
    assert error.shape == (2,) and np.all(error < 0.1), error
    metrics = res.metrics()
    assert set(metrics["channel"]) == {"0", "1", "all"}


def test_a_single_input_law_for_one_output_and_two_inputs():
    @dataclasses.dataclass(frozen=True)
    class TwoInputs(HistoryPlant):
        @property
        def nu(self):
            return 2

        def step(self, t, y, u):
            return (0.5 * y[t][:, 0] + 0.6 * u[t][:, 0] + 0.3 * u[t][:, 1])[:, None]

    # one output, two inputs: the plant's arrays have channel axes (1 and 2)
    for controller in (MFAC(phi0=[[0.6, 0.3]], lam=1.0, mu=1.0, eta=0.5), IMFAPC.paper(phi0=[[0.6, 0.3]], mu=1.0)):
        scenario = toolbox.Scenario(plant=TwoInputs(), reference=SquareWave(amplitude=1.0, half_period=50.0),
                                    steps=200)
        res = _simulate(scenario, controller)
        assert res.u.shape == (3, 201, 2) and res.phi.shape == (3, 201, 1, 2)
        late = np.r_[50:75, 100:125, 150:175]  # the second half of each stretch (the reference switches at 25, 75...)
        assert np.abs(res.y_star[:, late] - res.y[:, late]).mean() < 0.05


# --- bad input -------------------------------------------------------------------------------------------------

def _on(plant, controller):
    reference = ChannelReference((Constant(1.0), Constant(0.5)))
    return toolbox.simulate(toolbox.Scenario(plant=plant, reference=reference, steps=10), controller, seeds=1)


@dataclasses.dataclass(frozen=True)
class TwoByThree(HistoryPlant):
    @property
    def ny(self):
        return 2

    @property
    def nu(self):
        return 3

    def step(self, t, y, u):
        return y[t] * 0.5 + u[t][:, :2]


@pytest.mark.parametrize("controller, name, shape", [
    (MFAC(phi0=[[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]), "phi0", r"2 × 2"),
    (IMFAPC.paper(phi0=[[1.0, 0.5]]), "phi0", r"2 × 2"),
    (MFAC(lam=(1.0, 2.0, 3.0)), "lam", r"\(2,\)"),
    (IMFAPC.paper(rho=(1.0, 0.5, 0.5)), "rho", r"\(2,\)"),
    (MFAC(u_max=(1.0, 2.0, 3.0)), "u_max", r"\(2,\)"),
    (IMFAPC.paper(du_max=(0.1,) * 3), "du_max", r"\(2,\)"),
    (MFAC(coupling="diagonal", phi0=[[1.0, 0.1], [0.0, 1.0]]), "phi0", "diagonal"),
    (MFAC(coupling="diagonal", phi0=[[1.0, 0.0], [0.0, 0.0]]), "phi0", "nonzero diagonal"),
])
def test_a_parameter_of_the_wrong_shape_is_refused_before_the_first_step(controller, name, shape):
    with pytest.raises(ParameterError, match=rf"{name}.*{shape}"):
        _on(SideBySide(), controller)


@pytest.mark.parametrize("controller, option", [
    (MFAC(coupling="diagonal", phi0=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), "coupling"),
    (IMFAPC.paper(reset="dominance", b1=0.5, b2=0.1, alpha=10.0, phi0=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), "reset"),
    (MFAC(phi0=1.0), "phi0"),  # a number fills the diagonal of a square plant only
])
def test_a_square_only_option_on_a_2_by_3_plant_is_refused(controller, option):
    with pytest.raises(ParameterError, match=option):
        _on(TwoByThree(), controller)


def test_a_per_input_parameter_of_length_two_on_a_single_channel_plant_is_refused():
    with pytest.raises(ParameterError, match="lam"):
        toolbox.simulate(dataclasses.replace(toolbox.scenarios.paper(), steps=10), MFAC(lam=(1.0, 2.0)), seeds=1)


@pytest.mark.parametrize("keywords, name", [
    (dict(phi0=[[0.0, 0.0], [0.0, 0.0]]), "phi0"),
    (dict(phi0=[[1.0, np.nan]]), "phi0"),
    (dict(phi0=[1.0, 2.0]), "phi0"),
    (dict(lam=(1.0, -1.0)), r"lam\[1\]=-1.0"),  # the entry out of range, by its index
    (dict(rho=(0.5, 1.5)), r"rho\[1\]=1.5"),
    (dict(coupling="block"), "coupling"),
    (dict(reset="dominance", b2=0.1, alpha=10.0), "b1"),
    (dict(reset="dominance", b1=0.5, b2=0.1, alpha=0.5), "alpha"),
    (dict(b1=0.5), "b1"),
    (dict(norm="nuclear"), "norm"),
])
def test_bad_channel_parameters_are_refused_on_construction(keywords, name):
    with pytest.raises(ParameterError, match=name):
        MFACLaw(**keywords)


def test_the_predictive_law_has_no_norm_choice():
    with pytest.raises(ParameterError, match="norm"):
        PredictiveLaw(norm="spectral")


# --- one step by hand ------------------------------------------------------------------------------------------

def _first_step(law, y_star_rows):
    """``u(2)`` of a 2 × 2 run on one realization: ``Δu(1) = 0`` resets the estimate to ``phi0``."""
    run = law.start(1, 10, ny=2, nu=2)
    y_hat = np.zeros((11, 1, 2))
    y_hat[2] = [0.5, -0.25]
    u = np.zeros((12, 1, 2))
    u[1] = u[0] = [0.1, 0.2]
    y_star = np.zeros((20, 2))
    y_star[3 : 3 + len(y_star_rows)] = y_star_rows
    out = run.step(2, y_hat, np.zeros_like(y_hat), u, y_star, np.ones((11, 1, 2), dtype=bool))
    np.testing.assert_array_equal(run.phi_log[2, 0], np.asarray(law.phi0))
    return out[0], u[1, 0], np.array([0.5, -0.25])


PHI = np.array([[1.0, 0.5], [-0.25, 2.0]])


@pytest.mark.parametrize("norm", ["frobenius", "spectral"])
def test_one_mfac_step_by_hand(norm):
    law = MFACLaw(phi0=PHI.tolist(), lam=(1.0, 3.0), rho=(0.5, 1.0), norm=norm)
    out, u_prev, y = _first_step(law, [[2.0, 1.0]])
    n2 = (PHI**2).sum() if norm == "frobenius" else np.linalg.svd(PHI, compute_uv=False)[0] ** 2
    expected = u_prev + np.array([0.5, 1.0]) * (PHI.T @ (np.array([2.0, 1.0]) - y)) / (np.array([1.0, 3.0]) + n2)
    np.testing.assert_allclose(out, expected, rtol=1e-14)


def test_one_step_of_law_22_by_hand_with_nu_1():
    law = PredictiveLaw(phi0=PHI.tolist(), lam=(2.0, 4.0), N=3, mu=1.0)
    rows = np.array([[2.0, 1.0], [1.0, 0.5], [0.0, 3.0]])
    out, u_prev, y = _first_step(law, rows)
    G = np.vstack([PHI] * 3)  # Nu = 1: every block row is phi
    du = np.linalg.solve(G.T @ G + np.diag([2.0, 4.0]), G.T @ (rows - y).reshape(-1))
    np.testing.assert_allclose(out, u_prev + du, rtol=1e-13)


@pytest.mark.parametrize("name, ny, nu", [("MFAC", 2, 2), ("IMFAPC-Nu2", 2, 3), ("IMFAPC-robust", 2, 2),
                                           ("MFAC-diagonal-predict", 2, 2), ("IMFAPC", 1, 3)])
def test_the_laws_keep_the_law_contract_with_channels(name, ny, nu):
    phi0 = np.eye(ny, nu) + 0.1 * (1 - np.eye(ny, nu))
    controller = {
        "MFAC": lambda: MFAC(phi0=phi0),
        "IMFAPC-Nu2": lambda: IMFAPC.paper(phi0=phi0, Nu=2),
        "IMFAPC-robust": lambda: IMFAPC.robust(phi0=phi0),
        "MFAC-diagonal-predict": lambda: MFAC(phi0=np.eye(2), coupling="diagonal", stale="predict",
                                              gate_estimator=True),
        "IMFAPC": lambda: IMFAPC.paper(phi0=phi0),
    }[name]()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)
        toolbox.check_law(controller, ny=ny, nu=nu)  # raises a ContractError naming any breach


def test_a_law_of_the_family_whose_run_takes_one_channel_is_refused_on_a_plant_with_channels():
    from toolbox.controllers.mfac.law import EstimatorLaw

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class OneChannel(EstimatorLaw):  # does not declare takes_channels
        def start(self, batch, steps):
            raise AssertionError("not started")

    OneChannel().check_channels(1, 1)
    with pytest.raises(ParameterError, match="OneChannel is a single-channel law"):
        OneChannel().check_channels(2, 2)
    MFACLaw().check_channels(2, 2)  # the laws that take channels say so
    PredictiveLaw().check_channels(2, 2)
