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

**Storage and workers.** With a ``study`` (an optuna study, e.g. on PostgreSQL), every probed
mass is one trial (parameter ``mass_ratio``; user attributes :data:`TRIAL_ATTRS`: its tunings'
counts, passers and verdict) and every round one batch of :func:`dfwopt.search.claim_or_read`:
a round already stored is read back (a re-run or the stage after its workers simulates nothing
again), a round is evaluated whole by one worker (the verification's simulated time is the
longest over its batch, so splitting a round would change verdicts), and each worker replays
the same sequence of rounds, so the answer is the one found without a study.
:func:`verified_tuning_over_envelope` keeps its two steps the same way.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from scipy.optimize import minimize

from dfwopt.core.verdict import Verdict
from dfwopt.models.lumped import linear
from dfwopt.verification.disturbances import Scenarios, VerificationSpec, as_spec, run_scenarios
from dfwopt.models.lumped.params import BHA, PPMD
from dfwopt.models.bits import PDCBit
from dfwopt.verification.drilling import verdicts_of

__all__ = ["LightestOutcome", "lightest_verified_ppmd", "EnvelopeOutcome",
           "verified_tuning_over_envelope", "TRIAL_ATTRS", "TUNING_STATUS"]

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
    #: the tuning grid at the found mass: ((natural frequency [rad/s], damping ratio), ...)
    #: and each tuning's outcome (:data:`TUNING_STATUS`); empty when none was found
    tunings: tuple = ()
    status: tuple = ()


def _grid(center_w, center_z, frequency_span, damping_span, n_frequency, n_damping,
          w_bounds, z_bounds):
    w = np.geomspace(center_w * frequency_span[0], center_w * frequency_span[1], n_frequency)
    z = np.geomspace(center_z * damping_span[0], center_z * damping_span[1], n_damping)
    w = w[(w >= w_bounds[0]) & (w <= w_bounds[1])]
    z = z[(z >= z_bounds[0]) & (z <= z_bounds[1])]
    W, Z = np.meshgrid(w, z, indexing="ij")
    return W.ravel(), Z.ravel()


def _screen_spec(spec: VerificationSpec) -> VerificationSpec:
    """The screen: one required scenario (the start-up when the set has one: the scenario that
    rejects most near-onset designs)."""
    required = [(n, s) for n, s in spec.scenario_items() if s.required]
    if not required:
        raise ValueError("verification: no required scenario to search against")
    name, screen = next(((n, s) for n, s in required if n == "startup"), required[0])
    return replace(spec, scenarios=Scenarios(**{name: screen}))


class _MassRounds:
    """The state of one :func:`lightest_verified_ppmd` search at one operating point: each
    probed mass's linear-optimal tuning, its tuning grid, and the rounds evaluated (linear
    filter, screen, verification; module docstring) with their totals."""

    def __init__(self, bha: BHA, bit: PDCBit, point, spec: VerificationSpec, *, margin: float,
                 start_mass_ratio: float, start_tuning, frequency_span, damping_span,
                 n_frequency: int, n_damping: int, natural_frequency_bounds,
                 damping_ratio_bounds, linearise_delay: bool):
        self.bha, self.bit, self.spec, self.margin = bha, bit, spec, margin
        self.w, self.k_c = map(float, point)
        self.screen_spec = _screen_spec(spec)
        self.n_scenarios = len(spec.scenario_items())
        self.start_tuning = start_tuning
        self.w_bounds, self.z_bounds = natural_frequency_bounds, damping_ratio_bounds
        self.linearise_delay = linearise_delay
        self.Wf, self.Zf = _grid(1.0, 1.0, frequency_span, damping_span, n_frequency, n_damping,
                                 (0.0, np.inf), (0.0, np.inf))
        # plus the detuned variants that ride out a start-up most often near the onset: natural
        # frequency x1-1.3, damping ratio x1-3 (the old candidate ladder's tunings)
        self.Lw, self.Lz = np.meshgrid([1.0, 1.1, 1.2, 1.3], [1.0, 1.5, 2.0, 3.0], indexing="ij")
        self.optima = {start_mass_ratio: np.log(start_tuning)}
        self.n_alpha = 0                         # single-design linear evaluations so far
        self.n_sim = self.n_rounds = self.n_lin_total = 0
        self.probed: list[float] = []
        self.records: dict[float, dict] = {}     # mass ratio -> its round record

    def abscissa(self, designs, N=FILTER_DEGREE) -> np.ndarray:
        """Linear abscissa [1/s] of ``designs`` at the point (one batched Chebyshev call)."""
        return linear.abscissa(self.bha, self.bit, np.full(len(designs), self.w), k_c=self.k_c,
                               ppmd=list(designs), torsion=self.linearise_delay,
                               linearise_delay=self.linearise_delay, N=N)

    def alpha1(self, mu: float, x) -> float:
        self.n_alpha += 1
        d = PPMD.from_ratios(self.bha.mass, mu, *np.exp(x))
        return float(linear.abscissa(self.bha, self.bit, [self.w], k_c=self.k_c, ppmd=[d],
                                     torsion=self.linearise_delay,
                                     linearise_delay=self.linearise_delay,
                                     N=FILTER_DEGREE)[0])

    def tuning_grid(self, mu: float) -> list[tuple[float, float]]:
        """The grid around this mass's linear-optimal tuning (Nelder-Mead, warm-started from
        the nearest mass tuned so far) and around the start's tuning, within the bounds."""
        if mu not in self.optima:
            near = min(self.optima, key=lambda m: abs(math.log(m / mu)))
            r = minimize(lambda x: self.alpha1(mu, x), self.optima[near], method="Nelder-Mead",
                         options={"xatol": 1e-2, "fatol": 1e-3, "maxfev": 80})
            self.optima[mu] = r.x
        w0, z0 = np.exp(self.optima[mu])
        ws, zs = self.start_tuning
        W = np.r_[w0 * self.Wf, ws * self.Wf, ws * self.Lw.ravel()]
        Z = np.r_[z0 * self.Zf, zs * self.Zf, zs * self.Lz.ravel()]
        ok = ((W >= self.w_bounds[0]) & (W <= self.w_bounds[1])
              & (Z >= self.z_bounds[0]) & (Z <= self.z_bounds[1]))
        return sorted(set(zip(W[ok], Z[ok])))

    def grid_status(self, mu: float) -> tuple[tuple, tuple]:
        """The tuning grid of a probed mass ratio and each tuning's outcome: ``"passed"`` (a
        passer of its round record) or ``"rejected"`` (the linear filter, the screen or the
        whole set turned it down; the record keeps the passers only)."""
        grid = self.tuning_grid(mu)
        rec = self.records.get(float(mu), {})
        passed = {(round(w, 9), round(z, 9)) for w, z, _ in rec.get("passers", [])}
        status = tuple("passed" if (round(float(w), 9), round(float(z), 9)) in passed
                       else "rejected" for w, z in grid)
        return tuple((float(w), float(z)) for w, z in grid), status

    def evaluate(self, mus) -> list[dict]:
        """Linear filter, screen, verify at these mass ratios: a record per mass (module
        docstring; all masses in one linear call and at most two simulator calls)."""
        grids, n_lin = [], []
        for mu in mus:
            c0 = self.n_alpha
            grids.append(self.tuning_grid(mu))
            n_lin.append(self.n_alpha - c0 + len(grids[-1]))
        owner = [j for j, g in enumerate(grids) for _ in g]
        designs = [PPMD.from_ratios(self.bha.mass, mu, wf, zf) for mu, g in zip(mus, grids)
                   for wf, zf in g]
        tunings = [t for g in grids for t in g]
        rec = [{"mass_ratio": float(mu), "optimum": [float(x) for x in self.optima[mu]],
                "n_tunings": len(g), "n_linear": n, "n_linear_passed": 0, "n_screened": 0,
                "n_screen_passed": 0, "n_passed": 0, "n_simulated": 0, "passers": [],
                "verdict": None, "passed": False, "n_simulator_calls": 0}
               for mu, g, n in zip(mus, grids, n_lin)]
        # the filter at a fixed Chebyshev degree (Newton-refined: the roots it finds are exact;
        # one it missed only lets a design through to the simulation, which judges it)
        a = self.abscissa(designs)
        keep = [i for i in range(len(designs)) if a[i] <= -self.margin]
        for i in keep:
            for key in ("n_linear_passed", "n_screened", "n_simulated"):
                rec[owner[i]][key] += 1
        passers, calls = self._simulate(designs, a, keep, owner, rec)
        for j, lst in passers.items():
            lst.sort(key=lambda t: t[0])     # per mass: the best linear margin first
            rec[j].update(passers=[[float(tunings[i][0]), float(tunings[i][1]), x]
                                   for x, i, _ in lst],
                          verdict=_verdict_plain(lst[0][2]), passed=True, n_passed=len(lst))
        for r in rec:
            r["n_simulator_calls"] = calls
        return rec

    def _simulate(self, designs, a, keep, owner, rec):
        """The screen of the filter's survivors ``keep`` (the set's shortest simulated time),
        then the whole set for the screen's passers: ``({mass index: [(abscissa, design index,
        verdict), ...]}, simulator calls)``."""
        ok, passers, calls = [], {}, 0
        pt = [(self.w, self.k_c)]
        if keep:
            sr = run_scenarios(self.bha, self.bit, [designs[i] for i in keep], pt,
                               self.screen_spec, abscissa=[float(a[i]) for i in keep],
                               t_end=self.spec.min_duration)
            calls += 1
            ok = [keep[j] for j, v in enumerate(verdicts_of(sr, self.screen_spec)) if v.passed]
        if ok:
            full = run_scenarios(self.bha, self.bit, [designs[i] for i in ok], pt, self.spec,
                                 abscissa=[float(a[i]) for i in ok])
            calls += 1
            for i, v in zip(ok, verdicts_of(full, self.spec)):
                r = rec[owner[i]]
                r["n_screen_passed"] += 1
                r["n_simulated"] += self.n_scenarios
                if v.passed:
                    passers.setdefault(owner[i], []).append((float(a[i]), i, v))
        return passers, calls

    def round(self, mus, study=None, poll_s: float = 0.5) -> dict:
        """The round's records (evaluated here, or read from / shared through ``study``); the
        passers per mass, ``{mass ratio: [(PPMD, abscissa, verdict of the first), ...]}``."""
        if study is None:
            recs = self.evaluate(mus)
        else:
            from dfwopt.search import claim_or_read
            from optuna.distributions import FloatDistribution
            recs, _ = claim_or_read(
                study, "mass_ratio", mus,
                lambda keys: {float(mu): (float(mu), r)
                              for mu, r in zip(keys, self.evaluate(keys))},
                distribution=FloatDistribution(1e-9, 1e3, log=True), poll_s=poll_s)
            for mu, r in zip(mus, recs):
                self.optima.setdefault(mu, np.array(r["optimum"], float))
        self.probed.extend(m * self.bha.mass for m in mus)
        self.records.update((float(mu), r) for mu, r in zip(mus, recs))
        self.n_sim += sum(r["n_simulated"] for r in recs)
        self.n_rounds += recs[0]["n_simulator_calls"] if recs else 0
        self.n_lin_total += sum(r["n_linear"] for r in recs)
        out = {}
        for mu, r in zip(mus, recs):
            if r["passed"]:
                v = _verdict_from(r["verdict"])
                out[mu] = [(PPMD.from_ratios(self.bha.mass, mu, wf, zf), a, v if j == 0 else None)
                           for j, (wf, zf, a) in enumerate(r["passers"])]
        return out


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
                           linearise_delay: bool = False, study=None,
                           poll_s: float = 0.5) -> LightestOutcome:
    """The lightest PPMD at ``point`` = (speed [rad/s], k_c [N/m]) whose linear abscissa is
    ``<= -margin`` and that passes ``spec``'s disturbance set (module docstring).

    ``start_mass_ratio`` and ``start_tuning`` (natural frequency [rad/s], damping ratio) are the
    linear minimum's; the tuning grid is centred on that tuning.

    ``study``: an optuna study (:func:`dfwopt.ppmd.search.open_simulation_study`) that keeps one
    trial per probed mass (parameter ``mass_ratio``, value the mass ratio, user attributes
    :data:`TRIAL_ATTRS`); each round is one :func:`dfwopt.search.claim_or_read` batch, so a round
    already stored is read back, not simulated again, and workers on the same study share the
    rounds (one worker per round: the round's simulator calls are those of a run without a
    study, and so is the result). ``poll_s``: how often a worker waiting for another worker's
    round looks again [s].
    """
    s = _MassRounds(bha, bit, point, as_spec(spec), margin=margin,
                    start_mass_ratio=start_mass_ratio, start_tuning=start_tuning,
                    frequency_span=frequency_span, damping_span=damping_span,
                    n_frequency=n_frequency, n_damping=n_damping,
                    natural_frequency_bounds=natural_frequency_bounds,
                    damping_ratio_bounds=damping_ratio_bounds, linearise_delay=linearise_delay)
    mu_fail = start_mass_ratio / coarse_step     # below the linear minimum nothing can pass
    mu = start_mass_ratio
    found: dict = {}
    while True:                                  # expand: a geometric ladder, per_round a call
        mus = sorted({min(mu * coarse_step ** j, max_mass_ratio) for j in range(per_round)})
        found = s.round(mus, study, poll_s)
        if found:
            below = [m for m in mus if m < min(found)]
            mu_fail = max(below) if below else mu_fail
            break
        mu_fail = mus[-1]
        if mus[-1] >= max_mass_ratio:
            return LightestOutcome(None, math.nan, None, (mu_fail * bha.mass, math.nan),
                                   s.n_lin_total, s.n_sim, s.n_rounds, tuple(s.probed))
        mu = mus[-1] * coarse_step
    best_mu = min(found)
    while best_mu / mu_fail > fine_step:         # refine: k-section of [fail, pass]
        r = (best_mu / mu_fail) ** (1.0 / (per_round + 1))
        mus = [mu_fail * r ** j for j in range(1, per_round + 1)]
        more = s.round(mus, study, poll_s)
        if more:
            lighter = min(more)
            below = [m for m in mus if m < lighter]
            mu_fail = max(below) if below else mu_fail
            best_mu, found = lighter, more
        else:
            mu_fail = mus[-1]
    d, _, v = found[best_mu][0]
    a = float(s.abscissa([d], N=None)[0])
    tunings, status = s.grid_status(best_mu)
    return LightestOutcome(d, a, v, (mu_fail * bha.mass, best_mu * bha.mass), s.n_lin_total,
                           s.n_sim, s.n_rounds, tuple(s.probed), tunings, status)


#: a searched tuning's outcome: failed the linear filter, the start-up screen or the whole set;
#: passed the screen but was not verified (beyond ``max_verify``); passed the whole set.
#: ``"rejected"``: turned down at one of the first three (:func:`lightest_verified_ppmd` keeps
#: the passers only)
TUNING_STATUS = ("linear", "screen", "verification", "unverified", "passed", "rejected")


def _envelope_status(n: int, r0: dict, r1: dict | None) -> tuple:
    """Each tuning's :data:`TUNING_STATUS` from the two steps' records."""
    st = ["linear"] * n
    for i in r0.get("kept", []):
        st[i] = "screen"
    for i in r0.get("screen_passed", []):
        st[i] = "unverified"
    for i in (r1 or {}).get("verified", []):
        st[i] = "verification"
    for i in (r1 or {}).get("passed", []):
        st[i] = "passed"
    return tuple(st)


#: the user attributes of a probed mass's trial (:func:`lightest_verified_ppmd` with a study):
#: its linear-optimal log tuning, the grid's size and how many tunings passed the linear filter,
#: the screen and the whole set, the passers ``[natural frequency, damping ratio, abscissa]``
#: (best linear margin first), the verdict of the first, the simulator runs and calls
TRIAL_ATTRS = ("mass_ratio", "optimum", "n_tunings", "n_linear", "n_linear_passed",
               "n_screened", "n_screen_passed", "n_passed", "n_simulated", "passers", "verdict",
               "passed", "n_simulator_calls")


def _num(x: float):
    return float(x) if math.isfinite(x) else repr(float(x))


def _verdict_plain(v: Verdict) -> dict:
    """A verdict as JSON (non-finite values as their repr), rebuilt by :func:`_verdict_from`."""
    return {"stage": v.stage, "candidate": v.candidate, "diverged": bool(v.diverged),
            "note": v.note, "checks": [[c.name, _num(c.value), _num(c.limit), c.unit, c.sense,
                                         c.scenario] for c in v.checks]}


def _verdict_from(d: dict | None) -> Verdict | None:
    if d is None:
        return None
    from dfwopt.core.verdict import Check
    return Verdict(d["stage"], d["candidate"],
                   tuple(Check(n, float(val), float(lim), u, sense, sc)
                         for n, val, lim, u, sense, sc in d["checks"]),
                   d["diverged"], d["note"])


@dataclass(frozen=True)
class EnvelopeOutcome:
    """What :func:`verified_tuning_over_envelope` found."""

    design: PPMD | None            #: the passing tuning with the best linear worst case
    worst_abscissa: float          #: its worst linear abscissa over the grid [1/s]
    verdict: Verdict | None
    n_linear: int
    n_simulated: int
    n_passed: int                  #: tunings that passed the whole set
    #: every searched tuning ((natural frequency [rad/s], damping ratio), ...) and its outcome
    #: (:data:`TUNING_STATUS`), in the order given
    tunings: tuple = ()
    status: tuple = ()


def verified_tuning_over_envelope(bha: BHA, bit: PDCBit, mass_ratio: float,
                                  grid_points, verification_points, spec: VerificationSpec, *,
                                  margin: float, tunings, linearise_delay: bool = False,
                                  max_verify: int = 24, study=None,
                                  poll_s: float = 0.5) -> EnvelopeOutcome:
    """The robust objective with the simulation in the loop: of the PPMDs of ``mass_ratio`` with
    these ``tunings`` ((natural frequency [rad/s], damping ratio) pairs), those whose worst
    linear abscissa over ``grid_points`` is ``<= -margin`` are screened by the start-up at the
    verification point where bit-bounce is worst (lowest speed, hardest rock), then verified by
    the whole set at every verification point (the ``max_verify`` screen passers with the best
    linear worst case); each step one batched call. Returns the passing tuning with the best
    linear worst case.

    ``study``: an optuna study that keeps the two steps as two trials (parameter ``phase``: 0
    the linear filter and the screen, 1 the verification; user attributes: the tunings' worst
    abscissas, the screen's passers, the verified ones with the verdict of the best), read back
    by a re-run and shared by workers (:func:`dfwopt.search.claim_or_read`).
    """
    spec = as_spec(spec)
    pts = np.asarray(grid_points, float).reshape(-1, 2)
    tunings = [(float(wf), float(zf)) for wf, zf in tunings]
    designs = [PPMD.from_ratios(bha.mass, mass_ratio, wf, zf) for wf, zf in tunings]
    n_lin = len(designs) * len(pts)
    scen = spec.scenario_items()
    required = [(n, s) for n, s in scen if s.required]
    screen_name, screen = next(((n, s) for n, s in required if n == "startup"), required[0])
    screen_spec = replace(spec, scenarios=Scenarios(**{screen_name: screen}))
    vpoints = [tuple(map(float, p)) for p in verification_points]
    worst = min(vpoints, key=lambda p: (p[0], -p[1]))

    def phase0():
        a = linear.abscissa(bha, bit, np.tile(pts[:, 0], len(designs)),
                            k_c=np.tile(pts[:, 1], len(designs)),
                            ppmd=[d for d in designs for _ in range(len(pts))],
                            torsion=linearise_delay, linearise_delay=linearise_delay,
                            N=FILTER_DEGREE).reshape(len(designs), len(pts)).max(axis=1)
        keep = [i for i in range(len(designs)) if a[i] <= -margin]
        ok = []
        if keep:
            sr = run_scenarios(bha, bit, [designs[i] for i in keep], [worst], screen_spec,
                               abscissa=[float(a[i]) for i in keep], t_end=spec.min_duration)
            ok = [keep[j] for j, v in enumerate(verdicts_of(sr, screen_spec)) if v.passed]
        return {"phase": 0, "abscissa": [_num(x) for x in a], "kept": keep,
                "screen_passed": ok, "n_simulated": len(keep)}

    def phase1(r0):
        a = [float(x) for x in r0["abscissa"]]
        ok = sorted(r0["screen_passed"], key=lambda i: a[i])[:max_verify]
        passed = []
        if ok:
            full = run_scenarios(bha, bit, [designs[i] for i in ok], vpoints, spec,
                                 abscissa=[a[i] for i in ok])
            passed = [(a[i], i, v) for i, v in zip(ok, verdicts_of(full, spec)) if v.passed]
        best = min(passed, key=lambda t: t[0]) if passed else None
        return {"phase": 1, "verified": ok, "passed": [i for _, i, _ in passed],
                "best": None if best is None else best[1],
                "verdict": None if best is None else _verdict_plain(best[2]),
                "n_simulated": len(ok) * len(scen) * len(vpoints)}

    def step(key, run):
        if study is None:
            return run()
        from optuna.distributions import FloatDistribution
        from dfwopt.search import claim_or_read
        (r,), _ = claim_or_read(study, "phase", [key],
                                lambda keys: {keys[0]: (float(key), run())},
                                distribution=FloatDistribution(0.0, 1.0), poll_s=poll_s)
        return r

    r0 = step(0, phase0)
    tun = tuple(tunings)
    if not r0["kept"]:
        return EnvelopeOutcome(None, math.nan, None, n_lin, 0, 0, tun,
                               _envelope_status(len(tun), r0, None))
    if not r0["screen_passed"]:
        return EnvelopeOutcome(None, math.nan, None, n_lin, r0["n_simulated"], 0, tun,
                               _envelope_status(len(tun), r0, None))
    r1 = step(1, lambda: phase1(r0))
    n_sim = r0["n_simulated"] + r1["n_simulated"]
    status = _envelope_status(len(tun), r0, r1)
    if r1["best"] is None:
        return EnvelopeOutcome(None, math.nan, None, n_lin, n_sim, 0, tun, status)
    i = r1["best"]
    return EnvelopeOutcome(designs[i], float(r0["abscissa"][i]), _verdict_from(r1["verdict"]),
                           n_lin, n_sim, len(r1["passed"]), tun, status)
