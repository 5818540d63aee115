"""recorder node: every topic of the graph into a rosbag2 with MCAP storage, as ``ros2 bag record -a`` does.

Topics and their types are discovered from the graph (every
``discovery_period`` s); each is subscribed with ``raw=True``, so the bytes
written are the CDR bytes the publisher sent (nothing is decoded or
re-encoded).  The subscription adapts to the publishers' QoS as rosbag2 does:
TRANSIENT_LOCAL if every publisher offers it (so a latched value published
before the recorder started is still recorded), BEST_EFFORT if any publisher
is best effort.  A topic is added to the bag with its first message, with the
QoS profiles its publishers offered at that moment (``offered_qos_profiles``).
Stamps are the receive time on the node's clock (system time; sim time with
``use_sim_time:=true``), as rosbag2 records them.

The learning topics of the isl_ros contract (``wire``) are subscribed at start
with their contract QoS, so nothing published on them is lost while discovery
runs.  The bag is complete (MCAP summary, ``metadata.yaml``) once the node is
shut down or :meth:`RecorderNode.close` is called.  Files: ``msgs_doc/data.md``.
"""
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from isl_ros import wire
from isl_ros.bag import STORAGES, BagError, BagWriter, message_class, qos
from isl_ros.ros.params import Param, ParameterError, declare_params
from isl_ros.ros.runtime import run_node

PARAMS = (
    Param('out', '', 'Bag directory to create (must not exist yet)', check=bool, message='must be given'),
    Param('topics', [''], 'Topics to record (relative names resolve in the node namespace); [] = every topic',
          kind='strs'),
    Param('exclude', [''], 'Topics never recorded', kind='strs'),
    Param('storage', 'mcap', 'rosbag2 storage plugin', choices=STORAGES),
    Param('discovery_period', 0.5, 'Seconds between looks at the graph for new topics', range=(0.01, 60.0)),
    Param('learning_topics', True, 'Subscribe the isl_ros learning topics at start, with their contract QoS '
          '(nothing lost to discovery)'),
)

# (type, QoS) of the contract topics subscribed before discovery sees them (msgs_doc/learning.md)
CONTRACT = {
    wire.SAMPLES: ('std_msgs/msg/Float64MultiArray', wire.RELIABLE),
    wire.SST: ('std_msgs/msg/Float64MultiArray', wire.LATCHED),
    wire.PRIMARY_RELATIONS: ('std_msgs/msg/Float64MultiArray', wire.LATCHED),
}
DEPTH = 1000


def adapted_qos(profiles):
    """The subscription QoS that matches every publisher (rosbag2's adaptation)."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = bool(profiles) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(depth=DEPTH, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def bag_qos(p):
    """An rclpy QoSProfile as the rosbags ``Qos`` written into offered_qos_profiles."""
    return qos(p.history, p.depth, p.reliability, p.durability, p.liveliness, p.deadline.nanoseconds,
               p.lifespan.nanoseconds, p.liveliness_lease_duration.nanoseconds, p.avoid_ros_namespace_conventions)


class RecorderNode(Node):
    """Records every (or the named) topic(s) into a rosbag2; see the module docstring."""

    def __init__(self, **kwargs):
        kwargs.setdefault('node_name', 'recorder')
        super().__init__(**kwargs)
        try:
            self.cfg = cfg = declare_params(self, PARAMS)
            self.writer = BagWriter(cfg.out, cfg.storage, custom_data={'recorded_by': 'isl_ros recorder'})
        except BagError as exc:
            self.destroy_node()
            raise ParameterError(f"parameter 'out': {exc}") from None
        except ParameterError:
            self.destroy_node()
            raise
        self.wanted = {self.resolve_topic_name(t) for t in cfg.topics}
        self.excluded = {self.resolve_topic_name(t) for t in cfg.exclude}
        self.types = {}            # topic -> msgtype subscribed
        self.skipped = {}          # topic -> why it is not recorded
        self._subs = []
        if cfg.learning_topics:
            for topic, (msgtype, profile) in CONTRACT.items():
                self._subscribe(self.resolve_topic_name(topic), msgtype, profile)
        self.create_timer(cfg.discovery_period, self.discover)
        self.get_logger().info(f"recording {'every topic' if not self.wanted else sorted(self.wanted)} "
                               f'into {cfg.out} ({cfg.storage})')

    @property
    def counts(self):
        """topic -> messages written so far."""
        return dict(self.writer.counts)

    def _allowed(self, topic):
        return topic not in self.excluded and (not self.wanted or topic in self.wanted)

    def _subscribe(self, topic, msgtype, profile):
        if topic in self.types or topic in self.skipped or not self._allowed(topic):
            return
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError) as exc:
            self.skipped[topic] = f'type {msgtype} not importable ({exc})'
            self.get_logger().warning(f'not recording {topic}: {self.skipped[topic]}')
            return
        self.types[topic] = msgtype
        self._subs.append(self.create_subscription(cls, topic, lambda raw, t=topic: self._on_message(t, raw),
                                                   profile, raw=True))
        self.get_logger().info(f'recording {topic} [{msgtype}]')

    def discover(self):
        """Subscribe every new topic that has a publisher (its QoS is needed to match it)."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.types or topic in self.skipped or not self._allowed(topic):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            if len(types) > 1:
                self.get_logger().warning(f'{topic} has several types {types}; recording {infos[0].topic_type}')
            self._subscribe(topic, infos[0].topic_type, adapted_qos([i.qos_profile for i in infos]))

    def _on_message(self, topic, raw):
        if self.writer.closed:
            return
        stamp = self.get_clock().now().nanoseconds
        if not self.writer.has_topic(topic):
            offered = [bag_qos(i.qos_profile) for i in self.get_publishers_info_by_topic(topic)]
            try:
                self.writer.add_topic(topic, self.types[topic], offered)
            except BagError as exc:
                self.skipped[topic] = str(exc)
                self.get_logger().error(f'not recording {topic}: {exc}')
                self.types.pop(topic, None)
                return
        self.writer.write(topic, stamp, raw)

    def close(self):
        """Finish the bag (MCAP summary + metadata.yaml); later messages are ignored."""
        if not self.writer.closed:
            self.writer.close()
            total = sum(self.writer.counts.values())
            self.get_logger().info(f'bag {self.cfg.out} closed: {total} messages on {len(self.writer.counts)} topics')
        return self.counts

    def before_teardown(self):
        self.close()

    def destroy_node(self):
        if hasattr(self, 'writer'):
            self.close()
        return super().destroy_node()


NODE_CLASS = RecorderNode


def main(args=None):
    return run_node(RecorderNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
