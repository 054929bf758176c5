"""The ``[lateral]`` section of a problem file: :class:`LateralSpec` (seed sec 5.3; docs/theory/lateral.md).

SI after loading; engineering units accepted ("165 rpm", "3 deg", "600 N*s/m", "12 in"). The
BHA is a :class:`~dfwopt.models.fem.assembly.FEMSpec` (``[lateral.bha]``: collar sections from the
bit up, the stabilisers of the baseline design, the structural damping; its static axial load
is W_0 of ``[drilling.bha]`` and the mud of ``[drilling]``, ``[lateral.bha.axial_load]`` holds
only the ``geometric_stiffness`` switch); the combined
axial-lateral PPMDs of the baseline design are ``[[lateral.ppmds]]``
(:class:`~dfwopt.models.fem.assembly.Attachment`: one proof mass on axial, torsional and two
lateral spring/dampers). Their depths are the PPMD locations of the design; the design
changes each PPMD's mass, lateral stiffness and lateral damping and the (common) damping of
every stabiliser within the bounds below, keeping each PPMD's axial natural frequency and
damping ratio (its axial part is the seed's universal PPMD, sec 5.2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from dfwopt.models.fem.assembly import Attachment, AxialLoad, FEMSpec
from dfwopt.core.units import rpm_to_rad_s
from dfwopt.core.schema import opt, q

__all__ = ["LateralSpec", "LateralLimits", "bha_cg_depth"]

_RPM = rpm_to_rad_s(1.0)
_KINDS = ("forward", "backward", "rolling", "none", "mixed")


def bha_cg_depth(bha: FEMSpec) -> float:
    """Height of the centre of mass of the BHA sections above the bit [m] (drill pipe, top
    mass and attachments excluded)."""
    z0, m, mz = 0.0, 0.0, 0.0
    for s in bha.sections:
        a = math.pi / 4.0 * (s.outer_diameter**2 - s.inner_diameter**2) * s.density * s.length
        m += a
        mz += a * (z0 + 0.5 * s.length)
        z0 += s.length
    return mz / m


@dataclass(frozen=True)
class LateralLimits:
    """Failing metrics of the nonlinear verification, over the steady window of every run."""

    max_contact_fraction: float = q("1", 0.0, ge=0.0, le=1.0,
                                    doc="share of time any node is in wellbore contact")
    allowed_whirl: tuple[str, ...] = opt(["forward", "none"],
                                         doc="whirl kinds that pass (whirl.py's kinds); "
                                             "backward, rolling and mixed fail by default")
    max_bending_moment_range: float | None = q("N*m", None,
                                               doc="peak-to-peak bending moment at a "
                                                   "stabiliser (None: reported, not limited)")
    max_axial_velocity_amplitude: float = q("m/s", 0.5, doc="bit axial velocity peak-to-peak/2")

    def _check(self):
        for i, k in enumerate(self.allowed_whirl):
            if k not in _KINDS:
                yield f"allowed_whirl[{i}]", f"must be one of {', '.join(_KINDS)}, got {k!r}"


@dataclass(frozen=True)
class LateralSpec:
    """The ``[lateral]`` section (module docstring). Values the seed leaves out are stated in
    the problem file with their reasoning."""

    bha: FEMSpec = opt(doc="the FEM BHA with its baseline stabilisers (FEMSpec)")
    ppmds: tuple[Attachment, ...] = opt((), doc="baseline combined axial-lateral PPMDs; their "
                                                "depths are the design's PPMD locations")
    # the operating case
    speed: float = q("rad/s", 165.0 * _RPM, typical="top_drive_speed",
                     doc="the seed case's top-drive speed")
    speed_range: tuple[float, float] = q("rad/s", [120.0 * _RPM, 180.0 * _RPM],
                                         typical="top_drive_speed",
                                         doc="operating speeds the design must serve")
    wob_tilt: float = q("rad", math.radians(3.0), ge=0.0,
                        doc="inclination alpha of the WOB to the BHA axis (3.28), [0, 90) deg")
    unbalance: float = q("kg*m", 435.0, ge=0.0, doc="total mass unbalance m e_0 (3.4-3.5), "
                         "a uniform eccentricity e_0 of the unbalanced sections")
    unbalanced_sections: tuple[int, ...] | None = opt(None, doc="indices into bha.sections; "
                                                              "default: all")
    bit_clearance: float | None = q("m", None, ge=0.0, doc="radial clearance of the bit node; "
                                    "default: the collar's (wellbore radius - collar radius)")
    friction_regularisation: float = q("m/s", 0.05, doc="slip speed of the friction smoothing")
    wellbore_diameter: float | None = q("m", None, typical="tool_diameter",
                                        doc="default: the bit's diameter 2a")
    contact_stiffness: float = q("N/m", 1e8, ge=0.0, doc="wellbore contact stiffness K_b (3.7)")
    contact_damping: float = q("N*s/m", 0.0, ge=0.0, doc="wellbore contact damping")
    wall_friction: float = q("1", 0.3, ge=0.0, doc="sliding friction mu_w (3.8)")
    # design bounds ([low, high], sampled on a log scale)
    ppmd_mass: tuple[float, float] = q("kg", [500.0, 8000.0], doc="mass of each PPMD")
    lateral_stiffness: tuple[float, float] = q("N/m", [1e4, 1e7], ge=0.0,
                                               doc="lateral spring of each PPMD (each of x, y)")
    lateral_damping: tuple[float, float] = q("N*s/m", [1e2, 1e6], ge=0.0,
                                             doc="lateral damper of each PPMD")
    stabiliser_damping: tuple[float, float] = q("N*s/m", [600.0, 3e5], ge=0.0,
                                                doc="damping of every stabiliser")
    # linear objective
    n_objective_speeds: int = opt(31, ge=1, doc="speeds over speed_range in the objective (the "
                                              "1X resonances of the spans are sharp: 2 rpm steps)")
    orbit_target: float = q("1", 0.6, doc="linear forced orbit / clearance a candidate must "
                                          "stay under (the margin for the nonlinear effects)")
    min_buckling_margin: float = q("1", 1.0, ge=0.0, doc="critical WOB / W_0 a design's BHA "
                                   "must reach (below 1 it is buckled at W_0: no linear forced "
                                   "orbit exists; 0: no requirement)")
    # verification
    n_verify_speeds: int = opt(3, ge=1, doc="speeds over speed_range simulated per candidate "
                                            "(plus the seed speed and its linear worst speed)")
    initial: Literal["startup", "steady"] = opt("startup", doc="start of every run: 'startup' "
                                                "(at rest, top drive ramped) or 'steady'")
    ramp: float = q("s", 8.0, doc="top-drive ramp of the start-up")
    t_end: float = q("s", 20.0, doc="simulated time per run")
    window: float = q("s", 6.0, doc="steady window at the end of each run (metrics)")
    limits: LateralLimits = opt(LateralLimits)
    # search effort
    n_trials: int = opt(300, ge=1, doc="trials of the search (quick: a fifth, at least 60)")
    n_verify: int = opt(4, ge=1, doc="candidates simulated (lightest, least damped, best, ...)")

    def _check(self):
        if not self.wob_tilt < math.pi / 2:
            yield "wob_tilt", (f"must be in [0, 90) deg, got {math.degrees(self.wob_tilt):.6g} "
                               "deg")
        L = self.bha.bha_length
        for i, s in enumerate(self.bha.stabilisers):
            if not 0.0 <= s.depth <= L * (1 + 1e-12):
                yield f"bha.stabilisers[{i}].depth", (f"{s.depth:g} m is outside the BHA "
                                                      f"(0-{L:g} m above the bit)")
        for i, p in enumerate(self.ppmds):
            if not 0.0 <= p.depth <= L * (1 + 1e-12):
                yield f"ppmds[{i}].depth", (f"{p.depth:g} m is outside the BHA "
                                            f"(0-{L:g} m above the bit)")
            if not p.mass > 0:
                yield f"ppmds[{i}].mass", f"must be > 0, got {p.mass!r}"
        for i, k in enumerate(self.unbalanced_sections or ()):
            if not 0 <= k < len(self.bha.sections):
                yield f"unbalanced_sections[{i}]", (f"{k!r} is not a section index in "
                                                    f"[0, {len(self.bha.sections) - 1}]")
        if self.bha.attachments:
            yield "bha.attachments", "put the PPMDs in [[lateral.ppmds]] (the design changes them)"
        load = self.bha.axial_load
        for key, where in (("static_load", "[drilling.bha] static_load"),
                           ("mud_density", "[drilling] mud_density")):
            if getattr(load, key) != getattr(AxialLoad(), key):
                yield f"bha.axial_load.{key}", (f"the lateral stage loads its BHA with {where}; "
                                                "state it there")
        if not self.bha.stabilisers:
            yield "bha.stabilisers", "at least one stabiliser is needed (its damping is designed)"
        for key in ("speed_range", "ppmd_mass", "lateral_stiffness", "lateral_damping",
                    "stabiliser_damping"):
            lo, hi = getattr(self, key)
            if not 0 < lo < hi:
                yield key, f"bounds must satisfy 0 < low < high, got [{lo:g}, {hi:g}]"
        if not self.window < self.t_end:
            yield "window", f"must be < t_end ({self.t_end:g} s), got {self.window:g} s"
        if not self.orbit_target <= 1.0:
            yield "orbit_target", f"must be <= 1 (a share of the clearance), got {self.orbit_target:g}"
        if self.wellbore_diameter is not None:
            dmax = max(s.outer_diameter for s in self.bha.sections)
            if not self.wellbore_diameter > dmax:
                yield "wellbore_diameter", (f"must exceed the largest collar OD ({dmax:g} m), "
                                            f"got {self.wellbore_diameter:g} m")

    @property
    def cg_depth(self) -> float:
        """Height of the BHA's centre of mass above the bit [m]."""
        return bha_cg_depth(self.bha)

    @property
    def unbalanced_mass(self) -> float:
        """Mass of the unbalanced sections [kg]."""
        which = range(len(self.bha.sections)) if self.unbalanced_sections is None else \
            self.unbalanced_sections
        return float(sum(math.pi / 4 * (s.outer_diameter**2 - s.inner_diameter**2) * s.density
                         * s.length for k, s in enumerate(self.bha.sections) if k in which))

    @property
    def eccentricity(self) -> float:
        """Uniform eccentricity e_0 [m] of the unbalanced sections giving ``unbalance``."""
        return self.unbalance / self.unbalanced_mass

    def hole_diameter(self, bit_radius: float) -> float:
        """Wellbore diameter [m]: as given, else the bit's diameter ``2 a``."""
        return self.wellbore_diameter if self.wellbore_diameter is not None else 2.0 * bit_radius
