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

"""Sensor model: inverse of the simulator's error model, its parametrisation, its parameters."""

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from imu_dcm_fusion.core import constants, motions, sensor_model, simulator

G = constants.STANDARD_GRAVITY_M_S2


def test_symmetric_matrix_explains_every_gravity_reading_of_a_general_one():
    """K = P R (polar, scipy): the symmetric P alone gives |a| = g in every orientation."""
    rng = np.random.default_rng(3)
    matrix = np.eye(3) + rng.uniform(-0.03, 0.03, (3, 3))
    rotation, symmetric = scipy.linalg.polar(matrix, side='left')
    assert np.allclose(symmetric @ rotation, matrix)
    bias = rng.uniform(-0.5, 0.5, 3)
    model = sensor_model.SensorModel(accel_bias_m_s2=bias, accel_matrix=symmetric)
    directions = rng.normal(size=(200, 3))
    gravity = G * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    raw = gravity @ matrix.T + bias
    assert np.allclose(np.linalg.norm(model.accel(raw), axis=1), G, rtol=1e-12)
    # What is left is a rotation, the same for every sample.
    assert np.allclose(model.accel(raw), gravity @ rotation.T)


def test_model_inverts_the_simulated_board():
    """Noise-free simulated errors come off exactly, at any die temperature."""
    rng = np.random.default_rng(4)
    errors = simulator.datasheet_board(
        rng, gyro_noise_density_rad_s=0.0, accel_noise_density_m_s2=0.0,
        gyro_temperature_slope_rad_s_per_c=tuple(np.radians([0.03, -0.02, 0.01])),
        temperature=simulator.Warmup(20.0, 15.0, 30.0))
    motion = motions.SwingMotion(repetitions=1, rest_s=1.0)
    rec = simulator.simulate(motion, 100.0, motion.duration_s, errors)
    _, gyro, accel = simulator.ideal_imu(motion, rec.time_s, 0.01)
    model = sensor_model.SensorModel(
        accel_bias_m_s2=errors.accel_bias_m_s2, accel_matrix=errors.accel_matrix,
        gyro_offset_rad_s=errors.gyro_bias_rad_s,
        gyro_temperature_slope_rad_s_per_c=errors.gyro_temperature_slope_rad_s_per_c,
        gyro_reference_temperature_c=errors.gyro_reference_temperature_c,
        gyro_scale=errors.gyro_scale)
    calibrated = sensor_model.apply(rec, model)
    assert np.allclose(calibrated.accel_m_s2, accel, atol=1e-12)
    assert np.allclose(calibrated.gyro_rad_s, gyro, atol=1e-12)
    assert calibrated.temperature_c is rec.temperature_c
    # Without the temperature the offset at T_ref is used: off by slope * (T - T_ref).
    cold = sensor_model.apply(rec.__class__(rec.time_s, rec.gyro_rad_s, rec.accel_m_s2), model)
    expected = np.outer(rec.temperature_c - 25.0, errors.gyro_temperature_slope_rad_s_per_c)
    assert np.allclose((cold.gyro_rad_s - gyro) * errors.gyro_scale, expected, atol=1e-12)


def test_model_takes_the_simulated_hard_and_soft_iron_off():
    """A board drawn by the simulator: S^-1 (m_raw - o) is the field, NaN rows stay NaN."""
    rng = np.random.default_rng(9)
    board = simulator.datasheet_magnetometer(rng, 'hmc5883l')
    field = rng.normal(0.0, 30e-6, (500, 3))
    raw = simulator.magnetometer_readings(dataclasses.replace(board, noise_t=0.0), field, rng)
    model = sensor_model.SensorModel(mag_offset_t=board.hard_iron_t, mag_matrix=board.soft_iron)
    assert model.has_mag_model and not model.is_identity
    assert np.allclose(model.mag(raw), field, rtol=0, atol=1e-18)
    assert np.allclose(model.mag(raw[0]), field[0], rtol=0, atol=1e-18)
    raw[::3] = np.nan
    rec = simulator.simulate(motions.StaticMotion(), 100.0, 5.0)
    rec.mag_t = raw
    calibrated = sensor_model.apply(rec, model)
    assert np.all(np.isnan(calibrated.mag_t[::3]))
    keep = np.all(np.isfinite(raw), axis=1)
    assert np.allclose(calibrated.mag_t[keep], field[keep], rtol=0, atol=1e-18)
    # Without a field the recording stays without one.
    assert sensor_model.apply(simulator.simulate(motions.StaticMotion(), 100.0, 1.0),
                              model).mag_t is None


def test_identity_changes_nothing():
    raw = np.array([[0.1, -0.2, 9.7], [1.0, 2.0, 3.0]])
    assert sensor_model.IDENTITY.is_identity
    assert not sensor_model.IDENTITY.has_mag_model
    assert np.array_equal(sensor_model.IDENTITY.accel(raw), raw)
    assert np.array_equal(sensor_model.IDENTITY.gyro(raw, 40.0), raw)
    assert np.array_equal(sensor_model.IDENTITY.mag(raw * 1e-5), raw * 1e-5)
    assert not sensor_model.IDENTITY.replace(gyro_scale=(1.0, 1.0, 1.01)).is_identity
    assert not sensor_model.IDENTITY.replace(mag_offset_t=(1e-6, 0.0, 0.0)).is_identity


@pytest.mark.parametrize('changes, message', [
    ({'accel_bias_m_s2': (0.0, 0.0)}, 'accel_bias_m_s2 must be 3 finite numbers'),
    ({'accel_bias_m_s2': (0.0, math.nan, 0.0)}, 'accel_bias_m_s2 must be 3 finite'),
    ({'accel_bias_m_s2': 'abc'}, 'accel_bias_m_s2 must be 3 finite'),
    ({'accel_matrix': [2, 0, 0, 0, 1, 0, 0, 0, 1]}, 'within 0.3 of the identity'),
    ({'accel_matrix': [1, 0, 0, 0, 1, 0]}, 'accel_matrix must be 9 finite numbers'),
    ({'gyro_scale': (1.0, 0.1, 1.0)}, 'gyro_scale must be within 0.5 and 2'),
    ({'gyro_reference_temperature_c': True}, 'gyro_reference_temperature_c must be'),
    ({'gyro_reference_temperature_c': math.inf}, 'gyro_reference_temperature_c must be'),
    ({'mag_offset_t': (30.0, 0.0, 0.0)}, 'mag_offset_t must be in tesla'),
    ({'mag_offset_t': (0.0, math.nan, 0.0)}, 'mag_offset_t must be 3 finite'),
    ({'mag_matrix': [1, 0.1, 0, 0, 1, 0, 0, 0, 1]}, 'mag_matrix must be symmetric'),
    ({'mag_matrix': [1.6, 0, 0, 0, 1, 0, 0, 0, 1]}, 'eigenvalues within 0.5 of 1'),
    ({'mag_matrix': [1, 0.6, 0, 0.6, 1, 0, 0, 0, 1]}, 'eigenvalues within 0.5 of 1'),
])
def test_bad_values_are_refused_by_name(changes, message):
    with pytest.raises(ValueError, match=message):
        sensor_model.SensorModel(**changes)


def test_parameters_round_trip_and_name_the_bad_one():
    model = sensor_model.SensorModel(
        accel_bias_m_s2=(0.1, -0.2, 0.3), accel_matrix=np.eye(3) + 0.01 * (1 - np.eye(3)),
        gyro_offset_rad_s=(0.01, 0.02, -0.03), gyro_temperature_slope_rad_s_per_c=(1e-4, 0, 0),
        gyro_reference_temperature_c=31.5, gyro_scale=(1.01, 0.99, 1.0),
        mag_offset_t=(12e-6, -3e-6, 40e-6), mag_matrix=np.eye(3) + 0.02 * (1 - np.eye(3)))
    params = sensor_model.to_params(model)
    assert set(params) == set(sensor_model.PARAMETERS)
    back = sensor_model.from_params({**params, 'kp': 3.0})
    for name in params:
        assert np.array_equal(np.ravel(getattr(back, name[len('calibration.'):])),
                              np.ravel(getattr(model, name[len('calibration.'):])))
    partial = sensor_model.from_params({'calibration.gyro_scale': [1.0, 1.0, 1.02]}, base=model)
    assert np.array_equal(partial.accel_bias_m_s2, model.accel_bias_m_s2)
    with pytest.raises(ValueError, match='calibration parameters: gyro_offset_rad_s'):
        sensor_model.from_params({'calibration.gyro_offset_rad_s': [0.0, 'x', 0.0]})
    with pytest.raises(ValueError, match='calibration parameters: mag_matrix'):
        sensor_model.from_params({'calibration.mag_matrix': [1.0, 0.0, 0.0]})


def test_model_arrays_are_read_only():
    model = sensor_model.SensorModel(accel_bias_m_s2=(0.1, 0.2, 0.3))
    with pytest.raises(ValueError):
        model.accel_bias_m_s2[0] = 5.0
