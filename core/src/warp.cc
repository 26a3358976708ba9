#include "movedepth/core/warp.h"

#include <opencv2/imgproc.hpp>

namespace movedepth {

cv::Mat WarpToTarget(const cv::Mat& source, const cv::Mat& target_depth, const Intrinsics& k,
                     const Pose3& source_from_target, cv::Mat* valid) {
  CV_Assert(target_depth.type() == CV_32F);
  cv::Mat map_x(target_depth.size(), CV_32F), map_y(target_depth.size(), CV_32F);
  cv::Mat ok(target_depth.size(), CV_8U, cv::Scalar(0));
  const Eigen::Matrix3d r = source_from_target.linear();
  const Eigen::Vector3d t = source_from_target.translation();
  for (int v = 0; v < target_depth.rows; ++v) {
    for (int u = 0; u < target_depth.cols; ++u) {
      const float z = target_depth.at<float>(v, u);
      map_x.at<float>(v, u) = -1;
      map_y.at<float>(v, u) = -1;
      if (!(z > 0)) continue;
      const Eigen::Vector3d x = r * k.Unproject(u, v, z) + t;
      if (!(x.z() > 1e-6)) continue;
      const Eigen::Vector2d uv = k.Project(x);
      if (uv.x() < 0 || uv.y() < 0 || uv.x() > source.cols - 1 || uv.y() > source.rows - 1) continue;
      map_x.at<float>(v, u) = static_cast<float>(uv.x());
      map_y.at<float>(v, u) = static_cast<float>(uv.y());
      ok.at<uchar>(v, u) = 255;
    }
  }
  cv::Mat warped;
  cv::remap(source, warped, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  if (valid) *valid = ok;
  return warped;
}

}  // namespace movedepth
