"""Pivot calibration of the jaw tip: recovery from URDF-made poses, degenerate sets, sanity checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from suturecli.calibration import synthetic as syn
from suturecli.calibration.frames import jaw_tip_placement, yaw_frames_from_joints
from suturecli.calibration.pivot import check_pivot_poses, fit_pivot, pivot_sanity
from suturecli.calibration.procedures import calibrate_tip
from suturecli.errors import TaskError
from suturecli.model.kinematics import Kinematics
from suturecli.model.robot import load_robot

TRUE_TIP = np.array([0.0004, -0.0003, 0.0108])  # differs from the URDF's nominal [0, 0, 0.0102]
PIVOT = np.array(syn.PIVOT_M)
NOISE_RAD = math.radians(0.01)


@pytest.fixture(scope="module")
def true_kin(tmp_path_factory):
    """Kinematics of a tool whose real tip offset is TRUE_TIP (the one the poses are made with)."""
    folder = tmp_path_factory.mktemp("true-tool")
    return Kinematics(load_robot(str(syn.robot_with_tip_offset(folder, TRUE_TIP))))


def _poses(kin, seed: int, n: int = 12) -> np.ndarray:
    return syn.pivot_joint_sets(kin, PIVOT, syn.default_axis(), n, 15.0, np.random.default_rng(seed))


def _rot(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def test_the_yaw_frame_does_not_depend_on_the_tip_offset(kin, true_kin):
    """Robots differing only in tool.jaw_tip_offset_m give the same yaw-link frames."""
    q = np.array([[0.1, -0.4, 1.2, 0.3, 0.5, 0.2, 0.3, -0.2]])
    R1, p1 = yaw_frames_from_joints(kin, q)
    R2, p2 = yaw_frames_from_joints(true_kin, q)
    assert np.allclose(R1, R2, atol=1e-12) and np.allclose(p1, p2, atol=1e-12)
    assert np.allclose(jaw_tip_placement(true_kin)[1], TRUE_TIP)


def test_exact_frames_give_the_offset_and_pivot():
    """Frames built to keep a known tip on a known point give both back with zero residual."""
    rng = np.random.default_rng(1)
    t, x = np.array([0.001, -0.002, 0.01]), np.array([0.5, 0.1, 0.2])
    R = np.array([_rot(rng.normal(size=3), rng.uniform(0.3, 1.0)) for _ in range(8)])
    p = x - np.einsum("nij,j->ni", R, t)
    fit = fit_pivot(R, p)
    assert np.allclose(fit.tip_offset_m, t, atol=1e-12) and np.allclose(fit.pivot_m, x, atol=1e-12)
    assert fit.rms_m < 1e-12


def test_noise_free_urdf_poses_recover_the_true_offset(kin, true_kin):
    """Poses solved with the true tool, fitted with the nominal robot file, give the true offset to 1 um."""
    s = calibrate_tip(kin, _poses(true_kin, seed=0))
    assert np.linalg.norm(np.array(s["jaw_tip_offset_m"]) - TRUE_TIP) < 1e-6
    assert np.linalg.norm(np.array(s["pivot_m"]) - PIVOT) < 1e-6
    assert s["previous_jaw_tip_offset_m"] == pytest.approx([0.0, 0.0, 0.0102])


def test_noisy_pivot_recovers_the_offset_within_0_3_mm(kin, true_kin):
    """12 pivot poses with 0.01 deg joint noise recover the tip offset within 0.3 mm.

    Over 40 seeded sets: the RMS error is under 0.3 mm, at least 95 % of the sets are within it, and
    every set passes the sanity checks (the arm's joint noise moves the yaw frame by about 0.15 mm).
    """
    errors = []
    for seed in range(40):
        rng = np.random.default_rng(500 + seed)
        s = calibrate_tip(kin, syn.add_joint_noise(_poses(true_kin, seed), NOISE_RAD, rng))
        errors.append(float(np.linalg.norm(np.array(s["jaw_tip_offset_m"]) - TRUE_TIP)))
        assert s["ok"], s["problems"]
    errors = np.array(errors)
    assert math.sqrt(float(np.mean(errors**2))) < 0.3e-3
    assert np.mean(errors < 0.3e-3) >= 0.95


def test_too_few_poses_are_refused():
    """Five poses are refused with the minimum in the message."""
    rng = np.random.default_rng(2)
    R = np.array([_rot(rng.normal(size=3), 0.5) for _ in range(5)])
    with pytest.raises(TaskError, match="at least 6"):
        check_pivot_poses(R, np.zeros((5, 3)))


def test_identical_poses_are_refused():
    """Ten copies of one pose are refused as one distinct pose."""
    R = np.tile(_rot([1, 0, 0], 0.3), (10, 1, 1))
    with pytest.raises(TaskError, match=r"only 1 distinct pose"):
        check_pivot_poses(R, np.zeros((10, 3)))


def test_rotation_about_one_axis_only_is_refused():
    """Rolling about the jaw axis alone leaves the offset along it unknown: refused, asking to tilt."""
    R = np.array([_rot([0, 0, 1], a) for a in np.linspace(-1.0, 1.0, 10)])
    p = np.array([0.0, 0.0, 0.5]) - np.einsum("nij,j->ni", R, np.array([0, 0, 0.01]))
    with pytest.raises(TaskError, match="weakest axis; tilt the wrist"):
        check_pivot_poses(R, p)


def test_slipped_tip_fails_the_sanity_check():
    """A tip that slid 3 mm between poses fails the RMS bound and is not written."""
    rng = np.random.default_rng(3)
    t, x = np.array([0.0, 0.0, 0.0102]), np.array([0.5, 0.0, 0.1])
    R = np.array([_rot(rng.normal(size=3), rng.uniform(0.3, 1.0)) for _ in range(10)])
    p = x - np.einsum("nij,j->ni", R, t) + rng.normal(0, 3e-3, (10, 3))
    problems = pivot_sanity(fit_pivot(R, p), t, 0.5e-3, 0.2e-3, 5e-3)
    assert any("RMS pivot residual" in m for m in problems)


def test_far_offset_fails_the_sanity_check():
    """An offset 20 mm from the robot file's is not this instrument's tip."""
    rng = np.random.default_rng(4)
    t = np.array([0.0, 0.0, 0.03])
    R = np.array([_rot(rng.normal(size=3), rng.uniform(0.3, 1.0)) for _ in range(10)])
    p = -np.einsum("nij,j->ni", R, t)
    problems = pivot_sanity(fit_pivot(R, p), np.array([0.0, 0.0, 0.0102]), 0.5e-3, 0.2e-3, 5e-3)
    assert len(problems) == 1 and "the tip offset moved 19.80 mm" in problems[0]
