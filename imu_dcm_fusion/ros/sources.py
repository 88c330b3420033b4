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

"""The node's device sources without ROS: the MPU-6050 over I2C, or an emulated one.

:class:`DeviceSource` opens the chip (or the register-level emulator
behind the very same driver), starts it, and on each :meth:`~DeviceSource.poll`
hands the FIFO's frames to the :class:`~imu_dcm_fusion.ros.pipeline.SamplePipeline`,
reporting a device lost, back, or answering at last.  The topic source
needs no adapter: its CDR bytes go straight to
:meth:`~imu_dcm_fusion.ros.pipeline.SamplePipeline.take_cdr`.
"""

import dataclasses
import math
import time

from imu_dcm_fusion.device import i2c_faults, magnetometer, mpu6050_settings
from imu_dcm_fusion.device.device_state import DeviceState
from imu_dcm_fusion.ros import stamps

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_PARAMETERS = 2
EXIT_NO_DEVICE = 3
EXIT_WRONG_DEVICE = 4

# imu/temperature: the die warms over minutes, once a second follows it.
TEMPERATURE_PERIOD_S = 1.0
# sim.magnetometer: the parts behind the chip's auxiliary bus (inside an
# MPU-9250, a GY-87's HMC5883L) and beside it on the host bus (a GY-271).
SIM_MAGNETOMETER_BEHIND_AUX = {'ak8963': True, 'hmc5883l': True, 'qmc5883l': False}
SIM_FAULTS = ('sim.fault_error_probability', 'sim.fault_disconnected',
              'sim.fault_adapter_unplugged')


def settings_from_values(cls, values, prefix=''):
    """Construct a settings dataclass from ``{name: value}`` parameter values.

    Raises
    ------
    ValueError
        From the dataclass' validation, naming the field.

    """
    names = [f.name for f in dataclasses.fields(cls)]
    return cls(**{n: values[prefix + n] for n in names if prefix + n in values})


class StartupError(Exception):
    """The node cannot run; the message says why, ``exit_code`` says it to scripts."""

    def __init__(self, message, exit_code):
        super().__init__(message)
        self.exit_code = exit_code


class DeviceSource:
    """An MPU-6050 (``source`` ``mpu6050``) or its emulation (``sim``) feeding a pipeline.

    Parameters
    ----------
    source : str
        ``'mpu6050'`` or ``'sim'``.
    values : dict
        The node's parameter values (``mpu6050.*``, ``sim.*``,
        ``wait_for_device``, ``recalibrate_on_reconnect``).
    flow : imu_dcm_fusion.ros.pipeline.SamplePipeline
    log : object
        With ``info(str)`` and ``warn(str)``.
    clock_ns : callable
        The node's time, ns: device times are shifted onto it.
    origin : callable
        ``origin(name)`` says where a parameter came from, for errors.

    Attributes
    ----------
    chip : str
        The part's name, for the logs and ``/diagnostics``: the family's
        until the chip answered, then its profile's part.
    where : str
        Where it is (bus and address, or the emulated motion).
    accel_limit_m_s2 : float
        The accelerometer's clipping level from its configured range.
    magnetometer : imu_dcm_fusion.device.magnetometer.Magnetometer or None
        The magnetometer found (parameter ``magnetometer``), None: 6-axis.

    Raises
    ------
    StartupError
        On bad ``mpu6050.*`` or ``sim.*`` values, no device (unless
        ``wait_for_device``), a wrong WHO_AM_I.

    """

    def __init__(self, source, values, flow, log, clock_ns, origin):
        try:
            from imu_dcm_fusion.device import mpu6050
        except ImportError as error:
            raise StartupError(f'source {source} needs the MPU-6050 driver: {error}',
                               EXIT_NO_DEVICE) from None
        try:
            settings = settings_from_values(mpu6050_settings.Mpu6050Settings, values,
                                            prefix='mpu6050.')
        except ValueError as error:
            raise StartupError(f'bad mpu6050 parameter: {error}', EXIT_BAD_PARAMETERS) from None
        self.chip = 'MPU-6050'  # the family, until WHO_AM_I names the part
        self._flow, self._log = flow, log
        self.recalibrate_on_reconnect = values['recalibrate_on_reconnect']
        self.emulator = None
        self.magnetometer = None
        self._magnetometer_choice = values['magnetometer']
        self._magnetometer_note = 'none (magnetometer: none)'
        bypass = self._magnetometer_choice != 'none'
        where = f'I2C bus {settings.bus} at 0x{settings.address:02x}'
        try:
            if source == 'sim':
                self.emulator = _emulate(settings, values, origin)
                # The emulator opens buses as smbus2.SMBus does: the same
                # re-opening path as the real chip.
                device = mpu6050.Mpu6050(self.emulator, settings,
                                         clock_s=self.emulator.time_s,
                                         bus_factory=self.emulator.open_bus, aux_bypass=bypass)
                self.chip = self.emulator.chip.part
                where = f'an emulated {self.chip} ({values["sim.motion"]} motion)'
            else:
                device = mpu6050.Mpu6050.open(settings, bus_missing_ok=values['wait_for_device'],
                                              aux_bypass=bypass)
        except OSError as error:
            raise StartupError(f'no {self.chip} on {where}: {error}', EXIT_NO_DEVICE) from None
        self.where = where
        if self.emulator is not None:
            # Faults set at start hold from the first transfer: the chip is
            # absent, or the adapter unplugged, before the node ever sees it.
            self._sim_faults = {'sim.fault_disconnected': False,
                                'sim.fault_adapter_unplugged': False}
            self.apply_sim_faults({name: values[name] for name in SIM_FAULTS})
        self.waiting = False
        try:
            device.start()
        except i2c_faults.DeviceIdError as error:
            raise StartupError(f'wrong device on {where}: {error}', EXIT_WRONG_DEVICE) from None
        except i2c_faults.Mpu6050Error as error:
            if not values['wait_for_device']:
                raise StartupError(f'no {self.chip} on {where} after {mpu6050.START_ATTEMPTS} '
                                   f'attempts: {error}', EXIT_NO_DEVICE) from None
            device.start_later()
            self.waiting = True
            log.warn(f'no {self.chip} on {where} yet ({error}): waiting for it '
                     '(wait_for_device)')
        self.device = device
        self.time_shift = stamps.DeviceTimeShift(device.clock_s, clock_ns)
        self._temperature_next_s = -math.inf
        self._reconnects = 0
        self._bus_reopens = 0
        self._lost_s = None
        # Clipped readings are flagged: the chip's ranges are known here, not in topic mode.
        flow.gyro_limit_rad_s, self.accel_limit_m_s2 = stamps.full_scale_limits(
            settings.gyro_range_dps, settings.accel_range_g)
        if not self.waiting:
            self.chip = str(device.chip)
            log.info(f'reading {where} at {settings.sample_rate_hz} Hz: {self._found()}')
            self._find_magnetometer()

    def _find_magnetometer(self):
        """Find the magnetometer of the ``magnetometer`` parameter; log what was found.

        ``auto`` tries the part inside the chip (the MPU-9250's AK8963)
        first, then the others; a chip that should hold one and does not
        is said once (a warning and ``/diagnostics``) and runs 6-axis.  A
        part named and absent is an error (exit code 3).
        """
        choice, device = self._magnetometer_choice, self.device
        if choice == 'none':
            return
        built_in = device.chip.magnetometer
        if choice == 'auto':  # the part inside the chip first
            names = sorted(magnetometer.DRIVERS, key=lambda name: name != built_in)
        else:
            names = [choice]
        found = magnetometer.find(lambda: device.bus, names, clock_s=device.clock_s)
        if found is None:
            looked = ', '.join(f'{magnetometer.DRIVERS[n].profile.part} at '
                               f'0x{magnetometer.DRIVERS[n].profile.address:02X}' for n in names)
            if choice != 'auto':
                raise StartupError(f'magnetometer {choice}: nothing answers on {self.where} '
                                   f'with bypass on ({looked}); wiring in docs/driver.md',
                                   EXIT_NO_DEVICE)
            if built_in:
                profile = magnetometer.DRIVERS[built_in].profile
                self._magnetometer_note = (
                    f'none: this {device.chip} has no {profile.part} (an MPU-6500 die sold '
                    f'as {device.chip}?): 6-axis, no heading')
                self._log.warn(f'{device.chip} (WHO_AM_I 0x{device.who_am_i:02X}) but no '
                               f'{profile.part} answers at 0x{profile.address:02X}: boards '
                               f'sold as {device.chip} often carry an MPU-6500 die without one; '
                               'running 6-axis (no imu/mag, no heading)')
            else:
                self._magnetometer_note = f'none found ({looked}): 6-axis'
                self._log.info(f'no magnetometer answers ({looked}): 6-axis')
            return
        try:
            found.start()
        except magnetometer.MagnetometerError as error:
            if choice != 'auto':
                raise StartupError(f'magnetometer {found.profile.part} on {self.where}: '
                                   f'{error}', EXIT_NO_DEVICE) from None
            # Another part with the same ID (the MPU-9150's AK8975 reads WIA 0x48 too).
            self._magnetometer_note = f'none: {error}: 6-axis'
            self._log.warn(f'a magnetometer answers as the {found.profile.part} but does not '
                           f'take its configuration ({error}): running 6-axis')
            return
        self.magnetometer = found
        self._flow.field.noise_t = found.profile.noise_t
        self._log.info(f'magnetometer {found.profile.part} at 0x{found.profile.address:02X} '
                       f'(bypass), {found.profile.rate_hz:g} Hz: publishing imu/mag')

    def _poll_magnetometer(self):
        """Hand the magnetometer's new samples to the pipeline, stamped on ROS time."""
        mag = self.magnetometer
        if mag is None:
            return
        samples = mag.poll()
        for t_s, field_t in samples:
            self._flow.field.take_device(self.time_shift.stamp_ns(t_s), field_t)

    def _found(self):
        """Say which part the driver found, for the log."""
        device = self.device
        return (f'{device.chip} (WHO_AM_I 0x{device.who_am_i:02X}, profile {device.chip.name}, '
                f'stamps {device.diagnostics()["stamp_delay_s"] * 1e3:.2f} ms earlier for the '
                'DLPF delay)')

    def poll(self):
        """Read what the FIFO holds into the pipeline; report a device lost, back or found.

        The die temperature goes with every sample to the pipeline (the
        sensor model's gyro temperature term) and, at most every
        :data:`TEMPERATURE_PERIOD_S` of sample time, to
        ``outputs.temperature`` with the stamp of the batch's last sample.
        """
        device = self.device
        batch = device.poll()
        if device.counters.reconnects != self._reconnects:
            self._device_back()
        if self.waiting and len(batch):
            self.waiting = False
            self._bus_reopens = device.counters.bus_reopens  # a first opening
            self.chip = str(device.chip)
            self._log.info(f'{self.where} answered: reading it at '
                           f'{device.settings.sample_rate_hz} Hz: {self._found()}')
            try:
                self._find_magnetometer()
            except StartupError as error:
                # Too late to refuse the start: the IMU runs, 6-axis.
                self._magnetometer_note = f'none: {error}'
                self._log.warn(f'{error}: running 6-axis')
        self._poll_magnetometer()
        if not len(batch):
            if self._lost_s is None and device.state is DeviceState.RECOVERING:
                self._lost_s = time.monotonic()
                self._flow.warn('device lost', f'device lost: {device.last_error}; '
                                're-initialising with back-off')
            return
        # Device times are on the driver's monotonic clock; shift them onto ROS time.
        self.time_shift.measure()
        stamp_ns = self.time_shift.stamps_ns(batch.time_s).tolist()
        flow = self._flow
        temperature_c = batch.temperature_c.tolist()
        flow.take_batch(batch.time_s.tolist(), batch.gyro_rad_s.tolist(),
                        batch.accel_m_s2.tolist(), stamp_ns, temperature_c)
        last_s = float(batch.time_s[-1])
        publish = flow.outputs.temperature
        if publish is not None and last_s >= self._temperature_next_s:
            self._temperature_next_s = last_s + TEMPERATURE_PERIOD_S
            sec, nanosec = divmod(stamp_ns[-1], 1_000_000_000)
            publish(sec, nanosec, flow.output_frame_id.decode('utf-8', 'replace'),
                    temperature_c[-1])

    def _device_back(self):
        device = self.device
        self._reconnects = device.counters.reconnects
        lost_s = 0.0 if self._lost_s is None else time.monotonic() - self._lost_s
        self._lost_s = None
        message = f'device back after {lost_s:.1f} s: chip re-initialised'
        if device.counters.bus_reopens != self._bus_reopens:
            self._bus_reopens = device.counters.bus_reopens
            message += f' on a re-opened I2C bus {device.settings.bus}'
        dcm_filter = self._flow.filter
        if self.recalibrate_on_reconnect and dcm_filter.settings.calibration_time > 0.0:
            dcm_filter.start_calibration()
            message += (f'; calibrating the gyro offset over '
                        f'{dcm_filter.settings.calibration_time} s: keep the IMU still')
        self._log.info(message)

    def apply_sim_faults(self, values):
        """Source sim: apply the ``sim.fault_*`` values among ``values``."""
        emulator = self.emulator
        if 'sim.fault_error_probability' in values:
            emulator.error_probability = values['sim.fault_error_probability']
        # On changes only: putting back a device that is there would reset
        # the chip under the driver.
        for name, take, restore, taken, restored in (
                ('sim.fault_disconnected', emulator.disconnect, emulator.reconnect,
                 'device taken off the bus', 'device back on the bus, at power-on reset'),
                ('sim.fault_adapter_unplugged', emulator.unplug_adapter, emulator.plug_adapter,
                 'I2C adapter unplugged', 'I2C adapter plugged back in, chip at power-on reset')):
            active = values.get(name, self._sim_faults[name])
            if active == self._sim_faults[name]:
                continue
            self._sim_faults[name] = active
            if active:
                take()
                self._log.warn(f'sim: {taken} ({name})')
            else:
                restore()
                self._log.info(f'sim: {restored}')

    def diagnostics(self):
        """Return the driver's own figures and the shift onto ROS time.

        ``chip`` is the family's name until the part answers.
        """
        info = self.device.diagnostics()
        info['chip'] = info.get('chip') or self.chip
        shift = self.time_shift
        info['ros time slews back'] = shift.slews_back
        info['ros time steps forward'] = shift.steps_forward
        info['ros time slew left (s)'] = f'{shift.slewing_s:.6f}'
        if self.magnetometer is not None:
            info.update(self.magnetometer.diagnostics())
        else:
            info['magnetometer'] = self._magnetometer_note
        return info

    def close(self):
        """Release the bus."""
        self.device.close()


def _emulate(settings, values, origin):
    """Return the real-time emulated MPU-6050 of source sim."""
    import numpy as np

    from imu_dcm_fusion.core import motions, mounting, simulator
    from imu_dcm_fusion.device import emulator
    offset_deg_s = list(values['sim.gyro_offset_deg_s'])
    if len(offset_deg_s) != 3 or not stamps.all_finite(offset_deg_s):
        raise StartupError(f'bad parameter sim.gyro_offset_deg_s'
                           f'{origin("sim.gyro_offset_deg_s")}: need 3 finite '
                           f'values (x, y, z), got {offset_deg_s}', EXIT_BAD_PARAMETERS)
    mounted_rpy_deg = list(values['sim.mounting_rpy_deg'])
    if len(mounted_rpy_deg) != 3 or not stamps.all_finite(mounted_rpy_deg):
        raise StartupError(f'bad parameter sim.mounting_rpy_deg'
                           f'{origin("sim.mounting_rpy_deg")}: need 3 finite values (roll, '
                           f'pitch, yaw in deg), got {mounted_rpy_deg}', EXIT_BAD_PARAMETERS)
    name = values['sim.motion']
    sensor = None
    if name in HINGE_MOTIONS:
        try:
            hinge = emulated_hinge(values, values)
        except ValueError as error:
            raise StartupError(f'bad parameter sim.hinge_axis{origin("sim.hinge_axis")}: '
                               f'{error}', EXIT_BAD_PARAMETERS) from None
        sensor = hinge.proximal_sensor() if name == HINGE_MOTIONS[0] else hinge.distal_sensor()
        motion = None  # on the wall clock from the emulator's time 0, known once it is made
    else:
        motion = emulated_motion(name)
        if any(mounted_rpy_deg):
            motion = motions.MountedMotion(
                motion, mounting.Mounting(*map(float, mounted_rpy_deg)).q_bs)
    accel_errors = {}
    if values['sim.board_seed'] >= 0:
        board = simulator.datasheet_board(np.random.default_rng(values['sim.board_seed']))
        accel_errors = {'accel_bias_m_s2': board.accel_bias_m_s2,
                        'accel_matrix': board.accel_matrix}
    emulated = emulator.Mpu6050Emulator.realtime(
        motion, address=settings.address, seed=values['sim.seed'],
        who_am_i=None if values['sim.who_am_i'] < 0 else values['sim.who_am_i'],
        chip=None if values['sim.chip'] == 'auto' else values['sim.chip'],
        gyro_bias_rad_s=[math.radians(v) for v in offset_deg_s],
        sample_clock_error=values['sim.sample_clock_error'], **accel_errors)
    if sensor is not None:
        # The wall-clock time of emulated time 0, read from the running emulator's clock: the
        # wall clock read before making it put the hinge behind its stamps by however long
        # that took (tens of ms on a loaded host, where NumPy imports numpy.random on its
        # first use, in the constructor), a hinge angle off by that times the joint's rate.
        start_ns = stamps.DeviceTimeShift(emulated.time_s, time.time_ns).stamp_ns(0.0)
        emulated.motion = WallClockMotion(sensor, start_ns * 1e-9 - SIM_EPOCH_S)
    _attach_magnetometer(emulated, emulated.motion, values, origin)
    return emulated


def _attach_magnetometer(emulated, motion, values, origin):
    """Put the magnetometer of ``sim.magnetometer`` on the emulated board."""
    from imu_dcm_fusion.device import mag_emulator
    choice = values['sim.magnetometer']
    part = emulated.chip.magnetometer if choice == 'auto' else choice
    if part in ('', 'none'):
        return
    if part == 'ak8963' and emulated.chip.magnetometer != 'ak8963':
        raise StartupError(f'bad parameter sim.magnetometer{origin("sim.magnetometer")}: the '
                           f'AK8963 sits inside an MPU-9250 or MPU-9255, not an '
                           f'{emulated.chip.part} (set sim.chip mpu9250)', EXIT_BAD_PARAMETERS)
    hard_iron_ut = list(values['sim.mag_hard_iron_ut'])
    if len(hard_iron_ut) != 3 or not stamps.all_finite(hard_iron_ut):
        raise StartupError(f'bad parameter sim.mag_hard_iron_ut'
                           f'{origin("sim.mag_hard_iron_ut")}: need 3 finite values (x, y, z '
                           f'in uT), got {hard_iron_ut}', EXIT_BAD_PARAMETERS)
    soft_iron = list(values['sim.mag_soft_iron'])
    if len(soft_iron) != 9 or not stamps.all_finite(soft_iron):
        raise StartupError(f'bad parameter sim.mag_soft_iron{origin("sim.mag_soft_iron")}: need '
                           f'9 finite values (a 3x3 matrix row by row), got {soft_iron}',
                           EXIT_BAD_PARAMETERS)
    emulated.attach(mag_emulator.PARTS[part](
        motion, hard_iron_t=[v * 1e-6 for v in hard_iron_ut],
        soft_iron=[soft_iron[0:3], soft_iron[3:6], soft_iron[6:9]], seed=values['sim.seed']),
        behind_aux=SIM_MAGNETOMETER_BEHIND_AUX[part])


# Rounds of the six faces and four corners in sim.motion poses (70 s each).
SIM_POSE_ROUNDS = 5


def emulated_motion(name):
    """Return the motion of ``sim.motion`` (one of ``node_params.SIM_MOTIONS`` but the hinge's)."""
    from imu_dcm_fusion.core import motions
    if name == 'swing':
        return motions.SwingMotion()
    if name == 'poses':
        # Round after round, as a user asked again: a calibration that joined late, or
        # missed a pose's 3 s of rest on a loaded host, finds it the next round.
        return motions.PoseMotion.from_up(
            (motions.FACES + motions.CORNERS) * SIM_POSE_ROUNDS, hold_s=5.0, move_s=2.0)
    if name == 'tumble':
        # Through every direction within a minute, as calibrate --live --mag asks the user.
        return motions.WanderMotion(tilt_amplitude_rad=math.pi,
                                    yaw_rate_rad_s=math.radians(30.0))
    return motions.StaticMotion()


# The sim.motion values of the two sensors of the emulated hinge, proximal first.
HINGE_MOTIONS = ('hinge_proximal', 'hinge_distal')
# The emulated hinge moves on the wall clock, in seconds since this epoch (2026-01-01 UTC;
# recent, so that a float's resolution stays in nanoseconds): two nodes emulating its two
# sensors, started at different times, then move on one hinge, and its truth at a message's
# stamp t is the motion at t - SIM_EPOCH_S.
SIM_EPOCH_S = 1_767_225_600.0


def emulated_hinge(proximal_values, distal_values):
    """Return the :class:`~imu_dcm_fusion.core.motions.HingeMotion` of ``sim.hinge_*``.

    Parameters
    ----------
    proximal_values, distal_values : dict
        Parameter values of the nodes emulating the proximal and the
        distal sensor (``sim.hinge_*`` from the first, each one's
        ``sim.mounting_rpy_deg`` for its sensor's mounting on its segment).

    Raises
    ------
    ValueError
        On an axis that is not 3 finite numbers of non-zero length.

    """
    from imu_dcm_fusion.core import motions, mounting
    axis = [float(v) for v in proximal_values['sim.hinge_axis']]
    if len(axis) != 3 or not stamps.all_finite(axis) or not any(axis):
        raise ValueError(f'need 3 finite values, not all zero, got {axis}')
    q_mount_prox, q_mount_dist = (
        tuple(mounting.Mounting(*map(float, values['sim.mounting_rpy_deg'])).q_bs)
        for values in (proximal_values, distal_values))
    return motions.HingeMotion(
        axis_body=tuple(axis),
        angle_amplitude_rad=math.radians(proximal_values['sim.hinge_amplitude_deg']),
        angle_period_s=proximal_values['sim.hinge_period_s'],
        angle_offset_rad=math.radians(proximal_values['sim.hinge_offset_deg']),
        q_mount_prox_wxyz=q_mount_prox, q_mount_dist_wxyz=q_mount_dist)


@dataclasses.dataclass(frozen=True)
class WallClockMotion:
    """A motion whose time is ``offset_s`` later than its emulator's (which starts at 0).

    Attributes
    ----------
    motion : object
        Any motion of :mod:`imu_dcm_fusion.core.simulator`.
    offset_s : float
        Added to every time (a NumPy array, as the emulator asks) before it
        reaches ``motion``.

    """

    motion: object
    offset_s: float

    def orientation(self, t_s):
        """Return the motion's orientation at ``t_s + offset_s``."""
        return self.motion.orientation(t_s + self.offset_s)

    def linear_acceleration(self, t_s):
        """Return the motion's linear acceleration at ``t_s + offset_s``."""
        return self.motion.linear_acceleration(t_s + self.offset_s)

    def moving(self, t_s):
        """Return where the motion moves at ``t_s + offset_s``."""
        return self.motion.moving(t_s + self.offset_s)
