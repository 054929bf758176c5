"""The report a person reads: ``report.md`` and a single-file ``report.html`` (figures embedded).

Both are rendered from one small document model (:class:`Doc`: headings, paragraphs, tables,
figures), so they always say the same thing. Each stage contributes a section; the seed's
printed numbers stand beside dfwopt's with the reason for any difference.
"""
from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .recording import atomic_write, save_figure  # noqa: E402

__all__ = ["Doc", "write_report", "sizing_figures"]

IN = 0.0254
FT = 0.3048


@dataclass
class Doc:
    """A report as a list of blocks; renders to Markdown and to self-contained HTML."""

    title: str
    blocks: list = field(default_factory=list)

    def h(self, text: str, level: int = 2):
        self.blocks.append(("h", level, text))

    def p(self, text: str):
        self.blocks.append(("p", text))

    def table(self, header: list[str], rows: list[list]):
        self.blocks.append(("table", header, [[_fmt(c) for c in r] for r in rows]))

    def figure(self, path: Path, caption: str):
        self.blocks.append(("fig", Path(path), caption))

    def to_markdown(self) -> str:
        out = [f"# {self.title}", ""]
        for b in self.blocks:
            if b[0] == "h":
                out += ["#" * b[1] + " " + b[2], ""]
            elif b[0] == "p":
                out += [b[1], ""]
            elif b[0] == "table":
                out.append("| " + " | ".join(b[1]) + " |")
                out.append("|" + "|".join("---" for _ in b[1]) + "|")
                out += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |"
                        for r in b[2]]
                out.append("")
            elif b[0] == "fig":
                out += [f"![{b[2]}]({b[1].name})", "", f"*{b[2]}*", ""]
        return "\n".join(out)

    def to_html(self) -> str:
        e = html.escape
        out = ["<!doctype html><html><head><meta charset='utf-8'>",
               f"<title>{e(self.title)}</title><style>",
               "body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}",
               "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;",
               "padding:.25em .6em;text-align:left}th{background:#eee}img{max-width:100%}",
               "figcaption{font-style:italic}</style></head><body>", f"<h1>{e(self.title)}</h1>"]
        for b in self.blocks:
            if b[0] == "h":
                out.append(f"<h{b[1]}>{e(b[2])}</h{b[1]}>")
            elif b[0] == "p":
                out.append(f"<p>{e(b[1])}</p>")
            elif b[0] == "table":
                out.append("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in b[1]) + "</tr>")
                out += ["<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>"
                        for r in b[2]]
                out.append("</table>")
            elif b[0] == "fig":
                data = base64.b64encode(b[1].read_bytes()).decode() if b[1].exists() else ""
                out.append(f"<figure><img alt='{e(b[2])}' src='data:image/png;base64,{data}'>"
                           f"<figcaption>{e(b[2])}</figcaption></figure>")
        out.append("</body></html>")
        return "\n".join(out)


def _fmt(x) -> str:
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (float, np.floating)):
        if not math.isfinite(x):
            return "-"
        if 1e3 <= abs(x) < 1e7:
            return f"{x:,.0f}" if abs(x) >= 1e4 else f"{x:.1f}"
        return f"{x:.4g}"
    return str(x)


# ----------------------------------------------------------------------------- figures
def sizing_figures(sizing_outcome, out_dir: Path) -> dict[str, Path]:
    """Stress distribution across the rotor wall, and the discharge speed history."""
    res = sizing_outcome.result
    f = res.flywheel
    r, s_t, s_r = f.stress_profile()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot(r / IN, s_t / 1e6, label=r"hoop $\sigma_\theta$ (eq 2.2)")
    ax.plot(r / IN, s_r / 1e6, label=r"radial $\sigma_r$")
    ax.axhline(f.hoop_allowable / 1e6, ls="--", c="k", lw=0.8, label="hoop allowable")
    ax.set_xlabel("radius [in]")
    ax.set_ylabel("stress at $\\omega_{max}$ [MPa]")
    ax.set_title(f"Rotor stresses at {f.max_speed * 30 / math.pi:,.0f} rpm")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    figs = {"stress": save_figure(fig, out_dir / "stress_distribution.png")}
    dis = sizing_outcome.data.get("discharge")
    if dis is not None:
        fig, ax = plt.subplots(figsize=(6, 3.2))
        ax.plot(dis.t / 3600, dis.speed * 30 / math.pi)
        ax.set_xlabel("time [h]")
        ax.set_ylabel("spin speed [rpm]")
        ax.set_title("Discharge verification under the tool's power draw")
        ax.grid(alpha=0.3)
        figs["discharge"] = save_figure(fig, out_dir / "discharge.png")
    return figs


# ----------------------------------------------------------------------------- sections
def _sizing_section(doc: Doc, problem, outcome, out_dir: Path):
    res = outcome.result
    f, oc, ic = res.flywheel, res.outer_container, res.inner_container
    doc.h("Sizing: containers and rotor (CasADi NLP, seed sec 2.2)")
    doc.p(f"Objective: minimise rotor {res.objective}. IPOPT: {res.solver_status} in "
          f"{res.iterations} iterations. Binding constraints: {', '.join(res.binding) or 'none'}.")
    rpm = 30 / math.pi
    doc.h("Seed vs dfwopt (Table 5.6)", 3)
    doc.table(["quantity", "seed (Table 5.6)", "dfwopt", "difference", "why"], [
        ["flywheel ID [in]", 4.9, 2 * f.inner_radius / IN, _pct(2 * f.inner_radius / IN, 4.9),
         "inner container OD + 0.575 in gap"],
        ["flywheel OD [in]", 6.9, 2 * f.outer_radius / IN, _pct(2 * f.outer_radius / IN, 6.9),
         "outer container ID - 0.15 in gap"],
        ["flywheel length [ft]", 4.4, f.length / FT, _pct(f.length / FT, 4.4),
         "exact energy requirement at the chosen density"],
        ["max spin speed [rpm]", 30000, f.max_speed * rpm, _pct(f.max_speed * rpm, 30000),
         "speed cap binds"],
        ["flywheel mass [kg]", 132, f.mass, _pct(f.mass, 132),
         "table's rotor stores only ~0.93 kWh"],
        ["usable energy [kWh]", 0.93, f.energy / 3.6e6, _pct(f.energy / 3.6e6, 0.93),
         "seed's geometry at 132 kg; dfwopt meets the requirement"],
        ["unbalance eccentricity [m]", 5e-6, f.unbalance_eccentricity, "", "given"],
        ["outer container OD [in]", 9.0, oc.outer_diameter / IN, "", "BHA OD"],
        ["outer container ID [in]", 7.2, oc.inner_diameter / IN,
         _pct(oc.inner_diameter / IN, 7.2), "eq 2.1"],
        ["inner container OD [in]", 3.7, ic.outer_diameter / IN,
         _pct(ic.outer_diameter / IN, 3.7), "eq 2.1 gives 3.75; the seed rounds"],
        ["inner container ID [in]", 3.0, ic.inner_diameter / IN, "", "mud bore"],
    ])
    if problem.meta.notes:
        doc.p("Assumptions: " + problem.meta.notes)
    doc.h("Rotor", 3)
    doc.table(["quantity", "value"], [
        ["material", f"{f.material.name} ({f.material.source})"],
        ["density [kg/m^3]", f.material.density],
        ["polar inertia J_p [kg m^2]", f.polar_inertia],
        ["transverse inertia J_t [kg m^2]", f.transverse_inertia],
        ["min spin speed [rpm]", f.min_speed * rpm],
        ["peak hoop stress [MPa] (at r_i)", f.peak_hoop_stress() / 1e6],
        ["hoop allowable [MPa]", f.hoop_allowable / 1e6],
        ["peak radial stress [MPa] (at sqrt(r_i r_o))", f.peak_radial_stress() / 1e6],
        ["fatigue FOS (ASME elliptic, eq 2.4)", f.fatigue_fos],
        ["required FOS", f.fos_required],
    ])
    doc.h("Constraints", 3)
    doc.table(["constraint", "value", "sense", "bound", "unit", "multiplier", "binding"],
              [[c.name, c.value, c.sense, c.bound, c.unit, c.multiplier, c.binding]
               for c in res.constraints])
    figs = sizing_figures(outcome, out_dir)
    doc.figure(figs["stress"], "Hoop and radial stress across the rotor wall at maximum speed")
    if "discharge" in figs:
        doc.figure(figs["discharge"], "Discharge from w_max to w_min (time-domain verification)")


def _pct(value, seed) -> str:
    return f"{(value - seed) / seed * 100:+.1f} %"


def _verdict_section(doc: Doc, result):
    doc.h("Verification of every candidate")
    rows = []
    for v in result.verdicts:
        rows.append([v.stage, v.candidate, "PASS" if v.passed else "FAIL", v.reason, v.note])
    doc.table(["stage", "candidate", "verdict", "reason", "note"], rows)
    for v in result.verdicts:
        if v.checks:
            doc.h(f"{v.stage} / {v.candidate}", 3)
            doc.table(["check", "scenario", "value", "limit", "unit", "ok"],
                      [[c.name, c.scenario, c.value, f"{c.sense} {_fmt(c.limit)}", c.unit,
                        c.passed] for c in v.checks])


def _generic_section(doc: Doc, name: str, outcome, out_dir: Path):
    res = outcome.result
    hook = getattr(res, "report", None)
    if callable(hook):          # a stage result may render its own section
        hook(doc, out_dir)
        return
    doc.h(f"{name} stage")
    flat = _flatten(res.to_dict())
    doc.table(["key", "value"], [[k, v] for k, v in flat if not isinstance(v, (list, dict))])


def _flatten(d, prefix=""):
    out = []
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out += _flatten(v, key)
        elif not isinstance(v, list):
            out.append((key, v))
    return out


def write_report(result, out_dir: Path) -> dict[str, Path]:
    """Write ``report.md`` and ``report.html`` (and figures) for a :class:`~dfwopt.pipeline.Result`."""
    out_dir = Path(out_dir)
    prob = result.problem
    doc = Doc(f"dfwopt report: {prob.meta.title or prob.name}")
    doc.p(prob.meta.description or "")
    status = {"ok": "every chosen design passed its time-domain verification",
              "verification_failed": "a stage had no candidate that passed verification",
              "infeasible": "a stage's constraints cannot all be met"}[result.status]
    doc.p(f"Status: {result.status} ({status}); exit code {result.exit_code}; "
          f"wall time {result.seconds:.1f} s. Problem file: `{prob.path}`.")
    if result.error is not None:
        doc.p(f"Error: {result.error}")
    if "sizing" in result.stages:
        f = result.stages["sizing"].result.flywheel
        doc.h("Design summary")
        rows = [["flywheel", f"{2 * f.outer_radius / IN:.3f}/{2 * f.inner_radius / IN:.3f} in x "
                 f"{f.length / FT:.2f} ft, {f.mass:.1f} kg, {f.energy / 3.6e6:.3f} kWh, "
                 f"{f.max_speed * 30 / math.pi:,.0f}->{f.min_speed * 30 / math.pi:,.0f} rpm"]]
        for name, st in result.stages.items():
            if name != "sizing":
                summary = getattr(st.result, "summary", None)
                rows.append([name, summary() if callable(summary) else
                             ("accepted" if st.accepted else "not accepted")])
        doc.table(["stage", "design"], rows)
        _sizing_section(doc, prob, result.stages["sizing"], out_dir)
    for name, st in result.stages.items():
        if name != "sizing":
            _generic_section(doc, name, st, out_dir)
    _verdict_section(doc, result)
    md = atomic_write(out_dir / "report.md", doc.to_markdown())
    ht = atomic_write(out_dir / "report.html", doc.to_html())
    return {"markdown": md, "html": ht}
