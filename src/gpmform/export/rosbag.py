"""A rosbag2 (MCAP storage) of the plan, written with ``rosbags`` (no ROS installation),
readable by ROS 2 Humble and Jazzy.

Per vehicle NAME, stamped in mission time (bag time and header stamps = the plan's t, in
nanoseconds from t = 0):

* ``/NAME/pose`` (``geometry_msgs/msg/PoseStamped``): one message per sample;
* ``/tf`` (``tf2_msgs/msg/TFMessage``): per sample, the transform ``map`` -> NAME of every
  vehicle (its body frame, forward-left-up);
* ``/NAME/path`` (``nav_msgs/msg/Path``, a ``PoseStamped`` per sample) and
  ``/NAME/trajectory`` (``trajectory_msgs/msg/MultiDOFJointTrajectory``, one joint named
  after the vehicle: per sample the pose as a transform, the velocity and the
  acceleration, with its time from start): the whole plan, one message each at t0.

Frame ``map``: the plan's ENU world frame, which is ROS's own convention (REP 103); the
attitude is the plan's Z-Y-X Euler angles as a quaternion. The trajectory's twists are in
the world frame, linear and angular, as mav_msgs' conversions read them
(``angular_velocity_W``): the angular velocity is R (p, q, r), the body rates implied by
the Euler angles and their rates turned into the world frame, and the angular
acceleration its derivative on the output grid.

Metadata: rosbag2 format version 8, whose ``offered_qos_profiles`` is a YAML string (the
form Humble's ``metadata_io`` reads; Jazzy reads versions up to 9, and a list only from 9
on), with a non-empty ``custom_data`` map (read as a map from version 6 on). QoS offered:
reliable, volatile, keep last 100 (``/tf``'s default in tf2). Message definitions: ROS 2
Humble.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from .common import ExportError, ExportResult, check_finite, needs, staged_folder
from .curves import PlanCurves
from .frames import body_rates, quaternions

__all__ = ["BAG_VERSION", "FRAME_ID", "body_rates", "quaternions", "world_rates", "write_rosbag2"]

FRAME_ID = "map"
#: the rosbag2 metadata version written: 8, the newest whose QoS field Humble reads
BAG_VERSION: Literal[8] = 8
_QOS_DEPTH = 100


def world_rates(attitude: np.ndarray, euler_rates: np.ndarray) -> np.ndarray:
    """The angular velocity in the world frame, R(phi, theta, psi) (p, q, r), (..., 3)."""
    a = np.asarray(attitude, dtype=float).reshape(-1, 3)
    w_b = body_rates(a, np.asarray(euler_rates, dtype=float).reshape(-1, 3))
    w = Rotation.from_euler("ZYX", a[:, ::-1]).apply(w_b)
    return w.reshape(np.shape(attitude))


def _sec_nanosec(t: float) -> tuple[int, int]:
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def _stamp(ts, t: float):
    sec, nsec = _sec_nanosec(t)
    return ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)


def _duration(ts, t: float):
    sec, nsec = _sec_nanosec(t)
    return ts.types["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nsec)


class _Kinematics:
    """One vehicle's samples as message parts."""

    def __init__(self, t: np.ndarray, s, i: int) -> None:
        att = s.states[i, :, 6:9]
        self.q = quaternions(att).tolist()
        w = world_rates(att, s.states[i, :, 9:12])
        wd = np.gradient(w, t, axis=0) if t.size > 1 else np.zeros_like(w)
        self.p, self.v, self.a = (x.tolist() for x in (s.position[i], s.velocity[i],
                                                       s.acceleration[i]))  # fmt: skip
        self.w, self.wd = w.tolist(), wd.tolist()


def _parts(ts):
    T = ts.types

    def vec(r):
        return T["geometry_msgs/msg/Vector3"](x=r[0], y=r[1], z=r[2])

    def quat(q):
        return T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])

    def header(t, frame=FRAME_ID):
        return T["std_msgs/msg/Header"](stamp=_stamp(ts, t), frame_id=frame)

    def pose_stamped(k, tk, kin):
        position = T["geometry_msgs/msg/Point"](x=kin.p[k][0], y=kin.p[k][1], z=kin.p[k][2])
        pose = T["geometry_msgs/msg/Pose"](position=position, orientation=quat(kin.q[k]))
        return T["geometry_msgs/msg/PoseStamped"](header=header(tk), pose=pose)

    def transform(k, kin):
        return T["geometry_msgs/msg/Transform"](translation=vec(kin.p[k]), rotation=quat(kin.q[k]))

    return T, vec, header, pose_stamped, transform


def _whole_plan(ts, name: str, t: np.ndarray, kin: _Kinematics):
    """The vehicle's Path and MultiDOFJointTrajectory messages, stamped at t0."""
    T, vec, header, pose_stamped, transform = _parts(ts)

    def twist(lin, ang):
        return T["geometry_msgs/msg/Twist"](linear=vec(lin), angular=vec(ang))

    tl = t.tolist()
    poses = [pose_stamped(k, tk, kin) for k, tk in enumerate(tl)]
    points = [
        T["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"](
            transforms=[transform(k, kin)],
            velocities=[twist(kin.v[k], kin.w[k])],
            accelerations=[twist(kin.a[k], kin.wd[k])],
            time_from_start=_duration(ts, tk - tl[0]),
        )
        for k, tk in enumerate(tl)
    ]
    path = T["nav_msgs/msg/Path"](header=header(tl[0]), poses=poses)
    traj = T["trajectory_msgs/msg/MultiDOFJointTrajectory"](
        header=header(tl[0]), joint_names=[name], points=points
    )
    return path, traj


def _qos():
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    zero = QosTime(sec=0, nsec=0)  # unspecified: the middleware's default
    return Qos(QosHistory.KEEP_LAST, _QOS_DEPTH, QosReliability.RELIABLE, QosDurability.VOLATILE,
               zero, zero, QosLiveliness.AUTOMATIC, zero, False)  # fmt: skip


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
    names = list(plan.vehicle_names)
    kins = [_Kinematics(t, s, i) for i in range(len(names))]
    T, _, header, pose_stamped, transform = _parts(ts)
    qos = [_qos()]
    stamps = [int(round(float(tk) * 1e9)) for tk in t]
    topics = []
    # the Writer makes the bag folder itself and names its .mcap file after it
    with (
        staged_folder(out, create=False) as stage,
        Writer(stage, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP) as bag,
    ):
        bag.set_custom_data("generator", "gpmform")
        bag.set_custom_data("scenario", str(plan.scenario.name))

        def connection(topic, msgtype):
            topics.append(topic)
            return bag.add_connection(topic, msgtype, typestore=ts, offered_qos_profiles=qos)

        def put(conn, stamp, msg):
            bag.write(conn, stamp, ts.serialize_cdr(msg, msg.__msgtype__))

        for name, kin in zip(names, kins, strict=True):
            path, traj = _whole_plan(ts, name, t, kin)
            put(connection(f"/{name}/path", path.__msgtype__), stamps[0], path)
            put(connection(f"/{name}/trajectory", traj.__msgtype__), stamps[0], traj)
        pose_conns = [connection(f"/{n}/pose", "geometry_msgs/msg/PoseStamped") for n in names]
        tf_conn = connection("/tf", "tf2_msgs/msg/TFMessage")
        for k, tk in enumerate(t.tolist()):
            tfs = []
            for conn, name, kin in zip(pose_conns, names, kins, strict=True):
                put(conn, stamps[k], pose_stamped(k, tk, kin))
                tf = T["geometry_msgs/msg/TransformStamped"]
                tfs.append(tf(header=header(tk), child_frame_id=name, transform=transform(k, kin)))
            put(tf_conn, stamps[k], T["tf2_msgs/msg/TFMessage"](transforms=tfs))
    notes = [
        f"frame {FRAME_ID!r}: ENU as the plan (ROS REP 103), origin the plan's world origin; "
        f"{rate_hz:g} Hz, stamped in mission time; /tf map -> each vehicle; MCAP storage, "
        f"metadata version {BAG_VERSION} (ROS 2 Humble and Jazzy read it), Humble message "
        "definitions",
        "lost: thrust and moments (no field in these messages)",
    ]
    files = sorted(p for p in out.iterdir())
    return ExportResult(
        "rosbag2", files, notes, {"topics": topics, "poses": int(t.size), "version": BAG_VERSION}
    )
