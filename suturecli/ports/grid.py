"""Candidate trocars: a square grid on the body wall around the task's trocar.

The wall is the plane through the task's trocar with the body's outward normal (`body.normal`, by default
the tissue normal; docs/method.md "3. The surgical sequence"). In-plane axes: u is the base x axis projected onto
the wall (the base y axis when x is nearly normal to it), v = n x u. The grid has spacing `step_m` and keeps
the points within `radius_m` of the task's trocar; its centre (u, v) = (0, 0) is the task's trocar itself.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import TaskError
from ..model.geometry import plane_basis

MAX_CANDIDATES = 10000
COORD_DECIMALS = 12  # candidate coordinates rounded to 1 pm: short, repr-stable numbers in the CSV and YAML


class WallBasis(NamedTuple):
    """The wall plane: origin (the task's trocar), unit in-plane axes u, v and the outward normal n."""

    origin: np.ndarray
    u: np.ndarray
    v: np.ndarray
    n: np.ndarray

    def project(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) in-plane coordinates (u, v) [m] of points (..., 3) projected onto the wall."""
        rel = np.asarray(points, dtype=float) - self.origin
        return np.stack([rel @ self.u, rel @ self.v], axis=-1)


class Candidate(NamedTuple):
    """One candidate trocar: grid indices, in-plane coordinates [m] and the base-frame point [m]."""

    i: int
    j: int
    u_m: float
    v_m: float
    point_m: tuple[float, float, float]


def wall_basis(trocar: np.ndarray, normal: np.ndarray) -> WallBasis:
    """The wall plane through `trocar` with unit outward `normal`, and its in-plane axes."""
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    a, b = plane_basis(n)
    # u is the helper axis projected onto the wall: (h - (h.n) n) / |n x h| = -(n x (n x h)) / |n x h| = -b
    return WallBasis(np.asarray(trocar, dtype=float), -b, a, n)


def grid_half_width(radius_m: float, step_m: float) -> int:
    """Grid points per side of the centre: the largest k with k step <= radius (to 1e-9 of a step)."""
    return math.floor(radius_m / step_m + 1e-9)


def check_grid(radius_m: float, step_m: float) -> int:
    """The candidate count of a grid, or TaskError naming the bad option (--radius-m, --step-m)."""
    if not (math.isfinite(radius_m) and radius_m > 0.0):
        raise TaskError(f"--radius-m: {radius_m:g} must be a positive distance [m]")
    if not (math.isfinite(step_m) and step_m > 0.0):
        raise TaskError(f"--step-m: {step_m:g} must be a positive distance [m]")
    if step_m > radius_m:
        raise TaskError(f"--step-m: {step_m:g} m is larger than --radius-m {radius_m:g} m (the grid would be one point)")
    k = grid_half_width(radius_m, step_m)
    if (2 * k + 1) ** 2 > 50 * MAX_CANDIDATES:  # refuse before enumerating a huge square
        raise TaskError(f"--step-m: {step_m:g} m gives far more than {MAX_CANDIDATES} candidates within "
                        f"--radius-m {radius_m:g} m; use a coarser step")
    count = len(_indices(k, radius_m / step_m))
    if count > MAX_CANDIDATES:
        raise TaskError(f"--step-m: {step_m:g} m gives {count} candidates within --radius-m {radius_m:g} m, more than "
                        f"{MAX_CANDIDATES}; use a coarser step")
    return count


def _indices(k: int, radius_steps: float) -> list[tuple[int, int]]:
    """(i, j) with i^2 + j^2 <= (radius/step)^2, row by row: j (v) then i (u), both ascending."""
    r2 = radius_steps * radius_steps * (1.0 + 1e-9)
    return [(i, j) for j in range(-k, k + 1) for i in range(-k, k + 1) if i * i + j * j <= r2]


def candidate_grid(basis: WallBasis, radius_m: float, step_m: float) -> list[Candidate]:
    """The candidate trocars in a fixed order (v, then u ascending); the centre is exactly the task's trocar."""
    check_grid(radius_m, step_m)
    out = []
    for i, j in _indices(grid_half_width(radius_m, step_m), radius_m / step_m):
        u, v = i * step_m, j * step_m
        if i == 0 and j == 0:
            p = basis.origin  # exactly the task's trocar, not a rounded copy
        else:
            p = np.round(basis.origin + u * basis.u + v * basis.v, COORD_DECIMALS)
        out.append(Candidate(i, j, u, v, (float(p[0]), float(p[1]), float(p[2]))))
    return out
