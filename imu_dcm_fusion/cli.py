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

"""Offline command line: ``python3 -m imu_dcm_fusion <command>``.

Each command is a function ``run_<name>(args) -> exit code`` with its own
sub-parser built by ``add_<name>(subparsers)``.  Every command takes
``--json``: its result as one JSON document on stdout instead of the text
(warnings and errors stay on stderr, a progress bar is not drawn); files it
writes are named by their own options.  Inputs are recording CSVs
or rosbag2 bags (see :mod:`imu_dcm_fusion.offline.bag`); the filter options are
made from the fields of :class:`~imu_dcm_fusion.core.filter_settings.FilterSettings` (help
from each field's ``description`` metadata), so a new field is a new option
without touching this file.
"""

import argparse
import math
import os
import sys

import numpy as np

from imu_dcm_fusion.calibration import calibrate, calibration_settings, magnetometer
from imu_dcm_fusion.core import (
    constants, filter_settings, input_checks, joint, metrics, motions, sensor_model, simulator)
from imu_dcm_fusion.core.settings_error import SettingsError
from imu_dcm_fusion.offline import bag, joint_angles, params_file, recording_csv, report, tuning
from imu_dcm_fusion.offline.command_options import (
    add_filter_options, add_input_options, add_json_option, add_params_file_option, finish,
    params_from_file, Progress, read_inputs, settings_from_args)


def add_simulate(subparsers):
    """Register ``simulate``."""
    parser = subparsers.add_parser(
        'simulate', help='write a simulated MPU6050 recording with known truth')
    parser.add_argument('out', help='output CSV (.csv or .csv.gz)')
    parser.add_argument('--motion', choices=['static', 'swings', 'poses', 'tilted'],
                        default='swings',
                        help='at rest, +-90 deg swings about each axis, the poses of a '
                             'calibration (six faces and four corners, 4 s each) or six held '
                             'tilted poses (10 s each) (default %(default)s)')
    parser.add_argument('--duration', type=float, default=None,
                        help='length, s (default: 300 static, the schedule of the others)')
    parser.add_argument('--rate', type=float, default=200.0, help='sample rate, Hz')
    parser.add_argument('--gyro-bias-deg-s', type=float, nargs=3, default=(0.5, -0.3, 0.8),
                        metavar=('X', 'Y', 'Z'), help='constant gyro offset, deg/s')
    parser.add_argument('--linear-accel', type=float, default=0.0,
                        help='peak linear acceleration while swinging, m/s^2')
    parser.add_argument('--seed', type=int, default=0, help='noise seed')
    parser.add_argument('--board-seed', type=int, default=None, metavar='N',
                        help='an uncalibrated board: accelerometer bias, scale and cross-axis '
                             'errors and gyro scale drawn within the MPU6050 datasheet limits '
                             'from seed N (default: an ideal board)')
    add_json_option(parser)
    parser.set_defaults(run=run_simulate)


def run_simulate(args):
    """Write the recording; return 0."""
    if args.motion == 'static':
        motion = motions.StaticMotion(roll_rad=0.1, pitch_rad=-0.05)
        duration = args.duration or 300.0
    elif args.motion == 'poses':
        motion = motions.PoseMotion.from_up(motions.FACES + motions.CORNERS)
        duration = args.duration or motion.duration_s
    elif args.motion == 'tilted':
        motion = motions.PoseMotion.from_up(motions.TILTED, motions.TILTED_YAWS_RAD,
                                            hold_s=10.0, move_s=3.0)
        duration = args.duration or motion.duration_s
    else:
        motion = motions.SwingMotion(linear_accel_m_s2=args.linear_accel)
        duration = args.duration or motion.duration_s
    gyro_bias = tuple(np.radians(args.gyro_bias_deg_s))
    if args.board_seed is None:
        errors = simulator.SensorErrors(gyro_bias_rad_s=gyro_bias)
    else:
        errors = simulator.datasheet_board(np.random.default_rng(args.board_seed),
                                           gyro_bias_rad_s=gyro_bias)
    rec = simulator.simulate(motion, args.rate, duration, errors, seed=args.seed)
    recording_csv.write_csv(rec, args.out)
    return finish(args, {'out': args.out, 'samples': len(rec), 'duration_s': duration,
                         'rate_hz': args.rate},
                  f'wrote {args.out}: {len(rec)} samples, {duration:.1f} s at {args.rate:g} Hz')


def add_evaluate(subparsers):
    """Register ``evaluate``."""
    parser = subparsers.add_parser(
        'evaluate', help='run the filter on recordings and score it against their truth')
    parser.add_argument('files', nargs='+', help='recordings with truth (CSV or bag)')
    add_input_options(parser)
    add_filter_options(parser, extra_estimators=['all'])
    add_params_file_option(parser)
    add_json_option(parser)
    parser.set_defaults(run=run_evaluate)


def _format(value):
    return '     n/a' if math.isnan(value) else f'{value:8.3f}'


# Scores evaluate reports: key, column title, and whether it needs a magnetometer.
EVALUATE_SCORES = (
    ('inclination_rmse_deg', 'incl deg', False),
    ('heading_rmse_deg', 'head deg', False),
    ('total_rmse_deg', 'total deg', False),
    ('field_north_heading_rmse_deg', 'head N=field', True),
    ('field_north_total_rmse_deg', 'total N=field', True),
)


def run_evaluate(args):
    """Print per-file and mean RMSE (inclination, heading, total; with a field, N=field); 0."""
    if getattr(args, 'estimator', None) == 'all':
        estimators = [e.value for e in filter_settings.Estimator]
    else:
        estimators = [settings_from_args(args).estimator.value]
    settings = {name: settings_from_args(args, name) for name in estimators}
    recordings = read_inputs(args, args.files)
    with_mag = any(rec.mag_t is not None for rec in recordings)
    keys = [(key, title) for key, title, needs_mag in EVALUATE_SCORES
            if with_mag or not needs_mag]
    results = {}
    for name, setting in settings.items():
        files = []
        for rec in recordings:
            scores = metrics.score(report.estimate(rec, setting), rec)
            files.append({'path': rec.name, 'samples': scores['samples'],
                          **{key: scores.get(key, math.nan) for key, _ in keys}})
        results[name] = {'files': files,
                         **{f'mean_{key}': _mean(f[key] for f in files) for key, _ in keys}}

    width = max(len(rec.name) for rec in recordings)
    lines = [f'{"recording":<{width}}  {"estimator":<9} {"samples":>8} '
             + ' '.join(f'{title:>13}' for _, title in keys)]
    for name, result in results.items():
        for f in result['files']:
            lines.append(f'{f["path"]:<{width}}  {name:<9} {f["samples"]:8d} '
                         + ' '.join(f'{_format(f[key]):>13}' for key, _ in keys))
    for name, result in results.items():
        lines.append(f'{"mean":<{width}}  {name:<9} {"":8} '
                     + ' '.join(f'{_format(result[f"mean_{key}"]):>13}' for key, _ in keys))
    if with_mag:
        lines.append('N=field: the truth turned about the vertical so that the measured field '
                     'points north (BROAD\'s rule takes the truth\'s north as it is)')
    payload = results[estimators[0]] if len(estimators) == 1 else {'estimators': results}
    return finish(args, payload, '\n'.join(lines))


def _mean(values):
    values = [v for v in values if not math.isnan(v)]
    return float(np.mean(values)) if values else float('nan')


def add_replay(subparsers):
    """Register ``replay``."""
    parser = subparsers.add_parser(
        'replay', help='run the filter over a recording and write its estimates')
    parser.add_argument('input', help='recording CSV or rosbag2 bag')
    parser.add_argument('output', help='.csv or .csv.gz: time, qw..qz, roll, pitch, yaw (rad) '
                                       'and the inputs; anything else: a new bag with '
                                       f'{bag.ORIENTATION_TOPIC} and {bag.EULER_TOPIC}')
    add_input_options(parser)
    parser.add_argument('--storage', choices=bag.STORAGES, default='mcap',
                        help='storage of an output bag (default %(default)s, as Jazzy records)')
    add_json_option(parser)
    add_filter_options(parser)
    add_params_file_option(parser)
    parser.set_defaults(run=run_replay)


def run_replay(args):
    """Write the estimates of one recording; return 0."""
    settings = settings_from_args(args)
    (rec,) = read_inputs(args, [args.input])
    q = report.estimate(rec, settings)
    bag.write_estimates(args.output, rec, q, storage=args.storage, topic=args.topic)
    return finish(args, {'out': args.output, 'estimates': len(rec),
                         'settings': report.settings_dict(settings)},
                  f'wrote {args.output}: {len(rec)} estimates ({settings.estimator.value})')


def add_window_option(parser):
    """Add ``--window``."""
    parser.add_argument('--window', type=float, default=None, metavar='S',
                        help='analyse the first S seconds (default: all; the paper: 300 at '
                             'rest, 30 in movement)')


def add_report(subparsers):
    """Register ``report``."""
    parser = subparsers.add_parser(
        'report', help="the paper's Tables 1-2: drift and noise per estimator and axis")
    parser.add_argument('files', nargs='+', help='recording CSVs or rosbag2 bags')
    add_input_options(parser)
    add_window_option(parser)
    add_json_option(parser)
    add_filter_options(parser, skip=['estimator'])
    add_params_file_option(parser)
    parser.set_defaults(run=run_report)


def run_report(args):
    """Print the tables (or JSON) for each recording; return 0."""
    settings = settings_from_args(args)
    results = [report.report(rec, settings, args.window)
               for rec in read_inputs(args, args.files)]
    return finish(args, {'files': results},
                  '\n\n'.join(report.format_report(result) for result in results))


def add_plot(subparsers):
    """Register ``plot``."""
    parser = subparsers.add_parser(
        'plot', help="Euler angles over time per estimator, like the paper's Figs. 2 and 4")
    parser.add_argument('input', help='recording CSV or rosbag2 bag')
    parser.add_argument('--out', required=True, help='image file (.png, .svg, .pdf)')
    estimators = [e.value for e in filter_settings.Estimator]
    parser.add_argument('--estimators', nargs='+', default=estimators,
                        choices=estimators,
                        help='estimators to draw (default: all four)')
    parser.add_argument('--title', help='figure title (default: the input)')
    add_json_option(parser)
    add_input_options(parser)
    add_window_option(parser)
    add_filter_options(parser, skip=['estimator'])
    add_params_file_option(parser)
    parser.set_defaults(run=run_plot)


def run_plot(args):
    """Save the figure; return 0."""
    from imu_dcm_fusion.offline import plotting

    settings = settings_from_args(args)
    (rec,) = read_inputs(args, [args.input])
    rec = report.window(rec, args.window)
    estimates = report.estimates_by_estimator(rec, settings, args.estimators)
    plotting.plot_euler(rec, estimates, args.out, title=args.title)
    return finish(args, {'out': args.out, 'estimators': list(estimates)}, f'wrote {args.out}')


def add_tune(subparsers):
    """Register ``tune``."""
    parser = subparsers.add_parser(
        'tune', help='search the gains on recordings, cross-validated; write a ROS 2 '
                     'parameter file')
    parser.add_argument('files', nargs='+', help='recording CSVs or rosbag2 bags')
    parser.add_argument('--out', required=True, help='parameter YAML for --params-file')
    parser.add_argument('--param', action='append', metavar='NAME=LOW:HIGH',
                        help='a setting to search and its range (repeat; a LOW of 0 adds 0 to '
                             'a log grid from HIGH/1000). Default: '
                             f'{" ".join(tuning.DEFAULT_RANGES)}. Numeric settings: '
                             f'{", ".join(tuning.tunable_fields())}')
    parser.add_argument('--folds', type=int, default=None,
                        help='cross-validation folds (default min(5, number of files))')
    parser.add_argument('--grid', type=int, default=None, metavar='N',
                        help='grid values per parameter (default: about 200 grid points)')
    add_json_option(parser)
    add_input_options(parser)
    add_filter_options(parser)
    add_params_file_option(parser)
    parser.set_defaults(run=run_tune)


def run_tune(args):
    """Tune, print the result and write the parameter file; return 0."""
    base = settings_from_args(args)
    ranges = [tuning.ParamRange.parse(text) for text in args.param or tuning.DEFAULT_RANGES]
    recordings = read_inputs(args, args.files)
    folds = min(5, len(recordings)) if args.folds is None else args.folds
    points = args.grid or tuning.grid_points(len(ranges))
    # Each file runs once per grid point; refinement adds a few dozen per search.
    expected = len(recordings) * (points ** len(ranges) + 30 * (folds + 1))
    progress = Progress('tune', expected, enabled=not args.json)
    try:
        result = tuning.tune(recordings, base, ranges, folds, points, progress)
    finally:
        progress.close()
    params = {r.name: getattr(result.settings, r.name) for r in ranges}
    comments = [
        f'Tuned by `python3 -m imu_dcm_fusion tune` on {len(recordings)} recording(s):',
        *[f'  {rec.name}' for rec in recordings],
        f'training error {result.training_error:.4g} deg, '
        f'held-out ({folds}-fold) {result.heldout_error:.4g} deg']
    with open(args.out, 'w', encoding='utf-8') as stream:
        stream.write(tuning.params_yaml(result.settings, comments))
    lines = []
    for k, fold in enumerate(result.folds):
        gains = ', '.join(f'{name}={value:.4g}' for name, value in fold['params'].items())
        lines.append(f'fold {k + 1}/{folds}: {gains}: held-out error '
                     f'{fold["heldout_error"]:.4g} deg')
    lines.append('all files: ' + ', '.join(f'{name}={value:.4g}'
                                           for name, value in params.items()))
    lines.append(f'training error {result.training_error:.4g} deg; held-out error '
                 f'{result.heldout_error:.4g} deg ({result.runs} filter runs)')
    lines.append(f'wrote {args.out}')
    return finish(args, {'params': params, 'settings': report.settings_dict(result.settings),
                         'training_error_deg': result.training_error,
                         'heldout_error_deg': result.heldout_error, 'folds': result.folds,
                         'runs': result.runs, 'out': args.out}, '\n'.join(lines))


def add_calibrate(subparsers):
    """Register ``calibrate``."""
    parser = subparsers.add_parser(
        'calibrate', help='fit the accelerometer and gyro calibration from rests in six or more '
                          'poses, and the magnetometer\'s from turns through all directions; '
                          'write a ROS 2 parameter file')
    parser.add_argument('files', nargs='*',
                        help='recordings (CSV or bag) of the board resting in at least six '
                             'orientations (each axis up and down; four corners as well for '
                             'the cross-axis terms), still for a few seconds each; with mx, '
                             'my, mz columns, turned through all directions as well')
    parser.add_argument('--out', required=True, help='parameter YAML for --params-file')
    parser.add_argument('--mag-only', action='store_true',
                        help='fit the magnetometer alone (a session of turning the board, no '
                             'rests needed); the file then holds its parameters only, unless '
                             '--params-file gives the others')
    parser.add_argument('--params-file', metavar='FILE',
                        help='a calibration to keep the parameters not fitted now from (the '
                             'accelerometer and gyro with --mag-only); with --live, also the '
                             'calibration the node runs with, taken off the field of a '
                             '--mag-topic not named *_raw (imu/mag)')
    live = parser.add_argument_group('live (instead of recordings; needs rclpy)')
    live.add_argument('--live', action='store_true',
                      help='guide the poses on the imu/data_raw of a running node (a device '
                           'source), then fit and write the same file')
    live.add_argument('--poses', type=int, default=6, metavar='N',
                      help='distinct poses to take, 6 to 10: the faces, then corners (9 or '
                           'more fit the cross-axis terms; default %(default)s)')
    live.add_argument('--mag', action='store_true',
                      help='after the poses, guide a turn through all directions on the '
                           "node's raw field and fit the magnetometer too (--mag-only: that "
                           'alone)')
    live.add_argument('--mag-topic', default='imu/mag_raw', metavar='TOPIC',
                      help='sensor_msgs/MagneticField topic of --mag and of bag inputs '
                           "(default %(default)s, the device sources' field before "
                           'calibration; imu/mag with --params-file, the file the node runs '
                           'with)')
    live.add_argument('--timeout', type=float, default=300.0, metavar='S',
                      help='give up (exit 2, no file) after S seconds (default %(default)s)')
    parser.add_argument('--gravity', type=float,
                        default=constants.STANDARD_GRAVITY_M_S2, metavar='M_S2',
                        help='local gravity, m/s^2 (default %(default)s)')
    parser.add_argument('--accel-range-g', type=float, default=2.0, metavar='G',
                        help="the accelerometer's full scale in the recordings, g: rest samples "
                             'there are saturated (default %(default)s)')
    add_input_options(parser)
    add_json_option(parser)
    parser.set_defaults(run=run_calibrate)


def _fit_mag(recordings, required):
    """Fit the magnetometer to the recordings' field samples; None (warned) if not required."""
    fields = [rec.mag_t for rec in recordings if rec.mag_t is not None]
    if not fields:
        if required:
            raise magnetometer.MagCalibrationError(
                'no magnetometer in the recordings: --mag-only needs mx, my, mz columns')
        return None
    try:
        return magnetometer.calibrate(np.concatenate(fields))
    except magnetometer.MagCalibrationError as error:
        if required:
            raise
        print(f'warning: magnetometer not calibrated: {error}', file=sys.stderr)
        return None


def run_calibrate(args):
    """Fit, print the summary and write the parameter file; return 0.

    Raises
    ------
    calibration_settings.CalibrationError, magnetometer.MagCalibrationError
        Before anything is written, when the recordings cannot give a
        calibration (:func:`main` turns it into exit code 2).

    """
    settings = calibration_settings.CalibrationSettings(
        gravity_m_s2=args.gravity,
        accel_full_scale_m_s2=args.accel_range_g * constants.STANDARD_GRAVITY_M_S2)
    if args.live == bool(args.files):
        raise SettingsError('calibrate takes recordings or --live, one of the two')
    base = params_from_file(args)[1] if args.params_file else None
    result = mag = None
    if args.live:
        from imu_dcm_fusion.ros import live_calibration
        topic = 'imu/data_raw' if args.topic == bag.DEFAULT_TOPIC else args.topic
        if not args.mag_only:
            result = live_calibration.run(settings, args.poses, topic, args.timeout)
        if args.mag or args.mag_only:
            # A *_raw topic carries the samples before calibration (as imu/data_raw);
            # any other, the field after the running calibration, taken off again.
            raw = args.mag_topic.rstrip('/').endswith('_raw')
            running = sensor_model.IDENTITY if raw or base is None else base
            mag = live_calibration.run_field(args.mag_topic, args.timeout, running)
        sources = [f'live {args.mag_topic}']
    else:
        # A calibration is fitted to raw samples: --params-file is no input model here.
        recordings = read_inputs(args, args.files, calibrated=False)
        if not args.mag_only:
            result = calibrate.calibrate(recordings, settings)
        mag = _fit_mag(recordings, args.mag_only)
        sources = [rec.name for rec in recordings]
    text = calibrate.params_yaml(result, mag, base, sources)
    partial = f'{args.out}.partial'
    with open(partial, 'w', encoding='utf-8') as stream:
        stream.write(text)
    os.replace(partial, args.out)
    import yaml

    written = {}
    for _, section in params_file.node_sections(yaml.safe_load(text)):
        written.update(section)
    payload = {'out': args.out, 'params': written}
    summary = []
    if result is not None:
        payload.update({
            'poses': [{'pose': pose.label(), 'samples': pose.samples,
                       'residual_mg': pose.residual_m_s2 / calibration_settings.MG_M_S2,
                       'residual_deg': pose.residual_deg} for pose in result.poses],
            'coverage_deg': result.coverage_deg, 'warnings': list(result.warnings)})
        summary.append(calibrate.format_calibration(result))
    if mag is not None:
        payload['magnetometer'] = {
            'field_t': mag.field_t, 'samples': mag.samples,
            'coverage_visited': mag.coverage.visited, 'coverage_spread': mag.coverage.spread,
            'raw_norm_spread': mag.raw_norm_spread, 'residual': mag.residual,
            'direction_std_deg': math.degrees(mag.direction_std_rad),
            'warnings': list(mag.warnings)}
        summary.append(magnetometer.format_calibration(mag))
    return finish(args, payload, '\n'.join(summary + [f'wrote {args.out}']))


def add_joint_angles(subparsers):
    """Register ``joint-angles``."""
    parser = subparsers.add_parser(
        'joint-angles', help='relative orientation and hinge angle of two recordings (one IMU '
        'on each segment of a joint)')
    parser.add_argument('proximal', help='recording of the proximal segment (CSV or bag)')
    parser.add_argument('distal', help='recording of the distal segment (CSV or bag)')
    parser.add_argument('out', help='CSV written: ' + ', '.join(joint_angles.COLUMNS)
                        + ', one row per proximal sample')
    parser.add_argument('--proximal-topic', default=bag.DEFAULT_TOPIC,
                        help='sensor_msgs/Imu topic of the proximal IMU in a bag '
                             '(default %(default)s)')
    parser.add_argument('--distal-topic', default=bag.DEFAULT_TOPIC,
                        help='sensor_msgs/Imu topic of the distal IMU in a bag '
                             '(default %(default)s)')
    parser.add_argument('--axis-prox', type=float, nargs=3, metavar=('X', 'Y', 'Z'),
                        help='known hinge axis, proximal sensor frame (with --axis-dist)')
    parser.add_argument('--axis-dist', type=float, nargs=3, metavar=('X', 'Y', 'Z'),
                        help='known hinge axis, distal sensor frame, the same direction')
    parser.add_argument('--output', choices=joint.OUTPUTS, default=joint.JointSettings.output,
                        help='relative orientation out: strict hinge or heading-corrected only '
                             '(default %(default)s)')
    parser.add_argument('--reference-time', type=float, metavar='S',
                        help='take the pose at this time as the reference (zero hinge angle, '
                             'ISB segment frames)')
    parser.add_argument('--score-after', type=float, default=10.0, metavar='S',
                        help='with truth in both: score from this many seconds on '
                             '(default %(default)s)')
    add_filter_options(parser)
    add_json_option(parser)
    parser.set_defaults(run=run_joint_angles)


def run_joint_angles(args):
    """Write the joint's columns; print the axis, heading and errors where there is truth."""
    proximal = bag.read_recording(args.proximal, args.proximal_topic)
    distal = bag.read_recording(args.distal, args.distal_topic)
    for path, rec in ((args.proximal, proximal), (args.distal, distal)):
        for doubt in input_checks.recording_unit_doubts(rec):
            print(f'warning: {path}: {doubt}', file=sys.stderr)
    joint_settings = joint.JointSettings(
        axis_prox=None if args.axis_prox is None else tuple(args.axis_prox),
        axis_dist=None if args.axis_dist is None else tuple(args.axis_dist), output=args.output)
    out, estimator = joint_angles.joint_angles(proximal, distal, settings_from_args(args),
                                               joint_settings, args.reference_time)
    table = np.stack([out[name] for name in joint_angles.COLUMNS], axis=1)
    np.savetxt(args.out, table, delimiter=',', header=','.join(joint_angles.COLUMNS),
               comments='', fmt='%.9g')
    status = estimator.status()
    last = np.flatnonzero(np.isfinite(out['axis_prox'][:, 0]))
    axes = ([None, None] if not len(last) else
            [out[name][last[-1]].tolist() for name in ('axis_prox', 'axis_dist')])
    payload = {'samples': len(proximal), 'axis_state': status.axis_state,
               'axis_reason': status.axis_reason, 'axis_prox': axes[0], 'axis_dist': axes[1],
               'heading_state': status.heading_state,
               'final_heading_deg': math.degrees(float(out['heading_rad'][-1])),
               'final_heading_sigma_deg': math.degrees(float(out['heading_sigma_rad'][-1])),
               'errors': joint_angles.score(proximal, distal, out, args.score_after)}
    lines = [f'wrote {args.out}: {len(proximal)} rows; axis {status.axis_state}'
             + (f' ({status.axis_reason})' if status.axis_reason else '')]
    if axes[0] is not None:
        lines.append('axis prox ' + ' '.join(f'{v:.4f}' for v in axes[0])
                     + '  dist ' + ' '.join(f'{v:.4f}' for v in axes[1]))
    if payload['errors'] is not None:
        lines.append('relative orientation RMSE {relative_rmse_deg:.2f} deg, hinge angle RMSE '
                     '{hinge_rmse_deg:.2f} deg over {scored_samples} samples'
                     .format(**payload['errors']))
    return finish(args, payload, '\n'.join(lines))


COMMANDS = (add_simulate, add_evaluate, add_replay, add_report, add_plot, add_tune,
            add_calibrate, add_joint_angles)


def build_parser():
    """Return the top-level argument parser with every command."""
    parser = argparse.ArgumentParser(
        prog='python3 -m imu_dcm_fusion',
        description='PI-corrected quaternion orientation filter: offline tools.')
    subparsers = parser.add_subparsers(dest='command', required=True)
    for add in COMMANDS:
        add(subparsers)
    return parser


# What bad input raises: a message and exit code 2.  Anything else is a
# defect and keeps its traceback (exit 1).  OSError: a file named on the
# command line that cannot be opened or written.
INPUT_ERRORS = (recording_csv.RecordingError, calibration_settings.CalibrationError,
                magnetometer.MagCalibrationError, SettingsError, OSError)


def main(argv=None):
    """Run a command; errors in the input give a message and exit code 2."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except INPUT_ERRORS as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
