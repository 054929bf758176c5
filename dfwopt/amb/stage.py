"""The pipeline's ``amb`` stage: tune the PD gains, certify them, verify them in time.

Candidates, in order of preference: the gain NLP's optimum (:mod:`dfwopt.amb.gains`) and the
seed's Table 5.7 gains (the reference). Every candidate gets

1. eigenvalue decay rates of the radial (with gyroscopics) and axial subsystems, ``>= alpha``;
2. a Lyapunov LMI certificate of ``alpha`` for each subsystem (:mod:`dfwopt.amb.certificate`;
   computed until a candidate is accepted, since no later one is needed);
3. the nonlinear time-domain simulation (:mod:`dfwopt.amb.levitation`) of every scenario of
   ``AMBSpec.scenarios``: relative displacement at A, B and axially inside the catcher
   clearance, no divergence, and (except in the doubled-gain probe) the amplifier saturated
   for at most ``saturation_time_fraction`` of the time.

The first candidate that passes all three is accepted.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import VerificationError
from ..verify import Check, Verdict
from .certificate import certify_decay_rate
from .gains import GainDesign, select_gains
from .levitation import BHAMotion, LevitationRun, harmonic_bha_motion, simulate
from .loop import (AXIAL, RADIAL, axis_params, closed_loop, equivalent_damping,
                   equivalent_stiffness, iso_zone, sensitivity_peaks, spectral_abscissa)
from .rotor import FlywheelRotor
from .spec import AMBSpec

__all__ = ["AMBResult", "Candidate", "run_amb_stage", "scenario_settings"]

QUICK_DURATION_S = 0.06


@dataclass(frozen=True)
class Candidate:
    """A gain set: radial ``(G_p, G_d)`` and axial ``(G_p, G_d)``; ``G_d`` in s."""

    name: str
    radial: tuple[float, float]
    axial: tuple[float, float]


def scenario_settings(spec: AMBSpec, name: str, cand: Candidate) -> dict:
    """Gains and disturbances of one verification scenario (seed sec 5.4)."""
    radial, xcc, noise = cand.radial, 0.0, 0.0
    if name == "cross_coupled":
        xcc = spec.cross_coupled_stiffness
    elif name == "doubled_radial_gains":
        f = spec.robust_gain_factor
        radial, xcc = (f * cand.radial[0], f * cand.radial[1]), spec.cross_coupled_stiffness
    elif name == "sensor_noise":
        noise = spec.sensor_noise
    elif name != "nominal":
        raise ValueError(f"unknown scenario {name!r}")
    return {"radial": radial, "axial": cand.axial, "cross_coupled_stiffness": xcc,
            "noise_rms": noise}


@dataclass(frozen=True)
class AMBResult:
    """Outcome of :func:`run_amb_stage`. ``to_dict()`` is the ``amb`` section of result.json.

    ``verdicts`` (the :class:`~dfwopt.verify.Verdict` of every candidate, in order) and
    ``runs`` (the accepted candidate's simulations by scenario, for
    :func:`dfwopt.amb.figures.levitation_figures`) are not in ``to_dict``.
    """

    accepted: str
    radial: dict
    axial: dict
    decay_rate_per_s: float
    certificate: dict
    verification: dict
    candidates: tuple
    sensitivity: dict
    nlp: dict
    verdicts: tuple = field(default_factory=tuple, compare=False, repr=False)
    runs: dict = field(default_factory=dict, compare=False, repr=False)

    def summary(self) -> str:
        r, a = self.radial, self.axial
        return (f"{self.accepted}: radial K {r['stiffness_n_per_m']:.3g} N/m, C "
                f"{r['damping_n_s_per_m']:.3g} N s/m; axial K {a['stiffness_n_per_m']:.3g} "
                f"N/m, C {a['damping_n_s_per_m']:.3g} N s/m; decay {self.decay_rate_per_s:.3g}"
                f" 1/s (LMI-certified); peak orbit "
                f"{self.verification['peak_relative_displacement_m'] * 1e3:.3g} mm")

    def report(self, doc, out_dir) -> None:
        """The AMB section of the report: seed vs dfwopt gains, certificate, ISO zone,
        verification per scenario, the seed's figure set for the nominal scenario."""
        from .figures import levitation_figures
        doc.h("AMB: five-axis levitation loop (seed sec 2.3, 5.4, Table 5.7)")
        seed = next((c for c in self.candidates if c["name"] == "table_5_7"), None)
        acc = next(c for c in self.candidates if c["name"] == self.accepted)
        rows = []
        for ax in ("radial", "axial"):
            for key, label in (("gp", "G_p"), ("gd", "G_d [s]"),
                               ("stiffness_n_per_m", "K_AMB [N/m] (5.2)"),
                               ("damping_n_s_per_m", "C_AMB [N s/m] (5.3)")):
                rows.append([f"{ax} {label}", seed[ax][key] if seed else "-", acc[ax][key]])
            rows.append([f"{ax} decay rate [1/s]", seed[f"decay_rate_{ax}_per_s"] if seed
                         else "-", acc[f"decay_rate_{ax}_per_s"]])
        rows.append(["seed's quoted K_AMB radial / axial [N/m]", "6.23e5 / 5.8e7 (sec 5.5)",
                     ""])
        rows.append(["verified", bool(seed and seed["verdict"]["passed"]), True])
        doc.table(["quantity", "seed (Table 5.7)", f"dfwopt ({self.accepted})"], rows)
        c = self.certificate
        doc.p(f"Stability certificate: Lyapunov LMI A^T P + P A + 2 alpha P < 0, P > 0, solved "
              f"with cvxpy + Clarabel for the radial (with gyroscopics) and axial subsystems, "
              f"alpha = {c['alpha_per_s']:.3g} 1/s, margin {c['margin_per_s']:.3g} 1/s. "
              f"Sensitivity peaks: radial {self.sensitivity['peak_radial']:.3g} (ISO 14839-3 "
              f"zone {self.sensitivity['iso_14839_zone_radial']}), axial "
              f"{self.sensitivity['peak_axial']:.3g} (zone "
              f"{self.sensitivity['iso_14839_zone_axial']}).")
        if seed and not seed["verdict"]["passed"]:
            doc.p("Table 5.7's gains are rejected here: " + seed["verdict"]["reason"][:400])
        v = self.verification
        doc.table(["scenario", "peak orbit A [mm]", "peak orbit B [mm]", "peak axial [mm]",
                   "peak current [A]", "peak amplifier voltage [V]", "saturated [s]"],
                  [[sc, m["peak_relative_displacement_a_m"] * 1e3,
                    m["peak_relative_displacement_b_m"] * 1e3,
                    m["peak_relative_displacement_axial_m"] * 1e3, m["peak_current_a"],
                    m["peak_voltage_v"], m["saturation_time_s"]]
                   for sc, m in v["scenarios"].items()])
        doc.p(f"Catcher clearance {v['catcher_clearance_m'] * 1e3:.2f} mm; BHA motion: "
              f"{v['bha_motion']}; {v['simulated_time_s']:.3g} s per scenario at a "
              f"{v['time_step_s']:.2g} s step.")
        run = self.runs.get("nominal") or next(iter(self.runs.values()), None)
        if run is not None:
            for p in levitation_figures(run, out_dir, prefix="amb",
                                        clearance=v["catcher_clearance_m"]):
                doc.figure(p, p.stem.replace("_", " "))

    def to_dict(self) -> dict:
        return {"accepted_candidate": self.accepted, "radial": self.radial,
                "axial": self.axial, "decay_rate_per_s": self.decay_rate_per_s,
                "certificate": self.certificate, "verification": self.verification,
                "sensitivity": self.sensitivity, "nlp": self.nlp,
                "candidates": list(self.candidates)}


def _axis_summary(spec: AMBSpec, which: str, gains) -> dict:
    ax = getattr(spec, which)
    return {"gp": float(gains[0]), "gd": float(gains[1]),
            "stiffness_n_per_m": float(equivalent_stiffness(
                gains[0], ax.current_stiffness, spec.amplifier_overall_gain, spec.sensor_gain,
                ax.position_stiffness)),
            "damping_n_s_per_m": float(equivalent_damping(
                gains[1], ax.current_stiffness, spec.amplifier_overall_gain, spec.sensor_gain))}


def _linear(spec, rotor, cand):
    rp = axis_params(spec, "radial", *cand.radial)
    ap = axis_params(spec, "axial", *cand.axial)
    loop = closed_loop(rotor, rp, ap, spec.spin_speed)
    decay = {"radial": -spectral_abscissa(loop.subsystem_matrix(RADIAL)),
             "axial": -spectral_abscissa(loop.subsystem_matrix(AXIAL))}
    peaks = sensitivity_peaks(loop, [rp] * 4 + [ap])
    return loop, decay, peaks


def run_amb_stage(spec: AMBSpec, rotor: FlywheelRotor, bha_motion: BHAMotion | None = None, *,
                  quick: bool = False) -> AMBResult:
    """Tune, certify and verify the levitation loop of ``rotor`` (module docstring).

    Parameters
    ----------
    spec : AMBSpec
        The ``[amb]`` section.
    rotor : FlywheelRotor
        From the sizing stage.
    bha_motion : BHAMotion, optional
        Stator motion, e.g. from the drillstring simulator; default: the harmonic design
        motion of :func:`dfwopt.amb.levitation.harmonic_bha_motion`.
    quick : bool
        Short simulations (a few seconds in all).

    Raises
    ------
    dfwopt.errors.InfeasibleError
        The gain NLP has no feasible point (exit 3).
    dfwopt.errors.VerificationError
        No candidate passed (exit 1).
    """
    duration = min(spec.duration, QUICK_DURATION_S) if quick else spec.duration
    motion = bha_motion if bha_motion is not None else harmonic_bha_motion(
        duration, spec.top_drive_speed, spec.bha_lateral_amplitude, spec.bha_axial_amplitude,
        spec.axial_excitation_frequency)
    design: GainDesign = select_gains(spec, rotor, motion=bha_motion)
    cands = [Candidate("nlp", (design.radial_gp, design.radial_gd),
                       (design.axial_gp, design.axial_gd)),
             Candidate("table_5_7", (spec.radial.proportional_gain, spec.radial.derivative_gain),
                       (spec.axial.proportional_gain, spec.axial.derivative_gain))]
    alpha = spec.decay_rate
    records, accepted = [], None
    for cand in cands:
        loop, decay, peaks = _linear(spec, rotor, cand)
        checks = [Check(f"decay_rate_{k}", v, alpha, "per_s", ">=", "linear")
                  for k, v in decay.items()]
        certs = {}
        runs, metrics, notes, diverged = {}, {}, [], False
        stable = all(math.isfinite(v) and v > 0 for v in decay.values())
        for sc in spec.scenarios:
            st = scenario_settings(spec, sc, cand)
            run: LevitationRun = simulate(
                rotor, axis_params(spec, "radial", *st["radial"]),
                axis_params(spec, "axial", *st["axial"]), spec.spin_speed, motion,
                eccentricity=spec.eccentricity, v_sat=spec.voltage_limit,
                i_sat=spec.current_limit, duration=duration, h=spec.time_step,
                cross_coupled_stiffness=st["cross_coupled_stiffness"],
                noise_rms=st["noise_rms"], seed=spec.seed,
                stop_at=10.0 * spec.catcher_clearance)
            runs[sc] = run
            m = run.metrics()
            metrics[sc] = m
            diverged = diverged or run.diverged
            if run.note:
                notes.append(f"{sc}: {run.note}")
            for key in ("a", "b", "axial"):
                checks.append(Check(f"peak_relative_displacement_{key}",
                                    m[f"peak_relative_displacement_{key}_m"],
                                    spec.catcher_clearance, "m", "<=", sc))
            if sc != "doubled_radial_gains":  # a robustness probe of the orbit (Fig 5.64)
                checks.append(Check("saturation_time", m["saturation_time_s"],
                                    spec.saturation_time_fraction * max(m["simulated_time_s"],
                                                                        spec.time_step),
                                    "s", "<=", sc))
        if accepted is None and stable and all(c.passed for c in checks) and not diverged:
            for k, part in (("axial", AXIAL), ("radial", RADIAL)):
                certs[k] = certify_decay_rate(loop.subsystem_matrix(part), alpha)
                checks.append(Check(f"certificate_margin_{k}", certs[k].margin_per_s
                                    if certs[k].passed else -math.inf, 0.0, "per_s", ">=",
                                    "linear"))
                if not certs[k].passed:
                    break
        else:
            notes.append("LMI certificate not computed (" + (
                "an earlier candidate was accepted" if accepted is not None
                else "the candidate already failed") + ")")
        verdict = Verdict("amb", cand.name, tuple(checks), diverged=diverged,
                          note="; ".join(notes))
        ok = verdict.passed and len(certs) == 2 and all(c.passed for c in certs.values())
        rec = {"name": cand.name, "radial": _axis_summary(spec, "radial", cand.radial),
               "axial": _axis_summary(spec, "axial", cand.axial),
               "decay_rate_radial_per_s": decay["radial"], "decay_rate_axial_per_s":
               decay["axial"], "sensitivity_peak": peaks.tolist(),
               "certificate": {k: c.to_dict() for k, c in certs.items()},
               "accepted": bool(ok and accepted is None), "verdict": verdict.to_dict()}
        records.append((cand, rec, runs, metrics, certs, decay, peaks, verdict))
        if ok and accepted is None:
            accepted = len(records) - 1
    if accepted is None:
        raise VerificationError("amb", [f"{r[0].name}: {r[7].reason}" for r in records])
    cand, rec, runs, metrics, certs, decay, peaks, verdict = records[accepted]
    worst = lambda key: max(m[key] for m in metrics.values())  # noqa: E731
    verification = {
        "peak_relative_displacement_m": worst("peak_relative_displacement_m"),
        "peak_relative_displacement_a_m": worst("peak_relative_displacement_a_m"),
        "peak_relative_displacement_b_m": worst("peak_relative_displacement_b_m"),
        "peak_relative_displacement_axial_m": worst("peak_relative_displacement_axial_m"),
        "peak_current_a": worst("peak_current_a"), "peak_voltage_v": worst("peak_voltage_v"),
        "peak_voltage_demand_v": worst("peak_voltage_demand_v"),
        "saturation_time_s": worst("saturation_time_s"),
        "catcher_clearance_m": spec.catcher_clearance, "simulated_time_s": duration,
        "time_step_s": spec.time_step, "scenarios": metrics,
        "bha_motion": "the drillstring simulator's collar motion" if bha_motion is not None else "harmonic design motion"}
    certificate = {"method": "lyapunov_lmi_cvxpy_clarabel", "passed": True,
                   "alpha_per_s": alpha,
                   "margin_per_s": min(c.margin_per_s for c in certs.values()),
                   "radial": certs["radial"].to_dict(), "axial": certs["axial"].to_dict()}
    sensitivity = {"peak_radial": float(peaks[:4].max()), "peak_axial": float(peaks[4]),
                   "iso_14839_zone_radial": iso_zone(float(peaks[:4].max())),
                   "iso_14839_zone_axial": iso_zone(float(peaks[4]))}
    return AMBResult(accepted=cand.name, radial=rec["radial"], axial=rec["axial"],
                     decay_rate_per_s=float(min(decay.values())), certificate=certificate,
                     verification=verification, candidates=tuple(r[1] for r in records),
                     sensitivity=sensitivity, nlp=design.to_dict(),
                     verdicts=tuple(r[7] for r in records), runs=runs)

