"""Pinocchio's rotations and spatial inertias give the numbers of the hand-written formulas they replaced
(sim.scene's URDF origins and fixed-link merge, calibration's skew matrix and rotation angle), on random inputs."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from suturecli.calibration.pivot import rotation_angle_deg
from suturecli.sim.scene import merge_fixed_links

RNG_SEED = 20261220
_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _old_rpy_matrix(r: float, p: float, w: float) -> np.ndarray:  # sim.scene._transform before
    cr, sr, cp, sp, cw, sw = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(w), math.sin(w)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cw, -sw, 0], [sw, cw, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _old_rpy(R: np.ndarray) -> tuple[float, float, float]:  # sim.scene._rpy before
    sp = -float(R[2, 0])
    if abs(sp) > 1.0 - 1e-12:
        return 0.0, math.copysign(math.pi / 2, sp), math.atan2(-float(R[0, 1]), float(R[1, 1]))
    return math.atan2(float(R[2, 1]), float(R[2, 2])), math.asin(sp), math.atan2(float(R[1, 0]), float(R[0, 0]))


def _random_rpy(rng: np.random.Generator) -> np.ndarray:
    return np.array([rng.uniform(-3.1, 3.1), rng.uniform(-1.55, 1.55), rng.uniform(-3.1, 3.1)])


def test_rpy_to_matrix_is_the_urdf_rotation() -> None:
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(1000):
        rpy = rng.uniform(-2 * math.pi, 2 * math.pi, 3)
        assert np.abs(pin.rpy.rpyToMatrix(*rpy) - _old_rpy_matrix(*rpy)).max() < 1e-15


def test_matrix_to_rpy_inverts_it_as_before() -> None:
    """The same angles away from pitch +-90 deg; at +-90 deg (roll and yaw share an axis) the same rotation."""
    rng = np.random.default_rng(RNG_SEED + 1)
    for _ in range(1000):
        R = _old_rpy_matrix(*_random_rpy(rng))
        assert np.abs(pin.rpy.matrixToRpy(R) - _old_rpy(R)).max() < 1e-12
    for pitch in (math.pi / 2, -math.pi / 2):
        for _ in range(50):
            R = _old_rpy_matrix(rng.uniform(-3.1, 3.1), pitch, rng.uniform(-3.1, 3.1))
            new, old = pin.rpy.matrixToRpy(R), _old_rpy(R)
            assert np.abs(pin.rpy.rpyToMatrix(new) - _old_rpy_matrix(*old)).max() < 1e-12


def _old_merge(m1, c1, I1, m2, c2, I2):  # sim.scene.merge_fixed_links before: parallel-axis sum about the COM
    m = m1 + m2
    c = (m1 * c1 + m2 * c2) / m
    I = I1 + I2
    for mi, ci in ((m1, c1), (m2, c2)):
        d = ci - c
        I = I + mi * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return m, c, I


def _random_inertia(rng: np.random.Generator) -> np.ndarray:
    A = rng.normal(size=(3, 3))
    return 1e-3 * (A @ A.T + 0.1 * np.eye(3))


def test_spatial_inertia_sum_is_the_parallel_axis_merge() -> None:
    """pin.SE3.act moves a body's inertia into the parent frame (R I R^T about the moved COM); pin.Inertia + is
    the old parallel-axis sum, to 1e-12 relative."""
    rng = np.random.default_rng(RNG_SEED + 2)
    for _ in range(500):
        m1, m2 = rng.uniform(0.01, 5.0, 2)
        c1, c2 = rng.normal(scale=0.2, size=(2, 3))
        I1, I2 = _random_inertia(rng), _random_inertia(rng)
        M = pin.SE3(pin.rpy.rpyToMatrix(*_random_rpy(rng)), rng.normal(scale=0.3, size=3))
        Y2 = M.act(pin.Inertia(m2, c2, I2))
        R = M.rotation
        assert np.abs(Y2.lever - (R @ c2 + M.translation)).max() < 1e-15
        assert np.abs(Y2.inertia - R @ I2 @ R.T).max() < 1e-12 * np.abs(I2).max()
        Y = pin.Inertia(m1, c1, I1) + Y2
        m, c, I = _old_merge(m1, c1, I1, m2, Y2.lever, R @ I2 @ R.T)
        assert abs(Y.mass - m) <= 1e-15 * m
        assert np.abs(Y.lever - c).max() < 1e-15
        assert np.abs(Y.inertia - I).max() < 1e-12 * np.abs(I).max()


def _xyz_rpy(v: np.ndarray) -> dict[str, str]:
    return {"xyz": " ".join(repr(float(x)) for x in v[:3]), "rpy": " ".join(repr(float(x)) for x in v[3:])}


def test_merged_link_keeps_mass_com_inertia_and_child_joint_placement() -> None:
    """merge_fixed_links on a two-link chain: the parent's inertial and the grandchild joint's origin are those of
    the old formulas (rotations compared as matrices: rpy at pitch +-90 deg is not unique)."""
    rng = np.random.default_rng(RNG_SEED + 3)
    for _ in range(30):
        root = ET.Element("robot", name="r")
        bodies = []
        for name in ("a", "b"):
            link = ET.SubElement(root, "link", name=name)
            el = ET.SubElement(link, "inertial")
            v = np.concatenate([rng.normal(scale=0.1, size=3), _random_rpy(rng)])
            ET.SubElement(el, "origin", **_xyz_rpy(v))
            m, I = float(rng.uniform(0.1, 3.0)), _random_inertia(rng)
            ET.SubElement(el, "mass", value=repr(m))
            ET.SubElement(el, "inertia", **{k: repr(float(I[i, j])) for k, (i, j) in
                                            zip(("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), _UPPER)})
            bodies.append((m, v, I))
        ET.SubElement(root, "link", name="c")
        fixed_v, child_v = (np.concatenate([rng.normal(scale=0.3, size=3), _random_rpy(rng)]) for _ in range(2))
        fixed = ET.SubElement(root, "joint", name="ab", type="fixed")
        ET.SubElement(fixed, "origin", **_xyz_rpy(fixed_v))
        ET.SubElement(fixed, "parent", link="a")
        ET.SubElement(fixed, "child", link="b")
        moving = ET.SubElement(root, "joint", name="bc", type="revolute")
        ET.SubElement(moving, "origin", **_xyz_rpy(child_v))
        ET.SubElement(moving, "parent", link="b")
        ET.SubElement(moving, "child", link="c")

        merge_fixed_links(root)

        def T(v: np.ndarray) -> np.ndarray:
            out = np.eye(4)
            out[:3, :3], out[:3, 3] = _old_rpy_matrix(*v[3:]), v[:3]
            return out

        T_ab = T(fixed_v)
        (m1, v1, I1), (m2, v2, I2) = bodies
        T1, T2 = T(v1), T_ab @ T(v2)
        m, c, I = _old_merge(m1, T1[:3, 3], T1[:3, :3] @ I1 @ T1[:3, :3].T, m2, T2[:3, 3], T2[:3, :3] @ I2 @ T2[:3, :3].T)
        el = root.find("link").find("inertial")
        assert abs(float(el.find("mass").get("value")) - m) <= 1e-15 * m
        assert np.abs(np.array([float(x) for x in el.find("origin").get("xyz").split()]) - c).max() < 1e-15
        got = {k: float(v) for k, v in el.find("inertia").attrib.items()}
        want = {"ixx": I[0, 0], "ixy": I[0, 1], "ixz": I[0, 2], "iyy": I[1, 1], "iyz": I[1, 2], "izz": I[2, 2]}
        assert max(abs(got[k] - want[k]) for k in want) < 1e-12 * np.abs(I).max()
        joint = root.find("joint")
        assert joint.get("name") == "bc" and joint.find("parent").get("link") == "a"
        o = joint.find("origin")
        got_T = T(np.array([float(x) for x in (o.get("xyz") + " " + o.get("rpy")).split()]))
        assert np.abs(got_T - T_ab @ T(child_v)).max() < 1e-14


def test_skew_is_the_cross_product_matrix() -> None:
    """calibration.synthetic's tip Jacobian J_v - [r]x J_w: pin.skew(r) is the matrix it built, bit for bit."""
    rng = np.random.default_rng(RNG_SEED + 4)
    for _ in range(1000):
        r = rng.normal(size=3)
        old = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        assert np.array_equal(pin.skew(r), old)
        v = rng.normal(size=3)
        assert np.abs(pin.skew(r) @ v - np.cross(r, v)).max() < 1e-15


def test_rotation_angle_is_the_norm_of_log3() -> None:
    """calibration.pivot: |log3(R_a^T R_b)| equals acos((trace - 1)/2) to 1e-12 deg over that formula's conditioning
    (d acos(c)/dc = -1/sin), equals the true angle to 1e-12 deg, and stays accurate at small angles, where acos loses
    half the digits."""
    rng = np.random.default_rng(RNG_SEED + 5)
    for _ in range(1000):
        R_a = pin.exp3(rng.normal(size=3))
        axis = rng.normal(size=3)
        angle = rng.uniform(0.05, 3.0)
        R_b = R_a @ pin.exp3(angle * axis / np.linalg.norm(axis))
        old = math.degrees(math.acos(max(-1.0, min(1.0, float((np.trace(R_a.T @ R_b) - 1.0) / 2.0)))))
        assert abs(rotation_angle_deg(R_a, R_b) - old) < 1e-12 / math.sin(angle)
        assert abs(rotation_angle_deg(R_a, R_b) - math.degrees(angle)) < 1e-12
    tiny = pin.exp3(np.array([1e-9, 0.0, 0.0]))
    assert abs(rotation_angle_deg(np.eye(3), tiny) - math.degrees(1e-9)) < 1e-20


def test_sweep_tilt_and_stitch_rotation_are_the_old_matrices() -> None:
    """batch.sweep: Ry(tilt_y) Rx(tilt_x) is rpyToMatrix(tilt_x, tilt_y, 0); the Rodrigues rotation about the unit
    normal is exp3(angle n); the swept tissue matches the old formulas."""
    from suturecli.batch.sweep import apply_values
    from suturecli.spec.resources import default_task_path
    from suturecli.spec.task_file import load_task

    rng = np.random.default_rng(RNG_SEED + 6)
    for _ in range(500):
        tx, ty, rot = rng.uniform(-45.0, 45.0, 3) * 4.0
        cx, sx, cy, sy = np.cos(np.radians(tx)), np.sin(np.radians(tx)), np.cos(np.radians(ty)), np.sin(np.radians(ty))
        Rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
        Ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
        assert np.abs(pin.rpy.rpyToMatrix(math.radians(tx), math.radians(ty), 0.0) - Ry @ Rx).max() < 1e-15
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        k, a = pin.skew(n), np.radians(rot)
        rodrigues = np.eye(3) + np.sin(a) * k + (1.0 - np.cos(a)) * (k @ k)
        assert np.abs(pin.exp3(math.radians(rot) * n) - rodrigues).max() < 1e-15
    task = load_task(default_task_path()).task
    out = apply_values(task.model_dump(mode="json"), task, {"tissue_tilt_x_deg": 20.0, "tissue_tilt_y_deg": -10.0,
                                                            "stitch_rotation_deg": 30.0})
    n0 = np.asarray(task.tissue.normal, dtype=float)
    n0 /= np.linalg.norm(n0)
    R = _old_rpy_matrix(math.radians(20.0), math.radians(-10.0), 0.0)
    assert np.abs(np.array(out["tissue"]["normal"]) - R @ n0).max() < 1e-15
