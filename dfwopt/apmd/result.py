"""The APMD stage's record: candidates, the accepted design and the result (data only; rendered
by :mod:`dfwopt.apmd.render`). :class:`APMDResult` keeps the
:class:`~dfwopt.core.stage.StageResult` contract: ``design`` (an :class:`APMDDesign`, None when
no candidate passed), ``verdicts``, ``figures``, ``to_dict()``, ``summary()``."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from dfwopt.core.units import rad_s_to_rpm
from .model import ModuleLoop

__all__ = ["APMDCandidate", "APMDDesign", "APMDResult"]


@dataclass(frozen=True)
class APMDCandidate:
    """A proposed APMD: ``n_modules`` modules with axial gains ``gp``, ``gd``."""

    name: str
    n_modules: int
    gp: float
    gd: float
    module_mass: float
    abscissa: float                 #: linear model [1/s]
    source: str
    loop: ModuleLoop = field(repr=False, compare=False, default=None)

    def to_dict(self, bha_mass: float) -> dict:
        return {"name": self.name, "n_modules": self.n_modules, "gp": self.gp, "gd_s": self.gd,
                "module_mass_kg": self.module_mass,
                "total_mass_kg": self.n_modules * self.module_mass,
                "mass_ratio": self.n_modules * self.module_mass / bha_mass,
                "stiffness_n_per_m": self.loop.stiffness,
                "damping_n_s_per_m": self.loop.damping,
                "abscissa_per_s": self.abscissa, "source": self.source}


@dataclass(frozen=True)
class APMDDesign:
    """The accepted APMD (seed sec 5.5; SI, each field's unit is its suffix): ``n_modules``
    flywheel modules on axial gains ``gp`` [-], ``gd_s`` [s]; the equivalent bearing stiffness
    and damping per module (eqs 5.2-5.3). ``loop`` is the module's
    :class:`~dfwopt.apmd.model.ModuleLoop` for the linear model and the simulator."""

    name: str
    n_modules: int
    gp: float
    gd_s: float
    module_mass_kg: float
    total_mass_kg: float
    mass_ratio: float                #: all modules / BHA
    stiffness_n_per_m: float         #: K_AMB per module, eq 5.2
    damping_n_s_per_m: float         #: C_AMB per module, eq 5.3
    abscissa_per_s: float            #: linear model, at the design point
    source: str
    loop: ModuleLoop | None = field(default=None, repr=False)

    @classmethod
    def of(cls, c: APMDCandidate, bha_mass: float) -> "APMDDesign":
        d = c.to_dict(bha_mass)
        return cls(c.name, int(c.n_modules), float(c.gp), float(c.gd), float(c.module_mass),
                   float(d["total_mass_kg"]), float(d["mass_ratio"]),
                   float(d["stiffness_n_per_m"]), float(d["damping_n_s_per_m"]),
                   float(c.abscissa), c.source, c.loop)


@dataclass(frozen=True)
class APMDResult:
    """The APMD stage's decision: the accepted design (or None), every candidate's verdict, and
    what the report draws (the bare BHA's and every candidate's simulated histories)."""

    best: APMDCandidate | None
    candidates: tuple
    verdicts: tuple
    bare_abscissa: float            #: linear model of the bare BHA [1/s]
    bare_amplitude: float           #: simulated axial velocity amplitude of the bare BHA [m/s]
    dominant_frequency: float       #: of the bare BHA's bit-bounce [rad/s]
    design_point: tuple             #: (speed [rad/s], k_c [N/m])
    bha_mass: float                 #: [kg]
    metrics: dict                    #: name -> per-candidate dict of simulated peaks
    study: dict
    vibration_limit: float = 1e-3   #: the verification's axial velocity amplitude limit [m/s]
    margin: float = 0.0             #: required abscissa <= -margin [1/s]
    #: no-module onset speed of the bare BHA, and with the seed design's modules added rigidly
    #: (unsprung) [rad/s] (docs/theory/drillstring.md: stable above it)
    onset_speed: float = float("nan")
    onset_speed_seed_rigid: float = float("nan")
    catcher_clearance: float = float("nan")      #: [m]
    current_limit: float = float("nan")          #: I_sat [A]
    voltage_limit: float = float("nan")          #: [V]
    bare_history: Any = field(default=None, repr=False, compare=False)   #: SimResult
    histories: dict = field(default_factory=dict, repr=False, compare=False)  #: name -> SimResult
    #: the disturbance set the candidates were verified under, in the order of their runs:
    #: ((name, required), ...); a history's runs follow this order
    scenarios: tuple = ()
    #: the figures the stage drew (name -> PNG: "velocities", "amb")
    figures: Mapping[str, Path] = field(default_factory=dict, repr=False, compare=False)
    figure_error: str = field(default="", repr=False, compare=False)  #: why none were drawn
    #: the drilling model the deciding ``verdicts`` ran on ("lumped", "fem_bha",
    #: "fem_drillstring"); on a FEM the lumped verification's verdicts of the same candidates
    #: (``lumped_verdicts``; ``metrics`` and ``histories`` are the lumped runs'), the FEM's
    #: metrics per candidate (``fem_metrics``: ``simulated``, ``module_depths_m``) and its
    #: set-up and wall times (``fem_info``)
    model: str = "lumped"
    lumped_verdicts: tuple = ()
    fem_metrics: dict = field(default_factory=dict)
    fem_info: dict = field(default_factory=dict)

    @property
    def on_fem(self) -> bool:
        """Whether the deciding verdicts ran on a FEM model."""
        return self.model != "lumped"

    @property
    def lumped(self) -> tuple:
        """The lumped verification's verdicts (the deciding ones on the lumped model)."""
        return self.lumped_verdicts if self.on_fem else tuple(self.verdicts)

    def simulated(self, name: str, label: str, model: str | None = None) -> dict | None:
        """The metrics of candidate ``name`` under scenario ``label`` on ``model`` ("lumped"
        or the FEM's name; default the deciding model), or None."""
        model = self.model if model is None else model
        src = self.metrics if model == "lumped" else self.fem_metrics
        return src.get(name, {}).get("simulated", {}).get(label)

    @property
    def design(self) -> APMDDesign | None:
        """The accepted design (None when no candidate passed its verification)."""
        return None if self.best is None else APMDDesign.of(self.best, self.bha_mass)

    @property
    def required_scenarios(self) -> tuple[str, ...]:
        """The scenarios a candidate must pass (the others are simulated and reported)."""
        return tuple(n for n, req in self.scenarios if req)

    @property
    def primary_scenario(self) -> str | None:
        """The scenario the report's before/after figure shows: ``steady`` when the set has
        it, else the first required one (None: no scenario)."""
        names = [n for n, _ in self.scenarios]
        if "steady" in names:
            return "steady"
        return (self.required_scenarios or names or (None,))[0]

    def summary(self) -> str:
        if self.best is None:
            return "no APMD design verified"
        b = self.best
        return (f"{b.n_modules} x {b.module_mass:.0f} kg modules, G_p {b.gp:.4g}, G_d "
                f"{b.gd:.3g} s (K {b.loop.stiffness:.3g} N/m, C {b.loop.damping:.3g} N s/m), "
                f"abscissa {b.abscissa:+.3f} 1/s")

    def to_dict(self) -> dict:
        cands = []
        for c, v in zip(self.candidates, self.verdicts):
            d = c.to_dict(self.bha_mass)
            d |= self.metrics.get(c.name, {})
            d["verified"] = bool(v.passed)
            d["verification"] = v.to_dict()
            if self.on_fem:
                lv = self.lumped_verdicts[len(cands)]
                d["lumped_verified"] = bool(lv.passed)
                d["lumped_verification"] = lv.to_dict()
            cands.append(d)
        return {"best": None if self.best is None else next(
                    c for c in cands if c["name"] == self.best.name),
                "candidates": cands,
                "design_point": {"speed_rpm": rad_s_to_rpm(self.design_point[0]),
                                 "formation_stiffness_n_per_m": self.design_point[1],
                                 "bha_mass_kg": self.bha_mass},
                "bare_bha": {"abscissa_per_s": self.bare_abscissa,
                             "axial_velocity_amplitude_m_per_s": self.bare_amplitude,
                             "dominant_frequency_rad_per_s": self.dominant_frequency,
                             "onset_speed_rpm": rad_s_to_rpm(self.onset_speed),
                             "onset_speed_seed_modules_rigid_rpm":
                                 rad_s_to_rpm(self.onset_speed_seed_rigid)},
                "study": self.study, "model": self.model,
                **({"fem_verification": self._fem_dict()} if self.on_fem else {})}

    def _fem_dict(self) -> dict:
        """``apmd.fem_verification``: the FEM's verdict and metrics per candidate, the modules'
        heights above the bit and the set-up."""
        return {**self.fem_info,
                "candidates": [{"name": c.name, "n_modules": c.n_modules,
                                "verified": bool(v.passed), "verification": v.to_dict(),
                                **self.fem_metrics.get(c.name, {})}
                               for c, v in zip(self.candidates, self.verdicts)]}
