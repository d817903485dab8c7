"""The data-driven laws' shared parameters and run skeleton function by function
(toolbox/controllers/mfac/law.py): the estimator's constants and ``phi0`` with their whole
messages and the accepted values at each bound, the choices and ``phi_max`` of the reset
rules, the plant checks of ``check_channels`` with their whole messages, and the values
per realization a run takes in place of the law's numbers. Every test calls the function
directly or runs one step by hand; no closed loop is run here.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from toolbox.controllers import MFACLaw
from toolbox.controllers.mfac.law import DataDrivenRun, EstimatorLaw, _check_phi0, check_estimator_constants
from toolbox.errors import ParameterError

MATRIX = ("a nonzero real number or a matrix of finite real numbers (one row per output, one column per "
          "input)")


def _message(make):
    with pytest.raises(ParameterError) as err:
        make()
    return str(err.value)


@dataclasses.dataclass(frozen=True)
class _Constants:
    """The four fields :func:`check_estimator_constants` reads, as a frozen law has them."""

    eta: object = 1.0
    mu: object = 1.0
    lam: object = 1.0
    eps: object = 1.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Channels(EstimatorLaw):
    """A law of the family for any channel count without the output limits (as the constrained step)."""

    takes_channels = True

    def start(self, batch, steps, ny=1, nu=1):
        raise AssertionError("not started")


@dataclasses.dataclass(frozen=True, kw_only=True)
class _OneChannel(EstimatorLaw):
    """A law of the family whose run takes one output and one input."""

    def start(self, batch, steps):
        raise AssertionError("not started")


class _MoveRun(DataDrivenRun):
    """A fixed increment of 2 on every input, whatever the estimate."""

    def increment(self, t, phi, y_hat_t, y_star):
        return np.full(phi.shape if phi.ndim == 1 else phi.shape[:-2] + phi.shape[-1:], 2.0)


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Move(EstimatorLaw):
    """A law of the family without the output limits (as the constrained step): its move is applied as it is."""

    takes_channels = True

    def start(self, batch, steps, ny=1, nu=1):
        return _MoveRun(self, batch, steps, ny, nu)


# --- the estimator's constants --------------------------------------------------------------

@pytest.mark.parametrize("per_input", [False, True])
def test_the_constants_are_normalized_to_floats_and_accepted_at_their_bounds(per_input):
    """eta = 1 is inside (0, 1]; mu, eps and lam just above 0 are inside (0, inf), and below 1
    too (a lower bound of 1 would refuse them). Integers become floats on the law itself."""
    law = _Constants(eta=1, mu=1e-12, lam=1e-12, eps=1e-12)
    check_estimator_constants(law, lam_per_input=per_input)
    assert (law.eta, law.mu, law.lam, law.eps) == (1.0, 1e-12, 1e-12, 1e-12)
    assert all(type(v) is float for v in (law.eta, law.mu, law.lam, law.eps))
    law = _Constants(eta=1e-12, mu=2, lam=3, eps=4)
    check_estimator_constants(law, lam_per_input=per_input)
    assert (law.eta, law.mu, law.lam, law.eps) == (1e-12, 2.0, 3.0, 4.0)
    assert all(type(v) is float for v in (law.eta, law.mu, law.lam, law.eps))


@pytest.mark.parametrize("per_input", [False, True])
@pytest.mark.parametrize("field, value, message", [
    ("eta", 0.0, "invalid eta=0.0: expected in (0, 1]"),
    ("eta", 1.0 + 1e-12, "invalid eta=1.000000000001: expected in (0, 1]"),
    ("eta", -1.0, "invalid eta=-1.0: expected in (0, 1]"),
    ("eta", "1", "invalid eta='1': expected a real number in (0, 1]"),
    ("mu", 0.0, "invalid mu=0.0: expected > 0"),
    ("mu", -1.0, "invalid mu=-1.0: expected > 0"),
    ("mu", None, "invalid mu=None: expected a real number > 0"),
    ("eps", 0.0, "invalid eps=0.0: expected > 0"),
    ("eps", -1.0, "invalid eps=-1.0: expected > 0"),
    ("eps", None, "invalid eps=None: expected a real number > 0"),
    ("lam", 0.0, "invalid lam=0.0: expected > 0"),
    ("lam", -1.0, "invalid lam=-1.0: expected > 0"),
])
def test_a_constant_out_of_range_is_refused_with_its_whole_message(per_input, field, value, message):
    """Each of the four is checked under its own name against its own interval, a number
    alone or (lam) one per input alike."""
    assert _message(lambda: check_estimator_constants(_Constants(**{field: value}), lam_per_input=per_input)) == (
        message)


def test_lam_per_input_only_where_the_law_takes_it():
    """A sequence of lam is one value per input only with lam_per_input (each entry checked by its
    index, each > 0 and not only >= 1); without it, and by default, lam must be one number."""
    law = _Constants(lam=[0.5, 2])
    check_estimator_constants(law, lam_per_input=True)
    assert law.lam == (0.5, 2.0)
    assert _message(lambda: check_estimator_constants(_Constants(lam=(0.5, 0.0)), lam_per_input=True)) == (
        "invalid lam[1]=0.0: expected > 0")
    assert _message(lambda: check_estimator_constants(_Constants(lam=(0.5, 2.0)))) == (
        "invalid lam=(0.5, 2.0): expected a real number > 0")
    assert _message(lambda: check_estimator_constants(_Constants(lam=(0.5, 2.0)), lam_per_input=False)) == (
        "invalid lam=(0.5, 2.0): expected a real number > 0")


# --- phi0 -----------------------------------------------------------------------------------

@pytest.mark.parametrize("value, expected", [
    (2, 2.0),
    (-0.5, -0.5),
    ([[2.0]], ((2.0,),)),
    ([[1, 0], [0, -2]], ((1.0, 0.0), (0.0, -2.0))),
    (np.array([[0.0, 1.5, 0.0]]), ((0.0, 1.5, 0.0),)),
])
def test_phi0_a_number_or_a_matrix_is_kept_as_plain_floats(value, expected):
    """A number stays a float; a matrix (of one element too) becomes a tuple of rows of floats."""
    got = _check_phi0(value)
    assert got == expected
    if isinstance(expected, float):
        assert type(got) is float
    else:
        assert all(type(v) is float for row in got for v in row)
        assert all(type(row) is tuple for row in got)


@pytest.mark.parametrize("value, allowed", [
    (0.0, "a nonzero real number"),
    ("x", "a nonzero real number"),
    ((1.0, 2.0), MATRIX),  # a vector: neither a number nor a matrix
    (np.zeros((1, 1, 1)) + 1.0, MATRIX),  # three axes
    ([[]], MATRIX),  # a matrix without elements
    ([[np.nan, 1.0]], MATRIX),
    ([[1.0, np.inf]], MATRIX),
    ([[1.0, None]], MATRIX),  # no float
    ([[1.0, "a"]], MATRIX),
    ([[1.0, 2.0], [3.0]], MATRIX),  # ragged rows: numpy cannot even say how many axes
    ([[0.0, 0.0], [0.0, 0.0]], "a matrix with a nonzero element"),
])
def test_a_bad_phi0_is_refused_with_its_whole_message(value, allowed):
    """Each way phi0 can be wrong, with the value as given and what is allowed."""
    assert _message(lambda: _check_phi0(value)) == f"invalid phi0={value!r}: expected {allowed}"


def test_the_law_keeps_phi0_and_lam_as_checked():
    """The law's phi0 is the checked value (a float, or a tuple of rows, hashable), and lam may be
    one value per input; an integer phi0 becomes a float."""
    law = MFACLaw(phi0=[[1, 0], [0, 2]], lam=[1, 2])
    assert law.phi0 == ((1.0, 0.0), (0.0, 2.0)) and law.lam == (1.0, 2.0)
    hash(law)
    law = MFACLaw(phi0=3)
    assert law.phi0 == 3.0 and type(law.phi0) is float
    assert _message(lambda: MFACLaw(phi0=[[0.0]])) == "invalid phi0=[[0.0]]: expected a matrix with a nonzero element"


# --- the choices and phi_max ------------------------------------------------------------------

@pytest.mark.parametrize("kw, message", [
    (dict(coupling="block"), "invalid coupling='block': expected one of 'full', 'diagonal'"),
    (dict(reset="clip"), "invalid reset='clip': expected one of 'sign', 'dominance', 'bounds'"),
    (dict(reset="bounds"), 'invalid phi_max=None: expected a real number > 0 (reset="bounds" needs it)'),
    (dict(reset="bounds", phi_max=0.0), "invalid phi_max=0.0: expected > 0"),
    (dict(reset="bounds", phi_max=-1.0), "invalid phi_max=-1.0: expected > 0"),
    (dict(reset="bounds", phi_max="2"), "invalid phi_max='2': expected a real number > 0"),
    (dict(phi_max=2.0), 'invalid phi_max=2.0: expected None: only reset="bounds" reads it'),
    (dict(reset="dominance", b1=1.0, b2=1.0, alpha=1.0, phi_max=2.0),
     'invalid phi_max=2.0: expected None: only reset="bounds" reads it'),
    (dict(reset="dominance", b2=1.0, alpha=1.0),
     'invalid b1=None: expected a real number > 0 (reset="dominance" needs b1, b2 and alpha)'),
])
def test_a_bad_choice_or_reset_constant_is_refused_with_its_whole_message(kw, message):
    """The coupling and reset by their choices; phi_max required, > 0, by "bounds" and refused by
    every other rule; the dominance rule's constants checked on the law."""
    assert _message(lambda: MFACLaw(**kw)) == message


def test_each_reset_rule_takes_its_constants():
    """Every choice is accepted with the constants it needs (phi_max just above 0 and below 1 too,
    kept as a float); the estimator gets the rule and its constants."""
    for coupling in ("full", "diagonal"):
        assert MFACLaw(coupling=coupling).coupling == coupling
    law = MFACLaw(reset="bounds", phi_max=1e-9)
    assert law.phi_max == 1e-9
    law = MFACLaw(reset="bounds", phi_max=2)
    assert law.phi_max == 2.0 and type(law.phi_max) is float
    est = law._estimator(1)
    assert (est.reset_rule, est.phi_max, est.b1) == ("bounds", 2.0, None)
    law = MFACLaw(reset="dominance", b1=1, b2=0.5, alpha=3)
    assert (law.b1, law.b2, law.alpha, law.phi_max) == (1.0, 0.5, 3.0, None)
    assert MFACLaw(reset="sign").phi_max is None


# --- check_channels ----------------------------------------------------------------------------

def _square(law: str, ny: int, nu: int) -> str:
    return (f"invalid plant channels='{ny} output(s), {nu} input(s)': expected as many inputs as outputs: {law} "
            "needs a square plant")


LENGTH = "expected a real number or a sequence of 2 (one per input), shape (2,); got shape (3,)"


@pytest.mark.parametrize("law, ny, nu, message", [
    (MFACLaw(coupling="diagonal"), 2, 3, _square('MFACLaw with coupling="diagonal"', 2, 3)),
    (MFACLaw(coupling="diagonal"), 3, 2, _square('MFACLaw with coupling="diagonal"', 3, 2)),
    (MFACLaw(reset="dominance", b1=1.0, b2=0.5, alpha=3.0), 2, 3, _square('MFACLaw with reset="dominance"', 2, 3)),
    (_Channels(reset="dominance", b1=1.0, b2=0.5, alpha=3.0), 3, 1, _square('_Channels with reset="dominance"', 3, 1)),
    (MFACLaw(phi0=[[1.0, 0.0], [0.0, 1.0]]), 2, 3,
     "invalid phi0=((1.0, 0.0), (0.0, 1.0)): expected a real number or a 2 × 3 matrix (outputs × inputs), shape "
     "(2, 3); got shape (2, 2)"),
    (MFACLaw(phi0=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), 2, 2,
     "invalid phi0=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)): expected a real number or a 2 × 2 matrix "
     "(outputs × inputs), shape (2, 2); got shape (3, 3)"),
    (MFACLaw(phi0=2.0), 1, 2,
     "invalid phi0=2.0: expected a 1 × 2 matrix (a number fills the diagonal of a square plant's matrix only)"),
    (MFACLaw(coupling="diagonal", phi0=[[1.0, 0.1], [0.0, 1.0]]), 2, 2,
     'invalid phi0=((1.0, 0.1), (0.0, 1.0)): expected a diagonal 2 × 2 matrix: coupling="diagonal" estimates the '
     "diagonal only"),
    (MFACLaw(coupling="diagonal", phi0=[[1.0, 0.0], [0.0, 0.0]]), 2, 2,
     'invalid phi0=((1.0, 0.0), (0.0, 0.0)): expected a matrix with a nonzero diagonal: each loop of '
     'coupling="diagonal" needs a nonzero initial estimate'),
    (MFACLaw(lam=(0.5, 0.5, 0.5)), 2, 2, "invalid lam=(0.5, 0.5, 0.5): " + LENGTH),
    (_Channels(lam=(0.5, 0.5, 0.5)), 2, 2, "invalid lam=(0.5, 0.5, 0.5): " + LENGTH),
    (MFACLaw(rho=(0.5, 0.5, 0.5)), 2, 2, "invalid rho=(0.5, 0.5, 0.5): " + LENGTH),
    (MFACLaw(u_min=(-1.0, -1.0, -1.0)), 2, 2, "invalid u_min=(-1.0, -1.0, -1.0): " + LENGTH),
    (MFACLaw(u_max=(0.5, 0.5, 0.5)), 2, 2, "invalid u_max=(0.5, 0.5, 0.5): " + LENGTH),
    (MFACLaw(du_max=(0.5, 0.5, 0.5)), 2, 2, "invalid du_max=(0.5, 0.5, 0.5): " + LENGTH),
    (MFACLaw(lam=(0.5, 0.5)), 1, 1,
     "invalid lam=(0.5, 0.5): expected a real number or a sequence of 1 (one per input), shape (1,); got shape (2,)"),
    (_OneChannel(), 2, 2,
     "invalid plant channels='2 output(s), 2 input(s)': expected one output and one input: _OneChannel is a "
     "single-channel law"),
    (_OneChannel(), 1, 2,
     "invalid plant channels='1 output(s), 2 input(s)': expected one output and one input: _OneChannel is a "
     "single-channel law"),
])
def test_a_plant_the_law_cannot_take_is_refused_with_the_whole_message(law, ny, nu, message):
    """Square-only options name the law's class and the option; phi0 is checked against the
    plant's matrix, a diagonal one with coupling="diagonal"; each per-input value (the output
    limits too) against the inputs; a single-channel law of the family refuses channels."""
    assert _message(lambda: law.check_channels(ny, nu)) == message


@pytest.mark.parametrize("law, ny, nu", [
    (_OneChannel(), 1, 1),
    (MFACLaw(), 1, 1),
    (MFACLaw(lam=(0.5,), rho=(0.5,), u_min=(-1.0,), u_max=(1.0,), du_max=(0.5,)), 1, 1),
    (MFACLaw(), 3, 3),
    (MFACLaw(phi0=[[1.0, 0.5, 0.0]]), 1, 3),
    (MFACLaw(phi0=[[1.0], [0.5]], lam=(2.0,)), 2, 1),
    (MFACLaw(phi0=[[0.0, 1.0], [1.0, 0.0]]), 2, 2),  # full coupling: a zero diagonal is an estimate too
    (MFACLaw(phi0=[[1.0, 0.5], [0.5, 1.0]], lam=(1.0, 2.0), rho=(0.5, 1.0), u_min=(-1.0, -2.0),
             u_max=(1.0, 2.0), du_max=(0.5, 1.0)), 2, 2),
    (MFACLaw(coupling="diagonal", phi0=[[1.0, 0.0], [0.0, -2.0]], lam=(1.0, 2.0)), 2, 2),
    (MFACLaw(coupling="diagonal"), 3, 3),
    (MFACLaw(reset="dominance", b1=1.0, b2=0.5, alpha=3.0), 2, 2),
    (_Channels(lam=(1.0, 2.0)), 2, 2),  # no output limits to check
    (_Channels(phi0=[[1.0, 0.0, 2.0]]), 1, 3),
])
def test_a_plant_the_law_can_take_passes(law, ny, nu):
    """The accepted side of every check: square or not, a full phi0 with any nonzero pattern, a
    diagonal phi0 with coupling="diagonal", every per-input value of the plant's length, and a
    law of the family without the output limits."""
    assert law.check_channels(ny, nu) is None


# --- values per realization ----------------------------------------------------------------------

STEPS = 10
T = 4
LAW = dict(eta=0.5, mu=0.75, lam=1.75, eps=1e-3, phi0=2.0, rho=0.5)


def _histories(batch):
    """One step at t = 4 of a fresh run: Δu(t-1) = 0.5, Δy_hat(t) = 3, y*(t+1) = 8 (the hand-worked step)."""
    y_hat = np.zeros((STEPS + 1, batch))
    dy_hat = np.zeros((STEPS + 1, batch))
    u = np.zeros((STEPS + 2, batch))
    y_hat[1:5] = np.array([0.0, 2.0, 1.0, 4.0])[:, None]
    dy_hat[1:5] = np.array([0.0, 2.0, -1.0, 3.0])[:, None]
    u[1:4] = np.array([0.25, 1.0, 1.5])[:, None]
    y_star = np.array([0.0, 0.0, 0.0, 2.0, 7.0, 8.0] + [10.0] * 10)
    return y_hat, dy_hat, u, y_star


@pytest.mark.parametrize("name, values", [
    ("eta", [0.25, 0.5, 1.0]),
    ("mu", [0.25, 0.75, 4.0]),
    ("lam", [0.5, 1.75, 8.0]),
    ("rho", [0.25, 0.5, 1.0]),
])
def test_each_value_per_realization_is_the_law_at_that_value(name, values):
    """Realization b of a run given values[name] steps as a run of the law at values[name][b],
    bit for bit (its input and its estimate); the values differ in what they give, so a value
    taken for another field or ignored is seen."""
    run = MFACLaw(**LAW).start(3, STEPS)
    run.take_realization_values({name: values})  # a list: taken as floats
    u_t = run.step(T, *_histories(3))
    for b, value in enumerate(values):
        alone = MFACLaw(**(LAW | {name: value})).start(1, STEPS)
        assert u_t[b] == alone.step(T, *_histories(1))[0]
        assert run.phi_log[T, b] == alone.phi_log[T, 0]
    assert len(set(u_t.tolist())) == 3


def test_values_of_several_fields_together():
    """All four at once, each realization as the law at its four values."""
    values = dict(eta=np.array([0.25, 1.0]), mu=np.array([4.0, 0.25]), lam=np.array([8.0, 0.5]),
                  rho=np.array([1.0, 0.25]))
    run = MFACLaw(**LAW).start(2, STEPS)
    run.take_realization_values(values)
    u_t = run.step(T, *_histories(2))
    for b in range(2):
        alone = MFACLaw(**(LAW | {k: float(v[b]) for k, v in values.items()})).start(1, STEPS)
        assert u_t[b] == alone.step(T, *_histories(1))[0]
        assert run.phi_log[T, b] == alone.phi_log[T, 0]


def test_realization_values_that_cannot_be_taken_are_refused_with_the_whole_message():
    """A name outside the law's fields, an array of another shape than (B,) (a column too), any
    value on a plant with channels (sorted names); nothing to take is accepted on either."""
    run = MFACLaw().start(3, STEPS)
    assert _message(lambda: run.take_realization_values({"eps": np.ones(3)})) == (
        "invalid realization values='eps': expected one of eta, mu, lam, rho")
    assert _message(lambda: run.take_realization_values({"lam": np.ones(4)})) == (
        "invalid realization values['lam'] shape=(4,): expected (3,): one per realization")
    assert _message(lambda: run.take_realization_values({"rho": np.ones((3, 1))})) == (
        "invalid realization values['rho'] shape=(3, 1): expected (3,): one per realization")
    channels = MFACLaw().start(3, STEPS, ny=2, nu=2)
    assert _message(lambda: channels.take_realization_values({"rho": np.ones(3), "lam": np.ones(3)})) == (
        "invalid realization values=['lam', 'rho']: expected none on a plant with several channels")
    channels.take_realization_values({})
    run.take_realization_values({})


# --- a law without the output limits -------------------------------------------------------------

@pytest.mark.parametrize("ny, nu", [(1, 1), (2, 2), (1, 2)])
def test_a_law_without_output_limits_applies_its_move_as_it_is(ny, nu):
    """No step factor (rho = 1 on every input), no saturation and no rate bound: u(t) = u(t-1) + 2
    on every input from any u(t-1), a large one too, in the plant's shape."""
    batch = 2
    phi0 = 1.0 if ny == nu else [[1.0] * nu] * ny
    run = _Move(phi0=phi0).start(batch, STEPS, ny=ny, nu=nu)
    shape = (batch,) if (ny, nu) == (1, 1) else (batch, nu)
    y_hat = np.zeros((STEPS + 1, *shape[:1], *(() if ny == 1 and nu == 1 else (ny,))))
    u = np.zeros((STEPS + 2, *shape))
    u[T - 1] = 1e6
    u[T - 2] = 1e6 - 1.0
    u_t = run.step(T, y_hat, y_hat.copy(), u, np.zeros(STEPS + 2))
    assert u_t.shape == shape
    np.testing.assert_array_equal(u_t, np.full(shape, 1e6 + 2.0))


# --- the output limits ----------------------------------------------------------------------------

INF = float("inf")


@pytest.mark.parametrize("kw, message", [
    (dict(u_min=1.0, u_max=1.0), "invalid u_min=1.0: expected < u_max = 1.0"),
    (dict(u_min=0.0, u_max=(1.0, -1.0)), "invalid u_min=0.0: expected < u_max = (1.0, -1.0)"),
    (dict(u_min=(0.0, 2.0), u_max=1.0), "invalid u_min=(0.0, 2.0): expected < u_max = 1.0"),
    (dict(u_min=(0.0, 1.0), u_max=(1.0, 1.0)), "invalid u_min=(0.0, 1.0): expected < u_max = (1.0, 1.0)"),
    (dict(u_min=-INF, u_max=-INF), "invalid u_min=-inf: expected < u_max = -inf"),
    (dict(u_min=INF), "invalid u_min=inf: expected < u_max = inf"),
    (dict(u_min="0"), "invalid u_min='0': expected a real number"),
    (dict(u_max=None), "invalid u_max=None: expected a real number"),
    (dict(rho=(0.5, 0.0)), "invalid rho[1]=0.0: expected in (0, 1]"),
    (dict(rho=1.5), "invalid rho=1.5: expected in (0, 1]"),
    (dict(du_max=0.0), "invalid du_max=0.0: expected > 0"),
    (dict(du_max=-1.0), "invalid du_max=-1.0: expected > 0"),
    (dict(du_max=(1.0, 0.0)), "invalid du_max[1]=0.0: expected > 0"),
    (dict(du_max=float("nan")), "invalid du_max=nan: expected a finite real number > 0"),
])
def test_bad_output_limits_are_refused_with_their_whole_message(kw, message):
    """Bounds compared wherever they can be before the plant is known (two numbers, a number and a
    sequence, two sequences of one length), equal ones too; rho in (0, 1] and du_max > 0, each
    entry by its index."""
    assert _message(lambda: MFACLaw(**kw)) == message


def test_output_limits_accepted_at_their_bounds_and_normalized():
    """rho = 1 and just above 0, du_max just above 0 (and below 1) or inf, infinite input bounds;
    integers become floats and sequences tuples. Bounds of two lengths are not compared on
    construction (the plant's check refuses them); the saturation and the rate bound are on where
    some input is bounded."""
    law = MFACLaw(rho=1, du_max=1e-9, u_min=-1, u_max=2)
    assert (law.rho, law.du_max, law.u_min, law.u_max) == (1.0, 1e-9, -1.0, 2.0)
    assert all(type(v) is float for v in (law.rho, law.du_max, law.u_min, law.u_max))
    assert law.saturated and law.rate_bounded
    law = MFACLaw(rho=[1e-9, 1], du_max=[INF, 0.5], u_min=[-INF, 0], u_max=[INF, INF])
    assert (law.rho, law.du_max, law.u_min, law.u_max) == ((1e-9, 1.0), (INF, 0.5), (-INF, 0.0), (INF, INF))
    assert law.saturated and law.rate_bounded
    law = MFACLaw(u_min=(0.0, 0.0, 0.0), u_max=(1.0, 1.0))
    assert (law.u_min, law.u_max) == ((0.0, 0.0, 0.0), (1.0, 1.0))
    law = MFACLaw(u_min=(-INF, -INF, -INF), u_max=(INF, 1.0))
    assert law.saturated
    law = MFACLaw(du_max=INF)
    assert law.du_max == INF and not law.rate_bounded and not law.saturated
    assert not MFACLaw().saturated and not MFACLaw().rate_bounded
    assert MFACLaw(u_max=1.0).saturated and MFACLaw(u_min=-1.0).saturated
    assert MFACLaw(u_min=(-INF, -1.0)).saturated and MFACLaw(u_max=(INF, 1.0)).saturated
    assert not MFACLaw(u_min=(-INF, -INF), u_max=(INF, INF)).saturated


# --- what a run carries ---------------------------------------------------------------------------

@pytest.mark.parametrize("kw, ny, carried", [
    (dict(), 1, {"estimator.phi": 2}),
    (dict(), 2, {"estimator.phi": 8}),
    (dict(stale="hold"), 1, {"estimator.phi": 2, "last_fresh.started": 1, "last_fresh.y": 2, "last_fresh.u_before": 2}),
    (dict(gate_estimator=True), 2,
     {"estimator.phi": 8, "last_fresh.started": 1, "last_fresh.y": 4, "last_fresh.u_before": 4}),
])
def test_a_run_carries_the_memory_of_the_last_fresh_step_only_with_the_stale_data_options(kw, ny, carried):
    """The state a run carries from step to step (an I/O system's state vector) is the estimate
    alone for the law as printed; the memory of the last fresh step joins it only when a
    stale-data option reads it (sizes for a batch of two, one and two channels)."""
    from toolbox.controllers.iosys import carried_state

    run = MFACLaw(**kw).start(2, STEPS, ny=ny, nu=ny)
    assert {k: v.size for k, v in carried_state(run).items()} == carried
    assert (run.last_fresh is None) == (not kw)
