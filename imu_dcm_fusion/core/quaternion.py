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

"""Quaternion, direction cosine matrix and Euler-angle math of the paper.

Conventions, pinned here once for the whole package:

* A quaternion is ``[w, x, y, z]`` (scalar first), Hamilton product.
* An orientation quaternion ``q`` rotates body (sensor) vectors into the world
  frame: ``v_world = q ⊗ [0, v_body] ⊗ q*``.  The world frame is ENU, z up
  (REP 103).
* ``rotation_matrix(q)`` is that body->world matrix ``R``.  The paper's DCM
  (Eq. 5) is the world->body matrix, ``dcm(q) = R.T``.
* Euler angles are roll (about x), pitch (about y), yaw (about z) in rad, in
  the z-y-x composition of Eq. 4: ``q = Qz(yaw) ⊗ Qy(pitch) ⊗ Qx(roll)``.

Every function accepts a single quaternion of shape ``(4,)`` or a stack of
shape ``(..., 4)`` and is vectorised with NumPy.  The per-sample filter
kernel has its own scalar versions of the few operations it needs (see
``kernel.py``); these array versions serve everything else and the tests.

Reference: J.A. Barraza-Madrigal et al., "Instantaneous Position and
Orientation of the Body Segments as an Arbitrary Object in 3D Space by
Merging Gyroscope and Accelerometer Information", Rev. Mex. Ing. Biomed.,
2014.
"""

import numpy as np

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def multiply(qa, qb):
    """Hamilton product ``qa ⊗ qb`` (Eq. 3).

    Parameters
    ----------
    qa, qb : array_like, shape (..., 4)
        Quaternions ``[w, x, y, z]``; broadcast against each other.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        ``{a0 b0 - a·b, a × b + a0 b + b0 a}``.

    """
    qa = np.asarray(qa, dtype=float)
    qb = np.asarray(qb, dtype=float)
    a0, av = qa[..., :1], qa[..., 1:]
    b0, bv = qb[..., :1], qb[..., 1:]
    w = a0 * b0 - np.sum(av * bv, axis=-1, keepdims=True)
    v = np.cross(av, bv) + a0 * bv + b0 * av
    return np.concatenate([w, v], axis=-1)


def conjugate(q):
    """Return the conjugate ``[w, -x, -y, -z]`` (the inverse of a unit quaternion)."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def normalize(q):
    """Scale quaternions to unit norm (Eq. 9).

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        ``q / ||q||``.

    Raises
    ------
    ValueError
        If any quaternion has zero or non-finite norm.

    """
    q = np.asarray(q, dtype=float)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(norm)) or np.any(norm == 0.0):
        raise ValueError('cannot normalise a zero or non-finite quaternion')
    return q / norm


def rotation_matrix(q):
    """Body->world rotation matrix ``R`` of a unit quaternion.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``R`` with ``v_world = R @ v_body``; the transpose of Eq. 5.

    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = w * w + x * x - y * y - z * z
    r[..., 0, 1] = 2.0 * (x * y - w * z)
    r[..., 0, 2] = 2.0 * (x * z + w * y)
    r[..., 1, 0] = 2.0 * (x * y + w * z)
    r[..., 1, 1] = w * w - x * x + y * y - z * z
    r[..., 1, 2] = 2.0 * (y * z - w * x)
    r[..., 2, 0] = 2.0 * (x * z - w * y)
    r[..., 2, 1] = 2.0 * (y * z + w * x)
    r[..., 2, 2] = w * w - x * x - y * y + z * z
    return r


def dcm(q):
    """Direction cosine matrix of Eq. 5 (world->body).

    ``DCM = (q0^2 - q'q) I + 2 q q' - 2 q0 [q]x``, which expands to the
    transpose of :func:`rotation_matrix`.  Column 3, ``DCM @ [0, 0, 1]``, is
    the world z axis seen in the body frame: the predicted gravity direction
    of Eq. 12 (printed there as ``g * DCM``, a product that only gives this
    vector when read with the DCM acting on column vectors).

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)

    """
    return np.swapaxes(rotation_matrix(q), -1, -2)


def rotate(q, v):
    """Rotate body vectors into the world frame, ``R(q) v``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
    v : array_like, shape (..., 3)

    Returns
    -------
    numpy.ndarray, shape (..., 3)

    """
    return np.einsum('...ij,...j->...i', rotation_matrix(q), np.asarray(v, dtype=float))


def axis_quaternion(axis, angle_rad):
    """Quaternion of a rotation by ``angle_rad`` about a principal axis (Eq. 2).

    Parameters
    ----------
    axis : {0, 1, 2}
        x, y or z.
    angle_rad : array_like

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        ``[cos(angle/2), sin(angle/2) e_axis]``.

    """
    half = 0.5 * np.asarray(angle_rad, dtype=float)
    q = np.zeros(half.shape + (4,))
    q[..., 0] = np.cos(half)
    q[..., 1 + axis] = np.sin(half)
    return q


def from_euler(roll_rad, pitch_rad, yaw_rad):
    """Compose ``Q_comp = Qz(yaw) ⊗ Qy(pitch) ⊗ Qx(roll)`` in closed form (Eq. 4).

    Parameters
    ----------
    roll_rad, pitch_rad, yaw_rad : array_like
        Broadcast against each other.

    Returns
    -------
    numpy.ndarray, shape (..., 4)

    """
    cr, sr = np.cos(0.5 * np.asarray(roll_rad)), np.sin(0.5 * np.asarray(roll_rad))
    cp, sp = np.cos(0.5 * np.asarray(pitch_rad)), np.sin(0.5 * np.asarray(pitch_rad))
    cy, sy = np.cos(0.5 * np.asarray(yaw_rad)), np.sin(0.5 * np.asarray(yaw_rad))
    return np.stack([
        cy * cp * cr + sy * sp * sr,
        cy * cp * sr - sy * sp * cr,
        cy * sp * cr + sy * cp * sr,
        sy * cp * cr - cy * sp * sr,
    ], axis=-1)


def to_euler(q):
    """Roll, pitch and yaw from the DCM of a quaternion (Eq. 16).

    With ``D = dcm(q)`` (Eq. 5, 1-based indices as in the paper)::

        roll  = atan2(D23, D33)
        pitch = -asin(D13)
        yaw   = atan2(D12, D11)

    The paper prints ``pitch = asin(D13)``; with its own Eq. 5 that is the
    negative of the pitch of Eq. 4 (a pure pitch ``p`` gives ``D13 = -sin p``).
    The sign here makes this function the inverse of :func:`from_euler`.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``[roll, pitch, yaw]`` in rad; roll and yaw in [-pi, pi], pitch in
        [-pi/2, pi/2].

    """
    d = dcm(q)
    roll = np.arctan2(d[..., 1, 2], d[..., 2, 2])
    pitch = -np.arcsin(np.clip(d[..., 0, 2], -1.0, 1.0))
    yaw = np.arctan2(d[..., 0, 1], d[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def from_accelerometer(accel_m_s2):
    """Tilt quaternion (yaw 0) whose predicted gravity matches the accelerometer.

    Inverts Eq. 12 for roll and pitch with yaw set to zero, as the paper
    initialises the estimate from the first accelerometer sample.

    Parameters
    ----------
    accel_m_s2 : array_like, shape (..., 3)
        Specific force in the body frame (+g on z when lying flat).

    Returns
    -------
    numpy.ndarray, shape (..., 4)

    """
    a = np.asarray(accel_m_s2, dtype=float)
    roll = np.arctan2(a[..., 1], a[..., 2])
    pitch = np.arctan2(-a[..., 0], np.hypot(a[..., 1], a[..., 2]))
    return from_euler(roll, pitch, 0.0)


def from_rotation_vector(rotvec_rad):
    """Exact quaternion of a rotation vector (axis times angle).

    Parameters
    ----------
    rotvec_rad : array_like, shape (..., 3)

    Returns
    -------
    numpy.ndarray, shape (..., 4)

    """
    r = np.asarray(rotvec_rad, dtype=float)
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(x)/x written through sinc to stay exact at zero angle.
    scale = 0.5 * np.sinc(half / np.pi)
    return np.concatenate([np.cos(half), scale * r], axis=-1)


def to_rotation_vector(q):
    """Rotation vector (axis times angle, angle in [0, pi]) of a unit quaternion.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    numpy.ndarray, shape (..., 3)

    """
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0.0, -q, q)
    vec_norm = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(vec_norm, q[..., :1])
    scale = np.where(vec_norm > 1e-12, angle / np.where(vec_norm > 1e-12, vec_norm, 1.0), 2.0)
    return scale * q[..., 1:]
