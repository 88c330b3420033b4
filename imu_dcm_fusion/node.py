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
    the box without hardware.  The default.  Its gyro has a zero-rate
    offset (``sim.gyro_offset_deg_s``) for the calibration to remove.
    ``sim.fault_*`` parameters inject the faults of a long cable (bus
    errors, a device that drops off the bus) and of a USB-I2C adapter
    pulled out at run time.
``mpu6050``
    The chip over I2C (:mod:`imu_dcm_fusion.mpu6050`); ``mpu6050.*``
    parameters configure it.  A bus whose adapter vanished is re-opened
    by the driver's back-off.
``topic``
    ``sensor_msgs/Imu`` on ``imu/data_raw``; ``dt`` from the header stamps.

Topics (relative, remappable): ``imu/data`` (``sensor_msgs/Imu``),
``imu/rpy`` (``geometry_msgs/Vector3Stamped``, roll, pitch, yaw in rad,
Eq. 16), ``imu/data_raw`` (published by the device sources, REP 145), and
``/diagnostics``.  Services: ``~/calibrate`` and ``~/reset``
(``std_srvs/Trigger``).

QoS: the subscription asks for the weakest policies (BEST_EFFORT,
VOLATILE, KEEP_LAST ``input_queue_depth``), so a RELIABLE and a
BEST_EFFORT publisher, volatile or transient-local, both match: a QoS
mismatch can never silence the input.  Publishers are RELIABLE, VOLATILE,
KEEP_LAST 10 (REP 2003), which reliable and best-effort subscribers both
match; a subscriber asking for more (TRANSIENT_LOCAL, say) is counted on
``/diagnostics`` with the policy that failed.

Input rules (each refused sample is counted by reason on ``/diagnostics``
with a throttled warning, never integrated; ``inputs = accepted + rejected
total`` always holds): bytes that are not a CDR ``sensor_msgs/Imu`` (the
subscription is raw, see :mod:`imu_dcm_fusion.cdr`); a ``frame_id`` other
than ``expected_frame_id`` (when set: by default any frame_id is taken and
the outputs carry the input's, unless ``frame_id`` is set); a stamp with
``nanosec >= 1e9``; a stamp more than ``future_stamp_tolerance_s`` ahead of
the node's clock plus the publisher clock's offset (topic mode; the offset
of a publisher clock consistently ahead or behind is learnt from a short
run of consistent stamps, :class:`~imu_dcm_fusion.node_support.PublisherClock`,
with one WARN naming it);
NaN or Inf in a rate or acceleration; readings beyond the filter's
``max_gyro_rad_s`` / ``max_accel_m_s2``; a duplicate or out-of-order stamp;
a step above the filter's ``max_dt_s`` (a gap: the sample re-anchors the
time base and integration resumes from it).  A jump back by more than
``time_jump_back_s`` resets the filter (counted as a time reset).  Accepted
with a caveat, and counted: an accelerometer without a gravity direction
(free fall) or at full scale (the gyro alone is integrated until gravity
returns); a gyro at full scale (device sources); a non-finite input
covariance (published as unknown, all zeros); a zero stamp (a publisher
that never sets them: the receive time is used, one WARN).  The input's ``orientation``
and its covariance are not read.  Inputs that never arrived (DDS drops
what a full queue cannot hold without a word) are estimated from the steps
between stamps (:class:`~imu_dcm_fusion.input_checks.MissingInputEstimate`)
and reported, and so are inputs that look like other units than REP 103's
(:class:`~imu_dcm_fusion.input_checks.UnitsCheck`: an accelerometer in g or
milli-g, a gyro in deg/s); they are used as they come, never rescaled by
guess.

Exit codes: 0 clean shutdown; 1 an unexpected error (Python's code for an
uncaught exception, with its traceback); 2 bad parameters or command line
(a broken ``--params-file``, an unknown name given to this node, a wrong
type, a value out of range), named with where it came from (an unknown name
in a ``/**`` section, which serves every node, is a warning); 3 no MPU-6050
answering on the bus (unless ``wait_for_device``: then the node waits for
it); 4 a device that answers with the wrong WHO_AM_I.

Covariances (REP 145): orientation is diagonal with ``tilt_stddev_rad``
squared on roll and pitch and ``pi^2 / 3`` on yaw, the variance of a
heading uniform on the circle, since gravity says nothing about heading.
In ``topic`` mode the rate and acceleration covariances are those of the
input; the device sources fill them from ``gyro_stddev_rad_s`` and
``accel_stddev_m_s2``.  Nothing is published before the first gravity
direction sets roll and pitch.

Executors: one node, every callback in its default (mutually exclusive)
callback group, so it runs under any executor: ``rclpy.spin(node)``, a
``MultiThreadedExecutor`` shared with other nodes, or :func:`main`'s own
loop (the default of ``ros2 run``: an ``EventsExecutor`` driven by
``spin_once``, the cheapest per message).  The device is read on a timer
every ``poll_period_s``, all FIFO frames at once.  ``~/calibrate``, which
answers when its window ends, is a :class:`DeferredService`: its requests
are taken on a timer and answered from the filter step, so no thread
waits and no second node is needed.
"""

import functools
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
import rclpy
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSPolicyKind, QoSProfile
from rclpy.qos import qos_profile_services_default, ReliabilityPolicy
from rclpy.service import Service
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from imu_dcm_fusion import cdr
from imu_dcm_fusion import input_checks
from imu_dcm_fusion import node_support as support
from imu_dcm_fusion.fusion import Calibration, DcmFilter, FilterSettings, GYRO_ONLY_REASONS
from imu_dcm_fusion.node_support import ParamSpec, UNKNOWN_YAW_VARIANCE_RAD2, Verdict

SOURCES = ('sim', 'mpu6050', 'topic')
SIM_MOTIONS = ('swing', 'static')

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_PARAMETERS = 2
EXIT_NO_DEVICE = 3
EXIT_WRONG_DEVICE = 4

# MPU-6050 datasheet (PS-MPU-6000A rev. 3.4): gyro total RMS noise
# 0.05 deg/s at 100 Hz bandwidth, accel 400 ug/sqrt(Hz) over ~100 Hz.
MPU6050_GYRO_STDDEV_RAD_S = math.radians(0.05)
MPU6050_ACCEL_STDDEV_M_S2 = 400e-6 * 9.80665 * math.sqrt(100.0)

NODE_SPECS = (
    ParamSpec('source', 'sim', 'Where samples come from (restart to change).',
              read_only=True, choices=SOURCES),
    ParamSpec('frame_id', '', 'frame_id of the published messages; empty: the input\'s '
              '(topic mode) or imu_link (device sources).', read_only=True),
    ParamSpec('expected_frame_id', '', 'Topic mode: input with another frame_id is '
              'rejected; empty accepts any frame_id.', read_only=True),
    ParamSpec('publish_decimation', 1, 'Publish imu/data and imu/rpy every n-th filter '
              'step (the filter still runs on every sample).', value_range=(1, 1000)),
    ParamSpec('publish_raw', True, 'Device sources: also publish the samples on '
              'imu/data_raw (REP 145).', read_only=True),
    ParamSpec('time_jump_back_s', 1.0, 'A stamp earlier than the previous one by more than '
              'this resets the filter (a bag loop, a restarted sensor); smaller steps back '
              'are skipped as out of order.  Gaps forward are the filter\'s max_dt_s.',
              value_range=(0.0, 3600.0)),
    ParamSpec('future_stamp_tolerance_s', 1.0, 'Topic mode: a stamp further than this ahead '
              'of the node\'s clock (plus the publisher clock offset, learnt from a run of '
              'consistent stamps) is rejected and does not become the time reference; '
              '0 = no check.', value_range=(0.0, 1e6)),
    ParamSpec('max_input_rate_hz', 2000.0, 'An input rate above this is reported on '
              '/diagnostics as an overload (WARN); 0 = no ceiling.  The executor thread\'s '
              'load is watched regardless.', value_range=(0.0, 1e6)),
    ParamSpec('recalibrate_on_reconnect', False, 'Device sources: calibrate the gyro offset '
              'again when the device comes back after a loss (keep it still then).'),
    ParamSpec('wait_for_device', False, 'Device sources: when the MPU-6050 does not answer '
              'at start (or /dev/i2c-N is missing), keep trying with back-off, ERROR on '
              '/diagnostics meanwhile, instead of exiting with code 3.  A wrong WHO_AM_I at '
              'start still exits (code 4).', read_only=True),
    ParamSpec('tilt_stddev_rad', 0.05, 'Standard deviation reported for roll and pitch in '
              'orientation_covariance (yaw gets pi^2/3: unobservable without a '
              'magnetometer).', value_range=(0.0, math.pi)),
    ParamSpec('gyro_stddev_rad_s', MPU6050_GYRO_STDDEV_RAD_S, 'Device sources: gyro noise '
              'for angular_velocity_covariance (datasheet value; topic mode copies the '
              'input covariance).', value_range=(0.0, 10.0)),
    ParamSpec('accel_stddev_m_s2', MPU6050_ACCEL_STDDEV_M_S2, 'Device sources: accelerometer '
              'noise for linear_acceleration_covariance (datasheet value).',
              value_range=(0.0, 100.0)),
    ParamSpec('input_queue_depth', 1000, 'Topic mode: subscription queue depth (BEST_EFFORT, '
              'VOLATILE): 1 s at 1 kHz, so that a stall of publisher or node and the '
              'catch-up burst after it lose nothing.',
              read_only=True, value_range=(1, 10000)),
    ParamSpec('poll_period_s', 0.005, 'Device sources: FIFO poll period; each poll '
              'processes every frame that arrived.', read_only=True,
              value_range=(0.001, 0.05)),
    ParamSpec('diagnostics_period_s', 1.0, 'Period of /diagnostics.', read_only=True,
              value_range=(0.1, 60.0)),
    ParamSpec('sim.motion', 'swing', 'Source sim: the emulated motion (swing: +-90 deg about '
              'x, y, z after 5 s at rest).', read_only=True, choices=SIM_MOTIONS),
    ParamSpec('sim.seed', 0, 'Source sim: seed of the emulated sensor noise and faults.',
              read_only=True, value_range=(0, 2 ** 31 - 1)),
    ParamSpec('sim.who_am_i', 0x68, 'Source sim: what the emulated chip\'s WHO_AM_I reads '
              '(104 = 0x68, an MPU-6050; anything else tests the wrong-device exit).',
              read_only=True, value_range=(0, 255)),
    ParamSpec('sim.fault_error_probability', 0.0, 'Source sim: chance that an I2C transfer '
              'fails (EIO or EREMOTEIO), from the start of streaming.',
              value_range=(0.0, 1.0)),
    ParamSpec('sim.gyro_offset_deg_s', [2.5, -1.8, 1.2], 'Source sim: the emulated gyro\'s '
              'zero-rate offset about x, y, z, deg/s (a typical MPU-6050; the datasheet '
              'allows +-20), which the calibration estimates.', read_only=True),
    ParamSpec('sim.fault_disconnected', False, 'Source sim: true takes the emulated device '
              'off the bus (every transfer fails); false puts it back at power-on reset, '
              'as a re-plugged chip.'),
    ParamSpec('sim.fault_adapter_unplugged', False, 'Source sim: true pulls the emulated '
              'USB-I2C adapter (every transfer fails with ENODEV, the bus cannot be '
              'opened); false plugs it back, chip at power-on reset: only a re-opened bus '
              'works.'),
)
SIM_FAULTS = ('sim.fault_error_probability', 'sim.fault_disconnected',
              'sim.fault_adapter_unplugged')

DEVICE_FRAME_ID = 'imu_link'
ZERO_STAMP = 'zero stamp: receive time used'
# Distinct input frame_ids kept (for /diagnostics and the encoders).
MAX_FRAME_IDS_REPORTED = 8
# Extra time a ~/calibrate call waits beyond calibration_time for samples.
CALIBRATION_MARGIN_S = 2.0
# Idle wake-up of main()'s executor loop, so that shutdown is noticed.
IDLE_SPIN_S = 0.1
# How often ~/calibrate requests are taken and overdue ones answered, s.
SERVICE_POLL_S = 0.05
WARN_THROTTLE_S = 5.0
NO_COVARIANCE = (0.0,) * 9  # REP 145: unknown
# imu/data_raw of the device sources: identity, covariance -1 (REP 145: no orientation).
NO_ORIENTATION = (0.0, 0.0, 0.0, 1.0, -1.0) + (0.0,) * 8


class StartupError(Exception):
    """The node cannot run; the message says why, ``exit_code`` says it to scripts."""

    def __init__(self, message, exit_code):
        super().__init__(message)
        self.exit_code = exit_code


class _CalibrationJob:
    """A ~/calibrate call waiting for its window, answered when it ends or at ``deadline_s``."""

    def __init__(self, reply, deadline_s):
        self.reply = reply
        self.deadline_s = deadline_s


class DeferredService:
    """A service whose requests the node takes on a timer and answers when it has the answer.

    Executors never see it: :meth:`take`, called from one of the node's
    timers (so under any executor), hands each request to
    ``on_request`` with a ``reply(response)`` to call later.  A request that
    waits for something (a calibration window) thus blocks no thread,
    needs no second node, and works where coroutine callbacks do not (the
    ``EventsExecutor``).  It builds on the same rcl service handle as
    :meth:`rclpy.node.Node.create_service`; the name is expanded and
    remapped by rcl as for any service of the node.

    Parameters
    ----------
    node : rclpy.node.Node
    srv_type : type
    name : str
    on_request : callable
        ``on_request(request, reply)``.

    """

    def __init__(self, node, srv_type, name, on_request):
        self._srv_type = srv_type
        with node.handle:
            impl = _rclpy.Service(node.handle, srv_type, name,
                                  qos_profile_services_default.get_c_qos_profile())
        self._service = Service(impl, srv_type, name, None, node.default_callback_group,
                                qos_profile_services_default)
        self._on_request = on_request

    def take(self):
        """Hand every waiting request to ``on_request``."""
        while True:
            with self._service.handle:
                taken = self._service.handle.service_take_request(self._srv_type.Request)
            if taken is None or taken[1] is None:
                return
            request, header = taken
            self._on_request(request, functools.partial(self._service.send_response,
                                                        header=header))

    def destroy(self):
        """Release the service."""
        self._service.destroy()


def _format_vector(values, unit):
    return '[' + ', '.join(f'{v:.6f}' for v in values) + f'] {unit}'


class ImuDcmFusionNode(Node):
    """Run :class:`~imu_dcm_fusion.fusion.DcmFilter` on IMU samples and publish the result.

    Parameters
    ----------
    node_name : str
    argv : sequence of str or None
        The command line, to say which ``--params-file`` or ``-p`` a bad
        parameter came from.
    **kwargs
        Passed to :class:`rclpy.node.Node`.

    Raises
    ------
    StartupError
        On parameters that cannot start the node or a device that does not
        answer; the message is meant for the user, ``exit_code`` for scripts.

    """

    def __init__(self, node_name='imu_dcm_fusion', argv=None, **kwargs):
        super().__init__(node_name, **kwargs)
        self._argv = argv
        self._filter_fields = [s.name for s in self._filter_specs()]
        values = self._declare(NODE_SPECS + tuple(self._filter_specs())
                               + tuple(self._device_specs()))
        try:
            settings = support.settings_from_values(FilterSettings, values)
        except ValueError as error:
            raise StartupError(f'bad filter parameter: {error}', EXIT_BAD_PARAMETERS) from None
        self._filter = DcmFilter(settings)
        self._source = values['source']
        if self._source not in SOURCES:
            raise StartupError(f'source must be one of {", ".join(SOURCES)}, got '
                               f'{self._source!r}{self._origin("source")}', EXIT_BAD_PARAMETERS)
        self._frame_id = values['frame_id'] or (
            '' if self._source == 'topic' else DEVICE_FRAME_ID)
        self._expected_frame_id = values['expected_frame_id']
        self._decimation = values['publish_decimation']
        self._decimation_count = 0
        self._gate = support.StampGate(settings.max_dt_s, values['time_jump_back_s'])
        self._future = support.PublisherClock(
            values['future_stamp_tolerance_s'], self._now_s, self._on_publisher_offset)
        self._max_input_rate_hz = values['max_input_rate_hz']
        self._recalibrate_on_reconnect = values['recalibrate_on_reconnect']

        self._inputs = support.RateMeter()
        self._outputs = support.RateMeter()
        self._accepted = 0
        self._rejected = support.ReasonCounter()
        self._caveats = support.ReasonCounter()
        self._incompatible_qos = support.ReasonCounter()
        self._warned_s = {}
        self._time_resets = 0
        self._missing = input_checks.MissingInputEstimate()
        self._missing_reported = 0
        self._last_input_s = -math.inf
        self._overloads = 0
        self._units = input_checks.UnitsCheck()
        self._status = self._filter.status
        self._diag_time_s = time.monotonic()
        self._diag_thread_cpu_s = time.thread_time()

        self._calibration_inbox = []
        self._calibrations_running = []

        self._codecs = {}
        self._output_frame_id = self._frame_id.encode('utf-8')
        self._input_frame_id = None  # bytes of the latest input's
        self._input_frame_ids = set()
        self._imu_codec, self._rpy_codec = self._codecs_for(self._frame_id.encode('utf-8'))
        self._expected_frame_id_bytes = self._expected_frame_id.encode('utf-8')
        self._set_covariances(values)

        reliable = QoSProfile(depth=10)
        self._subscribers = {}
        self._imu_pub = self._publisher(Imu, 'imu/data', reliable)
        self._rpy_pub = self._publisher(Vector3Stamped, 'imu/rpy', reliable)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', reliable)
        self._raw_pub = None
        self._device = None
        self._emulator = None
        self._gyro_limit_rad_s = math.inf
        if self._source == 'topic':
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=values['input_queue_depth'],
                             reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE)
            self.create_subscription(
                Imu, 'imu/data_raw', self._on_raw_msg, qos, raw=True,
                event_callbacks=SubscriptionEventCallbacks(incompatible_qos=functools.partial(
                    self._on_incompatible_qos, 'imu/data_raw')))
        else:
            self._open_device(values)

        self.create_service(Trigger, '~/reset', self._on_reset)
        self._calibrate_service = DeferredService(self, Trigger, '~/calibrate',
                                                  self._on_calibrate)
        self.create_timer(SERVICE_POLL_S, self._serve_calibrations)
        self.create_timer(values['diagnostics_period_s'], self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        settings = self._filter.settings
        self.get_logger().info(
            f'source {self._source}, estimator {settings.estimator.value}, kp {settings.kp}, '
            f'ki {settings.ki}, calibrating the gyro offset over {settings.calibration_time} s: '
            'keep the IMU still')

    def _publisher(self, msg_type, topic, qos):
        """Create a publisher whose ``topic`` key in ``_subscribers`` counts its readers.

        Converting and writing a message nobody reads costs about as much
        as the filter step; the matched event keeps the count without a
        middleware call per sample.
        """
        self._subscribers[topic] = 0

        def on_matched(info):
            self._subscribers[topic] = info.current_count

        return self.create_publisher(
            msg_type, topic, qos, event_callbacks=PublisherEventCallbacks(
                incompatible_qos=functools.partial(self._on_incompatible_qos, topic),
                matched=on_matched))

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

    def _origin(self, name):
        origin = support.parameter_origin(name, self._argv)
        return f' (from {origin})' if origin else ''

    def _declare(self, specs):
        self._param_names = [s.name for s in specs]
        errors = support.params_file_type_errors(self._argv, specs,
                                                 self.get_fully_qualified_name())
        if errors:
            raise StartupError('bad parameter ' + '; '.join(errors), EXIT_BAD_PARAMETERS)
        values = {}
        for spec in specs:
            # One at a time, so that the error names the parameter and its file.
            try:
                values[spec.name] = self.declare_parameter(
                    spec.name, spec.default, spec.descriptor()).value
            except Exception as error:  # rclpy raises one of several types for a bad override
                raise StartupError(f'bad parameter {spec.name}{self._origin(spec.name)}: '
                                   f'{error}', EXIT_BAD_PARAMETERS) from None
        # rclpy silently keeps overrides of names never declared: a typo in a
        # parameter file would leave the default in force without a word.
        # Sections for all nodes (/**) may hold other nodes' names: a warning.
        unknown = sorted(n for n in self._parameter_overrides if not self.has_parameter(n))
        fqn = self.get_fully_qualified_name()
        shared = [n for n in unknown if support.set_only_for_all_nodes(n, self._argv, fqn)]
        unknown = [n for n in unknown if n not in shared]
        if unknown:
            raise StartupError('unknown parameter ' + ', '.join(
                f'{name!r}{self._origin(name)}' for name in unknown)
                + ' (see config/imu_dcm_fusion.yaml for the names)', EXIT_BAD_PARAMETERS)
        self._ignored_parameters = ', '.join(shared)
        if shared:
            self.get_logger().warn(
                'ignored parameter ' + ', '.join(f'{name!r}{self._origin(name)}'
                                                 for name in shared)
                + ': set for all nodes and not one of this node\'s (another node\'s, or a '
                'typo? see config/imu_dcm_fusion.yaml for the names)')
        return values

    def _set_covariances(self, values):
        # Topic mode passes the input's rate and acceleration covariances on.
        self._orientation_covariance = support.diagonal_covariance(
            values['tilt_stddev_rad'] ** 2, values['tilt_stddev_rad'] ** 2,
            UNKNOWN_YAW_VARIANCE_RAD2)
        self._gyro_covariance = support.diagonal_covariance(
            *(values['gyro_stddev_rad_s'] ** 2,) * 3)
        self._accel_covariance = support.diagonal_covariance(
            *(values['accel_stddev_m_s2'] ** 2,) * 3)

    def _validate_parameters(self, params):
        # rclpy has already checked types, ranges and read-only; the filter
        # checks what its fields say together.
        changes = {p.name: p.value for p in params if p.name in self._filter_fields}
        if changes:
            try:
                self._filter.settings.replace(**changes)
            except ValueError as error:
                return SetParametersResult(successful=False, reason=str(error))
        faults = [p.name for p in params if p.name in SIM_FAULTS]
        if faults and self._emulator is None:
            return SetParametersResult(successful=False, reason=', '.join(faults)
                                       + f' apply to source sim only (source is {self._source})')
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        changes = {p.name: p.value for p in params if p.name in self._filter_fields}
        if changes:
            self._filter.set_settings(self._filter.settings.replace(**changes))
            self._gate.max_gap_s = self._filter.settings.max_dt_s
            self.get_logger().info('filter settings: ' + ', '.join(
                f'{k}={v}' for k, v in sorted(changes.items())))
        values = {p.name: p.value for p in params}
        if 'publish_decimation' in values:
            self._decimation = values['publish_decimation']
        if 'time_jump_back_s' in values:
            self._gate.jump_back_s = values['time_jump_back_s']
        if 'future_stamp_tolerance_s' in values:
            self._future.tolerance_s = values['future_stamp_tolerance_s']
            self._future.reset()
        if 'max_input_rate_hz' in values:
            self._max_input_rate_hz = values['max_input_rate_hz']
        if 'recalibrate_on_reconnect' in values:
            self._recalibrate_on_reconnect = values['recalibrate_on_reconnect']
        if self._emulator is not None:  # _validate_parameters refused faults otherwise
            self._apply_sim_faults(values)
        if values.keys() & {'tilt_stddev_rad', 'gyro_stddev_rad_s', 'accel_stddev_m_s2'}:
            self._set_covariances({p.name: p.value
                                   for p in self.get_parameters(self._param_names)})

    def _apply_sim_faults(self, values):
        emulator = self._emulator
        if 'sim.fault_error_probability' in values:
            emulator.error_probability = values['sim.fault_error_probability']
        # On changes only: putting back a device that is there would reset
        # the chip under the driver.
        for name, take, restore, taken, restored in (
                ('sim.fault_disconnected', emulator.disconnect, emulator.reconnect,
                 'device taken off the bus', 'device back on the bus, at power-on reset'),
                ('sim.fault_adapter_unplugged', emulator.unplug_adapter, emulator.plug_adapter,
                 'I2C adapter unplugged', 'I2C adapter plugged back in, chip at power-on reset')):
            active = values.get(name, self._sim_faults[name])
            if active == self._sim_faults[name]:
                continue
            self._sim_faults[name] = active
            if active:
                take()
                self.get_logger().warn(f'sim: {taken} ({name})')
            else:
                restore()
                self.get_logger().info(f'sim: {restored}')

    # -- sources ---------------------------------------------------------------------

    def _open_device(self, values):
        try:
            from imu_dcm_fusion import mpu6050
        except ImportError as error:
            raise StartupError(f'source {self._source} needs the MPU-6050 driver: {error}',
                               EXIT_NO_DEVICE) from None
        try:
            settings = support.settings_from_values(mpu6050.Mpu6050Settings, values,
                                                    prefix='mpu6050.')
        except ValueError as error:
            raise StartupError(f'bad mpu6050 parameter: {error}', EXIT_BAD_PARAMETERS) from None
        where = f'I2C bus {settings.bus} at 0x{settings.address:02x}'
        try:
            if self._source == 'sim':
                emulated = self._emulate(settings, values)
                # The emulator opens buses as smbus2.SMBus does: the same
                # re-opening path as the real chip.
                device = mpu6050.Mpu6050(emulated, settings, clock_s=emulated.time_s,
                                         bus_factory=emulated.open_bus)
                where = f'an emulated MPU-6050 ({values["sim.motion"]} motion)'
            else:
                device = mpu6050.Mpu6050.open(settings, bus_missing_ok=values['wait_for_device'])
        except OSError as error:
            raise StartupError(f'no MPU-6050 on {where}: {error}', EXIT_NO_DEVICE) from None
        if self._source == 'sim':
            # Faults set at start hold from the first transfer: the chip is
            # absent, or the adapter unplugged, before the node ever sees it.
            self._emulator = emulated
            self._sim_faults = {'sim.fault_disconnected': False,
                                'sim.fault_adapter_unplugged': False}
            self._apply_sim_faults({name: values[name] for name in SIM_FAULTS})
        self._device_waiting = False
        try:
            device.start()
        except mpu6050.DeviceIdError as error:
            raise StartupError(f'wrong device on {where}: {error}', EXIT_WRONG_DEVICE) from None
        except mpu6050.Mpu6050Error as error:
            if not values['wait_for_device']:
                raise StartupError(f'no MPU-6050 on {where} after {mpu6050.START_ATTEMPTS} '
                                   f'attempts: {error}', EXIT_NO_DEVICE) from None
            device.start_later()
            self._device_waiting = True
            self.get_logger().warn(f'no MPU-6050 on {where} yet ({error}): waiting for it '
                                   '(wait_for_device)')
        self._device = device
        self._device_where = where
        self._device_reconnects = 0
        self._device_bus_reopens = 0
        self._device_lost_s = None
        self._use_full_scale(settings, values)
        self.create_timer(values['poll_period_s'], self._poll_device)
        if values['publish_raw']:
            self._raw_pub = self.create_publisher(Imu, 'imu/data_raw', QoSProfile(depth=10))
        if not self._device_waiting:
            self.get_logger().info(f'reading {where} at {settings.sample_rate_hz} Hz')

    def _emulate(self, settings, values):
        """Return the real-time emulated MPU-6050 of source sim."""
        from imu_dcm_fusion import emulator, simulator
        offset_deg_s = list(values['sim.gyro_offset_deg_s'])
        if len(offset_deg_s) != 3 or not support.all_finite(offset_deg_s):
            raise StartupError(f'bad parameter sim.gyro_offset_deg_s'
                               f'{self._origin("sim.gyro_offset_deg_s")}: need 3 finite '
                               f'values (x, y, z), got {offset_deg_s}', EXIT_BAD_PARAMETERS)
        motion = (simulator.SwingMotion() if values['sim.motion'] == 'swing'
                  else simulator.StaticMotion())
        return emulator.Mpu6050Emulator.realtime(
            motion, address=settings.address, seed=values['sim.seed'],
            who_am_i=values['sim.who_am_i'],
            gyro_bias_rad_s=[math.radians(v) for v in offset_deg_s])

    def _use_full_scale(self, settings, values):
        """Flag clipped readings: the chip's ranges are known here, not in topic mode."""
        self._gyro_limit_rad_s, accel_limit_m_s2 = support.full_scale_limits(
            settings.gyro_range_dps, settings.accel_range_g)
        if values['accel_saturation_m_s2'] == 0.0:  # 0 = unknown: now it is known
            self.set_parameters([Parameter('accel_saturation_m_s2', value=accel_limit_m_s2)])
            self._filter.set_settings(self._filter.settings.replace(
                accel_saturation_m_s2=accel_limit_m_s2))
            self.get_logger().info(f'accel_saturation_m_s2 {accel_limit_m_s2:.4f} '
                                   f'({support.FULL_SCALE_SHARE:g} of the '
                                   f'{settings.accel_range_g} g range)')

    def _poll_device(self):
        device = self._device
        batch = device.poll()
        if device.counters.reconnects != self._device_reconnects:
            self._device_back()
        if self._device_waiting and len(batch):
            self._device_waiting = False
            self._device_bus_reopens = device.counters.bus_reopens  # a first opening
            self.get_logger().info(f'{self._device_where} answered: reading it at '
                                   f'{device.settings.sample_rate_hz} Hz')
        if not len(batch):
            if self._device_lost_s is None and device.diagnostics()['state'] == 'recovering':
                self._device_lost_s = time.monotonic()
                self._warn('device lost', f'device lost: {device.last_error}; '
                           're-initialising with back-off')
            return
        # Device times are on the driver's monotonic clock; shift them onto ROS time.
        offset_ns = self.get_clock().now().nanoseconds - round(device.clock_s() * 1e9)
        raw_pub = self._raw_pub
        gyro_limit = self._gyro_limit_rad_s
        gyro_cov, accel_cov = self._gyro_covariance, self._accel_covariance
        for t_s, gyro, accel in zip(batch.time_s.tolist(), batch.gyro_rad_s.tolist(),
                                    batch.accel_m_s2.tolist()):
            sec, nanosec = divmod(round(t_s * 1e9) + offset_ns, 1_000_000_000)
            self._inputs.total += 1
            if raw_pub is not None:
                raw_pub.publish(self._imu_codec.encode(sec, nanosec, (
                    *NO_ORIENTATION, *gyro, *gyro_cov, *accel, *accel_cov)))
            if max(abs(gyro[0]), abs(gyro[1]), abs(gyro[2])) >= gyro_limit:
                self._caveat('gyro at full scale')
            self._process(t_s, sec, nanosec, gyro, accel, gyro_cov, accel_cov)

    def _device_back(self):
        device = self._device
        self._device_reconnects = device.counters.reconnects
        lost_s = 0.0 if self._device_lost_s is None else time.monotonic() - self._device_lost_s
        self._device_lost_s = None
        message = f'device back after {lost_s:.1f} s: chip re-initialised'
        if device.counters.bus_reopens != self._device_bus_reopens:
            self._device_bus_reopens = device.counters.bus_reopens
            message += f' on a re-opened I2C bus {device.settings.bus}'
        if self._recalibrate_on_reconnect and self._filter.settings.calibration_time > 0.0:
            self._filter.start_calibration()
            message += (f'; calibrating the gyro offset over '
                        f'{self._filter.settings.calibration_time} s: keep the IMU still')
        self.get_logger().info(message)

    def _on_raw_msg(self, data):
        """Take one ``imu/data_raw`` message in its CDR bytes (a raw subscription)."""
        self._inputs.total += 1
        try:
            sec, nanosec, frame_id, values = self._imu_codec.decode(data)
        except cdr.MalformedMessage as error:
            self._reject('malformed message', str(error))
            return
        expected = self._expected_frame_id_bytes
        if expected and frame_id != expected:
            self._reject('wrong frame_id', f'{frame_id.decode("utf-8", "replace")!r}, '
                         f'expected {self._expected_frame_id!r}')
            return
        if nanosec >= 1_000_000_000:
            self._reject('invalid stamp', f'nanosec {nanosec} >= 1e9')
            return
        if frame_id != self._input_frame_id and not self._frame_id:
            self._use_input_frame_id(frame_id)
        if sec == 0 and nanosec == 0:
            # A publisher that never sets stamps: its samples in arrival order.
            sec, nanosec = divmod(self.get_clock().now().nanoseconds, 1_000_000_000)
            t_s = sec + nanosec * 1e-9
            self._caveat(ZERO_STAMP, once=True)
        else:
            t_s = sec + nanosec * 1e-9
            if self._future.is_future(t_s):
                self._reject('stamp in the future', f'{t_s:.3f} s is more than '
                             f'{self._future.tolerance_s} s ahead of the node\'s clock'
                             + (f' plus the publisher\'s offset {self._future.offset_s:+.3f} s'
                                if self._future.offset_s else ''))
                return
            self._watch_stamp_steps(t_s)
        gyro_cov = values[cdr.IMU_ANGULAR_VELOCITY_COVARIANCE]
        if not support.all_finite(gyro_cov):
            self._caveat('non-finite covariance', 'angular_velocity_covariance: published '
                         'as unknown')
            gyro_cov = NO_COVARIANCE
        accel_cov = values[cdr.IMU_LINEAR_ACCELERATION_COVARIANCE]
        if not support.all_finite(accel_cov):
            self._caveat('non-finite covariance', 'linear_acceleration_covariance: '
                         'published as unknown')
            accel_cov = NO_COVARIANCE
        self._process(t_s, sec, nanosec, values[cdr.IMU_ANGULAR_VELOCITY],
                      values[cdr.IMU_LINEAR_ACCELERATION], gyro_cov, accel_cov)

    def _use_input_frame_id(self, frame_id):
        """Publish in the input's frame (``frame_id`` parameter empty)."""
        self._input_frame_id = self._output_frame_id = frame_id
        self._imu_codec, self._rpy_codec = self._codecs_for(frame_id)
        if len(self._input_frame_ids) < MAX_FRAME_IDS_REPORTED:
            self._input_frame_ids.add(frame_id.decode('utf-8', 'replace'))

    def _codecs_for(self, frame_id):
        codecs = self._codecs.get(frame_id)
        if codecs is None:
            if len(self._codecs) >= MAX_FRAME_IDS_REPORTED:
                self._codecs.clear()  # a publisher cycling names: bound the memory
            name = frame_id.decode('utf-8', 'replace')
            codecs = self._codecs[frame_id] = (
                cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, name),
                cdr.StampedFloat64Codec(cdr.VECTOR3_STAMPED_FLOAT64_COUNT, name))
        return codecs

    def _now_s(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_publisher_offset(self, offset_s):
        self.get_logger().warn(
            f'the publisher\'s clock runs {abs(offset_s):.3f} s '
            f'{"ahead of" if offset_s > 0 else "behind"} the node\'s: stamps used as they '
            f'come, the future-stamp rule ({self._future.tolerance_s} s) now counts from '
            'the publisher\'s clock; synchronise the clocks (NTP, PTP, chrony)')

    def _watch_stamp_steps(self, t_s):
        # Every readable stamp counts, the inputs rejected later included:
        # only inputs that never arrived leave a longer step.
        step_s = t_s - self._last_input_s
        if -self._gate.jump_back_s <= step_s <= 0.0:
            return  # a duplicate or out of order: the later stamp stays the reference
        self._last_input_s = t_s
        if 0.0 < step_s <= self._gate.max_gap_s:
            self._missing.observe(step_s)
        else:
            self._missing.reset()  # a gap or a restart: the period is learnt anew

    # -- the filter step -------------------------------------------------------------

    def _warn(self, key, message):
        """Log ``message`` unless ``key`` was logged within the last WARN_THROTTLE_S.

        rclpy's own throttle inspects the caller's frame on every call
        (~0.3 ms): too dear per sample at 1 kHz, so throttle here.
        """
        now_s = time.monotonic()
        if now_s - self._warned_s.get(key, -math.inf) >= WARN_THROTTLE_S:
            self._warned_s[key] = now_s
            self.get_logger().warn(message)

    def _reject(self, reason, detail=''):
        self._rejected[reason] += 1
        if time.monotonic() - self._warned_s.get(reason, -math.inf) >= WARN_THROTTLE_S:
            self._warn(reason, f'input rejected: {reason}' + (f': {detail}' if detail else '')
                       + f' ({self._rejected[reason]} so far)')

    def _caveat(self, reason, detail='', once=False):
        self._caveats[reason] += 1
        if once and reason in self._warned_s:
            return
        if time.monotonic() - self._warned_s.get(reason, -math.inf) >= WARN_THROTTLE_S:
            self._warn(reason, f'input used with a caveat: {reason}'
                       + (f': {detail}' if detail else '') + f' ({self._caveats[reason]} so far)')

    def _on_incompatible_qos(self, topic, info):
        self._incompatible_qos[topic] += 1
        self._warn('qos ' + topic, f'{topic}: a peer asks for a QoS this node does not offer '
                   f'or offers one it cannot take ({QoSPolicyKind(info.last_policy_kind).name}):'
                   ' nothing flows between them')

    def _process(self, t_s, sec, nanosec, gyro, accel, gyro_cov, accel_cov):
        isfinite = math.isfinite
        if not (isfinite(gyro[0]) and isfinite(gyro[1]) and isfinite(gyro[2])
                and isfinite(accel[0]) and isfinite(accel[1]) and isfinite(accel[2])):
            self._reject('non-finite input')
            return
        verdict, dt_s = self._gate.check(t_s)
        if verdict is Verdict.JUMP_BACK:
            self._time_resets += 1
            self._warn('time jumped back', f'time jumped back by more than '
                       f'{self._gate.jump_back_s} s (to {t_s:.3f} s): filter reset')
            self._filter.reset()
            self._future.reset()
        elif verdict is not Verdict.OK and verdict is not Verdict.FIRST:
            self._reject(verdict.value)
            return
        if self._calibration_inbox:
            self._begin_calibrations()
        estimate = self._filter.update(gyro, accel, dt_s)
        status = estimate.status
        if status.rejected:
            if status.rejected not in GYRO_ONLY_REASONS:
                self._reject(status.rejected)  # the filter's state is untouched
                return
            self._caveat('gyro only: ' + status.rejected)
        self._gate.commit(t_s)
        self._accepted += 1
        if self._calibrations_running and not status.calibrating:
            self._finish_calibrations(status)
        self._status = status
        self._units.observe(gyro, accel, dt_s)
        if not status.initialized:
            return  # no gravity direction yet: an orientation would be made up
        self._decimation_count += 1
        if self._decimation_count < self._decimation:
            return
        self._decimation_count = 0
        if self._subscribers['imu/data']:
            w, x, y, z = estimate.quaternion_wxyz
            off = status.gyro_offset_rad_s
            self._imu_pub.publish(self._imu_codec.encode(sec, nanosec, (
                x, y, z, w, *self._orientation_covariance,
                gyro[0] - off[0], gyro[1] - off[1], gyro[2] - off[2], *gyro_cov,
                *accel, *accel_cov)))
        if self._subscribers['imu/rpy']:
            self._rpy_pub.publish(self._rpy_codec.encode(sec, nanosec, estimate.euler_rad))
        self._outputs.total += 1

    # -- services --------------------------------------------------------------------

    def _on_reset(self, request, response):
        self._filter.reset()
        self._gate.reset()
        self._future.reset()
        cal_s = self._filter.settings.calibration_time
        response.success = True
        response.message = ('orientation, gyro offset and integral cleared'
                            + (f'; calibrating over the next {cal_s} s: keep the IMU still'
                               if cal_s > 0 else ''))
        self.get_logger().info('reset: ' + response.message)
        return response

    def _on_calibrate(self, request, reply):
        cal_s = self._filter.settings.calibration_time
        if cal_s <= 0.0:
            reply(Trigger.Response(success=False, message='calibration_time is 0 (calibration '
                                   'off): set it above 0 first'))
            return
        self._calibration_inbox.append(
            _CalibrationJob(reply, time.monotonic() + cal_s + CALIBRATION_MARGIN_S))

    def _serve_calibrations(self):
        """Take ~/calibrate calls; answer those whose window never got its samples."""
        self._calibrate_service.take()
        now_s = time.monotonic()
        for jobs in (self._calibration_inbox, self._calibrations_running):
            for job in [job for job in jobs if job.deadline_s < now_s]:
                jobs.remove(job)
                waited_s = self._filter.settings.calibration_time + CALIBRATION_MARGIN_S
                job.reply(Trigger.Response(success=False, message=(
                    f'no result within {waited_s:.1f} s: are IMU samples arriving?')))

    def _begin_calibrations(self):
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
            job.reply(Trigger.Response(success=success, message=message))
        self._calibrations_running = []

    # -- diagnostics -----------------------------------------------------------------

    def diagnostic_status(self):
        """Return the ``DiagnosticStatus`` of the period since the previous call.

        Level: ERROR while the device is lost; WARN for no input, an input
        overload, a running or aborted calibration, no gravity direction
        yet, rejected or caveated inputs, an incompatible QoS peer; else OK.
        The message lists every problem.  Counters are totals since start;
        ``inputs == accepted + rejected total``.
        """
        now_s = time.monotonic()
        elapsed_s = now_s - self._diag_time_s
        self._diag_time_s = now_s
        thread_cpu_s = time.thread_time()
        thread_share = ((thread_cpu_s - self._diag_thread_cpu_s) / elapsed_s
                        if elapsed_s > 0.0 else 0.0)
        self._diag_thread_cpu_s = thread_cpu_s
        input_hz = self._inputs.rate_hz(elapsed_s)
        output_hz = self._outputs.rate_hz(elapsed_s)
        status = self._status
        settings = self._filter.settings
        problems = []  # (level, text)
        device_info = self._device.diagnostics() if self._device is not None else {}
        if device_info.get('state') == 'recovering':
            problems.append((DiagnosticStatus.ERROR, 'device lost: ' + device_info['last_error']
                             + '; re-initialising with back-off'))
        elif device_info.get('state') == 'waiting':
            problems.append((DiagnosticStatus.ERROR, 'waiting for the device: '
                             + device_info['last_error']))
        elif input_hz == 0.0:
            problems.append((DiagnosticStatus.WARN, 'no input samples'))
        overload = support.overload_reason(input_hz, self._max_input_rate_hz, thread_share)
        if overload:
            self._overloads += 1
            problems.append((DiagnosticStatus.WARN, 'input overload: ' + overload))
            self._warn('overload', 'input overload: ' + overload)
        if status.calibrating:
            problems.append((DiagnosticStatus.WARN, 'calibrating the gyro offset'))
        elif status.calibration is Calibration.MOVING:
            problems.append((DiagnosticStatus.WARN, 'calibration aborted: the IMU moved'))
        if not status.initialized and self._inputs.total:
            problems.append((DiagnosticStatus.WARN, 'no gravity direction yet: not publishing'))
        accel_norm, doubts = self._units.report()
        for key, doubt in doubts.items():
            problems.append((DiagnosticStatus.WARN, doubt))
            self._warn(key, doubt)
        offset_s = self._future.offset_s
        if offset_s:
            problems.append((DiagnosticStatus.WARN, f'publisher clock {abs(offset_s):.3f} s '
                             f'{"ahead of" if offset_s > 0 else "behind"} the node\'s'))
        fresh_missing = self._missing.missing - self._missing_reported
        self._missing_reported = self._missing.missing
        if fresh_missing:
            problems.append((DiagnosticStatus.WARN, f'inputs missing: {fresh_missing} since '
                             'the last report (estimated from the stamps)'))
        for title, counter in (('inputs rejected', self._rejected),
                               ('inputs with a caveat', self._caveats),
                               ('incompatible QoS', self._incompatible_qos)):
            fresh = counter.new_since_report()
            if fresh:
                problems.append((DiagnosticStatus.WARN, f'{title}: ' + ', '.join(
                    f'{reason} x{n}' for reason, n in sorted(fresh.items()))))
        level = max((lvl for lvl, _ in problems), default=DiagnosticStatus.OK)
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
            'executor thread CPU (%)': f'{100.0 * thread_share:.1f}',
            'inputs': self._inputs.total,
            'accepted': self._accepted,
            'outputs': self._outputs.total,
            'rejected total': sum(self._rejected.values()),
            'time resets': self._time_resets,
            'input overloads': self._overloads,
            'accel norm (m/s^2)': f'{accel_norm:.3f}',  # mean since the last report
        }
        if self._source == 'topic':
            values['inputs missing (estimated)'] = self._missing.missing
            values['publisher clock offset (s)'] = f'{offset_s:.3f}'
            values['input frame_id'] = ', '.join(sorted(map(repr, self._input_frame_ids)))
        if self._ignored_parameters:
            values['ignored parameters'] = self._ignored_parameters
        values.update({f'rejected: {reason}': n for reason, n in sorted(self._rejected.items())})
        values.update({f'caveat: {reason}': n for reason, n in sorted(self._caveats.items())})
        values.update({f'incompatible QoS: {topic}': n
                       for topic, n in sorted(self._incompatible_qos.items())})
        hardware_id = self._output_frame_id.decode('utf-8', 'replace')
        if self._device is not None:
            hardware_id = self._device_where
            values.update({f'device {key}': value for key, value in device_info.items()})
        return DiagnosticStatus(
            level=level, name=f'{self.get_name()}: orientation filter',
            message='; '.join(text for _, text in problems) or 'running',
            hardware_id=hardware_id,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])

    def _publish_diagnostics(self):
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        self._diag_pub.publish(msg)

    # -- lifecycle -------------------------------------------------------------------

    def destroy_node(self):
        """Release the device, answer waiting ~/calibrate calls."""
        jobs = self._calibration_inbox + self._calibrations_running
        self._calibration_inbox, self._calibrations_running = [], []
        for job in jobs:
            job.reply(Trigger.Response(success=False, message='node shutting down'))
        self._calibrate_service.destroy()
        if self._device is not None:
            self._device.close()
        return super().destroy_node()


def spin(node):
    """Run the node until shutdown: :func:`main`'s loop, an EventsExecutor driven by ``spin_once``.

    ``EventsExecutor.spin()`` busy-waits and ignores SIGINT in this rclpy,
    while ``spin_once`` with a timeout sleeps until the next event.  Any
    other executor runs the node as well (see the module's docstring).
    """
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=IDLE_SPIN_S)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def main(args=None):
    """Entry point of ``ros2 run imu_dcm_fusion imu_dcm_fusion_node``; return the exit code."""
    try:
        rclpy.init(args=args)
    except Exception as error:  # rcl's RCLError is not public; it means a bad command line
        rclpy.logging.get_logger('imu_dcm_fusion').error(f'bad command line: {error}')
        return EXIT_BAD_PARAMETERS
    node = None
    code = EXIT_OK
    try:
        node = ImuDcmFusionNode(argv=sys.argv if args is None else args)
        spin(node)
    except StartupError as error:
        rclpy.logging.get_logger('imu_dcm_fusion').error(str(error))
        code = error.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
