"""Symmetry experiments (paper Sec. IV, V-B): what the simulated arms can discover, and what it buys.

``python -m isl_ros.tools.symmetry_experiment [--out runs/symmetry] [--samples 3000] [--quick]``

No ROS (plain loops over the same libraries and the same ArmSim physics as the nodes, like
:mod:`isl_ros.plain_loop`; the node path is covered by tests/test_symmetry_nodes.py and
``learn --symmetries``).  Ground truth is used only for judging.  Writes into ``--out``:
``table.md`` (printed too), ``results.json`` and PNG plots:

* ``discovery_<robot>.png`` -- discovered symmetric configurations (pairs q, q' of each tau*)
  and the joint trajectories of torque profiles (cf. Fig. 5 / 10);
* ``bcts_2r.png`` -- the BCTS in configuration space, explored configurations and the
  region where Ĝ is accurate, with and without symmetries (cf. Fig. 7 / 8);
* ``ds_targets_2r.png`` -- Direction Sampling inside/outside the BCTS: targets and reached
  tip positions (cf. Fig. 9);
* ``curves_2r.png`` -- torque RMSE over the whole joint range vs. real samples.

Sections: (1) discovery per robot / physics setting, discovered vs analytic relations;
(2) 2R Direction Sampling without symmetries (whole space), with the discovered relation
(Upsilon = -I), with the analytic set restricted to the BCTS (clearly labelled upper bound);
the reduction factor = samples needed without / with to reach the same whole-range torque RMSE;
(3) the paper's DS row: BCTS fraction discovered, RMSE on 15 targets inside / 13 outside.
"""
import argparse
import json
import math
import os
import time

import numpy as np

from isl_ros import symmetry as sym
from isl_ros.direction_sampling import DirectionSampling
from isl_ros.goal_babbling import ExploratoryNoise
from isl_ros.learners import make_learner
from isl_ros.sim.arm_sim import ArmSim
from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.sim.robots import load_spec
from isl_ros.sst import SST
from isl_ros.sst_exploration import SSTExploration

# BCTS of the simulated 2R: the analytic group's Dirichlet domain around p0 = (-pi/2, -pi/4), i.e.
# -pi <= q1 <= 0, -pi <= q1 + q2 <= -pi/2 -- the paper's parallelogram (0<=q1<=pi, 0<=q1+q2<=pi/2)
# moved by the relation (q1 + pi, q2) into the region that is stable under a constant torque.
BCTS_REFERENCE_2R = (-math.pi / 2, -math.pi / 4)
NOSYM_FACTOR = 10        # the LLM run without symmetries gets this many times the budget
NOSYM_3R = {'llm': 20, 'trig': 10}   # the same on the 3R (section 2b)
TRIG_THRESHOLD = 1e-3     # Nm: trig reaches ~1e-5 (settling noise floor); compare at a fixed level
TAU_HOME = {'2r': [0.0, 0.0], '3r': [0.0, 0.0, 0.6]}
ANALYTIC = {'2r': lambda: sym.analytic_primary_relations_2r(False),
            '3r': lambda: sym.analytic_primary_relations_3r_hanging(False)}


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
    res = sym.learn_primary_relations(sets, snap_tol=0.05, lower=spec.lower, upper=spec.upper)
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
    from isl_ros.level_set_search import LevelSetSearch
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
        from isl_ros.learners.trig import relation_subspaces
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


def reduction_3r(budget, seed, discovered=None):
    """Reduction factor on the 3R: DS over the joint range without symmetries against DS in the
    BCTS restricted to the joint range with the 16 analytic relations (augmenting; for trig also
    confining the basis), and with ``discovered`` relations (their group) where given.  Returns
    markdown lines."""
    from isl_ros.tools.batch import domain_for
    spec = load_spec('3r')
    analytic = ANALYTIC['3r']()
    group = sym.close_group(analytic)
    region = domain_for(spec, group)
    frac = float(np.mean(region(error_grid(spec))))
    hyper = {'llm': {'radius': 0.15, 'sigma': 0.075, 'max_prototypes': 20000}, 'trig': {}}
    out = ['## 2b. Reduction factor, 3R Direction Sampling (analytic relations)', '',
           f'Error = torque RMSE of Ĝ over a 12^3 grid of the 3R\'s joint range.  With symmetries, Direction '
           f'Sampling stays in the BCTS restricted to the joint range ({100 * frac:.1f} % of it: the range is '
           f'not invariant under the 16 relations, so augmentation keeps only the partners inside it); E and '
           f'the reduction as in section 2 (the runs without symmetries get {NOSYM_3R["llm"]}x (llm) and '
           f'{NOSYM_3R["trig"]}x (trig) the budget).', '',
           '| learner | relations | real samples | RMSE at budget [Nm] | samples to reach E (with) | '
           'samples to reach E (without) | reduction | augmented samples | wall [s] |', '|' + '---|' * 9]
    for learner in ('llm', 'trig'):
        b = budget if learner == 'llm' else min(budget, 300)
        bb = b * NOSYM_3R[learner]      # DS over the whole range needs far more here
        cps = (set(range(1, b + 1)) | set(int(x) for x in np.geomspace(b, bb, 20).astype(int)) if learner == 'trig'
               else set(int(x) for x in np.geomspace(5, bb, 28).astype(int)) | {b, bb})
        none = learn_ds(learner, [], None, bb, cps, seed=seed, hyper=hyper[learner], robot='3r')
        out.append(f"| {learner} | none (whole range) | {bb} | {none['curve'][-1][1]:.4g} | - | - | 1 | 0 | "
                   f"{none['wall_s']:.1f} |")
        conds = [('ANALYTIC 16 (upper bound), augmented, DS in the BCTS', analytic, region, False)]
        if learner == 'trig':
            conds.append(('ANALYTIC 16 (upper bound), basis confined, DS in the BCTS', analytic, region, True))
        if discovered:
            d_group = [g for g in sym.close_group(discovered) if not g.is_identity()]
            d_region = domain_for(spec, sym.close_group(discovered))
            conds.append((f'discovered by feedback ({len(d_group)} rel. in the closure), augmented, DS in its BCTS',
                          d_group, d_region, False))
            if learner == 'trig':
                conds.append((f'discovered by feedback ({len(d_group)} rel.), basis confined, DS in its BCTS',
                              d_group, d_region, True))
        for label, rels, reg, basis in conds:
            r = learn_ds(learner, rels, reg, b, cps, seed=seed, hyper=hyper[learner], basis=basis,
                         robot='3r')
            final = [c for c in r['curve'] if c[0] <= b][-1][1]
            E = final if learner == 'llm' else TRIG_THRESHOLD
            n_sym = samples_to_reach(r['curve'], E)
            n_none = samples_to_reach(none['curve'], E)
            without, red = reduction_cells(n_sym, n_none, bb)
            out.append(f"| {learner} | {label} | {b} | {final:.4g} | {n_sym} | {without} | "
                       f"{red} | {r['augmented']} | {r['wall_s']:.1f} |")
    out.append('')
    return out


def reduction_cells(n_sym, n_none, cap):
    """Table cells 'samples to reach E (without)' and 'reduction': a run without symmetries that
    never reaches E within ``cap`` samples gives lower bounds ('> cap', '> cap / n_sym')."""
    without = str(n_none) if n_none else f'> {cap}'
    if n_sym and n_none:
        return without, f'{n_none / n_sym:.1f}x'
    return without, (f'> {cap / n_sym:.1f}x' if n_sym else '-')


def samples_to_reach(curve, err):
    for n, e in curve:
        if e <= err:
            return n
    return None


def ds_targets(bcts, rng_seed=3):
    """The DS row's targets: 15 random 2R configurations inside the BCTS and 13 outside (arrays)."""
    rng = np.random.default_rng(rng_seed)
    inside, outside = [], []
    while len(inside) < 15 or len(outside) < 13:
        q = rng.uniform(-math.pi * 0.95, math.pi * 0.95, 2)
        (inside if bcts.contains(q[None])[0] else outside).append(q)
    return np.array(inside[:15]), np.array(outside[:13])


def ds_row(model, bcts, visited, rng_seed=3):
    """The paper's DS row: BCTS fraction discovered, 15 targets inside / 13 outside the BCTS.

    Open loop: the arm starts at the target and gets the constant torque G_hat(q*); its error is
    the end-effector distance where it ends, whether it settled, crept on until the 20 s timeout,
    or ran into a joint limit (then the error is large, and counted).  Only targets that are
    stable under a constant torque (dG/dq positive definite; ground truth, used by evaluation
    only) are judged open loop: at the others even G itself cannot hold the arm.  PD + G_hat
    judges every target."""
    spec = load_spec('2r')
    gt = GroundTruth(spec)
    sim = ArmSim(spec)
    inside, outside = ds_targets(bcts, rng_seed)
    out = {'bcts_fraction_discovered': bcts.fraction_discovered(visited)}
    for label, Q in (('inside', inside), ('outside', outside)):
        P, G = model.predict(Q), gt.gravity_torque(Q)
        stable = np.array([gt.is_stable(q) for q in Q])
        stiffness = [float(gt.stiffness_eigenvalues(q).min()) for q in Q]
        ol, pd, status = [], [], []
        for q, t, s in zip(Q, P, stable):
            if s:
                sim.reset(q)
                r = sim.settle(t, vel_tol=1e-6, max_time=20.0)
                ol.append(np.linalg.norm(gt.ee_position(r.q[None]) - gt.ee_position(q[None])))
                status.append(r.status)
            sim.reset(q)
            h = sim.hold(q, kp=100.0, kd=5.0, tau_ff=t)
            pd.append(np.linalg.norm(gt.ee_position(h.q[None]) - gt.ee_position(q[None])))
        ol, pd = np.array(ol), np.array(pd)
        out[label] = {'q': Q.tolist(), 'n': len(Q), 'open_loop_stable': int(stable.sum()),
                      'open_loop_rmse_m': float(np.sqrt(np.mean(ol ** 2))) if len(ol) else float('nan'),
                      'open_loop_max_m': float(ol.max()) if len(ol) else float('nan'),
                      'open_loop_errors_m': ol.tolist(),
                      'stable': stable.tolist(),
                      'stiffness': stiffness,
                      'pd_ff_errors_m': pd.tolist(),
                      'open_loop_status': {k: status.count(k) for k in sorted(set(status))},
                      'pd_ff_rmse_m': float(np.sqrt(np.mean(pd ** 2))),
                      'torque_rmse_nm': float(np.sqrt(np.mean((P - G) ** 2))),
                      'torque_rmse_stable_nm': (float(np.sqrt(np.mean((P[stable] - G[stable]) ** 2)))
                                                if stable.any() else float('nan')),
                      'x_target': gt.ee_position_plane(Q).tolist()}
    sim.close()
    gt.close()
    return out


def _stable_cell(part, n):
    """'k/n (s)': k targets stable open loop, s of them settled (the others crept or hit a limit)."""
    return f"{part['open_loop_stable']}/{n} ({part['open_loop_status'].get('settled', 0)})"


# ---------------------------------------------------------------------------- plots
def plot_discovery(d, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    cols = plt.cm.tab10.colors
    for i, s in enumerate(d['level_sets'][:10]):
        for k, pts in s.items():
            pts = np.array(pts)
            ax[0].plot(pts[:, 0], pts[:, 1], 'o' if '-1, -1' not in k else 's', color=cols[i % 10], ms=5,
                       mfc='none' if '-1' in k else cols[i % 10])
        allp = np.vstack([np.array(p) for p in s.values()])
        ax[0].plot(allp[:, 0], allp[:, 1], '-', color=cols[i % 10], lw=0.5, alpha=0.5)
    ax[0].set(xlabel='q1 [rad]', ylabel='q2 [rad]', xlim=(-math.pi, math.pi), ylim=(-math.pi, math.pi),
              title=f"{d['robot']}: settled configurations of L'(Υτ*) (one colour per τ*)")
    for t in d['trajectories'][:4]:
        q = np.array(t['q'])
        if len(q):
            tt = np.arange(len(q)) / 25.0
            for j in range(q.shape[1]):
                ax[1].plot(tt, q[:, j], label=f"Υ={tuple(t['upsilon'])} q{j + 1}", lw=1)
    ax[1].set(xlabel='sim time in profile [s]', ylabel='q [rad]', title='joint trajectories of torque profiles')
    ax[1].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_feedback_discovery(d, path):
    """Level-set points found by feedback (unstable ones too) and the Newton residuals that found them."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    cols = plt.cm.tab10.colors
    marks = {}
    for i, s in enumerate(d['level_sets'][:6]):
        for k, pts in s.items():
            m = marks.setdefault(k, 'osD^vP*X'[len(marks) % 8])
            pts = np.array(pts)
            ax[0].plot(pts[:, 0], pts[:, 1], m, color=cols[i % 10], ms=6, mfc='none',
                       label=f'Υ={k}' if i == 0 else None)
    ax[0].set(xlabel='q1 [rad]', ylabel='q2 [rad]', xlim=(-math.pi, math.pi), ylim=(-math.pi, math.pi),
              title=f"{d['robot']}: L'(Υτ*) found by Newton on PD holds (colour: τ*, marker: Υ)")
    ax[0].legend(fontsize=7, loc='lower left')
    runs = {}
    for job, start, it, r in d['history']:
        runs.setdefault((job, start), []).append((it, r))
    for k, v in list(runs.items())[:60]:
        v = np.array(v)
        ax[1].semilogy(v[:, 0], v[:, 1], '-', lw=0.7, alpha=0.6)
    ax[1].axhline(2e-3, color='k', ls='--', lw=0.8, label='feedback_tol')
    ax[1].set(xlabel='Newton iteration', ylabel='max |G(q_s) − Υτ*| [Nm]',
              title='residual per start (first 60 starts)')
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_bcts(bcts, runs, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    spec = load_spec('2r')
    gt = GroundTruth(spec)
    g = np.linspace(-math.pi, math.pi, 81)
    grid = np.stack(np.meshgrid(g, g, indexing='ij'), -1).reshape(-1, 2)
    G = gt.gravity_torque(grid)
    inside = bcts.contains(grid)
    fig, axs = plt.subplots(1, len(runs), figsize=(5 * len(runs), 4.5))
    for ax, (label, r) in zip(np.atleast_1d(axs), runs.items()):
        err = np.linalg.norm(r['model'].predict(grid) - G, axis=1)
        ax.imshow((err < 0.1).reshape(81, 81).T, origin='lower', extent=(-math.pi, math.pi, -math.pi, math.pi),
                  cmap='Greens', alpha=0.5, vmin=0, vmax=1.5)
        ax.contour(g, g, inside.reshape(81, 81).T.astype(float), levels=[0.5], colors='k')
        v = r['visited']
        ax.plot(v[:, 0], v[:, 1], '.', ms=1, color='tab:red')
        ax.set(title=f'{label}\n(green: |Ĝ-G| < 0.1 Nm; red: explored; black: BCTS)', xlabel='q1', ylabel='q2')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    gt.close()


def plot_curves(curves, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for label, c in curves.items():
        c = np.array(c)
        ax.loglog(c[:, 0], c[:, 1], 'o-', ms=3, label=label)
    ax.set(xlabel='real samples', ylabel='torque RMSE, whole joint range [Nm]', title='2R Direction Sampling')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_ds_targets(row, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for label, m in (('inside', 'o'), ('outside', 'x')):
        x = np.array(row[label]['x_target'])
        ax.plot(x[:, 0], x[:, 1], m, label=f'targets {label} BCTS')
    ax.plot(0, 0, 'k^')
    ax.set(aspect='equal', xlabel='x [m]', ylabel='y [m]', title='DS targets (15 inside, 13 outside the BCTS)')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------- main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--out', default='runs/symmetry')
    ap.add_argument('--samples', type=int, default=3000, help='real-sample budget per 2R DS run')
    ap.add_argument('--quick', action='store_true', help='tiny budgets (smoke test)')
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    budget = 300 if args.quick else args.samples
    t_all = time.perf_counter()
    lines = ['# Symmetry experiments (isl_ros.tools.symmetry_experiment)', '']

    # (1) discovery physics
    settings = [('2r', 0.0, 1.0), ('2r', 0.05, 1.0), ('2r', 0.5, 1.0), ('3r', 0.0, 1.0), ('3r', 0.0, 0.3)]
    if args.quick:
        settings = settings[:1]
    disc = []
    lines += ['## 1. What Alg. 3 discovers on the simulated arms', '',
              '| robot | friction [Nm] | via scale | profiles | settled | joint limit | timeout | level-set points | '
              'relations found (exact) | closure | analytic | matched analytic | reason |', '|' + '---|' * 13]
    for robot, fr, vs in settings:
        d = discover(robot, friction=fr, via_scale=vs, seed=args.seed)
        disc.append(d)
        st = d['stats']
        found = ', '.join(f"Υ={tuple(r['upsilon'])} A={np.round(r['A'], 2).tolist()} "
                          f"d={np.round(r['d'], 2).tolist()}{' exact' if r['exact'] else ''}"
                          for r in d['relations']) or '-'
        lines.append(f"| {robot} | {fr:g} | {vs:g} | {st['profiles']} | {st['settled']} | {st['joint_limit']} | "
                     f"{st['timeout']} | {d['n_points']} | {found} | {d['closure']} | {d['analytic']} | "
                     f"{len(d['matched_analytic'])} | {d['reason'] or ''} |")
        if d['n_points'] and robot == '2r' and fr == 0:
            plot_discovery(d, os.path.join(args.out, f'discovery_{robot}.png'))
    lines.append('')

    # (1b) discovery by feedback: Newton steps on PD holds
    fb = {}
    if not args.quick:
        lines += ['### 1b. Discovery by feedback (Newton steps on PD holds, `symmetry_discovery method:=feedback`)',
                  '', '| robot | target torques | holds | converged / duplicate / abandoned starts | '
                  'level-set points | relations found (exact) | closure | analytic | analytic with partners in the '
                  'joint range | matched analytic | wall [s] |', '|' + '---|' * 11]
        for robot, kw in (('2r', {}), ('3r', {'n_starts': 10, 'max_iter': 12})):
            d = fb[robot] = discover_feedback(robot, seed=args.seed, **kw)
            st = d['stats']
            found = ', '.join(f"Υ={tuple(r['upsilon'])} A={np.round(r['A'], 2).tolist()} "
                              f"d/π={np.round(np.array(r['d']) / math.pi, 2).tolist()}" for r in d['exact']) or '-'
            lines.append(f"| {robot} | {d['n_targets']} | {st['holds']} | {st['converged']} / {st['duplicate']} / "
                         f"{st['abandoned']} | {d['n_points']} | {found} | {d['closure']} | {d['analytic']} | "
                         f"{d['analytic_in_range']} | {len(d['matched_analytic'])} | {st['wall_s']:.0f} |")
            if robot == '2r':
                plot_feedback_discovery(d, os.path.join(args.out, 'discovery_feedback_2r.png'))
            print(f"feedback discovery {robot}: {d['closure']} relations in the closure, "
                  f"{len(d['matched_analytic'])} of {d['analytic']} analytic ({st['wall_s']:.0f} s)", flush=True)
        lines.append('')

    # (2) reduction factor
    analytic = sym.analytic_primary_relations_2r(False)
    bcts = sym.BCTS(analytic, reference=BCTS_REFERENCE_2R)
    d0 = next((d for d in disc if d['robot'] == '2r' and d['friction'] == 0), None)
    discovered = [sym.PrimaryRelation.from_dict(r) for r in (d0['exact'] if d0 else [])]
    bcts_disc = sym.BCTS(discovered, reference=BCTS_REFERENCE_2R) if discovered else None
    fb_rels = []
    if fb.get('2r') and fb['2r']['exact']:
        fb_rels = [g for g in sym.close_group([sym.PrimaryRelation.from_dict(r) for r in fb['2r']['exact']])
                   if not g.is_identity()]
    bcts_fb = sym.BCTS(fb_rels, reference=BCTS_REFERENCE_2R) if fb_rels else None
    conds = [('none (whole space)', [], None, False),
             (f'discovered ({len(discovered)} rel., DS in its fundamental domain)', discovered,
              None if bcts_disc is None else bcts_disc.contains, False),
             ('ANALYTIC 8 (upper bound), DS in the BCTS', analytic, bcts.contains, False),
             (f'discovered ({len(discovered)} rel.), basis confined, DS in its fundamental domain', discovered,
              None if bcts_disc is None else bcts_disc.contains, True),
             ('ANALYTIC 8 (upper bound), basis confined, DS in the BCTS', analytic, bcts.contains, True)]
    if fb_rels:
        conds += [(f'discovered by feedback ({len(fb_rels)} rel. in the closure), DS in its BCTS', fb_rels,
                   bcts_fb.contains, False),
                  (f'discovered by feedback ({len(fb_rels)} rel.), basis confined, DS in its BCTS', fb_rels,
                   bcts_fb.contains, True)]
    runs, table = {}, []
    hyper = {'llm': {'radius': 0.1, 'sigma': 0.05, 'max_prototypes': 20000}, 'trig': {}}
    for learner in ('llm', 'trig'):
        b = budget if learner == 'llm' else min(budget, 200)
        none_curve = None
        for label, rels, region, basis in conds:
            if basis and (learner != 'trig' or not rels):
                continue
            bb = b * (NOSYM_FACTOR if (learner == 'llm' and not rels) else 1)    # the no-symmetry run: a longer budget
            cps = (set(range(1, bb + 1)) if learner == 'trig'
                   else set(int(x) for x in np.geomspace(5, bb, 28).astype(int)) | {b, bb})
            r = learn_ds(learner, rels, region, bb, cps, seed=args.seed, hyper=hyper[learner], basis=basis)
            runs[(learner, label)] = r
            curve_b = [c for c in r['curve'] if c[0] <= b]
            final = curve_b[-1][1]
            if none_curve is None:
                none_curve = r['curve']
                table.append((learner, label, bb, final, r['curve'][-1][1], None, None, None, r['augmented'],
                              bcts.fraction_discovered(r['visited'][:b]), r['wall_s']))
                continue
            E = final if learner == 'llm' else TRIG_THRESHOLD     # trig: its errors end at the settling noise floor
            n_sym = samples_to_reach(curve_b, E)
            n_none = samples_to_reach(none_curve, E)
            red = (n_none / n_sym) if n_none else None
            table.append((learner, label, b, final, None, n_sym, n_none, red, r['augmented'],
                          bcts.fraction_discovered(r['visited']), r['wall_s']))
    lines += ['## 2. Reduction factor, 2R Direction Sampling', '',
              'Error = torque RMSE of Ĝ over a 41x41 grid of the whole joint range (ground truth, judge only). '
              'For each run with symmetries: E = its error after the budget (llm) or 1e-3 Nm (trig, whose errors end '
              'at the ~1e-5 Nm settling noise floor); reduction = real samples the run '
              'WITHOUT symmetries (DS over the whole space, ' + f'{NOSYM_FACTOR}x the budget for llm) needs to reach E, divided by '
              'the samples the run with symmetries needed to reach E (learning-curve checkpoints: every sample '
              'for trig, 28 log-spaced for llm). Real samples include the settled SST-exploration samples.', '',
              '| learner | relations | real samples | RMSE at budget [Nm] | samples to reach E (with) | '
              'samples to reach E (without) | reduction | augmented samples | BCTS cells visited | wall [s] |',
              '|' + '---|' * 10]
    for lr, label, b, fe, fe_ext, ns, nn, red, na, frac, w in table:
        if ns is None and nn is None and red is None:
            lines.append(f"| {lr} | {label} | {b} | {fe:.4g} (at {b // (NOSYM_FACTOR if lr == 'llm' else 1)}); "
                         f"{fe_ext:.4g} (at {b}) | - | - | 1 | {na} | {100 * frac:.1f} % | {w:.1f} |")
        else:
            without, red_s = reduction_cells(ns, nn, NOSYM_FACTOR * b if lr == 'llm' else b)
            lines.append(f"| {lr} | {label} | {b} | {fe:.4g} | {ns} | {without} | "
                         f"{red_s} | {na} | {100 * frac:.1f} % | {w:.1f} |")
    lines.append('')
    if not args.quick:
        fb3 = [sym.PrimaryRelation.from_dict(r) for r in fb['3r']['exact']] if fb.get('3r') else None
        print('3R reduction runs ...', flush=True)
        lines += reduction_3r(budget, args.seed, fb3)

    # (3) paper's DS row (llm, analytic relations, DS in the BCTS) and the no-sym run for comparison
    lines += ['## 3. Paper DS row (Sec. V-B: 3e5 samples, 82.197 % of the BCTS, 4.5 mm inside / 2.8 mm outside)',
              '', f'BCTS = Dirichlet domain of the analytic 2R group around p0 = {np.round(BCTS_REFERENCE_2R, 3).tolist()} '
              '(-pi <= q1 <= 0, -pi <= q1+q2 <= -pi/2: the paper\'s parallelogram moved into the region that is '
              'stable under constant torque). Targets: 15 random configurations inside the BCTS, 13 outside. '
              'Open loop = place at q*, apply Ĝ(q*), tip error where the arm ends (settled, crept until the 20 s '
              'timeout, or at a joint limit: every outcome counts), over the targets that are stable under a '
              'constant torque (only those can be held that way; ground-truth stiffness, evaluation only). '
              'PD + Ĝ feed-forward = ArmSim.hold (kp 100 Nm/rad, kd 5 Nm s/rad), steady-state tip error.', '',
              '| run | samples | BCTS discovered | inside: stable (settled) | inside RMSE open loop [m] | '
              'inside RMSE PD+Ĝ [m] | inside torque RMSE [Nm] | outside: stable (settled) | outside RMSE open loop [m] | '
              'outside RMSE PD+Ĝ [m] | outside torque RMSE [Nm] |', '|' + '---|' * 11]
    rows = {}
    for lr, label, *_ in table:
        r = runs[(lr, label)]
        row = ds_row(r['model'], bcts, r['visited'])
        if lr == 'llm':
            rows[label] = row
        i, o = row['inside'], row['outside']
        lines.append(f"| {lr}, {label} | {len(r['visited'])} | {100 * row['bcts_fraction_discovered']:.1f} % | "
                     f"{_stable_cell(i, 15)} | {i['open_loop_rmse_m']:.2e} | {i['pd_ff_rmse_m']:.2e} | "
                     f"{i['torque_rmse_nm']:.3g} | {_stable_cell(o, 13)} | {o['open_loop_rmse_m']:.2e} | "
                     f"{o['pd_ff_rmse_m']:.2e} | {o['torque_rmse_nm']:.3g} |")
    lines.append('| paper (DS, Sec. V-B) | 300000 | 82.197 % | 15 | 4.5e-03 | - | - | 13 | 2.8e-03 | - | - |')
    lines += ['', f'Total wall time {time.perf_counter() - t_all:.0f} s.']

    plot_bcts(bcts, {k[1]: v for k, v in runs.items() if k[0] == 'llm'}, os.path.join(args.out, 'bcts_2r.png'))
    plot_curves({f'{k[0]}: {k[1]}': v['curve'] for k, v in runs.items()}, os.path.join(args.out, 'curves_2r.png'))
    if rows:
        plot_ds_targets(next(iter(rows.values())), os.path.join(args.out, 'ds_targets_2r.png'))
    text = '\n'.join(lines) + '\n'
    with open(os.path.join(args.out, 'table.md'), 'w') as f:
        f.write(text)
    with open(os.path.join(args.out, 'results.json'), 'w') as f:
        json.dump({'discovery': [{k: v for k, v in d.items() if k not in ('level_sets', 'trajectories')}
                                 for d in disc],
                   'feedback_discovery': {k: {kk: vv for kk, vv in v.items() if kk not in ('level_sets', 'history')}
                                          for k, v in fb.items()},
                   'reduction': [dict(zip(('learner', 'relations', 'samples', 'rmse_at_budget', 'rmse_extended',
                                           'samples_to_reach_with', 'samples_to_reach_without', 'reduction',
                                           'augmented', 'bcts_cells_visited', 'wall_s'), t))
                                 for t in table],
                   'curves': {f'{k[0]}: {k[1]}': v['curve'] for k, v in runs.items()},
                   'ds_row': rows}, f, indent=1, default=float)
    print(text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
