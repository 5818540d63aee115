"""``learn --arms K``: how much faster a fleet of K arms teaches one model than one arm does.

Runs ``python -m isl_ros.tools.learn --arms K --interface standard --real-time-factor X ...``
(every node its own process, as ``ros2 run isl_ros learn`` starts them) for each K and seed, the
K's of one seed one after the other (side by side in one run of this script), on this shell's
``ROS_DOMAIN_ID``.  The arms are driven through the standard topics alone (``joint_states``,
``effort_controller/commands``), so every sample costs the arm physical settling time at the
fixed real-time factor, as on a real robot: the arm is the bottleneck while the CPU keeps up.

Per run: samples per robot-second (samples / the robot time all arms spent), the fleet's
samples per wall second while babbling (first to last sample), the wall time and the samples
to the Table 1 error (the first learning-curve point with the task RMSE over all training AND
all testing targets at or under the row's paper figures), from the first sample and from the
start of ``learn``, the arms' achieved real-time factor and the CPU seconds the run took
(all its processes).  Speed-ups are against K = 1 of the same seed.

    python bench/fleet.py                                  # K = 1, 2, 4, 8, seeds 0 1 (about 12 min)
    python bench/fleet.py --arms 1 2 --seeds 0 --out /tmp/fleet

Writes ``NAME.json``/``.md`` (isl_ros.results) and ``NAME.png`` to ``--out`` (``--name``, default
``fleet``); the runs stay in ``--work``.
"""
import argparse
import csv
import json
import os
import resource
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
from isl_ros.results import command_line, write_result  # noqa: E402
from isl_ros.targets import TABLE1  # noqa: E402


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--arms', nargs='+', type=int, default=[1, 2, 4, 8])
    ap.add_argument('--seeds', nargs='+', type=int, default=[0, 1])
    ap.add_argument('--robot', default='2r')
    ap.add_argument('--task', default='2r_6x3')
    ap.add_argument('--learner', default='trig')
    ap.add_argument('--rtf', type=float, default=5.0, help='real-time factor of every arm (default 5)')
    ap.add_argument('--per-arm', type=int, default=20, help='samples per arm (budget = K x this; default 20)')
    ap.add_argument('--budgets', nargs='+', default=['shared'], choices=['shared', 'per-arm'],
                    help="learn's --fleet-budget for K > 1, each side by side (default shared: every arm babbles until "
                         "the learner has the K x --per-arm total; per-arm: each arm its share, the run ends with the "
                         "slowest)")
    ap.add_argument('--sst-samples', type=int, default=10, help='valid torques of each arm\'s SST (default 10)')
    ap.add_argument('--eval-every', type=int, default=1)
    ap.add_argument('--timeout', type=float, default=400.0, help='seconds per run before it is stopped')
    ap.add_argument('--name', default='fleet', help='result file stem in --out (default fleet)')
    ap.add_argument('--recompute', action='store_true',
                    help="derive the rows of --out/NAME.json again from its runs' directories (no new runs)")
    ap.add_argument('--out', default=os.path.join(HERE, 'results'))
    ap.add_argument('--work', default=os.path.join(ROOT, 'runs', 'bench_fleet'))
    return ap.parse_args(argv)


def learn_argv(args, k, seed, out, budget='shared'):
    return ['--robot', args.robot, '--task', args.task, '--learner', args.learner, '--interface', 'standard',
            '--arms', str(k), '--real-time-factor', f'{args.rtf:g}', '--max-samples', str(args.per_arm * k),
            '--sst-samples', str(args.sst_samples), '--eval-every', str(args.eval_every), '--seed', str(seed),
            '--quiet', '--out', out] + (['--fleet-budget', budget] if k > 1 else [])


def cpu_seconds():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def reached(curve, task):
    """The first curve row (samples, train, test, torque, wall) at or under both paper figures, or None."""
    for row in curve:
        if row[1] <= task.paper_train_m and row[2] <= task.paper_test_m:
            return row
    return None


def one(args, k, seed, budget='shared'):
    """Run ``learn --arms k`` and derive its row."""
    out = os.path.join(args.work, f"{args.name}_k{k}_seed{seed}{'' if budget == 'shared' else '_per_arm'}")
    argv = learn_argv(args, k, seed, out, budget)
    t0, cpu0, load0 = time.monotonic(), cpu_seconds(), os.getloadavg()[0]
    base = {'arms': k, 'seed': seed, 'out': out, 'budget': budget if k > 1 else '-',
            'command': 'ros2 run isl_ros learn ' + ' '.join(a if a != out else os.path.relpath(out, ROOT) for a in argv)}
    try:
        r = subprocess.run([sys.executable, '-m', 'isl_ros.tools.learn', *argv], cwd=ROOT, capture_output=True,
                           text=True, timeout=args.timeout)
    except subprocess.TimeoutExpired:
        return dict(base, failed=f'timeout after {args.timeout:g} s')
    wall = time.monotonic() - t0
    base.update(cpu_s=cpu_seconds() - cpu0, wall_s=wall, loadavg_before=load0, loadavg_after=os.getloadavg()[0])
    base['cpu_cores_busy'] = base['cpu_s'] / wall
    if r.returncode != 0:
        return dict(base, failed=(r.stdout + r.stderr)[-1500:])
    return derive(base, TABLE1[args.task])


def arrival(curve, count):
    """Wall time (after learn started) at which ``count`` samples had arrived, from the curve points."""
    for row in curve:
        if row[0] >= count:
            return row[4]
    return None


def derive(base, task):
    """The row of a finished run (``base['out']``): rates, the error reached, the arms' rtf."""
    out = base['out']
    with open(os.path.join(out, 'metrics.json')) as fh:
        m = json.load(fh)
    with open(os.path.join(out, 'learning_curve.csv')) as fh:
        curve = [[float(x) for x in row] for row in list(csv.reader(fh))[1:]]
    run = m['run']
    first, last = run['first_sample_wall_s'], run['last_sample_wall_s']
    hit = reached(curve, task)
    n, robot_s = int(m['samples']), float(m['robot_time_s'])
    per_arm = run.get('fleet', {}).get('per_arm') or {'arm': {'samples': n, 'robot_time_s': robot_s}}
    half = arrival(curve, n // 2)            # the first half of the samples: every arm still babbling
    return dict(base, samples=n, robot_time_s=robot_s,
                samples_per_robot_s=n / robot_s if robot_s else None,
                samples_per_wall_s=(n - 1) / (last - first) if last and first and last > first else None,
                samples_per_wall_s_first_half=((n // 2 - 1) / (half - first) if half and first and half > first
                                               else None),
                per_arm_samples=[a['samples'] for a in per_arm.values()],
                error_samples=int(hit[0]) if hit else None,
                error_wall_from_first_sample_s=hit[4] - first if hit else None,
                error_wall_from_start_s=hit[4] if hit else None,
                first_sample_wall_s=first, final_train_m=m['task_rmse_m'], final_test_m=m['test_task_rmse_m'],
                rtf_achieved=run.get('arm_rtf_achieved'),
                curve=[[int(c[0]), float(f'{c[1]:.4g}'), float(f'{c[2]:.4g}'), round(c[4] - first, 2)] for c in curve])


def speedups(rows):
    """Per row: throughput and time-to-error ratios against K = 1 of the same seed."""
    base = {r['seed']: r for r in rows if r['arms'] == 1 and 'failed' not in r}
    for r in rows:
        b = base.get(r['seed'])
        if b is None or 'failed' in r:
            continue
        ratio = lambda num, den: num / den if num and den else None          # noqa: E731
        r['speedup_samples_per_wall_s'] = ratio(r['samples_per_wall_s'], b['samples_per_wall_s'])
        r['speedup_samples_per_wall_s_first_half'] = ratio(r['samples_per_wall_s_first_half'],
                                                           b['samples_per_wall_s_first_half'])
        r['speedup_error_from_first_sample'] = ratio(b['error_wall_from_first_sample_s'],
                                                     r['error_wall_from_first_sample_s'])
        r['speedup_error_from_start'] = ratio(b['error_wall_from_start_s'], r['error_wall_from_start_s'])


def fmt(v, spec='.2f'):
    return '-' if v is None else format(v, spec)


def table(rows):
    lines = ['| K | budget | seed | samples (per arm) | samples per robot-s | fleet samples per wall s, all (speed-up) | ... first half '
             '(speed-up) | to the Table 1 error: samples, wall s from the first sample (speed-up), from the start '
             '(speed-up) | arms\' rtf (median / min) | CPU cores busy | load avg | final train / test [m] |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        if 'failed' in r:
            lines.append(f"| {r['arms']} | {r.get('budget', '-')} | {r['seed']} | failed: "
                         f"{r['failed'].strip().splitlines()[-1][:200]} | | | | | | | | |")
            continue
        rtf = r['rtf_achieved'] or {}
        err = ('not reached' if r['error_samples'] is None else
               f"{r['error_samples']}, {r['error_wall_from_first_sample_s']:.1f} s "
               f"({fmt(r.get('speedup_error_from_first_sample'))}x), {r['error_wall_from_start_s']:.1f} s "
               f"({fmt(r.get('speedup_error_from_start'))}x)")
        lines.append(f"| {r['arms']} | {r.get('budget', '-')} | {r['seed']} | {r['samples']} "
                     f"({', '.join(map(str, r['per_arm_samples']))}) | {fmt(r['samples_per_robot_s'], '.3f')} | "
                     f"{fmt(r['samples_per_wall_s'])} ({fmt(r.get('speedup_samples_per_wall_s'))}x) | "
                     f"{fmt(r['samples_per_wall_s_first_half'])} "
                     f"({fmt(r.get('speedup_samples_per_wall_s_first_half'))}x) | {err} | "
                     f"{fmt(rtf.get('median'))} / {fmt(rtf.get('min'))} | {r['cpu_cores_busy']:.2f} | "
                     f"{r['loadavg_before']:.1f} -> {r['loadavg_after']:.1f} | "
                     f"{r['final_train_m']:.2e} / {r['final_test_m']:.2e} |")
    return '\n'.join(lines)


def summary(rows, ks):
    """Median over seeds per K of each speed-up, and whether it meets 0.9 K."""
    import statistics
    out = {}
    groups = sorted({(r['arms'], r.get('budget', '-')) for r in rows} | {(k, '-' if k == 1 else 'shared') for k in ks})
    for k, budget in groups:
        sel = [r for r in rows if (r['arms'], r.get('budget', '-')) == (k, budget) and 'failed' not in r]
        med = lambda key: (statistics.median([r[key] for r in sel if r.get(key) is not None])      # noqa: E731
                           if any(r.get(key) is not None for r in sel) else None)
        out[f"K{k}{'_per_arm' if budget == 'per-arm' else ''}"] = {'runs': len(sel), 'samples_per_robot_s': med('samples_per_robot_s'),
                        'samples_per_wall_s': med('samples_per_wall_s'),
                        'speedup_samples_per_wall_s': med('speedup_samples_per_wall_s'),
                        'samples_per_wall_s_first_half': med('samples_per_wall_s_first_half'),
                        'speedup_samples_per_wall_s_first_half': med('speedup_samples_per_wall_s_first_half'),
                        'speedup_error_from_first_sample': med('speedup_error_from_first_sample'),
                        'speedup_error_from_start': med('speedup_error_from_start'),
                        'goal_0.9K': 0.9 * k}
    return out


def plot(rows, path, task):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for r in rows:
        if 'failed' in r or not r['curve']:
            continue
        t = [max(c[3], 1e-2) for c in r['curve']]
        err = [max(c[1], c[2]) for c in r['curve']]
        a.semilogy(t, err, marker='.', lw=1, color=f"C{[1, 2, 4, 8].index(r['arms']) if r['arms'] in (1, 2, 4, 8) else 5}",
                   ls=('-' if r['seed'] == rows[0]['seed'] else ':') if r.get('budget') != 'per-arm' else '--',
                   label=f"K={r['arms']}{' per-arm' if r.get('budget') == 'per-arm' else ''} seed {r['seed']}")
    a.axhline(max(task.paper_train_m, task.paper_test_m), color='k', ls='--', lw=0.8, label='paper (Table 1)')
    a.set_xlabel('wall time from the first sample [s]')
    a.set_ylabel('task RMSE, all targets (max of train, test) [m]')
    a.set_title(f'{task.name}: error over wall time')
    a.legend(fontsize=7)
    ks = sorted({r['arms'] for r in rows if 'failed' not in r})
    for key, label, off in (('speedup_samples_per_wall_s', 'samples per wall s, all', -0.2),
                            ('speedup_samples_per_wall_s_first_half', 'samples per wall s, first half', 0.0),
                            ('speedup_error_from_first_sample', 'time to the error', 0.2)):
        for budget, marker in (('shared', 'o'), ('per-arm', 'x')):
            vals = [[r[key] for r in rows if r['arms'] == k and r.get(key) is not None
                     and r.get('budget', 'shared') in (budget, '-')] for k in ks]
            if budget == 'per-arm' and not any(v for v in vals[1:]):
                continue
            shift = off + (0.08 if budget == 'per-arm' else 0.0)
            b.scatter([k + shift for k, v in zip(ks, vals) for _ in v], [x for v in vals for x in v], marker=marker,
                      color={'samples per wall s, all': 'C0', 'samples per wall s, first half': 'C1'}.get(label, 'C2'),
                      label=f'{label} ({budget})')
    b.plot(ks, ks, 'k--', lw=0.8, label='K (ideal)')
    b.plot(ks, [0.9 * k for k in ks], 'k:', lw=0.8, label='0.9 K (goal)')
    b.set_xlabel('arms K')
    b.set_ylabel('speed-up against K = 1')
    b.set_title('speed-up (each seed)')
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(args, rows, t0, old=None):
    """Speed-ups, NAME.json/.md and the plot from the rows so far (after every run: a run cut short keeps them)."""
    speedups(rows)
    task = TABLE1[args.task]
    metrics = {'task': args.task, 'learner': args.learner, 'real_time_factor': args.rtf, 'interface': 'standard',
               'budgets': getattr(args, 'budgets', ['per-arm']),
               'per_arm_samples': args.per_arm, 'sst_samples_per_arm': args.sst_samples,
               'paper_train_m': task.paper_train_m, 'paper_test_m': task.paper_test_m,
               'by_K': summary(rows, args.arms), 'wall_s': time.monotonic() - t0}
    if old is not None:
        metrics.update(wall_s=old['metrics']['wall_s'], recomputed_by=command_line())
    out = os.path.join(args.out, args.name)
    write_result(out, metrics, rows=[{k: v for k, v in r.items() if k != 'out'} for r in rows],
                 command=getattr(args, 'command', None),
                 title=f'learn --arms K: a fleet of arms teaching one learner (real-time factor {args.rtf:g})',
                 table=table(rows),
                 notes=(f'Each row: `ros2 run isl_ros learn --arms K --interface standard --real-time-factor {args.rtf:g}` '
                        '(every node its own process; the arms settle physically through joint_states and '
                        'effort_controller/commands, in sim time at the fixed real-time factor).  "To the Table 1 '
                        'error": the first learning-curve point (every '
                        f'{args.eval_every} samples) with the task RMSE over all training and all testing targets at '
                        'or under the paper\'s figures.  Speed-ups against K = 1 of the same seed, measured one after '
                        'the other in this run.  Budget (K > 1, `--fleet-budget`): shared = `--max-samples` K x '
                        f'{args.per_arm} is the fleet\'s total, every arm babbles until the learner has it; per-arm = '
                        f'each arm sends {args.per_arm}, the run ends with the slowest.  CPU cores busy: CPU seconds '
                        'of all the run\'s processes per wall '
                        'second (the machine has 2, shared with other users: see the load average).  Plot: '
                        f'{args.name}.png.'))
    plot(rows, out + '.png', task)


def main(argv=None):
    args = parse_args(argv)
    os.makedirs(args.work, exist_ok=True)
    t0, rows, old = time.monotonic(), [], None
    if args.recompute:                         # the rows of the last run again, from its run directories
        from isl_ros.results import read_result
        old = read_result(os.path.join(args.out, args.name + '.json'))
        args.rtf, args.per_arm, args.sst_samples = (old['metrics'][k] for k in ('real_time_factor', 'per_arm_samples',
                                                                                'sst_samples_per_arm'))
        keep = ('arms', 'seed', 'budget', 'command', 'cpu_s', 'wall_s', 'loadavg_before', 'loadavg_after', 'cpu_cores_busy',
                'failed')
        for r in old['rows']:
            base = {k: r[k] for k in keep if k in r}
            if 'command' in r:
                base['out'] = os.path.join(ROOT, r['command'].split('--out ')[1].split()[0])
            rows.append(base if 'failed' in r else derive(base, TABLE1[args.task]))
        args.command = old['command']
    for seed in ([] if args.recompute else args.seeds):
        for k, budget in [(k, b) for k in args.arms for b in (args.budgets if k > 1 else ['shared'])]:
            rows.append(one(args, k, seed, budget))
            r = rows[-1]
            print(f"[bench] K={k} {budget if k > 1 else ''} seed {seed}: " + (f"failed {r['failed'][-300:]}" if 'failed' in r else
                  f"{r['samples']} samples, {fmt(r['samples_per_wall_s'])}/s wall, error after {r['error_samples']} "
                  f"samples {fmt(r['error_wall_from_first_sample_s'], '.1f')} s, cpu {r['cpu_cores_busy']:.2f} cores, "
                  f"{r['wall_s']:.0f} s"), flush=True)
            report(args, rows, t0)
    report(args, rows, t0, old)
    print(f'[bench] wrote {os.path.join(args.out, args.name)}.{{json,md,png}} in {time.monotonic() - t0:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
