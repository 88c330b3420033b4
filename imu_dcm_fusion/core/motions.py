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

"""Motions with known truth: where the body is, and how it accelerates, at any time.

A motion is an object with two methods over an array of times:
``orientation(t_s) -> (N, 4)`` body->ENU quaternions and
``linear_acceleration(t_s) -> (N, 3)`` world-frame acceleration in m/s^2,
and optionally ``moving(t_s)``, where it moves (the scored samples).
:mod:`imu_dcm_fusion.core.simulator` turns a motion into sensor readings.

:class:`PoseMotion` holds the body in a sequence of orientations (the poses
of an accelerometer calibration, or a held tilted trial);
:class:`MountedMotion` is a sensor mounted rotated on a moving body;
:class:`HingeMotion` is two segments joined by a hinge with a sensor on each
(the truth of a two-IMU joint).
"""

import dataclasses
import math

import numpy as np

from imu_dcm_fusion.core import quaternion


@dataclasses.dataclass(frozen=True)
class StaticMotion:
    """The body at rest in one orientation.

    Attributes
    ----------
    roll_rad, pitch_rad, yaw_rad : float
        The fixed orientation (Eq. 4 composition).

    """

    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0

    def orientation(self, t_s):
        """Return the constant orientation at every time in ``t_s``."""
        q = quaternion.from_euler(self.roll_rad, self.pitch_rad, self.yaw_rad)
        return np.broadcast_to(q, (len(t_s), 4)).copy()

    def linear_acceleration(self, t_s):
        """Return zero acceleration."""
        return np.zeros((len(t_s), 3))

    def moving(self, t_s):
        """Return False everywhere: nothing moves."""
        return np.zeros(len(t_s), dtype=bool)


@dataclasses.dataclass(frozen=True)
class SwingMotion:
    """Swings of +-``amplitude`` about each body axis in turn, like the paper's trials.

    After ``rest_s`` at rest the body swings ``repetitions`` times about x,
    rests, then about y, rests, then about z, and rests again at the end.
    An optional sinusoidal translation adds linear acceleration while it
    swings.

    Attributes
    ----------
    amplitude_rad : float
        Swing amplitude (the paper: 90 deg).
    period_s : float
        Duration of one swing from 0 to +A, -A and back.
    repetitions : int
        Swings per axis (the paper: six).
    rest_s : float
        Rest before, between and after the swings.
    axes : tuple of int
        Axes swung, in order.
    linear_accel_m_s2 : float
        Peak linear acceleration of the translation (0 for none).
    linear_accel_hz : float
        Its frequency.

    """

    amplitude_rad: float = math.radians(90.0)
    period_s: float = 4.0
    repetitions: int = 6
    rest_s: float = 5.0
    axes: tuple = (0, 1, 2)
    linear_accel_m_s2: float = 0.0
    linear_accel_hz: float = 1.3

    @property
    def duration_s(self):
        """Length of the whole motion, rests included."""
        return self.rest_s + len(self.axes) * (self.repetitions * self.period_s + self.rest_s)

    def _phase(self, t_s):
        """Which axis swings at each time (-1 at rest) and the time into its swings."""
        t = np.asarray(t_s, dtype=float) - self.rest_s
        block = self.repetitions * self.period_s + self.rest_s
        index = np.floor(t / block).astype(int)
        local = t - index * block
        swinging = (t >= 0) & (index < len(self.axes)) & (local < self.repetitions * self.period_s)
        return np.where(swinging, index, -1), local

    def moving(self, t_s):
        """Return True where the body swings."""
        return self._phase(t_s)[0] >= 0

    def orientation(self, t_s):
        """Return the orientation at each time in ``t_s``."""
        axis_index, local = self._phase(t_s)
        angle = self.amplitude_rad * np.sin(2.0 * np.pi * local / self.period_s)
        q = np.tile(quaternion.IDENTITY, (len(local), 1))
        for i, axis in enumerate(self.axes):
            here = axis_index == i
            q[here] = quaternion.axis_quaternion(axis, angle[here])
        return q

    def linear_acceleration(self, t_s):
        """Return the translation's acceleration while swinging, else zero.

        The body moves back and forth along world x (and half as much
        along y) and is at rest, where it started, at both ends of every
        swing block: the frequency is rounded to whole cycles per block, so
        the velocity is zero-mean and the acceleration has no DC part.
        """
        axis_index, local = self._phase(t_s)
        block_s = self.repetitions * self.period_s
        cycles = max(1, round(self.linear_accel_hz * block_s))
        wave = self.linear_accel_m_s2 * np.cos(2.0 * np.pi * cycles * local / block_s)
        wave = np.where(axis_index >= 0, wave, 0.0)
        acc = np.zeros((len(wave), 3))
        acc[:, 0] = wave
        acc[:, 1] = 0.5 * wave
        return acc


@dataclasses.dataclass(frozen=True)
class WanderMotion:
    """Turning all the time about every axis, never at rest (a sensor carried around).

    Roll and pitch are sinusoids, yaw a sinusoid on top of a steady turn;
    the periods are not multiples of one another, so over minutes the body
    takes many attitudes.  An optional translation adds zero-mean linear
    acceleration along world x and y.

    Attributes
    ----------
    tilt_amplitude_rad : float
        Roll amplitude; pitch swings by 0.7 of it.
    periods_s : tuple of float
        Periods of the roll, pitch and yaw sinusoids.
    yaw_amplitude_rad : float
        Amplitude of the yaw sinusoid.
    yaw_rate_rad_s : float
        Steady turn about the vertical.
    linear_accel_m_s2 : float
        Peak linear acceleration of the translation (0 for none).
    linear_accel_hz : float
        Its frequency.

    """

    tilt_amplitude_rad: float = math.radians(40.0)
    periods_s: tuple = (7.0, 11.0, 17.0)
    yaw_amplitude_rad: float = math.radians(60.0)
    yaw_rate_rad_s: float = math.radians(5.0)
    linear_accel_m_s2: float = 0.0
    linear_accel_hz: float = 1.1

    def moving(self, t_s):
        """Return True everywhere: it never stops."""
        return np.ones(len(t_s), dtype=bool)

    def orientation(self, t_s):
        """Return the orientation at each time in ``t_s``."""
        t = np.asarray(t_s, dtype=float)
        w = 2.0 * np.pi / np.asarray(self.periods_s)
        roll = self.tilt_amplitude_rad * np.sin(w[0] * t)
        pitch = 0.7 * self.tilt_amplitude_rad * np.sin(w[1] * t + 1.0)
        yaw = self.yaw_amplitude_rad * np.sin(w[2] * t + 2.0) + self.yaw_rate_rad_s * t
        return quaternion.from_euler(roll, pitch, yaw)

    def linear_acceleration(self, t_s):
        """Return the translation's acceleration: x at the set frequency, y at 0.6 of it."""
        t = np.asarray(t_s, dtype=float)
        w = 2.0 * np.pi * self.linear_accel_hz
        acc = np.zeros((len(t), 3))
        acc[:, 0] = self.linear_accel_m_s2 * np.sin(w * t)
        acc[:, 1] = 0.5 * self.linear_accel_m_s2 * np.sin(0.6 * w * t + 1.0)
        return acc


def up_pose(up_body, yaw_rad=0.0):
    """Return the body->ENU quaternion in which ``up_body`` points up, turned by ``yaw_rad``.

    The tilt is the shortest rotation taking the body vector ``up_body`` to
    world z; the yaw then turns it about world z.
    """
    up = np.asarray(up_body, dtype=float)
    up = up / np.linalg.norm(up)
    axis = np.cross(up, (0.0, 0.0, 1.0))
    sin_angle = np.linalg.norm(axis)
    angle = math.atan2(sin_angle, up[2])
    # Upside down the axis is undefined: any horizontal one will do.
    axis = axis / sin_angle if sin_angle > 1e-12 else np.array([1.0, 0.0, 0.0])
    tilt = quaternion.from_rotation_vector(axis * angle)
    return quaternion.multiply(quaternion.axis_quaternion(2, yaw_rad), tilt)


FACES = ((0, 0, 1), (0, 0, -1), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))
"""Body axes pointing up in the six face-down poses of a box."""
CORNERS = ((1, 1, 1), (-1, -1, 1), (1, -1, -1), (-1, 1, -1))
"""Four corners of the box pointing up: each excites all three cross-axis terms, both signs."""


TILTED = ((0.3, 0.2, 1.0), (-0.5, 0.4, 1.0), (0.6, -0.6, 1.0), (0.2, 0.8, 0.6),
          (-0.7, -0.3, 0.7), (0.5, 0.5, 0.8))
"""Six tilted poses (body vectors up, 15 to 50 deg from level) of a held trial."""
TILTED_YAWS_RAD = (0.0, 1.0, 2.0, -1.0, 0.5, -2.0)


@dataclasses.dataclass(frozen=True)
class PoseMotion:
    """The body held still in a sequence of orientations, turned smoothly from one to the next.

    Attributes
    ----------
    poses_wxyz : tuple of tuple
        Body->ENU quaternions held in turn (see :func:`up_pose`).
    hold_s : float
        Time held still in each pose.
    move_s : float
        Time of each turn to the next pose (a cosine-shaped angle profile,
        so the rate is zero at both ends).

    """

    poses_wxyz: tuple
    hold_s: float = 4.0
    move_s: float = 2.0

    @classmethod
    def from_up(cls, ups, yaws_rad=None, **kwargs):
        """Build the motion from the body vectors pointing up in each pose."""
        yaws = [0.0] * len(ups) if yaws_rad is None else yaws_rad
        return cls(tuple(tuple(up_pose(u, y)) for u, y in zip(ups, yaws)), **kwargs)

    @property
    def duration_s(self):
        """Length of the whole motion: every hold and the turns between them."""
        return len(self.poses_wxyz) * self.hold_s + (len(self.poses_wxyz) - 1) * self.move_s

    def _phase(self, t_s):
        """Index of the pose last held at each time and the fraction of the turn after it."""
        t = np.clip(np.asarray(t_s, dtype=float), 0.0, self.duration_s)
        block = self.hold_s + self.move_s
        index = np.minimum(np.floor(t / block).astype(int), len(self.poses_wxyz) - 1)
        into_move = t - index * block - self.hold_s
        fraction = np.clip(into_move / self.move_s, 0.0, 1.0) if self.move_s > 0 else \
            np.zeros_like(t)
        fraction = np.where(index < len(self.poses_wxyz) - 1, fraction, 0.0)
        return index, fraction

    def moving(self, t_s):
        """Return True during the turns between poses."""
        return self._phase(t_s)[1] > 0.0

    def orientation(self, t_s):
        """Return the orientation at each time: a pose, or on the way to the next."""
        index, fraction = self._phase(t_s)
        poses = np.asarray(self.poses_wxyz, dtype=float)
        start = poses[index]
        end = poses[np.minimum(index + 1, len(poses) - 1)]
        step = quaternion.to_rotation_vector(
            quaternion.multiply(quaternion.conjugate(start), end))
        shape = 0.5 * (1.0 - np.cos(np.pi * fraction))
        return quaternion.multiply(start, quaternion.from_rotation_vector(step * shape[:, None]))

    def linear_acceleration(self, t_s):
        """Return zero: the body turns about its own centre."""
        return np.zeros((len(np.asarray(t_s)), 3))


@dataclasses.dataclass(frozen=True)
class MountedMotion:
    """A sensor mounted rotated on a moving body: what the sensor goes through.

    The sensor's orientation is ``q_ws = q_wb ⊗ q_bs``; it sits at the
    body's reference point (no lever arm), so it shares the body's linear
    acceleration.

    Attributes
    ----------
    body : object
        The body's motion (any motion of this module).
    q_bs_wxyz : tuple
        Rotation from the body frame to the sensor frame, ``(w, x, y, z)``.

    """

    body: object
    q_bs_wxyz: tuple

    def orientation(self, t_s):
        """Return the sensor's orientation at ``t_s``."""
        return quaternion.multiply(self.body.orientation(t_s), self.q_bs_wxyz)

    def linear_acceleration(self, t_s):
        """Return the body's linear acceleration, world frame."""
        return self.body.linear_acceleration(t_s)

    def moving(self, t_s):
        """Return where the body moves."""
        return self.body.moving(t_s)


_IDENTITY_WXYZ = (1.0, 0.0, 0.0, 0.0)
_DIFF_STEP_S = 1e-3


@dataclasses.dataclass(frozen=True)
class HingeMotion:
    """Two segments joined by a hinge, one sensor on each: the truth of a two-IMU joint.

    The proximal segment turns about a fixed pivot at the world origin as
    ``proximal`` prescribes; the distal segment hangs from the joint centre
    and turns about the hinge axis by ``angle_rad(t)``: its body frame is
    ``q_prox ⊗ Rot(axis_body, angle)``.  Each sensor is mounted rotated on
    its segment (``q_mount_*``, body -> sensor as in :class:`MountedMotion`)
    at a lever arm, so its linear acceleration holds the centripetal and
    tangential terms of the real thing.

    Attributes
    ----------
    proximal : object
        Orientation of the proximal segment's body (any motion with a
        continuous rate: a rate step, such as :class:`SwingMotion`'s start
        from rest, is an impulse of acceleration at the lever arms; its
        linear acceleration is not used).
    axis_body : tuple of float
        Hinge axis in both segment body frames (normalised here).
    joint_m : tuple of float
        Joint centre in the proximal body frame, from the pivot, m.
    angle_amplitude_rad, angle_period_s, angle_offset_rad : float
        ``angle = offset + amplitude sin(2 pi t' / period)``, ``t'`` the
        time the joint has moved (see ``still``).
    still : tuple of (float, float)
        Intervals ``(start_s, end_s)`` in which the joint angle is held.
    sensor_prox_m : tuple of float
        Proximal sensor position, proximal body frame, from the pivot, m.
    sensor_dist_m : tuple of float
        Distal sensor position, distal body frame, from the joint centre, m.
    q_mount_prox_wxyz, q_mount_dist_wxyz : tuple of float
        Body -> sensor rotations.

    """

    proximal: object = WanderMotion()
    axis_body: tuple = (0.0, 1.0, 0.0)
    joint_m: tuple = (0.0, 0.0, -0.3)
    angle_amplitude_rad: float = math.radians(50.0)
    angle_period_s: float = 2.3
    angle_offset_rad: float = math.radians(40.0)
    still: tuple = ()
    sensor_prox_m: tuple = (0.03, 0.02, -0.15)
    sensor_dist_m: tuple = (0.02, -0.03, -0.2)
    q_mount_prox_wxyz: tuple = _IDENTITY_WXYZ
    q_mount_dist_wxyz: tuple = _IDENTITY_WXYZ

    def _axis(self):
        axis = np.asarray(self.axis_body, dtype=float)
        return axis / np.linalg.norm(axis)

    def _moved_s(self, t_s):
        """Time the joint has moved by each time in ``t_s`` (``still`` left out)."""
        t = np.asarray(t_s, dtype=float)
        moved = t.copy()
        for start, end in self.still:
            moved -= np.clip(t, start, end) - start
        return moved

    def angle_rad(self, t_s):
        """Return the joint angle at each time, rad."""
        phase = 2.0 * np.pi * self._moved_s(t_s) / self.angle_period_s
        return self.angle_offset_rad + self.angle_amplitude_rad * np.sin(phase)

    def joint_moving(self, t_s):
        """Return True where the joint angle changes."""
        t = np.asarray(t_s, dtype=float)
        held = np.zeros(t.shape, dtype=bool)
        for start, end in self.still:
            held |= (t >= start) & (t < end)
        return ~held

    def body_orientations(self, t_s):
        """Return the proximal and distal body orientations, (N, 4) each."""
        q_prox = self.proximal.orientation(np.asarray(t_s, dtype=float))
        hinge = quaternion.from_rotation_vector(np.multiply.outer(self.angle_rad(t_s),
                                                                  self._axis()))
        return q_prox, quaternion.multiply(q_prox, hinge)

    def _positions_m(self, t_s):
        q_prox, q_dist = self.body_orientations(t_s)
        joint = quaternion.rotate(q_prox, self.joint_m)
        return (quaternion.rotate(q_prox, self.sensor_prox_m),
                joint + quaternion.rotate(q_dist, self.sensor_dist_m))

    def _acceleration_m_s2(self, t_s, which):
        # Central second difference: exact to O(h^2), ~1e-6 m/s^2 here.
        t = np.asarray(t_s, dtype=float)
        before, now, after = (self._positions_m(t + d)[which]
                              for d in (-_DIFF_STEP_S, 0.0, _DIFF_STEP_S))
        return (after - 2.0 * now + before) / _DIFF_STEP_S ** 2

    def proximal_sensor(self):
        """Return the motion the proximal sensor goes through (for :func:`simulate`)."""
        return _SegmentSensor(self, 0)

    def distal_sensor(self):
        """Return the motion the distal sensor goes through (for :func:`simulate`)."""
        return _SegmentSensor(self, 1)

    @property
    def axis_prox_sensor(self):
        """Hinge axis in the proximal sensor frame."""
        return quaternion.rotate(quaternion.conjugate(self.q_mount_prox_wxyz), self._axis())

    @property
    def axis_dist_sensor(self):
        """Hinge axis in the distal sensor frame (the same line, the same sign)."""
        return quaternion.rotate(quaternion.conjugate(self.q_mount_dist_wxyz), self._axis())


@dataclasses.dataclass(frozen=True)
class _SegmentSensor:
    """One sensor of a :class:`HingeMotion`: 0 proximal, 1 distal."""

    hinge: HingeMotion
    which: int

    def orientation(self, t_s):
        """Return the sensor's orientation at ``t_s``."""
        mount = (self.hinge.q_mount_prox_wxyz, self.hinge.q_mount_dist_wxyz)[self.which]
        return quaternion.multiply(self.hinge.body_orientations(t_s)[self.which], mount)

    def linear_acceleration(self, t_s):
        """Return the sensor's linear acceleration, world frame, m/s^2."""
        return self.hinge._acceleration_m_s2(t_s, self.which)

    def moving(self, t_s):
        """Return where the segment or the joint moves."""
        moving = getattr(self.hinge.proximal, 'moving', None)
        own = np.ones(len(t_s), dtype=bool) if moving is None else moving(t_s)
        return own | self.hinge.joint_moving(t_s)
