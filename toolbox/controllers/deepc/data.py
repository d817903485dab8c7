"""DeePC's offline data: the experiment, the Hankel matrices, and the reduced formulation.

Time alignment. In the toolbox ``u(t)`` first shows in ``y(t+1)``, and at step ``t``
the controller already has ``y_hat(t)``. So every input is paired with the output one
step later: data sample ``k`` is ``(u_d[k], y_d[k]) = (u(k), y(k+1))``. The map
``u(k) -> y(k+1)`` is an LTI system with direct feed-through (``(A, B, CA, CB + D)``
for a state-space plant), to which Willems' fundamental lemma applies unchanged. Online,
at step ``t``, the same pairing gives ``u_ini = u(t-T_ini) ... u(t-1)``,
``y_ini = y_hat(t-T_ini+1) ... y_hat(t)``, the future ``u(t) ... u(t+N-1)`` and
``y(t+1) ... y(t+N)``: the NMPC's window exactly.

Reduction. With ``w = [u_ini; y_ini + sigma; u; y]`` (``sigma``: the slack on ``y_ini``)
DeePC asks for ``g`` with ``H g = w``. For a given ``w`` the best ``g`` has a closed
form, so ``g`` is eliminated exactly (:func:`reduce_formulation`):

* ``"norm"`` (``lambda_g ||g||^2``): ``min {||g||^2 : H g = w} = ||S_r^-1 U_r^T w||^2``
  on the range of ``H`` (SVD ``H = U S V^T`` at its numerical rank ``r``), and
  ``U_perp^T w = 0`` are hard rows;
* ``"projection"`` (``lambda_g ||(I - Pi) g||^2``, ``Pi`` the projector on the row space
  of ``Z = [U_p; Y_p; U_f]``; Dörfler, Coulson and Markovsky, IEEE TAC 2023): the
  residual of the least-squares predictor ``y - Y_f Z^+ z`` in the metric of
  ``Y_f (I - Pi) Y_f^T`` (zero on exact LTI data).

The hard rows ``E w = 0`` are split by an SVD of their decision-variable part into rows
that involve decision variables (kept, rescaled to orthonormal coefficients) and rows
that involve the data ``(u_ini, y_ini)`` only. The latter hold to rounding on exact
data; handed to a solver they are the redundant, rank-deficient rows that make the
literal problem degenerate. They are dropped from the QP; their residual is recorded
per step (``deepc_consistency``).
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np

from ...errors import ParameterError
from ...plants.base import Plant, initial_row, start_plant
from ...registry import register
from ...validation import check_choice, check_int, check_memory, check_real, set_field

__all__ = ["SIGNALS", "OfflineData", "Experiment", "RecordedData", "hankel", "persistency_of_excitation",
           "HankelData", "Reduced", "reduce_formulation"]

#: Input signals an :class:`Experiment` can apply.
SIGNALS = ("prbs", "uniform", "gaussian")


class OfflineData:
    """Base of DeePC's data sources (registry slot ``"data"``): :meth:`samples` gives ``(u_d, y_d)``."""

    registry_slot: ClassVar[str] = "data"

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """``(u_d, y_d)`` with ``y_d[k]`` the output that ``u_d[k]`` produced (one step later)."""
        raise NotImplementedError


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class Experiment(OfflineData):
    """An open-loop experiment on a plant: the input, its length and seed, as plain data.

    Parameters
    ----------
    plant : Plant
        The plant the data come from (normally the scenario's own: :meth:`from_scenario`).
    signal : {"prbs", "uniform", "gaussian"}, default "prbs"
        ``"prbs"``: ``offset ± amplitude``, each level held ``hold`` samples, the signs
        fair coin flips; ``"uniform"``: i.i.d. ``U(offset - amplitude, offset + amplitude)``;
        ``"gaussian"``: i.i.d. ``N(offset, amplitude^2)``.
    length : int, default 400
        ``T_d``, the number of samples ``(u(k), y(k+1))``.
    amplitude : float, default 1.0
        Size of the input, > 0.
    offset : float, default 0.0
        Mean of the input.
    hold : int, default 1
        Samples each PRBS level is held, >= 1.
    seed : int, default 0
        Seed of the input (and of the measurement noise), >= 0; its own stream, independent
        of every simulation seed.
    noise_std : float, default 0.0
        Standard deviation of white Gaussian noise added to the recorded outputs, >= 0.
    t0 : int, default 1
        Time of the first input (for time-varying plants such as the paper's, whose regime
        depends on ``t``); the histories before it are the plant's initial output and
        input, as a simulation starts them.
    """

    plant: Plant
    signal: str = "prbs"
    length: int = 400
    amplitude: float = 1.0
    offset: float = 0.0
    hold: int = 1
    seed: int = 0
    noise_std: float = 0.0
    t0: int = 1

    def __post_init__(self):
        if not isinstance(self.plant, Plant):
            raise ParameterError("data.plant", self.plant, "a toolbox.plants.Plant")
        set_field(self, "signal", check_choice("data.signal", self.signal, SIGNALS))
        set_field(self, "length", check_int("data.length", self.length, low=2))
        set_field(self, "amplitude", check_real("data.amplitude", self.amplitude, low=0.0, low_open=True))
        set_field(self, "offset", check_real("data.offset", self.offset))
        set_field(self, "hold", check_int("data.hold", self.hold, low=1))
        set_field(self, "seed", check_int("data.seed", self.seed, low=0))
        set_field(self, "noise_std", check_real("data.noise_std", self.noise_std, low=0.0))
        set_field(self, "t0", check_int("data.t0", self.t0, low=1))
        # The run holds u and y from time 0 to t0 + length, the input signal and the paired copies.
        n, t0 = self.length, self.t0
        name, value = ("data.t0", t0) if t0 > n else ("data.length", n)
        check_memory(name, value, 8 * (2 * (t0 + n + 1) + 5 * n), f"an experiment of {n} samples from t0 = {t0}",
                     "data.length" if name == "data.length" else "data.t0")

    @classmethod
    def from_scenario(cls, scenario: Any, **keywords: Any) -> Experiment:
        """An experiment on ``scenario.plant`` (the other fields from ``keywords``)."""
        return cls(plant=scenario.plant, **keywords)

    def input_signal(self) -> np.ndarray:
        """The ``length`` inputs ``u(t0) ... u(t0 + length - 1)``: shape ``(length,)`` for a
        single-input plant, ``(length, nu)`` for a plant of ``nu`` inputs (each input its own
        draws, from one stream filled time-major)."""
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(0,)))
        n, nu = self.length, self.plant.nu
        # with one input the shape (n,) draws what (n, 1) would, in the same order
        shape = (lambda k: (k,)) if nu == 1 else (lambda k: (k, nu))
        if self.signal == "prbs":
            base = np.repeat(rng.choice((-1.0, 1.0), size=shape(-(-n // self.hold))), self.hold, axis=0)[:n]
        elif self.signal == "uniform":
            base = rng.uniform(-1.0, 1.0, size=shape(n))
        else:
            base = rng.standard_normal(shape(n))
        return self.offset + self.amplitude * base

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Run the experiment: ``u_d[k] = u(t0 + k)``, ``y_d[k] = y(t0 + k + 1)``; 1-D for a
        single-input single-output plant, else ``(length, nu)`` and ``(length, ny)``."""
        n, t0 = self.length, self.t0
        ny, nu = self.plant.ny, self.plant.nu
        multi = (ny, nu) != (1, 1)
        # a plant of several channels steps on (time, batch, channel) histories, a SISO one on (time, batch)
        u = np.zeros((t0 + n + 1, 1, nu) if multi else (t0 + n + 1, 1))
        y = np.zeros((t0 + n + 1, 1, ny) if multi else (t0 + n + 1, 1))
        run = start_plant(self.plant, 1)
        # the histories before the first input as the simulation loop starts them: the
        # plant's initial output, and its initial input before t0
        y[: t0 + 1] = initial_row(run.initial_output(t0), y.shape[1:])
        u[:t0] = initial_row(self.plant.initial_input, u.shape[1:], "plant.initial_input")
        u[t0 : t0 + n, 0] = self.input_signal().reshape(n, nu) if multi else self.input_signal()
        views = (y, u) if multi or not getattr(run, "channel_axis", False) else (y[..., None], u[..., None])
        with np.errstate(all="ignore"):
            for t in range(t0, t0 + n):
                y[t + 1] = np.reshape(run.step(t, *views), y.shape[1:])
        u_d, y_d = u[t0 : t0 + n, 0].copy(), y[t0 + 1 : t0 + n + 1, 0].copy()
        if self.noise_std > 0:
            rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(1,)))
            y_d += self.noise_std * rng.standard_normal(y_d.shape)
        if not np.all(np.isfinite(y_d)):
            raise ParameterError("data", self, "an experiment whose outputs stay finite")
        return u_d, y_d


@register
@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class RecordedData(OfflineData):
    """Data recorded elsewhere, already paired as :meth:`Experiment.samples` pairs them.

    Parameters
    ----------
    u : array_like
        ``u_d[k] = u(k)``, finite: 1-D for one input, ``(T, nu)`` for ``nu`` inputs.
    y : array_like
        ``y_d[k] = y(k + 1)``, the output that ``u_d[k]`` produced: 1-D for one output,
        ``(T, ny)`` for ``ny`` outputs; as many samples ``T`` as ``u``.
    """

    u: Any
    y: Any

    def __post_init__(self):
        arrays = []
        for name in ("u", "y"):
            try:
                arr = np.array(getattr(self, name), dtype=float)
            except (TypeError, ValueError):
                raise ParameterError(f"data.{name}", getattr(self, name), "an array of numbers, shape (T,) or "
                                                                         "(T, channels)") from None
            if arr.ndim > 2 or (arr.ndim == 2 and arr.shape[1] < 1):
                raise ParameterError(f"data.{name}", f"shape {arr.shape}", "shape (T,) or (T, channels): one row "
                                                                          "per sample, one column per channel")
            if arr.ndim == 2 and arr.shape[1] == 1:
                arr = arr[:, 0]  # one channel: the single-channel form
            if arr.ndim < 2:
                arr = arr.reshape(-1)
            if arr.shape[0] < 2 or not np.all(np.isfinite(arr)):
                raise ParameterError(f"data.{name}", f"{arr.shape[0]} samples", "at least 2 samples of finite values")
            arr.setflags(write=False)
            set_field(self, name, arr)
            arrays.append(arr)
        if arrays[0].shape[0] != arrays[1].shape[0]:
            raise ParameterError("data.y", f"{arrays[1].shape[0]} samples", f"as many as u ({arrays[0].shape[0]})")

    @property
    def channels(self) -> tuple[int, int]:
        """``(ny, nu)``: the data's output and input channels."""
        return _columns(self.y), _columns(self.u)

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        return self.u.copy(), self.y.copy()

    def __eq__(self, other):
        return isinstance(other, RecordedData) and np.array_equal(self.u, other.u) and np.array_equal(self.y, other.y)

    __hash__ = None


def _columns(x: np.ndarray) -> int:
    """Channels of a data array: 1 for a 1-D one, else its columns."""
    return 1 if np.ndim(x) < 2 else int(np.shape(x)[1])


def hankel(x: np.ndarray, depth: int) -> np.ndarray:
    """Block-Hankel matrix of depth ``depth``: block row ``i``, column ``j`` is ``x[i + j]``.

    ``x`` of shape ``(T,)`` gives ``H[i, j] = x[i + j]``, shape ``(depth, T - depth + 1)``;
    ``x`` of shape ``(T, n)`` (``n`` channels) gives ``H[i n + c, j] = x[i + j, c]``, shape
    ``(depth n, T - depth + 1)``: the channels of one sample are consecutive rows.
    """
    x = np.asarray(x, dtype=float)
    x = x.reshape(-1, 1) if x.ndim < 2 else x
    T, n = x.shape
    if depth < 1 or T - depth + 1 < 1:
        raise ParameterError("depth", depth, f"1 <= depth <= len(x) = {T}")
    # (cols, n, depth) -> (depth, n, cols): a copy of the same numbers, in block rows
    return np.lib.stride_tricks.sliding_window_view(x, depth, axis=0).transpose(2, 1, 0).reshape(depth * n, -1)


def persistency_of_excitation(u_d: np.ndarray, order: int, rtol: float = 1e-10) -> tuple[int, bool]:
    """``(rank, ok)``: the numerical rank of ``hankel(u_d, order)`` and whether it is full
    (``order`` times the inputs).

    Willems' lemma needs order ``T_ini + N + n`` for a plant of order ``n``; a rank
    below ``order nu`` (or fewer than ``(nu + 1) order - 1`` samples) means it is not met.
    """
    u_d = np.asarray(u_d, dtype=float)
    nu = _columns(u_d)
    if u_d.shape[0] - order + 1 < order * nu:
        return 0, False
    s = np.linalg.svd(hankel(u_d, order), compute_uv=False)
    rank = int(np.sum(s > rtol * s[0])) if s[0] > 0 else 0
    return rank, rank == order * nu


@dataclasses.dataclass(frozen=True, eq=False)
class HankelData:
    """Block-Hankel data of one record, rows ``[U_p; Y_p; U_f; Y_f]`` (``L = T_ini + N`` deep).

    Attributes
    ----------
    H : ndarray, shape ((nu + ny) L, T_d - L + 1)
        Column ``j``: ``[u_d[j : j+T_ini]; y_d[j : j+T_ini]; u_d[j+T_ini : j+L]; y_d[j+T_ini : j+L]]``,
        each block time-major (the channels of one sample consecutive; :func:`hankel`).
    T_ini, N : int
    nu, ny : int
        The data's input and output channels (1 and 1 for a SISO record).
    """

    H: np.ndarray
    T_ini: int
    N: int
    nu: int = 1
    ny: int = 1

    @classmethod
    def from_data(cls, u_d, y_d, T_ini: int, N: int) -> HankelData:
        """Build from paired data; needs at least ``(nu + ny) L`` columns
        (``(nu + ny + 1) L - 1`` samples)."""
        u_d, y_d = np.asarray(u_d, dtype=float), np.asarray(y_d, dtype=float)
        nu, ny = _columns(u_d), _columns(y_d)
        L = T_ini + N
        need = (nu + ny) * L
        if u_d.shape[0] - L + 1 < need:
            raise ParameterError("data", f"{u_d.shape[0]} samples", f"at least ({nu + ny} + 1) (T_ini + N) - 1 = "
                                                                     f"{need + L - 1}")
        Hu, Hy = hankel(u_d, L), hankel(y_d, L)
        pu, py = T_ini * nu, T_ini * ny
        return cls(np.vstack([Hu[:pu], Hy[:py], Hu[pu:], Hy[py:]]), T_ini, N, nu, ny)

    @property
    def L(self) -> int:
        """``T_ini + N``."""
        return self.T_ini + self.N


@dataclasses.dataclass(frozen=True, eq=False)
class Reduced:
    """The DeePC problem of one realization with ``g`` eliminated.

    Decision variables ``x = [sigma (n_sigma), u (N nu), y (N ny)]``; per-step parameters
    ``theta = [u_ini (T_ini nu), y_ini (T_ini ny), y* (N ny), u(t-1) (nu)]``, every block
    time-major (the channels of one sample consecutive). Hard rows
    ``A_x x + A_theta theta = 0`` (orthonormal ``A_x``); regularizer residual
    ``R_x x + R_theta theta`` (``None`` if there is none); ``consistency @ theta``: the
    dropped, variable-free rows. ``rank``: the numerical rank used; ``nu``, ``ny``: the
    input and output channels.
    """

    T_ini: int
    N: int
    n_sigma: int
    A_x: np.ndarray
    A_theta: np.ndarray
    R_x: np.ndarray | None
    R_theta: np.ndarray | None
    consistency: np.ndarray
    rank: int
    nu: int = 1
    ny: int = 1

    @property
    def n_x(self) -> int:
        """Number of decision variables."""
        return self.n_sigma + self.N * (self.nu + self.ny)

    @property
    def n_theta(self) -> int:
        """Length of the per-step parameter."""
        return self.T_ini * (self.nu + self.ny) + self.N * self.ny + self.nu

    def slices(self) -> dict[str, Any]:
        """Where each block sits: ``sigma``, ``u``, ``y`` in ``x``; ``u_ini``, ``y_ini``, ``ref`` in
        ``theta``, and ``u_prev``, the index of ``u(t-1)``'s first channel (its ``nu`` channels follow)."""
        s, N, T, nu, ny = self.n_sigma, self.N, self.T_ini, self.nu, self.ny
        pu, py = T * nu, T * ny
        return {"sigma": slice(0, s), "u": slice(s, s + N * nu), "y": slice(s + N * nu, s + N * (nu + ny)),
                "u_ini": slice(0, pu), "y_ini": slice(pu, pu + py), "ref": slice(pu + py, pu + py + N * ny),
                "u_prev": pu + py + N * ny}


def _selection(T_ini: int, N: int, slack: bool, nu: int = 1, ny: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``S_x, S_theta`` with ``w = S_x x + S_theta theta``."""
    pu, py, fu, fy = T_ini * nu, T_ini * ny, N * nu, N * ny
    n_sig = py if slack else 0
    rows = pu + py + fu + fy
    S_x = np.zeros((rows, n_sig + fu + fy))
    S_t = np.zeros((rows, pu + py + fy + nu))
    S_t[: pu + py, : pu + py] = np.eye(pu + py)
    if slack:
        S_x[pu : pu + py, :n_sig] = np.eye(py)
    S_x[pu + py :, n_sig:] = np.eye(fu + fy)
    return S_x, S_t


def reduce_formulation(data: HankelData, *, regularizer: str = "norm", slack: bool = False, rank: int | None = None,
                       rank_tol: float = 1e-10, row_tol: float = 1e-10) -> Reduced:
    """Eliminate ``g`` and the redundant equality rows (see the module docs).

    Parameters
    ----------
    data : HankelData
    regularizer : {"norm", "projection"}
        What ``lambda_g`` weighs: ``||g||^2`` or ``||(I - Pi) g||^2``.
    slack : bool
        Whether ``y_ini`` gets a slack ``sigma``.
    rank : int, optional
        Truncate ``H`` (norm) or ``Z`` (projection) to this rank, at most the numerical
        rank; default the numerical rank.
    rank_tol : float
        Relative threshold of the numerical rank.
    row_tol : float
        Hard rows whose decision-variable part has a singular value below this are dropped.
    """
    check_choice("regularizer", regularizer, ("norm", "projection"))
    T_ini, N, nu, ny = data.T_ini, data.N, data.nu, data.ny
    H = data.H
    S_x, S_t = _selection(T_ini, N, slack, nu, ny)

    def numerical_rank(s):
        found = int(np.sum(s > rank_tol * s[0])) if s.size and s[0] > 0 else 0
        if rank is not None and rank > found:
            raise ParameterError("rank", rank, f"at most the data matrix's numerical rank {found} (a truncation)")
        return found if rank is None else int(rank)

    if regularizer == "norm":
        U, s, _ = np.linalg.svd(H, full_matrices=True)
        r = numerical_rank(s)
        R = (U[:, :r] / s[:r]).T  # ||R w|| = ||H^+ w|| on range(H)
        E = U[:, r:].T  # H g = w is solvable iff E w = 0
    else:
        nz = T_ini * (nu + ny) + N * nu  # the rows of [U_p; Y_p; U_f]
        Z, Yf = H[:nz], H[nz:]
        Uz, sz, Vzt = np.linalg.svd(Z, full_matrices=True)
        r = numerical_rank(sz)
        Vr = Vzt[:r].T
        Phi = Yf @ Vr @ (Uz[:, :r] / sz[:r]).T  # the least-squares predictor Y_f Z^+
        # Y_f (I - Pi) = W Gamma Q^T. Formed as a difference of matrices, not of Gram matrices: on exact data it
        # vanishes, and Y_f Y_f^T - (Y_f V)(Y_f V)^T would leave rounding of the order eps |Y_f|^2, which the rank
        # test below would take for rows of the regularizer instead of hard rows.
        W, gam, _ = np.linalg.svd(Yf - (Yf @ Vr) @ Vr.T, full_matrices=True)
        rg = int(np.sum(gam > rank_tol * sz[0])) if sz.size and sz[0] > 0 else 0
        residual = np.hstack([-Phi, np.eye(N * ny)])  # y - Phi z as a map of w = [z; y]
        R = (W[:, :rg] / gam[:rg]).T @ residual
        E = np.vstack([np.hstack([Uz[:, r:].T, np.zeros((nz - r, N * ny))]), W[:, rg:].T @ residual])
    Ex, Et = E @ S_x, E @ S_t
    if Ex.shape[0]:
        P, lam, Qt = np.linalg.svd(Ex, full_matrices=True)
        k = int(np.sum(lam > row_tol))
        A_x, A_t, consistency = Qt[:k], (P[:, :k] / lam[:k]).T @ Et, P[:, k:].T @ Et
    else:
        A_x, A_t, consistency = np.zeros((0, S_x.shape[1])), np.zeros((0, S_t.shape[1])), np.zeros((0, S_t.shape[1]))
    R_x, R_t = (R @ S_x, R @ S_t) if R.shape[0] else (None, None)
    return Reduced(T_ini, N, T_ini * ny if slack else 0, A_x, A_t, R_x, R_t, consistency, r, nu, ny)
