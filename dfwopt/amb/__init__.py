"""Active magnetic bearings of the downhole flywheel (seed sec 2.3, 5.4; SPEC.md sec 7.3).

- :mod:`~dfwopt.amb.blocks`      PD with roll-off, lead/lag, notch, amplifier, sensor, actuator
- :mod:`~dfwopt.amb.rotor`       the rigid flywheel rotor on bearings A, B and the axial bearing
- :mod:`~dfwopt.amb.flexrotor`   the flexible rotor: Timoshenko elements, parts, modal reduction
- :mod:`~dfwopt.amb.loop`        the 5-axis closed loop (2.31-2.33), stiffness/damping (5.2-5.3)
- :mod:`~dfwopt.amb.campbell`    Campbell diagram, critical speeds, API separation margins
- :mod:`~dfwopt.amb.dynamic_stiffness`  the loop's stiffness and damping against frequency
- :mod:`~dfwopt.amb.gains`       PD gain selection as a CasADi NLP
- :mod:`~dfwopt.amb.certificate` Lyapunov LMI certificate of the decay rate (cvxpy + Clarabel)
- :mod:`~dfwopt.amb.levitation`  nonlinear (saturated) time-domain levitation on a moving BHA
- :mod:`~dfwopt.amb.rotordynamics`  the flexible rotor's checks for the stage and the report
- :mod:`~dfwopt.amb.stage`       the pipeline stage ``run_amb_stage``
- :mod:`~dfwopt.amb.spec`        the ``[amb]`` section of a problem file

The names below are imported on first use (the sizing stage reads only the rotor layout, and
needs neither numba nor CasADi's AMB models to load).
"""
from __future__ import annotations

import importlib

_NAMES = {"BHAMotion": "levitation", "harmonic_bha_motion": "levitation",
          "simulate": "levitation", "closed_loop": "loop", "equivalent_damping": "loop",
          "equivalent_stiffness": "loop", "FlywheelRotor": "rotor", "AMBSpec": "spec",
          "AMBResult": "stage", "run_amb_stage": "stage", "FlexibleRotor": "flexrotor",
          "RotorLayout": "flexrotor", "campbell": "campbell",
          "dynamic_stiffness": "dynamic_stiffness"}

__all__ = sorted(_NAMES)


def __getattr__(name: str):
    if name in _NAMES:
        mod = importlib.import_module(f".{_NAMES[name]}", __name__)
        return getattr(mod, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
