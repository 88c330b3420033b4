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

"""One node per process, under any executor, renamed as ``ros2 launch`` renames it.

The remapping test starts the installed node; the executor tests build the
node in this process and spin it the ways a program embedding it would:
``rclpy.spin(node)``, a ``MultiThreadedExecutor`` shared with another
node, and :func:`~imu_dcm_fusion.ros.node.main`'s loop on its
``EventsExecutor`` and on the ``SingleThreadedExecutor`` it falls back to.
The source is the emulated MPU-6050 at rest, so the truth is level and the
sample rate is the emulated chip's (checked from the stamps).
"""

import math
import os
import threading
import time

import numpy as np
import pytest

from imu_dcm_fusion.device import clock as stamp_clock
import node_harness as harness

rclpy = pytest.importorskip('rclpy')

SIM_BASE_ARGS = ['--ros-args', '-p', 'sim.motion:=static', '-p', 'diagnostics_period_s:=0.2']
# The nodes of this process run the Python step, but for the test of the compiled one: a node
# that ends while getting the compiled step leaves that work to the next test.
SIM_ARGS = SIM_BASE_ARGS + ['-p', 'compiled_step:=false']
# The emulated chip's sample period at 200 Hz.
PERIOD_S = 0.005


@pytest.fixture(autouse=True)
def ros_home(monkeypatch, tmp_path):
    """Give the nodes made in this process a temporary ROS_HOME: their state file is not ~/.ros."""
    monkeypatch.setenv('ROS_HOME', str(tmp_path / 'ros_home'))


def inclination_deg(msg):
    o = msg.orientation
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (o.x * o.x + o.y * o.y)))))


def check_stream(messages):
    """Level at rest, stamps increasing at least the stamp clocks' smallest step apart.

    Not a fixed 5 ms apart: a reader in a starved process may miss messages
    (the publisher keeps the last 10, rclpy's default depth), a FIFO that
    overflowed restarts on the host clock, and both the device's stamp servo
    and the shift onto ROS time may slew by up to MAX_SLEW.
    """
    gaps_s = np.diff(np.array([harness.stamp_ns(m) for m in messages]) * 1e-9)
    smallest_step_s = ((1 - stamp_clock.MAX_SLEW) * (1 - stamp_clock.MAX_RATE_ERROR
                                                     - stamp_clock.MAX_SLEW) * PERIOD_S)
    assert np.all(gaps_s >= smallest_step_s - 1e-9), gaps_s.min()
    assert max(inclination_deg(m) for m in messages[-100:]) < 1.0


def stop_spinning(executor, spinner, context, *nodes):
    """Shut the executor and its thread down, destroy the nodes, shut the context down."""
    executor.shutdown(timeout_sec=2.0)
    spinner.join(timeout=5.0)
    for node in nodes:
        node.destroy_node()
    context.try_shutdown()


def call_calibrate(node, client, timeout_s=20.0):
    from std_srvs.srv import Trigger
    assert client.wait_for_service(timeout_sec=timeout_s), client.srv_name
    done = threading.Event()
    future = client.call_async(Trigger.Request())
    future.add_done_callback(lambda _: done.set())
    assert done.wait(timeout_s), 'no answer from ' + client.srv_name
    return future.result()


def test_remapped_name_and_namespace_give_one_node_and_its_services(install, domain_id,
                                                                    tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu
    from std_srvs.srv import Trigger
    command = [str(harness.executable(install)), '--ros-args', '--params-file',
               str(harness.share_dir(install) / 'config/imu_dcm_fusion.yaml'),
               '-p', 'sim.motion:=static', '-r', '__node:=front_imu', '-r', '__ns:=/robot']
    process = harness.NodeProcess(command, harness.node_environment(install, domain_id, tmp_path),
                                  tmp_path / 'node.log')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('graph_watcher', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        received = []
        node.create_subscription(Imu, '/robot/imu/data', received.append, 100)
        calibrate = node.create_client(Trigger, '/robot/front_imu/calibrate')
        response = call_calibrate(node, calibrate)
        assert response.success and 'gyro offset' in response.message, response.message
        harness.wait_for(lambda: len(received) >= 200, 20.0, '/robot/imu/data')
        check_stream(received)
        names = [n for n in node.get_node_names_and_namespaces() if n[0] != 'graph_watcher']
        assert names == [('front_imu', '/robot')], names
        services = dict(node.get_service_names_and_types())
        assert '/robot/front_imu/reset' in services and '/robot/front_imu/calibrate' in services
        assert process.interrupt() == 0, process.log()
    finally:
        process.stop()
        executor.shutdown(timeout_sec=1.0)
        spinner.join(timeout=2.0)
        node.destroy_node()
        context.try_shutdown()


def test_the_node_streams_and_calibrates_under_rclpy_spin(domain_id):
    from imu_dcm_fusion.ros.node import ImuDcmFusionNode
    peer = harness.Peer(domain_id)
    rclpy.init(args=['embedded'] + SIM_ARGS, domain_id=domain_id)
    node = ImuDcmFusionNode(argv=[])
    failures = []

    def spin():
        try:
            rclpy.spin(node)
        except Exception as error:  # shutdown from the test thread ends the spin
            if rclpy.ok():
                failures.append(error)
    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        assert peer.calibrate.wait_for_service(timeout_sec=20.0)
        response = peer.trigger(peer.calibrate, timeout_s=20.0)
        assert response.success and 'gyro offset' in response.message, response.message
        harness.wait_for(lambda: len(peer.imu) >= 200, 20.0, 'imu/data under rclpy.spin')
        check_stream(peer.imu)
    finally:
        rclpy.try_shutdown()
        spinner.join(timeout=5.0)
        node.destroy_node()
        peer.close()
    assert not spinner.is_alive() and not failures, failures


def test_main_loop_stops_cleanly_when_shutdown_races_a_publishing_callback(domain_id):
    """Ctrl-C shuts the context down; a timer already running then publishes into it."""
    from imu_dcm_fusion.ros import node as node_module
    context = rclpy.Context()
    rclpy.init(context=context, args=['embedded'] + SIM_ARGS, domain_id=domain_id)
    node = node_module.ImuDcmFusionNode(context=context, argv=[])

    def shutdown_then_publish():
        context.try_shutdown()
        node._publish_diagnostics()  # what the diagnostics timer does
    node.create_timer(0.2, shutdown_then_publish)
    try:
        node_module.spin(node)  # returns instead of raising RCLError
    finally:
        node.destroy_node()
        context.try_shutdown()
    assert not rclpy.ok(context=context)


def test_timers_due_after_shutdown_return_quietly(domain_id):
    """Ctrl-C shuts the context down while the executor still holds due timers.

    The ``EventsExecutor`` logs what such a timer raises as FATAL, with a
    traceback, rather than raising it from ``spin_once``: the poll's publish
    into the dead context must not raise at all.
    """
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu
    from imu_dcm_fusion.ros.node import ImuDcmFusionNode
    context = rclpy.Context()
    rclpy.init(context=context, args=['embedded'] + SIM_ARGS, domain_id=domain_id)
    node = ImuDcmFusionNode(context=context, argv=[])
    published = []
    node.create_subscription(Imu, 'imu/data', published.append, 100)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        harness.wait_for(lambda: executor.spin_once(timeout_sec=0.01) or len(published) >= 20,
                         30.0, 'imu/data before the shutdown')
        context.try_shutdown()
        ticks = [timer.callback for timer in node.timers]
        # The emulated FIFO fills on the wall clock: the poll has samples to publish.
        time.sleep(0.1)
        for tick in ticks:
            assert tick() is None
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


@pytest.mark.parametrize('executor_name', ['fastest', 'SingleThreadedExecutor'])
def test_the_main_loop_streams_and_calibrates_on_either_executor(domain_id, executor_name):
    """main()'s loop on its default (the EventsExecutor where rclpy has one) and its fallback."""
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu
    from std_srvs.srv import Trigger
    from imu_dcm_fusion.ros import node as node_module, rclpy_adapter
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    rclpy.init(context=context, args=['embedded'] + SIM_ARGS, domain_id=domain_id)
    node = node_module.ImuDcmFusionNode(context=context, argv=[])
    executor = (rclpy_adapter.fastest_executor(context) if executor_name == 'fastest'
                else SingleThreadedExecutor(context=context))
    failures = []

    def run():
        try:
            node_module.spin(node, executor)
        except Exception as error:
            failures.append(error)
    spinner = threading.Thread(target=run, daemon=True)
    spinner.start()
    # The peer has its own context and executor: the loop under test runs the node alone.
    peer_context = rclpy.Context()
    rclpy.init(context=peer_context, domain_id=domain_id)
    peer = rclpy.create_node('peer', context=peer_context)
    received = []
    peer.create_subscription(Imu, 'imu/data', received.append, 1000)
    calibrate = peer.create_client(Trigger, '/imu_dcm_fusion/calibrate')
    peer_executor = SingleThreadedExecutor(context=peer_context)
    peer_executor.add_node(peer)
    peer_spinner = threading.Thread(target=peer_executor.spin, daemon=True)
    peer_spinner.start()
    try:
        response = call_calibrate(peer, calibrate)
        assert response.success and 'gyro offset' in response.message, response.message
        harness.wait_for(lambda: len(received) >= 200, 20.0, f'imu/data on {executor_name}')
        check_stream(received)
    finally:
        context.try_shutdown()
        spinner.join(timeout=10.0)
        node.destroy_node()
        stop_spinning(peer_executor, peer_spinner, peer_context, peer)
    assert not spinner.is_alive() and not failures, failures


def test_the_node_shares_a_multithreaded_executor_with_another_node(domain_id):
    from rclpy.executors import MultiThreadedExecutor
    from sensor_msgs.msg import Imu
    from std_srvs.srv import Trigger
    from imu_dcm_fusion.ros.node import ImuDcmFusionNode
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    rclpy.init(context=context, args=['embedded'] + SIM_ARGS,
               domain_id=domain_id)
    node = ImuDcmFusionNode(context=context, argv=[])
    other = rclpy.create_node('robot_logic', context=context)
    received = []
    other.create_subscription(Imu, 'imu/data', received.append, 100)
    calibrate = other.create_client(Trigger, '/imu_dcm_fusion/calibrate')
    executor = MultiThreadedExecutor(num_threads=4, context=context)
    executor.add_node(node)
    executor.add_node(other)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        response = call_calibrate(other, calibrate)
        assert response.success and 'gyro offset' in response.message, response.message
        harness.wait_for(lambda: len(received) >= 200, 20.0, 'imu/data in the shared executor')
        check_stream(received)
    finally:
        stop_spinning(executor, spinner, context, node, other)
    assert not spinner.is_alive()


@pytest.mark.parametrize('compiled', [True, False])
def test_the_node_takes_the_compiled_filter_step_when_it_is_ready(domain_id, compiled):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu
    from imu_dcm_fusion.ros.node import ImuDcmFusionNode
    if compiled:
        pytest.importorskip('numba')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id, args=['embedded'] + SIM_BASE_ARGS + [
        '-p', f'compiled_step:={str(compiled).lower()}'])
    node = ImuDcmFusionNode(context=context, argv=[])
    other = rclpy.create_node('watcher', context=context)
    received, steps = [], []
    other.create_subscription(Imu, 'imu/data', received.append, 1000)

    def on_diagnostics(msg):
        values = {kv.key: kv.value for status in msg.status for kv in status.values}
        if 'filter step' in values:
            steps.append((values['filter step'], len(received)))
    other.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(other)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        # Compiling takes seconds (a cold numba cache) to minutes (a busy machine).
        expected = 'compiled (numba)' if compiled else 'python'
        harness.wait_for(lambda: steps and steps[-1][0] == expected, 300.0,
                         f'/diagnostics to say "filter step: {expected}"')
        assert node.pipeline.filter.compiled is compiled
        switched_at = steps[-1][1]
        harness.wait_for(lambda: len(received) >= switched_at + 200, 30.0,
                         'imu/data after the switch')
        check_stream(received[switched_at:])
        assert np.all(np.diff([harness.stamp_ns(m) for m in received]) > 0)
    finally:
        stop_spinning(executor, spinner, context, node, other)
