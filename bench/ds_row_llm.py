"""The paper's Direction Sampling row with the paper's learner (LLM), at long budgets.

Section 2.4 of EXPERIMENTS.md stops the LLM at 3000 samples.  This bench lets it
run on: Direction Sampling in the BCTS of the 2R's primary relations (the group
that ``symmetry_discovery method:=feedback`` discovers, which is the analytic
one), each sample augmented with its partners, and evaluates the DS row at
log-spaced checkpoints -- open-loop task RMSE on 15 targets inside the BCTS and
13 outside (only the open-loop-holdable ones count), as in
``symmetry_experiment.ds_row``.  The paper: 4.5 mm inside / 2.8 mm outside after
3e5 samples.  ``--without`` runs the same learner without symmetries (DS over
the whole space) for comparison.  Writes bench/results/ds_row_llm.md.

    python bench/ds_row_llm.py [--samples 150000] [--without 0]
"""
import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from bench_learning import machine  # noqa: E402

# the Table 1 LLM settings (learners.llm.ONLINE_DEFAULTS) with the radius of section 2's runs
HYPER = {'radius': 0.1, 'sigma': 0.05, 'learning_rate': 0.8, 'matrix_rate': 1.0, 'rate_decay': 300.0,
         'max_prototypes': 20000}
PAPER = {'inside_m': 4.5e-3, 'outside_m': 2.8e-3, 'samples': 300000}


def run(label, relations, region, budget, bcts, seed):
    from isl_ros.tools import symmetry_experiment as se
    cps = set(int(x) for x in np.geomspace(5000, budget, 8).astype(int)) | {budget}
    rows = []
    t0 = time.perf_counter()

    def on_checkpoint(n, model, visited):
        row = se.ds_row(model, bcts, np.array(visited))
        rows.append((n, row['inside']['open_loop_rmse_m'], row['inside']['open_loop_holdable'],
                     row['outside']['open_loop_rmse_m'], row['outside']['open_loop_holdable'],
                     row['inside']['torque_rmse_nm'], row['outside']['torque_rmse_nm'],
                     100 * row['bcts_fraction_discovered'], time.perf_counter() - t0))
        r = rows[-1]
        print(f'[{label}] {n:7d} samples: inside {r[1] * 1e3:.1f} mm ({r[2]}/15 holdable), outside '
              f'{r[3] * 1e3:.1f} mm ({r[4]}/13), torque {r[5]:.3f} / {r[6]:.3f} Nm, {r[8]:.0f} s', flush=True)
    se.learn_ds('llm', relations, region, budget, cps, seed=seed, hyper=HYPER, on_checkpoint=on_checkpoint)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--samples', type=int, default=150000, help='real samples with symmetries (0 = no such run)')
    ap.add_argument('--without', type=int, default=0, help='real samples of a run without symmetries (0 = none)')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--out', default=os.path.join(HERE, 'results', 'ds_row_llm.md'))
    args = ap.parse_args(argv)
    from isl_ros import symmetry as sym
    from isl_ros.tools import symmetry_experiment as se
    fb = se.discover_feedback('2r', seed=args.seed)
    rels = [g for g in sym.close_group([sym.PrimaryRelation.from_dict(r) for r in fb['exact']])
            if not g.is_identity()]
    print(f"feedback discovery: {len(rels)} relations ({len(fb['matched_analytic'])} of {fb['analytic']} analytic)",
          flush=True)
    bcts = sym.BCTS(rels, reference=se.BCTS_REFERENCE_2R)
    runs = [('with symmetries', run('with', rels, bcts.contains, args.samples, bcts, args.seed))] \
        if args.samples else []
    if args.without:
        runs.append(('without symmetries', run('without', [], None, args.without, bcts, args.seed)))
    lines = ['# The DS row with the LLM at long budgets (bench/ds_row_llm.py)', '', f'Machine: {machine()}.', '',
             f"LLM {HYPER}; relations: the {len(rels)} discovered by feedback; paper: "
             f"{PAPER['inside_m'] * 1e3} mm inside / {PAPER['outside_m'] * 1e3} mm outside after "
             f"{PAPER['samples']} samples.  Open-loop RMSE over the holdable targets.", '',
             '| run | samples | inside RMSE [mm] | inside holdable | outside RMSE [mm] | outside holdable | '
             'torque RMSE inside / outside [Nm] | BCTS discovered | wall [s] |', '|' + '---|' * 9]
    for label, rows in runs:
        for n, ri, hi, ro, ho, ti, to, frac, w in rows:
            lines.append(f'| {label} | {n} | {ri * 1e3:.2f} | {hi}/15 | {ro * 1e3:.2f} | {ho}/13 | '
                         f'{ti:.3f} / {to:.3f} | {frac:.1f} % | {w:.0f} |')
    lines.append('')
    with open(args.out, 'w') as f:
        f.write('\n'.join(lines))
    print('\n'.join(lines))
    return 0


if __name__ == '__main__':
    sys.exit(main())
