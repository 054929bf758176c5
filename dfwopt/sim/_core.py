"""The one fixed-step time-stepping core of the drillstring simulators (lumped and FEM).

Both :mod:`dfwopt.sim.lumped` and :mod:`dfwopt.sim.fem` integrate a mechanical model whose bit
meets the rock through the same laws (:mod:`dfwopt.models.bits`) and the same state-dependent
blade delay (seed eqs 3.10-3.19). What the two have in common is written here once:

* the **history ring** of the bit (surface level and its rate, bit angle and speed, one sample
  per step) and the **delay search** in it: the latest stored time s with
  ``phi(s) = phi(t) - 2 pi / n`` (3.12), refined by Newton on the cubic Hermite interpolant of
  the angle, the delayed surface read from the Hermite interpolant of the level (C1, O(h^4),
  RK4's order); the **bit-rock interaction** that uses it (:func:`bit_rock`: PDC depth of cut
  3.10 with the optional surface memory, roller cone on its wavy surface 3.23-3.27);
* the **step**: classical RK4 at a fixed step, with **sticking and breakaway** resolved at step
  resolution (Karnopp style): a bit whose speed ends a step <= 0 sticks (its speed projected to
  zero by the model); while stuck the model holds its angle by the reaction torque; at the
  start of every step a stuck bit is released when the torque that drives it exceeds what the
  rock holds at rest (the bit law's ``capacity``);
* the **bit-angle rule** (below);
* the **window accumulators** that every verification metric is read from
  (:class:`dfwopt.sim.metrics.Metrics`) and the **divergence status** (``STATUS_*``).

How the model comes in
----------------------
A model is a pair of namedtuple types: a *batch* (its arrays for P runs) and a *run* (one run's
arrays and scalars, with the fields ``n_blades`` and ``t_judge``), bound to its hooks with
:func:`bind`. The core calls the hooks through the stubs below (``rhs``, ``bit_motion``, ...);
numba resolves each call at compile time by the namedtuple type of its first argument
(``numba.extending.overload``) and inlines the hook into the core (its short hooks then cost
what one hand-written loop costs; the FEM's right-hand side, compiled with fastmath flags of
its own, is a direct call from its hook), never a call through a function pointer.
Why this and not the alternatives:

* jitted functions passed as arguments (or closures over them) would do the same, but numba
  cannot cache a function that receives or closes over a dispatcher (its index key holds the
  dispatcher object), and ``cache=True`` must stay on;
* the lumped BHA as a case of the FEM kernel would route its PPMD ring, shock absorber,
  actuated proof masses and lateral collar through dense reduced matrices: slower, and not the
  same floating-point operations (results would move at round-off, and chaotic bit-bounce
  amplifies that).

Each model keeps its entry point in its own module (``_lumped_kernels.integrate`` loops over
the runs in order, ``_fem_kernels.integrate`` in parallel threads), so editing a model
invalidates numba's on-disk cache of that model. Numba keys a cache entry to the file of its
entry point only, so :func:`run_one` and its helpers carry no ``cache=True`` (a cached
``run_one`` would be reused with a model's stale hooks): they are cached inside each model's
entry point. After editing this file, clear the kernels' cache
(``dfwopt/sim/__pycache__/_*_kernels.*.nb*``), as for any numba callee (the bit laws).

The bit-angle rule
------------------
The bit never turns backwards, and the state says so: when a step ends with the bit angle below
its value at the step start (the step in which the bit stops, where RK4's combination of the
stage speeds can run it back a little, or round-off while it is stuck), the model moves the
state's bit angle back to that value (``set_bit_angle``), along the direction in which it
projects the speed (the lumped bit's own angle; in the FEM M^-1 b, the least mass-weighted
change of the reduced coordinates). The history stores the state's angle and its speed
(floored at 0), so the two agree; the ring keeps its samples non-decreasing against round-off
(the stored angle is at least the previous sample: the state's angle to round-off).

What changed: the lumped kernel already kept the angle on the state (its numbers are
unchanged; it stored the state's raw speed, which the stick rule keeps >= 0 after every step,
so only a start with the bit turning backwards, a rotary kick below -w_d, would now store 0).
The FEM kernel kept the angle only in the stored history (``max`` of the angle stored so far)
and let the state's angle run backwards, so that the blade delay was found from an angle the
state no longer had: FEM runs in which the bit stops (start-ups, stick-slip, deep bit-bounce)
move, the others are unchanged.

Returned state and resumed runs
-------------------------------
The core can start from a full state and ring (``Grid.resume``) and hand them back
(:class:`RunState`): a batch is integrated from step ``k0`` to ``k0 + n_steps`` (absolute
time ``t = k dt``: the top drive and the roller-cone surface depend on it); the returned state
is the one at the start of the last step (before its breakaway test and its sample), so that a
run resumed from it repeats exactly what one longer run does there: 0..T in one call equals
0..T/2 and T/2..T from the returned state
(``tests/test_drillstring_sim.py::test_a_run_continued_from_its_returned_state_is_the_same_run``).
The model and its delay: docs/theory/drillstring.md (lumped), docs/theory/fem.md (FEM).
"""
from __future__ import annotations

import functools
import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np
from numba import njit, types
from numba.extending import overload

from dfwopt.models import bits

# --- statuses ------------------------------------------------------------------------------
STATUS_OK, STATUS_BLOWUP, STATUS_HISTORY, STATUS_FAST = 0, 1, 2, 3
V_LIMIT = 50.0  # m/s: an axial velocity beyond this is a blow-up

# --- the first slots of a model's per-evaluation output ``out`` (a model's own follow) -------
(O_WOB, O_TOB, O_D, O_ON, O_DRIVE, O_CAP, O_ACC, O_J, O_STATUS, O_SURF, O_RATE,
 NOUT) = range(12)
# O_DRIVE: torque that drives a stuck bit (lumped: pipe + torsional PPMD; FEM: the holding
# reaction); O_CAP: torque the rock holds at rest; O_ACC: the axial acceleration of the metrics;
# O_J: delay-search pointer found; O_SURF, O_RATE: the surface left at the bit and its rate
# (NaN rate: backward difference of the stored levels)

# --- rows of the history ring ring[4, L] -----------------------------------------------------
H_X, H_V, H_PHI, H_W = range(4)

# --- metric accumulators (acc[p, i]); a model's own follow at NACC --------------------------
(A_VMAX, A_VMIN, A_WMAX, A_WMIN, A_WSUM, A_NOFF, A_N, A_WOBMAX, A_TOBMAX, A_X0, A_X1,
 A_ACCMAX, A_VMAX1, A_VMIN1, A_VMAX2, A_VMIN2, A_NOFFRUN, NACC) = range(18)
# A_V*1 / A_V*2: axial velocity extremes over the first / second half of the window;
# A_NOFFRUN: off-bottom steps from t = t_judge to the end (not only in the window)

#: the steps of one call (absolute step indices): k0 .. k0 + n_steps, the window from
#: k_window, its second half from k_half; every rec_every-th step recorded (n_rec at most);
#: ``resume``: start from the ring given (else prefill it from the linear history hist0);
#: ``nout``: length of the model's ``out``
Grid = namedtuple("Grid", "k0 n_steps k_window k_half rec_every n_rec record resume nout")
#: the batch's arrays the core reads and fills (see :func:`integrate`); ``dt`` (P,) each run's
#: step [s]
Io = namedtuple("Io", "state stuck ring newest pointer hist0 status acc rec dt")


@dataclass(frozen=True)
class RunState:
    """A batch of P runs at the start of step ``step`` (time ``step * dt``): all a step reads.

    ``state`` (P, NS) the model's full state; ``stuck`` (P,) whether the bit is stuck (before
    this step's breakaway test); ``ring`` (P, 4, L) the history ring: rows surface level [m],
    its rate [m/s], bit angle [rad], bit speed [rad/s], absolute sample ``a`` (time ``a_t =
    (step - 1 - newest + a) dt``) at column ``a % L``; ``newest`` (P,) the absolute index of
    the newest sample (the one at ``(step - 1) dt``); ``pointer`` (P,) where the delay search
    starts (a hint: any value gives the same result); ``drive_angle_rad`` and ``ramp_s`` (P,)
    the top drive's law ``theta_d(t)`` (offset and start-up ramp) of the runs; ``dt`` [s] the
    step, or a (P,) array of each run's own step.
    """

    step: int
    dt: float | np.ndarray
    state: np.ndarray
    stuck: np.ndarray
    ring: np.ndarray
    newest: np.ndarray
    pointer: np.ndarray
    drive_angle_rad: np.ndarray
    ramp_s: np.ndarray

    @property
    def t(self) -> float | np.ndarray:
        """Time [s] of the state (per run when ``dt`` is per run)."""
        return self.step * self.dt


def ring_length(max_delay_s: float, dt: float) -> int:
    """Samples of the history ring: the power of two that holds ``max_delay_s`` [s] of steps
    ``dt`` [s] and two more (the longest delay served is about (L - 2) dt)."""
    return 1 << int(math.ceil(math.log2(math.ceil(max_delay_s / dt) + 2)))


# ============================================================================ model hooks
# Stubs: the core calls these; :func:`bind` gives each model's implementation. ``m`` is the
# model's per-run namedtuple ``mr``; arrays are plain float64 unless said (a hook's parameters
# are named as its stub's). Compiled, a call is typed
# to the bound hook (overload); with numba's JIT disabled (NUMBA_DISABLE_JIT=1: the per-step
# Python loop of benchmarks/bench_simulator.py) the stub looks the hook up by type.
_PY_HOOKS: dict[str, dict[type, object]] = {}


def select(batch, p):
    """The per-run model (namedtuple with ``n_blades``, ``t_judge``) of run ``p``."""
    return _PY_HOOKS["select"][type(batch)](batch, p)


def rhs(mr, t, s, ds, stuck, jptr, k_new, Hx, Hv, Hp, Hw, dt, out):
    """Write the derivative of state ``s`` at time ``t`` [s] into ``ds`` and the bit-rock
    values into ``out`` (``O_*`` slots; :func:`bit_rock` fills the delay's)."""
    return _PY_HOOKS["rhs"][type(mr)](mr, t, s, ds, stuck, jptr, k_new, Hx, Hv, Hp, Hw, dt, out)


def bit_motion(mr, t, s, stuck):
    """(absolute bit angle [rad], bit speed [rad/s]) of state ``s`` at time ``t``; the speed 0
    while ``stuck``."""
    return _PY_HOOKS["bit_motion"][type(mr)](mr, t, s, stuck)


def window_motion(mr, s):
    """(axial velocity [m/s], axial position [m]) that the metrics measure."""
    return _PY_HOOKS["window_motion"][type(mr)](mr, s)


def extra_window(mr, acc, first, k, k_half, s, out):
    """Update the model's own window accumulators ``acc[NACC:]`` at window step ``k``."""
    return _PY_HOOKS["extra_window"][type(mr)](mr, acc, first, k, k_half, s, out)


def record(mr, rec, ir, t, s, ds, out, phi, w):
    """Write recorded sample ``ir`` (``rec[channel, ir]``) of the step start."""
    return _PY_HOOKS["record"][type(mr)](mr, rec, ir, t, s, ds, out, phi, w)


def stop_bit(mr, t, s):
    """Project the bit speed of ``s`` to zero (the bit sticks)."""
    return _PY_HOOKS["stop_bit"][type(mr)](mr, t, s)


def set_bit_angle(mr, t, s, phi):
    """Move the bit angle of ``s`` to ``phi`` [rad] (the bit-angle rule)."""
    return _PY_HOOKS["set_bit_angle"][type(mr)](mr, t, s, phi)


def limit_status(mr, s, out):
    """``STATUS_BLOWUP`` when the model's own blow-up limits are exceeded, else ``STATUS_OK``."""
    return _PY_HOOKS["limit_status"][type(mr)](mr, s, out)


def after_step(mr, t, h, s, out):
    """The model's own update of ``s`` at the end of the step from ``t`` by ``h`` [s], after
    the RK4 update, sticking and the bit-angle rule (a subsystem stepped exactly over the step,
    such as the rotor loops of :mod:`dfwopt.sim.coupled`); returns a status. Optional: a model
    that binds none gets :func:`_no_after_step`."""
    return _PY_HOOKS["after_step"][type(mr)](mr, t, h, s, out)


def before_step(mr, t, h, s, ds, out):
    """The model's own update at the start of the step from ``t`` by ``h`` [s], after the
    derivative ``ds`` at ``t`` (RK4's first stage, which the hook may correct) and before the
    other stages (a subsystem stepped exactly over the step ahead of the RK4 stages, such as
    the rotor loops of :mod:`dfwopt.sim.coupled` with their forces on the string); returns a
    status. Optional: a model that binds none gets :func:`_no_before_step`."""
    return _PY_HOOKS["before_step"][type(mr)](mr, t, h, s, ds, out)


_STUBS = {f.__name__: f for f in (select, rhs, bit_motion, window_motion, extra_window, record,
                                  stop_bit, set_bit_angle, limit_status, after_step,
                                  before_step)}


@njit(inline="always", error_model="numpy")
def _no_after_step(mr, t, h, s, out):
    return STATUS_OK


@njit(inline="always", error_model="numpy")
def _no_before_step(mr, t, h, s, ds, out):
    return STATUS_OK


def bind(cls, **hooks):
    """Bind namedtuple type ``cls`` to its hooks: ``hook_name=njit_function`` for names among
    the stubs above; the core's calls with a first argument of type ``cls`` go to them.

    A hook's code is inlined into the core (numba IR) and so compiled with the core's flags:
    the lumped model's short hooks then cost what one hand-written loop costs. A hook that
    needs flags of its own (the FEM's fastmath right-hand side) calls a jitted function."""
    if "rhs" in hooks:
        hooks = dict({"after_step": _no_after_step, "before_step": _no_before_step}, **hooks)
    for name, impl in hooks.items():
        if name not in _STUBS:
            raise ValueError(f"{name}: not a hook of the core (one of {sorted(_STUBS)})")
        _bind_one(_STUBS[name], cls, impl)
        _PY_HOOKS.setdefault(name, {})[cls] = getattr(impl, "py_func", impl)


def _bind_one(stub, cls, impl):
    """Type calls of ``stub`` whose first argument is a ``cls`` to ``impl``'s Python function,
    inlined (its parameters must be the stub's)."""
    py = getattr(impl, "py_func", impl)

    @functools.wraps(stub)  # the stub's signature
    def _typed(*args):
        if isinstance(args[0], types.BaseNamedTuple) and args[0].instance_class is cls:
            return py
        return None
    overload(stub, inline="always")(_typed)


# ============================================================================ history ring
@njit(cache=True, inline="always", error_model="numpy")
def _hermite(y0, d0, y1, d1, h, s):
    """Cubic Hermite value at fraction s in [0, 1] of an interval of length h."""
    s2 = s * s
    s3 = s2 * s
    return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * d0
            + (-2 * s3 + 3 * s2) * y1 + (s3 - s2) * h * d1)


@njit(cache=True, inline="always", error_model="numpy")
def _hermite_d(y0, d0, y1, d1, h, s):
    """d/ds of :func:`_hermite`."""
    s2 = s * s
    return ((6 * s2 - 6 * s) * y0 + (3 * s2 - 4 * s + 1) * h * d0
            + (-6 * s2 + 6 * s) * y1 + (3 * s2 - 2 * s) * h * d1)


@njit(cache=True, inline="always", error_model="numpy")
def delayed_position(target, j, k_new, L, dt, Hx, Hv, Hp, Hw):
    """Surface level at the latest stored time where the bit angle was ``target`` [rad].

    ``j`` is the absolute sample index to start from, ``k_new`` the newest stored sample, ``L``
    the ring length (a power of two). The stored angle is non-decreasing, so the pointer only
    moves forwards (amortised O(1)); in the bracketing interval the time is refined by one
    Newton step on the Hermite cubic of the angle (from the linear guess). Returns
    (level [m], its rate [m/s], angle rate [rad/s] there, j found, status)."""
    mask = L - 1
    oldest = k_new - L + 1
    if oldest < 0:
        oldest = 0
    if j < oldest:
        j = oldest
    # walk back if the target lies before j (RK stages may sit slightly behind the pointer)
    while j > oldest and Hp[j & mask] > target:
        j -= 1
    if Hp[j & mask] > target:
        return Hx[j & mask], 0.0, 0.0, j, STATUS_HISTORY
    while j + 1 <= k_new and Hp[(j + 1) & mask] <= target:
        j += 1
    if j == k_new:
        return Hx[j & mask], 0.0, 0.0, j, STATUS_FAST
    i0 = j & mask
    i1 = (j + 1) & mask
    p0, p1 = Hp[i0], Hp[i1]
    w0, w1 = Hw[i0], Hw[i1]
    s = (target - p0) / (p1 - p0)
    for _ in range(1):  # Newton on the Hermite cubic of phi (linear start: one suffices)
        f = _hermite(p0, w0, p1, w1, dt, s) - target
        fp = _hermite_d(p0, w0, p1, w1, dt, s)
        if fp > 0.0:
            s -= f / fp
        if s < 0.0:
            s = 0.0
        elif s > 1.0:
            s = 1.0
    return (_hermite(Hx[i0], Hv[i0], Hx[i1], Hv[i1], dt, s),
            _hermite_d(Hx[i0], Hv[i0], Hx[i1], Hv[i1], dt, s) / dt,
            _hermite_d(p0, w0, p1, w1, dt, s) / dt, j, STATUS_OK)


@njit(cache=True, inline="always", error_model="numpy")
def bit_rock(pr, P_BIT, surface_memory, t, xb, vb, phi, w, surface_offset, jptr, k_new, dt,
             Hx, Hv, Hp, Hw, out):
    """Bit-rock interaction of a bit at level ``xb`` [m] (rate ``vb``), angle ``phi`` [rad] and
    speed ``w`` [rad/s]; the bit law's parameters are ``pr[P_BIT:P_BIT + bits.NBIT]``.

    PDC (3.10-3.19): depth of cut ``d = n (x_b - x_b(t - t_n))`` from the ring; the surface left
    at the bit (``out[O_SURF]``, its rate ``out[O_RATE]``) is the bit where it cuts and, with
    ``surface_memory``, the previous blade's surface where it does not. Roller cone
    (3.23-3.27): penetration below the surface advancing at the ROP. Returns (WOB [N],
    TOB [N m], capacity at rest [N m], d [m], on bottom (1/0), pointer, status)."""
    status = STATUS_OK
    j = jptr
    d = 0.0
    on = 0.0
    if pr[P_BIT + bits.B_KIND] == bits.KIND_PDC:  # PDC (3.10-3.19)
        target = phi - bits.blade_angle(pr, P_BIT)
        xd, xdr, wdel, j, status = delayed_position(target, jptr, k_new, Hx.shape[0], dt,
                                                    Hx, Hv, Hp, Hw)
        d = pr[P_BIT + bits.B_N] * (xb - xd)
        # surface left behind now: the bit where it cuts, else the previous blade's surface
        if surface_memory and d <= 0.0:
            out[O_SURF] = xd
            out[O_RATE] = math.nan  # rate: backward difference of the stored levels
        else:
            out[O_SURF] = xb
            out[O_RATE] = vb
        if d > 0.0:
            on = 1.0
        wob, tob, cap = bits.pdc_forces(pr, P_BIT, d, w)
    else:  # roller cone (3.23-3.27) on a surface advancing at the ROP
        d = xb - bits.roller_cone_surface(pr, P_BIT, t, phi, surface_offset)  # penetration
        if d >= 0.0:
            on = 1.0
        wob, tob, cap = bits.roller_cone_forces(pr, P_BIT, d, w)
        out[O_SURF] = xb
        out[O_RATE] = vb
    return wob, tob, cap, d, on, j, status


@njit(cache=True, inline="always", error_model="numpy")
def put_out(out, wob, tob, d, on, drive, cap, acc, j, status):
    """Write a model's evaluation into the core's slots of ``out`` (``O_WOB`` .. ``O_STATUS``;
    :func:`bit_rock` wrote ``O_SURF``, ``O_RATE``)."""
    out[O_WOB] = wob
    out[O_TOB] = tob
    out[O_D] = d
    out[O_ON] = on
    out[O_DRIVE] = drive
    out[O_CAP] = cap
    out[O_ACC] = acc
    out[O_J] = j
    out[O_STATUS] = status


@njit(cache=True, inline="always", error_model="numpy")
def drive_angle(t, wd, ramp, th0):
    """Top-drive angle [rad]: constant speed w_d (3.2), optionally ramped from rest over
    ``ramp`` [s], from ``th0`` (the steady lag)."""
    if ramp > 0.0:
        if t < ramp:
            return th0 + 0.5 * wd * t * t / ramp
        return th0 + wd * (t - 0.5 * ramp)
    return th0 + wd * t


@njit(cache=True, inline="always", error_model="numpy")
def drive_rate(t, wd, ramp):
    """Top-drive speed [rad/s] and acceleration [rad/s^2] (derivatives of :func:`drive_angle`)."""
    if ramp > 0.0 and t < ramp:
        return wd * t / ramp, wd / ramp
    return wd, 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _prefill(h0, dt, Hx, Hv, Hp, Hw):
    """History before t = 0, linear in time: level ``h0[0] + h0[1] s``, angle ``h0[2] +
    h0[3] s`` (s < 0), as samples 0..L-2; sample L-1 will be the initial state."""
    L = Hx.shape[0]
    for i in range(L - 1):
        tau = (i - (L - 1)) * dt
        Hx[i] = h0[0] + h0[1] * tau
        Hv[i] = h0[1]
        Hp[i] = h0[2] + h0[3] * tau
        Hw[i] = h0[3]


# ============================================================================ accumulators
@njit(cache=True, inline="always", error_model="numpy")
def window_extremes(acc, i_max, i_min, i_max1, i_min1, i_max2, i_min2, v, first, k, k_half):
    """Extremes of ``v`` over the window (``acc[i_max]``, ``acc[i_min]``) and over its first
    (steps < k_half) and second half (the growth ratio of the metrics)."""
    if first:
        acc[i_max] = v
        acc[i_min] = v
        acc[i_max1] = v
        acc[i_min1] = v
    if k < k_half:
        acc[i_max1] = max(acc[i_max1], v)
        acc[i_min1] = min(acc[i_min1], v)
    elif k == k_half:
        acc[i_max2] = v
        acc[i_min2] = v
    else:
        acc[i_max2] = max(acc[i_max2], v)
        acc[i_min2] = min(acc[i_min2], v)
    acc[i_max] = max(acc[i_max], v)
    acc[i_min] = min(acc[i_min], v)


@njit(inline="always", error_model="numpy")
def _accumulate(m, acc, k, g, s, out, w):
    """The window accumulators of step ``k`` (bit speed ``w``; :mod:`dfwopt.sim.metrics`)."""
    v, x = window_motion(m, s)
    first = acc[A_N] == 0.0
    if first:
        acc[A_WMAX] = w
        acc[A_WMIN] = w
        acc[A_X0] = x
    window_extremes(acc, A_VMAX, A_VMIN, A_VMAX1, A_VMIN1, A_VMAX2, A_VMIN2, v, first, k,
                    g.k_half)
    acc[A_WMAX] = max(acc[A_WMAX], w)
    acc[A_WMIN] = min(acc[A_WMIN], w)
    acc[A_WSUM] += w
    acc[A_NOFF] += 1.0 - out[O_ON]
    acc[A_N] += 1.0
    acc[A_WOBMAX] = max(acc[A_WOBMAX], out[O_WOB])
    acc[A_TOBMAX] = max(acc[A_TOBMAX], out[O_TOB])
    acc[A_ACCMAX] = max(acc[A_ACCMAX], abs(out[O_ACC]))
    acc[A_X1] = x
    extra_window(m, acc, first, k, g.k_half, s, out)


# ============================================================================ one run
@njit(inline="always", error_model="numpy")
def _advance(m, t, h, s, kk, stuck, phi, out):
    """The RK4 update of ``s`` from ``t`` by ``h`` with the stages ``kk``, then sticking, the
    bit-angle rule (``phi``: the angle at ``t``) and the divergence tests. Returns (stuck,
    status)."""
    bad = False
    for i in range(s.shape[0]):
        s[i] += h / 6.0 * (kk[0, i] + 2.0 * kk[1, i] + 2.0 * kk[2, i] + kk[3, i])
        if not math.isfinite(s[i]):
            bad = True
    phi1, w1 = bit_motion(m, t + h, s, False)
    if stuck or w1 <= 0.0:  # the bit stops: it sticks (no backward spin)
        stop_bit(m, t + h, s)
        stuck = True
    if phi1 < phi:  # the bit-angle rule (module docstring)
        set_bit_angle(m, t + h, s, phi)
    if bad:
        return stuck, STATUS_BLOWUP
    st = limit_status(m, s, out)
    if st == STATUS_OK and w1 * h * m.n_blades > math.pi:  # a blade pitch in < two steps
        st = STATUS_FAST
    if st == STATUS_OK:
        st = after_step(m, t, h, s, out)
    return stuck, st


@njit(error_model="numpy")
def run_one(batch, p, io, g):
    """Integrate run ``p`` of ``batch`` over the steps of ``g`` (:class:`Grid`), in place in
    ``io`` (:class:`Io`). No ``cache=True`` here: cached inside each model's entry point (see
    the module docstring)."""
    m = select(batch, p)
    dt = io.dt[p]
    h = dt
    L = io.ring.shape[2]
    mask = L - 1
    H = io.ring[p] if io.ring.shape[0] > 0 else np.empty((4, L))
    Hx, Hv, Hp, Hw = H[H_X], H[H_V], H[H_PHI], H[H_W]
    if g.resume:
        k_new = io.newest[p]
        jptr = io.pointer[p]
    else:  # absolute sample a lives at a % L; the prefilled samples are 0..L-2
        _prefill(io.hist0[p], dt, Hx, Hv, Hp, Hw)
        k_new = L - 2
        jptr = 0
    s = io.state[p]
    NS = s.shape[0]
    s1 = np.empty(NS)
    kk = np.zeros((4, NS))
    out = np.zeros(g.nout)
    acc = io.acc[p]
    rec = io.rec[p]
    stuck = io.stuck[p]
    st = STATUS_OK
    ir = 0
    k_end = g.k0 + g.n_steps
    for k in range(g.k0, k_end + 1):
        t = k * dt
        if k == k_end:  # the state handed back: this step's start, before its breakaway
            io.stuck[p] = stuck
            io.pointer[p] = jptr
        # One rhs call site for the four RK4 stages (and the breakaway re-evaluation). Stage 0
        # is the derivative at the step start, which also gives the recorded values.
        stage = 0
        last = False
        while stage < 4:
            if stage == 0:
                ts = t
                for i in range(NS):
                    s1[i] = s[i]
            elif stage < 3:
                ts = t + 0.5 * h
                for i in range(NS):
                    s1[i] = s[i] + 0.5 * h * kk[stage - 1, i]
            else:
                ts = t + h
                for i in range(NS):
                    s1[i] = s[i] + h * kk[2, i]
            rhs(m, ts, s1, kk[stage], stuck, jptr, k_new, Hx, Hv, Hp, Hw, dt, out)
            if stage > 0:
                stage += 1
                continue
            if stuck and out[O_DRIVE] > out[O_CAP]:  # breakaway: drive beats holding torque
                stuck = False
                continue
            jptr = int(out[O_J])
            if out[O_STATUS] != STATUS_OK:
                st = int(out[O_STATUS])
                last = True
                break
            # ---- the sample at t: the state's bit angle (the ring non-decreasing against
            # round-off), its speed floored at 0, the surface it leaves ---------------------
            phi, w = bit_motion(m, t, s, stuck)
            phi_prev = Hp[k_new & mask]
            if phi < phi_prev:
                phi = phi_prev
            if k < k_end:  # the last sample is the next call's (a resumed run stores it)
                k_new += 1
                ih = k_new & mask
                Hx[ih] = out[O_SURF]
                if math.isnan(out[O_RATE]):
                    Hv[ih] = (out[O_SURF] - Hx[(k_new - 1) & mask]) / dt
                else:
                    Hv[ih] = out[O_RATE]
                Hp[ih] = phi
                Hw[ih] = w if w > 0.0 else 0.0
            if t >= m.t_judge:
                acc[A_NOFFRUN] += 1.0 - out[O_ON]
            if k >= g.k_window:
                _accumulate(m, acc, k, g, s, out, w)
            if g.record and (k - g.k0) % g.rec_every == 0 and ir < g.n_rec:
                record(m, rec, ir, t, s, kk[0], out, phi, w)
                ir += 1
            if k == k_end:
                last = True
                break
            st = before_step(m, t, h, s, kk[0], out)
            if st != STATUS_OK:
                last = True
                break
            stage += 1
        if last:
            break
        stuck, st = _advance(m, t, h, s, kk, stuck, phi, out)
        if st != STATUS_OK:
            break
    io.status[p] = st
    io.newest[p] = k_new


# ============================================================================ the batch
def _steps(dt, P: int) -> np.ndarray:
    """Each run's step [s] as a (P,) array of positive finite values."""
    d = np.array(np.broadcast_to(np.asarray(dt, float), (P,)), float)
    if not np.all(np.isfinite(d) & (d > 0)):
        raise ValueError("dt: each run's step must be a positive finite time [s]")
    return d


def _step_out(dt):
    """The step as given: a float, or a copy of the (P,) array."""
    return float(dt) if np.ndim(dt) == 0 else np.array(dt, float)


def integrate(entry, batch, P, state0, stuck0, grid_steps, dt, *, nout, nacc, nch, L,
              hist0=None, start=None, keep_state=False, drive=None):
    """Run a model's compiled ``entry(batch, io, grid)`` over P runs (Python side).

    ``state0`` (P, NS) and ``stuck0`` (P,) the initial states; ``hist0`` (P, 4) the linear
    history before t = 0 (see :func:`_prefill`), or ``start`` a :class:`RunState` to resume
    (its state, ring and step; ``state0``/``stuck0`` ignored). ``grid_steps`` =
    ``(n_steps, k_window, rec_every, n_rec, record)`` relative to the start step; ``L`` ring
    samples; ``nout``, ``nacc``, ``nch`` the model's ``out`` length, accumulators, recorded
    channels; ``drive`` (P, 2) the top drive's (offset [rad], ramp [s]) for the returned state.
    ``dt`` [s]: the step of every run, or a (P,) array of each run's own step (all runs take
    the same number of steps; the periodic-orbit shooting of :mod:`dfwopt.analysis.bit_bounce`
    runs each orbit in steps of its own period over a fixed count); the returned state's ``dt``
    is what was given. Returns (rec (P, nch, n_rec), acc (P, nacc), status (P,), RunState or
    None)."""
    n_steps, k_window, rec_every, n_rec, record = grid_steps
    if start is not None:
        if start.ring.shape[:2] != (P, 4) or start.state.shape[0] != P:
            raise ValueError(f"start: a RunState of {P} runs expected, got "
                             f"{start.state.shape[0]}")
        k0 = int(start.step)
        state = np.array(start.state, float, order="C")
        stuck = np.array(start.stuck, np.bool_)
        ring = np.array(start.ring, float, order="C")
        L = ring.shape[2]
        newest = np.array(start.newest, np.int64)
        pointer = np.array(start.pointer, np.int64)
        hist0 = np.zeros((P, 4))
    else:
        k0 = 0
        state = np.array(state0, float, order="C")
        stuck = np.array(stuck0, np.bool_)
        ring = np.empty((P if keep_state else 0, 4, L))
        newest = np.zeros(P, np.int64)
        pointer = np.zeros(P, np.int64)
        hist0 = np.ascontiguousarray(hist0, dtype=float)
    io = Io(state=state, stuck=stuck, ring=ring, newest=newest, pointer=pointer, hist0=hist0,
            status=np.zeros(P, np.int64), acc=np.zeros((P, nacc)),
            rec=np.full((P, nch if record else 0, max(n_rec, 1) if record else 0), np.nan),
            dt=_steps(dt, P))
    k_end = k0 + n_steps
    g = Grid(k0=k0, n_steps=n_steps, k_window=k0 + k_window,
             k_half=(k0 + k_window + k_end) // 2, rec_every=rec_every, n_rec=max(n_rec, 1),
             record=bool(record), resume=start is not None, nout=nout)
    entry(batch, io, g)
    final = None
    if keep_state or start is not None:
        drive = np.asarray(drive, float)
        final = RunState(step=k_end, dt=_step_out(dt), state=io.state, stuck=io.stuck,
                         ring=io.ring, newest=io.newest, pointer=io.pointer,
                         drive_angle_rad=drive[:, 0].copy(), ramp_s=drive[:, 1].copy())
    return io.rec, io.acc, io.status, final
