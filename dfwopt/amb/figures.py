"""Figures of the levitation loop: the seed's set (Figs 5.48-5.74), and the flexible rotor's
Campbell diagram, mode shapes and dynamic stiffness (docs/theory/rotor.md).

Every function takes plain arrays or result objects, writes one PNG and returns its path
(figures from :func:`dfwopt.core.recording.subplots`: no pyplot state).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dfwopt.core.recording import clearance_circle, save_figure, subplots
from dfwopt.models.rotor.loop import AXES
from dfwopt.core.units import rad_s_to_rpm

__all__ = ["levitation_figures", "orbit_figure", "gain_region_figure", "campbell_figure",
           "mode_shape_figure", "dynamic_stiffness_figure"]

#: what each recorded displacement of a levitation run is, for titles and legends
_ORBIT_KINDS = {"y_rel": ("Relative orbit", "rotor relative to the stator"),
                "u": ("BHA orbit", "stator (the BHA)"),
                "y_abs": ("Rotor orbit", "rotor (absolute)")}


def _figure(*args, **kwargs):
    """:func:`~dfwopt.core.recording.subplots` in constrained layout (labels, titles, legends
    and colorbars laid out without overlap, figure by figure)."""
    return subplots(*args, layout="constrained", **kwargs)


class _DecadesBeyond:
    """Ticks at 0 and at the decades of magnitude ``>= linthresh`` of a symlog axis (the
    decades inside the linear part crowd 0 and their labels overlap); a matplotlib locator."""

    def __new__(cls, linthresh: float):
        from matplotlib.ticker import Locator

        class Loc(Locator):
            def __call__(self):
                lo, hi = self.axis.get_view_interval()
                return self.tick_values(lo, hi)

            def tick_values(self, lo, hi):
                top = max(abs(lo), abs(hi), linthresh)
                dec = linthresh * 10.0 ** np.arange(0, int(np.ceil(np.log10(top / linthresh)))
                                                    + 1)
                ticks = sorted({0.0, *(-dec), *dec})
                return [t for t in ticks if lo <= t <= hi]
        return Loc()


def _save(fig, path: Path) -> Path:
    return save_figure(fig, path)


def _orbits(run, kind: str, out: Path, title: str, *, clearance: float | None = None,
            scenario: str = "") -> Path:
    """Orbits at bearings A and B [mm], equal aspect; the catcher clearance circle (radius
    ``clearance`` [m]) on the relative orbits only (the stator's and the rotor's absolute
    orbits are not measured from the catcher)."""
    fig, axs = _figure(1, 2, figsize=(9, 4.6))
    sig = run.signals[kind]
    what = _ORBIT_KINDS[kind][1]
    for k, (ax, name) in enumerate(zip(axs, ("A", "B"))):
        ax.plot(1e3 * sig[:, 2 * k], 1e3 * sig[:, 2 * k + 1], lw=0.6,
                label=f"{what} at {name}" + (f", {scenario}" if scenario else ""))
        if clearance is not None and kind == "y_rel":
            clearance_circle(ax, clearance, label=f"catcher clearance {1e3 * clearance:.3g} mm")
        ax.set_aspect("equal", "datalim")
        ax.locator_params(nbins=5)
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title(f"{title} at bearing {name}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    return _save(fig, out)


def orbit_figure(runs, out: Path, *, clearance: float, kind: str = "y_rel",
                 title: str = "Relative orbits of every scenario") -> Path:
    """The orbits of every scenario (``runs``: scenario -> levitation run) at bearings A and B
    [mm], one labelled trace each: top row at the scale of the catcher clearance circle
    (radius ``clearance`` [m], dashed), bottom row zoomed to the orbits; equal aspect."""
    fig, axs = _figure(2, 2, figsize=(9, 8.6), squeeze=False)
    what = _ORBIT_KINDS[kind][1]
    for col, name in enumerate(("A", "B")):
        for row in (0, 1):
            ax = axs[row, col]
            for j, (sc, run) in enumerate(runs.items()):
                sig = run.signals[kind]
                ax.plot(1e3 * sig[:, 2 * col], 1e3 * sig[:, 2 * col + 1], lw=0.6,
                        color=f"C{j % 10}", label=f"{sc} at {name}")
            if row == 0:
                clearance_circle(ax, clearance,
                                 label=f"catcher clearance {1e3 * clearance:.3g} mm")
            ax.set_aspect("equal", "datalim")
            ax.set_xlabel("x [mm]")
            ax.set_ylabel("y [mm]")
            ax.grid(True, alpha=0.3)
            ax.set_title(f"bearing {name}" + (": to the clearance" if row == 0 else
                                              ": zoomed to the orbits"), fontsize=9)
            ax.locator_params(nbins=5)
            if row == 0:
                ax.legend(fontsize=6, loc="upper right")
    fig.suptitle(f"{title} ({what})", fontsize=10)
    return _save(fig, Path(out))


def levitation_figures(run, out_dir: Path, prefix: str = "amb", clearance: float | None = None,
                       scenario: str = "") -> list[Path]:
    """The seed's figure set for one simulation ``run`` (of ``scenario``, named in the legends).

    Relative orbits at A and B with the catcher clearance circle (Figs 5.50, 5.51), BHA orbits
    (5.52, 5.53), absolute rotor orbits, relative axial clearance (5.55), and per axis the
    controller voltage (5.56), coil current (5.57), amplifier voltage (5.58) and actuator force
    (5.59). ``clearance`` [m] is the catcher clearance.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [_orbits(run, "y_rel", out_dir / f"{prefix}_relative_orbits.png", "Relative orbit",
                     clearance=clearance, scenario=scenario),
             _orbits(run, "u", out_dir / f"{prefix}_bha_orbits.png", "BHA orbit",
                     scenario=scenario),
             _orbits(run, "y_abs", out_dir / f"{prefix}_absolute_orbits.png", "Rotor orbit",
                     scenario=scenario)]
    fig, ax = _figure(figsize=(8, 3.5))
    ax.plot(run.t, 1e3 * run.signals["y_rel"][:, 4], lw=0.7,
            label="relative axial" + (f", {scenario}" if scenario else ""))
    if clearance is not None:
        for s in (-1, 1):
            ax.axhline(1e3 * s * clearance, color="r", ls="--", lw=0.8,
                       label=f"catcher clearance {1e3 * clearance:.3g} mm" if s > 0 else None)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("axial clearance change [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    paths.append(_save(fig, out_dir / f"{prefix}_axial_clearance.png"))
    for key, label, unit, name in (("v_c", "controller voltage", "V", "controller_voltage"),
                                   ("i", "coil current", "A", "coil_current"),
                                   ("v_pa", "amplifier voltage", "V", "amplifier_voltage"),
                                   ("force", "actuator force", "N", "actuator_force")):
        fig, axs = _figure(5, 1, figsize=(8, 8), sharex=True)
        for j, ax in enumerate(axs):
            ax.plot(run.t, run.signals[key][:, j], lw=0.5)
            ax.set_ylabel(f"{AXES[j]} [{unit}]")
            ax.grid(True, alpha=0.3)
        axs[0].set_title(f"{label} per axis" + (f" ({scenario})" if scenario else ""))
        axs[-1].set_xlabel("t [s]")
        paths.append(_save(fig, out_dir / f"{prefix}_{name}.png"))
    return paths


def gain_region_figure(gp, gd, decay, out: Path, *, title: str, mark=None,
                       xlabel: str = "G_p [-]", ylabel: str = "G_d [s]") -> Path:
    """Decay rate over a ``(G_p, G_d)`` grid; stable region (decay > 0) filled (Fig 5.48).

    ``decay`` has shape ``(len(gd), len(gp))`` [1/s]; ``mark`` is an optional list of
    ``(gp, gd, label)`` points.
    """
    fig, ax = _figure(figsize=(6.5, 5))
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


def campbell_figure(cd, out: Path, *, min_speed: float, max_speed: float, critical=(),
                    title: str = "Campbell diagram of the closed loop") -> Path:
    """Whirl frequency (top) and damping ratio (bottom) of every rotor mode against spin speed,
    forward solid and backward dashed, with 1X, the operating range shaded and the critical
    speeds marked. ``cd`` is a :class:`~dfwopt.analysis.campbell.Campbell`; speeds in rad/s."""
    fig, (ax, az) = _figure(2, 1, figsize=(8, 7.5), sharex=True,
                             gridspec_kw={"height_ratios": [2.2, 1]})
    rpm = cd.speeds_rpm
    colours = {}
    for t in cd.tracks:
        if t.whirl not in ("forward", "backward"):
            continue
        if t.mixed:     # roots the rotor shares with the electronics: thin, unlabelled
            ax.plot(rpm, t.frequency_hz, ":", color="0.6", lw=0.7)
            az.plot(rpm, t.damping_ratio, ":", color="0.6", lw=0.7)
            continue
        c = colours.setdefault(t.name, f"C{len(colours) % 10}")
        ls = "-" if t.whirl == "forward" else "--"
        ax.plot(rpm, t.frequency_hz, ls, color=c, lw=1.2, label=t.label)
        az.plot(rpm, t.damping_ratio, ls, color=c, lw=1.0)
    top = max(float(rpm[-1]) / 60.0, 1.0)
    ax.plot(rpm, rpm / 60.0, "k-", lw=0.8, label="1X")
    for a in (ax, az):
        a.axvspan(rad_s_to_rpm(min_speed), rad_s_to_rpm(max_speed), color="0.9", zorder=0)
        a.grid(alpha=0.3)
    for c in critical:
        ax.plot(c.speed_rpm, c.frequency_hz, "o", mfc="none",
                mec="r" if not c.passed else "k", ms=7)
    fmax = max([np.nanmax(t.frequency_hz) for t in cd.tracks
                if t.whirl in ("forward", "backward") and not t.mixed
                and np.any(np.isfinite(t.frequency_hz))]
               + [top])
    ax.set_ylim(0, 1.05 * fmax)
    ax.set_ylabel("whirl frequency [Hz]")
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    az.set_yscale("log")
    az.set_ylabel("damping ratio [-]")
    az.set_xlabel("spin speed [rpm]")
    return _save(fig, Path(out))


def mode_shape_figure(shapes, out: Path, *, stations=None, title: str = "Mode shapes") -> Path:
    """Deflection along the rotor of each ``(label, z [m], complex u)`` in ``shapes``,
    normalised to its largest amplitude and rotated to be real there; ``stations`` maps names
    to axial positions [m] marked as vertical lines."""
    fig, ax = _figure(figsize=(8, 4.2))
    for label, z, u in shapes:
        u = np.asarray(u)
        k = int(np.argmax(np.abs(u)))
        v = (u * np.exp(-1j * np.angle(u[k]))).real / max(abs(u[k]), 1e-300)
        ax.plot(z, v, "-o", ms=2.5, lw=1.2, label=label)
    st = dict(stations or {})
    for zs in st.values():
        ax.axvline(zs, color="0.6", lw=0.7, ls=":")
    if st:      # the station names as the ticks of a top axis: the layout keeps them clear
        top = ax.secondary_xaxis("top")
        top.set_xticks(list(st.values()), [n.replace("_", " ") for n in st], rotation=90,
                       fontsize=7)
        top.tick_params(length=2)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("axial position from the bottom end [m]")
    ax.set_ylabel("normalised deflection [-]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, Path(out))


def dynamic_stiffness_figure(curves, out: Path, *, title: str = "Dynamic stiffness and "
                             "damping of the AMB loop") -> Path:
    """``k(f) = Re H`` and ``c(f) = Im H / w`` of each
    :class:`~dfwopt.analysis.dynamic_stiffness.DynamicStiffness` in ``curves``, with the static
    (5.2), (5.3) values as dotted lines and the notch frequency marked."""
    fig, (ak, ac) = _figure(2, 1, figsize=(8, 6.5), sharex=True)
    for i, d in enumerate(curves):
        c = f"C{i}"
        ak.semilogx(d.frequency_hz, d.stiffness_n_per_m, color=c, label=f"{d.name} k(f)")
        ak.axhline(d.static_stiffness_n_per_m, color=c, ls=":", lw=0.9,
                   label=f"{d.name} eq 5.2")
        ac.semilogx(d.frequency_hz, d.damping_n_s_per_m, color=c, label=f"{d.name} c(f)")
        ac.axhline(d.static_damping_n_s_per_m, color=c, ls=":", lw=0.9,
                   label=f"{d.name} eq 5.3")
        if d.notch_hz is not None:
            for a in (ak, ac):
                a.axvline(d.notch_hz, color=c, ls="--", lw=0.7)
    ak.set_yscale("symlog", linthresh=1e6)
    ak.yaxis.set_major_locator(_DecadesBeyond(1e6))
    ak.set_ylabel("stiffness Re H [N/m]")
    ac.set_ylabel("damping Im H / w [N s/m]")
    ac.set_xlabel("frequency [Hz]")
    ak.set_title(title)
    for a in (ak, ac):
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=7)
    return _save(fig, Path(out))
