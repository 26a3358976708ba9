#include <gtest/gtest.h>

#include "movedepth/viz/colormap.h"

namespace movedepth {
namespace {

int Brightness(const cv::Vec3b& c) { return c[0] + c[1] + c[2]; }

TEST(Colormap, NearIsBrighterAndInvalidIsBlack) {
  cv::Mat depth(4, 40, CV_32F);
  for (int c = 0; c < 40; ++c) depth.col(c).setTo(1.0f + c);  // 1..40 m left to right
  depth.at<float>(0, 0) = 0.0f;
  depth.at<float>(1, 0) = std::nanf("");
  const cv::Mat colour = ColorizeDepth(depth);
  ASSERT_EQ(colour.type(), CV_8UC3);
  EXPECT_EQ(colour.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(colour.at<cv::Vec3b>(1, 0), cv::Vec3b(0, 0, 0));
  EXPECT_GT(Brightness(colour.at<cv::Vec3b>(2, 1)), Brightness(colour.at<cv::Vec3b>(2, 20)));
  EXPECT_GT(Brightness(colour.at<cv::Vec3b>(2, 20)), Brightness(colour.at<cv::Vec3b>(2, 39)));
  const cv::Mat empty = ColorizeDepth(cv::Mat(3, 3, CV_32F, cv::Scalar(0)));
  EXPECT_EQ(cv::countNonZero(empty.reshape(1)), 0);
}

TEST(Colormap, ScalarClampsToRange) {
  cv::Mat v = (cv::Mat_<float>(1, 3) << -1.0f, 0.5f, 2.0f);
  const cv::Mat c = ColorizeScalar(v, 0.0, 1.0);
  const cv::Mat lo = ColorizeScalar(cv::Mat(1, 1, CV_32F, cv::Scalar(0)), 0.0, 1.0);
  const cv::Mat hi = ColorizeScalar(cv::Mat(1, 1, CV_32F, cv::Scalar(1)), 0.0, 1.0);
  EXPECT_EQ(c.at<cv::Vec3b>(0, 0), lo.at<cv::Vec3b>(0, 0));
  EXPECT_EQ(c.at<cv::Vec3b>(0, 2), hi.at<cv::Vec3b>(0, 0));
}

}  // namespace
}  // namespace movedepth
