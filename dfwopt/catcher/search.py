"""The catcher design search: optuna (multivariate TPE) over each radial catcher's support
stiffness and damping (log scales) and the clearance (within :func:`~dfwopt.catcher.model.clearance_bounds`),
every trial dropped in the whole disturbance set by the nonlinear drop simulation over
``search_duration`` (:func:`~dfwopt.catcher.verification.verify_designs`; a batch of trials in
one parallel simulator call).

Objective: the largest peak contact force over the static load rating, minimised; constraint:
the number of failing checks of the trial's drops (feasible at 0: no disallowed whirl, loads
under the ratings, stress under the allowable, no divergence). One study per problem
(:func:`study_name`), so the same problem resumes the same study.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import optuna
from optuna.distributions import FloatDistribution

from .. import search
from dfwopt.core.schema import to_plain
from .model import CatcherDesign
from .spec import CatcherSpec
from .verification import verify_designs

__all__ = ["SearchOutcome", "search_catchers", "study_name", "run_worker", "FAILING"]

FAILING = "failing_checks"
_BATCH = 4


@dataclass(frozen=True)
class SearchOutcome:
    """The ranked designs of the search and its figures: ``candidates`` (the best feasible
    trials, then the best infeasible ones when fewer are feasible), the study's name and
    storage, trial counts and the trials' drops per wall second."""

    candidates: tuple
    study_name: str
    storage: str
    n_trials: int
    n_trials_run: int
    n_feasible: int
    drops_per_s: float
    trials: tuple = ()          #: (support stiffness, damping, clearance, objective, failing)


def _space(spec: CatcherSpec, clearance_bounds) -> dict:
    return {"support_stiffness": FloatDistribution(*spec.support_stiffness_range, log=True),
            "support_damping": FloatDistribution(*spec.support_damping_range, log=True),
            "clearance": FloatDistribution(*clearance_bounds)}


def _problem(spec, amb_spec, rotor_key: dict, bounds, seed: int, quick: bool) -> dict:
    s = to_plain(spec)
    for k in ("n_trials", "n_verify", "duration", "support_stiffness", "support_damping",
              "clearance"):
        s.pop(k)
    return {"dfwopt": "catcher/1", "spec": s, "amb": {
        "spin_speed_rad_per_s": amb_spec.spin_speed,
        "min_operating_speed_rad_per_s": amb_spec.min_operating_speed,
        "coil_inductance_h": amb_spec.coil_inductance,
        "eccentricity_m": amb_spec.eccentricity}, "rotor": rotor_key,
        "clearance_bounds_m": list(bounds), "seed": int(seed), "quick": bool(quick)}


def study_name(spec, amb_spec, rotor_key, bounds, seed: int = 0, quick: bool = False) -> str:
    """``catcher-HASH``: the same problem resumes the same study."""
    return search.hashed_study_name("catcher", _problem(spec, amb_spec, rotor_key, bounds,
                                                        seed, quick))


def _design(p: dict, source: str) -> CatcherDesign:
    return CatcherDesign(float(p["support_stiffness"]), float(p["support_damping"]),
                         float(p["clearance"]), source)


def search_catchers(spec: CatcherSpec, amb_spec, model, motion, *, storage: str,
                    clearance_bounds, allowable_stress: float, amb_peak_orbit, rotor_key: dict,
                    n_trials: int, duration: float, n_verify: int, seed: int = 0,
                    quick: bool = False, progress: bool = True) -> SearchOutcome:
    """Run (or resume) the search and rank its trials (module docstring)."""
    name = study_name(spec, amb_spec, rotor_key, clearance_bounds, seed, quick)
    st = search.open_storage(storage)
    wall = [0.0, 0]

    def evaluate(param_list):
        designs = [_design(p, "search") for p in param_list]
        t0 = time.perf_counter()
        res = verify_designs(spec, amb_spec, model, designs, motion, duration=duration,
                             allowable_stress=allowable_stress, amb_peak_orbit=amb_peak_orbit,
                             record_dt=5e-4)
        wall[0] += time.perf_counter() - t0
        wall[1] += sum(len(r.runs) for r in res)
        out = []
        for r in res:
            ratio = max((m["static_load_ratio"] for m in r.metrics), default=math.inf)
            n_fail = float(len(r.verdict.failing) + (1 if r.verdict.diverged else 0))
            out.append(([ratio if math.isfinite(ratio) else 1e6], {FAILING: n_fail}))
        return out

    with search.quiet_optuna():
        study = search.open_study(name, st, directions=["minimize"],
                                  problem=_problem(spec, amb_spec, rotor_key, clearance_bounds,
                                                   seed, quick))
        study.sampler = search.tpe_sampler(search.derived_seed(seed, search.n_done(study)))
        study.set_user_attr("dfwopt_target", int(n_trials))
        ran = search.run_trials(study, _space(spec, clearance_bounds), evaluate,
                                target=n_trials, batch=_BATCH, progress=progress,
                                desc="catcher search",
                                shown=("least peak load / C_0 passing", "", ".3g"))
        trials = [t for t in study.get_trials(deepcopy=False)
                  if t.state == optuna.trial.TrialState.COMPLETE]

    def failing(t) -> float:
        v = t.system_attrs.get(f"constraints:{FAILING}")
        if v is None:
            c = getattr(t, "constraints", None)
            v = c[0] if c else math.inf
        return float(v)

    ranked = sorted(trials, key=lambda t: (failing(t) > 0, failing(t), t.values[0]))
    cands, seen = [], set()
    for t in ranked:
        key = tuple(round(math.log(t.params[k]), 6) for k in ("support_stiffness",
                                                               "support_damping", "clearance"))
        if key in seen:
            continue
        seen.add(key)
        cands.append(_design(t.params, f"trial {t.number}"))
        if len(cands) >= n_verify:
            break
    table = tuple((t.params["support_stiffness"], t.params["support_damping"],
                   t.params["clearance"], t.values[0], failing(t)) for t in trials)
    return SearchOutcome(tuple(cands), name, search.masked_url(storage), len(trials), ran,
                         sum(failing(t) <= 0 for t in trials),
                         wall[1] / max(wall[0], 1e-9), table)


def run_worker(study: str, storage: str, n_trials: int | None = None, *,
               seed: int | None = None, progress: bool = True) -> int:
    """What a worker does with a catcher study: nothing, and it says so (returns 0 trials).

    The catcher search's trials drop the rotor on the housing motion the AMB stage levitated
    it in, which lives in the solving process, not in the storage; so the search runs there
    alone, and a worker following a run (``dfwopt worker --run``) passes over it to the run's
    next study.

    Raises
    ------
    ValueError
        No such study, or not a catcher study.
    """
    import sys
    with search.quiet_optuna():
        s = search.load_worker_study(study, storage)
        if search.problem_of(s).get("dfwopt") != "catcher/1":
            raise ValueError(f"study {study!r} is not a dfwopt catcher study")
    print(f"worker: study {study}: the catcher search runs in its solving process only (its "
          "drops need the AMB stage's housing motion); nothing to do here", file=sys.stderr)
    return 0
