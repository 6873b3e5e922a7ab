"""The running cost of one vehicle: the seed's index, electrical power, or a weighted sum.

``solver.objective`` weighs w_s |U|^2 [N^2] (the seed's J = sum_i integral |U_i|^2 dt) and
w_e P_elec [W] (so the electrical term integrates to joules), P_elec from
:func:`gpmform.vehicle.electrical_power` in the wind at the vehicle's own position: C^inf
in state and control, so the NLP sees exact derivatives.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from gpmform.vehicle import electrical_power

from .model import FormationModel

__all__ = ["vehicle_cost"]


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
