"""A realization's result does not depend on what else is in its batch.

Every registered controller preset, each of its variants, runs seeds together and one
at a time on a short paper scenario: the elementwise laws give the same numbers bit for
bit (``y``, ``u`` and every float signal they record), the optimizer-based ones agree
to a tolerance derived from their solvers' settings (:func:`_solver_tolerance`). A
python-control LTI plant in the loop keeps the rows apart bit for bit as well.
"""

from __future__ import annotations

import dataclasses
import warnings

import control
import numpy as np
import pytest

import toolbox
from toolbox.controllers import IMFAPC, PFDLMFAC, ControllerPreset, DeePC, Experiment, NMPCLaw
from toolbox.controllers.deepc.qp import CLARABEL_DEFAULTS, OSQP_DEFAULTS
from toolbox.plants import ControlSystemPlant, SquareWave
from toolbox.registry import kinds

SEEDS = (0, 1, 2, 3)
#: Steps of the runs: enough for the window sums of PFDL / FFDL to part (they did from step 14 on when they
#: were batched BLAS products); fewer for the optimizer-based laws, whose steps are solves.
STEPS, OPTIMIZER_STEPS = 200, 100

#: Parameters a registered variant runs with here: PFDL / FFDL paper_literal at mu = 1 (mu = 1e-4 diverges on
#: the paper plant), the constrained step with an upper bound the loop reaches (so that the bound is active).
OVERRIDES = {("PFDLMFAC", "paper_literal"): {"mu": 1.0}, ("FFDLMFAC", "paper_literal"): {"mu": 1.0},
             ("ConstrainedIMFAPC", "paper"): {"u_max": 2.0}}
#: Cases beyond the registered variants.
EXTRA = {"IMFAPC-paper-Nu3": lambda: IMFAPC.paper(Nu=3)}
#: The optimizer-based kinds; every other registered kind must be bit for bit.
OPTIMIZER_BASED = ("NMPC", "ConstrainedIMFAPC", "DeePC")


def _registered_cases():
    cases = {}
    for kind, preset in kinds("controller").items():
        if not isinstance(preset, ControllerPreset):
            continue  # the plain Controller class: no parameters of its own
        for variant in preset.variants:
            extra = OVERRIDES.get((kind, variant), {})
            cases[f"{kind}-{variant}"] = (lambda p=preset, v=variant, e=extra: p.variant(v, **e))
    return cases | EXTRA


CASES = _registered_cases()


def _controller(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper presets' theorem-condition warnings
        return CASES[name]()


def _kind(name):
    return name.split("-")[0]


def _solver_tolerance(controller, steps):
    """How far a realization run in a batch may be from the same realization run alone.

    Each step's solve stops within the solver's own tolerance (NMPC: the law's ``tol``,
    sqpmethod's ``tol_pr`` / ``tol_du``; the cvxpy QPs: the largest of Clarabel's
    ``tol_gap_abs``, ``tol_gap_rel`` and ``tol_feas``, or OSQP's ``eps_abs`` /
    ``eps_rel``), and a stacked QP stops on one test for the whole stack, so a block's
    solution agrees with the block solved alone to about that tolerance, not bit for
    bit. Over a stable run such differences add up at most step by step: ``steps x
    tol``. The constrained IMFAPC step feeds the applied input back into the PPD
    estimator, which divides the input change by ``mu + Δu^2``: a difference can grow
    by up to ``1 / mu`` there, so its bound is ``steps x tol / mu``.
    """
    law = controller.law
    kind = type(law).__name__
    if kind == "NMPCLaw":
        return steps * law.tol
    if kind == "DeePCLaw":
        base = CLARABEL_DEFAULTS if law.solver == "CLARABEL" else OSQP_DEFAULTS
        options = dict(base) | dict(law.solver_options)
        return steps * _qp_tolerance(law.solver, options)
    if kind == "ConstrainedPredictiveLaw":  # the options of its QP, which every block of the stack takes
        return steps * _qp_tolerance(law.solver, law.qp().options) / law.mu
    raise AssertionError(f"{kind}: no tolerance derived for this optimizer-based law")


def _qp_tolerance(solver, options):
    names = ("tol_gap_abs", "tol_gap_rel", "tol_feas") if solver == "CLARABEL" else ("eps_abs", "eps_rel")
    return max(float(options[n]) for n in names)


def _numbers(res):
    """The float signals of a run, wall-clock times left out (they are measurements, not results)."""
    return {k: v for k, v in res.signals.items()
            if k != "y_star" and v.dtype.kind == "f" and not k.endswith("_time")}


def _together_and_alone(scenario, controller, seeds=SEEDS):
    together = toolbox.simulate(scenario, controller, seeds=list(seeds))
    alone = [toolbox.simulate(scenario, controller, seeds=[s]) for s in seeds]
    # A run whose every realization left the bound stops early (see the xfail test below): the cases here stay
    # bounded, so that what they compare is the law and the plant.
    assert (together.diverged_at == -1).all(), f"a seed diverged at {together.diverged_at}: pick bounded cases"
    return together, alone


def _assert_same(together, alone, check):
    numbers = _numbers(together)
    assert {"y", "u"} <= numbers.keys()
    for b, one in enumerate(alone):
        mine = _numbers(one)
        assert mine.keys() == numbers.keys()
        for key, values in numbers.items():
            check(mine[key][0], values[b], err_msg=f"seed {together.seeds[b]}: {key}")


def _paper(steps):
    return dataclasses.replace(toolbox.scenarios.paper(), steps=steps)


@pytest.mark.parametrize("name", sorted(n for n in CASES if _kind(n) not in OPTIMIZER_BASED))
def test_an_elementwise_law_gives_each_seed_the_same_numbers_in_any_batch(name):
    together, alone = _together_and_alone(_paper(STEPS), _controller(name))
    _assert_same(together, alone, np.testing.assert_array_equal)


@pytest.mark.parametrize("name", sorted(n for n in CASES if _kind(n) in OPTIMIZER_BASED))
def test_an_optimizer_based_law_gives_each_seed_its_numbers_to_the_solver_tolerance(name):
    controller = _controller(name)
    tol = _solver_tolerance(controller, OPTIMIZER_STEPS)
    assert 0 < tol <= 1e-3, tol  # a tolerance loose enough to hide a mixed-up row would test nothing
    together, alone = _together_and_alone(_paper(OPTIMIZER_STEPS), controller)
    if _kind(name) == "ConstrainedIMFAPC":
        assert np.nanmax(together.u) >= controller.law.u_max - 1e-6, "the upper bound is never reached"

    def close(actual, desired, err_msg):
        np.testing.assert_allclose(actual, desired, rtol=tol, atol=tol, equal_nan=True, err_msg=err_msg)

    _assert_same(together, alone, close)


def test_every_registered_preset_variant_is_a_case():
    for kind, preset in kinds("controller").items():
        if isinstance(preset, ControllerPreset):
            assert {f"{kind}-{v}" for v in preset.variants} <= CASES.keys()
    assert set(OPTIMIZER_BASED) <= {_kind(n) for n in CASES}


def test_deepc_records_the_data_consistency_of_each_seed_bit_for_bit():
    # On exact LTI data the reduced problem keeps consistency rows; on made-up (u, y) histories, which are no
    # trajectory of the system, the recorded consistency is nonzero and depends on the histories alone.
    plant = ControlSystemPlant(control.tf([0.2, 0.1], [1.0, -1.1, 0.3], dt=1))
    law = DeePC(T_ini=4, N=10, q=1.0, w=0.1, u_min=-5.0, u_max=5.0,
                data=Experiment(plant=plant, signal="prbs", length=300, amplitude=1.0, seed=0)).law
    assert law.reduced.consistency.shape[0] > 0
    steps, rng = 8, np.random.default_rng(3)
    y_hat, u = rng.uniform(-1, 1, (steps + 1, 4)), rng.uniform(-1, 1, (steps + 2, 4))
    y_star = np.ones(steps + law.horizon + 2)

    def consistency(rows):
        run = law.start(len(rows), steps)
        for t in range(2, steps + 1):
            run.step(t, y_hat[:, rows], np.diff(y_hat[:, rows], axis=0, prepend=0.0), u[:, rows], y_star,
                     np.ones((steps + 1, len(rows)), dtype=bool))
        return run.signals()["deepc_consistency"]

    together = consistency([0, 1, 2, 3])
    assert np.all(together[2:] > 0)
    for b in range(4):
        np.testing.assert_array_equal(consistency([b])[:, 0], together[:, b])


#: python-control LTI plants: the two-state plant of comparisons/baselines/lti.toml, and a three-state one
#: with an initial state and a direct feed-through.
_LTI = {
    "tf-2-states": ControlSystemPlant(control.tf([0.2, 0.1], [1.0, -1.1, 0.3], dt=1)),
    "ss-3-states-x0-D": ControlSystemPlant(control.ss([[0.5, 0.1, 0.0], [0.0, 0.3, 0.2], [0.1, 0.0, 0.4]],
                                                      [[1.0], [0.5], [0.2]], [[1.0, 0.0, 0.5]], [[0.1]], dt=True),
                                          x0=[0.2, -0.1, 0.3]),
}


@pytest.mark.parametrize("plant", sorted(_LTI))
def test_an_lti_plant_gives_each_seed_the_same_numbers_in_any_batch(plant):
    scenario = dataclasses.replace(_paper(STEPS), plant=_LTI[plant],
                                   reference=SquareWave(amplitude=1.0, half_period=50.0))
    controller = IMFAPC.paper(mu=0.1, lam=5.0, rho=1.0, phi0=0.2)  # lti.toml's tuning
    together, alone = _together_and_alone(scenario, controller)
    assert _LTI[plant].system.nstates >= 2
    _assert_same(together, alone, np.testing.assert_array_equal)


def test_a_diverging_seed_ends_the_same_in_any_batch():
    """A realization stops at the step its output left the bound, whether its batch goes on or not."""
    # PFDL at mu = 1 leaves the bound on seed 10 at step 182 of the paper scenario; seed 0 stays bounded.
    scenario, controller = _paper(STEPS), PFDLMFAC.paper(mu=1.0)
    together = toolbox.simulate(scenario, controller, seeds=[10, 0])
    alone = toolbox.simulate(scenario, controller, seeds=[10])
    assert together.diverged_at[0] == alone.diverged_at[0] > 0
    for key, values in _numbers(together).items():
        np.testing.assert_array_equal(_numbers(alone)[key][0], values[0], err_msg=key)


# --------------------------------------------------------------------------- several channels
def _mimo_scenario(steps):
    from mimo_lti import MIMOPlant

    from toolbox.network import BernoulliDoS, Network, UniformQuantizer
    from toolbox.plants import ChannelReference

    network = Network(BernoulliDoS(0.3), UniformQuantizer(step=(0.02, 0.05)), packets="independent")
    return toolbox.Scenario(plant=MIMOPlant(), network=network, steps=steps,
                            reference=ChannelReference((SquareWave(1.0, 40.0), SquareWave(0.5, 30.0))))


_MIMO_DEEPC_TUNING = dict(q=(1.0, 2.0), w=(0.1, 0.05), u_min=(-1.0, -np.inf), u_max=(1.0, 0.8), du_max=(0.5, 0.3))
_MIMO_DEEPC = dict(T_ini=4, N=10, **_MIMO_DEEPC_TUNING)


def test_deepc_with_channels_on_the_dense_path_gives_each_seed_the_same_numbers_in_any_batch():
    from mimo_lti import MIMOPlant

    controller = DeePC(data=Experiment(plant=MIMOPlant(), length=400, seed=2, noise_std=0.01), lambda_g=5.0,
                       lambda_y=100.0, **_MIMO_DEEPC)
    assert controller.law.qp_path == "dense" and controller.law.channels == (2, 2)
    together, alone = _together_and_alone(_mimo_scenario(OPTIMIZER_STEPS), controller)
    assert together.u.shape[-1] == 2
    _assert_same(together, alone, np.testing.assert_array_equal)


def test_deepc_with_channels_on_the_cvxpy_path_gives_each_seed_its_numbers_to_the_solver_tolerance():
    # The regularized problem is flat along some directions: an interior-point solve that stops at a duality gap
    # tol (here for the stack of the batch's blocks) places its point to about sqrt(tol) there, not tol, so the
    # bound is sqrt(tol) (1e-6 at Clarabel's 1e-12; measured 1.1e-7 on u, 3.3e-8 on y, and on a SISO plant with
    # the same tuning 2.8e-9). A row of another seed would differ by the size of the signals.
    from mimo_lti import MIMOPlant

    controller = DeePC(data=Experiment(plant=MIMOPlant(), length=400, seed=2, noise_std=0.01), lambda_g=5.0,
                       lambda_y=100.0, qp="cvxpy", **_MIMO_DEEPC)
    law = controller.law
    tol = _qp_tolerance(law.solver, dict(CLARABEL_DEFAULTS) | dict(law.solver_options)) ** 0.5
    together, alone = _together_and_alone(_mimo_scenario(OPTIMIZER_STEPS), controller)
    assert np.nanmax(np.abs(together.u)) > 0.5

    def close(actual, desired, err_msg):
        np.testing.assert_allclose(actual, desired, rtol=tol, atol=tol, equal_nan=True, err_msg=err_msg)

    _assert_same(together, alone, close)


@pytest.mark.parametrize("solver", ["dense", "sqp"])
def test_nmpc_with_channels_gives_each_seed_its_numbers_in_any_batch(solver):
    # The dense path solves each realization on its own: bit for bit. The mapped sqp solve is one compiled
    # function per realization: to its tolerance (steps x tol), as the single-channel case.
    from mimo_lti import state_space_model

    controller = toolbox.Controller(NMPCLaw(model=state_space_model(), N=10, solver=solver, **_MIMO_DEEPC_TUNING))
    together, alone = _together_and_alone(_mimo_scenario(OPTIMIZER_STEPS if solver == "dense" else 40), controller)
    assert together.u.shape[-1] == 2 and np.nanmax(np.abs(together.u)) > 0.5
    if solver == "dense":
        _assert_same(together, alone, np.testing.assert_array_equal)
        return
    tol = _solver_tolerance(controller, 40)

    def close(actual, desired, err_msg):
        np.testing.assert_allclose(actual, desired, rtol=tol, atol=tol, equal_nan=True, err_msg=err_msg)

    _assert_same(together, alone, close)
