"""The symmetry experiment's runs without ROS: Alg. 3 and feedback discovery, Direction Sampling learning.

Plain loops over the same libraries and the same ArmSim physics as the nodes (the node path
is covered by tests/test_symmetry_nodes.py and ``learn --symmetries``), like
:mod:`isl_ros.reference_loop`.  Ground truth only judges (the error grid, the analytic
relations' reach); :mod:`isl_ros.tools.symmetry_experiment` builds the tables from these runs.
"""
import math
import time

import numpy as np

from isl_ros import symmetry as sym
from isl_ros.symmetry import analytic
from isl_ros.direction_sampling import DirectionSampling
from isl_ros.goal_babbling import ExploratoryNoise
from isl_ros.learners import make_learner
from isl_ros.learners.trig import relation_subspaces
from isl_ros.level_set_search import LevelSetSearch
from isl_ros.sim.arm_sim import ArmSim
from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.sim.robots import load_spec
from isl_ros.sst import SST
from isl_ros.sst_exploration import SSTExploration

TAU_HOME = {'2r': [0.0, 0.0], '3r': [0.0, 0.0, 0.6]}
ANALYTIC = {'2r': lambda: analytic.primary_relations_2r(False),
            '3r': lambda: analytic.primary_relations_3r_hanging(False)}


# ---------------------------------------------------------------------------- discovery
def explore_sst(sim, spec, tau_home, n_valid, rng, box=None):
    box = np.minimum(spec.torque_limits, 50.0) if box is None else np.asarray(box, float)
    q_home = sim.settle(tau_home).q
    ex = SSTExploration(tau_home, box, step=0.1, rng=rng)
    valid = 0
    while valid < n_valid:
        r = sim.settle(ex.next_torque())
        if ex.observe(r.tau_applied, r.status, r.q):
            sim.reset(q_home)
        else:
            valid += 1
    return q_home, np.asarray(ex.points)


def discover(robot, *, friction=0.0, n_targets=16, via_scale=1.0, step_duration=0.1, p_n=(10, 30),
             sst_samples=80, seed=0, n_pr=None, keep_traj=6):
    """Alg. 3 on ArmSim exactly as the node runs it (step profile, settle, home by teleport)."""
    spec = load_spec(robot)
    sim = ArmSim(spec, friction=friction)
    rng = np.random.default_rng(seed)
    tau_home = np.asarray(TAU_HOME[robot], float)
    q_home, pts = explore_sst(sim, spec, tau_home, sst_samples, rng)
    targets = pts[rng.choice(len(pts), size=min(n_targets, len(pts)), replace=False)]
    lo, hi = pts.min(0), pts.max(0)
    c, h = (lo + hi) / 2, (hi - lo) / 2 * via_scale
    sd = sym.SymmetryDiscovery(list(targets), n_pr=n_pr or 2 ** spec.n,
                               p_n=lambda r: int(r.integers(p_n[0], p_n[1] + 1)),
                               p_tau=sym.uniform_box_p_tau(c - h, c + h), rng=rng, dedup_tol=0.02,
                               max_settle_steps=2)
    k_step = max(1, int(round(step_duration * sim.physics_rate)))
    lim_lo, lim_hi = sim.lower + sim.limit_margin, sim.upper - sim.limit_margin
    stats = {'profiles': 0, 'settled': 0, 'joint_limit': 0, 'timeout': 0}
    trajs = []
    t0 = time.perf_counter()
    while not sd.done:
        a = sd.next_command()
        if a.kind == 'home':
            sim.reset(q_home)
            sd.observe(q_home, 'settled')
        elif a.kind == 'apply':
            stats['profiles'] += 1
            prof = sd.remaining_profile()
            traj = []
            for tau in prof:
                sim.set_torque(tau)
                hit = False
                for _ in range(k_step):
                    sim.step(1)
                    q, qd = sim.state()
                    traj.append(q)
                    if np.any(((q <= lim_lo) & (qd < 5e-5)) | ((q >= lim_hi) & (qd > -5e-5))):
                        hit = True
                        break
                sd.observe(q, 'joint_limit' if hit else 'moving')
                if hit:
                    stats['joint_limit'] += 1
                    break
            if len(trajs) < keep_traj:
                trajs.append({'upsilon': a.upsilon, 'target': a.target_index, 'q': np.array(traj).tolist(),
                              'tau': prof.tolist()})
        else:
            r = sim.settle(a.tau)
            stats[r.status] += 1
            if len(trajs) and trajs[-1].get('end') is None:
                trajs[-1]['end'] = r.q.tolist()
            sd.observe(r.q, {'settled': 'settled', 'joint_limit': 'joint_limit'}.get(r.status, 'moving'))
    stats['wall_s'] = time.perf_counter() - t0
    sim.close()
    return dict(relations_found(robot, spec, sd.level_sets()), friction=friction, via_scale=via_scale,
                stats=stats, trajectories=trajs)


def relations_found(robot, spec, sets):
    """Primary relations learned from level sets, their closure, and how they compare with the analytic set."""
    res = sym.learn_primary_relations(sets, sym.RelationSearch(snap_tol=0.05), lower=spec.lower, upper=spec.upper)
    exact = [r for r in res.relations if r.exact]
    closure = [g for g in sym.close_group(exact) if not g.is_identity()] if exact else []
    analytic = ANALYTIC[robot]()
    matched = [r for r in analytic if any(r.same_map(g, 1e-6) for g in closure)]
    return {'robot': robot, 'n_points': int(sum(len(v) for s in sets for v in s.values())), 'n_targets': len(sets),
            'relations': [r.to_dict() for r in res.relations], 'exact': [r.to_dict() for r in exact],
            'closure': len(closure), 'analytic': len(analytic),
            'matched_analytic': [dict(upsilon=list(r.upsilon), A=r.A.astype(int).tolist(),
                                      d_over_pi=np.round(r.d / math.pi).astype(int).tolist()) for r in matched],
            'reason': res.reason, 'level_sets': [{str(k): v.tolist() for k, v in s.items()} for s in sets]}


def discover_feedback(robot, *, n_targets=8, n_starts=6, max_iter=8, sst_samples=80, seed=0):
    """Level sets by Newton steps on PD holds (``symmetry_discovery method:=feedback``) on ArmSim.

    As the node runs it: the SST exploration gives the target torques, then each round
    of :class:`isl_ros.level_set_search.LevelSetSearch` is held row by row (teleport,
    PD + feed-forward, the arm node's gains and settle tolerances).
    """
    spec = load_spec(robot)
    sim = ArmSim(spec)
    rng = np.random.default_rng(seed)
    _, pts = explore_sst(sim, spec, np.asarray(TAU_HOME[robot], float), sst_samples, rng)
    targets = pts[rng.choice(len(pts), size=min(n_targets, len(pts)), replace=False)]
    search = LevelSetSearch(list(targets), spec.lower, spec.upper, n_starts=n_starts, max_iter=max_iter,
                            dedup_tol=0.02, rng=rng)
    stats = {'holds': 0, 'settled': 0, 'joint_limit': 0, 'timeout': 0}
    t0 = time.perf_counter()
    while not search.done:
        Q, F = search.next_holds()
        out = []
        for q, f in zip(Q, F):
            sim.reset(q)
            out.append(sim.hold(q, kp=100.0, kd=5.0, tau_ff=f))
            stats['holds'] += 1
            stats[out[-1].status] += 1
        search.observe([o.q for o in out], [o.tau_applied for o in out], [o.status for o in out])
    stats['wall_s'] = time.perf_counter() - t0
    stats.update({k: search.counts[k] for k in ('converged', 'duplicate', 'abandoned')})
    # analytic relations with any partner inside the joint range: what a search in the range can find
    Qr = rng.uniform(spec.lower, spec.upper, size=(5000, spec.n))
    reachable = [r for r in ANALYTIC[robot]()
                 if np.any(np.all((r.apply(Qr) >= spec.lower) & (r.apply(Qr) <= spec.upper), axis=1))]
    sim.close()
    return dict(relations_found(robot, spec, search.level_sets()), method='feedback', stats=stats,
                analytic_in_range=len(reachable), tau_star=[t.tolist() for t in search.targets],
                history=search.history)


# ---------------------------------------------------------------------------- learning
def error_grid(spec):
    """Where the torque RMSE is judged: 41x41 over the 2R's torus, 12^n over other robots' joint box."""
    if spec.n == 2:
        axes = [np.linspace(-math.pi, math.pi, 41)] * 2
    else:
        axes = [np.linspace(lo, hi, 12) for lo, hi in zip(spec.lower, spec.upper)]
    return np.stack(np.meshgrid(*axes, indexing='ij'), -1).reshape(-1, spec.n)


def learn_ds(learner, relations, region, budget, checkpoints, seed=0, hyper=None, basis=False, robot='2r',
             on_checkpoint=None, sst_margin=0.0, noise_scale=0.003):
    """Direction Sampling with a plain loop; samples augmented with ``relations`` (``basis``:
    instead, the trig basis is confined by them); targets restricted to ``region`` (None = whole
    box).  ``on_checkpoint(n, model, visited)`` is called at each checkpoint too.  Returns curve,
    model, visited q."""
    spec = load_spec(robot)
    n = spec.n
    sim = ArmSim(spec)
    gt = GroundTruth(spec)
    rng = np.random.default_rng(seed)
    tau_home = np.asarray(TAU_HOME[robot], dtype=float)
    model = make_learner(learner, n, tau_home=tau_home, **(hyper or {}))
    if basis:
        model.restrict(relation_subspaces(model.features, relations, n))
    grid = error_grid(spec)
    G = gt.gravity_torque(grid)
    visited, curve = [], []
    n_aug = [0]

    def fit(q, tau, w):
        model.partial_fit(q[None], tau[None], sample_weight=[w])
        visited.append(q)
        if relations and not basis:
            Qa, Ta, Wa = sym.augment_batch(q[None], tau[None], [w], relations, spec.lower, spec.upper)
            if len(Qa):
                model.partial_fit(Qa, Ta, sample_weight=Wa)
                n_aug[0] += len(Qa)
        if len(visited) in checkpoints:
            curve.append((len(visited), float(np.sqrt(np.mean((model.predict(grid) - G) ** 2)))))
            if on_checkpoint is not None:
                on_checkpoint(len(visited), model, visited)

    q_home = sim.settle(tau_home).q
    ex = SSTExploration(tau_home, np.minimum(spec.torque_limits, 50.0), step=0.1, rng=rng)
    while len(ex.points) < 60:               # SST estimate; its settled samples are learned (and counted)
        r = sim.settle(ex.next_torque())
        if ex.observe(r.tau_applied, r.status, r.q):
            sim.reset(q_home)
        elif region is None or region(r.q[None])[0]:
            fit(r.q, r.tau_applied, 1.0)
    sst = SST(np.asarray(ex.points))
    span = np.ptp(sst.points, axis=0)
    noise = ExploratoryNoise(n, scale_b=noise_scale * span, scale_A=noise_scale * span, delta=0.1, rng=rng)
    ds = DirectionSampling(q_home=q_home, tau_home=tau_home, lower=spec.lower, upper=spec.upper,
                           epsilon=0.05, p_home=1e-4, noise=noise, sst=sst, rng=rng, region=region,
                           project=getattr(getattr(region, '__self__', None), 'canonical', None),
                           sst_margin=sst_margin)
    t0 = time.perf_counter()
    drops = 0
    while len(visited) < budget:
        qs = ds.next_target()
        tau_plus, _ = ds.command(model.predict(qs[None])[0])
        r = sim.settle(tau_plus)
        s = ds.observe(r.q, r.status)
        if r.status != 'settled':
            drops += 1
            sim.reset(q_home)
            ds.reset(q_home)
            continue
        if s is not None:
            fit(r.q, r.tau_applied, s[2])
    sim.close()
    gt.close()
    return {'curve': curve, 'model': model, 'visited': np.array(visited), 'augmented': n_aug[0],
            'dropped': drops, 'wall_s': time.perf_counter() - t0, 'counters': dict(ds.counters)}
