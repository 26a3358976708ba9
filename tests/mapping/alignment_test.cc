#include <gtest/gtest.h>

#include <random>

#include "movedepth/mapping/alignment.h"

namespace movedepth {
namespace {

std::vector<Pose3> Wiggly(int n) {
  std::vector<Pose3> poses;
  for (int i = 0; i < n; ++i) {
    Pose3 p = Pose3::Identity();
    p.linear() = Eigen::AngleAxisd(0.02 * i, Eigen::Vector3d::UnitY()).matrix();
    p.translation() = Eigen::Vector3d(std::sin(0.1 * i) * 3, 0.05 * i, 1.1 * i);
    poses.push_back(p);
  }
  return poses;
}

TEST(Alignment, UmeyamaRecoversKnownSim3) {
  const auto gt = Wiggly(50);
  Sim3 truth;
  truth.scale = 0.37;
  truth.rotation = Eigen::AngleAxisd(0.8, Eigen::Vector3d(1, 2, 3).normalized()).matrix();
  truth.translation = Eigen::Vector3d(4, -2, 7);
  // est = truth^-1 applied to gt, so gt_from_est = truth.
  std::vector<Pose3> est;
  for (const Pose3& p : gt) {
    Pose3 e = p;
    e.translation() = truth.rotation.transpose() * (p.translation() - truth.translation) / truth.scale;
    est.push_back(e);
  }
  auto ate = ComputeAte(est, gt, AlignmentKind::kSim3);
  ASSERT_TRUE(ate.ok()) << ate.status().message();
  EXPECT_NEAR(ate->gt_from_est.scale, truth.scale, 1e-10);
  EXPECT_LT((ate->gt_from_est.rotation - truth.rotation).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((ate->gt_from_est.translation - truth.translation).norm(), 1e-9);
  EXPECT_LT(ate->rmse_m, 1e-9);
  // SE(3) alone cannot undo the scale.
  auto se3 = ComputeAte(est, gt, AlignmentKind::kSE3);
  ASSERT_TRUE(se3.ok());
  EXPECT_GT(se3->rmse_m, 1.0);
  EXPECT_DOUBLE_EQ(se3->gt_from_est.scale, 1.0);
}

TEST(Alignment, GroundTruthAgainstItselfIsZero) {
  const auto gt = Wiggly(30);
  for (AlignmentKind k : {AlignmentKind::kNone, AlignmentKind::kSE3, AlignmentKind::kSim3}) {
    auto ate = ComputeAte(gt, gt, k);
    ASSERT_TRUE(ate.ok());
    EXPECT_LT(ate->rmse_m, 1e-9) << AlignmentKindName(k);
    EXPECT_LT(ate->max_m, 1e-9);
  }
}

TEST(Alignment, KnownOffsetWithoutAlignment) {
  const auto gt = Wiggly(10);
  auto est = gt;
  for (auto& p : est) p.translation() += Eigen::Vector3d(0, 0.3, 0.4);
  auto ate = ComputeAte(est, gt, AlignmentKind::kNone);
  ASSERT_TRUE(ate.ok());
  EXPECT_NEAR(ate->rmse_m, 0.5, 1e-12);
  EXPECT_NEAR(ate->median_m, 0.5, 1e-12);
  EXPECT_FALSE(ComputeAte(est, Wiggly(9), AlignmentKind::kSE3).ok());
}

TEST(Alignment, PathLength) {
  std::vector<Pose3> p(3, Pose3::Identity());
  p[1].translation() = Eigen::Vector3d(3, 4, 0);
  p[2].translation() = Eigen::Vector3d(3, 4, 2);
  EXPECT_DOUBLE_EQ(PathLengthM(p), 7.0);
}

}  // namespace
}  // namespace movedepth
