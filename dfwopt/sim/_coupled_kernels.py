"""Compiled (numba) model of the FEM string with flywheel rotors on their magnetic bearings inside
it, for the time-stepping core; see :mod:`dfwopt.sim.coupled` for the model and the coupling.

The FEM part is :mod:`dfwopt.sim._fem_kernels` unchanged: this model's per-run tuple carries the
FEM's own (``fem``), and its right-hand side and hooks are called on that. Every rotor module
takes ``msub`` exact loop steps (:func:`dfwopt.sim._rotor_kernels.loop_step`) per FEM step,
with the collar's displacement at its stations (rows of the reduced coordinates, interpolated
inside an element by its shape functions) a first-order hold over the step:

* forces on (two-way): at the step's start, after RK4's first stage (the core's
  ``before_step``), on the collar's motion predicted to second order from that stage
  (``u + h v + h^2 a / 2``); the mean bearing force of those sub-steps then acts on the collar
  through the whole step (the first stage corrected for it). The rotor sees the collar's
  motion to O(h^3) per step and the collar feels the rotor's force over the same step;
* forces off (one way): after the step (``after_step``), on the collar's motion between the
  step's ends as it was: the rotor on a prescribed base motion, exactly.

Per module ``q`` the state after the FEM's ``2 (rA + rL)`` coordinates holds (offsets in
``NB + n``): the loop state (``n``, its radial subsystem's ``nrad`` states first), then :data:`B_F` the mean force on the collar (5), the
station displacement at the last step's end :data:`B_U` (5, one way), and the running peaks of the
relative displacement :data:`B_PREL` (5), of the orbit radius at A and B :data:`B_PORB` (2),
the current, the amplifier voltage and its demand (5 each), the saturated sub-steps
:data:`B_NSAT` and the touchdown time :data:`B_TTD` (-1: none). RK4 leaves them as they
are (their derivatives are zero).

A rotor whose relative displacement passes ``stop_at`` has touched down: it is on its catcher
bearings (what happens there is :mod:`dfwopt.sim.drop`'s), so it leaves the loop: its state and
peaks stay as they were at the touchdown and it exerts no more bearing force on the collar,
which runs on.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, prange

from dfwopt.sim import _core
from dfwopt.sim import _fem_kernels as FK
from dfwopt.sim import _rotor_kernels as RK
from dfwopt.sim._core import STATUS_BLOWUP, STATUS_OK

# --- offsets in a module's state block after its loop state (n) ----------------------------
B_F, B_U, B_PREL, B_PORB, B_PI, B_PVPA, B_PVDEM, B_NSAT, B_TTD, NB = (
    0, 5, 10, 15, 17, 22, 27, 32, 33, 34)
#: recorded channels per module after the FEM's: relative displacement (5), coil current (5)
NREC_MODULE = 10
#: share of the amplifier's voltage or current limit above which a loop takes its fine steps
NEAR = 0.5

_ROTOR = ("Phi G0 G1 Gn Gd Yr Yi Cvpa Dvpa Cy Cf Dfu nscale spin vsat isat icur sx sy sz msx "
          "msy msz seed scratch nmod nrad nloop msub refine cforce stop_at nsf")
#: the batch: the FEM's (``fem``, a :data:`dfwopt.sim._fem_kernels.Batch`) and the rotors'
#: (``rot``, a :data:`Rotors`): the modules' loops per run ``(P, M, ...)``, their station rows
#: ``sx, sy (M, 2, rL)`` (x, y at A and B) and ``sz (M, rA)`` (u_z) with their images through
#: M^-1 (``msx``, ``msy``, ``msz``: the accelerations of unit forces there), per-run noise seeds
#: and scratch (50 + n), and the scalars
Rotors = namedtuple("Rotors", _ROTOR)
Batch = namedtuple("Batch", "fem rot")
#: one run: the FEM's own run tuple (``fem``: its hooks and right-hand side are the ones
#: compiled for :mod:`dfwopt.sim._fem_kernels`, not a second copy), the modules' arrays, and the
#: core's ``n_blades`` and ``t_judge``
Run = namedtuple("Run", ("fem",) + tuple(_ROTOR.split()) + ("n_blades", "t_judge"))


@njit(cache=True, error_model="numpy")
def _select(batch, p):
    b = batch.rot
    f = FK._select(batch.fem, p)
    return Run(f, b.Phi[p], b.G0[p], b.G1[p], b.Gn[p], b.Gd[p], b.Yr[p], b.Yi[p], b.Cvpa[p],
               b.Dvpa[p], b.Cy[p], b.Cf[p], b.Dfu[p], b.nscale[p], b.spin[p], b.vsat[p],
               b.isat[p], b.icur, b.sx, b.sy, b.sz, b.msx, b.msy, b.msz, b.seed[p],
               b.scratch[p], b.nmod, b.nrad, b.nloop,
               b.msub, b.refine, b.cforce, b.stop_at, b.nsf, f.n_blades, f.t_judge)


@njit(cache=True, error_model="numpy")
def stations(mr, s, q, u, off_a, off_l):
    """The collar's ``[xA, yA, xB, yB, z]`` at module ``q``'s stations (5,) from the reduced
    coordinates in ``s`` at ``off_a`` (axial-torsional) and ``off_l`` (lateral): the state's
    displacements (``0``, ``2 rA``), its velocities (``rA``, ``2 rA + rL``) or, from a
    derivative, its velocities and accelerations."""
    f = mr.fem
    for b in range(2):
        if f.rL > 0:
            u[2 * b] = FK._dot(mr.sx[q, b], s, off_l, f.rL)
            u[2 * b + 1] = FK._dot(mr.sy[q, b], s, off_l, f.rL)
        else:
            u[2 * b] = 0.0
            u[2 * b + 1] = 0.0
    u[4] = FK._dot(mr.sz[q], s, off_a, f.rA)


@njit(cache=True, inline="always", error_model="numpy")
def _apply(mr, q, F, ds):
    """``ds`` += the accelerations of the collar under the forces ``F`` (5,) at
    module ``q``'s stations (the transposed station rows through M^-1)."""
    f = mr.fem
    rA, rL = f.rA, f.rL
    if rL > 0:
        for b in range(2):
            FK._axpy2(F[2 * b], mr.msx[q, b], F[2 * b + 1], mr.msy[q, b], ds,
                      2 * rA + rL, rL)
    FK._axpy2(F[4], mr.msz[q], 0.0, mr.msz[q], ds, rA, rA)


@njit(cache=True, error_model="numpy", fastmath={"reassoc", "contract", "nsz"})
def _rhs(mr, t, s, ds, stuck, jptr, k_new, Hx, Hv, Hp, Hw, dt, out):
    """The FEM string's derivative (:func:`dfwopt.sim._fem_kernels._rhs`), plus the modules'
    mean bearing forces over the step at their stations."""
    FK._rhs(mr.fem, t, s, ds, stuck, jptr, k_new, Hx, Hv, Hp, Hw, dt, out)
    if mr.cforce == 0.0:
        return
    blk = mr.nloop + NB
    for q in range(mr.nmod):
        o = mr.nsf + q * blk + mr.nloop + B_F
        _apply(mr, q, s[o:o + 5], ds)


@njit(cache=True, error_model="numpy")
def _rhs_hook(mr, t, s, ds, stuck, jptr, k_new, Hx, Hv, Hp, Hw, dt, out):
    _rhs(mr, t, s, ds, stuck, jptr, k_new, Hx, Hv, Hp, Hw, dt, out)


@njit(cache=True, inline="always", error_model="numpy")
def _near_limit(x, Cv, icur, v_sat, i_sat):
    """Whether an axis's amplifier demand or coil current is above :data:`NEAR` of its limit
    (then the loop takes its fine steps: saturation is held per step)."""
    n = x.shape[0]
    for j in range(5):
        if abs(x[icur[j]]) > NEAR * i_sat:
            return True
        v = 0.0
        row = Cv[j]
        for k in range(n):
            v += row[k] * x[k]
        if abs(v) > NEAR * v_sat:
            return True
    return False


@njit(cache=True, error_model="numpy", fastmath={"reassoc", "contract", "nsz"})
def _module_step(mr, q, t, h, s, u0, u1):
    """Module ``q``'s exact loop steps from ``t`` by ``h`` with the collar's station motion
    linear from ``u0`` to ``u1`` (5,) (module docstring): ``msub`` steps, each of them as
    ``refine`` fine steps while the amplifier is near its limits. Updates its state, peaks and
    the mean force on the collar ``B_F`` in ``s``. Returns a status."""
    n = mr.nloop
    blk = n + NB
    m = mr.msub
    hr = h / m
    w = mr.scratch
    ua = w[20:25]
    ub = w[25:30]
    nz = w[30:35]
    d = w[35:40]
    yr = w[40:45]
    fsum = w[45:50]
    xn = w[50:50 + n]
    k0 = int(round(t / h)) * m
    o = mr.nsf + q * blk
    x = s[o:o + n]
    b = s[o + n:o + blk]
    if b[B_TTD] >= 0.0:  # on its catcher bearings: out of the loop (module docstring)
        return STATUS_OK
    for j in range(5):
        fsum[j] = 0.0
    landed = False
    Cy, Cf, Dfu, Cv, Dv = mr.Cy[q], mr.Cf[q], mr.Dfu[q], mr.Cvpa[q], mr.Dvpa[q]
    icur = mr.icur[q]
    vsat, isat = mr.vsat[q], mr.isat[q]
    for i in range(m):
        lev = 1 if (mr.refine > 1 and _near_limit(x, Cv, icur, vsat, isat)) else 0
        nf = mr.refine if lev == 1 else 1
        Phi, G0, G1, Gn, Gd = (mr.Phi[q, lev], mr.G0[q, lev], mr.G1[q, lev], mr.Gn[q, lev],
                               mr.Gd[q, lev])
        sc = mr.nscale[q, lev]
        noisy = sc[0] != 0.0 or sc[4] != 0.0
        wt = 1.0 / nf
        for jf in range(nf):
            tf = i + jf * wt  # position in coarse steps
            a0 = tf / m
            a1 = (tf + wt) / m
            for j in range(5):
                ua[j] = u0[j] + a0 * (u1[j] - u0[j])
                ub[j] = u0[j] + a1 * (u1[j] - u0[j])
                nz[j] = 0.0
            if noisy:
                key = (np.uint64(mr.seed) * np.uint64(0x100000001B3)
                       + np.uint64(q) * np.uint64(0x9E3779B1)
                       + np.uint64((k0 + i) * mr.refine + jf) * np.uint64(2) + np.uint64(lev))
                RK.gauss5(key, nz)
                for j in range(5):
                    nz[j] *= sc[j]
            if RK.amplifier(x, nz, Cv, Dv, icur, vsat, isat, d, b[B_PI:B_PI + 5],
                            b[B_PVPA:B_PVPA + 5], b[B_PVDEM:B_PVDEM + 5]):
                b[B_NSAT] += wt
            RK.relative_displacement(x, ua, Cy, yr)
            big = False
            for j in range(5):
                v = abs(yr[j])
                if v > b[B_PREL + j]:
                    b[B_PREL + j] = v
                if not (v < mr.stop_at):
                    big = True
                f = Dfu[j, 0] * ua[0] + Dfu[j, 1] * ua[1] + Dfu[j, 2] * ua[2] + \
                    Dfu[j, 3] * ua[3] + Dfu[j, 4] * ua[4]
                row = Cf[j]
                for k in range(n):
                    f += row[k] * x[k]
                fsum[j] += wt * f
            for bb in range(2):
                r = math.sqrt(yr[2 * bb] ** 2 + yr[2 * bb + 1] ** 2)
                if r > b[B_PORB + bb]:
                    b[B_PORB + bb] = r
            if big:
                b[B_TTD] = t + tf * hr
                landed = True
                break
            RK.loop_step(Phi, G0, G1, Gn, Gd, mr.Yr[q, lev], mr.Yi[q, lev],
                         mr.spin[q] * (t + tf * hr), x, xn, ua, ub, nz, d, icur, isat,
                         mr.nrad)
        if landed:
            break
    for j in range(5):
        b[B_F + j] = 0.0 if landed else -fsum[j] / m  # the reaction on the collar
    for k in range(n):
        if not math.isfinite(x[k]):
            return STATUS_BLOWUP
    return STATUS_OK


@njit(cache=True, error_model="numpy")
def _before_step(mr, t, h, s, ds, out):
    """Forces on: every module steps over the coming FEM step first, on the collar's motion
    predicted to second order from the step's start (``u + h v + h^2 a / 2``, ``a`` from the
    first RK4 stage ``ds``); its mean force then acts through the step, and the first stage
    is corrected for it (module docstring)."""
    if mr.cforce == 0.0 or mr.nmod == 0:
        return STATUS_OK
    f = mr.fem
    rA, rL = f.rA, f.rL
    w = mr.scratch
    u0 = w[0:5]
    u1 = w[5:10]
    acc = w[10:15]
    df = w[15:20]
    blk = mr.nloop + NB
    for q in range(mr.nmod):
        stations(mr, s, q, u0, 0, 2 * rA)
        stations(mr, s, q, u1, rA, 2 * rA + rL)        # velocity
        stations(mr, ds, q, acc, rA, 2 * rA + rL)      # acceleration
        for j in range(5):
            u1[j] = u0[j] + h * u1[j] + 0.5 * h * h * acc[j]
        o = mr.nsf + q * blk + mr.nloop + B_F
        for j in range(5):
            df[j] = s[o + j]
        st = _module_step(mr, q, t, h, s, u0, u1)
        if st != STATUS_OK:
            return st
        for j in range(5):
            df[j] = s[o + j] - df[j]
        _apply(mr, q, df, ds)
    return STATUS_OK


@njit(cache=True, error_model="numpy")
def _after_step(mr, t, h, s, out):
    """Forces off: every module steps over the FEM step just taken, on the collar's motion
    linear between its ends (one way, exact)."""
    if mr.cforce != 0.0 or mr.nmod == 0:
        return STATUS_OK
    f = mr.fem
    w = mr.scratch
    u1 = w[5:10]
    blk = mr.nloop + NB
    for q in range(mr.nmod):
        stations(mr, s, q, u1, 0, 2 * f.rA)
        o = mr.nsf + q * blk + mr.nloop
        st = _module_step(mr, q, t, h, s, s[o + B_U:o + B_U + 5], u1)
        for j in range(5):
            s[o + B_U + j] = u1[j]
        if st != STATUS_OK:
            return st
    return STATUS_OK


@njit(cache=True, error_model="numpy")
def _record(mr, rec, ir, t, s, ds, out, phi, w):
    FK._record(mr.fem, rec, ir, t, s, ds, out, phi, w)
    c0 = FK.NREC0 + 3 * mr.fem.rec_nodes.shape[0]
    n = mr.nloop
    blk = n + NB
    u = mr.scratch[0:5]
    for q in range(mr.nmod):
        o = mr.nsf + q * blk
        x = s[o:o + n]
        stations(mr, s, q, u, 0, 2 * mr.fem.rA)
        for j in range(5):
            v = -u[j]
            row = mr.Cy[q, j]
            for k in range(n):
                v += row[k] * x[k]
            rec[c0 + NREC_MODULE * q + j, ir] = v
            rec[c0 + NREC_MODULE * q + 5 + j, ir] = x[mr.icur[q, j]]


# the FEM's hooks on the FEM's own run tuple (calls of their compiled, cached code)
@njit(cache=True, error_model="numpy")
def _bit_motion(mr, t, s, stuck):
    return FK._bit_motion(mr.fem, t, s, stuck)


@njit(cache=True, error_model="numpy")
def _window_motion(mr, s):
    return FK._window_motion(mr.fem, s)


@njit(cache=True, error_model="numpy")
def _extra_window(mr, acc, first, k, k_half, s, out):
    FK._extra_window(mr.fem, acc, first, k, k_half, s, out)


@njit(cache=True, error_model="numpy")
def _stop_bit(mr, t, s):
    FK._stop_bit(mr.fem, t, s)


@njit(cache=True, error_model="numpy")
def _set_bit_angle(mr, t, s, phi):
    FK._set_bit_angle(mr.fem, t, s, phi)


@njit(cache=True, error_model="numpy")
def _limit_status(mr, s, out):
    return FK._limit_status(mr.fem, s, out)


_core.bind(Batch, select=_select)
_core.bind(Run, rhs=_rhs_hook, bit_motion=_bit_motion, window_motion=_window_motion,
           extra_window=_extra_window, record=_record, stop_bit=_stop_bit,
           set_bit_angle=_set_bit_angle, limit_status=_limit_status, after_step=_after_step,
           before_step=_before_step)


@njit(cache=True, error_model="numpy")
def integrate(batch, io, g):
    """The core over the runs of ``batch`` in parallel threads
    (:func:`dfwopt.sim._core.run_one`)."""
    _runs(batch.fem, batch.rot, io, g)  # a parallel loop's tuples must be its arguments


@njit(cache=True, parallel=True, error_model="numpy")
def _runs(fem, rot, io, g):
    for p in prange(io.state.shape[0]):
        _core.run_one(Batch(fem, rot), p, io, g)


def simulate_batch(par, state0, stuck0, dt, grid_steps, L, shared, ca, hook, rotor, *,
                   hist0=None, start=None, keep_state=True):
    """Integrate P runs (:func:`dfwopt.sim._fem_kernels.simulate_batch` with the modules'
    arrays ``rotor``, by the names of :data:`Batch` after the FEM's). Returns (rec, acc,
    status, RunState or None)."""
    fem = FK.Batch(par=par, ca=ca, hook=hook, **shared)
    batch = Batch(fem=fem, rot=Rotors(**rotor))
    M = int(rotor["nmod"])
    return _core.integrate(integrate, batch, par.shape[0], state0, stuck0, grid_steps, dt,
                           nout=FK.O_FN + fem.zrow.shape[0], nacc=_core.NACC + FK.NX,
                           nch=FK.NREC0 + 3 * fem.rec_nodes.shape[0] + NREC_MODULE * M,
                           L=L, hist0=hist0, start=start, keep_state=keep_state,
                           drive=par[:, [FK.P_TH0, FK.P_RAMP]])
