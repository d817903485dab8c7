"""Model-based NMPC in CasADi.

* :mod:`.law` — the NMPC law and its parameters;
* :mod:`.models`, :mod:`.statespace` — prediction models (input/output histories,
  LTI systems, state-space models with an EKF);
* :mod:`.problem` — the NLP: variables, constraints, cost;
* :mod:`.solver` — the solvers (IPOPT, SQP, RTI) and how their statistics are read;
* :mod:`.run` — the batched closed-loop run, warm starts and fallbacks.
"""
