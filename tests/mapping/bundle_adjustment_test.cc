// Bundle adjustment (mapping/src/bundle_adjustment.h): a synthetic street with known poses and
// points is recovered from noisy initial values; stops share one pose; gross outliers do not pull
// the solution; triangulation refuses what it cannot determine.
#include "mapping/src/bundle_adjustment.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

namespace movedepth {
namespace {

double AngleDeg(const Pose3& a, const Pose3& b) {
  return RotationAngleRad(Pose3(a.linear().transpose() * b.linear())) * 180 / M_PI;
}

double step_length() { return std::hypot(0.02, 1.2); }  // the scene's step

// Eight frames driving forward 1.2 m a step while turning 1.5 deg a step (camera x right, y down,
// z forward), 400 points on both sides of a street and ahead, seen at KITTI's resolution.
struct Scene {
  BaCamera k{718.856, 718.856, 607.19, 185.22};
  std::vector<Pose3> world_from_cam;
  std::vector<Eigen::Vector3d> points;
  std::vector<BaObservation> observations;
  std::vector<BaStepPrior> steps;
};

Scene MakeScene(double pixel_noise, uint32_t seed, std::vector<int> stops = {}) {
  Scene s;
  std::mt19937 rng(seed);
  Pose3 w = Pose3::Identity();
  for (int i = 0; i < 8; ++i) {
    const bool stop = std::find(stops.begin(), stops.end(), i) != stops.end();
    if (i > 0 && !stop) {
      Pose3 step = Pose3::Identity();
      step.linear() = Eigen::AngleAxisd(1.5 * M_PI / 180, Eigen::Vector3d::UnitY()).matrix();
      step.translation() = Eigen::Vector3d(0.02, 0.0, 1.2);
      w = w * step;
    }
    if (i > 0) s.steps.push_back({i - 1, i, stop ? 0.0 : step_length(), 0.01});
    s.world_from_cam.push_back(w);
  }
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> noise(0, pixel_noise);
  while (s.points.size() < 400) {
    const double side = u(rng) < 0.5 ? -1 : 1;
    Eigen::Vector3d x(side * (4 + 6 * u(rng)), -3 + 4.5 * u(rng), 5 + 40 * u(rng));
    if (u(rng) < 0.2) x.x() = -8 + 16 * u(rng), x.z() = 45 + 30 * u(rng);  // ahead
    std::vector<BaObservation> obs;
    for (int f = 0; f < 8; ++f) {
      const Pose3& wf = s.world_from_cam[f];
      const Eigen::Vector3d p = wf.linear().transpose() * (x - wf.translation());
      if (p.z() < 1) continue;
      const Eigen::Vector2d px(s.k.fx * p.x() / p.z() + s.k.cx + noise(rng), s.k.fy * p.y() / p.z() + s.k.cy + noise(rng));
      if (px.x() < 0 || px.y() < 0 || px.x() > 1241 || px.y() > 374) continue;
      obs.push_back({f, static_cast<int>(s.points.size()), px});
    }
    if (obs.size() < 3) continue;
    s.points.push_back(x);
    s.observations.insert(s.observations.end(), obs.begin(), obs.end());
  }
  return s;
}

BundleAdjustmentProblem Perturbed(const Scene& s, uint32_t seed, double rot_deg, double trans_m, double point_m) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 1);
  BundleAdjustmentProblem p;
  p.camera = s.k;
  p.world_from_cam = s.world_from_cam;
  p.fixed.assign(s.world_from_cam.size(), false);
  p.fixed[0] = true;
  for (size_t i = 1; i < p.world_from_cam.size(); ++i) {
    const Eigen::Vector3d axis(n(rng), n(rng), n(rng));
    p.world_from_cam[i].linear() =
        p.world_from_cam[i].linear() * Eigen::AngleAxisd(rot_deg * M_PI / 180, axis.normalized()).matrix();
    p.world_from_cam[i].translation() += trans_m * Eigen::Vector3d(n(rng), n(rng), n(rng));
  }
  for (const Eigen::Vector3d& x : s.points) p.points.push_back(x + point_m * Eigen::Vector3d(n(rng), n(rng), n(rng)));
  p.observations = s.observations;
  p.steps = s.steps;
  return p;
}

void ExpectRecovered(const Scene& s, const BundleAdjustmentProblem& p, double max_deg, double max_m) {
  for (size_t i = 0; i < s.world_from_cam.size(); ++i) {
    EXPECT_LT(AngleDeg(s.world_from_cam[i], p.world_from_cam[i]), max_deg) << "frame " << i;
    EXPECT_LT((s.world_from_cam[i].translation() - p.world_from_cam[i].translation()).norm(), max_m) << "frame " << i;
  }
}

TEST(BundleAdjustment, RecoversPosesAndPointsFromNoisyInitialValues) {
  const Scene s = MakeScene(0.3, 1);
  BundleAdjustmentProblem p = Perturbed(s, 2, 1.0, 0.15, 0.5);
  double before_deg = 0, before_m = 0;
  for (size_t i = 1; i < s.world_from_cam.size(); ++i) {
    before_deg = std::max(before_deg, AngleDeg(s.world_from_cam[i], p.world_from_cam[i]));
    before_m = std::max(before_m, (s.world_from_cam[i].translation() - p.world_from_cam[i].translation()).norm());
  }
  auto r = SolveBundleAdjustment({}, &p);
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_TRUE(r->usable);
  std::printf("before: %.3f deg %.3f m, rms %.2f px; after: rms %.3f px, %d iterations\n", before_deg, before_m,
              r->initial_rms_px, r->final_rms_px, r->iterations);
  EXPECT_GT(before_deg, 0.8);
  EXPECT_LT(r->final_rms_px, 0.5);
  ExpectRecovered(s, p, 0.02, 0.02);
  std::vector<double> err;
  for (size_t i = 0; i < s.points.size(); ++i) err.push_back((s.points[i] - p.points[i]).norm() / s.points[i].z());
  std::nth_element(err.begin(), err.begin() + err.size() / 2, err.end());
  EXPECT_LT(err[err.size() / 2], 0.01);  // median point error below 1 % of its depth
}

double WorstAngleDeg(const Scene& s, const BundleAdjustmentProblem& p) {
  double worst = 0;
  for (size_t i = 0; i < s.world_from_cam.size(); ++i) worst = std::max(worst, AngleDeg(s.world_from_cam[i], p.world_from_cam[i]));
  return worst;
}

TEST(BundleAdjustment, GrossOutliersDoNotPullThePoses) {
  const Scene s = MakeScene(0.3, 3);
  BundleAdjustmentProblem p = Perturbed(s, 4, 0.5, 0.1, 0.3);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-40, 40);
  for (size_t i = 0; i < p.observations.size(); i += 10) p.observations[i].px += Eigen::Vector2d(u(rng), u(rng));
  BundleAdjustmentProblem plain = p;
  BundleAdjustmentOptions least_squares;
  least_squares.huber_px = 1e6;
  auto r = SolveBundleAdjustment({}, &p);
  ASSERT_TRUE(r.ok() && r->usable);
  ASSERT_TRUE(SolveBundleAdjustment(least_squares, &plain).value().usable);
  std::printf("10 %% gross outliers: worst rotation error %.4f deg robust, %.4f deg least squares\n",
              WorstAngleDeg(s, p), WorstAngleDeg(s, plain));
  ExpectRecovered(s, p, 0.06, 0.03);
  EXPECT_LT(3 * WorstAngleDeg(s, p), WorstAngleDeg(s, plain));
}

TEST(BundleAdjustment, AStopSharesOnePoseAndCannotDrift) {
  const Scene s = MakeScene(0.3, 6, {4, 5});
  BundleAdjustmentProblem p = Perturbed(s, 7, 0.5, 0.1, 0.3);
  p.shares_pose_with.assign(8, -1);
  p.shares_pose_with[4] = 3;
  p.shares_pose_with[5] = 4;
  auto r = SolveBundleAdjustment({}, &p);
  ASSERT_TRUE(r.ok() && r->usable);
  EXPECT_EQ((p.world_from_cam[5].translation() - p.world_from_cam[3].translation()).norm(), 0.0);
  EXPECT_EQ(AngleDeg(p.world_from_cam[5], p.world_from_cam[3]), 0.0);
  ExpectRecovered(s, p, 0.03, 0.03);
}

TEST(BundleAdjustment, WithoutStepPriorsTheScaleIsFreeWithThemMetric) {
  const Scene s = MakeScene(0.3, 8);
  BundleAdjustmentProblem p = Perturbed(s, 9, 0.3, 0.0, 0.0);
  // Start at 80 % scale: poses and points shrunk about frame 0.
  for (Pose3& w : p.world_from_cam) w.translation() *= 0.8;
  for (Eigen::Vector3d& x : p.points) x *= 0.8;
  BundleAdjustmentProblem free = p;
  free.steps.clear();
  ASSERT_TRUE(SolveBundleAdjustment({}, &free).value().usable);
  ASSERT_TRUE(SolveBundleAdjustment({}, &p).value().usable);
  const double end_true = s.world_from_cam[7].translation().norm();
  EXPECT_NEAR(p.world_from_cam[7].translation().norm() / end_true, 1.0, 0.01);
  EXPECT_LT(free.world_from_cam[7].translation().norm() / end_true, 0.9);  // nothing fixes the scale
}

TEST(BundleAdjustment, TriangulationRefusesWhatItCannotDetermine) {
  const Scene s = MakeScene(0.0, 10);
  // A point seen from frames 0 and 7 is recovered exactly.
  int checked = 0;
  for (size_t i = 0; i < s.points.size() && checked < 20; ++i) {
    std::vector<BaObservation> obs;
    for (const BaObservation& o : s.observations) if (o.point == static_cast<int>(i)) obs.push_back(o);
    Eigen::Vector3d x;
    ASSERT_TRUE(TriangulatePoint(s.k, s.world_from_cam, obs, 0.5, 1.0, &x)) << i;
    EXPECT_LT((x - s.points[i]).norm(), 1e-6 * s.points[i].norm() + 1e-6);
    ++checked;
  }
  // The same pixel from one place twice (a stop): no depth.
  const BaObservation a{0, 0, {600, 180}}, b{1, 0, {600, 180}};
  std::vector<Pose3> same(2, Pose3::Identity());
  Eigen::Vector3d x;
  EXPECT_FALSE(TriangulatePoint(s.k, same, {a, b}, 0.5, 1.0, &x));
  // Rays that only meet behind the cameras.
  std::vector<Pose3> apart(2, Pose3::Identity());
  apart[1].translation() = Eigen::Vector3d(1, 0, 0);
  EXPECT_FALSE(TriangulatePoint(s.k, apart, {{0, 0, {500, 185}}, {1, 0, {700, 185}}}, 0.5, 1.0, &x));
  EXPECT_FALSE(TriangulatePoint(s.k, apart, {a}, 0.5, 1.0, &x));  // one observation
}

TEST(BundleAdjustment, BadProblemsAreErrors) {
  BundleAdjustmentProblem p;
  p.world_from_cam.assign(2, Pose3::Identity());
  p.fixed = {true, true};
  p.points = {Eigen::Vector3d(0, 0, 10)};
  p.observations = {{0, 0, {0, 0}}, {1, 0, {0, 0}}};
  EXPECT_FALSE(SolveBundleAdjustment({}, &p).ok());  // no free pose
  p.fixed = {true, false};
  p.observations.push_back({2, 0, {0, 0}});
  EXPECT_FALSE(SolveBundleAdjustment({}, &p).ok());  // frame 2 does not exist
  p.observations.pop_back();
  p.shares_pose_with = {1, -1};
  EXPECT_FALSE(SolveBundleAdjustment({}, &p).ok());  // shares a later pose
}

}  // namespace
}  // namespace movedepth
