"""The pipeline's lateral stage (:func:`run`, the contract of :mod:`dfwopt.core.stage`): search,
verify every candidate, choose, draw the orbit figure (:func:`run_lateral_stage`). It never
raises on a failed verification: a result with no passing candidate has ``design`` None and
every verdict."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import search
from dfwopt.core.stage import StageOutcome
from dfwopt.models.drilling import Drilling
from .figures import draw_orbit_figure
from .model import LateralDesign, operating_speeds, seed_design
from .result import LateralResult
from .search import _objective_speeds, candidate, linear_model, search_lateral
from .spec import LateralSpec
from .verification import verify_design

__all__ = ["run", "run_lateral_stage", "verification_speeds"]


def run(problem, earlier, ctx) -> StageOutcome[LateralResult]:
    """The stage contract: the ``[lateral]`` section on the ``[drilling]`` section."""
    res = run_lateral_stage(problem.lateral, problem.drilling, out_dir=ctx.out_dir,
                            storage=ctx.storage, seed=ctx.seed, quick=ctx.quick,
                            progress=ctx.log.enabled, log=ctx.log)
    return StageOutcome("lateral", res)


def verification_speeds(spec: LateralSpec, cand, quick: bool = False) -> np.ndarray:
    """Speeds [rad/s] a candidate is simulated at: ``n_verify_speeds`` over the range (the
    ends included), the seed case's speed and the candidate's linear worst speed."""
    n = 2 if quick else spec.n_verify_speeds
    base = list(operating_speeds(spec, n))
    lo, hi = spec.speed_range
    extra = [spec.speed] if lo <= spec.speed <= hi else []
    if cand is not None and np.isfinite(cand.worst_speed):
        extra.append(cand.worst_speed)
    out = []
    for w in base + extra:
        if all(abs(w - u) > 1e-3 * u for u in out):
            out.append(float(w))
    return np.array(out)


def run_lateral_stage(spec: LateralSpec, drilling: Drilling, *, out_dir: Path,
                      storage: str | None = None, seed: int = 0, quick: bool = False,
                      progress: bool = True, log=None) -> LateralResult:
    """Search, verify and choose the lateral PPMDs and stabiliser damping.

    Every candidate of the search (lightest, least damped, balanced, smallest orbit) and the
    seed's values are simulated at :func:`verification_speeds`; the result keeps every verdict.
    It never raises for a failed verification: a result whose ``design`` is None has only
    failing verdicts (the pipeline then reports exit 1 with the record). The orbit figure
    (``lateral_orbits.png``) is drawn in ``out_dir``.

    Raises
    ------
    InfeasibleError
        No trial meets the linear orbit target.
    """
    say = log or (lambda *a: None)
    url = storage if storage is not None else search.sqlite_url(Path(out_dir) / "lateral.db")
    found = search_lateral(spec, drilling, storage=url, seed=seed, quick=quick, progress=progress)
    say("lateral", f"search: {found.n_trials} trials ({found.n_feasible} feasible), "
                   f"{found.trials_per_s:.3g} trials/s")
    speeds = _objective_speeds(spec, quick)
    lin = linear_model(spec, drilling)
    bare = lin.buckling(LateralDesign(0.0, ()))
    seed_c = candidate(spec, drilling, seed_design(spec), "seed values", speeds, lin)
    todo = list(found.candidates) + [seed_c]
    done, wall, sim = [], 0.0, 0.0
    for c in todo:
        sp = verification_speeds(spec, c, quick)
        v, runs = verify_design(spec, drilling, c.design, sp, c.name())
        wall += runs.wall_s
        sim += runs.simulated_s
        done.append(replace(c, verdict=v, runs=runs))
        say("lateral", f"{c.source}: {'PASS' if v.passed else 'FAIL'} ({runs.wall_s:.1f} s)")
    cands, seed_v = tuple(done[:-1]), done[-1]
    passed = [c for c in cands if c.verdict.passed]
    chosen = passed[0] if passed else None
    lightest = min(passed, key=lambda c: c.design.total_mass) if passed else None
    least = min(passed, key=lambda c: c.design.stabiliser_damping) if passed else None
    hist = {"seed values": seed_v.runs}
    if chosen is not None:
        hist["chosen"] = chosen.runs
    study = {"name": found.study_name, "storage": found.storage, "n_trials": found.n_trials,
             "n_trials_this_run": found.n_trials_run, "n_feasible": found.n_feasible,
             "seed": seed, "sampler": "NSGAIISampler"}
    perf = {"trials_per_s": found.trials_per_s,
            "verification_simulated_s_per_wall_s": sim / max(wall, 1e-9),
            "verification_wall_s": wall}
    res = LateralResult(chosen=chosen, lightest=lightest, least_damped=least, seed=seed_v,
                        candidates=cands, front=found.front,
                        objective_speeds=tuple(map(float, speeds)),
                        verification_speeds=tuple(map(float, verification_speeds(
                            spec, None, quick))),
                        orbit_target=spec.orbit_target, initial=spec.initial,
                        cg_depth=spec.cg_depth, speed=spec.speed, study=study, performance=perf,
                        histories=hist, bare_buckling=bare)
    try:
        return replace(res, figures=draw_orbit_figure(res, Path(out_dir)))
    except Exception as exc:  # noqa: BLE001 - a figure never costs the design
        return replace(res, figure_error=str(exc))
