// Pose graph (mapping/pose_graph.h).
#include "mapping/mapping_fixtures.h"

namespace movedepth {
namespace {

using namespace mapping_test;  // NOLINT
using testing::TempDir;

TEST(PoseGraph, LowersAteOfNoisyOdometryAndKeepsStopsStill) {
  // Ground truth: drive 40 frames forward with a gentle turn, standing still for frames 15..24.
  std::vector<Pose3> gt(1, Pose3::Identity());
  for (int i = 1; i < 40; ++i) {
    Pose3 step = Pose3::Identity();
    const bool stopped = i >= 15 && i < 25;
    step.translation() = Eigen::Vector3d(0, 0, stopped ? 0.0 : 1.0);
    step.linear() = Eigen::AngleAxisd(stopped ? 0.0 : 0.01, Eigen::Vector3d::UnitY()).matrix();
    gt.push_back(gt.back() * step);
  }
  std::mt19937 rng(3);
  std::normal_distribution<double> n01(0, 1);
  auto noisy = [&](const Pose3& rel, double st, double sr) {
    Pose3 r = rel;
    r.translation() += st * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    r.linear() = r.linear() * Eigen::AngleAxisd(sr * n01(rng), Eigen::Vector3d(n01(rng), n01(rng), n01(rng)).normalized()).matrix();
    return r;
  };
  std::vector<PoseGraphEdge> edges;
  std::vector<Pose3> odom(1, Pose3::Identity());
  for (int i = 1; i < 40; ++i) {
    const Pose3 rel = noisy(gt[i - 1].inverse() * gt[i], 0.08, 0.01);
    odom.push_back(odom.back() * rel);
    edges.push_back({i - 1, i, rel, 0.08, 0.01});
    if (i >= 2) edges.push_back({i - 2, i, noisy(gt[i - 2].inverse() * gt[i], 0.08, 0.01), 0.08, 0.01});
    const bool stopped = i >= 15 && i < 25;
    if (stopped && i > 15) edges.push_back({i - 1, i, Pose3::Identity(), 0.002, 0.0005});
  }
  const double before = ComputeAte(odom, gt, AlignmentKind::kNone)->rmse_m;
  std::vector<Pose3> opt = odom;
  auto s = OptimizePoseGraph(opt, edges);
  ASSERT_TRUE(s.ok()) << s.status().message();
  const double after = ComputeAte(opt, gt, AlignmentKind::kNone)->rmse_m;
  std::printf("pose graph: ATE %.3f m -> %.3f m, cost %.2f -> %.2f in %d iterations\n", before, after,
              s->initial_cost, s->final_cost, s->iterations);
  EXPECT_LT(after, before);
  EXPECT_LT(s->final_cost, s->initial_cost);
  double creep = 0;
  for (int i = 16; i < 25; ++i) creep = std::max(creep, (opt[i].translation() - opt[15].translation()).norm());
  EXPECT_LT(creep, 0.02);
  EXPECT_TRUE(opt[0].isApprox(Pose3::Identity(), 1e-12));  // the first pose is fixed
  EXPECT_FALSE(OptimizePoseGraph(opt, {{0, 99, Pose3::Identity(), 1, 1}}).ok());
}

}  // namespace
}  // namespace movedepth
