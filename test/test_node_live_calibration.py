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

"""``calibrate --live`` end to end against the installed node on an emulated, erroneous board."""

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

import node_harness as harness
from imu_dcm_fusion import cli
from imu_dcm_fusion.calibration import calibration_settings
from imu_dcm_fusion.core import motions, sensor_model, simulator
from imu_dcm_fusion.offline import recording_csv
from test_calibrate_magnetometer import assert_heads_as_the_iron_free_board

pytest.importorskip('rclpy')

BOARD_SEED = 6   # -49, 48, 52 mg: one of the larger datasheet boards
NODE_GYRO_OFFSET_DEG_S = (2.5, -1.8, 1.2)   # the node's default sim.gyro_offset_deg_s
MAG_BOARD_SEED = 34


def live(install, domain_id, tmp_path, *args, timeout_s):
    """Run ``calibrate --live`` as a separate process on the test's domain."""
    env = harness.node_environment(install, domain_id, tmp_path / 'cal_home')
    return subprocess.run(
        [sys.executable, '-m', 'imu_dcm_fusion', 'calibrate', '--live', *args],
        env=env, capture_output=True, text=True, timeout=timeout_s)


def test_live_flow_calibrates_the_emulated_board(start_node, install, domain_id, tmp_path,
                                                 capsys):
    truth = simulator.datasheet_board(np.random.default_rng(BOARD_SEED))
    node = start_node('source:=sim', 'sim.motion:=poses', f'sim.board_seed:={BOARD_SEED}')
    out = tmp_path / 'calib.yaml'
    done = live(install, domain_id, tmp_path, '--poses', '10', '--timeout', '300',
                '--out', str(out), timeout_s=400)
    assert done.returncode == 0, done.stderr + node.log()
    # No human: the prompts, bars and restarts are all the flow's own.
    assert done.stderr.count(' of 10 taken (') == 10
    assert 'turn the board' in done.stderr and '100 %' in done.stderr
    assert 'wrote' in done.stdout
    params = yaml.safe_load(out.read_text())['/**']['ros__parameters']['calibration']
    error_mg = ((np.array(params['accel_bias_m_s2']) - truth.accel_bias_m_s2)
                / calibration_settings.MG_M_S2)
    assert np.all(np.abs(error_mg) < 5.0), error_mg

    # A held tilted trial of the same board, scored raw, calibrated and on an ideal board.
    gyro_bias = tuple(np.radians(NODE_GYRO_OFFSET_DEG_S))
    board = simulator.SensorErrors(accel_bias_m_s2=truth.accel_bias_m_s2,
                                   accel_matrix=truth.accel_matrix, gyro_bias_rad_s=gyro_bias)
    ideal = simulator.SensorErrors(gyro_bias_rad_s=gyro_bias)
    motion = motions.PoseMotion.from_up(motions.TILTED, motions.TILTED_YAWS_RAD,
                                        hold_s=10.0, move_s=3.0)
    paths = {}
    for name, errors in (('trial', board), ('ideal', ideal)):
        paths[name] = str(tmp_path / f'{name}.csv')
        recording_csv.write_csv(simulator.simulate(motion, 200.0, motion.duration_s, errors,
                                                   seed=5), paths[name])
    scores = {}
    for name, path, extra in (('raw', paths['trial'], []),
                              ('calibrated', paths['trial'], ['--params-file', str(out)]),
                              ('ideal', paths['ideal'], [])):
        assert cli.main(['evaluate', path, '--json', *extra]) == 0
        scores[name] = json.loads(capsys.readouterr().out)['mean_inclination_rmse_deg']
    with capsys.disabled():
        print(f'\nlive calibration: bias error mg {np.round(error_mg, 2).tolist()}, '
              f'inclination RMSE deg {scores}')
    assert scores['raw'] > 1.0
    assert scores['calibrated'] <= scores['ideal'] + 0.1


def test_live_field_step_calibrates_the_emulated_magnetometer(start_node, install, domain_id,
                                                              tmp_path, capsys):
    """An emulated MPU-9250 whose AK8963 sits among hard and soft iron drawn in the envelope.

    Tumbled by the emulator, read through the driver, published raw on
    ``imu/mag_raw`` and fitted by ``calibrate --live --mag-only``: that
    board then heads within 1 deg RMSE of an iron-free one.
    """
    board = simulator.datasheet_magnetometer(np.random.default_rng(MAG_BOARD_SEED), 'ak8963')
    hard_iron_ut = [round(float(v) * 1e6, 3) for v in board.hard_iron_t]
    soft_iron = [round(float(v), 6) for row in board.soft_iron for v in row]
    node = start_node('source:=sim', 'sim.chip:=mpu9250', 'sim.motion:=tumble',
                      f'sim.mag_hard_iron_ut:={hard_iron_ut}', f'sim.mag_soft_iron:={soft_iron}')
    out = tmp_path / 'mag.yaml'
    done = live(install, domain_id, tmp_path, '--mag-only', '--timeout', '300',
                '--out', str(out), timeout_s=400)
    assert done.returncode == 0, done.stderr + node.log()
    assert 'sphere of directions visited' in done.stderr
    params = yaml.safe_load(out.read_text())['/**']['ros__parameters']['calibration']
    model = sensor_model.from_params({f'calibration.{k}': v for k, v in params.items()})
    assert np.linalg.norm(model.mag_offset_t - np.array(hard_iron_ut) * 1e-6) < 1e-6
    assert_heads_as_the_iron_free_board(board, model, 7, f'emulated AK8963 {MAG_BOARD_SEED}',
                                        capsys)


def test_no_messages_is_exit_2_and_no_file(install, domain_id, tmp_path):
    out = tmp_path / 'calib.yaml'
    done = live(install, domain_id, tmp_path, '--timeout', '3', '--out', str(out),
                timeout_s=60)
    assert done.returncode == 2
    assert 'no message on imu/data_raw' in done.stderr
    assert not out.exists()
