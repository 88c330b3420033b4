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

"""The joint node's pipeline, without ROS: two orientation streams -> pairs -> joint -> outputs.

:class:`JointPipeline` takes the CDR bytes of the two ``sensor_msgs/Imu``
streams (``proximal/imu/data``, ``distal/imu/data``) as the joint node's
raw subscriptions deliver them, refuses what it cannot use (counted by
stream and reason), pairs the rest by stamp
(:class:`~imu_dcm_fusion.core.pairing.StreamPairer`, the proximal stream
leading), runs the :class:`~imu_dcm_fusion.core.joint.JointEstimator` on
each pair and hands the results to plain callables.
:meth:`JointPipeline.report` is the diagnostics report.  The rclpy node
(:mod:`imu_dcm_fusion.ros.joint_node`) is a thin shell around it; tests
drive it in-process with lists as outputs.
"""

import dataclasses
import math
import time

from imu_dcm_fusion.core import joint, pairing
from imu_dcm_fusion.ros import cdr
from imu_dcm_fusion.ros.pipeline import OK, WARN, WARN_THROTTLE_S
from imu_dcm_fusion.ros.stamps import PublisherClock, RateMeter, ReasonCounter

PROXIMAL, DISTAL = pairing.LEAD, pairing.OTHER
STREAMS = ('proximal', 'distal')
# What each stream's header says about its orientation (REP 145: -1 = not provided).
NO_ORIENTATION_COVARIANCE = -1.0
ZERO_STAMP = 'zero stamp: receive time used'
NOT_AFTER_PUBLISHED = 'stamp not after the last published'
NO_RELATIVE_HEADING = 'relative heading not known yet'


@dataclasses.dataclass
class JointOutputs:
    """Where the results go.

    Attributes
    ----------
    joint_state : callable
        ``joint_state(sec, nanosec, names, positions_rad, velocities_rad_s)``.
    orientation : callable
        ``orientation(sec, nanosec, frame_id, q_wxyz)``: the distal sensor's
        orientation relative to the proximal sensor's.

    """

    joint_state: object
    orientation: object


def hinge_rate_rad_s(q_rel_wxyz, axis_prox, gyro_prox_rad_s, gyro_dist_rad_s):
    """Return the joint's rate about the hinge axis: ``j1 · (R_rel ω_dist − ω_prox)``.

    ``q_rel`` maps distal-sensor vectors into the proximal sensor frame, so
    ``R_rel ω_dist − ω_prox`` is the distal segment's rate relative to the
    proximal one in the proximal frame; its part along the axis is the
    hinge angle's derivative.
    """
    w, x, y, z = q_rel_wxyz
    vx, vy, vz = gyro_dist_rad_s
    # v + 2 w (u × v) + 2 u × (u × v), u = (x, y, z): the rotation of v by q.
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    rx = vx + 2.0 * (w * cx + y * cz - z * cy)
    ry = vy + 2.0 * (w * cy + z * cx - x * cz)
    rz = vz + 2.0 * (w * cz + x * cy - y * cx)
    px, py, pz = gyro_prox_rad_s
    ax, ay, az = axis_prox
    return ax * (rx - px) + ay * (ry - py) + az * (rz - pz)


class _Stream:
    """One input stream's counters and clock."""

    def __init__(self, future_stamp_tolerance_s, clock_s):
        self.inputs = RateMeter()
        self.rejected = ReasonCounter()
        self.caveats = ReasonCounter()
        self.publisher_clock = PublisherClock(future_stamp_tolerance_s, clock_s)
        self.frame_id = b''
        self.latency_sum_s = 0.0
        self.latency_count = 0

    def latency_ms(self):
        """Mean receive time minus stamp since the previous call, ms (nan without samples)."""
        mean = (1e3 * self.latency_sum_s / self.latency_count if self.latency_count
                else math.nan)
        self.latency_sum_s, self.latency_count = 0.0, 0
        return mean


class JointPipeline:
    """Pair the two streams, run the joint estimator, publish; count everything.

    Parameters
    ----------
    estimator : imu_dcm_fusion.core.joint.JointEstimator
    pairer : imu_dcm_fusion.core.pairing.StreamPairer
    outputs : JointOutputs
    log : object
        With ``info(str)`` and ``warn(str)``.
    clock_ns : callable
        The node's time, ns (zero stamps, the future rule, latencies).
    joint_name : str
        The name in ``joint_states``.
    frame_id : str
        ``joint/orientation``'s frame_id; empty: the proximal input's.
    time_jump_back_s : float
        A stamp further back than this on either stream resets the pairing
        and the estimator (a bag loop, a restarted publisher).
    future_stamp_tolerance_s : float
        A stamp further ahead of the node's clock (plus a publisher clock's
        learnt offset) is refused; 0: no check.
    batch_pairs : bool
        True: pairs wait for :meth:`flush` (the node's timer); False: each
        goes through the estimator as soon as it is paired.

    """

    def __init__(self, estimator, pairer, outputs, log, clock_ns, joint_name='joint',
                 frame_id='', time_jump_back_s=1.0, future_stamp_tolerance_s=1.0,
                 batch_pairs=False):
        self.estimator = estimator
        self.pairer = pairer
        self.outputs = outputs
        self.log = log
        self.clock_ns = clock_ns
        self.joint_name = joint_name
        self.frame_id = frame_id
        self.time_jump_back_s = time_jump_back_s
        self.streams = [_Stream(future_stamp_tolerance_s, lambda: clock_ns() * 1e-9)
                        for _ in STREAMS]
        self._codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, '')
        self.published = RateMeter()
        self.not_published = ReasonCounter()
        self.time_resets = 0
        self.batch_pairs = batch_pairs
        self.estimate = None
        self._pending = []
        self._last_published_ns = -1
        self._unpaired_reported = {}
        self._time_resets_reported = 0
        self._warned_s = {}

    def set_future_stamp_tolerance(self, tolerance_s):
        """Change the future-stamp rule of both streams (their learnt offsets are forgotten)."""
        for stream in self.streams:
            stream.publisher_clock.tolerance_s = tolerance_s
            stream.publisher_clock.reset()

    # -- logging ---------------------------------------------------------------------

    def warn(self, key, message):
        """Log ``message`` unless ``key`` was logged within the last WARN_THROTTLE_S."""
        now_s = time.monotonic()
        if now_s - self._warned_s.get(key, -math.inf) >= WARN_THROTTLE_S:
            self._warned_s[key] = now_s
            self.log.warn(message)

    def _reject(self, index, reason, detail=''):
        stream = self.streams[index]
        stream.rejected[reason] += 1
        self.warn((index, reason), f'{STREAMS[index]} input rejected: {reason}'
                  + (f': {detail}' if detail else '') + f' ({stream.rejected[reason]} so far)')

    # -- input -----------------------------------------------------------------------

    def take_cdr(self, index, data):
        """Take one ``sensor_msgs/Imu`` of stream ``index`` (:data:`PROXIMAL`, :data:`DISTAL`)."""
        stream = self.streams[index]
        stream.inputs.total += 1
        try:
            sec, nanosec, frame_id, values = self._codec.decode(data)
        except cdr.MalformedMessage as error:
            self._reject(index, 'malformed message', str(error))
            return
        if nanosec >= 1_000_000_000:
            self._reject(index, 'invalid stamp', f'nanosec {nanosec} >= 1e9')
            return
        if values[4] == NO_ORIENTATION_COVARIANCE:
            self._reject(index, 'no orientation', 'orientation_covariance[0] is -1 (raw data? '
                         'subscribe to an orientation filter\'s output, imu/data)')
            return
        now_ns = self.clock_ns()
        if sec == 0 and nanosec == 0:
            t_ns = now_ns
            if not stream.caveats[ZERO_STAMP]:
                self.log.warn(f'{STREAMS[index]}: the publisher sets no stamps: the receive '
                              'time is used, and pairing by stamp is only as good as the '
                              'delivery')
            stream.caveats[ZERO_STAMP] += 1
        else:
            t_ns = sec * 1_000_000_000 + nanosec
            clock = stream.publisher_clock
            if clock.is_future(t_ns * 1e-9):
                self._reject(index, 'stamp in the future', f'{t_ns * 1e-9:.3f} s is more than '
                             f'{clock.tolerance_s} s ahead of the node\'s clock')
                return
            stream.latency_sum_s += (now_ns - t_ns) * 1e-9
            stream.latency_count += 1
        newest = self.pairer.newest_ns[index]
        if newest is not None and newest - t_ns > self.time_jump_back_s * 1e9:
            self._time_reset(index, t_ns)
        stream.frame_id = frame_id
        w = values[3]
        sample = pairing.StreamSample(t_ns, (w, values[0], values[1], values[2]),
                                      values[cdr.IMU_ANGULAR_VELOCITY],
                                      values[cdr.IMU_LINEAR_ACCELERATION])
        for pair in self.pairer.take(index, sample):
            if pair.other is not None:
                self._process(pair)
        if self.pairer.last_refused is not None:
            self._reject(index, self.pairer.last_refused.value)

    def _time_reset(self, index, t_ns):
        self.time_resets += 1
        self.warn('time reset', f'{STREAMS[index]}: time jumped back by more than '
                  f'{self.time_jump_back_s} s (to {t_ns * 1e-9:.3f} s): pairing and joint '
                  'estimate reset; publishing resumes after the last published stamp')
        self.flush()
        self.pairer.reset()
        self.estimator.reset()
        for stream in self.streams:
            stream.publisher_clock.reset()

    # -- the joint step ----------------------------------------------------------------

    def _process(self, pair):
        self._pending.append(pair)
        if not self.batch_pairs:
            self.flush()

    def flush(self):
        """Run the estimator over the pairs taken since the last flush; publish each result.

        One ``update_batch`` call for many pairs costs a fraction of one
        ``update`` per pair (NumPy's fixed cost per call), so the node
        flushes on a timer; every pair still gets its own outputs, stamped
        with its proximal sample's stamp.
        """
        pairs = self._pending
        if not pairs:
            return
        self._pending = []
        rows = [(p.lead.t_ns * 1e-9, p.lead.q_wxyz, p.lead.gyro_rad_s, p.lead.accel_m_s2,
                 p.other.q_wxyz, p.other.gyro_rad_s, p.other.accel_m_s2) for p in pairs]
        out = self.estimator.update_batch(*(list(column) for column in zip(*rows)))
        self.estimate = joint.JointEstimate(*(field[-1] for field in out[:-1]), out[-1])
        q_rel, q_free, angles = (field.tolist() for field in out[:3])
        axes = out[5].tolist()
        for pair, q, q_f, angle, axis in zip(pairs, q_rel, q_free, angles, axes):
            self._publish(pair, q, q_f, angle, axis)

    def _publish(self, pair, q_rel, q_rel_free, angle, axis_prox):
        t_ns = pair.lead.t_ns
        if t_ns <= self._last_published_ns:
            self.not_published[NOT_AFTER_PUBLISHED] += 1
            return
        if not all(map(math.isfinite, q_rel)):
            # The pairer refuses non-finite samples, so this is the estimator's own NaN.
            self.not_published[NO_RELATIVE_HEADING] += 1
            return
        self._last_published_ns = t_ns
        sec, nanosec = divmod(t_ns, 1_000_000_000)
        frame_id = self.frame_id or self.streams[PROXIMAL].frame_id.decode('utf-8', 'replace')
        self.outputs.orientation(sec, nanosec, frame_id, q_rel)
        rate = hinge_rate_rad_s(q_rel_free, axis_prox, pair.lead.gyro_rad_s,
                                pair.other.gyro_rad_s)
        self.outputs.joint_state(sec, nanosec, [self.joint_name], [angle], [rate])
        self.published.total += 1

    # -- services --------------------------------------------------------------------

    def estimate_axis(self, window_s=None):
        """Estimate the hinge axis now from the kept motion; return ``(success, message)``."""
        settings = self.estimator.settings
        if settings.axis_prox is not None:
            return False, ('the axes are given (axis_prox, axis_dist): set them to '
                           '[0.0, 0.0, 0.0] to estimate them')
        self.flush()
        found = self.estimator.estimate_axis(window_s)
        if found is None:
            return False, 'not enough motion kept yet: move the joint'
        text = (f'axis proximal {_vector(found.axis_prox)}, distal {_vector(found.axis_dist)}, '
                f'sigma {math.degrees(found.sigma_rad):.2f} deg, quality {found.quality:.3f}')
        if not found.accepted:
            return False, f'refused ({found.reason}): {text}'
        return True, text

    def set_reference(self):
        """Make the next pair's pose the zero of the hinge angle; return ``(success, message)``."""
        self.flush()
        self.estimator.set_reference()
        if self.estimate is None or self.estimate.axis_prox is None or not math.isfinite(
                self.estimate.axis_prox[0]):
            return True, 'reference pending: taken at the first pair once the axis is known'
        return True, 'reference taken at the next pair: its hinge angle is the zero'

    # -- diagnostics -----------------------------------------------------------------

    def report(self, elapsed_s):
        """Return ``(level, message, values)`` of the period since the previous call.

        WARN for a stream without input, inputs refused or proximal samples
        left unpaired in the period, no axis (estimating or refused), no
        relative heading yet, a time reset; otherwise OK.  Counters are
        totals since start; per stream, ``inputs`` is the samples accepted
        plus every ``rejected:`` count.
        """
        problems = []
        values = {'joint name': self.joint_name}
        latencies_ms = []
        for stream, name in zip(self.streams, STREAMS):
            rate_hz = stream.inputs.rate_hz(elapsed_s)
            if rate_hz == 0.0:
                problems.append((WARN, f'no {name} input'))
            latencies_ms.append(stream.latency_ms())
            values[f'{name} input rate (Hz)'] = f'{rate_hz:.1f}'
            values[f'{name} inputs'] = stream.inputs.total
            values[f'{name} latency (ms)'] = f'{latencies_ms[-1]:.1f}'
            values[f'{name} frame_id'] = stream.frame_id.decode('utf-8', 'replace')
            fresh = stream.rejected.new_since_report()
            if fresh:
                problems.append((WARN, f'{name} inputs rejected: ' + ', '.join(
                    f'{reason} x{n}' for reason, n in sorted(fresh.items()))))
            values.update({f'{name} rejected: {reason}': n
                           for reason, n in sorted(stream.rejected.items())})
            values.update({f'{name} caveat: {reason}': n
                           for reason, n in sorted(stream.caveats.items())})
        if all(map(math.isfinite, latencies_ms)):
            # Stamps on two clocks: the latencies differ by the clocks' offset.
            values['distal stamps behind proximal (ms)'] = \
                f'{latencies_ms[1] - latencies_ms[0]:.1f}'
        stats = self.pairer.stats
        fresh = {reason: n - self._unpaired_reported.get(reason, 0)
                 for reason, n in stats.unpaired.items()
                 if n > self._unpaired_reported.get(reason, 0)}
        self._unpaired_reported = dict(stats.unpaired)
        if fresh:
            problems.append((WARN, 'proximal samples unpaired: ' + ', '.join(
                f'{_distal(reason)} x{n}' for reason, n in fresh.items())))
        values.update({
            'output rate (Hz)': f'{self.published.rate_hz(elapsed_s):.1f}',
            'outputs': self.published.total,
            'pairs interpolated': stats.interpolated,
            'pairs held': stats.held,
            'longest hold (ms)': f'{1e3 * stats.max_held_s:.1f}',
            'proximal samples waiting': self.pairer.waiting,
            'time resets': self.time_resets,
        })
        values.update({f'unpaired: {_distal(reason)}': n
                       for reason, n in stats.unpaired.items()})
        values.update({f'not published: {reason}': n
                       for reason, n in sorted(self.not_published.items())})
        if self.time_resets > self._time_resets_reported:
            self._time_resets_reported = self.time_resets
            problems.append((WARN, 'time jumped back: pairing and joint reset'))
        values.update(self._joint_values(problems))
        level = max((lvl for lvl, _ in problems), default=OK)
        return level, '; '.join(text for _, text in problems) or 'running', values

    def _joint_values(self, problems):
        estimator = self.estimator
        status = estimator.status()
        settings = estimator.settings
        values = {'joint type': settings.joint_type, 'axis state': status.axis_state}
        if status.axis_reason:
            values['axis refused because'] = status.axis_reason
        if status.axis_state == 'refused':
            problems.append((WARN, f'hinge axis refused: {status.axis_reason}'))
        elif status.axis_state == 'estimating':
            problems.append((WARN, 'estimating the hinge axis: move the joint'))
        values['heading state'] = status.heading_state
        values['reference set'] = status.reference_set
        values['pairs taken by the joint'] = status.samples
        estimate = self.estimate
        if estimate is not None:
            if estimate.axis_prox is not None and math.isfinite(estimate.axis_prox[0]):
                values['axis proximal'] = _vector(estimate.axis_prox)
                values['axis distal'] = _vector(estimate.axis_dist)
                values['axis quality'] = f'{estimate.axis_quality:.3f}'
            if math.isfinite(estimate.heading_rad):
                values['relative heading (deg)'] = f'{math.degrees(estimate.heading_rad):.2f}'
                values['relative heading sigma (deg)'] = \
                    f'{math.degrees(estimate.heading_sigma_rad):.2f}'
                values['hinge angle (deg)'] = f'{math.degrees(estimate.hinge_angle_rad):.2f}'
        if status.heading_state == 'unknown' and status.samples:
            problems.append((WARN, 'relative heading unknown yet'))
        return values


def _vector(v):
    return '[' + ', '.join(f'{c:.4f}' for c in v) + ']'


def _distal(reason):
    """Name the other stream of a :class:`~imu_dcm_fusion.core.pairing.Unpaired` reason."""
    return reason.value.replace('the other stream', 'distal').replace('other stream', 'distal')
