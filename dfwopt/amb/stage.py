"""The pipeline's ``amb`` stage: tune the PD gains, certify them, verify them in time (seed sec
2.3, 5.4; docs/theory/rotor.md).

The rotor is the sized one as a flexible rotor with its parts (:mod:`dfwopt.models.rotor.flexible`,
reduced to its modes below ``amb.rotordynamics.cutoff_factor`` x the maximum spin frequency;
the seed's rigid rotor with ``flexible = false`` or a material without Young's modulus).
Candidates (:mod:`dfwopt.amb.search`), in order of preference: the gain NLP's optimum on that
rotor and the seed's Table 5.7 gains. Every candidate is verified (:mod:`dfwopt.amb.verification`:
linear decay rates, the flexible rotor's checks, the nonlinear levitation of every scenario,
the LMI certificate); the first that passes all is accepted, and its flexible-rotor analysis
is the ``rotordynamics`` record (:mod:`dfwopt.amb.rotordynamics`).
"""
from __future__ import annotations

import math
from dataclasses import replace

from dfwopt.core.errors import ProblemError, VerificationError
from dfwopt.core.stage import StageOutcome
from dfwopt.sim.levitation import BHAMotion, harmonic_bha_motion
from dfwopt.models.rotor.loop import iso_zone
from .model import prepare_rotor, rotor_from_sizing
from .result import AMBDesign, AMBResult
from .rotordynamics import build_result
from .search import Candidate, propose_candidates
from .spec import AMBSpec
from .verification import (certificate_summary, scenario_settings, verification_summary,
                           verify_candidate)
from .render import draw_figures, flexible_figures

__all__ = ["run", "tune_and_verify", "run_amb_stage", "AMBResult", "Candidate",
           "scenario_settings", "rotor_from_sizing", "prepare_rotor", "flexible_figures",
           "QUICK_DURATION_S"]

QUICK_DURATION_S = 0.06


def _accepted_result(spec, rotor, runs_, k, design, from_drillstring, duration) -> AMBResult:
    """The record of an accepted candidate ``runs_[k]`` (its rotordynamics built here)."""
    acc = runs_[k]
    peaks = acc.peaks
    sensitivity = {"peak_radial": float(peaks[:4].max()), "peak_axial": float(peaks[4]),
                   "iso_14839_zone_radial": iso_zone(float(peaks[:4].max())),
                   "iso_14839_zone_axial": iso_zone(float(peaks[4]))}
    cand = acc.candidate
    rdyn = build_result(spec, rotor, (cand.radial, cand.axial), acc.analysis,
                        certificate_coverage=acc.coverage, candidate=cand.name,
                        design=AMBDesign.from_record(acc.record))
    return AMBResult(accepted=cand.name, radial=acc.record["radial"],
                     axial=acc.record["axial"], decay_rate_per_s=float(min(acc.decay.values())),
                     certificate=certificate_summary(spec.decay_rate, acc),
                     verification=verification_summary(spec, acc.metrics, duration, rotor,
                                                       from_drillstring),
                     candidates=tuple(r.record for r in runs_), sensitivity=sensitivity,
                     nlp=design.to_dict(), verdicts=tuple(r.verdict for r in runs_),
                     runs=acc.runs, rotordynamics=rdyn, spec=spec)


def tune_and_verify(spec: AMBSpec, rotor, bha_motion: BHAMotion | None = None, *,
                    quick: bool = False) -> AMBResult:
    """Tune, certify and verify the levitation loop of ``rotor`` (module docstring).

    Parameters
    ----------
    spec : AMBSpec
        The ``[amb]`` section.
    rotor : FlexibleRotor or FlywheelRotor
        From the sizing stage (:func:`rotor_from_sizing`); a flexible rotor is reduced at the
        spec's cut-off (:func:`prepare_rotor`).
    bha_motion : BHAMotion, optional
        Stator motion, e.g. from the drillstring simulator; default: the harmonic design
        motion of :func:`dfwopt.sim.levitation.harmonic_bha_motion`.
    quick : bool
        Short simulations (a few seconds in all).

    Returns
    -------
    AMBResult
        ``accepted`` None (and ``design`` None) when no candidate passed; never raises
        because a verification failed.

    Raises
    ------
    dfwopt.core.errors.InfeasibleError
        The gain NLP has no feasible point (exit 3).
    """
    rotor = prepare_rotor(spec, rotor)
    duration = min(spec.duration, QUICK_DURATION_S) if quick else spec.duration
    motion = bha_motion if bha_motion is not None else harmonic_bha_motion(
        duration, spec.top_drive_speed, spec.bha_lateral_amplitude, spec.bha_axial_amplitude,
        spec.axial_excitation_frequency)
    cands, design, note = propose_candidates(spec, rotor, bha_motion)
    runs_, accepted = [], None
    for i, cand in enumerate(cands):
        run = verify_candidate(spec, rotor, motion, cand, duration=duration,
                               certify_it=accepted is None, note=note if i == 0 else "")
        runs_.append(run)
        if run.accepted and accepted is None:
            accepted = i
    if accepted is not None:
        return _accepted_result(spec, rotor, runs_, accepted, design, bha_motion is not None,
                                duration)
    return AMBResult(accepted=None, radial={}, axial={}, decay_rate_per_s=math.nan,
                     certificate={}, verification={}, candidates=tuple(r.record for r in runs_),
                     sensitivity={}, nlp=design.to_dict(),
                     verdicts=tuple(r.verdict for r in runs_), spec=spec)


def run_amb_stage(spec: AMBSpec, rotor, bha_motion: BHAMotion | None = None, *,
                  quick: bool = False) -> AMBResult:
    """:func:`tune_and_verify`, raising when no candidate passed (the entry point before the
    stage contract).

    Raises
    ------
    dfwopt.core.errors.InfeasibleError
        The gain NLP has no feasible point (exit 3).
    dfwopt.core.errors.VerificationError
        No candidate passed (exit 1); each candidate's reason names the failing check, and for
        the flexible rotor's checks the mode and the speed.
    """
    res = tune_and_verify(spec, rotor, bha_motion, quick=quick)
    if res.accepted is None:
        raise VerificationError("amb", [f"{v.candidate}: {v.reason}" for v in res.verdicts])
    return res


def run(problem, earlier, ctx) -> StageOutcome[AMBResult]:
    """The AMB stage of the pipeline: the sized rotor (:func:`rotor_from_sizing`: one module,
    the tube with its parts), levitated in the BHA motion of the drillstring simulator
    (:func:`dfwopt.amb.motion.drilling_motion`), tuned and verified by
    :func:`tune_and_verify`; the section's figures drawn into ``ctx.out_dir``
    (:func:`dfwopt.amb.render.draw_figures`).

    Returns
    -------
    StageOutcome
        ``result`` is the :class:`~dfwopt.amb.result.AMBResult` (``design`` None when no
        candidate passed; the pipeline then exits 1 with every candidate's verdict).
    """
    from .motion import drilling_motion
    rotor = rotor_from_sizing(earlier["sizing"].result)
    motion, sim = drilling_motion(problem.drilling, problem.amb, quick=ctx.quick)
    ctx.log("amb", f"BHA motion from the drillstring simulator: axial amplitude "
                   f"{sim.metrics.axial_velocity_amplitude_mm_per_s[0]:.3g} mm/s")
    res = tune_and_verify(problem.amb, rotor, motion, quick=ctx.quick)
    if res.accepted is not None and problem.drilling.model != "lumped":
        from .coupled import fem_levitation
        ctx.log("amb", f"the accepted gains' scenarios on the rotor inside the "
                       f"{problem.drilling.model} at {problem.amb.module_depth:g} m")
        d = res.design
        cand = Candidate(d.name, (d.radial_gp, d.radial_gd_s), (d.axial_gp, d.axial_gd_s))
        try:
            fl = fem_levitation(problem.amb, prepare_rotor(problem.amb, rotor), cand,
                                problem.drilling, quick=ctx.quick)
        except ValueError as exc:  # the sized rotor's bearings off the string: the key's
            key, _, why = str(exc).partition(": ")
            raise ProblemError(problem.path, key, why) from None
        res = replace(res, fem_levitation=fl)
    if res.accepted is not None:
        res = replace(res, figures=draw_figures(res, ctx.out_dir))
    return StageOutcome("amb", res, tuple(res.verdicts))
