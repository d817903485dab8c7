"""The classic baselines through python-control: PID and LQI, and the LTI helpers
(identification, linearization, state-space forms) they are designed on."""
