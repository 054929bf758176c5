"""Active magnetic bearings of the downhole flywheel (seed sec 2.3, 5.4).

- :mod:`~dfwopt.amb.blocks`      PD with roll-off, lead/lag, notch, amplifier, sensor, actuator
- :mod:`~dfwopt.amb.rotor`       the rigid flywheel rotor on bearings A, B and the axial bearing
- :mod:`~dfwopt.amb.loop`        the 5-axis closed loop (2.31-2.33), stiffness/damping (5.2-5.3)
- :mod:`~dfwopt.amb.gains`       PD gain selection as a CasADi NLP
- :mod:`~dfwopt.amb.certificate` Lyapunov LMI certificate of the decay rate (cvxpy + Clarabel)
- :mod:`~dfwopt.amb.levitation`  nonlinear (saturated) time-domain levitation on a moving BHA
- :mod:`~dfwopt.amb.stage`       the pipeline stage ``run_amb_stage``
- :mod:`~dfwopt.amb.spec`        the ``[amb]`` section of a problem file
"""
from .levitation import BHAMotion, harmonic_bha_motion, simulate
from .loop import closed_loop, equivalent_damping, equivalent_stiffness
from .rotor import FlywheelRotor
from .spec import AMBSpec
from .stage import AMBResult, run_amb_stage

__all__ = ["AMBSpec", "AMBResult", "BHAMotion", "FlywheelRotor", "closed_loop",
           "equivalent_damping", "equivalent_stiffness", "harmonic_bha_motion", "run_amb_stage",
           "simulate"]
