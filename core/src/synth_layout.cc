#include "movedepth/core/synth_layout.h"

#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "movedepth/core/file_util.h"

namespace movedepth::synth_layout {

std::string FrameName(int index, const char* ext) {
  char b[48];
  std::snprintf(b, sizeof(b), "%010d.%s", index, ext);
  return b;
}

Result<cv::Mat> ReadMovingMask(const std::string& drive, int index) {
  const std::string path = MovingMaskPath(drive, index);
  if (!FileExists(path)) return cv::Mat();
  MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat bgr, ReadColorImage(path));
  cv::Mat channel;
  cv::extractChannel(bgr, channel, 0);
  return cv::Mat(channel > 127);
}

}  // namespace movedepth::synth_layout
