"""Samples the live node graph needs to reach the paper's Table 1 errors, with and without symmetries.

For each Table 1 row and each variant, ``learn --in-process`` runs with a
small SST exploration and a learning-curve point every ``--every`` samples;
the first point from which BOTH the training and the testing task-space RMSE
(over every target, failures included) stay at or below the paper's gives the
samples needed (``isl_ros.reduction``: reach and stay; counting every sample
the learner received, the SST exploration's included).  The factor of a
variant against ``none`` is measured at that same error, per seed; where a run
does not reach it the table says "not reached in N" and claims no factor.

Variants (``--variants``):

- ``none``: no symmetries;
- ``discovered/augment``, ``discovered/basis``: ``learn --symmetries`` (Alg. 3
  on the arm first; its settles are not learning samples and are reported
  separately), the learner exploiting the relations by augmenting samples
  (n_sym per sample) or by confining the trig basis (``relation_mode:=basis``);
- ``feedback/augment``, ``feedback/basis``: ``learn --symmetries --discovery
  feedback`` (Newton steps on PD holds; its holds are reported, not counted as
  learning samples);
- ``analytic/augment``, ``analytic/basis``: the robot's analytic primary set
  (2R: 8, 3R: 16) published instead of discovery -- an upper bound, not
  something the arm found (2R and 3R only).

Writes ``sample_efficiency.md``, ``sample_efficiency.csv`` and a PNG into
``runs/sample_efficiency/<learner>/`` and prints the table.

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

from isl_ros import defaults  # noqa: E402
from isl_ros.reduction import reduction, samples_to_reach  # noqa: E402
from isl_ros.targets import TABLE1  # noqa: E402

BUDGET = {'trig': {'2r': 100, '3r': 300, '4r': 1000}}           # the LLM: isl_ros.defaults' budgets
GOAL = {'2r': 100, '3r': 300, '4r': 1000}       # the goal: fewer samples than these
# Valid torques of the SST exploration (they count as samples).  Too few make a
# small SST whose vertices then absorb most commands: trig needs spread samples.
SST = {'2r': 20, '3r': 60, '4r': 150}


def llm_params(robot):
    """The published LLM parameters (isl_ros.defaults), passed explicitly so each command is exact."""
    h = defaults.llm_hyper(robot)
    return [a for k in ('radius', 'sigma', 'local_fit') for a in ('--param', f'learner.{k}:={h[k]}')]
EVERY = {'2r': 1, '3r': 2, '4r': 5}             # learning-curve spacing: the counts' resolution
EVERY_LLM = {'2r': 500, '3r': 1000, '4r': 2500}
VARIANTS = {
    'none': [],   # (every variant also gets COMMON)
    'discovered/augment': ['--symmetries', '--param', 'learner.relation_mode:=augment'],
    'discovered/basis': ['--symmetries', '--param', 'learner.relation_mode:=basis'],
    'feedback/augment': ['--symmetries', '--discovery', 'feedback', '--param', 'learner.relation_mode:=augment'],
    'feedback/basis': ['--symmetries', '--discovery', 'feedback', '--param', 'learner.relation_mode:=basis'],
    'analytic/augment': ['--symmetries', '--relations', 'analytic', '--param', 'learner.relation_mode:=augment'],
    'analytic/basis': ['--symmetries', '--relations', 'analytic', '--param', 'learner.relation_mode:=basis'],
}
ANALYTIC = ('2r', '3r')
# The babbler explores the SST itself in every variant, so every learner gets the same spread
# SST samples (with --symmetries the discovery node's SST would otherwise be reused, unlearned).
COMMON = ['--param', 'babbler.use_latched_sst:=false']


def curve_of(rows):
    """(samples, [train, test] task RMSE over all targets) of a learning_curve.csv."""
    return [r['samples'] for r in rows], [[r['task_rmse_train_m'], r['task_rmse_test_m']] for r in rows]


def samples_needed(rows, task):
    """Samples from which training AND testing error stay at or below the paper's (None: not reached)."""
    return samples_to_reach(*curve_of(rows), [task.paper_train_m, task.paper_test_m])


def equal_accuracy_factors(name, task, curves, variants, seeds):
    """Per seed: samples 'none' needs over samples the variant needs, both to the paper's errors
    (reach and stay); no factor where either does not reach them."""
    out = []
    for var in variants:
        if var == 'none':
            continue
        for seed in seeds:
            if ('none', seed) not in curves or (var, seed) not in curves:
                continue
            r = reduction(curves[('none', seed)], curves[(var, seed)],
                          target=[task.paper_train_m, task.paper_test_m], labels=('none', var))
            out.append({'row': name, 'variant': var, 'seed': seed, 'factor': r.factor, 'text': r.text()})
    return out


def run(name, learner, budget, every, sst, out, extra=(), seed=0):
    task = TABLE1[name]
    cmd = [sys.executable, '-m', 'isl_ros.tools.learn', '--robot', task.robot, '--task', name,
           '--learner', learner, '--max-samples', str(budget), '--sst-samples', str(sst),
           '--eval-every', str(every), '--seed', str(seed), '--out', out, '--quiet', '--in-process',
           *COMMON, *extra]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(open(os.path.join(out, 'learning_curve.csv')))]
    m = json.load(open(os.path.join(out, 'metrics.json')))
    return rows, m, samples_needed(rows, task), ' '.join(['ros2 run isl_ros learn'] + cmd[3:])


def describe_relations(m):
    """'k rel. (free coefficients)' from a run's metrics."""
    st = m.get('run', {}).get('learner_status', {}) or {}
    sym = m.get('run', {}).get('symmetries') or {}
    n_rel = sym.get('count', 0)
    free = st.get('free_coefficients', '')
    return f"{n_rel} rel." + (f", free coef. {free}" if free not in ('', None) and st.get('relation_mode') == 'basis'
                              else '')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--learner', default='trig')
    ap.add_argument('--rows', nargs='*', default=list(TABLE1))
    ap.add_argument('--variants', nargs='*', default=[v for v in VARIANTS if not v.startswith('feedback')],
                    choices=list(VARIANTS),
                    help='default: all but feedback/* (each of those runs a feedback discovery: ~1.5 min on '
                         'the 2R, ~6 min on the 3R)')
    ap.add_argument('--every', type=int, default=0, help='learning-curve spacing; 0 = per robot (EVERY above)')
    ap.add_argument('--seeds', type=int, nargs='*', default=[0, 1, 2],
                    help='one run per seed; the table gives the median and the range')
    ap.add_argument('--sst-samples', type=int, default=0, help='0 = per robot (SST above)')
    ap.add_argument('--out', default='runs/sample_efficiency')
    args = ap.parse_args(argv)
    out_root = os.path.join(args.out, args.learner)
    os.makedirs(out_root, exist_ok=True)
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    head = ['row', 'goal', 'paper'] + args.variants
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    detail = ['| row | variant | seed | samples needed | final training / testing error [m] | relations | '
              'discovery settles | wall [s] |', '|---|---|---|---|---|---|---|---|']
    cmds, table, factors = [], [], []
    for name in args.rows:
        curves = {}
        task = TABLE1[name]
        budget = (defaults.for_task(name, 'llm')['budget'] if args.learner == 'llm'
                  else BUDGET.get(args.learner, {}).get(task.robot, GOAL[task.robot]))
        cells = {}
        for var in args.variants:
            if var.startswith('analytic') and task.robot not in ANALYTIC:
                cells[var] = None
                continue
            needs = []
            for seed in args.seeds:
                out = os.path.join(out_root, name, f"{var.replace('/', '_')}_s{seed}")
                llm = args.learner == 'llm'
                every = args.every or (EVERY_LLM if llm else EVERY)[task.robot]
                sst = args.sst_samples or (defaults.sst_samples(task.robot) if llm else SST[task.robot])
                extra = VARIANTS[var] + (llm_params(task.robot) if llm else [])
                rows, m, need, cmd = run(name, args.learner, budget, every, sst, out, extra, seed)
                curves[(var, seed)] = curve_of(rows)
                if seed == args.seeds[0]:
                    cmds.append(cmd)
                needs.append(need if need is not None else 10 * budget)   # 'not reached' sorts last
                disc = ((m.get('run', {}).get('symmetries') or {}).get('discovery') or {})
                settles = (disc.get('settled', '') if var.startswith('discovered') else
                           f"{disc.get('holds', '')} holds" if var.startswith('feedback') else '')
                detail.append(f"| {name} | {var} | {seed} | {need if need is not None else f'not reached in {budget}'} | "
                              f"{m['task_rmse_m']:.1e} / {m['test_task_rmse_m']:.1e} | "
                              f"{describe_relations(m) if var != 'none' else '-'} | {settles} | "
                              f"{m['run']['wall_s']:.0f} |")
                table.append({'row': name, 'variant': var, 'seed': seed, 'samples_needed': need,
                              'budget': budget, 'train_m': m['task_rmse_m'], 'test_m': m['test_task_rmse_m']})
                print(detail[-1], flush=True)
            cells[var] = sorted(needs)

        def cell(v, goal=GOAL[task.robot], budget=budget):
            if v is None:
                return 'n/a'
            med = v[len(v) // 2]
            show = lambda x: f'not reached in {budget}' if x > budget else str(x)      # noqa: E731
            rng = f' ({show(v[0])}–{show(v[-1])})' if len(v) > 1 else ''
            return f"{show(med)}{rng}{' ✓' if med < goal else ''}"
        lines.append(f"| {name} | < {GOAL[task.robot]} | {task.paper_samples:.0e} | "
                     + ' | '.join(cell(cells[v]) for v in args.variants) + ' |')
        factors.extend(equal_accuracy_factors(name, task, curves, args.variants, args.seeds))

    with open(os.path.join(out_root, 'sample_efficiency.csv'), 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]))
        w.writeheader()
        w.writerows(table)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    width = 0.8 / len(args.variants)
    for j, var in enumerate(args.variants):
        xs, ys, lo, hi = [], [], [], []
        for i, name in enumerate(args.rows):
            got = sorted(t['samples_needed'] for t in table if t['row'] == name and t['variant'] == var
                         and t['samples_needed'] is not None)
            if got:
                xs.append(i + (j - (len(args.variants) - 1) / 2) * width)
                ys.append(got[len(got) // 2])
                lo.append(ys[-1] - got[0])
                hi.append(got[-1] - ys[-1])
        ax.bar(xs, ys, width=width, label=var, yerr=[lo, hi], capsize=2)
    ax.set_xticks(np.arange(len(args.rows)))
    ax.set_xticklabels(args.rows, fontsize=8)
    ax.set_yscale('log')
    ax.set_ylabel('samples to the paper\'s training and testing error')
    ax.set_title(f'learner {args.learner}, live nodes: samples needed, with and without symmetries')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out_root, 'sample_efficiency.png'), dpi=110)
    lines.append('')
    lines.append(f'Median over seeds {args.seeds} (range in brackets); ✓ = median below the goal.')
    ftab = ['| row | variant | seed | factor against none, at the paper\'s errors |', '|---|---|---|---|']
    ftab += [f"| {f['row']} | {f['variant']} | {f['seed']} | {f['text']} |" for f in factors]
    text = '\n'.join(lines + ['', *detail, '', *ftab, '', 'Commands:'] + [f'- `{c}`' for c in cmds])
    from isl_ros.results import write_result
    write_result(os.path.join(out_root, 'sample_efficiency'), {'learner': args.learner, 'factors': factors},
                 table, title=f'Samples to the paper\'s errors, learner {args.learner}', table=text)
    print(text)


if __name__ == '__main__':
    main()
