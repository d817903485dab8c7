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

__all__ = ["Scenario", "paper", "quadruple_tank", "cstr", "ideal", "from_mapping", "load"]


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


def _attacked_network(attacked: bool, steps: tuple[float, ...], packets: str) -> Network:
    """The process presets' network: ideal, or DoS at 0.8 arrival with a quantizer step per output."""
    if not isinstance(attacked, bool):
        raise ParameterError("attacked", attacked, "True or False")
    if not attacked:
        return Network.ideal()
    return Network(attack=BernoulliDoS(0.8), quantizer=UniformQuantizer(step=steps), packets=packets)


@register(slot="scenario_preset", name="quadruple_tank")
def quadruple_tank(operating_point: str = "minimum_phase", attacked: bool = False,
                   packets: str = "independent") -> Scenario:
    """Johansson's quadruple tank (:class:`~toolbox.plants.QuadrupleTank`) at one of its
    operating points, sampled every second for 10 minutes: the level set points step
    away from the operating point and back (``y1*`` +1 V at 60 s and back at 360 s,
    ``y2*`` −0.5 V at 180 s and back at 480 s; 1 V is 2 cm of level), so both the
    direct and the cross-coupled responses show.

    ``attacked=True`` sends the two levels through DoS (each packet arrives with
    probability 0.8) and a quantizer of 0.02 V (0.04 cm) per level, each level its own
    packet unless ``packets="joint"``.
    """
    from .plants import ChannelReference, QuadrupleTank, Steps

    plant = QuadrupleTank(operating_point=operating_point)
    y1, y2 = plant.operating_output
    reference = ChannelReference((Steps(y1, (60, 360), (y1 + 1.0, y1)), Steps(y2, (180, 480), (y2 - 0.5, y2))))
    return Scenario(plant=plant, reference=reference, network=_attacked_network(attacked, (0.02, 0.02), packets),
                    steps=600, first_step=5, divergence_bound=1e3)


@register(slot="scenario_preset", name="cstr")
def cstr(attacked: bool = False, packets: str = "independent") -> Scenario:
    """do-mpc's CSTR (:class:`~toolbox.plants.CSTR`) from its example's initial state,
    sampled every 0.005 h for 0.5 h: the set points ``C_b* = 0.6`` mol/l (the example's
    objective) and ``T_R* = 130`` °C, a steady state inside do-mpc's bounds (there
    ``F = 6.97`` 1/h and ``Q_dot = -2574`` kW). The inputs before the first step are
    do-mpc's lower flow bound and no cooling, ``(5, 0)``.

    ``attacked=True``: DoS at 0.8 arrival and quantizer steps of 0.005 mol/l and 0.1 °C.
    """
    from .plants import CSTR, ChannelReference, Constant

    return Scenario(plant=CSTR(inputs0=(5.0, 0.0)), reference=ChannelReference((Constant(0.6), Constant(130.0))),
                    network=_attacked_network(attacked, (0.005, 0.1), packets), steps=100, first_step=2,
                    divergence_bound=1e4)


def ideal(scenario: Scenario) -> Scenario:
    """The same scenario on an ideal network (no attack, no quantizer)."""
    return dataclasses.replace(scenario, network=Network.ideal())


def from_mapping(data: Mapping[str, Any], where: str = "scenario") -> Scenario:
    """Build a scenario from a TOML-style table.

    Either a full description (``kind = "Scenario"`` is implied; ``plant``,
    ``reference`` ... as tables with a ``kind``) or ``preset = "paper"`` with the
    preset's own keywords (``disturbance = true|false`` for the paper's;
    ``operating_point = "non_minimum_phase"``, ``attacked = true`` for
    ``"quadruple_tank"``) and optional overrides of any other field, e.g. a
    ``[scenario.network.attack]`` table or ``steps = 500``. ``ideal_network = true``
    removes attack and quantizer.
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
        # The preset's own keywords (the paper's bool ``disturbance``, the quadruple tank's
        # ``operating_point``) go to it; a Scenario field, or a table in place of one
        # (``disturbance = { kind = ... }``), overrides what the preset made.
        own = {k: data.pop(k) for k in _preset_keywords(presets[preset], data)}
        base = presets[preset](**own)
        merged = _merge(to_dict(base), data, where)
        scenario = from_dict(merged, where=where, slot="scenario")
    if not isinstance(scenario, Scenario):
        raise ConfigurationError(f"{where}: expected a Scenario, got {type(scenario).__name__}")
    if not isinstance(ideal_network, bool):
        raise ConfigurationError(f"{where}.ideal_network: expected true or false, got {ideal_network!r}")
    return ideal(scenario) if ideal_network else scenario


def _preset_keywords(preset, data: Mapping[str, Any]) -> list[str]:
    """The keys of ``data`` that are the preset function's keywords rather than overrides of a field."""
    import inspect

    fields = {f.name for f in dataclasses.fields(Scenario)}
    names = set(inspect.signature(preset).parameters)
    return [k for k in data if k in names and not (k in fields and isinstance(data[k], Mapping))]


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
