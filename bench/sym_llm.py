"""Why does augmentation with the 2R's relations degrade the LLM near the targets?  (issue 11)

One stream of babbling samples (the plain reference loop, Goal Babbling on
2r_6x3, no symmetries), replayed into fresh LLMs in the same order:

* ``plain``: the samples alone (what the stream was made with);
* ``augmented``: each sample followed by its partners under the analytic 2R
  group (the 7 relations feedback discovery finds), as the learner's
  ``relation_mode:=augment`` does (:func:`isl_ros.symmetry.augment`), with the
  robot's LLM defaults (``max_prototypes`` 5000);
* ``augmented_unbounded``: the same with room for every prototype the
  insertion radius asks for;
* ``*_gradient``: the same with the paper's gradient step (Eq. 4) instead of
  the exact local fit (``local_fit='rls'``, the published runs' default).

Each is judged by the task RMSE over every target (``Evaluator.curve_point``)
and the torque RMSE on the targets, and the number of prototypes and where they
are (how many within 2 sigma of a target).  Replaying one stream isolates the
learner: in the live graph the babbler's replica augments too, so its Goal
Babbling commands differ as well.

    python bench/sym_llm.py [--samples 2000] [--seed 0]
    python bench/sym_llm.py --run RUN_DIR     # a live run's stream (samples.csv) and relations (metrics.json)

``--run``: replay the samples a live ``learn --symmetries`` run's learner
received (made by a babbler whose replica augmented) with the relations it
discovered (``metrics.json: run.symmetries.rows``), beside the analytic ones.
"""
import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))

from isl_ros import defaults, reference_loop  # noqa: E402
from isl_ros.evaluation import Evaluator  # noqa: E402
from isl_ros.learners import make_learner  # noqa: E402
from isl_ros.results import write_result  # noqa: E402
from isl_ros.sim.arm_sim import ArmSim  # noqa: E402
from isl_ros.sim.robots import load_spec  # noqa: E402
from isl_ros.symmetry import augment, relations_from_rows  # noqa: E402
from isl_ros.symmetry.analytic import primary_relations_2r  # noqa: E402
from isl_ros.targets import TABLE1, TAU_HOME, task_targets  # noqa: E402


def replay(S, n, hyper, relations, spec, every):
    """A fresh LLM fed the stream S (rows seq, w, tau, q), each sample with its partners."""
    model = make_learner('llm', n, tau_home=TAU_HOME['2r'], **hyper)
    for i, row in enumerate(S, 1):
        w, tau, q = row[1], row[2:2 + n], row[2 + n:]
        if relations:
            Q, T = augment(q, tau, relations, spec.lower, spec.upper, dedup_tol=1e-6)
        else:
            Q, T = q[None], tau[None]
        model.partial_fit(Q, T, sample_weight=np.full(len(Q), w))
        if i % every == 0 or i == len(S):
            yield i, model


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--samples', type=int, default=2000)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--every', type=int, default=500)
    ap.add_argument('--run', help='a learn --symmetries output directory: its stream and discovered relations')
    ap.add_argument('--out', default=os.path.join(HERE, 'results', 'sym_llm'))
    a = ap.parse_args(argv)
    task = TABLE1['2r_6x3']
    spec = load_spec('2r')
    ts = task_targets(task, spec)
    hyper = defaults.llm_hyper('2r')
    run_figures = {}
    rels = primary_relations_2r(include_identity=False)
    grad = {**hyper, 'local_fit': 'gradient'}       # the paper's Eq. 4 step (the defaults before issue 11)
    variants = {'plain': (hyper, None), 'augmented': (hyper, rels),
                'augmented_unbounded': ({**hyper, 'max_prototypes': 10 ** 6}, rels),
                'plain_gradient': (grad, None), 'augmented_gradient': (grad, rels)}
    if a.run:
        import json
        S = np.loadtxt(os.path.join(a.run, 'samples.csv'), delimiter=',', skiprows=1)
        info = json.load(open(os.path.join(a.run, 'metrics.json')))['run']['symmetries']
        found, _, _ = relations_from_rows(np.asarray(info['rows']))
        live = json.load(open(os.path.join(a.run, 'metrics.json')))
        run_figures = {'live.task_rmse_m': live['task_rmse_m'], 'live.test_task_rmse_m': live['test_task_rmse_m'],
                       'live.relations': info['count'], 'live.totals': live.get('totals'),
                       'live.prototypes': live['run'].get('learner_status', {}).get('prototypes'),
                       'live.samples': live['samples'], 'live.discovery': info['source'],
                       'live.sst_valid': int(live['run'].get('babbler', {}).get('sst_valid', 0) or 0),
                       'live.augmented_samples': live['run'].get('learner_status', {}).get('augmented_samples')}
        variants['augmented_discovered'] = (hyper, found)
        variants['augmented_discovered_gradient'] = (grad, found)
        del variants['augmented_unbounded']
    else:
        sim = ArmSim(spec)
        _, S, _ = reference_loop.run(spec, sim, ts.train_q, learner='llm', hyper=hyper, max_samples=a.samples,
                                     sst_samples=defaults.sst_samples('2r'), seed=a.seed)
        sim.close()
    ev = Evaluator(spec)
    Qt = np.vstack([ts.train_q, ts.test_q])
    k = len(ts.train_q)
    rows = []
    for name, (h, r) in variants.items():
        for i, model in replay(S, spec.n, h, r, spec, a.every):
            tr, te, tq = ev.curve_point(Qt, model.predict(Qt), k)
            C = model.centers_
            near = int(np.sum(np.min(np.linalg.norm(C[:, None, :] - Qt[None], axis=2), axis=1) < 2 * model.sigma))
            rows.append({'variant': name, 'samples': i, 'train_m': tr, 'test_m': te, 'torque_targets_nm': tq,
                         'prototypes': len(C), 'prototypes_near_targets': near})
            print(f'{name:30s} {i:6d}: train {tr:.2e} m, test {te:.2e} m, torque {tq:.2e} Nm, '
                  f'{len(C)} prototypes ({near} near targets)', flush=True)
    ev.close()
    final = {r['variant']: r for r in rows if r['samples'] == len(S)}
    metrics = {'task': task.name, 'samples': len(S), 'seed': a.seed, 'stream': a.run or 'reference_loop',
               'max_prototypes': hyper['max_prototypes'], 'radius': hyper['radius'], 'sigma': hyper['sigma'],
               'local_fit': hyper['local_fit'],
               'sst_samples': None if a.run else defaults.sst_samples('2r'),
               **{f'{v}.{k}': final[v][k] for v in final for k in ('train_m', 'test_m', 'prototypes')},
               **run_figures}
    write_result(a.out, metrics, rows, title='LLM with the 2R relations: one sample stream replayed',
                 notes=__doc__.split('\n\n')[1])


if __name__ == '__main__':
    main()
