"""APMD stage: flywheel modules used as active proof-mass dampers (seed sec 5.5).

Each flywheel module hangs on its axial AMB: to the BHA it is a proof mass whose "spring" is the
bearing's negative position stiffness K_x and whose "damper" is the feedback loop (sensor ->
PD with roll-off -> power amplifier -> coil current -> force, seed eqs 2.5-2.13, 2.22, 2.27).
The equivalent stiffness and damping are (5.2, 5.3) ``K_AMB = G_p K_i K_PA K_s + K_x`` and
``C_AMB = G_d K_i K_PA K_s``; the loop's own dynamics (roll-off, amplifier, sensor lag) are
kept in every model here, not only the equivalent spring-damper.

Model (axial, linear, for search)
    States ``[x, x', r, r', z]`` with ``r = x_module - x_BHA`` and ``z`` the axial loop's
    controller states (sensor voltage, two PD states, coil current). ``n`` identical modules
    move together in the modes that couple to the BHA (their differences are the module on a
    fixed base, stable when the loop is), so they lump into one module of mass ``n m`` whose
    force is ``n`` times one module's. The BHA sees the PDC bit's regenerative delay
    ``k_c (x(t) - x(t - tau))`` (docs/theory/drillstring.md), so the model is a delay equation whose
    rightmost roots come from :mod:`dfwopt.numerics.dde` (one rigid root: everything translating).

Search: optuna (TPE) over the number of modules (integer) and the axial gains, sampled as the
module's natural frequency on its equivalent bearing stiffness and its damping ratio (log
scales; G_p and G_d follow from 5.2-5.3), the way a passive proof mass is tuned. Why optuna and
not a CasADi NLP: the objective is a spectral abscissa of a delay equation (non-smooth where
the rightmost root changes) and one variable is an integer; TPE handles both, and the PPMD
stage's storage/resume machinery applies unchanged. The mass budget bounds the number of
modules; constraints (optuna ``constraints_func``): the module's loop on a
fixed base decays at least at ``loop_decay_rate``, and, under the design disturbance (the bare
BHA's bit-bounce at its dominant frequency and amplitude, from one simulation before the
search), the relative displacement <= the catcher clearance and the coil current <= I_sat,
from closed-loop frequency responses. The design chosen is the fewest modules whose abscissa is
<= -margin, then the largest margin.

Verification: every candidate (the search's best ones, then the seed's design) runs in the
nonlinear drillstring simulator with the modules' loop as a linear actuator
(:class:`dfwopt.sim.lumped.ProofMasses`; unsaturated: a pass requires the demanded
current to stay within I_sat, so the linear actuator is exact for it), from the steady state
and from a start-up; it passes when the vibration dies out and the relative displacement and
coil current stay within the clearance and I_sat. On a FEM ``[drilling] model`` the verdicts
that decide are the coupled FEM's (the modules' rigid rotors on their saturating 5-axis loops
at ``[apmd] module_depth`` / ``module_spacing`` in the collar,
:func:`~dfwopt.apmd.verification.verify_apmd_fem`), the lumped ones beside them.

Layout (the same in every stage package):

================  ========================================================================
``spec``          :class:`APMDSpec`, the ``[apmd]`` section
``model``         the module loop and the linear delay model (:func:`module_loop`,
                  :func:`gains_for`, :func:`apmd_model`, :func:`apmd_abscissa`, ...)
``search``        the optuna search and its ranking (:func:`search_apmd`)
``verification``  the nonlinear simulation of the candidates (:func:`verify_apmd_candidates`)
``result``        :class:`APMDCandidate`, :class:`APMDDesign`, :class:`APMDResult` (data)
``stage``         ``run`` (the stage contract), :func:`run_apmd_stage`
``render``        the report's section (called by :mod:`dfwopt.report`)
``figures``       Figs 5.75-5.82, drawn by the stage from its histories
================  ========================================================================
"""
from __future__ import annotations

from .model import (ModuleLoop, apmd_abscissa, apmd_model, apmd_roots, fixed_base_matrix,
                    gains_for, loop_response, module_loop, proof_masses, transmissibility)
from .result import APMDCandidate, APMDDesign, APMDResult
from .search import search_apmd
from .spec import APMDSpec
from .stage import run_apmd_stage, seed_candidate
from .verification import verify_apmd_candidates

__all__ = ["APMDSpec", "ModuleLoop", "module_loop", "gains_for", "fixed_base_matrix",
           "apmd_model", "apmd_roots", "apmd_abscissa", "transmissibility", "proof_masses",
           "loop_response", "APMDCandidate", "APMDDesign", "APMDResult", "search_apmd",
           "verify_apmd_candidates", "seed_candidate", "run_apmd_stage"]
