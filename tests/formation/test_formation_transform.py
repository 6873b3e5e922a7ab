"""The transformation: follower constraints written in the leader's variables."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from gpmform.formation import build_model, shortest_path, triangle_offsets
from gpmform.formation.guess import Disk
from gpmform.planning import initial_guess
from gpmform.scenario import load_scenario


@pytest.fixture(scope="module")
def model():
    return build_model(load_scenario("seed-world"))


def test_triangle_is_equilateral_lattice():
    off = triangle_offsets((1, 2, 3), 8.0, 45.0)
    assert off.shape == (6, 3)
    pos = -off  # follower positions relative to the leader
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    nearest = np.sort(d + np.eye(6) * 1e9, axis=1)[:, 0]
    np.testing.assert_allclose(nearest, 8.0, atol=1e-12)
    # followers are behind the apex along the heading
    heading = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0])
    assert np.all(pos[1:] @ heading < 0)


def test_follower_clearance_from_leader_constraint_equals_measured(model):
    """(x_L - x_Li - x_n)^2 + (y_L - y_Li - y_n)^2 == the follower's own squared distance."""
    t, x, _ = initial_guess(model)
    xs, ys = ca.SX.sym("x"), ca.SX.sym("y")
    for i, off in enumerate(model.offsets):
        f = ca.Function("c", [xs, ys], model.obstacle_clearance_sq(xs - off[0], ys - off[1], 0.0))
        follower = x[:, 0:2] - off[:2]  # the follower's own path
        for n, k in enumerate(model.keepouts):
            from_leader = np.asarray(f.map(t.size)(x[:, 0][None, :], x[:, 1][None, :])[n]).ravel()
            measured = (
                np.hypot(follower[:, 0] - k.x_m, follower[:, 1] - k.y_m) ** 2
                / (k.radius_m + model.scenario.limits.safety_distance_m) ** 2
            )
            np.testing.assert_allclose(from_leader, measured, rtol=1e-12, err_msg=f"v{i} k{n}")


def test_follower_terrain_clearance_from_leader(model):
    t, x, _ = initial_guess(model)
    off = model.offsets[4]
    xl = ca.SX.sym("xl", 3)
    f = ca.Function(
        "g", [xl], [model.terrain_clearance(xl[0] - off[0], xl[1] - off[1], xl[2] - off[2])]
    )
    from_leader = np.asarray(f.map(t.size)(x[:, 0:3].T)).ravel()
    p = x[:, 0:3] - off
    measured = p[:, 2] - model.terrain.height(p[:, 0], p[:, 1])
    np.testing.assert_allclose(from_leader, measured, rtol=0, atol=1e-9)


def test_softmin_is_a_conservative_minimum(model):
    rng = np.random.default_rng(7)
    xs, ys = ca.SX.sym("x"), ca.SX.sym("y")
    pts = [(xs - o[0], ys - o[1]) for o in model.offsets]
    soft = ca.Function("s", [xs, ys], [model.obstacle_softmin(pts, 0.0)])
    exact = ca.Function(
        "e",
        [xs, ys],
        [ca.mmin(ca.vertcat(*[c for p in pts for c in model.obstacle_clearance_sq(*p, 0.0)]))],
    )
    n_pairs = len(model.offsets) * len(model.keepouts)
    for _ in range(200):
        k = model.keepouts[rng.integers(len(model.keepouts))]
        a, r = rng.uniform(0, 2 * np.pi), rng.uniform(0.8, 1.3) * k.radius_m
        px, py = k.x_m + r * np.cos(a), k.y_m + r * np.sin(a)
        s, e = float(soft(px, py)), float(exact(px, py))
        assert s <= min(e, 3.0) + 1e-12
        assert s >= min(e, 3.0) - math.log(n_pairs + 1) / 100.0 - 1e-12


def test_shortest_path_avoids_disks_and_beats_detours():
    disks = [Disk(50.0, 0.0, 10.0)]
    path = shortest_path(np.array([0.0, 0.0]), np.array([100.0, 0.0]), disks)
    # closed form: tangent lines and an arc around the disk
    d, r = 50.0, 10.0
    tangent = math.sqrt(d**2 - r**2)
    arc = r * (math.pi - 2 * math.acos(r / d))
    assert path.length_m >= 2 * tangent + arc - 1e-6
    assert path.length_m <= (2 * tangent + arc) * 1.01  # polygon of 48 points per disk
    seg = np.linspace(0, 1, 200)[:, None]
    for a, b in zip(path.points[:-1], path.points[1:], strict=True):
        q = a + seg * (b - a)
        assert np.all(np.hypot(q[:, 0] - 50.0, q[:, 1]) >= 10.0 - 1e-9)


def test_shortest_path_rejects_start_inside():
    with pytest.raises(ValueError, match="start"):
        shortest_path(np.array([50.0, 1.0]), np.array([100.0, 0.0]), [Disk(50.0, 0.0, 10.0)])


def test_seed_wind_is_uniform_for_followers(model):
    # the seed's components vary in time only, so followers' controls equal the leader's
    assert model.uniform_wind
    t = ca.DM(130.0)
    x = ca.DM([100, 100, 5, 3, 3, 0, 0.1, -0.05, 0.2, 0, 0, 0])
    u = ca.DM([5.0, 0.01, -0.02, 0.0])
    ui = model.follower_u_fun(t, x, u, ca.DM(model.offsets[3]))
    np.testing.assert_allclose(np.asarray(ui).ravel(), np.asarray(u).ravel(), atol=1e-12)


@pytest.mark.parametrize(("spacing", "rows_kept"), [(8.0, 0), (3.2, 9)])
def test_joint_keeps_only_separation_rows_the_formation_does_not_imply(spacing, rows_kept):
    """Slots 8 m apart with a 0.1 m tolerance cannot come within 3 m: no separation rows.

    At 3.2 m spacing two neighbours, each up to tol per axis from its slot, can come within
    3.2 - 2 sqrt(3) tol < 3 m of each other: the 9 neighbour pairs of the 1-2-3 triangle
    keep their row; the other 6 pairs (5.5 m and 6.4 m apart) need none.
    """
    from gpmform import ocp
    from gpmform.formation import build_joint
    from gpmform.scenario import scenario_from_dict

    def n_constraints(min_sep: float) -> int:
        d = load_scenario("seed").source
        form = {**d["formation"], "spacing_m": spacing, "min_separation_m": min_sep}
        mdl = build_model(scenario_from_dict({**d, "formation": form}))
        return ocp.Transcription(build_joint(mdl, ocp.Mesh.uniform(2, 3))).n_constraints

    assert n_constraints(3.0) - n_constraints(0.0) == rows_kept * 6  # 6 nodes
