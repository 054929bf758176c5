"""The lateral section of the report (called by :mod:`dfwopt.report`): every number and every
sentence from the :class:`~dfwopt.lateral.result.LateralResult` (sentences chosen by
conditions on it: what a rejected candidate did is read from its failing checks); the orbit
figure is the one the stage drew."""
from __future__ import annotations

from dfwopt.core.stage import embed_figure, result_of
from dfwopt.core.units import rad_s_to_rpm
from .figures import orbit_caption

__all__ = ["render_section", "summary_lines", "failure_modes"]


def _design_row(label, c):
    d = c.design
    ppm = "; ".join(f"{p.depth:g} m: {p.mass:,.0f} kg, k {p.lateral_stiffness:.3g} N/m, "
                    f"c {p.lateral_damping:.3g} N s/m" for p in d.ppmds) or "none"
    return [label, f"{d.stabiliser_damping:,.0f}", f"{d.total_mass:,.0f}", ppm,
            f"{c.orbit_ratio:.3f}",
            c.verdict.brief() if c.verdict is not None else "FAIL: not simulated"]


def _phrase(metric, check):
    if metric == "contact_fraction":
        return "diverged" if check.value == float("inf") else "touched the wellbore wall"
    if metric.startswith("whirl_") and metric.endswith("_allowed"):
        return f"showed {metric[len('whirl_'):-len('_allowed')]} whirl (not allowed)"
    return {"axial_velocity_amplitude": "vibrated axially above the limit",
            "bending_moment_range": "exceeded the bending-moment range",
            "buckling_margin": "buckles under the static WOB"}.get(metric)


def failure_modes(verdict) -> list[str]:
    """What a rejected design did in the simulation, one phrase per kind of failing check (in
    the order they first fail: :meth:`dfwopt.core.verdict.Verdict.failure_modes`): wall
    contact, a whirl that is not allowed (named), axial vibration, the bending-moment range,
    divergence."""
    return verdict.failure_modes(_phrase)


def summary_lines(outcome) -> list[tuple[str, str]]:
    """The lateral stage's summary line (:func:`dfwopt.report.stage_summary`): what its
    verdict rests on, read from the result: the lateral FEM BHA (docs/theory/lateral.md) with
    the chosen design's stabiliser damping, its buckling margin at W_0, and how many of the
    verified candidates pass."""
    res = result_of(outcome)
    vs = res.verdicts
    if not vs:
        return []
    n = sum(v.passed for v in vs)
    c = res.chosen
    txt = "the lateral FEM BHA (Timoshenko beams, wellbore contact, its static axial load)"
    if c is not None and c.design is not None:
        txt += (f" with the chosen design's stabiliser damping "
                f"{c.design.stabiliser_damping:,.0f} N s/m")
    txt += f": {n} of {len(vs)} verified candidates pass"
    return [("rests on", txt + ".")]


def render_section(doc, outcome, out_dir) -> None:
    """The lateral section of ``outcome`` (a :class:`~dfwopt.core.stage.StageOutcome` or the
    :class:`~dfwopt.lateral.result.LateralResult` itself): the chosen design, the lightest and
    least-damped verified ones, the seed's values, every candidate's verdict, and the orbit
    figure at the CG and the bit."""
    res = result_of(outcome)
    doc.h("Lateral: combined axial-lateral PPMDs and stabiliser damping (seed sec 5.3)")
    lo, hi = min(res.objective_speeds), max(res.objective_speeds)
    st = res.study
    doc.p(f"Objective: the worst 1X forced orbit (unbalance plus tilted WOB, worst relative "
          f"phase) of the FEM BHA with gyroscopics over {len(res.objective_speeds)} speeds "
          f"{rad_s_to_rpm(lo):.0f}-{rad_s_to_rpm(hi):.0f} rpm at every node, as a share of the "
          f"node's clearance, must be <= {res.orbit_target:g}; NSGA-II minimises the total PPMD "
          f"mass and the stabiliser damping (study {st.get('name')}: {st.get('n_trials')} "
          f"trials, {st.get('n_feasible')} feasible, storage {st.get('storage')}).")
    rows = []
    if res.chosen is not None:
        rows.append(_design_row(f"chosen ({res.chosen.source})", res.chosen))
    if res.lightest is not None and res.lightest is not res.chosen:
        rows.append(_design_row("lightest verified", res.lightest))
    if res.least_damped is not None and res.least_damped not in (res.chosen, res.lightest):
        rows.append(_design_row("least damped verified", res.least_damped))
    rows.append(_design_row("seed's values", res.seed))
    doc.table(["design", "stabiliser damping [N s/m]", "PPMD mass [kg]", "PPMDs",
               "linear orbit / clearance", "verification"], rows)
    with doc.appendix():
        doc.h(f"Lateral: the {len(res.candidates)} candidates", 3, anchor="appendix-lateral")
        doc.table(["candidate", "linear orbit / clearance", "verdict"],
                  [[c.name(), f"{c.orbit_ratio:.3f}", c.verdict.brief()]
                   for c in res.candidates])
    n_pass = sum(c.verdict.passed for c in res.candidates)
    rejected = [c for c in res.candidates
                if not c.verdict.passed and c.orbit_ratio <= res.orbit_target]
    start = ("a start-up (bit at rest on bottom, top drive ramped from rest)"
             if res.initial == "startup" else "steady drilling from a centred string")
    why = "; ".join(f"{c.name()} {', '.join(failure_modes(c.verdict))}" for c in rejected)
    doc.p(f"Verification: every candidate and the seed's values simulated with the nonlinear FEM "
          f"(contact with friction at every node, tilted WOB, unbalance, PDC bit) from {start} "
          f"at {', '.join(f'{rad_s_to_rpm(w):.0f}' for w in res.verification_speeds)} rpm, the "
          f"seed's speed and each candidate's linear worst speed; {n_pass} of "
          f"{len(res.candidates)} candidates passed."
          + (f" {len(rejected)} met the linear target but not the simulation: {why}"
             + (" (the simulation runs from a start-up, whose transient the linear 1X forced "
                "orbit does not include)." if res.initial == "startup" else ".")
             if rejected else "")
          + (" The seed's values pass." if res.seed.verdict.passed else
             " The seed's values fail: they " + ", ".join(failure_modes(res.seed.verdict))
             + f" ({res.seed.verdict.brief(1).removeprefix('FAIL: ')}).")
          + " Every candidate with its verdict: [appendix](#appendix-lateral).")
    _buckling_paragraph(doc, res)
    perf = res.performance
    doc.p(f"Effort: {perf.get('trials_per_s', float('nan')):.3g} linear trials/s; the "
          f"verification simulated {perf.get('verification_simulated_s_per_wall_s', float('nan')):.3g}"
          f" s per wall-clock second ({perf.get('verification_wall_s', float('nan')):.0f} s).")
    if res.figure_error:
        doc.p(f"(orbit figure not drawn: {res.figure_error})")
    if "orbits" in res.figures:
        embed_figure(doc, res.figures["orbits"], out_dir, orbit_caption(res))


def _kn(w) -> str:
    return "no finite WOB" if w is None else f"{w / 1e3:,.0f} kN"


def _buckling_paragraph(doc, res) -> None:
    """The BHA's buckling margin at the stated W_0 (``res.buckling_dict()``), every sentence
    chosen by a condition on it."""
    b = res.buckling_dict()
    if not b:
        return
    who = "the chosen design's BHA" if b["design"] == "chosen" else \
        "the BHA with the seed's values (no design passed)"
    w0, wcr, r = b["static_load_n"], b["critical_wob_n"], b["margin_ratio"]
    how = (f"buckles at {_kn(wcr)}, {r:.2f} times W_0" if wcr is not None and wcr > 0 else
           "has nothing to hold it laterally (it tips over under any compression)"
           if wcr is not None else "never buckles (no WOB compresses it enough)")
    if b["buckled"]:
        state = ("so at W_0 it is buckled: its lateral stiffness is indefinite, no forced orbit "
                 "exists and it lies on the wall")
    else:
        npt = b["neutral_point_m"]
        state = ("so it stands at W_0, compressed " + (f"up to the neutral point {npt:.0f} m "
                                                       "above the bit" if npt is not None
                                                       else "along its whole length"))
    text = (f"Buckling under the static load (W_0 = {_kn(w0)} at the bit, the buoyed weight "
            f"along the BHA): {who} {how}, {state}.")
    bare = b.get("without_ppmds_critical_wob_n")
    if bare is not None and b["design"] == "chosen" and res.chosen.design.ppmds:
        rb = b["without_ppmds_margin_ratio"]
        text += (f" Without its PPMDs the BHA would buckle at {_kn(bare)} ({rb:.2f} times W_0"
                 + ("; buckled at W_0" if rb <= 1 else "") + "): a PPMD's weight rests on the "
                 "string below it, so the collar above it carries that much less compression.")
    if not b["geometric_stiffness_in_model"]:
        text += (" The models leave the geometric stiffness out ([lateral.bha.axial_load] "
                 "geometric_stiffness = false): their lateral stiffness is the unloaded BHA's.")
    doc.p(text)
