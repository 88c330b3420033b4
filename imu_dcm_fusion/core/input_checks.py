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

"""What a stream of samples says about itself: inputs missing, units that are not SI.

No ROS here: the node runs both checks on its input and reports them on
``/diagnostics``; the offline tools run :func:`unit_doubts_per_second` on
each recording and warn.  Neither changes a sample: a doubt is reported,
never acted on by guess.
"""

import math


class MissingInputEstimate:
    """Count inputs missing from a steady stream, from the steps between its stamps.

    DDS drops what a full queue cannot hold without telling the reader, so
    a dropped sample shows only as a longer step.  The period is tracked as
    the average of the ordinary steps (within half a period of it), and so
    is their jitter.  Once the jitter is under :attr:`MAX_JITTER` of a
    period (a stream stamped by its device, not on arrival), a step within
    a quarter period of ``k >= 2`` periods counts ``k - 1`` missing.  A
    stream that changes its rate is followed: :attr:`RATE_CHANGE_STEPS`
    steps in a row that the period does not explain, or that are the same
    multiple of it, make the last one the new period (the counts of such a
    run taken back).

    Attributes
    ----------
    missing : int
        Inputs estimated missing so far.

    """

    RATE_CHANGE_STEPS = 20
    MAX_JITTER = 0.05
    _AVERAGING = 0.01

    def __init__(self):
        self.missing = 0
        self.reset()

    def reset(self):
        """Forget the period (after a time jump or a gap); the count stays."""
        self._period_s = None
        self._jitter = 1.0  # unknown until ordinary steps have shown it
        self._run_multiple = 0
        self._run_steps = 0

    def observe(self, dt_s):
        """Take the step from the previous input's stamp to this one's, s (> 0)."""
        period_s = self._period_s
        if period_s is None:
            self._period_s = dt_s
            return
        ratio = dt_s / period_s
        multiple = round(ratio)
        if multiple == 1:
            self._period_s = period_s + self._AVERAGING * (dt_s - period_s)
            self._jitter += self._AVERAGING * (abs(ratio - 1.0) - self._jitter)
            self._run_steps = 0
            return
        counted = (multiple >= 2 and abs(ratio - multiple) <= 0.25
                   and self._jitter < self.MAX_JITTER)
        if not counted:
            multiple = 0  # unexplained: a run of these is a new rate too
        if multiple != self._run_multiple:
            self._run_multiple, self._run_steps = multiple, 0
        self._run_steps += 1
        if counted:
            self.missing += multiple - 1
        if self._run_steps == self.RATE_CHANGE_STEPS:
            if counted:
                self.missing -= self._run_steps * (multiple - 1)
            self._period_s = dt_s
            self._run_steps = 0


# Mean accelerometer norms that say the unit is not m/s^2: what an Arduino
# or rosserial driver in g or milli-g would send at rest or in ordinary motion.
ACCEL_UNIT_SIGNS = (('g', 0.5, 2.0), ('milli-g', 500.0, 2000.0))


def _cross_norm(a, b):
    x = a[1] * b[2] - a[2] * b[1]
    y = a[2] * b[0] - a[0] * b[2]
    z = a[0] * b[1] - a[1] * b[0]
    return math.sqrt(x * x + y * y + z * z)


class UnitsCheck:
    """Doubt the input's units from what the samples say about gravity.

    Two signs, each over the samples since the last :meth:`report`:

    * The mean norm of the specific force is gravity, give or take the
      motion: 9.8 in m/s^2 (REP 103), 1 in g, 1000 in milli-g.
    * Tilting turns gravity in the body frame.  The turn the gyro
      predicts (the rotation perpendicular to gravity, summed over chunks
      of :attr:`CHUNK_S`) and the turn the accelerometer shows (between the
      chunks' mean directions) agree in rad/s, within noise and linear
      acceleration, which only add to the accelerometer's.  A gyro in
      deg/s predicts 57 times more: a gyro turn above
      :attr:`MIN_GYRO_TURN_RAD` and :attr:`MAX_TURN_RATIO` times the
      accelerometer's is doubted.

    The filter only uses the accelerometer's direction, but its free-fall,
    saturation and plausibility thresholds are in m/s^2, and a gyro in
    deg/s turns the estimate 57 times too far.
    """

    CHUNK_S = 0.05
    MIN_ACCEL_SAMPLES = 50
    MIN_GYRO_TURN_RAD = 0.5
    MAX_TURN_RATIO = 10.0

    def __init__(self):
        self._direction = None
        self._start_window()
        self._start_chunk()

    def _start_window(self):
        self._norm_sum = 0.0
        self._count = 0
        self._gyro_turn_rad = 0.0
        self._accel_turn_rad = 0.0

    def _start_chunk(self):
        self._chunk_s = 0.0
        self._accel_sum = [0.0, 0.0, 0.0]
        self._rotation_rad = [0.0, 0.0, 0.0]

    def observe(self, gyro_rad_s, accel_m_s2, dt_s):
        """Take one accepted sample and the step since the previous one, s."""
        ax, ay, az = accel_m_s2
        self._norm_sum += math.sqrt(ax * ax + ay * ay + az * az)
        self._count += 1
        a, r = self._accel_sum, self._rotation_rad
        a[0] += ax
        a[1] += ay
        a[2] += az
        r[0] += gyro_rad_s[0] * dt_s
        r[1] += gyro_rad_s[1] * dt_s
        r[2] += gyro_rad_s[2] * dt_s
        self._chunk_s += dt_s
        if self._chunk_s < self.CHUNK_S:
            return
        norm = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        if norm > 0.0:
            direction = (a[0] / norm, a[1] / norm, a[2] / norm)
            if self._direction is not None:
                self._gyro_turn_rad += _cross_norm(r, self._direction)
                self._accel_turn_rad += _cross_norm(self._direction, direction)
            self._direction = direction
        self._start_chunk()

    def report(self):
        """Return ``(mean accelerometer norm, doubts)`` since the last report; start anew.

        The norm is NaN without samples; ``doubts`` maps ``'accel units'``
        and ``'gyro units'``, where doubted, to a sentence for the user.
        """
        count = self._count
        mean = self._norm_sum / count if count else math.nan
        doubts = {}
        if count >= self.MIN_ACCEL_SAMPLES:
            for unit, low, high in ACCEL_UNIT_SIGNS:
                if low < mean < high:
                    doubts['accel units'] = (f'accelerometer norm averages {mean:.3f} over '
                                             f'{count} samples: in {unit} rather than m/s^2 '
                                             '(REP 103)?')
        gyro, accel = self._gyro_turn_rad, self._accel_turn_rad
        if gyro > self.MIN_GYRO_TURN_RAD and gyro > self.MAX_TURN_RATIO * accel:
            doubts['gyro units'] = (f'the gyro turned gravity by {gyro:.2f} rad, the '
                                    f'accelerometer saw {accel:.2f} rad: gyro in deg/s rather '
                                    'than rad/s (REP 103), or an accelerometer that does not '
                                    'follow the motion?')
        self._start_window()
        return mean, doubts


def unit_doubts_per_second(recording):
    """Run :class:`UnitsCheck` over a recording with one report a second.

    Parameters
    ----------
    recording : imu_dcm_fusion.core.recording.Recording

    Returns
    -------
    list of (float, dict)
        Per second: the mean accelerometer norm and the doubts, as
        :meth:`UnitsCheck.report` returns them.

    """
    check = UnitsCheck()
    t_s = recording.time_s.tolist()
    reports = []
    next_report_s = t_s[0] + 1.0 if t_s else 0.0
    previous_s = t_s[0] if t_s else 0.0
    for t, gyro, accel in zip(t_s, recording.gyro_rad_s.tolist(),
                              recording.accel_m_s2.tolist()):
        check.observe(gyro, accel, t - previous_s)
        previous_s = t
        if t >= next_report_s:
            reports.append(check.report())
            next_report_s += 1.0
    return reports


def recording_unit_doubts(recording, share=0.25):
    """Return one sentence per unit doubted in at least ``share`` of a recording's seconds."""
    reports = unit_doubts_per_second(recording)
    sentences = []
    for key in ('accel units', 'gyro units'):
        doubted = [doubts[key] for _, doubts in reports if key in doubts]
        if reports and len(doubted) >= share * len(reports):
            sentences.append(f'{doubted[0]} (doubted in {len(doubted)} of {len(reports)} s)')
    return sentences
