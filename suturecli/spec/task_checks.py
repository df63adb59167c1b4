"""Physical checks of a task that pydantic cannot express, each naming the key the user got wrong.

They run in stages and stop after the first stage with problems, so one slip (a point in millimetres, a
flipped normal) is reported as itself, not as the chain of geometric contradictions it causes:

1. units: points tens of metres from the robot (millimetres read as metres), needle angles of a few
   "degrees" (radians), zero normals;
2. how the set keys relate: the trocar on the tissue's side, the grasp on the needle;
3. every throw: entry and exit on the surface, the chord against the needle (eq. 24-26 need 0 < p < 2r)
   and `acceptance.min_chord_m`, the grasp behind the bite;
4. the body: the tissue and every throw below the wall, within `body.radius_m`;
5. the environment: the table below the tissue, the throws inside the patient, no obstacle on the trocar
   or a throw.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .environment import obstacle_name
from .task import Task, body_normal, patient_box, surface_point, unit_normal

SURFACE_TOLERANCE_M = 1e-6
FAR_M = 10.0  # no point of a task is this far from the robot's base: such numbers are millimetres


def _mm(x: float) -> str:
    return f"{x * 1e3:.3f} mm"


def _vec(v: object) -> str:
    return "[" + ", ".join(f"{float(x) + 0.0:g}" for x in v) + "]"  # type: ignore[union-attr]  (+ 0.0: no "-0")


def _set(section: object, key: str) -> bool:
    return key in getattr(section, "model_fields_set", set())


def _points(task: Task) -> list[tuple[str, tuple[float, float, float]]]:
    pts = [("trocar", task.trocar)]
    if task.tissue.point is not None:
        pts.append(("tissue.point", task.tissue.point))
    for i, st in enumerate(task.stitches):
        pts += [(f"stitches[{i}].entry", st.entry), (f"stitches[{i}].exit", st.exit)]
    return pts


def check_units(task: Task) -> list[str]:
    """Stage 1: numbers whose size gives away the wrong unit, and zero normals."""
    out = []
    for key, p in _points(task):
        d = float(np.linalg.norm(p))
        if d > FAR_M:
            out.append(f"{key}: {_vec(p)} read in metres is {d:.0f} m from the robot's base; millimetres? "
                       f"{_vec(np.asarray(p) / 1000.0)} m")
    needle = task.needle
    for key in ("arc_deg", "grasp_deg"):
        v = getattr(needle, key)
        if _set(needle, key) and v <= 2.0 * math.pi:
            out.append(f"needle.{key}: {v:g} read in degrees is a sliver of a needle; radians? {v:g} rad = "
                       f"{math.degrees(v):.0f} deg")
    if np.linalg.norm(task.tissue.normal) < 1e-9:
        out.append("tissue.normal: must be a non-zero vector")
    if task.body.normal is not None and np.linalg.norm(task.body.normal) < 1e-9:
        out.append("body.normal: must be a non-zero vector")
    return out


def check_relations(task: Task) -> list[str]:
    """Stage 2: the trocar on the side the tissue normal points to; the grasp on the needle's arc."""
    out = []
    t = unit_normal(task)
    height = float(t @ (np.asarray(task.trocar) - surface_point(task)))
    if height <= 0.0:
        if _set(task.tissue, "normal") and t[2] < 0.0:
            out.append(f"tissue.normal: {_vec(task.tissue.normal)} points away from the trocar (the trocar is "
                       f"{_mm(-height)} on its far side); the normal points out of the tissue towards the "
                       f"instrument: {_vec(-np.asarray(task.tissue.normal))}?")
        else:
            out.append(f"trocar: {_mm(-height)} below the tissue surface; it must be above it")
    n = task.needle
    if n.grasp_deg >= n.arc_deg:
        if _set(n, "arc_deg") and not _set(n, "grasp_deg"):
            out.append(f"needle.arc_deg: a {n.arc_deg:g} deg needle is shorter than the grasp angle needle.grasp_deg "
                       f"(default {n.grasp_deg:g} deg, behind the tip); lengthen the arc or set grasp_deg")
        else:
            arc = f"{n.arc_deg:g} deg" + ("" if _set(n, "arc_deg") else " (default)")
            out.append(f"needle.grasp_deg: {n.grasp_deg:g} deg is not on a {arc} needle")
    return out


def check_throws(task: Task) -> list[str]:
    """Stage 3: each throw's points on the surface, its chord against the needle, the grasp behind the bite."""
    out = []
    t = unit_normal(task)
    origin = surface_point(task)
    n = task.needle
    r = n.radius
    for i, st in enumerate(task.stitches):
        f, g = np.asarray(st.entry), np.asarray(st.exit)
        off_surface = False
        for key, point in (("entry", f), ("exit", g)):
            off = float(t @ (point - origin))
            if abs(off) > SURFACE_TOLERANCE_M:
                off_surface = True
                out.append(f"stitches[{i}].{key}: {_mm(off)} off the tissue surface "
                           f"(plane through tissue.point with normal tissue.normal)")
        if off_surface:
            continue
        p = float(np.linalg.norm(f - g))
        if p < 1e-6:
            out.append(f"stitches[{i}]: entry and exit are the same point")
            continue
        if p >= 2.0 * r:
            out.append(f"stitches[{i}]: chord |entry - exit| = {_mm(p)} must be less than the needle diameter "
                       f"2 * needle.radius = {_mm(2 * r)}")
            continue
        if p < task.acceptance.min_chord_m:
            bite = r - math.sqrt(r * r - p * p / 4.0)
            out.append(f"stitches[{i}]: chord |entry - exit| = {_mm(p)} is shorter than acceptance.min_chord_m "
                       f"= {_mm(task.acceptance.min_chord_m)} (a {bite * 1e6:.1f} um bite holds no tissue); "
                       f"move entry and exit apart")
            continue
        needed = math.degrees(2.0 * math.asin(p / (2.0 * r))) + n.overshoot_deg
        if n.grasp_deg <= needed:
            out.append(_grasp_problem(task, i, needed))
    return out


def _grasp_problem(task: Task, i: int, needed: float) -> str:
    n = task.needle
    if not _set(n, "grasp_deg") and _set(n, "overshoot_deg"):
        return (f"needle.overshoot_deg: {n.overshoot_deg:g} deg past the exit of stitches[{i}] would pull the jaws "
                f"into the tissue: the bite arc plus overshoot, {needed:.1f} deg, must stay below needle.grasp_deg "
                f"(default {n.grasp_deg:g} deg)")
    default = "" if _set(n, "grasp_deg") else " (default)"
    return (f"needle.grasp_deg: {n.grasp_deg:g} deg{default} would pull the jaws into the tissue on "
            f"stitches[{i}]; it must exceed the bite arc plus overshoot, {needed:.1f} deg")


def check_body(task: Task) -> list[str]:
    """Stage 4: the tissue and every stitch (entry, exit, deepest bite point) inside the body."""
    n_b = body_normal(task)
    trocar = np.asarray(task.trocar, dtype=float)
    t = unit_normal(task)
    r = task.needle.radius
    points = [("tissue.point", surface_point(task))]
    for i, st in enumerate(task.stitches):
        f, g = np.asarray(st.entry), np.asarray(st.exit)
        h = math.sqrt(max(r * r - 0.25 * float((f - g) @ (f - g)), 0.0))
        points += [(f"stitches[{i}].entry", f), (f"stitches[{i}].exit", g),
                   (f"stitches[{i}] (deepest bite point)", 0.5 * (f + g) + (h - r) * t)]
    out = []
    key = "body.normal" if task.body.normal is not None else "tissue.normal"
    for where, x in points:
        depth = -float(n_b @ (x - trocar))
        if depth <= 0.0:
            out.append(f"{where}: {_mm(-depth)} outside the body wall (the plane through the trocar with normal "
                       f"{key}); the tissue must lie below the wall")
            continue
        dist = float(np.linalg.norm(x - trocar + depth * n_b))  # along the wall
        if dist > task.body.radius_m:
            out.append(f"{where}: {_mm(dist)} from the trocar along the wall, beyond body.radius_m "
                       f"{_mm(task.body.radius_m)}; enlarge body.radius_m or move the trocar")
    return out


def _in_box(center: tuple[float, float, float], size: tuple[float, float, float], x: np.ndarray) -> bool:
    return bool(np.all(np.abs(x - np.asarray(center)) <= 0.5 * np.asarray(size)))


def _in_cylinder(c: object, x: np.ndarray) -> bool:
    u = np.asarray(c.axis, dtype=float)  # type: ignore[attr-defined]
    u = u / np.linalg.norm(u)
    rel = x - np.asarray(c.center_m)  # type: ignore[attr-defined]
    along = float(rel @ u)
    return abs(along) <= 0.5 * c.length_m and float(np.linalg.norm(rel - along * u)) <= c.radius_m  # type: ignore[attr-defined]


def check_environment(task: Task) -> list[str]:
    """Stage 5: the table below every throw, the throws inside the patient, no obstacle on the trocar or a throw."""
    env = task.environment
    out = []
    points = [(f"stitches[{i}].{k}", np.asarray(getattr(st, k), dtype=float))
              for i, st in enumerate(task.stitches) for k in ("entry", "exit")]
    low = min(points, key=lambda kp: kp[1][2])
    if env.table_z_m >= low[1][2]:
        out.append(f"environment.table_z_m: {env.table_z_m:g} m is not below the tissue ({low[0]} at z = "
                   f"{low[1][2]:g} m); the table top carries the patient")
    if env.patient is not None:
        box = patient_box(task)
        for key, x in points:
            if not _in_box(box.center_m, box.size_m, x):
                out.append(f"environment.patient.box: does not contain {key} {_vec(x)} (center_m {_vec(box.center_m)}, "
                           f"size_m {_vec(box.size_m)}); the tissue is inside the patient")
                break
    for i, ob in enumerate(env.obstacles):
        for key, x in [("the trocar", np.asarray(task.trocar, dtype=float)), *points]:
            inside = _in_box(ob.box.center_m, ob.box.size_m, x) if ob.box is not None else _in_cylinder(ob.cylinder, x)
            if inside:
                out.append(f"environment.obstacles[{i}] ({obstacle_name(ob, i)}): contains {key} {_vec(x)}; "
                           f"nothing can reach it there")
                break
    return out


STAGES: tuple[Callable[[Task], list[str]], ...] = (check_units, check_relations, check_throws, check_body,
                                                    check_environment)


def task_problems(task: Task) -> list[str]:
    """The problems of the first stage that has any (empty: the task is consistent)."""
    for stage in STAGES:
        problems = stage(task)
        if problems:
            return problems
    return []
