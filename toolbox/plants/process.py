"""Benchmark process plants of the literature: the quadruple tank and do-mpc's CSTR.

Both are continuous-time :class:`~toolbox.plants.ODEPlant` s with several inputs and
outputs, their right-hand sides written once with a math namespace (NumPy for the
plant, CasADi where NMPC traces them) and registered by name, so study files name them
and the results store fingerprints them.

* :class:`QuadrupleTank` — K. H. Johansson, "The quadruple-tank process: a
  multivariable laboratory process with an adjustable zero", IEEE Trans. Control
  Systems Technology 8(3):456–465, 2000: four tanks, two pumps, two measured levels;
  a minimum-phase and a non-minimum-phase operating point (Tables I–II there).
* :class:`CSTR` — the continuous stirred-tank reactor of do-mpc's example
  (``examples/CSTR`` of the do-mpc repository, after Klatt and Engell): the reaction
  A → B → C and 2A → D, four states, the feed flow and the jacket's heat removal as
  inputs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from ..errors import ParameterError
from ..registry import register
from ..validation import check_choice, check_real, set_field
from .ode import ODEPlant


def linearize(plant: ODEPlant, x: Any, u: Any, dt: float | None = None) -> Any:
    """The ODE plant linearized at the state ``x`` and input ``u``, sampled with a zero-order hold.

    The Jacobians ``A = df/dx``, ``B = df/du`` and ``C = dg/dx`` are CasADi's exact
    derivatives of the plant's own ``rhs`` and ``output`` (no finite differences), in
    the deviation variables ``x - x_op``, ``u - u_op``, ``y - g(x_op)``. Away from a
    steady state the result is the first-order model of the deviations only, not of
    the drift ``f(x_op, u_op)``.

    Parameters
    ----------
    plant : ODEPlant
        The plant (its ``rhs``, ``output``, ``params``).
    x, u : sequence of float
        The point: ``nx`` states and ``nu`` inputs.
    dt : float, optional
        Sample time of the discrete system, > 0; default the plant's ``dt``.

    Returns
    -------
    control.StateSpace
        Discrete time (``dt``), ``D = 0``: ``control.sample_system(ss(A, B, C, 0), dt, "zoh")``.
    """
    import casadi
    import control
    import numpy as np

    dt = plant.dt if dt is None else check_real("dt", dt, low=0.0, low_open=True)
    x_op = np.asarray(x, dtype=float).reshape(-1)
    u_op = np.asarray(u, dtype=float).reshape(-1)
    if x_op.shape != (plant.nx,) or not np.all(np.isfinite(x_op)):
        raise ParameterError("x", x, f"{plant.nx} finite numbers (the plant's states)")
    if u_op.shape != (plant.nu,) or not np.all(np.isfinite(u_op)):
        raise ParameterError("u", u, f"{plant.nu} finite numbers (the plant's inputs)")
    xs, us = casadi.SX.sym("x", plant.nx), casadi.SX.sym("u", plant.nu)
    u_arg = us[0] if plant.nu == 1 else [us[i] for i in range(plant.nu)]
    states = [xs[i] for i in range(plant.nx)]
    f = casadi.vertcat(*plant.rhs(states, u_arg, plant.params, casadi))
    g = plant.output(states, plant.params, casadi)
    g = casadi.vertcat(*g) if isinstance(g, (list, tuple)) else g
    jac = casadi.Function("linearization", [xs, us],
                          [casadi.jacobian(f, xs), casadi.jacobian(f, us), casadi.jacobian(g, xs)])
    A, B, C = (np.array(m, dtype=float) for m in jac(x_op, u_op))
    return control.sample_system(control.ss(A, B, C, np.zeros((C.shape[0], plant.nu))), dt, method="zoh")

__all__ = ["QuadrupleTank", "CSTR", "QUADRUPLE_TANK_POINTS", "CSTR_PARAMETERS", "linearize"]

#: Johansson (2000), Tables I and II: the rig's constants and the two operating points
#: (levels h in cm, pump voltages v in V, pump gains k in cm³/(V s), valve splits γ).
QUADRUPLE_TANK_POINTS = {
    "minimum_phase": dict(h=(12.4, 12.7, 1.8, 1.4), v=(3.00, 3.00), k1=3.33, k2=3.35, gamma1=0.70, gamma2=0.60),
    "non_minimum_phase": dict(h=(12.6, 13.0, 4.8, 4.9), v=(3.15, 3.15), k1=3.14, k2=3.29, gamma1=0.43,
                              gamma2=0.34),
}
_TANKS = dict(A1=28.0, A2=32.0, A3=28.0, A4=32.0, a1=0.071, a2=0.057, a3=0.071, a4=0.057, kc=0.50, g=981.0)


def quadruple_tank_rhs(x, u, p, xp):
    """Johansson's mass balances: ``A_i dh_i/dt = -a_i sqrt(2 g h_i) + inflows``.

    The pumps saturate at ``[0, v_max]`` (a pump cannot run backwards) and an empty
    tank drains nothing (``sqrt`` of ``max(h, 0)``).
    """
    v1 = xp.fmin(xp.fmax(u[0], 0.0), p["v_max"])
    v2 = xp.fmin(xp.fmax(u[1], 0.0), p["v_max"])
    out = [p[f"a{i}"] * xp.sqrt(2.0 * p["g"] * xp.fmax(x[i - 1], 0.0)) for i in (1, 2, 3, 4)]
    return [
        (-out[0] + out[2] + p["gamma1"] * p["k1"] * v1) / p["A1"],
        (-out[1] + out[3] + p["gamma2"] * p["k2"] * v2) / p["A2"],
        (-out[2] + (1.0 - p["gamma2"]) * p["k2"] * v2) / p["A3"],
        (-out[3] + (1.0 - p["gamma1"]) * p["k1"] * v1) / p["A4"],
    ]


def quadruple_tank_levels(x, p, xp):
    """The two measured levels as the sensors report them, ``y_i = kc h_i`` (V)."""
    return [p["kc"] * x[0], p["kc"] * x[1]]


register(quadruple_tank_rhs, slot="function", name="quadruple_tank_rhs")
register(quadruple_tank_levels, slot="function", name="quadruple_tank_levels")


@register
@dataclasses.dataclass(frozen=True, eq=False)
class QuadrupleTank(ODEPlant):
    """Johansson's quadruple-tank process: two pumps, four tanks, the two lower levels measured.

    Pump ``i`` (voltage ``v_i``) sends ``γ_i k_i v_i`` to lower tank ``i`` and the rest
    to the upper tank above the other lower tank; each tank drains through its outlet,
    ``q = a sqrt(2 g h)``. Inputs ``u = (v1, v2)`` in V; outputs ``y = kc (h1, h2)`` in
    V; time in seconds. Constants (Johansson 2000, Table I): ``A1 = A3 = 28`` cm²,
    ``A2 = A4 = 32`` cm², ``a1 = a3 = 0.071`` cm², ``a2 = a4 = 0.057`` cm², ``kc = 0.5``
    V/cm, ``g = 981`` cm/s². At the minimum-phase point (``γ1 + γ2 > 1``) each pump
    mostly fills its own lower tank; at the non-minimum-phase point (``γ1 + γ2 < 1``) it
    mostly fills the other side's upper tank, and the multivariable zero crosses into
    the right half plane (the plant gets harder to control, whatever the controller).

    The state starts at the operating point's levels and the pumps at its voltages
    (:attr:`initial_input`). Table II's levels are Johansson's measured ones: this model's
    steady state at those voltages lies within 1.3 % of them on the lower tanks (9 % on
    tank 3 at P−, 1.8 % at P+), so until the controller moves them the levels drift slowly
    toward it.
    The pumps saturate in ``[0, v_max]``; the tanks are 20 cm high on the rig (not
    modelled: a study's level limits are the controller's to respect).

    Parameters
    ----------
    operating_point : {"minimum_phase", "non_minimum_phase"}
        Johansson's P− and P+ (Table II): the valve splits, pump gains, levels and voltages.
    dt : float
        Sample time in seconds, > 0 (default 1 s; the fastest time constant is about 23 s).
    substeps : int
        RK4 steps per sample (default 4).
    v_max : float
        Pump saturation, V (default 10).
    """

    rhs: Callable[..., Any] = "quadruple_tank_rhs"
    output: Callable[..., Any] = "quadruple_tank_levels"
    x0: Any = None
    dt: float = 1.0
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    substeps: int = 4
    ny: int = 2
    nu: int = 2
    operating_point: str = "minimum_phase"
    v_max: float = 10.0

    def __post_init__(self):
        check_choice("operating_point", self.operating_point, tuple(QUADRUPLE_TANK_POINTS))
        set_field(self, "v_max", check_real("v_max", self.v_max, low=0.0, low_open=True))
        if (self.ny, self.nu) != (2, 2):
            raise ParameterError("ny, nu", (self.ny, self.nu), "(2, 2): two measured levels, two pumps")
        point = QUADRUPLE_TANK_POINTS[self.operating_point]
        params = {**_TANKS, **{k: v for k, v in point.items() if k not in ("h", "v")}, "v_max": self.v_max}
        set_field(self, "params", {**params, **dict(self.params)})
        if self.x0 is None:
            set_field(self, "x0", point["h"])
        super().__post_init__()

    @property
    def initial_input(self) -> tuple[float, float]:
        """The operating point's pump voltages ``(v1, v2)``."""
        return QUADRUPLE_TANK_POINTS[self.operating_point]["v"]

    @property
    def operating_state(self) -> tuple[float, float, float, float]:
        """The levels ``(h1, h2, h3, h4)`` in cm at the operating point (Johansson's Table II)."""
        return QUADRUPLE_TANK_POINTS[self.operating_point]["h"]

    def linearized(self, dt: float | None = None) -> Any:
        """Johansson's linearized model (his eq. (2)) at the operating point, sampled with a zero-order hold.

        ``dx/dt = A x + B u``, ``y = C x`` in the deviations from the operating point's
        levels, voltages and measured levels, ``A``, ``B``, ``C`` the exact Jacobians of
        this plant's equations (:func:`linearize`): ``A = diag(-1/T_i)`` plus
        ``A3/(A1 T3)`` and ``A4/(A2 T4)``, ``T_i = (A_i/a_i) sqrt(2 h_i/g)`` from the
        point's own levels (Johansson's Table II rounds them to whole seconds: 62.7 s
        is listed as 62), ``B`` the valve splits times the pump gains over the areas,
        ``C = kc`` on the two lower tanks. The levels of Table II are his measured
        ones, so the point is a steady state of these equations only to about 1 %
        (``f(x_op, u_op)`` is not exactly 0); the Jacobians are taken there.

        Parameters
        ----------
        dt : float, optional
            Sample time in seconds, > 0; default the plant's ``dt``.

        Returns
        -------
        control.StateSpace
            Discrete time, four states, two inputs, two outputs, ``D = 0``.
        """
        return linearize(self, self.operating_state, self.initial_input, dt)

    @property
    def operating_output(self) -> tuple[float, float]:
        """The measured levels at the operating point, ``kc (h1, h2)`` in V."""
        h = QUADRUPLE_TANK_POINTS[self.operating_point]["h"]
        return (self.params["kc"] * h[0], self.params["kc"] * h[1])


#: do-mpc's CSTR example (``template_model.py``): rate constants, activation energies
#: (as E/R in K), reaction enthalpies (kJ/mol), density (kg/l), heat capacities
#: (kJ/(kg K)), wall area (m²), volume (l), coolant mass (kg), feed temperature (°C),
#: wall heat transfer (kJ/(h m² K)) and feed concentration (mol/l); alpha and beta are
#: the model's uncertain parameters, 1 in its nominal case.
CSTR_PARAMETERS = dict(K0_ab=1.287e12, K0_bc=1.287e12, K0_ad=9.043e9, E_A_ab=9758.3, E_A_bc=9758.3, E_A_ad=8560.0,
                       H_R_ab=4.2, H_R_bc=-11.0, H_R_ad=-41.85, Rou=0.9342, Cp=3.01, Cp_k=2.0, A_R=0.215, V_R=10.01,
                       m_k=5.0, T_in=130.0, K_w=4032.0, C_A0=(5.7 + 4.5) / 2.0, alpha=1.0, beta=1.0)
#: The states, in order, and do-mpc's initial state (``main.py``).
CSTR_STATES = ("C_a", "C_b", "T_R", "T_K")
CSTR_X0 = (0.8, 0.5, 134.14, 130.0)


def cstr_rhs(x, u, p, xp):
    """do-mpc's CSTR balances: concentrations of A and B (mol/l), reactor and jacket
    temperatures (°C); inputs the feed flow ``F`` (1/h) and the heat removed ``Q_dot`` (kW)."""
    c_a, c_b, t_r, t_k = x
    f, q_dot = u
    k1 = p["beta"] * p["K0_ab"] * xp.exp(-p["E_A_ab"] / (t_r + 273.15))
    k2 = p["K0_bc"] * xp.exp(-p["E_A_bc"] / (t_r + 273.15))
    k3 = p["K0_ad"] * xp.exp(-p["alpha"] * p["E_A_ad"] / (t_r + 273.15))
    t_dif = t_r - t_k
    return [
        f * (p["C_A0"] - c_a) - k1 * c_a - k3 * c_a**2,
        -f * c_b + k1 * c_a - k2 * c_b,
        ((k1 * c_a * p["H_R_ab"] + k2 * c_b * p["H_R_bc"] + k3 * c_a**2 * p["H_R_ad"]) / (-p["Rou"] * p["Cp"])
         + f * (p["T_in"] - t_r) + (p["K_w"] * p["A_R"] * (-t_dif)) / (p["Rou"] * p["Cp"] * p["V_R"])),
        (q_dot + p["K_w"] * p["A_R"] * t_dif) / (p["m_k"] * p["Cp_k"]),
    ]


def cstr_measured(x, p, xp):
    """The data-driven controllers' view: the product concentration ``C_b`` and the
    reactor temperature ``T_R``."""
    return [x[1], x[2]]


register(cstr_rhs, slot="function", name="cstr_rhs")
register(cstr_measured, slot="function", name="cstr_measured")


@register
@dataclasses.dataclass(frozen=True, eq=False)
class CSTR(ODEPlant):
    """do-mpc's continuous stirred-tank reactor: A → B → C, 2A → D, jacket cooling.

    States ``(C_a, C_b, T_R, T_K)`` in mol/l, mol/l, °C, °C, from do-mpc's initial state
    ``(0.8, 0.5, 134.14, 130.0)``; inputs ``u = (F, Q_dot)``, the feed flow (1/h, do-mpc's
    bounds 5 … 100) and the heat exchanged at the jacket (kW, −8500 … 0); time in hours
    (do-mpc's step ``t_step = 0.005`` h). Measured outputs ``y = (C_b, T_R)``: the
    product concentration the example's objective tracks (``(C_b − 0.6)²``) and the
    temperature its soft bound limits (``T_R <= 140`` °C). do-mpc's state bounds
    (``0.1 <= C_a, C_b <= 2``, ``50 <= T_R``, ``50 <= T_K <= 140``) belong to a controller,
    not to the plant. Parameters: :data:`CSTR_PARAMETERS`, do-mpc's values (``alpha =
    beta = 1``, its nominal model).

    The inputs before the first step are ``inputs0`` (:attr:`initial_input`), by default
    ``(0, 0)`` as in do-mpc's example, whose controller takes the input before its first
    step as 0.

    Parameters
    ----------
    dt : float
        Sample time in hours (default 0.005).
    substeps : int
        RK4 steps per sample (default 10; the step's accuracy is tested against a tight
        adaptive integration).
    inputs0 : tuple of float
        The held inputs ``(F, Q_dot)`` before the controller acts.
    """

    rhs: Callable[..., Any] = "cstr_rhs"
    output: Callable[..., Any] = "cstr_measured"
    x0: Any = CSTR_X0
    dt: float = 0.005
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    substeps: int = 10
    ny: int = 2
    nu: int = 2
    inputs0: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        if (self.ny, self.nu) != (2, 2):
            raise ParameterError("ny, nu", (self.ny, self.nu), "(2, 2): C_b and T_R measured, F and Q_dot moved")
        unknown = sorted(set(self.params) - set(CSTR_PARAMETERS))
        if unknown:
            raise ParameterError("params", unknown[0], f"a parameter of the CSTR: one of {', '.join(CSTR_PARAMETERS)}")
        set_field(self, "params", {**CSTR_PARAMETERS, **dict(self.params)})
        inputs0 = tuple(self.inputs0) if isinstance(self.inputs0, (list, tuple)) else ()
        if len(inputs0) != 2:
            raise ParameterError("inputs0", self.inputs0, "two numbers, (F, Q_dot)")
        set_field(self, "inputs0", (check_real("inputs0[0]", inputs0[0]), check_real("inputs0[1]", inputs0[1])))
        super().__post_init__()

    @property
    def initial_input(self) -> tuple[float, float]:
        """``inputs0``: the feed flow and the jacket's heat held before the first step."""
        return self.inputs0

    def linearized(self, x: Any, u: Any, dt: float | None = None) -> Any:
        """The reactor linearized at the state ``x`` and input ``u`` (a steady state, normally),
        sampled with a zero-order hold: :func:`linearize` (exact Jacobians, deviation variables).

        Parameters
        ----------
        x : sequence of float
            ``(C_a, C_b, T_R, T_K)``.
        u : sequence of float
            ``(F, Q_dot)``.
        dt : float, optional
            Sample time in hours, > 0; default the plant's ``dt``.
        """
        return linearize(self, x, u, dt)
