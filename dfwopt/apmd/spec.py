"""The ``[apmd]`` section of a problem file: :class:`APMDSpec`; the modules' rotor and their
places in the collar for a FEM verification (:func:`module_rotor`, :func:`module_depths`,
:func:`check_with_drilling`)."""
from __future__ import annotations

from dataclasses import dataclass

from dfwopt.verification.disturbances import VerificationSpec
from dfwopt.core.schema import opt, q

__all__ = ["APMDSpec", "module_rotor", "module_depths", "check_with_drilling"]


@dataclass(frozen=True)
class APMDSpec:
    """The ``[apmd]`` section of a problem file (SI after loading)."""

    speed: float = q("rad/s", typical="top_drive_speed", doc="top-drive speed of the design point")
    formation_stiffness: float | None = q("N/m", None, typical="formation_stiffness",
                                          doc="k_c; default the PDC bit's")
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
    t_end: float = q("s", 20.0, doc="simulated time of the bare BHA's run (the design "
                     "disturbance); the verification's follows from [apmd.verification]")
    kick_velocity: float = q("m/s", 5e-3, doc="large disturbance: axial velocity kick of the "
                             "BHA from steady drilling (the design disturbance)")
    small_kick_velocity: float = q("m/s", 1e-3, doc="small disturbance (linear regime)")
    startup_check: bool = opt(True, doc="also simulate a start-up (bit on bottom, top drive "
                              "ramped from rest) and report it; it is not a pass criterion")
    verification: VerificationSpec = opt(VerificationSpec, doc="pass criteria, simulated "
                                         "time and disturbance set (default: steady small "
                                         "kick, kick, start-up reported)")
    module_depth: float = q("m", 5.0, ge=0.0, doc="FEM verification: height above the bit of "
                            "the lowest module's rotor centre of mass (the lumped model has no "
                            "places)")
    module_spacing: float = q("m", 4.0, doc="FEM verification: pitch between the modules' "
                              "centres of mass, stacked upward in the collar (a 12 ft module "
                              "with its connections)")

    def _check(self):
        for k in ("natural_frequency_range", "damping_ratio_range"):
            lo, hi = getattr(self, k)
            if not lo < hi:
                return [(k, f"lower bound {lo:g} must be below upper bound {hi:g}")]
        return []



def module_rotor(mass: float):
    """One module's rotor for the FEM verification: a rigid hollow cylinder of the seed rotor's
    geometry (:meth:`FlywheelRotor.seed`: 87.6 / 62.2 mm radii, 1.341 m long, bearings 0.1 m in
    from its ends, seed Table 5.6) and mass ``mass`` [kg] (its density scaled, so the inertias
    follow the mass; at the seed's 132 kg it is the seed rotor)."""
    from dfwopt.models.rotor.rigid import FlywheelRotor
    s = FlywheelRotor.seed()
    return FlywheelRotor.from_hollow_cylinder(s.outer_radius, s.inner_radius, s.length,
                                              mass=float(mass))


def module_depths(spec: APMDSpec, n_modules: int) -> tuple[float, ...]:
    """Heights above the bit [m] of the rotor centres of mass of ``n_modules`` modules stacked
    upward from ``module_depth`` at ``module_spacing``."""
    return tuple(float(spec.module_depth + q_ * spec.module_spacing) for q_ in range(n_modules))


def check_with_drilling(apmd: APMDSpec | None, drilling, file: str) -> None:
    """The ``[apmd]`` modules against a FEM ``[drilling]`` model (called when a problem is
    loaded; the lumped model has no places): every module a candidate may have
    (``max_modules``, stacked by :func:`module_depths`) must have both radial bearings of the
    seed rotor's geometry (:func:`module_rotor`) between the bit and the BHA's top (the length
    of its FEM sections; ``fem_drillstring``'s drill pipe is not the BHA).

    Raises
    ------
    ProblemError
        ``apmd.module_depth``: the lowest module's lower bearing below the bit, or its upper
        bearing above the BHA's top; ``apmd.module_spacing``: the stack of ``max_modules``
        reaches above the BHA's top.
    """
    from dfwopt.core.errors import ProblemError
    from dfwopt.models.fem.assembly import lumped_equivalent_section
    if apmd is None or drilling.model == "lumped":
        return
    r = module_rotor(1.0)
    up, down = float(r.bearing_a_position), float(-r.bearing_b_position)
    f, b = drilling.fem, drilling.bha
    try:
        secs = f.sections or (lumped_equivalent_section(
            mass=b.mass, inertia=b.inertia, inner_diameter=f.collar_inner_diameter),)
    except ValueError as exc:      # the same rule the FEM model states when it is built
        raise ProblemError(file, "drilling.fem.collar_inner_diameter", str(exc)) from None
    top = float(sum(s_.length for s_ in secs))
    what = ("[drilling.fem] sections" if drilling.fem.sections else
            "the lumped-equivalent collar of [drilling.bha]")
    where = f"the BHA's top at {top:.4g} m above the bit ({what}, model {drilling.model!r})"
    d0 = apmd.module_depth
    if d0 - down < 0:
        raise ProblemError(file, "apmd.module_depth",
                           f"{d0:.4g} m puts the lowest module's lower bearing {down - d0:.3g} m "
                           f"below the bit (the rotor's bearings sit {down:.4g} m either side "
                           f"of its centre of mass); use >= {down:.4g} m")
    if d0 + up > top:
        raise ProblemError(file, "apmd.module_depth",
                           f"{d0:.4g} m puts the lowest module's upper bearing at "
                           f"{d0 + up:.4g} m, above {where}; use <= {top - up:.4g} m")
    n = apmd.max_modules
    hi = module_depths(apmd, n)[-1] + up
    if hi > top:
        fit = int((top - up - d0) // apmd.module_spacing) + 1
        pitch = (top - up - d0) / (n - 1)
        raise ProblemError(file, "apmd.module_spacing",
                           f"max_modules = {n} modules stacked from {d0:.4g} m at "
                           f"{apmd.module_spacing:.4g} m put the top one's upper bearing at "
                           f"{hi:.4g} m, above {where}: {fit} fit; lower module_spacing to "
                           f"<= {pitch:.4g} m or max_modules to {fit}")
