"""The three process-plant studies' setups: scenarios, operating points, data, and every controller.

Shared by ``process_plants.py`` (the studies) and ``tune.py`` (the data-driven laws' tuning
on design seeds), so both build the controllers the same way. Nothing here reads a test
seed: the tuned numbers are the constants in :data:`TUNED`, which ``tune.py`` selects.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import control
import numpy as np
from scipy.optimize import fsolve

import toolbox
from toolbox.controllers import (
    FFDLMFAC,
    IMFAPC,
    LQI,
    MFAC,
    NMPC,
    PFDLMFAC,
    PID,
    Controller,
    DeePC,
    RecordedData,
    at_operating_point,
)
from toolbox.controllers.nmpc.statespace import StateSpaceModel
from toolbox.network import Receiver
from toolbox.plants import CSTR, QuadrupleTank

#: The studies, by name: what ``process_plants.py --only`` takes.
STUDIES = ("tank_minimum_phase", "tank_non_minimum_phase", "cstr")
#: Every controller sits behind IMFAPC's receiver (hold-last, encoder/decoder on y and Δy),
#: so the networks differ between controllers only through what the laws do with it.
RECEIVER = Receiver("hold", "encoder")
#: The data-driven laws whose numbers tune.py selects, per study.
DATA_DRIVEN = {name: ("MFAC", "PFDL-MFAC", "FFDL-MFAC", "IMFAPC")
               for name in ("tank_minimum_phase", "tank_non_minimum_phase", "cstr")}
#: Design seeds of the tuning (the studies measure on 0 ... 99).
DESIGN_SEEDS = tuple(range(100, 110))
#: Per-output scales that make the channels' MAEs comparable where their units differ
#: (the CSTR: mol/l and °C); the tuning's selection sums MAE / scale over the outputs.
SCALES = {"tank_minimum_phase": (1.0, 1.0), "tank_non_minimum_phase": (1.0, 1.0), "cstr": (0.1, 2.0)}

#: The model errors of the mismatched NMPC: the tank's outlet areas 10 % larger and both valve
#: splits 0.05 lower (the minimum-phase point stays minimum phase: 1.2 > 1; the other stays
#: below 1); the CSTR's uncertain parameters at do-mpc's robust scenario's extremes
#: (``alpha = 1.05``, ``beta = 1.1``, examples/CSTR/template_mpc.py).
def tank_mismatch(point: str) -> dict[str, float]:
    p = QuadrupleTank(operating_point=point).params
    return {**{f"a{i}": 1.1 * p[f"a{i}"] for i in (1, 2, 3, 4)}, "gamma1": p["gamma1"] - 0.05,
            "gamma2": p["gamma2"] - 0.05}


CSTR_MISMATCH = {"alpha": 1.05, "beta": 1.1}

#: The data-driven laws' numbers, selected by tune.py on DESIGN_SEEDS (README: procedure and
#: grid). ``kappa`` sets each input's ``lam_j = kappa * |phi0[:, j]|^2`` (the step-size's scale
#: follows the input's gain), ``mu`` the estimator's weight.
TUNED: dict[str, dict[str, dict[str, float]]] = {
    "tank_minimum_phase": {"MFAC": dict(kappa=0.1, mu=1.0), "PFDL-MFAC": dict(kappa=1.0, mu=0.01),
                           "FFDL-MFAC": dict(kappa=0.1, mu=0.01), "IMFAPC": dict(kappa=10.0, mu=1.0)},
    "tank_non_minimum_phase": {"MFAC": dict(kappa=0.3, mu=0.01), "PFDL-MFAC": dict(kappa=1.0, mu=1.0),
                               "FFDL-MFAC": dict(kappa=1.0, mu=0.01), "IMFAPC": dict(kappa=30.0, mu=1.0)},
    "cstr": {"MFAC": dict(kappa=10.0, mu=1.0), "PFDL-MFAC": dict(kappa=0.1, mu=0.01),
             "FFDL-MFAC": dict(kappa=0.1, mu=0.01), "IMFAPC": dict(kappa=0.1, mu=1.0)},
}
#: DeePC's data-matrix rank (a low-rank approximation of data that are not from an LTI plant),
#: selected the same way (grid DEEPC_GRID).
TUNED_DEEPC = {"tank_minimum_phase": 36, "tank_non_minimum_phase": 32, "cstr": 36}
#: The tuning grids.
KAPPA_GRID = (0.1, 0.3, 1.0, 3.0, 10.0, 30.0)
MU_GRID = (0.01, 1.0)
#: DeePC's ranks: from (T_ini + N) nu + n = 32, the rank of an LTI plant of order n = 4's data, up.
DEEPC_GRID = {name: (32, 36, 40, 44) for name in STUDIES}


@dataclasses.dataclass(frozen=True)
class Setup:
    """One plant's study: its two scenarios, operating point, bounds, data and models."""

    name: str
    ideal: toolbox.Scenario
    attacked: toolbox.Scenario
    x_op: tuple[float, ...]
    u_op: tuple[float, ...]
    y_op: tuple[float, ...]
    u_min: tuple[float, ...]
    u_max: tuple[float, ...]
    phi0: tuple[tuple[float, ...], ...]
    linear: control.StateSpace
    mismatched: toolbox.plants.ODEPlant
    data: RecordedData
    pairing: tuple[int, int]
    nmpc: dict
    lqi: dict


def one_step_response(plant, x, u, du) -> np.ndarray:
    """``phi0`` from a step test on the plant at ``(x, u)``: ``(y(1) - y_0(1)) / du_j`` for a step
    ``du_j`` on input ``j`` (the pseudo-Jacobian's value at the start, as one would measure it)."""
    def one(u_):
        run = plant.start(1)
        run.x = np.asarray(x, dtype=float).reshape(-1, 1).copy()
        hist = np.zeros((3, 1, plant.nu))
        hist[1, 0] = u_
        return np.asarray(run.step(1, None, hist))[0]
    base = one(np.asarray(u, dtype=float))
    return np.column_stack([(one(np.asarray(u, dtype=float) + d * e) - base) / d for d, e in zip(du, np.eye(len(u)))])


def open_loop_data(plant, u_op, amplitude, length: int, hold: int, seed: int) -> RecordedData:
    """A PRBS experiment from the plant's initial state: input ``j`` is ``u_op_j ± amplitude_j``,
    each level held ``hold`` samples, fair coin flips from ``seed`` (its own stream)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    levels = rng.choice((-1.0, 1.0), size=(-(-length // hold), plant.nu))
    u_d = np.asarray(u_op) + np.asarray(amplitude) * np.repeat(levels, hold, axis=0)[:length]
    run = plant.start(1)
    hist = np.zeros((length + 2, 1, plant.nu))
    hist[1:length + 1, 0] = u_d
    y_d = np.array([np.asarray(run.step(t, None, hist))[0] for t in range(1, length + 1)])
    return RecordedData(u=u_d, y=y_d)


def _rga_pairing(linear) -> tuple[int, int]:
    """Bristol's relative gain array of the static gain: pair on the diagonal when its element
    exceeds 0.5, else crosswise."""
    G = np.asarray(control.dcgain(linear))
    rga = G * np.linalg.inv(G).T
    return (0, 1) if rga[0, 0] > 0.5 else (1, 0)


def tank_setup(point: str) -> Setup:
    ideal = toolbox.scenarios.ideal(toolbox.scenarios.quadruple_tank(operating_point=point))
    attacked = toolbox.scenarios.quadruple_tank(operating_point=point, attacked=True)
    plant = attacked.plant
    x_op, u_op, y_op = plant.operating_state, plant.initial_input, plant.operating_output
    linear = plant.linearized()
    name = f"tank_{point}"
    return Setup(
        name=name, ideal=ideal, attacked=attacked, x_op=x_op, u_op=u_op, y_op=y_op,
        u_min=(0.0, 0.0), u_max=(plant.v_max, plant.v_max),
        phi0=tuple(map(tuple, one_step_response(plant, x_op, u_op, (0.1, 0.1)))), linear=linear,
        mismatched=QuadrupleTank(operating_point=point, params=tank_mismatch(point)),
        # 600 s of a PRBS of ±0.5 V held 10 s around the point's voltages (the time constants are 23-90 s)
        data=open_loop_data(plant, u_op, (0.5, 0.5), 600, 10, seed=1), pairing=_rga_pairing(linear),
        nmpc=dict(N=10, q=1.0, w=0.1), lqi=dict(q_y=1.0, q_i=0.1, r=0.1))


def cstr_steady_state(c_b: float, t_r: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The CSTR's steady state with ``C_b`` and ``T_R`` given: ``(C_a, C_b, T_R, T_K)`` and ``(F, Q_dot)``."""
    plant = CSTR()

    def residual(z):
        c_a, t_k, f, q = z
        return plant.derivative(np.array([[c_a], [c_b], [t_r], [t_k]]), np.array([[f, q]]))[:, 0]
    c_a, t_k, f, q = fsolve(residual, [1.2, t_r - 2.0, 7.0, -2500.0], xtol=1e-12)
    return (float(c_a), c_b, t_r, float(t_k)), (float(f), float(q))


def cstr_setup() -> Setup:
    ideal = toolbox.scenarios.ideal(toolbox.scenarios.cstr())
    attacked = toolbox.scenarios.cstr(attacked=True)
    plant = attacked.plant
    x_op, u_op = cstr_steady_state(0.6, 130.0)
    linear = plant.linearized(x_op, u_op)
    return Setup(
        name="cstr", ideal=ideal, attacked=attacked, x_op=x_op, u_op=u_op, y_op=(0.6, 130.0),
        u_min=(5.0, -8500.0), u_max=(100.0, 0.0),
        phi0=tuple(map(tuple, one_step_response(plant, x_op, u_op, (1.0, 100.0)))), linear=linear,
        mismatched=CSTR(params=CSTR_MISMATCH),
        # 1.5 h of a PRBS of ±2 1/h and ±500 kW held 2 samples around the steady state, from do-mpc's x0
        data=open_loop_data(plant, u_op, (2.0, 500.0), 300, 2, seed=1), pairing=_rga_pairing(linear),
        # Bryson: 1 / (an acceptable error)^2 per output (0.1 mol/l, 5 °C), 1 / (a typical move)^2 per input
        nmpc=dict(N=10, q=(100.0, 0.04), w=(0.01, 1e-6)), lqi=dict(q_y=(100.0, 0.04), q_i=(100.0, 0.04),
                                                                 r=(0.01, 1e-6)))


SETUPS: dict[str, Callable[[], Setup]] = {
    "tank_minimum_phase": lambda: tank_setup("minimum_phase"),
    "tank_non_minimum_phase": lambda: tank_setup("non_minimum_phase"),
    "cstr": cstr_setup,
}


def data_driven(setup: Setup, label: str, kappa: float, mu: float) -> Controller:
    """One of the MFAC family or IMFAPC with ``lam_j = kappa |phi0[:, j]|^2`` (the partial and full
    forms take one ``lam``: the mean over the inputs), bounded to each input's range."""
    phi0 = [list(r) for r in setup.phi0]
    lam = tuple(float(kappa * np.sum(np.square(np.asarray(setup.phi0)[:, j]))) for j in range(len(setup.u_op)))
    common = dict(lam=lam, mu=mu, u_min=setup.u_min, u_max=setup.u_max, receiver=RECEIVER, label=label)
    if label in ("PFDL-MFAC", "FFDL-MFAC"):
        # The partial and full forms take one lam (the mean) and, here, a bound common to every input as
        # the one number it is (the tank's pumps: the configuration the tank studies were stored with).
        common["lam"] = float(np.mean(lam))
        for side in ("u_min", "u_max"):
            if len(set(common[side])) == 1:
                common[side] = common[side][0]
    if label == "MFAC":
        return MFAC(phi0=phi0, **common)
    if label == "PFDL-MFAC":  # L = 2: the stack [Φ_1, Φ_2]; the first block starts at phi0, the second at 0
        return PFDLMFAC(L=2, phi0=[r + [0.0] * len(r) for r in phi0], **common)
    if label == "FFDL-MFAC":  # Ly = Lu = 1: [Φ_y, Φ_u], the output block at 0
        return FFDLMFAC(Ly=1, Lu=1, phi0=[[0.0] * len(r) + r for r in phi0], **common)
    if label == "IMFAPC":
        return IMFAPC.paper(phi0=phi0, **common)
    raise ValueError(label)


def deepc(setup: Setup, rank: int) -> Controller:
    """DeePC on the setup's open-loop data, T_ini = 4, N = 10, NMPC's weights: incremental
    (offset-free on the nonlinear plant), regularized (``lambda_g = 1``, ``lambda_y = 1e3``:
    with the data of a nonlinear plant the hard behaviour constraint lets any future fit,
    and the law then never moves), the data matrix truncated to ``rank`` (its small singular
    values, the nonlinearity's, would make the reduced Hessian too ill-conditioned for the
    dense solver), bounded to the inputs' range."""
    return DeePC(data=setup.data, T_ini=4, N=10, q=setup.nmpc["q"], w=setup.nmpc["w"], lambda_g=1.0,
                 lambda_y=1e3, rank=rank, incremental=True, u_min=setup.u_min, u_max=setup.u_max, receiver=RECEIVER,
                 label="DeePC")


def model_based(setup: Setup) -> list[Controller]:
    """NMPC with the exact and the mismatched model, PID per loop and LQI on the linearization."""
    plant = setup.attacked.plant
    bounds = dict(u_min=setup.u_min, u_max=setup.u_max)
    dev_lo = tuple(lo - u for lo, u in zip(setup.u_min, setup.u_op))
    dev_hi = tuple(hi - u for hi, u in zip(setup.u_max, setup.u_op))
    exact = StateSpaceModel.from_ode(plant, n_inputs=2, n_outputs=2)
    wrong = StateSpaceModel.from_ode(setup.mismatched, n_inputs=2, n_outputs=2, x0=plant.x0)
    # PID's bounds are per loop, in loop order: loop k drives input pairing[k]
    loop_lo, loop_hi = (tuple(b[i] for i in setup.pairing) for b in (dev_lo, dev_hi))
    pid = PID(model=setup.linear, pairing=setup.pairing, u_min=loop_lo, u_max=loop_hi, receiver=RECEIVER,
              label="PID (AMIGO)")
    lqi = LQI(model=setup.linear, **setup.lqi, u_min=dev_lo, u_max=dev_hi, receiver=RECEIVER, label="LQI")
    rows = [
        NMPC(model=exact, **setup.nmpc, **bounds, solver="rti", receiver=RECEIVER, label="NMPC exact"),
        NMPC(model=wrong, **setup.nmpc, **bounds, solver="rti", receiver=RECEIVER, label="NMPC mismatched"),
        at_operating_point(pid, setup.y_op, setup.u_op),
        at_operating_point(lqi, setup.y_op, setup.u_op),
    ]
    if setup.name == "cstr":  # AMIGO's PI rule too: the PID rule's derivative gain meets the quantizer here
        pi = PID(model=setup.linear, rule="amigo_pi", pairing=setup.pairing, u_min=loop_lo, u_max=loop_hi,
                 receiver=RECEIVER, label="PI (AMIGO)")
        rows.insert(3, at_operating_point(pi, setup.y_op, setup.u_op))
    return rows


def data_driven_rows(setup: Setup) -> list[Controller]:
    """The data-driven rows with the tuned numbers: the MFAC family, IMFAPC and DeePC."""
    tuned = TUNED[setup.name]
    return ([data_driven(setup, label, **tuned[label]) for label in DATA_DRIVEN[setup.name]]
            + [deepc(setup, TUNED_DEEPC[setup.name])])


def controllers(setup: Setup) -> list[Controller]:
    """Every row of the study, with the tuned numbers."""
    return data_driven_rows(setup) + model_based(setup)
