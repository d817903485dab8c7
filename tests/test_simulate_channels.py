"""The closed loop with several output and input channels (toolbox/simulate.py).

A plant of two independent channels side by side, with an elementwise law, is two
single-channel loops in one: each channel of the run must equal, bit for bit, the
single-channel run of its own plant through its own quantizer step and packet-loss
realisation. That checks the channel axis through every stage of the loop (network,
receiver, law, plant, results, metrics) at once; the rest checks shapes and refusals.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from channel_parts import STEPS, FirstOrder, Integral, IntegralRun, TwoFirstOrder, mimo_scenario, siso_scenario

import toolbox
from toolbox.controllers import Controller, Law
from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, Network, Receiver, UniformQuantizer
from toolbox.plants import ChannelDisturbance, ChannelReference, Constant, NoDisturbance, PaperDisturbance, SquareWave

SIGNALS = ("y", "u", "y_star", "y_received", "dy_received", "y_compensated", "h", "d")


@pytest.mark.parametrize("receiver", [Receiver.imfapc(), Receiver.naive(), Receiver("hold", "none")])
def test_each_channel_of_a_decoupled_plant_equals_its_own_single_channel_run(receiver):
    controller = Controller(Integral(), receiver)
    res = toolbox.simulate(mimo_scenario(), controller, seeds=[4, 9])
    assert res.y.shape == (2, STEPS + 1, 2) and res.u.shape == (2, STEPS + 1, 2) and res.h.shape == (2, STEPS + 1, 2)
    for c, step in enumerate((0.25, 0.5)):
        alone = toolbox.simulate(siso_scenario(c, res.h[:, :, c], step), controller, seeds=[4, 9])
        for name in SIGNALS:
            np.testing.assert_array_equal(getattr(res, name)[..., c], getattr(alone, name), err_msg=name)
        np.testing.assert_array_equal(res.channel_bits[:, c], alone.bits)
    np.testing.assert_array_equal(res.bits, res.channel_bits.sum(axis=1))


def test_independent_packets_are_independent_and_channel_0_is_the_single_channel_draw():
    res = toolbox.simulate(mimo_scenario(), Controller(Integral()), seeds=[1, 2, 3])
    h = res.h[:, 1:]
    assert 0 < np.mean(h[..., 0] != h[..., 1])  # two draws
    assert abs(h.mean() - 0.6) < 0.05  # each at the attack's rate (1440 draws: 4 standard deviations)
    single = Network(BernoulliDoS(0.6)).arrivals(np.array([1, 2, 3]), STEPS)
    np.testing.assert_array_equal(res.h[..., 0], single)


def test_joint_packets_drop_every_channel_of_a_step_together():
    res = toolbox.simulate(mimo_scenario(packets="joint"), Controller(Integral()), seeds=[1, 2])
    np.testing.assert_array_equal(res.h[..., 0], res.h[..., 1])
    assert not res.h.all()


def test_a_disturbance_per_channel_reaches_its_channel_only():
    dist = ChannelDisturbance((PaperDisturbance(sin_start=20, sin_end=60, noise_start=100, noise_end=140),
                               NoDisturbance()))
    res = toolbox.simulate(mimo_scenario(disturbance=dist), Controller(Integral()), seeds=[5])
    assert np.abs(res.d[..., 0]).max() > 0.5 and not res.d[..., 1].any()
    alone = toolbox.simulate(siso_scenario(0, res.h[:, :, 0], 0.25, dist.disturbances[0]), Controller(Integral()),
                             seeds=[5])
    np.testing.assert_array_equal(res.y[..., 0], alone.y)


def test_metrics_have_a_row_per_channel_and_one_for_all_channels():
    res = toolbox.simulate(mimo_scenario(), Controller(Integral()), seeds=[4, 9])
    table = res.metrics()
    assert list(table.columns[:3]) == ["controller", "seed", "channel"]
    assert table["channel"].tolist() == ["0", "1", "all"] * 2
    for c, step in enumerate((0.25, 0.5)):
        alone = toolbox.simulate(siso_scenario(c, res.h[:, :, c], step), Controller(Integral()), seeds=[4, 9]).metrics()
        rows = table[table["channel"] == str(c)].reset_index(drop=True)
        for name in toolbox.metrics.METRICS:
            np.testing.assert_allclose(rows[name], alone[name], rtol=1e-13, err_msg=name)  # sums along another axis
    both = table[table["channel"] == "all"].reset_index(drop=True)
    each = [table[table["channel"] == c].reset_index(drop=True) for c in ("0", "1")]
    np.testing.assert_allclose(both["mae"], (each[0]["mae"] + each[1]["mae"]) / 2, rtol=1e-13)
    np.testing.assert_allclose(both["iae"], each[0]["iae"] + each[1]["iae"], rtol=1e-13)
    np.testing.assert_allclose(both["max_abs_error"], np.maximum(each[0]["max_abs_error"],
                                                                 each[1]["max_abs_error"]))
    np.testing.assert_allclose(both["tv_u"], each[0]["tv_u"] + each[1]["tv_u"], rtol=1e-13)
    np.testing.assert_array_equal(both["bits"], res.bits)


def test_a_channel_law_in_a_single_channel_loop_gets_a_channel_axis_of_one():
    sc = toolbox.Scenario(plant=FirstOrder(), reference=Constant(1.0), steps=50)
    res = toolbox.simulate(sc, Controller(Integral()), seeds=2)
    assert res.y.shape == (2, 51) and res.u.shape == (2, 51) and res.channel_bits is None
    assert "channel" not in res.metrics().columns
    assert abs(res.y[0, -1] - 1.0) < 1e-4  # the integral law settles on the set point


def test_a_results_file_keeps_the_channels():
    res = toolbox.simulate(mimo_scenario(), Controller(Integral()), seeds=[4, 9])
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        back = toolbox.Results.load(res.save(f"{tmp}/mimo"))
    for name in SIGNALS:
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name))
    np.testing.assert_array_equal(back.channel_bits, res.channel_bits)
    assert back.metrics().equals(res.metrics())


@dataclasses.dataclass(frozen=True, kw_only=True)
class OneChannelLaw(Law):
    """A law that keeps the base's check_channels: one output and one input only."""

    def start(self, batch, steps):
        raise AssertionError("never started on a plant with channels")


def test_a_single_channel_law_on_a_plant_with_channels_is_refused_before_the_first_step():
    with pytest.raises(ParameterError, match=r"plant channels='2 output\(s\), 2 input\(s\)'.*OneChannelLaw is a "
                                             "single-channel law"):
        toolbox.simulate(mimo_scenario(), Controller(OneChannelLaw()), seeds=1)


@dataclasses.dataclass(frozen=True)
class WrongShape(TwoFirstOrder):
    def step(self, t, y, u):
        return y[t, :, 0]


def test_a_plant_returning_one_channel_for_two_is_refused_naming_the_shape():
    sc = dataclasses.replace(mimo_scenario(), plant=WrongShape())
    with pytest.raises(ParameterError, match=r"plant.step result shape=\(2,\): expected \(2, 2\): one real number per "
                                             "realization and channel"):
        toolbox.simulate(sc, Controller(Integral()), seeds=2)


@dataclasses.dataclass(frozen=True, kw_only=True)
class OneInputOut(Integral):
    def start(self, batch, steps, ny=1, nu=1):
        return _OneRun(self.k)


class _OneRun(IntegralRun):
    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        return super().step(t, y_hat, dy_hat, u, y_star)[:, :1]


def test_a_law_returning_one_input_for_two_is_refused_naming_the_shape():
    with pytest.raises(ParameterError, match=r"law.step result shape=\(3, 1\): expected \(3, 2\)"):
        toolbox.simulate(mimo_scenario(), Controller(OneInputOut()), seeds=3)


def test_a_law_that_needs_a_square_plant_refuses_a_non_square_one():
    @dataclasses.dataclass(frozen=True)
    class TwoByThree(TwoFirstOrder):
        @property
        def nu(self):
            return 3

    sc = dataclasses.replace(mimo_scenario(), plant=TwoByThree())
    with pytest.raises(ParameterError, match="expected a square plant"):
        toolbox.simulate(sc, Controller(Integral()), seeds=1)


@pytest.mark.parametrize("change, message", [
    (dict(reference=SquareWave()), r"invalid reference='1 channel\(s\)': expected one reference per output channel: "
                                   r"2 \(toolbox.plants.ChannelReference\)"),
    (dict(disturbance=PaperDisturbance()), r"invalid disturbance='1 channel\(s\)': expected one disturbance per "
                                           "output channel: 2"),
    (dict(network=Network(quantizer=UniformQuantizer(step=(1.0, 2.0, 3.0)))),
     r"invalid network.quantizer.step=\(1.0, 2.0, 3.0\): expected one step, or one per output channel: 2 values"),
])
def test_a_scenario_whose_parts_have_other_channel_counts_than_its_plant_is_refused(change, message):
    with pytest.raises(ParameterError, match=message):
        dataclasses.replace(mimo_scenario(), **change)


def test_a_quantizer_step_per_channel_quantizes_each_channel_with_its_own_step():
    q = UniformQuantizer(step=(0.5, 2.0))
    np.testing.assert_array_equal(q(np.array([[0.74, 0.74], [-1.3, 3.1]])), [[0.5, 0.0], [-1.5, 4.0]])
    assert q.channels == 2 and UniformQuantizer(step=(0.5,)).step == 0.5 and UniformQuantizer().channels is None
    with pytest.raises(ParameterError, match=r"invalid step\[1\]=-1.0"):
        UniformQuantizer(step=(1.0, -1.0))


def test_channel_references_and_disturbances_refuse_bad_parts():
    with pytest.raises(ParameterError, match="at least two single-channel References"):
        ChannelReference((SquareWave(),))
    with pytest.raises(ParameterError, match="single-channel Disturbances"):
        ChannelDisturbance(())
    with pytest.raises(ParameterError, match="invalid network.packets='both'"):
        Network(packets="both")


def test_a_plant_held_at_its_operating_input_starts_there_and_an_incremental_law_steps_from_it():
    from toolbox.plants import QuadrupleTank

    plant = QuadrupleTank()
    level = ChannelReference((Constant(plant.operating_output[0]), Constant(plant.operating_output[1])))
    res = toolbox.simulate(toolbox.Scenario(plant=plant, reference=level, steps=60), Controller(Integral(k=0.0)),
                           seeds=1)
    np.testing.assert_array_equal(res.u[0], np.tile(plant.initial_input, (61, 1)))
    assert np.abs(res.y[0] - plant.operating_output).max() < 0.05  # Johansson's point rounded to 0.1 cm


@dataclasses.dataclass(frozen=True)
class ThreeInputs(TwoFirstOrder):
    @property
    def initial_input(self):
        return (1.0, 2.0, 3.0)


def test_an_initial_input_of_the_wrong_length_is_refused():
    sc = dataclasses.replace(mimo_scenario(), plant=ThreeInputs())
    with pytest.raises(ParameterError, match=r"plant.initial_input result shape=\(3,\)"):
        toolbox.simulate(sc, Controller(Integral()), seeds=1)
