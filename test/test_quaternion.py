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

"""Quaternion, DCM and Euler math against scipy's Rotation as the oracle."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.core import kernel, quaternion, quaternion_scalar

N = 5000


@pytest.fixture
def rng():
    return np.random.default_rng(20260101)


def random_quaternions(rng, n=N):
    """Return unit quaternions [w, x, y, z] with w of either sign."""
    return quaternion.normalize(rng.normal(size=(n, 4)))


def to_scipy(q):
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def from_scipy(rotation):
    return rotation.as_quat()[..., [3, 0, 1, 2]]


def same_rotation(qa, qb, atol=1e-12):
    """Assert that quaternions are equal up to sign (q and -q are one rotation)."""
    dots = np.abs(np.sum(qa * qb, axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=atol)


def test_product_is_hamilton_composition(rng):
    qa, qb = random_quaternions(rng), random_quaternions(rng)
    expected = from_scipy(to_scipy(qa) * to_scipy(qb))
    same_rotation(quaternion.multiply(qa, qb), expected)


def test_rotation_matrix_is_body_to_world(rng):
    q = random_quaternions(rng)
    np.testing.assert_allclose(quaternion.rotation_matrix(q), to_scipy(q).as_matrix(),
                               atol=1e-12)
    v = rng.normal(size=(N, 3))
    np.testing.assert_allclose(quaternion.rotate(q, v), to_scipy(q).apply(v), atol=1e-12)


def test_dcm_of_eq5_is_world_to_body(rng):
    q = random_quaternions(rng)
    d = quaternion.dcm(q)
    np.testing.assert_allclose(d, to_scipy(q).inv().as_matrix(), atol=1e-12)
    # Eq. 5 in its compact form: (q0^2 - q'q) I + 2 q q' - 2 q0 [q]x.
    q0, qv = q[:, 0], q[:, 1:]
    skew = np.zeros((N, 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -qv[:, 2], qv[:, 1], -qv[:, 0]
    skew -= np.swapaxes(skew, 1, 2)
    compact = ((q0 ** 2 - np.sum(qv * qv, axis=1))[:, None, None] * np.eye(3)
               + 2.0 * qv[:, :, None] * qv[:, None, :] - 2.0 * q0[:, None, None] * skew)
    np.testing.assert_allclose(d, compact, atol=1e-12)


def test_eq4_composition_equals_three_axis_rotations(rng):
    roll = rng.uniform(-np.pi, np.pi, N)
    pitch = rng.uniform(-np.pi / 2, np.pi / 2, N)
    yaw = rng.uniform(-np.pi, np.pi, N)
    closed_form = quaternion.from_euler(roll, pitch, yaw)
    product = quaternion.multiply(
        quaternion.multiply(quaternion.axis_quaternion(2, yaw),
                            quaternion.axis_quaternion(1, pitch)),
        quaternion.axis_quaternion(0, roll))
    np.testing.assert_allclose(closed_form, product, atol=1e-12)
    expected = Rotation.from_euler('ZYX', np.stack([yaw, pitch, roll], axis=1))
    same_rotation(closed_form, from_scipy(expected))


def test_euler_eq16_matches_scipy_and_round_trips(rng):
    q = random_quaternions(rng)
    yaw_pitch_roll = to_scipy(q).as_euler('ZYX')
    rpy = quaternion.to_euler(q)
    np.testing.assert_allclose(rpy, yaw_pitch_roll[:, ::-1], atol=1e-9)
    same_rotation(quaternion.from_euler(*rpy.T), q, atol=1e-12)


def test_scalar_euler_of_the_kernel_matches_the_array_version(rng):
    q = random_quaternions(rng, 500)
    scalar = np.array([kernel.euler(list(row)) for row in q])
    np.testing.assert_allclose(scalar, quaternion.to_euler(q), atol=1e-12)


def test_scalar_closed_forms_match_scipy(rng):
    """The per-sample forms shared by the kernel and the mounting, one sample at a time."""
    for a, b in random_quaternions(rng, 200).reshape(100, 2, 4):
        product = quaternion_scalar.multiply(tuple(a), tuple(b))
        same_rotation(np.array(product), from_scipy(to_scipy(a) * to_scipy(b)), atol=1e-12)
        r = np.reshape(quaternion_scalar.rotation_matrix(tuple(a)), (3, 3))
        np.testing.assert_allclose(r, to_scipy(a).as_matrix(), atol=1e-12)
        v = rng.normal(size=3)
        np.testing.assert_allclose(quaternion_scalar.rotate(tuple(r.ravel()), *v),
                                   to_scipy(a).apply(v), atol=1e-12)
        np.testing.assert_allclose(quaternion_scalar.rotate_back(tuple(r.ravel()), *v),
                                   to_scipy(a).inv().apply(v), atol=1e-12)
        yaw, pitch, roll = to_scipy(a).as_euler('ZYX')
        np.testing.assert_allclose(quaternion_scalar.euler_zyx(tuple(a)), (roll, pitch, yaw),
                                   atol=1e-9)
        same_rotation(np.array(quaternion_scalar.from_euler_zyx(roll, pitch, yaw)), a,
                      atol=1e-12)
        rotvec = to_scipy(a).as_rotvec()
        np.testing.assert_allclose(quaternion_scalar.to_rotation_vector(tuple(a)), rotvec,
                                   atol=1e-9)
        same_rotation(np.array(quaternion_scalar.from_rotation_vector(*rotvec)), a, atol=1e-12)


def test_scalar_tilt_turns_the_measured_gravity_up(rng):
    for accel in rng.normal(size=(100, 3)) * 9.81:
        roll, pitch = quaternion_scalar.tilt_rad(*accel)
        q = np.array(quaternion_scalar.from_euler_zyx(roll, pitch, rng.uniform(-3, 3)))
        np.testing.assert_allclose(to_scipy(q).apply(accel / np.linalg.norm(accel)),
                                   (0.0, 0.0, 1.0), atol=1e-12)


def test_tilt_from_accelerometer_predicts_the_measured_gravity(rng):
    accel = rng.normal(size=(N, 3)) * 9.81
    q = quaternion.from_accelerometer(accel)
    predicted_up = quaternion.dcm(q)[:, :, 2]
    np.testing.assert_allclose(predicted_up, accel / np.linalg.norm(accel, axis=1)[:, None],
                               atol=1e-12)
    np.testing.assert_allclose(quaternion.to_euler(q)[:, 2], 0.0, atol=1e-12)


def test_rotation_vector_conversions_match_scipy(rng):
    axis = rng.normal(size=(N, 3))
    rotvec = axis / np.linalg.norm(axis, axis=1)[:, None] * rng.uniform(0.0, 3.1, (N, 1))
    rotvec[:10] *= 1e-9
    q = quaternion.from_rotation_vector(rotvec)
    same_rotation(q, from_scipy(Rotation.from_rotvec(rotvec)))
    np.testing.assert_allclose(quaternion.to_rotation_vector(q), rotvec, atol=1e-9)


def test_normalize_rejects_zero():
    with pytest.raises(ValueError):
        quaternion.normalize([0.0, 0.0, 0.0, 0.0])


def test_kernel_increment_paths_match_exact_rotation(rng):
    """Q_comp (Eq. 4) is the exact z-y-x rotation; Q_imp (Eq. 8) is first order."""
    q = random_quaternions(rng, 200)
    sigma = rng.normal(size=(200, 3)) * 0.01
    for path in (kernel.IMP, kernel.COMP):
        params = [0.0] * kernel.N_PARAMS
        params[kernel.P_DCM_PATH] = path
        for qi, si in zip(q, sigma):
            state = kernel.initial_state()
            state[:4] = list(qi)
            kernel._integrate(state, si[0], si[1], si[2], path)
            if path == kernel.COMP:
                increment = Rotation.from_euler('ZYX', si[::-1])
                same_rotation(np.array(state[:4]), from_scipy(to_scipy(qi) * increment))
            else:
                increment = Rotation.from_rotvec(si)
                # First-order: error of order |sigma|^3 on a unit quaternion.
                same_rotation(np.array(state[:4]), from_scipy(to_scipy(qi) * increment),
                              atol=1e-7)
