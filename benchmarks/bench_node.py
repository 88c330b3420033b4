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

"""CPU, message loss and latency of the installed node next to a bare relay.

Usage::

    python benchmarks/bench_node.py [--rates 200 1000] [--seconds 10]
    python benchmarks/bench_node.py callback

Builds the package with colcon into a temporary workspace, then for each
input rate runs (a) a bare relay on rclpy's default executor, (b) the
node with ``source:=topic`` and (c) the same node on the
``SingleThreadedExecutor`` its ``main()`` falls back to where rclpy has no
``EventsExecutor``, each in its own process, fed from this process
with ``sensor_msgs/Imu`` at the rate.  Reported per run: CPU of the
process under test (``/proc/PID/stat`` user + system time over the
measurement window, as a share of one core), messages lost, and the
end-to-end latency p50/p99 (receive time minus the stamp set at publish).
The done-when of the node issue: at 1 kHz no loss and CPU <= 0.7x relay.

``--mag-hz F`` also publishes a constant ``sensor_msgs/MagneticField`` on
``imu/mag`` at F Hz (F at most the IMU rate; the relay does not subscribe to
it), so that the node runs its heading term: the 9-axis cost next to the
same relay.

``python benchmarks/bench_node.py relay`` is the relay itself.

``python benchmarks/bench_node.py callback`` times, in this process, the
node's own work per message: its raw ``imu/data_raw`` callback on
serialised samples (decoding, input checks, the filter step, encoding and
writing ``imu/data`` with no reader), the filter step alone, each with the
Python and (numba installed) the compiled step, and, as the peer, rclpy's
deserialisation and serialisation of the same ``Imu``: the conversion the
raw path leaves out.
"""

import argparse
import math
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test'))
import node_harness as harness  # noqa: E402

WARMUP_S = 2.0
# The node's main() on the stable executor it falls back to without the EventsExecutor.
NODE_ON_STABLE = 'node, SingleThreadedExecutor'
STABLE_MAIN = ('import sys; from rclpy.executors import SingleThreadedExecutor; '
               'from imu_dcm_fusion.ros import node; '
               'sys.exit(node.main(executor_type=SingleThreadedExecutor))')
CLOCK_TICKS_HZ = os.sysconf('SC_CLK_TCK')


def run_relay():
    """Republish imu/data_raw on imu/data: the cheapest rclpy node doing the same I/O."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import qos_profile_sensor_data, QoSProfile
    from sensor_msgs.msg import Imu

    rclpy.init()
    node = rclpy.create_node('imu_dcm_fusion')
    pub = node.create_publisher(Imu, 'imu/data', QoSProfile(depth=10))
    node.create_subscription(Imu, 'imu/data_raw', pub.publish, qos_profile_sensor_data)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def time_callback(count=20000, repeats=5):
    """Print the per-message cost of the node's callback next to rclpy's conversions."""
    import rclpy
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu
    sys.path.insert(0, str(harness.REPO_ROOT))
    from imu_dcm_fusion.core import fusion
    from imu_dcm_fusion.ros.node import ImuDcmFusionNode
    from bench_batch import best_time_s

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    # A benchmark keeps no gyro offset; the compiled step is taken below, not on a thread.
    rclpy.init(context=context, domain_id=harness.session_domain_id(),
               args=['bench', '--ros-args', '-p', 'source:=topic', '-p', 'calibration_time:=0.1',
                     '-p', "state_file:=''", '-p', 'compiled_step:=false'])
    node = ImuDcmFusionNode(context=context, argv=[])
    node._readers['imu/data'] = 1  # as if read: the output is encoded and written
    t0_ns = time.time_ns() - 3600 * 10 ** 9
    gyro, accel = (0.001, -0.002, 0.003), (0.1, -0.2, 9.8)
    messages = [harness.imu_message(t0_ns + k * 1_000_000, gyro, accel)
                for k in range(count * (2 * repeats + 1))]
    data = [serialize_message(m) for m in messages]
    batches = iter([data[k * count:(k + 1) * count] for k in range(2 * repeats + 1)])
    for d in next(batches):  # calibration and warm-up
        node.pipeline.take_cdr(d)

    def callback():
        for d in next(batches):
            node.pipeline.take_cdr(d)

    def filter_step():
        for _ in range(count):
            node.pipeline.filter.update(gyro, accel, 0.001)

    def rclpy_conversions():
        for m, d in zip(messages[:count], data[:count]):
            deserialize_message(d, Imu)
            serialize_message(m)

    def timed(f):
        return 1e6 * best_time_s(f, (), repeats) / count

    try:
        figures = {name: timed(f) for name, f in (
            ('node callback (raw), Python step', callback),
            ('filter step alone, Python', filter_step),
            ('rclpy deserialize + serialize', rclpy_conversions))}
        step = fusion.compiled_step()
        if step is not None:
            node.pipeline.filter.use_compiled_step(step)
            figures['node callback (raw), compiled step'] = timed(callback)
            figures['filter step alone, compiled'] = timed(filter_step)
    finally:
        node.destroy_node()
        context.try_shutdown()
    for name, us in figures.items():
        print(f'{name:<36} {us:7.2f} us per message')
    ratio = figures['rclpy deserialize + serialize'] / figures['node callback (raw), Python step']
    print(f'rclpy conversions / node callback (Python step) = {ratio:.2f}')
    return 0


def cpu_seconds(pid):
    """Return user + system CPU time of a process, s."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_HZ


def measure(process, rate_hz, seconds, domain_id, settled=None, mag_hz=0.0):
    """Feed ``process`` at ``rate_hz`` for ``seconds`` after a warm-up; return the figures.

    With ``mag_hz`` > 0 a field sample goes to ``imu/mag`` with every
    ``rate_hz / mag_hz``-th IMU sample.

    ``settled(values)``, if given, is asked of each ``/diagnostics`` entry's
    values before feeding starts: the node's compiled step must be in use
    (its compiling would count in the window otherwise).
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import Imu, MagneticField

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('bench_driver', context=context)
    received = []

    def on_output(msg):
        received.append((harness.stamp_ns(msg), time.time_ns()))

    pub = node.create_publisher(Imu, 'imu/data_raw', QoSProfile(depth=1000))
    mag_pub = node.create_publisher(MagneticField, 'imu/mag', QoSProfile(depth=1000))
    mag_every = max(1, round(rate_hz / mag_hz)) if mag_hz > 0.0 else 0
    field = MagneticField()
    field.header.frame_id = 'imu_link'
    # About the earth's field at mid latitudes, tesla, body frame of a level sensor.
    field.magnetic_field.x, field.magnetic_field.y, field.magnetic_field.z = 2e-5, 0.0, -4e-5
    sub = node.create_subscription(Imu, 'imu/data', on_output, QoSProfile(depth=100000))
    ready = []

    def on_diagnostics(msg):
        ready.extend(settled({kv.key: kv.value for kv in status.values})
                     for status in msg.status)
    if settled is not None:
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    harness.wait_for(lambda: pub.get_subscription_count() and sub.get_publisher_count(),
                     30.0, 'the process under test to connect')
    settle_by_s = time.monotonic() + 300.0  # a cold numba cache on a busy machine
    while settled is not None and not any(ready):
        if time.monotonic() > settle_by_s:
            raise TimeoutError('the node under test did not settle within 300 s')
        executor.spin_once(timeout_sec=0.1)
    window = {}
    done = threading.Event()

    def publish():
        period_s = 1.0 / rate_hz
        total = int((WARMUP_S + seconds) * rate_hz)
        start_s = time.monotonic()
        msg = harness.imu_message(0, (0.001, -0.002, 0.003), (0.1, -0.2, 9.8))
        for k in range(total):
            delay_s = start_s + k * period_s - time.monotonic()
            if delay_s > 0:
                time.sleep(delay_s)
            if k == int(WARMUP_S * rate_hz):
                window['first_ns'] = time.time_ns()
                window['cpu0_s'] = cpu_seconds(process.pid)
                window['t0_s'] = time.monotonic()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(),
                                                                    1_000_000_000)
            pub.publish(msg)
            if mag_every and k % mag_every == 0:
                field.header.stamp = msg.header.stamp
                mag_pub.publish(field)
        window['cpu1_s'] = cpu_seconds(process.pid)
        window['t1_s'] = time.monotonic()
        window['sent'] = total - int(WARMUP_S * rate_hz)
        done.set()

    feeder = threading.Thread(target=publish, daemon=True)
    feeder.start()
    while not done.is_set():
        executor.spin_once(timeout_sec=0.05)
    quiet_until = time.monotonic() + 0.5  # let the last messages arrive
    while time.monotonic() < quiet_until:
        executor.spin_once(timeout_sec=0.05)
    feeder.join()
    executor.shutdown()
    node.destroy_node()
    context.try_shutdown()

    in_window = [(s, r) for s, r in received if s >= window['first_ns']]
    latency_ms = sorted((r - s) * 1e-6 for s, r in in_window)

    def percentile(p):
        if not latency_ms:
            return math.nan
        return latency_ms[min(len(latency_ms) - 1, int(p / 100.0 * len(latency_ms)))]

    return {
        'cpu': (window['cpu1_s'] - window['cpu0_s']) / (window['t1_s'] - window['t0_s']),
        'lost': window['sent'] - len(in_window),
        'sent': window['sent'],
        'p50_ms': percentile(50),
        'p99_ms': percentile(99),
    }


def main(argv=None):
    """Run the benchmark and print one table row per (rate, process)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('mode', nargs='?', choices=('bench', 'relay', 'callback'),
                        default='bench')
    parser.add_argument('--rates', type=float, nargs='+', default=[200.0, 1000.0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--python-step', action='store_true',
                        help='run the node with compiled_step false: no compiling to wait for '
                             '(minutes on a busy machine with a cold numba cache)')
    parser.add_argument('--mag-hz', type=float, default=0.0,
                        help='also publish a field on imu/mag at this rate, Hz (0: none)')
    args = parser.parse_args(argv)
    if args.mode == 'relay':
        return run_relay()
    if args.mode == 'callback':
        return time_callback()

    domain_id = harness.session_domain_id()
    with tempfile.TemporaryDirectory(prefix='bench_node_') as tmp:
        install = harness.build_workspace(Path(tmp) / 'ws')
        env = harness.node_environment(install, domain_id)
        params = str(harness.share_dir(install) / 'config' / 'imu_dcm_fusion.yaml')
        node_args = ['--ros-args', '--params-file', params, '-p', 'source:=topic']
        if args.python_step:
            node_args += ['-p', 'compiled_step:=false']
        commands = {
            'relay (default executor)': [sys.executable, __file__, 'relay'],
            'imu_dcm_fusion node': [str(harness.executable(install))] + node_args,
            NODE_ON_STABLE: [sys.executable, '-c', STABLE_MAIN] + node_args,
        }

        def settled(values):
            return values.get('filter step', 'compiling') != 'compiling'
        settled_by = {'relay (default executor)': None, 'imu_dcm_fusion node': settled,
                      NODE_ON_STABLE: settled}
        print(f'{"rate Hz":>8} {"process":<26} {"CPU %":>6} {"lost":>10} '
              f'{"p50 ms":>7} {"p99 ms":>7}')
        results = {}
        for rate_hz in args.rates:
            for name, command in commands.items():
                settled = settled_by[name]
                process = harness.NodeProcess(command, env, Path(tmp) / 'process.log')
                try:
                    r = measure(process, rate_hz, args.seconds, domain_id, settled,
                                min(args.mag_hz, rate_hz))
                    code = process.interrupt()
                finally:
                    process.stop()
                results[rate_hz, name] = r
                print(f'{rate_hz:8.0f} {name:<26} {100 * r["cpu"]:6.1f} '
                      f'{r["lost"]:>4}/{r["sent"]:<5} {r["p50_ms"]:7.3f} {r["p99_ms"]:7.3f}'
                      + ('' if code == 0 else f'  (exit code {code})'), flush=True)
            relay_r = results[rate_hz, 'relay (default executor)']
            for name in ('imu_dcm_fusion node', NODE_ON_STABLE):
                ratio = results[rate_hz, name]['cpu'] / relay_r['cpu']
                print(f'{"":8} {name} CPU / relay CPU = {ratio:.2f}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
