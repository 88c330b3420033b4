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

"""CPU cost per sample: FIFO batch reads versus one 14-byte burst per sample.

Run on demand (not a test)::

    python benchmarks/bench_mpu6050_read.py [--seconds 20] [--rate 1000] [--poll-ms 5]

Both paths run on the emulator at the same sample rate, so both columns
include the emulator's own cost of producing the samples; the bus-call
column is what matters on real I2C, where each call is a transaction.
"""

import argparse
import time

from imu_dcm_fusion.core.motions import SwingMotion
from imu_dcm_fusion.device.emulator import Mpu6050Emulator
from imu_dcm_fusion.device.mpu6050 import Mpu6050
from imu_dcm_fusion.device.mpu6050_settings import Mpu6050Settings


def _driver(rate_hz):
    dlpf = 1 if rate_hz > 200 else 3
    settings = Mpu6050Settings(sample_rate_hz=rate_hz, dlpf_cfg=dlpf)
    emu = Mpu6050Emulator(SwingMotion(), record_truth=False)
    imu = Mpu6050(emu, settings, clock_s=emu.time_s, sleep_s=emu.advance)
    imu.configure()
    return emu, imu


def bench_fifo(seconds, rate_hz, poll_s):
    """Return (samples, CPU s, bus calls) reading the FIFO every ``poll_s``."""
    emu, imu = _driver(rate_hz)
    imu.start_fifo()
    calls0, samples = emu.calls, 0
    cpu0 = time.process_time()
    for _ in range(round(seconds / poll_s)):
        emu.advance(poll_s)
        samples += len(imu.read_fifo())
    return samples, time.process_time() - cpu0, emu.calls - calls0


def bench_burst(seconds, rate_hz):
    """Return (samples, CPU s, bus calls) reading one burst per sample period."""
    emu, imu = _driver(rate_hz)
    period_s = 1.0 / rate_hz
    calls0, samples = emu.calls, 0
    cpu0 = time.process_time()
    for _ in range(round(seconds * rate_hz)):
        emu.advance(period_s)
        imu.read_sample()
        samples += 1
    return samples, time.process_time() - cpu0, emu.calls - calls0


def main():
    """Run both and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='emulated seconds')
    parser.add_argument('--rate', type=float, default=1000.0, help='sample rate, Hz')
    parser.add_argument('--poll-ms', type=float, default=5.0, help='FIFO poll interval')
    args = parser.parse_args()
    rows = [(f'FIFO batch, poll {args.poll_ms:g} ms',
             *bench_fifo(args.seconds, args.rate, args.poll_ms / 1000.0)),
            ('14-byte burst per sample', *bench_burst(args.seconds, args.rate))]
    print(f'{args.seconds:g} s emulated at {args.rate:g} Hz')
    print(f'{"method":<28} {"samples":>8} {"CPU us/sample":>14} {"bus calls/sample":>17}')
    per_sample = []
    for name, samples, cpu_s, calls in rows:
        per_sample.append(cpu_s / samples)
        print(f'{name:<28} {samples:>8} {1e6 * cpu_s / samples:>14.1f} {calls / samples:>17.2f}')
    print(f'burst / FIFO CPU ratio: {per_sample[1] / per_sample[0]:.2f}')


if __name__ == '__main__':
    main()
