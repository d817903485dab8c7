"""A coupled two-input two-output LTI plant, and linear MPC that knows its exact model.

The plant follows :class:`toolbox.plants.ControlSystemPlant`'s timing (``x(t+1) = A x(t)
+ B u(t)``, ``y(t+1) = C x(t+1) + D u(t)``) with channel-last histories. The MPC is the
reference of DeePC's and NMPC's channel tests: the same cost (output weights ``q`` and
input-move weights ``w``: numbers, one per channel or matrices), horizon, bounds and information as DeePC with
``lambda_g = lambda_y = 0``. The state is not measured: it is rebuilt exactly
(noise-free data) from the window DeePC sees by least squares on the observability
matrix. The condensed QP is solved by DAQP through CasADi's ``conic``, exact at the
vertex. Every plan is time-major: the channels of one stage consecutive.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from toolbox.controllers import Law, LawRun
from toolbox.plants import Plant, PlantRun
from toolbox.rowwise import rows_times

#: Two coupled second-order loops (poles 0.9, 0.7, 0.8 +- 0.2j), each input driving both outputs.
A2 = ((0.9, 0.0, 0.0, 0.0), (0.0, 0.7, 0.0, 0.0), (0.0, 0.0, 0.8, 0.2), (0.0, 0.0, -0.2, 0.8))
B2 = ((1.0, 0.0), (0.0, 1.0), (0.3, 0.0), (0.0, 0.5))
C2 = ((0.2, 0.1, 0.3, 0.0), (0.05, 0.3, 0.0, 0.2))
D2 = ((0.0, 0.0), (0.1, 0.0))


@dataclasses.dataclass(frozen=True)
class MIMOPlant(Plant):
    """``x(t+1) = A x(t) + B u(t)``, ``y(t+1) = C x(t+1) + D u(t)``, from ``x = 0``."""

    A: Any = A2
    B: Any = B2
    C: Any = C2
    D: Any = D2

    @property
    def matrices(self):
        return tuple(np.asarray(m, dtype=float) for m in (self.A, self.B, self.C, self.D))

    @property
    def ny(self) -> int:
        return len(self.C)

    @property
    def nu(self) -> int:
        return len(self.B[0])

    def start(self, batch: int) -> PlantRun:
        return _MIMORun(*self.matrices, batch)


class _MIMORun(PlantRun):
    channel_axis = True

    def __init__(self, A, B, C, D, batch):
        self.A, self.B, self.C, self.D = A, B, C, D
        self.x = np.zeros((batch, A.shape[0]))

    def step(self, t, y, u):
        # row-wise products: a realization's numbers do not depend on its batch
        self.x = rows_times(self.x, self.A.T) + rows_times(u[t], self.B.T)
        return rows_times(self.x, self.C.T) + rows_times(u[t], self.D.T)


def lti_transition(x, u, xp):
    """The plant's state, then the last input (for its direct feed-through): a state-space model's ``f``."""
    A, B = np.asarray(A2), np.asarray(B2)
    return [sum(A[i, j] * x[j] for j in range(4)) + B[i, 0] * u[0] + B[i, 1] * u[1] for i in range(4)] + [u[0], u[1]]


def lti_output(x, xp):
    """``y = C x + D u(t-1)`` of the augmented state: the model's ``g``."""
    C, D = np.asarray(C2), np.asarray(D2)
    return [sum(C[r, j] * x[j] for j in range(4)) + D[r, 0] * x[4] + D[r, 1] * x[5] for r in range(2)]


def state_space_model(**kw):
    """NMPC's linear state-space model of :class:`MIMOPlant` (default matrices), its state estimated by the EKF."""
    from toolbox.controllers.nmpc.statespace import StateSpaceModel

    return StateSpaceModel(transition=lti_transition, output=lti_output, nx=6, n_inputs=2, n_outputs=2,
                           **({"process_noise": 1e-6, "measurement_noise": 1e-4} | kw))


def prediction_matrices(A, B, C, D, N):
    """``(F, G)`` with ``[y(t+1); ...; y(t+N)] = F x(t) + G [u(t); ...; u(t+N-1)]`` (time-major)."""
    ny, nu, n = C.shape[0], B.shape[1], A.shape[0]
    F, G = np.zeros((N * ny, n)), np.zeros((N * ny, N * nu))
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(powers[-1] @ A)
    for k in range(1, N + 1):
        F[(k - 1) * ny : k * ny] = C @ powers[k]
        for j in range(k):
            G[(k - 1) * ny : k * ny, j * nu : (j + 1) * nu] = C @ powers[k - 1 - j] @ B
        G[(k - 1) * ny : k * ny, (k - 1) * nu : k * nu] += D
    return F, G


def window_observer(A, B, C, D, T_ini):
    """``(K_u, K_y)`` with ``x(t) = K_u u_ini + K_y y_ini`` for data of the model."""
    obs, Tm = prediction_matrices(A, B, C, D, T_ini)  # y_ini = obs x(t - T_ini) + Tm u_ini
    reach = np.hstack([np.linalg.matrix_power(A, T_ini - 1 - i) @ B for i in range(T_ini)])
    K_y = np.linalg.matrix_power(A, T_ini) @ np.linalg.pinv(obs)
    return reach - K_y @ Tm, K_y


def _per_channel(value, n):
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()


def _stage_weights(value, n, N):
    """The weight of a time-major plan: a number, one per channel, or an ``n × n`` matrix per stage."""
    value = np.asarray(value, dtype=float)
    return np.kron(np.eye(N), value) if value.ndim == 2 else np.diag(np.tile(_per_channel(value, n), N))


@dataclasses.dataclass(frozen=True, kw_only=True)
class ExactMIMOMPCLaw(Law):
    """Linear MPC with the plant's exact model, several channels (a test reference; not registered)."""

    plant: MIMOPlant = dataclasses.field(default_factory=MIMOPlant)
    T_ini: int = 4
    N: int = 10
    q: Any = 1.0
    w: Any = 0.1
    u_min: Any = -math.inf
    u_max: Any = math.inf
    du_max: Any = math.inf

    def __post_init__(self):
        A, B, C, D = self.plant.matrices
        ny, nu, N = C.shape[0], B.shape[1], self.N
        K_u, K_y = window_observer(A, B, C, D, self.T_ini)
        F, G = prediction_matrices(A, B, C, D, N)
        Dx = np.eye(N * nu) - np.eye(N * nu, k=-nu)
        Q, W = _stage_weights(self.q, ny, N), _stage_weights(self.w, nu, N)
        H = 2.0 * (G.T @ Q @ G + Dx.T @ W @ Dx)
        bounds = {k: np.tile(_per_channel(getattr(self, k), nu), N) for k in ("u_min", "u_max", "du_max")}
        object.__setattr__(self, "_m", dict(K_u=K_u, K_y=K_y, F=F, G=G, H=H, Dx=Dx, Q=Q, W=W, **bounds))

    def check_channels(self, ny, nu):
        pass

    @property
    def horizon(self):
        return self.N

    def start(self, batch, steps, ny=2, nu=2):
        return _ExactRun(self, batch, steps, nu)


class _ExactRun(LawRun):
    channel_axis = True

    def __init__(self, law, batch, steps, nu):
        import casadi

        self.law, self.m, self.nu = law, law._m, nu
        n = law.N * nu
        self.bounded_du = bool(np.isfinite(self.m["du_max"]).any())
        a = casadi.DM(self.m["Dx"]).sparsity() if self.bounded_du else casadi.Sparsity(0, n)
        self.solver = casadi.conic("exact_mpc", "daqp", {"h": casadi.DM(self.m["H"]).sparsity(), "a": a},
                                   {"error_on_fail": False})
        self._ku, self._ky = np.arange(-law.T_ini, 0), np.arange(-law.T_ini + 1, 1)
        self.success = np.full((steps + 1, batch), np.nan)

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        import casadi

        law, m, nu = self.law, self.m, self.nu
        u_ini, y_ini = u[np.maximum(t + self._ku, 0)], y_hat[np.maximum(t + self._ky, 0)]  # (T, B, n)
        ref = y_star[t + 1 : t + law.N + 1].reshape(-1)
        out = np.array(u[t - 1], dtype=float)
        for b in range(out.shape[0]):
            x = m["K_u"] @ u_ini[:, b].reshape(-1) + m["K_y"] @ y_ini[:, b].reshape(-1)
            prev = np.zeros(law.N * nu)
            prev[:nu] = out[b]
            f = -2.0 * m["G"].T @ m["Q"] @ (ref - m["F"] @ x) - 2.0 * m["Dx"].T @ m["W"] @ prev
            args = dict(h=casadi.DM(m["H"]), g=casadi.DM(f), lbx=m["u_min"], ubx=m["u_max"])
            if self.bounded_du:
                args |= dict(a=casadi.DM(m["Dx"]), lba=-m["du_max"] + prev, uba=m["du_max"] + prev)
            sol = self.solver(**args)
            ok = bool(self.solver.stats().get("success", False))
            self.success[t, b] = float(ok)
            if ok:
                out[b] = np.asarray(sol["x"]).reshape(-1)[:nu]
        return out

    def signals(self):
        return {"mpc_success": self.success}
