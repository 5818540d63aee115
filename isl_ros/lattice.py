"""Rank-1 lattice rules for batch sampling (paper Sec. V-B-3, Sloan & Kachoyan 1985).

x_k = frac(k z / N), k = 0..N-1, with a Korobov generating vector
z = (1, a, a^2, ..., a^(d-1)) mod N.  The multiplier a is chosen by minimising
the figure of merit P_2 (Sloan & Joe, "Lattice Methods for Multiple
Integration", 1994, Eq. 5.7): the worst-case squared error of the rule for
periodic functions in the weighted Korobov space with alpha = 2,

    P_2(z, N) = -1 + (1/N) sum_k prod_j [1 + 2 pi^2 B_2({k z_j / N})],
    B_2(x) = x^2 - x + 1/6.

Plain numpy.  Smaller P_2 is better.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np


def p2_merit(z, N):
    """Figure of merit P_2(z, N) of the rank-1 lattice with generator z (lower is better)."""
    z = np.asarray(z, dtype=np.int64)
    k = np.arange(int(N), dtype=np.int64)[:, None]
    x = np.mod(k * z[None, :], int(N)) / float(N)
    b2 = x * x - x + 1.0 / 6.0
    return float(np.mean(np.prod(1.0 + 2.0 * math.pi ** 2 * b2, axis=1)) - 1.0)


def korobov_vector(a, N, dim):
    """z = (1, a, a^2, ..., a^(dim-1)) mod N."""
    z = [1]
    for _ in range(dim - 1):
        z.append((z[-1] * int(a)) % int(N))
    return np.array(z, dtype=np.int64)


@lru_cache(maxsize=128)
def _best_korobov(N, dim, max_candidates):
    if dim == 1 or N <= 2:
        return tuple(korobov_vector(1, N, dim))
    cands = [a for a in range(1, N) if math.gcd(a, N) == 1]
    if len(cands) > max_candidates:
        idx = np.linspace(0, len(cands) - 1, max_candidates).round().astype(int)
        cands = [cands[i] for i in np.unique(idx)]
    best, best_a = np.inf, 1
    for a in cands:
        z = korobov_vector(a, N, dim)
        if dim > 1 and len(set((z % N).tolist())) < dim:   # repeated components: poor
            continue
        m = p2_merit(z, N)
        if m < best:
            best, best_a = m, a
    return tuple(korobov_vector(best_a, N, dim))


def korobov_generator(N, dim, max_candidates=400):
    """Korobov generating vector minimising P_2 over a (gcd(a, N) = 1).

    All admissible a are searched when there are at most ``max_candidates``,
    otherwise an evenly spread subset of that size.  Cached.
    """
    return np.array(_best_korobov(int(N), int(dim), int(max_candidates)), dtype=np.int64)


def rank1_lattice(N, dim, generator=None):
    """N points x_k = frac(k z / N) in [0, 1)^dim (rank-1 lattice rule).

    ``generator``: integer vector z (default :func:`korobov_generator`).
    """
    N, dim = int(N), int(dim)
    if N < 1 or dim < 1:
        raise ValueError('N and dim must be >= 1')
    z = korobov_generator(N, dim) if generator is None else np.asarray(generator, dtype=np.int64)
    if z.shape != (dim,):
        raise ValueError(f'generator must have shape ({dim},)')
    k = np.arange(N, dtype=np.int64)[:, None]
    return np.mod(k * z[None, :], N) / float(N)


def lattice_in_box(N, lower, upper, shift=None, generator=None):
    """Rank-1 lattice scaled to the box [lower, upper).

    ``shift``: None (no shift), a vector in [0, 1)^dim, or a numpy Generator
    (random Cranley-Patterson shift, x -> frac(x + u)).
    """
    lower = np.atleast_1d(np.asarray(lower, dtype=float))
    upper = np.atleast_1d(np.asarray(upper, dtype=float))
    X = rank1_lattice(N, lower.size, generator)
    if shift is not None:
        u = shift.uniform(size=lower.size) if isinstance(shift, np.random.Generator) \
            else np.asarray(shift, dtype=float)
        X = np.mod(X + u, 1.0)
    return lower + X * (upper - lower)


def lattice_in_region(N, lower, upper, contains, shift=None, probe=4000, search=12):
    """About N points of a rank-1 lattice of the box [lower, upper) inside a region.

    ``contains(X) -> bool array`` (e.g. ``BCTS.contains``).  The inside fraction is measured
    on a probe lattice of max(``probe``, 20 N) points; then the lattice size M is chosen
    among the ``search`` sizes on either side of N / fraction so that the number of its points
    inside is closest to N (the lattice structure is kept, so not always exactly N).  Raises
    ValueError if no probe point is inside (an empty region).
    """
    N = int(N)
    frac = float(np.mean(np.asarray(contains(lattice_in_box(max(probe, 20 * N), lower, upper, shift=shift)))))
    if frac == 0.0:
        raise ValueError(f'no point of a {max(probe, 20 * N)}-point lattice lies inside the region')
    M0 = int(round(N / frac))
    best = None
    for M in range(max(N, M0 - search), M0 + search + 1):
        X = lattice_in_box(M, lower, upper, shift=shift)
        X = X[np.asarray(contains(X), dtype=bool)]
        if best is None or abs(len(X) - N) < abs(len(best) - N):
            best = X
        if len(X) == N:
            break
    return best
