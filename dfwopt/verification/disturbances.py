"""Disturbance sets: the scenarios a drilling design must ride out, and their runner.

Near the onset of bit-bounce the drilling model is bistable: a design the linear model calls
stable can still fall into a bit-bounce cycle after a large enough disturbance. So every drilling
stage (PPMD, APMD, the lateral design to come) verifies its candidates against a named set of
disturbances, stated in the problem file as the stage's ``verification`` table::

    [ppmd.verification]                    # pass criteria (every scenario; SI after loading)
    max_axial_velocity_amplitude = "1 mm/s"
    max_stick_slip_severity = 0.1
    max_off_bottom_fraction = 0.0
    max_amplitude_growth = 1.05
    time_constants = 5                     # simulated time: see VerificationSpec.duration
    min_duration = "20 s"
    max_duration = "60 s"

    [ppmd.verification.scenarios.steady]   # steady drilling plus a kick of every mode
    velocity = "1 mm/s"
    [ppmd.verification.scenarios.startup]
    ramp_time = "2 s"
    [ppmd.verification.scenarios.depth_of_cut_step]
    fraction = 0.25
    max_off_bottom_fraction = 0.0          # any scenario may override a pass criterion

Scenario names (each a table; unknown names and magnitudes of the wrong unit are errors):

``steady``
    steady drilling, then an axial velocity kick of the collar (``velocity``), the opposite kick
    of every sprung mass (``sprung_velocity``, default ``-velocity``) and a bit-speed kick
    (``rotary_fraction`` of the speed, default 1 %): energy in every mode, not only the collar's
    (a collar-only kick barely excites a growing PPMD mode, and a linearly unstable design then
    looks quiet for tens of seconds).
``kick``
    the same with a large kick (default 5 mm/s): the APMD stage's design disturbance.
``depth_of_cut_step``
    steady drilling, then the depth of cut stepped by ``fraction`` of its steady value (the bit
    displaced by ``fraction d / n`` against the surface the previous blade left).
``startup``
    the bit at rest on a flat bottom, W_0 applied, the top drive ramped from rest to speed over
    ``ramp_time`` (the restart after a connection).
``tag_bottom``
    the bit spinning at full speed off bottom, touching a flat bottom with ``approach_velocity``.
``formation_change``
    steady drilling in a formation of ``k_c / (1 + fraction)``, then the operating point's k_c.
``weight_step``
    steady drilling at ``W_0 / (1 + fraction)``, then W_0.

Without a ``scenarios`` table a stage uses its default set (:data:`DEFAULT_SCENARIOS`:
``steady`` 1 mm/s, ``startup`` 2 s, ``depth_of_cut_step`` 25 %). A scenario with
``required = false`` is simulated and reported but is not a pass criterion.

:func:`run_scenarios` simulates every candidate at every operating point under every scenario
in ONE batched call of :func:`dfwopt.sim.lumped.simulate`;
:func:`dfwopt.verification.drilling.verify_by_simulation` turns the runs into verdicts.

On a finite-element model (``[drilling] model = "fem_bha"`` or ``"fem_drillstring"``, pass the
:class:`~dfwopt.models.drilling.Drilling` as ``drilling``) the same scenarios and limits run
on :func:`dfwopt.sim.fem.simulate` (axial-torsional, lateral off): each candidate's
PPMD is an :class:`~dfwopt.models.fem.assembly.Attachment` at ``[drilling.fem] ppmd_depth`` (default
the collar's centre of mass), so each candidate is its own model, and its runs go in one batched
call per initial condition (steady, start-up). What maps how:

* ``steady`` / ``kick``: the whole string kicked by ``velocity`` (the lumped collar kick), every
  attachment's own u_z by ``sprung_velocity``, the rigid spin by ``rotary_fraction``;
* ``depth_of_cut_step``, ``formation_change``, ``weight_step``, ``startup``: as in the lumped
  simulator (the same fem_sim inputs);
* ``tag_bottom``: NOT on the FEM yet (fem_sim has no off-bottom start: the string hanging from
  the hook with the bit spinning clear of the rock); every such run is reported as a failed
  check naming the reason, never skipped;
* APMD modules: a candidate that is a tuple of :class:`dfwopt.sim.coupled.RotorModule` (each
  module's rotor on its 5-axis AMB loop at its height in the collar) runs on
  :func:`dfwopt.sim.coupled.simulate` (bearing forces on the collar, lateral off), its model
  meshed with nodes at the modules' stations; the rotors start levitated at rest relative to
  the collar (the kick is the collar's: the FEM has no sprung mass to kick the other way), a
  rotor passing ``touchdown_at`` is on its catcher bearings. :class:`FEMRuns` then carries the
  rotors' axial peaks (max over the modules). :class:`~dfwopt.sim.lumped.ProofMasses` (the
  lumped model's linear actuator, no rotor, no place) are NOT on the FEM: reported the same
  way as ``tag_bottom``.

The metrics are fem_sim's in the lumped layout: the axial velocity amplitude and growth of the
string's centre of mass (PPMD attachments included, APMD rotors not: the lumped model's
collar), the bit's speed for stick-slip; the simulated time follows the lumped linear abscissa
of each candidate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Sequence

import numpy as np

from dfwopt.core.schema import opt, q
from dfwopt.sim.metrics import Metrics
from dfwopt.models.lumped.params import BHA, PPMD
from dfwopt.models.bits import PDCBit, RollerConeBit
from dfwopt.sim.lumped import ProofMasses, SimResult, simulate

__all__ = ["VibrationThresholds", "VerificationSpec", "Scenarios", "Scenario", "SteadyKick",
           "LargeKick", "DepthOfCutStep", "Startup", "TagBottom", "FormationChange",
           "WeightStep", "DEFAULT_SCENARIOS", "ScenarioRuns", "run_scenarios", "LIMIT_NAMES",
           "describe_scenarios", "FEMRuns", "fem_ppmd_depth"]

#: the pass criteria, by field name (the metric each bounds)
LIMIT_NAMES = ("max_axial_velocity_amplitude", "max_stick_slip_severity",
               "max_off_bottom_fraction", "max_amplitude_growth")


@dataclass(frozen=True)
class VibrationThresholds:
    """Limits a verified design must meet in the steady window of every scenario."""

    max_axial_velocity_amplitude: float = q("m/s", 1e-3, doc="axial velocity amplitude "
                                            "(half peak-to-peak) of the collar")
    max_stick_slip_severity: float = q("1", 0.1, ge=0.0, doc="(max-min)/(2 mean) bit speed")
    max_off_bottom_fraction: float = q("1", 0.0, ge=0.0, doc="fraction of time off bottom")
    max_amplitude_growth: float = q("1", 1.05, doc="amplitude over the window's second half / "
                                    "first half (both floored at 1e-6 mm/s); a forced periodic "
                                    "response gives 1, 1.05 over 2.5 s is growth of 0.02 /s")


# ------------------------------------------------------------------------------ scenarios
@dataclass(frozen=True)
class Scenario:
    """Fields every scenario has: whether it is a pass criterion, and limit overrides (None:
    the verification table's)."""

    required: bool = opt(True, doc="false: simulated and reported, not a pass criterion")
    max_axial_velocity_amplitude: float | None = q("m/s", None)
    max_stick_slip_severity: float | None = q("1", None, ge=0.0)
    max_off_bottom_fraction: float | None = q("1", None, ge=0.0)
    max_amplitude_growth: float | None = q("1", None)
    #: time off bottom from the disturbance to the end of the run (not only in the window);
    #: None: not checked. The small disturbances (the linear regime) default to 0 s.
    max_off_bottom_time: float | None = q("s", None, ge=0.0, doc="time off bottom over the "
                                          "run after the disturbance (none: not checked)")

    def limits(self, base: VibrationThresholds) -> dict:
        """The pass criteria of this scenario: its overrides over ``base``."""
        return {k: (getattr(self, k) if getattr(self, k) is not None else getattr(base, k))
                for k in LIMIT_NAMES}

    def run_inputs(self, bha: BHA, speed_rad_s: float, k_c: float) -> dict:
        """The per-run inputs of :func:`~dfwopt.sim.lumped.simulate` (one run)."""
        raise NotImplementedError

    def magnitudes(self) -> dict:
        """The scenario's magnitudes (result keys with units), for reports."""
        return {}


@dataclass(frozen=True)
class SteadyKick(Scenario):
    """Steady drilling, then a kick of every mode (module docstring)."""

    max_off_bottom_time: float | None = q("s", 0.0, ge=0.0, doc="time off bottom over the "
                                          "run after the disturbance (none: not checked)")

    velocity: float = q("m/s", 1e-3, gt=None, doc="axial velocity kick of the collar")
    sprung_velocity: float | None = q("m/s", None, gt=None,
                                      doc="kick of every sprung mass; default -velocity")
    rotary_fraction: float = q("1", 0.01, ge=0.0, doc="bit-speed kick / speed")

    def run_inputs(self, bha, speed_rad_s, k_c):
        sk = -self.velocity if self.sprung_velocity is None else self.sprung_velocity
        return dict(initial="steady", perturbation_m_per_s=self.velocity,
                    sprung_kick_m_per_s=sk, rotary_kick_rad_per_s=self.rotary_fraction
                    * speed_rad_s)

    def magnitudes(self):
        return {"velocity_m_per_s": self.velocity,
                "sprung_velocity_m_per_s": (-self.velocity if self.sprung_velocity is None
                                            else self.sprung_velocity),
                "rotary_fraction": self.rotary_fraction}


@dataclass(frozen=True)
class LargeKick(SteadyKick):
    """The ``kick`` scenario: :class:`SteadyKick` with a large default kick."""

    velocity: float = q("m/s", 5e-3, gt=None, doc="axial velocity kick of the collar")
    max_off_bottom_time: float | None = q("s", None, ge=0.0, doc="time off bottom over the "
                                          "run after the disturbance (none: not checked)")


@dataclass(frozen=True)
class DepthOfCutStep(Scenario):
    """Steady drilling, then the depth of cut stepped by ``fraction`` of its steady value."""

    max_off_bottom_time: float | None = q("s", 0.0, ge=0.0, doc="time off bottom over the "
                                          "run after the disturbance (none: not checked)")

    fraction: float = q("1", 0.25, gt=None, ge=-1.0, doc="step / steady depth of cut")

    def run_inputs(self, bha, speed_rad_s, k_c):
        return dict(initial="steady", depth_of_cut_step=self.fraction)

    def magnitudes(self):
        return {"fraction": self.fraction}


@dataclass(frozen=True)
class Startup(Scenario):
    """Bit at rest on a flat bottom, W_0 applied, top drive ramped from rest."""

    ramp_time: float = q("s", 2.0, ge=0.0, doc="top-drive ramp from rest to speed")

    def run_inputs(self, bha, speed_rad_s, k_c):
        return dict(initial="startup", ramp_s=self.ramp_time)

    def magnitudes(self):
        return {"ramp_time_s": self.ramp_time}


@dataclass(frozen=True)
class TagBottom(Scenario):
    """The bit spinning at full speed off bottom touches a flat bottom."""

    approach_velocity: float = q("m/s", 0.0, ge=0.0, doc="axial velocity at contact")

    def run_inputs(self, bha, speed_rad_s, k_c):
        return dict(initial="tag_bottom", approach_velocity_m_per_s=self.approach_velocity)

    def magnitudes(self):
        return {"approach_velocity_m_per_s": self.approach_velocity}


@dataclass(frozen=True)
class FormationChange(Scenario):
    """Steady drilling in ``k_c / (1 + fraction)``, then the operating point's k_c."""

    max_off_bottom_time: float | None = q("s", 0.0, ge=0.0, doc="time off bottom over the "
                                          "run after the disturbance (none: not checked)")

    fraction: float = q("1", 0.2, gt=-0.9, doc="k_c after / k_c before - 1")

    def run_inputs(self, bha, speed_rad_s, k_c):
        return dict(initial="steady", prior_formation_stiffness=k_c / (1.0 + self.fraction))

    def magnitudes(self):
        return {"fraction": self.fraction}


@dataclass(frozen=True)
class WeightStep(Scenario):
    """Steady drilling at ``W_0 / (1 + fraction)``, then W_0."""

    max_off_bottom_time: float | None = q("s", 0.0, ge=0.0, doc="time off bottom over the "
                                          "run after the disturbance (none: not checked)")

    fraction: float = q("1", 0.1, gt=-0.9, doc="W_0 after / W_0 before - 1")

    def run_inputs(self, bha, speed_rad_s, k_c):
        return dict(initial="steady", prior_static_load=bha.static_load / (1.0 + self.fraction))

    def magnitudes(self):
        return {"fraction": self.fraction}


@dataclass(frozen=True)
class Scenarios:
    """The ``scenarios`` table: the scenarios to run, by name (module docstring)."""

    steady: SteadyKick | None = opt(None, doc="steady drilling plus a kick of every mode")
    kick: LargeKick | None = opt(None, doc="steady drilling plus a large kick")
    depth_of_cut_step: DepthOfCutStep | None = opt(None, doc="step of the depth of cut")
    startup: Startup | None = opt(None, doc="start-up from rest with a ramp")
    tag_bottom: TagBottom | None = opt(None, doc="tagging bottom at full speed")
    formation_change: FormationChange | None = opt(None, doc="k_c stepped by a fraction")
    weight_step: WeightStep | None = opt(None, doc="W_0 stepped by a fraction")

    def items(self) -> list[tuple[str, Scenario]]:
        return [(f.name, getattr(self, f.name)) for f in fields(self)
                if getattr(self, f.name) is not None]

    def _check(self):
        if not self.items():
            yield "<table>", ("no scenario given; name at least one of "
                              + ", ".join(f.name for f in fields(self)))


#: the default disturbance set (today's two scenarios plus a 25 % depth-of-cut step)
DEFAULT_SCENARIOS = Scenarios(steady=SteadyKick(), startup=Startup(),
                              depth_of_cut_step=DepthOfCutStep())


@dataclass(frozen=True)
class VerificationSpec(VibrationThresholds):
    """A drilling stage's ``verification`` table: pass criteria, simulated time, scenarios.

    The simulated time follows from what the verdict must detect (:meth:`duration`): a
    disturbance must have decayed, or a growing mode must have grown, by ``e^time_constants``
    before the steady window, with the time constant ``1/|alpha|`` of the design's rightmost
    linear root; the window follows. So a design with abscissa -0.1 1/s is simulated for
    50 s + window, one with -0.5 1/s for the 20 s minimum.
    """

    time_constants: float = q("1", 5.0, doc="time constants 1/|abscissa| simulated before "
                              "the steady window")
    min_duration: float = q("s", 20.0, doc="shortest simulated time per run")
    max_duration: float = q("s", 60.0, doc="longest simulated time per run")
    window: float = q("s", 5.0, doc="steady window of the metrics, at the end of the run")
    scenarios: Scenarios | None = opt(None, doc="the disturbance set; default: the stage's")

    def _check(self):
        if self.min_duration > self.max_duration:
            yield "min_duration", (f"must be <= max_duration ({self.max_duration:g} s), got "
                                   f"{self.min_duration:g} s")
        if self.window >= self.min_duration:
            yield "window", (f"must be shorter than min_duration ({self.min_duration:g} s), "
                             f"got {self.window:g} s")

    def scenario_items(self, default: Scenarios = DEFAULT_SCENARIOS) -> list[tuple[str, Scenario]]:
        return (self.scenarios or default).items()

    def duration(self, abscissa: float | None) -> float:
        """Simulated time [s] for a design whose rightmost linear root has real part
        ``abscissa`` [1/s] (None: unknown, the longest)."""
        if abscissa is None or not math.isfinite(abscissa) or abscissa == 0.0:
            return self.max_duration
        t = self.time_constants / abs(abscissa) + self.window
        return float(min(self.max_duration, max(self.min_duration, t)))


def as_spec(thresholds) -> VerificationSpec:
    """A :class:`VerificationSpec` from a spec or from plain :class:`VibrationThresholds`."""
    if isinstance(thresholds, VerificationSpec):
        return thresholds
    if isinstance(thresholds, VibrationThresholds):
        return VerificationSpec(**{k: getattr(thresholds, k) for k in LIMIT_NAMES})
    raise TypeError(f"thresholds: expected VerificationSpec or VibrationThresholds, got "
                    f"{type(thresholds).__name__}")


def describe_scenarios(scenarios: Scenarios | Sequence[tuple[str, Scenario]]) -> str:
    """One line naming the scenarios and their magnitudes (for reports)."""
    items = scenarios.items() if isinstance(scenarios, Scenarios) else list(scenarios)
    out = []
    for name, s in items:
        mags = ", ".join(f"{k} {v:.3g}" for k, v in s.magnitudes().items())
        out.append(f"{name} ({mags})" + ("" if s.required else " [reported only]"))
    return "; ".join(out)


# ------------------------------------------------------------------------------ runner
@dataclass(frozen=True)
class ScenarioRuns:
    """Every (candidate, operating point, scenario) run of one batch. Run index
    ``(c * O + o) * S + s``; ``result`` the :class:`SimResult` (lumped) or :class:`FEMRuns`.
    ``model``: the drilling model the runs used; ``unsupported``: run index -> why it was not
    simulated on that model (its metrics are inf; the verdict reports it as a failed check)."""

    result: SimResult
    scenarios: tuple                  #: ((name, Scenario), ...)
    operating_points: tuple           #: ((speed [rad/s], k_c [N/m]), ...)
    n_candidates: int
    t_end_s: float
    abscissa_per_s: tuple             #: per candidate, the worst linear abscissa used (or None)
    model: str = "lumped"
    unsupported: dict | None = None
    has_ppmd: tuple = ()              #: FEM: per candidate, whether it carries a PPMD

    def index(self, c: int, o: int, s: int) -> int:
        return (c * len(self.operating_points) + o) * len(self.scenarios) + s


@dataclass(frozen=True, eq=False)
class FEMRuns:
    """The FEM runs of one :func:`run_scenarios` call in run order (the :class:`SimResult`
    fields the verdicts read): ``metrics``, ``diverged``, ``status`` (-1: not simulated),
    plus fem_sim's bit-velocity amplitude [mm/s] and growth, and the step per run."""

    metrics: Metrics
    diverged: np.ndarray
    status: np.ndarray
    bit_velocity_amplitude_mm_per_s: np.ndarray
    bit_velocity_growth: np.ndarray
    dt: np.ndarray
    attachment_depth_m: float | None
    #: rotor-module candidates (NaN elsewhere), per run, max over the modules: the axial
    #: relative displacement [m], coil current [A] and amplifier voltage demand [V], the
    #: radial orbit [m] (A and B), the saturated time [s] (any axis); the earliest touchdown
    #: [s] (NaN: none) and how many modules touched down
    peak_axial_displacement_m: np.ndarray | None = None
    peak_axial_current_a: np.ndarray | None = None
    peak_axial_voltage_demand_v: np.ndarray | None = None
    peak_orbit_m: np.ndarray | None = None
    saturation_time_s: np.ndarray | None = None
    touchdown_time_s: np.ndarray | None = None
    touchdown_count: np.ndarray | None = None

    def status_text(self, i: int) -> str:
        from dfwopt.sim.fem import FEMSimResult
        st = int(self.status[i])
        return "not simulated" if st < 0 else FEMSimResult.STATUS_TEXT[st]


def fem_ppmd_depth(drilling, model=None) -> float:
    """Height above the bit [m] where a PPMD is attached on the FEM: ``[drilling.fem]
    ppmd_depth``, default the centre of mass of the BHA sections (``DrillingFEM``)."""
    if drilling.fem.ppmd_depth is not None:
        return float(drilling.fem.ppmd_depth)
    from dfwopt.models.drilling import fem_spec
    spec = fem_spec(drilling) if model is None else model.spec
    z0, mz, mm = 0.0, 0.0, 0.0
    for sec in spec.sections:
        m = sec.density * math.pi / 4 * (sec.outer_diameter ** 2 - sec.inner_diameter ** 2) \
            * sec.length
        mz += m * (z0 + 0.5 * sec.length)
        mm += m
        z0 += sec.length
    return mz / mm


#: scenario class -> why it cannot run on the FEM simulator yet (None: it can)
def _fem_unsupported(sc) -> str | None:
    if isinstance(sc, TagBottom):
        return ("tag_bottom needs an off-bottom start (string on the hook, bit spinning clear "
                "of the rock) that fem_sim does not have yet")
    return None


def _is_modules(c) -> bool:
    """Whether a candidate is a tuple of :class:`dfwopt.sim.coupled.RotorModule`."""
    from dfwopt.sim.coupled import RotorModule
    return isinstance(c, tuple) and len(c) > 0 and all(isinstance(m, RotorModule) for m in c)


_ROTOR_PEAKS = ("peak_axial_displacement_m", "peak_axial_current_a",
                "peak_axial_voltage_demand_v", "peak_orbit_m", "saturation_time_s",
                "touchdown_time_s", "touchdown_count")


def _rotor_peaks(r) -> dict:
    """Per run of a :class:`dfwopt.sim.coupled.CoupledResult`, the :class:`FEMRuns` rotor
    fields (max over the modules)."""
    ttd = r.touchdown_time_s
    return {"peak_axial_displacement_m": r.peak_relative_displacement_m[..., 4].max(axis=1),
            "peak_axial_current_a": r.peak_current_a[..., 4].max(axis=1),
            "peak_axial_voltage_demand_v": r.peak_voltage_demand_v[..., 4].max(axis=1),
            "peak_orbit_m": r.peak_orbit_m.max(axis=(1, 2)),
            "saturation_time_s": r.saturation_time_s.max(axis=1),
            "touchdown_time_s": np.where(np.isfinite(ttd).any(axis=1),
                                         np.nanmin(np.where(np.isfinite(ttd), ttd, np.inf),
                                                   axis=1), np.nan),
            "touchdown_count": np.isfinite(ttd).sum(axis=1).astype(float)}


def _run_fem(drilling, bha, bit, cands, ops, scen, t_end, window, dt, per_run,
             touchdown_at=None):
    """The FEM branch of :func:`run_scenarios` (module docstring)."""
    from dfwopt.models.fem import assembly as F
    from dfwopt.sim import coupled
    from dfwopt.sim import fem as fem_sim
    from dfwopt.models.drilling import fem_model
    C, O, S = len(cands), len(ops), len(scen)
    n = C * O * S
    unsupported: dict[int, str] = {}
    nacc = np.full(n, np.inf)
    cols = {f.name: np.full(n, np.inf) for f in fields(Metrics) if f.name != "window_s"}
    diverged = np.zeros(n, bool)
    status = -np.ones(n, np.int64)
    bamp, bgrow, dts = nacc.copy(), nacc.copy(), np.full(n, np.nan)
    pm = any(isinstance(c, ProofMasses) for c in cands)
    rm = any(_is_modules(c) for c in cands)
    peaks = {k: np.full(n, np.nan) for k in _ROTOR_PEAKS} if rm else None
    base = fem_model(drilling)
    depth = fem_ppmd_depth(drilling, base)
    fcut = drilling.fem.cutoff
    for c, cand in enumerate(cands):
        idx_c = np.arange(c * O * S, (c + 1) * O * S)
        if pm:
            for i in idx_c:
                unsupported[int(i)] = ("APMD proof masses need actuator states: pass each "
                                       "candidate as a tuple of coupled.RotorModule (the "
                                       "modules' rotors, loops and heights)")
            continue
        mods = cand if _is_modules(cand) else None
        if mods is not None:
            model = fem_model(drilling, (), station_depths=coupled.station_depths(mods))
        else:
            model = base if cand is None else fem_model(
                drilling, (F.Attachment.from_ppmd(depth, cand),))
        sm = fem_sim.prepare(model, cutoff_hz=fcut, lateral=False)
        groups: dict[str, list[int]] = {}
        for i in idx_c:
            s_ = int(i % S)
            why = _fem_unsupported(scen[s_][1])
            if why is not None:
                unsupported[int(i)] = why
                continue
            groups.setdefault(per_run["initial"][i], []).append(int(i))
        kc_max = max(k for _, k in ops)
        step = dt if dt is not None else fem_sim.default_step(
            sm, kc_max, h_lambda=drilling.fem.h_lambda)
        for initial, idx in groups.items():
            idx = np.asarray(idx)
            a = lambda k: np.asarray(per_run[k], float)[idx]           # noqa: E731
            w = np.array([ops[int(i // S) % O][0] for i in idx])
            kc = np.array([ops[int(i // S) % O][1] for i in idx])
            kw = dict(initial=initial, static_load=bha.static_load, formation_stiffness=kc,
                      t_end=t_end, dt=step, record=False, window_s=window)
            if initial == "startup":
                kw["ramp_s"] = float(per_run["ramp"])
            else:
                kw.update(perturbation_m_per_s=a("perturbation_m_per_s"),
                          sprung_kick_m_per_s=a("sprung_kick_m_per_s"),
                          rotary_kick_rad_per_s=a("rotary_kick_rad_per_s"),
                          depth_of_cut_step=a("depth_of_cut_step"),
                          prior_formation_stiffness=a("prior_formation_stiffness"),
                          prior_static_load=a("prior_static_load"))
            if mods is not None:
                rc = coupled.simulate(sm, bit, w, modules=mods, forces=True,
                                      **({} if touchdown_at is None else
                                         {"stop_at": float(touchdown_at)}), **kw)
                for k, v in _rotor_peaks(rc).items():
                    peaks[k][idx] = v
                r = rc.fem
            else:
                r = fem_sim.simulate(sm, bit, w, **kw)
            for k in cols:
                cols[k][idx] = getattr(r.metrics, k)
            diverged[idx] = r.diverged
            status[idx] = r.status
            bamp[idx] = r.bit_velocity_amplitude_mm_per_s
            bgrow[idx] = r.bit_velocity_growth
            dts[idx] = r.dt
    metrics = Metrics(window_s=float(window), **cols)
    res = FEMRuns(metrics, diverged, status, bamp, bgrow, dts,
                  None if all(c is None or _is_modules(c) for c in cands) or pm else depth,
                  **(peaks or {}))
    return res, unsupported


def stack_proof_masses(cands, repeat):
    """One ProofMasses with (P, M) arrays from per-candidate ones with (M_c,) arrays.

    Candidates with fewer modules (or actuator states) are padded with inert ones: a 1 kg
    mass with no spring, damper or actuator force, which moves freely and acts on nothing."""
    from dfwopt.sim.lumped import LinearActuator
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


def linear_abscissa(bha: BHA, bit: PDCBit | RollerConeBit, candidates, operating_points,
                    **attachments) -> list[float | None]:
    """Worst linear abscissa [1/s] of each PPMD/None candidate over the points (the one linear
    factory, :func:`dfwopt.models.lumped.linear.abscissa`); None where there is no linear model
    here (roller cone, proof masses, shock absorber, lateral)."""
    from dfwopt.models.lumped import linear
    if not isinstance(bit, PDCBit) or any(isinstance(c, ProofMasses) or _is_modules(c)
                                          for c in candidates) or \
            any(attachments.get(k) for k in ("shock_absorber", "proof_masses", "lateral")):
        return [None] * len(candidates)
    pts = np.asarray(operating_points, float).reshape(-1, 2)
    designs = [c for c in candidates for _ in range(len(pts))]
    a = linear.abscissa(bha, bit, np.tile(pts[:, 0], len(candidates)),
                        k_c=np.tile(pts[:, 1], len(candidates)), ppmd=designs,
                        unsprung_mass=attachments.get("unsprung_mass", 0.0))
    return [float(v) for v in a.reshape(len(candidates), len(pts)).max(axis=1)]


def run_scenarios(bha: BHA, bit: PDCBit | RollerConeBit,
                  candidates: Sequence[PPMD | ProofMasses | None],
                  operating_points: Sequence[tuple[float, float]], spec: VerificationSpec, *,
                  default: Scenarios = DEFAULT_SCENARIOS,
                  abscissa: Sequence[float | None] | None = None, t_end: float | None = None,
                  time_scale: float = 1.0, dt: float | None = None, record: bool = False,
                  record_dt: float | None = None, drilling=None,
                  touchdown_at: float | None = None, **attachments) -> ScenarioRuns:
    """Simulate every candidate at every operating point under every scenario of ``spec``
    (its ``scenarios`` or ``default``) in one batched call of :func:`simulate`.

    ``abscissa``: each candidate's rightmost linear root [1/s] for the simulated time
    (:meth:`VerificationSpec.duration`, the longest over the batch); default from the linear
    factory where it has a model of the candidate. ``t_end`` overrides the duration;
    ``time_scale`` scales it (0.5: a smoke run, not a verification a design should rest on).
    Candidates are all PPMD/None, or all :class:`ProofMasses` (the APMD stage: stacked into one
    batch, fewer modules padded with inert ones), or, on a FEM ``drilling`` only, all tuples of
    :class:`dfwopt.sim.coupled.RotorModule` (the APMD stage's modules in the collar; a rotor
    whose relative displacement passes ``touchdown_at`` [m] is on its catcher bearings,
    default :func:`dfwopt.sim.coupled.simulate`'s).

    ``drilling``: the problem's :class:`~dfwopt.models.drilling.Drilling`; when its
    ``model`` is a FEM the runs go to the FEM simulator (module docstring; ``attachments``
    other than none are then an error, ``record`` is not available). None or ``"lumped"``: the
    lumped simulator.
    """
    spec = as_spec(spec)
    cands = list(candidates)
    ops = tuple((float(w), float(k)) for w, k in operating_points)
    if not cands:
        raise ValueError("candidates: need at least one candidate (None = bare BHA)")
    if not ops:
        raise ValueError("operating_points: need at least one (speed_rad_s, k_c) pair")
    scen = tuple(spec.scenario_items(default))
    C, O, S = len(cands), len(ops), len(scen)
    for name, sc in scen:
        if isinstance(sc, WeightStep) and isinstance(bit, PDCBit) and \
                bha.static_load / (1.0 + sc.fraction) <= bit.friction_wob:
            from dfwopt.core.errors import ProblemError
            raise ProblemError("<problem>", f"verification.scenarios.{name}.fraction",
                               f"W_0 / (1 + {sc.fraction:g}) = "
                               f"{bha.static_load / (1 + sc.fraction):.4g} N does not exceed the "
                               f"bit's frictional WOB {bit.friction_wob:.4g} N: the bit would "
                               "not drill before the step")
    if abscissa is None:
        abscissa = linear_abscissa(bha, bit, cands, ops, **attachments)
    abscissa = tuple(None if a is None else float(a) for a in abscissa)
    if len(abscissa) != C:
        raise ValueError(f"abscissa: expected {C} values, got {len(abscissa)}")
    if t_end is None:
        t_end = max(spec.duration(a) for a in abscissa)
    t_end = float(t_end) * time_scale
    window = min(spec.window, 0.5 * t_end)
    pm = all(isinstance(c, ProofMasses) for c in cands)
    if not pm and any(isinstance(c, ProofMasses) for c in cands):
        raise ValueError("candidates: either all ProofMasses (APMD) or all PPMD/None")
    rm = [_is_modules(c) for c in cands]
    if any(rm) and not all(rm):
        raise ValueError("candidates: either all tuples of RotorModule (APMD on a FEM) or none")
    if any(rm) and (drilling is None or drilling.model == "lumped"):
        raise ValueError("candidates: tuples of RotorModule run on a FEM drilling model only "
                         "(the lumped model's modules are ProofMasses)")
    per_run: dict[str, list] = {}
    speeds, kcs, ppmds = np.empty(C * O * S), np.empty(C * O * S), []
    keys = ("initial", "perturbation_m_per_s", "sprung_kick_m_per_s", "rotary_kick_rad_per_s",
            "depth_of_cut_step", "prior_formation_stiffness", "prior_static_load",
            "approach_velocity_m_per_s", "ramp_s")
    defaults = dict(initial="steady", perturbation_m_per_s=0.0, sprung_kick_m_per_s=0.0,
                    rotary_kick_rad_per_s=0.0, depth_of_cut_step=0.0,
                    prior_formation_stiffness=None, prior_static_load=bha.static_load,
                    approach_velocity_m_per_s=0.0, ramp_s=None)
    for k in keys:
        per_run[k] = []
    for c in range(C):
        for o, (w, k) in enumerate(ops):
            for _, sc in scen:
                speeds[len(ppmds)], kcs[len(ppmds)] = w, k
                ppmds.append(cands[c])
                inp = dict(defaults, **sc.run_inputs(bha, w, k))
                if inp["prior_formation_stiffness"] is None:
                    inp["prior_formation_stiffness"] = k
                for key in keys:
                    per_run[key].append(inp[key])
    ramps = {r for r in per_run.pop("ramp_s") if r is not None}
    if len(ramps) > 1:
        raise ValueError("startup: one ramp time per verification")
    if drilling is not None and drilling.model != "lumped":
        extra = sorted(k for k, v in attachments.items() if v is not None and v is not False
                       and not (k == "unsprung_mass" and not np.any(v)))
        if extra:
            raise ValueError(f"{', '.join(extra)}: not available on the FEM verification "
                             f"(model = {drilling.model!r}); use model = 'lumped'")
        if record:
            raise ValueError(f"record: histories are not kept on the FEM verification (model "
                             f"= {drilling.model!r}); simulate with fem_sim for them")
        per_run["ramp"] = ramps.pop() if ramps else 2.0
        res, unsup = _run_fem(drilling, bha, bit, cands, ops, scen, t_end, window, dt, per_run,
                              touchdown_at)
        return ScenarioRuns(res, scen, ops, C, float(t_end), abscissa, model=drilling.model,
                            unsupported=unsup,
                            has_ppmd=tuple(isinstance(c, PPMD) for c in cands))
    kwargs = {k: (per_run[k] if k == "initial" else np.asarray(per_run[k], float))
              for k in per_run}
    if pm:
        if "proof_masses" in attachments:
            raise ValueError("proof_masses: given both as candidates and as an attachment")
        attachments = dict(attachments, proof_masses=stack_proof_masses(cands, O * S))
        ppmds = None
    res = simulate(bha, bit, speeds, formation_stiffness=kcs, ppmd=ppmds,
                   ramp_s=ramps.pop() if ramps else 2.0, t_end=t_end, dt=dt, record=record,
                   record_dt=record_dt, window_s=window, **kwargs, **attachments)
    return ScenarioRuns(res, scen, ops, C, float(t_end), abscissa)


def with_scenarios(spec: VerificationSpec, **scenarios) -> VerificationSpec:
    """``spec`` with these scenarios (by name) instead of its own."""
    return replace(as_spec(spec), scenarios=Scenarios(**scenarios))
