// YAML configuration files parsed into plain structs.
//
// Precedence: defaults in these structs < a YAML file < command-line overrides. Loading rejects
// unknown keys, wrong types and out-of-range values with a message naming the file and the dotted
// key path, e.g. "configs/x.yaml: key 'input.camera' = 5 is out of range [0, 3]".
#pragma once

#include <optional>
#include <string>

#include "movedepth/core/camera.h"
#include "movedepth/core/kitti.h"
#include "movedepth/core/status.h"

namespace movedepth {

// Intrinsics YAML for image folders and videos: fx, fy, cx, cy (pixels, of the frames as stored),
// width, height (pixels), and optionally fps (frames/s, used for timestamps when the source has
// none; default 10).
struct IntrinsicsFile {
  Intrinsics intrinsics;
  double fps = 10.0;
};
Result<IntrinsicsFile> LoadIntrinsicsYaml(const std::string& path);
Status WriteIntrinsicsYaml(const std::string& path, const IntrinsicsFile& file);

enum class BadFramePolicy { kStop, kSkip };

struct InputConfig {
  std::string kind = "auto";  // auto | kitti_raw | kitti_odometry | image_folder | video
  int camera = 2;             // KITTI camera index: raw 2|3, odometry 0..3
  BadFramePolicy on_bad_frame = BadFramePolicy::kStop;  // a frame that cannot be decoded
  int first_frame = 0;        // first frame index to use
  int max_frames = 0;         // 0 = all
};

struct ScaleConfig {
  std::string source = "auto";  // auto (speed when the input has it, else camera height) | speed | camera_height
  double camera_height_m = 1.65;
  double static_speed_mps = 0.3;  // below this the camera counts as static
  int smoothing_window = 15;      // frames in the scale's running median
  double fallback_ratio = 30.0;   // metres per network unit before any estimate
  std::string speed_csv;          // user speed log "timestamp_s,speed_mps" (overrides the input's speed)
};

struct MappingConfig {
  bool pose_graph = true;
  bool skip_edges = true;   // pose-graph edges (t-2, t) from the pose network, besides (t-1, t)
  double voxel_m = 0.10;
  double min_depth_m = 1.0;
  double max_depth_m = 40.0;
  double max_uncertainty = 0.8;
  int pixel_stride = 2;
  // Statistical outlier removal of the fused map (PCL's rule: mean distance to the k nearest
  // neighbours above mean + std_mul standard deviations), run in square x-z tiles of tile_m
  // metres; peak memory scales with the points of one tile. neighbours = 0 turns it off.
  int outlier_neighbours = 16;
  double outlier_std = 2.0;
  double outlier_tile_m = 40.0;
};

struct RenderConfig {
  bool depth_video = true;
  bool flythrough = true;
  int video_height = 192;   // panel height of depth.mp4
  int flythrough_width = 640, flythrough_height = 360;
  double point_size = 2.0;
};

struct ReconstructConfig {
  InputConfig input;
  ScaleConfig scale;
  MappingConfig mapping;
  RenderConfig render;
  int threads = 2;  // CPU threads for the compute stages
  GtDepthConvention gt_depth = GtDepthConvention::kLidarForward;  // KITTI velodyne GT, evaluation
};

Result<ReconstructConfig> LoadReconstructConfig(const std::string& path);
// Emits every field (the effective configuration), parseable by LoadReconstructConfig.
std::string ReconstructConfigToYaml(const ReconstructConfig& config);

}  // namespace movedepth
