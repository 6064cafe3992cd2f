"""Launch arguments and ``-p`` overrides win, through rcl itself.

rcl merges all parameter files of a node (and the ``-p`` rules, section ``/**``) by section
name in the order each name first appears, and applies them in that order. With a ``/**``
section in the first file (robot.yaml, before this fix) the node's own sections came after
the ``/**`` of launch arguments and ``-p`` and silently won: ``scenario:=ledge`` ran the
drop. Here the node executables of both launch files run as processes with exactly the
argument list launch_ros builds from the launch file (``-r __node:=``, ``-r __ns:=``, one
``--params-file`` per config file in order, then the temporary file launch_ros writes for
the dict of launch arguments), and the values in effect are read back over each node's
parameter services.
"""
from __future__ import annotations

import math
import os
import uuid

import pytest
import yaml
from ament_index_python.packages import get_package_prefix

from agro_bringup import graph
from agro_bringup.param_files import effective_parameters

LAUNCH_FILES = {'sim': 'sim.launch.py', 'robot': 'robot.launch.py'}

NON_DEFAULT = {'scenario': 'ledge', 'from_driving': 'true', 'armed': 'false',
               'controller': 'false', 'namespace': 'agro_rcl'}
"""A value other than the default for every launch argument (the test checks it)."""

PORT = ('port', '/dev/agro_rcl_test')
P_RULES = {'sim': [('scenario', 'ledge')],
           'mode_manager': [('imu_timeout_s', 0.05), ('mode_rate_hz', 10.0)],
           'attitude_controller': [('kp_roll_nm_rad', 70.0), ('freefall_alpha_rad', 0.7)],
           'um7_driver': [PORT], 'odrive_front': [PORT], 'odrive_rear': [PORT],
           'servo_driver': [PORT], 'rc_bridge': [PORT],
           'recorder': [('flush_period_s', 0.25), ('topics', ['/imu/data'])]}
"""Per node, ``-p name:=value`` candidates: the first its own file sets is used."""


def _launch_value(text: str):
    """Return what launch_ros makes of a substituted string in a parameter dict (YAML-typed)."""
    value = yaml.safe_load(text) if text != '' else ''
    return '' if value is None else value


def launch_ros_command(action, declared: dict, given: dict, tmp_dir: str,
                       dict_section: str) -> tuple[list[str], str, dict]:
    """Return the command launch_ros runs for one Node action.

    Also its node's fully qualified name and the launch-argument values it passes.
    ``dict_section``: 'fqn' (launch_ros when name and namespace are given, as in our
    launch files) or '/**' (when not).
    """
    kw = action.kwargs

    def subst(v):
        if type(v).__name__ == 'LaunchConfiguration':
            return given.get(v.name, declared[v.name]['default_value'])
        return v

    ns = str(subst(kw.get('namespace', ''))).strip('/')
    fqn = f"/{ns}/{kw['name']}" if ns else f"/{kw['name']}"
    exe = os.path.join(get_package_prefix(kw['package']), 'lib', kw['package'],
                       kw['executable'])
    cmd = [exe, '--ros-args', '-r', f"__node:={kw['name']}"]
    if ns:
        cmd += ['-r', f'__ns:=/{ns}']
    for source, target in kw.get('remappings') or []:
        cmd += ['-r', f'{source}:={target}']
    passed: dict = {}
    for i, p in enumerate(kw['parameters']):
        if isinstance(p, str):
            cmd += ['--params-file', p]
            continue
        values = {k: _launch_value(subst(v)) if type(v).__name__ == 'LaunchConfiguration'
                  else v for k, v in p.items()}
        passed.update(values)
        path = os.path.join(tmp_dir, f"launch_params_{kw['name']}_{i}.yaml")
        with open(path, 'w', encoding='utf-8') as f:
            yaml.dump({fqn if dict_section == 'fqn' else '/**':
                       {'ros__parameters': values}}, f, default_flow_style=False)
        cmd += ['--params-file', path]
    return cmd, fqn, passed


def _other_value(value):
    """Return a value of the same type that differs from ``value`` (for a user's file)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, (int, float)):
        return value * 2 + 1
    if isinstance(value, list):
        return value + value
    return f'{value}_other'


def _same(got, want) -> bool:
    if isinstance(want, (list, tuple)):
        return list(got) == list(want)
    if isinstance(want, float) and isinstance(got, float) and math.isnan(want):
        return math.isnan(got)
    return got == want


def _run_graph(describe, param_probe, spawn, tmp_path, graph_name, given, dict_section,
               p_rules):
    ld = describe(LAUNCH_FILES[graph_name])
    declared = describe.arguments(ld)
    plan = []
    for action in describe.nodes(ld):
        name = action.kwargs['name']
        cmd, fqn, passed = launch_ros_command(action, declared, given, str(tmp_path),
                                              dict_section)
        files = [cmd[i + 1] for i, a in enumerate(cmd) if a == '--params-file']
        from_files = effective_parameters(files[:-1], fqn)   # the config files alone
        rules = {}
        if p_rules:
            usable = [(k, v) for k, v in p_rules[name] if k in from_files]
            if not usable:
                # the node's own file overrides none of them (the files hold only what a
                # robot needs): a user's file does, after ours, as --params-file would
                param, value = p_rules[name][0]
                other = _other_value(value)
                user = os.path.join(str(tmp_path), f'user_{name}.yaml')
                with open(user, 'w', encoding='utf-8') as f:
                    yaml.safe_dump({f'/**/{name}': {'ros__parameters': {param: other}}}, f)
                at = cmd.index('--params-file', cmd.index(files[-1]) - 1)
                cmd[at:at] = ['--params-file', user]
                from_files = effective_parameters(files[:-1] + [user], fqn)
                usable = [(param, value)]
            param, value = usable[0]
            cmd += ['-p', f'{param}:={yaml.safe_dump(value, default_flow_style=True).strip()}'
                    .replace('\n...', '')]
            rules[param] = value
        proc = spawn(cmd, name)
        plan.append((proc, name, fqn, from_files, passed, rules))
    checked, beat_the_file = 0, set()
    for proc, name, fqn, from_files, passed, rules in plan:
        expected = {**from_files, **passed, **rules}
        got = param_probe.get(fqn, sorted(expected),
                              alive=lambda p=proc: p.proc.poll() is None)
        for key, want in expected.items():
            assert _same(got[key], want), \
                f'{fqn}: {key} = {got[key]!r}, launched with {want!r}\n{proc.output()}'
            checked += 1
        for key, want in {**passed, **rules}.items():   # where the file said otherwise
            if key in from_files and not _same(from_files[key], want):
                beat_the_file.add((name, key))
        for key in rules:
            assert (name, key) in beat_the_file, (name, key)
    spawn.stop([proc for proc, *_ in plan])
    return checked, beat_the_file


def test_sim_launch_arguments_are_in_effect(describe, param_probe, spawn, tmp_path):
    # 1. every launch argument of sim.launch.py at a value other than its default, in a
    #    namespace (launch_ros names the dict's section after the node then);
    # 2. the defaults, no namespace (launch_ros's '/**' section), and a -p per node on top,
    #    as after ros2 run ... --params-file robot.yaml --params-file sim.yaml -p ...
    for arg in graph.LAUNCH_ARGUMENTS['sim']:
        assert NON_DEFAULT[arg.name] != arg.default, arg.name
    checked, beat = _run_graph(describe, param_probe, spawn, tmp_path, 'sim', NON_DEFAULT,
                               'fqn', None)
    checked2, beat2 = _run_graph(describe, param_probe, spawn, tmp_path, 'sim', {}, '/**',
                                 P_RULES)
    assert checked > 60 and checked2 > 60
    # each argument's parameter differed from its node's file in one of the runs, so the
    # launch value (not the file's) is what was read back
    # (or no file sets it, and the value read back above is the launch value)
    ld = describe(LAUNCH_FILES['sim'])
    files = {a.kwargs['name']: [p for p in a.kwargs['parameters'] if isinstance(p, str)]
             for a in describe.nodes(ld)}
    for arg in graph.LAUNCH_ARGUMENTS['sim']:
        if arg.node:
            in_files = arg.parameter in effective_parameters(files[arg.node],
                                                             f'/{arg.node}')
            assert (arg.node, arg.parameter) in beat | beat2 or not in_files, arg.name


def test_robot_launch_namespace_and_p_are_in_effect(describe, param_probe, spawn,
                                                    tmp_path):
    # every node of the robot graph under namespace:=agro_rcl keeps its own file's values
    # (sections /**/<node>), gets robot.yaml, and a -p on top wins over its file
    assert {a.name for a in graph.LAUNCH_ARGUMENTS['robot']} == {'namespace'}
    checked, _ = _run_graph(describe, param_probe, spawn, tmp_path, 'robot',
                            {'namespace': NON_DEFAULT['namespace'] + uuid.uuid4().hex[:6]},
                            'fqn', P_RULES)
    assert checked > 100


@pytest.mark.parametrize('node,rule,words', [
    ('odrive_front', 'robot.motor_torque_limit_nm:=1e300', 'robot.motor_torque_limit_nm'),
    ('sim', 'robot.imu_position_m:=[.nan, 0.0, 0.0]', 'robot.imu_position_m[0]'),
])
def test_absurd_robot_values_stop_the_node_in_one_line(spawn, node, rule, words):
    spec = graph.ALL_NODES[node]
    exe = os.path.join(get_package_prefix(spec.package), 'lib', spec.package, spec.executable)
    proc = spawn([exe] + graph.ros_arguments(spec) + ['-p', rule], node)
    assert proc.wait(60.0) == 2, proc.output()
    err = proc.stderr().strip().splitlines()
    assert len(err) == 1 and words in err[0] and err[0].startswith('error: '), err


def _set_parameters(probe, node_fqn: str, params: list, alive, timeout_s: float = 90.0):
    """Call ``node_fqn``/set_parameters from the probe (one request); return the results."""
    import time

    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    client = probe.node.create_client(SetParameters, f'{node_fqn}/set_parameters')
    try:
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():
            assert alive(), f'{node_fqn} exited before serving'
            assert time.monotonic() < deadline, f'{node_fqn}: no parameter service'
            probe.executor.spin_once(timeout_sec=0.1)
        future = client.call_async(SetParameters.Request(parameters=[
            Parameter(k, value=v).to_parameter_msg() for k, v in params]))
        while not future.done():
            assert time.monotonic() < deadline, f'{node_fqn}: no answer'
            probe.executor.spin_once(timeout_sec=0.1)
        return future.result().results
    finally:
        probe.node.destroy_client(client)


def test_robot_nodes_refuse_every_parameter_change_at_runtime(describe, param_probe, spawn,
                                                              tmp_path):
    """Issue 21: use_sim_time was writable on every node.

    Set true on the robot's mode manager (no /clock there) it stopped /mode and the IMU
    watchdog without a FAULT. Every node of robot.launch.py, started with the launch file's
    exact arguments, refuses it (and any other parameter) with a reason, and keeps the value.
    """
    ld = describe(LAUNCH_FILES['robot'])
    declared = describe.arguments(ld)
    procs = []
    for action in describe.nodes(ld):
        cmd, fqn, _ = launch_ros_command(action, declared, {}, str(tmp_path), 'fqn')
        name = action.kwargs['name']
        if PORT in P_RULES[name]:    # the drivers against an absent port (as above)
            cmd += ['-p', f'{PORT[0]}:={PORT[1]}']
        procs.append((spawn(cmd, name), fqn))
    for proc, fqn in procs:
        alive = lambda p=proc: p.proc.poll() is None   # noqa: E731
        own = 'mode_rate_hz' if fqn.endswith('mode_manager') else None
        changes = [('use_sim_time', True)] + ([(own, 5.0)] if own else [])
        for param, value in changes:
            results = _set_parameters(param_probe, fqn, [(param, value)], alive)
            assert len(results) == 1 and not results[0].successful, (fqn, param)
            assert results[0].reason, (fqn, param, 'a refusal names its reason')
        got = param_probe.get(fqn, ['use_sim_time'], alive=alive)
        assert got['use_sim_time'] is False, (fqn, proc.output())
        assert 'read-only' in results[0].reason, results[0].reason
    mm = next(p for p, fqn in procs if fqn.endswith('mode_manager'))
    assert param_probe.get('/mode_manager', ['mode_rate_hz'],
                           alive=lambda: mm.proc.poll() is None)['mode_rate_hz'] == 20.0
