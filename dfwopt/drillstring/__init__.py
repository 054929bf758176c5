"""The drillstring's bottom-hole assembly: parameters, linear (delay) models for stability, and
the nonlinear time-domain simulator that verifies every candidate."""
from .params import BHA, PPMD, Drilling, PDCBit, RollerConeBit, ShockAbsorber, rad_s_to_rpm, rpm_to_rad_s
from . import fem, fem_linear
from .fem import FEMModel, FEMSpec, ReducedModel, assemble

__all__ = ["BHA", "Drilling", "PPMD", "PDCBit", "RollerConeBit", "ShockAbsorber", "rad_s_to_rpm",
           "rpm_to_rad_s", "fem", "fem_linear", "FEMModel", "FEMSpec", "ReducedModel", "assemble"]
