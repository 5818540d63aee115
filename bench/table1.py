"""Reproduce the paper's Table 1 through the live nodes.

Each row runs ``ros2 run isl_ros learn`` (arm + learner + babbler exchanging
real messages; ``--in-process`` puts them on one executor) and reads its
``metrics.json``.  Writes ``runs/table1/<learner>/table1.md`` and prints it.

    python bench/table1.py                       # LLM, all six rows
    python bench/table1.py --learner trig        # the exact trig learner
    python bench/table1.py --rows 2r_6x3 --samples 2r_6x3=20000
"""
import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))

from isl_ros import defaults  # noqa: E402
from isl_ros.report import meets_paper  # noqa: E402
from isl_ros.targets import TABLE1  # noqa: E402

# Budgets, SST samples and the LLM's parameters per row: the one table isl_ros.defaults.
# The learner parameters are also passed explicitly, so each command below is the exact run.
LLM_KEYS = ('radius', 'sigma', 'local_fit')


def plan(name, learner):
    d = defaults.for_task(name, learner)
    cfg = {'samples': d['budget'], 'sst': d['sst_samples']}
    cfg.update({k: d['hyper'][k] for k in LLM_KEYS if k in d['hyper']})
    return cfg


def run_row(name, learner, samples, extra, out_root, in_process=True):
    task = TABLE1[name]
    out = os.path.join(out_root, name)
    cmd = [sys.executable, '-m', 'isl_ros.tools.learn', '--robot', task.robot, '--task', name,
           '--learner', learner, '--max-samples', str(samples), '--out', out, '--quiet']
    if in_process:
        cmd.append('--in-process')
    extra = dict(extra)
    if 'sst' in extra:
        cmd += ['--sst-samples', str(extra.pop('sst'))]
    for k, v in extra.items():
        cmd += ['--param', f'learner.{k}:={v}']
    t0 = time.monotonic()
    log = open(os.path.join(out_root, f'{name}.log'), 'w')
    rc = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT)
    wall = time.monotonic() - t0
    if rc != 0:
        return {'task': name, 'error': f'exit {rc}, see {log.name}'}
    with open(os.path.join(out, 'metrics.json')) as f:
        m = json.load(f)
    m['wall_total_s'] = wall
    m['command'] = ' '.join(['ros2 run isl_ros learn'] + cmd[3:])
    return m


def _outcome(m, part):
    t = (m.get('targets') or {}).get(part)
    return '-' if not t else f"{t['settled']} / {t['joint_limit']} / {t['timeout']}"


def fmt(v, digits=1):
    return '-' if v is None or v != v else f'{v:.{digits}e}'


def table(rows, learner):
    lines = ['| row | targets (train/test) | training error [m] (paper) | testing error [m] (paper) | '
             'samples (paper) | training targets settled / limit / timeout | testing targets settled / limit / '
             'timeout | torque RMSE on targets [Nm] | not holdable open loop | wall [s] |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for m in rows:
        if 'error' in m:
            lines.append(f"| {m['task']} | failed: {m['error']} |||||||||")
            continue
        p = m['paper']
        uns = sum(len(v) for v in m['unstable_targets'].values())
        ok = bool(meets_paper(m)) and m['samples'] < p['samples']      # errors over ALL targets
        lines.append(
            f"| {m['task']}{' ✓' if ok else ''} | {m['n_train_targets']}/{m['n_test_targets']} | "
            f"{fmt(m['task_rmse_m'])} ({p['train_m']:.0e}) | {fmt(m['test_task_rmse_m'])} ({p['test_m']:.0e}) | "
            f"{m['samples']} ({p['samples']:.0e}) | {_outcome(m, 'train')} | {_outcome(m, 'test')} | "
            f"{fmt(m['torque_rmse_targets_nm'])} | {uns} | "
            f"{m['run']['wall_s']:.0f} |")
    lines.append('')
    lines.append(f'learner: `{learner}`; errors are RMSEs over every target (a target that hits a limit or still '
                 'creeps at the time limit counts where the arm ended); ✓ = training and testing error at or below '
                 'the paper\'s with fewer samples.')
    lines.append('Commands:')
    for m in rows:
        if 'command' in m:
            lines.append(f"- `{m['command']}`")
    return '\n'.join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--learner', default='llm', choices=['llm', 'trig'])
    ap.add_argument('--rows', nargs='*', default=list(TABLE1))
    ap.add_argument('--samples', nargs='*', default=[], metavar='ROW=N', help='override a budget')
    ap.add_argument('--out', default='runs/table1')
    ap.add_argument('--separate-processes', action='store_true', help='nodes as separate processes')
    args = ap.parse_args(argv)
    overrides = dict(s.split('=') for s in args.samples)
    out_root = os.path.join(args.out, args.learner)
    os.makedirs(out_root, exist_ok=True)
    rows = []
    for name in args.rows:
        cfg = plan(name, args.learner)
        samples = int(overrides.get(name, cfg.pop('samples')))
        print(f'[table1] {name}: {args.learner}, {samples} samples ...', flush=True)
        m = run_row(name, args.learner, samples, cfg, out_root, not args.separate_processes)
        rows.append(m)
        if 'error' not in m:
            print(f"[table1] {name}: train {m['task_rmse_m']:.2e} m, test {m['test_task_rmse_m']:.2e} m "
                  f"({m['run']['wall_s']:.0f} s)", flush=True)
    text = table(rows, args.learner)
    from isl_ros.results import write_result
    keep = ('task', 'samples', 'task_rmse_m', 'test_task_rmse_m', 'meets_paper', 'targets', 'torque_rmse_targets_nm',
            'torque_rmse_full_range_nm', 'unstable_targets', 'paper', 'command', 'wall_total_s', 'error')
    write_result(os.path.join(out_root, 'table1'), {'learner': args.learner},
                 [{k: m[k] for k in keep if k in m} for m in rows], title=f'Table 1, learner {args.learner}',
                 table=text)
    print(text)


if __name__ == '__main__':
    main()
