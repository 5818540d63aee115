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


# ---------------------------------------------------------------------------- plausibility bounds
from hypothesis import given, settings, strategies as st  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402


def _good_sample(n=2):
    return wire.SAMPLE.pack(n, source=7, seq=[1, 2], w=[0.5, 1.0], tau=[[1.0, -2.0], [0.0, 3.0]],
                            q=[[0.1, 0.2], [-3.0, 3.0]])


ABSURD = st.sampled_from([1e300, -1e300, 1e6, -1e6, 2e4, 1e-3 + 1, -0.5, 0.5, 2 ** 60])


@settings(max_examples=100, deadline=None, database=None)
@given(column=st.integers(0, wire.SAMPLE.columns(2) - 1), row=st.integers(0, 1), value=ABSURD)
def test_every_sample_field_beyond_its_bound_is_refused_naming_the_field(column, row, value):
    rows = _good_sample()
    rows[row, column] = value
    field = [k for k, w in wire.SAMPLE.fields for _ in range(2 if w == 'n' else 1)][column]
    b = wire.SAMPLE.bound(field)
    if b.violation([value]) is None:                  # e.g. w = 0.5 or a plausible q: accepted
        assert wire.SAMPLE.decode(wire.SAMPLE.encode(rows))[0][row, column] == value
        return
    with pytest.raises(wire.BadMessage, match=f"field '{field}'"):
        wire.SAMPLE.decode(wire.SAMPLE.encode(rows))


def test_bounds_of_ids_sequences_codes_and_rows():
    assert wire.SAMPLE.decode(wire.SAMPLE.encode(_good_sample()))[1] == 2
    for field, value in (('seq', 0), ('seq', -3), ('seq', 1.5), ('source', -1), ('w', 1.01), ('tau', 1e4 + 1)):
        with pytest.raises(wire.BadMessage, match=f"'{field}'"):
            wire.SAMPLE.decode(wire.SAMPLE.encode(wire.SAMPLE.pack(2, **{**dict(
                source=7, seq=1, w=1.0, tau=[0.0, 0.0], q=[0.0, 0.0]), field: value})))
    with pytest.raises(wire.BadMessage, match='at least 1 row'):
        wire.SAMPLE.decode(wire.SAMPLE.encode(np.zeros((0, 7)), n=2))
    rows = wire.SETTLED_REP.pack(1, id=5, status=7, clamped=0, sim_time=1.0, q=0.1, qd=0.0, tau=0.0)
    with pytest.raises(wire.BadMessage, match="'status'"):
        wire.SETTLED_REP.decode(wire.SETTLED_REP.encode(rows))
    rel = wire.RELATIONS.pack(1, upsilon=-1, A=-1, d=0, lower=-3, upper=3, exact=1, rms=0, support=3, source=9)
    with pytest.raises(wire.BadMessage, match="'source'"):
        wire.RELATIONS.decode(wire.RELATIONS.encode(rel))
    assert wire.RELATIONS.decode(wire.RELATIONS.encode(np.zeros((0, 9)), n=1))[0].shape == (0, 9)
    msg = wire.SAMPLE.encode(_good_sample())
    msg.layout.dim[1].label = 'cols'
    with pytest.raises(wire.BadMessage, match="'columns'"):
        wire.SAMPLE.decode(msg)


def _js(names, pos, vel=(), eff=()):
    return JointState(name=list(names), position=[float(v) for v in pos], velocity=[float(v) for v in vel],
                      effort=[float(v) for v in eff])


def test_joint_state_checked_matched_by_name_and_bounded():
    js = wire.joint_state(_js(['b', 'a'], [2.0, 1.0], [0.2, 0.1]), names=['a', 'b'])
    assert js.q.tolist() == [1.0, 2.0] and js.qd.tolist() == [0.1, 0.2] and js.effort is None
    assert wire.joint_state(_js([], [1.0, 2.0]), n=2).names == ()
    for msg, why in ((_js(['a'], []), 'without positions'), (_js(['a'], [1.0, 2.0]), '2 positions for 1 names'),
                     (_js(['a', 'a'], [1.0, 2.0]), 'twice'), (_js(['a', 'b'], [1.0, 2.0], [0.0]), 'velocity'),
                     (_js(['a', 'b'], [np.nan, 2.0]), 'NaN'), (_js(['a', 'b'], [1e6, 2.0]), 'plausibility'),
                     (_js(['a', 'b'], [1.0, 2.0], [], [1e300, 0.0]), 'effort beyond'),
                     (_js(['a', 'c'], [1.0, 2.0]), 'lacks joints')):
        with pytest.raises(wire.BadMessage, match=why):
            wire.joint_state(msg, names=['a', 'b'])
    with pytest.raises(wire.BadMessage, match='expected 3'):
        wire.joint_state(_js(['a', 'b'], [1.0, 2.0]), n=3)
