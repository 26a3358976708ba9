// MP4 writing (OpenCV VideoWriter, H.264 'avc1' so browsers play it; 'mp4v' when the encoder is
// missing). The file is written under a temporary name and renamed on Close(), so an interrupted
// run leaves no video that looks complete.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "movedepth/core/status.h"

namespace movedepth {

class Mp4Writer {
 public:
  ~Mp4Writer();
  // Frames must all be CV_8UC3 of `size` (even width and height).
  static Result<std::unique_ptr<Mp4Writer>> Open(const std::string& path, double fps, cv::Size size);
  Status Write(const cv::Mat& bgr);
  Status Close();  // renames into place
  const std::string& codec() const { return codec_; }

 private:
  Mp4Writer() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_, tmp_, codec_;
  cv::Size size_;
  bool closed_ = false;
};

// Stacks images left to right after resizing each to `height` (rounded to even sizes).
cv::Mat SideBySide(const std::vector<cv::Mat>& images, int height);

}  // namespace movedepth
