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

"""The filter against simulated ground truth: the paper's claims, calibration, settings."""

import math
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.core import (
    compiled_kernel, constants, filter_settings, fusion, jitable, kernel, metrics, motions,
    quaternion, simulator)
from imu_dcm_fusion.core.filter_settings import FilterSettings
from imu_dcm_fusion.core.fusion import Calibration, DcmFilter

RATE_HZ = 200.0
STATIC_S = 300.0


def run(settings, rec):
    return DcmFilter(settings).update_batch(rec.gyro_rad_s, rec.accel_m_s2,
                                            rec.dt_s).quaternion_wxyz


def static_trial(bias_deg_s=(0.5, -0.3, 0.8), seed=1):
    motion = motions.StaticMotion(roll_rad=0.2, pitch_rad=-0.1)
    errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians(bias_deg_s)))
    return simulator.simulate(motion, RATE_HZ, STATIC_S, errors, seed=seed)


@pytest.fixture(scope='module')
def static_rec():
    return static_trial()


def euler_deg(q):
    return np.degrees(np.unwrap(quaternion.to_euler(q), axis=0))


def rotation_angle_rad(rate_rad_s, duration_s):
    """Angle in [0, pi] of a rotation at a constant rate."""
    angle = abs(rate_rad_s * duration_s) % (2 * math.pi)
    return min(angle, 2 * math.pi - angle)


def test_gyro_only_drifts_by_bias_times_time(static_rec):
    q = run(FilterSettings.paper(estimator='gyro', calibration_time=0.0), static_rec)
    angle = metrics.total_error_rad(q[-1], static_rec.truth_wxyz[-1])
    bias = np.linalg.norm(np.radians([0.5, -0.3, 0.8]))
    duration = static_rec.time_s[-1]
    # Loose bound: the first sample's noisy tilt is part of the error too.
    assert angle == pytest.approx(rotation_angle_rad(bias, duration), abs=0.01)


def test_gyro_only_drifts_by_the_residual_offset_after_calibration(static_rec):
    f = DcmFilter(FilterSettings.paper(estimator='gyro', calibration_time=1.0))
    q = f.update_batch(static_rec.gyro_rad_s, static_rec.accel_m_s2,
                       static_rec.dt_s).quaternion_wxyz
    residual = np.array(f.status.gyro_offset_rad_s) - np.radians([0.5, -0.3, 0.8])
    # The offset is the mean of ~200 samples of white noise ...
    sigma = constants.MPU6050_GYRO_NOISE_DENSITY_RAD_S * math.sqrt(RATE_HZ / 2)
    assert np.all(np.abs(residual) < 4.5 * sigma / math.sqrt(RATE_HZ))
    # ... and what it leaves turns into drift at that rate.
    after = static_rec.time_s >= 1.0
    angle = metrics.total_error_rad(q[after][-1], q[after][0])
    duration = static_rec.time_s[-1] - static_rec.time_s[after][0]
    assert angle == pytest.approx(np.linalg.norm(residual) * duration, rel=0.05)


def test_accel_only_does_not_drift_but_is_noisier_than_pi(static_rec):
    t = static_rec.time_s
    accel = euler_deg(run(FilterSettings.paper(estimator='accel'), static_rec))
    pi = euler_deg(run(FilterSettings.paper(), static_rec))
    drift = metrics.drift_rad(t, np.radians(accel[:, :2]))
    assert np.all(np.abs(np.degrees(drift)) < 0.05)
    noise_accel = np.degrees(metrics.noise_rmse_rad(t, np.radians(accel[:, :2])))
    noise_pi = np.degrees(metrics.noise_rmse_rad(t[1000:], np.radians(pi[1000:, :2])))
    assert np.all(noise_accel > 10.0 * noise_pi)


def test_pi_keeps_roll_pitch_still_while_yaw_drifts_with_the_residual_bias(static_rec):
    """Table 1's pattern: roll/pitch drift < 0.05 deg in 5 min; yaw is unobservable."""
    t = static_rec.time_s
    q = run(FilterSettings.paper(), static_rec)
    after = t > 1.0
    drift = np.abs(np.degrees(metrics.drift_rad(t[after], quaternion.to_euler(q[after]))))
    assert drift[0] < 0.05 and drift[1] < 0.05

    # Without calibration the whole z offset turns into yaw drift, roll and
    # pitch still hold (after the correction's transient of a few 1/kp).
    q = run(FilterSettings.paper(calibration_time=0.0), static_rec)
    settled = t > 60.0
    rpy = quaternion.to_euler(q[settled])
    drift = np.degrees(metrics.drift_rad(t[settled], rpy))
    assert abs(drift[0]) < 0.05 and abs(drift[1]) < 0.05
    yaw_rate = drift[2] / (t[-1] - 60.0)
    assert yaw_rate == pytest.approx(0.8 * math.cos(0.2) * math.cos(0.1), rel=0.1)


def test_full_correction_follows_the_accelerometer_noise(static_rec):
    t = static_rec.time_s
    full = euler_deg(run(FilterSettings.paper(estimator='full'), static_rec))
    accel = euler_deg(run(FilterSettings.paper(estimator='accel'), static_rec))
    np.testing.assert_allclose(metrics.noise_rmse_rad(t, np.radians(full[:, :2])),
                               metrics.noise_rmse_rad(t, np.radians(accel[:, :2])), rtol=0.2)


@pytest.mark.parametrize('path', ['imp', 'comp'])
def test_pi_tracks_swings_with_both_dcm_paths(path):
    motion = motions.SwingMotion(period_s=4.0, repetitions=3)
    errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians([1.0, -2.0, 0.5])))
    rec = simulator.simulate(motion, RATE_HZ, motion.duration_s, errors, seed=3)
    q = run(FilterSettings.paper(dcm_path=path, kp=0.5), rec)
    incl = np.degrees(metrics.inclination_error_rad(q, rec.truth_wxyz))
    assert np.sqrt(np.mean(incl[rec.moving] ** 2)) < 1.0
    gyro_only = run(FilterSettings.paper(estimator='gyro', calibration_time=0.0,
                                         dcm_path=path), rec)
    incl_gyro = np.degrees(metrics.inclination_error_rad(gyro_only, rec.truth_wxyz))
    assert incl_gyro[-1] > 10.0


def test_first_sample_sets_roll_and_pitch_with_yaw_zero():
    f = DcmFilter()
    est = f.update((0.0, 0.0, 0.0), (0.0, 4.9, 8.49), 0.005)
    roll, pitch, yaw = est.euler_rad
    assert roll == pytest.approx(math.atan2(4.9, 8.49))
    assert pitch == pytest.approx(0.0) and yaw == pytest.approx(0.0)
    assert est.status.initialized


def test_calibration_learns_the_offset_at_rest(static_rec):
    f = DcmFilter(FilterSettings(calibration_time=2.0))
    assert f.status.calibration is Calibration.PENDING
    n = int(3.0 * RATE_HZ)
    for g, a, dt in zip(static_rec.gyro_rad_s[:n], static_rec.accel_m_s2[:n], static_rec.dt_s):
        est = f.update(g, a, dt)
    assert est.status.calibration is Calibration.DONE
    sigma = constants.MPU6050_GYRO_NOISE_DENSITY_RAD_S * math.sqrt(RATE_HZ / 2)
    np.testing.assert_allclose(est.status.gyro_offset_rad_s, np.radians([0.5, -0.3, 0.8]),
                               atol=5 * sigma / math.sqrt(2.0 * RATE_HZ))


def test_motion_during_calibration_is_reported_and_the_offset_kept():
    motion = motions.SwingMotion(rest_s=0.0, period_s=2.0)
    rec = simulator.simulate(motion, RATE_HZ, 5.0, seed=4)
    f = DcmFilter(FilterSettings(calibration_time=2.0))
    statuses = [f.update(g, a, dt).status
                for g, a, dt in zip(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s)]
    assert statuses[-1].calibration is Calibration.MOVING
    assert not statuses[-1].calibrating
    # At the abort the offset is the one from before the window, still unknown;
    # from there on the estimator may learn it in motion.
    aborted = next(s for s in statuses if s.calibration is Calibration.MOVING)
    assert aborted.gyro_offset_rad_s == (0.0, 0.0, 0.0)
    unknown = FilterSettings().offset_sigma_max_rad_s
    np.testing.assert_allclose(aborted.gyro_offset_sigma_rad_s, unknown, rtol=1e-12)


def test_start_calibration_at_rest_replaces_the_offset(static_rec):
    f = DcmFilter(FilterSettings.paper(calibration_time=0.0))
    f.update_batch(static_rec.gyro_rad_s[:200], static_rec.accel_m_s2[:200], static_rec.dt_s[:200])
    assert f.status.calibration is Calibration.OFF
    f.start_calibration()
    f.update_batch(static_rec.gyro_rad_s[200:800], static_rec.accel_m_s2[200:800],
                   static_rec.dt_s[200:800])
    assert f.status.calibration is Calibration.DONE
    np.testing.assert_allclose(f.status.gyro_offset_rad_s, np.radians([0.5, -0.3, 0.8]),
                               atol=2e-3)


def test_new_gains_take_effect_without_a_jump(static_rec):
    f = DcmFilter(FilterSettings(kp=0.1))
    f.update_batch(static_rec.gyro_rad_s[:1000], static_rec.accel_m_s2[:1000],
                   static_rec.dt_s[:1000])
    before = np.array(f.quaternion_wxyz)
    f.set_settings(f.settings.replace(kp=5.0, ki=0.1))
    after = np.array(f.update(static_rec.gyro_rad_s[1000], static_rec.accel_m_s2[1000],
                              0.005).quaternion_wxyz)
    assert np.degrees(metrics.total_error_rad(before, after)) < 0.1
    assert f.settings.kp == 5.0


def test_reset_restores_the_initial_state(static_rec):
    f = DcmFilter()
    fresh = f.status, f.quaternion_wxyz
    f.update_batch(static_rec.gyro_rad_s[:500], static_rec.accel_m_s2[:500],
                   static_rec.dt_s[:500])
    assert f.status != fresh[0]
    f.reset()
    assert (f.status, f.quaternion_wxyz) == fresh


@pytest.mark.parametrize('gyro, accel, dt, reason', [
    ((math.nan, 0.0, 0.0), (0.0, 0.0, 9.8), 0.01, 'non-finite input'),
    ((0.0, 0.0, 0.0), (0.0, math.inf, 9.8), 0.01, 'non-finite input'),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 9.8), 0.0, 'non-positive dt'),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 9.8), -0.01, 'non-positive dt'),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.01, 'no gravity direction'),
])
def test_bad_samples_are_reported_and_do_not_corrupt_the_state(gyro, accel, dt, reason):
    f = DcmFilter()
    f.update((0.01, 0.0, 0.0), (0.0, 0.0, 9.8), 0.01)
    before = f.quaternion_wxyz
    est = f.update(gyro, accel, dt)
    assert est.status.rejected == reason
    assert isinstance(est.status.rejected, fusion.Rejection)
    assert all(math.isfinite(v) for v in est.quaternion_wxyz)
    if reason != 'no gravity direction':
        assert est.quaternion_wxyz == before


@pytest.mark.parametrize('field, value', [
    ('kp', -0.1), ('kp', math.nan), ('kp', 'fast'), ('kp', True),
    ('ki', -1.0), ('calibration_time', -1.0), ('calibration_time', math.inf),
    ('estimator', 'kalman'), ('dcm_path', 'euler'),
    ('calibration_gyro_tolerance_rad_s', 0.0), ('calibration_accel_tolerance_m_s2', -1.0),
    ('min_accel_m_s2', -1.0), ('accel_time_constant_s', -0.1), ('integral_limit_rad_s', 0.0),
    ('rest_detection', 1), ('rest_min_time_s', math.nan), ('max_dt_s', 0.0),
])
def test_bad_settings_raise_value_error_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        FilterSettings(**{field: value})


def test_settings_accept_strings_for_enums():
    s = FilterSettings(estimator='gyro', dcm_path='comp')
    assert s.estimator is filter_settings.Estimator.GYRO
    assert s.dcm_path is filter_settings.DcmPath.COMP


# The filter beyond the paper: earth-frame accelerometer low-pass, rest
# detection with offset re-estimation, bounded integral (the defaults).

def test_defaults_hold_a_large_offset_mpu6050_still_for_five_minutes():
    """3 deg/s offset per axis: yaw < 0.5 deg and roll/pitch < 0.05 deg after calibration."""
    for rate_hz in (200.0, 1000.0):
        motion = motions.StaticMotion(roll_rad=0.3, pitch_rad=-0.2, yaw_rad=1.0)
        errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians([3.0, 3.0, 3.0])))
        rec = simulator.simulate(motion, rate_hz, STATIC_S + 1.0, errors, seed=11)
        q = run(FilterSettings(), rec)
        after = rec.time_s > 1.0
        drift = np.abs(np.degrees(metrics.drift_rad(rec.time_s[after],
                                                    quaternion.to_euler(q[after]))))
        assert drift[0] < 0.05 and drift[1] < 0.05, drift
        assert drift[2] < 0.5, drift


def test_rest_detection_follows_an_offset_that_drifts():
    """At rest the offset ramps by up to 0.6 deg/s in 2 minutes (an MPU6050 warming up)."""
    rec = static_trial(bias_deg_s=(0.5, -0.3, 0.8), seed=5)
    ramp_deg_s = np.array([0.5, -0.4, 0.6])
    rec.gyro_rad_s += np.radians(np.clip((rec.time_s[:, None] - 60.0) / 120.0, 0.0, 1.0)
                                 * ramp_deg_s)
    f = DcmFilter(FilterSettings())
    q = f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s).quaternion_wxyz
    np.testing.assert_allclose(np.degrees(f.status.gyro_offset_rad_s),
                               np.array([0.5, -0.3, 0.8]) + ramp_deg_s, atol=0.01)
    assert f.status.at_rest
    after = rec.time_s > 1.0
    yaw_drift = metrics.drift_rad(rec.time_s[after], quaternion.to_euler(q[after])[:, 2])
    assert abs(np.degrees(yaw_drift)) < 1.0
    # The paper's filter keeps its start-up offset and turns the ramp into yaw drift.
    q_paper = run(FilterSettings.paper(), rec)
    yaw_paper = metrics.drift_rad(rec.time_s[after], quaternion.to_euler(q_paper[after])[:, 2])
    assert abs(np.degrees(yaw_paper)) > 50.0


def test_slow_turn_is_not_learnt_as_offset():
    """Turning at 3 deg/s about z for a minute: the offset must stay put."""
    rate_hz = 200.0
    t = np.arange(0.0, 90.0, 1.0 / rate_hz)

    class SlowTurn:
        def orientation(self, t_s):
            yaw = np.radians(3.0) * np.clip(np.asarray(t_s) - 10.0, 0.0, None)
            return quaternion.from_euler(0.0, 0.0, yaw)

        def linear_acceleration(self, t_s):
            return np.zeros((len(t_s), 3))

        def moving(self, t_s):
            return np.asarray(t_s) > 10.0

    rec = simulator.simulate(SlowTurn(), rate_hz, t[-1], seed=6)
    f = DcmFilter(FilterSettings())
    q = f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s).quaternion_wxyz
    assert np.degrees(np.abs(f.status.gyro_offset_rad_s)).max() < 0.05
    heading = np.degrees(metrics.heading_error_rad(q[-1], rec.truth_wxyz[-1]))
    assert heading < 1.0


def test_earth_frame_low_pass_rejects_linear_acceleration_better_than_the_paper():
    motion = motions.SwingMotion(repetitions=3, linear_accel_m_s2=5.0)
    errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians([1.0, -1.0, 0.5])))
    rec = simulator.simulate(motion, RATE_HZ, motion.duration_s, errors, seed=8)
    ours = metrics.score(run(FilterSettings(), rec), rec)['inclination_rmse_deg']
    paper = metrics.score(run(FilterSettings.paper(), rec), rec)['inclination_rmse_deg']
    assert ours < 0.6 * paper, (ours, paper)


def test_integral_is_bounded():
    """Linear acceleration held for a long time must not wind the integral up."""
    f = DcmFilter(FilterSettings(ki=1.0, rest_detection=False))
    for _ in range(2000):
        f.update((0.0, 0.0, 0.0), (0.0, 0.0, 9.81), 0.005)
    for _ in range(20000):
        f.update((0.0, 0.0, 0.0), (3.0, 0.0, 9.81), 0.005)
    correction = np.abs(np.array(f.status.integral)) * f.settings.ki
    assert correction.max() <= f.settings.integral_limit_rad_s * (1 + 1e-12)


def test_paper_preset_is_the_plain_filter():
    s = FilterSettings.paper()
    assert (s.kp, s.ki, s.accel_time_constant_s, s.rest_detection) == (0.1, 0.0, 0.0, False)
    assert FilterSettings.paper(kp=0.3).kp == 0.3


def test_every_numeric_setting_has_a_range_and_a_description():
    for field in FilterSettings.fields():
        assert field.metadata['description']
        if isinstance(field.default, float):
            low, high, _ = field.metadata['range']
            assert low <= field.default <= high


@pytest.mark.parametrize('estimator', ['full', 'pi'])
def test_zero_min_accel_with_an_all_zero_accelerometer_sample_is_gyro_only(estimator):
    """min_accel_m_s2 = 0 is legal; a zero accelerometer still has no gravity direction."""
    settings = FilterSettings.paper(min_accel_m_s2=0.0, estimator=estimator, calibration_time=0.0)
    gyro = np.array([[0.0, 0.0, 0.0], [0.2, -0.1, 0.3], [0.2, -0.1, 0.3]])
    accel = np.array([[0.0, 0.0, 9.81], [0.0, 0.0, 0.0], [0.0, 0.0, 9.81]])
    dt = np.array([0.01, 0.01, 0.01])
    per_sample = DcmFilter(settings)
    estimates = [per_sample.update(g, a, d) for g, a, d in zip(gyro, accel, dt)]
    assert estimates[1].status.rejected == 'no gravity direction'
    # The zero sample integrates the gyro alone: a 0.01 s turn at the gyro's rate.
    w, x, y, z = estimates[0].quaternion_wxyz
    turn = Rotation.from_quat([x, y, z, w]) * Rotation.from_rotvec(gyro[1] * dt[1])
    x, y, z, w = turn.as_quat()
    assert np.degrees(metrics.total_error_rad(estimates[1].quaternion_wxyz, (w, x, y, z))) < 1e-6
    for compiled in (False, True):
        result = DcmFilter(settings).update_batch(gyro, accel, dt, compiled=compiled)
        assert np.all(np.isfinite(result.quaternion_wxyz))
        assert result.rejections()[1] == 'no gravity direction'
        np.testing.assert_array_equal(result.quaternion_wxyz,
                                      [e.quaternion_wxyz for e in estimates])


def _drifting_filter(**changes):
    """Make a pipelined PI filter, calibrate it, then turn it by a gyro offset it does not know.

    Returns the filter and the offset, rad/s; the level accelerometer has
    made the filter a correction that is still pending and, with ``ki``, an
    integral that is not zero.
    """
    # The offset estimator would move the offset too; only the correction is watched here.
    settings = FilterSettings(calibration_time=1.0, rest_detection=False,
                              offset_in_motion=False, **changes)
    assert settings.accel_time_constant_s > 0.0  # the pipelined correction
    f = DcmFilter(settings)
    level = (0.0, 0.0, 9.81)
    for _ in range(202):
        f.update((0.0, 0.0, 0.0), level, 0.005)
    assert f.status.calibration is Calibration.DONE
    offset = (0.2, 0.0, 0.0)
    for _ in range(200):
        f.update(offset, level, 0.005)
    return f, offset


def test_a_settings_change_drops_the_pending_correction():
    f, _ = _drifting_filter()
    f.set_settings(f.settings.replace(kp=0.0, ki=0.0))
    before = f.quaternion_wxyz
    # No gain and no rate: nothing may turn the estimate, not even the old gains.
    assert f.update((0.0, 0.0, 0.0), (0.0, 0.0, 9.81), 0.005).quaternion_wxyz == before


def test_start_calibration_drops_the_pending_correction():
    f, offset = _drifting_filter()
    f.start_calibration()
    before = f.quaternion_wxyz
    # The window's first sample is its own mean: with the offset it sets, the gyro
    # turns nothing, and the correction from this sample acts from the next one on.
    estimate = f.update(offset, (0.0, 0.0, 9.81), 0.005)
    assert estimate.status.gyro_offset_rad_s == offset
    assert estimate.quaternion_wxyz == before


def test_an_aborted_calibration_keeps_the_integral_as_well_as_the_offset():
    f, offset = _drifting_filter(ki=0.05)
    status = f.status
    assert max(abs(v) for v in status.integral) > 1e-3
    f.start_calibration()
    for _ in range(10):
        f.update(offset, (0.0, 0.0, 9.81), 0.005)
    # A turn of 1 rad/s more: moving, the window aborts.
    estimate = f.update((1.2, 0.0, 0.0), (0.0, 0.0, 9.81), 0.005)
    assert estimate.status.calibration is Calibration.MOVING
    assert estimate.status.gyro_offset_rad_s == status.gyro_offset_rad_s
    assert estimate.status.integral == status.integral


def test_outcome_codes_are_distinct_and_each_has_its_own_rejection():
    choices = {'GYRO', 'ACCEL', 'FULL', 'PI', 'IMP', 'COMP'}
    outcomes = {name: value for name, value in vars(kernel).items()
                if name.isupper() and isinstance(value, int) and name not in choices
                and not name.startswith(('P_', 'S_', 'R_', 'N_', 'CAL_', 'CALIBRATION_', 'MAG_',
                                         '_'))}
    assert len(set(outcomes.values())) == len(outcomes), outcomes
    assert set(outcomes.values()) == set(fusion.REJECTIONS)
    assert set(fusion.REJECTIONS.values()) == set(fusion.Rejection)
    assert len(fusion.Rejection) == len(outcomes)
    assert fusion.GYRO_ONLY_REJECTIONS == {'no gravity direction', 'accel saturated'}
    gyro_only = [r for r in fusion.Rejection if r.gyro_only]
    assert gyro_only == [fusion.Rejection.NO_GRAVITY, fusion.Rejection.ACCEL_SATURATED]


@pytest.mark.parametrize('step_rad', [0.01, 0.05])
def test_comp_is_second_order_and_imp_third_order_per_step(step_rad):
    """One gyro step against scipy's exact rotation by the increment (the Eq. 4 caveat)."""
    sigma = step_rad * np.array([1.0, -2.0, 3.0]) / math.sqrt(14.0)
    errors = {}
    for path in ('imp', 'comp'):
        f = DcmFilter(FilterSettings.paper(estimator='gyro', calibration_time=0.0,
                                           dcm_path=path))
        f.update((0.0, 0.0, 0.0), (0.0, 0.0, 9.81), 0.01)  # level, yaw 0: the identity
        w, x, y, z = f.update(sigma / 0.01, (0.0, 0.0, 9.81), 0.01).quaternion_wxyz
        exact = Rotation.from_rotvec(sigma)
        errors[path] = (exact.inv() * Rotation.from_quat([x, y, z, w])).magnitude()
    # Q_imp turns by 2 atan(|sigma| / 2) about sigma: |sigma|^3 / 12 short.
    assert errors['imp'] == pytest.approx(step_rad ** 3 / 12.0, rel=0.01)
    # Q_comp's error is of second order: a fixed multiple of |sigma|^2.
    assert 0.2 < errors['comp'] / step_rad ** 2 < 0.3
    assert errors['comp'] > 20.0 * errors['imp']


def test_the_compiled_step_carries_on_the_python_steps_estimate_through_every_method():
    pytest.importorskip('numba')
    motion = motions.SwingMotion(amplitude_rad=math.radians(40.0), repetitions=2, rest_s=2.0)
    errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians((1.5, -0.7, 2.0))))
    rec = simulator.simulate(motion, RATE_HZ, 12.0, errors, seed=3)
    python, compiled = DcmFilter(), DcmFilter()
    assert not compiled.compiled

    def both(k0, k1):
        for k in range(k0, k1):
            sample = (rec.gyro_rad_s[k], rec.accel_m_s2[k], rec.dt_s[k])
            assert compiled.update(*sample) == python.update(*sample), k

    both(0, 500)  # the Python step calibrates, rests and starts to swing
    compiled.use_compiled_step(fusion.compiled_step())
    assert compiled.compiled
    both(500, 900)
    for f in (python, compiled):
        f.set_settings(f.settings.replace(kp=0.8, ki=0.02))
        f.set_gyro_offset((0.01, -0.02, 0.03), 0.01)
    both(900, 1200)
    for f in (python, compiled):
        f.start_calibration()
    both(1200, 1500)
    for compiled_batch in (False, True):
        parts = [f.update_batch(rec.gyro_rad_s[1500:1900], rec.accel_m_s2[1500:1900],
                                rec.dt_s[1500:1900], compiled=compiled_batch).quaternion_wxyz
                 for f in (python, compiled)]
        np.testing.assert_array_equal(parts[1], parts[0])
    both(1900, 2000)
    for f in (python, compiled):
        f.reset()
    both(2000, len(rec.dt_s))
    assert compiled.status == python.status
    assert compiled.quaternion_wxyz == python.quaternion_wxyz
    # Plain floats out, as from the Python step.
    assert all(type(v) is float for v in compiled.quaternion_wxyz + compiled.status.integral)


def test_without_numba_there_is_no_compiled_step_and_the_python_one_runs(monkeypatch):
    import sys
    monkeypatch.setitem(sys.modules, 'numba', None)  # import numba raises ImportError
    monkeypatch.setattr(compiled_kernel, '_COMPILED', {})
    assert fusion.compiled_step() is None
    f = DcmFilter()
    assert not f.compiled
    assert f.update((0.0, 0.0, 0.0), (0.0, 0.0, 9.81), 0.005).status.initialized
    with pytest.raises(ValueError, match='numba is not installed'):
        f.use_compiled_step(fusion.compiled_step())
    assert not f.compiled
    with pytest.raises(RuntimeError, match='numba is not installed'):
        f.update_batch(np.zeros((2, 3)), np.tile([0.0, 0.0, 9.81], (2, 1)), np.full(2, 0.005),
                       compiled=True)


def kernel_functions_called(function, *arguments):
    """Return the names of the kernel's functions that numba's build of ``function`` calls."""
    import numba
    jitable.register_with_numba()
    dispatcher = numba.njit(cache=False, error_model='numpy')(function)
    dispatcher(*arguments)
    assembly = dispatcher.inspect_asm(dispatcher.signatures[0])
    names = set()
    for symbol in re.finditer(r'_ZN14imu_dcm_fusion4core6kernel(\d+)', assembly):
        names.add(assembly[symbol.end():symbol.end() + int(symbol.group(1))])
    return names - {function.__name__}


def test_the_compiled_batch_loop_has_the_whole_step_inlined():
    """Under compiled_kernel's rule no call into the kernel is left in the batch loop.

    At numba's own threshold ten stay calls (the step, the rest detector,
    the integration, the offset's updates...); which, depends on what the
    process compiled before, so only the rule's outcome is checked.
    """
    pytest.importorskip('numba')
    with compiled_kernel._inlining_every_call():
        called = kernel_functions_called(kernel.run, *compiled_kernel._first_call_arguments('run'))
    assert called == set()
