"""Tests of isl_ros.lattice (rank-1 lattice rules, Sloan & Kachoyan 1985)."""
import math

import numpy as np
import pytest

from isl_ros.lattice import (korobov_generator, korobov_vector, lattice_in_box, lattice_in_region,
                             p2_merit, rank1_lattice)
from isl_ros.symmetry.analytic import bcts_2r


def test_rank1_lattice_count_and_range():
    for N, d in ((1, 2), (17, 1), (101, 2), (701, 3)):
        X = rank1_lattice(N, d)
        assert X.shape == (N, d)
        assert np.all(X >= 0) and np.all(X < 1)
        assert len({tuple(np.round(x * N).astype(int)) for x in X}) == N   # distinct points
    np.testing.assert_allclose(rank1_lattice(5, 2, [1, 2])[3], [3 / 5, 1 / 5])
    with pytest.raises(ValueError):
        rank1_lattice(10, 2, [1, 2, 3])
    with pytest.raises(ValueError):
        rank1_lattice(0, 2)


def test_chosen_generator_beats_random_generators():
    rng = np.random.default_rng(0)
    for N, d in ((251, 2), (701, 3)):
        z = korobov_generator(N, d)
        assert z[0] == 1 and np.array_equal(z, korobov_vector(z[1], N, d))
        best = p2_merit(z, N)
        for _ in range(10):
            zr = np.r_[1, rng.integers(1, N, d - 1)]
            assert best < p2_merit(zr, N)


def test_p2_merit_known_value():
    # N = 1: the single point 0, P_2 = (1 + 2 pi^2 / 6)^d - 1
    assert math.isclose(p2_merit([1, 1], 1), (1 + math.pi ** 2 / 3) ** 2 - 1)


def test_lattice_in_box_and_shift():
    lo, hi = np.array([-1.0, 2.0, 0.0]), np.array([1.0, 3.0, 5.0])
    X = lattice_in_box(200, lo, hi)
    assert X.shape == (200, 3) and np.all(X >= lo) and np.all(X < hi)
    Xs = lattice_in_box(200, lo, hi, shift=np.random.default_rng(1))
    assert np.all(Xs >= lo) and np.all(Xs < hi) and not np.allclose(X, Xs)
    np.testing.assert_allclose(lattice_in_box(200, lo, hi, shift=np.zeros(3)), X)


def test_lattice_in_region_bcts():
    B = bcts_2r()
    lo, hi = [-math.pi] * 2, [math.pi] * 2
    X = lattice_in_region(300, lo, hi, B.contains)
    assert abs(len(X) - 300) <= 3 and np.all(B.contains(X))           # the lattice size nearest to N inside
    assert B.fraction_discovered(X, resolution=12) > 0.95
    with pytest.raises(ValueError, match='no point'):
        lattice_in_region(10, lo, hi, lambda X: np.zeros(len(X), bool))
