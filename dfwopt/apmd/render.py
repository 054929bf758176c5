"""The APMD section of the report (called by :mod:`dfwopt.report` and the apmd study): every
number is read from the :class:`~dfwopt.apmd.result.APMDResult` and every verdict and every
scenario named is chosen by a condition on it (the scenarios are the result's, in the order
they ran); the figures are the ones the stage drew (:mod:`dfwopt.apmd.figures`)."""
from __future__ import annotations

import math

from dfwopt.core.stage import embed_figure, result_of
from dfwopt.core.units import rad_s_to_rpm
from .figures import draw_figures

__all__ = ["render_section", "summary_lines", "draw_figures", "seed_explanation",
           "startup_explanation", "worst_check", "fem_comparison"]

#: a module whose natural frequency is this many times the bounce frequency (or more) rides
#: with the BHA like unsprung mass; this many times less and it is isolated from it
_RIGID_FACTOR = 3.0


def _stability(a: float, margin: float) -> str:
    if a > 0:
        return "unstable"
    return "stable" if a <= -margin else f"stable, short of the margin -{margin:g} 1/s"


def _simulated(res, name, label, model=None):
    """A candidate's metrics under a scenario on ``model`` (default: the deciding model's)."""
    return res.simulated(name, label, model)


def worst_check(verdict) -> str:
    """The check of ``verdict`` nearest its limit or furthest past it (value over limit; a
    zero limit counts as passed at zero and as furthest past it otherwise), ``"metric
    [scenario] = value (limit L)"``; the verdict's reason when it has no check."""
    def ratio(c):
        if not math.isfinite(c.value):
            return math.inf
        if c.sense != "<=":
            return c.limit / c.value if c.value > 0 else math.inf
        if c.limit > 0:
            return c.value / c.limit
        return 0.0 if c.value <= c.limit else math.inf
    if not verdict.checks:
        return verdict.reason
    c = max(verdict.checks, key=ratio)
    return (f"{c.name.split(' @')[0]} [{c.scenario}] = {c.value:.3g} (limit {c.limit:.3g})"
            + (" diverged" if verdict.diverged else ""))


def _peak_amplitude(res, name, model):
    """The largest axial velocity amplitude [m/s] of a candidate over its required scenarios
    on ``model`` (None: none simulated)."""
    a = [m["axial_velocity_amplitude_m_per_s"] for n in res.required_scenarios
         if (m := res.simulated(name, n, model)) is not None]
    return max(a) if a else None


def fem_comparison(res) -> tuple[list[str], list[list]]:
    """The lumped and the FEM verification side by side (a FEM result): per candidate the
    verdict and worst check of each, the largest axial velocity amplitude over the required
    scenarios of each, and the FEM's largest axial relative displacement of a module."""
    fem = res.model
    rows = []
    for c, fv, lv in zip(res.candidates, res.verdicts, res.lumped):
        la, fa = _peak_amplitude(res, c.name, "lumped"), _peak_amplitude(res, c.name, fem)
        rel = [m["peak_relative_displacement_m"] for n in res.required_scenarios
               if (m := res.simulated(c.name, n, fem)) is not None]
        rows.append([c.name, c.n_modules, "PASS" if lv.passed else "FAIL", worst_check(lv),
                     "PASS" if fv.passed else "FAIL", worst_check(fv),
                     la * 1e3 if la is not None else "-", fa * 1e3 if fa is not None else "-",
                     max(rel) * 1e3 if rel else "-"])
    head = ["candidate", "modules", "lumped", "lumped: worst check", fem, f"{fem}: worst check",
            "lumped: axial velocity amplitude [mm/s]", f"{fem}: axial velocity amplitude [mm/s]",
            f"{fem}: axial relative displacement [mm]"]
    return head, rows


def _fem_setup(res) -> str:
    """Where the modules sit in the FEM and what differs from the lumped runs (a FEM result)."""
    i = res.fem_info
    pitch, length = i["module_spacing_m"], i["module_length_m"]
    text = (f"The verdicts that decide are the {res.model} model's: each candidate's modules "
            f"are rigid rotors of the seed rotor's geometry at the module mass on their 5-axis "
            f"magnetic bearings in the collar (the candidate's axial gains, the [amb] radial "
            f"loop, {i['touchdown_at_m'] * 1e3:.3g} mm of relative displacement counted as a "
            f"touchdown), the lowest rotor's centre of mass {i['module_depth_m']:.3g} m above "
            f"the bit and the others every {pitch:.3g} m above it")
    if pitch < length:
        text += (f"; that pitch is shorter than a module ({length:.3g} m), so the modules "
                 "overlap: the FEM places their bearing stations, not a buildable stack")
    n_l, n_f = sum(v.passed for v in res.lumped), sum(v.passed for v in res.verdicts)
    apart = i.get("lumped_start_differs", [])
    text += (". On the FEM the rotors start moving with the collar; " + (
        f"in {', '.join(apart)} the lumped runs kick each module by its own sprung velocity, "
        "so the two models start apart" if apart else
        "so do the lumped modules in every kick") + f". {n_f} of "
             f"{len(res.verdicts)} candidates pass on {res.model}, {n_l} on the lumped model "
             f"(simulated in {i['wall_time_s']:.0f} s and {i['lumped_wall_time_s']:.0f} s).")
    return text


def seed_explanation(res) -> str:
    """Why the seed's design passes or fails, from the result (one paragraph)."""
    seed = next((c for c in res.candidates if c.name == "seed_design"), None)
    if seed is None:
        return ""
    sv = res.verdicts[list(res.candidates).index(seed)]
    rpm = rad_s_to_rpm(res.design_point[0])
    wd = res.dominant_frequency
    if sv.passed:
        return (f"The seed's design ({seed.n_modules} x {seed.module_mass:.0f} kg modules) "
                f"passes verification in dfwopt's models: linear abscissa {seed.abscissa:+.2f} "
                f"1/s ({_stability(seed.abscissa, res.margin)}).")
    parts = []
    K, m = seed.loop.stiffness, seed.module_mass
    if K > 0:
        ws = math.sqrt(K / m)
        ratio = ws / wd
        head = (f"at {K:.2g} N/m a {m:.0f} kg module's natural frequency is about {ws:.0f} "
                f"rad/s, {ratio:.2g} times the bounce frequency ({wd:.0f} rad/s)")
        if ratio >= _RIGID_FACTOR:
            on0, on1 = rad_s_to_rpm(res.onset_speed), rad_s_to_rpm(res.onset_speed_seed_rigid)
            small = abs(on0 - on1) < 0.1 * on0
            where = (f"still above the design speed of {rpm:.0f} rpm" if on1 > rpm else
                     f"below the design speed of {rpm:.0f} rpm")
            parts.append(f"{head}, so the modules ride almost rigidly with the BHA and act as "
                         f"unsprung mass ({seed.n_modules * m:.0f} kg moves the onset "
                         f"{'only ' if small else ''}from about {on0:.0f} to {on1:.0f} rpm, "
                         f"{where})")
        elif ratio <= 1.0 / _RIGID_FACTOR:
            parts.append(f"{head}, so the modules are isolated from the BHA and hardly act on it")
        else:
            parts.append(f"{head}, near the mode it should damp, with {seed.loop.damping:.2g} "
                         "N s/m of damping per module")
    else:
        parts.append(f"its equivalent bearing stiffness is {K:.3g} N/m (not positive), so a "
                     "module is not held on its bearing")
    a = seed.abscissa
    lin = f"their linear abscissa is {a:+.2f} 1/s ({_stability(a, res.margin)})"
    primary = res.primary_scenario
    steady = _simulated(res, seed.name, primary) if primary else None
    if steady and steady["axial_velocity_amplitude_m_per_s"] > res.vibration_limit:
        lin += f" and the simulated bounce persists ({primary})"
    else:
        lin += f" and the simulation rejects it ({sv.brief(1).removeprefix('FAIL: ')})"
    text = "Why the seed's design fails verification in dfwopt's models: " + "; ".join(parts) \
        + "; " + lin + "."
    b = res.best
    if b is not None and b.loop.stiffness > 0:
        wb = math.sqrt(b.loop.stiffness / b.module_mass)
        verb = "lower" if b.loop.stiffness < K else "raise" if b.loop.stiffness > K else "keep"
        text += (f" A proof mass damps when it is tuned near the mode it damps: dfwopt's gains "
                 f"{verb} the equivalent stiffness to {b.loop.stiffness:.3g} N/m per module "
                 f"(natural frequency {wb:.0f} rad/s, {wb / wd:.2g} times the bounce frequency) "
                 f"with {b.loop.damping:.3g} N s/m of damping.")
    elif b is None:
        text += " No candidate of the search passed verification either."
    return text


def startup_explanation(res) -> str:
    """The best design's start-up (reported, not a pass criterion), from the result."""
    if res.best is None:
        return ""
    b = _simulated(res, res.best.name, "startup")
    if not b:
        return ""
    required = "startup" in res.required_scenarios
    settled = b["axial_velocity_amplitude_m_per_s"] <= res.vibration_limit
    first = ("the vibration dies out in the end" if settled else
             "the bounce reached on the way persists (near onset the model is bistable: the "
             "stable steady state coexists with a bounce cycle)")
    peak_r, peak_i = b["peak_relative_displacement_m"], b["peak_current_a"]
    touch = peak_r > res.catcher_clearance or b.get("touchdown_count", 0) > 0
    over = peak_i > res.current_limit or (res.on_fem and peak_i >= res.current_limit)
    text = ("Start-up with the bit on bottom ("
            + ("a required scenario" if required else "simulated and reported, not required")
            + "): "
            f"{first}; the rotor's relative displacement peaks at {peak_r * 1e3:.3g} mm "
            f"(clearance {res.catcher_clearance * 1e3:.3g} mm) with "
            f"{'a coil current' if res.on_fem else 'a demanded current'} of "
            f"{peak_i:.3g} A (I_sat {res.current_limit:.3g} A)")
    if touch or over:
        what = []
        verb = "does" if res.on_fem else "would"
        if touch:
            what.append(f"the rotor {verb} touch down on its catcher bearing")
        if over:
            what.append(f"the coil current {'does' if res.on_fem else 'would'} saturate")
        text += (", so " + " and ".join(what) + ": the top drive passes through low speeds "
                 "where the bounce grows before the modules can hold it. With these modules, "
                 "bring the bit to bottom after the top drive is at speed.")
    else:
        text += ", within the clearance and I_sat."
    return text


def summary_lines(outcome) -> list[tuple[str, str]]:
    """The APMD stage's summary line (:func:`dfwopt.report.stage_summary`): what its verdict
    rests on, read from the result's model: the lumped BHA (seed Table 5.1: no axial
    structural damping; the drill pipe's C_T on the torsion) with the AMB loop linearised, or
    the FEM with the modules' rotors on their saturating loops in the collar (the lumped
    verdicts beside it), at the design point; how many candidates pass is read from the
    verdicts."""
    res = result_of(outcome)
    if not res.verdicts:
        return []
    n = sum(v.passed for v in res.verdicts)
    w, k = res.design_point
    if res.on_fem:
        n_l = sum(v.passed for v in res.lumped)
        return [("rests on", f"the {res.model} model with each module's rotor on its "
                             f"magnetic-bearing loop in the collar (amplifier and current "
                             f"limits kept), simulated at {rad_s_to_rpm(w):.0f} rpm and "
                             f"{k / 1e6:.1f} MN/m: {n} of {len(res.verdicts)} candidates pass "
                             f"there ({n_l} on the lumped model).")]
    return [("rests on", f"the lumped BHA model (no axial structural damping) with each "
                         f"module's AMB loop linearised (PD, amplifier, sensor; its force "
                         f"limit kept), simulated at {rad_s_to_rpm(w):.0f} rpm and "
                         f"{k / 1e6:.1f} MN/m: {n} of {len(res.verdicts)} candidates pass "
                         f"there.")]


def render_section(doc, outcome, out_dir) -> None:
    """The APMD section of ``outcome`` (a :class:`~dfwopt.core.stage.StageOutcome` or the
    :class:`~dfwopt.apmd.result.APMDResult` itself): seed vs dfwopt, every candidate, the
    figures."""
    res = result_of(outcome)
    doc.h("APMD: flywheel modules as active proof-mass dampers (seed sec 5.5)")
    w, k_c = res.design_point
    amp = res.bare_amplitude
    motion = (f"simulated bit-bounce {amp * 1e3:.3g} mm/s" if amp > res.vibration_limit else
              f"simulated axial velocity amplitude {amp * 1e3:.3g} mm/s (no bit-bounce)")
    doc.p(f"Design point: {rad_s_to_rpm(w):.0f} rpm, k_c {k_c / 1e6:.4g} MN/m, BHA "
          f"{res.bha_mass:,.0f} kg. Bare BHA: spectral abscissa "
          f"{res.bare_abscissa:+.3f} 1/s ({_stability(res.bare_abscissa, res.margin)}), "
          f"{motion} at {res.dominant_frequency:.1f} rad/s.")
    if res.on_fem:
        doc.p(_fem_setup(res))
        head, rows = fem_comparison(res)
        doc.table(head, rows)
    seed = next((c for c in res.candidates if c.name == "seed_design"), None)
    best = res.best
    names = [n for n, _ in res.scenarios]
    required = " + ".join(res.required_scenarios) or "no required scenario"
    if seed is not None:
        sv = res.verdicts[list(res.candidates).index(seed)]
        rows = [["modules", seed.n_modules, best.n_modules if best else "-"],
                ["axial stiffness per module [N/m]", seed.loop.stiffness,
                 best.loop.stiffness if best else "-"],
                ["axial damping per module [N s/m]", seed.loop.damping,
                 best.loop.damping if best else "-"],
                ["G_p / G_d [-, s]", f"{seed.gp:.4g} / {seed.gd:.3g}",
                 f"{best.gp:.4g} / {best.gd:.3g}" if best else "-"],
                ["linear abscissa [1/s]", seed.abscissa, best.abscissa if best else "-"],
                [f"verified ({required})", sv.passed, bool(best)]]
        on = f" ({res.model})" if res.on_fem else ""
        for lab in names:
            a = _simulated(res, seed.name, lab)
            b = _simulated(res, best.name, lab) if best else None
            if a:
                rows.append([f"{lab}: axial velocity amplitude [mm/s]{on}",
                             a["axial_velocity_amplitude_m_per_s"] * 1e3,
                             b["axial_velocity_amplitude_m_per_s"] * 1e3 if b else "-"])
                rows.append([f"{lab}: peak relative displacement [mm]{on}",
                             a["peak_relative_displacement_m"] * 1e3,
                             b["peak_relative_displacement_m"] * 1e3 if b else "-"])
                rows.append([f"{lab}: peak coil current [A]{on}", a["peak_current_a"],
                             b["peak_current_a"] if b else "-"])
        doc.table(["quantity", f"seed design ({seed.n_modules} x {seed.loop.stiffness:.2g} N/m, "
                               f"{seed.loop.damping:.2g} N s/m)", "dfwopt"], rows)
        doc.p(seed_explanation(res))
    start = startup_explanation(res)
    if start:
        doc.p(start)
    with doc.appendix():
        doc.h(f"APMD: the {len(res.candidates)} candidates", 3, anchor="appendix-apmd")
        doc.table(["candidate", "modules", "K [N/m]", "C [N s/m]", "abscissa [1/s]",
                   "verdict"],
                  [[c.name, c.n_modules, c.loop.stiffness, c.loop.damping, c.abscissa,
                    v.brief()] for c, v in zip(res.candidates, res.verdicts)])
    n_pass = sum(v.passed for v in res.verdicts)
    doc.p(f"Verification: {n_pass} of {len(res.verdicts)} candidates (the search's and the "
          f"seed's) passed the scenarios {required}"
          + (f"; {', '.join(n for n, r in res.scenarios if not r)} simulated and reported only"
             if len(res.required_scenarios) < len(names) else "")
          + ("." if best is not None else "; none passed: the stage has no design.")
          + " Every candidate with its verdict: [appendix](#appendix-apmd).")
    if res.figure_error:
        doc.p(f"(figures not drawn: {res.figure_error})")
    on = " (the lumped model's runs)" if res.on_fem else ""
    for key, cap in (("velocities", "Bit axial and rotary velocity before and after the "
                      f"APMD (Figs 5.75-5.78){on}"),
                     ("amb", "Relative displacement, coil current, actuator force and "
                      f"amplifier voltage of a module (Figs 5.79-5.82){on}")):
        if key in res.figures:
            embed_figure(doc, res.figures[key], out_dir, cap)
