"""Bifurcation analysis of bit-bounce: periodic orbits of the nonlinear lumped drilling model,
continued through their folds, the Hopf points of its steady drilling state and their
criticality, the bistable band, and the global criterion (seed sec 6.2, item h;
docs/theory/bifurcation.md).

The drilling model (:mod:`dfwopt.sim.lumped`: seed eqs 3.1-3.32, a PDC bit with its
state-dependent blade delay, the bit leaving the bottom and sticking, torsion, optionally a PPMD)
is a delay equation whose state is its current state and the bit's past: the history ring of the
simulator (surface level, its rate, bit angle and speed). :class:`BitBounceFlow` turns one
batched call of the simulator into the flow map that :mod:`dfwopt.analysis.bifurcation` shoots
on; everything non-smooth stays inside the simulator.

The state (:class:`BitBounceFlow`)
----------------------------------
The model is invariant under a shift of every axial position (the rock is uniform) and under a
common shift of every angle with the top drive's. A bit-bounce orbit drills on: after a period
the positions have advanced by the ROP times the period and the angles by w_d T. The state is
therefore taken relative to the bit: ``u`` holds, each divided by its scale,

* the positions of the sprung masses minus the bit's (the PPMD's ``x_f - x``),
* the velocities (collar, PPMD),
* the angles minus the top drive's, ``phi - theta_d(t)`` (the drill pipe's wind-up, negative),
* the speeds,
* the history at ``theta_j = -j h`` (j = 1..m, ``h`` the step at the reference period): the
  surface level minus the bit's position now, its rate, the bit angle minus its angle now and
  the bit speed.

Scales: positions by the steady depth of cut per blade d_0/n, velocities by (d_0/n) sqrt(k_c/m),
angles by the blade pitch 2 pi/n, speeds by w_d, all at the reference point, so that the state
is of order one and the Newton tolerance (1e-7 by default) is a relative one.

The flow map runs each orbit in ``K`` RK4 steps of its own period, ``dt = T / K`` (the
simulator's per-run step): the map is smooth in T. The history enters and leaves the simulator's
ring by cubic Hermite interpolation in time (levels with their rates; rates linearly), so the
discretised state does not depend on the step. A blade meets the surface one pitch back in
angle, at most ``history_s`` ago: the flow returns NaN for an input whose bit turned less than a
blade pitch over the history (the bit nearly stuck: make ``history_s`` longer).

Hopf points (:func:`hopf_points`)
---------------------------------
The steady state loses stability where a root of the linearised model crosses the imaginary
axis: :func:`dfwopt.models.lumped.linear.pdc_model` with the state-dependent delay linearised and
the Stribeck friction's slope (the exact linearisation of the simulated model), its spectral
abscissa by :mod:`dfwopt.numerics.dde`, the crossing speed by Brent's method on the abscissa, the
crossing root refined by Newton on the characteristic matrix (eq 4.2) and its null vector
(the eigenvector) from its SVD. The seed's axial model (constant delay, no torsion, sec 4)
gives its own onset; the two differ by the delay's state dependence (0.2 rpm at 134.4 MN/m).

Branches (:func:`bounce_branch`)
--------------------------------
From the Hopf point (the eigenvector sampled in the state's layout, the period 2 pi/omega) the
small orbits are followed by pseudo-arclength continuation in the top-drive speed (or another
scalar: :data:`PARAMETERS`) through the fold of cycles onto the large bounce branch. Each orbit
is tagged ``off_bottom`` (the depth of cut reaches zero somewhere on it: the bit leaves the
bottom) and ``sticks`` (the bit speed reaches zero); a change of tag is a grazing event. The
amplitude is the collar's axial velocity, half peak to peak over one period of a recorded run.

Beside the branches: the brute-force sweeps (:func:`sweep`), the bistable band
(:func:`bistability`), the unstable cycle as the basin boundary (:func:`boundary_cycle`), the
global criterion (:func:`lightest_globally_stable_mass`), and the roller cone's forced bounce
(:func:`forced_response`: its state is the bit against the mean surface and its angle's lobe
phase, without history; the orbit's period is that of the lobes).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np
from scipy.optimize import brentq

from dfwopt.analysis import bifurcation as bf
from dfwopt.analysis.onset import linear_onset_rpm
from dfwopt.core.units import rad_s_to_rpm, rpm_to_rad_s
from dfwopt.models.bits import PDCBit, RollerConeBit
from dfwopt.models.lumped import linear
from dfwopt.models.lumped.params import BHA, PPMD
from dfwopt.numerics import dde
from dfwopt.sim import lumped
from dfwopt.sim._core import H_PHI, H_V, H_W, H_X, RunState
from dfwopt.sim import _lumped_kernels as K

__all__ = ["PARAMETERS", "BitBounceFlow", "HopfPoint", "hopf_points",
           "BounceBranch", "bounce_branch", "Bistability", "bistability", "continue_in",
           "Sweep", "sweep", "GlobalMass", "lightest_globally_stable_mass", "BoundaryCycle",
           "boundary_cycle", "LABELS", "forced_response"]

#: Scalars a branch can be continued in: the top-drive speed [rev/min], the formation
#: stiffness [N/m], the static load W_0 [N], the PPMD's mass [kg] (its natural frequency and
#: damping ratio held) and its natural frequency [rad/s] (mass and damping ratio held).
PARAMETERS = ("speed_rpm", "formation_stiffness_n_per_m", "static_load_n", "ppmd_mass_kg",
              "ppmd_natural_frequency_rad_s")


def _hermite(y0, d0, y1, d1, h, s):
    """Cubic Hermite from (y0, d0) at s = 0 to (y1, d1) at s = 1 over a time ``h``."""
    s2 = s * s
    s3 = s2 * s
    return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * d0
            + (-2 * s3 + 3 * s2) * y1 + (s3 - s2) * h * d1)


@dataclass(frozen=True)
class _Case:
    """The model arguments of a batch of rows."""

    bha: BHA
    speed: np.ndarray
    kc: np.ndarray
    ppmd: list


class BitBounceFlow:
    """The batched flow map of the lumped PDC drilling model for periodic-orbit shooting.

    Parameters
    ----------
    bha : BHA
        The collar (seed Table 5.1).
    bit : PDCBit
        The PDC bit (Table 5.1).
    speed_rpm : float
        Top-drive speed [rev/min] (the reference point; the parameter when
        ``parameter="speed_rpm"``).
    formation_stiffness_n_per_m : float
        k_c [N/m].
    ppmd : PPMD, optional
        A passive proof-mass damper (axial; torsional ring optional).
    parameter : str
        The scalar p of the flow's third argument (:data:`PARAMETERS`).
    period_s : float
        The reference period [s] (the Hopf period 2 pi/omega): the history step is
        ``period_s / steps``.
    steps : int, optional
        RK4 steps per period (default: the step nearest 1 ms; the bounce's end moves by about
        2 rpm between 2 and 1 ms, and by under 1 rpm from 1 to 0.5 ms:
        docs/theory/bifurcation.md).
    history_step_s : float
        History samples every whole number of steps nearest this [s] (cubic Hermite between
        them: at 4 ms and a 0.1 s period, about 1e-5 of the amplitude).
    history_s : float, optional
        History length [s] (default 2.5 blade delays 2 pi/(n w_d) at the reference speed).
    surface : str
        The simulator's PDC surface rule (``"trajectory"``, the seed's eq 3.10).

    Attributes
    ----------
    N : int
        State size.
    names : tuple of str
        Name of each state component (history components ``"hx[j]"`` etc.).
    scale : (N,) ndarray
        Physical value of one unit of each component (m, m/s, rad, rad/s).
    """

    def __init__(self, bha: BHA, bit: PDCBit, *, speed_rpm: float,
                 formation_stiffness_n_per_m: float, ppmd: PPMD | None = None,
                 parameter: str = "speed_rpm", period_s: float, steps: int | None = None,
                 history_s: float | None = None, surface: str = "trajectory",
                 contact_band: float | None = 0.05, history_step_s: float = 4e-3):
        if not isinstance(bit, (PDCBit, RollerConeBit)):
            raise ValueError(f"bit: a PDCBit or a RollerConeBit, got {type(bit).__name__}")
        self.is_pdc = isinstance(bit, PDCBit)
        if parameter not in PARAMETERS:
            raise ValueError(f"parameter: must be one of {PARAMETERS}, got {parameter!r}")
        if parameter.startswith("ppmd_") and ppmd is None:
            raise ValueError(f"parameter: {parameter!r} needs a PPMD")
        if not (period_s > 0 and math.isfinite(period_s)):
            raise ValueError(f"period_s: must be a positive period [s], got {period_s!r}")
        # the steady state at the reference point (the contact band, below the steady depth
        # of cut, does not change it): the band's and the scales' reference
        ss = lumped.steady_state(bha, bit, rpm_to_rad_s(float(speed_rpm)),
                                 float(formation_stiffness_n_per_m))
        d_rev = ss["depth_of_cut_m"]
        if not self.is_pdc:
            contact_band = None
        if contact_band is not None:
            if not 0 <= contact_band < 1:
                raise ValueError(f"contact_band: a fraction of the steady depth of cut in "
                                 f"[0, 1), got {contact_band!r}")
            bit = replace(bit, contact_band=float(contact_band) * d_rev)
        self.contact_band_m = float(bit.contact_band) if self.is_pdc else 0.0
        self.bha, self.bit, self.ppmd, self.surface = bha, bit, ppmd, surface
        self.parameter = parameter
        self.speed_rpm = float(speed_rpm)
        self.k_c = float(formation_stiffness_n_per_m)
        self.period_s = float(period_s)
        # the angle that repeats the bit-rock law: a blade pitch (PDC) or a surface lobe
        self.n_blades = int(bit.n_blades) if self.is_pdc else 1
        self.pitch = 2.0 * math.pi / (self.n_blades if self.is_pdc else bit.surface_lobes)
        w_ref = rpm_to_rad_s(self.speed_rpm)
        self.steps = int(steps) if steps else max(16, int(round(self.period_s / 1e-3)))
        self.h = self.period_s / self.steps
        if not (history_step_s > 0 and math.isfinite(history_step_s)):
            raise ValueError(f"history_step_s: a positive time [s], got {history_step_s!r}")
        self.dh = max(1, int(round(history_step_s / self.h))) * self.h
        if history_s is None:
            history_s = 2.5 * self.pitch / w_ref
        # the roller cone's law has no delay: its state carries no history
        self.m = int(math.ceil(history_s / self.dh)) if self.is_pdc else 0
        self.history_s = self.m * self.dh
        has_f = ppmd is not None
        has_ft = has_f and (ppmd.torsional_stiffness > 0 or ppmd.torsional_damping > 0)
        self.has_ppmd, self.has_ring = has_f, has_ft
        # kernel state entries: (kernel index, kind) with kind position/velocity/angle/speed
        kernel = [(K.S_V, "velocity", "v")]
        if not self.is_pdc:  # the bit against the mean surface (advancing at the ROP), and
            # the bit angle's phase within a surface lobe (the wavy surface's phase)
            kernel = [(K.S_X, "mean_surface", "xb_mean"), (K.S_PHI, "lobe", "lobe")] + kernel
        if has_f:
            kernel += [(K.S_XF, "position", "xf_rel"), (K.S_VF, "velocity", "vf")]
        kernel += [(K.S_PHI, "angle", "phi_rel"), (K.S_W, "speed", "w")]
        if has_ft:
            kernel += [(K.S_PHIF, "angle", "phif_rel"), (K.S_WF, "speed", "wf")]
        self._kernel = kernel
        mass = bha.mass + (ppmd.mass if has_f else 0.0)
        if self.is_pdc:
            d_blade = ss["depth_of_cut_m"] / self.n_blades
            if not d_blade > 0:
                raise ValueError("bha.static_load: the bit does not drill at the reference "
                                 "point (W_0 below the wear-flat load)")
            unit = {"position": d_blade, "velocity": d_blade * math.sqrt(self.k_c / mass),
                    "angle": self.pitch, "speed": w_ref}
        else:
            x0 = (bit.surface_amplitude if bit.surface_amplitude > 0
                  else ss["static_penetration_m"])
            unit = {"position": x0, "velocity": x0 * bit.surface_lobes * w_ref,
                    "angle": self.pitch, "speed": w_ref}
        unit["mean_surface"], unit["lobe"] = unit["position"], unit["angle"]
        nk = len(kernel)
        self.n_kernel = nk
        m = self.m
        names = [nm for _, _, nm in kernel]
        scale = [unit[kd] for _, kd, _ in kernel]
        for row, kd in (("hx", "position"), ("hv", "velocity"), ("hp", "angle"),
                        ("hw", "speed")):
            names += [f"{row}[{j}]" for j in range(1, m + 1)]
            scale += [unit[kd]] * m
        self.names = tuple(names)
        self.scale = np.array(scale)
        self.N = len(names)
        self.unit = unit
        self._hist = {r: slice(nk + i * m, nk + (i + 1) * m) for i, r in
                      enumerate(("hx", "hv", "hp", "hw"))}
        self.index = {nm: i for i, nm in enumerate(names[:nk])}

    # ------------------------------------------------------------------------ the parameter
    def case(self, p) -> _Case:
        """The model arguments of rows at parameter values ``p`` (B,)."""
        p = np.atleast_1d(np.asarray(p, float))
        B = p.size
        speed = np.full(B, rpm_to_rad_s(self.speed_rpm))
        kc = np.full(B, self.k_c)
        ppmd = [self.ppmd] * B
        bha = self.bha
        par = self.parameter
        if par == "speed_rpm":
            speed = rpm_to_rad_s(p)
        elif par == "formation_stiffness_n_per_m":
            kc = p.copy()
        elif par == "static_load_n":
            if np.ptp(p) > 0:
                raise ValueError("static_load_n: one value per call (the BHA is shared)")
            bha = replace(self.bha, static_load=float(p[0]))
        elif par == "ppmd_mass_kg":
            f = self.ppmd
            wn = math.sqrt(f.stiffness / f.mass)
            zeta = f.damping / (2.0 * math.sqrt(f.stiffness * f.mass))
            ppmd = [replace(f, mass=float(mk), stiffness=float(mk * wn * wn),
                            damping=float(2.0 * zeta * wn * mk)) for mk in p]
        else:  # ppmd_natural_frequency_rad_s
            f = self.ppmd
            zeta = f.damping / (2.0 * math.sqrt(f.stiffness * f.mass))
            ppmd = [replace(f, stiffness=float(f.mass * wn * wn),
                            damping=float(2.0 * zeta * wn * f.mass)) for wn in p]
        return _Case(bha=bha, speed=speed, kc=kc, ppmd=ppmd)

    @property
    def p_reference(self) -> float:
        """The parameter's value at the reference point."""
        return {"speed_rpm": self.speed_rpm, "formation_stiffness_n_per_m": self.k_c,
                "static_load_n": self.bha.static_load,
                "ppmd_mass_kg": self.ppmd.mass if self.ppmd else math.nan,
                "ppmd_natural_frequency_rad_s": (math.sqrt(self.ppmd.stiffness / self.ppmd.mass)
                                                 if self.ppmd else math.nan)}[self.parameter]

    # ------------------------------------------------------------------------ states
    def equilibrium(self, p: float) -> np.ndarray:
        """The steady drilling state at parameter ``p`` (scaled)."""
        c = self.case([p])
        ss = lumped.steady_state(c.bha, self.bit, float(c.speed[0]), float(c.kc[0]))
        v0, w = ss["rop_m_per_s"], float(c.speed[0])
        u = np.zeros(self.N)
        ix = self.index
        u[ix["v"]] = v0
        if self.has_ppmd:
            u[ix["vf"]] = v0
        u[ix["phi_rel"]] = -ss["drive_lag_rad"]
        u[ix["w"]] = w
        if self.has_ring:
            u[ix["phif_rel"]] = -ss["drive_lag_rad"]
            u[ix["wf"]] = w
        th = -self.dh * np.arange(1, self.m + 1)
        u[self._hist["hx"]] = v0 * th
        u[self._hist["hv"]] = v0
        u[self._hist["hp"]] = w * th
        u[self._hist["hw"]] = w
        return u / self.scale

    def eigenfunction(self, q: np.ndarray, state_names: Sequence[str], omega: float
                      ) -> np.ndarray:
        """The critical eigenfunction ``exp(i omega theta) q`` of the linear model
        (:func:`dfwopt.models.lumped.linear.pdc_model` states ``x, x_dot[, x_f, x_f_dot], psi,
        psi_dot[, psi_f, psi_f_dot]``) in this state's layout (scaled, complex)."""
        qi = {nm: complex(q[i]) for i, nm in enumerate(state_names)}
        if "psi" not in qi:
            raise ValueError("q: the linear model must include torsion (psi, psi_dot)")
        z = np.zeros(self.N, complex)
        ix = self.index
        z[ix["v"]] = qi["x_dot"]
        z[ix["phi_rel"]] = qi["psi"]
        z[ix["w"]] = qi["psi_dot"]
        if self.has_ppmd:
            z[ix["xf_rel"]] = qi["x_f"] - qi["x"]
            z[ix["vf"]] = qi["x_f_dot"]
        if self.has_ring:
            if "psi_f" in qi:
                z[ix["phif_rel"]] = qi["psi_f"]
                z[ix["wf"]] = qi["psi_f_dot"]
            else:  # a ring without torsional spring rides with the collar
                z[ix["phif_rel"]] = qi["psi"]
                z[ix["wf"]] = qi["psi_dot"]
        e = np.exp(-1j * omega * self.dh * np.arange(1, self.m + 1))
        z[self._hist["hx"]] = qi["x"] * (e - 1.0)
        z[self._hist["hv"]] = qi["x_dot"] * e
        z[self._hist["hp"]] = qi["psi"] * (e - 1.0)
        z[self._hist["hw"]] = qi["psi_dot"] * e
        return z / self.scale

    def physical(self, u) -> np.ndarray:
        """``u`` in SI units (m, m/s, rad, rad/s)."""
        return np.asarray(u, float) * self.scale

    # ------------------------------------------------------------------------ the map
    def _start(self, X: np.ndarray, dt: np.ndarray, c: _Case, NS: int) -> RunState:
        """The simulator's state at t = 0 of rows ``X`` (physical), each in steps ``dt``."""
        B = X.shape[0]
        nk, m, h = self.n_kernel, self.m, self.dh
        L = (1 << int(math.ceil(math.log2(math.ceil(self.history_s / float(dt.min())) + 3)))
             if self.is_pdc else 4)
        state = np.zeros((B, NS))
        for i, (kidx, kind, nm) in enumerate(self._kernel):
            state[:, kidx] = X[:, i]
        if not self.is_pdc:   # the bit at its place against the mean surface; the PPMD by it
            if self.has_ppmd:
                state[:, K.S_XF] = X[:, self.index["xf_rel"]] + X[:, self.index["xb_mean"]]
            return self._linear_ring(state, X, dt, L)
        # the bit at x = 0 (positions relative to it), theta_d(0) = 0 (angles relative to it)
        if self.has_ppmd:
            state[:, K.S_XF] = X[:, self.index["xf_rel"]]
        phi0 = X[:, self.index["phi_rel"]]
        if self.has_ring:
            state[:, K.S_PHIF] = X[:, self.index["phif_rel"]]
        vb, wb = X[:, self.index["v"]], X[:, self.index["w"]]
        # history nodes j = 0..m at theta = -j h (node 0: the state now)
        lx = np.hstack([np.zeros((B, 1)), X[:, self._hist["hx"]]])
        rx = np.hstack([vb[:, None], X[:, self._hist["hv"]]])
        lp = np.hstack([np.zeros((B, 1)), X[:, self._hist["hp"]]])
        rp = np.hstack([np.maximum(wb, 0.0)[:, None], X[:, self._hist["hw"]]])
        # ring sample i (column L-1-i) at time -(i + 1) dt; those older than the history
        # (never read while it spans a blade pitch) continue it at its oldest rate
        n_in = min(L, int(math.ceil(self.history_s / float(dt.min()))) + 2)
        tau = (np.arange(n_in)[None, :] + 1.0) * dt[:, None]          # (B, n_in), > 0
        sj = tau / h
        j0 = np.minimum(np.floor(sj).astype(int), m - 1)
        f = sj - j0                                                   # > 1 beyond the last node
        rows = np.arange(B)[:, None]

        def interp(lev, rate):
            y_late, d_late = lev[rows, j0], rate[rows, j0]
            y_early, d_early = lev[rows, j0 + 1], rate[rows, j0 + 1]
            inside = f <= 1.0
            s = np.where(inside, 1.0 - f, 0.0)
            val = _hermite(y_early, d_early, y_late, d_late, h, s)
            r = np.where(inside, d_early + (d_late - d_early) * s, d_early)
            ext = y_early - d_early * (tau - (j0 + 1) * h)            # beyond: constant rate
            return np.where(inside, val, ext), r

        ring = np.empty((B, 4, L))
        hx, hv = interp(lx, rx)
        hp, hw = interp(lp, rp)
        if n_in < L:
            old = (np.arange(n_in, L)[None, :] + 1.0) * dt[:, None] - tau[:, -1:]
            hx = np.hstack([hx, hx[:, -1:] - hv[:, -1:] * old])
            hp = np.hstack([hp, hp[:, -1:] - np.maximum(hw[:, -1:], 0.0) * old])
            hv = np.hstack([hv, np.repeat(hv[:, -1:], L - n_in, 1)])
            hw = np.hstack([hw, np.repeat(hw[:, -1:], L - n_in, 1)])
        ring[:, H_X, ::-1] = hx
        ring[:, H_V, ::-1] = hv
        ring[:, H_PHI, ::-1] = hp + phi0[:, None]
        ring[:, H_W, ::-1] = np.maximum(hw, 0.0)
        state[:, K.S_PHI] = phi0
        return RunState(step=0, dt=dt.copy(), state=state, stuck=wb <= 0.0, ring=ring,
                        newest=np.full(B, L - 1, np.int64),
                        pointer=np.full(B, L - n_in, np.int64),
                        drive_angle_rad=np.zeros(B), ramp_s=np.zeros(B))

    def state_of(self, run: RunState) -> np.ndarray:
        """The scaled states (P, N) of a simulator state (:func:`dfwopt.sim.lumped.simulate`
        with ``return_state=True``, a steady start: no ramp) of this flow's model."""
        if np.any(np.asarray(run.ramp_s) > 0):
            raise ValueError("run: a start-up ramp's drive angle is not w_d t")
        w = self.case([self.p_reference]).speed[0]
        theta = run.drive_angle_rad + w * run.t
        rop = None if self.is_pdc else np.full(run.state.shape[0],
                                               self.bit.rop(self.bha.static_load, float(w)))
        lobe = None if self.is_pdc else np.zeros(run.state.shape[0])
        return self._read(run, theta, rop, lobe=lobe) / self.scale

    def _linear_ring(self, state, X, dt, L) -> RunState:
        """A roller-cone start: the bit at its lobe phase, the top drive at the wind-up of
        ``phi_rel`` behind it; the law reads no history, the ring only continues the bit's
        motion backwards at its present rates (the core's bookkeeping wants it monotone)."""
        B = X.shape[0]
        phi0 = X[:, self.index["lobe"]]
        state[:, K.S_PHI] = phi0
        th0 = phi0 - X[:, self.index["phi_rel"]]
        if self.has_ring:
            state[:, K.S_PHIF] = X[:, self.index["phif_rel"]] + th0
        vb = X[:, self.index["v"]]
        xb = state[:, K.S_X]
        wb = np.maximum(X[:, self.index["w"]], 0.0)
        tau = (np.arange(L)[None, :] + 1.0) * dt[:, None]
        ring = np.empty((B, 4, L))
        ring[:, H_X, ::-1] = xb[:, None] - vb[:, None] * tau
        ring[:, H_V, ::-1] = vb[:, None]
        ring[:, H_PHI, ::-1] = phi0[:, None] - wb[:, None] * tau
        ring[:, H_W, ::-1] = wb[:, None]
        return RunState(step=0, dt=dt.copy(), state=state, stuck=X[:, self.index["w"]] <= 0.0,
                        ring=ring, newest=np.full(B, L - 1, np.int64),
                        pointer=np.zeros(B, np.int64), drive_angle_rad=th0,
                        ramp_s=np.zeros(B))

    def forcing_period(self, p: float, k: int = 1) -> float:
        """The roller cone's forcing period at parameter ``p``: ``k`` surface lobes passed,
        2 pi k / (b w_d) [s] (on a periodic orbit the bit turns at the top drive's mean
        speed)."""
        if self.is_pdc:
            raise ValueError("forcing_period: a PDC bit's bounce is not forced")
        w = float(self.case([p]).speed[0])
        return 2.0 * math.pi * k / (self.bit.surface_lobes * w)

    def _read(self, end: RunState, theta: np.ndarray, rop=None, lobe=None) -> np.ndarray:
        """The physical state of the end of the runs, relative to the bit and to the top
        drive's angle ``theta`` (B,) [rad] then (roller cone: the bit's place against the mean
        surface, which advanced at ``rop`` (B,) [m/s] since t = 0, and its angle's phase
        within a lobe, continued from ``lobe`` (B,) [rad], the phase at the start)."""
        B = end.state.shape[0]
        t_end = np.broadcast_to(np.asarray(end.t, float), (B,))
        rop = np.zeros(B) if rop is None else rop
        s, ring = end.state, end.ring
        dt = np.broadcast_to(np.asarray(end.dt, float), (B,))
        L = ring.shape[2]
        X = np.empty((B, self.N))
        xb, phib = s[:, K.S_X], s[:, K.S_PHI]
        for i, (kidx, kind, nm) in enumerate(self._kernel):
            v = s[:, kidx]
            if kind == "position":
                v = v - xb
            elif kind == "angle":
                v = v - theta
            elif kind == "mean_surface":   # the surface's mean advanced at the ROP
                v = v - rop * t_end
            elif kind == "lobe":           # whole lobes removed: the one nearest the start's
                v = v - np.round((v - lobe) / self.pitch) * self.pitch
            X[:, i] = v
        if not self.is_pdc:
            return X
        # the ring in time order with the state now appended: E[:, :, L-1] = now,
        # E[:, :, L-1-r] = sample newest + 1 - r (r = 1..L-1)
        r = np.arange(L - 1, 0, -1)                                  # r for E[..., 0..L-2]
        cols = (end.newest[:, None] + 1 - r[None, :]) % L
        rows = np.arange(B)[:, None]
        E = np.empty((B, 4, L))
        for c in range(4):
            E[:, c, :L - 1] = ring[rows, c, cols]
        E[:, H_X, L - 1] = xb
        E[:, H_V, L - 1] = s[:, K.S_V]
        E[:, H_PHI, L - 1] = phib
        E[:, H_W, L - 1] = np.maximum(s[:, K.S_W], 0.0)
        e = (L - 1) - (self.dh * np.arange(1, self.m + 1))[None, :] / dt[:, None]  # (B, m)
        e0 = np.clip(np.floor(e).astype(int), 0, L - 2)
        sg = e - e0

        def interp(cl, cr):
            y0, d0 = E[rows, cl, e0], E[rows, cr, e0]
            y1, d1 = E[rows, cl, e0 + 1], E[rows, cr, e0 + 1]
            return _hermite(y0, d0, y1, d1, dt[:, None], sg), d0 + (d1 - d0) * sg

        hx, hv = interp(H_X, H_V)
        hp, hw = interp(H_PHI, H_W)
        X[:, self._hist["hx"]] = hx - xb[:, None]
        X[:, self._hist["hv"]] = hv
        X[:, self._hist["hp"]] = hp - phib[:, None]
        X[:, self._hist["hw"]] = hw
        return X

    def _groups(self, p: np.ndarray):
        """Row groups that one simulator call can take (the static load is per call)."""
        if self.parameter != "static_load_n":
            return [np.arange(p.size)]
        return [np.flatnonzero(p == v) for v in np.unique(p)]

    def __call__(self, U, T, p) -> np.ndarray:
        """Advance rows ``U`` (B, N) by ``T`` (B,) [s] at parameters ``p`` (B,)."""
        U = np.atleast_2d(np.asarray(U, float))
        B = U.shape[0]
        T = np.broadcast_to(np.asarray(T, float), (B,)).copy()
        p = np.broadcast_to(np.asarray(p, float), (B,)).copy()
        out = np.full((B, self.N), np.nan)
        for g in self._groups(p):
            out[g] = self._advance(U[g], T[g], p[g])
        return out

    def _advance(self, U, T, p) -> np.ndarray:
        B = U.shape[0]
        out = np.full((B, self.N), np.nan)
        X = U * self.scale
        # a time under half a step is outside the flow's range (a wild Newton iterate; the
        # history ring would need T / dt samples)
        ok = np.all(np.isfinite(X), axis=1) & np.isfinite(T) & (T >= 0.5 * self.h)
        # a blade meets the surface one pitch back: the history must span a pitch
        if self.is_pdc:
            ok &= -X[:, self._hist["hp"]][:, -1] >= self.pitch
        c = self.case(p)
        ok &= (c.speed > 0) & (c.kc > 0)
        if not ok.any():
            return out
        # a time within a factor 2 of the reference period runs in `steps` steps of its own
        # size (the map smooth in T); others (the phases an orbit is sampled at) in whole
        # steps nearest the reference step, one simulator call per count
        n = np.where((T > 0.5 * self.period_s) & (T < 2.0 * self.period_s), self.steps,
                     np.maximum(1, np.rint(T / self.h))).astype(int)
        for nk in np.unique(n[ok]):
            idx = np.flatnonzero(ok & (n == nk))
            Xi, Ti = X[idx], T[idx]
            ppmd = [c.ppmd[i] for i in idx] if self.has_ppmd else None
            start = self._start(Xi, Ti / nk, c, K.NS0)
            res, end = lumped.simulate_from_state(
                c.bha, self.bit, c.speed[idx], start, n_steps=int(nk),
                formation_stiffness=c.kc[idx], ppmd=ppmd, surface=self.surface, record=False)
            rop = None if self.is_pdc else np.array(
                [self.bit.rop(c.bha.static_load, float(w)) for w in c.speed[idx]])
            Y = self._read(end, end.drive_angle_rad + c.speed[idx] * Ti, rop,
                           lobe=None if self.is_pdc else Xi[:, self.index["lobe"]]
                           ) / self.scale
            Y[res.diverged] = np.nan
            out[idx] = Y
        return out

    # ------------------------------------------------------------------------ one orbit
    def trajectory(self, u, T: float, p: float, samples: int | None = None
                   ) -> lumped.SimResult:
        """One period of the orbit through ``u`` recorded (one run, in ``steps`` steps)."""
        X = np.asarray(u, float)[None] * self.scale
        c = self.case([p])
        dt = T / self.steps
        start = self._start(X, np.array([dt]), c, K.NS0)
        start = replace(start, dt=float(dt))
        res, _ = lumped.simulate_from_state(
            c.bha, self.bit, c.speed, start, n_steps=self.steps, formation_stiffness=c.kc,
            ppmd=c.ppmd if self.has_ppmd else None, surface=self.surface, record=True)
        return res

    def classify(self, u, T: float, p: float) -> dict:
        """Tags of the orbit through ``u``: ``off_bottom`` (the depth of cut reaches 0), and
        ``sticks`` (the bit speed reaches 0)."""
        r = self.trajectory(u, T, p)
        return {"off_bottom": bool(np.nanmin(r.depth_of_cut[0]) <= 0.0),
                "sticks": bool(np.nanmin(r.bit_speed[0]) <= 0.0)}


# ============================================================================ Hopf points
@dataclass(frozen=True, eq=False)
class HopfPoint:
    """A Hopf point of the steady drilling state in the top-drive speed.

    Attributes
    ----------
    speed_rpm : float
        The speed [rev/min] at which a pair of roots crosses the imaginary axis.
    omega : float
        The crossing frequency [rad/s] (the bifurcating orbit's period is 2 pi/omega).
    eigenvector : (n,) complex ndarray
        The null vector of the characteristic matrix at i omega (eq 4.2), unit norm.
    state_names : tuple of str
        Its components (:func:`dfwopt.models.lumped.linear.pdc_model`).
    unstable_below : bool
        The steady state is unstable just below the speed (abscissa > 0 there).
    abscissa_slope : float
        d(spectral abscissa)/d(speed) [1/s per rev/min] at the crossing.
    seed_axial_onset_rpm : float
        The onset of the seed's axial model (constant delay, sec 4) at the same point.
    """

    speed_rpm: float
    omega: float
    eigenvector: np.ndarray
    state_names: tuple
    unstable_below: bool
    abscissa_slope: float
    seed_axial_onset_rpm: float = math.nan


def _linear(bha, bit, speed_rad_s, ppmd):
    return linear.pdc_model(bha, bit, speed_rad_s, ppmd=ppmd, torsion=True,
                            linearise_delay=True, stribeck=True)


def hopf_points(bha: BHA, bit: PDCBit, formation_stiffness_n_per_m: float,
                speed_range_rpm: Sequence[float] = (40.0, 250.0), *,
                ppmd: PPMD | None = None, n_grid: int = 43, xtol_rpm: float = 1e-6,
                onset_only: bool = False) -> list[HopfPoint]:
    """Hopf points of the steady state of the lumped PDC model in the top-drive speed.

    The exact linearisation of the simulated model (module docstring); its spectral abscissa
    on ``n_grid`` speeds over ``speed_range_rpm``, each sign change refined by Brent's method
    to ``xtol_rpm``. Returned highest speed first: the first is the linear onset, above which
    the steady state is stable. ``onset_only`` brackets the onset alone, within 2 % of the
    onset of the linearisation without the Stribeck slope (one batched Chebyshev solve), and
    falls back to the grid when that bracket holds no crossing.
    """
    bit = bit.with_stiffness(formation_stiffness_n_per_m)
    lo, hi = map(float, speed_range_rpm)
    if not 0 < lo < hi:
        raise ValueError(f"speed_range_rpm: expected 0 < low < high, got {speed_range_rpm}")

    def alpha(rpm):
        return _linear(bha, bit, rpm_to_rad_s(rpm), ppmd).spectral_abscissa()

    grid = np.linspace(lo, hi, n_grid)
    if onset_only:  # bracket the onset of the Stribeck-free linearisation (one batched solve)
        s1 = _state_delay_onset(bha, bit, ppmd)
        if lo < s1 < hi:
            grid = np.array([max(lo, 0.98 * s1), min(hi, 1.02 * s1)])
            n_grid = 2
    a = np.array([alpha(x) for x in grid])
    if onset_only and n_grid == 2 and np.sign(a[0]) == np.sign(a[1]):
        grid = np.linspace(lo, hi, 43)
        n_grid = grid.size
        a = np.array([alpha(x) for x in grid])
    out = []
    for i in range(n_grid - 1, 0, -1):
        if np.sign(a[i]) == np.sign(a[i - 1]) or a[i] == 0.0:
            continue
        s0 = brentq(alpha, grid[i - 1], grid[i], xtol=xtol_rpm, rtol=1e-13)
        mdl = _linear(bha, bit, rpm_to_rad_s(s0), ppmd)
        lam = np.asarray(mdl.eigenvalues())
        lam = lam[np.argsort(-lam.real)]
        lam = complex(lam[lam.imag > 0][0])
        D = dde.characteristic_matrix(lam, mdl.A0, list(mdl.A1), list(mdl.tau))
        _, _, vh = np.linalg.svd(D)
        qv = vh[-1].conj()
        ds = 1e-3 * s0
        slope = (alpha(s0 + ds) - alpha(s0 - ds)) / (2 * ds)
        out.append(HopfPoint(speed_rpm=float(s0), omega=float(lam.imag), eigenvector=qv,
                             state_names=tuple(mdl.state_names), unstable_below=bool(a[i - 1] > 0),
                             abscissa_slope=float(slope)))
    if out:
        seed = _seed_axial_onset(bha, bit, ppmd)
        out[0] = replace(out[0], seed_axial_onset_rpm=seed)
    return out


def _ppmd_ratios(bha, ppmd):
    wn = math.sqrt(ppmd.stiffness / ppmd.mass)
    return dict(mass_ratio=ppmd.mass / bha.mass, natural_frequency=wn,
                damping_ratio=ppmd.damping / (2 * ppmd.mass * wn))


def _state_delay_onset(bha, bit, ppmd) -> float:
    """The onset [rev/min] of the linearisation with the delay's state dependence and no
    Stribeck slope (:func:`dfwopt.analysis.onset.linear_onset_rpm`, ``state_delay=True``)."""
    kw = {} if ppmd is None else _ppmd_ratios(bha, ppmd)
    return float(linear_onset_rpm([bit.k_c], bha, bit, state_delay=True, **kw).onset_rpm[0])


def _seed_axial_onset(bha, bit, ppmd) -> float:
    """The seed's axial (constant-delay) onset [rev/min] (:mod:`dfwopt.analysis.onset`)."""
    kw = {} if ppmd is None else _ppmd_ratios(bha, ppmd)
    return float(linear_onset_rpm([bit.k_c], bha, bit, **kw).onset_rpm[0])


# ============================================================================ branches
#: Branch rows' labels of special points (:func:`branch_rows`).
LABELS = {"fold": "fold", "period_doubling": "period_doubling", "torus": "torus",
          "tag_change": "grazing", "branch_point": "branch_point"}


@dataclass(frozen=True, eq=False)
class BounceBranch:
    """A continued branch of bit-bounce orbits with the flow it was computed on.

    Attributes
    ----------
    flow : BitBounceFlow
    branch : dfwopt.analysis.bifurcation.Branch
    origin : str
        ``"hopf"`` (started at a Hopf point) or ``"simulation"`` (from a simulated cycle).
    wall_s : float
        Wall time of the continuation [s].
    """

    flow: BitBounceFlow
    branch: bf.Branch
    origin: str
    wall_s: float

    def amplitude_m_per_s(self) -> np.ndarray:
        """The collar's axial-velocity amplitude [m/s] along the branch."""
        return self.branch.amplitude * self.flow.unit["velocity"]

    def rows(self) -> list[dict]:
        """One row per orbit: parameter, amplitude [m/s], period [s], stability, the largest
        multiplier modulus, whether the bit leaves the bottom, and the label of a special
        point (``hopf`` for the first orbit of a Hopf start; the located events' orbits are
        added as rows of their own)."""
        out = []
        A = self.amplitude_m_per_s()
        for i, o in enumerate(self.branch.orbits):
            out.append(_row(o, A[i], "hopf" if (i == 0 and self.origin == "hopf") else ""))
        for e in self.branch.events:
            if e.kind == "tag_change" and e.detail.get("tag") != "off_bottom":
                continue
            if e.kind == "fold" and not e.confirmed:
                continue
            a = e.orbit.amplitude * self.flow.unit["velocity"]
            out.append(_row(e.orbit, a, LABELS.get(e.kind, e.kind)))
        return out

    def first_loss(self) -> tuple[float, str]:
        """Where the branch's first run of stable orbits (from its start) loses stability, and
        how: ``(parameter, kind)`` with kind ``"fold"`` (a real multiplier through +1 at a
        turning point), ``"torus"``, ``"period_doubling"`` or ``"branch_point"`` (the located
        event between the last stable orbit and the next), ``"unlocated"`` (the parameter of
        the last stable orbit), or ``(nan, "unstable")`` / ``(p_end, "budget")`` when the
        branch starts unstable / stays stable to its end."""
        orbs = self.branch.orbits
        if not orbs or not orbs[0].stable:
            return math.nan, "unstable"
        i = 0
        while i + 1 < len(orbs) and orbs[i + 1].stable:
            i += 1
        if i + 1 == len(orbs):
            return float(orbs[-1].p), "budget"
        ev = [e for e in self.branch.events if e.index == i and e.kind != "tag_change"]
        ev.sort(key=lambda e: (e.kind != "fold" or not e.confirmed, e.kind != "fold"))
        if ev:
            return float(ev[0].p), ev[0].kind
        return float(orbs[i].p), "unlocated"

    def fold_located(self, reach: float = 2.0) -> bool:
        """Whether a confirmed fold ends the stable orbits (see :meth:`stable_end`)."""
        ps = [o.p for o in self.branch.orbits if o.stable]
        return bool(ps) and any(max(ps) <= x <= max(ps) + reach
                                for x in self.folds(stable_side=False))

    def stable_end(self, reach: float = 2.0) -> float:
        """Where the branch's stable orbits end [the parameter's unit]: the confirmed fold
        nearest above the largest parameter of a stable orbit (within ``reach``; a
        Neimark-Sacker pair may leave the circle just before it), else that largest
        parameter; nan without stable orbits."""
        ps = [o.p for o in self.branch.orbits if o.stable]
        if not ps:
            return math.nan
        top = max(ps)
        f = [x for x in self.folds(stable_side=False) if top <= x <= top + reach]
        return min(f) if f else float(top)

    def folds(self, stable_side: bool = True) -> list[float]:
        """Parameters of the confirmed folds (a real multiplier through +1) [the parameter's
        unit]; ``stable_side``: only folds at which a stable orbit ends."""
        out = []
        for e in self.branch.of_kind("fold"):
            if not e.confirmed:
                continue
            i = e.index
            near = self.branch.orbits[max(0, i - 1):i + 2]
            if not stable_side or any(o.stable for o in near):
                out.append(float(e.p))
        return out


def _row(o: bf.PeriodicOrbit, amplitude: float, label: str) -> dict:
    return {"parameter_value": float(o.p), "amplitude_m_per_s": float(amplitude),
            "period_s": float(o.T), "stable": bool(o.stable),
            "max_multiplier_abs": float(abs(o.max_multiplier)),
            "off_bottom": bool(o.tags.get("off_bottom", False)), "label": label}


def _weights(flow: BitBounceFlow, T: float, p_unit: float):
    return (1.0 / flow.N, 1.0 / T ** 2, 1.0 / p_unit ** 2)


def _p_unit(parameter: str, p: float) -> float:
    """The parameter change that counts as one unit of arclength: 10 rpm, else 7.5 %."""
    return 10.0 if parameter == "speed_rpm" else 0.075 * abs(p)


def bounce_branch(flow: BitBounceFlow, start, p_range: Sequence[float], *, direction: int = 1,
                  max_points: int = 60, ds: float = 0.05, ds_max: float = 0.5,
                  tol: float = 1e-7, eps: float = 0.05) -> BounceBranch:
    """Continue bit-bounce orbits in the flow's parameter (module docstring).

    Parameters
    ----------
    flow : BitBounceFlow
    start : HopfPoint or PeriodicOrbit
        A Hopf point in the speed (the flow's parameter must be ``speed_rpm``) or a converged
        orbit of the flow.
    p_range : (2,) floats
        Stop once the parameter leaves it.
    direction : int
        For an orbit start: the initial sign of dp/ds.
    max_points, ds, ds_max, tol
        As :func:`dfwopt.analysis.bifurcation.continue_branch` (arclength in the flow's
        scaled state, the period relative to the start's, the parameter in units of 10 rpm or
        7.5 % of its value).
    eps : float
        A Hopf start's amplitude along the eigenfunction (scaled state units).
    """
    t0 = time.perf_counter()
    v = flow.index["v"]
    common = dict(tol=tol, component=v, n_samples=32)
    if isinstance(start, HopfPoint):
        if flow.parameter != "speed_rpm":
            raise ValueError("start: a Hopf point in the speed needs parameter='speed_rpm'")
        T = 2 * math.pi / start.omega
        W = _weights(flow, T, _p_unit(flow.parameter, start.speed_rpm))
        z = flow.eigenfunction(start.eigenvector, start.state_names, start.omega)
        hs = bf.hopf_start(flow, start.speed_rpm, start.omega, z, eps=eps,
                           u_eq=flow.equilibrium(start.speed_rpm), weights=W, **common)
        if not hs.orbit.converged:
            raise RuntimeError(f"the first orbit from the Hopf point did not converge "
                               f"({hs.orbit.reason})")
        first, origin = hs, "hopf"
    elif isinstance(start, bf.PeriodicOrbit):
        T = start.T
        W = _weights(flow, T, _p_unit(flow.parameter, start.p))
        first, origin = start, "simulation"
    else:
        raise TypeError("start: expected a HopfPoint or a PeriodicOrbit")
    br = bf.continue_branch(flow, first, p_range, direction=direction, ds=ds, ds_max=ds_max,
                            max_points=max_points, weights=W, classify=flow.classify,
                            max_iter=8, **common)
    return BounceBranch(flow=flow, branch=br, origin=origin,
                        wall_s=time.perf_counter() - t0)


def continue_in(bha: BHA, bit: PDCBit, *, speed_rpm: float, formation_stiffness_n_per_m: float,
                ppmd: PPMD | None = None, parameter: str = "speed_rpm",
                p_range: Sequence[float], direction: int = 1, kick_m_per_s: float = 0.02,
                settle_s: float = 20.0, max_points: int = 60, state: RunState | None = None,
                dt_sim: float = 1e-3, **flow_kw) -> BounceBranch:
    """The bounce cycle a kick of ``kick_m_per_s`` leaves at the point (a simulation of
    ``settle_s``; or a simulation continued for ``settle_s`` from ``state``, a simulator state
    at that speed), converged by shooting and continued in ``parameter`` over ``p_range``.
    The kicked simulation runs in steps of ``dt_sim`` [s], near the flow's (1 ms): a cycle
    simulated at 2 ms can lie outside Newton's reach of the flow's cycle when the bit is off
    bottom half the time.

    Raises ``RuntimeError`` when the kicked simulation returns to steady drilling (no bounce
    cycle to start from) or its cycle does not converge (not period-1)."""
    w = rpm_to_rad_s(np.array([float(speed_rpm)]))
    kw = dict(formation_stiffness=[formation_stiffness_n_per_m], ppmd=ppmd, record=True,
              window_s=min(5.0, settle_s / 2))
    if state is None:
        r, st = lumped.simulate(bha, bit, w, t_end=settle_s, perturbation_m_per_s=kick_m_per_s,
                                return_state=True, dt=dt_sim, **kw)
    else:
        r, st = lumped.simulate_from_state(bha, bit, w, state, t_end=settle_s, **kw)
    if not r.metrics.off_bottom_fraction[0] > 0:
        raise RuntimeError(f"no bounce cycle at {speed_rpm:g} rpm: the kicked simulation "
                           f"returned to steady drilling")
    T = _period(r.t, r.axial_velocity[0], min(5.0, settle_s / 2))
    flow = BitBounceFlow(bha, bit.with_stiffness(formation_stiffness_n_per_m),
                         speed_rpm=speed_rpm, formation_stiffness_n_per_m=formation_stiffness_n_per_m,
                         ppmd=ppmd, parameter=parameter, period_s=T, **flow_kw)
    u0 = flow.state_of(st)[0]
    orb = bf.periodic_orbit(flow, u0, T, flow.p_reference, tol=1e-7, max_iter=30,
                            component=flow.index["v"], n_samples=32)
    if not orb.converged:
        raise RuntimeError(f"the simulated cycle at {speed_rpm:g} rpm did not converge as a "
                           f"periodic orbit ({orb.reason})")
    return bounce_branch(flow, orb, p_range, direction=direction, max_points=max_points)


def _period(t, v, window_s) -> float:
    """Mean period [s] between upward mean crossings of ``v`` over the last ``window_s``."""
    k = t >= t[-1] - window_s
    tt, vv = t[k], v[k]
    m = vv.mean()
    up = np.flatnonzero((vv[:-1] < m) & (vv[1:] >= m))
    if up.size < 3:
        raise RuntimeError("no periodic motion in the window")
    tc = tt[up] + (m - vv[up]) / (vv[up + 1] - vv[up]) * (tt[up + 1] - tt[up])
    return float(np.diff(tc).mean())


# ============================================================================ brute force
@dataclass(frozen=True, eq=False)
class Sweep:
    """A quasi-static speed sweep by simulation: each speed continues from the state the
    previous one ended in (the top drive's angle kept continuous).

    Attributes
    ----------
    speeds_rpm, amplitude_m_per_s, off_bottom_fraction : (S,) ndarrays
        Speed, the collar's axial-velocity amplitude (half peak to peak) and the bit's
        off-bottom fraction over the last ``window_s`` of each dwell.
    direction : str
        ``"up"`` or ``"down"``.
    start : str
        ``"bounce"`` (a kicked cycle at the first speed) or ``"steady"`` (steady drilling with
        a small kick).
    """

    speeds_rpm: np.ndarray
    amplitude_m_per_s: np.ndarray
    off_bottom_fraction: np.ndarray
    direction: str
    start: str

    def last_bouncing_rpm(self) -> float:
        """The last speed of the sweep at which the bit still bounces (nan if none)."""
        b = np.flatnonzero(self.off_bottom_fraction > 0)
        if not b.size:
            return math.nan
        # the run of bouncing speeds from the sweep's start
        k = 0
        while k + 1 < self.speeds_rpm.size and self.off_bottom_fraction[k + 1] > 0:
            k += 1
        return float(self.speeds_rpm[k]) if self.off_bottom_fraction[0] > 0 else math.nan


def sweep(bha: BHA, bit: PDCBit, formation_stiffness_n_per_m: float, speeds_rpm, *,
          ppmd: PPMD | None = None, start: str = "bounce", kick_m_per_s: float = 0.02,
          dwell_s: float = 8.0, window_s: float = 3.0, until_steady: bool = False,
          keep: int = 1, dt: float | None = None) -> tuple[Sweep, list]:
    """Sweep the top-drive speed through ``speeds_rpm`` in order, by simulation (the
    brute-force bifurcation diagram: sweeping up from a bounce cycle and down from steady
    drilling draws the hysteresis loop). ``until_steady`` ends the sweep at the first speed
    where the bit stays on bottom; ``dt`` the simulator's step [s] (default its own). Returns
    the sweep and ``[(speed [rpm], simulator state), ...]`` at the end of the last ``keep``
    speeds at which the bit bounced, the last one first (empty when it never bounced)."""
    speeds = np.asarray(speeds_rpm, float)
    if speeds.ndim != 1 or speeds.size < 2:
        raise ValueError("speeds_rpm: at least two speeds")
    if start not in ("bounce", "steady"):
        raise ValueError(f"start: 'bounce' or 'steady', got {start!r}")
    kick = kick_m_per_s if start == "bounce" else 1e-4
    kw = dict(formation_stiffness=[formation_stiffness_n_per_m], ppmd=ppmd, record=False,
              window_s=window_s)
    w = rpm_to_rad_s(speeds)
    first = dict(dt=dt) if dt else {}
    amp = np.empty(speeds.size)
    off = np.empty(speeds.size)
    r, st = lumped.simulate(bha, bit, w[:1], t_end=dwell_s, perturbation_m_per_s=kick,
                            return_state=True, **first, **kw)
    amp[0] = r.metrics.axial_velocity_amplitude_mm_per_s[0] * 1e-3
    off[0] = r.metrics.off_bottom_fraction[0]
    kept = [(speeds[0], st)] if off[0] > 0 else []
    n = speeds.size
    for i in range(1, speeds.size):
        th0 = st.drive_angle_rad + (w[i - 1] - w[i]) * st.t
        st = replace(st, drive_angle_rad=np.asarray(th0, float))
        r, st = lumped.simulate_from_state(bha, bit, w[i:i + 1], st, t_end=dwell_s, **kw)
        amp[i] = r.metrics.axial_velocity_amplitude_mm_per_s[0] * 1e-3
        off[i] = r.metrics.off_bottom_fraction[0]
        if off[i] > 0:
            kept = kept[-(keep - 1):] + [(speeds[i], st)] if keep > 1 else [(speeds[i], st)]
        elif until_steady and off[i - 1] > 0:
            n = i + 1
            break
    direction = "up" if speeds[-1] > speeds[0] else "down"
    return Sweep(speeds[:n], amp[:n], off[:n], direction, start), kept[::-1][:keep]


# ============================================================================ the band
@dataclass(frozen=True, eq=False)
class Bistability:
    """Steady drilling and bit-bounce at one formation stiffness (module docstring).

    Attributes
    ----------
    formation_stiffness_n_per_m : float
    hopf : HopfPoint
        The linear onset (the steady state is stable above it).
    criticality : str
        ``"subcritical"`` when unstable cycles from the Hopf point reach speeds above it (they
        coexist with the stable steady state), ``"supercritical"`` when the branch reached the
        grazing point (or ended) below it, ``"undetermined"`` when it stopped at its orbit
        budget before either.
    fold_speed_rpm : float
        Where the large bounce branch (continued from the up-sweep's last bouncing cycle)
        loses stability going up: its fold (or the event in ``loss``); nan if none.
    bistable_band_rpm : tuple of float or None
        (Hopf speed, upper end) when the upper end lies above the Hopf point: the end of the
        stable bounce branch, or the up-sweep's last bouncing speed where that is higher (past
        a torus bifurcation the bounce can go on quasi-periodically).
    small, large : BounceBranch or None
        The branch from the Hopf point and the large bounce branch.
    up, down : Sweep
        The brute-force sweeps.
    smooth_a2 : float
        p - p0 = a2 A^2 of the branch's first orbits [rpm per (m/s)^2] (the smooth Hopf's
        curvature; tiny: on bottom the bit law is linear but for the delay's state
        dependence and the Stribeck friction).
    grazing_rpm : float
        Where the small branch's orbits first leave the bottom (nan if they do not).
    large_error : str
        Why there is no large branch ("" when there is).
    loss : str
        How the large branch's stable orbits end at ``fold_speed_rpm``
        (:meth:`BounceBranch.first_loss`: ``"fold"``, ``"torus"``, ...).
    """

    formation_stiffness_n_per_m: float
    hopf: HopfPoint
    criticality: str
    fold_speed_rpm: float
    bistable_band_rpm: tuple | None
    small: BounceBranch | None
    large: BounceBranch | None
    up: Sweep
    down: Sweep
    smooth_a2: float
    grazing_rpm: float
    large_error: str = ""
    loss: str = ""


def bistability(bha: BHA, bit: PDCBit, formation_stiffness_n_per_m: float, *,
                ppmd: PPMD | None = None, span_rpm: float = 80.0, sweep_step_rpm: float = 1.0,
                small_points: int = 40, large_points: int = 60, dt_sim: float = 1e-3
                ) -> Bistability:
    """The Hopf point, the branch of cycles it starts, the large bounce branch and its fold,
    and the brute-force sweeps, at one formation stiffness (module docstring)."""
    kc = float(formation_stiffness_n_per_m)
    hp = hopf_points(bha, bit, kc, ppmd=ppmd, onset_only=True)
    if not hp:
        raise RuntimeError(f"no Hopf point in the speed range at k_c = {kc:g} N/m")
    h = hp[0]
    b = bit.with_stiffness(kc)
    lo, hi = h.speed_rpm - 0.5 * span_rpm, h.speed_rpm + span_rpm
    # brute force: up from a bounce cycle below the onset, down from steady drilling
    s0 = _bouncing_start(bha, b, kc, h.speed_rpm, ppmd, sweep_step_rpm, dt_sim)
    up_speeds = np.arange(s0, hi + 1e-9, sweep_step_rpm)
    up, kept = sweep(bha, b, kc, up_speeds, ppmd=ppmd, start="bounce", until_steady=True,
                     keep=5, dt=dt_sim)
    top = up.last_bouncing_rpm()
    down_top = min(hi, (top if math.isfinite(top) else h.speed_rpm) + 3 * sweep_step_rpm)
    down, _ = sweep(bha, b, kc, np.arange(down_top, max(up_speeds[0] - 3 * sweep_step_rpm,
                                                      0.5 * up_speeds[0]) - 1e-9,
                                          -sweep_step_rpm),
                    ppmd=ppmd, start="steady", dt=dt_sim)
    # the small branch from the Hopf point
    flow = BitBounceFlow(bha, b, speed_rpm=h.speed_rpm, formation_stiffness_n_per_m=kc,
                         ppmd=ppmd, period_s=2 * math.pi / h.omega)
    small = bounce_branch(flow, h, (lo, hi), max_points=small_points)
    o = small.branch.orbits
    A = small.amplitude_m_per_s()
    p = np.array([x.p for x in o])
    k = max(3, min(6, len(o)))
    a2 = float(np.polyfit(A[:k] ** 2, p[:k] - h.speed_rpm, 1)[0]) if len(o) >= 3 else math.nan
    graze = [x.p for x in o if x.tags.get("off_bottom")]
    grazing = float(graze[0]) if graze else math.nan
    above = [x for x in o if x.p > h.speed_rpm + 1e-3 and not x.stable]
    settled = math.isfinite(grazing) or not small.branch.stop_reason.startswith("max_points")
    crit = "subcritical" if above else ("supercritical" if settled else "undetermined")
    # the large branch from the sweep's last bouncing cycles (the last first; a cycle that is
    # not period-1 or does not converge gives way to the one a speed step before), continued
    # up to where its stable orbits end
    large = None
    large_error = "" if kept else "the up-sweep never bounced"
    fold, loss = math.nan, ""
    for speed, st in kept:
        try:
            cand = continue_in(bha, b, speed_rpm=float(speed), formation_stiffness_n_per_m=kc,
                               ppmd=ppmd, p_range=(lo, hi + span_rpm), state=st,
                               settle_s=2.0, max_points=large_points)
        except RuntimeError as e:
            large_error = str(e)
            continue
        f, how = cand.first_loss()
        if how == "unstable":   # the sweep's attractor there is not this period-1 cycle
            large_error = (f"the period-1 cycle near the sweep's bounce at {speed:g} rpm is "
                           f"unstable (the simulated bounce is of another kind there)")
            large = large or cand
            continue
        large, fold, loss, large_error = cand, f, how, ""
        break
    # beyond a torus bifurcation the bounce may go on quasi-periodically: the band reaches to
    # the sweep's last bouncing speed where that is higher than the branch's end
    ends = [x for x in (fold, top) if math.isfinite(x)]
    end = max(ends) if ends else math.nan
    band = (h.speed_rpm, end) if math.isfinite(end) and end > h.speed_rpm else None
    return Bistability(formation_stiffness_n_per_m=kc, hopf=h, criticality=crit,
                       fold_speed_rpm=fold, bistable_band_rpm=band, small=small, large=large,
                       up=up, down=down, smooth_a2=a2, grazing_rpm=grazing,
                       large_error=large_error, loss=loss)


def _bouncing_start(bha, bit, kc, hopf_rpm, ppmd, step, dt) -> float:
    """The highest speed below the onset (in ``step`` rpm down to 30 below it) at which a
    kicked steady start is bouncing after 8 s (below the onset the stability lobes alternate:
    not every slower speed is unstable); the onset itself if none is."""
    speeds = np.arange(math.floor(hopf_rpm), hopf_rpm - 30.0, -step)
    speeds = speeds[speeds > 0]
    r = lumped.simulate(bha, bit, rpm_to_rad_s(speeds), formation_stiffness=np.full(speeds.size, kc),
                        ppmd=ppmd, t_end=8.0, perturbation_m_per_s=0.02, record=False,
                        window_s=3.0, **(dict(dt=dt) if dt else {}))
    b = np.flatnonzero(r.metrics.off_bottom_fraction > 0)
    return float(speeds[b[0]]) if b.size else float(math.floor(hopf_rpm))


# ============================================================================ global criterion
@dataclass(frozen=True, eq=False)
class GlobalMass:
    """The lightest PPMD (its natural frequency and damping ratio held) with which no stable
    bounce cycle exists at one speed and formation stiffness: the mass where the bounce
    branch, continued in the PPMD's mass from a cycle of a lighter PPMD, loses stability.

    Attributes
    ----------
    mass_kg : float
        The lightest globally stable mass (nan if the branch kept a stable cycle over the whole
        mass range: ``loss`` is then ``"budget"``).
    loss : str
        How the stable cycles end (:meth:`BounceBranch.first_loss`).
    start_mass_kg : float
        The PPMD mass of the simulated bounce cycle the branch starts from.
    branch : BounceBranch
    hopf_mass_kg : float
        The mass above which steady drilling is linearly stable at the point (the Hopf point
        in the mass; nan if outside the range searched).
    sweep_last_bouncing_kg : float
        The brute-force sweep's last mass at which the bit still bounced.
    """

    mass_kg: float
    loss: str
    start_mass_kg: float
    branch: BounceBranch | None
    hopf_mass_kg: float
    sweep_last_bouncing_kg: float = math.nan


def lightest_globally_stable_mass(bha: BHA, bit: PDCBit, template: PPMD, *, speed_rpm: float,
                                  formation_stiffness_n_per_m: float,
                                  mass_range_kg: Sequence[float], mass_step_kg: float = 250.0,
                                  dwell_s: float = 6.0, max_points: int = 40,
                                  dt_sim: float = 1e-3) -> GlobalMass:
    """The lightest PPMD of ``template``'s natural frequency and damping ratio at which no
    stable bounce cycle coexists with steady drilling at the point (module docstring).

    Brute force first: a bounce cycle at the lightest mass of ``mass_range_kg``, the PPMD's
    mass then raised in ``mass_step_kg`` steps, each simulation continuing from the state the
    last one ended in, until the bit stays on bottom. Then shooting: the cycle at the last
    bouncing mass continued up in the mass to where its stable orbits end (the answer; the
    sweep brackets it within one step). Raises ``RuntimeError`` when the lightest mass does not
    bounce."""
    m_lo, m_hi = map(float, mass_range_kg)
    if not 0 < m_lo < m_hi:
        raise ValueError(f"mass_range_kg: expected 0 < low < high, got {mass_range_kg}")
    wn = math.sqrt(template.stiffness / template.mass)
    zeta = template.damping / (2.0 * math.sqrt(template.stiffness * template.mass))

    def tuned(mk):
        return replace(template, mass=float(mk), stiffness=float(mk * wn * wn),
                       damping=float(2 * zeta * wn * mk))

    kc = float(formation_stiffness_n_per_m)
    b = bit.with_stiffness(kc)
    w = rpm_to_rad_s(np.array([float(speed_rpm)]))
    kw = dict(formation_stiffness=[kc], record=False, window_s=min(3.0, dwell_s / 2))
    masses = np.arange(m_lo, m_hi + 1e-9, mass_step_kg)
    r, st = lumped.simulate(bha, b, w, ppmd=tuned(masses[0]), t_end=dwell_s,
                            perturbation_m_per_s=0.02, return_state=True, dt=dt_sim, **kw)
    if not r.metrics.off_bottom_fraction[0] > 0:
        raise RuntimeError(f"no bounce cycle at {speed_rpm:g} rpm with {masses[0]:g} kg")
    kept = [(masses[0], st)]
    last = masses[0]
    for mk in masses[1:]:
        r, st = lumped.simulate_from_state(bha, b, w, st, t_end=dwell_s, ppmd=tuned(mk), **kw)
        if not r.metrics.off_bottom_fraction[0] > 0:
            break
        last = mk
        kept = kept[-4:] + [(mk, st)]
    br, loss, m = None, "unstable", math.nan
    for mk, st in kept[::-1]:
        try:
            br = continue_in(bha, b, speed_rpm=float(speed_rpm), formation_stiffness_n_per_m=kc,
                             ppmd=tuned(mk), parameter="ppmd_mass_kg",
                             p_range=(m_lo, m_hi), state=st, settle_s=2.0,
                             max_points=max_points)
        except RuntimeError:
            continue
        ps = [o.p for o in br.branch.orbits if o.stable]
        if ps:
            m = br.stable_end()
            loss = "fold" if br.fold_located() else "unlocated"
        break

    def alpha(mk):
        return _linear(bha, b, float(w[0]), tuned(mk)).spectral_abscissa()

    a_lo, a_hi = alpha(m_lo), alpha(m_hi)
    m_h = brentq(alpha, m_lo, m_hi, xtol=1e-3) if a_lo > 0 > a_hi else math.nan
    return GlobalMass(mass_kg=float(m), loss=loss, start_mass_kg=float(masses[0]), branch=br,
                      hopf_mass_kg=float(m_h), sweep_last_bouncing_kg=float(last))


# ============================================================================ basin boundary
@dataclass(frozen=True, eq=False)
class BoundaryCycle:
    """The unstable cycle of a branch at one speed, read as the basin boundary of steady
    drilling: its amplitudes along the two directions the basin bisection probes.

    Attributes
    ----------
    speed_rpm : float
    velocity_amplitude_m_per_s : float
        Half peak-to-peak of the collar's axial velocity on the cycle.
    depth_fraction : float
        Half peak-to-peak of the depth of cut on the cycle over its steady value.
    orbit : dfwopt.analysis.bifurcation.PeriodicOrbit
    """

    speed_rpm: float
    velocity_amplitude_m_per_s: float
    depth_fraction: float
    orbit: bf.PeriodicOrbit


def boundary_cycle(branch: BounceBranch, speed_rpm: float) -> BoundaryCycle | None:
    """The branch's unstable orbit at ``speed_rpm``: the nearest orbit of the first unstable
    run that brackets the speed, refined by shooting at the speed (None when the run does not
    reach it)."""
    orbs = branch.branch.orbits
    for i in range(len(orbs) - 1):
        a, b = orbs[i], orbs[i + 1]
        if a.stable or b.stable or not (min(a.p, b.p) <= speed_rpm <= max(a.p, b.p)):
            continue
        near = a if abs(a.p - speed_rpm) <= abs(b.p - speed_rpm) else b
        fl = branch.flow
        o = bf.periodic_orbit(fl, near.u, near.T, float(speed_rpm), tol=1e-7,
                              component=fl.index["v"], n_samples=0)
        if not o.converged:
            return None
        r = fl.trajectory(o.u, o.T, float(speed_rpm))
        v, d = r.axial_velocity[0], r.depth_of_cut[0]
        ss = lumped.steady_state(fl.bha, fl.bit, rpm_to_rad_s(float(speed_rpm)), fl.k_c)
        return BoundaryCycle(speed_rpm=float(speed_rpm),
                             velocity_amplitude_m_per_s=float(0.5 * np.ptp(v)),
                             depth_fraction=float(0.5 * np.ptp(d) / ss["depth_of_cut_m"]),
                             orbit=o)
    return None


# ============================================================================ roller cone
def forced_response(bha: BHA, bit: RollerConeBit, formation_stiffness_n_per_m: float,
                    speeds_rpm: Sequence[float], *, ppmd: PPMD | None = None, lobes: int = 1,
                    settle_s: float = 10.0, dt_sim: float = 1e-3, tol: float = 1e-7,
                    unit_tol: float = 1e-3) -> BounceBranch:
    """The roller cone's forced bounce (seed eqs 3.23-3.27): periodic orbits of period
    ``lobes`` surface lobes, 2 pi lobes / (b w_d), along ``speeds_rpm``
    (:func:`dfwopt.analysis.bifurcation.forced_branch`: natural-parameter continuation from
    the cycle a simulation of ``settle_s`` settles to at the first speed; the bit leaving the
    surface is tagged ``off_bottom``). A multiplier through -1 is a period doubling (the
    orbit of two lobes takes over), through +1 a jump of the forced response. Without a
    PPMD the seed's collar has no axial damping: its free vibration neither grows nor decays
    (multipliers on the unit circle to the difference error, hence ``unit_tol`` 1e-3), and a
    simulation keeps it beside the forced response whatever its start; where it resonates
    with the forcing (sqrt(k_c/m) T a whole number of turns) the forced orbit is not isolated
    and the branch stops there. The bit's angle is a
    state, so every point of the orbit repeats after the period: each orbit is pinned at the
    lobe phase of the first (a Poincare section) and its trivial multiplier deflated."""
    t0 = time.perf_counter()
    sp = np.asarray(speeds_rpm, float)
    kc = float(formation_stiffness_n_per_m)
    b = bit.with_stiffness(kc)
    w = rpm_to_rad_s(sp[:1])
    r, st = lumped.simulate(bha, b, w, formation_stiffness=[kc], ppmd=ppmd, t_end=settle_s,
                            perturbation_m_per_s=0.0, return_state=True, record=False,
                            dt=dt_sim)
    T0 = 2.0 * math.pi * lobes / (b.surface_lobes * float(w[0]))
    flow = BitBounceFlow(bha, b, speed_rpm=float(sp[0]), formation_stiffness_n_per_m=kc,
                         ppmd=ppmd, period_s=T0)
    u0 = flow.state_of(st)[0]
    br = bf.forced_branch(flow, u0, sp, lambda p: flow.forcing_period(p, lobes), tol=tol,
                          component=flow.index["v"], n_samples=32, classify=flow.classify,
                          unit_tol=unit_tol,
                          phase=lambda u: bf.section(flow.N, flow.index["lobe"],
                                                     float(u0[flow.index["lobe"]])))
    return BounceBranch(flow=flow, branch=br, origin="forced", wall_s=time.perf_counter() - t0)
