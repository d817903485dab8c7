"""A reference for DeePC's equivalence test: linear MPC that knows the plant's exact model.

Same cost, horizon, bounds and information as DeePC with ``lambda_g = lambda_y = 0``:
``min q sum (y* - y)^2 + w sum (Δu)^2`` subject to the model of
:class:`toolbox.plants.ControlSystemPlant` (``x(t+1) = A x(t) + B u(t)``,
``y(t+1) = C x(t+1) + D u(t)``) and the bounds. The state is not measured: it is
rebuilt exactly (noise-free data) from the window DeePC sees, ``u(t-T_ini) ... u(t-1)``
and ``y_hat(t-T_ini+1) ... y_hat(t)``, by least squares on the observability matrix.
The condensed QP is solved by an active-set method (DAQP through CasADi's ``conic``),
independent of the interior-point solver DeePC uses, and exact at the vertex.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from toolbox.controllers import Law, LawRun
from toolbox.controllers.classic.lti import state_space


def window_observer(A, B, C, D, T_ini):
    """``(K_u, K_y)`` with ``x(t) = K_u u_ini + K_y y_ini`` for data of the model."""
    n = A.shape[0]
    b, c, d = B[:, 0], C[0], float(D[0, 0])
    powers = [np.eye(n)]
    for _ in range(T_ini):
        powers.append(powers[-1] @ A)
    obs = np.array([c @ powers[j] for j in range(1, T_ini + 1)])  # y(s+j) = C A^j x(s) + ..., j = 1 .. T_ini
    Tm = np.zeros((T_ini, T_ini))
    for j in range(1, T_ini + 1):
        for i in range(j):
            Tm[j - 1, i] = c @ powers[j - 1 - i] @ b
        Tm[j - 1, j - 1] += d
    reach = np.column_stack([powers[T_ini - 1 - i] @ b for i in range(T_ini)])
    K_y = powers[T_ini] @ np.linalg.pinv(obs)
    return reach - K_y @ Tm, K_y


def prediction_matrices(A, B, C, D, N):
    """``(F, G)`` with ``[y(t+1) ... y(t+N)] = F x(t) + G [u(t) ... u(t+N-1)]``."""
    n = A.shape[0]
    b, c, d = B[:, 0], C[0], float(D[0, 0])
    F, G, Ak, markov = np.zeros((N, n)), np.zeros((N, N)), np.eye(n), []
    for j in range(N):
        markov.append(c @ Ak @ b)
        Ak = Ak @ A
        F[j] = c @ Ak
    for k in range(N):
        for j in range(k + 1):
            G[k, j] = markov[k - j]
        G[k, k] += d
    return F, G


@dataclasses.dataclass(frozen=True, kw_only=True)
class ExactMPCLaw(Law):
    """Linear MPC with the plant's exact model (a test reference; not registered)."""

    system: Any
    T_ini: int = 4
    N: int = 10
    q: float = 1.0
    w: float = 0.1
    u_min: float = -math.inf
    u_max: float = math.inf
    du_max: float = math.inf

    def __post_init__(self):
        A, B, C, D = state_space(self.system)
        K_u, K_y = window_observer(A, B, C, D, self.T_ini)
        F, G = prediction_matrices(A, B, C, D, self.N)
        Dx = np.eye(self.N) - np.eye(self.N, k=-1)
        H = 2.0 * (self.q * G.T @ G + self.w * Dx.T @ Dx)
        object.__setattr__(self, "_m", dict(K_u=K_u, K_y=K_y, F=F, G=G, H=H, Dx=Dx))

    @property
    def horizon(self):
        return self.N

    def start(self, batch, steps):
        return _ExactMPCRun(self, batch, steps)


class _ExactMPCRun(LawRun):
    def __init__(self, law, batch, steps):
        import casadi

        self.law, self.m = law, law._m
        N = law.N
        a = casadi.DM(self.m["Dx"]).sparsity() if math.isfinite(law.du_max) else casadi.Sparsity(0, N)
        self.solver = casadi.conic("exact_mpc", "daqp", {"h": casadi.DM(self.m["H"]).sparsity(), "a": a},
                                   {"error_on_fail": False})
        self._ku, self._ky = np.arange(-law.T_ini, 0), np.arange(-law.T_ini + 1, 1)
        self.success = np.full((steps + 1, batch), np.nan)

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        import casadi

        law, m, N = self.law, self.m, self.law.N
        u_ini, y_ini = u[np.maximum(t + self._ku, 0)], y_hat[np.maximum(t + self._ky, 0)]
        ref = y_star[t + 1 : t + N + 1]
        out = np.array(u[t - 1], dtype=float)
        for b in range(out.size):
            x = m["K_u"] @ u_ini[:, b] + m["K_y"] @ y_ini[:, b]
            u_prev = out[b]
            f = -2.0 * law.q * m["G"].T @ (ref - m["F"] @ x)
            f[0] -= 2.0 * law.w * u_prev
            args = dict(h=casadi.DM(m["H"]), g=casadi.DM(f), lbx=np.full(N, law.u_min), ubx=np.full(N, law.u_max))
            if math.isfinite(law.du_max):
                lba, uba = np.full(N, -law.du_max), np.full(N, law.du_max)
                lba[0] += u_prev
                uba[0] += u_prev
                args |= dict(a=casadi.DM(m["Dx"]), lba=lba, uba=uba)
            sol = self.solver(**args)
            ok = bool(self.solver.stats().get("success", False))
            self.success[t, b] = float(ok)
            if ok:
                out[b] = float(np.asarray(sol["x"]).reshape(-1)[0])
        return out

    def signals(self):
        return {"mpc_success": self.success}
