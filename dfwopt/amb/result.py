"""The AMB stage's record (data only; rendered by :mod:`dfwopt.amb.render`): the accepted gain
set and every candidate with its verdict (seed sec 5.4, Table 5.7, eqs 5.2-5.3)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

__all__ = ["AMBDesign", "AMBResult"]


@dataclass(frozen=True)
class AMBDesign:
    """An accepted gain set (SI, units in the names): PD gains of the radial axes (A_x, A_y,
    B_x, B_y alike) and of the axial axis, and their equivalent stiffness and damping (eqs
    5.2, 5.3)."""

    name: str
    radial_gp: float
    radial_gd_s: float
    axial_gp: float
    axial_gd_s: float
    radial_stiffness_n_per_m: float
    radial_damping_n_s_per_m: float
    axial_stiffness_n_per_m: float
    axial_damping_n_s_per_m: float
    decay_rate_per_s: float

    @classmethod
    def from_record(cls, rec: dict) -> "AMBDesign":
        """From a candidate's entry of ``amb.candidates``."""
        r, a = rec["radial"], rec["axial"]
        return cls(rec["name"], r["gp"], r["gd_s"], a["gp"], a["gd_s"],
                   r["stiffness_n_per_m"], r["damping_n_s_per_m"], a["stiffness_n_per_m"],
                   a["damping_n_s_per_m"],
                   min(rec["decay_rate_radial_per_s"], rec["decay_rate_axial_per_s"]))

    @property
    def gains(self) -> tuple:
        """``((G_p, G_d) radial, (G_p, G_d) axial)``."""
        return (self.radial_gp, self.radial_gd_s), (self.axial_gp, self.axial_gd_s)


@dataclass(frozen=True)
class AMBResult:
    """Outcome of the AMB stage. ``to_dict()`` is the ``amb`` section of result.json.

    ``accepted`` names the accepted candidate (None when none passed: then ``radial``,
    ``axial``, ``certificate``, ``verification`` and ``sensitivity`` are empty and
    ``rotordynamics`` is None). ``verdicts`` (the :class:`~dfwopt.core.verdict.Verdict` of
    every candidate, in order), ``runs`` (the accepted candidate's simulations by scenario,
    for :func:`dfwopt.amb.figures.levitation_figures`) and ``spec`` (the ``[amb]`` section,
    for the report's reasons) are not in ``to_dict``.
    """

    accepted: str | None
    radial: dict
    axial: dict
    decay_rate_per_s: float
    certificate: dict
    verification: dict
    candidates: tuple
    sensitivity: dict
    nlp: dict
    verdicts: tuple = field(default_factory=tuple, compare=False, repr=False)
    runs: dict = field(default_factory=dict, compare=False, repr=False)
    rotordynamics: object = field(default=None, compare=False, repr=False)
    spec: Any = field(default=None, compare=False, repr=False)
    figures: Mapping[str, Path] = field(default_factory=dict, compare=False, repr=False)
    #: the accepted gains' scenarios on the rotor inside the FEM BHA (a FEM ``[drilling]
    #: model`` only; :func:`dfwopt.amb.coupled.fem_levitation`)
    fem_levitation: dict | None = None

    @property
    def design(self) -> AMBDesign | None:
        """The accepted gain set, None when no candidate passed."""
        rec = next((c for c in self.candidates if c["name"] == self.accepted), None)
        return None if rec is None else AMBDesign.from_record(rec)

    def summary(self) -> str:
        if self.accepted is None:
            return "no gain set verified: " + "; ".join(
                f"{v.candidate}: {v.reason}" for v in self.verdicts)[:300]
        r, a, c = self.radial, self.axial, self.certificate
        cert = min(c["certified_alpha_radial_per_s"], c["certified_alpha_axial_per_s"])
        return (f"{self.accepted}: radial K {r['stiffness_n_per_m']:.3g} N/m, C "
                f"{r['damping_n_s_per_m']:.3g} N s/m; axial K {a['stiffness_n_per_m']:.3g} "
                f"N/m, C {a['damping_n_s_per_m']:.3g} N s/m; decay {self.decay_rate_per_s:.3g}"
                f" 1/s, LMI-certified {cert:.3g} 1/s; peak orbit "
                f"{self.verification['peak_relative_displacement_m'] * 1e3:.3g} mm "
                f"({self.verification.get('rotor_model', 'rigid')} rotor)")

    def report(self, doc, out_dir) -> None:
        """The section (:func:`dfwopt.amb.render.render_section`)."""
        from .render import render_section
        render_section(doc, self, out_dir)

    def to_dict(self) -> dict:
        return {"accepted_candidate": self.accepted, "radial": self.radial,
                "axial": self.axial,
                "decay_rate_per_s": self.decay_rate_per_s if math.isfinite(
                    self.decay_rate_per_s) else None,
                "certificate": self.certificate, "verification": self.verification,
                "sensitivity": self.sensitivity, "nlp": self.nlp,
                "candidates": list(self.candidates),
                **({"fem_levitation": self.fem_levitation} if self.fem_levitation else {})}
