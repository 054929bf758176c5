"""The report a person reads: ``report.md`` and a single-file ``report.html`` (figures embedded).

Both are rendered from one small document model (:class:`Doc`: headings, paragraphs, tables,
figures), so they always say the same thing. The order is the reader's (docs/guide/report.md):

1. **Summary**: the run's kind and status, then one block per stage that ran: the design, the
   verdict, how sure, and (when the stage failed) the nearest miss and what to change;
2. **Evidence**: each stage's section through its package's ``render.render_section(doc,
   outcome, out_dir)`` (the stage table of :mod:`dfwopt.pipeline`,
   :class:`~dfwopt.core.stage.StageEntry`), followed by the checks of its accepted design;
3. **Appendix**: the candidate tables a section puts there (``with doc.appendix():``) and every
   candidate's verdict and checks, linked from the summary and the sections.

A stage fills its own summary block through an optional ``render.summary_lines(outcome)`` of
its package: ``[(label, sentence), ...]``. A line whose label is one of the generic ones
(:data:`SUMMARY_LABELS`: ``"design"``, ``"verdict"``, ``"how sure"``, ``"nearest miss"``,
``"what to change"``) replaces that generic line; any other label is added after them, in the
hook's order. Every generic line is read from the stage's record and verdicts.
"""
from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from pathlib import Path

from dfwopt.core.document import Doc, fmt as _fmt
from dfwopt.core.recording import atomic_write
from dfwopt.core.verdict import Check, Verdict, plain_number
from dfwopt.sizing.render import seed_rotor_energy, sizing_figures  # noqa: F401 (re-exported)

__all__ = ["write_report", "sizing_figures", "seed_rotor_energy", "stage_summary",
           "StageSummary", "SUMMARY_LABELS", "check_margin", "accepted_verdict"]

#: the generic lines of a stage's summary block, in the order they print
SUMMARY_LABELS = ("design", "verdict", "how sure", "nearest miss", "what to change")


# ----------------------------------------------------------------------------- anchors
def section_anchor(stage: str) -> str:
    """The anchor of a stage's section (its first heading)."""
    return f"stage-{stage}"


def checks_anchor(stage: str) -> str:
    """The anchor of a stage's rows of the verification appendix."""
    return f"checks-{stage}"


def appendix_anchor(stage: str) -> str:
    """The anchor of the first heading a stage's section puts in the appendix."""
    return f"appendix-{stage}"


# ----------------------------------------------------------------------------- how sure
def check_margin(c: Check) -> tuple[float, str]:
    """How far a check is from its limit: ``(relative margin, words)``.

    The margin is ``(limit - value) / |limit|`` for ``<=`` and ``(value - limit) / |limit|`` for
    ``>=`` (positive: inside the limit); with a zero limit, the absolute difference in the
    check's unit. ``inf`` value (a diverged metric): ``-inf``."""
    if not math.isfinite(c.value):
        return -math.inf, "not finite"
    d = (c.limit - c.value) if c.sense == "<=" else (c.value - c.limit)
    unit = f" {c.unit}" if c.unit and c.unit != "1" else ""
    if c.limit == 0.0:
        if d == 0.0:
            return 0.0, "exactly at its limit"
        return (math.copysign(math.inf, d),
                f"{plain_number(abs(d), 3)}{unit} {'inside' if d > 0 else 'past'} its limit")
    m = d / abs(c.limit)
    if m < -1.0 and c.limit > 0 and c.sense == "<=":
        return m, f"{c.value / c.limit:.3g} times its limit"
    return m, f"{abs(100 * m):.3g} % {'inside' if m >= 0 else 'past'} its limit"


def _check_text(c: Check) -> str:
    where = f" [{c.scenario}]" if c.scenario else ""
    unit = f" {c.unit}" if c.unit and c.unit != "1" else ""
    return (f"{c.name}{where} = {plain_number(c.value)}{unit} (limit {c.sense} "
            f"{plain_number(c.limit)}{unit})")


def accepted_verdict(res, verdicts) -> Verdict | None:
    """The verdict of the stage's accepted design: the record's ``chosen`` or ``best``
    candidate's own verdict, else the verdict of the candidate named ``accepted`` (or the
    best's ``name``), else the only passing verdict; None when none passed or the record does
    not say which of several passing ones it took."""
    passing = [v for v in verdicts if v.passed]
    if not passing:
        return None
    for attr in ("chosen", "best"):
        v = getattr(getattr(res, attr, None), "verdict", None)
        if isinstance(v, Verdict) and v.passed:
            return v
    names = [getattr(res, "accepted", None), getattr(getattr(res, "best", None), "name", None)]
    for name in names:
        if isinstance(name, str):
            for v in passing:
                if v.candidate == name:
                    return v
    return passing[0] if len(passing) == 1 else None


@dataclass(frozen=True)
class StageSummary:
    """A stage's summary block: its name, whether a candidate passed, and its lines
    ``(label, sentence)`` in print order."""

    stage: str
    passed: bool
    lines: tuple[tuple[str, str], ...]

    def line(self, label: str) -> str | None:
        return next((t for lab, t in self.lines if lab == label), None)


def _generic_lines(name: str, outcome) -> dict[str, str]:
    res = outcome.result
    verdicts = tuple(outcome.verdicts)
    n, k = len(verdicts), sum(v.passed for v in verdicts)
    out: dict[str, str] = {}
    summary = getattr(res, "summary", None)
    out["design"] = summary() if callable(summary) else \
        ("accepted" if outcome.accepted else "no candidate passed verification")
    acc = accepted_verdict(res, verdicts)
    if k:
        out["verdict"] = (f"PASS: {k} of {n} candidate{'s' if n != 1 else ''} passed the "
                          "time-domain verification"
                          + (f"; the accepted design is {acc.candidate}" if acc else "") + ".")
    else:
        out["verdict"] = (f"FAIL: none of the {n} candidate{'s' if n != 1 else ''} passed the "
                          "time-domain verification." if n else
                          "FAIL: no candidate was verified.")
    if acc is not None and acc.checks:
        # a check held exactly at its limit is a flag (reached_min_speed = 1 >= 1) or a
        # fraction that cannot go below 0 (off bottom 0 <= 0): no room to measure; the
        # tightest is the nearest of the others, when there are others
        margins = [(check_margin(c), c) for c in acc.checks]
        (m, words), c = min(margins, key=lambda mc: (mc[1].value == mc[1].limit,
                                                     mc[0][0]))
        out["how sure"] = (f"its tightest of {len(acc.checks)} checks is {_check_text(c)}, "
                           f"{words}.")
    if not k and verdicts:
        def miss(v):
            worst = min((check_margin(c)[0] for c in v.failing), default=-math.inf)
            return (v.diverged, len(v.failing) if v.checks else math.inf, -worst)
        near = min(verdicts, key=miss)
        if near.diverged or not near.checks:
            out["nearest miss"] = f"{near.candidate}: {near.reason}."
        else:
            bad = near.failing
            shown = "; ".join(f"{_check_text(c)}, {check_margin(c)[1]}" for c in bad[:3])
            more = len(bad) - 3
            out["nearest miss"] = (f"{near.candidate} fails {len(bad)} of {len(near.checks)} "
                                   f"checks: {shown}"
                                   + (f"; and {more} more" if more > 0 else "") + ".")
    return out


def _hook(entry, name: str):
    """``<package>.render.summary_lines`` of a stage, or None."""
    package = getattr(entry, "package", None)
    if not package:
        return None
    try:
        mod = importlib.import_module(f"{package}.render")
    except ModuleNotFoundError as exc:
        if exc.name and f"{package}.render".startswith(exc.name):
            return None
        raise
    fn = getattr(mod, "summary_lines", None)
    return fn if callable(fn) else None


def stage_summary(name: str, outcome, entry=None) -> StageSummary:
    """The summary block of one stage: the generic lines (:data:`SUMMARY_LABELS`, each read
    from the record and its verdicts), replaced or extended by the stage's own
    ``render.summary_lines(outcome)`` when its package has one."""
    lines = _generic_lines(name, outcome)
    extra: list[tuple[str, str]] = []
    hook = _hook(entry, name) if entry is not None else None
    for label, text in (hook(outcome) if hook else ()) or ():
        if not text:
            continue
        if label in SUMMARY_LABELS:
            lines[label] = text
        else:
            extra.append((label, text))
    ordered = [(lab, lines[lab]) for lab in SUMMARY_LABELS if lab in lines] + extra
    return StageSummary(name, bool(outcome.accepted), tuple(ordered))


# ----------------------------------------------------------------------------- sections
def _head(result) -> list[str]:
    """The report's first paragraphs: what kind of run, the status and the error, each chosen
    by the result."""
    prob = result.problem
    kind = ("Quick run (--quick): fewer search trials and shorter simulations, for a first look; "
            "rerun without --quick before building on these designs." if result.quick else
            "Full run (not --quick): every search and verification at the problem's settings.")
    status = {"ok": "every chosen design passed its time-domain verification",
              "verification_failed": "a stage had no candidate that passed verification",
              "infeasible": "a stage's constraints cannot all be met"}[result.status]
    out = [kind, prob.meta.description or "",
           f"Status: {result.status} ({status}); exit code {result.exit_code}; "
           f"wall time {result.seconds:.1f} s. Problem file: `{prob.path}`."]
    if result.error is not None:
        rows = result.violations()
        stage = getattr(result.error, "stage", "")
        out.append(f"Error: {result.error}" if not rows else
                   f"Error: {stage}: no candidate passed verification; "
                   f"{len({r['candidate'] for r in rows})} candidate(s) with {len(rows)} failing "
                   f"check(s) in all, each listed under the [verification of every "
                   f"candidate](#verification).")
    return out


def _label(name: str) -> str:
    return "flywheel" if name == "sizing" else name


def _summary_section(doc: Doc, summaries: list[StageSummary], sections: dict[str, str],
                     in_appendix: dict[str, str]) -> None:
    """The summary table (one row a stage, linked to its section) and each stage's block."""
    doc.h("Summary", anchor="summary")
    doc.table(["stage", "design", "verdict", "section"],
              [[_label(s.stage), s.line("design") or "-",
                "PASS" if s.passed else "FAIL", f"[{s.stage}](#{sections[s.stage]})"]
               for s in summaries])
    for s in summaries:           # the design is the table's; the block says the rest
        doc.h(f"{_label(s.stage)}: {'PASS' if s.passed else 'FAIL'}", 3)
        for label, text in s.lines:
            if label != "design":
                doc.p(f"{label[0].upper()}{label[1:]}: {text}")
        links = [f"[the evidence](#{sections[s.stage]})"]
        if s.stage in in_appendix:
            links.append(f"[the candidates](#{in_appendix[s.stage]})")
        links.append(f"[every candidate's checks](#{checks_anchor(s.stage)})")
        doc.p("See " + ", ".join(links[:-1]) + " and " + links[-1] + ".")


def _accepted_checks(doc: Doc, name: str, outcome) -> None:
    """The evidence under a stage's section: the checks of its accepted design."""
    acc = accepted_verdict(outcome.result, tuple(outcome.verdicts))
    if acc is None or not acc.checks:
        return
    doc.h(f"Checks of the accepted design ({acc.candidate})", 3)
    doc.table(["check", "scenario", "value", "limit", "unit", "margin"],
              [[c.name, c.scenario, c.value, f"{c.sense} {_fmt(c.limit)}", c.unit_label,
                check_margin(c)[1]] for c in acc.checks])
    doc.p(f"Every candidate's verdict and checks: [appendix](#{checks_anchor(name)}).")


def _verdict_section(doc: Doc, result):
    """Every candidate of every stage with its verdict, then each candidate's checks (metric,
    scenario, value, limit, unit, ok): in the appendix."""
    doc.h("Verification of every candidate", 3, anchor="verification")
    rows = []
    for v in result.verdicts:
        rows.append([v.stage, v.candidate, "PASS" if v.passed else "FAIL",
                     f"{len(v.failing)} of {len(v.checks)}", v.reason, v.note])
    doc.table(["stage", "candidate", "verdict", "failing checks", "reason", "note"], rows)
    seen = set()
    for v in result.verdicts:
        if v.checks:
            anchor = None
            if v.stage not in seen:
                seen.add(v.stage)
                anchor = checks_anchor(v.stage)
            doc.h(f"{v.stage} / {v.candidate}", 4, anchor=anchor)
            doc.table(["check", "scenario", "value", "limit", "unit", "ok"],
                      [[c.name, c.scenario, c.value, f"{c.sense} {_fmt(c.limit)}", c.unit_label,
                        c.passed] for c in v.checks])
    for st in result.stages:                    # a stage with no checks still has its anchor
        if st not in seen:
            doc.h(f"{st}: no candidate with checks", 4, anchor=checks_anchor(st))


def _entries(result) -> dict:
    """name -> the pipeline's :class:`~dfwopt.core.stage.StageEntry` of every stage that ran."""
    from .pipeline import STAGES
    by_name = {e.name: e for e in STAGES}
    return {name: by_name.get(name) for name in result.stages}


def write_report(result, out_dir: Path) -> dict[str, Path]:
    """Write ``report.md`` and ``report.html`` for a :class:`~dfwopt.pipeline.Result`: the
    run's kind (quick or full) and status and a summary block per stage first, then each
    stage's section through its package's ``render.render_section`` (the stage table of
    :mod:`dfwopt.pipeline`) with its accepted design's checks, and in the appendix the
    candidate tables and every candidate's verdict and checks (module docstring)."""
    out_dir = Path(out_dir)
    prob = result.problem
    doc = Doc(f"dfwopt report: {prob.meta.title or prob.name}")
    for text in _head(result):
        doc.p(text)
    where = len(doc.blocks)                       # the summary goes here, once it is known
    with doc.appendix():
        doc.h("Appendix: candidates and their checks", anchor="appendix")
    in_appendix: dict[str, str] = {}        # stage -> the anchor of its appendix part
    sections: dict[str, str] = {}           # stage -> the anchor of its section
    entries = _entries(result)
    for name, entry in entries.items():
        outcome = result.stages[name]
        start, start_app = len(doc.blocks), len(doc.appendix_blocks)
        if entry is not None:
            entry.render_section(doc, outcome, out_dir)
        else:
            doc.h(f"{name}")
        sections[name] = doc.anchor_heading(start, section_anchor(name)) or "summary"
        app = doc.anchor_heading(start_app, appendix_anchor(name), doc.appendix_blocks)
        if app:
            in_appendix[name] = app
        _accepted_checks(doc, name, outcome)
    with doc.appendix():
        _verdict_section(doc, result)
    if result.stages:
        head = Doc(doc.title)
        _summary_section(head, [stage_summary(n, result.stages[n], e)
                                for n, e in entries.items()], sections, in_appendix)
        doc.blocks[where:where] = head.blocks
    md = atomic_write(out_dir / "report.md", doc.to_markdown())
    ht = atomic_write(out_dir / "report.html", doc.to_html())
    return {"markdown": md, "html": ht}
