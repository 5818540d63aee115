"""How every isl_ros process runs its nodes: init, spin until a signal, tear down, never hang.

Signals only set a flag; the executor is spun in short slices and the flag is
checked between them, so no exception is ever raised asynchronously inside
rclpy (which can leave an entity lock taken).  After a node's own last work
(``before_teardown``, e.g. the learner's final checkpoint) the ROS teardown is
bounded in time by :func:`isl_ros.procutil.teardown_watchdog`.
"""
import signal
import sys

import rclpy

from isl_ros.procutil import teardown_watchdog
from isl_ros.ros.params import ParameterError


def run_node(node_cls, args=None):
    """Standard ``main()``: init, construct, spin, shut down cleanly on Ctrl-C/SIGTERM.

    A :class:`ParameterError` at start stops the node with exit code 2 and a
    message that names the parameter.  (``EventsExecutor.spin()`` does not
    return on SIGINT, so the executor is spun in short slices and our own
    handler turns SIGINT/SIGTERM into a clean stop.)
    """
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
