"""The pipeline's ppmd stage (:func:`run`, the contract of :mod:`dfwopt.core.stage`): the
orchestration of the searches of :mod:`dfwopt.ppmd.search` and the verification of
:mod:`dfwopt.ppmd.verification` (:func:`run_ppmd_stage`).

Order (docs/theory/ppmd.md):

1. the linear search (optuna on the Chebyshev spectral abscissa, seed sec 3.4);
2. min_mass: the linear lightest design verified at the design point; when it fails, the
   lightest PPMD that passes is searched with the simulation in the loop;
3. the best ``n_verify`` candidates verified at the verification points under the disturbance
   set; robust: when none passes, the budget mass's tuning searched against the simulation and
   verified the same way;
4. the first passing candidate is the design: its basin margins, the start-up time
   histories with and without it (the report's figure, drawn here) and how sure it is
   (:func:`dfwopt.ppmd.robustness.robustness_record`: the searched tunings that pass, the
   nearest rejected one, the FEM re-check over ``robustness_damping``);
5. no passing candidate: what bound the design and what to change
   (:func:`dfwopt.ppmd.remedy.what_to_change`, each suggestion confirmed by steps 1-3,
   :func:`search_and_verify`, rerun with it).

A stage with no passing candidate returns its record with ``design`` None and every verdict:
it never raises on a failed verification.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from .. import search
from dfwopt.core.stage import StageOutcome
from dfwopt.models.lumped.params import PPMD
from dfwopt.models.drilling import Drilling
from .result import fem_buckling
from .model import ppmd_from_ratios
from .remedy import what_to_change
from .result import PPMDCandidate, PPMDResult, TuningSearch, unique_labels
from .bifurcation import bifurcation_record
from .robustness import robustness_record
from .search import (SearchOutcome, candidate, min_mass_by_simulation, robust_simulation_search,
                     search_ppmd, simulation_search_applies)
from .spec import PPMDSpec
from .verification import verification_points, verify_at_design_point, verify_ppmd_candidates

__all__ = ["run", "run_ppmd_stage", "search_and_verify", "Verified", "startup_histories",
           "basin_margin_record"]

#: simulated time of the report's start-up histories [s]
HISTORY_T_END = 20.0
#: the seed's universal PPMD tuning (sec 5.2): natural frequency [rad/s], damping ratio [-]
UNIVERSAL_TUNING = (30.0, 0.3)


def run(problem, earlier, ctx) -> StageOutcome[PPMDResult]:
    """The stage contract: the ``[ppmd]`` section on the ``[drilling]`` section, storage and
    figures in ``ctx.out_dir`` (:func:`run_ppmd_stage`)."""
    res = run_ppmd_stage(problem.ppmd, problem.drilling, out_dir=ctx.out_dir,
                         storage=ctx.storage, seed=ctx.seed, quick=ctx.quick,
                         progress=ctx.log.enabled)
    return StageOutcome("ppmd", res)


def run_ppmd_stage(spec: PPMDSpec, drilling: Drilling, *, out_dir: Path,
                   storage: str | None = None, seed: int = 0, quick: bool = False,
                   progress: bool = True) -> PPMDResult:
    """Search, verify and choose a PPMD (the pipeline's ppmd stage) for the ``[ppmd]`` section
    ``spec`` and the ``[drilling]`` section ``drilling`` (PDC bit); module docstring.

    Parameters
    ----------
    out_dir : Path
        The study's default storage is ``sqlite:///{out_dir}/ppmd.db`` (re-running resumes
        it); the figure ``ppmd_histories.png`` is drawn there.
    storage : str, optional
        A storage URL instead (``postgresql://user@host/db`` lets workers share the study).
    seed : int
        Sampler seed.
    quick : bool
        Fewer trials and a coarser envelope grid (the verification is not shortened).
    progress : bool
        Progress bar on stderr.

    Returns
    -------
    PPMDResult
        ``design`` the first verified candidate, None when none passed (every candidate's
        verdict is kept either way).

    Raises
    ------
    InfeasibleError
        The search found no design meeting the margin.
    """
    url = storage if storage is not None else search.sqlite_url(Path(out_dir) / "ppmd.db")
    v = search_and_verify(spec, drilling, url, seed=seed, quick=quick, progress=progress)
    found, cands, vpoints, universal, sim = v.found, v.candidates, v.points, v.universal, v.sim
    best = next((c for c in cands if c.verdict.passed), None)
    study = {"name": found.study_name, "storage": found.storage, "n_trials": found.n_trials,
             "n_trials_this_run": found.n_trials_run, "seed": seed,
             "sampler": "NSGAIISampler" if spec.kind == "pareto" else "TPESampler"}
    hist, where, why, basin, robust, remedy, bif = None, None, "", {}, {}, (), {}
    if best is not None:
        hist, where, why = startup_histories(drilling, best.ppmd, vpoints)
        basin = basin_margin_record(spec, drilling, best, universal, where)
        robust = robustness_record(spec, drilling, best, cands, sim, vpoints,
                                   progress=progress)
        bif = bifurcation_record(spec, drilling, best, quick=quick, progress=progress)
    else:
        remedy = what_to_change(spec, drilling, v, url, seed=seed, quick=quick,
                                progress=progress)
    res = PPMDResult(kind=spec.kind, margin=spec.margin, bha=drilling.bha, best=best,
                     candidates=tuple(cands), front=found.front,
                     points=tuple(map(tuple, found.points.tolist())),
                     verification_points=tuple(vpoints),
                     no_ppmd_worst_abscissa=float(found.no_ppmd_abscissa.max()),
                     universal=universal, study=study, bit=drilling.pdc,
                     buckling=fem_buckling(drilling, best.ppmd if best else None),
                     histories=hist, history_point=where, history_error=why,
                     basin_margins=basin,
                     scenarios=tuple(spec.verification.scenario_items()),
                     simulation_search=sim, robustness=robust, what_to_change=remedy,
                     bifurcation=bif)
    return replace(res, **draw_figures(res, Path(out_dir)))


@dataclass(frozen=True)
class Verified:
    """What :func:`search_and_verify` found: the linear search's outcome, the verified
    candidates (in the stage's order), the verification points, the seed's universal tuning
    and the simulation-in-the-loop search's record (None: it did not run)."""

    found: SearchOutcome
    candidates: list
    points: list
    universal: PPMDCandidate | None
    sim: TuningSearch | None

    @property
    def passed(self) -> bool:
        return any(c.verdict.passed for c in self.candidates)


def search_and_verify(spec: PPMDSpec, drilling: Drilling, url: str, *, seed: int = 0,
                      quick: bool = False, progress: bool = False) -> Verified:
    """Steps 1-3 of the module docstring: the linear search (stored in ``url``), min_mass's
    search with the simulation in the loop, the verification of the best ``n_verify``
    candidates, and, when none passes, robust's search of the tuning against the simulation
    (its candidate verified the same way). The stage runs exactly this, so a problem with the
    same ``[ppmd]`` section, ``[drilling]`` section and seed gets the same verdicts (the
    suggestions of :mod:`dfwopt.ppmd.remedy` are checked by it)."""
    found = search_ppmd(spec, drilling, storage=url, seed=seed, quick=quick, progress=progress)
    found = _lightest_passing(spec, drilling, found, url, progress)
    cands = unique_labels(found.candidates[:spec.n_verify])
    vpoints = verification_points(spec, cands, found.points)
    cands = verify_ppmd_candidates(spec, drilling, cands, vpoints)
    universal = _universal(spec, drilling, found, cands)
    sim = found.simulation
    if not any(c.verdict.passed for c in cands):     # robust: no linear candidate rides the
        extra, rec = robust_simulation_search(       # set out: search the tuning by simulation
            spec, drilling, found, vpoints, storage=url, progress=progress)
        sim = rec if rec is not None else sim
        if extra is not None:
            *_, extra = unique_labels([*cands, extra])
            cands = _named(unique_labels(
                cands + verify_ppmd_candidates(spec, drilling, [extra], vpoints)))
    return Verified(found, cands, vpoints, universal, sim)


def _named(cands):
    """The candidates with each verdict named as its candidate (after a relabelling)."""
    return [c if c.verdict is None or c.verdict.candidate == c.name()
            else replace(c, verdict=replace(c.verdict, candidate=c.name())) for c in cands]


def _lightest_passing(spec: PPMDSpec, drilling: Drilling, found: SearchOutcome, url: str,
                      progress: bool) -> SearchOutcome:
    """min_mass: the linear lightest design when it passes the disturbance set at the design
    point, else the search with the simulation in the loop (its design, then the linear
    lightest for the record). Other kinds: ``found`` unchanged."""
    if not simulation_search_applies(spec, found):
        return found
    lin = found.candidates[0]
    if verify_at_design_point(spec, drilling, lin, found.points[0]).passed:
        return replace(found, candidates=(lin,))
    return min_mass_by_simulation(spec, drilling, found, storage=url, progress=progress)


def _universal(spec: PPMDSpec, drilling: Drilling, found: SearchOutcome, cands):
    """The seed's universal tuning (sec 5.2) at the design's mass, on the same objective
    points (None for min_mass)."""
    if spec.kind == "min_mass":
        return None
    mu = spec.mass_budget_ratio if spec.kind == "robust" else (
        cands[0].ppmd.mass / drilling.bha.mass if cands[0].ppmd else spec.mass_budget_ratio)
    return candidate(spec, drilling, found.points,
                     ppmd_from_ratios(drilling.bha, mu, *UNIVERSAL_TUNING), "seed universal")


def basin_margin_record(spec: PPMDSpec, drilling: Drilling, best, universal, point) -> dict:
    """Basin margins (:func:`dfwopt.verification.basin.basin_margins`, one batched bisection) of
    the accepted design and of the seed's universal tuning at ``point`` (the verification
    point where the bare BHA bounces most; min_mass: the design point): ``{"point": ...,
    "best": {...}, "seed_universal_tuning": {...}}``."""
    from dfwopt.verification.basin import basin_margins
    designs = [("best", best.ppmd)]
    if universal is not None and universal.ppmd is not None:
        designs.append(("seed_universal_tuning", universal.ppmd))
    bm = basin_margins(drilling.bha, drilling.pdc, [d for _, d in designs], point,
                       spec.verification)
    out = {"point": tuple(map(float, point))}
    for i, (label, _) in enumerate(designs):
        out[label] = bm.to_dict(i)
    return out


def startup_histories(drilling: Drilling, ppmd: PPMD | None, vpoints):
    """Start-up time histories without and with ``ppmd`` at the verification point where the
    bare BHA bounces most (the lowest speed in the hardest rock), for the report's figure.

    Returns ``(SimResult or None, (speed [rad/s], k_c [N/m]), error text)``; a failed
    simulation never costs the design (the report says why the figure is missing).
    """
    from dfwopt.sim.lumped import simulate
    w, k = min(vpoints, key=lambda p: (p[0], -p[1]))
    try:
        bit = drilling.pdc.with_stiffness(k)
        res = simulate(drilling.bha, bit, [w, w], formation_stiffness=k, ppmd=[None, ppmd],
                       initial="startup", t_end=HISTORY_T_END)
    except Exception as exc:  # noqa: BLE001 - a figure never costs the design
        return None, (w, k), str(exc)
    return res, (w, k), ""


def draw_figures(res: PPMDResult, out_dir: Path) -> dict:
    """The stage's figure: the start-up time histories with and without the accepted PPMD
    (``ppmd_histories.png`` in ``out_dir``). Returns the fields to set on ``res``:
    ``figures`` (name -> path) and ``history_error`` (why it is missing, when it is)."""
    if res.histories is None:
        return {}
    from dfwopt.core.units import rad_s_to_rpm
    from dfwopt.sim.figures import plot_time_histories
    w, k = res.history_point
    try:
        path = plot_time_histories(res.histories, labels=["no PPMD", "with the PPMD"],
                                   path=out_dir / "ppmd_histories.png",
                                   title=f"Start-up at {rad_s_to_rpm(w):.0f} rpm, "
                                         f"k_c {k / 1e6:.0f} MN/m")
    except Exception as exc:  # noqa: BLE001 - a figure never costs the design
        return {"history_error": str(exc)}
    return {"figures": {"histories": Path(path)}}
