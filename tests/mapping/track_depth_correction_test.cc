// The per-frame power-law correction of network depth by triangulated tracks.
#include "movedepth/mapping/track_depth_correction.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace movedepth {
namespace {

// A true depth image: a ground-like ramp from 4 m (bottom) to 60 m (top), 320 x 100.
cv::Mat TrueDepth() {
  cv::Mat d(100, 320, CV_32F);
  for (int r = 0; r < d.rows; ++r) {
    for (int c = 0; c < d.cols; ++c) d.at<float>(r, c) = static_cast<float>(60.0 * std::pow(4.0 / 60.0, r / 99.0) + 0.01 * c);
  }
  return d;
}

// Points on the true depth at random pixels, with multiplicative log-normal noise and a fraction
// of gross outliers.
std::vector<SparseDepthPoint> Points(const cv::Mat& truth, int n, double noise, double outliers, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(2.0f, truth.cols - 3.0f), v(2.0f, truth.rows - 3.0f), unit(0, 1);
  std::normal_distribution<double> g(0, noise);
  std::vector<SparseDepthPoint> p;
  for (int i = 0; i < n; ++i) {
    SparseDepthPoint q;
    q.u = std::round(u(rng));
    q.v = std::round(v(rng));
    q.depth_m = static_cast<float>(truth.at<float>(static_cast<int>(q.v), static_cast<int>(q.u)) * std::exp(g(rng)));
    if (unit(rng) < outliers) q.depth_m *= 3.0f;
    q.weight = 1.0f + unit(rng);
    p.push_back(q);
  }
  return p;
}

double MeanAbsLogError(const cv::Mat& d, const cv::Mat& truth) {
  double s = 0;
  for (int r = 0; r < d.rows; ++r)
    for (int c = 0; c < d.cols; ++c) s += std::abs(std::log(d.at<float>(r, c) / truth.at<float>(r, c)));
  return s / (d.rows * d.cols);
}

TEST(TrackDepthCorrection, RecoversAPowerLawDistortionFromNoisyPoints) {
  const cv::Mat truth = TrueDepth();
  // The network's depth: 0.9 x truth^0.92 (short, and shorter with distance, as on KITTI).
  cv::Mat net = truth.clone();
  net.forEach<float>([](float& z, const int*) { z = static_cast<float>(0.9 * std::pow(z, 0.92)); });
  TrackDepthCorrectionOptions o;
  o.max_log_scale = 1.0;  // the factor at the pivot (~15 m) is 1.42 here, beyond the default clamp
  const TrackDepthFit fit = FitTrackDepthCorrection(net, Points(truth, 120, 0.03, 0.03, 7), o);
  ASSERT_TRUE(fit.applied) << fit.note;
  EXPECT_EQ(fit.points, 120);
  EXPECT_NEAR(fit.exponent, 1.0 / 0.92, 0.02);
  EXPECT_LT(fit.cv_residual_after, 0.5 * fit.cv_residual_before);
  EXPECT_LT(fit.residual_after, fit.residual_before);
  const cv::Mat fixed = ApplyTrackDepthCorrection(net, fit);
  EXPECT_GT(MeanAbsLogError(net, truth), 0.1);
  EXPECT_LT(MeanAbsLogError(fixed, truth), 0.01);
  // A scale alone cannot undo the exponent.
  o.fit_exponent = false;
  const TrackDepthFit scale_only = FitTrackDepthCorrection(net, Points(truth, 120, 0.03, 0.03, 7), o);
  ASSERT_TRUE(scale_only.applied);
  EXPECT_DOUBLE_EQ(scale_only.exponent, 1.0);
  EXPECT_GT(MeanAbsLogError(ApplyTrackDepthCorrection(net, scale_only), truth), 0.02);
}

TEST(TrackDepthCorrection, LeavesCorrectDepthAloneAndRefusesTooFewPoints) {
  const cv::Mat truth = TrueDepth();
  // Right depth, noisy points: the cross-validation finds nothing to gain, or a negligible change.
  const TrackDepthFit fit = FitTrackDepthCorrection(truth, Points(truth, 200, 0.05, 0.0, 3), {});
  if (fit.applied) {
    EXPECT_NEAR(fit.exponent, 1.0, 0.03);
    EXPECT_NEAR(fit.log_scale, 0.0, 0.02);
  }
  EXPECT_LT(MeanAbsLogError(ApplyTrackDepthCorrection(truth, fit), truth), 0.01);
  // Too few points.
  const TrackDepthFit few = FitTrackDepthCorrection(truth, Points(truth, 10, 0.0, 0.0, 1), {});
  EXPECT_FALSE(few.applied);
  EXPECT_NE(few.note.find("fewer than 30"), std::string::npos);
  // Points without depth under them (outside the image or on pixels with none) do not count.
  cv::Mat holes = truth.clone();
  holes.setTo(0);
  EXPECT_EQ(FitTrackDepthCorrection(holes, Points(truth, 100, 0.0, 0.0, 1), {}).points, 0);
  // The clamps: a distortion beyond them is only partly undone, never overshot.
  cv::Mat bent = truth.clone();
  bent.forEach<float>([](float& z, const int*) { z = static_cast<float>(std::pow(z, 0.5)); });
  TrackDepthCorrectionOptions o;
  const TrackDepthFit clamped = FitTrackDepthCorrection(bent, Points(truth, 100, 0.0, 0.0, 2), o);
  ASSERT_TRUE(clamped.applied);
  EXPECT_LE(std::abs(clamped.exponent - 1.0), o.max_exponent_delta + 1e-12);
  EXPECT_LE(std::abs(clamped.log_scale), o.max_log_scale + 1e-12);
  EXPECT_LT(MeanAbsLogError(ApplyTrackDepthCorrection(bent, clamped), truth), MeanAbsLogError(bent, truth));
  o.min_points = 2;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace movedepth
