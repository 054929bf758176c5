"""How sure the accepted PPMD is: what its pass rests on, and its re-check on the FEM BHA.

The stage's verdict is the one of ``[drilling] model`` (the seed's lumped 2-DOF BHA by
default, Table 5.1: no axial structural damping, the drill pipe's C_T on the torsion). Two
questions a reader of a pass asks, answered from the result (docs/guide/results.md,
``ppmd.robustness``):

* **how many of the searched tunings pass**, and how far the nearest rejected one is from the
  accepted tuning (relative distance in k and c): a design alone in a sea of rejected tunings
  rests on its exact numbers (:class:`~dfwopt.ppmd.result.TuningSearch`);
* **does it pass on the flexible BHA**: the accepted design on the FEM BHA of ``[drilling.fem]``
  (docs/theory/fem.md; the PPMD at ``ppmd_depth``) at each structural damping ratio of
  ``[ppmd] robustness_damping`` (1, 2 and 5 % by default: the seed states none, and the FEM
  onset depends on it, seed sec 5.1.3). Linear first: the Chebyshev spectral abscissa of the
  FEM delay model (:func:`dfwopt.models.fem.linear.pdc_model`) at every verification point,
  for the accepted design, the bare BHA and the lumped search's passing tunings nearest the
  accepted one; the nonlinear FEM simulation of the disturbance set
  (:func:`dfwopt.verification.drilling.verify_by_simulation`) only where the accepted design
  meets the linear margin (a design the linear FEM model calls unstable, or short of the
  margin, cannot pass the set's growth and amplitude checks there).

:func:`rests_on` states, from the record alone, whether the pass depends on the lumped model
(it fails on the FEM at every damping checked) or on some damping values only.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import replace

import numpy as np

from dfwopt.models.drilling import Drilling
from dfwopt.models.lumped.params import PPMD
from .result import PPMDCandidate, TuningSearch
from .spec import PPMDSpec

__all__ = ["robustness_record", "searched_tunings", "fem_worst_abscissa", "rests_on",
           "fem_passes", "damping_of", "MAX_FEM_TUNINGS", "N_TOL"]

#: lumped passing tunings (the accepted one included) re-checked linearly on the FEM at each
#: damping: the nearest the accepted one in relative (k, c) distance
MAX_FEM_TUNINGS = 6
#: relative change of the rightmost unrefined roots at which the Chebyshev degree of the FEM
#: check stops growing (the roots are Newton-refined after it; the check compares the abscissa
#: with the margin, so it needs the rightmost root, not the degree of 1e-8)
N_TOL = 1e-5


def damping_of(drilling: Drilling, model: str | None = None) -> dict:
    """The damping a verdict on ``model`` (default ``drilling.model``) rests on, as result
    keys: the lumped BHA's (no axial structural damping; C_T) or the FEM's structural
    damping ratio and its reference frequency (None: the FEM-BHA's first flexible axial
    mode)."""
    model = model or drilling.model
    if model == "lumped":
        return {"model": "lumped", "axial_structural_damping_ratio": 0.0,
                "torsional_damping_n_m_s_per_rad": float(drilling.bha.torsional_damping)}
    f = drilling.fem
    return {"model": model, "structural_damping_ratio": float(f.ratio),
            "reference_frequency_hz": None if f.frequency is None else float(f.frequency)}


def searched_tunings(best: PPMDCandidate, cands, sim: TuningSearch | None) -> TuningSearch:
    """The designs the accepted one was chosen among: the simulation-in-the-loop search's
    tunings when the accepted design is its find, else the verified candidates."""
    if sim is not None and best.source.startswith("simulation in the loop"):
        return sim
    tried = [c for c in cands if c.verdict is not None and c.ppmd is not None]
    designs = tuple((c.ppmd.mass, c.ppmd.stiffness, c.ppmd.damping) for c in tried)
    status = tuple("passed" if c.verdict.passed else "verification" for c in tried)
    acc = next((i for i, c in enumerate(tried) if c.name() == best.name()), None)
    return TuningSearch("candidates", designs, status, acc)


def _fem_drilling(drilling: Drilling, ratio: float) -> Drilling:
    model = "fem_bha" if drilling.model == "lumped" else drilling.model
    return replace(drilling, model=model, fem=replace(drilling.fem, ratio=float(ratio)))


def fem_worst_abscissa(drilling: Drilling, designs, points, *,
                       linearise_delay: bool = False) -> np.ndarray:
    """Worst Chebyshev spectral abscissa [1/s] over ``points`` ((speed [rad/s], k_c [N/m]), ...)
    of each design (a PPMD, None: the bare BHA) on ``drilling``'s FEM (``model`` a FEM), the
    PPMD at ``[drilling.fem] ppmd_depth``, reduced as the FEM simulator reduces it."""
    from dfwopt.models.drilling import fem_model
    from dfwopt.models.fem import assembly as F
    from dfwopt.models.fem import linear as FL
    from dfwopt.verification.disturbances import fem_ppmd_depth
    base = fem_model(drilling)
    depth = fem_ppmd_depth(drilling, base)
    out = []
    for p in designs:
        m = base if p is None else fem_model(drilling, (F.Attachment.from_ppmd(depth, p),))
        red = FL.bit_reduction(m, cutoff_hz=drilling.fem.cutoff)
        out.append(max(FL.pdc_model(red, drilling.pdc.with_stiffness(k), w,
                                    static_load=drilling.bha.static_load,
                                    linearise_delay=linearise_delay)
                       .spectral_abscissa(n_tol=N_TOL) for w, k in points))
    return np.asarray(out, float)


def _nearest_first(search: TuningSearch, limit: int) -> list[int]:
    """The passing designs of ``search``, the accepted first, then by relative (k, c)
    distance from it; at most ``limit``."""
    ref = search.designs[search.accepted]
    ok = [i for i, s in enumerate(search.status) if s == "passed" and i != search.accepted]
    ok.sort(key=lambda i: math.hypot(*search.distance(i, ref)))
    return [search.accepted, *ok][:limit]


def robustness_record(spec: PPMDSpec, drilling: Drilling, best: PPMDCandidate, cands,
                      sim: TuningSearch | None, vpoints, *, progress: bool = False) -> dict:
    """``ppmd.robustness`` of the accepted candidate ``best`` (module docstring): the model
    and damping the verdict rests on, the searched tunings (how many pass, the nearest
    rejected), and per ``spec.robustness_damping`` value the FEM re-check (the accepted
    design's worst linear abscissa and whether it meets the margin, the bare BHA's, how many
    of the lumped passing tunings nearest the accepted one meet it, the nearest that does
    not, and the simulated verdict where it was simulated); ``rests_on`` (:func:`rests_on`)
    and the wall time of the re-check."""
    t0 = time.perf_counter()
    searched = searched_tunings(best, cands, sim)
    rec = {"verdict_model": damping_of(drilling), "tunings": searched.to_dict()}
    if best.ppmd is None or not spec.robustness_damping:
        rec["fem"] = []
        rec["rests_on"] = rests_on(rec)
        return rec
    if searched.accepted is not None:
        idx = _nearest_first(searched, MAX_FEM_TUNINGS)
        designs = [PPMD(*searched.designs[i]) for i in idx]
    else:
        idx, designs = [], [best.ppmd]
    rows = []
    for z in spec.robustness_damping:
        dz = _fem_drilling(drilling, z)
        if progress:
            print(f"ppmd: FEM re-check on {dz.model}, structural damping {100 * z:g} %",
                  file=sys.stderr)
        a = fem_worst_abscissa(dz, [*designs, None], vpoints,
                               linearise_delay=spec.linearise_delay)
        acc, bare, tun = float(a[0]), float(a[-1]), a[:-1]
        ok = acc <= -spec.margin
        row = {"structural_damping_ratio": float(z), "model": dz.model,
               "linear_worst_abscissa_per_s": acc, "linear_margin_met": bool(ok),
               "no_ppmd_linear_worst_abscissa_per_s": bare,
               "n_tunings_checked": len(designs),
               "n_tunings_linear_passed": int(np.sum(tun <= -spec.margin))}
        rej = [j for j in range(1, len(designs)) if tun[j] > -spec.margin]
        row["nearest_linear_rejected"] = None
        if rej and searched.accepted is not None:
            ref = searched.designs[searched.accepted]
            j = min(rej, key=lambda j: math.hypot(*searched.distance(idx[j], ref)))
            dk, dc = searched.distance(idx[j], ref)
            row["nearest_linear_rejected"] = {
                "stiffness_n_per_m": float(designs[j].stiffness),
                "damping_n_s_per_m": float(designs[j].damping),
                "linear_worst_abscissa_per_s": float(tun[j]),
                "stiffness_relative_distance_fraction": float(dk),
                "damping_relative_distance_fraction": float(dc)}
        row["simulated"] = bool(ok)
        row["simulated_passed"] = None
        row["simulated_reason"] = ("not simulated: the linear FEM model misses the margin "
                                   f"(abscissa {acc:+.3g} 1/s > {-spec.margin:g} 1/s)")
        if ok:
            from dfwopt.verification.drilling import verify_by_simulation
            (v,) = verify_by_simulation(dz.bha, dz.pdc, [best.ppmd], vpoints,
                                        spec.verification, names=[best.name()], drilling=dz)
            row["simulated_passed"] = bool(v.passed)
            row["simulated_reason"] = v.first_failure or "passed"
        rows.append(row)
    rec["fem"] = rows
    rec["ppmd_depth_m"] = _depth(drilling)
    rec["rests_on"] = rests_on(rec)
    rec["wall_time_s"] = time.perf_counter() - t0
    return rec


def _depth(drilling: Drilling) -> float:
    from dfwopt.verification.disturbances import fem_ppmd_depth
    return float(fem_ppmd_depth(_fem_drilling(drilling, drilling.fem.ratio)))


def fem_passes(row: dict) -> bool:
    """Whether the accepted design passed the FEM re-check at this damping row: the linear
    margin met and the simulated set passed."""
    return bool(row.get("linear_margin_met")) and row.get("simulated_passed") is True


def rests_on(rec: dict) -> str:
    """What the pass depends on, from a ``ppmd.robustness`` record: ``"lumped_model"`` (a
    lumped verdict that fails on the FEM at every damping checked), ``"damping"`` (it passes
    on the FEM at some damping values only, or, for a FEM verdict, at none of the others),
    ``"one_tuning"`` (it passes on the FEM at every value, but it is the only searched tuning
    that passed), ``""`` (none of these; also when no FEM re-check ran and more than one
    tuning passed)."""
    rows = rec.get("fem") or []
    ok = [fem_passes(r) for r in rows]
    if rows and not any(ok):
        lumped = rec.get("verdict_model", {}).get("model", "lumped") == "lumped"
        return "lumped_model" if lumped else "damping"
    if rows and not all(ok):
        return "damping"
    t = rec.get("tunings", {})
    if t.get("n_passed", 0) == 1 and t.get("n_searched", 0) > 1:
        return "one_tuning"
    return ""
