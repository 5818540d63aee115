"""Reliability figures (issue 15): fuzzing, crashes survived, samples lost per crash, shutdown times.

    python bench/reliability.py                    # ~5-10 min on 2 shared cores (loaded)
    python bench/reliability.py --examples 300 --burst 2000

Writes ``bench/results/reliability.json`` (everything measured) and ``reliability.md`` (the tables, in
BENCHMARKS.md through ``bench/run_all.py``).  Four parts, each the code the tests run, with more cases:

* fuzz campaign: every node's rig of ``tests/support/fuzz_rigs.py`` (hypothesis, every subscription,
  each (topic, kind) pair its own search, then a burst): messages sent, rejected, accepted, crashes
  (exceptions out of a callback; goal 0) and wall time per node;
* crashes: a whole ``learn`` run (2R, trig, nodes as processes) whose learner, babbler and arm are
  SIGKILLed in turn (``tests/support/crashes.py``): crashes survived (respawns), how long each node was
  gone, samples lost by the learner (at the crash: learned after the last checkpoint; and in all,
  with those sent while no learner ran), the torques checked;
* model files: writers SIGKILLed mid-save, then loaded (``tests/support/shutdown.py``);
* shutdown: every node's time from SIGINT / SIGTERM to exit, each in its own process and all in one.
"""
import argparse
import json
import os
import pathlib
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [ROOT, os.path.join(ROOT, 'tests')]
RESULTS = os.path.join(HERE, 'results')

PARTS = 'fuzz,crash,saves,shutdown'
RIGS = ('LearnerRig', 'ArmRig', 'CompensatorRig', 'BabblerRig', 'DiscoveryRig', 'RecorderRig', 'ReplayRig')
BURSTS = {'LearnerRig': 1, 'ArmRig': 1, 'CompensatorRig': 1}      # rigs with a burst (x --burst messages)


def fuzz_campaign(examples, burst, tmp):
    from conftest import RosGraph, fresh_domain_id
    from support import fuzz, fuzz_rigs
    out = []
    for name in RIGS:
        graph = RosGraph(fresh_domain_id())
        try:
            os.makedirs(os.path.join(tmp, name), exist_ok=True)
            rig = getattr(fuzz_rigs, name)(graph, pathlib.Path(tmp) / name)
            t0 = time.monotonic()
            try:
                f = fuzz.run(rig, examples, burst * BURSTS.get(name, 0))
            except AssertionError as exc:        # a crash (goal 0) or a failed check is a figure, not the end
                f = rig.fig.as_dict()
                f['failed'] = f'{type(exc).__name__}: {exc}'[:2000]
            f['wall_s'] = round(time.monotonic() - t0, 2)
            f = {k: v for k, v in f.items() if k not in ('by_kind',)}
            print(f"[reliability] fuzz {f['node']}: {f['sent']} sent, {f['rejected']} rejected, "
                  f"{f['crashes']} crashes, {f['wall_s']} s", flush=True)
            out.append(f)
        finally:
            graph.close()
    return out


def _git_rev():
    """The short revision of the tree that runs (results.git_state), marked when it has uncommitted changes."""
    from isl_ros.results import git_state
    st = git_state(ROOT)
    if st['revision'] is None:
        return 'unknown'
    return st['revision'][:7] + (' (with uncommitted changes)' if st['dirty'] else '')


def crash_figures(tmp):
    from conftest import fresh_domain_id
    from support import crashes
    try:
        f = crashes.crash_run(os.path.join(tmp, 'crash_run'), fresh_domain_id())   # as the test runs it
    except AssertionError as exc:              # a failed crash run is a result too (shown as such)
        print(f'[reliability] crash run FAILED: {exc}', flush=True)
        return {'error': str(exc)}
    f.pop('output_tail', None)
    f['measured'] = {'utc': time.strftime('%Y-%m-%d %H:%M', time.gmtime()), 'git': _git_rev(),
                     'load_average_1min_at_end': round(os.getloadavg()[0], 2)}
    print(f"[reliability] crash run: exit {f['exit_code']}, respawns {f.get('metrics', {}).get('respawns')}",
          flush=True)
    return f


def shutdown_figures(tmp):
    from conftest import fresh_domain_id
    from support import shutdown
    times = shutdown.shutdown_times(os.path.join(tmp, 'shutdown'), [fresh_domain_id() for _ in range(4)])
    out = {case: {n: {'seconds': None if t is None else round(t, 3), 'exit_code': code}
                  for n, (t, code) in nodes.items()} for case, nodes in times.items()}
    print('[reliability] shutdown measured', flush=True)
    return out


def save_figures(tmp, rounds):
    from support import shutdown
    os.makedirs(os.path.join(tmp, 'safe'), exist_ok=True)
    os.makedirs(os.path.join(tmp, 'naive'), exist_ok=True)
    return {'atomic': shutdown.kill_during_saves(os.path.join(tmp, 'safe'), rounds=rounds),
            'naive': shutdown.kill_during_saves(os.path.join(tmp, 'naive'), rounds=rounds, naive=True)}


def markdown(res):
    from bench_learning import machine
    a = res['args']
    lines = ['# Reliability: fuzzing, crashes, restarts, shutdown', '',
             f"Machine: {machine()}.  Command: `python bench/reliability.py --examples {a['examples']} "
             f"--burst {a['burst']}` ({res['wall_s']:.0f} s in all).  Raw results: "
             '`bench/results/reliability.json`.  The tests run the same code with fewer cases '
             '(`tests/test_fuzz.py`, `tests/test_crashes.py`, `tests/test_arm_restarts.py`, '
             '`tests/test_reliability.py`).', '',
             '## Fuzzing every subscription (hypothesis; goal: 0 crashes)', '',
             'Well-typed messages that break their contract (wrong sizes, empty, NaN/±inf, 1e300 and values '
             'beyond each field\'s bound, duplicate/out-of-order seqs, bad ids, unknown schema labels, joint names '
             'missing/repeated/reordered, stamps from the future or the past, bad model files) and good ones, '
             'then a burst.  Each bad one must be rejected and counted once; afterwards the node must be alive, '
             'have kept its last good state and let nothing bad into a command or a model.', '',
             '| node | hypothesis cases | burst | messages sent | rejected | accepted | crashes | wall time [s] |',
             '|---|---|---|---|---|---|---|---|']
    for f in res['fuzz']:
        lines.append(f"| {f['node']} | {f['sent']} | {f['burst']} | {f['sent'] + f['burst']} | {f['rejected']} | "
                     f"{f['accepted']} | {f['crashes']} | {f['wall_s']} |"
                     + (f" FAILED: {f['failed'][:200]} |" if f.get('failed') else ''))
    tot = {k: sum(f[k] for f in res['fuzz']) for k in ('sent', 'rejected', 'accepted', 'crashes', 'burst')}
    lines += [f"| **all** | {tot['sent']} | {tot['burst']} | {tot['sent'] + tot['burst']} | {tot['rejected']} | "
              f"{tot['accepted']} | {tot['crashes']} | |", '',
              '"rejected" and "accepted" count every message the node handled, the burst\'s included; a burst on a '
              'KEEP_LAST topic (joint states, commands) keeps only the newest, so some of its messages never reach '
              'the node.  Crashes are exceptions out of a callback (in a process: the node would have died).', '']
    c = res['crash']
    if 'error' in c:
        lines += ['## Crashes survived in a whole learn run', '', f"The crash run FAILED: {c['error']}", '']
    else:
        lines += crash_lines(c)
    return lines_rest(res, lines)


def crash_lines(c):
    m = c.get('metrics', {})
    k = c['kills']
    return ['## Crashes survived in a whole learn run', '',
              f"`learn --robot 2r --learner trig --max-samples {c['budget']} --interface {c['interface']}` with its "
              f"nodes as processes and `learner.checkpoint_period:={c['checkpoint_period_s']:g}`; the learner, "
              'the babbler and the arm SIGKILLed in turn (`tests/support/crashes.py`).  learn respawned each '
              f"(launch's respawn, {c['respawn_delay_s']:g} s delay).", '',
              f"Run completed: exit code {c['exit_code']}, {m.get('samples')} samples, respawns {m.get('respawns')}, "
              f"{c['wall_s']} s.  Torques checked by the witness: {c['torques_checked']}, "
              f"violations: {len(c['violations'])}.", '',
              '| node killed | gone for [s] | what happened |', '|---|---|---|',
              f"| learner | {k['learner']['down_s']} | resumed {k['learner']['resumed_samples']} samples from its "
              f"checkpoint; lost at the crash {k['learner']['lost_at_crash']} (learned after the checkpoint; bound: "
              f"{k['learner']['sent_in_checkpoint_window']} sent in the {c['checkpoint_period_s']:g} s checkpoint "
              f"interval before it); lost in all {m.get('samples_lost')} (with those sent until the new learner "
              f"heard the babbler again: at most {k['learner']['sent_until_heard']}) |",
              f"| babbler | {k['babbler']['down_s']} | the learner kept its model (samples applied "
              f"{k['babbler']['learner_applied_before']:.0f} before, at least "
              f"{k['babbler']['learner_applied_min_after']:.0f} after); the learner saw the source start again "
              f"at seq 1 ({k['babbler']['source_restarts']} restart) |",
              f"| arm | {k['arm']['down_s']} | the babbler waited: \"{k['arm']['babbler_message']}\"; went on with the "
              f"new arm (its sim time from 0) |", '',
              *([f"Measured {c['measured']['utc']} UTC at revision {c['measured']['git']}, load average "
                 f"{c['measured']['load_average_1min_at_end']} at the end (other jobs shared the 2 cores).", '']
                if 'measured' in c else []),
              'Samples lost per learner crash = the samples learned after the last checkpoint (at most one '
              'checkpoint interval of them) plus those the babbler sent until the new learner\'s reader was '
              'matched (the babbler does not wait for a learner that died).  The learner shows them in its diagnostics (`samples_lost`, '
              '`resumed_samples`) and metrics.json (`run.learner_status`).', '']


def lines_rest(res, lines):
    for part in ('saves', 'shutdown'):
        if 'error' in res.get(part, {'error': 'not run'}):
            lines += [f'## {part}: FAILED', '', str(res.get(part, {}).get('error', 'not run')), '']
    if 'error' in res.get('saves', {'error': 1}):
        res = dict(res, saves={})
    if 'error' in res.get('shutdown', {'error': 1}):
        res = dict(res, shutdown={})
    s = res['saves']
    lines += ['## Model files: writers SIGKILLed mid-save', '',
              '| writer | rounds | loads ok | broken files | kills that landed mid-save (temporaries left) |',
              '|---|---|---|---|---|']
    for name, v in s.items():
        lines.append(f"| {name} ({v['writer']}) | {v['rounds']} | {v['loads_ok']} | {len(v['load_errors'])} | "
                     f"{v['temporaries_left']} |")
    lines += ['', '## Shutdown: seconds from the signal to exit (goal < 2 s)', '']
    cases = list(res['shutdown'])
    nodes = sorted({n for v in res['shutdown'].values() for n in v})
    lines += ['| node | ' + ' | '.join(cases) + ' |', '|---|' + '---|' * len(cases)]
    for n in nodes:
        cells = []
        for case in cases:
            v = res['shutdown'][case].get(n)
            cells.append('' if v is None else ('alive after 10 s' if v['seconds'] is None else
                                               f"{v['seconds']:.2f}" + ('' if v['exit_code'] == 0 else
                                                                         f" (exit {v['exit_code']})")))
        lines.append(f'| {n} | ' + ' | '.join(cells) + ' |')
    lines += ['', '## Found and left as found', '',
              "* symmetry_discovery's Alg. 3 torque profiles (cubic splines through random via torques) overshoot "
              "beyond the arm's torque limits on `arm/step_request` (up to ~100 Nm against the 2R's 30 Nm in "
              '`tests/test_arm_restarts.py`); the simulated arm clamps them and says so.  They are requests to '
              'the simulator, not effort commands (those all pass the one safety gate).', '']
    return '\n'.join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--examples', type=int, default=300, help='hypothesis examples per node (default 300)')
    ap.add_argument('--burst', type=int, default=2000, help='messages in the burst of learner, arm, compensator')
    ap.add_argument('--save-rounds', type=int, default=10)
    ap.add_argument('--out', default=RESULTS)
    ap.add_argument('--markdown', action='store_true', help='only write reliability.md again from reliability.json')
    ap.add_argument('--parts', default=PARTS, help=f'comma-separated parts to (re)run (default {PARTS}); the '
                    "others' figures are kept from reliability.json")
    args = ap.parse_args(argv)
    if args.markdown:
        with open(os.path.join(args.out, 'reliability.json')) as f:
            res = json.load(f)
        with open(os.path.join(args.out, 'reliability.md'), 'w') as f:
            f.write(markdown(res))
        return
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    t0 = time.monotonic()
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, 'reliability.json')
    res = {}
    if args.parts != PARTS and os.path.exists(path):       # re-run some parts, keep the others' figures
        with open(path) as f:
            res = json.load(f)
    res['args'] = vars(args)
    parts = {'fuzz': lambda tmp: fuzz_campaign(args.examples, args.burst, tmp), 'crash': crash_figures,
             'saves': lambda tmp: save_figures(tmp, args.save_rounds), 'shutdown': shutdown_figures}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.parts.split(','):
            try:
                res[name] = parts[name](tmp)
            except AssertionError as exc:            # a part that fails is reported, the others still run
                print(f'[reliability] {name} FAILED: {exc}', flush=True)
                res[name] = {'error': str(exc)}
            res['wall_s'] = res.get('wall_s_before', 0.0) + time.monotonic() - t0
            with open(path, 'w') as f:                # after every part: nothing measured is lost
                json.dump(res, f, indent=1, default=str)
    with open(os.path.join(args.out, 'reliability.md'), 'w') as f:
        f.write(markdown(res))
    print(f"wrote {args.out}/reliability.json and reliability.md ({res['wall_s']:.0f} s)")


if __name__ == '__main__':
    main()
