"""The LTI plant of ``lti.toml`` as an NMPC model: ``y(t+1) = 1.1 y(t) - 0.3 y(t-1) + 0.2 u(t) + 0.1 u(t-1)``.

A study file cannot hold code, so the model function is registered here and named there
(``model = { kind = "FunctionModel", function = "baselines_lti", output_lags = 2, input_lags = 2 }``):

    python -m toolbox run comparisons/baselines/lti.toml --import comparisons/baselines/lti_model.py
"""

import toolbox


@toolbox.register(fingerprint="baselines-lti-1")  # change it whenever the equation changes: the store keys on it
def baselines_lti(y, u, xp):
    """The difference equation of ``(0.2 z + 0.1) / (z^2 - 1.1 z + 0.3)`` (exact: the plant is this system)."""
    return 1.1 * y[0] - 0.3 * y[1] + 0.2 * u[0] + 0.1 * u[1]
