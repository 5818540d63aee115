"""Crashes and restarts in a whole ``learn`` run (its nodes as processes, tests/support/crashes.py): the
learner, then the babbler, then the arm are SIGKILLed mid-run; learn respawns each (launch's respawn),
the run completes, metrics.json counts the respawns per node; the learner resumes from its checkpoint and
the samples it lost are counted and bounded by the checkpoint interval; the learner keeps its model when
the babbler dies; the babbler waits for a killed arm, says so, and goes on with the new arm (whose sim
time starts from 0 again: time jumps backwards); no torque any node sent was unsafe."""
import pytest

from conftest import fresh_domain_id
from support import crashes


@pytest.mark.timeout(300)
def test_learn_survives_its_learner_babbler_and_arm_killed_mid_run(tmp_path):
    period = 1.0
    f = crashes.crash_run(tmp_path / 'run', fresh_domain_id(), checkpoint_period=period)
    print(f)
    assert f['exit_code'] == 0, f['output_tail']
    m = f['metrics']
    assert m['respawns'] == {'arm': 1, 'learner': 1, 'babbler': 1}, m['respawn_events']
    assert [e['node'] for e in m['respawn_events']] == list(crashes.KILL_ORDER)
    assert all(e['exit_code'] == -9 and e['respawned'] for e in m['respawn_events'])
    # the learner resumed from its checkpoint: it lost what came after it, bounded by the interval
    lk = f['kills']['learner']
    assert lk['resumed_samples'] > 0
    assert 0 <= lk['lost_at_crash'] <= lk['sent_in_checkpoint_window'], lk
    # and the samples sent until the new learner heard the babbler again; it counted them all, and shows them
    assert lk['lost_at_crash'] <= m['samples_lost'] <= lk['lost_at_crash'] + lk['sent_until_heard'] + 1, (lk, m)
    assert int(float(f['learner_final']['samples_lost'])) == m['samples_lost']
    # the babbler killed: the learner kept its model, a new babbler went on with the rest of the budget
    bk = f['kills']['babbler']
    assert bk['learner_applied_min_after'] >= bk['learner_applied_before'], bk
    assert bk['source_restarts'] == 1 and bk['same_source'], bk      # the learner saw seq 1 again, once
    assert bk['new_babbler_first_seq_seen'] < bk['old_babbler_last_seq'], bk
    assert crashes.model_samples(tmp_path / 'run' / 'model.npz') >= bk['learner_applied_before']
    assert m['samples'] >= f['budget'], 'the run stopped short of its budget'
    # the arm killed: the babbler waited, said so, and went on with the new arm
    ak = f['kills']['arm']
    assert ak['babbler_waiting'].startswith('waiting for the arm') and ak['arm_silences'] >= 1, ak
    assert 'waiting for the arm' in ak['babbler_message']
    # nothing unsafe was ever sent as a torque, across the whole run and its three crashes
    assert f['violations'] == [] and f['torques_checked']['requests'] > 100, f['torques_checked']
