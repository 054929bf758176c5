"""The PPMD stage's record: candidates, the accepted design and the result (data only; rendered
by :mod:`dfwopt.ppmd.render`). :class:`PPMDResult` keeps the
:class:`~dfwopt.core.stage.StageResult` contract: ``design`` (a :class:`PPMDDesign`, None when
no candidate passed), ``verdicts``, ``figures``, ``to_dict()``, ``summary()``."""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from dfwopt.models.lumped.params import BHA, PPMD
from dfwopt.models.bits import PDCBit
from dfwopt.core.units import rad_s_to_rpm
from dfwopt.core.verdict import Verdict
from .model import ratios

__all__ = ["PPMDCandidate", "PPMDDesign", "PPMDResult", "TuningSearch", "unique_labels"]


@dataclass(frozen=True)
class PPMDCandidate:
    """One proposed PPMD (``ppmd`` None: no PPMD needed) with its linear worst case."""

    ppmd: PPMD | None
    worst_abscissa: float                    #: [1/s] over the objective's points
    worst_point: tuple[float, float]         #: (speed [rad/s], k_c [N/m])
    source: str                              #: "trial 17", "refined", "no ppmd"
    verdict: Verdict | None = None
    label: str = ""                          #: the name when it must differ from the default

    def name(self) -> str:
        """The candidate's name in verdicts and the report: ``label`` when set (the stage sets
        one to keep names unique, :func:`unique_labels`), else ``ppmd_<mass>kg_<k>N_per_m``."""
        if self.label:
            return self.label
        return self.default_name()

    def default_name(self, with_damping: bool = False) -> str:
        if self.ppmd is None:
            return "no_ppmd"
        p = self.ppmd
        return (f"ppmd_{p.mass:.0f}kg_{p.stiffness:.3g}N_per_m"
                + (f"_{p.damping:.3g}N_s_per_m" if with_damping else ""))

    def to_dict(self, bha: BHA | None = None) -> dict:
        p = self.ppmd
        d = {"mass_kg": 0.0 if p is None else p.mass,
             "stiffness_n_per_m": 0.0 if p is None else p.stiffness,
             "damping_n_s_per_m": 0.0 if p is None else p.damping}
        if p is not None and p.inertia > 0:
            d |= {"inertia_kg_m2": p.inertia,
                  "torsional_stiffness_n_m_per_rad": p.torsional_stiffness,
                  "torsional_damping_n_m_s_per_rad": p.torsional_damping}
        if p is not None and bha is not None:
            d |= ratios(bha, p)
        fin = lambda x: float(x) if math.isfinite(x) else None       # noqa: E731 (JSON)
        d |= {"worst_abscissa_per_s": fin(self.worst_abscissa),
              "worst_speed_rpm": fin(rad_s_to_rpm(self.worst_point[0])),
              "worst_formation_stiffness_n_per_m": fin(self.worst_point[1]),
              "source": self.source,
              "verified": bool(self.verdict is not None and self.verdict.passed)}
        if self.verdict is not None:
            d["verification"] = self.verdict.to_dict()
            # the failing checks as constraint-table rows (dfwopt.core.verdict.Verdict.violations)
            d["violations"] = self.verdict.violations()
        return d


@dataclass(frozen=True)
class TuningSearch:
    """The designs a search put to the simulation and what became of each: the tunings of the
    simulation-in-the-loop search (:mod:`dfwopt.ppmd.lightest`) or the verified candidates.

    ``designs``: ((mass [kg], k [N/m], c [N s/m]), ...); ``status``: each one's outcome
    (:data:`dfwopt.ppmd.lightest.TUNING_STATUS`: ``"passed"``, or where it was turned down);
    ``accepted``: the index of the accepted design among them (None: none accepted or it is
    not one of them).
    """

    kind: str                                #: "simulation_search" or "candidates"
    designs: tuple = ()
    status: tuple = ()
    accepted: int | None = None
    study: str = ""                          #: the optuna study that holds it ("" : none)
    n_simulated: int = 0                     #: simulator runs

    @property
    def n_searched(self) -> int:
        return len(self.designs)

    @property
    def n_passed(self) -> int:
        return sum(s == "passed" for s in self.status)

    def counts(self) -> dict:
        """How many designs ended at each outcome (``n_<status>``)."""
        out: dict = {}
        for s in self.status:
            out[f"n_{s}"] = out.get(f"n_{s}", 0) + 1
        return out

    def distance(self, i: int, ref: tuple) -> tuple[float, float]:
        """Relative distance of design ``i`` from ``ref`` = (mass, k, c): (|dk| / k, |dc| / c)."""
        _, k, c = self.designs[i]
        _, k0, c0 = ref
        return abs(k - k0) / k0, abs(c - c0) / c0

    def nearest_rejected(self, ref: tuple | None = None) -> dict | None:
        """The rejected design nearest ``ref`` (default the accepted one) in relative (k, c)
        distance (Euclidean in ``(dk / k, dc / c)``; same mass or not): its numbers, outcome
        and distances; None when nothing was rejected or there is no reference."""
        if ref is None:
            if self.accepted is None:
                return None
            ref = self.designs[self.accepted]
        rej = [i for i, s in enumerate(self.status) if s not in ("passed", "unverified")]
        if not rej:
            return None
        i = min(rej, key=lambda j: math.hypot(*self.distance(j, ref)))
        dk, dc = self.distance(i, ref)
        m, k, c = self.designs[i]
        return {"mass_kg": float(m), "stiffness_n_per_m": float(k),
                "damping_n_s_per_m": float(c), "rejected_by": self.status[i],
                "stiffness_relative_distance_fraction": float(dk),
                "damping_relative_distance_fraction": float(dc)}

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "n_searched": self.n_searched, "n_passed": self.n_passed,
             **self.counts(), "n_simulated": int(self.n_simulated)}
        if self.study:
            d["study"] = self.study
        d["nearest_rejected"] = self.nearest_rejected()
        return d


def unique_labels(cands) -> list[PPMDCandidate]:
    """The candidates with unique names: a name two designs share gains their damping
    (``ppmd_<mass>kg_<k>N_per_m_<c>N_s_per_m``), and one still shared an index (``_2``, ...)."""
    base = [c.default_name() for c in cands]
    names = [c.default_name(with_damping=base.count(b) > 1) for c, b in zip(cands, base)]
    out, seen = [], {}
    for c, n in zip(cands, names):
        k = seen[n] = seen.get(n, 0) + 1
        out.append(replace(c, label=n if names.count(n) == 1 else f"{n}_{k}"))
    return out


@dataclass(frozen=True)
class PPMDDesign:
    """The accepted PPMD (SI; each field's unit is its suffix). ``ppmd`` is the model's
    :class:`~dfwopt.models.lumped.params.PPMD` (None: no PPMD needed) for the linear model
    (:func:`dfwopt.models.lumped.linear.abscissa`) and the simulators."""

    name: str
    mass_kg: float
    stiffness_n_per_m: float
    damping_n_s_per_m: float
    mass_ratio: float                        #: m_f / m (seed sec 5.2)
    natural_frequency_rad_per_s: float       #: sqrt(k_f / m_f)
    damping_ratio: float                     #: c_f / (2 sqrt(k_f m_f))
    worst_abscissa_per_s: float              #: linear, over the stage's objective points
    worst_speed_rpm: float
    worst_formation_stiffness_n_per_m: float
    source: str
    inertia_kg_m2: float = 0.0               #: torsional absorber (0: none)
    torsional_stiffness_n_m_per_rad: float = 0.0
    torsional_damping_n_m_s_per_rad: float = 0.0
    ppmd: PPMD | None = field(default=None, repr=False)

    @classmethod
    def of(cls, c: PPMDCandidate, bha: BHA) -> "PPMDDesign":
        """The design of candidate ``c`` on ``bha`` (no PPMD: zero mass, stiffness, damping)."""
        p = c.ppmd
        r = ratios(bha, p) if p is not None else {}
        get = lambda attr: 0.0 if p is None else float(getattr(p, attr))   # noqa: E731
        return cls(c.name(), get("mass"), get("stiffness"), get("damping"),
                   r.get("mass_ratio", 0.0), r.get("natural_frequency_rad_per_s", 0.0),
                   r.get("damping_ratio", 0.0), float(c.worst_abscissa),
                   float(rad_s_to_rpm(c.worst_point[0])), float(c.worst_point[1]), c.source,
                   get("inertia"), get("torsional_stiffness"), get("torsional_damping"), p)


@dataclass(frozen=True)
class PPMDResult:
    """Outcome of the ppmd stage: the best verified PPMD (``best`` None and ``design`` None
    when no candidate passed), every candidate with its verdict, the study's record, the
    figures the stage drew."""

    kind: str
    margin: float                            #: [1/s]
    bha: BHA
    best: PPMDCandidate | None
    candidates: tuple[PPMDCandidate, ...]
    front: tuple[PPMDCandidate, ...]
    points: tuple[tuple[float, float], ...]  #: of the objective: (speed [rad/s], k_c [N/m])
    verification_points: tuple[tuple[float, float], ...]
    no_ppmd_worst_abscissa: float            #: [1/s]
    universal: PPMDCandidate | None          #: seed's universal tuning at the same mass
    study: dict = field(default_factory=dict)
    bit: PDCBit | None = field(default=None, repr=False, compare=False)
    #: start-up time histories without and with the best PPMD at ``history_point`` (a
    #: :class:`~dfwopt.sim.lumped.SimResult`, simulated by the stage; None when it failed,
    #: ``history_error`` then says why); drawn by the report, not in ``to_dict``
    histories: Any = field(default=None, repr=False, compare=False)
    history_point: tuple[float, float] | None = field(default=None, repr=False, compare=False)
    history_error: str = field(default="", repr=False, compare=False)
    #: basin margins of the accepted design and the seed's universal tuning (stage's
    #: ``basin_margin_record``): {"point": (speed, k_c), "best": {...}, ...}
    basin_margins: dict = field(default_factory=dict, compare=False)
    #: the disturbance set the candidates were verified under: ((name, Scenario), ...)
    scenarios: tuple = field(default=(), repr=False, compare=False)
    #: the figures the stage drew (name -> PNG; "histories": the start-up time histories)
    figures: Mapping[str, Path] = field(default_factory=dict, repr=False, compare=False)
    #: on a FEM ``[drilling] model``: the string's buckling at W_0 (:func:`fem_buckling`)
    buckling: Mapping = field(default_factory=dict, compare=False)
    #: the simulation-in-the-loop search when it ran (its tunings and their outcomes)
    simulation_search: TuningSearch | None = field(default=None, repr=False, compare=False)
    #: what the accepted design's pass rests on (model, damping, the tunings that pass, the
    #: nearest rejected one) and its FEM re-check over the structural damping
    #: (:func:`dfwopt.ppmd.robustness.robustness_record`); {} when nothing passed
    robustness: dict = field(default_factory=dict, compare=False)
    #: a failed stage: what bound the design and what to change, each suggestion verified by
    #: the stage's own searches (:func:`dfwopt.ppmd.remedy.what_to_change`)
    what_to_change: tuple = field(default=(), compare=False)
    #: the accepted design's bit-bounce bifurcations and the bare BHA's at the worst point's
    #: k_c (:func:`dfwopt.ppmd.bifurcation.bifurcation_record`); {} when not run
    bifurcation: dict = field(default_factory=dict, compare=False)

    @property
    def design(self) -> PPMDDesign | None:
        """The accepted design (None when no candidate passed its verification)."""
        return None if self.best is None else PPMDDesign.of(self.best, self.bha)

    @property
    def verdicts(self) -> tuple:
        """Every simulated candidate's verdict, in the order they were tried."""
        return tuple(c.verdict for c in self.candidates if c.verdict is not None)

    def summary(self) -> str:
        b = self.best
        if b is None:
            n = len(self.verdicts)
            return f"no PPMD passed verification ({n} candidate{'s' if n != 1 else ''} simulated)"
        p = b.ppmd
        if p is None:
            return "no PPMD needed"
        return (f"{p.mass:,.0f} kg ({p.mass / self.bha.mass:.1%} of the BHA), "
                f"k {p.stiffness:.3g} N/m, c {p.damping:.3g} N s/m; worst abscissa "
                f"{b.worst_abscissa:+.3f} 1/s over the {self.kind} objective")

    def to_dict(self) -> dict:
        """The ``ppmd`` entry of result.json (SI; keys carry units)."""
        pt = lambda p: {"speed_rpm": rad_s_to_rpm(p[0]),                 # noqa: E731
                        "formation_stiffness_n_per_m": p[1]}
        d = {"kind": self.kind, "margin_per_s": self.margin,
             "best": None if self.best is None else self.best.to_dict(self.bha),
             "no_ppmd_worst_abscissa_per_s": self.no_ppmd_worst_abscissa,
             "operating_points": [pt(p) for p in self.points],
             "verification_points": [pt(p) for p in self.verification_points],
             "candidates": [c.to_dict(self.bha) for c in self.candidates],
             "study": dict(self.study)}
        if self.front:
            d["front"] = [c.to_dict(self.bha) for c in self.front]
        if self.universal is not None:
            d["seed_universal_tuning"] = self.universal.to_dict(self.bha)
        if self.scenarios:
            d["verification_scenarios"] = [
                {"name": n, "required": sc.required, **sc.magnitudes()}
                for n, sc in self.scenarios]
        if self.simulation_search is not None:
            d["simulation_search"] = self.simulation_search.to_dict()
        if self.robustness:
            d["robustness"] = self.robustness
        if self.bifurcation:
            d["bifurcation"] = self.bifurcation
        if self.best is None:
            d["what_to_change"] = [dict(x) for x in self.what_to_change]
        bm = self.basin_margins
        if bm:
            d |= bm.get("best", {})
            d["basin_margin_point"] = pt(bm["point"])
            if "seed_universal_tuning" in bm and "seed_universal_tuning" in d:
                d["seed_universal_tuning"] |= bm["seed_universal_tuning"]
        if self.buckling:
            d["buckling"] = dict(self.buckling)
        return d


def fem_buckling(drilling, ppmd: PPMD | None = None) -> dict:
    """The ``ppmd.buckling`` entry on a FEM ``[drilling] model`` (empty on the lumped one): the
    string's critical WOB and its margin at W_0 with the PPMD's weight at its attachment
    (:func:`dfwopt.models.fem.buckling.buckling_margin`; docs/theory/fem.md)."""
    if drilling.model == "lumped":
        return {}
    from dfwopt.models.fem.assembly import Attachment
    from dfwopt.models.fem.buckling import buckling_margin
    from dfwopt.verification.disturbances import fem_ppmd_depth
    att = () if ppmd is None else (Attachment.from_ppmd(fem_ppmd_depth(drilling), ppmd),)
    return buckling_margin(drilling.fem_model(att)).to_dict() | {"model": drilling.model}
