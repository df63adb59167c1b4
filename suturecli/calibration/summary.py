"""Calibration results as JSON-ready summaries and as the lines the terminal shows."""

from __future__ import annotations

from typing import Any

import numpy as np

from .pivot import PivotFit
from .trocar import TrocarFit
from .wrist import DISC_COLUMNS, WristZeroFit


def _r(v: np.ndarray | float, digits: int = 9) -> Any:
    return np.round(np.asarray(v, dtype=float), digits).tolist()


def trocar_summary(fit: TrocarFit, problems: list[str]) -> dict[str, Any]:
    """JSON object of a trocar fit (SI units; poses numbered from 1)."""
    return {
        "command": "calibrate trocar",
        "trocar_m": _r(fit.trocar_m),
        "rms_m": round(fit.rms_m, 9),
        "max_m": round(fit.max_m, 9),
        "worst_pose": fit.worst_pose + 1,
        "distances_m": _r(fit.distances_m),
        "n_poses": fit.n_poses,
        "spread_deg": round(fit.spread_deg, 4),
        "eigenvalues": _r(fit.eigenvalues, 6),
        "condition": round(fit.condition, 3),
        "sigma_m": _r(fit.sigma_m),
        "sigma_max_m": round(fit.sigma_max_m, 9),
        "shaft_fraction": _r(fit.lam, 4),
        "ok": not problems,
        "problems": problems,
    }


def trocar_lines(s: dict[str, Any]) -> list[str]:
    """Terminal lines of a trocar summary (mm and deg for people)."""
    x, y, z = (v * 1e3 for v in s["trocar_m"])
    sx, sy, sz = (v * 1e3 for v in s["sigma_m"])
    eig = s["eigenvalues"]
    return [
        f"trocar        [{s['trocar_m'][0]:.5f}, {s['trocar_m'][1]:.5f}, {s['trocar_m'][2]:.5f}] m (base frame)",
        (
            f"              = ({x:.2f}, {y:.2f}, {z:.2f}) mm, 1-sigma ({sx:.3f}, {sy:.3f}, {sz:.3f}) mm, "
            f"worst direction {s['sigma_max_m'] * 1e3:.3f} mm"
        ),
        (
            f"line distance RMS {s['rms_m'] * 1e3:.3f} mm, worst {s['max_m'] * 1e3:.3f} mm (pose {s['worst_pose']}), "
            f"{s['n_poses']} poses"
        ),
        (
            f"constraint    shaft directions span {s['spread_deg']:.1f} deg; normal matrix eigenvalues "
            f"{eig[0]:.3g} / {eig[1]:.3g} / {eig[2]:.3g}, condition {s['condition']:.1f}"
        ),
    ]


def pivot_summary(fit: PivotFit, problems: list[str]) -> dict[str, Any]:
    """JSON object of a pivot fit."""
    return {
        "command": "calibrate tip",
        "jaw_tip_offset_m": _r(fit.tip_offset_m),
        "pivot_m": _r(fit.pivot_m),
        "rms_m": round(fit.rms_m, 9),
        "max_m": round(fit.max_m, 9),
        "worst_pose": fit.worst_pose + 1,
        "residuals_m": _r(fit.residuals_m),
        "n_poses": fit.n_poses,
        "rotation_spread_deg": round(fit.rotation_spread_deg, 3),
        "weakest_rotation_deg": round(fit.weakest_rotation_deg, 3),
        "singular_values": _r(fit.singular_values, 6),
        "condition": round(float(fit.singular_values[0] / fit.singular_values[-1]), 3),
        "sigma_tip_m": _r(fit.sigma_tip_m),
        "sigma_pivot_m": _r(fit.sigma_pivot_m),
        "ok": not problems,
        "problems": problems,
    }


def pivot_lines(s: dict[str, Any]) -> list[str]:
    """Terminal lines of a pivot summary."""
    t = [v * 1e3 for v in s["jaw_tip_offset_m"]]
    st = [v * 1e3 for v in s["sigma_tip_m"]]
    p = s["pivot_m"]
    return [
        (
            f"jaw tip offset [{t[0]:.3f}, {t[1]:.3f}, {t[2]:.3f}] mm in the jaw (yaw-link) frame, "
            f"1-sigma ({st[0]:.3f}, {st[1]:.3f}, {st[2]:.3f}) mm"
        ),
        f"pivot point    [{p[0]:.5f}, {p[1]:.5f}, {p[2]:.5f}] m (base frame)",
        (
            f"residual       RMS {s['rms_m'] * 1e3:.3f} mm, worst {s['max_m'] * 1e3:.3f} mm (pose {s['worst_pose']}), "
            f"{s['n_poses']} poses"
        ),
        (
            f"constraint     orientations span {s['rotation_spread_deg']:.1f} deg, weakest axis "
            f"{s['weakest_rotation_deg']:.1f} deg; condition {s['condition']:.1f}"
        ),
    ]


def wrist_summary(fit: WristZeroFit, counts_per_rad: float, problems: list[str]) -> dict[str, Any]:
    """JSON object of a servo-zero fit."""
    return {
        "command": "calibrate wrist",
        "zero_counts": [int(v) for v in fit.zero_counts],
        "shift_counts": [int(v) for v in fit.shift_counts],
        "shift_deg": _r(np.degrees(fit.shift_counts / counts_per_rad), 4),
        "disc_sd_deg": dict(zip(DISC_COLUMNS, _r(np.degrees(fit.disc_sd_rad), 4))),
        "old_zero_error_deg": dict(zip(("pitch", "yaw", "jaw"), _r(np.degrees(fit.joint_error_rad), 4))),
        "n_records": fit.n_records,
        "ok": not problems,
        "problems": problems,
    }


def wrist_lines(s: dict[str, Any]) -> list[str]:
    """Terminal lines of a servo-zero summary."""
    err = s["old_zero_error_deg"]
    sd = s["disc_sd_deg"]
    return [
        f"zero counts    {s['zero_counts']} (a4..a7; change {s['shift_counts']})",
        (
            f"old zeros      wrist off straight by pitch {err['pitch']:.2f} deg, yaw {err['yaw']:.2f} deg, "
            f"jaw {err['jaw']:.2f} deg"
        ),
        (
            f"repeatability  disc SD a5 {sd['a5']:.3f} deg, a6 {sd['a6']:.3f} deg, a7 {sd['a7']:.3f} deg over "
            f"{s['n_records']} records"
        ),
    ]
