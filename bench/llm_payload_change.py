"""Why the LLM did not recover after a payload change, and the fix: the plain loop (no ROS), side by side.

The reference loop (``isl_ros.reference_loop``: the babbler's steps, the learner and ArmSim called
directly) learns 2R ``2r_15x12`` with the paper's learner (the LLM with exact local fits and change
detection, the published hyper-parameters) for ``--before`` samples; then the arm picks up ``--kg``
and babbling goes on for ``--after`` samples.  Learning curve after the change every ``--step``
samples: task RMSE over all training and all testing targets, judged with the payload
(``Evaluator``, ground truth: evaluation only); ``samples_to_recover`` = the first point at or under
both of the row's paper figures.  Variants:

* ``reset P`` (the design before, kept here for the comparison): on a detected change every
  prototype's RLS covariance goes back to its prior, its local model stays, babbling goes on;
* ``relearn from home`` (``isl_ros.learners.llm``, now): on a detected change the LLM drops its
  prototypes and learns again from scratch, and babbling restarts from home (``restarts_on_change``).

Evidence of the cause, per run (from the babbler's side, no ground truth needed): the distance
|q+ - q*| between each target and where the arm settled after the change, against the LLM's
kernel width sigma; and how many of the evaluation targets' predictions moved at all (ground truth
not used for that either: Ĝ at the targets before and after).

    python bench/llm_payload_change.py                        # 3 seeds x 2 variants, about 8 minutes
    python bench/llm_payload_change.py --seeds 0 --after 1000 --out /tmp/lpc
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
from isl_ros.goal_babbling import GoalBabbling  # noqa: E402
from isl_ros.learners.llm import LocalLinearMap  # noqa: E402
from isl_ros.results import write_result  # noqa: E402
from isl_ros.sim.arm_sim import ArmSim  # noqa: E402
from isl_ros.sim.robots import load_spec  # noqa: E402
from isl_ros.targets import TABLE1, task_targets  # noqa: E402
from isl_ros.tools.payload_change import SST_MARGIN  # noqa: E402

TASK = '2r_15x12'


class ResetPLLM(LocalLinearMap):
    """The LLM as it was: a detected change resets every prototype's P to its prior, keeps its model."""
    restarts_on_change = False

    def _relearn(self):
        self.precisions_[:] = self.rls_prior * np.eye(self.n_joints + 1)


VARIANTS = {'reset P': ResetPLLM, 'relearn from home': LocalLinearMap}


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seeds', nargs='+', type=int, default=[0, 1, 2])
    ap.add_argument('--variants', nargs='+', default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument('--kg', type=float, default=0.5)
    ap.add_argument('--before', type=int, default=defaults.BUDGET['llm'][TASK], help='samples before the change')
    ap.add_argument('--after', type=int, default=4000, help='samples after the change (default 4000)')
    ap.add_argument('--step', type=int, default=50, help='samples between curve points after the change')
    ap.add_argument('--out', default=os.path.join(HERE, 'results'))
    return ap.parse_args(argv)


def one_run(variant, seed, args):
    task = TABLE1[TASK]
    spec = load_spec(task.robot)
    targets = task_targets(task, spec)
    Q = np.vstack([targets.train_q, targets.test_q])
    k = len(targets.train_q)
    sim = ArmSim(spec)
    ev0, ev = Evaluator(spec), Evaluator(spec, payload=args.kg)
    rec = {'curve': [], 'on': False, 'q_star': None, 'dist': []}
    cls = VARIANTS[variant]
    make = lambda kind, n, **hyper: cls(n, **hyper)          # noqa: E731
    next_target, settle = GoalBabbling.next_target, sim.settle

    def traced_next(scheme):
        rec['q_star'] = q = next_target(scheme)
        return q

    def traced_settle(tau):
        out = settle(tau)
        if rec['on'] and rec['q_star'] is not None and out.status == 'settled':
            rec['dist'].append(float(np.linalg.norm(np.asarray(out.q) - rec['q_star'])))
        rec['q_star'] = None
        return out

    def cb(model, n):
        if n == args.before:
            rec['before'] = ev0.curve_point(Q, model.predict(Q), k)[:2]
            rec['pred_at_change'] = model.predict(Q)
            sim.set_payload(args.kg)
            rec['on'] = True
        if n > args.before and (n - args.before) % args.step == 0:
            rec['curve'].append([n - args.before, *ev.curve_point(Q, model.predict(Q), k)[:2]])
    reference_loop.make_learner, GoalBabbling.next_target, sim.settle = make, traced_next, traced_settle
    t0 = time.perf_counter()
    try:
        model, _, stats = reference_loop.run(
            spec, sim, targets.train_q, learner='llm', hyper={**defaults.llm_hyper(task.robot), 'change_detection': True},
            max_samples=args.before + args.after, sst_samples=defaults.sst_samples(task.robot, 'llm'), seed=seed,
            callback=cb, every=1, sst_margin=SST_MARGIN)
    finally:
        from isl_ros.learners import make_learner
        reference_loop.make_learner, GoalBabbling.next_target = make_learner, next_target
        for e in (ev0, ev):
            e.close()
        sim.close()
    moved = np.abs(model.predict(Q) - rec['pred_at_change']).max(axis=1) > 1e-3
    first = next((c[0] for c in rec['curve'] if c[1] <= task.paper_train_m and c[2] <= task.paper_test_m), None)
    d = np.array(rec['dist'])
    return {'variant': variant, 'seed': seed, 'before_train_m': rec['before'][0], 'before_test_m': rec['before'][1],
            'right_after_train_m': rec['curve'][0][1], 'samples_to_recover': first,
            'final_train_m': rec['curve'][-1][1], 'final_test_m': rec['curve'][-1][2],
            'changes_detected': model.changes_detected, 'change_homes': stats.get('change_homes', 0),
            'prototypes_end': model.n_prototypes, 'settle_distance_median_rad': float(np.median(d)),
            'settle_distance_p10_p90_rad': np.percentile(d, [10, 90]).round(4).tolist(),
            'settle_distance_median_last_500_rad': float(np.median(d[-500:])), 'sigma_rad': model.sigma,
            'targets_whose_prediction_moved': int(moved.sum()), 'targets': len(Q),
            'wall_s': time.perf_counter() - t0, 'curve': rec['curve']}


def table(rows):
    lines = ['| variant | seed | error before [m] | right after [m] | samples to recover | at the end, train / test [m] | '
             'detections | median |q+ - q*| after the change (last 500) [rad] | targets whose Ĝ moved |',
             '|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        rec = 'not reached' if r['samples_to_recover'] is None else str(r['samples_to_recover'])
        lines.append(f"| {r['variant']} | {r['seed']} | {r['before_train_m']:.2e} | {r['right_after_train_m']:.2e} | "
                     f"{rec} | {r['final_train_m']:.2e} / {r['final_test_m']:.2e} | {r['changes_detected']} | "
                     f"{r['settle_distance_median_rad']:.3f} ({r['settle_distance_median_last_500_rad']:.3f}); "
                     f"sigma {r['sigma_rad']:g} | {r['targets_whose_prediction_moved']} of {r['targets']} |")
    return '\n'.join(lines)


def plot(rows, path, task):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    for r in rows:
        c = np.array(r['curve'])
        ax.semilogy(c[:, 0], np.maximum(c[:, 1], c[:, 2]), lw=1, color='C0' if r['variant'] == 'reset P' else 'C1',
                    ls=['-', '--', ':'][r['seed'] % 3], label=f"{r['variant']}, seed {r['seed']}")
    ax.axhline(max(task.paper_train_m, task.paper_test_m), color='k', ls='--', lw=0.7, label='paper (Table 1)')
    ax.set(xlabel='learning samples after the change', ylabel='task RMSE, all targets (max of train, test) [m]',
           title=f'{task.name}, LLM: 0 -> 0.5 kg after {rows[0].get("before", "")} samples')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    args = parse_args(argv)
    t0, rows = time.monotonic(), []
    for variant in args.variants:
        for seed in args.seeds:
            r = one_run(variant, seed, args)
            r['before'] = args.before
            rows.append(r)
            print(f"[bench] {variant:18s} seed {seed}: recover {r['samples_to_recover']}, final {r['final_train_m']:.2e} m, "
                  f"|q+ - q*| median {r['settle_distance_median_rad']:.3f} rad, {r['targets_whose_prediction_moved']} "
                  f"targets moved ({r['wall_s']:.0f} s)", flush=True)
    task = TABLE1[TASK]
    summary = {v: [r['samples_to_recover'] for r in rows if r['variant'] == v] for v in args.variants}
    metrics = {'task': TASK, 'kg': args.kg, 'before': args.before, 'after': args.after, 'step': args.step,
               'paper_train_m': task.paper_train_m, 'paper_test_m': task.paper_test_m,
               'samples_to_recover': summary, 'wall_s': time.monotonic() - t0}
    out = os.path.join(args.out, 'llm_payload_change')
    write_result(out, metrics, rows=[{k: v for k, v in r.items() if k != 'curve'} for r in rows],
                 title='The LLM after a payload change: the cause and the fix (plain loop)', table=table(rows),
                 notes=(f'2R {TASK}, the LLM (exact local fits, change detection on, the published hyper-parameters), '
                        f'{args.kg:g} kg after {args.before} samples, {args.after} samples after it, curve every '
                        f'{args.step}; errors over all training and testing targets judged with the payload.  '
                        '|q+ - q*|: where the arm settled against its target after the change.  Plot: '
                        'llm_payload_change.png.'))
    plot(rows, out + '.png', task)
    print(f'[bench] wrote {out}.{{json,md,png}} in {time.monotonic() - t0:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
