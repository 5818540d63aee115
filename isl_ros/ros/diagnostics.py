"""Diagnostics every node shares: counted rejection of bad input, and one status message builder."""
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK, WARN, ERROR, STALE = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR, DiagnosticStatus.STALE


class RejectCounter:
    """Counts and logs rejected input per topic (``topic`` may carry a reason: ``joint_states.sizes``).

    Every rejection is counted (:attr:`counts`, :attr:`last` keeps the latest reason per topic) and
    accounted for in the log: the first one of a topic is logged at once, later ones at most every
    ``period`` seconds per topic, each line with the running count and how many it stands for, so a
    burst of bad messages on one topic neither floods the log nor hides the rejections on another.
    """

    def __init__(self, node, period=2.0):
        self._node = node
        self.period = float(period)
        self.counts = {}
        self.last = {}
        self.logged = 0                # rejections accounted for by a log line
        self._last_log = {}            # topic -> (monotonic time, count at that line)

    def reject(self, topic, reason):
        k = self.counts[topic] = self.counts.get(topic, 0) + 1
        self.last[topic] = str(reason)
        now = time.monotonic()
        t, at = self._last_log.get(topic, (None, 0))
        if t is None or now - t >= self.period:
            since = k - at
            more = f' ({since} since the last line on this topic)' if since > 1 else ''
            self._node.get_logger().warning(f'rejected message on {topic} (#{k}){more}: {reason}')
            self._last_log[topic] = (now, k)
            self.logged += since

    @property
    def total(self):
        return sum(self.counts.values())

    def values(self):
        """Diagnostics values: ``rejected`` (total) and ``rejected.<topic>`` per topic."""
        out = {'rejected': self.total}
        out.update({f'rejected.{k}': v for k, v in sorted(self.counts.items())})
        return out


def status_array(node, name, level, message, values, hardware_id=''):
    """A DiagnosticArray with one status; ``values`` is a dict (values shown with str())."""
    st = DiagnosticStatus(name=name, hardware_id=hardware_id, level=level, message=message)
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray(status=[st])
    arr.header.stamp = node.get_clock().now().to_msg()
    return arr
