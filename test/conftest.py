"""Whole-graph test helpers: simulated throws through the real nodes, in one process."""
import dataclasses
import os
import sys

import pytest

from agro_bringup.throw import ThrowOptions, run_throw

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope='session', autouse=True)
def _results_files_elsewhere(tmp_path_factory):
    """Send the results files of tools a test runs to a temporary folder, not docs/results."""
    os.environ['AGRO_RESULTS_DIR'] = str(tmp_path_factory.mktemp('results'))


@pytest.fixture(scope='session')
def throw():
    """run_throw with caching: the same options are simulated once per session."""
    cache = {}

    def run(**kwargs):
        opts = ThrowOptions.of(**kwargs)
        key = dataclasses.astuple(opts)
        if key not in cache:
            cache[key] = run_throw(opts)
            r = cache[key]
            f = r.figures
            print(f"\n[throw {opts.label}, "
                  f"controller {'on' if opts.controller else 'off'}] roll "
                  f"{f['roll_deg_at_touchdown']:.2f} deg, pitch {f['pitch_deg_at_touchdown']:.2f}"
                  f" deg, rate {f['rate_rad_s_at_touchdown']:.2f} rad/s, spread "
                  f"{f['wheel_contact_spread_s']}, detection {f['detection_delay_s']}",
                  file=sys.stderr)
        return cache[key]
    return run


# ------------------------------------------------------------------ launch files, as loaded
class _Recorded:
    """Base of the stand-ins: keeps positional and keyword constructor arguments."""

    def __init__(self, *args, **kwargs) -> None:
        self.args = args
        self.kwargs = kwargs


class LaunchDescription(_Recorded):
    @property
    def entities(self) -> list:
        return list(self.args[0]) if self.args else []


class DeclareLaunchArgument(_Recorded):
    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.name = name


class LaunchConfiguration(_Recorded):
    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.name = name


class LaunchNode(_Recorded):
    """Stand-in of launch_ros.actions.Node."""


class LaunchFiles:
    """Loads the installed launch files against stand-ins of ``launch``/``launch_ros``.

    The stand-ins (those packages are not installable here) record their constructor
    arguments; what launch_ros makes of them is then rebuilt by the tests
    (test_rcl_params.py) and run through rcl.
    """

    LaunchDescription = LaunchDescription
    DeclareLaunchArgument = DeclareLaunchArgument
    LaunchConfiguration = LaunchConfiguration
    Node = LaunchNode

    def __init__(self, monkeypatch) -> None:
        import types
        mods = {name: types.ModuleType(name) for name in
                ('launch', 'launch.actions', 'launch.substitutions', 'launch_ros',
                 'launch_ros.actions')}
        mods['launch'].LaunchDescription = LaunchDescription
        mods['launch'].actions = mods['launch.actions']
        mods['launch'].substitutions = mods['launch.substitutions']
        mods['launch.actions'].DeclareLaunchArgument = DeclareLaunchArgument
        mods['launch.substitutions'].LaunchConfiguration = LaunchConfiguration
        mods['launch_ros'].actions = mods['launch_ros.actions']
        mods['launch_ros.actions'].Node = LaunchNode
        for name, mod in mods.items():
            monkeypatch.setitem(sys.modules, name, mod)

    @staticmethod
    def path(name: str) -> str:
        """Return the installed launch file (what ``ros2 launch agro_bringup <name>`` runs)."""
        from ament_index_python.packages import get_package_share_directory
        installed = os.path.join(get_package_share_directory('agro_bringup'), 'launch', name)
        if os.path.isfile(installed):
            return installed
        return os.path.join(REPO, 'src', 'agro_bringup', 'launch', name)

    def __call__(self, name: str) -> LaunchDescription:
        import importlib.util
        spec = importlib.util.spec_from_file_location(
            f'agro_test_launch_{name.replace(".", "_")}', self.path(name))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        ld = module.generate_launch_description()
        assert isinstance(ld, LaunchDescription)
        return ld

    @staticmethod
    def nodes(ld: LaunchDescription) -> list:
        return [e for e in ld.entities if isinstance(e, LaunchNode)]

    @staticmethod
    def arguments(ld: LaunchDescription) -> dict:
        return {e.name: e.kwargs for e in ld.entities if isinstance(e, DeclareLaunchArgument)}


@pytest.fixture
def robot_key(tmp_path, monkeypatch) -> str:
    """Make a robot key (``agro key init``) in tmp_path, the default key of this test.

    ``$AGRO_KEY_FILE`` names it, as on a robot whose key is not in ~/.config/agro.
    """
    from agro_common import signing
    path = signing.write_key(str(tmp_path / 'agro_key' / 'robot.key'))
    monkeypatch.setenv(signing.KEY_FILE_ENV, path)
    return path


@pytest.fixture
def describe(monkeypatch, robot_key) -> LaunchFiles:
    """``describe('sim.launch.py')``: the LaunchDescription of an installed launch file.

    With a robot key (:func:`robot_key`): robot.launch.py refuses to start without one.
    """
    return LaunchFiles(monkeypatch)


# ------------------------------------------------------------------ node processes
class NodeProcess:
    """One node executable run as its own process, stdout and stderr kept in files.

    In its own process group, like a process ``ros2 launch`` starts.
    """

    def __init__(self, cmd: list, cwd: str, label: str) -> None:
        import subprocess
        self.cmd, self.label = cmd, label
        self._out = open(os.path.join(cwd, f'{label}.out'), 'w+b')
        self._err = open(os.path.join(cwd, f'{label}.err'), 'w+b')
        self.proc = subprocess.Popen(cmd, cwd=cwd, stdout=self._out, stderr=self._err,
                                     stdin=subprocess.DEVNULL, env=dict(os.environ),
                                     start_new_session=True)

    def stderr(self) -> str:
        self._err.flush()
        self._err.seek(0)
        return self._err.read().decode(errors='replace')

    def output(self) -> str:
        self._out.flush()
        self._out.seek(0)
        return self._out.read().decode(errors='replace') + self.stderr()

    def signal_group(self, sig) -> None:
        """``sig`` to the whole process group (what launch and systemd do)."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, sig)

    def wait(self, timeout_s: float = 30.0) -> int:
        return self.proc.wait(timeout=timeout_s)

    def kill(self) -> None:
        """Stop the group as launch does: SIGINT, then SIGKILL if it is still there."""
        stop_all([self])

    def _sigkill(self) -> None:
        import signal
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()
        self._out.close()
        self._err.close()


STOP_GRACE_S = 10.0
"""How long stopped node processes get to leave after SIGINT (they shut down in well under
1 s on a quiet machine) before SIGKILL. A node that leaves tells DDS discovery so; a
SIGKILLed one stays discovered as a ghost for the lease (Fast DDS: 20 s), and a client of
the next test's node of the same name may send its request to the ghost."""


def stop_all(procs: list) -> None:
    """SIGINT every process group at once, wait for each (``STOP_GRACE_S``), SIGKILL the rest."""
    import signal
    import time
    for p in procs:
        if p.proc.poll() is None:
            try:
                os.killpg(p.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + STOP_GRACE_S
    for p in procs:
        try:
            p.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except Exception:       # subprocess.TimeoutExpired: SIGKILL below
            pass
        p._sigkill()


class ParamProbe:
    """Reads the parameters in effect in other processes' nodes over their parameter services.

    The services are rcl_interfaces/srv/GetParameters, on a private context.
    """

    RESEND_S = 5.0
    """A request without an answer after this long is sent again (see :meth:`get`)."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self.resends = 0
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('agro_param_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def get(self, node_fqn: str, names: list, timeout_s: float = 90.0,
            alive=None) -> dict:
        """``{name: value}`` of ``node_fqn``.

        Waits for the service (``alive()`` False: the process died, fail at once).
        """
        import time

        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        client = self.node.create_client(GetParameters, f'{node_fqn}/get_parameters')
        try:
            deadline = time.monotonic() + timeout_s
            while not client.service_is_ready():
                assert alive is None or alive(), f'{node_fqn} exited before serving'
                assert time.monotonic() < deadline, f'{node_fqn}: no parameter service'
                self.executor.spin_once(timeout_sec=0.1)
            # A ready service can still lose a request: ready means some server of that
            # name matched, e.g. a killed process not yet out of discovery, or one whose
            # reply writer has not matched this client yet. GetParameters is idempotent, so
            # it is asked again after RESEND_S without an answer (the first answer wins).
            futures = [client.call_async(GetParameters.Request(names=list(names)))]
            sent = time.monotonic()
            while not any(f.done() for f in futures):
                assert time.monotonic() < deadline, \
                    f'{node_fqn}: no answer to {len(futures)} requests'
                if time.monotonic() - sent > self.RESEND_S:
                    futures.append(client.call_async(GetParameters.Request(names=list(names))))
                    sent = time.monotonic()
                    self.resends += 1
                self.executor.spin_once(timeout_sec=0.1)
            values = next(f for f in futures if f.done()).result().values
            assert len(values) == len(names), (node_fqn, names)
            return {n: parameter_value_to_python(v) for n, v in zip(names, values)}
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self.node.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()


@pytest.fixture
def param_probe():
    probe = ParamProbe()
    try:
        yield probe
    finally:
        probe.close()


@pytest.fixture
def spawn(tmp_path):
    """``spawn(cmd, label)``: a NodeProcess in tmp_path, killed (group) at teardown."""
    procs = []

    def start(cmd: list, label: str) -> NodeProcess:
        procs.append(NodeProcess(cmd, str(tmp_path), label))
        return procs[-1]
    start.stop = stop_all           # spawn.stop([p, ...]): stop those at once
    try:
        yield start
    finally:
        stop_all(procs)
