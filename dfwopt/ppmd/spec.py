"""The ``[ppmd]`` section of a problem file: :class:`PPMDSpec`."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from dfwopt.core.units import rpm_to_rad_s
from dfwopt.verification.disturbances import VerificationSpec
from dfwopt.core.schema import opt, q

__all__ = ["PPMDSpec"]

_RPM = rpm_to_rad_s(1.0)


@dataclass(frozen=True)
class PPMDSpec:
    """The ``[ppmd]`` section of a problem file (SI after loading; engineering units accepted).

    Search bounds are ``[low, high]`` pairs; each variable is sampled on a log scale.
    """

    kind: Literal["min_mass", "robust", "pareto"] = opt(
        "robust", doc="'min_mass' (one point), 'robust' (envelope, mass budget) or 'pareto'")
    margin: float = q("1/s", 0.5, ge=0.0, doc="required stability margin: abscissa <= -margin")
    # min_mass: one operating point
    speed: float = q("rad/s", 105.0 * _RPM, typical="top_drive_speed",
                     doc="design top-drive speed (min_mass)")
    formation_stiffness: float | None = q("N/m", None, typical="formation_stiffness",
                                          doc="design k_c (min_mass); default the bit's k_c")
    # robust / pareto: the envelope
    speed_range: tuple[float, float] = q("rad/s", [100.0 * _RPM, 140.0 * _RPM],
                                         typical="top_drive_speed",
                                         doc="envelope speed range (robust, pareto)")
    formation_stiffness_range: tuple[float, float] = q(
        "N/m", [80e6, 120e6], typical="formation_stiffness",
        doc="envelope k_c range (robust, pareto)")
    envelope_grid: tuple[int, int] = opt([4, 4], ge=2,
                                         doc="grid points over speed x k_c in the objective")
    mass_budget_ratio: float = q("1", 0.15, doc="robust: PPMD mass / BHA mass")
    # search bounds
    mass_ratio: tuple[float, float] = q("1", [0.005, 0.5], doc="bounds of m_f / m")
    natural_frequency: tuple[float, float] = q("rad/s", [10.0, 150.0],
                                               doc="bounds of sqrt(k_f / m_f)")
    damping_ratio: tuple[float, float] = q("1", [0.02, 1.0],
                                           doc="bounds of c_f / (2 sqrt(k_f m_f))")
    torsional: bool = opt(False, doc="also design a torsional absorber (J_f = mass ratio x J)")
    torsional_natural_frequency: tuple[float, float] = q("rad/s", [0.2, 20.0])
    torsional_damping_ratio: tuple[float, float] = q("1", [0.02, 2.0])
    linearise_delay: bool = opt(False, doc="couple torsion into the depth of cut (docs/theory/drillstring.md; "
                                "slower, see abscissa_table); false: the seed's axial model")
    # effort and verification
    n_trials: int = opt(200, ge=1, doc="trials of the search (quick: a sixth, at least 30)")
    n_verify: int = opt(5, ge=1, doc="best candidates simulated")
    verification: VerificationSpec = opt(VerificationSpec, doc="pass criteria, simulated "
                                         "time and disturbance set of the nonlinear "
                                         "verification (dfwopt.verification.disturbances)")
    thresholds: Any = opt(None, doc="renamed: [ppmd.verification] (same keys)")
    robustness_damping: tuple[float, ...] = q(
        "1", [0.01, 0.02, 0.05], lt=1.0,
        doc="structural damping ratios of the accepted PPMD's re-check on the FEM BHA "
            "(result ppmd.robustness; [] skips it)")
    bifurcation: bool = opt(True, doc="the bifurcation analysis of bit-bounce at the accepted "
                            "design's worst point and for the bare BHA (result "
                            "ppmd.bifurcation; docs/theory/bifurcation.md)")

    def _check(self):
        if self.thresholds is not None:
            yield "thresholds", ("renamed: write the limits in [ppmd.verification] (same "
                                 "keys, plus the disturbance set: see dfwopt show)")
        for key in ("speed_range", "formation_stiffness_range", "mass_ratio", "natural_frequency",
                    "damping_ratio", "torsional_natural_frequency", "torsional_damping_ratio"):
            lo, hi = getattr(self, key)
            if not lo < hi:
                yield key, f"bounds must satisfy low < high, got [{lo:g}, {hi:g}]"
        z = list(self.robustness_damping)
        if any(b <= a for a, b in zip(z, z[1:])):
            yield "robustness_damping", (f"must increase strictly, got "
                                         f"[{', '.join(f'{x:g}' for x in z)}]")
        if self.torsional and not self.linearise_delay:
            yield "torsional", ("a torsional absorber needs linearise_delay = true: otherwise "
                                "torsion does not act on the depth of cut and is not designed")

