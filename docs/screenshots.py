#!/usr/bin/env python3
"""Screenshots of reports as a browser shows them: ``report.html`` of a run or a study, rendered
by headless Chromium (Debian's ``chromium`` package) to PNG (docs/guide/report.md).

Usage::

    python docs/screenshots.py RUN_DIR [RUN_DIR ...] [--out DIR] [--width 1280]
                               [--height 2000] [--anchor summary --anchor appendix]

``RUN_DIR`` is a directory holding ``report.html`` (``dfwopt solve ... --out RUN_DIR``) or
``report.md`` (``dfwopt study ... --out RUN_DIR``: rendered to HTML first, markdown-it-py), or
an HTML file. For each report it writes
``<name>.png`` (the top of the page: the status and the summary) and one
``<name>-<anchor>.png`` per ``--anchor`` the report has (the page from that heading on;
default: ``appendix``), into ``--out`` (default ``docs/_screenshots/``, ignored by git).

Without a Chromium binary (``chromium``, ``chromium-browser``, ``google-chrome``; or the path in
``$DFWOPT_CHROMIUM``) it prints that it skipped and why, and exits 0. Install one with
``apt-get install chromium``.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

__all__ = ["find_chromium", "screenshot_command", "report_html", "anchors_of", "from_anchor",
           "shots", "main"]

#: binaries tried in order (Debian's package installs ``chromium``)
CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
DEFAULT_OUT = Path(__file__).resolve().parent / "_screenshots"


def find_chromium(env: dict | None = None) -> str | None:
    """The Chromium binary: ``$DFWOPT_CHROMIUM`` when set (and executable), else the first of
    :data:`CANDIDATES` on ``PATH``; None when there is none."""
    env = os.environ if env is None else env
    own = env.get("DFWOPT_CHROMIUM")
    if own:
        return own if shutil.which(own) else None
    return next((p for p in map(shutil.which, CANDIDATES) if p), None)


def screenshot_command(chromium: str, url: str, png: Path, width: int = 1280,
                       height: int = 2000) -> list[str]:
    """The command line that renders ``url`` to ``png`` in a ``width`` x ``height`` [px]
    window: headless, no GPU, no sandbox (root in a container has none), scrollbars hidden,
    a fresh profile (``--user-data-dir`` beside the PNG: no first-run state is read or kept)."""
    png = Path(png).resolve()
    return [chromium, "--headless", "--disable-gpu", "--no-sandbox", "--hide-scrollbars",
            "--no-first-run", "--disable-extensions", "--mute-audio",
            f"--user-data-dir={png.parent / '.chromium-profile'}",
            f"--window-size={int(width)},{int(height)}", f"--screenshot={png}", url]


def report_html(path: Path, work: Path | None = None) -> Path:
    """``report.html`` of a run directory (or the HTML file given); for a directory with only a
    ``report.md`` (a study writes Markdown), that Markdown rendered to HTML (markdown-it-py,
    tables on; figures by file name resolved in the directory) as ``work/.<dir>-report.html``
    (``work`` defaults to the directory)."""
    path = Path(path)
    if path.is_file():
        return path.resolve()
    html, md = path / "report.html", path / "report.md"
    if html.is_file():
        return html.resolve()
    if not md.is_file():
        raise FileNotFoundError(f"{path}: no report.html or report.md (run dfwopt solve or "
                                "study first)")
    from markdown_it import MarkdownIt
    body = MarkdownIt("commonmark", {"html": True}).enable("table").render(
        md.read_text(encoding="utf-8"))
    base = path.resolve().as_uri() + "/"
    page = ("<!doctype html><html><head><meta charset='utf-8'>"
            f"<base href='{base}'><title>{path.name}</title><style>"
            "body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}"
            "table{border-collapse:collapse;margin:1em 0;display:block;overflow-x:auto}"
            "td,th{border:1px solid #bbb;padding:.25em .6em;text-align:left}"
            "th{background:#eee}img{max-width:100%}</style></head><body>"
            + body + "</body></html>")
    out = Path(work or path) / f".{path.name}-report.html"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page, encoding="utf-8")
    return out.resolve()


def anchors_of(html: Path) -> set[str]:
    """The ``id`` anchors of a report (its section headings)."""
    return set(re.findall(r' id="([\w.-]+)"', Path(html).read_text(encoding="utf-8")))


def from_anchor(html: Path, anchor: str, copy: Path) -> Path:
    """Write ``copy``: the report with every block before the heading ``anchor`` hidden (a CSS
    rule; the blocks of a report are the body's children), so that the top of its window is
    that section. (Opening ``report.html#anchor`` scrolls, but headless Chromium captures a
    long page's scrolled window before painting it.)"""
    text = Path(html).read_text(encoding="utf-8")
    rule = (f"<style>body>*:not(#{anchor}):not(#{anchor}~*){{display:none}}"
            f"body>#{anchor}{{margin-top:0}}</style>")
    Path(copy).write_text(text.replace("</head>", rule + "</head>", 1), encoding="utf-8")
    return Path(copy)


def shots(html: Path, out_dir: Path, anchors=("appendix",), name: str | None = None
          ) -> list[tuple[Path, str | None, Path]]:
    """``[(html, anchor, png), ...]`` for one report: the top of the page (anchor None), then
    each of ``anchors`` the report has."""
    html = Path(html).resolve()
    name = name or html.parent.name
    have = anchors_of(html)
    out = [(html, None, Path(out_dir) / f"{name}.png")]
    out += [(html, a, Path(out_dir) / f"{name}-{a}.png") for a in anchors if a in have]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run or study directories (or HTML)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=2000)
    ap.add_argument("--anchor", action="append", default=None,
                    help="a section to open the page at (repeatable; default: appendix)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per screenshot")
    a = ap.parse_args(argv)
    chromium = find_chromium()
    if chromium is None:
        print("screenshots: skipped: no Chromium found (tried $DFWOPT_CHROMIUM, "
              + ", ".join(CANDIDATES) + "); install Debian's package: apt-get install chromium",
              file=sys.stderr)
        return 0
    a.out.mkdir(parents=True, exist_ok=True)
    status = 0
    for run in a.runs:
        try:
            html = report_html(run, a.out)
        except FileNotFoundError as exc:
            print(f"screenshots: {exc}", file=sys.stderr)
            status = 2
            continue
        name = Path(run).resolve().name if Path(run).is_dir() else html.stem
        for src, anchor, png in shots(html, a.out, a.anchor or ("appendix",), name):
            page = src if anchor is None else \
                from_anchor(src, anchor, a.out / f".{png.stem}.html")
            url = page.resolve().as_uri()
            cmd = screenshot_command(chromium, url, png, a.width, a.height)
            try:
                r = subprocess.run(cmd, capture_output=True, text=True, timeout=a.timeout)
            finally:
                if anchor is not None:
                    page.unlink(missing_ok=True)
            if r.returncode != 0 or not png.is_file():
                print(f"screenshots: {url}: chromium exited {r.returncode}: "
                      f"{r.stderr.strip()[-400:]}", file=sys.stderr)
                status = 1
            else:
                print(png)
    return status


if __name__ == "__main__":
    sys.exit(main())
