"""Paper Sec. V-B-3 side by side: batch learning of the 3R with lattice sampling.

Rows: (a) N = 700 lattice configurations in the BCTS (restricted to the joint
range) + the ANALYTIC primary relations, (b) N = 11250 over the whole joint
range (the paper's two rows), (c) a control: 700 over the whole range
without symmetries, and (d) 5000 over the whole range fitted by trig with its
basis confined by the analytic relations (fewer samples than row b).  Each: held through the arm node's /arm/hold_request,
0.2 Nm Gaussian torque noise (seeded), fitted in batch by the 20-neuron MLP
and by trig; tested on 64 targets (4x4x4 cell centres over the joint range)
against the exact G.  Writes a markdown table to stdout (runs in runs/batch_experiment/).

    python bench/batch_experiment.py [--quick] [--seed 0]
"""
import argparse
import json
import os
import sys

from isl_ros.tools import batch

ROWS = [('a', 700, True), ('b', 11250, False), ('c', 700, False), ('d', 5000, False)]
PAPER = {'a': (0.04, 0.0034), 'b': (0.041, 0.005), 'c': (None, None), 'd': (None, None)}
# learners per row: the paper's network and trig; trig_basis = trig confined by the analytic relations
KINDS = {'a': ('mlp', 'trig,trig_basis'), 'b': ('mlp', 'trig'), 'c': ('mlp', 'trig'), 'd': ('trig_basis', 'trig')}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--quick', action='store_true', help='N/10 (smoke run)')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--out', default='runs/batch_experiment')
    ap.add_argument('--reuse', action='store_true',
                    help="reuse a row's metrics.json if its run directory already has one (same arguments)")
    ap.add_argument('--rows', nargs='*', default=[r[0] for r in ROWS], help='subset of the rows (a b c d)')
    ap.add_argument('--result', default='bench/results/batch_lattice',
                    help='result file stem (writes STEM.json and STEM.md via isl_ros.results)')
    a = ap.parse_args(argv)
    res = []
    for tag, N, sym in [r for r in ROWS if r[0] in a.rows]:
        N = max(20, N // 10) if a.quick else N
        argv_b = ['--robot', '3r', '--lattice', str(N), '--learner', KINDS[tag][0], '--compare', KINDS[tag][1],
                  '--seed', str(a.seed), '--out', os.path.join(a.out, f'{tag}_{N}_{"bcts" if sym else "whole"}'),
                  '--quiet'] + (['--symmetries'] if sym else [])
        out = argv_b[argv_b.index('--out') + 1]
        if a.reuse and os.path.exists(os.path.join(out, 'metrics.json')):
            with open(os.path.join(out, 'metrics.json')) as fh:
                res.append((tag, N, sym, json.load(fh)))
            print(f'[batch_experiment] row {tag}: reusing {out}/metrics.json', file=sys.stderr, flush=True)
            continue
        print(f'[batch_experiment] row {tag}: {" ".join(argv_b)}', file=sys.stderr, flush=True)
        res.append((tag, N, sym, batch.run(batch.parse_args(argv_b))))
    lines = []

    def emit(text=''):
        lines.append(text)
        print(text, flush=True)

    emit('| row | sampling | held samples (arm) | training samples | learner | training RMSE [Nm] '
          '| testing RMSE, 64 targets [Nm] | per component: train / test [Nm] | paper train / test [Nm] |')
    emit('|---|---|---|---|---|---|---|---|---|')
    for tag, N, sym, m in res:
        where = f'lattice N={N} in the BCTS + analytic relations' if sym else f'lattice N={N}, whole joint range'
        for k, r in m['learners'].items():
            p = PAPER[tag]
            ps = f'{p[0]} / {p[1]}' if (p[0] is not None and k == 'mlp') else '-'
            emit(f"| {tag} | {where} | {m['held_samples']} | {m['training_samples']} | {k} "
                  f"| {r['train_rmse_nm']:.4f} | {r['test_rmse_nm']:.4f} "
                  f"| {r['train_rmse_component_nm']:.4f} / {r['test_rmse_component_nm']:.4f} | {ps} |")
    m0 = res[0][3]
    emit()
    emit(f"Noise {m0['noise_nm']} Nm (std per joint), seed {a.seed}.  RMSE = sqrt(mean_i |tau_hat_i - tau_i|^2) "
          f"(Euclidean norm over the {3} joints, isl_ros.metrics); 'per component' divides by sqrt(3).  "
          f"Training RMSE is against the noisy training torques (as in the paper), so it cannot fall below "
          f"~{m0['noise_nm'] * 3 ** 0.5:.3f} Nm (row norm) / {m0['noise_nm']} Nm (component).  "
          f"The BCTS restricted to the 3R's joint range is {100 * m0['bcts_fraction_of_range']:.1f}% of it "
          f"(the range is not invariant under the 16 relations), so augmentation multiplies the samples by "
          f"~{m0['training_samples'] / max(1, m0['held_samples']):.1f}, not 16.  "
          f"Relation check (arm): max |dtau| {m0['relation_check']['max_dtau_nm']:.2e} Nm, "
          f"control with a wrong sign pattern {m0['relation_check']['control_wrong_upsilon_min_dtau_nm']:.2f} Nm.")
    emit()
    emit('Statistical floor: with N held samples of independent noise sigma, no unbiased estimator (and no '
          'estimator uniformly over even a one-parameter model class) has an expected error below sigma/sqrt(N) '
          'per component (a least-squares fit with k free coefficients: about sigma*sqrt(k/N)):')
    emit()
    emit('| row | held samples N | floor sigma/sqrt(N), per component [Nm] | as row norm (x sqrt 3) [Nm] | '
          'paper testing RMSE [Nm] |')
    emit('|---|---|---|---|---|')
    for tag, N, sym, m in res:
        f = m['noise_nm'] / m['held_samples'] ** 0.5
        emit(f"| {tag} | {m['held_samples']} | {f:.4f} | {f * 3 ** 0.5:.4f} | {PAPER[tag][1] or '-'} |")
    rows = []
    for tag, N, sym, m in res:
        for k, r in m['learners'].items():
            rows.append({'row': tag, 'lattice_n': N, 'bcts': sym, 'seed': a.seed, 'held_samples': m['held_samples'],
                         'training_samples': m['training_samples'], 'learner': k,
                         'train_rmse_nm': r['train_rmse_nm'], 'test_rmse_nm': r['test_rmse_nm'],
                         'train_rmse_component_nm': r['train_rmse_component_nm'],
                         'test_rmse_component_nm': r['test_rmse_component_nm'],
                         'paper_train_nm': PAPER[tag][0] if k == 'mlp' else None,
                         'paper_test_nm': PAPER[tag][1] if k == 'mlp' else None,
                         'floor_component_nm': m['noise_nm'] / m['held_samples'] ** 0.5,
                         'floor_norm_nm': m['noise_nm'] / m['held_samples'] ** 0.5 * 3 ** 0.5})
    if a.result:
        from isl_ros.results import write_result
        write_result(a.result, {'noise_nm': m0['noise_nm'], 'seed': a.seed, 'quick': a.quick,
                                'bcts_fraction_of_range': m0['bcts_fraction_of_range'],
                                'relation_check': m0['relation_check']},
                     rows, title='Batch learning with lattice sampling (3R, Sec. V-B-3)', table='\n'.join(lines))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
