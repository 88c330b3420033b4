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

"""Typed outcomes: ``update_batch``'s :class:`BatchResult` and the :class:`Rejection` words.

Two oracles: per-sample :meth:`DcmFilter.update`, whose status after each
sample every row of a batch result must equal bit for bit; and samples made
bad on purpose, each with the word ``/diagnostics`` has always counted it
under, written out here rather than taken from the code under test.
"""

import math

import numpy as np
import pytest

from imu_dcm_fusion.core import fusion, motions, simulator
from imu_dcm_fusion.core.filter_settings import FilterSettings
from imu_dcm_fusion.core.fusion import BatchResult, DcmFilter, Rejection

GOOD = ((0.01, 0.0, 0.0), (0.0, 0.0, 9.8), 0.01)
# Each sample after a good one, its accelerometer saturating at 19 m/s^2, and
# the reason /diagnostics gives for it ('rejected: ...', 'gyro only: ...').
KNOWN = (
    (GOOD, ''),
    (((math.nan, 0.0, 0.0), (0.0, 0.0, 9.8), 0.01), 'non-finite input'),
    (((200.0, 0.0, 0.0), (0.0, 0.0, 9.8), 0.01), 'gyro out of range'),
    (((0.0, 0.0, 0.0), (0.0, 0.0, 2000.0), 0.01), 'accel out of range'),
    (((0.0, 0.0, 0.0), (0.0, 0.0, 9.8), -0.01), 'non-positive dt'),
    (((0.0, 0.0, 0.0), (0.0, 0.0, 9.8), 10.0), 'gap'),
    (((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.01), 'no gravity direction'),
    (((0.0, 0.0, 0.0), (0.0, 0.0, 19.5), 0.01), 'accel saturated'),
)
SATURATING = FilterSettings(accel_saturation_m_s2=19.0)


def rejection_mismatches():
    """Return ``(path, expected, got)`` for each known sample reported under another word."""
    found = []
    for (gyro, accel, dt), word in KNOWN:
        f = DcmFilter(SATURATING)
        f.update(*GOOD)
        got = f.update(gyro, accel, dt).status.rejected
        if got != word or not isinstance(got, Rejection):
            found.append(('update', word, got))
        for compiled in (False, True):
            batch = DcmFilter(SATURATING).update_batch(
                [GOOD[0], gyro], [GOOD[1], accel], [GOOD[2], dt], compiled=compiled)
            got = batch.rejections()[1]
            if got != word:
                found.append((f'update_batch compiled={compiled}', word, got))
    return found


def test_each_rejection_is_the_word_diagnostics_counts():
    assert rejection_mismatches() == []
    assert {word for _, word in KNOWN} == {r.value for r in Rejection}
    # Where the node writes them: an f-string, str() for a KeyValue, a counter's key.
    for r in Rejection:
        assert f'rejected: {r}' == 'rejected: ' + r.value
        assert str(r) == r.value and {r: 1}[r.value] == 1
    assert not Rejection.NONE and all(r for r in Rejection if r is not Rejection.NONE)


def test_a_broken_code_to_rejection_mapping_is_caught(monkeypatch):
    broken = dict(fusion.REJECTIONS)
    codes = {r: code for code, r in broken.items()}
    gap, dt = codes[Rejection.GAP], codes[Rejection.NON_POSITIVE_DT]
    broken[gap], broken[dt] = broken[dt], broken[gap]
    monkeypatch.setattr(fusion, 'REJECTIONS', broken)
    words = {(expected, got) for _, expected, got in rejection_mismatches()}
    assert words == {('gap', 'non-positive dt'), ('non-positive dt', 'gap')}


def assert_batch_matches(result, estimates):
    """Assert that row k of ``result`` is what ``update()`` reported after sample k."""
    assert isinstance(result, BatchResult)
    n = len(estimates)
    statuses = [e.status for e in estimates]
    np.testing.assert_array_equal(result.quaternion_wxyz,
                                  np.reshape([e.quaternion_wxyz for e in estimates], (n, 4)))
    assert result.outcome.dtype == np.int64 and result.outcome.shape == (n,)
    assert result.rejections() == [s.rejected for s in statuses]
    np.testing.assert_array_equal(result.gyro_offset_rad_s,
                                  np.reshape([s.gyro_offset_rad_s for s in statuses], (n, 3)))
    np.testing.assert_array_equal(
        result.gyro_offset_sigma_rad_s,
        np.reshape([s.gyro_offset_sigma_rad_s for s in statuses], (n, 3)))
    assert result.at_rest.dtype == np.bool_
    np.testing.assert_array_equal(result.at_rest, [s.at_rest for s in statuses])


@pytest.fixture(scope='module')
def damaged_swings():
    """Return gyro, accel, dt, field of swings with rests, an uncalibrated gyro offset, damage."""
    motion = motions.SwingMotion(repetitions=1, period_s=3.0, rest_s=4.0)
    errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians([0.5, -0.3, 0.2])))
    rec = simulator.simulate(motion, 100.0, motion.duration_s, errors, seed=3,
                             field=simulator.MagneticField())
    gyro, accel, dt = rec.gyro_rad_s.copy(), rec.accel_m_s2.copy(), rec.dt_s.copy()
    gyro[700] = math.nan
    accel[900] = 0.0
    dt[1100] = 10.0
    dt[1300] = 0.0
    mag = rec.mag_t.copy()
    mag[np.arange(len(mag)) % 4 != 0] = math.nan  # the field at a quarter of the rate
    return gyro, accel, dt, mag


@pytest.mark.parametrize('with_field', [False, True])
@pytest.mark.parametrize('compiled', [False, True])
def test_every_field_of_the_batch_result_is_the_per_sample_status(damaged_swings, compiled,
                                                                  with_field):
    gyro, accel, dt, mag = damaged_swings
    per_sample = DcmFilter()
    estimates = [per_sample.update(g, a, d, mag=m if with_field and not np.isnan(m[0]) else None)
                 for g, a, d, m in zip(gyro, accel, dt, mag)]
    batch = DcmFilter()
    result = batch.update_batch(gyro, accel, dt, compiled=compiled,
                                mag=mag if with_field else None)
    assert_batch_matches(result, estimates)
    assert batch.status == per_sample.status
    # Not a trial that leaves the fields constant: rests come and go, the
    # offset and its uncertainty move, and the bad samples are reported.
    assert result.at_rest.any() and not result.at_rest.all()
    assert len(np.unique(result.gyro_offset_rad_s[:, 0])) > 10
    assert result.gyro_offset_sigma_rad_s[-1, 0] < result.gyro_offset_sigma_rad_s[0, 0]
    rejected = {k: r for k, r in enumerate(result.rejections()) if r}
    assert {rejected[k] for k in (700, 900, 1100, 1300)} == {
        'non-finite input', 'no gravity direction', 'gap', 'non-positive dt'}


def test_an_empty_batch_gives_empty_fields():
    result = DcmFilter().update_batch(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    assert [np.shape(field) for field in result] == [(0, 4), (0,), (0, 3), (0, 3), (0,)]
    assert result.rejections() == []
