# Parameters of the quatlos_ros guidance node (quatlos_ros/ros/guidance_node.py), with their
# defaults. `/**:` applies them under any namespace (e.g. __ns:=/auv1), the node name
# `guidance` keeps them to that node:
#   ros2 run quatlos_ros guidance_node --ros-args --params-file config/guidance.yaml
# Floats must be written as floats (8.0, not 8): ROS parameters are statically typed.
/**:
  guidance:
    ros__parameters:
      # LOS law: coupled (3-D heading and pitch) | horizontal | vertical
      mode: coupled
      # quaternion (trig-free law) | euler (Euler law converted to a quaternion)
      representation: quaternion
      # Lookahead distances Delta_h, Delta_v [m], > 0
      lookahead_horizontal: 8.0
      lookahead_vertical: 8.0
      # Sphere of acceptance radius R [m], > 0 and below the shortest segment
      acceptance_radius: 3.0
      # Sideslip (beta) / angle-of-attack (alpha) compensation
      compensate_sideslip: true
      compensate_angle_of_attack: true
      # Below this speed [m/s] beta = alpha = 0
      min_speed: 0.05
      # Guidance law: los (the paper's) | ilos (integral LOS) | alos (adaptive LOS),
      # docs/MATH.md §8; live: a change of law resets the estimates, new gains keep them
      law: los
      # ILOS integral gains kappa_h, kappa_v [m/s], >= 0 (0: no integral action);
      # kappa ~ gamma * Delta^2 gives the same response as ALOS (MATH.md §8.6)
      ilos_kappa_horizontal: 0.38
      ilos_kappa_vertical: 0.38
      # ALOS adaptation gains gamma_h, gamma_v [1/(m s)], >= 0 (0: no adaptation)
      alos_gamma_horizontal: 0.006
      alos_gamma_vertical: 0.006
      # ALOS projection: |beta_hat|, |alpha_hat| <= M + epsilon [rad], M + epsilon < pi/2
      alos_max_estimate: 0.35
      alos_projection_margin: 0.02
      # Longest step [s] the estimators and the command filter integrate over, whatever
      # the gap between two odometry stamps
      max_integration_step: 1.0
      # Time-varying lookahead Delta(e) = (Delta - Delta_min) exp(-decay e^2) + Delta_min:
      # Delta_min [m] (at most the lookahead when decay > 0), decay [1/m^2] (0: constant)
      lookahead_horizontal_min: 4.0
      lookahead_vertical_min: 4.0
      lookahead_horizontal_decay: 0.0
      lookahead_vertical_decay: 0.0
      # Corner fillets of this radius [m], >= 0 (0: sharp corners), MATH.md §9.2
      turn_radius: 10.0
      # Low-pass filter on the desired attitude, bandwidth [rad/s], >= 0 (0: off)
      command_filter_bandwidth: 0.0
      # After the last waypoint: stop (hold last course, level) | extrapolate
      end_behavior: stop
      # Prepend the vehicle's position to every new path
      start_from_current_position: false
      # A new path starts on the segment the vehicle projects onto
      select_segment_by_projection: true
      # No valid odometry for this long [s, node clock] -> "odometry stale", no output
      odom_timeout: 1.0
      # Expected frame_id of odometry and paths; empty accepts any (read-only)
      world_frame: world_ned
