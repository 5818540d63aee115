"""Messages as YAML, the way ``ros2 topic echo`` prints them; message types by name.

Our own field walk reproducing ``rosidl_runtime_py.message_to_yaml`` as ros2cli calls it
(rosidl_runtime_py is not installable here); the format is documented in ``msgs_doc/cli.md``.
"""
import array
import importlib
import sys

import numpy
import yaml


class UnknownMessageType(ValueError):
    """A message type name that names no importable message class."""


class _Fields(dict):
    """The fields of one message, in .msg order (emitted as a block mapping)."""


class _YamlDumper(yaml.SafeDumper):
    """SafeDumper whose message mappings carry no flow style of their own.

    ros2cli's representer builds a bare MappingNode for every message, so with
    ``--flow-style`` only sequences become ``[a, b]`` while messages stay block
    mappings; this reproduces that.
    """


def _represent_fields(dumper, data):
    items = [(dumper.represent_data(k), dumper.represent_data(v)) for k, v in data.items()]
    return yaml.nodes.MappingNode('tag:yaml.org,2002:map', items)


_YamlDumper.add_representer(_Fields, _represent_fields)


def is_message(value):
    return hasattr(value, 'get_fields_and_field_types') and hasattr(value, 'SLOT_TYPES')


def _type_name(value_type):
    """Name of an element type as ros2cli prints it in ``--no-arr`` summaries."""
    kind = type(value_type).__name__
    if kind == 'BasicType':
        return value_type.typename
    if kind in ('UnboundedString', 'BoundedString'):
        return 'string'
    if kind in ('UnboundedWString', 'BoundedWString'):
        return 'wstring'
    if kind == 'NamespacedType':
        return '/'.join(list(value_type.namespaces) + [value_type.name])
    if kind == 'NamedType':
        return value_type.name
    return 'unknown'


def _array_summary(value, field_type):
    kind = type(field_type).__name__
    elem = _type_name(getattr(field_type, 'value_type', None))
    if kind == 'Array':
        return f'<array type: {elem}[{field_type.size}]>'
    if kind == 'BoundedSequence':
        return f'<sequence type: {elem}[{field_type.maximum_size}], length: {len(value)}>'
    if kind == 'UnboundedSequence':
        return f'<sequence type: {elem}, length: {len(value)}>'
    return 'unknown'


def _plain(value, field_type=None, truncate_length=None, no_arr=False, no_str=False):
    """Turn one field value into plain Python data (str/int/float/bool/list/_Fields)."""
    if isinstance(value, bytes):                        # byte / octet fields
        text = ''.join(chr(c) for c in value)
        if truncate_length is not None and len(value) > truncate_length:
            text = text[:truncate_length] + '...'
        return text
    if isinstance(value, str):
        if no_str:
            return f'<string length: <{len(value)}>>'
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + '...'
        return value
    if isinstance(value, (list, tuple, array.array, numpy.ndarray)):
        if no_arr and field_type is not None:
            return _array_summary(value, field_type)
        items = list(value)
        cut = truncate_length is not None and len(items) > truncate_length
        if cut:
            items = items[:truncate_length]
        out = [_plain(v, None, truncate_length, no_arr, no_str) for v in items]
        if cut:
            out.append('...')
        return out
    if isinstance(value, dict):
        return {_plain(k): _plain(v, None, truncate_length, no_arr, no_str)
                for k, v in value.items()}
    if isinstance(value, numpy.generic) and not isinstance(value, numpy.bool_):
        return value.item()
    if isinstance(value, (bool, int, float)):
        return value
    if isinstance(value, numpy.bool_):
        return bool(value)
    return message_to_fields(value, truncate_length=truncate_length, no_arr=no_arr,
                             no_str=no_str)


def message_to_fields(msg, *, truncate_length=None, no_arr=False, no_str=False):
    """The message as an ordered mapping field name -> plain value (nested for submessages)."""
    fields = _Fields()
    names = list(msg.get_fields_and_field_types())
    for name, field_type in zip(names, msg.SLOT_TYPES):
        fields[name] = _plain(getattr(msg, name), field_type, truncate_length, no_arr, no_str)
    return fields


def message_to_yaml(msg, *, truncate_length=None, no_arr=False, no_str=False, flow_style=False):
    """YAML text of a message exactly as ``ros2 topic echo`` prints it (without ``---``)."""
    return yaml.dump(
        message_to_fields(msg, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str),
        Dumper=_YamlDumper, allow_unicode=True, width=sys.maxsize,
        default_flow_style=flow_style, sort_keys=False)


def get_message_class(type_name):
    """'sensor_msgs/msg/JointState' (or 'sensor_msgs/JointState') -> the message class."""
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise UnknownMessageType('The passed message type is invalid')
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise UnknownMessageType('The passed message type is invalid') from None
