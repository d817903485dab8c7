"""Every registered preset's ``paper`` variant works on both paper scenarios.

A user who calls ``X.paper()`` on ``toolbox.scenarios.paper()`` (with or without the
disturbance) gets a controller that does not diverge. The variants checked are every
preset's ``paper`` and, for a preset without one (NMPC), all its variants (``nominal``,
``oracle``); every preset in the registry is picked up, so a new one is checked too.

Seeds and horizon, chosen for the suite's time (the whole file: about a minute on the
shared 2-core machine):

* the batched data-driven presets and PID / LQI: seeds 0-99, the full T = 1000 steps,
  both scenarios (about 1 s a preset);
* the optimizer-based ones, whose cost is per step: the full T = 1000 steps (the plant
  switches at t = 500, so a shorter run would miss the second regime), fewer seeds
  (:data:`SEEDS`): ConstrainedIMFAPC 10, NMPC 5 a variant, DeePC 2 (its stacked solve
  costs about 10-20 s per 1000 steps whatever the batch).

Their 100-seed check (seeds 0-99, both scenarios: 0 diverged) is stage 4 of
``comparisons/tuning/paper_presets.py``; its README has the table.
"""

from __future__ import annotations

import pytest

import toolbox
from toolbox.controllers import FFDLMFAC, PFDLMFAC, ControllerPreset
from toolbox.registry import kinds

#: Seeds per slow preset (every other preset: 100).
SEEDS = {"ConstrainedIMFAPC": 10, "NMPC": 5, "DeePC": 2}


def _variants():
    for name, preset in sorted(kinds("controller").items()):
        if not isinstance(preset, ControllerPreset):
            continue
        for variant in ("paper",) if "paper" in preset.variants else tuple(preset.variants):
            yield name, variant


@pytest.mark.parametrize("disturbance", [False, True], ids=["paper", "disturbed"])
@pytest.mark.parametrize("name, variant", list(_variants()))
def test_every_registered_presets_paper_variant_does_not_diverge(name, variant, disturbance):
    preset = kinds("controller")[name]
    seeds = range(SEEDS.get(name, 100))
    res = toolbox.simulate(toolbox.scenarios.paper(disturbance=disturbance), preset.variant(variant), seeds)
    assert not res.diverged.any(), (name, variant, res.seeds[res.diverged].tolist())


def test_the_variants_cover_every_preset():
    covered = {name for name, _ in _variants()}
    assert covered == {n for n, p in kinds("controller").items() if isinstance(p, ControllerPreset)}
    assert {"PFDLMFAC", "FFDLMFAC", "DeePC", "NMPC"} <= covered


@pytest.mark.parametrize("preset", [PFDLMFAC, FFDLMFAC], ids=lambda p: p.name)
def test_paper_literal_diverges_as_its_docstring_says(preset):
    # 99-100 of 100 seeds (PFDL) and 97 (FFDL) diverge; 20 seeds and "most" leave room for small changes.
    res = toolbox.simulate(toolbox.scenarios.paper(), preset.paper_literal(), range(20))
    assert res.diverged.sum() >= 15
    assert preset.paper_literal().law.mu == 1e-4 and preset.paper().law.mu == 10.0
