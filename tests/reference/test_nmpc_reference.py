"""NMPC against references written here from the problem statement, not from its code.

Each step ``t`` NMPC minimizes ``q Σ_{k=1..N} (y*(t+d+k) - y_{d+k})² + w Σ_{k=0..N-1} (U_k - U_{k-1})²``
with ``U_{-1} = u(t-1)``, starting from what the receiver delivered (docs/model_based.md). On a
linear model the predictions are affine in ``U``, so the step is a linear least-squares problem
whose solution numpy gives exactly (and ``scipy.optimize.lsq_linear``'s bounded-variable solver
when input bounds bind). The references below

* simulate the model from the run's own received outputs and applied inputs (so every step is
  checked on its own: an error does not have to accumulate to be seen);
* build the prediction matrix by superposition (zero input, then one unit input at a time);
* for a state-space model, run a Kalman filter written out in numpy (the EKF of a linear model),
  and, for a nonlinear one, an EKF with hand-derived Jacobians.

They run on an attacked, quantized network with two realizations, so the measurements the
controller starts from differ from the plant's outputs and from row to row, and the
weights are not 1 (``q = 2``, ``w = 0.3``), so a swapped or dropped weight shows.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import lsq_linear

import toolbox
from toolbox.controllers import NMPC
from toolbox.controllers.nmpc.law import HistoryModel, LTIModel, StateSpaceModel
from toolbox.controllers.nmpc.run import SolvedBy
from toolbox.controllers.solvers import Fallback, SolverStatus
from toolbox.plants import ControlSystemPlant

control = pytest.importorskip("control")

Q_W, W_W, HORIZON = 2.0, 0.3, 4
#: y(t+1) = -A1 y(t) - A2 y(t-1) + B0 u(t-d) + B1 u(t-d-1): a stable second-order plant.
A1, A2, B0, B1 = -1.1, 0.3, 0.5, 0.25
SEEDS = [3, 4]
#: How close each solver's move must be to the exact one. sqpmethod stops once its KKT residual
#: (inf-norm) is below NMPC's ``tol = 1e-6``; on these convex quadratic problems the real-time
#: iteration's one Gauss-Newton QP and IPOPT's last iterate are exact to rounding.
STOP_TOLERANCE = {"sqp": 1e-6, "rti": 1e-11, "ipopt": 1e-11}


def _scenario(plant, steps, reference=None):
    sc = toolbox.scenarios.paper()
    network = toolbox.network.Network(attack=toolbox.network.BernoulliDoS(0.6),
                                      quantizer=toolbox.network.UniformQuantizer(step=0.05))
    return dataclasses.replace(sc, plant=plant, network=network, steps=steps,
                               reference=reference or toolbox.plants.SquareWave(1.0, 24.0),
                               disturbance=toolbox.plants.NoDisturbance())


def _history_system(delay):
    """The transfer function of the difference equation above with input delay ``delay``."""
    return control.tf([B0, B1], [1.0, A1, A2] + [0.0] * delay, True)


def _least_squares_move(c, F, ref, u_prev, bounds=None):
    """argmin_U q |ref - c - F U|² + w |D U - e_0 u_prev|²: the first move (and the whole plan)."""
    N = F.shape[1]
    D = np.eye(N) - np.eye(N, k=-1)
    e0 = np.zeros(N)
    e0[0] = u_prev
    A = np.vstack([np.sqrt(Q_W) * F, np.sqrt(W_W) * D])
    rhs = np.concatenate([np.sqrt(Q_W) * (ref - c), np.sqrt(W_W) * e0])
    if bounds is None:
        return np.linalg.lstsq(A, rhs, rcond=None)[0]
    return lsq_linear(A, rhs, bounds=bounds, method="bvls", tol=1e-14).x


def _affine(predict, N):
    """c, F with predict(U) = c + F U (predict is affine in U)."""
    c = predict(np.zeros(N))
    return c, np.column_stack([predict(np.eye(N)[j]) - c for j in range(N)])


def _second_order(delay):
    """y(tau+1) of the difference equation above, from y(.) and u(.) as functions of time."""
    return lambda tau, y, u: -A1 * y(tau) - A2 * y(tau - 1) + B0 * u(tau - delay) + B1 * u(tau - delay - 1)


def _history_move(y_hat, u, y_star, t, delay, next_output, N=HORIZON, bounds=None):
    """The NMPC plan at t for a history model ``next_output(tau, y, u) -> y(tau + 1)``: outputs up
    to t are the received ones, inputs before t the applied ones, both 0 before time 0."""

    def predict(U):
        predicted = {}

        def y(tau):
            return predicted[tau] if tau > t else (y_hat[tau] if tau >= 0 else 0.0)

        def u_at(tau):
            return U[tau - t] if tau >= t else (u[tau] if tau >= 0 else 0.0)

        for k in range(N + delay):
            predicted[t + k + 1] = next_output(t + k, y, u_at)
        return np.array([predicted[t + delay + k] for k in range(1, N + 1)])

    c, F = _affine(predict, N)
    return _least_squares_move(c, F, y_star[t + delay + 1:t + delay + N + 1], u[t - 1], bounds)


def _assert_solved_by_the_primary_solver(res, first, solver):
    """No fallback, no IPOPT rescue: the configured solver's own solutions (rti: converged
    starts at the first step only)."""
    s = res.signals
    assert np.all(s["fallback"][:, first:] == Fallback.NONE)
    assert np.all(s["solver_status"][:, first:] == SolverStatus.OPTIMAL)
    method = s["solver_method"][:, first:]
    if solver == "rti":
        assert np.all(method[:, 0] == SolvedBy.START) and np.all(method[:, 1:] == SolvedBy.PRIMARY)
    else:
        assert np.all(method == SolvedBy.PRIMARY)
    if solver == "sqp":  # the mapped call's own solutions: no row was solved again on its own
        assert np.all(s["solver_iterations"][:, first:] == -1)


def _checked_steps(res, first):
    return range(first + 3, res.y.shape[1] - 1)


@pytest.mark.parametrize("delay", [0, 2])
@pytest.mark.parametrize("shooting", ["multiple", "single"])
@pytest.mark.parametrize("solver", ["sqp", "rti", "ipopt"])
def test_nmpc_on_an_lti_model_is_the_least_squares_move(delay, shooting, solver):
    """Every applied input of NMPC with the exact LTI model equals the least-squares move
    computed from the same received data (measured: 4e-7 with sqp, 5e-15 with rti and ipopt)."""
    system = _history_system(delay)
    sc = _scenario(ControlSystemPlant(system), 70)
    ctrl = NMPC(model=LTIModel(system), N=HORIZON, q=Q_W, w=W_W, shooting=shooting, solver=solver)
    res = toolbox.simulate(sc, ctrl, seeds=SEEDS)
    y_star = sc.reference.values(sc.steps + ctrl.horizon + 2)
    y_hat = res.signals["y_received"]
    assert not np.allclose(y_hat, res.y)  # the controller starts from what arrived, not from y
    worst = 0.0
    for b in range(len(SEEDS)):
        for t in _checked_steps(res, sc.first_step):
            move = _history_move(y_hat[b], res.u[b], y_star, t, delay, _second_order(delay))
            worst = max(worst, abs(res.u[b, t] - move[0]))
    assert worst < STOP_TOLERANCE[solver]
    _assert_solved_by_the_primary_solver(res, sc.first_step, solver)


@pytest.mark.parametrize("solver", ["sqp", "rti", "ipopt"])
def test_with_binding_input_bounds_it_is_the_bounded_least_squares_move(solver):
    """u in [-0.6, 0.8]: the bounds bind on a good share of the steps, and every applied input is
    the bounded-variable least-squares move (scipy's BVLS) of the same data."""
    delay, lo, hi = 1, -0.6, 0.8
    system = _history_system(delay)
    sc = _scenario(ControlSystemPlant(system), 70)
    ctrl = NMPC(model=LTIModel(system), N=HORIZON, q=Q_W, w=W_W, u_min=lo, u_max=hi, solver=solver)
    res = toolbox.simulate(sc, ctrl, seeds=SEEDS)
    y_star = sc.reference.values(sc.steps + ctrl.horizon + 2)
    y_hat, worst, binding = res.signals["y_received"], 0.0, 0
    for b in range(len(SEEDS)):
        for t in _checked_steps(res, sc.first_step):
            move = _history_move(y_hat[b], res.u[b], y_star, t, delay, _second_order(delay), bounds=(lo, hi))
            worst = max(worst, abs(res.u[b, t] - move[0]))
            binding += bool(np.isclose(move[0], lo) or np.isclose(move[0], hi))
    assert binding >= 20
    assert worst < 1e-6  # measured: 1.1e-8 (sqp), 3.8e-8 (ipopt, on its barrier path), 4e-15 (rti)
    _assert_solved_by_the_primary_solver(res, sc.first_step, solver)


def test_the_first_steps_read_zeros_before_time_zero():
    """first_step = 2 and a third-order model: the first predictions reach back before time 0,
    where the history is 0, while the plant's initial output y(1) is not 0."""
    # poles 0.5, 0.4, 0.3: y(t+1) = 1.2 y(t) - 0.47 y(t-1) + 0.06 y(t-2) + 0.4 u(t) + 0.2 u(t-1) + 0.1 u(t-2)
    system = control.tf([0.4, 0.2, 0.1], [1.0, -1.2, 0.47, -0.06], True)

    def third_order(tau, y, u):
        return 1.2 * y(tau) - 0.47 * y(tau - 1) + 0.06 * y(tau - 2) + 0.4 * u(tau) + 0.2 * u(tau - 1) + 0.1 * u(tau - 2)

    sc = dataclasses.replace(toolbox.scenarios.ideal(_scenario(ControlSystemPlant(system, x0=[1.0, -0.5, 0.2]), 12)),
                             first_step=2)
    ctrl = NMPC(model=LTIModel(system), N=HORIZON, q=Q_W, w=W_W, solver="ipopt")
    res = toolbox.simulate(sc, ctrl, seeds=SEEDS[:1])
    y_star = sc.reference.values(sc.steps + ctrl.horizon + 2)
    y_hat, u = res.signals["y_received"][0], res.u[0]
    assert abs(y_hat[1]) > 0.1 and y_hat[0] == 0.0
    for t in range(2, 8):
        assert u[t] == pytest.approx(_history_move(y_hat, u, y_star, t, 0, third_order)[0], abs=1e-11)


class _TimeVaryingDelayed(HistoryModel):
    """y(t+1) = a(t) y(t) + c(t) u(t-1), a(t) = 0.6 + 0.3 sin(0.7 t), c(t) = 0.5 + 0.2 cos(0.5 t):
    two stage parameters and a delay."""

    output_lags = input_lags = delay = 1
    n_params = 2

    def equation(self, y, u, p, xp):
        return p[0] * y[0] + p[1] * u[0]

    def stage_parameters(self, times):
        times = np.asarray(times, dtype=float)
        return np.column_stack([self.a(times), self.c(times)])

    @staticmethod
    def a(t):
        return 0.6 + 0.3 * np.sin(0.7 * t)

    @staticmethod
    def c(t):
        return 0.5 + 0.2 * np.cos(0.5 * t)


@pytest.mark.parametrize("shooting", ["multiple", "single"])
def test_stage_parameters_of_a_delayed_model_follow_the_predicted_time(shooting):
    """Stage k of the prediction from t uses the parameters of time t + k (each of them, in
    order), also for the d stages that only known inputs reach."""
    model = _TimeVaryingDelayed()
    sc = _scenario(ControlSystemPlant(_history_system(1)), 40)
    ctrl = NMPC(model=model, N=HORIZON, q=Q_W, w=W_W, shooting=shooting, solver="ipopt")
    res = toolbox.simulate(sc, ctrl, seeds=SEEDS)
    y_star = sc.reference.values(sc.steps + ctrl.horizon + 2)

    def next_output(tau, y, u):
        return model.a(tau) * y(tau) + model.c(tau) * u(tau - 1)

    for b in range(len(SEEDS)):
        y_hat, u = res.signals["y_received"][b], res.u[b]
        for t in _checked_steps(res, sc.first_step):
            assert u[t] == pytest.approx(_history_move(y_hat, u, y_star, t, 1, next_output)[0], abs=1e-11)


def test_a_prediction_model_of_neither_kind_is_rejected():
    class Neither(toolbox.controllers.nmpc.law.PredictionModel):
        pass

    with pytest.raises(toolbox.errors.ParameterError, match=r"=.*Neither.*: expected a HistoryModel or a "
                                                            r"StateSpaceModel$") as info:
        NMPC(model=Neither())
    assert info.value.name == "model"


def test_a_tighter_tol_makes_sqp_exact():
    """tol is sqpmethod's stop test (and the mapped call's success test): at 1e-9 its moves are
    the least-squares ones to 1e-9 (measured 1e-10), where the default 1e-6 leaves up to 4e-7."""
    system = _history_system(0)
    sc = _scenario(ControlSystemPlant(system), 40)
    ctrl = NMPC(model=LTIModel(system), N=HORIZON, q=Q_W, w=W_W, solver="sqp", tol=1e-9)
    res = toolbox.simulate(sc, ctrl, seeds=SEEDS)
    y_star = sc.reference.values(sc.steps + ctrl.horizon + 2)
    y_hat = res.signals["y_received"]
    worst = max(abs(res.u[b, t] - _history_move(y_hat[b], res.u[b], y_star, t, 0, _second_order(0))[0])
                for b in range(len(SEEDS)) for t in _checked_steps(res, sc.first_step))
    assert worst < 1e-9
    _assert_solved_by_the_primary_solver(res, sc.first_step, "sqp")


# -- state-space models: a Kalman filter written out, then the least-squares move -----------------
A_SS = np.array([[0.9, 0.2], [-0.1, 0.8]])
B_SS, C_SS = np.array([0.0, 0.5]), np.array([1.0, 0.4])
Q_KF = np.array([[1e-3, 2e-4], [2e-4, 5e-3]])
R_KF, P0_KF, X0_KF = 2e-2, 0.5, np.array([0.3, -0.2])


def _linear_transition(x, u, xp):
    return [0.9 * x[0] + 0.2 * x[1], -0.1 * x[0] + 0.8 * x[1] + 0.5 * u]


def _linear_output(x, xp):
    return x[0] + 0.4 * x[1]


def _kalman_correct(x, P, y, H, g_of_x, R):
    """The measurement update (Joseph form); returns x, P and the innovation y - g(x)."""
    S = H @ P @ H + R
    K = P @ H / S
    innov = y - g_of_x
    A = np.eye(x.size) - np.outer(K, H)
    return x + K * innov, A @ P @ A.T + R * np.outer(K, K), innov


def _linear_kalman(y_hat, u, first, delay, steps):
    """x_hat(t|t) for t = first ... steps: the filter starts from x0, P0 at `first`, corrects it with
    y_hat(first), then predicts with u(t-1-d) and corrects with y_hat(t)."""
    x, P = X0_KF.copy(), P0_KF * np.eye(2)
    out = {}
    for t in range(first, steps + 1):
        if t > first:
            x, P = A_SS @ x + B_SS * u[t - 1 - delay], A_SS @ P @ A_SS.T + Q_KF
        x, P, _ = _kalman_correct(x, P, y_hat[t], C_SS, C_SS @ x, R_KF)
        out[t] = x
    return out


def _state_space_move(x_t, u, y_star, t, delay):
    """The NMPC plan at t for x(t+1) = A x(t) + B u(t-d), y = C x, from the estimate x_t."""

    def predict(U):
        x, Y = x_t, []
        for k in range(HORIZON + delay):
            j = k - delay  # u(t + j) acts at stage k
            x = A_SS @ x + B_SS * (U[j] if j >= 0 else u[t + j])
            if k >= delay:
                Y.append(C_SS @ x)
        return np.array(Y)

    c, F = _affine(predict, HORIZON)
    return _least_squares_move(c, F, y_star[t + delay + 1:t + delay + HORIZON + 1], u[t - 1])


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("solver", ["sqp", "rti"])
def test_nmpc_on_a_linear_state_space_model_is_the_kalman_then_least_squares_move(delay, solver):
    """x(t+1) = A x(t) + B u(t-d), y = C x: the filter's estimate x_hat(t) from the received outputs,
    then the least-squares move on the state prediction from it."""
    model = StateSpaceModel(transition=_linear_transition, output=_linear_output, nx=2, delay=delay,
                            x0=X0_KF, process_noise=Q_KF, measurement_noise=R_KF, initial_covariance=P0_KF)
    system = control.ss(A_SS, B_SS[:, None], C_SS[None, :], 0.0, True)
    if delay:
        system = system * control.tf([1.0], [1.0] + [0.0] * delay, True)
    sc = _scenario(ControlSystemPlant(system), 60)
    ctrl = NMPC(model=model, N=HORIZON, q=Q_W, w=W_W, solver=solver)
    res = toolbox.simulate(sc, ctrl, seeds=SEEDS)
    y_star = sc.reference.values(sc.steps + ctrl.horizon + 2)
    y_hat, worst = res.signals["y_received"], 0.0
    for b in range(len(SEEDS)):
        x_hat = _linear_kalman(y_hat[b], res.u[b], sc.first_step, delay, sc.steps)
        for t in range(sc.first_step + 2, sc.steps):
            move = _state_space_move(x_hat[t], res.u[b], y_star, t, delay)
            worst = max(worst, abs(res.u[b, t] - move[0]))
    # rti: its Hessian carries a 1e-8 Levenberg-Marquardt term on the lifted states (without it
    # the Gauss-Newton Hessian is singular there and daqp failed every step); measured 1.3e-8.
    assert worst < {"sqp": STOP_TOLERANCE["sqp"], "rti": 1e-7}[solver]  # measured: 6.7e-7 (sqp)
    _assert_solved_by_the_primary_solver(res, sc.first_step, solver)


def _pendulum(x, u, xp):
    return [x[0] + 0.2 * x[1], x[1] - 0.2 * xp.sin(x[0]) - 0.1 * x[1] + 0.2 * u]


def _angle(x, xp):
    return x[0]


def test_the_ekf_innovations_are_those_of_an_ekf_with_hand_derived_jacobians():
    """A nonlinear model started from a wrong state, on the attacked network: every recorded
    innovation y_hat(t) - g(x_hat(t|t-1)) equals the one of an EKF written out here with
    F = ∂f/∂x = [[1, 0.2], [-0.2 cos x1, 0.9]] and H = [1, 0] (measured: equal to 1e-15)."""
    Q = np.array([[2e-4, 0.0], [0.0, 1e-3]])
    model = StateSpaceModel(transition=_pendulum, output=_angle, nx=2, x0=[0.4, 0.1], process_noise=Q,
                            measurement_noise=1e-2, initial_covariance=0.3)
    plant = ControlSystemPlant(control.nlsys(lambda t, x, u, params: np.array(_pendulum(x, u[0], np)),
                                             lambda t, x, u, params: np.array([_angle(x, np)]),
                                             states=2, inputs=1, outputs=1, dt=True))
    sc = _scenario(plant, 50, reference=toolbox.plants.SquareWave(0.4, 20.0))
    res = toolbox.simulate(sc, NMPC(model=model, N=6, q=Q_W, w=W_W, u_min=-2, u_max=2), seeds=SEEDS)
    H = np.array([1.0, 0.0])
    recorded = res.signals["ekf_innovation"]
    assert np.isnan(recorded[:, :sc.first_step]).all()
    for b in range(len(SEEDS)):
        y_hat, u = res.signals["y_received"][b], res.u[b]
        x, P = np.array(model.x0), 0.3 * np.eye(2)
        innovations = []
        for t in range(sc.first_step, sc.steps + 1):
            if t > sc.first_step:
                F = np.array([[1.0, 0.2], [-0.2 * np.cos(x[0]), 0.9]])
                x, P = np.array(_pendulum(x, u[t - 1], np)), F @ P @ F.T + Q
            x, P, innov = _kalman_correct(x, P, y_hat[t], H, x[0], 1e-2)
            innovations.append(innov)
        np.testing.assert_allclose(recorded[b, sc.first_step:], innovations, rtol=0, atol=1e-12)
        assert abs(innovations[0]) > 0.1  # started from a wrong state: the filter has work to do
