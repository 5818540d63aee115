"""What ``learn --record`` and ``learn --view`` add to a run: one small object the tool drives.

``learn`` calls, in this order::

    add_arguments(ap)                                  # --record, --view, --view-port
    data = RunData(args)                               # before the graph starts
    params['babbler']['sample_subscribers'] += data.sample_subscribers
    data.start(context, executor, monitor_node)        # recorder on the executor, Foxglove server
    ...  data.curve_point(samples, train_m, test_m, torque_nm, wall_s)   # each learning-curve point
    ...  data.targets(tau_hat_of_the_targets)                            # with it (optional)
    info = data.stop(executor)                         # before the nodes are destroyed -> run_info['data']

With neither option every call does nothing.
"""
import os


def add_arguments(ap):
    ap.add_argument('--record', action='store_true',
                    help='record every topic of the run into OUT/bag (rosbag2, MCAP; ros2 bag info/play read it)')
    ap.add_argument('--view', action='store_true',
                    help='live view: a Foxglove WebSocket server on localhost (open it in the Foxglove app)')
    ap.add_argument('--view-port', type=int, default=8765, help='port of the --view server (default 8765; 0 = any)')


class RunData:
    """Recording and live view of one ``learn`` run (see the module docstring)."""

    def __init__(self, args):
        self.record = bool(getattr(args, 'record', False))
        self.show = bool(getattr(args, 'view', False))
        self.bag_dir = os.path.join(args.out, 'bag')
        self.port = int(getattr(args, 'view_port', 8765))
        self.quiet = bool(getattr(args, 'quiet', False))
        self.recorder = self.view = None

    @property
    def sample_subscribers(self):
        """Nodes the babbler must see subscribed to the samples before it starts (nothing lost)."""
        return ['recorder'] if self.record else []

    def start(self, context, executor, node):
        if self.record:
            from isl_ros.tools.record import start_recording
            self.recorder = start_recording(context, executor, self.bag_dir)
            if self.quiet:          # --quiet: the recorder's warnings and errors only
                from rclpy.logging import LoggingSeverity
                self.recorder.get_logger().set_level(LoggingSeverity.WARN)
        if self.show:
            from isl_ros.view import start_view
            try:
                self.view = start_view(node, port=self.port)  # its address is printed even with --quiet
            except ValueError as exc:
                raise SystemExit(f'--view: {exc}') from None

    def curve_point(self, samples, train_m, test_m, torque_nm, wall_s=None):
        if self.view is not None:
            self.view.curve_point(samples, train_m, test_m, torque_nm, wall_s)

    def targets(self, torques):
        if self.view is not None:
            self.view.targets(torques)

    def stop(self, executor):
        """Finish the bag and stop the server; what was recorded (for metrics.json)."""
        info = {}
        if self.recorder is not None:
            from isl_ros.tools.record import stop_recording
            counts = stop_recording(self.recorder, executor)
            info['bag'] = {'path': os.path.abspath(self.bag_dir), 'messages': int(sum(counts.values())),
                           'topics': counts}
            self.recorder = None
        if self.view is not None:
            info['view'] = {'url': self.view.url, 'logged': dict(self.view.logged)}
            self.view.close()
            self.view = None
        return info
