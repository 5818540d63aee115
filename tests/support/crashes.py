"""A whole ``learn`` run (its nodes as processes) whose nodes are SIGKILLed one after another, watched from
outside: what ``tests/test_crashes.py`` asserts and ``bench/reliability.py`` reports.

``crash_run`` starts ``python -m isl_ros.tools.learn`` (2R, trig, ``--interface`` sim or standard) on
its own domain and watches it from a private context here: every sample on ``isl/samples`` (wall time,
source, seq), every node's diagnostics, and every torque any node sends (:class:`TorqueWitness`, with the
arm's URDF limits from ``robot_description``).  In this order it SIGKILLs

* the learner, once it has checkpointed (the run's ``checkpoint_period``): it must come back, resume
  from the checkpoint and say how many samples it lost (``samples_lost``);
* the babbler, once the resumed learner learns: the learner must keep its model (``samples_applied``
  never falls), a new babbler goes on with the rest of the budget;
* the arm, once the new babbler's samples arrive: the babbler must wait for it (its diagnostics say
  ``waiting for the arm``) and go on once a new arm (its sim time from 0 again) is up.

The run must then complete (exit 0) with ``run.respawns`` = one per node in metrics.json.
"""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np

KILL_ORDER = ('learner', 'babbler', 'arm')


def node_pid(parent, name):
    """The pid of the child of ``parent`` that runs node ``name`` (``-r __node:=name``), or None."""
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as f:
                ppid = int(f.read().rsplit(')', 1)[1].split()[1])
            if ppid != parent:
                continue
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                argv = f.read().split(b'\0')
        except (OSError, ValueError, IndexError):
            continue
        if f'__node:={name}'.encode() in argv:
            return int(entry)
    return None


class Watch:
    """What a bystander sees of the run: samples, diagnostics (per node, over time) and torques."""

    def __init__(self, domain):
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64MultiArray
        from conftest import RosGraph
        from isl_ros import wire
        from support.fuzz import TorqueWitness
        self.wire = wire
        self.graph = RosGraph(domain)
        node = self.graph.node('crash_watch')
        self.samples = []              # (wall, source, seq)
        self.diag = {}                 # node -> latest key/values
        self.history = []              # (wall, node, kv)
        node.create_subscription(Float64MultiArray, wire.SAMPLES, self._on_samples, wire.RELIABLE)
        node.create_subscription(DiagnosticArray, wire.DIAGNOSTICS, self._on_diag, 100)
        self.witness = TorqueWitness(node)

    def _on_samples(self, msg):
        try:
            rows, n = self.wire.SAMPLE.decode(msg, None)
        except self.wire.BadMessage:
            return
        f = self.wire.SAMPLE.unpack(rows, n)
        now = time.monotonic()
        self.samples += [(now, int(s), int(q)) for s, q in zip(f['source'], f['seq'])]

    def _on_diag(self, msg):
        now = time.monotonic()
        for st in msg.status:
            who = st.name.rsplit('/', 1)[-1]
            kv = {k.key: k.value for k in st.values}
            kv['_message'] = st.message
            self.diag[who] = kv
            self.history.append((now, who, kv))

    def num(self, who, key, default=-1.0):
        try:
            return float(self.diag.get(who, {}).get(key, default))
        except ValueError:
            return default

    def spin_until(self, predicate, timeout, proc, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return
            if proc.poll() is not None:
                raise AssertionError(f'learn ended (exit {proc.returncode}) while waiting for {what}')
            self.graph.spin_for(0.05)
        raise AssertionError(f'{what}: not within {timeout:g} s')

    def close(self):
        self.graph.close()


def _kill(proc, name):
    pid = node_pid(proc.pid, name)
    assert pid is not None, f'no process of node {name} under learn (pid {proc.pid})'
    os.kill(pid, signal.SIGKILL)
    return pid, time.monotonic()


def crash_run(out, domain, interface='sim', budget=10000, checkpoint_period=1.0, timeout=240.0, respawn_delay=2.0):
    """Run learn with three SIGKILLs (module docstring); -> figures (dict) for the asserts and the bench.

    ``respawn_delay`` (learn --respawn-delay): 2 s keeps the killed arm away longer than the clients'
    silence threshold (arm_client.ARM_SILENT, 1 s), so that they have something to wait for; with 0.5 s
    a new arm process on an idle machine can be up before anyone notices it was gone."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    argv = [sys.executable, '-m', 'isl_ros.tools.learn', '--robot', '2r', '--learner', 'trig', '--quiet',
            '--max-samples', str(budget), '--interface', interface, '--out', str(out),
            '--param', f'learner.checkpoint_period:={checkpoint_period}', '--respawn-delay', str(respawn_delay)]
    if interface == 'standard':
        argv += ['--real-time-factor', '20', '--sst-samples', '12']
    watch = Watch(domain)
    os.makedirs(str(out), exist_ok=True)
    log_path = os.path.join(str(out), 'learn_output.txt')     # read back on failure: what learn said
    log = open(log_path, 'w')
    proc = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT, text=True)
    fig = {'interface': interface, 'budget': budget, 'checkpoint_period_s': checkpoint_period,
           'respawn_delay_s': respawn_delay}
    t0 = time.monotonic()
    try:
        try:
            fig.update(_kill_and_watch(watch, proc, checkpoint_period, timeout))
        except AssertionError as exc:
            log.flush()
            with open(log_path) as f:
                raise AssertionError(f'{exc}\n--- learn said (last 4000 characters):\n{f.read()[-4000:]}') from None
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        log.close()
        watch.close()
    with open(log_path) as f:
        output = f.read()
    fig['exit_code'] = proc.returncode
    fig['output_tail'] = output[-3000:]
    fig['wall_s'] = round(time.monotonic() - t0, 1)
    path = os.path.join(str(out), 'metrics.json')
    if os.path.exists(path):
        with open(path) as f:
            m = json.load(f)
        fig['metrics'] = {'samples': m.get('samples'), 'respawns': m['run'].get('respawns'),
                          'respawn_events': m['run'].get('respawn_events'),
                          'samples_lost': int(float(m['run']['learner_status'].get('samples_lost', -1))),
                          'final_rmse': m.get('targets', {}).get('test', {})}
    fig['samples_seen'] = len(watch.samples)
    return fig


def _kill_and_watch(w, proc, checkpoint_period, timeout):
    """The three kills and what the watch saw of each, then the run to its end (-> figures)."""
    fig = {'kills': {}}
    # 1. the learner, after a checkpoint of some samples (a checkpoint is at most checkpoint_period old)
    w.spin_until(lambda: w.num('learner', 'samples_applied', 0) >= 20 and len(w.samples) >= 20, 150, proc,
                 'the first samples learned')
    w.graph.spin_for(checkpoint_period + 0.3)
    seq_at_kill = max(q for _, _, q in w.samples)
    pid, t_kill = _kill(proc, 'learner')
    w.diag.pop('learner', None)
    w.spin_until(lambda: w.num('learner', 'resumed_samples', 0) > 0, 60, proc, 'the learner resumed')
    t_back = time.monotonic()
    w.spin_until(lambda: w.num('learner', 'samples_lost', -1) > 0 or
                 w.num('learner', 'samples_applied', 0) > w.num('learner', 'resumed_samples', 0), 60, proc,
                 'the resumed learner learning')
    t_hears = time.monotonic()   # the new learner hears samples (its reader matched) by now, at most 1 s ago
    resumed = int(w.num('learner', 'resumed_samples'))
    window = [s for s in w.samples if t_kill - checkpoint_period - 0.5 <= s[0] <= t_kill]
    fig['kills']['learner'] = {'pid': pid, 'seq_at_kill': seq_at_kill, 'resumed_samples': resumed,
                               'lost_at_crash': seq_at_kill - resumed,
                               'sent_in_checkpoint_window': len(window),
                               'down_s': round(t_back - t_kill, 2),
                               'sent_while_down': len([s for s in w.samples if t_kill < s[0] <= t_back]),
                               # up to the first sample it learned: a respawned reader is matched to the
                               # babbler's writer only after discovery (seconds under load); unheard, counted
                               'sent_until_heard': len([s for s in w.samples if t_kill < s[0] <= t_hears])}
    # 2. the babbler, once the resumed learner learns: the learner keeps its model
    applied_before = w.num('learner', 'samples_applied')
    restarts_before = w.num('learner', 'source_restarts', 0)
    source, last_seq = w.samples[-1][1], max(q for _, _, q in w.samples)
    pid, t_kill2 = _kill(proc, 'babbler')
    k = len(w.samples)
    # the learner (a reader the new babbler waits for) saw the source start again at seq 1; this
    # watch is not waited for, so it may miss the first samples of the new babbler's writer
    w.spin_until(lambda: w.num('learner', 'source_restarts', 0) > restarts_before
                 and any(q < last_seq for _, _, q in w.samples[k:]), 60, proc,
                 'samples of a new babbler (the learner seeing seq 1 again, this watch a lower seq)')
    applied = [float(kv['samples_applied']) for t, who, kv in w.history if who == 'learner' and t >= t_kill2]
    fig['kills']['babbler'] = {'pid': pid, 'learner_applied_before': applied_before,
                               'learner_applied_min_after': min(applied) if applied else None,
                               'source_restarts': int(w.num('learner', 'source_restarts', 0) - restarts_before),
                               'old_babbler_last_seq': last_seq,
                               'new_babbler_first_seq_seen': min(q for _, _, q in w.samples[k:]),  # late old ones too
                               'same_source': all(s == source for _, s, _ in w.samples[k:]),
                               'down_s': round(time.monotonic() - t_kill2, 2)}
    # 3. the arm: the babbler waits (says so), goes on when a new arm is up
    k = len(w.samples)
    pid, t_kill3 = _kill(proc, 'arm')
    said = lambda: [(round(t - t_kill3, 2), kv.get('state'), kv.get('waiting'), kv.get('arm_silences'))  # noqa: E731
                    for t, who, kv in w.history if who == 'babbler' and t >= t_kill3]
    try:
        w.spin_until(lambda: any('waiting for the arm' in (x[2] or '') for x in said()), 30, proc,
                     'the babbler saying it waits for the arm')
    except AssertionError as exc:
        raise AssertionError(f'{exc}; the babbler said since the kill (s, state, waiting, silences): {said()}')
    k = len(w.samples)
    w.spin_until(lambda: len(w.samples) > k + 5, 60, proc, 'samples after the arm came back')
    waited = [kv for t, who, kv in w.history if who == 'babbler' and t >= t_kill3 and kv.get('waiting')]
    fig['kills']['arm'] = {'pid': pid, 'babbler_waiting': waited[0]['waiting'] if waited else '',
                           'babbler_message': waited[0]['_message'] if waited else '',
                           'arm_silences': int(w.num('babbler', 'arm_silences', 0)),
                           'down_s': round(time.monotonic() - t_kill3, 2)}
    # the run completes
    end = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < end:
        w.graph.spin_for(0.1)
    fig['learner_final'] = dict(w.diag.get('learner', {}))
    fig['violations'] = w.witness.violations()
    fig['torques_checked'] = {'commands': len(w.witness.commands), 'requests': len(w.witness.requests)}
    return fig


def model_samples(path):
    """samples_applied stored in a model file."""
    from isl_ros.learners import load_learner
    return int(dict(load_learner(path).meta).get('samples_applied', 0))


__all__ = ['crash_run', 'node_pid', 'model_samples', 'KILL_ORDER', 'np']
