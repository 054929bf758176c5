"""Physical parameters of the lumped BHA, its bit and its attachments (SI units).

The same frozen dataclasses are the ``[drilling]`` sections of problem files (via
:mod:`dfwopt.schema`), and the inputs of the linear models (:mod:`dfwopt.drillstring.linear`)
and of the nonlinear simulator. Defaults are the seed's Table 5.1 (PDC) and Table 5.2 (roller
cone). Table 5.1 prints C_T in "N.s^2/rad"; the unit is N m s/rad (SPEC.md sec 4).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..bits import PDCBit, RollerConeBit
from ..schema import opt, q
from ..units import IN, rad_s_to_rpm, rpm_to_rad_s  # noqa: F401  (re-exported)

__all__ = ["Drilling", "DrillingFEM", "DRILLING_MODELS", "fem_spec", "fem_model", "BHA",
           "PDCBit", "RollerConeBit", "PPMD", "ppmd_physical", "ShockAbsorber", "rpm_to_rad_s",
           "rad_s_to_rpm"]


@dataclass(frozen=True)
class BHA:
    """Lumped drill collar (seed eqs 3.1-3.3, Table 5.1)."""

    mass: float = q("kg", 87_000.0, doc="drill-collar mass m_d")
    inertia: float = q("kg*m^2", 415.0, doc="drill-collar polar inertia J")
    torsional_stiffness: float = q("N*m/rad", 600.0, doc="drill-pipe torsional stiffness K_T")
    torsional_damping: float = q("N*m*s/rad", 500.0, ge=0.0, doc="torsional damping C_T")
    static_load: float = q("N", 100e3, doc="static axial load W_0")


def ppmd_physical(bha_mass, mass_ratio, natural_frequency, damping_ratio):
    """PPMD mass [kg], stiffness [N/m] and damping [N s/m] from its ratios: ``m_f = mu m``,
    ``k_f = m_f w_f^2``, ``c_f = 2 zeta m_f w_f`` (w_f [rad/s]). Arrays broadcast; the one place
    for this conversion."""
    m = np.asarray(mass_ratio, dtype=float) * np.asarray(bha_mass, dtype=float)
    w = np.asarray(natural_frequency, dtype=float)
    out = m, m * w**2, 2.0 * np.asarray(damping_ratio, dtype=float) * m * w
    return tuple(a[()] if a.ndim == 0 else a for a in np.broadcast_arrays(*out))


@dataclass(frozen=True)
class PPMD:
    """Passive proof-mass damper: sprung mass on spring/damper (seed eqs 3.29-3.32).

    ``torsional_*`` may be zero (no torsional absorber; the ring then rides with the collar
    torsionally and only adds inertia if ``inertia`` > 0).
    """

    mass: float = q("kg", doc="sprung mass m_f")
    stiffness: float = q("N/m", ge=0.0, doc="axial stiffness k_f")
    damping: float = q("N*s/m", ge=0.0, doc="axial damping c_f")
    inertia: float = q("kg*m^2", 0.0, ge=0.0, doc="torsional inertia J_f")
    torsional_stiffness: float = q("N*m/rad", 0.0, ge=0.0, doc="k_fT")
    torsional_damping: float = q("N*m*s/rad", 0.0, ge=0.0, doc="c_fT")

    @classmethod
    def from_ratios(cls, bha_mass: float, mass_ratio: float, natural_frequency: float,
                    damping_ratio: float) -> "PPMD":
        """PPMD from mass ratio, natural frequency [rad/s] and damping ratio (seed sec 5.2:
        the 'universal' tuning is 0.15, 30 rad/s, 0.3)."""
        m, k, c = ppmd_physical(bha_mass, mass_ratio, natural_frequency, damping_ratio)
        return cls(mass=float(m), stiffness=float(k), damping=float(c))


@dataclass(frozen=True)
class ShockAbsorber:
    """Shock absorber between bit and collar (seed eq 5.1): the sub carrying the bit."""

    stiffness: float = q("N/m", ge=0.0, doc="k_abs")
    damping: float = q("N*s/m", ge=0.0, doc="c_abs")
    mass: float = q("kg", 200.0, doc="m_abs")


# The FEM section types. fem.py imports PPMD from this module, so the import sits here, after
# PPMD and before the sections that use it (the package imports params first).
from .fem import Damping, Section  # noqa: E402

#: the drilling models a verification can run on
DRILLING_MODELS = ("lumped", "fem_bha", "fem_drillstring")


@dataclass(frozen=True)
class DrillingFEM:
    """The ``[drilling.fem]`` table: the finite-element string a FEM verification runs on.

    Defaults are consistent with ``[drilling.bha]`` (the seed helpers
    :func:`~dfwopt.drillstring.fem.seed_bha_spec` / ``seed_drillstring_spec``, built from this
    file's BHA): one uniform steel collar with the lumped mass m_d and polar inertia J (a 3 in
    bore: 7.08 x 3 in, 531.6 m for Table 5.1), and above it either the lumped top (``fem_bha``:
    K_T, C_T of ``[drilling.bha]`` to the top drive) or 5 x 4.276 in drill pipe of the length
    with G J / L = K_T (``fem_drillstring``: 1,570 m, the top drive clamping it). ``sections``
    / ``drill_pipe`` replace those (full sections, bit up; then the collar's mass and inertia
    are the sections', not ``[drilling.bha]``'s).

    Damping (the seed states none; it decides the FEM onset): stiffness-proportional, ``ratio``
    at ``frequency`` (default: the FEM-BHA's first flexible axial mode, 4.83 Hz for Table 5.1),
    and the SAME beta for both models (:func:`dfwopt.studies.fem_onset._fem_models`: referencing
    the drillstring to its own 0.94 Hz mode would give it five times the collar's damping), plus
    optional mud damping. Note: ``fem_drillstring`` (as ``seed_drillstring_spec``) has no
    absolute torsional damper C_T (the top drive clamps the pipe), and stiffness-proportional
    damping leaves its 0.19 Hz torsional mode at about 0.2 % (the lumped C_T gives 50 %):
    ``torsional_mud = C_T / length`` restores the lumped torsional damping.

    ``ppmd_depth``: where the PPMD is attached (an :class:`~dfwopt.drillstring.fem.Attachment`
    at the node there; height above the bit). Default: the collar's centre of mass (mid-length
    of the uniform collar). The lumped model puts the PPMD on a rigid collar, where its place
    does not matter; at the centre of mass the FEM reproduces that coupling in the rigid
    (bit-bounce) mode, and the uniform collar's first flexible axial mode has its node close
    to it, so the FEM verdict differs from the lumped one by the string's flexibility, not by a
    placement the lumped design never chose. A real tool sits in the BHA near the bit: state
    that depth here to verify it there.
    """

    ratio: float = q("1", 0.05, ge=0.0, doc="structural damping ratio zeta")
    frequency: float | None = q("Hz", None, doc="reference frequency of the damping ratio "
                                "(default: the FEM-BHA's first flexible axial mode)")
    axial_mud: float = q("N*s/m^2", 0.0, ge=0.0, doc="viscous mud damping per unit length "
                         "(whole string; it damps rigid motion too)")
    torsional_mud: float = q("N*m*s/(rad*m)", 0.0, ge=0.0, doc="torsional mud damping per "
                             "unit length (whole string). fem_drillstring has no C_T: the "
                             "lumped C_T spread over the string is C_T / length")
    n_elements: int = opt(32, ge=1, doc="elements of the default collar (32: onset "
                          "converged to 0.3 % at 5 % damping)")
    n_pipe_elements: int = opt(48, ge=1, doc="elements of the default drill pipe")
    collar_inner_diameter: float = q("m", 3.0 * IN, doc="bore of the default collar")
    sections: tuple[Section, ...] | None = opt(None, doc="BHA sections from the bit up "
                                               "(default: the lumped-equivalent collar)")
    drill_pipe: tuple[Section, ...] | None = opt(None, doc="fem_drillstring: drill-pipe "
                                                 "sections (default: K_T-equivalent pipe)")
    cutoff: float | None = q("Hz", None, doc="modal cut-off of the reduction (default 120 Hz)")
    ppmd_depth: float | None = q("m", None, ge=0.0, doc="PPMD attachment height above the "
                                 "bit (default: the collar's centre of mass)")
    h_lambda: float = q("1", 0.5, doc="step factor of fem_sim.default_step")


@dataclass(frozen=True)
class Drilling:
    """The ``[drilling]`` section of a problem file: the BHA and its bits (Table 5.1, 5.2).

    ``model`` is what the drilling stages' nonlinear verification runs on
    (:func:`dfwopt.drillstring.verification.verify_by_simulation`): ``"lumped"`` (default, the
    seed's 2-DOF BHA, :mod:`dfwopt.drillstring.sim`), ``"fem_bha"`` or ``"fem_drillstring"``
    (the finite-element string of ``[drilling.fem]``, :mod:`dfwopt.drillstring.fem_sim`). The
    linear search stays on the lumped model either way. Stages state their own operating
    points (speed, formation stiffness) in their sections.
    """

    bha: BHA = opt(BHA)
    bit: str = opt("pdc", doc="'pdc' or 'roller_cone'")
    pdc: PDCBit = opt(PDCBit)
    roller_cone: RollerConeBit = opt(RollerConeBit)
    model: str = opt("lumped", doc="'lumped', 'fem_bha' or 'fem_drillstring': the model of "
                     "the nonlinear verification")
    fem: DrillingFEM = opt(DrillingFEM)

    def _check(self):
        out = []
        if self.bit not in ("pdc", "roller_cone"):
            out.append(("bit", f"must be 'pdc' or 'roller_cone', got {self.bit!r}"))
        if self.model not in DRILLING_MODELS:
            import difflib
            hint = difflib.get_close_matches(str(self.model), DRILLING_MODELS, n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            out.append(("model", f"must be one of {', '.join(map(repr, DRILLING_MODELS))}, "
                                 f"got {self.model!r}{extra}"))
        if self.model == "fem_bha" and self.fem.drill_pipe:
            out.append(("fem.drill_pipe", "only with model = 'fem_drillstring' (fem_bha has "
                                          "the lumped top)"))
        return out

    def fem_model(self, attachments=()):
        """The :class:`~dfwopt.drillstring.fem.FEMModel` of ``model`` (a FEM) with these
        attachments (:class:`~dfwopt.drillstring.fem.Attachment`)."""
        return fem_model(self, attachments)


def fem_spec(drilling: "Drilling", attachments=()):
    """The :class:`~dfwopt.drillstring.fem.FEMSpec` of ``drilling.model`` (``[drilling.fem]``
    with ``[drilling.bha]``'s defaults; :class:`DrillingFEM`)."""
    from . import fem
    if drilling.model not in ("fem_bha", "fem_drillstring"):
        raise ValueError(f"model: {drilling.model!r} is not a FEM")
    f, b = drilling.fem, drilling.bha
    sections = f.sections or (fem.lumped_equivalent_section(
        mass=b.mass, inertia=b.inertia, inner_diameter=f.collar_inner_diameter,
        n_elements=f.n_elements),)
    # the damping reference: the FEM-BHA's first flexible axial mode, for both models
    ref = f.frequency
    if ref is None:
        top = fem.LumpedTop(torsional_stiffness=b.torsional_stiffness,
                            torsional_damping=b.torsional_damping)
        bha_only = fem.assemble(fem.FEMSpec(sections=tuple(sections), top=top,
                                            damping=fem.Damping(ratio=f.ratio)))
        ref = float(bha_only.damping_reference_hz)
    damping = Damping(ratio=f.ratio, frequency_hz=ref, axial_mud=f.axial_mud,
                      torsional_mud=f.torsional_mud)
    common = dict(sections=tuple(sections), attachments=tuple(attachments), damping=damping)
    if drilling.model == "fem_bha":
        top = fem.LumpedTop(torsional_stiffness=b.torsional_stiffness,
                            torsional_damping=b.torsional_damping)
        return fem.FEMSpec(top=top, **common)
    pipe = f.drill_pipe or (Section(outer_diameter=5.0 * IN, inner_diameter=4.276 * IN,
                                    length=fem.drill_pipe_length(b.torsional_stiffness),
                                    n_elements=f.n_pipe_elements, name="5 in drill pipe"),)
    return fem.FEMSpec(drill_pipe=tuple(pipe), **common)


def fem_model(drilling: "Drilling", attachments=()):
    """:func:`fem_spec` assembled."""
    from . import fem
    return fem.assemble(fem_spec(drilling, attachments))
