"""Shared fixtures.

``ros_graph``: each test gets its own rclpy Context on its own DDS domain id
(derived from the process id and a counter, so parallel runs on one machine do
not hear each other), with discovery limited to localhost, and one
EventsExecutor on which any number of nodes can be composed.
"""
import itertools
import os
import time

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

_counter = itertools.count()


def _domain_range():
    """ISL_TEST_DOMAINS='LO-HI' confines the tests' domain ids (several checkouts testing at once)."""
    lo, _, hi = os.environ.get('ISL_TEST_DOMAINS', '1-100').partition('-')
    return int(lo), int(hi)


def fresh_domain_id():
    """A domain id in ISL_TEST_DOMAINS (default 1..100) unlikely to be used by another concurrent run."""
    lo, hi = _domain_range()
    return lo + (os.getpid() * 7 + next(_counter) * 13) % (hi - lo + 1)


class RosGraph:
    """Nodes on one executor in one private Context."""

    def __init__(self, domain_id):
        import rclpy
        from rclpy.experimental import EventsExecutor
        self.domain_id = domain_id
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.executor = EventsExecutor(context=self.context)
        self.nodes = []

    def add(self, node_cls, name=None, parameters=None, **kwargs):
        """Create ``node_cls(context=..., parameter_overrides=...)`` and add it to the executor."""
        from rclpy.parameter import Parameter
        overrides = [Parameter(k, value=v) for k, v in (parameters or {}).items()]
        if name is not None:
            kwargs['node_name'] = name
        node = node_cls(context=self.context, parameter_overrides=overrides, **kwargs)
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def node(self, name='test_client'):
        """A plain rclpy Node for a test to publish and subscribe with."""
        import rclpy
        node = rclpy.create_node(name, context=self.context)
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_until(self, predicate, timeout=10.0):
        """Spin until ``predicate()`` is true; return whether it became true."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return bool(predicate())

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self):
        import rclpy
        for n in self.nodes:
            try:
                self.executor.remove_node(n)
                n.destroy_node()
            except Exception:  # pragma: no cover - teardown best effort
                pass
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros_graph():
    graph = RosGraph(fresh_domain_id())
    try:
        yield graph
    finally:
        graph.close()
