"""The collision model: the URDF's collision shapes and the task's scene, in Pinocchio's GeometryModel (coal).

Robot shapes come from the URDF's <collision> elements (robots/README.md "Collision geometry"), the link
pairs allowed to touch from the robot's SRDF. The scene is the task's `environment`: the table (a half-space
z <= table_z_m), the patient (a box) and the obstacles (boxes, cylinders). Pairs checked:

- every robot shape against every other one on another joint, except the pairs allowed to touch (required
  distance > 0: "out of itself");
- every robot shape against every scene object, at least `environment.clearance_m` away, except the base
  (link_0) against the table it stands on, and the instrument (shaft, wrist, jaw) against the patient: the
  instrument enters the patient through the trocar only, which the body rule checks (planning/body.py).

Distances are coal's (GJK/EPA, signed: negative when shapes overlap), never sampled points.
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ..errors import TaskError
from ..spec.environment import obstacle_name
from ..spec.task import Task, patient_box
from .robot import Robot

BASE_LINK = "link_0"
INSTRUMENT_LINKS = ("instrument_base", "wrist_pitch_link", "jaw_link")
TABLE, PATIENT = "table", "patient"


@dataclass(frozen=True)
class Pair:
    """One checked pair: the two bodies' names, the distance it must keep [m], and whether both move."""

    a: str
    b: str
    required_m: float
    self_pair: bool


def _box_placement(center: tuple[float, float, float]) -> pin.SE3:
    return pin.SE3(np.eye(3), np.asarray(center, dtype=float))


def _z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation taking z to the unit vector `axis` (coal's cylinders lie along their local z)."""
    u = axis / np.linalg.norm(axis)
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), u).matrix()


def scene_objects(task: Task) -> list[tuple[str, coal.CollisionGeometry, pin.SE3]]:
    """The task's table, patient and obstacles as (name, coal shape, placement in the base frame)."""
    env = task.environment
    out: list[tuple[str, coal.CollisionGeometry, pin.SE3]] = [
        (TABLE, coal.Halfspace(np.array([0.0, 0.0, 1.0]), float(env.table_z_m)), pin.SE3.Identity())]
    box = patient_box(task)
    out.append((PATIENT, coal.Box(*box.size_m), _box_placement(box.center_m)))
    for i, ob in enumerate(env.obstacles):
        name = obstacle_name(ob, i)
        if ob.box is not None:
            out.append((name, coal.Box(*ob.box.size_m), _box_placement(ob.box.center_m)))
        else:
            c = ob.cylinder
            out.append((name, coal.Cylinder(c.radius_m, c.length_m),
                        pin.SE3(_z_to(np.asarray(c.axis, dtype=float)), np.asarray(c.center_m, dtype=float))))
    return out


def _link_of(robot: Robot, geom: pin.GeometryObject) -> str:
    return robot.model.frames[geom.parentFrame].name


def _disabled_pairs(robot: Robot) -> set[frozenset[str]]:
    """Link pairs allowed to touch: the URDF's MoveIt-style <disable_collisions link1=.. link2=../> elements."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(robot.urdf_text)
    return {frozenset((d.get("link1", ""), d.get("link2", ""))) for d in root.iter("disable_collisions")}


class CollisionModel:
    """A robot's collision shapes with one task's scene: pin.GeometryModel, its data and the checked pairs.

    With `environment.instrument_enters_patient` false (an air run) the instrument keeps out of the patient too.
    """

    def __init__(self, robot: Robot, task: Task) -> None:
        instrument_in_patient = task.environment.instrument_enters_patient
        model = robot.model
        geom = pin.buildGeomFromUrdfString(model, robot.urdf_text, pin.GeometryType.COLLISION)
        robot_ids = list(range(geom.ngeoms))
        if not robot_ids:
            raise TaskError(f"{robot.yaml_path}: the URDF has no <collision> shapes to check")
        names = {i: _link_of(robot, geom.geometryObjects[i]) for i in robot_ids}
        scene_ids = {}
        for name, shape, placement in scene_objects(task):
            scene_ids[name] = geom.addGeometryObject(pin.GeometryObject(name, 0, 0, placement, shape))
            names[scene_ids[name]] = name
        disabled = _disabled_pairs(robot)
        clearance = float(task.environment.clearance_m)
        self.pairs: list[Pair] = []
        pair_ids: list[tuple[int, int]] = []
        for i in robot_ids:
            for j in robot_ids[i + 1:]:
                gi, gj = geom.geometryObjects[i], geom.geometryObjects[j]
                if gi.parentJoint == gj.parentJoint or frozenset((names[i], names[j])) in disabled:
                    continue
                geom.addCollisionPair(pin.CollisionPair(i, j))
                self.pairs.append(Pair(names[i], names[j], 0.0, True))
                pair_ids.append((i, j))
        for i in robot_ids:
            for name, k in scene_ids.items():
                if (names[i] == BASE_LINK and name == TABLE) or (
                        instrument_in_patient and names[i] in INSTRUMENT_LINKS and name == PATIENT):
                    continue
                geom.addCollisionPair(pin.CollisionPair(i, k))
                self.pairs.append(Pair(names[i], name, clearance, False))
                pair_ids.append((i, k))
        self.robot = robot
        self.model = model
        self.data = model.createData()
        self.geom = geom
        self.geom_data = pin.GeometryData(geom)
        self.required = np.array([p.required_m for p in self.pairs])
        self.is_self = np.array([p.self_pair for p in self.pairs])
        self.levers = self._levers(pair_ids)

    def _levers(self, pair_ids: list[tuple[int, int]]) -> np.ndarray:
        """(pairs, nv) R: how fast each pair's distance can change, |d'| <= sum_j R_kj |qd_j| (eq. C1) [m].

        A point of a shape on joint J moves at most sum_{j<=J} r_j |qd_j|, r_j bounding its distance from
        joint j's axis (the joint offsets from j down to J plus the shape's reach from J). A link and the scene:
        all joints up to the link's. Two links on joints A < B: their distance does not change when joints
        1..A move (both move rigidly), so only joints A+1..B count, with the levers of the shape on B.
        """
        offsets = [float(np.linalg.norm(p.translation)) for p in self.model.jointPlacements]  # [0] = universe

        def lever(g: int) -> np.ndarray:
            obj = self.geom.geometryObjects[g]
            obj.geometry.computeLocalAABB()
            aabb = obj.geometry.aabb_local
            corner = np.maximum(np.abs(aabb.min_), np.abs(aabb.max_))
            reach = float(np.linalg.norm(obj.placement.translation)) + float(np.linalg.norm(corner))
            J = obj.parentJoint
            return np.array([sum(offsets[j + 1:J + 1]) + reach if 1 <= j <= J else 0.0
                             for j in range(1, self.model.nv + 1)])

        rows = []
        for (i, j), pair in zip(pair_ids, self.pairs):
            if pair.self_pair:
                gi, gj = sorted((i, j), key=lambda g: self.geom.geometryObjects[g].parentJoint)
                r = lever(gj)
                r[:self.geom.geometryObjects[gi].parentJoint] = 0.0
            else:
                r = lever(i)
            rows.append(r)
        return np.array(rows)

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Signed distance of every checked pair at joints q (8,) [m] (coal; negative: overlapping)."""
        pin.computeDistances(self.model, self.data, self.geom, self.geom_data, np.asarray(q, dtype=float))
        return np.array([r.min_distance for r in self.geom_data.distanceResults])

    def pair_distance(self, q: np.ndarray, k: int) -> float:
        """Signed distance of pair k alone at joints q [m]."""
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.geom_data, np.asarray(q, dtype=float))
        pin.computeDistance(self.geom, self.geom_data, k)
        return float(self.geom_data.distanceResults[k].min_distance)

    def nearest_points(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The two nearest points of pair k at the last `distances` call (base frame) [m]."""
        r = self.geom_data.distanceResults[k]
        return np.array(r.getNearestPoint1()), np.array(r.getNearestPoint2())

    def describe(self, k: int) -> str:
        p = self.pairs[k]
        return f"{p.a} and {p.b}"
