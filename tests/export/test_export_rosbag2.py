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
    msgs, every = {}, {}
    storage = "mcap" if "storage_identifier: mcap" in (out / "metadata.yaml").read_text() else "?"
    with Reader(out) as reader:
        for conn, stamp, raw in reader.messages():
            row = (conn.msgtype, stamp, ts.deserialize_cdr(raw, conn.msgtype))
            msgs[conn.topic] = row
            every.setdefault(conn.topic, []).append(row)
    return res, storage, msgs, every, out


def test_one_path_and_one_trajectory_per_vehicle(tiny_plan, bag):
    res, storage, msgs, every, _ = bag
    assert storage == "mcap"
    mcap = [f for f in res.files if f.suffix == ".mcap"]
    assert len(mcap) == 1
    from rosbags.rosbag2 import Reader

    with Reader(mcap[0]) as alone:  # the MCAP file reads without the bag's metadata too
        assert alone.message_count == sum(len(v) for v in every.values())
    kinds = ("path", "trajectory", "pose")
    want = {f"/{n}/{k}" for n in tiny_plan.vehicle_names for k in kinds} | {"/tf"}
    assert set(msgs) == want
    for n in tiny_plan.vehicle_names:  # the whole-plan messages once each
        assert len(every[f"/{n}/path"]) == len(every[f"/{n}/trajectory"]) == 1
    for n in tiny_plan.vehicle_names:
        assert msgs[f"/{n}/path"][0] == "nav_msgs/msg/Path"
        assert msgs[f"/{n}/trajectory"][0] == "trajectory_msgs/msg/MultiDOFJointTrajectory"


def test_poses_are_the_plan(tiny_plan, bag):
    _, _, msgs, _, _ = bag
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
    _, _, msgs, _, _ = bag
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


def _scalar(v) -> bool:
    """What yaml-cpp's ``as<std::string>()`` converts: a scalar node (not null)."""
    return isinstance(v, str | int | float | bool)


def _uint(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _qos_playable(text: str) -> bool:
    """rosbag2 0.15's playback rule (rosbag2_transport/qos.cpp): the QoS string, as YAML,
    a list whose history, reliability, durability and liveliness are integers."""
    from ruamel.yaml import YAML

    if text == "":
        return True
    profiles = YAML(typ="safe").load(text)
    keys = ("history", "reliability", "durability", "liveliness")
    return isinstance(profiles, list) and all(
        isinstance(q, dict) and all(_uint(q.get(k)) for k in keys) for q in profiles
    )


def _metadata_problems(info: dict, distro: str) -> list[str]:
    """The fields ROS 2 ``distro``'s rosbag2_storage decodes from metadata.yaml, with the
    node types its yaml-cpp conversions accept (rosbag2 0.15 ``metadata_io.cpp`` for
    Humble, 0.26 ``yaml.hpp`` for Jazzy); a list of what would throw."""
    bad = []
    v = info.get("version")
    if not _uint(v):
        return ["version is not an integer"]
    if distro == "jazzy" and v > 9:
        bad.append(f"version {v} is newer than Jazzy's 9")
    need = {
        "storage_identifier": _scalar,
        "relative_file_paths": lambda x: isinstance(x, list) and all(map(_scalar, x)),
        "duration": lambda x: isinstance(x, dict) and _uint(x.get("nanoseconds")),
        "starting_time": lambda x: isinstance(x, dict) and _uint(x.get("nanoseconds_since_epoch")),
        "message_count": _uint,
        "topics_with_message_count": lambda x: isinstance(x, list),
    }
    if v >= 3:
        need |= {"compression_format": _scalar, "compression_mode": _scalar}
    if v >= 5:
        need["files"] = lambda x: (
            isinstance(x, list)
            and all(
                isinstance(f, dict) and _scalar(f.get("path")) and _uint(f.get("message_count"))
                for f in x
            )
        )
    if v >= 6:
        need["custom_data"] = lambda x: isinstance(x, dict) and all(map(_scalar, x.values()))
    if distro == "jazzy" and v >= 8:
        need["ros_distro"] = _scalar
    bad += [f"{k} unreadable" for k, ok in need.items() if not ok(info.get(k))]
    for topic in info.get("topics_with_message_count") or []:
        meta = topic.get("topic_metadata", {})
        for k in ("name", "type", "serialization_format"):
            if not _scalar(meta.get(k)):
                bad.append(f"topic {k} unreadable")
        qos = meta.get("offered_qos_profiles")
        if v >= 4:
            as_list = distro == "jazzy" and v >= 9
            if as_list and not isinstance(qos, list):
                bad.append(f"{meta.get('name')}: offered_qos_profiles is not a list")
            if not as_list and not (_scalar(qos) and _qos_playable(str(qos))):
                bad.append(f"{meta.get('name')}: offered_qos_profiles is not a QoS string")
        if distro == "jazzy" and v >= 7 and not _scalar(meta.get("type_description_hash")):
            bad.append(f"{meta.get('name')}: type_description_hash unreadable")
        if not _uint(topic.get("message_count")):
            bad.append(f"{meta.get('name')}: message_count unreadable")
    return bad


def test_metadata_reads_under_humbles_and_jazzys_rules(bag):
    from ruamel.yaml import YAML

    *_, out = bag
    info = YAML(typ="safe").load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert _metadata_problems(info, "humble") == []
    assert _metadata_problems(info, "jazzy") == []
    # the rules see the failure the previous export had: version 9 with a list of QoS
    topics = [
        {**x, "topic_metadata": {**x["topic_metadata"], "offered_qos_profiles": []}}
        for x in info["topics_with_message_count"]
    ]
    broken = {**info, "version": 9, "topics_with_message_count": topics}
    assert any("not a QoS string" in p for p in _metadata_problems(broken, "humble"))
    assert _metadata_problems(broken, "jazzy") == []
    assert any(
        "custom_data" in p for p in _metadata_problems({**info, "custom_data": None}, "jazzy")
    )


def test_poses_and_tf_are_stamped_in_mission_time(tiny_plan, bag):
    """/NAME/pose and /tf: one message per sample, bag time and header stamp the plan's t;
    /tf carries map -> every vehicle at its position."""
    *_, every, _ = bag
    names = tiny_plan.vehicle_names
    tf = every["/tf"]
    t_bag = np.array([stamp for _, stamp, _ in tf]) * 1e-9
    np.testing.assert_allclose(t_bag, tiny_plan.t, atol=1e-9)
    for i, n in enumerate(names):
        poses = every[f"/{n}/pose"]
        stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for *_, m in poses])
        np.testing.assert_allclose(stamps, tiny_plan.t, atol=1e-9)
        np.testing.assert_allclose(
            np.array([s for _, s, _ in poses]) * 1e-9, tiny_plan.t, atol=1e-9
        )
        p = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for *_, m in poses])
        np.testing.assert_allclose(p, tiny_plan.states[i, :, 0:3], atol=1e-9)
    for k in (0, len(tf) // 2, len(tf) - 1):
        msg = tf[k][2]
        assert [x.child_frame_id for x in msg.transforms] == list(names)
        assert {x.header.frame_id for x in msg.transforms} == {"map"}
        got = np.array([[x.transform.translation.x, x.transform.translation.y,
                         x.transform.translation.z] for x in msg.transforms])  # fmt: skip
        np.testing.assert_allclose(got, tiny_plan.states[:, k, 0:3], atol=1e-9)


def test_angular_velocity_is_in_the_world_frame(tiny_plan, bag):
    """mav_msgs reads a MultiDOFJointTrajectory's angular velocity as world-frame
    (angular_velocity_W). Against the world-frame composition of the Euler rates (a
    closed form, not the exporter's R (p, q, r)): w_W = psi' e_z + theta' R_z(psi) e_y +
    phi' R_z(psi) R_y(theta) e_x, to 1e-9; and it is not the body rates."""
    from gpmform.export.frames import body_rates

    _, _, msgs, _, _ = bag
    for i, n in enumerate(tiny_plan.vehicle_names):
        pts = msgs[f"/{n}/trajectory"][2].points
        w = np.array(
            [
                [p.velocities[0].angular.x, p.velocities[0].angular.y, p.velocities[0].angular.z]
                for p in pts
            ]
        )
        phi, th, psi = (tiny_plan.states[i, :, k] for k in (6, 7, 8))
        dphi, dth, dpsi = (tiny_plan.states[i, :, k] for k in (9, 10, 11))
        e_y = np.stack((-np.sin(psi), np.cos(psi), 0 * psi), axis=1)  # R_z(psi) e_y
        e_x = np.stack((np.cos(psi) * np.cos(th), np.sin(psi) * np.cos(th), -np.sin(th)), axis=1)
        want = dpsi[:, None] * np.array([0.0, 0.0, 1.0]) + dth[:, None] * e_y + dphi[:, None] * e_x
        np.testing.assert_allclose(w, want, atol=1e-9)
        body = body_rates(tiny_plan.states[i, :, 6:9], tiny_plan.states[i, :, 9:12])
        assert np.max(np.abs(w - body)) > 1e-2
