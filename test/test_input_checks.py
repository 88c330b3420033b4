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

"""The input checks against streams with known drops and known units.

The units check runs on the real BROAD recordings (in SI units, so every
doubt there is a false alarm) and on the same recordings converted to
deg/s and g.
"""

import dataclasses
import math

import numpy as np
import pytest

from imu_dcm_fusion import cli
from imu_dcm_fusion.core.input_checks import (
    MissingInputEstimate, recording_unit_doubts, unit_doubts_per_second, UnitsCheck)
from imu_dcm_fusion.offline import recording_csv


def feed(stamps_s):
    estimate = MissingInputEstimate()
    for step in np.diff(stamps_s):
        estimate.observe(float(step))
    return estimate.missing


def device_stamps(rng, rate_hz, count, jitter=0.02):
    """Stamps of a device-clocked stream: the grid plus a little jitter, in periods."""
    return (np.arange(count) + rng.uniform(-jitter, jitter, count)) / rate_hz


@pytest.mark.parametrize('rate_hz', [200.0, 1000.0])
def test_dropped_inputs_are_counted_exactly(rate_hz):
    rng = np.random.default_rng(int(rate_hz))
    stamps = device_stamps(rng, rate_hz, 20000)
    keep = np.ones(len(stamps), bool)
    dropped = 0
    for start in rng.choice(np.arange(1000, len(stamps) - 10), 150, replace=False):
        width = int(rng.integers(1, 4))
        dropped += int(np.count_nonzero(keep[start:start + width]))
        keep[start:start + width] = False
    assert feed(stamps[keep]) == dropped


def test_a_stream_stamped_on_arrival_counts_nothing():
    # A USB IMU stamped by the host: bursts and pauses around the true rate.
    rng = np.random.default_rng(5)
    steps = rng.exponential(1e-3, 20000)
    assert feed(np.cumsum(steps)) == 0


@pytest.mark.parametrize('rates_hz', [(1000.0, 500.0), (500.0, 1000.0), (200.0, 50.0)])
def test_a_rate_change_is_followed_and_later_drops_counted(rates_hz):
    rng = np.random.default_rng(9)
    first = device_stamps(rng, rates_hz[0], 3000)
    second = first[-1] + device_stamps(rng, rates_hz[1], 3000)[1:]
    assert feed(np.concatenate([first, second])) == 0
    later = np.concatenate([first, second[:2000], second[2003:]])
    assert feed(later) == 3


def test_reset_forgets_the_period_and_keeps_the_count():
    estimate = MissingInputEstimate()
    stamps = device_stamps(np.random.default_rng(1), 1000.0, 2000)
    for step in np.diff(np.delete(stamps, 1500)):
        estimate.observe(float(step))
    assert estimate.missing == 1
    estimate.reset()
    for step in np.diff(device_stamps(np.random.default_rng(2), 100.0, 2000)):
        estimate.observe(float(step))
    assert estimate.missing == 1


def in_units(rec, gyro_scale, accel_scale):
    return dataclasses.replace(rec, gyro_rad_s=rec.gyro_rad_s * gyro_scale,
                               accel_m_s2=rec.accel_m_s2 * accel_scale)


DEG_S_AND_G = (180.0 / math.pi, 1.0 / 9.80665)


def test_units_check_never_doubts_the_real_recordings_in_si_units(broad_recordings):
    for rec in broad_recordings:
        reports = unit_doubts_per_second(rec)
        assert len(reports) == math.floor(rec.time_s[-1] - rec.time_s[0])
        assert all(doubts == {} for _, doubts in reports)
        # Hard shaking lifts a second's mean up to 5 g (trial 18): no unit sign.
        assert all(8.0 < norm < 60.0 for norm, _ in reports)


def test_units_check_doubts_the_real_recordings_in_deg_s_and_g(broad_recordings):
    for rec in broad_recordings:
        reports = unit_doubts_per_second(in_units(rec, *DEG_S_AND_G))
        gyro = sum('gyro units' in doubts for _, doubts in reports)
        accel = sum('in g rather' in doubts.get('accel units', '') for _, doubts in reports)
        assert gyro >= 0.25 * len(reports) and accel >= 0.5 * len(reports)


def test_units_check_reports_nothing_without_samples():
    norm, doubts = UnitsCheck().report()
    assert math.isnan(norm) and doubts == {}


def test_the_offline_tools_warn_of_a_recording_in_deg_s_and_g(tmp_path, broad_recordings, capsys):
    rec = broad_recordings[0]
    assert recording_unit_doubts(rec) == []
    recording_csv.write_csv(in_units(rec, *DEG_S_AND_G), tmp_path / 'deg_s_g.csv')
    recording_csv.write_csv(rec, tmp_path / 'si.csv')
    assert cli.main(['evaluate', str(tmp_path / 'si.csv'), str(tmp_path / 'deg_s_g.csv')]) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines()
                if line.startswith('warning:')]
    assert len(warnings) == 2 and all('deg_s_g.csv' in line for line in warnings), warnings
    assert 'in g rather than m/s^2' in warnings[0] and 'gyro in deg/s' in warnings[1]
