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
    dense = min(float(model.distances(q)[scene].min()) for q in plan.q[::5])
    assert plan.clearance.scene.distance_m <= dense + 1e-9
    assert plan.clearance.scene.distance_m >= dense - 2e-4  # between the dense pass's samples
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
