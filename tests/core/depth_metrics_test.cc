// Eigen-protocol depth metrics (core/depth_metrics.h).
#include "movedepth/core/depth_metrics.h"

#include <gtest/gtest.h>

namespace movedepth {
namespace {

TEST(DepthMetrics, KnownValuesAndMedianScaling) {
  cv::Mat gt(2, 2, CV_32F, cv::Scalar(10.0f)), pred(2, 2, CV_32F, cv::Scalar(5.0f));
  gt.at<float>(0, 0) = 20;
  const cv::Mat mask = EvalMask(gt, 1e-3, 80, false);
  double ratio = 0;
  const DepthMetrics unscaled = ImageDepthMetrics(gt, pred, mask, false, 1e-3, 80);
  EXPECT_NEAR(unscaled.abs_rel, (0.75 + 3 * 0.5) / 4, 1e-12);
  EXPECT_NEAR(unscaled.a1, 0.0, 1e-12);
  const DepthMetrics scaled = ImageDepthMetrics(gt, pred, mask, true, 1e-3, 80, &ratio);
  EXPECT_DOUBLE_EQ(ratio, 2.0);  // median(gt) 10 / median(pred) 5
  EXPECT_NEAR(scaled.abs_rel, 0.5 / 4, 1e-12);
  EXPECT_NEAR(scaled.a1, 0.75, 1e-12);
  // Garg crop at 375 x 1242: rows 153..370, cols 44..1196.
  cv::Mat big(375, 1242, CV_32F, cv::Scalar(5.0f));
  const cv::Mat crop = EvalMask(big, 1e-3, 80, true);
  EXPECT_EQ(cv::countNonZero(crop), (370 - 153 + 1) * (1196 - 44 + 1));
}

}  // namespace
}  // namespace movedepth
