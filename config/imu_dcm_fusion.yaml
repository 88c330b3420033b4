# Parameters of the imu_dcm_fusion node, with their defaults.
# "live" ones change at run time (ros2 param set /imu_dcm_fusion kp 0.5); the others are
# read once at start.  Floats must be written with a decimal point (0.0, not 0).
/**:
  ros__parameters:
    # Where samples come from: sim (emulated MPU-6050, no hardware needed), mpu6050 (the chip
    # over I2C) or topic (sensor_msgs/Imu on imu/data_raw).  Read-only.
    source: sim
    # frame_id of the published messages; in topic mode input with another frame_id is
    # rejected.  Read-only.
    frame_id: imu_link
    # Publish imu/data and imu/rpy every n-th filter step, 1-1000 (the filter still runs on
    # every sample).  Live.
    publish_decimation: 1
    # Device sources: also publish the samples on imu/data_raw (REP 145).  Read-only.
    publish_raw: true
    # A step between stamps above this (s) is not integrated: samples were lost.  Live.
    max_sample_gap_s: 0.2
    # A stamp earlier than the previous one by more than this (s) resets the filter (bag loop,
    # restarted sensor); smaller steps back are skipped as out of order.  Live.
    time_jump_back_s: 1.0
    # Roll/pitch standard deviation (rad) in orientation_covariance; yaw always gets pi^2/3,
    # since a 6-axis IMU cannot observe heading.  Live.
    tilt_stddev_rad: 0.05
    # Device sources: gyro noise (rad/s) for angular_velocity_covariance (MPU-6050 datasheet:
    # 0.05 deg/s RMS).  Topic mode copies the input's covariance.  Live.
    gyro_stddev_rad_s: 0.0008726646259971648
    # Device sources: accelerometer noise (m/s^2) for linear_acceleration_covariance
    # (datasheet: 400 ug/sqrt(Hz) over 100 Hz).  Live.
    accel_stddev_m_s2: 0.0392266
    # Topic mode: depth of the sensor-data-QoS subscription queue.  Read-only.
    input_queue_depth: 100
    # Device sources: FIFO poll period (s); each poll processes every frame.  Read-only.
    poll_period_s: 0.005
    # Period of /diagnostics (s).  Read-only.
    diagnostics_period_s: 1.0
    # Filter (FilterSettings), all live.
    # Proportional gain Kp of the PI correction (Eq. 15), 1/s, 0-1e4.
    kp: 0.1
    # Integral gain Ki (Eq. 15), 1/s^2, 0-1e4.
    ki: 0.0
    # Gyro-offset calibration window at start and on ~/calibrate (s, Eq. 10); 0 disables it.
    calibration_time: 1.0
    # Estimator of the paper's Table 1: gyro, accel, full or pi.
    estimator: pi
    # Orientation update: imp (quaternion product, Eq. 8) or comp (axis rotations, Eq. 4).
    dcm_path: imp
    # A gyro sample further than this (rad/s) from the window's mean aborts the calibration.
    calibration_gyro_tolerance_rad_s: 0.05
    # The same for the accelerometer (m/s^2).
    calibration_accel_tolerance_m_s2: 0.5
    # Below this accelerometer norm (m/s^2) there is no gravity direction: gyro only.
    min_accel_m_s2: 1.0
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
    # Source sim, read-only.
    sim:
      # Emulated motion: swing (5 s at rest, then +-90 deg about x, y, z) or static.
      motion: swing
      # Seed of the emulated sensor noise.
      seed: 0
