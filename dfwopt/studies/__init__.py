"""Study reports: reproducible parameter studies run by ``dfwopt study NAME``.

A study is a definition file ``studies/NAME.toml``::

    [study]
    module = "stability_chart"      # dfwopt.studies.<module>
    title = "Stability chart (seed Fig 5.16)"
    [params]                        # passed to the module's run() as a dict
    speeds_rpm = [40, 200, 1201]

and a module ``dfwopt/studies/<module>.py`` with::

    def run(out_dir: pathlib.Path, params: dict, quick: bool = False) -> dict

that writes its CSV, PNG and ``report.md`` into ``out_dir`` and returns a JSON-able summary
(keys with unit suffixes). Modules know nothing of the CLI.
"""
from __future__ import annotations

import importlib
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .._data import shipped
from ..errors import ProblemError

__all__ = ["StudyDef", "definitions", "load", "run_study", "grid"]


@dataclass(frozen=True)
class StudyDef:
    name: str
    path: Path
    module: str
    title: str
    params: dict


def load(name_or_path: str) -> StudyDef:
    p = Path(name_or_path)
    defs = shipped("studies")
    if p.suffix == ".toml" and p.exists():
        path = p
    elif name_or_path in defs:
        path = defs[name_or_path]
    else:
        import difflib
        hint = difflib.get_close_matches(name_or_path, list(defs), n=1)
        extra = f" (did you mean {hint[0]!r}?)" if hint else ""
        raise ProblemError(name_or_path, "study", f"no such study{extra}; known: "
                           + ", ".join(defs))
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(str(path), "<toml>", f"not valid TOML: {exc}") from None
    unknown = set(data) - {"study", "params"}
    if unknown:
        raise ProblemError(str(path), sorted(unknown)[0], "unknown key; known keys: params, study")
    st = data.get("study", {})
    if "module" not in st:
        raise ProblemError(str(path), "study.module", "missing required key")
    return StudyDef(name=path.stem, path=path, module=st["module"],
                    title=st.get("title", path.stem), params=data.get("params", {}))


def grid(spec, name: str):
    """``numpy.linspace`` of a study parameter written ``[start, stop, count]``; a ValueError
    naming the parameter when it is not (count an integer >= 2, stop > start)."""
    import numpy as np
    if isinstance(spec, (list, tuple)) and len(spec) == 3 and float(spec[2]).is_integer() \
            and int(spec[2]) >= 2 and float(spec[1]) > float(spec[0]):
        return np.linspace(float(spec[0]), float(spec[1]), int(spec[2]))
    raise ValueError(f"{name}: expected [start, stop, count >= 2], got {spec!r}")


def definitions() -> dict[str, Path]:
    return shipped("studies")


def run_study(defn: StudyDef, out_dir: Path, quick: bool = False) -> dict:
    mod = importlib.import_module(f"{__name__}.{defn.module}")
    out_dir.mkdir(parents=True, exist_ok=True)
    return mod.run(out_dir, dict(defn.params), quick=quick)
