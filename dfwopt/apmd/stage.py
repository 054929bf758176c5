"""The pipeline's apmd stage (:func:`run`, the contract of :mod:`dfwopt.core.stage`): the design
disturbance, the search, the seed's design beside it, the verification of every candidate and
the figures of its histories (:func:`run_apmd_stage`). It never raises on a failed
verification: a result with no passing candidate has ``design`` None and every verdict.

On a FEM ``[drilling] model`` the verdicts that decide are the FEM's (the modules in the
collar, :func:`~dfwopt.apmd.verification.verify_apmd_fem`); the lumped verification of the
same candidates runs too (its histories draw the figures) and is kept beside them."""
from __future__ import annotations

from dataclasses import replace
import time
from pathlib import Path

import numpy as np

from .. import search
from ..amb.spec import AMBSpec
from dfwopt.core.stage import StageOutcome
from dfwopt.models.lumped.linear import onset_frequency, onset_speed_rpm
from dfwopt.sim.metrics import dominant_frequency
from dfwopt.core.units import rpm_to_rad_s
from .figures import draw_figures
from .model import apmd_abscissa, module_loop
from .result import APMDCandidate, APMDResult
from .search import open_apmd_study, search_apmd
from .spec import APMDSpec
from .verification import default_scenarios, verify_apmd_candidates, verify_apmd_fem

__all__ = ["run", "run_apmd_stage", "seed_candidate"]


def run(problem, earlier, ctx) -> StageOutcome[APMDResult]:
    """The stage contract: the ``[apmd]`` section on the ``[drilling]`` and ``[amb]`` sections,
    modules of the sized rotor's mass (``earlier["sizing"]``) unless the section gives one."""
    m = earlier["sizing"].result.flywheel.mass
    res = run_apmd_stage(problem.apmd, problem.drilling, problem.amb, m, out_dir=ctx.out_dir,
                         storage=ctx.storage, seed=ctx.seed, quick=ctx.quick,
                         progress=ctx.log.enabled)
    return StageOutcome("apmd", res)


def seed_candidate(spec: APMDSpec, amb: AMBSpec, module_mass, Mb, k_c, tau) -> APMDCandidate:
    """The seed's design (sec 5.5): ``spec.seed_modules`` modules on the ``[amb]`` axial gains."""
    loop = module_loop(amb, amb.axial.proportional_gain, amb.axial.derivative_gain)
    a = apmd_abscissa(Mb, k_c, tau, spec.seed_modules, module_mass, loop)
    return APMDCandidate("seed_design", spec.seed_modules, amb.axial.proportional_gain,
                         amb.axial.derivative_gain, module_mass, a,
                         f"seed sec 5.5: {spec.seed_modules} modules on the amb section's axial "
                         "gains (Table 5.7)", loop)


def run_apmd_stage(spec: APMDSpec, drilling, amb: AMBSpec | None, module_mass: float, *,
                   out_dir, storage: str | None = None, seed: int = 0, quick: bool = False,
                   progress: bool = True) -> APMDResult:
    """The APMD stage: search, then verify every candidate (:mod:`dfwopt.apmd`), then draw the
    figures (``apmd_velocities.png``, ``apmd_amb.png`` in ``out_dir``).

    Returns the result whether or not a candidate passed (``result.design`` is None when none
    did; the pipeline then exits 1 with every candidate's failing checks).
    """
    from dfwopt.sim.lumped import simulate
    search.require_pdc(drilling, "apmd")
    amb = amb or AMBSpec()
    bha = drilling.bha
    bit = drilling.pdc if spec.formation_stiffness is None else \
        drilling.pdc.with_stiffness(spec.formation_stiffness)
    k_c, w = bit.k_c, spec.speed
    tau = bit.delay(w)
    m1 = spec.module_mass or module_mass
    out_dir = Path(out_dir)
    # the design disturbance: the bare BHA's bit-bounce at the design point
    bare = simulate(bha, bit, [w], formation_stiffness=k_c, t_end=spec.t_end * (0.5 if quick
                                                                                 else 1.0))
    omega_d = dominant_frequency(bare.t, bare.axial_velocity[0], 5.0)
    if not (np.isfinite(omega_d) and omega_d > 0):
        omega_d = float(onset_frequency(k_c, bha.mass))
    bare_a = apmd_abscissa(bha.mass, k_c, tau, 0, m1, None)
    url = storage or search.sqlite_url(out_dir / "apmd.db")
    with search.quiet_optuna():
        st, name, n_trials = open_apmd_study(spec, drilling, amb, m1, omega_d, url, seed=seed,
                                             quick=quick)
        found, n_max = search_apmd(spec, amb, bha.mass, k_c, tau, m1, omega_d, study=st,
                                   n_trials=n_trials, progress=progress)
    seed_c = seed_candidate(spec, amb, m1, bha.mass, k_c, tau)
    cands = found + [seed_c]
    t0 = time.perf_counter()
    verdicts, metrics, hist = verify_apmd_candidates(spec, amb, bha, bit, w, k_c, cands,
                                                     quick=quick)
    lumped_wall = time.perf_counter() - t0
    lumped_verdicts, fem_metrics, fem_info = (), {}, {}
    if drilling.model != "lumped":
        lumped_verdicts = tuple(verdicts)
        verdicts, fem_metrics, fem_info = verify_apmd_fem(spec, amb, drilling, bit, w, k_c,
                                                          cands, quick=quick)
        fem_info["lumped_wall_time_s"] = lumped_wall
    best = next((c for c, v in zip(cands, verdicts) if v.passed), None)
    onset = lambda m: rpm_to_rad_s(float(onset_speed_rpm(k_c, m, bit.n_blades)))  # noqa: E731
    scen = tuple((n, bool(sc.required))
                 for n, sc in spec.verification.scenario_items(default_scenarios(spec)))
    res = APMDResult(best, tuple(cands), tuple(verdicts), bare_a,
                      float(bare.metrics.axial_velocity_amplitude_mm_per_s[0]) * 1e-3,
                      float(omega_d), (w, k_c), bha.mass, metrics,
                      {"name": name, "storage": search.masked_url(url),
                       "n_trials": len(st.trials), "max_modules_in_budget": n_max},
                      spec.verification.max_axial_velocity_amplitude, margin=spec.margin,
                      onset_speed=onset(bha.mass),
                      onset_speed_seed_rigid=onset(bha.mass + spec.seed_modules * m1),
                      catcher_clearance=amb.catcher_clearance, current_limit=amb.current_limit,
                      voltage_limit=amb.voltage_limit, bare_history=bare, histories=hist,
                      scenarios=scen, model=drilling.model, lumped_verdicts=lumped_verdicts,
                      fem_metrics=fem_metrics, fem_info=fem_info)
    try:
        return replace(res, figures=draw_figures(res, out_dir))
    except Exception as exc:  # noqa: BLE001 - a figure never costs the design
        return replace(res, figure_error=str(exc))
