"""Infeasible tasks: exit 1 (not 2), summary.json with `ok: false`, the category and where, and a figure."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.errors import INFEASIBLE_CATEGORIES, InfeasibleError, Where
from suturecli.spec.resources import default_task_path

FIRST = Path(__file__).parent / "first_tasks"
runner = CliRunner()
PNG = b"\x89PNG\r\n\x1a\n"


def _variant(tmp_path: Path, name: str, **sections) -> Path:
    data = yaml.safe_load(default_task_path().read_text())
    for key, value in sections.items():
        data[key] = {**data.get(key, {}), **value} if isinstance(value, dict) else value
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _plan(path: Path, out: Path):
    result = runner.invoke(app, ["plan", str(path), "--out", str(out)])
    assert "Traceback" not in result.output
    return result, json.loads((out / "summary.json").read_text())


def test_a_category_outside_the_fixed_set_is_refused():
    """InfeasibleError only takes the documented categories (their names are a stable interface)."""
    assert {"reach", "wrist_limit", "joint_limit", "singular", "speed", "docking", "tissue"} <= set(
        INFEASIBLE_CATEGORIES)
    with pytest.raises(ValueError, match="unknown infeasibility category"):
        InfeasibleError("x", "too_hard")


def test_an_outer_location_fills_only_what_the_raiser_did_not_know():
    """locate() adds the segment and throw but keeps the waypoint the inner solver set."""
    exc = InfeasibleError("x", "reach", Where(waypoint=3)).locate(segment="stitch 2", stitch=2, waypoint=9)
    assert (exc.where.segment, exc.where.stitch, exc.where.waypoint) == ("stitch 2", 2, 3)


def test_wrist_limit_exits_1_with_summary_and_figure(tmp_path):
    """The wrist beyond 80 deg: exit 1, summary.json ok false with category, where and remedy, and a PNG."""
    result, s = _plan(FIRST / "wrist-limit.yaml", tmp_path / "out")
    assert result.exit_code == 1
    assert s["ok"] is False and s["infeasible_category"] == "wrist_limit"
    w = s["infeasible_where"]
    assert (w["segment"], w["stitch"], w["waypoint"], w["waypoints"]) == ("stitch 1", 1, 0, 400)
    assert "wrist_yaw needs -89.8 deg" in s["infeasible_message"]
    # neither remedy it used to print works (issue 21): the search tried both and says what binds
    assert s["infeasible_remedy"].startswith("no simple change fixes it: the wrist's travel (+-80 deg) binds")
    search = s["infeasible_remedy_search"]
    assert search["found"] is None and 1 <= search["replans"] <= 8
    assert any("grasp_deg" in t for t in search["tried"]) and any("trocar" in t for t in search["tried"])
    assert len(w["point_m"]) == 3 and s["figure"] == "infeasible.png"
    assert (tmp_path / "out" / "infeasible.png").read_bytes()[:8] == PNG
    assert not (tmp_path / "out" / "plan.csv").exists()


def test_out_of_reach_names_the_part_and_how_far(tmp_path):
    """A trocar 1.5 m above the tissue: category reach, the trocar and the millimetres too far."""
    result, s = _plan(FIRST / "trocar-too-high.yaml", tmp_path / "out")
    assert result.exit_code == 1
    assert s["infeasible_category"] == "reach" and "226 mm too far" in s["infeasible_message"]
    assert s["infeasible_where"]["point_m"] == [0.7, 0.0, 1.55]
    assert (tmp_path / "out" / "infeasible.png").read_bytes()[:8] == PNG


def test_too_fast_names_the_time_and_the_duration_needed(tmp_path):
    """A 0.2 s throw: category speed, the plan time of the worst sample, and the duration that would do."""
    path = _variant(tmp_path, "fast", motion={"stitch_duration_s": 0.2})
    result, s = _plan(path, tmp_path / "out")
    assert result.exit_code == 1 and s["infeasible_category"] == "speed"
    assert s["infeasible_where"]["time_s"] > 0.0 and s["infeasible_where"]["segment"] == "stitch 1"
    # the remedy was tried before it was printed, and the value it names does plan
    assert s["infeasible_remedy"].endswith("(checked: the task plans with it)")
    value = float(s["infeasible_remedy"].removeprefix("set motion.stitch_duration_s to ").split()[0])
    again = _variant(tmp_path, "fast-fixed", motion={"stitch_duration_s": value})
    fixed, s2 = _plan(again, tmp_path / "fixed")
    assert fixed.exit_code in (0, 1) and not s2.get("infeasible"), s2.get("infeasible_message")


@pytest.mark.parametrize(("sections", "category", "needle"), [
    ({"trocar": [0.72, 0.0, 0.115]}, "docking", "docking.cannula_m"),
    ({"compensation": {"max_iterations": 1}}, "convergence", "compensation.max_iterations"),
])
def test_other_categories(tmp_path, sections, category, needle):
    """A trocar too low to open the wrist is `docking`; a capped compensation is `convergence`."""
    result, s = _plan(_variant(tmp_path, category, **sections), tmp_path / "out")
    assert result.exit_code == 1 and s["infeasible_category"] == category and needle in result.stderr


def test_the_default_folder_of_an_infeasible_plan_is_its_plan_folder(tmp_path, monkeypatch):
    """Without --out an infeasible plan writes ./suture-out/<task>/plan/summary.json like a feasible one."""
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["plan", str(FIRST / "wrist-limit.yaml"), "--no-figures"])
    assert result.exit_code == 1
    s = json.loads((tmp_path / "suture-out" / "wrist-limit" / "plan" / "summary.json").read_text())
    assert s["command"] == "plan" and "figure" not in s


def test_sim_of_an_infeasible_task_writes_its_sim_folder(tmp_path):
    """suture sim of a task that cannot be planned exits 1 with summary.json in the sim folder."""
    result = runner.invoke(app, ["sim", str(FIRST / "wrist-limit.yaml"), "--out", str(tmp_path / "o")])
    assert result.exit_code == 1
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["command"] == "sim" and s["completed"] is False and s["infeasible_category"] == "wrist_limit"


def test_malformed_input_still_writes_nothing(tmp_path):
    """A typo exits 2 and leaves no folder (infeasible is not malformed)."""
    result = runner.invoke(app, ["plan", str(FIRST / "typos.yaml"), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and not (tmp_path / "o").exists()


def test_a_branch_flip_is_reported_as_one_not_as_a_duration():
    """A joint that turns by a full turn between two waypoints (a branch flip) is named as that, with no
    duration to set (issue 21: a joint_6 flip asked for a 1153 s throw)."""
    from types import SimpleNamespace

    import numpy as np

    from suturecli.model.robot import load_robot
    from suturecli.planning.planner import _check_speed

    robot = load_robot("tm5-700-lnd")
    q = np.zeros((5, 8))
    q[3:, 5] = 2.0 * np.pi  # joint_6 flips by 360 deg between waypoints 2 and 3
    seg = SimpleNamespace(kind="stitch", label="stitch 1", stitch=0, duration_s=6.0, q=q)
    t = np.linspace(0.0, 0.4, 5)
    qd = np.gradient(q, t, axis=0)  # 31 rad/s at the flip: far above joint_6's limit
    with pytest.raises(InfeasibleError) as info:
        _check_speed([seg], t, q, qd, np.zeros(5, dtype=int), robot)
    exc = info.value
    assert exc.category == "speed" and exc.remedy is None
    assert "joint_6 turns by 360 deg between waypoints 2 and 3 (a branch flip" in exc.message
