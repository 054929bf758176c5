"""The AMB section of the report (seed sec 2.3, 5.4, Table 5.7): the gains beside Table 5.7's
with why each moved (read from the gain NLP's active constraints and their multipliers), the
certificate, the levitation per scenario (saying which scenario reaches an actuator limit) and
the flexible rotor's figures. Every sentence is read from the
:class:`~dfwopt.amb.result.AMBResult` or chosen by a condition on it."""
from __future__ import annotations

import math
import re
from pathlib import Path

from dfwopt.core.document import Doc
from dfwopt.core.units import rad_s_to_rpm
from dfwopt.core.stage import embed_figure, result_of
from .figures import (campbell_figure, dynamic_stiffness_figure, levitation_figures,
                      mode_shape_figure, orbit_figure)

__all__ = ["render_section", "draw_figures", "flexible_figures", "gain_reasons",
           "actuator_limits", "summary_lines"]

#: the radial and the axial subsystems' axis names in the gain NLP's constraint names
_AXES = {"radial": ("xA", "yA", "xB", "yB"), "axial": ("z",)}


# ----------------------------------------------------------------------------- why the gains
def _constraint_phrase(name: str, c: dict, gain_range: float | None, noise: bool) -> str:
    """One active constraint of the gain NLP in words (:mod:`dfwopt.amb.gains`); ``noise``:
    the voltage constraints include the sensor noise's 3 sigma."""
    b = c["bound"]
    m = re.fullmatch(r"decay_rate_(radial|axial)(?:_at_(\d+)_rpm)?", name)
    if m:
        where = f" at {int(m[2]):,} rpm" if m[2] else " at the design speed"
        return f"the {b:g} 1/s decay-rate floor{where}"
    m = re.fullmatch(r"decay_rate_radial_gains_x([\d.]+)", name)
    if m:
        return f"stability with the radial gains x {m[1]}"
    m = re.fullmatch(r"(current|voltage|displacement|sensitivity)_(\w+)", name)
    if m:
        what, ax = m[1], m[2]
        return {"current": f"the {b:g} A coil-current limit ({ax}, design disturbances)",
                "voltage": f"the {b:g} V amplifier limit ({ax}, design disturbances"
                           + (" and 3 sigma sensor noise)" if noise else ")"),
                "displacement": f"the {b * 1e3:g} mm clearance ({ax})",
                "sensitivity": f"the sensitivity-peak limit {b:g} ({ax})"}[what]
    m = re.fullmatch(r"gain_range_(radial|axial)_(gp|gd)", name)
    if m:
        side = "upper" if c["sense"] == "<=" else "lower"
        g = "G_p" if m[2] == "gp" else "G_d"
        rng = f" (Table 5.7's {g} x {c['bound']:g})" if gain_range else ""
        return f"the search box's {side} end{rng}"
    return name


def _active(nlp: dict, axis: str) -> list[tuple[str, dict]]:
    """The gain NLP's binding constraints of one subsystem, largest multiplier first (the
    search box's ends, which carry none, first)."""
    own = _AXES[axis]
    out = [(n, c) for n, c in nlp.get("constraints", {}).items() if c.get("binding")
           and (n.startswith((f"decay_rate_{axis}", f"gain_range_{axis}_"))
                or n.rsplit("_", 1)[-1] in own)]
    return sorted(out, key=lambda nc: -abs(nc[1].get("multiplier", float("inf"))))


def _moved(ratio: float) -> str:
    if ratio > 1.005:
        return f"x {ratio:.3g} of Table 5.7's"
    if ratio < 0.995:
        return f"{ratio:.3g} x Table 5.7's"
    return "Table 5.7's"


def gain_reasons(res, axis: str) -> dict[str, str]:
    """``{"gp", "gd_s", "stiffness_n_per_m", "damping_n_s_per_m", "decay"}`` -> why the
    accepted gain set's value of ``axis`` differs from Table 5.7's: the NLP's objective against
    its active constraints (with their multipliers) for the gains; eq 5.2 (the negative
    position stiffness K_x, when it makes K move more than G_p) and eq 5.3 for K and C; the
    decay-rate check for the decay rate."""
    seed = next((c for c in res.candidates if c["name"] == "table_5_7"), None)
    acc = next((c for c in res.candidates if c["name"] == res.accepted), None)
    if seed is None or acc is None:
        return {}
    s, a = seed[axis], acc[axis]
    if res.accepted == "table_5_7":
        return {k: "Table 5.7's gains are the accepted candidate" for k in
                ("gp", "gd_s", "stiffness_n_per_m", "damping_n_s_per_m", "decay")}
    nlp, spec = res.nlp, res.spec
    obj = {"max_stiffness": "raising K and C (max_stiffness)",
           "min_displacement": "the least orbit (min_displacement)"}.get(
        nlp.get("objective"), nlp.get("objective", "the objective"))
    act = _active(nlp, axis)
    gr = getattr(spec, "gain_range", None)
    noise = getattr(spec, "sensor_noise", 0.0) > 0
    held = "; ".join(f"{_constraint_phrase(n, c, gr, noise)}"
                     + (f" (multiplier {abs(c['multiplier']):.3g})" if "multiplier" in c else "")
                     for n, c in act)
    src = " (the rigid-model NLP)" if res.accepted == "nlp_rigid_model" else ""
    why_g = (f"the gain NLP{src} {obj} until " + (f"its active {axis} constraints hold it: "
                                                  f"{held}" if act else
                                                  "its objective's optimum inside every "
                                                  "limit (no active constraint)"))
    rg, rd = a["gp"] / s["gp"], a["gd_s"] / s["gd_s"]
    rk = a["stiffness_n_per_m"] / s["stiffness_n_per_m"]
    rc = a["damping_n_s_per_m"] / s["damping_n_s_per_m"]
    why_k = f"eq 5.2 (K = G_p K_i K_PA K_s + K_x): G_p {_moved(rg)} gives K {_moved(rk)}"
    if spec is not None and (rk > 1.5 * rg or rk < rg / 1.5):
        kx = getattr(spec, axis).position_stiffness
        term = s["stiffness_n_per_m"] - kx          # Table 5.7's G_p K_i K_PA K_s
        why_k += (f": the negative K_x = {kx:.3g} N/m cancels {100 * -kx / term:.0f} % of "
                  f"Table 5.7's G_p term ({term:.3g} N/m), so K moves {rk / rg:.3g} times as "
                  "much as G_p")
    alpha = res.certificate.get("alpha_per_s", getattr(spec, "decay_rate", float("nan")))
    d_s, d_a = seed[f"decay_rate_{axis}_per_s"], acc[f"decay_rate_{axis}_per_s"]
    why_d = (f"both meet the {alpha:g} 1/s floor" if d_s >= alpha else
             f"Table 5.7's {d_s:.3g} 1/s misses the {alpha:g} 1/s floor; dfwopt's meets it")
    return {"gp": f"{_moved(rg)}: {why_g}",
            "gd_s": f"{_moved(rd)}: set with G_p by the same NLP",
            "stiffness_n_per_m": why_k,
            "damping_n_s_per_m": f"eq 5.3 (C = G_d K_i K_PA K_s): x {rc:.3g} with G_d",
            "decay": why_d}


# ----------------------------------------------------------------------------- actuator limits
def actuator_limits(verification: dict) -> list[str]:
    """One sentence per scenario that reaches the amplifier's voltage limit or the coil's
    current limit (read from the scenario's peaks against the limits of the record)."""
    v_lim, i_lim = verification.get("voltage_limit_v"), verification.get("current_limit_a")
    frac = verification.get("saturation_time_limit_fraction")
    out = []
    for sc, m in verification.get("scenarios", {}).items():
        hit = []
        if v_lim is not None and m["peak_voltage_v"] >= v_lim * (1 - 1e-9):
            t, T = m["saturation_time_s"], max(m["simulated_time_s"], 1e-300)
            hit.append(f"the amplifier's {v_lim:g} V limit (demand up to "
                       f"{m['peak_voltage_demand_v']:.3g} V), saturated {t * 1e3:.3g} ms, "
                       f"{100 * t / T:.2g} % of the {T:.3g} s run"
                       + (f" (allowed {100 * frac:g} %)" if frac is not None
                          and sc != "doubled_radial_gains" else
                          " (not limited in this robustness probe)"))
        if i_lim is not None and m["peak_current_a"] >= i_lim * (1 - 1e-9):
            hit.append(f"the {i_lim:g} A current limit")
        if hit:
            out.append(f"{sc} reaches " + " and ".join(hit))
    return out


def _limits_paragraph(v: dict) -> str:
    hits = actuator_limits(v)
    if hits:
        return "Actuator limits: " + "; ".join(hits) + "."
    if "voltage_limit_v" not in v:
        return ""
    return (f"No scenario reaches the amplifier's {v['voltage_limit_v']:g} V or the coil's "
            f"{v['current_limit_a']:g} A limit (peaks {v['peak_voltage_v']:.3g} V, "
            f"{v['peak_current_a']:.3g} A).")


# ----------------------------------------------------------------------------- figures
def flexible_figures(rdyn, doc: Doc, out_dir, prefix: str = "amb", figures=None) -> None:
    """The flexible rotor's part of the AMB section: dynamic stiffness beside eqs 5.2/5.3,
    the Campbell diagram, the mode shapes (:class:`~dfwopt.amb.rotordynamics.
    RotordynamicsResult`); ``figures`` (name -> PNG) are drawn ones to embed instead."""
    out_dir = Path(out_dir)
    figs = dict(figures or {}) or _flexible_pngs(rdyn, out_dir, prefix)
    d = rdyn.data
    doc.h("Flexible rotor in the loop: dynamic stiffness, Campbell diagram, mode shapes", 3)
    rows = []
    for c in rdyn.curves:
        sm = c.summary()
        rows.append([c.name, sm["static_stiffness_n_per_m"], sm["low_frequency_stiffness_n_per_m"],
                     sm["static_damping_n_s_per_m"], sm["low_frequency_damping_n_s_per_m"],
                     f"{100 * sm['damping_reduction_fraction']:.0f} %", sm["lag_time_s"] * 1e6,
                     sm.get("damping_at_notch_n_s_per_m", "-")])
    doc.table(["axis", "K eq 5.2 [N/m]", "k(1 Hz) [N/m]", "C eq 5.3 [N s/m]",
               "c(0) [N s/m]", "c below eq 5.3", "lags [us]", "c at the notch (1X) [N s/m]"],
              rows)
    red = {c.name: c.damping_reduction for c in rdyn.curves}
    doc.p("Eqs 5.2-5.3 are the PD law's static values. The loop's damping at low frequency is "
          "lower by G_p times the sum of the sensor, roll-off, amplifier/coil and notch lags: "
          + ", ".join(f"{100 * v:.0f} % {k}" for k, v in red.items())
          + "; at the notch frequency (1X) the controller has no output and the bearing is "
          "its negative stiffness K_x alone. The mode stability below uses the exact roots of "
          "the closed loop, not these coefficients.")
    embed_figure(doc, figs["dynamic_stiffness"], out_dir,
               "Dynamic stiffness Re H and damping Im H / w of the accepted gains, with eqs "
               "5.2-5.3 (dotted) and the notch (dashed)")
    if "campbell" in figs:
        embed_figure(doc, figs["campbell"], out_dir,
                   f"Campbell diagram of the closed loop ({d['campbell']['n_speeds_count']} "
                   f"speeds, forward solid, backward dashed, operating range shaded, 1X "
                   "crossings circled)")
    if "mode_shapes" in figs:
        embed_figure(doc, figs["mode_shapes"], out_dir, "Mode shapes (deflection along the "
                     "rotor, actuator and sensor stations dotted)")


def _flexible_pngs(rdyn, out_dir: Path, prefix: str = "amb") -> dict[str, Path]:
    figs = {"dynamic_stiffness": dynamic_stiffness_figure(
        rdyn.curves, out_dir / f"{prefix}_dynamic_stiffness.png")}
    an = rdyn.analysis
    if an is not None:
        figs["campbell"] = campbell_figure(an.campbell, out_dir / f"{prefix}_campbell.png",
                                           min_speed=an.min_speed, max_speed=an.max_speed,
                                           critical=an.critical)
    if rdyn.shapes:
        st = {k: v for k, v in rdyn.stations.items() if k.startswith(("actuator", "sensor"))}
        figs["mode_shapes"] = mode_shape_figure(
            rdyn.shapes, out_dir / f"{prefix}_mode_shapes.png", stations=st,
            title="Mode shapes at the critical speeds and the bending modes at the maximum "
                  "speed")
    return figs


def draw_figures(res, out_dir: Path) -> dict[str, Path]:
    """Every figure of the AMB section (name -> PNG): the seed's levitation set of the nominal
    scenario (or the first simulated) and the flexible rotor's."""
    out_dir = Path(out_dir)
    figs = {}
    clearance = res.verification["catcher_clearance_m"]
    if res.runs:
        figs["amb_orbits_all_scenarios"] = orbit_figure(
            res.runs, out_dir / "amb_orbits_all_scenarios.png", clearance=clearance)
    name = "nominal" if "nominal" in res.runs else next(iter(res.runs), None)
    if name is not None:
        for p in levitation_figures(res.runs[name], out_dir, prefix="amb",
                                    clearance=clearance, scenario=name):
            figs[p.stem] = p
    if res.rotordynamics is not None:
        figs |= {f"flexible_{k}": v for k, v in _flexible_pngs(res.rotordynamics,
                                                                out_dir).items()}
    return figs


# ----------------------------------------------------------------------------- the section
_CAPTIONS = {"relative_orbits": "Relative orbits of the rotor in its stator at bearings A and B "
                                "(seed Figs 5.50, 5.51), with the catcher clearance circle",
             "bha_orbits": "BHA (stator) orbits at A and B (seed Figs 5.52, 5.53)",
             "absolute_orbits": "Absolute rotor orbits at A and B",
             "axial_clearance": "Relative axial displacement against the catcher clearance "
                                "(seed Fig 5.55)",
             "controller_voltage": "Controller voltage per axis (seed Fig 5.56)",
             "coil_current": "Coil current per axis (seed Fig 5.57)",
             "amplifier_voltage": "Amplifier voltage per axis (seed Fig 5.58)",
             "actuator_force": "Actuator force per axis (seed Fig 5.59)"}


def _caption(name: str, scenario: str, clearance: float, scenarios: list[str]) -> str:
    """A levitation figure's caption: what it shows and of which scenario (the figures of the
    record, named ``amb_<kind>``)."""
    kind = name.removeprefix("amb_")
    if kind == "orbits_all_scenarios":
        return (f"Relative orbits of the {len(scenarios)} scenarios ({', '.join(scenarios)}) "
                f"at bearings A and B: to the {clearance * 1e3:.3g} mm catcher clearance circle "
                "(top) and zoomed (bottom)")
    text = _CAPTIONS.get(kind, kind.replace("_", " "))
    if kind in ("relative_orbits", "axial_clearance"):
        text += f" ({clearance * 1e3:.3g} mm)"
    return text + (f"; scenario {scenario}" if scenario else "")


def _gains_table(doc: Doc, res) -> None:
    seed = next((c for c in res.candidates if c["name"] == "table_5_7"), None)
    acc = next((c for c in res.candidates if c["name"] == res.accepted), None)
    rows = []
    for ax in ("radial", "axial"):
        why = gain_reasons(res, ax)
        for key, label in (("gp", "G_p"), ("gd_s", "G_d [s]"),
                           ("stiffness_n_per_m", "K_AMB [N/m] (5.2)"),
                           ("damping_n_s_per_m", "C_AMB [N s/m] (5.3)")):
            rows.append([f"{ax} {label}", seed[ax][key] if seed else "-",
                         acc[ax][key] if acc else "-", why.get(key, "-")])
        rows.append([f"{ax} decay rate [1/s]", seed[f"decay_rate_{ax}_per_s"] if seed
                     else "-", acc[f"decay_rate_{ax}_per_s"] if acc else "-",
                     why.get("decay", "-")])
    if seed:
        k_r, k_a = seed["radial"]["stiffness_n_per_m"], seed["axial"]["stiffness_n_per_m"]
        same = abs(k_r / 6.23e5 - 1) < 0.01 and abs(k_a / 5.8e7 - 1) < 0.01
        rows.append(["seed's quoted K_AMB radial / axial [N/m]", "6.23e5 / 5.8e7 (sec 5.5)",
                     f"eq 5.2 on Table 5.7: {k_r:.3g} / {k_a:.3g}",
                     "eq 5.2 reproduces the quoted values to 1 %" if same else
                     "eq 5.2 differs from the quoted values by more than 1 %"])
    failing = sorted({c["name"] for c in seed["verdict"]["checks"] if not c["passed"]}) \
        if seed else []
    rows.append(["verified", bool(seed and seed["verdict"]["passed"]),
                 bool(acc and acc["verdict"]["passed"]),
                 ("Table 5.7's fails " + ", ".join(failing)) if failing else "-"])
    doc.table(["quantity", "seed (Table 5.7)", f"dfwopt ({res.accepted or 'none accepted'})",
               "why"], rows)


def _certificate_paragraph(res) -> str:
    c = res.certificate
    return (f"Stability certificate: Lyapunov LMI A^T P + P A + 2 alpha P < 0, P > 0, solved "
            f"with cvxpy + Clarabel for the radial (with gyroscopics) and axial subsystems, "
            f"certified decay rates radial {c['certified_alpha_radial_per_s']:.3g} 1/s and "
            f"axial {c['certified_alpha_axial_per_s']:.3g} 1/s (the design's alpha is "
            f"{c['alpha_per_s']:.3g} 1/s"
            + ("; the bending modes, with only their structural damping, decay slower and are "
               "certified at their own rate" if "radial_bending_per_s" in c else "")
            + f"), margin {c['margin_per_s']:.3g} 1/s. "
            f"It covers {c.get('coverage', 'the loop at the design speed')}. "
            f"Sensitivity peaks: radial {res.sensitivity['peak_radial']:.3g} (ISO 14839-3 "
            f"zone {res.sensitivity['iso_14839_zone_radial']}), axial "
            f"{res.sensitivity['peak_axial']:.3g} (zone "
            f"{res.sensitivity['iso_14839_zone_axial']}).")


def _levitation_table(doc: Doc, v: dict) -> None:
    lim = {s.split(" reaches ")[0]: s.split(" reaches ", 1)[1] for s in actuator_limits(v)}
    doc.table(["scenario", "peak orbit A [mm]", "peak orbit B [mm]", "peak axial [mm]",
               "peak current [A]", "peak amplifier voltage [V]", "saturated [s]",
               "actuator limit reached"],
              [[sc, m["peak_relative_displacement_a_m"] * 1e3,
                m["peak_relative_displacement_b_m"] * 1e3,
                m["peak_relative_displacement_axial_m"] * 1e3, m["peak_current_a"],
                m["peak_voltage_v"], m["saturation_time_s"], lim.get(sc, "none")]
               for sc, m in v["scenarios"].items()])


def _pct(x: float, ref: float) -> str:
    """``x`` against ``ref`` as a signed percentage ("+12.3 %"), "n/a" without a reference."""
    if not (ref > 0 and math.isfinite(ref) and math.isfinite(x)):
        return "n/a"
    return f"{100.0 * (x / ref - 1.0):+.3g} %"


def fem_levitation_paragraphs(doc: Doc, fl: dict, lumped: dict) -> None:
    """The accepted gains' scenarios on the rotor inside the FEM BHA
    (:func:`dfwopt.amb.coupled.fem_levitation`) beside the lumped-motion verification
    ``lumped`` (``verification["scenarios"]``)."""
    st, clr = fl["stations_m"], fl["catcher_clearance_m"]
    doc.p(f"The same scenarios on the rotor inside the {fl['model']} (docs/theory/coupled.md): "
          f"its centre of mass {fl['module_depth_m']:g} m above the bit, bearing A at "
          f"{st['a']:.3g} m and B at {st['b']:.3g} m, the bearing forces acting on the collar "
          f"too; {fl['simulated_time_s']:.3g} s of roller-cone drilling at "
          f"{rad_s_to_rpm(fl['top_drive_speed_rad_per_s']):.0f} rpm and k_c "
          f"{fl['formation_stiffness_n_per_m'] / 1e6:.3g} MN/m (FEM step "
          f"{fl['fem_step_s'] * 1e3:.3g} ms, the loops' sub-step {fl['rotor_step_s'] * 1e6:.3g}"
          f" us; the collar's largest lateral excursion {fl['bha_max_lateral_m'] * 1e3:.3g} mm). "
          "The rigid collar puts both bearings on the collar's translation at the rotor's "
          "centre of mass: its difference from the FEM collar is what the collar's tilt and "
          "bending add.")
    rows = []
    for sc, m in fl["scenarios"].items():
        lm = lumped.get(sc, {})
        f, r = m["fem_collar"], m["rigid_collar"]
        rows.append([sc, lm.get("peak_relative_displacement_a_m", math.nan) * 1e3,
                     lm.get("peak_relative_displacement_b_m", math.nan) * 1e3,
                     r["peak_relative_displacement_a_m"] * 1e3,
                     r["peak_relative_displacement_b_m"] * 1e3,
                     f["peak_relative_displacement_a_m"] * 1e3,
                     f["peak_relative_displacement_b_m"] * 1e3,
                     "yes" if f["inside_clearance"] else
                     ("touchdown" if f["touchdown"] else "no")])
    doc.table(["scenario", "lumped motion A [mm]", "B [mm]", "FEM, rigid collar A [mm]",
               "B [mm]", "FEM collar A [mm]", "B [mm]", "FEM inside clearance"], rows)
    added = {sc: (_pct(m["fem_collar"]["peak_relative_displacement_a_m"],
                       m["rigid_collar"]["peak_relative_displacement_a_m"]),
                  _pct(m["fem_collar"]["peak_relative_displacement_b_m"],
                       m["rigid_collar"]["peak_relative_displacement_b_m"]))
             for sc, m in fl["scenarios"].items()}
    inside = [sc for sc, m in fl["scenarios"].items() if m["fem_collar"]["inside_clearance"]]
    doc.p("The collar's tilt and bending change the peak relative orbit by "
          + "; ".join(f"{a} at A and {b} at B ({sc})" for sc, (a, b) in added.items())
          + f". On the FEM collar {len(inside)} of {len(fl['scenarios'])} scenarios stay "
          f"inside the {clr * 1e3:.3g} mm catcher clearance"
          + (f" ({', '.join(sorted(set(fl['scenarios']) - set(inside)))} not)"
             if len(inside) < len(fl["scenarios"]) else "") + "; this FEM view is reported "
          "beside the verdict, which rests on the lumped-motion scenarios above.")


def summary_lines(outcome) -> list[tuple[str, str]]:
    """The AMB stage's lines of the report's summary (:func:`dfwopt.report.stage_summary`):
    how sure, from the certificate (the certified decay rates against the design's alpha) and
    the levitation (the peak orbit against the catcher clearance, the actuator limits
    reached); nothing when no gain set was accepted (the generic nearest miss stands)."""
    res = result_of(outcome)
    if res.accepted is None:
        return []
    c, v = res.certificate, res.verification
    r, a, alpha = (c["certified_alpha_radial_per_s"], c["certified_alpha_axial_per_s"],
                   c["alpha_per_s"])
    slow = c.get("radial_bending_per_s", alpha) < alpha
    peak, clr = v["peak_relative_displacement_m"], v["catcher_clearance_m"]
    hits = actuator_limits(v)
    return [("how sure",
             f"the LMI certifies decay rates of {r:.3g} 1/s radial and {a:.3g} 1/s axial "
             f"(the design's alpha {alpha:.3g} 1/s"
             + ("; the radial bending modes at their own, slower rate" if slow else "")
             + f"), each LMI feasible with {c['margin_per_s']:.2g} 1/s to spare; over "
             f"{len(v['scenarios'])} scenarios the rotor's peak orbit is {peak * 1e3:.3g} mm, "
             f"{100 * peak / clr:.3g} % of the {clr * 1e3:.3g} mm catcher clearance; "
             + (f"{len(hits)} scenario(s) reach an actuator limit ("
                + ", ".join(h.split(' reaches ')[0] for h in hits) + ")" if hits else
                "no scenario reaches an actuator limit") + ".")]


def render_section(doc: Doc, outcome, out_dir: Path) -> None:
    """The AMB section from its record (:class:`~dfwopt.amb.result.AMBResult`, or the stage's
    outcome holding it): seed vs dfwopt gains with why, certificate, ISO zone, verification per
    scenario and the actuator limits reached, the seed's figure set for the nominal scenario,
    the flexible rotor's figures."""
    res = result_of(outcome)
    doc.h("AMB: five-axis levitation loop (seed sec 2.3, 5.4, Table 5.7)")
    _gains_table(doc, res)
    if res.accepted is None:
        doc.p("No gain set passed verification: " + "; ".join(
            f"{v.candidate}: {v.reason}" for v in res.verdicts))
        return
    doc.p(_certificate_paragraph(res))
    seed = next((c for c in res.candidates if c["name"] == "table_5_7"), None)
    if seed and not seed["verdict"]["passed"]:
        doc.p("Table 5.7's gains are rejected here: " + seed["verdict"]["reason"][:400])
    v = res.verification
    _levitation_table(doc, v)
    doc.p(f"Catcher clearance {v['catcher_clearance_m'] * 1e3:.2f} mm; BHA motion: "
          f"{v['bha_motion']}; {v['simulated_time_s']:.3g} s per scenario at a "
          f"{v['time_step_s']:.2g} s step. " + _limits_paragraph(v))
    if res.fem_levitation:
        fem_levitation_paragraphs(doc, res.fem_levitation, v["scenarios"])
    figs = dict(res.figures) or draw_figures(res, out_dir)
    shown = "nominal" if "nominal" in res.runs else next(iter(res.runs), "")
    for name, p in figs.items():
        if not name.startswith("flexible_"):
            embed_figure(doc, p, out_dir, _caption(name, shown, v["catcher_clearance_m"],
                                                   list(res.runs)))
    if res.rotordynamics is not None:
        flexible_figures(res.rotordynamics, doc, out_dir,
                         figures={k[len("flexible_"):]: p for k, p in figs.items()
                                  if k.startswith("flexible_")})
