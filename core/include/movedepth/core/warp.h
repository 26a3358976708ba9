// Inverse warping of an image into another view with known depth and pose (CPU, OpenCV).
#pragma once

#include <opencv2/core.hpp>

#include "movedepth/core/camera.h"
#include "movedepth/core/pose.h"

namespace movedepth {

// For every pixel p of the target view with depth z = target_depth(p) > 0 (camera z, any unit
// consistent with the pose translation), projects X = z K^-1 p through source_from_target and
// samples `source` there bilinearly. Returns the warped image (type of `source`); *valid (CV_8U,
// 255/0) marks pixels with depth whose projection falls inside the source image.
// Both views share the intrinsics `k`.
cv::Mat WarpToTarget(const cv::Mat& source, const cv::Mat& target_depth, const Intrinsics& k,
                     const Pose3& source_from_target, cv::Mat* valid);

}  // namespace movedepth
