// Colour maps for depth and uncertainty images.
#pragma once

#include <opencv2/core.hpp>

namespace movedepth {

// Colours a depth map (CV_32F, metres or network units, <= 0 or non-finite = no data) with the
// magma map on inverse depth, so near is bright: 1/depth is normalised between the `lo_pct` and
// `hi_pct` percentiles of the valid pixels. Invalid pixels are black. Returns CV_8UC3 BGR.
cv::Mat ColorizeDepth(const cv::Mat& depth, double lo_pct = 2.0, double hi_pct = 98.0);

// Colours a map with values in [lo, hi] (clamped) with magma. Returns CV_8UC3 BGR.
cv::Mat ColorizeScalar(const cv::Mat& values, double lo, double hi);

}  // namespace movedepth
