"""Model-based NMPC in CasADi.

* :mod:`.law` — the NMPC law and its parameters;
* :mod:`.models`, :mod:`.statespace` — prediction models (input/output histories,
  LTI systems, state-space models with an EKF);
* :mod:`.collocation` — orthogonal collocation of continuous-time models;
* :mod:`.states` — the state terms' values (bounds, weights, scaling) per state;
* :mod:`.do_mpc_example` — do-mpc's CSTR example set up with this NMPC, full state feedback;
* :mod:`.problem` — the NLP: variables, constraints, cost;
* :mod:`.solver` — the solvers (IPOPT, SQP, RTI) and how their statistics are read;
* :mod:`.run` — the batched closed-loop run, warm starts and fallbacks.
"""
