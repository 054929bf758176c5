"""Nonlinear time-domain simulation of the lumped BHA (seed eqs 3.1-3.32, 5.1), batched.

One call of :func:`simulate` integrates P runs at once (different speeds, formation
stiffnesses, attachments, initial conditions) in a compiled kernel
(:mod:`dfwopt.sim._lumped_kernels`: the model; :mod:`dfwopt.sim._core`, shared with the FEM
simulator, documents the integration scheme, the delay search, the stick/slip rule and the
bit-angle rule). In short: classical RK4 at a fixed step (default 2 ms, or
0.25 / the fastest natural frequency of the batch), the delayed surface interpolated (cubic
Hermite) from a bounded ring of past samples found by the bit angle; a bit that stops sticks
(no backward spin) until the drill-pipe torque exceeds the torque the rock holds at rest;
off bottom the bit forces vanish. Runs that blow up, or whose blade delay outgrows the ring,
stop with a status and ``inf`` metrics. Halving the step from 2 ms changes limit-cycle
amplitudes by under 3 % (tests).

Model (x downwards = penetration, phi = bit angle; SI units)
------------------------------------------------------------
* Collar axial (3.3, 3.30): ``m x'' = W_0 - WOB + F_ppmd + F_proof`` (with a shock absorber
  the bit sub carries the bit and the collar feels the absorber force instead of WOB, 5.1).
  ``m`` includes ``unsprung_mass``.
* Collar torsion (3.1-3.2, 3.32): ``J phi'' + C_T phi' = K_T (theta_d(t) - phi) - TOB + T_ppmd``
  with the top-drive angle ``theta_d = w_d t`` (plus the steady lag), ramped from rest for the
  start-up scenario. ``C_T`` is absolute damping, as printed.
* PDC bit (3.10-3.19): ``d = n (x_b(t) - x_b(t - t_n))``, ``phi(t) - phi(t - t_n) = 2 pi/n``;
  WOB = a zeta eps d + a l sigma, TOB = a^2/2 eps d + a^2/2 gamma l sigma mu(phi'); off bottom
  (d <= 0) both vanish. By default (``surface="trajectory"``) the surface a blade meets is
  the bit's own position one pitch earlier, literally (3.10), also while it was off bottom;
  ``surface="memory"`` lets a blade that is off bottom leave the surface it found.
* Roller-cone bit (3.23-3.27): ``WOB = k_c (x_b - s)`` when ``x_b >= s``, else 0, with the
  surface ``s = s_0 sin(b phi) + ROP t`` advancing at the ROP of (3.27) (w_d in rad/s);
  ``TOB = WOB (mu(phi') + sqrt(d/a)) a`` with ``d = 2 pi ROP / w_d`` (3.25-3.26).
* PPMD (3.29-3.32): sprung mass on k_f, c_f; torsional ring on k_fT, c_fT when either is
  non-zero (otherwise its inertia J_f rides rigidly with the collar).
* Shock absorber (5.1): bit sub of mass m_abs on k_abs, c_abs below the collar.
* Proof masses (APMD stage): ``n_modules`` axial masses on springs/dampers to the collar, each
  optionally driven by a linear actuator (see :class:`ProofMasses`, :class:`LinearActuator`):
  the APMD stage adds its AMB loop (PD + amplifier + sensor, linearised) as the actuator's
  state space from the module's relative displacement/velocity to its force, with a force
  limit for saturation; its states are integrated with the rest.
* Lateral (3.4-3.9, 3.28), when ``lateral`` is given: y, z of the collar on a lateral
  stiffness/damping (stabilisers), unbalance ``m e_0 phi'^2`` rotating with the collar,
  wellbore contact ``K_b (r - r_c)`` with sliding friction ``mu_w`` opposing the whirl, and
  the lateral WOB component ``WOB sin(alpha) e^{i phi}``. The lateral motion is driven by the
  axial/torsional state and does not feed back into it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Sequence

import numpy as np

from dfwopt.models.bits import NBIT
from dfwopt.core.schema import q
from dfwopt.sim import _lumped_kernels as K
from dfwopt.sim._core import RunState, ring_length
from dfwopt.sim.metrics import Metrics
from dfwopt.models.lumped.params import BHA, PPMD, ShockAbsorber
from dfwopt.models.bits import PDCBit, RollerConeBit

__all__ = ["Lateral", "LinearActuator", "ProofMasses", "RunState", "SimResult", "simulate",
           "simulate_from_state", "steady_state", "default_step", "INITIAL_CONDITIONS"]

INITIAL_CONDITIONS = ("steady", "startup", "tag_bottom")


@dataclass(frozen=True)
class Lateral:
    """Lateral degrees of freedom of the lumped collar (seed eqs 3.4-3.9, 3.28; sec 5.3).

    Defaults: the seed's sec 5.3 case (unbalance 435 kg m on 87 t -> e_0 = 5 mm, WOB inclined
    3 deg, three stabilisers of 600 N s/m); the lateral stiffness, clearance, contact stiffness
    and wall friction are not given by the seed and are stated assumptions.
    """

    stiffness: float = q("N/m", 3.5e6, ge=0.0, doc="lateral stiffness of the stabilised collar")
    damping: float = q("N*s/m", 1800.0, ge=0.0, doc="lateral damping (3 stabilisers x 600)")
    eccentricity: float = q("m", 5e-3, ge=0.0, doc="mass unbalance eccentricity e_0")
    clearance: float = q("m", 12.7e-3, doc="radial wellbore clearance r_c")
    contact_stiffness: float = q("N/m", 1e8, doc="wellbore contact stiffness K_b")
    wall_friction: float = q("1", 0.3, ge=0.0, doc="sliding friction coefficient mu_w")
    wob_inclination: float = q("rad", math.radians(3.0), ge=0.0, doc="WOB inclination alpha")
    whirl_regularisation: float = q("rad/s", 0.05, doc="speed over which sgn(w_c) is smoothed")


@dataclass(frozen=True)
class LinearActuator:
    """Linear actuator dynamics of each proof-mass module (for the APMD stage).

    With the relative displacement ``r = x_pm - x`` and velocity ``r'`` as inputs,
    ``z' = A z + B [r, r']`` and the force on the proof mass (its reaction on the collar) is
    ``u = sat(C z + D [r, r'], force_limit)``. Shapes broadcast to (P, M, na, na), (P, M, na, 2),
    (P, M, na), (P, M, 2); ``na`` may be 0 (a static law ``u = D [r, r']``). An AMB PD loop with
    power amplifier and sensor is such a system before saturation.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    force_limit: float | np.ndarray = math.inf


@dataclass(frozen=True)
class ProofMasses:
    """Generic axial proof masses on spring-dampers to the collar (APMD stage, sec 5.5).

    ``mass``, ``stiffness``, ``damping``: arrays of shape (M,) (the same modules in every run)
    or (P, M). ``actuator``: optional :class:`LinearActuator` adding a force between each
    module and the collar; its states are integrated with the rest.
    """

    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    actuator: LinearActuator | None = None


@dataclass(frozen=True)
class SimResult:
    """Histories and metrics of a batch of P runs. Histories are (P, T) arrays sampled at
    ``t`` (T,); after a run diverged its histories hold NaN. Units SI: m, m/s, rad, rad/s,
    N, N m, m/s^2, rad/s^2.

    ``bha_acceleration`` (axial), ``lateral_acceleration_y/z`` and ``angular_acceleration`` of
    the collar are the base excitation for equipment mounted in it (the AMB stage); sample
    them finely with ``record_dt``. ``depth_of_cut`` is d (PDC) or the penetration below the
    surface x_b - s (roller cone); ``proof_mass_displacement`` is (P, M, T), x_pm - x.
    """

    t: np.ndarray
    axial_position: np.ndarray
    axial_velocity: np.ndarray
    bit_angle: np.ndarray
    bit_speed: np.ndarray
    depth_of_cut: np.ndarray
    wob: np.ndarray
    tob: np.ndarray
    bha_acceleration: np.ndarray
    bit_position: np.ndarray
    lateral_y: np.ndarray
    lateral_z: np.ndarray
    lateral_acceleration_y: np.ndarray
    lateral_acceleration_z: np.ndarray
    angular_acceleration: np.ndarray
    proof_mass_displacement: np.ndarray | None
    diverged: np.ndarray
    status: np.ndarray
    metrics: Metrics
    dt: float
    speed_rad_s: np.ndarray
    formation_stiffness_n_per_m: np.ndarray
    initial: tuple[str, ...] = field(default_factory=tuple)

    STATUS_TEXT = {K.STATUS_OK: "ok", K.STATUS_BLOWUP: "blew up (non-finite or |v| > 50 m/s)",
                   K.STATUS_HISTORY: "delay longer than the history buffer (max_delay)",
                   K.STATUS_FAST: "bit speed so high that the blade delay is under two steps"}

    def status_text(self, i: int) -> str:
        return self.STATUS_TEXT[int(self.status[i])]

    def take(self, idx) -> "SimResult":
        """The runs ``idx`` (an index array or slice) as a SimResult of their own."""
        idx = np.arange(self.diverged.size)[idx]
        per_run = {"initial": tuple(self.initial[i] for i in idx) if self.initial else ()}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("t", "dt", "initial"):
                continue
            if f.name == "metrics":
                per_run[f.name] = v.take(idx)
            elif v is not None and np.ndim(v) >= 1:
                per_run[f.name] = v[idx] if np.shape(v)[0] == self.diverged.size else v
            else:
                per_run[f.name] = v
        return SimResult(t=self.t, dt=self.dt, **per_run)


def steady_state(bha: BHA, bit: PDCBit | RollerConeBit, speed_rad_s: float,
                 formation_stiffness: float | None = None, unsprung_mass: float = 0.0) -> dict:
    """Steady drilling state at top-drive speed ``speed_rad_s`` [rad/s].

    PDC: WOB = W_0 gives the depth of cut per revolution ``d = (W_0 - a l sigma)/(a zeta eps)``
    (3.13-3.17) and the ROP ``d w_d / (2 pi)``. Roller cone: ROP from (3.27), d from (3.26)
    and the static penetration W_0/k_c (``static_penetration_m``). Returns a dict with
    ``depth_of_cut_m``, ``rop_m_per_s``, ``wob_n``, ``tob_n_m`` and ``drive_lag_rad`` (the
    drill-pipe wind-up K_T^-1 (C_T w_d + TOB)).
    """
    w = float(speed_rad_s)
    if formation_stiffness is not None:
        bit = bit.with_stiffness(formation_stiffness)
    out = bit.steady_state(bha.static_load, w)
    out["drive_lag_rad"] = (bha.torsional_damping * w + out["tob_n_m"]) / bha.torsional_stiffness
    return out


def run_speeds(speed_rad_s, bit) -> tuple[np.ndarray, bool]:
    """The batch's top-drive speeds as a checked (P,) array [rad/s], and whether ``bit`` is a
    PDC bit (else a roller cone); shared by the lumped and the FEM simulators."""
    w_d = np.atleast_1d(np.asarray(speed_rad_s, float))
    if w_d.ndim != 1 or w_d.size == 0 or not np.all(np.isfinite(w_d)) or np.any(w_d <= 0):
        raise ValueError("speed_rad_s: expected a non-empty 1-D array of positive speeds [rad/s]")
    if not isinstance(bit, (PDCBit, RollerConeBit)):
        raise ValueError(f"bit: expected PDCBit or RollerConeBit, got {type(bit).__name__}")
    return w_d, isinstance(bit, PDCBit)


def time_grid(t_end: float, dt: float, window_s: float | None, record_dt: float | None,
              record: bool) -> tuple[int, int, int, int, float]:
    """Steps of a fixed-step run: ``(n_steps, k_window, rec_every, n_rec, window [s])``.

    ``t_end`` [s] in steps of ``dt`` [s]; the metric window is the last ``window_s`` [s]
    (default min(5 s, t_end / 2)) starting at step ``k_window``; histories every ``record_dt``
    [s] (default every step), ``n_rec`` samples (0 without ``record``). Shared by the lumped and
    the FEM simulators."""
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt: must be a positive step [s], got {dt}")
    n_steps = int(round(t_end / dt))
    win = min(5.0, 0.5 * t_end) if window_s is None else float(window_s)
    if not 0 < win <= t_end:
        raise ValueError(f"window_s: must be in (0, t_end], got {win}")
    k_window = max(0, n_steps - int(round(win / dt)))
    rec_every = 1 if record_dt is None else max(1, int(round(record_dt / dt)))
    n_rec = n_steps // rec_every + 1 if record else 0
    return n_steps, k_window, rec_every, n_rec, win


def default_step(natural_frequency_max: float, dt_max: float = 2e-3,
                 h_omega: float = 0.25) -> float:
    """Step [s]: ``min(dt_max, h_omega / w_max)``. RK4 is stable to h w = 2.8 and its phase
    error per period is below 1e-4 at h w = 0.25; the 2 ms cap keeps the blade delay
    (>= 2 pi/(n w)) many steps long and resolves bit-bounce contact events to a few percent
    of the ~0.15-0.2 s limit-cycle period. :func:`simulate` takes ``w_max`` as the largest
    of sqrt(k/m) over the batch's sub-systems and c/(4 m) of its dampers (an overdamped mode
    need only be stable, h c/m <= 1, not resolved)."""
    return min(dt_max, h_omega / natural_frequency_max)


def _per_run(value, P, name):
    if value is None or not isinstance(value, (list, tuple)):
        return [value] * P
    if len(value) != P:
        raise ValueError(f"{name}: expected {P} entries (one per run), got {len(value)}")
    return list(value)


def _broadcast(a, shape, name):
    try:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(a, float), shape), dtype=float)
    except ValueError:
        raise ValueError(f"{name}: shape {np.shape(a)} does not broadcast to {shape}") from None


def simulate(bha: BHA, bit: PDCBit | RollerConeBit, speed_rad_s, *, formation_stiffness=None,
             ppmd: PPMD | Sequence[PPMD | None] | None = None,
             shock_absorber: ShockAbsorber | Sequence[ShockAbsorber | None] | None = None,
             unsprung_mass=0.0, proof_masses: ProofMasses | None = None,
             initial: str | Sequence[str] = "steady", perturbation_m_per_s=1e-3,
             ramp_s: float = 2.0, t_end: float = 20.0, dt: float | None = None,
             record: bool = True, record_dt: float | None = None, window_s: float | None = None,
             lateral: bool | Lateral = False, max_delay_s: float = 10.0,
             surface: str = "trajectory", sprung_kick_m_per_s=0.0,
             rotary_kick_rad_per_s=0.0, depth_of_cut_step=0.0,
             prior_formation_stiffness=None, prior_static_load=None,
             approach_velocity_m_per_s=0.0, judge_from_s=None, return_state: bool = False):
    """Simulate P drilling runs at once (seed eqs 3.1-3.32, 5.1; see the module docstring).

    Parameters
    ----------
    bha, bit : the collar (Table 5.1) and a PDC (Table 5.1) or roller-cone (Table 5.2) bit.
    speed_rad_s : (P,) top-drive speeds w_d [rad/s].
    formation_stiffness : (P,) k_c [N/m] per run, overriding the bit's (PDC: scales eps).
    ppmd, shock_absorber : one attachment for all runs, or a list of P (None = absent).
    unsprung_mass : scalar or (P,) mass [kg] added rigidly to the collar.
    proof_masses : :class:`ProofMasses` (APMD) or a tuple (mass, stiffness, damping) of
        (M,) or (P, M) arrays; optional.
    initial : ``"steady"`` (steady drilling state plus the kicks and steps below),
        ``"startup"`` (bit at rest on a flat bottom, W_0 applied at t = 0, top drive ramped
        linearly from rest to w_d over ``ramp_s``) or ``"tag_bottom"`` (the bit spinning at
        w_d off bottom, the drill pipe wound up by C_T w_d only, touching a flat bottom at
        t = 0 with axial velocity ``approach_velocity_m_per_s``, W_0 applied); one for all
        runs or a list of P.
    perturbation_m_per_s : scalar or (P,) axial velocity kick of the collar at the steady
        start [m/s].
    sprung_kick_m_per_s : scalar or (P,) axial velocity kick [m/s] of every sprung mass (PPMD,
        proof masses, shock-absorber sub) at the steady start; opposite to the collar's kick
        it puts energy into every axial mode, not only the collar's.
    rotary_kick_rad_per_s : scalar or (P,) bit-speed kick of the steady start [rad/s].
    depth_of_cut_step : scalar or (P,) step of the depth of cut at the steady start, as a
        fraction of the steady depth of cut (PDC): the bit and everything on it displaced by
        ``fraction * d / n`` against the surface the previous blade left.
    prior_formation_stiffness, prior_static_load : scalar or (P,), optional: the steady start
        is the steady state of this k_c [N/m] / W_0 [N] while the run drills at the run's
        (a formation change, a step in W_0).
    judge_from_s : scalar or (P,): time [s] from which ``metrics.off_bottom_time_s`` counts
        (default: 0 for steady starts and tagging bottom, the ramp time for a start-up).
    t_end, dt : duration and fixed step [s]; ``dt`` defaults to :func:`default_step` of the
        fastest natural frequency in the batch.
    record, record_dt : keep histories, sampled every ``record_dt`` (default ``dt``).
    window_s : steady window for the metrics (default ``min(5, t_end/2)`` s at the end).
    lateral : ``True`` or a :class:`Lateral` to add the lateral degrees of freedom.
    surface : PDC rock surface: ``"trajectory"`` (default; literally 3.10: the bit's position
        one blade pitch earlier, also while it was off bottom, so that a bouncing bit can
        drill upwards: negative mean ROP) or ``"memory"`` (a blade off bottom leaves the
        surface it found). With "memory" nothing in the seed's model dissipates axial energy
        (no axial damping), and at low speed the bounce grows to m/s amplitudes; the seed's
        Table 6.1 amplitudes (~100 mm/s) match "trajectory".
    max_delay_s : bound of the history buffer; a run whose blade delay exceeds it (a bit stuck
        for longer) is stopped with status "history".
    return_state : also return the :class:`RunState` at ``t_end`` (state and history ring, to
        continue with :func:`simulate_from_state`): the result is then ``(SimResult,
        RunState)``.
    """
    mdl = _model(bha, bit, speed_rad_s, formation_stiffness, ppmd, shock_absorber,
                 unsprung_mass, proof_masses, lateral, surface)
    if t_end <= 0:
        raise ValueError(f"t_end: must be > 0 s, got {t_end}")
    P = mdl.w_d.size
    inits = _per_run(initial, P, "initial") if not isinstance(initial, str) else [initial] * P
    for s in inits:
        if s not in INITIAL_CONDITIONS:
            raise ValueError(f"initial: must be one of {INITIAL_CONDITIONS}, got {s!r}")
    pert = _broadcast(perturbation_m_per_s, (P,), "perturbation_m_per_s")
    rel_kick = _broadcast(sprung_kick_m_per_s, (P,), "sprung_kick_m_per_s")
    rot_kick = _broadcast(rotary_kick_rad_per_s, (P,), "rotary_kick_rad_per_s")
    d_step = _broadcast(depth_of_cut_step, (P,), "depth_of_cut_step")
    v_app = _broadcast(approach_velocity_m_per_s, (P,), "approach_velocity_m_per_s")
    kc_pre = mdl.kc.copy() if prior_formation_stiffness is None else _broadcast(
        prior_formation_stiffness, (P,), "prior_formation_stiffness")
    w0_pre = np.full(P, bha.static_load) if prior_static_load is None else _broadcast(
        prior_static_load, (P,), "prior_static_load")
    if np.any(kc_pre <= 0) or np.any(w0_pre <= 0):
        raise ValueError("prior_formation_stiffness, prior_static_load: must be > 0")
    judge = np.where([s_ == "startup" for s_ in inits], ramp_s, 0.0) if judge_from_s is None \
        else _broadcast(judge_from_s, (P,), "judge_from_s")
    if not mdl.is_pdc and np.any(d_step != 0):
        raise ValueError("depth_of_cut_step: defined for a PDC bit only")
    x0 = np.zeros((P, mdl.NS))
    hist0 = np.zeros((P, 4))
    stuck0 = np.zeros(P, np.bool_)
    for p in range(P):
        mdl.par[p, K.P_TJUDGE] = judge[p]
        hist0[p], stuck0[p] = _initial_state(
            x0[p], mdl.par[p], bha, bit, mdl.kc[p], mdl.w_d[p], pert[p], mdl.shocks[p], mdl.M,
            inits[p], ramp_s, rel_kick[p], rot_kick[p], d_step[p], kc_pre[p], w0_pre[p],
            v_app[p])
    if dt is None:
        dt = default_step(float(np.max(mdl.w_fast)))
    grid = time_grid(t_end, dt, window_s, record_dt, record)
    L = ring_length(max_delay_s, dt)
    res, final = _integrate(mdl, grid, dt, L, tuple(inits), x0=x0, stuck0=stuck0, hist0=hist0,
                            keep_state=return_state)
    return (res, final) if return_state else res


def simulate_from_state(bha: BHA, bit: PDCBit | RollerConeBit, speed_rad_s, start: RunState, *,
                        t_end: float | None = None, n_steps: int | None = None,
                        formation_stiffness=None,
                        ppmd: PPMD | Sequence[PPMD | None] | None = None,
                        shock_absorber: ShockAbsorber | Sequence[ShockAbsorber | None] | None
                        = None, unsprung_mass=0.0, proof_masses: ProofMasses | None = None,
                        lateral: bool | Lateral = False, surface: str = "trajectory",
                        record: bool = True, record_dt: float | None = None,
                        window_s: float | None = None, judge_from_s=0.0
                        ) -> tuple[SimResult, RunState]:
    """Continue P runs from ``start`` (a :class:`RunState` that :func:`simulate` with
    ``return_state=True`` or this function returned) for ``t_end`` [s] more; batched.

    The model arguments (``bha`` ... ``surface``) are those of :func:`simulate` and must be the
    ones the state was made with (the state's layout follows them: proof masses, actuator
    states); the step is ``start.dt``, the top drive's law (steady lag, start-up ramp) and the
    absolute time (``t`` of the result from ``start.t``) are the state's. The window, the
    histories and ``judge_from_s`` (absolute time [s]) are this call's. One call over 0..T
    equals two calls over 0..T/2 and T/2..T to round-off (tests/test_drillstring_sim.py): the
    state and ring carry everything a step reads. Returns ``(SimResult, RunState at the end)``.

    The duration is ``t_end`` [s] or, instead, ``n_steps`` steps. A ``start`` whose ``dt`` is a
    (P,) array (each run in steps of its own size, as the periodic-orbit shooting of
    :mod:`dfwopt.analysis.bit_bounce` builds it: an orbit's period in a fixed number of steps)
    takes ``n_steps`` and ``record=False``; its metrics count each run's own steps.
    """
    if not isinstance(start, RunState):
        raise ValueError(f"start: expected a RunState, got {type(start).__name__}")
    mdl = _model(bha, bit, speed_rad_s, formation_stiffness, ppmd, shock_absorber,
                 unsprung_mass, proof_masses, lateral, surface)
    P = mdl.w_d.size
    if start.state.shape != (P, mdl.NS):
        raise ValueError(f"start: state of shape {start.state.shape}, the model's is "
                         f"{(P, mdl.NS)}")
    per_run = np.ndim(start.dt) > 0
    if (t_end is None) == (n_steps is None):
        raise ValueError("t_end, n_steps: give exactly one of them")
    if per_run and (n_steps is None or record):
        raise ValueError("start: a state with a step per run takes n_steps and record=False")
    if n_steps is not None:
        if not (isinstance(n_steps, (int, np.integer)) and n_steps >= 1):
            raise ValueError(f"n_steps: must be an integer >= 1, got {n_steps!r}")
        dt_ref = float(np.max(start.dt))
        t_end = int(n_steps) * dt_ref
    else:
        dt_ref = float(start.dt)
    if not (t_end > 0 and math.isfinite(t_end)):
        raise ValueError(f"t_end: must be > 0 s, got {t_end}")
    mdl.par[:, K.P_TJUDGE] = _broadcast(judge_from_s, (P,), "judge_from_s")
    mdl.par[:, K.P_TH0] = start.drive_angle_rad
    mdl.par[:, K.P_RAMP] = start.ramp_s
    grid = time_grid(t_end, dt_ref, window_s, record_dt, record)
    return _integrate(mdl, grid, start.dt, start.ring.shape[2], (), start=start,
                      keep_state=True)


@dataclass(frozen=True)
class _Model:
    """The checked model arguments of a batch and its kernel arrays (parameters filled but
    for the initial condition's: the drive lag, the ramp, the judged time)."""

    w_d: np.ndarray
    is_pdc: bool
    kc: np.ndarray
    shocks: list
    par: np.ndarray
    pm: tuple
    M: int
    NS: int
    w_fast: np.ndarray


def _model(bha, bit, speed_rad_s, formation_stiffness, ppmd, shock_absorber, unsprung_mass,
           proof_masses, lateral, surface) -> _Model:
    """Check the model arguments of :func:`simulate` and fill the kernel's parameters."""
    w_d, is_pdc = run_speeds(speed_rad_s, bit)
    P = w_d.size
    if formation_stiffness is None:
        kc = np.full(P, bit.k_c if is_pdc else bit.formation_stiffness)
    else:
        kc = _broadcast(formation_stiffness, (P,), "formation_stiffness")
        if np.any(kc <= 0) or not np.all(np.isfinite(kc)):
            raise ValueError("formation_stiffness: must be positive and finite [N/m]")
    ppmds = _per_run(ppmd, P, "ppmd")
    shocks = _per_run(shock_absorber, P, "shock_absorber")
    m_extra = _broadcast(unsprung_mass, (P,), "unsprung_mass")
    if np.any(m_extra < 0):
        raise ValueError("unsprung_mass: must be >= 0 kg")
    lat = Lateral() if lateral is True else (lateral or None)
    if surface not in ("memory", "trajectory"):
        raise ValueError(f"surface: must be 'memory' or 'trajectory', got {surface!r}")
    pm, M, na = _proof_mass_arrays(proof_masses, P)
    pm_m, pm_k, pm_c = pm[:3]
    par = np.zeros((P, K.NPAR))
    w_fast = np.sqrt(kc / (bha.mass + m_extra))
    filled = {}  # runs of equal arguments share one fill (a batch is often many of one case)
    for p in range(P):
        key = (kc[p], w_d[p], m_extra[p], id(ppmds[p]), id(shocks[p]))
        q = filled.get(key)
        if q is not None:
            par[p] = par[q]
            w_fast[p] = w_fast[q]
        else:
            w_fast[p] = max(w_fast[p], _fill_parameters(
                par[p], bha, bit, kc[p], w_d[p], m_extra[p], surface, ppmds[p], shocks[p],
                lat, p))
            filled[key] = p
        if M:
            w_fast[p] = max(w_fast[p], float(np.max(np.sqrt(pm_k[p] / pm_m[p]))),
                            0.25 * float(np.max(pm_c[p] / pm_m[p])))
    return _Model(w_d=w_d, is_pdc=is_pdc, kc=kc, shocks=shocks, par=par, pm=pm, M=M,
                  NS=K.NS0 + 2 * M + M * na, w_fast=w_fast)


def _proof_mass_arrays(proof_masses, P):
    """The kernel's proof-mass and actuator arrays ((pm_m, pm_k, pm_c, aA, aB, aC, aD, fmax),
    M, na) of :class:`ProofMasses` (or a tuple (mass, stiffness, damping)) for P runs."""
    if isinstance(proof_masses, (tuple, list)):
        if len(proof_masses) != 3:
            raise ValueError("proof_masses: expected ProofMasses or (mass, stiffness, damping)")
        proof_masses = ProofMasses(*proof_masses)
    if proof_masses is not None:
        pm_m = np.asarray(proof_masses.mass, float)
        M = pm_m.shape[-1] if pm_m.ndim else 1
        pm_m = _broadcast(pm_m, (P, M), "proof_masses.mass")
        pm_k = _broadcast(proof_masses.stiffness, (P, M), "proof_masses.stiffness")
        pm_c = _broadcast(proof_masses.damping, (P, M), "proof_masses.damping")
        if np.any(pm_m <= 0) or np.any(pm_k < 0) or np.any(pm_c < 0):
            raise ValueError("proof_masses: mass must be > 0, stiffness and damping >= 0")
        act = proof_masses.actuator
    else:
        M = 0
        pm_m = pm_k = pm_c = np.zeros((P, 0))
        act = None
    if act is not None:
        na = np.shape(act.A)[-1]
        aA = _broadcast(act.A, (P, M, na, na), "actuator.A")
        aB = _broadcast(act.B, (P, M, na, 2), "actuator.B")
        aC = _broadcast(act.C, (P, M, na), "actuator.C")
        aD = _broadcast(act.D, (P, M, 2), "actuator.D")
        fmax = _broadcast(act.force_limit, (P, M), "actuator.force_limit")
    else:
        na = 0
        aA, aB, aC = np.zeros((P, M, 0, 0)), np.zeros((P, M, 0, 2)), np.zeros((P, M, 0))
        aD, fmax = np.zeros((P, M, 2)), np.full((P, M), np.inf)
    return (pm_m, pm_k, pm_c, aA, aB, aC, aD, fmax), M, na


_CHANNELS = ("x", "v", "phi", "w", "d", "wob", "tob", "acc", "xb", "y", "z", "ay", "az", "wdot")


def _integrate(mdl: _Model, grid, dt, L, inits, *, x0=None, stuck0=None, hist0=None,
               start=None, keep_state=False) -> tuple[SimResult, RunState | None]:
    """Run the kernel on the batch ``mdl`` over ``grid`` (:func:`time_grid`) and wrap the
    result; from ``x0``/``stuck0``/``hist0`` or from ``start``."""
    n_steps, k_window, rec_every, n_rec, win = grid
    record = n_rec > 0
    P, M = mdl.w_d.size, mdl.M
    rec_bytes = 8.0 * P * (K.NREC0 + M) * n_rec
    if rec_bytes > 2e9:
        raise ValueError(f"record: the histories would take {rec_bytes / 1e9:.1f} GB; pass "
                         "record=False (metrics only) or a coarser record_dt")
    rec, acc, status, final = K.simulate_batch(
        mdl.par, x0, stuck0, *mdl.pm, dt, (n_steps, k_window, rec_every, n_rec, record),
        L, hist0=hist0, start=start, keep_state=keep_state)
    diverged = status != K.STATUS_OK
    metrics = Metrics.from_accumulators(acc, diverged, dt, win)
    dt_ref = float(np.max(dt))
    t = np.arange(n_rec) * dt_ref * rec_every
    if start is not None:
        t = (start.t if np.ndim(start.dt) == 0 else float(np.max(start.t))) + t
    if not record:
        empty = np.zeros((P, 0))
        hist = {c: empty for c in _CHANNELS}
        pmd = None
    else:
        hist = {nm: rec[:, i, :] for i, nm in enumerate(_CHANNELS)}
        pmd = rec[:, K.NREC0:K.NREC0 + M, :] if M else None
    res = SimResult(t=t, axial_position=hist["x"], axial_velocity=hist["v"],
                    bit_angle=hist["phi"], bit_speed=hist["w"], depth_of_cut=hist["d"],
                    wob=hist["wob"], tob=hist["tob"], bha_acceleration=hist["acc"],
                    bit_position=hist["xb"], lateral_y=hist["y"], lateral_z=hist["z"],
                    lateral_acceleration_y=hist["ay"], lateral_acceleration_z=hist["az"],
                    angular_acceleration=hist["wdot"],
                    proof_mass_displacement=pmd, diverged=diverged, status=status,
                    metrics=metrics, dt=dt_ref, speed_rad_s=mdl.w_d,
                    formation_stiffness_n_per_m=mdl.kc, initial=inits)
    return res, final


def _fill_parameters(pr, bha, bit, k_c, w_d, m_extra, surface, ppmd, absorber, lat, p):
    """Write run ``p``'s parameters into ``pr`` (kernel layout); return its fastest natural
    frequency [rad/s] for the step choice."""
    pr[K.P_M] = bha.mass + m_extra
    pr[K.P_J] = bha.inertia
    pr[K.P_KT] = bha.torsional_stiffness
    pr[K.P_CT] = bha.torsional_damping
    pr[K.P_W0] = bha.static_load
    pr[K.P_WD] = w_d
    pr[K.P_SURFMEM] = 1.0 if surface == "memory" else 0.0
    w_fast = math.sqrt(k_c / pr[K.P_M])
    # the bit law's parameters (dfwopt.models.bits), eps scaled to the run's k_c
    b = bit.with_stiffness(k_c)
    pr[K.P_BIT:K.P_BIT + NBIT] = (b.kernel_parameters() if isinstance(b, PDCBit)
                                  else b.kernel_parameters(bha.static_load, w_d))
    if ppmd is not None:  # (3.29-3.32)
        if not isinstance(ppmd, PPMD):
            raise ValueError(f"ppmd[{p}]: expected PPMD or None, got {type(ppmd).__name__}")
        pr[K.P_HASF], pr[K.P_MF] = 1.0, ppmd.mass
        pr[K.P_KF], pr[K.P_CF] = ppmd.stiffness, ppmd.damping
        w_fast = max(w_fast, math.sqrt(ppmd.stiffness / ppmd.mass))
        if ppmd.torsional_stiffness > 0 or ppmd.torsional_damping > 0:
            if ppmd.inertia <= 0:
                raise ValueError(f"ppmd[{p}].inertia: must be > 0 with a torsional spring")
            pr[K.P_HASFT], pr[K.P_JF] = 1.0, ppmd.inertia
            pr[K.P_KFT], pr[K.P_CFT] = ppmd.torsional_stiffness, ppmd.torsional_damping
            w_fast = max(w_fast, math.sqrt(ppmd.torsional_stiffness *
                                           (1 / ppmd.inertia + 1 / bha.inertia)))
        else:
            pr[K.P_J] += ppmd.inertia
    if absorber is not None:  # (5.1)
        if not isinstance(absorber, ShockAbsorber):
            raise ValueError(f"shock_absorber[{p}]: expected ShockAbsorber or None")
        pr[K.P_HASA], pr[K.P_MA] = 1.0, absorber.mass
        pr[K.P_KA], pr[K.P_CA] = absorber.stiffness, absorber.damping
        w_fast = max(w_fast, math.sqrt((absorber.stiffness + k_c) / absorber.mass),
                     0.25 * absorber.damping / absorber.mass)
    if lat is not None:  # (3.4-3.9, 3.28)
        pr[K.P_HASL] = 1.0
        pr[K.P_KL], pr[K.P_CL] = lat.stiffness, lat.damping
        pr[K.P_E0], pr[K.P_RCL] = lat.eccentricity, lat.clearance
        pr[K.P_KB], pr[K.P_MUW] = lat.contact_stiffness, lat.wall_friction
        pr[K.P_SINA], pr[K.P_VREG] = math.sin(lat.wob_inclination), lat.whirl_regularisation
        w_fast = max(w_fast, math.sqrt((lat.contact_stiffness + lat.stiffness) / pr[K.P_M]))
    return w_fast


def _initial_state(s, pr, bha, bit, k_c, w_d, perturbation, absorber, M, initial, ramp_s,
                   sprung_kick=0.0, rotary_kick=0.0, depth_step=0.0, k_c_prior=None,
                   static_load_prior=None, approach_velocity=0.0):
    """Fill the initial state ``s`` of one run; return (history row, starts stuck).

    The bit starts at x_b = 0 (PDC) or at its static penetration W_0/k_c below the surface
    (roller cone, ``steady`` only); with a shock absorber the collar sits W_0/k_abs below the
    bit sub (the absorber carries W_0); PPMD and proof masses start with the collar. A steady
    start is the steady state of ``k_c_prior`` and ``static_load_prior`` (default the run's),
    then kicked (collar ``perturbation``, every sprung mass ``sprung_kick``, bit speed
    ``rotary_kick``) and its depth of cut stepped by ``depth_step``."""
    pdc = isinstance(bit, PDCBit)
    steady = initial == "steady"
    k_c_prior = k_c if k_c_prior is None else k_c_prior
    w0 = bha.static_load if static_load_prior is None else static_load_prior
    xb0 = 0.0 if (pdc or not steady) else w0 / k_c_prior
    if steady and pdc and depth_step:
        ss0 = steady_state(replace(bha, static_load=w0), bit, w_d, k_c_prior)
        xb0 += depth_step * ss0["depth_of_cut_m"] / bit.n_blades
    s[K.S_X] = xb0
    if absorber is not None:
        s[K.S_XA] = xb0
        if absorber.stiffness > 0:
            s[K.S_X] = xb0 + w0 / absorber.stiffness
    s[K.S_XF] = s[K.S_X]
    for j in range(M):
        s[K.NS0 + 2 * j] = s[K.S_X]
    if initial == "startup":  # at rest on a flat bottom, top drive ramped from rest; any
        pr[K.P_RAMP] = ramp_s  # earlier blade pass (older angle) saw the same flat surface
        return (0.0, 0.0, 0.0, w_d), True
    if initial == "tag_bottom":  # spinning off bottom, touching a flat bottom at t = 0
        pr[K.P_TH0] = bha.torsional_damping * w_d / bha.torsional_stiffness
        s[K.S_W] = s[K.S_WF] = w_d
        v = approach_velocity
        s[K.S_V] = s[K.S_VF] = s[K.S_VA] = v
        for j in range(M):
            s[K.NS0 + 2 * j + 1] = v
        return (0.0, 0.0, 0.0, w_d), False
    ss = steady_state(replace(bha, static_load=w0), bit, w_d, k_c_prior)
    v0 = ss["rop_m_per_s"]
    pr[K.P_TH0] = ss["drive_lag_rad"]
    s[K.S_W] = w_d + rotary_kick
    s[K.S_WF] = w_d  # a torsional PPMD ring spins with the collar
    s[K.S_V] = v0 + perturbation
    s[K.S_VF] = s[K.S_VA] = v0 + sprung_kick
    for j in range(M):
        s[K.NS0 + 2 * j + 1] = v0 + sprung_kick
    # the surface the previous blades left: steady drilling of the prior state (PDC: x_b = 0
    # now, before the depth step; roller cone: the advancing wavy surface)
    return (0.0 if pdc else xb0, v0, 0.0, w_d), False
