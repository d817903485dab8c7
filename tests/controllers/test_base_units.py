"""The controller contract function by function, on toy laws (toolbox/controllers/base.py):
the defaults a law and its run declare, the keyword check of the dataclasses, the
controller's checks, label, read-through and copies, starting a law with channels or
through the adapter of the earlier five-argument contract, and the whole messages.
No closed loop is run here.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from toolbox.controllers.base import (
    _KEYWORDS,
    Controller,
    Law,
    LawRun,
    _FiveArgumentRun,
    _generated_keywords,
    start_law,
)
from toolbox.errors import ParameterError
from toolbox.network import Receiver


class _Run(LawRun):
    def __init__(self, batch, steps, channels=None):
        self.batch, self.steps, self.channels = batch, steps, channels

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        return np.full(self.batch, float(t))


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Gain(Law):
    """A toy law with two fields, one of them not an __init__ keyword."""

    gain: float = 1.0
    hidden: int = dataclasses.field(default=0, init=False)

    def start(self, batch, steps, **channels):
        return _Run(batch, steps, channels or None)


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Wide(_Gain):
    """A law that takes any channel count."""

    def check_channels(self, ny, nu):
        pass


def _message(make, error=ParameterError):
    with pytest.raises(error) as err:
        make()
    return str(err.value)


# --- the law and its run -------------------------------------------------------------------

def test_a_law_and_its_run_declare_the_documented_defaults():
    """A law reads one reference value ahead, declares no lookback, is not batch independent and
    takes no number per realization; a run carries nothing declared, has no channel axis and no records."""
    law = _Gain()
    assert law.horizon == 1 and law.lookback is None
    assert Law.batch_independent is False and Law.realization_fields == ()
    assert Law.registry_slot == "law"
    run = law.start(2, 5)
    assert LawRun.carried is None and LawRun.channel_axis is False
    assert run.signals() == {}
    assert law.__post_init__() is None


def test_the_base_run_takes_no_realization_values_and_names_what_it_got():
    """An empty mapping is nothing to take; any name is refused, sorted, naming the run's class."""
    run = _Gain().start(2, 5)
    run.take_realization_values({})
    assert _message(lambda: run.take_realization_values({"b": np.ones(2), "a": np.ones(2)})) == (
        "invalid realization values=['a', 'b']: expected none: _Run takes no law number per realization")


@pytest.mark.parametrize("ny, nu", [(2, 1), (1, 2), (3, 3)])
def test_the_base_law_takes_one_output_and_one_input(ny, nu):
    """check_channels refuses every other count, naming the plant's channels and the law."""
    _Gain().check_channels(1, 1)
    assert _message(lambda: _Gain().check_channels(ny, nu)) == (
        f"invalid plant channels='{ny} output(s), {nu} input(s)': expected one output and one input: _Gain is a "
        "single-channel law")


# --- the keyword check ---------------------------------------------------------------------

def test_an_unknown_keyword_lists_the_keywords_of_the_class():
    """The first unknown keyword is named with its value and the sorted __init__ keywords
    (a field with init=False is not one); known keywords pass. The class's cached keywords are
    dropped first, so they are found afresh here."""
    _KEYWORDS.pop(_Gain, None)
    _KEYWORDS.pop(Controller, None)
    assert _Gain(gain=2.0).gain == 2.0
    assert _message(lambda: _Gain(gain=1.0, gian=2.0, other=3)) == (
        "invalid gian=2.0: expected a keyword of _Gain: one of gain")
    assert _message(lambda: Controller(law=_Gain(), lable="x")) == (
        "invalid lable='x': expected a keyword of Controller: one of label, law, receiver")


def test_the_generated_keywords_are_those_of_the_dataclass_init_and_cached():
    """A dataclass's generated __init__ gives its init fields (a subclass the same); a class with
    its own __init__ gives None (not checked), a non-dataclass owner too, and the answer is cached."""
    _KEYWORDS.pop(_Gain, None)
    _KEYWORDS.pop(_Wide, None)
    assert _generated_keywords(_Gain) == frozenset({"gain"})
    assert _KEYWORDS[_Gain] == frozenset({"gain"})
    assert _generated_keywords(_Wide) == frozenset({"gain"})
    assert _generated_keywords(_Gain) == frozenset({"gain"})  # from the cache

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class _OwnInit(Law):
        x: float = 0.0

        def __init__(self, **kw):
            object.__setattr__(self, "x", kw.get("y", 0.0))

        def start(self, batch, steps):
            return _Run(batch, steps)

    assert _generated_keywords(_OwnInit) is None
    assert _OwnInit(y=3.0).x == 3.0  # a hand-written __init__ is left alone
    assert _generated_keywords(_OwnInit) is None

    class _Plain(Law):
        def __init__(self, **kw):
            pass

        def start(self, batch, steps):
            return _Run(batch, steps)

    assert _generated_keywords(_Plain) is None
    _Plain(anything=1)


def test_a_dataclass_owner_without_generated_init_is_not_checked():
    """A subclass that is not itself a dataclass inherits the generated __init__ of its base:
    the keywords are the base's."""
    class _Sub(_Gain):
        pass

    assert _generated_keywords(_Sub) == frozenset({"gain"})
    assert _message(lambda: _Sub(gaen=1.0)) == "invalid gaen=1.0: expected a keyword of _Sub: one of gain"


# --- the controller ------------------------------------------------------------------------

@pytest.mark.parametrize("kw, message", [
    (dict(law="MFAC"), "invalid law='MFAC': expected a toolbox.controllers.Law"),
    (dict(law=_Gain(), receiver="hold"), "invalid receiver='hold': expected a toolbox.network.Receiver"),
    (dict(law=_Gain(), label=3), "invalid label=3: expected a string"),
])
def test_a_controller_checks_its_parts_with_the_whole_message(kw, message):
    """Each of the three fields is checked for its type, in order."""
    assert _message(lambda: Controller(**kw)) == message


def test_a_controller_is_labelled_by_its_law_unless_told_and_reads_the_horizon_through():
    """The default label is the law's class name; name is the label; the horizon is the law's;
    the default receiver is Receiver()."""
    c = Controller(_Gain())
    assert c.label == "_Gain" and c.name == "_Gain" and c.horizon == 1
    assert c.receiver == Receiver()
    named = Controller(_Gain(), label="mine")
    assert named.label == "mine" and named.name == "mine"
    assert Controller.registry_slot == "controller"

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class _Far(_Gain):
        @property
        def horizon(self):
            return 7

    assert Controller(_Far()).horizon == 7


def test_a_controller_reads_its_laws_parameters_through():
    """A field of the law (and a class attribute of it) reads through; an unknown name names the
    controller and the law; a private name is never looked up on the law."""
    c = Controller(_Gain(gain=2.5), label="g")
    assert c.gain == 2.5 and c.hidden == 0
    assert c.batch_independent is False
    with pytest.raises(AttributeError) as err:
        c.gian  # noqa: B018
    assert str(err.value) == "controller 'g' has no attribute 'gian' (nor has its law _Gain)"
    with pytest.raises(AttributeError) as err:
        c._secret  # noqa: B018
    assert str(err.value) == "_secret"


def test_a_half_built_controller_does_not_recurse_on_a_missing_name():
    """Before its fields are set (unpickling, copying) the read-through raises AttributeError."""
    c = object.__new__(Controller)
    with pytest.raises(AttributeError) as err:
        c.gain  # noqa: B018
    assert str(err.value) == "gain"


def test_replace_changes_law_parameters_the_receiver_and_the_label_in_one_call():
    """replace routes law, receiver and label to the controller and the rest to the law (checked)."""
    c = Controller(_Gain(gain=1.0), label="a")
    d = c.replace(gain=3.0, label="b", receiver=Receiver.naive())
    assert (d.gain, d.label, d.receiver) == (3.0, "b", Receiver.naive())
    assert (c.gain, c.label) == (1.0, "a")
    e = c.replace(law=_Wide(gain=4.0))
    assert type(e.law) is _Wide and e.gain == 4.0 and e.label == "a"
    f = c.replace(law=_Wide(gain=4.0), gain=5.0)
    assert type(f.law) is _Wide and f.gain == 5.0
    assert c.replace() == c
    assert _message(lambda: c.replace(nothing=1.0)) == "invalid nothing=1.0: expected a keyword of _Gain: one of gain"


def test_parameters_are_the_plain_data_of_the_controller():
    """parameters() is to_dict of the controller: its kind, law, receiver and label."""
    p = Controller(_Gain(gain=2.0), label="x").parameters()
    assert p["kind"] == "Controller" and p["label"] == "x"
    assert p["law"]["gain"] == 2.0


def test_a_controller_starts_its_law_with_the_channel_counts():
    """start hands ny= and nu= to the law only when given."""
    c = Controller(_Wide())
    assert c.start(3, 9).channels is None
    run = c.start(3, 9, ny=2, nu=1)
    assert (run.batch, run.steps, run.channels) == (3, 9, {"ny": 2, "nu": 1})


def test_a_law_without_lookback_cannot_become_an_io_system():
    """to_iosys names the controller and says what the law lacks, or the law's own reason."""
    assert _message(lambda: Controller(_Gain(), label="g").to_iosys(), NotImplementedError) == (
        "g: _Gain declares no lookback (how many past samples its run reads) and its run no carried state; "
        "declare both to make it an I/O system (see the interoperability page)")

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class _Says(_Gain):
        @property
        def iosys_missing(self):
            return "it solves a QP"

    assert _message(lambda: Controller(_Says(), label="q").to_iosys(), NotImplementedError) == "q: it solves a QP"


# --- starting a law ------------------------------------------------------------------------

def test_start_law_checks_the_channels_before_starting_with_them():
    """With channels the law's check runs first (the base refuses), then start gets ny= and nu=;
    a bare law is started like a controller."""
    assert _message(lambda: start_law(Controller(_Gain()), 2, 5, ny=2, nu=2)).startswith(
        "invalid plant channels='2 output(s), 2 input(s)'")
    run = start_law(Controller(_Wide()), 2, 5, ny=2, nu=3)
    assert (run.batch, run.steps, run.channels) == (2, 5, {"ny": 2, "nu": 3})
    run = start_law(_Wide(), 2, 5, ny=1, nu=2)
    assert run.channels == {"ny": 1, "nu": 2}
    run = start_law(_Gain(), 4, 6)
    assert (run.batch, run.steps, run.channels) == (4, 6, None)


def test_start_law_refuses_a_run_without_a_step():
    """A start that returns something without a callable step names it and the contract."""
    @dataclasses.dataclass(frozen=True, kw_only=True)
    class _NoStep(Law):
        def start(self, batch, steps):
            return [batch]

    assert _message(lambda: start_law(_NoStep(), 1, 2)) == (
        "invalid law.start='list': expected a run with a step(t, y_hat, dy_hat, u, y_star, arrived) method "
        "(toolbox.controllers.LawRun)")


class _OldRun:
    """The earlier contract: step without ``arrived``, and records."""

    def __init__(self, with_signals=True):
        self.calls = []
        if with_signals:
            self.signals = lambda: {"phi": np.ones((3, 1))}

    def step(self, t, y_hat, dy_hat, u, y_star):
        self.calls.append((t, y_hat, dy_hat, u, y_star))
        return np.array([float(t)])


@dataclasses.dataclass(frozen=True, kw_only=True)
class _OldLaw(Law):
    with_signals: bool = True

    def start(self, batch, steps):
        return _OldRun(self.with_signals)


def test_a_five_argument_run_is_adapted_with_a_deprecation_warning():
    """The adapter drops ``arrived``, passes the records through (none if the run has none), and
    the warning names the run's class and the argument to add."""
    with pytest.warns(DeprecationWarning) as record:
        run = start_law(_OldLaw(), 1, 2)
    assert str(record[0].message) == (
        "_OldRun.step takes no 'arrived' argument (the earlier five-argument contract); add it: "
        "step(t, y_hat, dy_hat, u, y_star, arrived=None) (see the Extending page)")
    assert isinstance(run, _FiveArgumentRun)
    np.testing.assert_array_equal(run.step(4, "y_hat", "dy_hat", "u", "y_star", np.ones(1, dtype=bool)), [4.0])
    assert run.run.calls == [(4, "y_hat", "dy_hat", "u", "y_star")]
    assert list(run.signals()) == ["phi"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        assert start_law(_OldLaw(with_signals=False), 1, 2).signals() == {}


def test_a_run_whose_step_has_no_readable_signature_is_taken_as_it_is():
    """A builtin step (no signature to read) is neither refused nor adapted."""
    class _Builtin:
        step = staticmethod(max)

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class _BuiltinLaw(Law):
        def start(self, batch, steps):
            return _Builtin()

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run = start_law(_BuiltinLaw(), 1, 2)
    assert isinstance(run, _Builtin)


def test_a_current_run_is_returned_as_it_is():
    """A six-argument step needs no adapter and no warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run = start_law(Controller(_Gain()), 2, 3)
    assert type(run) is _Run


def test_a_law_with_a_lookback_becomes_an_io_system_of_its_own_numbers(monkeypatch):
    """to_iosys hands LawSystem a starter of this controller's runs, the label, the lookback, the
    horizon and the first step, and asks for the system at the sample time under the name given
    (the label by default)."""
    import toolbox.controllers.iosys as iosys

    made = []

    class _System:
        def __init__(self, start, label, lookback, horizon, first_step):
            made.append(dict(run=start(3, 8), label=label, lookback=lookback, horizon=horizon, first=first_step))

        def system(self, dt, name):
            made[-1].update(dt=dt, name=name)
            return "system"

    monkeypatch.setattr(iosys, "LawSystem", _System)

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class _Back(_Gain):
        @property
        def lookback(self):
            return 2

        @property
        def horizon(self):
            return 4

    c = Controller(_Back(), label="b")
    assert c.to_iosys(0.5, first_step=7, name="sys") == "system"
    c.to_iosys()
    first, second = made
    assert (first["run"].batch, first["run"].steps) == (3, 8) and type(first["run"]) is _Run
    assert (first["label"], first["lookback"], first["horizon"], first["first"]) == ("b", 2, 4, 7)
    assert (first["dt"], first["name"]) == (0.5, "sys")
    assert (second["first"], second["dt"], second["name"]) == (5, 1, "b")


def test_a_class_without_a_dataclass_init_has_no_keywords_to_check():
    """A class whose __init__ is object's (no code) or was compiled from a string but belongs to
    no dataclass is not checked (None), like a hand-written one."""
    from toolbox.controllers.base import _NamedKeywords

    class _Bare(_NamedKeywords):
        pass

    namespace = {}
    exec(compile("def __init__(self, **kw):\n    self.kw = kw\n", "<string>", "exec"), namespace)

    class _FromString(_NamedKeywords):
        __init__ = namespace["__init__"]

    assert _generated_keywords(_Bare) is None
    assert _generated_keywords(_FromString) is None
    assert _FromString(anything=1).kw == {"anything": 1}
