// Metric scale: ground plane, speed, speed logs (mapping/scale.h).
#include "mapping/mapping_fixtures.h"

namespace movedepth {
namespace {

using namespace mapping_test;  // NOLINT
using testing::TempDir;

TEST(Scale, GroundPlaneAndSpeed) {
  const Intrinsics k{371.2, 368.6, 319.5, 95.5, 640, 192};
  // A flat road 1.65 units below the camera (y down): depth z = 1.65 fy / (v - cy).
  cv::Mat depth(192, 640, CV_32F, cv::Scalar(0));
  for (int v = 100; v < 192; ++v)
    for (int u = 0; u < 640; ++u) depth.at<float>(v, u) = static_cast<float>(1.65 * k.fy / (v - k.cy));
  auto g = FitGroundPlane(depth, k);
  ASSERT_TRUE(g.ok()) << g.status().message();
  EXPECT_NEAR(g->height, 1.65, 1e-3);
  EXPECT_NEAR(g->normal.y(), -1.0, 1e-3);
  EXPECT_FALSE(FitGroundPlane(cv::Mat(192, 640, CV_32F, cv::Scalar(0)), k).ok());
  EXPECT_NEAR(*ScaleFromSpeed(10.0, 0.1, 0.05, 0.3), 20.0, 1e-12);
  EXPECT_FALSE(ScaleFromSpeed(10.0, 0.1, 0.0, 0.3).has_value());
  ScaleSmoother sm(5);
  for (double v : {2.0, 2.1, 50.0, 1.9, 2.0}) sm.Add(v);
  EXPECT_DOUBLE_EQ(sm.Current(1.0), 2.0);  // the outlier does not move the median
}

// Camera-height scaling on a whole synthetic sequence: its dense GT depth divided by an unknown
// factor plays the network's depth; the smoothed scale must recover the factor within 2%.

TEST(Scale, CameraHeightRecoversTheScaleOfASyntheticSequence) {
  auto src = KittiRawSource::Open(SampleDrive(), 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  const Intrinsics k = (*src)->intrinsics();
  const double truth = 7.3;  // metres per "network unit"
  ScaleSmoother smoother(15);
  std::vector<double> per_frame;
  for (int i = 0; i < (*src)->NumFrames(); ++i) {
    auto d = SampleGtDepth(i);
    ASSERT_TRUE(d.ok()) << d.status().message();
    auto g = FitGroundPlane(*d / truth, k);
    if (!g.ok()) continue;
    per_frame.push_back(1.65 / g->height);
    smoother.Add(per_frame.back());
  }
  ASSERT_GE(per_frame.size(), 30u);
  const double est = smoother.Current(0);
  std::sort(per_frame.begin(), per_frame.end());
  std::printf("camera-height scale: %.4f (true %.1f, error %.2f%%), per frame %.3f..%.3f over %zu frames\n", est,
              truth, 100 * (est / truth - 1), per_frame.front(), per_frame.back(), per_frame.size());
  EXPECT_NEAR(est / truth, 1.0, 0.02);
}


TEST(Scale, SpeedLogInterpolatesAndRejectsBadLines) {
  TempDir dir;
  testing::WriteText(dir / "s.csv", "timestamp_s,speed_mps\n# a comment\n10.0,2.0\n10.5, 4.0\n11.0\t4.0\n");
  auto log = SpeedLog::Load(dir / "s.csv");
  ASSERT_TRUE(log.ok()) << log.status().message();
  EXPECT_EQ(log->size(), 3u);
  EXPECT_DOUBLE_EQ(*log->At(10.0), 2.0);
  EXPECT_DOUBLE_EQ(*log->At(10.25), 3.0);
  EXPECT_DOUBLE_EQ(*log->At(11.0), 4.0);
  EXPECT_FALSE(log->At(9.99).has_value());   // outside the logged span: unknown
  EXPECT_FALSE(log->At(11.01).has_value());
  struct Case {
    std::string text, expect;
  } cases[] = {{"0,1\n1,x\n", "s.csv:2: expected 'timestamp_s,speed_mps'"},
               {"0,1\n0,2\n", "s.csv:2: timestamps must increase"},
               {"0,1\n1,-2\n", "s.csv:2: speed -2 m/s is negative"},
               {"0,1\n1,nan\n", "s.csv:2:"},
               {"0,1,2\n1,1\n", "s.csv:1:"},
               {"0,1\n1,,2\n", "s.csv:2: empty field"},
               {"0,1\n1,2,\n", "s.csv:2: empty field"},
               {"0,1\n", "at least 2 samples"},
               {"", "at least 2 samples"}};
  for (const Case& c : cases) {
    testing::WriteText(dir / "s.csv", c.text);
    auto bad = SpeedLog::Load(dir / "s.csv");
    ASSERT_FALSE(bad.ok()) << c.text;
    EXPECT_NE(bad.status().message().find(c.expect), std::string::npos) << bad.status().message();
  }
  EXPECT_EQ(SpeedLog::Load(dir / "none.csv").status().code(), StatusCode::kNotFound);
}

// The tiled, parallel outlier removal keeps what PCL's StatisticalOutlierRemoval over the whole
// map keeps (the same rule; tiles with a margin only bound the neighbour search).

}  // namespace
}  // namespace movedepth
