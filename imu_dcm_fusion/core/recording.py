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

"""The recording: samples of one IMU trial, with optional truth, as arrays.

The offline tools, the simulator and the calibration pass trials around as
:class:`Recording`; the CSV format is in
:mod:`imu_dcm_fusion.offline.recording_csv`, rosbag2 in
:mod:`imu_dcm_fusion.offline.bag`.
"""

import dataclasses
from typing import Optional

import numpy as np


@dataclasses.dataclass
class Recording:
    """Samples of one trial.

    Attributes
    ----------
    time_s : numpy.ndarray, shape (N,)
        Sample times, strictly increasing.
    gyro_rad_s : numpy.ndarray, shape (N, 3)
        Angular rate, sensor frame.
    accel_m_s2 : numpy.ndarray, shape (N, 3)
        Specific force, sensor frame.
    truth_wxyz : numpy.ndarray or None, shape (N, 4)
        True sensor->ENU orientation; rows of NaN where unknown.
    moving : numpy.ndarray or None, shape (N,), bool
        Samples to score.
    temperature_c : numpy.ndarray or None, shape (N,), float
        Die temperature of the IMU in deg C; None when not recorded.
    mag_t : numpy.ndarray or None, shape (N, 3), float
        Magnetic field, sensor frame, T; rows of NaN where the
        magnetometer gave no new sample; None when not recorded.
    name : str
        Where the recording came from (a path or a description).

    """

    time_s: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    truth_wxyz: Optional[np.ndarray] = None
    moving: Optional[np.ndarray] = None
    name: str = ''
    temperature_c: Optional[np.ndarray] = None
    mag_t: Optional[np.ndarray] = None

    def __post_init__(self):
        """Check shapes so that a malformed recording fails where it is made."""
        n = len(self.time_s)
        if self.mag_t is not None:
            self.mag_t = np.asarray(self.mag_t, dtype=float)
        for field, width in (('gyro_rad_s', 3), ('accel_m_s2', 3), ('truth_wxyz', 4),
                             ('mag_t', 3)):
            value = getattr(self, field)
            if value is not None and np.shape(value) != (n, width):
                raise ValueError(f'{field} must have shape ({n}, {width}), got {np.shape(value)}')
        for field in ('moving', 'temperature_c'):
            value = getattr(self, field)
            if value is not None and np.shape(value) != (n,):
                raise ValueError(f'{field} must have shape ({n},), got {np.shape(value)}')
        if self.temperature_c is not None:
            self.temperature_c = np.asarray(self.temperature_c, dtype=float)

    def __len__(self):
        """Return the number of samples."""
        return len(self.time_s)

    @property
    def dt_s(self):
        """Sample intervals; the first one repeats the second (or 0 for one sample)."""
        dt = np.diff(self.time_s)
        first = dt[:1] if len(dt) else np.zeros(1)
        return np.concatenate([first, dt])

    def scored(self):
        """Mask of the samples a metric scores.

        Samples with truth and, when the recording has a ``moving`` column
        with any 1 in it, ``moving`` set (BROAD's rule).  A recording with
        no sample in motion (a static trial) scores every sample with truth.
        """
        if self.truth_wxyz is None:
            return np.zeros(len(self), dtype=bool)
        mask = np.all(np.isfinite(self.truth_wxyz), axis=1)
        if self.moving is not None and np.any(self.moving):
            mask &= self.moving
        return mask
