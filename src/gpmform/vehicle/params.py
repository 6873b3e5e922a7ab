"""Quadrotor parameters: Table 1 of the seed paper plus documented defaults.

Every field carries its unit in its name or its docstring line; sources are listed in
``docs/model.md``. Parameters are validated when built through :meth:`VehicleParams.from_dict`
or :meth:`VehicleParams.from_toml` and also on direct construction.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gpmform._backend import check_real, shown

__all__ = ["VehicleParams"]

# Field name -> (constraint, human description). Constraints: ">0", ">=0", "any".
_CONSTRAINTS: dict[str, str] = {
    "mass_kg": ">0",
    "arm_m": ">0",
    "k_thrust": ">0",
    "k_torque": ">0",
    "ixx": ">0",
    "iyy": ">0",
    "izz": ">0",
    "air_density": ">0",
    "rotor_area_m2": ">0",
    "body_area_m2": ">=0",
    "drag_coeff": ">=0",
    "damping_roll": ">=0",
    "damping_pitch": ">=0",
    "damping_yaw": ">=0",
    "cp_offset_m": "any",
    "body_volume_m3": ">=0",
    "added_mass_coeff": ">=0",
    "gravity": ">0",
    "thrust_smooth_N": ">0",
    "speed_smooth_mps": ">0",
}


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of one quadrotor (SI units).

    Attributes
    ----------
    mass_kg : float
        Mass m [kg]. Seed Table 1: 0.5.
    arm_m : float
        Rotor distance from the centre of mass d [m]. Table 1: 0.075.
    k_thrust : float
        Rotor thrust coefficient k_T [N/(rad/s)^2], T_i = k_T w_i^2. Table 1: 1.105e-5.
    k_torque : float
        Rotor reaction-torque coefficient k_d [N m/(rad/s)^2], Q_i = k_d w_i^2.
        Table 1: 1.779e-7.
    ixx, iyy, izz : float
        Principal moments of inertia [kg m^2]. Table 1: 0.0219, 0.0219, 0.0366.
    air_density : float
        Air density rho [kg/m^3]. Table 1: 1.184.
    rotor_area_m2 : float
        TOTAL swept area A of the four rotors [m^2] (used in momentum theory).
        Table 1: 0.02.
    body_area_m2 : float
        Body cross-section S for drag [m^2]. Not in the seed; default 0.01 (assumption).
    drag_coeff : float
        Body drag coefficient C_d [-]. Not in the seed; default 1.0 (bluff body).
    damping_roll, damping_pitch, damping_yaw : float
        Linear aerodynamic damping-moment coefficients d_f [N m s/rad].
        Not in the seed; defaults 5.567e-4, 5.567e-4, 6.354e-4.
    cp_offset_m : float
        Height of the body centre of pressure above the centre of mass along body z [m],
        the lever arm of the wind-disturbance moment. Default 0.01 (assumption).
    body_volume_m3 : float
        Volume of air displaced by the body [m^3], for the pressure-gradient force in an
        accelerating wind. Default 4e-4 (assumption).
    added_mass_coeff : float
        Added-mass coefficient C_a [-] (0.5 for a sphere). Default 0.5.
    gravity : float
        Gravitational acceleration g [m/s^2]. Default 9.81.
    thrust_smooth_N : float
        Smoothing scale of the induced-velocity law near zero thrust [N]. Default 1e-2.
    speed_smooth_mps : float
        Smoothing scale of |v_rel| in the drag law [m/s]. Default 1e-2.
    """

    mass_kg: float = 0.5
    arm_m: float = 0.075
    k_thrust: float = 1.105e-5
    k_torque: float = 1.779e-7
    ixx: float = 0.0219
    iyy: float = 0.0219
    izz: float = 0.0366
    air_density: float = 1.184
    rotor_area_m2: float = 0.02
    body_area_m2: float = 0.01
    drag_coeff: float = 1.0
    damping_roll: float = 5.567e-4
    damping_pitch: float = 5.567e-4
    damping_yaw: float = 6.354e-4
    cp_offset_m: float = 0.01
    body_volume_m3: float = 4e-4
    added_mass_coeff: float = 0.5
    gravity: float = 9.81
    thrust_smooth_N: float = 1e-2
    speed_smooth_mps: float = 1e-2

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            _check_number(f.name, value)
            rule = _CONSTRAINTS[f.name]
            if rule == ">0" and not value > 0:
                raise ValueError(f"vehicle.{f.name} must be > 0 (got {shown(value)})")
            if rule == ">=0" and not value >= 0:
                raise ValueError(f"vehicle.{f.name} must be >= 0 (got {shown(value)})")
            object.__setattr__(self, f.name, float(value))
        for a, b, c in (("ixx", "iyy", "izz"), ("iyy", "izz", "ixx"), ("izz", "ixx", "iyy")):
            if getattr(self, c) > getattr(self, a) + getattr(self, b) + 1e-15:
                raise ValueError(
                    f"vehicle.{c} must be <= vehicle.{a} + vehicle.{b} (principal inertias "
                    f"obey the triangle inequality; got {c}={getattr(self, c)!r})"
                )

    # ------------------------------------------------------------------ builders
    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> VehicleParams:
        """Build from a plain mapping (e.g. the scenario's ``[vehicle]`` table).

        Missing keys take the Table-1 / documented defaults; unknown keys are rejected.

        Raises
        ------
        ValueError
            One-line message naming the offending ``vehicle.<field>`` and the fix.
        """
        if not isinstance(d, dict):
            raise ValueError(f"vehicle must be a table of parameters (got {type(d).__name__})")
        known = {f.name for f in dataclasses.fields(cls)}
        for key in d:
            if key not in known:
                raise ValueError(
                    f"vehicle.{key} is not a vehicle parameter; remove it or use one of: "
                    + ", ".join(sorted(known))
                )
        return cls(**d)

    @classmethod
    def from_toml(cls, path: str | Path) -> VehicleParams:
        """Load from a TOML file: its ``[vehicle]`` table if present, else the whole file."""
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
        return cls.from_dict(data.get("vehicle", data))

    def to_dict(self) -> dict[str, float]:
        """Plain mapping of every field (round-trips through :meth:`from_dict`)."""
        return dataclasses.asdict(self)

    # --------------------------------------------------------------- properties
    @property
    def hover_thrust_N(self) -> float:
        """Total thrust that balances gravity, m g [N]."""
        return self.mass_kg * self.gravity

    @property
    def hover_rotor_speed_radps(self) -> float:
        """Rotor speed at hover, sqrt(m g / (4 k_T)) [rad/s] (about 333 for Table 1)."""
        return math.sqrt(self.hover_thrust_N / (4.0 * self.k_thrust))

    @property
    def hover_induced_velocity_mps(self) -> float:
        """Momentum-theory induced velocity at hover, sqrt(m g / (2 rho A)) [m/s]."""
        return math.sqrt(self.hover_thrust_N / (2.0 * self.air_density * self.rotor_area_m2))

    def thrust_to_weight(self, u1_max_N: float) -> float:
        """Thrust-to-weight ratio for a total-thrust limit ``u1_max_N`` [N]."""
        return u1_max_N / self.hover_thrust_N


def _check_number(name: str, value: object) -> None:
    check_real("vehicle", name, value)
