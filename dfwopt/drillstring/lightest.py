"""The lightest PPMD that passes a disturbance set, searched with the simulation in the loop.

A linear search finds the lightest PPMD whose spectral abscissa meets a margin; near the onset
the lightest such designs often still fall into a bit-bounce cycle after a start-up (the model
is bistable), and which tunings ride it out is a scattered set that no linear quantity predicts.
So the search at each mass is over the tuning, against the simulation itself, with the linear
abscissa as the cheap filter:

1. **tunings**: at every probed mass two grids over (natural frequency, damping ratio),
   log-spaced (``frequency_span`` x ``damping_span``), one around that mass's linear-optimal
   tuning (Nelder-Mead on the abscissa, warm-started from the nearest mass tuned before: the
   feasible region moves with the mass, and near the onset it is small), one around the linear
   minimum's tuning (where, at 105 rpm, the designs that ride out a start-up sit);
2. **linear filter**: at every probed mass, the grid's tunings whose abscissa is
   ``<= -margin`` (one batched Chebyshev call for all masses and tunings of a round);
3. **screen**: every survivor of every probed mass under one required scenario (the start-up
   when the set has one: the scenario that rejects most near-onset designs), for the set's
   shortest simulated time, all in ONE simulator call. Passing the screen is necessary for
   passing the set, so nothing that could pass is dropped;
4. **verify**: the screen's passers under the whole set, each for the time its rightmost root
   asks for (:meth:`~.disturbances.VerificationSpec.duration`), in one call.

The masses: rounds of ``per_round`` masses on a geometric ladder from the linear minimum
(``coarse_step`` apart) until a round holds a design that passes; then rounds of ``per_round``
masses inside the bracket (the heaviest mass without a passing design below the lightest with
one, and that one) until it is narrower than ``fine_step``. The answer is the lightest mass with
a passing design, its bracket returned. Pass/fail is not monotone
in the mass (a lucky tuning can pass below an unlucky heavier grid), so "lightest" is the
lightest probed, stated with its bracket.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from scipy.optimize import minimize

from ..verdict import Verdict
from . import linear
from .disturbances import Scenarios, VerificationSpec, as_spec, run_scenarios
from .params import BHA, PPMD, PDCBit
from .verification import verdicts_of

__all__ = ["LightestOutcome", "lightest_verified_ppmd", "EnvelopeOutcome",
           "verified_tuning_over_envelope"]

#: Chebyshev degree of the linear filter (5x faster than the adaptive degree; on the 105 rpm
#: grid its Newton-refined abscissas agree with the adaptive ones to 1e-14 1/s)
FILTER_DEGREE = 12


@dataclass(frozen=True)
class LightestOutcome:
    """What :func:`lightest_verified_ppmd` found."""

    design: PPMD | None            #: the lightest passing design (None: none up to the cap)
    abscissa: float                #: its linear abscissa [1/s] (nan when None)
    verdict: Verdict | None        #: its verdict under the whole set
    mass_bracket_kg: tuple         #: (heaviest probed mass without a pass below it, the found)
    n_linear: int                  #: designs put through the linear filter
    n_simulated: int               #: simulator runs in all
    n_rounds: int                  #: simulator calls in all
    masses_probed_kg: tuple


def _grid(center_w, center_z, frequency_span, damping_span, n_frequency, n_damping,
          w_bounds, z_bounds):
    w = np.geomspace(center_w * frequency_span[0], center_w * frequency_span[1], n_frequency)
    z = np.geomspace(center_z * damping_span[0], center_z * damping_span[1], n_damping)
    w = w[(w >= w_bounds[0]) & (w <= w_bounds[1])]
    z = z[(z >= z_bounds[0]) & (z <= z_bounds[1])]
    W, Z = np.meshgrid(w, z, indexing="ij")
    return W.ravel(), Z.ravel()


def lightest_verified_ppmd(bha: BHA, bit: PDCBit, point: tuple[float, float],
                           spec: VerificationSpec, *, margin: float, start_mass_ratio: float,
                           start_tuning: tuple[float, float],
                           max_mass_ratio: float = 1.0, coarse_step: float = 1.2,
                           fine_step: float = 1.02, per_round: int = 4,
                           frequency_span: tuple[float, float] = (0.8, 1.5),
                           damping_span: tuple[float, float] = (0.3, 3.0),
                           n_frequency: int = 17, n_damping: int = 8,
                           natural_frequency_bounds=(1e-3, np.inf),
                           damping_ratio_bounds=(1e-4, np.inf),
                           linearise_delay: bool = False) -> LightestOutcome:
    """The lightest PPMD at ``point`` = (speed [rad/s], k_c [N/m]) whose linear abscissa is
    ``<= -margin`` and that passes ``spec``'s disturbance set (module docstring).

    ``start_mass_ratio`` and ``start_tuning`` (natural frequency [rad/s], damping ratio) are the
    linear minimum's; the tuning grid is centred on that tuning.
    """
    spec = as_spec(spec)
    w, k_c = map(float, point)
    scen = spec.scenario_items()
    required = [(n, s) for n, s in scen if s.required]
    if not required:
        raise ValueError("verification: no required scenario to search against")
    screen_name, screen = next(((n, s) for n, s in required if n == "startup"), required[0])
    screen_spec = replace(spec, scenarios=Scenarios(**{screen_name: screen}))
    Wf, Zf = _grid(1.0, 1.0, frequency_span, damping_span, n_frequency, n_damping,
                   (0.0, np.inf), (0.0, np.inf))
    # plus the detuned variants that ride out a start-up most often near the onset: natural
    # frequency x1-1.3, damping ratio x1-3 (the old candidate ladder's tunings)
    Lw, Lz = np.meshgrid([1.0, 1.1, 1.2, 1.3], [1.0, 1.5, 2.0, 3.0], indexing="ij")
    n_lin = n_sim = n_rounds = 0
    probed: list[float] = []
    optima = {start_mass_ratio: np.log(start_tuning)}

    def alpha1(mu, x):
        nonlocal n_lin
        n_lin += 1
        d = PPMD.from_ratios(bha.mass, mu, *np.exp(x))
        return float(linear.abscissa(bha, bit, [w], k_c=k_c, ppmd=[d], torsion=linearise_delay,
                                     linearise_delay=linearise_delay, N=FILTER_DEGREE)[0])

    def tuning_grid(mu):
        """The grid around this mass's linear-optimal tuning (Nelder-Mead, warm-started from
        the nearest mass tuned so far), within the bounds."""
        if mu not in optima:
            near = min(optima, key=lambda m: abs(math.log(m / mu)))
            r = minimize(lambda x: alpha1(mu, x), optima[near], method="Nelder-Mead",
                         options={"xatol": 1e-2, "fatol": 1e-3, "maxfev": 80})
            optima[mu] = r.x
        w0, z0 = np.exp(optima[mu])
        ws, zs = start_tuning
        W = np.r_[w0 * Wf, ws * Wf, ws * Lw.ravel()]
        Z = np.r_[z0 * Zf, zs * Zf, zs * Lz.ravel()]
        ok = ((W >= natural_frequency_bounds[0]) & (W <= natural_frequency_bounds[1])
              & (Z >= damping_ratio_bounds[0]) & (Z <= damping_ratio_bounds[1]))
        return sorted(set(zip(W[ok], Z[ok])))

    def round_(mus):
        """Linear filter, screen, verify at these mass ratios: the passers per mass."""
        nonlocal n_lin, n_sim, n_rounds
        grids = [tuning_grid(mu) for mu in mus]
        owner = [j for j, g in enumerate(grids) for _ in g]
        designs = [PPMD.from_ratios(bha.mass, mu, wf, zf) for mu, g in zip(mus, grids)
                   for wf, zf in g]
        # the filter at a fixed Chebyshev degree (Newton-refined: the roots it finds are exact;
        # one it missed only lets a design through to the simulation, which judges it)
        a = linear.abscissa(bha, bit, np.full(len(designs), w), k_c=k_c, ppmd=designs,
                            torsion=linearise_delay, linearise_delay=linearise_delay,
                            N=FILTER_DEGREE)
        n_lin += len(designs)
        keep = [i for i in range(len(designs)) if a[i] <= -margin]
        probed.extend(m * bha.mass for m in mus)
        if not keep:
            return {}
        sr = run_scenarios(bha, bit, [designs[i] for i in keep], [(w, k_c)], screen_spec,
                           abscissa=[float(a[i]) for i in keep], t_end=spec.min_duration)
        n_sim += len(keep)
        n_rounds += 1
        ok = [keep[j] for j, v in enumerate(verdicts_of(sr, screen_spec)) if v.passed]
        if not ok:
            return {}
        full = run_scenarios(bha, bit, [designs[i] for i in ok], [(w, k_c)], spec,
                             abscissa=[float(a[i]) for i in ok])
        n_sim += len(ok) * len(scen)
        n_rounds += 1
        out: dict[int, list] = {}
        for i, v in zip(ok, verdicts_of(full, spec)):
            if v.passed:
                out.setdefault(owner[i], []).append((designs[i], float(a[i]), v))
        # per mass: the passing design with the best linear margin first
        return {mus[j]: sorted(lst, key=lambda t: t[1]) for j, lst in out.items()}

    mu_fail = start_mass_ratio / coarse_step     # below the linear minimum nothing can pass
    mu = start_mass_ratio
    found: dict = {}
    while True:                                  # expand: a geometric ladder, per_round a call
        mus = sorted({min(mu * coarse_step ** j, max_mass_ratio) for j in range(per_round)})
        found = round_(mus)
        if found:
            below = [m for m in mus if m < min(found)]
            mu_fail = max(below) if below else mu_fail
            break
        mu_fail = mus[-1]
        if mus[-1] >= max_mass_ratio:
            return LightestOutcome(None, math.nan, None, (mu_fail * bha.mass, math.nan),
                                   n_lin, n_sim, n_rounds, tuple(probed))
        mu = mus[-1] * coarse_step
    best_mu = min(found)
    while best_mu / mu_fail > fine_step:         # refine: k-section of [fail, pass]
        r = (best_mu / mu_fail) ** (1.0 / (per_round + 1))
        mus = [mu_fail * r ** j for j in range(1, per_round + 1)]
        more = round_(mus)
        if more:
            lighter = min(more)
            below = [m for m in mus if m < lighter]
            mu_fail = max(below) if below else mu_fail
            best_mu, found = lighter, more
        else:
            mu_fail = mus[-1]
    d, _, v = found[best_mu][0]
    a = float(linear.abscissa(bha, bit, [w], k_c=k_c, ppmd=[d], torsion=linearise_delay,
                              linearise_delay=linearise_delay)[0])
    return LightestOutcome(d, a, v, (mu_fail * bha.mass, best_mu * bha.mass), n_lin, n_sim,
                           n_rounds, tuple(probed))


@dataclass(frozen=True)
class EnvelopeOutcome:
    """What :func:`verified_tuning_over_envelope` found."""

    design: PPMD | None            #: the passing tuning with the best linear worst case
    worst_abscissa: float          #: its worst linear abscissa over the grid [1/s]
    verdict: Verdict | None
    n_linear: int
    n_simulated: int
    n_passed: int                  #: tunings that passed the whole set


def verified_tuning_over_envelope(bha: BHA, bit: PDCBit, mass_ratio: float,
                                  grid_points, verification_points, spec: VerificationSpec, *,
                                  margin: float, tunings, linearise_delay: bool = False,
                                  max_verify: int = 24) -> EnvelopeOutcome:
    """The robust objective with the simulation in the loop: of the PPMDs of ``mass_ratio`` with
    these ``tunings`` ((natural frequency [rad/s], damping ratio) pairs), those whose worst
    linear abscissa over ``grid_points`` is ``<= -margin`` are screened by the start-up at the
    verification point where bit-bounce is worst (lowest speed, hardest rock), then verified by
    the whole set at every verification point (the ``max_verify`` screen passers with the best
    linear worst case); each step one batched call. Returns the passing tuning with the best
    linear worst case."""
    spec = as_spec(spec)
    pts = np.asarray(grid_points, float).reshape(-1, 2)
    designs = [PPMD.from_ratios(bha.mass, mass_ratio, wf, zf) for wf, zf in tunings]
    a = linear.abscissa(bha, bit, np.tile(pts[:, 0], len(designs)),
                        k_c=np.tile(pts[:, 1], len(designs)),
                        ppmd=[d for d in designs for _ in range(len(pts))],
                        torsion=linearise_delay, linearise_delay=linearise_delay,
                        N=FILTER_DEGREE).reshape(len(designs), len(pts)).max(axis=1)
    keep = [i for i in range(len(designs)) if a[i] <= -margin]
    n_sim = 0
    if not keep:
        return EnvelopeOutcome(None, math.nan, None, len(designs) * len(pts), 0, 0)
    scen = spec.scenario_items()
    required = [(n, s) for n, s in scen if s.required]
    screen_name, screen = next(((n, s) for n, s in required if n == "startup"), required[0])
    screen_spec = replace(spec, scenarios=Scenarios(**{screen_name: screen}))
    worst = min(verification_points, key=lambda p: (p[0], -p[1]))
    sr = run_scenarios(bha, bit, [designs[i] for i in keep], [worst], screen_spec,
                       abscissa=[float(a[i]) for i in keep], t_end=spec.min_duration)
    n_sim += len(keep)
    ok = [keep[j] for j, v in enumerate(verdicts_of(sr, screen_spec)) if v.passed]
    ok = sorted(ok, key=lambda i: a[i])[:max_verify]
    if not ok:
        return EnvelopeOutcome(None, math.nan, None, len(designs) * len(pts), n_sim, 0)
    full = run_scenarios(bha, bit, [designs[i] for i in ok], verification_points, spec,
                         abscissa=[float(a[i]) for i in ok])
    n_sim += len(ok) * len(scen) * len(verification_points)
    passed = [(float(a[i]), designs[i], v) for i, v in zip(ok, verdicts_of(full, spec))
              if v.passed]
    if not passed:
        return EnvelopeOutcome(None, math.nan, None, len(designs) * len(pts), n_sim, 0)
    al, d, v = min(passed, key=lambda t: t[0])
    return EnvelopeOutcome(d, al, v, len(designs) * len(pts), n_sim, len(passed))
