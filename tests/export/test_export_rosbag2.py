"""rosbag2 (MCAP) read back with rosbags' own reader and deserialiser."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gpmform.export import ExportError, export

pytest.importorskip("rosbags", reason="rosbag2 export needs rosbags (gpmform[export])")


@pytest.fixture(scope="module")
def bag(tiny_plan, tmp_path_factory):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    out = tmp_path_factory.mktemp("bag") / "tiny_bag"
    res = export(tiny_plan, "rosbag2", out)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    msgs = {}
    storage = "mcap" if "storage_identifier: mcap" in (out / "metadata.yaml").read_text() else "?"
    with Reader(out) as reader:
        for conn, stamp, raw in reader.messages():
            msgs[conn.topic] = (conn.msgtype, stamp, ts.deserialize_cdr(raw, conn.msgtype))
    return res, storage, msgs


def test_one_path_and_one_trajectory_per_vehicle(tiny_plan, bag):
    res, storage, msgs = bag
    assert storage == "mcap"
    mcap = [f for f in res.files if f.suffix == ".mcap"]
    assert len(mcap) == 1
    from rosbags.rosbag2 import Reader

    with Reader(mcap[0]) as alone:  # the MCAP file reads without the bag's metadata too
        assert alone.message_count == len(msgs)
    want = {f"/{n}/{k}" for n in tiny_plan.vehicle_names for k in ("path", "trajectory")}
    assert set(msgs) == want
    for n in tiny_plan.vehicle_names:
        assert msgs[f"/{n}/path"][0] == "nav_msgs/msg/Path"
        assert msgs[f"/{n}/trajectory"][0] == "trajectory_msgs/msg/MultiDOFJointTrajectory"


def test_poses_are_the_plan(tiny_plan, bag):
    _, _, msgs = bag
    for i, n in enumerate(tiny_plan.vehicle_names):
        path = msgs[f"/{n}/path"][2]
        assert path.header.frame_id == "map"
        p = np.array(
            [[q.pose.position.x, q.pose.position.y, q.pose.position.z] for q in path.poses]
        )
        stamps = np.array([q.header.stamp.sec + 1e-9 * q.header.stamp.nanosec for q in path.poses])
        np.testing.assert_allclose(stamps, tiny_plan.t, atol=1e-9)
        np.testing.assert_allclose(p, tiny_plan.states[i, :, 0:3], atol=1e-9)
        quat = np.array(
            [
                [
                    q.pose.orientation.x,
                    q.pose.orientation.y,
                    q.pose.orientation.z,
                    q.pose.orientation.w,
                ]
                for q in path.poses
            ]
        )
        # the quaternion's rotation applied to body axes against the plan's R = Rz Ry Rx
        from gpmform.vehicle import rotation_body_to_world

        ph, th, ps = (tiny_plan.states[i, :, k] for k in (6, 7, 8))
        r_plan = np.array(rotation_body_to_world(ph, th, ps)).transpose(2, 0, 1)
        np.testing.assert_allclose(Rotation.from_quat(quat).as_matrix(), r_plan, atol=1e-9)


def test_trajectory_points_carry_velocity_and_time(tiny_plan, bag):
    _, _, msgs = bag
    for i, n in enumerate(tiny_plan.vehicle_names):
        traj = msgs[f"/{n}/trajectory"][2]
        assert traj.joint_names == [n]
        pts = traj.points
        t = np.array([q.time_from_start.sec + 1e-9 * q.time_from_start.nanosec for q in pts])
        np.testing.assert_allclose(t, tiny_plan.t - tiny_plan.t[0], atol=1e-9)
        p = np.array(
            [
                [
                    q.transforms[0].translation.x,
                    q.transforms[0].translation.y,
                    q.transforms[0].translation.z,
                ]
                for q in pts
            ]
        )
        v = np.array(
            [
                [q.velocities[0].linear.x, q.velocities[0].linear.y, q.velocities[0].linear.z]
                for q in pts
            ]
        )
        a = np.array(
            [
                [
                    q.accelerations[0].linear.x,
                    q.accelerations[0].linear.y,
                    q.accelerations[0].linear.z,
                ]
                for q in pts
            ]
        )
        np.testing.assert_allclose(p, tiny_plan.states[i, :, 0:3], atol=1e-9)
        np.testing.assert_allclose(v, tiny_plan.states[i, :, 3:6], atol=1e-9)
        fd = np.gradient(tiny_plan.states[i, :, 3:6], tiny_plan.t, axis=0)
        assert np.max(np.abs(a[1:-1] - fd[1:-1])) < 0.05


def test_refuses_to_replace_what_is_not_a_bag(tiny_plan, tmp_path):
    (tmp_path / "mine").mkdir()
    with pytest.raises(ExportError, match="not a rosbag2 folder"):
        export(tiny_plan, "rosbag2", tmp_path / "mine")
    first = export(tiny_plan, "rosbag2", tmp_path / "bag", rate_hz=2.0)
    again = export(tiny_plan, "rosbag2", tmp_path / "bag", rate_hz=2.0)  # a bag is replaced
    assert [f.name for f in first.files] == [f.name for f in again.files]
