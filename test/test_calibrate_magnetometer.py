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

"""``calibrate`` on recordings with mx, my, mz, the parameter file, and the live field guide."""

import contextlib
import dataclasses
import io
import json
import math
import threading

import node_harness
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from imu_dcm_fusion import cli
from imu_dcm_fusion.calibration import calibrate, field_guide, magnetometer
from imu_dcm_fusion.core import fusion, motions, quaternion, sensor_model, simulator
from imu_dcm_fusion.offline import command_options, recording_csv
from imu_dcm_fusion.ros import live_calibration

FIELD_WORLD_T = 48e-6 * np.array([0.0, math.cos(math.radians(62.0)),
                                  -math.sin(math.radians(62.0))])
TUMBLE = motions.WanderMotion(tilt_amplitude_rad=math.pi, yaw_rate_rad_s=math.radians(30.0))
FLAT_TURN = motions.WanderMotion(tilt_amplitude_rad=0.0, yaw_rate_rad_s=math.radians(30.0))
POSES = motions.PoseMotion.from_up(motions.FACES + motions.CORNERS)


def with_field(rec, mag_board, seed=0, every=1):
    """Give a simulated recording the field its truth turns, read by ``mag_board``.

    ``every``: one field sample per that many IMU samples, the rows between empty.
    """
    body = quaternion.rotate(quaternion.conjugate(rec.truth_wxyz), FIELD_WORLD_T)
    rec.mag_t = simulator.magnetometer_readings(mag_board, body, np.random.default_rng(seed))
    gaps = np.ones(len(rec), dtype=bool)
    gaps[::every] = False
    rec.mag_t[gaps] = np.nan
    return rec


def main(argv, capsys):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def written(path):
    tree = yaml.safe_load(path.read_text())
    return {f'calibration.{name}': value
            for name, value in tree['/**']['ros__parameters']['calibration'].items()}


def normalised_matrix(mag_board):
    matrix = np.asarray(mag_board.soft_iron)
    return matrix / np.linalg.det(matrix) ** (1.0 / 3.0)


def test_poses_with_a_field_give_both_calibrations_in_one_file(tmp_path, capsys):
    """The six faces and four corners with their turns cover the field's directions too."""
    errors = simulator.datasheet_board(np.random.default_rng(21))
    mag_board = simulator.datasheet_magnetometer(np.random.default_rng(21), 'ak8963')
    rec = with_field(simulator.simulate(POSES, 200.0, POSES.duration_s, errors, seed=21),
                     mag_board, every=2)
    path = tmp_path / 'session.csv.gz'
    recording_csv.write_csv(rec, path)
    out = tmp_path / 'calib.yaml'
    code, text, err = main(['calibrate', str(path), '--out', str(out), '--json'], capsys)
    assert code == 0, err
    params = written(out)
    assert set(params) == set(sensor_model.PARAMETERS)
    model = sensor_model.from_params(params)
    assert np.max(np.abs(model.accel_bias_m_s2 - errors.accel_bias_m_s2)) < 0.03
    assert np.linalg.norm(model.mag_offset_t - mag_board.hard_iron_t) < 0.3e-6
    assert np.max(np.abs(model.mag_matrix - normalised_matrix(mag_board))) < 0.005
    payload = json.loads(text)
    assert payload['params'] == params
    assert payload['magnetometer']['coverage_visited'] > 0.5
    assert '# magnetometer: ' in out.read_text()


def test_mag_only_needs_no_rests_and_keeps_the_given_file(tmp_path, capsys):
    """A tumble without a rest: the magnetometer alone, merged into an earlier file or not."""
    mag_board = simulator.datasheet_magnetometer(np.random.default_rng(22), 'qmc5883l')
    rec = with_field(simulator.simulate(TUMBLE, 100.0, 60.0, seed=22), mag_board, seed=22)
    path = tmp_path / 'tumble.csv'
    recording_csv.write_csv(rec, path)
    code, _, err = main(['calibrate', str(path), '--out', str(tmp_path / 'x.yaml')], capsys)
    assert code == 2 and 'no rest found' in err
    alone = tmp_path / 'mag.yaml'
    code, text, err = main(['calibrate', str(path), '--mag-only', '--out', str(alone)], capsys)
    assert code == 0, err
    assert set(written(alone)) == set(calibrate.MAG_PARAMETERS)
    assert 'hard iron uT' in text
    earlier = sensor_model.SensorModel(accel_bias_m_s2=(0.1, -0.2, 0.3),
                                       mag_offset_t=(1e-5, 0.0, 0.0))
    accel_file = tmp_path / 'accel.yaml'
    nested = {name.split('.', 1)[1]: value
              for name, value in sensor_model.to_params(earlier).items()}
    accel_file.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'calibration': nested}}}))
    merged = tmp_path / 'merged.yaml'
    code, _, err = main(['calibrate', str(path), '--mag-only', '--params-file', str(accel_file),
                         '--out', str(merged)], capsys)
    assert code == 0, err
    # Fitted to the raw samples, not to samples the older offset was taken off.
    model = command_options.params_from_file(cli.build_parser().parse_args(
        ['evaluate', str(path), '--params-file', str(merged)]))[1]
    assert np.array_equal(model.accel_bias_m_s2, earlier.accel_bias_m_s2)
    assert np.linalg.norm(model.mag_offset_t - mag_board.hard_iron_t) < 0.2e-6
    # The offline tools calibrate the field with it.
    calibrated = command_options.read_inputs(cli.build_parser().parse_args(
        ['evaluate', str(path), '--params-file', str(merged)]), [str(path)])[0]
    body = quaternion.rotate(quaternion.conjugate(rec.truth_wxyz), FIELD_WORLD_T)
    scale = np.linalg.det(np.asarray(mag_board.soft_iron)) ** (1.0 / 3.0)
    assert np.max(np.abs(calibrated.mag_t - scale * body)) < 2e-6  # the noise, 0.2 uT rms


def test_a_flat_turn_is_refused_and_writes_nothing(tmp_path, capsys):
    mag_board = simulator.datasheet_magnetometer(np.random.default_rng(23))
    rec = with_field(simulator.simulate(FLAT_TURN, 100.0, 60.0, seed=23), mag_board)
    path = tmp_path / 'flat.csv'
    recording_csv.write_csv(rec, path)
    out = tmp_path / 'calib.yaml'
    code, _, err = main(['calibrate', str(path), '--mag-only', '--out', str(out)], capsys)
    assert code == 2 and "board's z axis" in err and 'turn the board' in err
    assert not out.exists()


def test_poses_whose_field_cannot_be_fitted_still_give_the_accelerometer(tmp_path, capsys):
    """The field is refused with a warning; the file keeps the magnetometer's parameters out."""
    errors = simulator.datasheet_board(np.random.default_rng(24))
    rec = simulator.simulate(POSES, 200.0, POSES.duration_s, errors, seed=24)
    rec.mag_t = np.tile([20e-6, 5e-6, -40e-6], (len(rec), 1))  # a field that never turns
    path = tmp_path / 'session.csv'
    recording_csv.write_csv(rec, path)
    out = tmp_path / 'calib.yaml'
    code, _, err = main(['calibrate', str(path), '--out', str(out)], capsys)
    assert code == 0
    assert 'warning: magnetometer not calibrated' in err
    assert set(written(out)) == set(sensor_model.PARAMETERS) - set(calibrate.MAG_PARAMETERS)


def test_field_guide_leads_a_tumble_to_the_offline_fit():
    """Shown coverage grows to the end; the fit is the offline one on the same samples."""
    mag_board = simulator.datasheet_magnetometer(np.random.default_rng(25), 'hmc5883l')
    rec = with_field(simulator.simulate(TUMBLE, 75.0, 90.0, seed=25), mag_board, seed=25)
    guide = field_guide.FieldGuide()
    events = []
    for sample in rec.mag_t:
        events += guide.add(sample)
        if guide.done:
            break
    assert guide.done and events[0].kind == 'next' and events[-1].kind == 'done'
    shown = [e.fraction for e in events if e.kind == 'progress']
    assert shown == sorted(shown) and shown[-1] == 1.0
    assert len(guide.fields()) < len(rec.mag_t)  # done before the recording ended
    fit = guide.calibrate()
    offline = magnetometer.calibrate(guide.fields())
    assert np.array_equal(fit.offset_t, offline.offset_t)
    assert np.linalg.norm(fit.offset_t - mag_board.hard_iron_t) < 0.5e-6
    # The prompter shows it as lines where stderr is no terminal.
    stream = io.StringIO()
    prompter = live_calibration.Prompter(stream)
    for event in events:
        prompter(event)
    assert 'sphere of directions visited' in stream.getvalue()


def test_field_guide_is_not_done_by_a_flat_turn_and_names_the_axis():
    mag_board = simulator.datasheet_magnetometer(np.random.default_rng(26))
    rec = with_field(simulator.simulate(FLAT_TURN, 100.0, 60.0, seed=26), mag_board, seed=26)
    guide = field_guide.FieldGuide()
    events = [event for sample in rec.mag_t for event in guide.add(sample)]
    assert not guide.done and guide.visited < 0.5
    assert 'point z up and down more' in [e for e in events if e.kind == 'progress'][-1].text


def test_uncalibrate_inverts_the_model():
    """What a node publishes after its calibration, made raw again for a new fit."""
    rng = np.random.default_rng(27)
    mag_board = simulator.datasheet_magnetometer(rng)
    model = sensor_model.SensorModel(mag_offset_t=mag_board.hard_iron_t,
                                     mag_matrix=mag_board.soft_iron)
    raw = rng.normal(0.0, 40e-6, (50, 3))
    assert np.allclose(field_guide.uncalibrate(model, model.mag(raw)), raw, rtol=0, atol=1e-18)


@contextlib.contextmanager
def publishing(fields_t, topic):
    """Publish ``fields_t`` rows on ``topic`` over and over from a node in this process.

    It stands for a node streaming its magnetometer while ``calibrate --live``
    listens.
    """
    rclpy = pytest.importorskip('rclpy')
    from sensor_msgs.msg import MagneticField
    stop = threading.Event()

    def publish():
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node('fake_magnetometer', context=context)
        publisher = node.create_publisher(MagneticField, topic, 100)
        k = 0
        while not stop.is_set():
            msg = MagneticField()
            msg.magnetic_field.x, msg.magnetic_field.y, msg.magnetic_field.z = (
                float(v) for v in fields_t[k % len(fields_t)])
            publisher.publish(msg)
            k += 1
            stop.wait(0.005)
        node.destroy_node()
        rclpy.shutdown(context=context)

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=30.0)


def on_test_domain(monkeypatch):
    """Talk on this test run's own ROS domain, on this machine only."""
    monkeypatch.setenv('ROS_DOMAIN_ID', str(node_harness.session_domain_id()))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def test_live_field_step_over_ros_undoes_the_running_calibration(monkeypatch):
    """A node publishing imu/mag after an older calibration: the new fit is of the raw board.

    A publisher in this process stands for the node; ``run_field`` subscribes
    as ``calibrate --live --mag-only --params-file`` does.
    """
    on_test_domain(monkeypatch)
    mag_board = simulator.datasheet_magnetometer(np.random.default_rng(28), 'ak8963')
    rec = with_field(simulator.simulate(TUMBLE, 100.0, 90.0, seed=28), mag_board, seed=28)
    older = sensor_model.SensorModel(mag_offset_t=(5e-6, -8e-6, 2e-6),
                                     mag_matrix=np.eye(3) + 0.01 * (1 - np.eye(3)))
    events = []
    with publishing(older.mag(rec.mag_t), 'imu/mag'):
        fit = live_calibration.run_field('imu/mag', 300.0, older, events.append)
    assert events[0].kind == 'next' and events[-1].kind == 'done'
    assert np.linalg.norm(fit.offset_t - mag_board.hard_iron_t) < 0.5e-6
    assert np.max(np.abs(fit.matrix - normalised_matrix(mag_board))) < 0.005


def signed_heading_error_deg(q_est, q_true):
    """Yaw of ``est * true^-1`` about the world's vertical per sample, deg (scipy)."""
    error = (Rotation.from_quat(np.asarray(q_est)[:, [1, 2, 3, 0]])
             * Rotation.from_quat(np.asarray(q_true)[:, [1, 2, 3, 0]]).inv())
    return error.as_euler('ZYX', degrees=True)[:, 0]


def assert_heads_as_the_iron_free_board(board, model, seed, label, capsys):
    """Check that ``model`` calibrates ``board`` to the heading of a board without iron.

    Both boards (the part's noise only on the second) on a trial of the
    same motion through the filter's defaults: the calibrated heading
    error within 1 deg RMSE of the iron-free board's, sample by sample,
    while the raw field heads more than 3 deg off (the test can fail).
    Used by ``test_node_live_calibration.py`` too.
    """
    iron_free = dataclasses.replace(board, hard_iron_t=(0.0, 0.0, 0.0),
                                    soft_iron=simulator.IDENTITY_MATRIX)
    motion = motions.WanderMotion(tilt_amplitude_rad=math.radians(35.0),
                                  yaw_rate_rad_s=math.radians(25.0))
    errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians((0.6, -0.4, 0.5))))
    trials = {name: simulator.simulate(motion, 100.0, 120.0, errors, seed=seed,
                                       field=field)
              for name, field in (('board', board), ('iron free', iron_free))}
    truth = trials['board'].truth_wxyz
    heading = {}
    for name, rec, field in (('raw', trials['board'], trials['board'].mag_t),
                             ('calibrated', trials['board'], model.mag(trials['board'].mag_t)),
                             ('iron free', trials['iron free'], trials['iron free'].mag_t)):
        q = fusion.DcmFilter().update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s,
                                            mag=field).quaternion_wxyz
        heading[name] = signed_heading_error_deg(q, truth)
    rmse = {name: float(np.sqrt(np.mean(e ** 2))) for name, e in heading.items()}
    gap = float(np.sqrt(np.mean((heading['calibrated'] - heading['iron free']) ** 2)))
    rounded = {k: round(v, 2) for k, v in rmse.items()}
    with capsys.disabled():
        print(f'\n{label}: heading RMSE deg {rounded}, calibrated - iron free {gap:.2f}')
    assert rmse['raw'] > 3.0
    assert gap < 1.0
    assert rmse['calibrated'] < rmse['iron free'] + 1.0


@pytest.mark.parametrize('part, seed', [('ak8963', 31), ('hmc5883l', 32), ('qmc5883l', 33)])
def test_a_board_calibrated_live_heads_as_the_iron_free_board(tmp_path, capsys, monkeypatch,
                                                              part, seed):
    """Hard and soft iron drawn in the envelope, fitted by ``calibrate --live --mag-only``.

    The fit's file goes through the node's own field calibration
    (``sensor_model``) and the filter's defaults on a trial of the same
    motion as a board without iron (the part's noise only): the heading
    error is that board's within 1 deg RMSE.
    """
    on_test_domain(monkeypatch)
    board = simulator.datasheet_magnetometer(np.random.default_rng(seed), part)
    session = with_field(simulator.simulate(TUMBLE, 100.0, 90.0, seed=seed), board, seed=seed)
    out = tmp_path / 'mag.yaml'
    with publishing(session.mag_t, 'imu/mag_raw'):
        code, _, err = main(['calibrate', '--live', '--mag-only', '--timeout', '300',
                             '--out', str(out)], capsys)
    assert code == 0, err
    model = sensor_model.from_params(written(out))
    assert_heads_as_the_iron_free_board(board, model, seed + 100, f'{part} board {seed}',
                                        capsys)


def test_mag_only_from_a_bag_reads_the_given_field_topic(tmp_path, capsys):
    """Calibrate reads --mag-topic from bags: the raw field by default, another when named."""
    pytest.importorskip('rosbags')
    from imu_dcm_fusion.offline import bag
    mag_board = simulator.datasheet_magnetometer(np.random.default_rng(29), 'hmc5883l')
    rec = with_field(simulator.simulate(TUMBLE, 75.0, 60.0, seed=29), mag_board, seed=29)
    bag.write_bag(tmp_path / 'bag', rec)  # the field on /imu/mag
    out = tmp_path / 'mag.yaml'
    code, _, err = main(['calibrate', str(tmp_path / 'bag'), '--mag-only', '--out', str(out)],
                        capsys)
    assert code == 2 and 'no magnetometer in the recordings' in err and not out.exists()
    code, _, err = main(['calibrate', str(tmp_path / 'bag'), '--mag-only', '--mag-topic',
                         '/imu/mag', '--out', str(out)], capsys)
    assert code == 0, err
    model = sensor_model.from_params(written(out))
    assert np.linalg.norm(model.mag_offset_t - mag_board.hard_iron_t) < 0.3e-6
