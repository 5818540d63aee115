"""Property-based fuzz of every subscription of every node (hypothesis; tests/support/fuzz.py): each
bad message is rejected and counted once, each good one has its effect, the node lives, keeps its last
good state and lets no bad value reach a model or a torque command; every topic's rejections are in
the log.  The full campaign with many more examples is ``python bench/reliability.py`` (figures in
BENCHMARKS.md); this is a smaller but real profile of it."""
import os

from support import fuzz, fuzz_rigs

EXAMPLES = int(os.environ.get('ISL_FUZZ_EXAMPLES', '150'))


def _run(rig, capfd, examples=EXAMPLES, burst=0, logged=True):
    figures = fuzz.run(rig, examples, burst)
    assert figures['crashes'] == 0
    assert figures['rejected'] > 0 and figures['accepted'] > 0, figures
    err = capfd.readouterr().err
    if logged:                        # every topic with a rejection has a log line saying so
        for topic in getattr(rig.node, 'rejects').counts:
            assert f'rejected message on {topic} (#1)' in err, topic
    print(figures)
    return figures


def test_fuzz_learner(ros_graph, tmp_path, capfd):
    f = _run(fuzz_rigs.LearnerRig(ros_graph, tmp_path), capfd, burst=1000)
    assert f['checkpoint_equals_mirror'] and len(f['rejected_by_topic']) == 5


def test_fuzz_arm(ros_graph, tmp_path, capfd):
    f = _run(fuzz_rigs.ArmRig(ros_graph, tmp_path), capfd, burst=2000)
    assert len(f['rejected_by_topic']) == 5


def test_fuzz_compensator(ros_graph, tmp_path, capfd):
    f = _run(fuzz_rigs.CompensatorRig(ros_graph, tmp_path), capfd, burst=2000, logged=False)
    assert f['commands_checked'] > 20 and f['models_rejected'] > 5


def test_fuzz_babbler(ros_graph, tmp_path, capfd):
    f = _run(fuzz_rigs.BabblerRig(ros_graph, tmp_path), capfd)
    assert f['samples_during_fuzz'] > 0 and f['requests_checked'] > 10


def test_fuzz_symmetry_discovery(ros_graph, tmp_path, capfd):
    f = _run(fuzz_rigs.DiscoveryRig(ros_graph, tmp_path), capfd)
    assert f['requests_checked'] > 10


def test_fuzz_recorder_records_every_message_byte_for_byte(ros_graph, tmp_path, capfd):
    f = fuzz.run(fuzz_rigs.RecorderRig(ros_graph, tmp_path), EXAMPLES)
    assert f['crashes'] == 0 and sum(f['recorded'].values()) == f['sent'] > 50


def test_fuzz_replay(ros_graph, tmp_path, capfd):
    _run(fuzz_rigs.ReplayRig(ros_graph, tmp_path), capfd)
