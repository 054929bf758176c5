"""The catcher stage's figures, drawn from the drops it kept (nothing is simulated here)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dfwopt.core.recording import clearance_circle, save_figure, subplots

__all__ = ["draw_figures", "orbit_caption", "history_caption", "plot_drop_orbits",
           "plot_drop_histories"]


def plot_drop_orbits(path: Path, runs, clearance: float, title: str = "") -> Path:
    """Orbits of the rotor at A and B relative to the housing [mm], one column per drop
    (``runs``: ``[(label, DropRun)]``), each trace labelled (bearing, drop, whirl class), the
    catcher clearance circle (radius ``clearance`` [m]) dashed; equal aspect."""
    fig, axes = subplots(2, len(runs), figsize=(4.4 * len(runs), 8.4), squeeze=False,
                         layout="constrained")
    for j, (label, r) in enumerate(runs):
        for i, (name, orb) in enumerate((("A", r.orbit_a), ("B", r.orbit_b))):
            ax = axes[i, j]
            w = r.whirl_a if name == "A" else r.whirl_b
            kind = w.kind + (f" ({w.direction})" if w.direction else "")
            ax.plot(orb[:, 0] * 1e3, orb[:, 1] * 1e3, lw=0.5,
                    label=f"rotor at catcher {name}, {label}: {kind}")
            clearance_circle(ax, clearance, label=f"clearance {clearance * 1e3:.3g} mm")
            ax.set_aspect("equal", "datalim")
            ax.set_title(f"{label}, catcher {name}", fontsize=8)
            ax.set_xlabel("x [mm]")
            ax.set_ylabel("y [mm]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16),
                      frameon=False)
    if title:
        fig.suptitle(title, fontsize=9)
    return save_figure(fig, path)


def plot_drop_histories(path: Path, runs, static_rating: float) -> Path:
    """Spin and race speeds [rpm] and contact forces [kN] against time, one column per drop;
    the static rating C_0 dotted."""
    fig, axes = subplots(2, len(runs), figsize=(4.0 * len(runs), 6.0), squeeze=False,
                         layout="constrained", sharex="col")
    rpm = 30.0 / np.pi
    for j, (label, r) in enumerate(runs):
        ax = axes[0, j]
        ax.plot(r.t, r.spin * rpm, label="rotor")
        for k, nm in enumerate(("race A", "race B", "axial race")):
            ax.plot(r.t, r.race_speed[:, k] * rpm, lw=0.8, label=nm)
        ax.set_ylabel("speed [rpm]")
        ax.set_title(label, fontsize=8)
        ax.legend(fontsize=7)
        ax = axes[1, j]
        for k, nm in enumerate(("A", "B", "axial")):
            ax.plot(r.t, r.force[:, k] / 1e3, lw=0.6, label=nm)
        ax.axhline(static_rating / 1e3, ls=":", c="k", lw=0.8, label="C_0")
        ax.set_ylabel("contact force [kN]")
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=7)
    return save_figure(fig, path)


def _shown_runs(res):
    d = res.shown
    worst = d.worst_run()
    first = d.runs[0]
    runs = [(worst.case.name, worst)]
    if first is not worst:
        runs.append((first.case.name, first))
    return d, runs


def draw_figures(res, out_dir: Path) -> dict:
    """``catcher_orbits.png`` and ``catcher_histories.png`` of the shown design (the chosen
    one, else the problem file's): its most severe drop and its first drop."""
    d, runs = _shown_runs(res)
    out = Path(out_dir)
    return {"orbits": plot_drop_orbits(out / "catcher_orbits.png", runs, d.design.clearance_m,
                                       title=d.design.name),
            "histories": plot_drop_histories(out / "catcher_histories.png", runs,
                                             res.static_load_rating_n)}


def orbit_caption(res) -> str:
    d, runs = _shown_runs(res)
    which = "the chosen design" if res.chosen is not None else "the problem file's design"
    return (f"Orbits at A and B relative to the housing after the drop, {which} "
            f"({', '.join(n for n, _ in runs)}); dashed: the {d.design.clearance_m * 1e3:.3g} mm "
            "clearance.")


def history_caption(res) -> str:
    d, runs = _shown_runs(res)
    return (f"Rotor and race speeds and contact forces of the same drops "
            f"({', '.join(n for n, _ in runs)}); dotted: C_0 = "
            f"{res.static_load_rating_n / 1e3:.3g} kN.")
