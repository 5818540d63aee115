"""Evaluate a saved model and write a run's results: metrics.json, CSVs, a table, plots."""
import csv
import json
import os

import numpy as np

from isl_ros.learners import load_learner


def _csv(path, header, rows):
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def _target_rows(r):
    rows = []
    for i in range(len(r['q'])):
        rows.append([i, *np.round(r['q'][i], 6), *np.round(r['x'][i], 6), *np.round(r['reached_x'][i], 6),
                     f"{r['task_error_m'][i]:.3e}", f"{r['torque_error_nm'][i]:.3e}",
                     int(r['stable'][i]), r['status'][i]])
    return rows


def evaluate_model(out, spec, task, targets, ev, model, samples=None):
    """Metrics of ``model`` on the task's targets and over the joint grid; writes target CSVs."""
    n = spec.n
    res_train = ev.evaluate_targets(model.predict, targets.train_q, 'train')
    res_test = ev.evaluate_targets(model.predict, targets.test_q, 'test')
    visited = samples[:, 2 + n:] if samples is not None and len(samples) else None
    grid = ev.torque_rmse_grid(model.predict, visited=visited)
    header = ['i'] + [f'q{j + 1}' for j in range(n)] + ['x', 'y', 'z', 'reached_x', 'reached_y', 'reached_z',
                                                          'task_error_m', 'torque_error_nm', 'stable', 'status']
    _csv(os.path.join(out, 'targets_train.csv'), header, _target_rows(res_train))
    _csv(os.path.join(out, 'targets_test.csv'), header, _target_rows(res_test))
    unstable = {r['label']: [int(i) for i in r['unstable_targets']] for r in (res_train, res_test)}
    metrics = {
        'robot': spec.name, 'task': task.name, 'n_train_targets': len(targets.train_q),
        'n_test_targets': len(targets.test_q),
        'samples': int(len(samples)) if samples is not None else None,
        # task errors over EVERY target of the set (a target that hit a limit or still crept
        # at the time limit counts with the distance of wherever the arm ended)
        'task_rmse_m': res_train['task_rmse_m'], 'test_task_rmse_m': res_test['task_rmse_m'],
        'task_max_m': float(np.max(res_train['task_error_m'])),
        'test_task_max_m': float(np.max(res_test['task_error_m'])),
        'targets': {r['label']: r['summary'] for r in (res_train, res_test)},
        'evaluation': {'measure': 'open-loop tip distance wherever the arm ended, RMSE over every target',
                       **{k: v for k, v in ev.settle_kw.items()}},
        'torque_rmse_nm': grid.get('torque_rmse_visited_nm', res_train['torque_rmse_nm']),
        'torque_rmse_targets_nm': res_train['torque_rmse_nm'],
        'torque_rmse_test_targets_nm': res_test['torque_rmse_nm'],
        'torque_rmse_full_range_nm': grid['torque_rmse_full_nm'],
        'torque_rmse_visited_nm': grid.get('torque_rmse_visited_nm'),
        'grid_points': grid['grid_points'], 'visited_grid_points': grid.get('visited_grid_points'),
        'unstable_targets': unstable,
        'not_settled_targets': {r['label']: [i for i, s in enumerate(r['status']) if s != 'settled']
                                for r in (res_train, res_test)},
        'paper': {'train_m': task.paper_train_m, 'test_m': task.paper_test_m, 'samples': task.paper_samples},
    }
    metrics['meets_paper'] = meets_paper(metrics)
    return metrics, res_train, res_test


def write_summary(out, metrics, res_train, res_test, task, title):
    """metrics.json, table.md and the targets plot (Fig. 4); returns the table text."""
    from isl_ros import plots
    with open(os.path.join(out, 'metrics.json'), 'w') as f:
        json.dump(metrics, f, indent=2, default=float)
    table = format_table(metrics)
    with open(os.path.join(out, 'table.md'), 'w') as f:
        f.write(table + '\n')
    plots.plot_targets(os.path.join(out, 'targets.png'), [res_train, res_test], axes=task.axes, title=title)
    return table


def write_report(out, spec, task, targets, ev, model_path, samples, curve, sst_points, run_info=None, extra=None):
    """Evaluate the model saved at ``model_path`` and write everything into ``out``.

    ``extra``: further top-level entries of metrics.json (robot time, counts, ...)."""
    from isl_ros import plots
    os.makedirs(out, exist_ok=True)
    if not os.path.exists(model_path):
        raise SystemExit(f'no model was saved at {model_path}: did the learner receive samples? '
                         f'(see the node logs in {out})')
    model = load_learner(model_path)
    metrics, res_train, res_test = evaluate_model(out, spec, task, targets, ev, model, samples)
    metrics['model'] = os.path.basename(model_path)
    metrics.update(extra or {})
    metrics['run'] = run_info or {}
    n = spec.n
    if samples is not None and len(samples):
        _csv(os.path.join(out, 'samples.csv'),
             ['seq', 'w'] + [f'tau{j + 1}' for j in range(n)] + [f'q{j + 1}' for j in range(n)],
             np.asarray(samples).tolist())
    _csv(os.path.join(out, 'learning_curve.csv'),
         ['samples', 'task_rmse_train_m', 'task_rmse_test_m', 'torque_rmse_targets_nm', 'wall_s'], curve)
    title = f'{spec.name} {task.name}: {metrics["samples"]} samples'
    write_summary(out, metrics, res_train, res_test, task, title)
    plots.plot_learning_curve(os.path.join(out, 'learning_curve.png'), curve, title=title,
                              paper=(task.paper_train_m, task.paper_test_m, task.paper_samples))
    if sst_points is not None and len(sst_points) > n:
        # babbling samples only: the SST exploration's own samples come first
        skip = int((run_info or {}).get('babbler', {}).get('sst_valid', 0) or 0)
        applied = np.asarray(samples)[skip:, 2:2 + n] if samples is not None and len(samples) > skip else None
        moved = None
        if applied is not None:
            from isl_ros.sst import SST
            verts = SST(sst_points).vertices
            on_vertex = (np.abs(applied[:, None, :] - verts[None]).max(axis=2) < 1e-12).any(axis=1)
            moved = applied[on_vertex]
        plots.plot_sst(os.path.join(out, 'sst.png'), sst_points, applied, moved, title=f'{spec.name}: SST')
    return metrics


def update_metrics(out, metrics, **entries):
    """Add top-level entries to a run's metrics.json (written by :func:`write_report`); the metrics."""
    metrics.update(entries)
    with open(os.path.join(out, 'metrics.json'), 'w') as f:
        json.dump(metrics, f, indent=2, default=float)
    return metrics


def meets_paper(m):
    """Whether a run meets its Table 1 row: the RMSE over ALL training and testing targets at or
    below the paper's figures (``metrics.json``'s ``task_rmse_m``/``test_task_rmse_m``).
    None when the task has no paper figure (e.g. random_stable)."""
    p = m.get('paper') or {}
    if p.get('train_m') is None or p.get('test_m') is None:
        return None
    tr, te = m.get('task_rmse_m'), m.get('test_task_rmse_m')
    return bool(tr is not None and te is not None and tr <= p['train_m'] and te <= p['test_m'])


def outcome_text(summary):
    """'25: 23 settled, 1 joint limit, 1 timeout' for one target set's summary."""
    if not summary:
        return '-'
    return (f"{summary['n_targets']}: {summary['settled']} settled, {summary['joint_limit']} joint limit, "
            f"{summary['timeout']} timeout")


def format_table(m):
    """The run's figures beside the paper's, as a markdown table (errors over every target)."""
    p = m['paper']
    ok = meets_paper(m)
    mark = {True: '✓ (all targets at or below the paper)', False: '✗ (not met over all targets)', None: '-'}[ok]
    tg = m.get('targets', {})
    lines = [
        f"| {m['robot']} {m['task']} | this run | paper |",
        '|---|---|---|',
        f"| samples | {m['samples']} | {p['samples'] or '-'} |",
        *_totals_rows(m.get('totals')),
        f"| training error (task RMSE over all {m['n_train_targets']} targets) [m] | "
        f"{m['task_rmse_m']:.2e}{_tick(m['task_rmse_m'], p['train_m'])} | {_p(p['train_m'])} |",
        f"| testing error (task RMSE over all {m['n_test_targets']} targets) [m] | "
        f"{m['test_task_rmse_m']:.2e}{_tick(m['test_task_rmse_m'], p['test_m'])} | {_p(p['test_m'])} |",
        f"| meets the paper's row | {mark} | - |",
        f"| training targets: settled / joint limit / timeout | {outcome_text(tg.get('train'))} | - |",
        f"| testing targets: settled / joint limit / timeout | {outcome_text(tg.get('test'))} | - |",
        f"| torque RMSE on training targets [Nm] | {m['torque_rmse_targets_nm']:.2e} | - |",
        f"| torque RMSE, visited region [Nm] | {_f(m.get('torque_rmse_visited_nm'))} | - |",
        f"| torque RMSE, whole joint range [Nm] | {m['torque_rmse_full_range_nm']:.2e} | - |",
    ]
    creeping = [f"{label} {c['i']}" for label, t in tg.items() for c in t.get('creeping', [])]
    if creeping:
        lines.append(f"| still creeping at the time limit (counted where they were) | {', '.join(creeping)} | - |")
    uns = sum(len(v) for v in m['unstable_targets'].values())
    if uns:
        lines.append(f"| targets not holdable open loop (counted above where the arm ended; named in "
                     f"metrics.json) | {uns} | - |")
        for label, t in tg.items():
            if t.get('unstable_targets'):
                k = t['n_targets'] - len(t['unstable_targets'])
                lines.append(f"| {label}: task RMSE over the {k} holdable targets only [m] | "
                             f"{_f(t.get('task_rmse_holdable_m'))} | - |")
    return '\n'.join(lines)


def _tick(value, paper):
    """' ✓' if a figure is at or below the paper's, ' ✗' if above, '' without a paper figure."""
    if paper is None or value is None:
        return ''
    return ' ✓' if value <= paper else ' ✗'


def _totals_rows(t):
    """What the arm was asked for: learning samples and discovery probes apart, and their sum;
    a run without symmetry discovery (no probes) says so instead of a row of zeros."""
    if not t:
        return []
    if not t['discovery_probes']:
        return ['| arm probes of symmetry discovery | none, no discovery | - |']
    d = t.get('discovery', {})
    return [f"| arm probes of symmetry discovery (settles / holds / steps) | {t['discovery_probes']} "
            f"({d.get('settles', 0)} / {d.get('holds', 0)} / {d.get('steps', 0)}) | - |",
            f"| learning samples + discovery probes | {t['samples_and_probes']} | - |"]


def _p(v):
    return '-' if v is None else f'{v:.0e}'


def _f(v):
    return '-' if v is None else f'{v:.2e}'
