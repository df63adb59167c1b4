"""Reading an emulator's `--record` (what the arm and the wrist actually did): when each stopped moving."""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..model.kinematics import Kinematics

STILL_RAD = 1e-6  # joint changes below this between record rows are no motion


def read_record(path: Path | str) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], q (N, 8) [rad]) of an emulator record `t_s,q1..q8`."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], data[:, 1:9]


def last_motion_s(t: np.ndarray, q: np.ndarray, after_s: float = -np.inf) -> float:
    """Time of the last record row at which any of the joint columns q still changed (>= after_s)."""
    moving = np.abs(np.diff(q, axis=0)).max(axis=1) > STILL_RAD
    idx = np.flatnonzero(moving & (t[1:] >= after_s))
    return float(t[idx[-1] + 1]) if len(idx) else float(after_s)


class StopReport(NamedTuple):
    """How the arm and the wrist came to rest after an event (a killed control PC)."""

    wrist_stop_s: float  # last wrist (q7, q8) motion [s, record time]
    arm_stop_s: float  # last arm (q1..q6) motion
    arm_after_wrist_s: float  # arm_stop_s - wrist_stop_s
    jaw_travel_after_wrist_m: float  # jaw-tip path length after the wrist stopped


def stop_report(kin: Kinematics, t: np.ndarray, q: np.ndarray, event_s: float) -> StopReport:
    """When the wrist and the arm last moved after `event_s`, and how far the jaw tip went once the wrist stood."""
    wrist = last_motion_s(t, q[:, 6:8], event_s)
    arm = last_motion_s(t, q[:, :6], event_s)
    after = t >= wrist
    jaw = np.array([kin.pose(row).p_base_jaw for row in q[after]])
    travel = float(np.linalg.norm(np.diff(jaw, axis=0), axis=1).sum()) if len(jaw) > 1 else 0.0
    return StopReport(wrist, arm, arm - wrist, travel)


class KillTrial(NamedTuple):
    """One dead-control-PC trial: `suture run` killed with SIGKILL at plan time `kill_plan_s`."""

    kill_plan_s: float
    kill_record_s: float  # emulator time of the kill
    report: StopReport
    log_rows: int  # run.csv rows written before the kill (nothing is lost)


def kill_trial(task: Path, emu, out: Path, kill_plan_s: float, settle_s: float = 1.5,
               timeout_s: float = 120.0) -> KillTrial:
    """Run `suture run TASK` against the running emulator `emu` (127.0.0.1) and SIGKILL it at plan time kill_plan_s.

    The kill moment is read from run.csv as the run writes it. The emulator keeps running for settle_s of
    wall time so its record shows the arm and the wrist coming to rest; returns when they have.
    """
    import signal
    import subprocess
    import sys
    import time

    exe = str(Path(sys.executable).with_name("suture"))
    cmd = [exe, "run", str(task), "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port), "--modbus-port",
           str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--yes", "--out", str(out)]
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    errors = Path(out).parent / f"{Path(out).name}.stderr"  # beside the run's folder: its error line, if it ends
    with errors.open("w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
    log = Path(out) / "run.csv"
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.005)
            last = _last_line(log)  # only the file's tail: reading it whole each poll would load the emulator
            if last is None:
                continue
            cells = last.split(",")
            if len(cells) > 2 and cells[1] != "approach" and float(cells[2]) >= kill_plan_s:
                os.kill(proc.pid, signal.SIGKILL)
                killed_at = emu.now()
                break
        else:
            said = " ".join(errors.read_text().split())[-400:] if proc.poll() is not None else "still running"
            raise RuntimeError(f"suture run ended (or timed out) before plan t = {kill_plan_s} s: {said}")
    finally:
        if proc.poll() is None and time.monotonic() >= deadline:
            proc.kill()
        proc.wait(10)
    rows = len(log.read_text().splitlines()) - 1
    time.sleep(settle_s)
    t, q = read_record(emu.record_path)
    return KillTrial(kill_plan_s, killed_at, stop_report(Kinematics(emu.robot), t, q, killed_at), rows)


def _last_line(path: Path) -> str | None:
    """The last complete data row of a CSV being written (None before the first)."""
    try:
        with path.open("rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - 4096))
            tail = fh.read().decode("utf-8", errors="replace")
    except FileNotFoundError:
        return None
    lines = tail.split("\n")[:-1]  # the part after the last newline may be a row being written
    if size <= 4096 and len(lines) < 2:  # the header alone
        return None
    return lines[-1] if lines else None


class RecordErrors(NamedTuple):
    """A record compared with the plan it executed (time-aligned at the path's start, plus a fitted delay)."""

    delay_s: float  # constant lag of the arm behind the plan that fits the record best
    tip_error_max_m: float
    tip_error_rms_m: float
    rcm_error_max_m: float  # where the instrument is in the body (its centre line to the trocar)
    rows: int


def record_errors(plan, t: np.ndarray, q: np.ndarray, t_start: float, stride: int = 1) -> RecordErrors:
    """Tip and RCM error of a record against `plan`, whose path started at record time t_start.

    A servo arm follows its command a few milliseconds late; the delay (0..50 ms, 1 ms grid) that
    minimises the RMS tip error is fitted and reported, so the tip error is the path error, not the lag.
    """
    from ..model.kinematics import pose_rcm_error
    from ..planning.body import BodyMonitor

    kin = Kinematics(plan.robot)
    monitor = BodyMonitor(plan.loaded.task)
    T = float(plan.t[-1] - plan.t[0])
    on = (t >= t_start) & (t <= t_start + T + 0.1)
    tt, qq = t[on][::stride], q[on][::stride]
    poses = [kin.pose(row) for row in qq]
    tip = np.array([p.p_base_jaw + p.R_base_jaw @ plan.tip_in_jaw for p in poses])
    rcm = max((pose_rcm_error(p, plan.trocar) for p in poses if monitor.in_body(p)), default=0.0)
    t_plan = plan.t - plan.t[0]
    best = None
    for delay in np.arange(0.0, 0.0505, 0.001):
        tp = np.clip(tt - t_start - delay, 0.0, T)
        tip_d = np.stack([np.interp(tp, t_plan, plan.tip_d[:, k]) for k in range(3)], axis=1)
        err = np.linalg.norm(tip - tip_d, axis=1)
        rms = float(np.sqrt(np.mean(err * err)))
        if best is None or rms < best[2]:
            best = (float(delay), float(err.max()), rms)
    return RecordErrors(best[0], best[1], best[2], float(rcm), len(tt))
