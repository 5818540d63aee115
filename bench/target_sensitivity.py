"""How much torque error the DS row's least stiff stable target tolerates open loop.

For the DS row's targets (``symmetry_experiment.ds_targets``), takes the
stable one with the smallest stiffness eigenvalue of dG/dq, applies the true
gravity torque plus an offset of each magnitude in 8 directions (ground truth:
this is evaluation, not learning), lets the arm settle as ``ds_row`` does, and
prints the outcome and the tip error.  The same for the stiffest target, for
comparison.

Writes ``bench/results/target_sensitivity.{json,md}``.

    python bench/target_sensitivity.py
"""
import os
import sys

import numpy as np

MAGNITUDES = (0.002, 0.005, 0.01, 0.02, 0.035)


def main():
    from isl_ros import symmetry as sym
    from isl_ros.tools import symmetry_experiment as se
    from isl_ros.evaluation import SETTLE_MAX_TIME
    spec = se.load_spec('2r')
    sim, gt = se.ArmSim(spec), se.GroundTruth(spec)
    bcts = sym.BCTS(se.ANALYTIC['2r'](), reference=se.BCTS_REFERENCE_2R)
    Q = np.concatenate(se.ds_targets(bcts))
    stable = [q for q in Q if gt.is_stable(q)]
    k = [gt.stiffness_eigenvalues(q).min() for q in stable]
    rows, text = [], []
    for name, q in (('least stiff', stable[int(np.argmin(k))]), ('stiffest', stable[int(np.argmax(k))])):
        G = gt.gravity_torque(q[None])[0]
        k_min = float(gt.stiffness_eigenvalues(q).min())
        text += [f'{name} stable target q = {np.round(q, 3).tolist()}, smallest stiffness eigenvalue '
                 f'{k_min:.3f} Nm/rad, G = {np.round(G, 3).tolist()} Nm', '',
                 '| torque offset [Nm] | outcome: tip error [mm], 8 directions |', '|---|---|']
        for mag in MAGNITUDES:
            cells = []
            for ang in np.linspace(0, 2 * np.pi, 8, endpoint=False):
                sim.reset(q)
                r = sim.settle(G + mag * np.array([np.cos(ang), np.sin(ang)]), vel_tol=1e-6, max_time=SETTLE_MAX_TIME)
                e = np.linalg.norm(gt.ee_position(r.q[None]) - gt.ee_position(q[None])) * 1e3
                cells.append(f'{r.status}: {e:.1f}')
                rows.append({'target': name, 'k_min': k_min, 'offset_nm': mag, 'direction_rad': float(ang),
                             'status': r.status, 'tip_error_mm': float(e)})
            text.append(f"| {mag} | {', '.join(cells)} |")
        text.append('')
    sim.close()
    gt.close()
    print('\n'.join(text))
    from isl_ros.results import write_result
    write_result(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results', 'target_sensitivity'),
                 {'magnitudes_nm': list(MAGNITUDES), 'settle_max_time_s': SETTLE_MAX_TIME}, rows,
                 title='Torque error the DS row\'s least and most stiff stable targets tolerate open loop',
                 table='\n'.join(text))
    return 0


if __name__ == '__main__':
    sys.exit(main())
