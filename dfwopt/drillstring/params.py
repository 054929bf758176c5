"""Physical parameters of the lumped BHA, its bit and its attachments (SI units).

The same frozen dataclasses are the ``[drilling]`` sections of problem files (via
:mod:`dfwopt.schema`), and the inputs of the linear models (:mod:`dfwopt.drillstring.linear`)
and of the nonlinear simulator. Defaults are the seed's Table 5.1 (PDC) and Table 5.2 (roller
cone). Table 5.1 prints C_T in "N.s^2/rad"; the unit is N m s/rad (SPEC.md sec 4).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..schema import opt, q

__all__ = ["Drilling", "BHA", "PDCBit", "RollerConeBit", "PPMD", "ShockAbsorber", "rpm_to_rad_s",
           "rad_s_to_rpm"]


def rpm_to_rad_s(rpm):
    """Convert rev/min to rad/s."""
    return rpm * (2.0 * math.pi / 60.0)


def rad_s_to_rpm(w):
    """Convert rad/s to rev/min."""
    return w * (60.0 / (2.0 * math.pi))


@dataclass(frozen=True)
class BHA:
    """Lumped drill collar (seed eqs 3.1-3.3, Table 5.1)."""

    mass: float = q("kg", 87_000.0, doc="drill-collar mass m_d")
    inertia: float = q("kg*m^2", 415.0, doc="drill-collar polar inertia J")
    torsional_stiffness: float = q("N*m/rad", 600.0, doc="drill-pipe torsional stiffness K_T")
    torsional_damping: float = q("N*m*s/rad", 500.0, ge=0.0, doc="torsional damping C_T")
    static_load: float = q("N", 100e3, doc="static axial load W_0")


@dataclass(frozen=True)
class PDCBit:
    """PDC drag bit (seed eqs 3.10-3.22, Table 5.1).

    The formation stiffness is ``k_c = a zeta eps n`` (3.22): 134.4 MN/m with Table 5.1 (the
    seed writes "134 MPa"). Setting ``formation_stiffness`` overrides it by scaling the
    intrinsic specific energy eps, which is what varies from rock to rock; both the cutting
    force (3.15) and the cutting torque (3.16) scale with it.
    """

    radius: float = q("m", 0.15, doc="bit radius a")
    wearflat_length: float = q("m", 5e-3, ge=0.0, doc="wearflat length l")
    contact_stress: float = q("Pa", 112e6, ge=0.0, doc="average contact stress sigma")
    intrinsic_specific_energy: float = q("Pa", 160e6, doc="intrinsic specific energy eps")
    cutting_force_inclination: float = q("1", 0.7, doc="zeta")
    wearflat_orientation: float = q("1", 1.2, doc="gamma")
    friction_coefficient: float = q("1", 0.06, ge=0.0, doc="mu_0")
    n_blades: int = opt(8, ge=1, doc="number of blades n")
    formation_stiffness: float | None = q("N/m", None, doc="k_c override")
    friction_law: str = opt("stribeck", doc="'stribeck' (3.19) or 'coulomb'")

    def _check(self):
        if self.friction_law not in ("stribeck", "coulomb"):
            return [("friction_law", f"must be 'stribeck' or 'coulomb', got {self.friction_law!r}")]
        return []

    @property
    def epsilon(self) -> float:
        """Effective intrinsic specific energy [Pa] (scaled when k_c is overridden)."""
        if self.formation_stiffness is None:
            return self.intrinsic_specific_energy
        return self.formation_stiffness / (
            self.radius * self.cutting_force_inclination * self.n_blades)

    @property
    def k_c(self) -> float:
        """Formation (cutting) stiffness a zeta eps n [N/m] (3.22)."""
        return self.radius * self.cutting_force_inclination * self.epsilon * self.n_blades

    @property
    def torque_per_depth(self) -> float:
        """Cutting torque per unit depth of cut a^2/2 eps n [N m / m] (3.16, 3.20)."""
        return 0.5 * self.radius**2 * self.epsilon * self.n_blades

    @property
    def friction_wob(self) -> float:
        """Frictional weight on bit W_f = a l sigma [N] (3.17)."""
        return self.radius * self.wearflat_length * self.contact_stress

    def delay(self, speed_rad_s):
        """Steady-state blade delay tau = 2 pi / (n Omega) [s]."""
        return 2.0 * math.pi / (self.n_blades * speed_rad_s)

    def with_stiffness(self, k_c: float) -> "PDCBit":
        return replace(self, formation_stiffness=float(k_c))


@dataclass(frozen=True)
class RollerConeBit:
    """Roller-cone bit on a wavy, advancing formation (seed eqs 3.23-3.27, Table 5.2)."""

    radius: float = q("m", 0.15, doc="bit radius a")
    formation_stiffness: float = q("N/m", 100e6, doc="k_c")
    surface_amplitude: float = q("m", 1e-3, ge=0.0, doc="s_0")
    surface_lobes: float = q("1", 1.0, doc="b")
    rop_c1: float = q("1", 1.35e-8, gt=None, doc="c_1 (ROP law 3.27, w_d in rad/s)")
    rop_c2: float = q("1", -1.9e-4, gt=None, doc="c_2 [m/s]")
    friction_coefficient: float = q("1", 0.06, ge=0.0, doc="mu_0")

    def rop(self, static_load: float, speed_rad_s: float) -> float:
        """Rate of penetration c_1 W_0 sqrt(w_d) + c_2 [m/s] (3.27; about 5.7 mm/s at 180 rpm)."""
        return self.rop_c1 * static_load * math.sqrt(speed_rad_s) + self.rop_c2


@dataclass(frozen=True)
class PPMD:
    """Passive proof-mass damper: sprung mass on spring/damper (seed eqs 3.29-3.32).

    ``torsional_*`` may be zero (no torsional absorber; the ring then rides with the collar
    torsionally and only adds inertia if ``inertia`` > 0).
    """

    mass: float = q("kg", doc="sprung mass m_f")
    stiffness: float = q("N/m", ge=0.0, doc="axial stiffness k_f")
    damping: float = q("N*s/m", ge=0.0, doc="axial damping c_f")
    inertia: float = q("kg*m^2", 0.0, ge=0.0, doc="torsional inertia J_f")
    torsional_stiffness: float = q("N*m/rad", 0.0, ge=0.0, doc="k_fT")
    torsional_damping: float = q("N*m*s/rad", 0.0, ge=0.0, doc="c_fT")

    @classmethod
    def from_ratios(cls, bha_mass: float, mass_ratio: float, natural_frequency: float,
                    damping_ratio: float) -> "PPMD":
        """PPMD from mass ratio, natural frequency [rad/s] and damping ratio (seed sec 5.2:
        the 'universal' tuning is 0.15, 30 rad/s, 0.3)."""
        m = mass_ratio * bha_mass
        return cls(mass=m, stiffness=m * natural_frequency**2,
                   damping=2.0 * damping_ratio * m * natural_frequency)


@dataclass(frozen=True)
class ShockAbsorber:
    """Shock absorber between bit and collar (seed eq 5.1): the sub carrying the bit."""

    stiffness: float = q("N/m", ge=0.0, doc="k_abs")
    damping: float = q("N*s/m", ge=0.0, doc="c_abs")
    mass: float = q("kg", 200.0, doc="m_abs")


@dataclass(frozen=True)
class Drilling:
    """The ``[drilling]`` section of a problem file: the BHA and its bits (Table 5.1, 5.2).

    Stages state their own operating points (speed, formation stiffness) in their sections.
    """

    bha: BHA = opt(BHA)
    bit: str = opt("pdc", doc="'pdc' or 'roller_cone'")
    pdc: PDCBit = opt(PDCBit)
    roller_cone: RollerConeBit = opt(RollerConeBit)

    def _check(self):
        if self.bit not in ("pdc", "roller_cone"):
            return [("bit", f"must be 'pdc' or 'roller_cone', got {self.bit!r}")]
        return []
