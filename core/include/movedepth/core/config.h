// The intrinsics YAML of image folders and videos. (The reconstruct settings are in
// apps/reconstruct_config.h, the training settings in core/training.h, profiles in model_profile.h.)
#pragma once

#include <optional>
#include <string>

#include "movedepth/core/camera.h"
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

}  // namespace movedepth
