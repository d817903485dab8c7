"""The MFAC family: one data-driven law and its forms.

* :mod:`.law` — the shared data-driven law (estimator, output limits, the batched run);
* :mod:`.estimation` — the PPD estimator and its reset rules (a number or a pseudo-Jacobian matrix);
* :mod:`.coupling` — how a law groups a plant's channels into blocks;
* :mod:`.stale` — what the law does on steps whose packet was lost;
* :mod:`.compact`, :mod:`.forms` — MFAC in compact, partial and full form;
* :mod:`.prediction`, :mod:`.predictive` — law (22): MFAPC, QDDMFAPC, IMFAPC;
* :mod:`.qp`, :mod:`.qp_batch` — the constrained QP step in place of law (22).
"""
