"""The reference loop: the same learning algorithm as the live node graph, in a plain Python loop.

No ROS: the babbler's steps (SST exploration, Alg. 1 / Alg. 2), the learner
update and the arm's settling are called directly, in the same order as the
messages flow between the nodes.  It is the reference for the benchmark's ROS
overhead ratio and a fast way to tune hyper-parameters.  (It uses ArmSim, the
same physics as the arm node; the learner sees only (τ+, q+, w) samples.)
"""
import time

import numpy as np

from isl_ros.direction_sampling import DirectionSampling
from isl_ros.goal_babbling import ExploratoryNoise, GoalBabbling
from isl_ros.learners import make_learner
from isl_ros.sst import SST
from isl_ros.sst_exploration import SSTExploration
from isl_ros.targets import TAU_HOME


def run(spec, sim, goals, *, learner='llm', hyper=None, tau_home=None, max_samples=1000,
        sst_samples=200, sst_step=0.1, torque_box=None, L=10, p_home=1e-4, noise_amplitude=0.003,
        noise_slope=0.003, noise_step=0.1, seed=0, learn_from_sst=True, mode='goal_babbling',
        epsilon=0.05, callback=None, every=0, sst_margin=0.0):
    """Learn for ``max_samples`` samples; returns (model, samples array, stats dict).

    ``goals`` None: Goal Babbling's goals are chosen from the configurations the
    arm settled at during the SST exploration (``goal_sets.choose_goals``, as the
    babbler does without goals; ``stats['goals']``).  ``callback(model,
    n_samples)`` is called every ``every`` samples (e.g. to record a learning curve).
    ``sst_margin``: as the babbler's parameter (grow the SST estimate by settled torques up to
    that far outside it).
    """
    n = spec.n
    rng = np.random.default_rng(seed)
    if tau_home is None:
        tau_home = TAU_HOME.get(spec.name, np.zeros(n))
    tau_home = np.asarray(tau_home, dtype=float)
    box = np.minimum(spec.torque_limits, 50.0) if torque_box is None else np.asarray(torque_box)
    model = make_learner(learner, n, tau_home=tau_home, **(hyper or {}))
    samples = []
    stats = {'settles': 0, 'joint_limit': 0, 'sst_invalid': 0}
    t0 = time.perf_counter()

    def settle(tau):
        stats['settles'] += 1
        r = sim.settle(tau)
        return r.status, r.q, r.tau_applied

    def emit(tau, q, w):
        samples.append(np.concatenate([[len(samples) + 1, w], tau, q]))
        model.partial_fit(q[None, :], tau[None, :], sample_weight=[w])
        if callback is not None and every and len(samples) % every == 0:
            callback(model, len(samples))

    for _ in range(5):                      # the babbler retries too
        status, q_home, _ = settle(tau_home)
        if status == 'settled':
            break
    if status != 'settled':
        raise RuntimeError(f'tau_home does not hold the arm ({status})')
    explorer = SSTExploration(tau_home, box, step=sst_step, rng=rng)
    valid = 0
    while valid < sst_samples:
        status, q, tau = settle(explorer.next_torque())
        if explorer.observe(tau, status, q):
            stats['sst_invalid'] += 1
            sim.reset(q_home)          # homing after a limit hit, as the babbler does (/arm/reset)
        else:
            valid += 1
            if learn_from_sst:
                emit(tau, q, 1.0)
    sst = SST(explorer.points)
    span = np.ptp(sst.points, axis=0)
    noise = ExploratoryNoise(n, scale_b=noise_amplitude * span, scale_A=noise_slope * span,
                             delta=noise_step, rng=rng)
    if mode == 'goal_babbling' and goals is None:
        from isl_ros.goal_sets import choose_goals
        goals = choose_goals(np.array(explorer.valid_q), lower=spec.lower, upper=spec.upper)
    stats['goals'] = goals
    if mode == 'goal_babbling':
        scheme = GoalBabbling(goals, q_home=q_home, tau_home=tau_home, L=L, p_home=p_home, noise=noise,
                              sst=sst, rng=rng, sst_margin=sst_margin)
    else:
        scheme = DirectionSampling(q_home=q_home, tau_home=tau_home, lower=spec.lower, upper=spec.upper,
                                   epsilon=epsilon, p_home=p_home, noise=noise, sst=sst, rng=rng,
                                   sst_margin=sst_margin)
    t_babble = time.perf_counter()
    changes_seen = getattr(model, 'changes_detected', 0)
    while len(samples) < max_samples:
        if getattr(model, 'restarts_on_change', False) and model.changes_detected > changes_seen:
            changes_seen = model.changes_detected        # the learner started over: so does babbling, from home
            stats['change_homes'] = stats.get('change_homes', 0) + 1
            sim.reset(q_home)
            scheme.reset(q_home)
        q_star = scheme.next_target()
        tau_plus, _ = scheme.command(model.predict(q_star))
        status, q_plus, tau_applied = settle(tau_plus)
        sample = scheme.observe(q_plus, status)
        if status == 'joint_limit':
            stats['joint_limit'] += 1
            sim.reset(q_home)
            scheme.reset(q_home)
            continue
        if status != 'settled':          # timeout: dropped, babbling goes on from here (as the babbler)
            stats['timeouts'] = stats.get('timeouts', 0) + 1
            scheme.reset(q_plus)
            continue
        if sample is not None:
            emit(tau_applied, q_plus, sample[2])
    stats['wall_s'] = time.perf_counter() - t0
    stats['babble_wall_s'] = time.perf_counter() - t_babble
    stats['sst_points'] = explorer.points
    return model, np.array(samples), stats
