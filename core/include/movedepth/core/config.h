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

struct ReconstructConfig {
  InputConfig input;
  int threads = 2;  // CPU threads for the compute stages
  GtDepthConvention gt_depth = GtDepthConvention::kLidarForward;  // KITTI velodyne GT, evaluation
};

Result<ReconstructConfig> LoadReconstructConfig(const std::string& path);
// Emits every field (the effective configuration), parseable by LoadReconstructConfig.
std::string ReconstructConfigToYaml(const ReconstructConfig& config);

}  // namespace movedepth
