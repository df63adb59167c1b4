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
TABLE_NORMAL = np.array([0.0, 0.0, 1.0])  # the table is the half-space z <= table_z_m of the base frame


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
        (TABLE, coal.Halfspace(TABLE_NORMAL, float(env.table_z_m)), pin.SE3.Identity())]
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


def _joint_axes(model: pin.Model) -> list[np.ndarray | None]:
    """Each joint's rotation axis in its own frame ([0]: the universe, None), from the joint's motion subspace
    (the local Jacobian column at the neutral pose); None for a joint that is not a revolute about its origin."""
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    axes: list[np.ndarray | None] = [None]
    for j in range(1, model.njoints):
        col = pin.getJointJacobian(model, data, j, pin.LOCAL)[:, model.idx_vs[j]]
        w = np.array(col[3:])
        revolute = model.nvs[j] == 1 and np.linalg.norm(col[:3]) < 1e-12 and abs(np.linalg.norm(w) - 1.0) < 1e-9
        axes.append(w if revolute else None)
    return axes


def _chain_offsets(model: pin.Model, axes: list[np.ndarray | None]) -> tuple[np.ndarray, np.ndarray]:
    """(first, along), indexed by joint: first[j] = dist(t_(j+1), axis_j), joint j+1's origin from joint j's
    axis (|t_(j+1)| for a joint that is not a revolute), and along[l] = sum_(m<=l) |t_m|, t_m being joint m's
    origin in joint m-1's frame (a serial chain, as the levers of eq. C1 assume)."""
    t = [np.asarray(p.translation) for p in model.jointPlacements]
    first = np.zeros(model.njoints)
    for j in range(1, model.njoints - 1):
        u = axes[j]
        first[j] = float(_from_axis(t[j + 1][None, :], u)[0]) if u is not None else float(np.linalg.norm(t[j + 1]))
    return first, np.cumsum([float(np.linalg.norm(x)) for x in t])


def _from_axis(points: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(M,) distances of points (M, 3) from the line through the origin along the unit vector u."""
    return np.linalg.norm(points - np.outer(points @ u, u), axis=1)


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
        self._axes = _joint_axes(model)
        self._chain = _chain_offsets(model, self._axes)
        self.levers = self._levers(pair_ids)

    def _levers(self, pair_ids: list[tuple[int, int]]) -> np.ndarray:
        """(pairs, nv) R: how fast each pair's distance can change, |d'| <= sum_j R_kj |qd_j| (eq. C1) [m].

        A point of a shape on joint J moves at most sum_{j<=J} r_j |qd_j|, r_j bounding its distance from
        joint j's axis (_shape_levers). A link and the scene: all joints up to the link's. Two links on joints
        A < B: their distance does not change when joints 1..A move (both move rigidly), so only joints A+1..B
        count, with the levers of the shape on B. A link and the table: a first joint turning about the
        table's normal moves no point's height above it, so it does not count.
        """
        levers: dict[int, np.ndarray] = {}  # of each robot shape, once
        u1 = self._axes[1]
        upright = u1 is not None and bool(
            np.linalg.norm(np.cross(self.model.jointPlacements[1].rotation @ u1, TABLE_NORMAL)) < 1e-12)

        def of(g: int) -> np.ndarray:
            return levers[g] if g in levers else levers.setdefault(g, self._shape_levers(g))

        rows = []
        for (i, j), pair in zip(pair_ids, self.pairs):
            if pair.self_pair:
                gi, gj = sorted((i, j), key=lambda g: self.geom.geometryObjects[g].parentJoint)
                r = of(gj).copy()
                r[:self.geom.geometryObjects[gi].parentJoint] = 0.0
            else:
                r = of(i).copy()
                if upright and pair.b == TABLE:
                    r[0] = 0.0
            rows.append(r)
        return np.array(rows)

    def _shape_levers(self, g: int) -> np.ndarray:
        """(nv,) r_j: a bound on the distance of every point of shape g (on joint J) from joint j's axis [m].

        The shape lies in its local bounding box; a distance from a point or a line is convex, so its largest
        over the box is at a corner. j = J: the corners' distance from J's axis, exactly. j < J: joint j+1's
        origin is fixed in joint j's frame (t_(j+1)), the rest of the chain turns freely, so by the triangle
        inequality r_j = dist(t_(j+1), axis_j) + sum_(l=j+2..J) |t_l| + (the corners' largest distance from
        J's origin). A joint that is not a revolute about its frame's origin counts |t_(j+1)| instead.
        """
        obj = self.geom.geometryObjects[g]
        obj.geometry.computeLocalAABB()
        box = obj.geometry.aabb_local
        lo, hi = np.asarray(box.min_), np.asarray(box.max_)
        corners = np.array([[(lo, hi)[(c >> a) & 1][a] for a in range(3)] for c in range(8)])
        corners = corners @ obj.placement.rotation.T + obj.placement.translation  # in joint J's frame
        reach = float(np.linalg.norm(corners, axis=1).max())
        J = obj.parentJoint
        first, along = self._chain
        r = np.zeros(self.model.nv)
        if J >= 1:
            j = np.arange(1, J)
            r[:J - 1] = first[j] + (along[J] - along[j + 1]) + reach
            u = self._axes[J]
            r[J - 1] = _from_axis(corners, u).max() if u is not None else reach
        return r

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Signed distance of every checked pair at joints q (8,) [m] (coal; negative: overlapping)."""
        pin.computeDistances(self.model, self.data, self.geom, self.geom_data, np.asarray(q, dtype=float))
        return np.array([r.min_distance for r in self.geom_data.distanceResults])

    def pair_distances(self, q: np.ndarray, pairs: list[int]) -> list[float]:
        """Signed distances of the pairs `pairs` alone at joints q [m]: one placement update (forward kinematics
        and the shapes' placements), then coal on each of those pairs only."""
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.geom_data, np.asarray(q, dtype=float))
        return [pin.computeDistance(self.geom, self.geom_data, k).min_distance for k in pairs]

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
