"""Passive proof-mass damper (PPMD) design: searches on the Chebyshev spectral abscissa.

A PPMD is a sprung mass on an axial spring and damper fixed to the drill collar (seed eqs
3.29-3.30; optionally a torsional one, 3.31-3.32). Its design variables are sampled as the
mass ratio ``mu = m_f / m``, the natural frequency ``w_f = sqrt(k_f / m_f)`` and the damping
ratio ``zeta_f = c_f / (2 sqrt(k_f m_f))``, each on a log scale. The objective of every search is
the spectral abscissa (rightmost real part of the characteristic roots, the rigid translation
removed) of the linear BHA + PPMD delay model of SPEC.md sec 3.3, computed by the Chebyshev
discretisation of sec 3.4 (:func:`dfwopt.dde.spectral_abscissa_batch`); no time-domain
simulation runs inside a search. Three problem kinds:

``min_mass``
    the lightest PPMD whose abscissa at one operating point is ``<= -margin``. One optuna study
    (TPE with ``constraints_func``: minimise ``mu`` subject to ``alpha + margin <= 0``) explores
    the tuning globally; its best feasible trial is then refined by a bisection on ``mu`` with the
    tuning re-optimised (Nelder-Mead) at each step. Why both: a sampler reaches a constraint
    boundary only at the rate it happens to sample near it, while the bisection pins the mass
    to a stated tolerance; and a single study (unlike one study per bisection step) is what
    several workers can share and a re-run can resume.
``robust``
    for a mass budget, the tuning that minimises the worst abscissa over an operating envelope
    (top-drive speed range x formation-stiffness range): the seed's "universal PPMD" (sec 5.2,
    30 rad/s, damping ratio 0.3), designed instead of guessed.
``pareto``
    mass against worst-case abscissa over the envelope, with NSGA-II; the whole front is kept.

The best ``n_verify`` candidates are then simulated by the nonlinear simulator
(:func:`dfwopt.drillstring.verify.verify_candidates`) at the operating points that matter: the
design point, or the envelope's corners and each candidate's worst point. The stage returns the
best verified candidate (:func:`run_ppmd_stage`).

Layers: the model functions (:func:`ppmd_from_ratios`, :func:`abscissa_table`,
:func:`unsprung_added_mass`, ...) know nothing of optuna or files; the search functions use
:mod:`dfwopt.search`; :class:`PPMDResult` is the record.
"""
from __future__ import annotations

import hashlib
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
import optuna
from optuna.distributions import FloatDistribution
from scipy.optimize import minimize, minimize_scalar

from . import search
from .dde import spectral_abscissa_batch
from .drillstring import linear
from .drillstring.params import BHA, PPMD, Drilling, PDCBit, rad_s_to_rpm, rpm_to_rad_s
from .drillstring.verify import VibrationThresholds, verify_candidates
from .errors import InfeasibleError, ProblemError, VerificationError, Violation
from .schema import build, opt, q, to_plain
from .verify import Verdict

__all__ = ["PPMDSpec", "PPMDCandidate", "PPMDResult", "ppmd_from_ratios", "abscissa_table",
           "no_ppmd_abscissa", "unsprung_added_mass", "unsprung_onset_mass", "envelope_points",
           "min_mass_design", "study_name", "create_study", "search_ppmd", "run_ppmd_stage",
           "run_worker", "SearchOutcome"]

_RPM = rpm_to_rad_s(1.0)
_MARGIN = "abscissa_plus_margin_per_s"      #: min_mass constraint: alpha + margin <= 0


# ============================================================================ problem section
@dataclass(frozen=True)
class PPMDSpec:
    """The ``[ppmd]`` section of a problem file (SI after loading; engineering units accepted).

    Search bounds are ``[low, high]`` pairs; each variable is sampled on a log scale.
    """

    kind: Literal["min_mass", "robust", "pareto"] = opt(
        "robust", doc="'min_mass' (one point), 'robust' (envelope, mass budget) or 'pareto'")
    margin: float = q("1/s", 0.5, ge=0.0, doc="required stability margin: abscissa <= -margin")
    # min_mass: one operating point
    speed: float = q("rad/s", 105.0 * _RPM, doc="design top-drive speed (min_mass)")
    formation_stiffness: float | None = q("N/m", None,
                                          doc="design k_c (min_mass); default the bit's k_c")
    # robust / pareto: the envelope
    speed_range: tuple[float, float] = q("rad/s", [100.0 * _RPM, 140.0 * _RPM],
                                         doc="envelope speed range (robust, pareto)")
    formation_stiffness_range: tuple[float, float] = q(
        "N/m", [80e6, 120e6], doc="envelope k_c range (robust, pareto)")
    envelope_grid: tuple[int, int] = opt([4, 4], ge=2,
                                         doc="grid points over speed x k_c in the objective")
    mass_budget_ratio: float = q("1", 0.15, doc="robust: PPMD mass / BHA mass")
    # search bounds
    mass_ratio: tuple[float, float] = q("1", [0.005, 0.5], doc="bounds of m_f / m")
    natural_frequency: tuple[float, float] = q("rad/s", [10.0, 150.0],
                                               doc="bounds of sqrt(k_f / m_f)")
    damping_ratio: tuple[float, float] = q("1", [0.02, 1.0],
                                           doc="bounds of c_f / (2 sqrt(k_f m_f))")
    torsional: bool = opt(False, doc="also design a torsional absorber (J_f = mass ratio x J)")
    torsional_natural_frequency: tuple[float, float] = q("rad/s", [0.2, 20.0])
    torsional_damping_ratio: tuple[float, float] = q("1", [0.02, 2.0])
    linearise_delay: bool = opt(False, doc="couple torsion into the depth of cut (SPEC 3.3; "
                                "slower, see abscissa_table); false: the seed's axial model")
    # effort and verification
    n_trials: int = opt(200, ge=1, doc="trials of the search (quick: a sixth, at least 30)")
    n_verify: int = opt(5, ge=1, doc="best candidates simulated")
    thresholds: VibrationThresholds = opt(VibrationThresholds)

    def _check(self):
        for key in ("speed_range", "formation_stiffness_range", "mass_ratio", "natural_frequency",
                    "damping_ratio", "torsional_natural_frequency", "torsional_damping_ratio"):
            lo, hi = getattr(self, key)
            if not lo < hi:
                yield key, f"bounds must satisfy low < high, got [{lo:g}, {hi:g}]"
        if self.torsional and not self.linearise_delay:
            yield "torsional", ("a torsional absorber needs linearise_delay = true: otherwise "
                                "torsion does not act on the depth of cut and is not designed")


# ============================================================================ model (no optuna)
def ppmd_from_ratios(bha: BHA, mass_ratio: float, natural_frequency: float, damping_ratio: float,
                     torsional_natural_frequency: float | None = None,
                     torsional_damping_ratio: float | None = None) -> PPMD:
    """The PPMD of given ratios (seed sec 5.2's parametrisation).

    Parameters
    ----------
    bha : BHA
    mass_ratio : float
        ``m_f / m`` [-], > 0.
    natural_frequency : float
        ``sqrt(k_f / m_f)`` [rad/s].
    damping_ratio : float
        ``c_f / (2 sqrt(k_f m_f))`` [-].
    torsional_natural_frequency, torsional_damping_ratio : float, optional
        With both given, a torsional absorber of inertia ``J_f = mass_ratio * J`` (a ring of the
        collar's proportions) [rad/s], [-].
    """
    for name, v in (("mass_ratio", mass_ratio), ("natural_frequency", natural_frequency),
                    ("damping_ratio", damping_ratio)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be finite and > 0, got {v!r}")
    p = PPMD.from_ratios(bha.mass, float(mass_ratio), float(natural_frequency),
                         float(damping_ratio))
    if torsional_natural_frequency is None:
        return p
    J = mass_ratio * bha.inertia
    return replace(p, inertia=J, torsional_stiffness=J * torsional_natural_frequency**2,
                   torsional_damping=2.0 * torsional_damping_ratio * J
                   * torsional_natural_frequency)


def _ratios(bha: BHA, p: PPMD) -> dict:
    mu = p.mass / bha.mass
    wn = math.sqrt(p.stiffness / p.mass)
    d = {"mass_ratio": mu, "natural_frequency_rad_s": wn,
         "damping_ratio": p.damping / (2.0 * math.sqrt(p.stiffness * p.mass))}
    if p.inertia > 0 and p.torsional_stiffness > 0:
        wt = math.sqrt(p.torsional_stiffness / p.inertia)
        d["torsional_natural_frequency_rad_s"] = wt
        d["torsional_damping_ratio"] = p.torsional_damping / (2.0 * p.inertia * wt)
    return d


def abscissa_table(bha: BHA, bit: PDCBit, ppmds: Sequence[PPMD | None],
                   points: Sequence[tuple[float, float]], *, linearise_delay: bool = False,
                   unsprung_mass: float = 0.0) -> np.ndarray:
    """Spectral abscissa [1/s] of each design at each operating point.

    Parameters
    ----------
    bha : BHA
    bit : PDCBit
        Its blade count sets the delay ``tau = 2 pi / (n Omega)``.
    ppmds : sequence of PPMD or None
        ``None``: the bare BHA.
    points : sequence of (speed [rad/s], formation stiffness k_c [N/m])
    linearise_delay : bool
        False: the seed's axial model ``m x'' + k_c (x - x(t - tau)) = PPMD force`` (SPEC.md
        3.3). True: the coupled axial-torsional model with the state-dependent delay
        linearised, so that torsion acts on the depth of cut (beyond the seed; it agrees with
        the nonlinear simulator where the axial model is optimistic by about 0.1 1/s near the
        minimum mass). Its abscissa is never below the drill-pipe torsional mode's real part,
        ``-C_T / (2 J)`` (-0.60 1/s with Table 5.1). Either way all designs and points go
        through one batched Chebyshev call.
    unsprung_mass : float
        Mass added rigidly to the collar [kg].

    Returns
    -------
    (len(ppmds), len(points)) ndarray
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if not np.all(np.isfinite(pts)) or np.any(pts <= 0):
        raise ValueError("points: speeds and formation stiffnesses must be finite and > 0")
    designs = [p for p in ppmds for _ in range(len(pts))]
    alpha = linear.abscissa(bha, bit, np.tile(pts[:, 0], len(ppmds)),
                            k_c=np.tile(pts[:, 1], len(ppmds)), ppmd=designs,
                            unsprung_mass=unsprung_mass, torsion=linearise_delay,
                            linearise_delay=linearise_delay)
    return alpha.reshape(len(ppmds), len(pts))


def no_ppmd_abscissa(bha: BHA, bit: PDCBit, points, *, linearise_delay: bool = False,
                     unsprung_mass: float = 0.0) -> np.ndarray:
    """Spectral abscissa [1/s] of the bare BHA at each (speed [rad/s], k_c [N/m]) point."""
    return abscissa_table(bha, bit, [None], points, linearise_delay=linearise_delay,
                          unsprung_mass=unsprung_mass)[0]


def unsprung_onset_mass(k_c: float, speed_rad_s: float, n_blades: int) -> float:
    """Total BHA mass [kg] at which the bare BHA is on its stability boundary at this speed.

    Inverts the closed-form onset ``rpm* = 60 / (n pi) sqrt(2 k_c / m)`` (SPEC.md 3.3): the
    crossing at ``w tau = pi`` with ``tau = 2 pi / (n Omega)`` gives ``m = 8 k_c / (n Omega)^2``.
    Heavier is stable.
    """
    if not (k_c > 0 and speed_rad_s > 0 and n_blades >= 1):
        raise ValueError("k_c, speed_rad_s and n_blades must be > 0")
    return 8.0 * k_c / (n_blades * speed_rad_s) ** 2


def unsprung_added_mass(bha: BHA, bit: PDCBit, speed_rad_s: float, k_c: float, margin: float = 0.0,
                        *, rtol: float = 1e-4) -> float:
    """Least mass [kg] added rigidly to the collar ("unsprung", seed sec 5.2) for abscissa
    <= -margin [1/s] at (speed [rad/s], k_c [N/m]).

    ``margin = 0`` is the closed form (:func:`unsprung_onset_mass` minus the BHA's mass);
    otherwise a bisection on the linear model. ``nan`` when no added mass reaches the margin
    (a very heavy collar tends to a marginally stable one, so large margins are unreachable).
    """
    onset = max(0.0, unsprung_onset_mass(k_c, speed_rad_s, bit.n_blades) - bha.mass)
    if margin == 0.0:
        return onset

    def ok(added):
        return no_ppmd_abscissa(bha, bit, [(speed_rad_s, k_c)], unsprung_mass=added)[0] <= -margin

    if ok(0.0):
        return 0.0
    lo, hi = onset, max(onset, 0.01 * bha.mass) * 1.25
    while not ok(hi):
        lo, hi = hi, 2.0 * hi
        if hi > 1e3 * bha.mass:
            return math.nan
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def envelope_points(speed_range, stiffness_range, grid=(5, 5)) -> np.ndarray:
    """Grid of (speed [rad/s], k_c [N/m]) over the envelope, corners included; shape (n, 2)."""
    s = np.linspace(speed_range[0], speed_range[1], int(grid[0]))
    k = np.linspace(stiffness_range[0], stiffness_range[1], int(grid[1]))
    S, K = np.meshgrid(s, k, indexing="ij")
    return np.column_stack([S.ravel(), K.ravel()])


# ============================================================================ search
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
    for k in ("n_trials", "n_verify", "thresholds"):   # effort and verification: not the objective
        s.pop(k)
    return {"dfwopt": "ppmd/1", "spec": s, "drilling": to_plain(drilling), "seed": int(seed),
            "quick": bool(quick)}


def study_name(spec: PPMDSpec, drilling: Drilling, seed: int = 0, quick: bool = False) -> str:
    """The study name of a problem: ``ppmd-KIND-HASH``; the same problem resumes the same study."""
    h = hashlib.sha1(json.dumps(_problem(spec, drilling, seed, quick), sort_keys=True).encode())
    return f"ppmd-{spec.kind}-{h.hexdigest()[:10]}"


def _sampler(spec: PPMDSpec, seed: int) -> optuna.samplers.BaseSampler:
    if spec.kind == "pareto":
        return optuna.samplers.NSGAIISampler(population_size=24, seed=seed)
    # min_mass: TPE reads each trial's constraint (set by search.run_trials) on its own
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=20)


def _directions(spec: PPMDSpec) -> list[str]:
    return ["minimize", "minimize"] if spec.kind == "pareto" else ["minimize"]


def _evaluator(spec: PPMDSpec, drilling: Drilling, points: np.ndarray):
    """The batched objective of :func:`search.run_trials` for this problem."""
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


def _check_bit(drilling: Drilling, file: str = "<problem>") -> None:
    if drilling.bit != "pdc":
        raise ProblemError(file, "drilling.bit", "the ppmd stage's linear (delay) model is that "
                                                 "of a PDC bit; set bit = 'pdc'")


def _target(spec: PPMDSpec, quick: bool) -> int:
    return max(30, spec.n_trials // 6) if quick else spec.n_trials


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


@dataclass(frozen=True)
class PPMDCandidate:
    """One proposed PPMD (``ppmd`` None: no PPMD needed) with its linear worst case."""

    ppmd: PPMD | None
    worst_abscissa: float                    #: [1/s] over the objective's points
    worst_point: tuple[float, float]         #: (speed [rad/s], k_c [N/m])
    source: str                              #: "trial 17", "refined", "no ppmd"
    verdict: Verdict | None = None

    def name(self) -> str:
        if self.ppmd is None:
            return "no_ppmd"
        return f"ppmd_{self.ppmd.mass:.0f}kg_{self.ppmd.stiffness:.3g}N_per_m"

    def to_dict(self, bha: BHA | None = None) -> dict:
        p = self.ppmd
        d = {"mass_kg": 0.0 if p is None else p.mass,
             "stiffness_n_per_m": 0.0 if p is None else p.stiffness,
             "damping_n_s_per_m": 0.0 if p is None else p.damping}
        if p is not None and p.inertia > 0:
            d |= {"inertia_kg_m2": p.inertia,
                  "torsional_stiffness_n_m_per_rad": p.torsional_stiffness,
                  "torsional_damping_n_m_s_per_rad": p.torsional_damping}
        if p is not None and bha is not None:
            d |= _ratios(bha, p)
        fin = lambda x: float(x) if math.isfinite(x) else None       # noqa: E731 (JSON)
        d |= {"worst_abscissa_per_s": fin(self.worst_abscissa),
              "worst_speed_rpm": fin(rad_s_to_rpm(self.worst_point[0])),
              "worst_formation_stiffness_n_per_m": fin(self.worst_point[1]),
              "source": self.source,
              "verified": bool(self.verdict is not None and self.verdict.passed)}
        if self.verdict is not None:
            d["verification"] = self.verdict.to_dict()
        return d


def _candidate(spec, drilling, points, design: PPMD | None, source: str) -> PPMDCandidate:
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
    _check_bit(drilling)
    bha, bit = drilling.bha, drilling.pdc
    points = _points(spec, bit, quick)
    bare = no_ppmd_abscissa(bha, bit, points, linearise_delay=spec.linearise_delay)
    name = study_name(spec, drilling, seed, quick)
    shown = "memory" if in_memory else _masked(storage)
    if spec.kind == "min_mass" and bare.max() <= -spec.margin:
        none = PPMDCandidate(None, float(bare.max()), tuple(map(float, points[0])), "no ppmd")
        return SearchOutcome(spec.kind, points, (none,), (), bare, name, shown, 0, 0)

    st = optuna.storages.InMemoryStorage() if in_memory else search.open_storage(storage)
    with search.quiet_optuna():
        study = _open(spec, drilling, st, seed, quick)
        study.sampler = _sampler(spec, search.derived_seed(seed, search.n_done(study)))
        if progress:
            print(f"ppmd: study {name} in {shown} ({spec.kind}); more workers can join with: "
                  f"dfwopt worker {name} --storage URL", file=sys.stderr)
        ran = search.run_trials(study, _space(spec), _evaluator(spec, drilling, points),
                                target=_target(spec, quick), batch=_batch(spec),
                                progress=progress, desc=f"ppmd {spec.kind}")
        trials = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    cands, front = _rank(spec, drilling, points, study, trials, require_margin)
    return SearchOutcome(spec.kind, points, tuple(cands), tuple(front), bare, name, shown,
                         len(trials), ran)


def _batch(spec: PPMDSpec) -> int:
    return 8 if spec.kind == "pareto" else 1          # NSGA-II: part of a generation at once


def _open(spec, drilling, storage, seed, quick) -> optuna.Study:
    study = search.open_study(study_name(spec, drilling, seed, quick), storage,
                              directions=_directions(spec),
                              problem=_problem(spec, drilling, seed, quick))
    study.set_user_attr("dfwopt_target", _target(spec, quick))
    return study


def create_study(spec: PPMDSpec, drilling: Drilling, storage: str, *, seed: int = 0,
                 quick: bool = False) -> str:
    """Create (or find) the study of a problem in ``storage`` without running trials.

    Returns its name; workers (:func:`run_worker`) can then join it. The stage run with the
    same problem, seed and storage uses the same study.
    """
    _check_bit(drilling)
    with search.quiet_optuna():
        return _open(spec, drilling, search.open_storage(storage), seed, quick).study_name


def _masked(url: str | None) -> str:
    if url is None:
        return "memory"
    try:
        import sqlalchemy
        return sqlalchemy.engine.make_url(search.storage_url(url)).render_as_string(
            hide_password=True)
    except Exception:  # noqa: BLE001 - only for display
        return url.split("@")[-1]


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

    min_mass: the refined lightest design, then a ladder of heavier re-tuned ones. robust: the
    best tunings that meet the margin and differ by ``DISTINCT_LOG``. pareto: front points that
    meet the margin, the lightest first, then spaced by ``MASS_LADDER`` in mass.
    Raises InfeasibleError when nothing meets the margin.
    """
    bha, k = drilling.bha, spec.n_verify
    if not trials:
        raise InfeasibleError("ppmd", [], "the study holds no completed trial")
    if spec.kind == "min_mass":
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
                "spectral_abscissa", alpha + spec.margin, "1/s",
                f"best abscissa {alpha:.4g} 1/s vs required <= {-spec.margin:g} "
                f"at {rad_s_to_rpm(points[0, 0]):.4g} rpm, k_c {points[0, 1] / 1e6:.4g} MN/m, "
                f"with mass ratio <= {spec.mass_ratio[1]:g}")])
        cands = [_candidate(spec, drilling, points, best, "refined" + (
            " (mass_ratio lower bound binds)" if bound else ""))]
        tuner = _Tuner(spec, drilling, points)
        mu, x = best.mass / bha.mass, tuner.x0(_params(spec, bha, best))
        while len(cands) < k and mu < spec.mass_ratio[1]:
            mu = min(mu * MASS_LADDER, spec.mass_ratio[1])
            x, _ = tuner.tune(mu, x)
            cands.append(_candidate(spec, drilling, points, tuner.design(mu, x),
                                    f"refined, {mu / (best.mass / bha.mass):.3g} x lightest"))
        return cands, []
    if spec.kind == "robust":
        ordered = sorted(trials, key=lambda t: t.value)
        tuner = _Tuner(spec, drilling, points)       # a local polish of the best trial
        x, _ = tuner.tune(spec.mass_budget_ratio, tuner.x0(ordered[0].params))
        mu = spec.mass_budget_ratio
        cands = [_candidate(spec, drilling, points, tuner.design(mu, x),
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
            c = _candidate(spec, drilling, points, tuner.design(mu, xv),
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
        cands += [_candidate(spec, drilling, points, _design(spec, bha, t.params),
                             f"trial {t.number}") for t, _ in chosen[1:]]
        if require_margin and cands[0].worst_abscissa > -spec.margin:
            raise InfeasibleError("ppmd", [_envelope_violation(spec, cands[0].worst_abscissa,
                                                               spec.mass_budget_ratio)])
        return cands, []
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
    cands = [_candidate(spec, drilling, points, _design(spec, bha, t.params), f"trial {t.number}")
             for t in picked]
    front_c = [PPMDCandidate(_design(spec, bha, t.params), float(t.values[1]),
                             (math.nan, math.nan), f"trial {t.number}") for t in front]
    return cands, front_c


def _params(spec: PPMDSpec, bha: BHA, p: PPMD) -> dict:
    r = _ratios(bha, p)
    d = {"mass_ratio": r["mass_ratio"], "natural_frequency": r["natural_frequency_rad_s"],
         "damping_ratio": r["damping_ratio"]}
    if spec.torsional:
        d["torsional_natural_frequency"] = r["torsional_natural_frequency_rad_s"]
        d["torsional_damping_ratio"] = r["torsional_damping_ratio"]
    return d


def _envelope_violation(spec, worst, mu) -> Violation:
    return Violation("worst_case_abscissa", worst + spec.margin, "1/s",
                     f"best worst-case abscissa {worst:.4g} 1/s vs required <= {-spec.margin:g} "
                     f"over {rad_s_to_rpm(spec.speed_range[0]):.4g}-"
                     f"{rad_s_to_rpm(spec.speed_range[1]):.4g} rpm x "
                     f"{spec.formation_stiffness_range[0] / 1e6:.4g}-"
                     f"{spec.formation_stiffness_range[1] / 1e6:.4g} MN/m"
                     + (f" with mass ratio {mu:.3g}" if mu is not None else ""))


# ============================================================================ stage
@dataclass(frozen=True)
class PPMDResult:
    """Outcome of the ppmd stage: the best verified PPMD, every candidate, the study's record."""

    kind: str
    margin: float                            #: [1/s]
    bha: BHA
    best: PPMDCandidate
    candidates: tuple[PPMDCandidate, ...]
    front: tuple[PPMDCandidate, ...]
    points: tuple[tuple[float, float], ...]  #: of the objective: (speed [rad/s], k_c [N/m])
    verification_points: tuple[tuple[float, float], ...]
    no_ppmd_worst_abscissa: float            #: [1/s]
    universal: PPMDCandidate | None          #: seed's universal tuning at the same mass
    study: dict = field(default_factory=dict)
    bit: PDCBit | None = field(default=None, repr=False, compare=False)

    @property
    def verdicts(self) -> tuple:
        """Every simulated candidate's verdict, in the order they were tried."""
        return tuple(c.verdict for c in self.candidates if c.verdict is not None)

    def summary(self) -> str:
        b = self.best
        p = b.ppmd
        if p is None:
            return "no PPMD needed"
        return (f"{p.mass:,.0f} kg ({p.mass / self.bha.mass:.1%} of the BHA), "
                f"k {p.stiffness:.3g} N/m, c {p.damping:.3g} N s/m; worst abscissa "
                f"{b.worst_abscissa:+.3f} 1/s over the {self.kind} objective")

    def report(self, doc, out_dir) -> None:
        """The PPMD section of the report: the design, the seed's universal tuning beside it,
        every candidate's verdict, and time histories with and without it."""
        from .drillstring.figures import plot_time_histories
        from .drillstring.sim import simulate
        doc.h("PPMD: passive proof-mass damper (seed sec 3.4, 4, 5.2)")
        lo, hi = min(p[0] for p in self.points), max(p[0] for p in self.points)
        klo, khi = min(p[1] for p in self.points), max(p[1] for p in self.points)
        doc.p(f"Objective ({self.kind}): the spectral abscissa of the linear delay model "
              f"(Chebyshev discretisation, Newton-refined) at {len(self.points)} points over "
              f"{rad_s_to_rpm(lo):.0f}-{rad_s_to_rpm(hi):.0f} rpm x {klo / 1e6:.0f}-"
              f"{khi / 1e6:.0f} MN/m, required <= -{self.margin:g} 1/s. Without a PPMD the "
              f"worst point has abscissa {self.no_ppmd_worst_abscissa:+.3f} 1/s. Study "
              f"{self.study.get('name')} ({self.study.get('n_trials')} trials, "
              f"{self.study.get('sampler')}, storage {self.study.get('storage')}).")
        rows = []
        for label, c in (("dfwopt (best verified)", self.best),
                         ("seed's universal tuning (30 rad/s, zeta 0.3), same mass",
                          self.universal)):
            if c is None or c.ppmd is None:
                continue
            d = c.to_dict(self.bha)
            rows.append([label, d["mass_kg"], d.get("mass_ratio", ""), d["stiffness_n_per_m"],
                         d["damping_n_s_per_m"], d.get("natural_frequency_rad_s", ""),
                         d.get("damping_ratio", ""), d["worst_abscissa_per_s"]])
        doc.table(["design", "mass [kg]", "mass ratio", "k [N/m]", "c [N s/m]",
                   "natural frequency [rad/s]", "damping ratio", "worst abscissa [1/s]"], rows)
        doc.table(["candidate", "worst abscissa [1/s]", "verdict"],
                  [[c.name(), c.worst_abscissa, "PASS" if c.verdict.passed else
                    "FAIL: " + c.verdict.reason[:160]] for c in self.candidates
                   if c.verdict is not None])
        doc.p("Verification: each candidate is simulated at every verification point from the "
              "steady drilling state (small kick) and from a start-up (bit on bottom, top drive "
              "ramped from rest); near the onset the model is bistable, so a linearly stable "
              "design can still be rejected by the start-up.")
        # the lowest speed in the hardest rock: where the bare BHA bounces most
        w, k = min(self.verification_points, key=lambda p: (p[0], -p[1]))
        try:
            bit = (self.bit or PDCBit()).with_stiffness(k)
            res = simulate(self.bha, bit, [w, w], formation_stiffness=k,
                           ppmd=[None, self.best.ppmd], initial="startup", t_end=20.0)
            path = plot_time_histories(res, labels=["no PPMD", "with the PPMD"],
                                       path=Path(out_dir) / "ppmd_histories.png",
                                       title=f"Start-up at {rad_s_to_rpm(w):.0f} rpm, "
                                             f"k_c {k / 1e6:.0f} MN/m")
            doc.figure(path, "Penetration, axial and rotary velocity, WOB and TOB from a "
                             "start-up, with and without the PPMD (Figs 5.17-5.32 style)")
        except Exception as exc:  # a figure never costs the design
            doc.p(f"(time-history figure not drawn: {exc})")

    def to_dict(self) -> dict:
        """The ``ppmd`` entry of result.json (SI; keys carry units)."""
        pt = lambda p: {"speed_rpm": rad_s_to_rpm(p[0]),                 # noqa: E731
                        "formation_stiffness_n_per_m": p[1]}
        d = {"kind": self.kind, "margin_per_s": self.margin,
             "best": self.best.to_dict(self.bha),
             "no_ppmd_worst_abscissa_per_s": self.no_ppmd_worst_abscissa,
             "operating_points": [pt(p) for p in self.points],
             "verification_points": [pt(p) for p in self.verification_points],
             "candidates": [c.to_dict(self.bha) for c in self.candidates],
             "study": dict(self.study)}
        if self.front:
            d["front"] = [c.to_dict(self.bha) for c in self.front]
        if self.universal is not None:
            d["seed_universal_tuning"] = self.universal.to_dict(self.bha)
        return d


def _verification_points(spec: PPMDSpec, cands, points) -> list[tuple[float, float]]:
    if spec.kind == "min_mass":
        return [tuple(map(float, points[0]))]
    (s0, s1), (k0, k1) = spec.speed_range, spec.formation_stiffness_range
    out = [(s0, k0), (s0, k1), (s1, k0), (s1, k1)]
    for c in cands:
        p = tuple(map(float, c.worst_point))
        if all(abs(p[0] - q[0]) > 1e-9 * q[0] or abs(p[1] - q[1]) > 1e-9 * q[1] for q in out):
            out.append(p)
    return out


def run_ppmd_stage(spec: PPMDSpec, drilling: Drilling, *, out_dir: Path,
                   storage: str | None = None, seed: int = 0, quick: bool = False,
                   progress: bool = True) -> PPMDResult:
    """Search, verify and choose a PPMD (the pipeline's ppmd stage).

    Parameters
    ----------
    spec : PPMDSpec
        The ``[ppmd]`` section.
    drilling : Drilling
        The ``[drilling]`` section (PDC bit).
    out_dir : Path
        The study's default storage is ``sqlite:///{out_dir}/ppmd.db``; re-running resumes it.
    storage : str, optional
        A storage URL instead (``postgresql://user@host/db`` lets workers share the study).
    seed : int
        Sampler seed.
    quick : bool
        Fewer trials and a coarser envelope grid (the verification is not shortened).
    progress : bool
        Progress bar on stderr.

    Raises
    ------
    InfeasibleError
        The search found no design meeting the margin.
    VerificationError
        None of the best ``spec.n_verify`` candidates passed the nonlinear simulation.
    """
    url = storage if storage is not None else search.sqlite_url(Path(out_dir) / "ppmd.db")
    found = search_ppmd(spec, drilling, storage=url, seed=seed, quick=quick, progress=progress)
    cands = list(found.candidates[:spec.n_verify])
    vpoints = _verification_points(spec, cands, found.points)
    # full-length simulations even when quick: they are cheap (batched), and a halved run
    # cannot settle the start-up transient (the torsional mode decays in about 7 s)
    verdicts = verify_candidates(drilling.bha, drilling.pdc, [c.ppmd for c in cands], vpoints,
                                 spec.thresholds, stage="ppmd", names=[c.name() for c in cands])
    cands = [replace(c, verdict=v) for c, v in zip(cands, verdicts)]
    universal = None
    if spec.kind != "min_mass":
        mu = spec.mass_budget_ratio if spec.kind == "robust" else (
            cands[0].ppmd.mass / drilling.bha.mass if cands[0].ppmd else spec.mass_budget_ratio)
        universal = _candidate(spec, drilling, found.points,
                               ppmd_from_ratios(drilling.bha, mu, 30.0, 0.3), "seed universal")
    passed = [c for c in cands if c.verdict.passed]
    study = {"name": found.study_name, "storage": found.storage, "n_trials": found.n_trials,
             "n_trials_this_run": found.n_trials_run, "seed": seed,
             "sampler": "NSGAIISampler" if spec.kind == "pareto" else "TPESampler"}
    if not passed:
        raise VerificationError("ppmd", [f"{c.name()}: {c.verdict.reason}" for c in cands])
    return PPMDResult(kind=spec.kind, margin=spec.margin, bha=drilling.bha, best=passed[0],
                      candidates=tuple(cands), front=found.front,
                      points=tuple(map(tuple, found.points.tolist())),
                      verification_points=tuple(vpoints),
                      no_ppmd_worst_abscissa=float(found.no_ppmd_abscissa.max()),
                      universal=universal, study=study, bit=drilling.pdc)


# ============================================================================ workers
def run_worker(study: str, storage: str, n_trials: int | None = None, *, seed: int | None = None,
               progress: bool = True) -> int:
    """Join a ppmd study as a worker and run trials; return how many this worker finished.

    The study's problem (PPMD section, drilling section, seed) is read from its user attributes,
    so a worker on another machine needs only the storage URL and the study name.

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
    import os
    st = search.open_storage(storage)
    with search.quiet_optuna():
        try:
            s = optuna.load_study(study_name=study, storage=st)
        except KeyError:
            raise ValueError(f"study {study!r}: no such study in {_masked(storage)} (a worker "
                             "joins a study that `dfwopt solve --storage URL` created)") from None
        prob = search.problem_of(s)
        if prob.get("dfwopt") != "ppmd/1":
            raise ValueError(f"study {study!r} is not a dfwopt ppmd study")
        where = f"<study {study}>"
        spec = build(PPMDSpec, prob["spec"], where, "ppmd")
        drilling = build(Drilling, prob["drilling"], where, "drilling")
        s.sampler = _sampler(spec, seed if seed is not None else search.derived_seed(
            prob["seed"], search.n_done(s), os.getpid()))
        points = _points(spec, drilling.pdc, prob["quick"])
        target = None if n_trials is not None else int(s.user_attrs.get("dfwopt_target", 0))
        return search.run_trials(s, _space(spec), _evaluator(spec, drilling, points),
                                 n_trials=n_trials, target=target, batch=_batch(spec),
                                 progress=progress,
                                 desc=f"worker {study}")
