"""The forms' run with several channels (toolbox/controllers/mfac/form_run.py): what a run records.

With ``m`` channels each record is an ``m × m`` block per step, ``(steps + 1, B, m, m)``; the
components ``phi_1 ... phi_n`` are recorded only when there are several (n > 1), as with one
channel (tests/controllers/mfac/test_forms.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from toolbox.controllers import FullFormLaw, PartialFormLaw
from toolbox.controllers.mfac.form_run import FormRun


@pytest.mark.parametrize("law, names", [
    (PartialFormLaw(L=1, phi0=1.0), {"phi"}),  # n = 1: the compact form's one record
    (PartialFormLaw(L=2, phi0=1.0), {"phi", "phi_1", "phi_2"}),
    (FullFormLaw(Ly=1, Lu=1, phi0=(0.5, 1.0)), {"phi", "phi_1", "phi_2"}),
])
def test_a_run_with_two_channels_records_the_components_only_when_there_are_several(law, names):
    signals = law.start(3, 4, ny=2, nu=2).signals()
    assert set(signals) == names
    for value in signals.values():
        assert value.shape == (5, 3, 2, 2)
        assert np.isnan(value).all()  # nothing recorded before the first step


def test_a_run_built_without_a_channel_count_is_the_single_channel_run():
    law = PartialFormLaw(L=2)
    run = FormRun(law, 3, 4)
    assert run.m == 1 and run.phi_log.shape == (5, 2, 3)
    assert {name: value.shape for name, value in run.signals().items()} == {
        "phi": (5, 3), "phi_1": (5, 3), "phi_2": (5, 3)}
    # Its step takes the loop's single-channel histories (time, B) and returns (B,).
    zeros = np.zeros((6, 3))
    assert run.step(1, zeros, zeros, zeros, np.ones((6, 3))).shape == (3,)


def test_the_estimates_log_of_a_run_with_channels_keeps_every_row_of_the_stack():
    run = FullFormLaw(Ly=1, Lu=1, phi0=(0.5, 1.0)).start(3, 4, ny=2, nu=2)
    assert run.phi_log.shape == (5, 2, 4, 3)  # (steps + 1, m, n m, B)
