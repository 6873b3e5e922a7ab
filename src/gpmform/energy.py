"""Electrical energy of a plan against each vehicle's battery.

Power per vehicle and instant is :func:`gpmform.vehicle.power_components` in the wind at the
vehicle's own position (the model the optimiser and the verification use); energies are
trapezoidal integrals over the dense verification grid, in watt-hours. Also: a pre-solve
lower bound of a mission's energy (steady level flight at the best-endurance airspeed in
still air) and the verification row that every vehicle lands with its reserve.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gpmform.formation import FormationModel
from gpmform.vehicle import level_flight_power, power_components
from gpmform.verify import Check

__all__ = [
    "COMPONENTS",
    "battery_check",
    "battery_shortfall",
    "energy_summary",
    "power_samples",
]

#: Power terms of :func:`power_samples`, in the order they stack to the shaft power.
COMPONENTS: tuple[str, ...] = ("induced", "profile", "parasitic", "climb", "acceleration")
_WH = 3600.0


def _power_function(model: FormationModel) -> ca.Function:
    t, x, u = ca.SX.sym("t"), ca.SX.sym("x", 12), ca.SX.sym("u", 4)
    pc = power_components(x, u, model.wind.velocity_world(t, x[0:3]), model.params)
    names = [*COMPONENTS, "shaft", "electrical", "axial_ratio"]
    return ca.Function("vehicle_power", [t, x, u], [pc[n] for n in names], ["t", "x", "u"], names)


def power_samples(
    model: FormationModel, t: np.ndarray, states: np.ndarray, controls: np.ndarray
) -> dict[str, np.ndarray]:
    """Every power term of every vehicle on a time grid [W].

    Parameters
    ----------
    t : ndarray, shape (m,)
    states : ndarray, shape (V, m, 12)
    controls : ndarray, shape (V, m, 4)

    Returns
    -------
    dict of ndarray, shape (V, m)
        :data:`COMPONENTS`, ``"shaft"``, ``"electrical"`` and ``"axial_ratio"``.
    """
    f = _power_function(model).map(t.size)
    out: dict[str, list[np.ndarray]] = {}
    for xi, ui in zip(states, controls, strict=True):
        res = f.call({"t": t[None, :], "x": xi.T, "u": ui.T})
        for name, val in res.items():
            out.setdefault(name, []).append(np.asarray(val).ravel())
    return {k: np.stack(v) for k, v in out.items()}


def energy_summary(
    model: FormationModel,
    t: np.ndarray,
    states: np.ndarray,
    controls: np.ndarray,
    power: dict[str, np.ndarray] | None = None,
) -> dict[str, Any]:
    """The ``energy`` table of ``summary.json``: shaft and electrical Wh per vehicle, the
    battery share each uses, and the reading of the rotor data behind the power.
    ``power``: the :func:`power_samples` of these arrays, when the caller has them."""
    p = model.params
    pw = power if power is not None else power_samples(model, t, states, controls)
    shaft = np.trapezoid(pw["shaft"], t, axis=1) / _WH
    elec = np.trapezoid(pw["electrical"], t, axis=1) / _WH
    parts = {c: np.trapezoid(pw[c], t, axis=1) / _WH for c in COMPONENTS}
    vehicles = {
        name: {
            "shaft_Wh": float(shaft[i]),
            "electrical_Wh": float(elec[i]),
            "battery_share": float(elec[i] / p.battery_Wh),
            "components_shaft_Wh": {c: float(parts[c][i]) for c in COMPONENTS},
            "max_electrical_W": float(np.max(pw["electrical"][i])),
        }
        for i, name in enumerate(model.names)
    }
    return {
        "power_reading": p.power_reading,
        "implied_figure_of_merit": p.implied_figure_of_merit,
        "figure_of_merit": p.figure_of_merit if p.power_reading == "figure_of_merit" else None,
        "drivetrain_efficiency": p.drivetrain_efficiency,
        "battery_Wh": p.battery_Wh,
        "battery_reserve": p.battery_reserve,
        "shaft_Wh": float(np.sum(shaft)),
        "electrical_Wh": float(np.sum(elec)),
        "max_battery_share": float(np.max(elec) / p.battery_Wh),
        "min_axial_ratio": float(np.min(pw["axial_ratio"])),
        "vehicles": vehicles,
    }


def battery_check(model: FormationModel, energy: dict[str, Any]) -> Check:
    """The verification row: the smallest battery fraction left at landing >= reserve."""
    left = 1.0 - energy["max_battery_share"]
    return Check("battery reserve at landing", left, model.params.battery_reserve, ">=", "fraction")


def best_endurance_power_W(model: FormationModel) -> float:
    """Least electrical power of steady level flight in still air over airspeeds 0-30 m/s."""
    speeds = np.linspace(0.0, 30.0, 301)
    return float(np.min(level_flight_power(speeds, model.params)))


def battery_shortfall(model: FormationModel, duration_s: float) -> str | None:
    """A one-line error if the mission clearly exceeds the battery, else None.

    The estimate is a lower bound for missions without updrafts: every vehicle needs at
    least the best-endurance level-flight power for ``duration_s``.
    """
    p = model.params
    p_min = best_endurance_power_W(model)
    need = p_min * duration_s / _WH
    usable = p.battery_Wh * (1.0 - p.battery_reserve)
    if need <= usable:
        return None
    return (
        f"vehicle.battery_Wh: every vehicle needs at least {need:.1f} Wh for "
        f"mission.duration_s = {duration_s:g} s ({p_min:.1f} W at the "
        f"best-endurance airspeed), but vehicle.battery_Wh = {p.battery_Wh:g} Wh with "
        f"vehicle.battery_reserve = {p.battery_reserve:g} leaves {usable:.1f} Wh; raise "
        f"battery_Wh to at least {need / (1.0 - p.battery_reserve):.1f} or shorten the flight"
    )
