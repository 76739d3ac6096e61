# Parameters of simulator_node (node name auv_simulator), any namespace.
#   ros2 run quatlos_ros simulator_node --ros-args --params-file config/simulator.yaml
# Units: Hz, s, m, rad, m/s. Frames: pose in world_ned (NED), twist in base_link_frd (FRD).
/**/auv_simulator:
  ros__parameters:
    # The vehicle model (read-only): remus100 (Prestero 2001) | mss_remus100 (Fossen's MSS
    # remus100.m); docs/vehicle-model.md. Its physical actuator limits are the defaults of
    # actuators.max_fin_angle [rad], actuators.fin_rate [rad/s], actuators.max_thrust [N],
    # actuators.max_reverse_thrust [N], actuators.thrust_time_constant [s]; they are not
    # listed here on purpose (a value here would pin one plant's limit on the other): add
    # one only to change that limit.
    plant: remus100
    physics_rate: 50.0          # RK4 steps per second of simulation time
    odom_rate: 10.0             # odometry per second of simulation time (50 / 10 = 5 steps)
    real_time_factor: 1.0       # free-running speed; 0.0 = as fast as possible
    lockstep: false             # true: wait for the desired_attitude answering each stamp
    lockstep_timeout: 1.0       # s wall; before the first answer: hold, after: last command
    # The odometry QoS takes rclpy's overrides (read-only; the name carries the namespace),
    # e.g. qos_overrides./odom.publisher.depth: 1000 for a recorder that must miss nothing.
    start_time: 0.0             # simulation time of the first odometry, s
    # [x, y, z, theta, psi, u, v, w, q, r]; shorter lists are padded with zeros.
    initial_state: [0.0, 0.0, 0.0]
    surge_speed: 1.5            # m/s unless desired_surge is published
    current_ned: [0.0, 0.0, 0.0]        # ocean current, NED m/s, constant
    # Linear twist of odometry: ground (over ground, a DVL in bottom lock) | water
    # (relative to the water, a DVL in water track: the current is unseen) | none (zeros:
    # no velocity sensor; the guidance then compensates neither sideslip nor current).
    # The angular rates (0, q, r) are published in every case.
    odometry_velocity: ground
    world_frame: world_ned
    body_frame: base_link_frd
    publish_clock: false        # true: /clock carries simulation time (use_sim_time:=true)
    trajectory_length: 1000     # poses kept in sim/trajectory
    trajectory_period: 1.0      # s of simulation time between trail poses
    # Autopilot (quatlos_ros.sim.autopilot.AutopilotGains, docs/MATH.md §7.10-7.12):
    # moment gains per rad of attitude error (the fins are scheduled with the speed).
    autopilot:
      kp_pitch: 20.0            # N m / rad
      kd_pitch: 20.0            # N m s / rad, at schedule_speed
      ki_pitch: 2.0             # N m / (rad s)
      kp_yaw: 20.0              # N m / rad
      kd_yaw: 20.0              # N m s / rad, at schedule_speed
      kp_surge: 20.0            # N / (m/s)
      ki_surge: 2.0             # N / m
      surge_feedforward: true   # add the drag at the set-point
      restoring_compensation: true    # cancel the CG-CB restoring moment
      trim_feedforward: true    # add the stern-plane moment of the level trim
      max_pitch_command: 0.7853981633974483   # rad (45 deg), |theta_d| clipped
      max_surge_force: 100.0    # N, thrust command limit (the plant's may be lower)
      max_reverse_force: 10.0   # N, reverse-thrust command limit
      min_schedule_speed: 0.5   # m/s; below it the fins are scheduled as at it
      schedule_speed: 1.5       # m/s; kd_* hold here and scale with |u|
      rate_feedforward: true    # damp the rates relative to the set-points' own (§7.12)
      max_reference_rate: 0.5   # rad/s; a set-point change implying more is a jump
      max_reference_interval: 1.0   # s; set-points further apart give no rate
