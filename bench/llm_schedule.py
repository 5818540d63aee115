"""Does the LLM's late error settle?  Learning curves of the plain reference loop, all targets counted.

Runs ``isl_ros.reference_loop`` (the live graph's algorithm without ROS) on a
Table 1 row with the LLM and records, every ``--every`` samples, the training
and testing task RMSE over every target (``Evaluator.curve_point``).  A
result "holds" over a range of budgets if every curve point in it meets the
paper's two errors.  Hyper-parameters default to the row's published ones
(``isl_ros.defaults``); ``--hyper KEY=VALUE`` overrides one.  Writes
``bench/results/llm_schedule_<row>_<label>.{json,md}``.

    python bench/llm_schedule.py --task 2r_6x3 [--samples 90000] [--every 3000] [--seeds 0 1 2]
    python bench/llm_schedule.py --task 2r_6x3 --hyper rate_decay=0 --label constant_rate
"""
import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))

from isl_ros import defaults, reference_loop as plain_loop  # noqa: E402
from isl_ros.evaluation import Evaluator  # noqa: E402
from isl_ros.reduction import samples_to_reach  # noqa: E402
from isl_ros.results import write_result  # noqa: E402
from isl_ros.sim.arm_sim import ArmSim  # noqa: E402
from isl_ros.sim.robots import load_spec  # noqa: E402
from isl_ros.targets import TABLE1, task_targets  # noqa: E402


def _value(text):
    import yaml
    return yaml.safe_load(text)


def curve(task, hyper, samples, every, seed, sst_samples, log=print):
    """One plain-loop run; [(samples, train RMSE, test RMSE, torque RMSE on targets, wall)] and the final model."""
    spec = load_spec(task.robot)
    ev = Evaluator(spec)
    ts = task_targets(task, spec)
    Q = np.vstack([ts.train_q, ts.test_q])
    k = len(ts.train_q)
    points, t0 = [], time.perf_counter()

    def on(model, n):
        tr, te, tq = ev.curve_point(Q, model.predict(Q), k)
        points.append([n, tr, te, tq, time.perf_counter() - t0])
        log(f'[{task.name} s{seed}] {n:7d}: train {tr:.2e} m, test {te:.2e} m, torque {tq:.2e} Nm '
            f'({points[-1][4]:.0f} s)')
    sim = ArmSim(spec)
    model, S, st = plain_loop.run(spec, sim, ts.train_q, learner='llm', hyper=hyper, max_samples=samples,
                                  sst_samples=sst_samples, seed=seed, callback=on, every=every)
    sim.close()
    ev.close()
    return points, model, st


def holds_from(points, task):
    """Samples from which every later point meets both of the paper's errors (None: not at the end)."""
    P = np.asarray(points, dtype=float)
    return samples_to_reach(P[:, 0], P[:, 1:3], [task.paper_train_m, task.paper_test_m])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--task', default='2r_6x3', choices=list(TABLE1))
    ap.add_argument('--samples', type=int, default=0, help='0 = 1.5 x the published budget (isl_ros.defaults)')
    ap.add_argument('--every', type=int, default=0, help='0 = samples / 30')
    ap.add_argument('--seeds', type=int, nargs='*', default=[0])
    ap.add_argument('--hyper', action='append', default=[], metavar='KEY=VALUE')
    ap.add_argument('--label', default='defaults')
    ap.add_argument('--out', default=os.path.join(HERE, 'results'))
    a = ap.parse_args(argv)
    task = TABLE1[a.task]
    d = defaults.for_task(a.task, 'llm')
    hyper = dict(d['hyper'])
    for kv in a.hyper:
        key, _, v = kv.partition('=')
        hyper[key] = _value(v)
    budget = d['budget']
    samples = a.samples or int(1.5 * budget)
    every = a.every or max(1, samples // 30)
    rows, curves = [], {}
    for seed in a.seeds:
        points, model, st = curve(task, hyper, samples, every, seed, d['sst_samples'])
        curves[seed] = points
        P = np.asarray(points)
        window = P[P[:, 0] >= budget]
        rows.append({'seed': seed, 'final_train_m': P[-1, 1], 'final_test_m': P[-1, 2],
                     'holds_from': holds_from(points, task),
                     'worst_train_from_budget_m': float(window[:, 1].max()) if len(window) else None,
                     'worst_test_from_budget_m': float(window[:, 2].max()) if len(window) else None,
                     'prototypes': int(model.n_prototypes), 'wall_s': st['wall_s'],
                     'joint_limit': st['joint_limit'], 'timeouts': st.get('timeouts', 0)})
        print(rows[-1], flush=True)
    ok = [r['holds_from'] is not None and r['holds_from'] <= budget for r in rows]
    metrics = {'task': a.task, 'robot': task.robot, 'hyper': hyper, 'sst_samples': d['sst_samples'],
               'budget': budget, 'samples': samples, 'every': every, 'seeds': a.seeds,
               'paper': {'train_m': task.paper_train_m, 'test_m': task.paper_test_m},
               'seeds_holding_from_budget': int(sum(ok)),
               'curves': {str(s): c for s, c in curves.items()}}
    notes = (f'Plain loop (no ROS), LLM, {a.task}: learning curve every {every} samples to {samples}; task RMSE '
             f'over all {task.n_targets} training and the testing targets.  holds_from: first curve point from '
             f'which every later one meets the paper\'s training and testing errors.  worst_*_from_budget: the '
             f'largest error from the published budget ({budget}) on.')
    write_result(os.path.join(a.out, f'llm_schedule_{a.task}_{a.label}'), metrics, rows,
                 title=f'LLM late error, {a.task}, {a.label}', notes=notes)


if __name__ == '__main__':
    main()
