"""The PyBullet plant: the robot under torque control, gravity, a tissue block and the needle.

docs/method.md "4. Dynamics and control": the plant is PyBullet in torque-control mode, loaded from the same
URDF as everything else (`scene.plant_urdf`), fixed base, PyBullet's default velocity motors switched
off. PyBullet integrates semi-implicit Euler (v += a dt, then q += v dt) at the control rate.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..model.robot import JOINT_NAMES, Robot
from .scene import plant_urdf


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout and stderr (PyBullet prints its build time and URDF notes with printf)."""
    streams = []
    for stream in (sys.stdout, sys.stderr):
        try:
            streams.append((stream, stream.fileno()))
        except (AttributeError, OSError, ValueError):  # captured (pytest, CliRunner): nothing to guard
            pass
    saved = []
    try:
        with open(os.devnull, "w") as devnull:
            for stream, fd in streams:
                stream.flush()
                saved.append((fd, os.dup(fd)))
                os.dup2(devnull.fileno(), fd)
            try:
                yield
            finally:
                with contextlib.suppress(Exception):
                    ctypes.CDLL(None).fflush(None)  # C buffers must drain while the fds point at devnull
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)


def import_pybullet() -> Any:
    """`import pybullet` without its build-time banner on stdout."""
    with quiet_stdout():
        import pybullet

    return pybullet


@dataclass(frozen=True)
class PlantSpec:
    """Physical settings of the simulated robot (task section `sim.plant`)."""

    rate_hz: float
    mass_scale: float = 1.0
    joint_damping: tuple[float, ...] = (0.0,) * 8  # [N m s/rad] per joint q1..q8
    friction_nm: float = 0.0  # Coulomb friction [N m], every joint
    payload_kg: float = 0.0  # point mass at the jaw tip
    gui: bool = False


@dataclass(frozen=True)
class SceneMarkers:
    """What is drawn besides the robot: the tissue block and the trocar."""

    tissue_point: np.ndarray
    tissue_normal: np.ndarray
    trocar: np.ndarray


class PybulletPlant:
    """One PyBullet world holding the robot; the only place that talks to PyBullet."""

    def __init__(self, robot: Robot, spec: PlantSpec, needle_points_in_jaw: np.ndarray, markers: SceneMarkers) -> None:
        self.p = p = import_pybullet()
        self.spec = spec
        self.gui = bool(spec.gui and _display_available())
        text = plant_urdf(robot.urdf_text, spec.mass_scale, spec.payload_kg, needle_points_in_jaw,
                          (markers.tissue_point, markers.tissue_normal, markers.trocar))
        with quiet_stdout():
            self.cid = p.connect(p.GUI if self.gui else p.DIRECT)
        cid = self.cid
        try:
            p.resetSimulation(physicsClientId=cid)
            p.setPhysicsEngineParameter(enableFileCaching=0, physicsClientId=cid)
            p.setGravity(*np.asarray(robot.model.gravity.linear, dtype=float).tolist(), physicsClientId=cid)
            p.setTimeStep(1.0 / spec.rate_hz, physicsClientId=cid)
            self.body = self._load(text)
            self.joints = self._joint_indices(robot)
            self._configure()
        except Exception:
            self.close()
            raise

    def _load(self, text: str) -> int:
        p = self.p
        with tempfile.TemporaryDirectory(prefix="suture-sim-") as tmp:
            path = Path(tmp) / "plant.urdf"
            path.write_text(text, encoding="utf-8")
            with quiet_stdout():
                # URDF_USE_INERTIA_FROM_FILE: the URDF's inertia tensors, not ones PyBullet derives from
                # collision shapes; without it the plant would not be the model Pinocchio reads.
                return p.loadURDF(str(path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                                  physicsClientId=self.cid)

    def _joint_indices(self, robot: Robot) -> list[int]:
        p, cid = self.p, self.cid
        by_name = {p.getJointInfo(self.body, j, physicsClientId=cid)[1].decode(): j
                   for j in range(p.getNumJoints(self.body, physicsClientId=cid))}
        return [by_name[name] for name in JOINT_NAMES]

    def _configure(self) -> None:
        p, cid, body, spec = self.p, self.cid, self.body, self.spec
        for link in range(-1, p.getNumJoints(body, physicsClientId=cid)):
            # PyBullet damps every link's velocity by default (0.04); the model has no such term.
            p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        for j, damping in zip(self.joints, spec.joint_damping):
            p.changeDynamics(body, j, jointDamping=damping, physicsClientId=cid)
        # The default velocity motors hold every joint; with zero force they are off. With friction they
        # become Coulomb friction: a motor driving the joint speed to zero with at most friction_nm.
        p.setJointMotorControlArray(body, self.joints, p.VELOCITY_CONTROL, targetVelocities=[0.0] * 8,
                                    forces=[spec.friction_nm] * 8, physicsClientId=cid)

    def look_at(self, target: np.ndarray, distance: float = 0.35, yaw: float = 50.0, pitch: float = -30.0) -> None:
        """Point the GUI camera (no effect headless)."""
        if self.gui:
            self.p.resetDebugVisualizerCamera(distance, yaw, pitch, target.tolist(), physicsClientId=self.cid)

    def reset(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Put the joints at q [rad] with speeds qd [rad/s] (zero by default)."""
        qd = np.zeros(8) if qd is None else qd
        for j, qi, vi in zip(self.joints, q.tolist(), qd.tolist()):
            self.p.resetJointState(self.body, j, qi, vi, physicsClientId=self.cid)

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions [rad] and speeds [rad/s], q1..q8."""
        states = self.p.getJointStates(self.body, self.joints, physicsClientId=self.cid)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def apply(self, tau: list[float]) -> None:
        """Joint torques [N m] for the next step."""
        self.p.setJointMotorControlArray(self.body, self.joints, self.p.TORQUE_CONTROL, forces=tau,
                                         physicsClientId=self.cid)

    def step(self) -> None:
        self.p.stepSimulation(physicsClientId=self.cid)

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """PyBullet's own inverse dynamics at (q, qd, qdd) [N m] (for checking the model)."""
        tau = self.p.calculateInverseDynamics(self.body, q.tolist(), qd.tolist(), qdd.tolist(),
                                              physicsClientId=self.cid)
        return np.asarray(tau, dtype=float)

    def render(self, q: np.ndarray, target: np.ndarray, distance: float, yaw: float, pitch: float,
               size: tuple[int, int] = (640, 480)) -> np.ndarray:
        """RGB image (H, W, 3) of the scene at joints q by PyBullet's TinyRenderer (works headless)."""
        p, cid = self.p, self.cid
        self.reset(q)
        view = p.computeViewMatrixFromYawPitchRoll(target.tolist(), distance, yaw, pitch, 0.0, 2,
                                                   physicsClientId=cid)
        w, h = size
        proj = p.computeProjectionMatrixFOV(40.0, w / h, 0.005, 5.0, physicsClientId=cid)
        img = p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER, lightDirection=[1.0, -1.0, 2.0],
                               shadow=0, physicsClientId=cid)
        rgba = np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))
        return rgba[:, :, :3].copy()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            if self.p.isConnected(physicsClientId=self.cid):
                self.p.disconnect(physicsClientId=self.cid)


def _display_available() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform in ("darwin", "win32")
