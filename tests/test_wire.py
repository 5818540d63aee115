"""The wire contract: row tables pack, encode, decode and unpack; bad messages are refused."""
import numpy as np
import pytest

from isl_ros import wire


def test_sample_round_trip_and_fields():
    rows = wire.SAMPLE.pack(3, source=7, seq=[1, 2], w=0.5, tau=[[1, 2, 3], [4, 5, 6]], q=[0.1, 0.2, 0.3])
    assert rows.shape == (2, wire.SAMPLE.columns(3)) == (2, 9)
    back, n = wire.SAMPLE.decode(wire.SAMPLE.encode(rows))
    assert n == 3
    f = wire.SAMPLE.unpack(back, n)
    assert f['source'].tolist() == [7, 7] and f['seq'].tolist() == [1, 2] and f['w'].tolist() == [0.5, 0.5]
    assert f['tau'].tolist() == [[1, 2, 3], [4, 5, 6]] and f['q'][1].tolist() == [0.1, 0.2, 0.3]


def test_relations_width_is_n_plus_2_squared_and_A_unpacks_as_matrix():
    for n in (1, 2, 3, 4):
        assert wire.RELATIONS.columns(n) == (n + 2) ** 2
        assert wire.RELATIONS.joints((n + 2) ** 2) == n
    A = np.arange(9.0).reshape(3, 3)
    row = wire.RELATIONS.pack(3, upsilon=[1, -1, 1], A=A, d=0, lower=-1, upper=1, exact=1, rms=0, support=5,
                              source=0)
    assert np.array_equal(wire.RELATIONS.unpack(row, 3)['A'][0], A)


def test_empty_table_keeps_its_width():
    msg = wire.RELATIONS.encode(np.zeros((0, 16)), n=2)
    rows, n = wire.RELATIONS.decode(msg, n=2)
    assert rows.shape == (0, 16) and n == 2


@pytest.mark.parametrize('bad, why', [
    (lambda: wire.PREDICT_REP.encode([[1.0, 2.0, 3.0]]), 'expected schema'),
    (lambda: wire.SAMPLE.encode([[1.0, 1.0, 1.0, np.nan, 0.0]]), 'NaN'),
    (lambda: wire.SAMPLE.encode([[1.0, 1.0, 1.0, 2.0]]), 'fit no number of joints'),
])
def test_bad_messages_are_refused_with_a_reason(bad, why):
    with pytest.raises(wire.BadMessage, match=why):
        wire.SAMPLE.decode(bad())


def test_wrong_width_for_the_given_joints_and_lying_layout():
    msg = wire.SAMPLE.encode(np.zeros((1, 7)))
    with pytest.raises(wire.BadMessage, match='needs 9 columns'):
        wire.SAMPLE.decode(msg, n=3)
    msg.data = msg.data[:-1]
    with pytest.raises(wire.BadMessage, match='layout says'):
        wire.SAMPLE.decode(msg)


def test_topic_names_are_relative_and_schemas_unique():
    names = [v for k, v in vars(wire).items() if k.isupper() and isinstance(v, str)]
    assert names and all(not n.startswith('/') for n in names)
    assert len(wire.TABLES) == len({t.name for t in wire.TABLES.values()})
    assert set(wire.STATUS_NAMES) == {wire.SETTLED, wire.JOINT_LIMIT, wire.TIMEOUT, wire.MOVING}


def test_source_ids_are_stable_and_exact_in_float64():
    a = wire.source_id('/arm1/babbler')
    assert a == wire.source_id('/arm1/babbler') != wire.source_id('/arm2/babbler')
    assert 0 <= a < 2 ** 31 and float(a) == a
