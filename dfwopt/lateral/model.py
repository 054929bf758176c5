"""The lateral stage's linear model (no optuna, no files): the FEM BHA of a design and its
forced 1X orbit from the frequency response with gyroscopics.

A design (:class:`LateralDesign`) is the damping of every stabiliser and, per PPMD location,
the proof mass and its lateral spring/damper; :func:`design_fem` turns it into the
:class:`~dfwopt.models.fem.assembly.FEMSpec` the simulator and this model share.

Linear objective (:func:`orbit_table`, :func:`worst_orbit_ratio`)
-----------------------------------------------------------------
At a top-drive speed Omega the two lateral excitations of sec 5.3 are both synchronous and
forward (they turn with the string): the unbalance ``m_i e_0 Omega^2 e^{i Omega t}`` (3.4-3.5)
at every node of the unbalanced sections and the tilted WOB ``W_0 sin(alpha) e^{i phi}`` (3.28) at the bit, with
``phi = Omega t`` at steady drilling. The lateral block of the FEM (uncoupled from the
axial-torsional block in M, C, K along a straight string; G couples the two planes) is
solved at ``s = i Omega``::

    (K - Omega^2 M + i Omega (C + Omega G)) q = f,   f_x = F,  f_y = -i F

per excitation. A node's orbit is an ellipse with forward and backward radii
``|X + i Y| / 2`` and ``|X - i Y| / 2``; its largest radius is their sum. The two excitations'
relative phase depends on where the unbalance sits around the collar, so the bound adds their
largest radii (worst phase). The objective is the worst, over the operating speeds and every
node, of that orbit divided by the node's radial clearance (wellbore radius minus collar
radius): ``rho_max / c``.

The BHA is loaded axially as it drills (:class:`~dfwopt.models.fem.assembly.AxialLoad`: W_0 of
``[drilling.bha]`` at the bit, the weight buoyed in ``[drilling] mud_density``, each PPMD's
weight at its node), so its lateral stiffness includes the geometric (P-delta) stiffness: the
compressed span above the bit is softer than an unloaded one, and past the critical WOB
(:func:`design_buckling`, :mod:`dfwopt.models.fem.buckling`) the BHA is buckled: K is then
indefinite, the forced response below is no steady state, and the search requires
``critical WOB / W_0 >= min_buckling_margin``. A near-bit PPMD's weight is carried by the bit,
not by the collar above it, so its mass raises the critical WOB.

Why it predicts the nonlinear verdict: below the clearance nothing nonlinear acts laterally
(contact and wall friction are the only lateral nonlinearities; the tilted WOB is linear in the
WOB, which is W_0 at steady drilling), so a design whose linear orbit stays under the
clearance with a margin (``orbit_target``) has, once the start-up transient has decayed, the
linear orbit exactly: forward synchronous, no contact, no backward whirl (backward whirl and
rolling need wall friction, i.e. contact, to be driven). What the linear model leaves out, and
the simulation checks: the start-up transient (lightly damped span modes may touch the wall
before they decay), WOB fluctuations (bit-bounce modulates the tilted WOB at the blade orders
(n +- 1) X) and the axial-torsional coupling of contact. A design with ``rho_max / c > 1`` is
certain to touch the wall; so the objective ranks designs and the verification decides.

:func:`lateral_damping_ratios` gives the lateral modes' damping ratios at a speed (gyroscopics
included) for the report; it is not the objective (the BHA's many 100 m span modes between
stabilisers are lightly damped whatever the stabilisers do, because the stabilisers sit at
their nodes).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla

from dfwopt.models.fem.assembly import (DEFAULT_MUD_DENSITY, LATERAL, Attachment, FEMModel,
    FEMSpec, assemble)
from dfwopt.models.fem.buckling import BucklingMargin, buckling_margin, lateral_pencil
from .spec import LateralSpec

__all__ = ["LateralDesign", "design_fem", "seed_design", "clearances", "forced_orbits",
           "orbit_table", "worst_orbit_ratio", "lateral_damping_ratios", "operating_speeds",
           "LinearCase", "LinearModel", "scaled_ppmd", "node_unbalance_masses",
           "design_buckling"]


@dataclass(frozen=True)
class LateralDesign:
    """Stabiliser damping [N s/m] (every stabiliser) and the PPMDs (with their lateral
    spring/dampers; empty: no PPMD)."""

    stabiliser_damping: float
    ppmds: tuple[Attachment, ...] = ()

    @property
    def total_mass(self) -> float:
        """PPMD mass [kg], all PPMDs."""
        return float(sum(p.mass for p in self.ppmds))

    def to_dict(self) -> dict:
        return {"stabiliser_damping_n_s_per_m": float(self.stabiliser_damping),
                "total_ppmd_mass_kg": self.total_mass,
                "ppmds": [{"depth_m": p.depth, "mass_kg": p.mass,
                           "lateral_stiffness_n_per_m": p.lateral_stiffness,
                           "lateral_damping_n_s_per_m": p.lateral_damping,
                           "axial_stiffness_n_per_m": p.axial_stiffness,
                           "axial_damping_n_s_per_m": p.axial_damping,
                           "lateral_natural_frequency_rad_per_s":
                               math.sqrt(p.lateral_stiffness / p.mass),
                           "lateral_damping_ratio": p.lateral_damping / (
                               2.0 * math.sqrt(p.lateral_stiffness * p.mass))
                           if p.lateral_stiffness > 0 else math.inf}
                          for p in self.ppmds]}


def seed_design(spec: LateralSpec, with_ppmds: bool = True,
                stabiliser_damping: float | None = None) -> LateralDesign:
    """The baseline of the problem file: its stabilisers' damping (their first one's) and its
    PPMDs (``with_ppmds``)."""
    c = spec.bha.stabilisers[0].damping if stabiliser_damping is None else stabiliser_damping
    return LateralDesign(float(c), tuple(spec.ppmds) if with_ppmds else ())


def scaled_ppmd(base: Attachment, mass: float, lateral_stiffness: float,
                lateral_damping: float) -> Attachment:
    """``base`` with a new mass and lateral spring/damper; its axial and torsional natural
    frequencies and damping ratios are kept (stiffness and damping scale with the mass)."""
    r = mass / base.mass
    return replace(base, mass=mass, axial_stiffness=base.axial_stiffness * r,
                   axial_damping=base.axial_damping * r, inertia=base.inertia * r,
                   torsional_stiffness=base.torsional_stiffness * r,
                   torsional_damping=base.torsional_damping * r,
                   lateral_stiffness=lateral_stiffness, lateral_damping=lateral_damping)


def design_fem(spec: LateralSpec, design: LateralDesign, static_load: float | None = None,
               mud_density: float | None = None) -> FEMSpec:
    """The FEM BHA of a design: the spec's BHA, every stabiliser with the design's damping, the
    design's PPMDs as attachments, loaded by ``static_load`` W_0 [N] at the bit in mud of
    ``mud_density`` [kg/m^3] (the ``[drilling]`` section's: :func:`drilling_load`; None keeps
    the BHA's own :class:`~dfwopt.models.fem.assembly.AxialLoad`)."""
    st = tuple(replace(s, damping=float(design.stabiliser_damping)) for s in spec.bha.stabilisers)
    load = spec.bha.axial_load
    if static_load is not None:
        load = replace(load, static_load=float(static_load))
    if mud_density is not None:
        load = replace(load, mud_density=float(mud_density))
    return replace(spec.bha, stabilisers=st, attachments=tuple(design.ppmds), axial_load=load)


def design_buckling(spec: LateralSpec, design: LateralDesign, static_load: float,
                    mud_density: float = DEFAULT_MUD_DENSITY) -> BucklingMargin:
    """The buckling margin of a design's BHA at W_0 = ``static_load`` [N] (re-assembled;
    :meth:`LinearModel.buckling` gives the same without re-assembly)."""
    return buckling_margin(assemble(design_fem(spec, design, static_load, mud_density)))


def clearances(model: FEMModel, hole_diameter: float) -> np.ndarray:
    """Radial clearance of each node [m]: wellbore radius minus the collar's outer radius."""
    return 0.5 * (float(hole_diameter) - model.node_outer_diameters)


def operating_speeds(spec: LateralSpec, n: int) -> np.ndarray:
    """``n`` speeds over ``spec.speed_range`` [rad/s] (the middle one when n = 1)."""
    lo, hi = spec.speed_range
    return np.array([0.5 * (lo + hi)]) if n == 1 else np.linspace(lo, hi, int(n))


@dataclass(frozen=True)
class LinearCase:
    """The excitation of the linear model: the unbalance of every node [kg m] (its share of
    the unbalanced sections' mass times e_0, as the simulator distributes it) and the tilted
    WOB at the bit [N] (W_0 sin alpha)."""

    node_unbalance: np.ndarray
    tilt_force: float

    @classmethod
    def of(cls, spec: LateralSpec, model: FEMModel, static_load: float) -> "LinearCase":
        return cls(node_unbalance_masses(spec, model) * spec.eccentricity,
                   static_load * math.sin(spec.wob_tilt))


def node_unbalance_masses(spec: LateralSpec, model: FEMModel) -> np.ndarray:
    """Each node's share of the unbalanced sections' mass [kg] (half of each element), the
    simulator's distribution (:func:`dfwopt.sim.fem._node_masses`)."""
    secs = list(model.spec.sections) + list(model.spec.drill_pipe)
    which = set(range(len(model.spec.sections)) if spec.unbalanced_sections is None
                else spec.unbalanced_sections)
    tops = np.cumsum([s.length for s in secs])
    z = model.node_depths
    out = np.zeros(model.n_nodes)
    for e in range(model.n_nodes - 1):
        k = int(min(np.searchsorted(tops, 0.5 * (z[e] + z[e + 1])), len(secs) - 1))
        if k in which:
            s = secs[k]
            m = s.density * math.pi / 4 * (s.outer_diameter**2 - s.inner_diameter**2) * (
                z[e + 1] - z[e])
            out[e] += 0.5 * m
            out[e + 1] += 0.5 * m
    return out


def _lateral_block(model: FEMModel):
    idx = np.flatnonzero(model.dof_direction == LATERAL)
    sub = np.ix_(idx, idx)
    pos = -np.ones(model.n_dof, dtype=np.intp)
    pos[idx] = np.arange(len(idx))
    return idx, model.M[sub], model.C[sub], model.K[sub], model.G[sub], pos


def forced_orbits(model: FEMModel, speeds, case: LinearCase) -> np.ndarray:
    """Largest 1X orbit radius [m] of every node at each speed (module docstring).

    Parameters
    ----------
    model : FEMModel
    speeds : (S,) array_like
        Spin speeds [rad/s] (the excitation frequency is the spin: synchronous).
    case : LinearCase

    Returns
    -------
    (S, n_nodes) ndarray
        ``rho_u + rho_t``: the unbalance's and the tilted WOB's largest radii added (worst
        relative phase); 0 at laterally pinned nodes.
    """
    idx, M, C, K, G, pos = _lateral_block(model)
    lx = model.lateral_dofs[:, 0]
    ly = model.lateral_dofs[:, 1]
    ok = (lx >= 0) & (ly >= 0)
    ix, iy = pos[lx[ok]], pos[ly[ok]]
    out = np.zeros((len(np.atleast_1d(speeds)), model.n_nodes))
    for k, W in enumerate(np.atleast_1d(np.asarray(speeds, dtype=float))):
        A = K - W * W * M + 1j * W * (C + W * G)
        F = np.zeros((len(idx), 2), complex)
        F[ix, 0] = case.node_unbalance[ok] * W * W
        F[iy, 0] = -1j * case.node_unbalance[ok] * W * W
        if model.lateral_dofs[0, 0] >= 0:
            F[pos[model.lateral_dofs[0, 0]], 1] = case.tilt_force
            F[pos[model.lateral_dofs[0, 1]], 1] = -1j * case.tilt_force
        Q = np.linalg.solve(A, F)
        X, Y = Q[ix], Q[iy]
        rho = 0.5 * (np.abs(X + 1j * Y) + np.abs(X - 1j * Y))     # (nodes, 2 excitations)
        out[k, ok] = rho.sum(axis=1)
    return out


def orbit_table(spec: LateralSpec, design: LateralDesign, static_load: float,
                hole_diameter: float, speeds, mud_density: float = DEFAULT_MUD_DENSITY
                ) -> tuple[np.ndarray, np.ndarray, FEMModel]:
    """``(orbits [m] (S, n_nodes), orbit / clearance (S, n_nodes), model)`` of a design, its
    BHA loaded by ``static_load`` W_0 [N] in mud of ``mud_density`` [kg/m^3]."""
    model = assemble(design_fem(spec, design, static_load, mud_density))
    rho = forced_orbits(model, speeds, LinearCase.of(spec, model, static_load))
    c = clearances(model, hole_diameter)
    return rho, rho / c, model


def worst_orbit_ratio(spec: LateralSpec, design: LateralDesign, static_load: float,
                      hole_diameter: float, speeds, mud_density: float = DEFAULT_MUD_DENSITY
                      ) -> tuple[float, float, int]:
    """``(worst rho_max / c, its speed [rad/s], its node)`` over ``speeds`` and every node."""
    _, ratio, _ = orbit_table(spec, design, static_load, hole_diameter, speeds, mud_density)
    k, n = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return float(ratio[k, n]), float(np.atleast_1d(speeds)[k]), int(n)


class LinearModel:
    """The linear model of one problem, assembled once: the bare BHA's lateral block reduced
    onto the nodal translations (bending rotations condensed statically, as the simulator's
    lateral block does: it keeps every node's u_x, u_y and no fixed-interface rotation mode
    below its cut-off), with the stabiliser damping, each PPMD's lateral DOFs and the geometric
    stiffness of each PPMD's weight (the elements above it carry that much less compression)
    added per design, the condensation redone with them. A design costs a few small solves per
    speed (no re-assembly), which is what makes the search fast; :func:`orbit_table` (full
    model, re-assembled) is the reference it is tested against, :func:`design_buckling` that
    of :meth:`buckling`."""

    def __init__(self, spec: LateralSpec, static_load: float, hole_diameter: float,
                 mud_density: float = DEFAULT_MUD_DENSITY):
        self.spec = spec
        base = assemble(design_fem(spec, LateralDesign(0.0, ()), static_load, mud_density))
        self.model = base
        idx, M, C, K, G, pos = _lateral_block(base)
        lx, ly = base.lateral_dofs[:, 0], base.lateral_dofs[:, 1]
        self.free = (lx >= 0) & (ly >= 0)
        self._tr = np.r_[pos[lx[self.free]], pos[ly[self.free]]]
        self._ro = np.setdiff1d(np.arange(len(idx)), self._tr)
        self._full = (M, C, K, G)
        self.ppmd_nodes = [base.node_at(p.depth) for p in spec.ppmds]
        # per PPMD location: the geometric stiffness per newton of its buoyed weight (in K
        # only with the switch on; in the buckling pencil always)
        sub = np.ix_(idx, idx)
        self._dK_weight = {n: base.geometric_per_weight_at(n)[sub] for n in set(self.ppmd_nodes)}
        self._per_weight = self._dK_weight if base.has_geometric_stiffness else {}
        self._pencil = lateral_pencil(base)
        self.M, self.C, self.K, self.G = self._condensed(np.zeros_like(K))
        nf = int(self.free.sum())
        self.nf = nf
        node_pos = -np.ones(base.n_nodes, dtype=np.intp)
        node_pos[self.free] = np.arange(nf)
        self.node_pos = node_pos                 # node -> index of its u_x (u_y: + nf)
        self.stab = np.array([node_pos[n] for n in base.stabiliser_nodes if node_pos[n] >= 0])
        case = LinearCase.of(spec, base, static_load)
        F = np.zeros((2 * nf, 2), complex)
        F[:nf, 0] = case.node_unbalance[self.free]
        F[nf:, 0] = -1j * case.node_unbalance[self.free]
        if node_pos[0] >= 0:
            F[node_pos[0], 1] = case.tilt_force
            F[node_pos[0] + nf, 1] = -1j * case.tilt_force
        self.F = F
        self.clearance = clearances(base, hole_diameter)[self.free]

    def _condensed(self, dK: np.ndarray):
        """The lateral block with ``dK`` added, its rotations condensed statically onto the
        nodal translations: ``(M, C, K, G)``."""
        M, C, K, G = self._full
        K = K + dK
        T = np.zeros((K.shape[0], len(self._tr)))
        T[self._tr, np.arange(len(self._tr))] = 1.0
        ro = self._ro
        if ro.size:
            T[ro] = -np.linalg.solve(K[np.ix_(ro, ro)], K[np.ix_(ro, self._tr)])
        return tuple(T.T @ a @ T for a in (M, C, K, G))

    def _weights(self, design: LateralDesign) -> list:
        """``(node, buoyed weight [N])`` of the design's PPMDs."""
        m = self.model
        return [(m.node_at(p.depth), m.buoyed_weight(p.mass, m.node_at(p.depth)))
                for p in design.ppmds]

    def buckling(self, design: LateralDesign) -> BucklingMargin:
        """The buckling margin of the design's BHA (:func:`design_buckling` without
        re-assembly: the PPMD weights' geometric stiffness added to the bare BHA's; the PPMDs'
        lateral springs carry no static load)."""
        return buckling_margin(self.model, self._weights(design), self._pencil,
                               self._dK_weight)

    def orbits(self, design: LateralDesign, speeds) -> np.ndarray:
        """(S, n_free_nodes) largest 1X orbit radius [m] (see :func:`forced_orbits`)."""
        nf, na = self.nf, len(design.ppmds)
        n = 2 * nf + 2 * na
        M = np.zeros((n, n))
        K = np.zeros((n, n))
        C = np.zeros((n, n))
        G = np.zeros((n, n))
        dK = sum((w * self._per_weight[n] for n, w in self._weights(design)
                  if n in self._per_weight), np.zeros_like(self._full[2]))
        Mr, Cr, Kr, Gr = self._condensed(dK) if dK.any() else (self.M, self.C, self.K, self.G)
        M[:2 * nf, :2 * nf], K[:2 * nf, :2 * nf] = Mr, Kr
        C[:2 * nf, :2 * nf], G[:2 * nf, :2 * nf] = Cr, Gr
        for j in self.stab:
            C[j, j] += design.stabiliser_damping
            C[j + nf, j + nf] += design.stabiliser_damping
        for a, p in enumerate(design.ppmds):
            node = self.node_pos[self.model.node_at(p.depth)]
            for plane in (0, 1):
                i, o = node + plane * nf, 2 * nf + 2 * a + plane
                M[o, o] += p.mass
                for mat, v in ((K, p.lateral_stiffness), (C, p.lateral_damping)):
                    mat[i, i] += v
                    mat[o, o] += v
                    mat[i, o] -= v
                    mat[o, i] -= v
        F = np.zeros((n, 2), complex)
        F[:2 * nf] = self.F
        sp = np.atleast_1d(np.asarray(speeds, dtype=float))
        out = np.empty((sp.size, nf))
        for k, W in enumerate(sp):
            Fk = F.copy()
            Fk[:, 0] *= W * W
            Q = np.linalg.solve(K - W * W * M + 1j * W * (C + W * G), Fk)
            X, Y = Q[:nf], Q[nf:2 * nf]
            out[k] = (0.5 * (np.abs(X + 1j * Y) + np.abs(X - 1j * Y))).sum(axis=1)
        return out

    def worst(self, design: LateralDesign, speeds) -> tuple[float, float, int]:
        """``(worst rho_max / c, its speed [rad/s], its node)`` (as :func:`worst_orbit_ratio`)."""
        ratio = self.orbits(design, speeds) / self.clearance
        k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        return (float(ratio[k, j]), float(np.atleast_1d(speeds)[k]),
                int(np.flatnonzero(self.free)[j]))


def lateral_damping_ratios(model: FEMModel, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Damped lateral modes at spin ``speed`` [rad/s]: ``(frequencies [Hz], damping ratios)``,
    ascending in frequency (one of each conjugate pair; gyroscopics included)."""
    idx, M, C, K, G, _ = _lateral_block(model)
    n = len(idx)
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, C + speed * G)]])
    lam = sla.eigvals(A)
    lam = lam[lam.imag > 1e-9]
    wn = np.abs(lam)
    order = np.argsort(lam.imag)
    return lam.imag[order] / (2 * math.pi), (-lam.real / wn)[order]
