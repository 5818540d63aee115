"""PNG plots of a run (matplotlib, Agg backend: no screen needed)."""
import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402


def _plane(axes_str):
    idx = {'x': 0, 'y': 1, 'z': 2}
    a = axes_str if len(axes_str) >= 2 else 'xz'
    return idx[a[0]], idx[a[1]], a[0], a[1]


def plot_targets(path, results, axes='xz', title=''):
    """Fig. 4: training (red) and testing (green) targets and the reached tip positions (blue)."""
    i, j, a, b = _plane(axes)
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    colours = {'train': 'red', 'test': 'green'}
    for r in results:
        c = colours.get(r['label'], 'black')
        x, rx = r['x'], r['reached_x']
        st = np.asarray(r['stable'])
        ax.scatter(x[st, i], x[st, j], marker='x', c=c, s=40, label=f"{r['label']} targets")
        if (~st).any():
            ax.scatter(x[~st, i], x[~st, j], marker='x', c='gray', s=40,
                       label=f"{r['label']} targets (not holdable open loop)")
        ax.scatter(rx[:, i], rx[:, j], facecolors='none', edgecolors='blue', s=60,
                   label=f"reached ({r['label']}, RMSE {r['task_rmse_m'] * 1e3:.3f} mm)")
    ax.set_xlabel(f'{a} [m]')
    ax.set_ylabel(f'{b} [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_title(title or 'targets and reached positions (open loop)')
    ax.legend(fontsize=7, loc='best')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_learning_curve(path, curve, title='', paper=None):
    """Task-space and torque error against the number of samples (log-log)."""
    curve = np.asarray(curve, dtype=float)
    fig, ax1 = plt.subplots(figsize=(6.4, 4.4))
    if len(curve):
        s = curve[:, 0]
        ax1.loglog(s, curve[:, 1], 'r.-', label='task RMSE, training targets [m]')
        ax1.loglog(s, curve[:, 2], 'g.-', label='task RMSE, testing targets [m]')
        ax2 = ax1.twinx()
        ax2.loglog(s, curve[:, 3], 'b:', label='torque RMSE on targets [Nm]')
        ax2.set_ylabel('torque RMSE [Nm]', color='b')
        ax2.legend(loc='lower left', fontsize=7)
    if paper is not None and paper[0] is not None:
        ax1.axhline(paper[0], color='r', ls='--', lw=0.8, label='paper, training')
        ax1.axhline(paper[1], color='g', ls='--', lw=0.8, label='paper, testing')
        if paper[2]:
            ax1.axvline(paper[2], color='k', ls='--', lw=0.8, label='paper, samples')
    ax1.set_xlabel('samples')
    ax1.set_ylabel('task-space RMSE [m]')
    ax1.legend(loc='upper right', fontsize=7)
    ax1.set_title(title or 'learning curve')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sst(path, sst_points, applied=None, moved=None, title=''):
    """Fig. 3: the estimated SST (Delaunay hull of the explored torques) and the applied torques."""
    P = np.asarray(sst_points, dtype=float)
    fig, ax = plt.subplots(figsize=(6.0, 5.0))
    a, b = 0, 1 if P.shape[1] > 1 else 0
    ax.scatter(P[:, a], P[:, b], s=6, c='tab:blue', alpha=0.5, label='explored static torques')
    if P.shape[1] == 2 and len(P) >= 3:
        hull = ConvexHull(P)
        for simplex in hull.simplices:
            ax.plot(P[simplex, 0], P[simplex, 1], 'b-', lw=1)
        ax.fill(P[hull.vertices, 0], P[hull.vertices, 1], color='tab:blue', alpha=0.15, label='SST estimate')
    if applied is not None and len(applied):
        A = np.asarray(applied)
        ax.scatter(A[:, a], A[:, b], s=3, c='k', alpha=0.3, label='applied τ+ (babbling)')
    if moved is not None and len(moved):
        M = np.asarray(moved)
        ax.scatter(M[:, a], M[:, b], s=12, c='red', marker='x', label='τ+ outside the SST (moved)')
    ax.set_xlabel('τ1 [Nm]')
    ax.set_ylabel(f'τ{b + 1} [Nm]')
    ax.set_title(title or 'set of static torques (projection on τ1, τ2)')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
