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

"""The default filter on the real BROAD recordings (optical ground truth)."""

import numpy as np

from imu_dcm_fusion.core import filter_settings, fusion, metrics


def mean_inclination_rmse_deg(recordings, settings):
    scores = []
    for rec in recordings:
        q = fusion.DcmFilter(settings).update_batch(rec.gyro_rad_s, rec.accel_m_s2,
                                                    rec.dt_s).quaternion_wxyz
        scores.append(metrics.score(q, rec)['inclination_rmse_deg'])
    return float(np.mean(scores)), scores


def test_default_settings_beat_vqf_online(broad_recordings):
    """VQF online scores 0.78 deg on these 14 trials; the defaults must stay at 0.70 or less."""
    assert len(broad_recordings) == 14
    mean, scores = mean_inclination_rmse_deg(broad_recordings, filter_settings.FilterSettings())
    assert mean <= 0.70, scores
    assert all(np.isfinite(scores))


def test_the_papers_plain_filter_reaches_its_expected_accuracy(broad_recordings):
    """The plain PI filter (Kp = 0.1, Ki = 0, 1 s calibration) scores about 2.0 deg."""
    paper = filter_settings.FilterSettings.paper()
    mean, scores = mean_inclination_rmse_deg(broad_recordings, paper)
    assert mean <= 2.1, scores
