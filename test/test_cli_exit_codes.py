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

"""``python3 -m imu_dcm_fusion``: exit 2 and a message for bad input, a traceback for a defect."""

import subprocess
import sys

import pytest

from conftest import REPO_ROOT
from imu_dcm_fusion import cli
from imu_dcm_fusion.calibration import calibration_settings
from imu_dcm_fusion.core import filter_settings, motions, sensor_model, simulator
from imu_dcm_fusion.core.settings_error import SettingsError
from imu_dcm_fusion.offline import recording_csv, report


@pytest.fixture(scope='module')
def static_csv(tmp_path_factory):
    """Write a short simulated recording at rest with the simulate command."""
    path = tmp_path_factory.mktemp('cli') / 'static.csv'
    assert cli.main(['simulate', str(path), '--motion', 'static', '--duration', '5']) == 0
    return path


def bad_inputs(tmp, static_csv):
    """Yield ``(argv, words the message must hold)`` of one bad input per kind of error."""
    (tmp / 'short.csv').write_text('time,gx\n0,1\n')
    (tmp / 'not_yaml.yaml').write_text('a: [1,\n')
    yield ['report', str(tmp / 'short.csv')], 'missing column'  # RecordingError
    yield ['report', str(static_csv), '--kp', '-1'], 'kp must be in'  # FilterSettings
    yield ['report', str(static_csv), '--window', '-3'], 'window must be positive'
    yield ['report', str(static_csv), '--params-file', str(tmp / 'not_yaml.yaml')], 'not YAML'
    yield ['report', str(tmp / 'absent.csv')], 'absent.csv'  # a file that is not there
    yield ['tune', str(static_csv), '--out', str(tmp / 'x.yaml'),
           '--param', 'kp=3:1'], 'LOW < HIGH'
    yield ['simulate', str(tmp / 'x.csv'), '--rate', '-5'], 'must be positive'
    yield ['calibrate', '--out', str(tmp / 'x.yaml')], 'recordings or --live'
    # Only one pose: the fit cannot be made (CalibrationError).
    yield ['calibrate', str(static_csv), '--out', str(tmp / 'x.yaml')], 'pose'
    yield ['calibrate', str(static_csv), '--out', str(tmp / 'x.yaml'),
           '--gravity', '-9.8'], 'gravity_m_s2 must be a positive number'


def test_bad_input_exits_2_with_a_message_and_no_traceback(tmp_path, static_csv, capsys):
    for argv, words in bad_inputs(tmp_path, static_csv):
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith('error: ') and words in err and 'Traceback' not in err, (argv, err)
    assert not (tmp_path / 'x.yaml').exists()


@pytest.mark.parametrize('error', [ValueError, TypeError, KeyError])
def test_a_defect_is_not_taken_for_bad_input(monkeypatch, static_csv, error):
    """An error raised inside the filter's run, not by input checks, reaches the caller."""
    def broken(*_args, **_kwargs):
        raise error('defect inside the estimate')
    monkeypatch.setattr(report, 'estimate', broken)
    with pytest.raises(error, match='defect inside the estimate'):
        cli.main(['evaluate', str(static_csv)])


def run_module(code, *argv):
    return subprocess.run([sys.executable, '-c', code, *argv], capture_output=True, text=True,
                          cwd=REPO_ROOT, timeout=300)


def test_the_module_front_keeps_a_defects_traceback_and_exit_code_1(static_csv):
    # The same run, first as it is (0), then with a defect injected in the filter's run.
    front = ('import runpy, sys; sys.argv[0] = "imu_dcm_fusion"\n'
             'runpy.run_module("imu_dcm_fusion", run_name="__main__")')
    clean = run_module(front, 'evaluate', str(static_csv))
    assert clean.returncode == 0, clean.stderr
    inject = ('import imu_dcm_fusion.offline.report as r\n'
              'def broken(*a, **k):\n    raise ValueError("defect inside the estimate")\n'
              'r.estimate = broken\n')
    broken = run_module(inject + front, 'evaluate', str(static_csv))
    assert broken.returncode == 1, broken.stderr
    assert 'Traceback' in broken.stderr and 'defect inside the estimate' in broken.stderr
    bad = run_module(front, 'report', str(static_csv), '--kp', '-1')
    assert bad.returncode == 2 and 'Traceback' not in bad.stderr, bad.stderr


def test_settings_refuse_bad_values_with_settings_error():
    """Each settings class the commands build says ``SettingsError``, still a ``ValueError``."""
    cases = [lambda: filter_settings.FilterSettings(kp=-1.0),
             lambda: filter_settings.FilterSettings(estimator='kalman'),
             lambda: filter_settings.FilterSettings(rest_detection='yes'),
             lambda: calibration_settings.CalibrationSettings(min_poses=3),
             lambda: sensor_model.from_params({'calibration.gyro_scale': [9.0, 1.0, 1.0]}),
             lambda: simulator.simulate(motions.StaticMotion(), -1.0, 1.0)]
    for make in cases:
        with pytest.raises(SettingsError) as raised:
            make()
        assert isinstance(raised.value, ValueError)


def test_each_bad_input_error_type_maps_to_exit_2():
    for error in (recording_csv.RecordingError, calibration_settings.CalibrationError,
                  SettingsError, FileNotFoundError):
        assert issubclass(error, cli.INPUT_ERRORS)
    assert not issubclass(ValueError, cli.INPUT_ERRORS)
