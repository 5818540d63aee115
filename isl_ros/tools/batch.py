"""``ros2 run isl_ros batch``: batch learning with lattice sampling (paper Sec. V-B-3).

Configurations from a rank-1 lattice (``isl_ros.lattice``) over the joint range
(or, with ``--symmetries``, over the BCTS restricted to the joint range) are
held by the arm node's PD hold (``/arm/hold_request``, 64 rows per message);
each reply is a measured static pair (q, tau).  Seeded Gaussian noise
(``--noise``, default 0.2 Nm) is added to the torques; with ``--symmetries`` the
noisy BCTS samples are augmented to the whole joint range with the primary
relations.  **The relations are the ANALYTIC ones of the simulated arm**
(``symmetry.analytic_primary_relations_3r_hanging`` / ``_2r``), not discovered
ones (Alg. 3 on a real arm finds only part of them); the tool checks them
against the arm first: for measured pairs (q, tau) it holds g(q) with the
feed-forward Upsilon tau -- if the relation is right the PD part is ~0, so the
arm stays at g(q) and the measured torque equals Upsilon tau.

The learner (``--learner``, default ``mlp``: one hidden layer of 20 tanh neurons,
L-BFGS) and the comparison learners (``--compare``, default ``trig``) are fitted
in batch and tested on 4^n targets on a regular grid (cell centres) over the
whole joint range against the exact G (evaluation only: ``isl_ros.sim.ground_truth``).
Writes into ``--out``: ``model.npz`` (loadable with ``load_learner``, servable by
the learner node via ``model_path``), ``model_<kind>.npz``, ``samples.csv``,
``test_targets.csv``, ``metrics.json``, ``table.md``, ``batch.png``.
See msgs_doc/batch.md.
"""
import argparse
import csv
import json
import math
import os
import sys
import tempfile
import time

import numpy as np
import yaml
from rclpy.parameter import Parameter

from isl_ros.progress import Progress
from isl_ros import wire
from isl_ros.lattice import lattice_in_box, lattice_in_region
from isl_ros.learners import make_learner
from isl_ros.learners.trig import relation_subspaces
from isl_ros.metrics import rmse
from isl_ros.ros.arm_client import ArmClient
from isl_ros.ros.runtime import Runtime
from isl_ros.ros.standard_backend import STANDARD_ARM, StandardOptions
from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.sim.robots import load_spec
from isl_ros.symmetry import analytic, close_group, wrap_angle
from isl_ros.tools.launch_file import NodeSpec
from isl_ros.tools.processes import NodeProcess

ROBOTS = ('2r', '3r')
KINDS = ('mlp', 'trig', 'trig_basis', 'llm', 'knn', 'gp')
# trig_basis: trig with its basis confined by the robot's analytic relations (learners.trig.restrict);
# without --symmetries the samples are still the plain lattice, only the basis uses the relations


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog='ros2 run isl_ros batch', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--robot', default='3r', help=f'{" or ".join(ROBOTS)} (default 3r)')
    ap.add_argument('--lattice', type=int, required=True, metavar='N',
                    help='number of lattice configurations to hold (in the BCTS with --symmetries)')
    ap.add_argument('--symmetries', action='store_true',
                    help='sample the BCTS only and augment with the (analytic) primary relations')
    ap.add_argument('--learner', default='mlp', help=f'one of {", ".join(KINDS)} (default mlp) -> model.npz')
    ap.add_argument('--compare', default='trig',
                    help='comma-separated further learners fitted on the same data -> model_<kind>.npz '
                         "(default trig; '' = none)")
    ap.add_argument('--noise', type=float, default=0.2, help='std of the Gaussian torque noise [Nm] (default 0.2)')
    ap.add_argument('--seed', type=int, default=0, help='seed of the noise, the lattice shift and the learners')
    ap.add_argument('--margin', type=float, default=0.02, help='keep lattice points this far inside the limits [rad]')
    ap.add_argument('--batch-rows', type=int, default=64, help='hold rows per /arm/hold_request message')
    ap.add_argument('--grid', type=int, default=4, help='test grid points per joint (default 4: 4^n targets)')
    ap.add_argument('--separate-process', action='store_true', help='run the arm node as a subprocess')
    ap.add_argument('--interface', default='sim', choices=['sim', 'standard'],
                    help="how the holds reach the arm: 'sim' = arm/hold_request (default), 'standard' = PD + "
                         'feed-forward on joint_states / effort_controller/commands (arm sim_services:=false)')
    ap.add_argument('--real-time-factor', type=float, default=1.0,
                    help='the arm node\'s speed in sim seconds per wall second (default 1.0)')
    ap.add_argument('--no-check', action='store_true', help='skip the numerical check of the relations')
    ap.add_argument('--hyper', action='append', default=[], metavar='KIND.NAME=VALUE',
                    help='learner hyper-parameter, e.g. mlp.n_init=3 (YAML value)')
    ap.add_argument('--out', required=True, help='output directory')
    ap.add_argument('--quiet', action='store_true')
    args = ap.parse_args(argv)
    if args.robot not in ROBOTS:
        ap.error(f"--robot: unknown or unsupported robot '{args.robot}'; choose from {', '.join(ROBOTS)} "
                 '(the 4r does not settle reliably under the PD hold, msgs_doc/arm.md)')
    if args.lattice < 8:
        ap.error(f'--lattice: N must be an integer >= 8, got {args.lattice}')
    kinds = [args.learner] + [k for k in args.compare.split(',') if k.strip()]
    bad = [k for k in kinds if k.strip() not in KINDS]
    if bad:
        ap.error(f"--learner/--compare: unknown learner kind(s) {bad}; choose from {', '.join(KINDS)}")
    args.kinds = list(dict.fromkeys(k.strip() for k in kinds))
    if not (args.noise >= 0 and math.isfinite(args.noise)):
        ap.error('--noise must be >= 0')
    if args.batch_rows < 1 or args.grid < 2:
        ap.error('--batch-rows must be >= 1 and --grid >= 2')
    return args


# ----------------------------------------------------------------------------- symmetry helpers
def analytic_group(robot):
    """The analytic primary relations (closed group, identity first) of the simulated robot."""
    rels = {'2r': analytic.primary_relations_2r, '3r': analytic.primary_relations_3r_hanging}[robot]()
    return close_group(rels)


def orbit_in_range(Q, group, lower, upper):
    """Orbits g(q) of the rows of Q: array (m, |G|, n) and a mask (m, |G|) of members inside the limits."""
    As = np.array([g.A for g in group])
    ds = np.array([g.d for g in group])
    orb = wrap_angle(np.einsum('gij,mj->mgi', As, np.atleast_2d(Q)) + ds[None])
    inside = np.all((orb >= lower - 1e-12) & (orb <= upper + 1e-12), axis=2)
    return orb, inside


def range_domain(group, lower, upper, reference):
    """``contains(Q)``: the BCTS restricted to the joint range [lower, upper].

    The joint range is not invariant under the relations (e.g. the 3R elbow
    0..145 deg), so the torus BCTS (``symmetry.BCTS``) does not fit it.  A q in
    the range is kept iff, among the members of its orbit that lie in the range,
    it is the one nearest to ``reference`` (a Dirichlet domain inside the range,
    ties to the lower group index): every orbit that meets the range has exactly
    one representative, so augmenting it reaches the whole range.
    """
    ref = np.asarray(reference, dtype=float)
    orb, inside = orbit_in_range(ref[None], group, lower, upper)
    if np.sum(np.all(np.abs(orb[0][inside[0]] - ref) < 1e-9, axis=1)) > 1:
        raise ValueError('reference is fixed by a non-identity relation; choose another')

    def contains(Q):
        Q = np.atleast_2d(Q)
        orb, inside = orbit_in_range(Q, group, lower, upper)
        d2 = np.sum((orb - ref) ** 2, axis=2)
        d2[~inside] = np.inf
        return inside[:, 0] & (d2[:, 0] <= np.min(d2, axis=1) + 1e-12)
    return contains


def domain_for(spec, group):
    """:func:`range_domain` with the robot's home as reference, or a generic point near it if the
    home is fixed by a relation (the 2R's hanging home is: it would give ties)."""
    lower, upper = spec.lower.astype(float), spec.upper.astype(float)
    try:
        return range_domain(group, lower, upper, reference=spec.home)
    except ValueError:
        ref = np.clip(spec.home + 0.05 + 0.03 * np.arange(spec.n), lower, upper)
        return range_domain(group, lower, upper, reference=ref)


def augment_rows(Q, T, group, lower, upper):
    """All in-range images (g q, Upsilon_g tau) of every row (row itself first); returns (Q, T, source index)."""
    orb, inside = orbit_in_range(Q, group, lower, upper)
    inside[:, 0] = True                                   # the measured sample itself, even if just outside
    ups = np.array([g.upsilon for g in group], dtype=float)
    i, g = np.nonzero(inside)
    return orb[i, g], ups[g] * np.asarray(T)[i], i


# ----------------------------------------------------------------------------- the arm
class ArmSession:
    """The arm node, in this process (one EventsExecutor) or as a subprocess, and an ArmClient for it.

    ``interface='standard'``: the arm runs with ``sim_services:=false`` and each hold is a PD +
    feed-forward through ``joint_states`` / ``effort_controller/commands`` (the arm is moved to
    each configuration physically; :mod:`isl_ros.effort_control`)."""

    def __init__(self, robot, separate_process=False, rows=64, arm_params=None, interface='sim',
                 real_time_factor=1.0):
        self.rows = int(rows)
        self.rt = Runtime(name='batch')              # the environment's ROS_DOMAIN_ID, as every ROS tool
        self.node = self.rt.create_node('batch_client')
        self.arm, self.proc = None, None
        params = {'robot': robot, 'real_time_factor': float(real_time_factor),
                  **(STANDARD_ARM if interface == 'standard' else {}), **(arm_params or {})}
        if separate_process:
            fd, log = tempfile.mkstemp(prefix='batch_arm_', suffix='.log')   # not a pipe: a chatty arm
            os.close(fd)                                                      # must never block on it
            spec = NodeSpec('isl_ros', 'arm', name='arm', params=params, label='arm')
            self.proc = NodeProcess(spec.command(), 'arm', log=log).start(self.rt.env())
        else:
            from isl_ros.nodes.arm import ArmNode     # the simulator only when it runs here
            self.arm = self.rt.add(ArmNode(context=self.rt.context, parameter_overrides=[
                Parameter(k, value=v) for k, v in params.items()]))
        # resent after 5 s + 0.5 s per row without a reply (a message lost during discovery: the
        # request is idempotent with teleport, duplicate replies are harmless)
        standard = StandardOptions.from_spec(load_spec(robot)) if interface == 'standard' else None
        self.client = ArmClient(self.node, interface, ids=wire.BATCH_IDS, reply_timeout=5.0, row_timeout=0.5,
                                max_resends=10, standard=standard)
        if not self.rt.spin_until(self.client.ready, 30.0):
            err = self.proc.output_tail() if self.proc is not None and not self.proc.running() else ''
            self.close()
            raise RuntimeError(f'the arm node did not come up {err}')

    def hold(self, Q, tau_ff=None, teleport=True, progress=None):
        """Hold every row of Q (``rows`` per message); returns (q settled, tau applied, status codes, clamped)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        F = np.zeros_like(Q) if tau_ff is None else np.atleast_2d(np.asarray(tau_ff, dtype=float))
        outs = []
        for s in range(0, len(Q), self.rows):
            sl = slice(s, s + self.rows)
            outs += self.client.wait(self.rt.spin_once,
                                     lambda done: self.client.hold_batch(Q[sl], done, F[sl], teleport))
            if progress:
                progress(min(s + self.rows, len(Q)), len(Q))
        return (np.array([o.q for o in outs]), np.array([o.tau_applied for o in outs]),
                np.array([wire.STATUS_CODES[o.status] for o in outs]), np.array([o.clamped for o in outs]))

    def close(self):
        if self.proc is not None:
            self.proc.stop()
            os.unlink(self.proc.log_path)
        self.rt.close()


# ----------------------------------------------------------------------------- the pipeline
def check_relations(session, group, q, tau, lower, upper, k=8):
    """Hold g(q_i) with feed-forward Upsilon_g tau_i for k measured pairs; residuals per relation.

    A correct relation leaves the PD idle: the arm stays at g(q_i) and measures Upsilon tau_i.
    A control row with a wrong sign pattern (joint 1's sign flipped) shows the check can fail.
    """
    idx = np.linspace(0, len(q) - 1, min(k, len(q))).round().astype(int)
    orb, inside = orbit_in_range(q[idx], group, lower + 0.01, upper - 0.01)
    rows, ffs, which = [], [], []
    for a, i in enumerate(idx):
        for g in range(1, len(group)):
            if inside[a, g]:
                rows.append(orb[a, g])
                ffs.append(np.asarray(group[g].upsilon, float) * tau[i])
                which.append((g, 'relation'))
        wrong = np.asarray(group[0].upsilon, float).copy()
        wrong[0] = -wrong[0]
        if abs(tau[i][0]) > 0.5:                            # a control only where the flip matters
            rows.append(q[i])
            ffs.append(wrong * tau[i])
            which.append((0, 'control'))
    out = {'pairs': int(len(idx)), 'relations': []}
    if not rows:
        return out
    qs, ts, st, _ = session.hold(np.array(rows), np.array(ffs))
    dq = np.abs(qs - np.array(rows)).max(axis=1)
    dt = np.abs(ts - np.array(ffs)).max(axis=1)
    for g in range(1, len(group)):
        m = np.array([w == (g, 'relation') for w in which])
        if m.any():
            out['relations'].append({'index': g, 'upsilon': list(group[g].upsilon),
                                     'A_diag': np.diag(group[g].A).tolist(), 'd': group[g].d.tolist(),
                                     'checks': int(m.sum()), 'max_dq_rad': float(dq[m].max()),
                                     'max_dtau_nm': float(dt[m].max())})
    c = np.array([w[1] == 'control' for w in which])
    rel = ~c
    out['max_dq_rad'] = float(dq[rel].max()) if rel.any() else None
    out['max_dtau_nm'] = float(dt[rel].max()) if rel.any() else None
    out['control_wrong_upsilon_min_dtau_nm'] = float(dt[c].min()) if c.any() else None
    out['control_wrong_upsilon_min_dq_rad'] = float(dq[c].min()) if c.any() else None
    out['ok'] = bool(rel.any() and dt[rel].max() < 0.05)
    return out


def make(kind, n, seed, hyper, group=None):
    h = {'mlp': {'seed': seed, 'n_init': 2}, 'gp': {'seed': seed}}.get(kind, {})
    h.update(hyper.get(kind, {}))
    if kind == 'trig_basis':
        model = make_learner('trig', n, **h)
        model.restrict(relation_subspaces(model.features, [g for g in group if not g.is_identity()], n))
        return model
    return make_learner(kind, n, **h)


def fit_batch(kind, X, Y, n, seed, hyper, group=None):
    """A learner of ``kind`` fitted in batch on (X, Y): baselines refit once, trig/llm fold all rows in."""
    model = make(kind, n, seed, hyper, group)
    t = time.perf_counter()
    if hasattr(model, 'fit'):
        model.fit(X, Y)
    else:
        model.partial_fit(X, Y)
    return model, time.perf_counter() - t


def grid_targets(lower, upper, k):
    """k^n cell centres of a regular grid over the joint box."""
    lines = [lo + (np.arange(k) + 0.5) * (hi - lo) / k for lo, hi in zip(lower, upper)]
    return np.stack([m.ravel() for m in np.meshgrid(*lines, indexing='ij')], axis=1)


def run(args):

    hyper = {}
    for item in args.hyper:
        key, _, value = item.partition('=')
        kind, _, name = key.partition('.')
        if kind not in KINDS or not name:
            raise SystemExit(f'--hyper {item!r}: expected KIND.NAME=VALUE')
        hyper.setdefault(kind, {})[name] = yaml.safe_load(value)
    say = (lambda *a: None) if args.quiet else (lambda *a: print('[batch]', *a, flush=True))
    os.makedirs(args.out, exist_ok=True)
    spec = load_spec(args.robot)
    n = spec.n
    lower, upper = spec.lower.astype(float), spec.upper.astype(float)
    lo, hi = lower + args.margin, upper - args.margin
    rng = np.random.default_rng(args.seed)
    group = analytic_group(args.robot) if args.symmetries else None
    t0 = time.perf_counter()
    if group is not None:
        contains = domain_for(spec, group)
        Q_lat = lattice_in_region(args.lattice, lo, hi, contains, shift=rng.uniform(size=n))
        frac = float(np.mean(contains(grid_targets(lower, upper, 30 if n <= 2 else 16))))
    else:
        Q_lat = lattice_in_box(args.lattice, lo, hi, shift=rng.uniform(size=n))
        frac = 1.0
    say(f'{len(Q_lat)} lattice configurations ({"BCTS in the joint range, " + str(round(100 * frac, 1)) + "% of it" if group else "whole joint range"})')

    session = ArmSession(args.robot, args.separate_process, args.batch_rows, interface=args.interface,
                         real_time_factor=args.real_time_factor)
    try:
        t_hold = time.perf_counter()
        with Progress(total=len(Q_lat), desc='batch holds', unit='configurations', quiet=args.quiet) as bar:
            q, tau, status, clamped = session.hold(Q_lat, progress=lambda k, m: bar.set(k))
        hold_s = time.perf_counter() - t_hold
        ok = status == 0
        say(f'{ok.sum()} settled, {(status == 1).sum()} joint limit, {(status == 2).sum()} timeout '
            f"({hold_s:.1f} s, {session.client.counters['requests']} messages)")
        q, tau = q[ok], tau[ok]
        check = None
        if group is not None and not args.no_check:
            check = check_relations(session, group, q, tau, lower, upper)
            say(f"relation check: max |dtau| {check.get('max_dtau_nm')} Nm, max |dq| {check.get('max_dq_rad')} rad; "
                f"control (wrong Upsilon) min |dtau| {check.get('control_wrong_upsilon_min_dtau_nm')} Nm")
        noise = rng.normal(0.0, args.noise, size=tau.shape) if args.noise > 0 else np.zeros_like(tau)
        tau_noisy = tau + noise
        if group is not None:
            X, Y, src = augment_rows(q, tau_noisy, group, lower, upper)
            _, Y_clean, _ = augment_rows(q, tau, group, lower, upper)
        else:
            X, Y, Y_clean, src = q, tau_noisy, tau, np.arange(len(q))

        gt = GroundTruth(spec)
        Q_test = grid_targets(lower, upper, args.grid)
        G_test = gt.gravity_torque(Q_test)
        results, models = {}, {}
        for kind in args.kinds:
            model, fit_s = fit_batch(kind, X, Y, n, args.seed, hyper,
                                     group if group is not None else analytic_group(args.robot))
            models[kind] = model
            P = model.predict(Q_test)
            results[kind] = {
                'train_rmse_nm': rmse(model.predict(X), Y), 'train_rmse_vs_measured_nm': rmse(model.predict(X), Y_clean),
                'test_rmse_nm': rmse(P, G_test), 'test_max_nm': float(np.linalg.norm(P - G_test, axis=1).max()),
                'fit_s': fit_s}
            # the same, per torque component (RMSE over all joints' scalar errors) = row RMSE / sqrt(n)
            results[kind]['train_rmse_component_nm'] = results[kind]['train_rmse_nm'] / math.sqrt(n)
            results[kind]['test_rmse_component_nm'] = results[kind]['test_rmse_nm'] / math.sqrt(n)
            say(f"{kind}: training RMSE {results[kind]['train_rmse_nm']:.4f} Nm, "
                f"testing RMSE {results[kind]['test_rmse_nm']:.4f} Nm ({fit_s:.1f} s fit)")
        # Fig. 11: hold every test target with the learned feed-forward; the PD closes the rest.
        reached = {}
        for kind in args.kinds:
            qr, _, st, _ = session.hold(Q_test, models[kind].predict(Q_test))
            reached[kind] = (qr, st)
            results[kind]['hold_offset_rms_rad'] = float(np.sqrt(np.mean(np.sum((qr - Q_test) ** 2, axis=1))))
        measured_rmse = rmse(tau, gt.gravity_torque(q))
        gt.close()
        c = session.client.counters
        hold_stats = (c['requests'], c['resends'], c['rejected'])
    finally:
        session.close()
    meta = {'robot': spec.name, 'joint_names': list(spec.joint_names), 'n_joints': n,
            'samples_applied': int(len(X)), 'last_seq': None, 'sst': None, 'relations': [],
            'source': 'batch', 'lattice': int(args.lattice), 'held_samples': int(len(q)),
            'symmetries': 'analytic' if group is not None else None, 'noise_nm': args.noise, 'seed': args.seed}
    for i, kind in enumerate(args.kinds):
        models[kind].save(os.path.join(args.out, 'model.npz' if i == 0 else f'model_{kind}.npz'),
                          meta=dict(meta, learner=kind))
    metrics = {
        'robot': spec.name, 'lattice_n': int(args.lattice), 'symmetries': bool(group is not None),
        'relations': 'analytic (symmetry.analytic.primary_relations_%s)' % (
            '3r_hanging' if args.robot == '3r' else '2r') if group is not None else None,
        'group_order': len(group) if group is not None else 1,
        'bcts_fraction_of_range': frac, 'lattice_configurations': int(len(Q_lat)),
        'held_samples': int(len(q)), 'dropped': {'joint_limit': int((status == 1).sum()),
                                                 'timeout': int((status == 2).sum())},
        'training_samples': int(len(X)), 'noise_nm': args.noise, 'seed': args.seed,
        'measured_torque_rmse_vs_exact_nm': measured_rmse,
        'test_targets': int(len(Q_test)), 'test_grid': f'{args.grid}^{n} cell centres over the joint range',
        'relation_check': check, 'learners': results, 'model': 'model.npz', 'main_learner': args.kinds[0],
        'hold_wall_s': hold_s, 'hold_messages': hold_stats[0], 'resent_messages': hold_stats[1],
        'ignored_replies': hold_stats[2], 'wall_s': time.perf_counter() - t0,
        'arm': 'separate process' if args.separate_process else 'in-process (EventsExecutor)',
        'interface': args.interface, 'robot_time_s': session.client.counters['robot_time_s'],
        'paper': {'3r_bcts_700': {'train_nm': 0.04, 'test_nm': 0.0034},
                  '3r_whole_11250': {'train_nm': 0.041, 'test_nm': 0.005}},
    }
    with open(os.path.join(args.out, 'metrics.json'), 'w') as f:
        json.dump(metrics, f, indent=2, default=float)
    with open(os.path.join(args.out, 'samples.csv'), 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow([f'q{j + 1}' for j in range(n)] + [f'tau{j + 1}' for j in range(n)]
                   + [f'tau_noisy{j + 1}' for j in range(n)])
        w.writerows(np.column_stack([q, tau, tau_noisy]).round(9).tolist())
    with open(os.path.join(args.out, 'test_targets.csv'), 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['i'] + [f'q{j + 1}' for j in range(n)] + [f'G{j + 1}' for j in range(n)]
                   + [f'err_{k}_nm' for k in args.kinds])
        for i in range(len(Q_test)):
            w.writerow([i, *Q_test[i].round(6), *G_test[i].round(6),
                        *[f'{np.linalg.norm(models[k].predict(Q_test[i]) - G_test[i]):.3e}' for k in args.kinds]])
    table = format_table(metrics)
    with open(os.path.join(args.out, 'table.md'), 'w') as f:
        f.write(table + '\n')
    plot(os.path.join(args.out, 'batch.png'), spec, Q_test, G_test, models, reached, metrics, q_held=q,
         X_aug=X[np.r_[False, src[1:] == src[:-1]]] if group is not None else None)
    return metrics


def format_table(m):
    lines = [f"| {m['robot']} batch, {'BCTS + analytic symmetries' if m['symmetries'] else 'whole range'} "
             f"| held samples | training samples | training RMSE [Nm] | testing RMSE ({m['test_targets']} targets) [Nm] |",
             '|---|---|---|---|---|']
    for k, r in m['learners'].items():
        lines.append(f"| {k} | {m['held_samples']} | {m['training_samples']} | {r['train_rmse_nm']:.4f} "
                     f"| {r['test_rmse_nm']:.4f} |")
    return '\n'.join(lines)


def plot(path, spec, Q_test, G_test, models, reached, metrics, q_held=None, X_aug=None):
    import matplotlib                  # matplotlib only for the last step (and never at import: CLI tests)
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    n = spec.n
    pairs = [(0, 1)] if n == 2 else [(0, 1), (0, 2)]
    fig, axes = plt.subplots(1, len(pairs) + 1, figsize=(5.2 * (len(pairs) + 1), 4.6))
    main = next(iter(reached))
    qr, _ = reached[main]
    off = qr - Q_test
    gain = 0.3 / max(np.abs(off).max(), 1e-9)           # arrows scaled to be visible
    for ax, (a, b) in zip(axes, pairs):
        if X_aug is not None:
            ax.scatter(X_aug[:, a], X_aug[:, b], s=3, c='lightsteelblue', label='augmented (relations)')
        ax.scatter(q_held[:, a], q_held[:, b], s=4, c='dimgray', label='held lattice samples')
        ax.scatter(Q_test[:, a], Q_test[:, b], marker='x', c='red', s=50, label='testing targets q*')
        ax.quiver(Q_test[:, a], Q_test[:, b], gain * off[:, a], gain * off[:, b], angles='xy', scale_units='xy',
                  scale=1, color='blue', width=0.004,
                  label=f'reached − q* with Ĝ_{main} feed-forward (PD hold), ×{gain:.0f}')
        ax.set_xlabel(f'q{a + 1} [rad]')
        ax.set_ylabel(f'q{b + 1} [rad]')
        ax.legend(fontsize=6, loc='upper right')
    ax = axes[-1]
    idx = np.arange(len(Q_test))
    w = 0.8 / max(1, len(models))
    for j, (k, m) in enumerate(models.items()):
        e = np.linalg.norm(m.predict(Q_test) - G_test, axis=1)
        ax.bar(idx + j * w, e, width=w, label=f"{k} (RMSE {metrics['learners'][k]['test_rmse_nm']:.4f} Nm)")
    ax.set_yscale('log')
    ax.set_xlabel('testing target')
    ax.set_ylabel('|Ĝ(q*) − G(q*)| [Nm]')
    ax.legend(fontsize=7)
    fig.suptitle(f"{spec.name} batch learning: {metrics['held_samples']} held samples "
                 f"{'in the BCTS (+ analytic symmetries)' if metrics['symmetries'] else 'over the joint range'}, "
                 f"{metrics['training_samples']} training samples, noise {metrics['noise_nm']} Nm")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    args = parse_args(argv)
    try:
        metrics = run(args)
    except RuntimeError as exc:
        print(f'batch: {exc}', file=sys.stderr)
        return 1
    print(format_table(metrics))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
