"""Exact statics of a simulated arm -- EVALUATION AND BENCHMARKS ONLY.

Learners must never use this module: it reads the true model.  It owns a
private pybullet DIRECT client, so it never disturbs a running simulation.
"""
import numpy as np
import pybullet as pb

from ._client import OwnsClient
from .arm_sim import check_payload

GRAVITY = 9.81


class GroundTruth(OwnsClient):
    """Gravity torques G(q), forward kinematics and their derivatives for one robot.

    ``payload`` (kg): a point mass at the tip link's centre of mass (its frame
    origin on the built-in robots), as :class:`ArmSim` carries it;
    :meth:`set_payload` changes it.  Its torque is added in closed form,
    m g J_tip(q)^T e_z (the URDF body itself is never changed: pybullet caches a
    body's inverse-dynamics model at first use and ``changeDynamics`` does not
    always reach that cache -- measured: 0.5 kg after 0.25 kg still gave 0.25 kg).
    """

    def __init__(self, spec, payload=0.0):
        self.payload = check_payload(payload)
        self.spec = spec
        self.n = spec.n
        self._cid = pb.connect(pb.DIRECT)
        pb.setGravity(0, 0, -GRAVITY, physicsClientId=self._cid)
        self._body = pb.loadURDF(spec.urdf, useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                                 physicsClientId=self._cid)
        self._joints, self._ee = [], None
        for j in range(pb.getNumJoints(self._body, physicsClientId=self._cid)):
            info = pb.getJointInfo(self._body, j, physicsClientId=self._cid)
            if info[2] == pb.JOINT_REVOLUTE:
                self._joints.append(j)
            if info[12].decode() == spec.ee_link:
                self._ee = j
        if self._ee is None:
            raise ValueError(f'ee link {spec.ee_link!r} not in {spec.urdf}')

    def set_payload(self, kg):
        """The point mass at the tip [kg] from now on (ValueError if negative or not finite)."""
        self.payload = check_payload(kg)

    def _rows(self, Q):
        Q = np.asarray(Q, dtype=float)
        single = Q.ndim == 1
        return np.atleast_2d(Q), single

    def gravity_torque(self, Q):
        """G(q): the joint torques that hold q still (rows of Q -> rows of torques)."""
        Q, single = self._rows(Q)
        z = [0.0] * self.n
        out = np.array([pb.calculateInverseDynamics(self._body, list(q), z, z, physicsClientId=self._cid)
                        for q in Q])
        if self.payload > 0:          # holding m at the tip: tau = J^T (m g e_z)
            out += self.payload * GRAVITY * np.array([self.ee_jacobian(q)[2] for q in Q])
        return out[0] if single else out

    def _set(self, q):
        for j, v in zip(self._joints, q):
            pb.resetJointState(self._body, j, float(v), 0.0, physicsClientId=self._cid)

    def ee_position(self, Q):
        """World position [m] of the tip link for each row of Q."""
        Q, single = self._rows(Q)
        out = np.empty((len(Q), 3))
        for i, q in enumerate(Q):
            self._set(q)
            out[i] = pb.getLinkState(self._body, self._ee, computeForwardKinematics=True,
                                     physicsClientId=self._cid)[4]
        return out[0] if single else out

    def ee_position_plane(self, Q):
        """2R only: tip (x, y) in the paper's plane convention (x_paper = x_world, y_paper = z_world)."""
        P = self.ee_position(Q)
        return P[..., [0, 2]]

    def ee_jacobian(self, q):
        """3 x n linear Jacobian of the tip position."""
        q = [float(v) for v in q]
        z = [0.0] * self.n
        self._set(q)
        lin, _ = pb.calculateJacobian(self._body, self._ee, [0.0, 0.0, 0.0], q, z, z,
                                      physicsClientId=self._cid)
        return np.array(lin)

    def jacobian_gravity(self, q, eps=1e-6):
        """dG/dq (n x n, central differences)."""
        q = np.asarray(q, dtype=float)
        J = np.empty((self.n, self.n))
        for k in range(self.n):
            d = np.zeros(self.n)
            d[k] = eps
            J[:, k] = (self.gravity_torque(q + d) - self.gravity_torque(q - d)) / (2 * eps)
        return J

    def stiffness_eigenvalues(self, q):
        """Eigenvalues of the symmetric part of dG/dq (all > 0 <=> stable)."""
        J = self.jacobian_gravity(q)
        return np.linalg.eigvalsh(0.5 * (J + J.T))

    def is_stable(self, q, tol=1e-6):
        """True if q is stable under the constant torque G(q): dG/dq symmetric positive definite."""
        J = self.jacobian_gravity(q)
        sym = np.allclose(J, J.T, atol=1e-5 * max(1.0, np.abs(J).max()))
        return bool(sym and np.linalg.eigvalsh(0.5 * (J + J.T)).min() > tol)
