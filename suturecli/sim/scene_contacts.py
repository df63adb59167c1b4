"""Contacts between the simulated robot and the task's scene (table, patient, obstacles), from PyBullet.

The scene bodies join the PyBullet world after the run, so they cannot push the robot (the plant's dynamics
are the model's); the simulated states are then replayed every CONTACT_EVERY_S and PyBullet's closest points
at distance <= 0 between each robot link and each scene body are its contacts. The same exemptions as the
plan's check (model/collision.py): the base on the table, and the instrument (shaft, wrist, jaw) in the
patient unless `environment.instrument_enters_patient` is false. Fixed links are folded into link_6 in the
plant, so a point of link_6 on the patient is the shaft's when it lies on the shaft (within SHAFT_BAND_M of
its axis, past the adapter).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.collision import BASE_LINK, INSTRUMENT_LINKS, PATIENT, TABLE
from ..model.kinematics import Kinematics
from ..planning.body import segment_distance
from ..spec.environment import obstacle_name
from ..spec.task import Task, patient_box
from .plant import PybulletPlant

CONTACT_EVERY_S = 0.005  # replay interval of the simulated motion [s]
TABLE_HALF_SIZE_M = 5.0  # the table top: a slab this wide each way (PyBullet's plane has no closest points)
SHAFT_RADIUS_M = 0.004
SHAFT_BAND_M = 0.001  # tolerance of the shaft-point test


def _quat_z_to(p: Any, axis: np.ndarray) -> list[float]:
    u = axis / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    c = np.cross(z, u)
    s = float(np.linalg.norm(c))
    if s < 1e-12:
        return [0.0, 0.0, 0.0, 1.0] if u[2] > 0 else [1.0, 0.0, 0.0, 0.0]
    return list(p.getQuaternionFromAxisAngle((c / s).tolist(), float(np.arctan2(s, u[2]))))


def add_scene_bodies(plant: PybulletPlant, task: Task) -> dict[int, str]:
    """The table, the patient and the obstacles as static PyBullet bodies; body id -> name."""
    p, cid = plant.p, plant.cid
    env = task.environment
    shapes: list[tuple[str, int, list[float], list[float]]] = []
    slab = p.createCollisionShape(p.GEOM_BOX, halfExtents=[TABLE_HALF_SIZE_M, TABLE_HALF_SIZE_M, 0.05],
                                  physicsClientId=cid)
    shapes.append((TABLE, slab, [0.0, 0.0, float(env.table_z_m) - 0.05], [0.0, 0.0, 0.0, 1.0]))
    box = patient_box(task)
    shapes.append((PATIENT, p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.5 * s for s in box.size_m],
                                                   physicsClientId=cid), list(box.center_m), [0.0, 0.0, 0.0, 1.0]))
    for i, ob in enumerate(env.obstacles):
        if ob.box is not None:
            sid = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.5 * s for s in ob.box.size_m], physicsClientId=cid)
            shapes.append((obstacle_name(ob, i), sid, list(ob.box.center_m), [0.0, 0.0, 0.0, 1.0]))
        else:
            c = ob.cylinder
            sid = p.createCollisionShape(p.GEOM_CYLINDER, radius=c.radius_m, height=c.length_m, physicsClientId=cid)
            shapes.append((obstacle_name(ob, i), sid, list(c.center_m), _quat_z_to(p, np.asarray(c.axis, float))))
    return {p.createMultiBody(0.0, sid, -1, pos, quat, physicsClientId=cid): name for name, sid, pos, quat in shapes}


def _link_names(plant: PybulletPlant) -> dict[int, str]:
    p, cid = plant.p, plant.cid
    names = {-1: BASE_LINK}
    for j in range(p.getNumJoints(plant.body, physicsClientId=cid)):
        names[j] = p.getJointInfo(plant.body, j, physicsClientId=cid)[12].decode()
    return names


def scene_contacts(plant: PybulletPlant, kin: Kinematics, task: Task, t: np.ndarray, q: np.ndarray
                   ) -> list[dict[str, Any]]:
    """Every (link, scene body) pair that touched during the simulated motion: first and last time, the
    deepest penetration and where (PyBullet's contact points, replayed every CONTACT_EVERY_S)."""
    bodies = add_scene_bodies(plant, task)
    links = _link_names(plant)
    p, cid = plant.p, plant.cid
    exempt_instrument = task.environment.instrument_enters_patient
    found: dict[tuple[str, str], dict[str, Any]] = {}
    stride = max(1, round(CONTACT_EVERY_S / max(float(np.median(np.diff(t))) if len(t) > 1 else 1.0, 1e-9)))
    rows = [i for i in range(0, len(t), stride) if np.isfinite(q[i]).all()]
    for i in rows:
        plant.reset(q[i])
        shaft = None
        for body, name in bodies.items():
            for c in p.getClosestPoints(plant.body, body, 0.0, physicsClientId=cid):
                link, point, depth = links.get(c[3], str(c[3])), np.array(c[5]), float(c[8])
                if (link == BASE_LINK and name == TABLE) or depth > 0.0:
                    continue
                if name == PATIENT and exempt_instrument:
                    if link in INSTRUMENT_LINKS:
                        continue
                    if shaft is None:
                        pose = kin.pose(q[i])
                        shaft = (pose.p_base_P, pose.p_base_tool)
                    if segment_distance(point, shaft[0][None], shaft[1][None])[0] <= SHAFT_RADIUS_M + SHAFT_BAND_M:
                        continue
                rec = found.setdefault((link, name), {"link": link, "body": name, "first_time_s": float(t[i]),
                                                      "depth_m": 0.0, "point_m": point.tolist()})
                rec["last_time_s"] = float(t[i])
                if -depth >= rec["depth_m"]:
                    rec["depth_m"], rec["point_m"] = -depth, point.tolist()
    return sorted(found.values(), key=lambda r: r["first_time_s"])
