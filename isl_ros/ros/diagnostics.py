"""Diagnostics every node shares: counted rejection of bad input, and one status message builder."""
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK, WARN, ERROR, STALE = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR, DiagnosticStatus.STALE


class RejectCounter:
    """Counts and logs rejected input per topic, throttled so logs stay readable."""

    def __init__(self, node):
        self._node = node
        self.counts = {}

    def reject(self, topic, reason):
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self._node.get_logger().warning(
            f'rejected message on {topic} (#{self.counts[topic]}): {reason}',
            throttle_duration_sec=2.0)

    @property
    def total(self):
        return sum(self.counts.values())


def status_array(node, name, level, message, values, hardware_id=''):
    """A DiagnosticArray with one status; ``values`` is a dict (values shown with str())."""
    st = DiagnosticStatus(name=name, hardware_id=hardware_id, level=level, message=message)
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray(status=[st])
    arr.header.stamp = node.get_clock().now().to_msg()
    return arr
