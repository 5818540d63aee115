"""How every isl_ros process runs its nodes: init, spin until a signal, tear down, never hang.

One way for all of them (``run_node`` of every node, ``launch_graph``, ``learn``, ``batch``):

* :class:`StopSignals`: SIGINT/SIGTERM only count, they never raise inside rclpy (an
  exception raised asynchronously there can leave an entity lock taken, and the teardown
  then blocks for good);
* :class:`Runtime`: one rclpy context and one ``EventsExecutor``, spun in short slices; the
  stop count is checked between slices (``spin_once(allowed=k)`` raises :class:`Interrupted`
  at that safe point once more than k stops came);
* :meth:`Runtime.close`: each node's own last work first (``before_teardown``, e.g. the
  learner's final checkpoint, not bounded), then the ROS teardown, bounded in time by
  :func:`isl_ros.procutil.teardown_watchdog`.
"""
import os
import signal
import sys
import threading
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from isl_ros.procutil import teardown_watchdog
from isl_ros.ros.params import ParameterError


class Interrupted(KeyboardInterrupt):
    """More stop signals arrived than the caller allows (raised between executor slices)."""


_INSTALLED = []        # the StopSignals whose handlers are in place (see stop_requested)


def stop_requested():
    """True once SIGINT/SIGTERM reached this process's :class:`StopSignals`: long work inside one callback
    (the arm's settle loops) checks it and returns early, so a node stops within its 2 s."""
    return any(s.count for s in _INSTALLED)


class StopSignals:
    """Count SIGINT/SIGTERM while active (main thread only); the previous handlers come back on exit."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.count = 0
        self.last = None
        self._old = {}

    def _on(self, signum, frame):
        self.count += 1
        self.last = signum

    def install(self):
        if threading.current_thread() is threading.main_thread() and not self._old:
            self._old = {s: signal.signal(s, self._on) for s in self.SIGNALS}
            _INSTALLED.append(self)
        return self

    def ignore(self):
        """During a teardown: a further Ctrl-C must not cut it short."""
        if self._old:
            for s in self.SIGNALS:
                signal.signal(s, signal.SIG_IGN)

    def restore(self):
        for s, handler in self._old.items():
            signal.signal(s, handler)
        self._old = {}
        if self in _INSTALLED:
            _INSTALLED.remove(self)

    def __enter__(self):
        return self.install()

    def __exit__(self, *exc):
        self.restore()
        return False


class Runtime:
    """Nodes on one EventsExecutor in one context, spun until a signal; a bounded teardown.

    ``own_context``: a private context (on ``domain_id``, default: the environment's
    ``ROS_DOMAIN_ID``, as every ROS tool); False: rclpy's default context, initialised with
    ``args`` (so nodes built without a ``context`` argument, e.g. from ``cli_args``, join it).
    ``signals``: install :class:`StopSignals` (main thread only).
    """

    def __init__(self, args=None, *, domain_id=None, own_context=True, signals=True, name='isl_ros'):
        self.name = name
        self.code = 0
        self.stops = StopSignals()
        if signals:
            self.stops.install()
        self.domain_id = domain_id
        self.context = rclpy.Context() if own_context else None
        kw = {} if domain_id is None else {'domain_id': int(domain_id)}
        rclpy.init(args=args, context=self.context, signal_handler_options=SignalHandlerOptions.NO, **kw)
        self.executor = EventsExecutor(context=self.context) if own_context else EventsExecutor()
        self.nodes = []
        self._closed = False

    # ---------------------------------------------------------------- nodes
    def add(self, node):
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def create_node(self, name, **kwargs):
        """A plain rclpy node in this runtime's context (tools' own clients)."""
        return self.add(rclpy.create_node(name, context=self.context or rclpy.get_default_context(), **kwargs))

    def detach(self, node):
        """Stop spinning ``node`` now; it is destroyed with the others in :meth:`close` (events
        already queued for it may still reach it, so it must stay valid until then)."""
        self.executor.remove_node(node)

    def env(self, **extra):
        """The environment for child processes on the same domain as this runtime."""
        env = dict(os.environ, **extra)
        if self.domain_id is not None:
            env['ROS_DOMAIN_ID'] = str(self.domain_id)
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        return env

    # ---------------------------------------------------------------- spinning
    def ok(self):
        return rclpy.ok(context=self.context) if self.context is not None else rclpy.ok()

    def spin_once(self, timeout=0.05, allowed=0):
        """One executor slice; :class:`Interrupted` (at this safe point) once more than ``allowed`` stops came."""
        if self.stops.count > allowed:
            raise Interrupted()
        self.executor.spin_once(timeout_sec=timeout)
        if self.stops.count > allowed:
            raise Interrupted()

    def spin_until(self, predicate, timeout=None, allowed=0, slice_s=0.05):
        """Spin until ``predicate()`` (True) or ``timeout`` seconds (False)."""
        end = None if timeout is None else time.monotonic() + timeout
        while not predicate():
            if end is not None and time.monotonic() >= end:
                return bool(predicate())
            self.spin_once(slice_s, allowed)
        return True

    def spin_until_stopped(self, slice_s=0.1):
        """Spin until a stop signal (or the context is shut down); returns normally."""
        try:
            while self.ok() and not self.stops.count:
                self.executor.spin_once(timeout_sec=slice_s)
        except ExternalShutdownException:
            pass

    # ---------------------------------------------------------------- teardown
    def close(self, code=None):
        """Each node's ``before_teardown`` (unbounded), then the ROS teardown within the watchdog's time."""
        if self._closed:
            return
        self._closed = True
        code = self.code if code is None else code
        self.stops.ignore()
        for node in self.nodes:
            if hasattr(node, 'before_teardown'):
                node.before_teardown()
        watchdog = teardown_watchdog(self.name, code)
        try:
            self.executor.shutdown()
            for node in self.nodes:
                node.destroy_node()
            self.nodes = []
            rclpy.try_shutdown(context=self.context)
        finally:
            watchdog.cancel()
            self.stops.restore()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def exit_now(code=0):
    """End this process at once, after a clean :meth:`Runtime.close` (nodes' last work done, ROS torn down).

    The interpreter's own finalisation (the native libraries' destructors: DDS, pybullet) takes 0.7 s
    on an idle machine and several seconds on a loaded one, after every node is already gone; a node
    process must stop within 2 s of SIGINT/SIGTERM, so it skips that.  Only for the end of a process
    (``run_node``, ``launch_graph --in-process``), never inside a library call."""
    import logging
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(int(code))


def run_node(node_cls, args=None):
    """Standard ``main()``: init, construct, spin, shut down cleanly on Ctrl-C/SIGTERM.

    A :class:`ParameterError` at start stops the node with exit code 2 and a message that
    names the parameter.  The process ends right after the teardown (:func:`exit_now`).  (``EventsExecutor.spin()`` does not return on SIGINT, so the
    executor is spun in short slices and our own handler turns SIGINT/SIGTERM into a stop.)
    """
    rt = Runtime(args, own_context=False, name=node_cls.__name__)
    try:
        rt.add(node_cls())
        rt.spin_until_stopped()
    except ParameterError as exc:
        print(f'[{node_cls.__name__}] {exc}', file=sys.stderr)
        rt.code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rt.close()
    exit_now(rt.code)
