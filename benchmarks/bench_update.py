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

"""Per-sample cost of ``DcmFilter.update`` next to peers, on the same data in the same run.

Ours twice: with the plain Python step, and with the numba-compiled step
the node takes over once it is ready (``use_compiled_step``; compiled or
loaded from numba's cache before timing, if numba is installed).
Peers: ahrs' Mahony (pure Python/NumPy), x-io Fusion (``imufusion``, C) and VQF
(``vqf``, C++), each called once per sample from Python as a node would.
Run on demand (``pip install -r requirements-bench.txt``), from the
repository root::

    PYTHONPATH=. python3 benchmarks/bench_update.py [RECORDING] [--samples N] [--repeats R]

Without a recording it simulates a swing trial.  Prints microseconds per
sample (best of the repeats, CPU time) and each one's ratio to ours.
"""

import argparse
import time

import numpy as np

from bench_batch import best_time_s, load
from imu_dcm_fusion.core import constants, fusion


def ours(gyro, accel, dt_s, step=None):
    f = fusion.DcmFilter()
    if step is not None:
        f.use_compiled_step(step)
    for g, a in zip(gyro, accel):
        f.update(g, a, dt_s)


def ours_compiled(gyro, accel, dt_s):
    ours(gyro, accel, dt_s, fusion.compiled_step())


def ahrs_mahony(gyro, accel, dt_s):
    from ahrs.filters import Mahony
    f = Mahony(frequency=1.0 / dt_s)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    for g, a in zip(gyro, accel):
        q = f.updateIMU(q, g, a)


def xio_fusion(gyro, accel, dt_s):
    import imufusion
    f = imufusion.Ahrs()
    f.set_sample_period(dt_s)
    gyro_deg_s = np.degrees(gyro)
    accel_g = accel / constants.STANDARD_GRAVITY_M_S2
    for g, a in zip(gyro_deg_s, accel_g):
        f.update_no_magnetometer(g, a)
        f.get_quaternion()


def vqf_update(gyro, accel, dt_s):
    from vqf import VQF
    f = VQF(dt_s)
    for g, a in zip(gyro, accel):
        f.update(g, a)
        f.getQuat6D()


PEERS = {'imu_dcm_fusion DcmFilter.update': ours,
         'imu_dcm_fusion, compiled step': ours_compiled, 'ahrs Mahony.updateIMU': ahrs_mahony,
         'x-io Fusion (imufusion)': xio_fusion, 'VQF update (vqf)': vqf_update}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('recording', nargs='?', help='recording CSV (default: simulated)')
    parser.add_argument('--samples', type=int, default=20000)
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args()
    gyro, accel, dt, _ = load(args.recording, args.samples)
    dt_s = float(dt[0])
    peers = dict(PEERS)
    if fusion.compiled_step() is None:  # compiles it, or loads it from the cache, once
        del peers['imu_dcm_fusion, compiled step']
    # CPU time, not wall time: the per-sample cost, whatever else the machine does.
    results = {name: best_time_s(f, (gyro, accel, dt_s), args.repeats, time.process_time)
               / len(gyro) * 1e6 for name, f in peers.items()}
    reference = results['imu_dcm_fusion DcmFilter.update']
    print(f'{len(gyro)} samples, best of {args.repeats}, CPU time per sample')
    print(f'{"filter":<34} {"us/sample":>10} {"vs ours":>8}')
    for name, value in results.items():
        print(f'{name:<34} {value:10.2f} {value / reference:7.2f}x')


if __name__ == '__main__':
    main()
