"""Bifurcation analysis of bit-bounce (seed sec 6.2, item h; docs/theory/bifurcation.md).

For each design (``bare``: the Table 5.1 BHA; ``ppmd``: the same BHA with the PPMD of the
study file, by default the ``flywheel_1kwh`` solve's accepted design) at each formation
stiffness: the Hopf point of steady drilling (the linear onset), the branch of periodic orbits
it starts continued in the top-drive speed, the large bounce branch continued from the
brute-force sweep's last bouncing cycle to where its stable orbits end (the fold), and the
brute-force sweeps (up from a bounce cycle, down from steady drilling: the hysteresis loop)
(:func:`dfwopt.analysis.bit_bounce.bistability`).

Writes ``branches.csv`` (every orbit and the special points), ``sweeps.csv``, ``bands.csv``,
``diagram.png`` and ``report.md``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dfwopt.analysis import bit_bounce as bb
from dfwopt.core.recording import csv_text, save_figure, subplots
from dfwopt.models.bits import PDCBit
from dfwopt.models.lumped.params import BHA, PPMD
from . import progress, study_params, write_study

__all__ = ["run", "compute", "tables", "figures", "render", "BifurcationData"]

TITLE = "Bifurcation analysis of bit-bounce: Hopf points, folds and the bistable band"
DEFAULTS = dict(stiffnesses_n_per_m=[80e6, 134.4e6, 160e6], designs=["bare", "ppmd"],
                ppmd_name="flywheel_1kwh", ppmd_mass_kg=13050.0,
                ppmd_stiffness_n_per_m=4.21e7, ppmd_damping_n_s_per_m=3.44e5,
                small_points=40, large_points=60, sweep_step_rpm=1.0)
QUICK = dict(stiffnesses_n_per_m=[134.4e6], designs=["bare"], small_points=12,
             large_points=20, sweep_step_rpm=1.0)
BRANCH_COLUMNS = ["design", "formation_stiffness_n_per_m", "parameter", "parameter_value",
                  "amplitude_m_per_s", "period_s", "stable", "max_multiplier_abs", "off_bottom",
                  "label"]


@dataclass(frozen=True)
class BifurcationData:
    """The study's results: one :class:`~dfwopt.analysis.bit_bounce.Bistability` per
    (design name, k_c), the PPMD used, and the wall time of each [s]."""

    cases: tuple          # ((design, Bistability, wall_s), ...)
    ppmd: PPMD | None
    ppmd_name: str
    quick: bool


def _design_name(design: str, p: dict) -> str:
    return "bare" if design == "bare" else p["ppmd_name"]


def compute(p: dict, quick: bool = False) -> BifurcationData:
    import time
    bha, bit = BHA(), PDCBit()
    for d in p["designs"]:
        if d not in ("bare", "ppmd"):
            raise ValueError(f"designs: 'bare' or 'ppmd', got {d!r}")
    ppmd = PPMD(mass=float(p["ppmd_mass_kg"]), stiffness=float(p["ppmd_stiffness_n_per_m"]),
                damping=float(p["ppmd_damping_n_s_per_m"])) if "ppmd" in p["designs"] else None
    jobs = [(d, float(k)) for d in p["designs"] for k in p["stiffnesses_n_per_m"]]
    cases = []
    for d, k in progress(jobs, desc="bifurcation", unit="case"):
        t0 = time.perf_counter()
        r = bb.bistability(bha, bit, k, ppmd=ppmd if d == "ppmd" else None,
                           sweep_step_rpm=float(p["sweep_step_rpm"]),
                           small_points=int(p["small_points"]),
                           large_points=int(p["large_points"]))
        cases.append((_design_name(d, p), r, time.perf_counter() - t0))
    return BifurcationData(cases=tuple(cases), ppmd=ppmd, ppmd_name=p["ppmd_name"], quick=quick)


def _branch_rows(data: BifurcationData) -> list[list]:
    rows = []
    for name, r, _ in data.cases:
        for br in (r.small, r.large):
            if br is None:
                continue
            for x in br.rows():
                rows.append([name, r.formation_stiffness_n_per_m, br.flow.parameter,
                             x["parameter_value"], x["amplitude_m_per_s"], x["period_s"],
                             "true" if x["stable"] else "false", x["max_multiplier_abs"],
                             "true" if x["off_bottom"] else "false", x["label"]])
    return rows


def tables(data: BifurcationData) -> dict[str, str]:
    sweeps = []
    bands = []
    for name, r, wall in data.cases:
        for s in (r.up, r.down):
            for v, a, f in zip(s.speeds_rpm, s.amplitude_m_per_s, s.off_bottom_fraction):
                sweeps.append([name, r.formation_stiffness_n_per_m, s.direction, s.start, v, a, f])
        band = r.bistable_band_rpm or (math.nan, math.nan)
        last = r.up.last_bouncing_rpm()
        bands.append([name, r.formation_stiffness_n_per_m, r.hopf.speed_rpm,
                      r.hopf.seed_axial_onset_rpm, r.criticality, r.grazing_rpm,
                      r.fold_speed_rpm, band[0], band[1], last, r.fold_speed_rpm - last,
                      r.small.wall_s if r.small else math.nan,
                      len(r.small.branch.orbits) if r.small else 0,
                      r.large.wall_s if r.large else math.nan,
                      len(r.large.branch.orbits) if r.large else 0, wall])
    return {
        "branches.csv": csv_text(BRANCH_COLUMNS, _branch_rows(data)),
        "sweeps.csv": csv_text(["design", "formation_stiffness_n_per_m", "direction", "start",
                                "speed_rpm", "amplitude_m_per_s", "off_bottom_fraction"],
                               sweeps),
        "bands.csv": csv_text(["design", "formation_stiffness_n_per_m", "hopf_speed_rpm",
                               "seed_axial_onset_rpm", "criticality", "grazing_speed_rpm",
                               "fold_speed_rpm", "bistable_low_rpm", "bistable_high_rpm",
                               "sweep_last_bouncing_rpm", "fold_minus_sweep_rpm",
                               "small_branch_wall_s", "small_branch_orbits",
                               "large_branch_wall_s", "large_branch_orbits", "case_wall_s"],
                              bands)}


def figures(data: BifurcationData, out_dir: Path) -> dict[str, Path]:
    n = len(data.cases)
    fig, axes = subplots(n, 1, figsize=(7.5, 3.2 * n), squeeze=False, layout="constrained")
    for ax, (name, r, _) in zip(axes[:, 0], data.cases):
        for br, colour, lab in ((r.small, "C0", "from the Hopf point"),
                                (r.large, "C1", "large bounce branch")):
            if br is None:
                continue
            p = br.branch.p
            a = br.amplitude_m_per_s() * 1e3
            st = np.array([o.stable for o in br.branch.orbits])
            ax.plot(np.where(st, p, np.nan), np.where(st, a, np.nan), "-", color=colour,
                    label=f"{lab}, stable")
            ax.plot(np.where(~st, p, np.nan), np.where(~st, a, np.nan), "--", color=colour,
                    label=f"{lab}, unstable")
        ax.plot(r.up.speeds_rpm, r.up.amplitude_m_per_s * 1e3, "^", ms=4, color="k",
                mfc="none", label="simulation, sweeping up")
        ax.plot(r.down.speeds_rpm, r.down.amplitude_m_per_s * 1e3, "v", ms=4, color="0.5",
                mfc="none", label="simulation, sweeping down")
        ax.plot([r.hopf.speed_rpm], [0.0], "o", color="C3", label="Hopf point")
        if math.isfinite(r.fold_speed_rpm):
            ax.axvline(r.fold_speed_rpm, color="C2", lw=0.8, ls=":",
                       label="end of the stable bounce branch")
        ax.set_xlabel("top-drive speed [rpm]")
        ax.set_ylabel("axial velocity amplitude [mm/s]")
        ax.set_title(f"{name}, k_c = {r.formation_stiffness_n_per_m / 1e6:.1f} MN/m")
        ax.legend(fontsize=7, loc="best")
    return {"diagram.png": save_figure(fig, out_dir / "diagram.png")}


def render(data: BifurcationData, doc) -> None:
    from dfwopt.core.document import fmt
    if data.quick:
        doc.p("Quick mode: coarser sweeps and shorter branches than the full study.")
    if data.ppmd is not None:
        doc.p(f"The PPMD ({data.ppmd_name}): {fmt(data.ppmd.mass)} kg, "
              f"k {data.ppmd.stiffness:.3g} N/m, c {data.ppmd.damping:.3g} N s/m.")
    doc.h("Hopf points, folds and the bistable band")
    rows = []
    for name, r, wall in data.cases:
        band = r.bistable_band_rpm
        rows.append([name, f"{r.formation_stiffness_n_per_m / 1e6:.1f}",
                     f"{r.hopf.speed_rpm:.2f}", f"{r.hopf.seed_axial_onset_rpm:.2f}",
                     r.criticality,
                     f"{r.fold_speed_rpm:.2f}" if math.isfinite(r.fold_speed_rpm) else "none",
                     f"{band[0]:.1f}-{band[1]:.1f}" if band else "none",
                     f"{r.up.last_bouncing_rpm():.0f}"
                     if math.isfinite(r.up.last_bouncing_rpm()) else "none",
                     f"{wall:.0f}"])
    doc.table(["design", "k_c [MN/m]", "Hopf [rpm]", "seed's axial onset [rpm]",
               "criticality", "fold [rpm]", "bistable band [rpm]",
               "sweep bounces up to [rpm]", "wall [s]"], rows)
    for name, r, _ in data.cases:
        k = f"{r.formation_stiffness_n_per_m / 1e6:.1f} MN/m"
        d = r.hopf.speed_rpm - r.hopf.seed_axial_onset_rpm
        txt = (f"{name} at {k}: steady drilling loses stability below {r.hopf.speed_rpm:.2f} "
               f"rpm ({abs(d):.2f} rpm {'above' if d > 0 else 'below'} the seed's axial "
               f"model, whose delay does not depend on the bit angle). ")
        if r.criticality == "subcritical":
            txt += ("The Hopf point is subcritical: unstable cycles from it reach speeds above "
                    "the onset, where they coexist with stable steady drilling")
            txt += (f"; the bit first leaves the bottom on them at {r.grazing_rpm:.1f} rpm. "
                    if math.isfinite(r.grazing_rpm) else ". ")
        elif r.criticality == "supercritical":
            txt += "The cycles from the Hopf point lie below the onset (supercritical). "
        else:
            txt += (f"The branch from the Hopf point stopped after "
                    f"{len(r.small.branch.orbits)} orbits before it showed on which side of "
                    f"the onset its cycles lie (criticality undetermined). ")
        if r.large is not None and not r.large.fold_located():
            txt += (f"The large branch stopped after {len(r.large.branch.orbits)} orbits, "
                    f"still stable at {r.fold_speed_rpm:.1f} rpm, before its fold: the band "
                    f"below is a lower bound. ")
        if r.bistable_band_rpm:
            lo, hi = r.bistable_band_rpm
            txt += (f"A stable bounce cycle coexists with steady drilling from {lo:.1f} to "
                    f"{hi:.1f} rpm: a large enough disturbance there leaves the bit bouncing. ")
        elif math.isfinite(r.fold_speed_rpm):
            txt += "The stable bounce branch ends below the onset: no bistable band. "
        else:
            txt += ("No stable bounce branch was computed"
                    + (f" ({r.large_error})" if r.large_error else "") + ". ")
        last = r.up.last_bouncing_rpm()
        if math.isfinite(last) and math.isfinite(r.fold_speed_rpm):
            gap = r.fold_speed_rpm - last
            step = float(np.median(np.diff(r.up.speeds_rpm)))
            txt += (f"The simulation sweeping up from a bounce cycle keeps bouncing up to "
                    f"{last:.0f} rpm, {abs(gap):.2f} rpm {'below' if gap >= 0 else 'above'} "
                    f"the computed end of the branch "
                    f"({'within' if 0 <= gap <= step else 'outside'} one sweep step of "
                    f"{step:g} rpm).")
        doc.p(txt)
    doc.figure(Path("diagram.png"), "Bifurcation diagrams: the collar's axial velocity "
               "amplitude against the top-drive speed; continued branches (solid: stable, "
               "dashed: unstable) and the brute-force sweeps.")


def summary(data: BifurcationData) -> dict:
    from . import json_float
    return {f"{n}_{r.formation_stiffness_n_per_m / 1e6:g}MN": {
        "hopf_speed_rpm": json_float(r.hopf.speed_rpm), "criticality": r.criticality,
        "fold_speed_rpm": json_float(r.fold_speed_rpm),
        "bistable_band_rpm": ([json_float(x) for x in r.bistable_band_rpm]
                              if r.bistable_band_rpm else None)}
        for n, r, _ in data.cases}


def run(out_dir: Path, params: dict, quick: bool = False) -> dict:
    p = study_params(params, DEFAULTS, QUICK, quick=quick, source="bifurcation")
    d = compute(p, quick=quick)
    write_study(out_dir, TITLE, d, tables=tables, figures=figures, render=render)
    return summary(d)
