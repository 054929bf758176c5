"""Figures of the levitation loop: the seed's set (Figs 5.48-5.74).

Every function takes plain arrays or a :class:`~dfwopt.amb.levitation.LevitationRun`, writes
one PNG and returns its path. Matplotlib's non-interactive Agg backend is used.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..recording import save_figure  # noqa: E402

from .loop import AXES  # noqa: E402

__all__ = ["levitation_figures", "gain_region_figure"]


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    return save_figure(fig, path)


def _orbits(run, kind: str, out: Path, title: str) -> Path:
    fig, axs = plt.subplots(1, 2, figsize=(9, 4.3))
    sig = run.signals[kind]
    for k, (ax, name) in enumerate(zip(axs, ("A", "B"))):
        ax.plot(1e3 * sig[:, 2 * k], 1e3 * sig[:, 2 * k + 1], lw=0.6)
        ax.set_aspect("equal", "datalim")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title(f"{title} at bearing {name}")
        ax.grid(True, alpha=0.3)
    return _save(fig, out)


def levitation_figures(run, out_dir: Path, prefix: str = "amb", clearance: float | None = None
                       ) -> list[Path]:
    """The seed's figure set for one simulation ``run``.

    Relative orbits at A and B (Figs 5.50, 5.51), BHA orbits (5.52, 5.53), absolute rotor
    orbits, relative axial clearance (5.55), and per axis the controller voltage (5.56), coil
    current (5.57), amplifier voltage (5.58) and actuator force (5.59).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [_orbits(run, "y_rel", out_dir / f"{prefix}_relative_orbits.png", "Relative orbit"),
             _orbits(run, "u", out_dir / f"{prefix}_bha_orbits.png", "BHA orbit"),
             _orbits(run, "y_abs", out_dir / f"{prefix}_absolute_orbits.png", "Rotor orbit")]
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(run.t, 1e3 * run.signals["y_rel"][:, 4], lw=0.7, label="relative axial")
    if clearance is not None:
        for s in (-1, 1):
            ax.axhline(1e3 * s * clearance, color="r", ls="--", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("axial clearance change [mm]")
    ax.grid(True, alpha=0.3)
    paths.append(_save(fig, out_dir / f"{prefix}_axial_clearance.png"))
    for key, label, unit, name in (("v_c", "controller voltage", "V", "controller_voltage"),
                                   ("i", "coil current", "A", "coil_current"),
                                   ("v_pa", "amplifier voltage", "V", "amplifier_voltage"),
                                   ("force", "actuator force", "N", "actuator_force")):
        fig, axs = plt.subplots(5, 1, figsize=(8, 8), sharex=True)
        for j, ax in enumerate(axs):
            ax.plot(run.t, run.signals[key][:, j], lw=0.5)
            ax.set_ylabel(f"{AXES[j]} [{unit}]")
            ax.grid(True, alpha=0.3)
        axs[0].set_title(f"{label} per axis")
        axs[-1].set_xlabel("t [s]")
        paths.append(_save(fig, out_dir / f"{prefix}_{name}.png"))
    return paths


def gain_region_figure(gp, gd, decay, out: Path, *, title: str, mark=None,
                       xlabel: str = "G_p [-]", ylabel: str = "G_d [s]") -> Path:
    """Decay rate over a ``(G_p, G_d)`` grid; stable region (decay > 0) filled (Fig 5.48).

    ``decay`` has shape ``(len(gd), len(gp))`` [1/s]; ``mark`` is an optional list of
    ``(gp, gd, label)`` points.
    """
    fig, ax = plt.subplots(figsize=(6.5, 5))
    d = np.where(np.isfinite(decay), decay, np.nan)
    cs = ax.contourf(gp, gd, np.clip(d, 0, None), levels=20, cmap="viridis")
    ax.contour(gp, gd, d, levels=[0.0], colors="k", linewidths=1.2)
    fig.colorbar(cs, ax=ax, label="decay rate [1/s] (0 = unstable)")
    for x, y, lab in (mark or []):
        ax.plot(x, y, "r*", ms=12)
        ax.annotate(lab, (x, y), textcoords="offset points", xytext=(5, 5), color="r")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return _save(fig, Path(out))
