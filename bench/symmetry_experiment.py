"""EXPERIMENTS sections 2.1-2.4 in one command, with a committed result file.

Runs ``isl_ros.tools.symmetry_experiment`` (discovery by Alg. 3 and by
feedback, the 2R / 3R reduction tables, the paper's DS row; outputs and
figures into ``--out``) and writes its figures to ``bench/results/symmetry.json``
and ``.md`` via :func:`isl_ros.results.write_result`: the discovery statistics
and relations, the feedback-discovery statistics, the 2R reduction rows, the
DS-row figures per run and the whole markdown table (which also holds the 3R
reduction rows).

    python bench/symmetry_experiment.py [--samples 3000] [--seed 0] [--quick]
"""
import argparse
import json
import os
import time

from isl_ros.results import write_result
from isl_ros.tools import symmetry_experiment

DROP_DS = ('q', 'x_target', 'stable', 'stiffness')     # per-target arrays the page does not quote


def _discovery_row(d):
    keep = ('robot', 'friction', 'via_scale', 'n_points', 'closure', 'analytic', 'reason')
    row = {k: d.get(k) for k in keep}
    row.update({f'stats_{k}': v for k, v in d.get('stats', {}).items()})
    row['matched_analytic'] = len(d.get('matched_analytic') or [])
    row['relations'] = [{k: r.get(k) for k in ('upsilon', 'A', 'd', 'exact')} for r in d.get('relations', [])]
    return row


def _feedback_row(robot, d):
    row = {'robot': robot, **{k: d.get(k) for k in ('n_targets', 'n_points', 'closure', 'analytic',
                                                      'analytic_in_range')}}
    row.update({f'stats_{k}': v for k, v in d.get('stats', {}).items()})
    row['matched_analytic'] = len(d.get('matched_analytic') or [])
    row['exact'] = [{k: r.get(k) for k in ('upsilon', 'A', 'd')} for r in d.get('exact', [])]
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--out', default='runs/symmetry')
    ap.add_argument('--samples', type=int, default=3000)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--quick', action='store_true')
    ap.add_argument('--result', default='bench/results/symmetry')
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    sub = ['--out', a.out, '--samples', str(a.samples), '--seed', str(a.seed)] + (['--quick'] if a.quick else [])
    symmetry_experiment.main(sub)
    wall = time.perf_counter() - t0
    with open(os.path.join(a.out, 'results.json')) as f:
        res = json.load(f)
    with open(os.path.join(a.out, 'table.md')) as f:
        text = f.read()
    ds_rows = {label: {part: ({k: v for k, v in val.items() if k not in DROP_DS} if isinstance(val, dict) else val)
                       for part, val in row.items()}
               for label, row in res.get('ds_row', {}).items()}
    metrics = {'samples': a.samples, 'seed': a.seed, 'quick': a.quick, 'wall_s': round(wall, 1),
               'discovery': [_discovery_row(d) for d in res.get('discovery', [])],
               'feedback_discovery': [_feedback_row(k, v) for k, v in res.get('feedback_discovery', {}).items()],
               'ds_row_llm': ds_rows}
    write_result(a.result, metrics, res.get('reduction', []),
                 title='Symmetry experiments (EXPERIMENTS sections 2.1-2.4)',
                 notes=f'Figures and the full results.json in `{a.out}/` (not committed).', table=text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
