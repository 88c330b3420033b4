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

"""Motion with known truth, and the readings an MPU6050-like IMU would give.

A motion is an object with two methods over an array of times:
``orientation(t_s) -> (N, 4)`` body->ENU quaternions and
``linear_acceleration(t_s) -> (N, 3)`` world-frame acceleration in m/s^2.
:func:`ideal_imu` turns a motion into noise-free gyro and accelerometer
readings; :func:`simulate` adds sensor errors and returns a
:class:`~imu_dcm_fusion.core.recording.Recording` with its truth.

:class:`PoseMotion` holds the body in a sequence of orientations (the poses
of an accelerometer calibration, or a held tilted trial);
:func:`datasheet_board` draws the errors of an uncalibrated MPU6050 within
its datasheet limits, and :class:`Warmup` gives it a die temperature.
:class:`HingeMotion` is two segments joined by a hinge with a sensor on each
(the truth of a two-IMU joint).
"""

import dataclasses
import math

import numpy as np

from imu_dcm_fusion.core import quaternion
from imu_dcm_fusion.core.recording import Recording
from imu_dcm_fusion.core.settings_error import SettingsError

STANDARD_GRAVITY_M_S2 = 9.80665

# MPU-6000/MPU-6050 product specification rev. 3.4: rate noise spectral
# density 0.005 deg/s/sqrt(Hz), accelerometer power spectral density
# 400 ug/sqrt(Hz).
MPU6050_GYRO_NOISE_DENSITY_RAD_S = math.radians(0.005)
MPU6050_ACCEL_NOISE_DENSITY_M_S2 = 400e-6 * STANDARD_GRAVITY_M_S2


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


def ideal_imu(motion, t_s, dt_s, gravity_m_s2=STANDARD_GRAVITY_M_S2):
    """Noise-free gyro and accelerometer readings of a motion.

    The gyro sample at ``t`` is the mean body rate over ``(t - dt, t]``
    (the rotation vector of ``q(t - dt)* ⊗ q(t)`` over ``dt``), so that
    integrating it reproduces the truth at the sample times.

    Parameters
    ----------
    motion : object
        Has ``orientation(t_s)`` and ``linear_acceleration(t_s)``.
    t_s : numpy.ndarray, shape (N,)
    dt_s : float
        Interval the gyro rate is averaged over (the sample period).
    gravity_m_s2 : float

    Returns
    -------
    q_wxyz, gyro_rad_s, accel_m_s2 : numpy.ndarray
        Shapes (N, 4), (N, 3), (N, 3).

    """
    t = np.asarray(t_s, dtype=float)
    q = motion.orientation(t)
    q_before = motion.orientation(t - dt_s)
    step = quaternion.multiply(quaternion.conjugate(q_before), q)
    gyro = quaternion.to_rotation_vector(step) / dt_s
    specific_force_world = motion.linear_acceleration(t) + np.array([0.0, 0.0, gravity_m_s2])
    accel = quaternion.rotate(quaternion.conjugate(q), specific_force_world)
    return q, gyro, accel


@dataclasses.dataclass(frozen=True)
class Warmup:
    """A die temperature that rises exponentially from ``start_c`` by ``rise_c``.

    Attributes
    ----------
    start_c : float
        Temperature at time 0, deg C.
    rise_c : float
        Total rise (negative: cooling), deg C.
    time_constant_s : float
        Time to 63 % of the rise; 0 gives a constant ``start_c``.

    """

    start_c: float = 25.0
    rise_c: float = 0.0
    time_constant_s: float = 0.0

    def temperature_c(self, t_s):
        """Return the temperature at each time in ``t_s``."""
        t = np.asarray(t_s, dtype=float)
        if self.time_constant_s <= 0.0:
            return np.full(t.shape, float(self.start_c))
        return self.start_c + self.rise_c * (1.0 - np.exp(-t / self.time_constant_s))


IDENTITY_MATRIX = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclasses.dataclass(frozen=True)
class SensorErrors:
    """Errors of a simulated IMU.

    The accelerometer reads ``K a + b`` and the gyro ``S omega + o(T)``
    with ``o(T) = o + k (T - T_ref)``, both plus white noise (the model of
    :mod:`imu_dcm_fusion.core.sensor_model`, but ``K`` may be any matrix here).

    Attributes
    ----------
    gyro_noise_density_rad_s : float
        White rate noise, rad/s/sqrt(Hz).
    accel_noise_density_m_s2 : float
        White acceleration noise, m/s^2/sqrt(Hz).
    gyro_bias_rad_s : tuple of float
        Zero-rate offset ``o`` per axis at ``gyro_reference_temperature_c``.
    gyro_temperature_slope_rad_s_per_c : tuple of float
        ``k``: change of the offset per deg C.
    gyro_reference_temperature_c : float
        ``T_ref``.
    gyro_scale : tuple of float
        Diagonal of ``S``.
    accel_bias_m_s2 : tuple of float
        Zero-g offset ``b``.
    accel_matrix : tuple of tuple
        ``K``, scale on the diagonal and cross-axis coupling off it.
    accel_full_scale_m_s2 : float
        Accelerometer readings are clipped to +-this (the chip's range);
        0 = no clipping.
    temperature : Warmup or None
        Die temperature; None records none.

    Per-sample standard deviations are ``density * sqrt(rate / 2)``: white
    noise over the band up to Nyquist.
    """

    gyro_noise_density_rad_s: float = MPU6050_GYRO_NOISE_DENSITY_RAD_S
    accel_noise_density_m_s2: float = MPU6050_ACCEL_NOISE_DENSITY_M_S2
    gyro_bias_rad_s: tuple = (0.0, 0.0, 0.0)
    gyro_temperature_slope_rad_s_per_c: tuple = (0.0, 0.0, 0.0)
    gyro_reference_temperature_c: float = 25.0
    gyro_scale: tuple = (1.0, 1.0, 1.0)
    accel_bias_m_s2: tuple = (0.0, 0.0, 0.0)
    accel_matrix: tuple = IDENTITY_MATRIX
    accel_full_scale_m_s2: float = 0.0
    temperature: Warmup = None


# MPU-6000/MPU-6050 product specification rev. 3.4, accelerometer: zero-g
# output +-50 mg on x and y, +-80 mg on z; sensitivity tolerance +-3 %;
# cross-axis sensitivity +-2 %.  Gyro: sensitivity tolerance +-3 %.
DATASHEET_ACCEL_BIAS_M_S2 = tuple(STANDARD_GRAVITY_M_S2 * np.array([0.050, 0.050, 0.080]))
DATASHEET_ACCEL_SCALE = 0.03
DATASHEET_ACCEL_CROSS_AXIS = 0.02
DATASHEET_GYRO_SCALE = 0.03


def datasheet_board(rng, gyro_bias_bound_rad_s=math.radians(3.0), symmetric=True, **changes):
    """Draw the errors of an uncalibrated MPU6050, uniform within the datasheet limits.

    Parameters
    ----------
    rng : numpy.random.Generator
    gyro_bias_bound_rad_s : float
        Bound of the gyro offset per axis (the datasheet allows 20 deg/s;
        a few deg/s is typical).
    symmetric : bool
        True draws the cross-axis coupling as a symmetric matrix: the part
        a gravity calibration can learn (see
        :mod:`imu_dcm_fusion.core.sensor_model`).  False draws every
        off-diagonal entry on its own, which adds a small rotation of the
        accelerometer against the gyro.
    **changes
        :class:`SensorErrors` fields to set instead of drawing them
        (temperature, noise, a given gyro offset, ...).

    Returns
    -------
    SensorErrors

    """
    cross = rng.uniform(-DATASHEET_ACCEL_CROSS_AXIS, DATASHEET_ACCEL_CROSS_AXIS, (3, 3))
    if symmetric:
        cross = np.triu(cross, 1) + np.triu(cross, 1).T
    np.fill_diagonal(cross, rng.uniform(-DATASHEET_ACCEL_SCALE, DATASHEET_ACCEL_SCALE, 3))
    matrix = np.eye(3) + cross
    fields = dict(
        accel_bias_m_s2=tuple(rng.uniform(-1.0, 1.0, 3) * DATASHEET_ACCEL_BIAS_M_S2),
        accel_matrix=tuple(map(tuple, matrix)),
        gyro_bias_rad_s=tuple(rng.uniform(-gyro_bias_bound_rad_s, gyro_bias_bound_rad_s, 3)),
        gyro_scale=tuple(1.0 + rng.uniform(-DATASHEET_GYRO_SCALE, DATASHEET_GYRO_SCALE, 3)),
    )
    fields.update(changes)
    return SensorErrors(**fields)


@dataclasses.dataclass(frozen=True)
class MagneticField:
    """The magnetic field at the simulated sensor, and the magnetometer's errors.

    The magnetometer reads ``A (R^T f(t)) + h`` plus white noise, with
    ``f`` the earth-frame field and its disturbances, ``R`` the truth
    (body->ENU), ``A`` the soft iron and ``h`` the hard iron.

    Attributes
    ----------
    norm_t : float
        Norm of the earth's field, T (25-65 uT on the earth's surface).
    dip_rad : float
        Inclination below the horizontal, rad (positive: down, as north of
        the magnetic equator).
    declination_rad : float
        Azimuth of the horizontal part east of the world's north (+y), rad.
    hard_iron_t : tuple of float
        ``h``, T, body frame.
    soft_iron : tuple of tuple
        ``A``.
    noise_t : float
        Per-sample standard deviation of the white noise, T.
    disturbances : tuple
        ``(start_s, end_s, (x, y, z))``: an earth-frame field in T added
        over ``[start_s, end_s)`` (a magnet nearby, a steel door).

    """

    norm_t: float = 50e-6
    dip_rad: float = math.radians(60.0)
    declination_rad: float = 0.0
    hard_iron_t: tuple = (0.0, 0.0, 0.0)
    soft_iron: tuple = IDENTITY_MATRIX
    noise_t: float = 0.2e-6
    disturbances: tuple = ()

    def earth_field_t(self):
        """Return the undisturbed earth-frame field, T, shape (3,)."""
        horizontal = self.norm_t * math.cos(self.dip_rad)
        return np.array([horizontal * math.sin(self.declination_rad),
                         horizontal * math.cos(self.declination_rad),
                         -self.norm_t * math.sin(self.dip_rad)])

    def world_t(self, t_s):
        """Return the earth-frame field with its disturbances at each time, T, (N, 3)."""
        t = np.asarray(t_s, dtype=float)
        field = np.broadcast_to(self.earth_field_t(), (len(t), 3)).copy()
        for start_s, end_s, vector in self.disturbances:
            field[(t >= start_s) & (t < end_s)] += np.asarray(vector, dtype=float)
        return field


def ideal_magnetometer(q_wxyz, field_world_t):
    """Error-free magnetometer readings: the earth-frame field in the body frame, ``R^T f``."""
    return quaternion.rotate(quaternion.conjugate(q_wxyz), field_world_t)


def magnetometer_readings(field, body_t, rng):
    """Return what a board reads of body-frame fields ``body_t`` (N, 3): ``A f + h`` + noise.

    ``A``, ``h`` and the noise are ``field``'s (a :class:`MagneticField`).
    """
    return (np.asarray(body_t, dtype=float) @ np.asarray(field.soft_iron, dtype=float).T
            + np.asarray(field.hard_iron_t) + rng.normal(0.0, field.noise_t, np.shape(body_t)))


# Magnetometers on a board: the parts' sensitivity tolerances (HMC5883L
# datasheet rev. E: gain tolerance +-5 %; the AK8963's per-axis sensitivity
# adjustment leaves a few %) and the hard and soft iron of the board around
# them, which no datasheet bounds: parts within a few centimetres (a buzzer,
# a battery clip, screws) give tens of microtesla.  An envelope, not a
# datasheet figure: offsets up to 60 uT per axis (more than the 25-65 uT of
# the field itself), principal scales within 8 %, symmetric coupling 4 %.
BOARD_MAG_OFFSET_T = 60e-6
BOARD_MAG_SCALE = 0.08
BOARD_MAG_CROSS_AXIS = 0.04
MAG_NOISE_T = {'ak8963': 0.3e-6, 'hmc5883l': 0.2e-6, 'qmc5883l': 0.2e-6}
"""Rms noise per axis of each part, tesla (as the device profiles give it)."""


def datasheet_magnetometer(rng, part='ak8963', **changes):
    """Draw the hard and soft iron of a magnetometer board, uniform within the envelope above.

    Parameters
    ----------
    rng : numpy.random.Generator
    part : str
        A key of :data:`MAG_NOISE_T`: the noise.
    **changes
        Other :class:`MagneticField` fields (the field's norm and dip, ...).

    Returns
    -------
    MagneticField
        With a symmetric soft iron (what a field calibration can learn).

    """
    if part not in MAG_NOISE_T:
        raise ValueError(f'part must be one of {", ".join(MAG_NOISE_T)}, got {part!r}')
    cross = np.triu(rng.uniform(-BOARD_MAG_CROSS_AXIS, BOARD_MAG_CROSS_AXIS, (3, 3)), 1)
    matrix = np.eye(3) + cross + cross.T
    matrix[np.diag_indices(3)] += rng.uniform(-BOARD_MAG_SCALE, BOARD_MAG_SCALE, 3)
    return MagneticField(**{
        'hard_iron_t': tuple(rng.uniform(-BOARD_MAG_OFFSET_T, BOARD_MAG_OFFSET_T, 3)),
        'soft_iron': tuple(map(tuple, matrix)), 'noise_t': MAG_NOISE_T[part], **changes})


def simulate(motion, rate_hz, duration_s, errors=SensorErrors(), seed=0, field=None):
    """Simulate a recording of ``motion`` with known truth.

    Parameters
    ----------
    motion : object
        See the module docstring.
    rate_hz : float
        Sample rate.
    duration_s : float
        Length of the recording.
    errors : SensorErrors
    seed : int
        Seed of the noise generator (same seed, same recording).
    field : MagneticField or None
        A magnetometer sampled with the IMU; None records none (and draws
        the same gyro and accelerometer noise as with one).

    Returns
    -------
    Recording
        With ``truth_wxyz`` and ``moving`` filled in, ``temperature_c``
        where ``errors.temperature`` is set and ``mag_t`` where ``field``
        is.

    """
    if rate_hz <= 0 or duration_s <= 0:
        raise SettingsError('rate_hz and duration_s must be positive')
    dt_s = 1.0 / rate_hz
    t = np.arange(int(round(duration_s * rate_hz))) * dt_s
    q, gyro, accel = ideal_imu(motion, t, dt_s)
    rng = np.random.default_rng(seed)
    band = math.sqrt(rate_hz / 2.0)
    temperature = None if errors.temperature is None else errors.temperature.temperature_c(t)
    offset = np.broadcast_to(np.asarray(errors.gyro_bias_rad_s, dtype=float), gyro.shape)
    if temperature is not None:
        offset = offset + np.multiply.outer(temperature - errors.gyro_reference_temperature_c,
                                            errors.gyro_temperature_slope_rad_s_per_c)
    gyro = (gyro * np.asarray(errors.gyro_scale) + offset
            + rng.normal(0.0, errors.gyro_noise_density_rad_s * band, gyro.shape))
    accel = (accel @ np.asarray(errors.accel_matrix, dtype=float).T
             + np.asarray(errors.accel_bias_m_s2)
             + rng.normal(0.0, errors.accel_noise_density_m_s2 * band, accel.shape))
    if errors.accel_full_scale_m_s2 > 0.0:
        accel = np.clip(accel, -errors.accel_full_scale_m_s2, errors.accel_full_scale_m_s2)
    mag = None
    if field is not None:
        mag = magnetometer_readings(field, ideal_magnetometer(q, field.world_t(t)), rng)
    return Recording(time_s=t, gyro_rad_s=gyro, accel_m_s2=accel, truth_wxyz=q,
                     moving=motion.moving(t), temperature_c=temperature,
                     name=f'simulated {type(motion).__name__}', mag_t=mag)
