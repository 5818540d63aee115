"""The trig learner's update, kernel by kernel: the row fold, the triangular solves, and one
``partial_fit`` per sample with the learner node's defaults, with one BLAS thread and with
OpenBLAS's default threads, side by side in one run.

* row fold: the Givens rotations the learner used until 2026-12-16 (kept here as the yardstick)
  against the Householder fold it uses now (``learners.trig._fold_row``, LAPACK ``dtpqrt``);
* triangular solve: ``np.linalg.solve`` (LU, what ``_back_substitute`` was) against LAPACK
  ``dtrtrs`` (``learners.trig._back_substitute`` now);
* partial_fit: one sample per call (as the babbler's replica learns), change detection on
  (``bench_learning.node_hyper``), on random configurations and torques.

Each BLAS setting runs in its own process (``OPENBLAS_NUM_THREADS`` must be set before numpy
loads); isl_ros sets it to 1 unless the environment says otherwise (``isl_ros/__init__.py``).
Writes bench/results/trig_update.{json,md}.

    python bench/bench_trig_update.py [--repeat 300]
"""
import argparse
import json
import os
import subprocess
import sys
import timeit

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
ROBOTS = {'2r': 2, '3r': 3, '4r': 4}


def givens_fold(R, Z, v, r):
    """The learner's row fold until 2026-12-16 (Givens rotations, one Python step per feature)."""
    import numpy as np
    for i in range(R.shape[0]):
        if v[i] == 0.0:
            continue
        a = R[i, i]
        h = np.hypot(a, v[i])
        c, s = a / h, v[i] / h
        Ri = R[i, i:].copy()
        R[i, i:] = c * Ri + s * v[i:]
        v[i:] = c * v[i:] - s * Ri
        Zi = Z[i].copy()
        Z[i] = c * Zi + s * r
        r = c * r - s * Zi


def kernels(repeat):
    """Microseconds per call of each kernel, per robot (run in a child process)."""
    import numpy as np
    from isl_ros.learners import make_learner, trig
    sys.path.insert(0, HERE)
    from bench_learning import node_hyper
    rng = np.random.default_rng(0)
    out = {}
    for robot, n in ROBOTS.items():
        p = 3 ** n
        R = np.linalg.qr(rng.normal(size=(3 * p, p)), mode='r')
        R *= np.where(np.diag(R) < 0, -1.0, 1.0)[:, None]
        Z, v, r = rng.normal(size=(p, n)), rng.normal(size=p), rng.normal(size=n)
        R1, Z1 = R.copy(), Z.copy()
        givens_fold(R1, Z1, v.copy(), r.copy())
        R2, Z2 = R.copy(), Z.copy()
        trig._fold_row(R2, Z2, v.copy(), r.copy())

        def us(f):
            return 1e6 * min(timeit.repeat(f, number=repeat, repeat=3)) / repeat
        hyper = node_hyper(robot, 'trig')
        X = rng.uniform(-np.pi, np.pi, size=(repeat, n))
        Y = rng.normal(size=(repeat, n))
        fits = []
        for _ in range(3):                       # best of 3 passes over the same samples, a new model each
            model = make_learner('trig', n, **hyper)
            model.partial_fit(X[:1], Y[:1])
            t0 = timeit.default_timer()
            for i in range(1, repeat):
                model.partial_fit(X[i:i + 1], Y[i:i + 1])
            fits.append(1e6 * (timeit.default_timer() - t0) / (repeat - 1))
        fit = min(fits)
        out[robot] = {
            'features': p,
            'fold_givens_us': us(lambda: givens_fold(R.copy(), Z.copy(), v.copy(), r.copy())),
            'fold_householder_us': us(lambda: trig._fold_row(R.copy(), Z.copy(), v.copy(), r.copy())),
            'fold_max_diff': float(max(np.abs(R1 - R2).max(), np.abs(Z1 - Z2).max())),
            'solve_lu_us': us(lambda: np.linalg.solve(R, Z)),
            'solve_triangular_us': us(lambda: trig._back_substitute(R, Z)),
            'partial_fit_per_sample_us': fit}
    return out


def child(threads, repeat):
    """``kernels`` in a process of its own: 'one' BLAS thread, or OpenBLAS's 'default' (one per core;
    set explicitly, since isl_ros would otherwise set one when imported)."""
    env = dict(os.environ, PYTHONPATH=ROOT)
    for var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
        env[var] = '1'
    if threads == 'default':
        env['OPENBLAS_NUM_THREADS'] = str(os.cpu_count() or 1)
    res = subprocess.run([sys.executable, __file__, '--child', str(repeat)], env=env, cwd=ROOT,
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeat', type=int, default=300)
    ap.add_argument('--child', type=int, help=argparse.SUPPRESS)
    ap.add_argument('--out', default=os.path.join(HERE, 'results', 'trig_update'))
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(kernels(args.child)))
        return 0
    if args.repeat < 2:
        ap.error('--repeat must be at least 2')
    by = {t: child(t, args.repeat) for t in ('one', 'default')}
    rows = []
    for robot in ROBOTS:
        for t in ('one', 'default'):
            rows.append({'robot': robot, 'blas_threads': t, **by[t][robot]})
    lines = ['| robot (features) | BLAS threads | row fold: Givens [us] | Householder [us] | speed-up | '
             'solve: LU [us] | triangular [us] | partial_fit per sample [us] |', '|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(f"| {r['robot']} ({r['features']}) | {r['blas_threads']} | {r['fold_givens_us']:.1f} | "
                     f"{r['fold_householder_us']:.1f} | {r['fold_givens_us'] / r['fold_householder_us']:.1f}x | "
                     f"{r['solve_lu_us']:.1f} | {r['solve_triangular_us']:.1f} | {r['partial_fit_per_sample_us']:.0f} |")
    from isl_ros.results import write_result
    metrics = {f'{r["robot"]}_{r["blas_threads"]}': {k: v for k, v in r.items() if k not in ('robot', 'blas_threads')}
               for r in rows}
    write_result(args.out, metrics, rows, title="The trig learner's update, kernel by kernel",
                 notes=('Microseconds per call (best of 3 x `--repeat` calls; partial_fit: best of 3 passes of `--repeat` samples); "one" = `OPENBLAS_NUM_THREADS=1` '
                        '(isl_ros\'s default), "default" = OpenBLAS\'s own thread count.  The two folds give the '
                        'same R and Z to rounding (fold_max_diff).'),
                 table='\n'.join(lines) + '\n')
    print('\n'.join(lines))
    return 0


if __name__ == '__main__':
    sys.exit(main())
