"""Live-graph learning throughput against the same algorithm in a plain loop.

For each learner, the same Goal Babbling run (same robot, task, seed, budget)
is done three ways, one after the other in this one run:

* plain: ``isl_ros.reference_loop`` -- ArmSim, babbling steps and learner called
  directly, no ROS;
* in-process: ``learn --in-process`` -- arm, learner and babbler nodes on one
  EventsExecutor, exchanging real messages;
* arm process: ``learn --arm-process`` -- the arm node in its own process (as a
  robot's driver would be), learner and babbler composed on one executor;
* processes: ``learn`` -- the three nodes as separate processes (Fast DDS).

samples/s counts the babbling phase (after SST exploration, which is the same
in all three), measured in a live run that evaluates only at the end (as the
plain loop does); the LLM's hyper-parameters are the published runs' in all
of them (``isl_ros.defaults.llm_hyper``).  The ROS overhead is the plain loop's
rate divided by the live graph's.  Also: wall-clock time until the training
error over all targets reaches the paper's Table 1 figure and stays there (a
second live run, with a learning curve every samples/20).  Writes
bench/results/learning.{json,md}.

    python bench/bench_learning.py [--samples 5000] [--learners trig llm]
"""
import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def machine():
    """The machine line of the tables (isl_ros.results owns it)."""
    from isl_ros.results import machine_text
    return machine_text()


def plain(task_name, learner, samples, seed):
    from isl_ros import reference_loop as plain_loop
    from isl_ros.evaluation import Evaluator
    from isl_ros.sim.arm_sim import ArmSim
    from isl_ros.sim.robots import load_spec
    from isl_ros.targets import TABLE1, task_targets
    task = TABLE1[task_name]
    spec = load_spec(task.robot)
    ev = Evaluator(spec)
    ts = task_targets(task, spec)
    from isl_ros import defaults
    hyper = defaults.llm_hyper(spec.name) if learner == 'llm' else None      # the published runs' parameters
    model, S, st = plain_loop.run(spec, ArmSim(spec), ts.train_q, learner=learner, max_samples=samples,
                                  sst_samples=200, seed=seed, hyper=hyper)
    n_babble = len(S) - 200          # the first 200 samples come from the SST exploration
    res = ev.evaluate_targets(model.predict, ts.train_q, 'train')      # every target counts
    ev.close()
    return {'samples_per_s': n_babble / st['babble_wall_s'], 'wall_s': st['wall_s'],
            'train_m': res['task_rmse_m'], 'train_outcome': res['summary']}


def _learn(task_name, learner, samples, seed, way, out, eval_every):
    cmd = [sys.executable, '-m', 'isl_ros.tools.learn', '--task', task_name,
           '--robot', task_name.split('_')[0], '--learner', learner, '--max-samples', str(samples),
           '--seed', str(seed), '--out', out, '--quiet', '--sst-samples', '200', '--eval-every', str(eval_every)]
    cmd += {'in-process': ['--in-process'], 'arm process': ['--arm-process'], 'processes': []}[way]
    if learner == 'llm':                 # the same LLM parameters as the plain loop (isl_ros.defaults)
        from isl_ros import defaults
        h = defaults.llm_hyper(task_name.split('_')[0])
        cmd += [a for k in ('radius', 'sigma', 'local_fit') for a in ('--param', f'learner.{k}:={h[k]}')]
    t0 = time.monotonic()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    wall = time.monotonic() - t0
    with open(os.path.join(out, 'metrics.json')) as f:
        m = json.load(f)
    rows = list(csv.DictReader(open(os.path.join(out, 'learning_curve.csv'))))
    return m, rows, wall


def time_to_reach(rows, goal):
    """Wall time [s] of the learning-curve point from which the training error (all targets) stays
    at or below ``goal`` (isl_ros.reduction's reach-and-stay); None if the curve ends above it."""
    from isl_ros.reduction import samples_to_reach
    n = samples_to_reach([float(r['samples']) for r in rows], [float(r['task_rmse_train_m']) for r in rows], goal)
    return None if n is None else next(float(r['wall_s']) for r in rows if float(r['samples']) == n)


def live(task_name, learner, samples, seed, way, out):
    """Two runs: one for the rate (no learning-curve evaluation while babbling, as in the
    plain loop), one with a learning curve for the time to the paper's error."""
    m, _, wall = _learn(task_name, learner, samples, seed, way, out, samples)
    # babbling-phase rate: samples after the SST phase over the babbling wall time
    rate = float(m['run']['babbler'].get('samples_per_s', 'nan'))
    mc, rows, _ = _learn(task_name, learner, samples, seed, way, out + '-curve', max(1, samples // 20))
    reach = time_to_reach(rows, mc['paper']['train_m'])
    return {'samples_per_s': rate, 'wall_s': wall, 'train_m': m['task_rmse_m'], 'reach_paper_s': reach,
            'paper_m': m['paper']['train_m']}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--samples', type=int, default=5000)
    ap.add_argument('--task', default='2r_6x3')
    ap.add_argument('--learners', nargs='*', default=['trig', 'llm'])
    ap.add_argument('--out', default=os.path.join(HERE, 'results'))
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    command = f'python bench/bench_learning.py --samples {args.samples} --task {args.task}'
    lines = ['| learner | way | babbling samples/s | ROS overhead (plain ÷ live) | wall [s] | training error, all '
             'targets [m] | time to paper error, reached and kept [s] |', '|---|---|---|---|---|---|---|']
    rows = []
    for learner in args.learners:
        p = plain(args.task, learner, args.samples, 0)
        print(f'[bench] {learner} plain: {p["samples_per_s"]:.0f}/s', flush=True)
        res = {'plain': p}
        for way in ('in-process', 'arm process', 'processes'):
            out = os.path.join('runs', 'bench', f"{args.task}-{learner}-{way.replace(' ', '_')}")
            res[way] = live(args.task, learner, args.samples, 0, way, out)
            print(f'[bench] {learner} {way}: {res[way]["samples_per_s"]:.0f}/s', flush=True)
        for way, r in res.items():
            ratio = 1.0 if way == 'plain' else p['samples_per_s'] / r['samples_per_s']
            reach = r.get('reach_paper_s')
            rows.append({'learner': learner, 'way': way, 'samples_per_s': r['samples_per_s'], 'overhead': ratio,
                         'wall_s': r['wall_s'], 'train_m': r['train_m'], 'reach_paper_s': reach})
            lines.append(f'| {learner} | {way} | {r["samples_per_s"]:.0f} | {"1" if way == "plain" else f"{ratio:.2f}"} | '
                         f'{r["wall_s"]:.1f} | {r["train_m"]:.2e} | {"-" if reach is None else f"{reach:.1f}"} |')
    from isl_ros.results import write_result
    name = 'learning' if args.task == '2r_6x3' else f'learning_{args.task}'
    table = '\n'.join(lines)
    write_result(os.path.join(args.out, name), {'task': args.task, 'samples': args.samples}, rows,
                 command=command, title=f'Learning throughput, {args.task}, {args.samples} samples', table=table,
                 notes=f'Machine: {machine()}.')
    print(table)


if __name__ == '__main__':
    sys.path.insert(0, os.path.join(HERE, '..'))
    main()
