"""Compiled (numba) step of one saturated 5-axis levitation loop, written once for the two
simulators that step it: the loop on a prescribed BHA motion (:mod:`dfwopt.sim.levitation`) and
the rotors inside the FEM BHA (:mod:`dfwopt.sim.coupled`).

The loop of :func:`dfwopt.models.rotor.loop.closed_loop` is linear except for the amplifier. Its
exact discretisation over a step ``h`` (:func:`dfwopt.sim.levitation.discretise`)::

    x+ = Phi x + G0 u_k + G1 u_k+1 + Gn n_k + Gd d_k + Re(Y e^{j phi_k})

first-order hold on the stator displacement ``u`` (exact for piecewise-linear motion), zero-order
hold on the sensor noise ``n`` and the amplifier's voltage deficiency ``d = sat(v) - v`` (zero
in the linear range, where the step is exact), and the mass unbalance exactly: its steady whirl
``Re(X e^{j Omega t})`` solves the loop, so it adds ``Re((e^{j Omega h} I - Phi) X e^{j phi_k})``
per step (``phi_k`` the unbalance phase at the step's start). The coil currents are then held
at ``+-I_sat`` (the amplifier's current limit).

Plain arrays in and out, no state of their own.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["amplifier", "loop_step", "relative_displacement", "gauss5"]


@njit(cache=True, inline="always", error_model="numpy")
def amplifier(x, noise, Cvpa, Dvpa_n, icur, v_sat, i_sat, d, peak_i, peak_vpa, peak_vdem):
    """The amplifier at the step's start: deficiency ``d`` (5,) of the saturated voltage,
    running peaks of the currents, voltages and voltage demands (updated in place). Returns
    whether an axis saturates (voltage demand above ``v_sat`` or current at ``i_sat``)."""
    n = x.shape[0]
    saturated = False
    for j in range(5):
        v = Dvpa_n[j] * noise[j]
        row = Cvpa[j]
        for m in range(n):
            v += row[m] * x[m]
        vs = min(max(v, -v_sat), v_sat)
        d[j] = vs - v
        cur = abs(x[icur[j]])
        if abs(v) > v_sat or cur >= i_sat:
            saturated = True
        if abs(v) > peak_vdem[j]:
            peak_vdem[j] = abs(v)
        if abs(vs) > peak_vpa[j]:
            peak_vpa[j] = abs(vs)
        if cur > peak_i[j]:
            peak_i[j] = cur
    return saturated


@njit(cache=True, inline="always", error_model="numpy")
def relative_displacement(x, u, Cy, yr):
    """``y_rel = C_y x - u`` (5,) at the actuators, into ``yr``."""
    n = x.shape[0]
    for j in range(5):
        s = -u[j]
        row = Cy[j]
        for m in range(n):
            s += row[m] * x[m]
        yr[j] = s


@njit(cache=True, inline="always", error_model="numpy")
def loop_step(Phi, G0, G1, Gn, Gd, Yr, Yi, phase, x, xn, u0, u1, noise, d, icur, i_sat,
              nr=-1):
    """One exact step (module docstring) from ``x`` into ``xn``, then ``x = xn`` with the coil
    currents clipped at ``+-i_sat``. ``u0``, ``u1`` (5,) the stator displacement at the step's
    ends; ``phase`` the unbalance phase at its start [rad]. ``nr`` >= 0: the state is ordered
    radial subsystem first (``nr`` states), then axial, which the loop leaves uncoupled, so
    ``Phi`` is block-diagonal and only its blocks are multiplied."""
    n = x.shape[0]
    c = math.cos(phase)
    s_ = math.sin(phase)
    split = nr if nr >= 0 else n
    for m in range(n):
        acc = Yr[m] * c - Yi[m] * s_
        row = Phi[m]
        k0, k1 = (0, split) if m < split else (split, n)
        for k in range(k0, k1):
            acc += row[k] * x[k]
        g0 = G0[m]
        g1 = G1[m]
        gn = Gn[m]
        gd = Gd[m]
        for j in range(5):
            acc += g0[j] * u0[j] + g1[j] * u1[j] + gn[j] * noise[j] + gd[j] * d[j]
        xn[m] = acc
    for j in range(5):
        ic = icur[j]
        xn[ic] = min(max(xn[ic], -i_sat), i_sat)
    for m in range(n):
        x[m] = xn[m]


@njit(cache=True, inline="always", error_model="numpy")
def _splitmix(z):
    z = (z + np.uint64(0x9E3779B97F4A7C15))
    r = z
    r = (r ^ (r >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    r = (r ^ (r >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z, r ^ (r >> np.uint64(31))


@njit(cache=True, inline="always", error_model="numpy")
def gauss5(key, out):
    """Five independent standard normal samples into ``out``, a pure function of the 64-bit
    ``key`` (splitmix64 and Box-Muller): noise that does not depend on the thread a run is on
    or on the order of the runs."""
    z = np.uint64(key)
    for j in range(0, 6, 2):
        z, a = _splitmix(z)
        z, b = _splitmix(z)
        u1 = (float(a >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)
        u2 = float(b >> np.uint64(11)) * (1.0 / 9007199254740992.0)
        r = math.sqrt(-2.0 * math.log(u1))
        out[j] = r * math.cos(2.0 * math.pi * u2)
        if j + 1 < 5:
            out[j + 1] = r * math.sin(2.0 * math.pi * u2)
