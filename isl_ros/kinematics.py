"""Kinematics of a serial revolute arm from its URDF: forward kinematics, tip Jacobian, joint limits.

This is what the learning side may know about an arm (issue 11): the geometry
of its joints, never its masses, centres of mass or inertias.  It reads only
the ``<joint>`` elements (``origin xyz/rpy``, ``axis``, ``limit``) of the URDF
and none of the ``<inertial>`` ones, so nothing here can depend on the statics
being learned.

Why a small numpy chain and not a library:

* ``yourdfpy`` (0.0.60) parses URDFs well but depends on ``trimesh[easy]``
  (a dozen mesh/geometry packages to pin) and has no Jacobian;
* pybullet kinematics loads the whole model, masses included, into an
  engine (``getDynamicsInfo`` would hand them out), and its
  ``calculateJacobian`` takes its point in the link's *centre-of-mass* frame,
  so even its Jacobian depends on ``<inertial><origin>``.

A revolute chain is a product of fixed transforms and rotations about the
joint axes; the tip Jacobian's column j is ``z_j x (p_tip - p_j)`` (world axis
and origin of joint j).  ``tests/test_kinematics.py`` checks both against
pybullet (evaluation side) for the three robots.
"""
import math
import os
import xml.etree.ElementTree as ET

import numpy as np


def _vec(text, default):
    if text is None:
        return np.array(default, dtype=float)
    v = np.array([float(x) for x in text.split()], dtype=float)
    if v.shape != (3,):
        raise ValueError(f'expected 3 numbers, got {text!r}')
    return v


def rpy_matrix(rpy):
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_angle_matrix(axis, angle):
    """Rotation by ``angle`` about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return np.array([[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
                     [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
                     [z * x * C - y * s, z * y * C + x * s, c + z * z * C]])


class Kinematics:
    """Forward kinematics and tip Jacobian of the chain from the URDF's root to ``ee_link``.

    ``q`` is ordered as the URDF's revolute/continuous joints (the order of
    :func:`isl_ros.sim.robots.parse_urdf` and of ``RobotSpec.joint_names``).
    Attributes: ``joint_names``, ``lower``, ``upper`` [rad], ``n``, ``ee_link``.
    """

    def __init__(self, urdf, ee_link=None):
        from isl_ros.sim.robots import parse_urdf
        info = parse_urdf(urdf)                  # joints only: names, limits, effort, damping, tip link
        self.urdf = os.path.abspath(urdf)
        self.joint_names = info['joint_names']
        self.lower, self.upper = info['lower'], info['upper']
        self.n = len(self.joint_names)
        self.ee_link = ee_link or info['ee_link']
        self._chain = self._read_chain(urdf)

    @classmethod
    def from_spec(cls, spec):
        """The kinematics of a :class:`RobotSpec` (its URDF and tip link)."""
        return cls(spec.urdf, ee_link=spec.ee_link)

    def _read_chain(self, urdf):
        """Joints from the root to the tip: (fixed rotation, fixed offset, axis, index in q or None)."""
        root = ET.parse(urdf).getroot()
        by_child = {}
        for j in root.findall('joint'):
            child = j.find('child')
            if child is not None:
                by_child[child.get('link')] = j
        index = {name: i for i, name in enumerate(self.joint_names)}
        chain, link, seen = [], self.ee_link, set()
        while link in by_child:
            if link in seen:
                raise ValueError(f'URDF {urdf!r}: the joints form a loop at link {link!r}')
            seen.add(link)
            j = by_child[link]
            origin = j.find('origin')
            xyz = _vec(origin.get('xyz') if origin is not None else None, [0, 0, 0])
            rpy = _vec(origin.get('rpy') if origin is not None else None, [0, 0, 0])
            ax = j.find('axis')
            axis = _vec(ax.get('xyz') if ax is not None else None, [1, 0, 0])
            norm = np.linalg.norm(axis)
            if j.get('type') in ('revolute', 'continuous') and not norm > 0:
                raise ValueError(f'URDF {urdf!r}: joint {j.get("name")!r} has a zero axis')
            chain.append((rpy_matrix(rpy), xyz, axis / (norm or 1.0),
                          index.get(j.get('name')) if j.get('type') in ('revolute', 'continuous') else None))
            link = j.find('parent').get('link')
        if not any(c[3] is not None for c in chain):
            raise ValueError(f'URDF {urdf!r}: no revolute joint moves link {self.ee_link!r}')
        return chain[::-1]

    def _check_q(self, q):
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise ValueError(f'q must be {self.n} finite values, got shape {q.shape}')
        return q

    def _frames(self, q):
        """Tip position and, per joint in the chain, (q index, world axis, world origin)."""
        R, p = np.eye(3), np.zeros(3)
        joints = []
        for R0, xyz, axis, i in self._chain:
            p = p + R @ xyz
            R = R @ R0
            if i is not None:
                joints.append((i, R @ axis, p.copy()))
                R = R @ axis_angle_matrix(axis, q[i])
        return p, joints

    def ee_position(self, Q):
        """World position [m] of the tip link's frame for each row of Q (a 1-D q gives one 3-vector)."""
        Q = np.asarray(Q, dtype=float)
        if Q.ndim == 1:
            return self._frames(self._check_q(Q))[0]
        return np.array([self._frames(self._check_q(q))[0] for q in Q]).reshape(len(Q), 3)

    def ee_jacobian(self, q):
        """3 x n linear Jacobian d p_tip / d q at one configuration."""
        tip, joints = self._frames(self._check_q(q))
        J = np.zeros((3, self.n))
        for i, z, o in joints:
            J[:, i] += np.cross(z, tip - o)
        return J
