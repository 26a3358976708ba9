#include "movedepth/viz/video.h"

#include <unistd.h>

#include <cstdio>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace movedepth {

struct Mp4Writer::Impl {
  cv::VideoWriter writer;
};

Mp4Writer::~Mp4Writer() {
  if (impl_ && !closed_) {
    impl_->writer.release();
    std::remove(tmp_.c_str());
  }
}

Result<std::unique_ptr<Mp4Writer>> Mp4Writer::Open(const std::string& path, double fps, cv::Size size) {
  if (size.width % 2 || size.height % 2 || size.width <= 0) {
    return InvalidArgument(path + ": video size must be even (" + std::to_string(size.width) + "x" + std::to_string(size.height) + ")");
  }
  std::unique_ptr<Mp4Writer> w(new Mp4Writer());
  w->impl_ = std::make_unique<Impl>();
  w->path_ = path;
  w->tmp_ = path + ".tmp." + std::to_string(::getpid()) + ".mp4";
  w->size_ = size;
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_ERROR);
  for (const char* codec : {"avc1", "mp4v"}) {
    if (w->impl_->writer.open(w->tmp_, cv::CAP_FFMPEG, cv::VideoWriter::fourcc(codec[0], codec[1], codec[2], codec[3]),
                              fps, size, true)) {
      w->codec_ = codec;
      return w;
    }
  }
  return IoError(path + ": cannot open an MP4 encoder (avc1 or mp4v)");
}

Status Mp4Writer::Write(const cv::Mat& bgr) {
  if (bgr.size() != size_ || bgr.type() != CV_8UC3) return InvalidArgument(path_ + ": frame size/type differs from the video's");
  impl_->writer.write(bgr);
  return Status::Ok();
}

Status Mp4Writer::Close() {
  impl_->writer.release();
  closed_ = true;
  if (std::rename(tmp_.c_str(), path_.c_str()) != 0) return IoError(path_ + ": cannot rename video into place");
  return Status::Ok();
}

cv::Mat SideBySide(const std::vector<cv::Mat>& images, int height) {
  height -= height % 2;
  std::vector<cv::Mat> parts;
  for (const cv::Mat& im : images) {
    int w = static_cast<int>(std::lround(static_cast<double>(im.cols) * height / im.rows));
    w -= w % 2;
    cv::Mat r;
    cv::resize(im, r, cv::Size(w, height), 0, 0, cv::INTER_AREA);
    parts.push_back(r);
  }
  cv::Mat out;
  cv::hconcat(parts, out);
  return out;
}

}  // namespace movedepth
