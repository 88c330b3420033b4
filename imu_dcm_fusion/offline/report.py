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

"""The paper's Tables 1 and 2 for a recording: drift and noise per estimator and axis.

For each of the four estimators (gyro, accel, full, PI) the filter runs over
the whole recording; the statistics are taken over a window from its start
(the paper: 5 min at rest for Table 1, 30 s of movement for Table 2):

* drift: change of roll, pitch, yaw over the window
  (:func:`metrics.drift_rad`, 1 s averages at both ends), wrapped into
  [-180, 180) deg: Euler angles of a rotating body jump by 360 deg and
  more, which is not drift;
* noise: RMS about a straight-line trend (:func:`metrics.noise_rmse_rad`);
* with ground truth, also the RMSE of roll, pitch and yaw (wrapped
  differences from the truth's Euler angles) and BROAD's inclination and
  heading RMSE, over the window's scored samples (``Recording.scored`` of
  the window: its moving samples, or all of them in a window at rest).

All angles in the results are in degrees.
"""

import dataclasses

import numpy as np

from imu_dcm_fusion.core import filter_settings, fusion, metrics, quaternion
from imu_dcm_fusion.core.settings_error import SettingsError

AXES = ('roll', 'pitch', 'yaw')
TRUTH_ERRORS = ('roll', 'pitch', 'yaw', 'inclination', 'heading')


def estimate(rec, settings):
    """Run a fresh filter over a recording (with its magnetometer, if any); return (N, 4)."""
    return fusion.DcmFilter(settings).update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s,
                                                   mag=rec.mag_t).quaternion_wxyz


def estimates_by_estimator(rec, settings, estimators=tuple(filter_settings.Estimator)):
    """Run each estimator with otherwise equal settings; return ``{name: q (N, 4)}``."""
    return {filter_settings.Estimator(name).value: estimate(rec, settings.replace(estimator=name))
            for name in estimators}


def window(rec, window_s=None):
    """Return the part of a recording within ``window_s`` of its first sample.

    Parameters
    ----------
    rec : Recording
        Any subclass; every per-sample array field is cut.
    window_s : float or None
        None keeps all of it.

    Returns
    -------
    Recording
        Of the same class.  The filter is causal, so running it over the
        window gives the estimates of the whole run cut to the window.

    Raises
    ------
    SettingsError
        If ``window_s`` is not positive.

    """
    if window_s is None:
        return rec
    if not window_s > 0.0:
        raise SettingsError(f'window must be positive, got {window_s!r} s')
    keep = rec.time_s <= rec.time_s[0] + window_s
    cut = {field.name: getattr(rec, field.name)[keep] for field in dataclasses.fields(rec)
           if isinstance(getattr(rec, field.name), np.ndarray)
           and len(getattr(rec, field.name)) == len(rec)}
    return dataclasses.replace(rec, **cut)


def drift_noise_deg(time_s, q_wxyz):
    """Drift and noise of roll, pitch, yaw over the given samples.

    Parameters
    ----------
    time_s : numpy.ndarray, shape (N,)
    q_wxyz : numpy.ndarray, shape (N, 4)

    Returns
    -------
    drift_deg, noise_deg : numpy.ndarray, shape (3,)
        The drift wrapped into [-180, 180).

    """
    euler = quaternion.to_euler(q_wxyz)
    return (np.degrees(metrics.wrap_angle_rad(metrics.drift_rad(time_s, euler))),
            np.degrees(metrics.noise_rmse_rad(time_s, euler)))


def truth_errors_deg(rec, q_wxyz):
    """RMSE against the truth over the scored samples (``Recording.scored``), deg.

    Returns
    -------
    dict
        ``TRUTH_ERRORS`` -> float (NaN when no sample is scored).

    """
    mask = rec.scored()
    q_est, q_true = q_wxyz[mask], rec.truth_wxyz[mask]
    euler_error = metrics.wrap_angle_rad(quaternion.to_euler(q_est) - quaternion.to_euler(q_true))
    errors = {axis: metrics.rmse(euler_error[:, i]) for i, axis in enumerate(AXES)}
    errors['inclination'] = metrics.rmse(metrics.inclination_error_rad(q_est, q_true))
    errors['heading'] = metrics.rmse(metrics.heading_error_rad(q_est, q_true))
    return {name: float(np.degrees(value)) for name, value in errors.items()}


def report(rec, settings=None, window_s=None, estimators=tuple(filter_settings.Estimator)):
    """Compute Table 1/2 of the paper for one recording.

    Parameters
    ----------
    rec : Recording
    settings : FilterSettings, optional
        Gains and the rest; ``estimator`` is replaced by each of ``estimators``.
    window_s : float or None
        Length of the analysed window from the first sample; None for all.
    estimators : sequence of Estimator or str

    Returns
    -------
    dict
        ``path``, ``samples`` (in the window), ``window_s`` (its actual
        length) and ``estimators``: ``{name: {'drift_deg': {axis: ..},
        'noise_rmse_deg': {axis: ..}, 'rmse_deg': {..} or None}}``.

    """
    settings = settings or filter_settings.FilterSettings()
    rec = window(rec, window_s)
    results = {}
    for name, q in estimates_by_estimator(rec, settings, estimators).items():
        drift, noise = drift_noise_deg(rec.time_s, q)
        results[name] = {
            'drift_deg': dict(zip(AXES, drift.tolist())),
            'noise_rmse_deg': dict(zip(AXES, noise.tolist())),
            'rmse_deg': truth_errors_deg(rec, q) if rec.truth_wxyz is not None else None,
        }
    return {'path': rec.name, 'samples': len(rec),
            'window_s': float(rec.time_s[-1] - rec.time_s[0]),
            'settings': settings_dict(settings), 'estimators': results}


def settings_dict(settings):
    """Return settings as a plain dict (enums by value), for JSON and YAML."""
    return {field.name: getattr(getattr(settings, field.name), 'value',
                                getattr(settings, field.name))
            for field in dataclasses.fields(settings)}


def _cell(value, width=9, digits=3):
    return f'{"n/a":>{width}}' if value is None or np.isnan(value) else \
        f'{value:>{width}.{digits}g}'


def format_report(result):
    """Render one :func:`report` result as text tables like the paper's.

    Returns
    -------
    str

    """
    lines = [f'{result["path"]}: {result["samples"]} samples over {result["window_s"]:.1f} s',
             'drift over the window and noise RMSE about the trend, deg',
             f'{"estimator":<10}' + ''.join(f'{axis + " drift":>13}{axis + " noise":>13}'
                                            for axis in AXES)]
    for name, values in result['estimators'].items():
        lines.append(f'{name:<10}' + ''.join(
            f'{_cell(values["drift_deg"][axis], 13)}{_cell(values["noise_rmse_deg"][axis], 13)}'
            for axis in AXES))
    if any(values['rmse_deg'] for values in result['estimators'].values()):
        lines += ['RMSE against the ground truth, deg',
                  f'{"estimator":<10}' + ''.join(f'{name:>13}' for name in TRUTH_ERRORS)]
        for name, values in result['estimators'].items():
            lines.append(f'{name:<10}' + ''.join(_cell(values['rmse_deg'][error], 13)
                                                 for error in TRUTH_ERRORS))
    return '\n'.join(lines)
