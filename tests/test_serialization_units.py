"""The plain-data form of configuration objects piece by piece (toolbox/serialization.py):
what to_dict writes for each kind of value (own and user classes, arrays, mappings, NumPy
scalars, functions, other objects), the strict form the results store hashes and its
refusals with their whole messages, from_dict's messages and where it says the error is,
the module / fingerprint check, old parameter names, value_from_data's conversions and
the registry slot of a field. No closed loop is run here.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
import warnings

import numpy as np
import pytest

from toolbox.controllers import MFAC
from toolbox.errors import ConfigurationError, DeprecatedNameWarning, FingerprintError
from toolbox.fingerprint import fingerprint_data
from toolbox.network import AttackModel, BernoulliDoS, Network, Receiver, UniformQuantizer
from toolbox.plants import HistoryPlant, PaperPlant
from toolbox.registry import register, unregister
from toolbox.serialization import field_slot, from_dict, own_class, to_dict, value_from_data
from toolbox.studies import StudyEntry

#: The advice that ends every refusal of the strict form.
ADVICE = ("Declare a fingerprint that you change whenever its code changes its results: "
          "toolbox.register(..., fingerprint=\"v1\") or a __fingerprint__ = \"v1\" attribute (see the Extending page "
          "of the docs); or run without a store (store=False; --no-store on the command line)")


@dataclasses.dataclass(frozen=True)
class GainPlant(HistoryPlant):
    """A user's plant without a declared fingerprint."""

    k: float = 1.0
    hidden: int = dataclasses.field(default=0, init=False)

    def step(self, t, y, u):
        return self.k * u[t]


@dataclasses.dataclass(frozen=True)
class StampedPlant(HistoryPlant):
    """A user's plant that declares its fingerprint as an attribute."""

    k: float = 1.0
    __fingerprint__ = "stamped-v3"

    def step(self, t, y, u):
        return self.k * u[t]


@dataclasses.dataclass(frozen=True)
class KindPlant(HistoryPlant):
    """A user's plant with a field named like a key of the plain-data form."""

    kind: str = "x"

    def step(self, t, y, u):
        return u[t]


@dataclasses.dataclass(frozen=True)
class EmptyPlant(HistoryPlant):
    """A user's plant without parameters."""

    def step(self, t, y, u):
        return u[t]


@dataclasses.dataclass(frozen=True)
class UserAttack(AttackModel):
    """A user's attack model without a declared fingerprint."""

    def sample(self, rngs, steps):
        return np.ones((len(rngs), steps + 1), dtype=bool)


def _user_function(x):
    return x


@pytest.fixture
def registered():
    """Register parts for one test and remove them afterwards."""
    names = []

    def add(obj, **kw):
        register(obj, **kw)
        names.append((kw.get("slot") or getattr(obj, "registry_slot", "function"), kw.get("name") or obj.__name__))
        return obj

    yield add
    for slot, name in names:
        unregister(slot, name)


# ----------------------------------------------------------------------------- to_dict

def test_an_own_class_is_written_by_its_name_and_its_init_fields_only():
    """No ``module`` or ``fingerprint`` key for the toolbox's classes; nested parts become
    tables; a registered or unregistered own class is named by its ``__name__``."""
    assert to_dict(BernoulliDoS(0.25)) == {"kind": "BernoulliDoS", "arrival_prob": 0.25}
    assert to_dict(Network(attack=BernoulliDoS(0.5))) == {
        "kind": "Network", "attack": {"kind": "BernoulliDoS", "arrival_prob": 0.5},
        "quantizer": None, "packets": "joint"}
    entry = to_dict(StudyEntry(MFAC(), ("a",)))
    assert entry["kind"] == "StudyEntry" and "module" not in entry


def test_a_users_class_carries_its_module_and_its_declared_fingerprint():
    """A user's class also names its module (and its fingerprint when it declares one); a
    field with ``init=False`` is not written (the class could not take it back)."""
    assert to_dict(GainPlant(2.0)) == {"kind": "GainPlant", "module": __name__, "k": 2.0}
    assert to_dict(StampedPlant()) == {"kind": "StampedPlant", "module": __name__, "fingerprint": "stamped-v3",
                                       "k": 1.0}


def test_a_registered_class_is_written_by_its_registered_name(registered):
    """The kind a file names it by, which need not be its class name."""
    registered(GainPlant, name="Gain2")
    assert to_dict(GainPlant(3.0)) == {"kind": "Gain2", "module": __name__, "k": 3.0}


def test_an_unregistered_users_class_is_named_by_its_qualified_name():
    """Two classes of one name in one module (defined in two functions) are told apart."""

    @dataclasses.dataclass(frozen=True)
    class Local(HistoryPlant):
        def step(self, t, y, u):
            return u[t]

    assert to_dict(Local())["kind"] == Local.__qualname__
    assert Local.__qualname__.endswith("<locals>.Local")


def test_a_users_class_with_a_reserved_field_name_cannot_be_written():
    """A field named ``kind`` would be read back as the class's kind: refused with the
    place, the class and what to do."""
    with pytest.raises(ConfigurationError) as err:
        to_dict({"a": [KindPlant()]})
    assert str(err.value) == ("config.a[0]: KindPlant has a field named 'kind', a key of the plain-data form (kind, "
                              "module, fingerprint); rename the field")


def test_values_become_plain_data():
    """Tuples and arrays become lists (an array of objects element by element), mapping
    keys strings, NumPy scalars Python numbers; None, strings, booleans and numbers stay."""
    data = to_dict({1: (1, 2.5, (True, None)), "s": "x"})
    assert data == {"1": [1, 2.5, [True, None]], "s": "x"}
    assert list(data) == ["1", "s"]
    ints = to_dict(np.array([[1, 2], [3, 4]]))
    assert ints == [[1, 2], [3, 4]] and type(ints[0][0]) is int
    assert to_dict(np.array([0.5, -1.0])) == [0.5, -1.0]
    assert to_dict(np.array([True, False])) == [True, False]
    assert to_dict(np.array([BernoulliDoS(0.5), 2], dtype=object)) == [
        {"kind": "BernoulliDoS", "arrival_prob": 0.5}, 2]
    for scalar, plain in ((np.float64(1.5), 1.5), (np.int32(-3), -3), (np.bool_(True), True)):
        out = to_dict(scalar)
        assert out == plain and type(out) is type(plain)


def test_functions_are_written_by_registered_name_and_other_objects_as_placeholders(registered):
    """A registered function by its name; an unregistered callable and any other object as a
    placeholder no file can name (it is never turned back into code)."""
    assert to_dict(_user_function) == f"<callable {__name__}._user_function>"
    assert to_dict(functools.partial(_user_function, 1)) == "<callable functools.partial>"
    registered(_user_function, name="user_function_x")
    assert to_dict(_user_function) == "user_function_x"
    assert to_dict(object()) == "<object builtins.object>"
    assert to_dict(1 + 2j) == "<object builtins.complex>"
    assert to_dict(types.SimpleNamespace(a=1)) == "<object types.SimpleNamespace>"


def test_a_callable_without_a_module_of_its_own_is_named_by_its_types():
    """A method descriptor has no ``__module__``; an object may set it to None: the
    placeholder then names the module of its type."""
    assert to_dict({"f": str.upper}) == {"f": "<callable builtins.str.upper>"}

    class Doubler:
        def __call__(self, x):
            return 2 * x

    doubler = Doubler()
    doubler.__module__ = None
    assert to_dict(doubler) == f"<callable {__name__}.{Doubler.__qualname__}>"
    assert not own_class(str.upper)
    with pytest.raises(FingerprintError, match=r"^config: the results store cannot tell the callable "
                                               r"builtins\.str\.upper apart"):
        fingerprint_data(str.upper)


def test_own_class_is_the_toolbox_package_and_its_modules_only():
    """``toolbox`` and ``toolbox.*`` are the toolbox's; a plugin module whose name starts
    with "toolbox" is not, nor an object without a module."""
    assert own_class(BernoulliDoS) and own_class(type("T", (), {"__module__": "toolbox"}))
    assert not own_class(type("T", (), {"__module__": "toolbox_plugin_tank"}))
    assert not own_class(GainPlant)
    assert not own_class(type("T", (), {"__module__": None}))


# ------------------------------------------------------------------ the strict form

def test_the_strict_form_refuses_a_users_class_without_a_fingerprint_with_the_whole_message():
    """The message names where the part is, what it is, why it cannot be told apart, and
    what to do."""
    with pytest.raises(FingerprintError) as err:
        fingerprint_data(Network(attack=UserAttack()))
    assert str(err.value) == (f"config.attack: the results store cannot tell the class {__name__}.UserAttack apart "
                              f"from another one (declares no fingerprint). {ADVICE}")


def test_the_strict_form_refuses_what_is_not_data_naming_the_place():
    """Non-string keys, an object that is not data, a callable without a fingerprint; the
    place is the dotted path with list indices."""
    cases = [
        ({"a": {1: 2}}, "config.a: the results store cannot tell a mapping with keys that are not strings apart "
                        "from another one (only string keys are data)"),
        ([1, types.SimpleNamespace()], "config[1]: the results store cannot tell a types.SimpleNamespace apart from "
                                       "another one (it is not plain data)"),
        ({"f": _user_function}, f"config.f: the results store cannot tell the callable {__name__}._user_function "
                                "apart from another one (declares no fingerprint)"),
    ]
    for value, start in cases:
        with pytest.raises(FingerprintError) as err:
            fingerprint_data(value)
        assert str(err.value) == f"{start}. {ADVICE}"
    assert to_dict({1: object()}) == {"1": "<object builtins.object>"}  # the plain form writes a placeholder


def test_the_strict_form_looks_inside_object_arrays_and_partials():
    """An array of objects entry by entry, a partial's function, arguments and keywords:
    each refusal names its place inside them."""
    from toolbox.plants.process import quadruple_tank_rhs

    cases = [
        ({"a": np.array([1, object()], dtype=object)}, "config.a[1]: the results store cannot tell a "
                                                       "builtins.object apart from another one (it is not plain data)"),
        (functools.partial(_user_function), f"config.func: the results store cannot tell the callable "
                                            f"{__name__}._user_function apart from another one (declares no "
                                            "fingerprint)"),
        (functools.partial(quadruple_tank_rhs, object()),
         "config.args[0]: the results store cannot tell a builtins.object apart from another one (it is not plain "
         "data)"),
        (functools.partial(quadruple_tank_rhs, b=object()),
         "config.keywords.b: the results store cannot tell a builtins.object apart from another one (it is not plain "
         "data)"),
    ]
    for value, start in cases:
        with pytest.raises(FingerprintError) as err:
            fingerprint_data(value)
        assert str(err.value) == f"{start}. {ADVICE}"


def test_a_python_control_object_other_than_a_system_is_not_data():
    """A frequency response is neither an LTI system nor a NonlinearIOSystem: the strict
    form refuses it by its type, the plain form writes a placeholder."""
    import control

    response = control.frd([1.0, 2.0], [0.1, 1.0])
    name = type(response).__qualname__
    with pytest.raises(FingerprintError) as err:
        fingerprint_data({"g": response})
    assert str(err.value) == (f"config.g: the results store cannot tell the python-control object {name} apart "
                              f"from another one (only LTI systems and NonlinearIOSystem are known by content). "
                              f"{ADVICE}")
    assert to_dict(response) == f"<callable {type(response).__module__}.{name}>"


def test_the_strict_form_writes_callables_by_origin_and_partials_by_content(registered):
    """An own function by its dotted name, a user's by name, module and fingerprint, a
    partial by its function, arguments and keywords."""
    from toolbox.plants.process import quadruple_tank_rhs

    assert fingerprint_data(quadruple_tank_rhs) == {"callable": "toolbox.plants.process.quadruple_tank_rhs"}
    registered(_user_function, name="user_function_y", fingerprint="f-2")
    expected = {"callable": "user_function_y", "module": __name__, "fingerprint": "f-2"}
    assert fingerprint_data(_user_function) == expected
    assert fingerprint_data(functools.partial(_user_function, 1, b=(2, 3))) == {
        "partial": expected, "args": [1], "keywords": {"b": [2, 3]}}


def test_the_strict_form_names_an_unregistered_function_by_its_qualified_name():
    """A function declaring ``__fingerprint__`` without being registered."""

    def model(x):
        return x

    model.__fingerprint__ = "m1"
    assert fingerprint_data(model) == {"callable": model.__qualname__, "module": __name__, "fingerprint": "m1"}


def test_the_strict_form_of_a_users_class_carries_its_fingerprint():
    """The same table as the plain form, the fingerprint included."""
    assert fingerprint_data(StampedPlant(2.0)) == to_dict(StampedPlant(2.0))


# ----------------------------------------------------------------------------- from_dict

def test_from_dict_refuses_what_is_not_a_table_naming_where():
    """A list or a string where a table belongs."""
    with pytest.raises(ConfigurationError) as err:
        from_dict([1, 2], where="scenario.plant")
    assert str(err.value) == "scenario.plant: expected a table with a 'kind' key, got [1, 2]"
    with pytest.raises(ConfigurationError) as err:
        from_dict("PaperPlant")
    assert str(err.value) == "config: expected a table with a 'kind' key, got 'PaperPlant'"


def test_an_unknown_key_lists_the_fields_sorted_or_none(registered):
    """The allowed keys are the class's init fields, sorted; a class without any says
    ``(none)``."""
    with pytest.raises(ConfigurationError) as err:
        from_dict({"kind": "Receiver", "coding": "plain", "scale": 1.0}, where="c.receiver")
    assert str(err.value) == "c.receiver: unknown key 'scale' for Receiver; allowed: coding, compensation, scaling"
    registered(EmptyPlant)
    assert from_dict({"kind": "EmptyPlant"}) == EmptyPlant()
    with pytest.raises(ConfigurationError) as err:
        from_dict({"kind": "EmptyPlant", "k": 1.0})
    assert str(err.value) == "config: unknown key 'k' for EmptyPlant; allowed: (none)"
    registered(GainPlant)
    with pytest.raises(ConfigurationError) as err:
        from_dict({"kind": "GainPlant", "hidden": 1})
    assert str(err.value) == "config: unknown key 'hidden' for GainPlant; allowed: k"


def test_nested_tables_are_built_in_their_slot_and_errors_name_their_place():
    """A field's table is looked up in the field's slot (an attack model for
    ``Network.attack``) and its errors carry the dotted place."""
    net = from_dict({"kind": "Network", "attack": {"kind": "BernoulliDoS", "arrival_prob": 0.75},
                     "quantizer": {"kind": "UniformQuantizer", "step": 0.5, "levels": "inf"}})
    assert net == Network(attack=BernoulliDoS(0.75), quantizer=UniformQuantizer(0.5, math.inf))
    with pytest.raises(ConfigurationError) as err:
        from_dict({"kind": "Network", "attack": {"kind": "PaperPlant"}}, where="sc.network")
    assert str(err.value).startswith("sc.network.attack.kind: unknown attack model 'PaperPlant'; allowed attack "
                                     "models: ")
    with pytest.raises(ConfigurationError) as err:
        from_dict({"kind": "PaperPlant"}, slot="attack")
    assert str(err.value).startswith("config.kind: unknown attack model 'PaperPlant'")
    assert from_dict({"kind": "PaperPlant"}) == PaperPlant()


def test_from_dict_checks_the_module_and_the_fingerprint_with_the_whole_message(registered):
    """A table names the part it was written from; a different module or fingerprint than
    the registered part's is refused, and a matching one is taken."""
    registered(StampedPlant)
    data = to_dict(StampedPlant(2.0))
    assert from_dict(data) == StampedPlant(2.0)
    with pytest.raises(ConfigurationError) as err:
        from_dict(data | {"module": "elsewhere"}, where="s.plant")
    assert str(err.value) == (f"s.plant.module: the data names 'StampedPlant' with module 'elsewhere', but the "
                              f"registered 'StampedPlant' has module {__name__!r}")
    with pytest.raises(ConfigurationError) as err:
        from_dict(data | {"fingerprint": "stamped-v2"})
    assert str(err.value) == ("config.fingerprint: the data names 'StampedPlant' with fingerprint 'stamped-v2', but "
                              "the registered 'StampedPlant' has fingerprint 'stamped-v3'")
    with pytest.raises(ConfigurationError) as err:
        from_dict({"kind": "BernoulliDoS", "fingerprint": "v1"})
    assert str(err.value).endswith("but the registered 'BernoulliDoS' has fingerprint None")
    assert from_dict({"kind": "BernoulliDoS", "module": "toolbox.network.attacks"}) == BernoulliDoS()


def test_an_old_parameter_name_in_a_table_is_taken_with_a_warning():
    """``success_prob`` is BernoulliDoS's old name of ``arrival_prob``: the table still
    builds, with the deprecation warning."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        attack = from_dict({"kind": "BernoulliDoS", "success_prob": 0.125})
    assert attack == BernoulliDoS(0.125)
    assert [w.category for w in caught] == [DeprecatedNameWarning]


@dataclasses.dataclass(frozen=True, init=False)
class Relay(HistoryPlant):
    """A user's plant with an attack model field that it also takes by an old name."""

    attack: AttackModel | None = None
    k: float = 1.0
    renamed: typing.ClassVar[dict[str, str]] = {"old_attack": "attack"}

    def __init__(self, attack=None, k=1.0, *, old_attack=None):
        object.__setattr__(self, "attack", attack if old_attack is None else old_attack)
        object.__setattr__(self, "k", k)

    def step(self, t, y, u):
        return self.k * u[t]


def test_an_old_name_of_a_field_is_read_in_the_fields_slot_and_the_next_keys_too(registered):
    """A table under the old name is built in the slot of the field it stands for, its
    errors name the old key's place, and the keys after it are read as well."""
    registered(Relay)
    relay = from_dict({"kind": "Relay", "old_attack": {"kind": "BernoulliDoS", "arrival_prob": 0.5}, "k": 2.0})
    assert (relay.attack, relay.k) == (BernoulliDoS(0.5), 2.0)
    with pytest.raises(ConfigurationError) as err:
        from_dict({"kind": "Relay", "old_attack": {"kind": "PaperPlant"}}, where="sc.plant")
    assert str(err.value).startswith("sc.plant.old_attack.kind: unknown attack model 'PaperPlant'; allowed attack "
                                     "models: ")


class Counter(HistoryPlant):
    """A user's plant that is no dataclass: it takes no keys."""

    def step(self, t, y, u):
        return u[t]


def test_a_class_that_is_no_dataclass_is_built_without_keys(registered):
    """Registered with its slot, it is named by kind alone; any key is unknown."""
    registered(Counter)
    assert type(from_dict({"kind": "Counter"})) is Counter
    with pytest.raises(ConfigurationError) as err:
        from_dict({"kind": "Counter", "n": 1})
    assert str(err.value) == "config: unknown key 'n' for Counter; allowed: (none)"


def test_a_preset_table_is_built_by_the_preset_and_its_errors_name_the_place():
    """A controller preset's kind: the preset reads the rest of the table."""
    from toolbox.controllers import IMFAPC

    assert from_dict({"kind": "IMFAPC", "preset": "paper", "lam": 3.0}) == IMFAPC.paper(lam=3.0)
    with pytest.raises(ConfigurationError) as err:
        from_dict({"kind": "MFAC", "lamda": 1.0}, where="controllers[1]")
    assert str(err.value).startswith("controllers[1]: unknown key 'lamda' for MFAC; allowed: ")


# ---------------------------------------------------------------------- value_from_data

def test_value_from_data_converts_lists_infinities_and_tables():
    """Lists (nested too) become tuples, ``"inf"``/``"-inf"`` floats; other strings, numbers
    and tables without ``kind`` stay as they are."""
    assert value_from_data([1, [2, "inf"]]) == (1, (2, math.inf))
    assert value_from_data("-inf") == -math.inf and value_from_data("inf") == math.inf
    for same in ("Inf", "nan", "x", 3, None, {"a": 1}):
        assert value_from_data(same) == same
    assert value_from_data({"kind": "BernoulliDoS", "arrival_prob": 1.0}) == BernoulliDoS(1.0)


def test_value_from_data_names_its_place_and_keeps_its_slot_in_lists():
    """An error inside a list names the entry; the slot applies to every entry."""
    with pytest.raises(ConfigurationError) as err:
        value_from_data([{"kind": "BernoulliDoS"}, {"kind": "BernoulliDoS", "p": 1}], "x.attacks")
    assert str(err.value) == "x.attacks[1]: unknown key 'p' for BernoulliDoS; allowed: arrival_prob"
    with pytest.raises(ConfigurationError) as err:
        value_from_data([{"kind": "PaperPlant"}], "x", slot="attack")
    assert str(err.value).startswith("x[0].kind: unknown attack model 'PaperPlant'")
    with pytest.raises(ConfigurationError) as err:
        value_from_data({"kind": "Nope"})
    assert str(err.value).startswith("value.kind: unknown kind 'Nope'; allowed: ")


# ------------------------------------------------------------------------- field_slot

@dataclasses.dataclass(frozen=True)
class Slotted:
    """Fields whose slots come from annotations: a union, a later union member, none."""

    first: AttackModel | None = None
    second: typing.Union[int, Receiver, None] = None  # noqa: UP007 - the typing.Union spelling on purpose
    count: int = 0
    anything: typing.Any = None


@dataclasses.dataclass(frozen=True)
class Declared:
    """A slot declared in ``config_slots`` wins over the annotation."""

    first: AttackModel | None = None
    config_slots: typing.ClassVar[dict[str, str]] = {"first": "system"}


def test_field_slot_reads_declared_slots_and_annotations():
    """Each field's slot: from ``config_slots``, else from the first annotated member (of a
    union too) that declares ``registry_slot``; ``None`` where nothing says one."""
    assert [field_slot(Slotted, n) for n in ("first", "second", "count", "anything", "missing")] == [
        "attack", "receiver", None, None, None]
    assert field_slot(Declared, "first") == "system"


def test_field_slot_of_a_class_with_an_unresolvable_annotation_is_none():
    """An annotation naming something undefined: no slot, no error."""

    @dataclasses.dataclass(frozen=True)
    class Broken:
        plant: Undefined = None  # noqa: F821 - unresolvable on purpose

    assert field_slot(Broken, "plant") is None
