# A level 50 m square at 5 m depth (horizontal guidance exercise), NED metres.
mission:
  name: square
  frame_id: world_ned
  max_sim_time: 400.0
  waypoints:
    - [0.0, 0.0, 5.0]
    - [50.0, 0.0, 5.0]
    - [50.0, 50.0, 5.0]
    - [0.0, 50.0, 5.0]
    - [0.0, 0.0, 5.0]
