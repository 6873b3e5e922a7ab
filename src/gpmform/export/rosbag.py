"""A rosbag2 (MCAP storage) of the plan, written with ``rosbags`` (no ROS installation).

Per vehicle NAME two topics, one message each, stamped at the plan's start:

* ``/NAME/path`` (``nav_msgs/msg/Path``): a ``PoseStamped`` per sample, stamped with its
  plan time;
* ``/NAME/trajectory`` (``trajectory_msgs/msg/MultiDOFJointTrajectory``, one joint named
  after the vehicle): per sample the pose as a transform, the velocity (linear in the
  world frame, angular in the body frame) and the acceleration, with its time from start.

Frame ``map``: the plan's ENU world frame, which is ROS's own convention (REP 103); the
body frame is forward-left-up, the attitude the plan's Z-Y-X Euler angles as a
quaternion. The angular velocity is the body rate implied by the Euler angles and their
rates (the plan's model uses the Euler rates as body rates, a small-angle model), the
angular acceleration its derivative on the output grid. Message definitions: ROS 2 Humble.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import ExportError, ExportResult, check_finite, needs, staged_folder
from .curves import PlanCurves
from .frames import body_rates, quaternions

__all__ = ["FRAME_ID", "body_rates", "quaternions", "write_rosbag2"]

FRAME_ID = "map"


def _sec_nanosec(t: float) -> tuple[int, int]:
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def _stamp(ts, t: float):
    sec, nsec = _sec_nanosec(t)
    return ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)


def _duration(ts, t: float):
    sec, nsec = _sec_nanosec(t)
    return ts.types["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nsec)


def _messages(ts, name: str, t: np.ndarray, s, i: int):
    T = ts.types
    hdr = T["std_msgs/msg/Header"]

    def vec(r):
        return T["geometry_msgs/msg/Vector3"](x=r[0], y=r[1], z=r[2])

    def twist(lin, ang):
        return T["geometry_msgs/msg/Twist"](linear=vec(lin), angular=vec(ang))

    att = s.states[i, :, 6:9]
    q = quaternions(att).tolist()
    w = body_rates(att, s.states[i, :, 9:12])
    wd = np.gradient(w, t, axis=0) if t.size > 1 else np.zeros_like(w)
    p, v, a = (x.tolist() for x in (s.position[i], s.velocity[i], s.acceleration[i]))
    w, wd = w.tolist(), wd.tolist()
    poses, points = [], []
    for k, tk in enumerate(t.tolist()):
        qk = T["geometry_msgs/msg/Quaternion"](x=q[k][0], y=q[k][1], z=q[k][2], w=q[k][3])
        position = T["geometry_msgs/msg/Point"](x=p[k][0], y=p[k][1], z=p[k][2])
        pose = T["geometry_msgs/msg/Pose"](position=position, orientation=qk)
        stamped = hdr(stamp=_stamp(ts, tk), frame_id=FRAME_ID)
        poses.append(T["geometry_msgs/msg/PoseStamped"](header=stamped, pose=pose))
        points.append(
            T["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"](
                transforms=[T["geometry_msgs/msg/Transform"](translation=vec(p[k]), rotation=qk)],
                velocities=[twist(v[k], w[k])],
                accelerations=[twist(a[k], wd[k])],
                time_from_start=_duration(ts, tk - t[0]),
            )
        )
    h0 = hdr(stamp=_stamp(ts, float(t[0])), frame_id=FRAME_ID)
    path = T["nav_msgs/msg/Path"](header=h0, poses=poses)
    traj = T["trajectory_msgs/msg/MultiDOFJointTrajectory"](
        header=h0, joint_names=[name], points=points
    )
    return path, traj


def write_rosbag2(plan, out: Path, *, rate_hz: float) -> ExportResult:
    needs("rosbags", "export", "--format rosbag2")
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    out = Path(out)
    if out.exists():
        if not (out.is_dir() and (out / "metadata.yaml").is_file()):
            raise ExportError(
                f"--out {str(out)!r} exists and is not a rosbag2 folder; choose a new path"
            )
    ts = get_typestore(Stores.ROS2_HUMBLE)
    curves = PlanCurves(plan)
    t = curves.grid(rate_hz)
    s = curves(t)
    check_finite(plan, "poses, velocities and accelerations", s.states, s.rates)
    stamp_ns = int(round(float(t[0]) * 1e9))
    topics = []
    # the Writer makes the bag folder itself and names its .mcap file after it
    with (
        staged_folder(out, create=False) as stage,
        Writer(stage, version=9, storage_plugin=StoragePlugin.MCAP) as bag,
    ):
        for i, name in enumerate(plan.vehicle_names):
            path, traj = _messages(ts, name, t, s, i)
            for topic, msg in ((f"/{name}/path", path), (f"/{name}/trajectory", traj)):
                conn = bag.add_connection(topic, msg.__msgtype__, typestore=ts)
                bag.write(conn, stamp_ns, ts.serialize_cdr(msg, msg.__msgtype__))
                topics.append(topic)
    notes = [
        f"frame {FRAME_ID!r}: ENU as the plan (ROS REP 103), origin the plan's world origin; "
        f"{rate_hz:g} Hz; MCAP storage, ROS 2 Humble message definitions",
        "lost: thrust and moments (no field in these messages)",
    ]
    files = sorted(p for p in out.iterdir())
    return ExportResult("rosbag2", files, notes, {"topics": topics, "poses": int(t.size)})
