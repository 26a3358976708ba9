# movedepth synth: the default training/evaluation world. Every key is optional.
camera:
  width: 640
  height: 192
  fx_norm: 0.58        # fx = 0.58 * width, like KITTI's normalised intrinsics
  fy_norm: 1.92        # fy = 1.92 * height
  fps: 10
  height_m: 1.65       # camera above the road
  lane_offset_m: 1.75  # right lane
# Phases: ramp to speed_mps over ramp_s, then hold for hold_s; the profile repeats.
speed_profile:
  - {speed_mps: 12.0, ramp_s: 0.0, hold_s: 6.0}   # cruising
  - {speed_mps: 0.0, ramp_s: 3.0, hold_s: 3.0}    # braking to a full stop of 3 s
  - {speed_mps: 0.6, ramp_s: 1.0, hold_s: 3.0}    # creeping
  - {speed_mps: 9.0, ramp_s: 3.0, hold_s: 8.0}
lane_changes:
  - {at_m: 60, length_m: 30, to_offset_m: -1.75}
  - {at_m: 140, length_m: 30, to_offset_m: 1.75}
world:
  lane_width_m: 3.5
  parking_width_m: 2.2
  sidewalk_width_m: 3.0
  moving_cars: 6                  # oncoming on the left, with the flow on the right, planned
  traffic_min_gap_m: 2.0          # around the ego car: where two cars share a lane, bodies stay
  traffic_headway_s: 1.0          # min_gap + headway x closing speed apart at every frame
  parked_car_density: 0.5
  tree_spacing_m: 14
  plain_wall_fraction: 0.12       # textureless facades
  repetitive_wall_fraction: 0.12  # periodic facades
  min_curve_radius_m: 35
  curve_min_deg: 20               # each curve turns by a uniform angle in [min, max]
  curve_max_deg: 75
  junction_probability: 0.5
