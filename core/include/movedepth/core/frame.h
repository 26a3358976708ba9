// One video frame as it enters the system.
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>

namespace movedepth {

struct Frame {
  int index = 0;             // 0-based position in its source
  double timestamp_s = 0.0;  // seconds; Unix time where the source records it, else from 0
  cv::Mat image;             // 8-bit, 3-channel BGR (OpenCV order); shares pixel memory by refcount
  std::optional<double> speed_mps;  // forward speed where the source knows it (KITTI OXTS `vf`)
  std::string source_path;          // file the pixels came from (the video file for videos)
};

}  // namespace movedepth
