"""The ``ros2`` shim's graph verbs: ``topic list/echo/hz/info`` and ``node list`` over rclpy.

Output formats follow ros2cli (Jazzy); ``msgs_doc/cli.md`` documents them.  There is no
daemon: every call creates a hidden temporary node (:class:`GraphNode`) and waits for
discovery (:meth:`GraphNode.discover` spins until the graph stops changing).
"""
import argparse
import math
import os
import signal
import sys
import threading
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.expand_topic_name import expand_topic_name
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSPresetProfiles, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from isl_ros.procutil import teardown_watchdog
from isl_ros.ros.runtime import StopSignals
from isl_ros.tools import msg_yaml
from isl_ros.tools.msg_yaml import is_message, message_to_yaml
from isl_ros.tools.packages import CliError

DEFAULT_TRUNCATE_LENGTH = 128
# There is no daemon, so every call discovers the graph afresh.  Fast DDS participants
# announce themselves every 3 s and do not answer a newcomer at once, so a remote node
# can take up to ~3 s to appear: lists spin that long, topic look-ups stop when found.
DEFAULT_SPIN_TIME = 3.5          # seconds: `topic list`, `node list`, `topic info`
DEFAULT_TOPIC_WAIT = 5.0         # seconds: longest wait for the topic of `echo`
QUIET_TIME = 1.0                 # seconds without a change in the graph before a list is printed
LONGEST_EXTRA = 5.0              # seconds at most beyond --spin-time while the graph keeps changing
DEFAULT_HZ_WINDOW = 10000
SHIM_NODE_PREFIX = '_ros2cli_shim_'

# SIGINT/SIGTERM only count (isl_ros.ros.runtime.StopSignals); GraphNode.spin_once raises at a safe
# point.  An exception raised asynchronously inside rclpy can leave an entity lock taken, and the
# teardown then blocks for good with the GIL held: a test saw ``ros2 topic hz`` ignore Ctrl-C.
STOPS = StopSignals()


def _raise_if_stopped():
    if STOPS.last == signal.SIGINT:
        raise KeyboardInterrupt()
    if STOPS.last is not None:
        raise Terminate()


def _message_class(type_name):
    try:
        return msg_yaml.get_message_class(type_name)
    except msg_yaml.UnknownMessageType as exc:
        raise CliError(str(exc)) from None


# --------------------------------------------------------------------------------------
# graph introspection over a temporary hidden rclpy node
# --------------------------------------------------------------------------------------

class Terminate(Exception):
    """Raised from the SIGTERM handler to unwind like Ctrl-C."""


class GraphNode:
    """A hidden temporary node in its own Context, for one CLI invocation."""

    def __init__(self, use_sim_time=False):
        self.context = rclpy.Context()
        # no rclpy signal handlers: main()'s flag handler stops the loops between spins
        rclpy.init(args=None, context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        overrides = [Parameter('use_sim_time', value=True)] if use_sim_time else []
        self.node = rclpy.create_node(
            f'{SHIM_NODE_PREFIX}{os.getpid()}', context=self.context,
            start_parameter_services=False, enable_rosout=False,
            parameter_overrides=overrides)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_once(self, timeout=0.05):
        _raise_if_stopped()
        self.executor.spin_once(timeout_sec=timeout)
        _raise_if_stopped()

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin_once(min(0.05, max(0.0, end - time.monotonic())))

    def wait_until(self, predicate, timeout):
        end = time.monotonic() + timeout
        while True:
            value = predicate()
            if value or time.monotonic() >= end:
                return value
            self.spin_once(0.05)

    def discover(self, spin_time, quiet=QUIET_TIME, longest=LONGEST_EXTRA):
        """Spin ``spin_time`` seconds so that DDS discovery fills the graph, and on until it has not
        changed for ``quiet`` seconds (at most ``longest`` more): what ros2cli's daemon would know.

        A node that has just started announces its participant first and its publishers and
        subscriptions one by one, so a snapshot taken meanwhile misses some of its topics.
        """
        start = time.monotonic()
        last, changed = None, start
        while True:
            now = time.monotonic()
            sig = self.signature()
            if sig != last:
                last, changed = sig, now
            if (now - start >= spin_time and now - changed >= quiet) or now - start >= spin_time + longest:
                return
            self.spin_once(0.05)

    def signature(self):
        """What the graph shows: every topic with its types and endpoint counts, every node."""
        n = self.node
        topics = tuple((name, tuple(types), n.count_publishers(name), n.count_subscribers(name))
                       for name, types in sorted(n.get_topic_names_and_types()))
        return topics, tuple(sorted(n.get_node_names_and_namespaces()))

    def topic_types(self, topic):
        for name, types in self.node.get_topic_names_and_types():
            if name == topic:
                return list(types)
        return None

    def close(self):
        watchdog = teardown_watchdog('ros2', 0)       # a hung DDS teardown must not keep Ctrl-C from working
        try:
            self.executor.shutdown(timeout_sec=0.1)
            self.node.destroy_node()
        except Exception:  # pragma: no cover - best effort at exit
            pass
        rclpy.try_shutdown(context=self.context)
        watchdog.cancel()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _add_node_args(parser, spin_time=DEFAULT_SPIN_TIME):
    parser.add_argument('--spin-time', type=float, default=spin_time,
                        help='Spin time in seconds to wait for discovery (default: %(default)s)')
    parser.add_argument('-s', '--use-sim-time', action='store_true',
                        help='Enable ROS simulation time')
    parser.add_argument('--no-daemon', action='store_true', help='ignored (the shim has no daemon)')


def _add_qos_args(parser):
    parser.add_argument('--qos-profile', choices=['system_default', 'sensor_data', 'services_default',
                                                  'parameters', 'parameter_events', 'action_status_default'],
                        default='sensor_data',
                        help='Quality of service preset profile to subscribe with (default: sensor_data)')
    parser.add_argument('--qos-depth', type=int, default=None)
    parser.add_argument('--qos-history', choices=['system_default', 'keep_last', 'keep_all'], default=None)
    parser.add_argument('--qos-reliability', choices=['system_default', 'reliable', 'best_effort'],
                        default=None)
    parser.add_argument('--qos-durability', choices=['system_default', 'volatile', 'transient_local'],
                        default=None)


def _hidden(name):
    return any(part.startswith('_') for part in name.split('/') if part)


def _expand(node, topic):
    try:
        return expand_topic_name(topic, node.get_name(), node.get_namespace())
    except Exception as exc:
        raise CliError(str(exc)) from None


def choose_qos(node, topic, args):
    """The subscription QoS ros2cli would pick: a preset, adapted to the publishers on the topic."""
    profile = QoSPresetProfiles.get_from_short_key(args.qos_profile)
    explicit = any(getattr(args, k) is not None for k in
                   ('qos_reliability', 'qos_durability', 'qos_depth', 'qos_history'))
    if explicit:
        if args.qos_reliability is not None:
            profile.reliability = QoSReliabilityPolicy.get_from_short_key(args.qos_reliability)
        if args.qos_durability is not None:
            profile.durability = QoSDurabilityPolicy.get_from_short_key(args.qos_durability)
        if args.qos_history is not None:
            profile.history = QoSHistoryPolicy.get_from_short_key(args.qos_history)
        if args.qos_depth is not None:
            profile.depth = args.qos_depth
        return profile
    pubs = node.get_publishers_info_by_topic(topic)
    if not pubs:
        return profile
    reliable = sum(p.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE for p in pubs)
    transient = sum(p.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
    if reliable == len(pubs):
        profile.reliability = QoSReliabilityPolicy.RELIABLE
    else:
        if reliable:
            print('Some, but not all, publishers are offering QoSReliabilityPolicy.RELIABLE. '
                  'Falling back to QoSReliabilityPolicy.BEST_EFFORT as it will connect to all '
                  'publishers')
        profile.reliability = QoSReliabilityPolicy.BEST_EFFORT
    if transient == len(pubs):
        profile.durability = QoSDurabilityPolicy.TRANSIENT_LOCAL
    else:
        if transient:
            print('Some, but not all, publishers are offering QoSDurabilityPolicy.TRANSIENT_LOCAL. '
                  'Falling back to QoSDurabilityPolicy.VOLATILE as it will connect to all '
                  'publishers')
        profile.durability = QoSDurabilityPolicy.VOLATILE
    return profile


def _wait_for_topic(g, topic, spin_time, need_publisher=True):
    """Spin until ``topic`` is in the graph (with a publisher); return its types or None."""
    def ready():
        types = g.topic_types(topic)
        if types and (not need_publisher or g.node.count_publishers(topic) > 0):
            return types
        return None
    return g.wait_until(ready, spin_time)


def topic_list(argv):
    parser = argparse.ArgumentParser(prog='ros2 topic list', description='Output a list of available topics')
    parser.add_argument('-t', '--show-types', action='store_true', help='Additionally show the topic type')
    parser.add_argument('-c', '--count-topics', action='store_true', help='Only display the number of topics discovered')
    parser.add_argument('--include-hidden-topics', action='store_true', help='Consider hidden topics as well')
    _add_node_args(parser)
    args = parser.parse_args(argv)
    with GraphNode(args.use_sim_time) as g:
        g.discover(args.spin_time)
        topics = sorted((n, t) for n, t in g.node.get_topic_names_and_types()
                        if args.include_hidden_topics or not _hidden(n))
    if args.count_topics:
        print(len(topics))
        return 0
    for name, types in topics:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def topic_info(argv):
    parser = argparse.ArgumentParser(prog='ros2 topic info', description='Print information about a topic')
    parser.add_argument('topic_name')
    parser.add_argument('-v', '--verbose', action='store_true',
                        help='Prints detailed information like the node name, node namespace, '
                             'topic type, GUID and QoS Profile of the publishers and subscribers')
    _add_node_args(parser)
    args = parser.parse_args(argv)
    with GraphNode(args.use_sim_time) as g:
        start = time.monotonic()
        topic = _expand(g.node, args.topic_name)
        # a node that has just started announces its endpoints one by one, seconds apart under load:
        # wait for the topic at least as long as `echo` does, then for the rest of --spin-time
        types = _wait_for_topic(g, topic, max(args.spin_time, DEFAULT_TOPIC_WAIT), need_publisher=False)
        if not types:
            raise CliError(f"Unknown topic '{topic}'")
        g.discover(max(0.0, args.spin_time - (time.monotonic() - start)))  # all endpoints
        end = '\n' if args.verbose else ''
        print(f"Type: {', '.join(g.topic_types(topic) or types)}{end}")
        pubs = g.node.get_publishers_info_by_topic(topic)
        print(f'Publisher count: {len(pubs)}{end}')
        if args.verbose:
            for info in pubs:
                print(info, end='\n\n')
        subs = g.node.get_subscriptions_info_by_topic(topic)
        print(f'Subscription count: {len(subs)}{end}')
        if args.verbose:
            for info in subs:
                print(info, end='\n\n')
    return 0


def node_list(argv):
    parser = argparse.ArgumentParser(prog='ros2 node list', description='Output a list of available nodes')
    parser.add_argument('-a', '--all', action='store_true', help='Display all nodes even hidden ones')
    parser.add_argument('-c', '--count-nodes', action='store_true', help='Only display the number of nodes discovered')
    _add_node_args(parser)
    args = parser.parse_args(argv)
    with GraphNode(args.use_sim_time) as g:
        g.discover(args.spin_time)
        own = g.node.get_fully_qualified_name()
        names = set()
        for name, ns in g.node.get_node_names_and_namespaces():
            full = ns.rstrip('/') + '/' + name
            if full == own:
                continue
            if args.all or not _hidden(full):
                names.add(full)
    if args.count_nodes:
        print(len(names))
        return 0
    for name in sorted(names):
        print(name)
    return 0


def _resolve_topic_class(g, topic, message_type, spin_time):
    if message_type is not None:
        _wait_for_topic(g, topic, spin_time)  # only to learn the publishers' QoS
        return _message_class(message_type)
    types = _wait_for_topic(g, topic, spin_time)
    if types is None:
        types = g.topic_types(topic)  # subscribers only: the type is still known
    if not types:
        print(f'WARNING: topic [{topic}] does not appear to be published yet', file=sys.stderr)
        raise CliError('Could not determine the type for the passed topic')
    if len(types) > 1:
        raise CliError(f"Cannot echo topic '{topic}', as it contains more than one type: "
                       f"[{', '.join(types)}]")
    return _message_class(types[0])


def topic_echo(argv):
    parser = argparse.ArgumentParser(prog='ros2 topic echo', description='Output messages from a topic')
    parser.add_argument('topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    parser.add_argument('message_type', nargs='?', help="Type of the ROS message (e.g. 'std_msgs/msg/String')")
    _add_qos_args(parser)
    parser.add_argument('--field', default=None, help="Echo only this field; '.' selects sub-fields")
    parser.add_argument('-f', '--full-length', action='store_true',
                        help="Output all elements for arrays, bytes, and strings (no truncation)")
    parser.add_argument('-l', '--truncate-length', type=int, default=DEFAULT_TRUNCATE_LENGTH,
                        help='The length to truncate arrays, bytes, and strings to (default: %(default)s)')
    parser.add_argument('--no-arr', action='store_true', help="Don't print array fields of messages")
    parser.add_argument('--no-str', action='store_true', help="Don't print string fields of messages")
    parser.add_argument('--flow-style', action='store_true', help='Print collections in the flow style')
    parser.add_argument('--once', action='store_true', help='Print the first message received and then exit.')
    parser.add_argument('--timeout', type=float, default=None, metavar='N',
                        help='Stop after N seconds (exit code 0; with --once and no message: 1)')
    _add_node_args(parser, DEFAULT_TOPIC_WAIT)
    args = parser.parse_args(argv)
    if args.truncate_length < 0:
        parser.error('value must be non-negative integer')
    field = None
    if args.field is not None:
        field = [f for f in args.field.split('.') if f]
        if not field:
            raise CliError(f"Invalid field value '{args.field}'")
    truncate = None if args.full_length else args.truncate_length
    state = {'count': 0}

    def callback(msg):
        sub = msg
        for f in field or ():
            try:
                sub = getattr(sub, f)
            except AttributeError as exc:
                raise CliError(f"Invalid field '{'.'.join(field)}': {exc}") from None
        if state['count'] and args.once:
            return
        state['count'] += 1
        if not is_message(sub):
            print(sub, end='\n---\n')
        else:
            print(message_to_yaml(sub, truncate_length=truncate, no_arr=args.no_arr,
                                  no_str=args.no_str, flow_style=args.flow_style), end='---\n')
        sys.stdout.flush()

    with GraphNode(args.use_sim_time) as g:
        topic = _expand(g.node, args.topic_name)
        msg_class = _resolve_topic_class(g, topic, args.message_type, args.spin_time)
        qos = choose_qos(g.node, topic, args)
        g.node.create_subscription(msg_class, topic, callback, qos)
        end = None if args.timeout is None else time.monotonic() + args.timeout
        while not (args.once and state['count']):
            if end is not None and time.monotonic() >= end:
                return 1 if args.once else 0
            g.spin_once(0.1)
    return 0


class _HzStats:
    """Inter-arrival statistics like ros2cli's ROSTopicHz (nanoseconds, one topic)."""

    def __init__(self, clock, window):
        self.clock = clock
        self.window = window
        self.lock = threading.Lock()
        self.t0 = -1
        self.tn = 0
        self.times = []
        self.last_printed = 0

    def on_message(self, _msg):
        with self.lock:
            now = self.clock.now().nanoseconds
            if now == 0:
                if self.times:
                    print('time has reset, resetting counters')
                    self.times = []
                return
            if self.t0 < 0 or self.t0 > now:
                self.t0 = self.tn = now
                self.times = []
            else:
                self.times.append(now - self.tn)
                self.tn = now
            if len(self.times) > self.window:
                self.times.pop(0)

    def report(self):
        """The ros2cli text once a second of new messages has arrived, else None."""
        with self.lock:
            if not self.times:
                return None
            if self.last_printed == 0:
                self.last_printed = self.tn
                return None
            if self.tn < self.last_printed + 1e9:
                return None
            n = len(self.times)
            mean = sum(self.times) / n
            rate = 1.0 / mean if mean > 0 else 0.0
            std = math.sqrt(sum((x - mean) ** 2 for x in self.times) / n)
            self.last_printed = self.tn
            return ('average rate: %.3f\n\tmin: %.3fs max: %.3fs std dev: %.5fs window: %s'
                    % (rate * 1e9, min(self.times) * 1e-9, max(self.times) * 1e-9, std * 1e-9, n))


def topic_hz(argv):
    parser = argparse.ArgumentParser(prog='ros2 topic hz', description='Print the average receiving rate to screen.')
    parser.add_argument('topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    parser.add_argument('-w', '--window', dest='window_size', type=int, default=DEFAULT_HZ_WINDOW,
                        metavar='WINDOW', help='window size, in # of messages, for calculating rate '
                                               '(default: %(default)s)')
    parser.add_argument('--wall-time', dest='use_wtime', action='store_true',
                        help='calculates rate using wall time')
    _add_qos_args(parser)
    _add_node_args(parser)
    args = parser.parse_args(argv)
    if args.window_size <= 0:
        parser.error('value must be a positive integer')
    with GraphNode(args.use_sim_time) as g:
        topic = _expand(g.node, args.topic_name)
        types = None
        while types is None:  # like ros2cli: pause until the topic is published
            types = _wait_for_topic(g, topic, 1.0)
        msg_class = _message_class(types[0])
        clock = Clock(clock_type=ClockType.SYSTEM_TIME) if args.use_wtime else g.node.get_clock()
        stats = _HzStats(clock, args.window_size)
        g.node.create_subscription(msg_class, topic, stats.on_message, choose_qos(g.node, topic, args),
                                   raw=True)
        while True:
            g.spin_once(0.05)
            text = stats.report()
            if text is not None:
                print(text)
                sys.stdout.flush()


TOPIC_VERBS = {'list': topic_list, 'echo': topic_echo, 'hz': topic_hz, 'info': topic_info}
NODE_VERBS = {'list': node_list}
