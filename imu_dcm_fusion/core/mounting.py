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

"""How the sensor sits on the robot, and what the robot's body does because of it.

The mounting is the rotation ``R_bs`` from the body frame (``base_link``)
to the sensor frame, given as roll, pitch, yaw in degrees composed as the
paper's Eq. 4 (``Rz(yaw) Ry(pitch) Rx(roll)``), the same as the ``rpy`` of a
static transform from the body to the sensor: a vector in sensor axes is
``v_body = R_bs v_sensor``.  With the filter's sensor orientation ``q_ws``
(sensor to ENU), the body's is ``q_wb = q_ws ⊗ q_bs*``; rates and specific
force turn with ``R_bs``, covariances as ``R_bs C R_bs^T``.

Per-sample code: plain Python on tuples (no NumPy call per sample).
"""

import math

from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2
from imu_dcm_fusion.core.quaternion_scalar import (
    from_euler_zyx, multiply, rotate, rotation_matrix, tilt_rad)


def quaternion_from_rpy_deg(roll_deg, pitch_deg, yaw_deg):
    """Return ``(w, x, y, z)`` of ``Qz(yaw) ⊗ Qy(pitch) ⊗ Qx(roll)`` (Eq. 4), angles in deg."""
    return from_euler_zyx(math.radians(roll_deg), math.radians(pitch_deg), math.radians(yaw_deg))


def rotate_covariance(r, c):
    """Return ``R C R^T`` (row-major 9-tuples)."""
    rc = [sum(r[3 * i + k] * c[3 * k + j] for k in range(3)) for i in range(3) for j in range(3)]
    return tuple(sum(rc[3 * i + k] * r[3 * j + k] for k in range(3))
                 for i in range(3) for j in range(3))


def level_rpy_deg(accel_m_s2):
    """Roll and pitch (deg) of a sensor whose mean specific force at rest is ``accel_m_s2``.

    With the body level, gravity is the body's z axis; the sensor reads
    ``g (-sin p, sin r cos p, cos r cos p)`` for a mounting of roll ``r``
    and pitch ``p`` (any yaw: a turn about the vertical changes nothing).
    """
    roll_rad, pitch_rad = tilt_rad(*accel_m_s2)
    return math.degrees(roll_rad), math.degrees(pitch_rad)


class Mounting:
    """A fixed rotation from the body frame to the sensor frame.

    Parameters
    ----------
    roll_deg, pitch_deg, yaw_deg : float
        The rotation, composed as Eq. 4.

    Raises
    ------
    ValueError
        On a non-finite angle.

    """

    def __init__(self, roll_deg=0.0, pitch_deg=0.0, yaw_deg=0.0):
        if not all(map(math.isfinite, (roll_deg, pitch_deg, yaw_deg))):
            raise ValueError(f'mounting angles must be finite, got {roll_deg, pitch_deg, yaw_deg}')
        self.rpy_deg = (roll_deg, pitch_deg, yaw_deg)
        self.q_bs = quaternion_from_rpy_deg(roll_deg, pitch_deg, yaw_deg)
        w, x, y, z = self.q_bs
        self._q_sb = (w, -x, -y, -z)
        self.r_bs = rotation_matrix(self.q_bs)

    def body_orientation(self, q_ws):
        """Return the body's orientation ``q_wb = q_ws ⊗ q_bs*`` (``(w, x, y, z)``)."""
        return multiply(q_ws, self._q_sb)

    def to_body(self, v_sensor):
        """Return a sensor-frame vector (a rate, a specific force) in body axes."""
        return rotate(self.r_bs, *v_sensor)

    def covariance_to_body(self, c_sensor):
        """Return a sensor-frame 3x3 covariance (row-major) in body axes."""
        return rotate_covariance(self.r_bs, c_sensor)


def linear_acceleration(q_ws, accel_m_s2, gravity_m_s2=STANDARD_GRAVITY_M_S2):
    """Specific force minus gravity, in sensor axes: ``a - R_ws^T (0, 0, g)``.

    Parameters
    ----------
    q_ws : tuple
        The sensor's orientation ``(w, x, y, z)`` (sensor to ENU).
    accel_m_s2 : sequence of float
        The accelerometer reading (specific force), sensor axes.
    gravity_m_s2 : float

    """
    w, x, y, z = q_ws
    # The third row of R_ws (its z row) is ENU up in sensor axes.
    up = (2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z)
    return (accel_m_s2[0] - gravity_m_s2 * up[0], accel_m_s2[1] - gravity_m_s2 * up[1],
            accel_m_s2[2] - gravity_m_s2 * up[2])
