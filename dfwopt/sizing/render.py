"""The sizing section of the report (called by :mod:`dfwopt.report` and the sizing study): every
number is read from the :class:`~dfwopt.sizing.result.SizingResult` and every "why" is chosen by
a condition on it (a constraint is said to bind only when the NLP's report marks it binding);
the seed's Table 5.6 stands beside dfwopt's design (seed sec 2.2, 5.3).

Masses: the sizing's rotor masses (eq 2.3's tube, Table 5.6's "flywheel mass") are the tube's
alone; the rotordynamic model (docs/theory/rotor.md) and every FEM bending frequency include the
parts of ``[sizing.rotor]``. The section says which a number is.
"""
from __future__ import annotations

import math
from pathlib import Path

from dfwopt.core.document import Doc
from dfwopt.core.recording import save_figure, subplots
from dfwopt.core.seed import SEED_TABLE_5_6
from dfwopt.core.stage import embed_figure, result_of
from dfwopt.core.units import FT, IN, rad_s_to_rpm, rpm_to_rad_s
from dfwopt.models import flywheel as fw

__all__ = ["render_section", "sizing_figures", "seed_rotor_energy", "table_5_6_rows",
           "rotordynamic_paragraph"]


def seed_rotor_energy() -> float:
    """Usable energy [J] of the seed's Table 5.6 rotor (eq 2.3): its 132 kg on its 4.9/6.9 in
    section (J_p = m (r_o^2 + r_i^2)/2), between 30,000 and 10,000 rpm."""
    s = SEED_TABLE_5_6
    ri, ro = s["flywheel_id_in"] * IN / 2, s["flywheel_od_in"] * IN / 2
    jp = s["flywheel_mass_kg"] * fw.polar_inertia(ri, ro, 1.0, 1.0) / fw.mass(ri, ro, 1.0, 1.0)
    return fw.stored_energy(jp, rpm_to_rad_s(s["max_speed_rpm"]),
                            rpm_to_rad_s(s["min_speed_rpm"]))


# ----------------------------------------------------------------------------- figures
def sizing_figures(record, out_dir: Path) -> dict[str, Path]:
    """Stress distribution across the rotor wall (eq 2.2 and the radial stress at w_max), and
    the discharge speed history when the record has one.

    Parameters
    ----------
    record : SizingResult or StageOutcome
        The sizing record (an outcome's ``data["discharge"]`` is used when the record has no
        discharge).
    out_dir : Path
        Where the PNGs go.

    Returns
    -------
    dict
        ``"stress"`` (and ``"discharge"``) -> PNG path.
    """
    res = result_of(record)
    f = res.flywheel
    r, s_t, s_r = f.stress_profile()
    fig, ax = subplots(figsize=(6, 3.6), layout="constrained")
    ax.plot(r / IN, s_t / 1e6, label=r"hoop $\sigma_\theta$ (eq 2.2)")
    ax.plot(r / IN, s_r / 1e6, label=r"radial $\sigma_r$")
    ax.axhline(f.hoop_allowable / 1e6, ls="--", c="k", lw=0.8, label="hoop allowable")
    ax.set_xlabel("radius [in]")
    ax.set_ylabel("stress at $\\omega_{max}$ [MPa]")
    ax.set_title(f"Rotor stresses at {rad_s_to_rpm(f.max_speed):,.0f} rpm")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    figs = {"stress": save_figure(fig, Path(out_dir) / "stress_distribution.png")}
    dis = getattr(res, "discharge", None)
    if dis is None:
        dis = getattr(record, "data", {}).get("discharge")
    if dis is not None:
        fig, ax = subplots(figsize=(6, 3.2), layout="constrained")
        ax.plot(dis.t / 3600, rad_s_to_rpm(dis.speed))
        ax.set_xlabel("time [h]")
        ax.set_ylabel("spin speed [rpm]")
        ax.set_title("Discharge verification under the tool's power draw"
                     + (f" (each of {res.modules} modules)" if res.modules > 1 else ""))
        ax.grid(alpha=0.3)
        figs["discharge"] = save_figure(fig, Path(out_dir) / "discharge.png")
    return figs


# ----------------------------------------------------------------------------- the section
def render_section(doc: Doc, outcome, out_dir: Path, problem=None) -> None:
    """The sizing section: the NLP's outcome, Table 5.6 beside dfwopt's design, the rotor (one
    module), the rotordynamic constraint and the modules, the constraints (one module), the
    figures.

    Parameters
    ----------
    doc : Doc
        The report being written.
    outcome : StageOutcome or SizingResult
        The sizing stage's outcome (or its record).
    out_dir : Path
        Where the figures are (drawn there if the record has none).
    problem : Problem, optional
        For a record made without the stage (no ``spec``/``notes`` in it).
    """
    res = result_of(outcome)
    spec = res.spec if res.spec is not None else getattr(problem, "sizing", None)
    notes = res.notes or (problem.meta.notes if problem is not None else "")
    n = res.modules
    doc.h("Sizing: containers and rotor (CasADi NLP, seed sec 2.2)")
    doc.p(f"Objective: minimise rotor {res.objective}. IPOPT: {res.solver_status} in "
          f"{res.iterations} iterations. Binding constraints: {', '.join(res.binding) or 'none'}.")
    if spec is not None:
        doc.h("Seed vs dfwopt (Table 5.6)", 3)
        doc.table(["quantity", "seed (Table 5.6)", "dfwopt", "difference", "why"],
                  table_5_6_rows(spec, res))
    if notes:
        doc.p("Assumptions: " + notes)
    doc.h("Rotor" + (f" (each of the {n} modules)" if n > 1 else ""), 3)
    doc.table(["quantity", "value"], _rotor_rows(res))
    para = rotordynamic_paragraph(res)
    if para:
        _rotordynamic_sizing(doc, res, para)
    doc.h("Constraints" + (f" (of one module: each of the {n} stores 1/{n} of the energy "
                           "in its own containers)" if n > 1 else ""), 3)
    doc.table(["constraint", "value", "sense", "bound", "unit", "multiplier", "binding"],
              [[c.name + (" (per module)" if n > 1 and c.name == "energy" else ""), c.value,
                c.sense, c.bound, c.unit, c.multiplier, c.binding] for c in res.constraints])
    figs = dict(res.figures) or sizing_figures(outcome, out_dir)
    embed_figure(doc, figs["stress"], out_dir,
            "Hoop and radial stress across the rotor wall at maximum speed")
    if "discharge" in figs:
        embed_figure(doc, figs["discharge"], out_dir,
                "Discharge from w_max to w_min (time-domain verification)")


def _rotor_rows(res) -> list[list]:
    f, parts = res.flywheel, res.parts_mass
    rows = [["material", f"{f.material.name} ({f.material.source})"],
            ["density [kg/m^3]", f.material.density],
            ["tube mass [kg] (the sizing's, eq 2.3)", f.mass]]
    if parts > 0:
        rows.append(["parts [kg] ([sizing.rotor]; in the rotordynamic model, not in the "
                     "sizing's masses)", parts])
        rows.append(["tube with its parts [kg] (the FEM rotor)", f.mass + parts])
    rows += [["polar inertia J_p [kg m^2] (tube)", f.polar_inertia],
             ["transverse inertia J_t [kg m^2] (tube)", f.transverse_inertia],
             ["usable energy [kWh]", f.energy / 3.6e6],
             ["min spin speed [rpm]", rad_s_to_rpm(f.min_speed)],
             ["peak hoop stress [MPa] (at r_i)", f.peak_hoop_stress() / 1e6],
             ["hoop allowable [MPa]", f.hoop_allowable / 1e6],
             ["peak radial stress [MPa] (at sqrt(r_i r_o))", f.peak_radial_stress() / 1e6],
             ["fatigue FOS (ASME elliptic, eq 2.4)", f.fatigue_fos],
             ["required FOS", f.fos_required]]
    return rows


def _calibration_sentence(rd: dict) -> str:
    """What the NLP held of the bending frequency and how far the FEM is from it."""
    est, fem = rd["first_bending_frequency_uncalibrated_hz"], rd["first_bending_frequency_fem_hz"]
    ratio = rd.get("fem_to_estimate_ratio", fem / est)
    err = 100 * (1 / ratio - 1)
    side = "below" if err < 0 else "above"
    s = (f"Bending frequency: FEM (the tube with its parts) {fem:,.0f} Hz; the NLP's estimate "
         f"at this design {est:,.0f} Hz, {abs(err):.1f} % {side} the FEM (FEM / estimate "
         f"{ratio:.3f}). ")
    cal = rd["calibration_ratio"]
    if cal == 1.0:
        met = "met" if (fem >= rd["bound_hz"]) == (rd["sense"] == ">=") else "missed"
        return s + (f"The NLP held the estimate uncalibrated (calibration 1): the first FEM "
                    f"{met} the {rd['bound_hz']:,.0f} Hz bound, so it was not re-solved.")
    return s + (f"The NLP held the estimate times {cal:.4f} (the FEM / estimate ratio of its "
                f"previous solution), re-solved until the FEM met the {rd['bound_hz']:,.0f} Hz "
                "bound.")


def rotordynamic_paragraph(res) -> str:
    """The rotordynamic constraint's paragraph: regime, module counts tried, the modules
    (tube masses, and with their parts), the bending frequencies; ``""`` without the
    constraint."""
    rd = getattr(res, "rotordynamics", None) or {}
    if rd.get("regime", "none") == "none":
        return ""
    f, n, parts = res.flywheel, res.modules, res.parts_mass
    above = rd["sense"] == ">="
    where, spin = ("above", "maximum") if above else ("below", "minimum")
    ref_hz = rd["max_spin_frequency_hz"] if above else f.min_speed / (2 * math.pi)
    tried = "; ".join(f"{t['n_modules']} module(s): " + ("feasible" if t["feasible"] else
                                                         t.get("reason", "infeasible"))
                      for t in rd["module_trials"])
    with_parts = (f" (the tube alone; {f.mass + parts:.1f} kg with its {parts:.2f} kg of "
                  "parts)" if parts > 0 else "")
    return (f"Regime {rd['regime']}: the first free-free bending frequency must lie {where} "
            f"{rd['bound_hz']:,.0f} Hz (the {ref_hz:,.0f} Hz {spin} spin frequency and a "
            f"{100 * rd['margin_ratio']:.0f} % margin). Module counts tried: {tried}. The "
            f"design has {n} identical module(s) of {f.length:.3f} m and {f.mass:.1f} kg"
            f"{with_parts}, {n * f.length:.3f} m and {n * f.mass:.1f} kg of tube in all, "
            f"{res.total_energy / 3.6e6:.3f} kWh. " + _calibration_sentence(rd))


def _rotordynamic_sizing(doc: Doc, res, paragraph: str) -> None:
    """What the rotordynamic constraint did to the design: the module count and why, the
    bending frequencies (estimate, FEM) and the seed's single rotor beside dfwopt's."""
    rd, f, n, parts = res.rotordynamics, res.flywheel, res.modules, res.parts_mass
    doc.h("Rotordynamic constraint and modules (docs/theory/rotor.md)", 3)
    doc.p(paragraph)
    fem = rd["first_bending_frequency_fem_hz"]
    met = fem >= rd["bound_hz"] * (1 - 1e-6) if rd["sense"] == ">=" else \
        fem <= rd["bound_hz"] * (1 + 1e-6)
    rows = [["dfwopt module" if n > 1 else "dfwopt rotor", f.length, f.mass, fem,
             100 * (fem / rd["max_spin_frequency_hz"] - 1), met]]
    names = {"seed_table_5_6": "seed's rotor (Table 5.6)",
             "one_rotor_unconstrained": "dfwopt's single rotor without the constraint"}
    for k, v in rd.get("single_rotor", {}).items():
        rows.append([names.get(k, k), v["length_m"], v["mass_kg"],
                     v["first_bending_frequency_hz"], 100 * v["margin_ratio"],
                     v["meets_requirement"]])
    doc.table(["rotor", "length [m]", "tube mass [kg]", "first bending (FEM, free-free) [Hz]",
               "margin over max spin [%]", "meets the requirement"], rows)
    if parts > 0:
        doc.p(f"The masses are the tubes' (the sizing's); every bending frequency is the FEM's "
              f"of the tube with the {parts:.2f} kg of parts of [sizing.rotor] at their "
              "stations.")


# ----------------------------------------------------------------------------- Table 5.6
def _pct(value, seed) -> str:
    return f"{(value - seed) / seed * 100:+.1f} %"


class _Why:
    """The "why" cells of Table 5.6 for one result (:func:`table_5_6_rows`)."""

    def __init__(self, spec, res):
        self.env, self.fl, self.res = spec.envelope, spec.flywheel, res
        self.con = {c.name: c for c in res.constraints}
        self.s = SEED_TABLE_5_6
        f, s = res.flywheel, self.s
        self.n = getattr(res, "modules", 1)
        self.e_seed, self.e = seed_rotor_energy(), self.n * f.energy   # all modules together
        self.same_section = (abs(2 * f.inner_radius / IN - s["flywheel_id_in"]) < 5e-3
                             and abs(2 * f.outer_radius / IN - s["flywheel_od_in"]) < 5e-3)
        self.same_speeds = (abs(rad_s_to_rpm(f.max_speed) - s["max_speed_rpm"]) < 0.5
                            and abs(rad_s_to_rpm(f.min_speed) - s["min_speed_rpm"]) < 0.5)

    def binds(self, name) -> bool:      # a constraint this problem does not have does not bind
        return name in self.con and self.con[name].binding

    def free(self, name, scale=1.0, unit="") -> str:
        return f"{name} does not bind ({self.con[name].slack / scale:.3g}{unit} to spare)"

    def gaps(self) -> tuple[str, str]:
        env = self.env
        why_id = (f"inner container OD + 2 x {env.inner_gap / IN:g} in radial gap (inner_gap "
                  "binds)" if self.binds("inner_gap") else self.free("inner_gap", IN, " in"))
        why_od = (f"outer container ID - 2 x {env.outer_gap / IN:g} in radial gap (outer_gap "
                  "binds)" if self.binds("outer_gap") else self.free("outer_gap", IN, " in"))
        return why_id, why_od

    def length(self) -> str:
        s, f = self.s, self.res.flywheel
        why = []
        if self.binds("energy"):
            why.append(f"the length that stores exactly {self.fl.energy / 3.6e6:g} kWh (energy "
                       f"binds) at {f.material.density:g} kg/m^3")
        if self.binds("length"):
            why.append(f"the {self.env.max_length / FT:g} ft cap (length binds)")
        if self.binds("bending_frequency"):
            why.append("the first bending mode's margin to the spin speed "
                       "(bending_frequency binds)")
        if self.same_section:
            rho_seed = s["flywheel_mass_kg"] / fw.mass(s["flywheel_id_in"] * IN / 2,
                                                       s["flywheel_od_in"] * IN / 2,
                                                       s["flywheel_length_ft"] * FT, 1.0)
            why.append(f"the table's {s['flywheel_mass_kg']:g} kg in "
                       f"{s['flywheel_length_ft']:g} ft of the same section imply "
                       f"{rho_seed:,.0f} kg/m^3")
        head = f"{self.n} x {f.length / FT:.3g} ft: " if self.n > 1 else ""
        return head + ("; ".join(why) or "no length limit binds (energy, length, "
                                          "bending_frequency)")

    def speed(self) -> str:
        why = [t for n, t in (("speed", f"the {rad_s_to_rpm(self.fl.max_speed):,.0f} rpm cap "
                                        "(speed binds)"),
                              ("hoop_stress", "hoop stress at the allowable (hoop_stress "
                                              "binds)"),
                              ("fatigue", f"fatigue FOS at the required {self.fl.fos:g} "
                                          "(fatigue binds)")) if self.binds(n)]
        return "; ".join(why) or "no speed limit binds (speed, hoop_stress, fatigue)"

    def mass(self) -> str:
        s, f, e, e_seed = self.s, self.res.flywheel, self.e, self.e_seed
        if self.same_section and self.same_speeds:
            why = (f"same section and speeds as the table's rotor, so the mass scales with the "
                   f"energy: the table's {s['flywheel_mass_kg']:g} kg store "
                   f"{e_seed / 3.6e6:.3f} kWh (eq 2.3), this design {e / 3.6e6:.3f} kWh "
                   f"(x {e / e_seed:.3f})")
        else:
            why = (f"another section or speed range than the table's: m = 2 J_p/(r_o^2 + "
                   f"r_i^2) with J_p = {f.polar_inertia:.4g} kg m^2"
                   + (" set by the energy (energy binds)" if self.binds("energy") else ""))
        parts = self.res.parts_mass
        return ((f"{self.n} x {f.mass:.4g} kg: " if self.n > 1 else "") + why
                + (f"; the tube alone (the rotordynamic model adds {parts:.2f} kg of parts "
                   "a module)" if parts > 0 else ""))

    def energy(self) -> str:
        s, fl = self.s, self.fl
        if self.binds("energy"):
            return (f"the requirement, met exactly (energy binds); the seed's: its table rotor "
                    f"by eq 2.3 ({s['flywheel_mass_kg']:g} kg on {s['flywheel_id_in']:g}/"
                    f"{s['flywheel_od_in']:g} in, {s['max_speed_rpm']:,.0f} -> "
                    f"{s['min_speed_rpm']:,.0f} rpm)")
        return (f"{(self.e / fl.energy - 1) * 100:.3g} % above the {fl.energy / 3.6e6:g} kWh "
                "requirement (energy does not bind)")

    def walls(self, ic_od: float) -> tuple[str, str]:
        env, s = self.env, self.s
        wall = (f"eq 2.1 at {env.max_pressure / 1e6:.4g} MPa, allowable "
                f"{env.vessel_allowable_stress / 1e6:.4g} MPa")
        why_oid = f"{wall} (outer_wall binds)" if self.binds("outer_wall") else \
            self.free("outer_wall", IN, " in")
        why_iod = f"{wall} (inner_wall binds)" if self.binds("inner_wall") else \
            self.free("inner_wall", IN, " in")
        if s["inner_container_od_in"] != round(ic_od, 6) and \
                s["inner_container_od_in"] <= ic_od < s["inner_container_od_in"] + 0.1:
            why_iod += f"; the seed truncates {ic_od:.4g} to {s['inner_container_od_in']:g}"
        return why_oid, why_iod


def table_5_6_rows(spec, res) -> list[list]:
    """The seed-vs-dfwopt rows of Table 5.6: quantity, seed, dfwopt, difference, why.

    Each "why" is chosen by the result: a constraint is said to bind ("(name binds)") only when
    the NLP's report marks it binding, and "name does not bind" only when it does not; every
    number in it is computed (the seed rotor's energy by eq 2.3 from its table entries).
    ``spec`` is the ``[sizing]`` section asked for (or a Problem holding it).
    """
    spec = getattr(spec, "sizing", spec)
    w = _Why(spec, res)
    f, oc, ic, s, n = res.flywheel, res.outer_container, res.inner_container, w.s, w.n
    ic_od = ic.outer_diameter / IN
    why_id, why_od = w.gaps()
    why_oid, why_iod = w.walls(ic_od)
    rows = [  # quantity, seed, dfwopt, why
        ["flywheel ID [in]", s["flywheel_id_in"], 2 * f.inner_radius / IN, why_id],
        ["flywheel OD [in]", s["flywheel_od_in"], 2 * f.outer_radius / IN, why_od],
        ["rotors", 1, n,
         (f"the rotordynamic constraint: one rotor of this section cannot keep its first bending "
          f"mode clear of the spin range, {n} identical modules of 1/{n} of the energy "
          "can" if n > 1 else "one rotor meets every constraint")],
        ["flywheel length [ft]" + (", all rotors" if n > 1 else ""), s["flywheel_length_ft"],
         n * f.length / FT, w.length()],
        ["max spin speed [rpm]", s["max_speed_rpm"], rad_s_to_rpm(f.max_speed), w.speed()],
        ["flywheel mass [kg]" + (", all rotors" if n > 1 else ""), s["flywheel_mass_kg"],
         n * f.mass, w.mass()],
        ["usable energy [kWh]", w.e_seed / 3.6e6, w.e / 3.6e6, w.energy()],
        ["unbalance eccentricity [m]", s["unbalance_eccentricity_m"], f.unbalance_eccentricity,
         "problem input"],
        ["outer container OD [in]", s["outer_container_od_in"], oc.outer_diameter / IN,
         "BHA OD (problem input)"],
        ["outer container ID [in]", s["outer_container_id_in"], oc.inner_diameter / IN, why_oid],
        ["inner container OD [in]", s["inner_container_od_in"], ic_od, why_iod],
        ["inner container ID [in]", s["inner_container_id_in"], ic.inner_diameter / IN,
         "mud bore (problem input)"],
    ]
    return [[q, seed, v, _pct(v, seed), why] for q, seed, v, why in rows]
