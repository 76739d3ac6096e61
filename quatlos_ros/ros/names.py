"""
Topic, service, frame and node names shared by every quatlos_ros node and test.

ROS-free constants (see docs/DESIGN.md, "ROS interface"). Topic and service names are
relative, so a namespace (``--ros-args -r __ns:=/auv1``) moves a whole vehicle; only
``/diagnostics`` and ``/clock`` are absolute, as ROS tools expect them.

QoS is described here as plain data; ``quatlos_ros.ros.parameters`` turns it into rclpy
``QoSProfile`` objects.
"""

# Topics.
ODOM = 'odom'
WAYPOINTS = 'waypoints'
DESIRED_ATTITUDE = 'desired_attitude'
DESIRED_SURGE = 'desired_surge'
TRACK_ERRORS = 'guidance/track_errors'
LOS_POINT = 'guidance/los_point'
MARKERS = 'guidance/markers'
DRIFT_ESTIMATE = 'guidance/drift_estimate'
DIAGNOSTICS = '/diagnostics'
CLOCK = '/clock'
TRAJECTORY = 'sim/trajectory'

# Services.
RESET = 'guidance/reset'
ENABLE = 'guidance/enable'
SIM_RESET = 'sim/reset'

# Frames (REP 105 with the marine NED / FRD conventions).
WORLD_FRAME = 'world_ned'
BODY_FRAME = 'base_link_frd'

# Node names.
GUIDANCE_NODE = 'guidance'
SIMULATOR_NODE = 'auv_simulator'

# QoS as plain data: (reliability, durability, depth).
# Odometry: best effort subscriber, matches both reliable and best-effort publishers.
QOS_ODOM = {'reliability': 'best_effort', 'durability': 'volatile', 'depth': 10}
# Waypoints: matches `ros2 topic pub`'s default publisher (reliable, volatile).
QOS_WAYPOINTS = {'reliability': 'reliable', 'durability': 'volatile', 'depth': 1}
# Everything else: the rclpy default (reliable, volatile, depth 10).
QOS_DEFAULT = {'reliability': 'reliable', 'durability': 'volatile', 'depth': 10}
