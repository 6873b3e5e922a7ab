"""Quadrotor model: Table-1 parameters, 12-state dynamics in wind, mixer, shaft power and
the momentum-theory power model.

Works on CasADi symbols and NumPy arrays alike. Imports nothing from :mod:`gpmform.ocp`
or any higher layer. Equations: ``docs/model.md``.
"""

from .dynamics import (
    CONTROL_NAMES,
    CONTROL_UNITS,
    MOMENT_AXES,
    N_CONTROLS,
    N_STATES,
    STATE_NAMES,
    STATE_UNITS,
    aero_forces,
    dynamics_function,
    lateral_accel,
    rhs,
    rotation_body_to_world,
    thrust_axis_world,
)
from .mixer import (
    controls_from_rotor_speeds,
    rotor_speeds,
    rotor_speeds_squared,
    shaft_power,
    shaft_power_from_controls,
)
from .params import RotorDataWarning, VehicleParams
from .power import (
    electrical_power,
    induced_velocity,
    level_flight_power,
    power_components,
    rotor_power,
)

__all__ = [
    "RotorDataWarning",
    "CONTROL_NAMES",
    "lateral_accel",
    "CONTROL_UNITS",
    "MOMENT_AXES",
    "N_CONTROLS",
    "N_STATES",
    "STATE_NAMES",
    "STATE_UNITS",
    "VehicleParams",
    "aero_forces",
    "controls_from_rotor_speeds",
    "dynamics_function",
    "electrical_power",
    "induced_velocity",
    "level_flight_power",
    "power_components",
    "rhs",
    "rotation_body_to_world",
    "rotor_power",
    "rotor_speeds",
    "rotor_speeds_squared",
    "shaft_power",
    "shaft_power_from_controls",
    "thrust_axis_world",
]
