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

"""What a calibration from poses needs to know: its settings, and how it refuses.

:class:`CalibrationSettings` holds the thresholds of the rest detector, the
pose grouping and the fits; :class:`CalibrationError` is raised, with what
to do, wherever the data cannot give a calibration.
"""

import dataclasses
import math

from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2
from imu_dcm_fusion.core.settings_error import SettingsError

MG_M_S2 = STANDARD_GRAVITY_M_S2 / 1000.0

FULL = 'full'
"""Bias, scale and cross-axis terms (nine parameters)."""
DIAGONAL = 'diagonal'
"""Bias and scale only (six parameters)."""

HALF_AXES = (('+x', (1, 0, 0)), ('-x', (-1, 0, 0)), ('+y', (0, 1, 0)), ('-y', (0, -1, 0)),
             ('+z', (0, 0, 1)), ('-z', (0, 0, -1)))


class CalibrationError(ValueError):
    """The data cannot give a calibration; the message says why and what to do."""


def _positive(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value <= 0:
        raise SettingsError(f'{name} must be a positive number, got {value!r}')


@dataclasses.dataclass(frozen=True)
class CalibrationSettings:
    """How rests are found and what the fit accepts, validated on construction.

    Attributes
    ----------
    rest_window_s : float
        Window of the steadiness test.
    rest_gyro_std_rad_s : float
        At rest the gyro's standard deviation over the window is below this
        on every axis.
    rest_accel_std_m_s2 : float
        Likewise the accelerometer's.
    rest_min_s : float
        Shortest rest that counts, after trimming.
    rest_trim_s : float
        Cut from both ends of a rest (the hand letting go, the next lift).
    rest_max_creep_rad : float
        A rest whose gravity direction moves more than this between its
        first and last quarter was not still and is dropped.
    pose_separation_rad : float
        Rests closer than this in gravity direction are one pose.
    min_poses : int
        Fewer distinct poses is an error.
    gravity_m_s2 : float
        Local gravity; the scale is relative to it (it varies by 0.5 %
        over the earth).
    accel_full_scale_m_s2 : float
        A rest sample at or beyond this on any axis is saturated.
    pose_noise_floor_m_s2 : float
        Least uncertainty of a pose's mean, for what no noise figure shows
        (vibration, a table that is not still).
    outlier_m_s2 : float
        A pose whose residual exceeds this after the fit is reported as not
        still and weighted down.
    max_bias_std_m_s2, max_matrix_std : float
        A fitted bias or matrix entry more uncertain than this is not
        supported by the poses.
    min_temperature_span_c : float
        Rests over a narrower span of die temperature give no slope.
    max_gyro_scale_std : float
        A gyro scale more uncertain than this is not supported by the turns.
    max_alignment_std_rad : float
        Likewise the alignment of the accelerometer to the gyro.
    max_turn_s : float
        A longer time between two rests is no turn to learn the gyro scale
        from (the offset's error would add up).
    max_turn_step_periods : float
        A turn with a step between two samples longer than this many of the
        recording's median sample periods lost samples (a FIFO overflow,
        messages dropped by a busy subscriber): integrated across the gap,
        its rotation is not the board's, so it is not used for the gyro
        scale and the accelerometer's alignment.

    """

    rest_window_s: float = 0.5
    rest_gyro_std_rad_s: float = math.radians(0.5)
    rest_accel_std_m_s2: float = 15.0 * MG_M_S2
    rest_min_s: float = 1.5
    rest_trim_s: float = 0.25
    rest_max_creep_rad: float = math.radians(1.0)
    pose_separation_rad: float = math.radians(10.0)
    min_poses: int = 6
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2
    accel_full_scale_m_s2: float = 2.0 * STANDARD_GRAVITY_M_S2
    pose_noise_floor_m_s2: float = 0.5 * MG_M_S2
    outlier_m_s2: float = 5.0 * MG_M_S2
    max_bias_std_m_s2: float = 2.0 * MG_M_S2
    max_matrix_std: float = 0.002
    min_temperature_span_c: float = 3.0
    max_gyro_scale_std: float = 0.002
    max_alignment_std_rad: float = math.radians(0.1)
    max_turn_s: float = 30.0
    max_turn_step_periods: float = 1.5

    def __post_init__(self):
        """Check every number."""
        for field in dataclasses.fields(self):
            if field.name == 'min_poses':
                if isinstance(self.min_poses, bool) or not isinstance(self.min_poses, int) \
                        or self.min_poses < 6:
                    raise SettingsError(f'min_poses must be an integer of at least 6 (six '
                                        f'parameters need six poses), got {self.min_poses!r}')
            elif field.name != 'rest_trim_s':
                _positive(field.name, getattr(self, field.name))
        if not 0 <= self.rest_trim_s < 60:
            raise SettingsError(f'rest_trim_s must be in [0, 60), got {self.rest_trim_s!r}')

    def replace(self, **changes):
        """Return a copy with some fields changed, validated again."""
        return dataclasses.replace(self, **changes)
