"""What a data-driven law does at a step whose packet did not arrive.

The paper's laws treat every step alike: under hold-last compensation a lost packet
gives them the last value that arrived again, the estimator (16)–(17) is fed the pair
``(Δŷ(t), Δu(t-1)) ≈ (0, Δu(t-1))`` — "the plant did not respond" — and law (22)
applies the same increment again, step after step: it integrates an error that the
data cannot show changing (see the robustness page for the measured mechanism).

Two options change that, using one more signal, ``h(t)`` (did the packet of time
``t`` arrive; the receiver knows it). Let ``s`` be the last step before ``t`` whose
packet arrived, ``ŷ(s)`` the value received then and ``u(s-1)`` the input before it
(the law remembers both; before any arrival ``ŷ(s)`` is the initial output 0).

``gate_estimator=True``
    At a fresh step (``h(t) = 1``) the estimator (16)–(17) runs with the *gap pair*
    ``Δ̄u(t) = u(t-1) - u(s-1)`` and ``Δ̄ŷ(t) = ŷ(t) - ŷ(s)`` (``Δŷ(t)`` as received
    when ``s = t - 1``): the compact data model over the whole gap,
    ``y(t) - y(s) ≈ φ (u(t-1) - u(s-1))``. At a stale step (``h(t) = 0``) the
    estimate and, with ``Nu > 1``, the AR predictor (18)–(19) keep their state: no
    update, no reset.
``stale="hold"``
    No new input without new data: ``u(t) = u(t-1)`` at a stale step.
``stale="predict"``
    At a stale step law (22) uses the data model's prediction
    ``ỹ(t) = ŷ(s) + φ̂(t) (u(t-1) - u(s-1))`` in place of ``ŷ(t)``: the law accounts
    for the inputs it has applied since the last fresh value.
``stale=None``, ``gate_estimator=False`` (the defaults)
    The paper's law, which does not read arrivals at all.

With several channels the options act per block of the law's layout
(:mod:`.coupling`): a block's step is fresh when every one of its outputs arrived, and
the block remembers its own ``s``. With ``coupling="full"`` (one block) a step is fresh
when all outputs arrived (with ``packets="joint"``: when the step's packet did) and
``φ̂ (u(t-1) - u(s-1))`` is a matrix times a vector; with ``coupling="diagonal"`` each
output-input pair has its own fresh steps, so each loop is the single-channel option.

At a fresh step that follows a fresh step (``s = t - 1``) every option computes
exactly the paper's expressions (the code selects them with ``numpy.where``), so with
every packet arriving the options give the paper's law **bit for bit**. The memory of
``ŷ(s)`` is the law's own, so the options do not depend on the receiver's
compensation (with zero-on-loss the receiver delivers 0 at a stale step, which the
law then never uses).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...errors import ParameterError
from ...rowwise import ordered_sum
from ...validation import check_choice

__all__ = ["STALE_CHOICES", "StaleDataOptions", "LastFresh", "fresh_data_step"]

#: Values of ``stale`` other than ``None`` (the paper's law).
STALE_CHOICES = ("hold", "predict")


@dataclasses.dataclass(frozen=True, kw_only=True)
class StaleDataOptions:
    """What the law does when the packet of time ``t`` did not arrive (see the module docs).

    Parameters
    ----------
    stale : {None, "hold", "predict"}, default None
        The law at a stale step: ``None`` as the paper (integrate on the held value),
        ``"hold"`` keep ``u(t) = u(t-1)``, ``"predict"`` use the data model's prediction
        of the output.
    gate_estimator : bool, default False
        Run the PPD estimator (and the AR predictor) only at fresh steps, on the
        increment over the whole gap.
    """

    stale: str | None = None
    gate_estimator: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.stale is not None:
            check_choice("stale", self.stale, STALE_CHOICES)
        if not isinstance(self.gate_estimator, bool):
            raise ParameterError("gate_estimator", self.gate_estimator, "True or False")

    @property
    def acts_on_stale_data(self) -> bool:
        """True if the law needs the arrival flags (an option is set)."""
        return self.stale is not None or self.gate_estimator


class LastFresh:
    """What the law remembers of the last fresh step ``s``: ``ŷ(s)`` and ``u(s-1)``, per block.

    Parameters
    ----------
    batch : int
        Number of realizations.
    layout : ChannelLayout, optional
        The run's blocks (default: one output and one input). Each block keeps its own
        ``s``: the last step at which every one of its outputs arrived.
    """

    def __init__(self, batch: int, layout=None):
        from .coupling import ChannelLayout

        self.layout = layout = layout or ChannelLayout()
        self.started = False
        block = () if layout.single else (layout.K,)
        self.y = np.zeros((batch, *block, *(() if layout.single else (layout.p,))))  # ŷ(s); 0 before any arrival
        self.u_before = np.zeros((batch, *block, *(() if layout.single else (layout.q,))))  # u(s - 1)

    def start(self, t: int, y_hat: np.ndarray, u: np.ndarray, arrived: np.ndarray) -> None:
        """Find the last fresh step before ``t`` in the histories (the law's first step)."""
        L = self.layout
        past = L.flags(arrived[1:t], history=True)  # (t - 1, B[, K])
        if past.shape[0]:
            seen = past.any(axis=0)
            last = np.where(seen, t - 1 - np.argmax(past[::-1], axis=0), 0)
        else:
            seen = np.zeros(past.shape[1:], dtype=bool)
            last = np.zeros(past.shape[1:], dtype=np.int64)
        index = (lambda i: i[None]) if L.single else (lambda i: i[None, ..., None])
        y_last = np.take_along_axis(L.outputs(y_hat, history=True), index(last), axis=0)[0]
        self.y = np.where(L.per_block(seen), y_last, 0.0)
        self.u_before = np.take_along_axis(L.inputs(u, history=True), index(np.maximum(last - 1, 0)), axis=0)[0]
        self.started = True

    def advance(self, fresh: np.ndarray, y_hat_t: np.ndarray, u_prev: np.ndarray) -> None:
        """After step ``t``: where its packets arrived (``fresh``, per block), ``t`` is the
        last fresh step; ``y_hat_t`` and ``u_prev`` are blocks, ``(B, K, p)`` and ``(B, K, q)``."""
        fresh = self.layout.per_block(fresh)
        self.y = np.where(fresh, y_hat_t, self.y)
        self.u_before = np.where(fresh, u_prev, self.u_before)


def fresh_data_step(run, t: int, y_hat, dy_hat, u, y_star, arrived) -> np.ndarray:
    """``u(t)`` of a data-driven run under its stale-data options (before saturation).

    ``run`` is a :class:`~toolbox.controllers.mfac.law.DataDrivenRun` whose law has
    :class:`StaleDataOptions`; see the module docs for the expressions. With several
    channels each block of the run's layout has its own fresh steps (all its outputs
    arrived) and its own memory; the expressions are the same with ``φ̂`` a matrix.
    """
    cfg, memory, L, est = run.config, run.last_fresh, run.layout, run.estimator
    if not memory.started:
        memory.start(t, y_hat, u, arrived)
    fresh = L.flags(arrived[t])  # per block
    u_prev = L.inputs(u[t - 1])
    du_gap = u_prev - memory.u_before  # = Δu(t-1) where the previous packet arrived
    if cfg.gate_estimator:
        previous = L.per_block(L.flags(arrived[t - 1]))
        dy_gap = np.where(previous, L.outputs(dy_hat[t]), L.outputs(y_hat[t]) - memory.y)
        est.update(dy_gap, du_gap, where=fresh)
        run.advancing = fresh
    else:
        est.update(L.outputs(dy_hat[t]), L.inputs(u[t - 1] - u[t - 2]))
    run.phi_log[t] = L.matrix(est.phi)
    phi = est.phi
    y_used = L.outputs(y_hat[t])
    if cfg.stale == "predict":
        predicted = phi * du_gap if L.single else ordered_sum(phi[..., j] * du_gap[..., None, j] for j in range(L.q))
        y_used = np.where(L.per_block(fresh), y_used, memory.y + predicted)  # Φ̂ Δ̄u: (B, K, p)
    u_t = u_prev + run._rho_blocks * run.increment(t, phi, y_used, y_star)
    if cfg.stale == "hold":
        u_t = np.where(L.per_block(fresh), u_t, u_prev)
    memory.advance(fresh, L.outputs(y_hat[t]), u_prev)
    return L.plant_inputs(u_t)
