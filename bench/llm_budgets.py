"""Does each LLM Table 1 row hold from its documented budget up to 1.5x of it?  Live runs.

For each row, ``ros2 run isl_ros learn`` (arm, learner, babbler on one
executor, ``--in-process``) with the published parameters
(``isl_ros.defaults``: LLM with exact local fits, SST samples) at the
documented budget and at 1.5x it.  A row holds if both runs meet the paper's
training and testing errors over all targets, and so does every
learning-curve point of the 1.5x run from the budget on.  Writes
``bench/results/llm_budgets.{json,md}``.

    python bench/llm_budgets.py [--rows 2r_6x3 3r_17x11] [--out runs/llm_budgets]
    python bench/llm_budgets.py --collect runs/llm_budgets      # only read finished runs
"""
import argparse
import csv
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))

from isl_ros import defaults  # noqa: E402
from isl_ros.report import meets_paper  # noqa: E402
from isl_ros.results import write_result  # noqa: E402
from isl_ros.targets import TABLE1  # noqa: E402


def command(task, samples, out):
    d = defaults.for_task(task, 'llm')
    h = d['hyper']
    return (['-m', 'isl_ros.tools.learn', '--robot', TABLE1[task].robot, '--task', task, '--learner', 'llm',
             '--max-samples', str(samples), '--sst-samples', str(d['sst_samples']), '--in-process', '--quiet']
            + [a for k in ('radius', 'sigma', 'local_fit') for a in ('--param', f'learner.{k}:={h[k]}')]
            + ['--out', out])


def read_run(out):
    with open(os.path.join(out, 'metrics.json')) as f:
        m = json.load(f)
    with open(os.path.join(out, 'learning_curve.csv')) as f:
        curve = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    return m, curve


def row_result(task, root, run):
    budget = defaults.for_task(task, 'llm')['budget']
    t = TABLE1[task]
    res = {'task': task, 'budget': budget, 'paper_train_m': t.paper_train_m, 'paper_test_m': t.paper_test_m}
    for tag, n in (('at_budget', budget), ('at_1.5x', int(1.5 * budget))):
        out = os.path.join(root, f'{task}_{n}')
        cmd = command(task, n, out)
        if run:
            subprocess.run([sys.executable] + cmd, check=True, stdout=subprocess.DEVNULL)
        m, curve = read_run(out)
        res[tag] = {'samples': m['samples'], 'train_m': m['task_rmse_m'], 'test_m': m['test_task_rmse_m'],
                    'meets_paper': meets_paper(m), 'train_outcome': m['targets']['train'],
                    'test_outcome': m['targets']['test'], 'command': 'python ' + ' '.join(cmd)}
        if tag == 'at_1.5x':
            late = [p for p in curve if p['samples'] >= budget]
            res['worst_train_from_budget_m'] = max(p['task_rmse_train_m'] for p in late)
            res['worst_test_from_budget_m'] = max(p['task_rmse_test_m'] for p in late)
            res['curve_points_from_budget'] = len(late)
            res['curve_1.5x'] = [[p['samples'], p['task_rmse_train_m'], p['task_rmse_test_m']] for p in curve]
    res['holds'] = bool(res['at_budget']['meets_paper'] and res['at_1.5x']['meets_paper']
                        and res['worst_train_from_budget_m'] <= t.paper_train_m
                        and res['worst_test_from_budget_m'] <= t.paper_test_m)
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--rows', nargs='*', default=list(TABLE1))
    ap.add_argument('--out', default='runs/llm_budgets', help='run directories')
    ap.add_argument('--collect', metavar='DIR', help='read finished runs from DIR instead of running them')
    ap.add_argument('--result', default=os.path.join(HERE, 'results', 'llm_budgets'))
    ap.add_argument('--note', default='', help='appended to the result file\'s notes (e.g. how collected runs were made)')
    a = ap.parse_args(argv)
    root = a.collect or a.out
    rows = [row_result(task, root, run=not a.collect) for task in a.rows]
    lines = ['| row | budget | at budget: train / test [m] | at 1.5x: train / test [m] | worst from the budget on '
             '(1.5x run): train / test [m] | paper train / test [m] | holds |', '|---|---|---|---|---|---|---|']
    for r in rows:
        b, c = r['at_budget'], r['at_1.5x']
        lines.append(f"| {r['task']} | {r['budget']} | {b['train_m']:.2e} / {b['test_m']:.2e} | {c['train_m']:.2e} / "
                     f"{c['test_m']:.2e} | {r['worst_train_from_budget_m']:.2e} / {r['worst_test_from_budget_m']:.2e} | "
                     f"{r['paper_train_m']:.0e} / {r['paper_test_m']:.0e} | {'✓' if r['holds'] else '✗'} |")
    notes = ('Live runs (learn --in-process) with isl_ros.defaults; errors are task RMSEs over every target.  '
             '"holds": both runs meet the paper\'s two errors and so does every learning-curve point of the 1.5x '
             'run from the budget on.' + (f'  {a.note}' if a.note else ''))
    write_result(a.result, {'rows_holding': sum(r['holds'] for r in rows), 'rows': len(rows)}, rows,
                 title='LLM Table 1 rows at the documented budget and at 1.5x', notes=notes,
                 table='\n'.join(lines))
    print('\n'.join(lines))


if __name__ == '__main__':
    main()
