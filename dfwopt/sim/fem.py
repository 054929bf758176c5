"""Nonlinear time-domain simulation of a reduced finite-element BHA / drillstring, batched.

The finite-element model (:mod:`dfwopt.models.fem.assembly`: Timoshenko elements, z downhole, node 0
= the bit, ``theta_z`` the drilling rotation) is reduced by :func:`prepare` into two blocks that
the assembly leaves uncoupled in M, C and K: the axial-torsional block (Craig-Bampton keeping the
bit's u_z and theta_z exactly, fixed-interface modes up to ``cutoff_hz``) and the lateral block
(Craig-Bampton keeping u_x, u_y of every node: the contact DOFs, the bending rotations condensed
statically, Guyan, or with ``lateral_modes`` fixed-interface modes). One call of
:func:`simulate` integrates P runs
(speeds, formation stiffnesses, static loads, kicks) of one model in the compiled kernel
:mod:`dfwopt.sim._fem_kernels` (runs in parallel threads; the time-stepping core
:mod:`dfwopt.sim._core` is the lumped simulator's): classical RK4 at a fixed step
(:func:`default_step`: the fastest eigenvalue of the reduced blocks with the rock spring k_c at
the bit and the wellbore penalty at every node), physical DOFs computed through rows of T.

Model (SI; seed eqs 3.1-3.32, docs/theory/fem.md)
-------------------------------------------------
* ``M q'' + (C + Omega G) q' + K q = f_static + f_bit + f_contact + f_unbalance``, with
  ``f_static`` = :meth:`FEMModel.static_forces` (gravity + hook load, static WOB = W_0). Torsion
  is integrated relative to the top-drive angle ``theta_d(t) = w_d t`` (plus the steady lag):
  with the seed's lumped top (``K_T`` to the drive, absolute ``C_T``) or the clamped top of a
  drill pipe (speed control) the drive then enters as the damping and inertia of the rigid
  rotation (``- C_abs e_T w_d - M e_T theta_d''``); the structural (stiffness-proportional
  or Rayleigh) damping of a clamped string's top element is corrected so that a rigid spin is
  not damped (``C e_T - beta K e_T``, exact for those kinds; with ``Damping(kind="modal")`` and
  a clamped top it is not). What the clamped top's eliminated DOF couples through the
  consistent mass is left out: the top element's share of ``M e_T theta_d''`` (only while the
  drive accelerates, ``initial="startup"``) and of a Rayleigh ``alpha M`` term's rigid-spin
  damping (``kind="rayleigh"`` only; the default stiffness-proportional damping is exact).
* Bit (node 0), the lumped model's laws unchanged (:mod:`dfwopt.models.bits`, the same parameter
  block): PDC with the state-dependent blade delay (``phi(t) - phi(t - t_n) = 2 pi/n`` on the
  bit's theta_z, the core's Hermite ring and search), bit-bounce, Stribeck/Coulomb
  friction; or the roller cone on its advancing wavy surface. Sticking: Karnopp at step
  resolution, the bit never turning backwards (:mod:`dfwopt.sim._core`).
* Lateral WOB from the bit tilt (3.28): the bit axis is tilted by ``alpha`` rotating with the bit
  angle (the lumped ``WOB sin(alpha) e^{i phi}``) plus, with ``tilt_feedback``, the bending
  rotation of the bit node; the rock pushes back along the bit axis: laterally
  ``-WOB tau`` at the bit node, axially ``WOB sqrt(1 - |tau|^2)``. ``tilt_feedback`` is on
  by default when the FE model carries the geometric (axial-load, P-delta) stiffness of its
  static load (:class:`~dfwopt.models.fem.assembly.AxialLoad`, the default), off for an
  unloaded model: without the P-delta terms that belong with it the bending feedback alone
  acts as a follower load and on an unstabilised collar buckles the BHA onto the wall.
  A laterally pinned bit
  (``bit_lateral = "pinned"``) reacts the lateral part in its gauge hole.
* Mass unbalance (3.4-3.5): ``m_i e_0 w_i^2 (cos phi_i, sin phi_i)`` at every node of the
  unbalanced sections, ``m_i`` the node's share of those sections' mass, phi_i and w_i the
  node's own (absolute) angle and spin.
* Wellbore contact at every node with free lateral DOFs: radial clearance ``(D_hole - OD_i)/2``
  (the bit node: ``bit_clearance``), penalty ``K_b (r - c)`` (+ ``c_b r'`` while closing),
  Coulomb friction ``mu_w`` on the slip velocity of the contact point (tangential
  ``v_t + R_i w_i``, axial ``u_z'``), regularised ``mu F_n v/sqrt(|v|^2 + v_reg^2)``. So the
  node can whirl forwards or backwards and roll (zero slip: ``v_t = -R_i w_i``).
* Stabilisers: those with clearance 0 are in K and C (always engaged); those with a clearance
  are contact elements (spring + damper beyond the clearance, no friction).
* Gyroscopic coupling ``Omega G`` at the current spin, Omega = the polar-inertia weighted mean
  spin of the string (rigid-body angular momentum / J).
* PPMD attachments are DOFs of the model (the attachment springs are in K and C).

What couples which way
----------------------
* axial <-> torsion: the bit law (depth of cut sets TOB; the bit angle sets the delay, hence the
  depth of cut), both ways, as in the lumped model.
* torsion -> lateral: every node's spin drives its unbalance (``w_i^2``, phase ``phi_i``), the
  bit angle turns the tilted WOB, the mean spin sets the gyroscopic coupling.
* axial -> lateral: the WOB scales the tilted lateral WOB.
* lateral -> torsion: wall friction torque ``R_i F_t`` at every node in contact.
* lateral -> axial: wall friction along the axis (``-mu F_n u_z'/|v|``) at every node in
  contact, and the tilted WOB (its axial part ``WOB cos(tilt)``, tilt including the bit node's
  bending rotation).

Without contact, tilt and unbalance (zero tilt, zero unbalance, centred start) no lateral motion
is excited at all (a test).

Outputs: histories of the bit (penetration u_z, depth of cut, axial velocity, angle, speed, WOB,
TOB), of the centre of mass (axial position, velocity, acceleration), the spin, and of the
lateral displacement and normal contact force at ``record_nodes``; :class:`Metrics` as in the
lumped simulator, with the *centre of mass* axial velocity for the amplitude (it obeys
``m_tot v_c' = W_0 - WOB + wall friction`` exactly, the lumped model's equation) and the bit's
speed for stick-slip. Diverged runs get a status and ``inf`` metrics.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from dfwopt.models.bits import NBIT
from dfwopt.core.schema import opt, q
from dfwopt.sim import _fem_kernels as FK
from dfwopt.sim import _core as K
from dfwopt.sim._core import ring_length
from dfwopt.models.fem.assembly import AXIAL, TORSIONAL, FEMModel, default_cutoff_hz
from dfwopt.sim.lumped import run_speeds, time_grid
from dfwopt.sim.metrics import Metrics
from dfwopt.models.bits import PDCBit, RollerConeBit
from dfwopt.core.units import rpm_to_rad_s

__all__ = ["FEMLateral", "SimModel", "FEMSimResult", "prepare", "simulate", "default_step",
           "steady_state", "INITIAL_CONDITIONS"]

INITIAL_CONDITIONS = ("steady", "startup")


@dataclass(frozen=True)
class FEMLateral:
    """Lateral physics of a FEM simulation (seed eqs 3.4-3.9, 3.28; docs/theory/lateral.md).

    The seed leaves the wellbore diameter, contact stiffness, wall friction and regularisation
    open; the defaults are stated assumptions: the hole is the bit's diameter (2a, gauge hole),
    K_b = 1e8 N/m as in the lumped :class:`~dfwopt.sim.lumped.Lateral`, mu_w = 0.3 (steel
    on rock with mud), the friction regularised over 0.05 m/s of slip, unbalance e_0 = 5 mm on
    every BHA section (435 kg m on 87 t, sec 5.3), WOB tilt 3 deg. The bit node sits in its own
    gauge hole (``bit_clearance``) and is frictionless there by default: its gauge cutters cut
    the wall rather than rub it, and with mu_w on a 1 mm clearance the friction drives a
    backward whirl of the bit node at ``R w / c`` (~1,400 rad/s at 150 rpm) that the lumped
    bit mass cannot represent.
    """

    wellbore_diameter: float | None = q("m", None, doc="hole diameter (default: bit diameter)")
    bit_clearance: float = q("m", 1e-3, ge=0.0, doc="radial clearance of the bit node")
    contact_stiffness: float = q("N/m", 1e8, doc="wellbore penalty stiffness K_b")
    contact_damping: float = q("N*s/m", 0.0, ge=0.0, doc="normal damping while closing")
    wall_friction: float = q("1", 0.3, ge=0.0, doc="Coulomb coefficient mu_w")
    bit_wall_friction: float = q("1", 0.0, ge=0.0, doc="mu_w of the bit node in its gauge")
    friction_regularisation: float = q("m/s", 0.05, doc="slip speed v_reg of the smoothing")
    eccentricity: float = q("m", 5e-3, ge=0.0, doc="mass unbalance e_0")
    unbalanced_sections: tuple[int, ...] | None = opt(None, doc="indices into sections + "
                                                                "drill_pipe; default: the BHA")
    wob_inclination: float = q("rad", math.radians(3.0), ge=0.0, doc="bit tilt alpha (3.28)")
    tilt_feedback: bool | None = opt(None, doc="add the bit node's bending rotation to the "
                                     "tilt (default: when the model has the geometric "
                                     "stiffness)")


@dataclass(frozen=True, eq=False)
class SimModel:
    """The arrays the kernel reads (built by :func:`prepare`; plain C-contiguous arrays)."""

    model: FEMModel
    rA: int
    rL: int
    Ma_inv: np.ndarray
    AKa: np.ndarray
    ACa: np.ndarray
    bax: np.ndarray
    btor: np.ndarray
    mbax: np.ndarray
    mbtor: np.ndarray
    sb: float
    mT: np.ndarray
    cT: np.ndarray
    com: np.ndarray
    om: np.ndarray
    zrow: np.ndarray
    trow: np.ndarray
    mz: np.ndarray
    mt: np.ndarray
    AKl: np.ndarray
    ACl: np.ndarray
    AGl: np.ndarray
    xrow: np.ndarray
    yrow: np.ndarray
    mx: np.ndarray
    my: np.ndarray
    bthx: np.ndarray
    bthy: np.ndarray
    node_mass: np.ndarray
    Ta: np.ndarray
    Tl: np.ndarray
    Ka: np.ndarray
    Ca: np.ndarray
    Kl: np.ndarray
    Cl: np.ndarray
    Ml: np.ndarray
    Ma: np.ndarray
    rigid_axial: np.ndarray
    unit_rotation: np.ndarray
    axial_damping_total: float
    total_mass: float
    polar_inertia: float
    cutoff_hz: float
    lateral_modes: int

    @property
    def n_nodes(self) -> int:
        return self.model.n_nodes


@dataclass(frozen=True)
class FEMSimResult:
    """Histories (P, T) sampled at ``t`` (NaN after a run diverged), metrics, statuses.

    ``lateral_x``, ``lateral_y``, ``contact_force`` are (P, R, T) at ``record_nodes``.
    ``axial_velocity`` is the centre-of-mass axial velocity (what :attr:`metrics` uses);
    ``bit_velocity`` the bit's. ``contact_fraction``: share of window steps with some node in
    wellbore contact; ``peak_contact_force_n``, ``max_lateral_m`` (any node),
    ``peak_friction_torque_n_m`` (wall friction torque at one node), ``bit_velocity_amplitude``
    [mm/s] and ``bit_velocity_growth`` (as ``metrics.amplitude_growth``, on the bit's axial
    velocity: it sees the flexible modes that the centre of mass hardly feels); all ``inf``
    for a diverged run."""

    t: np.ndarray
    bit_position: np.ndarray
    bit_velocity: np.ndarray
    bit_angle: np.ndarray
    bit_speed: np.ndarray
    depth_of_cut: np.ndarray
    wob: np.ndarray
    tob: np.ndarray
    axial_position: np.ndarray
    axial_velocity: np.ndarray
    com_acceleration: np.ndarray
    spin: np.ndarray
    lateral_x: np.ndarray
    lateral_y: np.ndarray
    contact_force: np.ndarray
    record_nodes: np.ndarray
    diverged: np.ndarray
    status: np.ndarray
    metrics: Metrics
    bit_velocity_amplitude_mm_per_s: np.ndarray
    bit_velocity_growth: np.ndarray
    contact_fraction: np.ndarray
    peak_contact_force_n: np.ndarray
    max_lateral_m: np.ndarray
    peak_friction_torque_n_m: np.ndarray
    dt: float
    speed_rad_s: np.ndarray
    formation_stiffness_n_per_m: np.ndarray
    static_load_n: np.ndarray

    STATUS_TEXT = {K.STATUS_OK: "ok", K.STATUS_BLOWUP: "blew up (non-finite, |v| > 50 m/s or "
                   "lateral > 1 m)", K.STATUS_HISTORY: "delay longer than the history buffer",
                   K.STATUS_FAST: "bit speed so high that the blade delay is under two steps"}

    def status_text(self, i: int) -> str:
        return self.STATUS_TEXT[int(self.status[i])]


def _inv(M):
    return np.ascontiguousarray(sla.inv(0.5 * (M + M.T)))


def _c(a):
    return np.ascontiguousarray(a, dtype=float)


def prepare(model: FEMModel, cutoff_hz: float | None = None, n_modes: int | None = None,
            lateral: bool = True, lateral_modes: int = 0,
            lateral_spec: FEMLateral | None = None) -> SimModel:
    """Reduce ``model`` for the simulator and precompute the kernel's arrays.

    Parameters
    ----------
    model : FEMModel
    cutoff_hz, n_modes : axial-torsional Craig-Bampton (bit u_z, theta_z kept exactly): the
        fixed-interface modes kept (:meth:`FEMModel.reduce`). Default
        :func:`dfwopt.models.fem.assembly.default_cutoff_hz` (120 Hz: three times the blade-passing
        frequency at 300 rpm). A 40 Hz cut converges the onset at 5 % structural damping
        (98.87 vs 98.97 rpm with all modes) but not at 1 %, where the higher lobes of the
        delay reach modes above 40 Hz (918 vs 194.7 rpm): only the default is safe for light
        damping.
    lateral : bool
        Build the lateral block (u_x, u_y of every node kept; the rotations condensed).
    lateral_modes : fixed-interface lateral modes kept beyond the contact DOFs (the bending
        rotations of the elements between the nodes). Default 0: Guyan condensation of the
        rotations (their rotary inertia is lumped statically), which is what keeps the lateral
        block at 2 x n_nodes coordinates; more modes add the elements' own bending.
    lateral_spec : FEMLateral, optional
        Only for the node masses of the unbalanced sections (default :class:`FEMLateral`).
    """
    if not isinstance(model, FEMModel):
        raise ValueError(f"model: expected a FEMModel, got {type(model).__name__}")
    if cutoff_hz is None and n_modes is None:
        cutoff_hz = default_cutoff_hz()
    red = model.reduce(n_modes=n_modes, cutoff_hz=cutoff_hz, method="craig_bampton",
                       keep=("bit",), directions=("axial", "torsional"))
    n = model.n_dof
    Ta = red.T
    Ma, Ka, Ca = red.M, red.K, red.C
    Mi = _inv(Ma)
    rA = Ma.shape[0]
    bax, btor = _c(red.bit_rows[0]), _c(red.bit_rows[1])
    mbax, mbtor = _c(Mi @ bax), _c(Mi @ btor)
    eA = (model.dof_direction == AXIAL).astype(float)
    eT = (model.dof_direction == TORSIONAL).astype(float)
    m_tot = float(eA @ model.M @ eA)
    J_tot = float(eT @ model.M @ eT)
    # absolute torsional damping of a rigid spin (module docstring)
    c_abs = model.C @ eT
    clamped = model.dof_map[model.top_node, 5] < 0
    if clamped:
        beta = float(model.rayleigh[1])
        c_abs = c_abs - beta * (model.K @ eT) * (model.dof_direction == TORSIONAL)
    c_abs = np.where(model.dof_direction == TORSIONAL, c_abs, 0.0)
    mT = _c(Mi @ (Ta.T @ (model.M @ eT)))
    cT = _c(Mi @ (Ta.T @ c_abs))
    com = _c((eA @ model.M @ Ta) / m_tot)
    om = _c((eT @ model.M @ Ta) / J_tot)
    N = model.n_nodes
    zrow = np.zeros((N, rA))
    trow = np.zeros((N, rA))
    for i in range(N):
        dz, dt_ = model.dof_map[i, 2], model.dof_map[i, 5]
        if dz >= 0:
            zrow[i] = Ta[dz]
        if dt_ >= 0:
            trow[i] = Ta[dt_]
    mz, mt = _c(zrow @ Mi.T), _c(trow @ Mi.T)
    # rigid axial translation and a unit rigid rotation in reduced coordinates
    ia = np.flatnonzero(model.dof_direction == AXIAL)
    it = np.flatnonzero(model.dof_direction == TORSIONAL)
    r0 = np.linalg.lstsq(Ta[ia], np.ones(ia.size), rcond=None)[0]
    u_rot = np.linalg.lstsq(Ta[it], np.ones(it.size), rcond=None)[0]
    r0 = r0 / (bax @ r0)
    c_ax = float(eA @ model.C @ eA)
    lat_spec = lateral_spec or FEMLateral()
    node_mass = _node_masses(model, lat_spec)
    if lateral:
        redl = model.reduce(n_modes=int(lateral_modes), method="craig_bampton",
                            keep=("contact",), directions=("lateral",))
        Tl = redl.T
        Ml, Kl, Cl, Gl = redl.M, redl.K, redl.C, redl.G
        Mli = _inv(Ml)
        rL = Ml.shape[0]
        xrow = _c(redl.lateral_rows[:, 0, :])
        yrow = _c(redl.lateral_rows[:, 1, :])
        mx, my = _c(xrow @ Mli.T), _c(yrow @ Mli.T)
        AKl, ACl, AGl = _c(-Mli @ Kl), _c(-Mli @ Cl), _c(-Mli @ Gl)
        bthx = np.zeros(rL)
        bthy = np.zeros(rL)
        if model.dof_map[0, 3] >= 0:
            bthx = _c(Tl[model.dof_map[0, 3]])
        if model.dof_map[0, 4] >= 0:
            bthy = _c(Tl[model.dof_map[0, 4]])
        lcut = int(lateral_modes)
    else:
        rL = 0
        Tl = np.zeros((n, 0))
        Ml = Kl = Cl = AKl = ACl = AGl = np.zeros((0, 0))
        xrow = yrow = mx = my = np.zeros((N, 0))
        bthx = bthy = np.zeros(0)
        lcut = 0
    return SimModel(model=model, rA=rA, rL=rL, Ma_inv=Mi, AKa=_c(-Mi @ Ka), ACa=_c(-Mi @ Ca),
                    bax=bax, btor=btor, mbax=mbax, mbtor=mbtor, sb=float(btor @ mbtor), mT=mT,
                    cT=cT, com=com, om=om, zrow=_c(zrow), trow=_c(trow), mz=mz, mt=mt, AKl=AKl,
                    ACl=ACl, AGl=AGl, xrow=xrow, yrow=yrow, mx=mx, my=my, bthx=bthx, bthy=bthy,
                    node_mass=node_mass, Ta=_c(Ta), Tl=_c(Tl), Ka=Ka, Ca=Ca, Kl=_c(Kl),
                    Cl=_c(Cl), Ml=_c(Ml), Ma=Ma, rigid_axial=_c(r0), unit_rotation=_c(u_rot),
                    axial_damping_total=c_ax, total_mass=m_tot, polar_inertia=J_tot,
                    cutoff_hz=float(red.cutoff_hz), lateral_modes=lcut)


def _unit_index(rows):
    """Per row: the index of its single unit entry (a Craig-Bampton boundary DOF), else -1."""
    out = -np.ones(rows.shape[0], dtype=np.int64)
    for i, r in enumerate(rows):
        nz = np.flatnonzero(r)
        if nz.size == 1 and r[nz[0]] == 1.0:
            out[i] = nz[0]
    return out


def _node_masses(model: FEMModel, lat: FEMLateral) -> np.ndarray:
    """Each node's share of the mass of the unbalanced sections [kg] (half of each element)."""
    spec = model.spec
    secs = list(spec.sections) + list(spec.drill_pipe)
    which = (tuple(range(len(spec.sections))) if lat.unbalanced_sections is None
             else tuple(lat.unbalanced_sections))
    for k in which:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < len(secs):
            raise ValueError(f"lateral.unbalanced_sections: {k!r} is not a section index in "
                             f"[0, {len(secs) - 1}]")
    tops = np.cumsum([s.length for s in secs])
    z = model.node_depths
    out = np.zeros(model.n_nodes)
    for e in range(model.n_nodes - 1):
        mid = 0.5 * (z[e] + z[e + 1])
        k = int(min(np.searchsorted(tops, mid), len(secs) - 1))
        if k not in which:
            continue
        s = secs[k]
        A = math.pi / 4 * (s.outer_diameter ** 2 - s.inner_diameter ** 2)
        m = s.density * A * (z[e + 1] - z[e])
        out[e] += 0.5 * m
        out[e + 1] += 0.5 * m
    return out


def default_step(sm: SimModel, k_c_max: float, contact_stiffness: float | None = None,
                 dt_max: float = 2e-3, h_lambda: float = 0.5, h_overdamped: float = 2.0) -> float:
    """Step [s] from the eigenvalues lambda of the first-order reduced blocks, with the rock
    spring ``k_c_max`` on the bit's u_z and (lateral) the wellbore penalty
    ``contact_stiffness`` on every node engaged at once: ``min(dt_max, min_lambda b/|lambda|)``
    with ``b = h_lambda`` for an oscillatory eigenvalue (damping ratio < 0.7) and
    ``b = h_overdamped`` for a (nearly) overdamped one.

    RK4 is stable to ``|lambda h|`` of about 2.6-2.8 over the left half plane. An oscillatory mode
    needs accuracy: at ``h |lambda| = 0.5`` the phase error is under 0.1 % per period. An overdamped
    one (the kept fixed-interface modes high above the first flexible mode, which
    stiffness-proportional damping overdamps) only needs stability. The 2 ms cap is the lumped
    simulator's (blade delay many steps long, bounce events resolved). Friction regularisation
    adds ``mu_w F_n / v_reg`` of damping per node in contact, which this bound does not see:
    keep ``v_reg`` large enough (:class:`FEMLateral`)."""
    def bound(Mm, Kk, Cc):
        r = Mm.shape[0]
        if r == 0:
            return math.inf
        Mi = _inv(Mm)
        A = np.zeros((2 * r, 2 * r))
        A[:r, r:] = np.eye(r)
        A[r:, :r] = -Mi @ Kk
        A[r:, r:] = -Mi @ Cc
        lam = np.linalg.eigvals(A)
        mag = np.abs(lam)
        ok = mag > 0
        zeta = -lam.real[ok] / mag[ok]
        b = np.where(zeta < 0.7, h_lambda, h_overdamped) / mag[ok]
        return float(b.min()) if b.size else math.inf
    Kk = sm.Ka + k_c_max * np.outer(sm.bax, sm.bax)
    h = bound(sm.Ma, Kk, sm.Ca)
    if sm.rL and contact_stiffness:
        Kl = sm.Kl + contact_stiffness * (sm.xrow.T @ sm.xrow + sm.yrow.T @ sm.yrow)
        h = min(h, bound(sm.Ml, Kl, sm.Cl))
    return min(dt_max, h)


def steady_state(sm: SimModel, bit, speed_rad_s: float, static_load: float,
                 inclination: float = 0.0, gravity: float = 9.81) -> dict:
    """Steady drilling of the reduced model at top-drive speed w_d [rad/s] and W_0 [N].

    PDC: the depth of cut per revolution from ``WOB cos(alpha) = W_0 - C_ax v`` (C_ax the
    absolute axial damping of a rigid translation, 0 unless mud/mass damping) with
    ``v = d w_d/2 pi``; roller cone: ROP (3.27), bit at W_0/k_c below the surface. Returns
    ``eta`` (static reduced coordinates with the bit at u_z = 0 (PDC) or W_0 / k_c), ``rop``,
    ``wob``, ``tob``, ``depth_of_cut``."""
    w = float(speed_rad_s)
    W0 = float(static_load)
    ca = math.cos(inclination)
    pdc = isinstance(bit, PDCBit)
    if pdc:
        bp = bit.kernel_parameters()
        from dfwopt.models.bits import B_WC, B_WF, pdc_forces
        # WOB = Wc d + Wf, WOB cos = W0 - c_ax d w / 2pi
        d = (W0 - ca * bp[B_WF]) / (ca * bp[B_WC] + sm.axial_damping_total * w / (2 * math.pi))
        if d <= 0:
            raise ValueError(f"static_load: {W0:g} N does not exceed the frictional WOB "
                             f"{bp[B_WF]:g} N: the bit does not drill")
        wob, tob, _ = pdc_forces(bp, 0, d, w)
        rop = d * w / (2 * math.pi)
        xb = 0.0
    else:
        ss = bit.steady_state(W0, w)
        rop, wob, tob, d = ss["rop_m_per_s"], ss["wob_n"], ss["tob_n_m"], ss["depth_of_cut_m"]
        wob = W0 / ca
        xb = W0 / bit.formation_stiffness
    model = sm.model
    eA = (model.dof_direction == AXIAL).astype(float)
    f = model.static_forces(W0, gravity)
    f = f - rop * (model.C @ eA)
    F = sm.Ta.T @ f - wob * ca * sm.bax - tob * sm.btor - (sm.Ma @ sm.cT) * w
    eta = np.linalg.lstsq(sm.Ka, F, rcond=None)[0]
    eta = eta + (xb - sm.bax @ eta) * sm.rigid_axial
    return {"eta": eta, "rop_m_per_s": rop, "wob_n": wob, "tob_n_m": tob, "depth_of_cut_m": d}


def _bc(a, P, name):
    try:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(a, float), (P,)), dtype=float)
    except ValueError:
        raise ValueError(f"{name}: shape {np.shape(a)} does not broadcast to ({P},)") from None


def simulate(sm: SimModel, bit: PDCBit | RollerConeBit, speed_rad_s, *,
             static_load=100e3, formation_stiffness=None, lateral: bool | FEMLateral = False,
             eccentricity=None, wob_inclination=None, initial: str = "steady",
             perturbation_m_per_s=1e-3, rotary_kick_rad_per_s=0.0, lateral_offset_m=0.0,
             lateral_velocity_m_per_s=0.0, ramp_s: float = 2.0, t_end: float = 20.0,
             dt: float | None = None, h_lambda: float = 0.5, record: bool = True,
             record_dt: float | None = None, window_s: float | None = None,
             record_nodes=None, max_delay_s: float = 10.0, surface: str = "trajectory",
             gravity: float = 9.81, sprung_kick_m_per_s=None, depth_of_cut_step=0.0,
             prior_formation_stiffness=None, prior_static_load=None,
             judge_from_s=None) -> FEMSimResult:
    """Simulate P runs of one reduced FEM model (module docstring).

    Parameters
    ----------
    sm : SimModel from :func:`prepare`.
    bit : PDC (Table 5.1) or roller-cone (Table 5.2) bit; k_c overridden per run.
    speed_rad_s : (P,) top-drive speeds [rad/s].
    static_load : scalar or (P,) W_0 [N] (hook load from :meth:`FEMModel.static_forces`).
    formation_stiffness : scalar or (P,) k_c [N/m] (PDC: eps scaled).
    lateral : False (axial-torsional only), True or a :class:`FEMLateral`. Needs ``sm`` built
        with ``lateral=True``.
    eccentricity, wob_inclination : scalar or (P,) overriding the FEMLateral values [m, rad].
    initial : "steady" (steady drilling + kicks) or "startup" (at rest on a flat bottom with
        W_0, the top drive ramped over ``ramp_s``).
    perturbation_m_per_s : scalar or (P,) axial velocity kick of the whole string [m/s].
    rotary_kick_rad_per_s : scalar or (P,) rigid spin kick [rad/s].
    lateral_offset_m, lateral_velocity_m_per_s : scalar or (P,) initial uniform u_x offset and
        u_y velocity of every node (a whirl start) [m, m/s].
    t_end, dt, h_lambda : duration, step (default :func:`default_step` with ``h_lambda``).
    record, record_dt, window_s, record_nodes : histories (every ``record_dt``), the metrics
        window (default min(5, t_end/2) s at the end), nodes whose lateral motion and contact
        force are recorded (default: the bit node and the node nearest mid-BHA).
    max_delay_s : history ring length [s] (a longer stick stops the run with status 2).
    surface : "trajectory" or "memory" (as in :func:`dfwopt.sim.lumped.simulate`).
    gravity : [m/s^2] for :meth:`FEMModel.static_forces`.
    sprung_kick_m_per_s : scalar or (P,), optional (``steady``): axial velocity kick of every
        attachment's own u_z DOF (the lumped ``sprung_kick_m_per_s``) while the string gets
        ``perturbation_m_per_s``; None: the attachments move with the string. The physical
        velocity field is projected onto the reduced basis (least squares over the axial DOFs).
    depth_of_cut_step : scalar or (P,) (``steady``, PDC): the depth of cut stepped by this
        fraction of its steady value at t = 0 (the string displaced rigidly by ``fraction d /
        n`` against the surface the previous blade left), as the lumped simulator.
    prior_formation_stiffness, prior_static_load : scalar or (P,), optional (``steady``): the
        steady start is that of this k_c / W_0 (default the run's), then the run's k_c and W_0
        act (formation change, weight step).
    judge_from_s : scalar or (P,): time [s] from which ``metrics.off_bottom_time_s`` counts
        off-bottom time (default 0; ``ramp_s`` for ``startup``), as the lumped simulator.
    """
    st = setup(**locals())
    rec, acc, status, _ = FK.simulate_batch(st.par, st.s0, st.stuck0, st.dt, st.grid_steps,
                                            st.ring, st.shared, st.ca, st.hook, hist0=st.hist0)
    return _result(rec, acc, status, st.grid, st.dt, st.nodes, st.inp)


def simulate_arguments(sm, bit, speed_rad_s, **kwargs) -> dict:
    """Every argument of :func:`simulate` by name, the ones not given at its defaults (for
    :func:`setup` from another simulator: :func:`dfwopt.sim.coupled.simulate`)."""
    import inspect
    bound = inspect.signature(simulate).bind(sm, bit, speed_rad_s, **kwargs)
    bound.apply_defaults()
    return dict(bound.arguments)


@dataclass(frozen=True, eq=False)
class Setup:
    """Everything :func:`simulate` hands the kernel, built by :func:`setup` (also the FEM part
    of :func:`dfwopt.sim.coupled.simulate`): checked inputs, per-run parameters, initial states
    and histories, the step, the time grid, the recorded nodes and the shared arrays."""

    inp: "_Inputs"
    par: np.ndarray
    s0: np.ndarray
    hist0: np.ndarray
    stuck0: np.ndarray
    ca: np.ndarray
    hook: np.ndarray
    dt: float
    grid: tuple
    nodes: np.ndarray
    shared: dict
    ring: int
    record: bool

    @property
    def grid_steps(self) -> tuple:
        return self.grid[:4] + (self.record,)


def setup(sm, bit, speed_rad_s, *, static_load, formation_stiffness, lateral, eccentricity,
          wob_inclination, initial, perturbation_m_per_s, rotary_kick_rad_per_s,
          lateral_offset_m, lateral_velocity_m_per_s, ramp_s, t_end, dt, h_lambda, record,
          record_dt, window_s, record_nodes, max_delay_s, surface, gravity,
          sprung_kick_m_per_s, depth_of_cut_step, prior_formation_stiffness, prior_static_load,
          judge_from_s, extra_channels: int = 0) -> Setup:
    """Check :func:`simulate`'s arguments (every one, by its name; their defaults are
    :func:`simulate`'s: :func:`simulate_arguments`) and build its :class:`Setup`;
    ``extra_channels`` recorded channels per run beyond the FEM's (the size check)."""
    inp = _inputs(sm, bit, speed_rad_s, static_load, formation_stiffness, lateral, eccentricity,
                  wob_inclination, initial, surface, t_end, perturbation_m_per_s,
                  rotary_kick_rad_per_s, sprung_kick_m_per_s, depth_of_cut_step,
                  prior_formation_stiffness, prior_static_load, judge_from_s, ramp_s,
                  lateral_offset_m, lateral_velocity_m_per_s)
    par, s0, hist0, stuck0, ca, hook = _initial_states(sm, bit, inp, initial, surface, ramp_s,
                                                       gravity)
    lat = inp.lat
    if dt is None:
        dt = default_step(sm, float(inp.kc.max()), lat.contact_stiffness if lat else None,
                          h_lambda=h_lambda)
    grid = time_grid(t_end, dt, window_s, record_dt, record)
    nodes = _record_nodes(sm.model, record_nodes)
    nch = FK.NREC0 + 3 * nodes.size + int(extra_channels)
    if record and 8.0 * inp.P * nch * grid[3] > 2e9:
        raise ValueError("record: the histories would exceed 2 GB; pass record=False or a "
                         "coarser record_dt")
    shared = _kernel_arrays(sm, bit, lat, inp.node_mass, nodes)
    return Setup(inp=inp, par=par, s0=s0, hist0=hist0, stuck0=stuck0, ca=ca, hook=hook,
                 dt=float(dt), grid=grid, nodes=nodes, shared=shared,
                 ring=ring_length(max_delay_s, dt), record=bool(record))


@dataclass(frozen=True)
class _Inputs:
    """The checked per-run inputs of :func:`simulate`, each (P,) unless said."""

    P: int
    w_d: np.ndarray
    pdc: bool
    kc: np.ndarray
    W0: np.ndarray
    lat: FEMLateral | None
    node_mass: np.ndarray
    e0: np.ndarray
    alpha: np.ndarray
    kick: np.ndarray
    rkick: np.ndarray
    skick: np.ndarray | None
    d_step: np.ndarray
    kc_pre: np.ndarray
    w0_pre: np.ndarray
    judge: np.ndarray
    loff: np.ndarray
    lvel: np.ndarray


def _inputs(sm, bit, speed_rad_s, static_load, formation_stiffness, lateral, eccentricity,
            wob_inclination, initial, surface, t_end, perturbation_m_per_s,
            rotary_kick_rad_per_s, sprung_kick_m_per_s, depth_of_cut_step,
            prior_formation_stiffness, prior_static_load, judge_from_s, ramp_s,
            lateral_offset_m, lateral_velocity_m_per_s) -> _Inputs:
    """Check :func:`simulate`'s arguments (errors name the argument) and broadcast them."""
    if not isinstance(sm, SimModel):
        raise ValueError(f"sm: expected a SimModel from fem_sim.prepare, got "
                         f"{type(sm).__name__}")
    w_d, pdc = run_speeds(speed_rad_s, bit)
    P = w_d.size
    kc = _bc(bit.k_c if formation_stiffness is None else formation_stiffness, P,
             "formation_stiffness")
    if np.any(~np.isfinite(kc)) or np.any(kc <= 0):
        raise ValueError("formation_stiffness: must be positive and finite [N/m]")
    W0 = _bc(static_load, P, "static_load")
    if np.any(~np.isfinite(W0)) or np.any(W0 <= 0):
        raise ValueError("static_load: must be positive and finite [N]")
    if initial not in INITIAL_CONDITIONS:
        raise ValueError(f"initial: must be one of {INITIAL_CONDITIONS}, got {initial!r}")
    if surface not in ("trajectory", "memory"):
        raise ValueError(f"surface: must be 'trajectory' or 'memory', got {surface!r}")
    if not (t_end > 0 and math.isfinite(t_end)):
        raise ValueError(f"t_end: must be > 0 s, got {t_end}")
    lat = FEMLateral() if lateral is True else (lateral or None)
    if lat is not None and sm.rL == 0:
        raise ValueError("lateral: the SimModel was prepared without the lateral block "
                         "(prepare(..., lateral=True))")
    if lat is not None and lat.unbalanced_sections is not None:
        node_mass = _node_masses(sm.model, lat)
    else:
        node_mass = sm.node_mass
    e0 = _bc((lat.eccentricity if lat else 0.0) if eccentricity is None else eccentricity, P,
             "eccentricity")
    alpha = _bc((lat.wob_inclination if lat else 0.0) if wob_inclination is None
                else wob_inclination, P, "wob_inclination")
    if np.any(e0 < 0) or np.any(alpha < 0) or np.any(alpha >= math.pi / 2):
        raise ValueError("eccentricity, wob_inclination: must be >= 0 (and the tilt < pi/2)")
    skick = None if sprung_kick_m_per_s is None else _bc(sprung_kick_m_per_s, P,
                                                         "sprung_kick_m_per_s")
    d_step = _bc(depth_of_cut_step, P, "depth_of_cut_step")
    if not pdc and np.any(d_step != 0):
        raise ValueError("depth_of_cut_step: defined for a PDC bit only")
    kc_pre = kc.copy() if prior_formation_stiffness is None else _bc(
        prior_formation_stiffness, P, "prior_formation_stiffness")
    w0_pre = W0.copy() if prior_static_load is None else _bc(prior_static_load, P,
                                                            "prior_static_load")
    if np.any(~np.isfinite(kc_pre)) or np.any(kc_pre <= 0) or np.any(~np.isfinite(w0_pre)) \
            or np.any(w0_pre <= 0):
        raise ValueError("prior_formation_stiffness, prior_static_load: must be > 0")
    judge = _bc((ramp_s if initial == "startup" else 0.0) if judge_from_s is None
                else judge_from_s, P, "judge_from_s")
    return _Inputs(P=P, w_d=w_d, pdc=pdc, kc=kc, W0=W0, lat=lat, node_mass=node_mass, e0=e0,
                   alpha=alpha, kick=_bc(perturbation_m_per_s, P, "perturbation_m_per_s"),
                   rkick=_bc(rotary_kick_rad_per_s, P, "rotary_kick_rad_per_s"), skick=skick,
                   d_step=d_step, kc_pre=kc_pre, w0_pre=w0_pre, judge=judge,
                   loff=_bc(lateral_offset_m, P, "lateral_offset_m"),
                   lvel=_bc(lateral_velocity_m_per_s, P, "lateral_velocity_m_per_s"))


def _initial_states(sm, bit, inp: _Inputs, initial, surface, ramp_s, gravity):
    """Per-run kernel parameters, initial states and linear histories before t = 0:
    ``(par (P, NPAR), s0 (P, NS), hist0 (P, 4), stuck0 (P,), ca (P, rA), hook (P, rA))``;
    ``ca`` the constant acceleration of the static forces, ``hook`` that of the hook spring
    per second of steady advance."""
    model = sm.model
    P, lat = inp.P, inp.lat
    rA, rL = sm.rA, (sm.rL if lat is not None else 0)
    par = np.zeros((P, FK.NPAR))
    s0 = np.zeros((P, 2 * (rA + rL)))
    hist0 = np.zeros((P, 4))
    stuck0 = np.zeros(P, np.bool_)
    ca = np.zeros((P, rA))
    hook = np.zeros((P, rA))
    hook_row = sm.Ma_inv @ sm.Ta[model.dof(model.top_node, "u_z")]
    ia = np.flatnonzero(model.dof_direction == AXIAL)
    att_z = np.array([d["u_z"] for d in model.attachment_dofs
                      if d.get("u_z", -1) >= 0], dtype=np.int64)
    sprung_rows = np.isin(ia, att_z)
    Ta_ax_pinv = np.linalg.pinv(sm.Ta[ia]) if (inp.skick is not None and sprung_rows.any()) \
        else None
    for p in range(P):
        b = bit.with_stiffness(inp.kc[p])
        pr = par[p]
        pr[FK.P_WD] = inp.w_d[p]
        pr[FK.P_SURFMEM] = 1.0 if surface == "memory" else 0.0
        pr[FK.P_E0SCALE] = inp.e0[p] if lat is not None else 0.0
        pr[FK.P_SINA] = math.sin(inp.alpha[p]) if lat is not None else 0.0
        pr[FK.P_TJUDGE] = inp.judge[p]
        pr[FK.P_BIT:FK.P_BIT + NBIT] = (b.kernel_parameters() if inp.pdc else
                                        b.kernel_parameters(inp.W0[p], inp.w_d[p]))
        f = model.static_forces(inp.W0[p], gravity)
        ca[p] = sm.Ma_inv @ (sm.Ta.T @ f)
        if initial == "steady":
            _steady_start(sm, bit, b, inp, p, f, hook_row, sprung_rows, Ta_ax_pinv, gravity,
                          s0[p], hist0[p], hook[p], pr)
        else:  # at rest on a flat bottom carrying W_0, top drive ramped from rest
            if inp.d_step[p] or inp.kc_pre[p] != inp.kc[p] or inp.w0_pre[p] != inp.W0[p] or \
                    (inp.skick is not None and inp.skick[p]):
                raise ValueError("depth_of_cut_step, prior_*, sprung_kick_m_per_s: only with "
                                 "initial='steady'")
            F = sm.Ta.T @ f - inp.W0[p] * sm.bax
            eta = np.linalg.lstsq(sm.Ka, F, rcond=None)[0]
            eta = eta - (sm.bax @ eta) * sm.rigid_axial
            s0[p, :rA] = eta
            pr[FK.P_RAMP] = ramp_s
            pr[FK.P_TH0] = -float(sm.btor @ eta)
            hist0[p] = (0.0, 0.0, 0.0, inp.w_d[p])
            stuck0[p] = True
        if rL and (inp.loff[p] or inp.lvel[p]):
            free = sm.xrow.any(axis=1)
            lx = np.linalg.lstsq(sm.xrow[free], np.full(free.sum(), inp.loff[p]), rcond=None)[0]
            ly = np.linalg.lstsq(sm.yrow[free], np.full(free.sum(), inp.lvel[p]), rcond=None)[0]
            s0[p, 2 * rA:2 * rA + rL] = lx
            s0[p, 2 * rA + rL:] = ly
    return par, s0, hist0, stuck0, ca, hook


def _steady_start(sm, bit, b, inp: _Inputs, p, f, hook_row, sprung_rows, Ta_ax_pinv, gravity,
                  s0, hist0, hook, pr):
    """Fill run ``p``'s steady start (state ``s0``, history ``hist0``, hook term ``hook``,
    drive lag in ``pr``): steady drilling of the prior k_c / W_0, then the kicks and the
    depth-of-cut step (:func:`simulate`)."""
    rA = sm.rA
    a_incl = inp.alpha[p] if inp.lat is not None else 0.0
    b_pre = b if inp.kc_pre[p] == inp.kc[p] else bit.with_stiffness(inp.kc_pre[p])
    ss = steady_state(sm, b_pre, inp.w_d[p], inp.w0_pre[p], a_incl, gravity)
    eta = ss["eta"]
    v = ss["rop_m_per_s"]
    if sm.model.spec.hook_stiffness > 0:
        hook[:] = hook_row * sm.model.spec.hook_stiffness * v
    hist0[:] = (float(sm.bax @ eta), v, 0.0, inp.w_d[p])
    if inp.d_step[p]:  # deeper than the surface the previous blade left (lumped rule)
        eta = eta + inp.d_step[p] * ss["depth_of_cut_m"] / bit.n_blades * sm.rigid_axial
    s0[:rA] = eta
    vel = (v + inp.kick[p]) * sm.rigid_axial
    if Ta_ax_pinv is not None:
        phys = np.where(sprung_rows, v + inp.skick[p], v + inp.kick[p])
        vel = Ta_ax_pinv @ phys
    s0[rA:2 * rA] = vel + inp.rkick[p] * sm.unit_rotation
    pr[FK.P_TH0] = -float(sm.btor @ eta)


def _record_nodes(model, record_nodes):
    """The recorded nodes (default: the bit node and the node nearest mid-BHA)."""
    if record_nodes is None:
        return np.array([0, model.node_at(0.5 * model.spec.bha_length)], dtype=np.int64)
    nodes = np.atleast_1d(np.asarray(record_nodes, dtype=np.int64))
    if nodes.ndim != 1 or np.any(nodes < 0) or np.any(nodes >= model.n_nodes):
        raise ValueError(f"record_nodes: node indices in [0, {model.n_nodes - 1}]")
    return nodes


def _kernel_arrays(sm, bit, lat, node_mass, nodes) -> dict:
    """The reduced model's arrays shared by the runs, by the names of
    :data:`dfwopt.sim._fem_kernels.Batch`: the SimModel's rows, the lateral geometry
    (clearances, radii, unbalanced node masses, stabiliser contact elements) and scalars."""
    model = sm.model
    rL = sm.rL if lat is not None else 0
    N = model.n_nodes
    D_hole = (2.0 * bit.radius if (lat is None or lat.wellbore_diameter is None)
              else lat.wellbore_diameter)
    rad = 0.5 * model.node_outer_diameters
    clear = 0.5 * D_hole - rad
    if lat is not None:
        clear[0] = lat.bit_clearance
    if lat is not None and np.any(clear < 0):
        raise ValueError(f"lateral.wellbore_diameter: {D_hole:g} m is smaller than a node's OD "
                         f"({2 * rad.max():g} m)")
    free = sm.xrow.any(axis=1) if rL else np.zeros(N, bool)
    clear = np.where(free, clear, np.inf)
    if lat is not None:
        sel = model.stabiliser_clearance > 0
        st_node = model.stabiliser_nodes[sel].astype(np.int64)
        st_k, st_c = model.stabiliser_stiffness[sel], model.stabiliser_damping[sel]
        st_cl = model.stabiliser_clearance[sel]
        lp = np.array([lat.contact_stiffness, lat.contact_damping, lat.wall_friction,
                       lat.friction_regularisation,
                       1.0 if (model.has_geometric_stiffness if lat.tilt_feedback is None
                               else lat.tilt_feedback) else 0.0,
                       lat.bit_wall_friction])
    else:
        st_node = np.zeros(0, np.int64)
        st_k = st_c = st_cl = np.zeros(0)
        lp = np.zeros(FK.NLP)
    z2 = np.zeros((N, 0))
    z0 = np.zeros((0, 0))
    AAl, AGl, xrow, yrow, mx, my = (_c(np.hstack([sm.AKl, sm.ACl])), sm.AGl, sm.xrow, sm.yrow,
                                    sm.mx, sm.my) if rL else (z0, z0, z2, z2, z2, z2)
    bthx, bthy = (sm.bthx, sm.bthy) if rL else (np.zeros(0), np.zeros(0))
    return dict(AAa=_c(np.hstack([sm.AKa, sm.ACa])), bax=sm.bax, btor=sm.btor, mbax=sm.mbax,
                mbtor=sm.mbtor, sb=sm.sb, mT=sm.mT, cT=sm.cT, com=sm.com, om=sm.om,
                zrow=sm.zrow, trow=sm.trow, mz=sm.mz, mt=sm.mt, AAl=AAl, AGl=AGl, xrow=xrow,
                yrow=yrow, mx=mx, my=my, clear=_c(clear), rad=_c(rad), unb=_c(node_mass),
                bthx=_c(bthx), bthy=_c(bthy), st_node=st_node, st_k=_c(st_k), st_c=_c(st_c),
                st_cl=_c(st_cl), lp=_c(lp), xidx=_unit_index(xrow), yidx=_unit_index(yrow),
                rec_nodes=nodes, rA=sm.rA, rL=rL)


def _result(rec, acc, status, grid, dt, nodes, inp: _Inputs) -> FEMSimResult:
    """Wrap the kernel's records, accumulators and statuses into a :class:`FEMSimResult`."""
    n_steps, k_window, rec_every, n_rec, win = grid
    P = inp.P
    diverged = status != K.STATUS_OK
    metrics = Metrics.from_accumulators(acc[:, :K.NACC], diverged, dt, win)
    X = acc[:, K.NACC:]
    n_acc = np.maximum(acc[:, K.A_N], 1.0)

    def fin(v):
        v = np.where(np.isfinite(v), v, np.inf)
        v[diverged | (acc[:, K.A_N] == 0)] = np.inf
        return v
    t = np.arange(n_rec) * dt * rec_every
    R = nodes.size
    if n_rec:
        ch = lambda c: rec[:, c, :]                              # noqa: E731
        lx = rec[:, FK.NREC0:FK.NREC0 + 3 * R:3, :]
        ly = rec[:, FK.NREC0 + 1:FK.NREC0 + 3 * R:3, :]
        fc = rec[:, FK.NREC0 + 2:FK.NREC0 + 3 * R:3, :]
    else:
        e = np.zeros((P, 0))
        ch = lambda c: e                                         # noqa: E731
        lx = ly = fc = np.zeros((P, R, 0))
    return FEMSimResult(
        t=t, bit_position=ch(FK.R_XB), bit_velocity=ch(FK.R_VB), bit_angle=ch(FK.R_PHI),
        bit_speed=ch(FK.R_W), depth_of_cut=ch(FK.R_D), wob=ch(FK.R_WOB), tob=ch(FK.R_TOB),
        axial_position=ch(FK.R_XC), axial_velocity=ch(FK.R_VC), com_acceleration=ch(FK.R_ACC),
        spin=ch(FK.R_OMEGA), lateral_x=lx, lateral_y=ly, contact_force=fc, record_nodes=nodes,
        diverged=diverged, status=status, metrics=metrics,
        bit_velocity_amplitude_mm_per_s=fin(0.5e3 * (X[:, FK.X_VBMAX] - X[:, FK.X_VBMIN])),
        bit_velocity_growth=fin(
            np.maximum(0.5e3 * (X[:, FK.X_VB2MAX] - X[:, FK.X_VB2MIN]), 1e-3)
            / np.maximum(0.5e3 * (X[:, FK.X_VB1MAX] - X[:, FK.X_VB1MIN]), 1e-3)),
        contact_fraction=fin(X[:, FK.X_NCONT] / n_acc), peak_contact_force_n=fin(X[:, FK.X_FNMAX]),
        max_lateral_m=fin(X[:, FK.X_RMAX]), peak_friction_torque_n_m=fin(X[:, FK.X_TFMAX]),
        dt=dt, speed_rad_s=inp.w_d, formation_stiffness_n_per_m=inp.kc, static_load_n=inp.W0)
