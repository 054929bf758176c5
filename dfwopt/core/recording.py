"""Recording: results to disk without half-written files, and progress on stderr.

Every file is written to a temporary name in the target directory and renamed into place
(``os.replace`` is atomic on POSIX), so an interrupted run never leaves a truncated
``result.json``. Progress and logs go to stderr only, so ``--json`` keeps stdout clean.

Figures are drawn on :func:`figure` / :func:`subplots`: plain ``matplotlib.figure.Figure``
objects rendered by the Agg canvas when saved, never registered with ``pyplot``. So drawing a
report figure needs no display, and neither importing dfwopt nor drawing changes the matplotlib
backend of the program that uses it (a notebook keeps its own).
"""
from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["atomic_write", "write_json", "jsonable", "csv_text", "figure", "subplots",
           "save_figure", "text_overlaps", "clearance_circle", "Log"]


def atomic_write(path: Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8"})) as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)     # mkstemp makes 0600; results are ordinary files
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def jsonable(obj):
    """Plain JSON types: numpy scalars/arrays to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path: Path, obj) -> Path:
    return atomic_write(path, json.dumps(jsonable(obj), indent=2) + "\n")


def csv_text(header, rows) -> str:
    """CSV text of ``rows`` (sequences) under ``header``."""
    import csv
    import io
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(list(header))
    w.writerows(rows)
    return buf.getvalue()


def figure(**kwargs):
    """A new ``matplotlib.figure.Figure`` (``figsize=...`` etc.) outside ``pyplot``: no backend
    is chosen or changed; :func:`save_figure` renders it with Agg."""
    from matplotlib.figure import Figure
    return Figure(**kwargs)


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, layout=None, **kwargs):
    """``(fig, axes)`` like ``pyplot.subplots`` (``sharex``, ``squeeze``, ... pass through), on a
    :func:`figure`; ``layout="constrained"`` lays the axes, labels and legends out without
    overlap (matplotlib's constrained layout)."""
    fig = figure(figsize=figsize, layout=layout)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def clearance_circle(ax, radius_m: float, *, label: str | None = None, **kwargs):
    """Draw a clearance circle of ``radius_m`` [m] about the origin on an orbit axis in mm,
    labelled (legend) with its radius in mm unless ``label`` is given; returns the line."""
    th = np.linspace(0.0, 2.0 * np.pi, 241)
    r = 1e3 * float(radius_m)
    style = {"color": "k", "ls": "--", "lw": 0.8} | kwargs
    (line,) = ax.plot(r * np.cos(th), r * np.sin(th),
                      label=label if label is not None else f"clearance {r:.3g} mm", **style)
    return line


def _drawn_tick_labels(axis):
    """The tick labels the last draw of ``axis`` drew: those of ticks inside its view
    interval (the pool of tick artists keeps others, never drawn)."""
    try:
        ticks = axis._update_ticks()       # what Axis.draw draws (matplotlib >= 3.1)
    except AttributeError:                 # pragma: no cover
        ticks = axis.get_major_ticks() + axis.get_minor_ticks()
    out = []
    for t in ticks:
        out += [lab for lab in (t.label1, t.label2) if lab.get_visible()]
    return out


def _texts(fig):
    """Every visible, non-empty text artist of ``fig`` with a name saying where it is."""
    out = []
    sup = [t for t in (getattr(fig, "_suptitle", None), getattr(fig, "_supxlabel", None),
                       getattr(fig, "_supylabel", None)) if t is not None]
    out += [("figure title", t) for t in sup]
    out += [("figure text", t) for t in fig.texts if t not in sup]
    for leg in fig.legends:
        out += [("figure legend", t) for t in leg.get_texts()]
    axes = list({id(a): a for ax in fig.axes
                 for a in (ax, *getattr(ax, "child_axes", ()))}.values())
    for k, ax in enumerate(axes):     # secondary axes (child axes) included
        tag = f"axes {k}"
        out += [(f"{tag} title", t) for t in (ax.title, ax._left_title, ax._right_title)]
        for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y")):
            out.append((f"{tag} {name} label", axis.label))
            out += [(f"{tag} {name} tick label", t) for t in _drawn_tick_labels(axis)]
            out.append((f"{tag} {name} offset", axis.get_offset_text()))
        if ax.get_legend() is not None:
            out += [(f"{tag} legend", t) for t in ax.get_legend().get_texts()]
        out += [(f"{tag} text", t) for t in ax.texts]
    return [(n, t) for n, t in out if t.get_visible() and t.get_text().strip()]


def text_overlaps(fig, pad_px: float = 0.0) -> list[tuple[str, str]]:
    """The pairs of text artists of ``fig`` (titles, axis and tick labels, offsets, legend
    entries, annotations) whose window extents overlap once the figure is drawn (by the Agg
    canvas, at the figure's dpi): ``[("axes 0 title 'A'", "axes 1 y label 'y [mm]'"), ...]``;
    empty when no two overlap. Two texts of one legend never overlap by construction and are
    not compared; ``pad_px`` shrinks each box first (anti-aliasing)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    boxes = []
    for name, t in _texts(fig):
        try:
            bb = t.get_window_extent(renderer)
        except (RuntimeError, ValueError):
            continue
        if bb.width > 0 and bb.height > 0:
            boxes.append((f"{name} {t.get_text()!r}", bb.expanded(1.0, 1.0).padded(-pad_px),
                          name.split(" legend")[0] if "legend" in name else None))
    bad = []
    for i, (ni, bi, gi) in enumerate(boxes):
        for nj, bj, gj in boxes[i + 1:]:
            if gi is not None and gi == gj:
                continue
            if bi.overlaps(bj):
                bad.append((ni, nj))
    return bad


def save_figure(fig, path: Path, dpi: int = 110, tight: bool = True) -> Path:
    """Write a matplotlib figure as PNG atomically (``bbox_inches="tight"`` unless ``tight`` is
    False) and release it."""
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, **({"bbox_inches": "tight"} if tight else {}))
    if "matplotlib.pyplot" in sys.modules:     # a pyplot figure: unregister it (no-op otherwise)
        sys.modules["matplotlib.pyplot"].close(fig)
    return atomic_write(Path(path), buf.getvalue())


class Log:
    """Stage-prefixed progress lines on stderr (silent when ``enabled`` is False)."""

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()

    def __call__(self, stage: str, msg: str) -> None:
        if self.enabled:
            dt = time.perf_counter() - self.t0
            print(f"[{dt:7.1f} s] {stage:>8}: {msg}", file=self.stream, flush=True)
