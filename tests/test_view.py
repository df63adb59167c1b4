"""view.html: written beside a plan's figures and by `suture view`; self-contained (no network), under
20 MB, the joint log embedded exactly; bad folders refused in one line with exit 2."""

from __future__ import annotations

import base64
import csv
import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from suturecli.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def plan_folder(tmp_path_factory, default_task_path):
    from suturecli.workflows.plan_job import execute_plan

    out = tmp_path_factory.mktemp("view") / "plan"
    execute_plan(default_task_path, out, figures=True)
    return out


def page_data(path):
    text = path.read_text(encoding="utf-8")
    blob = re.search(r'<script id="suture-data" type="application/json">(.*?)</script>', text, re.DOTALL).group(1)
    return text, json.loads(blob.replace("<\\/", "</"))


def csv_joints(path):
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["t_s"]) for r in rows])
    q = np.array([[float(r[f"q{i}"]) for i in range(1, 9)] for r in rows])
    return t, q, [r["phase"] for r in rows]


def test_plan_writes_a_self_contained_view(plan_folder):
    """`plan` (figures on) writes view.html: no external script, link or URL fetch; under 20 MB."""
    path = plan_folder / "view.html"
    assert path.is_file()
    assert path.stat().st_size < 20e6
    text, _ = page_data(path)
    assert not re.search(r"<script[^>]+src=", text)
    assert not re.search(r"<link[^>]+href=", text)
    assert "window.sutureView" in text


def test_view_embeds_every_joint_row_exactly(plan_folder):
    """The page's q(t) is plan.csv's, bit for bit, with time from the first row; phases as runs of the CSV."""
    _, data = page_data(plan_folder / "view.html")
    t, q, phase = csv_joints(plan_folder / "plan.csv")
    shipped_t = np.frombuffer(base64.b64decode(data["t"]), dtype="<f8")
    shipped_q = np.stack([np.frombuffer(base64.b64decode(c), dtype="<f8") for c in data["q"]], axis=1)
    np.testing.assert_array_equal(shipped_t, t - t[0])
    np.testing.assert_array_equal(shipped_q, q)
    assert data["duration_s"] == pytest.approx(t[-1] - t[0])
    names = [p["name"] for p in data["phases"]]
    assert names == [p for k, p in enumerate(phase) if k == 0 or phase[k - 1] != p]
    assert {"insert", "suture", "retract"} <= set(names)


def test_view_robot_chain_matches_pinocchio(plan_folder, robot):
    """The page's chain, composed as the page does (oMi = oMi[parent] M_j R(axis, q_j)), puts the jaw tip where
    Pinocchio does, for a logged configuration."""
    import pinocchio as pin

    _, data = page_data(plan_folder / "view.html")
    _, q, _ = csv_joints(plan_folder / "plan.csv")
    qk = q[len(q) // 2]
    oMi = [np.eye(4)]
    for j in data["robot"]["joints"]:
        R = np.eye(4)
        R[:3, :3] = pin.AngleAxis(qk[j["iq"]], np.array(j["axis"])).matrix()
        oMi.append(oMi[j["parent"]] @ np.array(j["M"]).reshape(4, 4) @ R)
    f = data["robot"]["frames"]["jaw_tip"]
    tip = (oMi[f["joint"]] @ np.array(f["M"]).reshape(4, 4))[:3, 3]
    data_pin = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data_pin, qk)
    expected = data_pin.oMf[robot.model.getFrameId("jaw_tip")].translation
    np.testing.assert_allclose(tip, expected, atol=1e-12)
    assert len(data["robot"]["shapes"]) == 11  # every visual of the URDF (all primitives)


def test_suture_view_rewrites_the_page(plan_folder):
    (plan_folder / "view.html").unlink()
    result = runner.invoke(app, ["view", str(plan_folder)])
    assert result.exit_code == 0, result.output
    assert (plan_folder / "view.html").is_file()


def test_suture_view_refuses_bad_folders(tmp_path):
    result = runner.invoke(app, ["view", str(tmp_path / "missing")])
    assert result.exit_code == 2
    assert result.output.strip() == f"error: DIR: {tmp_path / 'missing'} is not a folder"
    result = runner.invoke(app, ["view", str(tmp_path)])
    assert result.exit_code == 2 and "holds none of run.csv, sim.csv, plan.csv" in result.output
    (tmp_path / "plan.csv").write_text("t_s,q1\n0,0\n")
    result = runner.invoke(app, ["view", str(tmp_path)])
    assert result.exit_code == 2 and "missing column q2" in result.output


def test_suture_view_needs_the_task_of_a_custom_folder(plan_folder, tmp_path):
    """A summary naming no bundled task: one line pointing at --task; nothing already in the folder lost."""
    folder = tmp_path / "custom"
    folder.mkdir()
    (folder / "plan.csv").write_bytes((plan_folder / "plan.csv").read_bytes())
    summary = json.loads((plan_folder / "summary.json").read_text())
    (folder / "summary.json").write_text(json.dumps({**summary, "task": "my-own-task"}))
    result = runner.invoke(app, ["view", str(folder)])
    assert result.exit_code == 2
    assert "names task 'my-own-task', not a bundled task; give its task file with --task" in result.output
    assert sorted(p.name for p in folder.iterdir()) == ["plan.csv", "summary.json"]


def test_export_without_the_ros_extra_is_one_line(plan_folder, monkeypatch):
    """Without mcap-ros2-support: exit 2, one line naming the extra, nothing written."""
    import sys

    monkeypatch.setitem(sys.modules, "mcap_ros2.writer", None)
    result = runner.invoke(app, ["export", str(plan_folder), "--mcap"])
    assert result.exit_code == 2
    assert result.output.strip() == ("error: --mcap needs the optional packages mcap and mcap-ros2-support: "
                                     "pip install 'suturecli[ros]'")
    assert not (plan_folder / "replay.mcap").exists()
