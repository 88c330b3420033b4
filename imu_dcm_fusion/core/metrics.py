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

"""Accuracy metrics: BROAD's orientation errors and the paper's drift and noise.

Orientation errors follow the BROAD benchmark (Laidig et al., Data 6(7):72,
2021): with ``q_err = q_est ⊗ conj(q_true)`` (both body->ENU), the
*inclination* error is ``2 acos(sqrt(w^2 + z^2))``, the *heading* error
``2 atan(|z / w|)`` and the *total* error ``2 acos(|w|)``.  Drift and noise
are the quantities of the paper's Tables 1 and 2.

BROAD takes its truth's north for magnetic north; where a recording has a
magnetometer, :func:`truth_north_on_field` turns the truth about the
vertical so that the measured field points north, which scores a 9-axis
filter's heading rather than the offset between the two norths.
"""

import math


import numpy as np

from imu_dcm_fusion.core import quaternion


def _error_quaternion(q_est, q_true):
    return quaternion.multiply(q_est, quaternion.conjugate(q_true))


def inclination_error_rad(q_est, q_true):
    """Inclination (heading-free) error per sample, rad, in [0, pi].

    BROAD's ``2 acos(sqrt(w^2 + z^2))``, computed as the equal
    ``2 atan2(sqrt(x^2 + y^2), sqrt(w^2 + z^2))``: acos near 1 would turn a
    quaternion norm off by 1e-12 into an error of 1e-6 rad.
    """
    e = _error_quaternion(q_est, q_true)
    return 2.0 * np.arctan2(np.hypot(e[..., 1], e[..., 2]), np.hypot(e[..., 0], e[..., 3]))


def heading_error_rad(q_est, q_true):
    """Heading error per sample, rad, in [0, pi]."""
    e = _error_quaternion(q_est, q_true)
    return 2.0 * np.arctan2(np.abs(e[..., 3]), np.abs(e[..., 0]))


def total_error_rad(q_est, q_true):
    """Total rotation angle between estimate and truth per sample, rad, in [0, pi].

    BROAD's ``2 acos(|w|)``, computed as the equal, well-conditioned
    ``2 atan2(|(x, y, z)|, |w|)``.
    """
    e = _error_quaternion(q_est, q_true)
    return 2.0 * np.arctan2(np.linalg.norm(e[..., 1:], axis=-1), np.abs(e[..., 0]))


def rmse(values, mask=None):
    """Root mean square of ``values`` over ``mask``; NaN when nothing is selected."""
    values = np.asarray(values, dtype=float)
    if mask is not None:
        values = values[mask]
    if values.size == 0:
        return float('nan')
    return float(np.sqrt(np.mean(values ** 2)))


def wrap_angle_rad(angle_rad):
    """Wrap angles into [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


def drift_rad(time_s, angle_rad, window_s=None, average_s=1.0):
    """Change of an angle over a window, as in the paper's "Drift 5 min".

    The angle is unwrapped, averaged over ``average_s`` at both ends of the
    window (so that noise does not count as drift), and the end value minus
    the start value is returned.

    Parameters
    ----------
    time_s : numpy.ndarray, shape (N,)
    angle_rad : numpy.ndarray, shape (N,) or (N, K)
    window_s : float or None
        Length from the first sample; None takes the whole record.
    average_s : float

    Returns
    -------
    float or numpy.ndarray
        Signed drift, rad (one per column for a 2-D input).

    """
    time_s = np.asarray(time_s, dtype=float)
    angle = np.unwrap(np.asarray(angle_rad, dtype=float), axis=0)
    end = time_s[0] + window_s if window_s is not None else time_s[-1]
    start_mask = time_s <= time_s[0] + average_s
    end_mask = (time_s <= end) & (time_s >= end - average_s)
    return angle[end_mask].mean(axis=0) - angle[start_mask].mean(axis=0)


def noise_rmse_rad(time_s, angle_rad):
    """Noise of an angle: RMS of its residual about a straight-line fit, rad.

    The paper's Table 1 reports an RMSE that is tiny for the drifting
    gyro-only estimate, so it measures the scatter about the trend, not
    the distance from the start value; a line fit removes the drift.

    Parameters
    ----------
    time_s : numpy.ndarray, shape (N,)
    angle_rad : numpy.ndarray, shape (N,) or (N, K)

    Returns
    -------
    float or numpy.ndarray

    """
    time_s = np.asarray(time_s, dtype=float)
    angle = np.unwrap(np.asarray(angle_rad, dtype=float), axis=0)
    design = np.stack([np.ones_like(time_s), time_s - time_s.mean()], axis=1)
    coef, *_ = np.linalg.lstsq(design, angle, rcond=None)
    residual = angle - design @ coef
    return np.sqrt(np.mean(residual ** 2, axis=0))


def field_north_offset_rad(q_true, mag):
    """Azimuth of the measured field in the truth's frame, east of the truth's north, rad.

    The circular mean over the samples of ``atan2(f_x, f_y)`` with
    ``f = q_true ⊗ m ⊗ conj(q_true)`` the field rotated into the truth's
    ENU frame.

    Parameters
    ----------
    q_true : numpy.ndarray, shape (N, 4)
    mag : numpy.ndarray, shape (N, 3)
        Field samples, body frame, any unit; rows with a NaN are skipped.

    Returns
    -------
    float
        NaN when no sample has both.

    """
    keep = np.all(np.isfinite(q_true), axis=1) & np.all(np.isfinite(mag), axis=1)
    if not np.any(keep):
        return float('nan')
    f = quaternion.rotate(q_true[keep], mag[keep])
    azimuth = np.arctan2(f[:, 0], f[:, 1])
    return float(np.arctan2(np.mean(np.sin(azimuth)), np.mean(np.cos(azimuth))))


def truth_north_on_field(recording):
    """Return the recording's truth turned about the vertical so that its field points north.

    The angle is :func:`field_north_offset_rad` over the scored samples
    (``Recording.scored``), one for the whole recording.

    Returns
    -------
    truth_wxyz : numpy.ndarray, shape (N, 4)
    offset_rad : float
        The angle the truth was turned by.

    """
    mask = recording.scored()
    offset = field_north_offset_rad(recording.truth_wxyz[mask], recording.mag_t[mask])
    if math.isnan(offset):
        return recording.truth_wxyz, offset
    turn = np.array([math.cos(0.5 * offset), 0.0, 0.0, math.sin(0.5 * offset)])
    return quaternion.multiply(turn, recording.truth_wxyz), offset


def _rmse_deg(error_rad, q_est, q_true):
    return float(np.degrees(rmse(error_rad(q_est, q_true))))


def score(q_est, recording):
    """BROAD scores of an estimate against a recording's truth.

    Parameters
    ----------
    q_est : numpy.ndarray, shape (N, 4)
    recording : Recording
        With ``truth_wxyz``; scored samples as in ``Recording.scored``.

    Returns
    -------
    dict
        ``samples`` scored and ``inclination_rmse_deg``,
        ``heading_rmse_deg``, ``total_rmse_deg`` (NaN without truth), by
        BROAD's rule.  With a magnetometer (``recording.mag_t``) also
        ``field_north_heading_rmse_deg`` and ``field_north_total_rmse_deg``
        against :func:`truth_north_on_field`, and the angle it turned the
        truth by, ``field_north_offset_deg`` (inclination is the same
        either way).

    """
    mask = recording.scored()
    has_mag = recording.mag_t is not None
    nan = float('nan')
    if not np.any(mask):
        result = {'samples': 0, 'inclination_rmse_deg': nan, 'heading_rmse_deg': nan,
                  'total_rmse_deg': nan}
        if has_mag:
            result.update(field_north_heading_rmse_deg=nan, field_north_total_rmse_deg=nan,
                          field_north_offset_deg=nan)
        return result
    q_est = np.asarray(q_est)[mask]
    q_true = recording.truth_wxyz[mask]
    result = {
        'samples': int(mask.sum()),
        'inclination_rmse_deg': _rmse_deg(inclination_error_rad, q_est, q_true),
        'heading_rmse_deg': _rmse_deg(heading_error_rad, q_est, q_true),
        'total_rmse_deg': _rmse_deg(total_error_rad, q_est, q_true),
    }
    if has_mag:
        truth, offset = truth_north_on_field(recording)
        result.update(field_north_heading_rmse_deg=_rmse_deg(heading_error_rad, q_est,
                                                             truth[mask]),
                      field_north_total_rmse_deg=_rmse_deg(total_error_rad, q_est,
                                                           truth[mask]),
                      field_north_offset_deg=float(np.degrees(offset)))
    return result
