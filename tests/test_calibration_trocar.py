"""Trocar calibration: the least-squares line point, its uncertainty, degenerate sets, sanity checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from suturecli.calibration import synthetic as syn
from suturecli.calibration.frames import shaft_lines_from_joints
from suturecli.calibration.procedures import calibrate_trocar
from suturecli.calibration.trocar import MIN_SPREAD_DEG, check_trocar_poses, fit_trocar, shaft_lines, trocar_sanity
from suturecli.errors import TaskError

TROCAR = np.array(syn.TROCAR_M)
NOISE_RAD = math.radians(0.01)


def _lines_through(point: np.ndarray, dirs: np.ndarray, before: float = 0.3, after: float = 0.1):
    dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    return shaft_lines(point - before * dirs, point + after * dirs)


def _poses(kin, seed: int, n: int = 12, cone_deg: float = 20.0) -> np.ndarray:
    return syn.trocar_joint_sets(kin, TROCAR, syn.default_axis(), n, cone_deg, np.random.default_rng(seed))


def test_exact_lines_give_the_point():
    """Lines that all pass through a point give that point with zero residual."""
    rng = np.random.default_rng(1)
    p = np.array([0.3, -0.2, 0.4])
    fit = fit_trocar(_lines_through(p, syn.cone_directions(np.array([0, 0, -1.0]), 30.0, 8, rng)))
    assert np.allclose(fit.trocar_m, p, atol=1e-12)
    assert fit.rms_m < 1e-12


def test_fit_minimises_the_summed_squared_distance():
    """The closed form beats every small perturbation of it on the summed squared line distance."""
    rng = np.random.default_rng(2)
    lines = _lines_through(np.zeros(3), syn.cone_directions(np.array([0, 0, 1.0]), 25.0, 10, rng))
    lines = shaft_lines(lines.p_P + rng.normal(0, 1e-3, lines.p_P.shape), lines.p_tool)

    def cost(x):
        r = (x - lines.p_P) - ((x - lines.p_P) * lines.d).sum(1, keepdims=True) * lines.d
        return float((r**2).sum())

    x = fit_trocar(lines).trocar_m
    for dx in rng.normal(0, 1e-4, (50, 3)):
        assert cost(x) < cost(x + dx)


def test_fit_is_independent_of_the_base_frame():
    """Moving every line by a rigid motion moves the fitted point by the same motion."""
    rng = np.random.default_rng(3)
    lines = _lines_through(np.array([0.1, 0.2, 0.3]), syn.cone_directions(np.array([1.0, 0, 0]), 20.0, 9, rng))
    lines = shaft_lines(lines.p_P + rng.normal(0, 2e-4, lines.p_P.shape), lines.p_tool)
    c, s = math.cos(0.7), math.sin(0.7)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    t = np.array([0.5, -0.1, 0.2])
    moved = shaft_lines(lines.p_P @ R.T + t, lines.p_tool @ R.T + t)
    assert np.allclose(fit_trocar(moved).trocar_m, R @ fit_trocar(lines).trocar_m + t, atol=1e-12)


def test_noise_free_poses_from_the_urdf_recover_the_trocar(kin):
    """Joint sets solved to put the URDF's shaft through the trocar give it back to 1 um."""
    summary = calibrate_trocar(kin, _poses(kin, seed=0))
    assert np.linalg.norm(np.array(summary["trocar_m"]) - TROCAR) < 1e-6
    assert summary["rms_m"] < 1e-6


def test_twelve_noisy_poses_over_a_20_degree_cone_recover_the_trocar_within_0_3_mm(kin):
    """12 poses, shaft directions within 20 deg of their mean, 0.01 deg joint noise: error < 0.3 mm.

    Over 40 seeded sets: the RMS error is under 0.3 mm and at least 85 % of the sets are within it
    (the error along the mean shaft direction has a 1-sigma of about 0.15 mm, so single sets can exceed it).
    """
    errors = []
    for seed in range(40):
        rng = np.random.default_rng(1000 + seed)
        q = syn.add_joint_noise(_poses(kin, seed), NOISE_RAD, rng)
        errors.append(np.linalg.norm(np.array(calibrate_trocar(kin, q)["trocar_m"]) - TROCAR))
    errors = np.array(errors)
    assert math.sqrt(float(np.mean(errors**2))) < 0.3e-3
    assert np.mean(errors < 0.3e-3) >= 0.85


def test_reported_uncertainty_matches_the_scatter(kin):
    """The 1-sigma estimate s^2 A^-1 predicts the real error: the mean Mahalanobis distance^2 is near 3."""
    d2 = []
    for seed in range(40):
        rng = np.random.default_rng(2000 + seed)
        lines = shaft_lines_from_joints(kin, syn.add_joint_noise(_poses(kin, seed), NOISE_RAD, rng))
        fit = fit_trocar(lines)
        proj = np.eye(3) - lines.d[:, :, None] * lines.d[:, None, :]
        A = proj.sum(0)
        s2 = float(fit.distances_m @ fit.distances_m) / (2 * fit.n_poses - 3)
        e = fit.trocar_m - TROCAR
        d2.append(float(e @ A @ e) / s2)
    # chi-square with 3 degrees of freedom has mean 3; 40 samples put the mean within about 1.5 of it.
    assert 1.5 < float(np.mean(d2)) < 4.5


def test_too_few_poses_are_refused():
    """Three lines are refused with a message naming the minimum."""
    rng = np.random.default_rng(4)
    lines = _lines_through(np.zeros(3), syn.cone_directions(np.array([0, 0, 1.0]), 20.0, 3, rng))
    with pytest.raises(TaskError, match="at least 4"):
        check_trocar_poses(lines)


def test_identical_poses_are_refused():
    """Twelve copies of one pose are refused as one distinct line, asking to move the arm."""
    lines = _lines_through(np.zeros(3), np.tile([[0.1, 0.0, -1.0]], (12, 1)))
    with pytest.raises(TaskError, match=r"only 1 distinct pose\(s\) among 12.*move the arm"):
        check_trocar_poses(lines)


def test_nearly_parallel_lines_are_refused_with_the_spread_needed():
    """Directions within 1 deg of each other are refused, saying to spread them by MIN_SPREAD_DEG."""
    rng = np.random.default_rng(5)
    lines = _lines_through(np.zeros(3), syn.cone_directions(np.array([0, 0, 1.0]), 0.5, 12, rng))
    with pytest.raises(TaskError, match=f"spread the shaft directions by at least {MIN_SPREAD_DEG:g} deg"):
        check_trocar_poses(lines)


def test_a_point_beyond_the_shaft_fails_the_sanity_check():
    """Lines that meet beyond their wrist end (P_tool) cannot have been through one incision."""
    rng = np.random.default_rng(6)
    lines = _lines_through(np.zeros(3), syn.cone_directions(np.array([0, 0, 1.0]), 20.0, 8, rng), 0.5, -0.05)
    problems = trocar_sanity(fit_trocar(lines), 1e-3, 1e-3)
    assert len(problems) == 1 and "beyond the wrist" in problems[0]


def test_lines_that_miss_one_point_are_told_they_share_no_incision():
    """Lines 5 mm apart fail the RMS bound as poses without one incision, not as too little spread."""
    rng = np.random.default_rng(7)
    lines = _lines_through(np.zeros(3), syn.cone_directions(np.array([0, 0, 1.0]), 20.0, 8, rng))
    noisy = shaft_lines(lines.p_P + rng.normal(0, 5e-3, lines.p_P.shape), lines.p_tool + rng.normal(0, 5e-3, (8, 3)))
    problems = trocar_sanity(fit_trocar(noisy), 1e-3, 0.5e-3)
    assert len(problems) == 1
    assert "RMS line distance" in problems[0] and "do not share one incision" in problems[0]
    assert "spread" not in problems[0]


def test_a_narrow_cone_with_sub_mm_noise_fails_the_1_sigma_bound():
    """Lines through one point within noise but nearly parallel: the 1-sigma bound fails, asking for spread."""
    rng = np.random.default_rng(8)
    lines = _lines_through(np.zeros(3), syn.cone_directions(np.array([0, 0, 1.0]), 6.0, 8, rng))
    noisy = shaft_lines(lines.p_P + rng.normal(0, 2e-4, lines.p_P.shape), lines.p_tool + rng.normal(0, 2e-4, (8, 3)))
    fit = fit_trocar(noisy)
    problems = trocar_sanity(fit, 1e-3, 0.5e-3)
    assert fit.rms_m < 1e-3
    assert len(problems) == 1 and "1-sigma uncertainty" in problems[0] and "spread" in problems[0]
