"""The APMD stage's figures (seed Figs 5.75-5.82), drawn by the stage from the histories it
simulated (:func:`draw_figures`); the report embeds them (:mod:`dfwopt.apmd.render`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dfwopt.core.units import rad_s_to_rpm
from .model import loop_response

__all__ = ["draw_figures"]


def draw_figures(res, out_dir: Path) -> dict:
    """Figs 5.75-5.82 from the stage's histories: bit axial and rotary velocity before and after
    the APMD (the result's :attr:`~dfwopt.apmd.result.APMDResult.primary_scenario`), and each
    scenario's relative displacement, coil current, actuator force and amplifier voltage of a
    module. Returns ``{"velocities": path, "amb": path}`` (what could be drawn)."""
    from dfwopt.core.recording import subplots
    chosen = res.best or res.candidates[0]
    bare, run = res.bare_history, res.histories.get(chosen.name)
    if bare is None or run is None:
        return {}
    names = [n for n, _ in res.scenarios] or [f"run {k}" for k in
                                               range(run.axial_velocity.shape[0])]
    j = names.index(res.primary_scenario) if res.primary_scenario in names else 0
    out = {}
    fig, ax = subplots(2, 1, figsize=(7, 5), sharex=True, layout="constrained")
    ax[0].plot(bare.t, bare.axial_velocity[0] * 1e3, lw=0.6, label="before (bare BHA)")
    ax[0].plot(run.t, run.axial_velocity[j] * 1e3, lw=0.8,
               label=f"after ({chosen.name}, {names[j]})")
    ax[0].set_ylabel("bit axial velocity [mm/s]")
    ax[1].plot(bare.t, rad_s_to_rpm(bare.bit_speed[0]), lw=0.6)
    ax[1].plot(run.t, rad_s_to_rpm(run.bit_speed[j]), lw=0.8)
    ax[1].set_ylabel("bit speed [rpm]")
    out["velocities"] = _finish(fig, ax, Path(out_dir) / "apmd_velocities.png")
    rel = run.proof_mass_displacement[:, 0]
    fig, ax = subplots(4, 1, figsize=(7, 8), sharex=True, layout="constrained")
    for k, lab in enumerate(names[:rel.shape[0]]):
        r = np.nan_to_num(rel[k])
        i, v = loop_response(chosen.loop, run.t, r)
        f = -chosen.loop.k_x * r - chosen.loop.k_i * i
        ax[0].plot(run.t, np.abs(r) * 1e3, lw=0.7, label=lab)
        ax[1].plot(run.t, i, lw=0.7)
        ax[2].plot(run.t, f * 1e-3, lw=0.7)
        ax[3].plot(run.t, v, lw=0.7)
    ax[0].axhline(res.catcher_clearance * 1e3, c="k", ls="--", lw=0.8,
                  label=f"catcher clearance {res.catcher_clearance * 1e3:.3g} mm")
    for lim, a, what in ((res.current_limit, ax[1], "I_sat"),
                         (res.voltage_limit, ax[3], "amplifier limit")):
        a.axhline(lim, c="k", ls="--", lw=0.8, label=f"{what} +/- {lim:.3g}")
        a.axhline(-lim, c="k", ls="--", lw=0.8)
        a.legend(fontsize=7, loc="upper right")
    ax[0].set_ylabel("|relative disp.| [mm]")
    ax[0].set_yscale("log")
    ax[1].set_ylabel("coil current [A]")
    ax[2].set_ylabel("actuator force [kN]")
    ax[3].set_ylabel("amplifier voltage [V]")
    out["amb"] = _finish(fig, ax, Path(out_dir) / "apmd_amb.png")
    return out


def _finish(fig, ax, path: Path) -> Path:
    """Time axis label on the last panel, legend on the first, grids; write the PNG."""
    from dfwopt.core.recording import save_figure
    ax[-1].set_xlabel("time [s]")
    ax[0].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    return save_figure(fig, path)
