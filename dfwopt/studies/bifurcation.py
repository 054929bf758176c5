"""Bifurcation analysis of bit-bounce (seed sec 6.2, item h; docs/theory/bifurcation.md).

For each design (``bare``: the Table 5.1 BHA; ``ppmd``: the same BHA with the PPMD of the
study file, by default the ``flywheel_1kwh`` solve's accepted design) at each formation
stiffness: the Hopf point of steady drilling (the linear onset), the branch of periodic orbits
it starts continued in the top-drive speed, the large bounce branch continued from the
brute-force sweep's last bouncing cycle to where its stable orbits end (the fold), and the
brute-force sweeps (up from a bounce cycle, down from steady drilling: the hysteresis loop)
(:func:`dfwopt.analysis.bit_bounce.bistability`).

The three-region chart (``chart.csv``, ``chart.png``) marks each (k_c, speed) of a grid
linearly unstable (the seed's axial model, Fig 5.16), bistable (linearly stable, below the end
of the stable bounce branch at that k_c) or stable for every disturbance. The global criterion
(``global.csv``): the lightest PPMD of the design's tuning with which no stable bounce cycle
exists at one point (:func:`dfwopt.analysis.bit_bounce.lightest_globally_stable_mass`).

Writes ``branches.csv`` (every orbit and the special points), ``sweeps.csv``, ``bands.csv``,
``chart.csv``, ``global.csv``, ``basin.csv`` (the unstable cycle beside the bisected basin
margins of :mod:`dfwopt.verification.basin` at the same points), ``diagram.png``,
``chart.png`` and ``report.md``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dfwopt.analysis import bit_bounce as bb
from dfwopt.analysis import onset
from dfwopt.core.units import rpm_to_rad_s
from dfwopt.verification.basin import basin_margins
from dfwopt.core.recording import csv_text, save_figure, subplots
from dfwopt.models.bits import PDCBit
from dfwopt.models.lumped.params import BHA, PPMD
from . import grid, progress, study_params, write_study

__all__ = ["run", "compute", "tables", "figures", "render", "BifurcationData"]

TITLE = "Bifurcation analysis of bit-bounce: Hopf points, folds and the bistable band"
DEFAULTS = dict(stiffnesses_n_per_m=[80e6, 134.4e6, 160e6], designs=["bare", "ppmd"],
                ppmd_name="flywheel_1kwh", ppmd_mass_kg=13050.0,
                ppmd_stiffness_n_per_m=4.21e7, ppmd_damping_n_s_per_m=3.44e5,
                small_points=40, large_points=60, sweep_step_rpm=1.0,
                chart_stiffnesses_n_per_m=[60e6, 200e6, 8], chart_speeds_rpm=[40.0, 220.0, 181],
                global_mass=True, global_speed_rpm=105.0, global_stiffness_n_per_m=134.4e6,
                global_mass_range_kg=[4000.0, 30000.0], global_mass_step_kg=250.0,
                basin_offsets_rpm=[5.0, 12.5, 22.5])
QUICK = dict(stiffnesses_n_per_m=[134.4e6], designs=["bare"], small_points=30,
             large_points=20, sweep_step_rpm=1.0, chart_stiffnesses_n_per_m=[],
             chart_speeds_rpm=[40.0, 220.0, 46], global_mass=False, basin_offsets_rpm=[5.0])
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
    chart: tuple = ()     # ((design, k_c (C,), speeds (S,), region (C, S) int), ...)
    global_mass: object = None   # bit_bounce.GlobalMass or None
    global_point: tuple = ()     # (speed [rpm], k_c [N/m])
    basin: tuple = ()            # ((design, k_c, speed, BoundaryCycle | None, BasinMargins), ...)


def _design_name(design: str, p: dict) -> str:
    return "bare" if design == "bare" else p["ppmd_name"]


def compute(p: dict, quick: bool = False) -> BifurcationData:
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
    # the three-region chart: the linear stability (the seed's axial model, Fig 5.16) and,
    # where it is stable, whether a stable bounce cycle coexists (below the branch's end)
    speeds = grid(p["chart_speeds_rpm"], "chart_speeds_rpm")
    ks = (grid(p["chart_stiffnesses_n_per_m"], "chart_stiffnesses_n_per_m")
          if len(p["chart_stiffnesses_n_per_m"]) else np.array([]))
    chart = []
    for d in p["designs"]:
        f = ppmd if d == "ppmd" else None
        known = {r.formation_stiffness_n_per_m: r for n, r, _ in cases
                 if n == _design_name(d, p)}
        kk = np.unique(np.concatenate([ks, list(known)]))
        ends = []
        for k in progress(kk, desc=f"chart {d}", unit="k_c"):
            r = known.get(k) or bb.bistability(bha, bit, float(k), ppmd=f,
                                               sweep_step_rpm=float(p["sweep_step_rpm"]),
                                               small_points=int(p["small_points"]),
                                               large_points=int(p["large_points"]))
            last = r.up.last_bouncing_rpm()
            # the computed end of the stable bounce branch; where none was computed, the
            # brute-force sweep's last bouncing speed above the onset
            ends.append(r.bistable_band_rpm[1] if r.bistable_band_rpm else
                        (last if math.isfinite(last) and last > r.hopf.speed_rpm else -np.inf))
        ratio = 0.0 if f is None else f.mass / bha.mass
        wn = 30.0 if f is None else math.sqrt(f.stiffness / f.mass)
        z = 0.3 if f is None else f.damping / (2 * f.mass * wn)
        ch = onset.chart(kk, speeds, [ratio], bha_mass=bha.mass, natural_frequency=wn,
                         damping_ratio=z, n_blades=bit.n_blades)
        region = np.where(~ch.stable[0], 0, np.where(speeds[None, :] < np.array(ends)[:, None],
                                                      1, 2))
        chart.append((_design_name(d, p), kk, speeds, region))
    basin = []
    for name, r, _ in cases:
        f = ppmd if name != "bare" else None
        for off in p["basin_offsets_rpm"]:
            sp = r.hopf.speed_rpm + float(off)
            c = bb.boundary_cycle(r.small, sp) if r.small is not None else None
            m = basin_margins(bha, bit.with_stiffness(r.formation_stiffness_n_per_m), [f],
                              (rpm_to_rad_s(sp), r.formation_stiffness_n_per_m))
            basin.append((name, r.formation_stiffness_n_per_m, sp, c, m))
    gm = None
    if p["global_mass"] and ppmd is not None:
        gm = bb.lightest_globally_stable_mass(
            bha, bit, ppmd, speed_rpm=float(p["global_speed_rpm"]),
            formation_stiffness_n_per_m=float(p["global_stiffness_n_per_m"]),
            mass_range_kg=p["global_mass_range_kg"], mass_step_kg=float(p["global_mass_step_kg"]))
    return BifurcationData(cases=tuple(cases), ppmd=ppmd, ppmd_name=p["ppmd_name"], quick=quick,
                           chart=tuple(chart), global_mass=gm, basin=tuple(basin),
                           global_point=(float(p["global_speed_rpm"]),
                                         float(p["global_stiffness_n_per_m"])))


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
                      r.fold_speed_rpm, r.loss, band[0], band[1], last, r.fold_speed_rpm - last,
                      r.small.wall_s if r.small else math.nan,
                      len(r.small.branch.orbits) if r.small else 0,
                      r.large.wall_s if r.large else math.nan,
                      len(r.large.branch.orbits) if r.large else 0, wall])
    chart_rows = [[name, k, v, int(reg[i, j])] for name, ks, sp, reg in data.chart
                  for i, k in enumerate(ks) for j, v in enumerate(sp)]
    out = {}
    if data.chart:
        out["chart.csv"] = csv_text(["design", "formation_stiffness_n_per_m", "speed_rpm",
                                     "region"], chart_rows)
    if data.basin:
        out["basin.csv"] = csv_text(
            ["design", "formation_stiffness_n_per_m", "speed_rpm",
             "cycle_velocity_amplitude_m_per_s", "basin_velocity_margin_m_per_s",
             "basin_velocity_capped", "cycle_depth_fraction", "basin_depth_margin",
             "basin_depth_capped"],
            [[n, k, sp, c.velocity_amplitude_m_per_s if c else math.nan,
              float(m.velocity_m_per_s[0]), bool(m.velocity_capped[0]),
              c.depth_fraction if c else math.nan, float(m.depth_fraction[0]),
              bool(m.depth_capped[0])] for n, k, sp, c, m in data.basin])
    g = data.global_mass
    if g is not None:
        out["global.csv"] = csv_text(
            ["speed_rpm", "formation_stiffness_n_per_m", "natural_frequency_rad_s",
             "damping_ratio", "hopf_mass_kg", "sweep_last_bouncing_kg", "global_mass_kg",
             "ended_by"],
            [[data.global_point[0], data.global_point[1],
              math.sqrt(data.ppmd.stiffness / data.ppmd.mass),
              data.ppmd.damping / (2 * math.sqrt(data.ppmd.stiffness * data.ppmd.mass)),
              g.hopf_mass_kg, g.sweep_last_bouncing_kg, g.mass_kg, g.loss]])
    return out | {
        "branches.csv": csv_text(BRANCH_COLUMNS, _branch_rows(data)),
        "sweeps.csv": csv_text(["design", "formation_stiffness_n_per_m", "direction", "start",
                                "speed_rpm", "amplitude_m_per_s", "off_bottom_fraction"],
                               sweeps),
        "bands.csv": csv_text(["design", "formation_stiffness_n_per_m", "hopf_speed_rpm",
                               "seed_axial_onset_rpm", "criticality", "grazing_speed_rpm",
                               "fold_speed_rpm", "stability_lost_by", "bistable_low_rpm",
                               "bistable_high_rpm",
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
                       label=f"bounce branch loses stability ({r.loss})")
        ax.set_xlabel("top-drive speed [rpm]")
        ax.set_ylabel("axial velocity amplitude [mm/s]")
        ax.set_title(f"{name}, k_c = {r.formation_stiffness_n_per_m / 1e6:.1f} MN/m")
        ax.legend(fontsize=7, loc="best")
    out = {"diagram.png": save_figure(fig, out_dir / "diagram.png")}
    if data.chart:
        from matplotlib.colors import ListedColormap
        cmap = ListedColormap(["#d9534f", "#f0ad4e", "#5cb85c"])
        fig, axes = subplots(1, len(data.chart), figsize=(5.0 * len(data.chart), 4.0),
                             squeeze=False, layout="constrained")
        for ax, (name, ks, sp, reg) in zip(axes[0], data.chart):
            m = ax.pcolormesh(sp, ks / 1e6, reg, cmap=cmap, vmin=-0.5, vmax=2.5,
                              shading="nearest")
            ax.set_xlabel("top-drive speed [rpm]")
            ax.set_ylabel("formation stiffness [MN/m]")
            ax.set_title(name)
        cb = fig.colorbar(m, ax=axes[0, -1], ticks=[0, 1, 2])
        cb.ax.set_yticklabels(["unstable", "bistable", "stable for\nevery disturbance"])
        out["chart.png"] = save_figure(fig, out_dir / "chart.png")
    return out


def _render_bands(d: BifurcationData, doc) -> None:
    """The Hopf points, criticality, end of the bounce branch and band of each case."""
    from dfwopt.core.document import fmt
    doc.h("Hopf points, folds and the bistable band")
    rows = []
    for name, r, wall in d.cases:
        band = r.bistable_band_rpm
        rows.append([name, f"{r.formation_stiffness_n_per_m / 1e6:.1f}",
                     f"{r.hopf.speed_rpm:.2f}", f"{r.hopf.seed_axial_onset_rpm:.2f}",
                     r.criticality,
                     (f"{r.fold_speed_rpm:.2f} ({r.loss})" if math.isfinite(r.fold_speed_rpm)
                      else "none"),
                     f"{band[0]:.1f}-{band[1]:.1f}" if band else "none",
                     f"{r.up.last_bouncing_rpm():.0f}"
                     if math.isfinite(r.up.last_bouncing_rpm()) else "none",
                     f"{wall:.0f}"])
    doc.table(["design", "k_c [MN/m]", "Hopf [rpm]", "seed's axial onset [rpm]",
               "criticality", "bounce branch stable to [rpm] (lost by)", "bistable band [rpm]",
               "sweep bounces up to [rpm]", "wall [s]"], rows)
    for name, r, _ in d.cases:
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
        if r.loss == "budget":
            txt += (f"The large branch stopped after {len(r.large.branch.orbits)} orbits, "
                    f"still stable at {r.fold_speed_rpm:.1f} rpm: the band below is a lower "
                    f"bound. ")
        elif math.isfinite(r.fold_speed_rpm):
            how = {"fold": "at a fold, where it meets an unstable cycle",
                   "torus": "where a complex pair of multipliers leaves the unit circle "
                            "(a torus bifurcation)",
                   "period_doubling": "where a multiplier passes -1 (period doubling)",
                   "branch_point": "at a branch point"}.get(r.loss, "(the event was not located)")
            txt += (f"Continued up from the sweep's last bouncing cycle, the large bounce "
                    f"branch stays stable to {r.fold_speed_rpm:.2f} rpm and loses stability "
                    f"{how}. ")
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
                    f"({'within' if abs(gap) <= step else 'outside'} one sweep step of "
                    f"{step:g} rpm).")
        doc.p(txt)


def _render_chart(d: BifurcationData, doc) -> None:
    """The three regions' shares of each chart's grid."""
    from dfwopt.core.document import fmt
    for name, ks, sp, reg in d.chart:
        frac = [float(np.mean(reg == r)) for r in (0, 1, 2)]
        doc.p(f"{name}, over {ks.size} stiffnesses ({ks.min() / 1e6:.0f}-{ks.max() / 1e6:.0f} "
              f"MN/m) and {sp.size} speeds ({sp.min():.0f}-{sp.max():.0f} rpm): "
              f"{100 * frac[0]:.0f} % of the grid is linearly unstable, {100 * frac[1]:.0f} % "
              f"linearly stable but bistable (a stable bounce cycle coexists), "
              f"{100 * frac[2]:.0f} % stable for every disturbance.")
    if d.chart:
        doc.figure(Path("chart.png"), "Three regions: linearly unstable (the seed's axial "
                   "model, Fig 5.16), stable but bistable (below the end of the stable bounce "
                   "branch, or of the brute-force sweep's bounce where no branch was "
                   "computed), stable for every disturbance.")


def _render_basin(d: BifurcationData, doc) -> None:
    """The unstable cycle beside the bisected basin margins."""
    from dfwopt.core.document import fmt
    if d.basin:
        doc.h("The unstable cycle as the basin boundary")
        rows, near, far = [], [], 0
        for n, k, sp, c, m in d.basin:
            cap_v, cap_d = bool(m.velocity_capped[0]), bool(m.depth_capped[0])
            rows.append([n, f"{k / 1e6:.1f}", f"{sp:.1f}",
                         f"{1e3 * c.velocity_amplitude_m_per_s:.2f}" if c else "none",
                         (">= " if cap_v else "") + f"{1e3 * float(m.velocity_m_per_s[0]):.2f}",
                         f"{c.depth_fraction:.2f}" if c else "none",
                         (">= " if cap_d else "") + f"{float(m.depth_fraction[0]):.2f}"])
            if c and not cap_v:
                near.append(c.velocity_amplitude_m_per_s / float(m.velocity_m_per_s[0]))
            elif c:
                far += 1
        doc.table(["design", "k_c [MN/m]", "speed [rpm]", "unstable cycle: velocity "
                   "amplitude [mm/s]", "bisected velocity kick margin [mm/s]",
                   "unstable cycle: depth-of-cut amplitude / steady", "bisected depth-step "
                   "margin"], rows)
        txt = ("The unstable cycle is part of the basin boundary (the boundary is its stable "
               "manifold, which contains it), so steady drilling is at most the cycle's "
               "distance from bit-bounce; a kick along one direction crosses the manifold "
               "elsewhere, nearer or farther. ")
        if near:
            txt += (f"Where the bisection found a margin, the cycle's velocity amplitude is "
                    f"{100 * min(near):.0f}-{100 * max(near):.0f} % of the bisected kick. ")
        if far:
            txt += (f"At {far} point(s) no probed kick left steady drilling: the collar's kick "
                    f"misses the bounce cycle's basin there although the cycle exists (the "
                    f"sweep finds it).")
        doc.p(txt)


def _render_global(d: BifurcationData, doc) -> None:
    """The global criterion's lightest mass."""
    from dfwopt.core.document import fmt
    g = d.global_mass
    if g is not None:
        sp, k = d.global_point
        wn = math.sqrt(d.ppmd.stiffness / d.ppmd.mass)
        doc.h("The global criterion")
        txt = (f"At {sp:g} rpm and {k / 1e6:g} MN/m, with the PPMD's natural frequency "
               f"{wn:.1f} rad/s and damping ratio held: steady drilling is linearly stable "
               + (f"above {fmt(g.hopf_mass_kg)} kg. " if math.isfinite(g.hopf_mass_kg)
                  else "nowhere in the range searched. "))
        if math.isfinite(g.sweep_last_bouncing_kg):
            txt += (f"Raising the mass step by step from a bounce cycle at "
                    f"{fmt(g.start_mass_kg)} kg, the bit keeps bouncing up to "
                    f"{fmt(g.sweep_last_bouncing_kg)} kg. ")
        if math.isfinite(g.mass_kg):
            txt += (f"Continued by shooting from the sweep's last cycles, the stable bounce "
                    f"cycles end at {fmt(g.mass_kg)} kg"
                    + (" at a fold" if g.loss == "fold" else "") + ". ")
        heavier = max(x for x in (g.mass_kg, g.sweep_last_bouncing_kg) if math.isfinite(x)) \
            if any(math.isfinite(x) for x in (g.mass_kg, g.sweep_last_bouncing_kg)) else math.nan
        if math.isfinite(heavier):
            txt += (f"The lightest PPMD of this tuning with no stable bounce cycle beside steady "
                    f"drilling here is about {fmt(heavier)} kg "
                    f"({100 * heavier / BHA().mass:.1f} % of the BHA), against "
                    f"{fmt(d.ppmd.mass)} kg for the design.")
        doc.p(txt)


def render(d: BifurcationData, doc) -> None:
    from dfwopt.core.document import fmt
    if d.quick:
        doc.p("Quick mode: coarser sweeps and shorter branches than the full study.")
    if d.ppmd is not None:
        doc.p(f"The PPMD ({d.ppmd_name}): {fmt(d.ppmd.mass)} kg, "
              f"k {d.ppmd.stiffness:.3g} N/m, c {d.ppmd.damping:.3g} N s/m.")
    _render_bands(d, doc)
    _render_chart(d, doc)
    _render_basin(d, doc)
    _render_global(d, doc)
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
