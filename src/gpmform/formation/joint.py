"""The reference method: every vehicle has its own states and controls.

Vehicles are coupled by the formation constraints ``|p_L - p_i - offset_i| <= tol`` per
axis and a minimum separation between any two vehicles; each vehicle has its own obstacle,
ceiling, terrain and bank constraints. It is warm-started from the transformed solution,
which is near the joint optimum: fewer iterations than from the obstacle-aware guess
(``benchmarks/seed_scenario.py --joint-cold``).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import casadi as ca
import numpy as np

from gpmform import ocp
from gpmform.world.clearance import separation_sq

from .cost import vehicle_cost, yaw_accel_weight
from .model import FormationModel
from .transformed import (
    add_rotor_constraint,
    add_scale_states,
    add_vehicle_states,
    add_zone_rows,
    clearance_margin,
    terrain_row_bounds,
)

__all__ = ["build_joint", "joint_guess_from_transformed"]


def build_joint(model: FormationModel, mesh: ocp.Mesh) -> ocp.Problem:
    scn = model.scenario
    lim = scn.limits
    off = model.offsets
    n = len(off)
    prob = ocp.Problem(f"{scn.name}-joint")
    ph = prob.add_phase("formation", t0=0.0, tf=scn.mission.duration_s)
    for i, name in enumerate(model.names):
        if model.rotating and i > 0:  # the slot at the start's heading; the goal's is free
            add_vehicle_states(
                ph, model, f"{name}_", _start_offset(model, i), lim.ceiling_m, free_goal=True
            )
        else:
            add_vehicle_states(ph, model, f"{name}_", off[i], lim.ceiling_m)
    if model.scaling:  # the formation scale s(t), after every vehicle's states
        add_scale_states(ph, model)

    def xs(x):  # per-vehicle 12-state columns
        return [x.vec[12 * i : 12 * (i + 1)] for i in range(n)]

    def us(u):
        return [u.vec[4 * i : 4 * (i + 1)] for i in range(n)]

    def scale_rhs(x, u):  # s', s'' and s''' integrate to s, s' and s''
        return [x.vec[12 * n + 1], x.vec[12 * n + 2], u.vec[4 * n]] if model.scaling else []

    ph.set_dynamics(
        lambda t, x, u, p: ca.vertcat(
            *[model.rhs(t, xi, ui) for xi, ui in zip(xs(x), us(u), strict=True)],
            *scale_rhs(x, u),
        )
    )

    # the NLP's tolerance keeps a margin below the verified one: the optimum rides it, and
    # the state polynomials overshoot between nodes by more than bound_margin (1 %) does:
    # 0.1014 m on the seed with 0.099 m at the nodes and segment ends
    tol = scn.formation.tolerance_m * (1.0 - max(5.0 * scn.solver.bound_margin, 0.05))

    def formation(t, x, u, p):
        xl = xs(x)
        if model.rotating:  # R_z(chi)^T (p_i - p_L) - s r_i, chi the leader's yaw
            c, s = ca.cos(xl[0][8]), ca.sin(xl[0][8])
            k = x.vec[12 * n] if model.scaling else 1.0
            out = []
            for i in range(1, n):
                d = xl[i][0:3] - xl[0][0:3]
                r = k * model.slots[i]
                out += [c * d[0] + s * d[1] - r[0], -s * d[0] + c * d[1] - r[1], d[2] - r[2]]
            return out
        return [xl[0][k] - xl[i][k] - off[i][k] for i in range(1, n) for k in range(3)]

    if n > 1:
        ph.add_path_constraint("formation_error", formation, lower=-tol, upper=tol)
        dmin = scn.formation.min_separation_m
        # a pair whose offsets are far enough apart is kept apart by the formation rows
        # themselves (each vehicle within tol per axis of its slot): its separation row is
        # redundant, and dropping it keeps the KKT system a star (leader - each follower)
        # instead of coupling all vehicles at every node (seed: all 15 rows implied; a
        # joint iteration costs about a third less). The verification checks every pair.
        slack = 2.0 * np.sqrt(3.0) * tol  # slots: |r_a - r_b| = |offset_a - offset_b|
        s_min = scn.formation.scale_min if model.scaling else 1.0  # the contracted slots
        pairs = [
            (a, b)
            for a, b in itertools.combinations(range(n), 2)
            if s_min * np.linalg.norm(off[a] - off[b]) - slack < dmin
        ]

        def separation(t, x, u, p):
            xl = xs(x)
            return [separation_sq(xl[a][0:3], xl[b][0:3]) for a, b in pairs]

        if dmin > 0 and pairs:
            ph.add_path_constraint("separation_sq", separation, lower=dmin**2, upper=np.inf)

    def obstacles(t, x, u, p):  # one conservative smooth minimum per vehicle
        margin_o = clearance_margin(model, "obstacles")
        return [model.obstacle_softmin([(xi[0], xi[1])], margin_o) for xi in xs(x)]

    if model.keepouts:
        ph.add_path_constraint("obstacle_clearance", obstacles, lower=1.0, upper=np.inf, scale=1.0)
    add_zone_rows(ph, model, lambda x: [(xi[0], xi[1]) for xi in xs(x)])
    ground_lo, ground_hi = terrain_row_bounds(model)
    ph.add_path_constraint(
        "terrain_clearance",
        lambda t, x, u, p: [model.terrain_clearance(xi[0], xi[1], xi[2]) for xi in xs(x)],
        lower=ground_lo,
        upper=ground_hi,
        scale=max(lim.ceiling_m, 1.0),
    )
    a_max = model.max_lateral_accel

    def bank(t, x, u, p):
        out = []
        for xi, ui in zip(xs(x), us(u), strict=True):
            out.append(model.lateral_accel(xi[3:6], model.rhs(t, xi, ui)[3:6]))
        return out

    ph.add_path_constraint("bank_limit", bank, lower=-a_max, upper=a_max)
    add_rotor_constraint(ph, model, [slice(4 * i, 4 * (i + 1)) for i in range(n)])
    rho = scn.solver.rate_regularization
    w_yaw = yaw_accel_weight(model) if model.rotating else 0.0

    def cost(t, x, u, p):
        out = sum(
            vehicle_cost(model, model.wind, t, xi, ui) for xi, ui in zip(xs(x), us(u), strict=True)
        )
        if rho > 0:
            out += rho * sum(ca.sumsqr(xi[9:12]) for xi in xs(x))
        if w_yaw > 0:  # the same regularisation of the formation's yaw acceleration
            out += w_yaw * model.rhs(t, xs(x)[0], u.vec[0:4])[11] ** 2
        return out

    ph.set_lagrange(cost)
    # bounds, the linear rotor rows and the (linear) formation rows at both segment ends:
    # at the nodes only, the optimum rides the 0.1 m tolerance and its polynomials cross
    # it between nodes (seed: 0.1022 m on the dense grid)
    if model.rotating:  # the leader's yaw is the formation heading: the same rules
        _add_heading_rows(ph, model, xs)

        # each follower arrives at its slot within a quarter of the terminal-error limit
        # per axis (an equality row here duplicated the end's formation rows, and IPOPT
        # declared the seed's joint NLP infeasible)
        end_tol = 0.25 * scn.verification.max_terminal_error_m / np.sqrt(3.0)

        def final_slots(s, e, p):  # at s = 1 (the scale's final value)
            return formation(None, e.x, None, None)

        ph.add_event_constraint("final_slots", final_slots, lower=-end_tol, upper=end_tol)
    # bounds, the linear rotor rows and the formation rows at both segment ends:
    ph.enforce_at_segment_ends(path=("rotor_thrust", "formation_error"))
    ph.set_mesh(mesh)
    return prob


def _start_offset(model: FormationModel, i: int) -> np.ndarray:
    """``p_L - p_i`` at the start: the slot turned by the start yaw."""
    return -np.asarray(model.slot_world(model.start_yaw, model.slots[i]), dtype=float)


def _add_heading_rows(ph: ocp.Phase, model: FormationModel, xs) -> None:
    """The leader's track alignment and yaw-acceleration limit, as in the transformed."""
    yaw_acc = model.scenario.formation.max_yaw_accel_radps2
    ph.add_path_constraint(
        "track_alignment",
        lambda t, x, u, p: model.sideslip_ratio(t, xs(x)[0]),
        lower=-1.0,
        upper=1.0,
    )
    ph.add_path_constraint(
        "formation_yaw_accel",
        lambda t, x, u, p: model.rhs(t, xs(x)[0], u.vec[0:4])[11],
        lower=-yaw_acc,
        upper=yaw_acc,
        scale=yaw_acc,
    )


def joint_guess_from_transformed(
    model: FormationModel, leader: ocp.PhaseSolution
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``f(t) -> (x (m, 12V), u (m, 4V))``: followers shifted, controls in their own wind;
    a reconfiguring formation's scale states and control (the transformed plan's) last."""
    off = model.offsets

    def f(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x_l, u_l = leader.interpolate(np.clip(t, leader.t0, leader.tf))
        if model.rotating:  # every follower as the transformed plan derived it
            lay = model.layout
            assert model.follower_fun is not None  # the heading frame builds it
            ff = model.follower_fun.map(t.size)
            xs, us = [lay.state(x_l)], [lay.controls(x_l, u_l)]
            for r in model.slots[1:]:
                xi, ui, _ = ff(t[None, :], x_l.T, u_l.T, r)
                xs.append(np.asarray(xi).T)
                us.append(np.asarray(ui).T)
            if model.scaling:  # the joint's s, s', s'' (states) and s''' (control)
                k = lay.scale_index
                xs.append(x_l[:, k : k + 3])
                us.append(x_l[:, k + 3 : k + 4])
            return np.hstack(xs), np.hstack(us)
        xs, us = [], []
        fu = model.follower_u_fun.map(t.size)
        for o in off:
            xi = x_l.copy()
            xi[:, 0:3] -= o
            xs.append(xi)
            ui = np.asarray(fu(t[None, :], x_l.T, u_l.T, o)).T if np.any(o) else u_l
            us.append(ui)
        return np.hstack(xs), np.hstack(us)

    return f
