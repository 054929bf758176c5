"""The accepted PPMD's bit-bounce bifurcations: is it stable for every disturbance?

A PPMD that passes the linear margin and the disturbance set can still sit in a bistable band:
near the onset the Hopf point of steady drilling is subcritical, an unstable cycle separates
steady drilling from a large stable bounce cycle, and the band reaches from the Hopf speed to
where the stable bounce branch ends (docs/theory/bifurcation.md). This module runs
:func:`dfwopt.analysis.bit_bounce.bistability` at the accepted design's worst point's formation
stiffness, for the design and for the bare BHA, on the lumped model, and states whether the
band leaves the envelope's speeds free of a stable bounce cycle (``globally_stable``): the
``ppmd.bifurcation`` entry of result.json.
"""
from __future__ import annotations

import math
import sys
import time

from dfwopt.analysis import bit_bounce as bb
from dfwopt.core.units import rad_s_to_rpm
from dfwopt.models.drilling import Drilling
from .result import PPMDCandidate
from .spec import PPMDSpec

__all__ = ["bifurcation_record", "BUDGET", "QUICK_BUDGET"]

#: orbits of the branch from the Hopf point and of the large bounce branch
BUDGET = dict(small_points=30, large_points=40)
QUICK_BUDGET = dict(small_points=15, large_points=20)


def _case(r: bb.Bistability, wall: float) -> dict:
    band = r.bistable_band_rpm
    return {"formation_stiffness_n_per_m": r.formation_stiffness_n_per_m,
            "hopf_speed_rpm": r.hopf.speed_rpm,
            "seed_axial_onset_rpm": r.hopf.seed_axial_onset_rpm,
            "criticality": r.criticality,
            "grazing_speed_rpm": r.grazing_rpm if math.isfinite(r.grazing_rpm) else None,
            "fold_speed_rpm": r.fold_speed_rpm if math.isfinite(r.fold_speed_rpm) else None,
            "stability_lost_by": r.loss or None,
            "bistable_band_rpm": [band[0], band[1]] if band else None,
            "sweep_last_bouncing_rpm": (r.up.last_bouncing_rpm()
                                        if math.isfinite(r.up.last_bouncing_rpm()) else None),
            "large_branch_error": r.large_error or None,
            "wall_s": wall}


def _global(case: dict, lo: float, hi: float) -> bool | None:
    """No stable bounce cycle at the envelope's speeds [lo, hi] rpm: the bistable band (or,
    without a computed band, the sweep's bouncing speeds) lies below ``lo``."""
    band = case["bistable_band_rpm"]
    if band is not None:
        return bool(band[1] < lo)
    last = case["sweep_last_bouncing_rpm"]
    if last is None:
        return True if case["hopf_speed_rpm"] < lo else None
    return bool(last < lo)


def bifurcation_record(spec: PPMDSpec, drilling: Drilling, best: PPMDCandidate, *,
                       quick: bool = False, progress: bool = True) -> dict:
    """The ``ppmd.bifurcation`` record of the accepted design ``best`` (module docstring): its
    Hopf point, criticality, the end of its stable bounce branch and the bistable band at the
    worst point's k_c, the same for the bare BHA under ``bare``, and ``globally_stable``;
    ``{}`` when ``[ppmd] bifurcation = false`` or the design has a torsional absorber the
    lumped flow does not carry."""
    if not spec.bifurcation or best is None or best.ppmd is None:
        return {}
    t0 = time.perf_counter()
    kc = float(best.worst_point[1])
    if spec.kind == "min_mass":
        lo = hi = float(rad_s_to_rpm(spec.speed))
    else:
        lo, hi = (float(rad_s_to_rpm(w)) for w in spec.speed_range)
    budget = QUICK_BUDGET if quick else BUDGET
    bha, bit = drilling.bha, drilling.pdc
    out = {"model": "lumped", "formation_stiffness_n_per_m": kc,
           "envelope_speed_range_rpm": [lo, hi]}
    cases = {}
    for name, f in (("design", best.ppmd), ("bare", None)):
        if progress:
            print(f"ppmd: bifurcations of the {'accepted design' if f else 'bare BHA'} at "
                  f"{kc / 1e6:.1f} MN/m", file=sys.stderr)
        t = time.perf_counter()
        try:
            r = bb.bistability(bha, bit, kc, ppmd=f, **budget)
        except Exception as e:   # the analysis informs: its failure never fails the stage
            cases[name] = {"error": f"{type(e).__name__}: {e}"}
            continue
        cases[name] = _case(r, time.perf_counter() - t)
    d = cases["design"]
    if "error" in d:
        out |= {"error": d["error"]}
    else:
        out |= d
        out["globally_stable"] = _global(d, lo, hi)
    out["bare"] = cases["bare"]
    out["wall_s"] = time.perf_counter() - t0
    return out
