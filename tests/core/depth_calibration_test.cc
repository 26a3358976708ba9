// The video-wide depth correction from triangulated tracks (core/depth_calibration.h).
#include "movedepth/core/depth_calibration.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace movedepth {
namespace {

// A depth-dependent bias: the prediction compresses the far depth (true 60 m -> about 42 m) and
// carries 5 % log-normal noise; the references are the true depths.
std::vector<DepthCalibrationSample> CompressedFarDepth(int n, uint32_t seed,
                                                       std::vector<double>* truth) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> log_depth(std::log(4.0), std::log(70.0));
  std::normal_distribution<double> noise(0.0, 0.05);
  std::vector<DepthCalibrationSample> s;
  for (int i = 0; i < n; ++i) {
    const double z = std::exp(log_depth(rng));
    const double pred = 10.0 * std::pow(z / 10.0, 0.8) * std::exp(noise(rng));
    s.push_back({static_cast<float>(pred), static_cast<float>(z), 1.0f});
    if (truth) truth->push_back(z);
  }
  return s;
}

double MeanAbsLogError(const std::vector<DepthCalibrationSample>& s,
                       const std::vector<double>& truth, const DepthCalibration& cal) {
  double e = 0;
  for (size_t i = 0; i < s.size(); ++i)
    e += std::abs(std::log(cal.Apply(s[i].predicted_m) / truth[i]));
  return e / s.size();
}

TEST(DepthCalibration, CorrectsADepthDependentBiasOnFreshPoints) {
  DepthCalibrationOptions o;
  o.keep_scale = false;
  const DepthCalibration cal = FitDepthCalibration(CompressedFarDepth(4000, 1, nullptr), o);
  ASSERT_FALSE(cal.identity()) << cal.note;
  EXPECT_EQ(cal.points, 4000);
  EXPECT_EQ(static_cast<int>(cal.knot_depth_m.size()), o.max_bins);
  // Scored on points the fit never saw.
  std::vector<double> truth;
  const std::vector<DepthCalibrationSample> test = CompressedFarDepth(4000, 2, &truth);
  const double before = MeanAbsLogError(test, truth, DepthCalibration());
  const double after = MeanAbsLogError(test, truth, cal);
  EXPECT_GT(before, 0.12);
  EXPECT_LT(after, 0.6 * before) << before << " -> " << after;
  // The far end is stretched, the near end shrunk (the bias's inverse, pred 10 m is unbiased).
  EXPECT_GT(cal.knot_factor.back(), 1.2);
  EXPECT_LT(cal.knot_factor.front(), 0.95);
  EXPECT_NEAR(cal.Apply(10.0), 10.0, 0.4);
  EXPECT_DOUBLE_EQ(cal.Apply(0.0), 0.0);
  EXPECT_TRUE(std::isnan(cal.Apply(std::nan(""))));
}

TEST(DepthCalibration, KeepScaleChangesTheShapeOnly) {
  // The references are the predictions' true depths x 1.3: a scale error and a shape error.
  std::vector<DepthCalibrationSample> s = CompressedFarDepth(3000, 3, nullptr);
  for (DepthCalibrationSample& p : s) p.reference_m *= 1.3f;
  DepthCalibrationOptions o;
  const DepthCalibration cal = FitDepthCalibration(s, o);
  ASSERT_FALSE(cal.identity());
  EXPECT_GT(cal.median_factor, 1.2);  // reported, not applied
  std::vector<double> f;
  for (const DepthCalibrationSample& p : s) f.push_back(cal.Apply(p.predicted_m) / p.predicted_m);
  std::nth_element(f.begin(), f.begin() + f.size() / 2, f.end());
  EXPECT_NEAR(f[f.size() / 2], 1.0, 0.03);
  o.keep_scale = false;
  const DepthCalibration scaled = FitDepthCalibration(s, o);
  EXPECT_NEAR(scaled.Apply(10.0) / 10.0, 1.3, 0.06);
}

TEST(DepthCalibration, KeepsTheDepthOrderAndBoundsTheFactor) {
  // Adversarial references: over 10-14 m, the farther the prediction, the much nearer the
  // reference (12 (12 / pred)^8), so the bins' own factors would reverse the order.
  std::vector<DepthCalibrationSample> s;
  for (int i = 0; i < 4000; ++i) {
    const float pred = 10.0f + 0.001f * i;
    s.push_back({pred, 12.0f * std::pow(12.0f / pred, 8.0f), 1.0f});
  }
  DepthCalibrationOptions o;
  o.keep_scale = false;
  const DepthCalibration cal = FitDepthCalibration(s, o);
  ASSERT_FALSE(cal.identity());
  double last = 0;
  for (double d = 5.0; d < 30.0; d *= 1.002) {
    const double c = cal.Apply(d);
    EXPECT_GT(c, last) << d;
    last = c;
    EXPECT_LE(std::abs(std::log(c / d)), o.max_correction + 1e-9) << d;
  }
}

TEST(DepthCalibration, TooFewOrUnusablePointsGiveTheIdentity) {
  std::vector<DepthCalibrationSample> s = CompressedFarDepth(499, 4, nullptr);
  s.push_back({0.0f, 10.0f, 1.0f});
  s.push_back({10.0f, -1.0f, 1.0f});
  s.push_back({10.0f, 10.0f, 0.0f});
  s.push_back({std::nanf(""), 10.0f, 1.0f});
  const DepthCalibration cal = FitDepthCalibration(s, DepthCalibrationOptions());
  EXPECT_TRUE(cal.identity());
  EXPECT_EQ(cal.points, 499);
  EXPECT_NE(cal.note.find("min_points"), std::string::npos) << cal.note;
  cv::Mat d(2, 2, CV_32F, cv::Scalar(7.0f));
  cal.ApplyInPlace(d);
  EXPECT_EQ(d.at<float>(1, 1), 7.0f);
}

TEST(DepthCalibration, SamplesTakeTheNearestPixelWithDepth) {
  cv::Mat d(3, 4, CV_32F, cv::Scalar(0.0f));
  d.at<float>(1, 2) = 12.0f;
  d.at<float>(2, 3) = 20.0f;
  const std::vector<SparseDepthPoint> pts = {
      {2.4f, 0.6f, 10.0f, 2.0f},   // -> (2, 1)
      {3.4f, 2.2f, 25.0f, 1.0f},   // -> (3, 2)
      {0.0f, 0.0f, 5.0f, 1.0f},    // no depth there
      {3.6f, 1.0f, 5.0f, 1.0f},    // rounds to column 4: outside
      {-0.6f, 1.0f, 5.0f, 1.0f}};  // outside
  std::vector<DepthCalibrationSample> s;
  AppendDepthCalibrationSamples(d, pts, &s);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].predicted_m, 12.0f);
  EXPECT_EQ(s[0].reference_m, 10.0f);
  EXPECT_EQ(s[0].weight, 2.0f);
  EXPECT_EQ(s[1].predicted_m, 20.0f);
}

TEST(DepthCalibration, OptionsNameTheKey) {
  DepthCalibrationOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.max_correction = 0;
  const Status s = o.Validate("f.yaml: depth_calibration");
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("f.yaml: depth_calibration.max_correction"), std::string::npos)
      << s.message();
}

}  // namespace
}  // namespace movedepth
