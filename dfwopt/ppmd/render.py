"""The PPMD section of the report (called by :mod:`dfwopt.report`): every sentence and number
from the :class:`~dfwopt.ppmd.result.PPMDResult`, every sentence chosen by a condition on it;
the figure is the one the stage drew (nothing is simulated or drawn here)."""
from __future__ import annotations

from dfwopt.core.stage import embed_figure, result_of
from dfwopt.core.units import rad_s_to_rpm
from dfwopt.verification.disturbances import describe_scenarios
from .model import ratios

__all__ = ["render_section", "summary_lines", "rests_on_text", "tunings_text", "model_text",
           "bifurcation_text",
           "bound_text", "change_text"]


def _pct(x: float) -> str:
    return f"{100 * x:.3g} %"


def _list_pct(zs) -> str:
    return ", ".join(f"{100 * z:g}" for z in zs) + " %"


def _distances(near: dict) -> str:
    return (f"{_pct(near['stiffness_relative_distance_fraction'])}, "
            f"{_pct(near['damping_relative_distance_fraction'])}")


def model_text(vm: dict) -> str:
    """The model and damping a verdict rests on, from ``robustness.verdict_model``."""
    if vm.get("model") == "lumped":
        return ("the lumped 2-DOF BHA (seed Table 5.1: no axial structural damping, C_T "
                f"{vm['torsional_damping_n_m_s_per_rad']:g} N m s/rad)")
    ref = vm.get("reference_frequency_hz")
    at = f"at {ref:g} Hz" if ref is not None else "at the first flexible axial mode"
    return (f"the {vm['model']} FEM with {_pct(vm['structural_damping_ratio'])} structural "
            f"damping {at}")


_REJECTED_BY = {"linear": "the linear margin", "screen": "the start-up screen",
                "verification": "the disturbance set", "rejected": "the simulation"}


def tunings_text(t: dict) -> str:
    """How many of the searched tunings pass and how far the nearest rejected one is, from
    ``robustness.tunings`` (a :class:`~dfwopt.ppmd.result.TuningSearch` record)."""
    what = ("tunings of the simulation-in-the-loop search" if t["kind"] == "simulation_search"
            else "verified candidates")
    out = f"{t['n_passed']} of {t['n_searched']} {what} pass"
    near = t.get("nearest_rejected")
    if near is None:
        return out + "; none of them was rejected" if t["n_passed"] == t["n_searched"] else \
            out + "; the rejected ones are not located against the accepted design"
    by = _REJECTED_BY.get(near["rejected_by"], near["rejected_by"])
    return (out + f"; the nearest rejected one (by {by}) is "
            f"{_pct(near['stiffness_relative_distance_fraction'])} from the accepted design "
            f"in k and {_pct(near['damping_relative_distance_fraction'])} in c")


def rests_on_text(rob: dict) -> str:
    """What the pass rests on, from a ``ppmd.robustness`` record: the verdict's model and
    damping and the FEM re-check, the sentence chosen by :func:`~dfwopt.ppmd.robustness.
    rests_on`."""
    from .robustness import fem_passes
    head = f"the verdict is that of {model_text(rob['verdict_model'])}"
    rows = rob.get("fem") or []
    if not rows:
        return head + "; no FEM re-check was asked for ([ppmd] robustness_damping = [])."
    model = rows[0]["model"]
    ok = [r["structural_damping_ratio"] for r in rows if fem_passes(r)]
    bad = [r["structural_damping_ratio"] for r in rows if not fem_passes(r)]
    why = rob.get("rests_on", "")
    if why == "lumped_model":
        text = (f"; the pass rests on the lumped model: on {model} the design fails at every "
                f"structural damping checked ({_list_pct(bad)})")
    elif why == "damping":
        text = (f"; the pass depends on the damping: on {model} it passes at {_list_pct(ok)} "
                f"and fails at {_list_pct(bad)} structural damping" if ok else
                f"; the pass depends on the damping: on {model} it fails at every other "
                f"structural damping checked ({_list_pct(bad)})")
    else:
        text = f"; on {model} it passes at every structural damping checked ({_list_pct(ok)})"
        if why == "one_tuning":
            text += ", but it is the only searched tuning that passes"
    held = [r["structural_damping_ratio"] for r in rows if fem_passes(r)
            and r["no_ppmd_linear_worst_abscissa_per_s"] <= r["linear_worst_abscissa_per_s"]]
    if held:
        text += (f"; at {_list_pct(held)} the bare BHA is linearly at least as stable (the "
                 "structural damping, not the PPMD, holds the bit-bounce there)")
    return head + text + "."


def bound_text(b: dict) -> str:
    """What bound a failed design, from the ``binding`` entry of ``what_to_change``."""
    rows = b.get("failures") or []
    parts = []
    for r in rows[:2]:
        parts.append(f"{r['scenario']} at {r['speed_rpm']:.4g} rpm, k_c "
                     f"{r['formation_stiffness_n_per_m'] / 1e6:.4g} MN/m fails "
                     f"{r['n_candidates_failing']} of {b['n_candidates']} candidates "
                     f"({', '.join(r['metrics'])})")
    more = len(rows) - 2
    text = "; ".join(parts) + (f"; and {more} more point(s)" if more > 0 else "") \
        if parts else "no failing check names a verification point"
    sim = b.get("simulation_search")
    if sim is not None:
        steps = [f"{sim.get('n_' + k, 0)} {w}" for k, w in (
            ("linear", "miss the linear margin"), ("screen", "fail the start-up screen"),
            ("verification", "fail the disturbance set"), ("rejected", "are rejected"),
            ("unverified", "are left unverified")) if sim.get("n_" + k)]
        text += (f"; the simulation-in-the-loop search tried {sim['n_searched']} tunings: "
                 + ", ".join(steps) + f", {sim['n_passed']} pass")
    return text + "."


def _suggestion_text(e: dict) -> str:
    d = e.get("design") or {}
    made = (f"a rerun with it passes ({d['mass_kg']:,.0f} kg, k {d['stiffness_n_per_m']:.3g} "
            f"N/m, c {d['damping_n_s_per_m']:.3g} N s/m)" if d else "")
    if e["kind"] == "formation_stiffness_range":
        lo, hi = e["asked_formation_stiffness_range_n_per_m"]
        if not e.get("found"):
            return (f"no narrower formation-stiffness envelope of {lo / 1e6:g}-{hi / 1e6:g} "
                    f"MN/m that mass ratio {e['mass_budget_ratio']:g} holds was found "
                    f"({e.get('n_probes', 0)} probes)")
        return (f"`{e['toml']}` (the widest envelope mass ratio {e['mass_budget_ratio']:g} "
                f"holds, narrowed from the {e['narrowed_from']} end of {lo / 1e6:g}-"
                f"{hi / 1e6:g} MN/m; {made})")
    lo, hi = e["formation_stiffness_range_n_per_m"]
    if not e.get("found"):
        return (f"no mass ratio up to {e['max_mass_ratio']:g} holds {lo / 1e6:g}-{hi / 1e6:g} "
                f"MN/m ({e.get('n_probes', 0)} probes)")
    return (f"`{e['toml']}` ({e['mass_kg']:,.0f} kg, the lightest that holds {lo / 1e6:g}-"
            f"{hi / 1e6:g} MN/m, up from {e['asked_mass_budget_ratio']:g}; {made})")


def change_text(entries) -> str:
    """What to change, from ``what_to_change`` (the suggestions, each confirmed by the stage's
    searches, or why there is none)."""
    sug = [e for e in entries if e["kind"] in ("formation_stiffness_range", "mass_budget_ratio")]
    other = [e for e in entries if e["kind"] == "not_searched"]
    if other:
        return f"no suggestion searched: {other[0]['why']}."
    if not sug:
        return "no suggestion searched."
    found = [e for e in sug if e.get("found")]
    text = "; or ".join(_suggestion_text(e) for e in found) if found else ""
    missed = [e for e in sug if not e.get("found")]
    if missed:
        text += ("; " if text else "") + "; ".join(_suggestion_text(e) for e in missed)
    return ("in [ppmd], " if found else "") + text + "."


def bifurcation_text(b: dict) -> str:
    """One sentence on ``ppmd.bifurcation``: whether a stable bounce cycle coexists with
    steady drilling at the envelope's speeds (the global criterion), chosen by the record."""
    k = f"{b['formation_stiffness_n_per_m'] / 1e6:.1f} MN/m"
    lo, hi = b["envelope_speed_range_rpm"]
    band = b.get("bistable_band_rpm")
    head = (f"at {k} (the worst point's) the Hopf point of steady drilling is at "
            f"{b['hopf_speed_rpm']:.1f} rpm ({b['criticality']})")
    if band:
        txt = (f"{head}; a stable bounce cycle coexists with steady drilling from {band[0]:.1f} "
               f"to {band[1]:.1f} rpm")
    elif b.get("sweep_last_bouncing_rpm") is not None:
        txt = (f"{head}; a simulated bounce persists up to {b['sweep_last_bouncing_rpm']:.0f} "
               f"rpm (no stable period-1 bounce branch computed)")
    else:
        txt = f"{head}; no bounce cycle was found above it"
    g = b.get("globally_stable")
    if g is True:
        txt += f", below the envelope's {lo:.0f}-{hi:.0f} rpm: stable for every disturbance"
    elif g is False:
        txt += (f", inside the envelope's {lo:.0f}-{hi:.0f} rpm: a large enough disturbance "
                f"there leaves the bit bouncing (the pass is linear and local)")
    bare = b.get("bare") or {}
    if bare.get("bistable_band_rpm"):
        bb_ = bare["bistable_band_rpm"]
        txt += f"; without the PPMD the band is {bb_[0]:.1f}-{bb_[1]:.1f} rpm"
    return txt[0].upper() + txt[1:] + " (lumped model)."


def summary_lines(outcome) -> list[tuple[str, str]]:
    """The PPMD stage's lines of the report's summary (:func:`dfwopt.report.stage_summary`):
    what the verdict rests on (model, damping, the FEM re-check) and the tunings that pass
    beside the nearest rejected one; for a failed stage, what bound it and what to change
    (one line, in that order).
    Each sentence is chosen by a condition on the record."""
    res = result_of(outcome)
    out = []
    rob = getattr(res, "robustness", None) or {}
    if res.best is not None and rob:
        out.append(("rests on", rests_on_text(rob)))
        out.append(("tunings", tunings_text(rob["tunings"]) + "."))
    bif = getattr(res, "bifurcation", None) or {}
    if res.best is not None and bif and "error" not in bif:
        out.append(("every disturbance", bifurcation_text(bif)))
    entries = getattr(res, "what_to_change", ()) or ()
    if res.best is None and entries:
        bind = next((e for e in entries if e["kind"] == "binding"), None)
        change = change_text(entries)
        out.append(("what to change", (f"what bound it: {bound_text(bind)} " if bind else "")
                    + change[0].upper() + change[1:]))
    return out


def render_section(doc, outcome, out_dir) -> None:
    """The PPMD section of ``outcome`` (a :class:`~dfwopt.core.stage.StageOutcome` or the
    :class:`~dfwopt.ppmd.result.PPMDResult` itself): the design, the seed's universal tuning
    beside it, every candidate's verdict, and the start-up time histories with and without
    it. A stage with no passing candidate keeps its section: the candidates and their
    verdicts, and that none passed."""
    res = result_of(outcome)
    doc.h("PPMD: passive proof-mass damper (seed sec 3.4, 4, 5.2)")
    lo, hi = min(p[0] for p in res.points), max(p[0] for p in res.points)
    klo, khi = min(p[1] for p in res.points), max(p[1] for p in res.points)
    bare = res.no_ppmd_worst_abscissa
    doc.p(f"Objective ({res.kind}): the spectral abscissa of the linear delay model "
          f"(Chebyshev discretisation, Newton-refined) at {len(res.points)} points over "
          f"{rad_s_to_rpm(lo):.0f}-{rad_s_to_rpm(hi):.0f} rpm x {klo / 1e6:.0f}-"
          f"{khi / 1e6:.0f} MN/m, required <= -{res.margin:g} 1/s. Without a PPMD the "
          f"worst point has abscissa {bare:+.3f} 1/s ("
          + ("unstable" if bare > 0 else "stable" if bare <= -res.margin else
             "stable, but short of the margin") + f"). Study "
          f"{res.study.get('name')} ({res.study.get('n_trials')} trials, "
          f"{res.study.get('sampler')}, storage {res.study.get('storage')}).")
    rows = []
    universal_label = "seed's universal tuning, same mass"
    if res.universal is not None and res.universal.ppmd is not None:
        r = ratios(res.bha, res.universal.ppmd)
        universal_label = (f"seed's universal tuning ({r['natural_frequency_rad_per_s']:.3g} "
                           f"rad/s, zeta {r['damping_ratio']:.3g}), same mass")
    for label, c in (("dfwopt (best verified)", res.best), (universal_label, res.universal)):
        if c is None or c.ppmd is None:
            continue
        d = c.to_dict(res.bha)
        rows.append([label, d["mass_kg"], d.get("mass_ratio", ""), d["stiffness_n_per_m"],
                     d["damping_n_s_per_m"], d.get("natural_frequency_rad_per_s", ""),
                     d.get("damping_ratio", ""), d["worst_abscissa_per_s"]])
    if rows:
        doc.table(["design", "mass [kg]", "mass ratio", "k [N/m]", "c [N s/m]",
                   "natural frequency [rad/s]", "damping ratio", "worst abscissa [1/s]"], rows)
    tried = [c for c in res.candidates if c.verdict is not None]
    doc.table(["candidate", "source", "worst abscissa [1/s]", "failing checks", "verdict"],
              [[c.name(), c.source, c.worst_abscissa,
                f"{len(c.verdict.failing)} of {len(c.verdict.checks)}", c.verdict.brief()]
               for c in tried])
    rejected = [c for c in tried if not c.verdict.passed and c.worst_abscissa <= -res.margin]
    n_pass = sum(c.verdict.passed for c in tried)
    scen = f" ({describe_scenarios(res.scenarios)})" if res.scenarios else ""
    doc.p("Verification: each candidate is simulated at every verification point "
          f"({len(res.verification_points)}) under the disturbance set{scen}; {n_pass} of "
          f"{len(tried)} simulated candidates passed."
          + (f" {len(rejected)} candidate(s) that meet the linear margin were rejected by the "
             "simulation (their failing checks are listed under the verification of every "
             "candidate)." if rejected else "")
          + (" No candidate passed: the stage has no design." if res.best is None else ""))
    sim = getattr(res, "simulation_search", None)
    if sim is not None:
        c = sim.counts()
        doc.p(f"Simulation-in-the-loop search ({sim.study or 'in memory'}): "
              f"{sim.n_searched} tunings, " + ", ".join(
                  f"{c[f'n_{k}']} {w}" for k, w in (
                      ("linear", "missed the linear margin"),
                      ("screen", "failed the start-up screen"),
                      ("verification", "failed the disturbance set"),
                      ("rejected", "were rejected"),
                      ("unverified", "passed the screen but were not verified"))
                  if c.get(f"n_{k}")) + f"; {sim.n_passed} passed ({sim.n_simulated} "
              "simulator runs).")
    rob = getattr(res, "robustness", None) or {}
    if rob.get("fem"):
        doc.p(f"How sure: {rests_on_text(rob)} {tunings_text(rob['tunings'])}. FEM re-check "
              f"of the accepted design (PPMD {rob['ppmd_depth_m']:.4g} m above the bit; linear "
              "first, simulated only where the linear FEM model meets the margin; "
              f"{rob['wall_time_s']:.1f} s):")
        doc.table(["structural damping", "model", "worst linear abscissa [1/s]",
                   "margin met", "bare BHA [1/s]", "tunings meeting the margin",
                   "nearest rejected tuning (dk, dc)", "simulated verdict"],
                  [[_pct(r["structural_damping_ratio"]), r["model"],
                    r["linear_worst_abscissa_per_s"], r["linear_margin_met"],
                    r["no_ppmd_linear_worst_abscissa_per_s"],
                    f"{r['n_tunings_linear_passed']} of {r['n_tunings_checked']}",
                    "-" if r["nearest_linear_rejected"] is None else
                    _distances(r["nearest_linear_rejected"]),
                    ("PASS" if r["simulated_passed"] else "FAIL: " + r["simulated_reason"])
                    if r["simulated"] else r["simulated_reason"]] for r in rob["fem"]])
    elif rob:
        doc.p(f"How sure: {rests_on_text(rob)} {tunings_text(rob['tunings'])}.")
    bif = getattr(res, "bifurcation", None) or {}
    if res.best is not None and bif:
        doc.p("Stable for every disturbance? " + (
            bifurcation_text(bif) + " Bifurcation analysis: docs/theory/bifurcation.md."
            if "error" not in bif else f"The bifurcation analysis failed: {bif['error']}."))
    entries = getattr(res, "what_to_change", ()) or ()
    if res.best is None and entries:
        bind = next((e for e in entries if e["kind"] == "binding"), None)
        if bind is not None:
            doc.p(f"What bound the design: {bound_text(bind)}")
        doc.p(f"What to change: {change_text(entries)}")
    bm = res.basin_margins
    if bm and "best" in bm:
        w, k = bm["point"]
        b = bm["best"]
        u = bm.get("seed_universal_tuning")
        cap = lambda d, key: " (or more: the largest probed)" if d[key] else ""  # noqa: E731
        doc.p(f"Basin margin at {rad_s_to_rpm(w):.0f} rpm, k_c {k / 1e6:.0f} MN/m (the largest "
              "disturbance, either sign, from which the design returns to steady drilling; "
              "batched bisection to "
              f"{100 * b['basin_margin_depth_tolerance']:.2g} % and "
              f"{1e3 * b['basin_margin_velocity_tolerance_m_per_s']:.2g} mm/s): the accepted "
              f"design rides out a depth-of-cut step of "
              f"{100 * b['basin_margin_depth_fraction']:.3g} %"
              f"{cap(b, 'basin_margin_depth_capped')} and a velocity kick of "
              f"{1e3 * b['basin_margin_velocity_m_per_s']:.3g} mm/s"
              f"{cap(b, 'basin_margin_velocity_capped')}"
              + (f"; the seed's universal tuning {100 * u['basin_margin_depth_fraction']:.3g} % "
                 f"and {1e3 * u['basin_margin_velocity_m_per_s']:.3g} mm/s." if u else "."))
    _buckling_sentence(doc, res)
    fig = res.figures.get("histories")
    if fig is not None:
        embed_figure(doc, fig, out_dir, "Penetration, axial and rotary velocity, WOB and TOB "
                     "from a start-up, with and without the PPMD (Figs 5.17-5.32 style)")
    elif res.history_error:
        doc.p(f"(time-history figure not drawn: {res.history_error})")


def _buckling_sentence(doc, res) -> None:
    """On a FEM drilling model: the string's buckling margin at W_0 (``res.buckling``),
    chosen by its value."""
    b = getattr(res, "buckling", None)
    if not b:
        return
    wcr, w0, r = b["critical_wob_n"], b["static_load_n"], b["margin_ratio"]
    if wcr is None:
        doc.p(f"Buckling ({b['model']}): no WOB buckles the string.")
        return
    npt = b["neutral_point_m"]
    where = (f"the neutral point {npt:.0f} m above the bit" if npt is not None
             else "compressed along its whole length")
    doc.p(f"Buckling ({b['model']}, the axial-load stiffness of W_0 = {w0 / 1e3:,.0f} kN and the "
          f"buoyed weight; {where}): the string buckles laterally at a WOB of "
          f"{wcr / 1e3:,.0f} kN, {r:.2f} times W_0, "
          + ("so it is buckled at W_0 and lies on the wall between its supports (the drilling "
             "verification runs on the axial and torsional blocks, which the geometric stiffness "
             "leaves unchanged)." if b["buckled"] else "so it stands at W_0."))
