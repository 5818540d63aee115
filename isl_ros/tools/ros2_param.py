"""The ``ros2`` shim's parameter verbs: ``param list/get/set/describe`` over rclpy's parameter services.

Every rclpy node offers ``<node>/list_parameters``, ``get_parameters``, ``set_parameters`` and
``describe_parameters`` (``rcl_interfaces/srv``); these verbs call them from a hidden temporary
node (:class:`isl_ros.tools.ros2_graph.GraphNode`) and print what ros2cli (Jazzy) prints:

* ``list [NODE] [--param-type] [--param-prefixes P ...]``: per node ``/name:`` (only without
  NODE), then its parameter names indented by two spaces, sorted;
* ``get NODE NAME [--hide-type]``: ``Double value is: 0.5`` (``Boolean``, ``Integer``,
  ``String``; arrays ``... values are: ...``);
* ``set NODE NAME VALUE [NAME VALUE ...]``: the value read as YAML (``0.5`` a double, ``1`` an
  integer, ``[1.0, 2.0]`` a double array, else a string); ``Set parameter successful``, or
  ``Setting parameter failed: <the node's reason>`` on stderr (exit code 0, as ros2cli);
* ``describe NODE NAME [NAME ...]``: name, type, description and constraints (read only,
  range, additional constraints).

A node that does not appear within ``--spin-time`` (default 3.5 s, there is no daemon):
``Node not found`` on stderr, exit code 1.
"""
import argparse
import sys

from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.parameter import get_parameter_value

from isl_ros.tools.packages import CliError
from isl_ros.tools.ros2_graph import DEFAULT_SPIN_TIME, GraphNode, _hidden

SERVICE_TIMEOUT = 5.0            # seconds: for a parameter service to appear and to answer

TYPE_NAMES = {
    ParameterType.PARAMETER_BOOL: 'boolean', ParameterType.PARAMETER_INTEGER: 'integer',
    ParameterType.PARAMETER_DOUBLE: 'double', ParameterType.PARAMETER_STRING: 'string',
    ParameterType.PARAMETER_BYTE_ARRAY: 'byte array', ParameterType.PARAMETER_BOOL_ARRAY: 'boolean array',
    ParameterType.PARAMETER_INTEGER_ARRAY: 'integer array', ParameterType.PARAMETER_DOUBLE_ARRAY: 'double array',
    ParameterType.PARAMETER_STRING_ARRAY: 'string array', ParameterType.PARAMETER_NOT_SET: 'not set',
}
# ParameterType -> (label, ParameterValue field) as `ros2 param get` prints them
GET_LABELS = {
    ParameterType.PARAMETER_BOOL: ('Boolean value is:', 'bool_value'),
    ParameterType.PARAMETER_INTEGER: ('Integer value is:', 'integer_value'),
    ParameterType.PARAMETER_DOUBLE: ('Double value is:', 'double_value'),
    ParameterType.PARAMETER_STRING: ('String value is:', 'string_value'),
    ParameterType.PARAMETER_BYTE_ARRAY: ('Byte values are:', 'byte_array_value'),
    ParameterType.PARAMETER_BOOL_ARRAY: ('Boolean values are:', 'bool_array_value'),
    ParameterType.PARAMETER_INTEGER_ARRAY: ('Integer values are:', 'integer_array_value'),
    ParameterType.PARAMETER_DOUBLE_ARRAY: ('Double values are:', 'double_array_value'),
    ParameterType.PARAMETER_STRING_ARRAY: ('String values are:', 'string_array_value'),
}


def absolute_node_name(name):
    return name if name.startswith('/') else '/' + name


def _node_names(g, include_hidden):
    own = g.node.get_fully_qualified_name()
    out = set()
    for name, ns in g.node.get_node_names_and_namespaces():
        full = ns.rstrip('/') + '/' + name
        if full != own and (include_hidden or not _hidden(full)):
            out.add(full)
    return out


def _find_node(g, node_name, args):
    """Spin until ``node_name`` is in the graph (at most ``--spin-time``); CliError 'Node not found'."""
    if not g.wait_until(lambda: node_name in _node_names(g, True), args.spin_time):
        raise CliError('Node not found')


def call(g, srv_type, node_name, service, request, timeout=SERVICE_TIMEOUT):
    """One call of ``<node_name>/<service>``; the response, or CliError."""
    client = g.node.create_client(srv_type, f'{node_name}/{service}')
    try:
        if not g.wait_until(client.service_is_ready, timeout):
            raise CliError('Wait for service timed out')
        future = client.call_async(request)
        if not g.wait_until(future.done, timeout) or future.result() is None:
            raise CliError(f"Exception while calling service of node '{node_name}': "
                           f'{future.exception() if future.done() else "no answer"}')
        return future.result()
    finally:
        g.node.destroy_client(client)


def _parser(prog, description, node_nargs=None):
    p = argparse.ArgumentParser(prog=prog, description=description)
    p.add_argument('node_name', nargs=node_nargs, help='Name of the ROS node')
    p.add_argument('--include-hidden-nodes', action='store_true', help='Consider hidden nodes as well')
    p.add_argument('--spin-time', type=float, default=DEFAULT_SPIN_TIME,
                   help='Spin time in seconds to wait for discovery (default: %(default)s)')
    p.add_argument('-s', '--use-sim-time', action='store_true', help='Enable ROS simulation time')
    p.add_argument('--no-daemon', action='store_true', help='ignored (the shim has no daemon)')
    return p


def param_list(argv):
    parser = _parser('ros2 param list', 'Output a list of available parameters', '?')
    parser.add_argument('--param-prefixes', nargs='+', default=[], help='Only list parameters with the provided prefixes')
    parser.add_argument('--param-type', action='store_true', help='Print parameter types with parameter names')
    args = parser.parse_args(argv)
    with GraphNode(args.use_sim_time) as g:
        if args.node_name:
            nodes = [absolute_node_name(args.node_name)]
            _find_node(g, nodes[0], args)
        else:
            g.discover(args.spin_time)
            services = {name for name, _ in g.node.get_service_names_and_types()}
            nodes = sorted(n for n in _node_names(g, args.include_hidden_nodes)
                           if f'{n}/list_parameters' in services)
        for node in nodes:
            names = sorted(call(g, ListParameters, node, 'list_parameters',
                                ListParameters.Request(prefixes=list(args.param_prefixes))).result.names)
            types = {}
            if args.param_type and names:
                reply = call(g, DescribeParameters, node, 'describe_parameters', DescribeParameters.Request(names=names))
                types = {d.name: TYPE_NAMES.get(d.type, 'not set') for d in reply.descriptors}
            if not args.node_name:
                print(f'{node}:')
            for name in names:
                print(f'  {name} (type: {types[name]})' if args.param_type else f'  {name}')
    return 0


def param_get(argv):
    parser = _parser('ros2 param get', 'Get parameter')
    parser.add_argument('parameter_name', help='Name of the parameter')
    parser.add_argument('--hide-type', action='store_true', help='Hide the type information')
    args = parser.parse_args(argv)
    node = absolute_node_name(args.node_name)
    with GraphNode(args.use_sim_time) as g:
        _find_node(g, node, args)
        reply = call(g, GetParameters, node, 'get_parameters', GetParameters.Request(names=[args.parameter_name]))
    if not reply.values:
        raise CliError('Parameter not set')
    value = reply.values[0]
    if value.type == ParameterType.PARAMETER_NOT_SET:
        print('Parameter not set.')
        return 0
    if value.type not in GET_LABELS:
        raise CliError(f"Unknown parameter type '{value.type}'")
    label, field = GET_LABELS[value.type]
    v = getattr(value, field)
    print(v if args.hide_type else f'{label} {v}')
    return 0


def param_set(argv):
    parser = _parser('ros2 param set', 'Set parameter')
    parser.add_argument('params_and_values', nargs='+', metavar='name value',
                        help='Parameter name and value pair(s): name value [name value ...]')
    args = parser.parse_args(argv)
    pairs = args.params_and_values
    if len(pairs) % 2:
        raise CliError('Parameters must be provided as name/value pairs: name value [name value ...]. '
                       f'Got {len(pairs)} argument(s).')
    pairs = list(zip(pairs[::2], pairs[1::2]))
    node = absolute_node_name(args.node_name)
    params = [ParameterMsg(name=name, value=get_parameter_value(text)) for name, text in pairs]
    with GraphNode(args.use_sim_time) as g:
        _find_node(g, node, args)
        reply = call(g, SetParameters, node, 'set_parameters', SetParameters.Request(parameters=params))
    for (name, _), result in zip(pairs, reply.results):
        msg = 'Set parameter successful' if result.successful else 'Setting parameter failed'
        if result.reason:
            msg += ': ' + result.reason
        if len(pairs) > 1:
            msg = f'{name}: {msg}'
        print(msg, file=sys.stdout if result.successful else sys.stderr)
    return 0


def param_describe(argv):
    parser = _parser('ros2 param describe', 'Show descriptive information about declared parameters')
    parser.add_argument('parameter_names', nargs='+', help='Names of the parameters')
    args = parser.parse_args(argv)
    node = absolute_node_name(args.node_name)
    with GraphNode(args.use_sim_time) as g:
        _find_node(g, node, args)
        reply = call(g, DescribeParameters, node, 'describe_parameters',
                     DescribeParameters.Request(names=list(args.parameter_names)))
    for d in reply.descriptors:
        print('Parameter name:', d.name)
        print('  Type:', TYPE_NAMES.get(d.type, 'not set'))
        if d.description:
            print('  Description:', d.description)
        print('  Constraints:')
        if d.read_only:
            print('    Read only: true')
        ranges = list(d.floating_point_range) + list(d.integer_range)
        if ranges:
            print('    Min value:', ranges[0].from_value)
            print('    Max value:', ranges[0].to_value)
            if ranges[0].step:
                print('    Step:', ranges[0].step)
        if d.additional_constraints:
            print('    Additional constraints:', d.additional_constraints)
    return 0


PARAM_VERBS = {'list': param_list, 'get': param_get, 'set': param_set, 'describe': param_describe}
