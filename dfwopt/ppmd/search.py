"""The PPMD searches (optuna on the Chebyshev spectral abscissa) and their ranking.

One optuna study per problem (:func:`study_name`, a hash of the objective's definition, so that
the same problem resumes the same study and workers can join it: :func:`run_worker`). The
objective is :func:`linear_objective` (batched: every design of a batch at every operating point
in one Chebyshev call); :func:`search_ppmd` runs the study and :func:`_rank` turns its trials
into candidates for verification (min_mass: the bisection of :func:`min_mass_design`).
The searches with the simulation in the loop (:func:`min_mass_by_simulation`,
:func:`robust_by_simulation`) keep their trials in a study of their own in the same storage
(``ppmd-sim-OBJECTIVE-HASH``, :func:`open_simulation_study`), which workers join too.

This module holds the searches only; which of them runs when, and the verification of their
candidates, is the stage's orchestration (:func:`dfwopt.ppmd.stage.run_ppmd_stage`).
"""
from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import dataclass, replace

import numpy as np
import optuna
from optuna.distributions import FloatDistribution
from scipy.optimize import minimize, minimize_scalar

from .. import search
from dfwopt.models.lumped.params import BHA, PPMD, ppmd_physical
from dfwopt.models.drilling import Drilling
from dfwopt.models.bits import PDCBit
from dfwopt.core.units import rad_s_to_rpm
from dfwopt.core.errors import InfeasibleError, Violation
from dfwopt.core.schema import build, to_plain
from .model import abscissa_table, envelope_points, no_ppmd_abscissa, ppmd_from_ratios, ratios
from .result import PPMDCandidate, TuningSearch
from .spec import PPMDSpec

__all__ = ["study_name", "create_study", "search_ppmd", "run_worker", "min_mass_design",
           "create_simulation_study", "open_simulation_study",
           "min_mass_by_simulation", "robust_by_simulation", "robust_simulation_search",
           "simulation_search_applies",
           "linear_objective", "candidate", "SearchOutcome", "MASS_LADDER",
           "DISTINCT_LOG", "DETUNE"]

_MARGIN = "abscissa_plus_margin_per_s"      #: min_mass constraint: alpha + margin <= 0
#: quick: a sixth of the trials, at least 30
_QUICK = dict(divisor=6, least=30)


def _space(spec: PPMDSpec) -> dict[str, FloatDistribution]:
    d = {}
    if spec.kind != "robust":
        d["mass_ratio"] = FloatDistribution(*spec.mass_ratio, log=True)
    d["natural_frequency"] = FloatDistribution(*spec.natural_frequency, log=True)
    d["damping_ratio"] = FloatDistribution(*spec.damping_ratio, log=True)
    if spec.torsional:
        d["torsional_natural_frequency"] = FloatDistribution(*spec.torsional_natural_frequency,
                                                             log=True)
        d["torsional_damping_ratio"] = FloatDistribution(*spec.torsional_damping_ratio, log=True)
    return d


def _design(spec: PPMDSpec, bha: BHA, params: dict) -> PPMD:
    mu = params.get("mass_ratio", spec.mass_budget_ratio)
    return ppmd_from_ratios(bha, mu, params["natural_frequency"], params["damping_ratio"],
                            params.get("torsional_natural_frequency"),
                            params.get("torsional_damping_ratio"))


def _points(spec: PPMDSpec, bit: PDCBit, quick: bool) -> np.ndarray:
    if spec.kind == "min_mass":
        kc = spec.formation_stiffness if spec.formation_stiffness is not None else bit.k_c
        return np.array([[spec.speed, kc]])
    grid = (3, 3) if quick else spec.envelope_grid
    return envelope_points(spec.speed_range, spec.formation_stiffness_range, grid)


def _problem(spec: PPMDSpec, drilling: Drilling, seed: int, quick: bool) -> dict:
    """JSON-able definition of the objective (stored in the study; hashed for its name)."""
    s = to_plain(spec)
    for k in ("n_trials", "n_verify", "thresholds", "verification",  # not the objective
              "robustness_damping", "bifurcation"):
        s.pop(k)
    return {"dfwopt": "ppmd/1", "spec": s, "drilling": to_plain(drilling), "seed": int(seed),
            "quick": bool(quick)}


def study_name(spec: PPMDSpec, drilling: Drilling, seed: int = 0, quick: bool = False) -> str:
    """The study name of a problem: ``ppmd-KIND-HASH``; the same problem resumes the same study."""
    return search.hashed_study_name(f"ppmd-{spec.kind}", _problem(spec, drilling, seed, quick))


def _sampler(spec: PPMDSpec, seed: int) -> optuna.samplers.BaseSampler:
    # min_mass: TPE reads each trial's constraint (set by search.run_trials) on its own
    return search.nsga2_sampler(seed) if spec.kind == "pareto" else search.tpe_sampler(seed)


def _directions(spec: PPMDSpec) -> list[str]:
    return ["minimize", "minimize"] if spec.kind == "pareto" else ["minimize"]


def _shown(spec: PPMDSpec):
    """How the search's progress bar names its best value: the linear objective of the search
    (the best trial's, before any verification), in the report's format."""
    if spec.kind == "robust":
        return ("best linear worst abscissa", "1/s", "+.3f")
    if spec.kind == "min_mass":
        return ("lightest mass ratio meeting the margin", "", ".4f")
    return None


def linear_objective(spec: PPMDSpec, drilling: Drilling, points: np.ndarray):
    """The batched objective of :func:`search.run_trials` for this problem: the worst linear
    spectral abscissa over ``points`` of each design (and its mass ratio, by kind)."""
    bha, bit = drilling.bha, drilling.pdc

    def evaluate(param_list):
        designs = [_design(spec, bha, p) for p in param_list]
        worst = abscissa_table(bha, bit, designs, points,
                               linearise_delay=spec.linearise_delay).max(axis=1)
        out = []
        for p, a in zip(param_list, worst):
            if spec.kind == "min_mass":
                out.append(([p["mass_ratio"]], {_MARGIN: a + spec.margin}))
            elif spec.kind == "robust":
                out.append(([a], None))
            else:
                out.append(([p["mass_ratio"], a], None))
        return out

    return evaluate


@dataclass(frozen=True)
class SearchOutcome:
    """What a search found, before verification: ranked candidates and the study's record."""

    kind: str
    points: np.ndarray                       #: (n, 2) speed [rad/s], k_c [N/m] of the objective
    candidates: tuple                        #: tuple[PPMDCandidate], best first
    front: tuple                             #: pareto: tuple[PPMDCandidate], by mass
    no_ppmd_abscissa: np.ndarray             #: (n,) bare BHA at the points [1/s]
    study_name: str
    storage: str
    n_trials: int
    n_trials_run: int
    #: min_mass: the simulation-in-the-loop search's tunings at the found mass (None: it did
    #: not run or found nothing)
    simulation: TuningSearch | None = None


def candidate(spec: PPMDSpec, drilling: Drilling, points, design: PPMD | None,
              source: str) -> PPMDCandidate:
    """``design`` as a candidate: its worst linear abscissa [1/s] over ``points`` (speed
    [rad/s], k_c [N/m]) and where it is worst; ``source`` says where it came from."""
    a = abscissa_table(drilling.bha, drilling.pdc, [design], points,
                       linearise_delay=spec.linearise_delay)[0]
    j = int(np.argmax(a))
    return PPMDCandidate(design, float(a[j]), (float(points[j, 0]), float(points[j, 1])), source)


class _Tuner:
    """Re-tune a PPMD of fixed mass ratio: Nelder-Mead on the log tuning (natural frequency,
    damping ratio [, torsional pair]) minimising the worst abscissa over ``points``."""

    def __init__(self, spec: PPMDSpec, drilling: Drilling, points: np.ndarray):
        self.spec, self.bha, self.bit, self.points = spec, drilling.bha, drilling.pdc, points
        self.keys = [k for k in _space(spec) if k != "mass_ratio"]
        self.lo = np.log([getattr(spec, k)[0] for k in self.keys])
        self.hi = np.log([getattr(spec, k)[1] for k in self.keys])

    def x0(self, params: dict) -> np.ndarray:
        return np.log([params[k] for k in self.keys])

    def design(self, mu: float, x: np.ndarray) -> PPMD:
        p = dict(zip(self.keys, np.exp(np.clip(x, self.lo, self.hi))), mass_ratio=mu)
        return _design(self.spec, self.bha, p)

    def alpha(self, mu: float, x: np.ndarray) -> float:
        return float(abscissa_table(self.bha, self.bit, [self.design(mu, x)], self.points,
                                    linearise_delay=self.spec.linearise_delay)[0].max())

    def tune(self, mu: float, x0: np.ndarray, maxfev: int = 120) -> tuple[np.ndarray, float]:
        r = minimize(lambda x: self.alpha(mu, x), x0, method="Nelder-Mead",
                     options={"xatol": 2e-3, "fatol": 1e-4, "maxfev": maxfev})
        x = np.clip(r.x, self.lo, self.hi)
        return x, self.alpha(mu, x)


def min_mass_design(spec: PPMDSpec, drilling: Drilling, start: dict, points: np.ndarray, *,
                    rtol: float = 5e-3) -> tuple[PPMD | None, bool, float]:
    """Refine a min_mass trial: bisection on the mass ratio, tuning re-optimised.

    At each mass ratio the tuning (log natural frequency, log damping ratio, and the torsional
    pair when designed) that minimises the abscissa is found by Nelder-Mead from the last
    feasible tuning; the bisection keeps the lightest mass whose best tuning meets the margin,
    to relative tolerance ``rtol``. It assumes that the best achievable abscissa falls as the
    mass grows (true of every case checked; the result is re-evaluated either way).

    Returns
    -------
    design : PPMD or None
        None when even the re-tuned ``start`` misses the margin.
    bound : bool
        The lower search bound on the mass ratio binds.
    alpha : float
        Abscissa [1/s] of the returned design (or of the re-tuned start when None).
    """
    tuner = _Tuner(spec, drilling, points)
    mu_hi = start["mass_ratio"]
    x_hi, a_hi = tuner.tune(mu_hi, tuner.x0(start))
    if a_hi > -spec.margin:
        return None, False, a_hi
    mu_lo = spec.mass_ratio[0]
    x_lo, a_lo = tuner.tune(mu_lo, x_hi)
    bound = a_lo <= -spec.margin
    if bound:
        mu_hi, x_hi, a_hi = mu_lo, x_lo, a_lo
    while not bound and mu_hi - mu_lo > rtol * mu_hi:
        mid = math.sqrt(mu_lo * mu_hi) if mu_hi / mu_lo > 2 else 0.5 * (mu_lo + mu_hi)
        x, a = tuner.tune(mid, x_hi, maxfev=60)   # warm start: a short local re-tune
        if a <= -spec.margin:
            mu_hi, x_hi, a_hi = mid, x, a
        else:
            mu_lo = mid
    return tuner.design(mu_hi, x_hi), bound, a_hi


def search_ppmd(spec: PPMDSpec, drilling: Drilling, *, storage: str | None,
                seed: int = 0, quick: bool = False, progress: bool = True,
                in_memory: bool = False, require_margin: bool = True) -> SearchOutcome:
    """Run (or resume) the search of ``spec`` and rank its candidates; no verification.

    Parameters
    ----------
    spec : PPMDSpec
    drilling : Drilling
        ``bit`` must be ``"pdc"``.
    storage : str or None
        Storage URL (``sqlite:///...``, ``postgresql://...``). Required unless ``in_memory``.
    seed : int
        Sampler seed; the same seed and problem give the same trials.
    quick : bool
        A sixth of the trials (at least 30) and a 3 x 3 envelope grid.
    progress : bool
        tqdm bar on stderr.
    in_memory : bool
        Keep the study in memory (parameter studies that run many short searches).
    require_margin : bool
        robust: raise InfeasibleError when the best design misses the margin (default);
        False: return it anyway (parameter studies mapping where the margin is lost).

    Raises
    ------
    InfeasibleError
        No design meets the margin within the bounds (names the constraint and by how much).
    """
    search.require_pdc(drilling, "ppmd")
    bha, bit = drilling.bha, drilling.pdc
    points = _points(spec, bit, quick)
    bare = no_ppmd_abscissa(bha, bit, points, linearise_delay=spec.linearise_delay)
    name = study_name(spec, drilling, seed, quick)
    shown = "memory" if in_memory else search.masked_url(storage)
    if spec.kind == "min_mass" and bare.max() <= -spec.margin:
        none = PPMDCandidate(None, float(bare.max()), tuple(map(float, points[0])), "no ppmd")
        return SearchOutcome(spec.kind, points, (none,), (), bare, name, shown, 0, 0)

    st = optuna.storages.InMemoryStorage() if in_memory else search.open_storage(storage)
    with search.quiet_optuna():
        study = _open(spec, drilling, st, seed, quick)
        study.sampler = _sampler(spec, search.derived_seed(seed, search.n_done(study)))
        if progress:
            print(f"ppmd: study {name} in {shown} ({spec.kind}); "
                  f"{search.worker_hint(name, storage)}", file=sys.stderr)
        ran = search.run_trials(study, _space(spec), linear_objective(spec, drilling, points),
                                target=search.trial_target(spec.n_trials, quick, **_QUICK),
                                batch=_batch(spec), shown=_shown(spec),
                                progress=progress, desc=f"ppmd {spec.kind}")
        trials = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    cands, front = _rank(spec, drilling, points, study, trials, require_margin)
    return SearchOutcome(spec.kind, points, tuple(cands), tuple(front), bare, name, shown,
                         len(trials), ran)


def _sim_problem(spec: PPMDSpec, drilling: Drilling, objective: str, point, start: dict,
                 settings: dict) -> dict:
    """JSON-able definition of a simulation-in-the-loop search (stored in its study; hashed for
    its name): the section (with its disturbance set), the drilling section, the point(s), the
    start (the linear search's design) and the search's settings."""
    s = to_plain(spec)
    for k in ("n_trials", "n_verify", "robustness_damping", "bifurcation"):   # not the search
        s.pop(k)
    return json.loads(json.dumps(
        {"dfwopt": "ppmd-sim/1", "objective": objective, "spec": s,
         "drilling": to_plain(drilling), "point": point, "start": start,
         "settings": settings}))


def _lightest_kwargs(spec: PPMDSpec, settings: dict | None) -> dict:
    kw = dict(max_mass_ratio=float(spec.mass_ratio[1]),
              natural_frequency_bounds=[float(x) for x in spec.natural_frequency],
              damping_ratio_bounds=[float(x) for x in spec.damping_ratio],
              linearise_delay=bool(spec.linearise_delay))
    return kw | dict(settings or {})


def open_simulation_study(spec: PPMDSpec, drilling: Drilling, objective: str, point, start: dict,
                          settings: dict, storage: str | None) -> optuna.Study:
    """Create or resume the study of a simulation-in-the-loop search (``ppmd-sim-OBJECTIVE-
    HASH``; in memory when ``storage`` is None). Workers join it with ``dfwopt worker``."""
    problem = _sim_problem(spec, drilling, objective, point, start, settings)
    name = search.hashed_study_name(f"ppmd-sim-{objective}", problem)
    st = optuna.storages.InMemoryStorage() if storage is None else search.open_storage(storage)
    with search.quiet_optuna():
        return search.open_study(name, st, directions=["minimize"], problem=problem)


def _min_mass_start(drilling: Drilling, found: SearchOutcome) -> dict:
    r = ratios(drilling.bha, found.candidates[0].ppmd)
    return {"mass_ratio": float(r["mass_ratio"]),
            "tuning": [float(r["natural_frequency_rad_per_s"]), float(r["damping_ratio"])]}


def create_simulation_study(spec: PPMDSpec, drilling: Drilling, found: SearchOutcome,
                            storage: str, *, settings: dict | None = None) -> str | None:
    """Create (or find) the study of :func:`min_mass_by_simulation` for a linear search's
    outcome, without simulating; returns its name (None: ``spec`` has no such search: not
    min_mass, torsional, or no PPMD needed). Workers (:func:`run_worker`) can then join it;
    the stage with the same problem and storage reads what they stored. Whether the linear
    minimum passes the set is not checked here (the stage checks it first)."""
    if not simulation_search_applies(spec, found):
        return None
    study = open_simulation_study(spec, drilling, "min_mass",
                                  [float(x) for x in found.points[0]],
                                  _min_mass_start(drilling, found),
                                  _lightest_kwargs(spec, settings), storage)
    return study.study_name


def simulation_search_applies(spec: PPMDSpec, found: SearchOutcome) -> bool:
    """Whether ``spec`` has a min_mass search with the simulation in the loop for the linear
    search's outcome ``found``: min_mass, not torsional (the simulated search tunes the axial
    absorber only) and a PPMD needed."""
    return (spec.kind == "min_mass" and not spec.torsional
            and found.candidates[0].ppmd is not None)


def min_mass_by_simulation(spec: PPMDSpec, drilling: Drilling, found: SearchOutcome, *,
                           storage: str | None = None, settings: dict | None = None,
                           progress: bool = False) -> SearchOutcome:
    """min_mass with the simulation in the loop: the lightest PPMD that meets the linear margin
    AND passes ``[ppmd.verification]``'s disturbance set.

    From the linear search's lightest design (``found.candidates[0]``: its mass and tuning),
    :func:`dfwopt.ppmd.lightest.lightest_verified_ppmd` searches the tuning at each mass against
    the simulation (the linear abscissa as the filter; every candidate of a round in one
    simulator call). Candidates: the design found (verified), then the linear lightest (for the
    record). ``found`` unchanged when :func:`simulation_search_applies` is False. Whether the
    linear lightest already passes is the stage's question (it asks it first,
    :func:`dfwopt.ppmd.stage.run_ppmd_stage`).

    ``storage``: the search keeps one trial per probed mass in an optuna study there
    (:func:`create_simulation_study`; None: in memory), so that a re-run reads the rounds
    already done and ``dfwopt worker`` processes can share the rounds. ``settings``: keyword
    arguments of ``lightest_verified_ppmd`` that override its defaults (tests: smaller grids).
    """
    from dfwopt.ppmd.lightest import lightest_verified_ppmd
    if not simulation_search_applies(spec, found):
        return found
    lin = found.candidates[0]
    point = tuple(map(float, found.points[0]))
    start = _min_mass_start(drilling, found)
    kw = _lightest_kwargs(spec, settings)
    study = None
    if storage is not None:
        study = open_simulation_study(spec, drilling, "min_mass", list(point), start, kw, storage)
        if progress:
            _announce(study.study_name, storage)
    with search.quiet_optuna():
        out = lightest_verified_ppmd(drilling.bha, drilling.pdc, point, spec.verification,
                                     margin=spec.margin, start_mass_ratio=start["mass_ratio"],
                                     start_tuning=tuple(start["tuning"]), study=study, **kw)
    lin = replace(lin, source=lin.source + "; the linear minimum")
    if out.design is None:
        return replace(found, candidates=(lin,))
    lo, hi = out.mass_bracket_kg
    sim = candidate(spec, drilling, found.points, out.design,
                    f"simulation in the loop: lightest passing mass in ({lo:.0f}, {hi:.0f}] kg, "
                    f"{out.n_simulated} runs in {out.n_rounds} simulator calls")
    return replace(found, candidates=(sim, lin),
                   simulation=_tuning_search(drilling.bha, out.design.mass / drilling.bha.mass,
                                             out.tunings, out.status, out.design,
                                             "" if study is None else study.study_name,
                                             out.n_simulated))


def _tuning_search(bha: BHA, mass_ratio: float, tunings, status, accepted: PPMD | None,
                   study: str, n_simulated: int) -> TuningSearch:
    """The tunings ((natural frequency, damping ratio) at ``mass_ratio``) of a simulation-in-
    the-loop search as a :class:`TuningSearch` of (mass, k, c), the accepted one located."""
    designs = [tuple(float(x) for x in ppmd_physical(bha.mass, mass_ratio, w, z))
               for w, z in tunings]
    acc = None
    if accepted is not None and designs:
        ref = (accepted.mass, accepted.stiffness, accepted.damping)
        acc = min(range(len(designs)), key=lambda i: max(
            abs(designs[i][j] - ref[j]) / ref[j] for j in (1, 2)))
    return TuningSearch("simulation_search", tuple(designs), tuple(status), acc, study,
                        int(n_simulated))


def _announce(name: str, storage: str) -> None:
    print(f"ppmd: simulation-in-the-loop study {name} in {search.masked_url(storage)}; "
          f"{search.worker_hint(name, storage)}", file=sys.stderr)


def _robust_tunings(spec: PPMDSpec, w0: float, z0: float) -> list[tuple[float, float]]:
    return [(w, z) for w in np.geomspace(0.5 * w0, 2.0 * w0, 21)
            for z in np.geomspace(0.25 * z0, 4.0 * z0, 9)
            if spec.natural_frequency[0] <= w <= spec.natural_frequency[1]
            and spec.damping_ratio[0] <= z <= spec.damping_ratio[1]]


def _robust_envelope(spec: PPMDSpec, drilling: Drilling, points, verification_points,
                     start: dict, study, poll_s: float = 0.5):
    from dfwopt.ppmd.lightest import verified_tuning_over_envelope
    tunings = _robust_tunings(spec, *start["tuning"])
    with search.quiet_optuna():
        out = verified_tuning_over_envelope(
            drilling.bha, drilling.pdc, spec.mass_budget_ratio, points, verification_points,
            spec.verification, margin=spec.margin, tunings=tunings,
            linearise_delay=spec.linearise_delay, study=study, poll_s=poll_s)
    return out, len(tunings)


def robust_by_simulation(spec: PPMDSpec, drilling: Drilling, found: SearchOutcome,
                         verification_points, *, storage: str | None = None,
                         progress: bool = False) -> PPMDCandidate | None:
    """robust with the simulation in the loop, when no linear candidate passed: the tunings of
    the budget mass on a grid around the linear optimum (natural frequency x0.5-2, damping
    ratio x0.25-4), filtered by the worst linear abscissa over the envelope grid, screened by
    the start-up and verified by ``[ppmd.verification]`` at the verification points
    (:func:`dfwopt.ppmd.lightest.verified_tuning_over_envelope`). None: none passed.
    ``storage``: its two steps are kept as trials of an optuna study there (a re-run reads
    them; ``dfwopt worker`` can join it), as for :func:`min_mass_by_simulation`."""
    return robust_simulation_search(spec, drilling, found, verification_points,
                                    storage=storage, progress=progress)[0]


def robust_simulation_search(spec: PPMDSpec, drilling: Drilling, found: SearchOutcome,
                             verification_points, *, storage: str | None = None,
                             progress: bool = False
                             ) -> tuple[PPMDCandidate | None, TuningSearch | None]:
    """:func:`robust_by_simulation` with its record: ``(candidate or None, the tunings it
    searched and what became of each)``; the record is None when the search does not apply
    (not robust, torsional, no PPMD)."""
    best = found.candidates[0]
    if spec.kind != "robust" or spec.torsional or best.ppmd is None:
        return None, None
    r = ratios(drilling.bha, best.ppmd)
    start = {"mass_ratio": float(spec.mass_budget_ratio),
             "tuning": [float(r["natural_frequency_rad_per_s"]), float(r["damping_ratio"])]}
    points = [[float(x) for x in p] for p in np.asarray(found.points)]
    vpoints = [[float(x) for x in p] for p in verification_points]
    study = None
    if storage is not None:
        study = open_simulation_study(spec, drilling, "robust",
                                      {"grid": points, "verification": vpoints}, start, {},
                                      storage)
        if progress:
            _announce(study.study_name, storage)
    out, n = _robust_envelope(spec, drilling, points, vpoints, start, study)
    rec = _tuning_search(drilling.bha, spec.mass_budget_ratio, out.tunings, out.status,
                         out.design, "" if study is None else study.study_name,
                         out.n_simulated)
    if out.design is None:
        return None, rec
    return candidate(spec, drilling, found.points, out.design,
                     f"simulation in the loop: {out.n_passed} of {n} tunings passed, "
                     f"{out.n_simulated} runs"), rec


def _batch(spec: PPMDSpec) -> int:
    return 8 if spec.kind == "pareto" else 1          # NSGA-II: part of a generation at once


def _open(spec, drilling, storage, seed, quick) -> optuna.Study:
    study = search.open_study(study_name(spec, drilling, seed, quick), storage,
                              directions=_directions(spec),
                              problem=_problem(spec, drilling, seed, quick))
    study.set_user_attr("dfwopt_target", search.trial_target(spec.n_trials, quick, **_QUICK))
    return study


def create_study(spec: PPMDSpec, drilling: Drilling, storage: str, *, seed: int = 0,
                 quick: bool = False) -> str:
    """Create (or find) the study of a problem in ``storage`` without running trials.

    Returns its name; workers (:func:`run_worker`) can then join it. The stage run with the
    same problem, seed and storage uses the same study.
    """
    search.require_pdc(drilling, "ppmd")
    with search.quiet_optuna():
        return _open(spec, drilling, search.open_storage(storage), seed, quick).study_name


#: min_mass: the candidates after the lightest are heavier by this factor each (re-tuned), so
#: that a design the simulation rejects (e.g. a large-amplitude bit-bounce cycle that coexists
#: with the linearly stable state) is followed by sturdier ones, not by near-copies.
MASS_LADDER = 1.25
#: robust: candidates differ from each other by at least this in some log-parameter.
DISTINCT_LOG = 0.1
#: robust: after the refined optimum, detuned variants of it (natural frequency x these, the
#: damping ratio re-tuned) are proposed while they still meet the margin: in the simulator a
#: start-up often ends in a large bit-bounce cycle that the linear optimum does not quench
#: while a somewhat higher tuning does (min_mass_curve study). An ordering of the candidates
#: for verification, not a change of the objective.
DETUNE = (1.05, 1.1, 1.15, 1.2, 1.25, 1.3)


def _rank(spec, drilling, points, study, trials, require_margin=True):
    """Candidates best first (``n_verify`` of them, distinct), and the pareto front.

    min_mass: the refined lightest design, then a ladder of heavier re-tuned ones
    (:func:`_rank_min_mass`). robust: the best tunings that meet the margin and differ by
    ``DISTINCT_LOG`` (:func:`_rank_robust`). pareto: front points that meet the margin, the
    lightest first, then spaced by ``MASS_LADDER`` in mass (:func:`_rank_pareto`).
    Raises InfeasibleError when nothing meets the margin.
    """
    if not trials:
        raise InfeasibleError("ppmd", [], "the study holds no completed trial")
    if spec.kind == "min_mass":
        return _rank_min_mass(spec, drilling, points, trials), []
    if spec.kind == "robust":
        return _rank_robust(spec, drilling, points, trials, require_margin), []
    return _rank_pareto(spec, drilling, points, study)


def _rank_min_mass(spec, drilling, points, trials) -> list[PPMDCandidate]:
    """The lightest feasible trial refined by :func:`min_mass_design`, then a ladder of heavier
    re-tuned designs (``MASS_LADDER`` apart)."""
    bha, k = drilling.bha, spec.n_verify
    feas = sorted((t for t in trials if t.constraints.get(_MARGIN, math.inf) <= 0),
                  key=lambda t: t.params["mass_ratio"])
    if feas:
        start = feas[0].params
    else:   # no trial met the margin: re-tune the closest one at the heaviest mass allowed
        t = min(trials, key=lambda t: t.constraints.get(_MARGIN, math.inf))
        start = dict(t.params, mass_ratio=spec.mass_ratio[1])
    best, bound, alpha = min_mass_design(spec, drilling, start, points)
    if best is None:
        raise InfeasibleError("ppmd", [Violation(
            "spectral_abscissa", alpha + spec.margin, "per_s",
            f"best abscissa {alpha:.4g} 1/s vs required <= {-spec.margin:g} "
            f"at {rad_s_to_rpm(points[0, 0]):.4g} rpm, k_c {points[0, 1] / 1e6:.4g} MN/m, "
            f"with mass ratio <= {spec.mass_ratio[1]:g}")])
    cands = [candidate(spec, drilling, points, best, "refined" + (
        " (mass_ratio lower bound binds)" if bound else ""))]
    tuner = _Tuner(spec, drilling, points)
    mu, x = best.mass / bha.mass, tuner.x0(_params(spec, bha, best))
    while len(cands) < k and mu < spec.mass_ratio[1]:
        mu = min(mu * MASS_LADDER, spec.mass_ratio[1])
        x, _ = tuner.tune(mu, x)
        cands.append(candidate(spec, drilling, points, tuner.design(mu, x),
                               f"refined, {mu / (best.mass / bha.mass):.3g} x lightest"))
    return cands


def _rank_robust(spec, drilling, points, trials, require_margin=True) -> list[PPMDCandidate]:
    """The best trial polished by Nelder-Mead, its detuned variants (``DETUNE``) that still meet
    the margin, then the best distinct trials (``DISTINCT_LOG`` apart)."""
    bha, k = drilling.bha, spec.n_verify
    ordered = sorted(trials, key=lambda t: t.value)
    tuner = _Tuner(spec, drilling, points)       # a local polish of the best trial
    x, _ = tuner.tune(spec.mass_budget_ratio, tuner.x0(ordered[0].params))
    mu = spec.mass_budget_ratio
    cands = [candidate(spec, drilling, points, tuner.design(mu, x),
                       f"refined trial {ordered[0].number}")]
    for fw in DETUNE:
        if len(cands) >= k:
            break
        xv = x.copy()
        xv[0] += math.log(fw)                     # natural frequency fixed, damping re-tuned
        r = minimize_scalar(lambda z: tuner.alpha(mu, np.r_[xv[0], z, xv[2:]]),
                            bounds=(tuner.lo[1], tuner.hi[1]), method="bounded",
                            options={"xatol": 1e-2, "maxiter": 25})
        xv[1] = r.x
        c = candidate(spec, drilling, points, tuner.design(mu, xv),
                      f"refined, natural frequency x{fw:g}, damping re-tuned")
        if c.worst_abscissa <= -spec.margin:
            cands.append(c)
    chosen = [(None, x)]
    for t in ordered:
        if len(cands) + len(chosen) - 1 >= k:
            break
        xt = np.log(list(t.params.values()))
        meets = t.value <= -spec.margin or not require_margin
        if meets and all(np.abs(xt - c).max() >= DISTINCT_LOG for _, c in chosen):
            chosen.append((t, xt))
    cands += [candidate(spec, drilling, points, _design(spec, bha, t.params),
                        f"trial {t.number}") for t, _ in chosen[1:]]
    if require_margin and cands[0].worst_abscissa > -spec.margin:
        raise InfeasibleError("ppmd", [_envelope_violation(spec, cands[0].worst_abscissa,
                                                           spec.mass_budget_ratio)])
    return cands


def _rank_pareto(spec, drilling, points, study):
    """Front points that meet the margin, the lightest first, then ``MASS_LADDER`` apart in
    mass; and the whole front by mass."""
    bha, k = drilling.bha, spec.n_verify
    front = sorted(study.best_trials, key=lambda t: t.values[0])
    ok = [t for t in front if t.values[1] <= -spec.margin]
    if not ok:
        t = min(front, key=lambda t: t.values[1])
        raise InfeasibleError("ppmd", [_envelope_violation(spec, t.values[1],
                                                           t.params.get("mass_ratio"))])
    picked = [ok[0]]
    for t in ok[1:]:
        if len(picked) < k and t.values[0] >= MASS_LADDER * picked[-1].values[0]:
            picked.append(t)
    cands = [candidate(spec, drilling, points, _design(spec, bha, t.params), f"trial {t.number}")
             for t in picked]
    front_c = [PPMDCandidate(_design(spec, bha, t.params), float(t.values[1]),
                             (math.nan, math.nan), f"trial {t.number}") for t in front]
    return cands, front_c


def _params(spec: PPMDSpec, bha: BHA, p: PPMD) -> dict:
    r = ratios(bha, p)
    d = {"mass_ratio": r["mass_ratio"], "natural_frequency": r["natural_frequency_rad_per_s"],
         "damping_ratio": r["damping_ratio"]}
    if spec.torsional:
        d["torsional_natural_frequency"] = r["torsional_natural_frequency_rad_per_s"]
        d["torsional_damping_ratio"] = r["torsional_damping_ratio"]
    return d


def _envelope_violation(spec, worst, mu) -> Violation:
    return Violation("worst_case_abscissa", worst + spec.margin, "per_s",
                     f"best worst-case abscissa {worst:.4g} 1/s vs required <= {-spec.margin:g} "
                     f"over {rad_s_to_rpm(spec.speed_range[0]):.4g}-"
                     f"{rad_s_to_rpm(spec.speed_range[1]):.4g} rpm x "
                     f"{spec.formation_stiffness_range[0] / 1e6:.4g}-"
                     f"{spec.formation_stiffness_range[1] / 1e6:.4g} MN/m"
                     + (f" with mass ratio {mu:.3g}" if mu is not None else ""))


# ============================================================================ workers
def run_worker(study: str, storage: str, n_trials: int | None = None, *, seed: int | None = None,
               progress: bool = True) -> int:
    """Join a ppmd study as a worker and run trials; return how many this worker finished.

    The study's problem (PPMD section, drilling section, seed) is read from its user attributes,
    so a worker on another machine needs only the storage URL and the study name. Linear
    searches (``ppmd-KIND-HASH``) run trials until the study holds its target (or ``n_trials``);
    simulation-in-the-loop searches (``ppmd-sim-OBJECTIVE-HASH``: :func:`min_mass_by_simulation`,
    :func:`robust_by_simulation`) are sequential, so a worker follows the search to its end,
    taking each batch (a round of probed masses, a step) that no other worker holds and reading
    those already stored; ``n_trials`` does not apply to them.

    Parameters
    ----------
    study : str
        Study name (printed by the run that created it; :func:`study_name`).
    storage : str
        Storage URL, e.g. ``postgresql://user@host/db``.
    n_trials : int, optional
        Trials this worker runs; default: until the study holds its target number of trials.
    seed : int, optional
        Sampler seed; default one derived from the study's seed, the trials done and this
        process id (workers must not replay each other's trials).
    """
    with search.quiet_optuna():
        s = search.load_worker_study(study, storage)
        prob = search.problem_of(s)
        if prob.get("dfwopt") == "ppmd-sim/1":
            return _run_simulation_worker(s, prob, progress)
        if prob.get("dfwopt") != "ppmd/1":
            raise ValueError(f"study {study!r} is not a dfwopt ppmd study")
        where = f"<study {study}>"
        spec = build(PPMDSpec, prob["spec"], where, "ppmd")
        drilling = build(Drilling, prob["drilling"], where, "drilling")
        s.sampler = _sampler(spec, seed if seed is not None else search.derived_seed(
            prob["seed"], search.n_done(s), os.getpid()))
        points = _points(spec, drilling.pdc, prob["quick"])
        target = None if n_trials is not None else int(s.user_attrs.get("dfwopt_target", 0))
        return search.run_trials(s, _space(spec), linear_objective(spec, drilling, points),
                                 n_trials=n_trials, target=target, batch=_batch(spec),
                                 progress=progress, shown=_shown(spec),
                                 desc=f"worker {study}")


def _run_simulation_worker(s: optuna.Study, prob: dict, progress: bool) -> int:
    """Follow a simulation-in-the-loop search to its end (:func:`run_worker`); returns the
    trials this process told."""
    from dfwopt.ppmd.lightest import lightest_verified_ppmd
    where = f"<study {s.study_name}>"
    spec = build(PPMDSpec, prob["spec"], where, "ppmd")
    drilling = build(Drilling, prob["drilling"], where, "drilling")
    me = search.worker_id()
    if progress:
        print(f"worker: following simulation-in-the-loop study {s.study_name} "
              f"({prob['objective']})", file=sys.stderr)
    if prob["objective"] == "min_mass":
        start = prob["start"]
        lightest_verified_ppmd(drilling.bha, drilling.pdc, tuple(prob["point"]),
                               spec.verification, margin=spec.margin,
                               start_mass_ratio=start["mass_ratio"],
                               start_tuning=tuple(start["tuning"]), study=s,
                               **prob["settings"])
    elif prob["objective"] == "robust":
        _robust_envelope(spec, drilling, prob["point"]["grid"], prob["point"]["verification"],
                         prob["start"], s)
    else:
        raise ValueError(f"study {s.study_name!r}: unknown objective {prob['objective']!r}")
    return sum(t.user_attrs.get("dfwopt_worker") == me for t in s.get_trials(deepcopy=False)
               if t.state == optuna.trial.TrialState.COMPLETE)
