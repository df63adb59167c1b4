"""replay.mcap: a folder's motion as ROS 2 messages (CDR, the definitions embedded: msgdefs), for Foxglove,
PlotJuggler and `ros2 bag play` (MCAP storage plugin).

Log time is the folder's time from its first row [ns]. Topics: /joint_states every row, /tf (every moving URDF
link) at most TF_RATE_HZ, /tf_static, /robot_description and /suture/markers once at t = 0, /suture/phase on
each change, /suture/tip_error_m and /suture/rcm_error_m every row, /suture/needle_wrench every row of a sim.
Needs the optional `mcap` and `mcap-ros2-support` packages (`pip install 'suturecli[ros]'`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import TaskError
from .msgdefs import msgdef
from .scene_data import Log

TF_RATE_HZ = 100.0
MARKER = {"cube": 1, "sphere": 2, "cylinder": 3, "line_strip": 4, "sphere_list": 7}


def writer_class() -> Any:
    try:
        from mcap_ros2.writer import Writer
    except ImportError:
        raise TaskError("--mcap needs the optional packages mcap and mcap-ros2-support: "
                        "pip install 'suturecli[ros]'") from None
    return Writer


def urdf_joints(urdf_text: str) -> list[dict[str, Any]]:
    """Every URDF joint: name, type, parent and child link, origin (4x4), axis."""
    out = []
    for j in ET.fromstring(urdf_text).iter("joint"):
        o = j.find("origin")
        xyz = [float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
        rpy = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
        M = np.eye(4)
        M[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
        M[:3, 3] = xyz
        a = j.find("axis")
        axis = np.array([float(v) for v in (a.get("xyz") if a is not None else "1 0 0").split()])
        out.append({"name": j.get("name"), "type": j.get("type"), "parent": j.find("parent").get("link"),
                    "child": j.find("child").get("link"), "M": M, "axis": axis / np.linalg.norm(axis)})
    return out


def _stamp(t_s: float) -> dict[str, int]:
    ns = round(t_s * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _transform(parent: str, child: str, M: np.ndarray, t_s: float) -> dict[str, Any]:
    q = pin.Quaternion(M[:3, :3])
    return {"header": {"stamp": _stamp(t_s), "frame_id": parent}, "child_frame_id": child,
            "transform": {"translation": dict(zip("xyz", map(float, M[:3, 3]))),
                          "rotation": {"x": q.x, "y": q.y, "z": q.z, "w": q.w}}}


def _marker(frame: str, ns: str, i: int, kind: str, rgba: tuple[float, ...], pose: Any = None,
            scale: tuple[float, float, float] = (1.0, 1.0, 1.0), points: Any = ()) -> dict[str, Any]:
    position, quat = (np.zeros(3), pin.Quaternion(np.eye(3))) if pose is None else pose
    return {"header": {"stamp": _stamp(0.0), "frame_id": frame}, "ns": ns, "id": i, "type": MARKER[kind],
            "action": 0, "pose": {"position": dict(zip("xyz", map(float, position))),
                                  "orientation": {"x": quat.x, "y": quat.y, "z": quat.z, "w": quat.w}},
            "scale": dict(zip("xyz", map(float, scale))), "color": dict(zip("rgba", map(float, rgba))),
            "lifetime": {"sec": 0, "nanosec": 0}, "frame_locked": frame != "",
            "points": [dict(zip("xyz", map(float, p))) for p in points], "colors": [], "texture_resource": "",
            "texture": {"header": {"stamp": _stamp(0.0), "frame_id": ""}, "format": "", "data": b""},
            "uv_coordinates": [], "text": "", "mesh_resource": "", "mesh_file": {"filename": "", "data": b""},
            "mesh_use_embedded_materials": False}


def _facing(centre: Any, normal: Any) -> tuple[np.ndarray, Any]:
    """A pose at `centre` whose z axis is `normal` (discs and slabs lie in the plane)."""
    return np.asarray(centre, dtype=float), pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]),
                                                                           np.asarray(normal, dtype=float))


def scene_markers(scene: dict[str, Any], root: str, planned: np.ndarray, achieved: np.ndarray) -> dict[str, Any]:
    """The MarkerArray: trocar, body wall, tissue, entry/exit points, needle (in jaw_tip), tip paths."""
    w, tis = scene["wall"], scene["tissue"]
    dot = max(4e-4, 0.12 * scene["needle_radius"])
    markers = [
        _marker(root, "trocar", 0, "sphere", (0.7, 0.1, 0.1, 1.0), _facing(scene["trocar"], w["normal"]),
                (0.006, 0.006, 0.006)),
        _marker(root, "body_wall", 0, "cylinder", (0.82, 0.25, 0.25, 0.15), _facing(w["centre"], w["normal"]),
                (2 * w["radius"], 2 * w["radius"], 5e-4)),
        _marker(root, "tissue", 0, "cube", (0.91, 0.63, 0.63, 0.6), _facing(tis["centre"], tis["normal"]),
                (2 * tis["half"], 2 * tis["half"], 1e-3)),
        _marker(root, "entry", 0, "sphere_list", (0.17, 0.63, 0.17, 1.0), scale=(dot, dot, dot),
                points=scene["entries"]),
        _marker(root, "exit", 0, "sphere_list", (0.58, 0.40, 0.74, 1.0), scale=(dot, dot, dot),
                points=scene["exits"]),
        _marker("jaw_tip", "needle", 0, "line_strip", (0.2, 0.2, 0.2, 1.0), scale=(2e-4, 0, 0),
                points=scene["needle_in_jaw"]),
        _marker(root, "planned_tip_path", 0, "line_strip", (0.95, 0.56, 0.17, 1.0), scale=(2e-4, 0, 0),
                points=planned),
    ]
    if len(achieved):
        markers.append(_marker(root, "achieved_tip_path", 0, "line_strip", (0.12, 0.23, 0.45, 1.0),
                               scale=(2e-4, 0, 0), points=achieved))
    return {"markers": markers}


def write_mcap(log: Log, robot: Any, scene: dict[str, Any], planned: np.ndarray, achieved: np.ndarray,
               path: Path) -> Counter:
    """Write replay.mcap (through a temporary file, then renamed); returns the message count per topic."""
    Writer = writer_class()
    joints = urdf_joints(robot.urdf_text)
    moving = [j for j in joints if j["type"] in ("revolute", "continuous")]
    model = robot.model
    names = [model.names[j] for j in range(1, model.njoints)]  # q1..q8 in Pinocchio's (the CSV's) order
    col = {n: model.joints[model.getJointId(n)].idx_q for n in names}
    children = {j["child"] for j in joints}
    root = next(j["parent"] for j in joints if j["parent"] not in children)
    counts: Counter = Counter()
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as fh:
        w = Writer(fh)
        schema = {n: w.register_msgdef(n, msgdef(n)) for n in (
            "sensor_msgs/JointState", "tf2_msgs/TFMessage", "std_msgs/String", "std_msgs/Float64",
            "visualization_msgs/MarkerArray", "geometry_msgs/WrenchStamped")}

        def put(topic: str, kind: str, msg: dict[str, Any], t_s: float) -> None:
            ns = round(t_s * 1e9)
            w.write_message(topic, schema[kind], msg, log_time=ns, publish_time=ns, sequence=counts[topic])
            counts[topic] += 1

        put("/robot_description", "std_msgs/String", {"data": robot.urdf_text}, 0.0)
        put("/tf_static", "tf2_msgs/TFMessage", {"transforms": [_transform(j["parent"], j["child"], j["M"], 0.0)
                                                               for j in joints if j["type"] == "fixed"]}, 0.0)
        put("/suture/markers", "visualization_msgs/MarkerArray", scene_markers(scene, root, planned, achieved), 0.0)
        t = log.t_s - log.t_s[0]
        next_tf, phase = -1.0, None
        for k in range(len(t)):
            tk = float(t[k])
            put("/joint_states", "sensor_msgs/JointState",
                {"header": {"stamp": _stamp(tk), "frame_id": ""}, "name": names,
                 "position": [float(log.q[k, i]) for i in range(len(names))], "velocity": [], "effort": []}, tk)
            if tk >= next_tf or k == len(t) - 1:
                tfs = []
                for j in moving:
                    R = np.eye(4)
                    R[:3, :3] = pin.AngleAxis(float(log.q[k, col[j["name"]]]), j["axis"]).matrix()
                    tfs.append(_transform(j["parent"], j["child"], j["M"] @ R, tk))
                put("/tf", "tf2_msgs/TFMessage", {"transforms": tfs}, tk)
                next_tf = tk + 1.0 / TF_RATE_HZ - 1e-9
            if log.phase[k] != phase:
                phase = log.phase[k]
                put("/suture/phase", "std_msgs/String", {"data": phase}, tk)
            put("/suture/tip_error_m", "std_msgs/Float64", {"data": float(log.tip_error_m[k])}, tk)
            put("/suture/rcm_error_m", "std_msgs/Float64", {"data": float(log.rcm_error_m[k])}, tk)
            if log.needle_wrench is not None:  # force in the base frame; sim.csv keeps only |torque|: 0 here
                f = log.needle_wrench[k]
                put("/suture/needle_wrench", "geometry_msgs/WrenchStamped",
                    {"header": {"stamp": _stamp(tk), "frame_id": root},
                     "wrench": {"force": dict(zip("xyz", map(float, f))), "torque": {"x": 0.0, "y": 0.0, "z": 0.0}}},
                    tk)
        w.finish()
    tmp.replace(path)
    return counts
