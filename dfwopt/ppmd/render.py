"""The PPMD section of the report (called by :mod:`dfwopt.report`): every sentence and number
from the :class:`~dfwopt.ppmd.result.PPMDResult`, every sentence chosen by a condition on it;
the figure is the one the stage drew (nothing is simulated or drawn here)."""
from __future__ import annotations

from dfwopt.core.stage import embed_figure, result_of
from dfwopt.core.units import rad_s_to_rpm
from dfwopt.verification.disturbances import describe_scenarios
from .model import ratios

__all__ = ["render_section"]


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
