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

"""The ``imu_dcm_fusion`` node: samples in, the filter's orientation out.

Sources (parameter ``source``, read-only):

``sim``
    An emulated MPU-6050 (:mod:`imu_dcm_fusion.emulator`) in real time,
    read through the very driver path of ``mpu6050``: the node works out of
    the box without hardware.  The default.
``mpu6050``
    The chip over I2C (:mod:`imu_dcm_fusion.mpu6050`); ``mpu6050.*``
    parameters configure it.
``topic``
    ``sensor_msgs/Imu`` on ``imu/data_raw`` (sensor-data QoS); ``dt`` from
    the header stamps.

Topics (relative, remappable): ``imu/data`` (``sensor_msgs/Imu``),
``imu/rpy`` (``geometry_msgs/Vector3Stamped``, roll, pitch, yaw in rad,
Eq. 16), ``imu/data_raw`` (published by the device sources, REP 145), and
``/diagnostics``.  Services: ``~/calibrate`` and ``~/reset``
(``std_srvs/Trigger``).

Covariances (REP 145): orientation is diagonal with ``tilt_stddev_rad``
squared on roll and pitch and ``pi^2 / 3`` on yaw, the variance of a
heading uniform on the circle, since gravity says nothing about heading.
In ``topic`` mode the rate and acceleration covariances are those of the
input; the device sources fill them from ``gyro_stddev_rad_s`` and
``accel_stddev_m_s2``.

Threads: everything runs on one thread under an ``EventsExecutor`` driven
by ``spin_once`` (its ``spin()`` busy-waits and ignores SIGINT in this
rclpy); the device is polled between events every ``poll_period_s`` and
all FIFO frames are processed at once.  Only ``~/calibrate``, which answers
when its window ends, lives on a helper node spun by a default executor on
a second thread (the EventsExecutor cannot run coroutine callbacks); it
talks to the filter's thread through a locked inbox.
"""

import math
import sys
import threading
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from imu_dcm_fusion import node_support as support
from imu_dcm_fusion.fusion import Calibration, DcmFilter, FilterSettings
from imu_dcm_fusion.node_support import ParamSpec, UNKNOWN_YAW_VARIANCE_RAD2, Verdict

SOURCES = ('sim', 'mpu6050', 'topic')
SIM_MOTIONS = ('swing', 'static')

# MPU-6050 datasheet (PS-MPU-6000A rev. 3.4): gyro total RMS noise
# 0.05 deg/s at 100 Hz bandwidth, accel 400 ug/sqrt(Hz) over ~100 Hz.
MPU6050_GYRO_STDDEV_RAD_S = math.radians(0.05)
MPU6050_ACCEL_STDDEV_M_S2 = 400e-6 * 9.80665 * math.sqrt(100.0)

NODE_SPECS = (
    ParamSpec('source', 'sim', 'Where samples come from (restart to change).',
              read_only=True, choices=SOURCES),
    ParamSpec('frame_id', 'imu_link', 'frame_id of the published messages; in topic mode '
              'input with another frame_id is rejected.', read_only=True),
    ParamSpec('publish_decimation', 1, 'Publish imu/data and imu/rpy every n-th filter '
              'step (the filter still runs on every sample).', value_range=(1, 1000)),
    ParamSpec('publish_raw', True, 'Device sources: also publish the samples on '
              'imu/data_raw (REP 145).', read_only=True),
    ParamSpec('max_sample_gap_s', 0.2, 'A step between stamps above this is not integrated '
              '(samples were lost); integration resumes from the next sample.',
              value_range=(1e-4, 60.0)),
    ParamSpec('time_jump_back_s', 1.0, 'A stamp earlier than the previous one by more than '
              'this resets the filter (a bag loop, a restarted sensor); smaller steps back '
              'are skipped as out of order.', value_range=(0.0, 3600.0)),
    ParamSpec('tilt_stddev_rad', 0.05, 'Standard deviation reported for roll and pitch in '
              'orientation_covariance (yaw gets pi^2/3: unobservable without a '
              'magnetometer).', value_range=(0.0, math.pi)),
    ParamSpec('gyro_stddev_rad_s', MPU6050_GYRO_STDDEV_RAD_S, 'Device sources: gyro noise '
              'for angular_velocity_covariance (datasheet value; topic mode copies the '
              'input covariance).', value_range=(0.0, 10.0)),
    ParamSpec('accel_stddev_m_s2', MPU6050_ACCEL_STDDEV_M_S2, 'Device sources: accelerometer '
              'noise for linear_acceleration_covariance (datasheet value).',
              value_range=(0.0, 100.0)),
    ParamSpec('input_queue_depth', 100, 'Topic mode: subscription queue depth (sensor-data '
              'QoS otherwise); deep enough to ride out a scheduling hiccup at 1 kHz.',
              read_only=True, value_range=(1, 10000)),
    ParamSpec('poll_period_s', 0.005, 'Device sources: FIFO poll period; each poll '
              'processes every frame that arrived.', read_only=True,
              value_range=(0.001, 0.05)),
    ParamSpec('diagnostics_period_s', 1.0, 'Period of /diagnostics.', read_only=True,
              value_range=(0.1, 60.0)),
    ParamSpec('sim.motion', 'swing', 'Source sim: the emulated motion (swing: +-90 deg about '
              'x, y, z after 5 s at rest).', read_only=True, choices=SIM_MOTIONS),
    ParamSpec('sim.seed', 0, 'Source sim: seed of the emulated sensor noise.',
              read_only=True, value_range=(0, 2 ** 31 - 1)),
)

# Extra time a ~/calibrate call waits beyond calibration_time for samples.
CALIBRATION_MARGIN_S = 2.0
# Idle wake-up of the executor loop in topic mode, so shutdown is noticed.
IDLE_SPIN_S = 0.1
WARN_THROTTLE_S = 5.0


class StartupError(Exception):
    """The node cannot run (bad parameters, no device); the message says why."""


class _CalibrationJob:
    """A ~/calibrate call waiting for the filter thread to run its window."""

    def __init__(self):
        self.done = threading.Event()
        self.success = False
        self.message = ''

    def finish(self, success, message):
        self.success = success
        self.message = message
        self.done.set()


def _stamp_s(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def _format_vector(values, unit):
    return '[' + ', '.join(f'{v:.6f}' for v in values) + f'] {unit}'


class ImuDcmFusionNode(Node):
    """Run :class:`~imu_dcm_fusion.fusion.DcmFilter` on IMU samples and publish the result.

    Parameters
    ----------
    node_name : str
    **kwargs
        Passed to :class:`rclpy.node.Node`.

    Raises
    ------
    StartupError
        On parameters that cannot start the node or a device that does not
        answer; the message is meant for the user.

    """

    def __init__(self, node_name='imu_dcm_fusion', **kwargs):
        super().__init__(node_name, **kwargs)
        self._filter_fields = [s.name for s in self._filter_specs()]
        values = self._declare(NODE_SPECS + tuple(self._filter_specs())
                               + tuple(self._device_specs()))
        try:
            settings = support.settings_from_values(FilterSettings, values)
        except ValueError as error:
            raise StartupError(f'bad filter parameter: {error}') from None
        self._filter = DcmFilter(settings)
        self._source = values['source']
        if self._source not in SOURCES:
            raise StartupError(f'source must be one of {", ".join(SOURCES)}, '
                               f'got {self._source!r}')
        self._frame_id = values['frame_id']
        self._decimation = values['publish_decimation']
        self._decimation_count = 0
        self._gate = support.StampGate(values['max_sample_gap_s'], values['time_jump_back_s'])

        self._inputs = support.RateMeter()
        self._outputs = support.RateMeter()
        self._rejected = support.RejectionCounter()
        self._warned_s = {}
        self._time_resets = 0
        self._last_accel = (math.nan,) * 3
        self._status = self._filter.status
        self._diag_time_s = time.monotonic()

        self._calibration_lock = threading.Lock()
        self._calibration_inbox = []
        self._calibrations_running = []

        self._imu_msg = Imu()
        self._imu_msg.header.frame_id = self._frame_id
        self._rpy_msg = Vector3Stamped()
        self._rpy_msg.header.frame_id = self._frame_id
        self._set_covariances(values)

        reliable = QoSProfile(depth=10)
        self._imu_pub = self.create_publisher(Imu, 'imu/data', reliable)
        self._rpy_pub = self.create_publisher(Vector3Stamped, 'imu/rpy', reliable)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', reliable)
        self._raw_pub = None
        self._device = None
        self._poll_period_s = None
        if self._source == 'topic':
            qos = QoSProfile(history=qos_profile_sensor_data.history,
                             depth=values['input_queue_depth'],
                             reliability=qos_profile_sensor_data.reliability,
                             durability=qos_profile_sensor_data.durability)
            self.create_subscription(Imu, 'imu/data_raw', self._on_raw_msg, qos)
        else:
            self._open_device(values)

        self.create_service(Trigger, '~/reset', self._on_reset)
        self._start_calibration_service()
        self.create_timer(values['diagnostics_period_s'], self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f'source {self._source}, estimator {settings.estimator.value}, kp {settings.kp}, '
            f'ki {settings.ki}, calibrating the gyro offset over {settings.calibration_time} s: '
            'keep the IMU still')

    # -- parameters ------------------------------------------------------------------

    @staticmethod
    def _filter_specs():
        return support.dataclass_specs(FilterSettings)

    @staticmethod
    def _device_specs():
        try:
            from imu_dcm_fusion.mpu6050 import Mpu6050Settings
        except ImportError:
            return []
        return support.dataclass_specs(Mpu6050Settings, prefix='mpu6050.', read_only=True)

    def _declare(self, specs):
        self._param_names = [s.name for s in specs]
        try:
            params = self.declare_parameters(
                '', [(s.name, s.default, s.descriptor()) for s in specs])
        except Exception as error:  # rclpy raises one of several types for a bad override
            raise StartupError(f'bad parameter: {error}') from None
        return {p.name: p.value for p in params}

    def _set_covariances(self, values):
        tilt_var = values['tilt_stddev_rad'] ** 2
        m = self._imu_msg
        m.orientation_covariance = [tilt_var, 0.0, 0.0, 0.0, tilt_var, 0.0,
                                    0.0, 0.0, UNKNOWN_YAW_VARIANCE_RAD2]
        if self._source != 'topic':
            gyro_var = values['gyro_stddev_rad_s'] ** 2
            accel_var = values['accel_stddev_m_s2'] ** 2
            m.angular_velocity_covariance = [gyro_var, 0.0, 0.0, 0.0, gyro_var, 0.0,
                                             0.0, 0.0, gyro_var]
            m.linear_acceleration_covariance = [accel_var, 0.0, 0.0, 0.0, accel_var, 0.0,
                                                0.0, 0.0, accel_var]

    def _validate_parameters(self, params):
        changes = {p.name: p.value for p in params if p.name in self._filter_fields}
        if changes:
            try:
                self._filter.settings.replace(**changes)
            except ValueError as error:
                return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        changes = {p.name: p.value for p in params if p.name in self._filter_fields}
        if changes:
            self._filter.set_settings(self._filter.settings.replace(**changes))
            self.get_logger().info('filter settings: ' + ', '.join(
                f'{k}={v}' for k, v in sorted(changes.items())))
        names = {p.name for p in params}
        if 'publish_decimation' in names:
            self._decimation = self.get_parameter('publish_decimation').value
        if 'max_sample_gap_s' in names:
            self._gate.max_gap_s = self.get_parameter('max_sample_gap_s').value
        if 'time_jump_back_s' in names:
            self._gate.jump_back_s = self.get_parameter('time_jump_back_s').value
        if names & {'tilt_stddev_rad', 'gyro_stddev_rad_s', 'accel_stddev_m_s2'}:
            self._set_covariances({p.name: p.value
                                   for p in self.get_parameters(self._param_names)})

    # -- sources ---------------------------------------------------------------------

    def _open_device(self, values):
        try:
            from imu_dcm_fusion import mpu6050
        except ImportError as error:
            raise StartupError(f'source {self._source} needs the MPU-6050 driver: {error}')
        try:
            settings = support.settings_from_values(mpu6050.Mpu6050Settings, values,
                                                    prefix='mpu6050.')
        except ValueError as error:
            raise StartupError(f'bad mpu6050 parameter: {error}') from None
        where = f'I2C bus {settings.bus} at 0x{settings.address:02x}'
        try:
            if self._source == 'sim':
                from imu_dcm_fusion import emulator, simulator
                motion = (simulator.SwingMotion() if values['sim.motion'] == 'swing'
                          else simulator.StaticMotion())
                bus = emulator.Mpu6050Emulator.realtime(motion, address=settings.address,
                                                        seed=values['sim.seed'])
                device = mpu6050.Mpu6050(bus, settings, clock_s=bus.time_s)
                where = f'an emulated MPU-6050 ({values["sim.motion"]} motion)'
            else:
                device = mpu6050.Mpu6050.open(settings)
            device.configure()
            device.start_fifo()
        except (OSError, mpu6050.Mpu6050Error) as error:
            raise StartupError(f'no MPU-6050 on {where}: {error}') from None
        self._device = device
        self._device_where = where
        self._poll_period_s = values['poll_period_s']
        self._next_poll_s = time.monotonic()
        if values['publish_raw']:
            self._raw_msg = Imu()
            self._raw_msg.header.frame_id = self._frame_id
            self._raw_msg.orientation_covariance[0] = -1.0  # REP 145: no orientation
            self._raw_msg.angular_velocity_covariance = self._imu_msg.angular_velocity_covariance
            self._raw_msg.linear_acceleration_covariance = (
                self._imu_msg.linear_acceleration_covariance)
            self._raw_pub = self.create_publisher(Imu, 'imu/data_raw', QoSProfile(depth=10))
        self.get_logger().info(f'reading {where} at {settings.sample_rate_hz} Hz')

    def spin_timeout_s(self):
        """Poll the device if due; return how long the executor may wait for events."""
        if self._device is None:
            return IDLE_SPIN_S
        now = time.monotonic()
        if now >= self._next_poll_s:
            self._poll_device()
            # Fixed cadence, but never a burst of catch-up polls after a stall.
            self._next_poll_s = max(self._next_poll_s + self._poll_period_s, now)
        return max(0.0, self._next_poll_s - time.monotonic())

    def _poll_device(self):
        device = self._device
        batch = device.poll()
        if batch.lost:
            self._rejected['lost in the FIFO'] += batch.lost
        if not len(batch):
            return
        # Device times are on the driver's monotonic clock; shift them onto ROS time.
        offset_ns = self.get_clock().now().nanoseconds - round(device.clock_s() * 1e9)
        raw_pub = self._raw_pub
        for t_s, gyro, accel in zip(batch.time_s.tolist(), batch.gyro_rad_s.tolist(),
                                    batch.accel_m_s2.tolist()):
            ns = round(t_s * 1e9) + offset_ns
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            self._inputs.total += 1
            if raw_pub is not None:
                raw = self._raw_msg
                raw.header.stamp = stamp
                av, la = raw.angular_velocity, raw.linear_acceleration
                av.x, av.y, av.z = gyro
                la.x, la.y, la.z = accel
                raw_pub.publish(raw)
            self._process(t_s, stamp, gyro, accel)

    def _on_raw_msg(self, msg):
        self._inputs.total += 1
        if msg.header.frame_id != self._frame_id:
            self._reject(f'frame_id {msg.header.frame_id!r} is not {self._frame_id!r}')
            return
        w, a = msg.angular_velocity, msg.linear_acceleration
        out = self._imu_msg
        out.angular_velocity_covariance = msg.angular_velocity_covariance
        out.linear_acceleration_covariance = msg.linear_acceleration_covariance
        stamp = msg.header.stamp
        self._process(_stamp_s(stamp), stamp, (w.x, w.y, w.z), (a.x, a.y, a.z))

    # -- the filter step -------------------------------------------------------------

    def _reject(self, reason):
        self._rejected[reason] += 1
        # rclpy's own throttle inspects the caller's frame on every call
        # (~0.3 ms): too dear per sample at 1 kHz, so throttle here.
        now_s = time.monotonic()
        if now_s - self._warned_s.get(reason, -math.inf) >= WARN_THROTTLE_S:
            self._warned_s[reason] = now_s
            self.get_logger().warn(f'input rejected: {reason} '
                                   f'({self._rejected[reason]} so far)')

    def _process(self, t_s, stamp, gyro, accel):
        isfinite = math.isfinite
        if not (isfinite(gyro[0]) and isfinite(gyro[1]) and isfinite(gyro[2])
                and isfinite(accel[0]) and isfinite(accel[1]) and isfinite(accel[2])
                and isfinite(t_s)):
            self._reject('non-finite input')
            return
        verdict, dt_s = self._gate.check(t_s)
        if verdict is not Verdict.OK:
            if verdict is Verdict.JUMP_BACK:
                self._time_resets += 1
                self._reject(verdict.value + ': filter reset')
                self._filter.reset()
            elif verdict is not Verdict.FIRST:
                self._reject(verdict.value)
                return
        if self._calibration_inbox:
            self._begin_calibrations()
        estimate = self._filter.update(gyro, accel, dt_s)
        status = estimate.status
        if status.rejected:
            self._reject(status.rejected)
        if self._calibrations_running and not status.calibrating:
            self._finish_calibrations(status)
        self._status = status
        self._last_accel = accel
        self._decimation_count += 1
        if self._decimation_count < self._decimation:
            return
        self._decimation_count = 0
        m = self._imu_msg
        m.header.stamp = stamp
        o = m.orientation
        o.w, o.x, o.y, o.z = estimate.quaternion_wxyz
        off = status.gyro_offset_rad_s
        av, la = m.angular_velocity, m.linear_acceleration
        av.x, av.y, av.z = gyro[0] - off[0], gyro[1] - off[1], gyro[2] - off[2]
        la.x, la.y, la.z = accel
        self._imu_pub.publish(m)
        r = self._rpy_msg
        r.header.stamp = stamp
        v = r.vector
        v.x, v.y, v.z = estimate.euler_rad
        self._rpy_pub.publish(r)
        self._outputs.total += 1

    # -- services --------------------------------------------------------------------

    def _on_reset(self, request, response):
        self._filter.reset()
        self._gate.reset()
        cal_s = self._filter.settings.calibration_time
        response.success = True
        response.message = ('orientation, gyro offset and integral cleared'
                            + (f'; calibrating over the next {cal_s} s: keep the IMU still'
                               if cal_s > 0 else ''))
        self.get_logger().info('reset: ' + response.message)
        return response

    def _start_calibration_service(self):
        # A default executor on its own thread may block in the callback
        # while the window runs, without stalling the filter thread.
        self._service_node = Node(self.get_name() + '_calibration', namespace=self.get_namespace(),
                                  context=self.context, start_parameter_services=False,
                                  enable_rosout=False)
        self._service_node.create_service(Trigger, self.resolve_service_name('~/calibrate'),
                                          self._on_calibrate)
        self._service_executor = SingleThreadedExecutor(context=self.context)
        self._service_executor.add_node(self._service_node)
        self._service_thread = threading.Thread(target=self._spin_services, daemon=True,
                                                name='calibrate service')
        self._service_thread.start()

    def _spin_services(self):
        try:
            self._service_executor.spin()
        except ExternalShutdownException:
            pass

    def _on_calibrate(self, request, response):
        cal_s = self._filter.settings.calibration_time
        if cal_s <= 0.0:
            response.success = False
            response.message = 'calibration_time is 0 (calibration off): set it above 0 first'
            return response
        job = _CalibrationJob()
        with self._calibration_lock:
            self._calibration_inbox.append(job)
        if not job.done.wait(cal_s + CALIBRATION_MARGIN_S):
            with self._calibration_lock:
                if job in self._calibration_inbox:
                    self._calibration_inbox.remove(job)
            job.finish(False, f'no result within {cal_s + CALIBRATION_MARGIN_S:.1f} s: '
                       'are IMU samples arriving?')
        response.success = job.success
        response.message = job.message
        return response

    def _begin_calibrations(self):
        with self._calibration_lock:
            jobs, self._calibration_inbox = self._calibration_inbox, []
        self._filter.start_calibration()
        self._calibrations_running.extend(jobs)
        self.get_logger().info(f'calibrating the gyro offset over '
                               f'{self._filter.settings.calibration_time} s: keep the IMU still')

    def _finish_calibrations(self, status):
        offset = _format_vector(status.gyro_offset_rad_s, 'rad/s')
        if status.calibration is Calibration.DONE:
            success, message = True, f'gyro offset {offset}'
            self.get_logger().info('calibration done: ' + message)
        else:
            success, message = False, (f'calibration {status.calibration.value}: the IMU moved '
                                       f'during the window; kept the offset {offset}')
            self.get_logger().warn(message)
        for job in self._calibrations_running:
            job.finish(success, message)
        self._calibrations_running = []

    # -- diagnostics -----------------------------------------------------------------

    def _publish_diagnostics(self):
        now_s = time.monotonic()
        elapsed_s = now_s - self._diag_time_s
        self._diag_time_s = now_s
        input_hz = self._inputs.rate_hz(elapsed_s)
        output_hz = self._outputs.rate_hz(elapsed_s)
        fresh = self._rejected.new_since_report()
        status = self._status
        settings = self._filter.settings
        level, summary = DiagnosticStatus.OK, 'running'
        if input_hz == 0.0:
            level, summary = DiagnosticStatus.WARN, 'no input samples'
        elif status.calibrating:
            level, summary = DiagnosticStatus.WARN, 'calibrating the gyro offset'
        elif status.calibration is Calibration.MOVING:
            level, summary = DiagnosticStatus.WARN, 'calibration aborted: the IMU moved'
        elif fresh:
            level, summary = DiagnosticStatus.WARN, 'inputs rejected: ' + ', '.join(
                f'{reason} x{n}' for reason, n in sorted(fresh.items()))
        values = {
            'source': self._source,
            'estimator': settings.estimator.value,
            'kp': settings.kp,
            'ki': settings.ki,
            'initialized': status.initialized,
            'calibration': status.calibration.value,
            'gyro offset (rad/s)': _format_vector(status.gyro_offset_rad_s, ''),
            'PI integral (s)': _format_vector(status.integral, ''),
            'input rate (Hz)': f'{input_hz:.1f}',
            'output rate (Hz)': f'{output_hz:.1f}',
            'inputs': self._inputs.total,
            'outputs': self._outputs.total,
            'time resets': self._time_resets,
            'accel norm (m/s^2)': f'{math.sqrt(sum(a * a for a in self._last_accel)):.3f}',
            'rejected total': sum(self._rejected.values()),
        }
        values.update({f'rejected: {reason}': n for reason, n in sorted(self._rejected.items())})
        hardware_id = self._frame_id
        if self._device is not None:
            hardware_id = self._device_where
            for key, value in self._device.diagnostics().items():
                values[f'device {key}'] = value
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [DiagnosticStatus(
            level=level, name=f'{self.get_name()}: orientation filter', message=summary,
            hardware_id=hardware_id,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])]
        self._diag_pub.publish(msg)

    # -- lifecycle -------------------------------------------------------------------

    def destroy_node(self):
        """Release the device, answer waiting ~/calibrate calls, stop the helper thread."""
        with self._calibration_lock:
            jobs = self._calibration_inbox + self._calibrations_running
            self._calibration_inbox, self._calibrations_running = [], []
        for job in jobs:
            job.finish(False, 'node shutting down')
        self._service_executor.shutdown(timeout_sec=1.0)
        self._service_thread.join(timeout=2.0)
        self._service_node.destroy_node()
        if self._device is not None:
            self._device.close()
        return super().destroy_node()


def spin(node):
    """Run the node until shutdown: the EventsExecutor driven by ``spin_once``.

    ``EventsExecutor.spin()`` busy-waits and ignores SIGINT in this rclpy,
    while ``spin_once`` with a timeout sleeps until the next event; the
    timeout is also the device's poll cadence.
    """
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=node.spin_timeout_s())
    finally:
        executor.remove_node(node)
        executor.shutdown()


def main(args=None):
    """Entry point of ``ros2 run imu_dcm_fusion imu_dcm_fusion_node``; returns the exit code."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = ImuDcmFusionNode()
        spin(node)
    except StartupError as error:
        rclpy.logging.get_logger('imu_dcm_fusion').error(str(error))
        code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
