"""Synthetic calibration data from the robot model: what a surgeon-engineer would record by hand.

Used by the tests and by the figures in the docs (`python -m suturecli.calibration.synthetic --help`).
Trocar poses put the shaft through a known point; pivot poses keep the jaw tip of a robot with a known
tip offset on a known point. Joint noise is Gaussian, added to all eight recorded joints.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InfeasibleError
from ..model.geometry import plane_basis
from ..model.kinematics import ARM_DOF, Kinematics
from ..model.robot import load_robot_config
from ..planning.start import flange_ik, start_candidates
from ..spec.resources import DEFAULT_ROBOT

IK_ITERS = 100


def cone_directions(axis: np.ndarray, cone_deg: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """n unit directions spread uniformly (by area) over a cone of half-angle cone_deg about axis.

    Sorted by azimuth, so consecutive poses are near each other (as when the shaft is swept by hand).
    """
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    e1, e2 = plane_basis(axis)
    cos_max = math.cos(math.radians(cone_deg))
    cos_t = rng.uniform(cos_max, 1.0, n)  # uniform in cos(theta) = uniform by area on the cap
    sin_t = np.sqrt(1.0 - cos_t**2)
    phi = np.sort(rng.uniform(0.0, 2.0 * math.pi, n))
    return cos_t[:, None] * axis + sin_t[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)


def _inside(kin: Kinematics, q: np.ndarray) -> bool:
    lim = kin.robot.limits
    return bool(np.all(q >= lim.lower) and np.all(q <= lim.upper))


def _wrap_arm(q: np.ndarray) -> np.ndarray:
    q = q.copy()
    q[:ARM_DOF] = (q[:ARM_DOF] + math.pi) % (2 * math.pi) - math.pi
    return q


def trocar_joint_sets(
    kin: Kinematics,
    trocar: np.ndarray,
    axis: np.ndarray,
    n: int,
    cone_deg: float,
    rng: np.random.Generator,
    depth_m: tuple[float, float] = (0.06, 0.12),
) -> np.ndarray:
    """(n, 8) noise-free joint sets whose shaft passes through `trocar`, directions in a cone of
    half-angle cone_deg about axis.

    P_tool lies depth_m past the trocar along the shaft; q6..q8 are random (they do not move the shaft
    line). Each pose is solved by flange IK seeded from the previous one, like an arm guided by hand.
    """
    trocar = np.asarray(trocar, dtype=float)
    length = kin.robot.adapter_length_m + kin.robot.shaft_length_m
    dirs = cone_directions(axis, cone_deg, n, rng)
    depths = rng.uniform(depth_m[0], depth_m[1], n)
    first = start_candidates(kin, trocar + depths[0] * dirs[0], trocar, max_candidates=1)
    if not first:
        raise InfeasibleError(f"no arm configuration puts the shaft through {trocar.tolist()} m", "reach")
    seed = first[0]
    out = []
    for u, depth in zip(dirs, depths):
        q = flange_ik(kin, seed, trocar + (depth - length) * u, u, iters=IK_ITERS)
        if q is None or not _inside(kin, _wrap_arm(q)):
            # A long step from the last pose: take the fresh solution nearest to it instead.
            fresh = start_candidates(kin, trocar + depth * u, trocar, max_candidates=8)
            if not fresh:
                raise InfeasibleError(f"shaft direction {np.round(u, 4).tolist()} is out of reach", "reach")
            q = min(fresh, key=lambda c: float(np.abs(c[:ARM_DOF] - seed[:ARM_DOF]).sum()))
        q = _wrap_arm(q)
        q[5] = rng.uniform(-1.0, 1.0)
        q[6:] = rng.uniform(-0.7, 0.7, 2)
        if not _inside(kin, q):
            raise InfeasibleError(f"shaft direction {np.round(u, 4).tolist()} needs joints outside the limits", "joint_limit")
        out.append(q)
        seed = q
    return np.array(out)


def tip_ik(
    kin: Kinematics, seed: np.ndarray, p_tip_d: np.ndarray, z_d: np.ndarray, iters: int = 60
) -> np.ndarray | None:
    """q1..q5 putting the jaw tip at p_tip_d with the flange z axis (the shaft) along z_d, or None.

    Gauss-Newton on 5 equations: tip position (3) and the two components of z x z_d normal to z. The
    tip's linear Jacobian is J_v - [r]x J_w with r the flange-to-tip vector; q6..q8 stay as seeded.
    """
    q = np.array(seed, dtype=float)
    for _ in range(iters):
        oMf, J = kin.flange_jacobian(q)
        p_tip = kin.pose(q).p_base_jaw
        R = oMf.rotation
        e = np.concatenate([p_tip_d - p_tip, R[:, :2].T @ np.cross(R[:, 2], z_d)])
        if float(np.abs(e).max()) < 1e-12:
            return q
        r = p_tip - oMf.translation
        A = np.vstack([J[:3, :ARM_DOF] - pin.skew(r) @ J[3:, :ARM_DOF], R[:, :2].T @ J[3:, :ARM_DOF]])
        dq = np.linalg.solve(A.T @ A + 1e-10 * np.eye(ARM_DOF), A.T @ e)
        big = float(np.abs(dq).max())
        if big > 0.3:
            dq *= 0.3 / big
        q[:ARM_DOF] += dq
    return None


def pivot_joint_sets(
    kin: Kinematics,
    pivot: np.ndarray,
    axis: np.ndarray,
    n: int,
    cone_deg: float,
    rng: np.random.Generator,
    wrist_deg: float = 40.0,
    roll_deg: float = 60.0,
) -> np.ndarray:
    """(n, 8) noise-free joint sets keeping the jaw tip of kin's robot on `pivot`.

    Shaft directions in a cone about axis, wrist pitch and yaw uniform in +-wrist_deg, roll q6 in
    +-roll_deg: the jaw turns about every axis, as a pivot calibration requires.
    """
    pivot = np.asarray(pivot, dtype=float)
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    dirs = cone_directions(axis, cone_deg, n, rng)
    # Start from a configuration with the shaft along the axis and P_tool just short of the pivot.
    first = start_candidates(kin, pivot - 0.02 * axis, pivot - 0.2 * axis, max_candidates=1)
    if not first:
        raise InfeasibleError(f"no arm configuration reaches the pivot {pivot.tolist()} m", "reach")
    seed = first[0]
    out = []
    for u in dirs:
        trial = seed.copy()
        trial[5] = math.radians(rng.uniform(-roll_deg, roll_deg))
        trial[6:] = np.radians(rng.uniform(-wrist_deg, wrist_deg, 2))
        q = tip_ik(kin, trial, pivot, u)
        if q is None or not _inside(kin, _wrap_arm(q)):
            # A long step from the last pose: restart from a fresh arm configuration along u.
            fresh = start_candidates(kin, pivot - 0.02 * u, pivot - 0.2 * u, max_candidates=8)
            fresh.sort(key=lambda c: float(np.abs(c[:ARM_DOF] - seed[:ARM_DOF]).sum()))
            for cand in fresh:
                trial[:ARM_DOF] = cand[:ARM_DOF]
                q = tip_ik(kin, trial, pivot, u)
                if q is not None and _inside(kin, _wrap_arm(q)):
                    break
            else:
                raise InfeasibleError(f"shaft direction {np.round(u, 4).tolist()} is out of reach of the pivot", "reach")
        q = _wrap_arm(q)
        if not _inside(kin, q):
            raise InfeasibleError(f"shaft direction {np.round(u, 4).tolist()} needs joints outside the limits", "joint_limit")
        out.append(q)
        seed = q
    return np.array(out)


def add_joint_noise(q: np.ndarray, sd_rad: float, rng: np.random.Generator) -> np.ndarray:
    """q plus Gaussian noise of standard deviation sd_rad on every joint (encoder noise)."""
    return q + rng.normal(0.0, sd_rad, q.shape)


def write_joint_csv(path: str, q: np.ndarray) -> None:
    """Write joint sets as a poses CSV (q1..q8 in rad), the format `suture calibrate` reads."""
    lines = ["q1,q2,q3,q4,q5,q6,q7,q8"] + [",".join(f"{v:.9f}" for v in row) for row in q]
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")


# Default geometry of the synthetic data: a trocar the TM5-700 reaches with the 0.54 m tool over a
# 20 deg cone (the arm is near the end of its reach for steeper or more upright shafts).
TROCAR_M = (0.60, 0.0, 0.10)
PIVOT_M = (0.65, 0.0, 0.03)
AXIS_TILT_DEG = 35.0  # shaft axis tilted away from the robot, in the x-z plane


def default_axis() -> np.ndarray:
    """Mean shaft direction of the synthetic poses: down, tilted AXIS_TILT_DEG away from the base."""
    a = math.radians(AXIS_TILT_DEG)
    return np.array([math.sin(a), 0.0, -math.cos(a)])


def robot_with_tip_offset(folder: Path, offset_m: Sequence[float]) -> Path:
    """A copy of the bundled robot in `folder` whose tool.jaw_tip_offset_m is offset_m (the 'true' tool)."""
    from ..files.yaml_edit import set_number_list
    from ..spec.resources import robots_dir

    src = robots_dir() / f"{DEFAULT_ROBOT}.yaml"
    text = src.read_text(encoding="utf-8")
    urdf = load_robot_config(src).urdf
    (folder / urdf).write_text((src.parent / urdf).read_text(encoding="utf-8"), encoding="utf-8")
    out = folder / src.name
    out.write_text(set_number_list(text, str(src), ("tool", "jaw_tip_offset_m"), list(offset_m)), encoding="utf-8")
    return out


def main(argv: Sequence[str] | None = None) -> None:
    """Write a synthetic poses CSV: `python -m suturecli.calibration.synthetic trocar|pivot OUT.csv`."""
    import argparse
    import tempfile

    from ..model.robot import load_robot

    ap = argparse.ArgumentParser(prog="python -m suturecli.calibration.synthetic", description=main.__doc__)
    ap.add_argument("kind", choices=("trocar", "pivot"))
    ap.add_argument("out")
    ap.add_argument("--poses", type=int, default=12)
    ap.add_argument("--cone-deg", type=float, default=20.0, help="half-angle of the cone of shaft directions")
    ap.add_argument("--noise-deg", type=float, default=0.01, help="SD of the joint noise")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tip-mm", type=float, nargs=3, default=(0.4, -0.3, 10.8), help="true jaw-tip offset (pivot)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    if args.kind == "trocar":
        kin = Kinematics(load_robot(DEFAULT_ROBOT))
        q = trocar_joint_sets(kin, np.array(TROCAR_M), default_axis(), args.poses, args.cone_deg, rng)
        truth = f"trocar {list(TROCAR_M)} m"
    else:
        with tempfile.TemporaryDirectory() as tmp:
            kin = Kinematics(load_robot(str(robot_with_tip_offset(Path(tmp), np.array(args.tip_mm) * 1e-3))))
            q = pivot_joint_sets(kin, np.array(PIVOT_M), default_axis(), args.poses, args.cone_deg, rng)
        truth = f"tip offset {list(args.tip_mm)} mm, pivot {list(PIVOT_M)} m"
    write_joint_csv(args.out, add_joint_noise(q, math.radians(args.noise_deg), rng))
    print(f"{args.out}: {args.poses} poses, {truth}, noise {args.noise_deg} deg, seed {args.seed}")


if __name__ == "__main__":
    main()
