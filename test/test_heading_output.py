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

"""The published heading: world frame, declination and ~/zero_heading, against scipy.

The filter's twin (the same samples, no conversion, no zeroing) is the
oracle's input; scipy's rotations say what the output must be.  Pipeline
and node run in this process.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.core import motions, simulator, world_frame
from imu_dcm_fusion.core.filter_settings import FilterSettings, InitialHeading
from imu_dcm_fusion.core.fusion import DcmFilter, MagStatus
from imu_dcm_fusion.ros import cdr
from imu_dcm_fusion.ros.pipeline import Outputs, SamplePipeline
import node_harness as harness

RATE_HZ = 100.0
NS = 1_000_000_000
START_NS = 1_700_000_000 * NS
FIELD = simulator.MagneticField(norm_t=48e-6, dip_rad=math.radians(62.0))
# Each frame's axes in ENU coordinates, row by row: the ENU -> frame matrix.
AXES_IN_ENU = {
    world_frame.WorldFrame.ENU: np.eye(3),
    world_frame.WorldFrame.NED: np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
    world_frame.WorldFrame.NWU: np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}
SETTINGS = FilterSettings(calibration_time=0.0)


def rotation(q_wxyz):
    """Return scipy's rotation of ``(w, x, y, z)`` rows."""
    q = np.atleast_2d(np.asarray(q_wxyz, dtype=float))
    return Rotation.from_quat(q[:, [1, 2, 3, 0]])


def expected_output(q_enu, frame, declination_deg):
    """Return the oracle: the frame's axes after magnetic north turned to true north."""
    to_true = Rotation.from_euler('z', -declination_deg, degrees=True)
    return Rotation.from_matrix(AXES_IN_ENU[frame]) * to_true * rotation(q_enu)


def angle_deg(a, b):
    """Angle of ``a * b^-1`` per row, deg."""
    return np.degrees((a * b.inv()).magnitude())


def wander(seed=3, duration_s=30.0, field=None, gyro_bias_deg_s=(0.0, 0.0, 0.0)):
    motion = motions.WanderMotion(tilt_amplitude_rad=math.radians(40.0),
                                  yaw_rate_rad_s=math.radians(20.0))
    errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians(gyro_bias_deg_s)))
    return simulator.simulate(motion, RATE_HZ, duration_s, errors, seed=seed, field=field)


class Rig:
    """A pipeline fed a simulated recording as device batches, its outputs decoded."""

    def __init__(self, settings=SETTINGS, **kwargs):
        self.imu, self.rpy, self.linear = [], [], []
        self.log = harness.ListLog()
        self.flow = SamplePipeline(
            DcmFilter(settings), Outputs(self.imu.append, self.rpy.append,
                                         linear_acceleration=self.linear.append),
            self.log, lambda: START_NS, frame_id='imu_link', **kwargs)
        self.imu_codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, 'imu_link')
        self.rpy_codec = cdr.StampedFloat64Codec(cdr.VECTOR3_STAMPED_FLOAT64_COUNT, 'imu_link')

    def feed(self, rec, start=0, stop=None, field=True):
        stop = len(rec) if stop is None else stop
        if field and rec.mag_t is not None:
            for k in range(start, stop):
                self.flow.field.take_device(START_NS + k, rec.mag_t[k].tolist())
                self._batch(rec, k, k + 1)
        else:
            self._batch(rec, start, stop)

    def _batch(self, rec, start, stop):
        t = rec.time_s[start:stop]
        self.flow.take_batch(t.tolist(), rec.gyro_rad_s[start:stop].tolist(),
                             rec.accel_m_s2[start:stop].tolist(),
                             [START_NS + round(v * 1e9) for v in t])

    def imu_fields(self):
        """Return the decoded ``imu/data`` payloads, one float tuple per message."""
        return [self.imu_codec.decode(data)[3] for data in self.imu]

    def orientations(self):
        """Return the published quaternions as ``(w, x, y, z)`` rows."""
        return np.array([[v[3], v[0], v[1], v[2]] for v in self.imu_fields()])

    def euler(self):
        return np.array([self.rpy_codec.decode(data)[3] for data in self.rpy])


def twin(rec, settings=SETTINGS, mag=True):
    """Run the filter alone on the same samples: the ENU, magnetic-north orientation."""
    f = DcmFilter(settings)
    return f.update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s, compiled=False,
                          mag=rec.mag_t if mag else None).quaternion_wxyz


# -- world frame and declination ---------------------------------------------------


def test_the_defaults_publish_the_filters_orientation_bit_for_bit():
    rec = wander(field=FIELD)
    rig = Rig()
    rig.feed(rec)
    f = DcmFilter(SETTINGS)
    expected_q, expected_rpy = [], []
    for g, a, dt, m in zip(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s, rec.mag_t):
        estimate = f.update(g.tolist(), a.tolist(), dt if expected_q else 0.0,
                            mag=m.tolist() if expected_q else None)
        expected_q.append(estimate.quaternion_wxyz)
        expected_rpy.append(estimate.euler_rad)
    assert rig.orientations().tolist() == [list(q) for q in expected_q]
    assert rig.euler().tolist() == [list(e) for e in expected_rpy]


@pytest.mark.parametrize('frame', list(world_frame.WorldFrame))
@pytest.mark.parametrize('declination_deg', [0.0, 7.5, -14.0])
def test_each_frame_and_declination_turn_the_published_orientation(frame, declination_deg):
    rec = wander(field=FIELD)
    rig = Rig()
    rig.flow.set_world_frame(frame, math.radians(declination_deg))
    rig.feed(rec, field=False)
    out = rotation(rig.orientations())
    expected = expected_output(twin(rec, mag=False), frame, declination_deg)
    assert np.max(angle_deg(out, expected)) < 1e-9
    # imu/rpy: the published orientation's z-y-x angles, as scipy reads them.
    yaw, pitch, roll = out.as_euler('ZYX').T
    euler = rig.euler()
    for got, expected in zip(euler.T, (roll, pitch, yaw)):
        assert np.allclose(np.angle(np.exp(1j * (got - expected))), 0.0, atol=1e-9)
    # Rates and specific force stay the sensor's: the same as with the defaults.
    plain = Rig()
    plain.feed(rec, field=False)
    for got, ref in zip(rig.imu_fields(), plain.imu_fields()):
        assert got[13:] == ref[13:]
    # The gravity-free acceleration is in the sensor frame: untouched.
    assert rig.linear == plain.linear


@pytest.mark.parametrize('frame', list(world_frame.WorldFrame))
def test_the_orientation_covariance_reads_the_same_in_every_frame(frame):
    """Roll and pitch share one variance: a turn about the vertical, or NED's swap, keeps it."""
    rig = Rig()
    covariance = np.diag([0.05 ** 2, 0.05 ** 2, 0.3 ** 2])
    turn = expected_output([1.0, 0.0, 0.0, 0.0], frame, 11.0).as_matrix()[0]
    assert np.allclose(turn @ covariance @ turn.T, covariance, rtol=0, atol=1e-15)
    rig.flow.set_world_frame(frame, math.radians(11.0))
    rig.feed(wander(duration_s=2.0), field=False)
    published = np.reshape(rig.imu_fields()[-1][4:13], (3, 3))
    assert published[0, 0] == published[1, 1] == 0.05 ** 2
    assert np.count_nonzero(published - np.diag(np.diag(published))) == 0


def test_a_board_facing_magnetic_north_heads_as_the_frame_says():
    """Level, x axis toward magnetic north: ENU yaw 90 deg, NED and NWU 0, then the declination."""
    rig = Rig(settings=FilterSettings(calibration_time=0.0, mag_gain=1.0))
    north, up = FIELD.earth_field_t()[1:]
    step_ns = round(NS / RATE_HZ)

    def sample(k, field=True):
        if field:
            # The x axis points north: the field's horizontal part is along x.
            rig.flow.field.take_device(START_NS + k * step_ns, [north, 0.0, up])
        rig.flow.take_batch([k / RATE_HZ], [[0.0, 0.0, 0.0]], [[0.0, 0.0, 9.80665]],
                            [START_NS + k * step_ns])

    for k in range(200):
        sample(k)
    assert math.degrees(rig.euler()[-1][2]) == pytest.approx(90.0, abs=0.01)
    k = 200
    for frame, declination_deg, expected_deg in (
            (world_frame.WorldFrame.NED, 0.0, 0.0), (world_frame.WorldFrame.NED, 10.0, 10.0),
            (world_frame.WorldFrame.NWU, 0.0, 0.0), (world_frame.WorldFrame.NWU, 10.0, -10.0),
            (world_frame.WorldFrame.ENU, -5.0, 95.0)):
        rig.flow.set_world_frame(frame, math.radians(declination_deg))
        sample(k, field=False)
        k += 1
        yaw = rotation(rig.orientations()[-1]).as_euler('ZYX', degrees=True)[0, 0]
        assert yaw == pytest.approx(expected_deg, abs=0.01), (frame, declination_deg)
        assert math.degrees(rig.euler()[-1][2]) == pytest.approx(expected_deg, abs=0.01)


# -- zeroing the heading -------------------------------------------------------------


def test_zero_heading_turns_only_yaw_and_the_six_axis_filter_goes_on_as_its_twin():
    rec = wander(gyro_bias_deg_s=(0.4, -0.3, 0.5))
    settings = FilterSettings()
    cut = 1500
    f = DcmFilter(settings)
    f.update_batch(rec.gyro_rad_s[:cut], rec.accel_m_s2[:cut], rec.dt_s[:cut], compiled=False)
    before = f.status
    q_before = rotation(f.quaternion_wxyz)
    yaw_before = q_before.as_euler('ZYX')[0, 0]
    f.zero_heading()
    after = f.status
    # Oracle: the same rotation turned about the world's vertical by -yaw.
    expected = Rotation.from_euler('z', -yaw_before) * q_before
    assert angle_deg(rotation(f.quaternion_wxyz), expected)[0] < 1e-9
    assert abs(rotation(f.quaternion_wxyz).as_euler('ZYX')[0, 0]) < 1e-12
    assert after.gyro_offset_rad_s == before.gyro_offset_rad_s
    assert after.integral == before.integral
    assert after.gyro_offset_sigma_rad_s == pytest.approx(before.gyro_offset_sigma_rad_s,
                                                          rel=1e-12)
    # From there on it is the unzeroed filter turned by the same angle: the tilt loop and
    # the offset estimator never saw the turn.
    rest = f.update_batch(rec.gyro_rad_s[cut:], rec.accel_m_s2[cut:], rec.dt_s[cut:],
                          compiled=False).quaternion_wxyz
    reference = twin(rec, settings, mag=False)[cut:]
    turned = Rotation.from_euler('z', -yaw_before) * rotation(reference)
    assert np.max(angle_deg(rotation(rest), turned)) < 1e-7


def test_zero_heading_with_a_field_holds_the_new_zero_against_a_gyro_drift():
    """The heading reference turns with the estimate: the field keeps the zeroed heading."""
    rec = wander(seed=5, duration_s=120.0, field=FIELD, gyro_bias_deg_s=(0.0, 0.0, 0.15))
    settings = FilterSettings(rest_detection=False, offset_in_motion=False)
    cut = 1000
    f = DcmFilter(settings)
    f.update_batch(rec.gyro_rad_s[:cut], rec.accel_m_s2[:cut], rec.dt_s[:cut],
                   mag=rec.mag_t[:cut])
    assert f.status.mag is MagStatus.USED
    yaw_before = rotation(f.quaternion_wxyz).as_euler('ZYX')[0, 0]
    assert abs(math.degrees(yaw_before)) > 10.0  # a turn worth testing
    f.zero_heading()
    rest = f.update_batch(rec.gyro_rad_s[cut:], rec.accel_m_s2[cut:], rec.dt_s[cut:],
                          mag=rec.mag_t[cut:]).quaternion_wxyz
    # The twin's magnetic heading turned by the zeroing, to rounding: the field still corrects.
    reference = twin(rec, settings)[cut:]
    turned = Rotation.from_euler('z', -yaw_before) * rotation(reference)
    assert np.max(angle_deg(rotation(rest), turned)) < 1e-6
    # And against the truth: the truth turned by the same angle, within the filter's own error.
    truth = Rotation.from_euler('z', -yaw_before) * rotation(rec.truth_wxyz[cut:])
    error = (rotation(rest) * truth.inv()).as_euler('ZYX', degrees=True)[:, 0]
    assert np.sqrt(np.mean(error[-3000:] ** 2)) < 3.0
    # Without the field the 0.15 deg/s about z drifts away.
    gyro_only = Rotation.from_euler('z', -yaw_before) * rotation(
        twin(rec, settings, mag=False)[cut:])
    drift = (gyro_only * truth.inv()).as_euler('ZYX', degrees=True)[:, 0]
    assert np.max(np.abs(drift)) > 10.0


def test_a_zero_before_the_first_field_is_kept_when_the_field_comes():
    rec = wander(seed=6, duration_s=20.0, field=FIELD)
    f = DcmFilter(FilterSettings(calibration_time=0.0, initial_heading=InitialHeading.MAGNETIC))
    f.update_batch(rec.gyro_rad_s[:300], rec.accel_m_s2[:300], rec.dt_s[:300])
    f.zero_heading()
    yaw_zeroed = rotation(f.quaternion_wxyz).as_euler('ZYX')[0, 0]
    f.update(rec.gyro_rad_s[300], rec.accel_m_s2[300], rec.dt_s[300], mag=rec.mag_t[300])
    assert f.status.mag is MagStatus.USED
    step = rotation(f.quaternion_wxyz).as_euler('ZYX')[0, 0] - yaw_zeroed
    assert abs(math.degrees(step)) < 0.5  # one sample's rotation, no jump to magnetic north
    # A reset forgets it: the next start is magnetic again.
    f.reset()
    f.update_batch(rec.gyro_rad_s[:301], rec.accel_m_s2[:301], rec.dt_s[:301],
                   mag=np.vstack([np.full((300, 3), np.nan), rec.mag_t[300:301]]))
    error = (rotation(f.quaternion_wxyz) * rotation(rec.truth_wxyz[300]).inv()).as_euler(
        'ZYX', degrees=True)[0, 0]
    assert abs(error) < 3.0


@pytest.mark.parametrize('frame, declination_deg, body', [
    (world_frame.WorldFrame.ENU, 0.0, False), (world_frame.WorldFrame.NED, 9.0, False),
    (world_frame.WorldFrame.NWU, -20.0, True)])
def test_the_pipeline_zeroes_the_published_yaw_in_its_frame(frame, declination_deg, body):
    from imu_dcm_fusion.core import mounting
    rec = wander(seed=7, duration_s=20.0, field=FIELD)
    kwargs = {'body_frame_id': 'base_link', 'mounting': mounting.Mounting(10.0, -5.0, 30.0)
              } if body else {}
    rig = Rig(settings=FilterSettings(calibration_time=0.0), **kwargs)
    rig.flow.set_world_frame(frame, math.radians(declination_deg))
    rig.feed(rec, stop=800)
    published = rig.euler()[-1]
    success, message = rig.flow.zero_heading()
    assert success, message
    assert f'{math.degrees(published[2]):.2f} deg' in message
    rig.feed(rec, start=800, stop=801)
    roll, pitch, yaw = rig.euler()[-1]
    # One sample later: yaw 0 up to that sample's turn; roll and pitch go on.
    assert abs(math.degrees(yaw)) < 0.5
    assert math.degrees(abs(roll - published[0])) < 0.5
    assert math.degrees(abs(pitch - published[1])) < 0.5
    if not body:
        out_yaw = rotation(rig.orientations()[-1]).as_euler('ZYX', degrees=True)[0, 0]
        assert abs(out_yaw) < 0.5


def test_zero_heading_is_refused_before_there_is_an_orientation():
    rig = Rig()
    success, message = rig.flow.zero_heading()
    assert not success and 'no orientation yet' in message


# -- the node's parameters and service, in this process ------------------------------


def make_node(context, *overrides):
    """Start the node in this process, topic source, with ``-p`` ``overrides``."""
    rclpy = pytest.importorskip('rclpy')
    from imu_dcm_fusion.ros.node import ImuDcmFusionNode
    args = ['embedded', '--ros-args']
    for override in ('source:=topic', "state_file:=''", 'compiled_step:=false') + overrides:
        args += ['-p', override]
    rclpy.init(context=context, domain_id=harness.session_domain_id(), args=args)
    return ImuDcmFusionNode(context=context, argv=args)


@pytest.fixture
def context():
    rclpy = pytest.importorskip('rclpy')
    context = rclpy.Context()
    yield context
    context.try_shutdown()


@pytest.fixture
def node(context):
    node = make_node(context, 'world_frame:=nwu', 'declination_deg:=3.0')
    yield node
    node.destroy_node()


@pytest.mark.parametrize('override, message', [
    ('world_frame:=xyz', "bad parameter world_frame (from -p world_frame:=xyz): world_frame "
     "must be one of enu, ned, nwu, got 'xyz'"),
    ('declination_deg:=200.0', 'declination_deg')])
def test_a_bad_frame_parameter_at_start_is_a_clear_error(context, override, message):
    from imu_dcm_fusion.ros.node import EXIT_BAD_PARAMETERS, StartupError
    with pytest.raises(StartupError) as raised:
        make_node(context, override)
    assert raised.value.exit_code == EXIT_BAD_PARAMETERS
    assert message in str(raised.value)


def test_the_node_takes_refuses_and_applies_the_frame_parameters(node):
    from rclpy.parameter import Parameter
    flow = node.pipeline
    start = rotation(flow.world_rotation_wxyz)
    assert angle_deg(start, expected_output([1.0, 0.0, 0.0, 0.0],
                                            world_frame.WorldFrame.NWU, 3.0))[0] < 1e-12
    for name, value, reason in (('world_frame', 'xyz', 'enu, ned, nwu'),
                                ('world_frame', 'NED ', 'enu, ned, nwu'),
                                ('declination_deg', 200.0, 'out of range')):
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and reason in result.reason, (value, result.reason)
    assert node.get_parameter('world_frame').value == 'nwu'
    assert node.get_parameter('declination_deg').value == 3.0
    assert angle_deg(rotation(flow.world_rotation_wxyz), start)[0] == 0.0
    assert all(r.successful for r in node.set_parameters([
        Parameter('world_frame', value='ned'), Parameter('declination_deg', value=-8.0)]))
    assert angle_deg(rotation(flow.world_rotation_wxyz), expected_output(
        [1.0, 0.0, 0.0, 0.0], world_frame.WorldFrame.NED, -8.0))[0] < 1e-12
    node.set_parameters([Parameter('world_frame', value='enu'),
                         Parameter('declination_deg', value=0.0)])
    assert flow.world_rotation_wxyz is None  # the defaults: nothing applied at all


def test_the_node_zero_heading_service_answers(node):
    from std_srvs.srv import Trigger
    response = node._on_zero_heading(Trigger.Request(), Trigger.Response())
    assert not response.success and 'no orientation yet' in response.message
    rec = wander(seed=8, duration_s=5.0)
    for t, g, a in zip(rec.time_s, rec.gyro_rad_s, rec.accel_m_s2):
        node.pipeline.take_batch([t], [g.tolist()], [a.tolist()], [START_NS + round(t * 1e9)])
    response = node._on_zero_heading(Trigger.Request(), Trigger.Response())
    assert response.success, response.message
    q = node.pipeline.filter.quaternion_wxyz
    out = rotation(node.pipeline.world_rotation_wxyz) * rotation(q)
    assert abs(out.as_euler('ZYX', degrees=True)[0, 0]) < 1e-9
