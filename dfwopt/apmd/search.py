"""The APMD search: optuna (TPE) over the number of modules and the axial gains (sampled as the
module's natural frequency on its equivalent bearing and its damping ratio), on the spectral
abscissa of the BHA + modules delay model, with the mass budget, the loop's fixed-base decay
rate, the catcher clearance and the coil current as constraints (:func:`linear_objective`).
The shared optuna machinery (storage, resume, sampler, study name) is :mod:`dfwopt.search`.
"""
from __future__ import annotations

import math

import numpy as np
from optuna.distributions import FloatDistribution, IntDistribution

from .. import search
from ..amb.spec import AMBSpec
from dfwopt.core.schema import to_plain, without_none
from .model import apmd_abscissa, fixed_base_matrix, gains_for, module_loop, transmissibility
from .result import APMDCandidate
from .spec import APMDSpec

__all__ = ["max_modules", "design_space", "linear_objective", "rank_trials", "search_apmd",
           "open_apmd_study", "objective_point", "run_worker"]

#: quick: a fifth of the trials, at least 40
_QUICK = dict(divisor=5, least=40)


def max_modules(spec: APMDSpec, bha_mass: float, module_mass: float) -> int:
    """Most modules the search may take: ``max_modules`` and the mass budget (at least one)."""
    return max(1, min(spec.max_modules, int(spec.max_mass_ratio * bha_mass // module_mass)))


def design_space(spec: APMDSpec, n_max: int) -> dict:
    return {"n_modules": IntDistribution(1, n_max),
            "natural_frequency": FloatDistribution(*spec.natural_frequency_range, log=True),
            "damping_ratio": FloatDistribution(*spec.damping_ratio_range, log=True)}


def linear_objective(spec: APMDSpec, amb: AMBSpec, Mb: float, k_c: float, tau: float,
                     module_mass: float, omega_d: float):
    """The batched objective of :func:`dfwopt.search.run_trials`: the spectral abscissa
    (minimise) and the constraints (<= 0 feasible): the loop's fixed-base decay rate, relative
    displacement and coil current under the design disturbance (``kick_velocity`` at the bare
    BHA's dominant frequency ``omega_d``). The mass budget is the space's bound on modules."""
    x_amp = spec.kick_velocity / omega_d

    def evaluate(params):
        out = []
        for p in params:
            loop = module_loop(amb, *gains_for(amb, module_mass, p["natural_frequency"],
                                               p["damping_ratio"]))
            fb = float(np.linalg.eigvals(fixed_base_matrix(loop, module_mass)).real.max())
            r_x, i_x, _ = transmissibility(loop, module_mass, omega_d)
            cons = {"loop_decay": (fb + spec.loop_decay_rate) / max(spec.loop_decay_rate, 1.0),
                    "clearance": (r_x * x_amp - amb.catcher_clearance) / amb.catcher_clearance,
                    "current": (i_x * x_amp - amb.current_limit) / amb.current_limit}
            if loop.stiffness <= 0 or fb >= 0:
                a = 10.0 + max(fb, 0.0)          # unstable module: a finite, poor value
            else:
                try:
                    a = apmd_abscissa(Mb, k_c, tau, p["n_modules"], module_mass, loop)
                except np.linalg.LinAlgError:   # the root refinement broke down: told FAILED
                    a = math.inf
            out.append(([a], cons))
        return out

    return evaluate


def rank_trials(spec: APMDSpec, amb: AMBSpec, module_mass: float, trials) -> list[APMDCandidate]:
    """The ``n_verify`` candidates, best first: feasible trials that reach the margin with the
    fewest modules, then the largest margin; then the feasible rest by abscissa; distinct."""
    ranked = []
    for t in trials:
        if t.value is None or not np.isfinite(t.value):
            continue
        if all(c <= 0 for c in (t.constraints or {}).values()):
            ranked.append(t)
    good = [t for t in ranked if t.value <= -spec.margin]
    # the fewest modules that reach the margin, then the largest margin
    good.sort(key=lambda t: (t.params["n_modules"], t.value))
    rest = sorted((t for t in ranked if t.value > -spec.margin), key=lambda t: t.value)
    picks, seen = [], set()
    for t in good + rest:
        key = (t.params["n_modules"], round(math.log(t.params["natural_frequency"]), 2),
               round(math.log(t.params["damping_ratio"]), 1))
        if key in seen:
            continue
        seen.add(key)
        picks.append(t)
        if len(picks) >= spec.n_verify:
            break
    out = []
    for t in picks:
        gp, gd = gains_for(amb, module_mass, t.params["natural_frequency"],
                           t.params["damping_ratio"])
        out.append(APMDCandidate(f"trial_{t.number}", int(t.params["n_modules"]), gp, gd,
                                 module_mass, float(t.value), f"optuna trial {t.number}",
                                 module_loop(amb, gp, gd)))
    return out


def search_apmd(spec: APMDSpec, amb: AMBSpec, Mb: float, k_c: float, tau: float,
                module_mass: float, omega_d: float, *, study, n_trials: int,
                progress: bool = True):
    """Run ``study`` to ``n_trials`` trials and rank them; returns ``(candidates, n_max)``."""
    n_max = max_modules(spec, Mb, module_mass)
    search.run_trials(study, design_space(spec, n_max),
                      linear_objective(spec, amb, Mb, k_c, tau, module_mass, omega_d),
                      target=n_trials, progress=progress, desc="apmd",
                      shown=("best abscissa", "1/s", "+.3f"))
    return rank_trials(spec, amb, module_mass, study.get_trials(deepcopy=False)), n_max


def open_apmd_study(spec: APMDSpec, drilling, amb: AMBSpec, module_mass: float,
                    omega_d: float, storage_url: str, *, seed: int = 0, quick: bool = False):
    """Create or resume the study of this problem; returns ``(study, name, n_trials)``.

    The problem (the sections, the module mass, the design disturbance's frequency) is stored in
    the study, so that workers can join it (:func:`run_worker`, ``dfwopt worker``)."""
    problem = {"dfwopt": "apmd/1", "spec": to_plain(spec), "drilling": to_plain(drilling),
               "amb": to_plain(amb), "module_mass": module_mass, "seed": seed,
               "quick": quick, "omega_d": round(float(omega_d), 6)}
    problem["spec"].pop("n_trials")
    for k in ("module_depth", "module_spacing"):   # the FEM verification's, not the search's
        problem["spec"].pop(k)
    name = search.hashed_study_name("apmd", problem)
    st = search.open_study(name, search.open_storage(storage_url), directions=["minimize"],
                           sampler=search.tpe_sampler(seed), problem=problem)
    target = search.trial_target(spec.n_trials, quick, **_QUICK)
    st.set_user_attr("dfwopt_target", target)
    if _OMEGA_ATTR not in st.user_attrs:        # the exact value the objective uses
        st.set_user_attr(_OMEGA_ATTR, float(omega_d))
    return st, name, target


_OMEGA_ATTR = "dfwopt_omega_d"


def objective_point(spec: APMDSpec, drilling) -> tuple[float, float, float]:
    """``(BHA mass [kg], k_c [N/m], delay [s])`` of the objective at the design point (as the
    stage computes them)."""
    bit = drilling.pdc if spec.formation_stiffness is None else \
        drilling.pdc.with_stiffness(spec.formation_stiffness)
    return drilling.bha.mass, bit.k_c, bit.delay(spec.speed)


def run_worker(study: str, storage: str, n_trials: int | None = None, *,
               seed: int | None = None, progress: bool = True) -> int:
    """Join an apmd study as a worker (its problem is read from the study: a worker on another
    machine needs only the storage URL and the study name); runs ``n_trials`` trials or, by
    default, until the study holds its target; returns the trials this worker finished."""
    import os

    from dfwopt.models.drilling import Drilling
    from dfwopt.core.schema import build
    with search.quiet_optuna():
        s = search.load_worker_study(study, storage)
        prob = search.problem_of(s)
        if prob.get("dfwopt") != "apmd/1":
            raise ValueError(f"study {study!r} is not a dfwopt apmd study")
        where = f"<study {study}>"
        spec = build(APMDSpec, without_none(prob["spec"]), where, "apmd")
        drilling = build(Drilling, prob["drilling"], where, "drilling")
        amb = build(AMBSpec, without_none(prob["amb"]), where, "amb")
        Mb, k_c, tau = objective_point(spec, drilling)
        m1 = float(prob["module_mass"])
        omega_d = float(s.user_attrs.get(_OMEGA_ATTR, prob["omega_d"]))
        s.sampler = search.tpe_sampler(seed if seed is not None else search.derived_seed(
            prob["seed"], search.n_done(s), os.getpid()))
        target = None if n_trials is not None else int(s.user_attrs.get("dfwopt_target", 0))
        return search.run_trials(s, design_space(spec, max_modules(spec, Mb, m1)),
                                 linear_objective(spec, amb, Mb, k_c, tau, m1, omega_d),
                                 n_trials=n_trials, target=target, progress=progress,
                                 desc=f"worker {study}")


