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

"""The node's input rules and counters, without ROS: stamps, full scale, rates, reasons.

Used by :class:`~imu_dcm_fusion.ros.pipeline.SamplePipeline`; each rule is a
small class or function that tests drive with plain numbers.
"""

import collections
import enum
import math

import numpy as np

from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2
from imu_dcm_fusion.device import clock as stamp_clock

# The variance of a heading uniform on [-pi, pi): what a 6-axis filter
# honestly knows about yaw in ENU (REP 145 wants a value, not -1, since
# orientation is provided).
UNKNOWN_YAW_VARIANCE_RAD2 = math.pi ** 2 / 3.0


class Verdict(enum.Enum):
    """What the stamp gate says about a sample's time."""

    FIRST = 'first sample'
    OK = 'ok'
    DUPLICATE = 'duplicate stamp'
    OUT_OF_ORDER = 'stamp out of order'
    GAP = 'gap in stamps'
    JUMP_BACK = 'time jumped back'


class StampGate:
    """Turn sample stamps into integration steps, refusing the ones that lie.

    The filter integrates the gyro over ``dt``; a wrong ``dt`` rotates the
    estimate by a wrong angle, so only a plausible step passes:

    * ``0 < dt <= max_gap_s``: OK, integrate over ``dt``;
    * ``dt == 0``: a duplicate, skipped;
    * ``-jump_back_s <= dt < 0``: out of order, skipped (the later stamp
      stays the reference);
    * ``dt < -jump_back_s``: time restarted (a bag loop, a sensor reboot):
      the caller resets the filter and this sample starts afresh;
    * ``dt > max_gap_s``: samples were lost; the sample is not integrated
      but becomes the new reference, so integration resumes with it.

    ``max_gap_s`` is the filter's ``max_dt_s``: one rule owns the gap.
    An OK or FIRST sample becomes the reference only when the caller
    :meth:`commit` s it (after the filter used it), so that a sample the
    filter refuses does not shorten the next step.

    Parameters
    ----------
    max_gap_s : float
    jump_back_s : float

    """

    def __init__(self, max_gap_s, jump_back_s):
        self.max_gap_s = max_gap_s
        self.jump_back_s = jump_back_s
        self.reset()

    def reset(self):
        """Forget the reference stamp; the next sample is a first one."""
        self._last_s = None

    def check(self, t_s):
        """Classify a stamp; re-anchor on a gap or a jump back, as the rules above say.

        Parameters
        ----------
        t_s : float
            Sample time, s.

        Returns
        -------
        tuple of (Verdict, float)
            The verdict and the step to integrate (0 unless OK).

        """
        last = self._last_s
        if last is None:
            return Verdict.FIRST, 0.0
        dt = t_s - last
        if 0.0 < dt <= self.max_gap_s:
            return Verdict.OK, dt
        if dt == 0.0:
            return Verdict.DUPLICATE, 0.0
        if dt > 0.0:
            self._last_s = t_s
            return Verdict.GAP, 0.0
        if dt >= -self.jump_back_s:
            return Verdict.OUT_OF_ORDER, 0.0
        self._last_s = t_s
        return Verdict.JUMP_BACK, 0.0

    def commit(self, t_s):
        """Make ``t_s`` the reference of the next step."""
        self._last_s = t_s


# Consecutive stamps beyond the horizon, with one lead on the node's clock,
# that make the lead the publisher clock's offset: long enough that one
# wild stamp (or a few) cannot set it, short against the 400 messages of a
# couple of seconds.
PUBLISHER_CLOCK_RUN = 10
# Period, in stamp time, of the clock readings that watch for a publisher
# clock behind the node's, s.
PUBLISHER_CLOCK_CHECK_S = 1.0


class PublisherClock:
    """Topic mode: refuse stamps from the future, learn a publisher clock's constant offset.

    One stamp from the far future (a corrupted ``sec`` field) would
    otherwise become the gate's reference, and every good sample after it
    would look like a jump back in time: a stamp further than
    ``tolerance_s`` ahead of the node's clock plus the learnt offset is
    refused.  A publisher whose clock runs ahead of the node's (no time
    sync, NTP not settled) sends nothing but such stamps; once
    :data:`PUBLISHER_CLOCK_RUN` consecutive ones agree on their lead within
    ``tolerance_s`` and advance, their lead becomes the offset and
    ``on_offset`` is called with it; the rule then counts from the
    publisher's clock.  A clock behind is seen from readings one
    stamp-second apart: two in a row that agree on a lag beyond
    ``tolerance_s`` make it the offset as well (reported; the rule stays on
    the node's clock, so that a replay faster than real time is never
    taken for the future).  Either way the stamps are used as they come.

    The clock is read only when a stamp passes the horizon of the previous
    reading or the next check time, so the check costs two comparisons per
    sample.  A clock reading 0 (simulated time before the first ``/clock``)
    is unknown: nothing is refused.

    Parameters
    ----------
    tolerance_s : float
        0 turns the check off (and the learning with it).
    clock_s : callable
        Returns the node's time, s.
    on_offset : callable or None
        Called with the offset, s (positive: the publisher is ahead), each
        time one is learnt.

    """

    def __init__(self, tolerance_s, clock_s, on_offset=None):
        self.tolerance_s = tolerance_s
        self.offset_s = 0.0
        self._clock_s = clock_s
        self._on_offset = on_offset
        self.reset()

    def reset(self):
        """Forget the horizon and the runs (after the clock may have jumped); keep the offset."""
        self._horizon_s = -math.inf
        self._next_check_s = -math.inf
        self._run = 0
        self._run_lead_s = 0.0
        self._run_last_s = -math.inf
        self._lag_s = None

    def is_future(self, t_s):
        """Tell whether ``t_s`` lies beyond the clock plus the offset and the tolerance."""
        if t_s <= self._horizon_s and t_s < self._next_check_s:
            self._run = 0
            return False
        if self.tolerance_s <= 0.0:
            return False
        now_s = self._clock_s()
        if now_s <= 0.0:
            return False
        lead_s = t_s - now_s
        self._next_check_s = t_s + PUBLISHER_CLOCK_CHECK_S
        self._horizon_s = now_s + max(self.offset_s, 0.0) + self.tolerance_s
        if t_s <= self._horizon_s:
            self._run = 0
            self._watch_lag(lead_s, now_s)
            return False
        if (self._run and abs(lead_s - self._run_lead_s) <= self.tolerance_s
                and t_s > self._run_last_s):
            self._run += 1
        else:
            self._run, self._run_lead_s = 1, lead_s
        self._run_last_s = t_s
        if self._run < PUBLISHER_CLOCK_RUN:
            return True
        self._learn(lead_s, now_s)
        return False

    def _watch_lag(self, lead_s, now_s):
        if lead_s - self.offset_s >= -self.tolerance_s:
            self._lag_s = None
        elif self._lag_s is not None and abs(lead_s - self._lag_s) <= self.tolerance_s:
            self._learn(lead_s, now_s)
        else:
            self._lag_s = lead_s

    def _learn(self, lead_s, now_s):
        self.offset_s = lead_s
        self._run = 0
        self._lag_s = None
        self._horizon_s = now_s + max(lead_s, 0.0) + self.tolerance_s
        if self._on_offset is not None:
            self._on_offset(lead_s)


# A reading at or above this share of the sensor's full scale is clipped.
FULL_SCALE_SHARE = 0.99


def full_scale_limits(gyro_range_dps, accel_range_g, gravity_m_s2=STANDARD_GRAVITY_M_S2):
    """Return the readings above which an MPU-6050 output is clipped.

    Parameters
    ----------
    gyro_range_dps : int
        Gyro full scale, deg/s.
    accel_range_g : int
        Accelerometer full scale, standard g.
    gravity_m_s2 : float

    Returns
    -------
    tuple of (float, float)
        Gyro limit in rad/s and accelerometer limit in m/s^2, each
        :data:`FULL_SCALE_SHARE` of the full scale.

    """
    return (FULL_SCALE_SHARE * math.radians(gyro_range_dps),
            FULL_SCALE_SHARE * accel_range_g * gravity_m_s2)


def diagonal_covariance(xx, yy, zz):
    """Return a row-major 3x3 covariance (a 9-tuple) with the given variances on the diagonal."""
    return (xx, 0.0, 0.0, 0.0, yy, 0.0, 0.0, 0.0, zz)


def all_finite(values):
    """Tell whether every number in ``values`` (a sequence or a NumPy array) is finite."""
    return all(map(math.isfinite, values))


def overload_reason(input_hz, max_input_rate_hz, thread_cpu_share, max_cpu_share=0.9):
    """Say why the input is more than the node can or should take, or return ''.

    Parameters
    ----------
    input_hz : float
        Samples handled per second over the last diagnostics period.
    max_input_rate_hz : float
        Configured ceiling; 0 = none.
    thread_cpu_share : float
        CPU time of the executor thread over the period, as a share of one
        core.  Near 1 the thread cannot keep up and the middleware drops
        what the queue cannot hold, even below the rate ceiling.
    max_cpu_share : float

    Returns
    -------
    str

    """
    reasons = []
    if max_input_rate_hz > 0.0 and input_hz > max_input_rate_hz:
        reasons.append(f'input rate {input_hz:.0f} Hz above max_input_rate_hz '
                       f'{max_input_rate_hz:.0f} Hz')
    if thread_cpu_share > max_cpu_share:
        reasons.append(f'executor thread at {100.0 * thread_cpu_share:.0f} % of a core: '
                       'samples may be dropped')
    return '; '.join(reasons)


class RateMeter:
    """Count events and report their rate over the time since the last report."""

    def __init__(self):
        self.total = 0
        self._count_at_report = 0

    def rate_hz(self, elapsed_s):
        """Return the events per second since the previous call."""
        count = self.total - self._count_at_report
        self._count_at_report = self.total
        return count / elapsed_s if elapsed_s > 0.0 else 0.0


class ReasonCounter(collections.Counter):
    """Events (rejected inputs, caveats) by reason, with the count at the previous report."""

    def __init__(self):
        super().__init__()
        self._reported = collections.Counter()

    def new_since_report(self):
        """Return ``{reason: count}`` of the events since the previous call."""
        fresh = {reason: n - self._reported[reason] for reason, n in self.items()
                 if n > self._reported[reason]}
        self._reported = collections.Counter(self)
        return fresh


# A reading of the two clocks is bracketed by two device clock readings;
# half the bracket bounds its error.  Wider ones (the thread preempted
# between the reads: tens of ms on a loaded machine) are not used, and
# this bound keeps a used one within half of the 1 kHz period.
MAX_BRACKET_S = 1e-3
# Readings taken at once to find the first shift: one of them is narrow
# unless the host is starved throughout.
FIRST_READINGS = 5
# A lead of the node's clock beyond this is followed at once (NTP setting
# the clock of a board without a real-time clock at boot): slewing it out
# would take 100 s per second.
STEP_FORWARD_S = 0.1


class DeviceTimeShift:
    """Put device stamps on the node's clock; the shift slews, and never steps back.

    The device's stamps are on the driver's monotonic clock; ROS stamps are
    on the node's clock (system time).  Reading one clock after the other
    gives their difference, plus however long the thread was held between
    the reads; used per poll as it came, that error moved a whole batch's
    stamps back by up to tens of ms on a loaded machine.  So each reading
    of the node's clock is bracketed by two of the device clock and kept
    only when the bracket is within :data:`MAX_BRACKET_S`, and the shift
    applied moves toward the last kept reading by at most ``max_slew`` of
    the device time elapsed (the stamp servo's slew,
    :data:`~imu_dcm_fusion.device.clock.MAX_SLEW`): stamps then always increase,
    at least ``1 - max_slew`` of the device's own step apart, whatever the
    node's clock does.  A node clock that moved back (an NTP step,
    ``date -s``) is slewed out, counted in :attr:`slews_back`; one that
    moved ahead by more than :data:`STEP_FORWARD_S` is followed at once,
    counted in :attr:`steps_forward`.

    Parameters
    ----------
    device_clock_s : callable
        The driver's clock, s.
    node_clock_ns : callable
        The node's clock, integer ns.
    max_slew : float

    """

    def __init__(self, device_clock_s, node_clock_ns, max_slew=stamp_clock.MAX_SLEW):
        self._device_clock_s = device_clock_s
        self._node_clock_ns = node_clock_ns
        self.max_slew = max_slew
        self.slews_back = 0
        self.steps_forward = 0
        self.target_ns = None  # the last kept reading
        self._shift_ns = 0  # ns, applied at device time _at_s
        self._at_s = -math.inf

    def read(self):
        """Return one bracketed reading: ``(node minus device clock in ns, bracket in s)``."""
        before_s = self._device_clock_s()
        node_ns = self._node_clock_ns()
        after_s = self._device_clock_s()
        return node_ns - round(0.5 * (before_s + after_s) * 1e9), after_s - before_s

    def measure(self):
        """Take a reading; keep it if its bracket is narrow (the first: the best of a few)."""
        if self.target_ns is None:
            offset_ns, _ = min((self.read() for _ in range(FIRST_READINGS)),
                               key=lambda reading: reading[1])
            self.target_ns = offset_ns
            self._shift_ns = offset_ns
            return
        offset_ns, bracket_s = self.read()
        if bracket_s > MAX_BRACKET_S:
            return
        if offset_ns < self.target_ns - MAX_BRACKET_S * 1e9:
            self.slews_back += 1
        self.target_ns = offset_ns

    def stamps_ns(self, time_s):
        """Return the node-clock stamps (int64 ns) of device times ``time_s`` (increasing).

        Call :meth:`measure` first (once per batch).
        """
        time_s = np.asarray(time_s, dtype=float)
        target_ns = self.target_ns
        if target_ns > self._shift_ns + STEP_FORWARD_S * 1e9:
            self.steps_forward += 1
            self._shift_ns = target_ns
        # The shift moves toward the target along the device time, at most
        # max_slew of it: per sample, so a slew never bunches a batch.  In
        # integer ns from the target: a float of ROS time resolves 256 ns.
        lag_ns = self._shift_ns - target_ns
        reach_ns = self.max_slew * 1e9 * np.maximum(time_s - self._at_s, 0.0)
        lag_ns = np.sign(lag_ns) * np.maximum(abs(lag_ns) - reach_ns, 0.0)
        stamps_ns = np.round(time_s * 1e9).astype(np.int64) + np.round(lag_ns).astype(np.int64)
        if len(time_s):
            self._shift_ns = target_ns + int(round(lag_ns[-1]))
            self._at_s = float(time_s[-1])
        return stamps_ns + target_ns

    def stamp_ns(self, time_s):
        """Return the node-clock stamp (int ns) of one device time at the shift applied now.

        For a second stream on the same device clock (the magnetometer
        behind the chip): its stamps take the shift the IMU samples get,
        with no reading and no slew step of their own, so that both streams
        stay on one time base.
        """
        if self.target_ns is None:
            self.measure()
        return round(time_s * 1e9) + self._shift_ns

    @property
    def slewing_s(self):
        """How far the applied shift still is from the target, s (positive: stamps ahead)."""
        return 0.0 if self.target_ns is None else (self._shift_ns - self.target_ns) * 1e-9
