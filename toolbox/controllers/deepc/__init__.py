"""Data-enabled predictive control (DeePC).

* :mod:`.data` — offline data (an experiment or recorded signals), Hankel matrices, the
  reduced formulation;
* :mod:`.qp` — the batched cvxpy problem;
* :mod:`.law` — the DeePC law and its run.
"""
