"""replay node: a recorded bag's learning inputs into the live learner, in order, nothing lost.

Reads a rosbag2 (MCAP or sqlite3, e.g. written by ``learn --record``) and
publishes its messages as recorded -- the serialized bytes, never decoded and
re-encoded, so sample rows keep whatever schema they were recorded with -- on
the learning topics (``isl/samples``, ``isl/sst``, ``isl/primary_relations``;
``topics`` names others, ``all`` takes every topic).  A topic whose recorded
publishers all offered TRANSIENT_LOCAL is published latched.

Before the first message the node waits until the node named ``wait_for``
(the learner) subscribes every replayed learning topic and its publishers are
matched, so nothing is lost to discovery.  Pacing: ``rate`` > 0 keeps the
recorded gaps divided by ``rate`` (1 = as recorded, like ``ros2 bag play``);
``rate`` 0 goes as fast as the learner takes the samples: at most ``window``
sample messages beyond what its ``/diagnostics`` status reports as received
(``samples_received``), and a short pause where the topic changes, so a
relation or SST message is handled before the samples after it.  If the
learner takes no sample for ``stall_timeout`` s the node stops with an error
(``state`` 'error') instead of losing samples.  Contract: ``msgs_doc/data.md``.
"""
import time
from collections import deque

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from isl_ros import bag, wire
from isl_ros.ros.diagnostics import RejectCounter
from isl_ros.ros.graph import subscribed_by
from isl_ros.ros.params import Param, ParameterError, declare_params
from isl_ros.ros.runtime import run_node

LEARNING_TOPICS = (wire.PRIMARY_RELATIONS, wire.SST, wire.SAMPLES)

PARAMS = (
    Param('bag', '', 'rosbag2 directory to replay', check=bool, message='must be given'),
    Param('topics', [''], 'Recorded topics to replay; [] = the learning topics '
          f"({', '.join(LEARNING_TOPICS)})", kind='strs'),
    Param('all', False, 'Replay every recorded topic'),
    Param('rate', 0.0, 'Recorded gaps divided by this; 0 = as fast as the learner takes the samples', range=(0.0, None)),
    Param('wait_for', 'learner', "Node that must subscribe the learning topics first; '' = any subscriber"),
    Param('wait_timeout', 30.0, 'Seconds to wait for it; 0 = forever', range=(0.0, None)),
    Param('window', 800, 'rate 0: sample messages in flight beyond what the learner reports received',
          range=(1, 900)),
    Param('switch_pause', 0.2, 'rate 0: seconds of pause where the topic changes', range=(0.0, 10.0)),
    Param('stall_timeout', 10.0, 'rate 0: give up if the learner takes no sample for this long (s)', range=(0.1, None)),
    Param('learner_status', 'isl_ros/learner', 'Name of the learner status in /diagnostics (rate 0)'),
)


def publisher_qos(profiles):
    """Replay QoS from the recorded offered profiles: latched, best effort or reliable."""
    if bag.is_latched(profiles):
        return wire.LATCHED
    if bag.is_best_effort(profiles):
        return QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT)
    return wire.RELIABLE


class ReplayNode(Node):
    """Publishes a bag's messages in recorded order; ``state``: waiting, playing, done or error."""

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'replay')
        super().__init__(**kwargs)
        try:
            self.cfg = cfg = declare_params(self, PARAMS)
            self.reader = bag.open_reader(cfg.bag)
        except bag.BagError as exc:
            self.destroy_node()
            raise ParameterError(f"parameter 'bag': {exc}") from None
        except ParameterError:
            self.destroy_node()
            raise
        recorded = {c.topic: c.msgtype for c in self.reader.connections}
        self.samples_topic = self.resolve_topic_name(wire.SAMPLES)
        learning = [self.resolve_topic_name(t) for t in LEARNING_TOPICS]
        wanted = list(recorded) if cfg.all else [self.resolve_topic_name(t) for t in cfg.topics] or learning
        self.topics = [t for t in wanted if t in recorded]
        if not self.topics:
            self.destroy_node()
            raise ParameterError(f"parameter 'bag': {cfg.bag} holds none of the topics {wanted} "
                                 f'(it has {sorted(recorded)})')
        self.pubs = {t: self.create_publisher(bag.message_class(recorded[t]), t,
                                              publisher_qos(bag.offered_qos(self.reader, t))) for t in self.topics}
        self.wait_topics = [t for t in self.topics if t in learning]
        self.published = {t: 0 for t in self.topics}
        self.state, self.error = 'waiting', ''
        self.rejects = RejectCounter(self)
        self.learner_received = None
        self._in_flight = deque()      # cumulative sample rows after each sample message not yet confirmed
        self._rows = 0
        self._it = bag.messages(self.reader, set(self.topics))
        self._next = next(self._it, None)
        self._last_topic = None
        self._pause_until = 0.0
        self._t_end = None
        self._t_start = time.monotonic()
        self._progress_t = time.monotonic()
        self.create_subscription(DiagnosticArray, wire.DIAGNOSTICS, self._on_diagnostics, 50)
        self.create_timer(0.005, self._tick)
        self.get_logger().info(f'replaying {self.topics} from {cfg.bag} (rate {cfg.rate:g})')

    # ------------------------------------------------------------ waiting
    def _matched(self):
        who = self.cfg.wait_for
        for t in self.wait_topics:
            if self.pubs[t].get_subscription_count() == 0 or (who and not subscribed_by(self, t, who)):
                return False
        return True

    def _on_diagnostics(self, msg):
        for st in msg.status:
            if st.name == self.cfg.learner_status:
                kv = {k.key: k.value for k in st.values}
                text = kv.get('samples_received', '')
                if not (text.isascii() and text.isdigit() and len(text) <= 16):   # a count, < 2^53
                    self.rejects.reject(f'{wire.DIAGNOSTICS}.samples_received',
                                        f'{st.name}: samples_received {text[:40]!r} is not a count')
                    continue
                got = int(text)
                if got > (self.learner_received if self.learner_received is not None else -1):
                    self.learner_received, self._progress_t = got, time.monotonic()

    # ------------------------------------------------------------ playing
    def _tick(self):
        if self.state == 'waiting':
            if self._matched():
                self.state = 'playing'
                self._t0, self._s0 = time.monotonic(), None
                self._base = self.learner_received or 0      # samples the learner had before the replay
                self._progress_t = time.monotonic()
            elif self.cfg.wait_timeout and time.monotonic() - self._t_start > self.cfg.wait_timeout:
                self._fail(f"no subscriber '{self.cfg.wait_for}' on {self.wait_topics} within "
                           f'{self.cfg.wait_timeout:g} s')
            return
        if self.state != 'playing':
            return
        deadline = time.monotonic() + 0.02
        while self._next is not None and time.monotonic() < deadline:
            topic, _, stamp, raw = self._next
            if not self._may_send(topic, stamp):
                return
            self._send(topic, raw)
            self._next = next(self._it, None)
        if self._next is None:
            self._finish()

    def _finish(self):
        """Done once every subscriber acknowledged every message (or after 5 s: retransmission goes on)."""
        if self._t_end is None:
            self._t_end = time.monotonic()
        acked = all(p.wait_for_all_acked(Duration(seconds=0)) for p in self.pubs.values())
        if acked or time.monotonic() - self._t_end > 5.0:
            self.state = 'done'
            self.get_logger().info(f'replay done: {self.published}' + ('' if acked else ' (not all acknowledged yet)'))

    def _may_send(self, topic, stamp):
        if self._s0 is None:
            self._s0 = stamp
        if self.cfg.rate > 0:
            return time.monotonic() - self._t0 >= (stamp - self._s0) * 1e-9 / self.cfg.rate
        if self._last_topic is not None and topic != self._last_topic:
            # the message before (e.g. relations) is handled before the next topic starts
            self._pause_until, self._last_topic = time.monotonic() + self.cfg.switch_pause, topic
        if time.monotonic() < self._pause_until:
            return False
        if topic != self.samples_topic:
            return True
        received = (self.learner_received or 0) - self._base
        while self._in_flight and self._in_flight[0] <= received:
            self._in_flight.popleft()
        if len(self._in_flight) < self.cfg.window:
            return True
        if time.monotonic() - self._progress_t > self.cfg.stall_timeout:
            self._fail(f'the learner took no sample for {self.cfg.stall_timeout:g} s (received {received} of '
                       f'{self._rows} rows sent): are the samples rejected? see its /diagnostics')
        return False

    def _send(self, topic, raw):
        self.pubs[topic].publish(raw)
        self.published[topic] += 1
        self._last_topic = topic
        if topic == self.samples_topic:
            dims = bag.typestore().deserialize_cdr(raw, 'std_msgs/msg/Float64MultiArray').layout.dim
            self._rows += int(dims[0].size) if len(dims) else 0
            self._in_flight.append(self._rows)

    def _fail(self, why):
        self.state, self.error = 'error', why
        self.get_logger().error(why)

    def destroy_node(self):
        if getattr(self, 'reader', None) is not None:
            self.reader.close()
            self.reader = None
        return super().destroy_node()


NODE_CLASS = ReplayNode


def main(args=None):
    return run_node(ReplayNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
