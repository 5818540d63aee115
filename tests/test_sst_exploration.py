"""SST exploration: the random walk collects only torques that held the arm."""
import numpy as np

from isl_ros.sst_exploration import SSTExploration


def toy_outcome(tau):
    """A toy arm whose SST is the disc |tau| <= 1."""
    return 'settled' if np.linalg.norm(tau) <= 1.0 else 'joint_limit'


def test_walk_stays_in_the_toy_sst_and_adapts_its_step():
    ex = SSTExploration(np.zeros(2), [10.0, 10.0], step=0.3, rng=np.random.default_rng(0))
    homes = 0
    for _ in range(2000):
        tau = ex.next_torque()
        homes += ex.observe(tau, toy_outcome(tau))
    P = ex.points
    assert np.all(np.linalg.norm(P, axis=1) <= 1.0)
    assert len(P) > 300, 'the adapted step keeps a useful share of tries valid'
    assert homes == len(ex.invalid_tau)
    assert ex.step < 0.3, 'a box 10x the SST makes the step shrink'
    # the walk covers the disc, not just a corner of it
    assert np.ptp(P[:, 0]) > 1.5 and np.ptp(P[:, 1]) > 1.5


def test_bad_box_is_rejected():
    import pytest
    with pytest.raises(ValueError):
        SSTExploration(np.zeros(2), [1.0, -1.0])
    with pytest.raises(ValueError):
        SSTExploration(np.zeros(2), [1.0])
