"""Symmetry experiments (paper Sec. IV, V-B): what the simulated arms can discover, and what it buys.

``python -m isl_ros.tools.symmetry_experiment [--out runs/symmetry] [--samples 3000] [--quick]``

No ROS: the runs are plain loops (:mod:`isl_ros.tools.symmetry_runs`), the figures
:mod:`isl_ros.tools.symmetry_plots`; this module makes the tables.  Ground truth is used only
for judging.  Writes into ``--out``:
``table.md`` (printed too), ``results.json`` and PNG plots:

* ``discovery_<robot>.png`` -- discovered symmetric configurations (pairs q, q' of each tau*)
  and the joint trajectories of torque profiles (cf. Fig. 5 / 10);
* ``bcts_2r.png`` -- the BCTS in configuration space, explored configurations and the
  region where Ĝ is accurate, with and without symmetries (cf. Fig. 7 / 8);
* ``ds_targets_2r.png`` -- Direction Sampling inside/outside the BCTS: targets and reached
  tip positions (cf. Fig. 9);
* ``curves_2r.png`` -- torque RMSE over the whole joint range vs. real samples.

Sections: (1) discovery per robot / physics setting, discovered vs analytic relations;
(2) 2R Direction Sampling without symmetries (whole space), with the discovered relation
(Upsilon = -I), with the analytic set restricted to the BCTS (clearly labelled upper bound);
the reduction factor = samples needed without / with to reach the same whole-range torque RMSE;
(3) the paper's DS row: BCTS fraction discovered, RMSE on 15 targets inside / 13 outside.
"""
import argparse
import json
import math
import os
import time

import numpy as np

from isl_ros import symmetry as sym
from isl_ros.symmetry import analytic
from isl_ros.sim.arm_sim import ArmSim
from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.sim.robots import load_spec
from isl_ros.evaluation import SETTLE_MAX_TIME
from isl_ros.tools.batch import domain_for
from isl_ros.tools.symmetry_runs import ANALYTIC, TAU_HOME, discover, discover_feedback, error_grid, learn_ds
from isl_ros.tools.symmetry_plots import (plot_bcts, plot_curves, plot_discovery, plot_ds_targets,
                                         plot_feedback_discovery)

# BCTS of the simulated 2R: the analytic group's Dirichlet domain around p0 = (-pi/2, -pi/4), i.e.
# -pi <= q1 <= 0, -pi <= q1 + q2 <= -pi/2 -- the paper's parallelogram (0<=q1<=pi, 0<=q1+q2<=pi/2)
# moved by the relation (q1 + pi, q2) into the region that is stable under a constant torque.
BCTS_REFERENCE_2R = (-math.pi / 2, -math.pi / 4)
NOSYM_FACTOR = 10        # the LLM run without symmetries gets this many times the budget
NOSYM_3R = {'llm': 20, 'trig': 10}   # the same on the 3R (section 2b)
TRIG_THRESHOLD = 1e-3     # Nm: trig reaches ~1e-5 (settling noise floor); compare at a fixed level
# what bench/ takes from here (ds_row_llm, sst_coverage, target_sensitivity): the experiment's pieces
__all__ = ['ANALYTIC', 'ArmSim', 'BCTS_REFERENCE_2R', 'GroundTruth', 'TAU_HOME', 'discover_feedback', 'ds_row',
           'ds_targets', 'learn_ds', 'load_spec', 'main', 'reduction_3r']


def reduction_3r(budget, seed, discovered=None):
    """Reduction factor on the 3R: DS over the joint range without symmetries against DS in the
    BCTS restricted to the joint range with the 16 analytic relations (augmenting; for trig also
    confining the basis), and with ``discovered`` relations (their group) where given.  Returns
    markdown lines."""
    spec = load_spec('3r')
    analytic = ANALYTIC['3r']()
    group = sym.close_group(analytic)
    region = domain_for(spec, group)
    frac = float(np.mean(region(error_grid(spec))))
    hyper = {'llm': {'radius': 0.15, 'sigma': 0.075, 'max_prototypes': 20000}, 'trig': {}}
    out = ['## 2b. Reduction factor, 3R Direction Sampling (analytic relations)', '',
           f'Error = torque RMSE of Ĝ over a 12^3 grid of the 3R\'s joint range.  With symmetries, Direction '
           f'Sampling stays in the BCTS restricted to the joint range ({100 * frac:.1f} % of it: the range is '
           f'not invariant under the 16 relations, so augmentation keeps only the partners inside it); E and '
           f'the reduction as in section 2 (the runs without symmetries get {NOSYM_3R["llm"]}x (llm) and '
           f'{NOSYM_3R["trig"]}x (trig) the budget).', '',
           '| learner | relations | real samples | RMSE at budget [Nm] | samples to reach E (with) | '
           'samples to reach E (without) | reduction | augmented samples | wall [s] |', '|' + '---|' * 9]
    for learner in ('llm', 'trig'):
        b = budget if learner == 'llm' else min(budget, 300)
        bb = b * NOSYM_3R[learner]      # DS over the whole range needs far more here
        cps = (set(range(1, b + 1)) | set(int(x) for x in np.geomspace(b, bb, 20).astype(int)) if learner == 'trig'
               else set(int(x) for x in np.geomspace(5, bb, 28).astype(int)) | {b, bb})
        none = learn_ds(learner, [], None, bb, cps, seed=seed, hyper=hyper[learner], robot='3r')
        out.append(f"| {learner} | none (whole range) | {bb} | {none['curve'][-1][1]:.4g} | - | - | 1 | 0 | "
                   f"{none['wall_s']:.1f} |")
        conds = [('ANALYTIC 16 (upper bound), augmented, DS in the BCTS', analytic, region, False)]
        if learner == 'trig':
            conds.append(('ANALYTIC 16 (upper bound), basis confined, DS in the BCTS', analytic, region, True))
        if discovered:
            d_group = [g for g in sym.close_group(discovered) if not g.is_identity()]
            d_region = domain_for(spec, sym.close_group(discovered))
            conds.append((f'discovered by feedback ({len(d_group)} rel. in the closure), augmented, DS in its BCTS',
                          d_group, d_region, False))
            if learner == 'trig':
                conds.append((f'discovered by feedback ({len(d_group)} rel.), basis confined, DS in its BCTS',
                              d_group, d_region, True))
        for label, rels, reg, basis in conds:
            r = learn_ds(learner, rels, reg, b, cps, seed=seed, hyper=hyper[learner], basis=basis,
                         robot='3r')
            final = [c for c in r['curve'] if c[0] <= b][-1][1]
            E = final if learner == 'llm' else TRIG_THRESHOLD
            n_sym = samples_to_reach(r['curve'], E)
            n_none = samples_to_reach(none['curve'], E)
            without, red = reduction_cells(n_sym, n_none, bb)
            out.append(f"| {learner} | {label} | {b} | {final:.4g} | {n_sym} | {without} | "
                       f"{red} | {r['augmented']} | {r['wall_s']:.1f} |")
    out.append('')
    return out


def reduction_cells(n_sym, n_none, cap):
    """Table cells 'samples to reach E (without)' and 'reduction': a run without symmetries that
    never reaches E within ``cap`` samples gives lower bounds ('> cap', '> cap / n_sym')."""
    without = str(n_none) if n_none else f'> {cap}'
    if n_sym and n_none:
        return without, f'{n_none / n_sym:.1f}x'
    return without, (f'> {cap / n_sym:.1f}x' if n_sym else '-')


def samples_to_reach(curve, err):
    for n, e in curve:
        if e <= err:
            return n
    return None


def ds_targets(bcts, rng_seed=3):
    """The DS row's targets: 15 random 2R configurations inside the BCTS and 13 outside (arrays)."""
    rng = np.random.default_rng(rng_seed)
    inside, outside = [], []
    while len(inside) < 15 or len(outside) < 13:
        q = rng.uniform(-math.pi * 0.95, math.pi * 0.95, 2)
        (inside if bcts.contains(q[None])[0] else outside).append(q)
    return np.array(inside[:15]), np.array(outside[:13])


def ds_row(model, bcts, visited, rng_seed=3):
    """The paper's DS row: BCTS fraction discovered, 15 targets inside / 13 outside the BCTS.

    Open loop: the arm starts at the target and gets the constant torque G_hat(q*); its error is
    the end-effector distance where it ends, whether it settled, crept on until the 20 s timeout,
    or ran into a joint limit (then the error is large, and counted).  Only targets that are
    stable under a constant torque (dG/dq positive definite; ground truth, used by evaluation
    only) are judged open loop: at the others even G itself cannot hold the arm.  PD + G_hat
    judges every target."""
    spec = load_spec('2r')
    gt = GroundTruth(spec)
    sim = ArmSim(spec)
    inside, outside = ds_targets(bcts, rng_seed)
    out = {'bcts_fraction_discovered': bcts.fraction_discovered(visited)}
    for label, Q in (('inside', inside), ('outside', outside)):
        P, G = model.predict(Q), gt.gravity_torque(Q)
        stable = np.array([gt.is_stable(q) for q in Q])
        stiffness = [float(gt.stiffness_eigenvalues(q).min()) for q in Q]
        ol, pd, status = [], [], []
        for q, t, s in zip(Q, P, stable):
            if s:
                sim.reset(q)
                r = sim.settle(t, vel_tol=1e-6, max_time=SETTLE_MAX_TIME)
                ol.append(np.linalg.norm(gt.ee_position(r.q[None]) - gt.ee_position(q[None])))
                status.append(r.status)
            sim.reset(q)
            h = sim.hold(q, kp=100.0, kd=5.0, tau_ff=t)
            pd.append(np.linalg.norm(gt.ee_position(h.q[None]) - gt.ee_position(q[None])))
        ol, pd = np.array(ol), np.array(pd)
        out[label] = {'q': Q.tolist(), 'n': len(Q), 'open_loop_stable': int(stable.sum()),
                      'open_loop_rmse_m': float(np.sqrt(np.mean(ol ** 2))) if len(ol) else float('nan'),
                      'open_loop_max_m': float(ol.max()) if len(ol) else float('nan'),
                      'open_loop_errors_m': ol.tolist(),
                      'stable': stable.tolist(),
                      'stiffness': stiffness,
                      'pd_ff_errors_m': pd.tolist(),
                      'open_loop_status': {k: status.count(k) for k in sorted(set(status))},
                      'pd_ff_rmse_m': float(np.sqrt(np.mean(pd ** 2))),
                      'torque_rmse_nm': float(np.sqrt(np.mean((P - G) ** 2))),
                      'torque_rmse_stable_nm': (float(np.sqrt(np.mean((P[stable] - G[stable]) ** 2)))
                                                if stable.any() else float('nan')),
                      'x_target': gt.ee_position_plane(Q).tolist()}
    sim.close()
    gt.close()
    return out


def _stable_cell(part, n):
    """'k/n (s)': k targets stable open loop, s of them settled (the others crept or hit a limit)."""
    return f"{part['open_loop_stable']}/{n} ({part['open_loop_status'].get('settled', 0)})"


# ---------------------------------------------------------------------------- sections
def section_discovery(args):
    """(1) What Alg. 3 discovers per robot and physics setting; returns (lines, discovery results)."""
    settings = [('2r', 0.0, 1.0), ('2r', 0.05, 1.0), ('2r', 0.5, 1.0), ('3r', 0.0, 1.0), ('3r', 0.0, 0.3)]
    disc = []
    lines = ['## 1. What Alg. 3 discovers on the simulated arms', '',
             '| robot | friction [Nm] | via scale | profiles | settled | joint limit | timeout | level-set points | '
             'relations found (exact) | closure | analytic | matched analytic | reason |', '|' + '---|' * 13]
    for robot, fr, vs in settings[:1] if args.quick else settings:
        d = discover(robot, friction=fr, via_scale=vs, seed=args.seed)
        disc.append(d)
        st = d['stats']
        found = ', '.join(f"Υ={tuple(r['upsilon'])} A={np.round(r['A'], 2).tolist()} "
                          f"d={np.round(r['d'], 2).tolist()}{' exact' if r['exact'] else ''}"
                          for r in d['relations']) or '-'
        lines.append(f"| {robot} | {fr:g} | {vs:g} | {st['profiles']} | {st['settled']} | {st['joint_limit']} | "
                     f"{st['timeout']} | {d['n_points']} | {found} | {d['closure']} | {d['analytic']} | "
                     f"{len(d['matched_analytic'])} | {d['reason'] or ''} |")
        if d['n_points'] and robot == '2r' and fr == 0:
            plot_discovery(d, os.path.join(args.out, f'discovery_{robot}.png'))
    return lines + [''], disc


def section_feedback(args):
    """(1b) Discovery by feedback (Newton steps on PD holds); returns (lines, results per robot)."""
    fb = {}
    if args.quick:
        return [], fb
    lines = ['### 1b. Discovery by feedback (Newton steps on PD holds, `symmetry_discovery method:=feedback`)',
             '', '| robot | target torques | holds | converged / duplicate / abandoned starts | '
             'level-set points | relations found (exact) | closure | analytic | analytic with partners in the '
             'joint range | matched analytic | wall [s] |', '|' + '---|' * 11]
    for robot, kw in (('2r', {}), ('3r', {'n_starts': 10, 'max_iter': 12})):
        d = fb[robot] = discover_feedback(robot, seed=args.seed, **kw)
        st = d['stats']
        found = ', '.join(f"Υ={tuple(r['upsilon'])} A={np.round(r['A'], 2).tolist()} "
                          f"d/π={np.round(np.array(r['d']) / math.pi, 2).tolist()}" for r in d['exact']) or '-'
        lines.append(f"| {robot} | {d['n_targets']} | {st['holds']} | {st['converged']} / {st['duplicate']} / "
                     f"{st['abandoned']} | {d['n_points']} | {found} | {d['closure']} | {d['analytic']} | "
                     f"{d['analytic_in_range']} | {len(d['matched_analytic'])} | {st['wall_s']:.0f} |")
        if robot == '2r':
            plot_feedback_discovery(d, os.path.join(args.out, 'discovery_feedback_2r.png'))
        print(f"feedback discovery {robot}: {d['closure']} relations in the closure, "
              f"{len(d['matched_analytic'])} of {d['analytic']} analytic ({st['wall_s']:.0f} s)", flush=True)
    return lines + [''], fb


def conditions_2r(disc, fb):
    """The 2R runs of section 2: (label, relations, region, basis confined) and the analytic BCTS."""
    group = analytic.primary_relations_2r(False)
    bcts = sym.BCTS(group, reference=BCTS_REFERENCE_2R)
    d0 = next((d for d in disc if d['robot'] == '2r' and d['friction'] == 0), None)
    discovered = [sym.PrimaryRelation.from_dict(r) for r in (d0['exact'] if d0 else [])]
    region_disc = sym.BCTS(discovered, reference=BCTS_REFERENCE_2R).contains if discovered else None
    conds = [('none (whole space)', [], None, False),
             (f'discovered ({len(discovered)} rel., DS in its fundamental domain)', discovered, region_disc, False),
             ('ANALYTIC 8 (upper bound), DS in the BCTS', group, bcts.contains, False),
             (f'discovered ({len(discovered)} rel.), basis confined, DS in its fundamental domain', discovered,
              region_disc, True),
             ('ANALYTIC 8 (upper bound), basis confined, DS in the BCTS', group, bcts.contains, True)]
    if fb.get('2r') and fb['2r']['exact']:
        fb_rels = [g for g in sym.close_group([sym.PrimaryRelation.from_dict(r) for r in fb['2r']['exact']])
                   if not g.is_identity()]
        region_fb = sym.BCTS(fb_rels, reference=BCTS_REFERENCE_2R).contains
        conds += [(f'discovered by feedback ({len(fb_rels)} rel. in the closure), DS in its BCTS', fb_rels,
                   region_fb, False),
                  (f'discovered by feedback ({len(fb_rels)} rel.), basis confined, DS in its BCTS', fb_rels,
                   region_fb, True)]
    return conds, bcts


def run_reduction_2r(args, conds, bcts, budget):
    """Every (learner, condition) run of section 2; returns (runs, table rows)."""
    runs, table = {}, []
    hyper = {'llm': {'radius': 0.1, 'sigma': 0.05, 'max_prototypes': 20000}, 'trig': {}}
    for learner in ('llm', 'trig'):
        b = budget if learner == 'llm' else min(budget, 200)
        none_curve = None
        for label, rels, region, basis in conds:
            if basis and (learner != 'trig' or not rels):
                continue
            bb = b * (NOSYM_FACTOR if (learner == 'llm' and not rels) else 1)    # the no-symmetry run: a longer budget
            cps = (set(range(1, bb + 1)) if learner == 'trig'
                   else set(int(x) for x in np.geomspace(5, bb, 28).astype(int)) | {b, bb})
            r = learn_ds(learner, rels, region, bb, cps, seed=args.seed, hyper=hyper[learner], basis=basis)
            runs[(learner, label)] = r
            final = [c for c in r['curve'] if c[0] <= b][-1][1]
            if none_curve is None:
                none_curve = r['curve']
                table.append((learner, label, bb, final, r['curve'][-1][1], None, None, None, r['augmented'],
                              bcts.fraction_discovered(r['visited'][:b]), r['wall_s']))
                continue
            E = final if learner == 'llm' else TRIG_THRESHOLD     # trig: its errors end at the settling noise floor
            n_sym = samples_to_reach([c for c in r['curve'] if c[0] <= b], E)
            n_none = samples_to_reach(none_curve, E)
            table.append((learner, label, b, final, None, n_sym, n_none, (n_none / n_sym) if n_none else None,
                          r['augmented'], bcts.fraction_discovered(r['visited']), r['wall_s']))
    return runs, table


def section_reduction_2r(table):
    """(2) The 2R reduction table as markdown lines."""
    lines = ['## 2. Reduction factor, 2R Direction Sampling', '',
             'Error = torque RMSE of Ĝ over a 41x41 grid of the whole joint range (ground truth, judge only). '
             'For each run with symmetries: E = its error after the budget (llm) or 1e-3 Nm (trig, whose errors end '
             'at the ~1e-5 Nm settling noise floor); reduction = real samples the run '
             'WITHOUT symmetries (DS over the whole space, ' + f'{NOSYM_FACTOR}x the budget for llm) needs to reach E, '
             'divided by the samples the run with symmetries needed to reach E (learning-curve checkpoints: every '
             'sample for trig, 28 log-spaced for llm). Real samples include the settled SST-exploration samples.', '',
             '| learner | relations | real samples | RMSE at budget [Nm] | samples to reach E (with) | '
             'samples to reach E (without) | reduction | augmented samples | BCTS cells visited | wall [s] |',
             '|' + '---|' * 10]
    for lr, label, b, fe, fe_ext, ns, nn, red, na, frac, w in table:
        if ns is None and nn is None and red is None:
            lines.append(f"| {lr} | {label} | {b} | {fe:.4g} (at {b // (NOSYM_FACTOR if lr == 'llm' else 1)}); "
                         f"{fe_ext:.4g} (at {b}) | - | - | 1 | {na} | {100 * frac:.1f} % | {w:.1f} |")
        else:
            without, red_s = reduction_cells(ns, nn, NOSYM_FACTOR * b if lr == 'llm' else b)
            lines.append(f"| {lr} | {label} | {b} | {fe:.4g} | {ns} | {without} | "
                         f"{red_s} | {na} | {100 * frac:.1f} % | {w:.1f} |")
    return lines + ['']


def section_ds_row(runs, table, bcts):
    """(3) The paper's DS row for every run of section 2; returns (lines, the llm rows by label)."""
    lines = ['## 3. Paper DS row (Sec. V-B: 3e5 samples, 82.197 % of the BCTS, 4.5 mm inside / 2.8 mm outside)',
             '', f'BCTS = Dirichlet domain of the analytic 2R group around p0 = '
             f'{np.round(BCTS_REFERENCE_2R, 3).tolist()} '
             '(-pi <= q1 <= 0, -pi <= q1+q2 <= -pi/2: the paper\'s parallelogram moved into the region that is '
             'stable under constant torque). Targets: 15 random configurations inside the BCTS, 13 outside. '
             f'Open loop = place at q*, apply Ĝ(q*), tip error where the arm ends (settled, crept until the {SETTLE_MAX_TIME:g} s '
             'timeout, or at a joint limit: every outcome counts), over the targets that are stable under a '
             'constant torque (only those can be held that way; ground-truth stiffness, evaluation only). '
             'PD + Ĝ feed-forward = ArmSim.hold (kp 100 Nm/rad, kd 5 Nm s/rad), steady-state tip error.', '',
             '| run | samples | BCTS discovered | inside: stable (settled) | inside RMSE open loop [m] | '
             'inside RMSE PD+Ĝ [m] | inside torque RMSE [Nm] | outside: stable (settled) | outside RMSE open loop [m] | '
             'outside RMSE PD+Ĝ [m] | outside torque RMSE [Nm] |', '|' + '---|' * 11]
    rows = {}
    for lr, label, *_ in table:
        r = runs[(lr, label)]
        row = ds_row(r['model'], bcts, r['visited'])
        if lr == 'llm':
            rows[label] = row
        i, o = row['inside'], row['outside']
        lines.append(f"| {lr}, {label} | {len(r['visited'])} | {100 * row['bcts_fraction_discovered']:.1f} % | "
                     f"{_stable_cell(i, 15)} | {i['open_loop_rmse_m']:.2e} | {i['pd_ff_rmse_m']:.2e} | "
                     f"{i['torque_rmse_nm']:.3g} | {_stable_cell(o, 13)} | {o['open_loop_rmse_m']:.2e} | "
                     f"{o['pd_ff_rmse_m']:.2e} | {o['torque_rmse_nm']:.3g} |")
    lines.append('| paper (DS, Sec. V-B) | 300000 | 82.197 % | 15 | 4.5e-03 | - | - | 13 | 2.8e-03 | - | - |')
    return lines, rows


def write_results(out, text, disc, fb, table, runs, rows):
    """table.md (the text) and results.json (everything but level sets, trajectories and models)."""
    with open(os.path.join(out, 'table.md'), 'w') as f:
        f.write(text)
    columns = ('learner', 'relations', 'samples', 'rmse_at_budget', 'rmse_extended', 'samples_to_reach_with',
               'samples_to_reach_without', 'reduction', 'augmented', 'bcts_cells_visited', 'wall_s')
    with open(os.path.join(out, 'results.json'), 'w') as f:
        json.dump({'discovery': [{k: v for k, v in d.items() if k not in ('level_sets', 'trajectories')}
                                 for d in disc],
                   'feedback_discovery': {k: {kk: vv for kk, vv in v.items() if kk not in ('level_sets', 'history')}
                                          for k, v in fb.items()},
                   'reduction': [dict(zip(columns, t)) for t in table],
                   'curves': {f'{k[0]}: {k[1]}': v['curve'] for k, v in runs.items()},
                   'ds_row': rows}, f, indent=1, default=float)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--out', default='runs/symmetry')
    ap.add_argument('--samples', type=int, default=3000, help='real-sample budget per 2R DS run')
    ap.add_argument('--quick', action='store_true', help='tiny budgets (smoke test)')
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    budget = 300 if args.quick else args.samples
    t_all = time.perf_counter()
    lines = ['# Symmetry experiments (isl_ros.tools.symmetry_experiment)', '']
    disc_lines, disc = section_discovery(args)
    fb_lines, fb = section_feedback(args)
    conds, bcts = conditions_2r(disc, fb)
    runs, table = run_reduction_2r(args, conds, bcts, budget)
    lines += disc_lines + fb_lines + section_reduction_2r(table)
    if not args.quick:
        fb3 = [sym.PrimaryRelation.from_dict(r) for r in fb['3r']['exact']] if fb.get('3r') else None
        print('3R reduction runs ...', flush=True)
        lines += reduction_3r(budget, args.seed, fb3)
    row_lines, rows = section_ds_row(runs, table, bcts)
    lines += row_lines + ['', f'Total wall time {time.perf_counter() - t_all:.0f} s.']
    plot_bcts(bcts, {k[1]: v for k, v in runs.items() if k[0] == 'llm'}, os.path.join(args.out, 'bcts_2r.png'))
    plot_curves({f'{k[0]}: {k[1]}': v['curve'] for k, v in runs.items()}, os.path.join(args.out, 'curves_2r.png'))
    if rows:
        plot_ds_targets(next(iter(rows.values())), os.path.join(args.out, 'ds_targets_2r.png'))
    text = '\n'.join(lines) + '\n'
    write_results(args.out, text, disc, fb, table, runs, rows)
    print(text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
