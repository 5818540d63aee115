"""Parameter tables: descriptors with ranges and choices, typed values, errors that name the parameter."""
import numpy as np
import pytest

from isl_ros.ros.params import Param, ParameterError, declare_params, per_joint

TABLE = (
    Param('rate', 50.0, 'publish rate [Hz]', range=(1e-3, None)),
    Param('mode', 'hold', 'control law', choices=('hold', 'compensate')),
    Param('kp', [5.0], 'stiffness [Nm/rad]', per_joint=True, range=(0, None)),
    Param('joints', [''], 'joint names', kind='strs'),
    Param('limits', [], 'torque limits [Nm]', kind='floats', check=lambda v: np.all(v > 0), message='must be > 0'),
    Param('enabled', True, 'on at start'),
    Param('count', 0, 'a count', range=(0, 10)),
)


def _node(ros_graph, **overrides):
    import rclpy
    from rclpy.parameter import Parameter
    return rclpy.create_node('params_test', context=ros_graph.context,
                             parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def test_defaults_types_and_int_for_float(ros_graph):
    node = _node(ros_graph, rate=5, kp=3.0)
    cfg = declare_params(node, TABLE)
    assert cfg.rate == 5.0 and isinstance(cfg.rate, float)
    assert cfg.mode == 'hold' and cfg.joints == [] and cfg.limits.size == 0
    assert per_joint(cfg.kp, 3, 'kp').tolist() == [3.0, 3.0, 3.0]
    d = {x.name: x for x in node.describe_parameters(['rate', 'mode', 'kp'])}
    assert d['rate'].floating_point_range[0].from_value == pytest.approx(1e-3)
    assert 'one of: hold, compensate' in d['mode'].additional_constraints
    assert 'one per joint' in d['kp'].additional_constraints
    node.destroy_node()


@pytest.mark.parametrize('override', [dict(rate=-1.0), dict(mode='x'), dict(count=11), dict(kp=[1.0, float('nan')]),
                                      dict(enabled=1), dict(limits=[1.0, -2.0]), dict(rate='fast')])
def test_a_bad_value_names_its_parameter(ros_graph, override):
    node = _node(ros_graph, **override)
    name = next(iter(override))
    with pytest.raises(ParameterError, match=f"parameter '{name}'"):
        declare_params(node, TABLE)
    node.destroy_node()


def test_per_joint_sizes():
    assert per_joint([1.0, 2.0], 2).tolist() == [1.0, 2.0]
    with pytest.raises(ParameterError, match="'kd': needs 1 or 3 values"):
        per_joint([1.0, 2.0], 3, 'kd')
