// The procedural driving world: a seeded street scene rendered off-screen into a KITTI-raw-layout
// sequence with exact ground truth (dense depth, poses, speeds, moving-object masks).
//
// Scene frame: east-north-up (x east, y north, z up), metres, origin at the start of the road.
// Camera: KITTI-like left colour camera (x right, y down, z forward) `camera_height_m` above the
// road, looking along the driving direction. Output poses are world_from_cam with world = the
// camera at frame 0 (the project's convention), written both as poses.txt and as OXTS records
// (lat/lon by the inverse of the KITTI devkit's Mercator mapping) so that KittiRawSource reads
// them back unchanged.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "movedepth/core/camera.h"
#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

// One phase of the speed profile: ramp linearly from the previous speed to `speed_mps` over
// `ramp_s`, then hold for `hold_s`. A phase with speed 0 and hold_s > 0 is a full stop.
struct SpeedPhase {
  double speed_mps = 10.0;
  double ramp_s = 2.0;
  double hold_s = 5.0;
};

// A lane change by distance along the road: starting `at_m` metres from the start, move the
// camera's lateral offset to `to_offset_m` (metres right of the centreline) over `length_m`.
struct LaneChange {
  double at_m = 0.0;
  double length_m = 30.0;
  double to_offset_m = -1.75;
};

struct SynthConfig {
  // Rendering and camera.
  int width = 640;
  int height = 192;
  double fx_norm = 0.58;  // fx = fx_norm * width (KITTI's normalised intrinsics)
  double fy_norm = 1.92;  // fy = fy_norm * height
  double fps = 10.0;
  double camera_height_m = 1.65;
  double lane_offset_m = 1.75;  // start in the right lane
  // Motion; the profile repeats when the sequence is longer than it.
  std::vector<SpeedPhase> speed_profile = {{12.0, 0.0, 6.0}, {0.0, 3.0, 3.0}, {0.6, 1.0, 3.0},
                                           {10.0, 3.0, 10.0}};
  std::vector<LaneChange> lane_changes;
  // World.
  double lane_width_m = 3.5;      // two driving lanes
  double parking_width_m = 2.2;   // a parking strip on each side
  double sidewalk_width_m = 3.0;
  int moving_cars = 4;  // asked for; a car that finds no clear plan is left out (see SynthResult)
  // Traffic clearance: wherever two cars (the ego car included) share a lane, their bodies stay at
  // least traffic_min_gap_m + traffic_headway_s x closing speed apart, at every frame.
  double traffic_min_gap_m = 2.0;
  double traffic_headway_s = 1.0;
  double parked_car_density = 0.5;  // probability of a parked car per 7 m slot
  double tree_spacing_m = 14.0;
  double plain_wall_fraction = 0.12;       // textureless facades (a hard case)
  double repetitive_wall_fraction = 0.12;  // periodic facades (a hard case)
  double min_curve_radius_m = 35.0;
  double curve_min_deg = 20.0;  // each curve turns by a uniform angle in [min, max], either way
  double curve_max_deg = 75.0;
  double junction_probability = 0.5;       // per straight segment
};

// Loads a synth YAML (see configs/synth_*.yaml); errors name the file and key.
Result<SynthConfig> LoadSynthConfig(const std::string& path);
Status ValidateSynthConfig(const SynthConfig& config, const std::string& where);

struct SynthFrameInfo {
  int index = 0;
  double timestamp_s = 0.0;  // from 0
  double speed_mps = 0.0;    // true forward speed
  double distance_m = 0.0;   // travelled so far
  Pose3 world_from_cam = Pose3::Identity();
  int moving_pixels = 0;     // pixels showing an independently moving car
  // Frame t-1 warped into this frame with the GT depth and poses: mean |difference| in grey levels
  // (0..255, over BGR) on static and on moving-object pixels (-1 where there are none; frame 0
  // has none).
  double warp_error_static = -1.0;
  double warp_error_moving = -1.0;
};

struct SynthResult {
  std::string drive_dir;  // <out>/<drive>: pass this to `movedepth reconstruct --input`
  Intrinsics intrinsics;
  std::vector<SynthFrameInfo> frames;
  // Means over frames 1.. of the per-frame warp errors, weighted by pixel count.
  double warp_error_static = -1.0;
  double warp_error_moving = -1.0;
  double render_seconds = 0.0;
  double write_seconds = 0.0;
  // Moving cars in the scene: oncoming ones in the left lane, cars with the flow in the right lane,
  // each at a constant speed, planned around the ego car's scripted path and the cars placed before
  // it (the clearance above); at most config.moving_cars.
  int moving_cars_placed = 0;
};

// Generates `frames` frames with seed `seed` into `out_dir` (the KITTI "date" folder: calibration
// files there, the drive in out_dir/synth_sync). `progress(done, total)` is called per frame.
//
// Layout written (KITTI raw, plus the depth benchmark's folder for the dense depth):
//   calib_cam_to_cam.txt, calib_velo_to_cam.txt, calib_imu_to_velo.txt
//   synth_sync/image_02/{data/NNNNNNNNNN.png, timestamps.txt}
//   synth_sync/oxts/{data/NNNNNNNNNN.txt, timestamps.txt, dataformat.txt}
//   synth_sync/proj_depth/groundtruth/image_02/NNNNNNNNNN.png   dense depth, uint16 metres*256
//   synth_sync/moving_masks/image_02/NNNNNNNNNN.png             255 = moving object
//   synth_sync/poses.txt                                         world_from_cam, KITTI 3x4
//   synth_sync/synth.json                                        seed, config, per-frame truth
Result<SynthResult> GenerateSyntheticSequence(const SynthConfig& config, uint64_t seed, int frames,
                                              const std::string& out_dir,
                                              const std::function<void(int, int)>& progress = {});

}  // namespace movedepth
