"""``ros2 run isl_ros record --out DIR [--topics T ...]``: record a run into a rosbag2 (MCAP).

Records every topic of the graph (or the ones named) until Ctrl-C or
``--duration`` seconds, with the recorder node (``isl_ros.nodes.recorder``):
serialized messages as received, message definitions, offered QoS profiles.
Real ``ros2 bag info DIR`` and ``ros2 bag play DIR`` read the result.

For other tools (``learn --record``): :func:`start_recording` puts a recorder
on an existing executor, :func:`stop_recording` finishes the bag.
"""
import argparse
import os
import signal
import sys
import time


def start_recording(context, executor, out_dir, topics=(), storage='mcap', node_name='recorder'):
    """A :class:`RecorderNode` recording into ``out_dir`` on ``executor`` (in ``context``); returns it.

    An existing ``out_dir`` is moved aside to ``out_dir.previous-<unix time>`` (nothing is
    deleted).  Call :func:`stop_recording` at the end, before the executor is shut down.
    """
    from rclpy.parameter import Parameter
    from isl_ros.nodes.recorder import RecorderNode
    if os.path.exists(out_dir):
        os.replace(out_dir, f'{out_dir}.previous-{int(time.time())}')
    params = {'out': os.fspath(out_dir), 'storage': storage, 'topics': list(topics) or ['']}
    node = RecorderNode(context=context, node_name=node_name,
                        parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    executor.add_node(node)
    return node


def stop_recording(recorder, executor=None, drain=0.2):
    """Spin ``drain`` s more (messages in flight), close the bag, remove the node; topic -> count."""
    if executor is not None and drain > 0:
        end = time.monotonic() + drain
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
    counts = recorder.close()
    if executor is not None:
        executor.remove_node(recorder)
    recorder.destroy_node()
    return counts


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog='ros2 run isl_ros record', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--out', required=True, help='bag directory to create (must not exist)')
    ap.add_argument('--topics', nargs='*', default=[], help='topics to record (default: every topic)')
    ap.add_argument('--exclude', nargs='*', default=[], help='topics not to record')
    ap.add_argument('--storage', default='mcap', choices=['mcap', 'sqlite3'])
    ap.add_argument('--duration', type=float, default=0.0, help='stop after this many seconds (0 = Ctrl-C)')
    return ap.parse_known_args(argv)


def main(argv=None):
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from isl_ros.nodes.recorder import RecorderNode
    from isl_ros.ros.params import ParameterError

    args, ros_args = parse_args(argv)
    if os.path.exists(args.out):
        print(f'record: --out {args.out} exists already; not overwriting', file=sys.stderr)
        return 2
    stop = {'flag': False}
    for sg in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sg, lambda *_: stop.update(flag=True))
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    executor = EventsExecutor()
    params = {'out': args.out, 'storage': args.storage, 'topics': args.topics or [''],
              'exclude': args.exclude or ['']}
    try:
        node = RecorderNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    except ParameterError as exc:
        print(f'record: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor.add_node(node)
    end = time.monotonic() + args.duration if args.duration > 0 else float('inf')
    try:
        while not stop['flag'] and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
    finally:
        counts = node.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    for topic, count in sorted(counts.items()):
        print(f'{count:8d}  {topic}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
