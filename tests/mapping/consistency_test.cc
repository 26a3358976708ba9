// Multi-view geometric consistency of depth maps (mapping/consistency.h), on the synthetic
// sample's exact depth and poses.
#include "mapping/mapping_fixtures.h"
#include "movedepth/core/synth_layout.h"
#include "movedepth/mapping/consistency.h"

namespace movedepth {
namespace {

using namespace mapping_test;  // NOLINT

struct Window {
  std::vector<SampleFrame> frames;  // frames ref-2 .. ref+2
  cv::Mat moving;                   // the reference's moving-car mask (255 = moving, 0 elsewhere)
  Intrinsics k;
};

Window LoadWindow(int ref) {
  auto src = KittiRawSource::Open(SampleDrive(), 2);
  EXPECT_TRUE(src.ok()) << src.status().message();
  Window w;
  if (!src.ok()) return w;
  w.k = (*src)->intrinsics();
  for (int i = ref - 2; i <= ref + 2; ++i) w.frames.push_back(LoadSampleFrame(**src, i));
  auto moving = synth_layout::ReadMovingMask(SampleDrive(), ref);
  EXPECT_TRUE(moving.ok()) << moving.status().message();
  if (moving.ok()) w.moving = *moving;
  return w;
}

std::vector<DepthView> Neighbours(const Window& w) {
  std::vector<DepthView> v;
  for (size_t i = 0; i < w.frames.size(); ++i) {
    if (i != 2) v.push_back({&w.frames[i].gt, w.frames[i].pose});
  }
  return v;
}

// Fraction of `region` pixels (with depth between 1 and 40 m) that `mask` keeps.
double KeptFraction(const cv::Mat& mask, const cv::Mat& depth, const cv::Mat& region) {
  int n = 0, kept = 0;
  for (int y = 0; y < depth.rows; ++y) {
    for (int x = 0; x < depth.cols; ++x) {
      const float z = depth.at<float>(y, x);
      if (!(z > 1 && z < 40) || region.at<uint8_t>(y, x) == 0) continue;
      ++n;
      kept += mask.at<uint8_t>(y, x) != 0;
    }
  }
  return n ? double(kept) / n : -1;
}

ConsistencyOptions Opts() {
  ConsistencyOptions o;
  o.window = 2;
  o.min_views = 2;
  return o;
}

TEST(Consistency, ExactDepthOfTheStaticSceneIsKeptACorruptedPatchAndMovingCarsAreNot) {
  Window w = LoadWindow(20);
  ASSERT_EQ(w.frames.size(), 5u);
  const SampleFrame& ref = w.frames[2];
  cv::Mat static_region = cv::Mat(ref.gt.size(), CV_8U, cv::Scalar(255));
  if (!w.moving.empty()) static_region.setTo(0, w.moving);
  auto mask = GeometricConsistencyMask(ref.gt, ref.pose, Neighbours(w), w.k, Opts());
  ASSERT_TRUE(mask.ok()) << mask.status().message();
  const double kept_static = KeptFraction(*mask, ref.gt, static_region);
  EXPECT_GT(kept_static, 0.85) << "the true depth of the static world must agree with its neighbours";

  // A patch 8 % too far: every neighbour disagrees there (1 % depth tolerance), the rest is kept.
  cv::Mat bad = ref.gt.clone();
  const cv::Rect patch(ref.gt.cols / 2 - 60, ref.gt.rows / 2, 120, 60);
  bad(patch) *= 1.08;
  auto mask_bad = GeometricConsistencyMask(bad, ref.pose, Neighbours(w), w.k, Opts());
  ASSERT_TRUE(mask_bad.ok());
  cv::Mat in_patch(ref.gt.size(), CV_8U, cv::Scalar(0));
  in_patch(patch).setTo(255);
  in_patch.setTo(0, static_region == 0);
  EXPECT_LT(KeptFraction(*mask_bad, bad, in_patch), 0.05);
  cv::Mat outside = static_region.clone();
  outside(patch).setTo(0);
  EXPECT_GT(KeptFraction(*mask_bad, bad, outside), kept_static - 0.02);

  // A wrong pose for the reference (0.5 m sideways) breaks the agreement everywhere near.
  Pose3 shifted = ref.pose;
  shifted.translation() += ref.pose.linear() * Eigen::Vector3d(0.5, 0, 0);
  auto mask_pose = GeometricConsistencyMask(ref.gt, shifted, Neighbours(w), w.k, Opts());
  ASSERT_TRUE(mask_pose.ok());
  EXPECT_LT(KeptFraction(*mask_pose, ref.gt, static_region), 0.5 * kept_static);
}

TEST(Consistency, MovingCarsFailTheCheckWhereTheyAreLarge) {
  // Frames where the sample has moving-car pixels: their depth moves with the car, not with the
  // camera, so the neighbours do not reproduce it.
  int tried = 0;
  for (int ref = 5; ref <= 30 && tried < 1; ref += 5) {
    Window w = LoadWindow(ref);
    if (w.moving.empty() || cv::countNonZero(w.moving) < 2000) continue;
    ++tried;
    const SampleFrame& r = w.frames[2];
    auto mask = GeometricConsistencyMask(r.gt, r.pose, Neighbours(w), w.k, Opts());
    ASSERT_TRUE(mask.ok());
    cv::Mat stat(r.gt.size(), CV_8U, cv::Scalar(255));
    stat.setTo(0, w.moving);
    const double moving = KeptFraction(*mask, r.gt, w.moving), still = KeptFraction(*mask, r.gt, stat);
    EXPECT_LT(moving, 0.5 * still) << "frame " << ref << ": moving " << moving << " static " << still;
  }
  if (tried == 0) GTEST_SKIP() << "no sample frame with a large moving car";
}

TEST(Consistency, StrideTooFewViewsAndBadInputs) {
  Window w = LoadWindow(20);
  ASSERT_EQ(w.frames.size(), 5u);
  const SampleFrame& ref = w.frames[2];
  ConsistencyOptions o = Opts();
  o.pixel_stride = 3;
  auto m = GeometricConsistencyMask(ref.gt, ref.pose, Neighbours(w), w.k, o);
  ASSERT_TRUE(m.ok());
  int off_stride = 0;
  for (int y = 0; y < m->rows; ++y)
    for (int x = 0; x < m->cols; ++x) off_stride += (y % 3 || x % 3) && m->at<uint8_t>(y, x);
  EXPECT_EQ(off_stride, 0);
  EXPECT_GT(cv::countNonZero(*m), 0);

  std::vector<DepthView> one = {Neighbours(w)[0]};
  auto none = GeometricConsistencyMask(ref.gt, ref.pose, one, w.k, Opts());
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(cv::countNonZero(*none), 0) << "one neighbour cannot make two views agree";

  o = Opts();
  o.min_views = 5;
  auto bad_views = GeometricConsistencyMask(ref.gt, ref.pose, Neighbours(w), w.k, o);
  ASSERT_FALSE(bad_views.ok());
  EXPECT_NE(bad_views.status().message().find("consistency_min_views"), std::string::npos);
  cv::Mat wrong_type;
  ref.gt.convertTo(wrong_type, CV_16U);
  EXPECT_FALSE(GeometricConsistencyMask(wrong_type, ref.pose, Neighbours(w), w.k, Opts()).ok());
  std::vector<DepthView> nan_pose = Neighbours(w);
  nan_pose[1].world_from_cam.translation().x() = std::nan("");
  auto r = GeometricConsistencyMask(ref.gt, ref.pose, nan_pose, w.k, Opts());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("neighbour 1"), std::string::npos);
}

}  // namespace
}  // namespace movedepth
