"""Time-domain verification of drillstring candidates (PPMD designs) by the nonlinear simulator.

Near the onset of bit-bounce the drilling model is bistable: a design can be stable for small
disturbances and still sustain a large limit cycle. A candidate therefore passes only if the
vibration dies out from BOTH

* ``steady``: the steady drilling state plus a small axial velocity kick
  (``perturbation_m_per_s``, default 1 mm/s: about 40 % of the velocity amplitude at which
  the bit first leaves the bottom, so still the linear regime), and
* ``startup``: a realistic large disturbance, the bit at rest on a flat bottom with W_0 applied
  and the top drive ramped from rest to speed over ``ramp_s`` (the restart after a connection,
  which passes through the low speeds that bounce, seed sec 5.2).

Every candidate is run at every operating point from both starts in ONE batched call of
:func:`dfwopt.drillstring.sim.simulate`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..schema import q
from ..verify import Check, Verdict
from .params import BHA, PPMD, PDCBit, RollerConeBit, rad_s_to_rpm
from .sim import LinearActuator, ProofMasses, simulate

__all__ = ["VibrationThresholds", "verify_candidates", "onset_speed", "SCENARIOS"]

SCENARIOS = ("steady", "startup")


@dataclass(frozen=True)
class VibrationThresholds:
    """Limits a verified design must meet in the steady window of every scenario (a problem-file
    section, e.g. ``[ppmd.verification]``)."""

    max_axial_velocity_amplitude: float = q("m/s", 1e-3, doc="axial velocity amplitude "
                                            "(half peak-to-peak) of the collar")
    max_stick_slip_severity: float = q("1", 0.1, ge=0.0, doc="(max-min)/(2 mean) bit speed")
    max_off_bottom_fraction: float = q("1", 0.0, ge=0.0, doc="fraction of time off bottom")
    max_amplitude_growth: float = q("1", 1.05, doc="amplitude over the window's second half / "
                                    "first half (both floored at 1e-3 mm/s); a forced periodic "
                                    "response gives 1, 1.05 over 2.5 s is growth of 0.02 /s")


def _stack_proof_masses(cands, repeat):
    """One ProofMasses with (P, M) arrays from per-candidate ones with (M_c,) arrays.

    Candidates with fewer modules (or actuator states) are padded with inert ones: a 1 kg
    mass with no spring, damper or actuator force, which moves freely and acts on nothing."""
    M = max(np.size(c.mass) for c in cands)
    na = max((np.shape(c.actuator.A)[-1] for c in cands if c.actuator is not None), default=0)
    P = len(cands) * repeat
    mass, k, c_ = np.ones((P, M)), np.zeros((P, M)), np.zeros((P, M))
    A, B, C = np.zeros((P, M, na, na)), np.zeros((P, M, na, 2)), np.zeros((P, M, na))
    D, fmax = np.zeros((P, M, 2)), np.full((P, M), np.inf)
    for i, cand in enumerate(cands):
        rows = slice(i * repeat, (i + 1) * repeat)
        m = np.size(cand.mass)
        mass[rows, :m] = np.asarray(cand.mass, float)
        k[rows, :m] = np.asarray(cand.stiffness, float)
        c_[rows, :m] = np.asarray(cand.damping, float)
        act = cand.actuator
        if act is not None:
            n = np.shape(act.A)[-1]
            A[rows, :m, :n, :n] = np.broadcast_to(np.asarray(act.A, float), (m, n, n))
            B[rows, :m, :n, :] = np.broadcast_to(np.asarray(act.B, float), (m, n, 2))
            C[rows, :m, :n] = np.broadcast_to(np.asarray(act.C, float), (m, n))
            D[rows, :m, :] = np.broadcast_to(np.asarray(act.D, float), (m, 2))
            fmax[rows, :m] = np.broadcast_to(np.asarray(act.force_limit, float), (m,))
    actuator = LinearActuator(A, B, C, D, fmax) if na or any(
        c.actuator is not None for c in cands) else None
    return ProofMasses(mass, k, c_, actuator=actuator)


def _describe_point(speed_rad_s, k_c):
    return f"{rad_s_to_rpm(speed_rad_s):.4g} rpm, k_c {k_c / 1e6:.4g} MN/m"


def verify_candidates(bha: BHA, bit: PDCBit | RollerConeBit,
                      candidates: Sequence[PPMD | ProofMasses | None],
                      operating_points: Sequence[tuple[float, float]],
                      thresholds: VibrationThresholds, *, stage: str = "ppmd",
                      t_end: float = 20.0, quick: bool = False,
                      perturbation_m_per_s: float = 1e-3, ramp_s: float = 2.0,
                      names: Sequence[str] | None = None, dt: float | None = None,
                      **attachments) -> list[Verdict]:
    """Verify candidates by simulation; one :class:`~dfwopt.verify.Verdict` per candidate.

    Parameters
    ----------
    bha, bit : the BHA and its bit.
    candidates : PPMD designs (``None`` = the bare BHA), or, for the APMD stage, all
        :class:`~dfwopt.drillstring.sim.ProofMasses` with (M,) arrays, stacked into one
        batch (fewer modules are padded with inert ones).
    operating_points : ``(speed_rad_s, k_c_n_per_m)`` pairs.
    thresholds : :class:`VibrationThresholds`.
    stage : the stage name recorded in the verdicts.
    t_end : simulated time per run [s]; the metrics use the last ``min(5, t_end/2)`` s.
    quick : halve ``t_end`` (smoke runs; not a verification a design should rest on).
    perturbation_m_per_s, ramp_s : the two scenarios (module docstring).
    names : candidate labels for the verdicts (default ``"candidate i"``).
    **attachments : passed to :func:`~dfwopt.drillstring.sim.simulate` for every run
        (``shock_absorber``, ``unsprung_mass``, ``proof_masses``, ``lateral``, ``surface``).

    Returns
    -------
    list of Verdict, in the order of ``candidates``. A check is named
    ``"<metric> @ <speed> rpm, k_c <..> MN/m"`` with ``scenario`` "steady" or "startup"; a
    diverged run marks the verdict ``diverged`` with the point and scenario in ``note``.
    """
    cands = list(candidates)
    ops = [(float(w), float(k)) for w, k in operating_points]
    if not cands:
        raise ValueError("candidates: need at least one candidate (None = bare BHA)")
    if not ops:
        raise ValueError("operating_points: need at least one (speed_rad_s, k_c) pair")
    if names is not None and len(names) != len(cands):
        raise ValueError(f"names: expected {len(cands)} labels, got {len(names)}")
    if quick:
        t_end = 0.5 * t_end
    C, O, S = len(cands), len(ops), len(SCENARIOS)
    # run index = ((c * O) + o) * S + s
    speeds = np.empty(C * O * S)
    kcs = np.empty(C * O * S)
    ppmds, inits = [], []
    for c in range(C):
        for o, (w, k) in enumerate(ops):
            for s, scen in enumerate(SCENARIOS):
                i = (c * O + o) * S + s
                speeds[i], kcs[i] = w, k
                ppmds.append(cands[c])
                inits.append(scen)
    if all(isinstance(c, ProofMasses) for c in cands):
        if "proof_masses" in attachments:
            raise ValueError("proof_masses: given both as candidates and as an attachment")
        attachments = dict(attachments, proof_masses=_stack_proof_masses(cands, O * S))
        ppmds = None
    elif any(isinstance(c, ProofMasses) for c in cands):
        raise ValueError("candidates: either all ProofMasses (APMD) or all PPMD/None")
    res = simulate(bha, bit, speeds, formation_stiffness=kcs, ppmd=ppmds, initial=inits,
                   perturbation_m_per_s=perturbation_m_per_s, ramp_s=ramp_s, t_end=t_end,
                   dt=dt, record=False, **attachments)
    m = res.metrics
    verdicts = []
    for c in range(C):
        checks, notes = [], []
        for o, (w, k) in enumerate(ops):
            where = _describe_point(w, k)
            for s, scen in enumerate(SCENARIOS):
                i = (c * O + o) * S + s
                if res.diverged[i]:
                    notes.append(f"{where} [{scen}]: {res.status_text(i)}")
                checks += [
                    Check(f"axial_velocity_amplitude @ {where}",
                          float(m.axial_velocity_amplitude_mm_per_s[i]) * 1e-3,
                          thresholds.max_axial_velocity_amplitude, "m_per_s", scenario=scen),
                    Check(f"stick_slip_severity @ {where}", float(m.stick_slip_severity[i]),
                          thresholds.max_stick_slip_severity, "", scenario=scen),
                    Check(f"off_bottom_fraction @ {where}", float(m.off_bottom_fraction[i]),
                          thresholds.max_off_bottom_fraction, "", scenario=scen),
                    Check(f"amplitude_growth @ {where}", float(m.amplitude_growth[i]),
                          thresholds.max_amplitude_growth, "", scenario=scen),
                ]
        label = names[c] if names is not None else f"candidate {c}"
        verdicts.append(Verdict(stage=stage, candidate=label, checks=tuple(checks),
                                diverged=bool(notes), note="; ".join(notes)))
    return verdicts


def onset_speed(bha: BHA, bit: PDCBit | RollerConeBit, formation_stiffness: float,
                lo_rad_s: float, hi_rad_s: float, *, tol_rad_s: float = 0.05,
                per_round: int = 7, perturbation_m_per_s: float = 5e-4, t_end: float = 20.0,
                **attachments) -> float:
    """Lowest stable top-drive speed [rad/s] in ``[lo, hi]``, by batched bisection.

    A speed is *stable* when the steady state kicked by ``perturbation_m_per_s`` (small: the
    linear regime) has decayed in the steady window, i.e. the window's axial velocity
    amplitude is below the kick. Each round simulates ``per_round`` speeds inside the current
    bracket in one batch and keeps the sub-interval where stability sets in, so the bracket
    shrinks by ``per_round + 1`` per round. Requires ``lo`` unstable and ``hi`` stable.
    Compare with the linear closed form ``60/(n pi) sqrt(2 k_c/m)`` rpm (SPEC sec 3.3).
    """
    if not 0 < lo_rad_s < hi_rad_s:
        raise ValueError("lo_rad_s, hi_rad_s: need 0 < lo < hi")

    def stable(speeds):
        r = simulate(bha, bit, speeds, formation_stiffness=np.full(len(speeds),
                     formation_stiffness), perturbation_m_per_s=perturbation_m_per_s,
                     t_end=t_end, record=False, **attachments)
        return r.metrics.axial_velocity_amplitude_mm_per_s * 1e-3 < perturbation_m_per_s

    ends = stable(np.array([lo_rad_s, hi_rad_s]))
    if ends[0] or not ends[1]:
        raise ValueError(f"onset_speed: need an unstable lo and a stable hi; got stable = "
                         f"{bool(ends[0])} at lo, {bool(ends[1])} at hi")
    lo, hi = lo_rad_s, hi_rad_s
    while hi - lo > tol_rad_s:
        grid = np.linspace(lo, hi, per_round + 2)[1:-1]
        ok = stable(grid)
        first = int(np.argmax(ok)) if ok.any() else per_round
        hi = grid[first] if first < per_round else hi
        lo = grid[first - 1] if first > 0 else lo
    return 0.5 * (lo + hi)
