"""The ``[amb]`` section of a problem file: the levitation loop, its limits and its design case.

Defaults are the seed's Table 5.7 (and sec 5.4's notch: 500 Hz, Q = 20). Problem files write
engineering units, e.g.::

    [amb]
    spin_speed = "30000 rpm"
    catcher_clearance = "0.35 mm"
    objective = "max_stiffness"
    [amb.radial]
    proportional_gain = 0.75
    derivative_gain = "0.0024 s"
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from dfwopt.core.schema import opt, q
from dfwopt.core.units import rpm_to_rad_s

__all__ = ["AMBSpec", "RadialAxis", "AxialAxis", "RotordynamicsSpec", "SCENARIOS",
           "check_with_drilling"]

#: Verification scenarios of the seed's sec 5.4 (Figs 5.50-5.74).
SCENARIOS = ("nominal", "cross_coupled", "doubled_radial_gains", "sensor_noise")


@dataclass(frozen=True)
class RadialAxis:
    """One radial control axis (A_x, A_y, B_x, B_y all alike), Table 5.7 'Radial'."""

    proportional_gain: float = q("1", 0.75, doc="G_p [V/V]")
    derivative_gain: float = q("s", 0.0024, doc="G_d [V s/V]")
    coil_resistance: float = q("ohm", 2.0, doc="R")
    current_stiffness: float = q("N/A", 1400.0, doc="K_i")
    position_stiffness: float = q("N/m", -7.609e6, gt=None, lt=0.0,
                                  doc="K_x (negative: the bearing's destabilising stiffness)")
    notch: bool = opt(True, doc="notch filter at the spin frequency in this axis")


@dataclass(frozen=True)
class AxialAxis:
    """The axial control axis, Table 5.7 'Axial' (no synchronous load, so no notch)."""

    proportional_gain: float = q("1", 6.0, doc="G_p [V/V]")
    derivative_gain: float = q("s", 0.00181, doc="G_d [V s/V]")
    coil_resistance: float = q("ohm", 2.4, doc="R")
    current_stiffness: float = q("N/A", 1450.0, doc="K_i")
    position_stiffness: float = q("N/m", -10e6, gt=None, lt=0.0, doc="K_x (negative)")
    notch: bool = opt(False, doc="notch filter at the spin frequency in this axis")


@dataclass(frozen=True)
class RotordynamicsSpec:
    """The ``[amb.rotordynamics]`` section: the flexible rotor in the loop (docs/theory/rotor.md).

    The rotor is the sized one with the parts of ``[sizing.rotor]``
    (:mod:`dfwopt.models.rotor.flexible`), reduced to its free-free modes below ``cutoff_factor``
    times the maximum spin frequency; the closed loop's Campbell diagram over
    ``0 .. speed_factor x`` the maximum speed decides (:mod:`dfwopt.analysis.campbell`).
    """

    flexible: bool = opt(True, doc="the flexible rotor (false: the seed's rigid rotor)")
    cutoff_factor: float = q("1", 6.0, ge=2.0,
                             doc="modes kept below this many times the maximum spin frequency "
                                 "(>= 2); 6 reaches past the PD roll-off (2 kHz)")
    speeds: int = opt(100, ge=5, doc="spin speeds of the Campbell diagram")
    speed_factor: float = q("1", 1.3, ge=1.2,
                            doc="the Campbell diagram spans 0 .. this x the maximum speed (1.3 "
                                "covers API's widest margin above it, 26 %)")
    min_operating_speed: float | None = q("rad/s", None,
                                          doc="lower end of the operating range; default "
                                              "spin_speed / 3 (the seed's speed ratio)")
    min_damping_ratio: float = q("1", 0.001, ge=0.0, lt=1.0,
                                 doc="every rotor mode at every speed (and every bending mode "
                                     "in the gain NLP) at least this damped")
    rigid_mode_damping_ratio: float = q("1", 0.2, ge=0.0, lt=1.0,
                                        doc="the gain NLP asks this of the rigid-body modes on "
                                            "the bearings (0.2: amplification factor 2.5, "
                                            "critically damped in API's sense)")
    certificate_max_states: int = opt(50, ge=10,
                                      doc="largest LMI (states) given to Clarabel; a larger "
                                          "reduced loop is certified at a lower cut-off")


@dataclass(frozen=True)
class AMBSpec:
    """The ``[amb]`` section (SI after loading). See the module docstring."""

    radial: RadialAxis = opt(RadialAxis)
    axial: AxialAxis = opt(AxialAxis)
    # controller and electronics (Table 5.7)
    controller_time_constant: float = q("s", 1.0 / 13000.0, doc="tau_pd of the PD roll-off")
    amplifier_forward_gain: float = q("1", 942.0, doc="k_PA [V/V]")
    amplifier_feedback_gain: float = q("ohm", 0.997, doc="gamma [V/A]")
    amplifier_overall_gain: float = q("A/V", 1.0, doc="K_PA in (5.2), (5.3)")
    coil_inductance: float = q("H", 0.15, doc="L")
    voltage_limit: float = q("V", 150.0, doc="V_sat")
    current_limit: float = q("A", 20.0, doc="I_sat")
    sensor_gain: float = q("V/m", 7840.0, doc="K_s")
    sensor_time_constant: float = q("s", 1.0 / 31000.0, doc="tau_s")
    notch_frequency: float | None = q("rad/s", None, doc="w_f; default = spin speed")
    notch_quality: float = q("1", 20.0, doc="Q")
    lead_lag: bool = opt(False, doc="insert a lead/lag K_L (s+z)/(s+p) in every axis")
    lead_lag_gain: float = q("1", 4.0, doc="K_L (default p/z: unit DC gain, a pure lead)")
    lead_lag_zero: float = q("rad/s", 2.0 * math.pi * 200.0, doc="z")
    lead_lag_pole: float = q("rad/s", 2.0 * math.pi * 800.0, doc="p")
    # rotor operation (Table 5.6, 5.7)
    spin_speed: float = q("rad/s", rpm_to_rad_s(30000.0), typical="rotor_speed",
                          doc="flywheel speed w_FW")
    eccentricity: float = q("m", 5e-6, ge=0.0, doc="mass-unbalance eccentricity")
    catcher_clearance: float = q("m", 0.35e-3, doc="catcher-bearing clearance")
    module_depth: float = q("m", 10.0, ge=0.0,
                            doc="height above the bit of the rotor's centre of mass in the "
                                "collar (the FEM models; the lumped collar is rigid)")
    # design disturbance: the BHA at the roller-cone nominal case (Table 5.7)
    top_drive_speed: float = q("rad/s", rpm_to_rad_s(180.0), typical="top_drive_speed",
                               doc="w_d")
    formation_stiffness: float = q("N/m", 100e6, typical="formation_stiffness",
                                   doc="k_c of the drilling case")
    bha_lateral_amplitude: float = q("m", 5e-3, ge=0.0,
                                     doc="radius of the BHA's lateral whirl at w_d")
    bha_axial_amplitude: float = q("m", 1e-3, ge=0.0,
                                   doc="BHA axial vibration amplitude (roller-cone s_0)")
    bha_axial_frequency: float | None = q("rad/s", None,
                                          doc="dominant axial frequency; default b w_d")
    cross_coupled_stiffness: float = q("N/m", 2.0e6, ge=0.0,
                                       doc="destabilising k_xy per radial bearing "
                                           "(scenario cross_coupled); 2e6 N/m takes the "
                                           "Table 5.7 loop from 26 to 9 1/s (2.5e6: onset)")
    sensor_noise: float = q("V", 5e-3, ge=0.0, doc="sensor noise (RMS) in scenario sensor_noise")
    # gain synthesis (CasADi NLP)
    objective: Literal["max_stiffness", "min_displacement"] = opt(
        "max_stiffness", doc="NLP objective")
    decay_rate: float = q("1/s", 20.0, doc="closed-loop decay rate alpha: Re(s) <= -alpha")
    max_sensitivity: float | None = q("1", 4.0, doc="ISO 14839-3 sensitivity peak limit "
                                            "(3: zone A, 4: zone B); none = no limit")
    robust_gain_factor: float = q("1", 2.0, ge=1.0,
                                  doc="radial gains times this must still be stable")
    gain_range: float = q("1", 4.0, gt=1.0,
                          doc="gains are searched in [ref / range, ref * range]")
    # verification
    scenarios: tuple[str, ...] = opt(SCENARIOS, doc="time-domain scenarios to pass")
    duration: float = q("s", 1.0, doc="simulated time per scenario")
    time_step: float = q("s", 2e-5, doc="step of the exact (ZOH/FOH) discretisation")
    saturation_time_fraction: float = q("1", 0.1, ge=0.0, le=1.0,
                                        doc="largest share of time the amplifier may spend "
                                            "saturated")
    seed: int = opt(1, ge=0, doc="random seed of the sensor noise")
    rotordynamics: RotordynamicsSpec = opt(RotordynamicsSpec)

    def _check(self):
        bad = [s for s in self.scenarios if s not in SCENARIOS]
        if bad:
            return [("scenarios", f"unknown scenario {bad[0]!r}; known: {', '.join(SCENARIOS)}")]
        if self.time_step * self.spin_speed > 2 * math.pi / 8:
            return [("time_step", "must resolve the spin frequency (<= 1/8 of its period), got "
                                  f"{self.time_step:g} s")]
        if self.duration < 20 * self.time_step:
            return [("duration", "must be at least 20 time steps")]
        return []

    @property
    def min_operating_speed(self) -> float:
        """Lower end of the operating range [rad/s]."""
        m = self.rotordynamics.min_operating_speed
        return self.spin_speed / 3.0 if m is None else m

    @property
    def spin_frequency_hz(self) -> float:
        return self.spin_speed / (2 * math.pi)

    @property
    def notch_omega(self) -> float:
        return self.spin_speed if self.notch_frequency is None else self.notch_frequency

    @property
    def axial_excitation_frequency(self) -> float:
        """The BHA's dominant axial frequency [rad/s] (roller cone, one lobe: b w_d)."""
        return self.top_drive_speed if self.bha_axial_frequency is None else \
            self.bha_axial_frequency


def check_with_drilling(amb: AMBSpec | None, drilling, file: str) -> None:
    """``[amb] module_depth`` against a FEM ``[drilling]`` model (called when a problem is
    loaded; the lumped collar is rigid and has no places): the rotor's centre of mass must lie
    on the string. Whether the sized rotor's bearings fit too is checked when its length is
    known (:func:`dfwopt.amb.coupled.fem_levitation`, the same key).

    Raises
    ------
    ProblemError
        ``amb.module_depth`` above the string's top.
    """
    from dfwopt.core.errors import ProblemError
    from dfwopt.models.drilling import fem_spec
    if amb is None or drilling.model == "lumped":
        return
    top = fem_spec(drilling).length
    if amb.module_depth >= top:
        raise ProblemError(file, "amb.module_depth",
                           f"{amb.module_depth:g} m is above the top of the {drilling.model} "
                           f"string ({top:.4g} m above the bit)")
