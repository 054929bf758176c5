"""Bit-rock interaction laws: the PDC drag bit and the roller-cone bit (seed sec 3.3).

This module is the one implementation of both laws. Every consumer uses it: the compiled
simulators (lumped and finite-element) call the ``@njit`` force functions below with the
parameter vector that :meth:`PDCBit.kernel_parameters` / :meth:`RollerConeBit.kernel_parameters`
write; the linear delay models, the studies and the benchmarks use the bit types' properties
and methods (stiffness, torque per depth, friction, Stribeck slope, blade delay, steady
drilling state).

PDC drag bit (eqs 3.10-3.22, Table 5.1)
    depth of cut per revolution ``d = n (x_b(t) - x_b(t - t_n))`` (3.10-3.12), with the
    state-dependent delay ``phi(t) - phi(t - t_n) = 2 pi / n``; on bottom (d > 0)

    - cutting WOB ``W_c = a zeta eps d`` (3.15) and torque ``T_c = a^2/2 eps d`` (3.16);
    - friction WOB ``W_f = a l sigma`` (3.17) and torque ``T_f = a^2/2 gamma l sigma mu(phi')``
      (3.18) with the Stribeck law ``mu = mu_0 (tanh w + 2 w/(1 + w^2) + 0.01 w)`` (3.19, w in
      rad/s) or Coulomb ``mu_0 sgn w``;
    - off bottom (d <= 0) every term vanishes (bit-bounce).

    Formation stiffness ``k_c = a zeta eps n`` (3.22); at steady drilling the delay is
    ``tau = 2 pi / (n Omega)`` and the depth per revolution ``(W_0 - W_f)/(a zeta eps)``.
    Linearised about steady drilling (:meth:`PDCBit.depth_of_cut_gains`, the one place for it:
    the lumped and the finite-element delay models read it) the depth of cut per blade is
    ``Delta d = (x_b - x_b(t - tau)) - kappa (psi_b - psi_b(t - tau))`` and the bit loads are
    ``-k_c Delta d`` (WOB) and ``-T_k Delta d`` (TOB).

Roller-cone bit (eqs 3.23-3.27, Table 5.2)
    rock surface ``s = s_0 sin(b phi) + ROP t`` (3.23; it advances at the ROP, otherwise there is
    no penetration), ``WOB = k_c (x_b - s)`` in contact (3.24), ``TOB = WOB a (mu(phi') +
    sqrt(d/a))`` with the depth per revolution d = 2 pi ROP / w_d (3.25-3.26) and the ROP law
    ``ROP = c_1 W_0 sqrt(w_d) + c_2`` (3.27, w_d in rad/s; about 5.7 mm/s at 180 rpm).

Kernel parameter layout: ``bp[off + B_*]`` (``NBIT`` floats), see :data:`B_KIND` and friends.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from dfwopt.core.schema import opt, q

__all__ = ["PDCBit", "DepthOfCutGains", "RollerConeBit", "friction_coefficient",
           "friction_slope", "pdc_forces",
           "roller_cone_forces", "blade_angle", "NBIT", "KIND_PDC", "KIND_ROLLER_CONE"]

# --- kernel parameter layout (bp[off + i]) -------------------------------------------------
(B_KIND, B_N, B_WC, B_TC, B_WF, B_TF, B_MU0, B_COUL, B_S0, B_B, B_ROP, B_DEPTHTQ, B_A,
 B_BAND, NBIT) = range(15)
KIND_PDC, KIND_ROLLER_CONE = 0.0, 1.0


# --- the laws, compiled (callable from Python too) -----------------------------------------

@njit(cache=True, inline="always", error_model="numpy")
def friction_coefficient(w, mu0, coulomb):
    """Bit friction coefficient at bit speed ``w`` [rad/s]: Stribeck (3.19) or Coulomb.

    ``mu = mu_0 (tanh w + 2 w/(1 + w^2) + 0.01 w)``; Coulomb ``mu_0 sgn w``."""
    if coulomb:
        if w > 0.0:
            return mu0
        if w < 0.0:
            return -mu0
        return 0.0
    if w > 19.1:  # tanh(w) rounds to 1 in double precision
        th = 1.0
    elif w < -19.1:
        th = -1.0
    else:  # tanh via expm1: exact to rounding and about twice as fast as libm's tanh
        e = math.expm1(2.0 * w)
        th = e / (e + 2.0)
    return mu0 * (th + 2.0 * w / (1.0 + w * w) + 0.01 * w)


@njit(cache=True, inline="always", error_model="numpy")
def friction_slope(w, mu0, coulomb):
    """``d mu / d w`` [s/rad] of :func:`friction_coefficient` (0 for Coulomb away from w = 0).

    ``mu_0 (sech^2 w + 2 (1 - w^2)/(1 + w^2)^2 + 0.01)``: negative (destabilising) above
    1.41 rad/s (seed Fig 4.1)."""
    if coulomb:
        return 0.0
    c = math.cosh(w) if abs(w) < 350.0 else math.inf
    return mu0 * (1.0 / (c * c) + 2.0 * (1.0 - w * w) / (1.0 + w * w) ** 2 + 0.01)


@njit(cache=True, inline="always", error_model="numpy")
def blade_angle(bp, off):
    """Angle between blades 2 pi / n [rad]: the delay is defined by phi(t) - phi(t - t_n)
    = 2 pi / n (3.12)."""
    return 2.0 * math.pi / bp[off + B_N]


@njit(cache=True, inline="always", error_model="numpy")
def pdc_forces(bp, off, d, w):
    """PDC bit forces at depth of cut per revolution ``d`` [m] and bit speed ``w`` [rad/s].

    Returns ``(wob [N], tob [N m], capacity [N m])``; ``capacity`` is the torque the rock can
    hold on a stuck bit (cutting torque plus, for Coulomb friction, static friction). All zero
    off bottom (d <= 0): bit-bounce (3.13-3.19). With a contact band ``bp[off + B_BAND]`` =
    delta > 0 (:attr:`PDCBit.contact_band`; 0 in the seed's law) the wear-flat terms switch
    on as ``3 s^2 - 2 s^3``, s = d / delta, over 0 < d < delta instead of at once."""
    if d <= 0.0:
        return 0.0, 0.0, 0.0
    coul = bp[off + B_COUL] > 0.0
    tc = bp[off + B_TC] * d
    band = bp[off + B_BAND]
    if band > 0.0 and d < band:
        s = d / band
        g = s * s * (3.0 - 2.0 * s)
        wob = bp[off + B_WC] * d + bp[off + B_WF] * g
        tob = tc + bp[off + B_TF] * friction_coefficient(w, bp[off + B_MU0], coul) * g
        cap = tc + (bp[off + B_TF] * bp[off + B_MU0] * g if coul else 0.0)
        return wob, tob, cap
    wob = bp[off + B_WC] * d + bp[off + B_WF]
    tob = tc + bp[off + B_TF] * friction_coefficient(w, bp[off + B_MU0], coul)
    cap = tc + (bp[off + B_TF] * bp[off + B_MU0] if coul else 0.0)
    return wob, tob, cap


@njit(cache=True, inline="always", error_model="numpy")
def roller_cone_surface(bp, off, t, phi, offset):
    """Rock surface level under the bit [m] (3.23) on a formation advancing at the ROP."""
    return bp[off + B_S0] * math.sin(bp[off + B_B] * phi) + bp[off + B_ROP] * t + offset


@njit(cache=True, inline="always", error_model="numpy")
def roller_cone_forces(bp, off, penetration, w):
    """Roller-cone forces at ``penetration`` x_b - s [m] below the surface and bit speed ``w``.

    Returns ``(wob, tob, capacity)`` (3.24-3.26); zero out of contact (penetration < 0)."""
    if penetration < 0.0:
        return 0.0, 0.0, 0.0
    coul = bp[off + B_COUL] > 0.0
    wob = bp[off + B_WC] * penetration
    a = bp[off + B_A]
    tob = wob * (friction_coefficient(w, bp[off + B_MU0], coul) + bp[off + B_DEPTHTQ]) * a
    cap = wob * (bp[off + B_DEPTHTQ] + (bp[off + B_MU0] if coul else 0.0)) * a
    return wob, tob, cap


@njit(cache=True, error_model="numpy")
def _map_friction(w, mu0, coulomb, slope):
    out = np.empty_like(w)
    for i in range(w.size):
        out.flat[i] = (friction_slope(w.flat[i], mu0, coulomb) if slope
                       else friction_coefficient(w.flat[i], mu0, coulomb))
    return out


def _friction_py(w, mu0, coulomb, slope):
    a = np.asarray(w, dtype=float)
    out = _map_friction(np.ascontiguousarray(a.reshape(-1)), float(mu0), bool(coulomb),
                        bool(slope)).reshape(a.shape)
    return float(out) if out.ndim == 0 else out


# --- the bit types ------------------------------------------------------------------------

@dataclass(frozen=True)
class DepthOfCutGains:
    """The PDC bit law linearised about steady drilling (seed eqs 3.10-3.22).

    The perturbed depth of cut per blade is ``Delta d = (x_b - x_b(t - tau)) - kappa (psi_b -
    psi_b(t - tau))`` (axial gain 1, torsional gain ``-kappa``), and it loads the bit with a WOB
    ``-k_c Delta d`` and a TOB ``-T_k Delta d``.

    Attributes
    ----------
    k_c : float
        WOB per unit depth of cut, the formation stiffness ``a zeta eps n`` [N/m] (3.22).
    torque_per_depth : float
        TOB per unit depth of cut ``T_k = a^2/2 eps n`` [N m/m] (3.16, 3.20).
    kappa : float
        Delay gain [m/rad]: ``V / Omega = d_0 / (2 pi)`` with the steady depth per revolution
        ``d_0 = (W_0 - W_f)/(a zeta eps)``, from linearising the state-dependent delay
        ``phi(t) - phi(t - t_n) = 2 pi / n`` (3.12); 0 in the seed's model (constant delay).
    """

    k_c: float
    torque_per_depth: float
    kappa: float


@dataclass(frozen=True)
class PDCBit:
    """PDC drag bit (seed eqs 3.10-3.22, Table 5.1).

    The formation stiffness is ``k_c = a zeta eps n`` (3.22): 134.4 MN/m with Table 5.1 (the
    seed writes "134 MPa"). Setting ``formation_stiffness`` overrides it by scaling the
    intrinsic specific energy eps, which is what varies from rock to rock; both the cutting
    force (3.15) and the cutting torque (3.16) scale with it.
    """

    radius: float = q("m", 0.15, typical="tool_diameter", doc="bit radius a")
    wearflat_length: float = q("m", 5e-3, ge=0.0, doc="wearflat length l")
    contact_stress: float = q("Pa", 112e6, ge=0.0, doc="average contact stress sigma")
    intrinsic_specific_energy: float = q("Pa", 160e6, typical="stress",
                                         doc="intrinsic specific energy eps")
    cutting_force_inclination: float = q("1", 0.7, doc="zeta")
    wearflat_orientation: float = q("1", 1.2, doc="gamma")
    friction_coefficient: float = q("1", 0.06, ge=0.0, doc="mu_0")
    n_blades: int = opt(8, ge=1, doc="number of blades n")
    formation_stiffness: float | None = q("N/m", None, typical="formation_stiffness",
                                          doc="k_c override")
    friction_law: str = opt("stribeck", doc="'stribeck' (3.19) or 'coulomb'")
    contact_band: float = q("m", 0.0, ge=0.0,
                            doc="depth of cut over which the wear-flat load switches on "
                                "(0: at once, the seed's law; > 0: the smooth switch the "
                                "periodic-orbit shooting uses)")

    def _check(self):
        if self.friction_law not in ("stribeck", "coulomb"):
            return [("friction_law", f"must be 'stribeck' or 'coulomb', got {self.friction_law!r}")]
        return []

    @property
    def coulomb(self) -> bool:
        return self.friction_law == "coulomb"

    @property
    def epsilon(self) -> float:
        """Effective intrinsic specific energy [Pa] (scaled when k_c is overridden)."""
        if self.formation_stiffness is None:
            return self.intrinsic_specific_energy
        return self.formation_stiffness / (
            self.radius * self.cutting_force_inclination * self.n_blades)

    @property
    def cutting_wob_per_depth(self) -> float:
        """Cutting WOB per unit depth of cut per revolution a zeta eps [N/m] (3.15)."""
        return self.radius * self.cutting_force_inclination * self.epsilon

    @property
    def cutting_torque_per_depth(self) -> float:
        """Cutting torque per unit depth of cut per revolution a^2/2 eps [N m/m] (3.16)."""
        return 0.5 * self.radius**2 * self.epsilon

    @property
    def k_c(self) -> float:
        """Formation (cutting) stiffness a zeta eps n [N/m] (3.22): WOB per bit displacement."""
        return self.cutting_wob_per_depth * self.n_blades

    @property
    def torque_per_depth(self) -> float:
        """Cutting torque per unit bit displacement a^2/2 eps n [N m/m] (3.16, 3.20)."""
        return self.cutting_torque_per_depth * self.n_blades

    @property
    def friction_wob(self) -> float:
        """Frictional weight on bit W_f = a l sigma [N] (3.17)."""
        return self.radius * self.wearflat_length * self.contact_stress

    @property
    def friction_torque_scale(self) -> float:
        """a^2/2 gamma l sigma [N m]: the friction torque is this times mu(phi') (3.18)."""
        return 0.5 * self.radius**2 * self.wearflat_orientation * self.wearflat_length * \
            self.contact_stress

    def mu(self, speed_rad_s):
        """Friction coefficient mu(phi') (3.19 or Coulomb); arrays accepted."""
        return _friction_py(speed_rad_s, self.friction_coefficient, self.coulomb, False)

    def friction_torque(self, speed_rad_s):
        """Friction torque T_f = a^2/2 gamma l sigma mu(phi') [N m] (3.18)."""
        return self.friction_torque_scale * self.mu(speed_rad_s)

    def stribeck_damping(self, speed_rad_s):
        """Linearised friction-torque damping ``dT_f/dphi'`` [N m s/rad] (seed Fig 4.1).

        ``a^2/2 gamma l sigma mu_0 (sech^2 w + 2 (1 - w^2)/(1 + w^2)^2 + 0.01)``: most negative
        near 2.26 rad/s, -76 N m s/rad with Table 5.1 (the seed's Fig 4.1 reads about -60).
        Zero for a Coulomb bit. Arrays accepted."""
        return self.friction_torque_scale * _friction_py(speed_rad_s, self.friction_coefficient,
                                                         self.coulomb, True)

    def delay(self, speed_rad_s):
        """Steady-state blade delay tau = 2 pi / (n Omega) [s]; arrays accepted."""
        return 2.0 * math.pi / (self.n_blades * np.asarray(speed_rad_s, dtype=float)[()])

    def speed_for_delay(self, tau):
        """Rotary speed [rad/s] whose blade delay is ``tau`` [s] (inverse of :meth:`delay`)."""
        return 2.0 * math.pi / (self.n_blades * np.asarray(tau, dtype=float)[()])

    def with_stiffness(self, k_c: float) -> "PDCBit":
        """The same bit in a rock of formation stiffness ``k_c`` [N/m] (eps scaled)."""
        return replace(self, formation_stiffness=float(k_c))

    def depth_of_cut(self, static_load: float) -> float:
        """Steady depth of cut per revolution (W_0 - W_f)/(a zeta eps) [m] (3.13-3.17)."""
        if static_load <= self.friction_wob:
            raise ValueError(f"bha.static_load {static_load:g} N must exceed the frictional "
                             f"WOB a l sigma = {self.friction_wob:g} N for the bit to drill")
        return (static_load - self.friction_wob) / self.cutting_wob_per_depth

    def depth_of_cut_gains(self, static_load: float | None = None,
                           linearise_delay: bool = False) -> DepthOfCutGains:
        """The bit law linearised about steady drilling at W_0 = ``static_load`` [N].

        ``kappa = depth_of_cut(W_0) / (2 pi)`` [m/rad] with ``linearise_delay`` (the
        state-dependent delay linearised: a bit angle lag shifts the delayed surface by the ROP
        times the time lag), else 0 (the seed's constant delay; ``static_load`` is then not
        needed). Raises ValueError when ``k_c`` is not > 0, or with ``linearise_delay`` when W_0
        is missing or does not exceed W_f (no drilling).
        """
        k_c = float(self.k_c)
        if not (math.isfinite(k_c) and k_c > 0):
            raise ValueError(f"bit.k_c: must be finite and > 0, got {k_c!r}")
        kappa = 0.0
        if linearise_delay:
            if static_load is None:
                raise ValueError("static_load: W_0 is needed with linearise_delay=True")
            W0 = float(static_load)
            if not W0 > self.friction_wob:
                raise ValueError(f"linearise_delay: the static load W_0 = {W0:g} N must exceed "
                                 f"the friction WOB W_f = {self.friction_wob:g} N (no drilling "
                                 "otherwise)")
            kappa = self.depth_of_cut(W0) / (2.0 * math.pi)  # V / Omega
        return DepthOfCutGains(k_c=k_c, torque_per_depth=float(self.torque_per_depth),
                               kappa=kappa)

    def steady_state(self, static_load: float, speed_rad_s: float) -> dict:
        """Steady drilling at W_0 [N] and speed [rad/s]: ``depth_of_cut_m`` (per revolution),
        ``rop_m_per_s`` (d Omega / 2 pi), ``wob_n`` (= W_0), ``tob_n_m``."""
        w = float(speed_rad_s)
        d = self.depth_of_cut(static_load)
        wob, tob, _ = pdc_forces(self.kernel_parameters(), 0, d, w)
        return {"depth_of_cut_m": d, "rop_m_per_s": d * w / (2 * math.pi), "wob_n": wob,
                "tob_n_m": tob}

    def kernel_parameters(self) -> np.ndarray:
        """The ``NBIT`` parameters the compiled force functions read (module docstring)."""
        bp = np.zeros(NBIT)
        bp[B_KIND] = KIND_PDC
        bp[B_N] = self.n_blades
        bp[B_WC] = self.cutting_wob_per_depth
        bp[B_TC] = self.cutting_torque_per_depth
        bp[B_WF] = self.friction_wob
        bp[B_TF] = self.friction_torque_scale
        bp[B_MU0] = self.friction_coefficient
        bp[B_COUL] = 1.0 if self.coulomb else 0.0
        bp[B_A] = self.radius
        bp[B_BAND] = self.contact_band
        return bp


@dataclass(frozen=True)
class RollerConeBit:
    """Roller-cone bit on a wavy, advancing formation (seed eqs 3.23-3.27, Table 5.2)."""

    radius: float = q("m", 0.15, typical="tool_diameter", doc="bit radius a")
    formation_stiffness: float = q("N/m", 100e6, typical="formation_stiffness", doc="k_c")
    surface_amplitude: float = q("m", 1e-3, ge=0.0, doc="s_0")
    surface_lobes: float = q("1", 1.0, doc="b")
    rop_c1: float = q("1", 1.35e-8, gt=None, doc="c_1 (ROP law 3.27, w_d in rad/s)")
    rop_c2: float = q("1", -1.9e-4, gt=None, doc="c_2 [m/s]")
    friction_coefficient: float = q("1", 0.06, ge=0.0, doc="mu_0")

    @property
    def k_c(self) -> float:
        """Formation (contact) stiffness [N/m] (3.24)."""
        return self.formation_stiffness

    def with_stiffness(self, k_c: float) -> "RollerConeBit":
        return replace(self, formation_stiffness=float(k_c))

    def rop(self, static_load: float, speed_rad_s: float) -> float:
        """Rate of penetration c_1 W_0 sqrt(w_d) + c_2 [m/s] (3.27; about 5.7 mm/s at 180 rpm),
        never negative."""
        return max(self.rop_c1 * static_load * math.sqrt(speed_rad_s) + self.rop_c2, 0.0)

    def depth_torque_factor(self, static_load: float, speed_rad_s: float) -> float:
        """sqrt(d/a) with the depth per revolution d = 2 pi ROP / w_d (3.25-3.26)."""
        d = 2 * math.pi * self.rop(static_load, speed_rad_s) / speed_rad_s
        return math.sqrt(d / self.radius)

    def steady_state(self, static_load: float, speed_rad_s: float) -> dict:
        """Steady drilling: ``depth_of_cut_m``, ``rop_m_per_s``, ``wob_n``, ``tob_n_m`` and the
        static penetration W_0/k_c (``static_penetration_m``)."""
        w = float(speed_rad_s)
        rop = self.rop(static_load, w)
        pen = static_load / self.formation_stiffness
        wob, tob, _ = roller_cone_forces(self.kernel_parameters(static_load, w), 0, pen, w)
        return {"depth_of_cut_m": 2 * math.pi * rop / w, "rop_m_per_s": rop, "wob_n": wob,
                "tob_n_m": tob, "static_penetration_m": pen}

    def kernel_parameters(self, static_load: float, speed_rad_s: float) -> np.ndarray:
        """The ``NBIT`` parameters of the compiled force functions at W_0 [N] and the top-drive
        speed [rad/s] (the ROP and the depth-torque factor follow from them, 3.26-3.27)."""
        bp = np.zeros(NBIT)
        bp[B_KIND] = KIND_ROLLER_CONE
        bp[B_N] = 1.0
        bp[B_WC] = self.formation_stiffness
        bp[B_S0] = self.surface_amplitude
        bp[B_B] = self.surface_lobes
        bp[B_ROP] = self.rop(static_load, speed_rad_s)
        bp[B_DEPTHTQ] = self.depth_torque_factor(static_load, speed_rad_s)
        bp[B_A] = self.radius
        bp[B_MU0] = self.friction_coefficient
        return bp
