"""``ros2 run isl_ros replay --bag DIR``: a recorded run's learning inputs into the live learner.

Publishes the bag's ``isl/samples``, ``isl/sst`` and ``isl/primary_relations``
(``--topics`` others, ``--all`` everything) as recorded -- the serialized
messages, in order, latched topics latched -- once the learner subscribes
them, then exits (code 0; 1 if the learner never appeared or stopped taking
samples; 2 for a bag it cannot use).  ``--rate 0`` (default) goes as fast as
the learner takes the samples, ``--rate 1`` keeps the recorded timing.  The
replay node's parameters: ``isl_ros.nodes.replay``.
"""
import argparse
import signal
import sys
import time


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog='ros2 run isl_ros replay', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--bag', required=True, help='rosbag2 directory (MCAP or sqlite3)')
    ap.add_argument('--topics', nargs='*', default=[], help='recorded topics to replay (default: the learning topics)')
    ap.add_argument('--all', action='store_true', help='replay every recorded topic')
    ap.add_argument('--rate', type=float, default=0.0, help='0 = as fast as the learner takes them (default); '
                    '1 = recorded timing; 2 = twice as fast, ...')
    ap.add_argument('--wait-for', default='learner', help="node that must subscribe first (default learner; '' = any)")
    ap.add_argument('--wait-timeout', type=float, default=30.0, help='seconds to wait for it (0 = forever)')
    ap.add_argument('--hold', type=float, default=1.0, help='seconds to stay up after the last message (latched '
                    'values for late joiners)')
    return ap.parse_known_args(argv)


def main(argv=None):
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from isl_ros.nodes.replay import ReplayNode
    from isl_ros.ros.params import ParameterError

    args, ros_args = parse_args(argv)
    params = {'bag': args.bag, 'topics': args.topics or [''], 'all': args.all, 'rate': args.rate,
              'wait_for': args.wait_for, 'wait_timeout': args.wait_timeout}
    stop = {'flag': False}
    for sg in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sg, lambda *_: stop.update(flag=True))
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    executor = EventsExecutor()
    try:
        node = ReplayNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    except ParameterError as exc:
        print(f'replay: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor.add_node(node)
    t_done = None
    try:
        while not stop['flag'] and node.state != 'error':
            executor.spin_once(timeout_sec=0.05)
            if node.state == 'done':
                t_done = t_done or time.monotonic()
                if time.monotonic() - t_done >= args.hold:
                    break
    finally:
        state, error, published = node.state, node.error, dict(node.published)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    for topic, count in sorted(published.items()):
        print(f'{count:8d}  {topic}')
    if state == 'error':
        print(f'replay: {error}', file=sys.stderr)
        return 1
    return 0 if state == 'done' else 130


if __name__ == '__main__':
    raise SystemExit(main())
