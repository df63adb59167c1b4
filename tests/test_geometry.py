"""model.geometry.plane_basis: an orthonormal right-handed frame of a plane, the same numbers as the
formulas it replaced (figures, calibration, port line, port grid)."""

from __future__ import annotations

import numpy as np

from suturecli.model.geometry import plane_basis
from suturecli.planning.line import line_through
from suturecli.ports.grid import wall_basis


def _unit_vectors(n: int, seed: int) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=(n, 3))
    v = np.vstack([v, np.eye(3), -np.eye(3), [[0.9, 0.1, 0.0], [0.95, 0.0, 0.3]]])  # axes and the helper switch
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_plane_basis_is_orthonormal_and_right_handed() -> None:
    for n in _unit_vectors(200, 7):
        a, b = plane_basis(n)
        frame = np.column_stack([a, b, n])
        assert np.abs(frame.T @ frame - np.eye(3)).max() < 1e-15
        assert np.abs(np.cross(a, b) - n).max() < 1e-15


def test_plane_basis_equals_the_helper_cross_products_it_replaced() -> None:
    """figures.scene/infeasible and calibration.synthetic: a = n x h/|n x h|, b = n x a, h = x unless |n_x| >= 0.9."""
    for n in _unit_vectors(500, 11):
        h = [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0]
        a = np.cross(n, h)
        a /= np.linalg.norm(a)
        new_a, new_b = plane_basis(n)
        assert np.array_equal(new_a, a) and np.array_equal(new_b, np.cross(n, a))


def test_port_line_normals_are_the_ones_it_had() -> None:
    """planning.line: the helper is the base axis least aligned with the line (bit for bit)."""
    for u in _unit_vectors(500, 13) * 0.37:  # not unit: line_through normalises
        uu = u / np.linalg.norm(u)
        e = np.eye(3)[int(np.argmin(np.abs(uu)))]
        n1 = np.cross(uu, e)
        n1 /= np.linalg.norm(n1)
        line = line_through(np.zeros(3), u)
        assert np.array_equal(line.normals, np.stack([n1, np.cross(uu, n1)]))


def test_wall_axes_are_the_projected_helper_as_before() -> None:
    """ports.grid: u = (h - (h.n) n)/|..|, v = n x u (Gram-Schmidt) equals (-b, a) of plane_basis to 1e-15."""
    for n in _unit_vectors(500, 17) * 2.0:
        nn = n / np.linalg.norm(n)
        ref = np.array([1.0, 0.0, 0.0]) if abs(nn[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = ref - (ref @ nn) * nn
        u /= np.linalg.norm(u)
        wall = wall_basis(np.ones(3), n)
        assert np.abs(wall.u - u).max() < 1e-15
        assert np.abs(wall.v - np.cross(nn, u)).max() < 1e-15
        assert np.array_equal(wall.n, nn)
