"""What a plan minimises: the running cost of one vehicle (the seed's index, electrical
power, or a weighted sum) and the final time (fixed, or free in a range).

``solver.objective`` weighs w_s |U|^2 [N^2] (the seed's J = sum_i integral |U_i|^2 dt) and
w_e P_elec [W] (so the electrical term integrates to joules), P_elec from
:func:`gpmform.vehicle.electrical_power` in the wind at the vehicle's own position: C^inf
in state and control, so the NLP sees exact derivatives.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from gpmform import ocp
from gpmform.scenario import Scenario
from gpmform.vehicle import electrical_power

from .model import FormationModel

__all__ = ["final_time", "vehicle_cost", "yaw_accel_weight"]


def final_time(scn: Scenario) -> float | ocp.Free:
    """The phase's final time: ``mission.duration_s``, or free within its range (the
    optimiser then chooses the flight time; the midpoint is the guess)."""
    m = scn.mission
    if m.duration_range_s is None:
        return m.duration_s
    lo, hi = m.duration_range_s
    return ocp.Free(lo, hi, guess=m.duration_s, scale=m.duration_s)


def vehicle_cost(model: FormationModel, wind: Any, t: Any, x: Any, u: Any) -> Any:
    """Running cost of one vehicle at one node (CasADi).

    Parameters
    ----------
    model : FormationModel
    wind : WindField
        The wind the vehicle flies in (the scenario's, or a re-plan's forecast).
    t, x, u : casadi
        Time [s], the vehicle's 12 states and 4 controls.
    """
    weights = model.scenario.solver.objective
    w_seed = weights.get("seed", 0.0)
    w_elec = weights.get("electrical", 0.0)
    seed = ca.sumsqr(u)
    if w_elec == 0.0:
        return seed if w_seed == 1.0 else w_seed * seed
    elec = electrical_power(x, u, wind.velocity_world(t, x[0:3]), model.params)
    return w_elec * elec if w_seed == 0.0 else w_seed * seed + w_elec * elec


def yaw_accel_weight(model: FormationModel) -> float:
    """``formation.yaw_accel_weight`` in the units of the objective: the key is per unit of
    the seed's index, so it is scaled by the objective's running cost at hover over the
    seed's, (w_s U_h^2 + w_e P_elec,h) / U_h^2 (U_h = m g, still air); the regularisation
    then weighs the same against the cost whatever the cost measures."""
    w = model.scenario.formation.yaw_accel_weight
    weights = model.scenario.solver.objective
    ratio = weights.get("seed", 0.0)
    if weights.get("electrical", 0.0) > 0.0:
        u_h = model.params.hover_thrust_N
        u = ca.DM([u_h, 0.0, 0.0, 0.0])
        p_h = float(electrical_power(ca.DM.zeros(12), u, ca.DM.zeros(3), model.params))
        ratio += weights["electrical"] * p_h / u_h**2
    return w * ratio
