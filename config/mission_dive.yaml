# A straight transect with a dive and a climb (vertical guidance exercise), NED metres.
mission:
  name: dive
  frame_id: world_ned
  max_sim_time: 400.0
  waypoints:
    - [0.0, 0.0, 2.0]
    - [60.0, 0.0, 12.0]     # dive at about 9.5 degrees
    - [120.0, 0.0, 12.0]    # level
    - [180.0, 0.0, 4.0]     # climb
