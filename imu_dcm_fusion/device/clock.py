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

"""The stamp clock: sample stamps from a sample count, steered to follow the host clock.

A sensor sampling on its own oscillator (off by up to about +-1 % and
drifting with temperature) delivers samples in batches; this servo gives
each one a stamp on the host clock.  Sample ``i`` is stamped one *step*
after sample ``i - 1``, and once per window a proportional-integral loop
steers the step so that the stamps follow the host clock.  No ROS, no
bus: the driver feeds it the time of each FIFO count and the index of
the newest sample counted.  Until the loop's first time constant has
passed, the period is not learnt by the loop's integrator but measured
outright (frequency acquisition, as NTP servers do at start): a chip 1 %
off is then locked in seconds instead of a minute.  docs/driver.md
derives the loop and gives its measured convergence.
"""

import dataclasses
import math

# Windows of a second hold enough polls for their lower envelope to find
# the phase; ten windows for the time constant keep a window's envelope
# noise out of the step.
WINDOW_S = 1.0
TIME_CONSTANT_S = 10.0
MAX_RATE_ERROR = 0.03
MAX_SLEW = 0.01


@dataclasses.dataclass(frozen=True)
class ServoSettings:
    """Settings of the clock servo.

    Attributes
    ----------
    window_s : float
        The servo steers once per window; the lower envelope of a window's
        offsets measures the phase error.
    time_constant_s : float
        Both poles of the loop at ``1 - window_s / time_constant_s``.
    max_rate_error : float
        The period estimate stays within this fraction of nominal.
    max_slew : float
        The phase slew changes the step by at most this fraction of nominal,
        so stamps always increase.

    Raises
    ------
    ValueError
        Naming the bad field.

    """

    window_s: float = WINDOW_S
    time_constant_s: float = TIME_CONSTANT_S
    max_rate_error: float = MAX_RATE_ERROR
    max_slew: float = MAX_SLEW

    def __post_init__(self):
        """Check every field."""
        for name in ('window_s', 'time_constant_s'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a positive number, got {value!r}')
        if not self.window_s < self.time_constant_s:
            raise ValueError(f'window_s ({self.window_s!r}) must be shorter than '
                             f'time_constant_s ({self.time_constant_s!r})')
        for name in ('max_rate_error', 'max_slew'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < 0.5):
                raise ValueError(f'{name} must be in (0, 0.5), got {value!r}')


class StampClock:
    """Stamps ``stamp(i) = ref_stamp + (i - ref_index) * step`` with a servo on ``step``.

    Parameters
    ----------
    nominal_period_s : float
        The sample period the sensor was configured for.
    settings : ServoSettings or None

    Attributes
    ----------
    period_est_s : float
        The estimate of the sensor's true period; it survives
        :meth:`anchor` (the same oscillator).
    offset_s : float
        The last window's lower-envelope offset: host time minus stamp.

    """

    def __init__(self, nominal_period_s, settings=None):
        """Start at the nominal period, anchored at time 0 before sample 0."""
        if not (math.isfinite(nominal_period_s) and nominal_period_s > 0):
            raise ValueError(f'nominal_period_s must be positive, got {nominal_period_s!r}')
        self.settings = settings if settings is not None else ServoSettings()
        self.nominal_period_s = nominal_period_s
        self.period_est_s = nominal_period_s
        self.offset_s = 0.0
        # Whether the period is still measured (see _measure_period_s), and
        # the (host time, index) of the first envelope point it is measured
        # from and of the current window's envelope point.
        self._acquiring = True
        self._acquisition_origin = None
        self._envelope_point = None
        self.anchor(0.0, 0)

    def anchor(self, t_anchor_s, next_index, after=None):
        """Stamp sample ``next_index`` at ``t_anchor_s + step / 2``, never before ``after``.

        For a FIFO (re)started at ``t_anchor_s``: the next sample's true
        instant lies in ``(t_anchor_s, t_anchor_s + period]``.  Stamps that
        ran ahead of the host clock (a chip's fast oscillator while the loop
        pulls in, see docs/driver.md) would make that a step back in time;
        so when it would bring the next sample closer to the last one given
        out than the servo ever steps (``1 - max_slew`` of the period
        estimate), the stamps continue from that one instead, a period
        estimate per index, and the servo slews the phase error out as any
        other (at most ``max_slew`` of a period per sample).

        Parameters
        ----------
        t_anchor_s : float
        next_index : int
        after : tuple of (int, float) or None
            The index and stamp of the last sample given out, on this
            clock's time base; None: no sample yet.

        Returns
        -------
        bool
            True when the anchor would have moved the stamps back and the
            clock slews instead.

        """
        # The phase slew belonged to the old anchor; the period is the sensor's.
        period_s = self.period_est_s
        self._step_s = period_s
        self._ref_index = next_index - 1
        self._ref_stamp_s = t_anchor_s - 0.5 * period_s
        self._window_start_s = t_anchor_s
        self._window_index = next_index
        self._envelope_s = math.inf
        # Indices across a FIFO restart are estimated from the time lost:
        # the period is measured again from a point after it.
        self._acquisition_origin = None
        if after is None:
            return False
        last_index, last_stamp_s = after
        # Only the last stamp given out counts: samples lost since were never stamped.
        if self.stamp_s(next_index) >= last_stamp_s + (1 - self.settings.max_slew) * period_s:
            return False
        # An index that restarted (a new stream) counts as the next one.
        self._ref_index = next_index - max(1, next_index - last_index)
        self._ref_stamp_s = last_stamp_s
        return True

    def stamp_s(self, index):
        """Return the stamp of sample ``index`` (int or integer array)."""
        return self._ref_stamp_s + (index - self._ref_index) * self._step_s

    def track(self, t_count_s, newest_index):
        """Feed the offset of one count; once a window, steer the step.

        Call after the samples up to ``newest_index`` were stamped: the
        loop re-bases on the newest, so no stamp already given out moves,
        and the step stays above ``1 - max_rate_error - max_slew`` of the
        nominal period, so stamps always increase.

        Parameters
        ----------
        t_count_s : float
            Host time read just after the count: never earlier than the
            newest sample counted, so the lower envelope of
            ``t_count_s - stamp(newest)`` over a window measures the phase
            error (plus the smallest sample-to-count delay of the window).
        newest_index : int

        """
        s = self.settings
        offset_s = t_count_s - self.stamp_s(newest_index)
        if offset_s < self._envelope_s:
            self._envelope_s = offset_s
            self._envelope_point = (t_count_s, newest_index)
        samples = newest_index + 1 - self._window_index
        elapsed_s = t_count_s - self._window_start_s
        if elapsed_s < s.window_s or samples < 2:
            return
        phase_s = self._envelope_s
        # Critically damped PI loop, both poles at a = 1 - window / tau:
        # Kp = 2 (1 - a), Ki = (1 - a)^2.  Scaled by the window's real
        # length; capped so that polls stalled for long never make one
        # envelope steer the loop dead-beat.
        g = min(0.5, elapsed_s / s.time_constant_s)
        nominal = self.nominal_period_s
        lo, hi = nominal * (1 - s.max_rate_error), nominal * (1 + s.max_rate_error)
        measured_s = self._measure_period_s()
        if measured_s is None:
            period_s = self.period_est_s + g * g * phase_s / samples
        else:
            period_s = measured_s
        self.period_est_s = min(hi, max(lo, period_s))
        limit = s.max_slew * nominal
        slew = min(limit, max(-limit, 2 * g * phase_s / samples))
        self._ref_stamp_s = self.stamp_s(newest_index)
        self._ref_index = newest_index
        self._step_s = self.period_est_s + slew
        self.offset_s = phase_s
        self._window_start_s = t_count_s
        self._window_index = newest_index + 1
        self._envelope_s = math.inf

    def _measure_period_s(self):
        """Take the window's envelope point into the frequency acquisition; return its period.

        None at its first window (the point becomes the origin the period is
        measured from) and once it is over (the call that finds the baseline
        a time constant long ends it).  The envelope points of two windows are samples seen with
        about the least delay of their windows, so the host time between
        them over the samples between them is the true period, to within
        the spread of those delays over the time between them.  The integrator would
        take a time constant or two to learn the period (a chip 1 % off: a
        stamp error of 40 ms, 1 ms still after a minute); the measurement
        has it after the second window.  Once its baseline spans a time
        constant it is as good as the loop's own estimate, which takes
        over from it.
        """
        if not self._acquiring:
            return None
        point = self._envelope_point
        origin = self._acquisition_origin
        if origin is None:
            self._acquisition_origin = point
            return None
        elapsed_s = point[0] - origin[0]
        if elapsed_s >= self.settings.time_constant_s:
            self._acquiring = False
            return None
        samples = point[1] - origin[1]
        return elapsed_s / samples if samples > 0 and elapsed_s > 0 else None
