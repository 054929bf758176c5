"""The catcher section of the report (called by :mod:`dfwopt.report`): every number and every
sentence from the :class:`~dfwopt.catcher.result.CatcherResult` (sentences chosen by
conditions on it); the figures are the ones the stage drew."""
from __future__ import annotations

import math

from dfwopt.core.stage import embed_figure, result_of
from .figures import history_caption, orbit_caption

__all__ = ["render_section", "failure_modes", "summary_lines"]

_LAYOUT = {"inside_bore": "catchers on the inner container touching the rotor's bore (the "
                          "seed's inside-out rotor): rolling on the race drives the orbit "
                          "forward",
           "outside_rotor": "catchers around a journal of the rotor: rolling on the race "
                            "drives the orbit backward"}


_PHRASES = {"static_load_ratio": "peak load above the static rating",
            "dynamic_load_ratio": "peak load above the dynamic rating",
            "bending_stress": "bending stress above the allowable",
            "peak_orbit": "rotor past the AMB air gap",
            "clearance_over_amb_orbit": "clearance within the levitated rotor's orbit margin"}


def _phrase(metric, check):
    if metric.startswith("whirl_"):
        return f"{metric[len('whirl_'):].replace('_', ' ')} whirl"
    return _PHRASES.get(metric)


def failure_modes(verdict) -> list[str]:
    """What a rejected design did in its drops, one phrase per kind of failing check (in the
    order they first fail; :meth:`dfwopt.core.verdict.Verdict.failure_modes`)."""
    return verdict.failure_modes(_phrase)


def _row(d):
    g = d.design
    return [g.name, f"{g.support_stiffness_n_per_m:.3g}", f"{g.support_damping_n_s_per_m:.3g}",
            f"{g.clearance_m * 1e3:.3g}", f"{d.peak_force_n / 1e3:.3g}",
            d.worst_run().whirl.kind, d.verdict.brief(1)]


def summary_lines(outcome) -> list[tuple[str, str]]:
    """The catcher stage's lines of the report's summary (:func:`dfwopt.report.stage_summary`):
    how sure (how many designs pass every drop, the chosen one's peak load against C_0 and its
    bending stress against the allowable) and, when none passed, what the problem file's own
    design did."""
    res = result_of(outcome)
    n_pass = sum(d.verdict.passed for d in res.all_designs)
    out = []
    if res.chosen is not None:
        g = res.design
        out.append(("how sure",
                    f"{n_pass} of {len(res.all_designs)} designs pass all {len(res.drops)} "
                    f"drops; the chosen one's peak contact force is "
                    f"{100 * g.peak_force_n / g.static_load_rating_n:.2g} % of C_0 and its "
                    f"peak bending stress {g.peak_bending_stress_pa / 1e6:.3g} MPa, "
                    f"{100 * g.peak_bending_stress_pa / res.allowable_stress_pa:.2g} % of the "
                    f"{res.allowable_stress_pa / 1e6:.4g} MPa allowable."))
    elif not res.file_design.verdict.passed:
        out.append(("problem file's design",
                    "the problem file's own support and clearance "
                    + ", ".join(failure_modes(res.file_design.verdict)) + "."))
    return out


def render_section(doc, outcome, out_dir) -> None:
    """The catcher section of ``outcome`` (a :class:`~dfwopt.core.stage.StageOutcome` or the
    :class:`~dfwopt.catcher.result.CatcherResult` itself)."""
    res = result_of(outcome)
    doc.h("Catcher bearings: drops of the rotor (seed sec 2.3, ref [26])")
    b = res.bearing
    incl = math.degrees(res.inclination_rad)
    doc.p(f"Layout: {_LAYOUT[res.layout]}. Each radial catcher and the axial one: "
          f"{b['rows_count']} x {b['n_balls']} balls of {b['ball_diameter_m'] * 1e3:.4g} mm "
          f"({b['ball_material'].replace('_', ' ')}), {b['bore_m'] * 1e3:.4g} x "
          f"{b['outer_diameter_m'] * 1e3:.4g} x {b['width_m'] * 1e3:.4g} mm, contact angle "
          f"{math.degrees(b['contact_angle_rad']):.3g} deg, preload {b['preload_n']:.4g} N; "
          f"C_0 = {res.static_load_rating_n / 1e3:.3g} kN ({b['static_rating_source']}), C = "
          f"{res.dynamic_load_rating_n / 1e3:.3g} kN ({b['dynamic_rating_source']}); ball-set "
          f"stiffness {b['radial_stiffness_at_rest_n_per_m']:.3g} N/m at rest, "
          f"{b['radial_stiffness_at_top_speed_n_per_m']:.3g} N/m with the race at the rotor's "
          f"surface speed; race {b['race_mass_kg']:.3g} kg, {b['race_inertia_kg_m2']:.3g} "
          "kg m^2.")
    lo, hi = res.friction
    gravity = ("a vertical hole (gravity along the axis)" if incl == 0 else
               f"a hole inclined {incl:.3g} deg (gravity g sin i laterally)")
    side = f", a side load of {res.side_load_n:.4g} N per catcher" if res.side_load_n > 0 else ""
    amb = ("the AMB forces decaying with the coils' L/R" if res.amb_force == "decay"
           else "the AMB forces gone at once")
    doc.p(f"Disturbance set: {len(res.drops)} drops ({', '.join(res.drops)}): {amb}, "
          f"{gravity}{side}, friction {lo:g} and {hi:g}; drilling drops on {res.motion}. "
          f"Each drop is simulated for {res.duration_s:g} s (the search's "
          f"{res.search_duration_s:g} s) by fixed-step RK4 at {res.time_step_s * 1e6:.3g} us "
          f"(set by the {res.step_limit}). A design passes when no catcher shows a whirl other "
          f"than {', '.join(res.allowed_whirl)}, every peak contact force stays under C_0 and "
          f"C, the rotor's bending stress under {res.allowable_stress_pa / 1e6:.4g} MPa and its "
          f"excursion inside the {res.amb_air_gap_m * 1e3:.3g} mm AMB air gap.")
    if res.amb_peak_orbit_m is not None:
        doc.p(f"Clearances searched: {res.clearance_bounds_m[0] * 1e3:.3g}-"
              f"{res.clearance_bounds_m[1] * 1e3:.3g} mm (the levitated rotor's peak orbit "
              f"{res.amb_peak_orbit_m * 1e3:.3g} mm, the AMB air gap "
              f"{res.amb_air_gap_m * 1e3:.3g} mm).")
    rows = [_row(d) for d in res.candidates] + [_row(res.file_design)]
    with doc.appendix():
        doc.h(f"Catcher: the {len(rows)} designs verified", 3, anchor="appendix-catcher")
        doc.table(["design", "support k [N/m]", "support c [N s/m]", "clearance [mm]",
                   "peak force [kN]", "worst whirl", "verification"], rows)
    st = res.study
    n_pass = sum(d.verdict.passed for d in res.all_designs)
    text = (f"Search: study {st.get('name')}, {st.get('n_trials')} trials, "
            f"{st.get('n_feasible')} passing every {res.search_duration_s:g} s drop; "
            f"{n_pass} of {len(res.all_designs)} designs pass the {res.duration_s:g} s drops.")
    if res.chosen is not None:
        g = res.design
        text += (f" Chosen: {g.source} (support {g.support_stiffness_n_per_m:.3g} N/m and "
                 f"{g.support_damping_n_s_per_m:.3g} N s/m, clearance {g.clearance_m * 1e3:.3g}"
                 f" mm), worst whirl {g.worst_whirl}, peak contact force "
                 f"{g.peak_force_n / 1e3:.3g} kN ({g.peak_force_n / g.static_load_rating_n:.2f} "
                 f"of C_0), peak bending stress {g.peak_bending_stress_pa / 1e6:.3g} MPa.")
    else:
        text += " No design passed."
    text += " Every design with its verdict: [appendix](#appendix-catcher)."
    if not res.file_design.verdict.passed:
        text += (" The problem file's own values fail: "
                 + ", ".join(failure_modes(res.file_design.verdict)) + ".")
    doc.p(text)
    shown = res.shown
    doc.table(["drop", "whirl A", "whirl B", "peak force A/B/axial [kN]", "load / C_0",
               "bending stress [MPa]", "race speed A at end [rpm]", "coast-down [s]",
               "dissipated A/B/axial [J]"],
              [[m["name"], m["whirl_a"]["kind"] + (f" ({m['whirl_a']['direction']})"
                                                    if m["whirl_a"]["direction"] else ""),
                m["whirl_b"]["kind"] + (f" ({m['whirl_b']['direction']})"
                                        if m["whirl_b"]["direction"] else ""),
                f"{m['peak_force_a_n'] / 1e3:.3g} / {m['peak_force_b_n'] / 1e3:.3g} / "
                f"{m['peak_force_axial_n'] / 1e3:.3g}", f"{m['static_load_ratio']:.3g}",
                f"{m['peak_bending_stress_pa'] / 1e6:.3g}",
                f"{m['final_race_speed_a_rad_per_s'] * 30 / math.pi:,.0f}",
                ("-" if not math.isfinite(m["coast_down_time_s"]) else
                 f"{m['coast_down_time_s']:.4g}"),
                f"{m['dissipated_a_j']:.3g} / {m['dissipated_b_j']:.3g} / "
                f"{m['dissipated_axial_j']:.3g}"] for m in shown.metrics])
    perf = res.performance
    doc.p(f"Effort: the search dropped {perf.get('search_drops_per_s', float('nan')):.3g} "
          f"drops per wall second; the verification simulated "
          f"{perf.get('verification_simulated_s_per_wall_s', float('nan')):.3g} s per wall "
          f"second ({perf.get('verification_wall_s', float('nan')):.1f} s). Coast-down times "
          "extrapolate the spin's deceleration over the second half of each drop.")
    if res.figure_error:
        doc.p(f"(figures not drawn: {res.figure_error})")
    if "orbits" in res.figures:
        embed_figure(doc, res.figures["orbits"], out_dir, orbit_caption(res))
    if "histories" in res.figures:
        embed_figure(doc, res.figures["histories"], out_dir, history_caption(res))
