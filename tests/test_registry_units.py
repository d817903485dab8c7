"""The registry of named parts (toolbox/registry.py) function by function: register's slot,
name and fingerprint rules with their whole messages, the decorator form, kinds, lookup
and lookup_any with the kinds they list, the import hint, resolve_function, name_of and
declared_fingerprint. Each test removes what it registers.
"""

from __future__ import annotations

import dataclasses
import types

import pytest

import toolbox.registry as registry
from toolbox.controllers import ControllerPreset
from toolbox.controllers.mfac.compact import MFACLaw
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.network import Receiver
from toolbox.plants import HistoryPlant, PaperPlant
from toolbox.registry import (
    SLOTS,
    declared_fingerprint,
    import_hint,
    kinds,
    lookup,
    lookup_any,
    name_of,
    register,
    resolve_function,
    unregister,
)

HINT = ("is no toolbox name: if a module of yours registers it, import that module first, with --import MODULE "
        "on the command line)")


@dataclasses.dataclass(frozen=True)
class RegistryUnitsPlant(HistoryPlant):
    """A user's plant."""

    k: float = 1.0

    def step(self, t, y, u):
        return self.k * u[t]


@dataclasses.dataclass(frozen=True)
class ModulePlant(HistoryPlant):
    """A user's plant with a field named like a key of the plain-data form."""

    module: str = "m"

    def step(self, t, y, u):
        return u[t]


class Untyped:
    """A class that derives from no toolbox base."""


class Gain:
    """A callable object (no ``__qualname__`` or ``name`` of its own)."""

    def __call__(self, x):
        return 2 * x


def tank_rhs(x):
    return -x


@pytest.fixture
def cleanup():
    """(slot, name) pairs to unregister after the test."""
    names: list[tuple[str, str]] = []
    yield names
    for slot, name in names:
        unregister(slot, name)


def _config_error(call, *args, **kw) -> str:
    with pytest.raises(ConfigurationError) as err:
        call(*args, **kw)
    return str(err.value)


def test_register_puts_a_class_in_its_base_classs_slot_under_its_name(cleanup):
    """The slot from ``registry_slot``, the name from ``__name__``; the object itself is
    returned; registering it again under that name changes nothing."""
    cleanup.append(("plant", "RegistryUnitsPlant"))
    assert register(RegistryUnitsPlant) is RegistryUnitsPlant
    assert kinds("plant")["RegistryUnitsPlant"] is RegistryUnitsPlant and "RegistryUnitsPlant" not in kinds("function")
    assert register(RegistryUnitsPlant) is RegistryUnitsPlant
    assert name_of(RegistryUnitsPlant) == "RegistryUnitsPlant"


def test_register_as_a_decorator_with_a_slot_and_a_name(cleanup):
    """``register(slot=..., name=...)`` returns a decorator that registers and returns the
    object; a plain function goes to the ``"function"`` slot by default."""
    cleanup.extend([("model", "tank_model"), ("function", "tank_rhs")])
    decorate = register(slot="model", name="tank_model")
    assert decorate(tank_rhs) is tank_rhs
    assert kinds("model")["tank_model"] is tank_rhs
    assert register(tank_rhs) is tank_rhs and kinds("function")["tank_rhs"] is tank_rhs


def test_a_class_that_is_no_dataclass_is_registered_in_the_slot_given(cleanup):
    """Only a dataclass's fields are checked against the plain data's keys."""
    cleanup.append(("data", "Untyped"))
    assert register(Untyped, slot="data") is Untyped and kinds("data")["Untyped"] is Untyped


def test_a_preset_is_registered_under_its_name(cleanup):
    """A controller preset has no ``__name__``: its ``name`` is its kind, and messages
    describe it by that name."""
    preset = ControllerPreset("TankMFAC", MFACLaw, Receiver())
    cleanup.append(("controller", "TankMFAC"))
    register(preset)
    assert kinds("controller")["TankMFAC"] is preset
    other = ControllerPreset("TankMFAC", MFACLaw, Receiver("zero", "plain"))
    assert _config_error(register, other) == (
        "register: the controller kind 'TankMFAC' is taken by toolbox.controllers.presets.TankMFAC; register "
        "toolbox.controllers.presets.TankMFAC under another name (name=...)")


def test_a_taken_name_is_refused_naming_both_objects():
    """Another object under a taken name: the message names the slot's noun, the kind, the
    object that has it and the one refused."""
    assert _config_error(register, RegistryUnitsPlant, name="PaperPlant") == (
        "register: the plant kind 'PaperPlant' is taken by toolbox.plants.benchmark.PaperPlant; register "
        f"{__name__}.RegistryUnitsPlant under another name (name=...)")
    assert _config_error(register, Gain(), name="cstr_rhs") == (
        "register: the function kind 'cstr_rhs' is taken by toolbox.plants.process.cstr_rhs; register "
        f"{__name__}.Gain under another name (name=...)")
    assert "RegistryUnitsPlant" not in kinds("plant")


@pytest.mark.parametrize("kw, message", [
    (dict(slot="plants"), "register: unknown slot 'plants'; allowed: " + ", ".join(SLOTS)),
    (dict(name=""), "register: a name must be a non-empty string, got ''"),
    (dict(name=3), "register: a name must be a non-empty string, got 3"),
    (dict(fingerprint=""), "register: fingerprint: a fingerprint must be a non-empty string, got ''"),
    (dict(fingerprint="  "), "register: fingerprint: a fingerprint must be a non-empty string, got '  '"),
    (dict(fingerprint=2), "register: fingerprint: a fingerprint must be a non-empty string, got 2"),
])
def test_bad_slots_names_and_fingerprints_get_their_whole_message(kw, message):
    """Nothing is registered when one of them is refused."""
    assert _config_error(register, RegistryUnitsPlant, **kw) == message
    assert "RegistryUnitsPlant" not in kinds("plant")


def test_objects_without_names_of_their_own_are_described_by_their_types():
    """A callable object has no ``__name__`` to register it under, nor a ``__qualname__``
    to describe it by; a method descriptor has no ``__module__``; an object may set its
    ``__module__`` to None. Messages then use the type's names."""
    assert _config_error(register, Gain()) == "register: a name must be a non-empty string, got None"
    taken = ("register: the function kind 'cstr_rhs' is taken by toolbox.plants.process.cstr_rhs; register {} "
             "under another name (name=...)")
    assert _config_error(register, str.upper, name="cstr_rhs") == taken.format("builtins.str.upper")
    gain = Gain()
    gain.__module__ = None
    assert _config_error(register, gain, name="cstr_rhs") == taken.format(f"{__name__}.Gain")


def test_the_toolboxs_own_parts_are_imported_once_on_first_use(monkeypatch):
    """The first question to the registry imports the packages that register the toolbox's
    parts, once; later ones import nothing."""
    imported = []
    monkeypatch.setattr(registry, "_builtins_loaded", False)
    monkeypatch.setattr(registry, "importlib", types.SimpleNamespace(import_module=imported.append))
    kinds("plant")
    assert imported == ["toolbox.network", "toolbox.plants", "toolbox.scenarios", "toolbox.controllers"]
    name_of(PaperPlant)
    lookup("plant", "PaperPlant", "x")
    assert len(imported) == 4


def test_a_class_without_a_slot_and_a_class_with_a_reserved_field_are_refused():
    """A class is callable but not a function: without a toolbox base it has no slot; a
    field named ``module`` would be read as the plain data's key."""
    assert _config_error(register, Untyped) == (
        f"register: cannot tell the slot of {__name__}.Untyped; derive it from a toolbox base class (Plant, "
        "AttackModel, Law, ...) or pass slot= one of " + ", ".join(SLOTS))
    assert _config_error(register, ModulePlant) == (
        f"register: {__name__}.ModulePlant has a field named 'module', a key of the plain-data form (kind, module, "
        "fingerprint); rename the field")
    assert "ModulePlant" not in kinds("plant")


def test_a_fingerprint_is_kept_and_cannot_be_changed_by_registering_again(cleanup):
    """The first fingerprint stays (again with none or the same one is fine); another one
    for the same object is refused; another object registered elsewhere has its own."""
    cleanup.extend([("plant", "RegistryUnitsPlant"), ("function", "tank_rhs")])
    register(RegistryUnitsPlant, fingerprint="tank-v1")
    register(RegistryUnitsPlant)
    register(RegistryUnitsPlant, fingerprint="tank-v1")
    assert declared_fingerprint(RegistryUnitsPlant) == "tank-v1"
    assert _config_error(register, RegistryUnitsPlant, fingerprint="tank-v2") == (
        f"register: {__name__}.RegistryUnitsPlant is registered with fingerprint 'tank-v1' already; got 'tank-v2'")
    assert declared_fingerprint(RegistryUnitsPlant) == "tank-v1"
    register(tank_rhs, fingerprint="rhs-1")
    assert declared_fingerprint(tank_rhs) == "rhs-1"
    unregister("plant", "RegistryUnitsPlant")
    assert "RegistryUnitsPlant" not in kinds("plant") and declared_fingerprint(RegistryUnitsPlant) is None
    register(RegistryUnitsPlant)  # unregistering forgot the fingerprint too
    assert declared_fingerprint(RegistryUnitsPlant) is None
    register(RegistryUnitsPlant, fingerprint="tank-v2")  # a first fingerprint for an entry registered without one
    assert declared_fingerprint(RegistryUnitsPlant) == "tank-v2"


def test_declared_fingerprint_reads_an_attribute_and_checks_it():
    """Unregistered: a class's own ``__fingerprint__`` (not a base class's) or a function's;
    a value that is not a non-empty string is refused naming the part."""

    class Stamped(Untyped):
        __fingerprint__ = "s-1"

    class Child(Stamped):
        pass

    class Bad:
        __fingerprint__ = 7

    def model(x):
        return x

    assert declared_fingerprint(Stamped) == "s-1" and declared_fingerprint(Child) is None
    assert declared_fingerprint(model) is None and declared_fingerprint(PaperPlant) is None
    model.__fingerprint__ = "m-1"
    assert declared_fingerprint(model) == "m-1"
    assert _config_error(declared_fingerprint, Bad) == (
        f"{__name__}.{Bad.__qualname__}.__fingerprint__: a fingerprint must be a non-empty string, got 7")


def test_kinds_is_a_copy_and_refuses_an_unknown_slot():
    """Changing the returned mapping leaves the registry as it was."""
    plants = kinds("plant")
    plants.pop("PaperPlant")
    assert kinds("plant")["PaperPlant"] is PaperPlant
    assert _config_error(kinds, "plants") == "unknown slot 'plants'; allowed: " + ", ".join(SLOTS)


def test_unregister_of_what_is_not_there_does_nothing():
    """An unknown slot or name is no error."""
    unregister("plants", "x")
    unregister("plant", "NoSuchPlant")
    assert kinds("plant")["PaperPlant"] is PaperPlant


def test_lookup_lists_the_sorted_kinds_of_its_slot_and_says_when_there_are_none(monkeypatch):
    """The message: the place, the slot's noun, the kind as Python writes it, the slot's
    kinds sorted, and the import hint for a name registered nowhere."""
    assert lookup("attack", "BernoulliDoS", "x") is kinds("attack")["BernoulliDoS"]
    attacks = ", ".join(sorted(kinds("attack")))
    assert _config_error(lookup, "attack", "Burst", "net.attack") == (
        f"net.attack.kind: unknown attack model 'Burst'; allowed attack models: {attacks} ('Burst' {HINT}")
    assert _config_error(lookup, "attack", 3, "a") == (
        f"a.kind: unknown attack model 3; allowed attack models: {attacks}")
    monkeypatch.setitem(registry._ENTRIES, "data", {})
    assert _config_error(lookup, "data", "PaperPlant", "d") == (
        "d.kind: unknown offline data set 'PaperPlant'; allowed offline data sets: (none registered)")


def test_lookup_any_takes_the_first_slot_holding_the_name_and_lists_every_name_once(cleanup):
    """A name in two slots is found in the first of :data:`SLOTS`; the unknown-kind message
    lists the names of every slot, sorted, each once."""
    cleanup.append(("function", "PaperPlant"))
    register(tank_rhs, name="PaperPlant")
    assert lookup_any("PaperPlant", "x") is PaperPlant
    names = sorted({k for slot in SLOTS for k in kinds(slot)})
    assert names.count("PaperPlant") == 1
    assert _config_error(lookup_any, "Nope", "x") == f"x.kind: unknown kind 'Nope'; allowed: {', '.join(names)} " \
                                                     f"('Nope' {HINT}"
    assert _config_error(lookup_any, None, "x") == f"x.kind: unknown kind None; allowed: {', '.join(names)}"


def test_the_import_hint_is_only_for_a_name_registered_nowhere():
    """A name of another slot gets no hint (the list of kinds is the answer), nor a value
    that is not a name."""
    assert import_hint("Tank") == f" ('Tank' {HINT}"
    assert import_hint("PaperPlant") == "" and import_hint("cstr_rhs") == ""
    assert import_hint(None) == "" and import_hint(["Tank"]) == ""


def test_resolve_function_takes_a_callable_or_a_registered_name():
    """A callable is returned as it is, a name as the function registered under it; a name
    registered nowhere and a value that is neither are refused naming the place."""
    from toolbox.plants.process import cstr_rhs

    assert resolve_function("model.f", tank_rhs) is tank_rhs
    assert resolve_function("model.f", "cstr_rhs") is cstr_rhs
    message = _config_error(resolve_function, "model.f", "tank_rhs")
    functions = ", ".join(sorted(kinds("function")))
    assert message == f"model.f.kind: unknown function 'tank_rhs'; allowed functions: {functions} ('tank_rhs' {HINT}"
    with pytest.raises(ParameterError) as err:
        resolve_function("model.f", 3.0)
    assert str(err.value) == "invalid model.f=3.0: expected a callable (or the name of a registered function)"


def test_name_of_is_none_for_what_is_not_registered():
    """Registered parts by their name, anything else ``None``."""
    assert name_of(PaperPlant) == "PaperPlant" and name_of(RegistryUnitsPlant) is None and name_of(tank_rhs) is None
