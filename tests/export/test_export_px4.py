"""The px4 export: per-vehicle setpoints from each home, and stream.py flown against a fake
of MAVSDK's Python package in simulated time, its calls checked against the real package.

The fake keeps PX4's and MAVSDK's rules the script depends on: arming only once the
autopilot reports its local and home position; ``Offboard.start`` refused without a
setpoint (MAVSDK's ``NO_SETPOINT_SET``) and unless setpoints came at 2 Hz or more for the
last second (PX4's offboard signal, ``COM_OF_LOSS_T`` 1 s); a take-off climbing at 0.5 m/s
to the take-off altitude; every blocking command takes simulated time, and so does every
setpoint, so a script that slept a fixed period per row would drift off the timestamps.
Each vehicle stands somewhere other than its estimator's origin, so the rows must arrive
shifted by the home the script reads from telemetry.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import json
import runpy
import sys
import time
import types
from enum import IntEnum

import numpy as np
import pytest
from test_export_crazyflie import Clock  # the simulated clock: time(), sleep()

from gpmform.cli import main
from gpmform.export import export
from gpmform.export.px4 import HOLD_S, PRESTREAM_S
from gpmform.export.setpoints import setpoint_table

#: where each vehicle stands in its estimator's local frame (north, east, down) [m]
STANDS = [(0.0, 0.0, 0.0), (0.4, -0.3, 0.05), (-0.2, 0.1, -0.02)]
CLIMB_MPS = 0.5  # slower than the 1.5 s pre-stream covers: the script must wait
SEND_S = 1e-4  # simulated time one setpoint takes to go out
COMMAND_S = 0.1  # ... and one acknowledged command
READY_S = 2.0  # from connection until the autopilot has its local and home position
TIME_TOL_S = 0.002


# ------------------------------------------------------------------ the fake package
class ComponentType(IntEnum):
    GROUND_STATION = 1


class ConnectionResult(IntEnum):
    SUCCESS = 0


class ActionError(Exception):
    pass


class OffboardError(Exception):
    pass


class Reading:
    """A telemetry value whose attribute reads are logged (to check them on the real one)."""

    def __init__(self, kind, log, **values):
        self._kind, self._log, self._values = kind, log, values

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        self._log.add((self._kind, name))
        return self._values[name]


class PX4:
    """One simulated autopilot behind a connection URL."""

    def __init__(self, url, clock, stands):
        self.url, self.clock, self.stands = url, clock, stands
        self.connected_at = clock.now
        self.armed = False
        self.events = []  # (t, what)
        self.setpoints = []  # (t, position (n, e, d, yaw_deg), velocity, acceleration)
        self.takeoff_alt, self.t_takeoff, self.t_land = 2.5, None, None

    def ready(self):
        return self.clock.now >= self.connected_at + READY_S

    def event(self, what):
        self.events.append((self.clock.now, what))
        self.clock.now += COMMAND_S

    def down(self, t=None):
        """Its height (down) in its local frame at time t (default now)."""
        t = self.clock.now if t is None else t
        d = self.stands[2]
        if self.t_takeoff is not None:
            d -= min(self.takeoff_alt, CLIMB_MPS * max(0.0, t - self.t_takeoff))
        return d

    def streaming(self):
        """PX4's offboard signal: setpoints at 2 Hz or more over the last second."""
        t, now = np.array([s[0] for s in self.setpoints]), self.clock.now
        if t.size == 0 or t[0] > now - 1.0:
            return False
        window = np.concatenate(([now - 1.0], t[t >= now - 1.0], [now]))
        return bool(np.diff(window).max() <= 0.5)


class World:
    """The fake ``mavsdk`` package, its autopilots and a log of every call into it."""

    def __init__(self, stands):
        self.clock = Clock()
        self.stands = stands  # url -> where that vehicle stands
        self.px4 = {}
        self.calls = []  # (class, method, args, kwargs)
        self.reads = set()  # (kind, attribute)

    def record(self, cls, method, args, kwargs):
        self.calls.append((cls, method, args, kwargs))

    def modules(self):
        world = self

        def recorded(cls_name):
            def wrap(fn):
                def call(self, *args, **kwargs):
                    world.record(cls_name, fn.__name__, args, kwargs)
                    return fn(self, *args, **kwargs)

                return call

            return wrap

        class Configuration:
            @classmethod
            def create_with_component_type(cls, component_type):
                world.record("Configuration", "create_with_component_type", (component_type,), {})
                assert component_type == ComponentType.GROUND_STATION
                return cls()

        class Mavsdk:
            @recorded("Mavsdk")
            def __init__(self, configuration):
                assert isinstance(configuration, Configuration)
                self.px4 = None

            @recorded("Mavsdk")
            def add_any_connection(self, connection_url):
                assert self.px4 is None, "one connection per Mavsdk"
                self.px4 = PX4(connection_url, world.clock, world.stands[connection_url])
                world.px4[connection_url] = self.px4
                return ConnectionResult.SUCCESS

            @recorded("Mavsdk")
            def first_autopilot(self, timeout_s=3.0):
                world.clock.now += 0.5
                return types.SimpleNamespace(px4=self.px4)

            @recorded("Mavsdk")
            def destroy(self):
                pass

        class Action:
            @recorded("Action")
            def __init__(self, system):
                self.px4 = system.px4

            @recorded("Action")
            def arm(self):
                if not self.px4.ready():
                    raise ActionError("COMMAND_DENIED; origin: arm()")
                self.px4.armed = True
                self.px4.event("arm")

            @recorded("Action")
            def disarm(self):
                self.px4.armed = False
                self.px4.event("disarm")

            @recorded("Action")
            def set_takeoff_altitude(self, altitude):
                self.px4.takeoff_alt = altitude
                self.px4.event(("takeoff_altitude", altitude))

            @recorded("Action")
            def takeoff(self):
                assert self.px4.armed
                self.px4.t_takeoff = world.clock.now
                self.px4.event("takeoff")

            @recorded("Action")
            def land(self):
                self.px4.t_land = world.clock.now
                self.px4.event("land")

        class Telemetry:
            @recorded("Telemetry")
            def __init__(self, system):
                self.px4 = system.px4

            @recorded("Telemetry")
            def health(self):
                ok = self.px4.ready()
                return Reading("Health", world.reads, is_local_position_ok=ok,
                               is_home_position_ok=ok, is_armable=ok)  # fmt: skip

            @recorded("Telemetry")
            def position_velocity_ned(self):
                n, e, _ = self.px4.stands
                pos = Reading("PositionNed", world.reads, north_m=n, east_m=e,
                              down_m=self.px4.down())  # fmt: skip
                return Reading("PositionVelocityNed", world.reads, position=pos)

            @recorded("Telemetry")
            def in_air(self):
                t_land = self.px4.t_land
                return t_land is None or world.clock.now < t_land + 4.0

        def value(cls_name, fields):
            class Value:
                @recorded(cls_name)
                def __init__(self, *args, **kwargs):
                    bound = inspect.Signature(
                        [
                            inspect.Parameter(f, inspect.Parameter.POSITIONAL_OR_KEYWORD)
                            for f in fields
                        ]
                    ).bind(*args, **kwargs)
                    self.values = tuple(float(bound.arguments[f]) for f in fields)

            Value.__name__ = cls_name
            return Value

        PositionNedYaw = value("PositionNedYaw", ("north_m", "east_m", "down_m", "yaw_deg"))
        VelocityNedYaw = value("VelocityNedYaw", ("north_m_s", "east_m_s", "down_m_s", "yaw_deg"))
        AccelerationNed = value("AccelerationNed", ("north_m_s2", "east_m_s2", "down_m_s2"))

        class Offboard:
            @recorded("Offboard")
            def __init__(self, system):
                self.px4 = system.px4

            @recorded("Offboard")
            def set_position_velocity_acceleration_ned(
                self, position_ned_yaw, velocity_ned_yaw, acceleration_ned
            ):
                assert isinstance(position_ned_yaw, PositionNedYaw)
                assert isinstance(velocity_ned_yaw, VelocityNedYaw)
                assert isinstance(acceleration_ned, AccelerationNed)
                sp = (position_ned_yaw.values, velocity_ned_yaw.values, acceleration_ned.values)
                self.px4.setpoints.append((world.clock.now, *sp))
                world.clock.now += SEND_S

            @recorded("Offboard")
            def start(self):
                if not self.px4.setpoints:
                    raise OffboardError("NO_SETPOINT_SET; origin: start()")
                if not self.px4.streaming():
                    raise OffboardError("COMMAND_DENIED; origin: start()")
                self.px4.event("offboard")

        def module(name, **attrs):
            m = types.ModuleType(name)
            m.__dict__.update(attrs)
            return m

        return {
            "mavsdk": module("mavsdk", Mavsdk=Mavsdk, Configuration=Configuration,
                             ComponentType=ComponentType, ConnectionResult=ConnectionResult),
            "mavsdk.plugins": module("mavsdk.plugins"),
            "mavsdk.plugins.action": module("mavsdk.plugins.action", Action=Action,
                                            ActionError=ActionError),
            "mavsdk.plugins.offboard": module(
                "mavsdk.plugins.offboard", Offboard=Offboard, OffboardError=OffboardError,
                PositionNedYaw=PositionNedYaw, VelocityNedYaw=VelocityNedYaw,
                AccelerationNed=AccelerationNed),
            "mavsdk.plugins.telemetry": module("mavsdk.plugins.telemetry", Telemetry=Telemetry),
        }  # fmt: skip


def fly(folder):
    """Run folder/stream.py against the fake; the world it flew in."""
    urls = json.loads((folder / "vehicles.json").read_text())["vehicles"]
    world = World({u: STANDS[i % len(STANDS)] for i, u in enumerate(urls.values())})
    with pytest.MonkeyPatch.context() as mp:
        for name, mod in world.modules().items():
            mp.setitem(sys.modules, name, mod)
        ns = runpy.run_path(str(folder / "stream.py"), run_name="stream")
        ns["main"]([], now=world.clock.time, sleep=world.clock.sleep)
    return world


def _rows(path):
    """A vehicle's CSV as numpy reads it: (header, the numbers after the vehicle column)."""
    with open(path, encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(1, len(header)), ndmin=2)
    return header[1:], data


@pytest.fixture(scope="module", params=["airborne", "ground"])
def flown(request, tiny_plan, ground_plan, tmp_path_factory):
    plan = tiny_plan if request.param == "airborne" else ground_plan
    out = tmp_path_factory.mktemp(f"px4-{request.param}") / "px4"
    res = export(plan, "px4", out)
    return request.param, plan, out, res, fly(out)


# ------------------------------------------------------------------ (a) the files
def test_each_csv_is_the_setpoint_table_from_that_vehicles_home(tiny_plan, tmp_path):
    res = export(tiny_plan, "px4", tmp_path / "px4")
    assert sorted(p.name for p in res.files) == sorted(
        [f"{n}.csv" for n in tiny_plan.vehicle_names] + ["stream.py", "vehicles.json"]
    )
    names, table = setpoint_table(tiny_plan, 50.0, "ned", "start")
    names = np.asarray(names)
    terrain = tiny_plan.terrain
    for i, name in enumerate(tiny_plan.vehicle_names):
        header, got = _rows(tmp_path / "px4" / f"{name}.csv")
        want = table[names == name]
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)  # %.10g text
        t = got[:, header.index("t")]
        np.testing.assert_allclose(np.diff(t), 0.02, atol=1e-9)  # 50 Hz without --rate
        lines = (tmp_path / "px4" / f"{name}.csv").read_text().splitlines()[1:]
        stamps = [ln.split(",")[header.index("timestamp_us") + 1] for ln in lines]
        assert all(s.isdigit() for s in stamps)  # whole microseconds, written as integers
        assert [int(s) for s in stamps] == [round(x * 1e6) for x in t]
        # NED from this vehicle's own home: the plan's ENU states moved to the ground under
        # its start and turned, at the plan's samples (the same instants as these rows)
        x0, y0, z0 = tiny_plan.states[i, 0, 0:3]
        ground = float(np.ravel(terrain.height_exact(np.array([x0]), np.array([y0])))[0])
        every = slice(None, None, max(1, tiny_plan.t.size // 50))
        k = np.searchsorted(t, tiny_plan.t[every] - 1e-9)
        np.testing.assert_allclose(t[k], tiny_plan.t[every], atol=1e-9)
        enu = tiny_plan.states[i, every, 0:3]
        ned = np.column_stack((enu[:, 1] - y0, enu[:, 0] - x0, ground - enu[:, 2]))
        xyz = [header.index(c) for c in ("x", "y", "z")]
        np.testing.assert_allclose(got[k][:, xyz], ned, atol=1e-6)
        assert got[0, xyz[0]] == 0.0 and got[0, xyz[1]] == 0.0  # the home is under the start
    config = json.loads((tmp_path / "px4" / "vehicles.json").read_text())
    assert config["rate_hz"] == 50.0
    assert list(config["vehicles"]) == list(tiny_plan.vehicle_names)
    assert list(config["vehicles"].values()) == [
        f"udpin://0.0.0.0:{14540 + i}" for i in range(tiny_plan.n_vehicles)
    ]
    # the homes are the vehicles' own, not the plan's origin
    homes = np.array(list(config["homes_enu_m"].values()))
    np.testing.assert_allclose(homes[:, 0:2], tiny_plan.states[:, 0, 0:2])
    assert np.ptp(homes[:, 1]) > 1.0


def test_the_cli_writes_it_and_rate_sets_the_timestamps(tiny_plan, tmp_path):
    out = tmp_path / "p"
    argv = ["export", str(tiny_plan.path), "--format", "px4", "--out", str(out), "-q"]
    assert main([*argv, "--rate", "10"]) == 0
    header, got = _rows(out / "leader.csv")
    assert set(np.diff(got[:, header.index("timestamp_us")])) == {100000.0}
    assert json.loads((out / "vehicles.json").read_text())["rate_hz"] == 10.0


# ------------------------------------------------------------------ (b) the flight
def test_every_vehicle_connects_arms_and_streams_before_offboard(flown):
    kind, plan, out, res, world = flown
    urls = json.loads((out / "vehicles.json").read_text())["vehicles"]
    assert list(world.px4) == list(urls.values())
    autopilots = [c for c in world.calls if c[:2] == ("Mavsdk", "first_autopilot")]
    assert len(autopilots) == len(urls)
    for i, (name, url) in enumerate(urls.items()):
        px4 = world.px4[url]
        header, rows = _rows(out / f"{name}.csv")
        what = [w for _, w in px4.events]
        t_of = {w if isinstance(w, str) else w[0]: t for t, w in px4.events}
        assert what.index("arm") < what.index("offboard")
        first = rows[0, [header.index(c) for c in ("x", "y", "z")]] + STANDS[i]
        if kind == "airborne":  # Action.takeoff to the first row's height, then offboard
            assert ("takeoff_altitude", pytest.approx(-rows[0, header.index("z")])) in what
            assert what.index("arm") < what.index("takeoff") < what.index("offboard")
            assert px4.down(t_of["offboard"]) == pytest.approx(first[2], abs=0.3)  # up there
        else:  # the plan's own take-off: from the ground, no Action.takeoff
            assert "takeoff" not in what and abs(first[2] - STANDS[i][2]) < 0.01
        before = [s for s in px4.setpoints if s[0] < t_of["offboard"]]
        times = np.array([s[0] for s in before] + [t_of["offboard"]])
        assert times[-1] - times[0] >= 1.0 and np.diff(times).max() <= 0.5  # >= 2 Hz, > 1 s
        assert times[-1] - times[0] >= PRESTREAM_S
        for _, p, v, a in before:  # the first row, at rest
            np.testing.assert_allclose(p[0:3], first, atol=1e-12)
            assert v[0:3] == (0.0, 0.0, 0.0) and a == (0.0, 0.0, 0.0)


def test_every_row_goes_out_at_its_timestamp_on_one_clock(flown):
    kind, plan, out, res, world = flown
    urls = json.loads((out / "vehicles.json").read_text())["vehicles"]
    starts = []
    for i, (name, url) in enumerate(urls.items()):
        px4 = world.px4[url]
        header, rows = _rows(out / f"{name}.csv")
        col = {c: header.index(c) for c in header}
        t_on = next(t for t, w in px4.events if w == "offboard")
        after = [s for s in px4.setpoints if s[0] > t_on]
        sent, held = after[: len(rows)], after[len(rows) :]
        t_sent = np.array([s[0] for s in sent])
        stamps = rows[:, col["timestamp_us"]] * 1e-6
        assert np.all(np.diff(t_sent) > 0)  # in time order
        np.testing.assert_allclose(t_sent - t_sent[0], stamps - stamps[0], atol=TIME_TOL_S)
        starts.append(t_sent[0])
        pos = np.array([s[1] for s in sent])
        np.testing.assert_allclose(
            pos[:, 0:3], rows[:, [col["x"], col["y"], col["z"]]] + STANDS[i], rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(pos[:, 3], np.degrees(rows[:, col["yaw"]]), atol=1e-12)
        vel = np.array([s[2] for s in sent])
        np.testing.assert_allclose(vel[:, 0:3], rows[:, [col["vx"], col["vy"], col["vz"]]])
        np.testing.assert_allclose(vel[:, 3], pos[:, 3])
        acc = np.array([s[3] for s in sent])
        np.testing.assert_allclose(acc, rows[:, [col["ax"], col["ay"], col["az"]]])
        # then the last point held at rest, at >= 2 Hz, before the landing or disarm
        t_held = np.array([s[0] for s in held])
        assert t_held[-1] - t_sent[-1] >= HOLD_S - TIME_TOL_S
        assert np.diff(np.concatenate(([t_sent[-1]], t_held))).max() <= 0.5
        for _, p, v, a in held:
            np.testing.assert_allclose(p, pos[-1], atol=1e-12)
            assert v[0:3] == (0.0, 0.0, 0.0) and a == (0.0, 0.0, 0.0)
    assert np.ptp(starts) <= TIME_TOL_S  # one clock: every vehicle's first row together


def test_it_lands_at_the_end_only_after_an_airborne_plan(flown):
    kind, plan, out, res, world = flown
    own_landing = plan.flight_span[1] < plan.t[-1]
    assert own_landing == (kind == "ground") == res.metrics["own_landing"]
    for px4 in world.px4.values():
        what = [w for _, w in px4.events]
        t_last = px4.setpoints[-1][0]
        if own_landing:
            assert "land" not in what and what[-1] == "disarm"
        else:
            assert what[-1] == "land" and "disarm" not in what
        assert px4.events[-1][0] >= t_last  # after the hold
    assert [c[1] for c in world.calls if c[0] == "Mavsdk"].count("destroy") == len(world.px4)


# ------------------------------------------------------------------ (c) the real package
def _real():
    mavsdk = pytest.importorskip(
        "mavsdk", reason="MAVSDK's Python package: pip install -e '.[test]'"
    )
    from mavsdk.plugins import action, offboard, telemetry

    return mavsdk, action, offboard, telemetry


def test_the_script_calls_the_real_mavsdk_api_with_its_signatures(flown):
    mavsdk, action, offboard, telemetry = _real()
    kind, plan, out, res, world = flown
    tree = ast.parse((out / "stream.py").read_text())
    imported = [(n.module, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                for a in n.names if n.module.startswith("mavsdk")]  # fmt: skip
    assert imported
    for module, name in imported:
        assert hasattr(importlib.import_module(module), name), (module, name)
    real = {
        "Mavsdk": mavsdk.Mavsdk,
        "Configuration": mavsdk.Configuration,
        "Action": action.Action,
        "Telemetry": telemetry.Telemetry,
        "Offboard": offboard.Offboard,
        "PositionNedYaw": offboard.PositionNedYaw,
        "VelocityNedYaw": offboard.VelocityNedYaw,
        "AccelerationNed": offboard.AccelerationNed,
    }
    seen = set()
    for cls, method, args, kwargs in world.calls:
        shape = (cls, method, len(args), tuple(sorted(kwargs)))
        if shape in seen:
            continue
        seen.add(shape)
        target = getattr(real[cls], method)
        if isinstance(inspect.getattr_static(real[cls], method), classmethod):
            inspect.signature(target).bind(*args, **kwargs)
        else:
            inspect.signature(target).bind(None, *args, **kwargs)
        if cls in ("PositionNedYaw", "VelocityNedYaw", "AccelerationNed"):
            real[cls](*args, **kwargs).to_c_struct()  # the ctypes fields take the values
    called = {(c, m) for c, m, _, _ in seen}
    assert ("Offboard", "set_position_velocity_acceleration_ned") in called
    assert ("Offboard", "start") in called and ("Action", "arm") in called
    assert ("Action", "land" if kind == "airborne" else "disarm") in called
    things = {
        "Health": telemetry.Health(),
        "PositionVelocityNed": telemetry.PositionVelocityNed(),
        "PositionNed": telemetry.PositionNed(),
    }
    assert world.reads
    for kind_, attr in world.reads:
        assert hasattr(things[kind_], attr), (kind_, attr)
    assert mavsdk.ComponentType.GROUND_STATION and mavsdk.ConnectionResult.SUCCESS == 0
    assert issubclass(action.ActionError, Exception)


def test_the_real_mavsdk_sends_the_rows_as_set_position_target_local_ned(tiny_plan, tmp_path):
    """One row through the script's own setpoint() and the real Offboard plugin, read back
    from the MAVLink bytes MAVSDK sends (a raw:// connection, a faked PX4 heartbeat)."""
    mavsdk, _, offboard, _ = _real()
    mavlink2 = pytest.importorskip("pymavlink.dialects.v20.common")
    out = tmp_path / "px4"
    export(tiny_plan, "px4", out)
    ns = runpy.run_path(str(out / "stream.py"), run_name="stream")  # with the real mavsdk
    sdk = mavsdk.Mavsdk(
        mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    )
    sent = []
    try:
        if sdk.add_any_connection("raw://") != mavsdk.ConnectionResult.SUCCESS:
            pytest.skip("MAVSDK opened no raw connection")
        sdk.subscribe_raw_bytes_to_be_sent(sent.append)
        mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        beat = mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4,
                                    0, 0, mavlink2.MAV_STATE_ACTIVE).pack(mav)  # fmt: skip
        sdk.pass_received_raw_bytes(beat)
        system = sdk.first_autopilot(5.0)
        assert system is not None
        plugin = offboard.Offboard(system)
        rows = ns["read_rows"]("follower1")
        row = max(rows, key=lambda r: abs(r[2][1]) + abs(r[3][0]))  # moving and accelerating
        stands = (0.4, -0.3, 0.05)
        plugin.set_position_velocity_acceleration_ned(*ns["setpoint"](row, stands))
        parser = mavlink2.MAVLink(None)
        msg, deadline = None, time.monotonic() + 5.0
        while msg is None and time.monotonic() < deadline:
            for chunk in list(sent):
                for m in parser.parse_buffer(chunk) or []:
                    if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                        msg = m
            sent.clear()
            time.sleep(0.01)
    finally:
        sdk.destroy()
    assert msg is not None, "MAVSDK sent no SET_POSITION_TARGET_LOCAL_NED"
    header, data = _rows(out / "follower1.csv")
    want = data[np.argmin(np.abs(data[:, header.index("t")] - row[0]))]
    col = header.index
    f32 = np.float32
    assert msg.coordinate_frame == mavlink2.MAV_FRAME_LOCAL_NED
    assert msg.type_mask == mavlink2.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE  # all but that
    got = [msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz, msg.yaw]
    ref = [want[col("x")] + stands[0], want[col("y")] + stands[1], want[col("z")] + stands[2],
           *(want[col(c)] for c in ("vx", "vy", "vz", "ax", "ay", "az", "yaw"))]  # fmt: skip
    np.testing.assert_allclose(got, [float(f32(r)) for r in ref], rtol=1e-6, atol=1e-6)
    assert abs(want[col("vy")]) > 0.1  # a row that tells the axes apart
