# Parameters of launch/joint_angles.launch.py: the joint_angles node, with its defaults, and
# what makes the two emulated chips of the emulated hinge two different chips.
# "live" ones change at run time (ros2 param set /joint_angles joint_name knee); the others
# are read once at start.  Floats must be written with a decimal point (0.0, not 0).
/joint_angles:
  ros__parameters:
    # The joint's name in joint_states (as in the robot's URDF).  Live.
    joint_name: joint
    # frame_id of joint/orientation; empty: the proximal input's (the relative orientation is
    # expressed in the proximal sensor frame).  Read-only.
    frame_id: ""
    # The hinge axis in the proximal and in the distal sensor frame, if known (both, the same
    # direction of the same line, any length); [0.0, 0.0, 0.0] for both: estimate them from
    # the motion, again and again while the joint moves.  Live.
    axis_prox: [0.0, 0.0, 0.0]
    # (see axis_prox)
    axis_dist: [0.0, 0.0, 0.0]
    # ~/estimate_axis estimates from the motion of the last this many seconds; 0.0: all the
    # motion kept (axis_window_s).  Live.
    estimate_axis_window_s: 0.0
    # The pairs of this long (s) go through the joint estimator together (one call for many
    # costs a fraction of one per pair); each is still published with its own stamp, up to
    # this much later.  0.0: each pair at once.  Read-only.
    joint_batch_s: 0.05
    # A stamp earlier than its stream's newest by more than this (s) resets pairing and joint
    # (a bag loop, a restarted publisher); smaller steps back are refused.  Live.
    time_jump_back_s: 1.0
    # A stamp further than this (s) ahead of the node's clock (plus a publisher clock's learnt
    # offset) is refused; 0.0: no check.  Live.
    future_stamp_tolerance_s: 1.0
    # Depth of each input subscription (BEST_EFFORT, VOLATILE).  Read-only.
    input_queue_depth: 1000
    # Period of /diagnostics, s.  Read-only.
    diagnostics_period_s: 1.0
    # Joint model: hinge (one rotation axis: knee, elbow, finger, a robot joint).  Read-only.
    joint_type: hinge
    # joint/orientation: hinge (the rotation about the axis composed with the fixed alignment
    # the axes imply) or free (heading-corrected only).  Live.
    output: hinge
    # The axis estimate: motion kept (s), how often it is re-estimated (s), how much motion
    # the first estimate waits for (s), the rate the motion is kept at (Hz), and the gyro
    # rate that makes a sample motion (rad/s).  Live.
    axis_window_s: 20.0
    # (see axis_window_s)
    axis_update_period_s: 1.0
    # (see axis_window_s)
    axis_min_motion_s: 3.0
    # (see axis_window_s)
    axis_sample_rate_hz: 50.0
    # (see axis_window_s)
    motion_threshold_rad_s: 0.17453292519943295
    # An axis estimate is refused when the RMS joint rate of the window is below this
    # (rad/s), when less than this share of the relative rotation is about the axis, or when
    # the other relative sign of the axes explains the motion less than this many times
    # worse.  Live.
    axis_min_joint_rate_rad_s: 0.17453292519943295
    # (see axis_min_joint_rate_rad_s)
    axis_min_quality: 0.8
    # (see axis_min_joint_rate_rad_s)
    axis_min_sign_margin: 1.5
    # The relative heading filter: error of one correlation time of hinge measurements with a
    # horizontal axis (rad), that correlation time (s), the random walks of the heading's
    # drift rate (rad/s/sqrt(s)) and of the heading (rad/sqrt(s)), the drift rate's
    # uncertainty at the start (rad/s).  Live.
    heading_sigma_rad: 0.03490658503988659
    # (see heading_sigma_rad)
    heading_correlation_s: 1.0
    # (see heading_sigma_rad)
    heading_rate_walk_rad_s2: 0.0008726646259971648
    # (see heading_sigma_rad)
    heading_angle_walk_rad: 0.0008726646259971648
    # (see heading_sigma_rad)
    heading_initial_rate_sigma_rad_s: 0.08726646259971647
    # The heading is held (predicted only) while either world axis is within acos(this) of
    # vertical, 0-1.  Live.
    min_axis_horizontal: 0.25881904510252074
    # Pairing by stamp (each proximal sample with the distal state at its stamp).  Live.
    pairing:
      # A proximal sample waits at most this long (s, in stamps) for the distal stream to
      # reach it; then the distal stream's newest is held, carried forward by its rate.
      max_wait_s: 0.1
      # A held distal state at most this old (s); older, the proximal sample is unpaired.
      max_hold_s: 0.2
      # Distal samples further apart than this (s) are a gap, not interpolated across.
      max_interpolation_gap_s: 0.2
      # Span of the distal stream kept ahead of the proximal one (s).
      history_s: 2.0
# The emulated hinge (source sim, the launch file's default): two chips of one hinge, each
# with its own gyro offset (2 deg/s class), sample clock error, mounting on its segment and
# noise seed.  The hinge itself is sim.hinge_* (config/imu_dcm_fusion.yaml), the same for both.
/proximal/imu_dcm_fusion:
  ros__parameters:
    sim:
      # Read-only, as every sim.* parameter.
      gyro_offset_deg_s: [2.0, -2.0, 1.5]
      # Runs 0.4 % fast.
      sample_clock_error: 0.004
      # Roll, pitch, yaw on the proximal segment, deg.
      mounting_rpy_deg: [10.0, -5.0, 30.0]
      # Noise seed.
      seed: 1
/distal/imu_dcm_fusion:
  ros__parameters:
    sim:
      # Read-only, as every sim.* parameter.
      gyro_offset_deg_s: [-1.5, 2.0, -2.0]
      # Runs 0.6 % slow.
      sample_clock_error: -0.006
      # Roll, pitch, yaw on the distal segment, deg.
      mounting_rpy_deg: [-20.0, 15.0, -60.0]
      # Noise seed.
      seed: 2
