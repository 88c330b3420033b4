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

"""Magnetometer calibration: hard and soft iron against simulated boards and BROAD's field."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.calibration import magnetometer
from imu_dcm_fusion.core import motions, quaternion, simulator
from imu_dcm_fusion.offline import recording_csv

# A mid-latitude field, ENU, tesla: 50 uT, 65 deg below the horizontal.
DIP_RAD = math.radians(65.0)
FIELD_WORLD_T = 50e-6 * np.array([0.0, math.cos(DIP_RAD), -math.sin(DIP_RAD)])
RATES_HZ = {'ak8963': 100.0, 'hmc5883l': 75.0, 'qmc5883l': 100.0}


def session(board, rate_hz, tilt_deg=180.0, duration_s=60.0, seed=0):
    """Turn the board for ``duration_s``: yaw at 30 deg/s, roll and pitch up to ``tilt_deg``."""
    t = np.arange(int(rate_hz * duration_s)) / rate_hz
    motion = motions.WanderMotion(tilt_amplitude_rad=math.radians(tilt_deg),
                                  yaw_rate_rad_s=math.radians(30.0))
    q = motion.orientation(t)
    field = quaternion.rotate(quaternion.conjugate(q), FIELD_WORLD_T)
    return simulator.magnetometer_readings(board, field, np.random.default_rng(seed)), q


def normalised(board):
    """Return the board's hard iron and its soft iron scaled to det 1, as the fit gives them."""
    matrix = np.asarray(board.soft_iron)
    return np.asarray(board.hard_iron_t), matrix / np.linalg.det(matrix) ** (1.0 / 3.0)


def worst_heading_error_deg(fit, board):
    """Largest heading error the calibration leaves over 2000 random orientations (scipy)."""
    rotations = Rotation.random(2000, random_state=5)
    true_body = rotations.inv().apply(FIELD_WORLD_T)
    calibrated_world = rotations.apply(fit.correct(simulator.magnetometer_readings(
        dataclasses.replace(board, noise_t=0.0), true_body, np.random.default_rng())))
    heading = np.arctan2(calibrated_world[:, 0], calibrated_world[:, 1])
    return math.degrees(np.max(np.abs(heading)))


@pytest.mark.parametrize('part', sorted(RATES_HZ))
def test_fit_recovers_the_hard_and_soft_iron_of_boards(part):
    """Boards drawn within the envelope, a minute of turning with the part's noise."""
    for seed in range(3):
        board = simulator.datasheet_magnetometer(np.random.default_rng(seed), part)
        field, _ = session(board, RATES_HZ[part], seed=seed)
        fit = magnetometer.calibrate(field)
        offset, matrix = normalised(board)
        assert np.linalg.norm(fit.offset_t - offset) < 0.1e-6
        assert np.max(np.abs(fit.matrix - matrix)) < 0.003
        scale = np.linalg.det(np.asarray(board.soft_iron)) ** (1 / 3)
        assert fit.field_t == pytest.approx(np.linalg.norm(FIELD_WORLD_T) * scale, rel=0.002)
        assert worst_heading_error_deg(fit, board) < 0.3
        assert fit.coverage.visited > 0.9 and fit.coverage.spread > 0.5
        assert fit.residual < 0.02 < fit.raw_norm_spread


def test_noise_free_samples_give_the_ellipsoid_exactly():
    """The algebraic fit alone is exact where every sample lies on the ellipsoid."""
    board = simulator.datasheet_magnetometer(np.random.default_rng(11))
    board = dataclasses.replace(board, noise_t=0.0)
    field, _ = session(board, 20.0)
    ellipsoid = magnetometer.algebraic_fit(field)
    offset, matrix = normalised(board)
    assert np.allclose(ellipsoid.offset_t, offset, atol=1e-12)
    assert np.allclose(ellipsoid.matrix, matrix, atol=1e-9)


def test_robust_refinement_weights_down_spikes():
    """3 % of the samples 20 uT off (a motor starting): the fit holds, the algebraic one not."""
    rng = np.random.default_rng(4)
    board = simulator.datasheet_magnetometer(rng, 'qmc5883l')
    field, _ = session(board, 100.0, seed=4)
    spikes = rng.random(len(field)) < 0.03
    field[spikes] += rng.normal(0.0, 20e-6, (int(spikes.sum()), 3))
    offset, matrix = normalised(board)
    fit = magnetometer.calibrate(field)
    assert np.linalg.norm(fit.offset_t - offset) < 0.1e-6
    assert np.max(np.abs(fit.matrix - matrix)) < 0.002
    assert np.max(np.abs(magnetometer.algebraic_fit(field).matrix - matrix)) > 0.005
    assert worst_heading_error_deg(fit, board) < 0.5


def test_a_turn_about_one_axis_is_refused_naming_it():
    """Flat on a table and turned about z: the field traces a cone, nothing shows along z."""
    board = simulator.datasheet_magnetometer(np.random.default_rng(2))
    field, _ = session(board, 100.0, tilt_deg=0.0)
    with pytest.raises(magnetometer.MagCalibrationError, match="board's z axis"):
        magnetometer.calibrate(field)


@pytest.mark.parametrize('tilt_deg', [10.0, 30.0])
def test_tilts_to_one_side_only_are_refused(tilt_deg):
    """Turned about z and tilted a little: too little of the sphere for the offset along z."""
    board = simulator.datasheet_magnetometer(np.random.default_rng(3))
    field, _ = session(board, 100.0, tilt_deg=tilt_deg)
    with pytest.raises(magnetometer.MagCalibrationError, match='cover too little'):
        magnetometer.calibrate(field)


def test_a_field_disturbed_for_part_of_the_session_is_refused():
    """A magnet 10 uT strong beside the board for a third of the session."""
    rng = np.random.default_rng(8)
    board = simulator.datasheet_magnetometer(rng)
    field, _ = session(board, 100.0, seed=8)
    third = len(field) // 3
    field[third:2 * third] += np.array([8e-6, -6e-6, 0.0])
    with pytest.raises(magnetometer.MagCalibrationError, match='disturbed|not the same all'):
        magnetometer.calibrate(field)


def test_too_few_samples_are_refused():
    board = simulator.datasheet_magnetometer(np.random.default_rng(1))
    field, _ = session(board, 0.5, duration_s=60.0)
    with pytest.raises(magnetometer.MagCalibrationError, match='at least'):
        magnetometer.calibrate(field)


def test_nan_rows_are_no_samples():
    """A slower magnetometer leaves rows of NaN between its samples: the same fit without them."""
    board = simulator.datasheet_magnetometer(np.random.default_rng(6))
    field, _ = session(board, 50.0, seed=6)
    gaps = np.full((2 * len(field), 3), np.nan)
    gaps[::2] = field
    assert np.allclose(magnetometer.calibrate(gaps).offset_t,
                       magnetometer.calibrate(field).offset_t, atol=1e-15)


def test_coverage_of_known_sets_of_directions():
    """Even over the sphere 1, a hemisphere 1/4, a circle 0; a cone's least axis is its axis."""
    centres = magnetometer.cell_centres(4000)
    sphere = magnetometer.coverage(centres)
    assert sphere.spread == pytest.approx(1.0, abs=0.01) and sphere.visited == 1.0
    half = magnetometer.coverage(centres[centres[:, 1] > 0])
    assert half.spread == pytest.approx(0.25, abs=0.01)
    assert 0.4 < half.visited < 0.75  # cells on the equator count as visited
    assert half.axis_name() == 'y'
    angle = np.linspace(0, 2 * math.pi, 500)
    cone = np.column_stack([0.4 * np.cos(angle), 0.4 * np.sin(angle), np.full(500, -0.9)])
    circle = magnetometer.coverage(cone)
    assert circle.spread < 1e-9 and circle.axis_name() == 'z'


def test_settings_are_validated():
    with pytest.raises(ValueError, match='min_spread'):
        magnetometer.MagCalibrationSettings(min_spread=1.5)
    with pytest.raises(ValueError, match='max_matrix_deviation'):
        magnetometer.MagCalibrationSettings(max_matrix_deviation=1.0)
    with pytest.raises(ValueError, match='min_samples'):
        magnetometer.MagCalibrationSettings(min_samples=3)


# -- BROAD: a real magnetometer, already calibrated by its maker, in a lab's field --------------

def broad_trial(broad_files, number):
    (path,) = [p for p in broad_files if p.name.startswith(f'{number:02d}_')]
    return recording_csv.read_csv(path)


def field_in_truth_frame(rec, field):
    ok = np.all(np.isfinite(rec.truth_wxyz), axis=1)
    return quaternion.rotate(rec.truth_wxyz[ok], field[ok])


def dip_std_deg(world):
    return float(np.std(np.degrees(np.arctan2(-world[:, 2], np.hypot(world[:, 0], world[:, 1])))))


@pytest.mark.parametrize('number', [24, 26])
def test_broad_fit_steadies_the_field_norm_and_dip(broad_files, number):
    """Trials turned through all directions: small hard iron, a near-identity soft iron.

    The fitted field's norm varies less than the raw one's, and its dip
    angle in the truth's frame (an independent reference) steadies.
    """
    rec = broad_trial(broad_files, number)
    fit = magnetometer.calibrate(rec.mag_t)
    assert np.max(np.abs(fit.offset_t)) < 5e-6
    assert np.max(np.abs(np.linalg.eigvalsh(fit.matrix) - 1.0)) < 0.05
    assert 40e-6 < fit.field_t < 50e-6
    assert fit.residual < 0.8 * fit.raw_norm_spread
    raw, calibrated = rec.mag_t, fit.correct(rec.mag_t)
    assert dip_std_deg(field_in_truth_frame(rec, calibrated)) < \
        0.95 * dip_std_deg(field_in_truth_frame(rec, raw))


def test_broad_slow_rotation_is_refused_for_coverage(broad_files):
    """Trial 1 turns slowly about few axes: its directions spread too little."""
    rec = broad_trial(broad_files, 1)
    with pytest.raises(magnetometer.MagCalibrationError, match='cover too little'):
        magnetometer.calibrate(rec.mag_t)
