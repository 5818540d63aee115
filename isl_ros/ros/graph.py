"""What the ROS graph shows: who publishes or subscribes a topic (discovery takes seconds across processes)."""


def _resolve(node, topic):
    return node.resolve_topic_name(topic)


def subscribed_by(node, topic, node_name):
    """True once a node named ``node_name`` subscribes ``topic`` (resolved in ``node``'s namespace);
    a name starting with ``/`` is a fully qualified one (``/arm2/babbler``: that namespace only).

    A VOLATILE message sent before the reader is matched is lost, so requesters wait for this.
    """
    return any(_is(i, node_name) for i in node.get_subscriptions_info_by_topic(_resolve(node, topic)))


def _is(info, node_name):
    if not node_name.startswith('/'):
        return info.node_name == node_name
    return f"{info.node_namespace.rstrip('/')}/{info.node_name}" == node_name


def published_by(node, topic, node_name):
    """True once a node named ``node_name`` publishes ``topic`` (resolved in ``node``'s namespace)."""
    return any(i.node_name == node_name for i in node.get_publishers_info_by_topic(_resolve(node, topic)))
