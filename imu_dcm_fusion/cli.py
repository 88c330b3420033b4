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
sub-parser built by ``add_<name>(subparsers)``.
"""

import argparse
import json
import math
import sys

import numpy as np

from imu_dcm_fusion import fusion, metrics, recording, simulator


def add_filter_options(parser):
    """Add the filter settings as options; defaults are ``FilterSettings()``'s."""
    defaults = fusion.FilterSettings()
    group = parser.add_argument_group('filter settings')
    group.add_argument('--kp', type=float, default=defaults.kp,
                       help='proportional gain, 1/s (default %(default)s)')
    group.add_argument('--ki', type=float, default=defaults.ki,
                       help='integral gain, 1/s^2 (default %(default)s)')
    group.add_argument('--calibration-time', type=float, default=defaults.calibration_time,
                       help='gyro-offset window at start, s (default %(default)s)')
    group.add_argument('--estimator', default=defaults.estimator.value,
                       choices=[e.value for e in fusion.Estimator] + ['all'],
                       help="estimator of the paper, or 'all' to compare the four "
                            '(default %(default)s)')
    group.add_argument('--dcm-path', default=defaults.dcm_path.value,
                       choices=[p.value for p in fusion.DcmPath],
                       help='Q_imp (Eq. 8) or Q_comp (Eq. 4) update (default %(default)s)')


def settings_from_args(args, estimator=None):
    """Build validated ``FilterSettings`` from parsed options."""
    return fusion.FilterSettings(
        kp=args.kp, ki=args.ki, calibration_time=args.calibration_time,
        estimator=estimator or args.estimator, dcm_path=args.dcm_path)


def estimate(rec, settings):
    """Run a fresh filter over a recording; return the (N, 4) orientations."""
    return fusion.DcmFilter(settings).update_batch(rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s)


def add_simulate(subparsers):
    """Register ``simulate``."""
    parser = subparsers.add_parser(
        'simulate', help='write a simulated MPU6050 recording with known truth')
    parser.add_argument('out', help='output CSV (.csv or .csv.gz)')
    parser.add_argument('--motion', choices=['static', 'swings'], default='swings',
                        help='at rest, or +-90 deg swings about each axis (default %(default)s)')
    parser.add_argument('--duration', type=float, default=None,
                        help='length, s (default: 300 static, the swing schedule for swings)')
    parser.add_argument('--rate', type=float, default=200.0, help='sample rate, Hz')
    parser.add_argument('--gyro-bias-deg-s', type=float, nargs=3, default=(0.5, -0.3, 0.8),
                        metavar=('X', 'Y', 'Z'), help='constant gyro offset, deg/s')
    parser.add_argument('--linear-accel', type=float, default=0.0,
                        help='peak linear acceleration while swinging, m/s^2')
    parser.add_argument('--seed', type=int, default=0, help='noise seed')
    parser.set_defaults(run=run_simulate)


def run_simulate(args):
    """Write the recording; return 0."""
    if args.motion == 'static':
        motion = simulator.StaticMotion(roll_rad=0.1, pitch_rad=-0.05)
        duration = args.duration or 300.0
    else:
        motion = simulator.SwingMotion(linear_accel_m_s2=args.linear_accel)
        duration = args.duration or motion.duration_s
    errors = simulator.SensorErrors(gyro_bias_rad_s=tuple(np.radians(args.gyro_bias_deg_s)))
    rec = simulator.simulate(motion, args.rate, duration, errors, seed=args.seed)
    recording.write_csv(rec, args.out)
    print(f'wrote {args.out}: {len(rec)} samples, {duration:.1f} s at {args.rate:g} Hz')
    return 0


def add_evaluate(subparsers):
    """Register ``evaluate``."""
    parser = subparsers.add_parser(
        'evaluate', help='run the filter on recordings and score it against their truth')
    parser.add_argument('files', nargs='+', help='recording CSVs with truth')
    add_filter_options(parser)
    parser.add_argument('--json', metavar='OUT', help='also write the scores as JSON')
    parser.set_defaults(run=run_evaluate)


def _format(value):
    return '     n/a' if math.isnan(value) else f'{value:8.3f}'


def run_evaluate(args):
    """Print per-file and mean inclination/heading RMSE; return 0."""
    if args.estimator == 'all':
        estimators = [e.value for e in fusion.Estimator]
    else:
        estimators = [args.estimator]
    settings = {name: settings_from_args(args, name) for name in estimators}
    recordings = [recording.read_csv(path) for path in args.files]
    results = {}
    for name, setting in settings.items():
        files = []
        for rec in recordings:
            scores = metrics.score(estimate(rec, setting), rec)
            files.append({'path': rec.name, 'samples': scores['samples'],
                          'inclination_rmse_deg': scores['inclination_rmse_deg'],
                          'heading_rmse_deg': scores['heading_rmse_deg']})
        results[name] = {
            'files': files,
            'mean_inclination_rmse_deg': _mean(f['inclination_rmse_deg'] for f in files),
            'mean_heading_rmse_deg': _mean(f['heading_rmse_deg'] for f in files),
        }

    width = max(len(rec.name) for rec in recordings)
    print(f'{"recording":<{width}}  {"estimator":<9} {"samples":>8} '
          f'{"incl deg":>8} {"head deg":>8}')
    for name, result in results.items():
        for f in result['files']:
            print(f'{f["path"]:<{width}}  {name:<9} {f["samples"]:8d} '
                  f'{_format(f["inclination_rmse_deg"])} {_format(f["heading_rmse_deg"])}')
    for name, result in results.items():
        print(f'{"mean":<{width}}  {name:<9} {"":8} '
              f'{_format(result["mean_inclination_rmse_deg"])} '
              f'{_format(result["mean_heading_rmse_deg"])}')
    if args.json:
        payload = results[estimators[0]] if len(estimators) == 1 else {
            'estimators': results}
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(payload, stream, indent=2, allow_nan=True)
    return 0


def _mean(values):
    values = [v for v in values if not math.isnan(v)]
    return float(np.mean(values)) if values else float('nan')


COMMANDS = (add_simulate, add_evaluate)


def build_parser():
    """Return the top-level argument parser with every command."""
    parser = argparse.ArgumentParser(
        prog='python3 -m imu_dcm_fusion',
        description='PI-corrected quaternion orientation filter: offline tools.')
    subparsers = parser.add_subparsers(dest='command', required=True)
    for add in COMMANDS:
        add(subparsers)
    return parser


def main(argv=None):
    """Run a command; errors in the input give a message and exit code 2."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (recording.RecordingError, ValueError, OSError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
