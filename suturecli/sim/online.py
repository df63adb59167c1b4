"""The two outer loops feeding computed torque (eq. 12-18), written for a 1 kHz Python loop.

`TaskController` (`--control task`, the paper's Fig. 4 and 10): on the measured joints, the RCM
damped-least-squares law of eq. 7 gives q1..q5 rates (with the planned tool velocity fed forward,
eq. 20), integrated into q_d; the wrist solver of eq. 34 gives q6..q8 for the measured arm pose.
`JointController` (`--control joint`) tracks the planned trajectory.

Both return the unclipped computed torque, with the joint-space disturbance observer of `sim.observer`
(D1-D4) when its gains are given (`observer.make_torque_law`: eq. 17 and D1-D3 in one matrix product,
then one `rnea`), write the reference of step k into row k of `x_d_log` and leave the clipped torque for
the plant in `applied`. The task step is the hot path of `suture sim`, so it avoids small numpy
temporaries: one Pinocchio pass (`computeJointJacobians`) with the two frame Jacobians, P placed from
P_tool in floats, the scalar parts of eq. 1-7 in Python floats, one 6x6 LU (eigenpy) that also gives
det J for eq. 22 (a 5x5 one for the line task). `tests/test_sim_online.py` checks it against `rcm_step`,
`line_rates`, `solve_wrist`, `computed_torque` and the observer.
"""

from __future__ import annotations

import dataclasses
import math

import eigenpy
import numpy as np
import pinocchio as pin

from ..model.kinematics import ARM_DOF, Kinematics
from ..planning.rcm import rcm_step
from .observer import make_torque_law
from .references import JointReference, ToolReference

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class JointController:
    """Computed torque on the planned joint trajectory (eq. 17 with q_d, qd_d, qdd_d from the plan).

    The state x = [q; qd] (16,) is what the plant reads, with q as the controller sees it (noisy).
    observer: (8,) disturbance-observer gains g (`observer.observer_gain`), None or zeros: off; dt [s]
    and effort (8,) [N m] are needed with it. `x_d_log` (N, 16) is the reference of every step (the
    plan's), `applied` the last step's torque clipped at the effort limits (a list, for the plant).
    """

    def __init__(self, kin: Kinematics, ref: JointReference, kp: np.ndarray, kd: np.ndarray,
                 observer: np.ndarray | None = None, dt: float = 1e-3, effort: np.ndarray | None = None) -> None:
        self.model = kin.model
        self.x_d_log = np.ascontiguousarray(np.hstack([ref.q, ref.qd]))  # (N, 16) [q_d; qd_d]
        law = make_torque_law(self.model, kp, kd, observer, dt, effort)
        self.applied = law.applied
        x_d_log, qdd = self.x_d_log, ref.qdd

        def step(k: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """(tau, x_d) for the measured state x = [q; qd] [rad, rad/s] at step k."""
            x_d = x_d_log[k]
            return law(x_d, x, qdd[k]), x_d  # eq. 17

        self.step = step


class TaskController:
    """Online RCM DLS controller (eq. 1-7, 19-23) + wrist solver (eq. 34) + computed torque (eq. 17).

    State: the integrated arm reference q_d[0:5], starting at the plan's start. The wrist solution is
    the branch of the Z-X-Y closed form (`wrist.wrist_candidates`) with cos q7 > 0, the only one inside
    the +-80 deg pitch limit, on the turn of q6 nearest the measured q6 (no flips). The acceleration
    feedforward qdd_d and the wrist rates qd_d[5:8] come from the plan: the feedback parts are not
    differentiated, so sensor noise is not amplified by 1/dt.
    """

    def __init__(
        self,
        kin: Kinematics,
        joint_ref: JointReference,
        tool_ref: ToolReference,
        trocar: np.ndarray,
        k1: float,
        k2: float,
        sigma0: float,
        p_s: float,
        kp: np.ndarray,
        kd: np.ndarray,
        dt: float,
        observer: np.ndarray | None = None,
        effort: np.ndarray | None = None,
    ) -> None:
        self.kin = kin
        self.observer, self.effort = observer, effort
        self.jref, self.tref = joint_ref, tool_ref
        self.trocar = np.asarray(trocar, dtype=float)
        self.k1, self.k2, self.sigma0, self.p_s = float(k1), float(k2), float(sigma0), float(p_s)
        self.kp, self.kd, self.dt = kp, kd, float(dt)
        self.damped_steps = 0
        self._stats = [math.inf]  # smallest p of eq. 22 seen
        self.x_d_log = np.zeros((len(joint_ref.q), 16))  # the reference handed to computed torque, every step
        self.reset(joint_ref.q[0])

    @property
    def p_min(self) -> float:
        """Smallest manipulability p (eq. 22) met so far."""
        return self._stats[0]

    def reset(self, q_d0: np.ndarray) -> None:
        """Start the integrated reference at q_d0 (the plan's first sample) and the observer afresh."""
        self.q_d = np.array(q_d0, dtype=float)
        self.step = self._make_step()

    def _rates_damped(self, q: np.ndarray, k: int) -> np.ndarray:
        # Near a singular pose (p < p_s, eq. 23): the reference implementation, damping and all.
        st = rcm_step(self.kin, q, self.tref.p_tool[k], self.tref.v_tool[k], self.trocar,
                      self.k1, self.k2, self.sigma0, self.p_s)
        self.damped_steps += 1
        return st.qdot

    def _make_step(self):
        """The step as a closure: every constant is a local name (attribute lookups cost ~30 ns each)."""
        model = self.kin.model
        data = model.createData()
        f_P, f_tool = self._check_frames(model)
        ux, uy, uz = (model.frames[f_P].placement.translation - model.frames[f_tool].placement.translation).tolist()
        # Every per-step reference in one row (floats unpack for free; one row is one contiguous read):
        # P_tool_d (3), its velocity (3), R_d row by row (9), the planned wrist rates fed forward (3), the port
        # line's two normals (6, zero off the line).
        n_steps = len(self.tref.p_tool)
        refs = np.ascontiguousarray(np.hstack([self.tref.p_tool, self.tref.v_tool, self.tref.R_jaw.reshape(n_steps, 9),
                                               self.jref.qd[:, 5:], self.tref.line_normals.reshape(n_steps, 6)]))
        # From here on the tool reference is these rows (its targets as views of them): one copy of every step's
        # numbers, not two (a 20-throw run: 28 MB).
        self.tref = dataclasses.replace(self.tref, p_tool=refs[:, 0:3], v_tool=refs[:, 3:6],
                                        R_jaw=refs[:, 6:15].reshape(n_steps, 3, 3))
        qdd_ff = self.jref.qdd
        cx, cy, cz = self.trocar.tolist()
        k1, k2, p_s, dt = self.k1, self.k2, self.p_s, self.dt
        law = make_torque_law(model, self.kp, self.kd, self.observer, dt, self.effort)
        self.applied = law.applied
        x_d_log = self.x_d_log
        B = np.zeros((6, 6))
        B_tool, B_P = B[:3, :ARM_DOF], B[3:, :ARM_DOF]
        lu = eigenpy.PartialPivLU(6)
        compute_jacobians, place, frame_jacobian = pin.computeJointJacobians, pin.updateFramePlacement, pin.getFrameJacobian
        array, asin, atan2, copysign = np.array, math.asin, math.atan2, math.copysign
        damped, stats = self._rates_damped, self._stats
        a0, a1, a2, a3, a4 = self.q_d[:ARM_DOF].tolist()  # integrated arm reference
        # Docking, insertion, retraction: the shaft on a fixed line through the trocar (planning.line).
        on_line = self.tref.on_line.tolist()
        line_N = self.tref.line_normals
        A5 = np.zeros((5, 5))
        A5_tool, A5_line = A5[:3], A5[3:]
        lu5 = eigenpy.PartialPivLU(5)
        matmul = np.matmul

        def step(k: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """(tau, x_d) for the measured state x = [q; qd] [rad, rad/s] at step k."""
            nonlocal a0, a1, a2, a3, a4
            q = x[:8]
            compute_jacobians(model, data, q)
            (r00, r01, r02, tx), (r10, r11, r12, ty), (r20, r21, r22, tz), _ = place(model, data, f_tool).homogeneous.tolist()
            # P on the same link, at a fixed offset (ux, uy, uz) in the shaft frame from P_tool
            px = tx + r00 * ux + r01 * uy + r02 * uz
            py = ty + r10 * ux + r11 * uy + r12 * uz
            pz = tz + r20 * ux + r21 * uy + r22 * uz
            J_tool = frame_jacobian(model, data, f_tool, LWA)[:3, :5]
            J_P = frame_jacobian(model, data, f_P, LWA)[:3, :5]
            (gx, gy, gz, vx, vy, vz, w00, w01, w02, w10, w11, w12, w20, w21, w22, w6, w7, w8,
             n0x, n0y, n0z, n1x, n1y, n1z) = refs[k].tolist()
            # eq. 7 right-hand side, tool rows: v_d + k1 e_tool (eq. 4, feedforward of eq. 20).
            r1x, r1y, r1z = vx + k1 * (gx - tx), vy + k1 * (gy - ty), vz + k1 * (gz - tz)
            if on_line[k]:
                # Line task (planning.line.line_rates): P_tool rows as above, P onto the line with k2.
                A5_tool[:] = J_tool
                matmul(line_N[k], J_P, out=A5_line)
                ex, ey, ez = cx - px, cy - py, cz - pz
                lu5.compute(A5)
                d0, d1, d2, d3, d4 = lu5.solve(array((r1x, r1y, r1z, k2 * (n0x * ex + n0y * ey + n0z * ez),
                                                      k2 * (n1x * ex + n1y * ey + n1z * ez)))).tolist()
            else:
                # eq. 1-2: lambda = projection of the trocar on the shaft, P_RCM = P + lambda (P_tool - P).
                ax, ay, az = tx - px, ty - py, tz - pz
                lam = ((cx - px) * ax + (cy - py) * ay + (cz - pz) * az) / (ax * ax + ay * ay + az * az)
                # Row operations on J = [J_tool 0; (1-lam) J_P + lam J_tool, axis] (eq. 6): subtract lam x
                # the tool rows, divide by (1 - lam): J' = [J_tool 0; J_P, axis/(1-lam)], filled straight
                # from Pinocchio's Jacobians; the same solution, and det J = det J' (1 - lam)^3.
                s = 1.0 / (1.0 - lam)
                B_tool[:] = J_tool
                B_P[:] = J_P
                B[3, 5], B[4, 5], B[5, 5] = ax * s, ay * s, az * s
                lu.compute(B)
                p = abs(lu.determinant()) * (1.0 - lam) ** 3  # eq. 22 (J square: sqrt(det J J^T) = |det J|)
                if p < stats[0]:  # noqa: PLR1730 (hot path: min() is a call)
                    stats[0] = p
                if p >= p_s:  # sigma = 0 (eq. 23): J^+_sigma = J^-1; the sixth unknown is lambda's rate
                    d0, d1, d2, d3, d4, _ = lu.solve(array((r1x, r1y, r1z,
                                                            (k2 * (cx - px - lam * ax) - lam * r1x) * s,
                                                            (k2 * (cy - py - lam * ay) - lam * r1y) * s,
                                                            (k2 * (cz - pz - lam * az) - lam * r1z) * s))).tolist()
                else:
                    d0, d1, d2, d3, d4 = damped(q, k).tolist()
            # eq. 34 on the measured arm pose: M = (R_0^6')^T R_d = Rz(q6) N with N = (R_0^6)^T R_d,
            # R_0^6 being the shaft frame's rotation (see _check_frames). Row 2 of M is row 2 of N, and
            # Rz(q6) only shifts the angle of column 1: atan2(-M01, M11) = q6 + atan2(-N01, N11).
            n21 = r02 * w01 + r12 * w11 + r22 * w21
            q7 = asin(-n21 if -1.0 < -n21 < 1.0 else copysign(1.0, -n21))
            q8 = atan2(-(r02 * w00 + r12 * w10 + r22 * w20), r02 * w02 + r12 * w12 + r22 * w22)
            q6 = x[5] + atan2(-(r00 * w01 + r10 * w11 + r20 * w21), r01 * w01 + r11 * w11 + r21 * w21)
            # Reference for computed torque (eq. 17): arm from the integrated rates, wrist from eq. 34,
            # wrist rates and every acceleration fed forward from the plan.
            x_d = x_d_log[k]
            x_d[:] = (a0, a1, a2, a3, a4, q6, q7, q8, d0, d1, d2, d3, d4, w6, w7, w8)
            tau = law(x_d, x, qdd_ff[k])
            # Euler: q_d(k+1) = q_d(k) + dt qd_d(k)
            a0, a1, a2, a3, a4 = a0 + dt * d0, a1 + dt * d1, a2 + dt * d2, a3 + dt * d3, a4 + dt * d4
            return tau, x_d

        return step

    @staticmethod
    def _check_frames(model) -> tuple[int, int]:
        """Frame ids of P and P_tool; the wrist shortcut needs the shaft frame to be the joint-6 frame, and P
        is placed from P_tool, so it must be fixed to the same joint."""
        f_P, f_tool = model.getFrameId("instrument_base"), model.getFrameId("shaft_end")
        frame = model.frames[f_tool]
        if (model.joints[6].shortname() != "JointModelRZ" or frame.parentJoint != 6
                or model.frames[f_P].parentJoint != 6
                or not np.allclose(frame.placement.rotation, np.eye(3), rtol=0.0, atol=1e-12)):
            from ..errors import TaskError

            raise TaskError("robot: the online controller needs shaft_end (axes aligned) and instrument_base fixed to joint_6 (URDF)")
        return f_P, f_tool
