"""APMD study (seed sec 5.5): the APMD stage on the seed's light-BHA case, with the linear
abscissa against the number of modules for the seed's gains and for dfwopt's tuning, the seed's
design beside dfwopt's, and the time histories of Figs 5.75-5.82."""
from __future__ import annotations

import csv
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..amb.spec import AMBSpec  # noqa: E402
from ..apmd import apmd_abscissa, module_loop, run_apmd_stage  # noqa: E402
from ..problem import load_problem  # noqa: E402
from ..recording import atomic_write, csv_text, save_figure  # noqa: E402
from ..report import Doc  # noqa: E402
from ..sizing import size  # noqa: E402


def run(out_dir: Path, params: dict, quick: bool = False) -> dict:
    prob = load_problem(params.get("problem", "apmd_light_bha"))
    if "n_trials" in params:
        prob = prob.updated({"apmd.n_trials": int(params["n_trials"])})
    spec, drilling = prob.apmd, prob.drilling
    amb = prob.amb or AMBSpec()
    m1 = spec.module_mass or size(prob.sizing).flywheel.mass
    res = run_apmd_stage(spec, drilling, amb, m1, out_dir=out_dir, quick=quick,
                         progress=False)
    bit = drilling.pdc if spec.formation_stiffness is None else \
        drilling.pdc.with_stiffness(spec.formation_stiffness)
    tau = bit.delay(spec.speed)
    seed_loop = module_loop(amb, amb.axial.proportional_gain, amb.axial.derivative_gain)
    tuned = res.best.loop if res.best else None
    modules = params.get("modules", list(range(1, 10)))
    if quick:
        modules = modules[::2]
    rows = []
    for n in modules:
        a_seed = apmd_abscissa(drilling.bha.mass, bit.k_c, tau, n, m1, seed_loop)
        a_tuned = apmd_abscissa(drilling.bha.mass, bit.k_c, tau, n, m1, tuned) if tuned \
            else float("nan")
        rows.append({"n_modules": n, "mass_ratio": n * m1 / drilling.bha.mass,
                     "abscissa_seed_gains_per_s": a_seed,
                     "abscissa_dfwopt_gains_per_s": a_tuned})
    atomic_write(out_dir / "modules.csv", csv_text(list(rows[0]), [list(r.values())
                                                                   for r in rows]))
    cand = io.StringIO()
    cols = ["name", "n_modules", "gp", "gd_s", "stiffness_n_per_m", "damping_n_s_per_m",
            "abscissa_per_s", "verified"]
    w = csv.DictWriter(cand, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for c in res.to_dict()["candidates"]:
        w.writerow(c)
    atomic_write(out_dir / "candidates.csv", cand.getvalue())

    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot([r["n_modules"] for r in rows], [r["abscissa_seed_gains_per_s"] for r in rows],
            "o-", label="seed's gains (5.8e7 N/m, 2e4 N s/m)")
    if tuned:
        ax.plot([r["n_modules"] for r in rows], [r["abscissa_dfwopt_gains_per_s"] for r in rows],
                "s-", label=f"dfwopt's gains ({tuned.stiffness:.3g} N/m, {tuned.damping:.3g} "
                            "N s/m)")
    ax.axhline(0, c="k", lw=0.8)
    ax.set(xlabel="flywheel modules", ylabel="spectral abscissa [1/s]",
           title="BHA + APMD, 8.5 t, 25 MN/m, 170 rpm")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save_figure(fig, out_dir / "apmd_modules.png")

    doc = Doc("Study: flywheel modules as active proof-mass dampers (seed sec 5.5)")
    doc.p("The seed adds 4 modules of 132 kg, each 5.8e7 N/m and 2e4 N s/m axially, to an "
          "8,500 kg BHA drilling 25 MN/m rock at 170 rpm, and reports that the bit-bounce and "
          "torsional vibration are suppressed (Figs 5.77-5.78). dfwopt evaluates that design "
          "in its own models and designs its own.")
    res.report(doc, out_dir)
    doc.table(list(rows[0]), [list(r.values()) for r in rows])
    doc.figure(out_dir / "apmd_modules.png", "Spectral abscissa against the number of modules")
    atomic_write(out_dir / "report.md", doc.to_markdown())
    best = res.to_dict()["best"]
    return {"best": best, "seed_abscissa_per_s": next(c.abscissa for c in res.candidates
                                                       if c.name == "seed_design"),
            "bare_abscissa_per_s": res.bare_abscissa, "modules": rows}
