"""The stale-data options of the data-driven laws and the arrival history they read."""

import dataclasses
import warnings

import numpy as np
import pytest
from channel_parts import CoupledPair
from same_results import assert_same_results

import toolbox
from toolbox.controllers import IMFAPC, MFAC, Controller, Law, LawRun, MFACLaw, PredictiveLaw
from toolbox.errors import ParameterError, TheoremConditionWarning
from toolbox.network import BernoulliDoS, Network, NoAttack, Receiver, ScheduleDoS, UniformQuantizer
from toolbox.plants import ChannelReference, Constant, SquareWave

SIGNALS = ("y", "u", "phi", "y_received", "dy_received")
OPTIONS = [dict(stale=s, gate_estimator=g) for s in (None, "hold", "predict") for g in (False, True)]


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)
        yield


def _with_attack(scenario, attack, steps=None):
    sc = dataclasses.replace(scenario, network=dataclasses.replace(scenario.network, attack=attack))
    return sc if steps is None else dataclasses.replace(sc, steps=steps)


def _same(a, b):
    assert_same_results(a, b, SIGNALS)


@pytest.mark.parametrize("disturbance", [False, True])
def test_robust_equals_imfapc_bit_for_bit_when_every_packet_arrives(disturbance):
    sc = _with_attack(toolbox.scenarios.paper(disturbance), BernoulliDoS(1.0))
    _same(toolbox.simulate(sc, IMFAPC.robust(), seeds=range(3)), toolbox.simulate(sc, IMFAPC.paper(), seeds=range(3)))


@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: f"{o['stale']}-gate{o['gate_estimator']}")
@pytest.mark.parametrize("preset, extra", [(IMFAPC, {}), (IMFAPC, {"Nu": 3}), (MFAC, {})], ids=["nu1", "nu3", "mfac"])
def test_every_option_is_the_paper_law_without_losses(options, preset, extra, short_paper):
    sc = _with_attack(toolbox.scenarios.paper(True), NoAttack(), steps=300)
    base = preset.paper(**extra)
    _same(toolbox.simulate(sc, base.replace(**options), seeds=[0, 4]), toolbox.simulate(sc, base, seeds=[0, 4]))


@pytest.mark.parametrize("options", OPTIONS[1:], ids=lambda o: f"{o['stale']}-gate{o['gate_estimator']}")
def test_options_change_the_run_only_when_packets_are_lost(options, short_paper):
    a = toolbox.simulate(short_paper, IMFAPC.paper(**options), seeds=[1])
    b = toolbox.simulate(short_paper, IMFAPC.paper(), seeds=[1])
    assert not np.array_equal(a.u, b.u)


def test_hold_keeps_the_input_at_every_stale_step(short_paper):
    res = toolbox.simulate(short_paper, IMFAPC.paper(stale="hold"), seeds=range(4))
    first = short_paper.first_step
    stale = ~res.h[:, first:]
    du = np.diff(res.u, axis=1)[:, first - 1:]
    assert stale.sum() > 100
    assert np.all(du[stale] == 0.0)
    assert np.count_nonzero(du[~stale]) > 0.9 * (~stale).sum()


def test_gated_estimator_is_frozen_at_stale_steps_and_uses_the_gap_pair_at_fresh_ones(short_paper):
    law = PredictiveLaw(**(toolbox.controllers.PAPER_PARAMETERS | {"gate_estimator": True}))
    res = toolbox.simulate(short_paper, Controller(law, Receiver("hold", "encoder")), seeds=[2])
    h, u, y_hat, dy_hat, phi = res.h[0], res.u[0], res.y_received[0], res.dy_received[0], res.phi[0]
    first = short_paper.first_step
    prev, y_s, u_s = law.phi0, 0.0, 0.0  # before any arrival: phi0, the initial output, u = 0
    for t in range(1, first):
        if h[t]:
            y_s, u_s = y_hat[t], u[t - 1]
    checked = 0
    for t in range(first, 301):
        if not h[t]:
            assert phi[t] == prev
            continue
        du = u[t - 1] - u_s
        dy = dy_hat[t] if h[t - 1] else y_hat[t] - y_s
        expect = prev + law.eta * du / (law.mu + du * du) * (dy - prev * du)
        if abs(expect) <= law.eps or abs(du) <= law.eps or np.sign(expect) != np.sign(law.phi0):
            expect = law.phi0
        assert phi[t] == pytest.approx(expect, rel=1e-12, abs=1e-12)
        checked += not h[t - 1]
        prev, y_s, u_s = phi[t], y_hat[t], u[t - 1]
    assert checked > 30  # fresh steps after a gap were exercised


def test_predict_uses_the_data_model_prediction_at_a_stale_step():
    law = MFACLaw(eta=0.5, mu=1.0, lam=2.0, eps=1e-6, phi0=0.8, stale="predict")
    run = law.start(batch=2, steps=10)
    assert run.acts_on_stale_data
    y_hat = np.zeros((11, 2))
    dy_hat = np.zeros((11, 2))
    u = np.zeros((12, 2))
    arrived = np.zeros((11, 2), bool)
    y_star = np.full(13, 3.0)
    # fresh at t = 3 (received 1.0 after u(2) = 0.5), stale at t = 4 and 5
    arrived[1:4] = True
    y_hat[3], dy_hat[3] = 1.0, 0.4
    u[1], u[2] = 0.2, 0.5
    u[3] = run.step(3, y_hat, dy_hat, u, y_star, arrived=arrived)
    assert np.all(u[3] != u[2])
    y_hat[4] = 1.0  # the hold receiver repeats the last value
    u[4] = run.step(4, y_hat, dy_hat, u, y_star, arrived=arrived)
    phi = run.phi_log[4]  # the paper's estimator (not gated), fed (0, u(3) - u(2))
    y_pred = 1.0 + phi * (u[3] - u[2])  # y_hat(s) + phi (u(t-1) - u(s-1)), s = 3
    np.testing.assert_allclose(u[4] - u[3], phi / (law.lam + phi**2) * (3.0 - y_pred), rtol=1e-14)
    # a second stale step predicts from the same fresh value with both increments since
    u[5] = run.step(5, y_hat, dy_hat, u, y_star, arrived=arrived)
    phi = run.phi_log[5]
    y_pred = 1.0 + phi * (u[4] - u[2])
    np.testing.assert_allclose(u[5] - u[4], phi / (law.lam + phi**2) * (3.0 - y_pred), rtol=1e-14)


def test_robust_law_in_event_time_is_the_lossless_law():
    """Indexed by the arrival instants, the robust law is the paper's law without losses.

    The event-sampled plant is y_k = y(s_k); the lossless law is fed y_k and the
    increment y_k - y_(k-1), and its inputs equal the robust law's u(s_k).
    """
    rng = np.random.default_rng(5)
    steps = 400
    mask = rng.random(steps + 1) < 0.3
    mask[:6] = True  # every packet up to the first control step arrives
    sc = dataclasses.replace(
        toolbox.scenarios.ideal(toolbox.scenarios.paper()), reference=Constant(2.0), steps=steps,
        network=toolbox.network.Network(attack=ScheduleDoS(mask)))
    robust = IMFAPC.robust(Nu=3, receiver=Receiver("hold", "none"))
    res = toolbox.simulate(sc, robust, seeds=[0])
    s = np.flatnonzero(res.h[0])
    s = s[s >= 1]
    k = s.size
    y_ev = np.zeros((k + 1, 1))
    y_ev[1:, 0] = res.y_received[0, s]
    dy_ev = np.diff(y_ev, axis=0, prepend=0.0)
    u_ev = np.zeros((k + 2, 1))
    lossless = IMFAPC.paper(Nu=3).law.start(1, k)
    y_star = np.full(k + 10, 2.0)
    for j in range(sc.first_step, k + 1):
        u_ev[j] = lossless.step(j, y_ev, dy_ev, u_ev, y_star)
    np.testing.assert_allclose(u_ev[sc.first_step:k + 1, 0], res.u[0, s[sc.first_step - 1:]], rtol=1e-12, atol=1e-12)


def test_robust_does_not_diverge_where_imfapc_does():
    sc = _with_attack(toolbox.scenarios.paper(), BernoulliDoS(0.1))
    paper = toolbox.simulate(sc, IMFAPC.paper(), seeds=range(20))
    robust = toolbox.simulate(sc, IMFAPC.robust(), seeds=range(20))
    assert paper.diverged.sum() >= 15  # 100 of 100 with seeds 0..99
    assert robust.diverged.sum() == 0
    assert robust.metrics().mae.max() < 2.0  # mean 0.95 over seeds 0..99


def test_a_burst_does_not_wind_the_robust_law_up():
    """One burst of L losses across a reference step: IMFAPC's peak error grows with L, the robust law's not."""
    peaks = {}
    for length in (6, 24):
        mask = np.ones(421, bool)
        mask[297:297 + length] = False  # the reference flips at t = 301
        sc = _with_attack(toolbox.scenarios.paper(), ScheduleDoS(mask), steps=420)
        for name, c in (("paper", IMFAPC.paper()), ("robust", IMFAPC.robust())):
            r = toolbox.simulate(sc, c, seeds=[0])
            peaks[name, length] = np.nanmax(np.abs(r.y_star[0, 297:400] - r.y[0, 297:400]))
    assert peaks["robust", 24] <= 1.05 * peaks["robust", 6]  # 9.18 and 9.18
    assert peaks["paper", 24] >= 3 * peaks["paper", 6]  # 140 against 20.8: linear windup
    assert peaks["paper", 24] >= 10 * peaks["robust", 24]


def test_stale_options_are_validated():
    with pytest.raises(ParameterError, match="stale"):
        IMFAPC.paper(stale="integrate")
    with pytest.raises(ParameterError, match="gate_estimator"):
        MFAC.paper(gate_estimator="yes")
    assert not IMFAPC.paper().law.acts_on_stale_data and IMFAPC.robust().law.acts_on_stale_data


def test_a_law_acting_on_stale_data_must_be_given_the_arrivals():
    run = IMFAPC.robust().law.start(1, 10)
    z = np.zeros((12, 1))
    with pytest.raises(ParameterError, match="arrived"):
        run.step(5, z, z, z, np.zeros(20))


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Spy(Law):
    def start(self, batch, steps):
        return _SpyRun()


class _SpyRun(LawRun):
    def __init__(self):
        self.seen = []

    def step(self, t, y_hat, dy_hat, u, y_star, arrived):
        self.seen.append((t, arrived[: t + 1].copy(), arrived[t + 1:].any()))
        return np.zeros(u.shape[1])


def test_the_loop_hands_the_arrivals_up_to_t_and_nothing_later(short_paper, monkeypatch):
    runs = []
    monkeypatch.setattr(_Spy, "start", lambda self, b, s: runs.append(_SpyRun()) or runs[-1])
    res = toolbox.simulate(short_paper, Controller(_Spy()), seeds=[0, 1])
    seen = runs[0].seen
    assert [t for t, _, _ in seen] == list(range(short_paper.first_step, 301))
    for t, past, future in seen:
        np.testing.assert_array_equal(past[1:], res.h[:, 1: t + 1].T)
        assert not future


# --- several channels: a block's step is fresh when every one of its outputs arrived -----------------------------

def _two_channel_run(**law):
    reference = ChannelReference((SquareWave(amplitude=1.0, half_period=40.0), Constant(0.5)))
    network = Network(BernoulliDoS(0.7), UniformQuantizer(step=(0.01, 0.01)), packets="independent")
    scenario = toolbox.Scenario(plant=CoupledPair(nonlinearity=None), reference=reference, network=network, steps=150)
    return toolbox.simulate(scenario, IMFAPC.paper(mu=1.0, lam=2.0, **law), seeds=range(3)), scenario.first_step


def test_hold_with_the_full_matrix_keeps_every_input_when_any_output_is_lost():
    res, first = _two_channel_run(phi0=[[1.0, 0.2], [0.2, 0.8]], stale="hold")
    any_lost = ~res.h[:, first:].all(axis=-1)  # (B, T): some output's packet of that step was lost
    held = res.u[:, first:] == res.u[:, first - 1 : -1]  # (B, T, nu)
    assert any_lost.sum() > 50 and (res.h[:, first:].any(axis=-1) & any_lost).sum() > 20  # some steps lose one
    assert held[any_lost].all()
    assert not held[~any_lost].all(axis=-1).any()


def test_hold_with_diagonal_coupling_keeps_only_the_input_of_the_lost_output():
    res, first = _two_channel_run(phi0=[[1.0, 0.0], [0.0, 0.8]], coupling="diagonal", stale="hold")
    lost = ~res.h[:, first:]  # (B, T, 2): output c's packet lost -> input c held
    held = res.u[:, first:] == res.u[:, first - 1 : -1]
    assert held[lost].all() and not held[~lost].any()
    assert (lost[..., 0] != lost[..., 1]).sum() > 20


def test_the_gated_estimator_with_the_full_matrix_is_frozen_when_any_output_is_lost():
    res, first = _two_channel_run(phi0=[[1.0, 0.2], [0.2, 0.8]], gate_estimator=True)
    any_lost = ~res.h[:, first + 1:].all(axis=-1)
    frozen = (res.phi[:, first + 1:] == res.phi[:, first:-1]).all(axis=(-2, -1))
    assert frozen[any_lost].all() and any_lost.sum() > 50
def _histories_before_a_first_step_at(t):
    """Four realizations whose plant has moved before the law's first step ``t = 4``.

    Column 0: packets 1 and 2 arrived, 3 lost (the last fresh step s = 2);
    column 1: nothing arrived yet (s: none, the memory is the initial output 0 and u(0));
    column 2: packet 3 arrived (s = 3); column 3: only packet 1 (s = 1).
    """
    arrived = np.zeros((t + 2, 4), bool)
    arrived[1:3, 0] = True
    arrived[3, 2] = True
    arrived[1, 3] = True
    y_hat = np.zeros((t + 2, 4))
    y_hat[1:t] = [[0.3, 0.9, 0.2, 0.6], [0.7, 0.8, 0.4, 0.6], [0.7, 0.5, 1.1, 0.6]]  # hold-last at lost steps
    dy_hat = np.diff(y_hat, axis=0, prepend=0.0)
    u = np.zeros((t + 3, 4))
    u[1:t] = [[0.3, 0.4, 0.5, 0.6], [0.25, 0.35, 0.45, 0.55], [0.2, 0.1, 0.0, -0.1]]
    return y_hat, dy_hat, u, arrived


def test_the_first_step_finds_the_last_fresh_value_in_the_histories():
    """At its first step the law looks back for ŷ(s) and u(s-1) of the last fresh step s < t;
    with stale="predict" a stale first step predicts from them (the plant may have moved
    before the controller starts, with inputs of another controller or a nonzero start)."""
    t = 4
    y_hat, dy_hat, u, arrived = _histories_before_a_first_step_at(t)
    law = MFACLaw(eta=0.5, mu=1.0, lam=2.0, eps=1e-6, phi0=0.8, stale="predict")
    run = law.start(batch=4, steps=t + 1)
    y_star = np.full(t + 3, 2.0)
    u_t = run.step(t, y_hat, dy_hat, u, y_star, arrived=arrived)  # packet 4 lost everywhere
    y_s = np.array([0.7, 0.0, 1.1, 0.6])  # ŷ(2), the initial 0, ŷ(3), ŷ(1)
    u_s = np.array([u[1, 0], u[0, 1], u[2, 2], u[0, 3]])  # u(s - 1)
    np.testing.assert_array_equal(run.last_fresh.y, y_s)
    np.testing.assert_array_equal(run.last_fresh.u_before, u_s)
    phi = run.phi_log[t]
    y_pred = y_s + phi * (u[t - 1] - u_s)
    np.testing.assert_allclose(u_t - u[t - 1], phi / (law.lam + phi**2) * (2.0 - y_pred), rtol=1e-14, atol=1e-15)


def test_the_gated_estimator_uses_the_gap_since_the_last_fresh_step_before_the_first_step():
    """A fresh first step after a gap runs the estimator on ŷ(t) - ŷ(s) and u(t-1) - u(s-1)."""
    t = 4
    y_hat, dy_hat, u, arrived = _histories_before_a_first_step_at(t)
    arrived[t] = True
    y_hat[t] = [1.5, 1.2, 1.3, 0.9]
    dy_hat[t] = y_hat[t] - y_hat[t - 1]
    law = MFACLaw(eta=0.5, mu=1.0, lam=2.0, eps=1e-6, phi0=0.8, gate_estimator=True)
    run = law.start(batch=4, steps=t + 1)
    run.step(t, y_hat, dy_hat, u, np.full(t + 3, 2.0), arrived=arrived)
    y_s = np.array([0.7, 0.0, 1.1, 0.6])
    u_s = np.array([u[1, 0], u[0, 1], u[2, 2], u[0, 3]])
    dy = np.where(arrived[t - 1], dy_hat[t], y_hat[t] - y_s)
    du = u[t - 1] - u_s
    expected = 0.8 + 0.5 * du / (1.0 + du * du) * (dy - 0.8 * du)
    np.testing.assert_allclose(run.phi_log[t], expected, rtol=1e-14)
    # after the step, t is the last fresh step everywhere
    np.testing.assert_array_equal(run.last_fresh.y, y_hat[t])
    np.testing.assert_array_equal(run.last_fresh.u_before, u[t - 1])


def test_at_t_one_nothing_can_have_arrived_before():
    """Started at t = 1 (no step before it), the memory is the initial output 0 and u(0)."""
    from toolbox.controllers.mfac.stale import LastFresh

    memory = LastFresh(3)
    assert not memory.started
    y_hat = np.ones((3, 3))
    u = np.array([[0.5, 0.6, 0.7], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])
    memory.start(1, y_hat, u, np.ones((3, 3), bool))
    assert memory.started
    np.testing.assert_array_equal(memory.y, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(memory.u_before, [0.5, 0.6, 0.7])


@pytest.mark.parametrize("kw, message", [
    ({"stale": "integrate"}, "invalid stale='integrate': expected one of 'hold', 'predict'"),
    ({"gate_estimator": "yes"}, "invalid gate_estimator='yes': expected True or False"),
    ({"gate_estimator": 1}, "invalid gate_estimator=1: expected True or False"),
])
def test_stale_options_get_their_whole_message(kw, message):
    import re

    with pytest.raises(ParameterError, match="^" + re.escape(message) + "$"):
        MFACLaw(**kw)
