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

"""The guided calibration's pose logic, fed simulated boards with known errors (no ROS)."""

import io

import numpy as np
import pytest

from imu_dcm_fusion import cli
from imu_dcm_fusion.calibration import calibration_settings, pose_guide
from imu_dcm_fusion.core import motions, simulator
from imu_dcm_fusion.ros import live_calibration

RATE_HZ = 100.0
MG = calibration_settings.MG_M_S2


def board(seed):
    return simulator.datasheet_board(np.random.default_rng(seed))


def feed(guide, rec):
    """Feed samples until the guide is done; return the events and the time of each."""
    events = []
    for k in range(len(rec)):
        for event in guide.add(rec.time_s[k], rec.gyro_rad_s[k], rec.accel_m_s2[k]):
            events.append((rec.time_s[k], event))
        if guide.done:
            break
    return events


def kinds(events, skip=('progress',)):
    return [event.kind for _, event in events if event.kind not in skip]


@pytest.mark.parametrize('seed', [21, 22])
def test_guide_walks_faces_and_corners_and_the_fit_recovers_the_bias(seed):
    errors = board(seed)
    motion = motions.PoseMotion.from_up(motions.FACES + motions.CORNERS, hold_s=5.0)
    rec = simulator.simulate(motion, RATE_HZ, motion.duration_s, errors, seed=seed)
    guide = pose_guide.PoseGuide(poses=10)
    events = feed(guide, rec)
    assert kinds(events) == ['next', 'taken'] * 9 + ['next', 'taken', 'done']
    # The suggestions follow the faces and then the corners, as the motion does.
    prompts = [event.text for _, event in events if event.kind == 'next']
    assert [p.split('turn the board ')[1].split(' up')[0] for p in prompts] == \
        [name for name, _ in pose_guide.TARGETS]
    # Each pose is taken while the motion holds it, after hold_s of stillness.
    for t_s, event in events:
        if event.kind == 'taken':
            assert not motion.moving([t_s])[0]
    # Between two poses taken the bar rises to 100 %.
    bars, current = [], []
    for _, event in events:
        if event.kind == 'progress':
            current.append(event.fraction)
        elif event.kind == 'taken':
            bars.append(current)
            current = []
    assert len(bars) == 10
    assert all(bar == sorted(bar) and bar[-1] == 1.0 and len(bar) >= 5 for bar in bars)
    result = guide.calibrate()
    assert result.accel.kind == calibration_settings.FULL
    error_mg = (result.model.accel_bias_m_s2 - np.asarray(errors.accel_bias_m_s2)) / MG
    assert np.all(np.abs(error_mg) < 5.0), error_mg


def test_a_pose_left_too_early_restarts():
    motion = motions.PoseMotion.from_up(motions.FACES, hold_s=5.0)
    rec = simulator.simulate(motion, RATE_HZ, motion.duration_s, board(23), seed=3)
    start = np.searchsorted(rec.time_s, 2.0)   # joins with 3 s of the first hold left
    guide = pose_guide.PoseGuide(poses=6)
    events = []
    for k in range(start, len(rec)):
        events += [(rec.time_s[k], e) for e in guide.add(rec.time_s[k], rec.gyro_rad_s[k],
                                                         rec.accel_m_s2[k])]
    assert kinds(events)[:3] == ['next', 'moved', 'taken']
    moved_at = next(t for t, e in events if e.kind == 'moved')
    assert motion.moving([moved_at])[0] and 5.0 <= moved_at < 6.0
    # Pose 1 (+z) was never held long enough: the first one taken is -z; five in all.
    taken = [e.text for _, e in events if e.kind == 'taken']
    assert '(-z up' in taken[0] and len(taken) == 5 and not guide.done
    assert guide.next_pose() == '+z'


def test_repeat_of_a_taken_pose_is_not_counted():
    ups = ((0, 0, 1), (0, 0, -1), (0, 0, 1), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))
    motion = motions.PoseMotion.from_up(ups, hold_s=5.0)
    rec = simulator.simulate(motion, RATE_HZ, motion.duration_s, board(24), seed=4)
    guide = pose_guide.PoseGuide(poses=6)
    events = feed(guide, rec)
    assert kinds(events) == ['next', 'taken', 'next', 'taken', 'next', 'repeat', 'next',
                             'taken', 'next', 'taken', 'next', 'taken', 'next', 'taken', 'done']
    assert len(guide.taken) == 6


def test_bad_samples_are_counted_and_break_a_hold():
    guide = pose_guide.PoseGuide(poses=6)
    rng = np.random.default_rng(0)
    accel = np.array([0.0, 0.0, 9.8])
    events = []
    for k in range(200):   # 2 s: still, but short of the hold
        events += guide.add(k / RATE_HZ, rng.normal(0, 1e-3, 3), accel + rng.normal(0, 0.01, 3))
    assert [e.kind for e in events if e.kind != 'progress'] == ['next']
    assert any(e.kind == 'progress' for e in events)
    assert [e.kind for e in guide.add(2.5, [np.nan, 0, 0], accel)] == ['moved']
    assert guide.add(1.0, [0, 0, 0], accel) == []   # time going back: refused
    assert guide.rejected == 2 and not guide.taken


def test_too_few_distinct_poses_is_the_offline_error():
    motion = motions.StaticMotion()
    rec = simulator.simulate(motion, RATE_HZ, 10.0, board(25), seed=5)
    guide = pose_guide.PoseGuide(poses=6)
    events = feed(guide, rec)
    assert kinds(events) == ['next', 'taken'] and not guide.done
    with pytest.raises(calibration_settings.CalibrationError):
        guide.calibrate()


@pytest.mark.parametrize('kwargs', [{'poses': 5}, {'poses': 11}, {'poses': 6.0},
                                    {'hold_s': 1.0}, {'hold_s': float('nan')}])
def test_bad_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        pose_guide.PoseGuide(**kwargs)


def test_prompter_draws_a_bar_per_step_off_a_terminal():
    stream = io.StringIO()
    show = live_calibration.Prompter(stream)
    show(pose_guide.Event('next', 'pose 1 of 6: turn the board +z up'))
    show(pose_guide.Event('progress', 'pose 1: still', 0.5))
    lines = stream.getvalue().splitlines()
    assert lines[0] == 'pose 1 of 6: turn the board +z up'
    assert lines[1].count('#') == 15 and lines[1].endswith('50 %')


def test_cli_takes_recordings_or_live_not_both_and_not_neither(tmp_path, capsys):
    out = tmp_path / 'calib.yaml'
    assert cli.main(['calibrate', '--out', str(out)]) == 2
    assert cli.main(['calibrate', 'x.csv', '--live', '--out', str(out)]) == 2
    assert 'one of the two' in capsys.readouterr().err
    assert not out.exists()
