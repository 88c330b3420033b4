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

"""The default filter with the magnetometer on BROAD's real recordings (optical truth).

The figures to beat are VQF 9D online's (``vqf`` 2.1.2, defaults, measured
on these trials: benchmarks/bench_mag.py): 2.64 deg mean total RMSE by
BROAD's rule and with the truth's north on the field, 4.04, 7.67 and 1.09
deg on the magnet trials 28, 32 and 35 (BROAD's rule).
"""

from pathlib import Path

import numpy as np
import pytest

from imu_dcm_fusion.core import fusion, metrics


@pytest.fixture(scope='module')
def scored(broad_recordings):
    """Per trial (name, 9D score, 6D score) with the default settings."""
    rows = []
    for rec in broad_recordings:
        assert rec.mag_t is not None, rec.name
        q9 = fusion.DcmFilter().update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s,
                                             mag=rec.mag_t).quaternion_wxyz
        q6 = fusion.DcmFilter().update_batch(rec.gyro_rad_s, rec.accel_m_s2,
                                             rec.dt_s).quaternion_wxyz
        rows.append((Path(rec.name).name[:2], metrics.score(q9, rec), metrics.score(q6, rec)))
    return rows


def test_the_heading_beats_vqf_online_with_the_truths_north_on_the_field(scored):
    assert len(scored) == 14
    totals = [s9['field_north_total_rmse_deg'] for _, s9, _ in scored]
    assert np.mean(totals) <= 2.0, totals


def test_the_heading_beats_vqf_online_by_broads_rule(scored):
    totals = [s9['total_rmse_deg'] for _, s9, _ in scored]
    assert np.mean(totals) < 2.64, totals


@pytest.mark.parametrize('trial, vqf_online_deg', [('28', 4.04), ('32', 7.67), ('35', 1.09)])
def test_a_magnet_near_the_sensor_does_no_worse_than_vqf_online(scored, trial, vqf_online_deg):
    (s9,) = [s9 for name, s9, _ in scored if name == trial]
    assert s9['total_rmse_deg'] <= vqf_online_deg


def test_the_field_costs_no_inclination(scored):
    inclination9 = np.mean([s9['inclination_rmse_deg'] for _, s9, _ in scored])
    inclination6 = np.mean([s6['inclination_rmse_deg'] for _, _, s6 in scored])
    assert inclination9 <= inclination6 + 0.005


def test_without_the_field_a_broad_trial_runs_six_axis_bit_for_bit(broad_recordings):
    """No field, NaN rows and update() per sample give the 6-axis estimates exactly."""
    rec = broad_recordings[8]
    q6 = fusion.DcmFilter().update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s).quaternion_wxyz
    q_nan = fusion.DcmFilter().update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s,
                                            mag=np.full((len(rec), 3), np.nan)).quaternion_wxyz
    np.testing.assert_array_equal(q6, q_nan)
    f = fusion.DcmFilter()
    n = 2000
    q_update = [f.update(g, a, dt).quaternion_wxyz
                for g, a, dt in zip(rec.gyro_rad_s[:n], rec.accel_m_s2[:n], rec.dt_s[:n])]
    np.testing.assert_array_equal(q6[:n], np.array(q_update))
