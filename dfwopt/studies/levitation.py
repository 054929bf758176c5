"""Flywheel levitation on the drilling BHA (seed sec 5.4, Figs 5.50-5.74).

Simulates the saturated 5-axis loop (:mod:`dfwopt.sim.levitation`) with the seed's Table 5.7
gains (or the NLP's, ``gains = "nlp"``) in each scenario of sec 5.4 (nominal roller-cone
drilling at 180 rpm / 100 MN/m, destabilising cross-coupled stiffness, doubled radial gains,
5 mV sensor noise), driven by the harmonic design BHA motion, and sets the results beside the
seed's statements (:data:`dfwopt.core.seed.SEC_5_4_LEVITATION`). Writes
``levitation_metrics.csv``, the seed's figure set per scenario (``<scenario>_*.png``) and
``report.md``.

Params: ``gains`` ("table_5_7" or "nlp"), ``duration_s``, ``scenarios`` (list), ``model``
("lumped", the design motion only; or "fem_bha" / "fem_drillstring": the same scenarios also on
the rotor inside that FEM string drilling the roller-cone case, :mod:`dfwopt.amb.coupled`, its
centre of mass ``module_depth_m`` above the bit, written to ``fem_levitation.csv``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..amb.figures import levitation_figures
from ..amb.gains import select_gains
from ..amb.spec import SCENARIOS, AMBSpec
from ..amb.stage import Candidate, scenario_settings
from dfwopt.core.recording import csv_text
from dfwopt.core.seed import SEC_5_4_LEVITATION
from dfwopt.core.units import rad_s_to_rpm
from dfwopt.models.rotor.loop import axis_params
from dfwopt.models.rotor.rigid import FlywheelRotor
from dfwopt.sim.levitation import harmonic_bha_motion, simulate
from . import progress, study_params, write_study

__all__ = ["run", "compute", "tables", "figures", "render", "LevitationData"]

TITLE = "Flywheel levitation in the BHA (seed sec 5.4)"
DEFAULTS = dict(gains="table_5_7", duration_s=2.0, scenarios=list(SCENARIOS), model="lumped",
                module_depth_m=AMBSpec().module_depth)
QUICK = dict(duration_s=0.1)


@dataclass(frozen=True, eq=False)
class LevitationData:
    """The gains, the AMB spec and per scenario the simulation ``runs[sc]`` and its
    ``metrics[sc]`` (:meth:`dfwopt.sim.levitation` result metrics plus ``inside_clearance``)."""

    gains: str
    candidate: Candidate
    spec: AMBSpec
    duration_s: float
    runs: dict
    metrics: dict
    fem: dict | None = None


def _candidate(spec: AMBSpec, rotor, which: str) -> Candidate:
    if which == "nlp":
        g = select_gains(spec, rotor)
        return Candidate("nlp", (g.radial_gp, g.radial_gd), (g.axial_gp, g.axial_gd))
    if which == "table_5_7":
        return Candidate("table_5_7", (spec.radial.proportional_gain,
                                       spec.radial.derivative_gain),
                         (spec.axial.proportional_gain, spec.axial.derivative_gain))
    raise ValueError(f"params.gains must be 'table_5_7' or 'nlp', got {which!r}")


def compute(p: dict) -> LevitationData:
    from dfwopt.models.drilling import DRILLING_MODELS
    if p["model"] not in DRILLING_MODELS:
        raise ValueError(f"params.model must be one of {', '.join(DRILLING_MODELS)}, got "
                         f"{p['model']!r}")
    spec, rotor = AMBSpec(), FlywheelRotor.seed()
    cand = _candidate(spec, rotor, p["gains"])
    duration = float(p["duration_s"])
    motion = harmonic_bha_motion(duration, spec.top_drive_speed, spec.bha_lateral_amplitude,
                                 spec.bha_axial_amplitude, spec.axial_excitation_frequency)
    runs, metrics = {}, {}
    for sc in progress(list(p["scenarios"]), desc="levitation", unit="scenario"):
        st = scenario_settings(spec, sc, cand)
        res = simulate(rotor, axis_params(spec, "radial", *st["radial"]),
                       axis_params(spec, "axial", *st["axial"]), spec.spin_speed, motion,
                       eccentricity=spec.eccentricity, v_sat=spec.voltage_limit,
                       i_sat=spec.current_limit, duration=duration, h=spec.time_step,
                       cross_coupled_stiffness=st["cross_coupled_stiffness"],
                       noise_rms=st["noise_rms"], seed=spec.seed)
        m = res.metrics()
        m["inside_clearance"] = m["peak_relative_displacement_m"] < spec.catcher_clearance
        runs[sc], metrics[sc] = res, m
    fem = None
    if p["model"] != "lumped":
        from dataclasses import replace
        from ..amb.coupled import fem_levitation
        from dfwopt.models.drilling import Drilling
        fspec = replace(spec, duration=duration, module_depth=float(p["module_depth_m"]),
                        scenarios=tuple(p["scenarios"]))
        fem = fem_levitation(fspec, rotor, cand, Drilling(model=p["model"]))
    return LevitationData(p["gains"], cand, spec, duration, runs, metrics, fem)


def tables(d: LevitationData) -> dict[str, str]:
    rows = [{"scenario": sc, **m} for sc, m in d.metrics.items()]
    out = {"levitation_metrics.csv": csv_text(list(rows[0]), [list(r.values()) for r in rows])}
    if d.fem:
        frows = [{"scenario": sc, "collar": c, **m} for sc, ms in d.fem["scenarios"].items()
                 for c, m in ms.items()]
        out["fem_levitation.csv"] = csv_text(list(frows[0]), [list(r.values()) for r in frows])
    return out


def figures(d: LevitationData, out_dir: Path) -> dict[str, Path]:
    out = {}
    for sc, res in d.runs.items():
        for path in levitation_figures(res, out_dir, prefix=sc,
                                       clearance=d.spec.catcher_clearance):
            out[Path(path).stem] = Path(path)
    return out


def _beside_seed(d: LevitationData) -> str:
    """The seed's sec 5.4 statements and what the runs give, clause by clause."""
    seed, spec, m = SEC_5_4_LEVITATION, d.spec, d.metrics
    clr = spec.catcher_clearance
    outside = [sc for sc, x in m.items() if not x["inside_clearance"]]
    here = [f"Here {len(m) - len(outside)} of {len(m)} scenarios stay inside the "
            f"{1e3 * clr:g} mm catcher clearance" + (f" ({', '.join(outside)} not)" if outside
                                                     else "")]
    if "doubled_radial_gains" in m:
        pk = m["doubled_radial_gains"]["peak_relative_displacement_m"]
        here.append(f"with doubled radial gains the peak is {1e3 * pk:.3g} mm (the seed: about "
                    f"{1e3 * seed['doubled_gains_orbit_m']:g} mm)")
    if "sensor_noise" in m:
        sn = m["sensor_noise"]
        v, t_sat = sn["peak_voltage_demand_v"], sn["saturation_time_s"]
        noise = (f"with {1e3 * spec.sensor_noise:g} mV noise (band-limited by the sensor, "
                 f"{1 / (2 * math.pi * spec.sensor_time_constant) / 1e3:.2g} kHz) the amplifier "
                 f"demand peaks at {v:.0f} V")
        if v > spec.voltage_limit:
            noise += (f", above the {spec.voltage_limit:g} V limit, and the amplifier is "
                      f"saturated for {t_sat:.3g} s of {d.duration_s:g} s, which the seed does "
                      "not report")
            if "nominal" in m:
                v0 = m["nominal"]["peak_voltage_demand_v"]
                noise += (f" (the nominal run without noise peaks at {v0:.0f} V, "
                          + ("within" if v0 <= spec.voltage_limit else "also above")
                          + " the limit)")
        else:
            noise += f", within the {spec.voltage_limit:g} V limit, as the seed reports"
        here.append(noise)
    return (f"The seed (sec 5.4) reports every relative orbit inside the "
            f"{1e3 * seed['catcher_clearance_m']:g} mm catcher clearance, about "
            f"{1e3 * seed['doubled_gains_orbit_m']:g} mm with doubled radial gains, and the "
            f"amplifier voltage below {seed['voltage_limit_v']:g} V with "
            f"{1e3 * seed['sensor_noise_v']:g} mV sensor noise. " + "; ".join(here) + ".")


def render(d: LevitationData, doc) -> None:
    spec, c = d.spec, d.candidate
    doc.p(f"Gains: {d.gains} (radial G_p {c.radial[0]:.4g}, G_d {c.radial[1]:.4g} s; "
          f"axial G_p {c.axial[0]:.4g}, G_d {c.axial[1]:.4g} s). Simulated "
          f"{d.duration_s:g} s per scenario at h = {spec.time_step:g} s. BHA: forward whirl "
          f"{1e3 * spec.bha_lateral_amplitude:g} mm at "
          f"{rad_s_to_rpm(spec.top_drive_speed):g} rpm, axial "
          f"{1e3 * spec.bha_axial_amplitude:g} mm at the roller-cone frequency; unbalance "
          f"{spec.eccentricity:g} m at {spec.spin_frequency_hz:.0f} Hz.")
    doc.table(["scenario", "peak rel. A [mm]", "B [mm]", "axial [um]", "peak i [A]",
               "peak v_PA demand [V]", "saturated [s]"],
              [[sc, f"{1e3 * r['peak_relative_displacement_a_m']:.4f}",
                f"{1e3 * r['peak_relative_displacement_b_m']:.4f}",
                f"{1e6 * r['peak_relative_displacement_axial_m']:.3f}",
                f"{r['peak_current_a']:.3f}", f"{r['peak_voltage_demand_v']:.1f}",
                f"{r['saturation_time_s']:.4f}"] for sc, r in d.metrics.items()])
    doc.p(_beside_seed(d))
    if d.fem:
        from ..amb.render import fem_levitation_paragraphs
        fem_levitation_paragraphs(doc, d.fem, d.metrics)
    for sc in d.runs:
        doc.figure(Path(f"{sc}_relative_orbits.png"),
                   f"{sc}: relative orbits at the radial bearings (seed Figs 5.50, 5.51)")


def summary(d: LevitationData) -> dict:
    return {"gains": d.gains, "radial": list(d.candidate.radial),
            "axial": list(d.candidate.axial), "duration_s": d.duration_s,
            "scenarios": dict(d.metrics), **({"fem_levitation": d.fem} if d.fem else {})}


def run(out_dir: Path, params: dict, quick: bool = False) -> dict:
    p = study_params(params, DEFAULTS, QUICK, quick=quick, source="levitation")
    d = compute(p)
    write_study(out_dir, TITLE, d, tables=tables, figures=figures, render=render)
    return summary(d)
