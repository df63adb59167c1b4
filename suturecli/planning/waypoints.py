"""Steps 3-5 of the pipeline for every waypoint of a segment (docs/method.md "2. Planning a throw"): RCM position of q1..q5
(eq. 1-7), wrist q6..q8 (eq. 34-36), inside the tip compensation loop (eq. 37-38).

Iterations 1 and 2 (cmd_0 = target, then the large first correction) run waypoint by waypoint, each
starting from the previous waypoints' solutions of the same iteration, extrapolated along the path.
Later iterations only move each waypoint by its last correction e_{k-1} (< 1 mm), so they run for all
unconverged waypoints at once: Pinocchio evaluates each
configuration, and the linear algebra and the wrist solver work on the whole batch. The arithmetic is
that of solve_rcm_position / solve_wrist / compensate_tip, which remain the reference (and give the
error messages).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..errors import InfeasibleError, Where
from ..model.kinematics import ARM_DOF, Kinematics
from ..model.robot import JOINT_NAMES
from ..spec.task import LoadedTask
from .compensation import not_converged
from .rcm import MAX_JOINT_STEP_RAD, MAX_STEP_M, solve_rcm_position
from .wrist import solve_wrist, solve_wrist_many

RCM_TOL_M = 1e-10  # residual of the per-waypoint RCM solve, 1e4 below the acceptance limit
BATCH_NEWTON_STEPS = 8
SEQUENTIAL_ITERATIONS = 2  # iterations 1-2 move P_tool ~19 mm and ~2 mm: warm starts along the path pay


class SegmentSolver:
    """Solves segments of waypoints for one task and robot."""

    def __init__(self, kin: Kinematics, loaded: LoadedTask) -> None:
        task = loaded.task
        self.kin = kin
        self.model, self.data = kin.model, kin.data
        ids = kin.robot.frame_ids
        self.f_P, self.f_T, self.f_jaw = ids["instrument_base"], ids["shaft_end"], ids["jaw_tip"]
        self.R56 = kin.model.jointPlacements[6].rotation.copy()
        self.trocar = np.asarray(task.trocar, dtype=float)
        self.sigma0 = task.damping.sigma0
        self.p_s = task.damping.p_s
        self.tol = task.compensation.tol_m
        self.max_iter = task.compensation.max_iterations
        self.min_insertion = task.acceptance.min_insertion_m
        self.lim = kin.robot.limits

    # ---- Pinocchio evaluations of a batch of configurations -------------------------------------
    def _newton_inputs(self, Q: np.ndarray):
        n = len(Q)
        P, T = np.empty((n, 3)), np.empty((n, 3))
        JP, JT = np.empty((n, 3, ARM_DOF)), np.empty((n, 3, ARM_DOF))
        for i in range(n):
            P[i], T[i], JP[i], JT[i] = self.kin.point_jacobians(Q[i])
        return P, T, JP, JT

    def _shaft_and_R6p(self, Q: np.ndarray):
        n = len(Q)
        P, T, R5 = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
        model, data = self.model, self.data
        for i in range(n):
            pin.forwardKinematics(model, data, Q[i])
            P[i] = pin.updateFramePlacement(model, data, self.f_P).translation
            T[i] = pin.updateFramePlacement(model, data, self.f_T).translation
            R5[i] = data.oMi[5].rotation
        return P, T, R5 @ self.R56  # R_0^6' of eq. 34

    def _jaw(self, Q: np.ndarray):
        n = len(Q)
        p, R = np.empty((n, 3)), np.empty((n, 3, 3))
        model, data = self.model, self.data
        for i in range(n):
            pin.forwardKinematics(model, data, Q[i])
            M = pin.updateFramePlacement(model, data, self.f_jaw)
            p[i] = M.translation
            R[i] = M.rotation
        return p, R

    # ---- vectorised eq. 1-7 and 21-23 ----------------------------------------------------------
    def _rcm_errors(self, P, T, cmd):
        axis = T - P
        lam = np.einsum("ij,ij->i", self.trocar - P, axis) / np.einsum("ij,ij->i", axis, axis)
        e_tool = cmd - T
        e_rcm = self.trocar - P - lam[:, None] * axis
        err = np.maximum(np.abs(e_tool).max(axis=1), np.abs(e_rcm).max(axis=1))
        return err, lam, axis, e_tool, e_rcm

    def _newton_step(self, Q: np.ndarray, cmd: np.ndarray) -> np.ndarray:
        """One damped Gauss-Newton step per row (the batch form of solve_rcm_position's step)."""
        P, T, JP, JT = self._newton_inputs(Q)
        _, lam, axis, e_tool, e_rcm = self._rcm_errors(P, T, cmd)
        n = len(Q)
        J = np.zeros((n, 6, ARM_DOF + 1))
        J[:, :3, :ARM_DOF] = JT
        J[:, 3:, :ARM_DOF] = JP + lam[:, None, None] * (JT - JP)
        J[:, 3:, ARM_DOF] = axis
        norm = np.linalg.norm(e_tool, axis=1)
        e_tool = e_tool * np.minimum(1.0, MAX_STEP_M / np.maximum(norm, 1e-300))[:, None]
        rhs = np.concatenate([e_tool, e_rcm], axis=1)
        p = np.abs(np.linalg.det(J))
        sigma = np.where(p < self.p_s, self.sigma0 * (1.0 - p / self.p_s), 0.0)
        x = np.empty((n, 6))
        plain = sigma == 0.0
        if plain.any():
            x[plain] = np.linalg.solve(J[plain], rhs[plain][..., None])[..., 0]
        if (~plain).any():
            Jd = J[~plain]
            A = Jd @ np.swapaxes(Jd, 1, 2) + sigma[~plain][:, None, None] * np.eye(6)
            x[~plain] = (np.swapaxes(Jd, 1, 2) @ np.linalg.solve(A, rhs[~plain][..., None]))[..., 0]
        dq = x[:, :ARM_DOF]
        big = np.abs(dq).max(axis=1)
        return dq * np.minimum(1.0, MAX_JOINT_STEP_RAD / np.maximum(big, 1e-300))[:, None]

    def _place_many(self, Q: np.ndarray, cmd: np.ndarray, where: list[str],
                    waypoint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """q1..q5 of each row driven to its cmd with the shaft through the trocar; returns (Q, R_0^6').

        `waypoint` numbers the rows (for the location of an InfeasibleError)."""
        Q = Q.copy()
        R6p = np.empty((len(Q), 3, 3))
        todo = np.arange(len(Q))
        for _ in range(BATCH_NEWTON_STEPS):
            Q[todo, :ARM_DOF] += self._newton_step(Q[todo], cmd[todo])
            P, T, R = self._shaft_and_R6p(Q[todo])
            err = self._rcm_errors(P, T, cmd[todo])[0]
            R6p[todo] = R
            todo = todo[err >= RCM_TOL_M]
            if len(todo) == 0:
                return Q, R6p
        for i in todo:  # slow convergers (near a singularity): the scalar solver, with its messages
            try:
                sol = solve_rcm_position(self.kin, Q[i], cmd[i], self.trocar, self.sigma0, self.p_s,
                                         tol=RCM_TOL_M, max_iter=200, where=where[i])
            except InfeasibleError as exc:
                raise _at(exc, int(waypoint[i]), Q[i]) from None
            Q[i] = sol.q
            R6p[i] = self.kin.R_base_6prime()
        return Q, R6p

    def _place_one(self, guess: np.ndarray, q_prev: np.ndarray, cmd: np.ndarray, where: str) -> np.ndarray:
        try:
            return solve_rcm_position(self.kin, guess, cmd, self.trocar, self.sigma0, self.p_s,
                                      tol=RCM_TOL_M, max_iter=8, where=where).q
        except InfeasibleError:
            # the extrapolated guess can overshoot where the path bends sharply in joint space;
            # restart from the last solution, which lies on the right branch
            return solve_rcm_position(self.kin, q_prev, cmd, self.trocar, self.sigma0, self.p_s,
                                      tol=RCM_TOL_M, max_iter=200, where=where).q

    # ---- the segment ------------------------------------------------------------------------------
    def solve(self, G: np.ndarray, R_d: np.ndarray, q_start: np.ndarray, label: str):
        """Joints (N, 8) putting the jaw tip at G with orientation R_d, and each waypoint's |e_k| list."""
        n = len(G)
        where = [f"{label}, waypoint {w}/{n - 1}: " for w in range(n)]
        lo, hi = self.lim.lower[5:], self.lim.upper[5:]
        q_it = np.empty((n, 8))
        cmd = np.array(G, dtype=float)
        errors: list[list[float]] = [[] for _ in range(n)]
        # iterations 1 and 2 (the large corrections), waypoint by waypoint
        q_prev = np.asarray(q_start, dtype=float)
        hist: list[list[np.ndarray]] = [[], []]
        for w in range(n):
            for k in range(min(SEQUENTIAL_ITERATIONS, self.max_iter)):
                if k > 0 and errors[w][-1] < self.tol:
                    break
                try:
                    q = self._place_one(_extrapolate(hist[k], q_prev), q_prev, cmd[w], where[w])
                    q[5:8] = solve_wrist(self.kin.R_base_6prime(), R_d[w], q_prev[5:8], lo, hi, where[w],
                                         check=False).q
                except InfeasibleError as exc:
                    raise _at(exc, w, q_prev) from None
                e = G[w] - self.kin.jaw_tip(q)
                errors[w].append(math.sqrt(float(e @ e)))
                cmd[w] += e
                hist[k] = [*hist[k][-2:], q]
                q_prev = q
            q_it[w] = q_prev
        active = np.array([err[-1] >= self.tol for err in errors])
        # the remaining iterations, all unconverged waypoints together
        for _ in range(SEQUENTIAL_ITERATIONS + 1, self.max_iter + 1):
            idx = np.flatnonzero(active)
            if len(idx) == 0:
                break
            Q, R6p = self._place_many(q_it[idx], cmd[idx], [where[i] for i in idx], idx)
            qw, ok = solve_wrist_many(R6p, R_d[idx], q_it[idx, 5:8], lo, hi)
            if not ok.all():
                i = int(np.flatnonzero(~ok)[0])
                try:
                    solve_wrist(R6p[i], R_d[idx[i]], q_it[idx[i], 5:8], lo, hi, where[idx[i]])  # raises
                except InfeasibleError as exc:
                    raise _at(exc, int(idx[i]), Q[i]) from None
            Q[:, 5:8] = qw
            e = G[idx] - self._jaw(Q)[0]
            norm = np.linalg.norm(e, axis=1)
            for j, i in enumerate(idx):
                errors[i].append(float(norm[j]))
            cmd[idx] += e
            q_it[idx] = Q
            active[idx] = norm >= self.tol
        if active.any():
            w = int(np.flatnonzero(active)[0])
            raise _at(not_converged(where[w], errors[w][-1], self.max_iter), w, q_it[w])
        self._check(q_it, R_d, where)
        return q_it, [np.array(e) for e in errors]

    def _check(self, Q: np.ndarray, R_d: np.ndarray, where: list[str]) -> None:
        """eq. 36 residual, arm joint limits and insertion depth at every converged waypoint."""
        _, R = self._jaw(Q)
        R_err = np.linalg.norm(R - R_d, axis=(1, 2))
        bad = np.flatnonzero(R_err > 1e-9)
        if len(bad):
            w = int(bad[0])
            raise InfeasibleError(f"{where[w]}jaw orientation residual {R_err[w]:.1e} (eq. 36) exceeds 1e-9: the wrist "
                                  f"cannot realise the jaw orientation there", "singular", Where(waypoint=w), q=Q[w])
        lo, hi = self.lim.lower, self.lim.upper
        out = (Q[:, :ARM_DOF] < lo[:ARM_DOF]) | (Q[:, :ARM_DOF] > hi[:ARM_DOF])
        if out.any():
            w, j = (int(v) for v in np.argwhere(out)[0])
            over = max(lo[j] - Q[w, j], Q[w, j] - hi[j])
            raise InfeasibleError(
                f"{where[w]}{JOINT_NAMES[j]} needs {math.degrees(Q[w, j]):.1f} deg, beyond its limit "
                f"+-{math.degrees(hi[j]):.0f} deg by {math.degrees(over):.1f} deg", "joint_limit", Where(waypoint=w),
                "move the trocar or the stitch", Q[w])
        P, T, _ = self._shaft_and_R6p(Q)
        _, lam, _, _, _ = self._rcm_errors(P, T, T)
        insertion = (1.0 - lam) * self.kin.robot.shaft_length_m
        bad = np.flatnonzero((lam <= 0.0) | (insertion < self.min_insertion))
        if len(bad):
            w = int(bad[0])
            raise InfeasibleError(
                f"{where[w]}the wrist-pitch axis is only {insertion[w] * 1e3:.1f} mm past the trocar; "
                f"acceptance.min_insertion_m needs {self.min_insertion * 1e3:.1f} mm", "docking", Where(waypoint=w),
                "move the trocar further from the stitch", Q[w])


def _at(exc: InfeasibleError, waypoint: int, q: np.ndarray) -> InfeasibleError:
    """The error located at `waypoint`, with the joints the solver had there when nothing closer is known."""
    if exc.q is None:
        exc.q = np.array(q, dtype=float)
    return exc.locate(waypoint=waypoint)


def _extrapolate(hist: list[np.ndarray], fallback: np.ndarray) -> np.ndarray:
    """Quadratic extrapolation of the last three solutions (the arm moves ~5 mrad per waypoint on a
    curved joint path; the quadratic guess leaves ~1e-7 m that one Newton step removes)."""
    if len(hist) == 3:
        return 3.0 * (hist[2] - hist[1]) + hist[0]
    if len(hist) == 2:
        return 2.0 * hist[1] - hist[0]
    return hist[0] if hist else fallback
