"""The ros_graph fixture isolates tests: own context, own domain id."""
from std_msgs.msg import Float64MultiArray


def test_two_graphs_do_not_hear_each_other(ros_graph):
    from conftest import RosGraph, fresh_domain_id
    other = RosGraph(fresh_domain_id())
    try:
        assert other.domain_id != ros_graph.domain_id
        got_here, got_there = [], []
        a = ros_graph.node('a')
        a.create_subscription(Float64MultiArray, '/x', got_here.append, 10)
        pub_a = a.create_publisher(Float64MultiArray, '/x', 10)
        b = other.node('b')
        b.create_subscription(Float64MultiArray, '/x', got_there.append, 10)
        ros_graph.spin_until(lambda: pub_a.get_subscription_count() >= 1, 5)
        for _ in range(20):
            pub_a.publish(Float64MultiArray(data=[1.0]))
            ros_graph.spin_for(0.02)
            other.spin_for(0.02)
        assert got_here, 'publisher in the same context must be heard'
        assert not got_there, 'a graph on another domain must not hear it'
    finally:
        other.close()
