"""The formation's shared model: vehicles, offsets, wind, terrain and constraint expressions.

Every expression here is written once with CasADi-compatible operations; the formulations
use them symbolically and the verification evaluates the very same expressions
numerically (through ``casadi.Function``), so optimiser and checker cannot disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from gpmform import vehicle as veh
from gpmform.scenario import Scenario
from gpmform.scenario.heading import reference_heading_deg, state_bounds, wrap_angle, yaw_band
from gpmform.wind import WindField
from gpmform.world import KeepOut, Terrain
from gpmform.world.clearance import height_above
from gpmform.world.obstacles import axis_distance_sq

from .geometry import formation_slots, slots_to_offsets, vehicle_names
from .leader import LeaderLayout

__all__ = [
    "FormationModel",
    "PhaseSpan",
    "build_model",
    "follower_motion",
    "reference_heading_deg",
    "wrap_angle",
    "yaw_band",
]


#: the no-fly zone rows' scale [m]: metres as they are (at 10 m the turning formation of
#: front-range took 383 IPOPT iterations, at 1 m 194)
ZONE_SCALE_M = 1.0

#: the shortest take-off or landing phase by default [s], and the climb's margin: the
#: default length is 3 h / v_z,max (a smooth climb of h peaks near half the bound)
GROUND_PHASE_MIN_S = 5.0
GROUND_PHASE_SLACK = 3.0
#: how far above its own ground a vehicle of a formation at rest may stand [m] (the
#: formation stands rigidly on its lowest vehicle: slots at one height over gently uneven
#: ground; about a small quadrotor's landing gear)
GROUND_CONTACT_M = 0.2


@dataclass(frozen=True)
class PhaseSpan:
    """One phase of the mission clock: ``"takeoff"``, ``"leader"`` (the formation flight)
    or ``"landing"``, over [t0, tf] [s]. A ground phase has ``ground``, the leader's
    position when every vehicle is at rest on the ground (the lowest touching it, at yaw
    ``yaw`` [rad]) at its start (take-off) or end (landing)."""

    name: str
    t0: float
    tf: float
    ground: tuple[float, float, float] | None = None
    yaw: float | None = None

    @property
    def on_ground(self) -> bool:
        return self.ground is not None


@dataclass(frozen=True)
class FormationModel:
    """Everything the formulations need, derived once from a :class:`Scenario`."""

    scenario: Scenario
    params: veh.VehicleParams
    wind: WindField
    terrain: Terrain
    keepouts: tuple[KeepOut, ...]
    offsets: np.ndarray  # (V, 3): p_L - p_i in world axes at the reference heading
    names: list[str]
    state_bounds: np.ndarray  # (12, 2)
    control_bounds: np.ndarray  # (4, 2)
    uniform_wind: bool  # followers meet exactly the leader's wind (shift-invariant field)
    rhs_fun: ca.Function  # (t, x[12], u[4]) -> xdot[12] in the scenario's wind
    follower_u_fun: ca.Function  # (t, x_L[12], u_L[4], offset[3]) -> u_i[4] (world frame)
    slots: np.ndarray = None  # type: ignore[assignment]  # (V, 3) formation frame, leader 0
    frame: str = "world"  # "world" (chi = heading_ref) or "heading" (chi = leader's yaw)
    heading_ref: float = 0.0  # reference heading chi_ref [rad] (start -> goal for "track")
    follower_fun: ca.Function | None = None  # heading frame: see follower_motion
    follower_rate_fun: ca.Function | None = None  # (t, x, u, x', u', slot) -> x_i'
    start_yaw: float = 0.0  # the leader's start yaw [rad], within state_bounds[8] (yaw_band)
    layout: LeaderLayout = LeaderLayout()  # the transformed phase's vectors
    zones: tuple = ()  # no-fly polygons (gpmform.world.nofly.NoFlyZone)
    #: the mission's phases in time order (the formation flight alone without take-off
    #: or landing), :func:`mission_phases`
    phases: tuple[PhaseSpan, ...] = ()

    @property
    def has_ground_phases(self) -> bool:
        """Whether the mission takes off from or lands on the ground (``mission.takeoff``,
        ``mission.landing``): more phases than the formation flight."""
        return len(self.phases) > 1

    def flight_span(self) -> tuple[float, float]:
        """[t0, tf] of the formation flight (phase ``"leader"``) on the mission clock."""
        ph = next((p for p in self.phases if p.name == "leader"), None)
        return (0.0, self.scenario.mission.duration_s) if ph is None else (ph.t0, ph.tf)

    def ground_floor(self, t: np.ndarray) -> np.ndarray:
        """The least height above the ground each time of the mission clock allows [m]:
        ``limits.ground_clearance_m`` in the formation flight, 0 in a take-off or landing
        (which start or end on the ground); the verification and the closed loop both use
        it."""
        t = np.asarray(t, dtype=float)
        out = np.full(t.shape, self.scenario.limits.ground_clearance_m)
        for p in self.phases:
            if p.on_ground:
                inside = (t >= p.t0) & (t <= p.tf)
                if p.name == "takeoff":  # the formation flight owns its start instant
                    inside &= t < p.tf
                else:
                    inside &= t > p.t0
                out[inside] = 0.0
        return out

    @property
    def has_obstacles(self) -> bool:
        """Whether there is anything to keep out of: keep-out cylinders or no-fly zones."""
        return bool(self.keepouts or self.zones)

    @property
    def rotating(self) -> bool:
        """Whether the slots turn with the leader (``formation.frame = "heading"``)."""
        return self.frame == "heading"

    @property
    def scaling(self) -> bool:
        """Whether the formation reconfigures: a scale s(t) in [scale_min, 1] multiplies every
        slot (``formation.scale_min < 1``; needs the ``heading`` frame). The leader's phase
        then has the states s, s', s'' (indices 12, 13, 14) and the control s''' (index 4)."""
        return self.rotating and self.scenario.formation.scale_min < 1.0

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
        return rhs_in_wind(self.wind, self.params, t, x, u)

    def obstacle_clearance_sq(self, px: Any, py: Any, margin_m: float) -> list[Any]:
        """``d^2 / (R_n + R_s + margin)^2`` for every keep-out; >= 1 is clear."""
        rs = self.scenario.limits.safety_distance_m + margin_m
        return [axis_distance_sq(px, py, k) / (k.radius_m + rs) ** 2 for k in self.keepouts]

    def zone_clearance(self, points: list[tuple[Any, Any]], margin_m: float) -> list[Any]:
        """``d - R_s - margin`` [m] for every point and every convex part of every no-fly
        zone, d the part's smooth (conservative) distance; >= 0 is clear. One row each: a
        soft minimum over them would add its own sharpness to the half-planes'."""
        rs = self.scenario.limits.safety_distance_m + margin_m
        return [d - rs for px, py in points for z in self.zones for d in z.smooth_clearance(px, py)]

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
        return height_above(self.terrain.height, px, py, pz)

    @staticmethod
    def lateral_accel(v: Any, a: Any) -> Any:
        """Horizontal acceleration across the horizontal velocity [m/s^2] (signed;
        ``gpmform.vehicle.lateral_accel`` of velocity ``v`` and acceleration ``a``)."""
        return veh.lateral_accel(v[0], v[1], a[0], a[1])

    def heading(self, x: Any) -> Any:
        """The formation heading chi of a leader state: its yaw, or the constant reference."""
        return x[8] if self.rotating else self.heading_ref

    def sideslip_ratio(self, t: Any, x: Any) -> Any:
        """The leader's ground velocity across its heading over its allowed value (|.| <= 1).

        The allowed sideslip closes linearly from the whole horizontal speed range
        (sqrt(2) v_max) at t = 0 to ``formation.max_sideslip_mps`` at ``align_after_s``
        and stays there (a bound switched on at once asks for a sudden turn of the track).
        """
        fm = self.scenario.formation
        v_side = -ca.sin(x[8]) * x[3] + ca.cos(x[8]) * x[4]
        side, t_align = fm.max_sideslip_mps, fm.align_after_s
        if t_align <= 0.0:
            return v_side / side
        wide = math.sqrt(2.0) * self.scenario.limits.velocity_mps
        allowed = side + max(wide - side, 0.0) * ca.fmax(0.0, 1.0 - t / t_align)
        return v_side / allowed

    def slot_world(self, chi: Any, slot: Any) -> list[Any]:
        """R_z(chi) r: a slot in world axes (CasADi or NumPy; chi scalar or array)."""
        c, s = _cos(chi), _sin(chi)
        return [c * slot[0] - s * slot[1], s * slot[0] + c * slot[1], slot[2] + 0.0 * c]

    def formation_error(self, states: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
        """``R_z(chi)^T (p_i - p_L) - s r_i`` of sampled states (V, M, 12): (V, M, 3) [m].

        ``scale``: the formation scale s (M,) of a reconfiguring plan (else s = 1). In the
        ``world`` frame this is ``p_L - p_i - offset_i`` up to sign, as before.
        """
        if not self.rotating:
            return states[0:1, :, 0:3] - states[:, :, 0:3] - self.offsets[:, None, :]
        d = states[:, :, 0:3] - states[0:1, :, 0:3]
        chi = states[0, :, 8]
        c, s = np.cos(chi), np.sin(chi)
        local = np.stack((c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2]))
        s = np.ones(chi.shape) if scale is None else np.asarray(scale, dtype=float)
        return np.moveaxis(local, 0, -1) - s[None, :, None] * self.slots[:, None, :]

    def slot_positions(self, p_leader: np.ndarray, chi: float, scale: float = 1.0) -> np.ndarray:
        """World positions (V, 3) of every slot for a leader at ``p_leader`` heading ``chi``
        with the formation at ``scale``."""
        if not self.rotating:
            return np.asarray(p_leader, dtype=float) - scale * self.offsets
        rw = np.array([self.slot_world(chi, scale * r) for r in self.slots], dtype=float)
        return np.asarray(p_leader, dtype=float) + rw


def _cos(a: Any) -> Any:
    return np.cos(a) if isinstance(a, float | int | np.ndarray) else ca.cos(a)


def _sin(a: Any) -> Any:
    return np.sin(a) if isinstance(a, float | int | np.ndarray) else ca.sin(a)


def rhs_in_wind(wind: WindField, params: veh.VehicleParams, t: Any, x: Any, u: Any) -> Any:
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


def follower_motion(
    wind: Any,
    params: veh.VehicleParams,
    t: Any,
    x: Any,
    u: Any,
    r: Any,
    *,
    layout: LeaderLayout,
    uniform: bool = False,
    mission_t: Any = None,
    speed: Any = 1.0,
    exact_moments: bool = True,
):
    """The follower in slot ``r`` of a formation turning with the leader: CasADi, exact.

    ``x``, ``u`` are the transformed phase's vectors (:class:`LeaderLayout`, chained):
    the leader's 12 states x_L, its thrust U1 and yaw moment U4 with their first
    derivatives (states) and second derivatives (controls), and a reconfiguring
    formation's scale chain. They and ``t`` must be purely symbolic: the follower's
    attitude rates and angular accelerations are their exact time derivatives along the
    phase dynamics. With chi = psi_L, R = R_z(chi) and the leader's acceleration a_L and
    yaw acceleration chi'' from its dynamics, the follower flies

    * p_i = p_L + s R r,  v_i = v_L + s' R r + s chi' e_z x R r,
      a_i = a_L + s'' R r + (2 s' chi' + s chi'') e_z x R r - s chi'^2 (R r)_horizontal
      (s = 1 for a rigid formation);
    * its thrust axis n_i along T_i = m (a_i + g e_z) - f_drag(v_i - w_i) (w_i: the wind at
      p_i), yaw chi, so roll and pitch follow from n_i' = R^T n_i = (c_phi s_theta, -s_phi,
      c_theta c_phi);
    * U1_i from U1 + F_w(U1, w_ax) = |T_i| (momentum theory's sqrt form solved in closed
      form, then one Newton step on the model's smooth form);
    * its Euler rates (phi_i', theta_i', chi') and accelerations (phi_i'', theta_i'',
      chi''): d/dt and d^2/dt^2 of that attitude along the leader's motion. The attitude
      depends on x_L, U1, U4 and s, s', s'', so its rates need U1', U4', s''' (states) and
      its accelerations U1'', U4'', s'''' (controls) and the leader's angular
      accelerations (its U2, U3 at the node). Exact but for the gyroscopic term
      (I_xx - I_yy) phi' theta' / I_zz of chi'' (zero when I_xx = I_yy, as in Table 1),
      whose rate of change through U2', U3' is left out;
    * the moments that give those accelerations in the follower's own model and wind
      (its rotational rows are affine in U2..U4: one exact correction of the leader's).

    ``mission_t``: the mission time the wind is evaluated at (default ``t``; a re-plan's
    clock), ``speed``: d(mission time)/dt.

    Returns
    -------
    x_i : casadi (12, 1)
    u_i : casadi (4, 1)
    a_i : casadi (3, 1)
        The follower's acceleration (world axes) [m/s^2].
    """
    p = params
    tt = t if mission_t is None else mission_t
    xl, ul = layout.state(x), layout.controls(x, u)
    w_lead = wind.velocity_world(tt, xl[0:3])
    f_phase = layout.phase_rhs(lambda tq, xq, uq: veh.rhs(xq, uq, w_lead, p), tt, x, u)
    xdot = f_phase[0:12]
    psi, dpsi, ddpsi = xl[8], xl[11], xdot[11]
    c, s = ca.cos(psi), ca.sin(psi)
    rw = ca.vertcat(c * r[0] - s * r[1], s * r[0] + c * r[1], r[2])
    perp = ca.vertcat(-rw[1], rw[0], 0.0)  # e_z x R r
    scale = layout.scale(x, u)  # None: a formation of fixed size
    k, dk, ddk = scale[0:3] if scale is not None else (1.0, 0.0, 0.0)
    pos = xl[0:3] + k * rw
    vel = xl[3:6] + dk * rw + k * dpsi * perp
    acc = (
        xdot[3:6]
        + ddk * rw
        + (2.0 * dk * dpsi + k * ddpsi) * perp
        - k * dpsi**2 * ca.vertcat(rw[0], rw[1], 0.0)
    )
    w = w_lead if uniform else wind.velocity_world(tt, pos)
    probe = ca.vertcat(pos, vel, xl[6:12])  # drag is independent of the attitude
    drag = ca.vertcat(*veh.aero_forces(probe, ul, w, p)["drag_world"])
    force = p.mass_kg * (acc + ca.vertcat(0.0, 0.0, p.gravity)) - drag
    mag = ca.sqrt(ca.sumsqr(force))
    n = force / mag
    nb_x = c * n[0] + s * n[1]
    nb_y = -s * n[0] + c * n[1]
    att = ca.vertcat(ca.atan2(-nb_y, ca.sqrt(nb_x**2 + n[2] ** 2)), ca.atan2(nb_x, n[2]))

    def ddt(e):  # d/dt along the phase dynamics, the controls held
        return ca.jtimes(e, t, ca.DM.ones(1)) / speed + ca.jtimes(e, x, f_phase)

    datt = ddt(att)
    w_ax = -ca.dot(vel - w, n)
    kk = math.sqrt(2.0 * p.air_density * p.rotor_area_m2)
    root = 0.5 * (-kk * w_ax + ca.sqrt(kk**2 * w_ax**2 + 4.0 * mag))
    u1 = root**2

    def residual(v):  # U1 + F_w(U1) - |T| with the model's smooth induced velocity
        return v + kk * w_ax * v / ca.sqrt(ca.sqrt(v * v + p.thrust_smooth_N**2)) - mag

    g0 = residual(u1)
    v1: Any = ca.SX.sym("v1") if isinstance(u1, ca.SX) else ca.MX.sym("v1")  # u1's kind
    dg = ca.substitute(ca.jacobian(residual(v1), v1), v1, u1)
    u1 = u1 - g0 / dg
    xi = ca.vertcat(pos, vel, att, psi, datt, dpsi)
    # the follower's angular acceleration: exact, or (the NLP's rows, whose Hessian the
    # exact one would multiply) the leader's, with the leader's rates in the moment terms
    # (docs/model.md, "Exact followers")
    if exact_moments:
        ddatt = ddt(datt)
        own = veh.rhs(xi, ca.vertcat(u1, ul[1:4]), w, p)  # with the leader's moments
    else:
        ddatt = xdot[9:11]
        probe_i = ca.vertcat(pos, vel, att, psi, xl[9:12])
        own = veh.rhs(probe_i, ca.vertcat(u1, ul[1:4]), w, p)
    ui = ca.vertcat(
        u1,
        ul[1] + p.iyy * (ddatt[1] - own[10]),
        ul[2] + p.ixx * (ddatt[0] - own[9]),
        ul[3] + p.izz * (ddpsi - own[11]),
    )
    return xi, ui, acc


def _wind_depends_on(field: WindField) -> tuple[bool, bool]:
    """(depends on horizontal position, depends on height) of the wind field."""
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", 3)
    jac = ca.jacobian(field.velocity_world(t, p), p).sparsity()
    cols = {jac.get_col()[i] for i in range(jac.nnz())} if jac.nnz() else set()
    return bool(cols & {0, 1}), 2 in cols


def ground_phase_s(climb_m: float, vz_max: float, across_m: float = 0.0) -> float:
    """The default length of a take-off or landing phase [s] over a climb of ``climb_m``
    and ``across_m`` horizontally (each axis's speed bound is ``vz_max``)."""
    reach = max(abs(climb_m), abs(across_m))
    return max(GROUND_PHASE_MIN_S, GROUND_PHASE_SLACK * reach / max(vz_max, 1e-6))


def _ground_point(model: FormationModel, xy: tuple[float, float], yaw: float) -> tuple:
    """The leader's position with its formation at rest on the ground at ``xy``, turned to
    ``yaw``: the lowest vehicle touches the terrain's smooth surface raised by
    ``terrain.above_m`` (so it stands on or above the data, never below)."""
    p = model.slot_positions(np.array([xy[0], xy[1], 0.0]), yaw)
    h = np.asarray(model.terrain.height(p[:, 0], p[:, 1]), dtype=float).ravel()
    z = float(np.max(h + model.terrain.above_m - p[:, 2]))
    return (float(xy[0]), float(xy[1]), z)


def ground_gaps(model: FormationModel, span: PhaseSpan) -> tuple[np.ndarray, np.ndarray]:
    """(positions (V, 3), heights above the terrain's data (V,)) of every vehicle of a
    ground phase's formation at rest on the ground [m] (NaN where the data has a hole)."""
    assert span.ground is not None and span.yaw is not None
    p = model.slot_positions(np.asarray(span.ground, dtype=float), span.yaw)
    h = np.asarray(model.terrain.height_exact(p[:, 0], p[:, 1]), dtype=float).ravel()
    return p, p[:, 2] - h


def mission_phases(model: FormationModel) -> tuple[PhaseSpan, ...]:
    """The mission's phases on one clock from t = 0: a take-off (``mission.takeoff``),
    the formation flight of ``mission.duration_s``, a landing (``mission.landing``).

    The take-off stands at ``takeoff.ground_m`` (default below ``start_m``) at the start
    yaw; the landing ends at ``landing.ground_m`` (default below ``goal_m``) at the
    reference heading, the yaw the ``heading`` frame's band is centred on.
    """
    m = model.scenario.mission
    vz = float(model.state_bounds[5, 1])
    out: list[PhaseSpan] = []
    t = 0.0
    if m.takeoff is not None:
        xy = m.takeoff.ground_m or (m.start_m[0], m.start_m[1])
        g = _ground_point(model, xy, model.start_yaw)
        across = math.hypot(m.start_m[0] - g[0], m.start_m[1] - g[1])
        T = m.takeoff.duration_s or ground_phase_s(m.start_m[2] - g[2], vz, across)
        out.append(PhaseSpan("takeoff", 0.0, T, g, model.start_yaw))
        t = T
    out.append(PhaseSpan("leader", t, t + m.duration_s))
    t += m.duration_s
    if m.landing is not None:
        xy = m.landing.ground_m or (m.goal_m[0], m.goal_m[1])
        g = _ground_point(model, xy, model.heading_ref)
        across = math.hypot(m.goal_m[0] - g[0], m.goal_m[1] - g[1])
        T = m.landing.duration_s or ground_phase_s(m.goal_m[2] - g[2], vz, across)
        out.append(PhaseSpan("landing", t, t + T, g, model.heading_ref))
    return tuple(out)


def with_scenario(model: FormationModel, scn: Scenario) -> FormationModel:
    """``model`` for ``scn``, a scenario that differs in its mission's times only (a free
    flight time's choice): its phases on the new clock, no CasADi rebuilt."""
    out = replace(model, scenario=scn)
    return replace(out, phases=mission_phases(out))


def build_model(scn: Scenario) -> FormationModel:
    """Derive the :class:`FormationModel` of a scenario."""
    fm = scn.formation
    heading = reference_heading_deg(scn)
    _, _, start_yaw = yaw_band(scn, math.radians(heading))
    slots = formation_slots(
        fm.shape,
        spacing_m=fm.spacing_m,
        rows=fm.rows,
        n_vehicles=fm.n_vehicles,
        offsets_m=fm.offsets_m,
    )
    offsets = slots_to_offsets(slots, heading)
    names = vehicle_names(len(offsets))
    horiz, vert = _wind_depends_on(scn.wind)
    uniform = not horiz and (not vert or bool(np.all(offsets[:, 2] == 0.0)))
    rotating = fm.frame == "heading"
    scaling = rotating and fm.scale_min < 1.0

    params = scn.vehicle
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 4)
    off = ca.SX.sym("off", 3)

    def f(tt: Any, xx: Any, uu: Any) -> Any:
        return rhs_in_wind(scn.wind, params, tt, xx, uu)

    rhs_fun = ca.Function("formation_rhs", [t, x, u], [f(t, x, u)], ["t", "x", "u"], ["xdot"])
    follower_u_fun = ca.Function(
        "follower_controls",
        [t, x, u, off],
        [follower_controls(f, t, x, u, off)],
        ["t", "x_leader", "u_leader", "offset"],
        ["u_follower"],
    )
    sb = state_bounds(scn)
    extent = getattr(scn.terrain, "extent_m", None)
    if extent is not None:  # an elevation model covers a box: every slot stays inside it
        r = float(np.max(np.hypot(offsets[:, 0], offsets[:, 1])))
        sb[0] = (extent[0] + r, extent[1] - r)
        sb[1] = (extent[2] + r, extent[3] - r)
    follower_fun = follower_rate_fun = None
    layout = LeaderLayout(chained=rotating, scaling=scaling)
    if rotating:
        slot = ca.SX.sym("slot", 3)
        # the transformed phase's vectors (formation.leader): follower_fun and
        # follower_rate_fun take them whole
        x, u = ca.SX.sym("x", layout.nx), ca.SX.sym("u", layout.nu)
        xi, ui, ai = follower_motion(
            scn.wind, params, t, x, u, slot, layout=layout, uniform=uniform
        )
        follower_fun = ca.Function(
            "follower_motion",
            [t, x, u, slot],
            [xi, ui, ai],
            ["t", "x_leader", "u_leader", "slot"],
            ["x_follower", "u_follower", "a_follower"],
        )
        # d/dt of the follower's state along the leader's trajectory (x', u' given)
        xd, ud = ca.SX.sym("xd", x.numel()), ca.SX.sym("ud", u.numel())
        z = ca.vertcat(t, x, u)
        rate = ca.jtimes(xi, z, ca.vertcat(1.0, xd, ud))
        follower_rate_fun = ca.Function(
            "follower_rate",
            [t, x, u, xd, ud, slot],
            [rate],
            ["t", "x_leader", "u_leader", "xdot_leader", "udot_leader", "slot"],
            ["xdot_follower"],
        )
    model = FormationModel(
        scenario=scn,
        params=params,
        wind=scn.wind,
        terrain=scn.terrain,
        keepouts=scn.keepouts,
        zones=scn.zones,
        offsets=offsets,
        names=names,
        state_bounds=sb,
        control_bounds=scn.limits.control_bounds(),
        uniform_wind=uniform,
        rhs_fun=rhs_fun,
        follower_u_fun=follower_u_fun,
        slots=slots,
        frame=fm.frame,
        heading_ref=math.radians(heading),
        follower_fun=follower_fun,
        follower_rate_fun=follower_rate_fun,
        start_yaw=start_yaw,
        layout=layout,
    )
    return replace(model, phases=mission_phases(model))
