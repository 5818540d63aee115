"""Static pairs from joint-state streams: stillness on stamps, dwell, creep, missing velocities, bad rows."""
import numpy as np
import pytest

from isl_ros.static_pairs import StillnessDetector, at_limit, static_pairs


def _stream(rate=100.0):
    """Move 1 s, rest 0.5 s at q=(0.3, -0.2) with effort (1, 2), move 1 s, rest 0.1 s, move."""
    t = np.arange(0, 3.0, 1 / rate)
    Q = np.zeros((len(t), 2))
    QD = np.zeros_like(Q)
    moving = (t < 1.0) | ((t >= 1.5) & (t < 2.5)) | (t >= 2.6)
    QD[moving] = 0.5
    Q[:, 0] = 0.3 + np.cumsum(QD[:, 0]) / rate - np.cumsum(QD[:, 0])[np.searchsorted(t, 1.2)] / rate
    Q[:, 1] = -0.2
    TAU = np.tile([1.0, 2.0], (len(t), 1)) + np.random.default_rng(0).normal(0, 0.01, Q.shape)
    return t, Q, QD, TAU


def test_one_pair_per_still_segment_longer_than_dwell():
    t, Q, QD, TAU = _stream()
    pairs, report = static_pairs(t, Q, QD, TAU, dwell=0.2)
    assert len(pairs) == 1 and report['segments'] == 1 and report['short'] >= 1
    p = pairs[0]
    assert p.duration == pytest.approx(0.49, abs=0.011)
    assert p.q == pytest.approx([0.3, -0.2], abs=1e-9)
    assert p.tau == pytest.approx([1.0, 2.0], abs=0.005)


def test_velocities_estimated_from_stamps_when_missing():
    t, Q, _, TAU = _stream()
    pairs, _ = static_pairs(t, Q, None, TAU, dwell=0.2)
    assert len(pairs) == 1 and pairs[0].q == pytest.approx([0.3, -0.2], abs=1e-9)


def test_nan_rows_are_skipped_and_counted_and_split_segments():
    t, Q, QD, TAU = _stream()
    TAU[130] = np.nan          # in the middle of the rest (1.0 .. 1.5 s): 0.29 s + 0.18 s
    pairs, report = static_pairs(t, Q, QD, TAU, dwell=0.15)
    assert report['non_finite'] == 1
    assert len(pairs) == 2 and all(np.all(np.isfinite(p.tau)) for p in pairs)


def test_streaming_reports_once_at_dwell_and_again_after_motion():
    det = StillnessDetector(vel_tol=1e-3, dwell=0.2)
    hits = []
    for k in range(100):
        t = k * 0.01
        moving = 0.3 <= t < 0.4
        r = det.update(t, [0.1 * moving, 0.0], [0.5 if moving else 0.0, 0.0], [1.0, 1.0])
        if r is not None:
            hits.append((round(t, 2), r))
    assert [h[0] for h in hits] == [0.2, 0.6]
    assert hits[0][1].tau == pytest.approx([1.0, 1.0])


def test_creep_below_vel_tol_is_not_still_with_pos_tol():
    det = StillnessDetector(vel_tol=1e-3, dwell=0.5, pos_tol=1e-4)
    got = [det.update(k * 0.01, [9e-4 * k * 0.01], [9e-4]) for k in range(100)]
    assert all(g is None for g in got)
    det = StillnessDetector(vel_tol=1e-3, dwell=0.5)
    assert any(det.update(k * 0.01, [9e-4 * k * 0.01], [9e-4]) is not None for k in range(100))


def test_stamp_going_back_restarts_the_segment():
    det = StillnessDetector(dwell=0.2)
    for k in range(15):
        assert det.update(5.0 + k * 0.01, [0.0], [0.0]) is None
    assert det.update(0.0, [0.0], [0.0]) is None and det.time_resets == 1
    assert det.segment().t_start == 0.0


def test_at_limit_needs_the_joint_pressed_against_it():
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    assert at_limit([-1.0, 0.0], [0.0, 0.0], lower, upper).tolist() == [True, False]
    assert at_limit([-1.0, 1.0], [0.5, 0.0], lower, upper).tolist() == [False, True]
