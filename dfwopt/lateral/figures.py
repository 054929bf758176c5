"""Orbit and time-history figures of lateral simulations (the stage's figure and the study's;
nothing is simulated here)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from dfwopt.core.recording import save_figure, subplots
from dfwopt.core.units import rad_s_to_rpm

__all__ = ["plot_orbits", "plot_axial", "runs_clearance", "orbit_cases", "draw_orbit_figure",
           "orbit_caption"]


def orbit_cases(res):
    """The lateral stage's simulated cases for its orbit figure: ``[(label, DesignRuns, run
    index)]``, each at the seed case's speed (or the nearest simulated); empty when the result
    kept no simulation."""
    cases = []
    for label, runs in (res.histories or {}).items():
        sp = runs.result.speed_rad_s
        cases.append((label, runs, int(np.argmin(np.abs(sp - res.speed)))))
    return cases


def draw_orbit_figure(res, out_dir: Path) -> dict:
    """The stage's orbit figure (``lateral_orbits.png``): orbits at the centre of mass and at
    the bit over the steady window, the seed's values and the chosen design. Returns
    ``{"orbits": path}`` (empty when there is nothing to draw)."""
    cases = orbit_cases(res)
    if not cases:
        return {}

    def nodes(label, runs):
        return [("centre of mass", runs.model.node_at(res.cg_depth)), ("bit", 0)]

    first = cases[0][1].extra
    win, t_end = float(first["window"]), float(first["t_end"])
    f = plot_orbits(Path(out_dir) / "lateral_orbits.png", cases, nodes, runs_clearance,
                    title=f"steady window: the last {win:g} s of {t_end:g} s",
                    t_from=t_end - win)
    return {"orbits": f}


def orbit_caption(res) -> str:
    """The orbit figure's caption: the cases and the speed each is drawn at."""
    sp = ", ".join(f"{label}: {rad_s_to_rpm(r.result.speed_rad_s[p]):.0f} rpm"
                   for label, r, p in orbit_cases(res))
    return (f"Orbits at the centre of mass and at the bit over the steady window ({sp}); "
            "dashed: the wellbore clearance.")


def runs_clearance(runs, node: int) -> float:
    """Radial clearance [m] of ``node`` in a simulated design (the bit node: its own)."""
    if node == 0:
        return float(runs.extra["bit_clearance"])
    return 0.5 * (float(runs.extra["hole_diameter"]) - float(runs.model.node_outer_diameters[node]))


def plot_orbits(path: Path, cases, node_of, clearance_of, *, title: str = "",
                t_from: float | None = None, run_index=None) -> Path:
    """Orbits (u_x, u_y) [mm] of one node per panel, one curve per case, with the clearance
    circle.

    ``cases``: ``[(label, DesignRuns, run index)]``; ``node_of(label, runs) -> [(panel title,
    node)]``; ``clearance_of(runs, node) -> c [m]``; ``t_from``: plot from this time [s]."""
    panels = node_of(cases[0][0], cases[0][1])
    fig, axes = subplots(1, len(panels), figsize=(4.2 * len(panels), 4.6), squeeze=False,
                         layout="constrained")
    th = np.linspace(0, 2 * math.pi, 200)
    for j, (ptitle, _) in enumerate(panels):
        ax = axes[0, j]
        c_drawn = None
        for label, runs, p in cases:
            n = dict(node_of(label, runs))[ptitle]
            r = runs.result
            w = r.t >= (t_from if t_from is not None else 0.0)
            ax.plot(1e3 * r.lateral_x[p, n, w], 1e3 * r.lateral_y[p, n, w], lw=0.6,
                    label=f"{label} at the {ptitle}")
            c_drawn = clearance_of(runs, n)
        if c_drawn is not None:
            ax.plot(1e3 * c_drawn * np.cos(th), 1e3 * c_drawn * np.sin(th), "k--", lw=0.8,
                    label=f"clearance {1e3 * c_drawn:.3g} mm")
        ax.set_aspect("equal", "datalim")
        ax.set_xlabel("u_x [mm]")
        ax.set_ylabel("u_y [mm]")
        ax.set_title(ptitle)
        ax.legend(fontsize=7, loc="upper right")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def plot_axial(path: Path, cases, *, zoom: tuple[float, float] | None = None,
               title: str = "") -> Path:
    """Bit penetration [m] and axial velocity [mm/s] against time for each case (seed Figs
    5.39-5.42); ``zoom`` = (t0, t1) adds a zoomed column. ``cases``: ``[(label, result, run
    index)]`` with a :class:`~dfwopt.sim.fem.FEMSimResult`."""
    ncol = 2 if zoom else 1
    fig, axes = subplots(2, ncol, figsize=(6 * ncol, 6), squeeze=False, layout="constrained")
    for label, r, p in cases:
        for col in range(ncol):
            w = np.ones(r.t.size, bool) if col == 0 else (r.t >= zoom[0]) & (r.t <= zoom[1])
            axes[0, col].plot(r.t[w], r.bit_position[p, w], lw=0.8, label=label)
            axes[1, col].plot(r.t[w], 1e3 * r.bit_velocity[p, w], lw=0.8, label=label)
    for col in range(ncol):
        axes[0, col].set_ylabel("bit penetration [m]")
        axes[1, col].set_ylabel("bit axial velocity [mm/s]")
        axes[1, col].set_xlabel("t [s]")
        axes[0, col].set_title("zoom" if col else "whole run")
        axes[0, col].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)

