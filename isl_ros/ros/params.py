"""Node parameters declared from a table: one row per parameter, one helper that declares them all.

Each node keeps a module-level ``PARAMS = (Param(...), ...)`` and calls
``self.cfg = declare_params(self, PARAMS)`` in its constructor.  The helper

* declares every parameter with a :class:`ParameterDescriptor` (description,
  numeric range, the allowed values as ``additional_constraints``, read-only), so
  ``ros2 param describe`` shows what a value may be;
* accepts an int where a float is meant (``rate: 1`` in a YAML file), and a single
  number where a list is meant;
* checks each value and raises :class:`ParameterError` naming the parameter, which
  stops the node at start (:func:`isl_ros.ros.runtime.run_node` exits with code 2);
* returns a :class:`Config`: attribute access, typed values (floats as ``float``,
  lists of numbers as numpy arrays).

Per-joint values (``per_joint=True``: one value for all joints or one per joint)
are expanded later, once the number of joints is known, with :func:`per_joint`.
"""
import sys
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

KINDS = ('bool', 'int', 'float', 'str', 'floats', 'strs')


class ParameterError(ValueError):
    """A node parameter has an invalid value; the message names the parameter."""


@dataclass(frozen=True)
class Param:
    """One row of a node's parameter table.

    ``range`` is an inclusive ``(low, high)`` (None = open on that side);
    ``positive`` requires every value > 0 (the descriptor shows the range from 0);
    ``choices`` lists the allowed strings; ``check`` is a further predicate on the
    typed value, with ``message`` saying what it requires.  ``kind`` is inferred
    from the default unless given (a list default needs it when empty).
    """

    name: str
    default: Any
    description: str
    kind: Optional[str] = None
    range: Optional[tuple] = None
    choices: Optional[tuple] = None
    check: Optional[Callable[[Any], bool]] = None
    message: str = ''
    per_joint: bool = False
    read_only: bool = False
    finite: bool = True
    positive: bool = False

    def __post_init__(self):
        if self.kind is None:
            object.__setattr__(self, 'kind', _infer_kind(self.default))
        if self.kind not in KINDS:
            raise ValueError(f'Param {self.name}: kind must be one of {KINDS}')
        if self.positive and self.range is None:
            object.__setattr__(self, 'range', (0, None))


def _infer_kind(default):
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'int'
    if isinstance(default, float):
        return 'float'
    if isinstance(default, str):
        return 'str'
    if isinstance(default, (list, tuple)) and default and all(isinstance(v, str) for v in default):
        return 'strs'
    if isinstance(default, (list, tuple)):
        return 'floats'
    raise ValueError(f'cannot infer a parameter kind from {default!r}')


class Config(dict):
    """The typed values of a node's parameters; ``cfg.name`` or ``cfg['name']``."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None

    def __setattr__(self, name, value):
        self[name] = value


def describe(p):
    """The :class:`ParameterDescriptor` of a table row."""
    d = ParameterDescriptor(description=p.description, read_only=p.read_only,
                            dynamic_typing=p.kind in ('float', 'floats'))
    notes = []
    if p.range is not None:
        lo, hi = p.range
        if p.kind == 'int':
            d.integer_range = [IntegerRange(from_value=int(lo if lo is not None else -2 ** 63),
                                            to_value=int(hi if hi is not None else 2 ** 63 - 1), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo if lo is not None else -sys.float_info.max),
                                                         to_value=float(hi if hi is not None else sys.float_info.max),
                                                         step=0.0)]
        if p.kind == 'floats':
            notes.append(f'each value in [{_bound(lo, "-inf")}, {_bound(hi, "inf")}]')
    if p.positive:
        notes.append('> 0')
    if p.choices:
        notes.append('one of: ' + ', '.join(map(str, p.choices)))
    if p.per_joint:
        notes.append('one value for all joints, or one per joint')
    if p.message:
        notes.append(p.message)
    d.additional_constraints = '; '.join(notes)
    return d


def _typed(p, value):
    """The value converted to the row's kind, or ParameterError."""
    bad = ParameterError(f"parameter '{p.name}': expected {p.kind}, got {value!r}")
    if p.kind == 'bool':
        if not isinstance(value, bool):
            raise bad
        return value
    if p.kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return int(value)
    if p.kind == 'float':
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        return float(value)
    if p.kind == 'str':
        if not isinstance(value, str):
            raise bad
        return value
    if p.kind == 'strs':
        if isinstance(value, str):
            value = [value]
        if not all(isinstance(v, str) for v in value):
            raise bad
        return [v for v in value if v != '']
    # floats: a number, a list of numbers, or an empty list
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    if isinstance(value, (bytes, str)) or not hasattr(value, '__len__'):
        raise bad
    try:
        return np.asarray(list(value), dtype=float)
    except (TypeError, ValueError):
        raise bad from None


def validate(p, value):
    """Check a typed value against the row; raise ParameterError naming the parameter."""
    where = f"parameter '{p.name}'"
    if p.kind in ('float', 'floats') and p.finite:
        if not np.all(np.isfinite(value)):
            raise ParameterError(f'{where}: values must be finite (got {_show(value)})')
    if p.range is not None and p.kind in ('int', 'float', 'floats'):
        lo, hi = p.range
        v = np.asarray(value, dtype=float)
        if (lo is not None and np.any(v < lo)) or (hi is not None and np.any(v > hi)):
            raise ParameterError(f'{where}: must be in [{_bound(lo, "-inf")}, {_bound(hi, "inf")}] '
                                 f'(got {_show(value)})')
    if p.positive and np.any(np.asarray(value, dtype=float) <= 0):
        raise ParameterError(f'{where}: must be > 0 (got {_show(value)})')
    if p.choices is not None:
        items = value if p.kind == 'strs' else [value]
        for v in items:
            if v not in p.choices:
                raise ParameterError(f"{where}: must be one of {', '.join(map(str, p.choices))} (got {v!r})")
    if p.check is not None and not p.check(value):
        raise ParameterError(f'{where}: {p.message or "invalid value"} (got {_show(value)})')
    return value


def _bound(b, default):
    return default if b is None else f'{b:g}'


def _show(value):
    return np.asarray(value).tolist() if isinstance(value, np.ndarray) else repr(value)


def declare_params(node, table):
    """Declare every row of ``table`` on ``node``; return the checked, typed :class:`Config`."""
    cfg = Config()
    for p in table:
        default = list(p.default) if isinstance(p.default, tuple) else p.default
        try:
            raw = node.declare_parameter(p.name, default, describe(p)).value
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise ParameterError(f"parameter '{p.name}': {exc}") from None
        cfg[p.name] = validate(p, _typed(p, raw))
    return cfg


def per_joint(cfg_or_value, n, name='value'):
    """One value for all joints, or one per joint -> an array of n floats (ParameterError otherwise)."""
    v = np.atleast_1d(np.asarray(cfg_or_value, dtype=float))
    if v.size == 1:
        return np.full(n, float(v[0]))
    if v.size != n:
        raise ParameterError(f"parameter '{name}': needs 1 or {n} values, got {v.size}")
    return v.copy()


def joint_values(cfg, table, n):
    """Every ``per_joint`` row of ``table`` expanded to n values (an empty list stays empty: 'default').

    Raises :class:`ParameterError` naming the first parameter whose size fits neither 1 nor n.
    """
    out = Config()
    for p in table:
        if p.per_joint:
            v = np.atleast_1d(np.asarray(cfg[p.name], dtype=float))
            out[p.name] = v.copy() if v.size == 0 else per_joint(v, n, p.name)
    return out


# -- parameters changed while the node runs (``ros2 param set``) ---------------------------------
def dynamic_params(node, table, cfg, names, apply):
    """Let the rows ``names`` of ``table`` change while ``node`` runs, through its parameter services.

    A new value is typed and checked like a start value (:func:`validate`), then
    ``apply(name, value)`` may refuse it by raising ``ValueError``; a refused set
    keeps the old value and the caller gets the reason (``ros2 param set`` prints
    ``Setting parameter failed: <reason>``).  An accepted value is stored in
    ``cfg``.  Every other row may only be set to the value it already has: its
    value is read at start only, so a change would do nothing (refused, saying so).
    """
    from rcl_interfaces.msg import SetParametersResult
    rows = {p.name: p for p in table}

    def on_set(params):
        staged = []
        for prm in params:
            p = rows.get(prm.name)
            if p is None:
                continue
            try:
                value = validate(p, _typed(p, prm.value))
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            if prm.name not in names:
                if not _same(value, cfg[prm.name]):
                    return SetParametersResult(successful=False, reason=(
                        f"parameter '{prm.name}' is read at start only; restart the node to change it"))
                continue
            staged.append((prm.name, value))
        for name, value in staged:
            try:
                apply(name, value)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=f"parameter '{name}': {exc}")
            cfg[name] = value
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return on_set


def _same(a, b):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    return a == b
