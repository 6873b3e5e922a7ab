"""The formation's shared model: vehicles, offsets, wind, terrain and constraint expressions.

Every expression here is written once with CasADi-compatible operations; the formulations
use them symbolically and the verification evaluates the very same expressions
numerically (through ``casadi.Function``), so optimiser and checker cannot disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from gpmform import vehicle as veh
from gpmform.scenario import Scenario
from gpmform.wind import HybridWind
from gpmform.world import KeepOut, Terrain

from .geometry import triangle_offsets, vehicle_names

__all__ = ["FormationModel", "build_model"]


@dataclass(frozen=True)
class FormationModel:
    """Everything the formulations need, derived once from a :class:`Scenario`."""

    scenario: Scenario
    params: veh.VehicleParams
    wind: HybridWind
    terrain: Terrain
    keepouts: tuple[KeepOut, ...]
    offsets: np.ndarray  # (V, 3): p_L - p_i, leader first (zeros)
    names: list[str]
    state_bounds: np.ndarray  # (12, 2)
    control_bounds: np.ndarray  # (4, 2)
    uniform_wind: bool  # followers meet exactly the leader's wind (shift-invariant field)
    rhs_fun: ca.Function  # (t, x[12], u[4]) -> xdot[12] in the scenario's wind
    follower_u_fun: ca.Function  # (t, x_L[12], u_L[4], offset[3]) -> u_i[4]

    @property
    def n_vehicles(self) -> int:
        return len(self.names)

    @property
    def g(self) -> float:
        return self.params.gravity

    @property
    def max_lateral_accel(self) -> float:
        """g tan(phi_max): the bank-angle (turning-radius) limit on lateral acceleration."""
        return self.g * math.tan(math.radians(self.scenario.formation.max_bank_deg))

    # ------------------------------------------------------------------ expressions
    def rhs(self, t: Any, x: Any, u: Any) -> Any:
        """12-state derivative of one vehicle at position x[0:3] in the scenario's wind."""
        return _rhs_in_wind(self.wind, self.params, t, x, u)

    def obstacle_clearance_sq(self, px: Any, py: Any, margin_m: float) -> list[Any]:
        """``d^2 / (R_n + R_s + margin)^2`` for every keep-out; >= 1 is clear."""
        rs = self.scenario.limits.safety_distance_m + margin_m
        return [
            ((px - k.x_m) ** 2 + (py - k.y_m) ** 2) / (k.radius_m + rs) ** 2 for k in self.keepouts
        ]

    def obstacle_softmin(self, points: list[tuple[Any, Any]], margin_m: float) -> Any:
        """Smooth lower bound of the normalised clearance over all (point, keep-out) pairs.

        ``-log(exp(-k c_cap) + sum_j exp(-k c_j)) / k`` with ``c_j = d_j^2 / (R + R_s +
        margin)^2``: always <= min(c_cap, min_j c_j), and within ``log(n + 1) / k`` of it.
        Requiring it >= 1 therefore implies every pair is clear (it is conservative), with
        one row per node instead of one per pair (30 for the seed). k = 100, c_cap = 3:
        when one pair is active the conservatism is below 0.7 % of R^2; exp(-k c_cap) keeps
        the logarithm finite far from every obstacle.
        """
        k, c_cap = 100.0, 3.0
        total = math.exp(-k * c_cap)
        for px, py in points:
            for c in self.obstacle_clearance_sq(px, py, margin_m):
                total = total + ca.exp(-k * c)
        return -ca.log(total) / k

    def terrain_clearance(self, px: Any, py: Any, pz: Any) -> Any:
        """Height above the (smooth) terrain [m]."""
        return pz - self.terrain.height(px, py)

    @staticmethod
    def lateral_accel(v: Any, a: Any) -> Any:
        """Horizontal acceleration across the horizontal velocity [m/s^2] (signed)."""
        return (v[0] * a[1] - v[1] * a[0]) / ca.sqrt(v[0] ** 2 + v[1] ** 2 + 1e-4)


def _rhs_in_wind(wind: HybridWind, params: veh.VehicleParams, t: Any, x: Any, u: Any) -> Any:
    """The vehicle model with the wind at the vehicle's own position (CasADi or NumPy)."""
    return veh.rhs(x, u, wind.velocity_world(t, x[0:3]), params)


def follower_controls(f: Any, t: Any, x: Any, u: Any, off: Any) -> Any:
    """Controls of the follower at ``-off`` from the leader (x, u), in its own wind.

    A follower is the leader shifted by -offset with the leader's velocity, attitude and
    accelerations. In its own wind it needs other controls; take the least-squares
    correction (one Gauss-Newton step) that restores the leader's translational and
    rotational accelerations: u_i = u_L - pinv(B) r, B = d(accel rows)/du. ``f(t, x, u)``
    is the in-wind model; ``u`` must be a CasADi symbol.
    """
    xi = ca.vertcat(x[0:3] - off, x[3:12])
    acc_rows = [3, 4, 5, 9, 10, 11]
    r = f(t, xi, u)[acc_rows] - f(t, x, u)[acc_rows]
    b = ca.jacobian(f(t, xi, u)[acc_rows], u)
    du = -ca.solve(ca.mtimes(b.T, b) + 1e-12 * ca.DM.eye(4), ca.mtimes(b.T, r))
    return u + du


def _wind_depends_on(field: HybridWind) -> tuple[bool, bool]:
    """(depends on horizontal position, depends on height) of the wind field."""
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", 3)
    jac = ca.jacobian(field.velocity_world(t, p), p).sparsity()
    cols = {jac.get_col()[i] for i in range(jac.nnz())} if jac.nnz() else set()
    return bool(cols & {0, 1}), 2 in cols


def build_model(scn: Scenario) -> FormationModel:
    """Derive the :class:`FormationModel` of a scenario."""
    fm = scn.formation
    if fm.heading_deg == "track":
        d = np.subtract(scn.mission.goal_m, scn.mission.start_m)
        heading = math.degrees(math.atan2(d[1], d[0]))
    else:
        heading = float(fm.heading_deg)
    offsets = triangle_offsets(fm.rows, fm.spacing_m, heading)
    names = vehicle_names(len(offsets))
    horiz, vert = _wind_depends_on(scn.wind)
    uniform = not horiz and (not vert or bool(np.all(offsets[:, 2] == 0.0)))

    params = scn.vehicle
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 4)
    off = ca.SX.sym("off", 3)

    def f(tt: Any, xx: Any, uu: Any) -> Any:
        return _rhs_in_wind(scn.wind, params, tt, xx, uu)

    rhs_fun = ca.Function("formation_rhs", [t, x, u], [f(t, x, u)], ["t", "x", "u"], ["xdot"])
    follower_u_fun = ca.Function(
        "follower_controls",
        [t, x, u, off],
        [follower_controls(f, t, x, u, off)],
        ["t", "x_leader", "u_leader", "offset"],
        ["u_follower"],
    )
    sb = scn.limits.state_bounds()
    return FormationModel(
        scenario=scn,
        params=params,
        wind=scn.wind,
        terrain=scn.terrain,
        keepouts=scn.keepouts,
        offsets=offsets,
        names=names,
        state_bounds=sb,
        control_bounds=scn.limits.control_bounds(),
        uniform_wind=uniform,
        rhs_fun=rhs_fun,
        follower_u_fun=follower_u_fun,
    )
