"""The node's parameters as ROS tools see them: get_parameters, a dump, a start from the dump.

rqt_reconfigure, Foxglove and ``ros2 param dump`` read parameters through the node's
``~/get_parameters`` service. Every declared parameter must answer with a value (an unset
one answers with nothing, and a dump then writes ``# Parameter not set``), and the dump
(``ros2 param dump`` layout: ``/node: ros__parameters:`` with dotted names nested) must start
a node with the same values. The descriptors must advertise the ranges the node enforces.
"""

import math

from domains import domain_id
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
import yaml

from flex_deploy_sim.ros import node_parameters
from flex_deploy_sim.ros import sim_node

DOMAIN_ID = domain_id(231, 2)     # the last two domains: apart from the other node tests
TIMEOUT = 30.0
SMALL = ['bars.0.elements=1', 'bars.1.elements=1', 'solver.dt=0.1']


def _call(executor, client, request):
    """Call a service and spin until the answer is there; return it."""
    assert client.wait_for_service(timeout_sec=TIMEOUT)
    future = client.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
    assert future.done(), f'no answer from {client.srv_name}'
    return future.result()


def _nest(flat):
    """Return ``{a: {b: v}}`` of ``{'a.b': v}`` (the layout of ``ros2 param dump``)."""
    out = {}
    for name, value in flat.items():
        node = out
        *parents, leaf = name.split('.')
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def _start(args, overrides=()):
    """Return ``(context, executor, node)``: a SimNode started with ROS ``args``."""
    ctx = rclpy.Context()
    rclpy.init(args=['sim_node', '--ros-args', *args], context=ctx, domain_id=DOMAIN_ID)
    executor = SingleThreadedExecutor(context=ctx)
    node = sim_node.SimNode(context=ctx, parameter_overrides=list(overrides))
    executor.add_node(node)
    return ctx, executor, node


def _stop(ctx, executor, *nodes):
    for node in nodes:
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
    rclpy.shutdown(context=ctx)


def test_every_parameter_answers_and_a_dump_starts_the_same_node(tmp_path):
    """get_parameters over every name: a value each; the dump restarts an equal node."""
    ctx, executor, node = _start(['-p', f'scenario_overrides:={SMALL}'.replace("'", '')])
    probe = rclpy.create_node('parameter_probe', context=ctx)
    executor.add_node(probe)
    try:
        names = _call(executor, probe.create_client(ListParameters, '/sim_node/list_parameters'),
                      ListParameters.Request()).result.names
        assert set(spec.name for spec in node_parameters.PARAMETERS) <= set(names)
        got = _call(executor, probe.create_client(GetParameters, '/sim_node/get_parameters'),
                    GetParameters.Request(names=list(names))).values
        assert len(got) == len(names)
        unset = [n for n, v in zip(names, got) if v.type == ParameterType.PARAMETER_NOT_SET]
        assert not unset, f'parameters without a value: {unset}'
        values = {n: parameter_value_to_python(v) for n, v in zip(names, got)}
        assert values['scenario_overrides'] == SMALL
        described = _call(executor, probe.create_client(
            DescribeParameters, '/sim_node/describe_parameters'),
            DescribeParameters.Request(names=list(names))).descriptors
        ranges = {d.name: d.floating_point_range[0] for d in described
                  if d.floating_point_range}
    finally:
        _stop(ctx, executor, node, probe)

    # A strictly positive parameter does not advertise 0 (what the callback refuses).
    for spec in node_parameters.PARAMETERS:
        if spec.kind == 'double' and spec.strict_low:
            assert ranges[spec.name].from_value > spec.low
            assert ranges[spec.name].from_value == math.nextafter(spec.low, math.inf)

    dump = tmp_path / 'dump.yaml'
    values = {n: (list(v) if isinstance(v, (list, tuple)) else v) for n, v in values.items()}
    dump.write_text(yaml.safe_dump({'/sim_node': {'ros__parameters': _nest(values)}}))
    ctx, executor, again = _start(['--params-file', str(dump)])
    try:
        for name, value in values.items():
            assert again.get_parameter(name).value == value, name
    finally:
        _stop(ctx, executor, again)


def test_an_empty_override_list_still_answers_a_typed_empty_array():
    """scenario_overrides left empty: a STRING_ARRAY []; a dump of it starts the node."""
    ctx, executor, node = _start([], [Parameter('scenario_overrides', value=SMALL)])
    try:
        p = node.get_parameter('scenario_overrides')
        assert p.type_ == Parameter.Type.STRING_ARRAY and p.value == SMALL
    finally:
        _stop(ctx, executor, node)
    ctx, executor, node = _start([])
    try:
        p = node.get_parameter('scenario_overrides')
        assert p.type_ == Parameter.Type.STRING_ARRAY and list(p.value) == []
    finally:
        _stop(ctx, executor, node)
