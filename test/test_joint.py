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

"""The joint core: settings, angle helpers against scipy, a simulated hinge, the pendulum."""

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import require_data
from imu_dcm_fusion.core import joint, metrics, motions, quaternion, simulator
from imu_dcm_fusion.core.relative_heading import RelativeHeading
from imu_dcm_fusion.offline import joint_angles, recording_csv

MOUNT_PROX = tuple(quaternion.from_euler(0.4, -0.3, 1.2))
MOUNT_DIST = tuple(quaternion.from_euler(-0.5, 0.2, -2.0))
OFFSET_RAD_S = math.radians(2.0)


def to_scipy(q_wxyz):
    return Rotation.from_quat(np.roll(q_wxyz, -1, axis=-1))


def angle_deg(u, v):
    return math.degrees(math.acos(min(1.0, abs(float(np.dot(u, v))))))


def simulate_pair(hinge, rate_hz, duration_s, offsets=True):
    """Two chips on the hinge, each with its own 2 deg/s offsets and noise."""
    o = OFFSET_RAD_S if offsets else 0.0
    prox = simulator.simulate(hinge.proximal_sensor(), rate_hz, duration_s,
                              simulator.SensorErrors(gyro_bias_rad_s=(o, -o, o)), seed=1)
    dist = simulator.simulate(hinge.distal_sensor(), rate_hz, duration_s,
                              simulator.SensorErrors(gyro_bias_rad_s=(-o, o, o)), seed=2)
    return prox, dist


def filter_heading_offsets_rad(rec):
    """Heading of a filter's world against the true one (the part of the error about z)."""
    q, _ = joint_angles.filter_segment(rec)
    return quaternion.to_euler(quaternion.multiply(q, quaternion.conjugate(rec.truth_wxyz)))[:, 2]


@pytest.mark.parametrize('changes', [
    {'joint_type': 'ball'}, {'output': 'twisted'}, {'axis_prox': (0, 0, 1)},
    {'axis_prox': (0, 0, 0), 'axis_dist': (0, 0, 1)}, {'axis_window_s': -1.0},
    {'heading_sigma_rad': float('nan')}, {'axis_min_quality': True},
    {'axis_min_motion_s': 30.0, 'axis_window_s': 10.0},
])
def test_settings_refuse_bad_values_with_a_reason(changes):
    with pytest.raises(ValueError, match='must'):
        joint.JointSettings(**changes)


def test_given_axes_are_normalised():
    s = joint.JointSettings(axis_prox=(0, 0, 2), axis_dist=(0, 3, 0))
    assert s.axis_prox == (0.0, 0.0, 1.0) and s.axis_dist == (0.0, 1.0, 0.0)


def test_twist_angle_is_the_rotation_about_the_axis_under_any_perpendicular_swing():
    rng = np.random.default_rng(3)
    for _ in range(50):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(-3.0, 3.0)
        perpendicular = np.cross(axis, rng.normal(size=3))
        perpendicular *= rng.uniform(0.0, 1.0) / np.linalg.norm(perpendicular)
        swing = Rotation.from_rotvec(perpendicular)
        q = (swing * Rotation.from_rotvec(angle * axis)).as_quat()
        assert joint.twist_angle_rad(np.roll(q, 1), axis) == pytest.approx(angle, abs=1e-9)


def test_isb_angles_are_scipys_intrinsic_zxy():
    rng = np.random.default_rng(4)
    angles = rng.uniform([-3.0, -1.4, -3.0], [3.0, 1.4, 3.0], (40, 3))
    q = np.roll(Rotation.from_euler('ZXY', angles).as_quat(), 1, axis=1)
    np.testing.assert_allclose(joint.isb_angles_rad(q), angles, atol=1e-9)


def test_shortest_arc_takes_one_vector_onto_the_other():
    rng = np.random.default_rng(5)
    for a, b in list(rng.normal(size=(20, 2, 3))) + [np.array([[0, 0, 1.0], [0, 0, -1.0]])]:
        a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
        q = joint.shortest_arc_wxyz(a, b)
        np.testing.assert_allclose(to_scipy(q).apply(a), b, atol=1e-9)


def test_relative_heading_holds_while_the_axis_is_vertical_and_recovers_after():
    heading = RelativeHeading(math.radians(2.0), 1.0, math.radians(0.05), math.radians(0.05),
                              math.sin(math.radians(15.0)), math.radians(5.0))
    delta = 0.7
    prox = np.array([1.0, 0.0, 0.0])
    dist = Rotation.from_euler('z', -delta).apply(prox)
    for t in np.arange(0.0, 30.0, 0.01):
        heading.update(t, prox, dist)
    assert heading.heading_rad == pytest.approx(delta, abs=math.radians(0.2))
    sigma_tracking = heading.sigma_rad
    for t in np.arange(30.0, 60.0, 0.01):
        heading.update(t, (0.01, 0.0, 1.0), (0.0, -0.01, 1.0))
        assert heading.held
    assert heading.heading_rad == pytest.approx(delta, abs=math.radians(1.0))
    assert heading.sigma_rad > sigma_tracking
    moved = delta + 0.2
    dist = Rotation.from_euler('z', -moved).apply(prox)
    for t in np.arange(60.0, 80.0, 0.01):
        heading.update(t, prox, dist)
    assert not heading.held
    assert heading.heading_rad == pytest.approx(moved, abs=math.radians(0.5))


@pytest.fixture(scope='module')
def ten_minutes():
    """Simulate a hinge on a wandering segment, two chips with 2 deg/s offsets, 10 min at 50 Hz."""
    hinge = motions.HingeMotion(q_mount_prox_wxyz=MOUNT_PROX, q_mount_dist_wxyz=MOUNT_DIST)
    prox, dist = simulate_pair(hinge, 50.0, 600.0)
    out, estimator = joint_angles.joint_angles(prox, dist)
    return hinge, prox, dist, out, estimator


def test_nothing_comes_out_and_no_reference_is_taken_before_the_relative_heading():
    def wxyz(x_deg, z_deg=0.0):
        xyzw = Rotation.from_euler('XZ', (x_deg, z_deg), degrees=True).as_quat()
        return tuple(xyzw[[3, 0, 1, 2]])

    # A given axis, vertical in both worlds: the hinge constraint says nothing of the heading.
    estimator = joint.JointEstimator(joint.JointSettings(axis_prox=(0.0, 0.0, 1.0),
                                                         axis_dist=(0.0, 0.0, 1.0)))
    estimator.set_reference()
    still, gravity = (0.0, 0.0, 0.0), (0.0, 0.0, 9.81)
    for k in range(5):  # upright, the hinge at 30 deg
        estimate = estimator.update(0.01 * k, wxyz(0.0), still, gravity, wxyz(0.0, 30.0), still,
                                    gravity)
        assert not np.any(np.isfinite(estimate.q_rel_wxyz + estimate.q_rel_free_wxyz))
        assert math.isnan(estimate.hinge_angle_rad) and math.isnan(estimate.heading_rad)
        assert estimate.status.heading_state == 'unknown' and not estimate.status.reference_set
    # Both segments tipped over together, the hinge at 60 deg: the axis is horizontal, delta is
    # 0, and the reference is this pose, the first with a heading (not the 30 deg before it).
    estimate = estimator.update(0.05, wxyz(90.0), still, gravity, wxyz(90.0, 60.0), still,
                                gravity)
    assert estimate.status.reference_set and estimate.status.heading_state == 'tracking'
    assert estimate.heading_rad == pytest.approx(0.0, abs=1e-9)
    assert estimate.hinge_angle_rad == pytest.approx(0.0, abs=1e-9)
    expected = Rotation.from_euler('z', 60.0, degrees=True)
    got = Rotation.from_quat(np.asarray(estimate.q_rel_wxyz)[[1, 2, 3, 0]])
    assert (expected.inv() * got).magnitude() < 1e-9


def test_axis_is_within_2_deg_after_30_s_of_motion(ten_minutes):
    hinge, prox, _, out, _ = ten_minutes
    i = np.searchsorted(prox.time_s, 30.0)
    assert angle_deg(out['axis_prox'][i], hinge.axis_prox_sensor) < 2.0
    assert angle_deg(out['axis_dist'][i], hinge.axis_dist_sensor) < 2.0
    # One line pointing the same way in both frames.
    assert (np.dot(out['axis_prox'][i], hinge.axis_prox_sensor)
            * np.dot(out['axis_dist'][i], hinge.axis_dist_sensor)) > 0.0


def test_relative_heading_does_not_drift_with_2_deg_s_offsets(ten_minutes):
    _, prox, dist, out, estimator = ten_minutes
    true_delta = metrics.wrap_angle_rad(filter_heading_offsets_rad(prox)
                                        - filter_heading_offsets_rad(dist))
    error_deg = np.degrees(np.abs(metrics.wrap_angle_rad(out['heading_rad'] - true_delta)))
    t = prox.time_s
    # The two filters' worlds do turn apart: without the joint the relative heading drifts.
    assert np.ptp(np.unwrap(true_delta[t > 30.0])) > math.radians(5.0)
    assert error_deg[t >= 590.0].max() < 1.0
    assert estimator.status().heading_state == 'tracking'


def test_relative_orientation_and_hinge_angle_match_scipy(ten_minutes):
    hinge, prox, dist, out, _ = ten_minutes
    q_est = np.stack([out[c] for c in ('qw', 'qx', 'qy', 'qz')], axis=1)
    scored = prox.time_s >= 60.0
    true_rel = to_scipy(prox.truth_wxyz[scored]).inv() * to_scipy(dist.truth_wxyz[scored])
    error = (to_scipy(q_est[scored]).inv() * true_rel).magnitude()
    assert np.degrees(np.sqrt(np.mean(error ** 2))) < 1.0
    sign = np.sign(out['axis_prox'][scored] @ hinge.axis_prox_sensor)
    angle_error = metrics.wrap_angle_rad(sign * out['hinge_angle_rad'][scored]
                                         - hinge.angle_rad(prox.time_s[scored]))
    angle_error -= np.mean(angle_error)
    assert np.degrees(np.sqrt(np.mean(angle_error ** 2))) < 1.0


class PlanarSwing:
    """The proximal segment swinging about body y, smoothly (a rate step is an impulse)."""

    def orientation(self, t_s):
        angle = math.radians(35.0) * np.sin(2.0 * np.pi * np.asarray(t_s) / 1.7)
        return quaternion.axis_quaternion(1, angle)

    def moving(self, t_s):
        return np.ones(len(t_s), dtype=bool)


def test_planar_swing_gets_the_relative_sign_from_the_joint_centre():
    # The case a gyro-only estimate cannot tell: both segments swing about parallel horizontal
    # axes, and -j2 with the heading half a turn away fits the gyros exactly as well.
    hinge = motions.HingeMotion(proximal=PlanarSwing(), angle_period_s=1.3,
                                q_mount_prox_wxyz=MOUNT_PROX, q_mount_dist_wxyz=MOUNT_DIST)
    prox, dist = simulate_pair(hinge, 50.0, 60.0)
    out, estimator = joint_angles.joint_angles(prox, dist)
    assert estimator.status().axis_state == 'estimated'
    assert (np.dot(out['axis_prox'][-1], hinge.axis_prox_sensor)
            * np.dot(out['axis_dist'][-1], hinge.axis_dist_sensor)) > 0.0
    assert angle_deg(out['axis_prox'][-1], hinge.axis_prox_sensor) < 2.0
    assert angle_deg(out['axis_dist'][-1], hinge.axis_dist_sensor) < 2.0
    q_est = np.stack([out[c] for c in ('qw', 'qx', 'qy', 'qz')], axis=1)
    late = prox.time_s >= 30.0
    true_rel = to_scipy(prox.truth_wxyz[late]).inv() * to_scipy(dist.truth_wxyz[late])
    error_deg = np.degrees((to_scipy(q_est[late]).inv() * true_rel).magnitude())
    assert np.sqrt(np.mean(error_deg ** 2)) < 2.0


def test_axis_is_refused_when_the_joint_does_not_move():
    rigid = motions.HingeMotion(angle_amplitude_rad=0.0, q_mount_prox_wxyz=MOUNT_PROX,
                                q_mount_dist_wxyz=MOUNT_DIST)
    prox, dist = simulate_pair(rigid, 50.0, 20.0, offsets=False)
    out, estimator = joint_angles.joint_angles(prox, dist)
    status = estimator.status()
    assert status.axis_state == 'refused'
    assert 'did not move' in status.axis_reason
    assert np.all(np.isnan(out['hinge_angle_rad']))


def test_joint_held_still_keeps_the_heading_and_recovers():
    hinge = motions.HingeMotion(still=((40.0, 100.0),), q_mount_prox_wxyz=MOUNT_PROX,
                                q_mount_dist_wxyz=MOUNT_DIST)
    prox, dist = simulate_pair(hinge, 50.0, 140.0)
    out, _ = joint_angles.joint_angles(prox, dist)
    q_est = np.stack([out[c] for c in ('qw', 'qx', 'qy', 'qz')], axis=1)
    # No output until the axis and with it the relative heading are known; long before the hold.
    known = np.all(np.isfinite(q_est), axis=1)
    assert known[prox.time_s >= 10.0].all() and not known[0]
    true_rel = to_scipy(prox.truth_wxyz[known]).inv() * to_scipy(dist.truth_wxyz[known])
    error_deg = np.degrees((to_scipy(q_est[known]).inv() * true_rel).magnitude())
    t = prox.time_s[known]
    # The filters' tilt errors in the swings come and go; the heading must not run away.
    assert metrics.rmse(error_deg, (t >= 40.0) & (t < 100.0)) < 2.0
    assert metrics.rmse(error_deg, t >= 110.0) < 2.0


def test_update_gives_what_update_batch_gives():
    hinge = motions.HingeMotion(q_mount_prox_wxyz=MOUNT_PROX, q_mount_dist_wxyz=MOUNT_DIST)
    prox, dist = simulate_pair(hinge, 50.0, 8.0)
    q_p, g_p = joint_angles.filter_segment(prox)
    q_d, g_d = joint_angles.filter_segment(dist)
    batch = joint.JointEstimator().update_batch(prox.time_s, q_p, g_p, prox.accel_m_s2, q_d,
                                                g_d, dist.accel_m_s2)
    one = joint.JointEstimator()
    for i in range(len(prox)):
        estimate = one.update(prox.time_s[i], q_p[i], g_p[i], prox.accel_m_s2[i], q_d[i],
                              g_d[i], dist.accel_m_s2[i])
    np.testing.assert_allclose(estimate.q_rel_wxyz, batch[0][-1], atol=1e-12)
    assert estimate.hinge_angle_rad == pytest.approx(batch[2][-1], abs=1e-12)
    assert estimate.status == batch[-1]


PENDULUM_PAIRS = [('Test03_Trial1', 'seg1', 'seg2'), ('Test04_Trial2', 'seg2', 'seg3'),
                  ('Test08_Trial3', 'seg1', 'seg2')]


@pytest.mark.parametrize('trial, proximal, distal', PENDULUM_PAIRS)
def test_pendulum_pair_relative_orientation_and_hinge_angle(trial, proximal, distal):
    folder = require_data('joints') / trial
    prox = recording_csv.read_csv(folder / f'{proximal}.csv.gz')
    dist = recording_csv.read_csv(folder / f'{distal}.csv.gz')
    out, estimator = joint_angles.joint_angles(prox, dist)
    errors = joint_angles.score(prox, dist, out)
    assert estimator.status().axis_state == 'estimated'
    assert errors['samples_without_axis'] == 0
    # The mean targets are 3.5 and 1.0 deg; the truth is good to 1-3 deg.
    assert errors['relative_rmse_deg'] < 3.5
    assert errors['hinge_rmse_deg'] < 1.3
    meta = json.loads((folder / 'meta.json').read_text())
    truth = next(j for j in meta['joints'] if j['proximal'] == proximal)
    # The sign: the estimated axes point the same way along the truth's principal axes.
    assert (np.dot(out['axis_prox'][-1], truth['axis_prox'])
            * np.dot(out['axis_dist'][-1], truth['axis_dist'])) > 0.0


def test_cli_writes_one_row_per_proximal_sample(tmp_path):
    hinge = motions.HingeMotion(q_mount_prox_wxyz=MOUNT_PROX, q_mount_dist_wxyz=MOUNT_DIST)
    prox, dist = simulate_pair(hinge, 50.0, 15.0)
    recording_csv.write_csv(prox, tmp_path / 'prox.csv')
    recording_csv.write_csv(dist, tmp_path / 'dist.csv')
    from imu_dcm_fusion import cli
    code = cli.main(['joint-angles', str(tmp_path / 'prox.csv'), str(tmp_path / 'dist.csv'),
                     str(tmp_path / 'out.csv'), '--reference-time', '12', '--json'])
    assert code == 0
    table = np.genfromtxt(tmp_path / 'out.csv', delimiter=',', names=True)
    assert table.dtype.names == joint_angles.COLUMNS
    np.testing.assert_allclose(table['time'], prox.time_s)
    after = table['time'] >= 12.0
    assert table['hinge_angle_rad'][after][0] == pytest.approx(0.0, abs=1e-6)
    assert np.all(np.isfinite(table['flexion_rad'][after]))
    assert np.all(np.isnan(table['flexion_rad'][~after]))


def test_hinge_motion_truth_is_a_rotation_about_the_axis_with_rigid_body_accelerations():
    hinge = motions.HingeMotion(proximal=motions.StaticMotion(0.3, -0.2, 1.0),
                                q_mount_prox_wxyz=MOUNT_PROX, q_mount_dist_wxyz=MOUNT_DIST)
    t = np.linspace(0.0, 5.0, 200)
    prox = to_scipy(hinge.proximal_sensor().orientation(t))
    dist = to_scipy(hinge.distal_sensor().orientation(t))
    relative = (prox.inv() * dist).as_quat()
    np.testing.assert_allclose(
        joint.twist_angle_rad(np.roll(relative, 1, axis=1), hinge.axis_prox_sensor)
        - joint.twist_angle_rad(np.roll(relative[0], 1), hinge.axis_prox_sensor),
        hinge.angle_rad(t) - hinge.angle_rad(t[:1]), atol=1e-9)
    np.testing.assert_allclose((prox.inv() * dist).apply(hinge.axis_dist_sensor),
                               np.tile(hinge.axis_prox_sensor, (len(t), 1)), atol=1e-9)
    # Proximal segment at rest: the distal sensor goes round the fixed joint centre.
    w = 2.0 * np.pi / hinge.angle_period_s
    rate = hinge.angle_amplitude_rad * w * np.cos(w * t)
    rate_dot = -hinge.angle_amplitude_rad * w ** 2 * np.sin(w * t)
    body = to_scipy(hinge.body_orientations(t)[1])
    axis_world = to_scipy(hinge.body_orientations(t)[0]).apply(hinge.axis_body)
    lever = body.apply(hinge.sensor_dist_m)
    expected = (np.cross(rate_dot[:, None] * axis_world, lever)
                + np.cross(rate[:, None] * axis_world,
                           np.cross(rate[:, None] * axis_world, lever)))
    np.testing.assert_allclose(hinge.distal_sensor().linear_acceleration(t), expected,
                               atol=1e-4)
    np.testing.assert_allclose(hinge.proximal_sensor().linear_acceleration(t), 0.0, atol=1e-6)
