"""Gravity compensation with a learned inverse statics model Ĝ: the control law and its pieces.

Plain numpy, no ROS (the node ``isl_ros.nodes.compensator`` is the shell).

* :class:`JointMatcher`: joints are always matched by name.  A joint state
  (names, positions, velocities, efforts) becomes q and q̇ in the order of
  ``joints``, or is rejected with a reason (:class:`Rejected`).
* :class:`ModelView`: a learned model whose joints (its ``joint_names``) may be
  in another order than ``joints``; :func:`check_model` refuses a model for
  other joints or one that predicts nothing finite.
* :func:`control_torque`: the law.  ``compensate``: τ = Ĝ(q) (hand guiding);
  ``hold``: τ = Ĝ(q) + Kp (q_ref − q) − Kd q̇ (PD plus gravity feed-forward,
  which holds any configuration, stable or not).
* :func:`safe_command`: the one gate every command passes: the right length,
  finite, clamped to the torque limits; anything else raises
  :class:`UnsafeCommand` and nothing is sent.

At rest under any of these torques, τ_applied = G(q): the arm measures a static
pair (the paper's sample), see :mod:`isl_ros.static_pairs`.
"""
from dataclasses import dataclass

import numpy as np

MODES = ('compensate', 'hold')


class Rejected(ValueError):
    """An input message that cannot be used; ``reason`` is a short counter key."""

    def __init__(self, reason, message):
        super().__init__(message)
        self.reason = reason


class UnsafeCommand(ValueError):
    """A torque that must not be sent (wrong length or not finite)."""


class ModelMismatch(ValueError):
    """A model that cannot serve these joints."""


# ------------------------------------------------------------------------------ joints
def _unique(names, what):
    names = list(names)
    if not names:
        raise Rejected('no_names', f'{what} has no joint names (joints are matched by name)')
    seen = set()
    for nm in names:
        if nm in seen:
            raise Rejected('repeated_name', f'{what} names joint {nm!r} twice')
        seen.add(nm)
    return names


class JointMatcher:
    """Joint states and references, matched by name, in the order of ``joints``.

    ``joints`` empty: the order of the first joint state that is accepted
    (:attr:`joints` is None until then); ``adopt(names) -> joints`` may pick
    from its names or refuse it (raise :class:`Rejected`), so that one odd first
    message does not fix the joints for good.  A position beyond ``max_position``
    or a velocity beyond ``max_velocity`` (in magnitude) is implausible: one
    such message would otherwise command a full-limit torque.
    """

    def __init__(self, joints=None, max_position=np.inf, max_velocity=np.inf, adopt=None):
        self.max_position, self.max_velocity = float(max_position), float(max_velocity)
        self._adopt = adopt or list
        self.joints = list(joints) if joints else None
        if self.joints is not None:
            _unique(self.joints, "parameter 'joints'")

    @property
    def n(self):
        return 0 if self.joints is None else len(self.joints)

    def state(self, names, position, velocity=(), effort=()):
        """-> (q, q̇ or None when the message has no velocities); :class:`Rejected` otherwise."""
        names = _unique(names, 'joint state')
        k = len(names)
        if len(position) != k:
            raise Rejected('sizes', f'joint state: {len(position)} positions for {k} names')
        for field, values in (('velocity', velocity), ('effort', effort)):
            if len(values) not in (0, k):
                raise Rejected('sizes', f'joint state: {len(values)} {field} values for {k} names')
        pos = np.asarray(position, dtype=float)
        vel = np.asarray(velocity, dtype=float) if len(velocity) else None
        if not (np.all(np.isfinite(pos)) and (vel is None or np.all(np.isfinite(vel)))
                and np.all(np.isfinite(np.asarray(effort, dtype=float)))):
            raise Rejected('non_finite', 'joint state holds NaN or infinite values')
        if np.any(np.abs(pos) > self.max_position) or (vel is not None and np.any(np.abs(vel) > self.max_velocity)):
            raise Rejected('implausible', f'joint state beyond |q| <= {self.max_position:g} rad or '
                                          f'|qd| <= {self.max_velocity:g} rad/s')
        joints = self.joints if self.joints is not None else self._adopt(names)
        index = {nm: i for i, nm in enumerate(names)}
        missing = [j for j in joints if j not in index]
        if missing:
            raise Rejected('missing_joint', f'joint state lacks joints {missing} (has {names})')
        idx = [index[j] for j in joints]
        if self.joints is None:
            self.joints = list(joints)
        return pos[idx], (None if vel is None else vel[idx])

    def reference(self, names, position, base=None):
        """-> q_ref from a reference (joints matched by name; the others keep ``base``)."""
        names = _unique(names, 'reference')
        if self.joints is None:
            raise Rejected('no_joints_yet', 'reference before the first joint state (joints unknown)')
        if len(position) != len(names):
            raise Rejected('sizes', f'reference: {len(position)} positions for {len(names)} names')
        pos = np.asarray(position, dtype=float)
        if not np.all(np.isfinite(pos)):
            raise Rejected('non_finite', 'reference holds NaN or infinite values')
        if np.any(np.abs(pos) > self.max_position):
            raise Rejected('implausible', f'reference beyond |q| <= {self.max_position:g} rad')
        unknown = [nm for nm in names if nm not in self.joints]
        if unknown:
            raise Rejected('unknown_joint', f'reference names joints {unknown} not in {self.joints}')
        if len(names) < self.n and base is None:
            raise Rejected('partial', f'reference names {len(names)} of {self.n} joints and there is '
                                      'no reference yet to complete it')
        out = np.array(base, dtype=float) if base is not None else np.empty(self.n)
        for nm, v in zip(names, pos):
            out[self.joints.index(nm)] = v
        return out


class VelocityEstimate:
    """q̇ from the message, or by finite differences of q over the stamps (0 for the first state)."""

    def __init__(self):
        self.reset()

    def reset(self):
        self._last = None

    def update(self, t, q, qd=None):
        last, self._last = self._last, (float(t), np.array(q, dtype=float))
        if qd is not None:
            return np.asarray(qd, dtype=float)
        if last is None or not t > last[0]:
            return np.zeros(len(q))
        return (np.asarray(q, dtype=float) - last[1]) / (t - last[0])


# ------------------------------------------------------------------------------ model
def model_joint_names(model):
    """The joint names stored with a model (meta ``joint_names``), or None."""
    names = (getattr(model, 'meta', None) or {}).get('joint_names') or None
    return None if names is None else [str(n) for n in names]


def check_model(model, joints):
    """Refuse a model that cannot serve ``joints`` (:class:`ModelMismatch` says why); -> ModelView."""
    n = len(joints)
    n_in = getattr(model, 'n_joints', n)
    n_out = getattr(model, 'n_outputs', n_in)
    if n_in != n or n_out != n:
        raise ModelMismatch(f'model maps {n_in} joints to {n_out} torques; the arm has {n} joints {list(joints)}')
    names = model_joint_names(model)
    if names is not None and (len(names) != n or set(names) != set(joints)):
        raise ModelMismatch(f'model is for joints {names}, not {list(joints)}')
    view = ModelView(model, joints, names)
    probe = view.predict(np.zeros(n))
    if probe.shape != (n,) or not np.all(np.isfinite(probe)):
        raise ModelMismatch(f'model predicts {probe.tolist()} at q = 0 (not {n} finite torques)')
    return view


class ModelView:
    """Ĝ in the order of ``joints``, whatever the order of the model's own ``joint_names``."""

    def __init__(self, model, joints, names=None):
        self.model = model
        self.joints = list(joints)
        self.names = list(names) if names else list(joints)
        self._idx = np.array([self.joints.index(nm) for nm in self.names])

    def predict(self, q):
        """Ĝ(q) for one configuration in ``joints`` order -> torques in ``joints`` order."""
        q = np.asarray(q, dtype=float)
        tau_model = np.asarray(self.model.predict(q[self._idx][None, :]), dtype=float).reshape(-1)
        if tau_model.size != len(self.joints):
            return np.full(len(self.joints), np.nan)       # caught by safe_command
        tau = np.empty(len(self.joints))
        tau[self._idx] = tau_model
        return tau

    def to_model_order(self, v):
        """A per-joint vector in ``joints`` order -> the model's order (samples for its learner)."""
        return np.asarray(v, dtype=float)[self._idx]


# ------------------------------------------------------------------------------ law
def control_torque(mode, g, q, qd, q_ref, kp, kd):
    """compensate: τ = Ĝ(q); hold: τ = Ĝ(q) + Kp (q_ref − q) − Kd q̇ (per-joint gains)."""
    g = np.asarray(g, dtype=float)
    if mode == 'compensate':
        return g.copy()
    if mode != 'hold':
        raise ValueError(f'unknown mode {mode!r}; known: {MODES}')
    return g + np.asarray(kp) * (np.asarray(q_ref) - np.asarray(q)) - np.asarray(kd) * np.asarray(qd)


@dataclass
class Command:
    """A torque that passed :func:`safe_command`: ``data`` (floats, ``n`` of them) and the clamped joints."""

    data: list
    clamped: np.ndarray

    @property
    def any_clamped(self):
        return bool(self.clamped.any())


def safe_command(tau, n, limits=None):
    """The one gate of every torque command.

    Returns a :class:`Command` of exactly ``n`` finite values within
    ``±limits`` (clamped there, and the clamped joints marked); raises
    :class:`UnsafeCommand` if ``tau`` does not have ``n`` values or any is NaN
    or infinite (a NaN is never clamped into something that looks valid).
    ``limits`` None: no clamp (finite values only).
    """
    try:
        t = np.asarray(tau, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise UnsafeCommand(f'torque is not numeric: {exc}') from None
    if n < 1 or t.shape != (n,):
        raise UnsafeCommand(f'torque has {t.size} values, the arm has {n} joints')
    if not np.all(np.isfinite(t)):
        raise UnsafeCommand(f'torque holds NaN or infinite values: {t.tolist()}')
    clamped = np.zeros(n, dtype=bool)
    if limits is not None:
        lim = np.asarray(limits, dtype=float).reshape(-1)
        if lim.shape != (n,) or not np.all(lim > 0) or not np.all(np.isfinite(lim)):
            raise UnsafeCommand(f'torque limits {lim.tolist()} are not {n} finite positive values')
        clamped = np.abs(t) > lim
        t = np.clip(t, -lim, lim)
    return Command([float(v) for v in t], clamped)
