"""Passive proof-mass damper (PPMD) design: searches on the Chebyshev spectral abscissa.

A PPMD is a sprung mass on an axial spring and damper fixed to the drill collar (seed eqs
3.29-3.30; optionally a torsional one, 3.31-3.32). Its design variables are sampled as the
mass ratio ``mu = m_f / m``, the natural frequency ``w_f = sqrt(k_f / m_f)`` and the damping
ratio ``zeta_f = c_f / (2 sqrt(k_f m_f))``, each on a log scale. The objective of every search is
the spectral abscissa (rightmost real part of the characteristic roots, the rigid translation
removed) of the linear BHA + PPMD delay model of docs/theory/drillstring.md, computed by the Chebyshev
discretisation of sec 3.4 (:func:`dfwopt.numerics.dde.spectral_abscissa_batch`); the optuna studies
run no time-domain simulation. Three problem kinds:

``min_mass``
    the lightest PPMD whose abscissa at one operating point is ``<= -margin``. One optuna study
    (TPE with ``constraints_func``: minimise ``mu`` subject to ``alpha + margin <= 0``) explores
    the tuning globally; its best feasible trial is then refined by a bisection on ``mu`` with the
    tuning re-optimised (Nelder-Mead) at each step. Why both: a sampler reaches a constraint
    boundary only at the rate it happens to sample near it, while the bisection pins the mass
    to a stated tolerance; and a single study (unlike one study per bisection step) is what
    several workers can share and a re-run can resume. When that linear minimum fails the
    disturbance set (near onset it usually does: a start-up ends in a bit-bounce cycle), the
    lightest PPMD that passes is searched with the simulation in the loop
    (:func:`min_mass_by_simulation`: the tuning at each probed mass against the simulation, the
    linear abscissa as the filter, every candidate of a round in one simulator call).
``robust``
    for a mass budget, the tuning that minimises the worst abscissa over an operating envelope
    (top-drive speed range x formation-stiffness range): the seed's "universal PPMD" (sec 5.2,
    30 rad/s, damping ratio 0.3), designed instead of guessed. When none of its candidates
    passes the disturbance set, the budget mass's tuning is searched against the simulation
    (:func:`robust_by_simulation`).
``pareto``
    mass against worst-case abscissa over the envelope, with NSGA-II; the whole front is kept.

The best ``n_verify`` candidates are then simulated by the nonlinear simulator
(:func:`dfwopt.verification.drilling.verify_by_simulation`) at the operating points that
matter: the design point, or the envelope's corners and each candidate's worst point, under the
``[ppmd.verification]`` disturbance set. The stage (``stage.run``, the contract of
:mod:`dfwopt.core.stage`; :func:`run_ppmd_stage`) returns its record: the best verified
candidate as ``design`` (None when none passed; it never raises on a failed verification),
every candidate with its verdict, the design's basin margins and how sure it is
(``robustness``), or, when none passed, what to change (``remedy``).

Layout (the same in every stage package):

================  ========================================================================
``spec``          :class:`PPMDSpec`, the ``[ppmd]`` section
``model``         the linear model, no optuna: :func:`ppmd_from_ratios`, :func:`abscissa_table`,
                  :func:`unsprung_added_mass`, :func:`envelope_points`, ...
``search``        the optuna searches and their ranking (:func:`search_ppmd`, :func:`run_worker`;
                  shared machinery in :mod:`dfwopt.search`)
``verification``  the nonlinear simulation of the candidates
``result``        :class:`PPMDCandidate`, :class:`PPMDDesign`, :class:`PPMDResult` (data)
``stage``         ``run`` (the stage contract), :func:`run_ppmd_stage`
``robustness``    how sure an accepted design is: the tunings that pass, the nearest
                  rejected one, the re-check on the FEM BHA over the structural damping
``remedy``        a failed stage: what bound it and what to change, each suggestion
                  confirmed by the stage's own searches
``render``        the report's section and summary lines (called by :mod:`dfwopt.report`)
================  ========================================================================
"""
from __future__ import annotations

from dfwopt.models.lumped.params import PPMD
from .model import (abscissa_table, envelope_points, no_ppmd_abscissa, ppmd_from_ratios, ratios,
                    unsprung_added_mass, unsprung_onset_mass)
from .result import PPMDCandidate, PPMDDesign, PPMDResult
from .search import (DETUNE, DISTINCT_LOG, MASS_LADDER, SearchOutcome, create_study,
                     linear_objective, min_mass_by_simulation, min_mass_design,
                     robust_by_simulation, run_worker, search_ppmd, study_name)
from .search import _design, _sampler, _space  # noqa: F401 (benchmarks/bench_ppmd.py)
from .spec import PPMDSpec
from .stage import run_ppmd_stage
from .verification import verification_points

__all__ = ["PPMDSpec", "PPMDCandidate", "PPMDDesign", "PPMDResult", "ppmd_from_ratios",
           "ratios", "abscissa_table", "no_ppmd_abscissa", "unsprung_added_mass",
           "unsprung_onset_mass",
           "envelope_points", "min_mass_design", "study_name", "create_study", "search_ppmd",
           "linear_objective", "run_ppmd_stage", "run_worker", "SearchOutcome",
           "min_mass_by_simulation", "robust_by_simulation",
           "verification_points", "PPMD", "MASS_LADDER", "DISTINCT_LOG", "DETUNE"]
