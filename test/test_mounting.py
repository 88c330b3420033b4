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

"""A sensor mounted rotated on the robot: the body's orientation, ``~/level``, gravity removed.

The truth is simulated (:mod:`imu_dcm_fusion.core.simulator`, MPU-6050 noise):
the body moves, the sensor sits on it through a known rotation, and the
sample pipeline with that mounting must give back the body's motion.
Rotations are checked against scipy's.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.core import motions, mounting, quaternion, quaternion_scalar, simulator
from imu_dcm_fusion.core.filter_settings import FilterSettings
from imu_dcm_fusion.ros import cdr
from imu_dcm_fusion.ros.pipeline import ACCEL_WITH_COVARIANCE_FLOAT64_COUNT
from test_pipeline import NS, NOW_NS, Rig

RATE_HZ = 200
PERIOD_NS = NS // RATE_HZ


class MountedMotion:
    """The sensor's motion: the body's, seen through the mounting ``q_bs``."""

    def __init__(self, body, q_bs_wxyz):
        self.body = body
        self.q_bs = np.asarray(q_bs_wxyz)

    def orientation(self, t_s):
        return quaternion.multiply(self.body.orientation(t_s), self.q_bs)

    def linear_acceleration(self, t_s):
        return self.body.linear_acceleration(t_s)

    def moving(self, t_s):
        return self.body.moving(t_s)


def run(rig, motion, duration_s, seed=0):
    rec = simulator.simulate(motion, RATE_HZ, duration_s, seed=seed)
    for k, (g, a) in enumerate(zip(rec.gyro_rad_s.tolist(), rec.accel_m_s2.tolist())):
        rig.now_ns = NOW_NS + k * PERIOD_NS  # a publisher on the node's clock
        rig.send(rig.now_ns, g, a)
    return rec


def test_the_helpers_agree_with_scipy():
    rng = np.random.default_rng(3)
    for _ in range(50):
        r, p, y = rng.uniform(-180, 180, 3)
        q = mounting.quaternion_from_rpy_deg(r, p, y)
        truth = Rotation.from_euler('ZYX', [y, p, r], degrees=True)
        assert np.reshape(quaternion_scalar.rotation_matrix(q), (3, 3)) == pytest.approx(
            truth.as_matrix(), abs=1e-12)
        v = rng.normal(size=3)
        m = mounting.Mounting(r, p, y)
        assert quaternion_scalar.rotate(m.r_bs, *v) == pytest.approx(truth.apply(v), abs=1e-12)
        back = quaternion_scalar.rotate_back(m.r_bs, *v)
        assert back == pytest.approx(truth.inv().apply(v), abs=1e-12)
        c = rng.normal(size=(3, 3))
        c = c @ c.T
        assert np.reshape(m.covariance_to_body(tuple(c.ravel())), (3, 3)) == pytest.approx(
            truth.as_matrix() @ c @ truth.as_matrix().T, abs=1e-12)
        q_ws = Rotation.random(random_state=rng)
        x, y_, z, w = q_ws.as_quat()
        w2, x2, y2, z2 = m.body_orientation((w, x, y_, z))
        assert Rotation.from_quat([x2, y2, z2, w2]).approx_equal(q_ws * truth.inv(), atol=1e-12)
        e = Rotation.from_quat([x2, y2, z2, w2]).as_euler('ZYX')
        assert quaternion_scalar.euler_zyx((w2, x2, y2, z2)) == pytest.approx(e[::-1], abs=1e-9)
    with pytest.raises(ValueError, match='finite'):
        mounting.Mounting(math.nan, 0.0, 0.0)


def body_rpy_errors_deg(rig, rec, body):
    out = rig.outputs()
    index = np.array([(t - NOW_NS) // PERIOD_NS for t, *_ in out])
    truth = quaternion.to_euler(body.orientation(rec.time_s[index]))
    got = np.array([o[2:] for o in out])
    err = np.degrees(np.abs(np.angle(np.exp(1j * (got - truth)))))
    return err, truth


def test_a_board_upside_down_and_turned_90_deg_gives_the_body_roll_and_pitch():
    body = motions.SwingMotion(amplitude_rad=math.radians(45.0), repetitions=2, rest_s=3.0)
    mount_rpy = (180.0, 0.0, 90.0)
    sensor = MountedMotion(body, mounting.quaternion_from_rpy_deg(*mount_rpy))
    rig = Rig(settings=FilterSettings(), body_frame_id='base_link',
              mounting=mounting.Mounting(*mount_rpy))
    imu = []
    rig.flow.outputs.body_imu = imu.append
    rec = run(rig, sensor, body.duration_s)
    err, truth = body_rpy_errors_deg(rig, rec, body)
    assert len(err) == len(rec.time_s)
    assert np.max(err[:, :2]) < 0.5, np.max(err[:, :2], axis=0)
    assert np.max(np.abs(np.degrees(truth[:, :2]))) > 40.0  # it did swing
    # body/imu/data: in base_link, the body's orientation and rates.
    codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, 'base_link')
    sec, nanosec, frame_id, values = codec.decode(imu[-1])
    assert frame_id == b'base_link' and len(imu) == len(err)
    x, y, z, w = values[:4]
    tilt_truth = quaternion.to_euler(body.orientation(rec.time_s[-1:]))[0]
    assert quaternion_scalar.euler_zyx((w, x, y, z))[:2] == pytest.approx(tilt_truth[:2], abs=0.01)
    # imu/data stays the sensor's (REP 145): upside down.
    sec, nanosec, frame_id, values = codec.decode(rig.imu[-1])
    x, y, z, w = values[:4]
    assert abs(quaternion_scalar.euler_zyx((w, x, y, z))[0]) == pytest.approx(math.pi, abs=0.01)


@pytest.mark.parametrize('truth_rpy', [(5.0, 0.0, 0.0), (3.0, -4.0, 90.0), (178.0, 2.0, -90.0)])
def test_level_learns_the_mounting_tilt(truth_rpy):
    body = motions.StaticMotion()
    sensor = MountedMotion(body, mounting.quaternion_from_rpy_deg(*truth_rpy))
    rig = Rig(settings=FilterSettings(), body_frame_id='base_link',
              mounting=mounting.Mounting(0.0, 0.0, truth_rpy[2]))
    learnt, answers = [], []
    rig.flow.request_level(lambda ok, message: answers.append((ok, message)),
                           lambda r, p: learnt.append((r, p)), window_s=1.0, now_s=0.0)
    run(rig, sensor, 2.0)
    assert len(answers) == 1 and answers[0][0], answers
    (roll_deg, pitch_deg), = learnt
    assert roll_deg == pytest.approx(truth_rpy[0], abs=0.2)
    assert pitch_deg == pytest.approx(truth_rpy[1], abs=0.2)
    assert f'roll {roll_deg:.3f} deg, pitch {pitch_deg:.3f} deg' in answers[0][1]

    # With what it learnt, the level robot reads level.
    rig = Rig(settings=FilterSettings(), body_frame_id='base_link',
              mounting=mounting.Mounting(roll_deg, pitch_deg, truth_rpy[2]))
    run(rig, sensor, 2.0, seed=1)
    assert np.max(np.abs(np.degrees([o[2:4] for o in rig.outputs()[-100:]]))) < 0.2


def test_level_refuses_a_moving_robot_and_expires_without_samples():
    body = motions.SwingMotion(rest_s=0.0)
    rig = Rig(settings=FilterSettings(calibration_time=0.0), body_frame_id='base_link')
    answers, learnt = [], []
    rig.flow.request_level(lambda ok, message: answers.append((ok, message)),
                           learnt.append, window_s=1.0, now_s=0.0)
    run(rig, body, 2.0)
    assert answers[0][0] is False and 'moved' in answers[0][1] and learnt == []
    rig.flow.request_level(lambda ok, message: answers.append((ok, message)),
                           learnt.append, window_s=1.0, now_s=0.0)
    rig.flow.expire_calibrations(now_s=10.0)
    assert answers[1] == (False, 'no result within 3.0 s and no sample accepted in the last '
                          '2.0 s: are IMU samples arriving?')


def test_linear_acceleration_is_the_motion_without_gravity():
    body = motions.SwingMotion(amplitude_rad=math.radians(30.0), repetitions=1, rest_s=2.0,
                               linear_accel_m_s2=2.0)
    rig = Rig(settings=FilterSettings())
    linear = []
    rig.flow.outputs.linear_acceleration = linear.append
    rec = run(rig, body, body.duration_s)
    codec = cdr.StampedFloat64Codec(ACCEL_WITH_COVARIANCE_FLOAT64_COUNT, 'imu_link')
    decoded = [codec.decode(data) for data in linear]
    assert len(decoded) == len(rec.time_s) and decoded[0][2] == b'imu_link'
    got = np.array([values[:3] for *_, values in decoded])
    truth = quaternion.rotate(quaternion.conjugate(rec.truth_wxyz),
                              body.linear_acceleration(rec.time_s))
    # Gravity removed along the estimated vertical: the tilt error times g, plus noise.
    assert np.sqrt(np.mean((got - truth) ** 2)) < 0.1
    assert np.max(np.abs(truth)) > 1.5  # there was acceleration to see
    covariance = np.reshape(decoded[-1][3][6:], (6, 6))
    assert np.all(np.diag(covariance)[:3] > 0) and np.all(np.diag(covariance)[3:] == -1.0)
