"""What to change when the PPMD stage has no verified candidate: what bound the design, and
suggestions with numbers that a rerun passes (docs/guide/results.md, ``ppmd.what_to_change``).

For the ``robust`` kind (a mass budget over an envelope, seed sec 5.2) two suggestions, each
found by the stage's own searches:

``formation_stiffness_range``
    the widest formation-stiffness envelope the asked mass ratio holds at the asked speeds:
    the envelope is narrowed from the end(s) where the candidates fail (the verification
    points named in their failing checks; the high-stiffness end, where bit-bounce sets in
    first, when the failures name no end) by bisection on the kept width;
``mass_budget_ratio``
    the lightest mass ratio that holds the asked envelope: a geometric ladder up from the
    asked ratio (to ``[ppmd] mass_ratio``'s upper bound), then bisection.

Each probe is the simulation-in-the-loop tuning search of the robust kind
(:func:`dfwopt.ppmd.lightest.verified_tuning_over_envelope` on the tuning grid around the
linear optimum, the envelope's corners as verification points): cheap enough to bisect with.
The probe that ends a bisection is then CONFIRMED by what a rerun does: the stage's
:func:`~dfwopt.ppmd.stage.search_and_verify` with the suggested value (its studies kept in the
run's storage, so a rerun in the same output directory reads them back; the same seed gives the
same trials anywhere). A suggestion whose confirmation fails is moved one step further (at most
:data:`MAX_CONFIRMATIONS` times) and otherwise reported as not found; only confirmed values are
suggested. The other kinds get the binding record only (their searches have no such knob).
"""
from __future__ import annotations

import math
import sys
from dataclasses import replace

from dfwopt.core.units import rad_s_to_rpm
from dfwopt.models.drilling import Drilling
from dfwopt.verification.drilling import describe_point
from .model import envelope_points, ratios
from .spec import PPMDSpec

__all__ = ["what_to_change", "binding_record", "MAX_CONFIRMATIONS", "STIFFNESS_STEP",
           "MASS_LADDER_STEP", "MASS_TOLERANCE"]

#: confirmations (full stage searches) per suggestion
MAX_CONFIRMATIONS = 3
#: resolution of the suggested formation-stiffness envelope [N/m] (the values are whole MN/m)
STIFFNESS_STEP = 1e6
#: the mass ladder's factor, and the bisection's relative tolerance on the mass ratio
MASS_LADDER_STEP = 1.2
MASS_TOLERANCE = 0.04


def binding_record(spec: PPMDSpec, cands, vpoints, sim) -> dict:
    """What bound the design: for each verification point and scenario where some candidate
    failed, how many candidates failed there and with which metrics (most failures first), and
    the simulation-in-the-loop search's outcome counts."""
    label = {describe_point(w, k): (w, k) for w, k in vpoints}
    tally: dict = {}
    tried = [c for c in cands if c.verdict is not None]
    for c in tried:
        seen = set()
        for chk in c.verdict.failing:
            metric, _, where = chk.name.partition(" @ ")
            key = (where, chk.scenario)
            t = tally.setdefault(key, {"candidates": set(), "metrics": []})
            t["candidates"].add(c.name())
            if metric not in t["metrics"]:
                t["metrics"].append(metric)
            seen.add(key)
    rows = []
    for (where, scen), t in sorted(tally.items(), key=lambda kv: -len(kv[1]["candidates"])):
        w, k = label.get(where, (math.nan, math.nan))
        rows.append({"speed_rpm": float(rad_s_to_rpm(w)), "formation_stiffness_n_per_m": float(k),
                     "scenario": scen, "n_candidates_failing": len(t["candidates"]),
                     "metrics": t["metrics"]})
    out = {"kind": "binding", "n_candidates": len(tried), "failures": rows}
    if sim is not None:
        out["simulation_search"] = sim.to_dict()
    return out


def _failing_ends(spec: PPMDSpec, binding: dict) -> str:
    """``"high"``, ``"low"`` or ``"both"``: the formation-stiffness end(s) of the envelope the
    failures name (``"high"`` when they name neither end: bit-bounce sets in there first)."""
    lo, hi = spec.formation_stiffness_range
    ks = [r["formation_stiffness_n_per_m"] for r in binding["failures"]]
    at = lambda x: any(abs(k - x) <= 1e-9 * x for k in ks)   # noqa: E731
    if at(lo) and at(hi):
        return "both"
    return "low" if at(lo) else "high"


def _envelope(spec: PPMDSpec, ends: str, kept: float) -> tuple[float, float]:
    """The asked envelope narrowed to ``kept`` of its width from ``ends``, on whole MN/m
    (rounded inwards)."""
    lo, hi = spec.formation_stiffness_range
    w = kept * (hi - lo)
    if ends == "high":
        a, b = lo, lo + w
    elif ends == "low":
        a, b = hi - w, hi
    else:
        c = 0.5 * (lo + hi)
        a, b = c - 0.5 * w, c + 0.5 * w
    step = STIFFNESS_STEP
    a = max(lo, math.ceil(a / step - 1e-9) * step)
    b = min(hi, math.floor(b / step + 1e-9) * step)
    return float(a), float(b)


class _Prober:
    """The cheap probe (the robust simulation-in-the-loop search at a mass ratio and an
    envelope) and the confirmation (the stage's searches on the changed section)."""

    def __init__(self, spec, drilling, v, url, seed, quick, progress):
        self.spec, self.drilling, self.v, self.url = spec, drilling, v, url
        self.seed, self.quick, self.progress = seed, quick, progress
        r = ratios(drilling.bha, v.found.candidates[0].ppmd)
        self.start = (float(r["natural_frequency_rad_per_s"]), float(r["damping_ratio"]))
        self.n_probes = self.n_confirmations = 0

    def probe(self, mass_ratio: float, krange) -> bool:
        from .lightest import verified_tuning_over_envelope
        from .search import _robust_tunings
        s = self.spec
        self.n_probes += 1
        grid = (3, 3) if self.quick else s.envelope_grid
        pts = envelope_points(s.speed_range, krange, grid)
        (s0, s1), (k0, k1) = s.speed_range, krange
        corners = [(s0, k0), (s0, k1), (s1, k0), (s1, k1)]
        out = verified_tuning_over_envelope(
            self.drilling.bha, self.drilling.pdc, mass_ratio, pts, corners, s.verification,
            margin=s.margin, tunings=_robust_tunings(s, *self.start),
            linearise_delay=s.linearise_delay)
        return out.design is not None

    def confirm(self, spec: PPMDSpec):
        """The stage's searches on ``spec`` (what a rerun runs): its Verified, or None when
        the linear search finds nothing that meets the margin (a rerun would exit 3)."""
        from dfwopt.core.errors import InfeasibleError
        from .stage import search_and_verify
        self.n_confirmations += 1
        if self.progress:
            print("ppmd: confirming a suggestion with the stage's searches", file=sys.stderr)
        try:
            return search_and_verify(spec, self.drilling, self.url, seed=self.seed,
                                     quick=self.quick, progress=False)
        except InfeasibleError:
            return None


def _design_of(v) -> dict:
    best = next(c for c in v.candidates if c.verdict.passed)
    p = best.ppmd
    return {"mass_kg": float(p.mass), "stiffness_n_per_m": float(p.stiffness),
            "damping_n_s_per_m": float(p.damping), "source": best.source,
            "worst_abscissa_per_s": float(best.worst_abscissa)}


def _widest_envelope(pr: _Prober, ends: str) -> dict:
    """The widest envelope the asked mass ratio holds (module docstring)."""
    s = pr.spec
    mu = s.mass_budget_ratio
    lo, hi = s.formation_stiffness_range
    tol = max(STIFFNESS_STEP, (hi - lo) / 32) / (hi - lo)   # in kept fraction
    bad, good = 1.0, None
    kept = 0.5
    while good is None and kept * (hi - lo) >= STIFFNESS_STEP:
        a, b = _envelope(s, ends, kept)
        if b > a and pr.probe(mu, (a, b)):
            good = kept
        else:
            bad, kept = kept, kept / 2
    out = {"kind": "formation_stiffness_range", "problem_key": "ppmd.formation_stiffness_range",
           "mass_budget_ratio": float(mu), "narrowed_from": ends,
           "asked_formation_stiffness_range_n_per_m": [float(lo), float(hi)]}
    if good is None:
        return out | {"found": False, "n_probes": pr.n_probes}
    while bad - good > tol:
        mid = 0.5 * (bad + good)
        a, b = _envelope(s, ends, mid)
        if pr.probe(mu, (a, b)):
            good = mid
        else:
            bad = mid
    for _ in range(MAX_CONFIRMATIONS):
        a, b = _envelope(s, ends, good)
        if not b > a:
            break
        v = pr.confirm(replace(s, formation_stiffness_range=(a, b)))
        if v is not None and v.passed:
            return out | {"found": True, "formation_stiffness_range_n_per_m": [a, b],
                          "kept_fraction": (b - a) / (hi - lo), "confirmed": True,
                          "design": _design_of(v),
                          "toml": f'formation_stiffness_range = ["{a / 1e6:g} MN/m", '
                                  f'"{b / 1e6:g} MN/m"]'}
        good -= tol
        if good <= 0:
            break
    return out | {"found": False, "n_probes": pr.n_probes}


def _round_up(x: float) -> float:
    """``x`` rounded up to three significant figures (a value to type into the file)."""
    e = math.floor(math.log10(x)) - 2
    return math.ceil(x / 10 ** e - 1e-9) * 10 ** e


def _lightest_mass(pr: _Prober) -> dict:
    """The lightest mass ratio that holds the asked envelope (module docstring)."""
    s = pr.spec
    mu0, cap = s.mass_budget_ratio, s.mass_ratio[1]
    krange = s.formation_stiffness_range
    out = {"kind": "mass_budget_ratio", "problem_key": "ppmd.mass_budget_ratio",
           "asked_mass_budget_ratio": float(mu0), "max_mass_ratio": float(cap),
           "formation_stiffness_range_n_per_m": [float(x) for x in krange]}
    bad, good, mu = mu0, None, mu0
    while good is None and mu < cap:
        mu = min(mu * MASS_LADDER_STEP, cap)
        if pr.probe(mu, krange):
            good = mu
        else:
            bad = mu
    if good is None:
        return out | {"found": False}
    while good / bad - 1 > MASS_TOLERANCE:
        mid = math.sqrt(bad * good)
        if pr.probe(mid, krange):
            good = mid
        else:
            bad = mid
    for _ in range(MAX_CONFIRMATIONS):
        mu = min(_round_up(good), cap)
        v = pr.confirm(replace(s, mass_budget_ratio=mu))
        if v is not None and v.passed:
            return out | {"found": True, "mass_budget_ratio": float(mu),
                          "mass_kg": float(mu * pr.drilling.bha.mass), "confirmed": True,
                          "design": _design_of(v), "toml": f"mass_budget_ratio = {mu:g}"}
        if mu >= cap:
            break
        good = mu * (1 + MASS_TOLERANCE)
    return out | {"found": False}


def what_to_change(spec: PPMDSpec, drilling: Drilling, v, url: str, *, seed: int = 0,
                   quick: bool = False, progress: bool = False) -> tuple[dict, ...]:
    """The failed stage's ``what_to_change`` entries (module docstring): the binding record,
    then, for the robust kind, the widest formation-stiffness envelope the asked mass ratio
    holds and the lightest mass ratio that holds the asked envelope, each with ``found``,
    the confirmed value (``toml``: the line to write in ``[ppmd]``), the passing design and
    the probes it took. ``v``: the stage's :class:`~dfwopt.ppmd.stage.Verified`."""
    binding = binding_record(spec, v.candidates, v.points, v.sim)
    if spec.kind != "robust" or spec.torsional or v.found.candidates[0].ppmd is None:
        return (binding, {"kind": "not_searched", "why": (
            "torsional absorbers are not tuned by the simulation-in-the-loop search"
            if spec.torsional else f"no suggestion search for the {spec.kind} kind")},)
    if progress:
        print("ppmd: no candidate passed; searching what to change", file=sys.stderr)
    pr = _Prober(spec, drilling, v, url, seed, quick, progress)
    env = _widest_envelope(pr, _failing_ends(spec, binding))
    n_env = (pr.n_probes, pr.n_confirmations)
    mass = _lightest_mass(pr)
    env |= {"n_probes": n_env[0], "n_confirmations": n_env[1]}
    mass |= {"n_probes": pr.n_probes - n_env[0],
             "n_confirmations": pr.n_confirmations - n_env[1]}
    return binding, env, mass
