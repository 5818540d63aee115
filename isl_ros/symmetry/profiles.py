"""Torque profiles of symmetry discovery: clamped cubic splines from Upsilon tau* back to it (Alg. 3 l. 5-6)."""
import numpy as np
from scipy.interpolate import CubicSpline


def torque_profile(tau_start, tau_end, n_s, via=(), rng=None, return_spline=False):
    """Clamped cubic spline torque profile tau^p[k], k = 1..n_s (Alg. 3 l. 6).

    Knots: ``tau_start``, the via torques ``via`` (array (m, n)), ``tau_end``;
    clamped boundary conditions give d tau^p/dk = 0 at both ends.  Knot times of
    the via points are evenly spaced, or (if ``rng`` is given) sorted uniform
    draws in the open interval.  Returns an (n_s, n) array (and the spline if
    ``return_spline``).  With fewer samples than knots the vias are dropped
    (n_s = 1 -> [tau_end]).
    """
    tau_start = np.atleast_1d(np.asarray(tau_start, dtype=float))
    tau_end = np.atleast_1d(np.asarray(tau_end, dtype=float))
    n_s = int(n_s)
    if n_s < 1:
        raise ValueError('n_s must be >= 1')
    via = np.asarray(via, dtype=float).reshape(-1, tau_start.size)
    if n_s == 1:
        out = tau_end[None, :].copy()
        return (out, None) if return_spline else out
    m = min(len(via), max(0, n_s - 2))
    via = via[:m]
    T = float(n_s - 1)
    if m:
        if rng is not None:
            inner = np.sort(rng.uniform(0.15, 0.85, size=m)) * T
        else:
            inner = np.linspace(0.0, T, m + 2)[1:-1]
        t_knots = np.concatenate([[0.0], inner, [T]])
        if np.any(np.diff(t_knots) <= 1e-9):  # collisions from random draws
            t_knots = np.linspace(0.0, T, m + 2)
    else:
        t_knots = np.array([0.0, T])
    knots = np.vstack([tau_start, via, tau_end])
    spline = CubicSpline(t_knots, knots, axis=0, bc_type='clamped')
    out = spline(np.arange(n_s, dtype=float))
    out[0], out[-1] = tau_start, tau_end
    return (out, spline) if return_spline else out


def generate_torque_profile(tau_star, upsilon, p_tau, n_s, rng, n_via=None, return_spline=False):
    """GENERATETORQUEPROFILE of Alg. 3 l. 6: starts and ends at Upsilon tau*.

    ``p_tau(rng) -> torque`` draws the intermediate (via) torques; ``n_via``
    via points (default: 1 + n_s // 15, at most 3).
    """
    target = np.asarray(upsilon, dtype=float) * np.asarray(tau_star, dtype=float)
    if n_via is None:
        n_via = min(3, 1 + int(n_s) // 15)
    via = [np.asarray(p_tau(rng), dtype=float) for _ in range(int(n_via))]
    return torque_profile(target, target, n_s, via=np.array(via).reshape(-1, target.size),
                          rng=rng, return_spline=return_spline)


def uniform_box_p_tau(lower, upper):
    """A p_tau: uniform torques in the box [lower, upper]."""
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    return lambda rng: rng.uniform(lower, upper)
