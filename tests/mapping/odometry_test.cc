// The metric-odometry stage (mapping/odometry.h) on synthetic front-end outputs.
#include "movedepth/mapping/odometry.h"

#include <gtest/gtest.h>

#include <cmath>

#include "test_util.h"

namespace movedepth {
namespace {

// A flat road `height_units` below the camera (network units), far wall above the horizon.
cv::Mat RoadDepth(const Intrinsics& k, double height_units) {
  cv::Mat d(k.height, k.width, CV_32F, cv::Scalar(1.0f));
  for (int v = 0; v < k.height; ++v) {
    const double dy = (v - k.cy) / k.fy;
    if (dy <= 0.02) continue;
    for (int u = 0; u < k.width; ++u) d.at<float>(v, u) = static_cast<float>(height_units / dy);
  }
  return d;
}

Intrinsics TestCamera() { return Intrinsics{240.0, 240.0, 159.5, 95.5, 320, 192}; }

OdometryFrame Forward(int i, double units_per_frame, std::optional<double> speed, double height_units = 0.05) {
  OdometryFrame f;
  f.timestamp_s = 0.1 * i;
  f.known_speed_mps = speed;
  f.cam_prev_from_cam_cur_units = Pose3::Identity();
  if (i > 0) f.cam_prev_from_cam_cur_units.translation() = Eigen::Vector3d(0, 0, units_per_frame);
  f.intrinsics = TestCamera();
  f.depth_units = RoadDepth(f.intrinsics, height_units);
  f.mean_uncertainty = 0.1;
  return f;
}

std::unique_ptr<MetricOdometry> Make(const OdometryOptions& o = {}) {
  Result<std::unique_ptr<MetricOdometry>> r = MetricOdometry::Create(o);
  EXPECT_TRUE(r.ok()) << r.status().message();
  return r.ok() ? std::move(r).value() : nullptr;
}

SkipPoseQuery TwoSteps(double units) {
  return [units]() -> Result<Pose3> {
    Pose3 p = Pose3::Identity();
    p.translation() = Eigen::Vector3d(0, 0, 2 * units);
    return p;
  };
}

TEST(Odometry, KnownSpeedSetsTheStepLengthAndTheScale) {
  auto odo = Make();
  for (int i = 0; i < 8; ++i) {
    // The first frame has no predecessor, so its scale comes from the road (made to agree: 2 m/unit).
    const OdometryFrame f = Forward(i, 0.5, 10.0, 1.65 / 2.0);
    if (i > 0) {
      ASSERT_TRUE(odo->KnownTranslationM(f.timestamp_s, f.known_speed_mps).has_value());
      EXPECT_NEAR(*odo->KnownTranslationM(f.timestamp_s, f.known_speed_mps), 1.0, 1e-9);
    } else {
      EXPECT_FALSE(odo->KnownTranslationM(f.timestamp_s, f.known_speed_mps).has_value());
    }
    Result<OdometryFrameRecord> r = odo->AddFrame(f, TwoSteps(0.5));
    ASSERT_TRUE(r.ok()) << r.status().message();
    if (i > 0) {
      EXPECT_EQ(r->scale_source, FrameScaleSource::kSpeed);
      EXPECT_NEAR(r->metres_per_unit, 2.0, 1e-4);  // 10 m/s * 0.1 s / 0.5 units
      EXPECT_NEAR(r->front_end_speed_mps, 10.0, 1e-9);
      EXPECT_FALSE(r->is_static);
    }
  }
  EXPECT_EQ(odo->track().skip_edges, 6);  // frames 2..7, all moving
  EXPECT_EQ(odo->track().edges.size(), 7u + 6u);
  Result<OdometryResult> res = odo->Finish();
  ASSERT_TRUE(res.ok()) << res.status().message();
  EXPECT_EQ(res->scale_source, "speed");
  EXPECT_EQ(res->speed_estimates, 7);
  ASSERT_TRUE(res->pose_graph.has_value());
  EXPECT_NEAR(res->track.world_from_cam.back().translation().z(), 7.0, 1e-6);
  EXPECT_EQ(res->static_frames(), 0);
}

TEST(Odometry, CameraHeightOnlyScalesDepthAndMotion) {
  auto odo = Make();
  const double h_units = 0.05;  // 1.65 m / 0.05 = 33 m per unit
  for (int i = 0; i < 6; ++i) {
    Result<OdometryFrameRecord> r = odo->AddFrame(Forward(i, 0.03, std::nullopt, h_units));
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_EQ(r->scale_source, FrameScaleSource::kCameraHeight) << "frame " << i;
    EXPECT_NEAR(r->metres_per_unit, 33.0, 33.0 * 0.02) << "frame " << i;
    EXPECT_FALSE(odo->KnownTranslationM(0.1 * (i + 1), std::nullopt).has_value());
  }
  Result<OdometryResult> res = odo->Finish();
  ASSERT_TRUE(res.ok());
  EXPECT_EQ(res->scale_source, "camera_height");
  EXPECT_NEAR(res->track.world_from_cam.back().translation().z(), 5 * 0.03 * 33.0, 5 * 0.03 * 33.0 * 0.02);
}

TEST(Odometry, WithoutAnyCueTheFallbackRatioIsUsed) {
  OdometryOptions o;
  o.scale_source = ScaleSourcePolicy::kSpeed;  // no speed given: no estimate at all
  o.fallback_metres_per_unit = 25.0;
  auto odo = Make(o);
  for (int i = 0; i < 3; ++i) {
    Result<OdometryFrameRecord> r = odo->AddFrame(Forward(i, 0.04, std::nullopt));
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(r->scale_source, FrameScaleSource::kFallback);
    EXPECT_DOUBLE_EQ(r->metres_per_unit, 25.0);
  }
  EXPECT_EQ(odo->Finish()->scale_source, "fallback_ratio");
}

// The speed over an interval is the mean of its two ends: 10 -> 0 moves 0.5 m in 0.1 s (frame 3
// still moves), 0 -> 0 does not (frames 4-6 are the stop), 0 -> 10 moves 0.5 m again.
TEST(Odometry, AStopIsStaticStiffAndStill) {
  auto odo = Make();
  const std::vector<double> speeds = {10, 10, 10, 0, 0, 0, 0, 10, 10};
  auto stopped = [&](int i) { return i > 0 && speeds[i] < 0.3 && speeds[i - 1] < 0.3; };
  int skip_queries = 0;
  for (int i = 0; i < static_cast<int>(speeds.size()); ++i) {
    // At a stop the network still predicts motion; the known speed says static.
    Result<OdometryFrameRecord> r = odo->AddFrame(Forward(i, 0.5, speeds[i]), [&]() -> Result<Pose3> {
      ++skip_queries;
      return TwoSteps(0.5)();
    });
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(r->is_static, stopped(i)) << "frame " << i;
    if (r->is_static) {
      EXPECT_EQ(r->scale_source, FrameScaleSource::kCameraHeight) << "no speed scale at a stop";
    }
  }
  for (const PoseGraphEdge& e : odo->track().edges) {
    if (e.b - e.a == 1 && stopped(e.b)) {
      EXPECT_DOUBLE_EQ(e.sigma_translation_m, 0.002);
      EXPECT_TRUE(e.a_from_b.isApprox(Pose3::Identity()));
    }
    if (e.b - e.a == 1 && (e.b == 3 || e.b == 7)) {
      EXPECT_NEAR(e.a_from_b.translation().norm(), 0.5, 1e-9) << "half of 10 m/s over 0.1 s";
    }
    if (e.b - e.a == 2) {  // skip edges only between moving frames
      EXPECT_FALSE(stopped(e.b));
      EXPECT_FALSE(stopped(e.b - 1));
    }
  }
  // Skip edges for frames 2, 3 (moving pairs 1-2, 2-3) and 8 (pair 7-8), not across the stop.
  EXPECT_EQ(skip_queries, 3);
  Result<OdometryResult> res = odo->Finish();
  ASSERT_TRUE(res.ok());
  EXPECT_EQ(res->static_frames(), 3);
  const auto& w = res->track.world_from_cam;
  EXPECT_LT((w[6].translation() - w[3].translation()).norm(), 0.01) << "the stop must stay still";
  EXPECT_NEAR(w.back().translation().z(), 4.0, 1e-3);  // 1 + 1 + 0.5 + 0.5 + 1 m
}

TEST(Odometry, SpeedLogWithGapsFallsBackToCameraHeight) {
  testing::TempDir dir;
  // The log covers t in [0, 0.45] only: frames 5..8 (t = 0.5 .. 0.8) have no speed.
  testing::WriteText(dir / "speed.csv", "timestamp_s,speed_mps\n0.0,10\n0.45,10\n");
  Result<SpeedLog> log = SpeedLog::Load(dir / "speed.csv");
  ASSERT_TRUE(log.ok()) << log.status().message();
  auto odo = Make();
  for (int i = 0; i < 9; ++i) {
    OdometryFrame f = Forward(i, 0.5, log->At(0.1 * i), 1.65 / 2.0);  // the road says 2 m per unit too
    Result<OdometryFrameRecord> r = odo->AddFrame(f);
    ASSERT_TRUE(r.ok());
    const bool logged = i <= 4;
    EXPECT_EQ(r->known_speed_mps.has_value(), logged) << "frame " << i;
    if (i > 0) {
      EXPECT_EQ(r->scale_source, logged ? FrameScaleSource::kSpeed : FrameScaleSource::kCameraHeight) << "frame " << i;
    }
    EXPECT_NEAR(r->metres_per_unit, 2.0, 0.05) << "frame " << i;
  }
  Result<OdometryResult> res = odo->Finish();
  ASSERT_TRUE(res.ok());
  EXPECT_EQ(res->scale_source, "speed");
  EXPECT_EQ(res->speed_estimates, 4);
  EXPECT_EQ(res->height_estimates, 5);
  EXPECT_NEAR(res->track.world_from_cam.back().translation().z(), 8.0, 0.2);
}

TEST(Odometry, CameraHeightPolicyIgnoresTheSpeedForScaleAndLength) {
  OdometryOptions o;
  o.scale_source = ScaleSourcePolicy::kCameraHeight;
  auto odo = Make(o);
  for (int i = 0; i < 4; ++i) {
    const OdometryFrame f = Forward(i, 0.03, 50.0);  // a wrong speed the policy must ignore
    EXPECT_FALSE(odo->KnownTranslationM(f.timestamp_s, f.known_speed_mps).has_value());
    Result<OdometryFrameRecord> r = odo->AddFrame(f);
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(r->scale_source, FrameScaleSource::kCameraHeight);
  }
  Result<OdometryResult> res = odo->Finish();
  EXPECT_NEAR(res->track.world_from_cam.back().translation().z(), 3 * 0.03 * 33.0, 0.1);
}

TEST(Odometry, OptionsAndOrderAreValidated) {
  OdometryOptions o;
  o.sigma_rotation_rad = 0;
  Result<std::unique_ptr<MetricOdometry>> bad = MetricOdometry::Create(o);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("sigma_rotation_rad"), std::string::npos) << bad.status().message();
  o = OdometryOptions();
  o.smoothing_window = 0;
  EXPECT_FALSE(o.Validate().ok());
  auto odo = Make();
  ASSERT_TRUE(odo->AddFrame(Forward(3, 0.5, 10.0)).ok());
  Result<OdometryFrameRecord> back = odo->AddFrame(Forward(1, 0.5, 10.0));
  ASSERT_FALSE(back.ok());
  EXPECT_NE(back.status().message().find("before the previous"), std::string::npos);
  EXPECT_TRUE(odo->Finish().ok());
  EXPECT_FALSE(odo->Finish().ok());
  EXPECT_EQ(ParseScaleSourcePolicy("camera_height").value(), ScaleSourcePolicy::kCameraHeight);
  EXPECT_FALSE(ParseScaleSourcePolicy("gps").ok());
}

}  // namespace
}  // namespace movedepth

namespace movedepth {
namespace {

// Depth and translation each take their own cue: the speed says 2 m per unit of PoseNet's
// translation, the road (camera height) says 1.25 m per unit of depth.
TEST(Odometry, DepthTakesTheCameraHeightScaleWhereItDisagreesWithTheSpeed) {
  for (DepthScalePolicy policy : {DepthScalePolicy::kAuto, DepthScalePolicy::kMotion, DepthScalePolicy::kCameraHeight}) {
    OdometryOptions o;
    o.depth_scale = policy;
    auto odo = Make(o);
    Result<OdometryFrameRecord> r = odo->AddFrame(Forward(0, 0.5, 10.0, 1.65 / 1.25));
    for (int i = 1; i < 6; ++i) r = odo->AddFrame(Forward(i, 0.5, 10.0, 1.65 / 1.25));
    ASSERT_TRUE(r.ok());
    EXPECT_NEAR(r->height_metres_per_unit, 1.25, 0.01);
    EXPECT_NEAR(r->metres_per_unit, 2.0, 0.01) << "the translation keeps the speed's scale";
    const double expect = policy == DepthScalePolicy::kMotion ? 2.0 : 1.25;
    EXPECT_NEAR(r->depth_metres_per_unit, expect, 0.01) << DepthScalePolicyName(policy);
    EXPECT_EQ(r->depth_from_height, policy != DepthScalePolicy::kMotion);
    EXPECT_NEAR(odo->Finish()->track.world_from_cam.back().translation().z(), 5.0, 1e-3);
  }
  // Within the tolerance (10 % apart, threshold 15 %) auto keeps the motion scale.
  auto odo = Make();
  Result<OdometryFrameRecord> r = odo->AddFrame(Forward(0, 0.5, 10.0, 1.65 / 2.2));
  for (int i = 1; i < 6; ++i) r = odo->AddFrame(Forward(i, 0.5, 10.0, 1.65 / 2.2));
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->depth_from_height);
  EXPECT_NEAR(r->depth_metres_per_unit, r->metres_per_unit, 1e-12);
}

}  // namespace
}  // namespace movedepth
