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

"""The magnetic field on its way to the filter: checked, calibrated, the newest kept.

Fields arrive at their own rate, from ``imu/mag`` (``sensor_msgs/MagneticField``
in its CDR bytes, topic mode) or from the device's magnetometer.  Each is
checked (rejections counted by reason, apart from the IMU's inputs),
calibrated where a field calibration is given, kept as the newest and,
from a device, published on ``imu/mag`` (and as read on ``imu/mag_raw``).
The IMU stream takes the newest field once, with the next IMU sample
(:meth:`FieldInput.take`): it never waits for one, so an IMU sample is
never held back or dropped, and output flows from the first IMU sample
whether a field ever arrives or not.
"""

import math

from imu_dcm_fusion.ros import cdr
from imu_dcm_fusion.ros.stamps import RateMeter, ReasonCounter

# sensor_msgs/MagneticField after its header: the field, its 3x3 covariance.
MAGNETIC_FIELD_FLOAT64_COUNT = 12
# The geomagnetic field is 25-65 uT; a magnet at the board a few mT.  A norm
# above this is a field in another unit (uT, gauss), never tesla.
MAX_FIELD_T = 0.01


class FieldInput:
    """The newest magnetic field sample, for the IMU stream to take.

    Parameters
    ----------
    reject : callable
        ``reject(reason, detail)``: a throttled warning (the pipeline's).
    frame_id : callable
        Returns the frame_id of the published ``imu/mag`` (str).
    publish : callable or None
        Device sources: takes the CDR bytes of ``imu/mag``.
    publish_raw : callable or None
        Device sources: takes the CDR bytes of ``imu/mag_raw`` (the field
        as read, before the calibration; for ``calibrate --live``).
    calibrate : callable or None
        ``calibrate(field_t) -> field_t``: hard and soft iron removed.
    noise_t : float
        Device sources: the part's noise per axis, for the covariance.

    Attributes
    ----------
    received : RateMeter
        Fields that arrived.
    used : int
        Fields handed to the IMU stream.
    rejected : ReasonCounter
        Fields refused, by reason.
    newest_t : tuple or None
        The newest accepted field, tesla, calibrated.

    """

    def __init__(self, reject, frame_id, publish=None, calibrate=None, noise_t=0.0,
                 publish_raw=None):
        self._reject = reject
        self._frame_id = frame_id
        self.publish = publish
        self.publish_raw = publish_raw
        self.calibrate = calibrate
        self.noise_t = noise_t
        self.received = RateMeter()
        self.used = 0
        self.rejected = ReasonCounter()
        self.newest_t = None
        self._pending = None
        self._codecs = {}
        self._last_stamp_ns = -1

    def _codec(self, frame_id):
        codec = self._codecs.get(frame_id)
        if codec is None:
            self._codecs.clear()  # one frame_id in use at a time
            codec = self._codecs[frame_id] = cdr.StampedFloat64Codec(
                MAGNETIC_FIELD_FLOAT64_COUNT, frame_id)
        return codec

    def _refuse(self, reason, detail=''):
        self.rejected[reason] += 1
        self._reject('field ' + reason, f'magnetic field rejected: {reason}'
                     + (f': {detail}' if detail else '') + f' ({self.rejected[reason]} so far)')

    def _accept(self, field_t):
        """Check a field; return it calibrated, or None (counted)."""
        if not all(map(math.isfinite, field_t)):
            self._refuse('non-finite field')
            return None
        norm_t = math.sqrt(sum(v * v for v in field_t))
        if norm_t == 0.0:
            self._refuse('zero field', 'a magnetometer that reads nothing')
            return None
        if norm_t > MAX_FIELD_T:
            self._refuse('field not in tesla', f'norm {norm_t:.4g}, above {MAX_FIELD_T} T '
                         '(sensor_msgs/MagneticField is in tesla)')
            return None
        if self.calibrate is not None:
            field_t = tuple(self.calibrate(field_t))
        self.newest_t = self._pending = field_t
        return field_t

    def take_cdr(self, data):
        """Take one ``sensor_msgs/MagneticField`` in its CDR bytes (topic mode)."""
        self.received.total += 1
        try:
            _, nanosec, _, values = self._codec('').decode(data)
        except cdr.MalformedMessage as error:
            self._refuse('malformed message', str(error))
            return
        if nanosec >= 1_000_000_000:
            self._refuse('invalid stamp', f'nanosec {nanosec} >= 1e9')
            return
        self._accept(values[0:3])

    def take_device(self, stamp_ns, field_t):
        """Take a field from the device's magnetometer, IMU axes; publish it on ``imu/mag``.

        Stamps are made strictly increasing (a step of the node's clock
        against the device's must not reorder them).
        """
        self.received.total += 1
        stamp_ns = max(stamp_ns, self._last_stamp_ns + 1)
        self._last_stamp_ns = stamp_ns
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        if self.publish_raw is not None:
            self.publish_raw(self._encode(sec, nanosec, field_t))
        field_t = self._accept(field_t)
        if field_t is not None and self.publish is not None:
            self.publish(self._encode(sec, nanosec, field_t))

    def _encode(self, sec, nanosec, field_t):
        variance = self.noise_t ** 2
        return self._codec(self._frame_id()).encode(sec, nanosec, (
            *field_t, variance, 0.0, 0.0, 0.0, variance, 0.0, 0.0, 0.0, variance))

    def take(self):
        """Return the newest field not taken yet (tesla, IMU axes), or None."""
        field_t, self._pending = self._pending, None
        if field_t is not None:
            self.used += 1
        return field_t

    def report(self, elapsed_s):
        """Return ``(problems, values)`` for /diagnostics: fresh rejections, counters."""
        fresh = self.rejected.new_since_report()
        problems = (['magnetic fields rejected: ' + ', '.join(
            f'{reason} x{n}' for reason, n in sorted(fresh.items()))] if fresh else [])
        newest = ('' if self.newest_t is None
                  else '[' + ', '.join(f'{v * 1e6:.2f}' for v in self.newest_t) + ']')
        values = {'field rate (Hz)': f'{self.received.rate_hz(elapsed_s):.1f}',
                  'fields': self.received.total, 'fields used': self.used,
                  'field newest (uT)': newest}
        values.update({f'field rejected: {reason}': n
                       for reason, n in sorted(self.rejected.items())})
        return problems, values
