"""Scenarios: the :class:`Scenario` dataclass (everything a controller meets), ready-made
scenarios and their TOML form.

:func:`paper` is the experiment of the paper's Section 4 (see the theory page).
It is registered as the scenario preset ``"paper"``, the name a study file's
``preset = "paper"`` reads; :func:`toolbox.register` with ``slot="scenario_preset"``
adds one of your own. :func:`load` reads a scenario table from TOML (see
``comparisons/paper/``).
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

from .errors import ConfigurationError, ParameterError
from .network import BernoulliDoS, Network, UniformQuantizer
from .plants import NoDisturbance, PaperDisturbance, PaperPlant, SquareWave
from .plants.base import Plant
from .plants.disturbances import Disturbance
from .plants.references import ArrayReference, Reference
from .registry import import_hint, kinds, lookup_any, register
from .serialization import from_dict, to_dict
from .validation import check_int, check_real, set_field

__all__ = ["Scenario", "paper", "ideal", "from_mapping", "load"]


@register
@dataclasses.dataclass(frozen=True)
class Scenario:
    """Plant + reference + disturbance + network + horizon.

    Parameters
    ----------
    plant : Plant
    reference : Reference
        One per output channel of the plant (:class:`~toolbox.plants.ChannelReference`
        for several).
    disturbance : Disturbance
        On every output channel (:class:`~toolbox.plants.ChannelDisturbance` for several).
    network : Network
        Attack model and quantizer between sensor and controller (per output channel).
    steps : int
        Horizon ``T``: the run covers ``t = 1 ... T``; at least ``first_step``.
    first_step : int
        The first time at which the controller acts (the paper: ``u(5)``), >= 2; before
        it the input is 0 and the output stays at its initial value 0.
    divergence_bound : float
        A realization whose output leaves ``|y| <= divergence_bound`` (or turns
        non-finite) is flagged as diverged and stopped.
    """

    plant: Plant
    reference: Reference
    disturbance: Disturbance = dataclasses.field(default_factory=NoDisturbance)
    network: Network = dataclasses.field(default_factory=Network)
    steps: int = 1000
    first_step: int = 5
    divergence_bound: float = 1e6

    registry_slot: ClassVar[str] = "scenario"

    def __post_init__(self):
        parts = (("plant", Plant), ("reference", Reference), ("disturbance", Disturbance), ("network", Network))
        for name, kind in parts:
            if not isinstance(getattr(self, name), kind):
                raise ParameterError(name, getattr(self, name), f"a {kind.__module__}.{kind.__name__}")
        first = check_int("first_step", self.first_step, low=2)
        try:
            steps = check_int("steps", self.steps, low=first)
        except ParameterError:  # the horizon must reach the controller's first step: say so
            allowed = (f"an integer >= first_step = {first} (the step at which the controller starts; lower "
                       "first_step for a shorter run)")
            raise ParameterError("steps", self.steps, allowed) from None
        set_field(self, "steps", steps)
        set_field(self, "first_step", first)
        if isinstance(self.reference, ArrayReference) and self.reference.data.size < self.steps + 1:
            raise ParameterError(
                "reference.data", f"{self.reference.data.size} values", f"at least steps + 1 = {self.steps + 1} values"
            )
        set_field(
            self, "divergence_bound", check_real("divergence_bound", self.divergence_bound, low=0.0, low_open=True)
        )
        self._check_channels()

    def _check_channels(self) -> None:
        """The reference, the disturbance and the quantizer steps have one entry per output channel."""
        ny, nu = self.plant.ny, self.plant.nu
        for name, value in (("plant.ny", ny), ("plant.nu", nu)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ParameterError(name, value, "an integer >= 1 (the plant's number of outputs / inputs)")
        if self.reference.channels != ny:
            raise ParameterError("reference", f"{self.reference.channels} channel(s)",
                                 f"one reference per output channel: {ny} (toolbox.plants.ChannelReference)")
        if self.disturbance.channels not in (None, ny):
            raise ParameterError("disturbance", f"{self.disturbance.channels} channel(s)",
                                 f"one disturbance per output channel: {ny} (toolbox.plants.ChannelDisturbance), "
                                 "or NoDisturbance()")
        quantizer = self.network.quantizer
        if quantizer is not None and quantizer.channels not in (None, ny):
            raise ParameterError("network.quantizer.step", quantizer.step,
                                 f"one step, or one per output channel: {ny} values")


@register(slot="scenario_preset", name="paper")
def paper(disturbance: bool = False) -> Scenario:
    """The paper's Section 4: switching plant, square reference, T = 1000, DoS with
    ``h_bar = 0.5`` and the unit-step uniform quantizer (unbounded: the paper gives no
    ``L_q``); ``disturbance=True`` adds Section 4.2's ``d(t)``."""
    if not isinstance(disturbance, bool):
        raise ParameterError("disturbance", disturbance, "True or False")
    return Scenario(
        plant=PaperPlant(),
        reference=SquareWave(5.0, 200.0),
        disturbance=PaperDisturbance() if disturbance else NoDisturbance(),
        network=Network(attack=BernoulliDoS(0.5), quantizer=UniformQuantizer(step=1.0)),
        steps=1000,
        first_step=5,
    )


def ideal(scenario: Scenario) -> Scenario:
    """The same scenario on an ideal network (no attack, no quantizer)."""
    return dataclasses.replace(scenario, network=Network.ideal())


def from_mapping(data: Mapping[str, Any], where: str = "scenario") -> Scenario:
    """Build a scenario from a TOML-style table.

    Either a full description (``kind = "Scenario"`` is implied; ``plant``,
    ``reference`` ... as tables with a ``kind``) or ``preset = "paper"`` with
    ``disturbance = true|false`` (a bool selects the paper's disturbance) and
    optional overrides of any other field, e.g. a ``[scenario.network.attack]``
    table or ``steps = 500``. ``ideal_network = true`` removes attack and quantizer.
    """
    data = dict(data)
    preset = data.pop("preset", None)
    ideal_network = data.pop("ideal_network", False)
    if preset is None:
        data.setdefault("kind", "Scenario")
        scenario = from_dict(data, where=where, slot="scenario")
    else:
        presets = kinds("scenario_preset")
        if not isinstance(preset, str) or preset not in presets:
            raise ConfigurationError(
                f"{where}.preset: unknown scenario preset {preset!r}; allowed: {', '.join(presets)}"
                f"{import_hint(preset)}")
        # A bool ``disturbance`` is the preset's own switch (the paper's d(t) on or off);
        # a table replaces the disturbance like any other field.
        if isinstance(data.get("disturbance"), bool):
            base = presets[preset](disturbance=data.pop("disturbance"))
        else:
            base = presets[preset]()
        merged = _merge(to_dict(base), data, where)
        scenario = from_dict(merged, where=where, slot="scenario")
    if not isinstance(scenario, Scenario):
        raise ConfigurationError(f"{where}: expected a Scenario, got {type(scenario).__name__}")
    if not isinstance(ideal_network, bool):
        raise ConfigurationError(f"{where}.ideal_network: expected true or false, got {ideal_network!r}")
    return ideal(scenario) if ideal_network else scenario


def load(path) -> Scenario:
    """Read the ``[scenario]`` table of a TOML file."""
    with open(Path(path), "rb") as f:
        doc = tomllib.load(f)
    if "scenario" not in doc:
        raise ConfigurationError(f"{path}: no [scenario] table")
    return from_mapping(doc["scenario"])


def _merge(base: dict, override: Mapping, where: str) -> dict:
    """Overlay ``override`` on ``base``; a sub-table with a new ``kind`` replaces the old one."""
    out = dict(base)
    renamed = getattr(lookup_any(base["kind"], where), "renamed", {}) if "kind" in base else {}
    for key, value in override.items():
        if key not in out and key in renamed:  # an old name: the class takes (and warns about) it
            if renamed[key] in override:
                raise ConfigurationError(f"{where}: {key!r} is the old name of {renamed[key]!r}; give one of them")
            out.pop(renamed[key], None)
            out[key] = value
            continue
        if key not in out and key != "kind":
            allowed = ", ".join(sorted(k for k in base if k != "kind"))
            raise ConfigurationError(f"{where}: unknown key {key!r}; allowed: {allowed}")
        old = out.get(key)
        # A sub-table of the same kind is merged into the preset's; another kind replaces it.
        nested = isinstance(value, Mapping) and isinstance(old, dict)
        if nested and value.get("kind", old.get("kind")) == old.get("kind"):
            out[key] = _merge(old, value, f"{where}.{key}")
        else:
            out[key] = value
    return out
