"""``ros2 run isl_ros fit --bag DIR --out OUT``: learn Ĝ offline from any robot's rosbag.

Reads the ``sensor_msgs/JointState`` stream (``--joint-states``, positions,
velocities and efforts as a ros2_control ``joint_state_broadcaster`` records
them) from a rosbag2 (MCAP or sqlite3), finds the segments where the arm was
still -- every |q̇| below ``--vel-tol`` for ``--dwell`` seconds, judged on the
header stamps -- and takes one static pair from each (mean q, mean effort).
It fits the learner to them and writes into OUT:

* ``model.npz`` -- the same model file ``learn`` writes (``evaluate``, the
  learner node's ``model_path`` and the compensator load it);
* ``fit.json`` and ``report.md`` -- pairs found, used and rejected (and why),
  fit residual RMS per joint, held-out residual; ``coverage.png`` -- where the
  pairs lie in the joint ranges; ``pairs.csv``.

A bag it cannot use (no such topic, no efforts, joints renamed half-way, NaN
values, too few static pairs for the learner) stops it with a message and
exit code 2, and no model is written.
"""
import argparse
import os
import sys
import time

import numpy as np

from isl_ros.static_pairs import DEFAULT_DWELL, DEFAULT_VEL_TOL


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog='ros2 run isl_ros fit', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--bag', required=True, help='rosbag2 directory (MCAP or sqlite3)')
    ap.add_argument('--out', required=True, help='output directory')
    ap.add_argument('--learner', default='trig', choices=['trig', 'llm'], help='default trig (exact for rigid arms)')
    ap.add_argument('--joint-states', default='/joint_states', metavar='TOPIC', help='default /joint_states')
    ap.add_argument('--joints', nargs='+', default=None, metavar='NAME',
                    help="joints to use, in this order (default: the first message's); others are ignored")
    ap.add_argument('--vel-tol', type=float, default=DEFAULT_VEL_TOL, help=f'still: every |q̇| below this [rad/s] '
                    f'(default {DEFAULT_VEL_TOL:g})')
    ap.add_argument('--dwell', type=float, default=DEFAULT_DWELL, help=f'still for at least this long [s] '
                    f'(default {DEFAULT_DWELL:g})')
    ap.add_argument('--pos-tol', type=float, default=None, help='also: no joint drifts more than this from the '
                    'segment mean [rad] (default: not checked)')
    ap.add_argument('--skip-bad', action='store_true', help='drop states with NaN/inf or missing values (each ends '
                    'a still segment; they are counted) instead of refusing the bag')
    ap.add_argument('--min-pairs', type=int, default=0, help='pairs needed (default: trig 3^n, llm n+1)')
    ap.add_argument('--holdout', type=float, default=0.2, help='fraction of pairs held out for the check (default 0.2)')
    ap.add_argument('--seed', type=int, default=0, help='seed of the held-out split')
    ap.add_argument('--robot', default='', help='robot name stored in the model (2r/3r/4r: also its joint limits)')
    ap.add_argument('--urdf', default='', help='URDF of the robot: joint limits for the report and --limit-margin')
    ap.add_argument('--limit-margin', type=float, default=0.01, help='with limits known: reject pairs this close to '
                    'a joint limit [rad] (the limit, not gravity, may hold the arm there)')
    ap.add_argument('--radius', type=float, default=0.3, help='llm: prototype radius [rad] (default 0.3)')
    ap.add_argument('--prior', type=float, default=1e-12, help='trig: ridge prior (default 1e-12)')
    ap.add_argument('--quiet', action='store_true', help='plain progress lines')
    args = ap.parse_args(argv)
    if not (args.vel_tol > 0 and args.dwell >= 0 and 0 <= args.holdout < 1 and args.limit_margin >= 0):
        ap.error('need --vel-tol > 0, --dwell >= 0, 0 <= --holdout < 1, --limit-margin >= 0')
    return args


class BadInput(Exception):
    """Stops ``fit`` with exit code 2 (the message is printed)."""


def _limits(args, names):
    """(lower, upper, robot name) from --robot/--urdf by joint name, or (None, None, --robot)."""
    if not (args.urdf or args.robot):
        return None, None, ''
    from isl_ros.sim.robots import ROBOTS, load_spec
    if not args.urdf and args.robot not in ROBOTS:
        return None, None, args.robot
    try:
        spec = load_spec(robot=None if args.urdf else args.robot, urdf=args.urdf or None)
    except ValueError as exc:
        raise BadInput(f'--robot/--urdf: {exc}') from None
    missing = [n for n in names if n not in spec.joint_names]
    if missing:
        raise BadInput(f'the bag has joints {names}, robot {spec.name} has {list(spec.joint_names)}')
    idx = [list(spec.joint_names).index(n) for n in names]
    return spec.lower[idx], spec.upper[idx], args.robot or spec.name


def find_pairs(js, args, lower, upper):
    """Static pairs of the recording -> (pairs kept, rejected: reason -> count, still segments found)."""
    from isl_ros.static_pairs import static_pairs
    pairs, rep = static_pairs(js.t, js.Q, js.QD, js.TAU, vel_tol=args.vel_tol, dwell=args.dwell,
                              pos_tol=args.pos_tol)
    rejected = {'still too short (< dwell)': rep['short'],
                'states with NaN/inf or missing values': rep['non_finite'],
                'stamps going back (segment restarted)': rep['time_resets']}
    if lower is not None:
        near = [p for p in pairs if np.any(p.q <= lower + args.limit_margin) or np.any(p.q >= upper - args.limit_margin)]
        rejected[f'at a joint limit (within {args.limit_margin:g} rad)'] = len(near)
        pairs = [p for p in pairs if p not in near]
    still = sum(p.count for p in pairs)
    rejected['states moving or between segments (not a pair)'] = int(len(js.t) - rep['non_finite'] - still)
    return pairs, {k: int(v) for k, v in rejected.items() if v}, rep['segments']


def _meta(args, js, robot, pairs, fit):
    from isl_ros.sst import SST
    tau = np.array([p.tau for p in pairs])
    try:
        sst = SST(tau).points.tolist()          # the static torques span the SST estimate
    except ValueError:
        sst = None
    return {'robot': robot, 'task': '', 'joint_names': js.names, 'n_joints': js.n, 'samples_applied': fit.n_pairs,
            'last_seq': None, 'learner': args.learner, 'sst': sst, 'relations': [],
            'fit': {'bag': os.path.abspath(args.bag), 'topic': args.joint_states, 'pairs': fit.n_pairs}}


def run(args):
    from isl_ros.joint_state_bag import JointStateError, read_joint_states
    from isl_ros.offline_fit import TooFewPairs, fit_pairs
    from isl_ros.progress import Progress
    t0 = time.monotonic()
    with Progress(desc='fit: reading', unit='msgs', quiet=args.quiet) as bar:
        try:
            js = read_joint_states(args.bag, args.joint_states, joints=args.joints, skip_bad=args.skip_bad,
                                   progress=lambda done, total: bar.set(done, total=total))
        except JointStateError as exc:
            raise BadInput(str(exc)) from None
    lower, upper, robot = _limits(args, js.names)
    pairs, rejected, found = find_pairs(js, args, lower, upper)
    hyper = {'radius': args.radius} if args.learner == 'llm' else {'prior': args.prior}
    Q, TAU = np.array([p.q for p in pairs]).reshape(-1, js.n), np.array([p.tau for p in pairs]).reshape(-1, js.n)
    try:
        fit = fit_pairs(Q, TAU, args.learner, holdout=args.holdout, seed=args.seed,
                        minimum=args.min_pairs or None, **hyper)
    except TooFewPairs as exc:
        why = ', '.join(f'{k}: {v}' for k, v in rejected.items()) or 'none'
        raise BadInput(f'{exc} ({found} still segments; rejected: {why}). Record more still phases, or relax '
                       '--vel-tol / --dwell') from None
    return js, pairs, found, rejected, fit, robot, lower, upper, time.monotonic() - t0


def write_outputs(args, js, pairs, found, rejected, fit, robot, lower, upper, wall):
    from isl_ros.fit_report import coverage_plot, write_pairs_csv, write_report
    os.makedirs(args.out, exist_ok=True)
    model_path = os.path.join(args.out, 'model.npz')
    if os.path.exists(model_path):
        os.replace(model_path, model_path + '.previous')
    fit.model.save(model_path, meta=_meta(args, js, robot, pairs, fit))
    finite = js.Q[np.all(np.isfinite(js.Q), axis=1)]
    lo = lower if lower is not None else finite.min(axis=0) - 0.05
    hi = upper if upper is not None else finite.max(axis=0) + 0.05
    coverage_plot(os.path.join(args.out, 'coverage.png'), js.names, js.Q, fit_q(pairs, js.n), lo, hi,
                  f'{len(pairs)} static pairs from {os.path.basename(os.path.abspath(args.bag))}')
    write_pairs_csv(os.path.join(args.out, 'pairs.csv'), js.names, pairs)
    summary = {'bag': os.path.abspath(args.bag), 'topic': args.joint_states, 'joint_names': js.names,
               'states': js.report['messages'], 'stamps': js.report['stamps'],
               'velocities': js.report['velocities'], 'reordered': js.report['reordered'],
               'other_joints': js.report['other_joints'],
               'bad_states': js.report['bad_states'], 'pairs_found': found,
               'pairs_used': fit.n_pairs, 'rejected': rejected, 'learner': args.learner, 'robot': robot,
               'residual_rms': fit.residual_rms.tolist(),
               'holdout_rms': None if fit.holdout_rms is None else fit.holdout_rms.tolist(),
               'n_holdout': fit.n_holdout, 'holdout_note': fit.holdout_note, 'model': os.path.abspath(model_path),
               'joint_range': {'lower': np.asarray(lo).tolist(), 'upper': np.asarray(hi).tolist(),
                               'from': 'robot limits' if lower is not None else 'recording'},
               'options': {'vel_tol': args.vel_tol, 'dwell': args.dwell, 'pos_tol': args.pos_tol,
                           'holdout': args.holdout, 'seed': args.seed, 'skip_bad': args.skip_bad},
               'wall_s': wall}
    write_report(args.out, summary)
    return summary


def fit_q(pairs, n):
    return np.array([p.q for p in pairs]).reshape(-1, n)


def main(argv=None):
    args = parse_args(argv)
    try:
        result = run(args)
    except BadInput as exc:
        print(f'fit: {exc}', file=sys.stderr)
        return 2
    s = write_outputs(args, *result)
    res = ', '.join(f'{v:.3g}' for v in s['residual_rms'])
    held = 'not measured' if s['holdout_rms'] is None else ', '.join(f'{v:.3g}' for v in s['holdout_rms'])
    print(f"fit: {s['pairs_used']} static pairs from {s['states']} joint states; residual RMS [{res}] Nm, "
          f"held-out [{held}] Nm; wrote {s['model']} and {os.path.join(args.out, 'report.md')}")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
