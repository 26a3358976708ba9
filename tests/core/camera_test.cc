#include <gtest/gtest.h>

#include "movedepth/core/camera.h"
#include "movedepth/core/model_profile.h"
#include "movedepth/core/pose.h"

namespace movedepth {
namespace {

Intrinsics KittiLike() { return {721.5377, 721.5377, 609.5593, 172.854, 1242, 375}; }

TEST(Intrinsics, ResizeTo640x192FollowsPixelCentres) {
  const Intrinsics k = KittiLike();
  const Intrinsics r = k.Resized(640, 192);
  const double sx = 640.0 / 1242, sy = 192.0 / 375;
  EXPECT_DOUBLE_EQ(r.fx, k.fx * sx);
  EXPECT_DOUBLE_EQ(r.fy, k.fy * sy);
  EXPECT_DOUBLE_EQ(r.cx, (k.cx + 0.5) * sx - 0.5);
  EXPECT_DOUBLE_EQ(r.cy, (k.cy + 0.5) * sy - 0.5);
  EXPECT_EQ(r.width, 640);
  EXPECT_EQ(r.height, 192);
  // Property: a 3-D point lands where the resize maps its original pixel.
  for (const Eigen::Vector3d& x : {Eigen::Vector3d(1, 0.5, 10), Eigen::Vector3d(-4, 1.6, 7),
                                  Eigen::Vector3d(12, -2, 60)}) {
    const Eigen::Vector2d a = k.Project(x), b = r.Project(x);
    EXPECT_NEAR(b.x(), (a.x() + 0.5) * sx - 0.5, 1e-9);
    EXPECT_NEAR(b.y(), (a.y() + 0.5) * sy - 0.5, 1e-9);
  }
  // The image corners map to the image corners.
  EXPECT_NEAR(((-0.5 - k.cx) / k.fx) * r.fx + r.cx, -0.5, 1e-9);
  EXPECT_NEAR(((1241.5 - k.cx) / k.fx) * r.fx + r.cx, 639.5, 1e-9);
}

TEST(Intrinsics, ResizeRoundTripAndCrop) {
  const Intrinsics k = KittiLike();
  const Intrinsics back = k.Resized(640, 192).Resized(1242, 375);
  EXPECT_NEAR(back.fx, k.fx, 1e-9);
  EXPECT_NEAR(back.cx, k.cx, 1e-9);
  EXPECT_NEAR(back.cy, k.cy, 1e-9);
  const Intrinsics c = k.Cropped(10, 20, 1200, 300);
  EXPECT_DOUBLE_EQ(c.cx, k.cx - 10);
  EXPECT_DOUBLE_EQ(c.cy, k.cy - 20);
  EXPECT_EQ(c.width, 1200);
  const Eigen::Vector3d x(2, 1, 15);
  EXPECT_NEAR(c.Project(x).x(), k.Project(x).x() - 10, 1e-9);
}

TEST(Intrinsics, ValidateRejectsBadValues) {
  EXPECT_TRUE(KittiLike().Validate().ok());
  Intrinsics bad = KittiLike();
  bad.fx = 0;
  EXPECT_FALSE(bad.Validate().ok());
  bad = KittiLike();
  bad.height = 0;
  EXPECT_FALSE(bad.Validate().ok());
}

// Property: back-project a pixel at a known depth, move it by a known pose, project: the warp
// with the inverse pose and the warped depth brings it back to the same pixel.
TEST(Geometry, WarpWithKnownPoseAndDepthLinesUp) {
  const Intrinsics k = KittiLike().Resized(640, 192);
  Pose3 b_from_a = Pose3::Identity();
  b_from_a.linear() = Eigen::AngleAxisd(0.05, Eigen::Vector3d(0.1, 1, 0.05).normalized()).matrix();
  b_from_a.translation() = Eigen::Vector3d(0.2, -0.05, -1.1);
  for (double u : {10.0, 320.0, 600.5}) {
    for (double v : {5.0, 96.0, 180.25}) {
      const double z = 4.0 + u / 100.0;
      const Eigen::Vector3d x_in_b = b_from_a * k.Unproject(u, v, z);
      const Eigen::Vector2d uv_b = k.Project(x_in_b);
      const Eigen::Vector3d x_in_a = b_from_a.inverse() * k.Unproject(uv_b.x(), uv_b.y(), x_in_b.z());
      const Eigen::Vector2d uv_a = k.Project(x_in_a);
      EXPECT_NEAR(uv_a.x(), u, 1e-9);
      EXPECT_NEAR(uv_a.y(), v, 1e-9);
      EXPECT_NEAR(x_in_a.z(), z, 1e-9);
    }
  }
}

TEST(Pose, KittiRowsAndOrthonormalization) {
  std::array<double, 12> v = {0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3};
  const Pose3 p = PoseFromKitti12(v);
  EXPECT_EQ(PoseToKitti12(p), v);
  EXPECT_NEAR((p * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(1, 3, 3)).norm(), 0, 1e-12);
  Eigen::Matrix4d noisy = p.matrix();
  noisy(0, 0) += 1e-4;
  const Pose3 o = Orthonormalized(noisy);
  EXPECT_NEAR((o.linear() * o.linear().transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
  EXPECT_NEAR(RotationAngleRad(p), M_PI / 2, 1e-12);
}

TEST(NetworkIntrinsics, PixelCentreRuleFollowsCvResize) {
  const Intrinsics k{721.5, 721.5, 609.6, 172.9, 1242, 375};
  const Intrinsics r = ResizedIntrinsics(k, 320, 96, IntrinsicsRule::kPixelCentre);
  const double sx = 320.0 / 1242, sy = 96.0 / 375;
  EXPECT_NEAR(r.fx, k.fx * sx, 1e-12);
  EXPECT_NEAR(r.cx, (k.cx + 0.5) * sx - 0.5, 1e-12);
  EXPECT_NEAR(r.cy, (k.cy + 0.5) * sy - 0.5, 1e-12);
  EXPECT_EQ(r.width, 320);
  // A point projects to the same continuous position of the resized image.
  const Eigen::Vector3d x(2.0, -0.5, 10.0);
  const Eigen::Vector2d uv = k.Project(x), uv_r = r.Project(x);
  EXPECT_NEAR(uv_r.x(), (uv.x() + 0.5) * sx - 0.5, 1e-9);
  EXPECT_NEAR(uv_r.y(), (uv.y() + 0.5) * sy - 0.5, 1e-9);
}

TEST(NetworkIntrinsics, LegacyRuleScalesWithoutTheHalfPixel) {
  const Intrinsics k{721.5, 721.5, 609.6, 172.9, 1242, 375};
  const Intrinsics r = ResizedIntrinsics(k, 640, 192, IntrinsicsRule::kLegacyScaling);
  EXPECT_NEAR(r.fx, 721.5 / 1242 * 640, 1e-12);
  EXPECT_NEAR(r.cx, 609.6 / 1242 * 640, 1e-12);
  EXPECT_NEAR(r.cy, 172.9 / 375 * 192, 1e-12);
}

TEST(NetworkIntrinsics, FlipMirrorsProjectionsAndIsAnInvolution) {
  const Intrinsics k{200, 210, 150.2, 48.7, 320, 96};
  for (IntrinsicsRule rule : {IntrinsicsRule::kPixelCentre, IntrinsicsRule::kLegacyScaling}) {
    const Intrinsics f = FlippedIntrinsics(k, rule);
    const Intrinsics ff = FlippedIntrinsics(f, rule);
    EXPECT_NEAR(ff.cx, k.cx, 1e-12);
    // A point mirrored in x lands on the mirrored column: u' = W - 1 - u (pixel centres).
    const Eigen::Vector3d x(1.5, 0.3, 8.0), xm(-1.5, 0.3, 8.0);
    const double mirrored = (rule == IntrinsicsRule::kPixelCentre ? k.width - 1 : k.width) - k.Project(x).x();
    EXPECT_NEAR(f.Project(xm).x(), mirrored, 1e-9);
  }
}

TEST(NetworkIntrinsics, ProfilesPickTheirRule) {
  const Intrinsics k{721.5, 721.5, 609.6, 172.9, 1242, 375};
  const ModelProfile lite = BuiltinModelProfile("lite").value();
  const ModelProfile official = BuiltinModelProfile("official").value();
  EXPECT_EQ(ProfileIntrinsicsRule(lite), IntrinsicsRule::kPixelCentre);
  EXPECT_EQ(ProfileIntrinsicsRule(official), IntrinsicsRule::kLegacyScaling);
  const Intrinsics n = NetworkIntrinsics(k, lite);
  EXPECT_EQ(n.width, lite.width);
  const Intrinsics q = CostVolumeIntrinsics(k, lite);
  EXPECT_EQ(q.width, lite.width / 4);
  EXPECT_NEAR(q.cx, (k.cx + 0.5) * (lite.width / 4.0) / k.width - 0.5, 1e-9);
  const Intrinsics qo = CostVolumeIntrinsics(k, official);
  EXPECT_NEAR(qo.fx, k.fx / k.width * (official.width / 4), 1e-9);
}

}  // namespace
}  // namespace movedepth
