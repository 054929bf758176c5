"""Nonlinear verification of lateral designs on the FEM simulator
(:mod:`dfwopt.sim.fem`): every candidate, every verification speed.

A design is simulated (one batched call per design: its speeds) from a start-up (bit at rest on
bottom carrying W_0, the top drive ramped from rest over ``spec.ramp``, string centred; or
``"steady"``: drilling at speed from a centred string) with wellbore contact at every node,
wall friction, the tilted WOB at the bit, the distributed unbalance, stabilisers, gyroscopics
and the PPMDs as DOFs. Over the steady window at the end of each run:

* per location (``cg``: the node nearest the BHA's centre of mass; ``bit``: node 0; and the
  node with the largest orbit) the whirl metrics of :func:`dfwopt.analysis.whirl.whirl_metrics`
  (orbit max/rms, contact fraction, impacts/s, peak/mean contact force, whirl kind and speed);
* the share of time *any* node is in wellbore contact (the simulator's ``contact_fraction``);
* the bending-moment range at each stabiliser: the element end moment at the stabiliser node
  (element stiffness times the element's lateral DOFs, the bending rotations recovered from the
  recorded nodal displacements by static condensation, exact for the simulator's lateral block,
  which keeps every node's u_x, u_y and condenses the rotations), resolved in the collar's
  rotating frame (angle = the bit angle): its peak-to-peak is the cyclic bending a
  collar-fixed fibre sees (0 for forward synchronous whirl, large for backward whirl and
  rolling: the seed's "reverse bending");
* the axial metrics of the lumped model (axial-velocity amplitude, off-bottom fraction, ROP,
  stick-slip severity).

Failing metrics (:class:`~dfwopt.lateral.spec.LateralLimits`): contact fraction above its limit,
a whirl kind not allowed (backward, rolling and mixed by default) at any location, the
axial-velocity amplitude, and the bending-moment range when a limit is set; a diverged run
fails. Before any run: the BHA's critical WOB over W_0 (:mod:`dfwopt.models.fem.buckling`) must
reach ``min_buckling_margin`` (a buckled BHA lies on the wall whatever a finite run shows).

The simulated BHA is loaded as it drills: W_0 of ``[drilling.bha]`` at the bit and the weight
buoyed in ``[drilling] mud_density`` (the geometric stiffness in its K); the bit's bending
rotation then adds to the WOB's tilt (the simulator's ``tilt_feedback``, on with the
geometric stiffness).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dfwopt.sim import fem as FS
from dfwopt.models.fem.assembly import FEMModel, assemble
from dfwopt.models.drilling import Drilling
from dfwopt.core.units import rad_s_to_rpm
from dfwopt.analysis.whirl import whirl_metrics
from dfwopt.models.timoshenko import DOF_NAMES, element_matrices
from dfwopt.core.verdict import Check, Verdict
from dfwopt.models.fem.buckling import buckling_margin
from .model import LateralDesign, clearances, design_fem
from .spec import LateralSpec

__all__ = ["fem_lateral", "simulate_design", "verify_design", "RunMetrics", "DesignRuns",
           "LOCATIONS"]

LOCATIONS = ("cg", "bit")


def fem_lateral(spec: LateralSpec, drilling: Drilling) -> FS.FEMLateral:
    """The simulator's lateral physics from the ``[lateral]`` section."""
    D = spec.hole_diameter(drilling.pdc.radius)
    dmax = max(s.outer_diameter for s in spec.bha.sections)
    bc = spec.bit_clearance if spec.bit_clearance is not None else 0.5 * (D - dmax)
    return FS.FEMLateral(wellbore_diameter=D, bit_clearance=bc,
                         contact_stiffness=spec.contact_stiffness,
                         contact_damping=spec.contact_damping, wall_friction=spec.wall_friction,
                         friction_regularisation=spec.friction_regularisation,
                         eccentricity=spec.eccentricity,
                         unbalanced_sections=spec.unbalanced_sections,
                         wob_inclination=spec.wob_tilt)


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run (one design at one speed) over the steady window (module docstring)."""

    speed_rad_s: float
    diverged: bool
    contact_fraction: float                 #: any node in contact
    max_orbit_ratio: float                  #: largest orbit / clearance, any node
    worst_node: int
    locations: dict                         #: "cg" / "bit" / "worst" -> WhirlMetrics
    bending_moment_range_n_m: tuple         #: per stabiliser (rotating frame, peak-to-peak)
    axial_velocity_amplitude_m_per_s: float
    off_bottom_fraction: float
    mean_rop_m_per_s: float
    stick_slip_severity: float

    def to_dict(self) -> dict:
        fin = lambda x: float(x) if math.isfinite(x) else None      # noqa: E731
        return {"speed_rpm": rad_s_to_rpm(self.speed_rad_s), "diverged": self.diverged,
                "contact_fraction": fin(self.contact_fraction),
                "max_orbit_over_clearance": fin(self.max_orbit_ratio),
                "worst_node": self.worst_node,
                "locations": {k: v.to_dict() for k, v in self.locations.items()},
                "bending_moment_range_n_m": [fin(x) for x in self.bending_moment_range_n_m],
                "axial_velocity_amplitude_m_per_s": fin(self.axial_velocity_amplitude_m_per_s),
                "off_bottom_fraction": fin(self.off_bottom_fraction),
                "mean_rop_m_per_s": fin(self.mean_rop_m_per_s),
                "stick_slip_severity": fin(self.stick_slip_severity)}


@dataclass(frozen=True, eq=False)
class DesignRuns:
    """A design's simulation: the result (histories), its model and the per-run metrics."""

    design: LateralDesign
    model: FEMModel
    result: FS.FEMSimResult
    runs: tuple[RunMetrics, ...]
    wall_s: float
    simulated_s: float
    extra: dict = field(default_factory=dict)


def _rotations(model: FEMModel):
    """Static condensation of the lateral rotations on the nodal translations: returns
    ``(rot_idx, trans_idx, R)`` with ``theta = R u`` (model DOF indices)."""
    lat = np.flatnonzero(model.dof_direction == 2)
    names = [model.dof_labels[i].split(".")[1] for i in lat]
    node_dofs = [i for i, nm in zip(lat, names)
                 if model.dof_labels[i].startswith("node") and nm in ("u_x", "u_y")]
    # the proof masses' own lateral DOFs do not couple to the rotations (their springs act on
    # the node's translation), so they drop out of the condensation
    rot = [i for i, nm in zip(lat, names) if nm in ("theta_x", "theta_y")]
    R = -np.linalg.solve(model.K[np.ix_(rot, rot)], model.K[np.ix_(rot, node_dofs)])
    return np.array(rot), np.array(node_dofs), R


def bending_moment_ranges(model: FEMModel, x: np.ndarray, y: np.ndarray,
                          angle: np.ndarray) -> np.ndarray:
    """Peak-to-peak bending moment [N m] in the rotating frame at each stabiliser node.

    ``x``, ``y``: (n_nodes, K) lateral displacements of every node; ``angle``: (K,) the
    collar's rotation angle [rad]."""
    rot, trans, R = _rotations(model)
    pos = {int(d): k for k, d in enumerate(trans)}
    U = np.zeros((len(trans), x.shape[1]))
    for n in range(model.n_nodes):
        for j, arr in ((0, x), (1, y)):
            d = model.lateral_dofs[n, j]
            if d >= 0:
                U[pos[int(d)]] = arr[n]
    TH = R @ U
    full = np.zeros((model.n_dof, x.shape[1]))
    full[trans] = U
    full[rot] = TH
    z = model.node_depths
    secs = list(model.spec.sections) + list(model.spec.drill_pipe)
    tops = np.cumsum([s.length for s in secs])
    out = []
    for n in model.stabiliser_nodes:
        e = int(n) if n < model.n_nodes - 1 else int(n) - 1      # element (e, e+1)
        s = secs[int(min(np.searchsorted(tops, 0.5 * (z[e] + z[e + 1])), len(secs) - 1))]
        em = element_matrices(z[e + 1] - z[e], s.outer_diameter, s.inner_diameter,
                              s.youngs_modulus, s.shear_modulus, s.density, s.shear_coefficient)
        nodes = (e + 1, e)                                         # element node 1 = upper
        qe = np.zeros((12, x.shape[1]))
        for a, nd in enumerate(nodes):
            for b, nm in enumerate(DOF_NAMES):
                d = model.dof_map[nd, b]
                if d >= 0 and model.dof_direction[d] == 2:
                    qe[6 * a + b] = full[d]
        f = em.stiffness @ qe
        a = 0 if nodes[0] == n else 1
        Mx, My = f[6 * a + 3], f[6 * a + 4]
        # collar-fixed component: rotate by -angle
        Mr = Mx * np.cos(angle) + My * np.sin(angle)
        out.append(float(Mr.max() - Mr.min()))
    return np.array(out)


def simulate_design(spec: LateralSpec, drilling: Drilling, design: LateralDesign, speeds, *,
                    initial: str | None = None, t_end: float | None = None,
                    window: float | None = None, record_dt: float = 5e-3,
                    eccentricity: float | None = None, wob_tilt: float | None = None
                    ) -> DesignRuns:
    """Simulate a design at ``speeds`` [rad/s] (one batched call) and compute its metrics."""
    import time
    model = assemble(design_fem(spec, design, drilling.bha.static_load, drilling.mud_density))
    sm = FS.prepare(model, lateral=True)
    lat = fem_lateral(spec, drilling)
    T = spec.t_end if t_end is None else t_end
    win = spec.window if window is None else window
    sp = np.atleast_1d(np.asarray(speeds, float))
    t0 = time.perf_counter()
    res = FS.simulate(sm, drilling.pdc, sp, static_load=drilling.bha.static_load, lateral=lat,
                      eccentricity=eccentricity, wob_inclination=wob_tilt,
                      initial=spec.initial if initial is None else initial, ramp_s=spec.ramp,
                      t_end=T, window_s=win, record_nodes=np.arange(model.n_nodes),
                      record_dt=record_dt)
    wall = time.perf_counter() - t0
    runs = tuple(_run_metrics(spec, drilling, model, res, p, win) for p in range(sp.size))
    return DesignRuns(design, model, res, runs, wall, T * sp.size,
                      extra={"hole_diameter": lat.wellbore_diameter,
                             "bit_clearance": lat.bit_clearance, "window": win, "t_end": T,
                             "buckling": buckling_margin(model)})


def _run_metrics(spec, drilling, model, res, p, win) -> RunMetrics:
    c = clearances(model, spec.hole_diameter(drilling.pdc.radius))
    lat = fem_lateral(spec, drilling)
    c = c.copy()
    c[0] = lat.bit_clearance
    t = res.t
    w = t >= t[-1] - win - 1e-12
    m = res.metrics
    if res.diverged[p] or not np.all(np.isfinite(res.lateral_x[p][:, w])):
        nan = math.nan
        return RunMetrics(float(res.speed_rad_s[p]), True, math.inf, math.inf, -1, {}, (),
                          math.inf, math.inf, nan, math.inf)
    x, y, fc = res.lateral_x[p][:, w], res.lateral_y[p][:, w], res.contact_force[p][:, w]
    rho = np.hypot(x, y)
    ratio = (rho / c[:, None]).max(axis=1)
    worst = int(np.argmax(ratio))
    spin = res.spin[p][w]
    nodes = {"cg": model.node_at(spec.cg_depth), "bit": 0, "worst": worst}
    locs = {}
    for k, n in nodes.items():
        locs[k] = whirl_metrics(t[w], x[n], y[n], spin, c[n], 0.5 * model.node_outer_diameters[n],
                                contact_force=fc[n])
    bm = bending_moment_ranges(model, x, y, res.bit_angle[p][w])
    return RunMetrics(float(res.speed_rad_s[p]), False, float(res.contact_fraction[p]),
                      float(ratio.max()), worst, locs, tuple(map(float, bm)),
                      float(m.axial_velocity_amplitude_mm_per_s[p]) * 1e-3,
                      float(m.off_bottom_fraction[p]), float(m.mean_rop_m_per_s[p]),
                      float(m.stick_slip_severity[p]))


def verdict_of(spec: LateralSpec, runs: DesignRuns, name: str) -> Verdict:
    """The verdict of a simulated design (module docstring: failing metrics)."""
    lim = spec.limits
    checks, notes = [], []
    allowed = set(lim.allowed_whirl)
    b = runs.extra.get("buckling")
    if b is not None:
        checks.append(Check("buckling_margin", min(b.margin_ratio, 1e300),
                            spec.min_buckling_margin, "1", sense=">=", scenario="static"))
    for r in runs.runs:
        where = f"{rad_s_to_rpm(r.speed_rad_s):.4g} rpm"
        if r.diverged:
            notes.append(f"{where}: diverged")
            checks.append(Check(f"contact_fraction @ {where}", math.inf,
                                lim.max_contact_fraction, "1", scenario=spec.initial))
            continue
        checks.append(Check(f"contact_fraction @ {where}", r.contact_fraction,
                            lim.max_contact_fraction, "1", scenario=spec.initial))
        for loc, wm in r.locations.items():
            ok = 1.0 if wm.whirl in allowed else 0.0
            checks.append(Check(f"whirl_{wm.whirl}_allowed @ {where}, {loc}", ok, 1.0, "1",
                                sense=">=", scenario=spec.initial))
        checks.append(Check(f"axial_velocity_amplitude @ {where}",
                            r.axial_velocity_amplitude_m_per_s,
                            lim.max_axial_velocity_amplitude, "m_per_s", scenario=spec.initial))
        if lim.max_bending_moment_range is not None and r.bending_moment_range_n_m:
            checks.append(Check(f"bending_moment_range @ {where}",
                                max(r.bending_moment_range_n_m), lim.max_bending_moment_range,
                                "n_m", scenario=spec.initial))
    return Verdict(stage="lateral", candidate=name, checks=tuple(checks), diverged=bool(notes),
                   note="; ".join(notes))


def verify_design(spec: LateralSpec, drilling: Drilling, design: LateralDesign, speeds,
                  name: str, **kw) -> tuple[Verdict, DesignRuns]:
    """Simulate and judge one design at ``speeds`` [rad/s]."""
    runs = simulate_design(spec, drilling, design, speeds, **kw)
    return verdict_of(spec, runs, name), runs
