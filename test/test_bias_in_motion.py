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

"""The gyro offset learnt in motion and at rest, against simulated and recorded truth."""

import importlib.util
import math
from pathlib import Path
import sys

import numpy as np
import pytest

from imu_dcm_fusion.core import metrics, motions, quaternion, simulator
from imu_dcm_fusion.core.filter_settings import FilterSettings
from imu_dcm_fusion.core.fusion import Calibration, DcmFilter

RATE_HZ = 200.0
BENCH = Path(__file__).resolve().parent.parent / 'benchmarks' / 'bench_motion_start.py'


def bench_module():
    """Load the benchmark, whose definition of the development set the tests share.

    Its folder goes on the path, as when the script runs: it imports its
    sibling ``bench_accuracy``.
    """
    if str(BENCH.parent) not in sys.path:
        sys.path.append(str(BENCH.parent))
    spec = importlib.util.spec_from_file_location('bench_motion_start', BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def mean_inclination_rmse_deg(recordings, settings=None):
    scores = []
    for rec in recordings:
        q = DcmFilter(settings).update_batch(rec.gyro_rad_s, rec.accel_m_s2,
                                             rec.dt_s).quaternion_wxyz
        scores.append(metrics.score(q, rec)['inclination_rmse_deg'])
    return float(np.mean(scores)), scores


@pytest.fixture(scope='module')
def motion_start_sets(broad_recordings):
    bench = bench_module()
    return {name: [bench.motion_start(rec, **bench.VARIANTS[name]) for rec in broad_recordings]
            for name in ('dev', 'off2')}


def test_the_development_set_starts_in_motion_with_the_offset_added(broad_recordings,
                                                                    motion_start_sets):
    for rec, cut in zip(broad_recordings, motion_start_sets['dev']):
        start = int(np.argmax(rec.moving))
        assert cut.moving[0] and len(cut) == len(rec) - start
        added = cut.gyro_rad_s - rec.gyro_rad_s[start:]
        np.testing.assert_allclose(added, np.tile(np.radians([0.5, -0.3, 4.0]), (len(cut), 1)),
                                   atol=1e-12)


def test_defaults_on_the_development_set(motion_start_sets):
    """Cut at the first motion, offset (0.5, -0.3, 4) deg/s: VQF online 2.15, offline 0.94."""
    mean, scores = mean_inclination_rmse_deg(motion_start_sets['dev'])
    assert mean <= 1.0, scores
    # The filter without the estimator in motion does not get there.
    without, _ = mean_inclination_rmse_deg(motion_start_sets['dev'],
                                           FilterSettings(offset_in_motion=False))
    assert without > 2.0


def test_defaults_on_the_large_offset_variant(motion_start_sets):
    """Offset (2, -1, -8) deg/s: VQF online 5.25."""
    mean, scores = mean_inclination_rmse_deg(motion_start_sets['off2'])
    assert mean <= 1.3, scores


def test_defaults_on_broad_as_recorded_are_no_worse(broad_recordings):
    mean, scores = mean_inclination_rmse_deg(broad_recordings)
    assert mean <= 0.67, scores


def wander_trial(offset_deg_s, seed, linear_accel_m_s2=0.0, duration_s=300.0):
    motion = motions.WanderMotion(linear_accel_m_s2=linear_accel_m_s2)
    errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians(offset_deg_s)))
    return simulator.simulate(motion, RATE_HZ, duration_s, errors, seed=seed)


@pytest.mark.parametrize('offset_deg_s, seed', [((10.0, -6.0, 4.0), 1),
                                                ((-3.0, 10.0, -10.0), 2)])
def test_a_10_deg_s_offset_is_learnt_in_continuous_motion_without_a_rest(offset_deg_s, seed):
    rec = wander_trial(offset_deg_s, seed)
    f = DcmFilter()
    q = f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s).quaternion_wxyz
    assert f.status.calibration is Calibration.MOVING
    inclination = np.degrees(metrics.inclination_error_rad(q, rec.truth_wxyz))
    assert inclination[rec.time_s > 60.0].max() < 1.0
    error = np.degrees(f.status.gyro_offset_rad_s) - np.array(offset_deg_s)
    assert np.abs(error).max() < 0.2, error
    # The estimate knows it is good: small, and not overconfident.
    sigma = np.degrees(f.status.gyro_offset_sigma_rad_s)
    assert sigma.max() < 0.2
    assert np.all(np.abs(error) < 4.0 * sigma + 0.01), (error, sigma)


def test_linear_acceleration_is_not_learnt_as_offset():
    """3 m/s^2 of zero-mean translation while turning, no offset at all."""
    rec = wander_trial((0.0, 0.0, 0.0), seed=3, linear_accel_m_s2=3.0, duration_s=120.0)
    f = DcmFilter()
    f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s)
    assert np.degrees(np.abs(f.status.gyro_offset_rad_s)).max() < 0.2


def test_a_start_during_linear_acceleration_is_not_learnt_as_offset():
    """3 m/s^2 at the first sample tilts the start by 8 deg: a transient, not an offset."""
    rec = wander_trial((0.0, 0.0, 0.0), seed=9, linear_accel_m_s2=3.0, duration_s=60.0)
    first = np.degrees(metrics.inclination_error_rad(
        quaternion.from_accelerometer(rec.accel_m_s2[0]), rec.truth_wxyz[0]))
    assert first > 5.0
    f = DcmFilter()
    q = f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s).quaternion_wxyz
    assert np.degrees(np.abs(f.status.gyro_offset_rad_s)).max() < 0.2
    without = DcmFilter(FilterSettings(offset_in_motion=False)).update_batch(
        rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s).quaternion_wxyz
    ours, plain = (metrics.score(x, rec)['inclination_rmse_deg'] for x in (q, without))
    assert ours < 1.5 * plain, (ours, plain)


def test_batch_paths_agree_with_the_estimator_at_work():
    rec = wander_trial((10.0, -6.0, 4.0), seed=4, linear_accel_m_s2=2.0, duration_s=20.0)
    results = []
    for compiled in (False, True):
        f = DcmFilter()
        results.append((f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s,
                                       compiled=compiled).quaternion_wxyz, f.status))
    np.testing.assert_array_equal(results[0][0], results[1][0])
    assert results[0][1] == results[1][1]


def still_trial(offset_deg_s, duration_s, roll_rad=0.0, pitch_rad=0.0, seed=5):
    motion = motions.StaticMotion(roll_rad=roll_rad, pitch_rad=pitch_rad)
    errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians(offset_deg_s)))
    return simulator.simulate(motion, RATE_HZ, duration_s, errors, seed=seed)


@pytest.mark.parametrize('changes, interval_s', [
    ({'offset_in_motion': False}, 0.1),
    ({'offset_in_motion': False, 'rest_time_constant_s': 0.25}, 0.05),
    ({'rest_detection': False}, 0.1),
    ({'rest_detection': False, 'accel_time_constant_s': 0.3}, 0.06)])
def test_the_offset_is_updated_five_times_per_time_constant_it_reads(changes, interval_s):
    """The offset moves at its Kalman updates only: their interval is the shorter tau over 5."""
    rec = still_trial((1.0, -2.0, 0.5), 12.0, roll_rad=0.2)
    settings = FilterSettings(calibration_time=0.0).replace(**changes)
    result = DcmFilter(settings).update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s)
    moved = np.flatnonzero(np.any(np.diff(result.gyro_offset_rad_s, axis=0) != 0.0, axis=1))
    later = rec.time_s[moved + 1] > 4.0
    assert later.sum() > 20
    intervals_s = np.diff(rec.time_s[moved + 1][later])
    np.testing.assert_allclose(np.median(intervals_s), interval_s, atol=0.5 / RATE_HZ)


def test_uncertainty_is_large_when_unknown_and_small_after_a_calibration():
    rec = still_trial((0.5, -0.3, 0.8), 3.0)
    f = DcmFilter()
    unknown = f.settings.offset_sigma_max_rad_s
    assert f.status.gyro_offset_sigma_rad_s == (unknown,) * 3
    f.update_batch(rec.gyro_rad_s[:10], rec.accel_m_s2[:10], rec.dt_s[:10])
    assert f.status.calibration is Calibration.RUNNING
    assert f.status.gyro_offset_sigma_rad_s == (unknown,) * 3
    k = 10
    while f.update(rec.gyro_rad_s[k], rec.accel_m_s2[k], rec.dt_s[k]).status.calibrating:
        k += 1
    assert f.status.calibration is Calibration.DONE
    # One second of white noise of density N leaves N / sqrt(2) on the mean.
    expected = f.settings.gyro_noise_density_rad_s / math.sqrt(2.0)
    np.testing.assert_allclose(f.status.gyro_offset_sigma_rad_s, expected, rtol=0.05)
    # At rest afterwards it stays of that size: the random walk against the rest's readings.
    f.update_batch(rec.gyro_rad_s[k + 1:], rec.accel_m_s2[k + 1:], rec.dt_s[k + 1:])
    assert f.status.at_rest
    sigma = np.array(f.status.gyro_offset_sigma_rad_s)
    assert np.all(sigma < 2.0 * expected)
    error = np.array(f.status.gyro_offset_rad_s) - np.radians([0.5, -0.3, 0.8])
    assert np.all(np.abs(error) < 4.0 * sigma)


def test_a_far_offset_is_learnt_at_rest_without_a_calibration():
    """8 deg/s on every axis, far beyond any earlier tolerance; nothing known at the start."""
    rec = still_trial((8.0, -8.0, 8.0), 20.0, roll_rad=0.3, pitch_rad=-0.2)
    f = DcmFilter(FilterSettings(calibration_time=0.0))
    f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s)
    assert f.status.at_rest
    np.testing.assert_allclose(np.degrees(f.status.gyro_offset_rad_s), [8.0, -8.0, 8.0],
                               atol=0.02)


def test_a_horizontal_offset_change_is_learnt_at_rest_after_a_calibration():
    """The offset of a horizontal axis jumps by 5 deg/s after calibration while still."""
    rec = still_trial((0.5, -0.3, 0.8), 60.0, seed=6)
    jump = np.where(rec.time_s > 20.0, np.radians(5.0), 0.0)
    rec.gyro_rad_s[:, 0] += jump
    f = DcmFilter()
    f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s)
    np.testing.assert_allclose(np.degrees(f.status.gyro_offset_rad_s), [5.5, -0.3, 0.8],
                               atol=0.02)


def test_slow_turn_about_a_horizontal_axis_is_not_a_rest():
    """1 deg/s about body x for a minute after calibration: not learnt as offset."""
    t0 = 5.0

    class SlowRoll:
        def orientation(self, t_s):
            roll = np.radians(1.0) * np.clip(np.asarray(t_s) - t0, 0.0, None)
            return quaternion.from_euler(roll, 0.0 * roll, 0.0 * roll)

        def linear_acceleration(self, t_s):
            return np.zeros((len(t_s), 3))

        def moving(self, t_s):
            return np.asarray(t_s) > t0

    rec = simulator.simulate(SlowRoll(), RATE_HZ, 65.0, seed=7)
    f = DcmFilter()
    q = f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s).quaternion_wxyz
    assert np.degrees(np.abs(f.status.gyro_offset_rad_s)).max() < 0.05
    later = rec.time_s > t0
    assert not f.status.at_rest
    incl = np.degrees(metrics.inclination_error_rad(q[later], rec.truth_wxyz[later]))
    assert incl.max() < 0.5


def test_a_stored_offset_is_used_and_kept_when_the_calibration_aborts():
    motion = motions.SwingMotion(rest_s=0.0, period_s=2.0)
    offset = np.radians([2.0, -1.0, 3.0])
    rec = simulator.simulate(motion, RATE_HZ, 5.0,
                             simulator.SensorErrors(gyro_bias_rad_s=tuple(offset)), seed=8)
    f = DcmFilter()
    f.set_gyro_offset(tuple(offset), math.radians(0.1))
    assert f.status.gyro_offset_sigma_rad_s == pytest.approx((math.radians(0.1),) * 3)
    statuses = [f.update(g, a, dt).status
                for g, a, dt in zip(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s)]
    aborted = next(s for s in statuses if s.calibration is Calibration.MOVING)
    np.testing.assert_allclose(aborted.gyro_offset_rad_s, offset, atol=1e-12)
    error = np.array(statuses[-1].gyro_offset_rad_s) - offset
    assert np.degrees(np.abs(error)).max() < 0.1


def test_no_state_goes_subnormal_in_an_hour_at_rest():
    """An hour still, after a calibration: every state entry stays zero or a normal float.

    The loop's free response to the first tilt error decays as
    ``exp(-kp t)``; unflushed, it sat at 3e-322 after twenty minutes, where
    each operation on it takes an x86 core a microcode assist.
    """
    pytest.importorskip('numba')
    rec = still_trial((0.5, -0.3, 0.8), 3600.0, roll_rad=0.3)
    f = DcmFilter()
    f.start_calibration()
    f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s, compiled=True)
    state = np.asarray(f._state)  # the kernel's own numbers, not what it reports
    subnormal = (state != 0.0) & (np.abs(state) < np.finfo(float).tiny)
    assert not subnormal.any(), np.flatnonzero(subnormal)


def test_set_gyro_offset_per_axis_uncertainty_and_bad_values():
    f = DcmFilter()
    f.set_gyro_offset([0.01, 0.02, -0.03], [0.001, 0.002, 0.003])
    assert f.status.gyro_offset_rad_s == (0.01, 0.02, -0.03)
    assert f.status.gyro_offset_sigma_rad_s == pytest.approx((0.001, 0.002, 0.003))
    bad = [((0.0, 0.0), 0.01), ((0.0, math.nan, 0.0), 0.01), ((1.0, 0.0, 0.0), 0.01),
           ((0.0, 0.0, 0.0), 0.0), ((0.0, 0.0, 0.0), (0.01, -0.01, 0.01)),
           ((0.0, 0.0, 0.0), math.inf), ('abc', 0.01)]
    for offset, sigma in bad:
        with pytest.raises(ValueError):
            f.set_gyro_offset(offset, sigma)
    assert f.status.gyro_offset_rad_s == (0.01, 0.02, -0.03)
    f.reset()
    assert f.status.gyro_offset_rad_s == (0.0, 0.0, 0.0)
    assert f.status.gyro_offset_sigma_rad_s == (f.settings.offset_sigma_max_rad_s,) * 3
