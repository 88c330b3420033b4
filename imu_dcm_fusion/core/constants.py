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

"""Physical constants, and the default part's datasheet noise, that several wings use."""

import math

STANDARD_GRAVITY_M_S2 = 9.80665
"""Standard gravity, m/s^2 (3rd CGPM, 1901): the chips' ``g`` and the simulated world's gravity."""

# MPU-6000/MPU-6050 product specification rev. 3.4, section 6.1-6.2: rate
# noise spectral density 0.005 deg/s/sqrt(Hz), accelerometer power spectral
# density 400 ug/sqrt(Hz).  The default part: the simulated board's noise,
# the filter's default noise model, and the MPU-6050 chip profile's figures
# (device.registers holds every other part's).
MPU6050_GYRO_NOISE_DENSITY_RAD_S = math.radians(0.005)
MPU6050_ACCEL_NOISE_DENSITY_M_S2 = 400e-6 * STANDARD_GRAVITY_M_S2
