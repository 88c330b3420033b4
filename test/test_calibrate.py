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

"""Calibration: simulated boards with known errors, held in poses, are recovered."""

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml

from imu_dcm_fusion import cli
from imu_dcm_fusion.calibration import calibrate, calibration_settings, rest_segments
from imu_dcm_fusion.core import (
    constants, filter_settings, metrics, motions, quaternion, recording, sensor_model, simulator)
from imu_dcm_fusion.offline import recording_csv, report

G = constants.STANDARD_GRAVITY_M_S2
MG = G / 1000.0
RATE_HZ = 200.0
FACES = motions.PoseMotion.from_up(motions.FACES)
FACES_AND_CORNERS = motions.PoseMotion.from_up(motions.FACES + motions.CORNERS)
ALL_CORNERS = motions.PoseMotion.from_up(
    motions.FACES + motions.CORNERS + tuple((-x, -y, -z) for x, y, z in motions.CORNERS))
TILTED = motions.PoseMotion.from_up(motions.TILTED, motions.TILTED_YAWS_RAD,
                                    hold_s=10.0, move_s=3.0)


def board(seed, **changes):
    """Return an uncalibrated board within the datasheet, with datasheet noise."""
    return simulator.datasheet_board(np.random.default_rng(seed), **changes)


def simulate(motion, errors, seed=0):
    return simulator.simulate(motion, RATE_HZ, motion.duration_s, errors, seed=seed)


def main(argv, capsys):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_six_faces_recover_bias_within_5_mg_and_scale_within_0_3_percent(seed):
    errors = board(seed)
    result = calibrate.calibrate([simulate(FACES, errors, seed)])
    assert len(result.poses) == 6
    assert result.accel.kind == calibration_settings.DIAGONAL
    assert any('gravity gives bias and scale only' in text for text in result.warnings)
    assert any('cross-axis terms are fitted to the turns' in text for text in result.warnings)
    bias_error = result.model.accel_bias_m_s2 - errors.accel_bias_m_s2
    assert np.max(np.abs(bias_error)) < 5 * MG
    scale_error = np.diag(result.model.accel_matrix) / np.diag(errors.accel_matrix) - 1.0
    assert np.max(np.abs(scale_error)) < 0.003
    # A bias this exact also shows as a small reported uncertainty.
    assert np.all(result.accel.bias_std_m_s2 < 1 * MG)


@pytest.mark.parametrize('seed, symmetric', [(4, True), (5, False), (6, False)])
def test_faces_and_corners_recover_cross_axis_alignment_and_gyro(seed, symmetric):
    """A general K too: its symmetric part from gravity, its rotation from the turns."""
    errors = board(seed, gyro_bias_bound_rad_s=math.radians(10.0), symmetric=symmetric)
    result = calibrate.calibrate([simulate(FACES_AND_CORNERS, errors, seed)])
    assert result.accel.kind == calibration_settings.FULL
    rotation = np.asarray(errors.accel_matrix) - np.asarray(errors.accel_matrix).T
    assert (np.max(np.abs(rotation)) > 0.005) != symmetric
    assert np.max(np.abs(result.model.accel_bias_m_s2 - errors.accel_bias_m_s2)) < 2 * MG
    assert np.max(np.abs(result.model.accel_matrix - errors.accel_matrix)) < 0.001
    assert np.max(np.abs(result.model.gyro_offset_rad_s - errors.gyro_bias_rad_s)) < \
        math.radians(0.01)
    assert np.max(np.abs(result.model.gyro_scale - errors.gyro_scale)) < 0.002
    residuals = np.array([pose.residual_m_s2 for pose in result.poses])
    raw = np.array([pose.raw_error_m_s2 for pose in result.poses])
    assert np.max(np.abs(residuals)) < 0.5 * MG < np.max(np.abs(raw))


@pytest.mark.parametrize('poses', [FACES, FACES_AND_CORNERS], ids=['faces', 'and corners'])
def test_general_board_scores_within_0_1_deg_of_an_ideal_board(poses):
    """Every cross-axis entry drawn on its own; the trial's truth is the simulated one."""
    errors = board(17, symmetric=False)
    model = calibrate.calibrate([simulate(poses, errors, 17)]).model
    assert np.max(np.abs(model.accel_matrix - errors.accel_matrix)) < 0.001
    trial = simulate(TILTED, errors, 117)
    ideal = simulate(TILTED, simulator.SensorErrors(gyro_bias_rad_s=errors.gyro_bias_rad_s), 117)

    def inclination(rec):
        return metrics.score(report.estimate(rec, filter_settings.FilterSettings()), rec)[
            'inclination_rmse_deg']
    assert inclination(trial) > 1.0
    assert inclination(sensor_model.apply(trial, model)) <= inclination(ideal) + 0.1


def test_rests_lie_where_the_truth_is_still():
    rec = simulate(FACES_AND_CORNERS, board(6))
    rests, dropped = rest_segments.find_rest(rec)
    assert len(rests) == len(FACES_AND_CORNERS.poses_wxyz) and not dropped
    for rest in rests:
        assert not np.any(rec.moving[rest.start:rest.stop])
        # At least half of each 4 s hold is used.
        assert rest.samples > 2.0 * RATE_HZ


class CreepingPose:
    """A pose motion whose pose ``index`` turns slowly while it should be held."""

    def __init__(self, base, index, rate_rad_s):
        self.base, self.rate_rad_s = base, rate_rad_s
        self.start_s = index * (base.hold_s + base.move_s)
        self.hold_s = base.hold_s

    def orientation(self, t_s):
        angle = self.rate_rad_s * np.clip(np.asarray(t_s) - self.start_s, 0.0, self.hold_s)
        return quaternion.multiply(self.base.orientation(t_s),
                                   quaternion.axis_quaternion(0, angle))

    def linear_acceleration(self, t_s):
        return self.base.linear_acceleration(t_s)

    def moving(self, t_s):
        return self.base.moving(t_s)


def test_a_rest_that_creeps_is_left_out():
    """A slow turn (1 deg/s) looks steady to the gyro and accelerometer but its gravity moves."""
    errors = board(7)
    motion = CreepingPose(ALL_CORNERS, 8, math.radians(1.0))
    rec = simulator.simulate(motion, RATE_HZ, ALL_CORNERS.duration_s, errors)
    result = calibrate.calibrate([rec])
    assert any('not still, left out' in text for text in result.warnings)
    assert len(result.poses) == len(ALL_CORNERS.poses_wxyz) - 1
    assert np.max(np.abs(result.model.accel_bias_m_s2 - errors.accel_bias_m_s2)) < 2 * MG


class PushedPose:
    """A pose motion with a steady 30 mg push while pose ``index`` is held (a board not still)."""

    def __init__(self, base, index):
        self.base = base
        self.start_s = index * (base.hold_s + base.move_s)
        self.stop_s = self.start_s + base.hold_s

    def orientation(self, t_s):
        return self.base.orientation(t_s)

    def linear_acceleration(self, t_s):
        t = np.asarray(t_s)
        push = np.zeros((len(t), 3))
        push[(t >= self.start_s) & (t < self.stop_s), 2] = 30 * MG
        return push

    def moving(self, t_s):
        return self.base.moving(t_s)


def test_a_pushed_pose_is_weighted_down_and_named():
    errors = board(8)
    motion = PushedPose(ALL_CORNERS, 9)
    rec = simulator.simulate(motion, RATE_HZ, ALL_CORNERS.duration_s, errors)
    result = calibrate.calibrate([rec])
    assert result.poses[9].weight < 0.5
    assert any(text.startswith('pose 10 ') for text in result.warnings)
    assert np.max(np.abs(result.model.accel_bias_m_s2 - errors.accel_bias_m_s2)) < 5 * MG
    scale_error = np.diag(result.model.accel_matrix) / np.diag(errors.accel_matrix) - 1.0
    assert np.max(np.abs(scale_error)) < 0.003


def test_gyro_temperature_slope_from_rests_during_a_warm_up():
    slope = np.radians([0.03, -0.02, 0.01])
    errors = board(9, gyro_temperature_slope_rad_s_per_c=tuple(slope),
                   temperature=simulator.Warmup(20.0, 15.0, 40.0))
    rec = simulate(FACES_AND_CORNERS, errors)
    result = calibrate.calibrate([rec])
    assert result.gyro.temperature_span_c > 10.0
    assert np.max(np.abs(result.model.gyro_temperature_slope_rad_s_per_c - slope)) < \
        math.radians(0.001)
    truth = sensor_model.SensorModel(gyro_offset_rad_s=errors.gyro_bias_rad_s,
                                     gyro_temperature_slope_rad_s_per_c=tuple(slope))
    for temperature_c in (20.0, 27.0, 35.0):
        assert np.max(np.abs(result.model.gyro_offset(temperature_c)
                             - truth.gyro_offset(temperature_c))) < math.radians(0.01)


def test_narrow_temperature_span_gives_offset_only_with_a_warning():
    errors = board(10, temperature=simulator.Warmup(30.0, 1.0, 20.0))
    result = calibrate.calibrate([simulate(FACES_AND_CORNERS, errors)])
    assert not result.model.has_temperature_model
    assert any('without a temperature slope' in text for text in result.warnings)


@pytest.mark.parametrize('seed', [11, 12, 13])
def test_calibrated_trial_scores_within_0_1_deg_of_an_ideal_board(seed, tmp_path, capsys):
    """Simulate, calibrate and evaluate --params-file through the command line."""
    errors = board(seed)
    ideal = simulator.SensorErrors(gyro_bias_rad_s=errors.gyro_bias_rad_s)
    paths = {name: str(tmp_path / f'{name}.csv') for name in ('cal', 'trial', 'ideal')}
    recording_csv.write_csv(simulate(FACES_AND_CORNERS, errors, seed), paths['cal'])
    recording_csv.write_csv(simulate(TILTED, errors, seed + 100), paths['trial'])
    recording_csv.write_csv(simulate(TILTED, ideal, seed + 100), paths['ideal'])
    out = tmp_path / 'calib.yaml'
    code, text, _ = main(['calibrate', paths['cal'], '--out', str(out)], capsys)
    assert code == 0 and 'wrote' in text
    scores = {}
    for name, extra in (('raw', []), ('calibrated', ['--params-file', str(out)]),
                        ('ideal', [])):
        path = paths['ideal' if name == 'ideal' else 'trial']
        code, text, _ = main(['evaluate', path, '--json', *extra], capsys)
        assert code == 0
        scores[name] = json.loads(text)['mean_inclination_rmse_deg']
    assert scores['raw'] > 1.0
    assert scores['calibrated'] <= scores['ideal'] + 0.1


def test_params_file_is_a_ros_parameter_file(tmp_path, capsys):
    errors = board(14)
    path = str(tmp_path / 'cal.csv')
    recording_csv.write_csv(simulate(FACES_AND_CORNERS, errors), path)
    out = tmp_path / 'calib.yaml'
    assert main(['calibrate', path, '--out', str(out)], capsys)[0] == 0
    tree = yaml.safe_load(out.read_text())
    params = tree['/**']['ros__parameters']['calibration']
    flat = {f'calibration.{name}': value for name, value in params.items()}
    # No magnetometer in the recording: its parameters are left to another file.
    assert set(flat) == set(sensor_model.PARAMETERS) - set(calibrate.MAG_PARAMETERS)
    assert all(isinstance(v, float) for value in flat.values()
               for v in (value if isinstance(value, list) else [value]))
    model = sensor_model.from_params(flat)
    assert np.max(np.abs(model.accel_bias_m_s2 - errors.accel_bias_m_s2)) < 2 * MG


def test_params_file_settings_apply_and_options_win(tmp_path, capsys):
    rec = simulate(TILTED, simulator.SensorErrors())
    path = str(tmp_path / 'trial.csv')
    recording_csv.write_csv(rec, path)
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    estimator: gyro\n    kp: 2.0\n'
                      '    no_such_setting: 1\n')
    code, text, err = main(['evaluate', path, '--params-file', str(params)], capsys)
    assert code == 0 and ' gyro ' in text
    assert "unknown parameter 'no_such_setting'" in err
    code, text, _ = main(['evaluate', path, '--params-file', str(params), '--estimator', 'pi'],
                         capsys)
    assert code == 0 and ' pi ' in text and ' gyro ' not in text
    params.write_text('/**:\n  ros__parameters:\n    calibration:\n'
                      '      gyro_scale: [1.0, 5.0, 1.0]\n')
    code, _, err = main(['evaluate', path, '--params-file', str(params)], capsys)
    assert code == 2 and 'gyro_scale must be within' in err
    params.write_text('just: text\n')
    code, _, err = main(['evaluate', path, '--params-file', str(params)], capsys)
    assert code == 2 and 'no "ros__parameters" section' in err


def _rotating(rate_rad_s=math.radians(30.0)):
    """Return a motion always turning, about an axis off the vertical: never at rest."""
    @dataclasses.dataclass(frozen=True)
    class Tumble:
        def orientation(self, t_s):
            axis = np.array([1.0, 1.0, 0.5]) / 1.5
            return quaternion.from_rotation_vector(np.outer(rate_rad_s * np.asarray(t_s), axis))

        def linear_acceleration(self, t_s):
            return np.zeros((len(t_s), 3))

        def moving(self, t_s):
            return np.ones(len(t_s), dtype=bool)
    return Tumble()


@pytest.mark.parametrize('case, message', [
    ('three faces', 'found 3 distinct poses in 3 rests, need at least 6'),
    ('never still', 'no rest found'),
    ('saturated', 'samples at rest are saturated'),
    ('half scale', 'converged to no plausible MPU6050'),
])
def test_bad_input_is_exit_code_2_with_advice_and_no_file(case, message, tmp_path, capsys):
    errors = board(15)
    if case == 'three faces':
        rec = simulate(motions.PoseMotion.from_up(motions.FACES[:3]), errors)
    elif case == 'never still':
        rec = simulator.simulate(_rotating(), RATE_HZ, 60.0, errors)
    elif case == 'saturated':
        rec = simulate(FACES_AND_CORNERS, dataclasses.replace(errors,
                                                              accel_full_scale_m_s2=1.0 * G))
    else:
        rec = simulate(FACES_AND_CORNERS, errors)
        rec = dataclasses.replace(rec, accel_m_s2=rec.accel_m_s2 * 0.6)
    path = str(tmp_path / 'in.csv')
    recording_csv.write_csv(rec, path)
    out = tmp_path / 'calib.yaml'
    code, _, err = main(['calibrate', path, '--out', str(out)], capsys)
    assert code == 2
    assert message in err
    assert not out.exists() and not (tmp_path / 'calib.yaml.partial').exists()


def test_poses_on_one_side_only_are_refused():
    """Nine poses, all with z up: no bias of z can be told from its scale."""
    ups = [(math.sin(a) * math.cos(b), math.sin(a) * math.sin(b), math.cos(a))
           for a in (0.2, 0.5) for b in np.linspace(0, 2 * math.pi, 5)[:-1]] + [(0, 0, 1)]
    rec = simulate(motions.PoseMotion.from_up(ups), board(16))
    with pytest.raises(calibration_settings.CalibrationError, match='do not cover the axes'):
        calibrate.calibrate([rec])


def test_settings_are_validated():
    with pytest.raises(ValueError, match='min_poses must be an integer of at least 6'):
        calibration_settings.CalibrationSettings(min_poses=5)
    with pytest.raises(ValueError, match='gravity_m_s2 must be a positive number'):
        calibration_settings.CalibrationSettings(gravity_m_s2=-9.8)


def test_learnt_temperature_model_holds_yaw_through_a_warm_up_in_motion():
    """15 deg C of warm-up, never at rest, offset moving 0.03 deg/s per deg C."""
    slope = tuple(np.radians([0.03, 0.03, 0.03]))
    errors = board(18, gyro_temperature_slope_rad_s_per_c=slope,
                   temperature=simulator.Warmup(20.0, 15.0, 40.0))
    model = calibrate.calibrate([simulate(FACES_AND_CORNERS, errors)]).model
    assert model.has_temperature_model
    motion = motions.SwingMotion(amplitude_rad=math.radians(30.0), repetitions=20,
                                 period_s=3.0, rest_s=0.0, axes=(0, 1, 2))
    trial = simulator.simulate(motion, RATE_HZ, motion.duration_s, dataclasses.replace(
        errors, temperature=simulator.Warmup(25.0, 15.0, 40.0)), seed=3)
    assert np.ptp(trial.temperature_c) > 14.0 and np.all(trial.moving)
    no_slope = model.replace(gyro_temperature_slope_rad_s_per_c=(0.0, 0.0, 0.0))

    def yaw_drift_deg(m):
        q = report.estimate(sensor_model.apply(trial, m), filter_settings.FilterSettings())
        return math.degrees(np.mean(metrics.heading_error_rad(q[-200:], trial.truth_wxyz[-200:])))
    with_model, without = yaw_drift_deg(model), yaw_drift_deg(no_slope)
    assert without > 10.0
    assert with_model <= without / 10.0


def test_replay_and_report_apply_the_params_file(tmp_path, capsys):
    errors = board(19)
    rec = simulate(TILTED, errors, 19)
    model = sensor_model.SensorModel(accel_bias_m_s2=errors.accel_bias_m_s2,
                                     accel_matrix=errors.accel_matrix,
                                     gyro_scale=errors.gyro_scale)
    params = tmp_path / 'p.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {
        'calibration': {name[len('calibration.'):]: value
                        for name, value in sensor_model.to_params(model).items()}}}}))
    path, out = str(tmp_path / 'trial.csv'), str(tmp_path / 'out.csv')
    recording_csv.write_csv(rec, path)
    code, _, _ = main(['replay', path, out, '--params-file', str(params)], capsys)
    assert code == 0
    # replay writes qw..qz where a recording keeps its truth.
    replayed = recording_csv.read_csv(out).truth_wxyz
    expected = report.estimate(sensor_model.apply(recording_csv.read_csv(path), model),
                               filter_settings.FilterSettings())
    assert np.max(np.abs(replayed - expected)) < 1e-12
    scores = []
    for extra in ([], ['--params-file', str(params)]):
        code, text, _ = main(['report', path, '--json', *extra], capsys)
        assert code == 0
        scores.append(json.loads(text)['files'][0]['estimators']['pi']['rmse_deg'][
            'inclination'])
    assert scores[1] < 0.2 < 1.0 < scores[0]


def test_turns_that_lost_samples_are_left_out_of_the_gyro_scale_and_alignment():
    """A FIFO overflow, or a busy subscriber: 0.4 s of samples lost in the middle of two turns."""
    errors = board(6, gyro_bias_bound_rad_s=math.radians(10.0), symmetric=False)
    rec = simulate(FACES_AND_CORNERS, errors, seed=6)
    starts = np.flatnonzero(np.diff(rec.moving.astype(int)) == 1)
    stops = np.flatnonzero(np.diff(rec.moving.astype(int)) == -1)
    keep = np.ones(len(rec.time_s), dtype=bool)
    for start, stop in zip(starts[:2], stops[:2]):
        keep[(start + stop) // 2 - 40:(start + stop) // 2 + 40] = False
    damaged = recording.Recording(time_s=rec.time_s[keep], gyro_rad_s=rec.gyro_rad_s[keep],
                                  accel_m_s2=rec.accel_m_s2[keep], moving=rec.moving[keep])
    result = calibrate.calibrate([damaged])
    assert any('2 turns between rests lost samples' in text for text in result.warnings)
    assert np.max(np.abs(result.model.gyro_scale - errors.gyro_scale)) < 0.002
    assert np.max(np.abs(result.model.accel_matrix - errors.accel_matrix)) < 0.001
    # What the rule keeps out: the same turns integrated across their gaps.
    careless = calibrate.calibrate([damaged], calibration_settings.CalibrationSettings(
        max_turn_step_periods=1e9))
    assert np.max(np.abs(careless.model.gyro_scale - errors.gyro_scale)) > 0.002
