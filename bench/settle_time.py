"""How long the evaluation's open-loop settle must wait on the Table 1 targets.

For every Table 1 target (training and testing) of the 2R/3R/4R: place the arm
at q*, command the exact G(q*) plus a torque error of ``--errors`` Nm in
``--directions`` fixed random directions (what a good learned model leaves),
and settle with the evaluation's stillness rule (|qd| < 1e-6 rad/s for 0.2 s)
up to ``--max-time`` sim seconds.  Reports per task the slowest settle, how
many settles a 20 s and a 60 s limit would leave creeping, and how many hit a
joint limit.  Picks ``evaluation.SETTLE_MAX_TIME``.  Writes
``bench/results/settle_time.{json,md}``.

Also the random open-loop-stable targets ``learn --urdf`` is judged on
(``random_stable:2r`` ...), which include weakly stable ones.

    python bench/settle_time.py [--max-time 300] [--errors 1e-3 1e-2 1e-1] [--directions 8]
"""
import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))

from isl_ros import evaluation  # noqa: E402
from isl_ros.results import write_result  # noqa: E402
from isl_ros.sim.arm_sim import ArmSim  # noqa: E402
from isl_ros.sim.ground_truth import GroundTruth  # noqa: E402
from isl_ros.sim.robots import load_spec  # noqa: E402
from isl_ros.targets import TABLE1, task_targets  # noqa: E402


def settle_times(name, errors, directions, max_time, seed=0):
    """Per (target, error, direction): status, settle time [s], smallest stiffness eigenvalue.

    ``name``: a Table 1 row, or 'random_stable:ROBOT' (the evaluation's random stable targets,
    what ``learn --urdf`` is judged on; seed 0).
    """
    robot = name.split(':')[1] if name.startswith('random_stable:') else TABLE1[name].robot
    spec = load_spec(robot)
    gt, sim = GroundTruth(spec), ArmSim(spec)
    if name.startswith('random_stable:'):
        _, ts = evaluation.random_stable_targets(spec, gt, seed=0)
    else:
        ts = task_targets(TABLE1[name], spec)
    Q = np.vstack([ts.train_q, ts.test_q])
    rng = np.random.default_rng(seed)
    U = rng.normal(size=(directions, spec.n))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    out = []
    for i, q in enumerate(Q):
        G = gt.gravity_torque(q)
        k_min = float(gt.stiffness_eigenvalues(q).min())
        for e in errors:
            for u in U:
                sim.reset(q)
                r = sim.settle(G + e * u, vel_tol=evaluation.SETTLE_VEL_TOL, hold_time=evaluation.SETTLE_HOLD_TIME,
                               max_time=max_time)
                out.append({'i': i, 'error_nm': e, 'status': r.status, 'time_s': r.sim_time, 'k_min': k_min})
    gt.close()
    sim.close()
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--tasks', nargs='*', default=list(TABLE1) + [f'random_stable:{r}' for r in ('2r', '3r', '4r')])
    ap.add_argument('--errors', type=float, nargs='*', default=[1e-3, 1e-2, 1e-1], help='torque errors [Nm]')
    ap.add_argument('--directions', type=int, default=8)
    ap.add_argument('--max-time', type=float, default=300.0)
    ap.add_argument('--out', default=os.path.join(HERE, 'results', 'settle_time'))
    a = ap.parse_args(argv)
    rows = []
    for name in a.tasks:
        r = settle_times(name, a.errors, a.directions, a.max_time)
        settled = [x['time_s'] for x in r if x['status'] == 'settled']
        slow = max(r, key=lambda x: x['time_s'] if x['status'] == 'settled' else -1)
        row = {'task': name, 'settles': len(r), 'settled': len(settled),
               'joint_limit': sum(x['status'] == 'joint_limit' for x in r),
               'timeout': sum(x['status'] == 'timeout' for x in r),
               'slowest_settle_s': max(settled, default=float('nan')),
               'slowest_target': slow['i'], 'slowest_target_k_min': slow['k_min'],
               'median_settle_s': float(np.median(settled)) if settled else float('nan'),
               'creeping_at_20s': sum(x['status'] != 'joint_limit' and (x['status'] == 'timeout' or x['time_s'] > 20)
                                      for x in r),
               'creeping_at_60s': sum(x['status'] != 'joint_limit' and (x['status'] == 'timeout' or x['time_s'] > 60)
                                      for x in r),
               'smallest_k_min': min(x['k_min'] for x in r)}
        rows.append(row)
        print(row, flush=True)
    t1 = [r for r in rows if not r['task'].startswith('random_stable:')]
    rnd = [r for r in rows if r['task'].startswith('random_stable:')]
    metrics = {'max_time_s': a.max_time, 'errors_nm': a.errors, 'directions': a.directions,
               'evaluation_settle_max_time_s': evaluation.SETTLE_MAX_TIME}
    for label, part in (('table1', t1), ('random_stable', rnd)):
        if part:
            metrics[label] = {'slowest_settle_s': max(r['slowest_settle_s'] for r in part),
                              'creeping_at_20s': sum(r['creeping_at_20s'] for r in part),
                              'creeping_at_60s': sum(r['creeping_at_60s'] for r in part),
                              'timeout_at_max_time': sum(r['timeout'] for r in part),
                              'settles': sum(r['settles'] for r in part)}
    notes = ('Exact G plus a torque error (Nm) in fixed random directions at every Table 1 target; settle until '
             '|qd| < 1e-6 rad/s for 0.2 s.  creeping_at_T: settles not still after T sim seconds (joint-limit '
             'hits excluded).  k_min: smallest eigenvalue of the symmetric part of dG/dq [Nm/rad].')
    write_result(a.out, metrics, rows, title='Settle time of the evaluation on the Table 1 targets', notes=notes)
    print(metrics)


if __name__ == '__main__':
    main()
