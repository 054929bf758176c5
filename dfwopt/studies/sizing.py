"""Sizing study: Table 5.6 reproduced, and rotor length/mass vs energy for each catalogue
material (each point one CasADi NLP, each verified by its discharge simulation)."""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..errors import InfeasibleError  # noqa: E402
from ..problem import load_problem  # noqa: E402
from ..recording import atomic_write, save_figure  # noqa: E402
from ..report import Doc  # noqa: E402
from ..sizing import size, verify_sizing  # noqa: E402

FT, IN = 0.3048, 0.0254


def run(out_dir: Path, params: dict, quick: bool = False) -> dict:
    base = load_problem(params.get("problem", "flywheel_1kwh"))
    energies = params.get("energies_kwh", [1.0])
    materials = params.get("materials", ["aisi_4340"])
    if quick:   # a coarse sweep that keeps the seed's 1 kWh point
        energies = sorted(set(energies[::3]) | ({1.0} & set(energies)))
    rows = []
    for mat in materials:
        for e in energies:
            p = base.updated({"sizing.flywheel.energy": f"{e} kWh",
                              "sizing.flywheel.material": mat})
            try:
                r = size(p.sizing)
            except InfeasibleError as exc:
                rows.append({"material": mat, "energy_kwh": e, "feasible": False,
                             "binding": "; ".join(v.name for v in exc.violations)})
                continue
            v, _ = verify_sizing(r, p.sizing)
            f = r.flywheel
            rows.append({"material": mat, "energy_kwh": e, "feasible": True,
                         "length_m": f.length, "mass_kg": f.mass,
                         "max_speed_rpm": f.max_speed * 30 / math.pi,
                         "fatigue_fos": f.fatigue_fos, "verified": v.passed,
                         "binding": ";".join(r.binding)})
    cols = ["material", "energy_kwh", "feasible", "length_m", "mass_kg", "max_speed_rpm",
            "fatigue_fos", "verified", "binding"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols)
    w.writeheader()
    for r in rows:
        w.writerow({c: r.get(c, "") for c in cols})
    atomic_write(out_dir / "sizing.csv", buf.getvalue())

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for mat in materials:
        pts = [r for r in rows if r["material"] == mat and r["feasible"]]
        ax[0].plot([r["energy_kwh"] for r in pts], [r["length_m"] / FT for r in pts], "o-",
                   label=mat)
        ax[1].plot([r["energy_kwh"] for r in pts], [r["mass_kg"] for r in pts], "o-", label=mat)
    ax[0].axhline(base.sizing.envelope.max_length / FT, ls="--", c="k", lw=0.8)
    ax[0].plot([1.0], [4.4], "k*", ms=12, label="seed Table 5.6")
    ax[1].plot([1.0], [132], "k*", ms=12, label="seed Table 5.6")
    ax[0].set(xlabel="usable energy [kWh]", ylabel="rotor length [ft]")
    ax[1].set(xlabel="usable energy [kWh]", ylabel="rotor mass [kg]")
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    save_figure(fig, out_dir / "sizing.png")

    seed = next(r for r in rows if r["material"] == "aisi_4340" and r["energy_kwh"] == 1.0) \
        if any(r["material"] == "aisi_4340" and r["energy_kwh"] == 1.0 for r in rows) else None
    doc = Doc("Study: flywheel sizing (seed Table 5.6)")
    doc.p("Each point is the sizing NLP (minimum rotor length) in the seed's envelope (9 in "
          "BHA, 3 in bore, 30 kpsi, 120 ksi, gaps 0.15/0.575 in) at 30,000 -> 10,000 rpm, "
          "verified by its discharge simulation. The rotor section is the same for every "
          "energy and material (the gaps bind), so mass is set by the energy alone "
          "(m = 2 J_p / (r_o^2 + r_i^2)) and length by the density.")
    if seed:
        doc.table(["quantity", "seed", "dfwopt (AISI 4340)"], [
            ["length [ft]", 4.4, seed["length_m"] / FT], ["mass [kg]", 132, seed["mass_kg"]],
            ["max speed [rpm]", 30000, seed["max_speed_rpm"]]])
        doc.p("The seed's 132 kg / 4.4 ft rotor stores about 0.93 kWh; an exact 1 kWh rotor of "
              "its section weighs 142 kg, and its length follows from the density.")
    doc.table(cols, [[r.get(c, "") for c in cols] for r in rows])
    doc.figure(out_dir / "sizing.png", "Rotor length and mass vs usable energy")
    atomic_write(out_dir / "report.md", doc.to_markdown())
    return {"points": len(rows), "feasible": sum(r["feasible"] for r in rows),
            "verified": sum(bool(r.get("verified")) for r in rows),
            "seed_length_m": seed["length_m"] if seed else None,
            "seed_mass_kg": seed["mass_kg"] if seed else None}
