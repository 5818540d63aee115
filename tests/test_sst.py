"""SST (paper Sec. III-A-1, Alg. 1 l. 15-17) on known shapes."""
import numpy as np
import pytest

from isl_ros.sst import SST

SQUARE = [[0, 0], [2, 0], [2, 2], [0, 2], [1, 1], [0.5, 1.5]]


def test_square_contains_nearest_project_volume():
    s = SST(SQUARE)
    assert s.volume == pytest.approx(4.0)
    assert sorted(map(tuple, s.vertices)) == [(0, 0), (0, 2), (2, 0), (2, 2)]
    np.testing.assert_array_equal(s.contains([[1, 1], [1.9, 0.1], [2.1, 1], [-0.01, 1]]),
                                  [True, True, False, False])
    assert s.contains([1.0, 1.0]) is True
    np.testing.assert_array_equal(s.nearest_vertex([3.0, 2.5]), [2, 2])
    np.testing.assert_array_equal(s.nearest_vertex([1.2, 0.9]), [2, 0])   # a hull vertex, not (1, 1)
    tau, moved = s.project([0.5, 0.5])
    assert not moved and np.array_equal(tau, [0.5, 0.5])
    tau, moved = s.project([-1.0, 1.5])
    assert moved and np.array_equal(tau, [0, 2])
    T, M = s.project([[0.5, 0.5], [5, -1]])
    np.testing.assert_array_equal(T, [[0.5, 0.5], [2, 0]])
    np.testing.assert_array_equal(M, [False, True])


def test_triangle_3d_and_1d():
    t = SST([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    assert t.volume == pytest.approx(1 / 6)
    assert t.contains([0.1, 0.1, 0.1]) and not t.contains([0.5, 0.5, 0.5])
    np.testing.assert_array_equal(t.project([0.9, 0.5, 0.0])[0], [1, 0, 0])
    one = SST([[-1.0], [3.0], [0.5]])
    assert one.volume == 4.0 and one.contains([0.0]) and not one.contains([3.5])
    assert one.project([5.0]) == (pytest.approx([3.0]), True)


def test_round_trip_dict():
    rng = np.random.default_rng(0)
    s = SST(rng.normal(size=(200, 3)))
    r = SST.from_dict(s.to_dict())
    T = rng.normal(size=(500, 3)) * 1.5
    np.testing.assert_array_equal(r.contains(T), s.contains(T))
    np.testing.assert_array_equal(r.nearest_vertex(T), s.nearest_vertex(T))
    assert r.volume == pytest.approx(s.volume)
    with pytest.raises(ValueError):
        SST.from_dict({'format': 'isl_ros.sst', 'version': 99, 'vertices': []})
    with pytest.raises(ValueError):
        SST.from_dict({'vertices': SQUARE})


@pytest.mark.parametrize('points', [
    [[0, 0], [1, 1]],                               # too few
    [[0, 0], [1, 1], [2, 2], [3, 3]],               # collinear in 2-D
    [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]],   # coplanar in 3-D
    [[0, 0], [0, 0], [0, 0]],                       # duplicates
    [[0, 0], [1, 0], [0, np.nan]],
    [1, 2, 3],
])
def test_degenerate_inputs_raise(points):
    with pytest.raises(ValueError):
        SST(points)


def test_bad_query():
    s = SST(SQUARE)
    with pytest.raises(ValueError):
        s.contains([1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        s.project([np.nan, 0.0])


def test_outside_by_is_the_span_normalised_distance_and_extended_grows():
    s = SST([[0, 0], [2, 0], [2, 4], [0, 4]])            # spans 2 and 4
    assert s.outside_by([1.0, 2.0]) == 0.0
    assert s.outside_by([2.2, 2.0]) == pytest.approx(0.1)   # 0.2 beyond a facet of a span-2 joint
    assert s.outside_by([1.0, 4.4]) == pytest.approx(0.1)   # 0.4 beyond, span 4
    np.testing.assert_allclose(s.outside_by([[1, 1], [-1, 2]]), [0.0, 0.5])
    t = s.extended([[2.2, 2.0]])
    assert t.contains([2.1, 2.0]) and not s.contains([2.1, 2.0])
    assert len(t.points) == len(s.points) + 1 and t.outside_by([2.2, 2.0]) == 0.0
    one = SST([[0.0], [2.0]])
    assert one.outside_by([2.5]) == pytest.approx(0.25) and one.outside_by([1.0]) == 0.0
