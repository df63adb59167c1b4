"""Needle-tissue forces on a rigid circular suture needle held in the jaws, after Jackson & Cavusoglu 2012.

Lumped-parameter model ("Modeling of needle-tissue interaction forces during surgical suturing",
ICRA 2012, doi 10.1109/ICRA.2012.6224756). Equation numbers (T1..T8) are this module's; the paper's
terms are named. The tissue is a slab below the surface plane (point p0, unit normal n, thickness d).

Geometry, in the jaw frame (docs/method.md "1. The instrument and its points", `kinematics.needle_points_in_jaw`): the needle is a
circle of the real radius r = scale * r_planned, centre -r x8, in the x8-y8 plane. A needle point at arc
length s behind the tip has angle a = beta - s/r (beta = grasp angle, s in [0, r * arc]) and

    rho(a) = r (cos a, -sin a, 0)  from the centre,   b(a) = (-sin a, -cos a, 0)  forward tangent.   (T1)

Track (`tissue_track.Track`). The tip's path is recorded as it cuts (samples every `TRACK_SPACING_M`
of path coordinate sigma); sigma_tip advances by the tip's forward slip (T3). A needle point at arc length
s corresponds to the track point at sigma = sigma_tip - s: for a needle driven along its own curve the two
coincide. The stretches of the track inside the slab are where the needle body touches tissue.

Per step, with the rigid motion since the last step (centre displacement v and small rotation w, both in
the jaw frame, from R_prev^T R = I + [w]x):

    lateral displacement  dl(a) = sqrt((v . rho_hat)^2 + (v_z + (w x rho)_z)^2)                  (T2)
    forward slip          ds(a) = v . b(a) - r w_z                                               (T3)
    swept area            A += integral over the inside arc of dl ds   (the trauma figure)       (T4)
    offset from track     delta(s) = (p(s) - T(sigma)) minus its part along the track tangent    (T5)
    compression           f_c(s) = -k_c delta(s)  per length; |F_c| = k_c * area between needle
                          and track, the paper's swept-area compression (magnitude and direction)  (T6)
    friction (static,     z += (sgn(ds_mean) - z)(1 - exp(-|ds_mean| / s_pre)),  f_f(s) = -mu z b(s)
    Dahl-regularised)     per length along the inside part: Coulomb mu per metre once slipping     (T7)
    cutting at the tip    F_t = -f_cut zeta b_tip, zeta = clip((sigma_tip - c) / l_ramp, 0, 1), the
                          contact point c trailing the furthest cut by l_ramp (elastic loading ahead
                          of the tip, nothing once retracted by l_ramp or while re-traversing)      (T8)

Integrals over the inside arc use Simpson's rule on three nodes per inside interval. Friction and cutting
depend on displacement, not speed (Frick et al. 2001 found no speed effect), so the model needs no dt and
cannot chatter at a fixed step; its stiffnesses (mu L / s_pre, f_cut / l_ramp, k_c L: ~2e3 N/m with the
defaults) are far below what a 1 kHz explicit step tolerates on the wrist's 5e-4 kg m^2 at a 25 mm lever
(~1e6 N/m).

Hot path: Python floats and tuples only (numpy scalar arithmetic is slower), one long `step` (a call
costs as much as a node), an O(1) exit when the jaw is more than a needle diameter from the slab.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from math import cos, exp, hypot, sin

import numpy as np

from ..errors import TaskError
from ..spec.task import Task, surface_point, unit_normal
from ..spec.tissue_params import TissueModel
from .tissue_track import INF, TINY_M, Track, Vec3

TRACK_SPACING_M = 5.0e-5  # track samples along the tip path; chord sag h^2/(8r) < 0.03 um for r >= 8 mm
ZERO: Vec3 = (0.0, 0.0, 0.0)


class NeedleTissue:
    """Stateful needle-tissue contact: call `step` once per physics step with the jaw pose.

    Args:
        model: the `tissue.model` section.
        surface_point: a point of the tissue surface plane, base frame [m].
        surface_normal: the surface normal pointing out of the tissue (any length).
        radius_m: the planned needle radius [m] (`needle.radius`).
        arc_rad: needle arc [rad]; grasp_rad: grasp angle behind the tip [rad].
        radius_scale: the real needle's radius / the planned one (`sim.plant.needle_radius_scale`).
    """

    __slots__ = ("_c", "_d0", "_fresh", "_n", "_off", "_prev", "_prev_g", "_reach", "_thick", "_track", "_x_prev", "_z",
                 "inside_length_m", "model", "swept_area_m2")

    def __init__(
        self,
        model: TissueModel,
        surface_point: Sequence[float],
        surface_normal: Sequence[float],
        radius_m: float,
        arc_rad: float,
        grasp_rad: float,
        radius_scale: float = 1.0,
    ) -> None:
        n = np.asarray(surface_normal, dtype=float)
        norm = float(np.linalg.norm(n))
        if not norm > 1e-12:
            raise TaskError("tissue.normal: must be a non-zero vector")
        if not radius_m > 0.0:
            raise TaskError(f"needle.radius: must be > 0 m, got {radius_m:g}")
        if not 0.0 < grasp_rad <= arc_rad <= 2.0 * math.pi:
            raise TaskError(f"needle: grasp {grasp_rad:g} rad must lie on the needle's {arc_rad:g} rad arc")
        if not 0.0 < radius_scale <= 10.0:
            raise TaskError(f"sim.plant.needle_radius_scale: must be in (0, 10], got {radius_scale:g}")
        self.model = model
        self._off = model.kind == "none"
        self._n = tuple((n / norm).tolist())
        self._d0 = float(np.dot(self._n, np.asarray(surface_point, dtype=float)))
        self._thick = model.thickness_m
        r = radius_m * radius_scale
        cb, sb = math.cos(grasp_rad), math.sin(grasp_rad)
        self._reach = 2.0 * r  # every needle point is within one diameter of the jaw origin
        # constants of the hot path, unpacked once per step (T1: tip point and forward tangent in the jaw frame)
        self._c = (r, grasp_rad, 1.0 / r, r * arc_rad, r * (cb - 1.0), -r * sb, -sb, -cb, cb, sb,
                   1.0 / TRACK_SPACING_M, model.friction_n_per_m, 1.0 / model.friction_presliding_m,
                   model.compression_n_per_m2, model.cutting_force_n, 1.0 / model.cutting_ramp_m,
                   model.cutting_ramp_m)
        self.reset()

    def reset(self) -> None:
        """Forget everything: no track, no history, swept area back to zero."""
        self.swept_area_m2 = 0.0  # (T4) accumulated since construction or the last reset [m^2]
        self._fresh = True  # no pose seen yet: a needle found inside is taken to have entered along its curve
        self._prev: tuple[float, ...] | None = None  # centre and R columns at the last step
        self._prev_g = -1.0  # tip depth inside the slab at the last step (> 0 inside)
        self._x_prev: Vec3 | None = None  # tip at the last step
        self._free()

    def release(self) -> None:
        """The needle is out of the tissue (pulled through and regrasped): drop the track, keep the area.

        Until its tip enters the slab again from outside, the needle feels nothing, wherever it is.
        """
        self._free()
        self._fresh = False

    def _free(self) -> None:
        self._track: Track | None = None
        self._z = 0.0  # (T7) Dahl friction state in [-1, 1]
        self.inside_length_m = 0.0  # needle length inside the tissue at the last step [m]

    @property
    def active(self) -> bool:
        """True while the needle is in a track it cut."""
        return self._track is not None

    def clearance_m(self, p_base_jaw: Sequence[float]) -> float:
        """How far beyond the needle's reach of the slab the jaw tip is [m] (> 0: `step` returns no load there
        and forgets any track, whatever the needle's orientation; the early exit of `step`)."""
        nx, ny, nz = self._n
        hj = nx * p_base_jaw[0] + ny * p_base_jaw[1] + nz * p_base_jaw[2] - self._d0
        return max(hj - self._reach, -self._thick - self._reach - hj)

    @property
    def reach_m(self) -> float:
        """Every needle point is within this distance of the jaw-tip origin [m] (one needle diameter)."""
        return self._reach

    def free_clearance_m(self) -> float:
        """After a step that gave no load: how far the needle tip must still move before `step` can give one [m].

        A free needle (no track, not freshly placed) loads only once its tip crosses into the slab, so with the
        tip outside it this is the tip's distance to the slab; 0 otherwise. Until the tip has moved that far,
        `step` would return no load and its state would only follow the latest pose.
        """
        if self._track is None and self._prev is not None and not self._fresh and self._prev_g < 0.0:
            return -self._prev_g
        return 0.0

    @property
    def cut_length_m(self) -> float:
        """Length of the current track from its entry to the furthest tip point [m]."""
        return self._track.L if self._track is not None else 0.0

    def _enter(self, g: float, tip: Vec3, p: Vec3, c0: Vec3, c1: Vec3) -> None:
        """While free: start a track when the tip crosses into the slab (or is found inside at first)."""
        h, ramp = TRACK_SPACING_M, self._c[-1]
        if g > 0.0 and self._fresh:
            self._track = self._backfill(p, c0, c1, tip)
        elif g > 0.0 and self._prev_g <= 0.0:  # the tip crossed into the slab: interpolate the entry
            xp = self._x_prev or tip
            f = self._prev_g / (self._prev_g - g)
            x0 = (xp[0] + f * (tip[0] - xp[0]), xp[1] + f * (tip[1] - xp[1]), xp[2] + f * (tip[2] - xp[2]))
            self._track = Track(h, ramp, x0, tip, math.dist(x0, tip))
        self._fresh = False

    def _backfill(self, p: Vec3, c0: Vec3, c1: Vec3, tip: Vec3) -> Track:
        """A needle first seen inside: assume it entered along its own curve; the track is its buried arc."""
        r, beta, inv_r, length = self._c[:4]
        h = TRACK_SPACING_M
        n, d0, thick = self._n, self._d0, self._thick

        def point(s: float) -> Vec3:
            a = beta - s * inv_r
            ax, ay = r * (math.cos(a) - 1.0), -r * math.sin(a)
            return (p[0] + ax * c0[0] + ay * c1[0], p[1] + ax * c0[1] + ay * c1[1], p[2] + ax * c0[2] + ay * c1[2])

        def inside(x: Vec3) -> bool:
            height = n[0] * x[0] + n[1] * x[1] + n[2] * x[2] - d0
            return -thick < height < 0.0

        s_in = 0.0
        while s_in < length and inside(point(s_in + h)):
            s_in += h
        track = Track(h, self._c[-1], point(s_in), tip, s_in)
        for k in range(1, int(s_in / h) + 1):
            track.append(*point(s_in - k * h))
        track.contact = s_in  # at rest: the tissue ahead of the tip is not loaded yet
        return track

    def step(self, p_base_jaw: np.ndarray, R_base_jaw: np.ndarray) -> tuple[Vec3, Vec3]:
        """Force and torque on the needle [N], [N m] in the base frame, torque about the jaw-tip origin.

        Args:
            p_base_jaw: jaw-tip position (3,) [m]; R_base_jaw: jaw frame R = [x8 y8 z8] (3, 3).

        Returns:
            (force, torque) as 3-tuples of floats, to apply to the jaw link at the jaw-tip origin.
        """
        if self._off:
            return ZERO, ZERO
        px, py, pz = p_base_jaw.tolist()
        nx, ny, nz = self._n
        hj = nx * px + ny * py + nz * pz - self._d0
        if hj > self._reach or hj < -self._thick - self._reach:  # no needle point can be in the slab
            if self._track is not None:
                self._free()
            self._fresh, self._prev, self._prev_g, self._x_prev = False, None, -1.0, None
            return ZERO, ZERO
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R_base_jaw.tolist()
        (r, beta, inv_r, length_needle, atx, aty, btx, bty, cb, sb, inv_h, mu, inv_pre, kc, fcut, inv_ramp,
         ramp) = self._c
        tx, ty, tz = px + atx * r00 + aty * r01, py + atx * r10 + aty * r11, pz + atx * r20 + aty * r21
        h = nx * tx + ny * ty + nz * tz - self._d0
        # the tip's depth inside the slab, > 0 inside (the nearer face)
        g = -h if -h < h + self._thick else h + self._thick  # noqa: FURB136 (hot path: min() is a call)
        tip = (tx, ty, tz)
        cx, cy, cz = px - r * r00, py - r * r10, pz - r * r20
        prev = self._prev
        self._prev = (cx, cy, cz, r00, r10, r20, r01, r11, r21, r02, r12, r22)
        track = self._track
        if track is None:
            self._enter(g, tip, (px, py, pz), (r00, r10, r20), (r01, r11, r21))
            self._prev_g, self._x_prev = g, tip
            track = self._track
            if track is None:
                return ZERO, ZERO
            vx = vy = vz = wx = wy = wz = 0.0
        else:
            if prev is not None:  # rigid motion since the last step in the jaw frame, R_prev^T R = I + [w]x
                qcx, qcy, qcz, q00, q10, q20, q01, q11, q21, q02, q12, q22 = prev
                dcx, dcy, dcz = cx - qcx, cy - qcy, cz - qcz
                vx = dcx * r00 + dcy * r10 + dcz * r20
                vy = dcx * r01 + dcy * r11 + dcz * r21
                vz = dcx * r02 + dcy * r12 + dcz * r22
                wx = 0.5 * ((q02 * r01 + q12 * r11 + q22 * r21) - (q01 * r02 + q11 * r12 + q21 * r22))
                wy = 0.5 * ((q00 * r02 + q10 * r12 + q20 * r22) - (q02 * r00 + q12 * r10 + q22 * r20))
                wz = 0.5 * ((q01 * r00 + q11 * r10 + q21 * r20) - (q00 * r01 + q10 * r11 + q20 * r21))
            else:
                vx = vy = vz = wx = wy = wz = 0.0
            s_tip = track.s_tip + vx * btx + vy * bty - r * wz  # (T3) at the tip
            if track.L < s_tip < len(track.samples) * track.h and g > 0.0 and track.intervals[-1][1] == INF:
                # cutting with no track sample due this step, the common case inline (T8)
                if s_tip - track.contact > ramp:
                    track.contact = s_tip - ramp
                track.s_tip = track.L = s_tip
                track.front = tip
            else:
                track.advance(s_tip - track.s_tip, tip, g, self._prev_g, self._x_prev or tip)
            self._prev_g, self._x_prev = g, tip
            if s_tip < track.intervals[0][0]:  # retracted out through its entry: the tip is at the surface
                self._free()
                self._prev_g = 0.0
                return ZERO, ZERO
            if s_tip - length_needle > track.intervals[-1][1]:  # pulled through past its exit
                self._free()
                return ZERO, ZERO

        # Simpson integrals of (T2)-(T7) over the inside arc
        s_tip, front, on_front = track.s_tip, track.L, track.front is tip
        rwz = r * wz
        segs = track.segs
        n_segs = len(segs)
        Fx = Fy = Fz = Mx = My = Mz = 0.0  # sum W delta and sum W (q x delta), base frame
        sb_x = sb_y = sb_t = 0.0  # sum W b and sum W (a x b)_z, jaw frame (friction directions)
        slip = length = area = 0.0
        tail = s_tip - length_needle
        for lo, hi in track.intervals:
            if hi > s_tip:  # noqa: PLR1730 (hot path: min() is a call)
                hi = s_tip
            if lo < tail:  # noqa: PLR1730
                lo = tail
            span = hi - lo
            if span <= TINY_M:
                continue
            length += span
            w6 = span / 6.0
            for sigma, W in ((lo, w6), (0.5 * (lo + hi), 4.0 * w6), (hi, w6)):
                if sigma == s_tip:
                    ca, sa = cb, sb
                else:
                    a = beta - (s_tip - sigma) * inv_r
                    ca, sa = cos(a), sin(a)
                ax, ay = r * (ca - 1.0), -r * sa
                # (T2) lateral displacement, radial in-plane and out of plane
                area += W * hypot(vx * ca - vy * sa, vz - r * (wx * sa + wy * ca))
                # (T3) forward slip; (T7) friction direction sums
                slip -= W * (vx * sa + vy * ca + rwz)
                sb_x -= W * sa
                sb_y -= W * ca
                sb_t += W * (ay * sa - ax * ca)
                if sigma == front and on_front:
                    continue  # the tip that just cut is the end of its track
                # (T5) offset of the needle point from the track point at sigma
                qx, qy, qz = ax * r00 + ay * r01, ax * r10 + ay * r11, ax * r20 + ay * r21
                t = sigma * inv_h
                k = int(t)
                if k < n_segs:
                    sx, sy, sz, dx, dy, dz, ux, uy, uz = segs[k]
                    t -= k
                    ex, ey, ez = px + qx - sx - t * dx, py + qy - sy - t * dy, pz + qz - sz - t * dz
                else:
                    sx, sy, sz, ux, uy, uz = track.lookup_front(sigma)
                    ex, ey, ez = px + qx - sx, py + qy - sy, pz + qz - sz
                e_u = ex * ux + ey * uy + ez * uz
                ex, ey, ez = W * (ex - e_u * ux), W * (ey - e_u * uy), W * (ez - e_u * uz)
                Fx += ex
                Fy += ey
                Fz += ez
                Mx += qy * ez - qz * ey
                My += qz * ex - qx * ez
                Mz += qx * ey - qy * ex
        self.inside_length_m = length
        self.swept_area_m2 += area  # (T4)
        # (T7) Dahl friction state, driven by the mean slip over the inside length
        if length > 0.0:
            ds = slip / length
            sgn = 1.0 if ds > 0.0 else -1.0
            z = sgn + (self._z - sgn) * exp(-abs(ds) * inv_pre)
        else:
            z = 0.0
        self._z = z
        z *= -mu
        jx, jy, jt = z * sb_x, z * sb_y, z * sb_t  # friction force (x8, y8) and torque about z8, jaw frame
        # (T8) cutting at the tip
        zeta = (s_tip - track.contact) * inv_ramp
        if zeta > 0.0:
            fc = -fcut * (1.0 if zeta > 1.0 else zeta)  # noqa: FURB136
            jx += fc * btx
            jy += fc * bty
            jt += fc * (atx * bty - aty * btx)
        kc = -kc  # (T6)
        force = (kc * Fx + jx * r00 + jy * r01, kc * Fy + jx * r10 + jy * r11, kc * Fz + jx * r20 + jy * r21)
        torque = (kc * Mx + jt * r02, kc * My + jt * r12, kc * Mz + jt * r22)
        return force, torque


def needle_tissue_for_task(task: Task, model: TissueModel, radius_scale: float = 1.0) -> NeedleTissue:
    """The contact model of a validated task: its tissue plane, its needle, the given `tissue.model`."""
    nd = task.needle
    return NeedleTissue(model, surface_point(task), unit_normal(task), nd.radius, math.radians(nd.arc_deg),
                        math.radians(nd.grasp_deg), radius_scale)
