"""Quadrotor parameters: Table 1 of the seed paper plus documented defaults.

Every field carries its unit in its name or its docstring line; sources are listed in
``docs/model.md``. Parameters are validated when built through :meth:`VehicleParams.from_dict`
or :meth:`VehicleParams.from_toml` and also on direct construction.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import sys
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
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
    "induced_power_factor": ">=1",
    "profile_power_K": ">=0",
    "figure_of_merit": "(0,1/k]",
    "drivetrain_efficiency": "(0,1]",
    "battery_Wh": ">0",
    "battery_reserve": "[0,1)",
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
    induced_power_factor : float
        Induced-power factor kappa [-] over ideal momentum theory (tip loss, non-uniform
        inflow). Default 1.15 (Leishman, *Principles of Helicopter Aerodynamics*, ch. 3).
    profile_power_K : float
        Edgewise growth of profile power, P0 = P0_hover (1 + K mu^2) [-]. Default 4.65
        (Leishman, ch. 5).
    figure_of_merit : float
        Hover figure of merit [-] used when k_T, k_d and A are inconsistent (they imply a
        figure of merit >= 1/kappa, as Table 1 does). Default 0.65 (small rotors reach
        0.5-0.65). Must be <= 1/kappa.
    drivetrain_efficiency : float
        Motor and ESC efficiency from battery to shaft [-]. Default 0.7 (assumption).
    battery_Wh : float
        Usable battery energy per vehicle when full [Wh]. Default 20 (assumption: a
        3S 1800 mAh LiPo).
    battery_reserve : float
        Fraction of ``battery_Wh`` every vehicle must still hold at landing [-].
        Default 0.2.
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
    induced_power_factor: float = 1.15
    profile_power_K: float = 4.65
    figure_of_merit: float = 0.65
    drivetrain_efficiency: float = 0.7
    battery_Wh: float = 20.0
    battery_reserve: float = 0.2

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            _check_number(f.name, value)
            rule = _CONSTRAINTS[f.name]
            if rule == ">0" and not value > 0:
                raise ValueError(f"vehicle.{f.name} must be > 0 (got {shown(value)})")
            if rule == ">=0" and not value >= 0:
                raise ValueError(f"vehicle.{f.name} must be >= 0 (got {shown(value)})")
            if rule == ">=1" and not value >= 1:
                raise ValueError(f"vehicle.{f.name} must be >= 1 (got {shown(value)})")
            if rule == "(0,1]" and not 0 < value <= 1:
                raise ValueError(f"vehicle.{f.name} must be in (0, 1] (got {shown(value)})")
            if rule == "[0,1)" and not 0 <= value < 1:
                raise ValueError(f"vehicle.{f.name} must be in [0, 1) (got {shown(value)})")
            object.__setattr__(self, f.name, float(value))
        for a, b, c in (("ixx", "iyy", "izz"), ("iyy", "izz", "ixx"), ("izz", "ixx", "iyy")):
            if getattr(self, c) > getattr(self, a) + getattr(self, b) + 1e-15:
                raise ValueError(
                    f"vehicle.{c} must be <= vehicle.{a} + vehicle.{b} (principal inertias "
                    f"obey the triangle inequality; got {c}={getattr(self, c)!r})"
                )
        kappa = self.induced_power_factor
        if not 0 < self.figure_of_merit <= 1.0 / kappa:
            raise ValueError(
                f"vehicle.figure_of_merit must be in (0, 1/induced_power_factor = "
                f"{1.0 / kappa:.4g}] (got {self.figure_of_merit!r})"
            )
        if self.power_reading == "figure_of_merit":
            _warn_once(_inconsistent_rotor_message(self))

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
                near = [k for k in known if k.lower() == str(key).lower()]
                near = near or difflib.get_close_matches(str(key), sorted(known), n=3)
                hint = (
                    f"did you mean {', '.join('vehicle.' + k for k in near)}?"
                    if near
                    else ("docs/scenario.md lists the vehicle keys")
                )
                raise ValueError(f"vehicle.{key} is not a vehicle parameter; {hint}")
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

    @property
    def implied_figure_of_merit(self) -> float:
        """Hover figure of merit k_T^(3/2) / (k_d sqrt(2 rho A/4)) implied by the rotor
        coefficients and the disc area [-]: ideal induced power over k_d w^3, the same at
        every thrust (about 1.90 for Table 1)."""
        a_rotor = self.rotor_area_m2 / 4.0
        return self.k_thrust**1.5 / (self.k_torque * math.sqrt(2.0 * self.air_density * a_rotor))

    @property
    def power_reading(self) -> str:
        """Which reading of the rotor data sets the profile power.

        ``"coefficients"`` when kappa x the implied figure of merit is below 1: hover
        power is k_d sum(w^3), as the coefficients say. Otherwise ``"figure_of_merit"``:
        hover power is the ideal induced power / ``figure_of_merit`` and k_d only sets the
        yaw moment.
        """
        fm = self.implied_figure_of_merit
        return "coefficients" if self.induced_power_factor * fm < 1.0 else "figure_of_merit"

    def thrust_to_weight(self, u1_max_N: float) -> float:
        """Thrust-to-weight ratio for a total-thrust limit ``u1_max_N`` [N]."""
        return u1_max_N / self.hover_thrust_N


class RotorDataWarning(UserWarning):
    """Rotor coefficients that no real rotor has (a figure of merit >= 1), and the reading
    of them that gpmform uses instead."""


_WARNED: set[str] = set()


def _warn_once(message: str) -> None:
    """Warn once per process and message (every VehicleParams of a scenario is alike),
    attributed to the caller's line outside gpmform (not to a line of gpmform's own)."""
    if message not in _WARNED:
        _WARNED.add(message)
        warnings.warn(message, RotorDataWarning, stacklevel=_outside_gpmform())


def _outside_gpmform() -> int:
    """The ``stacklevel`` of the first frame outside the gpmform package, seen from the
    function that calls ``warnings.warn`` (generated code, such as a dataclass's
    ``__init__``, counts as the package's)."""
    package = str(Path(__file__).resolve().parents[1])

    def inside(name: str) -> bool:
        return name.startswith("<") or str(Path(name).resolve()).startswith(package)

    frame: FrameType | None = sys._getframe(2)
    level = 2
    while frame is not None and inside(frame.f_code.co_filename):
        frame, level = frame.f_back, level + 1
    return level


def _inconsistent_rotor_message(p: VehicleParams) -> str:
    fm = p.implied_figure_of_merit
    why = (
        "no rotor reaches 1"
        if fm >= 1.0
        else f"with induced_power_factor {p.induced_power_factor:g} the profile power is < 0"
    )
    return (
        f"vehicle.k_thrust, k_torque and rotor_area_m2 imply a hover figure of merit of "
        f"{fm:.2f} ({why}); power uses rotor_area_m2 and k_thrust with "
        f"vehicle.figure_of_merit = {p.figure_of_merit:g}, k_torque only the yaw moment"
    )


def _check_number(name: str, value: object) -> None:
    check_real("vehicle", name, value)
