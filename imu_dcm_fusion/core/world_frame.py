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

"""The published orientation's world frame and true north: conversions of the output.

The filter works in ENU (x east, y north, z up: REP 103), with north the
magnetic north of the field it is given.  Users ask for other conventions:

* ``world_frame``: ``enu`` (REP 103, the default), ``ned`` (x north, y east,
  z down: aviation, PX4) or ``nwu`` (x north, y west, z up: some robots).
  Only the world frame changes; the body frame stays the sensor's (its rates
  and specific force are published as they are).
* ``declination_deg``: the magnetic declination, east of true north
  positive; the output's north is then true north.  A magnetic north that
  points ``D`` east of true north is a turn of ``-D`` about the vertical
  (counter-clockwise seen from above is positive in ENU).

Both are one rotation ``C`` applied on the left of the body->ENU quaternion:
``q_out = C ⊗ Qz(-D) ⊗ q_enu``, so a vector ``v`` of the body reads
``C Rz(-D) R(q_enu) v`` in the output's world frame.
"""

import enum
import math

import numpy as np

from imu_dcm_fusion.core import quaternion
from imu_dcm_fusion.core.settings_error import SettingsError


class WorldFrame(enum.Enum):
    """The world frame of the published orientation."""

    ENU = 'enu'
    NED = 'ned'
    NWU = 'nwu'


_HALF = math.sqrt(0.5)
FROM_ENU = {
    WorldFrame.ENU: quaternion.IDENTITY,
    # 180 deg about the north-east diagonal: x <- north, y <- east, z <- down.
    WorldFrame.NED: np.array([0.0, _HALF, _HALF, 0.0]),
    # -90 deg about up: x <- north, y <- west.
    WorldFrame.NWU: np.array([_HALF, 0.0, 0.0, -_HALF]),
}
"""The rotation ``C`` from ENU to each world frame, as a quaternion ``[w, x, y, z]``."""


def parse(name):
    """Return the :class:`WorldFrame` named ``name`` (``'enu'``, ``'ned'`` or ``'nwu'``).

    Raises
    ------
    ValueError
        Naming the choices.

    """
    try:
        return WorldFrame(str(name).lower())
    except ValueError:
        raise SettingsError(f'world_frame must be one of '
                            f'{", ".join(f.value for f in WorldFrame)}, got {name!r}') from None


def output_rotation(frame=WorldFrame.ENU, declination_rad=0.0):
    """Return ``C ⊗ Qz(-D)``, the rotation from the filter's frame to the output's.

    Parameters
    ----------
    frame : WorldFrame
    declination_rad : float
        Magnetic declination ``D``, east of true north positive.

    Raises
    ------
    ValueError
        If the declination is not a finite angle within +-180 deg.

    """
    if isinstance(declination_rad, bool) or not isinstance(declination_rad, (int, float)) \
            or not math.isfinite(declination_rad) or abs(declination_rad) > math.pi:
        raise SettingsError(f'declination must be a finite angle within +-180 deg, got '
                            f'{declination_rad!r} rad')
    return quaternion.multiply(FROM_ENU[frame], quaternion.axis_quaternion(2, -declination_rad))


def vertical_sign(frame):
    """Return 1 where ``frame``'s z axis is up (ENU, NWU), -1 where it is down (NED).

    A turn of the filter's estimate by ``a`` about up is a turn by
    ``vertical_sign(frame) * a`` about the output's z axis: the published
    yaw changes by that much.
    """
    return 1.0 if quaternion.rotate(FROM_ENU[frame], [0.0, 0.0, 1.0])[2] > 0.0 else -1.0


def from_enu(q_enu_wxyz, frame=WorldFrame.ENU, declination_rad=0.0):
    """Return body->world quaternions in ``frame`` with true north, from body->ENU magnetic.

    Parameters
    ----------
    q_enu_wxyz : array_like, shape (4,) or (N, 4)
        The filter's orientation.
    frame : WorldFrame
    declination_rad : float

    Returns
    -------
    numpy.ndarray
        Same shape.  A product on the left is linear in ``q``, so a
        continuous stream of inputs gives a continuous stream of outputs.

    """
    return quaternion.multiply(output_rotation(frame, declination_rad),
                               np.asarray(q_enu_wxyz, dtype=float))
