"""Message round trips per second: the floor under the live graph's ROS overhead.

Ping-pong of an ``isl_ros`` row-table message (``std_msgs/Float64MultiArray``,
one sample row) between two nodes on EventsExecutors, spun as the nodes spin
(``spin_once`` slices): in one process, and across two processes (Fast DDS).
One Goal Babbling sample needs four messages in sequence (settle request,
settled state, sample + prediction request, prediction reply), so
4 / (2 * round trips/s) is the least time per sample the messaging can cost.

    python bench/bench_transport.py [--n 3000]
"""
import argparse
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))
sys.path.insert(0, HERE)


def _qos(depth):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


def _echo(domain, seconds, depth=10):
    import rclpy
    from rclpy.experimental import EventsExecutor
    from std_msgs.msg import Float64MultiArray
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    ex = EventsExecutor(context=ctx)
    node = rclpy.create_node('echo', context=ctx)
    ex.add_node(node)
    pub = node.create_publisher(Float64MultiArray, 'pong', _qos(depth))
    node.create_subscription(Float64MultiArray, 'ping', pub.publish, _qos(depth))
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end and ctx.ok():
        ex.spin_once(timeout_sec=0.1)
    return ex, node, ctx


def ping(n, domain, in_process, depth=10):
    import rclpy
    from rclpy.experimental import EventsExecutor
    from std_msgs.msg import Float64MultiArray
    from isl_ros.nodes.common import encode_rows
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    ex = EventsExecutor(context=ctx)
    node = rclpy.create_node('ping', context=ctx)
    ex.add_node(node)
    proc = None
    if in_process:
        echo = rclpy.create_node('echo', context=ctx)
        ex.add_node(echo)
        pub_e = echo.create_publisher(Float64MultiArray, 'pong', _qos(depth))
        echo.create_subscription(Float64MultiArray, 'ping', pub_e.publish, _qos(depth))
    else:
        proc = subprocess.Popen([sys.executable, __file__, '--echo', '--domain', str(domain), '--depth', str(depth)])
    pub = node.create_publisher(Float64MultiArray, 'ping', _qos(depth))
    count = [0]

    def on_pong(msg):
        count[0] += 1
        if count[0] < n:
            pub.publish(msg)
    node.create_subscription(Float64MultiArray, 'pong', on_pong, _qos(depth))
    t0 = time.monotonic()
    while pub.get_subscription_count() == 0 or node.count_publishers('pong') == 0:
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() - t0 > 30:
            raise SystemExit('echo node not discovered within 30 s')
    t_warm = time.monotonic() + 1.0
    while time.monotonic() < t_warm:
        ex.spin_once(timeout_sec=0.05)
    t = time.perf_counter()
    pub.publish(encode_rows('isl_ros/sample/v1', [[1.0, 0.7, 0.1, 0.2, -1.5, 0.3]]))
    while count[0] < n:
        ex.spin_once(timeout_sec=0.1)
    rate = n / (time.perf_counter() - t)
    if proc is not None:
        proc.terminate()
        proc.wait(10)
    ex.shutdown()
    rclpy.try_shutdown(context=ctx)
    return rate


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--n', type=int, default=3000)
    ap.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--domain', type=int, default=0)
    ap.add_argument('--depth', type=int, nargs='*', default=[10, 1000], help='reliable keep-last depths to compare')
    a = ap.parse_args(argv)
    domain = a.domain or 60 + os.getpid() % 30
    if a.echo:
        _echo(domain, 120, a.depth[0])
        return 0
    lines = ['| way | QoS (reliable, keep-last) | round trips/s | least messaging time per sample (4 messages) [ms] |',
             '|---|---|---|---|']
    for way, inproc in (('one process', True), ('two processes', False)):
        for depth in a.depth:
            r = ping(a.n, domain, inproc, depth)
            lines.append(f'| {way} | depth {depth} | {r:.0f} | {2000.0 / r:.2f} |')
            print(lines[-1], flush=True)
    from bench_learning import machine
    text = '\n'.join(['# Message round trips (transport floor)', '',
                       f'Machine: {machine()}.  Command: `python bench/bench_transport.py --n {a.n}`', ''] + lines)
    os.makedirs(os.path.join(HERE, 'results'), exist_ok=True)
    with open(os.path.join(HERE, 'results', 'transport.md'), 'w') as f:
        f.write(text + '\n')
    print(text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
