"""The ``[drilling]`` section of a problem file: the lumped BHA and its bits, which model the
drilling stages' nonlinear verification runs on, and the finite-element string of that model.

The lumped parameters are :mod:`dfwopt.models.lumped.params` (seed Table 5.1), the bit laws
:mod:`dfwopt.models.bits` (Tables 5.1, 5.2), the finite-element string
:mod:`dfwopt.models.fem.assembly`; :func:`fem_spec` builds the FEM of ``[drilling.fem]``.
"""
from __future__ import annotations

from dataclasses import dataclass

from dfwopt.models.bits import PDCBit, RollerConeBit
from dfwopt.core.schema import opt, q
from dfwopt.core.units import IN
from dfwopt.models.fem import assembly as fem
from dfwopt.models.fem.assembly import DEFAULT_MUD_DENSITY, AxialLoad, Section
from dfwopt.models.fem.damping import DampingPolicy
from dfwopt.models.lumped.params import BHA

__all__ = ["Drilling", "DrillingFEM", "DRILLING_MODELS", "fem_spec", "fem_model"]

#: the drilling models a verification can run on
DRILLING_MODELS = ("lumped", "fem_bha", "fem_drillstring")


@dataclass(frozen=True)
class DrillingFEM:
    """The ``[drilling.fem]`` table: the finite-element string a FEM verification runs on.

    Defaults are consistent with ``[drilling.bha]`` (the seed helpers
    :func:`~dfwopt.models.fem.assembly.seed_bha_spec` / ``seed_drillstring_spec``, built from this
    file's BHA): one uniform steel collar with the lumped mass m_d and polar inertia J (a 3 in
    bore: 7.08 x 3 in, 531.6 m for Table 5.1), and above it either the lumped top (``fem_bha``:
    K_T, C_T of ``[drilling.bha]`` to the top drive) or 5 x 4.276 in drill pipe of the length
    with G J / L = K_T (``fem_drillstring``: 1,570 m, the top drive clamping it). ``sections``
    / ``drill_pipe`` replace those (full sections, bit up; then the collar's mass and inertia
    are the sections', not ``[drilling.bha]``'s).

    Damping (the seed states none; it decides the FEM onset): the one policy of every FEM
    model, :class:`dfwopt.models.fem.damping.DampingPolicy` (its docstring says why):
    stiffness-proportional, ``ratio`` at ``frequency`` (default: the FEM-BHA's first flexible
    axial mode, 4.83 Hz for Table 5.1) with the SAME beta for both models, and on
    ``fem_drillstring``, which has no absolute C_T (the top drive clamps the pipe), the lumped
    C_T of ``[drilling.bha]`` as torsional mud damping along the string, ``C_T / L_pipe`` per
    metre (0.318 N m s/rad/m for Table 5.1), unless ``torsional_mud`` states it; plus optional
    axial mud damping.

    ``ppmd_depth``: where the PPMD is attached (an :class:`~dfwopt.models.fem.assembly.Attachment`
    at the node there; height above the bit). Default: the collar's centre of mass (mid-length
    of the uniform collar). The lumped model puts the PPMD on a rigid collar, where its place
    does not matter; at the centre of mass the FEM reproduces that coupling in the rigid
    (bit-bounce) mode, and the uniform collar's first flexible axial mode has its node close
    to it, so the FEM verdict differs from the lumped one by the string's flexibility, not by a
    placement the lumped design never chose. A real tool sits in the BHA near the bit: state
    that depth here to verify it there.

    ``geometric_stiffness``: the string's lateral stiffness includes the axial-load (P-delta)
    stiffness of its static load, W_0 = ``[drilling.bha] static_load`` at the bit and the
    weight buoyed in ``[drilling] mud_density`` along it
    (:class:`~dfwopt.models.fem.assembly.AxialLoad`); the axial and torsional blocks, which
    the drilling verification runs on, do not depend on it.
    """

    ratio: float = q("1", 0.05, ge=0.0, doc="structural damping ratio zeta")
    frequency: float | None = q("Hz", None, doc="reference frequency of the damping ratio "
                                "(default: the FEM-BHA's first flexible axial mode)")
    axial_mud: float = q("N*s/m^2", 0.0, ge=0.0, doc="viscous mud damping per unit length "
                         "(whole string; it damps rigid motion too)")
    torsional_mud: float | None = q("N*m*s/(rad*m)", None, ge=0.0, doc="torsional mud "
                                    "damping per unit length (whole string); default: "
                                    "fem_drillstring (no C_T) C_T / drill-pipe length, "
                                    "fem_bha 0 (its top has C_T)")
    n_elements: int = opt(32, ge=1, doc="elements of the default collar (32: onset "
                          "converged to 0.3 % at 5 % damping)")
    n_pipe_elements: int = opt(48, ge=1, doc="elements of the default drill pipe")
    collar_inner_diameter: float = q("m", 3.0 * IN, typical="tool_diameter",
                                     doc="bore of the default collar")
    sections: tuple[Section, ...] | None = opt(None, doc="BHA sections from the bit up "
                                               "(default: the lumped-equivalent collar)")
    drill_pipe: tuple[Section, ...] | None = opt(None, doc="fem_drillstring: drill-pipe "
                                                 "sections (default: K_T-equivalent pipe)")
    cutoff: float | None = q("Hz", None, doc="modal cut-off of the reduction (default 120 Hz)")
    ppmd_depth: float | None = q("m", None, ge=0.0, doc="PPMD attachment height above the "
                                 "bit (default: the collar's centre of mass)")
    h_lambda: float = q("1", 0.5, doc="step factor of fem_sim.default_step")
    geometric_stiffness: bool = opt(True, doc="the axial-load (P-delta) stiffness of W_0 and "
                                    "the buoyed weight in K (false: the unloaded string)")


@dataclass(frozen=True)
class Drilling:
    """The ``[drilling]`` section of a problem file: the BHA and its bits (Table 5.1, 5.2).

    ``model`` is what the drilling stages' nonlinear verification runs on
    (:func:`dfwopt.verification.drilling.verify_by_simulation`): ``"lumped"`` (default, the
    seed's 2-DOF BHA, :mod:`dfwopt.sim.lumped`), ``"fem_bha"`` or ``"fem_drillstring"``
    (the finite-element string of ``[drilling.fem]``, :mod:`dfwopt.sim.fem`). The
    linear search stays on the lumped model either way. Stages state their own operating
    points (speed, formation stiffness) in their sections.

    ``mud_density``: the mud the string stands in (the seed states none; default 1,200 kg/m^3,
    10 lb/gal, a common water-based mud). It buoys the string's weight, which with
    ``bha.static_load`` at the bit sets the static axial force of every FEM model
    (:meth:`axial_load`): compression below the neutral point, tension above.
    """

    bha: BHA = opt(BHA)
    bit: str = opt("pdc", doc="'pdc' or 'roller_cone'")
    pdc: PDCBit = opt(PDCBit)
    roller_cone: RollerConeBit = opt(RollerConeBit)
    model: str = opt("lumped", doc="'lumped', 'fem_bha' or 'fem_drillstring': the model of "
                     "the nonlinear verification")
    fem: DrillingFEM = opt(DrillingFEM)
    mud_density: float = q("kg/m^3", DEFAULT_MUD_DENSITY, ge=0.0, typical=(500.0, 3000.0),
                           doc="drilling-mud density: the buoyancy of the string in the FEM "
                               "models' static axial load (default 10 lb/gal)")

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

    def axial_load(self, geometric_stiffness: bool | None = None) -> AxialLoad:
        """The static axial load of this section's FEM strings: W_0 = ``bha.static_load`` at
        the bit, the weight buoyed in ``mud_density``; ``geometric_stiffness`` default
        ``fem.geometric_stiffness``."""
        on = self.fem.geometric_stiffness if geometric_stiffness is None else geometric_stiffness
        return AxialLoad(geometric_stiffness=bool(on), static_load=float(self.bha.static_load),
                         mud_density=float(self.mud_density))

    def fem_model(self, attachments=(), station_depths=()):
        """The :class:`~dfwopt.models.fem.assembly.FEMModel` of ``model`` (a FEM) with these
        attachments (:class:`~dfwopt.models.fem.assembly.Attachment`) and nodes at
        ``station_depths`` [m above the bit]."""
        return fem_model(self, attachments, station_depths)


def fem_spec(drilling: "Drilling", attachments=(), station_depths=()):
    """The :class:`~dfwopt.models.fem.assembly.FEMSpec` of ``drilling.model`` (``[drilling.fem]``
    with ``[drilling.bha]``'s defaults; :class:`DrillingFEM`), damped by the one policy
    (:class:`~dfwopt.models.fem.damping.DampingPolicy`), loaded by W_0 and the buoyed weight
    (:meth:`Drilling.axial_load`)."""
    if drilling.model not in ("fem_bha", "fem_drillstring"):
        raise ValueError(f"model: {drilling.model!r} is not a FEM")
    f, b = drilling.fem, drilling.bha
    sections = f.sections or (fem.lumped_equivalent_section(
        mass=b.mass, inertia=b.inertia, inner_diameter=f.collar_inner_diameter,
        n_elements=f.n_elements),)
    top = fem.LumpedTop(torsional_stiffness=b.torsional_stiffness,
                        torsional_damping=b.torsional_damping)
    pipe = ()
    if drilling.model == "fem_drillstring":
        pipe = f.drill_pipe or (fem.Section(
            outer_diameter=5.0 * IN, inner_diameter=4.276 * IN,
            length=fem.drill_pipe_length(b.torsional_stiffness), n_elements=f.n_pipe_elements,
            name="5 in drill pipe"),)
    policy = DampingPolicy(ratio=f.ratio, frequency_hz=f.frequency, axial_mud=f.axial_mud,
                           torsional_mud=f.torsional_mud)
    return policy.spec(sections, top, pipe, attachments=tuple(attachments),
                       station_depths=tuple(float(x) for x in station_depths),
                       axial_load=drilling.axial_load())


def fem_model(drilling: "Drilling", attachments=(), station_depths=()):
    """:func:`fem_spec` assembled (``station_depths``: heights above the bit [m] that are
    nodes, the bearing stations of rotor modules)."""
    return fem.assemble(fem_spec(drilling, attachments, station_depths))
