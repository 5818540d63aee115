"""Choosing how the learners forget: a payload change in the plain loop (no ROS), variant by variant.

The reference loop (``isl_ros.reference_loop``: the babbler's steps, the learner and ArmSim called
directly) learns a Table 1 row with the trig learner for its documented budget, then the arm picks
up ``--kg`` and babbling goes on.  After the change the learning curve (task RMSE over all training
and all testing targets, judged with the payload: ``Evaluator``) is taken every ``--step`` samples;
``samples_to_recover`` is the first point at or under both of the row's paper figures.  Variants:

* ``none``: no forgetting, no detection (lambda = 1);
* ``lambda=X``: constant exponential forgetting with the information floor (``forgetting_floor``);
* ``detect floor=F``: change detection (the defaults: threshold 0.01 Nm, 10 sigmas, 3 samples) with
  a reset to the floor F; ``detect, sst_margin 0``: the same with the babbler's SST estimate frozen.

Also the cost of forgetting without a change (the error just before it) and the detector's false
alarms over long normal runs (``--false-alarms``: trig on the 2R/3R/4R, the LLM on 2r_6x3 and
3r_17x11 at their budgets).

    python bench/payload_forgetting.py                  # about 25 minutes
    python bench/payload_forgetting.py --tasks 3r_17x11 --seeds 0 --variants none detect --out /tmp/pf

Writes ``payload_forgetting.json``/``.md`` (isl_ros.results) and ``payload_forgetting.png`` to ``--out``.
"""
import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

from isl_ros import defaults, reference_loop  # noqa: E402
from isl_ros.evaluation import Evaluator  # noqa: E402
from isl_ros.learners import change  # noqa: E402
from isl_ros.results import write_result  # noqa: E402
from isl_ros.sim.arm_sim import ArmSim  # noqa: E402
from isl_ros.sim.robots import load_spec  # noqa: E402
from isl_ros.targets import TABLE1, task_targets  # noqa: E402
from isl_ros.tools.payload_change import SST_MARGIN  # noqa: E402

VARIANTS = {
    'none': ({}, SST_MARGIN),
    'lambda=0.98': ({'forgetting': 0.98}, SST_MARGIN),
    'lambda=0.95': ({'forgetting': 0.95}, SST_MARGIN),
    'lambda=0.9': ({'forgetting': 0.9}, SST_MARGIN),
    'detect floor=1e-6': ({'change_detection': True, 'forgetting_floor': 1e-6}, SST_MARGIN),
    'detect': ({'change_detection': True}, SST_MARGIN),                       # the default floor
    'detect floor=1e-12': ({'change_detection': True, 'forgetting_floor': 1e-12}, SST_MARGIN),
    'detect, sst_margin 0': ({'change_detection': True}, 0.0),
}
FALSE_ALARM_RUNS = (('2r_6x3', 'trig', 3000), ('3r_17x11', 'trig', 3000), ('4r_16x16x2.5', 'trig', 3000),
                    ('2r_6x3', 'llm', 15000), ('3r_17x11', 'llm', 20000))


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--tasks', nargs='+', default=['2r_6x3', '2r_15x12', '3r_17x11'])
    ap.add_argument('--variants', nargs='+', default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument('--seeds', nargs='+', type=int, default=[0, 1, 2])
    ap.add_argument('--kg', type=float, default=0.5)
    ap.add_argument('--after', type=int, default=300, help='samples learned after the change (default 300)')
    ap.add_argument('--step', type=int, default=5, help='samples between curve points after the change')
    ap.add_argument('--false-alarms', action='store_true', help='also the long normal runs (about 10 minutes more)')
    ap.add_argument('--out', default=os.path.join(HERE, 'results'))
    return ap.parse_args(argv)


def one_run(task_name, variant, seed, args):
    """Learn the row's budget, pick up the payload, learn ``--after`` more; the curve after the change."""
    task = TABLE1[task_name]
    spec = load_spec(task.robot)
    targets = task_targets(task, spec)
    Q = np.vstack([targets.train_q, targets.test_q])
    k = len(targets.train_q)
    hyper, margin = VARIANTS[variant]
    budget = defaults.for_task(task_name, 'trig')['budget']
    sim = ArmSim(spec)
    ev0, ev = Evaluator(spec), Evaluator(spec, payload=args.kg)
    rec = {'curve': [], 'before': None}

    def cb(model, n):
        if n == budget:
            rec['before'] = ev0.curve_point(Q, model.predict(Q), k)
            rec['alarms_before'] = getattr(model, 'changes_detected', 0)
            sim.set_payload(args.kg)
        if n >= budget and (n - budget) % args.step == 0:
            rec['curve'].append([n - budget, *ev.curve_point(Q, model.predict(Q), k)])
    t0 = time.perf_counter()
    model, _, _ = reference_loop.run(spec, sim, targets.train_q, learner='trig', hyper=hyper,
                                     max_samples=budget + args.after, sst_samples=defaults.sst_samples(task.robot, 'trig'),
                                     seed=seed, callback=cb, every=1, sst_margin=margin)
    for e in (ev0, ev):
        e.close()
    sim.close()
    first = next((c[0] for c in rec['curve'] if c[1] <= task.paper_train_m and c[2] <= task.paper_test_m), None)
    return {'task': task_name, 'variant': variant, 'seed': seed, 'budget': budget,
            'before_train_m': rec['before'][0], 'before_test_m': rec['before'][1],
            'right_after_train_m': rec['curve'][0][1], 'samples_to_recover': first,
            'final_train_m': rec['curve'][-1][1], 'final_test_m': rec['curve'][-1][2],
            'alarms_before_change': rec['alarms_before'], 'changes_detected': getattr(model, 'changes_detected', 0),
            'wall_s': time.perf_counter() - t0, 'curve': rec['curve']}


def false_alarm_run(task_name, learner, samples, seed=0):
    """Normal learning (no change) with change detection on: how often does it fire?"""
    task = TABLE1[task_name]
    spec = load_spec(task.robot)
    targets = task_targets(task, spec)
    hyper = {**(defaults.llm_hyper(task.robot) if learner == 'llm' else {}), 'change_detection': True}
    sim = ArmSim(spec)
    t0 = time.perf_counter()
    model, _, _ = reference_loop.run(spec, sim, targets.train_q, learner=learner, hyper=hyper, max_samples=samples,
                                     sst_samples=defaults.sst_samples(task.robot, learner), seed=seed)
    sim.close()
    d = model.detector_
    return {'task': task_name, 'learner': learner, 'samples': samples, 'seed': seed,
            'changes_detected': d.changes, 'noise_level_nm': d.noise, 'wall_s': time.perf_counter() - t0}


def summarise(rows):
    out = {}
    for key in sorted({(r['task'], r['variant']) for r in rows}):
        rs = [r for r in rows if (r['task'], r['variant']) == key]
        rec = [r['samples_to_recover'] for r in rs]
        out[f'{key[0]} {key[1]}'] = {
            'seeds': len(rs), 'recovered': sum(v is not None for v in rec),
            'samples_to_recover': rec, 'samples_to_recover_max': max((v for v in rec if v is not None), default=None),
            'before_train_max_m': max(r['before_train_m'] for r in rs),
            'final_train_max_m': max(r['final_train_m'] for r in rs),
            'false_alarms': sum(r['alarms_before_change'] for r in rs)}
    return out


def table(summary, args):
    lines = [f'| task | variant | recovered (of seeds) | samples to recover, per seed (resolution {args.step}) | '
             'error before the change, worst seed [m] | error after the last sample, worst seed [m] | '
             'detections before the change |', '|---|---|---|---|---|---|---|']
    for key, s in summary.items():
        task, variant = key.split(' ', 1)
        rec = ', '.join('not reached' if v is None else str(v) for v in s['samples_to_recover'])
        lines.append(f"| {task} | {variant} | {s['recovered']}/{s['seeds']} | {rec} | {s['before_train_max_m']:.2e} | "
                     f"{s['final_train_max_m']:.2e} | {s['false_alarms']} |")
    return '\n'.join(lines)


def plot(rows, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    tasks = sorted({r['task'] for r in rows})
    fig, axes = plt.subplots(1, len(tasks), figsize=(5 * len(tasks), 4), squeeze=False)
    for ax, t in zip(axes[0], tasks):
        for i, v in enumerate(VARIANTS):
            rs = [r for r in rows if r['task'] == t and r['variant'] == v and r['seed'] == min(x['seed'] for x in rows)]
            for r in rs:
                c = np.array(r['curve'])
                ax.semilogy(c[:, 0], c[:, 1], color=f'C{i}', lw=1, label=v)
        ax.axhline(TABLE1[t].paper_train_m, color='k', ls='--', lw=0.7, label='paper (training)')
        ax.set(title=f'{t}: training error after the change (seed 0)', xlabel='learning samples after the change',
               ylabel='task RMSE, all training targets [m]')
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    args = parse_args(argv)
    t0 = time.monotonic()
    rows = []
    for task in args.tasks:
        for variant in args.variants:
            for seed in args.seeds:
                r = one_run(task, variant, seed, args)
                rows.append(r)
                print(f"[bench] {task:10s} {variant:22s} seed {seed}: recover {r['samples_to_recover']}, before "
                      f"{r['before_train_m']:.2e} m, final {r['final_train_m']:.2e} m ({r['wall_s']:.0f} s)", flush=True)
    summary = summarise(rows)
    alarms = []
    if args.false_alarms:
        for task, learner, samples in FALSE_ALARM_RUNS:
            alarms.append(false_alarm_run(task, learner, samples))
            print(f'[bench] false alarms {alarms[-1]}', flush=True)
    metrics = {'kg': args.kg, 'after': args.after, 'step': args.step,
               'detector_defaults': {'threshold_nm': change.DEFAULT_THRESHOLD, 'sigmas': change.DEFAULT_SIGMAS,
                                     'confirm': change.DEFAULT_CONFIRM, 'floor': change.DEFAULT_FLOOR},
               'sst_margin': SST_MARGIN, 'summary': summary, 'false_alarm_runs': alarms,
               'wall_s': time.monotonic() - t0}
    fa = ''
    if alarms:
        fa = '\n\n| normal run (no change) | learner | samples | detections | noise level of r [Nm] |\n|---|---|---|---|---|\n' + \
            '\n'.join(f"| {a['task']} | {a['learner']} | {a['samples']} | {a['changes_detected']} | "
                      f"{a['noise_level_nm']:.2g} |" for a in alarms)
    out = os.path.join(args.out, 'payload_forgetting')
    write_result(out, metrics, rows=[{k: v for k, v in r.items() if k != 'curve'} for r in rows],
                 title='Forgetting: a payload change in the plain loop', table=table(summary, args) + fa,
                 notes=(f'trig learner, {args.kg:g} kg picked up after the row\'s budget, {args.after} samples after it; '
                        'task RMSE over all targets judged with the payload.  Plot: payload_forgetting.png.'))
    import json
    with open(out + '_curves.json', 'w') as fh:
        json.dump([{'task': r['task'], 'variant': r['variant'], 'seed': r['seed'],
                    'curve': [[c[0]] + [float(f'{x:.4g}') for x in c[1:]] for c in r['curve']]} for r in rows],
                  fh, separators=(',', ':'))
    plot(rows, out + '.png')
    print(f'[bench] wrote {out}.{{json,md,png}} in {time.monotonic() - t0:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
