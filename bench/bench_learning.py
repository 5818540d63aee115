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
rate divided by the live graph's.  The plain loop learns with the learner the
learner node builds from its defaults (change detection on, as in the graph:
``node_hyper``); a second plain run without change detection is the yardstick
the tables before 2026-12-16 used (its column: "vs. plain without change detection").  Also: wall-clock time until the training
error over all targets reaches the paper's Table 1 figure and stays there (a
second live run, with a learning curve every samples/20).  Writes
bench/results/learning.{json,md}.

``--before REF`` runs the live ways also with the code of git revision REF (exported to a
temporary directory), side by side with this tree, and ``--repeat K`` runs everything K
times interleaved (median and range): how the one-way sample flow (issue 16) was measured
(bench/results/learning_flow_*.{json,md}).

    python bench/bench_learning.py [--samples 5000] [--learners trig llm]
    python bench/bench_learning.py --task 3r_17x11 --samples 3000 --before main --repeat 3 --no-curve
"""
import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))
# one BLAS thread in the plain loop as in the nodes it is compared with (isl_ros/__init__.py sets it
# before numpy loads; the live runs, this tree's and a --before tree's, inherit it)
import isl_ros  # noqa: E402,F401


def machine():
    """The machine line of the tables (isl_ros.results owns it)."""
    from isl_ros.results import machine_text
    return machine_text()


def node_hyper(robot, learner, change_detection=True):
    """The learner the learner node builds from its parameter defaults (``nodes/learner.py``'s PARAMS
    and ``core_config``) plus the published runs' LLM parameters: the plain loop learns with exactly
    the learner the live graph runs (change detection included, the node's default).  With
    ``change_detection`` false: the same without it (the yardstick before 2026-12-16)."""
    from isl_ros import defaults
    from isl_ros.nodes.learner import PARAMS, core_config
    from isl_ros.ros.params import Config
    cfg = Config({p.name: p.default for p in PARAMS})
    cfg.update(learner=learner, change_detection=change_detection, **defaults.learner_params(robot, learner))
    return core_config(cfg).hyper


def plain(task_name, learner, samples, seed, change_detection=True):
    from isl_ros import reference_loop as plain_loop
    from isl_ros.evaluation import Evaluator
    from isl_ros.sim.arm_sim import ArmSim
    from isl_ros.sim.robots import load_spec
    from isl_ros.targets import TABLE1, task_targets
    task = TABLE1[task_name]
    spec = load_spec(task.robot)
    ev = Evaluator(spec)
    ts = task_targets(task, spec)
    hyper = node_hyper(spec.name, learner, change_detection)      # the learner node's learner
    model, S, st = plain_loop.run(spec, ArmSim(spec), ts.train_q, learner=learner, max_samples=samples,
                                  sst_samples=200, seed=seed, hyper=hyper)
    n_babble = len(S) - 200          # the first 200 samples come from the SST exploration
    res = ev.evaluate_targets(model.predict, ts.train_q, 'train')      # every target counts
    ev.close()
    return {'samples_per_s': n_babble / st['babble_wall_s'], 'wall_s': st['wall_s'],
            'train_m': res['task_rmse_m'], 'train_outcome': res['summary']}


WAYS = ('in-process', 'arm process', 'processes')
PLAIN0 = 'plain, no change detection'


def _learn(task_name, learner, samples, seed, way, out, eval_every, code=None):
    """One ``learn`` run; ``code`` a directory holding another revision's tree to run instead of this one."""
    cmd = [sys.executable, '-m', 'isl_ros.tools.learn', '--task', task_name,
           '--robot', task_name.split('_')[0], '--learner', learner, '--max-samples', str(samples),
           '--seed', str(seed), '--out', os.path.abspath(out), '--quiet', '--sst-samples', '200',
           '--eval-every', str(eval_every)]
    cmd += {'in-process': ['--in-process'], 'arm process': ['--arm-process'], 'processes': []}[way]
    if learner == 'llm':                 # the same LLM parameters as the plain loop (isl_ros.defaults)
        from isl_ros import defaults
        h = defaults.llm_hyper(task_name.split('_')[0])
        cmd += [a for k in ('radius', 'sigma', 'local_fit') for a in ('--param', f'learner.{k}:={h[k]}')]
    env = None if code is None else dict(os.environ, PYTHONPATH=code)
    t0 = time.monotonic()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env, cwd=code)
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


def live(task_name, learner, samples, seed, way, out, curve=True, code=None):
    """Two runs: one for the rate (no learning-curve evaluation while babbling, as in the
    plain loop), one with a learning curve for the time to the paper's error (``curve``)."""
    m, _, wall = _learn(task_name, learner, samples, seed, way, out, samples, code)
    # babbling-phase rate: samples after the SST phase over the babbling wall time
    rate = float(m['run']['babbler'].get('samples_per_s', 'nan'))
    reach = None
    if curve:
        mc, rows, _ = _learn(task_name, learner, samples, seed, way, out + '-curve', max(1, samples // 20), code)
        reach = time_to_reach(rows, mc['paper']['train_m'])
    return {'samples_per_s': rate, 'wall_s': wall, 'train_m': m['task_rmse_m'], 'reach_paper_s': reach,
            'paper_m': m['paper']['train_m']}


def export_revision(ref, where):
    """The tree of git revision ``ref`` in ``where`` (to run 'before' side by side); its commit."""
    root = os.path.dirname(HERE)
    commit = subprocess.run(['git', '-C', root, 'rev-parse', ref], check=True, capture_output=True,
                            text=True).stdout.strip()
    archive = subprocess.Popen(['git', '-C', root, 'archive', commit], stdout=subprocess.PIPE)
    subprocess.run(['tar', '-x', '-C', where], stdin=archive.stdout, check=True)
    archive.wait()
    return commit


def _spread(values, fmt):
    import numpy as np
    v = np.asarray(values, dtype=float)
    med = fmt.format(float(np.median(v)))
    return med if len(v) == 1 else f'{med} ({fmt.format(v.min())}-{fmt.format(v.max())})'


def measure(args, learner, versions):
    """Every version and way ``args.repeat`` times, interleaved with the plain loop: rows of rates."""
    out = {('plain', 'plain'): []}
    for rep in range(args.repeat):
        p = plain(args.task, learner, args.samples, 0)
        p0 = plain(args.task, learner, args.samples, 0, change_detection=False)
        out[('plain', 'plain')].append(dict(p, plain_rate=p['samples_per_s'], plain0_rate=p0['samples_per_s']))
        out.setdefault(('plain', PLAIN0), []).append(dict(p0, plain_rate=p['samples_per_s'],
                                                          plain0_rate=p0['samples_per_s']))
        print(f'[bench] {learner} plain #{rep + 1}: {p["samples_per_s"]:.0f}/s '
              f'(without change detection {p0["samples_per_s"]:.0f}/s)', flush=True)
        for version, code in versions:
            for way in args.ways:
                run_dir = os.path.join('runs', 'bench', f"{args.task}-{learner}-{version}-{way.replace(' ', '_')}")
                r = live(args.task, learner, args.samples, 0, way, run_dir, curve=not args.no_curve, code=code)
                r['plain_rate'], r['plain0_rate'] = p['samples_per_s'], p0['samples_per_s']
                out.setdefault((version, way), []).append(r)
                print(f'[bench] {learner} {version} {way} #{rep + 1}: {r["samples_per_s"]:.0f}/s '
                      f'({p["samples_per_s"] / r["samples_per_s"]:.2f}x the plain loop)', flush=True)
    return out


def table(args, results, versions):
    import numpy as np
    v_col = len(versions) > 1
    head = '| learner | way |' + (' code |' if v_col else '') + (
        ' babbling samples/s | ROS overhead (plain ÷ live) | vs. plain without change detection |'
        ' wall [s] | training error, all targets [m] | time to paper error, reached and kept [s] |')
    lines = [head, '|' + '---|' * (head.count('|') - 1)]
    rows = []
    for learner, res in results.items():
        for (version, way), runs in res.items():
            rates = [r['samples_per_s'] for r in runs]
            ratios = [r['plain_rate'] / r['samples_per_s'] for r in runs]
            ratios0 = [r['plain0_rate'] / r['samples_per_s'] for r in runs]
            reach = [r['reach_paper_s'] for r in runs if r.get('reach_paper_s') is not None]
            rows.append({'learner': learner, 'way': way, 'code': version, 'samples_per_s': rates,
                         'overhead': ratios, 'overhead_vs_plain_without_detection': ratios0, 'wall_s': [r['wall_s'] for r in runs],
                         'train_m': [r['train_m'] for r in runs], 'reach_paper_s': reach or None,
                         'median_samples_per_s': float(np.median(rates)), 'median_overhead': float(np.median(ratios))})
            cells = [learner, way] + ([version] if v_col else []) + [
                _spread(rates, '{:.0f}'), _spread(ratios, '{:.2f}'), _spread(ratios0, '{:.2f}'),
                _spread([r['wall_s'] for r in runs], '{:.1f}'), f"{runs[0]['train_m']:.2e}",
                '-' if not reach else _spread(reach, '{:.1f}')]
            lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines), rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--samples', type=int, default=5000)
    ap.add_argument('--task', default='2r_6x3')
    ap.add_argument('--learners', nargs='*', default=['trig', 'llm'])
    ap.add_argument('--ways', nargs='*', default=list(WAYS), choices=WAYS)
    ap.add_argument('--repeat', type=int, default=1, help='run everything this many times, interleaved; '
                    'the table shows the median and (the range)')
    ap.add_argument('--before', metavar='REF', help='also run the live ways with the code of this git revision '
                    '(e.g. main; or a directory holding a tree), side by side with this tree: rows "before" and '
                    '"after"')
    ap.add_argument('--no-curve', action='store_true', help='skip the learning-curve run (time to paper error)')
    ap.add_argument('--name', default='', help='result file name (default learning[_TASK], learning_flow_TASK '
                    'with --before)')
    ap.add_argument('--out', default=os.path.join(HERE, 'results'))
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    command = 'python bench/bench_learning.py ' + ' '.join(argv if argv is not None else sys.argv[1:])
    with tempfile.TemporaryDirectory(prefix='isl_before_') as tree:
        versions = [('after', None)] if args.before else [('this', None)]
        commit = None
        if args.before and os.path.isdir(args.before):       # a tree (an experiment), not a revision
            commit, tree = 'tree ' + os.path.abspath(args.before), os.path.abspath(args.before)
            versions.insert(0, ('before', tree))
        elif args.before:
            commit = export_revision(args.before, tree)
            versions.insert(0, ('before', tree))
        results = {learner: measure(args, learner, versions) for learner in args.learners}
    text, rows = table(args, results, versions)
    from isl_ros.results import write_result
    name = args.name or ('learning' if args.task == '2r_6x3' else f'learning_{args.task}')
    if args.before and not args.name:
        name = f'learning_flow_{args.task}'
    notes = f'Machine: {machine()}.'
    if args.before:
        notes += (f'  "before" = the code of `{args.before}` ({commit[:10]}), run from an exported copy of that '
                  'tree; "after" = this tree; the plain loop is the same in both.')
    if args.repeat > 1:
        notes += (f'  Each figure: the median of {args.repeat} runs (range in parentheses), interleaved in '
                  'time; each overhead divides the plain loop of the same repetition.')
    write_result(os.path.join(args.out, name), {'task': args.task, 'samples': args.samples, 'repeat': args.repeat,
                                                'before': commit}, rows, command=command,
                 title=f'Learning throughput, {args.task}, {args.samples} samples', table=text, notes=notes)
    print(text)


if __name__ == '__main__':
    sys.path.insert(0, os.path.join(HERE, '..'))
    main()
