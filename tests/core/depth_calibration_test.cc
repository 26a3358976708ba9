// The video-wide depth correction from triangulated tracks (core/depth_calibration.h).
#include "movedepth/core/depth_calibration.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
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

TEST(DepthCalibration, LocalOptionsNameTheKey) {
  DepthCalibrationOptions o;
  EXPECT_TRUE(o.Validate("f").ok());  // the defaults: the local correction alone
  EXPECT_TRUE(o.enabled && !o.curve && o.local_lambda > 0);
  o.local_lambda = -1;
  EXPECT_NE(o.Validate("f").message().find("f.local_lambda"), std::string::npos);
  o.local_lambda = 100;
  o.local_sigma_color = 0;
  EXPECT_NE(o.Validate("f").message().find("f.local_sigma_color"), std::string::npos);
  o.local_sigma_color = 10;
  o.curve = false;
  EXPECT_TRUE(o.Validate("f").ok());
  o.local_lambda = 0;
  o.enabled = false;
  EXPECT_TRUE(o.Validate("f").ok());  // off: nothing to check
  o.enabled = true;
  EXPECT_NE(o.Validate("f").message().find("f.curve"), std::string::npos);
}

// A thin dark pole in front of a bright wall, both at the wall's 20 m in the prediction (the
// network missed the pole); points on the pole say 8 m. The local correction brings the pole
// near 8 m along its length, and the wall beside it, across the colour edge, barely moves.
TEST(DepthCalibration, LocalCorrectionFollowsTheColoursOfItsPoints) {
  const int w = 160, h = 120, x0 = 78, x1 = 84;  // the pole: columns [78, 84)
  cv::Mat image(h, w, CV_8UC3, cv::Scalar(200, 200, 200));
  image.colRange(x0, x1).setTo(cv::Scalar(30, 30, 30));
  cv::Mat depth(h, w, CV_32F, cv::Scalar(20.0f));
  depth.at<float>(0, 0) = 0.0f;  // no depth: left alone
  std::vector<SparseDepthPoint> points;
  for (int v : {20, 50, 80, 100}) points.push_back({81.0f, static_cast<float>(v), 8.0f, 1.0f});
  DepthCalibrationOptions o;
  o.local_lambda = 400;
  o.local_sigma_color = 10;
  o.max_correction = 1.5;
  cv::Mat d = depth.clone();
  const LocalCorrectionStats st = ApplyLocalCorrection(image, points, 1.0, o, &d);
  EXPECT_EQ(st.points, 4);
  EXPECT_GT(st.changed_share, 0.01);
  EXPECT_EQ(d.at<float>(0, 0), 0.0f);
  for (int v : {20, 35, 65, 100}) {  // on the pole, at and between the points
    EXPECT_NEAR(d.at<float>(v, 80), 8.0f, 8.0f * 0.15f) << v;
  }
  for (int v : {20, 50, 100}) {  // the wall, a few pixels beside the pole
    EXPECT_NEAR(d.at<float>(v, x0 - 4), 20.0f, 20.0f * 0.02f) << v;
    EXPECT_NEAR(d.at<float>(v, x1 + 3), 20.0f, 20.0f * 0.02f) << v;
  }
  // Without the edge (one colour) the same points pull the wall beside them too.
  cv::Mat flat(h, w, CV_8UC3, cv::Scalar(200, 200, 200)), df = depth.clone();
  ApplyLocalCorrection(flat, points, 1.0, o, &df);
  EXPECT_LT(df.at<float>(50, x0 - 4), 20.0f * 0.8f);
  // The pull fades with the distance from the points: 300 pixels away nothing moves.
  cv::Mat wide_flat(h, 400, CV_8UC3, cv::Scalar(200, 200, 200)),
      dwf(h, 400, CV_32F, cv::Scalar(20.0f));
  ApplyLocalCorrection(wide_flat, points, 1.0, o, &dwf);
  EXPECT_LT(dwf.at<float>(50, 60), dwf.at<float>(50, 160));
  EXPECT_NEAR(dwf.at<float>(50, 381), 20.0f, 20.0f * 0.005f);
  // The scale divisor: points that agree with the depth up to the video's scale change nothing.
  std::vector<SparseDepthPoint> agree = points;
  for (SparseDepthPoint& q : agree) q.depth_m = 20.0f * 1.1f;
  cv::Mat da = depth.clone();
  ApplyLocalCorrection(image, agree, 1.1, o, &da);
  EXPECT_LT(cv::norm(da, depth, cv::NORM_INF), 20.0 * 1e-4);
  // Each ratio is bounded by max_correction.
  std::vector<SparseDepthPoint> wild = points;
  for (SparseDepthPoint& q : wild) q.depth_m = 0.02f;
  o.max_correction = 0.5;
  cv::Mat dw = depth.clone();
  ApplyLocalCorrection(image, wild, 1.0, o, &dw);
  double lo = 0;
  cv::minMaxLoc(dw, &lo, nullptr, nullptr, nullptr, dw > 0);
  EXPECT_GE(lo, 20.0 * std::exp(-0.5) * 0.999);
  // No points, or the correction off: nothing changes.
  cv::Mat dn = depth.clone();
  EXPECT_EQ(ApplyLocalCorrection(image, {}, 1.0, o, &dn).points, 0);
  EXPECT_EQ(cv::norm(dn, depth, cv::NORM_INF), 0.0);
  o.local_lambda = 0;
  EXPECT_EQ(ApplyLocalCorrection(image, points, 1.0, o, &dn).points, 0);
  EXPECT_EQ(cv::norm(dn, depth, cv::NORM_INF), 0.0);
}

// An isolated point on a flat image gets confidence 1 - 1/e at its own pixel, whatever lambda is
// (the reference peak is measured without a border cutting the spread).
TEST(DepthCalibration, AnIsolatedPointGetsTheDocumentedConfidence) {
  for (double lambda : {300.0, 3000.0}) {
    const int size = 8 * static_cast<int>(std::sqrt(lambda)) + 1, c = size / 2;
    cv::Mat flat(size, size, CV_8UC3, cv::Scalar(120, 120, 120));
    cv::Mat d(size, size, CV_32F, cv::Scalar(10.0f));
    DepthCalibrationOptions o;
    o.local_lambda = lambda;
    const std::vector<SparseDepthPoint> one = {
        {static_cast<float>(c), static_cast<float>(c), 8.0f, 2.5f}};
    ApplyLocalCorrection(flat, one, 1.0, o, &d);
    const double expected = std::log(8.0 / 10.0) * (1.0 - std::exp(-1.0));
    EXPECT_NEAR(std::log(d.at<float>(c, c) / 10.0), expected, 0.03 * std::abs(expected)) << lambda;
  }
  // Non-finite points are skipped.
  cv::Mat flat(40, 40, CV_8UC3, cv::Scalar(120, 120, 120)), d(40, 40, CV_32F, cv::Scalar(10.0f));
  DepthCalibrationOptions o;
  const float nan = std::numeric_limits<float>::quiet_NaN(),
              inf = std::numeric_limits<float>::infinity();
  const std::vector<SparseDepthPoint> junk = {
      {nan, 5, 8, 1}, {5, 5, nan, 1}, {5, 5, 8, inf}, {5, 5, 8, nan}};
  EXPECT_EQ(ApplyLocalCorrection(flat, junk, 1.0, o, &d).points, 0);
  EXPECT_EQ(cv::countNonZero(d != 10.0f), 0);
}

}  // namespace
}  // namespace movedepth
