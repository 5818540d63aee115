"""Primary relations q' = A q + d with G(q') = Upsilon G(q) (Eq. 8): the relation, snapping to the
exact form, the checks of a relation set, and relation sets as rows of :data:`isl_ros.wire.RELATIONS`.
"""
import math
from dataclasses import dataclass

import numpy as np

from isl_ros import wire
from isl_ros.symmetry.angles import sign_key, wrap_angle


@dataclass
class PrimaryRelation:
    """q_s = A q_r + d (mod 2 pi) with G(q_s) = Upsilon G(q_r).

    Eq. (8) M q_r + N q_s = d in the normalised form N = I, M = -A (N must be
    invertible for a relation that maps configurations to configurations; any
    such Eq. (8) is brought to this form by multiplying with N^-1).
    ``exact``: A integer and d a multiple of pi (after :func:`snap_relation`
    or analytic).  rms: RMS residual per coordinate [rad] on the matched pairs;
    support: number of tau* with at least one matched pair.
    """
    upsilon: tuple
    A: np.ndarray
    d: np.ndarray
    rms: float = 0.0
    support: int = 0
    exact: bool = False
    source: str = 'regression'
    n_pairs: int = 0
    coverage: float = 1.0

    def __post_init__(self):
        self.upsilon = sign_key(self.upsilon)
        self.A = np.asarray(self.A, dtype=float).reshape(len(self.upsilon), len(self.upsilon))
        self.d = wrap_angle(np.asarray(self.d, dtype=float).reshape(len(self.upsilon)))

    @property
    def n(self):
        return len(self.upsilon)

    def apply(self, Q):
        """Related configurations q_s = wrap(A q_r + d) for q_r (n,) or rows of (m, n)."""
        Q = np.asarray(Q, dtype=float)
        return wrap_angle(Q @ self.A.T + self.d)

    def is_identity(self, tol=1e-9):
        return (all(u == 1 for u in self.upsilon) and np.allclose(self.A, np.eye(self.n), atol=tol)
                and np.all(np.abs(wrap_angle(self.d)) <= tol))

    def same_map(self, other, tol=1e-6):
        """Same Upsilon, A and d (mod 2 pi) within tol."""
        return (self.upsilon == other.upsilon and np.allclose(self.A, other.A, atol=tol)
                and np.all(np.abs(wrap_angle(self.d - other.d)) <= tol))

    def compose(self, other):
        """self o other: q -> A_s (A_o q + d_o) + d_s, Upsilon_s Upsilon_o."""
        ups = tuple(a * b for a, b in zip(self.upsilon, other.upsilon))
        return PrimaryRelation(ups, self.A @ other.A, self.A @ other.d + self.d,
                               rms=max(self.rms, other.rms), support=min(self.support, other.support),
                               exact=self.exact and other.exact, source='composed')

    def to_dict(self):
        return {'upsilon': list(self.upsilon), 'A': self.A.tolist(), 'd': self.d.tolist(),
                'rms': float(self.rms), 'support': int(self.support), 'exact': bool(self.exact),
                'source': self.source, 'n_pairs': int(self.n_pairs), 'coverage': float(self.coverage)}

    @classmethod
    def from_dict(cls, d):
        return cls(upsilon=tuple(d['upsilon']), A=np.array(d['A'], dtype=float),
                   d=np.array(d['d'], dtype=float), rms=float(d.get('rms', 0.0)),
                   support=int(d.get('support', 0)), exact=bool(d.get('exact', False)),
                   source=d.get('source', 'regression'), n_pairs=int(d.get('n_pairs', 0)),
                   coverage=float(d.get('coverage', 1.0)))


def identity_relation(n):
    return PrimaryRelation((1,) * n, np.eye(n), np.zeros(n), exact=True, source='identity')


def snap_relation(rel, tol=0.05, max_int=2):
    """Round a regressed relation to the exact form of a primary relation.

    The analytic primary relations of serial revolute arms have integer A
    (entries in {-1, 0, 1} in absolute-angle coordinates; in relative joint
    angles entries up to +-2 occur, e.g. (q1, q2) -> (-q1, 2 q1 + q2) for the
    2R) with |det A| = 1, and d a multiple of pi.  If every entry of A is within
    ``tol`` of an integer of magnitude <= ``max_int``, det(round A) = +-1 and d
    is within ``tol`` of a multiple of pi, return the snapped relation
    (``exact=True``, ``source='snapped'``); otherwise return ``rel`` unchanged
    (check ``.exact``).  :func:`learn_primary_relations` uses it when called
    with ``snap_tol``; it keeps the raw regression in ``result.raw``.
    """
    A_r = np.round(rel.A)
    d_r = math.pi * np.round(rel.d / math.pi)
    ok = (np.max(np.abs(rel.A - A_r)) <= tol and np.max(np.abs(A_r)) <= max_int
          and abs(abs(np.linalg.det(A_r)) - 1.0) < 1e-9
          and np.max(np.abs(wrap_angle(rel.d - d_r))) <= tol)
    if not ok:
        return rel
    return PrimaryRelation(rel.upsilon, A_r, d_r, rms=rel.rms, support=rel.support, exact=True,
                           source='snapped', n_pairs=rel.n_pairs, coverage=rel.coverage)


def relations_to_rows(relations, lower, upper):
    """Relations + joint limits as rows of :data:`isl_ros.wire.RELATIONS` (identity relations left out).

    The limits are the same in every row (augmentation drops related
    configurations outside them).  An empty set is a (0, columns) array.
    """
    lower = np.asarray(lower, dtype=float).ravel()
    upper = np.asarray(upper, dtype=float).ravel()
    n = lower.size
    rels = [r for r in relations if not r.is_identity()]
    for r in rels:
        if r.n != n:
            raise ValueError(f'relation for {r.n} joints, limits for {n}')
    if not rels:
        return np.zeros((0, wire.RELATIONS.columns(n)))
    return wire.RELATIONS.pack(
        n, upsilon=[r.upsilon for r in rels], A=[r.A.ravel() for r in rels], d=[r.d for r in rels],
        lower=lower, upper=upper, exact=[float(r.exact) for r in rels], rms=[r.rms for r in rels],
        support=[r.support for r in rels], source=[wire.RELATION_SOURCES.get(r.source, 1) for r in rels])


def check_relations(relations, det_tol=1e-3, tol=1e-6):
    """Reasons why a relation set is unusable ([] if fine).

    Singular: |det A| < det_tol (does not map configurations onto configurations;
    any primary relation of a revolute arm has |det A| = 1).  Contradicting: an
    identity map with Upsilon != I (would force G_j = 0), or two relations with
    the same map but different Upsilon.
    """
    bad = []
    for i, r in enumerate(relations):
        if abs(np.linalg.det(r.A)) < det_tol:
            bad.append(f'relation {i} (Upsilon={r.upsilon}): singular A (|det A| = {abs(np.linalg.det(r.A)):.3g})')
        if (np.allclose(r.A, np.eye(r.n), atol=tol) and np.all(np.abs(wrap_angle(r.d)) <= tol)
                and any(u != 1 for u in r.upsilon)):
            bad.append(f'relation {i}: identity map with Upsilon={r.upsilon} != I (contradicts G != 0)')
        for j in range(i):
            o = relations[j]
            if (np.allclose(r.A, o.A, atol=tol) and np.all(np.abs(wrap_angle(r.d - o.d)) <= tol)
                    and r.upsilon != o.upsilon):
                bad.append(f'relations {j} and {i}: same map, different Upsilon {o.upsilon} vs {r.upsilon}')
    return bad


def relations_from_rows(rows):
    """Rows of :data:`isl_ros.wire.RELATIONS` -> (relations, lower, upper).

    Raises ValueError with a clear reason for a malformed table (column count,
    Upsilon entries not +-1, limits not increasing or differing between rows)
    or an unusable set (:func:`check_relations`).  Zero rows -> ([], None, None).
    """
    rows = np.asarray(rows, dtype=float)
    if rows.ndim != 2:
        raise ValueError('relation rows must be a 2-D table')
    if rows.shape[0] == 0:
        return [], None, None
    try:
        n = wire.RELATIONS.joints(rows.shape[1])
    except wire.BadMessage as exc:
        raise ValueError(str(exc)) from None
    if not np.all(np.isfinite(rows)):
        raise ValueError('NaN or infinite values')
    f = wire.RELATIONS.unpack(rows, n)
    if not np.all(np.isin(f['upsilon'], (-1.0, 1.0))):
        raise ValueError('Upsilon entries must be +1 or -1')
    lower, upper = f['lower'], f['upper']
    if np.any(lower != lower[0]) or np.any(upper != upper[0]):
        raise ValueError('joint limits differ between rows')
    lower, upper = lower[0].copy(), upper[0].copy()
    if np.any(lower >= upper):
        raise ValueError('joint limits: lower must be < upper')
    rels = [PrimaryRelation(tuple(int(u) for u in ups), A, d, rms=float(rms), support=int(sup), exact=bool(ex > 0.5),
                            source=wire.RELATION_SOURCE_NAMES.get(int(src), 'regression'))
            for ups, A, d, ex, rms, sup, src in zip(f['upsilon'], f['A'], f['d'], f['exact'], f['rms'],
                                                    f['support'], f['source'])]
    bad = check_relations(rels)
    if bad:
        raise ValueError('; '.join(bad))
    return rels, lower, upper
