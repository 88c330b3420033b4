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

"""World frame (ENU, NED, NWU) and declination of the output, against scipy."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.core import quaternion, world_frame

# Each frame's axes written in ENU coordinates, row by row: the ENU -> frame matrix.
AXES_IN_ENU = {
    world_frame.WorldFrame.ENU: np.eye(3),
    world_frame.WorldFrame.NED: np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
    world_frame.WorldFrame.NWU: np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}


def scipy_wxyz(rotation):
    x, y, z, w = rotation.as_quat().T
    return np.stack([w, x, y, z], axis=-1)


@pytest.mark.parametrize('frame', list(world_frame.WorldFrame))
@pytest.mark.parametrize('declination_deg', [0.0, 4.5, -12.0])
def test_output_rotates_body_vectors_into_the_frame_with_true_north(frame, declination_deg):
    rotations = Rotation.random(300, random_state=3)
    q_enu = scipy_wxyz(rotations)
    out = world_frame.from_enu(q_enu, frame, math.radians(declination_deg))
    # Oracle: scipy's rotations; magnetic north D east of true north is -D about up.
    to_true = Rotation.from_euler('z', -declination_deg, degrees=True)
    oracle = Rotation.from_matrix(AXES_IN_ENU[frame]) * to_true * rotations
    body = np.random.default_rng(3).normal(size=(300, 3))
    assert np.allclose(quaternion.rotate(out, body), oracle.apply(body), atol=1e-12)
    assert np.allclose(np.linalg.norm(out, axis=1), 1.0)


def test_heading_conventions_of_a_board_facing_magnetic_east():
    """Its x axis east: ENU yaw 0, NED heading 90 deg (clockwise from north), NWU yaw -90."""
    level_east = quaternion.IDENTITY
    ned = world_frame.from_enu(level_east, world_frame.WorldFrame.NED)
    x, y, z, w = np.roll(ned, -1)
    yaw, pitch, roll = Rotation.from_quat([x, y, z, w]).as_euler('ZYX', degrees=True)
    assert yaw == pytest.approx(90.0) and abs(pitch) < 1e-9
    assert abs(abs(roll) - 180.0) < 1e-9  # z up in a z-down world: upside down
    nwu = world_frame.from_enu(level_east, world_frame.WorldFrame.NWU)
    assert quaternion.to_euler(nwu)[2] == pytest.approx(-math.pi / 2)
    # 10 deg of declination east: the board's x, magnetic east, is 100 deg from true north.
    true = world_frame.from_enu(level_east, world_frame.WorldFrame.NED, math.radians(10.0))
    x_world = quaternion.rotate(true, [1.0, 0.0, 0.0])
    assert math.degrees(math.atan2(x_world[1], x_world[0])) == pytest.approx(100.0)


def test_a_continuous_stream_stays_continuous():
    q = quaternion.axis_quaternion(2, np.linspace(0.0, 4.0 * math.pi, 400))
    out = world_frame.from_enu(q, world_frame.WorldFrame.NED, math.radians(3.0))
    assert np.max(np.linalg.norm(np.diff(out, axis=0), axis=1)) < 0.05


def test_names_and_angles_are_checked():
    assert world_frame.parse('NED') is world_frame.WorldFrame.NED
    with pytest.raises(ValueError, match='enu, ned, nwu'):
        world_frame.parse('xyz')
    with pytest.raises(ValueError, match='declination'):
        world_frame.output_rotation(world_frame.WorldFrame.ENU, math.nan)
    with pytest.raises(ValueError, match='declination'):
        world_frame.output_rotation(world_frame.WorldFrame.ENU, 4.0)
