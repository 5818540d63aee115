"""Analytic references of the simulated robots: gravity torques and their primary relation sets.

EVALUATION AND TESTS ONLY.  These are derived from the robots' geometry, which a learner does
not know: nothing on the learning side (nodes, learners, babbling, discovery) may import this
module (tests/test_symmetry.py::test_the_learning_side_never_imports_the_analytic_references
checks it).  ``learn --relations analytic`` and ``batch --symmetries`` use them as labelled
upper bounds.
"""
import itertools
import math

import numpy as np

from isl_ros.symmetry.angles import wrap_angle
from isl_ros.symmetry.group import BCTS
from isl_ros.symmetry.relations import PrimaryRelation


def gravity_2r(Q, a=1.0, b=0.5):
    """Reference 2R: zero config stretched along +x, gravity along -y.

    G1 = a cos q1 + b cos(q1 + q2), G2 = b cos(q1 + q2)
    (a = g (m1 c1 + m2 l1), b = g m2 c2).  Potential V = a sin q1 + b sin(q1+q2).
    """
    Q = np.asarray(Q, dtype=float)
    q1, s = Q[..., 0], Q[..., 0] + Q[..., 1]
    return np.stack([a * np.cos(q1) + b * np.cos(s), b * np.cos(s)], axis=-1)


def potential_2r(Q, a=1.0, b=0.5):
    Q = np.asarray(Q, dtype=float)
    return a * np.sin(Q[..., 0]) + b * np.sin(Q[..., 0] + Q[..., 1])


def primary_relations_2r(include_identity=True):
    """The set of primary symmetries S_A of the reference 2R (8 elements).

    With s = q1 + q2, G depends on (cos q1, cos s) only through
    (a cos q1 + b cos s, b cos s); the maps q1 -> +-q1 (+pi), s -> +-s (+pi)
    that flip cos q1 and cos s together are primary (Upsilon = +I or -I):

        Ups=+I: (q1, q2), (-q1, 2q1+q2), (q1, -2q1-q2), (-q1, -q2)
        Ups=-I: (q1+pi, q2), (q1+pi, -2q1-q2), (pi-q1, 2q1+q2), (pi-q1, -q2)

    Flipping only one of them gives the secondary set S_B (Upsilon = (+,-) or
    (-,+) only at special configurations) and is not primary.
    """
    P = math.pi
    specs = [((1, 1), [[1, 0], [0, 1]], [0, 0]),
             ((1, 1), [[-1, 0], [2, 1]], [0, 0]),
             ((1, 1), [[1, 0], [-2, -1]], [0, 0]),
             ((1, 1), [[-1, 0], [0, -1]], [0, 0]),
             ((-1, -1), [[1, 0], [0, 1]], [P, 0]),
             ((-1, -1), [[1, 0], [-2, -1]], [P, 0]),
             ((-1, -1), [[-1, 0], [2, 1]], [P, 0]),
             ((-1, -1), [[-1, 0], [0, -1]], [P, 0])]
    rels = [PrimaryRelation(u, np.array(A, float), np.array(d, float), exact=True, source='analytic')
            for u, A, d in specs]
    return rels if include_identity else rels[1:]


def level_set_2r(tau, a=1.0, b=0.5):
    """All configurations with G(q) = tau for the reference 2R (0, 2 or 4 rows)."""
    tau = np.asarray(tau, dtype=float)
    c1, cs = (tau[0] - tau[1]) / a, tau[1] / b
    if abs(c1) > 1 or abs(cs) > 1:
        return np.zeros((0, 2))
    out = []
    for q1 in {np.arccos(c1), -np.arccos(c1)}:
        for s in {np.arccos(cs), -np.arccos(cs)}:
            out.append([q1, s - q1])
    return wrap_angle(np.array(out))


def bcts_2r():
    """BCTS of the analytic 2R: the parallelogram 0<=q1<=pi, 0<=q1+q2<=pi/2 (Fig. 7)."""
    return BCTS(primary_relations_2r(False), reference=[math.pi / 2, -math.pi / 4])


def gravity_3r(Q, a=2.0, b=0.8):
    """Reference 3R 'simplified human arm' (ASSUMED geometry, test reference).

    Zero config: arm stretched horizontally along +x, gravity along -z.
    Joint 1 (shoulder flexion) about the horizontal y axis, joint 2 (shoulder
    abduction) about the axis orthogonal to joint 1 and to the arm, joint 3
    (elbow) parallel to joint 2.  With s = q2 + q3 the potential is
    V = sin q1 (a cos q2 + b cos s), so
    G1 = cos q1 (a cos q2 + b cos s), G2 = -sin q1 (a sin q2 + b sin s),
    G3 = -b sin q1 sin s  (a = g(m1 c1 + m2 l1), b = g m2 c2).
    If the simulator's URDF differs, the relations below must be re-derived.
    """
    Q = np.asarray(Q, dtype=float)
    q1, q2, s = Q[..., 0], Q[..., 1], Q[..., 1] + Q[..., 2]
    return np.stack([np.cos(q1) * (a * np.cos(q2) + b * np.cos(s)),
                     -np.sin(q1) * (a * np.sin(q2) + b * np.sin(s)),
                     -b * np.sin(q1) * np.sin(s)], axis=-1)


def primary_relations_3r(include_identity=True):
    """The 16 primary symmetries of :func:`gravity_3r` (test reference).

    Product of {q1, -q1, pi-q1, pi+q1} (Upsilon (+,+,+), (+,-,-), (-,+,+),
    (-,-,-)) and, on (q2, q3), {id, (-q2,-q3), (q2+pi, q3), (pi-q2, -q3)}
    (Upsilon (+,+,+), (+,-,-), (-,-,-), (-,+,+)); Upsilon multiplies.
    All A are diagonal with entries +-1, d in {0, pi}^3.
    """
    P = math.pi
    part1 = [(1, 0, (1, 1, 1)), (-1, 0, (1, -1, -1)), (-1, P, (-1, 1, 1)), (1, P, (-1, -1, -1))]
    part23 = [(1, 0, (1, 1, 1)), (-1, 0, (1, -1, -1)), (1, P, (-1, -1, -1)), (-1, P, (-1, 1, 1))]
    rels = []
    for s1, d1, u1 in part1:
        for s2, d2, u2 in part23:
            A = np.diag([s1, s2, s2]).astype(float)
            ups = tuple(x * y for x, y in zip(u1, u2))
            rels.append(PrimaryRelation(ups, A, np.array([d1, d2, 0.0]), exact=True, source='analytic'))
    return rels if include_identity else rels[1:]


def gravity_3r_hanging(Q, a=2.0, b=0.8):
    """Reference 3R with the joint axes of sim/urdf/3r.urdf (as read when written; test reference).

    Zero config hanging down along -z, gravity -z; joint 1 shoulder flexion
    about -y, joint 2 abduction about -x (after joint 1), joint 3 elbow flexion
    about -y of the upper-arm frame.  V = -a cos q1 cos q2
    + b (sin q1 sin q3 - cos q1 cos q2 cos q3) (a = g(m1 c1 + m2 l1), b = g m2 c2;
    COMs on the link axes).  G = dV/dq.
    """
    Q = np.asarray(Q, dtype=float)
    s1, c1 = np.sin(Q[..., 0]), np.cos(Q[..., 0])
    s2, c2 = np.sin(Q[..., 1]), np.cos(Q[..., 1])
    s3, c3 = np.sin(Q[..., 2]), np.cos(Q[..., 2])
    return np.stack([a * s1 * c2 + b * (c1 * s3 + s1 * c2 * c3),
                     a * c1 * s2 + b * c1 * s2 * c3,
                     b * (s1 * c3 + c1 * c2 * s3)], axis=-1)


def primary_relations_3r_hanging(include_identity=True):
    """The 16 primary symmetries of :func:`gravity_3r_hanging` (test reference).

    q1' = e1 q1 + k1 pi, q2' = e2 q2 + k2 pi, q3' = e3 q3 with e3 = e1 (-1)^k2;
    V(q') = sigma V(q) with sigma = (-1)^(k1+k2), hence Upsilon = sigma diag(e1, e2, e3).
    """
    rels = []
    for k1, k2, e1, e2 in itertools.product((0, 1), (0, 1), (1, -1), (1, -1)):
        e3 = e1 * (-1) ** k2
        sigma = (-1) ** (k1 + k2)
        ups = (sigma * e1, sigma * e2, sigma * e3)
        rels.append(PrimaryRelation(ups, np.diag([e1, e2, e3]).astype(float),
                                    np.array([k1 * math.pi, k2 * math.pi, 0.0]),
                                    exact=True, source='analytic'))
    return rels if include_identity else rels[1:]
