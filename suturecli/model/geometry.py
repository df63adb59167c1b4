"""Frames of planes: the one orthonormal basis every plane in the project (tissue, body wall, port line) is drawn in."""

from __future__ import annotations

import numpy as np

_X, _Y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


def plane_basis(normal: np.ndarray, helper: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (a, b) spanning the plane normal to the unit vector `normal`; (a, b, normal) is right-handed.

    a = n x h / |n x h| and b = n x a (a unit vector already: n and a are orthonormal), so a x b = n.
    The helper axis h must not be parallel to n: by default it is x, or y when n is within ~26 deg of x
    (|n_x| >= 0.9), so |n x h| >= 0.43 and a is well conditioned.
    """
    n = np.asarray(normal, dtype=float)
    h = (_X if abs(n[0]) < 0.9 else _Y) if helper is None else helper
    a = np.cross(n, h)
    a /= np.linalg.norm(a)
    return a, np.cross(n, a)
