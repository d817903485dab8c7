"""Data-enabled predictive control (DeePC).

* :mod:`.data` — offline data (an experiment or recorded signals), Hankel matrices, the
  reduced formulation;
* :mod:`.qp` — the QP: factored once and solved exactly (DAQP), or one cvxpy problem for the batch;
* :mod:`.law` — the DeePC law and its run.
"""
