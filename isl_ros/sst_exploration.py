"""Exploring the set of static torques (SST) before bootstrapping (paper Sec. III-A-1).

A random walk in torque space, driven ask/tell: from the last torque that held
the arm still at a valid configuration, step by a Gaussian of scale ``step``
(relative to ``torque_box``); a torque whose settling ended at a joint limit
(or did not settle) is outside the SST, the arm is sent home and the walk
restarts from the last valid torque.  The step adapts by the 1/5 success
rule (grows after a valid torque, shrinks after an invalid one), so the walk
neither wastes settles far outside the SST nor crawls inside it.  The valid torques are the points whose
Delaunay triangulation estimates the SST (:class:`isl_ros.sst.SST`).
"""
import numpy as np


class SSTExploration:
    """Ask/tell random walk that collects torques known to lie in the SST."""

    def __init__(self, tau_home, torque_box, *, step=0.15, restart_prob=0.05, adapt=True, rng=None):
        self.tau_home = np.asarray(tau_home, dtype=float)
        self.box = np.asarray(torque_box, dtype=float)
        if self.box.shape != self.tau_home.shape or not np.all(self.box > 0):
            raise ValueError('torque_box needs one positive value per joint')
        if not step > 0:
            raise ValueError('step must be > 0')
        self.step = float(step)
        self.adapt = bool(adapt)
        self.restart_prob = float(restart_prob)
        self.rng = rng if rng is not None else np.random.default_rng()
        self.valid_tau = [self.tau_home.copy()]
        self.valid_q = []
        self.invalid_tau = []
        self._base = self.tau_home.copy()

    def next_torque(self):
        """The next torque to try (clipped into the torque box)."""
        if self.rng.random() < self.restart_prob:
            self._base = self.valid_tau[self.rng.integers(len(self.valid_tau))]
        tau = self._base + self.step * self.box * self.rng.standard_normal(self.box.size)
        return np.clip(tau, -self.box, self.box)

    def observe(self, tau, status, q=None):
        """Record the outcome; return True if the arm must be sent home."""
        tau = np.asarray(tau, dtype=float)
        if self.adapt:   # 1/5 success rule: stationary when 20 % of the tries are valid
            self.step = float(np.clip(self.step * (1.2 if status == 'settled' else 0.955), 1e-3, 0.5))
        if status == 'settled':
            self.valid_tau.append(tau)
            if q is not None:
                self.valid_q.append(np.asarray(q, dtype=float))
            self._base = tau
            return False
        self.invalid_tau.append(tau)
        return True

    @property
    def points(self):
        """Torques that held the arm (rows), the SST's sample points."""
        return np.array(self.valid_tau)
