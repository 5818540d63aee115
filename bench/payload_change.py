"""``learn --payload-change`` on the live graph: samples to recover after the arm picks up a payload.

Runs ``python -m isl_ros.tools.learn ... --payload-change SAMPLES:KG`` (the nodes as separate
processes, as ``ros2 run isl_ros learn`` does) for each configuration and seed, on this shell's
``ROS_DOMAIN_ID``, and collects each run's ``metrics.json`` ``adaptation`` block:
``samples_to_recover`` (learning samples after the change until the task RMSE over all training
and all testing targets, judged with the final payload, is back at or under the row's paper
figures; null if never) with its resolution, and the errors before, right after and at the end.

    python bench/payload_change.py                      # every configuration, about 20 minutes
    python bench/payload_change.py --configs 3r_trig --seeds 0 --out /tmp/pc

Writes ``payload_change.json``/``.md`` (isl_ros.results) and ``payload_change_3r.png`` (the 3R trig run
of the first seed, its ``adaptation.png``) to ``--out``; the runs stay in ``--work``.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
from isl_ros.results import write_result  # noqa: E402

# name -> (robot, task, learner, max_samples, change, extra learn arguments, what it shows)
CONFIGS = {
    '3r_trig': ('3r', '3r_17x11', 'trig', 900, '600:0.5', [], 'the goal: 3R, trig, 0.5 kg'),
    '3r_trig_put_down': ('3r', '3r_17x11', 'trig', 900, '600:0', ['--param', 'arm.payload:=0.5'],
                         'learned with 0.5 kg, put down'),
    '3r_trig_no_detection': ('3r', '3r_17x11', 'trig', 900, '600:0.5', ['--param', 'learner.change_detection:=false'],
                             'without change detection'),
    '3r_trig_1kg': ('3r', '3r_17x11', 'trig', 900, '600:1.0', [], '1 kg'),
    '2r_6x3_trig': ('2r', '2r_6x3', 'trig', 600, '300:0.5', [], '2R'),
    '2r_15x12_trig': ('2r', '2r_15x12', 'trig', 600, '300:0.5', [], '2R'),
    '4r_trig': ('4r', '4r_16x16x2.5', 'trig', 1800, '1500:0.5', [], '4R'),
    '2r_15x12_llm': ('2r', '2r_15x12', 'llm', 9000, '5000:0.5', [], "the paper's learner (LLM, exact local fits)"),
}
SEEDED = ('3r_trig',)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--configs', nargs='+', default=list(CONFIGS), choices=list(CONFIGS))
    ap.add_argument('--seeds', nargs='+', type=int, default=[0, 1, 2], help=f'seeds of {SEEDED} (others: the first)')
    ap.add_argument('--out', default=os.path.join(HERE, 'results'))
    ap.add_argument('--work', default=os.path.join(ROOT, 'runs', 'bench_payload_change'))
    return ap.parse_args(argv)


def learn_argv(name, seed, out):
    robot, task, learner, budget, change, extra, _ = CONFIGS[name]
    return ['--robot', robot, '--task', task, '--learner', learner, '--max-samples', str(budget),
            '--payload-change', change, '--seed', str(seed), '--quiet', '--out', out, *extra]


def one(name, seed, args):
    out = os.path.join(args.work, f'{name}_seed{seed}')
    argv = learn_argv(name, seed, out)
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, '-m', 'isl_ros.tools.learn', *argv], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f'{name} seed {seed} failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}')
    with open(os.path.join(out, 'metrics.json')) as fh:
        m = json.load(fh)
    a = m['adaptation']
    return {'config': name, 'what': CONFIGS[name][6], 'seed': seed, 'robot': m['robot'], 'task': m['task'],
            'learner': CONFIGS[name][2],
            'command': 'ros2 run isl_ros learn ' + ' '.join(a if a != out else os.path.relpath(out, ROOT) for a in argv),
            'initial_kg': a['initial_kg'], 'kg': a['kg'], 'requested_after': a['requested_after'],
            'applied_after': a['applied_after'], 'samples_to_recover': a['samples_to_recover'],
            'recovered_between': a['recovered_between'], 'paper_train_m': a['paper']['train_m'],
            'paper_test_m': a['paper']['test_m'],
            'before_train_m': a['before']['train_m'] if a['before'] else None,
            'right_after_train_m': a['right_after']['train_m'] if a['right_after'] else None,
            'final_train_m': m['task_rmse_m'], 'final_test_m': m['test_task_rmse_m'], 'meets_paper': m['meets_paper'],
            'changes_detected': int(m['run']['learner_status'].get('changes_detected', 0) or 0),
            'samples': m['samples'], 'wall_s': time.monotonic() - t0, 'out': out,
            'curve': [[int(c[0]) - a['requested_after'], float(f'{c[1]:.4g}'), float(f'{c[2]:.4g}')]
                      for c in a['curve']]}


def table(rows):
    lines = ['| run | task | learner | payload [kg] | change after | samples to recover (between) | '
             'error before [m] | right after [m] | at the end (train / test) [m] | detections | command |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        rec = 'not reached' if r['samples_to_recover'] is None else \
            f"{r['samples_to_recover']} ({r['recovered_between'][0]}-{r['recovered_between'][1]})"
        lines.append(f"| {r['config']} seed {r['seed']} ({r['what']}) | {r['task']} | {r['learner']} | "
                     f"{r['initial_kg']:g} -> {r['kg']:g} | {r['requested_after']} | {rec} | {r['before_train_m']:.2e} | "
                     f"{r['right_after_train_m']:.2e} | {r['final_train_m']:.2e} / {r['final_test_m']:.2e} | "
                     f"{r['changes_detected']} | `{r['command']}` |")
    return '\n'.join(lines)


def main(argv=None):
    args = parse_args(argv)
    os.makedirs(args.work, exist_ok=True)
    t0 = time.monotonic()
    rows = []
    for name in args.configs:
        for seed in (args.seeds if name in SEEDED else args.seeds[:1]):
            rows.append(one(name, seed, args))
            r = rows[-1]
            print(f"[bench] {name:22s} seed {seed}: recover {r['samples_to_recover']} {r['recovered_between']}, "
                  f"end {r['final_train_m']:.2e} m, {r['wall_s']:.0f} s", flush=True)
    goal = [r for r in rows if r['config'] == '3r_trig']
    metrics = {'goal': '3r_17x11, trig, 0.5 kg: recover within 150 samples',
               'goal_samples_to_recover': [r['samples_to_recover'] for r in goal],
               'goal_met': bool(goal) and all(r['samples_to_recover'] is not None and r['samples_to_recover'] <= 150
                                              for r in goal),
               'wall_s': time.monotonic() - t0}
    out = os.path.join(args.out, 'payload_change')
    write_result(out, metrics, rows=[{k: v for k, v in r.items() if k not in ('out',)} for r in rows],
                 title='learn --payload-change: samples to recover on the live graph', table=table(rows),
                 notes=('Each row: `ros2 run isl_ros learn ... --payload-change SAMPLES:KG` (nodes as processes, the arm '
                        'in real time).  Errors: task RMSE over all training targets (the recovery needs the testing '
                        'targets too), judged with the payload the arm carried; "between": the curve points that '
                        'bracket the recovery.  Plot of the first 3R trig run: payload_change_3r.png.'))
    first = next((r for r in rows if r['config'] == '3r_trig'), None)
    if first is not None:
        shutil.copyfile(os.path.join(first['out'], 'adaptation.png'), os.path.join(args.out, 'payload_change_3r.png'))
    print(f'[bench] wrote {out}.{{json,md}} in {time.monotonic() - t0:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
