"""The lateral stage's record (data only; rendered by :mod:`dfwopt.lateral.render`).
:class:`LateralResult` keeps the :class:`~dfwopt.core.stage.StageResult` contract: ``design``
(a :class:`LateralVerifiedDesign`, None when no candidate passed), ``verdicts``, ``figures``,
``to_dict()``, ``summary()``."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from dfwopt.core.units import rad_s_to_rpm
from .model import LateralDesign
from .search import LateralCandidate

__all__ = ["LateralResult", "LateralVerifiedDesign"]


@dataclass(frozen=True)
class LateralVerifiedDesign:
    """The accepted lateral design (seed sec 5.3; SI, each field's unit is its suffix): the
    damping of every stabiliser and the PPMDs (``ppmds``: the model's attachments, with depth,
    mass and lateral spring/damper), with its linear worst 1X orbit. ``design`` is the model's
    :class:`~dfwopt.lateral.model.LateralDesign` for the linear model and the FEM simulator."""

    name: str
    source: str
    stabiliser_damping_n_s_per_m: float
    total_ppmd_mass_kg: float
    linear_orbit_over_clearance: float
    linear_worst_speed_rpm: float
    ppmds: tuple = ()
    design: LateralDesign | None = field(default=None, repr=False)

    @classmethod
    def of(cls, c: LateralCandidate) -> "LateralVerifiedDesign":
        d = c.design
        return cls(c.name(), c.source, float(d.stabiliser_damping), float(d.total_mass),
                   float(c.orbit_ratio), float(rad_s_to_rpm(c.worst_speed)), tuple(d.ppmds), d)


@dataclass(frozen=True)
class LateralResult:
    """Outcome of the lateral stage.

    ``chosen`` is the first verified candidate in the order lightest, least damped, balanced,
    smallest orbit (None when none verified); ``lightest`` / ``least_damped`` the lightest and
    the least-damped *verified* designs; ``seed`` the seed's values (the problem file's
    stabilisers and PPMDs) through the same linear model and verification.
    """

    chosen: LateralCandidate | None
    lightest: LateralCandidate | None
    least_damped: LateralCandidate | None
    seed: LateralCandidate
    candidates: tuple[LateralCandidate, ...]
    front: tuple[LateralCandidate, ...]
    objective_speeds: tuple[float, ...]               #: [rad/s]
    verification_speeds: tuple[float, ...]            #: [rad/s], before each candidate's own
    orbit_target: float
    initial: str
    cg_depth: float                                   #: [m]
    speed: float = 0.0                                #: the seed case's speed [rad/s]
    study: dict = field(default_factory=dict)
    performance: dict = field(default_factory=dict)
    #: the BHA without PPMDs: its BucklingMargin at W_0 (None: not computed)
    bare_buckling: Any = None
    #: the seed's and the chosen design's simulations (for the orbit figures; not in to_dict)
    histories: Any = field(default=None, repr=False, compare=False)
    #: the figures the stage drew (name -> PNG: "orbits")
    figures: Mapping[str, Path] = field(default_factory=dict, repr=False, compare=False)
    figure_error: str = field(default="", repr=False, compare=False)   #: why none was drawn

    @property
    def design(self) -> LateralVerifiedDesign | None:
        """The accepted design (None when no candidate passed its verification)."""
        return None if self.chosen is None else LateralVerifiedDesign.of(self.chosen)

    @property
    def verdicts(self) -> tuple:
        return tuple(c.verdict for c in self.candidates if c.verdict is not None)

    @property
    def reported(self) -> LateralCandidate:
        """The design whose BHA the result describes: the chosen one, else the seed's values."""
        return self.chosen if self.chosen is not None else self.seed

    def buckling_dict(self) -> dict:
        """The ``lateral.buckling`` entry: the reported design's BHA
        (:class:`~dfwopt.models.fem.buckling.BucklingMargin`), which design that is, and the
        bare BHA's critical WOB."""
        c = self.reported
        if c.buckling is None:
            return {}
        d = c.buckling.to_dict() | {"design": "chosen" if c is self.chosen else "seed values"}
        if self.bare_buckling is not None:
            b = self.bare_buckling.to_dict()
            d |= {"without_ppmds_critical_wob_n": b["critical_wob_n"],
                  "without_ppmds_margin_ratio": b["margin_ratio"]}
        return d

    def summary(self) -> str:
        """One line for the report's design summary."""
        c = self.chosen
        if c is None:
            n = len(self.verdicts)
            return f"no lateral design passed verification ({n} candidate{'s' if n != 1 else ''})"
        d = c.design
        return (f"stabiliser damping {d.stabiliser_damping:,.0f} N s/m, {len(d.ppmds)} PPMD(s) "
                f"of {d.total_mass:,.0f} kg in all; linear orbit {c.orbit_ratio:.3f} of the "
                f"clearance ({c.source})")

    def to_dict(self) -> dict:
        """The ``lateral`` entry of result.json (SI; keys carry units)."""
        c = self.chosen
        d: dict = {}
        if c is not None:
            dd = c.to_dict()
            d["stabiliser_damping_n_s_per_m"] = dd["stabiliser_damping_n_s_per_m"]
            d["total_ppmd_mass_kg"] = dd["total_ppmd_mass_kg"]
            d["ppmds"] = dd["ppmds"]
            d["source"] = c.source
            d["linear_orbit_over_clearance"] = c.orbit_ratio
            d["verification"] = dict(c.verdict.to_dict(), runs=dd.get("runs", []))
        else:
            d["stabiliser_damping_n_s_per_m"] = None
            d["ppmds"] = []
            d["verification"] = {"passed": False,
                                 "reason": "no candidate passed the nonlinear simulation"}
        d |= {"lightest_verified": None if self.lightest is None else self.lightest.to_dict(),
              "least_damped_verified": None if self.least_damped is None
              else self.least_damped.to_dict(),
              "seed_values": self.seed.to_dict(),
              "candidates": [x.to_dict() for x in self.candidates],
              "front": [{"total_ppmd_mass_kg": x.design.total_mass,
                         "stabiliser_damping_n_s_per_m": x.design.stabiliser_damping,
                         "linear_orbit_over_clearance": x.orbit_ratio, "source": x.source}
                        for x in self.front],
              "objective_speeds_rpm": [rad_s_to_rpm(w) for w in self.objective_speeds],
              "verification_speeds_rpm": [rad_s_to_rpm(w) for w in self.verification_speeds],
              "orbit_target": self.orbit_target, "initial": self.initial,
              "cg_depth_m": self.cg_depth, "seed_speed_rpm": rad_s_to_rpm(self.speed), "study": dict(self.study),
              "performance": dict(self.performance)}
        b = self.buckling_dict()
        if b:
            d["buckling"] = b
        return d
