"""How much torque error the DS row's least stiff stable target tolerates open loop.

For the DS row's targets (``symmetry_experiment.ds_targets``), takes the
stable one with the smallest stiffness eigenvalue of dG/dq, applies the true
gravity torque plus an offset of each magnitude in 8 directions (ground truth:
this is evaluation, not learning), lets the arm settle as ``ds_row`` does, and
prints the outcome and the tip error.  The same for the stiffest target, for
comparison.

    python bench/target_sensitivity.py
"""
import sys

import numpy as np

MAGNITUDES = (0.002, 0.005, 0.01, 0.02, 0.035)


def main():
    from isl_ros import symmetry as sym
    from isl_ros.tools import symmetry_experiment as se
    spec = se.load_spec('2r')
    sim, gt = se.ArmSim(spec), se.GroundTruth(spec)
    bcts = sym.BCTS(se.ANALYTIC['2r'](), reference=se.BCTS_REFERENCE_2R)
    Q = np.concatenate(se.ds_targets(bcts))
    stable = [q for q in Q if gt.is_stable(q)]
    k = [gt.stiffness_eigenvalues(q).min() for q in stable]
    for name, q in (('least stiff', stable[int(np.argmin(k))]), ('stiffest', stable[int(np.argmax(k))])):
        G = gt.gravity_torque(q[None])[0]
        print(f'{name} stable target q = {np.round(q, 3).tolist()}, smallest stiffness eigenvalue '
              f'{gt.stiffness_eigenvalues(q).min():.3f} Nm/rad, G = {np.round(G, 3).tolist()} Nm')
        print('| torque offset [Nm] | outcome: tip error [mm], 8 directions |')
        print('|---|---|')
        for mag in MAGNITUDES:
            cells = []
            for ang in np.linspace(0, 2 * np.pi, 8, endpoint=False):
                sim.reset(q)
                r = sim.settle(G + mag * np.array([np.cos(ang), np.sin(ang)]), vel_tol=1e-6, max_time=20.0)
                e = np.linalg.norm(gt.ee_position(r.q[None]) - gt.ee_position(q[None])) * 1e3
                cells.append(f'{r.status}: {e:.1f}')
            print(f"| {mag} | {', '.join(cells)} |")
        print()
    sim.close()
    gt.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
