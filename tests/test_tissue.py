"""Needle-tissue model (suturecli.sim.tissue): friction, compression, cutting, swept area, schema."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from suturecli.errors import TaskError
from suturecli.model.kinematics import needle_points_in_jaw, needle_tip_offset
from suturecli.planning.arc import jaw_frames, plan_arc
from suturecli.sim.tissue import NeedleTissue
from suturecli.spec.tissue_params import TissueModel
from suturecli.spec.validation import format_validation_error

R_M = 0.0127
GRASP = math.radians(140.0)
ARC = math.pi
OVERSHOOT = math.radians(15.0)
STEPS = 4000  # one throw at a 1 kHz-like resolution
TILT = math.radians(20.0)


def _arc(normal=(0.0, 0.0, 1.0)):
    n = np.asarray(normal, dtype=float)
    along = np.cross(n, [1.0, 0.0, 0.0])
    along /= np.linalg.norm(along)
    f, g = 0.009 * along, -0.009 * along
    return plan_arc(f, g, R_M, n, OVERSHOOT), n


def _model(n, **params) -> NeedleTissue:
    return NeedleTissue(TissueModel(**params), (0.0, 0.0, 0.0), n, R_M, ARC, GRASP, params.pop("scale", 1.0))


def _pose(arc, theta, offset=(0.0, 0.0, 0.0)):
    G, R = jaw_frames(arc, np.array([theta]), GRASP)
    return G[0] + np.asarray(offset), R[0]


def _drive(model, arc, thetas, offset=(0.0, 0.0, 0.0)):
    """Jaw poses that turn the (planned) needle about its own centre; returns forces, torques (N, 3)."""
    out = [model.step(*_pose(arc, th, offset)) for th in thetas]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


def _throw(arc, frac_from=0.0, frac_to=1.0, n=STEPS):
    return arc.theta_entry + np.linspace(frac_from, frac_to, n) * (arc.theta_end - arc.theta_entry)


def _inside_points(arc, theta, offset=(0.0, 0.0, 0.0), thick=0.01, count=20001):
    """Dense needle points (tip first) in the base frame, and which are inside the slab z in (-thick, 0)."""
    p, R = _pose(arc, theta, offset)
    pts = p + needle_points_in_jaw(R_M, ARC, GRASP, count) @ R.T
    height = pts @ arc.b2
    return pts, (height < 0.0) & (height > -thick)


def test_no_wrench_and_no_area_above_the_tissue():
    """A needle moved well above the surface, and one just clear of it, feels nothing and sweeps nothing."""
    arc, n = _arc()
    for lift in (0.05, arc.bite_depth + 1e-3):
        m = _model(n)
        F, T = _drive(m, arc, _throw(arc), offset=lift * n)
        assert not F.any() and not T.any()
        assert m.swept_area_m2 == 0.0


def test_kind_none_gives_zero_force_and_area_through_the_tissue():
    """With `kind: none` a needle driven through the tissue, even a mismatched one, gets a zero wrench."""
    arc, n = _arc()
    m = NeedleTissue(TissueModel(kind="none"), (0.0, 0.0, 0.0), n, R_M, ARC, GRASP, 1.15)
    F, T = _drive(m, arc, _throw(arc))
    assert not F.any() and not T.any()
    assert m.swept_area_m2 == 0.0


def _torque_about_centre(m, arc, theta, F, T):
    p, R = _pose(arc, theta)
    return T - np.cross(p - R[:, 0] * R_M - p, F)  # moment about c = p - r x8


@pytest.mark.parametrize("frac", [0.3, 0.6])
def test_friction_opposes_the_rotation_and_scales_with_length_inside(frac):
    """Friction only: its moment about the needle centre opposes the spin and equals mu r L_inside."""
    arc, n = _arc()
    mu = 13.0
    m = _model(n, cutting_force_n=0.0, compression_n_per_m2=0.0, friction_n_per_m=mu)
    thetas = _throw(arc, 0.0, frac * 0.85)  # tip still inside (the exit is at 0.857 of the throw)
    F, T = _drive(m, arc, thetas)
    _, inside = _inside_points(arc, thetas[-1])
    length = inside.sum() / (len(inside) - 1) * R_M * ARC
    assert m.inside_length_m == pytest.approx(length, rel=2e-3)
    tau_c = _torque_about_centre(m, arc, thetas[-1], F[-1], T[-1])
    spin = arc.normal * math.copysign(1.0, thetas[-1] - thetas[-2])  # the needle turns about n by d(theta)
    assert tau_c @ spin == pytest.approx(-mu * R_M * length, rel=1e-3)
    # driven back by more than the presliding distance, friction turns round
    back = thetas[::-1][: len(thetas) // 2]
    F, T = _drive(m, arc, back)
    tau_c = _torque_about_centre(m, arc, back[-1], F[-1], T[-1])
    assert tau_c @ spin == pytest.approx(mu * R_M * m.inside_length_m, rel=1e-3)


def test_friction_builds_up_over_the_presliding_slip_without_chatter():
    """From rest, friction rises monotonically to its Coulomb value; held still it stays (static friction)."""
    arc, n = _arc()
    m = _model(n, cutting_force_n=0.0, compression_n_per_m2=0.0)
    thetas = _throw(arc, 0.0, 0.4)
    F, _ = _drive(m, arc, list(thetas) + [thetas[-1]] * 200)
    mag = np.linalg.norm(F, axis=1)
    moving = mag[1 : len(thetas)]
    assert np.all(np.diff(moving) >= -1e-9)  # no sign flips, no oscillation
    assert mag[-1] == pytest.approx(mag[len(thetas) - 1], rel=1e-12)


def _tip_motion(arc, theta_a, theta_b):
    pa, Ra = _pose(arc, theta_a)
    pb, Rb = _pose(arc, theta_b)
    tip = needle_tip_offset(R_M, GRASP)
    return (pb + Rb @ tip) - (pa + Ra @ tip)


def test_cutting_only_while_the_tip_advances_into_uncut_tissue():
    """Cutting force f_cut against the tip's motion while cutting; none when retracted or re-traversing the cut."""
    arc, n = _arc()
    f_cut, ramp = 1.0, 5e-4
    m = _model(n, friction_n_per_m=0.0, compression_n_per_m2=0.0, cutting_force_n=f_cut, cutting_ramp_m=ramp)
    dth = ramp / R_M  # needle angle that moves the tip by one ramp length
    th = _throw(arc, 0.0, 0.5)
    F, _ = _drive(m, arc, th)
    assert np.linalg.norm(F[-1]) == pytest.approx(f_cut, rel=1e-9)
    assert F[-1] @ _tip_motion(arc, th[-2], th[-1]) < 0.0
    front = th[-1]
    sgn = math.copysign(1.0, arc.theta_end - arc.theta_entry)
    back = np.linspace(front, front - sgn * 4 * dth, 400)  # retract 2 mm
    F, _ = _drive(m, arc, back)
    assert not F[-1].any()
    again = np.linspace(back[-1], front - sgn * 1.5 * dth, 300)  # re-traverse to 0.75 mm short of the cut's end
    F, _ = _drive(m, arc, again)
    assert not F.any()
    beyond = np.linspace(again[-1], front + sgn * 2 * dth, 300)  # past the old end: uncut tissue again
    F, _ = _drive(m, arc, beyond)
    assert np.linalg.norm(F[-1]) == pytest.approx(f_cut, rel=1e-9)
    F, _ = _drive(m, arc, _throw(arc, 0.9, 1.0))  # the tip has left through the surface
    assert not F[-1].any()


@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (math.sin(TILT), 0.0, math.cos(TILT))])
def test_needle_turned_about_its_own_centre_sweeps_nothing(normal):
    """Driven exactly along its own curve the needle sweeps ~0 area and feels no compression."""
    arc, n = _arc(normal)
    m = _model(n)
    F, _ = _drive(m, arc, _throw(arc))
    assert m.swept_area_m2 < 1e-12
    ref = _model(n, compression_n_per_m2=0.0)
    F0, _ = _drive(ref, arc, _throw(arc))
    assert np.abs(F - F0).max() < 1e-4  # compression below 0.1 mN everywhere
    assert np.linalg.norm(F, axis=1).max() > 0.5


def test_mismatched_needle_sweeps_area_growing_with_the_mismatch():
    """A real needle 5/10/15 % larger than planned is dragged off its curve: area and peak force grow."""
    arc, n = _arc()
    areas, peaks = [], []
    for scale in (1.0, 1.05, 1.10, 1.15):
        m = NeedleTissue(TissueModel(), (0.0, 0.0, 0.0), n, R_M, ARC, GRASP, scale)
        F, _ = _drive(m, arc, _throw(arc))
        areas.append(m.swept_area_m2)
        peaks.append(np.linalg.norm(F, axis=1).max())
    assert areas[3] > 1e-6 and areas[3] > 1e4 * areas[0]
    assert areas[1] < areas[2] < areas[3]
    assert peaks[0] < peaks[1] < peaks[2] < peaks[3]


def test_cutting_torque_is_tip_lever_cross_force():
    """Cutting only: the torque about the jaw origin is r_tip x F."""
    arc, n = _arc()
    m = _model(n, friction_n_per_m=0.0, compression_n_per_m2=0.0)
    th = _throw(arc, 0.0, 0.5)
    F, T = _drive(m, arc, th)
    _, R = _pose(arc, th[-1])
    np.testing.assert_allclose(T[-1], np.cross(R @ needle_tip_offset(R_M, GRASP), F[-1]), atol=1e-12)


def test_compression_of_a_sideways_shift_is_a_uniform_load_on_the_inside_arc():
    """Shifted by d out of its plane: F = -k d L n_needle, torque = (centroid - jaw) x F, area += d L."""
    arc, n = _arc()
    k, d = 5.0e4, 1.0e-4
    m = _model(n, friction_n_per_m=0.0, cutting_force_n=0.0, compression_n_per_m2=k)
    th = _throw(arc, 0.0, 0.3)
    _drive(m, arc, th)
    area0, length = m.swept_area_m2, m.inside_length_m
    shift = d * arc.normal  # the needle plane's normal z8 lies in the tissue plane here
    F, T = m.step(*_pose(arc, th[-1], shift))
    np.testing.assert_allclose(F, -k * d * length * arc.normal, rtol=1e-3, atol=1e-6)  # 1e-6 N: track chord sag
    pts, inside = _inside_points(arc, th[-1], shift)
    p, _ = _pose(arc, th[-1], shift)
    expected = np.cross(pts[inside].mean(axis=0) - p, F)
    assert np.linalg.norm(np.subtract(T, expected)) < 1e-4 * np.linalg.norm(expected)
    assert m.swept_area_m2 - area0 == pytest.approx(d * length, rel=1e-6)


def test_same_drive_gives_identical_results():
    """Deterministic: two models on the same poses give bit-identical wrenches and areas."""
    arc, n = _arc()
    runs = []
    for _ in range(2):
        m = NeedleTissue(TissueModel(), (0.0, 0.0, 0.0), n, R_M, ARC, GRASP, 1.15)
        F, T = _drive(m, arc, _throw(arc))
        runs.append((F, T, m.swept_area_m2))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] == runs[1][2]


def test_released_needle_feels_nothing_until_it_enters_again():
    """After release (pulled through and regrasped) the needle is free until its tip re-enters from outside."""
    arc, n = _arc()
    m = _model(n)
    th = _throw(arc, 0.0, 0.5)
    _drive(m, arc, th)
    area = m.swept_area_m2
    m.release()
    F, _ = _drive(m, arc, _throw(arc, 0.5, 0.7))
    assert not F.any() and m.swept_area_m2 == area
    _drive(m, arc, _throw(arc, 0.0, 0.0, 2), offset=0.01 * n)  # lift out, then a new throw from the top
    F, _ = _drive(m, arc, th)
    assert np.linalg.norm(F[-1]) > 0.5 and m.active


def test_free_clearance_is_the_free_tips_distance_to_the_slab():
    """While cutting, and with the released tip still in the slab, the model promises nothing (0); a released
    needle lifted clear promises its tip's height above the surface, and reports no load until it re-enters."""
    arc, n = _arc()
    m = _model(n)
    _drive(m, arc, _throw(arc, 0.0, 0.5))
    assert m.free_clearance_m() == 0.0  # in its track
    m.release()
    _drive(m, arc, _throw(arc, 0.5, 0.5, 1))
    assert m.free_clearance_m() == 0.0  # free, but the tip is inside the slab
    p, R = _pose(arc, arc.theta_entry, 0.001 * n)  # tip 1 mm above its entry point, the jaw within reach
    F, _ = m.step(p, R)
    tip = p + R @ needle_tip_offset(R_M, GRASP)
    assert m.clearance_m(p) <= 0.0 and m.reach_m == 2.0 * R_M
    assert F == (0.0, 0.0, 0.0) and m.free_clearance_m() == pytest.approx(float(tip @ n), rel=1e-9)


def test_retracting_out_through_the_entry_frees_the_needle():
    """Pulled back out along its own track, the needle leaves the tissue: zero wrench, no track."""
    arc, n = _arc()
    m = _model(n)
    th = _throw(arc, 0.0, 0.3)
    _drive(m, arc, th)
    F, _ = _drive(m, arc, np.concatenate([th[::-1], [th[0] + (th[0] - th[1]) * 50]]))
    assert not F[-1].any() and not m.active


def test_schema_rejects_unknown_keys_and_negative_values_naming_the_field():
    """`tissue.model` is extra=forbid and refuses negative parameters with the field in the message."""
    with pytest.raises(ValidationError) as exc:
        TissueModel.model_validate({"friction_n_per_mm": 1.0})
    assert format_validation_error(exc.value).startswith("friction_n_per_mm: unknown key")
    for key in ("friction_n_per_m", "compression_n_per_m2", "cutting_force_n", "thickness_m", "cutting_ramp_m"):
        with pytest.raises(ValidationError) as exc:
            TissueModel.model_validate({key: -1.0})
        assert format_validation_error(exc.value).startswith(f"{key}: ")
    with pytest.raises(ValidationError):
        TissueModel.model_validate({"kind": "gel"})
    with pytest.raises(ValidationError):
        TissueModel.model_validate({"cutting_force_n": "1 N"})


def test_bad_needle_inputs_raise_task_errors_naming_the_key():
    """A non-positive radius scale or a zero normal is refused with the key in the message."""
    with pytest.raises(TaskError, match="needle_radius_scale"):
        NeedleTissue(TissueModel(), (0, 0, 0), (0, 0, 1), R_M, ARC, GRASP, 0.0)
    with pytest.raises(TaskError, match="tissue.normal"):
        NeedleTissue(TissueModel(), (0, 0, 0), (0, 0, 0), R_M, ARC, GRASP)
