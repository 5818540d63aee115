"""The paper's Direction Sampling row with the paper's learner (LLM), side by side.

The paper (Sec. V-B-2): Direction Sampling in the BCTS of the 2R, 3e5 samples,
82.197 % of the BCTS discovered, 4.5 mm RMSE on 15 targets inside the BCTS and
2.8 mm on 13 outside.  This bench runs the same row with the LLM in a plain loop
(``symmetry_experiment.learn_ds``): with symmetries (DS in the BCTS of the
relations that ``symmetry_discovery method:=feedback`` discovers, each sample
augmented with its partners) and without (DS over the whole space), and judges
the DS row at log-spaced checkpoints (``symmetry_experiment.ds_row``): the
open-loop tip error where the arm ends under G_hat(q*), over every target that is
stable under a constant torque, failures included.

Two options of this repo change the learner and the babbling, each against the
paper's version:

* ``--fit rls``: the LLM's local linear models are fitted exactly (weighted
  recursive least squares) instead of by the paper's gradient step (Eq. 4).
* ``--sst-margin M``: a noisy torque up to M spans outside the SST estimate is
  applied as it is and grows the estimate if the arm settles, instead of being
  moved to the nearest vertex (Alg. 1 l. 15-17).  Without it Direction Sampling
  cannot reach the BCTS near the stability boundary (the SST estimate from the
  exploration phase contains the torques of only about 62 % of it).

The reduction factor is the samples the run without symmetries needs to reach
the paper's two errors and stay there (both, from a checkpoint on), over the
samples the run with symmetries needs; where the run without symmetries does
not reach them, no factor is claimed ("not reached in N samples").  Writes a markdown table and a PNG.

    python bench/ds_row_llm.py [--fit rls] [--sst-margin 0.02] [--samples 40000] [--without 320000]
    python bench/ds_row_llm.py --from-json bench/results/ds_row_llm.json --out bench/results/ds_row_llm.md
"""
import argparse
import json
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
PAPER = {'inside_m': 4.5e-3, 'outside_m': 2.8e-3, 'samples': 300000, 'bcts_discovered': 82.197}


def run(label, relations, region, budget, bcts, seed, hyper, sst_margin, noise, first=1000, n_checkpoints=12):
    """One learn_ds run; the DS row at each checkpoint.  Returns the rows (dicts)."""
    from isl_ros.tools import symmetry_experiment as se
    cps = set(int(x) for x in np.geomspace(first, budget, n_checkpoints).astype(int)) | {budget}
    rows = []
    t0 = time.perf_counter()

    def on_checkpoint(n, model, visited):
        row = se.ds_row(model, bcts, np.array(visited))
        i, o = row['inside'], row['outside']
        rows.append({'n': n, 'inside': i, 'outside': o, 'bcts': 100 * row['bcts_fraction_discovered'],
                     'wall': time.perf_counter() - t0})
        print(f"[{label}] {n:7d} samples: inside {i['open_loop_rmse_m'] * 1e3:.2f} mm "
              f"(max {i['open_loop_max_m'] * 1e3:.1f}, {i['open_loop_status']}), outside "
              f"{o['open_loop_rmse_m'] * 1e3:.2f} mm (max {o['open_loop_max_m'] * 1e3:.1f}), torque "
              f"{i['torque_rmse_stable_nm']:.4f} / {o['torque_rmse_stable_nm']:.4f} Nm, "
              f"BCTS {rows[-1]['bcts']:.1f} %, {rows[-1]['wall']:.0f} s", flush=True)
    r = se.learn_ds('llm', relations, region, budget, cps, seed=seed, hyper=hyper, on_checkpoint=on_checkpoint,
                    sst_margin=sst_margin, noise_scale=noise)
    for row in rows:
        row['sst_grown'] = r['counters'].get('sst_grown', 0)
        row['dropped'] = r['dropped']
    return rows


def _stable_stiffness(part):
    """Smallest stiffness eigenvalue of each stable target, in the order of open_loop_errors_m."""
    return np.asarray(part['stiffness'])[np.asarray(part['stable'], dtype=bool)]


def rmse_mm(part, floor=0.0):
    """Open-loop RMSE [mm] over the stable targets whose smallest stiffness eigenvalue is >= floor."""
    e = np.asarray(part['open_loop_errors_m'])[_stable_stiffness(part) >= floor]
    return float(np.sqrt(np.mean(e ** 2))) * 1e3 if len(e) else float('nan')


def hold_rmse_mm(part, floor):
    """The issue's measure over all targets [mm]: open loop where a target is stable with smallest
    stiffness eigenvalue >= floor; PD + G_hat where it is not (unstable, or too soft to hold open
    loop in practice)."""
    ol = iter(part['open_loop_errors_m'])
    e = []
    for s, k, pd in zip(part['stable'], part['stiffness'], part['pd_ff_errors_m']):
        o = next(ol) if s else None
        e.append(o if s and k >= floor else pd)
    return float(np.sqrt(np.mean(np.square(e)))) * 1e3


# each: (part, stiffness floor) -> RMSE [mm]
MEASURES = {'open loop': lambda part, floor: rmse_mm(part), 'stiff': rmse_mm, 'hold': hold_rmse_mm}


def reaches(row, measure='open loop', floor=0.0):
    f = MEASURES[measure]
    return (f(row['inside'], floor) <= PAPER['inside_m'] * 1e3
            and f(row['outside'], floor) <= PAPER['outside_m'] * 1e3)


def first_reaching(rows, measure='open loop', floor=0.0):
    """Samples of the first checkpoint from which on every checkpoint reaches both errors
    (isl_ros.reduction's reach and stay; None if the last checkpoint does not)."""
    from isl_ros.reduction import samples_to_reach
    f = MEASURES[measure]
    errors = [[f(r['inside'], floor), f(r['outside'], floor)] for r in rows]
    return samples_to_reach([r['n'] for r in rows], errors, [PAPER['inside_m'] * 1e3, PAPER['outside_m'] * 1e3])


def reduction_text(n_with, n_without, cap, budget_with=None):
    """The factor at the paper's two errors (both runs judged there), or 'not reached' without a factor."""
    from isl_ros.reduction import Reduction
    r = Reduction((PAPER['inside_m'], PAPER['outside_m']), n_without, n_with, cap, budget_with or 0,
                  'without symmetries', 'with symmetries')
    return r.text()


def _median_mm(part):
    e = np.asarray(part['open_loop_errors_m'])
    return float(np.median(e)) * 1e3 if len(e) else float('nan')


def _n_stiff(runs, floor):
    if not runs:
        return 'no run'
    last = runs[0][1][-1]
    k = [int(np.sum(_stable_stiffness(last[p]) >= floor)) for p in ('inside', 'outside')]
    return f"{k[0]} of {last['inside']['open_loop_stable']} inside, {k[1]} of {last['outside']['open_loop_stable']} outside"


def plot(runs, path, title, floor):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.6))
    for label, rows in runs:
        n = [r['n'] for r in rows]
        for part, ls in (('inside', '-'), ('outside', '--')):
            ax[0].loglog(n, [r[part]['open_loop_rmse_m'] * 1e3 for r in rows], ls, marker='o', ms=3,
                         label=f'{label}, {part}')
            ax[1].loglog(n, [hold_rmse_mm(r[part], floor) for r in rows], ls, marker='o', ms=3,
                         label=f'{label}, {part}')
    for part, y, ls in (('inside', PAPER['inside_m'], '-'), ('outside', PAPER['outside_m'], '--')):
        for a in ax[:2]:
            a.axhline(y * 1e3, color='k', ls=ls, lw=0.8, label=f'paper {part} ({y * 1e3} mm at 3e5)')
    ax[0].set(xlabel='real samples', ylabel='open-loop tip RMSE [mm]', title='DS row, stable targets, failures counted')
    ax[1].set(xlabel='real samples', ylabel='hold RMSE [mm]',
              title=f'all targets: open loop if stiff (>= {floor} Nm/rad), else PD + G_hat')
    ax[0].legend(fontsize=7)
    ax[1].legend(fontsize=7)
    # per-target errors at the last checkpoint of each run
    width = 0.8 / len(runs)
    for j, (label, rows) in enumerate(runs):
        last = rows[-1]
        e = np.concatenate([last['inside']['open_loop_errors_m'], last['outside']['open_loop_errors_m']]) * 1e3
        ax[2].bar(np.arange(len(e)) + j * width, np.maximum(e, 1e-3), width, label=f"{label} ({last['n']})")
    k_in = len(runs[0][1][-1]['inside']['open_loop_errors_m'])
    ax[2].axvline(k_in - 0.5 + 0.4, color='k', lw=0.8)
    ax[2].set_yscale('log')
    ax[2].set(xlabel=f'stable target (left of the line: inside the BCTS, {k_in}; right: outside)',
              ylabel='open-loop tip error [mm]', title='per target, last checkpoint')
    ax[2].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def execute(args, argv):
    """Discovery (or the analytic relations) and the runs; returns (command, hyper, relations text, runs)."""
    from isl_ros import symmetry as sym
    from isl_ros.tools import symmetry_experiment as se
    if args.relations == 'feedback':
        fb = se.discover_feedback('2r', seed=args.seed)
        rels = [g for g in sym.close_group([sym.PrimaryRelation.from_dict(r) for r in fb['exact']])
                if not g.is_identity()]
        src = (f"the {len(rels)} discovered by feedback ({len(fb['matched_analytic'])} of {fb['analytic']} "
               'analytic)')
    else:
        rels, src = se.ANALYTIC['2r'](), 'the 7 analytic non-identity relations'
    print(f'relations: {src}', flush=True)
    bcts = sym.BCTS(rels, reference=se.BCTS_REFERENCE_2R)
    hyper = dict(HYPER, local_fit=args.fit)
    runs = []
    if args.samples:
        runs.append(('with symmetries', run('with', rels, bcts.contains, args.samples, bcts, args.seed, hyper,
                                            args.sst_margin, args.noise)))
    if args.without:
        runs.append(('without symmetries', run('without', [], None, args.without, bcts, args.seed, hyper,
                                               args.sst_margin, args.noise)))
    cmd = ('python bench/ds_row_llm.py ' + ' '.join(argv if argv is not None else sys.argv[1:])).strip()
    return cmd, hyper, src, runs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--samples', type=int, default=40000, help='real samples with symmetries (0 = no such run)')
    ap.add_argument('--without', type=int, default=0, help='real samples of a run without symmetries (0 = none)')
    ap.add_argument('--fit', choices=('gradient', 'rls'), default='rls', help="the LLM's local fit")
    ap.add_argument('--sst-margin', type=float, default=0.02, help='babbling sst_margin (0 = Alg. 1 as in the paper)')
    ap.add_argument('--noise', type=float, default=0.003, help='exploratory noise scale, in SST spans')
    ap.add_argument('--relations', choices=('feedback', 'analytic'), default='feedback',
                    help='relations discovered by feedback (about 80 s) or the analytic group')
    ap.add_argument('--stiffness-floor', type=float, default=0.2,
                    help='second RMSE over the stable targets whose smallest eigenvalue of dG/dq is >= this '
                         '(Nm/rad): near the stability boundary a 0.002 Nm torque error already moves the tip mm '
                         '(bench/target_sensitivity.py)')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--out', default=os.path.join(HERE, 'results', 'ds_row_llm.md'))
    ap.add_argument('--from-json', metavar='PATH', help="rewrite the table and plot from a run's .json (no runs)")
    args = ap.parse_args(argv)
    if args.stiffness_floor < 0:
        ap.error('--stiffness-floor must be >= 0')
    if args.sst_margin < 0:
        ap.error('--sst-margin must be >= 0')
    if args.from_json:
        with open(args.from_json) as f:
            saved = json.load(f)
        cmd, hyper, src, runs = saved['command'], saved['hyper'], saved['relations'], saved['runs']
        provenance = {k: saved.get(k) for k in ('git', 'settle_max_time_s', 'started_utc', 'wall_s')}
        args.sst_margin, args.noise, args.seed = saved['sst_margin'], saved['noise'], saved['seed']
        args.fit, args.without = hyper['local_fit'], max([r['n'] for r in runs[1][1]], default=0) if len(runs) > 1 else 0
    else:
        from isl_ros.evaluation import SETTLE_MAX_TIME
        from isl_ros.results import git_state
        started, t0 = time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime()), time.perf_counter()
        git = git_state()
        cmd, hyper, src, runs = execute(args, argv)
        provenance = {'git': git, 'settle_max_time_s': SETTLE_MAX_TIME, 'started_utc': started,
                      'wall_s': round(time.perf_counter() - t0, 1)}
    git = provenance.get('git') or {}
    revision = (f"revision `{git['revision'][:7]}`{' (with uncommitted changes)' if git.get('dirty') else ''}"
                if git.get('revision') else 'revision not recorded')
    settle = provenance.get('settle_max_time_s')
    lines = [f'# The DS row with the LLM (`{cmd}`)', '',
             f"Machine: {machine()}; {revision}; started {provenance.get('started_utc') or 'not recorded'}, "
             f"{provenance.get('wall_s') or '?'} s; open-loop settle time limit "
             f"{f'{settle:g} s' if settle else 'not recorded (20 s before 2026-12-16)'}.", '',
             f"LLM {hyper}; babbling sst_margin {args.sst_margin}, noise {args.noise} spans; relations: {src}; seed {args.seed}.  "
             f"Paper: {PAPER['inside_m'] * 1e3} mm inside / {PAPER['outside_m'] * 1e3} mm outside after "
             f"{PAPER['samples']} samples, {PAPER['bcts_discovered']} % of the BCTS discovered.", '',
             'Open loop: the arm starts at the target q* and gets the constant torque G_hat(q*); the error is the '
             f'tip distance where it ends (settled, crept on until the settle time limit, or at a joint limit), over the '
             'targets that are stable under a constant torque (ground truth, evaluation only).  "stable (settled)": '
             'how many of the 15 / 13 targets are stable, and how many of those settled.', '',
             f'"stiff": the RMSE over the stable targets whose smallest eigenvalue of dG/dq is at least '
             f'{args.stiffness_floor} Nm/rad ({_n_stiff(runs, args.stiffness_floor)}).', '',
             '"hold": the issue\'s measure, over all 15 / 13 targets: open loop where a target is stiff, and PD + '
             'G_hat feed-forward (kp 100 Nm/rad, kd 5 Nm s/rad, steady-state tip error) where it cannot be held open '
             'loop (unstable, or softer than the floor).', '',
             'The last two error columns judge all 15 + 13 targets, unstable ones included: the torque RMSE of '
             'G_hat, and the tip RMSE of PD + G_hat feed-forward (kp 100 Nm/rad, kd 5 Nm s/rad).', '',
             '| run | samples | inside RMSE [mm] | inside RMSE, stiff [mm] | inside median / max [mm] | '
             'inside stable (settled) | outside RMSE [mm] | outside RMSE, stiff [mm] | outside median / max [mm] | '
             'outside stable (settled) | hold RMSE inside / outside [mm] | all targets: torque RMSE inside / '
             'outside [Nm] | all targets: PD + G_hat RMSE inside / outside [mm] | BCTS discovered | SST grown | '
             'wall [s] |', '|' + '---|' * 16]
    for label, rows in runs:
        for r in rows:
            i, o = r['inside'], r['outside']
            fl = args.stiffness_floor
            mark = (' ✓' if reaches(r) else '') + (' H' if reaches(r, 'hold', fl) else '')
            lines.append(
                f"| {label} | {r['n']}{mark} | {i['open_loop_rmse_m'] * 1e3:.2f} | "
                f"{rmse_mm(i, args.stiffness_floor):.2f} | {_median_mm(i):.2f} / "
                f"{i['open_loop_max_m'] * 1e3:.1f} | {i['open_loop_stable']}/15 "
                f"({i['open_loop_status'].get('settled', 0)}) | {o['open_loop_rmse_m'] * 1e3:.2f} | "
                f"{rmse_mm(o, args.stiffness_floor):.2f} | "
                f"{_median_mm(o):.2f} / {o['open_loop_max_m'] * 1e3:.1f} | {o['open_loop_stable']}/13 "
                f"({o['open_loop_status'].get('settled', 0)}) | {hold_rmse_mm(i, fl):.2f} / {hold_rmse_mm(o, fl):.2f} | "
                f"{i['torque_rmse_nm']:.4f} / "
                f"{o['torque_rmse_nm']:.4f} | {i['pd_ff_rmse_m'] * 1e3:.3f} / {o['pd_ff_rmse_m'] * 1e3:.3f} | "
                f"{r['bcts']:.1f} % | {r['sst_grown']} | {r['wall']:.0f} |")
    lines += ['', '✓ = both of the paper\'s errors reached at that checkpoint, open loop on every stable target; '
              'H = reached on the hold measure (all targets).', '']
    if len(runs) == 2:
        for measure, what in (('open loop', 'open loop, every stable target'),
                              ('stiff', 'open loop, the stiff targets'), ('hold', 'the hold measure, all targets')):
            n_with = first_reaching(runs[0][1], measure, args.stiffness_floor)
            n_without = first_reaching(runs[1][1], measure, args.stiffness_floor)
            lines += [f'Reduction on {what} (samples from which on every checkpoint both of the paper\'s '
                      f'errors are met, without / with): '
                      f'{reduction_text(n_with, n_without, args.without, max(r["n"] for r in runs[0][1]))}.', '']
    png = os.path.splitext(args.out)[0] + '.png'
    if runs:
        plot(runs, png, f"DS row, LLM local_fit={args.fit}, sst_margin={args.sst_margin}, seed {args.seed}",
             args.stiffness_floor)
        lines += [f'![DS row curves and per-target errors]({os.path.basename(png)})', '']
    with open(args.out, 'w') as f:
        f.write('\n'.join(lines))
    with open(os.path.splitext(args.out)[0] + '.json', 'w') as f:
        json.dump({'command': cmd, 'hyper': hyper, 'sst_margin': args.sst_margin, 'noise': args.noise,
                   'seed': args.seed, 'relations': src, 'runs': runs, **provenance}, f)
    print('\n'.join(lines))
    return 0


if __name__ == '__main__':
    sys.exit(main())
