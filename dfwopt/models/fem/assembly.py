"""Finite-element model of the BHA and the drillstring (seed sec 3.5, Fig 3.17; docs/theory/fem.md).

Collar (and optional drill-pipe) sections are meshed with the 12-DOF Timoshenko shaft element of
:mod:`dfwopt.models.timoshenko` (bar axially, shaft torsionally, Timoshenko beam laterally,
gyroscopic coupling at the spin) and assembled by its one assembler
(:func:`dfwopt.models.timoshenko.assemble`, which the flexible rotor uses too); stabilisers,
point masses, proof-mass attachments (PPMDs), the top boundary and the damping are added, and
the model can be reduced (modal or Craig-Bampton) for the linear delay model
(:mod:`dfwopt.models.fem.linear`) and the compiled simulator.

Frame, nodes and DOFs
---------------------
* Global z along the well axis pointing **downhole** (towards the rock), x and y lateral,
  right-handed. ``u_z`` > 0 is motion into the rock (the lumped model's x, seed eq 3.3) and
  ``theta_z`` > 0 is the drilling rotation (clockwise seen from the surface: the lumped
  model's phi); the spin Omega > 0 about +z enters as ``Omega G q'``.
* Node 0 is the bit; nodes are numbered upwards, ``node_depths`` [m] is the height above the
  bit ("depth measured upward from the bit"), so the top node has the largest depth. Sections
  are listed from the bit up: the BHA ``sections`` first, then the ``drill_pipe``.
* Each node has the six DOFs of :data:`dfwopt.models.timoshenko.DOF_NAMES`
  ``[u_x, u_y, u_z, theta_x, theta_y, theta_z]``; a proof mass (:class:`Attachment`) has its own
  DOFs (``u_z`` axially, ``theta_z`` torsionally, ``u_x``, ``u_y`` laterally, each only where it
  is sprung). Constrained DOFs (laterally pinned ends, the top drive's clamp) are eliminated:
  :meth:`FEMModel.dof` maps ``(node, name)`` to the model's index and ``dof_map`` holds -1 for
  an eliminated DOF.

Equations: ``M q'' + (C + Omega G) q' + K q = f`` (SI: m, rad, N, N m). Along a straight string
the axial, torsional and lateral DOFs are uncoupled in M, C and K (G couples only the two lateral
planes); the bit law couples axial and torsion, the contact (in the simulator) couples lateral
back into them. ``dof_direction`` labels every DOF (:data:`AXIAL`, :data:`TORSIONAL`,
:data:`LATERAL`) so the linear model can work on the axial-torsional part alone.

Boundary conditions
-------------------
* Bit (node 0): free axially and torsionally (the bit law acts there); laterally pinned by
  default (the bit is held in its own gauge hole), or ``bit_lateral = "free"``.
* Top, without drill pipe: the seed's lumped substitute of the drill pipes (sec 3.5) at the top
  node of the BHA: an added ``mass``/``inertia``, a torsional spring ``K_T`` to the top drive
  (speed controlled: its angle is Omega t, so the spring is grounded in the perturbation) and a
  torsional damper ``C_T`` (absolute, as in the lumped model, Table 5.1: 600 N m/rad,
  500 N m s/rad). With drill pipe: the top drive clamps the top node torsionally (speed
  control); ``top.torsional_*`` are then not assembled (the damping policy,
  :mod:`dfwopt.models.fem.damping`, spreads that C_T along the string as torsional mud).
* Axially the top hangs from the hook: ``hook_stiffness = 0`` (default) leaves it free with the
  hook load, so the whole string translating is a rigid mode (as in the lumped model,
  :mod:`dfwopt.models.lumped.linear`); a soft spring removes that mode (its anchor moves at the
  ROP in steady drilling). :meth:`FEMModel.static_forces` returns gravity plus the hook load
  such that the static WOB is W_0. Laterally the top is pinned by default (the drill pipe
  above centres it).

Stabilisers, point masses, attachments
--------------------------------------
Each sits at a node: a feature depth that is not on the mesh splits its element (unless it is
within 5 % of an element length of a node, where it snaps to that node; ``station_depths``,
the bearing stations of rotor modules, never snap). A stabiliser is a
lateral spring/damper to the wellbore in both x and y; with ``clearance = 0`` it is always in
contact and part of K and C, with ``clearance > 0`` it is a contact element left out of K and C
(the simulator applies it when the lateral displacement exceeds the clearance; its arrays are in
:class:`FEMModel`).

Damping (the seed states none; docs/theory/fem.md: it decides the FEM onset)
----------------------------------------------------------------------------
:class:`Damping` states it explicitly. ``kind = "stiffness"`` (default): ``C = beta K_e`` with
``beta = 2 zeta / omega_1`` so that the mode at ``frequency_hz`` (default the string's own
first flexible axial mode) has damping ratio zeta; K_e is the elastic stiffness of the elements
only. Stiffness-proportional damping grows with frequency, which is how material and joint
damping of steel strings behaves to first order, and it leaves the rigid modes undamped.
``"rayleigh"``: ``alpha M + beta K_e`` with zeta at two frequencies (the mass term damps the
rigid axial translation absolutely); ``"modal"``: zeta on every flexible mode; ``"none"``. Mud
damping per unit length (axial, torsional, lateral viscous, consistent distribution) adds to
it; it damps rigid motion too. Which damping a model of dfwopt gets is one rule,
:class:`dfwopt.models.fem.damping.DampingPolicy` (the FEM-BHA's first flexible axial mode as
the reference of every model, the lumped C_T as torsional mud along a drillstring): the seed
helpers and the ``[drilling]`` FEM models use it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import scipy.linalg as sla

from dfwopt.core.schema import opt, q
from dfwopt.models import timoshenko
from dfwopt.models.timoshenko import (DOF_NAMES, distributed_matrix, element_matrices,
    section_properties)
from dfwopt.models.lumped.params import PPMD
from dfwopt.core.units import IN

__all__ = ["Section", "Stabiliser", "PointMass", "Attachment", "LumpedTop", "Damping",
           "AxialLoad", "FEMSpec", "TABLE_5_1_STATIC_LOAD", "DEFAULT_MUD_DENSITY", "GRAVITY",
           "FEMModel", "ReducedModel", "assemble", "lumped_equivalent_section",
           "drill_pipe_length", "seed_bha_spec", "seed_drillstring_spec", "default_cutoff_hz",
           "first_flexible_hz",
           "AXIAL", "TORSIONAL", "LATERAL", "STEEL"]

#: Direction codes of :attr:`FEMModel.dof_direction`.
AXIAL, TORSIONAL, LATERAL = 0, 1, 2
_DIRECTIONS = {"axial": AXIAL, "torsional": TORSIONAL, "lateral": LATERAL}
_DIR_OF = {"u_x": LATERAL, "u_y": LATERAL, "u_z": AXIAL, "theta_x": LATERAL,
           "theta_y": LATERAL, "theta_z": TORSIONAL}
#: Steel collar/pipe properties used by default (docs/theory/fem.md: G = 79.3 GPa).
STEEL = dict(youngs_modulus=207e9, shear_modulus=79.3e9, density=7850.0)
_SNAP = 0.05


# --------------------------------------------------------------------------------------------
# specification (frozen dataclasses: the [drilling.fem] section of a problem file)
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Section:
    """A uniform collar or drill-pipe section, meshed with ``n_elements`` equal elements."""

    outer_diameter: float = q("m", doc="OD")
    inner_diameter: float = q("m", ge=0.0, doc="ID (mud bore)")
    length: float = q("m", doc="section length")
    n_elements: int = opt(4, ge=1, doc="number of Timoshenko elements")
    youngs_modulus: float = q("Pa", STEEL["youngs_modulus"], doc="E")
    shear_modulus: float = q("Pa", STEEL["shear_modulus"], doc="G")
    density: float = q("kg/m^3", STEEL["density"], doc="rho")
    shear_coefficient: float | None = q("1", None, doc="kappa (default Cowper 1966)")
    name: str = opt("steel", doc="label of the material/section")

    def _check(self):
        return _check_section(self, "")


@dataclass(frozen=True)
class Stabiliser:
    """Lateral spring/damper to the wellbore at ``depth`` above the bit (both x and y)."""

    depth: float = q("m", ge=0.0, doc="height above the bit")
    stiffness: float = q("N/m", ge=0.0, doc="lateral stiffness")
    damping: float = q("N*s/m", 0.0, ge=0.0, doc="lateral damping")
    clearance: float = q("m", 0.0, ge=0.0, doc="radial clearance; 0 = always in contact")


@dataclass(frozen=True)
class PointMass:
    """A rigid mass at a node (subs, MWD tools, a rigidly mounted flywheel module)."""

    depth: float = q("m", ge=0.0, doc="height above the bit")
    mass: float = q("kg", ge=0.0)
    polar_inertia: float = q("kg*m^2", 0.0, ge=0.0, doc="about the string axis (gyroscopic)")
    diametral_inertia: float = q("kg*m^2", 0.0, ge=0.0, doc="about a lateral axis")


@dataclass(frozen=True)
class Attachment:
    """A proof mass on springs/dampers to a node (PPMD, seed eqs 3.29-3.32; lateral PPMD sec 5.3).

    The proof mass gets its own DOF in each direction in which it is sprung (stiffness or
    damping > 0); in a direction with neither it rides rigidly with the node (its mass, or its
    ``inertia`` torsionally, is added to the node).
    """

    depth: float = q("m", ge=0.0, doc="height above the bit")
    mass: float = q("kg", doc="proof mass m_f")
    axial_stiffness: float = q("N/m", 0.0, ge=0.0, doc="k_f")
    axial_damping: float = q("N*s/m", 0.0, ge=0.0, doc="c_f")
    inertia: float = q("kg*m^2", 0.0, ge=0.0, doc="torsional inertia J_f")
    torsional_stiffness: float = q("N*m/rad", 0.0, ge=0.0, doc="k_fT")
    torsional_damping: float = q("N*m*s/rad", 0.0, ge=0.0, doc="c_fT")
    lateral_stiffness: float = q("N/m", 0.0, ge=0.0, doc="lateral spring (each of x, y)")
    lateral_damping: float = q("N*s/m", 0.0, ge=0.0, doc="lateral damper (each of x, y)")

    @classmethod
    def from_ppmd(cls, depth: float, ppmd: PPMD, lateral_stiffness: float = 0.0,
                  lateral_damping: float = 0.0) -> "Attachment":
        """The lumped model's :class:`~dfwopt.models.lumped.params.PPMD` at ``depth`` [m]."""
        return cls(depth=depth, mass=ppmd.mass, axial_stiffness=ppmd.stiffness,
                   axial_damping=ppmd.damping, inertia=ppmd.inertia,
                   torsional_stiffness=ppmd.torsional_stiffness,
                   torsional_damping=ppmd.torsional_damping,
                   lateral_stiffness=lateral_stiffness, lateral_damping=lateral_damping)


@dataclass(frozen=True)
class LumpedTop:
    """The seed's lumped substitute of the drill pipes at the top node (Table 5.1 defaults)."""

    mass: float = q("kg", 0.0, ge=0.0, doc="added mass at the top node")
    inertia: float = q("kg*m^2", 0.0, ge=0.0, doc="added polar inertia at the top node")
    torsional_stiffness: float = q("N*m/rad", 600.0, ge=0.0, doc="K_T to the top drive")
    torsional_damping: float = q("N*m*s/rad", 500.0, ge=0.0, doc="C_T (absolute)")


@dataclass(frozen=True)
class Damping:
    """Structural and mud damping, stated explicitly (module docstring).

    Default: stiffness-proportional, 5 % at the string's own first flexible axial mode. The
    seed gives no value; 1-5 % is the range usually assumed for drillstring axial/torsional
    modes (steel's material loss is below 1 %; threaded connections, the mud inside and
    outside and wall contact add to it). docs/theory/fem.md shows the FEM onset moves from
    ~190-200 rpm (1 %) to ~90-100 rpm (5 %): state the value used in every problem file and
    show the sensitivity. The models dfwopt builds get theirs from
    :class:`dfwopt.models.fem.damping.DampingPolicy` (the same reference for every model).
    """

    kind: Literal["stiffness", "rayleigh", "modal", "none"] = opt("stiffness")
    ratio: float = q("1", 0.05, ge=0.0, doc="damping ratio zeta")
    frequency_hz: float | None = q("Hz", None, doc="reference frequency (default: the first "
                                                    "flexible axial mode)")
    second_frequency_hz: float | None = q("Hz", None, doc="rayleigh: second frequency with "
                                                           "zeta (default 5 x the first)")
    axial_mud: float = q("N*s/m^2", 0.0, ge=0.0, doc="viscous mud damping per unit length")
    torsional_mud: float = q("N*m*s/(rad*m)", 0.0, ge=0.0, doc="per unit length")
    lateral_mud: float = q("N*s/m^2", 0.0, ge=0.0, doc="per unit length (each of x, y)")

    def _check(self):
        if self.kind not in ("stiffness", "rayleigh", "modal", "none"):
            return [("kind", f"must be 'stiffness', 'rayleigh', 'modal' or 'none', "
                             f"got {self.kind!r}")]
        return []


#: W_0 of Table 5.1 [N], the default static WOB of an :class:`AxialLoad` (and of
#: :class:`dfwopt.models.lumped.params.BHA`)
TABLE_5_1_STATIC_LOAD = 100e3
#: Default drilling-mud density [kg/m^3]: 10 lb/gal, a common water-based mud (the seed states
#: none)
DEFAULT_MUD_DENSITY = 1200.0
#: Gravity of the static load distribution [m/s^2] (:meth:`FEMModel.static_forces`' default)
GRAVITY = 9.81


@dataclass(frozen=True)
class AxialLoad:
    """The static axial load the geometric (axial-load, P-delta) stiffness is assembled from.

    The string stands on the bit with the static WOB ``static_load`` (W_0) and hangs from the
    hook above; along it the *effective* axial force (Lubinski 1950: the pipe's true force plus
    the mud pressures on its ends; for mud of one density inside and outside, the force that
    decides lateral stability) falls from W_0 at the bit by the buoyed weight of everything
    below: ``C(h) = W_0 - integral_0^h g (rho - rho_mud) A dh'`` minus the buoyed weight of the
    point masses and proof masses below h (each taken at the density of its section).
    Compression below the neutral point ``h_n`` (``W_0 / w_b`` on a uniform string of buoyed
    weight ``w_b`` per metre), tension above. Each element gets the force at its mid-length
    (exact for the mean of the linear variation along it) in
    :func:`dfwopt.models.timoshenko.geometric_stiffness`. docs/theory/fem.md.

    ``geometric_stiffness = false`` assembles the unloaded string (the golden data of ROSS and
    the independent FEM compare with that).
    """

    geometric_stiffness: bool = opt(True, doc="assemble the axial-load (P-delta) stiffness")
    static_load: float = q("N", TABLE_5_1_STATIC_LOAD, ge=0.0,
                           doc="static WOB W_0 at the bit (default Table 5.1's 100 kN)")
    mud_density: float = q("kg/m^3", DEFAULT_MUD_DENSITY, ge=0.0, typical=(500.0, 3000.0),
                           doc="drilling-mud density (buoyancy of the string)")

    def _check(self):
        out = []
        for name in ("static_load", "mud_density"):
            v = getattr(self, name)
            if not _num(v) or not math.isfinite(v) or v < 0:
                out.append((name, f"must be a finite number >= 0, got {v!r}"))
        if not isinstance(self.geometric_stiffness, bool):
            out.append(("geometric_stiffness", f"must be true or false, got "
                                               f"{self.geometric_stiffness!r}"))
        return out


@dataclass(frozen=True)
class FEMSpec:
    """A finite-element BHA (and optional drill pipe): the ``[drilling.fem]`` section."""

    sections: tuple[Section, ...] = opt(doc="BHA collar sections from the bit up")
    drill_pipe: tuple[Section, ...] = opt((), doc="drill-pipe sections above the BHA, bottom "
                                                  "up; empty: the lumped substitute (top)")
    top: LumpedTop = opt(LumpedTop)
    hook_stiffness: float = q("N/m", 0.0, ge=0.0, doc="axial spring to the hook (0: free)")
    bit_lateral: Literal["pinned", "free"] = opt("pinned")
    top_lateral: Literal["pinned", "free"] = opt("pinned")
    stabilisers: tuple[Stabiliser, ...] = opt(())
    point_masses: tuple[PointMass, ...] = opt(())
    attachments: tuple[Attachment, ...] = opt(())
    station_depths: tuple[float, ...] = opt((), doc="heights above the bit [m] that must be "
                                            "nodes (the bearing stations of rotor modules)")
    damping: Damping = opt(Damping)
    axial_load: AxialLoad = opt(AxialLoad, doc="static axial load of the geometric stiffness")

    def _check(self):
        return _check_spec(self)

    @property
    def bha_length(self) -> float:
        """Length of the BHA sections [m]."""
        return float(sum(s.length for s in self.sections))

    @property
    def length(self) -> float:
        """Bit to top [m] (BHA plus drill pipe)."""
        return self.bha_length + float(sum(s.length for s in self.drill_pipe))


# --------------------------------------------------------------------------------------------
# validation: (key, reason) pairs, raised as ValueError("key: reason") by assemble()
# --------------------------------------------------------------------------------------------

def _num(x):
    return isinstance(x, (int, float, np.floating, np.integer)) and not isinstance(x, bool)


def _check_section(s, p):
    out = []
    for name in ("outer_diameter", "length", "youngs_modulus", "shear_modulus", "density"):
        v = getattr(s, name)
        if not _num(v) or not math.isfinite(v) or v <= 0:
            out.append((f"{p}{name}", f"must be a finite number > 0, got {v!r}"))
    d = s.inner_diameter
    if not _num(d) or not math.isfinite(d) or d < 0:
        out.append((f"{p}inner_diameter", f"must be a finite number >= 0, got {d!r}"))
    elif not out and not d < s.outer_diameter:
        out.append((f"{p}inner_diameter", f"must be < outer_diameter ({s.outer_diameter:g} m), "
                                          f"got {d:g} m"))
    n = s.n_elements
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        out.append((f"{p}n_elements", f"must be a positive integer, got {n!r}"))
    if s.shear_coefficient is None and not out:
        nu = s.youngs_modulus / (2.0 * s.shear_modulus) - 1.0
        if not -1.0 < nu <= 0.5:
            out.append((f"{p}shear_modulus", f"E/(2G) - 1 = {nu:.4g} is not a Poisson ratio in "
                                             "(-1, 0.5]"))
    elif s.shear_coefficient is not None and (not _num(s.shear_coefficient)
                                              or not s.shear_coefficient > 0):
        out.append((f"{p}shear_coefficient", f"must be > 0, got {s.shear_coefficient!r}"))
    return out


def _check_nonneg(obj, p, names):
    out = []
    for name in names:
        v = getattr(obj, name)
        if not _num(v) or not math.isfinite(v) or v < 0:
            out.append((f"{p}{name}", f"must be a finite number >= 0, got {v!r}"))
    return out


def _check_spec(spec):
    out = []
    if not isinstance(spec.sections, (tuple, list)) or not spec.sections:
        return [("sections", "at least one BHA section is needed")]
    for group in ("sections", "drill_pipe"):
        for i, s in enumerate(getattr(spec, group)):
            if not isinstance(s, Section):
                out.append((f"{group}[{i}]", f"must be a Section, got {type(s).__name__}"))
                continue
            out += _check_section(s, f"{group}[{i}].")
    if out:
        return out
    top = spec.length
    for group, names in (("stabilisers", ("stiffness", "damping", "clearance")),
                         ("point_masses", ("mass", "polar_inertia", "diametral_inertia")),
                         ("attachments", ("mass", "axial_stiffness", "axial_damping", "inertia",
                                          "torsional_stiffness", "torsional_damping",
                                          "lateral_stiffness", "lateral_damping"))):
        for i, f in enumerate(getattr(spec, group)):
            p = f"{group}[{i}]."
            dp = f.depth
            if not _num(dp) or not math.isfinite(dp):
                out.append((f"{p}depth", f"must be a finite number, got {dp!r}"))
            elif dp < 0:
                out.append((f"{p}depth", f"{dp:g} m is below the bit (depth is measured upward "
                                         "from the bit, >= 0)"))
            elif dp > top * (1 + 1e-12):
                out.append((f"{p}depth", f"{dp:g} m is above the top of the string "
                                         f"({top:g} m above the bit)"))
            out += _check_nonneg(f, p, names)
            if group == "attachments" and not out:
                if not f.mass > 0:
                    out.append((f"{p}mass", f"must be > 0, got {f.mass!r}"))
                if (f.torsional_stiffness > 0 or f.torsional_damping > 0) and not f.inertia > 0:
                    out.append((f"{p}inertia", "a torsional spring/damper needs an inertia > 0"))
    for i, dp in enumerate(spec.station_depths):
        if not _num(dp) or not math.isfinite(dp) or not 0 <= dp <= top * (1 + 1e-12):
            out.append((f"station_depths[{i}]", f"must be a height in [0, {top:g}] m above the "
                                               f"bit, got {dp!r}"))
    out += _check_nonneg(spec.top, "top.", ("mass", "inertia", "torsional_stiffness",
                                            "torsional_damping"))
    out += _check_nonneg(spec, "", ("hook_stiffness",))
    for name in ("bit_lateral", "top_lateral"):
        if getattr(spec, name) not in ("pinned", "free"):
            out.append((name, f"must be 'pinned' or 'free', got {getattr(spec, name)!r}"))
    if not isinstance(spec.axial_load, AxialLoad):
        out.append(("axial_load", f"must be an AxialLoad, got {type(spec.axial_load).__name__}"))
    else:
        out += [(f"axial_load.{k}", r) for k, r in spec.axial_load._check()]
    dmp = spec.damping
    out += [(f"damping.{k}", r) for k, r in dmp._check()]
    out += _check_nonneg(dmp, "damping.", ("ratio", "axial_mud", "torsional_mud", "lateral_mud"))
    for name in ("frequency_hz", "second_frequency_hz"):
        v = getattr(dmp, name)
        if v is not None and (not _num(v) or not v > 0 or not math.isfinite(v)):
            out.append((f"damping.{name}", f"must be a finite number > 0, got {v!r}"))
    return out


# --------------------------------------------------------------------------------------------
# geometry helpers
# --------------------------------------------------------------------------------------------

def lumped_equivalent_section(mass: float = 87_000.0, inertia: float = 415.0,
                              inner_diameter: float = 3.0 * IN, n_elements: int = 16,
                              density: float = STEEL["density"],
                              youngs_modulus: float = STEEL["youngs_modulus"],
                              shear_modulus: float = STEEL["shear_modulus"]) -> Section:
    """A uniform collar with the lumped model's mass m and polar inertia J (docs/theory/fem.md).

    ``J/m = (D^2 + d^2)/8`` fixes the OD for a given bore d, and ``m = rho pi/4 (D^2 - d^2) L``
    the length. Table 5.1 (87 t, 415 kg m^2) with a 3 in bore in steel: 7.08 in x 3 in,
    531.6 m.
    """
    m = float(mass)
    J = float(inertia)
    d = float(inner_diameter)
    if not m > 0:
        raise ValueError(f"mass: must be > 0, got {mass!r}")
    if not J > 0:
        raise ValueError(f"inertia: must be > 0, got {inertia!r}")
    D2 = 8.0 * J / m - d * d
    if not D2 > d * d:
        raise ValueError(f"inner_diameter: {d:g} m is too large for J/m = {J / m:.4g} m^2 "
                         f"(needs d^2 < 4 J/m)")
    D = math.sqrt(D2)
    L = m / (density * math.pi / 4.0 * (D2 - d * d))
    return Section(outer_diameter=D, inner_diameter=d, length=L, n_elements=n_elements,
                   youngs_modulus=youngs_modulus, shear_modulus=shear_modulus, density=density,
                   name="lumped-equivalent collar")


def drill_pipe_length(torsional_stiffness: float = 600.0, outer_diameter: float = 5.0 * IN,
                      inner_diameter: float = 4.276 * IN,
                      shear_modulus: float = STEEL["shear_modulus"]) -> float:
    """Length [m] of drill pipe with ``G J / L`` = the lumped K_T (1,570 m for 5 x 4.276 in)."""
    _, _, J = section_properties(outer_diameter, inner_diameter)
    return shear_modulus * J / float(torsional_stiffness)


def seed_bha_spec(n_elements: int = 32, damping: Damping | None = None, **kwargs) -> FEMSpec:
    """FEM-BHA consistent with the lumped Table 5.1 model: a 7.08 x 3 in steel collar of 87 t
    and 415 kg m^2 (531.6 m), the lumped top (K_T 600 N m/rad, C_T 500 N m s/rad), hook free.
    32 elements (16.6 m) converge the onset to 0.3 % at 5 % damping (16 elements: 1 %; 1 %
    damping needs about 48); ``kwargs`` go to :class:`FEMSpec` (stabilisers, attachments).
    ``damping`` default: the policy of :mod:`dfwopt.models.fem.damping` (5 % at this collar's
    first flexible axial mode).
    """
    sec = lumped_equivalent_section(n_elements=n_elements)
    if damping is not None:
        return FEMSpec(sections=(sec,), damping=damping, **kwargs)
    from dfwopt.models.fem.damping import DampingPolicy     # it assembles: imported late
    return DampingPolicy().spec((sec,), **kwargs)


def seed_drillstring_spec(n_elements: int = 32, n_pipe_elements: int = 48,
                          damping: Damping | None = None, **kwargs) -> FEMSpec:
    """FEM drillstring: the :func:`seed_bha_spec` collar plus 5 x 4.276 in steel drill pipe of
    the length giving G J / L = 600 N m/rad (1,570 m; tool joints not modelled), the top drive
    clamping the top torsionally, hook free. ``damping`` default: the policy of
    :mod:`dfwopt.models.fem.damping` (5 % at the FEM-BHA's first flexible axial mode, the
    lumped C_T along the string as torsional mud)."""
    sec = lumped_equivalent_section(n_elements=n_elements)
    L = drill_pipe_length()
    pipe = Section(outer_diameter=5.0 * IN, inner_diameter=4.276 * IN, length=L,
                   n_elements=n_pipe_elements, name="5 in drill pipe")
    if damping is not None:
        return FEMSpec(sections=(sec,), drill_pipe=(pipe,), damping=damping, **kwargs)
    from dfwopt.models.fem.damping import DampingPolicy     # it assembles: imported late
    return DampingPolicy().spec((sec,), drill_pipe=(pipe,), **kwargs)


def default_cutoff_hz(max_speed_rpm: float = 300.0, n_blades: int = 8) -> float:
    """Default modal cut-off [Hz]: three times the blade-passing frequency at the top speed.

    The drilling excitations are 0-5 Hz, mass unbalance at 1X (<= 5 Hz at 300 rpm), and the bit
    excites at multiples of n x the rotary speed; the PDC delay's destabilising lobes lie at
    ``w tau = (2k + 1) pi``, i.e. at odd multiples of half the blade-passing frequency
    ``n Omega / 2``, and the stiff rock spring k_c (134 MN/m, about the axial stiffness of one
    16 m collar element) makes the bit's local high-frequency dynamics matter: with light
    structural damping a mode well above the drilling band is what goes unstable first. Keeping
    modes to 3 n Omega (120 Hz for 8 blades at 300 rpm) converges the onset speed and the first
    five frequencies to 0.5 % with Craig-Bampton at 1 % and at 5 % damping (tests; 60 Hz is
    enough at 5 %, not at 1 %). Plain modal truncation lacks the static correction at the bit
    and needs about twice the cut-off for the same accuracy.
    """
    return 3.0 * n_blades * float(max_speed_rpm) / 60.0


# --------------------------------------------------------------------------------------------
# the assembled model
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ReducedModel:
    """A reduced model ``M_r eta'' + (C_r + Omega G_r) eta' + K_r eta = T^T f``, ``q = T eta``.

    All arrays are C-contiguous float64 (for compiled kernels).

    Attributes
    ----------
    M, C, K, G : (r, r) ndarray
        Reduced mass, damping, stiffness, gyroscopic (per unit spin) matrices.
    T : (n, r) ndarray
        Physical DOFs = T @ reduced coordinates (n = ``model.n_dof``).
    bit_rows : (2, r) ndarray
        Rows of T for the bit's axial (u_z) and torsional (theta_z) DOFs; a zero row where the
        direction was left out.
    lateral_rows : (n_nodes, 2, r) ndarray
        Rows of T for each node's u_x, u_y (zero rows for eliminated or left-out DOFs).
    n_rigid : int
        Rigid-body modes of the reduced model (the full model's, within the directions kept).
    rigid_modes : (r, n_rigid) ndarray
        Their reduced coordinates.
    method : str
        "modal" or "craig_bampton".
    cutoff_hz : float
        Frequency cut-off used (inf when ``n_modes`` decided).
    frequencies_hz : (k,) ndarray
        Undamped natural frequencies of the kept flexible modes (modal) or of the kept
        fixed-interface modes (Craig-Bampton), ascending: the last k reduced coordinates.
    boundary : (b,) ndarray of int
        Physical DOFs kept exactly (Craig-Bampton): the first b reduced coordinates are their
        values (modal: the first ``n_rigid`` coordinates are the rigid modes).
    dofs : (n_kept,) ndarray of int
        Physical DOFs in the directions kept.
    coordinate_direction : (r,) ndarray of int8
        :data:`AXIAL`, :data:`TORSIONAL` or :data:`LATERAL` per reduced coordinate (each
        direction is reduced on its own, so no coordinate mixes them).
    model : FEMModel
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    G: np.ndarray
    T: np.ndarray
    bit_rows: np.ndarray
    lateral_rows: np.ndarray
    n_rigid: int
    rigid_modes: np.ndarray
    method: str
    cutoff_hz: float
    frequencies_hz: np.ndarray
    boundary: np.ndarray
    dofs: np.ndarray
    coordinate_direction: np.ndarray
    model: "FEMModel"

    @property
    def size(self) -> int:
        return self.M.shape[0]

    def natural_frequencies_hz(self, k: int | None = None) -> np.ndarray:
        """Undamped, non-spinning natural frequencies [Hz] of the reduced model (rigid = 0)."""
        w2 = sla.eigh(self.K, self.M, eigvals_only=True)
        f = np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi)
        f[:self.n_rigid] = 0.0
        return f if k is None else f[:k]


@dataclass(frozen=True, eq=False)
class FEMModel:
    """An assembled finite-element string (module docstring for frame, DOFs and BCs).

    Attributes
    ----------
    spec : FEMSpec
    M, K, C, G : (n, n) ndarray
        Physical mass, stiffness, damping and gyroscopic (per unit spin) matrices, C-contiguous
        float64 (n is small: 6 per node).
    node_depths : (n_nodes,) ndarray
        Height of each node above the bit [m]; node 0 is the bit.
    node_outer_diameters : (n_nodes,) ndarray
        Largest OD of the elements meeting at the node [m] (wellbore clearance).
    element_nodes : (n_el, 2) ndarray of int
        Lower and upper node of each element.
    dof_map : (n_nodes, 6) ndarray of int
        Model index of each node's DOF (:data:`DOF_NAMES` order), -1 if eliminated.
    dof_labels : tuple of str
        "node<i>.<name>" or "attachment<j>.<name>" per model DOF.
    dof_direction : (n,) ndarray of int8
        :data:`AXIAL`, :data:`TORSIONAL` or :data:`LATERAL` per DOF.
    bit_axial, bit_torsional : int
        Model indices of the bit's u_z and theta_z.
    top_node : int
    lateral_dofs : (n_nodes, 2) ndarray of int
        u_x, u_y index of each node (-1 if pinned), for wellbore contact.
    stabiliser_nodes : (s,) ndarray of int
    stabiliser_stiffness, stabiliser_damping, stabiliser_clearance : (s,) ndarray
        Per stabiliser; those with clearance 0 are in K and C, the others are not.
    attachment_nodes : (a,) ndarray of int
    attachment_dofs : tuple of dict
        Per attachment, ``{"u_z": i, "theta_z": j, "u_x": k, "u_y": l}`` for its own DOFs.
    point_mass_nodes : (p,) ndarray of int
    n_rigid : int
        Rigid-body modes (null space of K).
    rigid_modes : (n, n_rigid) ndarray
        Mass-orthonormal rigid modes.
    damping_reference_hz : float
        The frequency at which the damping ratio was set (nan for kind "none").
    rayleigh : tuple of float
        (alpha [1/s], beta [s]) of the structural damping (0, 0 unless stiffness/rayleigh).
    """

    spec: FEMSpec
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    G: np.ndarray
    node_depths: np.ndarray
    node_outer_diameters: np.ndarray
    element_nodes: np.ndarray
    dof_map: np.ndarray
    dof_labels: tuple
    dof_direction: np.ndarray
    bit_axial: int
    bit_torsional: int
    top_node: int
    lateral_dofs: np.ndarray
    stabiliser_nodes: np.ndarray
    stabiliser_stiffness: np.ndarray
    stabiliser_damping: np.ndarray
    stabiliser_clearance: np.ndarray
    attachment_nodes: np.ndarray
    attachment_dofs: tuple
    point_mass_nodes: np.ndarray
    n_rigid: int
    rigid_modes: np.ndarray
    damping_reference_hz: float
    rayleigh: tuple
    _gravity_load: np.ndarray = field(repr=False, default=None)
    axial_compression: np.ndarray = field(repr=False, default=None)
    geometric_per_wob: np.ndarray = field(repr=False, default=None)
    geometric_weight: np.ndarray = field(repr=False, default=None)
    node_buoyancy: np.ndarray = field(repr=False, default=None)
    _element_geometric: tuple = field(repr=False, default=())

    # ---- the static axial load and its geometric stiffness ---------------------------------
    @property
    def static_load(self) -> float:
        """W_0 [N] of the static axial load (``spec.axial_load.static_load``)."""
        return float(self.spec.axial_load.static_load)

    @property
    def has_geometric_stiffness(self) -> bool:
        """Whether K contains the axial-load (P-delta) stiffness of :attr:`static_load`."""
        return bool(self.spec.axial_load.geometric_stiffness)

    @property
    def geometric_stiffness(self) -> np.ndarray:
        """The geometric stiffness in K [N/m, N, N m]: ``W_0 K_W + K_B`` (zero when switched
        off), with ``K_W`` = :attr:`geometric_per_wob` (per newton of WOB, negative
        semi-definite: compression) and ``K_B`` = :attr:`geometric_weight` (the tension of the
        buoyed weight, positive semi-definite)."""
        if not self.has_geometric_stiffness:
            return np.zeros_like(self.K)
        return self.static_load * self.geometric_per_wob + self.geometric_weight

    def buoyed_weight(self, mass: float, node: int) -> float:
        """Buoyed weight [N] of ``mass`` [kg] at ``node`` (at the density of its section,
        :class:`AxialLoad`)."""
        return GRAVITY * float(mass) * float(self.node_buoyancy[int(node)])

    def geometric_per_weight_at(self, node: int) -> np.ndarray:
        """Change of the geometric stiffness per newton of buoyed weight added at ``node``
        [1/m, 1, m]: the elements above the node carry that much less compression (the
        elements below are unchanged). A proof mass of a design adds
        ``buoyed_weight(m, node) * geometric_per_weight_at(node)`` to K without re-assembly.
        """
        out = np.zeros_like(self.K)
        for e in range(int(node), len(self._element_geometric)):
            full = np.r_[self.dof_map[e + 1], self.dof_map[e]]      # element node 1 = upper
            keep = np.flatnonzero(full >= 0)
            out[np.ix_(full[keep], full[keep])] += self._element_geometric[e][np.ix_(keep, keep)]
        return out

    def neutral_point(self, static_load: float | None = None, point_weights=()) -> float:
        """Height above the bit [m] where the static effective axial force changes from
        compression to tension (:class:`AxialLoad`): ``W_0 / w_b`` on a uniform string;
        ``inf`` when the whole string is in compression (or ``static_load`` is inf), 0 when
        none of it is. ``static_load``: another WOB [N] than the model's W_0 (the compression
        shifts by the difference everywhere); ``point_weights``: ``(node, weight [N])`` pairs
        added to the model's (a design's proof masses: the elements above each carry that
        much less compression)."""
        shift = 0.0 if static_load is None else float(static_load) - self.static_load
        if not math.isfinite(shift):
            return math.inf
        c = self.axial_compression + shift            # (n_el, 2): lower, upper end
        for node, w in point_weights:
            c[int(node):] -= float(w)
        z = self.node_depths
        for e in range(c.shape[0]):
            lo, hi = c[e]
            if lo <= 0.0:
                return float(z[e])
            if hi <= 0.0:
                return float(z[e] + (z[e + 1] - z[e]) * lo / (lo - hi))
        return math.inf

    # ---- indexing --------------------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    @property
    def n_nodes(self) -> int:
        return self.node_depths.shape[0]

    def dof(self, node: int, name: str) -> int:
        """Model index of DOF ``name`` (one of :data:`DOF_NAMES`) of ``node``."""
        if name not in DOF_NAMES:
            raise ValueError(f"name: must be one of {', '.join(DOF_NAMES)}, got {name!r}")
        if isinstance(node, bool) or not isinstance(node, (int, np.integer)) or \
                not 0 <= node < self.n_nodes:
            raise ValueError(f"node: must be an integer in [0, {self.n_nodes - 1}], got {node!r}")
        i = int(self.dof_map[node, DOF_NAMES.index(name)])
        if i < 0:
            raise ValueError(f"node: DOF {name} of node {node} is constrained (eliminated)")
        return i

    def node_at(self, depth: float) -> int:
        """The node nearest to ``depth`` [m above the bit]."""
        return int(np.argmin(np.abs(self.node_depths - float(depth))))

    def dofs_in(self, directions=("axial", "torsional", "lateral")) -> np.ndarray:
        """Model indices of the DOFs in the given directions (sorted)."""
        codes = [_direction(d) for d in _as_tuple(directions, "directions")]
        return np.flatnonzero(np.isin(self.dof_direction, codes))

    def _n_rigid_in(self, idx) -> int:
        return int(_rigid_in(self, idx).sum())

    # ---- physical summaries ----------------------------------------------------------------
    def _rigid_vector(self, code: int) -> np.ndarray:
        e = np.zeros(self.n_dof)
        e[self.dof_direction == code] = 1.0
        return e

    @property
    def total_mass(self) -> float:
        """Mass moved by a rigid axial translation [kg] (string, point masses, attachments)."""
        e = self._rigid_vector(AXIAL)
        return float(e @ self.M @ e)

    @property
    def polar_inertia(self) -> float:
        """Polar inertia turned by a rigid rotation [kg m^2]."""
        e = self._rigid_vector(TORSIONAL)
        return float(e @ self.M @ e)

    def natural_frequencies_hz(self, directions=("axial", "torsional", "lateral"),
                               k: int | None = None) -> np.ndarray:
        """Undamped, non-spinning natural frequencies [Hz] (rigid modes as 0), ascending."""
        idx = self.dofs_in(directions)
        w2 = sla.eigh(self.K[np.ix_(idx, idx)], self.M[np.ix_(idx, idx)], eigvals_only=True)
        f = np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi)
        f[:self._n_rigid_in(idx)] = 0.0
        return f if k is None else f[:k]

    def first_flexible_hz(self, direction: str = "axial") -> float:
        """First flexible natural frequency [Hz] in one direction (undamped, not spinning):
        :func:`first_flexible_hz` past the model's own rigid modes in that direction."""
        idx = self.dofs_in((direction,))
        sub = np.ix_(idx, idx)
        return first_flexible_hz(self.M[sub], self.K[sub], self._n_rigid_in(idx))

    def static_forces(self, static_load: float, gravity: float = 9.81) -> np.ndarray:
        """Constant load vector [N, N m]: gravity plus the hook load at the top node such that
        the static weight on bit is ``static_load`` W_0 (the bit law supplies the WOB).

        Gravity acts along +z (down) with consistent nodal loads; the hook force is
        ``W_0 - total weight`` on the top node's u_z (negative: it pulls up). With
        ``gravity = 0`` the whole W_0 is applied at the top node (the lumped model's view).
        """
        W0 = float(static_load)
        if not math.isfinite(W0) or W0 < 0:
            raise ValueError(f"static_load: must be a finite number >= 0, got {static_load!r}")
        g = float(gravity)
        if not math.isfinite(g) or g < 0:
            raise ValueError(f"gravity: must be a finite number >= 0, got {gravity!r}")
        f = g * self._gravity_load
        f[self.dof(self.top_node, "u_z")] += W0 - f.sum()
        return f

    # ---- reduction -------------------------------------------------------------------------
    def reduce(self, n_modes: int | None = None, cutoff_hz: float | None = None,
               method: str = "craig_bampton", keep=("bit",),
               directions=("axial", "torsional", "lateral")) -> ReducedModel:
        """Reduce to the modes that matter.

        Parameters
        ----------
        n_modes : int, optional
            Number of flexible modes kept (modal: all rigid modes plus the n_modes lowest
            flexible ones; Craig-Bampton: the n_modes lowest fixed-interface modes).
        cutoff_hz : float, optional
            Keep modes up to this frequency [Hz]. With neither given the default is
            :func:`default_cutoff_hz` (120 Hz: three times the blade-passing frequency of an
            8-blade bit at 300 rpm). With both, the fewer modes.
        method : "craig_bampton" or "modal"
            Craig-Bampton (default) keeps the ``keep`` DOFs exactly (static constraint modes
            plus fixed-interface modes), so the point flexibility at the bit, which the stiff
            rock spring k_c probes, is exact at any cut-off. "modal": mass-normalised undamped
            modes (rigid first).
        keep : sequence
            Craig-Bampton boundary: "bit" (the bit's u_z and theta_z), "contact" (u_x, u_y of
            every node), "stabilisers" (u_x, u_y of the stabiliser nodes), or model DOF indices.
        directions : sequence of "axial", "torsional", "lateral"
            Directions kept (exact: they are uncoupled in M, C, K); the axial-torsional linear
            model needs only ("axial", "torsional").

        Returns
        -------
        ReducedModel
        """
        return _reduce(self, n_modes, cutoff_hz, method, keep, directions)


def _as_tuple(x, name):
    if isinstance(x, str):
        return (x,)
    try:
        return tuple(x)
    except TypeError:
        raise ValueError(f"{name}: expected a sequence, got {x!r}") from None


def _direction(d) -> int:
    if d not in _DIRECTIONS:
        raise ValueError(f"directions: must be among 'axial', 'torsional', 'lateral', got {d!r}")
    return _DIRECTIONS[d]


def _rigid_in(model, idx) -> np.ndarray:
    """Mask of the model's rigid modes that live in the DOFs ``idx`` (directions uncoupled)."""
    if model.n_rigid == 0:
        return np.zeros(0, bool)
    out = np.ones(model.n_dof, bool)
    out[idx] = False
    R = model.rigid_modes
    return np.abs(R[out]).max(axis=0, initial=0.0) <= 1e-12 * np.abs(R).max(axis=0)


# --------------------------------------------------------------------------------------------
# assembly
# --------------------------------------------------------------------------------------------

def _mesh(spec: FEMSpec):
    """Node depths and, per element, its section; feature depths become nodes."""
    secs = list(spec.sections) + list(spec.drill_pipe)
    z = [0.0]
    el_sec = []
    for k, s in enumerate(secs):
        z0 = z[-1]
        for j in range(1, s.n_elements + 1):
            z.append(z0 + s.length * j / s.n_elements)
            el_sec.append(k)
    z = np.array(z)
    el_sec = list(el_sec)
    feats = ([f.depth for f in spec.stabilisers] + [f.depth for f in spec.point_masses]
             + [f.depth for f in spec.attachments] + list(spec.station_depths))
    exact = set(float(x) for x in spec.station_depths)
    for d in sorted(set(float(x) for x in feats)):
        e = int(np.clip(np.searchsorted(z, d) - 1, 0, len(z) - 2))
        le = z[e + 1] - z[e]
        snap = 1e-9 * max(le, 1.0) if d in exact else _SNAP * le  # stations are never moved
        if min(abs(d - z[e]), abs(z[e + 1] - d)) <= snap:
            continue
        z = np.insert(z, e + 1, d)
        el_sec.insert(e + 1, el_sec[e])
    return z, np.array(el_sec), secs


def assemble(spec: FEMSpec) -> FEMModel:
    """Mesh and assemble a :class:`FEMSpec` into a :class:`FEMModel` (module docstring).

    Steps: the mesh (:func:`_mesh`), the DOF layout (:func:`_dof_layout`), the Timoshenko
    elements and the mud through :func:`dfwopt.models.timoshenko.assemble`
    (:func:`_elements`), the point masses, attachments, stabilisers and top boundary
    (:func:`_features`), the elimination of the constrained DOFs, the structural damping
    (:func:`_structural_damping`) and the rigid modes (:func:`_rigid_modes`).

    Raises
    ------
    ValueError
        ``"key: reason"`` for input that cannot be meshed (ID >= OD, zero length, a feature
        below the bit or above the top, a node count that is not a positive integer, ...).
    """
    if not isinstance(spec, FEMSpec):
        raise ValueError(f"spec: must be a FEMSpec, got {type(spec).__name__}")
    problems = _check_spec(spec)
    if problems:
        k, r = problems[0]
        raise ValueError(f"{k}: {r}")
    z, el_sec, secs = _mesh(spec)
    n_nodes = len(z)
    lay = _dof_layout(spec, z)
    M, Ke, G, C, fg, D_node = _elements(spec, z, el_sec, secs, len(lay.labels))
    K = Ke.copy()
    feat = _features(spec, z, lay, M, K, C, G, fg)
    bf = _node_buoyancy(spec, z, el_sec, secs)
    compression = _axial_compression(spec, z, el_sec, secs, lay, bf)
    kg_el = _element_geometric(z, el_sec, secs)
    Kg_w, Kg_b = _geometric(spec, z, kg_el, compression, len(lay.labels))
    if spec.axial_load.geometric_stiffness:
        K += spec.axial_load.static_load * Kg_w + Kg_b
    n_full = len(lay.labels)
    direction = np.array(lay.direction)
    cand = _rigid_candidates(z, lay)
    fixed = np.array(sorted(feat.fixed), dtype=np.intp)
    free = np.array([i for i in range(n_full) if i not in feat.fixed], dtype=np.intp)
    R_full = _rigid_modes(cand, K - Ke, fixed, direction)
    new = -np.ones(n_full, dtype=np.intp)
    new[free] = np.arange(len(free))
    sub = np.ix_(free, free)
    M, K, Ke, C, G, Kg_w, Kg_b = (np.ascontiguousarray(a[sub])
                                  for a in (M, K, Ke, C, G, Kg_w, Kg_b))
    direction = np.ascontiguousarray(direction[free].astype(np.int8))

    # structural damping, referred to the string's own first flexible axial mode by default
    ax = np.flatnonzero(direction == AXIAL)
    ax = ax[ax < int((new[:6 * n_nodes] >= 0).sum())]                    # node DOFs only
    C_s, f_ref, ab = _structural_damping(spec.damping, M, K, Ke,
                                         feat.M_string[sub][np.ix_(ax, ax)], Ke[np.ix_(ax, ax)])
    C = np.ascontiguousarray(C + C_s)
    R = _normalised_rigid_modes(R_full[free], M, K)

    dof_map = new[:6 * n_nodes].reshape(n_nodes, 6)
    att_dofs = tuple({k: int(new[v]) for k, v in own.items()} for own in lay.att_own)
    return FEMModel(
        spec=spec, M=M, K=K, C=C, G=np.ascontiguousarray(G), node_depths=z,
        node_outer_diameters=D_node,
        element_nodes=np.stack([np.arange(n_nodes - 1), np.arange(1, n_nodes)], axis=1),
        dof_map=np.ascontiguousarray(dof_map), dof_labels=tuple(lay.labels[i] for i in free),
        dof_direction=direction, bit_axial=int(dof_map[0, 2]),
        bit_torsional=int(dof_map[0, 5]), top_node=n_nodes - 1,
        lateral_dofs=np.ascontiguousarray(dof_map[:, :2]),
        stabiliser_nodes=np.array(feat.stabiliser_nodes, dtype=np.intp),
        stabiliser_stiffness=np.array([s.stiffness for s in spec.stabilisers], float),
        stabiliser_damping=np.array([s.damping for s in spec.stabilisers], float),
        stabiliser_clearance=np.array([s.clearance for s in spec.stabilisers], float),
        attachment_nodes=np.array(lay.att_nodes, dtype=np.intp), attachment_dofs=att_dofs,
        point_mass_nodes=np.array(feat.point_mass_nodes, dtype=np.intp), n_rigid=R.shape[1],
        rigid_modes=R, damping_reference_hz=f_ref, rayleigh=ab,
        _gravity_load=np.ascontiguousarray(fg[free]), axial_compression=compression,
        geometric_per_wob=Kg_w, geometric_weight=Kg_b, node_buoyancy=bf,
        _element_geometric=tuple(kg_el))


def _nd(node: int, name: str) -> int:
    """Index of DOF ``name`` of ``node`` before elimination (6 per node)."""
    return 6 * node + DOF_NAMES.index(name)


def _node_of(z: np.ndarray, depth: float) -> int:
    return int(np.argmin(np.abs(z - depth)))


@dataclass(frozen=True)
class _Layout:
    """DOFs before elimination: 6 per node, then the attachments' own DOFs (labels and
    directions per DOF; per attachment its node and ``{name: own DOF}``)."""

    labels: tuple
    direction: tuple
    att_nodes: tuple
    att_own: tuple


def _dof_layout(spec: FEMSpec, z: np.ndarray) -> _Layout:
    """6 DOFs per node, then each attachment's own DOF in each direction it is sprung."""
    n_nodes = len(z)
    labels = [f"node{i}.{nm}" for i in range(n_nodes) for nm in DOF_NAMES]
    direction = [_DIR_OF[nm] for _ in range(n_nodes) for nm in DOF_NAMES]
    att_nodes, att_own = [], []
    for j, a in enumerate(spec.attachments):
        att_nodes.append(_node_of(z, a.depth))
        own = {}
        sprung = (("u_z", AXIAL, a.axial_stiffness > 0 or a.axial_damping > 0),
                  ("theta_z", TORSIONAL, a.torsional_stiffness > 0 or a.torsional_damping > 0),
                  ("u_x", LATERAL, a.lateral_stiffness > 0 or a.lateral_damping > 0),
                  ("u_y", LATERAL, a.lateral_stiffness > 0 or a.lateral_damping > 0))
        for nm, code, on in sprung:
            if on:
                own[nm] = len(labels)
                labels.append(f"attachment{j}.{nm}")
                direction.append(code)
        att_own.append(own)
    return _Layout(tuple(labels), tuple(direction), tuple(att_nodes), tuple(att_own))


def _elements(spec: FEMSpec, z, el_sec, secs, n_full: int):
    """M, K_e (elastic stiffness of the elements only), G, C (the mud), the gravity load per
    unit g and the largest OD at each node, from the Timoshenko elements through the one
    assembler (:func:`dfwopt.models.timoshenko.assemble`). An element's axis is global +z
    (downhole): its node 1 is the upper node e + 1, its node 2 the lower node e. Mud damping
    is distributed consistently (:func:`dfwopt.models.timoshenko.distributed_matrix`)."""
    n_el = len(z) - 1
    dm = spec.damping
    conn = [(e + 1, e) for e in range(n_el)]
    mats, mud = [], []
    fg = np.zeros(n_full)                    # gravity per unit g
    D_node = np.zeros(len(z))
    for e in range(n_el):
        s = secs[el_sec[e]]
        L = z[e + 1] - z[e]
        em = element_matrices(L, s.outer_diameter, s.inner_diameter, s.youngs_modulus,
                              s.shear_modulus, s.density, s.shear_coefficient)
        mats.append((em.mass, em.stiffness, em.gyroscopic))
        mud.append((distributed_matrix(L, dm.axial_mud, dm.torsional_mud, dm.lateral_mud),))
        A, _, _ = section_properties(s.outer_diameter, s.inner_diameter)
        fg[[6 * e + 2, 6 * (e + 1) + 2]] += s.density * A * L / 2.0
        D_node[e] = max(D_node[e], s.outer_diameter)
        D_node[e + 1] = max(D_node[e + 1], s.outer_diameter)
    M, Ke, G = timoshenko.assemble(n_full, conn, mats)
    (C,) = timoshenko.assemble(n_full, conn, mud)
    return M, Ke, G, C, fg, D_node


def _node_buoyancy(spec: FEMSpec, z, el_sec, secs) -> np.ndarray:
    """Buoyancy factor ``1 - rho_mud / rho`` at each node, rho the density of the element above
    it (the top node: the one below); a point mass or proof mass there is taken at it."""
    n_el = len(z) - 1
    rho = np.array([secs[el_sec[min(i, n_el - 1)]].density for i in range(len(z))])
    return 1.0 - spec.axial_load.mud_density / rho


def _axial_compression(spec: FEMSpec, z, el_sec, secs, lay: _Layout, bf) -> np.ndarray:
    """Static effective compression [N] at the lower and upper end of every element, (n_el, 2)
    (:class:`AxialLoad`): W_0 at the bit less the buoyed weight below; the point masses and
    proof masses (sprung or not: statically their springs carry their weight to the node)
    count at their node."""
    n_el = len(z) - 1
    point = np.zeros(len(z))
    for pm in spec.point_masses:
        i = _node_of(z, pm.depth)
        point[i] += GRAVITY * pm.mass * bf[i]
    for a, i in zip(spec.attachments, lay.att_nodes):
        point[i] += GRAVITY * a.mass * bf[i]
    out = np.zeros((n_el, 2))
    c = float(spec.axial_load.static_load)
    for e in range(n_el):
        s = secs[el_sec[e]]
        A, _, _ = section_properties(s.outer_diameter, s.inner_diameter)
        c -= point[e]
        out[e, 0] = c
        c -= GRAVITY * (s.density - spec.axial_load.mud_density) * A * (z[e + 1] - z[e])
        out[e, 1] = c
    return out


def _element_geometric(z, el_sec, secs) -> list:
    """Each element's geometric stiffness per newton of tension (12 x 12, element order:
    node 1 the upper node), :func:`dfwopt.models.timoshenko.geometric_stiffness`."""
    out = []
    for e in range(len(z) - 1):
        s = secs[el_sec[e]]
        out.append(timoshenko.geometric_stiffness(z[e + 1] - z[e], s.outer_diameter,
                                                  s.inner_diameter, s.youngs_modulus,
                                                  s.shear_modulus, 1.0, s.shear_coefficient))
    return out


def _geometric(spec: FEMSpec, z, kg_el, compression, n_full: int):
    """``(K_W, K_B)`` before elimination: the geometric stiffness per newton of WOB and that of
    the buoyed weight (:attr:`FEMModel.geometric_stiffness`), each element at its mid-length
    force, through the one assembler."""
    n_el = len(z) - 1
    if n_el == 0:
        return np.zeros((n_full, n_full)), np.zeros((n_full, n_full))
    conn = [(e + 1, e) for e in range(n_el)]
    W0 = float(spec.axial_load.static_load)
    below = W0 - compression.mean(axis=1)                   # weight below each mid-length
    return timoshenko.assemble(n_full, conn, [(-kg, b * kg) for kg, b in zip(kg_el, below)])


@dataclass(frozen=True, eq=False)
class _Features:
    """What :func:`_features` adds beyond the elements: the constrained DOFs, the nodes of the
    point masses and stabilisers, and the mass matrix of the string without its attachments
    (the reference of the structural damping)."""

    fixed: frozenset
    point_mass_nodes: tuple
    stabiliser_nodes: tuple
    M_string: np.ndarray


def _features(spec: FEMSpec, z, lay: _Layout, M, K, C, G, fg) -> _Features:
    """Point masses, attachments (own DOFs where sprung, rigid otherwise), always-engaged
    stabilisers (clearance 0) and the top boundary, added in place to M, K, C, G and fg."""
    nd = _nd
    pm_nodes = []
    for p in spec.point_masses:
        i = _node_of(z, p.depth)
        pm_nodes.append(i)
        for nm in ("u_x", "u_y", "u_z"):
            M[nd(i, nm), nd(i, nm)] += p.mass
        M[nd(i, "theta_z"), nd(i, "theta_z")] += p.polar_inertia
        for nm in ("theta_x", "theta_y"):
            M[nd(i, nm), nd(i, nm)] += p.diametral_inertia
        G[nd(i, "theta_x"), nd(i, "theta_y")] += p.polar_inertia
        G[nd(i, "theta_y"), nd(i, "theta_x")] -= p.polar_inertia
        fg[nd(i, "u_z")] += p.mass
    M_str = M.copy()                         # the string without attachments (damping ref.)
    for a, i, own in zip(spec.attachments, lay.att_nodes, lay.att_own):
        _attach(a, i, own, M, K, C, fg)
    st_nodes = []
    for s in spec.stabilisers:
        i = _node_of(z, s.depth)
        st_nodes.append(i)
        if s.clearance == 0:
            for nm in ("u_x", "u_y"):
                K[nd(i, nm), nd(i, nm)] += s.stiffness
                C[nd(i, nm), nd(i, nm)] += s.damping
    fixed = _top_boundary(spec, len(z) - 1, M, M_str, K, C, fg)
    return _Features(frozenset(fixed), tuple(pm_nodes), tuple(st_nodes), M_str)


def _attach(a: Attachment, i: int, own: dict, M, K, C, fg) -> None:
    """One attachment at node ``i``: a sprung proof mass on its own DOF per direction ``own``
    (spring and damper to the node), rigidly added to the node in the other directions."""
    def spring(p, r, k, c):
        ii = [p, r]
        K[np.ix_(ii, ii)] += k * np.array([[1.0, -1.0], [-1.0, 1.0]])
        C[np.ix_(ii, ii)] += c * np.array([[1.0, -1.0], [-1.0, 1.0]])

    if "u_z" in own:
        M[own["u_z"], own["u_z"]] += a.mass
        spring(_nd(i, "u_z"), own["u_z"], a.axial_stiffness, a.axial_damping)
        fg[own["u_z"]] += a.mass
    else:
        M[_nd(i, "u_z"), _nd(i, "u_z")] += a.mass
        fg[_nd(i, "u_z")] += a.mass
    if "theta_z" in own:
        M[own["theta_z"], own["theta_z"]] += a.inertia
        spring(_nd(i, "theta_z"), own["theta_z"], a.torsional_stiffness, a.torsional_damping)
    else:
        M[_nd(i, "theta_z"), _nd(i, "theta_z")] += a.inertia
    for nm in ("u_x", "u_y"):
        if nm in own:
            M[own[nm], own[nm]] += a.mass
            spring(_nd(i, nm), own[nm], a.lateral_stiffness, a.lateral_damping)
        else:
            M[_nd(i, nm), _nd(i, nm)] += a.mass


def _top_boundary(spec: FEMSpec, top: int, M, M_str, K, C, fg) -> set:
    """The top drive's clamp (with drill pipe) or the lumped top (without), the hook spring and
    the lateral pins; returns the constrained DOFs."""
    nd = _nd
    fixed = set()
    if spec.drill_pipe:
        fixed.add(nd(top, "theta_z"))                       # top drive: speed controlled
    else:
        t = spec.top
        for nm in ("u_x", "u_y", "u_z"):
            M[nd(top, nm), nd(top, nm)] += t.mass
            M_str[nd(top, nm), nd(top, nm)] += t.mass
        M[nd(top, "theta_z"), nd(top, "theta_z")] += t.inertia
        K[nd(top, "theta_z"), nd(top, "theta_z")] += t.torsional_stiffness
        C[nd(top, "theta_z"), nd(top, "theta_z")] += t.torsional_damping
        fg[nd(top, "u_z")] += t.mass
    K[nd(top, "u_z"), nd(top, "u_z")] += spec.hook_stiffness
    if spec.bit_lateral == "pinned":
        fixed |= {nd(0, "u_x"), nd(0, "u_y")}
    if spec.top_lateral == "pinned":
        fixed |= {nd(top, "u_x"), nd(top, "u_y")}
    return fixed


def _rigid_candidates(z, lay: _Layout) -> np.ndarray:
    """Candidate rigid motions (before elimination): translations and rotations of the string
    with its attachments riding along, and every unsprung own DOF of an attachment."""
    n_nodes, n_full = len(z), len(lay.labels)
    cand = np.zeros((n_full, 6 + n_full - 6 * n_nodes))
    zc = -z                                                   # global z (downhole)
    for i in range(n_nodes):
        cand[_nd(i, "u_z"), 0] = cand[_nd(i, "theta_z"), 1] = 1.0
        cand[_nd(i, "u_x"), 2] = cand[_nd(i, "u_y"), 3] = 1.0
        cand[_nd(i, "u_x"), 4], cand[_nd(i, "theta_y"), 4] = zc[i], 1.0     # about y
        cand[_nd(i, "u_y"), 5], cand[_nd(i, "theta_x"), 5] = -zc[i], 1.0    # about x
    for i, own in zip(lay.att_nodes, lay.att_own):
        for nm, col in (("u_z", (0,)), ("theta_z", (1,)), ("u_x", (2, 4)), ("u_y", (3, 5))):
            if nm in own:
                for c in col:
                    cand[own[nm], c] = cand[_nd(i, nm), c]
                cand[own[nm], 6 + own[nm] - 6 * n_nodes] = 1.0
    return cand


def _normalised_rigid_modes(R: np.ndarray, M: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Mass-orthonormalised rigid modes (directions stay separate: M does not couple them),
    checked to be the null space of K. The rigid modes are the null space of K within the
    span of the rigid motions: a relative eigenvalue threshold cannot tell them from the very
    soft lateral modes of a long string."""
    if R.shape[1]:
        Lc = np.linalg.cholesky(R.T @ M @ R)
        R = np.ascontiguousarray(np.linalg.solve(Lc, R.T).T)
        assert np.abs(K @ R).max() <= 1e-6 * np.abs(K).max() * np.abs(R).max(), \
            "rigid modes are not in the null space of K"
    return R


def _rigid_modes(cand, K_springs, fixed, direction):
    """Rigid modes, direction by direction (axial, torsional, lateral): the combinations of the
    candidate rigid motions ``cand`` (columns) that vanish at the ``fixed`` DOFs and load no
    spring to the ground (``K_springs``: stiffness other than the elements', which a rigid
    motion leaves exactly unstrained). Structural, so a very soft support (a 600 N m/rad
    K_T under a stiff collar) is never mistaken for none. Returns (n, n_rigid), unnormalised."""
    cand = cand[:, np.abs(cand).max(axis=0) > 0]
    cand = cand / np.abs(cand).max(axis=0)
    ks = max(np.abs(K_springs).max(), 1e-300)
    out = []
    for code in (AXIAL, TORSIONAL, LATERAL):
        rows = direction == code
        cols = (np.abs(cand[~rows]).max(axis=0, initial=0.0) == 0) & \
            (np.abs(cand[rows]).max(axis=0, initial=0.0) > 0)
        if not cols.any():
            continue
        Q = cand[:, cols]
        cond = np.vstack([K_springs @ Q / ks, Q[fixed]])
        _, sv, vh = np.linalg.svd(cond, full_matrices=True)
        sv = np.r_[sv, np.zeros(Q.shape[1] - len(sv))]
        R = Q @ vh[sv <= 1e-10 * max(sv.max(initial=0.0), 1.0)].T
        out.append(R)
    if not out:
        return np.zeros((cand.shape[0], 0))
    return np.hstack(out)


def first_flexible_hz(M: np.ndarray, K: np.ndarray, n_rigid: int = 1) -> float:
    """First flexible natural frequency [Hz] of ``M q'' + K q = 0`` (the one such function).

    The ``n_rigid`` lowest roots are the rigid modes (the caller knows them structurally:
    :attr:`FEMModel.n_rigid` per direction; a free-free bar has one), so no threshold decides
    what is rigid: the next one is the first flexible mode, ``sqrt(omega^2) / (2 pi)``.

    Parameters
    ----------
    M, K : (n, n) ndarray
        Mass and stiffness (symmetric, M positive definite) [SI].
    n_rigid : int
        Rigid modes among the roots (0 <= n_rigid < n).

    Returns
    -------
    float
        Frequency [Hz].
    """
    n_rigid = int(n_rigid)
    if not 0 <= n_rigid < M.shape[0]:
        raise ValueError(f"n_rigid: must be in [0, {M.shape[0] - 1}], got {n_rigid}")
    w2 = sla.eigh(K, M, eigvals_only=True)
    return float(math.sqrt(max(w2[n_rigid], 0.0)) / (2 * math.pi))


def _structural_damping(dm: Damping, M, K, Ke, M_ax, K_ax):
    """C of the structural damping, its reference frequency [Hz], (alpha, beta). The default
    reference is the first flexible axial mode of the string alone (free-free: no
    attachments, no hook spring), so a PPMD or the hook do not move it."""
    n = M.shape[0]
    if dm.kind == "none" or dm.ratio == 0:
        return np.zeros((n, n)), math.nan, (0.0, 0.0)
    f1 = dm.frequency_hz or first_flexible_hz(M_ax, K_ax, 1)
    w1 = 2 * math.pi * f1
    z = dm.ratio
    if dm.kind == "stiffness":
        beta = 2.0 * z / w1
        return beta * Ke, f1, (0.0, beta)
    if dm.kind == "rayleigh":
        w2 = 2 * math.pi * (dm.second_frequency_hz or 5.0 * f1)
        if abs(w2 - w1) <= 1e-9 * w1:
            raise ValueError("damping.second_frequency_hz: must differ from frequency_hz")
        # zeta = alpha/(2 w) + beta w/2 at w1 and w2
        beta = 2.0 * z / (w1 + w2)
        alpha = beta * w1 * w2
        return alpha * M + beta * Ke, f1, (alpha, beta)
    # modal: zeta on every flexible mode of the undamped model
    ev, V = sla.eigh(K, M)
    scale = max(np.abs(ev).max(), 1e-300)
    w = np.sqrt(np.clip(ev, 0.0, None))
    d = np.where(np.abs(ev) <= 1e-9 * scale, 0.0, 2.0 * z * w)
    MV = M @ V
    return (MV * d) @ MV.T, f1, (0.0, 0.0)


# --------------------------------------------------------------------------------------------
# reduction
# --------------------------------------------------------------------------------------------

def _keep_dofs(model: FEMModel, keep, kept: np.ndarray) -> np.ndarray:
    out = []
    for k in _as_tuple(keep, "keep"):
        if isinstance(k, str):
            if k == "bit":
                out += [model.bit_axial, model.bit_torsional]
            elif k == "contact":
                out += [int(i) for i in model.lateral_dofs.ravel() if i >= 0]
            elif k == "stabilisers":
                out += [int(i) for i in model.lateral_dofs[model.stabiliser_nodes].ravel()
                        if i >= 0]
            else:
                raise ValueError(f"keep: must be 'bit', 'contact', 'stabilisers' or DOF "
                                 f"indices, got {k!r}")
        elif isinstance(k, (int, np.integer)) and not isinstance(k, bool):
            if not 0 <= k < model.n_dof:
                raise ValueError(f"keep: DOF index {k} out of range [0, {model.n_dof - 1}]")
            out.append(int(k))
        else:
            raise ValueError(f"keep: must be 'bit', 'contact', 'stabilisers' or DOF indices, "
                             f"got {k!r}")
    kept_set = set(kept.tolist())
    return np.array(sorted(set(i for i in out if i in kept_set)), dtype=np.intp)


def _reduce(model: FEMModel, n_modes, cutoff_hz, method, keep, directions) -> ReducedModel:
    if n_modes is not None and (isinstance(n_modes, bool) or not isinstance(
            n_modes, (int, np.integer)) or n_modes < 0):
        raise ValueError(f"n_modes: must be an integer >= 0, got {n_modes!r}")
    if cutoff_hz is not None:
        if not _num(cutoff_hz) or not cutoff_hz > 0:
            raise ValueError(f"cutoff_hz: must be > 0, got {cutoff_hz!r}")
        cutoff_hz = float(cutoff_hz)
    if n_modes is None and cutoff_hz is None:
        cutoff_hz = default_cutoff_hz()
    if method not in ("modal", "craig_bampton"):
        raise ValueError(f"method: must be 'modal' or 'craig_bampton', got {method!r}")
    dofs = model.dofs_in(directions)
    if dofs.size == 0:
        raise ValueError("directions: no DOFs in the directions given")
    n = model.n_dof
    # the directions kept must be uncoupled from the rest in M, C, K (exact restriction)
    rest = np.setdiff1d(np.arange(n), dofs)
    if rest.size:
        for nm, a in (("M", model.M), ("C", model.C), ("K", model.K)):
            blk = a[np.ix_(dofs, rest)]
            if blk.size and np.abs(blk).max() > 1e-12 * np.abs(a).max():
                raise ValueError(f"directions: {nm} couples the directions kept to the others")
    sub = np.ix_(dofs, dofs)
    M, K, C, G = model.M[sub], model.K[sub], model.C[sub], model.G[sub]
    m = len(dofs)
    R_kept = model.rigid_modes[dofs][:, _rigid_in(model, dofs)]
    nr = R_kept.shape[1]
    dirs = model.dof_direction[dofs]
    b_model = _keep_dofs(model, keep, dofs) if method == "craig_bampton" else \
        np.zeros(0, dtype=np.intp)
    pos = {int(d): k for k, d in enumerate(dofs)}
    b_all = np.array([pos[int(i)] for i in b_model], dtype=np.intp)
    # reduce each direction on its own (they are uncoupled, and no reduced coordinate then
    # mixes directions), choose the modes globally by frequency
    out = ([], [], [], [], [], [])
    for code in (AXIAL, TORSIONAL, LATERAL):
        _direction_basis(code, method, M, K, dirs, R_kept, b_all, dofs, out)
    fixed, fixed_dir, fixed_b, cand, cand_f, cand_dir = out
    cand_f = np.array(cand_f)
    order = np.argsort(cand_f, kind="stable")
    if cutoff_hz is not None:
        order = order[cand_f[order] <= cutoff_hz]
    if n_modes is not None:
        order = order[:n_modes]
    cols = fixed + [cand[k] for k in order]
    Tk = np.stack(cols, axis=1) if cols else np.zeros((m, 0))
    coord_dir = np.array(fixed_dir + [cand_dir[k] for k in order], dtype=np.int8)
    freqs = cand_f[order]
    boundary = np.array(fixed_b, dtype=np.intp)
    T = np.zeros((n, Tk.shape[1]))
    T[dofs] = Tk
    T = np.ascontiguousarray(T)
    Mr, Kr, Cr, Gr = (np.ascontiguousarray(Tk.T @ a @ Tk) for a in (M, K, C, G))
    Mr, Kr, Cr = (0.5 * (a + a.T) for a in (Mr, Kr, Cr))
    Gr = np.ascontiguousarray(0.5 * (Gr - Gr.T))
    Mr, Kr, Cr = (np.ascontiguousarray(a) for a in (Mr, Kr, Cr))
    # rigid modes of the reduced model: the full model's, in reduced coordinates
    eta = np.linalg.solve(Mr, Tk.T @ (M @ R_kept)) if nr else np.zeros((Tk.shape[1], 0))
    if nr and np.abs(Tk @ eta - R_kept).max() > 1e-8 * np.abs(R_kept).max():
        raise AssertionError("reduction basis does not contain the rigid modes")
    bit_rows = np.ascontiguousarray(T[[model.bit_axial, model.bit_torsional]])
    lat = np.zeros((model.n_nodes, 2, T.shape[1]))
    for i in range(model.n_nodes):
        for j in range(2):
            d = model.lateral_dofs[i, j]
            if d >= 0:
                lat[i, j] = T[d]
    return ReducedModel(M=Mr, C=Cr, K=Kr, G=Gr, T=T, bit_rows=bit_rows, lateral_rows=lat,
                        n_rigid=nr, rigid_modes=np.ascontiguousarray(eta),
                        method=method, cutoff_hz=(math.inf if cutoff_hz is None
                                                  else cutoff_hz),
                        frequencies_hz=np.ascontiguousarray(freqs), boundary=boundary,
                        dofs=dofs, coordinate_direction=coord_dir, model=model)


def _direction_basis(code, method, M, K, dirs, R_kept, b_all, dofs, out) -> None:
    """One direction's reduction basis (the directions are uncoupled): the modal basis (rigid
    modes, then flexible modes as candidates) or Craig-Bampton's (static constraint modes of
    the boundary DOFs ``b_all``, then fixed-interface modes as candidates), appended to
    ``out`` = (fixed columns, their directions, their boundary DOFs, candidate columns, their
    frequencies [Hz], their directions)."""
    fixed, fixed_dir, fixed_b, cand, cand_f, cand_dir = out
    m = len(dofs)
    nr = R_kept.shape[1]
    loc = np.flatnonzero(dirs == code)
    if loc.size == 0:
        return
    Md, Kd = M[np.ix_(loc, loc)], K[np.ix_(loc, loc)]
    live = np.abs(R_kept[loc]).max(axis=0, initial=0.0) > 0 if nr else np.zeros(0, bool)
    Rd = R_kept[loc][:, live]
    nrd = Rd.shape[1]
    if method == "modal":
        ev, V = sla.eigh(Kd, Md)
        f = np.sqrt(np.clip(ev, 0.0, None)) / (2 * math.pi)
        # the rigid modes' eigenvectors: the nrd lowest, unless a string compressed beyond its
        # buckling load has negative eigenvalues below them: the nrd most in span(Rd)
        rig = np.arange(nrd)
        if nrd:
            share = np.linalg.norm(Rd.T @ Md @ V, axis=0)
            rig = np.sort(np.argsort(-share, kind="stable")[:nrd])
        V[:, rig] = Rd                   # the exact rigid modes (span the same space)
        for k in rig:
            col = np.zeros(m)
            col[loc] = V[:, k]
            fixed.append(col)
            fixed_dir.append(code)
        for k in np.setdiff1d(np.arange(len(loc)), rig):
            col = np.zeros(m)
            col[loc] = V[:, k]
            cand.append(col)
            cand_f.append(f[k])
            cand_dir.append(code)
        return
    bset = set(b_all.tolist())
    bl = np.array([k for k, x in enumerate(loc) if x in bset], dtype=np.intp)
    il = np.setdiff1d(np.arange(len(loc)), bl)
    if il.size and nrd and np.linalg.matrix_rank(Rd[bl], tol=1e-9) < nrd:
        raise ValueError("keep: the interior is not held by the boundary DOFs (it has rigid "
                         "modes); keep more DOFs (e.g. 'contact') or use method='modal'")
    Psi = np.zeros((len(il), len(bl)))
    if il.size and bl.size:
        Psi = -np.linalg.solve(Kd[np.ix_(il, il)], Kd[np.ix_(il, bl)])
        if nrd:
            # the static response to a rigid boundary motion is that rigid motion: impose
            # it exactly (K_ii can be ill-conditioned, e.g. a stiff collar on a soft K_T)
            Rb = Rd[bl]
            Psi += (Rd[il] - Psi @ Rb) @ np.linalg.pinv(Rb)
    for k in range(len(bl)):
        col = np.zeros(m)
        col[loc[bl[k]]] = 1.0
        col[loc[il]] = Psi[:, k]
        fixed.append(col)
        fixed_dir.append(code)
        fixed_b.append(int(dofs[loc[bl[k]]]))
    if il.size:
        ev, V = sla.eigh(Kd[np.ix_(il, il)], Md[np.ix_(il, il)])
        f = np.sqrt(np.clip(ev, 0.0, None)) / (2 * math.pi)
        for k in range(len(il)):
            col = np.zeros(m)
            col[loc[il]] = V[:, k]
            cand.append(col)
            cand_f.append(f[k])
            cand_dir.append(code)
