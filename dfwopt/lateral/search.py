"""The lateral design search: optuna (NSGA-II, two objectives, one constraint) on the linear
forced-orbit model, on the shared storage machinery of :mod:`dfwopt.search`.

Design variables, each on a log scale within the ``[lateral]`` bounds: per PPMD location its
mass ``mass_<i>`` (above the lightest that can meet the buckling margin, :func:`mass_floors`),
lateral stiffness ``k_<i>`` and lateral damping ``c_<i>``; the damping of every stabiliser
``stabiliser_damping``. Objectives: the total PPMD mass [kg] and the stabiliser
damping [N s/m], both minimised; constraints: the worst linear 1X orbit over the operating speeds
and every node, as a share of the node's clearance, at most ``orbit_target``
(:func:`~dfwopt.lateral.model.worst_orbit_ratio`), and the BHA's critical WOB at least
``min_buckling_margin`` times W_0 (:meth:`~dfwopt.lateral.model.LinearModel.buckling`: a
buckled BHA has no forced orbit; the PPMD weights move the critical WOB). The Pareto front of
the feasible trials holds both ends the stage reports: the lightest design and the least-damped
one.

One study per problem (:func:`study_name`, a hash of the objective's definition), so that the
same problem resumes the same study and workers (PostgreSQL storage) can join it
(:func:`run_worker`).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import optuna
from optuna.distributions import FloatDistribution

from .. import search
from dfwopt.models.drilling import Drilling
from dfwopt.core.errors import InfeasibleError, Violation
from dfwopt.core.schema import build, to_plain, without_none
from .model import LateralDesign, LinearModel, operating_speeds, scaled_ppmd
from .spec import LateralSpec

__all__ = ["study_name", "search_lateral", "run_worker", "design_of", "linear_objective",
           "linear_model", "candidate", "mass_floors",
           "LateralCandidate", "SearchOutcome", "ORBIT_CONSTRAINT", "BUCKLING_CONSTRAINT"]

ORBIT_CONSTRAINT = "orbit_ratio_minus_target"
BUCKLING_CONSTRAINT = "buckling_margin_shortfall"
_QUICK = dict(divisor=5, least=60)
_BATCH = 8


@dataclass(frozen=True)
class LateralCandidate:
    """A proposed design with its linear worst case (and, after verification, its verdict)."""

    design: LateralDesign
    orbit_ratio: float                       #: worst linear rho_max / c
    worst_speed: float                       #: [rad/s]
    worst_node: int
    source: str                              #: "lightest", "least damped", "seed", ...
    verdict: object = None
    runs: object = None                      #: verification.DesignRuns (not in to_dict)
    buckling: object = None                  #: its BHA's BucklingMargin at W_0

    def name(self) -> str:
        return (f"{self.source.replace(' ', '_')}_{self.design.total_mass:.0f}kg_"
                f"{self.design.stabiliser_damping:.3g}Nspm")

    def to_dict(self) -> dict:
        from dfwopt.core.units import rad_s_to_rpm
        d = self.design.to_dict()
        d |= {"source": self.source, "linear_orbit_over_clearance": self.orbit_ratio,
              "linear_worst_speed_rpm": rad_s_to_rpm(self.worst_speed),
              "linear_worst_node": self.worst_node,
              "verified": bool(self.verdict is not None and self.verdict.passed)}
        if self.buckling is not None:
            d["buckling"] = self.buckling.to_dict()
        if self.verdict is not None:
            d["verification"] = self.verdict.to_dict()
        if self.runs is not None:
            d["runs"] = [r.to_dict() for r in self.runs.runs]
        return d


@dataclass(frozen=True)
class SearchOutcome:
    candidates: tuple                        #: LateralCandidate, in verification order
    front: tuple                             #: LateralCandidate of the feasible Pareto front
    study_name: str
    storage: str
    n_trials: int
    n_trials_run: int
    n_feasible: int
    trials_per_s: float


def mass_floors(spec: LateralSpec, lin: LinearModel) -> list[float]:
    """Per PPMD, the lower end [kg] of its sampled mass: the lightest mass with which the BHA
    can still reach ``min_buckling_margin`` when every other PPMD is at its heaviest (bisection
    on a log scale to 0.1 %, the infeasible end kept), else the ``ppmd_mass`` bound.

    The critical WOB grows with every PPMD's weight (its geometric stiffness is positive
    semi-definite: less compression above it), so a lighter mass is infeasible whatever the
    others are: the floor prunes only infeasible designs. The lateral springs and dampers carry
    no static load and do not enter."""
    lo, hi = spec.ppmd_mass
    if spec.min_buckling_margin <= 0 or not spec.ppmds:
        return [lo] * len(spec.ppmds)

    def margin(j, m):
        ppmds = tuple(scaled_ppmd(p, m if i == j else hi, p.lateral_stiffness,
                                  p.lateral_damping) for i, p in enumerate(spec.ppmds))
        return lin.buckling(LateralDesign(1.0, ppmds)).margin_ratio

    out = []
    for j in range(len(spec.ppmds)):
        if margin(j, lo) >= spec.min_buckling_margin or \
                margin(j, hi) < spec.min_buckling_margin:
            out.append(lo)
            continue
        a, b = math.log(lo), math.log(hi)               # a infeasible, b feasible
        while b - a > 1e-3:
            c = 0.5 * (a + b)
            a, b = (a, c) if margin(j, math.exp(c)) >= spec.min_buckling_margin else (c, b)
        out.append(math.exp(a))
    return out


def _space(spec: LateralSpec, lin: LinearModel | None = None) -> dict:
    """The search space; with ``lin``, each PPMD's mass above its :func:`mass_floors`."""
    d = {"stabiliser_damping": FloatDistribution(*spec.stabiliser_damping, log=True)}
    floors = mass_floors(spec, lin) if lin is not None else [spec.ppmd_mass[0]] * len(spec.ppmds)
    for i in range(len(spec.ppmds)):
        d[f"mass_{i}"] = FloatDistribution(floors[i], spec.ppmd_mass[1], log=True)
        d[f"k_{i}"] = FloatDistribution(*spec.lateral_stiffness, log=True)
        d[f"c_{i}"] = FloatDistribution(*spec.lateral_damping, log=True)
    return d


def design_of(spec: LateralSpec, params: dict) -> LateralDesign:
    """The design of a trial's parameters (each PPMD keeps its axial tuning ratios)."""
    ppmds = tuple(scaled_ppmd(p, params[f"mass_{i}"], params[f"k_{i}"], params[f"c_{i}"])
                  for i, p in enumerate(spec.ppmds))
    return LateralDesign(float(params["stabiliser_damping"]), ppmds)


def _objective_speeds(spec: LateralSpec, quick: bool) -> np.ndarray:
    n = max(5, spec.n_objective_speeds // 2) if quick else spec.n_objective_speeds
    return operating_speeds(spec, n)


def _problem(spec: LateralSpec, drilling: Drilling, seed: int, quick: bool) -> dict:
    s = to_plain(spec)
    for k in ("n_trials", "n_verify", "limits", "n_verify_speeds", "initial", "ramp", "t_end",
              "window", "contact_stiffness", "contact_damping", "wall_friction",
              "friction_regularisation"):
        s.pop(k)        # effort and the simulator's physics: not the linear objective
    return {"dfwopt": "lateral/1", "spec": s, "drilling": to_plain(drilling), "seed": int(seed),
            "quick": bool(quick)}


def study_name(spec: LateralSpec, drilling: Drilling, seed: int = 0, quick: bool = False) -> str:
    """``lateral-HASH``: the same problem resumes the same study."""
    return search.hashed_study_name("lateral", _problem(spec, drilling, seed, quick))


def linear_objective(spec: LateralSpec, drilling: Drilling, speeds: np.ndarray):
    """The batched objective of :func:`dfwopt.search.run_trials`: ``([total mass, stabiliser
    damping], {orbit constraint})`` per trial; the orbit ratio is kept as a user attribute."""
    lin = linear_model(spec, drilling)

    def evaluate(param_list):
        out = []
        for p in param_list:
            d = design_of(spec, p)
            j, _, _ = lin.worst(d, speeds)
            b = lin.buckling(d).margin_ratio
            out.append(([d.total_mass, d.stabiliser_damping],
                        {ORBIT_CONSTRAINT: j - spec.orbit_target,
                         BUCKLING_CONSTRAINT: spec.min_buckling_margin - min(b, 1e300)}))
        return out

    return evaluate


def linear_model(spec: LateralSpec, drilling: Drilling) -> LinearModel:
    """The problem's :class:`~dfwopt.lateral.model.LinearModel` (W_0, the mud and the hole
    from the drilling section)."""
    return LinearModel(spec, drilling.bha.static_load, spec.hole_diameter(drilling.pdc.radius),
                       drilling.mud_density)


def candidate(spec: LateralSpec, drilling: Drilling, design: LateralDesign, source: str,
              speeds: np.ndarray, lin: LinearModel | None = None) -> LateralCandidate:
    """A design with its linear worst case over ``speeds`` and its buckling margin."""
    lin = lin or linear_model(spec, drilling)
    j, w, n = lin.worst(design, speeds)
    return LateralCandidate(design, j, w, n, source, buckling=lin.buckling(design))


def _constraint(t, name: str = ORBIT_CONSTRAINT) -> float:
    """A constraint of a finished trial (set by :func:`dfwopt.search.run_trials`; a trial of a
    study from before the buckling constraint has none: 0, met)."""
    v = t.system_attrs.get(f"constraints:{name}")
    if v is None:
        c = getattr(t, "constraints", None)
        if name != ORBIT_CONSTRAINT:
            return 0.0
        v = c[0] if c else math.inf
    return float(v)


def _feasible(t) -> bool:
    return _constraint(t) <= 0.0 and _constraint(t, BUCKLING_CONSTRAINT) <= 0.0


def search_lateral(spec: LateralSpec, drilling: Drilling, *, storage: str, seed: int = 0,
                   quick: bool = False, progress: bool = True) -> SearchOutcome:
    """Run (or resume) the study and rank its feasible trials into candidates.

    Candidates, in this order (distinct designs only, at most ``spec.n_verify``): the lightest
    feasible, the least damped feasible, the feasible trial nearest the ideal point (mass and
    damping each scaled to its range), the one with the smallest orbit.

    Raises
    ------
    InfeasibleError
        No trial meets the orbit target (names the best orbit ratio found).
    """
    import time
    search.require_pdc(drilling, "lateral")
    speeds = _objective_speeds(spec, quick)
    name = study_name(spec, drilling, seed, quick)
    st = search.open_storage(storage)
    target = search.trial_target(spec.n_trials, quick, **_QUICK)
    with search.quiet_optuna():
        study = search.open_study(name, st, directions=["minimize", "minimize"],
                                  problem=_problem(spec, drilling, seed, quick))
        study.sampler = search.nsga2_sampler(search.derived_seed(seed, search.n_done(study)))
        study.set_user_attr("dfwopt_target", target)
        t0 = time.perf_counter()
        ran = search.run_trials(study, _space(spec, linear_model(spec, drilling)),
                                linear_objective(spec, drilling, speeds),
                                target=target, batch=_BATCH, progress=progress,
                                desc="lateral search")
        rate = ran / max(time.perf_counter() - t0, 1e-9)
        trials = [t for t in study.get_trials(deepcopy=False)
                  if t.state == optuna.trial.TrialState.COMPLETE]
    feas = [t for t in trials if _feasible(t)]
    standing = [t for t in trials if _constraint(t, BUCKLING_CONSTRAINT) <= 0.0]
    if not standing:
        best = min(trials, key=lambda t: _constraint(t, BUCKLING_CONSTRAINT))
        short = _constraint(best, BUCKLING_CONSTRAINT)
        raise InfeasibleError("lateral", [Violation(
            "buckling_margin", short, "1",
            f"every trial's BHA buckles: the best critical WOB is "
            f"{spec.min_buckling_margin - short:.3g} x W_0 vs the required "
            f"{spec.min_buckling_margin:g}, mass {best.values[0]:.0f} kg")])
    if not feas:
        best = min(standing, key=_constraint)
        raise InfeasibleError("lateral", [Violation(
            "linear_orbit_over_clearance", _constraint(best), "1",
            f"best worst-case 1X orbit {_constraint(best) + spec.orbit_target:.3g} of the "
            f"clearance vs the target {spec.orbit_target:g} over "
            f"{len(speeds)} speeds, mass {best.values[0]:.0f} kg, stabiliser damping "
            f"{best.values[1]:.3g} N s/m")])
    m = np.array([t.values[0] for t in feas])
    c = np.array([t.values[1] for t in feas])
    lm, lc = np.log(m), np.log(c)
    scale = lambda a: (a - a.min()) / max(a.max() - a.min(), 1e-12)    # noqa: E731
    picks = [("lightest", int(np.argmin(m + 1e-9 * c))),
             ("least damped", int(np.argmin(c + 1e-9 * m))),
             ("balanced", int(np.argmin(scale(lm) + scale(lc)))),
             ("smallest orbit", int(np.argmin([_constraint(t) for t in feas])))]
    lin = linear_model(spec, drilling)
    seen, cands = set(), []
    for label, i in picks:
        if i in seen or len(cands) >= spec.n_verify:
            continue
        seen.add(i)
        cands.append(candidate(spec, drilling, design_of(spec, feas[i].params), label, speeds,
                               lin))
    nd = [t for t in feas if not any((u.values[0] <= t.values[0] and u.values[1] <= t.values[1]
                                      and (u.values[0] < t.values[0]
                                           or u.values[1] < t.values[1])) for u in feas)]
    front = tuple(LateralCandidate(design_of(spec, t.params), _constraint(t) + spec.orbit_target,
                                   math.nan, -1, f"trial {t.number}")
                  for t in sorted(nd, key=lambda t: t.values[0]))
    return SearchOutcome(tuple(cands), front, name, search.masked_url(storage), len(trials), ran,
                         len(feas), rate)


def run_worker(study: str, storage: str, n_trials: int | None = None, *,
               seed: int | None = None, progress: bool = True) -> int:
    """Join a lateral study as a worker (its problem is read from the study); returns the
    trials this worker finished."""
    with search.quiet_optuna():
        s = search.load_worker_study(study, storage)
        prob = search.problem_of(s)
        if prob.get("dfwopt") != "lateral/1":
            raise ValueError(f"study {study!r} is not a dfwopt lateral study")
        where = f"<study {study}>"
        spec = _spec_from_plain(prob["spec"], where)
        drilling = build(Drilling, prob["drilling"], where, "drilling")
        s.sampler = search.nsga2_sampler(seed if seed is not None else search.derived_seed(
            prob["seed"], search.n_done(s), os.getpid()))
        speeds = _objective_speeds(spec, prob["quick"])
        target = None if n_trials is not None else int(s.user_attrs.get("dfwopt_target", 0))
        return search.run_trials(s, _space(spec, linear_model(spec, drilling)),
                                 linear_objective(spec, drilling, speeds),
                                 n_trials=n_trials, target=target, batch=_BATCH,
                                 progress=progress, desc=f"worker {study}")


def _spec_from_plain(plain: dict, where: str) -> LateralSpec:
    """Rebuild the spec from its stored plain form (SI numbers; None entries dropped)."""
    return build(LateralSpec, without_none(plain), where, "lateral")
