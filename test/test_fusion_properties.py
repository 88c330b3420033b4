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
import pytest

from imu_dcm_fusion.core.filter_settings import Estimator, FilterSettings
from imu_dcm_fusion.core.fusion import compiled_step, DcmFilter
from imu_dcm_fusion.core.fusion import Rejection
from test_batch_result import assert_batch_matches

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
    estimates = [per_sample.update(g, a, d) for g, a, d in zip(gyro, accel, dt)]
    for compiled in (False, None):
        batch = DcmFilter(settings_)
        assert_batch_matches(batch.update_batch(gyro, accel, dt, compiled=compiled), estimates)
        assert batch.status == per_sample.status


# Settings drawn from the ranges they declare, edges included, changed in
# the middle of hostile streams: every legal setting must be safe.

def _number(low, high, low_inclusive):
    # The edges and their neighbours are where divisions and overflows hide.
    start = low if low_inclusive else math.nextafter(low, math.inf)
    edges = [start, high, math.nextafter(high, -math.inf), math.nextafter(start, math.inf)]
    if not low_inclusive and low == 0.0:
        edges += [5e-324, 1e-300, 1e-160]
    return st.sampled_from(edges) | st.floats(low, high, exclude_min=not low_inclusive)


def _field_strategy(field):
    if 'range' in field.metadata:
        return _number(*field.metadata['range'])
    if isinstance(field.default, bool):
        return st.booleans()
    return st.sampled_from(list(type(field.default)))


any_legal_settings = st.builds(FilterSettings, **{
    field.name: _field_strategy(field) for field in FilterSettings.fields()})

extreme = st.sampled_from([0.0, -0.0, 5e-324, -5e-324, 1e-160, 1e-300, 1.0, 9.81, 1e3, -1e4,
                           1e4, 1e5, -1e5, 1e150, 1e308, -1e308])
extreme_dt = st.sampled_from([0.0, -0.0, -0.01, 5e-324, 1e-300, 1e-9, 0.005, 1.0, 3600.0,
                              1e308, math.inf, math.nan])
hostile_sample = (any_sample | finite_sample
                  | st.tuples(st.tuples(extreme, extreme, extreme),
                              st.tuples(extreme, extreme, extreme), extreme_dt)
                  | st.tuples(st.tuples(finite_rate, finite_rate, finite_rate),
                              st.just((0.0, 0.0, 0.0)) | st.tuples(
                                  finite_accel, finite_accel, finite_accel),
                              extreme_dt))
# A segment: settings to switch to, whether to start a calibration, then samples.
segment = st.tuples(any_legal_settings, st.booleans(),
                    st.lists(hostile_sample, min_size=1, max_size=25))


def _arrays(samples):
    return (np.array([s[0] for s in samples], dtype=float),
            np.array([s[1] for s in samples], dtype=float),
            np.array([s[2] for s in samples], dtype=float))


@settings(max_examples=300, deadline=None)
@given(st.lists(segment, min_size=1, max_size=4))
def test_legal_settings_changed_mid_stream_never_raise_or_emit_nan_on_either_path(segments):
    per_sample = DcmFilter(segments[0][0])
    python_batch = DcmFilter(segments[0][0])
    compiled_batch = DcmFilter(segments[0][0])
    # The compiled per-sample step, taken on after the first segment.
    compiled_later = DcmFilter(segments[0][0])
    filters = (python_batch, compiled_batch, compiled_later)
    for index, (settings_, calibrate, samples) in enumerate(segments):
        if index == 1:
            compiled_later.use_compiled_step(compiled_step())
        for f in (per_sample,) + filters:
            f.set_settings(settings_)
            if calibrate:
                f.start_calibration()
        estimates = []
        for gyro, accel, dt in samples:
            estimate = per_sample.update(gyro, accel, dt)
            check_estimate(estimate)
            estimates.append(estimate)
            assert compiled_later.update(gyro, accel, dt) == estimate
        gyro, accel, dt = _arrays(samples)
        python = python_batch.update_batch(gyro, accel, dt, compiled=False)
        compiled = compiled_batch.update_batch(gyro, accel, dt, compiled=True)
        assert_batch_matches(python, estimates)
        assert_batch_matches(compiled, estimates)
        np.testing.assert_array_equal(compiled.outcome, python.outcome)
        for f in filters:
            assert f.status == per_sample.status
            check_estimate(f.estimate)
        if estimates:
            last = estimates[-1]
            assert per_sample.estimate == last._replace(
                status=last.status._replace(rejected=Rejection.NONE))


@pytest.mark.parametrize('rest_detection', [False, True])
def test_uncertainties_that_square_to_zero_leave_the_offset_updates_without_a_division(
        rest_detection):
    """The smallest legal noises and uncertainty square to 0: no information, no 1 / 0."""
    tiny = 5e-324
    settings = FilterSettings(
        calibration_time=0.0, rest_detection=rest_detection, rest_min_time_s=0.0,
        rest_time_constant_s=tiny, rest_offset_noise_rad_s=0.0, tilt_noise_rad=tiny,
        gyro_noise_density_rad_s=tiny, offset_random_walk_rad_s=0.0,
        offset_sigma_max_rad_s=tiny, initial_tilt_sigma_rad=tiny)
    samples = [((0.0, 0.0, 0.0), (0.0, 0.0, 9.81), 0.5)] * 4
    f = DcmFilter(settings)
    estimates = [f.update(gyro, accel, dt) for gyro, accel, dt in samples]
    for estimate in estimates:
        check_estimate(estimate)
    for compiled in (False, True):
        batch = DcmFilter(settings).update_batch(*_arrays(samples), compiled=compiled)
        assert_batch_matches(batch, estimates)


def test_a_time_constant_of_a_few_1e_324_does_not_update_the_offset_every_tiny_dt():
    """The update interval has a floor: over 5e-324 s an update's noise variance is infinite."""
    tiny = 5e-324
    settings = FilterSettings(calibration_time=0.0, rest_detection=False,
                              rest_time_constant_s=tiny, accel_time_constant_s=1.0,
                              tilt_noise_rad=1.0, max_dt_s=1.0)
    samples = [((0.0, 0.0, 0.0), (0.0, 0.0, 9.81), dt) for dt in (0.0, tiny, tiny, 0.005)]
    f = DcmFilter(settings)
    for gyro, accel, dt in samples:
        check_estimate(f.update(gyro, accel, dt))
