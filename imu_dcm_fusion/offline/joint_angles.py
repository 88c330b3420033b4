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

"""Joint angles from two recordings: each segment's filter, then the joint core on the pair.

What the joint node does, offline: each recording runs through its own
:class:`~imu_dcm_fusion.core.fusion.DcmFilter` sample by sample (the
orientation and the gyro with the learnt offset removed, as ``imu/data``
carries them), the distal stream is paired with each proximal sample as
the joint node pairs them (``core.pairing.StreamPairer``: slerp between
the two distal samples around the stamp, the newest held by its rate
across a gap or at the end), and the joint core
(:class:`~imu_dcm_fusion.core.joint.JointEstimator`) runs over the pairs.
:func:`score` gives the errors against the truth where both recordings
carry it (the relative orientation's total angle
and the hinge angle, RMSE over the moving samples after ``score_after_s``).
"""

import math

import numpy as np

from imu_dcm_fusion.core import fusion, joint, metrics, pairing, quaternion

COLUMNS = ('time', 'qw', 'qx', 'qy', 'qz', 'hinge_angle_rad', 'flexion_rad', 'adduction_rad',
           'rotation_rad', 'heading_rad', 'heading_sigma_rad')
"""Output columns: the relative orientation (distal sensor -> proximal sensor), the angles,
the relative heading of the two filters' worlds and its standard deviation; all but the time
and the standard deviation NaN until the relative heading is known (``core.joint``)."""


def filter_segment(rec, settings=None):
    """Run a fresh filter over a recording as the node does, one sample at a time.

    Returns
    -------
    q_wxyz : numpy.ndarray, shape (N, 4)
    gyro_rad_s : numpy.ndarray, shape (N, 3)
        The gyro less the offset the filter held at each sample.

    """
    f = fusion.DcmFilter(settings)
    n = len(rec)
    q = np.empty((n, 4))
    gyro = np.empty((n, 3))
    for i, dt_s in enumerate(rec.dt_s):
        estimate = f.update(rec.gyro_rad_s[i], rec.accel_m_s2[i], dt_s)
        q[i] = estimate.quaternion_wxyz
        gyro[i] = rec.gyro_rad_s[i] - np.asarray(estimate.status.gyro_offset_rad_s)
    return q, gyro


def truth_at(time_s, q_wxyz, t_s):
    """Return a stream's true orientation at times ``t_s`` (nlerp between samples), to score.

    Times outside the stream, and rows next to a truth dropout (NaN), get NaN.
    """
    t_s = np.asarray(t_s, dtype=float)
    upper = np.clip(np.searchsorted(time_s, t_s), 1, len(time_s) - 1)
    lower = upper - 1
    span = time_s[upper] - time_s[lower]
    w = np.clip((t_s - time_s[lower]) / np.where(span > 0.0, span, 1.0), 0.0, 1.0)[:, None]
    # Over one sample interval nlerp is within 1e-6 rad of slerp at 100 deg/s and 100 Hz.
    q_lo, q_hi = q_wxyz[lower], q_wxyz[upper]
    q_hi = q_hi * np.sign(np.sum(q_lo * q_hi, axis=1, keepdims=True) + 1e-300)
    q = (1.0 - w) * q_lo + w * q_hi
    # Not quaternion.normalize: NaN rows stay NaN here.
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    q[(t_s < time_s[0]) | (t_s > time_s[-1])] = np.nan
    return q


def pair_by_stamp(proximal_time_s, distal_time_s, distal_q_wxyz, distal_gyro_rad_s,
                  distal_accel_m_s2, settings=pairing.PairingSettings()):
    """Return the distal stream's state at each proximal time, paired as the joint node pairs.

    Both streams go through a :class:`~imu_dcm_fusion.core.pairing.StreamPairer`
    in stamp order, as they would reach the node; the distal sample comes
    first on equal stamps.

    Returns
    -------
    q_wxyz, gyro_rad_s, accel_m_s2 : numpy.ndarray
        Shapes (N, 4), (N, 3), (N, 3) for the N proximal times; NaN where
        the proximal sample stays unpaired (before the distal stream, or
        in a gap longer than the pairer holds).

    """
    lead_ns = np.round(np.asarray(proximal_time_s) * 1e9).astype(np.int64)
    other_ns = np.round(np.asarray(distal_time_s) * 1e9).astype(np.int64)
    pairer = pairing.StreamPairer(settings)
    out = np.full((len(lead_ns), 10), np.nan)
    taken = []  # proximal indices in the order their pairs come out
    pairs = []
    j = 0
    for i, t_ns in enumerate(lead_ns):
        while j < len(other_ns) and other_ns[j] <= t_ns:
            pairs += pairer.take(pairing.OTHER, pairing.StreamSample(
                int(other_ns[j]), tuple(distal_q_wxyz[j]), tuple(distal_gyro_rad_s[j]),
                tuple(distal_accel_m_s2[j])))
            j += 1
        # The lead's own values do not matter to the pairing: its stamp does.
        new = pairer.take(pairing.LEAD, pairing.StreamSample(
            int(t_ns), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
        if pairer.last_refused is None:
            taken.append(i)
        pairs += new
    pairs += pairer.finish()
    for i, pair in zip(taken, pairs):
        if pair.other is not None:
            out[i] = pair.other.q_wxyz + pair.other.gyro_rad_s + pair.other.accel_m_s2
    return out[:, :4], out[:, 4:7], out[:, 7:]


def joint_angles(proximal, distal, filter_settings=None, joint_settings=None,
                 reference_time_s=None):
    """Run both filters and the joint core; return the output columns and the estimator.

    Parameters
    ----------
    proximal, distal : Recording
    filter_settings : FilterSettings, optional
        For both filters (defaults).
    joint_settings : JointSettings, optional
    reference_time_s : float, optional
        Take the pose at the first proximal sample at or after this time as
        the reference (zero hinge angle, ISB segment frames).

    Returns
    -------
    dict
        ``{column: array}`` for :data:`COLUMNS`, plus ``axis_prox`` and
        ``axis_dist`` (N, 3) per sample.
    JointEstimator

    """
    q_p, gyro_p = filter_segment(proximal, filter_settings)
    q_d, gyro_d = filter_segment(distal, filter_settings)
    t = proximal.time_s
    q_d, gyro_d, accel_d = pair_by_stamp(t, distal.time_s, q_d, gyro_d, distal.accel_m_s2)
    estimator = joint.JointEstimator(joint_settings)
    split = len(t) if reference_time_s is None else int(np.searchsorted(t, reference_time_s))
    parts = []
    for part in (slice(0, split), slice(split, len(t))):
        if part.start == split and reference_time_s is not None:
            estimator.set_reference()
        if part.stop > part.start:
            parts.append(estimator.update_batch(t[part], q_p[part], gyro_p[part],
                                                proximal.accel_m_s2[part], q_d[part],
                                                gyro_d[part], accel_d[part])[:-1])
    q_rel, _, angle, heading, sigma, axis_prox, axis_dist, _, isb = (
        np.concatenate(column) for column in zip(*parts))
    out = {'time': t, 'hinge_angle_rad': angle, 'heading_rad': heading,
           'heading_sigma_rad': sigma, 'axis_prox': axis_prox, 'axis_dist': axis_dist}
    out.update(zip(('qw', 'qx', 'qy', 'qz'), q_rel.T))
    out.update(zip(('flexion_rad', 'adduction_rad', 'rotation_rad'), isb.T))
    return out, estimator


def score(proximal, distal, out, score_after_s=10.0):
    """Errors against the truth of both recordings (on the proximal time base).

    Relative orientation: the total angle of ``conj(q_rel) ⊗ q_rel_true``.
    Hinge angle: against the twist of the true relative orientation about
    the estimated axis, both from their own zero (the mean difference over
    the scored samples is removed; the sign follows the estimated axis).

    Returns
    -------
    dict or None
        None when either recording has no truth.

    """
    if proximal.truth_wxyz is None or distal.truth_wxyz is None:
        return None
    t = proximal.time_s
    truth_d = truth_at(distal.time_s, distal.truth_wxyz, t)
    nearest = np.clip(np.searchsorted(distal.time_s, t), 0, len(distal) - 1)
    moving_d = distal.scored()[nearest]
    q_true = quaternion.multiply(quaternion.conjugate(proximal.truth_wxyz), truth_d)
    q_est = np.stack([out['qw'], out['qx'], out['qy'], out['qz']], axis=1)
    mask = proximal.scored() & moving_d & (t >= t[0] + score_after_s)
    mask &= np.all(np.isfinite(q_true), axis=1)
    has_output = mask & np.isfinite(out['hinge_angle_rad'])
    result = {'scored_samples': int(mask.sum()),
              'samples_without_axis': int(mask.sum() - has_output.sum()),
              'relative_rmse_deg': math.nan, 'hinge_rmse_deg': math.nan}
    if not has_output.any():
        return result
    result['relative_rmse_deg'] = math.degrees(metrics.rmse(
        metrics.total_error_rad(q_est, q_true), has_output))
    first = np.flatnonzero(has_output)[0]
    true_angle = joint.twist_angle_rad(
        quaternion.multiply(q_true, quaternion.conjugate(q_true[first])), out['axis_prox'])
    error = metrics.wrap_angle_rad(out['hinge_angle_rad'] - true_angle)
    offset = math.atan2(np.mean(np.sin(error[has_output])), np.mean(np.cos(error[has_output])))
    result['hinge_rmse_deg'] = math.degrees(metrics.rmse(
        metrics.wrap_angle_rad(error - offset), has_output))
    return result
