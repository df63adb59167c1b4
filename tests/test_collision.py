"""Collision geometry, the scene of a task and the checks of every motion (issue 22).

Distances are checked against closed-form ones; the refused plans have obstacles placed where the arm is
(found from the URDF's own frames, not from the checker), and must name the link that is there.
"""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
import pytest
import yaml

from suturecli.errors import InfeasibleError
from suturecli.model.collision import CollisionModel
from suturecli.model.robot import load_robot
from suturecli.planning.collision import sweep
from suturecli.planning.planner import plan_task
from suturecli.spec.resources import find_bundled_task as bundled_task_path
from suturecli.spec.task import patient_box
from suturecli.spec.task_file import load_task, task_from_mapping


def _data(name: str = "single-stitch") -> dict:
    return yaml.safe_load(bundled_task_path(name).read_text())


def _loaded(data: dict):
    return task_from_mapping(data, "test", default_name=data.get("name", "task"))


def _pair(model: CollisionModel, a: str, b: str) -> int:
    return next(k for k, p in enumerate(model.pairs) if {p.a, p.b} == {a, b})


@pytest.fixture(scope="module")
def robot():
    return load_robot("tm5-700-lnd")


def test_every_link_has_collision_geometry_and_the_pairs_allowed_to_touch_are_not_checked(robot):
    model = CollisionModel(robot, _loaded(_data()).task)
    names = {robot.model.frames[g.parentFrame].name for g in model.geom.geometryObjects}
    for link in ("link_0", "link_1", "link_2", "link_3", "link_4", "link_5", "link_6", "flange",
                 "instrument_base", "wrist_pitch_link", "jaw_link"):
        assert link in names
    checked = {frozenset((p.a, p.b)) for p in model.pairs}
    assert frozenset(("link_1", "link_2")) not in checked  # adjacent: <disable_collisions> in the URDF
    assert frozenset(("link_2", "link_6")) in checked
    assert frozenset(("link_0", "table")) not in checked  # the base stands on the table
    assert frozenset(("instrument_base", "patient")) not in checked  # the body rule covers it


def test_distance_to_a_box_beside_the_base_is_the_analytic_one(robot):
    """link_0 is a cylinder r = 0.089 m, z in [0, 0.067] m: a box whose face is 0.05 m beyond it, 0.05 m away."""
    data = _data()
    data["environment"] = {"obstacles": [{"box": {"center_m": [-0.089 - 0.05 - 0.1, 0.0, 0.03],
                                                  "size_m": [0.2, 0.2, 0.06]}}]}
    model = CollisionModel(robot, _loaded(data).task)
    d = model.distances(np.zeros(8))
    assert d[_pair(model, "link_0", "obstacle 1")] == pytest.approx(0.05, abs=1e-9)


def test_distance_of_the_jaw_to_the_table_is_its_lowest_corner(robot):
    """The table is the half-space z <= table_z_m: the jaw box's distance is its lowest corner's height."""
    data = _data()
    data["environment"] = {"table_z_m": -0.3}
    model = CollisionModel(robot, _loaded(data).task)
    q = np.array([0.3, 0.9, -1.4, 1.4, 1.2, -1.0, 0.4, -0.3])
    d = model.distances(q)
    m, dd = robot.model, robot.model.createData()
    pin.framesForwardKinematics(m, dd, q)
    jaw = dd.oMf[m.getFrameId("jaw_link")]
    half = np.array([0.0015, 0.004, 0.0102]) / 2
    corners = [jaw.act(np.array([0, 0, 0.0051]) + half * np.array(s))
               for s in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T]
    assert d[_pair(model, "jaw_link", "table")] == pytest.approx(min(c[2] for c in corners) + 0.3, abs=1e-7)


@pytest.mark.parametrize("name", ["single-stitch", "three-throw", "tilted-tissue"])
def test_bundled_tasks_are_collision_free_with_the_clearance_reported(name, tmp_path):
    from suturecli.workflows.plan_job import execute_plan

    summary = execute_plan(bundled_task_path(name), tmp_path, figures=False)
    clearance = load_task(bundled_task_path(name)).task.environment.clearance_m
    assert summary["ok"]
    assert summary["clearance_min_m"] > clearance and summary["self_clearance_min_m"] > 0.0
    assert len(summary["clearance_pair"]) == 2 and len(summary["self_clearance_pair"]) == 2


def test_the_reported_minimum_is_the_smallest_distance_at_every_sample(robot):
    """The advancement skips samples; its refined minimum matches a dense pass over every 5th sample."""
    plan = plan_task(load_task(bundled_task_path("single-stitch")))
    model = CollisionModel(robot, plan.loaded.task)
    scene = ~model.is_self
    D = _dense(model, plan.q[::5])
    dense, dense_self = float(D[:, scene].min()), float(D[:, ~scene].min())
    assert plan.clearance.scene.distance_m <= dense + 1e-9
    assert plan.clearance.scene.distance_m >= dense - 2e-4  # between the dense pass's samples
    assert plan.clearance.self_.distance_m <= dense_self + 1e-9
    assert plan.clearance.self_.distance_m >= dense_self - 2e-4
    assert plan.clearance.checked < len(plan.t) / 20  # and it checked a small share of the samples


def _inside(g, oMg, x: np.ndarray, grow: float = 0.0) -> bool:
    """Whether x lies in the shape (a box or a cylinder about its local z) placed at oMg, grown by `grow`."""
    local = oMg.actInv(x)
    shape = g.geometry
    if hasattr(shape, "halfSide"):
        return bool(np.all(np.abs(local) <= shape.halfSide + grow))
    return abs(local[2]) <= shape.halfLength + grow and float(np.hypot(local[0], local[1])) <= shape.radius + grow


def _link_position(plan, link: str, row: int) -> np.ndarray:
    """A point inside the link's collision shapes and 5 mm clear of every other link's at sample `row`, found
    from the URDF's frames: the centre of one of the link's shapes, or a point nearer one of its faces."""
    m, d = plan.robot.model, plan.robot.model.createData()
    pin.framesForwardKinematics(m, d, plan.q[row])
    geom = pin.buildGeomFromUrdfString(m, plan.robot.urdf_text, pin.GeometryType.COLLISION)
    placed = [(g, d.oMi[g.parentJoint] * g.placement) for g in geom.geometryObjects]
    own = [(g, M) for g, M in placed if m.frames[g.parentFrame].name == link]
    others = [(g, M) for g, M in placed if m.frames[g.parentFrame].name != link]
    for g, M in own:
        half = g.geometry.halfSide if hasattr(g.geometry, "halfSide") else np.array(
            [g.geometry.radius, g.geometry.radius, g.geometry.halfLength]) / np.sqrt(2)
        for f in [np.zeros(3), *np.vstack([np.eye(3), -np.eye(3)]) * 0.6]:
            x = M.act(f * half)
            near = [x + 0.005 * e for e in np.vstack([np.eye(3), -np.eye(3)])]
            if not any(_inside(o, Mo, y) for o, Mo in others for y in [x, *near]):
                return x
    raise AssertionError(f"no point of {link} clear of the other links")


def _first_link_containing(plan, x: np.ndarray, rows: range, grow: float = 0.0) -> tuple[int, str]:
    """(row, link): the first sample at which a robot shape (grown by `grow`) contains the point x."""
    m, d = plan.robot.model, plan.robot.model.createData()
    geom = pin.buildGeomFromUrdfString(m, plan.robot.urdf_text, pin.GeometryType.COLLISION)
    for i in rows:
        pin.forwardKinematics(m, d, plan.q[i])
        for g in geom.geometryObjects:
            if _inside(g, d.oMi[g.parentJoint] * g.placement, x, grow):
                return i, m.frames[g.parentFrame].name
    raise AssertionError("no shape contains the point")


@pytest.mark.parametrize("link", ["link_3", "link_4", "link_5", "flange", "instrument_base"])
def test_an_obstacle_in_the_arms_path_is_refused_with_the_right_pair(link):
    """A held-out obstacle (a 0.2 mm cube) placed inside a link's shape halfway through the plan: refused
    (`collision`) at the first sample any link reaches it, naming that link, found by point-in-shape tests
    over every sample (clearance 0: only the overlap counts)."""
    loaded = load_task(bundled_task_path("single-stitch"))
    plan = plan_task(loaded)
    row = len(plan.t) // 2
    centre = _link_position(plan, link, row)
    side = 2e-4
    first_row, first_link = _first_link_containing(plan, centre, range(row + 1))
    # the cube touches a shape no earlier than the shape comes within the cube's half-diagonal of its centre
    early_row, early_link = _first_link_containing(plan, centre, range(row + 1), grow=side * np.sqrt(3) / 2)
    data = _data()
    data["environment"] = {"clearance_m": 0.0, "obstacles": [
        {"name": "lamp", "box": {"center_m": centre.tolist(), "size_m": [side, side, side]}}]}
    with pytest.raises(InfeasibleError) as info:
        plan_task(_loaded(data))
    exc = info.value
    assert exc.category == "collision"
    assert early_link == first_link and f"{first_link} and lamp" in exc.message
    assert plan.t[early_row] - 1e-9 <= exc.where.time_s <= plan.t[first_row] + 1e-9
    assert np.linalg.norm(np.subtract(exc.where.point_m, centre)) < 1e-3 and exc.where.segment is not None


def _corners(g) -> np.ndarray:
    """(8, 3) corners of a shape's local bounding box, in its own frame."""
    g.geometry.computeLocalAABB()
    lo, hi = np.asarray(g.geometry.aabb_local.min_), np.asarray(g.geometry.aabb_local.max_)
    return np.array([[(lo, hi)[(c >> a) & 1][a] for a in range(3)] for c in range(8)])


def test_the_levers_bound_every_points_speed_joint_by_joint(robot):
    """Eq. C1: at random poses, each joint's column of the velocity of every corner of every robot shape
    (|dp/dq_j| = its distance from joint j's axis, from Pinocchio's Jacobian) is within the shape's lever r_j;
    for two links on joints A < B only joints above A count, and the first joint never moves a height above
    the table."""
    model = CollisionModel(robot, _loaded(_data()).task)
    m, d = robot.model, robot.model.createData()
    rng = np.random.default_rng(22)
    shapes = [g for g in model.geom.geometryObjects if g.parentJoint > 0]
    levers = {g.name: model._shape_levers(model.geom.getGeometryId(g.name)) for g in shapes}
    for _ in range(40):
        q = rng.uniform(-np.pi, np.pi, m.nq)
        pin.computeJointJacobians(m, d, q)
        for g in shapes:
            J = g.parentJoint
            jac = pin.getJointJacobian(m, d, J, pin.LOCAL_WORLD_ALIGNED)
            for x in _corners(g):
                r = d.oMi[J].act(g.placement.act(x)) - d.oMi[J].translation
                speed = np.linalg.norm(jac[:3] + np.cross(jac[3:].T, r).T, axis=0)  # |v| per unit qd_j
                assert np.all(speed <= levers[g.name] + 1e-12)
    for k, pair in enumerate(model.pairs):
        if pair.self_pair:
            a = min(model.geom.geometryObjects[model.geom.collisionPairs[k].first].parentJoint,
                    model.geom.geometryObjects[model.geom.collisionPairs[k].second].parentJoint)
            assert np.all(model.levers[k, :a] == 0.0)
        elif pair.b == "table":
            assert model.levers[k, 0] == 0.0
    q = np.array([0.3, 0.9, -1.4, 1.4, 1.2, -1.0, 0.4, -0.3])
    table = [k for k, p in enumerate(model.pairs) if p.b == "table"]
    turned = q + np.array([1.1, 0, 0, 0, 0, 0, 0, 0])
    assert model.distances(turned)[table] == pytest.approx(model.distances(q)[table], abs=1e-12)


def test_joint_travel_is_eq_c2_across_its_chunks():
    """Q of eq. C2, Q_ij = sum_(l<i) dt_l max(a_lj, a_(l+1)j), a_lj = |qd_lj| + |qdd_lj| dt_l / 2 (the last
    interval's dt for the last sample), written out here, against joint_travel's chunked passes; and Q never
    decreases (S must not, for the search of eq. C3)."""
    from suturecli.planning.collision import TRAVEL_CHUNK, joint_travel

    rng = np.random.default_rng(7)
    for n in (1, 2, TRAVEL_CHUNK, TRAVEL_CHUNK + 1, TRAVEL_CHUNK + 2, 2 * TRAVEL_CHUNK + 77):
        t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))
        qd, qdd = rng.normal(size=(n, 8)), rng.normal(scale=20.0, size=(n, 8))
        for acc in (qdd, None):
            want = np.zeros((n, 8))
            for i in range(1, n):
                dt = t[i] - t[i - 1]
                dt_next = t[i + 1] - t[i] if i + 1 < n else dt
                a0 = np.abs(qd[i - 1]) + (0.0 if acc is None else 0.5 * np.abs(acc[i - 1]) * dt)
                a1 = np.abs(qd[i]) + (0.0 if acc is None else 0.5 * np.abs(acc[i]) * dt_next)
                want[i] = want[i - 1] + dt * np.maximum(a0, a1)
            got = joint_travel(t, qd, acc)
            assert got.shape == (n, 8) and np.allclose(got, want, rtol=1e-12, atol=1e-15)
            assert np.all(np.diff(got, axis=0) >= 0.0)


def test_the_next_check_is_the_first_sample_where_a_margin_may_be_used_up(robot):
    """The two-level search of eq. C3 gives what one search over S of every sample gives."""
    from suturecli.planning.collision import _Advance, joint_travel

    plan = plan_task(load_task(bundled_task_path("tilted-tissue")), collisions=False)
    model = CollisionModel(robot, plan.loaded.task)
    Q = joint_travel(plan.t, plan.qd, plan.qdd)
    advance = _Advance(Q, model.levers)
    S = np.asarray(Q) @ model.levers.T  # (N, pairs)
    rng = np.random.default_rng(3)
    n = len(plan.t)
    for _ in range(200):
        i = int(rng.integers(0, n))
        pairs = rng.choice(len(model.pairs), size=int(rng.integers(1, 12)), replace=False)
        margin = rng.choice([1e-5, 1e-3, 0.02, 0.3, 5.0], size=len(pairs)) * rng.uniform(0.5, 1.5, len(pairs))
        got = advance.next_check(i, pairs, margin)
        want = [max(int(np.searchsorted(S[:, k], S[i, k] + m, side="left")), i + 1) for k, m in zip(pairs, margin)]
        assert np.all(got <= want)  # never later than the exact first sample
        assert np.all(got >= np.array(want) - 1)  # and not earlier but by rounding
    assert np.all(advance.next_check(5, np.array([0, 1]), np.array([-0.01, 0.0])) == 6)  # violated: the next


def _dense(model: CollisionModel, q: np.ndarray) -> np.ndarray:
    """(samples, pairs) the distance of every pair at every sample (the check with nothing skipped)."""
    return np.array([model.distances(x) for x in q])


def _first_violation(model: CollisionModel, D: np.ndarray) -> tuple[int, int] | None:
    bad = np.flatnonzero(((D - model.required) <= 0.0).any(axis=1))
    return None if not len(bad) else (int(bad[0]), int(np.argmin(D[bad[0]] - model.required)))


def _beside(plan, robot, data: dict, link: str, row: int, rows: slice) -> np.ndarray:
    """The centre of a 1 cm cube beside the path of a point of `link` (halfway through `rows`): moved from
    the point, square to its motion, until the arm passes 5-30 mm from it over `rows`."""
    x = _link_position(plan, link, row)
    m, d = robot.model, robot.model.createData()
    frame = m.getFrameId(link)
    pin.framesForwardKinematics(m, d, plan.q[row])
    local = d.oMf[frame].actInv(x)
    pin.framesForwardKinematics(m, d, plan.q[row + 50])
    away = np.cross(d.oMf[frame].act(local) - x, [0.0, 0.0, 1.0])
    away /= np.linalg.norm(away)
    for shift in np.arange(0.02, 0.3, 0.005):
        centre = x + shift * away
        data["environment"] = {"obstacles": [{"name": "lamp", "box": {"center_m": centre.tolist(),
                                                                        "size_m": [0.01, 0.01, 0.01]}}]}
        model = CollisionModel(robot, _loaded(data).task)
        lamp = [k for k, p in enumerate(model.pairs) if p.b == "lamp"]
        closest = min(min(model.pair_distances(y, lamp)) for y in plan.q[rows])
        if 0.005 < closest < 0.03:
            return centre
    raise AssertionError(f"no place beside {link}'s path")


@pytest.mark.parametrize("link", ["link_4", "flange", "instrument_base"])
def test_skipping_samples_misses_nothing_a_dense_check_finds(robot, link):
    """Held-out obstacles (a 1 cm cube beside the path of the link halfway through the plan): on 2000
    samples of the plan around it, the sweep and a check of every pair at every sample agree, with the
    clearance set 0.1 mm below the cube's closest approach (clear: the same closest pair and distance) and
    0.1 mm above it (refused: the same first sample and pair)."""
    plan = plan_task(load_task(bundled_task_path("single-stitch")))
    row = len(plan.t) // 2
    rows = slice(row - 1000, row + 1000)
    t, q, qd, qdd = plan.t[rows], plan.q[rows], plan.qd[rows], plan.qdd[rows]
    data = _data()
    centre = _beside(plan, robot, data, link, row, rows)

    def model_with(clearance: float) -> CollisionModel:
        data["environment"] = {"clearance_m": clearance, "obstacles": [
            {"name": "lamp", "box": {"center_m": centre.tolist(), "size_m": [0.01, 0.01, 0.01]}}]}
        return CollisionModel(robot, _loaded(data).task)

    base = model_with(0.0)
    D = _dense(base, q)
    lamp = [k for k, p in enumerate(base.pairs) if p.b == "lamp"]
    closest = float(D[:, lamp].min())
    for clearance in (closest - 1e-4, closest + 1e-4):
        model = model_with(clearance)
        result = sweep(model, t, q, qd, qdd)
        assert result.violation == _first_violation(model, D)
        if clearance < closest:
            assert result.violation is None
            k = int(np.argmin(D.min(axis=0) + np.where(model.is_self, np.inf, 0.0)))
            assert result.scene.distance_m == pytest.approx(D[:, k].min(), abs=1e-6)  # GJK's tolerance
            assert result.scene.pair == (model.pairs[k].a, model.pairs[k].b) and model.pairs[k].b == "lamp"
            assert result.checked < len(t) / 4  # and it skipped most samples
        else:
            assert result.violation is not None and model.pairs[result.violation[1]].b == "lamp"


def test_a_pose_folding_the_arm_onto_itself_is_refused(robot):
    """Closing the elbow to q3 = 2.6 rad with q5 = 90 deg brings the tool down onto the base: the sweep stops
    at the first sample where a pair of links overlaps, and every sample before it is clear (dense check)."""
    data = _data()
    data["environment"] = {"table_z_m": -2.5}  # the table out of the way: only the arm itself
    model = CollisionModel(robot, _loaded(data).task)
    q0 = np.array([0.0, 0.0, 0.0, 0.0, 1.57, 0.0, 0.0, 0.0])
    q1 = q0.copy()
    q1[2] = 2.6  # elbow closed: the forearm comes back over the upper arm
    path = q0 + np.linspace(0.0, 1.0, 500)[:, None] * (q1 - q0)
    t = np.linspace(0.0, 5.0, 500)
    result = sweep(model, t, path, np.tile((q1 - q0) / 5.0, (500, 1)))
    assert result.violation is not None
    i, k = result.violation
    assert model.pairs[k].self_pair and {model.pairs[k].a, model.pairs[k].b} == {"link_0", "flange"}
    assert model.distances(path[i])[k] <= 0.0
    assert all(model.distances(q).min() > 0.0 for q in path[:i])


def test_the_patient_defaults_to_a_box_around_the_body():
    task = load_task(bundled_task_path("single-stitch")).task
    box = patient_box(task)
    assert box.center_m[:2] == pytest.approx(task.trocar[:2])
    assert box.size_m[0] == pytest.approx(2 * (task.body.radius_m + 0.03))
    assert box.center_m[2] + box.size_m[2] / 2 == pytest.approx(task.trocar[2])  # the wall
    assert box.center_m[2] - box.size_m[2] / 2 == pytest.approx(task.environment.table_z_m)


@pytest.mark.parametrize("env, named", [
    ({"table_z_m": 0.06}, "environment.table_z_m"),
    ({"patient": {"box": {"center_m": [0.0, 0.0, 0.1], "size_m": [0.1, 0.1, 0.1]}}}, "environment.patient.box"),
    ({"obstacles": [{"cylinder": {"center_m": [0.7, 0.0, 0.3], "radius_m": 0.02, "length_m": 0.5}}]},
     "environment.obstacles[0]"),
    ({"obstacles": [{"box": {"center_m": [0.0, 0.0, 1.0], "size_m": [0.1, 0.0, 0.1]}}]},
     "environment.obstacles.0.box" ),
    ({"clearence_m": 0.02}, "clearance_m"),
])
def test_bad_environments_are_one_line_each(env, named, tmp_path):
    from typer.testing import CliRunner

    from suturecli.cli import app

    data = _data()
    data["environment"] = env
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(data))
    result = CliRunner().invoke(app, ["check", str(path)])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.output
    assert named.replace(".0.", "[0].") in lines[0] or named in lines[0]


def test_ports_reports_collision_as_the_reason(tmp_path):
    """An obstacle over part of the wall: the ports under it are refused with reason `collision`."""
    from suturecli.ports.mapping import PortsOptions, run_ports

    data = _data()
    data["environment"] = {"obstacles": [{"name": "drape clamp", "box": {"center_m": [0.62, 0.0, 0.33],
                                                                          "size_m": [0.06, 0.3, 0.02]}}]}
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(data))
    result = run_ports(path, PortsOptions(radius_m=0.04, step_m=0.04, workers=1))
    reasons = {r.reason for r in result.rows}
    assert "collision" in reasons
    assert any(r.feasible for r in result.rows) or reasons != {"collision"}


def test_sim_contacts_empty_on_the_task_and_found_with_an_obstacle_in_the_way(robot):
    """The simulated motion of the bundled task touches nothing; with a box where link_4 is (placed in the
    scene after planning), PyBullet reports link_4 against it."""
    from suturecli.sim.config import resolve_settings
    from suturecli.sim.runner import run_sim

    loaded = load_task(bundled_task_path("tilted-tissue"))
    data = copy.deepcopy(loaded.task.model_dump(mode="python"))
    data["motion"]["stitch_duration_s"] = 2.0
    data["docking"]["speed_m_s"] = 0.1
    short = _loaded({**data, "name": "short"})
    plan = plan_task(short)
    settings = resolve_settings(short, plan, False)
    clean = run_sim(plan, settings)
    assert clean.diverged is None and clean.collisions == []
    centre = _link_position(plan, "link_4", len(plan.t) // 2)
    data["environment"]["obstacles"] = [{"name": "lamp", "box": {"center_m": centre.tolist(),
                                                                  "size_m": [0.03, 0.03, 0.03]}}]
    plan.loaded = _loaded({**data, "name": "short"})
    hit = run_sim(plan, settings)
    assert any(c["link"] == "link_4" and c["body"] == "lamp" and c["depth_m"] > 0.0 for c in hit.collisions)
    assert {c["body"] for c in hit.collisions} == {"lamp"}  # the lamp only (link_5 may pass through it too)


def test_the_approach_avoids_or_refuses_an_obstacle_on_the_direct_route(robot):
    """An obstacle where link_4 passes halfway along the direct PTP move from an upright arm to the dock pose:
    `suture run` takes another route that is clear of it, or refuses before motion with `collision`."""
    from suturecli.model.kinematics import Kinematics
    from suturecli.planning.approach import ptp_path, route_collision, safe_route

    loaded = load_task(bundled_task_path("single-stitch"))
    plan = plan_task(loaded)
    q_now = np.zeros(8)  # upright
    direct = ptp_path(q_now, plan.q[0])
    plan.q = direct  # _link_position reads plan.q: the middle of the direct move
    centre = _link_position(plan, "link_4", len(direct) // 2)
    data = _data()
    data["environment"] = {"obstacles": [{"name": "lamp", "box": {"center_m": centre.tolist(),
                                                                   "size_m": [0.05, 0.05, 0.05]}}]}
    blocked = _loaded(data)
    kin = Kinematics(robot)
    model = CollisionModel(robot, blocked.task)
    try:
        route = safe_route(kin, blocked, q_now, direct[-1])
    except InfeasibleError as exc:
        assert exc.category == "collision" and "lamp" in exc.message and exc.where.segment == "approach"
        return
    assert route.description != "direct"
    assert route_collision(model, route) is None
