"""The accepted gain set's levitation scenarios (seed sec 5.4) on the rotor inside the FEM BHA
(:mod:`dfwopt.sim.coupled`; docs/theory/coupled.md), beside the lumped-motion verification.

The AMB stage verifies its gains on the stator motion of the lumped drillstring (one motion at
both bearings: the lumped collar is rigid). On a FEM ``[drilling] model`` the same scenarios
(gains, cross-coupling, noise) then run with the rotor hung at ``[amb] module_depth`` in the FEM
string drilling the stage's roller-cone case (``amb.top_drive_speed``,
``amb.formation_stiffness``, the ``[drilling]`` W_0), the bearing forces acting both ways, twice
on the same drilling: with the collar's own motion at the two bearing stations, and with both
bearings on the translation of the node at the rotor's centre of mass (a rigid collar). The
difference is what the collar's tilt and bending between the bearings add to the relative orbit.
Every scenario runs in one batched call per collar.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from dfwopt.models.drilling import fem_spec
from dfwopt.models.rotor.loop import axis_params
from dfwopt.sim import coupled
from dfwopt.sim import fem as fem_sim
from .search import Candidate
from .spec import AMBSpec
from .verification import scenario_settings

__all__ = ["fem_levitation", "QUICK_FEM_DURATION_S"]

#: simulated time per scenario of a quick run [s]
QUICK_FEM_DURATION_S = 0.2


def _modules(spec: AMBSpec, rotor, cand: Candidate):
    """The module and, per scenario, its loop settings (:func:`scenario_settings`)."""
    mod = coupled.RotorModule(rotor, spec.module_depth, axis_params(spec, "radial", *cand.radial),
                              axis_params(spec, "axial", *cand.axial), spec.spin_speed,
                              eccentricity=spec.eccentricity, v_sat=spec.voltage_limit,
                              i_sat=spec.current_limit)
    settings = []
    for sc in spec.scenarios:
        st = scenario_settings(spec, sc, cand)
        settings.append([(axis_params(spec, "radial", *st["radial"]),
                          axis_params(spec, "axial", *st["axial"]),
                          st["cross_coupled_stiffness"], st["noise_rms"])])
    return mod, settings


def fem_levitation(spec: AMBSpec, rotor, cand: Candidate, drilling, *,
                   quick: bool = False) -> dict:
    """Every scenario of ``spec`` for gain set ``cand`` on ``rotor`` (as the stage verified it,
    reduced) inside the FEM of ``drilling`` (module docstring).

    Returns the ``amb.fem_levitation`` record: the model, the module's depth and its bearing
    stations [m above the bit], the simulated time and the steps, and per scenario the
    levitation metrics (:meth:`dfwopt.sim.coupled.CoupledResult.metrics`) on the FEM collar
    (``fem_collar``) and on the rigid collar (``rigid_collar``), with ``inside_clearance``.

    Raises
    ------
    ValueError
        ``drilling.model`` is not a FEM, or the module does not fit in the string (the message
        names ``amb.module_depth``).
    """
    if drilling.model == "lumped":
        raise ValueError("drilling.model: the FEM levitation needs a FEM model")
    mod, settings = _modules(spec, rotor, cand)
    a, b = mod.stations()
    top = fem_spec(drilling).length
    if b < 0 or a > top:
        raise ValueError(f"amb.module_depth: {spec.module_depth:g} m puts the bearings at "
                         f"{b:.3g}-{a:.3g} m, outside the string (0-{top:.4g} m above the bit)")
    model = drilling.fem_model()
    sm = fem_sim.prepare(model, cutoff_hz=drilling.fem.cutoff, lateral=True)
    bit = replace(drilling.roller_cone, formation_stiffness=spec.formation_stiffness)
    duration = min(spec.duration, QUICK_FEM_DURATION_S) if quick else spec.duration
    S = len(spec.scenarios)
    # the loops at the stage's own levitation step throughout (its saturation and peaks as the
    # lumped-motion verification resolves them)
    kw = dict(modules=[mod], module_settings=settings, seed=spec.seed,
              rotor_step=spec.time_step, fine_step=spec.time_step,
              stop_at=10.0 * spec.catcher_clearance, lateral=True, t_end=duration,
              static_load=drilling.bha.static_load, record=False)
    runs = {c: coupled.simulate(sm, bit, [spec.top_drive_speed] * S, collar=c, **kw)
            for c in coupled.COLLARS}
    out = {}
    for i, sc in enumerate(spec.scenarios):
        m = {("fem_collar" if c == "fem" else "rigid_collar"): r.metrics(i, 0)
             for c, r in runs.items()}
        for v in m.values():
            v["inside_clearance"] = bool(v["peak_relative_displacement_m"]
                                         < spec.catcher_clearance and not v["touchdown"])
        out[sc] = m
    r = runs["fem"]
    return {"model": drilling.model, "module_depth_m": float(spec.module_depth),
            "stations_m": {"a": float(a), "b": float(b)}, "simulated_time_s": float(duration),
            "fem_step_s": float(r.fem.dt), "rotor_step_s": float(r.rotor_step),
            "top_drive_speed_rad_per_s": float(spec.top_drive_speed),
            "formation_stiffness_n_per_m": float(spec.formation_stiffness),
            "catcher_clearance_m": float(spec.catcher_clearance),
            "bha_max_lateral_m": float(np.max(r.fem.max_lateral_m)),
            "scenarios": out}
