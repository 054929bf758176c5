"""Report figures of drillstring simulations (seed Figs 3.12-3.16, 5.17-5.32 style).

Functions take a :class:`~dfwopt.sim.lumped.SimResult` (with ``record=True``) and write a
PNG; they return the path. Nothing here runs a simulation.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from dfwopt.core.recording import clearance_circle, save_figure, subplots
from dfwopt.core.units import rad_s_to_rpm

__all__ = ["plot_time_histories", "plot_orbits", "CHANNELS"]

# name -> (SimResult attribute, scale, axis label)
CHANNELS = {
    "penetration": ("axial_position", 1e3, "penetration [mm]"),
    "axial_velocity": ("axial_velocity", 1e3, "axial velocity [mm/s]"),
    "bit_speed": ("bit_speed", rad_s_to_rpm(1.0), "bit speed [rpm]"),
    "wob": ("wob", 1e-3, "WOB [kN]"),
    "tob": ("tob", 1e-3, "TOB [kN m]"),
    "depth_of_cut": ("depth_of_cut", 1e3, "depth of cut [mm]"),
    "bha_acceleration": ("bha_acceleration", 1.0, "BHA acceleration [m/s²]"),
}


def plot_time_histories(result, runs: Sequence[int] | None = None,
                        labels: Sequence[str] | None = None, path: str | Path = "histories.png",
                        channels: Sequence[str] = ("penetration", "axial_velocity", "bit_speed",
                                                   "wob", "tob"),
                        title: str | None = None, t_range: tuple[float, float] | None = None):
    """Stacked time histories of ``runs`` (default all) overlaid, one panel per channel.

    Parameters
    ----------
    result : SimResult recorded with ``record=True``.
    runs : run indices to draw; labels : their legend labels (default "run i, <rpm> rpm").
    path : the PNG to write. channels : keys of :data:`CHANNELS`.
    t_range : (t0, t1) [s] to draw (default the whole run).
    """
    if result.t.size == 0:
        raise ValueError("result: has no histories (simulate with record=True)")
    runs = list(range(result.axial_velocity.shape[0])) if runs is None else list(runs)
    if labels is not None and len(labels) != len(runs):
        raise ValueError(f"labels: expected {len(runs)} labels, got {len(labels)}")
    bad = [c for c in channels if c not in CHANNELS]
    if bad:
        raise ValueError(f"channels: unknown {bad}; known: {sorted(CHANNELS)}")
    t = result.t
    sel = np.ones(t.size, bool) if t_range is None else (t >= t_range[0]) & (t <= t_range[1])
    fig, axes = subplots(len(channels), 1, figsize=(7.5, 1.8 * len(channels) + 0.6),
                         sharex=True, squeeze=False, layout="constrained")
    for k, i in enumerate(runs):
        lab = labels[k] if labels is not None else \
            f"run {i}, {rad_s_to_rpm(result.speed_rad_s[i]):.0f} rpm"
        for ax, ch in zip(axes[:, 0], channels):
            attr, scale, _ = CHANNELS[ch]
            ax.plot(t[sel], getattr(result, attr)[i][sel] * scale, lw=0.8, label=lab)
    for ax, ch in zip(axes[:, 0], channels):
        ax.set_ylabel(CHANNELS[ch][2], fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    return save_figure(fig, Path(path), dpi=120, tight=False)


def plot_orbits(result, runs: Sequence[int] | None = None, labels: Sequence[str] | None = None,
                path: str | Path = "orbits.png", clearance_m: float | None = None,
                t_from: float = 0.0, title: str | None = None):
    """Lateral orbits (y, z) [mm] of ``runs`` (seed Figs 5.43-5.44), each a labelled trace
    (default "run i, <rpm> rpm"), with the clearance circle of radius ``clearance_m`` [m]
    (labelled with its radius); equal aspect, from ``t_from`` [s]."""
    runs = list(range(result.lateral_y.shape[0])) if runs is None else list(runs)
    if labels is not None and len(labels) != len(runs):
        raise ValueError(f"labels: expected {len(runs)} labels, got {len(labels)}")
    sel = result.t >= t_from
    fig, ax = subplots(figsize=(5.2, 5.6), layout="constrained")
    for k, i in enumerate(runs):
        lab = labels[k] if labels is not None else \
            f"run {i}, {rad_s_to_rpm(result.speed_rad_s[i]):.0f} rpm"
        ax.plot(result.lateral_y[i][sel] * 1e3, result.lateral_z[i][sel] * 1e3, lw=0.6,
                label=lab)
    if clearance_m:
        clearance_circle(ax, clearance_m)
    ax.set_aspect("equal", "datalim")
    ax.locator_params(nbins=6)
    ax.set_xlabel("y [mm]")
    ax.set_ylabel("z [mm]")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), frameon=False)
    return save_figure(fig, Path(path), dpi=120, tight=False)
