"""Shared edge code for the nodes: parameters with descriptors, the row-table
message codec, counted rejection of bad input, and a standard ``main()``.

Internal isl_ros topics carry tables of float64 rows in a
``std_msgs/Float64MultiArray``: ``layout.dim[0]`` is labelled with the schema
name (for example ``isl_ros/sample/v1``) and its ``size`` is the number of
rows, ``layout.dim[1]`` is labelled ``columns`` and its ``size`` is the row
width.  ``data`` holds the rows one after the other.  Every schema is
documented in ``msgs_doc/``.
"""
import sys

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from isl_ros.procutil import teardown_watchdog
from isl_ros.ros.params import ParameterError  # noqa: F401  (one class for every node)
from isl_ros.wire import BadMessage  # noqa: F401


def declare(node: Node, name, default, description, *, read_only=False, **constraints):
    """Declare a parameter with a description and return its value."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if 'additional_constraints' in constraints:
        desc.additional_constraints = constraints['additional_constraints']
    return node.declare_parameter(name, default, desc).value


def require(condition, name, message):
    """Raise :class:`ParameterError` naming the parameter unless ``condition``."""
    if not condition:
        raise ParameterError(f"parameter '{name}': {message}")


def encode_rows(schema, rows):
    """Pack a 2-D float array (rows × columns) into a Float64MultiArray."""
    rows = np.atleast_2d(np.asarray(rows, dtype=float))
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=schema, size=rows.shape[0], stride=rows.size),
        MultiArrayDimension(label='columns', size=rows.shape[1], stride=rows.shape[1]),
    ]
    msg.data = rows.ravel().tolist()
    return msg


def subscribed_by(node, topic, node_name):
    """True once a node named ``node_name`` subscribes ``topic`` as seen from ``node``
    (discovery across processes takes seconds; a VOLATILE message sent before is lost)."""
    return any(i.node_name == node_name for i in node.get_subscriptions_info_by_topic(topic))


def published_by(node, topic, node_name):
    """True once a node named ``node_name`` publishes ``topic`` as seen from ``node``."""
    return any(i.node_name == node_name for i in node.get_publishers_info_by_topic(topic))


def decode_rows(msg, schema, columns=None):
    """Unpack a Float64MultiArray written by :func:`encode_rows`.

    Raises :class:`BadMessage` if the schema label, the sizes or the number of
    columns do not match, or if any value is NaN or infinite.
    """
    dims = msg.layout.dim
    if len(dims) != 2 or dims[0].label != schema:
        got = dims[0].label if dims else '<no layout>'
        raise BadMessage(f"expected schema '{schema}', got '{got}'")
    n_rows, n_cols = int(dims[0].size), int(dims[1].size)
    if columns is not None and n_cols != columns:
        raise BadMessage(f"'{schema}' needs {columns} columns, got {n_cols}")
    data = np.asarray(msg.data, dtype=float)
    if data.size != n_rows * n_cols:
        raise BadMessage(f"'{schema}' layout says {n_rows}x{n_cols} but data has {data.size} values")
    if not np.all(np.isfinite(data)):
        raise BadMessage(f"'{schema}' contains NaN or infinite values")
    return data.reshape(n_rows, n_cols)


class RejectCounter:
    """Counts and logs rejected input per reason, throttled so logs stay readable."""

    def __init__(self, node: Node):
        self._node = node
        self.counts = {}

    def reject(self, topic, reason):
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self._node.get_logger().warning(
            f'rejected message on {topic} (#{self.counts[topic]}): {reason}',
            throttle_duration_sec=2.0)

    @property
    def total(self):
        return sum(self.counts.values())


def run_node(node_cls, args=None):
    """Standard ``main()``: init, construct, spin, shut down cleanly on Ctrl-C/SIGTERM.

    A :class:`ParameterError` at start stops the node with exit code 2 and a
    message that names the parameter.  (``EventsExecutor.spin()`` does not
    return on SIGINT, so the executor is spun in short slices and our own
    handler turns SIGINT/SIGTERM into a clean stop.)
    """
    import signal

    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = {'flag': False}

    def _stop(signum, frame):
        stop['flag'] = True

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    executor = EventsExecutor()
    try:
        node = node_cls()
        executor.add_node(node)
        while not stop['flag'] and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ParameterError as exc:
        print(f'[{node_cls.__name__}] {exc}', file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if node is not None and hasattr(node, 'before_teardown'):
            node.before_teardown()          # the node's own last work (e.g. a checkpoint), unbounded
        watchdog = teardown_watchdog(node_cls.__name__, code)
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        watchdog.cancel()
    return code

