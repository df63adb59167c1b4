"""Accuracy study of the trocar and pivot calibrations on synthetic URDF data (the figures in the docs).

`python -m suturecli.calibration.study` fits many seeded noisy pose sets and prints the error
distribution against the known truth, next to the 1-sigma the fit itself reports.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..model.kinematics import Kinematics
from ..model.robot import load_robot
from ..spec.resources import DEFAULT_ROBOT
from . import synthetic as syn
from .procedures import calibrate_tip, calibrate_trocar

TRUE_TIP_M = (0.0004, -0.0003, 0.0108)


def trocar_errors(n_sets: int, poses: int, cone_deg: float, noise_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """(error [m], reported worst-direction 1-sigma [m]) of n_sets seeded trocar calibrations."""
    kin = Kinematics(load_robot(DEFAULT_ROBOT))
    truth = np.array(syn.TROCAR_M)
    err, sig = [], []
    for seed in range(n_sets):
        rng = np.random.default_rng(seed)
        q = syn.trocar_joint_sets(kin, truth, syn.default_axis(), poses, cone_deg, rng)
        s = calibrate_trocar(kin, syn.add_joint_noise(q, math.radians(noise_deg), rng))
        err.append(np.linalg.norm(np.array(s["trocar_m"]) - truth))
        sig.append(s["sigma_max_m"])
    return np.array(err), np.array(sig)


def pivot_errors(n_sets: int, poses: int, cone_deg: float, noise_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """(tip-offset error [m], reported largest 1-sigma component [m]) of n_sets pivot calibrations."""
    kin = Kinematics(load_robot(DEFAULT_ROBOT))
    truth = np.array(TRUE_TIP_M)
    with tempfile.TemporaryDirectory() as tmp:
        true_kin = Kinematics(load_robot(str(syn.robot_with_tip_offset(Path(tmp), truth))))
        err, sig = [], []
        for seed in range(n_sets):
            rng = np.random.default_rng(seed)
            q = syn.pivot_joint_sets(true_kin, np.array(syn.PIVOT_M), syn.default_axis(), poses, cone_deg, rng)
            s = calibrate_tip(kin, syn.add_joint_noise(q, math.radians(noise_deg), rng))
            err.append(np.linalg.norm(np.array(s["jaw_tip_offset_m"]) - truth))
            sig.append(max(s["sigma_tip_m"]))
    return np.array(err), np.array(sig)


def describe(name: str, err: np.ndarray, sig: np.ndarray, bound_m: float) -> str:
    """One line: RMS, median, 90th percentile and max error, share within the bound, mean 1-sigma."""
    mm = 1e3
    return (
        f"{name}: {len(err)} sets, error RMS {math.sqrt(float(np.mean(err**2))) * mm:.3f} mm, median "
        f"{np.median(err) * mm:.3f}, p90 {np.percentile(err, 90) * mm:.3f}, max {err.max() * mm:.3f} mm; "
        f"{100 * np.mean(err < bound_m):.0f} % within {bound_m * mm:.1f} mm; reported 1-sigma mean "
        f"{np.mean(sig) * mm:.3f} mm"
    )


def main(argv: Sequence[str] | None = None) -> None:
    """Print the accuracy of both calibrations for the given pose count, cone and noise."""
    ap = argparse.ArgumentParser(prog="python -m suturecli.calibration.study", description=main.__doc__)
    ap.add_argument("--sets", type=int, default=100)
    ap.add_argument("--poses", type=int, default=12)
    ap.add_argument("--cone-deg", type=float, default=20.0, help="trocar: half-angle of the shaft cone")
    ap.add_argument("--pivot-cone-deg", type=float, default=15.0, help="pivot: half-angle of the shaft cone")
    ap.add_argument("--noise-deg", type=float, default=0.01, help="SD of the joint noise")
    args = ap.parse_args(argv)
    print(
        f"{args.poses} poses, joint noise {args.noise_deg} deg; trocar cone +-{args.cone_deg} deg, "
        f"pivot cone +-{args.pivot_cone_deg} deg with wrist +-40 deg and roll +-60 deg"
    )
    print(describe("trocar", *trocar_errors(args.sets, args.poses, args.cone_deg, args.noise_deg), 0.3e-3))
    print(describe("tip   ", *pivot_errors(args.sets, args.poses, args.pivot_cone_deg, args.noise_deg), 0.3e-3))


if __name__ == "__main__":
    main()
