"""A realization's result does not depend on what else is in its batch.

Every registered controller preset, each of its variants, runs seeds together and one
at a time on a short paper scenario: the elementwise laws give the same numbers bit for
bit (``y``, ``u`` and every float signal they record), the optimizer-based ones agree
to a tolerance derived from their solvers' settings (:func:`_solver_tolerance`). A
python-control LTI plant in the loop keeps the rows apart bit for bit as well, with one
channel or several (the classic laws per channel on a coupled plant of two outputs).
"""

from __future__ import annotations

import dataclasses
import warnings

import control
import numpy as np
import pytest
from channel_parts import CoupledPair

import toolbox
from toolbox.controllers import (
    IMFAPC,
    LQI,
    MFAC,
    MFAPC,
    PFDLMFAC,
    PID,
    QDDMFAPC,
    Controller,
    ControllerPreset,
    DeePC,
    Experiment,
    FullFormLaw,
    NMPCLaw,
    PartialFormLaw,
    at_operating_point,
)
from toolbox.controllers.deepc.qp import CLARABEL_DEFAULTS, OSQP_DEFAULTS
from toolbox.network import BernoulliDoS, Network, UniformQuantizer
from toolbox.plants import ChannelReference, Constant, ControlSystemPlant, SquareWave
from toolbox.registry import kinds

SEEDS = (0, 1, 2, 3)
#: Steps of the runs: enough for the window sums of PFDL / FFDL to part (they did from step 14 on when they
#: were batched BLAS products); fewer for the optimizer-based laws, whose steps are solves.
STEPS, OPTIMIZER_STEPS = 200, 100

#: Parameters a registered variant runs with here: PFDL / FFDL paper_literal at mu = 1 (mu = 1e-4 diverges on
#: the paper plant), the constrained step with an upper bound the loop reaches (so that the bound is active).
OVERRIDES = {("PFDLMFAC", "paper_literal"): {"mu": 1.0}, ("FFDLMFAC", "paper_literal"): {"mu": 1.0},
             ("ConstrainedIMFAPC", "paper"): {"u_max": 2.0}}
#: Registered variants for plants with several channels: run on their own plants below, not on the paper's.
MIMO_VARIANTS = {("MFAC", "hou_5_1"), ("MFAC", "hou_5_2"), ("MFAC", "pang_8_4")}
#: The forms' variants for the MFAC book's 2 × 2 programs: run on the coupled plant below (MIMO_CASES).
FORM_VARIANTS = {("PFDLMFAC", "hou_5_4"), ("PFDLMFAC", "pang_8_5"), ("FFDLMFAC", "pang_8_6")}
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
            if (kind, variant) in MIMO_VARIANTS | FORM_VARIANTS:
                continue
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
        return steps * _qp_tolerance(law.solver, law.solver_options) / law.mu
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
            channel_cases = {f"{k}-{v}" for k, v in MIMO_VARIANTS | FORM_VARIANTS}
            assert {f"{kind}-{v}" for v in preset.variants} - channel_cases <= CASES.keys()
    assert {f"{k}-{v}" for k, v in FORM_VARIANTS} <= MIMO_CASES.keys()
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


#: A coupled python-control plant of two outputs and two inputs (three states, an initial state), behind a
#: network that drops each channel's packet on its own and quantizes each channel with its own step.
_MIMO_PLANT = ControlSystemPlant(control.ss([[0.5, 0.1, 0.0], [0.0, 0.7, 0.2], [0.1, 0.0, 0.4]],
                                            [[1.0, 0.3], [0.2, 1.0], [0.0, 0.5]], [[1.0, 0.0, 0.5], [0.0, 1.0, 0.0]],
                                            0, dt=True), x0=[0.1, -0.2, 0.3])
#: The classic laws with channels: PID per loop (gains per loop, a bound that binds; a crossed pairing, whose
#: loops act through the plant's weaker off-diagonal elements: saturated, bounded, and busy every step) and
#: LQI on the plant's model (with bounds that bind).
_MIMO_LAWS = {
    "PID-loops": lambda: PID(kp=(0.4, 0.3), ki=(0.2, 0.25), kd=0.05, u_min=-1.5, u_max=1.5),
    "PID-crossed": lambda: PID(kp=0.1, ki=0.05, pairing=(1, 0), u_min=-2.0, u_max=2.0),
    "LQI": lambda: LQI(model=_MIMO_PLANT.system, q_i=0.5),
    "LQI-bounded": lambda: LQI(model=_MIMO_PLANT.system, q_i=0.5, u_min=-1.0, u_max=(1.0, 0.6)),
    "LQI-at-operating-point": lambda: at_operating_point(
        LQI(model=_MIMO_PLANT.system, q_i=0.5, u_min=-1.0, u_max=(1.0, 0.6)), (0.3, -0.2), (0.1, 0.2)),
}


@pytest.mark.parametrize("name", sorted(_MIMO_LAWS))
def test_a_mimo_plant_and_law_give_each_seed_the_same_numbers_in_any_batch(name):
    scenario = toolbox.Scenario(plant=_MIMO_PLANT,
                                reference=ChannelReference((SquareWave(1.0, 50.0), SquareWave(0.5, 30.0))),
                                network=Network(BernoulliDoS(0.7), UniformQuantizer(step=(0.01, 0.02)),
                                                packets="independent"), steps=STEPS)
    together, alone = _together_and_alone(scenario, _MIMO_LAWS[name]())
    assert together.y.shape == (len(SEEDS), STEPS + 1, 2)
    assert np.ptp(together.u[:, 100:], axis=0).max() > 0  # the attacks differ, so the runs do
    _assert_same(together, alone, np.testing.assert_array_equal)
# --- several channels ---------------------------------------------------------------------------------------------

_PHI0 = [[1.0, 0.2], [0.2, 0.8]]
#: The MFAC family's laws with channels: the full pseudo-Jacobian (both norms, both reset rules), law (22) with
#: Nu = 1 (the closed form's q x q solve) and Nu = 3 (the AR predictor per element, the block G1), the stale-data
#: options per block, and the diagonal coupling.
MIMO_CASES = {
    "MFAC": lambda: MFAC(phi0=_PHI0, lam=(1.0, 2.0), rho=(0.6, 0.8), eta=0.5, mu=1.0),
    "MFAC-spectral-dominance": lambda: MFAC(phi0=_PHI0, lam=1.0, eta=0.5, mu=1.0, norm="spectral",
                                            reset="dominance", b1=0.6, b2=0.2, alpha=10.0),
    "IMFAPC-paper": lambda: IMFAPC.paper(phi0=_PHI0, lam=2.0, mu=1.0),
    "IMFAPC-Nu3": lambda: IMFAPC.paper(phi0=_PHI0, lam=(2.0, 3.0), mu=1.0, Nu=3, du_max=0.5),
    "IMFAPC-robust": lambda: IMFAPC.robust(phi0=_PHI0, lam=2.0, mu=1.0, Nu=2),
    "QDDMFAPC": lambda: QDDMFAPC.paper(phi0=_PHI0, lam=2.0, mu=1.0),
    "MFAPC-diagonal-predict": lambda: MFAPC.paper(phi0=[[1.0, 0.0], [0.0, 0.8]], coupling="diagonal", lam=2.0,
                                                  mu=1.0, Nu=2, stale="predict", gate_estimator=True),
    # The partial and full forms: both reset rules of the stack, per-lag rho, the book programs' variants
    # (the dominance reset per element and the spectral norm).
    "PFDL-L3": lambda: Controller(PartialFormLaw(L=3, phi0=1.0, mu=1.0, lam=1.0, eta=0.5, rho=(1.0, 0.7, 0.5))),
    "PFDL-L2-component": lambda: Controller(PartialFormLaw(L=2, phi0=1.0, mu=1.0, lam=1.0, eta=0.5,
                                                           reset="component", phi_reset=(0.5, 0.4))),
    "FFDL-Ly2-Lu2": lambda: Controller(FullFormLaw(Ly=2, Lu=2, phi0=(0.1, 0.0, 1.0, 0.1), mu=1.0, lam=1.0, eta=0.5)),
    **{f"{kind}-{variant}": (lambda k=kind, v=variant: kinds("controller")[k].variant(v))
       for kind, variant in sorted(FORM_VARIANTS)},
}


@pytest.mark.parametrize("packets", ["independent", "joint"])
@pytest.mark.parametrize("name", sorted(MIMO_CASES))
def test_a_law_with_channels_gives_each_seed_the_same_numbers_in_any_batch(name, packets):
    reference = ChannelReference((SquareWave(amplitude=1.0, half_period=40.0), Constant(0.5)))
    network = Network(BernoulliDoS(0.7), UniformQuantizer(step=(0.01, 0.02)), packets=packets)
    scenario = toolbox.Scenario(plant=CoupledPair(lag=0.1), reference=reference, network=network, steps=STEPS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        together, alone = _together_and_alone(scenario, MIMO_CASES[name]())
    assert together.y.shape == (len(SEEDS), STEPS + 1, 2) and together.phi.shape == (len(SEEDS), STEPS + 1, 2, 2)
    _assert_same(together, alone, np.testing.assert_array_equal)


@pytest.mark.parametrize("variant", sorted(v for _, v in MIMO_VARIANTS))
def test_a_book_mimo_preset_gives_each_seed_the_same_numbers_in_any_batch(variant):
    from toolbox.plants import BookExample51Plant, BookExample52Plant

    controller = getattr(MFAC, variant)()
    if variant == "hou_5_1":  # one output, two inputs
        plant, reference = BookExample51Plant(y0=0.5), SquareWave(amplitude=1.0, half_period=100.0)
    else:
        plant = BookExample52Plant(x0=(0.5, 0, 0.5, 0))
        reference = ChannelReference((SquareWave(amplitude=0.3, half_period=60.0), Constant(0.5)))
    network = Network(BernoulliDoS(0.8), UniformQuantizer(step=0.01), packets="independent")
    scenario = toolbox.Scenario(plant=plant, reference=reference, network=network, steps=STEPS, first_step=2)
    together, alone = _together_and_alone(scenario, controller)
    _assert_same(together, alone, np.testing.assert_array_equal)


def test_the_constrained_step_with_channels_gives_each_seed_its_numbers_to_the_solver_tolerance():
    # One block of Nu nu moves per realization in the stacked QP, bounds per input that the loop reaches. With
    # two inputs a bound is often active with a zero multiplier (degenerate), where an interior-point solution
    # is accurate only to about sqrt(tol) in ΔU (test_qp.py): the bound is steps x sqrt(tol) / mu, 1e-3 here.
    # Measured: 3.2e-4 on y (seed 1, from step 17 on, where the stacked and the lone solve first part by 8.6e-7).
    controller = toolbox.controllers.ConstrainedIMFAPC(phi0=_PHI0, lam=1.0, mu=1.0, Nu=2, u_max=(0.8, 0.6),
                                                       du_max=(0.3, 0.2))
    law = controller.law
    tol = OPTIMIZER_STEPS * _qp_tolerance(law.solver, law.solver_options) ** 0.5 / law.mu
    assert 0 < tol <= 1e-3, tol
    reference = ChannelReference((SquareWave(amplitude=1.0, half_period=40.0), Constant(0.5)))
    network = Network(BernoulliDoS(0.7), UniformQuantizer(step=(0.01, 0.02)), packets="independent")
    scenario = toolbox.Scenario(plant=CoupledPair(lag=0.1), reference=reference, network=network, steps=OPTIMIZER_STEPS)
    together, alone = _together_and_alone(scenario, controller)
    assert np.nanmax(together.u[..., 1]) >= 0.6 - 1e-6  # a bound is active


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
