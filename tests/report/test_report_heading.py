"""The report of a formation that turns with its leader (``formation.frame = "heading"``).

A hand-made plan on tests/data/tiny.toml: the leader weaves (x = 160 s, y = 20 sin 2 pi s)
with its yaw a little off its ground track, and the followers sit exactly in their slots
p_i = p_L + R_z(psi_L) r_i, with v_i = v_L + psi_L' e_z x R r_i. The references are the
rotation itself, atan2 of the leader's velocity and finite differences of the positions.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from matplotlib.patches import Polygon

from gpmform.planfolder import Plan
from gpmform.report import plots
from gpmform.report.figures import fig_attitude, fig_formation_error, fig_topview
from gpmform.report.prep import ground_track_heading, prepare
from gpmform.scenario.schema import scenario_from_dict

TINY = Path(__file__).resolve().parents[1] / "data" / "tiny.toml"
T_END, HZ = 60.0, 20.0


def _rz(psi: float) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _leader(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, yaw and yaw rate of the weaving leader (closed form)."""
    s, w = t / T_END, 2.0 * np.pi / T_END
    p = np.stack([160.0 * s, 20.0 * np.sin(2.0 * np.pi * s), np.full_like(s, 2.0)], 1)
    v = np.stack([np.full_like(s, 160.0 / T_END), 20.0 * w * np.cos(2.0 * np.pi * s),
                  np.zeros_like(s)], 1)  # fmt: skip
    a_y = -20.0 * w**2 * np.sin(2.0 * np.pi * s)
    track = np.arctan2(v[:, 1], v[:, 0])
    track_rate = v[:, 0] * a_y / (v[:, 0] ** 2 + v[:, 1] ** 2)  # a_x = 0
    psi = track + 0.05 * np.sin(6.0 * np.pi * s)  # yaw a little off the track
    psi_rate = track_rate + 0.05 * 3.0 * w * np.cos(6.0 * np.pi * s)
    return p, v, psi, psi_rate


@pytest.fixture(scope="module")
def heading_plan() -> Plan:
    d = tomllib.loads(TINY.read_text())
    d["formation"]["frame"] = "heading"
    scn = scenario_from_dict(d)
    t = np.linspace(0.0, T_END, int(T_END * HZ) + 1)
    p, v, psi, psi_rate = _leader(t)
    plan0 = Plan.from_trajectory(scn, t, np.zeros((3, t.size, 12)), np.zeros((3, t.size, 4)))
    slots = plan0.model.slots
    states = np.zeros((len(slots), t.size, 12))
    for i, r in enumerate(slots):
        rw = np.einsum("mjk,k->mj", np.stack([_rz(a) for a in psi]), r)
        states[i, :, 0:3] = p + rw
        states[i, :, 3:6] = v + psi_rate[:, None] * np.stack(
            [-rw[:, 1], rw[:, 0], np.zeros_like(psi)], 1
        )
        states[i, :, 8] = psi
        states[i, :, 11] = psi_rate
    u = np.zeros((len(slots), t.size, 4))  # the figures tested here do not draw them
    return Plan.from_trajectory(scn, t, states, u, model=plan0.model)


def _at(t: np.ndarray, ts: np.ndarray) -> np.ndarray:
    idx = np.searchsorted(t, ts)
    np.testing.assert_array_equal(t[idx], ts)
    return idx


def test_formation_error_is_measured_in_the_leaders_frame(heading_plan):
    """Followers exactly in their rotating slots have zero error in the leader's frame,
    where the fixed world offsets would be metres off in the turns."""
    plan = heading_plan
    assert np.abs(plan.formation_error).max() < 1e-12
    p = plan.states[:, :, 0:3]
    world = p[0][None] - p - plan.offsets[:, None, :]
    assert np.abs(world).max() > 2.0
    d = prepare(plan)
    assert d.formation_frame == "heading"
    fig = fig_formation_error(plan)
    assert [ax.get_ylabel() for ax in fig.axes] == [
        "e_fwd [m]", "e_left [m]", "e_up [m]", "ΔV_h [m/s]"
    ]  # fmt: skip
    assert "leader's frame" in fig.texts[0].get_text()


def test_snapshots_draw_the_rotated_formation(heading_plan):
    plan = heading_plan
    d = prepare(plan)
    slots = plan.model.slots
    lead = d.lead
    turned = 0.0
    assert len(d.snapshot_outline) == len(d.snapshot_t) >= 2
    for tk, ring in zip(d.snapshot_t, d.snapshot_outline, strict=True):
        k = int(np.searchsorted(plan.t, tk))
        p_l, psi = plan.states[lead, k, 0:3], plan.states[lead, k, 8]
        assert np.array_equal(ring[0], ring[-1]), "a triangle is drawn closed"
        expect = p_l + slots @ _rz(psi).T  # p_L + R_z(psi) r_i
        # every vertex is a vehicle in its rotated slot, and every vehicle is a vertex
        dist = np.linalg.norm(ring[:-1, None, :] - expect[None], axis=2)
        assert dist.min(axis=1).max() < 1e-9
        assert sorted(dist.argmin(axis=1)) == list(range(len(slots)))
        fixed = p_l - plan.offsets  # the slots at the reference heading
        turned = max(turned, float(np.linalg.norm(expect - fixed, axis=1).max()))
    assert turned > 1.0, "the snapshots must sample a turn for this test to mean anything"
    fig = fig_topview(plan)
    polys = [pt for pt in fig.axes[0].patches if isinstance(pt, Polygon)]
    assert len(polys) == len(d.snapshot_t)
    for poly, ring in zip(polys, d.snapshot_outline, strict=True):
        np.testing.assert_allclose(poly.get_xy()[:-1], ring[:-1, :2])
    view = plots.fig_view3d(d)
    (snap,) = [tr for tr in view["data"] if tr["name"] == "formation snapshots"]
    assert snap["x"].count(None) == len(d.snapshot_t)


def test_heading_trace_is_the_ground_track(heading_plan):
    plan = heading_plan
    d = prepare(plan)
    v = plan.states[d.lead, :, 3:5]
    idx = _at(plan.t, d.heading_deg.t)
    ref = np.degrees(np.arctan2(v[idx, 1], v[idx, 0]))
    diff = (d.heading_deg.y - ref + 180.0) % 360.0 - 180.0
    assert np.abs(diff).max() < 1e-9
    assert np.ptp(d.heading_deg.y) > 60.0, "the track turns by about ±38°"
    (yaw_ax,) = fig_attitude(plan).axes[2:]
    heading = [ln for ln in yaw_ax.get_lines() if ln.get_label() == "heading"]
    assert len(heading) == 1
    np.testing.assert_allclose(heading[0].get_ydata(), d.heading_deg.y)
    names = [tr.get("name") for tr in plots.fig_attitude(d)["data"]]
    assert "ground-track heading" in names


def test_heading_is_undefined_in_hover():
    v = np.array([[1.0, 1.0], [0.05, -0.1], [0.0, 0.0], [-1.0, 0.0]])
    psi = np.array([0.0, 0.0, 0.0, -3.0])
    got = np.degrees(ground_track_heading(v, psi))
    assert got[0] == pytest.approx(45.0)
    assert np.isnan(got[1]) and np.isnan(got[2])
    assert got[3] == pytest.approx(-180.0), "taken within 180 deg of the yaw"


def test_speed_differences_match_finite_differences(heading_plan):
    """|v_i,h| - |v_L,h| against central differences of the positions (O(h^2) ~ 1e-4)."""
    plan = heading_plan
    d = prepare(plan)
    vel = np.gradient(plan.states[:, :, 0:2], plan.t, axis=1, edge_order=2)
    speed = np.linalg.norm(vel, axis=2)
    worst = 0.0
    for i in d.followers:
        s = d.speed_diff[i]
        idx = _at(plan.t, s.t)
        np.testing.assert_allclose(s.y, speed[i, idx] - speed[d.lead, idx], atol=2e-3)
        worst = max(worst, float(np.abs(s.y).max()))
    assert worst > 0.1, "outer followers fly faster in the turns"
    fig = plots.fig_formation(d)
    assert "yaxis4" in fig["layout"]
    assert sum(tr.get("yaxis") == "y4" for tr in fig["data"]) == len(d.followers)
