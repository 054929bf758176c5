"""Nonlinear verification of APMD candidates, on the drilling stages' one verification path
(:func:`dfwopt.verification.drilling.verify_by_simulation`'s machinery): every candidate,
its modules' loop as a linear actuator, under every scenario of ``[apmd.verification]`` in one
batched simulator call; every configured limit is checked, and this stage adds its bearing
checks (relative displacement within the catcher clearance, coil current within I_sat).

Default scenarios (no ``[apmd.verification.scenarios]`` table): ``steady`` (the small kick
``small_kick_velocity``), ``kick`` (the design disturbance ``kick_velocity``) and, with
``startup_check``, a ``startup`` that is simulated and reported but is not a pass criterion.

On a FEM ``[drilling] model`` (:func:`verify_apmd_fem`) the same scenarios and limits run on
the coupled simulator (:mod:`dfwopt.sim.coupled`, axial-torsional): each candidate's
``n_modules`` modules are :class:`~dfwopt.sim.coupled.RotorModule` (:func:`rotor_modules`: the
seed rotor's geometry at the module mass, :func:`dfwopt.apmd.spec.module_rotor`, stacked by
``[apmd] module_depth`` / ``module_spacing``), their axial loops on the candidate's gains and
their radial loops on ``[amb]``'s, and the bearing checks read the rotors' axial peaks (max
over the modules) and their touchdowns on the catcher bearings.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..amb.spec import AMBSpec
from dfwopt.verification.disturbances import (LargeKick, Scenarios, Startup, SteadyKick,
    run_scenarios)
from dfwopt.models.lumped.params import BHA
from dfwopt.models.bits import PDCBit
from dfwopt.verification.drilling import verdicts_of
from dfwopt.core.verdict import Check
from .model import fixed_base_matrix, loop_response, proof_masses
from .spec import APMDSpec, module_depths, module_rotor

__all__ = ["verify_apmd_candidates", "verify_apmd_fem", "rotor_modules", "default_scenarios",
           "FEM_STEP"]

#: The FEM step of the APMD's coupled runs [s]. The rotors' loops step first over each FEM step
#: on the collar's motion predicted to second order, and their force acts through the same step
#: (:mod:`dfwopt.sim.coupled`; a force one step late had added damping of first order in the
#: step: 2.0e-5 m/s at 2 ms against 1.08e-4 at 31.25 us). Measured on the light BHA
#: (apmd_light_bha on fem_bha, 8 modules at G_p 1.006, G_d 3.0e-3 s, the 1 mm/s kick with the
#: modules moving with the collar, 10.6 s): the steady window's axial velocity amplitude
#: 1.03e-4 m/s at fem_sim's default 2 ms step, 1.00e-4 at 1 ms, 0.99e-4 at 250 us, 1.06e-4 at
#: 125 us, 1.10e-4 at 31.25 us, against the lumped model's 1.12e-4 on its rigid collar (growth
#: 0.41, 0.40, 0.40, 0.41, 0.42 against 0.43): this marginal design's decaying bounce moves by a
#: few per cent with the step below 2 ms; 125 us is within 4 % of 31.25 us at a quarter of its
#: cost.
FEM_STEP = 1.25e-4


def default_scenarios(spec: APMDSpec) -> Scenarios:
    """The APMD stage's disturbance set when its verification table names none."""
    return Scenarios(steady=SteadyKick(velocity=spec.small_kick_velocity),
                     kick=LargeKick(velocity=spec.kick_velocity),
                     startup=Startup(required=False) if spec.startup_check else None)


def verify_apmd_candidates(spec: APMDSpec, amb: AMBSpec, bha: BHA, bit: PDCBit, speed: float,
                           k_c: float, candidates, *, quick: bool = False):
    """Nonlinear verification of each candidate (module docstring). Returns
    ``(verdicts, metrics, histories)``; ``histories[name]`` is the SimResult of its runs, in
    the order of the scenarios (default: steady, kick[, startup])."""
    cands = list(candidates)
    pms = [proof_masses(c.loop, c.n_modules, c.module_mass) for c in cands]
    lam = max(float(np.abs(np.linalg.eigvals(fixed_base_matrix(c.loop, c.module_mass))).max())
              for c in cands)
    dt = min(2e-3, 1.0 / lam)
    runs = run_scenarios(bha, bit, pms, [(speed, k_c)], spec.verification,
                         default=default_scenarios(spec),
                         abscissa=[c.abscissa for c in cands],
                         time_scale=0.5 if quick else 1.0, dt=dt, record=True,
                         record_dt=max(dt, 5e-4))
    res = runs.result
    peaks = {}

    def bearing(i, c):
        if i not in peaks:
            rel = np.nan_to_num(res.proof_mass_displacement[i, 0], nan=np.inf)
            finite = np.isfinite(rel)
            cur, volt = loop_response(cands[c].loop, res.t, np.where(finite, rel, 0.0))
            peak_r = float(np.max(np.abs(rel)))
            ok = finite.all()
            peaks[i] = (peak_r, float(np.max(np.abs(cur))) if ok else math.inf,
                        float(np.max(np.abs(volt))) if ok else math.inf,
                        float(np.mean(np.abs(volt) > amb.voltage_limit)))
        return peaks[i]

    def extra(runs_, c, o, s):
        peak_r, peak_i, _, _ = bearing(runs_.index(c, o, s), c)
        scen = runs_.scenarios[s][0]
        return [Check("relative_displacement", peak_r, amb.catcher_clearance, "m",
                      scenario=scen),
                Check("coil_current", peak_i, amb.current_limit, "a", scenario=scen)]

    verdicts = verdicts_of(runs, spec.verification, stage="apmd",
                           names=[c.name for c in cands], extra_checks=extra)
    m = res.metrics
    metrics, hist = {}, {}
    S = len(runs.scenarios)
    for c, cand in enumerate(cands):
        md = {}
        for s, (label, _) in enumerate(runs.scenarios):
            i = runs.index(c, 0, s)
            peak_r, peak_i, peak_v, sat = bearing(i, c)
            md[label] = {**_drilling_metrics(m, i),
                         "peak_relative_displacement_m": peak_r, "peak_current_a": peak_i,
                         "peak_voltage_v": peak_v, "voltage_saturated_fraction": sat}
        metrics[cand.name] = {"simulated": md, "simulated_time_s": runs.t_end_s}
        hist[cand.name] = res.take(slice(runs.index(c, 0, 0), runs.index(c, 0, 0) + S))
    return verdicts, metrics, hist


def _drilling_metrics(m, i: int) -> dict:
    """Run ``i``'s drilling metrics (a :class:`~dfwopt.sim.metrics.Metrics`), SI."""
    return {"axial_velocity_amplitude_m_per_s": float(m.axial_velocity_amplitude_mm_per_s[i])
            * 1e-3, "stick_slip_severity": float(m.stick_slip_severity[i]),
            "off_bottom_fraction": float(m.off_bottom_fraction[i]),
            "off_bottom_time_s": float(m.off_bottom_time_s[i]),
            "amplitude_growth": float(m.amplitude_growth[i])}


def rotor_modules(spec: APMDSpec, amb: AMBSpec, cand) -> tuple:
    """The ``cand.n_modules`` modules of a candidate in the collar (SI): rigid rotors of the
    module mass (:func:`~dfwopt.apmd.spec.module_rotor`) at :func:`~dfwopt.apmd.spec.module_depths`,
    the candidate's axial gains, ``[amb]``'s radial gains, spin speed, unbalance eccentricity,
    voltage and current limits; no cross-coupled stiffness and no sensor noise (the AMB
    stage's nominal scenario)."""
    from dfwopt.models.rotor.loop import axis_params
    from dfwopt.sim.coupled import RotorModule
    rotor = module_rotor(cand.module_mass)
    radial = axis_params(amb, "radial")
    axial = axis_params(amb, "axial", cand.gp, cand.gd)
    return tuple(RotorModule(rotor, d, radial, axial, amb.spin_speed,
                             eccentricity=amb.eccentricity, v_sat=amb.voltage_limit,
                             i_sat=amb.current_limit)
                 for d in module_depths(spec, cand.n_modules))


def verify_apmd_fem(spec: APMDSpec, amb: AMBSpec, drilling, bit: PDCBit, speed: float,
                    k_c: float, candidates, *, quick: bool = False):
    """The candidates on the problem's FEM (module docstring): the scenarios of
    :func:`default_scenarios` / ``[apmd.verification]`` and its limits, plus the bearing
    checks per required run: the axial relative displacement within the catcher clearance,
    the axial coil current within I_sat (the simulated current is held at +-I_sat, so the
    amplifier's saturation is in the run and its time is reported), no module touched down
    (a rotor passing the clearance is on its catcher bearings and leaves the loop).

    Returns ``(verdicts, metrics, info)``: ``metrics[name]`` the per-scenario metrics
    (``simulated``), ``simulated_time_s`` and ``module_depths_m``; ``info`` the model, the
    modules' stack, the touchdown threshold [m] and the wall time [s]."""
    cands = list(candidates)
    mods = [rotor_modules(spec, amb, c) for c in cands]
    t0 = time.perf_counter()
    runs = run_scenarios(drilling.bha, bit, mods, [(speed, k_c)], spec.verification,
                         default=default_scenarios(spec), abscissa=[c.abscissa for c in cands],
                         time_scale=0.5 if quick else 1.0, dt=FEM_STEP, drilling=drilling,
                         touchdown_at=amb.catcher_clearance)
    wall = time.perf_counter() - t0
    res = runs.result

    def extra(runs_, c, o, s):
        i, scen = runs_.index(c, o, s), runs_.scenarios[s][0]
        return [Check("relative_displacement", res.peak_axial_displacement_m[i],
                      amb.catcher_clearance, "m", scenario=scen),
                Check("coil_current", res.peak_axial_current_a[i], amb.current_limit, "a",
                      scenario=scen),
                Check("touchdown", res.touchdown_count[i], 0.0, "", scenario=scen)]

    verdicts = verdicts_of(runs, spec.verification, stage="apmd",
                           names=[c.name for c in cands], extra_checks=extra)
    m = res.metrics
    metrics = {}
    fin = lambda x: float(x) if math.isfinite(x) else None      # noqa: E731
    for c, cand in enumerate(cands):
        md = {}
        for s, (label, _) in enumerate(runs.scenarios):
            i = runs.index(c, 0, s)
            if i in (runs.unsupported or {}):
                continue
            md[label] = {**_drilling_metrics(m, i),
                         "peak_relative_displacement_m": float(res.peak_axial_displacement_m[i]),
                         "peak_current_a": float(res.peak_axial_current_a[i]),
                         "peak_voltage_demand_v": float(res.peak_axial_voltage_demand_v[i]),
                         "peak_orbit_m": float(res.peak_orbit_m[i]),
                         "saturation_time_s": float(res.saturation_time_s[i]),
                         "touchdown_time_s": fin(res.touchdown_time_s[i]),
                         "touchdown_count": int(res.touchdown_count[i]),
                         "status": res.status_text(i)}
        metrics[cand.name] = {"simulated": md, "simulated_time_s": runs.t_end_s,
                              "module_depths_m": [m_.depth for m_ in mods[c]]}
    # the FEM's rotors start moving with the collar; a lumped kick scenario whose sprung
    # masses are kicked otherwise starts the two models apart
    apart = [n for n, sc in runs.scenarios if isinstance(sc, SteadyKick) and
             (-sc.velocity if sc.sprung_velocity is None else sc.sprung_velocity) != sc.velocity]
    info = {"model": drilling.model, "step_s": FEM_STEP, "module_depth_m": spec.module_depth,
            "lumped_start_differs": apart,
            "module_spacing_m": spec.module_spacing,
            "module_length_m": float(module_rotor(1.0).length),
            "touchdown_at_m": amb.catcher_clearance, "simulated_time_s": runs.t_end_s,
            "wall_time_s": wall}
    return verdicts, metrics, info
