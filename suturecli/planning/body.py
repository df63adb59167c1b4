"""The body wall and where the instrument is relative to it (docs/method.md "3. The surgical sequence").

The body is the region below the wall plane through the trocar (outward normal `body.normal`, by
default the tissue normal) within `body.radius_m` of the trocar measured along the wall. Invariant:
wherever any point of the instrument (shaft, wrist, jaw tip, needle) is inside the body, the
instrument's centre line passes through the trocar. Everything here works on whole motions
(one row per sample) so plans, simulations and runs are checked the same way.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..spec.task import Task, body_normal

SHAFT_SAMPLES = 16  # points along [P, P_tool] tested against the body
NEEDLE_SAMPLES = 24  # points along the needle (spacing ~2 mm on a 1 inch needle)
CHUNK_ROWS = 8192  # rows per vectorised block (bounds the memory of long motions)
WRIST_FIRST_ROWS = 64  # motions from this many rows test the wrist points first (instrument_in_body)


class Body(NamedTuple):
    """The body region of a task."""

    trocar: np.ndarray  # (3,) incision point [m]
    normal: np.ndarray  # (3,) outward unit normal of the wall
    radius_m: float  # extent along the wall [m]


def body_of(task: Task) -> Body:
    """The task's body region (section `body`)."""
    return Body(np.asarray(task.trocar, dtype=float), body_normal(task), float(task.body.radius_m))


def wall_height(body: Body, points: np.ndarray) -> np.ndarray:
    """Signed height of points above the wall plane [m] (positive outside the body)."""
    return (np.asarray(points) - body.trocar) @ body.normal


def inside(body: Body, points: np.ndarray) -> np.ndarray:
    """Whether each point (..., 3) lies inside the body."""
    rel = np.asarray(points) - body.trocar
    h = rel @ body.normal
    lateral2 = np.einsum("...i,...i->...", rel, rel) - h * h
    return (h < 0.0) & (lateral2 <= body.radius_m**2)


def segment_distance(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from the point c (3,) to each segment [a_i, b_i] (rows of a, b) [m]."""
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    s = np.clip(np.einsum("ij,ij->i", c - a, ab) / np.where(L2 > 0.0, L2, 1.0), 0.0, 1.0)
    return np.linalg.norm(c - (a + s[:, None] * ab), axis=1)


def centreline_distance(trocar: np.ndarray, p_P: np.ndarray, p_tool: np.ndarray, p_yaw: np.ndarray,
                        p_jaw: np.ndarray) -> np.ndarray:
    """RCM error of every row: distance from the trocar to the instrument's centre line [m].

    The centre line is the shaft [P, P_tool] continued by the wrist links (see
    `kinematics.pose_rcm_error`, the one-pose form).
    """
    return np.minimum.reduce([segment_distance(trocar, p_P, p_tool), segment_distance(trocar, p_tool, p_yaw),
                              segment_distance(trocar, p_yaw, p_jaw)])


def instrument_points(p_P: np.ndarray, p_tool: np.ndarray, p_yaw: np.ndarray, p_jaw: np.ndarray,
                      R_jaw: np.ndarray, needle_in_jaw: np.ndarray) -> np.ndarray:
    """(N, K, 3) points of the instrument per row: the shaft, the wrist, the jaw tip and the needle."""
    s = np.linspace(0.0, 1.0, SHAFT_SAMPLES)
    shaft = p_P[:, None, :] + s[None, :, None] * (p_tool - p_P)[:, None, :]
    needle = p_jaw[:, None, :] + np.einsum("nij,kj->nki", R_jaw, needle_in_jaw)
    return np.concatenate([shaft, p_yaw[:, None, :], p_jaw[:, None, :], needle], axis=1)


def instrument_in_body(body: Body, p_P: np.ndarray, p_tool: np.ndarray, p_yaw: np.ndarray, p_jaw: np.ndarray,
                       R_jaw: np.ndarray, needle_in_jaw: np.ndarray) -> np.ndarray:
    """(N,) whether any point of the instrument is inside the body in each row."""
    # The wrist points are points of the instrument: in a whole motion, rows with one of them inside (all of
    # suturing) are settled without sampling the shaft and the needle. A single pose (`suture run`'s live
    # check, every sample) takes the one pass over all its points, which is cheaper there.
    n = len(p_P)
    if n >= WRIST_FIRST_ROWS:
        out = inside(body, p_tool) | inside(body, p_yaw) | inside(body, p_jaw)
        rest = np.flatnonzero(~out)
    else:
        out, rest = np.zeros(n, dtype=bool), np.arange(n)
    for a in range(0, len(rest), CHUNK_ROWS):
        r = rest[a : a + CHUNK_ROWS]
        pts = instrument_points(p_P[r], p_tool[r], p_yaw[r], p_jaw[r], R_jaw[r], needle_in_jaw)
        out[r] = inside(body, pts).any(axis=1)
    return out


def lowest_wall_height(body: Body, p_P: np.ndarray, p_tool: np.ndarray, p_yaw: np.ndarray, p_jaw: np.ndarray,
                       R_jaw: np.ndarray, needle_in_jaw: np.ndarray) -> np.ndarray:
    """(N,) height above the wall of the instrument's lowest point in each row [m]."""
    n = len(p_P)
    out = np.empty(n)
    for a in range(0, n, CHUNK_ROWS):
        b = min(a + CHUNK_ROWS, n)
        pts = instrument_points(p_P[a:b], p_tool[a:b], p_yaw[a:b], p_jaw[a:b], R_jaw[a:b], needle_in_jaw)
        out[a:b] = wall_height(body, pts).min(axis=1)
    return out


def insertion_depth(trocar: np.ndarray, p_P: np.ndarray, p_tool: np.ndarray) -> np.ndarray:
    """(N,) how far the wrist-pitch axis is past the trocar along the shaft [m] (negative: not yet in).

    CHUNK_ROWS rows at a time: the (N, 3) temporaries of a long motion are several times its result."""
    out = np.empty(len(p_P))
    for a in range(0, len(p_P), CHUNK_ROWS):
        P, tool = p_P[a:a + CHUNK_ROWS], p_tool[a:a + CHUNK_ROWS]
        axis = tool - P
        out[a:a + CHUNK_ROWS] = np.einsum("ij,ij->i", tool - trocar, axis) / np.linalg.norm(axis, axis=1)
    return out


class BodyMonitor:
    """Per-pose body checks for live feedback (`suture run`): one task's body and needle."""

    def __init__(self, task: Task) -> None:
        from ..model.kinematics import needle_points

        self.body = body_of(task)
        self.needle = needle_points(task.needle, NEEDLE_SAMPLES)

    def _rows(self, pose) -> tuple[np.ndarray, ...]:
        return (pose.p_base_P[None], pose.p_base_tool[None], pose.p_base_yaw[None], pose.p_base_jaw[None],
                pose.R_base_jaw[None])

    def in_body(self, pose) -> bool:
        """Whether some point of the instrument at this `kinematics.ToolPose` is inside the body."""
        return bool(instrument_in_body(self.body, *self._rows(pose), self.needle)[0])

    def lowest(self, pose) -> float:
        """Height above the wall of the instrument's lowest point at this pose [m]."""
        return float(lowest_wall_height(self.body, *self._rows(pose), self.needle)[0])
