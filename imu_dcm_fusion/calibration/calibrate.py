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

"""Sensor calibration from recordings in which the board rests in several poses.

1. :func:`find_rest` finds the segments where the board is still (gyro
   and accelerometer steady over a window) and drops those whose gravity
   direction crept while they lasted.
2. :func:`group_poses` merges rests in the same orientation into poses.
3. :func:`fit_accel` fits the accelerometer model of
   :mod:`imu_dcm_fusion.core.sensor_model`, ``a = K^-1 (a_raw - b)`` with ``K``
   symmetric, so that every pose reads the local gravity: a Levenberg-
   Marquardt fit with Huber weights, so that one pose that was not still
   does not pull the rest.  With fewer than nine poses, or poses that do
   not tell the cross-axis terms apart, only bias and scale are fitted.
   Each parameter's standard deviation from the fit's Jacobian says
   whether the poses support it.
4. :func:`fit_gyro` takes the gyro offset at rest and, where the rests span
   enough die temperature, its slope against temperature.
5. :func:`fit_turns` fits the gyro's per-axis scale and the rotation of
   the accelerometer's axes against the gyro's to the turns between rests:
   integrated, the calibrated rates must turn the gravity direction of one
   rest into that of the next.  Only the tilt of each turn shows in
   gravity, so the turns must tilt the board about each axis (turning it
   from face to face does).  The accelerometer's ``K`` is then the
   symmetric fit times that rotation.

:func:`calibrate` runs them all and raises :class:`CalibrationError` with
what to do where the data cannot give a calibration; :func:`params_yaml`
writes the ROS 2 parameter file.
"""

import dataclasses
import math

import numpy as np

from imu_dcm_fusion.calibration.accel_fit import (
    AccelFit, fit_accel, supported_before_fit, SYMMETRIC_INDEX)
from imu_dcm_fusion.calibration.calibration_settings import (
    CalibrationError, CalibrationSettings, DIAGONAL, FULL, MG_M_S2)
from imu_dcm_fusion.calibration.gyro_fit import fit_gyro, fit_turns, GyroFit, TurnFit, turns
from imu_dcm_fusion.calibration.rest_segments import (
    coverage_deg, find_rest, group_poses, saturated_samples)
from imu_dcm_fusion.core import sensor_model
from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2


@dataclasses.dataclass(frozen=True)
class Calibration:
    """Everything :func:`calibrate` found: the model and what supports it."""

    model: sensor_model.SensorModel
    accel: AccelFit
    gyro: GyroFit
    turns: TurnFit
    poses: tuple
    coverage_deg: dict
    warnings: tuple
    sources: tuple


def _fit_accel_model(poses, coverage, warnings, settings):
    """Fit the full model where the poses support it, else bias and scale; warn which."""
    if len(poses) < 9:
        warnings.append(f'{len(poses)} poses: gravity gives bias and scale only; its '
                        'cross-axis terms need at least nine poses, with tilted ones (corners '
                        'of the box)')
    else:
        if supported_before_fit(poses, FULL, settings):
            fit = fit_accel(poses, FULL, settings)
            if fit.supported(settings):
                return fit
        warnings.append('the poses do not tell the cross-axis terms apart: bias and scale '
                        'only; add tilted poses with two or three axes up at once (corners '
                        'of the box)')
    if supported_before_fit(poses, DIAGONAL, settings):
        fit = fit_accel(poses, DIAGONAL, settings)
        if fit.supported(settings):
            return fit
    weak = [name for name, deg in coverage.items() if deg > 45.0]
    raise CalibrationError(
        'the poses do not cover the axes well enough for bias and scale: point '
        + (', '.join(weak) if weak else 'each axis') + ' up as well, a few seconds still each')


def calibrate(recordings, settings=CalibrationSettings()):
    """Calibrate accelerometer and gyro from recordings of the board resting in several poses.

    Parameters
    ----------
    recordings : sequence of Recording
        Raw samples (not calibrated), m/s^2 and rad/s.
    settings : CalibrationSettings

    Returns
    -------
    Calibration

    Raises
    ------
    CalibrationError
        With what to do: no rest at all, saturated samples at rest, fewer
        than ``min_poses`` distinct poses, poses that do not cover the
        axes, or a fit that does not converge.

    """
    rests, warnings, per_recording = [], [], []
    saturated = 0
    for rec in recordings:
        found, dropped = find_rest(rec, settings)
        warnings += dropped
        saturated += saturated_samples(rec, found, settings)
        rests += found
        per_recording.append((rec, found))
    if not rests:
        raise CalibrationError(
            'no rest found: the board must lie still for at least '
            f'{settings.rest_min_s + 2 * settings.rest_trim_s:g} s in each pose (gyro steadier '
            f'than {math.degrees(settings.rest_gyro_std_rad_s):g} deg/s, accelerometer than '
            f'{settings.rest_accel_std_m_s2 / MG_M_S2:g} mg)')
    if saturated:
        raise CalibrationError(
            f'{saturated} samples at rest are saturated (at the full scale of '
            f'{settings.accel_full_scale_m_s2 / STANDARD_GRAVITY_M_S2:g} g or clipped): record '
            'with a wider accelerometer range (accel_range_g 2 or more) and do not press on '
            'the board')
    poses = group_poses(rests, settings)
    coverage = coverage_deg(poses)
    if len(poses) < settings.min_poses:
        raise CalibrationError(
            f'found {len(poses)} distinct poses in {len(rests)} rests, need at least '
            f'{settings.min_poses}: rest the board on each of its six faces (each axis up and '
            'down), still for a few seconds each; missing: '
            + ', '.join(f'{name} up' for name, deg in coverage.items() if deg > 45.0))
    fit = _fit_accel_model(poses, coverage, warnings, settings)
    inverse = np.linalg.inv(fit.matrix)
    poses = tuple(dataclasses.replace(pose, residual_m_s2=float(r), weight=float(w),
                                      calibrated_m_s2=inverse @ (pose.accel_m_s2 - fit.bias_m_s2))
                  for pose, r, w in zip(poses, fit.residuals_m_s2, fit.weights))
    for k, pose in enumerate(poses):
        if abs(pose.residual_m_s2) > settings.outlier_m_s2:
            warnings.append(f'pose {k + 1} ({pose.label()}) disagrees with the others by '
                            f'{pose.residual_m_s2 / MG_M_S2:.1f} mg: was the board still? '
                            f'weighted {pose.weight:.2f}')
    outliers = sum(abs(pose.residual_m_s2) > settings.outlier_m_s2 for pose in poses)
    if outliers > len(poses) // 3:
        raise CalibrationError(
            f'{outliers} of {len(poses)} poses disagree with the fit by more than '
            f'{settings.outlier_m_s2 / MG_M_S2:g} mg: the fit does not converge to one sensor; '
            'rest the board on something firm and still in each pose and record again')

    gyro = fit_gyro(rests, settings)
    if not any(np.isfinite(rest.temperature_c) for rest in rests):
        warnings.append('no die temperature in the recordings: gyro offset without a '
                        'temperature model')
    elif not np.any(gyro.slope_rad_s_per_c):
        warnings.append(f'the rests span {gyro.temperature_span_c:.1f} deg C of die '
                        f'temperature (need {settings.min_temperature_span_c:g}): gyro offset '
                        'without a temperature slope')
    if np.max(gyro.spread_rad_s) > math.radians(0.05):
        warnings.append('the gyro offset differs between rests by up to '
                        f'{math.degrees(np.max(gyro.spread_rad_s)):.3f} deg/s RMS about the '
                        'model: the rest detector will keep refining it')
    model = sensor_model.SensorModel(
        accel_bias_m_s2=fit.bias_m_s2, accel_matrix=fit.matrix,
        gyro_offset_rad_s=gyro.offset_rad_s,
        gyro_temperature_slope_rad_s_per_c=gyro.slope_rad_s_per_c,
        gyro_reference_temperature_c=gyro.reference_c)
    turn_list, with_lost_samples = [], 0
    for rec, found in per_recording:
        kept, lost = turns(rec, found, settings)
        turn_list += kept
        with_lost_samples += lost
    if with_lost_samples:
        warnings.append(f'{with_lost_samples} turns between rests lost samples (a step over '
                        f'{settings.max_turn_step_periods:g} sample periods): not used for the '
                        'gyro scale and the alignment; record again if they were many')
    cross_axis = fit.kind == DIAGONAL
    turn_fit = fit_turns(turn_list, model, cross_axis) if len(turn_list) >= 2 else None
    if cross_axis and turn_fit is not None and np.all(np.isfinite(turn_fit.cross_axis_std)):
        # Bias and scale from gravity again, holding the cross-axis terms of
        # the turns, then the turns again: each fit moves the other's input.
        terms = [turn_fit.accel_inverse[j, k] for j, k in SYMMETRIC_INDEX[3:]]
        fit = fit_accel(poses, DIAGONAL, settings, terms)
        diagonal = 1.0 / np.diag(np.linalg.inv(fit.matrix))
        model = model.replace(accel_bias_m_s2=fit.bias_m_s2, accel_matrix=np.diag(diagonal))
        turn_fit = fit_turns(turn_list, model, True)
    if turn_fit is None or not np.all(turn_fit.gyro_scale_std <= settings.max_gyro_scale_std) \
            or not np.all(turn_fit.alignment_std_rad <= settings.max_alignment_std_rad) \
            or cross_axis and not np.all(turn_fit.cross_axis_std <= settings.max_matrix_std):
        warnings.append('the turns between rests do not tilt the board about every axis: '
                        'gyro scale (1) and alignment of the accelerometer to the gyro '
                        'not fitted; turn the board from face to face')
        turn_fit = None
    elif np.max(np.abs(turn_fit.gyro_scale - 1.0)) > 0.2 or \
            np.max(np.abs(turn_fit.alignment - np.eye(3))) > 0.1:
        warnings.append(f'the turns between rests give an implausible gyro scale '
                        f'{np.round(turn_fit.gyro_scale, 3).tolist()} or alignment: not used; '
                        'are the gyro axes those of the accelerometer, in rad/s?')
        turn_fit = None
    else:
        if cross_axis:
            warnings.append('the cross-axis terms are fitted to the turns between the '
                            'poses, not to gravity (that needs nine poses or more)')
        symmetric = np.linalg.inv(turn_fit.accel_inverse)
        # a_gyro_axes = R P^-1 (a_raw - b), so K = P R^T.
        model = model.replace(gyro_scale=turn_fit.gyro_scale,
                              accel_matrix=symmetric @ turn_fit.alignment.T)
        poses = tuple(dataclasses.replace(pose, residual_m_s2=float(
            np.linalg.norm(model.accel(pose.accel_m_s2)) - settings.gravity_m_s2))
            for pose in poses)
    return Calibration(model=model, accel=fit, gyro=gyro, turns=turn_fit, poses=poses,
                       coverage_deg=coverage, warnings=tuple(warnings),
                       sources=tuple(rec.name for rec in recordings))


def format_calibration(result):
    """Return the human-readable summary: poses and residuals, coverage, parameters."""
    lines = [f'{"pose":>4}  {"orientation":<22} {"rests":>5} {"samples":>7} {"raw mg":>8} '
             f'{"resid mg":>8} {"resid deg":>9} {"weight":>6}']
    for k, pose in enumerate(result.poses):
        lines.append(f'{k + 1:4d}  {pose.label():<22} {len(pose.rests):5d} {pose.samples:7d} '
                     f'{pose.raw_error_m_s2 / MG_M_S2:8.2f} {pose.residual_m_s2 / MG_M_S2:8.3f} '
                     f'{pose.residual_deg:9.4f} {pose.weight:6.2f}')
    lines.append('coverage (deg from each axis up to the nearest pose): ' + ', '.join(
        f'{name} {deg:.0f}' for name, deg in result.coverage_deg.items()))
    fit = result.accel
    terms = 'bias, scale and cross-axis' if fit.kind == FULL else 'bias and scale'
    if result.turns is not None and result.turns.cross_axis_std is not None:
        terms += '; cross-axis from the turns'
    lines.append(f'accelerometer ({fit.kind}: {terms}):')
    lines.append('  bias mg      ' + ' '.join(
        f'{b / MG_M_S2:8.2f} +-{s / MG_M_S2:.2f}'
        for b, s in zip(fit.bias_m_s2, fit.bias_std_m_s2)))
    for row in range(3):
        lines.append(('  K            ' if row == 0 else '               ')
                     + ' '.join(f'{value:9.5f}' for value in result.model.accel_matrix[row]))
    gyro = result.gyro
    lines.append('gyro offset deg/s ' + ' '.join(
        f'{math.degrees(v):8.4f}' for v in gyro.offset_rad_s)
        + f' at {gyro.reference_c:.1f} C')
    if np.any(gyro.slope_rad_s_per_c):
        lines.append('gyro slope deg/s/C ' + ' '.join(
            f'{math.degrees(v):8.5f}' for v in gyro.slope_rad_s_per_c)
            + f' (rests over {gyro.temperature_span_c:.1f} C)')
    turn_fit = result.turns
    if turn_fit is not None:
        values = ' '.join(f'{v:8.5f} +-{e:.5f}'
                          for v, e in zip(turn_fit.gyro_scale, turn_fit.gyro_scale_std))
        lines.append(f'gyro scale        {values}')
        lines.append('accelerometer to gyro rotation vector deg '
                     + ' '.join(f'{v:7.3f}' for v in np.degrees(turn_fit.alignment_rad))
                     + f' ({turn_fit.turns} turns, residual '
                     f'{math.degrees(turn_fit.residual_rms_rad):.3f} deg RMS)')
    lines += [f'warning: {text}' for text in result.warnings]
    return '\n'.join(lines)


MAG_PARAMETERS = ('calibration.mag_offset_t', 'calibration.mag_matrix')
"""The magnetometer's parameters of :data:`imu_dcm_fusion.core.sensor_model.PARAMETERS`."""


def params_yaml(result=None, mag=None, base=None, mag_sources=()):
    """Render a calibration as a ROS 2 parameter file (``/**: ros__parameters:``).

    The nested ``calibration:`` map gives the flat names of
    :data:`imu_dcm_fusion.core.sensor_model.PARAMETERS`; comments at the top
    say where it came from and how well it fits.

    Parameters
    ----------
    result : Calibration or None
        The accelerometer and gyro fit; None keeps ``base``'s.
    mag : imu_dcm_fusion.calibration.magnetometer.MagCalibration or None
        The magnetometer fit; None keeps ``base``'s.
    base : sensor_model.SensorModel or None
        The calibration the fits replace parts of (a ``--params-file``).
        Parameters neither fitted nor in ``base`` are not written, so that a
        file of the magnetometer alone can be given beside one of the
        accelerometer and gyro.
    mag_sources : sequence of str
        The recordings of the magnetometer fit.

    """
    import yaml

    model = result.model if result is not None else (base or sensor_model.IDENTITY)
    if mag is not None:
        model = model.replace(mag_offset_t=mag.offset_t, mag_matrix=mag.matrix)
    elif result is not None and base is not None:
        model = model.replace(mag_offset_t=base.mag_offset_t, mag_matrix=base.mag_matrix)
    params = sensor_model.to_params(model)
    keep_imu = result is not None or base is not None
    keep_mag = mag is not None or base is not None
    nested = {name[len(sensor_model.PREFIX):]: value for name, value in params.items()
              if (keep_mag if name in MAG_PARAMETERS else keep_imu)}
    tree = {'/**': {'ros__parameters': {'calibration': nested}}}
    comments = ['Sensor calibration by `python3 -m imu_dcm_fusion calibrate` from:']
    if result is not None:
        residuals = np.array([pose.residual_m_s2 for pose in result.poses]) / MG_M_S2
        comments += [
            *[f'  {source}' for source in result.sources],
            f'{len(result.poses)} poses, accelerometer model {result.accel.kind}; residual RMS '
            f'{math.sqrt(np.mean(residuals ** 2)):.3f} mg, largest '
            f'{np.max(np.abs(residuals)):.3f} mg',
            'a = K^-1 (a_raw - b), K = accel_matrix row by row; '
            'omega = (omega_raw - o(T)) / gyro_scale, '
            'o(T) = gyro_offset_rad_s + gyro_temperature_slope_rad_s_per_c (T - T_ref)',
            *[f'warning: {text}' for text in result.warnings]]
    if mag is not None:
        comments += [
            *[f'  {source} (magnetometer)' for source in mag_sources if
              result is None or source not in result.sources],
            f'magnetometer: {mag.samples} field samples, field {mag.field_t * 1e6:.2f} uT, '
            f'coverage {100 * mag.coverage.visited:.0f} % of the sphere (spread '
            f'{mag.coverage.spread:.2f}), norm spread {100 * mag.raw_norm_spread:.2f} % raw, '
            f'{100 * mag.residual:.2f} % calibrated',
            'm = S^-1 (m_raw - o), o = mag_offset_t (tesla), S = mag_matrix row by row',
            *[f'warning: {text}' for text in mag.warnings]]
    if base is not None:
        comments.append('the parameters not fitted here are those of the given --params-file')
    header = ''.join(f'# {line}\n' for line in comments)
    return header + yaml.safe_dump(tree, default_flow_style=None, sort_keys=False)
