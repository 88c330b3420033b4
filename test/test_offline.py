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

"""Offline tools: batch = per-sample, report (Table 1), tune vs brute force, plot, replay."""

import dataclasses
import io
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from imu_dcm_fusion import cli
from imu_dcm_fusion.core import filter_settings, fusion, metrics, motions, simulator
from imu_dcm_fusion.offline import command_options, recording_csv, report, tuning

BIAS_DEG_S = np.array([0.03, -0.05, 0.02])
STATIC_S = 300.0


@pytest.fixture(scope='module')
def static_trial():
    """Five minutes at rest with a gyro offset, as for the paper's Table 1."""
    errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians(BIAS_DEG_S)))
    return simulator.simulate(motions.StaticMotion(), 100.0, STATIC_S, errors, seed=1)


@pytest.fixture(scope='module')
def swing_trials():
    """Short swing trials with linear acceleration and uncalibrated offsets, for tuning."""
    motion = motions.SwingMotion(repetitions=2, period_s=3.0, rest_s=3.0,
                                 linear_accel_m_s2=3.0)
    biases = [(0.5, -0.3, 0.2), (-0.4, 0.6, 0.1), (0.3, 0.3, -0.5), (-0.6, -0.2, 0.4)]
    return [dataclasses.replace(
        simulator.simulate(motion, 100.0, motion.duration_s,
                           simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians(b))),
                           seed=seed), name=f'swings {seed}')
            for seed, b in enumerate(biases)]


def per_sample(rec, settings):
    f = fusion.DcmFilter(settings)
    return np.array([f.update(g, a, dt).quaternion_wxyz
                     for g, a, dt in zip(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s)])


@pytest.mark.parametrize('compiled', [True, False])
@pytest.mark.parametrize('estimator', list(filter_settings.Estimator))
def test_update_batch_equals_per_sample_update(swing_trials, compiled, estimator):
    if compiled:
        pytest.importorskip('numba')
    rec = swing_trials[0]
    settings = filter_settings.FilterSettings(kp=0.3, ki=0.05, estimator=estimator,
                                              dcm_path='comp')
    batch = fusion.DcmFilter(settings).update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s,
                                                    compiled=compiled).quaternion_wxyz
    np.testing.assert_array_equal(batch, per_sample(rec, settings))


def test_update_batch_equals_per_sample_update_on_a_broad_trial(broad_recordings):
    rec = broad_recordings[0]
    expected = per_sample(rec, filter_settings.FilterSettings())
    for compiled in (True, False):
        q = fusion.DcmFilter().update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s,
                                            compiled=compiled).quaternion_wxyz
        np.testing.assert_array_equal(q, expected)


def test_report_reproduces_the_shape_of_table_1(static_trial):
    # No offset calibration, so that gyro-only integration drifts with the
    # offset like the paper's; gains in the range the paper tuned.
    settings = filter_settings.FilterSettings.paper(kp=0.5, ki=0.05, calibration_time=0.0)
    result = report.report(static_trial, settings, window_s=STATIC_S)
    table = {name: (np.array(list(v['drift_deg'].values())),
                    np.array(list(v['noise_rmse_deg'].values())))
             for name, v in result['estimators'].items()}
    gyro_drift, _ = table['gyro']
    accel_drift, accel_noise = table['accel']
    full_drift, full_noise = table['full']
    pi_drift, pi_noise = table['pi']
    # Gyro only: drifts by offset x time on every axis.
    np.testing.assert_allclose(gyro_drift, BIAS_DEG_S * STATIC_S, rtol=0.2)
    # Accel only: no drift (and no yaw at all), but noisy.
    assert np.all(np.abs(accel_drift) < 0.1)
    assert np.all(accel_noise[:2] > 0.1)
    # Full correction: follows the accelerometer, noise and all.
    np.testing.assert_allclose(full_noise[:2], accel_noise[:2], rtol=0.2)
    # PI: neither drift nor noise in roll and pitch; yaw drifts as the gyro's.
    assert np.all(np.abs(pi_drift[:2]) < 0.02 * np.abs(gyro_drift[:2]))
    assert np.all(pi_noise[:2] < accel_noise[:2] / 3)
    np.testing.assert_allclose(pi_drift[2], BIAS_DEG_S[2] * STATIC_S, rtol=0.3)
    # With truth: the PI estimate is the best inclination.
    inclination = {name: v['rmse_deg']['inclination'] for name, v in result['estimators'].items()}
    assert min(inclination, key=inclination.get) == 'pi'
    text = report.format_report(result)
    assert 'pitch drift' in text and 'inclination' in text
    assert result['samples'] == len(static_trial)


def test_report_window_and_json_from_the_cli(tmp_path, static_trial, capsys):
    recording_csv.write_csv(static_trial, tmp_path / 'static.csv')
    assert cli.main(['report', str(tmp_path / 'static.csv'), '--window', '30', '--json']) == 0
    captured = capsys.readouterr()
    payload = json.loads(captured.out)
    (file_result,) = payload['files']
    assert file_result['samples'] == 3001
    assert math.isclose(file_result['window_s'], 30.0)
    assert set(file_result['estimators']) == {e.value for e in filter_settings.Estimator}
    assert set(file_result['estimators']['pi']['rmse_deg']) == set(report.TRUTH_ERRORS)
    assert captured.err == ''
    with pytest.raises(ValueError, match='window must be positive'):
        report.window(static_trial, 0.0)


def test_tune_is_within_10_percent_of_a_brute_force_optimum(swing_trials):
    # The paper's plain PI filter, whose Kp and Ki the paper tuned by hand.
    base = filter_settings.FilterSettings.paper(calibration_time=0.0)
    ranges = [tuning.ParamRange.parse('kp=0.01:10'), tuning.ParamRange.parse('ki=0:1')]
    result = tuning.tune(swing_trials, base, ranges, folds=4)

    kp = np.geomspace(0.01, 10.0, 40)
    ki = np.r_[0.0, np.geomspace(1e-3, 1.0, 24)]
    grid = [(a, b) for a in kp for b in ki]
    errors = np.array([[metrics.score(report.estimate(rec, base.replace(kp=a, ki=b)),
                                      rec)['inclination_rmse_deg'] for rec in swing_trials]
                       for a, b in grid])
    heldout = np.empty(len(swing_trials))
    for fold in range(4):
        train = [i for i in range(len(swing_trials)) if i % 4 != fold]
        heldout[fold] = errors[np.argmin(errors[:, train].mean(axis=1)), fold]
    assert result.heldout_error <= 1.1 * heldout.mean()
    assert result.training_error <= 1.1 * errors.mean(axis=1).min()
    assert len(result.folds) == 4
    assert tuning.file_error(swing_trials[0], base) == \
        metrics.score(report.estimate(swing_trials[0], base), swing_trials[0])[
            'inclination_rmse_deg']
    # The search beats the paper's gains by a margin.
    default_error = np.mean([metrics.score(report.estimate(rec, base), rec)
                             ['inclination_rmse_deg'] for rec in swing_trials])
    assert result.training_error < 0.9 * default_error


def test_tune_without_truth_minimises_static_drift_plus_noise(static_trial):
    no_truth = dataclasses.replace(static_trial, truth_wxyz=None, moving=None)
    base = filter_settings.FilterSettings.paper(calibration_time=0.0)
    ranges = [tuning.ParamRange.parse('kp=0.01:10')]
    result = tuning.tune([no_truth], base, ranges)
    assert math.isnan(result.heldout_error) and result.folds == []
    for kp in (0.01, 10.0):
        assert result.training_error < tuning.file_error(no_truth, base.replace(kp=kp))


def test_param_ranges_are_generic_and_checked():
    assert {'kp', 'ki', 'calibration_time'} <= set(tuning.tunable_fields())
    assert 'estimator' not in tuning.tunable_fields()
    grid = tuning.ParamRange.parse('calibration-time=0:5').grid(5)
    np.testing.assert_allclose(grid, [0.0, 0.005, 0.05, 0.5, 5.0])
    for bad in ('estimator=0:1', 'kp=1', 'kp=2:1', 'kp=-1:1', 'kp=0:1e9'):
        with pytest.raises(ValueError):
            tuning.ParamRange.parse(bad)


def test_tune_cli_writes_a_params_file_the_node_can_load(tmp_path, swing_trials, capsys):
    paths = []
    for rec in swing_trials[:2]:
        paths.append(str(tmp_path / f'{rec.name.replace(" ", "_")}.csv'))
        recording_csv.write_csv(rec, paths[-1])
    out = tmp_path / 'best.yaml'
    assert cli.main(['tune', *paths, '--out', str(out), '--grid', '6', '--param', 'kp=0.01:10',
                     '--calibration-time', '0', '--json']) == 0
    captured = capsys.readouterr()
    payload = json.loads(captured.out)
    assert captured.err == ''
    assert len(payload['folds']) == 2 and payload['heldout_error_deg'] > 0
    import yaml
    params = yaml.safe_load(out.read_text())['/**']['ros__parameters']
    assert list(params) == [f.name for f in dataclasses.fields(filter_settings.FilterSettings)]
    assert params['kp'] == payload['params']['kp'] and params['calibration_time'] == 0.0
    assert filter_settings.FilterSettings(**params).kp == params['kp']
    assert_rcl_loads(out, params)


def assert_rcl_loads(params_file, expected):
    """Load the file the way the node does (rcl's parser via --params-file), in a child."""
    pytest.importorskip('rclpy')
    script = (
        'import sys, json, rclpy\n'
        'from rclpy.context import Context\n'
        'from rclpy.node import Node\n'
        'ctx = Context()\n'
        "rclpy.init(args=['--ros-args', '--params-file', sys.argv[1]], context=ctx)\n"
        "node = Node('probe', context=ctx, automatically_declare_parameters_from_overrides=True)\n"
        'print(json.dumps({p.name: p.value for p in node.get_parameters(sys.argv[2:])}))\n'
        'node.destroy_node()\n'
        'rclpy.shutdown(context=ctx)\n')
    env = dict(os.environ, ROS_DOMAIN_ID=str(100 + os.getpid() % 100),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    done = subprocess.run([sys.executable, '-c', script, str(params_file), *expected],
                          capture_output=True, text=True, timeout=60, env=env, check=True)
    assert json.loads(done.stdout.splitlines()[-1]) == expected


def test_params_yaml_floats_always_read_back_as_floats():
    import yaml
    text = tuning.params_yaml(filter_settings.FilterSettings(kp=1e-5, ki=2.0), ['a comment'])
    assert text.startswith('# a comment\n/**:\n  ros__parameters:\n')
    params = yaml.safe_load(text)['/**']['ros__parameters']
    assert params['kp'] == 1e-5 and isinstance(params['ki'], float)
    assert params['estimator'] == 'pi'


@pytest.mark.parametrize('estimator', list(filter_settings.Estimator))
def test_params_yaml_reads_back_as_the_settings_whatever_the_comments(estimator):
    import yaml
    settings = filter_settings.FilterSettings(estimator=estimator, dcm_path='comp', kp=3e-7,
                                              calibration_time=0.0, max_dt_s=1e3)
    # Recording names go into the comments: a line break must not end the comment.
    comments = ['tuned on:', "  a: 'b' # c\n/**: {kp: 1}", '  yes']
    text = tuning.params_yaml(settings, comments)
    loaded = yaml.safe_load(text)
    assert list(loaded) == ['/**']
    assert loaded['/**']['ros__parameters'] == report.settings_dict(settings)
    assert filter_settings.FilterSettings(**loaded['/**']['ros__parameters']) == settings


def decode_png(path):
    from matplotlib import image
    return image.imread(path)


def assert_nontrivial_figure(path):
    pixels = decode_png(path)[..., :3]
    assert pixels.shape[0] > 400 and pixels.shape[1] > 600
    assert pixels.std() > 0.05
    colours = np.unique((pixels * 255).round().astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 50
    # The PI estimate's red and the truth's black are drawn.
    red = np.array([0xd6, 0x27, 0x28]) / 255
    assert np.sum(np.all(np.abs(pixels - red) < 0.03, axis=-1)) > 100
    assert np.sum(np.all(pixels < 0.05, axis=-1)) > 500
    assert path.stat().st_size < 500_000


def test_plot_writes_a_nontrivial_png(tmp_path, swing_trials, capsys):
    recording_csv.write_csv(swing_trials[0], tmp_path / 'swings.csv')
    out = tmp_path / 'euler.png'
    assert cli.main(['plot', str(tmp_path / 'swings.csv'), '--out', str(out)]) == 0
    assert_nontrivial_figure(out)


def test_replay_csv_and_cli_errors(tmp_path, swing_trials, capsys):
    rec = swing_trials[0]
    recording_csv.write_csv(rec, tmp_path / 'in.csv')
    assert cli.main(['replay', str(tmp_path / 'in.csv'), str(tmp_path / 'out.csv.gz'),
                     '--estimator', 'gyro']) == 0
    table = np.loadtxt(tmp_path / 'out.csv.gz', delimiter=',', skiprows=1)
    q = report.estimate(rec, filter_settings.FilterSettings(estimator='gyro'))
    np.testing.assert_array_equal(table[:, 1:5], q)
    np.testing.assert_array_equal(table[:, 8:11], rec.gyro_rad_s)
    (tmp_path / 'bad.csv').write_text('time,gx\n0,1\n')
    assert cli.main(['report', str(tmp_path / 'bad.csv')]) == 2
    assert 'bad.csv:1: missing column' in capsys.readouterr().err
    assert cli.main(['tune', str(tmp_path / 'in.csv'), '--out', str(tmp_path / 'x.yaml'),
                     '--param', 'estimator=0:1']) == 2
    assert "cannot tune 'estimator'" in capsys.readouterr().err


def test_filter_options_follow_the_settings_fields():
    parser = cli.build_parser()
    args = parser.parse_args(['replay', 'a.csv', 'b.csv', '--min-accel-m-s2', '2.5',
                              '--dcm-path', 'comp'])
    settings = command_options.settings_from_args(args)
    assert settings == filter_settings.FilterSettings(min_accel_m_s2=2.5, dcm_path='comp')
    paper = command_options.settings_from_args(
        parser.parse_args(['replay', 'a', 'b', '--paper', '--ki', '1']))
    assert paper == filter_settings.FilterSettings.paper(ki=1.0)
    # Every field has its option: set each to its default, by hand.
    argv = ['replay', 'a.csv', 'b.csv']
    for field in dataclasses.fields(filter_settings.FilterSettings):
        value = getattr(filter_settings.FilterSettings(), field.name)
        option = '--' + field.name.replace('_', '-')
        if isinstance(value, bool):
            argv.append(option if value else '--no-' + option[2:])
        else:
            argv += [option, str(getattr(value, 'value', value))]
    settings = command_options.settings_from_args(parser.parse_args(argv))
    assert settings == filter_settings.FilterSettings()
    with pytest.raises(SystemExit):
        parser.parse_args(['report', 'a.csv', '--estimator', 'pi'])


def test_progress_bar_draws_only_on_a_terminal(monkeypatch):
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    for stream, enabled, drawn in ((Terminal(), True, True), (Terminal(), False, False),
                                   (io.StringIO(), True, False)):
        monkeypatch.setattr(sys, 'stderr', stream)
        progress = command_options.Progress('tune', 10, enabled=enabled)
        for done in range(1, 21):
            progress(done)
        progress.close()
        assert ('100%' in stream.getvalue()) is drawn


def test_broad_trial_report_and_figure(tmp_path, broad_files, capsys):
    trial = str(broad_files[0])
    assert cli.main(['report', trial, '--json']) == 0
    (result,) = json.loads(capsys.readouterr().out)['files']
    rmse = {name: v['rmse_deg']['inclination'] for name, v in result['estimators'].items()}
    assert rmse['pi'] < 2.0 and rmse['pi'] < rmse['accel'] and rmse['pi'] < rmse['gyro']
    out = tmp_path / 'broad.png'
    assert cli.main(['plot', trial, '--out', str(out)]) == 0
    assert_nontrivial_figure(out)


def test_every_command_prints_one_json_document_with_json(tmp_path, swing_trials, capsys):
    """One convention: --json prints the result on stdout; files are named by other options."""
    rec = swing_trials[0]
    source = tmp_path / 'in.csv'
    recording_csv.write_csv(rec, source)
    poses = tmp_path / 'poses.csv'
    assert cli.main(['simulate', str(poses), '--motion', 'poses', '--board-seed', '3']) == 0
    capsys.readouterr()
    runs = {
        'simulate': ['simulate', str(tmp_path / 'sim.csv'), '--duration', '2'],
        'evaluate': ['evaluate', str(source)],
        'replay': ['replay', str(source), str(tmp_path / 'out.csv')],
        'report': ['report', str(source), '--window', '5'],
        'plot': ['plot', str(source), '--out', str(tmp_path / 'euler.png'),
                 '--estimators', 'pi'],
        'tune': ['tune', str(source), '--out', str(tmp_path / 'best.yaml'), '--grid', '5',
                 '--param', 'kp=0.1:1'],
        'calibrate': ['calibrate', str(poses), '--out', str(tmp_path / 'calib.yaml')],
        'joint_angles': ['joint-angles', str(source), str(source), str(tmp_path / 'joint.csv')],
    }
    assert set(runs) == {add.__name__[len('add_'):] for add in cli.COMMANDS}
    payloads = {}
    for name, argv in runs.items():
        assert cli.main(argv + ['--json']) == 0, name
        captured = capsys.readouterr()
        payloads[name] = json.loads(captured.out)
        assert captured.err == '', name
        # Without --json the same command prints text, not JSON.
        assert cli.main(argv) == 0, name
        with pytest.raises(json.JSONDecodeError):
            json.loads(capsys.readouterr().out)
    assert payloads['simulate']['samples'] == len(recording_csv.read_csv(tmp_path / 'sim.csv'))
    assert payloads['replay']['estimates'] == len(rec)
    assert payloads['plot']['estimators'] == ['pi']
    assert payloads['tune']['out'] == str(tmp_path / 'best.yaml')
    assert len(payloads['calibrate']['poses']) == 10
    assert payloads['joint_angles']['samples'] == len(rec)
    written = yaml.safe_load((tmp_path / 'calib.yaml').read_text())
    assert payloads['calibrate']['params'] == {
        f'calibration.{name}': value
        for name, value in written['/**']['ros__parameters']['calibration'].items()}
    (file_result,) = payloads['evaluate']['files']
    scores = metrics.score(report.estimate(rec, filter_settings.FilterSettings()), rec)
    assert file_result['inclination_rmse_deg'] == scores['inclination_rmse_deg']
    assert payloads['evaluate']['mean_inclination_rmse_deg'] == scores['inclination_rmse_deg']
    assert cli.main(['evaluate', str(source), '--estimator', 'all', '--json']) == 0
    by_estimator = json.loads(capsys.readouterr().out)['estimators']
    assert set(by_estimator) == {e.value for e in filter_settings.Estimator}
    assert by_estimator['pi'] == payloads['evaluate']


def test_evaluate_scores_the_heading_both_ways_where_there_is_a_field(tmp_path, capsys):
    """With mx, my, mz: total and heading by BROAD's rule and with the truth's north on the field.

    The simulated field's north is 30 deg east of the truth's: BROAD's rule scores that offset,
    the other scoring scores the filter.
    """
    field = simulator.MagneticField(declination_rad=math.radians(30.0))
    rec = simulator.simulate(motions.SwingMotion(repetitions=1), 100.0, 40.0, seed=5,
                             field=field)
    source = tmp_path / 'nine.csv'
    recording_csv.write_csv(rec, source)
    assert cli.main(['evaluate', str(source), '--json']) == 0
    (result,) = json.loads(capsys.readouterr().out)['files']
    assert 28.0 < result['heading_rmse_deg'] < 32.0
    assert result['total_rmse_deg'] >= result['heading_rmse_deg']
    assert result['field_north_heading_rmse_deg'] < 1.5
    assert result['field_north_total_rmse_deg'] < 1.5
    assert cli.main(['evaluate', str(source)]) == 0
    assert 'total N=field' in capsys.readouterr().out
    # A recording without the columns keeps the 6-axis report.
    rec.mag_t = None
    recording_csv.write_csv(rec, tmp_path / 'six.csv')
    assert cli.main(['evaluate', str(tmp_path / 'six.csv'), '--json']) == 0
    (six,) = json.loads(capsys.readouterr().out)['files']
    assert 'field_north_total_rmse_deg' not in six and 'total_rmse_deg' in six
