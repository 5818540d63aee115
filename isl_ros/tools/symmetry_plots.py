"""The symmetry experiment's figures (``symmetry_experiment``): discovery, BCTS, learning curves, DS targets.

Plots only, from results the experiment computed (matplotlib, Agg backend); the ground truth
draws the accuracy maps (evaluation side).
"""
import math

import numpy as np

from isl_ros.sim.ground_truth import GroundTruth
from isl_ros.sim.robots import load_spec


def _pyplot():
    """matplotlib with the Agg backend (imported here: only the experiment's last step draws)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def plot_discovery(d, path):
    plt = _pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    cols = plt.cm.tab10.colors
    for i, s in enumerate(d['level_sets'][:10]):
        for k, pts in s.items():
            pts = np.array(pts)
            ax[0].plot(pts[:, 0], pts[:, 1], 'o' if '-1, -1' not in k else 's', color=cols[i % 10], ms=5,
                       mfc='none' if '-1' in k else cols[i % 10])
        allp = np.vstack([np.array(p) for p in s.values()])
        ax[0].plot(allp[:, 0], allp[:, 1], '-', color=cols[i % 10], lw=0.5, alpha=0.5)
    ax[0].set(xlabel='q1 [rad]', ylabel='q2 [rad]', xlim=(-math.pi, math.pi), ylim=(-math.pi, math.pi),
              title=f"{d['robot']}: settled configurations of L'(Υτ*) (one colour per τ*)")
    for t in d['trajectories'][:4]:
        q = np.array(t['q'])
        if len(q):
            tt = np.arange(len(q)) / 25.0
            for j in range(q.shape[1]):
                ax[1].plot(tt, q[:, j], label=f"Υ={tuple(t['upsilon'])} q{j + 1}", lw=1)
    ax[1].set(xlabel='sim time in profile [s]', ylabel='q [rad]', title='joint trajectories of torque profiles')
    ax[1].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_feedback_discovery(d, path):
    """Level-set points found by feedback (unstable ones too) and the Newton residuals that found them."""
    plt = _pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    cols = plt.cm.tab10.colors
    marks = {}
    for i, s in enumerate(d['level_sets'][:6]):
        for k, pts in s.items():
            m = marks.setdefault(k, 'osD^vP*X'[len(marks) % 8])
            pts = np.array(pts)
            ax[0].plot(pts[:, 0], pts[:, 1], m, color=cols[i % 10], ms=6, mfc='none',
                       label=f'Υ={k}' if i == 0 else None)
    ax[0].set(xlabel='q1 [rad]', ylabel='q2 [rad]', xlim=(-math.pi, math.pi), ylim=(-math.pi, math.pi),
              title=f"{d['robot']}: L'(Υτ*) found by Newton on PD holds (colour: τ*, marker: Υ)")
    ax[0].legend(fontsize=7, loc='lower left')
    runs = {}
    for job, start, it, r in d['history']:
        runs.setdefault((job, start), []).append((it, r))
    for k, v in list(runs.items())[:60]:
        v = np.array(v)
        ax[1].semilogy(v[:, 0], v[:, 1], '-', lw=0.7, alpha=0.6)
    ax[1].axhline(2e-3, color='k', ls='--', lw=0.8, label='feedback_tol')
    ax[1].set(xlabel='Newton iteration', ylabel='max |G(q_s) − Υτ*| [Nm]',
              title='residual per start (first 60 starts)')
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_bcts(bcts, runs, path):
    plt = _pyplot()
    spec = load_spec('2r')
    gt = GroundTruth(spec)
    g = np.linspace(-math.pi, math.pi, 81)
    grid = np.stack(np.meshgrid(g, g, indexing='ij'), -1).reshape(-1, 2)
    G = gt.gravity_torque(grid)
    inside = bcts.contains(grid)
    fig, axs = plt.subplots(1, len(runs), figsize=(5 * len(runs), 4.5))
    for ax, (label, r) in zip(np.atleast_1d(axs), runs.items()):
        err = np.linalg.norm(r['model'].predict(grid) - G, axis=1)
        ax.imshow((err < 0.1).reshape(81, 81).T, origin='lower', extent=(-math.pi, math.pi, -math.pi, math.pi),
                  cmap='Greens', alpha=0.5, vmin=0, vmax=1.5)
        ax.contour(g, g, inside.reshape(81, 81).T.astype(float), levels=[0.5], colors='k')
        v = r['visited']
        ax.plot(v[:, 0], v[:, 1], '.', ms=1, color='tab:red')
        ax.set(title=f'{label}\n(green: |Ĝ-G| < 0.1 Nm; red: explored; black: BCTS)', xlabel='q1', ylabel='q2')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    gt.close()


def plot_curves(curves, path):
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for label, c in curves.items():
        c = np.array(c)
        ax.loglog(c[:, 0], c[:, 1], 'o-', ms=3, label=label)
    ax.set(xlabel='real samples', ylabel='torque RMSE, whole joint range [Nm]', title='2R Direction Sampling')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_ds_targets(row, path):
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for label, m in (('inside', 'o'), ('outside', 'x')):
        x = np.array(row[label]['x_target'])
        ax.plot(x[:, 0], x[:, 1], m, label=f'targets {label} BCTS')
    ax.plot(0, 0, 'k^')
    ax.set(aspect='equal', xlabel='x [m]', ylabel='y [m]', title='DS targets (15 inside, 13 outside the BCTS)')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
