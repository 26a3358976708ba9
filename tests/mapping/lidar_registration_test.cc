// Scan registration (PCL generalized ICP behind a torch- and PCL-free API).
#include "movedepth/mapping/lidar_registration.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

namespace movedepth {
namespace {

constexpr double kDeg = M_PI / 180;

// A street in the sensor frame of a velodyne (x forward, y left, z up, metres): the road 1.73 m
// below, facades 9 m to each side, parked cars as boxes and poles, all sampled with 2 cm noise.
std::vector<Eigen::Vector3d> Street(uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> noise(0, 0.02);
  std::vector<Eigen::Vector3d> pts;
  auto add = [&](const Eigen::Vector3d& p) {
    pts.push_back(p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  };
  for (int i = 0; i < 20000; ++i) add({-5 + 55 * u(rng), -9 + 18 * u(rng), -1.73});  // road
  for (int i = 0; i < 8000; ++i)
    add({-5 + 55 * u(rng), (i % 2 ? 9.0 : -9.0), -1.73 + 8 * u(rng)});  // facades
  for (int c = 0; c < 8; ++c) {  // parked cars: 4.2 x 1.8 x 1.5 m boxes, fronts and sides
    const double x0 = 2 + 6 * c, y0 = c % 2 ? 5.5 : -7.3;
    for (int i = 0; i < 600; ++i) {
      add({x0, y0 + 1.8 * u(rng), -1.73 + 1.5 * u(rng)});
      add({x0 + 4.2, y0 + 1.8 * u(rng), -1.73 + 1.5 * u(rng)});
      add({x0 + 4.2 * u(rng), c % 2 ? y0 : y0 + 1.8, -1.73 + 1.5 * u(rng)});
    }
  }
  for (int p = 0; p < 10; ++p) {  // poles
    const double x0 = 5 * p, y0 = p % 2 ? 7.5 : -7.8;
    for (int i = 0; i < 300; ++i) {
      const double a = 2 * M_PI * u(rng);
      add({x0 + 0.1 * std::cos(a), y0 + 0.1 * std::sin(a), -1.73 + 5 * u(rng)});
    }
  }
  return pts;
}

std::vector<Eigen::Vector3f> Seen(const std::vector<Eigen::Vector3d>& world,
                                  const Pose3& sensor_from_world) {
  std::vector<Eigen::Vector3f> out;
  for (const Eigen::Vector3d& p : world) {
    const Eigen::Vector3d q = sensor_from_world * p;
    if (q.x() > 0) out.push_back(q.cast<float>());  // KITTI's shared scans keep the front half
  }
  return out;
}

double AngleDeg(const Eigen::Matrix3d& r) { return Eigen::AngleAxisd(r).angle() / kDeg; }

// The second scan is taken 1.2 m further on, turned by 0.5 deg of yaw and 0.2 deg of pitch
// (the size of the bias `groundtruth --lidar-heading` measures). Started from a guess without
// the rotation and 0.2 m short, the registration recovers the motion, and with it the direction
// of travel, to a small fraction of that bias.
TEST(LidarRegistration, RecoversAKnownMotion) {
  const std::vector<Eigen::Vector3d> world = Street(5);
  Pose3 a_from_b = Pose3::Identity();
  a_from_b.linear() = (Eigen::AngleAxisd(0.5 * kDeg, Eigen::Vector3d::UnitZ()) *
                       Eigen::AngleAxisd(0.2 * kDeg, Eigen::Vector3d::UnitY()))
                          .toRotationMatrix();
  a_from_b.translation() = Eigen::Vector3d(1.2, 0.01, 0.005);
  const std::vector<Eigen::Vector3f> a = Seen(world, Pose3::Identity()),
                                     b = Seen(world, a_from_b.inverse());
  Pose3 guess = Pose3::Identity();
  guess.translation() = Eigen::Vector3d(1.0, 0, 0);
  auto r = RegisterScans(a, b, guess);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_TRUE(r->converged);
  EXPECT_GT(r->inlier_fraction, 0.8);
  EXPECT_LT(r->inlier_rms_m, 0.1);
  EXPECT_LT(AngleDeg(r->a_from_b.linear().transpose() * a_from_b.linear()), 0.05);
  EXPECT_LT((r->a_from_b.translation() - a_from_b.translation()).norm(), 0.02);
  const Eigen::Vector3d t = r->a_from_b.translation();
  EXPECT_NEAR(std::atan2(t.y(), t.x()), std::atan2(0.01, 1.2), 0.05 * kDeg);
  // From the identity the ICP is not told the motion at all; the street still pins it down.
  auto blind = RegisterScans(a, b, Pose3::Identity());
  ASSERT_TRUE(blind.ok());
  EXPECT_LT((blind->a_from_b.translation() - a_from_b.translation()).norm(), 0.05);
}

TEST(LidarRegistration, TooFewPointsIsAnErrorNamingTheScan) {
  const std::vector<Eigen::Vector3f> a = Seen(Street(7), Pose3::Identity());
  std::vector<Eigen::Vector3f> near;
  for (int i = 0; i < 500; ++i)
    near.push_back(Eigen::Vector3f(1.0f + 0.001f * i, 0, 0));  // all within 3 m
  auto r = RegisterScans(a, near, Pose3::Identity());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("the second scan has"), std::string::npos)
      << r.status().message();
  ScanRegistrationOptions bad;
  bad.voxel_m = 0;
  EXPECT_FALSE(RegisterScans(a, a, Pose3::Identity(), bad).ok());
}

}  // namespace
}  // namespace movedepth
