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

"""BROAD's error definitions and the paper's drift and noise, against scipy and by construction."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.core import metrics, quaternion, recording

N = 2000


def wxyz(rotation):
    return rotation.as_quat()[:, [3, 0, 1, 2]]


def test_errors_split_into_heading_and_inclination():
    rng = np.random.default_rng(7)
    truth = Rotation.random(N, random_state=8)
    yaw = rng.uniform(-3.0, 3.0, N)
    azimuth = rng.uniform(0, 2 * np.pi, N)
    tilt_axis = np.column_stack([np.cos(azimuth), np.sin(azimuth), np.zeros(N)])
    tilt = rng.uniform(0.0, 1.0, N)
    # Pure heading error: the estimate is the truth turned about world z.
    heading_only = Rotation.from_rotvec(np.outer(yaw, [0, 0, 1])) * truth
    np.testing.assert_allclose(metrics.heading_error_rad(wxyz(heading_only), wxyz(truth)),
                               np.abs(yaw), atol=1e-9)
    np.testing.assert_allclose(metrics.inclination_error_rad(wxyz(heading_only), wxyz(truth)),
                               0.0, atol=1e-6)
    # Pure inclination error: turned about a horizontal world axis.
    tilted = Rotation.from_rotvec(tilt_axis * tilt[:, None]) * truth
    np.testing.assert_allclose(metrics.inclination_error_rad(wxyz(tilted), wxyz(truth)),
                               tilt, atol=1e-6)
    np.testing.assert_allclose(metrics.heading_error_rad(wxyz(tilted), wxyz(truth)),
                               0.0, atol=1e-9)


def test_total_error_is_the_relative_rotation_angle():
    a, b = Rotation.random(N, random_state=1), Rotation.random(N, random_state=2)
    expected = (a * b.inv()).magnitude()
    np.testing.assert_allclose(metrics.total_error_rad(wxyz(a), wxyz(b)), expected, atol=1e-6)
    # Sign of the quaternion does not matter.
    np.testing.assert_allclose(metrics.total_error_rad(-wxyz(a), wxyz(b)), expected, atol=1e-6)


def test_drift_and_noise_of_a_line_plus_noise():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 300.0, 0.01)
    angle = 1e-3 * t + rng.normal(0.0, 0.002, t.size)
    assert metrics.drift_rad(t, angle) == pytest.approx(0.299, abs=1e-3)
    assert metrics.drift_rad(t, angle, window_s=100.0) == pytest.approx(0.099, abs=1e-3)
    assert metrics.noise_rmse_rad(t, angle) == pytest.approx(0.002, rel=0.02)


def test_drift_unwraps_through_pi():
    t = np.linspace(0.0, 10.0, 1001)
    angle = metrics.wrap_angle_rad(3.0 + 0.1 * t)
    assert metrics.drift_rad(t, angle, average_s=0.0) == pytest.approx(1.0)


def test_score_uses_only_moving_samples_with_truth():
    t = np.arange(6) * 0.01
    truth = np.tile(quaternion.IDENTITY, (6, 1))
    truth[1] = np.nan
    moving = np.array([True, True, True, False, False, False])
    rec = recording.Recording(t, np.zeros((6, 3)), np.zeros((6, 3)), truth, moving)
    est = np.tile(quaternion.IDENTITY, (6, 1))
    est[3:] = quaternion.axis_quaternion(0, 0.5)     # wrong, but not scored
    est[2] = quaternion.axis_quaternion(0, np.radians(2.0))
    scores = metrics.score(est, rec)
    assert scores['samples'] == 2
    assert scores['inclination_rmse_deg'] == pytest.approx(np.sqrt(2.0), rel=1e-6)
    assert metrics.rmse([]) != metrics.rmse([])  # NaN for nothing selected
