"""Search a centre configuration per Table 1 task so that the whole grid is
reachable by IK, every target is open-loop stable, and no target needs a
torque near the edge of the set of static torques (|G_j| <= 80 % of its
maximum over the joint range): the SST is estimated as the convex hull of
explored torques, which always lies inside the true set, so a target on its
edge could never be commanded.

Used ONCE, like choosing an experiment's design, to pick the ``centre_q``
column of ``isl_ros.targets.TABLE1``, which has been fixed data since.  It is
the only place where ground truth took part in choosing goals; the learning
side never runs it, and goals for arms without a Table 1 row come from what
the arm showed (``isl_ros.goal_sets``).  Rerun to check the centres."""
import os
import sys
import numpy as np
from dataclasses import replace
from isl_ros.sim.robots import load_spec
from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.targets import TABLE1, task_targets


def score(task, g, s, g_max):
    ts = task_targets(task, s)            # the grid by URDF kinematics; g judges it below
    Q = np.vstack([ts.train_q, ts.test_q])
    unstable = sum(not g.is_stable(q) for q in Q)
    unstable += int(np.sum(np.any(np.abs(g.gravity_torque(Q)) > 0.8 * g_max, axis=1)))
    margin = min(np.min(ts.train_q - s.lower), np.min(s.upper - ts.train_q))
    return ts.ik_residual_m, unstable, margin


def main(names):
    rng = np.random.default_rng(1)
    for name in names:
        task = TABLE1[name]
        s = load_spec(task.robot)
        g = GroundTruth(s)
        box = rng.uniform(s.lower, s.upper, (4000, s.n))
        g_max = np.abs(g.gravity_torque(box)).max(axis=0)
        best = None
        cands = [np.array(task.centre_q)] + [rng.uniform(s.lower + 0.2, s.upper - 0.2) for _ in range(int(os.environ.get('CANDIDATES', 300)))]
        for q in cands:
            if not g.is_stable(q):
                continue
            t = replace(task, centre_q=tuple(np.round(q, 3)))
            res, uns, margin = score(t, g, s, g_max)
            key = (res > 1e-6, uns, -margin)
            if best is None or key < best[0]:
                best = (key, t.centre_q, res, uns, margin)
            if res < 1e-6 and uns == 0 and margin > 0.3:
                break
        print(name, 'centre_q =', best[1], 'ik residual', best[2], 'unstable', best[3], 'margin', round(best[4], 3), flush=True)


if __name__ == '__main__':
    main(sys.argv[1:] or list(TABLE1))
