"""The task error before and after issue 11, on real runs: the same models, both measures.

Before: RMSE over the targets that are stable and *settled* within 20 s (a
target that hit a limit or still crept dropped out).  After
(``Evaluator.evaluate_targets``): RMSE over every target, each counted where
the arm ended, with a 60 s settle limit; counts of settled / joint limit /
timeout beside it.

Runs (plain loop, ``isl_ros.reference_loop``; same algorithm as the nodes):

* ``2r_6x3`` with the LLM (the paper's gradient step) after a short budget;
* the 3R and the 4R treated as arms nobody has modelled: Goal Babbling's goals
  are chosen from the configurations the arm settled at during its SST
  exploration (``goal_sets.choose_goals``, no ground truth), ``trig`` learns,
  and the model is judged on random open-loop-stable test targets (ground
  truth, evaluation only; what ``learn --urdf`` is judged on).

Writes ``bench/results/measures_before_after.{json,md}``.

    python bench/measures_before_after.py
"""
import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))

from isl_ros import reference_loop as plain_loop  # noqa: E402
from isl_ros.evaluation import Evaluator, random_stable_targets  # noqa: E402
from isl_ros.learners.llm import ONLINE_DEFAULTS  # noqa: E402
from isl_ros.results import write_result  # noqa: E402
from isl_ros.sim.arm_sim import ArmSim  # noqa: E402
from isl_ros.sim.robots import load_spec  # noqa: E402
from isl_ros.targets import TABLE1, task_targets  # noqa: E402


def old_measure(spec, predict, Q):
    """The measure before issue 11: stable AND settled targets only, 20 s settle limit."""
    ev = Evaluator(spec, settle_max_time=20.0)
    try:
        d, _, status = ev.task_errors(Q, predict(Q))
        ok = ev.stable_mask(Q) & np.array([s == 'settled' for s in status])
    finally:
        ev.close()
    return (float(np.sqrt(np.mean(d[ok] ** 2))) if ok.any() else float('nan')), int(ok.sum())


def judge(label, spec, model, sets, samples):
    ev = Evaluator(spec)
    rows = []
    try:
        for part, Q in sets:
            res = ev.evaluate_targets(model.predict, Q, part)
            s = res['summary']
            before, kept = old_measure(spec, model.predict, Q)
            rows.append({'run': label, 'set': part, 'samples': samples, 'targets': s['n_targets'],
                         'before_rmse_m': before, 'before_targets_counted': kept,
                         'after_rmse_m': s['task_rmse_m'], 'settled': s['settled'], 'joint_limit': s['joint_limit'],
                         'timeout': s['timeout'], 'creeping': [c['i'] for c in s['creeping']],
                         'after_max_m': s['task_max_m']})
            print(rows[-1], flush=True)
    finally:
        ev.close()
    return rows


def table1_llm(samples, seed):
    task = TABLE1['2r_6x3']
    spec = load_spec('2r')
    ts = task_targets(task, spec)
    hyper = dict(ONLINE_DEFAULTS, local_fit='gradient')        # the paper's Eq. 4 step
    sim = ArmSim(spec)
    model, S, _ = plain_loop.run(spec, sim, ts.train_q, learner='llm', hyper=hyper, max_samples=samples,
                                 sst_samples=200, seed=seed)
    sim.close()
    return judge(f'2r_6x3, llm (gradient), seed {seed}', spec, model, [('train', ts.train_q), ('test', ts.test_q)],
                 len(S))


def unmodelled(robot, samples, seed):
    from isl_ros.sim.ground_truth import GroundTruth
    spec = load_spec(robot)
    sim = ArmSim(spec)
    model, S, st = plain_loop.run(spec, sim, None, learner='trig', max_samples=samples, sst_samples=200, seed=seed)
    sim.close()
    gt = GroundTruth(spec)                                      # evaluation only: the test targets
    _, ts = random_stable_targets(spec, gt, seed=seed)
    gt.close()
    return judge(f'{robot}, trig, goals from its SST exploration ({len(st["goals"])}), seed {seed}', spec, model,
                 [('random stable targets', np.vstack([ts.train_q, ts.test_q]))], len(S))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--llm-samples', type=int, default=3000)
    ap.add_argument('--trig-samples', type=int, default=300)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--out', default=os.path.join(HERE, 'results', 'measures_before_after'))
    a = ap.parse_args(argv)
    rows = table1_llm(a.llm_samples, a.seed)
    for robot in ('3r', '4r'):
        rows += unmodelled(robot, a.trig_samples, a.seed)
    lines = ['| run | set | samples | targets | before: RMSE over settled [m] (targets counted) | after: RMSE over '
             'all [m] | settled / joint limit / timeout | still creeping at 60 s |', '|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(f"| {r['run']} | {r['set']} | {r['samples']} | {r['targets']} | {r['before_rmse_m']:.2e} "
                     f"({r['before_targets_counted']}) | {r['after_rmse_m']:.2e} | {r['settled']} / "
                     f"{r['joint_limit']} / {r['timeout']} | {', '.join(map(str, r['creeping'])) or '-'} |")
    notes = ('Before: RMSE over the targets that are stable and settled within 20 s.  After: RMSE over every '
             'target, each counted where the arm ended (at a limit, or where it was after 60 s).')
    write_result(a.out, {'llm_samples': a.llm_samples, 'trig_samples': a.trig_samples, 'seed': a.seed}, rows,
                 title='Task error before and after issue 11', notes=notes, table='\n'.join(lines))
    print('\n'.join(lines))


if __name__ == '__main__':
    main()
