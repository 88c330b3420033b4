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

"""Run the installed node as ``ros2 run`` would, and talk to it from the test process.

Used by ``test/test_node.py``, ``test/test_node_faults.py`` and the node
benchmarks.  Nothing here sources a setup script: :func:`node_environment`
sets the variables ``install/setup.bash`` would set.  :func:`fuzz_handler`
runs the node's sample pipeline in this process (the test and
``benchmarks/bench_soak.py fuzz``).
"""

import fcntl
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

PACKAGE = 'imu_dcm_fusion'
REPO_ROOT = Path(__file__).resolve().parent.parent
PYTHON_DIR = f'python{sys.version_info.major}.{sys.version_info.minor}'


def build_workspace(workspace):
    """Build the package with colcon into ``workspace``; return the install prefix.

    colcon is the one next to ``sys.executable`` so that the build, and the
    installed script's shebang, use this very interpreter.
    """
    workspace = Path(workspace)
    workspace.mkdir(parents=True, exist_ok=True)
    colcon = Path(sys.executable).parent / 'colcon'
    env = dict(os.environ)
    env['PATH'] = str(Path(sys.executable).parent) + os.pathsep + env.get('PATH', '')
    result = subprocess.run(
        [str(colcon), '--log-base', str(workspace / 'log'), 'build',
         '--base-paths', str(REPO_ROOT), '--build-base', str(workspace / 'build'),
         '--install-base', str(workspace / 'install')],
        cwd=workspace, env=env, capture_output=True, text=True, timeout=300)
    if result.returncode != 0:
        raise RuntimeError(f'colcon build failed:\n{result.stdout}\n{result.stderr}')
    return workspace / 'install'


_INSTALLS = {}


def shared_install(tmp_path_factory):
    """Build once per test session, whichever test module asks first."""
    if 'install' not in _INSTALLS:
        _INSTALLS['install'] = build_workspace(tmp_path_factory.mktemp('ws'))
    return _INSTALLS['install']


def executable(install):
    """Return what ``ros2 run imu_dcm_fusion imu_dcm_fusion_node`` executes."""
    return Path(install) / PACKAGE / 'lib' / PACKAGE / 'imu_dcm_fusion_node'


def share_dir(install):
    """Return the package's installed share directory."""
    return Path(install) / PACKAGE / 'share' / PACKAGE


def node_environment(install, domain_id, ros_home=None):
    """Return the environment of a sourced workspace, isolated on ``domain_id``.

    ``ros_home`` becomes the node's ROS_HOME (its state file and logs); None
    makes a new temporary one, so that a started node never writes ~/.ros.
    """
    env = dict(os.environ)
    env['ROS_HOME'] = str(ros_home) if ros_home is not None else tempfile.mkdtemp(
        prefix='imu_dcm_fusion_ros_home_')
    prefix = Path(install) / PACKAGE
    site = prefix / 'lib' / PYTHON_DIR / 'site-packages'
    for name, value in (('AMENT_PREFIX_PATH', prefix), ('PYTHONPATH', site)):
        env[name] = str(value) + (os.pathsep + env[name] if env.get(name) else '')
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    env['RCUTILS_LOGGING_BUFFERED_STREAM'] = '0'
    return env


_DOMAIN_LOCK = []


def session_domain_id():
    """Return this process's own ROS_DOMAIN_ID (1-101), held against every other test run.

    Two runs on one machine (a developer's and a CI job's, or two
    worktrees) must not hear each other's nodes.  An id is taken by an
    exclusive lock on a file named for it, kept until the process ends; the
    search starts at one drawn from the process id.
    """
    if not _DOMAIN_LOCK:
        start = os.getpid() % 101
        for k in range(101):
            domain_id = 1 + (start + k) % 101
            path = Path(tempfile.gettempdir()) / f'imu_dcm_fusion_ros_domain_{domain_id}.lock'
            lock = open(path, 'w')
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                lock.close()
                continue
            _DOMAIN_LOCK.append((domain_id, lock))
            break
        else:
            raise RuntimeError('every ROS_DOMAIN_ID 1-101 is held by another test run')
    return _DOMAIN_LOCK[0][0]


class NodeProcess:
    """The node in its own process, output in a log file, stopped by its PID.

    Parameters
    ----------
    command : list of str
    env : dict
    log_path : pathlib.Path

    """

    def __init__(self, command, env, log_path):
        self.log_path = Path(log_path)
        self._log = open(self.log_path, 'w')
        self.process = subprocess.Popen(command, env=env, stdout=self._log,
                                        stderr=subprocess.STDOUT)

    @property
    def pid(self):
        """Process id of the node."""
        return self.process.pid

    def log(self):
        """Return everything the node printed so far (also once it is stopped)."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def wait(self, timeout_s):
        """Wait for the process to end; return its exit code."""
        return self.process.wait(timeout=timeout_s)

    def interrupt(self, timeout_s=10.0):
        """Send SIGINT (Ctrl-C) and return the exit code; kill it if it hangs."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            code = self.process.wait(timeout=timeout_s)
            if code != 0:  # pytest shows what a failed test printed
                print(f'{self.log_path.name}: exit code {code} on SIGINT; the log:\n{self.log()}')
            return code
        except subprocess.TimeoutExpired:
            # faulthandler (the EventsExecutor enables it) writes every thread's stack on SIGABRT.
            self.process.send_signal(signal.SIGABRT)
            try:
                self.process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
            print(f'{self.log_path.name}: still running {timeout_s} s after SIGINT; the log:\n'
                  f'{self.log()}')
            raise
        finally:
            self._log.close()

    def stop(self):
        """Make sure the process is gone (for cleanup after a failure)."""
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        self._log.close()


def wait_for(predicate, timeout_s, what, poll_s=0.01):
    """Poll ``predicate`` until it is true; raise ``TimeoutError`` naming ``what``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f'timed out after {timeout_s} s waiting for {what}')
        time.sleep(poll_s)


class Peer:
    """A node in the test process that feeds the node under test and records its output.

    Its executor spins on a background thread; the test publishes and
    waits from the main thread.

    Parameters
    ----------
    domain_id : int
    target : str
        Name of the node under test (for its services).

    """

    def __init__(self, domain_id, target='imu_dcm_fusion'):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import qos_profile_sensor_data, QoSProfile
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Vector3Stamped
        from sensor_msgs.msg import Imu
        from std_srvs.srv import Trigger

        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('test_peer', context=self.context)
        deep = QoSProfile(depth=100000)
        self.imu = []
        self.rpy = []
        self.diagnostics = []
        self.raw = self.node.create_publisher(Imu, 'imu/data_raw', deep)  # RELIABLE
        self.raw_best_effort = self.node.create_publisher(Imu, 'imu/data_raw',
                                                          qos_profile_sensor_data)
        self.imu_sub = self.node.create_subscription(Imu, 'imu/data', self.imu.append, deep)
        self.rpy_sub = self.node.create_subscription(
            Vector3Stamped, 'imu/rpy', self.rpy.append, deep)
        self.diag_sub = self.node.create_subscription(
            DiagnosticArray, '/diagnostics', self.diagnostics.append, QoSProfile(depth=100))
        self.calibrate = self.node.create_client(Trigger, f'/{target}/calibrate')
        self.reset = self.node.create_client(Trigger, f'/{target}/reset')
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

    def wait_connected(self, timeout_s=20.0, raw=True):
        """Wait until the node under test matched our endpoints and offers its services."""
        if raw:
            wait_for(lambda: self.raw.get_subscription_count() > 0
                     and self.raw_best_effort.get_subscription_count() > 0, timeout_s,
                     'the node to subscribe imu/data_raw')
        wait_for(lambda: self.imu_sub.get_publisher_count() > 0, timeout_s,
                 'the node to publish imu/data')
        wait_for(lambda: self.rpy_sub.get_publisher_count() > 0, timeout_s,
                 'the node to publish imu/rpy')
        for client in (self.calibrate, self.reset):
            if not client.wait_for_service(timeout_sec=timeout_s):
                raise TimeoutError(f'service {client.srv_name} not ready')
        if not self.params.wait_for_services(timeout_sec=timeout_s):
            raise TimeoutError('parameter services not ready')

    def prime(self, t_ns, timeout_s=10.0):
        """Publish a sample every 20 ms until one comes back; return how many arrived.

        Matched endpoints on this side do not prove that the node's reader
        has matched our writer yet; an answered sample does.
        """
        received = len(self.imu)
        sent = 0
        deadline = time.monotonic() + timeout_s
        while len(self.imu) == received:
            if time.monotonic() > deadline:
                raise TimeoutError('the node never answered a sample on imu/data')
            self.raw.publish(imu_message(t_ns + sent * 1_000_000, (0.0, 0.0, 0.0),
                                         (0.0, 0.0, 9.80665)))
            sent += 1
            time.sleep(0.02)
        time.sleep(0.2)  # for the answers still in flight
        return len(self.imu) - received

    def diagnostic_values(self, last=1):
        """Return the key/values of the newest of the ``last`` diagnostics, or None."""
        for array in reversed(self.diagnostics[-last:]):
            return {kv.key: kv.value for kv in array.status[0].values}
        return None

    def wait_diagnostics(self, predicate, timeout_s, what, since=None):
        """Wait for a diagnostics status whose ``(status, values)`` pass ``predicate``.

        Among the newest three received, or all from index ``since`` on.
        """
        found = []

        def check():
            for array in self.diagnostics[-3:] if since is None else self.diagnostics[since:]:
                status = array.status[0]
                values = {kv.key: kv.value for kv in status.values}
                if predicate(status, values):
                    found[:] = [(status, values)]
                    return True
            return False
        wait_for(check, timeout_s, what)
        return found[0]

    def call(self, future, timeout_s=10.0):
        """Wait for a future completed by the spin thread; return its result."""
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout_s):
            raise TimeoutError('no response')
        return future.result()

    def trigger(self, client, timeout_s=10.0):
        """Call a ``std_srvs/Trigger`` service and return the response."""
        from std_srvs.srv import Trigger
        return self.call(client.call_async(Trigger.Request()), timeout_s)

    def close(self):
        """Stop spinning and shut the context down."""
        # The spin thread must be out of its wait set before the context goes.
        self.executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=2.0)
        self.node.destroy_node()
        self.context.try_shutdown()


def send_paced(peer, messages, window=50, timeout_s=120.0):
    """Publish with at most ``window`` messages in flight, so that nothing is dropped.

    Every message must produce one ``imu/data`` output; returns those outputs.
    """
    base = len(peer.imu)
    for k, msg in enumerate(messages):
        if k - (len(peer.imu) - base) >= window:
            wait_for(lambda: k - (len(peer.imu) - base) < window, timeout_s,
                     f'imu/data to keep up (sent {k}, received {len(peer.imu) - base})')
        peer.raw.publish(msg)
    try:
        wait_for(lambda: len(peer.imu) - base >= len(messages), 10.0,
                 f'all {len(messages)} outputs')
    except TimeoutError as error:
        raise TimeoutError(f'{error} (got {len(peer.imu) - base})') from None
    return peer.imu[base:]


def imu_message(t_ns, gyro_rad_s, accel_m_s2, frame_id='imu_link'):
    """Return a ``sensor_msgs/Imu`` with REP 145 raw-data fields set."""
    from sensor_msgs.msg import Imu
    msg = Imu()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
    msg.header.frame_id = frame_id
    msg.orientation_covariance[0] = -1.0
    w, a = msg.angular_velocity, msg.linear_acceleration
    w.x, w.y, w.z = (float(v) for v in gyro_rad_s)
    a.x, a.y, a.z = (float(v) for v in accel_m_s2)
    return msg


def stamp_ns(msg):
    """Return a header stamp in integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


# Values a cheap sensor, a broken driver or a corrupted message can put in a field.
SPECIAL_FLOATS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-308, 5e-324, 0.0, -0.0,
                  1e6, -1e6, 9.80665, 300.0)


def random_imu_message(rng, t_ns, now_ns):
    """Return a ``sensor_msgs/Imu`` mixing sane values with every kind of garbage.

    Half of the messages are a plausible sample at ``t_ns``, so the filter's
    accepted path runs between the bad ones; the rest draw each field from
    :data:`SPECIAL_FLOATS` or a random magnitude, the frame_id and the stamp
    from sane, random and hostile choices (far future, nanosec >= 1e9, back
    in time, negative seconds).
    """
    from sensor_msgs.msg import Imu
    msg = Imu()
    sane = rng.random() < 0.5

    def value(typical):
        if sane or rng.random() < 0.3:
            return typical + rng.gauss(0.0, 0.05)
        if rng.random() < 0.5:
            return rng.choice(SPECIAL_FLOATS)
        return rng.choice((-1.0, 1.0)) * 10.0 ** rng.uniform(-320.0, 308.0)

    w, a = msg.angular_velocity, msg.linear_acceleration
    w.x, w.y, w.z = value(0.0), value(0.0), value(0.0)
    a.x, a.y, a.z = value(0.0), value(0.0), value(9.80665)
    o = msg.orientation
    o.w, o.x, o.y, o.z = value(1.0), value(0.0), value(0.0), value(0.0)
    for field in ('orientation_covariance', 'angular_velocity_covariance',
                  'linear_acceleration_covariance'):
        setattr(msg, field, [value(0.0) for _ in range(9)])
    msg.header.frame_id = 'imu_link' if sane or rng.random() < 0.7 else rng.choice(
        ('', 'base_link', 'IMU_LINK', 'imu_link ', '\u00e9t\u00e9', 'x' * 300))
    if sane or rng.random() < 0.5:
        stamp_ns = t_ns
    else:
        stamp_ns = rng.choice((
            t_ns, t_ns - 1_000_000, t_ns - 5_000_000, t_ns - 10 ** 10, now_ns + 10 ** 15,
            rng.randrange(-2 ** 31, 2 ** 31) * 10 ** 9, 0))
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.stamp.sec = max(-2 ** 31, min(2 ** 31 - 1, sec))
    msg.header.stamp.nanosec = nanosec if rng.random() > 0.02 else rng.randrange(
        1_000_000_000, 2 ** 32)
    return msg


def corrupt_cdr(rng, data):
    """Return ``data`` (CDR bytes) or, for about one call in ten, a damaged copy.

    The damage is what a foreign or broken writer can put on the wire: a
    truncation, another encapsulation, a frame_id length running past the
    end or missing its NUL, or random bytes overwritten.
    """
    if rng.random() >= 0.1:
        return data
    damaged = bytearray(data)
    kind = rng.randrange(5)
    if kind == 0:
        return bytes(damaged[:rng.randrange(len(damaged))])
    if kind == 1:
        damaged[1] = rng.choice((0x02, 0x03, 0x06, 0x07, 0x10, 0x11, 0xff))
    elif kind == 2:
        damaged[12:16] = rng.randrange(2 ** 32).to_bytes(4, 'little')
    elif kind == 3:
        damaged[15 + int.from_bytes(damaged[12:16], 'little')] = ord('x')  # the frame_id's NUL
    else:
        for _ in range(rng.randrange(1, 8)):
            damaged[rng.randrange(len(damaged))] = rng.randrange(256)
    return bytes(damaged)


class ListLog:
    """A logger stand-in (``info``, ``warn``) that keeps the lines."""

    def __init__(self):
        self.lines = []

    def info(self, message):
        """Keep an INFO line."""
        self.lines.append('INFO ' + message)

    def warn(self, message):
        """Keep a WARN line."""
        self.lines.append('WARN ' + message)


def fuzz_handler(count, seed=0):
    """Feed ``count`` random messages to the node's sample pipeline, in this process.

    :meth:`~imu_dcm_fusion.ros.pipeline.SamplePipeline.take_cdr` is the very
    callback the node's raw ``imu/data_raw`` subscription runs, given
    rclpy's serialisation of :func:`random_imu_message`, damaged by
    :func:`corrupt_cdr` now and then; only the node's shell and DDS are
    left out.  Every ``imu/data`` output is deserialised by rclpy and
    checked to be finite with a unit quaternion.  ``expected_frame_id`` is
    set so that the frame rule is exercised too.

    Returns
    -------
    dict
        ``values`` (the diagnostics report's key/values after the run, as
        strings), ``level``, ``outputs`` checked, ``seconds`` spent in the
        handler, ``log`` lines.

    Raises
    ------
    AssertionError
        On a published message with a non-finite field or a non-unit quaternion.

    """
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu
    from imu_dcm_fusion.core.fusion import DcmFilter
    from imu_dcm_fusion.core.filter_settings import FilterSettings
    from imu_dcm_fusion.ros.pipeline import Outputs, SamplePipeline

    checked = [0]

    def check(data):
        msg = deserialize_message(data, Imu)
        o = msg.orientation
        fields = [o.w, o.x, o.y, o.z, msg.angular_velocity.x, msg.angular_velocity.y,
                  msg.angular_velocity.z, msg.linear_acceleration.x, msg.linear_acceleration.y,
                  msg.linear_acceleration.z, *msg.orientation_covariance,
                  *msg.angular_velocity_covariance, *msg.linear_acceleration_covariance]
        assert all(math.isfinite(v) for v in fields), msg
        assert abs(o.w * o.w + o.x * o.x + o.y * o.y + o.z * o.z - 1.0) < 1e-12, o
        checked[0] += 1

    log = ListLog()
    flow = SamplePipeline(DcmFilter(FilterSettings(calibration_time=0.1)),
                          Outputs(imu=check, rpy=lambda data: None), log, time.time_ns,
                          expected_frame_id='imu_link')
    rng = random.Random(seed)
    now_ns = time.time_ns()
    t_ns = now_ns - 10 ** 9 * 3600  # an hour ago: sane stamps never reach the future rule
    handle = flow.take_cdr
    elapsed_s = 0.0
    for _ in range(count):
        t_ns += 1_000_000
        data = corrupt_cdr(rng, serialize_message(random_imu_message(rng, t_ns, now_ns)))
        start_s = time.perf_counter()
        handle(data)
        elapsed_s += time.perf_counter() - start_s
    level, _, values = flow.report(1.0, 0.0)
    return {'values': {k: str(v) for k, v in values.items()}, 'level': level,
            'outputs': checked[0], 'seconds': elapsed_s, 'log': log.lines}
