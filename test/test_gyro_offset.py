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

"""A gyro offset that lasts: seeded into the filter, stored and loaded again."""

import math

import numpy as np
import pytest

from imu_dcm_fusion import fusion, quaternion

G = 9.80665


def test_a_seeded_gyro_offset_survives_a_start_in_motion():
    """Seeded, then the start window aborts on motion: the seed stays, yaw does not drift."""
    offset = np.radians([0.5, -0.3, 1.2])
    t = np.arange(0.0, 60.0, 0.01)
    rate = np.zeros((len(t), 3))
    rate[:, 2] = 0.5 * np.sin(t)  # turning about the vertical from the first sample
    gyro = rate + offset
    accel = np.tile([0.0, 0.0, G], (len(t), 1))
    dt = np.full(len(t), 0.01)
    yaws = {}
    for seeded in (True, False):
        f = fusion.DcmFilter()
        if seeded:
            f.set_gyro_offset(offset, math.radians(0.01))
        q = f.update_batch(gyro, accel, dt)
        assert f.status.calibration is fusion.Calibration.MOVING
        yaws[seeded] = math.degrees(quaternion.to_euler(q[-1])[2])
    truth = math.degrees(np.sum(rate[1:, 2]) * 0.01)
    assert abs(yaws[True] - truth) < 0.5
    assert abs(yaws[False] - truth) > 30.0
    with pytest.raises(ValueError, match='uncertainty_rad_s must be positive'):
        fusion.DcmFilter().set_gyro_offset(offset, 0.0)
    with pytest.raises(ValueError, match='offset_rad_s must be 3 finite'):
        fusion.DcmFilter().set_gyro_offset((0.0, math.nan, 0.0), 0.01)
