"""The set of static torques SST (paper Sec. III-A-1, Alg. 1 lines 15-17).

``SST`` is estimated from explored torque samples -- torques that led to a
settled, valid configuration -- by a Delaunay triangulation; its region is the
convex hull of the triangulation.  A commanded torque outside it is replaced by
the nearest vertex of the hull (Alg. 1 line 16: the nearest tau_m of the
estimated boundary).  For a single joint the SST is the interval
[min, max] of the samples and its vertices are the two ends.

The estimate can grow while the arm learns (paper Sec. IV: the observed data
"update the estimates of the SST"): :meth:`SST.outside_by` says how far a
torque lies outside the hull, in units of the estimate's per-joint span, and
:meth:`SST.extended` is the estimate with more valid torques.  A babbler that
applies a torque a little outside (``sst_margin``) and sees it settle learns
that the SST reaches further (``goal_babbling.explore_torque``).  This matters
at the SST's boundary: there dG/dq becomes singular (the stability boundary
folds the map), so configurations a distance delta inside the stable region
need torques only about delta^2 inside the SST's boundary, and a hull of
sampled torques cuts them off.
"""
import numpy as np
from scipy.spatial import ConvexHull, Delaunay, QhullError, cKDTree

FORMAT = 'isl_ros.sst'
VERSION = 1


class SST:
    """Set of static torques from ``points`` (N, m): explored torques with valid outcomes."""

    def __init__(self, points):
        P = np.asarray(points, dtype=float)
        if P.ndim != 2 or P.shape[1] < 1:
            raise ValueError(f'SST points must have shape (n_points, n_joints), got {P.shape}')
        if not np.all(np.isfinite(P)):
            raise ValueError('SST points contain NaN or infinite values')
        m = P.shape[1]
        U = np.unique(P, axis=0)
        if U.shape[0] < m + 1:
            raise ValueError(f'SST needs at least {m + 1} distinct torque samples in {m}-D, got {U.shape[0]}')
        centred = U - U.mean(axis=0)
        s = np.linalg.svd(centred, compute_uv=False)
        if s[-1] <= 1e-9 * max(s[0], 1e-300):
            raise ValueError(f'SST torque samples are degenerate: they span fewer than {m} dimensions '
                             '(all on one hyperplane), so they enclose no volume')
        self.n_joints = m
        self.points = U
        if m == 1:
            self._tri = None
            lo, hi = U.min(), U.max()
            self.vertices = np.array([[lo], [hi]])
            self.volume = float(hi - lo)
        else:
            try:
                self._tri = Delaunay(U)
            except QhullError as exc:
                raise ValueError(f'SST triangulation failed (degenerate samples?): {exc}') from None
            hull_idx = np.unique(self._tri.convex_hull)
            self.vertices = U[hull_idx]
            simplices = U[self._tri.simplices]                      # (S, m+1, m)
            edges = simplices[:, 1:, :] - simplices[:, :1, :]
            fact = float(np.prod(np.arange(1, m + 1)))
            self.volume = float(np.abs(np.linalg.det(edges)).sum() / fact)
        self._tree = cKDTree(self.vertices)
        self.span = np.maximum(np.ptp(U, axis=0), 1e-12)
        self._facets = None

    def outside_by(self, tau):
        """How far tau lies outside the hull, in units of the per-joint span of the samples
        (0 inside): the largest facet violation of the span-normalised hull, i.e. the distance
        to the hull for a point beyond one facet and a lower bound beyond a vertex.  Float or
        array for rows."""
        T, single = self._as_rows(tau)
        Z = T / self.span
        if self._tri is None:
            lo, hi = self.vertices[0, 0] / self.span[0], self.vertices[1, 0] / self.span[0]
            d = np.maximum(np.maximum(lo - Z[:, 0], Z[:, 0] - hi), 0.0)
        else:
            if self._facets is None:
                self._facets = ConvexHull(self.points / self.span).equations      # (F, m+1), unit normals
            F = self._facets
            d = np.maximum((Z @ F[:, :-1].T + F[:, -1]).max(axis=1), 0.0)
        return float(d[0]) if single else d

    def extended(self, points):
        """A new estimate from these samples plus more valid torques ``points`` (rows)."""
        P = np.atleast_2d(np.asarray(points, dtype=float))
        return SST(np.vstack([self.points, P]))

    def _as_rows(self, tau):
        T = np.asarray(tau, dtype=float)
        single = T.ndim == 1
        T = np.atleast_2d(T)
        if T.ndim != 2 or T.shape[1] != self.n_joints:
            raise ValueError(f'tau must have shape ({self.n_joints},) or (N, {self.n_joints}), '
                             f'got {np.shape(tau)}')
        if not np.all(np.isfinite(T)):
            raise ValueError('tau contains NaN or infinite values')
        return T, single

    def contains(self, tau):
        """Whether tau lies in the SST (find_simplex >= 0); bool or bool array for rows."""
        T, single = self._as_rows(tau)
        if self._tri is None:
            inside = (T[:, 0] >= self.vertices[0, 0]) & (T[:, 0] <= self.vertices[1, 0])
        else:
            inside = self._tri.find_simplex(T) >= 0
        return bool(inside[0]) if single else inside

    def nearest_vertex(self, tau):
        """The hull vertex nearest to tau (Alg. 1 line 16); same shape as tau."""
        T, single = self._as_rows(tau)
        _, idx = self._tree.query(T)
        V = self.vertices[idx]
        return V[0] if single else V

    def project(self, tau):
        """Alg. 1 lines 15-17: (tau if inside else nearest hull vertex, moved).

        For one tau returns (array (m,), bool); for rows (array (N, m), bool array).
        """
        T, single = self._as_rows(tau)
        inside = np.atleast_1d(self.contains(T))
        out = T.copy()
        if not np.all(inside):
            out[~inside] = self.nearest_vertex(T[~inside])
        moved = ~inside
        return (out[0], bool(moved[0])) if single else (out, moved)

    def to_dict(self):
        """JSON-able dict.  Only the hull vertices are stored: they span the same region."""
        return {'format': FORMAT, 'version': VERSION, 'vertices': self.vertices.tolist()}

    @classmethod
    def from_dict(cls, d):
        """Rebuild from :meth:`to_dict`; ValueError for another format/version or bad data."""
        if not isinstance(d, dict) or d.get('format') != FORMAT:
            raise ValueError(f'not an {FORMAT} dict')
        if d.get('version') != VERSION:
            raise ValueError(f"SST dict version {d.get('version')!r} is not supported (expected {VERSION})")
        try:
            return cls(d['vertices'])
        except KeyError:
            raise ValueError('SST dict has no vertices') from None
