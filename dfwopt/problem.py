"""Problem files: TOML in engineering units, validated into frozen dataclasses.

A problem file has these top-level tables (every one but ``[sizing]`` optional)::

    [problem]            title, description, notes (free text for the report)
    [sizing]             envelope + flywheel requirement        (dfwopt.sizing.SizingSpec)
    [drilling]           BHA and bits, Tables 5.1-5.2           (dfwopt.models.drilling.Drilling)
    [amb]                magnetic-bearing loop, Table 5.7       (dfwopt.amb.spec.AMBSpec)
    [ppmd]               proof-mass-damper search               (dfwopt.ppmd.PPMDSpec)
    [apmd]               flywheels as active proof masses       (dfwopt.apmd.APMDSpec)
    [lateral]            lateral PPMDs and stabiliser damping   (dfwopt.lateral.LateralSpec)
    [catcher]            catcher bearings and rotor drops       (dfwopt.catcher.CatcherSpec)

Values may carry units ("9 in", "30 kpsi", "1 kWh", "30000 rpm"); bare numbers are SI. Every
mistake is a :class:`~dfwopt.core.errors.ProblemError` (``FILE: key.path: reason``, exit 2).
"""
from __future__ import annotations

import copy
import dataclasses
import difflib
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dfwopt.core.data import shipped
from dfwopt.models.drilling import Drilling
from dfwopt.core.errors import ProblemError
from dfwopt.core.schema import PlausibilityWarning, build, opt
from .sizing import SizingSpec

__all__ = ["Problem", "load_problem", "parse_problem", "shipped_problems"]


@dataclass(frozen=True)
class Meta:
    """The ``[problem]`` table: text for the report."""

    title: str = opt("", doc="one-line title")
    description: str = opt("", doc="what the design is for")
    notes: str = opt("", doc="assumptions worth stating in the report")


def _stage_sections() -> dict[str, type]:
    """The stage sections (imported here, not at module top, to keep ``import dfwopt`` light)."""
    from .amb.spec import AMBSpec
    from .apmd import APMDSpec
    from .catcher.spec import CatcherSpec
    from .lateral.spec import LateralSpec
    from .ppmd import PPMDSpec
    return {"amb": AMBSpec, "ppmd": PPMDSpec, "apmd": APMDSpec, "lateral": LateralSpec,
            "catcher": CatcherSpec}


@dataclass(frozen=True)
class Problem:
    """A validated problem. ``raw`` keeps the file's table so that :meth:`updated` can change a
    value (in engineering units) and validate again."""

    name: str
    path: str
    meta: Meta
    sizing: SizingSpec
    drilling: Drilling
    amb: Any = None
    ppmd: Any = None
    apmd: Any = None
    lateral: Any = None
    catcher: Any = None
    raw: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    def updated(self, changes: dict[str, Any]) -> "Problem":
        """A copy with dotted keys changed, e.g. ``{"sizing.flywheel.energy": "1.5 kWh"}``;
        validated like a file.

        Errors and plausibility warnings name the caller's key path, with ``updated()`` for the
        file (``updated(): sizing.flywheel.energy: ...``): the file was valid when it was
        loaded, so what fails is the change. Warnings about keys the change leaves alone were
        given when the file was loaded and are not repeated. The copy keeps the file's path.

        Raises
        ------
        ProblemError
            A key path through a value that is not a table, or a value that does not validate.
        """
        where = "updated()"
        if not isinstance(changes, dict):
            raise ProblemError(where, "<changes>", "expected a dict of dotted key paths to "
                               f"values, got {type(changes).__name__}")
        raw = copy.deepcopy(self.raw)
        for dotted, value in changes.items():
            if not isinstance(dotted, str) or not all(dotted.split(".")):
                raise ProblemError(where, str(dotted), "expected a dotted key path such as "
                                   "'sizing.flywheel.energy'")
            node = raw
            parts = dotted.split(".")
            for i, p in enumerate(parts[:-1]):
                node = node.setdefault(p, {})
                if not isinstance(node, dict):
                    raise ProblemError(where, ".".join(parts[:i + 1]),
                                       f"is not a table, so {dotted!r} cannot be set")
            node[parts[-1]] = value
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", PlausibilityWarning)
            p = parse_problem(raw, where, self.name)
        for w in caught:
            key = getattr(w.message, "key", "")
            if not isinstance(w.message, PlausibilityWarning) or any(
                    key == k or key.startswith((f"{k}.", f"{k}[")) for k in changes):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return dataclasses.replace(p, path=self.path)


def parse_problem(data: dict, file: str = "<input>", name: str | None = None) -> Problem:
    """Validate a TOML table already read into ``data``."""
    sections = {"problem": Meta, "sizing": SizingSpec, "drilling": Drilling,
                **_stage_sections()}
    if not isinstance(data, dict):
        raise ProblemError(file, "<root>", "expected a table")
    for k in data:
        if k not in sections:
            hint = difflib.get_close_matches(k, list(sections), n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise ProblemError(file, k, f"unknown section{extra}; known sections: "
                               + ", ".join(sections))
    if "sizing" not in data:
        raise ProblemError(file, "sizing", "missing required section")
    built = {k: build(cls, data.get(k, {}) if k in ("problem", "drilling") else data[k], file, k)
             for k, cls in sections.items() if k in data or k in ("problem", "drilling")}
    from .apmd.spec import check_with_drilling
    check_with_drilling(built.get("apmd"), built["drilling"], file)
    from .amb.spec import check_with_drilling as amb_with_drilling
    amb_with_drilling(built.get("amb"), built["drilling"], file)
    from .catcher.spec import check_with_amb
    check_with_amb(built.get("catcher"), built.get("amb"), file)
    return Problem(name=name or Path(file).stem, path=str(file), meta=built["problem"],
                   sizing=built["sizing"], drilling=built["drilling"], amb=built.get("amb"),
                   ppmd=built.get("ppmd"), apmd=built.get("apmd"),
                   lateral=built.get("lateral"), catcher=built.get("catcher"),
                   raw=copy.deepcopy(data))


def shipped_problems() -> dict[str, Path]:
    """Name -> path of the problems shipped with the package."""
    return shipped("problems")


def load_problem(name_or_path: str | Path) -> Problem:
    """Load a shipped problem by name (``"flywheel_1kwh"``) or a TOML file by path."""
    s = str(name_or_path)
    p = Path(s)
    known = shipped_problems()
    if p.suffix == ".toml" or p.exists() or "/" in s:
        if not p.is_file():
            raise ProblemError(s, "<file>", "no such file")
        path, name = p, p.stem
    elif s in known:
        path, name = known[s], s
    else:
        hint = difflib.get_close_matches(s, list(known), n=1)
        extra = f" (did you mean {hint[0]!r}?)" if hint else ""
        raise ProblemError(s, "<name>", f"no such problem{extra}; shipped problems: "
                           + ", ".join(known) + " (or give a path to a .toml file)")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ProblemError(str(path), "<file>", f"cannot read: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(str(path), "<toml>", f"not valid TOML: {exc}") from None
    return parse_problem(data, str(path), name)
