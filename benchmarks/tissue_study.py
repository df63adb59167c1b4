"""Needle-tissue study: kinematic playback of the bundled plans through the model, or (--sim) the real simulation.

Each bundled task is planned, its joints q(t) are turned into jaw poses by forward kinematics, and the
poses are fed to `NeedleTissue.step` at the plan's rate, for the real needle radius = planned (scale 1),
15 % larger (scale 1.15, dragged off its own curve) and `kind: none`. At the end of each throw the
needle is released (the plan assumes it is pulled through and regrasped before the transfer). The
plant's dynamics are not involved: these are the forces of a needle driven exactly as planned.

Prints per task and case: needle_force_max_n, needle_torque_max_nm (about the jaw-tip origin),
tissue_swept_area_m2; then the model's cost per call (median, microseconds) inside the tissue, near it
but outside (full path) and far from it (the O(1) exit), measured on the default task.

With --sim the whole `suture sim` runs instead (PyBullet plant, computed torque with the disturbance
observer, the tissue's wrench on the jaw): per bundled task and case (nominal; needle_radius_scale 1.15;
tissue.model kind none; the observer off; the plant mismatch mass_scale 1.2, joint_damping 0.5, sensor_noise
1e-5; the same with the wrist's damping 0.005) it prints the exit status, needle_force_max_n,
needle_torque_max_nm, tissue_swept_area_m2, the tip and RCM errors over the whole run and within the throws,
and the torque-saturation fraction; then seeded held-out variants of the default task (the sweep machinery:
other throws, needles, tissue tilts) against the limits 0.1..5 N, tip <= 0.1 mm, RCM <= 0.05 mm, exit 0; then
the real-time factor of the default task with the tissue model on and off, run alternately side by side.

Run: python benchmarks/tissue_study.py [--repeats 5]
     python benchmarks/tissue_study.py --sim [--repeats 3] [--part tasks|variants|rtf]
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from suturecli.batch.sweep import apply_values, sweep_values
from suturecli.errors import DivergenceError, InfeasibleError, TaskError
from suturecli.model.kinematics import Kinematics
from suturecli.planning.planner import plan_task
from suturecli.sim.tissue import NeedleTissue, needle_tissue_for_task
from suturecli.spec.resources import bundled_tasks, default_task_path
from suturecli.spec.sweep_model import Sweep
from suturecli.spec.task import unit_normal
from suturecli.spec.task_file import load_task
from suturecli.spec.tissue_params import TissueModel
from suturecli.workflows.sim_job import execute_sim

CASES = (("scale 1.00", TissueModel(), 1.0), ("scale 1.15", TissueModel(), 1.15), ("kind none", TissueModel(kind="none"), 1.0))


def jaw_poses(plan) -> tuple[list[np.ndarray], list[np.ndarray], list[bool]]:
    """Jaw-tip positions and rotations along the plan, and whether each sample ends a throw."""
    kin = Kinematics(plan.robot)
    poses = [kin.pose(q) for q in plan.q]
    kinds = [plan.segments[i].kind for i in plan.segment_of]
    ends = [kinds[k] == "stitch" and (k + 1 == len(kinds) or kinds[k + 1] != "stitch") for k in range(len(kinds))]
    return [p.p_base_jaw for p in poses], [p.R_base_jaw for p in poses], ends


def play(model: NeedleTissue, P, R, ends) -> tuple[float, float, float]:
    """Peak force [N], peak torque [N m] and the swept area [m^2] over one playback."""
    f_max = t_max = 0.0
    for p, rot, end in zip(P, R, ends):
        f, t = model.step(p, rot)
        f_max = max(f_max, math.hypot(*f))
        t_max = max(t_max, math.hypot(*t))
        if end:
            model.release()
    return f_max, t_max, model.swept_area_m2


def cost_us(model: NeedleTissue, P, R, normal: np.ndarray, repeats: int) -> dict[str, float]:
    """Median cost of one call [us] by where the needle is, over `repeats` playbacks."""
    buckets: dict[str, list[int]] = {"inside": [], "near, outside": [], "far (O(1) exit)": []}
    lift = 0.1 * normal  # far above the tissue
    clock = time.perf_counter_ns
    for _ in range(repeats):
        model.reset()
        for p, rot in zip(P, R):
            t0 = clock()
            model.step(p, rot)
            dt = clock() - t0
            buckets["inside" if model.inside_length_m > 0.0 else "near, outside"].append(dt)
        model.reset()
        far = [p + lift for p in P]
        for p, rot in zip(far, R):
            t0 = clock()
            model.step(p, rot)
            buckets["far (O(1) exit)"].append(clock() - t0)
    return {k: statistics.median(v) / 1e3 for k, v in buckets.items() if v}


MISMATCH = {"mass_scale": 1.2, "joint_damping": 0.5, "sensor_noise": 1e-5}
SIM_CASES = (  # (label, tissue.model, sim overrides)
    ("nominal", {}, {}),
    ("scale 1.15", {}, {"needle_radius_scale": 1.15}),
    ("kind none", {"kind": "none"}, {}),
    ("observer off", {}, {"observer_rad_s": 0.0}),
    ("mismatch", {}, MISMATCH),
    ("mismatch, wrist 0.005", {}, {**MISMATCH, "joint_damping": [0.5] * 6 + [0.005] * 2}),
)
HELD_OUT = {"mode": "random", "samples": 8, "seed": 12, "parameters": {
    "tissue_tilt_x_deg": {"min": -15.0, "max": 15.0}, "tissue_tilt_y_deg": {"min": -15.0, "max": 15.0},
    "stitch_rotation_deg": {"min": -60.0, "max": 60.0}, "needle_radius_m": {"min": 0.0115, "max": 0.015}}}
LIMITS = {"force_n": (0.1, 5.0), "tip_m": 1e-4, "rcm_m": 5e-5}  # the first bullet of issue 12


def _with_tissue(path: Path, folder: Path, model: dict) -> Path:
    """The task file with tissue.model replaced (the same file when model is empty)."""
    if not model:
        return path
    data = yaml.safe_load(path.read_text())
    data.setdefault("tissue", {})["model"] = model
    out = folder / f"{path.stem}-{'-'.join(str(v) for v in model.values())}.yaml"
    out.write_text(yaml.safe_dump(data))
    return out


def _throw_errors(folder: Path) -> tuple[float, float]:
    """Largest tip error and RCM error [m] over the rows of the throws (phase `suture`) in sim.csv."""
    with open(folder / "sim.csv") as fh:
        rows = list(csv.reader(fh))
    h = rows[0]
    i_tip, i_rcm = h.index("tip_error_m"), h.index("rcm_error_m")
    throw = [r for r in rows[1:] if r[-1] == "suture"]
    return max(float(r[i_tip]) for r in throw), max(float(r[i_rcm]) for r in throw)


def _sim(path: Path, out: Path, **overrides) -> dict:
    """execute_sim that returns the summary also for a diverged run, with the throws' errors added."""
    try:
        s = execute_sim(path, out, figures=False, **overrides)
    except DivergenceError as exc:
        s = exc.summary
    s["throw_tip_m"], s["throw_rcm_m"] = _throw_errors(out)
    return s


SIM_HEADER = (f"{'task':16s} {'case':22s} {'exit':>4s} {'force_max_n':>11s} {'torque_max_nm':>13s} "
              f"{'swept_area_m2':>13s} {'tip_um':>8s} {'rcm_um':>7s} {'throw_tip_um':>12s} {'throw_rcm_um':>12s} "
              f"{'saturated':>9s}")


def _row(task: str, case: str, s: dict) -> str:
    return (f"{task:16s} {case:22s} {0 if s['ok'] else 1:4d} {s['needle_force_max_n']:11.3f} "
            f"{s['needle_torque_max_nm']:13.4f} {s['tissue_swept_area_m2']:13.3e} {s['tip_error_max_m'] * 1e6:8.1f} "
            f"{s['rcm_error_max_m'] * 1e6:7.1f} {s['throw_tip_m'] * 1e6:12.1f} {s['throw_rcm_m'] * 1e6:12.1f} "
            f"{s['torque_saturation_fraction']:9.3f}")


def _within_limits(s: dict) -> bool:
    lo, hi = LIMITS["force_n"]
    return (s["ok"] and lo <= s["needle_force_max_n"] <= hi and s["tip_error_max_m"] <= LIMITS["tip_m"]
            and s["rcm_error_max_m"] <= LIMITS["rcm_m"])


def sim_study(parts: list[str], repeats: int) -> None:
    """The --sim study: bundled tasks x cases, held-out variants, real-time factor with the tissue on and off."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if "tasks" in parts:
            print(SIM_HEADER)
            for path in bundled_tasks():
                for label, model, overrides in SIM_CASES:
                    s = _sim(_with_tissue(path, folder, model), folder / "run", **overrides)
                    print(_row(path.stem, label, s), flush=True)
        if "variants" in parts:
            _held_out(folder)
        if "rtf" in parts:
            _realtime(folder, repeats)


def _held_out(folder: Path) -> None:
    """Seeded random variants of the default task (sweep machinery), each against the first bullet's limits."""
    path = default_task_path()
    data = yaml.safe_load(path.read_text())
    task = load_task(path).task
    print(f"held-out variants of {path.stem} (limits: force {LIMITS['force_n'][0]:g}..{LIMITS['force_n'][1]:g} N, "
          f"tip <= {LIMITS['tip_m'] * 1e3:g} mm, RCM <= {LIMITS['rcm_m'] * 1e3:g} mm, exit 0)")
    print(SIM_HEADER + "  values")
    for i, values in enumerate(sweep_values(Sweep.model_validate(HELD_OUT))):
        variant = folder / f"variant-{i}.yaml"
        variant.write_text(yaml.safe_dump(apply_values(data, task, values)))
        shown = " ".join(f"{k}={v:.4g}" for k, v in values.items())
        try:
            s = _sim(variant, folder / "run")
        except (TaskError, InfeasibleError) as exc:  # the planner cannot do this variant: not a sim result
            print(f"{'variant ' + str(i):16s} {'infeasible plan':22s} {exc}  {shown}")
            continue
        verdict = "within" if _within_limits(s) else "OUTSIDE"
        print(f"{_row('variant ' + str(i), verdict, s)}  {shown}", flush=True)


def _realtime(folder: Path, repeats: int) -> None:
    """Real-time factor of the default task with the tissue model on and off, alternating, side by side."""
    on = default_task_path()
    off = _with_tissue(on, folder, {"kind": "none"})
    rtf: dict[str, list[float]] = {"tissue on": [], "tissue off": []}
    for _ in range(repeats):
        for label, path in (("tissue off", off), ("tissue on", on)):
            rtf[label].append(execute_sim(path, folder / "rtf", figures=False)["realtime_factor"])
    med = {k: statistics.median(v) for k, v in rtf.items()}
    best = {k: max(v) for k, v in rtf.items()}  # the run least disturbed by other work on the machine
    for k, v in rtf.items():
        print(f"realtime_factor {k}: median {med[k]:.1f}, best {best[k]:.1f} (runs: {', '.join(f'{x:.1f}' for x in v)})")
    print(f"realtime_factor on / off: median {med['tissue on'] / med['tissue off']:.3f}, best "
          f"{best['tissue on'] / best['tissue off']:.3f} ({repeats} alternating runs each)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sim", action="store_true", help="run the real simulation instead of the kinematic playback")
    ap.add_argument("--part", choices=("tasks", "variants", "rtf"), action="append",
                    help="with --sim: only these parts (default: all)")
    args = ap.parse_args()
    print(f"load average (1 min): {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if args.sim:
        sim_study(args.part or ["tasks", "variants", "rtf"], args.repeats)
        return
    print(f"{'task':16s} {'case':11s} {'needle_force_max_n':>19s} {'needle_torque_max_nm':>21s} "
          f"{'tissue_swept_area_m2':>21s}")
    for path in bundled_tasks():
        loaded = load_task(path)
        P, R, ends = jaw_poses(plan_task(loaded))
        for label, params, scale in CASES:
            f, t, a = play(needle_tissue_for_task(loaded.task, params, scale), P, R, ends)
            print(f"{loaded.name:16s} {label:11s} {f:19.3f} {t:21.4f} {a:21.3e}")
    loaded = load_task(default_task_path())
    P, R, _ = jaw_poses(plan_task(loaded))
    costs = cost_us(needle_tissue_for_task(loaded.task, TissueModel()), P, R, unit_normal(loaded.task), args.repeats)
    print(f"cost per call, {loaded.name}, median of {args.repeats} playbacks [us]: "
          + "  ".join(f"{k}: {v:.2f}" for k, v in costs.items()))


if __name__ == "__main__":
    main()
