"""The document model of every report and study: headings, paragraphs, tables and figures,
rendered to Markdown and to one self-contained HTML file (figures embedded), so both always
say the same thing."""
from __future__ import annotations

import base64
import contextlib
import html
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Doc", "fmt"]


#: an in-document link in a paragraph or a table cell: ``[label](#anchor)`` (Markdown's own
#: syntax; the HTML renders it as ``<a href="#anchor">``)
_LINK = re.compile(r"\[([^\]\[]+)\]\(#([A-Za-z0-9_.-]+)\)")


def _links(escaped: str) -> str:
    return _LINK.sub(r'<a href="#\2">\1</a>', escaped)


@dataclass
class Doc:
    """A report as a list of blocks; renders to Markdown and to self-contained HTML.

    Blocks added inside ``with doc.appendix():`` go to :attr:`appendix_blocks`, rendered after
    every other block; a heading may carry an ``anchor`` that ``[label](#anchor)`` in a
    paragraph or a table cell links to (in both renderings)."""

    title: str
    blocks: list = field(default_factory=list)
    appendix_blocks: list = field(default_factory=list)

    def h(self, text: str, level: int = 2, anchor: str | None = None):
        self.blocks.append(("h", level, text, anchor))

    @contextlib.contextmanager
    def appendix(self):
        """Add the blocks of the ``with`` body to the appendix (the end of the document)."""
        main, self.blocks = self.blocks, self.appendix_blocks
        try:
            yield self
        finally:
            self.appendix_blocks, self.blocks = self.blocks, main

    def anchor_heading(self, start: int, anchor: str, blocks: list | None = None) -> str | None:
        """Give the first heading at or after index ``start`` of ``blocks`` (default
        :attr:`blocks`) the ``anchor`` unless it has one; return the heading's anchor (None
        when there is no heading there)."""
        blocks = self.blocks if blocks is None else blocks
        for i in range(start, len(blocks)):
            b = blocks[i]
            if b[0] == "h":
                if len(b) > 3 and b[3]:
                    return b[3]
                blocks[i] = ("h", b[1], b[2], anchor)
                return anchor
        return None

    def anchors(self) -> set[str]:
        """Every heading anchor of the document (main part and appendix)."""
        return {b[3] for b in self.blocks + self.appendix_blocks
                if b[0] == "h" and len(b) > 3 and b[3]}

    def p(self, text: str):
        self.blocks.append(("p", text))

    def table(self, header: list[str], rows: list[list]):
        self.blocks.append(("table", header, [[fmt(c) for c in r] for r in rows]))

    def figure(self, path: Path, caption: str):
        self.blocks.append(("fig", Path(path), caption))

    def to_markdown(self) -> str:
        out = [f"# {self.title}", ""]
        for b in self.blocks + self.appendix_blocks:
            if b[0] == "h":
                if len(b) > 3 and b[3]:
                    out.append(f'<a id="{b[3]}"></a>')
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
               "table{border-collapse:collapse;margin:1em 0;display:block;overflow-x:auto}",
               "td,th{border:1px solid #bbb;",
               "padding:.25em .6em;text-align:left}th{background:#eee}img{max-width:100%}",
               "figcaption{font-style:italic}</style></head><body>", f"<h1>{e(self.title)}</h1>"]
        for b in self.blocks + self.appendix_blocks:
            if b[0] == "h":
                ident = f' id="{e(b[3])}"' if len(b) > 3 and b[3] else ""
                out.append(f"<h{b[1]}{ident}>{e(b[2])}</h{b[1]}>")
            elif b[0] == "p":
                out.append(f"<p>{_links(e(b[1]))}</p>")
            elif b[0] == "table":
                out.append("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in b[1]) + "</tr>")
                out += ["<tr>" + "".join(f"<td>{_links(e(str(c)))}</td>" for c in r) + "</tr>"
                        for r in b[2]]
                out.append("</table>")
            elif b[0] == "fig":
                data = base64.b64encode(b[1].read_bytes()).decode() if b[1].exists() else ""
                out.append(f"<figure><img alt='{e(b[2])}' src='data:image/png;base64,{data}'>"
                           f"<figcaption>{e(b[2])}</figcaption></figure>")
        out.append("</body></html>")
        return "\n".join(out)


def fmt(x) -> str:
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (float, np.floating)):
        if not math.isfinite(x):
            return "-"
        if 1e3 <= abs(x) < 1e7:
            return f"{x:,.0f}" if abs(x) >= 1e4 else f"{x:.1f}"
        return f"{x:.4g}"
    return str(x)


def fmt(x) -> str:
    """A table cell: ``yes``/``no`` for booleans, ``-`` for non-finite numbers, thousands
    separators from 1e4 to 1e7, 4 significant digits elsewhere."""
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (float, np.floating)):
        if not math.isfinite(x):
            return "-"
        if 1e3 <= abs(x) < 1e7:
            return f"{x:,.0f}" if abs(x) >= 1e4 else f"{x:.1f}"
        return f"{x:.4g}"
    return str(x)
