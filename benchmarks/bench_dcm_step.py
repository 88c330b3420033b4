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

"""Per-step error of the two DCM paths against the exact rotation of the increment.

One gyro-only step of the filter turns its orientation by the increment
``sigma = omega dt``; the exact result is the rotation by the vector
``sigma`` (scipy's ``Rotation.from_rotvec``, the oracle).  ``imp`` is the
first-order quaternion product, normalised (Eqs. 7-9); ``comp`` takes the
three components of ``sigma`` as z-y-x Euler angles (Eq. 4).  For each
step size the increment points in random directions from random start
orientations; the table gives the mean and the largest angle between the
filter's result and the exact one, rad.

Run from the repository root::

    PYTHONPATH=. python3 benchmarks/bench_dcm_step.py [--steps 0.01 0.05] [--trials N]
"""

import argparse

import numpy as np
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.core.filter_settings import FilterSettings
from imu_dcm_fusion.core.fusion import DcmFilter


def step_errors_rad(path, step_rad, trials, seed=0):
    """Angles between one filter step and the exact rotation, rad, for ``trials`` increments."""
    rng = np.random.default_rng(seed)
    settings = FilterSettings.paper(estimator='gyro', calibration_time=0.0, dcm_path=path)
    errors = np.empty(trials)
    dt_s = 0.01
    for k in range(trials):
        start = Rotation.random(random_state=rng)
        direction = rng.normal(size=3)
        sigma = step_rad * direction / np.linalg.norm(direction)
        # The first sample sets roll and pitch from gravity with yaw 0: the
        # start orientation is one with yaw 0 and that gravity direction.
        gravity_body = start.inv().apply([0.0, 0.0, 9.81])
        f = DcmFilter(settings)
        w, x, y, z = f.update((0.0, 0.0, 0.0), gravity_body, dt_s).quaternion_wxyz
        begin = Rotation.from_quat([x, y, z, w])
        w, x, y, z = f.update(sigma / dt_s, gravity_body, dt_s).quaternion_wxyz
        exact = begin * Rotation.from_rotvec(sigma)
        errors[k] = (exact.inv() * Rotation.from_quat([x, y, z, w])).magnitude()
    return errors


def main(argv=None):
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--steps', type=float, nargs='+', default=[0.01, 0.05],
                        help='step sizes |sigma|, rad')
    parser.add_argument('--trials', type=int, default=2000, help='increments per step size')
    args = parser.parse_args(argv)
    print(f'{"step rad":>8}  {"path":<4}  {"mean error rad":>14}  {"max error rad":>13}')
    for step_rad in args.steps:
        for path in ('imp', 'comp'):
            errors = step_errors_rad(path, step_rad, args.trials)
            print(f'{step_rad:8.3g}  {path:<4}  {errors.mean():14.2e}  {errors.max():13.2e}')


if __name__ == '__main__':
    main()
