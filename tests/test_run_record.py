"""A run's folder as one record across a stop and its recoveries (workflows/run_record.py, issue 21)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from suturecli.errors import TaskError
from suturecli.hardware.executor import LOG_HEADER
from suturecli.workflows.run_record import ContinuedLog, check_recoverable, read_log, run_folder, with_recovery


def test_runs_without_out_never_share_a_folder(tmp_path, monkeypatch):
    """The first run writes run/, the next run-2, run-3; --recover goes to the newest one."""
    monkeypatch.chdir(tmp_path)
    first = run_folder(None, "t", recover=False)
    assert str(first) == "suture-out/t/run"
    first.mkdir(parents=True)
    assert run_folder(None, "t", recover=False) == first  # an empty folder holds no run yet
    (first / "run.csv").write_text("t_s\n0\n")
    second = run_folder(None, "t", recover=False)
    assert str(second) == "suture-out/t/run-2"
    second.mkdir()
    (second / "summary.json").write_text("{}")
    assert str(run_folder(None, "t", recover=False)) == "suture-out/t/run-3"
    assert run_folder(None, "t", recover=True) == second
    assert run_folder(tmp_path / "x", "t", recover=True) == tmp_path / "x"  # --out is exactly that folder


@pytest.mark.parametrize("summary", [{"completed": True}, {"completed": False, "recover": {"completed": True}}])
def test_a_recovery_is_not_appended_to_a_completed_or_recovered_run(tmp_path, summary):
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(TaskError, match="a recovery is not appended to it"):
        check_recoverable(tmp_path)
    (tmp_path / "summary.json").write_text(json.dumps({"completed": False, "stop_cause": "rcm"}))
    check_recoverable(tmp_path)  # a stopped run: fine


def test_the_recovery_continues_t_s(tmp_path):
    """Rows appended by a recovery carry t_s after the stopped run's last row (never backwards)."""
    path = tmp_path / "run.csv"
    row = ["0.0", "suture", *["0"] * (len(LOG_HEADER) - 2)]
    path.write_text(",".join(LOG_HEADER) + "\n" + "\n".join(",".join([f"{t}", *row[1:]]) for t in (0.0, 1.0, 7.5))
                    + "\n")
    with ContinuedLog(path, LOG_HEADER) as log:
        for t in (0.0, 0.01, 0.02):
            log.write([t, "recover", *[0.0] * (len(LOG_HEADER) - 2)])
    t_s = read_log(path)["t_s"].astype(float)
    assert len(t_s) == 6 and np.all(np.diff(t_s) > 0) and t_s[3] >= 7.5
    assert log.first_t_s == pytest.approx(t_s[3])


def test_the_stopped_run_keeps_its_summary_and_gains_recover(tmp_path):
    """Top-level keys of the stopped run stay (ok false, completed false, cause, time); the recovery is `recover`."""
    stopped = {"task": "t", "command": "run", "ok": False, "completed": False, "stop_cause": "joint_stuck",
               "stop_time_s": 12.5}
    (tmp_path / "summary.json").write_text(json.dumps(stopped))
    first = with_recovery(tmp_path, "t", {"completed": False, "stop_cause": "rcm"})
    assert {k: first[k] for k in stopped} == stopped and first["recover"]["stop_cause"] == "rcm"
    (tmp_path / "summary.json").write_text(json.dumps(first))
    second = with_recovery(tmp_path, "t", {"completed": True})
    assert second["recover"] == {"completed": True} and second["earlier_recoveries"] == [{"completed": False,
                                                                                          "stop_cause": "rcm"}]
    assert second["ok"] is False and second["completed"] is False  # the run itself did not complete


def test_a_killed_run_without_summary_is_rebuilt_from_its_log(tmp_path):
    """A process killed mid-run leaves run.csv only: the record says so, with the last logged time."""
    (tmp_path / "run.csv").write_text(",".join(LOG_HEADER) + "\n" + ",".join(["3.25", "suture",
                                      *["0"] * (len(LOG_HEADER) - 2)]) + "\n")
    record = with_recovery(tmp_path, "t", {"completed": True})
    assert record["ok"] is False and record["completed"] is False and record["stop_cause"] == "no_summary"
    assert record["stop_time_s"] == 3.25 and record["recover"] == {"completed": True}


def _outcome_on_plan(plan, wall_t, wrist_offset_rad):
    """A completed run that measured the plan's path (every 10th sample), wrist pitch off by wrist_offset_rad."""
    from suturecli.hardware.executor import RunOutcome

    k = slice(None, None, 10)
    q = plan.q[k].copy()
    q[:, 7] += wrist_offset_rad
    n = len(q)
    return RunOutcome(True, None, None, None, [], plan.t[k] - plan.t[0], q, wall_t(n), np.zeros(n), np.zeros(n),
                      100.0, np.zeros(n, bool))


@pytest.mark.parametrize(("gap_s", "named"), [(0.0, False), (0.08, True)])
def test_an_accuracy_miss_names_a_stall_of_the_control_loop(default_plan, gap_s, named):
    """A run whose tip misses its acceptance limit says "this PC stalled" beside the miss when the loop once went
    more than 50 ms without a sample (loop_longest_gap_s in summary.json), and only then."""
    from suturecli.hardware.executor import Endpoints
    from suturecli.workflows.run_job import run_summary

    def wall_t(n):
        t = np.arange(n) * 0.008
        t[n // 2:] += gap_s  # one stall mid-path
        return t

    ep = Endpoints("127.0.0.1", 5890, 502, "127.0.0.1:1503")
    summary = run_summary(default_plan, _outcome_on_plan(default_plan, wall_t, 0.2), ep)
    assert summary["loop_longest_gap_s"] == pytest.approx(max(0.008, 0.008 + gap_s))
    tip = [f for f in summary["failures"] if f.startswith("tip error")]
    assert tip and ("this PC stalled" in tip[0]) == named, summary["failures"]
    clean = run_summary(default_plan, _outcome_on_plan(default_plan, wall_t, 0.0), ep)
    assert clean["ok"] and clean["failures"] == []  # no miss, nothing to name, whatever the gap
