"""Parameter tables: values checked at start with one-line errors, typos refused."""
import math

import pytest
import rclpy
from agro_common.param_spec import Param, ParamError, markdown_table, validate
from agro_common.ros_params import declare_params, refuse_undeclared
from rclpy.context import Context
from rclpy.node import Node

SPECS = {
    'gain_nm_rad': Param(75.0, 'a gain', 'N m/rad', 0.0, 1e4),
    'count': Param(3, 'a count', low=1, high=10),
    'names': Param(['a', 'b'], 'names', length=2, nonempty=True),
    'law': Param('pd', 'the law', choices=('pd', 'min-time')),
    'scales': Param([1.0, 2.0], 'scales', low=-10.0, high=10.0, length=2),
    'flag': Param(False, 'a flag'),
    'required_kg': Param(None, 'a mass', 'kg', 0.1, 100.0, type='float'),
}


@pytest.mark.parametrize('name,value,words', [
    ('gain_nm_rad', math.nan, 'finite'),
    ('gain_nm_rad', 1e300, 'must be in [0, 10000] N m/rad'),
    ('count', 2.5, 'integer'),
    ('names', ['a', ''], 'empty'),
    ('names', ['a'], 'needs 2'),
    ('law', 'magic', 'one of pd, min-time'),
    ('scales', [1.0, math.inf], 'scales[1]'),
    ('flag', 1, 'true or false'),
])
def test_bad_values_give_one_line_naming_the_parameter(name, value, words):
    with pytest.raises(ParamError) as err:
        validate(SPECS, {'required_kg': 1.0, name: value})
    text = str(err.value)
    assert name.split('[')[0] in text and words in text and '\n' not in text


def test_required_and_unknown():
    with pytest.raises(ParamError, match='required_kg is not set'):
        validate(SPECS, {})
    with pytest.raises(ParamError, match='unknown parameter gian'):
        validate(SPECS, {'required_kg': 1.0, 'gian': 1.0})
    assert validate(SPECS, {'required_kg': 2})['required_kg'] == 2.0


def test_a_bad_default_is_a_programming_error():
    with pytest.raises(ParamError):
        Param(-1.0, 'negative', low=0.0)


def test_markdown_table_lists_every_parameter_with_its_range():
    table = markdown_table(SPECS)
    assert '| `gain_nm_rad` | float | 75 | [0, 10000] N m/rad | a gain |' in table
    assert '(required)' in table and len(table.splitlines()) == 2 + len(SPECS)


def _node(args):
    ctx = Context()
    rclpy.init(context=ctx, args=['--ros-args', *args])
    return ctx, Node('spec_test', context=ctx)


def test_declared_on_a_node_through_rcl_overrides():
    ctx, node = _node(['-p', 'gain_nm_rad:=80', '-p', 'scales:=[1, 3]',
                       '-p', 'required_kg:=2.5'])
    try:
        values = declare_params(node, SPECS)
        assert values['gain_nm_rad'] == 80.0 and values['scales'] == [1.0, 3.0]
        assert node.get_parameter('gain_nm_rad').value == 80.0
        desc = node.describe_parameter('gain_nm_rad')
        assert desc.read_only and desc.floating_point_range[0].to_value == 1e4
        refuse_undeclared(node)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize('args,words', [
    (['-p', 'required_kg:=1.0', '-p', 'gain_nm_rad:=.nan'], 'gain_nm_rad'),
    (['-p', 'required_kg:=1000.0'], 'required_kg'),
    ([], 'required_kg is not set'),
    (['-p', 'law:=3'], 'law'),
])
def test_bad_overrides_refused_at_declaration(args, words):
    ctx, node = _node(args)
    try:
        with pytest.raises(ParamError, match=words):
            declare_params(node, SPECS)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_typo_refused():
    ctx, node = _node(['-p', 'required_kg:=1.0', '-p', 'gain_nm:=3.0'])
    try:
        declare_params(node, SPECS)
        with pytest.raises(ParamError, match='unknown parameter gain_nm'):
            refuse_undeclared(node)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
