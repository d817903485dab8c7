"""DeePC's pieces one at a time, on hand-worked numbers: the experiment's input and pairing,
recorded data, the Hankel builder, the excitation check, the reduction's maps and bounds of
its ranks, the dense QP's matrices, and a few steps of the law on a first-order plant.

Each test calls the function itself (no closed loop of a hundred steps): the numbers are
small enough to work by hand or to check against a direct formula (a pseudo-inverse, a
KKT system, a cvxpy problem of a few variables).
"""

from __future__ import annotations

import dataclasses
import math
import time

import cvxpy as cp
import numpy as np
import pytest

import toolbox.validation
from toolbox.controllers.deepc.data import (
    Experiment,
    HankelData,
    RecordedData,
    _columns,
    _selection,
    hankel,
    persistency_of_excitation,
    reduce_formulation,
)
from toolbox.controllers.deepc.qp import (
    BatchedDeePC,
    BatchSolution,
    DenseDeePC,
    DenseQP,
    DenseSolution,
    _any_finite,
    _cumulative,
    _difference_maps,
    dense_applies,
    dense_form,
    dense_hessian,
    stage_values,
)
from toolbox.controllers.solvers import SolverStatus
from toolbox.errors import ParameterError, SolverError
from toolbox.plants.base import HistoryPlant

INF = math.inf


class _FirstOrder(HistoryPlant):
    """``y(t+1) = a y(t) + b u(t) + u(t-1) / 4`` (order 2: y and the last input), initial output
    ``y0 + c t`` (so the time it is asked for shows) and initial input ``u0``."""

    def __init__(self, a=0.5, b=1.0, y0=0.0, u0=0.0, c=0.0):
        self.a, self.b, self.y0, self.u0, self.c = a, b, y0, u0, c

    @property
    def initial_input(self):
        return self.u0

    def initial_output(self, t):
        return self.y0 + self.c * t

    def step(self, t, y, u):
        return self.a * y[t] + self.b * u[t] + 0.25 * u[t - 1]


class _Diverging(HistoryPlant):
    """``y(t+1) = 1e300 y(t) + 1``: overflows to inf within a few steps."""

    def initial_output(self, t):
        return 1.0

    def step(self, t, y, u):
        return 1e300 * y[t] + 1.0


class _TwoByTwo(HistoryPlant):
    """Two decoupled first-order channels, ``y_c(t+1) = 0.5 y_c(t) + u_c(t)`` on (time, batch, channel)."""

    ny = nu = 2

    def initial_output(self, t):
        return np.zeros(2)

    def step(self, t, y, u):
        return 0.5 * y[t] + u[t]


def _experiment(**kw):
    return Experiment(plant=kw.pop("plant", _FirstOrder()), **kw)


def _error(make, *args, **kw):
    with pytest.raises(ParameterError) as err:
        make(*args, **kw)
    return err.value


# --------------------------------------------------------------------------- Experiment: fields
def test_the_smallest_allowed_values_are_accepted():
    """The lower ends of the fields' ranges are allowed: length 2, hold 1, seed 0, t0 1, noise 0,
    any amplitude above 0 (the checks' bounds, not one past them)."""
    e = _experiment(length=2, hold=1, seed=0, t0=1, noise_std=0.0, amplitude=1e-3)
    u, y = e.samples()
    assert u.shape == (2,) and y.shape == (2,) and np.all(np.abs(u) == 1e-3)


def test_the_fields_are_stored_as_plain_ints_and_floats():
    """Integer fields given as numpy integers are stored as ``int``, real fields given as integers
    as ``float`` (the form records and fingerprints see); ``from_scenario`` passes its keywords on."""
    e = _experiment(length=np.int64(5), hold=np.int64(2), seed=np.int64(3), t0=np.int64(2), amplitude=2, offset=1,
                    noise_std=0)
    for name, kind in (("length", int), ("hold", int), ("seed", int), ("t0", int), ("amplitude", float),
                       ("offset", float), ("noise_std", float)):
        assert type(getattr(e, name)) is kind, name

    class _Scenario:
        plant = _FirstOrder()

    made = Experiment.from_scenario(_Scenario, length=9, signal="uniform")
    assert made.plant is _Scenario.plant and made.length == 9 and made.signal == "uniform"


def test_a_plant_that_is_not_one_is_refused_with_the_whole_message():
    """The plant check names the field and what it expects."""
    assert str(_error(Experiment, plant=3)) == "invalid data.plant=3: expected a toolbox.plants.Plant"


@pytest.mark.parametrize("t0, n, name", [(5, 5, "data.length"), (6, 5, "data.t0"), (5, 6, "data.length")])
def test_the_memory_check_blames_the_larger_of_length_and_t0(monkeypatch, t0, n, name):
    """The run holds ``8 (2 (t0 + n + 1) + 5 n)`` bytes: at exactly the machine's memory it is
    allowed, one byte more is refused, naming ``data.t0`` only when it is larger than the length
    (a tie blames the length), and the hint says which to lower."""
    nbytes = 8 * (2 * (t0 + n + 1) + 5 * n)
    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: nbytes)
    _experiment(length=n, t0=t0)
    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: nbytes - 1)
    err = _error(_experiment, length=n, t0=t0)
    assert err.name == name and err.value == (t0 if name == "data.t0" else n)
    assert str(err).startswith(f"invalid {name}={err.value}: expected a size that fits in memory: an experiment of "
                               f"{n} samples from t0 = {t0} would take at least ")
    assert str(err).endswith(f"; lower {name}")


# --------------------------------------------------------------------------- Experiment: the input
def test_the_prbs_levels_are_offset_plus_minus_amplitude_held_hold_samples():
    """PRBS: every level is ``offset ± amplitude``, constant over blocks of ``hold`` samples
    (the last block cut to the length), and the first blocks are the seed's coin flips."""
    u = _experiment(length=7, hold=3, offset=2.0, amplitude=0.5, seed=3).input_signal()
    assert u.shape == (7,)
    assert set(np.unique(u)) <= {1.5, 2.5}
    assert u[0] == u[1] == u[2] and u[3] == u[4] == u[5]
    rng = np.random.default_rng(np.random.SeedSequence(3, spawn_key=(0,)))
    flips = rng.choice((-1.0, 1.0), size=3)  # ceil(7 / 3) levels
    np.testing.assert_array_equal(u, 2.0 + 0.5 * np.repeat(flips, 3)[:7])


def test_each_signal_draws_from_the_seed_s_own_stream():
    """The uniform and Gaussian inputs are the documented distributions scaled by amplitude
    around offset, drawn from the seed's input stream (spawn key 0) in time-major order."""
    stream = lambda: np.random.default_rng(np.random.SeedSequence(7, spawn_key=(0,)))  # noqa: E731
    u = _experiment(signal="uniform", length=5, offset=1.0, amplitude=2.0, seed=7).input_signal()
    np.testing.assert_array_equal(u, 1.0 + 2.0 * stream().uniform(-1.0, 1.0, size=5))
    g = _experiment(signal="gaussian", length=5, offset=1.0, amplitude=2.0, seed=7).input_signal()
    np.testing.assert_array_equal(g, 1.0 + 2.0 * stream().standard_normal(5))
    two = Experiment(plant=_TwoByTwo(), signal="gaussian", length=3, seed=7).input_signal()
    np.testing.assert_array_equal(two, stream().standard_normal((3, 2)))


def test_the_uniform_input_stays_within_offset_plus_minus_amplitude_and_fills_it():
    """2000 uniform draws lie in ``[offset - amplitude, offset + amplitude]`` and come within 1 %
    of both ends (the chance that 2000 draws miss an end's 1 % is 0.99^2000, about 2e-9)."""
    u = _experiment(signal="uniform", length=2000, offset=-1.0, amplitude=0.5).input_signal()
    assert u.min() >= -1.5 and u.max() <= -0.5
    assert u.min() < -1.5 + 0.01 and u.max() > -0.5 - 0.01


# --------------------------------------------------------------------------- Experiment: the run
def test_the_samples_pair_u_t_with_y_t_plus_1_from_the_plant_s_initial_histories():
    """``y_d[k] = y(t0 + k + 1)`` by the recursion from the plant's initial output at ``t0`` and
    its initial input before ``t0``, worked step by step."""
    plant = _FirstOrder(a=0.5, b=2.0, y0=1.0, u0=-2.0, c=0.1)
    e = Experiment(plant=plant, length=6, t0=4, seed=2)
    u_d, y_d = e.samples()
    np.testing.assert_array_equal(u_d, e.input_signal())
    y, u_prev = 1.0 + 0.1 * 4, -2.0  # y(t0) = initial_output(t0)
    for k in range(6):
        y = 0.5 * y + 2.0 * u_d[k] + 0.25 * u_prev
        assert y_d[k] == y
        u_prev = u_d[k]


def test_the_measurement_noise_is_added_from_its_own_stream():
    """With ``noise_std`` the outputs are the noise-free ones plus ``noise_std`` times the seed's
    noise stream (spawn key 1); the input is unchanged."""
    clean = _experiment(length=8, seed=5).samples()
    noisy = _experiment(length=8, seed=5, noise_std=0.01).samples()
    noise = np.random.default_rng(np.random.SeedSequence(5, spawn_key=(1,))).standard_normal(8)
    np.testing.assert_array_equal(noisy[0], clean[0])
    np.testing.assert_allclose(noisy[1] - clean[1], 0.01 * noise, rtol=0, atol=1e-15)


def test_the_samples_of_two_channels_are_time_by_channel():
    """A plant of two channels gives ``(length, 2)`` arrays, each channel its own recursion."""
    e = Experiment(plant=_TwoByTwo(), length=5, seed=1)
    u_d, y_d = e.samples()
    assert u_d.shape == (5, 2) and y_d.shape == (5, 2)
    y = np.zeros(2)
    for k in range(5):
        y = 0.5 * y + u_d[k]
        np.testing.assert_array_equal(y_d[k], y)


class _OneInTwoOut(HistoryPlant):
    """``y_c(t+1) = c u(t)`` for c = 1, 2: two outputs, one input."""

    ny = 2

    def initial_output(self, t):
        return np.zeros(2)

    def step(self, t, y, u):
        return u[t] * np.array([1.0, 2.0])


class _ChannelAxis(HistoryPlant):
    """``y(t+1) = y(t) / 2 + u(t)`` on channel-last histories (``channel_axis``), one channel."""

    channel_axis = True

    def step(self, t, y, u):
        if y.ndim != 3 or u.ndim != 3:
            raise ValueError("channel-last histories expected")
        return 0.5 * y[t] + u[t]


def test_a_single_channel_plant_on_channel_last_histories():
    """A plant that asks for channel-last histories gets them with one channel; its data are 1-D."""
    u_d, y_d = Experiment(plant=_ChannelAxis(), length=5, seed=3).samples()
    assert u_d.shape == (5,) and y_d.shape == (5,)
    y = 0.0
    for k in range(5):
        y = 0.5 * y + u_d[k]
        assert y_d[k] == y


class _BadInitialInput(_FirstOrder):
    @property
    def initial_input(self):
        return "off"


def test_a_plant_of_two_outputs_and_one_input_and_a_bad_initial_input():
    """One input, two outputs: the input is 1-D, the outputs ``(length, 2)``; a plant whose initial
    input is not a number is refused naming ``plant.initial_input``."""
    u_d, y_d = Experiment(plant=_OneInTwoOut(), length=4, seed=2).samples()
    assert u_d.shape == (4, 1) and y_d.shape == (4, 2)
    np.testing.assert_array_equal(y_d, u_d * [1.0, 2.0])
    err = _error(Experiment(plant=_BadInitialInput(), length=4).samples)
    assert err.name == "plant.initial_input" and err.value == "str"


def test_an_experiment_whose_outputs_overflow_is_refused():
    """Outputs that reach inf are refused (quietly computed: no overflow warning escapes)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        experiment = Experiment(plant=_Diverging(), length=5)
        err = _error(experiment.samples)
    assert err.name == "data" and err.value is experiment and err.allowed == "an experiment whose outputs stay finite"


# --------------------------------------------------------------------------- RecordedData
def test_recorded_data_take_one_column_as_one_channel_and_keep_two():
    """``(T, 1)`` becomes 1-D, ``(T, 2)`` stays 2-D, 2 samples are enough; the arrays are read-only
    and their channels are ``(ny, nu)``."""
    d = RecordedData(u=[[1.0], [2.0]], y=[3, 4])
    assert d.u.shape == (2,) and d.y.dtype == float and not d.u.flags.writeable and not d.y.flags.writeable
    assert d.channels == (1, 1)
    m = RecordedData(u=np.ones((3, 2)), y=np.ones(3))
    assert m.u.shape == (3, 2) and m.channels == (1, 2)
    u, y = m.samples()
    u[0, 0] = 5.0  # a copy
    assert m.u[0, 0] == 1.0 and np.array_equal(y, np.ones(3))


@pytest.mark.parametrize("u, y, message", [
    ("abc", [1.0, 2.0], "invalid data.u='abc': expected an array of numbers, shape (T,) or (T, channels)"),
    ([1.0, 2.0], [[1.0], [2.0, 3.0]], "invalid data.y=[[1.0], [2.0, 3.0]]: expected an array of numbers, shape (T,) "
                                      "or (T, channels)"),
    (np.ones((2, 2, 2)), [1.0, 2.0], "invalid data.u='shape (2, 2, 2)': expected shape (T,) or (T, channels): one "
                                     "row per sample, one column per channel"),
    (np.ones((2, 0)), [1.0, 2.0], "invalid data.u='shape (2, 0)': expected shape (T,) or (T, channels): one row "
                                  "per sample, one column per channel"),
    (5.0, [1.0, 2.0], "invalid data.u='1 samples': expected at least 2 samples of finite values"),
    ([1.0, 2.0], [1.0, math.nan], "invalid data.y='2 samples': expected at least 2 samples of finite values"),
    ([1.0, 2.0, 3.0], [1.0, 2.0], "invalid data.y='2 samples': expected as many as u (3)"),
])
def test_bad_recorded_data_get_their_whole_message(u, y, message):
    """Each refusal names the array and says what shape or values it needs."""
    assert str(_error(RecordedData, u=u, y=y)) == message


def test_recorded_data_are_equal_when_both_arrays_are():
    """Equality compares both arrays, and nothing else is equal to recorded data."""
    a = RecordedData(u=[1.0, 2.0], y=[3.0, 4.0])
    assert a == RecordedData(u=[1.0, 2.0], y=[3.0, 4.0])
    assert a != RecordedData(u=[1.0, 2.0], y=[3.0, 5.0]) and a != RecordedData(u=[1.0, 9.0], y=[3.0, 4.0])
    assert a != (a.u, a.y)


# --------------------------------------------------------------------------- hankel, excitation
def test_hankel_of_two_channels_on_hand_worked_numbers():
    """Depth 2 of ``x = [[1, 10], [2, 20], [3, 30]]``: block rows of consecutive samples, the
    channels of a sample consecutive, as floats; depth ``T`` gives one column; depth 0 and ``T + 1``
    are refused, naming the allowed range."""
    x = np.array([[1, 10], [2, 20], [3, 30]])
    np.testing.assert_array_equal(hankel(x, 2), [[1, 2], [10, 20], [2, 3], [20, 30]])
    assert hankel(x, 2).dtype == np.float64  # integer data give a float matrix
    np.testing.assert_array_equal(hankel(x, 3), [[1], [10], [2], [20], [3], [30]])
    assert hankel([4.0], 1).tolist() == [[4.0]]
    for depth in (0, 4):
        assert str(_error(hankel, x, depth)) == f"invalid depth={depth}: expected 1 <= depth <= len(x) = 3"
    assert _columns(np.ones(3)) == 1 and _columns(np.ones((3, 2))) == 2


def test_persistency_of_excitation_at_the_edge_of_the_sample_count():
    """Order 3 of one input needs ``T - 3 + 1 >= 3`` columns: 5 samples give a square 3 × 3
    Hankel matrix whose rank is computed (full here), 4 samples are too few; a small input
    is as exciting as a large one, and a zero input has rank 0."""
    u = 0.01 * np.array([1.0, 0.0, 0.0, 1.0, 0.0])  # rows (1, 0, 0), (0, 0, 1), (0, 1, 0) times 0.01
    assert persistency_of_excitation(u, 3) == (3, True)
    assert persistency_of_excitation(u[:4], 3) == (0, False)
    assert persistency_of_excitation(np.zeros(5), 3) == (0, False)
    two = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [-1.0, 0.0], [0.0, 2.0]])
    assert persistency_of_excitation(two, 2) == (4, True)  # 4 columns of a 4-row block Hankel matrix
    assert persistency_of_excitation(np.r_[u, u], 3, rtol=1.0) == (0, False)
    assert persistency_of_excitation(two[:4], 2) == (0, False)  # 3 columns for 2 orders of 2 inputs
    # rank 1 with an exact zero singular value: H = [[0, 0, 0, 0], [0, 0, 0, 1]]
    assert persistency_of_excitation([0.0, 0.0, 0.0, 0.0, 1.0], 2) == (1, False)
    # H = [[100, 0, 0], [0, 0, b], [0, b, 0]]: singular values 100, b, b; b = 1e-9 is below 1e-10 * 100
    assert persistency_of_excitation([100.0, 0.0, 0.0, 1e-9, 0.0], 3) == (1, False)
    assert persistency_of_excitation([100.0, 0.0, 0.0, 1e-7, 0.0], 3) == (3, True)


# --------------------------------------------------------------------------- HankelData, Reduced
def test_hankel_data_blocks_and_the_sample_count_they_need():
    """Rows ``[U_p; Y_p; U_f; Y_f]`` of depth ``L = T_ini + N`` on hand-worked data (one input,
    two outputs); exactly ``(nu + ny + 1) L - 1`` samples are enough and one fewer is refused
    with the count."""
    T_ini, N = 1, 1  # L = 2, (1 + 2) 2 = 6 columns, 7 samples
    u = np.arange(7.0)
    y = np.column_stack([10 + np.arange(7.0), 20 + np.arange(7.0)])
    d = HankelData.from_data(u, y, T_ini, N)
    assert (d.T_ini, d.N, d.nu, d.ny, d.L) == (1, 1, 1, 2, 2)
    np.testing.assert_array_equal(d.H, np.vstack([u[:6], y[:6].T, u[1:7], y[1:7].T]))
    err = _error(HankelData.from_data, u[:6], y[:6], T_ini, N)
    assert str(err) == "invalid data='6 samples': expected at least (3 + 1) (T_ini + N) - 1 = 7"


def test_the_selection_places_each_block_of_w():
    """``w = S_x x + S_theta theta = [u_ini; y_ini + sigma; u; y]`` with ``x = [sigma, u, y]``
    and ``theta = [u_ini, y_ini, y*, u(t-1)]`` (two inputs, one output, T_ini = 2, N = 3)."""
    rng = np.random.default_rng(0)
    for slack in (False, True):
        S_x, S_t = _selection(2, 3, slack, nu=2, ny=1)
        ns = 2 if slack else 0
        x, theta = rng.standard_normal(ns + 9), rng.standard_normal(4 + 2 + 3 + 2)
        sigma = x[:ns] if slack else np.zeros(2)
        want = np.concatenate([theta[:4], theta[4:6] + sigma, x[ns:]])
        np.testing.assert_array_equal(S_x @ x + S_t @ theta, want)
    one = [np.array_equal(a, b) for a, b in zip(_selection(2, 3, True), _selection(2, 3, True, nu=1, ny=1))]
    assert all(one)  # one input and one output by default


def test_the_reduced_problem_s_sizes_and_slices():
    """For two inputs, three outputs, T_ini = 2, N = 3 with a slack: 6 slack entries, 6 + 9
    planned values; theta holds 4 + 6 past values, 9 references and the 2 last inputs."""
    rng = np.random.default_rng(1)
    H = rng.standard_normal((5 * 5, 40))
    red = reduce_formulation(HankelData(H, 2, 3, nu=2, ny=3), slack=True)
    assert (red.n_sigma, red.n_x, red.n_theta, red.nu, red.ny) == (6, 21, 21, 2, 3)
    assert red.slices() == {"sigma": slice(0, 6), "u": slice(6, 12), "y": slice(12, 21), "u_ini": slice(0, 4),
                            "y_ini": slice(4, 10), "ref": slice(10, 19), "u_prev": 19}
    assert reduce_formulation(HankelData(H, 2, 3, nu=2, ny=3)).n_sigma == 0


def _with_singular_values(s, rows, cols, seed=0):
    """A ``rows × cols`` matrix with singular values ``s`` (the rest zero)."""
    rng = np.random.default_rng(seed)
    U = np.linalg.qr(rng.standard_normal((rows, rows)))[0]
    V = np.linalg.qr(rng.standard_normal((cols, cols)))[0]
    return (U[:, : len(s)] * s) @ V[:, : len(s)].T


def test_the_numerical_rank_is_relative_to_the_largest_singular_value():
    """Singular values ``(100, 1e-5, 1e-9, 0)``: at ``rank_tol = 1e-10`` the rank is 2 (the threshold
    is 1e-8, below 1e-5 and above 1e-9), at ``1e-4`` it is 1; a rank asked for up to that is a
    truncation, one above is refused with the whole message. A matrix of one nonzero entry has
    rank 1 (its other singular values exactly 0), the zero matrix rank 0."""
    H = _with_singular_values([100.0, 1e-5, 1e-9], 4, 6)
    data = HankelData(H, 1, 1)
    assert reduce_formulation(data).rank == 2
    assert reduce_formulation(data, rank_tol=1e-4).rank == 1
    assert reduce_formulation(data, rank=2).rank == 2 and reduce_formulation(data, rank=1).rank == 1
    assert str(_error(reduce_formulation, data, rank=3)) == ("invalid rank=3: expected at most the data matrix's "
                                                             "numerical rank 2 (a truncation)")
    assert reduce_formulation(HankelData(np.zeros((4, 6)), 1, 1)).rank == 0
    one = np.zeros((4, 6))
    one[0, 0] = 0.5
    assert reduce_formulation(HankelData(one, 1, 1)).rank == 1
    with_yf = HankelData(np.vstack([one[:3], np.ones((1, 6))]), 1, 1)  # Z = the first 3 rows: rank 1
    assert reduce_formulation(with_yf, regularizer="projection").rank == 1
    assert _error(reduce_formulation, data, regularizer="l1").name == "regularizer"


def _trajectory_theta(red, H, g):
    """``(x, theta)`` of the data column combination ``w = H g`` (no slack, zero reference)."""
    sl, w = red.slices(), H @ g
    nz = red.T_ini * (red.nu + red.ny)
    theta = np.concatenate([w[:nz], np.zeros(red.N * red.ny + red.nu)])
    return w[nz:], theta, sl


@pytest.mark.parametrize("regularizer", ["norm", "projection"])
def test_the_hard_rows_are_the_data_s_range_and_the_dropped_rows_its_consistency(regularizer):
    """On exact data of ``y(t+1) = 0.5 y(t) + u(t) + u(t-1) / 4`` (the paired map
    ``u(k) -> y(k+1)`` is of order n = 1, ``(z + 1/4) / (z - 1/2)``) with T_ini = 4, N = 1 (more
    hard rows, 10 - (L + n) = 4, than decision variables, 2): every ``w = H g`` satisfies the kept
    rows and the dropped rows to rounding, the kept rows are orthonormal, one per planned output
    (N ny = 1), and the T_ini - n = 3 others are the consistency rows; a ``y_ini`` off the
    trajectory breaks them."""
    u_d, y_d = _experiment(plant=_FirstOrder(a=0.5, b=1.0), length=60, seed=3).samples()
    data = HankelData.from_data(u_d, y_d, 4, 1)
    red = reduce_formulation(data, regularizer=regularizer)
    assert red.A_x.shape == (1, 2) and red.A_theta.shape == (1, red.n_theta) and red.consistency.shape[0] == 3
    np.testing.assert_allclose(red.A_x @ red.A_x.T, np.eye(1), rtol=0, atol=1e-14)
    rng = np.random.default_rng(2)
    for _ in range(3):
        x, theta, sl = _trajectory_theta(red, data.H, rng.standard_normal(data.H.shape[1]))
        scale = np.max(np.abs(theta))
        assert np.max(np.abs(red.A_x @ x + red.A_theta @ theta)) < 1e-12 * scale
        assert np.max(np.abs(red.consistency @ theta)) < 1e-12 * scale
        # the kept row fixes y(t+1) = 0.5 y(t) + u(t) + 0.25 u(t-1) for the last sample of the window
        u0 = x[sl["u"]][0]
        y1 = np.linalg.solve(red.A_x[:, sl["y"]], -red.A_theta @ theta - red.A_x[:, sl["u"]] @ [u0])[0]
        u_ini, y_ini = theta[sl["u_ini"]], theta[sl["y_ini"]]
        assert y1 == pytest.approx(0.5 * y_ini[-1] + u0 + 0.25 * u_ini[-1], abs=1e-12)
        theta[sl["y_ini"]][0] += 1.0
        assert np.max(np.abs(red.consistency @ theta)) > 0.1
    assert red.R_x is None and red.R_theta is None if regularizer == "projection" else red.R_x is not None


def test_the_norm_regularizer_is_the_least_norm_g():
    """``||R_x x + R_theta theta||^2 = min {||g||^2 : H g = w} = ||H^+ w||^2`` for ``w`` in the
    range of ``H`` (here a full-row-rank ``H``: every ``w``), with ``H^+`` numpy's pseudo-inverse."""
    rng = np.random.default_rng(4)
    H = rng.standard_normal((4, 9))
    red = reduce_formulation(HankelData(H, 1, 1))
    assert red.A_x.shape == (0, 2) and red.A_theta.shape == (0, 4) and red.consistency.shape == (0, 4)
    for _ in range(3):
        w = rng.standard_normal(4)
        x, theta = w[2:], np.concatenate([w[:2], [0.0, 0.0]])
        got = red.R_x @ x + red.R_theta @ theta
        assert got @ got == pytest.approx(np.sum((np.linalg.pinv(H) @ w) ** 2), rel=1e-12)


def test_the_projection_regularizer_is_the_least_off_row_space_part_of_g():
    """``||R w||^2 = min {||(I - Pi) g||^2 : H g = w}`` (``Pi`` the projector on the row space of
    ``Z = [U_p; Y_p; U_f]``), from the KKT system of that least-squares problem, on a full-row-rank
    ``H`` of random data; the hard rows are then none."""
    rng = np.random.default_rng(5)
    H = rng.standard_normal((6, 12))  # T_ini = 1, N = 1, one input, two outputs: Z is 4 rows, Y_f 2
    red = reduce_formulation(HankelData(H, 1, 1, nu=1, ny=2), regularizer="projection")
    assert red.A_x.shape[0] == 0 and red.R_x.shape == (2, 3) and red.rank == 4
    Z = H[:4]
    M = np.eye(12) - np.linalg.pinv(Z) @ Z  # I - Pi
    K = np.block([[2 * M, H.T], [H, np.zeros((6, 6))]])
    for _ in range(3):
        w = rng.standard_normal(6)
        g = np.linalg.solve(K, np.concatenate([np.zeros(12), w]))[:12]
        best = g @ M @ g
        x = w[3:]  # [u; y] of the plan
        theta = np.concatenate([w[:3], np.zeros(2 + 1)])
        got = red.R_x @ x + red.R_theta @ theta
        assert got @ got == pytest.approx(best, rel=1e-10)


def test_the_projection_rank_counts_against_the_largest_singular_value_of_z():
    """The regularizer's rank threshold is ``rank_tol`` times Z's largest singular value (100 here,
    the others 1): a residual ``Y_f (I - Pi)`` of size 1e-4 is a hard row at ``rank_tol = 1e-5``
    (threshold 1e-3) and a regularizer row at ``1e-8`` (threshold 1e-6). With ``Z = 0`` the
    threshold is 0 and the output row is a hard row too; with a Z of one singular value 0.5 it is a
    regularizer row."""
    Z = _with_singular_values([100.0, 1.0, 1.0], 3, 8)
    rng = np.random.default_rng(6)
    Yf = rng.standard_normal((1, 3)) @ Z + 1e-4 * _with_singular_values([1.0], 1, 8, seed=1) @ (
        np.eye(8) - np.linalg.pinv(Z) @ Z)
    data = HankelData(np.vstack([Z, Yf]), 1, 1)
    red = reduce_formulation(data, regularizer="projection", rank_tol=1e-5)
    assert red.rank == 3 and red.R_x is None and red.A_x.shape[0] == 1
    red = reduce_formulation(data, regularizer="projection", rank_tol=1e-8)
    assert red.R_x is not None and red.A_x.shape[0] == 0
    red = reduce_formulation(HankelData(np.vstack([np.zeros((3, 8)), Yf]), 1, 1), regularizer="projection")
    assert red.rank == 0 and red.R_x is None and red.A_x.shape[0] + red.consistency.shape[0] == 4
    # Z of rank 1, its only singular value 0.5 (the others exactly 0): the output row is a regularizer row
    single = np.zeros((3, 8))
    single[0, 0] = 0.5
    red = reduce_formulation(HankelData(np.vstack([single, Yf]), 1, 1), regularizer="projection")
    assert red.rank == 1 and red.R_x is not None


@pytest.mark.parametrize("regularizer", ["norm", "projection"])
def test_a_data_matrix_with_fewer_columns_than_rows_constrains_every_other_direction(regularizer):
    """``H`` of one column and six rows (T_ini = 1, N = 2): ``w`` must be a multiple of it, so the
    hard rows and the dropped rows together are the 5 directions orthogonal to it, and both hold on
    every multiple."""
    rng = np.random.default_rng(13)
    H = rng.standard_normal((6, 1))
    red = reduce_formulation(HankelData(H, 1, 2), regularizer=regularizer)
    assert red.rank == 1 and red.A_x.shape[0] + red.consistency.shape[0] == 5
    w = 2.5 * H[:, 0]
    x, theta = w[2:], np.concatenate([w[:2], np.zeros(3)])
    np.testing.assert_allclose(red.A_x @ x + red.A_theta @ theta, 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(red.consistency @ theta, 0.0, rtol=0, atol=1e-12)


def test_hard_rows_with_a_small_decision_part_are_dropped_by_row_tol():
    """A hard row whose decision-variable part is below ``row_tol`` is a consistency row: with
    ``row_tol`` above every part, all hard rows are dropped."""
    u_d, y_d = _experiment(plant=_FirstOrder(), length=40, seed=2).samples()
    data = HankelData.from_data(u_d, y_d, 2, 2)
    kept = reduce_formulation(data)
    dropped = reduce_formulation(data, row_tol=2.0)  # the parts are at most 1 (orthonormal rows)
    assert kept.A_x.shape[0] == 2 and dropped.A_x.shape[0] == 0
    assert dropped.consistency.shape[0] == kept.consistency.shape[0] + 2


# --------------------------------------------------------------------------- the QP's pieces (qp.py)
def _reduced(kind="siso", slack=False, regularizer="norm", T_ini=2, N=3):
    """A small reduced problem: ``"siso"`` exact data of the first-order plant (hard rows fix y),
    ``"mimo"`` noisy data of the two decoupled channels (no hard rows, a regularizer)."""
    if kind == "siso":
        u_d, y_d = _experiment(plant=_FirstOrder(), length=40, seed=1).samples()
    else:
        u_d, y_d = Experiment(plant=_TwoByTwo(), length=60, seed=1, noise_std=0.05).samples()
    return reduce_formulation(HankelData.from_data(u_d, y_d, T_ini, N), slack=slack, regularizer=regularizer)


def _literal_cost(red, x, theta, *, q, w, lambda_g, lambda_y, incremental, l1=False):
    """The documented cost of plan ``x`` at ``theta``, summed term by term, and the plan's
    inputs and input changes ``(cost, U, ΔU)`` (``(N, nu)`` arrays)."""
    sl, N, nu, ny = red.slices(), red.N, red.nu, red.ny
    xu, xy = x[sl["u"]].reshape(N, nu), x[sl["y"]].reshape(N, ny)
    ref = theta[sl["ref"]].reshape(N, ny)
    u_prev = theta[sl["u_prev"] : sl["u_prev"] + nu]
    if incremental:
        U, dU, Y = u_prev + np.cumsum(xu, axis=0), xu, np.cumsum(xy, axis=0)
    else:
        U, dU, Y = xu, np.diff(np.vstack([u_prev, xu]), axis=0), xy
    cost = np.sum(np.asarray(q) * (ref - Y) ** 2) + np.sum(np.asarray(w) * dU**2)
    if lambda_g > 0 and red.R_x is not None:
        r = red.R_x @ x + red.R_theta @ theta
        cost += lambda_g * r @ r
    sigma = x[sl["sigma"]]
    cost += lambda_y * (np.sum(np.abs(sigma)) if l1 else sigma @ sigma)
    return cost, U, dU


def test_the_difference_and_running_sum_maps_on_hand_worked_numbers():
    """``Δu = D_x u + D_theta theta``: ``Δu_0 = u_0 - u(t-1)``, ``Δu_k = u_k - u_{k-1}`` per input (two
    inputs, N = 2); the running sums are block lower-triangular; a weight or bound is repeated
    per stage."""
    red = _reduced("mimo", T_ini=1, N=2)
    Dx, Dt = _difference_maps(red)
    np.testing.assert_array_equal(Dx, [[1, 0, 0, 0], [0, 1, 0, 0], [-1, 0, 1, 0], [0, -1, 0, 1]])
    theta = np.arange(red.n_theta, dtype=float)
    first = red.slices()["u_prev"]
    np.testing.assert_array_equal(Dt @ theta, [-theta[first], -theta[first + 1], 0.0, 0.0])
    np.testing.assert_array_equal(_cumulative(3, 1), np.tril(np.ones((3, 3))))
    np.testing.assert_array_equal(_cumulative(2, 2) @ [1.0, 10.0, 2.0, 20.0], [1.0, 10.0, 3.0, 30.0])
    np.testing.assert_array_equal(stage_values(2.0, 3, 1), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(stage_values((1.0, INF), 2, 2), [1.0, INF, 1.0, INF])
    assert _any_finite((INF, 1.0)) and not _any_finite(INF) and not _any_finite((-INF, INF))


@pytest.mark.parametrize("incremental", [False, True], ids=["absolute", "incremental"])
@pytest.mark.parametrize("kind, weights", [("siso", dict(q=2.0, w=0.3)), ("mimo", dict(q=(1.0, 2.0), w=(0.1, 0.4)))])
def test_the_dense_form_is_the_documented_cost(incremental, kind, weights):
    """``x'Px + 2 (C theta)'x`` is the cost of plan ``x`` minus that of ``x = 0`` (the constant in
    theta), term by term: tracking, input change, regularizer and slack; and ``U_x, U_theta`` and
    ``D_x, D_theta`` give the plan's inputs and input changes."""
    red = _reduced(kind, slack=True)
    kw = dict(weights, lambda_g=0.5, lambda_y=5.0, incremental=incremental)
    P, C, (Ux, Ut), (Dx, Dt) = dense_form(red, **kw)
    rng = np.random.default_rng(7)
    for _ in range(3):
        x, theta = rng.standard_normal(red.n_x), rng.standard_normal(red.n_theta)
        cost, U, dU = _literal_cost(red, x, theta, **kw)
        base = _literal_cost(red, np.zeros(red.n_x), theta, **kw)[0]
        assert x @ P @ x + 2 * (C @ theta) @ x == pytest.approx(cost - base, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(Ux @ x + Ut @ theta, U.ravel(), rtol=0, atol=1e-14)
        np.testing.assert_allclose(Dx @ x + Dt @ theta, dU.ravel(), rtol=0, atol=1e-14)


def test_the_dense_hessian_lives_on_the_hard_rows_null_space():
    """``x = X_p theta + Z z`` satisfies the hard rows for every ``z`` and ``theta``; ``Z`` is an
    orthonormal basis of their null space, ``H = 2 Z'PZ`` (symmetric); without hard rows ``Z = I``."""
    red = _reduced("siso")
    kw = dict(q=1.0, w=0.1, lambda_g=0.0, lambda_y=0.0, incremental=False)
    H, Z, Xp = dense_hessian(red, **kw)
    k, n = red.A_x.shape
    assert Z.shape == (n, n - k)
    np.testing.assert_allclose(Z.T @ Z, np.eye(n - k), rtol=0, atol=1e-14)
    rng = np.random.default_rng(8)
    theta, z = rng.standard_normal(red.n_theta), rng.standard_normal(n - k)
    np.testing.assert_allclose(red.A_x @ (Xp @ theta + Z @ z) + red.A_theta @ theta, 0.0, rtol=0, atol=1e-12)
    P = dense_form(red, **kw)[0]
    np.testing.assert_allclose(H, 2 * Z.T @ P @ Z, rtol=1e-14, atol=1e-14)
    assert np.array_equal(H, H.T)
    free = _reduced("mimo")
    H, Z, Xp = dense_hessian(free, **kw)
    assert np.array_equal(Z, np.eye(free.n_x)) and not Xp.any()


def test_when_the_dense_path_applies():
    """It needs a QP: an l1 slack that is used (weight > 0 and a slack in the problem) is not one;
    an unused l1 slack is no obstacle. And a positive definite Hessian: ``w = 0`` on noisy data
    (no hard rows, nothing weighs u) leaves it singular; ``rtol`` is the eigenvalue threshold, and
    with ``w > 0`` a Hessian below it is called ill-conditioned, not singular."""
    red, plain = _reduced("mimo", slack=True), _reduced("mimo")
    kw = dict(q=1.0, w=0.1, lambda_g=0.0, lambda_y=1.0, incremental=False)
    assert dense_applies(red, slack_norm="l1", **kw) == "a quadratic program (slack_norm='l1' is not one)"
    assert dense_applies(red, slack_norm="l1", **(kw | dict(lambda_y=0.0, lambda_g=1.0))) is None
    assert dense_applies(plain, slack_norm="l1", **kw) is None
    assert dense_applies(red, slack_norm="l2", **kw) is None
    singular = ("a strictly convex problem (its Hessian is singular here; w > 0 makes it positive definite)")
    assert dense_applies(plain, slack_norm="l2", **(kw | dict(w=0.0))) == singular
    H = dense_hessian(plain, **(kw | dict(w=1e-3)))[0]
    ev = np.linalg.eigvalsh(H)
    rtol = 2 * ev[0] / ev[-1]
    assert dense_applies(plain, slack_norm="l2", **(kw | dict(w=1e-3)), rtol=rtol) == (
        f"a well-conditioned strictly convex problem (its Hessian's smallest eigenvalue is below {rtol:g} times "
        "its largest here; a larger w relative to q raises it)")
    assert dense_applies(plain, slack_norm="l2", **(kw | dict(w=1e-3)), rtol=0.5 * ev[0] / ev[-1]) is None
    with pytest.raises(SolverError, match=r"^the dense DeePC path needs a strictly convex problem"):
        DenseDeePC(plain, 1, q=1.0, w=0.0, lambda_g=0.0, lambda_y=0.0, u_min=-INF, u_max=INF, du_max=INF,
                   incremental=False)


TIGHT = dict(tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-14)


def _literal_solution(red, theta, *, q, w, lambda_g, lambda_y, incremental, u_min, u_max, du_max, l1=False):
    """The documented problem written out in cvxpy for one ``theta`` (Clarabel at tolerance 1e-14)."""
    sl, N, nu, ny = red.slices(), red.N, red.nu, red.ny
    x = cp.Variable(red.n_x)
    xu, xy = cp.reshape(x[sl["u"]], (N, nu), order="C"), cp.reshape(x[sl["y"]], (N, ny), order="C")
    ref = theta[sl["ref"]].reshape(N, ny)
    u_prev = theta[sl["u_prev"] : sl["u_prev"] + nu]
    low, up = np.tril(np.ones((N, N))), np.eye(N) - np.eye(N, k=-1)
    if incremental:
        U, dU, Y = u_prev[None, :] + low @ xu, xu, low @ xy
    else:
        U, dU, Y = xu, up @ xu - np.r_[[u_prev], np.zeros((N - 1, nu))], xy
    cost = cp.sum(cp.multiply(np.broadcast_to(q, (N, ny)), cp.square(ref - Y)))
    cost += cp.sum(cp.multiply(np.broadcast_to(w, (N, nu)), cp.square(dU)))
    if lambda_g > 0 and red.R_x is not None:
        cost += lambda_g * cp.sum_squares(red.R_x @ x + red.R_theta @ theta)
    if red.n_sigma:
        sigma = x[sl["sigma"]]
        cost += lambda_y * (cp.norm1(sigma) if l1 else cp.sum_squares(sigma))
    cons = [red.A_x @ x + red.A_theta @ theta == 0] if red.A_x.shape[0] else []
    du = np.asarray(du_max, dtype=float)
    for bound, expr, upper in ((u_max, U, True), (u_min, U, False), (du, dU, True), (-du, dU, False)):
        b = np.broadcast_to(np.asarray(bound, dtype=float), (N, nu))
        keep = np.isfinite(b)
        if keep.any():
            cons.append(expr[keep] <= b[keep] if upper else expr[keep] >= b[keep])
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver="CLARABEL", **TIGHT)
    assert prob.status == "optimal"
    return x.value


# (kind, incremental, weights and bounds): a SISO problem with hard rows and both bounds acting; two channels with a
# regularizer, a slack, per-channel weights and bounds with an infinite entry
CASES = {
    "siso-absolute": ("siso", False, dict(q=1.0, w=0.1, lambda_g=0.0, lambda_y=0.0, u_min=-0.3, u_max=0.5,
                                          du_max=0.2)),
    "siso-incremental": ("siso", True, dict(q=2.0, w=0.05, lambda_g=0.0, lambda_y=0.0, u_min=-0.3, u_max=0.5,
                                            du_max=0.2)),
    "mimo-absolute": ("mimo", False, dict(q=(1.0, 2.0), w=(0.1, 0.3), lambda_g=0.7, lambda_y=50.0,
                                          u_min=(-0.4, -INF), u_max=(0.4, 0.3), du_max=(INF, 0.15))),
    "mimo-incremental": ("mimo", True, dict(q=(1.0, 2.0), w=(0.1, 0.3), lambda_g=0.7, lambda_y=50.0,
                                            u_min=(-0.4, -INF), u_max=(0.4, 0.3), du_max=(INF, 0.15))),
}


def _case(name, B=2, seed=9):
    kind, incremental, kw = CASES[name]
    red = _reduced(kind, slack=kind == "mimo")
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-1.0, 1.0, (B, red.n_theta))
    sl = red.slices()
    theta[:, sl["ref"]] *= 3.0  # a far reference: the bounds act
    theta[:, sl["u_prev"] : sl["u_prev"] + red.nu] = rng.uniform(-0.1, 0.1, (B, red.nu))
    return red, dict(kw, incremental=incremental), theta


@pytest.mark.parametrize("name", list(CASES))
def test_the_dense_and_the_cvxpy_problem_solve_the_documented_problem(name):
    """Both paths give the plan of the problem written out term by term (Clarabel at 1e-14 on
    the literal problem): the dense path to 1e-8 (it is at the vertex, the reference near it),
    the cvxpy path to 1e-6, and polished to 1e-8; some bound is active in every case."""
    red, kw, theta = _case(name)
    want = np.array([_literal_solution(red, th, **kw) for th in theta])
    sl = red.slices()
    dense = DenseDeePC(red, 2, **kw).solve(theta)
    assert np.all(dense.status == SolverStatus.OPTIMAL) and np.all(dense.solved)
    np.testing.assert_allclose(np.hstack([dense.sigma, dense.u, dense.y]), want, rtol=0, atol=1e-8)
    problem = BatchedDeePC(red, 2, slack_norm="l2", solver="CLARABEL", solver_options=TIGHT, **kw)
    begin = time.perf_counter()
    cvx = problem.solve(theta)
    assert 0 < cvx.wall_time <= time.perf_counter() - begin
    assert cvx.solved and cvx.polished is None and cvx.iterations > 0
    np.testing.assert_allclose(cvx.u, want[:, sl["u"]], rtol=0, atol=1e-6)
    pol = BatchedDeePC(red, 2, slack_norm="l2", solver="CLARABEL", polish=True, **kw).solve(theta)
    assert np.all(pol.polished)
    np.testing.assert_allclose(np.hstack([pol.sigma, pol.u, pol.y]), want, rtol=0, atol=1e-8)
    _, U, dU = _literal_cost(red, want[0], theta[0], **{k: kw[k] for k in ("q", "w", "lambda_g", "lambda_y",
                                                                             "incremental")})
    at = (np.isclose(U, np.broadcast_to(kw["u_max"], U.shape), atol=1e-7)
          | np.isclose(U, np.broadcast_to(kw["u_min"], U.shape), atol=1e-7)
          | np.isclose(np.abs(dU), np.broadcast_to(kw["du_max"], dU.shape), atol=1e-7))
    assert at.any()


def test_the_cvxpy_problem_s_solver_options_l1_slack_and_failure():
    """The options are the solver's defaults with the overrides on top (OSQP's for OSQP); an l1
    slack is the documented 1-norm; a solver that is not installed is refused by name; a problem
    no input can satisfy is reported as cvxpy's status, with NaN plans."""
    from toolbox.controllers.deepc.qp import CLARABEL_DEFAULTS, OSQP_DEFAULTS

    red, kw, theta = _case("mimo-absolute")
    common = dict(kw, slack_norm="l1")
    prob = BatchedDeePC(red, 2, solver="OSQP", solver_options={"eps_abs": 1e-9, "eps_rel": 1e-9}, **common)
    assert prob.options == OSQP_DEFAULTS | {"eps_abs": 1e-9, "eps_rel": 1e-9}
    assert BatchedDeePC(red, 1, solver="CLARABEL", **common).options == CLARABEL_DEFAULTS
    sol = BatchedDeePC(red, 2, solver="CLARABEL", solver_options=TIGHT, **common).solve(theta)
    want = np.array([_literal_solution(red, th, l1=True, **kw) for th in theta])
    np.testing.assert_allclose(np.hstack([sol.sigma, sol.u, sol.y]), want, rtol=0, atol=1e-6)
    assert np.abs(want[:, red.slices()["sigma"]]).min() < 1e-9  # the 1-norm zeroes some slack entries
    with pytest.raises(SolverError) as err:
        BatchedDeePC(red, 1, solver="NOPE", **common)
    assert str(err.value).startswith("cvxpy solver NOPE is not installed; installed: [")
    bad = theta.copy()
    bad[:, red.slices()["u_prev"] + 1] = 5.0  # input 2 from 5 by steps of at most 0.15 cannot reach u_max = 0.3
    fail = BatchedDeePC(red, 2, solver="CLARABEL", **dict(kw, slack_norm="l2")).solve(bad)
    assert fail.status.startswith("infeasible") and not fail.solved and np.all(np.isnan(fail.u))
    limited = BatchedDeePC(red, 2, solver="CLARABEL", solver_options={"max_iter": 1}, polish=True,
                           **dict(kw, slack_norm="l2")).solve(theta)
    assert limited.status == "user_limit" and np.all(np.isnan(limited.u)) and limited.polished is None


def test_a_regularizer_weight_without_regularizer_rows_changes_nothing():
    """The projection regularizer vanishes on exact data (no rows): a weight on it leaves the cvxpy
    problem's plan as without it."""
    red = _reduced("siso", regularizer="projection")
    assert red.R_x is None
    theta = _case("siso-absolute")[2]
    kw = dict(q=1.0, w=0.1, lambda_y=0.0, slack_norm="l2", u_min=-0.3, u_max=0.5, du_max=0.2, solver="CLARABEL",
              solver_options=TIGHT)
    with_weight = BatchedDeePC(red, 2, lambda_g=5.0, **kw).solve(theta)
    without = BatchedDeePC(red, 2, lambda_g=0.0, **kw).solve(theta)
    assert with_weight.solved and np.array_equal(with_weight.u, without.u)


def test_a_batch_solution_is_solved_when_optimal_or_inaccurate():
    """The cvxpy statuses that count as solved are ``optimal`` and ``optimal_inaccurate``; on the dense
    path OPTIMAL and INACCURATE."""
    z = np.zeros((1, 1))
    for status, solved in (("optimal", True), ("optimal_inaccurate", True), ("infeasible", False),
                           ("solver_error", False)):
        assert BatchSolution(z, z, z, status, 1, 0.0, None).solved is solved
    codes = np.array([SolverStatus.OPTIMAL, SolverStatus.INACCURATE, SolverStatus.INFEASIBLE, SolverStatus.NOT_SOLVED])
    np.testing.assert_array_equal(DenseSolution(z, z, z, codes, z, z).solved, [True, True, False, False])


def test_the_dense_problem_s_rows_are_the_finite_bounds():
    """Rows of ``u`` for finite ``u`` bounds (both sides, infinite where a side is free), then rows of
    ``Δu`` (``±du_max``); none without bounds; settings reach DAQP's workspaces."""
    red = _reduced("siso")
    kw = dict(q=1.0, w=0.1, lambda_g=0.0, lambda_y=0.0, incremental=False)
    N = red.N
    free = DenseDeePC(red, 1, u_min=-INF, u_max=INF, du_max=INF, **kw).qp
    assert free.A.shape == (0, free.n_z) and free.low.shape == (0,)
    up = DenseDeePC(red, 1, u_min=-INF, u_max=0.5, du_max=INF, **kw).qp
    np.testing.assert_array_equal(up.low, np.full(N, -INF))
    np.testing.assert_array_equal(up.high, np.full(N, 0.5))
    low = DenseDeePC(red, 1, u_min=-0.5, u_max=INF, du_max=INF, **kw).qp
    np.testing.assert_array_equal(low.low, np.full(N, -0.5))
    both = DenseDeePC(red, 1, u_min=-0.3, u_max=0.5, du_max=0.2, **kw)
    qp = both.qp
    np.testing.assert_array_equal(qp.low, np.r_[np.full(N, -0.3), np.full(N, -0.2)])
    np.testing.assert_array_equal(qp.high, np.r_[np.full(N, 0.5), np.full(N, 0.2)])
    # the rows are u and Δu of x = Xp theta + Z z
    P, C, (Ux, Ut), (Dx, Dt) = dense_form(red, **kw)
    H, Z, Xp = dense_hessian(red, **kw)
    rng = np.random.default_rng(3)
    theta, z = rng.standard_normal(red.n_theta), rng.standard_normal(qp.n_z)
    x = Xp @ theta + Z @ z
    np.testing.assert_allclose(qp.A @ z + qp.O @ theta, np.r_[Ux @ x + Ut @ theta, Dx @ x + Dt @ theta], atol=1e-12)
    np.testing.assert_allclose(qp.F @ theta, 2 * Z.T @ (P @ Xp + C) @ theta, atol=1e-12)
    assert (qp.batch, qp.m) == (1, 2 * N)
    both.configure(iter_limit=7)
    assert qp.settings["iter_limit"] == 7


def test_the_dense_problem_re_solves_when_the_held_working_set_breaks():
    """Steps at one ``theta`` hold its working set; at a reference half as far the held set's
    point breaks the conditions and the step is re-solved: the plan is the documented problem's."""
    red, kw, theta = _case("siso-absolute")
    problem = DenseDeePC(red, 2, **kw)
    for _ in range(3):
        problem.solve(theta)
    moved = theta.copy()
    moved[:, red.slices()["ref"]] *= 0.2
    got = problem.solve(moved)
    want = np.array([_literal_solution(red, th, **kw) for th in moved])
    np.testing.assert_allclose(np.hstack([got.sigma, got.u, got.y]), want, rtol=0, atol=1e-8)


def test_the_dense_problem_solves_only_the_rows_asked_for():
    """Realizations outside ``rows`` are NOT_SOLVED with NaN plans, -1 iterations and NaN time."""
    red, kw, theta = _case("siso-absolute", B=3)
    sol = DenseDeePC(red, 3, **kw).solve(theta, rows=[0, 2])
    np.testing.assert_array_equal(sol.status, [SolverStatus.OPTIMAL, SolverStatus.NOT_SOLVED, SolverStatus.OPTIMAL])
    assert np.all(np.isnan(sol.u[1])) and sol.iterations[1] == -1 and np.isnan(sol.solve_time[1])
    assert np.all(np.isfinite(sol.u[[0, 2]])) and sol.sigma.shape == (3, 0)


def test_the_polish_keeps_a_kkt_point_and_refuses_a_wrong_guess():
    """Started at the optimum the polish returns it (accepted); started where the guessed active
    set is wrong (the unconstrained optimum, outside the bounds) it keeps the point it was given."""
    red, kw, theta = _case("siso-absolute")
    want = np.array([_literal_solution(red, th, **kw) for th in theta])
    qp = DenseQP(red, **kw)
    X, ok = qp.polish(want + 1e-10, theta)
    assert np.all(ok)
    np.testing.assert_allclose(X, want, rtol=0, atol=1e-9)
    start = np.zeros_like(want)
    X, ok = qp.polish(start, theta)
    assert not ok.any() and np.array_equal(X, start)
    far = theta.copy()
    far[:, red.slices()["ref"]] = 30.0  # the unconstrained optimum breaks u_max by far more than 1
    X, ok = qp.polish(start, far)
    assert not ok.any()


def test_the_polish_refuses_a_bound_guessed_active_whose_multiplier_is_negative():
    """Near a zero reference the optimum is inside the bounds; a point with ``u_0`` at ``u_max``
    makes the polish guess that bound active: its KKT point is feasible but the bound's
    multiplier is negative (and small with q = 0.01: a tolerance near 1 would take it), so the point
    given is kept."""
    red = _reduced("siso")
    kw = dict(q=0.01, w=0.1, lambda_g=0.0, lambda_y=0.0, incremental=False, u_min=-0.3, u_max=0.5, du_max=INF)
    theta = np.zeros((1, red.n_theta))
    theta[0, red.slices()["ref"]] = 0.05
    want = _literal_solution(red, theta[0], **kw)
    sl = red.slices()
    assert np.all(np.abs(want[sl["u"]]) < 0.2)  # inside the bounds
    start = want.copy()
    start[sl["u"].start] = 0.5
    qp = DenseQP(red, **kw)
    X, ok = qp.polish(start[None, :], theta)
    assert not ok[0] and np.array_equal(X[0], start)
    X, ok = qp.polish(want[None, :], theta)
    assert ok[0]


def test_the_polish_without_bounds_and_past_a_singular_kkt_system():
    """Without bounds the polish solves the equality-constrained KKT system (accepted, a bool per
    row). A row whose KKT system is singular keeps its point and the next rows are still polished:
    ``min x_1^2`` (x_2 free) s.t. ``x_2 <= 1`` has a singular system with no active bound and a
    regular one with ``x_2`` at its bound."""
    red, kw, theta = _case("siso-absolute")
    free = dict(kw, u_min=-INF, u_max=INF, du_max=INF)
    want = np.array([_literal_solution(red, th, **free) for th in theta])
    X, ok = DenseQP(red, **free).polish(want, theta)
    assert ok.dtype == bool and np.all(ok)
    np.testing.assert_allclose(X, want, rtol=0, atol=1e-9)
    qp = DenseQP(red, **kw)
    nt = red.n_theta
    qp.P, qp.C, qp.A, qp.Bq = np.diag([1.0, 0.0]), np.zeros((2, nt)), np.zeros((0, 2)), np.zeros((0, nt))
    qp.G, qp.h0, qp.Ht = np.array([[0.0, 1.0]]), np.array([1.0]), np.zeros((1, nt))
    X, ok = qp.polish(np.array([[0.3, -5.0], [0.3, 1.0]]), np.zeros((2, nt)))
    np.testing.assert_array_equal(ok, [False, True])
    np.testing.assert_array_equal(X, [[0.3, -5.0], [0.0, 1.0]])


def test_the_polish_keeps_one_of_two_rows_with_the_same_coefficients():
    """``u_0 <= u_max`` and ``u_0 - u(t-1) <= du_max`` have the same coefficients in x: of two such
    rows only the first is kept, and rows independent of the hard rows stay."""
    red = _reduced("siso")
    qp = DenseQP(red, q=1.0, w=0.1, lambda_g=0.0, lambda_y=0.0, incremental=False, u_min=-INF, u_max=1.0,
                 du_max=1.0)
    N = red.N
    # rows: u_k <= 1 (N), Δu_k <= 1 (N), -Δu_k <= 1 (N); row 0 and row N are both u_0
    np.testing.assert_array_equal(qp._independent(np.array([0, N])), [0])
    np.testing.assert_array_equal(qp._independent(np.array([N, 0])), [N])
    np.testing.assert_array_equal(qp._independent(np.array([0, 1])), [0, 1])
    np.testing.assert_array_equal(qp._independent(np.array([N, 2 * N])), [N])  # -Δu_0 is Δu_0's row negated


# --------------------------------------------------------------------------- the law (law.py), a few steps
def _law(**kw):
    from toolbox.controllers.deepc.law import DeePCLaw

    data = kw.pop("data", None) or _experiment(plant=_FirstOrder(), length=40, seed=1,
                                               noise_std=kw.pop("noise_std", 0.0))
    return DeePCLaw(data=data, **({"T_ini": 2, "N": 3} | kw))


def _window_theta(law, t, y_hat, u, y_star):
    """Realization by realization, the documented ``theta`` at step ``t`` of single-channel
    histories: ``u(t-T_ini) ... u(t-1)``, ``y_hat(t-T_ini+1) ... y_hat(t)`` (indices below 0
    read time 0), ``y*(t+1) ... y*(t+N)`` and ``u(t-1)``; differenced in the incremental form
    (the reference relative to ``y_hat(t)``)."""
    T, N = law.T_ini, law.N
    ku = [max(k, 0) for k in range(t - T, t)]
    ky = [max(k, 0) for k in range(t - T + 1, t + 1)]
    rows = []
    for b in range(u.shape[1]):
        if law.incremental:
            du = [u[k, b] - u[max(k - 1, 0), b] for k in ku]
            dy = [y_hat[k, b] - y_hat[max(k - 1, 0), b] for k in ky]
            rows.append(np.r_[du, dy, y_star[t + 1 : t + N + 1] - y_hat[t, b], u[t - 1, b]])
        else:
            rows.append(np.r_[u[ku, b], y_hat[ky, b], y_star[t + 1 : t + N + 1], u[t - 1, b]])
    return np.array(rows)


def _histories(t, B=2, seed=11):
    rng = np.random.default_rng(seed)
    y_hat, u = rng.uniform(-1.0, 1.0, (t + 2, B)), rng.uniform(-0.2, 0.2, (t + 2, B))
    return y_hat, u, np.linspace(-2.0, 3.0, t + 20)


LAW_CASES = {
    "dense": dict(u_min=-0.3, u_max=0.5, du_max=0.2),
    "dense-incremental": dict(incremental=True, u_min=-0.3, u_max=0.5, du_max=0.2),
    "cvxpy": dict(qp="cvxpy", polish=True, u_min=-0.3, u_max=0.5, du_max=0.2),
    "cvxpy-one-per-realization": dict(qp="cvxpy", polish=True, batched=False, du_max=0.2),
    "dense-batched-false": dict(batched=False, u_min=-0.3, u_max=0.5),  # batched is the cvxpy path's alone
    "slack": dict(noise_std=0.02, lambda_y=20.0, lambda_g=0.5, u_max=0.5),
    "slack-l1": dict(noise_std=0.02, lambda_y=20.0, lambda_g=0.5, slack_norm="l1", solver_options=TIGHT),
    "cvxpy-incremental": dict(qp="cvxpy", incremental=True, solver_options=TIGHT, u_min=-0.3, u_max=0.5, du_max=0.2),
    "cvxpy-slack": dict(qp="cvxpy", noise_std=0.02, lambda_y=20.0, lambda_g=0.5, solver_options=TIGHT, u_max=0.5),
}


@pytest.mark.parametrize("name", list(LAW_CASES))
@pytest.mark.parametrize("t", [6, 1])
def test_a_step_of_the_law_solves_the_documented_problem_at_its_window(name, t):
    """At step ``t`` (6, and 1 where the window reaches before time 0) each realization applies
    ``u_0`` of the documented problem at its own ``theta`` (the literal problem in cvxpy), clipped
    into the bounds; the step records the solver status, the slack's norm and the largest
    dropped row of ``theta``."""
    kw = dict(LAW_CASES[name])
    law = _law(**kw)
    run = law.start(2, t + 1)
    y_hat, u, y_star = _histories(t)
    begin = time.perf_counter()
    out = run.step(t, y_hat, None, u, y_star)
    wall = time.perf_counter() - begin
    assert out.shape == (2,)
    # each realization's time is its share of the batch's solve (cvxpy) or its own solve (dense): within the call
    assert np.sum(run.records.solve_time[t]) <= wall
    theta = _window_theta(law, t, y_hat, u, y_star)
    red, sl = law.reduced, law.reduced.slices()
    tuning = dict(q=law.q, w=law.w, lambda_g=law.lambda_g, lambda_y=law.lambda_y, incremental=law.incremental,
                  u_min=law.u_min, u_max=law.u_max, du_max=law.du_max)
    for b in range(2):
        x = _literal_solution(red, theta[b], l1=law.slack_norm == "l1", **tuning)
        u0 = x[sl["u"]][0] + (u[t - 1, b] if law.incremental else 0.0)
        assert out[b] == pytest.approx(u0, abs=1e-7 if name == "slack-l1" else 1e-8)
        assert run.slack[t, b] == pytest.approx(np.linalg.norm(x[sl["sigma"]]), abs=1e-6)
        assert run.consistency[t, b] == np.max(np.abs(red.consistency @ theta[b]), initial=0.0)
    assert np.all(run.records.status[t] == SolverStatus.OPTIMAL)
    assert np.all(np.isfinite(run.records.solve_time[t])) and np.all(run.records.solve_time[t] > 0)
    np.testing.assert_array_equal(run.polished[t], 1 if kw.get("polish") else 0)
    np.testing.assert_array_equal(run.theta, theta)
    if red.consistency.shape[0]:
        assert np.max(run.consistency[t]) > 1e-3  # random histories are no trajectory of the plant
    if law.lambda_y > 0:
        assert np.all(run.slack[t] > 1e-3)  # the slack is used


def test_the_law_s_fields_are_stored_normalized_and_reach_the_reduction():
    """Numpy integers become ints, integers floats, a solver-options mapping a dict; ``rank``,
    ``rank_tol`` and ``row_tol`` are the reduction's."""
    from types import MappingProxyType

    law = _law(T_ini=np.int64(2), N=np.int64(3), q=2, w=0, lambda_g=1, lambda_y=0, rank=np.int64(5),
               rank_tol=1e-9, row_tol=1e-9, order=np.int64(1), u_min=-1, u_max=1, du_max=1,
               solver_options=MappingProxyType({"max_iter": 50}), qp="cvxpy")
    for name, kind in (("T_ini", int), ("N", int), ("q", float), ("w", float), ("lambda_g", float),
                       ("lambda_y", float), ("rank", int), ("order", int), ("u_min", float), ("u_max", float),
                       ("du_max", float), ("solver_options", dict)):
        assert type(getattr(law, name)) is kind, name
    want = reduce_formulation(law.hankel, rank=5, rank_tol=1e-9, row_tol=1e-9)
    assert law.reduced.rank == 5 and np.array_equal(law.reduced.A_x, want.A_x)
    loose = _law(rank_tol=0.5, row_tol=0.9)
    want = reduce_formulation(loose.hankel, rank_tol=0.5, row_tol=0.9)
    assert loose.reduced.rank == want.rank < _law().reduced.rank
    assert loose.reduced.A_x.shape == want.A_x.shape


@pytest.mark.parametrize("kw, message", [
    (dict(data=None), "invalid data=None: expected an Experiment or RecordedData (Experiment.from_scenario builds an "
                      "experiment on a scenario's plant)"),
    (dict(u_min=1.0, u_max=0.5), "invalid u_min=1.0: expected < u_max = 0.5"),
    (dict(incremental=1), "invalid incremental=1: expected True or False"),
    (dict(polish="no"), "invalid polish='no': expected True or False"),
    (dict(batched=None), "invalid batched=None: expected True or False"),
    (dict(polish=True, lambda_y=1.0, slack_norm="l1"), "invalid polish=True: expected False with slack_norm='l1' "
                                                       "(the polish needs a QP)"),
    (dict(solver_options={1: 2}), "invalid solver_options={1: 2}: expected a mapping from option names to values"),
])
def test_the_law_s_refusals_get_their_whole_message(kw, message):
    """Each refusal of the law's own checks names the field and says what it expects."""
    if "data" in kw:
        from toolbox.controllers.deepc.law import DeePCLaw

        assert str(_error(DeePCLaw, **kw)) == message
    else:
        assert str(_error(_law, **kw)) == message


def test_a_step_with_two_channels_reads_the_windows_time_major():
    """With two inputs and outputs the step returns ``(B, 2)``: ``u_0`` of the documented problem at
    ``theta`` built from the channel-last histories, the channels of a sample consecutive."""
    law = _law(data=Experiment(plant=_TwoByTwo(), length=60, seed=1), T_ini=1, N=2, q=(1.0, 2.0), w=(0.1, 0.3),
               u_max=(0.4, INF))
    t = 4
    rng = np.random.default_rng(12)
    y_hat, u = rng.uniform(-1, 1, (t + 2, 2, 2)), rng.uniform(-0.2, 0.2, (t + 2, 2, 2))
    y_star = rng.uniform(-1, 1, (t + 10, 2))
    run = law.start(2, t + 1, ny=2, nu=2)
    out = run.step(t, y_hat, None, u, y_star)
    assert out.shape == (2, 2)
    red, sl = law.reduced, law.reduced.slices()
    for b in range(2):
        theta = np.r_[u[t - 1, b], y_hat[t, b], y_star[t + 1 : t + 3].ravel(), u[t - 1, b]]
        np.testing.assert_array_equal(run.theta[b], theta)
        x = _literal_solution(red, theta, q=(1.0, 2.0), w=(0.1, 0.3), lambda_g=0.0, lambda_y=0.0, incremental=False,
                              u_min=-INF, u_max=(0.4, INF), du_max=INF)
        np.testing.assert_allclose(out[b], x[sl["u"]][:2], rtol=0, atol=1e-8)
    assert law.channels == (2, 2) and law.lookback == 2 and law.horizon == 2
    with pytest.raises(ParameterError) as err:
        law.start(1, 5)
    assert str(err.value) == ("invalid plant channels='1 output(s), 1 input(s)': expected the data's channels, 2 "
                              "output(s) and 2 input(s) (y of shape (T, 2), u of shape (T, 2))")


def test_the_law_s_offline_checks_and_their_messages(monkeypatch):
    """The excitation check warns with the order and rank (and records them); the reduction's
    memory is ``8 cols (cols + 3 rows)`` bytes, allowed at exactly the machine's memory; per-input
    bounds must have u_min < u_max on every input; a dense path that does not apply is refused
    saying why."""
    with pytest.warns(UserWarning) as caught:
        law = _law(data=RecordedData(u=np.ones(40), y=np.arange(40.0)), order=1)
    assert str(caught[0].message) == ("DeePCLaw: the data's input is not persistently exciting of order 6 (rank 1 of "
                                      "6); the data may not describe every trajectory of the plant")
    assert law.excitation == (1, False)
    assert _law(order=1).excitation == (6, True) and _law().excitation is None
    # 40 samples, L = 5: 36 columns of 10 rows
    nbytes = 8.0 * 36 * (36 + 3 * 10)
    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: nbytes)
    _law()
    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: nbytes - 1)
    err = _error(_law)
    assert err.name == "data" and err.value == "40 samples"
    monkeypatch.undo()
    err = _error(_law, data=Experiment(plant=_TwoByTwo(), length=60, seed=1), T_ini=1, N=2, u_min=(0.0, 1.0),
                 u_max=(1.0, 1.0))
    assert str(err) == "invalid u_min=(0.0, 1.0): expected < u_max = (1.0, 1.0) on every input"
    err = _error(_law, qp="dense", lambda_y=1.0, slack_norm="l1")
    assert str(err) == ("invalid qp='dense': expected 'auto' or 'cvxpy' for this problem (the dense path needs a "
                        "quadratic program (slack_norm='l1' is not one))")
    assert _law(lambda_y=1.0, slack_norm="l1").qp_path == "cvxpy" and _law().qp_path == "dense"


def test_the_incremental_law_works_on_differenced_data():
    """The incremental form builds its Hankel matrix from ``(Δu(k), Δy(k+1))``."""
    law = _law(incremental=True)
    u_d, y_d = law.data.samples()
    np.testing.assert_array_equal(law.hankel.H, HankelData.from_data(np.diff(u_d), np.diff(y_d), 2, 3).H)
    assert law.problem(3).batch == 3 and isinstance(_law(qp="cvxpy").problem(2), BatchedDeePC)


def _step_with_a_diverged_realization(law):
    """One step at ``t = 6`` of two realizations whose second has ``y_hat(t)`` NaN, and the
    first realization's step alone: ``(run, out, alone, u, t)``."""
    t = 6
    y_hat, u, y_star = _histories(t)
    y_hat[t, 1] = np.nan
    run = law.start(2, t + 1)
    out = run.step(t, y_hat, None, u, y_star)
    alone = law.start(1, t + 1).step(t, y_hat[:, :1], None, u[:, :1], y_star)
    return run, out, alone, u, t


def test_a_diverged_realization_is_skipped_and_held():
    """A realization whose window holds NaN is SKIPPED and holds ``u(t-1)``; the other is solved as
    alone; the consistency of the skipped one is computed at ``theta = 0``."""
    run, out, alone, u, t = _step_with_a_diverged_realization(_law(u_min=-0.3, u_max=0.5, du_max=0.2))
    assert out[0] == alone[0] and out[1] == u[t - 1, 1]
    assert run.records.status[t, 1] == SolverStatus.SKIPPED and run.records.iterations[t, 1] == -1
    assert run.consistency[t, 1] == 0.0


def test_the_plan_is_followed_while_the_solves_fail_then_u_is_held():
    """After one good step a failing solver (an infeasible ``u(t-1)`` here, well above ``u_max`` with a
    tight ``du_max``) applies the plan's next inputs, clipped into the bounds, for ``N - 1`` steps
    (fallback PLAN), then holds ``u(t-1)`` clipped into the bounds (HOLD), and a new good step
    starts a new plan."""
    from toolbox.controllers.solvers import Fallback

    law = _law(u_min=-0.3, u_max=0.5, du_max=0.2, N=3)
    steps = 12
    y_hat, u, y_star = np.zeros((steps + 2, 1)), np.zeros((steps + 2, 1)), np.ones(steps + 20)
    run = law.start(1, steps)
    u[2] = run.step(2, y_hat, None, u, y_star)
    plan = run.plan[0].copy()
    assert run.records.fallback[2, 0] == Fallback.NONE and u[2, 0] == plan[0]
    applied = []
    for t in range(3, 7):
        seen = u.copy()
        seen[t - 1] = 2.0  # 2 - 0.2 > u_max: no input keeps both bounds
        applied.append(run.step(t, y_hat, None, seen, y_star)[0])
        u[t] = applied[-1]
    assert [Fallback(f) for f in run.records.fallback[3:7, 0]] == [Fallback.PLAN, Fallback.PLAN, Fallback.HOLD,
                                                                     Fallback.HOLD]
    assert np.all(run.records.status[3:7, 0] == SolverStatus.INFEASIBLE)
    # the plan's inputs 1 and 2 (clipped into [2 - 0.2, 0.5]: empty, so into [u_min, u_max]); then u(t-1) = 2 clipped
    np.testing.assert_array_equal(applied, [np.clip(plan[1], -0.3, 0.5), np.clip(plan[2], -0.3, 0.5), 0.5, 0.5])
    np.testing.assert_array_equal(run.age, [-1])
    u[7] = run.step(7, y_hat, None, u, y_star)
    assert run.records.fallback[7, 0] == Fallback.NONE and run.age[0] == 0
    sig = run.signals()
    assert set(sig) >= {"solver_status", "fallback", "deepc_slack", "deepc_consistency", "deepc_polished"}
    assert sig["deepc_slack"] is run.slack and sig["deepc_polished"] is run.polished


def test_the_law_pickles_as_its_fields_and_redoes_the_offline_work():
    """The pickled state is the law's fields alone (the Hankel matrix, the reduction, the excitation
    check, the path and the per-channel tuning are not plain data); unpickling redoes them: the
    same fields, matrices and path."""
    import pickle

    law = _law(order=1, u_min=-0.3, u_max=0.5, lambda_y=1.0, noise_std=0.01)
    fields = {f.name for f in dataclasses.fields(law)}
    assert set(law.__getstate__()) == fields
    back = pickle.loads(pickle.dumps(law))
    assert [getattr(back, f) for f in sorted(fields - {"data"})] == [getattr(law, f) for f in sorted(fields - {"data"})]
    assert back.qp_path == law.qp_path and back.excitation == law.excitation
    assert back.channels == law.channels and back._tuning == law._tuning
    assert np.array_equal(back.hankel.H, law.hankel.H) and np.array_equal(back.reduced.A_x, law.reduced.A_x)


def test_a_run_s_records_before_its_first_step():
    """Steps not yet taken have no slack and no consistency (NaN), polish 0 (int8), no plan (NaN,
    ``(B, N nu)``) of age -1, and ``theta`` of ``(B, n_theta)``; the records span ``steps + 1``
    rows."""
    law = _law(u_min=-0.3, u_max=0.5)
    run = law.start(3, 5)
    sig = run.signals()
    for name in ("deepc_slack", "deepc_consistency"):
        assert sig[name].shape == (6, 3) and np.all(np.isnan(sig[name])), name
    assert sig["deepc_polished"].dtype == np.int8 and sig["deepc_polished"].shape == (6, 3)
    assert not sig["deepc_polished"].any()
    assert run.plan.shape == (3, law.N) and np.all(np.isnan(run.plan))
    np.testing.assert_array_equal(run.age, [-1, -1, -1])
    assert run.theta.shape == (3, law.reduced.n_theta) and run.records.status.shape == (6, 3)
    assert run.bounds == (-0.3, 0.5, INF) and all(b.dtype == float for b in run.bounds)


@pytest.mark.parametrize("kw, message", [
    (dict(q=(1.0,)), "invalid q=(1.0,): expected a real number or a sequence of 2 (one per output channel), shape "
                     "(2,); got shape (1,)"),
    (dict(w=(0.1, 0.2)), "invalid w=(0.1, 0.2): expected a real number or a sequence of 1 (one per input), shape "
                         "(1,); got shape (2,)"),
    (dict(u_min=(-1.0, -1.0)), "invalid u_min=(-1.0, -1.0): expected a real number or a sequence of 1 (one per "
                               "input), shape (1,); got shape (2,)"),
    (dict(u_max=(1.0, 1.0)), "invalid u_max=(1.0, 1.0): expected a real number or a sequence of 1 (one per input), "
                             "shape (1,); got shape (2,)"),
    (dict(du_max=(1.0, 1.0)), "invalid du_max=(1.0, 1.0): expected a real number or a sequence of 1 (one per "
                              "input), shape (1,); got shape (2,)"),
])
def test_per_channel_weights_and_bounds_are_counted_against_the_data_s_outputs_or_inputs(kw, message):
    """On data of two outputs and one input, ``q`` is one per output channel and ``w``, ``u_min``,
    ``u_max``, ``du_max`` one per input: another length is refused naming the count and the kind."""
    rng = np.random.default_rng(2)
    data = RecordedData(u=rng.uniform(-1.0, 1.0, 40), y=rng.uniform(-1.0, 1.0, (40, 2)))
    assert str(_error(_law, data=data, T_ini=1, N=2, **kw)) == message


def test_the_per_channel_tuning_keeps_numbers_and_makes_sequences_arrays():
    """A number stays the number, a sequence becomes a float array of the channels' length; the
    run's bounds are those values as float arrays."""
    rng = np.random.default_rng(2)
    data = RecordedData(u=rng.uniform(-1.0, 1.0, 40), y=rng.uniform(-1.0, 1.0, (40, 2)))
    law = _law(data=data, T_ini=1, N=2, q=(1.0, 2.0), w=(0.5,), u_max=1.0, du_max=(0.25,))
    tuning = law._tuning
    assert set(tuning) == {"q", "w", "u_min", "u_max", "du_max"}
    for name, want in (("q", [1.0, 2.0]), ("w", [0.5]), ("du_max", [0.25])):
        assert isinstance(tuning[name], np.ndarray) and tuning[name].dtype == float, name
        np.testing.assert_array_equal(tuning[name], want)
    assert tuning["u_min"] == -INF and tuning["u_max"] == 1.0 and type(tuning["u_max"]) is float
    run = law.start(1, 3, ny=2, nu=1)
    assert [b.tolist() for b in run.bounds] == [-INF, 1.0, [0.25]]


class _StubProblem:
    """A cvxpy-path problem that returns a given solution and keeps the ``theta`` it was asked for."""

    def __init__(self, solution):
        self.solution, self.asked = solution, []

    def solve(self, theta):
        self.asked.append(np.array(theta))
        return self.solution


def test_a_cvxpy_step_records_the_batch_s_solution():
    """One problem for the batch: each realization's status is cvxpy's mapped, its iterations the
    solve's, its time the batch's wall time shared by ``B``, its slack the norm of its ``sigma``,
    its polish flag the solution's; it applies ``u_0`` of its plan and keeps the plan."""
    from toolbox.controllers.deepc.qp import BatchSolution

    law = _law(qp="cvxpy", u_min=-0.3, u_max=0.5, du_max=0.2, lambda_y=1.0, noise_std=0.01)
    t = 6
    y_hat, u, y_star = _histories(t)
    run = law.start(2, t + 1)
    N, ns = law.N, law.reduced.n_sigma
    plans = u[t - 1][:, None] + np.array([[0.05, 0.1, 0.15], [-0.05, -0.1, -0.15]])
    sigma = np.zeros((2, ns))
    sigma[0, :2] = (3.0, 4.0)
    stub = _StubProblem(BatchSolution(plans, np.zeros((2, N)), sigma, "optimal", 7, 0.5, np.array([True, False])))
    run.problems = [stub]
    out = run.step(t, y_hat, None, u, y_star)
    np.testing.assert_array_equal(out, plans[:, 0])
    np.testing.assert_array_equal(run.plan, plans)
    np.testing.assert_array_equal(stub.asked[0], _window_theta(law, t, y_hat, u, y_star))
    np.testing.assert_array_equal(run.records.status[t], [SolverStatus.OPTIMAL] * 2)
    np.testing.assert_array_equal(run.records.iterations[t], [7, 7])
    np.testing.assert_array_equal(run.records.solve_time[t], [0.25, 0.25])
    np.testing.assert_array_equal(run.slack[t], [5.0, 0.0])
    np.testing.assert_array_equal(run.polished[t], [1, 0])
    np.testing.assert_array_equal(run.age, [0, 0])


def test_steps_one_problem_per_realization_record_each_solution():
    """With ``batched=False`` realization ``b`` is its own problem: its time is its own solve's wall
    time, cvxpy's status is mapped (``optimal_inaccurate`` is solved; a status the toolbox does not
    know is OTHER and not solved: the realization holds ``u(t-1)``); a realization whose window is
    not finite asks no problem and is SKIPPED."""
    from toolbox.controllers.deepc.qp import BatchSolution
    from toolbox.controllers.solvers import Fallback

    law = _law(qp="cvxpy", batched=False, u_min=-0.3, u_max=0.5, du_max=0.2)
    t = 6
    y_hat, u, y_star = _histories(t, B=3)
    y_hat[t, 2] = np.nan
    N = law.N
    run = law.start(3, t + 1)
    plan = u[t - 1, 0] + np.array([[0.05, 0.1, 0.15]])
    empty = np.zeros((1, 0))
    stubs = [_StubProblem(BatchSolution(plan, np.zeros((1, N)), empty, "optimal_inaccurate", 3, 0.5, None)),
             _StubProblem(BatchSolution(plan, np.zeros((1, N)), empty, "no such status", 4, 0.25, None)),
             _StubProblem(None)]
    run.problems = stubs
    out = run.step(t, y_hat, None, u, y_star)
    assert len(stubs[0].asked) == len(stubs[1].asked) == 1 and not stubs[2].asked
    np.testing.assert_array_equal(stubs[1].asked[0], _window_theta(law, t, y_hat[:, :2], u[:, :2], y_star)[1:])
    np.testing.assert_array_equal(run.records.status[t], [SolverStatus.INACCURATE, SolverStatus.OTHER,
                                                          SolverStatus.SKIPPED])
    np.testing.assert_array_equal(run.records.iterations[t], [3, 4, -1])
    np.testing.assert_array_equal(run.records.solve_time[t, :2], [0.5, 0.25])
    assert np.isnan(run.records.solve_time[t, 2])
    np.testing.assert_array_equal(run.slack[t, :2], [0.0, 0.0])
    np.testing.assert_array_equal(out, [plan[0, 0], u[t - 1, 1], u[t - 1, 2]])
    np.testing.assert_array_equal(run.records.fallback[t], [Fallback.NONE, Fallback.HOLD, Fallback.HOLD])
    np.testing.assert_array_equal(run.age, [0, -1, -1])


@pytest.mark.parametrize("kw, message", [
    (dict(data="recorded.csv"), "invalid data='recorded.csv': expected an Experiment or RecordedData "
                                "(Experiment.from_scenario builds an experiment on a scenario's plant)"),
    (dict(T_ini=0), "invalid T_ini=0: expected an integer >= 1"),
    (dict(N=0), "invalid N=0: expected an integer >= 1"),
    (dict(q=0.0), "invalid q=0.0: expected > 0"),
    (dict(q=(1.0, 0.0)), "invalid q[1]=0.0: expected > 0"),
    (dict(w=-0.1), "invalid w=-0.1: expected >= 0"),
    (dict(lambda_g=-1.0), "invalid lambda_g=-1.0: expected >= 0"),
    (dict(lambda_y=-1e-3), "invalid lambda_y=-0.001: expected >= 0"),
    (dict(regularizer="l2"), "invalid regularizer='l2': expected one of 'norm', 'projection'"),
    (dict(slack_norm="l3"), "invalid slack_norm='l3': expected one of 'l2', 'l1'"),
    (dict(rank=0), "invalid rank=0: expected an integer >= 1"),
    (dict(rank_tol=0.0), "invalid rank_tol=0.0: expected > 0"),
    (dict(row_tol=0.0), "invalid row_tol=0.0: expected > 0"),
    (dict(u_min=0.5, u_max=0.5), "invalid u_min=0.5: expected < u_max = 0.5"),
    (dict(u_min=math.nan), "invalid u_min=nan: expected a finite real number"),
    (dict(du_max=0.0), "invalid du_max=0.0: expected > 0"),
    (dict(qp="fast"), "invalid qp='fast': expected one of 'auto', 'dense', 'cvxpy'"),
    (dict(solver="ECOS"), "invalid solver='ECOS': expected one of 'CLARABEL', 'OSQP'"),
    (dict(order=0), "invalid order=0: expected an integer >= 1"),
    (dict(solver_options=[("a", 1)]), "invalid solver_options=[('a', 1)]: expected a mapping from option names to "
                                      "values"),
])
def test_each_field_s_range_is_checked_at_its_edge(kw, message):
    """Each field refused just outside its documented range (windows >= 1, ``q > 0``, the weights
    >= 0, the thresholds > 0, ``u_min < u_max``, ``du_max > 0``, the choices), with its whole message."""
    assert str(_error(_law, **kw)) == message


def test_each_field_is_accepted_at_its_edge():
    """The smallest windows, ``w = 0`` and zero weights, ``rank = order = 1``, an infinite bound, a
    polish with an unused l1 slack, and solver options each solver accepts (checked against that
    solver's defaults) are accepted; the options are stored as given."""
    law = _law(T_ini=1, N=1, w=0.0, qp="cvxpy", lambda_g=0.0, lambda_y=0.0, rank=1, order=1, u_max=INF)
    assert (law.T_ini, law.N, law.w, law.rank, law.order) == (1, 1, 0.0, 1, 1)
    assert _law(polish=True, slack_norm="l1", lambda_y=0.0).polish is True
    osqp = _law(solver="OSQP", solver_options={"max_iter": 100, "eps_abs": 1e-7}, qp="cvxpy")
    assert osqp.solver_options == {"max_iter": 100, "eps_abs": 1e-7}
    clarabel = _law(solver_options={"max_iter": 60, "tol_feas": 1e-9}, qp="cvxpy")
    assert clarabel.solver_options == {"max_iter": 60, "tol_feas": 1e-9}


def test_the_fallback_of_two_inputs_step_by_step():
    """Directly on the applying step, two inputs, ``N = 3``, ``|Δu| <= 0.2``: a solved plan inside the
    bounds is applied as it is (NONE); one input past ``u(t-1) + du_max`` is clipped and the
    realization PROJECTED; an unsolved realization without a plan HOLDs ``u(t-1)``. A failed step
    after a plan applies its next stages (PLAN, ages 1 and 2) clipped into the bounds, then HOLDs
    and forgets the plan (age -1) at age N."""
    from toolbox.controllers.solvers import Fallback

    law = _law(data=Experiment(plant=_TwoByTwo(), length=60, seed=1), T_ini=1, N=3, u_min=-0.3, u_max=0.5,
               du_max=0.2)
    run = law.start(3, 10, ny=2, nu=2)
    plans = np.zeros((3, 3, 2))
    plans[0] = [[0.1, 0.1], [0.25, 0.2], [0.3, 0.5]]
    plans[1] = [[0.1, 0.45], [0.0, 0.0], [0.0, 0.0]]
    u_prev = np.zeros((3, 2))
    finite = np.ones(3, dtype=bool)
    out = run._apply(1, plans, np.array([True, True, False]), finite, u_prev)
    np.testing.assert_array_equal(out, [[0.1, 0.1], [0.1, 0.2], [0.0, 0.0]])
    np.testing.assert_array_equal(run.records.fallback[1], [Fallback.NONE, Fallback.PROJECTED, Fallback.HOLD])
    np.testing.assert_array_equal(run.age, [0, 0, -1])
    np.testing.assert_array_equal(run.plan[0], plans[0].ravel())
    failed = np.zeros(3, dtype=bool)
    u_prev = out
    seen = []
    for t in (2, 3, 4):
        out = run._apply(t, np.full((3, 3, 2), np.nan), failed, finite, u_prev)
        seen.append((out[0].tolist(), Fallback(run.records.fallback[t, 0]), int(run.age[0])))
        u_prev = out
    # stage 1 (0.25, 0.2) within 0.2 of (0.1, 0.1): (0.25, 0.2); stage 2 (0.3, 0.5) clipped to (0.3, 0.4); then held
    assert seen == [([0.25, 0.2], Fallback.PLAN, 1), ([0.3, 0.4], Fallback.PLAN, 2), ([0.3, 0.4], Fallback.HOLD, -1)]
    np.testing.assert_array_equal(run.records.fallback[2:5, 2], [Fallback.HOLD] * 3)


def test_a_diverged_realization_in_one_cvxpy_problem_for_the_batch_is_held():
    """The cvxpy problem for the batch solves every row (a diverged realization's ``theta`` is set to
    0, so the others are not poisoned): the plan it gets there is not applied; it is SKIPPED and
    holds ``u(t-1)``, the others apply their own plans."""
    from toolbox.controllers.solvers import Fallback

    run, out, alone, u, t = _step_with_a_diverged_realization(_law(qp="cvxpy", u_min=-0.3, u_max=0.5, du_max=0.2))
    assert out[0] == pytest.approx(alone[0], abs=1e-7) and out[1] == u[t - 1, 1]
    np.testing.assert_array_equal(run.records.status[t], [SolverStatus.OPTIMAL, SolverStatus.SKIPPED])
    np.testing.assert_array_equal(run.records.fallback[t], [Fallback.NONE, Fallback.HOLD])
    np.testing.assert_array_equal(run.age, [0, -1])
    assert np.all(np.isnan(run.plan[1]))


def test_an_incremental_step_keeps_the_plan_of_inputs_not_of_increments():
    """In the incremental form the problem plans increments; the run keeps (for its fallback) and
    applies inputs: ``u(t-1)`` plus their running sums over the horizon."""
    from toolbox.controllers.deepc.qp import BatchSolution

    law = _law(qp="cvxpy", incremental=True)
    t = 6
    y_hat, u, y_star = _histories(t)
    run = law.start(2, t + 1)
    steps = np.array([[0.1, 0.2, 0.3], [-0.1, 0.05, 0.0]])
    run.problems = [_StubProblem(BatchSolution(steps, np.zeros((2, 3)), np.zeros((2, 0)), "optimal", 1, 0.1, None))]
    out = run.step(t, y_hat, None, u, y_star)
    want = u[t - 1][:, None] + np.cumsum(steps, axis=1)
    np.testing.assert_allclose(run.plan, want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(out, want[:, 0], rtol=0, atol=1e-15)


def test_the_reduction_s_memory_refusal_has_its_whole_message(monkeypatch):
    """A data matrix whose reduction would not fit is refused naming the data's samples, the
    reduction's columns and bytes (``8 cols (cols + 3 rows)``) and what to lower."""
    from toolbox.validation import format_bytes

    nbytes = 8.0 * 36 * (36 + 3 * 10)  # 40 samples, L = 5: 36 columns of 10 rows
    monkeypatch.setattr(toolbox.validation, "machine_memory", lambda: nbytes - 1)
    assert str(_error(_law)) == (
        f"invalid data='40 samples': expected a size that fits in memory: the reduction of a data matrix with 36 "
        f"columns (its SVD) would take at least {format_bytes(nbytes)}, more than this machine's "
        f"{format_bytes(nbytes - 1)}; lower the data's length")


def test_the_incremental_law_differences_each_channel_over_time():
    """With two channels the incremental form's data are ``u(k+1) - u(k)`` and ``y(k+2) - y(k+1)``
    per channel (differences along time, not across the channels)."""
    law = _law(data=Experiment(plant=_TwoByTwo(), length=60, seed=1), T_ini=1, N=2, incremental=True)
    u_d, y_d = law.data.samples()
    want = HankelData.from_data(u_d[1:] - u_d[:-1], y_d[1:] - y_d[:-1], 1, 2)
    np.testing.assert_array_equal(law.hankel.H, want.H)
    assert law.channels == (2, 2)


def test_the_problem_a_law_makes_carries_its_settings():
    """``problem(B)`` on the cvxpy path: B realizations, the law's solver and its options over the
    solver's defaults, the polish when asked; on the dense path a dense problem of B realizations."""
    from toolbox.controllers.deepc.qp import CLARABEL_DEFAULTS, OSQP_DEFAULTS

    law = _law(qp="cvxpy", solver_options={"max_iter": 50}, polish=True, u_max=0.5)
    problem = law.problem(3)
    assert isinstance(problem, BatchedDeePC) and problem.batch == 3 and problem.solver == "CLARABEL"
    assert problem.options == CLARABEL_DEFAULTS | {"max_iter": 50} and problem.dense is not None
    osqp = _law(qp="cvxpy", solver="OSQP").problem(1)
    assert osqp.solver == "OSQP" and osqp.options == OSQP_DEFAULTS and osqp.dense is None
    dense = _law(u_max=0.5).problem(2)
    assert isinstance(dense, DenseDeePC) and dense.batch == 2 and dense.qp.high.tolist() == [0.5] * 3


def test_the_law_s_regularizer_and_slack_reach_the_reduction():
    """``regularizer="projection"`` gives the reduction's projection rows (not the norm's), and a
    slack weight gives it a slack block; on noisy data, where both regularizers have rows."""
    law = _law(noise_std=0.02, regularizer="projection", lambda_g=1.0, lambda_y=2.0)
    want = reduce_formulation(law.hankel, regularizer="projection", slack=True)
    norm = reduce_formulation(law.hankel, regularizer="norm", slack=True)
    assert law.reduced.n_sigma == want.n_sigma == law.T_ini
    np.testing.assert_array_equal(law.reduced.R_x, want.R_x)
    assert law.reduced.R_x.shape != norm.R_x.shape or not np.allclose(law.reduced.R_x, norm.R_x)
    assert _law(noise_std=0.02).reduced.n_sigma == 0


def test_the_path_is_chosen_on_the_hessian_of_the_law_s_own_form():
    """The incremental form's reduced Hessian is not the absolute form's (with a regularizer they are
    not congruent): on noisy data with ``w = 0`` and ``lambda_g = 1e-11`` the incremental one's
    smallest eigenvalue is below ``1e-10`` times its largest (about 4e-11) where the absolute one's
    of the same reduced problem is above it (about 2e-10), so the incremental law takes the cvxpy
    path."""
    law = _law(incremental=True, noise_std=0.02, w=0.0, lambda_g=1e-11)
    kw = dict(q=1.0, w=0.0, lambda_g=1e-11, lambda_y=0.0, slack_norm="l2")
    assert dense_applies(law.reduced, incremental=False, **kw) is None
    assert dense_applies(law.reduced, incremental=True, **kw) is not None
    assert law.qp_path == "cvxpy"


@pytest.mark.parametrize("solver, defaults", [("CLARABEL", "CLARABEL_DEFAULTS"), ("OSQP", "OSQP_DEFAULTS")])
def test_the_trial_solve_sees_the_options_over_the_runs_defaults(monkeypatch, solver, defaults):
    """The law checks its options as the run will pass them: the user's over the solver's
    toolbox defaults (an option may be refused only beside one of those)."""
    import toolbox.controllers.deepc.law as law_module
    import toolbox.controllers.deepc.qp as qp_module
    from toolbox.controllers import DeePC

    seen = []
    monkeypatch.setattr(law_module, "check_solver_options",
                        lambda name, options, base=None, **kw: seen.append((name, dict(options), base)))
    DeePC.paper(solver=solver, solver_options={"max_iter": 50})
    assert seen == [(solver, {"max_iter": 50}, getattr(qp_module, defaults))]
