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

"""Inclination error of a held tilted trial on uncalibrated, calibrated and ideal boards.

For each of ``--boards`` simulated MPU6050 boards with errors drawn within
the datasheet (``simulator.datasheet_board``: accelerometer bias +-50/50/80
mg, scale +-3 %, cross-axis +-2 %, gyro scale +-3 %, gyro offset +-3 deg/s)
and datasheet noise at 200 Hz:

1. a calibration recording: the board rests 4 s in each pose of a
   sequence, turned for 2 s between poses; ``calibrate.calibrate`` fits
   the sensor model from it;
2. a held tilted trial (``motions.TILTED``: six poses 15 to 50 deg from
   level, 10 s each, 3 s turns) is scored by ``metrics.score`` (inclination
   RMSE over the turns, BROAD's rule) with the default filter: raw, with
   the fitted model applied (``sensor_model.apply``), and on an ideal board
   with the same gyro offset and noise seed.

Variants: calibration from the six faces and four corners, or from the six
faces only (gravity then gives bias and scale, the turns the cross-axis
terms); boards with symmetric cross-axis coupling (the part gravity can
see), or with every cross-axis entry drawn on its own (which adds a
rotation of the accelerometer against the gyro of up to about 1 deg, seen
only by the turns).

Run: ``python3 benchmarks/bench_calibration.py [--boards N]``.
"""

import argparse
import sys

import numpy as np

from imu_dcm_fusion.calibration import calibrate
from imu_dcm_fusion.core import filter_settings, metrics, motions, sensor_model, simulator
from imu_dcm_fusion.offline import report

RATE_HZ = 200.0
TRIAL = motions.PoseMotion.from_up(motions.TILTED, motions.TILTED_YAWS_RAD,
                                   hold_s=10.0, move_s=3.0)
VARIANTS = (
    ('faces + corners', motions.FACES + motions.CORNERS, True),
    ('faces only', motions.FACES, True),
    ('faces + corners, general K', motions.FACES + motions.CORNERS, False),
    ('faces only, general K', motions.FACES, False),
)


def inclination_deg(rec):
    """Return the default filter's inclination RMSE on a recording, deg."""
    return metrics.score(report.estimate(rec, filter_settings.FilterSettings()), rec)[
        'inclination_rmse_deg']


def main(argv=None):
    """Print one row per variant and board, and the largest gap to the ideal board."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--boards', type=int, default=8)
    args = parser.parse_args(argv)
    print(f'{"variant":<28} {"board":>5} {"raw deg":>8} {"calib deg":>9} {"ideal deg":>9} '
          f'{"calib-ideal":>11}')
    for name, ups, symmetric in VARIANTS:
        calibration_motion = motions.PoseMotion.from_up(ups)
        gaps = []
        for board in range(1, args.boards + 1):
            errors = simulator.datasheet_board(np.random.default_rng(board), symmetric=symmetric)
            session = simulator.simulate(calibration_motion, RATE_HZ,
                                         calibration_motion.duration_s, errors, seed=board)
            model = calibrate.calibrate([session]).model
            trial = simulator.simulate(TRIAL, RATE_HZ, TRIAL.duration_s, errors, seed=100)
            ideal = simulator.simulate(
                TRIAL, RATE_HZ, TRIAL.duration_s,
                simulator.SensorErrors(gyro_bias_rad_s=errors.gyro_bias_rad_s), seed=100)
            raw, calibrated = inclination_deg(trial), inclination_deg(
                sensor_model.apply(trial, model))
            best = inclination_deg(ideal)
            gaps.append(calibrated - best)
            print(f'{name:<28} {board:5d} {raw:8.3f} {calibrated:9.3f} {best:9.3f} '
                  f'{calibrated - best:11.3f}')
        print(f'{name:<28} {"max":>5} {"":8} {"":9} {"":9} {max(gaps):11.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
