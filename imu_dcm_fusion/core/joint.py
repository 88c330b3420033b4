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

"""A joint between two segments with an IMU on each: settings, the online estimator, angles.

Each segment's 6-axis filter gives its orientation in its own world,
whose heading drifts on its own; the relative orientation
``q_rel = conj(q_prox) ⊗ q_dist`` (distal sensor -> proximal sensor) then
drifts without bound.  A hinge fixes that: its axis is one line in both
sensor frames (``j1 = R_rel j2``), so ``R_p j1 = Rz(delta) R_d j2`` gives
the turn ``delta`` between the two worlds whenever the axis is not
vertical (Laidig et al. 2017).  :class:`JointEstimator` finds the axis from
the motion (:mod:`~imu_dcm_fusion.core.hinge_axis`), tracks ``delta``
online (:mod:`~imu_dcm_fusion.core.relative_heading`) and outputs

* ``q_rel = conj(q_prox) ⊗ Rz(delta) ⊗ q_dist`` (``output='free'``), or its
  projection on the hinge model, ``Rot(j1, theta) ⊗ A`` with ``A`` the
  smallest rotation taking ``j2`` onto ``j1`` (``output='hinge'``, the
  default: the filters' tilt errors off the axis are dropped);
* the hinge angle ``theta``: the twist about ``j1`` of ``q_rel ⊗ conj(A)``,
  from zero at :meth:`JointEstimator.set_reference`;
* after a reference pose, the ISB angles (Wu et al. 2002) of the distal
  segment relative to the proximal one, :func:`isb_angles_rad`.

None of them before ``delta`` is known (NaN): without it the two filters'
worlds are an unknown turn apart.

Usage::

    joint = JointEstimator()                          # axes estimated from the motion
    estimate = joint.update(t_s, q_prox, gyro_prox, accel_prox, q_dist, gyro_dist, accel_dist)
    estimate.q_rel_wxyz, estimate.hinge_angle_rad, estimate.status
"""

import dataclasses
import math
from typing import NamedTuple, Optional

import numpy as np

from imu_dcm_fusion.core import hinge_axis, quaternion
from imu_dcm_fusion.core.relative_heading import RelativeHeading
from imu_dcm_fusion.core.settings_error import SettingsError

JOINT_TYPES = ('hinge',)
"""Joint models: a hinge (one rotation axis: knee, elbow flexion, finger, a robot joint)."""
OUTPUTS = ('hinge', 'free')
UNKNOWN_SIGMA_RAD = math.pi / math.sqrt(3.0)
"""Standard deviation of an angle known to be anywhere on the circle."""
_ROW = 21
"""Width of a buffered sample: t, q_p, gyro_p, accel_p, q_d, gyro_d, accel_d."""


def _setting(default, description, low=None, high=None):
    """Declare a settings field with its description and, for numbers, its valid range."""
    metadata = {'description': description}
    if low is not None:
        metadata['range'] = (low, high)
    return dataclasses.field(default=default, metadata=metadata)


def _unit_axis(name, axis):
    """Return ``axis`` normalised, or raise ValueError naming it."""
    try:
        v = np.array([float(c) for c in axis])
    except (TypeError, ValueError):
        raise SettingsError(f'{name} must be 3 numbers or None, got {axis!r}') from None
    norm = float(np.linalg.norm(v)) if v.shape == (3,) else 0.0
    if not math.isfinite(norm) or norm < 1e-6:
        raise SettingsError(f'{name} must be a finite non-zero 3-vector, got {axis!r}')
    return tuple(v / norm)


@dataclasses.dataclass(frozen=True)
class JointSettings:
    """Settings of :class:`JointEstimator`, validated on construction.

    Each field's metadata holds a ``description`` and, for numbers, its
    ``range`` ``(low, high)`` (both inclusive); the joint node declares its
    parameters from :meth:`fields`.

    Raises
    ------
    ValueError
        On construction, naming the field, if any value is out of range.

    """

    joint_type: str = _setting('hinge', "joint model: 'hinge' (one rotation axis)")
    axis_prox: Optional[tuple] = _setting(
        None, 'hinge axis in the proximal sensor frame if known (with axis_dist); None: '
        'estimated from the motion')
    axis_dist: Optional[tuple] = _setting(
        None, 'hinge axis in the distal sensor frame if known: the same line, pointing the '
        'same way as axis_prox')
    output: str = _setting(
        'hinge', "relative orientation out: 'hinge' (rotation about the axis composed with "
        "the fixed alignment the axes imply) or 'free' (heading-corrected only)")
    axis_window_s: float = _setting(
        20.0, 'seconds of motion kept for the axis estimate, s', 1.0, 3600.0)
    axis_update_period_s: float = _setting(
        1.0, 'while no axes are given, the axis is re-estimated this often, s', 0.05, 3600.0)
    axis_min_motion_s: float = _setting(
        3.0, 'the first axis estimate waits for this much motion, s', 0.5, 3600.0)
    axis_sample_rate_hz: float = _setting(
        50.0, 'motion is kept for the axis estimate at most at this rate, Hz', 5.0, 1000.0)
    motion_threshold_rad_s: float = _setting(
        math.radians(10.0), 'a sample is motion when either gyro exceeds this, rad/s',
        0.0, 100.0)
    axis_min_joint_rate_rad_s: float = _setting(
        math.radians(10.0), 'axis refused: RMS joint rate over the window below this, rad/s',
        0.0, 100.0)
    axis_min_quality: float = _setting(
        0.8, 'axis refused: share of the rotation about the axis below this', 0.0, 1.0)
    axis_min_sign_margin: float = _setting(
        1.5, 'axis refused: the other relative sign of the axes explains the motion less than '
        'this many times worse', 1.0, 1e6)
    heading_sigma_rad: float = _setting(
        math.radians(2.0), 'relative heading: error of one correlation time of hinge '
        'measurements with a horizontal axis, rad', 1e-6, 3.2)
    heading_correlation_s: float = _setting(
        1.0, 'relative heading: time over which measurement errors stay alike, s', 1e-3, 1e3)
    heading_rate_walk_rad_s2: float = _setting(
        math.radians(0.05), 'relative heading: random walk of its drift rate, rad/s/sqrt(s)',
        0.0, 10.0)
    heading_angle_walk_rad: float = _setting(
        math.radians(0.05), 'relative heading: random walk of the heading, rad/sqrt(s)',
        0.0, 10.0)
    heading_initial_rate_sigma_rad_s: float = _setting(
        math.radians(5.0), 'relative heading: uncertainty of its drift rate at the start '
        '(two 6-axis filters still learning their offsets), rad/s', 1e-6, 10.0)
    min_axis_horizontal: float = _setting(
        math.sin(math.radians(15.0)), 'the heading is held (predicted only) while either '
        'world axis is within acos(this) of vertical', 0.0, 1.0)

    def __post_init__(self):
        """Validate every field; normalise the axes."""
        if self.joint_type not in JOINT_TYPES:
            raise SettingsError(f'joint_type must be one of {JOINT_TYPES}, '
                                f'got {self.joint_type!r}')
        if self.output not in OUTPUTS:
            raise SettingsError(f'output must be one of {OUTPUTS}, got {self.output!r}')
        if (self.axis_prox is None) != (self.axis_dist is None):
            raise SettingsError('axis_prox and axis_dist must be given together or not at all')
        if self.axis_prox is not None:
            object.__setattr__(self, 'axis_prox', _unit_axis('axis_prox', self.axis_prox))
            object.__setattr__(self, 'axis_dist', _unit_axis('axis_dist', self.axis_dist))
        for field in dataclasses.fields(self):
            if 'range' not in field.metadata:
                continue
            value = getattr(self, field.name)
            low, high = field.metadata['range']
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise SettingsError(f'{field.name} must be a number, got {value!r}')
            if not (math.isfinite(value) and low <= value <= high):
                raise SettingsError(f'{field.name} must be in [{low}, {high}], got {value!r}')
        if self.axis_min_motion_s > self.axis_window_s:
            raise SettingsError('axis_min_motion_s must not exceed axis_window_s')

    def replace(self, **changes):
        """Return a copy with some fields changed, validated again."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def fields(cls):
        """Return the settings' ``dataclasses.Field`` objects, in declaration order."""
        return dataclasses.fields(cls)


class JointStatus(NamedTuple):
    """What the joint estimator is doing, for diagnostics."""

    axis_state: str
    """'known' (given), 'estimating' (waiting for motion), 'estimated', 'refused'."""
    axis_reason: str
    """Why the last axis estimate was refused; '' when it was not."""
    heading_state: str
    """'unknown' (no axis yet), 'tracking', 'holding' (axis near vertical: predicted only)."""
    reference_set: bool
    """True once :meth:`JointEstimator.set_reference` took a pose."""
    samples: int
    """Sample pairs taken."""


class JointEstimate(NamedTuple):
    """The estimator's output after one pair of samples."""

    q_rel_wxyz: tuple
    """Relative orientation, distal sensor -> proximal sensor, as ``settings.output`` says;
    NaN while ``delta`` is unknown (no axis yet, or a given axis not yet off vertical)."""
    q_rel_free_wxyz: tuple
    """``conj(q_prox) ⊗ Rz(delta) ⊗ q_dist``: heading-corrected, unconstrained; NaN as above."""
    hinge_angle_rad: float
    """Rotation about ``axis_prox`` from the reference; NaN as above."""
    heading_rad: float
    """``delta``, the turn of the distal filter's world onto the proximal one's; NaN while
    unknown."""
    heading_sigma_rad: float
    """Its standard deviation (that of a uniform angle while unknown)."""
    axis_prox: Optional[tuple]
    """Hinge axis, proximal sensor frame; None while unknown."""
    axis_dist: Optional[tuple]
    """Hinge axis, distal sensor frame; None while unknown."""
    axis_quality: float
    """0..1, the share of the rotation about the axis; 0 while unknown."""
    isb_rad: tuple
    """(flexion z, adduction x', rotation y'') after a reference pose, else NaNs."""
    status: JointStatus


def shortest_arc_wxyz(v_from, v_to):
    """Quaternion of the smallest rotation taking unit ``v_from`` onto unit ``v_to``."""
    a, b = np.asarray(v_from, dtype=float), np.asarray(v_to, dtype=float)
    q = np.concatenate([[1.0 + a @ b], np.cross(a, b)])
    if q[0] < 1e-9:
        # Opposite vectors: half a turn about any perpendicular axis.
        helper = np.eye(3)[np.argmin(np.abs(a))]
        q = np.concatenate([[0.0], np.cross(a, helper)])
    return q / np.linalg.norm(q)


def twist_angle_rad(q_wxyz, axis):
    """Angle of the twist of ``q`` about unit ``axis`` (swing-twist decomposition).

    ``q = swing ⊗ twist`` with the twist a rotation about ``axis`` and the
    swing about an axis perpendicular to it; the twist's angle is
    ``2 atan2(q_v . axis, q_w)``, wrapped into [-pi, pi).

    Parameters
    ----------
    q_wxyz : array_like, shape (..., 4)
    axis : array_like, shape (..., 3)

    Returns
    -------
    numpy.ndarray, shape (...)

    """
    q = np.asarray(q_wxyz, dtype=float)
    along = np.sum(q[..., 1:] * np.asarray(axis, dtype=float), axis=-1)
    return (2.0 * np.arctan2(along, q[..., 0]) + np.pi) % (2.0 * np.pi) - np.pi


def segment_frame_wxyz(up_sensor, axis_sensor):
    """Segment -> sensor rotation of the ISB segment frame from a reference pose.

    ISB (Wu et al. 2002): y along the segment, up in the neutral pose; z
    the flexion axis (here the hinge axis, made perpendicular to y); x
    forward, ``y x z``.

    Parameters
    ----------
    up_sensor : array_like, shape (3,)
        Up in the sensor frame in the reference pose (``R^T e_z``).
    axis_sensor : array_like, shape (3,)
        Hinge axis in the sensor frame.

    Returns
    -------
    numpy.ndarray, shape (4,)

    """
    y = np.asarray(up_sensor, dtype=float)
    y = y / np.linalg.norm(y)
    z = np.asarray(axis_sensor, dtype=float)
    z = z - (z @ y) * y
    z = z / np.linalg.norm(z)
    matrix = np.stack([np.cross(y, z), y, z], axis=1)
    return _matrix_to_wxyz(matrix)


def _matrix_to_wxyz(m):
    """Quaternion of a rotation matrix (the largest-component branch, stable everywhere)."""
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    candidates = np.array([trace, m[0, 0], m[1, 1], m[2, 2]])
    i = int(np.argmax(candidates))
    q = np.empty(4)
    if i == 0:
        q[0] = 1.0 + trace
        q[1:] = [m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]
    else:
        j, k = (i % 3) + 1, ((i + 1) % 3) + 1
        q[i] = 1.0 + 2.0 * m[i - 1, i - 1] - trace
        q[j] = m[j - 1, i - 1] + m[i - 1, j - 1]
        q[k] = m[k - 1, i - 1] + m[i - 1, k - 1]
        q[0] = m[k - 1, j - 1] - m[j - 1, k - 1]
    return q / np.linalg.norm(q)


def isb_angles_rad(q_rel_segment_wxyz):
    """ISB joint angles z-x'-y'' of a distal segment frame relative to the proximal one.

    ``R = Rz(flexion) Rx(adduction) Ry(rotation)`` (Wu et al. 2002, the
    joint coordinate system in Cardan form), so
    ``adduction = asin(R32)``, ``flexion = atan2(-R12, R22)``,
    ``rotation = atan2(-R31, R33)``.

    Parameters
    ----------
    q_rel_segment_wxyz : array_like, shape (..., 4)
        Distal segment frame -> proximal segment frame.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``(flexion, adduction, rotation)``, rad.

    """
    r = quaternion.rotation_matrix(q_rel_segment_wxyz)
    adduction = np.arcsin(np.clip(r[..., 2, 1], -1.0, 1.0))
    flexion = np.arctan2(-r[..., 0, 1], r[..., 1, 1])
    rotation = np.arctan2(-r[..., 2, 0], r[..., 2, 2])
    return np.stack([flexion, adduction, rotation], axis=-1)


class _MotionBuffer:
    """The last samples of motion, at most ``rate_hz`` of them per second, for the axis."""

    def __init__(self, window_s, rate_hz):
        self.capacity = int(math.ceil(window_s * rate_hz)) + 1
        self.period_s = 1.0 / rate_hz
        self.rows = np.zeros((self.capacity, _ROW))
        self.count = 0
        self.next = 0
        self.last_t = -math.inf
        self.motion_s = 0.0

    def add(self, row):
        t_s = float(row[0])
        if t_s - self.last_t < 0.999 * self.period_s:
            return
        # A pause in the motion adds no motion time.
        self.motion_s += min(t_s - self.last_t, 2.0 * self.period_s)
        self.last_t = t_s
        self.rows[self.next] = row
        self.next = (self.next + 1) % self.capacity
        self.count = min(self.count + 1, self.capacity)

    def window(self, window_s=None):
        rows = np.roll(self.rows, -self.next, axis=0)[self.capacity - self.count:]
        if window_s is not None and len(rows):
            rows = rows[rows[:, 0] >= rows[-1, 0] - window_s]
        return (rows[:, 0], rows[:, 1:5], rows[:, 5:8], rows[:, 8:11], rows[:, 11:15],
                rows[:, 15:18], rows[:, 18:21])


class JointEstimator:
    """Relative orientation and angles of a joint from two IMUs' filtered samples, online.

    Parameters
    ----------
    settings : JointSettings, optional
        Defaults to ``JointSettings()``: a hinge whose axis is estimated.

    Notes
    -----
    Feed it pairs of samples taken at the same instant: the two filters'
    orientations, the gyro rates with their offsets removed and the
    specific forces (what two ``imu/data`` streams carry).  While no axis
    is given it keeps the last ``axis_window_s`` of motion and re-estimates
    the axis every ``axis_update_period_s``; a new estimate replaces the
    one in use unless it is less certain.  The heading filter starts
    from the estimate's heading and then follows the hinge constraint at
    every sample.

    """

    def __init__(self, settings=None):
        self._settings = JointSettings() if settings is None else settings
        if not isinstance(self._settings, JointSettings):
            raise TypeError('settings must be a JointSettings')
        self.reset()

    @property
    def settings(self):
        """Return the current :class:`JointSettings`."""
        return self._settings

    def set_settings(self, settings):
        """Use new settings; the heading and kept motion carry over unless the given axes change.

        Parameters
        ----------
        settings : JointSettings

        """
        if not isinstance(settings, JointSettings):
            raise TypeError('settings must be a JointSettings')
        old = self._settings
        axes_changed = (settings.axis_prox, settings.axis_dist) != (old.axis_prox, old.axis_dist)
        self._settings = settings
        heading = self._new_heading()
        if self._heading.known and not axes_changed:
            heading.start(self._heading.time_s, self._heading.heading_rad,
                          self._heading.sigma_rad)
        self._heading = heading
        kept = self._buffer.window()
        self._buffer = _MotionBuffer(settings.axis_window_s, settings.axis_sample_rate_hz)
        for row in np.concatenate([np.asarray(k).reshape(len(kept[0]), -1) for k in kept],
                                  axis=1):
            self._buffer.add(row)
        if axes_changed:
            self._reset_axes()

    def _new_heading(self):
        s = self._settings
        return RelativeHeading(s.heading_sigma_rad, s.heading_correlation_s,
                               s.heading_rate_walk_rad_s2, s.heading_angle_walk_rad,
                               s.min_axis_horizontal, s.heading_initial_rate_sigma_rad_s)

    def reset(self):
        """Forget the axis (unless given), heading, kept motion and reference."""
        s = self._settings
        self._heading = self._new_heading()
        self._buffer = _MotionBuffer(s.axis_window_s, s.axis_sample_rate_hz)
        self._samples = 0
        self._reference = None
        self._reference_pending = False
        self._reset_axes()

    def _reset_axes(self):
        s = self._settings
        self._heading.reset()
        self._last_axis_try_s = -math.inf
        self._axis_reason = ''
        self._reference = None
        if s.axis_prox is not None:
            self._use_axes(s.axis_prox, s.axis_dist, 1.0, 0.0, 'known')
        else:
            self._axes = None
            self._alignment = None
            self._axis_quality = 0.0
            self._axis_sigma = math.inf
            self._axis_state = 'estimating'

    def _use_axes(self, axis_prox, axis_dist, quality, sigma_rad, state):
        self._axes = (np.asarray(axis_prox, dtype=float), np.asarray(axis_dist, dtype=float))
        self._alignment = shortest_arc_wxyz(self._axes[1], self._axes[0])
        self._axis_quality = quality
        self._axis_sigma = sigma_rad
        self._axis_state = state

    def set_axis(self, axis_prox, axis_dist):
        """Use known axes (one line in both sensor frames, pointing the same way)."""
        self.set_settings(self._settings.replace(axis_prox=tuple(axis_prox),
                                                 axis_dist=tuple(axis_dist)))

    def estimate_axis(self, window_s=None):
        """Estimate the axis now from the kept motion and use it if the motion showed it.

        Parameters
        ----------
        window_s : float, optional
            Use only the last this many seconds of the kept motion.

        Returns
        -------
        hinge_axis.AxisEstimate or None
            None when too little motion is kept (ten samples).

        """
        window = self._buffer.window(window_s)
        if len(window[0]) < 10:
            return None
        s = self._settings
        estimate = hinge_axis.estimate_axis(
            *window, s.axis_min_joint_rate_rad_s, s.axis_min_quality, s.axis_min_sign_margin,
            s.heading_correlation_s)
        if not estimate.accepted:
            self._axis_reason = estimate.reason
            if self._axes is None:
                self._axis_state = 'refused'
            return estimate
        self._axis_reason = ''
        j1, j2 = np.asarray(estimate.axis_prox), np.asarray(estimate.axis_dist)
        other_sign = False
        if self._axes is not None:
            # Keep the direction in use: the angle's sign stays put.
            if j1 @ self._axes[0] < 0.0:
                j1, j2 = -j1, -j2
            # The same j1 with the opposite j2 is the other relative sign: a heading half a
            # turn away, which the heading filter cannot walk to.
            other_sign = j2 @ self._axes[1] < 0.0
        if self._axes is None or other_sign or estimate.sigma_rad <= self._axis_sigma:
            self._use_axes(j1, j2, estimate.quality, estimate.sigma_rad, 'estimated')
            if other_sign or not self._heading.known:
                self._heading.start(float(window[0][-1]), estimate.heading_rad,
                                    s.heading_sigma_rad)
        return estimate

    def set_reference(self):
        """Take the next pose as the zero of the hinge angle and of the ISB segment frames."""
        self._reference_pending = True

    def status(self):
        """Return the current :class:`JointStatus`."""
        h = self._heading
        heading_state = 'unknown' if not h.known else ('holding' if h.held else 'tracking')
        return JointStatus(self._axis_state, self._axis_reason, heading_state,
                           self._reference is not None, self._samples)

    def update(self, t_s, q_prox_wxyz, gyro_prox_rad_s, accel_prox_m_s2,
               q_dist_wxyz, gyro_dist_rad_s, accel_dist_m_s2):
        """Advance by one pair of samples taken at ``t_s``.

        Parameters
        ----------
        t_s : float
            Time of both samples, s, increasing from call to call.
        q_prox_wxyz, q_dist_wxyz : sequence of 4 float
            Each filter's orientation, sensor -> its world.
        gyro_prox_rad_s, gyro_dist_rad_s : sequence of 3 float
            Rates with the offsets removed, sensor frames.
        accel_prox_m_s2, accel_dist_m_s2 : sequence of 3 float
            Specific forces, sensor frames.

        Returns
        -------
        JointEstimate
            A pair with a non-finite value is not used; its output is NaN.

        """
        out = self.update_batch([t_s], [q_prox_wxyz], [gyro_prox_rad_s], [accel_prox_m_s2],
                                [q_dist_wxyz], [gyro_dist_rad_s], [accel_dist_m_s2])
        fields = [tuple(v[0]) if np.ndim(v) > 1 else float(v[0]) for v in out[:-1]]
        for i in (5, 6):
            fields[i] = None if not np.all(np.isfinite(fields[i])) else fields[i]
        return JointEstimate(*fields, out[-1])

    def update_batch(self, t_s, q_prox_wxyz, gyro_prox_rad_s, accel_prox_m_s2,
                     q_dist_wxyz, gyro_dist_rad_s, accel_dist_m_s2):
        """Advance over arrays of paired samples, exactly as :meth:`update` per pair would.

        Parameters
        ----------
        t_s : array_like, shape (N,)
        q_prox_wxyz, q_dist_wxyz : array_like, shape (N, 4)
        gyro_prox_rad_s, accel_prox_m_s2, gyro_dist_rad_s, accel_dist_m_s2 : array_like
            Shape (N, 3); as for :meth:`update`.

        Returns
        -------
        tuple
            The :class:`JointEstimate` fields as arrays with one row per pair
            (axes NaN while unknown), then the final :class:`JointStatus`.

        """
        t = np.asarray(t_s, dtype=float)
        n = len(t)
        values = (q_prox_wxyz, gyro_prox_rad_s, accel_prox_m_s2, q_dist_wxyz, gyro_dist_rad_s,
                  accel_dist_m_s2)
        columns = [np.asarray(v, dtype=float).reshape(n, -1) for v in values]
        rows = np.concatenate([t[:, None]] + columns, axis=1)
        finite = np.all(np.isfinite(rows), axis=1)
        rows[~finite, 1:] = (1.0, 0.0, 0.0, 0.0) + (0.0,) * 6 + (1.0, 0.0, 0.0, 0.0) + (0.0,) * 6
        q_p, q_d = rows[:, 1:5], rows[:, 11:15]
        rot_p, rot_d = quaternion.rotation_matrix(q_p), quaternion.rotation_matrix(q_d)
        heading = np.zeros(n)
        known = np.zeros(n, dtype=bool)
        sigma = np.full(n, UNKNOWN_SIGMA_RAD)
        axes = np.full((n, 2, 3), np.nan)
        quality = np.zeros(n)
        zero = np.zeros(n)
        frames = np.full((n, 2, 4), np.nan)
        for i in range(n):
            if finite[i]:
                self._advance(rows[i], rot_p[i], rot_d[i])
            h = self._heading
            heading[i], sigma[i], known[i] = h.heading_rad, h.sigma_rad, h.known
            quality[i] = self._axis_quality
            if self._axes is None:
                continue
            axes[i] = self._axes
            if self._reference_pending and finite[i] and known[i]:
                self._take_reference(rot_p[i], rot_d[i], q_p[i], q_d[i], heading[i])
            if self._reference is not None:
                zero[i], frames[i] = self._reference
        has_axes = np.isfinite(axes[:, 0, 0])
        j1 = np.where(has_axes[:, None], axes[:, 0], (0.0, 0.0, 1.0))
        j2 = np.where(has_axes[:, None], axes[:, 1], (0.0, 0.0, 1.0))
        q_free = self._free(q_p, q_d, heading)
        alignment = _shortest_arcs_wxyz(j2, j1)
        angle_abs = twist_angle_rad(quaternion.multiply(q_free, quaternion.conjugate(alignment)),
                                    j1)
        q_hinge = quaternion.multiply(quaternion.from_rotation_vector(angle_abs[:, None] * j1),
                                      alignment)
        angle = np.where(has_axes, (angle_abs - zero + np.pi) % (2.0 * np.pi) - np.pi, np.nan)
        q_out = np.where((has_axes & (self._settings.output == 'hinge'))[:, None], q_hinge,
                         q_free)
        # Distal segment -> proximal segment: S_p^T R_rel S_d.
        isb = isb_angles_rad(quaternion.multiply(
            quaternion.conjugate(np.nan_to_num(frames[:, 0], nan=1.0)),
            quaternion.multiply(q_out, np.nan_to_num(frames[:, 1], nan=1.0))))
        isb[~np.isfinite(frames[:, 0, 0])] = np.nan
        # Without delta the two filters' worlds are an unknown turn apart: no output, rather
        # than one wrong by that turn that a consumer could not tell from a right one.
        for value in (q_out, q_free, angle, isb):
            value[~(finite & known)] = np.nan
        heading[~known] = np.nan
        return (q_out, q_free, angle, heading, sigma, np.where(has_axes[:, None], j1, np.nan),
                np.where(has_axes[:, None], j2, np.nan), quality, isb, self.status())

    @staticmethod
    def _free(q_p, q_d, heading_rad):
        """``conj(q_p) ⊗ Rz(delta) ⊗ q_d``."""
        return quaternion.multiply(quaternion.conjugate(q_p), quaternion.multiply(
            quaternion.axis_quaternion(2, heading_rad), q_d))

    def _take_reference(self, rot_p, rot_d, q_p, q_d, heading_rad):
        """Zero of the hinge angle and the ISB segment frames from this pose."""
        q_free = self._free(q_p, q_d, heading_rad)
        zero = float(twist_angle_rad(quaternion.multiply(
            q_free, quaternion.conjugate(self._alignment)), self._axes[0]))
        frames = np.stack([segment_frame_wxyz(rot_p[2], self._axes[0]),
                           segment_frame_wxyz(rot_d[2], self._axes[1])])
        self._reference = (zero, frames)
        self._reference_pending = False

    def _advance(self, row, rot_p, rot_d):
        """Take one finite pair into the kept motion, the axis estimate and the heading."""
        t_s = float(row[0])
        self._samples += 1
        s = self._settings
        g_p, g_d = row[5:8], row[15:18]
        if max(g_p @ g_p, g_d @ g_d) > s.motion_threshold_rad_s ** 2:
            self._buffer.add(row)
        if (s.axis_prox is None and self._buffer.motion_s >= s.axis_min_motion_s
                and t_s - self._last_axis_try_s >= s.axis_update_period_s):
            self._last_axis_try_s = t_s
            self.estimate_axis()
        if self._axes is not None:
            self._heading.update(t_s, rot_p @ self._axes[0], rot_d @ self._axes[1])


def _shortest_arcs_wxyz(v_from, v_to):
    """:func:`shortest_arc_wxyz` over stacks of vectors, computed once per distinct pair."""
    pairs, inverse = np.unique(np.concatenate([v_from, v_to], axis=1), axis=0,
                               return_inverse=True)
    arcs = np.stack([shortest_arc_wxyz(p[:3], p[3:]) for p in pairs])
    return arcs[inverse.reshape(-1)]
