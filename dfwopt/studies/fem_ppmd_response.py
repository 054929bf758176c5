"""Study: drilling response before and after a PPMD in the lumped, FEM-BHA and FEM-drillstring
models, for the PDC bit (seed Figs 5.17-5.24: k_c = 100 MN/m, 105 rpm) and the roller-cone bit
(Figs 5.25-5.32: "the comparison simulation was redone but using a roller-cone drillbit", the
Table 5.2 bit on the same formation and speed); PPMD 15 % of the BHA mass, 30 rad/s, damping
ratio 0.3 for both.

Each model is simulated without and with the PPMD: the lumped one by
:func:`dfwopt.sim.lumped.simulate` (PPMD on the collar, eqs 3.29-3.30), the FEM models by
:func:`dfwopt.sim.fem.simulate` with the PPMD as an :class:`~dfwopt.models.fem.assembly.Attachment`
(axial spring and damper to the node at ``ppmd_depth_m`` above the bit; the same mass,
stiffness and damping). The FEM models are the ``[drilling] model = "fem_bha" |
"fem_drillstring"`` strings of :func:`dfwopt.models.drilling.fem_model` (the lumped m and J,
``n_elements`` / ``n_pipe_elements`` elements), damped by the one policy of every FEM model
(:class:`dfwopt.models.fem.damping.DampingPolicy`: ``damping_ratio`` at the FEM-BHA's first
flexible axial mode for both, the lumped C_T as torsional mud along the drillstring; the
fem_onset study's models), reduced by Craig-Bampton to ``cutoff_hz``.

Starts. The PDC runs start from steady drilling with an axial kick ``perturbation_m_per_s``
(the delay instability grows from any disturbance). The roller-cone bit has no delay: it is
forced by its wavy rock surface (eqs 3.23-3.27), and the seed's lumped collar has no axial
damping, so whatever free vibration the start sets off stays beside the forced response
(docs/theory/drillstring.md). The roller-cone start is ``roller_cone_initial``: ``"startup"``
(the bit at rest on a flat bottom, W_0 applied, the top drive ramped over ``ramp_s``) by
default, because the seed's roller-cone amplitudes on the same lumped model (Table 6.3, 55-85
mm/s) are several times the forced response and need the free vibration a start from rest sets
off, W_0/sqrt(k_c m); the report compares both starts of the lumped model with Table 6.3.

Channels, "near the drill bit" as in the seed: penetration (bit u_z; the collar x for the
lumped model), axial velocity, rotary velocity, WOB, TOB. Metrics over the last ``window_s``:
axial-velocity amplitude (half peak-to-peak), stick-slip severity, off-bottom fraction, peak WOB
and TOB, the half peak-to-peak of the rotary velocity, WOB and TOB (the four channels of the
seed's figures), and the axial amplitude over the window before (whether the run has settled).
The PPMD's reduction of each of the four is ``100 (1 - with / without)`` [%]; on the roller cone
a model's reduction is "significant" when every channel drops by at least
``significant_reduction_pct``. The linear onset of each model (PDC) and the lumped linear forced
response (roller cone, :func:`dfwopt.analysis.onset.roller_cone_forced_velocity`) stand beside
them.

Parts: :func:`compute` (a :class:`ResponseData`), :func:`tables`, :func:`figures`,
:func:`render` (every sentence chosen by the numbers), :func:`summary`; :func:`run` calls them.
Progress (one step per simulated model and bit) goes to stderr.

Outputs: ``histories.csv`` (bit, t_s, model, ppmd, penetration_m, axial_velocity_m_per_s,
rotary_velocity_rad_per_s, wob_n, tob_n_m; every ``record_dt_s``), ``metrics.csv`` (bit first,
then the columns of the PDC-only study in their order, then the amplitudes of the rotary
velocity, WOB and TOB and the previous window's axial amplitude), ``reductions.csv`` (bit,
model, channel, without, with, unit, reduction_pct, significant), ``response.png`` (PDC: five
channels x three models, before/after), ``response_roller_cone.png`` (the same for the roller
cone), ``report.md``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dfwopt.analysis.onset import (linear_onset_rpm, roller_cone_abscissa,
                                   roller_cone_forced_velocity)
from dfwopt.core.recording import csv_text, save_figure, subplots
from dfwopt.core.seed import TABLE_6_3, TABLE_6_4
from dfwopt.core.units import rad_s_to_rpm, rpm_to_rad_s
from dfwopt.models.bits import PDCBit, RollerConeBit
from dfwopt.models.drilling import Drilling, DrillingFEM, fem_model
from dfwopt.models.fem.assembly import Attachment, FEMModel
from dfwopt.models.fem import linear as fem_linear
from dfwopt.models.lumped.params import BHA, PPMD
from dfwopt.sim import fem as fem_sim
from dfwopt.sim import lumped as sim
from . import json_float, progress, study_params, write_study

__all__ = ["run", "compute", "tables", "figures", "render", "summary", "fem_string",
           "reduction_pct", "ResponseData", "WindowMetrics", "DEFAULTS", "QUICK",
           "SEED_STATEMENT", "SEED_STATEMENT_ROLLER_CONE", "TITLE", "BITS", "REDUCED"]

TITLE = ("Response before and after a PPMD: lumped, FEM-BHA, FEM-drillstring, PDC and roller "
         "cone (seed Figs 5.17-5.32)")
SEED_STATEMENT = ("\"In all modeling cases, adding the PPMD completely suppresses the vibrations "
                  "all 3 cases (both FEM and lumped system) which indicates that the lowest "
                  "frequencies of vibration are dominant\" (sec 5.2, Figs 5.17-5.24)")
SEED_STATEMENT_ROLLER_CONE = (
    "\"After the PPMD is added, the all three models indicate a significant reduction in axial "
    "and drillbit spin velocities, as well as WOB and TOB, as shown in Figures 5.29 - 5.32.\" "
    "(sec 5.2, Figs 5.25-5.32)")

DEFAULTS = dict(
    bits=["pdc", "roller_cone"],
    formation_stiffness_n_per_m=100e6,
    speed_rpm=105.0,
    roller_cone_formation_stiffness_n_per_m=100e6,
    roller_cone_speed_rpm=105.0,
    roller_cone_initial="startup",
    roller_cone_t_end_s=30.0,
    ramp_s=2.0,
    static_load_n=100e3,
    ppmd_mass_ratio=0.15,
    ppmd_natural_frequency_rad_per_s=30.0,
    ppmd_damping_ratio=0.3,
    ppmd_depth_m=0.0,
    damping_ratio=0.05,
    n_elements=16,
    n_pipe_elements=24,
    cutoff_hz=40.0,
    perturbation_m_per_s=1e-3,
    t_end_s=20.0,
    window_s=5.0,
    record_dt_s=0.01,
    suppressed_mm_per_s=1.0,
    significant_reduction_pct=50.0,
    settled_pct=5.0,
)
#: --quick: 10 s runs.
QUICK = dict(t_end_s=10.0, window_s=3.0, roller_cone_t_end_s=10.0)

BITS = ("pdc", "roller_cone")
BIT_LABEL = {"pdc": "PDC", "roller_cone": "roller cone"}
CHANNEL_LABEL = {"axial_velocity": "axial velocity", "rotary_velocity": "rotary velocity",
                 "wob": "WOB", "tob": "TOB"}
BIT_FIGS = {"pdc": "Figs 5.17-5.24", "roller_cone": "Figs 5.25-5.32"}
FIGURE_FILE = {"pdc": "response.png", "roller_cone": "response_roller_cone.png"}
STARTS = ("steady", "startup")
MODELS = ("lumped", "fem_bha", "fem_drillstring")
CHANNELS = (("penetration_m", "penetration [m]"),
            ("axial_velocity_m_per_s", "axial velocity [m/s]"),
            ("rotary_velocity_rad_per_s", "rotary velocity [rad/s]"),
            ("wob_n", "WOB [kN]"), ("tob_n_m", "TOB [kN m]"))
#: the four channels of the seed's figures: (name, WindowMetrics field, unit, display scale)
REDUCED = (("axial_velocity", "amplitude_mm_per_s", "mm/s", 1.0),
           ("rotary_velocity", "rotary_amplitude_rad_per_s", "rad/s", 1.0),
           ("wob", "wob_amplitude_n", "kN", 1e-3),
           ("tob", "tob_amplitude_n_m", "kN m", 1e-3))


def _check(p):
    for name in ("formation_stiffness_n_per_m", "speed_rpm", "static_load_n", "t_end_s",
                 "window_s", "record_dt_s", "ppmd_mass_ratio", "ppmd_natural_frequency_rad_per_s",
                 "cutoff_hz", "damping_ratio", "suppressed_mm_per_s",
                 "roller_cone_formation_stiffness_n_per_m", "roller_cone_speed_rpm", "ramp_s",
                 "significant_reduction_pct", "settled_pct", "roller_cone_t_end_s"):
        if not float(p[name]) > 0:
            raise ValueError(f"{name}: must be > 0, got {p[name]!r}")
    for name in ("ppmd_damping_ratio", "ppmd_depth_m", "perturbation_m_per_s"):
        if not float(p[name]) >= 0:
            raise ValueError(f"{name}: must be >= 0, got {p[name]!r}")
    for name in ("t_end_s", "roller_cone_t_end_s"):
        if float(p["window_s"]) > float(p[name]):
            raise ValueError(f"window_s: must be <= {name}, got {p['window_s']!r}")
    bits = p["bits"]
    if (isinstance(bits, str) or not list(bits) or len(set(bits)) != len(bits)
            or any(b not in BITS for b in bits)):
        raise ValueError(f"bits: a non-empty list of distinct names from {list(BITS)}, "
                         f"got {bits!r}")
    if "pdc" in bits and float(p["static_load_n"]) <= PDCBit().friction_wob:
        raise ValueError(f"static_load_n: must exceed W_f = {PDCBit().friction_wob:g} N")
    if p["roller_cone_initial"] not in STARTS:
        raise ValueError(f"roller_cone_initial: one of {list(STARTS)}, got "
                         f"{p['roller_cone_initial']!r}")
    for name in ("n_elements", "n_pipe_elements"):
        v = p[name]
        if isinstance(v, bool) or not float(v).is_integer() or int(v) < 1:
            raise ValueError(f"{name}: must be a positive integer, got {v!r}")


def fem_string(model: str, n_el: int, n_pipe: int, ratio: float, attachments=()) -> FEMModel:
    """The study's FEM string ``model`` ("fem_bha" or "fem_drillstring"): the ``[drilling]``
    model of :func:`dfwopt.models.drilling.fem_model` (Table 5.1 BHA) with ``n_el`` collar and
    ``n_pipe`` pipe elements, structural damping ratio ``ratio`` under the one policy, and
    these attachments."""
    fem = DrillingFEM(ratio=float(ratio), n_elements=int(n_el), n_pipe_elements=int(n_pipe))
    return fem_model(Drilling(model=model, fem=fem), tuple(attachments))


def reduction_pct(without: float, with_: float) -> float:
    """The PPMD's reduction ``100 (1 - with / without)`` [%] of an amplitude; NaN where there
    is nothing to reduce (``without`` <= 0). Negative: the PPMD made it larger."""
    return 100.0 * (1.0 - with_ / without) if without > 0 else float("nan")


@dataclass(frozen=True)
class WindowMetrics:
    """Near-bit metrics over the last ``window_s``: axial-velocity amplitude (half
    peak-to-peak) [mm/s], stick-slip severity ptp(Omega_bit) / (2 mean) [-], peak WOB [N] and
    TOB [N m], the fraction of the window off bottom (WOB <= 0) [-], whether the run
    diverged, the half peak-to-peak of the bit's rotary velocity [rad/s], WOB [N] and TOB
    [N m], and the axial-velocity amplitude over the ``window_s`` before the last [mm/s] (NaN
    where the run is shorter than two windows)."""

    amplitude_mm_per_s: float
    stick_slip: float
    peak_wob_n: float
    peak_tob_n_m: float
    off_bottom: float
    diverged: bool
    rotary_amplitude_rad_per_s: float
    wob_amplitude_n: float
    tob_amplitude_n_m: float
    previous_amplitude_mm_per_s: float

    @classmethod
    def of(cls, h: dict, window_s: float, diverged: bool) -> "WindowMetrics":
        t = h["t"]
        t0 = t[-1] - window_s - 1e-12
        sel = t >= t0
        prev = (t >= t0 - window_s) & (t < t0)
        v = h["axial_velocity_m_per_s"][sel]
        om = h["rotary_velocity_rad_per_s"][sel]
        half = (lambda c: 0.5 * float(np.ptp(h[c][sel])))          # noqa: E731
        return cls(0.5e3 * float(np.ptp(v)),
                   float(np.ptp(om) / (2 * np.mean(om))) if np.mean(om) > 0 else np.inf,
                   float(np.max(h["wob_n"][sel])), float(np.max(h["tob_n_m"][sel])),
                   float(np.mean(h["wob_n"][sel] <= 0.0)), bool(diverged),
                   half("rotary_velocity_rad_per_s"), half("wob_n"), half("tob_n_m"),
                   (0.5e3 * float(np.ptp(h["axial_velocity_m_per_s"][prev]))
                    if np.count_nonzero(prev) > 1 and t[-1] >= 2 * window_s - 1e-9
                    else float("nan")))

    def settled_change_pct(self) -> float:
        """|amplitude - previous window's| / amplitude [%] (NaN without a previous window)."""
        a, b = self.amplitude_mm_per_s, self.previous_amplitude_mm_per_s
        return 100.0 * abs(b - a) / a if (a > 0 and math.isfinite(b)) else float("nan")


@dataclass(frozen=True, eq=False)
class ResponseData:
    """Histories ``(bit, model, has_ppmd) -> {"t": ..., channel: ...}``, their
    :class:`WindowMetrics`, the linear onsets [rpm] (PDC), the PPMD, what the report says of
    the FEM damping (``reference_hz``, ``beta_s`` and ``torsional_mud`` per FEM model) and, for
    the roller cone, the lumped model's linear forced amplitude [mm/s] and abscissa [1/s]
    (``has_ppmd -> value``) and its metrics from the other start (``other_start``:
    ``has_ppmd -> WindowMetrics``)."""

    params: dict
    quick: bool
    ppmd: PPMD
    histories: dict
    metrics: dict
    onset_rpm: dict
    reference_hz: dict
    beta_s: dict
    torsional_mud: dict
    seconds: float
    bits: tuple = ("pdc",)
    forced_mm_per_s: dict | None = None
    abscissa_per_s: dict | None = None
    other_start: dict | None = None

    def reduction(self, bit: str, model: str, field: str) -> float:
        """The PPMD's reduction [%] of ``field`` (a :class:`WindowMetrics` field)."""
        return reduction_pct(getattr(self.metrics[(bit, model, False)], field),
                             getattr(self.metrics[(bit, model, True)], field))


def _t_end(p: dict, bit: str) -> float:
    """Run length [s] of one bit's case."""
    return float(p["t_end_s" if bit == "pdc" else "roller_cone_t_end_s"])


def _case(p: dict, bit: str):
    """(bit object, k_c [N/m], speed [rpm], start) of one bit's case."""
    if bit == "pdc":
        return (PDCBit(), float(p["formation_stiffness_n_per_m"]), float(p["speed_rpm"]),
                "steady")
    kc = float(p["roller_cone_formation_stiffness_n_per_m"])
    return (RollerConeBit(formation_stiffness=kc), kc, float(p["roller_cone_speed_rpm"]),
            str(p["roller_cone_initial"]))


def _lumped_history(lr, j: int) -> dict:
    return dict(t=lr.t, penetration_m=lr.axial_position[j],
                axial_velocity_m_per_s=lr.axial_velocity[j],
                rotary_velocity_rad_per_s=lr.bit_speed[j], wob_n=lr.wob[j], tob_n_m=lr.tob[j])


def _lumped(p, bha, bit, ppmd, w, kc):
    """PDC: the lumped runs without and with the PPMD from the steady start, and their linear
    onsets [rpm]."""
    t_end, win, rdt = float(p["t_end_s"]), float(p["window_s"]), float(p["record_dt_s"])
    lr = sim.simulate(bha, bit, [w, w], formation_stiffness=kc, ppmd=[None, ppmd],
                      perturbation_m_per_s=float(p["perturbation_m_per_s"]), t_end=t_end,
                      window_s=win, record_dt=rdt)
    hist, onset = {}, {}
    for j, has in enumerate((False, True)):
        onset[has] = float(linear_onset_rpm(
            [kc], bha, bit, float(p["ppmd_mass_ratio"]) if has else 0.0,
            float(p["ppmd_natural_frequency_rad_per_s"]), float(p["ppmd_damping_ratio"]),
            state_delay=True).onset_rpm[0])
        hist[has] = (_lumped_history(lr, j), bool(lr.diverged[j]))
    return hist, onset


def _lumped_roller_cone(p, bha, bit, ppmd, w, kc, start):
    """Roller cone: the lumped runs without and with the PPMD from ``start`` (histories) and
    from the other start (metrics only), in one batch."""
    other = STARTS[1 - STARTS.index(start)]
    t_end, win, rdt = _t_end(p, "roller_cone"), float(p["window_s"]), float(p["record_dt_s"])
    lr = sim.simulate(bha, bit, [w] * 4, formation_stiffness=kc,
                      ppmd=[None, ppmd, None, ppmd], initial=[start, start, other, other],
                      perturbation_m_per_s=float(p["perturbation_m_per_s"]),
                      ramp_s=float(p["ramp_s"]), t_end=t_end, window_s=win, record_dt=rdt)
    hist = {has: (_lumped_history(lr, j), bool(lr.diverged[j]))
            for j, has in enumerate((False, True))}
    alt = {has: WindowMetrics.of(_lumped_history(lr, j), win, bool(lr.diverged[j]))
           for j, has in zip((2, 3), (False, True))}
    return hist, alt


def _fem_onset(p, model: FEMModel, bit, kc, W0) -> float:
    """Linear onset [rpm] of one FEM string (PDC)."""
    red = fem_linear.bit_reduction(model, cutoff_hz=float(p["cutoff_hz"]))
    return float(rad_s_to_rpm(fem_linear.stability_chart(
        red, bit, [1.0], k_c=[kc], static_load=W0, linearise_delay=True).onset_speed_rad_s[0]))


def _fem_run(p, sm, bit, w, kc, W0, start, t_end):
    """The simulated history of one prepared FEM string, and whether it diverged."""
    r = fem_sim.simulate(sm, bit, [w], static_load=W0, formation_stiffness=kc, initial=start,
                         ramp_s=float(p["ramp_s"]),
                         perturbation_m_per_s=float(p["perturbation_m_per_s"]),
                         t_end=t_end, window_s=float(p["window_s"]),
                         record_dt=float(p["record_dt_s"]))
    h = dict(t=r.t, penetration_m=r.bit_position[0], axial_velocity_m_per_s=r.bit_velocity[0],
             rotary_velocity_rad_per_s=r.bit_speed[0], wob_n=r.wob[0], tob_n_m=r.tob[0])
    return h, bool(r.diverged[0])


def compute(p: dict, quick: bool = False) -> ResponseData:
    """Simulate every model without and with the PPMD for every bit (module docstring)."""
    _check(p)
    t0 = time.perf_counter()
    bits = tuple(p["bits"])
    W0, win = float(p["static_load_n"]), float(p["window_s"])
    bha = BHA(static_load=W0)
    ratio, wf, zf = (float(p[k]) for k in ("ppmd_mass_ratio", "ppmd_natural_frequency_rad_per_s",
                                           "ppmd_damping_ratio"))
    ppmd = PPMD.from_ratios(bha.mass, ratio, wf, zf)
    att = Attachment.from_ppmd(float(p["ppmd_depth_m"]), ppmd)
    hist, met, onset, ref, beta, tmud = {}, {}, {}, {}, {}, {}
    forced = absc = alt = None
    with progress(desc="fem_ppmd_response", total=5 * len(bits), unit="run") as bar:
        for b in bits:
            bar.set_postfix_str(f"{b} lumped")
            bit, kc, rpm, start = _case(p, b)
            w = rpm_to_rad_s(rpm)
            if b == "pdc":
                lh, lo = _lumped(p, bha, bit, ppmd, w, kc)
                onset.update({(b, "lumped", has): v for has, v in lo.items()})
            else:
                lh, alt = _lumped_roller_cone(p, bha, bit, ppmd, w, kc, start)
                forced = {has: 1e3 * float(roller_cone_forced_velocity(
                    bha.mass, bit, kc, rpm, ratio if has else 0.0, 0.0, wf, zf)[0])
                    for has in (False, True)}
                absc = {has: float(roller_cone_abscissa(bha.mass, kc, ratio if has else 0.0,
                                                        0.0, wf, zf)[0]) for has in (False, True)}
            for has, (h, div) in lh.items():
                hist[(b, "lumped", has)] = h
                met[(b, "lumped", has)] = WindowMetrics.of(h, win, div)
            bar.update()
        for m in MODELS[1:]:
            for has in (False, True):
                model = fem_string(m, p["n_elements"], p["n_pipe_elements"],
                                   p["damping_ratio"], (att,) if has else ())
                sm = fem_sim.prepare(model, lateral=False, cutoff_hz=float(p["cutoff_hz"]))
                for b in bits:
                    bar.set_postfix_str(f"{b} {m}{' + PPMD' if has else ''}")
                    bit, kc, rpm, start = _case(p, b)
                    if b == "pdc":
                        onset[(b, m, has)] = _fem_onset(p, model, bit, kc, W0)
                    h, div = _fem_run(p, sm, bit, rpm_to_rad_s(rpm), kc, W0, start,
                                      _t_end(p, b))
                    hist[(b, m, has)] = h
                    met[(b, m, has)] = WindowMetrics.of(h, win, div)
                    bar.update()
                ref[m], beta[m] = float(model.damping_reference_hz), float(model.rayleigh[1])
                tmud[m] = float(model.spec.damping.torsional_mud)
    return ResponseData(params=dict(p), quick=bool(quick), ppmd=ppmd, histories=hist,
                        metrics=met, onset_rpm=onset, reference_hz=ref, beta_s=beta,
                        torsional_mud=tmud, seconds=time.perf_counter() - t0, bits=bits,
                        forced_mm_per_s=forced, abscissa_per_s=absc, other_start=alt)


def _yn(has: bool) -> str:
    return "yes" if has else "no"


def _significant(d: ResponseData, red: float) -> bool:
    return bool(np.isfinite(red) and red >= float(d.params["significant_reduction_pct"]))


def tables(d: ResponseData) -> dict[str, str]:
    rows = []
    for (b, m, has), h in d.histories.items():
        for i in range(h["t"].size):
            rows.append([b, f"{h['t'][i]:.4f}", m, _yn(has)]
                        + [f"{h[c][i]:.6g}" for c, _ in CHANNELS])
    mrows = [[b, m, _yn(has), f"{v.amplitude_mm_per_s:.6g}", f"{v.stick_slip:.4f}",
              f"{v.off_bottom:.4f}", f"{v.peak_wob_n:.1f}", f"{v.peak_tob_n_m:.1f}",
              str(v.diverged), f"{v.rotary_amplitude_rad_per_s:.6g}",
              f"{v.wob_amplitude_n:.6g}", f"{v.tob_amplitude_n_m:.6g}",
              f"{v.previous_amplitude_mm_per_s:.6g}"] for (b, m, has), v in d.metrics.items()]
    rrows = []
    for b in d.bits:
        for m in MODELS:
            for name, field, unit, scale in REDUCED:
                a = getattr(d.metrics[(b, m, False)], field)
                c = getattr(d.metrics[(b, m, True)], field)
                red = d.reduction(b, m, field)
                rrows.append([b, m, name, f"{a * scale:.6g}", f"{c * scale:.6g}", unit,
                              f"{red:.3f}", str(_significant(d, red))])
    return {"histories.csv": csv_text(["bit", "t_s", "model", "ppmd"]
                                      + [c for c, _ in CHANNELS], rows),
            "metrics.csv": csv_text(
                ["bit", "model", "ppmd", "axial_velocity_amplitude_mm_per_s",
                 "stick_slip_severity", "off_bottom_fraction", "peak_wob_n", "peak_tob_n_m",
                 "diverged", "rotary_velocity_amplitude_rad_per_s", "wob_amplitude_n",
                 "tob_amplitude_n_m", "axial_velocity_amplitude_previous_window_mm_per_s"],
                mrows),
            "reductions.csv": csv_text(["bit", "model", "channel", "without", "with", "unit",
                                        "reduction_pct", "significant"], rrows)}


def _figure(d: ResponseData, b: str, path: Path) -> Path:
    fig, axes = subplots(len(CHANNELS), len(MODELS), figsize=(12.0, 11.0), squeeze=False,
                         sharex=True, layout="constrained")
    _, kc, rpm, start = _case(d.params, b)
    fig.suptitle(f"{BIT_LABEL[b]}, k_c = {kc / 1e6:g} MN/m, {rpm:g} rpm, start: {start}, "
                 f"{_t_end(d.params, b):g} s "
                 f"(cf. seed {BIT_FIGS[b]})", fontsize=10)
    for jm, m in enumerate(MODELS):
        for ic, (c, lab) in enumerate(CHANNELS):
            ax = axes[ic, jm]
            for has, col in ((False, "C3"), (True, "C0")):
                h = d.histories[(b, m, has)]
                y = h[c] / (1e3 if c in ("wob_n", "tob_n_m") else 1.0)
                ax.plot(h["t"], y, color=col, lw=0.7, label="with PPMD" if has else "no PPMD")
            ax.grid(alpha=0.3)
            if jm == 0:
                ax.set_ylabel(lab, fontsize=8)
            if ic == 0:
                ax.set_title(m, fontsize=9)
                ax.legend(fontsize=6)
        axes[-1, jm].set_xlabel("t [s]")
    return save_figure(fig, path)


def figures(d: ResponseData, out_dir: Path) -> dict[str, Path]:
    """One figure per bit: ``response.png`` (PDC), ``response_roller_cone.png``."""
    return {FIGURE_FILE[b]: _figure(d, b, Path(out_dir) / FIGURE_FILE[b]) for b in d.bits}


def _setup_text(d: ResponseData) -> str:
    p, ppmd = d.params, d.ppmd
    fem = f"{int(p['n_elements'])} collar elements, {int(p['n_pipe_elements'])} drill-pipe " \
          f"elements, Craig-Bampton to {float(p['cutoff_hz']):g} Hz"
    same = d.beta_s["fem_bha"] == d.beta_s["fem_drillstring"]
    beta = (f"the same beta = {d.beta_s['fem_bha']:.3g} s for both" if same else
            f"beta = {d.beta_s['fem_bha']:.3g} s (FEM-BHA), {d.beta_s['fem_drillstring']:.3g} s"
            " (FEM-drillstring)")
    tm = d.torsional_mud["fem_drillstring"]
    mud = (f", torsional mud {tm:.3g} N m s/rad per m along the drillstring (the lumped C_T "
           "over the pipe's length)" if tm > 0 else ", no torsional mud on the drillstring")
    runs = ", ".join(f"{_t_end(p, b):g} s ({BIT_LABEL[b]})" for b in d.bits)
    return (f"Bits: {', '.join(BIT_LABEL[b] for b in d.bits)}; W_0 = "
            f"{float(p['static_load_n']) / 1e3:g} kN; runs of {runs}, metrics over the last "
            f"{float(p['window_s']):g} s."
            f" PPMD: {float(p['ppmd_mass_ratio']):.0%} of the BHA mass ({ppmd.mass:,.0f} kg), "
            f"{float(p['ppmd_natural_frequency_rad_per_s']):g} rad/s, damping ratio "
            f"{float(p['ppmd_damping_ratio']):g} (k_f = {ppmd.stiffness / 1e6:.2f} MN/m, c_f = "
            f"{ppmd.damping / 1e3:.1f} kN s/m), on the collar (lumped) or on the node "
            f"{float(p['ppmd_depth_m']):g} m above the bit (FEM). FEM models: {fem}; damping "
            f"(dfwopt.models.fem.damping): stiffness-proportional, "
            f"{float(p['damping_ratio']):.0%} at the FEM-BHA's first flexible axial mode "
            f"({d.reference_hz['fem_bha']:.2f} Hz), {beta}{mud}.")


def _start_text(p: dict, start: str) -> str:
    if start == "startup":
        return (f"from rest (the bit on a flat bottom, W_0 applied at t = 0, the top drive "
                f"ramped from rest over {float(p['ramp_s']):g} s)")
    return (f"from steady drilling with an axial kick of "
            f"{float(p['perturbation_m_per_s']) * 1e3:g} mm/s")


def _model_sentence(d: ResponseData, m: str) -> tuple[str, bool]:
    """One model's PDC numbers, and whether the PPMD suppressed its vibration."""
    thr = float(d.params["suppressed_mm_per_s"])
    speed = float(d.params["speed_rpm"])
    a, b = d.metrics[("pdc", m, False)], d.metrics[("pdc", m, True)]
    vib = a.amplitude_mm_per_s > thr
    supp = b.amplitude_mm_per_s <= thr and b.off_bottom == 0.0
    red = reduction_pct(a.amplitude_mm_per_s, b.amplitude_mm_per_s)
    on0, on1 = d.onset_rpm[("pdc", m, False)], d.onset_rpm[("pdc", m, True)]
    lin = (f" (linear onset {on0:.1f} rpm without, {on1:.1f} rpm with the PPMD: {speed:g} rpm "
           "is " + ("below the onset with the PPMD: linearly unstable)" if speed < on1 else
                    "above the onset with the PPMD: linearly stable)"))
    text = (f"{m}{lin}: without the PPMD the near-bit axial velocity amplitude is "
            f"{a.amplitude_mm_per_s:.2f} mm/s (off bottom {a.off_bottom:.0%} of the time, "
            f"stick-slip {a.stick_slip:.2f}, peak WOB {a.peak_wob_n / 1e3:.0f} kN) "
            + ("- it vibrates" if vib else "- it is already quiet")
            + f"; with it {b.amplitude_mm_per_s:.3f} mm/s (off bottom {b.off_bottom:.0%}, peak "
            f"WOB {b.peak_wob_n / 1e3:.0f} kN), "
            + (f"{red:.1f} % less" if (np.isfinite(red) and vib) else "no vibration to remove")
            + (", suppressed" if supp else ", NOT suppressed")
            + f" (criterion: amplitude <= {thr:g} mm/s and never off bottom)")
    return text, supp


def _render_pdc(d: ResponseData, doc) -> None:
    p = d.params
    doc.h("PDC bit (seed Figs 5.17-5.24)")
    doc.p(f"PDC bit (Table 5.1), k_c = {float(p['formation_stiffness_n_per_m']) / 1e6:g} MN/m, "
          f"{float(p['speed_rpm']):g} rpm, start: {_start_text(p, 'steady')}.")
    doc.p("Seed: " + SEED_STATEMENT + ".")
    parts = [_model_sentence(d, m) for m in MODELS]
    doc.p(". ".join(t for t, _ in parts) + ".")
    doc.p("dfwopt " + ("agrees with the seed: the PPMD suppresses the vibration in all three "
                       "models." if all(s for _, s in parts) else
                       "does not reproduce the seed's statement in every model (see above)."))
    doc.figure(Path(FIGURE_FILE["pdc"]), "PDC: near-bit penetration, axial and rotary velocity,"
               " WOB and TOB; red: no PPMD, blue: with the PPMD (cf. seed Figs 5.17-5.24).")
    doc.table(["model", "PPMD", "axial amplitude [mm/s]", "stick-slip", "off-bottom",
               "peak WOB [kN]", "peak TOB [kN m]"],
              [[m, _yn(has), f"{v.amplitude_mm_per_s:.3f}", f"{v.stick_slip:.3f}",
                f"{v.off_bottom:.2f}", f"{v.peak_wob_n / 1e3:.1f}", f"{v.peak_tob_n_m / 1e3:.2f}"]
               for (b, m, has), v in d.metrics.items() if b == "pdc"])


def _table_6_3(kc: float, rpm: float):
    """Seed Table 6.3 (roller cone, lumped, no PPMD) [mm/s] interpolated at (k_c, rpm): (value,
    min, max of the table, k_c range [N/m], speed range [rpm]); value None outside it."""
    kcs = sorted(TABLE_6_3)
    speeds = sorted(TABLE_6_3[kcs[0]])
    allv = [v for row in TABLE_6_3.values() for v in row.values()]
    val = None
    if kcs[0] <= kc <= kcs[-1] and speeds[0] <= rpm <= speeds[-1]:
        at = [np.interp(rpm, speeds, [TABLE_6_3[k][s] for s in speeds]) for k in kcs]
        val = float(np.interp(kc, kcs, at))
    return val, min(allv), max(allv), (kcs[0], kcs[-1]), (speeds[0], speeds[-1])


def _rc_start_text(d: ResponseData) -> str:
    p = d.params
    _, kc, rpm, start = _case(p, "roller_cone")
    other = STARTS[1 - STARTS.index(start)]
    a = d.metrics[("roller_cone", "lumped", False)].amplitude_mm_per_s
    b = d.other_start[False].amplitude_mm_per_s
    val, lo, hi, kr, sr = _table_6_3(kc, rpm)
    text = (f"Start: {_start_text(p, start)} (`roller_cone_initial = \"{start}\"`); the seed "
            "states neither the start nor the length of the runs of Figs 5.25-5.32. Its Table "
            f"6.3 (this bit on the lumped model, no PPMD) lists {lo:g}-{hi:g} mm/s over "
            f"{kr[0] / 1e6:g}-{kr[1] / 1e6:g} MN/m and {sr[0]:g}-{sr[1]:g} rpm")
    if val is None:
        return text + (f", a range that does not hold {kc / 1e6:g} MN/m, {rpm:g} rpm; the "
                       f"lumped model without the PPMD gives {a:.1f} mm/s from this start and "
                       f"{b:.1f} mm/s from the other (`{other}`).")
    near = abs(a - val) <= abs(b - val)
    return text + (f", {val:.1f} mm/s interpolated at {kc / 1e6:g} MN/m, {rpm:g} rpm. The "
                   f"lumped model without the PPMD gives {a:.1f} mm/s ({a / val:.2f} x the "
                   f"seed's) from this start and {b:.1f} mm/s ({b / val:.2f} x) from the other "
                   f"(`{other}`): " + ("this start is the nearer to the seed's amplitudes." if near
                                       else f"the other start (`{other}`) is the nearer to the "
                                       "seed's amplitudes."))


def _rc_free_forced_text(d: ResponseData) -> str:
    p = d.params
    bit, kc, rpm, start = _case(p, "roller_cone")
    f0, f1 = d.forced_mm_per_s[False], d.forced_mm_per_s[True]
    a0, a1 = d.abscissa_per_s[False], d.abscissa_per_s[True]
    m0 = d.metrics[("roller_cone", "lumped", False)].amplitude_mm_per_s
    m1 = d.metrics[("roller_cone", "lumped", True)].amplitude_mm_per_s
    w_force = bit.surface_lobes * rpm_to_rad_s(rpm)
    wf = float(p["ppmd_natural_frequency_rad_per_s"])
    mass = BHA(static_load=float(p["static_load_n"])).mass
    free = 1e3 * float(p["static_load_n"]) / math.sqrt(kc * mass)
    damp = ("no axial damping (abscissa 0 without the PPMD)" if abs(a0) < 1e-9 else
            f"little axial damping (abscissa {a0:+.3g} 1/s without the PPMD)")
    rop = bit.rop(float(p["static_load_n"]), rpm_to_rad_s(rpm))
    text = (f"The roller cone (Table 5.2: s_0 = {bit.surface_amplitude * 1e3:g} mm, b = "
            f"{bit.surface_lobes:g}; ROP {rop * 1e3:.2f} mm/s) forces the string at b Omega = "
            f"{w_force:.2f} rad/s. The seed's lumped collar has {damp}, so the free vibration "
            "its start sets off"
            + (f" (from rest: W_0/sqrt(k_c m) = {free:.1f} mm/s)" if start == "startup" else "")
            + " stays beside the forced response to the rock surface. The lumped linear forced"
            f" amplitude is {f0:.2f} mm/s without and {f1:.2f} mm/s with the PPMD "
            f"({100 * (f1 / f0 - 1):+.1f} %: the PPMD is tuned to {wf:g} rad/s, "
            + ("above" if wf > w_force else "below") + " the forcing); the simulated lumped "
            f"amplitude is {m0 / f0:.2f} x the forced one without the PPMD and {m1 / f1:.2f} x "
            "with it" + (f", whose abscissa {a1:+.3g} 1/s damps the free vibration" if a1 < 0
                         else "") + ".")
    text += (" Without the PPMD the FEM models' amplitudes are "
             + ", ".join(f"{d.metrics[('roller_cone', m, False)].amplitude_mm_per_s / f0:.2f} x"
                         f" ({m})" for m in MODELS[1:])
             + " the lumped linear forced amplitude.")
    return text


def _rc_settled_text(d: ResponseData) -> str:
    thr, win = float(d.params["settled_pct"]), float(d.params["window_s"])
    ch = {(m, has): d.metrics[("roller_cone", m, has)].settled_change_pct()
          for m in MODELS for has in (False, True)}
    fin = {k: v for k, v in ch.items() if np.isfinite(v)}
    if not fin:
        return ("The runs are shorter than two windows: whether the amplitudes have settled is "
                "not measured.")
    (wm, wh), worst = max(fin.items(), key=lambda kv: kv[1])
    text = (f"From the window before the last to the last ({win:g} s each) the axial amplitude "
            f"changes by at most {worst:.1f} % ({wm}, {'with' if wh else 'without'} the PPMD)")
    late = [f"{m} {'with' if has else 'without'} the PPMD ({v:.1f} %)" for (m, has), v in
            fin.items() if v > thr]
    if not late:
        return text + f": every run has settled to within {thr:g} %."
    return text + (f"; above {thr:g} % in " + ", ".join(late) + ": those amplitudes still carry"
                   " the start's transient.")


def _rc_threshold_text(d: ResponseData) -> str:
    thr = float(d.params["significant_reduction_pct"])
    settled = float(d.params["settled_pct"])
    ratio = float(d.params["ppmd_mass_ratio"])
    seed = [v[ratio] for row in TABLE_6_4.values() for v in row.values() if ratio in v]
    text = (f"\"Significant\" here: the PPMD removes at least {thr:g} % of a channel's "
            "amplitude (half peak-to-peak over the window), "
            f"{thr / settled:.0f} x the {settled:g} % within which a settled run's amplitude "
            "may still change from one window to the next")
    if seed:
        text += (f"; the seed's own roller-cone reductions by a {ratio:.0%} PPMD (Table 6.4) are "
                 f"{min(seed):g}-{max(seed):g} %")
    return text + ". The seed's sentence names four channels (axial and rotary velocity, WOB, " \
                  "TOB); a model bears it out when every one of them drops significantly."


def _rc_model_sentence(d: ResponseData, m: str) -> tuple[str, bool]:
    """One model's roller-cone numbers and whether all four channels drop significantly."""
    parts, sig, grow = [], [], []
    for name, field, unit, scale in REDUCED:
        a = getattr(d.metrics[("roller_cone", m, False)], field) * scale
        b = getattr(d.metrics[("roller_cone", m, True)], field) * scale
        red = d.reduction("roller_cone", m, field)
        parts.append(f"{CHANNEL_LABEL[name]} {a:.3g} -> {b:.3g} {unit} ({red:.1f} %)")
        (sig if _significant(d, red) else grow if red < 0 else []).append(CHANNEL_LABEL[name])
    names = [CHANNEL_LABEL[n] for n, *_ in REDUCED]
    if len(sig) == len(names):
        verdict = "a significant reduction in all four channels: the seed's sentence holds"
    elif CHANNEL_LABEL["axial_velocity"] in sig:
        verdict = ("significant in " + ", ".join(sig) + " but not in "
                   + ", ".join(n for n in names if n not in sig)
                   + ": the seed's sentence holds in part")
    elif sig:
        verdict = "significant only in " + ", ".join(sig) + ": the seed's sentence does not hold"
    else:
        verdict = "no significant reduction in any channel: the seed's sentence does not hold"
    if grow:
        verdict += " (with the PPMD larger: " + ", ".join(grow) + ")"
    a = d.metrics[("roller_cone", m, False)]
    off = f" off bottom {a.off_bottom:.0%} of the window without the PPMD;" \
        if a.off_bottom > 0 else ""
    div = " a run diverged;" if any(d.metrics[("roller_cone", m, h)].diverged
                                    for h in (False, True)) else ""
    return f"{m}:{off}{div} " + ", ".join(parts) + " - " + verdict, len(sig) == len(names)


def _render_roller_cone(d: ResponseData, doc) -> None:
    p = d.params
    _, kc, rpm, _ = _case(p, "roller_cone")
    doc.h("Roller-cone bit (seed Figs 5.25-5.32)")
    doc.p(f"Roller-cone bit (Table 5.2), k_c = {kc / 1e6:g} MN/m, {rpm:g} rpm (the seed: \"the "
          "comparison simulation was redone but using a roller-cone drillbit instead of a "
          "PDC\"). " + _rc_start_text(d))
    doc.p(_rc_free_forced_text(d) + " " + _rc_settled_text(d))
    doc.p("Seed: " + SEED_STATEMENT_ROLLER_CONE + " " + _rc_threshold_text(d))
    parts = [_rc_model_sentence(d, m) for m in MODELS]
    doc.p(". ".join(t for t, _ in parts) + ".")
    holds = [m for m, (_, ok) in zip(MODELS, parts) if ok]
    rest = [m for m in MODELS if m not in holds]
    doc.p("dfwopt " + ("reproduces" if not rest else "does not reproduce") + " the seed's "
          f"roller-cone statement: a significant reduction in every channel in {len(holds)} of "
          f"{len(MODELS)} models" + (f" ({', '.join(holds)})" if holds and rest else "")
          + (f"; not in {', '.join(rest)}" if rest else "") + ".")
    doc.figure(Path(FIGURE_FILE["roller_cone"]), "Roller cone: near-bit penetration, axial and "
               "rotary velocity, WOB and TOB; red: no PPMD, blue: with the PPMD (cf. seed Figs "
               "5.25-5.32).")
    def met(m, has, f, s):
        return f"{getattr(d.metrics[('roller_cone', m, has)], f) * s:.3f}"
    doc.table(["model", "channel", "without PPMD", "with PPMD", "unit", "reduction [%]",
               "significant"],
              [[m, CHANNEL_LABEL[name], met(m, False, f, s), met(m, True, f, s), unit,
                f"{d.reduction('roller_cone', m, f):.1f}",
                "yes" if _significant(d, d.reduction("roller_cone", m, f)) else "no"]
               for m in MODELS for name, f, unit, s in REDUCED])


def render(d: ResponseData, doc) -> None:
    doc.p(_setup_text(d))
    for b in d.bits:
        (_render_pdc if b == "pdc" else _render_roller_cone)(d, doc)
    doc.p(f"Run time {d.seconds:.1f} s." + (" Quick mode." if d.quick else ""))


def _bit_summary(d: ResponseData, b: str) -> dict:
    key = (lambda m, has: f"{m}_{'ppmd' if has else 'none'}")      # noqa: E731
    red = {m: {n: d.reduction(b, m, f) for n, f, *_ in REDUCED} for m in MODELS}
    sig = {m: {n: _significant(d, v) for n, v in r.items()} for m, r in red.items()}
    out = {"axial_velocity_amplitude_mm_per_s": {
               key(m, has): json_float(v.amplitude_mm_per_s)
               for (bb, m, has), v in d.metrics.items() if bb == b},
           "reduction_pct": {m: {n: json_float(v) for n, v in r.items()}
                             for m, r in red.items()},
           "significant": sig,
           "claim_holds": {m: all(s.values()) for m, s in sig.items()}}
    if b == "pdc":
        thr = float(d.params["suppressed_mm_per_s"])
        out["suppressed_all"] = bool(all(
            d.metrics[("pdc", m, True)].amplitude_mm_per_s <= thr
            and d.metrics[("pdc", m, True)].off_bottom == 0.0 for m in MODELS))
        out["linear_onset_rpm"] = {key(m, has): v for (bb, m, has), v in d.onset_rpm.items()
                                   if bb == b}
    else:
        out["initial"] = _case(d.params, b)[3]
        tag = (lambda has: "ppmd" if has else "none")             # noqa: E731
        out["lumped_forced_mm_per_s"] = {tag(has): v for has, v in d.forced_mm_per_s.items()}
        out["other_start_lumped_amplitude_mm_per_s"] = {
            tag(has): json_float(v.amplitude_mm_per_s) for has, v in d.other_start.items()}
    return out


def summary(d: ResponseData) -> dict:
    return {"bits": list(d.bits), **{b: _bit_summary(d, b) for b in d.bits},
            "run_s": d.seconds, "histories_csv": "histories.csv"}


def run(out_dir: Path, params: dict, quick: bool = False) -> dict:
    """Run the study into ``out_dir`` (module docstring); returns a JSON-able summary."""
    p = study_params(params, DEFAULTS, QUICK, quick=quick, source="fem_ppmd_response")
    d = compute(p, quick)
    write_study(out_dir, TITLE, d, tables=tables, figures=figures, render=render)
    return summary(d)
