"""Sample efficiency of the learners on the same goal-babbling sample streams.

For each robot (2r, 3r, 4r) one sample stream is generated with
``isl_ros.reference_loop`` (the same algorithm as the live nodes: SST exploration,
then Goal Babbling on the Table 1 task's training targets; the stream is
driven by ``--stream-learner``, default llm, the paper's learner).  Every
learner (llm, trig, knn, gp, mlp) is then fitted on growing prefixes of that
stream (25, 50, 100, ...; llm/trig incrementally, the peers refit from scratch)
and judged on the task's targets with ``Evaluator.evaluate_targets`` (open-loop
hold of Ĝ(q*), tip error).  Reported: samples needed to reach the paper's
Table 1 training error (``paper_train_m``) on the training targets and keep it
(every target counted; ``isl_ros.reduction.samples_to_reach``).

"Where trig is not exact" (``--friction``): the 2R with joint friction f
(``ArmSim(friction=f)``: the arm holds wherever |tau - G(q)| <= f, so settled
samples carry a bounded, state-dependent torque error of up to f).  G itself is
still in the trig basis, so the question is which learner copes best with the
sample error; judged against the frictionless ground truth.

    python bench/learner_comparison.py [--max-samples 1600] [--robots 2r,3r,4r] [--friction 0.1]

Writes runs/comparison/{comparison.md, comparison.json, comparison.png}.
"""
import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from isl_ros.evaluation import Evaluator  # noqa: E402
from isl_ros.learners import make_learner  # noqa: E402
from isl_ros.reference_loop import run as plain_run  # noqa: E402
from isl_ros.sim.arm_sim import ArmSim  # noqa: E402
from isl_ros.sim.robots import load_spec  # noqa: E402
from isl_ros.targets import DEFAULT_TASK, TABLE1, task_targets  # noqa: E402
from isl_ros.targets import TAU_HOME  # noqa: E402
from isl_ros.reduction import samples_to_reach  # noqa: E402

LEARNERS = ('llm', 'trig', 'knn', 'gp', 'mlp')
HYPER = {'llm': {}, 'trig': {}, 'knn': {'n_neighbors': 3}, 'gp': {'max_train': 200}, 'mlp': {'n_init': 1, 'max_iter': 500}}


def prefixes(max_samples, start=25):
    out, k = [], start
    while k < max_samples:
        out.append(k)
        k *= 2
    return out + [max_samples]


def evaluate_stream(spec, ev, targets, samples, learners, prefix_list, tau_home, log):
    n = spec.n
    W, T, Q = samples[:, 1], samples[:, 2:2 + n], samples[:, 2 + n:]
    curves = {k: [] for k in learners}
    G_tr = ev.gt.gravity_torque(targets.train_q)
    for kind in learners:
        hyper = dict(HYPER.get(kind, {}))
        if kind in ('llm', 'trig', 'mlp', 'knn', 'gp'):
            hyper['tau_home'] = tau_home
        model = make_learner(kind, n, **hyper)
        done = 0
        for N in prefix_list:
            t = time.perf_counter()
            if kind in ('llm', 'trig'):
                model.partial_fit(Q[done:N], T[done:N], sample_weight=W[done:N])
            else:
                model.fit(Q[:N], T[:N], sample_weight=W[:N])
            done = N
            fit_s = time.perf_counter() - t
            r_tr = ev.evaluate_targets(model.predict, targets.train_q, 'train')
            r_te = ev.evaluate_targets(model.predict, targets.test_q, 'test')
            tq = float(np.sqrt(np.mean(np.sum((model.predict(targets.train_q) - G_tr) ** 2, axis=1))))
            curves[kind].append({'samples': N, 'train_m': r_tr['task_rmse_m'], 'test_m': r_te['task_rmse_m'],
                                 'torque_rmse_targets_nm': tq, 'fit_s': fit_s})
            log(f'  {spec.name} {kind:5s} N={N:5d}: train {r_tr["task_rmse_m"]:.2e} m, '
                f'test {r_te["task_rmse_m"]:.2e} m, torque {tq:.2e} Nm ({fit_s:.1f} s fit)')
    return curves


def needed(curve, goal):
    """Samples from which the training error over all targets reaches ``goal`` and stays there (None: not)."""
    return samples_to_reach([p['samples'] for p in curve], [p['train_m'] for p in curve], goal)


def study(spec, task, ev, max_samples, learners, seed, friction, stream_learner, log):
    targets = task_targets(task, spec)
    sim = ArmSim(spec, friction=friction) if friction else ArmSim(spec)
    t = time.perf_counter()
    tau_home = TAU_HOME.get(spec.name, [0.0] * spec.n)
    _, samples, stats = plain_run(spec, sim, targets.train_q, learner=stream_learner, tau_home=tau_home,
                                  max_samples=max_samples, sst_samples=100, seed=seed)
    sim.close()
    log(f'{spec.name}{" friction " + str(friction) if friction else ""}: stream of {len(samples)} samples '
        f'({time.perf_counter() - t:.1f} s, {stats["joint_limit"]} limit hits)')
    curves = evaluate_stream(spec, ev, targets, samples, learners, prefixes(max_samples), tau_home, log)
    return {'robot': spec.name, 'task': task.name, 'friction_nm': friction, 'goal_m': task.paper_train_m,
            'paper_samples': task.paper_samples, 'stream_samples': int(len(samples)), 'curves': curves,
            'needed': {k: needed(c, task.paper_train_m) for k, c in curves.items()},
            'stable_train_targets': int(np.sum(ev.stable_mask(targets.train_q))),
            'n_train_targets': int(len(targets.train_q))}


def markdown(results, learners):
    lines = ['| robot / task | goal (paper train) [m] | ' + ' | '.join(learners) + ' |',
             '|---|---|' + '---|' * len(learners)]
    for r in results:
        cells = []
        for k in learners:
            nd = r['needed'][k]
            last = r['curves'][k][-1]
            best = min((p['train_m'] for p in r['curves'][k] if np.isfinite(p['train_m'])), default=float('nan'))
            cells.append(f'**{nd}**' if nd else f'not reached in {last["samples"]} ({best:.1e} m best)')
        name = f"{r['robot']} {r['task']}" + (f" (friction {r['friction_nm']} Nm)" if r['friction_nm'] else '')
        lines.append(f"| {name} | {r['goal_m']:.0e} | " + ' | '.join(cells) + ' |')
    lines.append('')
    lines.append('Final errors at the longest prefix (train task RMSE [m] / torque RMSE on the training targets [Nm]):')
    lines.append('')
    lines.append('| robot / task | samples | ' + ' | '.join(learners) + ' |')
    lines.append('|---|---|' + '---|' * len(learners))
    for r in results:
        name = f"{r['robot']} {r['task']}" + (f" (friction {r['friction_nm']} Nm)" if r['friction_nm'] else '')
        cells = [f"{r['curves'][k][-1]['train_m']:.1e} / {r['curves'][k][-1]['torque_rmse_targets_nm']:.1e}"
                 for k in learners]
        lines.append(f"| {name} | {r['curves'][learners[0]][-1]['samples']} | " + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def plot(path, results, learners):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(results), figsize=(4.6 * len(results), 4.2), squeeze=False)
    for ax, r in zip(axes[0], results):
        for k in learners:
            c = r['curves'][k]
            ax.loglog([p['samples'] for p in c], [p['train_m'] for p in c], marker='o', ms=3, label=k)
        ax.axhline(r['goal_m'], color='k', ls='--', lw=0.8, label='paper train')
        ax.set_title(f"{r['robot']} {r['task']}" + (f"\nfriction {r['friction_nm']} Nm" if r['friction_nm'] else ''),
                     fontsize=9)
        ax.set_xlabel('samples (prefix of one goal-babbling stream)')
        ax.set_ylabel('training task RMSE [m]')
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--robots', default='2r,3r,4r')
    ap.add_argument('--learners', default=','.join(LEARNERS))
    ap.add_argument('--max-samples', type=int, default=1600)
    ap.add_argument('--friction', type=float, default=0.1, help='2R friction study f [Nm] (0 = skip)')
    ap.add_argument('--stream-learner', default='llm', help='learner that drives the goal babbling (default llm)')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--out', default='runs/comparison')
    a = ap.parse_args(argv)
    learners = [k for k in a.learners.split(',') if k]
    os.makedirs(a.out, exist_ok=True)
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    t0 = time.perf_counter()
    results = []
    jobs = [(r, 0.0) for r in a.robots.split(',') if r] + ([('2r', a.friction)] if a.friction > 0 else [])
    for robot, f in jobs:
        spec = load_spec(robot)
        task = TABLE1[DEFAULT_TASK[robot]]
        ev = Evaluator(spec)
        results.append(study(spec, task, ev, a.max_samples, learners, a.seed, f, a.stream_learner, log))
        ev.close()
    md = markdown(results, learners)
    md += (f'\n\nStreams: plain_loop goal babbling driven by `{a.stream_learner}`, seed {a.seed}; prefixes '
           f'{prefixes(a.max_samples)}; wall {time.perf_counter() - t0:.0f} s.  Bold = samples from which the '
           'training error stays at or below the paper\'s Table 1 figure (open-loop task RMSE over every training '
           'target, failures included).\n')
    from isl_ros.results import write_result
    write_result(os.path.join(a.out, 'comparison'), {'results': results}, command=None,
                 title='Every learner on the same sample streams', table=md)
    plot(os.path.join(a.out, 'comparison.png'), results, learners)
    print(md)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
