"""Nonlinear time-domain levitation of the 5-axis loop on a moving BHA (seed sec 5.4).

The loop of :func:`dfwopt.models.rotor.loop.closed_loop` is linear except for the amplifier: its
output voltage saturates at ``V_sat`` and the coil current at ``I_sat`` (2.13). The
simulation is an exact discretisation of the linear part, with the nonlinearity applied
once per step:

* the state transition over a step ``h`` is ``expm(A h)``; the smooth inputs (BHA
  displacement at the bearings, unbalance force) are first-order holds (exact for
  piecewise-linear inputs), the sensor noise and the saturation deficiency
  ``d = sat(v_lin) - v_lin`` zero-order holds (``d = 0`` in the linear range, where the
  discretisation is exact);
* the coil current is held at ``+-I_sat`` (the amplifier's current limit).

Base excitation: the stator moves with the BHA; the sensors and air gaps see
``y_rel = rotor - stator`` (:mod:`dfwopt.models.rotor.loop`). BHA motion enters as plain arrays
(:class:`BHAMotion`), e.g. from the drillstring simulator.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
import scipy.linalg

from dfwopt.models.rotor.loop import ClosedLoop, closed_loop
from dfwopt.sim import _rotor_kernels as RK

__all__ = ["BHAMotion", "harmonic_bha_motion", "LevitationRun", "discretise", "simulate",
           "levitation_metrics", "noise_scale", "unbalance_increment"]


@dataclass(frozen=True)
class BHAMotion:
    """Motion of the stator (the BHA where the bearings are fixed), SI units.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Strictly increasing sample times [s].
    axial : ndarray, shape (n,)
        Axial BHA displacement [m].
    lateral_a, lateral_b : ndarray, shape (n, 2)
        Lateral (x, y) BHA displacement at bearings A and B [m].
    axial_acceleration : ndarray, shape (n,), optional
        Informative (plots); the simulation needs displacements only (the rotor is
        modelled in the inertial frame, so the BHA enters through the air gap).
    interpolation : {"cubic", "linear"}
        Between the samples: a cubic spline (default; see :meth:`stator`) or linear (the
        motion of a simulator that steps the loop with it, as :mod:`dfwopt.sim.coupled` does).
    """

    t: np.ndarray
    axial: np.ndarray
    lateral_a: np.ndarray
    lateral_b: np.ndarray
    axial_acceleration: np.ndarray | None = None
    interpolation: str = "cubic"

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0):
            raise ValueError("BHAMotion.t must be a 1-D strictly increasing array of >= 2 times")
        for name, shape in (("axial", (t.size,)), ("lateral_a", (t.size, 2)),
                            ("lateral_b", (t.size, 2))):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != shape or not np.all(np.isfinite(v)):
                raise ValueError(f"BHAMotion.{name} must be finite with shape {shape}, got "
                                 f"{v.shape}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "t", t)
        if self.interpolation not in ("cubic", "linear"):
            raise ValueError(f"BHAMotion.interpolation must be 'cubic' or 'linear', got "
                             f"{self.interpolation!r}")

    @classmethod
    def from_drillstring(cls, result, run: int = 0) -> "BHAMotion":
        """The collar motion of run ``run`` of a drillstring simulation
        (:class:`dfwopt.sim.lumped.SimResult`: ``t``, ``axial_position`` (P, T),
        ``lateral_y``/``lateral_z`` (P, T) or absent, ``bha_acceleration``).

        The lumped collar is rigid, so both bearings see its lateral motion; the axial
        displacement is taken relative to its first sample (only changes matter).
        """
        t = np.asarray(result.t, dtype=float)
        x = np.asarray(result.axial_position, dtype=float)
        x = x[run] if x.ndim == 2 else x
        if not np.all(np.isfinite(x)):
            raise ValueError(f"drillstring run {run} diverged: its axial history is not finite")

        def lat(name):
            v = getattr(result, name, None)
            if v is None:
                return np.zeros_like(t)
            v = np.asarray(v, dtype=float)
            v = v[run] if v.ndim == 2 else v
            return np.where(np.isfinite(v), v, 0.0) if v.shape == t.shape else np.zeros_like(t)

        lateral = np.stack([lat("lateral_y"), lat("lateral_z")], axis=1)
        acc = getattr(result, "bha_acceleration", None)
        if acc is not None:
            acc = np.asarray(acc, dtype=float)
            acc = acc[run] if acc.ndim == 2 else acc
        return cls(t=t, axial=x - x[0], lateral_a=lateral, lateral_b=lateral.copy(),
                   axial_acceleration=acc)

    def window(self, start: float, stop: float) -> "BHAMotion":
        """The part of the motion between ``start`` and ``stop`` [s] (e.g. past a start-up)."""
        k = (self.t >= start) & (self.t <= stop)
        if k.sum() < 2:
            raise ValueError(f"window [{start}, {stop}] s holds fewer than 2 samples")
        acc = None if self.axial_acceleration is None else np.asarray(self.axial_acceleration)[k]
        return BHAMotion(t=self.t[k], axial=self.axial[k], lateral_a=self.lateral_a[k],
                         lateral_b=self.lateral_b[k], axial_acceleration=acc,
                         interpolation=self.interpolation)

    def stator(self, t) -> np.ndarray:
        """Stator displacement at the 5 axes ``[xA, yA, xB, yB, z]`` at times ``t``,
        shape ``(len(t), 5)``.

        Cubic-spline interpolation (continuous acceleration): a drillstring history sampled
        at its 2 ms step and interpolated linearly would kick the rotor at 500 Hz and its
        harmonics, right at the spin frequency and into the amplifier. Outside the samples
        the end values are held.
        """
        tt = np.clip(np.asarray(t, dtype=float), self.t[0], self.t[-1])
        return self.interpolant()(tt)

    def interpolant(self):
        """Callable ``t -> (len(t), 5)`` stator displacement (see :meth:`stator`); t inside
        the samples."""
        from scipy.interpolate import CubicSpline, interp1d
        cols = np.stack([self.lateral_a[:, 0], self.lateral_a[:, 1], self.lateral_b[:, 0],
                         self.lateral_b[:, 1], self.axial], axis=1)
        if self.t.size < 4 or self.interpolation == "linear":
            return interp1d(self.t, cols, axis=0)
        return CubicSpline(self.t, cols, axis=0)


def harmonic_bha_motion(duration: float, top_drive_speed: float, lateral_amplitude: float,
                        axial_amplitude: float, axial_frequency: float | None = None,
                        n: int | None = None) -> BHAMotion:
    """Design BHA motion at the roller-cone nominal case (stand-in for the drillstring
    simulator).

    Lateral: a forward whirl of the (rigid) BHA at the top-drive speed, radius
    ``lateral_amplitude``, the same at A and B. Axial: ``axial_amplitude sin(w_ax t)`` (the
    roller cone's formation profile s_0 sin(b phi), one lobe: ``w_ax = w_d``).

    Parameters
    ----------
    duration : float
        [s]. top_drive_speed, axial_frequency : float, [rad/s]. lateral_amplitude,
        axial_amplitude : float, [m]. n : int, optional, number of samples.
    """
    if not duration > 0:
        raise ValueError(f"duration must be > 0, got {duration!r}")
    w_ax = top_drive_speed if axial_frequency is None else axial_frequency
    n = n or max(200, int(duration * 2000))
    t = np.linspace(0.0, duration, n)
    lat = lateral_amplitude * np.stack([np.cos(top_drive_speed * t),
                                        np.sin(top_drive_speed * t)], axis=1)
    return BHAMotion(t=t, axial=axial_amplitude * np.sin(w_ax * t), lateral_a=lat,
                     lateral_b=lat.copy(),
                     axial_acceleration=-axial_amplitude * w_ax**2 * np.sin(w_ax * t))


@dataclass(frozen=True)
class Discretised:
    """``x+ = Phi x + G0 w_k + G1 w_k+1 + Gn n_k + Gd d_k`` with ``w = [u (5), f (5)]``."""

    h: float
    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    Gn: np.ndarray
    Gd: np.ndarray


def discretise(loop: ClosedLoop, h: float) -> Discretised:
    """Exact discretisation of ``loop`` over step ``h`` [s]: FOH on ``u``, ``f``; ZOH on
    ``n``, ``d`` (one matrix exponential of the augmented system)."""
    if not h > 0:
        raise ValueError(f"h must be > 0, got {h!r}")
    n = loop.n
    Bw = np.hstack([loop.B["u"], loop.B["f"]])
    Bz = np.hstack([loop.B["n"], loop.B["d"]])
    nw, nz = Bw.shape[1], Bz.shape[1]
    N = n + 2 * nw + nz
    M = np.zeros((N, N))
    M[:n, :n] = loop.A
    M[:n, n:n + nw] = Bw
    M[:n, n + 2 * nw:] = Bz
    M[n:n + nw, n + nw:n + 2 * nw] = np.eye(nw)
    E = scipy.linalg.expm(M * h)
    Phi = E[:n, :n]
    Gw = E[:n, n:n + nw]
    Gdw = E[:n, n + nw:n + 2 * nw] / h
    Gz = E[:n, n + 2 * nw:]
    return Discretised(h, Phi, Gw - Gdw, Gdw, Gz[:, :5].copy(), Gz[:, 5:].copy())


@numba.njit(cache=True)
def _march(Phi, G0, G1, Gn, Gd, Yr, Yi, spin, h, x0, W, noise, Cvpa, Dvpa_n, Cy, icur, v_sat,
           i_sat, record_every, Crec, Drec_w, Drec_d, stop_at):
    """The time-stepping kernel (see :func:`simulate`; the step is
    :func:`dfwopt.sim._rotor_kernels.loop_step`); returns records and metrics."""
    n = x0.size
    nsteps = W.shape[0] - 1
    nrec = nsteps // record_every + 1
    rec = np.zeros((nrec, Crec.shape[0]))
    x = x0.copy()
    xn = np.zeros(n)
    d = np.zeros(5)
    yr = np.zeros(5)
    peak_rel = np.zeros(5)
    peak_orbit = np.zeros(2)
    peak_i = np.zeros(5)
    peak_vpa = np.zeros(5)
    peak_vdem = np.zeros(5)
    sat_steps = 0
    done = nsteps
    diverged = False
    for k in range(nsteps + 1):
        if RK.amplifier(x, noise[k], Cvpa, Dvpa_n, icur, v_sat, i_sat, d, peak_i, peak_vpa,
                        peak_vdem):
            sat_steps += 1
        RK.relative_displacement(x, W[k], Cy, yr)
        for j in range(5):
            if abs(yr[j]) > peak_rel[j]:
                peak_rel[j] = abs(yr[j])
        for b in range(2):
            r = math.sqrt(yr[2 * b] ** 2 + yr[2 * b + 1] ** 2)
            if r > peak_orbit[b]:
                peak_orbit[b] = r
        if k % record_every == 0:
            kr = k // record_every
            for r_ in range(Crec.shape[0]):
                s = 0.0
                for m in range(n):
                    s += Crec[r_, m] * x[m]
                for m in range(5):
                    s += Drec_w[r_, m] * W[k, m] + Drec_d[r_, m] * d[m]
                rec[kr, r_] = s
        big = False
        for j in range(5):
            if not (abs(yr[j]) < stop_at):
                big = True
        if big:
            done = k
            diverged = True
            break
        if k == nsteps:
            break
        RK.loop_step(Phi, G0, G1, Gn, Gd, Yr, Yi, spin * h * k, x, xn, W[k], W[k + 1],
                     noise[k], d, icur, i_sat)
    return rec, done, diverged, peak_rel, peak_orbit, peak_i, peak_vpa, peak_vdem, sat_steps


def unbalance_increment(loop: ClosedLoop, disc: Discretised, rotor, spin: float,
                        eccentricity: float) -> tuple[np.ndarray, np.ndarray]:
    """``Y = (e^{j Omega h} I - Phi) X`` (real and imaginary parts) of the steady unbalance whirl
    ``X = (j Omega I - A)^-1 B_f F`` (``F`` the forward unbalance ``m e Omega^2 [1, -j]`` at the
    centre of mass): the exact per-step increment of the unbalance
    (:mod:`dfwopt.sim._rotor_kernels`)."""
    F = np.zeros(5, dtype=complex)
    F[0], F[1] = 1.0, -1.0j
    F *= rotor.mass * eccentricity * spin**2
    X = np.linalg.solve(1j * spin * np.eye(loop.n) - loop.A, loop.B["f"] @ F)
    Y = np.exp(1j * spin * disc.h) * X - disc.Phi @ X
    return np.ascontiguousarray(Y.real), np.ascontiguousarray(Y.imag)


#: Recorded signals, 5 axes each, in the order of :data:`dfwopt.models.rotor.loop.AXES`
#: (xA, yA, xB, yB, z), as every ``(., 5)`` array of this module.
RECORDED = ("y_rel", "y_abs", "u", "v_c", "i", "v_pa", "force")


@dataclass(frozen=True)
class LevitationRun:
    """Histories (every ``record_every`` steps) and metrics of one simulation.

    ``signals[name]`` has shape ``(len(t), 5)`` for every name of :data:`RECORDED`
    (``u`` is the stator displacement). Peaks are over every step, not only recorded ones.
    """

    t: np.ndarray
    signals: dict
    peak_relative_displacement_m: np.ndarray  # per axis
    peak_orbit_m: np.ndarray                  # radius at A, B
    peak_current_a: np.ndarray
    peak_voltage_v: np.ndarray
    peak_voltage_demand_v: np.ndarray
    saturation_time_s: float
    simulated_time_s: float
    diverged: bool
    touchdown: bool = False
    note: str = ""
    meta: dict = field(default_factory=dict)

    def metrics(self) -> dict:
        return levitation_metrics(self.peak_orbit_m, self.peak_relative_displacement_m,
                                  self.peak_current_a, self.peak_voltage_v,
                                  self.peak_voltage_demand_v, self.saturation_time_s,
                                  self.simulated_time_s, self.diverged, self.touchdown)


def levitation_metrics(peak_orbit, peak_relative, peak_current, peak_voltage,
                       peak_voltage_demand, saturation_time, simulated_time, diverged,
                       touchdown) -> dict:
    """The levitation metrics of one rotor (SI, units in the keys) from its peaks: orbit radius
    at A and B (2,), relative displacement, current, voltage and its demand per axis (5,)."""
    orb, rel = np.asarray(peak_orbit, float), np.asarray(peak_relative, float)
    return {"peak_relative_displacement_a_m": float(orb[0]),
            "peak_relative_displacement_b_m": float(orb[1]),
            "peak_relative_displacement_axial_m": float(rel[4]),
            "peak_relative_displacement_m": float(max(orb.max(), rel[4])),
            "peak_current_a": float(np.max(peak_current)),
            "peak_voltage_v": float(np.max(peak_voltage)),
            "peak_voltage_demand_v": float(np.max(peak_voltage_demand)),
            "saturation_time_s": float(saturation_time),
            "simulated_time_s": float(simulated_time), "diverged": bool(diverged),
            "touchdown": bool(touchdown)}


def initial_state(loop: ClosedLoop, rotor, spin: float, eccentricity: float,
                  u0: np.ndarray, du0: np.ndarray) -> np.ndarray:
    """Start in the steady unbalance whirl, with the rotor riding with the stator (moved as a
    rigid body; ``rotor`` is a rigid or flexible rotor with a ``mass``)."""
    n = loop.n
    F = np.zeros(5, dtype=complex)
    F[0], F[1] = 1.0, -1.0j  # Re(F e^{j w t}) = [cos, sin]
    F *= rotor.mass * eccentricity * spin**2
    x0 = np.linalg.solve(1j * spin * np.eye(n) - loop.A, loop.B["f"] @ F).real
    st = loop.structure
    nq = st.nq
    R = st.rigid                       # rigid-body motions in the rotor's coordinates
    T = st.actuator @ R                # their displacement at the bearings (5 x 5)
    x0[:nq] += R @ np.linalg.solve(T, u0)
    x0[nq:2 * nq] += R @ np.linalg.solve(T, du0)
    return x0


def simulate(rotor, radial, axial, spin: float, motion: BHAMotion, *,
             eccentricity: float, v_sat: float, i_sat: float, duration: float, h: float,
             cross_coupled_stiffness: float = 0.0, noise_rms: float = 0.0, seed: int = 0,
             record_every: int = 10, stop_at: float = 3.5e-3,
             initial_velocity=None) -> LevitationRun:
    """Simulate the saturated 5-axis levitation loop driven by BHA motion and unbalance.

    Parameters
    ----------
    rotor : FlywheelRotor or FlexibleRotor
    radial, axial : dfwopt.models.rotor.loop.AxisParams
    spin : float
        [rad/s]. Unbalance ``m e spin^2`` at the CG, forward whirl.
    motion : BHAMotion
        Stator motion; the run starts at ``motion.t[0]``.
    eccentricity : float
        [m]. v_sat, i_sat : float, amplifier limits [V], [A].
    duration, h : float
        Simulated time and step [s]; ``duration`` is cut to the motion's span.
    cross_coupled_stiffness : float
        [N/m] per radial bearing. noise_rms : float, RMS sensor noise [V] at the sensor
        output (white Gaussian at the sensor's input, so band-limited by its lag tau_s).
        seed : int, noise seed.
    record_every : int
        Keep every k-th step in the histories.
    stop_at : float
        Stop when a relative displacement exceeds this [m] (the rotor is on its catcher
        bearings long before): ``touchdown``; ``diverged`` means a non-finite state.
    initial_velocity : array_like (5,), optional
        Stator velocity at the start [m/s] (the rotor rides with it); default the first
        difference of the motion's samples.

    Notes
    -----
    One step of the loop is :func:`dfwopt.sim._rotor_kernels.loop_step` (the unbalance exact,
    the stator motion a first-order hold between the interpolated samples), the same step the
    rotors inside the FEM BHA take (:mod:`dfwopt.sim.coupled`).
    """
    if not (v_sat > 0 and i_sat > 0):
        raise ValueError("v_sat and i_sat must be > 0")
    if record_every < 1:
        raise ValueError(f"record_every must be >= 1, got {record_every!r}")
    span = float(motion.t[-1] - motion.t[0])
    note = ""
    if duration > span * (1 + 1e-9):
        note = f"duration cut to the BHA motion's span {span:.4g} s"
        duration = span
    nsteps = max(1, int(round(duration / h)))
    t = motion.t[0] + h * np.arange(nsteps + 1)
    loop = closed_loop(rotor, radial, axial, spin, cross_coupled_stiffness)
    disc = discretise(loop, h)
    u = np.ascontiguousarray(motion.stator(t))
    unb_r, unb_i = unbalance_increment(loop, disc, rotor, spin, eccentricity)
    rng = np.random.default_rng(seed)
    noise = noise_scale(radial, axial, h, noise_rms) * rng.standard_normal((t.size, 5)) \
        if noise_rms > 0 else np.zeros((t.size, 5))
    du0 = (u[1] - u[0]) / h if initial_velocity is None else np.asarray(initial_velocity, float)
    # the initial phase of the steady whirl is that of the unbalance at t[0]
    x0 = initial_state(loop, rotor, spin, eccentricity, u[0], du0)
    Crec, Dw, Dd = _record_maps(loop)
    Cvpa = loop.C["v_pa"]
    Dvpa_n = np.diag(loop.d("v_pa", "n")).copy()
    rec, done, diverged, prel, porb, pi, pv, pvd, nsat = _march(
        disc.Phi, _c(disc.G0[:, :5]), _c(disc.G1[:, :5]), disc.Gn, disc.Gd, unb_r, unb_i,
        float(spin), float(h), x0, u, noise, Cvpa, Dvpa_n,
        np.ascontiguousarray(loop.C["y_rel"]), loop.current_index.astype(np.int64),
        float(v_sat), float(i_sat), int(record_every), Crec, _c(Dw[:, :5]), Dd, float(stop_at))
    nrec = done // record_every + 1
    rec = rec[:nrec]
    sig = {name: rec[:, 5 * k:5 * k + 5] for k, name in enumerate(RECORDED)}
    stopped = bool(diverged)
    diverged = stopped and not np.all(np.isfinite(prel))
    if stopped:
        note = (note + "; " if note else "") + (
            "non-finite state" if diverged else "touchdown: relative displacement passed "
            f"{stop_at:.3g} m") + f" at t = {t[done]:.4g} s"
    return LevitationRun(t=t[:done + 1:record_every][:nrec], signals=sig,
                         peak_relative_displacement_m=prel, peak_orbit_m=porb,
                         peak_current_a=pi, peak_voltage_v=pv, peak_voltage_demand_v=pvd,
                         saturation_time_s=nsat * h, simulated_time_s=done * h,
                         diverged=bool(diverged), touchdown=stopped and not diverged,
                         note=note,
                         meta={"steps": int(done), "h_s": h, "n_states": loop.n})


def noise_scale(radial, axial, h: float, noise_rms: float) -> np.ndarray:
    """Standard deviation [V] (5,) of the white sensor-noise samples held per step ``h`` [s] such
    that the sensor output (first-order lag ``tau_s``, unit DC gain) carries ``noise_rms`` [V]:
    ``var_out = (1 - a) / (1 + a) var_in``, ``a = exp(-h / tau_s)``."""
    a = np.exp(-h / np.array([radial.tau_s] * 4 + [axial.tau_s]))
    return noise_rms * np.sqrt((1 + a) / (1 - a))


def _c(a):
    return np.ascontiguousarray(a, dtype=float)


def _record_maps(loop: ClosedLoop):
    """Output maps of :data:`RECORDED` in terms of the state, ``w = [u, f]`` and ``d``."""
    n = loop.n
    rows_c, rows_w, rows_d = [], [], []
    for name in RECORDED:
        if name == "u":
            rows_c.append(np.zeros((5, n)))
            rows_w.append(np.hstack([np.eye(5), np.zeros((5, 5))]))
            rows_d.append(np.zeros((5, 5)))
            continue
        rows_c.append(loop.C[name])
        rows_w.append(np.hstack([loop.d(name, "u"), loop.d(name, "f")]))
        rows_d.append(loop.d(name, "d"))
    return (np.ascontiguousarray(np.vstack(rows_c)), np.ascontiguousarray(np.vstack(rows_w)),
            np.ascontiguousarray(np.vstack(rows_d)))

