"""The Crazyswarm2 flight: uploads that fit the firmware, the script run against a fake of
crazyflie_py in simulated time, crazyflies.yaml as Crazyswarm2 reads it, the arena.

The fake keeps the firmware's rules (crazyflie-firmware ``crtp_commander_high_level.c``):
a 4096-byte trajectory memory of 132-byte ``poly4d`` pieces, a write accepted only when
``offset + length <= 4096``, a trajectory id defined by (offset, piece count), the pieces
read from the memory while they fly, the last point held once a trajectory ends. Its
``Trajectory.loadcsv`` is Crazyswarm2's ``uav_trajectory`` reader (skip the header, 33
columns). Uploads take the documented link time, so the run says whether each chunk is in
the memory before it is needed.
"""

from __future__ import annotations

import math
import runpy
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.polynomial import Polynomial

import gpmform
from gpmform.cli import main
from gpmform.export import ExportError, export
from gpmform.export.crazyflie import LIMITS, LINK_PACKETS_PER_S
from gpmform.formation import build_model

TINY = Path(__file__).resolve().parents[1] / "data" / "tiny.toml"

MEMORY = 4096  # TRAJECTORY_MEMORY_SIZE
PIECE = 132  # sizeof(struct poly4d): float p[4][8], float duration
WRITE = 24  # data bytes per memory-write packet (crazyflie_cpp uploadTrajectory)


# ------------------------------------------------------------------ fake crazyflie_py
class Polynomial4D:
    def __init__(self, duration, px, py, pz, pyaw):
        self.duration = duration
        self.p = np.array([px, py, pz, pyaw])


class Trajectory:
    """Crazyswarm2's ``uav_trajectory.Trajectory`` as far as loading goes."""

    def __init__(self):
        self.polynomials = None
        self.duration = None

    def loadcsv(self, filename):
        data = np.loadtxt(filename, delimiter=",", skiprows=1, usecols=range(33), ndmin=2)
        self.polynomials = [Polynomial4D(r[0], r[1:9], r[9:17], r[17:25], r[25:33]) for r in data]
        self.duration = np.sum(data[:, 0])


class Clock:
    def __init__(self):
        self.now = 0.0

    def time(self):
        return self.now

    def sleep(self, duration):
        assert duration >= 0
        self.now += duration


class FakeCrazyflie:
    def __init__(self, name, clock, initial):
        self.name, self.clock = name, clock
        self.initialPosition = np.array(initial, dtype=float)
        self.memory = [None] * (MEMORY // PIECE)  # the pieces at each 132-byte slot
        self.defined = {}
        self.flying = None  # (t_begin, offset, n)
        self.uploads, self.starts, self.calls = [], [], []

    def uploadTrajectory(self, trajectoryId, pieceOffset, trajectory):  # noqa: N802, N803
        n = len(trajectory.polynomials)
        start, end = pieceOffset * PIECE, (pieceOffset + n) * PIECE
        assert end <= MEMORY, "the firmware refuses this write"
        if self.flying is not None:
            t_begin, off, m = self.flying
            busy = sum(self.memory[j].duration for j in range(off, off + m))
            if self.clock.now < t_begin + busy:  # still flying: no write into its pieces
                assert end <= off * PIECE or start >= (off + m) * PIECE, "overwrites the flight"
        for j, poly in enumerate(trajectory.polynomials):
            self.memory[pieceOffset + j] = poly
        packets = math.ceil(n * PIECE / WRITE) + 1  # the writes and the define packet
        self.clock.now += packets / LINK_PACKETS_PER_S
        self.defined[trajectoryId] = (pieceOffset, n)
        self.uploads.append((trajectoryId, pieceOffset, n, self.clock.now))

    def start(self, trajectory_id, timescale, relative):
        assert relative is False and timescale == 1.0
        off, n = self.defined[trajectory_id]
        self.flying = (self.clock.now, off, n)
        self.starts.append((self.clock.now, [self.memory[j] for j in range(off, off + n)]))

    def takeoff(self, targetHeight, duration):  # noqa: N803
        self.calls.append(("takeoff", targetHeight, duration))

    def goTo(self, goal, yaw, duration):  # noqa: N802
        self.calls.append(("goTo", list(goal), yaw, duration))

    def land(self, targetHeight, duration):  # noqa: N803
        self.calls.append(("land", targetHeight, duration, self.clock.now))

    def position(self, t, order=0):
        """The commanded position (derivative ``order``) at time t from what was started."""
        begins = [b for b, _ in self.starts]
        k = int(np.searchsorted(begins, t, side="right")) - 1
        assert k >= 0
        tau, pieces = t - self.starts[k][0], self.starts[k][1]
        for piece in pieces:
            if tau <= piece.duration:
                break
            tau -= piece.duration
        else:
            tau, piece = piece.duration, pieces[-1]  # ended: hold the last point
            if order:
                return np.zeros(3)
        return np.array([Polynomial(c).deriv(order)(tau) for c in piece.p[0:3]])


class FakeServer:
    """The crazyflies the server brings up from crazyflies.yaml, as Crazyswarm2 reads it."""

    def __init__(self, config, clock):
        robots = config["robots"]
        self.crazyfliesByName = {
            name: FakeCrazyflie(name, clock, r["initial_position"])
            for name, r in robots.items()
            if r["enabled"]
        }
        self.crazyflies = list(self.crazyfliesByName.values())

    def startTrajectory(self, trajectoryId, timescale=1.0, reverse=False, relative=True):  # noqa: N802, N803
        for cf in self.crazyflies:
            cf.start(trajectoryId, timescale, relative)


def fly(folder, monkeypatch):
    """Run folder/fly.py against the fake; the server and its clock."""
    config = yaml.safe_load((folder / "crazyflies.yaml").read_text())
    clock = Clock()
    server = FakeServer(config, clock)
    pkg = types.ModuleType("crazyflie_py")
    pkg.Crazyswarm = lambda: types.SimpleNamespace(timeHelper=clock, allcfs=server)
    mod = types.ModuleType("crazyflie_py.uav_trajectory")
    mod.Trajectory = Trajectory
    monkeypatch.setitem(sys.modules, "crazyflie_py", pkg)
    monkeypatch.setitem(sys.modules, "crazyflie_py.uav_trajectory", mod)
    runpy.run_path(str(folder / "fly.py"), run_name="__main__")
    return server, clock


# ------------------------------------------------------------------ a room-sized plan
A, B, C, OMEGA, T_END = 15.0, 10.0, 4.0, 2 * np.pi / 60.0, 240.0


def _loops(t):
    """Leader position, velocity, acceleration (N, 3): loops from rest to rest."""
    w = OMEGA
    p = np.column_stack(
        (A * (1 - np.cos(w * t)), B * np.sin(w * t) ** 2, 2 + C * (1 - np.cos(w * t)) / 2)
    )
    v = np.column_stack(
        (A * w * np.sin(w * t), B * w * np.sin(2 * w * t), C * w * np.sin(w * t) / 2)
    )
    a = np.column_stack(
        (A * w**2 * np.cos(w * t), 2 * B * w**2 * np.cos(2 * w * t), C * w**2 * np.cos(w * t) / 2)
    )
    return p, v, a


@pytest.fixture(scope="module")
def loops_plan():
    sc = gpmform.load_scenario(str(TINY))
    t = np.arange(0.0, T_END + 1e-9, 0.05)
    p, v, _ = _loops(t)
    offsets = np.asarray(build_model(sc).offsets)
    states = np.zeros((3, t.size, 12))
    for i in range(3):
        states[i, :, 0:3] = p - offsets[i]
        states[i, :, 3:6] = v
    return gpmform.Plan.from_trajectory(sc, t, states, np.zeros((3, t.size, 4)))


@pytest.fixture(scope="module")
def in_room(loops_plan, tmp_path_factory):
    out = tmp_path_factory.mktemp("room") / "cf"
    return out, export(loops_plan, "crazyswarm", out, arena="4,4,2", tolerance_m=0.002)


# ------------------------------------------------------------------ tests
def test_the_script_compiles_and_the_yaml_reads_as_crazyswarm2_reads_it(in_room):
    out, res = in_room
    compile((out / "fly.py").read_text(), "fly.py", "exec")
    config = yaml.safe_load((out / "crazyflies.yaml").read_text())
    assert config["fileversion"] == 2
    ids = set()
    for robot in config["robots"].values():  # crazyflie/launch/launch.py
        kind = config["robot_types"][robot["type"]]
        assert robot["enabled"] is True
        assert kind["motion_capture"]["tracking"] == "librigidbodytracker"
        assert {"marker", "dynamics"} <= set(kind["motion_capture"])
        pos = robot["initial_position"]  # read back as a DOUBLE_ARRAY parameter
        assert len(pos) == 3 and all(type(v) is float for v in pos), pos
        ids.add(int(robot["uri"][-2:], 16))  # CrazyflieServer's crazyfliesById
        assert robot["uri"].startswith("radio://0/80/2M/E7E7E7E7")
    assert len(ids) == len(config["robots"]) == 3

    def leaves(node, key=""):  # every value must be a ROS parameter type
        if isinstance(node, dict):
            for k, v in node.items():
                yield from leaves(v, f"{key}.{k}")
        else:
            yield key, node

    for key, value in leaves(config):
        if isinstance(value, list):
            assert len({type(v) for v in value}) == 1, key
        else:
            assert isinstance(value, bool | int | float | str), key
    assert config["all"]["firmware_params"]["commander"]["enHighLevel"] == 1


def test_every_upload_fits_the_memory_and_never_overwrites_the_flight(in_room, monkeypatch):
    out, res = in_room
    server, _ = fly(out, monkeypatch)
    for cf in server.crazyflies:
        assert len(cf.uploads) == res.metrics["flight"]["chunks"] >= 3
        for traj_id, offset, n, _ in cf.uploads:
            assert 1 <= n and (offset + n) * PIECE <= MEMORY
            assert traj_id in (1, 2) and offset == (0 if traj_id == 1 else 15)
        (a, n), (b, m) = cf.defined[1], cf.defined[2]  # the two halves are disjoint
        assert a + n <= b or b + m <= a
        assert len(cf.starts) == len(cf.uploads)
        # every start flew the pieces uploaded for it (defined id -> offset and count)
        for (_, pieces), (_, _, n, _) in zip(cf.starts, cf.uploads, strict=True):
            assert len(pieces) == n


def test_the_chunks_are_uploaded_in_time_and_fly_back_to_back(in_room, monkeypatch):
    out, res = in_room
    server, clock = fly(out, monkeypatch)
    for cf in server.crazyflies:
        begins = np.array([b for b, _ in cf.starts])
        lengths = np.array([sum(p.duration for p in pieces) for _, pieces in cf.starts])
        # each start when the one before ends: no wait for an upload
        np.testing.assert_allclose(begins[1:], begins[:-1] + lengths[:-1], atol=1e-9)
        done = np.array([u[3] for u in cf.uploads])
        assert np.all(done <= begins), (done, begins)
        assert cf.calls[-1][0] == "land" and cf.calls[-1][3] >= begins[-1] + lengths[-1]


def _room_reference(plan, res, names, u):
    """Where the plan puts each vehicle at flight times u, scaled into the room: (V, N, 3)."""
    fl = res.metrics["flight"]
    t = plan.t[0] + (u - fl["lead_in_s"]) / fl["time_scale"]
    p, _, _ = _loops(t)
    offsets = np.asarray(plan.offsets)
    shift = np.asarray(_schedule(res)["shift_m"])
    return np.stack([fl["scale"] * (p - offsets[i]) + shift for i in range(len(names))])


def _schedule(res):
    import json

    path = next(f for f in res.files if f.name == "schedule.json")
    return json.loads(path.read_text())


def test_the_flown_polynomials_follow_the_plan_across_the_chunk_boundaries(
    loops_plan, in_room, monkeypatch
):
    out, res = in_room
    server, _ = fly(out, monkeypatch)
    names = list(server.crazyfliesByName)
    t0 = server.crazyflies[0].starts[0][0]
    ends = [b for b, _ in server.crazyflies[0].starts[1:]]
    boundary = np.array([e + d for e in ends for d in (-1e-7, 0.0, 1e-7)]) - t0
    dense = np.linspace(0.0, res.metrics["flight"]["duration_s"], 2001)
    tol = 0.002
    for u, bound in ((boundary, tol), (dense, 2 * tol)):
        ref = _room_reference(loops_plan, res, names, u)
        for i, cf in enumerate(server.crazyflies):
            got = np.array([cf.position(t0 + x) for x in u])
            dev = np.linalg.norm(got - ref[i], axis=1).max()
            assert dev <= bound, (cf.name, dev)
    # the take-off under the start, the go-to onto the first piece's start
    for cf in server.crazyflies:
        first = cf.position(t0)
        kind, height, _ = cf.calls[0]
        assert kind == "takeoff" and height == pytest.approx(first[2], abs=1e-6)
        np.testing.assert_allclose(cf.initialPosition[0:2], first[0:2], atol=1e-6)
        assert cf.initialPosition[2] == 0.0
        np.testing.assert_allclose(cf.calls[1][1], first, atol=1e-6)


def test_scaled_into_a_room_the_plan_keeps_its_accelerations_and_the_limits(
    loops_plan, in_room, monkeypatch
):
    out, res = in_room
    fl = res.metrics["flight"]
    s = fl["scale"]
    assert 0 < s < 1 and fl["time_scale"] == pytest.approx(math.sqrt(s))
    assert fl["limits_broken"] == []
    server, _ = fly(out, monkeypatch)
    t0 = server.crazyflies[0].starts[0][0]
    u = np.linspace(0.0, fl["duration_s"] - 1e-6, 1201)  # the end itself is held
    _, v_plan, a_plan = _loops(loops_plan.t[0] + (u - fl["lead_in_s"]) / fl["time_scale"])
    pos = np.array([[cf.position(t0 + x) for x in u] for cf in server.crazyflies])
    for cf in server.crazyflies:
        vel = np.array([cf.position(t0 + x, 1) for x in u])
        acc = np.array([cf.position(t0 + x, 2) for x in u])
        # Froude scaling: velocity by sqrt(s), acceleration unchanged
        np.testing.assert_allclose(vel, math.sqrt(s) * v_plan, atol=0.01)
        np.testing.assert_allclose(acc, a_plan, atol=0.02 * np.abs(a_plan).max())
        assert np.abs(vel).max() <= LIMITS["speed_per_axis_mps"]
    half = np.array([2.0, 2.0])
    assert np.all(np.abs(pos[..., 0:2]) <= half) and np.all((pos[..., 2] > 0) & (pos[..., 2] < 2))
    gaps = [np.linalg.norm(pos[i] - pos[j], axis=1).min() for i in range(3) for j in range(i)]
    assert min(gaps) >= LIMITS["separation_m"]


def test_a_plan_that_does_not_fit_the_room_is_refused_naming_arena(tiny_plan, tmp_path, capsys):
    argv = ["export", str(tiny_plan.path), "--format", "crazyswarm", "--out", str(tmp_path / "c")]
    for arena, words in (
        ("4,4,2", "come within"),
        ("4,4", "three positive"),
        ("0.4,4,2", "no room"),
    ):
        capsys.readouterr()
        assert main([*argv, "--arena", arena]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("gpmform: error: --arena "), err
        assert words in err[0], err
    assert not (tmp_path / "c").exists()
    with pytest.raises(ExportError, match="--arena"):
        export(tiny_plan, "crazyswarm", tmp_path / "d", arena=(4.0, 4.0, -2.0))


def test_without_an_arena_the_plan_flies_in_its_own_frame_and_says_what_it_breaks(
    tiny_plan, tmp_path, monkeypatch
):
    res = export(tiny_plan, "crazyswarm", tmp_path / "cf")
    assert res.metrics["flight"]["scale"] == 1.0
    assert any("m/s along an axis" in b for b in res.metrics["flight"]["limits_broken"])
    assert any("--arena" in n for n in res.notes)
    server, _ = fly(tmp_path / "cf", monkeypatch)
    cf = server.crazyfliesByName["cf1"]
    t0 = cf.starts[0][0]
    x, _ = tiny_plan.phase.interpolate(np.array([tiny_plan.t[-1]]))
    end = cf.position(t0 + res.metrics["flight"]["duration_s"] + 5.0)  # held at the goal
    np.testing.assert_allclose(end, x[0, 0:3], atol=0.005)


def test_a_plan_that_starts_moving_gets_a_lead_in_from_rest(tmp_path, monkeypatch):
    sc = gpmform.load_scenario(str(TINY))
    offsets = np.asarray(build_model(sc).offsets)
    t = np.arange(0.0, 60.0 + 1e-9, 0.05)
    p, v, _ = _loops(t + 15.0)  # mid-loop: 1.6 m/s at the start, at rest at the end
    states = np.zeros((3, t.size, 12))
    for i in range(3):
        states[i, :, 0:3], states[i, :, 3:6] = p - offsets[i], v
    plan = gpmform.Plan.from_trajectory(sc, t, states, np.zeros((3, t.size, 4)))
    res = export(plan, "crazyswarm", tmp_path / "cf", arena="4,4,2")
    lead = res.metrics["flight"]["lead_in_s"]
    assert lead >= 2.0
    server, _ = fly(tmp_path / "cf", monkeypatch)
    s = res.metrics["flight"]["scale"]
    for i, cf in enumerate(server.crazyflies):
        t0 = cf.starts[0][0]
        np.testing.assert_allclose(cf.position(t0, 1), 0.0, atol=1e-9)  # from rest
        np.testing.assert_allclose(cf.calls[1][1], cf.position(t0), atol=1e-6)  # go-to there
        shift = np.asarray(_schedule(res)["shift_m"])
        np.testing.assert_allclose(
            cf.position(t0 + lead), s * (p[0] - offsets[i]) + shift, atol=1e-3
        )
        np.testing.assert_allclose(cf.position(t0 + lead, 1), math.sqrt(s) * v[0], atol=1e-3)
