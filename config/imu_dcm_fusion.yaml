# Parameters of the imu_dcm_fusion node, with their defaults.
# "live" ones change at run time (ros2 param set /imu_dcm_fusion kp 0.5); the others are
# read once at start.  Floats must be written with a decimal point (0.0, not 0).
/**:
  ros__parameters:
    # Where samples come from: sim (an emulated MPU-6050, no hardware needed), mpu6050 (the chip
    # over I2C) or topic (sensor_msgs/Imu on imu/data_raw). One of: 'sim', 'mpu6050', 'topic'.
    # Read-only.
    source: sim
    # frame_id of the published messages; empty: the input's (topic mode) or imu_link (device
    # sources). Read-only.
    frame_id: ""
    # Topic mode: input with another frame_id is rejected; empty accepts any frame_id. Read-only.
    expected_frame_id: ""
    # Non-empty (base_link, say): also publish the body's orientation, rates and specific force on
    # body/imu/data in this frame, through the mounting, and give imu/rpy as the body's. Read-only.
    body_frame_id: ""
    # Rotation from the body frame to the sensor frame (a static transform's rpy, deg):
    # upside down is roll 180.0; a board turned a quarter left is yaw 90.0.  ~/level learns roll
    # and pitch while the robot stands level and still.  Live.
    mounting:
      # Rotation from the body frame to the sensor frame, roll (about x), deg; composed
      # yaw-pitch-roll as a static transform's rpy. ~/level learns roll and pitch. Range -180 to
      # 180. Live.
      roll_deg: 0.0
      # Mounting pitch (about y), deg. Range -90 to 90. Live.
      pitch_deg: 0.0
      # Mounting yaw (about z), deg: not observable from gravity, so ~/level keeps it. Range -180
      # to 180. Live.
      yaw_deg: 0.0
    # ~/level: the window, s, over which the robot stands level and still while the mounting's roll
    # and pitch are learnt. Range 0.1 to 60. Live.
    level_time_s: 2.0
    # World frame of the published orientation (imu/data, body/imu/data, imu/rpy): enu (x east, y
    # north, z up: REP 103), ned (x north, y east, z down) or nwu (x north, y west, z up); rates
    # and specific force stay in the sensor's axes. One of: 'enu', 'ned', 'nwu'. Live.
    world_frame: enu
    # Magnetic declination, deg, east of true north positive: the published north is true north,
    # the magnetic north turned by it (with a magnetometer and initial_heading magnetic; 6-axis it
    # only offsets the yaw). Range -180 to 180. Live.
    declination_deg: 0.0
    # Also publish the acceleration without gravity on imu/linear_acceleration
    # (geometry_msgs/AccelWithCovarianceStamped, sensor frame). Read-only.
    publish_linear_acceleration: false
    # Publish imu/data and imu/rpy every n-th filter step (the filter still runs on every sample).
    # Range 1 to 1000. Live.
    publish_decimation: 1
    # Device sources: also publish the samples on imu/data_raw (REP 145). Read-only.
    publish_raw: true
    # A stamp earlier than the previous one by more than this resets the filter (a bag loop, a
    # restarted sensor); smaller steps back are skipped as out of order.  Gaps forward are the
    # filter's max_dt_s. Range 0 to 3600. Live.
    time_jump_back_s: 1.0
    # Topic mode: a stamp further than this ahead of the node's clock (plus the publisher clock
    # offset, learnt from a run of consistent stamps) is rejected and does not become the time
    # reference; 0 = no check. Range 0 to 1e+06. Live.
    future_stamp_tolerance_s: 1.0
    # An input rate above this is reported on /diagnostics as an overload (WARN); 0 = no ceiling.
    # The executor thread's load is watched regardless. Range 0 to 1e+06. Live.
    max_input_rate_hz: 2000.0
    # Device sources: calibrate the gyro offset again when the device comes back after a loss (keep
    # it still then). Live.
    recalibrate_on_reconnect: false
    # Device sources: when the MPU-6050 does not answer at start (or /dev/i2c-N is missing), keep
    # trying with back-off, ERROR on /diagnostics meanwhile, instead of exiting with code 3.  A
    # wrong WHO_AM_I at start still exits (code 4). Read-only.
    wait_for_device: false
    # Standard deviation reported for roll and pitch in orientation_covariance (yaw gets the
    # filter's heading variance: pi^2/3, unobservable, without a magnetometer). Range 0 to 3.14159.
    # Live.
    tilt_stddev_rad: 0.05
    # Device sources: gyro noise for angular_velocity_covariance (datasheet value; topic mode
    # copies the input covariance). Range 0 to 10. Live.
    gyro_stddev_rad_s: 0.0008726646259971648
    # Device sources: accelerometer noise for linear_acceleration_covariance (datasheet value).
    # Range 0 to 100. Live.
    accel_stddev_m_s2: 0.0392266
    # Topic mode: subscription queue depth (BEST_EFFORT, VOLATILE): 1 s at 1 kHz, so that a stall
    # of publisher or node and the catch-up burst after it lose nothing. Range 1 to 10000.
    # Read-only.
    input_queue_depth: 1000
    # Device sources: FIFO poll period; each poll processes every frame that arrived. Range 0.001
    # to 0.05. Read-only.
    poll_period_s: 0.005
    # Period of /diagnostics. Range 0.1 to 60. Read-only.
    diagnostics_period_s: 1.0
    # Run the filter step compiled by numba, where numba is installed: compiled at start in a child
    # process into numba's cache (seconds the first time, then loaded from it) while the Python
    # step runs; the same results for a fraction of the CPU; /diagnostics says which step runs.
    # false: the Python step only, without importing numba. Read-only.
    compiled_step: true
    # Filter (FilterSettings, imu_dcm_fusion/core/fusion.py), all live.

    # Proportional gain of the PI correction (Eq. 15), 1/s. Range 0 to 10000. Live.
    kp: 0.55
    # Integral gain of the PI correction (Eq. 15), 1/s^2; the offset estimator does its work by
    # default. Range 0 to 10000. Live.
    ki: 0.0
    # Gyro-offset averaging window at start, at rest, s (Eq. 10); 0 = none. Range 0 to 3600. Live.
    calibration_time: 1.0
    # Estimator of the paper: 'gyro', 'accel', 'full' or 'pi'. One of: 'gyro', 'accel', 'full',
    # 'pi'. Live.
    estimator: pi
    # Orientation update: 'imp' (Eq. 8, third-order error) or 'comp' (Eq. 4: the increment as z-y-x
    # Euler angles, second-order error). One of: 'imp', 'comp'. Live.
    dcm_path: imp
    # Time constant of the earth-frame accelerometer low-pass before the error, s; 0 = raw
    # accelerometer (Eq. 11). Range 0 to 100. Live.
    accel_time_constant_s: 2.25
    # Bound on the integral term ki*int(e dt) per axis, rad/s. Range 0 to 1000. Live.
    integral_limit_rad_s: 0.003490658503988659
    # Re-estimate the gyro offset whenever the sensor is at rest. Live.
    rest_detection: true
    # Rest: max deviation of the gyro from its low-pass, rad/s. Range 0 to 100. Live.
    rest_gyro_tolerance_rad_s: 0.03490658503988659
    # Rest: max deviation of the accelerometer from its low-pass, m/s^2. Range 0 to 1000. Live.
    rest_accel_tolerance_m_s2: 0.5
    # Rest: steady for at least this long, s. Range 0 to 3600. Live.
    rest_min_time_s: 1.5
    # Rest: time constant of the detector's low-passes, s. Range 0 to 100. Live.
    rest_time_constant_s: 0.5
    # Rest: the offset's vertical part (a slow turn about the vertical reads the same) is learnt
    # only within 3 sigma of the estimate plus this, rad/s. Range 0 to 100. Live.
    rest_offset_tolerance_rad_s: 0.03490658503988659
    # Rest: the offset's horizontal part follows readings within 3 sigma of the estimate plus this
    # (a drift); further ones only once the rest proves them (see docs/bias.md), so that the start
    # of a slow turn is not learnt, rad/s. Range 0 to 100. Live.
    rest_horizontal_tolerance_rad_s: 0.0017453292519943296
    # Rest: max turn of the gravity direction since the rest began, so that a slow turn about a
    # horizontal axis is not a rest, rad. Range 0 to 1. Live.
    rest_tilt_tolerance_rad: 0.017453292519943295
    # Rest: error of the offset measured by 1 s of rest beyond the white noise (tremor, vibration),
    # rad/s*sqrt(s); T seconds give this / sqrt(T). Range 0 to 1. Live.
    rest_offset_noise_rad_s: 0.0
    # Learn the gyro offset in motion too, from the tilt error (pi estimator with
    # accel_time_constant_s > 0). Live.
    offset_in_motion: true
    # Offset in motion: tilt error per accelerometer time constant that the offset does not explain
    # (linear acceleration, scale errors), rad. Range 0 to 1. Live.
    tilt_noise_rad: 0.005061454830783556
    # Offset in motion: error of the first sample's tilt (linear acceleration at the start),
    # estimated with the offset so that its decay through the loop is not taken for one, rad. Range
    # 0 to 3.2. Live.
    initial_tilt_sigma_rad: 0.08726646259971647
    # Bound on each axis of the learnt offset, rad/s (MPU6050: +-20 deg/s zero-rate output). Range
    # 0 to 100. Live.
    gyro_offset_max_rad_s: 0.3490658503988659
    # Gyro white-noise density, rad/s/sqrt(Hz) (MPU6050: 0.005 deg/s). Range 0 to 1. Live.
    gyro_noise_density_rad_s: 8.726646259971648e-05
    # Random walk of the gyro offset, rad/s/sqrt(s): how fast the estimate follows a drifting
    # offset. Range 0 to 1. Live.
    offset_random_walk_rad_s: 7.853981633974483e-05
    # Uncertainty of an unknown gyro offset (a start without calibration or stored offset) and cap
    # on its growth, rad/s. Range 0 to 100. Live.
    offset_sigma_max_rad_s: 0.17453292519943295
    # Calibration aborts (moving) if a gyro sample is further than this from the window's mean,
    # rad/s. Range 0 to 100. Live.
    calibration_gyro_tolerance_rad_s: 0.05
    # Calibration aborts (moving) if an accelerometer sample is further than this from the window's
    # mean, m/s^2. Range 0 to 1000. Live.
    calibration_accel_tolerance_m_s2: 0.5
    # Below this accelerometer norm there is no gravity direction (free fall): gyro only, m/s^2.
    # Range 0 to 100. Live.
    min_accel_m_s2: 1.0
    # An accelerometer axis at or above this is clipped: gyro only, m/s^2; 0 = unknown. Range 0 to
    # 10000. Live.
    accel_saturation_m_s2: 0.0
    # Gyro readings above this are rejected as implausible, rad/s. Range 0 to 10000. Live.
    max_gyro_rad_s: 100.0
    # Accelerometer readings above this are rejected as implausible, m/s^2. Range 0 to 100000.
    # Live.
    max_accel_m_s2: 1000.0
    # A longer gap between samples is not integrated, s. Range 0 to 3600. Live.
    max_dt_s: 1.0
    # Heading: gain of the magnetic heading error in the correction (Eq. 15 plus the heading term),
    # 1/s; 0 = the field is watched but never corrects. Range 0 to 1000. Live.
    mag_gain: 0.09
    # Heading: a field whose norm is further than this fraction from the learnt norm is a
    # disturbance. Range 0 to 10. Live.
    mag_norm_tolerance: 0.15
    # Heading: a field whose dip is further than this from the learnt dip is a disturbance, rad.
    # Range 0 to 3.14159. Live.
    mag_dip_tolerance_rad: 0.17453292519943295
    # Heading: time constant of the learnt field norm and dip, s. Range 0 to 100000. Live.
    mag_reference_time_constant_s: 30.0
    # Heading: a disturbance whose norm and dip stay steady this long while the sensor turns is a
    # new place, and its field the new reference, s. Range 0 to 100000. Live.
    mag_new_field_time_s: 20.0
    # Heading: standard deviation of the heading while the field is trusted, rad (orientation
    # covariance's yaw). Range 0 to 3.14159. Live.
    mag_heading_sigma_rad: 0.03490658503988659
    # Heading: at the first field sample, 'magnetic' (yaw from the field) or 'zero' (yaw 0 there,
    # held by the field). One of: 'magnetic', 'zero'. Live.
    initial_heading: magnetic
    # The MPU-6050 (sources mpu6050 and sim), all read-only.
    mpu6050:
      # I2C bus number (``/dev/i2c-<bus>``); the Raspberry Pi header is 1. Read-only.
      bus: 1
      # 0x68 with AD0 low, 0x69 with AD0 high. Read-only.
      address: 104
      # Full scale +-250, 500, 1000 or 2000 deg/s (the paper: 250). Read-only.
      gyro_range_dps: 250
      # Full scale +-2, 4, 8 or 16 g (the paper: 2). Read-only.
      accel_range_g: 2
      # Digital low-pass filter DLPF_CFG 0-6 (3: 44 Hz accel, 42 Hz gyro on the MPU-6050); its
      # delay is taken off the stamps. Read-only.
      dlpf_cfg: 3
      # Output data rate; must be one of :func:`valid_sample_rates_hz`. Read-only.
      sample_rate_hz: 200.0
      # ``auto``: the profile is chosen by WHO_AM_I; or a profile name of
      # :data:`registers.PROFILES` to drive whatever answers as that part. Read-only.
      chip: auto
      # WHO_AM_I values to accept besides the known ones, comma-separated (``0x72,0x98``): a chip
      # you vouch for.  It is driven with the ``chip`` profile, or the MPU-6050's with ``auto``.
      # Read-only.
      accept_who_am_i: ''
    # The magnetometer: auto (device sources: the part inside the chip, the MPU-9250's AK8963, else
    # an AK8963, HMC5883L or QMC5883L that answers with the chip's auxiliary bus in bypass; topic
    # mode: imu/mag), none (6-axis), or a part that must answer: ak8963, hmc5883l, qmc5883l. One
    # of: 'auto', 'none', 'ak8963', 'hmc5883l', 'qmc5883l'. Read-only.
    magnetometer: auto
    # Source sim.
    sim:
      # Source sim: the emulated motion (swing: +-90 deg about x, y, z after 5 s at rest; poses: 5
      # s still in each of the six faces up and four corners, 2 s turns between, the round five
      # times: for calibrate --live; tumble: turning through every direction, never still: for
      # calibrate --live --mag; hinge_proximal, hinge_distal: the sensor on either segment of the
      # simulated hinge sim.hinge_*, on the wall clock, so that two nodes emulate one hinge). One
      # of: 'swing', 'static', 'poses', 'tumble', 'hinge_proximal', 'hinge_distal'. Read-only.
      motion: swing
      # Source sim: the emulated chip's sample clock runs fast by this fraction (-0.005: 0.5 %
      # slow), as every chip's own oscillator does; the stamps follow the host clock regardless.
      # Range -0.03 to 0.03. Read-only.
      sample_clock_error: 0.0
      # Source sim, hinge motions: the hinge axis in both segments' body frames (any length).
      # Read-only.
      hinge_axis: [0.0, 1.0, 0.0]
      # Source sim, hinge motions: amplitude of the hinge angle's sinusoid, deg. Range 0 to 180.
      # Read-only.
      hinge_amplitude_deg: 50.0
      # Source sim, hinge motions: its period, s. Range 0.1 to 600. Read-only.
      hinge_period_s: 2.3
      # Source sim, hinge motions: the hinge angle it swings about, deg. Range -180 to 180.
      # Read-only.
      hinge_offset_deg: 40.0
      # Source sim: -1 an ideal accelerometer; otherwise its bias, scale and cross-axis errors
      # drawn within the MPU6050 datasheet limits from this seed, as simulator.datasheet_board (the
      # calibrate command's simulated boards). Range -1 to 2147483647. Read-only.
      board_seed: -1
      # Source sim: seed of the emulated sensor noise and faults. Range 0 to 2147483647. Read-only.
      seed: 0
      # Source sim: the part emulated (a profile of imu_dcm_fusion.device.registers); auto: the
      # part sim.who_am_i names, the MPU-6050 for -1 or an unknown ID. One of: 'auto', 'mpu6050',
      # 'mpu6500', 'mpu9250', 'mpu9255', 'mpu6515', 'clone98', 'clone72'. Read-only.
      chip: auto
      # Source sim: what the emulated chip's WHO_AM_I reads; -1: the part's own (an unknown ID
      # tests the wrong-device exit). Range -1 to 255. Read-only.
      who_am_i: -1
      # Source sim: the emulated gyro's zero-rate offset about x, y, z, deg/s (a typical MPU-6050;
      # the datasheet allows +-20), which the calibration estimates. Read-only.
      gyro_offset_deg_s: [2.5, -1.8, 1.2]
      # Source sim: how the emulated board is mounted on the emulated body, which does sim.motion:
      # roll, pitch, yaw, deg, as mounting.* (the truth for body_frame_id, mounting.* and ~/level
      # to find; on its segment for the hinge motions). Read-only.
      mounting_rpy_deg: [0.0, 0.0, 0.0]
      # Source sim: the emulated magnetometer: auto (the AK8963 inside an emulated MPU-9250 or
      # MPU-9255, none beside another chip), none (an MPU-9250 without one, as boards with an
      # MPU-6500 die), ak8963, hmc5883l (a GY-87: behind the auxiliary bus), qmc5883l (a GY-271 on
      # the host bus). One of: 'auto', 'none', 'ak8963', 'hmc5883l', 'qmc5883l'. Read-only.
      magnetometer: auto
      # Source sim: the emulated board's hard iron, the offset added to the field, IMU axes, uT.
      # Read-only.
      mag_hard_iron_ut: [0.0, 0.0, 0.0]
      # Source sim: the emulated board's soft iron S, row by row: the part reads S f + b of the
      # field f (b: sim.mag_hard_iron_ut). Read-only.
      mag_soft_iron: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
      # Source sim: chance that an I2C transfer fails (EIO or EREMOTEIO), from the start of
      # streaming. Range 0 to 1. Live.
      fault_error_probability: 0.0
      # Source sim: true takes the emulated device off the bus (every transfer fails); false puts
      # it back at power-on reset, as a re-plugged chip. Live.
      fault_disconnected: false
      # Source sim: true pulls the emulated USB-I2C adapter (every transfer fails with ENODEV, the
      # bus cannot be opened); false plugs it back, chip at power-on reset: only a re-opened bus
      # works. Live.
      fault_adapter_unplugged: false
    # Where the gyro offset the node trusts is kept between runs (written at rest and at exit,
    # loaded at start, so that a start in motion uses it); $ROS_HOME is ~/.ros unless set, {node}
    # the node's name; empty disables. Read-only.
    state_file: $ROS_HOME/{node}_gyro_offset.json
    # The sensor model every sample goes through before the filter (docs/calibration.md), as
    # "python3 -m imu_dcm_fusion calibrate" writes it; the defaults are the identity (samples as
    # they come).  All read-only.
    calibration:
      # Accelerometer zero-g offset b, sensor frame, m/s^2 (3). Read-only.
      accel_bias_m_s2: [0.0, 0.0, 0.0]
      # Accelerometer scale, cross-axis and alignment matrix K, row by row (9); a = K^-1 (a_raw -
      # b). Read-only.
      accel_matrix: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
      # Gyro offset o_ref at the reference temperature, rad/s (3). Read-only.
      gyro_offset_rad_s: [0.0, 0.0, 0.0]
      # Change of the gyro offset per deg C of die temperature, rad/s/C (3). Read-only.
      gyro_temperature_slope_rad_s_per_c: [0.0, 0.0, 0.0]
      # Die temperature T_ref of gyro_offset_rad_s, C. Read-only.
      gyro_reference_temperature_c: 25.0
      # Gyro per-axis scale S (3); omega = (omega_raw - o(T)) / S. Read-only.
      gyro_scale: [1.0, 1.0, 1.0]
      # Magnetometer hard iron o, sensor frame, tesla (3). Read-only.
      mag_offset_t: [0.0, 0.0, 0.0]
      # Magnetometer soft iron S, symmetric, row by row (9); m = S^-1 (m_raw - o). Read-only.
      mag_matrix: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
