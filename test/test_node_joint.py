# Copyright 2026 The imu_dcm_fusion authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The joint node as users run it: two emulated chips on one hinge, the joint node between.

``ros2 launch`` is not available here (DESIGN.md), so the launch file is
run with stand-ins for the ``launch`` modules that record what it asks
for, and the three processes it describes are started directly, with the
command lines ``ros2 launch`` gives them.  The oracle is the simulated
hinge both emulated chips move on.
"""

import importlib.util
import math
import sys
import types

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from conftest import REPO_ROOT
import node_harness as harness

rclpy = pytest.importorskip('rclpy')

JOINT_EXECUTABLE = 'joint_angles_node'
# Stamp time of joint_states the comparison needs: the axis estimate waits
# for 3 s of motion, the heading settles within seconds after it.
RUN_S = 40.0
SETTLED_S = 20.0


class _Recorded:
    """A launch action or substitution: its arguments, kept."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def launch_description(install, path=REPO_ROOT / 'launch' / 'joint_angles.launch.py'):
    """Run a launch file's ``generate_launch_description`` with recording stand-ins.

    Returns the list of actions: ``DeclareLaunchArgument`` and ``Node``
    stand-ins (``.kind`` names which), their arguments in ``.args`` and
    ``.kwargs``; ``LaunchConfiguration`` values are stand-ins too.
    """
    def kind(name):
        return type(name, (_Recorded,), {'kind': name})

    fakes = {
        'launch': types.SimpleNamespace(LaunchDescription=lambda actions: list(actions)),
        'launch.actions': types.SimpleNamespace(
            DeclareLaunchArgument=kind('DeclareLaunchArgument')),
        'launch.substitutions': types.SimpleNamespace(
            LaunchConfiguration=kind('LaunchConfiguration')),
        'launch_ros.actions': types.SimpleNamespace(Node=kind('Node')),
        'ament_index_python.packages': types.SimpleNamespace(
            get_package_share_directory=lambda package: str(harness.share_dir(install))),
    }
    saved = {name: sys.modules.get(name) for name in fakes}
    try:
        sys.modules.update(fakes)
        spec = importlib.util.spec_from_file_location('joint_angles_launch', path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.generate_launch_description()
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name)
            else:
                sys.modules[name] = module


def launch_commands(install, **arguments):
    """Return ``(executable, ros_args)`` of each node the launch file starts, as ros2 launch would.

    ``arguments`` are the launch arguments (``source='sim'``); the others
    take their defaults.  Parameter files become ``--params-file``,
    dictionaries ``-p name:=value``, the namespace and name remappings.
    """
    actions = launch_description(install)
    values = {a.args[0]: a.kwargs['default_value'] for a in actions
              if a.kind == 'DeclareLaunchArgument'}
    values.update(arguments)

    def resolve(value):
        return values[value.args[0]] if getattr(value, 'kind', '') == 'LaunchConfiguration' \
            else value

    commands = []
    for node in (a for a in actions if a.kind == 'Node'):
        kw = node.kwargs
        assert kw['package'] == harness.PACKAGE
        ros_args = ['-r', f'__node:={resolve(kw["name"])}']
        if kw.get('namespace'):
            ros_args += ['-r', f'__ns:=/{resolve(kw["namespace"])}']
        for parameters in kw.get('parameters', []):
            if isinstance(parameters, str):
                ros_args += ['--params-file', parameters]
            else:
                for name, value in parameters.items():
                    value = resolve(value)
                    ros_args += ['-p', f'{name}:={value}']
        commands.append((harness.executable(install).parent / kw['executable'], ros_args))
    return commands


class JointPeer:
    """A node in the test process recording the joint node's outputs and calling its services."""

    def __init__(self, domain_id, target='joint_angles'):
        import threading
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import QuaternionStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import QoSProfile
        from sensor_msgs.msg import Imu, JointState
        from std_srvs.srv import Trigger

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('test_joint_peer', context=self.context)
        deep = QoSProfile(depth=100000)
        self.joint_states, self.orientations, self.diagnostics = [], [], []
        self.joint_sub = self.node.create_subscription(JointState, 'joint_states',
                                                       self.joint_states.append, deep)
        self.orientation_sub = self.node.create_subscription(
            QuaternionStamped, 'joint/orientation', self.orientations.append, deep)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append,
                                      QoSProfile(depth=1000))
        self.inputs = {name: self.node.create_publisher(Imu, f'{name}/imu/data', deep)
                       for name in ('proximal', 'distal')}
        self.estimate_axis = self.node.create_client(Trigger, f'/{target}/estimate_axis')
        self.set_reference = self.node.create_client(Trigger, f'/{target}/set_reference')
        self.params = AsyncParameterClient(self.node, target)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        from rclpy.executors import ExternalShutdownException
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    def joint_values(self):
        """Return the key/values of the newest joint node diagnostics, or None."""
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name.endswith('joint angles'):
                    return {kv.key: kv.value for kv in status.values}
        return None

    def wait_services(self, timeout_s=30.0):
        for client in (self.estimate_axis, self.set_reference):
            if not client.wait_for_service(timeout_sec=timeout_s):
                raise TimeoutError(f'service {client.srv_name} not ready')
        if not self.params.wait_for_services(timeout_sec=timeout_s):
            raise TimeoutError('parameter services not ready')

    def call(self, future, timeout_s=10.0):
        import threading
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout_s):
            raise TimeoutError('no response')
        return future.result()

    def trigger(self, client):
        from std_srvs.srv import Trigger
        return self.call(client.call_async(Trigger.Request()))

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=2.0)
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def joint_peer(domain_id):
    p = JointPeer(domain_id)
    yield p
    p.close()


@pytest.fixture
def start(install, domain_id, tmp_path):
    """Start an installed executable with ``--ros-args`` arguments; stopped by PID at the end."""
    started = []

    def run(executable, *ros_args):
        process = harness.NodeProcess(
            [str(executable), '--ros-args', *ros_args],
            harness.node_environment(install, domain_id, tmp_path / 'ros_home'),
            tmp_path / f'process{len(started)}.log')
        started.append(process)
        return process

    yield run
    for process in started:
        process.stop()


def section(tree, key):
    return tree[key]['ros__parameters']


def flat(params, prefix=''):
    out = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(flat(value, f'{prefix}{key}.'))
        else:
            out[prefix + key] = value
    return out


def hinge_angle_residual_deg(angle_rad, truth_rad):
    """Return a hinge angle's error against the truth and the offset left out, deg.

    The zero of the angle is a convention (``~/set_reference``) and an
    estimated axis has either direction of its line: the mean offset is
    left out, and the sign of the angle is the one that fits.
    """
    best = None
    for sign in (1.0, -1.0):
        error = np.angle(np.exp(1j * (sign * angle_rad - truth_rad)))
        offset = np.angle(np.mean(np.exp(1j * error)))
        residual = np.degrees(np.angle(np.exp(1j * (error - offset))))
        if best is None or np.mean(residual ** 2) < np.mean(best[0] ** 2):
            best = (residual, math.degrees(offset))
    return best


def figures(error_deg):
    """Return the median, 90th percentile and RMS of absolute errors, deg, rounded."""
    error = np.abs(error_deg)
    return {'median': round(float(np.median(error)), 3),
            'p90': round(float(np.percentile(error, 90)), 3),
            'rms': round(float(np.sqrt(np.mean(error ** 2))), 3)}


def stamp_s(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_two_emulated_chips_on_one_hinge_stream_joint_states_near_the_truth(
        install, start, joint_peer):
    from imu_dcm_fusion.ros import sources
    share = harness.share_dir(install) / 'config'
    imu_yaml, joint_yaml = share / 'imu_dcm_fusion.yaml', share / 'joint_angles.yaml'
    tree = yaml.safe_load(joint_yaml.read_text())
    # The Python filter step: the compiling processes would only slow a loaded machine down.
    processes = [start(executable, *ros_args, '-p', 'compiled_step:=false')
                 if executable.name == 'imu_dcm_fusion_node' else start(executable, *ros_args)
                 for executable, ros_args in launch_commands(install)]
    joint_peer.wait_services(timeout_s=60.0)

    def run_s():
        return stamp_s(joint_peer.joint_states[-1]) - stamp_s(joint_peer.joint_states[0]) \
            if joint_peer.joint_states else 0.0

    harness.wait_for(lambda: run_s() >= RUN_S, 600.0, f'{RUN_S} s of joint_states', poll_s=0.5)
    states = list(joint_peer.joint_states)
    orientations = list(joint_peer.orientations)
    for process in reversed(processes):
        assert process.interrupt() == 0, process.log()

    t = np.array([stamp_s(m) for m in states])
    assert np.all(np.diff(t) > 0.0), 'joint_states stamps not strictly increasing'
    t_q = np.array([stamp_s(m) for m in orientations])
    assert np.all(np.diff(t_q) > 0.0), 'joint/orientation stamps not strictly increasing'
    assert {tuple(m.name) for m in states} == {(section(tree, '/joint_angles')['joint_name'],)}
    assert {m.header.frame_id for m in orientations} == {'proximal_imu_link'}

    # The truth: the hinge both emulated chips move on, at the stamps.
    defaults = flat(section(yaml.safe_load(imu_yaml.read_text()), '/**'))
    values = {name: {**defaults, **flat(section(tree, f'/{name}/imu_dcm_fusion'))}
              for name in ('proximal', 'distal')}
    hinge = sources.emulated_hinge(values['proximal'], values['distal'])
    motion_t = t - sources.SIM_EPOCH_S
    settled = t >= t[0] + SETTLED_S
    angle = np.array([m.position[0] for m in states])
    residual_deg, offset_deg = hinge_angle_residual_deg(angle[settled],
                                                        hinge.angle_rad(motion_t[settled]))
    hinge_figures = figures(residual_deg)
    # Robust figures, generous limits: on a starved machine the emulating nodes' FIFOs
    # overflow and their filters' tilt goes several degrees off (docs/joints.md, the node);
    # about 2 deg median on a machine with cores to spare.  A wrong sign, axis or time line
    # is off by tens of degrees (the hinge swings by +-50).
    assert hinge_figures['median'] < 6.0 and hinge_figures['p90'] < 15.0, hinge_figures

    # The relative orientation against the truth: no convention in it.
    q_truth = [Rotation.from_quat(motion.orientation(t_q - sources.SIM_EPOCH_S)[:, [1, 2, 3, 0]])
               for motion in (hinge.proximal_sensor(), hinge.distal_sensor())]
    estimate = Rotation.from_quat([[m.quaternion.x, m.quaternion.y, m.quaternion.z,
                                    m.quaternion.w] for m in orientations])
    # Settled from the first joint_states, as the angle: both topics start once the axis and
    # with it the relative heading are known, and how long that takes depends on where in the
    # wall-clock motion the nodes start (3 to over 20 s: an axis sign left ambiguous by the
    # first seconds' motion).
    settled_q = t_q >= t[0] + SETTLED_S
    relative_figures = figures(np.degrees(((q_truth[0].inv() * q_truth[1]).inv()
                                           * estimate).magnitude())[settled_q])
    assert relative_figures['median'] < 8.0 and relative_figures['p90'] < 20.0, relative_figures
    values = joint_peer.joint_values()
    assert values['axis state'] == 'estimated' and values['heading state'] == 'tracking', values
    assert int(values['pairs interpolated']) > 0.9 * len(orientations), values
    print(f'hinge angle error (deg) {hinge_figures}, offset {offset_deg:.2f} deg; relative '
          f'orientation error (deg) {relative_figures}; over the last '
          f'{t[-1] - t[settled][0]:.1f} s of {t[-1] - t[0]:.1f} s')


def joint_executable(install):
    """Return what ``ros2 run imu_dcm_fusion joint_angles_node`` executes."""
    return harness.executable(install).parent / JOINT_EXECUTABLE


def test_bad_parameters_at_start_exit_with_their_reason(install, start):
    from imu_dcm_fusion.ros.sources import EXIT_BAD_PARAMETERS
    for override, reason in (('axis_prox:=[0.0, 1.0, 0.0]', 'together'),
                             ('pairing.max_wait_s:=-1.0', 'max_wait_s'),
                             ('joint_type:=ball', 'joint_type'),
                             ('axis_window_s:=0.1', 'axis_window_s'),
                             ('no_such_parameter:=1.0', "unknown parameter 'no_such_parameter' "
                              '(from -p no_such_parameter:=1.0)')):
        node = start(joint_executable(install), '-p', override)
        assert node.wait(timeout_s=60.0) == EXIT_BAD_PARAMETERS, node.log()
        assert reason in node.log(), node.log()


def hinge_messages(t0_s, seconds):
    """Return the two streams of a simulated hinge, ``(t, proximal Imu, distal Imu)`` by stamp."""
    from imu_dcm_fusion.core import simulator
    from imu_dcm_fusion.core import motions
    hinge = motions.HingeMotion()
    out = []
    for index, (motion, rate_hz, phase_s) in enumerate(
            ((hinge.proximal_sensor(), 100.0, 0.0), (hinge.distal_sensor(), 80.0, 0.0043))):
        t = np.arange(phase_s, seconds, 1.0 / rate_hz)
        q, gyro, accel = simulator.ideal_imu(motion, t, 1.0 / rate_hz)
        for t_s, q_wxyz, w, a in zip(t, q, gyro, accel):
            msg = harness.imu_message(round((t0_s + t_s) * 1e9), w, a)
            msg.orientation_covariance[0] = 0.0025
            o = msg.orientation
            o.w, o.x, o.y, o.z = (float(v) for v in q_wxyz)
            out.append((t_s, index, msg))
    return sorted(out, key=lambda item: item[0])


def test_live_parameters_services_and_bad_input(install, start, joint_peer):
    import time
    from rclpy.parameter import Parameter
    node = start(joint_executable(install), '-p', 'diagnostics_period_s:=0.5')
    joint_peer.wait_services()
    publishers = [joint_peer.inputs['proximal'], joint_peer.inputs['distal']]
    harness.wait_for(lambda: all(p.get_subscription_count() for p in publishers), 30.0,
                     'the joint node to subscribe both inputs')
    answer = joint_peer.trigger(joint_peer.estimate_axis)
    assert not answer.success and 'not enough motion' in answer.message, answer.message

    # Bad values are refused with their reason and change nothing.
    for params, reason in (([Parameter('axis_prox', value=[0.0, 1.0, 0.0])], 'together'),
                           ([Parameter('pairing.max_wait_s', value=-1.0)], 'max_wait_s'),
                           ([Parameter('output', value='sideways')], 'output'),
                           ([Parameter('joint_type', value='hinge')], 'read-only')):
        result = joint_peer.call(joint_peer.params.set_parameters(params))
        assert not result.results[0].successful, params
        assert reason in result.results[0].reason, result.results[0].reason
    result = joint_peer.call(joint_peer.params.set_parameters([Parameter('joint_name',
                                                                         value='elbow')]))
    assert result.results[0].successful

    # Garbage between good samples: counted, never a crash.
    t0_s = time.time() - 30.0
    garbage = harness.imu_message(round((t0_s + 0.5) * 1e9), (math.nan, 0.0, 0.0), (0.0,) * 3)
    garbage.orientation.w = 1.0
    garbage.orientation_covariance[0] = 0.0
    raw = harness.imu_message(round((t0_s + 0.6) * 1e9), (0.0, 0.0, 0.0), (0.0, 0.0, 9.8))
    stream = hinge_messages(t0_s, 12.0)
    for k, (t_s, index, msg) in enumerate(stream):
        publishers[index].publish(msg)
        if k == 40:
            for publisher in publishers:
                publisher.publish(garbage)
                publisher.publish(raw)
        if k % 20 == 0:
            time.sleep(0.01)  # well below the 1000-deep queue: nothing is dropped
    harness.wait_for(lambda: joint_peer.joint_states and joint_peer.joint_states[-1]
                     .header.stamp.sec >= int(t0_s + 11.0), 60.0, 'joint_states of the motion')
    assert {tuple(m.name) for m in joint_peer.joint_states} == {('elbow',)}
    answer = joint_peer.trigger(joint_peer.estimate_axis)
    assert answer.success and 'quality' in answer.message, answer.message
    assert joint_peer.trigger(joint_peer.set_reference).success

    def counted(values):
        return values is not None and all(
            values.get(f'{name} rejected: {reason}') == '1'
            for name in ('proximal', 'distal')
            for reason in ('non-finite value', 'no orientation'))
    harness.wait_for(lambda: counted(joint_peer.joint_values()), 30.0,
                     'diagnostics counting the bad inputs')
    values = joint_peer.joint_values()
    assert values['axis state'] == 'estimated' and values['reference set'] in ('True', 'False')
    assert node.interrupt() == 0, node.log()


def test_the_config_file_lists_every_parameter_with_its_default():
    from imu_dcm_fusion.ros import joint_node, node_params
    tree = yaml.safe_load((REPO_ROOT / 'config' / 'joint_angles.yaml').read_text())
    values = flat(section(tree, '/joint_angles'))
    specs = joint_node.all_specs()
    assert set(values) == {spec.name for spec in specs}
    for spec in specs:
        if isinstance(spec.default, float):
            assert values[spec.name] == pytest.approx(spec.default, rel=1e-12), spec.name
        else:
            assert values[spec.name] == spec.default, spec.name
        assert type(values[spec.name]) is type(spec.default), spec.name
    # The emulated chips' sections set parameters of the imu_dcm_fusion node only.
    imu_names = {spec.name for spec in node_params.NODE_SPECS}
    for key in ('/proximal/imu_dcm_fusion', '/distal/imu_dcm_fusion'):
        assert set(flat(section(tree, key))) <= imu_names, key
    lines = (REPO_ROOT / 'config' / 'joint_angles.yaml').read_text().splitlines()
    for k, line in enumerate(lines):
        if line.strip() and not line.strip().startswith('#') and not line.rstrip().endswith(':'):
            assert lines[k - 1].strip().startswith('#'), line


def test_the_launch_file_starts_two_chips_in_their_namespaces_and_the_joint_node(install):
    from imu_dcm_fusion.ros import joint_node, node_params
    commands = launch_commands(install)
    assert [c[0].name for c in commands] == ['imu_dcm_fusion_node', 'imu_dcm_fusion_node',
                                             JOINT_EXECUTABLE]
    imu_names = {spec.name for spec in node_params.NODE_SPECS} | {'mpu6050.bus',
                                                                  'mpu6050.address'}
    for (executable, ros_args), namespace, address, motion in zip(
            commands, ('proximal', 'distal'), (0x68, 0x69), ('hinge_proximal', 'hinge_distal')):
        assert f'__ns:=/{namespace}' in ros_args
        overrides = dict(a.split(':=') for a in ros_args[1::2] if ':=' in a and '__' not in a)
        assert set(overrides) <= imu_names, overrides
        assert overrides['mpu6050.address'] == str(address)
        assert overrides['sim.motion'] == motion and overrides['source'] == 'sim'
        files = [ros_args[k + 1] for k, a in enumerate(ros_args) if a == '--params-file']
        assert [f.rsplit('/', 1)[1] for f in files] == ['imu_dcm_fusion.yaml',
                                                        'joint_angles.yaml']
    real = launch_commands(install, source='mpu6050', bus='3')
    for _, ros_args in real[:2]:
        assert 'source:=mpu6050' in ros_args and 'mpu6050.bus:=3' in ros_args
    joint_args = commands[2][1]
    assert '__node:=joint_angles' in joint_args and not any('__ns' in a for a in joint_args)
    joint_names = {spec.name for spec in joint_node.all_specs()}
    assert {a.split(':=')[0] for a in joint_args[1::2] if ':=' in a and '__' not in a} \
        <= joint_names
