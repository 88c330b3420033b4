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

"""Rest segmentation: where a recording holds still, and which rests share a pose.

:func:`find_rest` finds the segments where gyro and accelerometer are
steady over a window and drops those whose gravity direction crept while
they lasted; :func:`group_poses` merges rests in the same orientation into
poses; :func:`coverage_deg` says how well the poses cover the axes.
"""

import dataclasses
import math

import numpy as np

from imu_dcm_fusion.calibration.calibration_settings import CalibrationSettings, HALF_AXES
from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2


@dataclasses.dataclass(frozen=True)
class Rest:
    """One segment at rest: samples ``[start, stop)`` of recording ``source``."""

    source: str
    start: int
    stop: int
    time_s: float
    accel_m_s2: np.ndarray
    accel_sigma_m_s2: float
    gyro_rad_s: np.ndarray
    temperature_c: float

    @property
    def samples(self):
        """Return the number of samples."""
        return self.stop - self.start


@dataclasses.dataclass(frozen=True)
class Pose:
    """Rests in one orientation, merged, and what the fit made of them.

    Attributes
    ----------
    rests : tuple of Rest
    accel_m_s2 : numpy.ndarray, shape (3,)
        Mean raw accelerometer.
    sigma_m_s2 : float
        Uncertainty of that mean used in the fit.
    raw_error_m_s2 : float
        ``|a_raw| - g`` before calibration.
    residual_m_s2 : float
        ``|K^-1 (a_raw - b)| - g`` after it (NaN before the fit).
    weight : float
        The fit's robust weight (1 for a pose that agrees with the others).
    calibrated_m_s2 : numpy.ndarray or None
        The mean after calibration (None before the fit).

    """

    rests: tuple
    accel_m_s2: np.ndarray
    sigma_m_s2: float
    raw_error_m_s2: float
    residual_m_s2: float = float('nan')
    weight: float = 1.0
    calibrated_m_s2: np.ndarray = None

    @property
    def samples(self):
        """Return the number of samples at rest in this pose."""
        return sum(rest.samples for rest in self.rests)

    @property
    def residual_deg(self):
        """Return the largest tilt error a residual of this size can cause, deg."""
        return math.degrees(math.atan(abs(self.residual_m_s2) / STANDARD_GRAVITY_M_S2))

    def label(self):
        """Name the body axis closest to up, and how far from it the pose is."""
        reading = self.accel_m_s2 if self.calibrated_m_s2 is None else self.calibrated_m_s2
        up = reading / np.linalg.norm(reading)
        name, axis = max(HALF_AXES, key=lambda item: np.dot(up, item[1]))
        off = math.degrees(math.acos(np.clip(np.dot(up, axis), -1.0, 1.0)))
        return f'{name} up, {off:4.1f} deg off'


def _moving_std(values, window):
    """Return the standard deviation of each column over a centred window of samples."""
    padded = np.concatenate([np.zeros((1, values.shape[1])), np.cumsum(values, axis=0)])
    padded_sq = np.concatenate([np.zeros((1, values.shape[1])),
                                np.cumsum(values * values, axis=0)])
    n = len(values)
    half = window // 2
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) - half + window, 0, n)
    count = (hi - lo)[:, None]
    mean = (padded[hi] - padded[lo]) / count
    var = (padded_sq[hi] - padded_sq[lo]) / count - mean * mean
    return np.sqrt(np.maximum(var, 0.0))


def _runs(mask):
    """Return ``[(start, stop), ...]`` of the runs of True in a boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _direction_angle(u, v):
    return math.acos(np.clip(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v)), -1, 1))


def find_rest(rec, settings=CalibrationSettings()):
    """Find the segments of a recording where the board is still.

    Parameters
    ----------
    rec : Recording
        Raw samples; ``temperature_c`` is used where present.
    settings : CalibrationSettings

    Returns
    -------
    rests : list of Rest
    dropped : list of str
        Why each steady-looking segment was left out (its gravity
        direction crept: a slow turn, not a rest).

    """
    time_s = np.asarray(rec.time_s, dtype=float)
    gyro = np.asarray(rec.gyro_rad_s, dtype=float)
    accel = np.asarray(rec.accel_m_s2, dtype=float)
    if len(time_s) < 3:
        return [], []
    dt_s = float(np.median(np.diff(time_s)))
    if not dt_s > 0:
        return [], []
    window = max(3, int(round(settings.rest_window_s / dt_s)))
    finite = np.all(np.isfinite(gyro), axis=1) & np.all(np.isfinite(accel), axis=1)
    # Non-finite samples count as moving; zeros keep the sums finite.
    gyro_std = _moving_std(np.where(finite[:, None], gyro, 0.0), window)
    accel_std = _moving_std(np.where(finite[:, None], accel, 0.0), window)
    near_bad = np.convolve(~finite, np.ones(window), mode='same') > 0
    still = (np.all(gyro_std < settings.rest_gyro_std_rad_s, axis=1)
             & np.all(accel_std < settings.rest_accel_std_m_s2, axis=1) & ~near_bad)
    trim = int(round(settings.rest_trim_s / dt_s))
    shortest = max(4, int(round(settings.rest_min_s / dt_s)))
    temperature = getattr(rec, 'temperature_c', None)
    rests, dropped = [], []
    for start, stop in _runs(still):
        start, stop = start + trim, stop - trim
        if stop - start < shortest:
            continue
        quarter = (stop - start) // 4
        creep = _direction_angle(accel[start:start + quarter].mean(axis=0),
                                 accel[stop - quarter:stop].mean(axis=0))
        if creep > settings.rest_max_creep_rad:
            dropped.append(f'{rec.name}: {time_s[start]:.1f}-{time_s[stop - 1]:.1f} s: gravity '
                           f'direction moved {math.degrees(creep):.2f} deg: not still, left out')
            continue
        segment = accel[start:stop]
        spread = float(np.sqrt(np.mean(np.var(segment, axis=0))))
        rests.append(Rest(
            source=rec.name, start=int(start), stop=int(stop), time_s=float(time_s[start]),
            accel_m_s2=segment.mean(axis=0), accel_sigma_m_s2=spread / math.sqrt(stop - start),
            gyro_rad_s=gyro[start:stop].mean(axis=0),
            temperature_c=(float(np.nanmean(temperature[start:stop]))
                           if temperature is not None else float('nan'))))
    return rests, dropped


def saturated_samples(rec, rests, settings=CalibrationSettings()):
    """Count rest samples at the accelerometer's full scale or on a clipped plateau.

    A clipped axis stays at one extreme value; without a known range that
    shows as the recording's largest (or smallest) value repeated in a rest.
    """
    accel = np.asarray(rec.accel_m_s2, dtype=float)
    count = 0
    for rest in rests:
        segment = accel[rest.start:rest.stop]
        at_scale = np.any(np.abs(segment) >= settings.accel_full_scale_m_s2 * (1 - 1e-4), axis=1)
        plateau = np.zeros(len(segment), dtype=bool)
        for axis in range(3):
            for extreme in (np.max(accel[:, axis]), np.min(accel[:, axis])):
                hits = segment[:, axis] == extreme
                # Noise makes an extreme value rare; many repeats are a clip.
                if np.count_nonzero(hits) >= 5 and abs(extreme) > 0.5 * settings.gravity_m_s2:
                    plateau |= hits
        count += int(np.count_nonzero(at_scale | plateau))
    return count


def group_poses(rests, settings=CalibrationSettings()):
    """Merge rests whose gravity directions are within ``pose_separation_rad`` into poses.

    Returns
    -------
    list of Pose
        In the order each pose was first reached.

    """
    groups = []
    for rest in rests:
        for group in groups:
            if _direction_angle(group[0].accel_m_s2, rest.accel_m_s2) < \
                    settings.pose_separation_rad:
                group.append(rest)
                break
        else:
            groups.append([rest])
    poses = []
    for group in groups:
        weights = np.array([rest.samples for rest in group], dtype=float)
        mean = np.average([rest.accel_m_s2 for rest in group], axis=0, weights=weights)
        noise = math.sqrt(sum((w * rest.accel_sigma_m_s2) ** 2
                              for w, rest in zip(weights, group))) / weights.sum()
        poses.append(Pose(rests=tuple(group), accel_m_s2=mean,
                          sigma_m_s2=math.hypot(noise, settings.pose_noise_floor_m_s2),
                          raw_error_m_s2=float(np.linalg.norm(mean) - settings.gravity_m_s2)))
    return poses


def coverage_deg(poses):
    """Return ``{'+x': deg, ...}``: angle from each body half-axis up to the nearest pose."""
    ups = [pose.accel_m_s2 / np.linalg.norm(pose.accel_m_s2) for pose in poses]
    return {name: min(math.degrees(_direction_angle(up, axis)) for up in ups)
            for name, axis in HALF_AXES}
