"""The report ``fit`` writes next to the model: ``fit.json``, ``report.md``, ``coverage.png``, ``pairs.csv``."""
import json
import os

import numpy as np


def _fmt(v, digits=4):
    return '—' if v is None else f'{v:.{digits}g}'


def coverage_plot(path, names, Q_states, Q_pairs, lower, upper, title):
    """Where the static pairs lie in the joint ranges: per joint a histogram of the recording's
    positions (grey) and of the pairs (blue); for up to 4 joints the pairwise scatter below."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    n = len(names)
    grid = n if n <= 4 else 1
    fig, axes = plt.subplots(grid, n, figsize=(2.8 * n, 2.6 * grid + 0.4), squeeze=False)
    finite = Q_states[np.all(np.isfinite(Q_states), axis=1)]
    if len(finite) > 20000:
        finite = finite[np.linspace(0, len(finite) - 1, 20000).astype(int)]
    for r in range(grid):
        for c in range(n):
            ax = axes[r, c]
            if r == c or grid == 1:
                bins = np.linspace(lower[c], upper[c], 41)
                ax.hist(finite[:, c], bins=bins, color='0.8', label='recording (states)')
                ax2 = ax.twinx()
                ax2.hist(Q_pairs[:, c], bins=bins, histtype='step', lw=1.5, color='tab:blue', label='static pairs')
                ax2.set_yticks([])
                ax.set_yticks([])
                if c == 0:
                    h1, l1 = ax.get_legend_handles_labels()
                    h2, l2 = ax2.get_legend_handles_labels()
                    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc='upper left')
            elif r > c:
                ax.plot(finite[:, c], finite[:, r], ',', color='0.7')
                ax.plot(Q_pairs[:, c], Q_pairs[:, r], 'o', ms=3, color='tab:blue')
                ax.set_ylim(lower[r], upper[r])
            else:
                ax.axis('off')
                continue
            ax.set_xlim(lower[c], upper[c])
            if r == grid - 1:
                ax.set_xlabel(f'{names[c]} [rad]')
            if c == 0 and r > 0:
                ax.set_ylabel(f'{names[r]} [rad]')
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_pairs_csv(path, names, pairs):
    header = ['t_start', 't_end', 'states'] + [f'q_{n}' for n in names] + [f'tau_{n}' for n in names]
    rows = [[p.t_start, p.t_end, p.count, *p.q, *p.tau] for p in pairs]
    np.savetxt(path, np.array(rows).reshape(-1, len(header)), delimiter=',', header=','.join(header), comments='')


def write_report(out, summary):
    """``fit.json`` (everything) and ``report.md`` (the same for people) from the summary dict."""
    with open(os.path.join(out, 'fit.json'), 'w') as f:
        json.dump(summary, f, indent=2)
    s, names = summary, summary['joint_names']
    rej = s['rejected']
    lines = [f"# fit: {s['learner']} model from `{s['bag']}`", '',
             f"Topic `{s['topic']}`: {s['states']} joint states ({s['stamps']} stamps, velocities "
             f"{s['velocities']}); joints {', '.join(f'`{n}`' for n in names)}"
             + (f" ({s['reordered']} messages listed them in another order, matched by name)" if s['reordered'] else '')
             + (f"; {s['other_joints']} messages of other joints skipped" if s.get('other_joints') else '')
             + '.', '',
             f"Still segments: |q̇| < {s['options']['vel_tol']:g} rad/s for at least {s['options']['dwell']:g} s"
             + (f", drift ≤ {s['options']['pos_tol']:g} rad" if s['options']['pos_tol'] else '') + '.', '',
             '| | count |', '|---|---|',
             f"| static pairs found | {s['pairs_found']} |",
             f"| static pairs used | {s['pairs_used']} |"]
    lines += [f'| rejected: {why} | {k} |' for why, k in rej.items()]
    lines += ['', '| joint | fit residual RMS [Nm] | held-out residual RMS [Nm] |', '|---|---|---|']
    held = s['holdout_rms'] or [None] * len(names)
    lines += [f'| `{n}` | {_fmt(a)} | {_fmt(b)} |' for n, a, b in zip(names, s['residual_rms'], held)]
    lines += ['', f"Held out: {s['n_holdout']} pairs" + (f" ({s['holdout_note']})" if s['holdout_note'] else '')
              + ': a model fitted without them predicts them; the model written is fitted to every pair.', '',
              f"Model: `{s['model']}` (learner `{s['learner']}`, robot `{s['robot'] or '-'}`).", '',
              '![coverage of the joint ranges](coverage.png)', '']
    with open(os.path.join(out, 'report.md'), 'w') as f:
        f.write('\n'.join(lines))
