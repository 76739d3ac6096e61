# An example sweep (`sweep config/sweep_corners.yaml --executor processes`): 90° corners
# flown sharp and on fillets of four radii, with two horizontal lookaheads (MATH.md §9.2).
# The zig-zag of the corner goal: 60 m legs alternately north and east, 10 m deep. The
# errors are measured from the path flown, so a larger fillet (an easier path, but further
# inside the waypoints) ranks first; the REMUS 100's full-rudder circle is 12 m across, and
# 10 m is the smallest radius it flies with its rudder off the stop nearly all the time
# (RMS / max cross-track 0.14 / 0.33 m at 1.5 m/s with Delta_h = 8 m; sharp 1.67 / 4.45 m).
sweep:
  name: sweep_corners
  mission:
    waypoints: [[0.0, 0.0, 10.0], [60.0, 0.0, 10.0], [60.0, 60.0, 10.0], [120.0, 60.0, 10.0],
                [120.0, 120.0, 10.0], [180.0, 120.0, 10.0], [180.0, 180.0, 10.0]]
    max_sim_time: 400.0
  base:
    run.surge_speed: 1.5          # m/s
  # The cartesian product of these lists: 5 x 2 = 10 runs.
  grid:
    guidance.turn_radius: [0.0, 6.0, 8.0, 10.0, 12.0]       # m; 0 = sharp corners
    guidance.lookahead_horizontal: [6.0, 8.0]                # m
  axes: [guidance.turn_radius, guidance.lookahead_horizontal]
