"""Reduction factors at equal accuracy: reach-and-stay, a common error, 'not reached'."""
import numpy as np
import pytest

from isl_ros.reduction import common_error, reduction, samples_to_reach


def test_reach_and_stay_below():
    s = [100, 200, 300, 400, 500]
    e = [5.0, 0.9, 1.2, 0.8, 0.7]
    assert samples_to_reach(s, e, 1.0) == 400, 'the dip at 200 does not count: it goes back above'
    assert samples_to_reach(s, e, 5.0) == 100
    assert samples_to_reach(s, e, 0.5) is None
    assert samples_to_reach(s, [0.1, 0.1, 0.1, 0.1, 2.0], 1.0) is None, 'above at the end: not reached'
    assert samples_to_reach(s, [0.1, np.nan, 0.1, 0.1, 0.1], 1.0) == 300, 'NaN is never below'
    assert samples_to_reach([], [], 1.0) is None
    with pytest.raises(ValueError):
        samples_to_reach([2, 1], [0.0, 0.0], 1.0)


def test_vector_errors_need_every_component():
    s = [10, 20, 30]
    e = [[0.5, 2.0], [0.5, 0.5], [0.4, 0.6]]
    assert samples_to_reach(s, e, [1.0, 1.0]) == 20
    assert samples_to_reach(s, e, [1.0, 0.55]) is None


def test_factor_at_the_worse_final_error():
    without = ([1000, 2000, 4000, 8000], [1.0, 0.5, 0.3, 0.2])
    with_ = ([100, 200, 400], [0.5, 0.15, 0.1])
    r = reduction(without, with_, labels=('without', 'with'))
    assert r.error == pytest.approx(0.2), 'the worse of the two final errors'
    assert (r.samples_a, r.samples_b) == (8000, 200)
    assert r.factor == pytest.approx(40.0)
    assert r.text().startswith('40.0x')
    assert r.as_dict()['factor'] == pytest.approx(40.0)


def test_no_factor_when_one_run_does_not_reach_the_target():
    without = ([1000, 30000], [2.0, 1.4])
    with_ = ([100, 3000], [1.5, 0.9])
    r = reduction(without, with_, target=1.0, labels=('without', 'with'))
    assert r.samples_a is None and r.samples_b == 3000 and r.factor is None
    assert 'without not reached in 30,000 samples' in r.text() and 'no factor' in r.text()
    # the budget ratio is what the old report quoted; the common error gives the honest factor
    r2 = reduction(without, with_, labels=('without', 'with'))
    assert r2.error == pytest.approx(1.4) and r2.samples_a == 30000 and r2.samples_b == 3000
    assert common_error(without, with_, target=[1.0, 2.0]).tolist() == [1.0, 2.0]
