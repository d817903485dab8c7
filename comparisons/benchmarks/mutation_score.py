#!/usr/bin/env python3
"""Mutation score of the toolbox's math modules, measured with mutmut 3.

Usage (from any directory; needs a venv with the toolbox's test dependencies and
``mutmut==3.8.*``; do not run it in the project's own venv if that is shared)::

    pip install -e ".[test,mutation]"     # in a venv of its own
    nice -n 19 python comparisons/benchmarks/mutation_score.py
    nice -n 19 python comparisons/benchmarks/mutation_score.py --modules mfapc,attacks
    nice -n 19 python comparisons/benchmarks/mutation_score.py --modules estimation,coding --quick
    python comparisons/benchmarks/mutation_score.py --report-only   # re-read the work dirs

Work dirs go to ``results/mutation/runs/<module>`` and the report to
``results/mutation/`` under the source tree (``results/`` is git-ignored) unless
``--workdir`` / ``--out`` say otherwise; see MUTATION.md beside this script for the
measured scores.

For each target module below the script makes a private copy of ``toolbox/``,
``tests/`` and ``pyproject.toml`` of ``--source`` in ``--workdir/<target>``
(the source tree is never touched), appends a ``[tool.mutmut]`` section that
mutates only that module and collects test coverage only from that module's
test files, runs ``mutmut run --max-children 1`` there, and reads mutmut's
per-file ``.meta`` results. The report (``mutation_report.md`` and
``mutation_report.json`` in ``--out``) gives per module killed / survived /
timeout / explained / other / total and the score, and lists every survivor
with its diff. Survivors listed in the equivalents file (file, line, mutation,
reason) are marked *explained* instead of *surviving*.

Score = (killed + timeout) / (total - explained - skipped).
(A timeout counts as detected, as mutmut and the literature do; the report keeps
the count separate.) ``no tests`` (a mutated function no selected test calls)
counts as a survivor in the score: nothing would notice the change.

mutmut 3 mutates only code inside functions and methods; module-level constants
and class-level dataclass defaults (e.g. ``PAPER_PARAMETERS``, ``PredictiveLaw.N = 5``)
are not mutated, so they are outside this score.

``--quick`` tests only the first 3 mutants of every function (mutmut's
``*__mutmut_[1-3]`` name filter) with the ``quick`` test selection of a target
where it has one: a smoke run of the set-up (minutes), not a score.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import json
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

# =====================================================================================
# TARGETS: module under mutation -> the test files that concern it.
# THIS IS THE ONE TABLE TO EDIT WHEN MODULES MOVE. Paths are relative to the repository root.
#   path      the module to mutate
#   tests     test files (or node ids) whose coverage decides which tests run per mutant
#   deselect  node ids (prefixes) never run (too slow per mutant); said in the report
#   skip      functions ("Class.method" or "function") left out of mutation: the
#             private copy gets mutmut's `# pragma: no mutate block` on their header
#   quick     test selection used with --quick (default: tests)
#   sample    optional mutmut name filter: test only the matching mutants (e.g.
#             "*__mutmut_*[147]": numbers ending in 1, 4 or 7, ~30 % of every function);
#             the report marks the module as sampled. --full ignores it.
# =====================================================================================
HAND = "tests/controllers/mfac/test_hand_worked.py"  # hand-worked steps of (16)-(22), encoder/decoder, hold-last
GOLDEN = "tests/contracts/test_golden.py"  # y, u, phi of the preset runs against the stored fixtures
#: 11 s per run (the paper's two tables over all seeds); the per-run goldens cover the same paths.
GOLDEN_TABLES = "tests/contracts/test_golden.py::test_reproduced_paper_tables_equal_the_golden_tables"
#: The study tests that start real joblib pools and Dask clusters (a worker runs the toolbox it imports, not
#: mutmut's copy of the module, and each takes 6-25 s per mutant).
STUDY_CLUSTERS = [
    "tests/studies/test_backends.py::test_serial_joblib_and_dask_give_identical_rows",
    "tests/studies/test_backends.py::test_dask_worker_killed_mid_study_still_gives_every_row",
    "tests/studies/test_backends.py::test_cli_runs_on_an_existing_dask_scheduler",
]
#: The store tests that run a study in a subprocess (it imports the installed package: it cannot kill a mutant).
STORE_SUBPROCESSES = [
    "tests/studies/test_store.py::test_sigkill_mid_study_then_rerun_gives_the_uninterrupted_table",
    "tests/studies/test_store_faults.py::test_joblib_workers_exit_when_their_parent_is_killed",
]
#: The Hypothesis closed loops of the QP (real cvxpy solves, ~6.5 s each).
QP_CLOSED_LOOP = "tests/controllers/mfac/test_qp.py::test_closed_loop_never_breaks_a_hard_bound"
#: Every NMPC test (about 15 s in all).
NMPC_TESTS = [
    "tests/controllers/nmpc/test_nmpc.py",
    "tests/controllers/nmpc/test_nmpc_fast.py",
    "tests/controllers/nmpc/test_nmpc_outside_bounds.py",
    "tests/controllers/nmpc/test_nmpc_models.py",
    "tests/reference/test_nmpc_reference.py",
    "tests/controllers/nmpc/test_nmpc_bookkeeping.py",
    "tests/controllers/nmpc/test_nmpc_solvers.py",
    "tests/controllers/nmpc/test_nmpc_statespace.py",
    "tests/controllers/nmpc/test_nmpc_model_checks.py",
    "tests/controllers/nmpc/test_nmpc_problem_layout.py",
    "tests/controllers/deepc/test_deepc.py::test_deepc_equals_nmpc_with_the_exact_difference_equation",
]
#: The state terms (per-state bounds, weights, scaling) and full-state plants, for the four NMPC modules they reach:
#: the closed-loop tests, the direct unit tests, and state feedback but its 7 s batch-independence loop.
NMPC_STATE_TERMS = [
    "tests/controllers/nmpc/test_nmpc_state_terms.py",
    "tests/controllers/nmpc/test_nmpc_states_units.py",
    "tests/controllers/nmpc/test_nmpc_state_feedback.py",
    "tests/controllers/nmpc/test_nmpc_state_terms_units.py",
]
NMPC_STATE_TERMS_DESELECT = [
    "tests/controllers/nmpc/test_nmpc_state_feedback.py::"
    "test_a_seeds_closed_loop_with_state_feedback_over_an_attacked_network_does_not_depend_on_its_batch",
]
#: Seeds run together equal seeds run one at a time (every controller kind; ~8 s).
BATCH = "tests/contracts/test_batch_independence.py"
#: PID, LQI and the linear models (with python-control plants), and their iosys forms.
CLASSIC = ["tests/controllers/classic/test_classic.py", "tests/controllers/test_iosys.py",
           "tests/controllers/classic/test_classic_channels.py", "tests/controllers/classic/test_pid_reverse.py",
           "tests/controllers/classic/test_classic_units.py"]
#: DeePC's fast selection: the direct unit tests, and of test_deepc.py / test_deepc_mimo.py all but the closed
#: loops (each 1-12 s under load, and reached by every mutant of data.py, qp.py and law.py).
DEEPC_UNITS = "tests/controllers/deepc/test_deepc_units.py"
DEEPC_FAST = [DEEPC_UNITS, "tests/controllers/deepc/test_deepc.py", "tests/controllers/deepc/test_deepc_mimo.py",
              "tests/controllers/deepc/test_deepc_dense.py"]
DEEPC_FAST_DESELECT = [
    f"tests/controllers/deepc/test_deepc.py::{name}"
    for name in (
        "test_deepc_equals_exact_model_mpc", "test_deepc_equals_nmpc_with_the_exact_difference_equation",
        "test_incremental_deepc_equals_exact_model_mpc",
        "test_projection_regularizer_vanishes_on_exact_data_but_the_norm_does_not",
        "test_misaligned_data_break_the_equivalence", "test_batched_equals_one_problem_per_realization",
        "test_polish_recovers_the_vertex_when_two_bounds_coincide", "test_paper_preset_tracks_both_regimes",
    )
] + [
    f"tests/controllers/deepc/test_deepc_mimo.py::{name}"
    for name in (
        "test_deepc_equals_exact_model_mpc_with_channels", "test_deepc_tracks_steps_on_both_outputs",
        "test_dense_equals_cvxpy_with_channels",
    )
] + [
    f"tests/controllers/deepc/test_deepc_dense.py::{name}"
    for name in (
        "test_dense_equals_cvxpy_in_closed_loop", "test_a_realization_in_a_batch_is_bit_for_bit_the_realization_alone",
        "test_random_problems_are_solved_to_the_optimum",
    )
]
TARGETS: dict[str, dict] = {
    "estimation": dict(  # PPD estimator (16)-(17), AR predictor (18)-(21)
        path="toolbox/controllers/mfac/estimation.py",
        tests=[
            "tests/controllers/mfac/test_estimation.py",
            HAND,
            "tests/controllers/mfac/test_estimator_edges.py",
            "tests/controllers/test_controllers.py",
            GOLDEN,
            "tests/controllers/mfac/test_stale.py",
            "tests/controllers/mfac/test_gated_predictor.py",
            "tests/controllers/mfac/test_dominance_constants.py",  # the dominance reset's constants
            "tests/controllers/mfac/test_estimation_units.py",  # each function directly, blocks and bounds
        ],
        deselect=[GOLDEN_TABLES],
        quick=["tests/controllers/mfac/test_estimation.py", HAND],
    ),
    "predictive": dict(  # the unconstrained step of law (22)
        path="toolbox/controllers/mfac/prediction.py",
        tests=[
            "tests/controllers/mfac/test_estimation.py",
            HAND,
            GOLDEN,
            "tests/controllers/mfac/test_mfac_channels.py",  # the blocks of several channels, lam per input
            "tests/controllers/mfac/test_mfapc_units.py",  # the closed form's shapes and weights, directly
        ],
        deselect=[GOLDEN_TABLES],
        quick=["tests/controllers/mfac/test_estimation.py", HAND],
    ),
    "mfac": dict(  # compact-form MFAC
        path="toolbox/controllers/mfac/compact.py",
        tests=[
            "tests/controllers/test_controllers.py",
            HAND,
            GOLDEN,
            "tests/controllers/test_law_validation.py",
            "tests/reference/test_reference_index.py",
            "tests/controllers/mfac/test_mfac_channels.py",  # several channels, the norm, lam per input
            "tests/controllers/mfac/test_mfapc_units.py",  # squared_norm and the norm's check, directly
        ],
        deselect=[GOLDEN_TABLES],
    ),
    "mfapc": dict(  # law (22) run: window sums, G1, error vector, AR predictor for Nu > 1
        path="toolbox/controllers/mfac/predictive.py",
        tests=[
            "tests/controllers/test_controllers.py",
            "tests/controllers/mfac/test_estimation.py",
            HAND,
            GOLDEN,
            "tests/controllers/test_defaults.py",
            "tests/controllers/mfac/test_gated_predictor.py",
            "tests/controllers/mfac/test_theorem_condition.py",
            "tests/controllers/test_law_validation.py",
            "tests/controllers/mfac/test_mfac_channels.py",  # several channels: the blocks of G1, lam per input
            "tests/controllers/mfac/test_mfapc_units.py",  # the run's numbers per realization, directly
        ],
        deselect=[GOLDEN_TABLES],
    ),
    "datadriven": dict(  # shared parameters, validation, per-step skeleton, saturation
        path="toolbox/controllers/mfac/law.py",
        tests=[
            "tests/controllers/test_controllers.py",
            HAND,
            GOLDEN,
            "tests/controllers/mfac/test_stale.py",
            "tests/controllers/test_law_validation.py",
            "tests/controllers/test_custom_law.py",
            "tests/controllers/mfac/test_rate_bound.py",
            # the per-input limits and the checks shared with the partial and full forms
            "tests/controllers/mfac/test_mfac_channels.py",
            "tests/controllers/mfac/test_forms_input_bounds.py",
            "tests/controllers/mfac/test_dominance_constants.py",
            "tests/controllers/mfac/test_law_units.py",  # each function of law.py directly, whole messages
        ],
        deselect=[GOLDEN_TABLES],
        # No sample: all 275 mutants take 2-5 min (the before run took mutants numbered ...1 or ...5).
    ),
    "receivers": dict(  # compensation (3)/(4) and the three codings
        path="toolbox/network/receivers.py",
        tests=["tests/network/test_receivers.py", HAND, GOLDEN, "tests/controllers/test_defaults.py",
               "tests/network/test_network_units.py"],  # channels, a schedule and a quantizer per realization
        deselect=[GOLDEN_TABLES],
        quick=["tests/network/test_receivers.py"],
    ),
    "coding": dict(  # encoder/decoder (10)-(13) and scaling schedules
        path="toolbox/network/coding.py",
        tests=[
            "tests/network/test_coding.py",
            "tests/network/test_receivers.py",
            HAND,
            "tests/controllers/test_defaults.py",
            "tests/network/test_scaling_validation.py",
        ],
        quick=["tests/network/test_coding.py"],
    ),
    "quantizer": dict(  # UniformQuantizer (9), bits per level
        path="toolbox/network/quantizer.py",
        tests=[
            "tests/network/test_network.py",
            "tests/network/test_coding.py",
            HAND,
            "tests/network/test_quantizer_validation.py",
            "tests/network/test_quantizer_units.py",  # a step per channel, RealizationQuantizer
            "tests/network/test_network_units.py",  # the receiver with a quantizer per realization
        ],
        quick=["tests/network/test_network.py"],
    ),
    "attacks": dict(  # the DoS attack models (arrival masks)
        path="toolbox/network/attacks.py",
        tests=[
            "tests/network/test_network.py",
            "tests/network/test_attack_masks.py",
            "tests/network/test_attack_validation.py",
        ],
        quick=["tests/network/test_attack_masks.py"],
    ),
    "channel": dict(  # Network: attack + quantizer, validated
        path="toolbox/network/channel.py",
        tests=["tests/network/test_network.py", "tests/network/test_receivers.py", "tests/network/test_channel.py",
               "tests/network/test_channel_arrivals.py"],
    ),
    "metrics": dict(  # tracking / constraint metrics, Student-t summary
        path="toolbox/metrics.py",
        tests=["tests/test_results.py", "tests/studies/test_summary.py", "tests/test_metrics_constraints.py",
               "tests/test_metrics_units.py"],  # the metrics of several channels, per-input bounds
        quick=["tests/studies/test_summary.py"],
    ),
    # The optimizer-based modules (after the rewrite: shared records/clip, the QP step and its
    # batched run, NMPC's law / run / problem / solver).
    "optimizer": dict(  # status/fallback codes, SolverRecords, the clip into the feasible interval
        path="toolbox/controllers/solvers.py",
        tests=[
            "tests/controllers/test_solvers.py",
            "tests/controllers/test_solvers_edges.py",
            "tests/controllers/test_solvers_units.py",
            "tests/controllers/mfac/test_qp_stacked.py",  # solve_problem's own tests
            "tests/controllers/mfac/test_qp_batch.py",
            "tests/controllers/mfac/test_rate_bound.py",
            "tests/controllers/mfac/test_qp.py",
        ],
        deselect=[QP_CLOSED_LOOP],
    ),
    "qp": dict(  # the constrained QP step (cvxpy): PredictiveQP, solve_problem, ConstrainedPredictiveLaw
        path="toolbox/controllers/mfac/qp.py",
        tests=[
            "tests/controllers/mfac/test_qp.py",
            "tests/controllers/mfac/test_qp_records.py",
            "tests/controllers/mfac/test_qp_stacked.py",
            "tests/controllers/mfac/test_qp_batch.py",
            "tests/controllers/mfac/test_rate_bound.py",
            "tests/controllers/mfac/test_qp_channels.py",  # several channels
            "tests/controllers/mfac/test_qp_units.py",
        ],
        # Hypothesis closed loops with real cvxpy solves: ~6.5 s each, 26 s per mutant that reaches them.
        deselect=[QP_CLOSED_LOOP],
        # Argument validation is left out (test_qp.py checks its messages; not a closed-loop path).
        skip=["ConstrainedPredictiveLaw.__post_init__"],
        # No sample: all 359 mutants take about 10 min of one core (the first run took a 30 % sample).
    ),
    "qp_batch": dict(  # the stacked QP and the closed-loop run (fallbacks, records)
        path="toolbox/controllers/mfac/qp_batch.py",
        tests=[
            "tests/controllers/mfac/test_qp_batch.py",
            "tests/controllers/mfac/test_qp_records.py",
            "tests/controllers/mfac/test_qp_stacked.py",
            "tests/controllers/mfac/test_qp.py",
            "tests/controllers/mfac/test_rate_bound.py",
            # several channels, and the exact per-realization path the run takes without output bounds
            "tests/controllers/mfac/test_qp_channels.py",
            "tests/controllers/mfac/test_qp_dense_units.py",
            "tests/controllers/mfac/test_qp_batch_units.py",
            "tests/controllers/mfac/test_qp_batch_channels_units.py",  # one step on two inputs, forced failures
            "tests/controllers/mfac/test_qp_units.py",
        ],
        deselect=[QP_CLOSED_LOOP],
        # No sample: all 527 mutants take about 9 min of one core (the first run took a 10 % sample).
    ),
    "qp_dense": dict(  # the constrained step's exact per-realization path
        path="toolbox/controllers/mfac/qp_dense.py",
        # Not test_qp.py: the dense path is the default, so each of its closed loops reaches every mutant
        # (about 30 s per mutant under load); the QPs by hand and against the enumeration stand for them.
        tests=[
            "tests/controllers/mfac/test_qp_dense.py",
            "tests/controllers/mfac/test_qp_dense_units.py",
        ],
        # 4 and 22 s: the enumeration of 3^8 and 3^6 working sets for 60 realizations (the other three
        # shapes, 2 s in all, stay), and the longer of the two loops against the cvxpy step.
        deselect=[
            "tests/controllers/mfac/test_qp_dense.py::test_the_dense_step_is_the_exact_minimiser[4-2-2-2]",
            "tests/controllers/mfac/test_qp_dense.py::test_the_dense_step_is_the_exact_minimiser[5-3-1-1]",
            "tests/controllers/mfac/test_qp_dense.py::test_the_dense_step_matches_the_cvxpy_step_on_a_closed_loops_qps[1]",
        ],
    ),
    # NMPC: every NMPC test file (together about 15 s; the IPOPT paper runs are fast since
    # the SQP rewrite), the user-model tests, the DeePC-against-NMPC equivalence and the
    # independent references of tests/reference/test_nmpc_reference.py.
    "nmpc": dict(  # NMPCLaw: validation, building the solvers, pickling
        path="toolbox/controllers/nmpc/law.py",
        tests=NMPC_TESTS + NMPC_STATE_TERMS + ["tests/controllers/nmpc/test_nmpc_law_units.py",
                                               "tests/controllers/nmpc/test_nmpc_run_units.py"],
        deselect=NMPC_STATE_TERMS_DESELECT,
        skip=["NMPCLaw.__post_init__"],
    ),
    "nmpc_run": dict(  # the NMPC step: parameters, warm start, fallback, clip, records
        path="toolbox/controllers/nmpc/run.py",
        tests=NMPC_TESTS + NMPC_STATE_TERMS + ["tests/controllers/nmpc/test_nmpc_run_units.py"],
        deselect=NMPC_STATE_TERMS_DESELECT,
    ),
    "nmpc_problem": dict(  # the NLP (multiple / single shooting), cold start, shift indices
        path="toolbox/controllers/nmpc/problem.py",
        tests=NMPC_TESTS + NMPC_STATE_TERMS + ["tests/controllers/nmpc/test_nmpc_problem_units.py"],
        deselect=NMPC_STATE_TERMS_DESELECT,
    ),
    "nmpc_solver": dict(  # IPOPT / SQP / RTI solvers, status map, batched solve
        path="toolbox/controllers/nmpc/solver.py",
        # the condensed QP's solvers; the direct unit tests (what each method builds, one RTI step)
        tests=NMPC_TESTS + ["tests/controllers/nmpc/test_nmpc_dense.py",
                            "tests/controllers/nmpc/test_nmpc_solver_units.py"],
    ),
    "nmpc_model": dict(  # history models: the paper plant, user functions, LTI difference equations
        path="toolbox/controllers/nmpc/models.py",
        tests=NMPC_TESTS + ["tests/controllers/nmpc/test_nmpc_models_units.py"],
    ),
    "nmpc_statespace": dict(  # state-space models and their extended Kalman filter
        path="toolbox/controllers/nmpc/statespace.py",
        tests=NMPC_TESTS + NMPC_STATE_TERMS + ["tests/controllers/nmpc/test_nmpc_statespace_units.py"],
        deselect=NMPC_STATE_TERMS_DESELECT,
    ),
    # continuous-time models and the state terms (issue 21): their own test files first
    "nmpc_collocation": dict(  # orthogonal collocation of an ODE over one sample
        path="toolbox/controllers/nmpc/collocation.py",
        tests=[
            "tests/controllers/nmpc/test_nmpc_collocation.py",
            "tests/controllers/nmpc/test_nmpc_collocation_units.py",
        ],
        # 5-7 s each under load: the CSTR collocated against an adaptive integration over 20 samples at three
        # element counts or degrees (the order of the scheme); the coefficients' exactness on polynomials, the
        # equations by hand and NMPC on the collocated CSTR stay.
        deselect=[
            "tests/controllers/nmpc/test_nmpc_collocation.py::test_the_collocated_cstr_converges_at_the_schemes_order",
            "tests/controllers/nmpc/test_nmpc_collocation.py::test_a_higher_degree_is_more_accurate",
        ],
    ),
    "nmpc_states": dict(  # per-state values of the state terms (bounds, weights, scaling)
        path="toolbox/controllers/nmpc/states.py",
        tests=["tests/controllers/nmpc/test_nmpc_state_terms.py", "tests/controllers/nmpc/test_nmpc_states_units.py"],
    ),
    "nmpc_do_mpc_example": dict(  # do-mpc's CSTR example in the toolbox, the full-state plant
        path="toolbox/controllers/nmpc/do_mpc_example.py",
        tests=[
            "tests/controllers/nmpc/test_nmpc_state_feedback.py",
            "tests/controllers/nmpc/test_nmpc_do_mpc_example_units.py",
        ],
    ),
    # ---- the modules added after issue 11 (issue 22 §4) ------------------------------
    "mfac_forms": dict(  # partial- and full-form MFAC (PFDL / FFDL): pseudo-gradient estimator, law
        path="toolbox/controllers/mfac/forms.py",
        tests=[
            "tests/controllers/mfac/test_forms.py",
            "tests/reference/test_reference_forms.py",
            "tests/controllers/test_presets.py",
            "tests/controllers/test_iosys.py",
            BATCH,
            # several channels, per-input bounds, the dominance reset's constants
            "tests/controllers/mfac/test_forms_channels.py",
            "tests/controllers/mfac/test_forms_input_bounds.py",
            "tests/controllers/mfac/test_dominance_constants.py",
            # the run's and the estimator's edges (a law built for them, its estimate and step factors)
            "tests/controllers/mfac/test_form_run_edges.py",
            "tests/controllers/mfac/test_pseudo_gradient_edges.py",
            "tests/controllers/mfac/test_forms_units.py",  # the stacked phi0, phi_reset per channel, whole messages
        ],
    ),
    "stale": dict(  # the stale-data options: gated estimator, hold, predict
        path="toolbox/controllers/mfac/stale.py",
        tests=[
            "tests/controllers/mfac/test_stale.py",
            "tests/controllers/mfac/test_stale_units.py",
            "tests/controllers/mfac/test_mfac_channels.py",
            "tests/controllers/mfac/test_gated_predictor.py",
            "tests/controllers/test_law_validation.py",
            "tests/controllers/test_custom_law.py",
            "tests/controllers/test_controllers.py",
            "tests/controllers/test_iosys.py",  # the memory as the I/O system's state
            HAND,
        ],
    ),
    "pid": dict(  # discrete PID with anti-windup
        path="toolbox/controllers/classic/pid.py",
        tests=CLASSIC,
    ),
    "lqi": dict(  # LQ servo with integral action
        path="toolbox/controllers/classic/lqi.py",
        tests=CLASSIC,
    ),
    "lti": dict(  # linear models shared by the classic and predictive laws
        path="toolbox/controllers/classic/lti.py",
        # Not the DeePC tests that also use these models: 1-3 min per mutant of state_space.
        tests=CLASSIC,
    ),
    "deepc": dict(  # DeePC: the law, its run, the regularized QP per step
        path="toolbox/controllers/deepc/law.py",
        tests=DEEPC_FAST,
        deselect=DEEPC_FAST_DESELECT,
    ),
    "deepc_data": dict(  # Hankel matrices, the excitation check, the data experiment
        path="toolbox/controllers/deepc/data.py",
        # DeePC's unit tests and the data tests of test_deepc.py / test_deepc_mimo.py (every law built reaches
        # Experiment and reduce_formulation: a survivor would cost the whole DeePC selection)
        tests=[DEEPC_UNITS] + [
            f"tests/controllers/deepc/test_deepc.py::{name}"
            for name in (
                "test_hankel_layout", "test_experiment_pairs_u_k_with_y_k_plus_1",
                "test_experiment_is_plain_data_and_deterministic", "test_persistency_of_excitation",
                "test_hankel_rank_is_L_plus_n", "test_reduced_rows_are_the_exact_model", "test_bad_experiments",
                "test_window_and_data_sizes_say_the_cap_or_the_memory",
                "test_a_data_matrix_whose_reduction_would_not_fit_is_refused",
                "test_experiment_starts_from_the_plant_s_initial_output_and_input_as_the_loop_does",
                "test_study_files_name_it_and_it_round_trips",
            )
        ] + [
            f"tests/controllers/deepc/test_deepc_mimo.py::{name}"
            for name in (
                "test_block_hankel_layout_puts_the_channels_of_a_sample_in_consecutive_rows",
                "test_one_channel_of_the_block_hankel_matrix_is_the_scalar_one",
                "test_the_experiment_on_a_plant_of_two_channels_pairs_u_k_with_y_k_plus_1",
                "test_hankel_data_rows_and_rank", "test_data_of_the_wrong_shape_are_refused",
                "test_too_few_samples_for_the_channels_are_refused",
            )
        ],
    ),
    "deepc_qp": dict(  # the DeePC QP (cvxpy / dense)
        path="toolbox/controllers/deepc/qp.py",
        # DeePC's unit tests, the dense path's fast tests and the cvxpy problem's own tests (a survivor costs the
        # tests that reach it: every law built in test_deepc.py reaches dense_applies)
        tests=[DEEPC_UNITS, "tests/controllers/deepc/test_deepc_qp_units.py",
               "tests/controllers/deepc/test_deepc_dense.py"] + [
            f"tests/controllers/deepc/test_deepc.py::{name}"
            for name in (
                "test_records_follow_the_optimizer_conventions",
                "test_a_failed_solve_falls_back_to_the_plan_then_holds",
                "test_the_problem_is_dpp_and_compiled_once",
                "test_the_reduced_problem_matches_the_literal_one_and_solves_where_it_is_degenerate",
            )
        ],
        deselect=DEEPC_FAST_DESELECT,
    ),
    "parametric_qp": dict(  # the dense parametric QP: working-set check, DAQP fallback
        path="toolbox/controllers/parametric_qp.py",
        # a generic module: its own tests, DeePC's unit tests and the dense path's without the closed loops
        tests=["tests/controllers/test_parametric_qp.py", DEEPC_UNITS, "tests/controllers/deepc/test_deepc_dense.py"],
        deselect=DEEPC_FAST_DESELECT,
    ),
    "nmpc_dense": dict(  # NMPC with a linear model as one condensed QP
        path="toolbox/controllers/nmpc/dense.py",
        tests=["tests/controllers/nmpc/test_nmpc_dense.py", "tests/controllers/nmpc/test_nmpc_dense_units.py"]
        + NMPC_TESTS,
    ),
    "rowwise": dict(  # sums in a fixed order, row by row
        path="toolbox/rowwise.py",
        tests=[
            "tests/test_rowwise.py",
            "tests/controllers/mfac/test_forms.py",
            "tests/controllers/classic/test_classic.py",
            BATCH,
        ],
    ),
    "control_system": dict(  # python-control systems as plants (LTI, nonlinear I/O)
        path="toolbox/plants/control_system.py",
        tests=[
            "tests/plants/test_plants.py",
            "tests/plants/test_ode.py",
            "tests/controllers/classic/test_classic.py",
            BATCH,
            "tests/plants/test_control_system.py",
            "tests/controllers/classic/test_classic_channels.py",
            "tests/plants/test_control_system_units.py",
        ],
    ),
    "ode": dict(  # ODE plants integrated by RK4 substeps
        path="toolbox/plants/ode.py",
        tests=["tests/plants/test_ode.py", "tests/plants/test_plants.py", "tests/controllers/nmpc/test_nmpc_models.py",
               "tests/plants/test_ode_failures.py", "tests/plants/test_ode_units.py",
               "tests/plants/test_ode_checks_units.py"],
    ),
    "paired": dict(  # paired differences against a baseline, with intervals
        path="toolbox/studies/paired.py",
        tests=["tests/studies/test_paired.py", "tests/studies/test_compare.py"],
    ),
    "compare": dict(  # toolbox.compare: one scenario, several controllers, common seeds
        path="toolbox/studies/compare.py",
        tests=["tests/studies/test_compare.py", "tests/studies/test_paired.py", "tests/test_results_export.py",
               "tests/studies/test_compare_units.py"],
    ),
    "tables": dict(  # mean ± half-width tables, Markdown / LaTeX
        path="toolbox/studies/tables.py",
        tests=["tests/studies/test_tables.py", "tests/studies/test_tables_units.py", "tests/studies/test_summary.py",
               "tests/studies/test_compare.py"],
    ),
    "fingerprint": dict(  # the configuration's hash
        path="toolbox/fingerprint.py",
        tests=["tests/test_fingerprint.py", "tests/test_fingerprint_units.py", "tests/test_results_io.py"],
    ),
    "checks": dict(  # the contract checks of user laws and plants
        path="toolbox/checks.py",
        tests=["tests/test_checks.py", "tests/test_checks_units.py"],
        # Every shipped law through the check (DeePC, NMPC, the QP: a minute per mutant); the
        # checks' logic is test_checks_units.py's, on parts written for it.
        deselect=["tests/test_checks.py::test_the_shipped_laws_keep_the_contract"],
    ),
    "export": dict(  # Results / Comparison to xarray, pandas, python-control
        path="toolbox/export.py",
        tests=["tests/test_results_export.py", "tests/test_export_units.py"],
    ),
    "progress": dict(  # progress bars and log lines
        path="toolbox/progress.py",
        tests=["tests/test_progress.py", "tests/test_progress_units.py"],
    ),
    "iosys": dict(  # laws as python-control NonlinearIOSystems
        path="toolbox/controllers/iosys.py",
        tests=["tests/controllers/test_iosys.py", "tests/controllers/test_iosys_units.py"],
        # The interconnect closed loops of every law (two minutes per mutant under load); the
        # system's pieces are test_iosys_units.py's, the rest of test_iosys.py stays.
        deselect=["tests/controllers/test_iosys.py::test_interconnect_equals_simulate_to_round_off",
                  "tests/controllers/test_iosys.py::test_on_a_sinusoid_too",
                  "tests/controllers/test_iosys.py::test_the_optimizer_laws_too"],
    ),
    "plotting": dict(  # figures of results and comparisons
        path="toolbox/plotting.py",
        tests=["tests/test_plotting.py", "tests/test_plotting_units.py"],
        # The ten simulated controllers of test_plotting.py's fixture (NMPC, DeePC); the same paths
        # on hand-made results: test_plotting_units.py.
        deselect=["tests/test_plotting.py::test_each_result_knows_its_family",
                  "tests/test_plotting.py::test_many_controllers_are_drawn_one_panel_per_family",
                  "tests/test_plotting.py::test_a_diverging_line_is_marked_off_scale_and_does_not_set_the_axis"],
    ),
    # ---- the rest of the package (see MUTATION.md for which of these are measured) ------
    "package": dict(  # toolbox/__init__.py: the lazy toolbox.compare
        path="toolbox/__init__.py",
        tests=[
            "tests/studies/test_compare.py::test_toolbox_compare_loads_lazily",
            "tests/contracts/test_import_graph.py",
            "tests/test_cli_units.py::test_the_packages_lazy_names_are_the_modules_and_functions_they_stand_for",
        ],
    ),
    "base": dict(  # Controller, Law, LawRun: the law interface, receivers, replace
        path="toolbox/controllers/base.py",
        tests=["tests/controllers/test_controllers.py", "tests/controllers/test_custom_law.py", "tests/test_checks.py",
               "tests/controllers/test_base_units.py"],
        # 3.5-7 s per shipped law (about 50 s): check_law's closed loops of every law, not of base.py's code
        deselect=["tests/test_checks.py::test_the_shipped_laws_keep_the_contract"],
    ),
    "presets": dict(  # named presets and their variants
        path="toolbox/controllers/presets.py",
        tests=[
            "tests/controllers/test_presets.py",
            "tests/controllers/test_controllers.py",
            "tests/test_serialization.py",
            "tests/controllers/test_presets_units.py",
        ],
        # Runs comparisons/baselines/lti.toml, a file the work dir has no copy of (toolbox/ and tests/ only).
        deselect=["tests/test_serialization.py::test_a_study_file_whose_function_lives_in_a_module_says_to_import_it"],
    ),
    "errors": dict(  # the error classes, warn_caller
        path="toolbox/errors.py",
        tests=[
            "tests/test_errors.py",
            "tests/controllers/mfac/test_theorem_condition.py",
            "tests/test_validation_units.py",
        ],
        # They read the frame warn_caller is called from: under mutmut that is its trampoline (see *Tool*).
        deselect=[
            "tests/test_validation_units.py::test_a_warning_is_placed_at_the_line_that_called_into_the_toolbox",
            "tests/test_validation_units.py::test_once_shares_one_registry_and_the_default_uses_the_callers",
            "tests/test_validation_units.py::test_a_warning_from_code_whose_loader_has_no_source_is_shown",
        ],
    ),
    "validation": dict(  # check_real, check_int, check_window, memory checks
        path="toolbox/validation.py",
        tests=[
            "tests/test_validation.py",
            "tests/test_errors.py",
            "tests/controllers/test_law_validation.py",
            "tests/test_validation_units.py",
        ],
    ),
    "random": dict(  # seeds and per-realization streams
        path="toolbox/random.py",
        tests=[
            "tests/network/test_attack_masks.py",
            "tests/network/test_network.py",
            "tests/plants/test_disturbances.py",
            "tests/test_simulate.py",  # simulate's seeds (normalize_seeds)
            "tests/test_simulate_units.py",
        ],
    ),
    "registry": dict(  # kinds by name, registered functions
        path="toolbox/registry.py",
        tests=[
            "tests/test_serialization.py",
            "tests/controllers/test_presets.py",
            "tests/test_fingerprint.py",
            "tests/test_registry_units.py",
        ],
        # Runs comparisons/baselines/lti.toml, a file the work dir has no copy of (toolbox/ and tests/ only).
        deselect=["tests/test_serialization.py::test_a_study_file_whose_function_lives_in_a_module_says_to_import_it"],
    ),
    "serialization": dict(  # to_dict / from_dict, TOML forms
        path="toolbox/serialization.py",
        tests=["tests/test_serialization.py", "tests/test_fingerprint.py", "tests/test_serialization_units.py"],
        # Runs comparisons/baselines/lti.toml, a file the work dir has no copy of (toolbox/ and tests/ only).
        deselect=["tests/test_serialization.py::test_a_study_file_whose_function_lives_in_a_module_says_to_import_it"],
    ),
    "plugins": dict(  # --import of user modules, entry points
        path="toolbox/plugins.py",
        tests=["tests/test_serialization.py", "tests/studies/test_plugin_workers.py", "tests/test_cli_units.py"],
        # Both run files the work dir has no copy of (comparisons/baselines/lti.toml, examples/my_parts.py).
        deselect=[
            "tests/test_serialization.py::test_a_study_file_whose_function_lives_in_a_module_says_to_import_it",
            "tests/studies/test_plugin_workers.py::test_a_study_on_imported_parts_runs_on_joblib_with_the_rows_of_serial",
        ],
    ),
    "simulate": dict(  # the closed loop
        path="toolbox/simulate.py",
        # Not BATCH (a law's seeds against their batch; 25 s and 16 s tests of DeePC and NMPC with
        # channels): the loop's share, a stopped row blanked alike in any batch, is in the unit tests.
        tests=["tests/test_simulate.py", "tests/test_simulate_channels.py", HAND, GOLDEN,
               "tests/test_simulate_units.py"],
        deselect=[GOLDEN_TABLES,
                  "tests/contracts/test_golden.py::test_tolerances_are_tight_enough_to_catch_wrong_math"],
    ),
    "results": dict(  # Results: signals, metrics, views
        path="toolbox/results.py",
        tests=["tests/test_results.py", "tests/test_results_io.py", "tests/test_simulate_channels.py",
               "tests/test_results_units.py"],
    ),
    "results_io": dict(  # Results files
        path="toolbox/results_io.py",
        tests=["tests/test_results_io.py", "tests/test_results.py", "tests/test_results_units.py"],
    ),
    "scenarios": dict(  # Scenario and the paper's scenarios
        path="toolbox/scenarios.py",
        # Not GOLDEN (about 15 s per surviving mutant): the paper preset's fields are checked one by one
        # in the unit tests, its closed loop in test_simulate.py.
        tests=["tests/test_simulate.py", "tests/test_validation.py", "tests/test_scenarios.py",
               "tests/test_simulate_channels.py", "tests/test_scenarios_units.py"],
    ),
    "cli": dict(  # the command line (in-process main())
        path="toolbox/cli.py",
        tests=["tests/test_cli.py", "tests/test_cli_errors.py", "tests/test_cli_units.py"],
        deselect=[
            # A python -m toolbox subprocess imports the installed package, never the mutated copy.
            "tests/test_cli.py::test_cli_run_study_file",
            "tests/test_cli.py::test_cli_progress_to_a_file_is_a_plain_line_per_tenth",
            "tests/test_cli.py::test_cli_progress_on_a_terminal_is_a_tqdm_bar",
            "tests/test_cli_errors.py::test_ctrl_c_is_one_error_line_and_exit_130",
            "tests/test_cli_errors.py::test_a_binary_study_file_in_a_real_process_is_one_line",
            # The paper's reproduction (13-17 s each); test_cli_units.py checks what main() hands it and prints.
            "tests/test_cli.py::test_reproduce_writes_both_tables_and_figures_2_to_10",
            "tests/test_cli.py::test_cli_reproduce_prints_the_tables",
        ],
    ),
    "plant_base": dict(  # Plant, PlantRun
        path="toolbox/plants/base.py",
        tests=["tests/plants/test_plants.py", "tests/test_checks.py", "tests/test_simulate_channels.py",
               "tests/plants/test_plant_units.py"],
    ),
    "benchmark": dict(  # the paper plant, the cubic plant
        path="toolbox/plants/benchmark.py",
        tests=["tests/plants/test_plants.py", HAND, GOLDEN, "tests/plants/test_plant_units.py"],
        deselect=[GOLDEN_TABLES],
    ),
    "disturbances": dict(  # output disturbances
        path="toolbox/plants/disturbances.py",
        tests=["tests/plants/test_disturbances.py", "tests/test_simulate_channels.py",
               "tests/plants/test_plant_units.py"],
    ),
    "references": dict(  # reference signals
        path="toolbox/plants/references.py",
        tests=["tests/plants/test_references.py", "tests/test_simulate_channels.py",
               "tests/plants/test_plant_units.py"],
    ),
    "backends": dict(  # serial / joblib / Dask study backends
        path="toolbox/studies/backends.py",
        tests=["tests/studies/test_backends.py", "tests/studies/test_runner_units.py"],
        # real joblib pools and Dask clusters (25, 16 and 6 s per mutant); the unit tests drive the
        # same code with stand-ins for them
        deselect=STUDY_CLUSTERS,
    ),
    "study_files": dict(  # study TOML files
        path="toolbox/studies/files.py",
        tests=["tests/studies/test_study.py", "tests/studies/test_grid_studies.py",
               "tests/studies/test_study_units.py"],
    ),
    "folders": dict(  # results folders of a study
        path="toolbox/studies/folders.py",
        tests=["tests/studies/test_study.py", "tests/studies/test_store.py", "tests/studies/test_store_units.py"],
        deselect=STORE_SUBPROCESSES,
    ),
    "grid": dict(  # parameter grids of a study
        path="toolbox/studies/grid.py",
        tests=["tests/studies/test_grid_studies.py", "tests/studies/test_grid_units.py"],
    ),
    "paper_study": dict(  # the paper's Section 4 (reproduce paper)
        path="toolbox/studies/paper.py",
        tests=[GOLDEN_TABLES, "tests/studies/test_runner_units.py", "tests/studies/test_paper_study_units.py"],
    ),
    "runner": dict(  # run_study
        path="toolbox/studies/runner.py",
        tests=["tests/studies/test_study.py", "tests/studies/test_grid_studies.py", "tests/studies/test_backends.py",
               "tests/studies/test_runner_units.py"],
        deselect=STUDY_CLUSTERS,
    ),
    "store": dict(  # the results store
        path="toolbox/studies/store.py",
        tests=["tests/studies/test_store.py", "tests/studies/test_store_faults.py",
               "tests/studies/test_store_units.py"],
        deselect=STORE_SUBPROCESSES,
    ),
    "study": dict(  # Study and StudyOutput
        path="toolbox/studies/study.py",
        tests=["tests/studies/test_study.py", "tests/studies/test_grid_studies.py",
               "tests/studies/test_study_units.py"],
    ),
    "sweep_figures": dict(  # figures of parameter sweeps
        path="toolbox/studies/sweep_figures.py",
        tests=["tests/studies/test_sweep_plots.py", "tests/studies/test_grid_units.py",
               "tests/studies/test_sweep_figures_units.py"],
    ),
    # --- added with several channels (MUTATION.md, *The channel modules*) --------------------------------------
    "channels": dict(  # per-channel parameters
        path="toolbox/channels.py",
        tests=["tests/test_channels.py", "tests/test_channels_edges.py", "tests/controllers/mfac/test_mfac_channels.py",
               "tests/controllers/classic/test_classic_channels.py"],
    ),
    "coupling": dict(  # the block layout of a data-driven law's channels
        path="toolbox/controllers/mfac/coupling.py",
        tests=["tests/controllers/mfac/test_mfac_channels.py", "tests/controllers/mfac/test_coupling_layout.py"],
    ),
    "pseudo_gradient": dict(  # the stacked estimator of the forms
        path="toolbox/controllers/mfac/pseudo_gradient.py",
        tests=["tests/controllers/mfac/test_forms_channels.py", "tests/controllers/mfac/test_forms.py",
               "tests/controllers/mfac/test_pseudo_gradient_edges.py",
               "tests/reference/test_reference_forms_mimo.py"],
    ),
    "form_run": dict(  # the forms' run
        path="toolbox/controllers/mfac/form_run.py",
        tests=["tests/controllers/mfac/test_forms_channels.py", "tests/controllers/mfac/test_forms.py",
               "tests/controllers/mfac/test_form_run_edges.py",
               "tests/reference/test_reference_forms_mimo.py", "tests/reference/test_reference_forms.py",
               "tests/controllers/mfac/test_forms_input_bounds.py"],  # the clip per input
    ),
    "qp_bounds": dict(  # the constrained step's bounds per channel
        path="toolbox/controllers/mfac/qp_bounds.py",
        tests=["tests/controllers/mfac/test_qp_channels.py", "tests/controllers/mfac/test_qp_bounds_edges.py"],
    ),
    "book": dict(  # the MFAC book's MIMO plants
        path="toolbox/plants/book.py",
        tests=["tests/reference/test_reference_mimo_plants.py", "tests/plants/test_book_edges.py"],
    ),
    "process": dict(  # the quadruple tank and the CSTR
        path="toolbox/plants/process.py",
        tests=["tests/plants/test_process.py", "tests/test_scenarios.py", "tests/plants/test_process_edges.py",
               "tests/plants/test_process_units.py"],
    ),
    "operating_point": dict(  # a law in deviation variables on a plant's absolute signals
        path="toolbox/controllers/operating_point.py",
        tests=["tests/controllers/test_operating_point.py", "tests/controllers/test_operating_point_units.py"],
    ),
    "realization": dict(  # transfer-function matrices as state space
        path="toolbox/plants/realization.py",
        tests=["tests/plants/test_realization.py"],
    ),
    "batching": dict(  # grid points as one batch
        path="toolbox/studies/batching.py",
        tests=["tests/studies/test_batching.py", "tests/studies/test_batching_edges.py",
               "tests/studies/test_batching_units.py"],
        # 20 s of worker processes (the backends' target measures them), and the long merged studies
        # (2-8 s each, about 50 s per surviving mutant in all): test_batching_units.py runs the same merges
        # on 30 steps and a few seeds.
        deselect=["tests/studies/test_batching.py::test_joblib_and_dask_give_the_rows_of_the_per_point_runs",
                  "tests/studies/test_batching.py::test_merged_points_give_the_rows_of_the_per_point_runs_bit_for_bit",
                  "tests/studies/test_batching.py::test_merged_points_over_a_law_s_numbers_give_the_per_point_rows",
                  "tests/studies/test_batching.py::test_merged_points_on_a_plant_with_channels_give_the_per_point_rows",
                  "tests/studies/test_batching.py::test_the_figures_of_a_study_without_grid_use_the_first_seed",
                  "tests/studies/test_batching.py::test_every_law_declares_whether_its_rows_are_batch_independent",
                  "tests/studies/test_batching.py::test_resume_after_a_partial_store_computes_only_the_missing"],
    ),
}
#: Modules with no function body to mutate (re-exports, the version string, ``python -m toolbox``).
NOTHING_TO_MUTATE = [
    "toolbox/__main__.py",
    "toolbox/_version.py",
    "toolbox/controllers/__init__.py",
    "toolbox/controllers/classic/__init__.py",
    "toolbox/controllers/deepc/__init__.py",
    "toolbox/controllers/mfac/__init__.py",
    "toolbox/controllers/nmpc/__init__.py",
    "toolbox/network/__init__.py",
    "toolbox/plants/__init__.py",
    "toolbox/studies/__init__.py",
]
# =====================================================================================

HERE = Path(__file__).resolve().parent
DEFAULT_EQUIVALENTS = HERE / "mutation_equivalents.toml"
MUTMUT_ADDOPTS = ["-p", "no:cacheprovider", "-q", "-W", "ignore::DeprecationWarning"]
QUICK_FILTER = "*__mutmut_[1-3]"

#: mutmut's exit-code -> status table (mutmut/stats.py), folded into our columns.
STATUS = {
    1: "killed",
    3: "killed",
    0: "survived",
    5: "no_tests",
    33: "no_tests",
    34: "skipped",
    36: "timeout",
    24: "timeout",
    -24: "timeout",
    152: "timeout",
    255: "timeout",
    37: "killed",  # caught by type check (unused here)
    -11: "killed",  # the test process crashed (SIGSEGV, e.g. a CasADi buffer given a wrong slot): noticed
    None: "not_checked",
}


def status_of(code):
    return STATUS.get(code, "suspicious")


# ---------------------------------------------------------------------- equivalents
@dataclasses.dataclass
class Equivalent:
    file: str
    line: int
    before: str
    after: str
    reason: str
    klass: str = ""
    exact_line: bool = False  # the same line text occurs twice in the function: match its line too

    def matches(self, file: str, before: str, after: str, line: int = 0) -> bool:
        return (
            self.file == file
            and _norm(self.before) == _norm(before)
            and _norm(self.after) == _norm(after)
            and (not self.exact_line or self.line == line)
        )


def _norm(s: str) -> str:
    return " ".join(s.split())


def load_equivalents(path: Path) -> list[Equivalent]:
    if not path or not path.exists():
        return []
    data = tomllib.loads(path.read_text())
    return [
        Equivalent(
            e["file"],
            int(e.get("line", 0)),
            e["before"],
            e["after"],
            e["reason"],
            e.get("class", ""),
            bool(e.get("exact_line", False)),
        )
        for e in data.get("equivalent", [])
    ]


# ---------------------------------------------------------------------- work dirs
def prepare_workdir(source: Path, work: Path, name: str, target: dict, quick: bool) -> Path:
    d = work / name
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".hypothesis", "mutants")
    stamp = d / ".source"
    if d.exists() and stamp.exists() and stamp.read_text() != str(source):
        shutil.rmtree(d)
    d.mkdir(parents=True, exist_ok=True)
    for sub in ("toolbox", "tests"):
        if (d / sub).exists():
            shutil.rmtree(d / sub)
        shutil.copytree(source / sub, d / sub, ignore=ignore)
    stamp.write_text(str(source))
    if target.get("skip"):
        mod = d / target["path"]
        mod.write_text(mark_no_mutate(mod.read_text(), target["skip"]))
    py = (source / "pyproject.toml").read_text()
    py = re.sub(r"(?ms)^\[tool\.mutmut\].*?(?=^\[|\Z)", "", py)
    tests = list(target.get("quick", target["tests"]) if quick else target["tests"])
    sel = tests + [a for node in target.get("deselect", []) for a in ("--deselect", node)]
    cfg = {
        "source_paths": ["toolbox/"],
        "only_mutate": [target["path"]],
        "pytest_add_cli_args_test_selection": sel,
        "pytest_add_cli_args": MUTMUT_ADDOPTS,
        "use_git_change_detection": False,
    }
    lines = ["", "[tool.mutmut]"] + [f"{k} = {json.dumps(v)}" for k, v in cfg.items()]
    (d / "pyproject.toml").write_text(py.rstrip() + "\n" + "\n".join(lines) + "\n")
    return d


def mark_no_mutate(text: str, qualnames: list[str]) -> str:
    """Put ``# pragma: no mutate block`` on the header line of each named function."""
    import ast
    import io
    import tokenize

    tree = ast.parse(text)
    found: dict[str, ast.AST] = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            found[node.name] = node
        elif isinstance(node, ast.ClassDef):
            for sub in node.body:
                if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    found[f"{node.name}.{sub.name}"] = sub
    missing = [q for q in qualnames if q not in found]
    if missing:
        raise SystemExit(f"skip: no function {missing} in the module (update TARGETS)")
    lines = text.splitlines(keepends=True)
    toks = list(tokenize.generate_tokens(io.StringIO(text).readline))
    for q in qualnames:
        node = found[q]
        depth, seen_def, header_end = 0, False, None
        for tok in toks:
            if tok.start[0] < node.lineno:
                continue
            if tok.type == tokenize.NAME and tok.string == "def":
                seen_def = True
            elif seen_def and tok.type == tokenize.OP:
                depth += tok.string in "([{"
                depth -= tok.string in ")]}"
                if tok.string == ":" and depth == 0:
                    header_end = tok.start[0]
                    break
        i = header_end - 1
        code, hash_, comment = lines[i].rstrip("\n").partition("#")
        lines[i] = code.rstrip() + "  # pragma: no mutate block" + (" -- " + comment.strip() if hash_ else "") + "\n"
    return "".join(lines)


def undetected_names(d: Path, path: str, unchecked: bool = True) -> list[str]:
    """Mutants of the last run in ``d`` that no test detected, or (``unchecked``) that were not checked."""
    meta = d / "mutants" / (path + ".meta")
    if not meta.exists():
        return []
    codes = json.loads(meta.read_text())["exit_code_by_key"]
    wanted = ("survived", "no_tests", "suspicious") + (("not_checked",) if unchecked else ())
    return sorted(n for n, c in codes.items() if status_of(c) in wanted)


def read_meta(d: Path, path: str) -> dict | None:
    meta = d / "mutants" / (path + ".meta")
    return json.loads(meta.read_text()) if meta.exists() else None


def keep_detected(d: Path, path: str, before: dict) -> None:
    """Put back the verdicts of the mutants the last run detected, which a run by name leaves unchecked.

    mutmut 3.8 run with mutant names writes ``None`` (not checked) for every other mutant.
    A mutant the last run killed (or timed out) stays detected when tests are only added and
    its function is unchanged (same hash), so its old verdict is kept.
    """
    meta = d / "mutants" / (path + ".meta")
    if not meta.exists():
        return
    now = json.loads(meta.read_text())
    old_codes, old_hash = before.get("exit_code_by_key", {}), before.get("hash_by_function_name", {})
    new_hash = now.get("hash_by_function_name", {})
    for n, c in now["exit_code_by_key"].items():
        fn = n.rsplit("__mutmut_", 1)[0].rsplit(".", 1)[-1]  # the hash is keyed by the mangled name alone
        old = old_codes.get(n)
        if c is None and status_of(old) in ("killed", "timeout") and old_hash.get(fn) == new_hash.get(fn):
            now["exit_code_by_key"][n] = old
    meta.write_text(json.dumps(now))


def run_mutmut(d: Path, quick: bool, sample: str | None, names: list[str] | None = None) -> tuple[int, float]:
    cmd = ["nice", "-n", "19", sys.executable, "-m", "mutmut", "run", "--max-children", "1"]
    if quick:
        cmd.append(QUICK_FILTER)
    elif names:
        cmd += names
    elif sample:
        cmd += [sample] if isinstance(sample, str) else list(sample)
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", MPLBACKEND="Agg")
    t0 = time.monotonic()
    with open(d / "mutmut-run.log", "wb") as fh:
        rc = subprocess.call(cmd, cwd=d, stdout=fh, stderr=subprocess.STDOUT, env=env)
    return rc, time.monotonic() - t0


DIFF_HELPER = r"""
import json, sys
from mutmut.mutation.diff_apply import get_diff_for_mutant
names = json.load(sys.stdin)
out = {}
for n in names:
    try:
        out[n] = get_diff_for_mutant(n, path=sys.argv[1])
    except Exception as exc:
        out[n] = f"(no diff: {exc!r})"
json.dump(out, sys.stdout)
"""


def diffs_for(d: Path, path: str, names: list[str]) -> dict[str, str]:
    if not names:
        return {}
    p = subprocess.run(
        [sys.executable, "-c", DIFF_HELPER, path],
        cwd=d,
        input=json.dumps(names),
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(p.stdout)


# ---------------------------------------------------------------------- diff -> file line
_MANGLED = re.compile(r"^(?P<mod>.*?)\.(?:xǁ(?P<cls>[^ǁ]+)ǁ(?P<m>.+?)|x_(?P<f>.+?))__mutmut_(?P<n>\d+)$")


def function_of(name: str) -> tuple[str | None, str]:
    m = _MANGLED.match(name)
    if not m:
        return None, name
    return m["cls"], (m["m"] or m["f"])


def locate(source_text: str, name: str, diff: str) -> tuple[int, str, str]:
    """File line, original line and mutated line of a mutant (first changed line)."""
    import ast

    cls, func = function_of(name)
    start = None
    for node in ast.walk(ast.parse(source_text)):
        if isinstance(node, ast.ClassDef) and node.name == cls:
            for sub in node.body:
                if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)) and sub.name == func:
                    start = sub.lineno
        elif cls is None and isinstance(node, ast.Module):
            for sub in node.body:
                if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)) and sub.name == func:
                    start = sub.lineno
    minus = [ln[1:] for ln in diff.splitlines() if ln.startswith("-") and not ln.startswith("---")]
    plus = [ln[1:] for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    before, after = (minus[0] if minus else ""), (plus[0] if plus else "")
    lines = source_text.splitlines()
    line = 0
    if before:
        cands = [i + 1 for i, ln in enumerate(lines) if ln.strip() == before.strip()]
        if start is not None:
            after_start = [c for c in cands if c >= start]
            cands = after_start or cands
        line = cands[0] if cands else (start or 0)
        hunk = re.search(r"@@ -(\d+)", diff)
        if start is not None and hunk and len(cands) > 1:  # several identical lines: use the hunk
            rel = [i for i, ln in enumerate(diff.splitlines()[3:]) if ln.startswith("-")]
            guess = start + int(hunk[1]) - 1 + (rel[0] if rel else 0)
            line = min(cands, key=lambda c: abs(c - guess))
    return line, before.strip(), after.strip()


# ---------------------------------------------------------------------- functions changed since a commit
def _function_bodies(text: str) -> dict[tuple[str | None, str], str]:
    """The AST of every function and method mutmut mutates (module level and one class deep)."""
    import ast

    out = {}
    for node in ast.parse(text).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out[(None, node.name)] = ast.dump(node)
        elif isinstance(node, ast.ClassDef):
            for sub in node.body:
                if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    out[(node.name, sub.name)] = ast.dump(sub)
    return out


def changed_function_patterns(source: Path, path: str, rev: str) -> list[str]:
    """mutmut name patterns of the functions of `path` whose code differs from commit `rev`.

    The file is followed through renames; a function that is new, or whose AST differs in
    anything (body, signature, decorators, annotations), counts as changed. A file that did
    not exist at `rev` has every function changed.
    """

    def git(*a: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", "-C", str(source), *a], capture_output=True, text=True)

    if git("rev-parse", "--verify", f"{rev}^{{commit}}").returncode:
        raise SystemExit(f"--changed-since: {rev!r} is not a commit of {source}")
    shown = git("show", f"{rev}:{path}")
    if shown.returncode:  # moved since: the oldest rename's source
        log = git("log", "--follow", "--format=", "--name-status", f"{rev}..HEAD", "--", path).stdout
        renames = [ln.split("\t")[1] for ln in log.splitlines() if ln.startswith("R")]
        if renames:
            shown = git("show", f"{rev}:{renames[-1]}")
    old = _function_bodies(shown.stdout) if shown.returncode == 0 else {}
    now = _function_bodies((source / path).read_text())
    module = path[: -len(".py")].replace("/", ".")
    return [
        f"{module}.xǁ{cls}ǁ{func}__mutmut_*" if cls else f"{module}.x_{func}__mutmut_*"
        for (cls, func), body in now.items()
        if old.get((cls, func)) != body
    ]


def sample_numbers(sample: str) -> str:
    """The mutant-number part of a sample pattern such as ``*__mutmut_*[05]`` (``*[05]``)."""
    head = "*__mutmut_"
    if not sample.startswith(head):
        raise SystemExit(f"--sample with --changed-since: expected a pattern {head}<numbers>, got {sample!r}")
    return sample[len(head) :]


def describe_sample(sample: str | list[str] | None, rev: str | None) -> str | None:
    """The report's words for a run's mutant filter."""
    if sample is None:
        return None
    if isinstance(sample, str):
        return f"mutants matching `{sample}`"
    numbers = sample[0].rsplit("__mutmut_", 1)[1]
    which = "the mutants" if numbers == "*" else f"the mutants numbered `{numbers}`"
    return f"{which} of the {len(sample)} functions changed since {rev}"


# ---------------------------------------------------------------------- collect one target
def collect(d: Path, name: str, target: dict, equivalents: list[Equivalent], sample: str | None = None) -> dict:
    path = target["path"]
    meta = d / "mutants" / (path + ".meta")
    if not meta.exists():
        return {"module": name, "path": path, "error": f"no mutmut results ({meta} missing); see {d}/mutmut-run.log"}
    data = json.loads(meta.read_text())
    codes = data["exit_code_by_key"]
    generated = len(codes)
    if sample:  # count exactly the sample (results of other mutants from earlier runs are left out)
        import fnmatch

        patterns = [sample] if isinstance(sample, str) else sample
        codes = {n: c for n, c in codes.items() if any(fnmatch.fnmatch(n, p) for p in patterns)}
    durations = data.get("durations_by_key", {})
    source_text = (d / path).read_text()
    counts = dict(killed=0, survived=0, timeout=0, explained=0, no_tests=0, skipped=0, suspicious=0, not_checked=0)
    undetected = [n for n, c in codes.items() if status_of(c) in ("survived", "no_tests", "suspicious")]
    diffs = diffs_for(d, path, undetected)
    survivors = []
    for n, c in codes.items():
        st = status_of(c)
        if n in diffs:
            line, before, after = locate(source_text, n, diffs[n])
            eq = next((e for e in equivalents if e.matches(path, before, after, line)), None)
            entry = dict(
                name=n,
                status=st,
                file=path,
                line=line,
                before=before,
                after=after,
                diff=diffs[n],
                duration=durations.get(n),
            )
            if eq is not None and st == "survived":
                st = "explained"
                entry.update(status="explained", reason=eq.reason, klass=eq.klass, equivalent_line=eq.line)
            survivors.append(entry)
        counts[st] = counts.get(st, 0) + 1
    total = sum(v for k, v in counts.items() if k != "not_checked")
    detected = counts["killed"] + counts["timeout"]
    denom = total - counts["explained"] - counts["skipped"]
    score = detected / denom if denom else float("nan")
    raw = detected / (total - counts["skipped"]) if total - counts["skipped"] else float("nan")
    return dict(
        module=name,
        path=path,
        tests=target["tests"],
        deselect=target.get("deselect", []),
        skip=target.get("skip", []),
        counts=counts,
        total=total,
        score=score,
        raw_score=raw,
        generated=generated,
        survivors=sorted(survivors, key=lambda s: (s["line"], s["name"])),
    )


# ---------------------------------------------------------------------- report
def write_report(results: list[dict], out: Path, meta: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    tot = {k: 0 for k in ("killed", "survived", "timeout", "explained", "no_tests", "skipped", "suspicious")}
    for r in results:
        for k in tot:
            tot[k] += r.get("counts", {}).get(k, 0)
    total = sum(r.get("total", 0) for r in results)
    denom = total - tot["explained"] - tot["skipped"]
    overall = (tot["killed"] + tot["timeout"]) / denom if denom else float("nan")
    raw = (tot["killed"] + tot["timeout"]) / (total - tot["skipped"]) if total - tot["skipped"] else float("nan")
    meta = dict(meta, overall=dict(tot, total=total, score=overall, raw_score=raw))
    (out / "mutation_report.json").write_text(json.dumps(dict(meta=meta, modules=results), indent=1))

    md = [
        f"# Mutation score ({meta['label'] or meta['commit']})",
        "",
        f"- source: `{meta['source']}` at `{meta['commit']}`",
        f"- tool: mutmut {meta['mutmut']} (`mutmut run --max-children 1` under `nice -n 19`), Python {meta['python']}",
        (
            f"- report re-read from the work dirs on {meta['started']}; sum of the per-module mutmut times "
            f"{meta['wall_seconds'] / 60:.1f} min"
            if meta.get("report_only")
            else f"- started {meta['started']}, wall time {meta['wall_seconds'] / 60:.1f} min"
        )
        + (" — **quick run: first 3 mutants per function, not a score**" if meta["quick"] else ""),
        "- score = (killed + timeout) / (total − explained − skipped); *no tests* counts as undetected; "
        "raw = the same without the equivalents list (explained counted as survivors)",
        "- mutmut 3 mutates function and method bodies only (no module constants, no dataclass defaults)",
        *([f"- {meta['note']}"] if meta.get("note") else []),
        "",
        "| module | file | killed | survived | timeout | explained | no tests | other | total | score | raw "
        "| minutes |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        if "error" in r:
            md.append(f"| {r['module']} | `{r['path']}` | error: {r['error']} |||||||||")
            continue
        c = r["counts"]
        nc = c.get("not_checked", 0)
        sampled = (
            f" (sample: {r['total']} tested of {r['total'] + nc} sampled, {r['generated']} generated)"
            if r.get("sample")
            else (f" ({nc} of {r['generated']} not tested)" if nc else "")
        )
        md.append(
            f"| {r['module']}{sampled} | `{r['path']}` | {c['killed']} | {c['survived']} | {c['timeout']} | "
            f"{c['explained']} | {c['no_tests']} | {c['skipped'] + c['suspicious']} | {r['total']} | "
            f"{100 * r['score']:.1f} % | {100 * r['raw_score']:.1f} % | {r.get('wall_seconds', 0) / 60:.1f} |"
        )
    md.append(
        f"| **all** | | {tot['killed']} | {tot['survived']} | {tot['timeout']} | {tot['explained']} | "
        f"{tot['no_tests']} | {tot['skipped'] + tot['suspicious']} | {total} | **{100 * overall:.1f} %** | "
        f"{100 * raw:.1f} % | {meta['wall_seconds'] / 60:.1f} |"
    )
    md += ["", "## Test selection per module", ""]
    for r in results:
        if "error" in r:
            continue
        md.append(
            f"- **{r['module']}**: "
            + ", ".join(f"`{t}`" for t in r["tests"])
            + ("; not run: " + ", ".join(f"`{t}`" for t in r["deselect"]) if r["deselect"] else "")
            + ("; functions not mutated: " + ", ".join(f"`{s}`" for s in r["skip"]) if r["skip"] else "")
            + (
                f"; **sampled**: only {r['sample']} ({r['total'] + r['counts']['not_checked']}"
                f" of {r['generated']}), {r['total']} of them tested"
                if r.get("sample")
                else ""
            )
        )
    md += ["", "## Surviving mutants", ""]
    for r in results:
        surv = [s for s in r.get("survivors", []) if s["status"] != "explained"]
        if not surv:
            continue
        md += [f"### {r['module']} (`{r['path']}`): {len(surv)}", ""]
        for s in surv:
            md += [f"- `{s['file']}:{s['line']}` {s['status']} — `{s['name']}`", "", "  ```diff"]
            md += ["  " + ln for ln in s["diff"].splitlines()[2:]] + ["  ```", ""]
    expl = [s for r in results for s in r.get("survivors", []) if s["status"] == "explained"]
    if expl:
        md += ["## Explained (equivalent) mutants", "", "| file:line | mutation | reason |", "|---|---|---|"]
        for s in expl:
            md.append(f"| `{s['file']}:{s['line']}` | `{s['before']}` → `{s['after']}` | {s['reason']} |")
    (out / "mutation_report.md").write_text("\n".join(md) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--source",
        type=Path,
        default=HERE.parents[1],
        help="repository root to mutate (a copy is made; default: the repo holding this script)",
    )
    ap.add_argument(
        "--workdir", type=Path, default=None, help="scratch directory (default: SOURCE/results/mutation/runs)"
    )
    ap.add_argument("--out", type=Path, default=None, help="where the reports go (default: SOURCE/results/mutation)")
    ap.add_argument("--modules", default="", help="comma-separated subset of: " + ",".join(TARGETS))
    ap.add_argument("--quick", action="store_true", help="first 3 mutants per function, quick tests")
    ap.add_argument("--full", action="store_true", help="ignore the per-module sample filters")
    ap.add_argument(
        "--sample",
        default=None,
        metavar="PATTERN",
        help="test only the mutants whose mutmut name matches PATTERN (e.g. '*__mutmut_*[147]'), "
        "in place of the targets' own sample filters",
    )
    ap.add_argument(
        "--changed-since",
        default=None,
        metavar="REV",
        help="test only the mutants of the functions whose code changed since commit REV (the module's "
        "last measured run); the report counts those alone",
    )
    ap.add_argument(
        "--rerun-undetected",
        action="store_true",
        help="re-test by name only the mutants the last run in the work dir left undetected (after tests were "
        "added; mutmut keeps every other verdict). A change to the module itself or to its test selection "
        "needs a full run: delete the work dir",
    )
    ap.add_argument(
        "--tested-only",
        action="store_true",
        help="with --rerun-undetected: re-test only the mutants the last run tested and left undetected, "
        "not the ones it did not get to (a run stopped part way)",
    )
    ap.add_argument(
        "--without",
        default="",
        help="comma-separated test files left out of every selection (a 'before' run: the module's "
        "selection without the tests added for it)",
    )
    ap.add_argument("--equivalents", type=Path, default=DEFAULT_EQUIVALENTS)
    ap.add_argument("--report-only", action="store_true", help="re-read existing results, do not run")
    ap.add_argument("--label", default="")
    ap.add_argument("--note", default="", help="a paragraph added under the report's header")
    args = ap.parse_args(argv)

    names = [m.strip() for m in args.modules.split(",") if m.strip()] or list(TARGETS)
    unknown = [m for m in names if m not in TARGETS]
    if unknown:
        ap.error(f"unknown modules {unknown}; known: {list(TARGETS)}")
    source = args.source.resolve()
    work = (args.workdir or source / "results" / "mutation" / "runs").resolve()
    args.out = args.out or source / "results" / "mutation"
    equivalents = load_equivalents(args.equivalents)
    import importlib.metadata as md

    commit = (
        subprocess.run(
            ["git", "-C", str(source), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        ).stdout.strip()
        or "?"
    )
    started = _dt.datetime.now().isoformat(timespec="seconds")
    t0 = time.monotonic()
    results = []
    without = {w for w in args.without.split(",") if w}
    for name in names:
        target = TARGETS[name]
        if without:
            target = dict(target, tests=[t for t in target["tests"] if t not in without])
        d = work / name
        secs = 0.0
        changed = changed_function_patterns(source, target["path"], args.changed_since) if args.changed_since else None
        if changed and args.sample:  # a sample of the changed functions' mutants: the numbers' pattern on each
            changed = [p.replace("__mutmut_*", "__mutmut_" + sample_numbers(args.sample)) for p in changed]
        if changed == []:
            print(f"{name}: no function changed since {args.changed_since}; nothing to run", flush=True)
            continue
        if not args.report_only:
            d = prepare_workdir(source, work, name, target, args.quick)
            print(f"[{time.strftime('%H:%M:%S')}] {name}: mutmut run ({target['path']})", flush=True)
            sample = changed or args.sample or (None if args.full else target.get("sample"))
            names = undetected_names(d, target["path"], not args.tested_only) if args.rerun_undetected else None
            if args.rerun_undetected:
                print(f"    re-testing the {len(names)} undetected mutants of the last run", flush=True)
            before = read_meta(d, target["path"]) if args.rerun_undetected else None
            if names == []:
                rc, secs = 0, 0.0
            else:
                rc, secs = run_mutmut(d, args.quick, sample, names)
            if before is not None:
                keep_detected(d, target["path"], before)
            print(f"[{time.strftime('%H:%M:%S')}] {name}: exit {rc} after {secs:.0f} s", flush=True)
            (d / ".wall_seconds").write_text(f"{secs}")
        elif (d / ".wall_seconds").exists():
            secs = float((d / ".wall_seconds").read_text())
        sample = changed or args.sample or (None if args.full or args.quick else target.get("sample"))
        r = collect(d, name, target, equivalents, sample)
        r["wall_seconds"] = secs
        r["sample"] = describe_sample(sample, args.changed_since)
        results.append(r)
        if "counts" in r:
            print(f"    {r['counts']} score {100 * r['score']:.1f} %", flush=True)
    wall = time.monotonic() - t0 if not args.report_only else sum(r["wall_seconds"] for r in results)
    meta = dict(
        label=args.label,
        source=str(source),
        commit=commit,
        started=started,
        wall_seconds=wall,
        quick=args.quick,
        mutmut=md.version("mutmut"),
        python=sys.version.split()[0],
        modules=names,
        note=args.note,
        report_only=args.report_only,
    )
    write_report(results, args.out, meta)
    print(f"report: {args.out / 'mutation_report.md'}  (wall {wall / 60:.1f} min)")


if __name__ == "__main__":
    main()
