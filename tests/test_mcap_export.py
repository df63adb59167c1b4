"""`suture export DIR --mcap`: replay.mcap decoded with mcap-ros2-support's decoder; every joint state equals the
CSV row, with the URDF's joint names; /tf puts the jaw tip where Pinocchio does; the scene's markers and the
phases are there."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from typer.testing import CliRunner

from suturecli.cli import app

pytest.importorskip("mcap_ros2.decoder")
runner = CliRunner()


@pytest.fixture(scope="module")
def exported(tmp_path_factory, default_task_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from suturecli.workflows.plan_job import execute_plan

    folder = tmp_path_factory.mktemp("mcap") / "plan"
    execute_plan(default_task_path, folder, figures=False)
    result = runner.invoke(app, ["export", str(folder), "--mcap"])
    assert result.exit_code == 0, result.output
    by_topic: dict[str, list] = {}
    with (folder / "replay.mcap").open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        schemas = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            schemas[channel.topic] = (schema.name, schema.encoding, channel.message_encoding)
            by_topic.setdefault(channel.topic, []).append((message.log_time, decoded))
    return folder, by_topic, schemas


def read_csv(path):
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["t_s"]) for r in rows])
    return t - t[0], np.array([[float(r[f"q{i}"]) for i in range(1, 9)] for r in rows]), rows


def test_types_and_encoding(exported):
    _, _, schemas = exported
    assert schemas["/joint_states"] == ("sensor_msgs/msg/JointState", "ros2msg", "cdr") or \
        schemas["/joint_states"] == ("sensor_msgs/JointState", "ros2msg", "cdr")
    kinds = {topic: name.replace("/msg/", "/") for topic, (name, _, _) in schemas.items()}
    assert kinds == {"/joint_states": "sensor_msgs/JointState", "/tf": "tf2_msgs/TFMessage",
                     "/tf_static": "tf2_msgs/TFMessage", "/robot_description": "std_msgs/String",
                     "/suture/markers": "visualization_msgs/MarkerArray", "/suture/phase": "std_msgs/String",
                     "/suture/tip_error_m": "std_msgs/Float64", "/suture/rcm_error_m": "std_msgs/Float64"}


def test_every_joint_state_equals_the_csv(exported, robot):
    folder, topics, _ = exported
    t, q, rows = read_csv(folder / "plan.csv")
    states = topics["/joint_states"]
    assert len(states) == len(t)
    names = [robot.model.names[j] for j in range(1, 9)]
    got = np.array([m.position for _, m in states])
    np.testing.assert_array_equal(got, q)
    assert all(list(m.name) == names for _, m in states)
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in states])
    np.testing.assert_allclose(stamps, t, atol=1e-9)
    np.testing.assert_array_equal([lt for lt, _ in states], np.round(t * 1e9).astype(np.int64))
    errs = np.array([m.data for _, m in topics["/suture/tip_error_m"]])
    np.testing.assert_array_equal(errs, [float(r["tip_error_m"]) for r in rows])
    phases = [m.data for _, m in topics["/suture/phase"]]
    assert phases == [p for k, p in enumerate(r["phase"] for r in rows) if k == 0 or rows[k - 1]["phase"] != p]


def test_tf_chain_puts_the_jaw_tip_where_pinocchio_does(exported, robot):
    """Composing /tf_static and one /tf message from the root link gives Pinocchio's jaw tip; /tf at >= 100 Hz."""
    import pinocchio as pin

    folder, topics, _ = exported
    t, q, _ = read_csv(folder / "plan.csv")
    tf = topics["/tf"]
    assert len(tf) >= 100 * t[-1]
    static = {s.child_frame_id: s for s in topics["/tf_static"][0][1].transforms}
    lt, msg = tf[len(tf) // 2]
    k = int(np.argmin(np.abs(t * 1e9 - lt)))
    edges = {**static, **{s.child_frame_id: s for s in msg.transforms}}

    def matrix(s):
        r, p = s.transform.rotation, s.transform.translation
        M = np.eye(4)
        M[:3, :3] = pin.Quaternion(r.w, r.x, r.y, r.z).matrix()
        M[:3, 3] = [p.x, p.y, p.z]
        return M

    frame, M = "jaw_tip", np.eye(4)
    while frame in edges:
        M = matrix(edges[frame]) @ M
        frame = edges[frame].header.frame_id
    assert frame == "link_0"
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q[k])
    np.testing.assert_allclose(M[:3, 3], data.oMf[robot.model.getFrameId("jaw_tip")].translation, atol=1e-12)
    assert "robot name=" in topics["/robot_description"][0][1].data


def test_markers_hold_the_scene(exported):
    _, topics, _ = exported
    markers = topics["/suture/markers"][0][1].markers
    assert {m.ns for m in markers} == {"trocar", "body_wall", "tissue", "entry", "exit", "needle",
                                       "planned_tip_path"}
    needle = next(m for m in markers if m.ns == "needle")
    assert needle.header.frame_id == "jaw_tip" and len(needle.points) > 10


def test_export_needs_a_format_and_a_folder(tmp_path):
    result = runner.invoke(app, ["export", str(tmp_path)])
    assert result.exit_code == 2 and "give a format: --mcap" in result.output
    result = runner.invoke(app, ["export", str(tmp_path / "nope"), "--mcap"])
    assert result.exit_code == 2 and "is not a folder" in result.output
