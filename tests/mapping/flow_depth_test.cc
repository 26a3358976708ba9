// Depth from dense optical flow with a known pose (mapping/flow_depth.h), on the synthetic
// sample's frames, exact depth and poses.
#include "movedepth/mapping/flow_depth.h"

#include <algorithm>

#include "mapping/mapping_fixtures.h"
#include "movedepth/core/synth_layout.h"

namespace movedepth {
namespace {

using namespace mapping_test;  // NOLINT

struct Scored {
  int points = 0;
  double median_rel = 1e9;  // median |d / gt - 1| over the points with exact depth
  double moving_share = 0;  // share of the points on moving cars
};

Scored Score(const std::vector<SparseDepthPoint>& pts, const cv::Mat& gt, const cv::Mat& moving) {
  Scored s;
  s.points = static_cast<int>(pts.size());
  std::vector<double> rel;
  int on_moving = 0;
  for (const SparseDepthPoint& p : pts) {
    const int u = static_cast<int>(p.u), v = static_cast<int>(p.v);
    on_moving += moving.at<uint8_t>(v, u) != 0;
    const float z = gt.at<float>(v, u);
    if (z > 0) rel.push_back(std::abs(p.depth_m / z - 1.0));
  }
  if (!rel.empty()) {
    std::nth_element(rel.begin(), rel.begin() + rel.size() / 2, rel.end());
    s.median_rel = rel[rel.size() / 2];
  }
  s.moving_share = pts.empty() ? 0 : static_cast<double>(on_moving) / pts.size();
  return s;
}

TEST(FlowDepth, PointsFromTheFlowAndTheTruePoseHaveTheTrueDepth) {
  auto src = KittiRawSource::Open(SampleDrive(), 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  const Intrinsics k = (*src)->intrinsics();
  const int ref = 14, other = 16;
  const SampleFrame a = LoadSampleFrame(**src, ref), b = LoadSampleFrame(**src, other);
  auto moving = synth_layout::ReadMovingMask(SampleDrive(), ref);
  ASSERT_TRUE(moving.ok()) << moving.status().message();
  Result<FlowPair> flow = ComputeFlowPair(a.image, b.image);
  ASSERT_TRUE(flow.ok()) << flow.status().message();
  FlowDepthOptions o;
  o.step_px = 2;
  const Pose3 b_from_a = b.pose.inverse() * a.pose;
  FlowDepthStats st;
  auto pts = FlowDepthPoints(a.image, flow->a_to_b, flow->b_to_a, k, b_from_a, o, &st);
  ASSERT_TRUE(pts.ok()) << pts.status().message();
  const Scored s = Score(*pts, a.gt, *moving);
  std::printf("flow points: %d of %d tried, median |d/gt - 1| %.4f, on moving cars %.3f\n",
              s.points, st.candidates, s.median_rel, s.moving_share);
  EXPECT_GT(s.points, st.candidates / 50) << "of " << st.candidates;
  EXPECT_EQ(st.kept, s.points);
  EXPECT_LT(s.median_rel, 0.03);
  for (const SparseDepthPoint& p : *pts) {
    ASSERT_GE(p.depth_m, o.min_depth_m);
    ASSERT_LE(p.depth_m, o.max_depth_m);
    ASSERT_GE(p.weight, 1.0f);
    ASSERT_LE(p.weight, 4.0f);
  }

  // A wrong pose (the translation turned sideways) puts the flow off its epipolar lines: most
  // points are refused, and what is left is not the depth.
  Pose3 wrong = b_from_a;
  wrong.translation() = Eigen::Vector3d(b_from_a.translation().norm(), 0, 0);
  auto bad = FlowDepthPoints(a.image, flow->a_to_b, flow->b_to_a, k, wrong, o);
  ASSERT_TRUE(bad.ok());
  EXPECT_LT(bad->size(), pts->size() / 4);

  // No translation, no depth; and a stricter parallax keeps fewer, better points.
  Pose3 still = b_from_a;
  still.translation().setZero();
  auto none = FlowDepthPoints(a.image, flow->a_to_b, flow->b_to_a, k, still, o);
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->empty());
  FlowDepthOptions strict = o;
  strict.min_parallax_px = 20;
  auto fewer = FlowDepthPoints(a.image, flow->a_to_b, flow->b_to_a, k, b_from_a, strict);
  ASSERT_TRUE(fewer.ok());
  EXPECT_LT(fewer->size(), pts->size());
  const Scored f = Score(*fewer, a.gt, *moving);
  std::printf("parallax >= 20 px: %d points, median %.4f; wrong pose: %zu points\n", f.points,
              f.median_rel, bad->size());
  EXPECT_LE(f.median_rel, s.median_rel);
}

TEST(FlowDepth, TwoSourcesKeepWhatTheyAgreeOn) {
  SparseDepthPoint a1{10, 20, 8.0f, 2.0f}, a2{14, 20, 10.0f, 1.0f}, a3{18, 20, 12.0f, 1.0f};
  SparseDepthPoint b1{10, 20, 8.4f, 4.0f}, b2{14, 20, 12.0f, 1.0f}, b4{30, 40, 5.0f, 1.0f};
  FlowDepthOptions o;  // max_disagreement 0.05
  const std::vector<SparseDepthPoint> kept = AgreeingFlowPoints({a1, a2, a3}, {b1, b2, b4}, o);
  ASSERT_EQ(kept.size(), 1u);  // a2/b2 disagree by 18 %, a3 and b4 have no partner
  EXPECT_EQ(kept[0].u, 10);
  EXPECT_EQ(kept[0].v, 20);
  EXPECT_NEAR(kept[0].depth_m, std::sqrt(8.0 * 8.4), 1e-5);
  EXPECT_FLOAT_EQ(kept[0].weight, 3.0f);
  o.max_disagreement = 0.2;
  EXPECT_EQ(AgreeingFlowPoints({a1, a2, a3}, {b1, b2, b4}, o).size(), 2u);

  // On the sample: the frame before and the frame after, each with its own flow and pose.
  auto src = KittiRawSource::Open(SampleDrive(), 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  const Intrinsics k = (*src)->intrinsics();
  const int ref = 14;
  const SampleFrame r = LoadSampleFrame(**src, ref), before = LoadSampleFrame(**src, ref - 2),
                    after = LoadSampleFrame(**src, ref + 2);
  auto moving = synth_layout::ReadMovingMask(SampleDrive(), ref);
  ASSERT_TRUE(moving.ok());
  FlowDepthOptions fo;
  fo.step_px = 2;
  std::vector<SparseDepthPoint> side[2];
  int i = 0;
  for (const SampleFrame* other : {&before, &after}) {
    Result<FlowPair> flow = ComputeFlowPair(r.image, other->image);
    ASSERT_TRUE(flow.ok());
    auto pts =
        FlowDepthPoints(r.image, flow->a_to_b, flow->b_to_a, k, other->pose.inverse() * r.pose, fo);
    ASSERT_TRUE(pts.ok()) << pts.status().message();
    side[i++] = *pts;
  }
  const std::vector<SparseDepthPoint> both = AgreeingFlowPoints(side[0], side[1], fo);
  const Scored s0 = Score(side[0], r.gt, *moving), s1 = Score(side[1], r.gt, *moving),
               sb = Score(both, r.gt, *moving);
  std::printf("before %d points (median %.4f), after %d (%.4f), both agreeing %d (%.4f)\n",
              s0.points, s0.median_rel, s1.points, s1.median_rel, sb.points, sb.median_rel);
  EXPECT_GT(sb.points, std::min(s0.points, s1.points) / 4);
  EXPECT_LT(sb.median_rel, std::min(s0.median_rel, s1.median_rel));
}

TEST(FlowDepth, AFlatImageGivesNoPointsAndBadInputIsAnError) {
  auto src = KittiRawSource::Open(SampleDrive(), 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  const Intrinsics k = (*src)->intrinsics();
  const cv::Mat flat(k.height, k.width, CV_8UC3, cv::Scalar(90, 90, 90));
  Result<FlowPair> flow = ComputeFlowPair(flat, flat);
  ASSERT_TRUE(flow.ok());
  Pose3 forward = Pose3::Identity();
  forward.translation() = Eigen::Vector3d(0, 0, -1);
  auto pts = FlowDepthPoints(flat, flow->a_to_b, flow->b_to_a, k, forward, FlowDepthOptions{});
  ASSERT_TRUE(pts.ok());
  EXPECT_TRUE(pts->empty());  // no gradient anywhere

  EXPECT_FALSE(ComputeFlowPair(flat, cv::Mat(10, 10, CV_8UC3)).ok());
  const cv::Mat small(10, 10, CV_32FC2, cv::Scalar(0, 0));
  auto mismatched = FlowDepthPoints(flat, small, small, k, forward, FlowDepthOptions{});
  ASSERT_FALSE(mismatched.ok());
  EXPECT_NE(mismatched.status().message().find("intrinsics"), std::string::npos);
  FlowDepthOptions o;
  o.gap = 0;
  const Status s = o.Validate("reconstruct.yaml: depth_calibration");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("depth_calibration.flow_gap"), std::string::npos) << s.message();
  FlowDepthOptions g;
  g.gap = 4;  // max_gap 3 by default: below gap
  const Status sg = g.Validate("reconstruct.yaml: depth_calibration");
  ASSERT_FALSE(sg.ok());
  EXPECT_NE(sg.message().find("depth_calibration.flow_max_gap"), std::string::npos) << sg.message();
  g.max_gap = 4;
  EXPECT_TRUE(g.Validate().ok());
  SparseDepthPoint odd{-3, 5, 2.0f, 1.0f}, nan{std::nanf(""), 5, 2.0f, 1.0f};
  EXPECT_TRUE(AgreeingFlowPoints({odd, nan}, {odd, nan}, FlowDepthOptions{}).empty());
}

}  // namespace
}  // namespace movedepth
