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

"""The node's parameters: name, default, description, range and whether they are live.

``NODE_SPECS`` lists the node's own parameters; the filter's come from
:class:`~imu_dcm_fusion.core.filter_settings.FilterSettings` and the chip's from
:class:`~imu_dcm_fusion.device.mpu6050_settings.Mpu6050Settings`, so each
setting is described where it is validated.
"""

import math

from imu_dcm_fusion.calibration import offset_store
from imu_dcm_fusion.core import sensor_model, world_frame
from imu_dcm_fusion.device import registers
from imu_dcm_fusion.device.magnetometer import MAGNETOMETERS
from imu_dcm_fusion.ros.node_support import ParamSpec


SOURCES = ('sim', 'mpu6050', 'topic')
SIM_MOTIONS = ('swing', 'static', 'poses', 'tumble', 'hinge_proximal', 'hinge_distal')


# The default part's datasheet noise densities over a 100 Hz bandwidth
# (PS-MPU-6000A rev. 3.4 gives 0.05 deg/s total RMS gyro noise at 100 Hz).
_NOISE_BANDWIDTH_HZ = 100.0
DEFAULT_GYRO_STDDEV_RAD_S = (registers.DEFAULT_PROFILE.gyro_noise_density_rad_s
                             * math.sqrt(_NOISE_BANDWIDTH_HZ))
DEFAULT_ACCEL_STDDEV_M_S2 = (registers.DEFAULT_PROFILE.accel_noise_density_m_s2
                             * math.sqrt(_NOISE_BANDWIDTH_HZ))

NODE_SPECS = (
    ParamSpec('source', 'sim', 'Where samples come from: sim (an emulated MPU-6050, no hardware '
              'needed), mpu6050 (the chip over I2C) or topic (sensor_msgs/Imu on '
              'imu/data_raw).',
              read_only=True, choices=SOURCES),
    ParamSpec('frame_id', '', 'frame_id of the published messages; empty: the input\'s '
              '(topic mode) or imu_link (device sources).', read_only=True),
    ParamSpec('expected_frame_id', '', 'Topic mode: input with another frame_id is '
              'rejected; empty accepts any frame_id.', read_only=True),
    ParamSpec('publish_decimation', 1, 'Publish imu/data and imu/rpy every n-th filter '
              'step (the filter still runs on every sample).', value_range=(1, 1000)),
    ParamSpec('body_frame_id', '', 'Non-empty (base_link, say): also publish the body\'s '
              'orientation, rates and specific force on body/imu/data in this frame, through '
              'the mounting, and give imu/rpy as the body\'s.', read_only=True),
    ParamSpec('mounting.roll_deg', 0.0, 'Rotation from the body frame to the sensor frame, '
              'roll (about x), deg; composed yaw-pitch-roll as a static transform\'s rpy. '
              '~/level learns roll and pitch.', value_range=(-180.0, 180.0)),
    ParamSpec('mounting.pitch_deg', 0.0, 'Mounting pitch (about y), deg.',
              value_range=(-90.0, 90.0)),
    ParamSpec('mounting.yaw_deg', 0.0, 'Mounting yaw (about z), deg: not observable from '
              'gravity, so ~/level keeps it.', value_range=(-180.0, 180.0)),
    ParamSpec('level_time_s', 2.0, '~/level: the window, s, over which the robot stands level '
              'and still while the mounting\'s roll and pitch are learnt.',
              value_range=(0.1, 60.0)),
    ParamSpec('world_frame', world_frame.WorldFrame.ENU.value, 'World frame of the published '
              'orientation (imu/data, body/imu/data, imu/rpy): enu (x east, y north, z up: '
              'REP 103), ned (x north, y east, z down) or nwu (x north, y west, z up); rates '
              'and specific force stay in the sensor\'s axes.',
              choices=tuple(frame.value for frame in world_frame.WorldFrame)),
    ParamSpec('declination_deg', 0.0, 'Magnetic declination, deg, east of true north positive: '
              'the published north is true north, the magnetic north turned by it (with a '
              'magnetometer and initial_heading magnetic; 6-axis it only offsets the yaw).',
              value_range=(-180.0, 180.0)),
    ParamSpec('publish_linear_acceleration', False, 'Also publish the acceleration without '
              'gravity on imu/linear_acceleration (geometry_msgs/AccelWithCovarianceStamped, '
              'sensor frame).', read_only=True),
    ParamSpec('publish_raw', True, 'Device sources: also publish the samples on '
              'imu/data_raw (REP 145).', read_only=True),
    ParamSpec('time_jump_back_s', 1.0, 'A stamp earlier than the previous one by more than '
              'this resets the filter (a bag loop, a restarted sensor); smaller steps back '
              'are skipped as out of order.  Gaps forward are the filter\'s max_dt_s.',
              value_range=(0.0, 3600.0)),
    ParamSpec('future_stamp_tolerance_s', 1.0, 'Topic mode: a stamp further than this ahead '
              'of the node\'s clock (plus the publisher clock offset, learnt from a run of '
              'consistent stamps) is rejected and does not become the time reference; '
              '0 = no check.', value_range=(0.0, 1e6)),
    ParamSpec('max_input_rate_hz', 2000.0, 'An input rate above this is reported on '
              '/diagnostics as an overload (WARN); 0 = no ceiling.  The executor thread\'s '
              'load is watched regardless.', value_range=(0.0, 1e6)),
    ParamSpec('recalibrate_on_reconnect', False, 'Device sources: calibrate the gyro offset '
              'again when the device comes back after a loss (keep it still then).'),
    ParamSpec('wait_for_device', False, 'Device sources: when the MPU-6050 does not answer '
              'at start (or /dev/i2c-N is missing), keep trying with back-off, ERROR on '
              '/diagnostics meanwhile, instead of exiting with code 3.  A wrong WHO_AM_I at '
              'start still exits (code 4).', read_only=True),
    ParamSpec('tilt_stddev_rad', 0.05, 'Standard deviation reported for roll and pitch in '
              'orientation_covariance (yaw gets the filter\'s heading variance: pi^2/3, '
              'unobservable, without a magnetometer).', value_range=(0.0, math.pi)),
    ParamSpec('gyro_stddev_rad_s', DEFAULT_GYRO_STDDEV_RAD_S, 'Device sources: gyro noise '
              'for angular_velocity_covariance (datasheet value; topic mode copies the '
              'input covariance).', value_range=(0.0, 10.0)),
    ParamSpec('accel_stddev_m_s2', DEFAULT_ACCEL_STDDEV_M_S2, 'Device sources: accelerometer '
              'noise for linear_acceleration_covariance (datasheet value).',
              value_range=(0.0, 100.0)),
    ParamSpec('input_queue_depth', 1000, 'Topic mode: subscription queue depth (BEST_EFFORT, '
              'VOLATILE): 1 s at 1 kHz, so that a stall of publisher or node and the '
              'catch-up burst after it lose nothing.',
              read_only=True, value_range=(1, 10000)),
    ParamSpec('poll_period_s', 0.005, 'Device sources: FIFO poll period; each poll '
              'processes every frame that arrived.', read_only=True,
              value_range=(0.001, 0.05)),
    ParamSpec('diagnostics_period_s', 1.0, 'Period of /diagnostics.', read_only=True,
              value_range=(0.1, 60.0)),
    ParamSpec('compiled_step', True, 'Run the filter step compiled by numba, where numba is '
              'installed: compiled at start in a child process into numba\'s cache (seconds '
              'the first time, then loaded from it) while the Python step runs; the same '
              'results for a fraction of the CPU; /diagnostics says which step runs.  false: '
              'the Python step only, without importing numba.',
              read_only=True),
    ParamSpec('magnetometer', 'auto', 'The magnetometer: auto (device sources: the part inside '
              'the chip, the MPU-9250\'s AK8963, else an AK8963, HMC5883L or QMC5883L that '
              'answers with the chip\'s auxiliary bus in bypass; topic mode: imu/mag), none '
              '(6-axis), or a part that must answer: ak8963, hmc5883l, qmc5883l.',
              read_only=True, choices=MAGNETOMETERS),
    ParamSpec('sim.motion', 'swing', 'Source sim: the emulated motion (swing: +-90 deg about '
              'x, y, z after 5 s at rest; poses: 5 s still in each of the six faces up and '
              'four corners, 2 s turns between, the round five times: for calibrate --live; '
              'tumble: turning through every direction, never still: for calibrate --live '
              '--mag; hinge_proximal, hinge_distal: the sensor on either segment of the simulated '
              'hinge sim.hinge_*, on the wall clock, so that two nodes emulate one hinge).',
              read_only=True, choices=SIM_MOTIONS),
    ParamSpec('sim.sample_clock_error', 0.0, 'Source sim: the emulated chip\'s sample clock '
              'runs fast by this fraction (-0.005: 0.5 % slow), as every chip\'s own '
              'oscillator does; the stamps follow the host clock regardless.',
              read_only=True, value_range=(-0.03, 0.03)),
    ParamSpec('sim.hinge_axis', [0.0, 1.0, 0.0], 'Source sim, hinge motions: the hinge axis '
              'in both segments\' body frames (any length).', read_only=True),
    ParamSpec('sim.hinge_amplitude_deg', 50.0, 'Source sim, hinge motions: amplitude of the '
              'hinge angle\'s sinusoid, deg.', read_only=True, value_range=(0.0, 180.0)),
    ParamSpec('sim.hinge_period_s', 2.3, 'Source sim, hinge motions: its period, s.',
              read_only=True, value_range=(0.1, 600.0)),
    ParamSpec('sim.hinge_offset_deg', 40.0, 'Source sim, hinge motions: the hinge angle '
              'it swings about, deg.', read_only=True, value_range=(-180.0, 180.0)),
    ParamSpec('sim.board_seed', -1, 'Source sim: -1 an ideal accelerometer; otherwise its '
              'bias, scale and cross-axis errors drawn within the MPU6050 datasheet limits '
              'from this seed, as simulator.datasheet_board (the calibrate command\'s '
              'simulated boards).', read_only=True, value_range=(-1, 2 ** 31 - 1)),
    ParamSpec('sim.seed', 0, 'Source sim: seed of the emulated sensor noise and faults.',
              read_only=True, value_range=(0, 2 ** 31 - 1)),
    ParamSpec('sim.chip', 'auto', 'Source sim: the part emulated (a profile of '
              'imu_dcm_fusion.device.registers); auto: the part sim.who_am_i names, the MPU-6050 '
              'for -1 or an unknown ID.', read_only=True,
              choices=('auto',) + tuple(registers.PROFILES)),
    ParamSpec('sim.who_am_i', -1, 'Source sim: what the emulated chip\'s WHO_AM_I reads; '
              '-1: the part\'s own (an unknown ID tests the wrong-device exit).',
              read_only=True, value_range=(-1, 255)),
    ParamSpec('sim.magnetometer', 'auto', 'Source sim: the emulated magnetometer: auto (the '
              'AK8963 inside an emulated MPU-9250 or MPU-9255, none beside another chip), '
              'none (an MPU-9250 without one, as boards with an MPU-6500 die), ak8963, '
              'hmc5883l (a GY-87: behind the auxiliary bus), qmc5883l (a GY-271 on the host '
              'bus).', read_only=True, choices=MAGNETOMETERS),
    ParamSpec('sim.mag_hard_iron_ut', [0.0, 0.0, 0.0], 'Source sim: the emulated board\'s hard '
              'iron, the offset added to the field, IMU axes, uT.', read_only=True),
    ParamSpec('sim.mag_soft_iron', [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], 'Source sim: '
              'the emulated board\'s soft iron S, row by row: the part reads S f + b of the '
              'field f (b: sim.mag_hard_iron_ut).', read_only=True),
    ParamSpec('sim.fault_error_probability', 0.0, 'Source sim: chance that an I2C transfer '
              'fails (EIO or EREMOTEIO), from the start of streaming.',
              value_range=(0.0, 1.0)),
    ParamSpec('sim.gyro_offset_deg_s', [2.5, -1.8, 1.2], 'Source sim: the emulated gyro\'s '
              'zero-rate offset about x, y, z, deg/s (a typical MPU-6050; the datasheet '
              'allows +-20), which the calibration estimates.', read_only=True),
    ParamSpec('sim.mounting_rpy_deg', [0.0, 0.0, 0.0], 'Source sim: how the emulated board '
              'is mounted on the emulated body, which does sim.motion: roll, pitch, yaw, deg, '
              'as mounting.* (the truth for body_frame_id, mounting.* and ~/level to find; '
              'on its segment for the hinge motions).',
              read_only=True),
    ParamSpec('sim.fault_disconnected', False, 'Source sim: true takes the emulated device '
              'off the bus (every transfer fails); false puts it back at power-on reset, '
              'as a re-plugged chip.'),
    ParamSpec('sim.fault_adapter_unplugged', False, 'Source sim: true pulls the emulated '
              'USB-I2C adapter (every transfer fails with ENODEV, the bus cannot be '
              'opened); false plugs it back, chip at power-on reset: only a re-opened bus '
              'works.'),
    ParamSpec('state_file', offset_store.DEFAULT_PATH, 'Where the gyro offset the node trusts '
              'is kept between runs (written at rest and at exit, loaded at start, so that a '
              'start in motion uses it); $ROS_HOME is ~/.ros unless set, {node} the node\'s '
              'name; empty disables.', read_only=True),
) + tuple(
    # The sensor model every sample goes through before the filter, as `calibrate` writes it.
    ParamSpec(name, default, sensor_model.PARAMETERS[name][:1].upper()
              + sensor_model.PARAMETERS[name][1:] + '.', read_only=True)
    for name, default in sensor_model.to_params(sensor_model.IDENTITY).items())
MOUNTING_PARAMETERS = ('mounting.roll_deg', 'mounting.pitch_deg', 'mounting.yaw_deg')
WORLD_FRAME_PARAMETERS = ('world_frame', 'declination_deg')
