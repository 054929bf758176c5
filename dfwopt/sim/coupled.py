"""The flywheel rotors on their magnetic bearings inside the FEM BHA, batched (docs/theory/coupled.md).

One model joins the two halves that :mod:`dfwopt.sim.fem` (the BHA or drillstring of Timoshenko
elements, its bit, wellbore contact and unbalance) and :mod:`dfwopt.sim.levitation` (a rigid or
flexible rotor on its 5-axis AMB loop, seed sec 2.3 and 5.4) simulate apart. Each
:class:`RotorModule` hangs at a height in the collar (its rotor's centre of mass above the bit):

* the **stations**: radial bearing A (above the centre of mass) and B (below it) read the
  collar's displacement at their heights through the FEM's own interpolation
  (:func:`station_rows`: a node's rows at a node, the element's shape functions between
  nodes, so the mesh needs no nodes there; :func:`station_depths` gives the heights for a mesh
  refined there, ``FEMSpec.station_depths``, at the price of a shorter FEM step); the axial
  bearing reads the collar's u_z at B. The loop's stator displacement ``u`` of
  axis ``j`` is the collar's displacement at that station, so the relative displacement the
  sensors and the air gaps see is the rotor's minus the collar's *there*: the collar's tilt and
  bending between A and B are in it. (The loop's sensors read the stator at their actuator's
  station, as :func:`dfwopt.models.rotor.loop.closed_loop` assumes: the few centimetres between
  a sensor and its actuator bend the collar by nothing measurable.)
* the **forces** act both ways: the bearing force on the rotor (coil current and the gap's
  negative stiffness, :func:`~dfwopt.models.rotor.loop.closed_loop`'s ``force`` output) acts on
  the collar at the stations with the opposite sign (through the transposed rows: the
  consistent load of a point force).
* the **rotor** is the loop's own model: rigid or the modally reduced flexible rotor (its
  bending modes above ``FlexibleRotor.cutoff_hz`` reduced away), gyroscopics at the spin
  speed, unbalance, cross-coupled stiffness, sensor noise, amplifier saturation and the current
  limit; the rotor's weight is carried by the bias of the axial bearing and left out, as in
  sec 5.4.

Frames. The FEM's x, y are inertial and so are the loop's axes (the seed models the bearings in
the inertial frame too; their rotation with the collar at drilling speed, 3 Hz against the
loop's bandwidth of hundreds of Hz, is left out, as in :mod:`dfwopt.sim.levitation`); the rotor
spins in the sense of the drilling rotation.

Time stepping (:mod:`dfwopt.sim._coupled_kernels`). The FEM string takes its RK4 steps of
:func:`dfwopt.sim.fem.default_step`; over each, every rotor loop takes ``substeps`` exact
steps (:mod:`dfwopt.sim._rotor_kernels`: the unbalance exact, the collar's motion a
first-order hold, saturation held per sub-step). Two-way, the loops step first, on the collar's
motion predicted to second order from the step's start, and their mean bearing force acts on
the collar through the same step (the rotor's input is right to O(h^3) per step; a force that
lagged one step behind would add damping of first order in the step); one way, the loops step
after the string, on its motion as it was. The loop's electronics (microsecond time constants) and
the rotor's kept bending modes therefore cost nothing in the FEM's step; the sub-step is there
to resolve the spin period for the amplifier's saturation and the peaks (``rotor_step``,
default :data:`DEFAULT_ROTOR_STEP`, an eighth of the 500 Hz spin period or less).

``forces=False`` leaves the collar without the bearing forces: the BHA then runs exactly as
:func:`dfwopt.sim.fem.simulate` (a test, to 1e-9), and each rotor exactly as
:func:`dfwopt.sim.levitation.simulate` on the collar's recorded station motion (a test).
``collar="rigid"`` feeds both bearings of a module the collar's translation at its centre of
mass (no tilt, no bending): the lumped model's view, on the same run, which is how the
report says what the collar's tilt and bending add.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dfwopt.models.rotor.loop import AXIAL, RADIAL, AxisParams, closed_loop
from dfwopt.sim import _coupled_kernels as CK
from dfwopt.sim import fem as fem_sim
from dfwopt.sim.levitation import (discretise, initial_state, levitation_metrics, noise_scale,
    unbalance_increment)

__all__ = ["RotorModule", "CoupledResult", "station_depths", "station_rows", "simulate",
           "DEFAULT_ROTOR_STEP", "FINE_ROTOR_STEP",
           "COLLARS"]

#: Default longest sub-step of the rotor loops [s]: 8 per period of a 30,000 rpm spin (the
#: loop is exact at any step while its amplifiers are linear; the sub-step samples the peaks)
DEFAULT_ROTOR_STEP = 2.5e-4
#: Default step of the rotor loops near the amplifier's limits [s]: the AMB stage's levitation
#: step (``[amb] time_step``). On the FEM-BHA's PDC bit-bounce, where the axial amplifiers
#: saturate and the rotors touch down, 2.5e-4 s with these fine steps gives the peak orbits of
#: 2e-5 s throughout within 1 % and the touchdown times within 10 % (they move by as much at a
#: 3x finer fine step: the touchdown after saturation is that sensitive); 1.25e-4 s throughout,
#: without fine steps, kept the rotors aloft for seconds more
FINE_ROTOR_STEP = 2e-5
COLLARS = ("fem", "rigid")


@dataclass(frozen=True)
class RotorModule:
    """One flywheel rotor on its 5-axis AMB loop at a height in the BHA (SI).

    Attributes
    ----------
    rotor : FlywheelRotor or FlexibleRotor
    depth : float
        Height of the rotor's centre of mass above the bit [m].
    radial, axial : AxisParams
        The loop's axes (:func:`dfwopt.models.rotor.loop.axis_params`).
    spin : float
        [rad/s]. eccentricity : float, mass-unbalance eccentricity [m].
    v_sat, i_sat : float
        Amplifier voltage [V] and coil-current [A] limits.
    cross_coupled_stiffness : float
        [N/m] per radial bearing. noise_rms : float, RMS sensor noise [V] at the sensor output.
    """

    rotor: object
    depth: float
    radial: AxisParams
    axial: AxisParams
    spin: float
    eccentricity: float = 0.0
    v_sat: float = math.inf
    i_sat: float = math.inf
    cross_coupled_stiffness: float = 0.0
    noise_rms: float = 0.0

    def __post_init__(self):
        for name in ("depth", "spin", "eccentricity", "cross_coupled_stiffness", "noise_rms"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ValueError(f"RotorModule.{name}: must be finite, got {v!r}")
        if self.depth < 0 or self.eccentricity < 0 or self.noise_rms < 0:
            raise ValueError("RotorModule: depth, eccentricity and noise_rms must be >= 0")
        if not (self.v_sat > 0 and self.i_sat > 0):
            raise ValueError("RotorModule: v_sat and i_sat must be > 0")

    def bearing_offsets(self) -> tuple[float, float]:
        """Axial positions of radial bearings A (> 0) and B (< 0) from the centre of mass [m]."""
        r = self.rotor.rigid() if hasattr(self.rotor, "rigid") else self.rotor
        return float(r.bearing_a_position), float(r.bearing_b_position)

    def stations(self) -> tuple[float, float]:
        """Heights of bearings A and B above the bit [m]."""
        a, b = self.bearing_offsets()
        if self.depth + b < 0:
            raise ValueError(f"RotorModule.depth: bearing B would sit {-(self.depth + b):.3g} m "
                             "below the bit")
        return self.depth + a, self.depth + b


def station_depths(modules) -> tuple[float, ...]:
    """Every module's bearing stations [m above the bit], for a mesh with nodes there
    (``FEMSpec.station_depths``; not needed: :func:`station_rows` interpolates)."""
    out = []
    for m in modules:
        out += list(m.stations())
    return tuple(out)


@dataclass(frozen=True)
class CoupledResult:
    """The FEM string's result and the rotors' (P runs, M modules).

    ``fem`` is a :class:`dfwopt.sim.fem.FEMSimResult` (its histories and metrics); ``y_rel`` and
    ``current`` (P, M, T, 5) the recorded relative displacement at the actuators [m] and the
    coil currents [A] per axis ``[xA, yA, xB, yB, z]``; peaks over every sub-step of the run:
    ``peak_relative_displacement_m`` (P, M, 5), ``peak_orbit_m`` (P, M, 2) (radius at A, B),
    ``peak_current_a``, ``peak_voltage_v``, ``peak_voltage_demand_v`` (P, M, 5);
    ``saturation_time_s`` (P, M); ``touchdown_time_s`` (P, M), NaN where the rotor never passed
    ``stop_at``. ``rotor_step`` [s] the loops' sub-step, ``substeps`` per FEM step,
    ``simulated_time_s`` the steps taken times the FEM step (a run that blew up stopped
    earlier: ``fem.status``)."""

    fem: fem_sim.FEMSimResult
    y_rel: np.ndarray
    current: np.ndarray
    peak_relative_displacement_m: np.ndarray
    peak_orbit_m: np.ndarray
    peak_current_a: np.ndarray
    peak_voltage_v: np.ndarray
    peak_voltage_demand_v: np.ndarray
    saturation_time_s: np.ndarray
    touchdown_time_s: np.ndarray
    rotor_step: float
    substeps: int
    simulated_time_s: float
    collar: str
    forces: bool
    meta: dict = field(default_factory=dict)

    def metrics(self, run: int = 0, module: int = 0) -> dict:
        """The levitation metrics of one rotor (the keys of
        :meth:`dfwopt.sim.levitation.LevitationRun.metrics`)."""
        p, q = run, module
        return levitation_metrics(self.peak_orbit_m[p, q],
                                  self.peak_relative_displacement_m[p, q],
                                  self.peak_current_a[p, q], self.peak_voltage_v[p, q],
                                  self.peak_voltage_demand_v[p, q],
                                  self.saturation_time_s[p, q], self.simulated_time_s,
                                  self.fem.diverged[p], np.isfinite(self.touchdown_time_s[p, q]))


def station_rows(sm: fem_sim.SimModel, depth: float):
    """Rows ``(rx, ry, rz)`` of the reduced coordinates giving the collar's u_x, u_y (lateral
    block, ``(rL,)``) and u_z (axial-torsional block, ``(rA,)``) at height ``depth`` [m] above
    the bit: a node's own rows at a node, inside an element its shape functions (cubic
    Hermite in bending, the Euler-Bernoulli limit of the element's Timoshenko interpolation;
    linear axially). The assembly's z points downhole, so in the height ``h`` above the bit
    ``theta_y = -du_x/dh`` and ``theta_x = du_y/dh``."""
    model = sm.model
    z = model.node_depths
    if not 0.0 <= depth <= z[-1] * (1 + 1e-12):
        raise ValueError(f"depth: {depth:g} m is outside the string (0-{z[-1]:.4g} m above the "
                         "bit)")
    e = int(np.clip(np.searchsorted(z, depth, side="right") - 1, 0, z.size - 2))
    L = float(z[e + 1] - z[e])
    xi = (depth - z[e]) / L
    H = (1 - 3 * xi**2 + 2 * xi**3, L * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3,
         L * (-xi**2 + xi**3))
    rL = sm.rL

    def lat(u_name, th_name, sign):
        r = np.zeros(rL)
        for k, (node, name, w) in enumerate(((e, u_name, H[0]), (e, th_name, sign * H[1]),
                                             (e + 1, u_name, H[2]),
                                             (e + 1, th_name, sign * H[3]))):
            i = model.dof_map[node, ("u_x", "u_y", "u_z", "theta_x", "theta_y",
                                     "theta_z").index(name)]
            if i >= 0 and rL and w != 0.0:
                r += w * sm.Tl[i]
        return r
    rz = (1 - xi) * sm.zrow[e] + xi * sm.zrow[e + 1]
    return lat("u_x", "theta_y", -1.0), lat("u_y", "theta_x", 1.0), np.ascontiguousarray(rz)


def _module_rows(sm, modules, collar, lateral: bool):
    """Station rows of every module and their images through M^-1: ``sx, sy (M, 2, rL)``,
    ``sz (M, rA)``, ``msx, msy, msz`` (axial at B; a rigid collar: both bearings at the centre
    of mass)."""
    M, rA = len(modules), sm.rA
    rL = sm.rL if lateral else 0
    sx, sy = np.zeros((M, 2, rL)), np.zeros((M, 2, rL))
    sz = np.zeros((M, rA))
    for q, m in enumerate(modules):
        hs = (m.depth, m.depth) if collar == "rigid" else m.stations()
        for b, h in enumerate(hs):
            rx, ry, rz = station_rows(sm, h)
            if rL:
                sx[q, b], sy[q, b] = rx, ry
            if b == 1:
                sz[q] = rz
    Mli = fem_sim._inv(sm.Ml) if rL else np.zeros((0, 0))
    return dict(sx=sx, sy=sy, sz=sz, msx=np.ascontiguousarray(sx @ Mli.T),
                msy=np.ascontiguousarray(sy @ Mli.T), msz=np.ascontiguousarray(sz @ sm.Ma_inv.T))


def _loop_arrays(modules, P, steps, settings):
    """The modules' discretised loops per run ``(P, M, ...)``; ``settings[p][q]`` overrides
    ``(radial, axial, cross_coupled_stiffness, noise_rms)`` of module q in run p (None: the
    module's)."""
    M = len(modules)
    loops = {}
    per = []
    for p in range(P):
        row = []
        for q, m in enumerate(modules):
            s = settings[p][q] if settings is not None else None
            rad, ax, xcc, nrms = s if s is not None else (m.radial, m.axial,
                                                          m.cross_coupled_stiffness, m.noise_rms)
            key = (q, id(rad), id(ax), float(xcc))
            if key not in loops:
                loop = closed_loop(m.rotor, rad, ax, m.spin, xcc)
                discs = [discretise(loop, h) for h in steps]
                loops[key] = (loop, discs, [unbalance_increment(loop, dd, m.rotor, m.spin,
                                                                m.eccentricity) for dd in discs])
            row.append((loops[key], [noise_scale(rad, ax, h, nrms) if nrms > 0
                                     else np.zeros(5) for h in steps]))
        per.append(row)
    n = per[0][0][0][0].n if M else 0
    if any(r[q][0][0].n != n for r in per for q in range(M)):
        raise ValueError("modules: every run's loops must have the same number of states")
    # the kernel's state order: the radial subsystem, then the axial (uncoupled: the step
    # multiplies only the blocks of Phi, dfwopt.sim._rotor_kernels.loop_step)
    perm = np.concatenate([per[0][0][0][0].part_states(RADIAL),
                           per[0][0][0][0].part_states(AXIAL)]) if M else np.zeros(0, int)
    if M and not np.array_equal(np.sort(perm), np.arange(n)):
        raise ValueError("modules: the loop's radial and axial states do not cover it")
    nrad = int(per[0][0][0][0].part_states(RADIAL).size) if M else 0

    def stack(f, shape):
        out = np.zeros((P, M) + shape)
        for p in range(P):
            for q in range(M):
                out[p, q] = f(*per[p][q])
        return out
    pp = np.ix_(perm, perm)
    nl = len(steps)

    def lev(f):  # per step level (coarse, fine)
        return lambda L, ns: np.stack([f(L[1][k], L[2][k], ns[k]) for k in range(nl)])
    arr = dict(
        Phi=stack(lev(lambda dd, y, ns: dd.Phi[pp]), (nl, n, n)),
        G0=stack(lev(lambda dd, y, ns: dd.G0[perm, :5]), (nl, n, 5)),
        G1=stack(lev(lambda dd, y, ns: dd.G1[perm, :5]), (nl, n, 5)),
        Gn=stack(lev(lambda dd, y, ns: dd.Gn[perm]), (nl, n, 5)),
        Gd=stack(lev(lambda dd, y, ns: dd.Gd[perm]), (nl, n, 5)),
        Yr=stack(lev(lambda dd, y, ns: y[0][perm]), (nl, n)),
        Yi=stack(lev(lambda dd, y, ns: y[1][perm]), (nl, n)),
        nscale=stack(lev(lambda dd, y, ns: ns), (nl, 5)),
        Cvpa=stack(lambda L, ns: L[0].C["v_pa"][:, perm], (5, n)),
        Dvpa=stack(lambda L, ns: np.diag(L[0].d("v_pa", "n")), (5,)),
        Cy=stack(lambda L, ns: L[0].C["y_rel"][:, perm], (5, n)),
        Cf=stack(lambda L, ns: L[0].C["force"][:, perm], (5, n)),
        Dfu=stack(lambda L, ns: L[0].d("force", "u"), (5, 5)))
    inv = np.argsort(perm)
    icur = np.array([inv[per[0][q][0][0].current_index] for q in range(M)],
                    np.int64).reshape(M, 5)
    return arr, icur, [[per[p][q][0][0] for q in range(M)] for p in range(P)], n, perm, nrad


def simulate(sm: fem_sim.SimModel, bit, speed_rad_s, *, modules, forces: bool = True,
             collar: str = "fem", rotor_step: float = DEFAULT_ROTOR_STEP,
             fine_step: float = FINE_ROTOR_STEP,
             module_settings=None, seed=0, stop_at: float = 3.5e-3,
             **fem_kwargs) -> CoupledResult:
    """Simulate P runs of the FEM string with the rotor ``modules`` inside it (module
    docstring).

    Parameters
    ----------
    sm : SimModel
        :func:`dfwopt.sim.fem.prepare` of a FEM model (the stations need not be nodes).
    bit, speed_rad_s, fem_kwargs
        As :func:`dfwopt.sim.fem.simulate` (``lateral``, ``t_end``, ``initial``, kicks, ...).
    modules : sequence of RotorModule
    forces : bool
        The bearing forces act on the collar (False: one way, the collar drives the rotors).
    collar : {"fem", "rigid"}
        The stations' motion: the FEM's at A and B, or both the collar's translation at the
        module's centre of mass.
    rotor_step, fine_step : float
        Longest sub-step of the rotor loops [s] (``ceil(dt / rotor_step)`` per FEM step), and
        the longest step they take instead while an amplifier's demand or coil current is above
        :data:`dfwopt.sim._coupled_kernels.NEAR` of its limit (the saturation is held per step:
        a first-order scheme that needs the fine step; the linear loop is exact at any step).
    module_settings : sequence, optional
        Per run, per module ``(radial, axial, cross_coupled_stiffness, noise_rms)`` or None:
        runs of other gains or disturbances in one batch (same loop sizes).
    seed : int or (P,) ints
        Sensor-noise seeds per run.
    stop_at : float
        Relative displacement [m] counted as a touchdown: that rotor is on its catcher
        bearings and leaves the loop (its peaks are those up to the touchdown, its force on the
        collar stops); the string runs on.
    """
    modules = tuple(modules)
    if collar not in COLLARS:
        raise ValueError(f"collar: must be one of {COLLARS}, got {collar!r}")
    for name, v in (("rotor_step", rotor_step), ("fine_step", fine_step)):
        if not (v > 0 and math.isfinite(v)):
            raise ValueError(f"{name}: must be a positive time [s], got {v!r}")
    M = len(modules)
    st = fem_sim.setup(**fem_sim.simulate_arguments(sm, bit, speed_rad_s, **fem_kwargs),
                       extra_channels=CK.NREC_MODULE * M)
    P = st.inp.P
    if module_settings is not None and (len(module_settings) != P or
                                        any(len(r) != M for r in module_settings)):
        raise ValueError(f"module_settings: {P} runs of {M} modules expected")
    msub = max(1, int(math.ceil(st.dt / rotor_step - 1e-9)))
    h_r = st.dt / msub
    refine = max(1, int(math.ceil(h_r / fine_step - 1e-9)))
    arr, icur, loops, n, perm, nrad = _loop_arrays(modules, P, (h_r, h_r / refine),
                                                   module_settings)
    rows = _module_rows(sm, modules, collar, st.inp.lat is not None)
    nsf = st.s0.shape[1]
    blk = n + CK.NB
    s0 = np.zeros((P, nsf + M * blk))
    s0[:, :nsf] = st.s0
    for p in range(P):
        for q in range(M):
            u0, du0 = _station_motion(sm, st.s0[p], rows, q)
            o = nsf + q * blk
            s0[p, o:o + n] = initial_state(loops[p][q], modules[q].rotor, modules[q].spin,
                                           modules[q].eccentricity, u0, du0)[perm]
            s0[p, o + n + CK.B_U:o + n + CK.B_U + 5] = u0
            s0[p, o + n + CK.B_TTD] = -1.0
    seeds = np.broadcast_to(np.asarray(seed, np.int64), (P,)).copy()
    rotor = dict(arr, spin=np.tile([m.spin for m in modules], (P, 1)).reshape(P, M),
                 vsat=np.tile([m.v_sat for m in modules], (P, 1)).reshape(P, M),
                 isat=np.tile([m.i_sat for m in modules], (P, 1)).reshape(P, M), icur=icur,
                 **rows, seed=seeds, scratch=np.zeros((P, 50 + n)), nmod=M, nrad=nrad,
                 refine=refine,
                 nloop=n, msub=msub, cforce=1.0 if forces else 0.0, stop_at=float(stop_at),
                 nsf=nsf)
    rec, acc, status, final = CK.simulate_batch(
        st.par, s0, st.stuck0, st.dt, st.grid_steps, st.ring, st.shared, st.ca, st.hook,
        rotor, hist0=st.hist0)
    nchF = CK.FK.NREC0 + 3 * st.nodes.size
    res = fem_sim._result(rec[:, :nchF], acc, status, st.grid, st.dt, st.nodes, st.inp)
    R = rec[:, nchF:].reshape(P, M, CK.NREC_MODULE, -1) if M else np.zeros((P, 0, 10, 0))
    B = final.state[:, nsf:].reshape(P, M, blk)[:, :, n:]
    ttd = B[:, :, CK.B_TTD]
    return CoupledResult(
        fem=res, y_rel=np.moveaxis(R[:, :, :5], 2, 3), current=np.moveaxis(R[:, :, 5:], 2, 3),
        peak_relative_displacement_m=B[:, :, CK.B_PREL:CK.B_PREL + 5].copy(),
        peak_orbit_m=B[:, :, CK.B_PORB:CK.B_PORB + 2].copy(),
        peak_current_a=B[:, :, CK.B_PI:CK.B_PI + 5].copy(),
        peak_voltage_v=B[:, :, CK.B_PVPA:CK.B_PVPA + 5].copy(),
        peak_voltage_demand_v=B[:, :, CK.B_PVDEM:CK.B_PVDEM + 5].copy(),
        saturation_time_s=B[:, :, CK.B_NSAT] * h_r,  # counted in (shares of) sub-steps
        touchdown_time_s=np.where(ttd >= 0, ttd, np.nan), rotor_step=h_r, substeps=msub,
        simulated_time_s=float(st.grid[0] * st.dt),
        collar=collar, forces=bool(forces),
        meta={"loop_states": n, "dt_s": st.dt, "refine": refine})


def _station_motion(sm, s, rows, q):
    """The collar's displacement and velocity (5,) at module ``q``'s stations from a FEM state
    ``s`` (``rows`` of :func:`_module_rows`)."""
    rA = sm.rA
    rL = rows["sx"].shape[2]
    u, du = np.zeros(5), np.zeros(5)
    for b in range(2):
        if rL:
            u[2 * b], u[2 * b + 1] = rows["sx"][q, b] @ s[2 * rA:2 * rA + rL], \
                rows["sy"][q, b] @ s[2 * rA:2 * rA + rL]
            du[2 * b], du[2 * b + 1] = rows["sx"][q, b] @ s[2 * rA + rL:], \
                rows["sy"][q, b] @ s[2 * rA + rL:]
    u[4], du[4] = rows["sz"][q] @ s[:rA], rows["sz"][q] @ s[rA:2 * rA]
    return u, du
