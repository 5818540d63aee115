"""What the ROS graph shows: who publishes or subscribes a topic (discovery takes seconds across processes)."""


def _resolve(node, topic):
    return node.resolve_topic_name(topic)


def _is(info, node_name):
    """``info`` (an endpoint) belongs to ``node_name``: a plain name, or fully qualified (``/arm2/babbler``,
    for nodes of one name in several namespaces)."""
    if node_name.startswith('/'):
        ns = info.node_namespace.rstrip('/')
        return f'{ns}/{info.node_name}' == node_name
    return info.node_name == node_name


def subscribed_by(node, topic, node_name):
    """True once a node named ``node_name`` (plain or fully qualified) subscribes ``topic`` (resolved in
    ``node``'s namespace).

    A VOLATILE message sent before the reader is matched is lost, so requesters wait for this.
    """
    return any(_is(i, node_name) for i in node.get_subscriptions_info_by_topic(_resolve(node, topic)))


def published_by(node, topic, node_name):
    """True once a node named ``node_name`` publishes ``topic`` (resolved in ``node``'s namespace)."""
    return any(_is(i, node_name) for i in node.get_publishers_info_by_topic(_resolve(node, topic)))
