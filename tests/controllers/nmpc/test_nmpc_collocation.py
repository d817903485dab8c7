"""Orthogonal collocation of ODE models: the scheme's coefficients, its order on the CSTR
against a tight adaptive integration, and NMPC built on it."""

from __future__ import annotations

import numpy as np
import pytest

import toolbox
from toolbox.controllers.nmpc.collocation import Collocation, coefficients, collocate
from toolbox.controllers.nmpc.law import NMPCLaw, StateSpaceModel
from toolbox.errors import ParameterError
from toolbox.plants import CSTR


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
@pytest.mark.parametrize("degree", [1, 2, 3, 4])
def test_the_coefficients_differentiate_and_interpolate_polynomials_exactly(scheme, degree):
    """C[r, j] = L_r'(τ_j) and D[r] = L_r(1): exact for every polynomial of degree <= d
    (rounding of a degree-4 Lagrange basis: 1e-11)."""
    tau, C, D = coefficients(scheme, degree)
    for power in range(degree + 1):
        values = tau**power
        np.testing.assert_allclose(values @ C, power * tau ** max(power - 1, 0) if power else 0.0, atol=1e-11)
        np.testing.assert_allclose(values @ D, 1.0, atol=1e-12)
    if scheme == "radau":
        assert tau[-1] == 1.0


@pytest.mark.parametrize("kw, name", [(dict(scheme="gauss"), "collocation.scheme"),
                                      (dict(degree=0), "collocation.degree"),
                                      (dict(elements=101), "collocation.elements")])
def test_a_bad_scheme_is_named(kw, name):
    with pytest.raises(ParameterError, match=f"invalid {name}="):
        Collocation(**kw)


def _inputs(steps):
    k = np.arange(steps)
    return np.stack([40.0 + 30.0 * np.sin(2 * np.pi * k / 40.0), -3000.0 - 2500.0 * np.cos(2 * np.pi * k / 25.0)],
                    axis=1)


def _collocated(plant, scheme, inputs):
    """The collocated trajectory: each sample's collocation equations solved by Newton's method."""
    import casadi

    model = StateSpaceModel.from_ode(plant, discretization=scheme.scheme, degree=scheme.degree,
                                     elements=scheme.elements)
    from toolbox.controllers.nmpc.statespace import trace_rhs

    rhs = trace_rhs(model)
    x0, u = casadi.SX.sym("x0", 4), casadi.SX.sym("u", 2)
    pts = casadi.SX.sym("pts", 4 * scheme.points)
    end, eqs = collocate(rhs, scheme, plant.dt, x0, u, [pts[4 * j:4 * j + 4] for j in range(scheme.points)])
    solve = casadi.rootfinder("r", "newton", casadi.Function("g", [pts, casadi.vertcat(x0, u)], [casadi.vertcat(*eqs)]),
                              {"abstol": 1e-13, "max_iter": 50})
    end_of = casadi.Function("end", [pts, x0, u], [end])
    x, out = np.asarray(plant.x0, dtype=float), []
    for uk in inputs:
        p = solve(np.tile(x, scheme.points), np.concatenate([x, uk]))
        x = np.asarray(end_of(p, x, uk)).ravel()
        out.append(x)
    return np.array(out)


def _reference(plant, inputs):
    from scipy.integrate import solve_ivp

    x, out = np.asarray(plant.x0, dtype=float), []
    for uk in inputs:
        def rhs(t, s, uk=uk):
            return plant.derivative(s.reshape(-1, 1), uk.reshape(1, 2)).ravel()

        sol = solve_ivp(rhs, (0.0, plant.dt), x, method="Radau", rtol=1e-12, atol=1e-12)
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("scheme, order", [("radau", 3), ("legendre", 4)])
def test_the_collocated_cstr_converges_at_the_schemes_order(scheme, order):
    """Degree 2 on 1, 2, 4 elements per sample over 20 samples: the error at the sample ends
    falls as h^(2d-1) for Radau, h^(2d) for Legendre (superconvergence at the element ends).
    The observed order between successive halvings must be within 0.5 of it (the
    reference's own error, about 1e-10 relative, is far below the finest error)."""
    plant = CSTR()
    inputs = _inputs(20)
    ref = _reference(plant, inputs)
    scale = np.abs(ref).max(axis=0)
    errors = [np.abs((_collocated(plant, Collocation(scheme, 2, m), inputs) - ref) / scale).max() for m in (1, 2, 4)]
    observed = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(observed - order) < 0.5), (errors, observed)


def test_a_higher_degree_is_more_accurate():
    plant = CSTR()
    inputs = _inputs(20)
    ref = _reference(plant, inputs)
    errors = [np.abs(_collocated(plant, Collocation("radau", d, 1), inputs) - ref).max() for d in (1, 2, 3)]
    assert errors[0] > 10 * errors[1] > 100 * errors[2], errors


def test_collocation_needs_lifted_states_and_no_delay():
    model = StateSpaceModel.from_ode(CSTR(), discretization="radau")
    with pytest.raises(ParameterError, match="invalid shooting='single'"):
        NMPCLaw(model=model, N=3, shooting="single", solver="ipopt")
    with pytest.raises(ParameterError, match="invalid model.collocation='radau'"):
        StateSpaceModel.from_ode(CSTR(), discretization="radau", delay=1)
    with pytest.raises(ParameterError, match="invalid discretization='euler'"):
        StateSpaceModel.from_ode(CSTR(), discretization="euler")


def test_nmpc_with_collocation_predicts_what_the_plant_does():
    """With the plan's inputs applied to the plant (RK4, 10 substeps), the plan's predicted
    states match the plant's to the discretizations' difference (Radau degree 2 over
    0.005 h: about 1e-4 relative on the CSTR, measured above)."""
    plant = CSTR()
    model = StateSpaceModel.from_ode(plant, discretization="radau")
    law = NMPCLaw(model=model, N=5, q=(1.0, 1e-4), w=(1e-3, 1e-9), u_min=(5.0, -8500.0), u_max=(100.0, 0.0),
                  solver="ipopt")
    pb = law._solvers.pb
    p = np.zeros(pb.n_p)
    p[:4] = plant.x0
    p[pb.ref_slice] = np.repeat([0.6, 135.0], 5)
    sol = law._solvers.nlpsol(x0=pb.cold_start(np.array([[10.0, -1000.0]]), p[None])[0], p=p, lbx=pb.lbx,
                              ubx=pb.ubx, lbg=pb.lbg, ubg=pb.ubg)
    assert law._solvers.nlpsol.stats()["success"]
    x = np.asarray(sol["x"]).ravel()
    U, Z = x[:10].reshape(2, 5).T, x[10:30].reshape(4, 5).T
    run, ys = plant.start(1), []
    u = np.zeros((6, 1, 2))
    for k in range(5):
        u[k] = U[k]
        run.step(k, None, u)
        ys.append(run.x[:, 0].copy())
    np.testing.assert_allclose(Z, np.array(ys), rtol=1e-3)
    assert toolbox  # the package import registers the plants' functions
