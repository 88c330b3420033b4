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

"""The guided calibration, sample by sample: which pose next, how long still, when done.

:class:`PoseGuide` takes raw samples as they arrive (from any source; the
ROS subscriber of :mod:`imu_dcm_fusion.ros.live_calibration` is one) and
returns :class:`Event` objects to show: the pose to take next, the
progress of a hold, a hold that moved and starts again, a pose already
taken, the end.  A pose counts once the board has been still in it for
``hold_s``: long enough for :func:`imu_dcm_fusion.calibration.rest_segments.find_rest` to
find the rest with its window and trims.  When enough distinct poses are
taken, :meth:`PoseGuide.calibrate` runs the offline fit,
:func:`imu_dcm_fusion.calibration.calibrate.calibrate`, on every sample received, so
that the live and the offline flow give the same file from the same data.
"""

import collections
import dataclasses
import math

import numpy as np

from imu_dcm_fusion.calibration import calibrate, calibration_settings
from imu_dcm_fusion.core import motions, recording
from imu_dcm_fusion.core.settings_error import SettingsError

TARGETS = tuple(
    (name, np.asarray(axis, dtype=float)) for name, axis in calibration_settings.HALF_AXES[4:]
    + calibration_settings.HALF_AXES[:4]) + tuple(
    ('corner ' + ''.join(('+' if v > 0 else '-') + a for v, a in zip(up, 'xyz')),
     np.asarray(up, dtype=float) / math.sqrt(3.0)) for up in motions.CORNERS)
"""Poses suggested in turn, (name, body axis up): the faces, +z first, then four corners.

Each face up and down fits bias and scale; the corners add the cross-axis
terms (nine poses or more).
"""

SUGGESTION_SPREAD_RAD = math.radians(30.0)
"""A suggested pose is done once a taken pose is this close to it."""

PROGRESS_STEP = 0.1
"""Progress events come every tenth of a hold."""


@dataclasses.dataclass(frozen=True)
class Event:
    """Something to show the user.

    Attributes
    ----------
    kind : str
        ``'next'`` (take pose ``text``), ``'progress'`` (``fraction`` of the
        hold done), ``'moved'`` (the hold starts again), ``'repeat'`` (this
        pose is taken already), ``'taken'`` (a new pose) or ``'done'``.
    text : str
    fraction : float
        Of the hold, for ``'progress'``; else 0 or 1.

    """

    kind: str
    text: str
    fraction: float = 0.0


def _angle(u, v):
    return math.acos(np.clip(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v)), -1, 1))


class PoseGuide:
    """Guide the user through the poses of a calibration from a stream of raw samples.

    Parameters
    ----------
    settings : calibration_settings.CalibrationSettings
        Stillness thresholds, pose separation and the final fit's settings.
    poses : int
        Distinct poses to take, from ``settings.min_poses`` to
        ``len(TARGETS)`` (nine or more fit the cross-axis terms).
    hold_s : float or None
        Time the board must be still in a pose; None: the shortest rest
        that :func:`rest_segments.find_rest` keeps plus its window, its trims
        and half a second.

    Attributes
    ----------
    taken : list of numpy.ndarray
        Mean raw accelerometer of each pose taken.
    rejected : int
        Samples refused (time not increasing, values not finite).
    done : bool

    """

    def __init__(self, settings=calibration_settings.CalibrationSettings(), poses=6, hold_s=None):
        if isinstance(poses, bool) or not isinstance(poses, int) \
                or not settings.min_poses <= poses <= len(TARGETS):
            raise SettingsError(f'poses must be an integer from {settings.min_poses} to '
                                f'{len(TARGETS)}, got {poses!r}')
        shortest_s = (settings.rest_min_s + 2 * settings.rest_trim_s + settings.rest_window_s
                      + 0.5)
        if hold_s is None:
            hold_s = shortest_s
        if isinstance(hold_s, bool) or not isinstance(hold_s, (int, float)) \
                or not math.isfinite(hold_s) or hold_s < shortest_s - 0.5:
            raise SettingsError(f'hold_s must be at least {shortest_s - 0.5:g} s (the shortest '
                                f'rest the fit keeps, with its window and trims), got {hold_s!r}')
        self.settings = settings
        self.poses = poses
        self.hold_s = float(hold_s)
        self.taken = []
        self.rejected = 0
        self.done = False
        self._time_s, self._gyro, self._accel, self._temperature = [], [], [], []
        self._window = collections.deque()
        self._state = 'start'
        self._hold = None

    # -- what to take next ---------------------------------------------------------
    def next_pose(self):
        """Return the name of the first suggested pose no taken pose is close to."""
        for name, up in TARGETS:
            if all(_angle(reading, up) > SUGGESTION_SPREAD_RAD for reading in self.taken):
                return name
        return 'any other orientation'

    def _prompt(self):
        return Event('next', f'pose {len(self.taken) + 1} of {self.poses}: turn the board '
                             f'{self.next_pose()} up and hold it still for {self.hold_s:g} s')

    # -- samples -------------------------------------------------------------------
    def add(self, time_s, gyro_rad_s, accel_m_s2, temperature_c=float('nan')):
        """Take one raw sample; return the events it causes (a list, often empty).

        Samples after :attr:`done` are ignored.  A sample whose time does
        not increase or whose values are not finite is counted in
        :attr:`rejected` and does not count as still.
        """
        if self.done:
            return []
        events = []
        if self._state == 'start':
            self._state = 'waiting'
            events.append(self._prompt())
        gyro = np.asarray(gyro_rad_s, dtype=float)
        accel = np.asarray(accel_m_s2, dtype=float)
        if not (math.isfinite(time_s) and np.all(np.isfinite(gyro)) and np.all(np.isfinite(accel))
                and gyro.shape == (3,) and accel.shape == (3,)) \
                or (self._time_s and time_s <= self._time_s[-1]):
            self.rejected += 1
            self._window.clear()
            return events + self._moved()
        self._time_s.append(float(time_s))
        self._gyro.append(gyro)
        self._accel.append(accel)
        self._temperature.append(float(temperature_c))
        self._window.append((time_s, gyro, accel))
        while self._window[0][0] < time_s - self.settings.rest_window_s:
            self._window.popleft()
        still, mean = self._still()
        if self._state == 'leave':
            if not still:
                self._state = 'waiting'
                events.append(self._prompt())
        elif self._state == 'waiting':
            if still:
                self._state = 'holding'
                self._hold = {'start_s': time_s, 'reference': mean, 'sum': np.zeros(3),
                              'count': 0, 'shown': 0.0}
        elif not still or _angle(mean, self._hold['reference']) > \
                self.settings.rest_max_creep_rad:
            events += self._moved()
        if self._state == 'holding':
            events += self._advance_hold(time_s, accel)
        return events

    def _still(self):
        """Return whether the window is full and steady, and its mean accelerometer."""
        window = self._window
        if len(window) < 3 or window[-1][0] - window[0][0] < 0.8 * self.settings.rest_window_s:
            return False, None
        gyro = np.array([sample[1] for sample in window])
        accel = np.array([sample[2] for sample in window])
        still = (np.all(gyro.std(axis=0) < self.settings.rest_gyro_std_rad_s)
                 and np.all(accel.std(axis=0) < self.settings.rest_accel_std_m_s2))
        return bool(still), accel.mean(axis=0)

    def _moved(self):
        if self._state != 'holding':
            return []
        held_s = self._time_s[-1] - self._hold['start_s'] if self._time_s else 0.0
        self._state = 'waiting'
        self._hold = None
        return [Event('moved', f'moved after {held_s:.1f} s: hold pose {len(self.taken) + 1} '
                               f'still again ({self.next_pose()} up)')]

    def _advance_hold(self, time_s, accel):
        hold = self._hold
        hold['sum'] += accel
        hold['count'] += 1
        fraction = min(1.0, (time_s - hold['start_s']) / self.hold_s)
        events = []
        if fraction - hold['shown'] >= PROGRESS_STEP or (fraction == 1.0 and hold['shown'] < 1):
            hold['shown'] = fraction
            events.append(Event('progress', f'pose {len(self.taken) + 1}: still', fraction))
        if fraction < 1.0:
            return events
        reading = hold['sum'] / hold['count']
        self._hold = None
        self._state = 'leave'
        for k, other in enumerate(self.taken):
            if _angle(reading, other) < self.settings.pose_separation_rad:
                return events + [Event('repeat', f'this is pose {k + 1} again: turn the board '
                                                 f'{self.next_pose()} up', 1.0)]
        self.taken.append(reading)
        events.append(Event('taken', f'pose {len(self.taken)} of {self.poses} taken '
                                     f'({self._label(reading)})', 1.0))
        if len(self.taken) >= self.poses:
            self.done = True
            events.append(Event('done', f'{len(self.taken)} poses taken: fitting', 1.0))
        return events

    @staticmethod
    def _label(reading):
        up = reading / np.linalg.norm(reading)
        name, axis = min(TARGETS, key=lambda item: _angle(up, item[1]))
        return f'{name} up, {math.degrees(_angle(up, axis)):.1f} deg off'

    # -- the result ----------------------------------------------------------------
    def recording(self, name='live'):
        """Return every accepted sample as a :class:`recording.Recording`."""
        if len(self._time_s) < 2:
            raise calibration_settings.CalibrationError(
                'no samples received: nothing to calibrate')
        temperature = np.array(self._temperature)
        return recording.Recording(
            time_s=np.array(self._time_s), gyro_rad_s=np.array(self._gyro),
            accel_m_s2=np.array(self._accel), name=name,
            temperature_c=temperature if np.any(np.isfinite(temperature)) else None)

    def calibrate(self, name='live'):
        """Fit the samples received with :func:`calibrate.calibrate`; return the Calibration.

        Raises
        ------
        calibration_settings.CalibrationError
            As the offline fit does (too few poses, saturation, no
            convergence).

        """
        return calibrate.calibrate([self.recording(name)], self.settings)
