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

"""The guided magnetometer calibration, sample by sample: turn it through all directions.

:class:`FieldGuide` takes raw field samples as they arrive (the ROS
subscriber of :mod:`imu_dcm_fusion.ros.live_calibration` is one source) and
returns :class:`imu_dcm_fusion.calibration.pose_guide.Event` objects: the prompt, the
coverage so far as a progress bar with the board axis to tip next, and the
end.  Until the fit, the directions are taken about the centre of the raw
samples' range on each axis (the hard iron's usual first guess), which is
close enough to show which part of the sphere is missing.  The guide is
done once :data:`DONE_VISITED` of the sphere is visited and the raw spread
clears what the fit needs; :meth:`FieldGuide.calibrate` then runs the
offline fit, :func:`imu_dcm_fusion.calibration.magnetometer.calibrate`, on every sample
received, so the live and offline flows refuse and accept alike.
"""

import numpy as np

from imu_dcm_fusion.calibration import magnetometer
from imu_dcm_fusion.calibration.pose_guide import Event

DONE_VISITED = 0.9
"""Share of the direction cells to visit before the fit (an even turn visits all)."""

PROGRESS_STEP = 0.05
"""A progress event each time the visited share grows by this much."""


class FieldGuide:
    """Guide the user through a turn in all directions from a stream of raw field samples.

    Parameters
    ----------
    settings : magnetometer.MagCalibrationSettings

    Attributes
    ----------
    rejected : int
        Samples refused (not three finite numbers).
    done : bool

    """

    def __init__(self, settings=magnetometer.MagCalibrationSettings()):
        self.settings = settings
        self.rejected = 0
        self.done = False
        self._fields = []
        self._low = np.full(3, np.inf)
        self._high = np.full(3, -np.inf)
        self._started = False
        self._shown = 0.0
        self._cells = np.zeros(len(magnetometer.cell_centres()), dtype=bool)

    def add(self, field_raw_t):
        """Take one raw field sample (tesla, IMU axes); return the events it causes."""
        if self.done:
            return []
        events = []
        if not self._started:
            self._started = True
            events.append(Event('next', 'turn the board slowly through all directions: each '
                                        'axis pointing up and down and everything between, '
                                        'away from steel and magnets'))
        field = np.asarray(field_raw_t, dtype=float)
        if field.shape != (3,) or not np.all(np.isfinite(field)):
            self.rejected += 1
            return events
        self._fields.append(field)
        low, high = np.minimum(self._low, field), np.maximum(self._high, field)
        if np.any(low != self._low) or np.any(high != self._high):
            # The centre moved: the directions are binned anew about it.
            self._low, self._high = low, high
            self._cells[:] = False
            self._bin(np.array(self._fields))
        else:
            self._bin(field[None, :])
        visited = float(np.mean(self._cells))
        if visited - self._shown >= PROGRESS_STEP or (visited >= DONE_VISITED and not self.done):
            self._shown = visited
            events.append(Event('progress', f'sphere of directions visited{self._hint()}',
                                min(1.0, visited / DONE_VISITED)))
        if visited >= DONE_VISITED and len(self._fields) >= self.settings.min_samples \
                and self._raw_spread() >= self.settings.min_spread:
            self.done = True
            events.append(Event('done', f'{100 * visited:.0f} % of the directions visited: '
                                        'fitting', 1.0))
        return events

    def _bin(self, fields):
        directions = fields - (self._low + self._high) / 2.0
        norm = np.linalg.norm(directions, axis=1, keepdims=True)
        directions = directions[norm[:, 0] > 0] / norm[norm[:, 0] > 0]
        self._cells[np.argmax(directions @ magnetometer.cell_centres().T, axis=1)] = True

    def _raw_spread(self):
        values = np.linalg.eigvalsh(np.cov(np.array(self._fields).T, bias=True))
        return float(values[0] / values[2]) if values[2] > 0 else 0.0

    def _hint(self):
        """Name the board axis the missing directions lie along, if any are missing."""
        missing = magnetometer.cell_centres()[~self._cells]
        if len(missing) == 0:
            return ''
        axis = 'xyz'[int(np.argmax(np.abs(missing).mean(axis=0)))]
        return f' (point {axis} up and down more)'

    @property
    def visited(self):
        """Return the share of direction cells visited so far."""
        return float(np.mean(self._cells))

    def fields(self):
        """Return every accepted sample, shape (N, 3)."""
        return np.array(self._fields).reshape(-1, 3)

    def calibrate(self):
        """Fit the samples received with :func:`magnetometer.calibrate`.

        Raises
        ------
        magnetometer.MagCalibrationError
            As the offline fit does.

        """
        return magnetometer.calibrate(self.fields(), self.settings)


def uncalibrate(model, field_t):
    """Return the raw field ``S m + o`` of a field calibrated by ``model`` (its inverse)."""
    return np.asarray(field_t, dtype=float) @ model.mag_matrix.T + model.mag_offset_t
