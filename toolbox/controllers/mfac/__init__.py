"""The MFAC family: one data-driven law and its forms.

* :mod:`.law` — the shared data-driven law (estimator, output limits, the batched run);
* :mod:`.estimation` — the PPD estimator and its reset rule;
* :mod:`.stale` — what the law does on steps whose packet was lost;
* :mod:`.compact`, :mod:`.forms` — MFAC in compact, partial and full form;
* :mod:`.prediction`, :mod:`.predictive` — law (22): MFAPC, QDDMFAPC, IMFAPC;
* :mod:`.qp`, :mod:`.qp_batch` — the constrained QP step in place of law (22).
"""
