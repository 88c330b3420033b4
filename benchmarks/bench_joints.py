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

"""Joint core on the two-IMU pendulum: every pair, the issue's scoring, per pair and mean.

What it measures
----------------
``../shared/data/joints`` (or ``$IMU_DCM_FUSION_DATA/joints``): for every joint listed in each
trial's ``meta.json``, both segments through the project's ``DcmFilter`` (defaults, sample by
sample) and the pair through ``JointEstimator`` (defaults: axes estimated online, no truth
used), exactly as ``python3 -m imu_dcm_fusion joint-angles`` does; then the relative
orientation RMSE (total angle) and the hinge angle RMSE over the samples after 10 s with
``moving = 1`` in both (``offline.joint_angles.score``), and their means over the pairs.

Run: ``python3 benchmarks/bench_joints.py [--output free] [--json]``.
"""

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from imu_dcm_fusion.core import joint
from imu_dcm_fusion.offline import joint_angles, recording_csv


def data_dir():
    root = os.environ.get('IMU_DCM_FUSION_DATA')
    base = Path(root) if root else Path(__file__).resolve().parents[2] / 'shared' / 'data'
    return base / 'joints'


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--output', choices=joint.OUTPUTS, default='hinge')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    folder = data_dir()
    if not folder.is_dir():
        print(f'no pendulum data at {folder}', file=sys.stderr)
        return 2
    settings = joint.JointSettings(output=args.output)
    rows = []
    for trial in sorted(p for p in folder.iterdir() if (p / 'meta.json').exists()):
        meta = json.loads((trial / 'meta.json').read_text())
        for pair in meta['joints']:
            prox = recording_csv.read_csv(trial / f"{pair['proximal']}.csv.gz")
            dist = recording_csv.read_csv(trial / f"{pair['distal']}.csv.gz")
            out, estimator = joint_angles.joint_angles(prox, dist, joint_settings=settings)
            errors = joint_angles.score(prox, dist, out)
            rows.append({'pair': f"{trial.name} {pair['proximal']}-{pair['distal']}",
                         'axis': estimator.status().axis_state, **errors})
            if not args.json:
                print(f"{rows[-1]['pair']:<28} {errors['relative_rmse_deg']:7.2f} "
                      f"{errors['hinge_rmse_deg']:6.2f}  {rows[-1]['axis']}", flush=True)
    relative = np.array([r['relative_rmse_deg'] for r in rows])
    hinge = np.array([r['hinge_rmse_deg'] for r in rows])
    summary = {'pairs': rows, 'mean_relative_rmse_deg': float(np.mean(relative)),
               'median_relative_rmse_deg': float(np.median(relative)),
               'max_relative_rmse_deg': float(np.max(relative)),
               'mean_hinge_rmse_deg': float(np.mean(hinge))}
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        print()
    else:
        print(f"mean over {len(rows)} pairs: relative {summary['mean_relative_rmse_deg']:.2f} "
              f"(median {summary['median_relative_rmse_deg']:.2f}, max "
              f"{summary['max_relative_rmse_deg']:.1f}) deg, hinge "
              f"{summary['mean_hinge_rmse_deg']:.2f} deg")
    return 0


if __name__ == '__main__':
    sys.exit(main())
