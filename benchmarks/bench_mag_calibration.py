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

"""Magnetometer calibration: fit errors, the coverage thresholds, and BROAD's real field.

1. ``fit``: for each part, ``--boards`` boards drawn by
   ``simulator.datasheet_magnetometer`` (hard iron up to 60 uT per axis,
   principal scales within 8 %, coupling 4 %, the part's noise), a minute of
   turning through all directions at the part's rate: the hard iron's error,
   the soft iron's largest entry error (against the true one scaled to
   ``det 1``) and the worst heading error the calibration leaves over 2000
   random orientations (field 50 uT, dip 65 deg).
2. ``coverage``: sessions that cover less and less of the sphere (turns
   about the vertical with tilts up to 40 to 180 deg, and directions drawn on
   spherical caps of 70 to 135 deg), at noise 0.2, 0.3 and 0.65 uT (the parts,
   and BROAD's sensor), 1000 and 4000 samples, fitted with no refusal: the
   worst heading error by the spread, and by the pair of thresholds
   (``min_spread``, ``max_direction_std_rad``) a session must pass.
3. ``broad``: each BROAD trial's own fit (or why it is refused); where it is
   accepted, the robust spread of the field norm and the standard deviations
   of the dip and of the field's heading in the truth's frame (an
   independent reference), raw against calibrated.

Run: ``python3 benchmarks/bench_mag_calibration.py [fit|coverage|broad ...] [--boards N]``
(the BROAD part reads ``../shared/data/broad`` or ``$IMU_DCM_FUSION_DATA/broad``).
"""

import argparse
import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from imu_dcm_fusion.calibration import magnetometer
from imu_dcm_fusion.core import motions, quaternion, simulator
from imu_dcm_fusion.offline import recording_csv

DIP_RAD = math.radians(65.0)
FIELD_WORLD_T = 50e-6 * np.array([0.0, math.cos(DIP_RAD), -math.sin(DIP_RAD)])
RATES_HZ = {'ak8963': 100.0, 'hmc5883l': 75.0, 'qmc5883l': 100.0}
LOOSE = magnetometer.MagCalibrationSettings(min_spread=0.0, max_direction_std_rad=1.0)


def tilted_session(board, rng, samples, tilt_deg, duration_s=60.0):
    """Turn about the vertical at 30 deg/s, rolling and pitching up to ``tilt_deg``."""
    t = np.linspace(0.0, duration_s, samples, endpoint=False)
    motion = motions.WanderMotion(tilt_amplitude_rad=math.radians(tilt_deg),
                                  yaw_rate_rad_s=math.radians(30.0))
    body = quaternion.rotate(quaternion.conjugate(motion.orientation(t)), FIELD_WORLD_T)
    return simulator.magnetometer_readings(board, body, rng)


def cap_session(board, rng, samples, cap_deg):
    """Field directions drawn evenly on a cap of half-angle ``cap_deg`` about a random axis."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    z = rng.uniform(math.cos(math.radians(cap_deg)), 1.0, samples)
    azimuth = rng.uniform(0.0, 2.0 * math.pi, samples)
    ring = np.sqrt(1.0 - z * z)
    local = np.column_stack([ring * np.cos(azimuth), ring * np.sin(azimuth), z])
    # The rotation taking z to the axis.
    turn = quaternion.from_rotation_vector(
        np.cross([0.0, 0.0, 1.0], axis) / max(np.linalg.norm(np.cross([0.0, 0.0, 1.0], axis)),
                                              1e-12) * math.acos(np.clip(axis[2], -1.0, 1.0)))
    body = quaternion.rotate(turn, local) * np.linalg.norm(FIELD_WORLD_T)
    return simulator.magnetometer_readings(board, body, rng)


def worst_heading_error_deg(fit, board, rng):
    """Largest heading error the calibration leaves over 2000 random orientations."""
    q = quaternion.normalize(rng.normal(size=(2000, 4)))
    body = quaternion.rotate(quaternion.conjugate(q), FIELD_WORLD_T)
    clean = dataclasses.replace(board, noise_t=0.0)
    world = quaternion.rotate(q, fit.correct(simulator.magnetometer_readings(clean, body, rng)))
    return math.degrees(np.max(np.abs(np.arctan2(world[:, 0], world[:, 1]))))


def run_fit(boards):
    print('part      boards  hard iron err uT (max)  soft iron err (max)  worst heading deg')
    for part, rate_hz in RATES_HZ.items():
        rows = []
        for seed in range(boards):
            rng = np.random.default_rng(seed)
            board = simulator.datasheet_magnetometer(rng, part)
            fit = magnetometer.calibrate(tilted_session(board, rng, int(60 * rate_hz), 180.0))
            matrix = np.asarray(board.soft_iron)
            matrix = matrix / np.linalg.det(matrix) ** (1.0 / 3.0)
            rows.append((np.linalg.norm(fit.offset_t - board.hard_iron_t) * 1e6,
                         np.max(np.abs(fit.matrix - matrix)),
                         worst_heading_error_deg(fit, board, rng)))
        worst = np.max(rows, axis=0)
        print(f'{part:9s} {boards:6d}  {worst[0]:22.3f}  {worst[1]:19.5f}  {worst[2]:17.3f}')


def run_coverage(seed=1):
    rng = np.random.default_rng(seed)
    rows = []
    for noise_t in (0.2e-6, 0.3e-6, 0.65e-6):
        for family, values in (('tilt', (40, 45, 50, 60, 75, 90, 180)),
                               ('cap', (70, 80, 90, 100, 110, 135))):
            for value in values:
                for samples in (1000, 4000):
                    drawn = simulator.datasheet_magnetometer(rng)
                    board = dataclasses.replace(drawn, noise_t=noise_t)
                    field = (tilted_session(board, rng, samples, value) if family == 'tilt'
                             else cap_session(board, rng, samples, value))
                    try:
                        fit = magnetometer.calibrate(field, LOOSE)
                    except magnetometer.MagCalibrationError:
                        continue  # no fit at all: refused whatever the thresholds
                    rows.append((fit.coverage.spread, math.degrees(fit.direction_std_rad),
                                 worst_heading_error_deg(fit, board, rng)))
    rows = np.array(rows)
    print(f'{len(rows)} sessions fitted')
    print('spread      sessions  worst heading deg  median')
    for low in np.arange(0.05, 0.6, 0.05):
        here = (rows[:, 0] >= low) & (rows[:, 0] < low + 0.05)
        if here.any():
            print(f'{low:.2f}-{low + 0.05:.2f}  {here.sum():8d}  {rows[here, 2].max():17.2f}  '
                  f'{np.median(rows[here, 2]):6.2f}')
    print('min_spread  max direction std deg  accepted  worst heading deg  refused below 0.5 deg')
    for min_spread in (0.15, 0.2, 0.25, 0.3):
        for max_std in (0.1, 0.15, 0.2, 0.25, 1.0):
            ok = (rows[:, 0] >= min_spread) & (rows[:, 1] <= max_std)
            print(f'{min_spread:10.2f}  {max_std:21.2f}  {ok.sum():4d}/{len(rows):<4d}  '
                  f'{rows[ok, 2].max():17.2f}  {np.sum(~ok & (rows[:, 2] < 0.5)):21d}')


def field_in_truth_frame(rec, field):
    ok = np.all(np.isfinite(rec.truth_wxyz), axis=1)
    return quaternion.rotate(rec.truth_wxyz[ok], field[ok])


def field_figures(rec, field):
    """Return the dip's and the field heading's standard deviations in the truth's frame, deg."""
    world = field_in_truth_frame(rec, field)
    dip = np.degrees(np.arctan2(-world[:, 2], np.hypot(world[:, 0], world[:, 1])))
    heading = np.arctan2(world[:, 0], world[:, 1])
    centre = np.angle(np.mean(np.exp(1j * heading)))
    spread = np.degrees(np.angle(np.exp(1j * (heading - centre))))
    return float(np.std(dip)), float(np.sqrt(np.mean(spread ** 2)))


def run_broad():
    folder = Path(os.environ.get('IMU_DCM_FUSION_DATA',
                                 Path(__file__).resolve().parents[2] / 'shared' / 'data'))
    print('trial  result')
    for path in sorted((folder / 'broad').glob('*.csv.gz')):
        rec = recording_csv.read_csv(path)
        try:
            fit = magnetometer.calibrate(rec.mag_t)
        except magnetometer.MagCalibrationError as error:
            print(f'{path.name[:2]}     refused: {str(error)[:95]}')
            continue
        raw_dip, raw_heading = field_figures(rec, rec.mag_t)
        dip, heading = field_figures(rec, fit.correct(rec.mag_t))
        print(f'{path.name[:2]}     hard iron {np.round(fit.offset_t * 1e6, 2).tolist()} uT, '
              f'principal scales {np.round(np.linalg.eigvalsh(fit.matrix), 4).tolist()}, '
              f'field {fit.field_t * 1e6:.1f} uT, spread {fit.coverage.spread:.2f}, visited '
              f'{100 * fit.coverage.visited:.0f} %\n       norm spread '
              f'{100 * fit.raw_norm_spread:.2f} -> {100 * fit.residual:.2f} %, dip std '
              f'{raw_dip:.2f} -> {dip:.2f} deg, field heading RMS {raw_heading:.2f} -> '
              f'{heading:.2f} deg')


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('parts', nargs='*', metavar='fit|coverage|broad',
                        help='what to measure (default: all three)')
    parser.add_argument('--boards', type=int, default=10)
    args = parser.parse_args()
    unknown = set(args.parts) - {'fit', 'coverage', 'broad'}
    if unknown:
        parser.error(f'unknown part(s) {", ".join(sorted(unknown))}')
    for part in args.parts or ['fit', 'coverage', 'broad']:
        print(f'== {part}')
        {'fit': lambda: run_fit(args.boards), 'coverage': run_coverage,
         'broad': run_broad}[part]()


if __name__ == '__main__':
    main()
