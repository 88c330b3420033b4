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

"""Quaternion closed forms on single values: the per-sample twin of :mod:`quaternion`.

:mod:`imu_dcm_fusion.core.quaternion` works on arrays of samples; these
functions take one quaternion ``(w, x, y, z)`` as a tuple and plain floats,
so that both the filter's step (:mod:`imu_dcm_fusion.core.kernel`, plain
Python or compiled by numba) and the per-message mounting
(:mod:`imu_dcm_fusion.core.mounting`) and the stream pairing
(:mod:`imu_dcm_fusion.core.pairing`) use one written form of each formula;
on a single quaternion the array functions cost some 50 times more.
The conventions are those of :mod:`quaternion`: Hamilton product,
body->world rotation, z-y-x Euler angles (Eq. 4) and ``pitch =
-asin(DCM13)`` (Eq. 16).  Each expression is written the way the kernel's
results were first computed, so that they stay bit for bit the same.
"""

import math

from imu_dcm_fusion.core.jitable import jitable as _jitable


@_jitable
def from_euler_zyx(roll_rad, pitch_rad, yaw_rad):
    """Return ``Qz(yaw) ⊗ Qy(pitch) ⊗ Qx(roll)`` (Eq. 4) as ``(w, x, y, z)``."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr)


@_jitable
def euler_zyx(q):
    """Return roll, pitch, yaw (rad) of a unit ``(w, x, y, z)`` from its DCM (Eq. 16)."""
    w, x, y, z = q
    d13 = 2.0 * (x * z - w * y)
    roll = math.atan2(2.0 * (y * z + w * x), w * w - x * x - y * y + z * z)
    pitch = -math.asin(max(-1.0, min(1.0, d13)))
    yaw = math.atan2(2.0 * (x * y + w * z), w * w + x * x - y * y - z * z)
    return roll, pitch, yaw


@_jitable
def multiply(a, b):
    """Return the Hamilton product ``a ⊗ b`` of two ``(w, x, y, z)`` (Eq. 3)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


@_jitable
def rotation_matrix(q):
    """Return the body->world ``R`` of a unit ``(w, x, y, z)``, row-major (9 floats)."""
    w, x, y, z = q
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    return (ww + xx - yy - zz, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), ww - xx + yy - zz, 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), ww - xx - yy + zz)


@_jitable
def rotate(r, vx, vy, vz):
    """Return ``R v`` (a body vector in the world frame) for a row-major ``R``."""
    return (r[0] * vx + r[1] * vy + r[2] * vz,
            r[3] * vx + r[4] * vy + r[5] * vz,
            r[6] * vx + r[7] * vy + r[8] * vz)


@_jitable
def rotate_back(r, vx, vy, vz):
    """Return ``R^T v`` (a world vector in the body frame, DCM v, Eq. 5) for a row-major ``R``."""
    return (r[0] * vx + r[3] * vy + r[6] * vz,
            r[1] * vx + r[4] * vy + r[7] * vz,
            r[2] * vx + r[5] * vy + r[8] * vz)


@_jitable
def tilt_rad(ax, ay, az):
    """Return roll and pitch (rad) at which gravity reads as the specific force ``a`` (Eq. 11).

    With yaw free, ``a`` along the body's up is
    ``|a| (-sin p, sin r cos p, cos r cos p)``.
    """
    return math.atan2(ay, az), math.atan2(-ax, math.sqrt(ay * ay + az * az))


@_jitable
def from_rotation_vector(rx, ry, rz):
    """Return the quaternion of a rotation vector (axis times angle, rad)."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    # sin(angle / 2) / angle, by its series where the quotient loses digits.
    scale = math.sin(0.5 * angle) / angle if angle > 1e-6 else 0.5 - angle * angle / 48.0
    return (math.cos(0.5 * angle), scale * rx, scale * ry, scale * rz)


@_jitable
def to_rotation_vector(q):
    """Return the rotation vector (angle in [0, pi]) of a unit ``(w, x, y, z)``."""
    w, x, y, z = q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])
    norm = math.sqrt(x * x + y * y + z * z)
    scale = 2.0 * math.atan2(norm, w) / norm if norm > 1e-12 else 2.0
    return scale * x, scale * y, scale * z
