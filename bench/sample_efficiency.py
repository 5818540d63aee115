"""Samples the live node graph needs to reach the paper's Table 1 errors.

For each Table 1 row, ``learn --in-process`` runs with a small SST
exploration and a learning-curve point every ``--every`` samples; the first
point where BOTH the training and the testing task-space RMSE are at or below
the paper's gives the samples needed (counting every sample the learner
received, the SST exploration's included).  Writes a markdown table and a PNG
plot into ``runs/sample_efficiency/<learner>/`` and prints the table.

    python bench/sample_efficiency.py --learner trig
"""
import argparse
import csv
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))

from isl_ros.targets import TABLE1  # noqa: E402

BUDGET = {'trig': {'2r': 100, '3r': 300, '4r': 1000}}
GOAL = {'2r': 100, '3r': 300, '4r': 1000}       # the goal: fewer samples than these
# Valid torques of the SST exploration (they count as samples).  Too few make a
# small SST whose vertices then absorb most commands: trig needs spread samples.
SST = {'2r': 20, '3r': 60, '4r': 150}


def run(name, learner, budget, every, sst, out, extra=()):
    task = TABLE1[name]
    cmd = [sys.executable, '-m', 'isl_ros.tools.learn', '--robot', task.robot, '--task', name,
           '--learner', learner, '--max-samples', str(budget), '--sst-samples', str(sst),
           '--eval-every', str(every), '--out', out, '--quiet', '--in-process', *extra]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(open(os.path.join(out, 'learning_curve.csv')))]
    m = json.load(open(os.path.join(out, 'metrics.json')))
    need = None
    for r in rows:
        if r['task_rmse_train_m'] <= task.paper_train_m and r['task_rmse_test_m'] <= task.paper_test_m:
            need = int(r['samples'])
            break
    return rows, m, need, ' '.join(['ros2 run isl_ros learn'] + cmd[3:])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--learner', default='trig')
    ap.add_argument('--rows', nargs='*', default=list(TABLE1))
    ap.add_argument('--every', type=int, default=5)
    ap.add_argument('--sst-samples', type=int, default=0, help='0 = per robot (SST above)')
    ap.add_argument('--out', default='runs/sample_efficiency')
    args = ap.parse_args(argv)
    out_root = os.path.join(args.out, args.learner)
    os.makedirs(out_root, exist_ok=True)
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    lines = ['| row | samples needed (live nodes) | goal | paper | final training / testing error [m] |',
             '|---|---|---|---|---|']
    cmds = []
    for name in args.rows:
        task = TABLE1[name]
        budget = BUDGET.get(args.learner, {}).get(task.robot, GOAL[task.robot])
        rows, m, need, cmd = run(name, args.learner, budget, args.every, args.sst_samples or SST[task.robot],
                                 os.path.join(out_root, name))
        cmds.append(cmd)
        ok = need is not None and need < GOAL[task.robot]
        lines.append(f"| {name} | {need if need is not None else f'> {budget}'}{' ✓' if ok else ''} | "
                     f"< {GOAL[task.robot]} | {task.paper_samples:.0e} | "
                     f"{m['task_rmse_m']:.1e} / {m['test_task_rmse_m']:.1e} |")
        s = [r['samples'] for r in rows]
        e = [max(r['task_rmse_train_m'] / task.paper_train_m, r['task_rmse_test_m'] / task.paper_test_m)
             for r in rows]
        ax.semilogy(s, e, '.-', label=name)
        print(lines[-1], flush=True)
    ax.axhline(1.0, color='k', ls='--', lw=0.8, label="paper's error")
    ax.set_xlabel('samples received by the learner')
    ax.set_ylabel('task RMSE / paper error (max of training, testing)')
    ax.set_title(f'learner {args.learner}: samples to the paper\'s Table 1 errors (live nodes)')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out_root, 'sample_efficiency.png'), dpi=110)
    text = '\n'.join(lines + ['', 'Commands:'] + [f'- `{c}`' for c in cmds])
    with open(os.path.join(out_root, 'sample_efficiency.md'), 'w') as f:
        f.write(text + '\n')
    print(text)


if __name__ == '__main__':
    main()
