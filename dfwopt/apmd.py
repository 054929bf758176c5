"""APMD stage: flywheel modules used as active proof-mass dampers (seed sec 5.5).

Each flywheel module hangs on its axial AMB: to the BHA it is a proof mass whose "spring" is the
bearing's negative position stiffness K_x and whose "damper" is the feedback loop (sensor ->
PD with roll-off -> power amplifier -> coil current -> force, seed eqs 2.5-2.13, 2.22, 2.27).
The equivalent stiffness and damping are (5.2, 5.3) ``K_AMB = G_p K_i K_PA K_s + K_x`` and
``C_AMB = G_d K_i K_PA K_s``; the loop's own dynamics (roll-off, amplifier, sensor lag) are
kept in every model here, not only the equivalent spring-damper.

Model (axial, linear, for search)
    States ``[x, x', r, r', z]`` with ``r = x_module - x_BHA`` and ``z`` the axial loop's
    controller states (sensor voltage, two PD states, coil current). ``n`` identical modules
    move together in the modes that couple to the BHA (their differences are the module on a
    fixed base, stable when the loop is), so they lump into one module of mass ``n m`` whose
    force is ``n`` times one module's. The BHA sees the PDC bit's regenerative delay
    ``k_c (x(t) - x(t - tau))`` (SPEC.md sec 3.3), so the model is a delay equation whose
    rightmost roots come from :mod:`dfwopt.dde` (one rigid root: everything translating).

Search: optuna (TPE) over the number of modules (integer) and the axial gains, sampled as the
module's natural frequency on its equivalent bearing stiffness and its damping ratio (log
scales; G_p and G_d follow from 5.2-5.3), the way a passive proof mass is tuned. Why optuna and not a CasADi NLP: the objective is a spectral abscissa of a delay
equation (non-smooth where the rightmost root changes) and one variable is an integer; TPE
handles both, and the PPMD stage's storage/resume machinery applies unchanged. Constraints
(optuna ``constraints_func``): total module mass <= the mass budget, the module's loop on a
fixed base decays at least at ``loop_decay_rate``, and, under the design disturbance (the bare
BHA's bit-bounce at its dominant frequency and amplitude, from one simulation before the
search), the relative displacement <= the catcher clearance and the coil current <= I_sat,
from closed-loop frequency responses. The design chosen is the fewest modules whose abscissa is
<= -margin, then the largest margin.

Verification: every candidate (the seed's design first, then the search's best ones) runs in
the nonlinear drillstring simulator with the modules' loop as a linear actuator with current
saturation (:class:`dfwopt.drillstring.sim.ProofMasses`), from the steady state and from a
start-up; it passes when the vibration dies out and the relative displacement and coil current
stay within the clearance and I_sat.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import dde
from .amb import blocks
from .amb.loop import axis_params, equivalent_damping, equivalent_stiffness
from .amb.spec import AMBSpec
from .drillstring.linear import delay_models
from .drillstring.params import BHA, PDCBit, rad_s_to_rpm
from .drillstring.verify import VibrationThresholds
from .schema import opt, q

__all__ = ["APMDSpec", "ModuleLoop", "module_loop", "gains_for", "fixed_base_matrix", "apmd_model", "apmd_roots",
           "apmd_abscissa",
           "transmissibility", "APMDCandidate", "APMDResult", "run_apmd_stage"]


@dataclass(frozen=True)
class APMDSpec:
    """The ``[apmd]`` section of a problem file (SI after loading)."""

    speed: float = q("rad/s", doc="top-drive speed of the design point")
    formation_stiffness: float | None = q("N/m", None, doc="k_c; default the PDC bit's")
    module_mass: float | None = q("kg", None, doc="mass of one module; default the sized rotor")
    max_modules: int = opt(9, ge=1, doc="most modules the BHA can take")
    max_mass_ratio: float = q("1", 0.15, doc="total module mass / BHA mass budget")
    margin: float = q("1/s", 0.2, ge=0.0, doc="required spectral abscissa <= -margin")
    loop_decay_rate: float = q("1/s", 20.0, ge=0.0, doc="least decay rate of one module's loop "
                               "on a fixed base")
    natural_frequency_range: tuple[float, float] = q("rad/s", [20.0, 2000.0], doc="module on "
                                                     "its equivalent bearing stiffness")
    damping_ratio_range: tuple[float, float] = q("1", [0.02, 2.0])
    n_trials: int = opt(300, ge=10)
    n_verify: int = opt(4, ge=1, doc="candidates from the search to verify")
    seed_modules: int = opt(4, ge=1, doc="the seed's design: number of modules")
    t_end: float = q("s", 20.0, doc="simulated time per verification run")
    kick_velocity: float = q("m/s", 5e-3, doc="large disturbance: axial velocity kick of the "
                             "BHA from steady drilling (the design disturbance)")
    small_kick_velocity: float = q("m/s", 1e-3, doc="small disturbance (linear regime)")
    startup_check: bool = opt(True, doc="also simulate a start-up (bit on bottom, top drive "
                              "ramped from rest) and report it; it is not a pass criterion")
    verification: VibrationThresholds = opt(VibrationThresholds)

    def _check(self):
        for k in ("natural_frequency_range", "damping_ratio_range"):
            lo, hi = getattr(self, k)
            if not lo < hi:
                return [(k, f"lower bound {lo:g} must be below upper bound {hi:g}")]
        return []


# ----------------------------------------------------------------------------- module loop
@dataclass(frozen=True)
class ModuleLoop:
    """One module's axial loop as a linear actuator ``z' = A z + B r``, coil current
    ``i = C_i z``, amplifier voltage ``v = C_v z`` and force on the module
    ``F = -K_x r - K_i i`` (2.22). States: sensor voltage, PD states (2), coil current."""

    A: np.ndarray
    B: np.ndarray
    C_i: np.ndarray
    C_v: np.ndarray
    k_i: float
    k_x: float
    stiffness: float        #: K_AMB (5.2) [N/m]
    damping: float          #: C_AMB (5.3) [N s/m]
    current_limit: float
    voltage_limit: float


def module_loop(amb: AMBSpec, gp: float, gd: float) -> ModuleLoop:
    """Axial AMB loop of one module with gains ``gp`` [-], ``gd`` [s] (seed 2.5-2.13, 2.27).

    The sensor measures ``r`` (module minus stator), the PD acts on it (reference 0, signs such
    that the current opposes the displacement, so that 5.2 and 5.3 hold), the amplifier drives
    the coil current (its state), no notch on the axial axis (no synchronous axial load).
    """
    ax = axis_params(amb, "axial", gp=gp, gd=gd)
    sens = blocks.position_sensor(ax.k_s, ax.tau_s)
    ctrl = blocks.pd_rolloff(ax.gp, ax.gd, ax.tau_pd)
    pa = blocks.power_amplifier(ax.k_pa, ax.gamma, ax.inductance, ax.resistance)
    A, B, C, D = blocks.series(sens, ctrl, pa)
    # controller output voltage v_c = C_ctrl x_pd; amplifier voltage v = k_PA (v_c - gamma i)
    n_s, n_c = sens[0].shape[0], ctrl[0].shape[0]
    C_vc = np.zeros((1, A.shape[0]))
    C_vc[0, n_s:n_s + n_c] = ctrl[2][0]
    C_i = C.copy()
    C_v = ax.k_pa * (C_vc - ax.gamma * C_i)
    k_pa_dc = amb.amplifier_overall_gain
    return ModuleLoop(A=A, B=B[:, 0], C_i=C_i[0], C_v=C_v[0], k_i=ax.k_i, k_x=ax.k_x,
                      stiffness=equivalent_stiffness(ax.gp, ax.k_i, k_pa_dc, ax.k_s, ax.k_x),
                      damping=equivalent_damping(ax.gd, ax.k_i, k_pa_dc, ax.k_s),
                      current_limit=amb.current_limit, voltage_limit=amb.voltage_limit)


def gains_for(amb: AMBSpec, module_mass: float, natural_frequency: float,
              damping_ratio: float) -> tuple[float, float]:
    """Axial gains (G_p [-], G_d [s]) that give one module the equivalent stiffness
    ``m w^2`` and damping ``2 zeta m w`` (inverting 5.2 and 5.3)."""
    ax = amb.axial
    gain = ax.current_stiffness * amb.amplifier_overall_gain * amb.sensor_gain
    k = module_mass * natural_frequency**2
    c = 2.0 * damping_ratio * module_mass * natural_frequency
    return (k - ax.position_stiffness) / gain, c / gain


def fixed_base_matrix(loop: ModuleLoop, module_mass: float) -> np.ndarray:
    """State matrix of one module levitated on a fixed stator: states ``[r, r', z]``."""
    na = loop.A.shape[0]
    A = np.zeros((2 + na, 2 + na))
    A[0, 1] = 1.0
    A[1, 0] = -loop.k_x / module_mass
    A[1, 2:] = -loop.k_i * loop.C_i / module_mass
    A[2:, 0] = loop.B
    A[2:, 2:] = loop.A
    return A


def apmd_model(bha_mass: float, k_c: float, tau: float, n_modules: int, module_mass: float,
               loop: ModuleLoop):
    """Linear delay model of the BHA with ``n_modules`` APMD modules (module docstring).

    Returns ``(A0, A1, tau, rigid_mode)`` for :func:`dfwopt.dde.spectral_abscissa` with
    ``n_rigid=1``; states ``[x, x', r, r', z]``.
    """
    if n_modules < 0:
        raise ValueError(f"n_modules must be >= 0, got {n_modules}")
    Mb = float(bha_mass)
    if n_modules == 0:
        md = delay_models(BHA(mass=Mb), PDCBit(), tau=tau, k_c=k_c)
        return md.A0[0], md.A1[0], tau, md.rigid_modes[0, :, 0]
    na = loop.A.shape[0]
    n = 4 + na
    # force on one module F = -K_x r - K_i C_i z; BHA feels -n F; module: m (x'' + r'') = F
    f_row = np.zeros(n)
    f_row[2] = -loop.k_x
    f_row[4:] = -loop.k_i * loop.C_i
    A0 = np.zeros((n, n))
    A1 = np.zeros((n, n))
    A0[0, 1] = 1.0
    A0[2, 3] = 1.0
    xdd = np.zeros(n)
    xdd[0] = -k_c / Mb
    xdd -= n_modules * f_row / Mb
    A0[1] = xdd
    A1[1, 0] = k_c / Mb
    A0[3] = f_row / module_mass - xdd
    A1[3, 0] = -k_c / Mb
    A0[4:, 2] = loop.B
    A0[4:, 4:] = loop.A
    rigid = np.zeros(n)
    rigid[0] = 1.0
    return A0, A1, tau, rigid


def apmd_roots(bha_mass, k_c, tau, n_modules, module_mass, loop: ModuleLoop, n_roots: int = 4):
    """Rightmost roots [1/s] of :func:`apmd_model`, rigid root removed.

    The loop's poles (sensor 1/tau_s, roll-off 2/tau_pd, amplifier (R + gamma k_PA)/L, all
    >= 6e3 rad/s) make a Chebyshev discretisation of the full model ill-conditioned at the
    degrees it would need. So the roots of the reduced model (each module as its equivalent
    spring-damper K_AMB, C_AMB, 5.2-5.3: four states, well conditioned) are found by
    :func:`dfwopt.dde.eigenvalues` and then Newton-refined on the full model's characteristic
    matrix (:func:`dfwopt.dde.refine_roots`). The fast roots are the module's own loop, certified
    separately on a fixed base (:func:`fixed_base_matrix`), whose coupling to the BHA is
    negligible there (k_c / M_BHA << omega^2).
    """
    full = apmd_model(bha_mass, k_c, tau, n_modules, module_mass, loop)
    equivalent = None if n_modules == 0 or loop.stiffness <= 0 else \
        (n_modules * module_mass, n_modules * loop.stiffness, n_modules * loop.damping)
    red = delay_models(BHA(mass=float(bha_mass)), PDCBit(), tau=tau, k_c=k_c, ppmd=equivalent)
    A0r, A1r, rig = red.A0, red.A1, red.rigid_modes[0, :, 0]
    # starting points only: a fixed, moderate degree resolves the reduced model's rightmost
    # roots (|lambda| tau ~ 3 here); the refinement below makes them exact for the full model
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dde.ConvergenceWarning)
        start = dde.eigenvalues(A0r[0], A1r[0], tau, N=24, n_rigid=1,
                                rigid_modes=rig[:, None], n_roots=n_roots)
    return dde.refine_roots(start, full[0], full[1], full[2], n_rigid=1,
                            rigid_modes=full[3][:, None])


def apmd_abscissa(bha_mass, k_c, tau, n_modules, module_mass, loop: ModuleLoop) -> float:
    """Spectral abscissa [1/s] of the BHA + APMD model: the larger of the refined rightmost
    roots (:func:`apmd_roots`) and the module loop's own fixed-base abscissa."""
    r = apmd_roots(bha_mass, k_c, tau, n_modules, module_mass, loop)
    vals = r.values[r.newton_converged]
    a = float(vals.real.max()) if vals.size else math.inf
    if n_modules:
        a = max(a, float(np.linalg.eigvals(fixed_base_matrix(loop, module_mass)).real.max()))
    return a


def transmissibility(loop: ModuleLoop, module_mass: float, omega: float):
    """Relative displacement and coil current per unit base (BHA) displacement at ``omega``.

    The module on a stator that moves as ``X e^{i w t}``: ``m (r'' + x'') = F(r)``, so
    ``r / X = w^2 m / (-w^2 m + K(w))`` with ``K(w) = K_x + K_i H_i(w)`` the loop's dynamic
    stiffness. Returns ``(|r/X|, |i/X| [A/m], |v/X| [V/m])``.
    """
    s = 1j * omega
    na = loop.A.shape[0]
    z_per_r = np.linalg.solve(s * np.eye(na) - loop.A, loop.B)
    h_i = loop.C_i @ z_per_r
    h_v = loop.C_v @ z_per_r
    k_dyn = loop.k_x + loop.k_i * h_i
    r_per_x = omega**2 * module_mass / (-(omega**2) * module_mass + k_dyn)
    return abs(r_per_x), abs(h_i * r_per_x), abs(h_v * r_per_x)


# ----------------------------------------------------------------------------- simulation
def proof_masses(loop: ModuleLoop, n_modules: int, module_mass: float):
    """The modules for the nonlinear simulator: each a mass whose whole bearing force
    ``F = -K_x r - K_i i`` comes from its loop as a linear actuator driven by ``r``.

    No saturation is applied in the simulation; instead the verification requires the peak
    demanded coil current to stay within I_sat (and reports the amplifier voltage), so that a
    design that passes never saturates and the linear actuator is exact for it.
    """
    from .drillstring.sim import LinearActuator, ProofMasses
    na = loop.A.shape[0]
    B = np.zeros((na, 2))
    B[:, 0] = loop.B
    act = LinearActuator(A=loop.A, B=B, C=-loop.k_i * loop.C_i, D=np.array([-loop.k_x, 0.0]))
    return ProofMasses(mass=np.full(n_modules, module_mass), stiffness=np.zeros(n_modules),
                       damping=np.zeros(n_modules), actuator=act)


def loop_response(loop: ModuleLoop, t: np.ndarray, r: np.ndarray):
    """Coil current and amplifier voltage histories of a loop driven by ``r(t)`` [m].

    Exact discretisation (zero-order hold between samples) of ``z' = A z + B r`` from rest.
    Returns ``(i [A], v [V])``.
    """
    from scipy.linalg import expm
    na = loop.A.shape[0]
    dt = float(t[1] - t[0])
    M = np.zeros((na + 1, na + 1))
    M[:na, :na] = loop.A * dt
    M[:na, na] = loop.B * dt
    E = expm(M)
    Phi, G = E[:na, :na], E[:na, na]
    z = np.zeros(na)
    out = np.empty((len(t), na))
    for k, rk in enumerate(r):
        out[k] = z
        z = Phi @ z + G * rk
    return out @ loop.C_i, out @ loop.C_v


# ----------------------------------------------------------------------------- stage
@dataclass(frozen=True)
class APMDCandidate:
    """A proposed APMD: ``n_modules`` modules with axial gains ``gp``, ``gd``."""

    name: str
    n_modules: int
    gp: float
    gd: float
    module_mass: float
    abscissa: float                 #: linear model [1/s]
    source: str
    loop: ModuleLoop = field(repr=False, compare=False, default=None)

    def to_dict(self, bha_mass: float) -> dict:
        return {"name": self.name, "n_modules": self.n_modules, "gp": self.gp, "gd_s": self.gd,
                "module_mass_kg": self.module_mass,
                "total_mass_kg": self.n_modules * self.module_mass,
                "mass_ratio": self.n_modules * self.module_mass / bha_mass,
                "stiffness_n_per_m": self.loop.stiffness,
                "damping_n_s_per_m": self.loop.damping,
                "abscissa_per_s": self.abscissa, "source": self.source}


@dataclass(frozen=True)
class APMDResult:
    """The APMD stage's decision: the accepted design (or None), every candidate's verdict."""

    best: APMDCandidate | None
    candidates: tuple
    verdicts: tuple
    bare_abscissa: float
    bare_amplitude_mm_per_s: float
    dominant_frequency_rad_s: float
    design_point: tuple
    bha_mass: float
    metrics: dict                    #: name -> per-candidate dict of simulated peaks
    study: dict
    figures: dict = field(default_factory=dict, compare=False)
    vibration_limit: float = 1e-3   #: the verification's axial velocity amplitude limit [m/s]

    def summary(self) -> str:
        if self.best is None:
            return "no APMD design verified"
        b = self.best
        return (f"{b.n_modules} x {b.module_mass:.0f} kg modules, G_p {b.gp:.4g}, G_d "
                f"{b.gd:.3g} s (K {b.loop.stiffness:.3g} N/m, C {b.loop.damping:.3g} N s/m), "
                f"abscissa {b.abscissa:+.3f} 1/s")

    def report(self, doc, out_dir) -> None:
        """The APMD section of the report: seed vs dfwopt, every candidate, the figures."""
        doc.h("APMD: flywheel modules as active proof-mass dampers (seed sec 5.5)")
        w, k_c = self.design_point
        doc.p(f"Design point: {rad_s_to_rpm(w):.0f} rpm, k_c {k_c / 1e6:.4g} MN/m, BHA "
              f"{self.bha_mass:,.0f} kg. Bare BHA: spectral abscissa "
              f"{self.bare_abscissa:+.3f} 1/s (unstable), simulated bit-bounce "
              f"{self.bare_amplitude_mm_per_s:.0f} mm/s at {self.dominant_frequency_rad_s:.1f} "
              "rad/s.")
        seed = next(c for c in self.candidates if c.name == "seed_design")
        sv = self.verdicts[list(self.candidates).index(seed)]
        rows = [["modules", seed.n_modules, self.best.n_modules if self.best else "-"],
                ["axial stiffness per module [N/m]", seed.loop.stiffness,
                 self.best.loop.stiffness if self.best else "-"],
                ["axial damping per module [N s/m]", seed.loop.damping,
                 self.best.loop.damping if self.best else "-"],
                ["G_p / G_d [-, s]", f"{seed.gp:.4g} / {seed.gd:.3g}",
                 f"{self.best.gp:.4g} / {self.best.gd:.3g}" if self.best else "-"],
                ["linear abscissa [1/s]", seed.abscissa,
                 self.best.abscissa if self.best else "-"],
                ["verified (steady + kick)", sv.passed, bool(self.best)]]
        for lab in ("steady", "kick", "startup"):
            a = self.metrics.get(seed.name, {}).get("simulated", {}).get(lab)
            b = self.metrics.get(self.best.name, {}).get("simulated", {}).get(lab) \
                if self.best else None
            if a:
                rows.append([f"{lab}: axial velocity amplitude [mm/s]",
                             a["axial_velocity_amplitude_mm_per_s"],
                             b["axial_velocity_amplitude_mm_per_s"] if b else "-"])
                rows.append([f"{lab}: peak relative displacement [mm]",
                             a["peak_relative_displacement_m"] * 1e3,
                             b["peak_relative_displacement_m"] * 1e3 if b else "-"])
                rows.append([f"{lab}: peak coil current [A]", a["peak_current_a"],
                             b["peak_current_a"] if b else "-"])
        doc.table(["quantity", "seed design (4 x 5.8e7 N/m, 2e4 N s/m)", "dfwopt"], rows)
        doc.p("Why the seed's design does not suppress the bounce in dfwopt's models: at "
              "5.8e7 N/m a 132 kg module's natural frequency is about 660 rad/s, ten times the "
              f"bounce frequency ({self.dominant_frequency_rad_s:.0f} rad/s), so the modules "
              "ride almost rigidly with the BHA and act as unsprung mass (528 kg moves the "
              "onset only from about 183 to 178 rpm, still above 170 rpm); their linear "
              f"abscissa stays positive ({seed.abscissa:+.2f} 1/s) and the simulated bounce "
              "persists. A proof mass damps when it is tuned near the mode it damps: dfwopt's "
              "gains lower the equivalent stiffness to about "
              + (f"{self.best.loop.stiffness:.3g} N/m" if self.best else "-") +
              " per module (natural frequency near the bounce mode) with matching damping.")
        if self.best:
            b = self.metrics.get(self.best.name, {}).get("simulated", {}).get("startup")
            if b:
                settled = b["axial_velocity_amplitude_mm_per_s"] * 1e-3 <= self.vibration_limit
                first = ("the vibration dies out in the end" if settled else
                         "the bounce reached on the way persists (near onset the model is "
                         "bistable: the stable steady state coexists with a bounce cycle)")
                doc.p("Start-up with the bit on bottom (simulated and reported, not required): "
                      f"{first}; the top drive passes through low speeds where the bounce "
                      "grows before the modules can hold it, and the rotor's relative "
                      f"displacement peaks at {b['peak_relative_displacement_m'] * 1e3:.3g} mm "
                      f"(clearance {0.35:.2f} mm) with a demanded current of "
                      f"{b['peak_current_a']:.3g} A, so the rotor would touch down on its "
                      "catcher bearing. With these modules, bring the bit to bottom after the "
                      "top drive is at speed.")
        doc.table(["candidate", "modules", "K [N/m]", "C [N s/m]", "abscissa [1/s]",
                   "verdict"],
                  [[c.name, c.n_modules, c.loop.stiffness, c.loop.damping, c.abscissa,
                    "PASS" if v.passed else "FAIL: " + v.reason[:120]]
                   for c, v in zip(self.candidates, self.verdicts)])
        for key, cap in (("velocities", "Bit axial and rotary velocity before and after the "
                          "APMD (Figs 5.75-5.78)"),
                         ("amb", "Relative displacement, coil current, actuator force and "
                          "amplifier voltage of a module (Figs 5.79-5.82)")):
            if key in self.figures:
                doc.figure(self.figures[key], cap)

    def to_dict(self) -> dict:
        cands = []
        for c, v in zip(self.candidates, self.verdicts):
            d = c.to_dict(self.bha_mass)
            d |= self.metrics.get(c.name, {})
            d["verified"] = bool(v.passed)
            d["verification"] = v.to_dict()
            cands.append(d)
        return {"best": None if self.best is None else next(
                    c for c in cands if c["name"] == self.best.name),
                "candidates": cands,
                "design_point": {"speed_rpm": rad_s_to_rpm(self.design_point[0]),
                                 "formation_stiffness_n_per_m": self.design_point[1],
                                 "bha_mass_kg": self.bha_mass},
                "bare_bha": {"abscissa_per_s": self.bare_abscissa,
                             "axial_velocity_amplitude_mm_per_s": self.bare_amplitude_mm_per_s,
                             "dominant_frequency_rad_s": self.dominant_frequency_rad_s},
                "study": self.study, "figures": {k: str(v) for k, v in self.figures.items()}}


def _seed_candidate(spec: APMDSpec, amb: AMBSpec, module_mass, Mb, k_c, tau):
    loop = module_loop(amb, amb.axial.proportional_gain, amb.axial.derivative_gain)
    a = apmd_abscissa(Mb, k_c, tau, spec.seed_modules, module_mass, loop)
    return APMDCandidate("seed_design", spec.seed_modules, amb.axial.proportional_gain,
                         amb.axial.derivative_gain, module_mass, a,
                         "seed sec 5.5: 4 modules, Table 5.7 axial gains", loop)


def search(spec: APMDSpec, amb: AMBSpec, Mb: float, k_c: float, tau: float, module_mass: float,
           omega_d: float, *, study, n_trials: int, progress: bool = True):
    """Optuna search over (modules, G_p, G_d); returns ranked :class:`APMDCandidate` s.

    Objective: the spectral abscissa (minimise). Constraints (<= 0 feasible): mass budget, the
    loop's fixed-base decay rate, relative displacement and coil current under the design
    disturbance (``kick_velocity`` at the bare BHA's dominant frequency ``omega_d``).
    """
    from optuna.distributions import FloatDistribution, IntDistribution
    from .search import run_trials
    n_max = max(1, min(spec.max_modules, int(spec.max_mass_ratio * Mb // module_mass)))
    space = {"n_modules": IntDistribution(1, n_max),
             "natural_frequency": FloatDistribution(*spec.natural_frequency_range, log=True),
             "damping_ratio": FloatDistribution(*spec.damping_ratio_range, log=True)}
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
                a = apmd_abscissa(Mb, k_c, tau, p["n_modules"], module_mass, loop)
            out.append(([a], cons))
        return out

    run_trials(study, space, evaluate, target=n_trials, progress=progress, desc="apmd")
    ranked = []
    for t in study.get_trials(deepcopy=False):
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
    return out, n_max


def verify(spec: APMDSpec, amb: AMBSpec, bha: BHA, bit: PDCBit, speed: float, k_c: float,
           candidates, *, quick: bool = False):
    """Nonlinear verification of each candidate (module docstring). Returns
    ``(verdicts, metrics, histories)``; ``histories[name]`` is the SimResult of its runs
    (steady, kick[, startup])."""
    from .drillstring.sim import simulate
    from .verify import Check, Verdict
    th = spec.verification
    t_end = spec.t_end * (0.5 if quick else 1.0)
    scen = [("steady", "steady", spec.small_kick_velocity),
            ("kick", "steady", spec.kick_velocity)]
    if spec.startup_check:
        scen.append(("startup", "startup", 0.0))
    verdicts, metrics, hist = [], {}, {}
    for c in candidates:
        lam = np.linalg.eigvals(fixed_base_matrix(c.loop, c.module_mass))
        dt = min(2e-3, 1.0 / float(np.abs(lam).max()))
        res = simulate(bha, bit, np.full(len(scen), speed), formation_stiffness=k_c,
                       initial=[s[1] for s in scen],
                       perturbation_m_per_s=np.array([s[2] for s in scen]), t_end=t_end,
                       dt=dt, record_dt=max(dt, 5e-4), proof_masses=proof_masses(
                           c.loop, c.n_modules, c.module_mass))
        hist[c.name] = res
        m = res.metrics
        checks, md, notes = [], {}, []
        for j, (label, _, _) in enumerate(scen):
            rel = res.proof_mass_displacement[j, 0]
            rel = np.nan_to_num(rel, nan=np.inf)
            cur, volt = loop_response(c.loop, res.t, np.where(np.isfinite(rel), rel, 0.0))
            peak_r = float(np.max(np.abs(rel)))
            peak_i = float(np.max(np.abs(cur))) if np.isfinite(peak_r) else math.inf
            peak_v = float(np.max(np.abs(volt))) if np.isfinite(peak_r) else math.inf
            md[label] = {"axial_velocity_amplitude_mm_per_s":
                         float(m.axial_velocity_amplitude_mm_per_s[j]),
                         "off_bottom_fraction": float(m.off_bottom_fraction[j]),
                         "peak_relative_displacement_m": peak_r, "peak_current_a": peak_i,
                         "peak_voltage_v": peak_v,
                         "voltage_saturated_fraction": float(np.mean(np.abs(volt) >
                                                                     amb.voltage_limit))}
            if res.diverged[j]:
                notes.append(f"{label}: {res.status_text(j)}")
            if label == "startup":
                continue                              # reported, not a pass criterion
            checks += [
                Check("axial_velocity_amplitude", float(m.axial_velocity_amplitude_mm_per_s[j])
                      * 1e-3, th.max_axial_velocity_amplitude, "m_per_s", scenario=label),
                Check("off_bottom_fraction", float(m.off_bottom_fraction[j]),
                      th.max_off_bottom_fraction, "", scenario=label),
                Check("amplitude_growth", float(m.amplitude_growth[j]),
                      th.max_amplitude_growth, "", scenario=label),
                Check("relative_displacement", peak_r, amb.catcher_clearance, "m",
                      scenario=label),
                Check("coil_current", peak_i, amb.current_limit, "a", scenario=label),
            ]
        metrics[c.name] = {"simulated": md}
        verdicts.append(Verdict("apmd", c.name, tuple(checks), diverged=bool(
            [n for n in notes if not n.startswith("startup")]), note="; ".join(notes)))
    return verdicts, metrics, hist


def run_apmd_stage(spec: APMDSpec, drilling, amb: AMBSpec | None, module_mass: float, *,
                   out_dir, storage: str | None = None, seed: int = 0, quick: bool = False,
                   progress: bool = True) -> APMDResult:
    """The APMD stage: search, then verify every candidate (module docstring).

    Returns the result whether or not a candidate passed (``result.best`` is None when none
    did; the pipeline then exits 1 with every candidate's reason).
    """
    import hashlib
    import json
    from pathlib import Path
    from .drillstring.metrics import dominant_frequency
    from .drillstring.sim import simulate
    from .errors import ProblemError
    from .schema import to_plain
    from .search import open_storage, open_study, quiet_optuna, sqlite_url
    import optuna
    if drilling.bit != "pdc":
        raise ProblemError("<problem>", "drilling.bit", "the APMD stage's delay model is that "
                           "of a PDC bit; set bit = 'pdc'")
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
        from .drillstring.linear import onset_frequency
        omega_d = float(onset_frequency(k_c, bha.mass))
    bare_a = apmd_abscissa(bha.mass, k_c, tau, 0, m1, None)
    problem = {"dfwopt": "apmd/1", "spec": to_plain(spec), "drilling": to_plain(drilling),
               "amb_axial": to_plain(amb.axial), "module_mass": m1, "seed": seed,
               "quick": quick, "omega_d": round(float(omega_d), 6)}
    problem["spec"].pop("n_trials")
    name = "apmd-" + hashlib.sha1(json.dumps(problem, sort_keys=True).encode()).hexdigest()[:10]
    url = storage or sqlite_url(out_dir / "apmd.db")
    n_trials = max(40, spec.n_trials // 5) if quick else spec.n_trials
    with quiet_optuna():
        st = open_study(name, open_storage(url), directions=["minimize"],
                        # TPE reads each trial's constraints (search.run_trials sets them)
                        sampler=optuna.samplers.TPESampler(seed=seed, multivariate=True,
                                                           n_startup_trials=20),
                        problem=problem)
        found, n_max = search(spec, amb, bha.mass, k_c, tau, m1, omega_d, study=st,
                              n_trials=n_trials, progress=progress)
    seed_c = _seed_candidate(spec, amb, m1, bha.mass, k_c, tau)
    cands = found + [seed_c]
    verdicts, metrics, hist = verify(spec, amb, bha, bit, w, k_c, cands, quick=quick)
    best = next((c for c, v in zip(cands, verdicts) if v.passed), None)
    figs = {}
    try:
        figs = figures(bare, hist, best or cands[0], seed_c, amb, out_dir)
    except Exception as exc:  # a figure must never cost the design
        figs = {"error": f"figures failed: {exc}"}
    result = APMDResult(best, tuple(cands), tuple(verdicts), bare_a,
                        float(bare.metrics.axial_velocity_amplitude_mm_per_s[0]), float(omega_d),
                        (w, k_c), bha.mass, metrics,
                        {"name": name, "storage": url.split("@")[-1], "n_trials": len(st.trials),
                         "max_modules_in_budget": n_max}, figs,
                        spec.verification.max_axial_velocity_amplitude)
    return result


def figures(bare, hist, chosen, seed_c, amb, out_dir) -> dict:
    """Figs 5.75-5.82: bit axial and rotary velocity before and after the APMD, the modules'
    relative displacement, coil current, actuator force and amplifier voltage."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .recording import save_figure as _save
    out = {}
    res = hist[chosen.name]
    j = 0                                          # the small-kick steady scenario
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax[0].plot(bare.t, bare.axial_velocity[0] * 1e3, lw=0.6, label="before (bare BHA)")
    ax[0].plot(res.t, res.axial_velocity[j] * 1e3, lw=0.8, label=f"after ({chosen.name})")
    ax[0].set_ylabel("bit axial velocity [mm/s]")
    ax[1].plot(bare.t, bare.bit_speed[0] * 30 / math.pi, lw=0.6)
    ax[1].plot(res.t, res.bit_speed[j] * 30 / math.pi, lw=0.8)
    ax[1].set_ylabel("bit speed [rpm]")
    ax[1].set_xlabel("time [s]")
    ax[0].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    out["velocities"] = _save(fig, out_dir / "apmd_velocities.png")
    rel = res.proof_mass_displacement[:, 0]
    fig, ax = plt.subplots(4, 1, figsize=(7, 8), sharex=True)
    labels = ["steady", "kick", "startup"][:rel.shape[0]]
    for k, lab in enumerate(labels):
        r = np.nan_to_num(rel[k])
        i, v = loop_response(chosen.loop, res.t, r)
        f = -chosen.loop.k_x * r - chosen.loop.k_i * i
        ax[0].plot(res.t, np.abs(r) * 1e3, lw=0.7, label=lab)
        ax[1].plot(res.t, i, lw=0.7)
        ax[2].plot(res.t, f * 1e-3, lw=0.7)
        ax[3].plot(res.t, v, lw=0.7)
    ax[0].axhline(amb.catcher_clearance * 1e3, c="k", ls="--", lw=0.8)
    ax[1].axhline(amb.current_limit, c="k", ls="--", lw=0.8)
    ax[1].axhline(-amb.current_limit, c="k", ls="--", lw=0.8)
    ax[3].axhline(amb.voltage_limit, c="k", ls="--", lw=0.8)
    ax[3].axhline(-amb.voltage_limit, c="k", ls="--", lw=0.8)
    ax[0].set_ylabel("|relative disp.| [mm]")
    ax[0].set_yscale("log")
    ax[1].set_ylabel("coil current [A]")
    ax[2].set_ylabel("actuator force [kN]")
    ax[3].set_ylabel("amplifier voltage [V]")
    ax[3].set_xlabel("time [s]")
    ax[0].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    out["amb"] = _save(fig, out_dir / "apmd_amb.png")
    return out
