# Parameters of the imu_dcm_fusion node, with their defaults.
# "live" ones change at run time (ros2 param set /imu_dcm_fusion kp 0.5); the others are
# read once at start.  Floats must be written with a decimal point (0.0, not 0).
/**:
  ros__parameters:
    # Where samples come from: sim (emulated MPU-6050, no hardware needed), mpu6050 (the chip
    # over I2C) or topic (sensor_msgs/Imu on imu/data_raw).  Read-only.
    source: sim
    # frame_id of the published messages; empty: the input's (topic mode), imu_link (device
    # sources).  Read-only.
    frame_id: ""
    # Topic mode: input with another frame_id is rejected (counted on /diagnostics); empty
    # accepts any frame_id.  Read-only.
    expected_frame_id: ""
    # Non-empty (e.g. base_link): also publish body/imu/data in this frame (the body's
    # orientation, rates and specific force through the mounting below), and imu/rpy gives the
    # body's roll, pitch, yaw.  Empty: imu/data in the sensor frame only (REP 145).  Read-only.
    body_frame_id: ""
    # Rotation from the body frame to the sensor frame (a static transform's rpy, deg):
    # upside down is roll 180.0; a board turned a quarter left is yaw 90.0.  ~/level learns roll
    # and pitch while the robot stands level and still.  Live.
    mounting:
      # About x, -180 to 180.
      roll_deg: 0.0
      # About y, -90 to 90.
      pitch_deg: 0.0
      # About z, -180 to 180 (gravity cannot tell it: ~/level keeps it).
      yaw_deg: 0.0
    # ~/level: the window (s) over which the mounting's roll and pitch are learnt.  Live.
    level_time_s: 2.0
    # Also publish the acceleration without gravity on imu/linear_acceleration
    # (geometry_msgs/AccelWithCovarianceStamped, sensor frame).  Read-only.
    publish_linear_acceleration: false
    # Publish imu/data and imu/rpy every n-th filter step, 1-1000 (the filter still runs on
    # every sample).  Live.
    publish_decimation: 1
    # Device sources: also publish the samples on imu/data_raw (REP 145).  Read-only.
    publish_raw: true
    # A stamp earlier than the previous one by more than this (s) resets the filter (bag loop,
    # restarted sensor); smaller steps back are skipped as out of order.  Gaps forward are the
    # filter's max_dt_s (below).  Live.
    time_jump_back_s: 1.0
    # Topic mode: a stamp more than this (s) ahead of the node's clock is rejected and does not
    # become the time reference.  A publisher clock consistently ahead or behind (no time sync)
    # is learnt from a run of consistent stamps (one WARN naming the offset) and the rule then
    # counts from the publisher's clock; 0 = no check.  Live.
    future_stamp_tolerance_s: 1.0
    # An input rate above this (Hz) is reported as an overload (WARN on /diagnostics); 0 = no
    # ceiling.  The executor thread's load is watched regardless.  Live.
    max_input_rate_hz: 2000.0
    # Device sources: calibrate the gyro offset again when a lost device comes back (it must be
    # still then).  Live.
    recalibrate_on_reconnect: false
    # Device sources: when the MPU-6050 does not answer at start (or /dev/i2c-N is missing),
    # keep trying with back-off (ERROR on /diagnostics meanwhile) instead of exiting with
    # code 3.  A wrong WHO_AM_I at start still exits (code 4).  Read-only.
    wait_for_device: false
    # Roll/pitch standard deviation (rad) in orientation_covariance; yaw always gets pi^2/3,
    # since a 6-axis IMU cannot observe heading.  Live.
    tilt_stddev_rad: 0.05
    # Device sources: gyro noise (rad/s) for angular_velocity_covariance (MPU-6050 datasheet:
    # 0.05 deg/s RMS).  Topic mode copies the input's covariance.  Live.
    gyro_stddev_rad_s: 0.0008726646259971648
    # Device sources: accelerometer noise (m/s^2) for linear_acceleration_covariance
    # (datasheet: 400 ug/sqrt(Hz) over 100 Hz).  Live.
    accel_stddev_m_s2: 0.0392266
    # Topic mode: depth of the subscription queue (BEST_EFFORT, VOLATILE, so that reliable and
    # best-effort publishers both match): 1 s at 1 kHz, for a stall and its catch-up burst.
    # Read-only.
    input_queue_depth: 1000
    # Device sources: FIFO poll period (s); each poll processes every frame.  Read-only.
    poll_period_s: 0.005
    # Period of /diagnostics (s).  Read-only.
    diagnostics_period_s: 1.0
    # Run the filter step compiled by numba where it is installed (compiled on a thread at
    # start while the Python step runs; the same results).  Read-only.
    compiled_step: true
    # Filter (FilterSettings, imu_dcm_fusion/fusion.py), all live; keep in step with its
    # defaults (test_node.py checks).
    # Proportional gain of the PI correction (Eq. 15), 1/s. Range 0 to 10000.
    kp: 0.55
    # Integral gain of the PI correction (Eq. 15), 1/s^2; the offset estimator does its work by
    # default. Range 0 to 10000.
    ki: 0.0
    # Gyro-offset averaging window at start, at rest, s (Eq. 10); 0 = none. Range 0 to 3600.
    calibration_time: 1.0
    # Estimator of the paper: 'gyro', 'accel', 'full' or 'pi'.
    estimator: pi
    # Orientation update: 'imp' (Eq. 8, third-order error) or 'comp' (Eq. 4: the increment as
    # z-y-x Euler angles, second-order error).
    dcm_path: imp
    # Time constant of the earth-frame accelerometer low-pass before the error, s; 0 = raw
    # accelerometer (Eq. 11). Range 0 to 100.
    accel_time_constant_s: 2.25
    # Bound on the integral term ki*int(e dt) per axis, rad/s. Range 0 to 1000.
    integral_limit_rad_s: 0.003490658503988659
    # Re-estimate the gyro offset whenever the sensor is at rest.
    rest_detection: true
    # Rest: max deviation of the gyro from its low-pass, rad/s. Range 0 to 100.
    rest_gyro_tolerance_rad_s: 0.03490658503988659
    # Rest: max deviation of the accelerometer from its low-pass, m/s^2. Range 0 to 1000.
    rest_accel_tolerance_m_s2: 0.5
    # Rest: steady for at least this long, s. Range 0 to 3600.
    rest_min_time_s: 1.5
    # Rest: time constant of the detector's low-passes, s. Range 0 to 100.
    rest_time_constant_s: 0.5
    # Rest: the offset's vertical part (a slow turn about the vertical reads the same) is learnt
    # only within 3 sigma of the estimate plus this, rad/s. Range 0 to 100.
    rest_offset_tolerance_rad_s: 0.03490658503988659
    # Rest: the offset's horizontal part follows readings within 3 sigma of the estimate plus
    # this (a drift); further ones only once the rest proves them (see docs/bias.md), so that the
    # start of a slow turn is not learnt, rad/s. Range 0 to 100.
    rest_horizontal_tolerance_rad_s: 0.0017453292519943296
    # Rest: max turn of the gravity direction since the rest began, so that a slow turn about a
    # horizontal axis is not a rest, rad. Range 0 to 1.
    rest_tilt_tolerance_rad: 0.017453292519943295
    # Rest: error of the offset measured by 1 s of rest beyond the white noise (tremor,
    # vibration), rad/s*sqrt(s); T seconds give this / sqrt(T). Range 0 to 1.
    rest_offset_noise_rad_s: 0.0
    # Learn the gyro offset in motion too, from the tilt error (pi estimator with
    # accel_time_constant_s > 0).
    offset_in_motion: true
    # Offset in motion: tilt error per accelerometer time constant that the offset does not
    # explain (linear acceleration, scale errors), rad. Range 0 to 1.
    tilt_noise_rad: 0.005061454830783556
    # Offset in motion: error of the first sample's tilt (linear acceleration at the start),
    # estimated with the offset so that its decay through the loop is not taken for one, rad.
    # Range 0 to 3.2.
    initial_tilt_sigma_rad: 0.08726646259971647
    # Bound on each axis of the learnt offset, rad/s (MPU6050: +-20 deg/s zero-rate output).
    # Range 0 to 100.
    gyro_offset_max_rad_s: 0.3490658503988659
    # Gyro white-noise density, rad/s/sqrt(Hz) (MPU6050: 0.005 deg/s). Range 0 to 1.
    gyro_noise_density_rad_s: 8.726646259971648e-05
    # Random walk of the gyro offset, rad/s/sqrt(s): how fast the estimate follows a drifting
    # offset. Range 0 to 1.
    offset_random_walk_rad_s: 7.853981633974483e-05
    # Uncertainty of an unknown gyro offset (a start without calibration or stored offset) and
    # cap on its growth, rad/s. Range 0 to 100.
    offset_sigma_max_rad_s: 0.17453292519943295
    # Calibration aborts (moving) if a gyro sample is further than this from the window's mean,
    # rad/s. Range 0 to 100.
    calibration_gyro_tolerance_rad_s: 0.05
    # Calibration aborts (moving) if an accelerometer sample is further than this from the
    # window's mean, m/s^2. Range 0 to 1000.
    calibration_accel_tolerance_m_s2: 0.5
    # Below this accelerometer norm there is no gravity direction (free fall): gyro only, m/s^2.
    # Range 0 to 100.
    min_accel_m_s2: 1.0
    # An accelerometer axis at or above this is clipped: gyro only, m/s^2; 0 = unknown (the
    # device sources then set 0.99 of the configured full scale). Range 0 to 10000.
    accel_saturation_m_s2: 0.0
    # Gyro readings above this are rejected as implausible, rad/s. Range 0 to 10000.
    max_gyro_rad_s: 100.0
    # Accelerometer readings above this are rejected as implausible, m/s^2. Range 0 to 100000.
    max_accel_m_s2: 1000.0
    # A longer gap between samples is not integrated, s; the node's one gap rule: the sample
    # after a gap re-anchors the time base and integration resumes from it. Range 0 to 3600.
    max_dt_s: 1.0
    # Heading: gain of the magnetic heading error in the correction (Eq. 15 plus the heading
    # term), 1/s; 0 = the field is watched but never corrects. Range 0 to 1000.
    mag_gain: 0.09
    # Heading: a field whose norm is further than this fraction from the learnt norm is a
    # disturbance. Range 0 to 10.
    mag_norm_tolerance: 0.15
    # Heading: a field whose dip is further than this from the learnt dip is a disturbance,
    # rad. Range 0 to 3.14.
    mag_dip_tolerance_rad: 0.17453292519943295
    # Heading: time constant of the learnt field norm and dip, s. Range 0 to 100000.
    mag_reference_time_constant_s: 30.0
    # Heading: a disturbance whose norm and dip stay steady this long while the sensor turns
    # is a new place, and its field the new reference, s. Range 0 to 100000.
    mag_new_field_time_s: 20.0
    # Heading: standard deviation of the heading while the field is trusted, rad (orientation
    # covariance's yaw). Range 0 to 3.14.
    mag_heading_sigma_rad: 0.03490658503988659
    # Heading: at the first field sample, 'magnetic' (yaw from the field) or 'zero' (yaw 0
    # there, held by the field).
    initial_heading: magnetic
    # The MPU-6050 (sources mpu6050 and sim), all read-only.
    mpu6050:
      # I2C bus number (/dev/i2c-<bus>); the Raspberry Pi header is 1.
      bus: 1
      # I2C address: 104 (0x68, AD0 low) or 105 (0x69, AD0 high).
      address: 104
      # Gyro full scale, deg/s: 250, 500, 1000 or 2000.
      gyro_range_dps: 250
      # Accelerometer full scale, g: 2, 4, 8 or 16.
      accel_range_g: 2
      # Digital low-pass filter DLPF_CFG 0-6 (3: 44 Hz accel, 42 Hz gyro).
      dlpf_cfg: 3
      # Output data rate (Hz): 1 kHz (8 kHz for dlpf_cfg 0) / (1 + divider), at most 1000.
      sample_rate_hz: 200.0
      # The chip profile: auto chooses it by WHO_AM_I (0x68 MPU-6050/6000, 0x70 MPU-6500,
      # 0x71 MPU-9250, 0x72 and 0x98 clones sold as MPU-6050, 0x73 MPU-9255, 0x74 MPU-6515);
      # or one of mpu6050, mpu6500, mpu9250, mpu9255, mpu6515, clone98, clone72 to drive
      # the chip as that part (docs/driver.md, "Which chip do I have").
      chip: auto
      # WHO_AM_I values to accept besides the known ones, comma-separated ('0x55'): a chip you
      # vouch for, driven with the chip profile (auto: as an MPU-6050).  0x00 and 0xFF never.
      accept_who_am_i: ''
    # Source sim.
    sim:
      # Emulated motion: swing (5 s at rest, then +-90 deg about x, y, z), static, poses
      # (5 s still in each face up, four corners, the faces again: for calibrate --live), or
      # hinge_proximal / hinge_distal: the sensor on either segment of the simulated hinge
      # below, on the wall clock, so that two nodes emulate the two sensors of one hinge
      # (launch/joint_angles.launch.py).  Read-only.
      motion: swing
      # The emulated chip's sample clock runs fast by this fraction (-0.005: 0.5 % slow),
      # -0.03 to 0.03; the stamps follow the host clock regardless.  Read-only.
      sample_clock_error: 0.0
      # Hinge motions: the hinge axis in both segments' body frames (any length).  Read-only.
      hinge_axis: [0.0, 1.0, 0.0]
      # Hinge motions: the hinge angle swings by this amplitude (deg, 0-180) with this period
      # (s) about this offset (deg, -180 to 180).  Read-only.
      hinge_amplitude_deg: 50.0
      # (see hinge_amplitude_deg)
      hinge_period_s: 2.3
      # (see hinge_amplitude_deg)
      hinge_offset_deg: 40.0
      # Emulated accelerometer errors: -1 an ideal one; a seed draws bias, scale and
      # cross-axis errors within the datasheet limits (simulator.datasheet_board).  Read-only.
      board_seed: -1
      # Seed of the emulated sensor noise and faults.  Read-only.
      seed: 0
      # The part emulated: auto (the part of who_am_i; the MPU-6050 for -1 or an unknown ID)
      # or a profile: mpu6050, mpu6500, mpu9250, mpu9255, mpu6515, clone98, clone72.  Read-only.
      chip: auto
      # What the emulated WHO_AM_I reads: -1 the part's own; an ID no profile knows (85 =
      # 0x55) makes the node exit with code 4 (wrong device), unless accepted.  Read-only.
      who_am_i: -1
      # The emulated gyro's zero-rate offset about x, y, z (deg/s): a typical MPU-6050 (the
      # datasheet allows +-20 deg/s), so the calibration has something to remove; its estimate
      # is "gyro offset (rad/s)" on /diagnostics.  [0.0, 0.0, 0.0] for an ideal gyro.  Read-only.
      gyro_offset_deg_s: [2.5, -1.8, 1.2]
      # How the emulated board is mounted on the emulated body, which does sim.motion: roll,
      # pitch, yaw (deg), as mounting.*; the truth that body_frame_id with mounting.* (or
      # ~/level) must find.  For the hinge motions: on its segment.  Read-only.
      mounting_rpy_deg: [0.0, 0.0, 0.0]
      # Fault injection: chance that an I2C transfer fails (EIO/EREMOTEIO), 0-1.  Live.
      fault_error_probability: 0.0
      # Fault injection: true takes the emulated chip off the bus, false plugs it back in
      # (at power-on reset).  Live.
      fault_disconnected: false
      # Fault injection: true pulls the emulated USB-I2C adapter (every transfer fails with
      # ENODEV, the bus cannot be opened), false plugs it back (chip at power-on reset); the
      # driver closes the dead bus and re-opens it.  Live.
      fault_adapter_unplugged: false
    # Where the gyro offset the node trusts is kept between runs (written at rest and at exit,
    # loaded at start, so that a start in motion uses it): $ROS_HOME is ~/.ros unless set,
    # {node} the node's name; empty disables.  Read-only.
    state_file: $ROS_HOME/{node}_gyro_offset.json
    # The sensor model every sample goes through before the filter (docs/calibration.md), as
    # "python3 -m imu_dcm_fusion calibrate" writes it; the defaults are the identity (samples as
    # they come).  All read-only.
    calibration:
      # Accelerometer zero-g offset b, sensor frame, m/s^2.
      accel_bias_m_s2: [0.0, 0.0, 0.0]
      # Accelerometer scale, cross-axis and alignment matrix K, row by row; a = K^-1 (a_raw - b).
      accel_matrix: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
      # Gyro offset o_ref at the reference temperature, rad/s.
      gyro_offset_rad_s: [0.0, 0.0, 0.0]
      # Change of the gyro offset per deg C of die temperature (device sources), rad/s/C.
      gyro_temperature_slope_rad_s_per_c: [0.0, 0.0, 0.0]
      # Die temperature T_ref of gyro_offset_rad_s, C (topic input, without a temperature,
      # uses the offset at T_ref).
      gyro_reference_temperature_c: 25.0
      # Gyro per-axis scale S; omega = (omega_raw - o(T)) / S.
      gyro_scale: [1.0, 1.0, 1.0]
      # Magnetometer hard iron o, sensor frame, tesla.
      mag_offset_t: [0.0, 0.0, 0.0]
      # Magnetometer soft iron S, symmetric, row by row; m = S^-1 (m_raw - o).
      mag_matrix: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
