#include <gtest/gtest.h>

#include <cmath>

#include "movedepth/viz/map_video.h"
#include "movedepth/viz/renderer.h"

namespace movedepth {
namespace {

Intrinsics Kitti640() { return {0.58 * 640, 1.92 * 192, 319.5, 95.5, 640, 192}; }

Mesh Quad(const Eigen::Vector3f& c, const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  Mesh m;
  m.positions = {c - a - b, c + a - b, c + a + b, c - a + b};
  m.uvs = {{0, 0}, {8, 0}, {8, 8}, {0, 8}};
  m.indices = {0, 1, 2, 0, 2, 3};
  return m;
}

cv::Mat Checker() {
  cv::Mat t(64, 64, CV_8UC3);
  for (int r = 0; r < 64; ++r)
    for (int c = 0; c < 64; ++c)
      t.at<cv::Vec3b>(r, c) = ((r / 8 + c / 8) % 2) ? cv::Vec3b(230, 200, 40) : cv::Vec3b(20, 60, 200);
  return t;
}

class RendererTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto r = CreateOsmesaRenderer();
    ASSERT_TRUE(r.ok()) << r.status().message();
    renderer_ = std::move(r).value();
  }
  std::unique_ptr<Renderer> renderer_;
};

// A tilted plane at a known distance: read-back depth equals the analytic ray-plane depth.
TEST_F(RendererTest, TiltedPlaneDepthMatchesAnalyticEverywhere) {
  const Intrinsics k = Kitti640();
  const Eigen::Vector3d p0(0.3, -0.2, 12.0);
  const Eigen::Vector3d n = Eigen::Vector3d(0.25, -0.35, -1.0).normalized();
  // Two in-plane axes, long enough to cover the whole view.
  const Eigen::Vector3d a = n.cross(Eigen::Vector3d::UnitY()).normalized() * 200.0;
  const Eigen::Vector3d b = n.cross(a).normalized() * 200.0;
  auto tex = renderer_->AddTexture(Checker());
  ASSERT_TRUE(tex.ok());
  ASSERT_TRUE(renderer_->AddMesh(Quad(p0.cast<float>(), a.cast<float>(), b.cast<float>()), *tex).ok());
  RenderCamera cam;
  cam.intrinsics = k;
  cam.far_m = 5000;
  auto out = renderer_->Render(cam);
  ASSERT_TRUE(out.ok()) << out.status().message();
  double worst = 0;
  int covered = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d ray((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
      const double z = n.dot(p0) / n.dot(ray);
      if (!(z > cam.near_m && z < cam.far_m)) continue;
      const float got = out->depth_m.at<float>(v, u);
      ASSERT_GT(got, 0) << u << "," << v;
      worst = std::max(worst, std::abs(got - z) / z);
      ++covered;
    }
  }
  EXPECT_EQ(covered, k.width * k.height);
  EXPECT_LT(worst, 1e-3);
  std::printf("tilted plane: max relative depth error %.2e over %d pixels\n", worst, covered);
  EXPECT_EQ(out->object_id.at<int>(96, 320), 0);
}

// Pixel centres: a point projecting to (u, v) = (100, 50) lights exactly that pixel.
TEST_F(RendererTest, PointLandsOnItsPixelCentre) {
  const Intrinsics k = Kitti640();
  const double z = 7.0;
  const Eigen::Vector3d x = k.Unproject(100, 50, z);
  ASSERT_TRUE(renderer_->AddPoints({x.cast<float>()}, {cv::Vec3b(255, 255, 255)}, 1.0f).ok());
  RenderCamera cam;
  cam.intrinsics = k;
  auto out = renderer_->Render(cam);
  ASSERT_TRUE(out.ok()) << out.status().message();
  cv::Mat lit;
  cv::extractChannel(out->color, lit, 0);
  ASSERT_EQ(cv::countNonZero(lit), 1);
  EXPECT_EQ(out->color.at<cv::Vec3b>(50, 100), cv::Vec3b(255, 255, 255));
  EXPECT_NEAR(out->depth_m.at<float>(50, 100), z, 1e-5);
  EXPECT_EQ(out->object_id.at<int>(50, 100), -1);
  EXPECT_EQ(out->depth_m.at<float>(0, 0), 0.0f);  // background
}

TEST_F(RendererTest, DeterministicAndPosesMoveMeshes) {
  auto tex = renderer_->AddTexture(Checker());
  ASSERT_TRUE(tex.ok());
  auto id = renderer_->AddMesh(Quad({0, 0, 10}, {3, 0, 0}, {0, 2, 0}), *tex);
  ASSERT_TRUE(id.ok());
  RenderCamera cam;
  cam.intrinsics = Kitti640();
  auto a = renderer_->Render(cam);
  auto b = renderer_->Render(cam);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(cv::norm(a->color, b->color, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a->depth_m, b->depth_m, cv::NORM_INF), 0);
  Pose3 moved = Pose3::Identity();
  moved.translation() = Eigen::Vector3d(0, 0, 5);
  ASSERT_TRUE(renderer_->SetMeshPose(*id, moved).ok());
  auto c = renderer_->Render(cam);
  ASSERT_TRUE(c.ok());
  EXPECT_NEAR(c->depth_m.at<float>(96, 320), 15.0f, 1e-4);
  ASSERT_TRUE(renderer_->SetMeshVisible(*id, false).ok());
  auto d = renderer_->Render(cam);
  EXPECT_EQ(d->depth_m.at<float>(96, 320), 0.0f);
  EXPECT_FALSE(renderer_->SetMeshPose(99, moved).ok());
  EXPECT_FALSE(renderer_->AddMesh(Quad({0, 0, 1}, {1, 0, 0}, {0, 1, 0}), 5).ok());
}

TEST_F(RendererTest, PolylineIsDrawn) {
  const Intrinsics k = Kitti640();
  ASSERT_TRUE(renderer_->AddPolyline({k.Unproject(10, 100, 5).cast<float>(),
                                      k.Unproject(600, 100, 5).cast<float>()},
                                     cv::Vec3b(0, 255, 0), 3.0f).ok());
  RenderCamera cam;
  cam.intrinsics = k;
  auto out = renderer_->Render(cam);
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(out->color.at<cv::Vec3b>(100, 300), cv::Vec3b(0, 255, 0));
  EXPECT_EQ(out->color.at<cv::Vec3b>(110, 300), cv::Vec3b(0, 0, 0));
}

TEST(MapVideo, CameraAndColourNamesRoundTripAndBadNamesListTheChoices) {
  for (MapCamera c : {MapCamera::kFollow, MapCamera::kBirdseye, MapCamera::kOrbit}) {
    EXPECT_EQ(ParseMapCamera(MapCameraName(c)).value(), c);
  }
  for (MapColor c : {MapColor::kRgb, MapColor::kHeight, MapColor::kDepth, MapColor::kUncertainty}) {
    EXPECT_EQ(ParseMapColor(MapColorName(c)).value(), c);
  }
  Result<MapCamera> bad = ParseMapCamera("drone");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().message(), "--camera: 'drone' is not one of follow, birdseye, orbit");
  EXPECT_FALSE(ParseMapColor("RGB").ok());
}

}  // namespace
}  // namespace movedepth
