"""The pipeline: problem -> stages -> candidates -> verification -> result (docs/theory/pipeline.md).

One table of stages (:data:`STAGES`: name, package, predicate on the problem); each stage runs
through the one contract of :mod:`dfwopt.core.stage`, ``<package>.stage.run(problem, earlier,
ctx) -> StageOutcome``: it reads the problem and the outcomes of earlier stages, proposes
candidates, has each verified by a time-domain simulation, and returns its record with every
verdict. A stage with no accepted candidate returns an outcome none of whose verdicts passed
(its record and section stay in the result and the report); one whose model has no feasible
point raises :class:`~dfwopt.core.errors.InfeasibleError`. The pipeline records either in the
result (status, exit code and the failing checks as rows) and stops there, since later stages
build on earlier ones.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

from dfwopt.core import __version__
from dfwopt.core.errors import DfwoptError, InfeasibleError, VerificationError
from .problem import Problem
from dfwopt.core.recording import Log
from dfwopt.core.stage import Context, StageEntry, StageOutcome
from .sizing import SizingResult, size, verify_sizing
from dfwopt.core.verdict import Verdict

__all__ = ["Context", "StageOutcome", "StageEntry", "Result", "solve", "STAGES"]


# ----------------------------------------------------------------------------- stages
def sizing_stage(problem: Problem, earlier: dict, ctx: Context) -> StageOutcome:
    """Size the vessels and rotor (CasADi NLP), then verify by a discharge simulation, re-sizing
    for a measured shortfall (:func:`dfwopt.sizing.stage.run`)."""
    from .sizing.stage import run
    return run(problem, earlier, ctx)


def _rotor_from_sizing(sz: SizingResult):
    from .amb.model import rotor_from_sizing
    return rotor_from_sizing(sz)       # the flexible rotor with its parts (docs/theory/rotor.md)


def amb_stage(problem: Problem, earlier: dict, ctx: Context) -> StageOutcome:
    """Magnetic-bearing gains for the sized rotor (CasADi NLP + LMI certificate), verified by
    nonlinear levitation in the BHA motion of the drillstring simulator
    (:func:`dfwopt.amb.stage.run`)."""
    from .amb.stage import run
    return run(problem, earlier, ctx)


def rotordynamics_stage(problem: Problem, earlier: dict, ctx: Context) -> StageOutcome:
    """The accepted gains on the flexible rotor (Campbell diagram, critical speeds, margins),
    computed and checked in the AMB stage and reported as their own section
    (:func:`dfwopt.amb.rotordynamics.stage.run`)."""
    from .amb.rotordynamics.stage import run
    return run(problem, earlier, ctx)


#: The stages, in the order they run: name (the key in the result), package (its
#: ``stage.run`` runs it, its ``render.render_section`` writes its report section) and whether
#: the problem asks for it.
STAGES: tuple[StageEntry, ...] = (
    StageEntry("sizing", "dfwopt.sizing", lambda p: True),
    StageEntry("amb", "dfwopt.amb", lambda p: p.amb is not None),
    StageEntry("rotordynamics", "dfwopt.amb.rotordynamics", lambda p: p.amb is not None),
    StageEntry("ppmd", "dfwopt.ppmd", lambda p: p.ppmd is not None),
    StageEntry("apmd", "dfwopt.apmd", lambda p: p.apmd is not None),
    StageEntry("lateral", "dfwopt.lateral", lambda p: getattr(p, "lateral", None) is not None),
    StageEntry("catcher", "dfwopt.catcher",
               lambda p: getattr(p, "catcher", None) is not None and p.amb is not None),
)


# ----------------------------------------------------------------------------- result
@dataclass(frozen=True)
class Result:
    """The outcome of :func:`solve`; ``to_dict()`` is the CLI's JSON.

    Each stage that ran is an attribute named after it, giving the stage's typed record (its
    ``result``), whose ``design`` is the accepted design (a frozen dataclass with
    unit-suffixed fields; None when no candidate passed)::

        r = dfwopt.solve("flywheel_1kwh", quick=True)
        r.ppmd.design.mass_kg            # the accepted PPMD's mass [kg]
        r.ppmd.verdicts[0].passed        # every candidate's verdict, in the stage's order
        r.stages["ppmd"].seconds         # the outcome: record, verdicts, wall time

    A stage the problem does not ask for (or that an earlier failure stopped) raises
    AttributeError naming the stages that ran.

    Attributes
    ----------
    problem : Problem
    stages : dict of str to StageOutcome
        In the order they ran.
    status : str
        ``"ok"``, ``"verification_failed"`` or ``"infeasible"``.
    error : DfwoptError or None
    seconds : float
        Wall time [s].
    out_dir : Path or None
    quick : bool
        The run's ``quick`` setting (fewer trials, shorter simulations); in ``result.json``
        and at the top of the report.
    """

    problem: Problem
    stages: dict[str, StageOutcome]
    status: str                   #: "ok", "verification_failed" or "infeasible"
    error: DfwoptError | None = None
    seconds: float = 0.0
    out_dir: Path | None = None
    quick: bool = False

    def __getattr__(self, name: str):
        # only called when normal lookup fails: the stage names
        if name.startswith("_"):
            raise AttributeError(name)
        stages = self.__dict__.get("stages") or {}
        if name in stages:
            return stages[name].result
        if any(e.name == name for e in STAGES):
            ran = ", ".join(stages) or "none"
            raise AttributeError(f"stage {name!r} did not run (stages that ran: {ran})")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def write(self, out_dir: str | Path | None = None) -> dict[str, Path]:
        """Write ``result.json``, ``report.md`` and ``report.html`` (with figures) into
        ``out_dir`` (default: the run's output directory); each file appears whole or not at
        all (written to a temporary name, then renamed)."""
        from dfwopt.core.recording import write_json
        from .report import write_report
        out = Path(out_dir) if out_dir is not None else self.out_dir
        if out is None:
            raise ValueError("out_dir: this result has no output directory; give one")
        paths = {"json": write_json(out / "result.json", self.to_dict())}
        paths |= write_report(self, out)
        return paths

    @property
    def exit_code(self) -> int:
        return 0 if self.error is None else self.error.exit_code

    @property
    def verdicts(self) -> list[Verdict]:
        return [v for s in self.stages.values() for v in s.verdicts]

    def violations(self) -> list[dict]:
        """The failing checks of the stage that stopped the run, as constraint-table rows
        (:meth:`~dfwopt.core.verdict.Verdict.violations`; empty when it did not fail
        verification or raised without an outcome)."""
        if not isinstance(self.error, VerificationError):
            return []
        st = self.stages.get(getattr(self.error, "stage", ""))
        if st is None or st.accepted:
            return []
        return [row for v in st.verdicts for row in v.violations()]

    def reasons(self) -> list[dict]:
        """Why the stage that stopped the run failed, one row per candidate: ``stage``,
        ``candidate``, ``reason`` (its failing checks in words), ``diverged``, ``n_checks``,
        ``n_failing_checks`` and ``first_failure`` (the first failing check as a
        :meth:`~dfwopt.core.verdict.Verdict.violations` row, None when none); a stage that
        raised without an outcome gives its reasons as ``reason`` alone."""
        if not isinstance(self.error, VerificationError):
            return []
        stage = getattr(self.error, "stage", "")
        st = self.stages.get(stage)
        if st is None or st.accepted or not st.verdicts:
            return [{"stage": stage, "candidate": "", "reason": r} for r in self.error.reasons]
        return [{"stage": v.stage, "candidate": v.candidate, "reason": v.reason,
                 "diverged": bool(v.diverged), "n_checks": len(v.checks),
                 "n_failing_checks": len(v.failing),
                 "first_failure": next(iter(v.violations()), None)} for v in st.verdicts]

    def to_dict(self) -> dict:
        d: dict = {
            "dfwopt_version": __version__,
            "quick": bool(self.quick),
            "problem": {"name": self.problem.name, "path": self.problem.path,
                        "title": self.problem.meta.title},
            "status": self.status, "exit_code": self.exit_code, "wall_time_s": self.seconds,
        }
        for name, st in self.stages.items():
            d[name] = st.to_dict()
        d["verification"] = {
            "all_passed": self.error is None and all(s.accepted for s in self.stages.values()),
            "candidates": [v.to_dict() for v in self.verdicts],
        }
        if self.error is not None:
            err = {"stage": getattr(self.error, "stage", ""), "message": str(self.error)}
            if isinstance(self.error, InfeasibleError):
                # the constraint-table scheme of every stage: value keys with a "unit" beside
                err["violations"] = [{"constraint": v.name, "amount": v.amount,
                                      "unit": v.unit or "1", "detail": v.detail}
                                     for v in self.error.violations]
            if isinstance(self.error, VerificationError):
                err["reasons"] = self.reasons()
                # every candidate's failing checks, one row each (value, bound, unit, sense)
                err["violations"] = self.violations()
                change = getattr(getattr(self.stages.get(err["stage"]), "result", None),
                                 "what_to_change", ())
                if change:
                    err["what_to_change"] = [dict(x) for x in change]
            d["error"] = err
        return d


def solve(problem: Problem, *, out_dir: str | Path | None = None, seed: int = 0,
          storage: str | None = None, quick: bool = False, progress: bool | None = None) -> Result:
    """Run every stage the problem asks for, verifying every candidate.

    Parameters
    ----------
    problem : Problem
        From :func:`dfwopt.load_problem`.
    out_dir : path, optional
        Where searches keep their storage (SQLite) and stages their files; default
        ``./dfwopt-out/<problem name>``.
    seed : int
        Seed of every sampler and random disturbance (reproducible runs).
    storage : str, optional
        RDB URL for the searches (``postgresql://...``); default SQLite in ``out_dir``.
    quick : bool
        Fewer trials and shorter simulations, for a first look (``result.quick``).
    progress : bool, optional
        Progress lines on stderr; default (None): when stderr is a terminal.

    Returns
    -------
    Result
        ``result.exit_code`` is 0 only when every accepted design passed verification;
        ``result.<stage>`` is each stage's typed record (``result.ppmd.design.mass_kg``).
    """
    out = Path(out_dir) if out_dir is not None else Path("dfwopt-out") / problem.name
    out.mkdir(parents=True, exist_ok=True)
    log = Log(sys.stderr.isatty() if progress is None else progress)
    ctx = Context(out_dir=out, seed=seed, storage=storage, quick=quick, log=log)
    t0 = time.perf_counter()
    done: dict[str, StageOutcome] = {}
    status, error = "ok", None
    for entry in STAGES:
        name = entry.name
        if not entry.wanted(problem):
            continue
        ctx.log(name, "started")
        ts = time.perf_counter()
        try:
            outcome = entry.run(problem, done, ctx)
        except InfeasibleError as exc:
            status, error = "infeasible", exc
            ctx.log(name, "infeasible (see the error below)")
            break
        except VerificationError as exc:      # a stage that raises instead of returning
            status, error = "verification_failed", exc
            ctx.log(name, "verification failed (see the error below)")
            break
        done[name] = replace(outcome, name=name, seconds=time.perf_counter() - ts)
        if not done[name].accepted:
            status = "verification_failed"
            error = VerificationError(name, [f"{v.candidate}: {v.reason}"
                                             for v in done[name].verdicts])
            ctx.log(name, "no candidate passed verification (see the error below)")
            break
        ctx.log(name, f"done in {done[name].seconds:.1f} s")
    return Result(problem, done, status, error, time.perf_counter() - t0, out, quick=quick)
