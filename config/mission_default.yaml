# The demo's default mission (`demo`, `make demo`): a small survey pattern at depth.
# Waypoints are NED metres [north, east, down]; z is positive DOWN (depth).
# The vehicle starts at rest at the origin on the surface (simulator initial_state).
mission:
  name: survey
  frame_id: world_ned
  # Simulation-time budget, s: the demo fails the mission if it is not complete by then.
  max_sim_time: 600.0
  waypoints:
    - [0.0, 0.0, 2.0]      # start of the first leg, 2 m deep
    - [80.0, 0.0, 6.0]     # north, descending to 6 m
    - [80.0, 40.0, 6.0]    # east, level
    - [0.0, 40.0, 10.0]    # south, descending to 10 m
    - [0.0, 80.0, 10.0]    # east, level
