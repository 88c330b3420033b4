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

"""The magnetometer's heading term on simulated trials, against the truth (scipy Rotation)."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.core import filter_settings, fusion, kernel, motions, quaternion, simulator

RATE_HZ = 100.0
FIELD = simulator.MagneticField(norm_t=48e-6, dip_rad=math.radians(65.0))
START_YAW_RAD = math.radians(40.0)


def rotations(q_wxyz):
    q = np.asarray(q_wxyz)
    return Rotation.from_quat(q[:, [1, 2, 3, 0]])


def heading_error_deg(q_est, q_true):
    """Signed yaw of the error rotation est * true^-1 about the world's vertical, deg."""
    error = rotations(q_est) * rotations(q_true).inv()
    return np.degrees(error.as_euler('ZYX')[:, 0])


def inclination_deg(q_wxyz):
    """Angle between the body's z axis and the world's vertical, per sample, deg."""
    up_body = rotations(q_wxyz).inv().apply([0.0, 0.0, 1.0])
    return np.degrees(np.arccos(np.clip(up_body[:, 2], -1.0, 1.0))), up_body


def swing_trial(field=FIELD, errors=simulator.SensorErrors(), seed=1, motion=None):
    """Swings about each axis from a start 40 deg east of north (the paper's trial)."""
    turn = (math.cos(0.5 * START_YAW_RAD), 0.0, 0.0, math.sin(0.5 * START_YAW_RAD))
    motion = motion or motions.SwingMotion(repetitions=3)
    mounted = motions.MountedMotion(motion, turn)
    duration_s = getattr(motion, 'duration_s', 120.0)
    return simulator.simulate(mounted, RATE_HZ, duration_s, errors, seed=seed, field=field)


def run(rec, settings=filter_settings.FilterSettings(), mag='recording'):
    f = fusion.DcmFilter(settings)
    q = f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s,
                       mag=rec.mag_t if isinstance(mag, str) else mag).quaternion_wxyz
    return q, f


def per_sample(rec, settings=filter_settings.FilterSettings(), mag=None):
    """Run update() sample by sample; return the orientations and the statuses."""
    f = fusion.DcmFilter(settings)
    mag = rec.mag_t if mag is None else mag
    estimates = [f.update(g, a, dt, mag=m)
                 for g, a, dt, m in zip(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s, mag)]
    return np.array([e.quaternion_wxyz for e in estimates]), [e.status for e in estimates]


def test_magnetic_start_and_the_heading_follows_the_field():
    rec = swing_trial()
    q, _ = run(rec)
    error = heading_error_deg(q, rec.truth_wxyz)
    # The first sample already heads north by the field (not 40 deg off).
    assert abs(error[0]) < 2.5
    assert np.sqrt(np.mean(error ** 2)) < 0.5
    assert np.max(np.abs(error)) < 1.5


def test_zero_start_holds_yaw_zero_where_it_started_against_a_gyro_drift():
    """Yaw 0 at the start, and the field keeps it there: a 6-axis run drifts away."""
    errors = simulator.SensorErrors(gyro_bias_rad_s=(0.0, 0.0, math.radians(0.5)))
    rec = swing_trial(errors=errors)
    # No offset learning at all: only the field can stop the drift.
    settings = filter_settings.FilterSettings(initial_heading='zero', calibration_time=0.0,
                                              rest_detection=False, offset_in_motion=False)
    q9, _ = run(rec, settings)
    q6, _ = run(rec, settings, mag=None)
    assert abs(quaternion.to_euler(q9[:1])[0, 2]) < 1e-9
    relative9 = heading_error_deg(q9, rec.truth_wxyz) + math.degrees(START_YAW_RAD)
    relative6 = heading_error_deg(q6, rec.truth_wxyz) + math.degrees(START_YAW_RAD)
    # A proportional loop leaves at most offset / gain (5.6 deg); 6D drifts on.
    assert np.max(np.abs(relative9)) < 0.5 / settings.mag_gain + 1.0
    assert np.max(np.abs(relative6)) > 15.0


def test_a_disturbance_is_rejected_and_the_field_used_again_after_it():
    start_s, end_s = 25.0, 45.0
    disturbed = simulator.MagneticField(
        norm_t=FIELD.norm_t, dip_rad=FIELD.dip_rad,
        disturbances=((start_s, end_s, (25e-6, 0.0, 0.0)),))
    rec = swing_trial(field=disturbed)
    q, statuses = per_sample(rec)
    error = heading_error_deg(q, rec.truth_wxyz)
    during = (rec.time_s >= start_s) & (rec.time_s < end_s)
    assert np.max(np.abs(error[during])) < 1.5
    # The same field with the checks opened up pulls the heading far off.
    trusting = filter_settings.FilterSettings(mag_norm_tolerance=10.0,
                                              mag_dip_tolerance_rad=math.pi)
    q_trusting, _ = run(rec, trusting)
    assert np.max(np.abs(heading_error_deg(q_trusting, rec.truth_wxyz)[during])) > 10.0

    kinds = np.array([s.mag.value for s in statuses])
    sigma = np.array([s.heading_sigma_rad for s in statuses])
    assert np.all(kinds[during & (rec.time_s > start_s + 0.1)] == 'disturbed')
    assert np.all(kinds[rec.time_s >= end_s + 0.1] == 'used')
    trusted = filter_settings.FilterSettings().mag_heading_sigma_rad
    assert sigma[rec.time_s < start_s][-1] == pytest.approx(trusted)
    # The variance grows while the heading runs on the gyro, and shrinks back after.
    inside = sigma[during]
    assert np.all(np.diff(inside[5:]) >= 0.0) and inside[-1] > 1.05 * trusted
    assert sigma[-1] < 1.05 * trusted and sigma[-1] < inside[-1]


def test_a_new_steady_field_becomes_the_reference_after_a_while():
    """Moved for good to a place whose field has another norm, dip and direction."""
    change_s = 20.0
    # From change_s on the field reads 30 % stronger, 6 deg steeper, turned 20 deg.
    new = simulator.MagneticField(norm_t=1.3 * FIELD.norm_t, dip_rad=FIELD.dip_rad
                                  + math.radians(6.0), declination_rad=math.radians(20.0))
    shift = new.earth_field_t() - FIELD.earth_field_t()
    moved = simulator.MagneticField(norm_t=FIELD.norm_t, dip_rad=FIELD.dip_rad,
                                    disturbances=((change_s, 1e9, tuple(shift)),))
    rec = swing_trial(field=moved, motion=motions.WanderMotion())
    settings = filter_settings.FilterSettings()
    q, statuses = per_sample(rec, settings)
    kinds = [s.mag.value for s in statuses]
    after = rec.time_s >= change_s
    first_new = np.flatnonzero(np.array(kinds) == 'new field')
    assert len(first_new) >= 1
    taken_s = rec.time_s[first_new[0]] - change_s
    assert settings.mag_new_field_time_s <= taken_s < settings.mag_new_field_time_s + 10.0
    # Then the heading follows the new north: 20 deg east of the old one.
    error = heading_error_deg(q, rec.truth_wxyz)
    settled = after & (rec.time_s > rec.time_s[first_new[0]] + 40.0)
    assert np.all(np.abs(error[settled] - 20.0) < 2.0)
    assert np.all(np.abs(error[after & (rec.time_s < change_s + 10.0)]) < 1.5)


@pytest.mark.parametrize('dip_deg, disturbance_t', [(85.0, 0.0), (65.0, 30e-6)])
def test_the_field_never_tilts_roll_and_pitch(dip_deg, disturbance_t):
    """A steep or a disturbed field, trusted whatever it does, moves the heading only."""
    field = simulator.MagneticField(norm_t=FIELD.norm_t, dip_rad=math.radians(dip_deg),
                                    disturbances=((20.0, 40.0, (0.0, disturbance_t,
                                                                disturbance_t)),))
    rec = swing_trial(field=field, errors=simulator.datasheet_board(np.random.default_rng(4)))
    trusting = filter_settings.FilterSettings(mag_norm_tolerance=10.0,
                                              mag_dip_tolerance_rad=math.pi, mag_gain=1.0)
    q9, _ = run(rec, trusting)
    q6, _ = run(rec, trusting, mag=None)
    _, up9 = inclination_deg(q9)
    _, up6 = inclination_deg(q6)
    _, up_true = inclination_deg(rec.truth_wxyz)
    tilt_error9 = np.degrees(np.arccos(np.clip(np.sum(up9 * up_true, axis=1), -1, 1)))
    tilt_error6 = np.degrees(np.arccos(np.clip(np.sum(up6 * up_true, axis=1), -1, 1)))
    # The heading moved (the test has teeth), the tilt did not.
    assert np.max(np.abs(heading_error_deg(q9, q6))) > 5.0
    assert np.sqrt(np.mean(tilt_error9 ** 2)) <= np.sqrt(np.mean(tilt_error6 ** 2)) + 0.02
    assert np.max(np.abs(tilt_error9 - tilt_error6)) < 0.2


def test_a_slower_magnetometer_heads_as_well():
    """The field at a quarter of the IMU rate (NaN rows between) does nearly as well."""
    rec = swing_trial()
    slow = rec.mag_t.copy()
    slow[np.arange(len(slow)) % 4 != 0] = np.nan
    q_every, _ = run(rec)
    q_slow, _ = run(rec, mag=slow)
    every = heading_error_deg(q_every, rec.truth_wxyz)
    quarter = heading_error_deg(q_slow, rec.truth_wxyz)
    assert np.sqrt(np.mean(quarter ** 2)) < np.sqrt(np.mean(every ** 2)) + 0.1


def test_update_and_update_batch_agree_with_and_without_numba():
    rec = swing_trial()
    n = 1500
    mag = rec.mag_t[:n].copy()
    mag[np.arange(n) % 3 != 0] = np.nan
    f_py = fusion.DcmFilter()
    q_py = f_py.update_batch(rec.gyro_rad_s[:n], rec.accel_m_s2[:n], rec.dt_s[:n], mag=mag,
                             compiled=False).quaternion_wxyz
    f_nb = fusion.DcmFilter()
    q_nb = f_nb.update_batch(rec.gyro_rad_s[:n], rec.accel_m_s2[:n], rec.dt_s[:n], mag=mag,
                             compiled=True).quaternion_wxyz
    # update() takes None for "no new sample", as well as a NaN row.
    per = [None if np.isnan(m[0]) else m for m in mag]
    q_update, statuses = per_sample(rec_cut(rec, n), mag=per)
    np.testing.assert_array_equal(q_py, q_nb)
    np.testing.assert_array_equal(q_py, q_update)
    assert f_py.status.heading_sigma_rad == f_nb.status.heading_sigma_rad


def rec_cut(rec, n):
    return simulator.Recording(time_s=rec.time_s[:n], gyro_rad_s=rec.gyro_rad_s[:n],
                               accel_m_s2=rec.accel_m_s2[:n])


def test_without_a_field_every_path_is_the_six_axis_filter_bit_for_bit():
    rec = swing_trial(errors=simulator.datasheet_board(np.random.default_rng(2)))
    for settings in (filter_settings.FilterSettings(), filter_settings.FilterSettings.paper()):
        q6, f6 = run(rec, settings, mag=None)
        q_nan, f_nan = run(rec, settings, mag=np.full((len(rec), 3), np.nan))
        np.testing.assert_array_equal(q6, q_nan)
        assert f_nan.status.mag == fusion.MagStatus.NONE
        assert f_nan.status.heading_sigma_rad == pytest.approx(math.pi / math.sqrt(3.0))
        n = 800
        q_update, _ = per_sample(rec_cut(rec, n), settings, mag=[None] * n)
        np.testing.assert_array_equal(q6[:n], q_update)


def test_heading_sigma_is_that_of_an_unknown_heading_without_a_field():
    f = fusion.DcmFilter()
    assert f.status.heading_sigma_rad ** 2 == pytest.approx(math.pi ** 2 / 3.0)
    f.update((0.0, 0.0, 0.0), (0.0, 0.0, 9.8), 0.01)
    assert f.status.heading_sigma_rad ** 2 == pytest.approx(math.pi ** 2 / 3.0)
    f.update((0.0, 0.0, 0.0), (0.0, 0.0, 9.8), 0.01, mag=(0.0, 20e-6, -40e-6))
    assert f.status.mag == fusion.MagStatus.USED
    assert f.status.heading_sigma_rad == pytest.approx(f.settings.mag_heading_sigma_rad)
    # The field's horizontal part along body +y, lying flat: body y is north, yaw 0 (ENU).
    assert f.update((0.0, 0.0, 0.0), (0.0, 0.0, 9.8), 0.01).euler_rad[2] == pytest.approx(
        0.0, abs=1e-9)
    f.reset()
    assert f.status.mag == fusion.MagStatus.NONE
    assert f.status.heading_sigma_rad ** 2 == pytest.approx(math.pi ** 2 / 3.0)


def test_the_first_field_sets_yaw_from_its_horizontal_part():
    """A field whose horizontal part points along body -x: north is body -x, yaw is -90 deg."""
    f = fusion.DcmFilter()
    e = f.update((0.0, 0.0, 0.0), (0.0, 0.0, 9.8), 0.01, mag=(-20e-6, 0.0, -40e-6))
    # Turning the body by -90 deg about up takes its -x axis onto world +y (north).
    assert e.euler_rad[2] == pytest.approx(-math.pi / 2.0, abs=1e-9)
    assert e.euler_rad[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize('name, value', [
    ('mag_gain', -0.1), ('mag_norm_tolerance', 0.0), ('mag_dip_tolerance_rad', 4.0),
    ('mag_reference_time_constant_s', 0.0), ('mag_new_field_time_s', -1.0),
    ('mag_heading_sigma_rad', 0.0), ('initial_heading', 'south'), ('mag_gain', math.nan)])
def test_heading_settings_are_validated(name, value):
    with pytest.raises(ValueError, match=name):
        filter_settings.FilterSettings(**{name: value})


def test_heading_settings_change_live_without_a_jump():
    rec = swing_trial()
    half = len(rec) // 2
    f = fusion.DcmFilter()
    f.update_batch(rec.gyro_rad_s[:half], rec.accel_m_s2[:half], rec.dt_s[:half],
                   mag=rec.mag_t[:half])
    before = f.quaternion_wxyz
    f.set_settings(f.settings.replace(mag_gain=0.5, mag_norm_tolerance=0.05))
    assert f.quaternion_wxyz == before
    q = f.update_batch(rec.gyro_rad_s[half:], rec.accel_m_s2[half:], rec.dt_s[half:],
                       mag=rec.mag_t[half:]).quaternion_wxyz
    assert np.max(np.abs(heading_error_deg(q, rec.truth_wxyz[half:]))) < 1.5
    assert f.status.mag == fusion.MagStatus.USED


def test_the_kernel_sees_each_setting_once():
    """Each heading setting lands in its own parameter slot."""
    params = filter_settings.FilterSettings(mag_gain=0.25, mag_norm_tolerance=0.3).to_params()
    assert params[kernel.P_MAG_GAIN] == 0.25
    assert params[kernel.P_MAG_NORM_TOL] == 0.3
    assert params[kernel.P_MAG_INITIAL] == 1.0
    zero = filter_settings.FilterSettings(initial_heading='zero')
    assert zero.to_params()[kernel.P_MAG_INITIAL] == 0.0


def test_a_field_with_the_first_sample_of_a_start_or_reset_is_taken_without_error():
    # The node's first sample, and the first after a reset, have dt 0.
    f = fusion.DcmFilter()
    field = (2e-5, 0.0, -4e-5)
    for _ in range(2):
        first = f.update((0.0, 0.0, 0.0), (0.0, 0.0, 9.81), 0.0, mag=field)
        assert np.all(np.isfinite(first.quaternion_wxyz))
        after = f.update((0.0, 0.0, 0.0), (0.0, 0.0, 9.81), 0.01, mag=field)
        assert np.all(np.isfinite(after.quaternion_wxyz))
        f.reset()
