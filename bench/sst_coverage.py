"""How much of the 2R's stable BCTS the SST estimate of the exploration phase can reach.

Direction Sampling (Alg. 2 with Alg. 1 l. 15-17) only applies torques inside
the SST estimate.  This runs the exploration phase of
``symmetry_experiment.learn_ds`` (same random walk, same seed) and reports the
share of the stable configurations of the BCTS (a 60x60 grid, stability from
the ground truth: evaluation only) whose gravity torque lies inside the
estimate, for estimates of 60 torques (what ``learn_ds`` uses) and 300 (the
babbler's default).  Near the stability boundary dG/dq is singular, so those
configurations need torques in a thin shell at the SST's edge.

Writes ``bench/results/sst_coverage.{json,md}``.

    python bench/sst_coverage.py
"""
import math
import os
import sys

import numpy as np


def main():
    from isl_ros import symmetry as sym
    from isl_ros.sst import SST
    from isl_ros.sst_exploration import SSTExploration
    from isl_ros.tools import symmetry_experiment as se
    spec = se.load_spec('2r')
    sim, gt = se.ArmSim(spec), se.GroundTruth(spec)
    bcts = sym.BCTS(se.ANALYTIC['2r'](), reference=se.BCTS_REFERENCE_2R)
    ax = np.linspace(-math.pi, math.pi, 61)[:-1] + math.pi / 60
    Q = np.stack(np.meshgrid(ax, ax, indexing='ij'), -1).reshape(-1, 2)
    Q = Q[bcts.contains(Q)]
    Q = Q[[gt.is_stable(q) for q in Q]]
    G = gt.gravity_torque(Q)
    tau_home = np.asarray(se.TAU_HOME['2r'], dtype=float)
    rng = np.random.default_rng(0)
    q_home = sim.settle(tau_home).q
    ex = SSTExploration(tau_home, np.minimum(spec.torque_limits, 50.0), step=0.1, rng=rng)
    print(f'{len(Q)} stable configurations of the BCTS (60x60 grid)')
    rows = []
    for n in (60, 300):
        while len(ex.points) < n:
            r = sim.settle(ex.next_torque())
            if ex.observe(r.tau_applied, r.status, r.q):
                sim.reset(q_home)
        sst = SST(ex.points)
        share = 100 * float(np.mean(sst.contains(G)))
        rows.append({'sst_torques': n, 'stable_bcts_configurations': int(len(Q)), 'share_held_percent': share})
        print(f'SST estimate from {n} torques: holds the gravity torque of {share:.1f} % of them')
    sim.close()
    gt.close()
    from isl_ros.results import write_result
    write_result(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results', 'sst_coverage'),
                 {'grid': '60x60', 'seed': 0}, rows, title="Share of the 2R's stable BCTS the SST estimate holds")
    return 0


if __name__ == '__main__':
    sys.exit(main())
