"""Evaluation of a learned inverse statics model Ĝ -- the only place (besides
benchmarks) that uses the simulator's ground truth.

* Task-space error (the paper's measure, Table 1): for each target q*, place
  the arm at q* at rest, command Ĝ(q*) open loop, let it settle, and measure
  the tip's distance from where q* puts it.  RMSE over targets, in metres.
  Targets that cannot be held open loop (∂G/∂q not positive definite) are
  named and evaluated by their torque error only.
* Torque RMSE of Ĝ against the exact G [Nm], on a grid over the whole joint
  range and over the visited region (grid points within ``visit_radius`` of a
  configuration the learner was trained on).
"""
import numpy as np

from isl_ros.metrics import rmse
from isl_ros.sim.arm_sim import ArmSim
from isl_ros.sim.ground_truth import GroundTruth


def joint_grid(lower, upper, points_per_joint):
    """A regular grid over the joint box (rows are configurations)."""
    lines = [np.linspace(lo, hi, points_per_joint) for lo, hi in zip(lower, upper)]
    return np.stack([m.ravel() for m in np.meshgrid(*lines, indexing='ij')], axis=1)


class Evaluator:
    """Ground-truth judge for one robot (owns a private ArmSim and GroundTruth)."""

    def __init__(self, spec, *, settle_max_time=20.0, vel_tol=1e-6, hold_time=0.2):
        self.spec = spec
        self.gt = GroundTruth(spec)
        self.sim = ArmSim(spec)
        self.settle_kw = dict(vel_tol=vel_tol, hold_time=hold_time, max_time=settle_max_time)

    def close(self):
        self.gt.close()
        self.sim.close()

    def stable_mask(self, Q):
        return np.array([self.gt.is_stable(q) for q in np.atleast_2d(Q)], dtype=bool)

    def hold(self, Q, tau):
        """Place the arm at each q, command tau open loop, return settled configurations and statuses."""
        Q = np.atleast_2d(Q)
        out, status = np.empty_like(Q), []
        for i, (q, t) in enumerate(zip(Q, np.atleast_2d(tau))):
            self.sim.reset(q)
            r = self.sim.settle(t, **self.settle_kw)
            out[i] = r.q
            status.append(r.status)
        return out, status

    def task_errors(self, Q, tau_hat):
        """Per-target tip distance [m] after holding Ĝ(q*) open loop, and statuses."""
        Q = np.atleast_2d(Q)
        reached, status = self.hold(Q, tau_hat)
        d = np.linalg.norm(self.gt.ee_position(reached) - self.gt.ee_position(Q), axis=1)
        return d, reached, status

    def curve_point(self, Q, tau_hat, n_train):
        """One learning-curve point: (training task RMSE [m], testing task RMSE [m], torque RMSE [Nm]).

        ``Q`` stacks the training targets (the first ``n_train`` rows) and the testing
        targets; ``tau_hat`` is Ĝ at each.  The one place the learning curve's
        measure is defined (``learn``'s monitor and the benchmarks call it).
        """
        d, _, status = self.task_errors(Q, tau_hat)
        ok = np.array([s == 'settled' for s in status])
        tr, te = d[:n_train][ok[:n_train]], d[n_train:][ok[n_train:]]
        return (float(np.sqrt(np.mean(tr ** 2))) if len(tr) else float('nan'),
                float(np.sqrt(np.mean(te ** 2))) if len(te) else float('nan'),
                rmse(tau_hat, self.gt.gravity_torque(Q)))

    def evaluate_targets(self, predict, Q, label):
        """Everything about one target set: errors, stability, statuses (a dict of arrays)."""
        Q = np.atleast_2d(Q)
        tau_hat = predict(Q)
        G = self.gt.gravity_torque(Q)
        stable = self.stable_mask(Q)
        d, reached, status = self.task_errors(Q, tau_hat)
        held = stable & np.array([s == 'settled' for s in status])
        return {
            'label': label, 'q': Q, 'x': self.gt.ee_position(Q), 'reached_q': reached,
            'reached_x': self.gt.ee_position(reached), 'task_error_m': d, 'status': status,
            'stable': stable, 'held': held, 'tau_hat': tau_hat, 'G': G,
            'torque_error_nm': np.linalg.norm(tau_hat - G, axis=1),
            'task_rmse_m': float(np.sqrt(np.mean(d[held] ** 2))) if held.any() else float('nan'),
            'torque_rmse_nm': rmse(tau_hat, G),
            'unstable_targets': [i for i in range(len(Q)) if not stable[i]],
        }

    def torque_rmse_grid(self, predict, *, points_per_joint=None, visited=None, visit_radius=0.3):
        """Torque RMSE over a joint grid (whole range) and over its visited part."""
        n = self.spec.n
        ppj = points_per_joint or {1: 200, 2: 41, 3: 15, 4: 9}.get(n, 6)
        Q = joint_grid(self.spec.lower, self.spec.upper, ppj)
        G = self.gt.gravity_torque(Q)
        P = predict(Q)
        res = {'grid_points': len(Q), 'torque_rmse_full_nm': rmse(P, G)}
        if visited is not None and len(visited):
            from scipy.spatial import cKDTree
            dist, _ = cKDTree(np.atleast_2d(visited)).query(Q)
            m = dist <= visit_radius
            res['visited_grid_points'] = int(m.sum())
            res['torque_rmse_visited_nm'] = rmse(P[m], G[m]) if m.any() else float('nan')
        return res
