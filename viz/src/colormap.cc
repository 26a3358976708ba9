#include "movedepth/viz/colormap.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace movedepth {

cv::Mat ColorizeScalar(const cv::Mat& values, double lo, double hi) {
  CV_Assert(values.type() == CV_32F);
  cv::Mat u8(values.size(), CV_8U);
  const double span = hi > lo ? hi - lo : 1.0;
  for (int r = 0; r < values.rows; ++r) {
    const float* in = values.ptr<float>(r);
    uchar* out = u8.ptr<uchar>(r);
    for (int c = 0; c < values.cols; ++c) {
      const double t = std::isfinite(in[c]) ? std::clamp((in[c] - lo) / span, 0.0, 1.0) : 0.0;
      out[c] = static_cast<uchar>(std::lround(t * 255.0));
    }
  }
  cv::Mat colour;
  cv::applyColorMap(u8, colour, cv::COLORMAP_MAGMA);
  return colour;
}

cv::Mat ColorizeDepth(const cv::Mat& depth, double lo_pct, double hi_pct) {
  CV_Assert(depth.type() == CV_32F);
  cv::Mat inv(depth.size(), CV_32F, cv::Scalar(0));
  std::vector<float> valid;
  for (int r = 0; r < depth.rows; ++r) {
    for (int c = 0; c < depth.cols; ++c) {
      const float d = depth.at<float>(r, c);
      if (std::isfinite(d) && d > 0) {
        inv.at<float>(r, c) = 1.0f / d;
        valid.push_back(1.0f / d);
      } else {
        inv.at<float>(r, c) = std::nanf("");
      }
    }
  }
  if (valid.empty()) return cv::Mat(depth.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  auto pct = [&](double p) {
    const size_t k = std::min(valid.size() - 1, static_cast<size_t>(p / 100.0 * (valid.size() - 1)));
    std::nth_element(valid.begin(), valid.begin() + k, valid.end());
    return static_cast<double>(valid[k]);
  };
  const double lo = pct(lo_pct), hi = pct(hi_pct);
  cv::Mat colour = ColorizeScalar(inv, lo, hi);
  for (int r = 0; r < depth.rows; ++r) {
    for (int c = 0; c < depth.cols; ++c) {
      if (!std::isfinite(inv.at<float>(r, c))) colour.at<cv::Vec3b>(r, c) = {0, 0, 0};
    }
  }
  return colour;
}

}  // namespace movedepth
