"""Message round trips: the floor under the live graph's ROS overhead.

Ping-pong of an ``isl_ros`` row-table message (``std_msgs/Float64MultiArray``,
one sample row, reliable keep-last 1000 as the graph uses) between two nodes
on EventsExecutors, spun as the nodes spin (``spin_once`` slices): in one
process and across two processes (Fast DDS).  Each side can do ``work``
seconds of busy computation before answering, as the arm does when it settles
(about 1.3 ms for the 2R): the wake-up after such a pause costs more than
after none.  The same ping-pong over an OS pipe between two processes is the
machine's own floor.  Overhead = round trip - 2 * work.

One Goal Babbling sample needs four messages in sequence (settle request,
settled state, sample + prediction request, prediction reply): two round
trips per sample.

    python bench/bench_transport.py [--n 2000]
"""
import argparse
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..'))
sys.path.insert(0, HERE)

QOS_DEPTH = 1000


def _busy(seconds):
    t = time.perf_counter()
    while time.perf_counter() - t < seconds:
        pass


def _qos():
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


def _echo_node(ctx, work):
    import rclpy
    from std_msgs.msg import Float64MultiArray
    node = rclpy.create_node('echo', context=ctx)
    pub = node.create_publisher(Float64MultiArray, 'pong', _qos())

    def on_ping(msg):
        _busy(work)
        pub.publish(msg)
    node.create_subscription(Float64MultiArray, 'ping', on_ping, _qos())
    return node


def _echo(domain, seconds, work):
    import rclpy
    from rclpy.experimental import EventsExecutor
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    ex = EventsExecutor(context=ctx)
    ex.add_node(_echo_node(ctx, work))
    t_end = time.monotonic() + seconds
    try:
        while time.monotonic() < t_end and ctx.ok():
            ex.spin_once(timeout_sec=0.1)
    except Exception:         # noqa: BLE001 -- the parent stops us with SIGTERM
        pass


def ros_ping(n, domain, in_process, work):
    """Round trip [s] through ROS 2 (one executor, or an echo node in a second process)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from std_msgs.msg import Float64MultiArray
    from isl_ros.wire import SAMPLE
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    ex = EventsExecutor(context=ctx)
    node = rclpy.create_node('ping', context=ctx)
    ex.add_node(node)
    proc = None
    if in_process:
        ex.add_node(_echo_node(ctx, work))
    else:
        proc = subprocess.Popen([sys.executable, __file__, '--echo', '--domain', str(domain), '--work', str(work)])
    pub = node.create_publisher(Float64MultiArray, 'ping', _qos())
    count = [0]

    def on_pong(msg):
        count[0] += 1
        _busy(work)
        if count[0] < n:
            pub.publish(msg)
    node.create_subscription(Float64MultiArray, 'pong', on_pong, _qos())
    try:
        t0 = time.monotonic()
        while pub.get_subscription_count() == 0 or node.count_publishers('pong') == 0:
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() - t0 > 30:
                raise SystemExit('echo node not discovered within 30 s')
        t_warm = time.monotonic() + 1.0
        while time.monotonic() < t_warm:
            ex.spin_once(timeout_sec=0.05)
        t = time.perf_counter()
        pub.publish(SAMPLE.encode([[0.0, 1.0, 0.7, 0.1, 0.2, -1.5, 0.3]]))
        while count[0] < n:
            ex.spin_once(timeout_sec=0.1)
        return (time.perf_counter() - t) / n
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(10)
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)


def pipe_ping(n, work):
    """Round trip [s] of one byte over OS pipes between two processes (no ROS)."""
    r1, w1 = os.pipe()
    r2, w2 = os.pipe()
    pid = os.fork()
    if pid == 0:
        for _ in range(n):
            os.read(r1, 1)
            _busy(work)
            os.write(w2, b'x')
        os._exit(0)
    t = time.perf_counter()
    for _ in range(n):
        os.write(w1, b'x')
        os.read(r2, 1)
        _busy(work)
    dt = (time.perf_counter() - t) / n
    os.waitpid(pid, 0)
    for fd in (r1, w1, r2, w2):
        os.close(fd)
    return dt


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--n', type=int, default=2000)
    ap.add_argument('--work', type=float, nargs='*', default=[0.0, 0.0013],
                    help='busy seconds on each side before answering')
    ap.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--domain', type=int, default=0)
    a = ap.parse_args(argv)
    domain = a.domain or 60 + os.getpid() % 30
    if a.echo:
        _echo(domain, 300, a.work[0])
        return 0
    lines = ['| way | work per side [ms] | round trip [ms] | overhead per round trip [ms] |', '|---|---|---|---|']
    rows = []
    for work in a.work:
        for way, fn in (('ROS 2, one process', lambda: ros_ping(a.n, domain, True, work)),
                        ('ROS 2, two processes', lambda: ros_ping(a.n, domain, False, work)),
                        ('OS pipe, two processes (no ROS)', lambda: pipe_ping(a.n, work))):
            rt = fn()
            rows.append({'way': way, 'work_ms': work * 1e3, 'round_trip_ms': rt * 1e3,
                         'overhead_ms': (rt - 2 * work) * 1e3})
            lines.append(f'| {way} | {work * 1e3:.1f} | {rt * 1e3:.3f} | {(rt - 2 * work) * 1e3:.3f} |')
            print(lines[-1], flush=True)
    from isl_ros.results import write_result
    write_result(os.path.join(HERE, 'results', 'transport'), {'n': a.n, 'qos_depth': QOS_DEPTH}, rows,
                 title='Message round trips (transport floor)',
                 notes=f'QoS: reliable, keep-last {QOS_DEPTH}.  Mean round trip of {a.n} pings per way.',
                 table='\n'.join(lines) + '\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
