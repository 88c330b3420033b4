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

"""Property-based tests of the filter core: no input makes it raise, emit NaN or lose unit norm."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np

from imu_dcm_fusion.fusion import DcmFilter, Estimator, FilterSettings

finite_rate = st.floats(-40.0, 40.0, allow_nan=False)             # beyond +-2000 deg/s
finite_accel = st.floats(-200.0, 200.0, allow_nan=False)          # beyond +-16 g
finite_dt = st.floats(1e-5, 0.5, allow_nan=False)
finite_sample = st.tuples(st.tuples(finite_rate, finite_rate, finite_rate),
                          st.tuples(finite_accel, finite_accel, finite_accel), finite_dt)

any_float = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(
    [0.0, -0.0, 1e-300, -1e300, 1e300, math.inf, -math.inf, math.nan])
any_sample = st.tuples(st.tuples(any_float, any_float, any_float),
                       st.tuples(any_float, any_float, any_float), any_float)

filter_settings = st.builds(
    FilterSettings,
    kp=st.floats(0.0, 50.0), ki=st.floats(0.0, 1.0),
    calibration_time=st.sampled_from([0.0, 0.01, 1.0]),
    estimator=st.sampled_from(list(Estimator)), dcm_path=st.sampled_from(['imp', 'comp']),
    accel_time_constant_s=st.sampled_from([0.0, 0.05, 2.25]),
    rest_detection=st.booleans(), rest_min_time_s=st.sampled_from([0.0, 0.1, 1.5]))


def check_estimate(estimate):
    q = np.array(estimate.quaternion_wxyz)
    assert np.all(np.isfinite(q))
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    roll, pitch, yaw = estimate.euler_rad
    assert -math.pi <= roll <= math.pi and -math.pi <= yaw <= math.pi
    assert -math.pi / 2 <= pitch <= math.pi / 2
    status = estimate.status
    assert all(math.isfinite(v) for v in status.gyro_offset_rad_s + status.integral)


@settings(max_examples=300, deadline=None)
@given(filter_settings, st.lists(finite_sample, min_size=1, max_size=60))
def test_finite_inputs_keep_a_finite_unit_quaternion(settings_, samples):
    f = DcmFilter(settings_)
    for gyro, accel, dt in samples:
        check_estimate(f.update(gyro, accel, dt))


@settings(max_examples=300, deadline=None)
@given(filter_settings, st.lists(any_sample | finite_sample, min_size=1, max_size=60))
def test_any_input_never_raises_and_never_emits_nan(settings_, samples):
    f = DcmFilter(settings_)
    for gyro, accel, dt in samples:
        estimate = f.update(gyro, accel, dt)
        check_estimate(estimate)
        values = gyro + accel + (dt,)
        if not all(math.isfinite(v) for v in values):
            assert estimate.status.rejected == 'non-finite input'


@settings(max_examples=100, deadline=None)
@given(filter_settings, st.lists(finite_sample, min_size=1, max_size=40))
def test_reset_restores_the_initial_state(settings_, samples):
    f = DcmFilter(settings_)
    initial = (f.quaternion_wxyz, f.status)
    for gyro, accel, dt in samples:
        f.update(gyro, accel, dt)
    f.reset()
    assert (f.quaternion_wxyz, f.status) == initial
    # And it behaves as a new filter from there on.
    fresh = DcmFilter(settings_)
    for gyro, accel, dt in samples:
        assert f.update(gyro, accel, dt) == fresh.update(gyro, accel, dt)


@settings(max_examples=60, deadline=None)
@given(filter_settings, st.lists(any_sample | finite_sample, min_size=2, max_size=40))
def test_batch_path_matches_per_sample_updates(settings_, samples):
    gyro = np.array([s[0] for s in samples], dtype=float)
    accel = np.array([s[1] for s in samples], dtype=float)
    dt = np.array([s[2] for s in samples], dtype=float)
    per_sample = DcmFilter(settings_)
    expected = [per_sample.update(g, a, d).quaternion_wxyz for g, a, d in zip(gyro, accel, dt)]
    for compiled in (False, None):
        batch = DcmFilter(settings_)
        np.testing.assert_array_equal(batch.update_batch(gyro, accel, dt, compiled=compiled),
                                      np.array(expected))
        assert batch.status == per_sample.status
