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

"""Hinge axis of a joint from the gyros and accelerometers of the IMUs on its two segments.

A hinge turns the distal segment like the proximal one plus a rotation
about one axis: ``w_d = R_rel^T w_p + dtheta/dt j2`` with ``j1 = R_rel j2``
(sensor frames; ``R_rel`` the distal-to-proximal rotation).  Two ways to
find the axis from a window of motion, chosen by what the motion shows:

* Planar motion (each segment turns about one axis of its own frame, as a
  pendulum or a robot link on a parallel axis): then the axis is that one.
  If ``w_p = a(t) u`` and ``w_d = b(t) v``, the hinge equation reads
  ``b v = a R_rel^T u + dtheta/dt j2``, which for rates ``a`` and
  ``dtheta/dt`` that do not move in proportion holds only with
  ``j2 || v || R_rel^T u``.  The principal axes of the two gyros are exact
  here, while the relative rate below is ill-conditioned (it subtracts two
  nearly equal rates, each carrying the filters' tilt error).
* Otherwise: the relative rate in the proximal frame,
  ``u = R_p^T Rz(delta) R_d w_d - w_p``, turns about ``j1`` only when the
  relative heading ``delta`` of the two filters is right; ``delta`` minimises
  the energy of ``u`` off its principal axis, and that axis is ``j1``.

Either way the relative sign of ``j1`` and ``j2`` is the hard part: in a
planar swing about a horizontal axis, ``-j2`` with the heading half a turn
away fits the gyros exactly as well (Olsson et al. 2020's estimate fails
here).  What tells them apart is the joint centre: one point of both
segments, with one acceleration.  Each hypothesis is scored by how badly a
joint centre explains the two accelerometers in the common world
(:func:`joint_centre_residual_m_s2`; Seel et al. 2012, Eq. 3, solved for
the lever arms as a linear least-squares problem) and by how far the two
world axes disagree; a heading off by 180 deg turns the sideways
acceleration of the joint centre around and cannot pass the first.
"""

import math
from typing import NamedTuple

import numpy as np

from imu_dcm_fusion.core import quaternion

_HEADING_GRID = 360
_PLANAR_SHARE = 0.95
"""A segment turns about one axis when that axis holds this share of its rate energy."""


class AxisEstimate(NamedTuple):
    """The hinge axis found in a window of motion, or why none was."""

    axis_prox: tuple
    """Unit axis, proximal sensor frame."""
    axis_dist: tuple
    """Unit axis, distal sensor frame: the same line, pointing the same way."""
    sigma_rad: float
    """Rough standard deviation of the axis direction, rad."""
    quality: float
    """0..1: the share of the rotation about the axis (1 for a perfect hinge)."""
    heading_rad: float
    """Relative heading of the two filters' worlds the axes imply over the window."""
    sign_margin: float
    """How many times worse the other relative sign explains the motion (1: undecided)."""
    joint_rate_rad_s: float
    """RMS rotation rate of the joint over the window."""
    planar: bool
    """True when each segment turned about one axis (the principal-axis estimate)."""
    accepted: bool
    """False when the motion could not show the axis."""
    reason: str
    """Why the estimate was refused; '' when accepted."""


def heading_fit_rad(world_prox, world_dist):
    """Turn about world z that best takes the distal world axes onto the proximal ones.

    Maximises ``sum a . Rz(delta) b`` over the samples:
    ``delta = atan2(sum (b_h x a_h)_z, sum b_h . a_h)`` (``_h``: horizontal
    part), so each sample weighs by the product of its horizontal lengths
    and a vertical axis adds nothing.

    Parameters
    ----------
    world_prox, world_dist : numpy.ndarray, shape (N, 3)
        ``R_p j1`` and ``R_d j2``.

    Returns
    -------
    float

    """
    a, b = world_prox, world_dist
    cross = np.sum(b[:, 0] * a[:, 1] - b[:, 1] * a[:, 0])
    dot = np.sum(b[:, 0] * a[:, 0] + b[:, 1] * a[:, 1])
    return math.atan2(cross, dot)


def _skew(v):
    """Cross-product matrices ``[v]x`` of a stack of vectors."""
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], -1),
                     np.stack([v[:, 2], z, -v[:, 0]], -1),
                     np.stack([-v[:, 1], v[:, 0], z], -1)], 1)


def joint_centre_residual_m_s2(t_s, rot_prox, gyro_prox, accel_prox, rot_dist, gyro_dist,
                               accel_dist):
    """RMS disagreement of the joint centre's acceleration as the two segments see it.

    The joint centre at ``r1`` (proximal frame) and ``r2`` (distal frame)
    has one acceleration; a sensor sees it as ``a - K r`` with
    ``K = [dw/dt]x + [w]x^2`` (Seel et al. 2012, Eq. 3), and both, turned
    into the world, agree (gravity cancels).  ``r1, r2`` are the linear
    least-squares fit; the residual is what no joint centre explains.

    Parameters
    ----------
    t_s : numpy.ndarray, shape (N,)
    rot_prox, rot_dist : numpy.ndarray, shape (N, 3, 3)
        Sensor->world rotations, the distal one with the heading hypothesis.
    gyro_prox, accel_prox, gyro_dist, accel_dist : numpy.ndarray, shape (N, 3)

    Returns
    -------
    float

    """
    def k_matrix(gyro):
        w = _skew(gyro)
        return _skew(np.gradient(gyro, t_s, axis=0)) + w @ w

    left = np.concatenate([-rot_prox @ k_matrix(gyro_prox), rot_dist @ k_matrix(gyro_dist)],
                          axis=2).reshape(-1, 6)
    right = (np.einsum('nij,nj->ni', rot_dist, accel_dist)
             - np.einsum('nij,nj->ni', rot_prox, accel_prox)).reshape(-1)
    solution, *_ = np.linalg.lstsq(left, right, rcond=1e-9)
    return math.sqrt(np.mean((right - left @ solution) ** 2))


class _RelativeRate:
    """The relative rate ``u(delta)`` in the proximal frame as a function of the heading.

    ``Rz(delta) v = cos(delta) v_h + sin(delta) (z x v_h) + v_z``, so
    ``u = cos(delta) p + sin(delta) q + r`` and its scatter matrix is a
    quadratic form in ``(cos, sin, 1)`` whose nine blocks are summed once.
    """

    def __init__(self, rot_prox, gyro_prox, rot_dist, gyro_dist):
        world = np.einsum('nij,nj->ni', rot_dist, gyro_dist)
        turned = np.stack([-world[:, 1], world[:, 0], np.zeros(len(world))], axis=1)

        def to_prox(v):
            return np.einsum('nji,nj->ni', rot_prox, v)

        parts = (to_prox(world * (1.0, 1.0, 0.0)), to_prox(turned),
                 to_prox(world * (0.0, 0.0, 1.0)) - gyro_prox)
        self._blocks = [[a.T @ b for b in parts] for a in parts]

    def scatter(self, heading_rad):
        """Return ``sum u u^T`` at each heading, shape ``heading.shape + (3, 3)``."""
        h = np.asarray(heading_rad, dtype=float)
        w = (np.cos(h), np.sin(h), np.ones_like(h))
        return sum(np.multiply.outer(w[i] * w[j], self._blocks[i][j])
                   for i in range(3) for j in range(3))


def _off_axis(scatter):
    """Energy off the principal axis: the sum of the two smaller eigenvalues."""
    values = np.linalg.eigvalsh(scatter)
    return values[..., 0] + values[..., 1]


def _refine(relative, heading_rad, step_rad):
    """Parabolic refinement of a grid minimum of the off-axis energy."""
    for _ in range(3):
        c = _off_axis(relative.scatter(heading_rad + np.array([-step_rad, 0.0, step_rad])))
        curvature = c[0] - 2.0 * c[1] + c[2]
        if curvature > 0.0:
            heading_rad += 0.5 * step_rad * (c[0] - c[2]) / curvature
        step_rad /= 4.0
    return float(heading_rad)


def _principal(rate):
    """Principal axis of a stack of rates and its share of the energy."""
    values, vectors = np.linalg.eigh(rate.T @ rate)
    return vectors[:, 2], float(values[2] / max(np.sum(values), 1e-12))


def _candidates(rot_prox, gyro_prox, rot_dist, gyro_dist, relative):
    """Return the two relative-sign hypotheses ``(j1, j2, heading)``; is the motion planar."""
    j1, share_prox = _principal(gyro_prox)
    j2, share_dist = _principal(gyro_dist)
    if min(share_prox, share_dist) >= _PLANAR_SHARE:
        out = []
        for sign in (1.0, -1.0):
            heading = heading_fit_rad(rot_prox @ j1, rot_dist @ (sign * j2))
            out.append((j1, sign * j2, heading))
        return out, True
    grid = np.linspace(-math.pi, math.pi, _HEADING_GRID, endpoint=False)
    off = _off_axis(relative.scatter(grid))
    first = int(np.argmin(off))
    far = np.abs((grid - grid[first] + math.pi) % (2.0 * math.pi) - math.pi) >= math.pi / 2.0
    second = int(np.flatnonzero(far)[np.argmin(off[far])])
    out = []
    for index in (first, second):
        heading = _refine(relative, grid[index], grid[1] - grid[0])
        axis_prox = np.linalg.eigh(relative.scatter(heading))[1][:, 2]
        turn = quaternion.rotation_matrix(quaternion.axis_quaternion(2, heading))
        # The same line in the distal frame, R_d^T Rz^T R_p j1, averaged over the window.
        axis_dist = np.einsum('nji,nj->i', turn @ rot_dist, rot_prox @ axis_prox)
        out.append((axis_prox, axis_dist / np.linalg.norm(axis_dist), heading))
    return out, False


def estimate_axis(t_s, q_prox, gyro_prox, accel_prox, q_dist, gyro_dist, accel_dist,
                  min_joint_rate_rad_s, min_quality, min_sign_margin, correlation_s=1.0):
    """Estimate the hinge axis in both sensor frames from a window of paired samples.

    Parameters
    ----------
    t_s : numpy.ndarray, shape (N,)
    q_prox, q_dist : numpy.ndarray, shape (N, 4)
        Orientations from each segment's filter (each with its own heading).
    gyro_prox, accel_prox, gyro_dist, accel_dist : numpy.ndarray, shape (N, 3)
        Offset-free rates, rad/s, and specific forces, m/s^2, sensor frames.
    min_joint_rate_rad_s : float
        Refused when the joint's RMS rate is below this.
    min_quality : float
        Refused when ``quality`` is below this.
    min_sign_margin : float
        Refused when the other relative sign is not this many times worse.
    correlation_s : float
        Time over which errors stay alike, for ``sigma_rad``.

    Returns
    -------
    AxisEstimate

    """
    t = np.asarray(t_s, dtype=float)
    gyro_prox = np.asarray(gyro_prox, dtype=float)
    gyro_dist = np.asarray(gyro_dist, dtype=float)
    rot_prox = quaternion.rotation_matrix(q_prox)
    rot_dist = quaternion.rotation_matrix(q_dist)
    relative = _RelativeRate(rot_prox, gyro_prox, rot_dist, gyro_dist)
    candidates, planar = _candidates(rot_prox, gyro_prox, rot_dist, gyro_dist, relative)
    scored = []
    for j1, j2, heading in candidates:
        turned = quaternion.rotation_matrix(quaternion.axis_quaternion(2, heading)) @ rot_dist
        mismatch = np.linalg.norm(rot_prox @ j1 - turned @ j2, axis=1)
        accel_rms = joint_centre_residual_m_s2(t, rot_prox, gyro_prox, accel_prox, turned,
                                               gyro_dist, accel_dist)
        # The floors keep a perfect fit of either kind from deciding alone.
        score = (math.sqrt(np.mean(mismatch ** 2)) + 1e-3) * (accel_rms + 1e-2)
        scored.append((score, j1, j2, heading))
    scored.sort(key=lambda c: c[0])
    (score, j1, j2, heading), (other, *_) = scored
    values = np.linalg.eigvalsh(relative.scatter(heading))
    on = float(np.sum(relative.scatter(heading) @ j1 * j1))
    total = float(np.sum(values)) + 1e-12
    joint_rate = math.sqrt(max(on, 0.0) / len(t))
    if planar:
        quality = min(_principal(gyro_prox)[1], _principal(gyro_dist)[1])
    else:
        quality = on / total
    duration_s = max(float(t[-1] - t[0]), correlation_s)
    sigma = (math.atan(math.sqrt(max(1.0 - quality, 0.0) / max(quality, 1e-12)))
             / math.sqrt(duration_s / correlation_s))
    reason = ''
    if joint_rate < min_joint_rate_rad_s:
        reason = 'the joint did not move enough'
    elif quality < min_quality:
        reason = 'the motion is not a hinge about one axis'
    elif other < min_sign_margin * score:
        reason = 'the relative sign of the axes is ambiguous'
    return AxisEstimate(tuple(j1), tuple(j2), sigma, quality, heading, other / score,
                        joint_rate, planar, not reason, reason)
