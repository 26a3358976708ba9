#include "movedepth/mapping/trajectory_metrics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "movedepth/core/sources.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::KittiDriveDir;

// Straight drive along +z, `step_m` per frame.
std::vector<Pose3> Straight(int n, double step_m) {
  std::vector<Pose3> poses(n, Pose3::Identity());
  for (int i = 0; i < n; ++i) poses[i].translation() = Eigen::Vector3d(0, 0, step_m * i);
  return poses;
}

std::vector<Pose3> Curvy(int n) {
  std::vector<Pose3> poses;
  double yaw = 0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    Pose3 t = Pose3::Identity();
    t.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()).matrix();
    t.translation() = p;
    poses.push_back(t);
    yaw += 0.01 * std::sin(0.02 * i);
    p += t.linear() * Eigen::Vector3d(0, 0.001 * std::cos(0.1 * i), 1.0);
  }
  return poses;
}

TEST(TrajectoryMetrics, GroundTruthAgainstItselfIsZero) {
  const auto gt = Curvy(400);
  for (int delta : {1, 10}) {
    auto rpe = ComputeRpe(gt, gt, delta);
    ASSERT_TRUE(rpe.ok()) << rpe.status().message();
    EXPECT_EQ(rpe->translation_m.count, 400 - delta);
    EXPECT_LT(rpe->translation_m.max, 1e-9);
    EXPECT_LT(rpe->rotation_deg.max, 1e-5);
  }
  auto seg = ComputeSegmentErrors(gt, gt, KittiSegmentLengths());
  ASSERT_TRUE(seg.ok()) << seg.status().message();
  EXPECT_GT(seg->segments, 0);
  EXPECT_LT(seg->t_err_pct, 1e-9);
  EXPECT_LT(seg->r_err_deg_per_100m, 1e-4);
}

TEST(TrajectoryMetrics, KnownScaleDriftGivesExpectedTranslationError) {
  // Every estimated step is 1% too long. The devkit ends a segment of L metres at the first frame
  // whose path distance exceeds L: with 0.5 m steps that is L + 0.5 m of path, so the error is
  // 1% of (L + 0.5) over L.
  const auto gt = Straight(2001, 0.5);
  const auto est = Straight(2001, 0.505);
  auto seg = ComputeSegmentErrors(est, gt, KittiSegmentLengths());
  ASSERT_TRUE(seg.ok()) << seg.status().message();
  ASSERT_EQ(seg->per_length.size(), 8u);
  for (const auto& pl : seg->per_length) {
    // Segments start every 10 frames (5 m) while L + 0.5 m of path remains.
    EXPECT_EQ(pl.segments, static_cast<int>(std::floor((1000.0 - pl.length_m - 0.5) / 5.0)) + 1) << pl.length_m;
    EXPECT_NEAR(pl.t_err_pct, 1.0 * (pl.length_m + 0.5) / pl.length_m, 1e-9) << pl.length_m;
    EXPECT_LT(pl.r_err_deg_per_100m, 1e-9);
  }
  EXPECT_NEAR(seg->t_err_pct, 1.0, 0.005);
  auto rpe = ComputeRpe(est, gt, 10);
  ASSERT_TRUE(rpe.ok());
  EXPECT_NEAR(rpe->translation_m.rmse, 0.05, 1e-9);  // 10 steps x 5 mm
  EXPECT_NEAR(rpe->translation_m.median, 0.05, 1e-9);
}

TEST(TrajectoryMetrics, KnownHeadingDriftGivesExpectedRotationError) {
  // The estimate turns 0.01 degrees per frame (1 m) too far: 1 degree per 100 m of heading drift.
  const auto gt = Straight(1001, 1.0);
  auto est = gt;
  for (int i = 0; i < 1001; ++i) {
    est[i].linear() = Eigen::AngleAxisd(0.01 * i * M_PI / 180.0, Eigen::Vector3d::UnitY()).matrix();
  }
  auto seg = ComputeSegmentErrors(est, gt, {100.0, 200.0});
  ASSERT_TRUE(seg.ok());
  for (const auto& pl : seg->per_length) {
    // L + 1 frames per segment.
    EXPECT_NEAR(pl.r_err_deg_per_100m, 100.0 * 0.01 * (pl.length_m + 1) / pl.length_m, 1e-6);
  }
  auto rpe = ComputeRpe(est, gt, 1);
  ASSERT_TRUE(rpe.ok());
  EXPECT_NEAR(rpe->rotation_deg.mean, 0.01, 1e-7);
}

TEST(TrajectoryMetrics, RotationDriftAlsoMovesTheTranslationAsTheDevkitComposesIt) {
  // Positions exact, heading drifting k rad per frame. With error = inv(delta_est) * delta_gt the
  // translation error of a segment [f, l] is |(R_f - I) d| = 2 sin(k f / 2) |d| (the other order
  // of composition would give 2 sin(k l / 2) |d|).
  const double k = 0.001;
  const auto gt = Straight(1001, 1.0);
  auto est = gt;
  for (int i = 0; i < 1001; ++i) est[i].linear() = Eigen::AngleAxisd(k * i, Eigen::Vector3d::UnitY()).matrix();
  auto seg = ComputeSegmentErrors(est, gt, {100.0});
  ASSERT_TRUE(seg.ok());
  double expect = 0;
  int count = 0;
  for (int f = 0; f + 101 <= 1000; f += 10, ++count) expect += 2 * std::sin(k * f / 2) * 101.0 / 100.0;
  ASSERT_EQ(seg->segments, count);
  EXPECT_NEAR(seg->t_err_pct, 100.0 * expect / count, 1e-9);
  EXPECT_NEAR(seg->r_err_deg_per_100m, 100.0 * k * 101 / 100 * 180 / M_PI, 1e-9);
}

TEST(TrajectoryMetrics, ShortDriveNeedsTheShortVariant) {
  const auto gt = Straight(300, 0.3);  // 89.7 m: shorter than every devkit length
  auto seg = ComputeSegmentErrors(gt, gt, KittiSegmentLengths());
  ASSERT_FALSE(seg.ok());
  EXPECT_NE(seg.status().message().find("shorter than every segment length"), std::string::npos);
  auto s = ComputeSegmentErrors(gt, gt, ShortSegmentLengths());
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->per_length.size(), 3u);
  for (const auto& pl : s->per_length) EXPECT_GT(pl.segments, 0);
}

TEST(TrajectoryMetrics, BadInput) {
  const auto a = Straight(10, 1.0), b = Straight(11, 1.0);
  EXPECT_FALSE(ComputeRpe(a, b, 1).ok());
  EXPECT_FALSE(ComputeRpe(a, a, 0).ok());
  EXPECT_FALSE(ComputeRpe(a, a, 10).ok());
  EXPECT_FALSE(ComputeSegmentErrors(a, b, {5.0}).ok());
  EXPECT_FALSE(ComputeSegmentErrors(a, a, {-1.0}).ok());
  EXPECT_FALSE(SummarizeErrors({}).ok());
}

TEST(TrajectoryMetrics, AssociationByTimestamp) {
  std::vector<TimedPose> gt, est;
  const auto poses = Straight(100, 1.0);
  for (int i = 0; i < 100; ++i) gt.push_back({100.0 + 0.1 * i, poses[i]});
  // The estimate: every other frame, 4 ms late, plus one pose far outside the ground truth.
  for (int i = 0; i < 100; i += 2) est.push_back({100.004 + 0.1 * i, poses[i]});
  est.push_back({200.0, Pose3::Identity()});
  auto a = AssociateByTimestamp(est, gt, 0.01);
  ASSERT_TRUE(a.ok()) << a.status().message();
  EXPECT_EQ(a->est.size(), 50u);
  EXPECT_EQ(a->unmatched_est, 1);
  for (size_t j = 0; j < a->est.size(); ++j) EXPECT_TRUE(a->est[j].isApprox(a->gt[j]));
  // Too tight a tolerance matches nothing; an offset brings them back.
  auto none = AssociateByTimestamp(est, gt, 0.001);
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.status().message().find("no estimated timestamp"), std::string::npos);
  auto shifted = AssociateByTimestamp(est, gt, 0.001, -0.004);
  ASSERT_TRUE(shifted.ok());
  EXPECT_EQ(shifted->est.size(), 50u);
  // Each ground-truth pose is used once: two estimates near the same instant get one match.
  std::vector<TimedPose> dup = {{100.001, poses[0]}, {100.002, poses[0]}};
  auto d = AssociateByTimestamp(dup, gt, 0.01);
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->est.size(), 1u);
  EXPECT_DOUBLE_EQ(d->timestamps_s[0], 100.001);
}

// The real drive's OXTS trajectory (about 173 m) as ground truth.
TEST(TrajectoryMetrics, RealKittiOxtsTrajectory) {
  MOVEDEPTH_REQUIRE_SHARED_DATA();
  auto src = KittiRawSource::Open(KittiDriveDir(), 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  std::vector<Pose3> gt;
  for (int i = 0; i < (*src)->NumFrames(); ++i) gt.push_back(*(*src)->GroundTruthWorldFromCam(i));
  const Pose3 g0 = gt.front().inverse();
  for (Pose3& p : gt) p = g0 * p;
  // Against itself: zeros everywhere.
  auto self = ComputeSegmentErrors(gt, gt, KittiSegmentLengths());
  ASSERT_TRUE(self.ok()) << self.status().message();
  EXPECT_LT(self->t_err_pct, 1e-9);
  EXPECT_EQ(self->per_length[0].segments > 0, true);   // 100 m segments exist
  EXPECT_EQ(self->per_length[1].segments, 0);           // 200 m do not (173 m drive)
  // Scaled by 1.02 (a 2% scale error): Sim(3) recovers 1/1.02, ATE without alignment grows with
  // the distance, and t_err is 2% of the segments' chord over their length: just under 2% on this
  // nearly straight drive.
  auto est = gt;
  for (Pose3& p : est) p.translation() *= 1.02;
  auto sim3 = ComputeAte(est, gt, AlignmentKind::kSim3);
  ASSERT_TRUE(sim3.ok());
  EXPECT_NEAR(sim3->gt_from_est.scale, 1.0 / 1.02, 1e-9);
  EXPECT_LT(sim3->rmse_m, 1e-6);
  auto none = ComputeAte(est, gt, AlignmentKind::kNone);
  ASSERT_TRUE(none.ok());
  EXPECT_NEAR(none->max_m, 0.02 * gt.back().translation().norm(), 0.05);
  auto seg = ComputeSegmentErrors(est, gt, ShortSegmentLengths());
  ASSERT_TRUE(seg.ok());
  for (const auto& pl : seg->per_length) {
    EXPECT_GT(pl.t_err_pct, 1.9) << pl.length_m;
    EXPECT_LT(pl.t_err_pct, 2.15) << pl.length_m;
    EXPECT_LT(pl.r_err_deg_per_100m, 1e-6);
  }
  std::printf("OXTS trajectory x1.02: t_err %.3f %% (short segments, %d), ATE no alignment %.3f m\n",
              seg->t_err_pct, seg->segments, none->rmse_m);
}

}  // namespace
}  // namespace movedepth
