"""Robot time of learning through the standard topics alone (issue 12 §2, §2b).

Runs ``learn --interface standard`` (the pybullet arm with ``sim_services`` false, in lockstep
with the commands) for the 2R and 3R with ``trig`` and the 2R with the LLM, and
``learn --interface standard --external`` against the Pinocchio arm (``tests/support/pin_arm.py``,
another process, its masses ``--mass-scale`` times the URDF's, which is all the learning side
gets).  Reports per run: samples, ``robot_time_s`` (the sim seconds the arm spent learning: what
a real arm would need), the open-loop task error over every target, and for the external run
the compensator's closed-loop hold error over every target (max/rms, failures counted).

    python bench/standard_robot_time.py            # writes bench/results/standard_robot_time.{json,md}
    python bench/standard_robot_time.py --only external

Budgets are short (see RUNS): the point is the robot time per sample and that the external path
holds the arm, not the paper's budgets.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from bench_learning import machine  # noqa: E402

RTF = 40.0
# name: (learn arguments, external?)
RUNS = {
    '2r_trig': (['--robot', '2r', '--learner', 'trig', '--max-samples', '40', '--sst-samples', '12'], False),
    '3r_trig': (['--robot', '3r', '--task', '3r_6x5x1.8', '--learner', 'trig', '--max-samples', '40',
                 '--sst-samples', '24'], False),
    '2r_llm': (['--robot', '2r', '--learner', 'llm', '--max-samples', '300', '--sst-samples', '50'], False),
    'external': (['--urdf', 'sim/urdf/2r.urdf', '--learner', 'trig', '--max-samples', '60', '--sst-samples', '12'],
                 True),
}


def _env(domain):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


def run_one(name, out, domain, mass_scale):
    args, external = RUNS[name]
    cmd = [sys.executable, '-m', 'isl_ros.tools.learn', '--interface', 'standard', '--quiet', '--out', out, *args]
    arm = None
    if external:
        arm_cmd = [sys.executable, 'tests/support/pin_arm.py', '--ros-args', '-p', 'urdf:=sim/urdf/2r.urdf',
                   '-p', f'mass_scale:={mass_scale}', '-p', f'real_time_factor:={RTF}', '-p', 'lockstep:=true']
        arm = subprocess.Popen(arm_cmd, cwd=ROOT, env=_env(domain), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
        cmd += ['--external']
    else:
        cmd += ['--in-process', '--real-time-factor', str(RTF), '--param', 'arm.lockstep:=true']
    print('[bench]', ' '.join(cmd[1:]), flush=True)
    t0 = time.monotonic()
    try:
        r = subprocess.run(cmd, cwd=ROOT, env=_env(domain), capture_output=True, text=True, timeout=1800)
    finally:
        if arm is not None:
            arm.terminate()
            arm.wait(10)
    wall = time.monotonic() - t0
    row = {'name': name, 'command': ' '.join(['python'] + cmd[1:]), 'returncode': r.returncode, 'wall_s': wall}
    if external:
        row['arm_command'] = ' '.join(['python'] + arm_cmd[1:])
    path = os.path.join(out, 'metrics.json')
    if r.returncode != 0 or not os.path.exists(path):
        row['error'] = (r.stdout + r.stderr)[-3000:]
        return row
    m = json.load(open(path))
    row.update({k: m.get(k) for k in ('samples', 'robot_time_s', 'task_rmse_m', 'test_task_rmse_m', 'task_max_m',
                                      'test_task_max_m', 'meets_paper', 'evaluation_robot_time_s')})
    row['learning'] = m['totals']['learning']
    row['targets'] = {k: {'n': v['n_targets'], 'settled': v.get('settled')} for k, v in m['targets'].items()}
    hold = m.get('compensator_hold')
    if hold:
        row['compensator_hold'] = {k: hold[k] for k in ('kp', 'kd', 'n_targets', 'settled', 'max_err_rad',
                                                         'rms_err_rad', 'median_err_rad')}
    return row


def _f(v, fmt):
    return '-' if v is None else format(v, fmt)


def write_md(result, path):
    lines = ['# Learning through the standard topics: robot time, and an external arm',
             '',
             f"Machine: {result['machine']}.  Command: `{result['command']}`.  Every arm runs in lockstep with "
             f"the commands at up to {RTF:g}x real time (robot time is sim time, what a real arm would spend; "
             'wall time depends on the machine).  Budgets are short: see the samples column.',
             '',
             '| run | samples | robot time [s] | robot s / sample | homings | task RMSE train / test [mm] '
             '| meets Table 1 | wall [s] |',
             '|---|---|---|---|---|---|---|---|']
    for row in result['runs']:
        if 'error' in row:
            last = [x for x in row['error'].splitlines() if x.strip()][-1:] or ['']
            lines.append(f"| {row['name']} | failed (exit {row['returncode']}): {last[0][-200:]} | | | | | | |")
            continue
        n = row['samples'] or 1
        lines.append(f"| {row['name']} | {row['samples']} | {row['robot_time_s']:.0f} | "
                     f"{row['robot_time_s'] / n:.1f} | {row['learning']['homings']} | "
                     f"{_f(row['task_rmse_m'] and row['task_rmse_m'] * 1e3, '.3f')} / "
                     f"{_f(row['test_task_rmse_m'] and row['test_task_rmse_m'] * 1e3, '.3f')} | "
                     f"{row['meets_paper']} | {row['wall_s']:.0f} |")
    for row in result['runs']:
        h = row.get('compensator_hold')
        if not h:
            continue
        lines += ['', f"External arm (`{row['arm_command']}`, masses {result['mass_scale']}x the URDF's): "
                      f"open-loop task error over all targets: train {row['task_rmse_m'] * 1e3:.4f} mm RMSE "
                      f"(max {row['task_max_m'] * 1e3:.4f}), test {row['test_task_rmse_m'] * 1e3:.4f} mm "
                      f"(max {row['test_task_max_m'] * 1e3:.4f}); targets {row['targets']}.  "
                      f"The compensator's hold (Kp {h['kp']:g} Nm/rad, Kd {h['kd']:g}) at all "
                      f"{h['n_targets']} targets: {h['settled']} settled, error max {h['max_err_rad'] * 1e3:.4f} mrad, "
                      f"rms {h['rms_err_rad'] * 1e3:.4f} mrad (a target that did not settle counts with its error "
                      f"where it ended).  Evaluation robot time {row['evaluation_robot_time_s']:.0f} s."]
    with open(path, 'w') as f:
        f.write('\n'.join(lines) + '\n')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--only', nargs='*', choices=list(RUNS), help='these runs only')
    ap.add_argument('--mass-scale', type=float, default=1.3, help="the Pinocchio arm's masses / the URDF's")
    ap.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', '0') or 0))
    args = ap.parse_args(argv)
    runs = []
    with tempfile.TemporaryDirectory(prefix='standard_rt_') as tmp:
        for name in args.only or list(RUNS):
            runs.append(run_one(name, os.path.join(tmp, name), args.domain, args.mass_scale))
            print('[bench]', json.dumps({k: v for k, v in runs[-1].items() if k != 'command'}, default=str)[:400],
                  flush=True)
    path = os.path.join(HERE, 'results', 'standard_robot_time.json')
    if args.only and os.path.exists(path):         # these runs again: the others stay as they were measured
        done = {r['name']: r for r in json.load(open(path))['runs']}
        done.update({r['name']: r for r in runs})
        runs = [done[k] for k in RUNS if k in done]
    result = {'machine': machine(), 'command': 'python bench/standard_robot_time.py',
              'mass_scale': args.mass_scale, 'rtf': RTF, 'runs': runs}
    os.makedirs(os.path.join(HERE, 'results'), exist_ok=True)
    with open(path, 'w') as f:
        json.dump(result, f, indent=2, default=float)
    write_md(result, os.path.join(HERE, 'results', 'standard_robot_time.md'))
    print(open(os.path.join(HERE, 'results', 'standard_robot_time.md')).read())


if __name__ == '__main__':
    main()
