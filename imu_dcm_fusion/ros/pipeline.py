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

"""The node's sample pipeline, without ROS: stamp rules -> calibration -> filter -> counters.

:class:`SamplePipeline` takes samples as the node's sources deliver them
(CDR bytes of a ``sensor_msgs/Imu`` from the topic, batches from the
device), applies the input rules of :mod:`imu_dcm_fusion.ros.node`, runs the
filter, counts every input by what became of it and hands the encoded
outputs to plain callables.  :meth:`SamplePipeline.report` is the
diagnostics report.  The rclpy node is a thin shell around it; tests drive
it in-process with lists as outputs and a fake clock.

The module is long and stays one: every step of a sample (the stamp
rules, the calibration windows, the filter, the outputs) updates the same
counters that the report reads, and a sample's fate is decided in one
place, so that no input is lost between two modules' bookkeeping.
"""

import dataclasses
import math
import time

from imu_dcm_fusion.core import mounting as mount, quaternion_scalar
from imu_dcm_fusion.core import input_checks, world_frame
from imu_dcm_fusion.core.fusion import Calibration, MagStatus
from imu_dcm_fusion.device.device_state import DeviceState
from imu_dcm_fusion.ros import cdr
from imu_dcm_fusion.ros.field_input import FieldInput
from imu_dcm_fusion.ros.stamps import (
    diagonal_covariance, overload_reason, PublisherClock, RateMeter, ReasonCounter, StampGate,
    UNKNOWN_YAW_VARIANCE_RAD2, Verdict)

# diagnostic_msgs/DiagnosticStatus levels.
OK, WARN, ERROR = 0, 1, 2

ZERO_STAMP = 'zero stamp: receive time used'
# Distinct input frame_ids kept (for the report and the encoders).
MAX_FRAME_IDS = 8
WARN_THROTTLE_S = 5.0
NO_COVARIANCE = (0.0,) * 9  # REP 145: unknown
# imu/data_raw of the device sources: identity, covariance -1 (REP 145: no orientation).
NO_ORIENTATION = (0.0, 0.0, 0.0, 1.0, -1.0) + (0.0,) * 8
# How long a calibration or level request waits for samples beyond its
# window, and, once that passed, for the next accepted sample: a starved
# process (a busy machine, a FIFO overflowing) makes the window's stamp time
# longer than its wall time, and that is no reason to give up.
CALIBRATION_MARGIN_S = 2.0
# geometry_msgs/AccelWithCovarianceStamped after its header: linear, angular, 6x6 covariance.
ACCEL_WITH_COVARIANCE_FLOAT64_COUNT = 42
# Its angular part: not estimated (zeros, variance -1 as REP 145's "not provided").
NO_ANGULAR_ACCELERATION = (0.0, 0.0, 0.0)


@dataclasses.dataclass
class Outputs:
    """Where the encoded outputs go, and who reads them.

    Attributes
    ----------
    imu, rpy : callable
        Take the CDR bytes of ``imu/data`` and ``imu/rpy``.
    raw : callable or None
        Device sources: takes the CDR bytes of ``imu/data_raw``.
    body_imu : callable or None
        With a body frame: takes the ``sensor_msgs/Imu`` of the body.
    linear_acceleration : callable or None
        Takes the ``geometry_msgs/AccelWithCovarianceStamped`` of the
        gravity-free acceleration, sensor frame.
    temperature : callable or None
        Device sources: ``temperature(sec, nanosec, frame_id, temperature_c)``
        publishes the die temperature (see
        :meth:`~imu_dcm_fusion.ros.sources.DeviceSource.poll`).
    readers : dict of str to int
        Subscribers per topic (the node keeps it from the matched events):
        an output nobody reads is not encoded.

    """

    imu: object
    rpy: object
    raw: object = None
    body_imu: object = None
    linear_acceleration: object = None
    temperature: object = None
    readers: dict = dataclasses.field(default_factory=lambda: {
        'imu/data': 1, 'imu/rpy': 1, 'body/imu/data': 1, 'imu/linear_acceleration': 1})


class _CalibrationRequest:
    """A calibration call waiting for its window, answered when it ends or at ``deadline_s``.

    ``accepted`` is the pipeline's count of accepted samples when the
    deadline was last set: while it grows, the deadline moves on.
    """

    def __init__(self, reply, deadline_s, accepted):
        self.reply = reply
        self.deadline_s = deadline_s
        self.accepted = accepted


class _LevelRequest(_CalibrationRequest):
    """A level call: the samples of its window, and what to do with the roll and pitch."""

    def __init__(self, reply, deadline_s, accepted, window_s, on_level):
        super().__init__(reply, deadline_s, accepted)
        self.window_s = window_s
        self.on_level = on_level
        self.start_s = None
        self.gyro = []
        self.accel = []


def format_vector(values, unit=''):
    """Return ``[x, y, z] unit`` with six decimals, as the report and the answers give it."""
    return '[' + ', '.join(f'{v:.6f}' for v in values) + (f'] {unit}' if unit else ']')


class SamplePipeline:
    """Samples in, counted and filtered; encoded outputs out.

    Parameters
    ----------
    dcm_filter : imu_dcm_fusion.core.fusion.DcmFilter
    outputs : Outputs
    log : object
        With ``info(str)`` and ``warn(str)`` (an rclpy logger).
    clock_ns : callable
        The node's time, integer ns (stamps of zero-stamped inputs, the
        future rule).
    frame_id : str
        frame_id of the outputs; empty: the input's.
    expected_frame_id : str
        Non-empty: inputs with another frame_id are rejected.
    time_jump_back_s, future_stamp_tolerance_s, publish_decimation, max_input_rate_hz
        As the node's parameters.
    tilt_stddev_rad, gyro_stddev_rad_s, accel_stddev_m_s2 : float
        As the node's parameters (see :meth:`set_covariances`).
    body_frame_id : str
        Non-empty: publish the body's orientation (``outputs.body_imu``)
        and give ``imu/rpy`` as the body's, through ``mounting``.
    mounting : imu_dcm_fusion.core.mounting.Mounting or None
    sensor_model : imu_dcm_fusion.core.sensor_model.SensorModel or None
        Applied to every sample before the filter (the ``calibration.*``
        parameters); None: the samples as they come.
    offset_keeper : imu_dcm_fusion.calibration.offset_store.OffsetKeeper or None
        Told of every filter step (the stored gyro offset), and part of the
        report.
    frame : imu_dcm_fusion.core.world_frame.WorldFrame
    declination_rad : float
        The published orientation's world frame and true north (see
        :meth:`set_world_frame`).

    """

    def __init__(self, dcm_filter, outputs, log, clock_ns, frame_id='', expected_frame_id='',
                 time_jump_back_s=1.0, future_stamp_tolerance_s=1.0, publish_decimation=1,
                 max_input_rate_hz=2000.0, tilt_stddev_rad=0.05, gyro_stddev_rad_s=0.0,
                 accel_stddev_m_s2=0.0, body_frame_id='', mounting=None, sensor_model=None,
                 offset_keeper=None, frame=world_frame.WorldFrame.ENU, declination_rad=0.0):
        self.filter = dcm_filter
        # None keeps the identity's per-sample cost at nothing.
        self.sensor_model = (None if sensor_model is None or sensor_model.is_identity
                             else sensor_model)
        self.offset_keeper = offset_keeper
        self.outputs = outputs
        self.log = log
        self.clock_ns = clock_ns
        self.frame_id = frame_id
        self.expected_frame_id = expected_frame_id
        self._expected_frame_id_bytes = expected_frame_id.encode('utf-8')
        self.decimation = publish_decimation
        self._decimation_count = 0
        self.max_input_rate_hz = max_input_rate_hz
        self.gate = StampGate(dcm_filter.settings.max_dt_s, time_jump_back_s)
        self.publisher_clock = PublisherClock(
            future_stamp_tolerance_s, lambda: clock_ns() * 1e-9, self._on_publisher_offset)
        self.gyro_limit_rad_s = math.inf

        self.inputs = RateMeter()
        self.published = RateMeter()
        self.accepted = 0
        self.rejected = ReasonCounter()
        self.caveats = ReasonCounter()
        self.incompatible_qos = ReasonCounter()
        self.time_resets = 0
        self.overloads = 0
        self.missing = input_checks.MissingInputEstimate()
        self._missing_reported = 0
        self._last_input_s = -math.inf
        self.units = input_checks.UnitsCheck()
        self.status = dcm_filter.status
        self._warned_s = {}

        self._calibration_inbox = []
        self._calibrations_running = []
        self._levels = []
        self.body_frame_id = body_frame_id
        self.mounting = mounting or mount.Mounting()
        self._body_imu_codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, body_frame_id)
        self._body_rpy_codec = cdr.StampedFloat64Codec(cdr.VECTOR3_STAMPED_FLOAT64_COUNT,
                                                       body_frame_id)
        self._linear_codecs = {}

        self._codecs = {}
        self.output_frame_id = frame_id.encode('utf-8')
        self._input_frame_id = None  # bytes of the latest input's
        self.input_frame_ids = set()
        self._imu_codec, self._rpy_codec = self._codecs_for(self.output_frame_id)
        # The magnetometer's samples, at their own rate (take_cdr, take_device),
        # through the field calibration (calibration.mag_*) where there is one.
        model = self.sensor_model
        self.field = FieldInput(
            self.warn, lambda: self.output_frame_id.decode('utf-8', 'replace'),
            calibrate=model.mag if model is not None and model.has_mag_model else None)
        self.set_covariances(tilt_stddev_rad, gyro_stddev_rad_s, accel_stddev_m_s2)
        self.set_world_frame(frame, declination_rad)

    # -- settings --------------------------------------------------------------------

    def set_covariances(self, tilt_stddev_rad, gyro_stddev_rad_s, accel_stddev_m_s2):
        """Set the reported orientation covariance and the device sources' rate and accel ones.

        Orientation (REP 145): ``tilt_stddev_rad`` squared on roll and pitch;
        the yaw's is the filter's heading variance at each sample (that of a
        heading uniform on the circle without a magnetic field).  The topic
        source passes the input's rate and acceleration covariances on.
        """
        self.orientation_covariance = diagonal_covariance(
            tilt_stddev_rad ** 2, tilt_stddev_rad ** 2, UNKNOWN_YAW_VARIANCE_RAD2)
        # Gravity removed along a direction known to tilt_stddev_rad: g * tilt
        # of error across it, added to the accelerometer's own variance.
        self.gravity_direction_variance = (mount.STANDARD_GRAVITY_M_S2 * tilt_stddev_rad) ** 2
        self.gyro_covariance = diagonal_covariance(*(gyro_stddev_rad_s ** 2,) * 3)
        self.accel_covariance = diagonal_covariance(*(accel_stddev_m_s2 ** 2,) * 3)

    def set_world_frame(self, frame, declination_rad=0.0):
        """Publish the orientation in ``frame``, north turned by the declination to true north.

        ``imu/data``, ``body/imu/data`` and ``imu/rpy`` carry ``C ⊗ Qz(-D)``
        on the left of the filter's orientation
        (:func:`~imu_dcm_fusion.core.world_frame.output_rotation`); rates,
        specific force and the gravity-free acceleration stay in the
        sensor's (or body's) axes.  The orientation covariance needs no
        turn: roll and pitch share one variance, which a turn about the
        vertical, or NED's swap of x and y, leaves as it is.  ENU without
        declination (the defaults) applies nothing: ``imu/data`` is the
        filter's orientation bit for bit.

        Raises
        ------
        ValueError
            If the declination is not a finite angle within +-180 deg.

        """
        rotation = world_frame.output_rotation(frame, declination_rad)
        self.world_frame = frame
        self.declination_rad = declination_rad
        self.world_rotation_wxyz = (
            None if frame is world_frame.WorldFrame.ENU and declination_rad == 0.0
            else tuple(float(v) for v in rotation))
        self._vertical_sign = world_frame.vertical_sign(frame)

    def set_filter_settings(self, settings):
        """Use new filter settings (a ``FilterSettings``); the gate's gap follows."""
        self.filter.set_settings(settings)
        self.gate.max_gap_s = settings.max_dt_s

    # -- logging ---------------------------------------------------------------------

    def warn(self, key, message):
        """Log ``message`` unless ``key`` was logged within the last WARN_THROTTLE_S.

        rclpy's own throttle inspects the caller's frame on every call
        (~0.3 ms): too dear per sample at 1 kHz, so throttle here.
        """
        now_s = time.monotonic()
        if now_s - self._warned_s.get(key, -math.inf) >= WARN_THROTTLE_S:
            self._warned_s[key] = now_s
            self.log.warn(message)

    def reject(self, reason, detail=''):
        """Count an input refused for ``reason``, with a throttled warning."""
        self.rejected[reason] += 1
        if time.monotonic() - self._warned_s.get(reason, -math.inf) >= WARN_THROTTLE_S:
            self.warn(reason, f'input rejected: {reason}' + (f': {detail}' if detail else '')
                      + f' ({self.rejected[reason]} so far)')

    def caveat(self, reason, detail='', once=False):
        """Count an input used with a caveat; warn throttled, or only the first time."""
        self.caveats[reason] += 1
        if once and reason in self._warned_s:
            return
        if time.monotonic() - self._warned_s.get(reason, -math.inf) >= WARN_THROTTLE_S:
            self.warn(reason, f'input used with a caveat: {reason}'
                      + (f': {detail}' if detail else '') + f' ({self.caveats[reason]} so far)')

    # -- sources ---------------------------------------------------------------------

    def take_cdr(self, data):
        """Take one ``sensor_msgs/Imu`` in its CDR bytes (the topic source)."""
        self.inputs.total += 1
        try:
            sec, nanosec, frame_id, values = self._imu_codec.decode(data)
        except cdr.MalformedMessage as error:
            self.reject('malformed message', str(error))
            return
        expected = self._expected_frame_id_bytes
        if expected and frame_id != expected:
            self.reject('wrong frame_id', f'{frame_id.decode("utf-8", "replace")!r}, '
                        f'expected {self.expected_frame_id!r}')
            return
        if nanosec >= 1_000_000_000:
            self.reject('invalid stamp', f'nanosec {nanosec} >= 1e9')
            return
        if frame_id != self._input_frame_id and not self.frame_id:
            self._use_input_frame_id(frame_id)
        if sec == 0 and nanosec == 0:
            # A publisher that never sets stamps: its samples in arrival order.
            sec, nanosec = divmod(self.clock_ns(), 1_000_000_000)
            t_s = sec + nanosec * 1e-9
            self.caveat(ZERO_STAMP, once=True)
        else:
            t_s = sec + nanosec * 1e-9
            clock = self.publisher_clock
            if clock.is_future(t_s):
                self.reject('stamp in the future', f'{t_s:.3f} s is more than '
                            f'{clock.tolerance_s} s ahead of the node\'s clock'
                            + (f' plus the publisher\'s offset {clock.offset_s:+.3f} s'
                               if clock.offset_s > 0.0 else ''))
                return
            self._watch_stamp_steps(t_s)
        gyro_cov = values[cdr.IMU_ANGULAR_VELOCITY_COVARIANCE]
        if not all(map(math.isfinite, gyro_cov)):
            self.caveat('non-finite covariance', 'angular_velocity_covariance: published '
                        'as unknown')
            gyro_cov = NO_COVARIANCE
        accel_cov = values[cdr.IMU_LINEAR_ACCELERATION_COVARIANCE]
        if not all(map(math.isfinite, accel_cov)):
            self.caveat('non-finite covariance', 'linear_acceleration_covariance: '
                        'published as unknown')
            accel_cov = NO_COVARIANCE
        self._process(t_s, sec, nanosec, values[cdr.IMU_ANGULAR_VELOCITY],
                      values[cdr.IMU_LINEAR_ACCELERATION], gyro_cov, accel_cov)

    def take_batch(self, time_s, gyro_rad_s, accel_m_s2, stamp_ns, temperature_c=None):
        """Take device samples: device times (s), 3-lists and their ROS stamps (int ns).

        The filter steps by the device times; the outputs carry ``stamp_ns``
        (:class:`~imu_dcm_fusion.ros.stamps.DeviceTimeShift`), which the caller
        keeps increasing.

        ``temperature_c``, the die temperature of each sample where known,
        drives the sensor model's gyro temperature term; ``imu/data_raw``
        carries the samples as read, before the sensor model.
        """
        raw = self.outputs.raw
        gyro_limit = self.gyro_limit_rad_s
        gyro_cov, accel_cov = self.gyro_covariance, self.accel_covariance
        if temperature_c is None:
            temperature_c = [None] * len(time_s)
        for t_s, t_ns, gyro, accel, temp_c in zip(time_s, stamp_ns, gyro_rad_s, accel_m_s2,
                                                  temperature_c):
            sec, nanosec = divmod(t_ns, 1_000_000_000)
            self.inputs.total += 1
            if raw is not None:
                raw(self._imu_codec.encode(sec, nanosec, (
                    *NO_ORIENTATION, *gyro, *gyro_cov, *accel, *accel_cov)))
            if max(abs(gyro[0]), abs(gyro[1]), abs(gyro[2])) >= gyro_limit:
                self.caveat('gyro at full scale')
            self._process(t_s, sec, nanosec, gyro, accel, gyro_cov, accel_cov, temp_c)

    def _use_input_frame_id(self, frame_id):
        """Publish in the input's frame (``frame_id`` empty)."""
        self._input_frame_id = self.output_frame_id = frame_id
        self._imu_codec, self._rpy_codec = self._codecs_for(frame_id)
        if len(self.input_frame_ids) < MAX_FRAME_IDS:
            self.input_frame_ids.add(frame_id.decode('utf-8', 'replace'))

    def _codecs_for(self, frame_id):
        codecs = self._codecs.get(frame_id)
        if codecs is None:
            if len(self._codecs) >= MAX_FRAME_IDS:
                self._codecs.clear()  # a publisher cycling names: bound the memory
            name = frame_id.decode('utf-8', 'replace')
            codecs = self._codecs[frame_id] = (
                cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, name),
                cdr.StampedFloat64Codec(cdr.VECTOR3_STAMPED_FLOAT64_COUNT, name))
        return codecs

    def _on_publisher_offset(self, offset_s):
        self.log.warn(
            f'the publisher\'s clock runs {abs(offset_s):.3f} s '
            f'{"ahead of" if offset_s > 0 else "behind"} the node\'s: stamps used as they '
            f'come, the future-stamp rule ({self.publisher_clock.tolerance_s} s) counts from '
            'the later of the two clocks; synchronise them (NTP, PTP, chrony)')

    def _watch_stamp_steps(self, t_s):
        # Every readable stamp counts, the inputs rejected later included:
        # only inputs that never arrived leave a longer step.
        step_s = t_s - self._last_input_s
        if -self.gate.jump_back_s <= step_s <= 0.0:
            return  # a duplicate or out of order: the later stamp stays the reference
        self._last_input_s = t_s
        if 0.0 < step_s <= self.gate.max_gap_s:
            self.missing.observe(step_s)
        else:
            self.missing.reset()  # a gap or a restart: the period is learnt anew

    # -- the filter step -------------------------------------------------------------

    def _process(self, t_s, sec, nanosec, gyro, accel, gyro_cov, accel_cov, temperature_c=None):
        isfinite = math.isfinite
        if not (isfinite(gyro[0]) and isfinite(gyro[1]) and isfinite(gyro[2])
                and isfinite(accel[0]) and isfinite(accel[1]) and isfinite(accel[2])):
            self.reject('non-finite input')
            return
        model = self.sensor_model
        if model is not None:
            # No temperature (topic input): the gyro offset at the model's T_ref.
            gyro = tuple(model.gyro(gyro, temperature_c).tolist())
            accel = tuple(model.accel(accel).tolist())
        verdict, dt_s = self.gate.check(t_s)
        if verdict is Verdict.JUMP_BACK:
            self.time_resets += 1
            self.warn('time jumped back', f'time jumped back by more than '
                      f'{self.gate.jump_back_s} s (to {t_s:.3f} s): filter reset')
            self.filter.reset()
            self.publisher_clock.reset()
        elif verdict is not Verdict.OK and verdict is not Verdict.FIRST:
            self.reject(verdict.value)
            return
        if self._calibration_inbox:
            self._begin_calibrations()
        # The newest field, once, or None: an IMU sample never waits for one.  A
        # sample without a time step (the first, after a reset) leaves it for the
        # next: the heading term divides by dt (kernel.update_mag).
        field_t = self.field.take() if dt_s > 0.0 else None
        estimate = self.filter.update(gyro, accel, dt_s, mag=field_t)
        status = estimate.status
        if status.rejected:
            if not status.rejected.gyro_only:
                self.reject(status.rejected)  # the filter's state is untouched
                return
            self.caveat('gyro only: ' + status.rejected)
        self.gate.commit(t_s)
        self.accepted += 1
        if self._calibrations_running and not status.calibrating:
            self._finish_calibrations(status)
        if self._levels:
            self._watch_level(t_s, gyro, accel)
        self.status = status
        if self.offset_keeper is not None:
            self.offset_keeper.track(status, temperature_c)
        self.units.observe(gyro, accel, dt_s)
        if not status.initialized:
            return  # no gravity direction yet: an orientation would be made up
        self._decimation_count += 1
        if self._decimation_count < self.decimation:
            return
        self._decimation_count = 0
        outputs = self.outputs
        readers = outputs.readers
        q_ws = estimate.quaternion_wxyz
        world = self.world_rotation_wxyz
        q_out = q_ws if world is None else quaternion_scalar.multiply(world, q_ws)
        off = status.gyro_offset_rad_s
        rate = (gyro[0] - off[0], gyro[1] - off[1], gyro[2] - off[2])
        # Yaw: what the heading is worth (pi^2 / 3 without a field, REP 145).
        covariance = (*self.orientation_covariance[:8], status.heading_sigma_rad ** 2)
        if readers['imu/data']:
            w, x, y, z = q_out
            outputs.imu(self._imu_codec.encode(sec, nanosec, (
                x, y, z, w, *covariance, *rate, *gyro_cov, *accel, *accel_cov)))
        if self.body_frame_id:
            self._publish_body(sec, nanosec, q_out, covariance, rate, accel, gyro_cov,
                               accel_cov)
        elif readers['imu/rpy']:
            outputs.rpy(self._rpy_codec.encode(sec, nanosec, estimate.euler_rad if world is None
                                               else quaternion_scalar.euler_zyx(q_out)))
        if outputs.linear_acceleration is not None and readers['imu/linear_acceleration']:
            self._publish_linear_acceleration(sec, nanosec, q_ws, accel, accel_cov)
        self.published.total += 1

    def _publish_body(self, sec, nanosec, q_ws, covariance, rate, accel, gyro_cov, accel_cov):
        """Publish the body's orientation, rates and specific force; ``imu/rpy`` as the body's.

        ``q_ws`` is the sensor's orientation in the output's world frame.
        """
        mounting, outputs = self.mounting, self.outputs
        q_wb = mounting.body_orientation(q_ws)
        if outputs.body_imu is not None and outputs.readers['body/imu/data']:
            w, x, y, z = q_wb
            outputs.body_imu(self._body_imu_codec.encode(sec, nanosec, (
                x, y, z, w, *covariance,
                *mounting.to_body(rate), *mounting.covariance_to_body(gyro_cov),
                *mounting.to_body(accel), *mounting.covariance_to_body(accel_cov))))
        if outputs.readers['imu/rpy']:
            rpy_rad = quaternion_scalar.euler_zyx(q_wb)
            outputs.rpy(self._body_rpy_codec.encode(sec, nanosec, rpy_rad))

    def _publish_linear_acceleration(self, sec, nanosec, q_ws, accel, accel_cov):
        codec = self._linear_codecs.get(self.output_frame_id)
        if codec is None:
            self._linear_codecs.clear()  # one entry per output frame_id in use
            codec = self._linear_codecs[self.output_frame_id] = cdr.StampedFloat64Codec(
                ACCEL_WITH_COVARIANCE_FLOAT64_COUNT,
                self.output_frame_id.decode('utf-8', 'replace'))
        extra = self.gravity_direction_variance
        c = accel_cov
        covariance = (c[0] + extra, c[1], c[2], 0.0, 0.0, 0.0,
                      c[3], c[4] + extra, c[5], 0.0, 0.0, 0.0,
                      c[6], c[7], c[8] + extra, 0.0, 0.0, 0.0,
                      0.0, 0.0, 0.0, -1.0, 0.0, 0.0,
                      0.0, 0.0, 0.0, 0.0, -1.0, 0.0,
                      0.0, 0.0, 0.0, 0.0, 0.0, -1.0)
        self.outputs.linear_acceleration(codec.encode(sec, nanosec, (
            *mount.linear_acceleration(q_ws, accel), *NO_ANGULAR_ACCELERATION, *covariance)))

    # -- requests --------------------------------------------------------------------

    def reset(self):
        """Clear the filter and the time base; return what was done, in words."""
        self.filter.reset()
        self.gate.reset()
        self.publisher_clock.reset()
        cal_s = self.filter.settings.calibration_time
        message = ('orientation, gyro offset and integral cleared'
                   + (f'; calibrating over the next {cal_s} s: keep the IMU still'
                      if cal_s > 0 else ''))
        self.log.info('reset: ' + message)
        return message

    def zero_heading(self):
        """Turn the heading so that the published yaw is 0 now; return ``(success, message)``.

        The yaw of ``imu/rpy`` (the body's with a body frame) in the
        output's world frame; roll, pitch, gyro offset and integral stay
        (:meth:`~imu_dcm_fusion.core.fusion.DcmFilter.turn_heading`, which
        says why the field then holds the new zero).
        """
        status = self.filter.status
        if not status.initialized:
            return False, 'no orientation yet (no gravity direction): nothing to zero'
        published = self._published_orientation(self.filter.quaternion_wxyz)
        yaw_rad = quaternion_scalar.euler_zyx(published)[2]
        # A turn about the filter's up is one about the output's z, or its opposite (NED).
        self.filter.turn_heading(-self._vertical_sign * yaw_rad)
        message = (f'yaw {math.degrees(yaw_rad):.2f} deg set to 0 ({self.world_frame.value}); '
                   'roll, pitch, gyro offset and integral kept; '
                   + ('the magnetic field holds the new zero' if status.mag is not MagStatus.NONE
                      else 'no magnetic field yet: the gyro carries it, and a field that comes '
                      'keeps it'))
        self.log.info('zero heading: ' + message)
        return True, message

    def _published_orientation(self, q_ws):
        """Return what ``imu/rpy`` gives of the filter's ``q_ws``: world frame, body."""
        world = self.world_rotation_wxyz
        q = q_ws if world is None else quaternion_scalar.multiply(world, q_ws)
        return self.mounting.body_orientation(q) if self.body_frame_id else q

    def request_calibration(self, reply, now_s=None):
        """Calibrate the gyro offset from the next sample; ``reply(success, message)`` at the end.

        The reply comes from the sample that ends the window, or from
        :meth:`expire_calibrations` once ``calibration_time`` plus
        :data:`CALIBRATION_MARGIN_S` passed without one and no sample was
        accepted in the last :data:`CALIBRATION_MARGIN_S`.
        """
        cal_s = self.filter.settings.calibration_time
        if cal_s <= 0.0:
            reply(False, 'calibration_time is 0 (calibration off): set it above 0 first')
            return
        now_s = time.monotonic() if now_s is None else now_s
        self._calibration_inbox.append(
            _CalibrationRequest(reply, now_s + cal_s + CALIBRATION_MARGIN_S, self.accepted))

    def request_level(self, reply, on_level, window_s, now_s=None):
        """Learn the mounting's roll and pitch while the robot stands level and still.

        Over ``window_s`` of samples (stamp time) the mean specific force
        gives the roll and pitch (:func:`~imu_dcm_fusion.core.mounting.level_rpy_deg`);
        the yaw stays as set.  The filter's calibration tolerances say
        whether the IMU was still.  Then ``on_level(roll_deg, pitch_deg)``
        stores them and ``reply(success, message)`` answers; without samples
        :meth:`expire_calibrations` answers after the window and
        :data:`CALIBRATION_MARGIN_S` (later while samples are accepted).
        """
        now_s = time.monotonic() if now_s is None else now_s
        self._levels.append(_LevelRequest(reply, now_s + window_s + CALIBRATION_MARGIN_S,
                                          self.accepted, window_s, on_level))

    def _watch_level(self, t_s, gyro, accel):
        for request in list(self._levels):
            if request.start_s is None:
                request.start_s = t_s
            request.gyro.append(gyro)
            request.accel.append(accel)
            if t_s - request.start_s >= request.window_s:
                self._levels.remove(request)
                self._finish_level(request)

    def _finish_level(self, request):
        settings = self.filter.settings
        n = len(request.accel)
        mean_accel = [sum(a[k] for a in request.accel) / n for k in range(3)]
        mean_gyro = [sum(g[k] for g in request.gyro) / n for k in range(3)]
        still = all(abs(a[k] - mean_accel[k]) <= settings.calibration_accel_tolerance_m_s2
                    and abs(g[k] - mean_gyro[k]) <= settings.calibration_gyro_tolerance_rad_s
                    for a, g in zip(request.accel, request.gyro) for k in range(3))
        if not still:
            message = ('the IMU moved during the window (beyond the calibration tolerances): '
                       'mounting unchanged')
            self.log.warn('level: ' + message)
            request.reply(False, message)
            return
        roll_deg, pitch_deg = mount.level_rpy_deg(mean_accel)
        request.on_level(roll_deg, pitch_deg)
        message = (f'mounting roll {roll_deg:.3f} deg, pitch {pitch_deg:.3f} deg from {n} '
                   f'samples (yaw {self.mounting.rpy_deg[2]:g} deg kept)')
        self.log.info('level: ' + message)
        request.reply(True, message)

    def expire_calibrations(self, now_s=None, message=None):
        """Answer the requests past their deadline (all with ``message``).

        A request's deadline moves to ``now_s`` plus
        :data:`CALIBRATION_MARGIN_S` whenever samples were accepted since
        it was last set: only a stream that stopped (or is all refused)
        makes a request expire.
        """
        now_s = time.monotonic() if now_s is None else now_s
        cal_s = self.filter.settings.calibration_time
        for requests in (self._levels, self._calibration_inbox, self._calibrations_running):
            for request in list(requests):
                if message is None and request.accepted != self.accepted:
                    request.accepted = self.accepted
                    request.deadline_s = max(request.deadline_s, now_s + CALIBRATION_MARGIN_S)
                if message is None and request.deadline_s >= now_s:
                    continue
                requests.remove(request)
                window_s = getattr(request, 'window_s', cal_s)
                request.reply(False, message or (
                    f'no result within {window_s + CALIBRATION_MARGIN_S:.1f} s and no sample '
                    f'accepted in the last {CALIBRATION_MARGIN_S:.1f} s: are IMU samples '
                    'arriving?'))

    def _begin_calibrations(self):
        requests, self._calibration_inbox = self._calibration_inbox, []
        self.filter.start_calibration()
        self._calibrations_running.extend(requests)
        self.log.info(f'calibrating the gyro offset over '
                      f'{self.filter.settings.calibration_time} s: keep the IMU still')

    def _finish_calibrations(self, status):
        offset = format_vector(status.gyro_offset_rad_s, 'rad/s')
        if status.calibration is Calibration.DONE:
            success, message = True, f'gyro offset {offset}'
            self.log.info('calibration done: ' + message)
        else:
            success, message = False, (f'calibration {status.calibration.value}: the IMU moved '
                                       f'during the window; kept the offset {offset}')
            self.log.warn(message)
        for request in self._calibrations_running:
            request.reply(success, message)
        self._calibrations_running = []

    # -- the diagnostics report ------------------------------------------------------

    def report(self, elapsed_s, thread_share, device_info=None, topic_source=True):
        """Return ``(level, message, values)`` of the period since the previous call.

        Level (:data:`OK`, :data:`WARN`, :data:`ERROR`): ERROR while the
        device is lost; WARN for no input, an input overload, a running or
        aborted calibration, no gravity direction yet, a publisher clock
        offset, rejected or caveated inputs, an incompatible QoS peer; else
        OK.  The message lists every problem.  Counters are totals since
        start; ``inputs == accepted + rejected total``.

        Parameters
        ----------
        elapsed_s : float
            Length of the period.
        thread_share : float
            CPU time of the thread that ran the pipeline over the period, as
            a share of one core.
        device_info : dict or None
            The device's own diagnostics (device sources).
        topic_source : bool
            Add the topic source's figures (missing inputs, clock offset,
            frame_ids).

        """
        device_info = device_info or {}
        input_hz = self.inputs.rate_hz(elapsed_s)
        output_hz = self.published.rate_hz(elapsed_s)
        status = self.status
        settings = self.filter.settings
        problems = []  # (level, text)
        if device_info.get('state') == DeviceState.RECOVERING:
            problems.append((ERROR, 'device lost: ' + device_info['last_error']
                             + '; re-initialising with back-off'))
        elif device_info.get('state') == DeviceState.WAITING:
            problems.append((ERROR, 'waiting for the device: ' + device_info['last_error']))
        elif input_hz == 0.0:
            problems.append((WARN, 'no input samples'))
        overload = overload_reason(input_hz, self.max_input_rate_hz, thread_share)
        if overload:
            self.overloads += 1
            problems.append((WARN, 'input overload: ' + overload))
            self.warn('overload', 'input overload: ' + overload)
        if status.calibrating:
            problems.append((WARN, 'calibrating the gyro offset'))
        elif status.calibration is Calibration.MOVING:
            problems.append((WARN, 'calibration aborted: the IMU moved'))
        if not status.initialized and self.inputs.total:
            problems.append((WARN, 'no gravity direction yet: not publishing'))
        accel_norm, doubts = self.units.report()
        for key, doubt in doubts.items():
            problems.append((WARN, doubt))
            self.warn(key, doubt)
        offset_s = self.publisher_clock.offset_s
        if offset_s:
            problems.append((WARN, f'publisher clock {abs(offset_s):.3f} s '
                             f'{"ahead of" if offset_s > 0 else "behind"} the node\'s'))
        fresh_missing = self.missing.missing - self._missing_reported
        self._missing_reported = self.missing.missing
        if fresh_missing:
            problems.append((WARN, f'inputs missing: {fresh_missing} since the last report '
                             '(estimated from the stamps)'))
        for title, counter in (('inputs rejected', self.rejected),
                               ('inputs with a caveat', self.caveats),
                               ('incompatible QoS', self.incompatible_qos)):
            fresh = counter.new_since_report()
            if fresh:
                problems.append((WARN, f'{title}: ' + ', '.join(
                    f'{reason} x{n}' for reason, n in sorted(fresh.items()))))
        field_problems, field_values = self.field.report(elapsed_s)
        problems.extend((WARN, text) for text in field_problems)
        values = {
            'estimator': settings.estimator.value,
            'kp': settings.kp,
            'ki': settings.ki,
            'initialized': status.initialized,
            'calibration': status.calibration.value,
            'gyro offset (rad/s)': format_vector(status.gyro_offset_rad_s),
            'gyro offset sigma (deg/s)': '[' + ', '.join(
                f'{math.degrees(v):.4f}' for v in status.gyro_offset_sigma_rad_s) + ']',
            **(self.offset_keeper.report() if self.offset_keeper is not None else {}),
            'PI integral (s)': format_vector(status.integral),
            'input rate (Hz)': f'{input_hz:.1f}',
            'output rate (Hz)': f'{output_hz:.1f}',
            'executor thread CPU (%)': f'{100.0 * thread_share:.1f}',
            'inputs': self.inputs.total,
            'accepted': self.accepted,
            'outputs': self.published.total,
            'rejected total': sum(self.rejected.values()),
            'time resets': self.time_resets,
            'input overloads': self.overloads,
            'accel norm (m/s^2)': f'{accel_norm:.3f}',  # mean since the last report
        }
        if topic_source:
            values['inputs missing (estimated)'] = self.missing.missing
            values['publisher clock offset (s)'] = f'{offset_s:.3f}'
            values['input frame_id'] = ', '.join(sorted(map(repr, self.input_frame_ids)))
        values.update(field_values)
        values.update({f'rejected: {reason}': n for reason, n in sorted(self.rejected.items())})
        values.update({f'caveat: {reason}': n for reason, n in sorted(self.caveats.items())})
        values.update({f'incompatible QoS: {topic}': n
                       for topic, n in sorted(self.incompatible_qos.items())})
        values.update({f'device {key}': value for key, value in device_info.items()})
        level = max((lvl for lvl, _ in problems), default=OK)
        return level, '; '.join(text for _, text in problems) or 'running', values
