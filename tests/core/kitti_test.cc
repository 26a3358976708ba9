#include <gtest/gtest.h>

#include <fstream>

#include "core/kitti_fixtures.h"
#include "movedepth/core/kitti.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

TEST(KittiRawCalibration, ParsesAndComposes) {
  TempDir dir;
  testing::WriteRawCalibration(dir.path());
  auto calib = ReadKittiRawCalibration(dir.path());
  ASSERT_TRUE(calib.ok()) << calib.status().message();
  const Intrinsics k = calib->RectifiedIntrinsics(2);
  EXPECT_DOUBLE_EQ(k.fx, 700);
  EXPECT_DOUBLE_EQ(k.cy, 180);
  EXPECT_EQ(k.width, 1200);
  EXPECT_NEAR(BaselineFromProjection(calib->p_rect[2]).x(), 0.06, 1e-12);
  // A point 10 m ahead of the velodyne is ~9.73 m ahead of the camera.
  const Eigen::Vector3d x = calib->RectFromVelo(2) * Eigen::Vector3d(10, 0, 0);
  EXPECT_NEAR(x.z(), 9.73, 1e-12);
  EXPECT_NEAR(x.x(), 0.06, 1e-12);
  EXPECT_NEAR(x.y(), -0.08, 1e-12);
}

TEST(KittiRawCalibration, ErrorsNameFileLineAndKey) {
  TempDir dir;
  testing::WriteRawCalibration(dir.path());
  const std::string cam = dir / "calib_cam_to_cam.txt";
  std::string text;
  {
    std::ifstream in(cam);
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  // Truncated P_rect_02 (11 numbers).
  std::string truncated = text;
  truncated.replace(truncated.find("P_rect_02: 700 0 600 42 0 700 180 0 0 0 1 0"),
                    std::string("P_rect_02: 700 0 600 42 0 700 180 0 0 0 1 0").size(),
                    "P_rect_02: 700 0 600 42 0 700 180 0 0 0 1");
  WriteText(cam, truncated);
  auto c = ReadKittiRawCalibration(dir.path());
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find(cam + ":"), std::string::npos) << c.status().message();
  EXPECT_NE(c.status().message().find("key 'P_rect_02' has 11 numbers, expected 12"),
            std::string::npos) << c.status().message();
  // Non-numeric.
  std::string bad = text;
  bad.replace(bad.find("R_rect_00: 1 0 0"), 16, "R_rect_00: 1 O 0");
  WriteText(cam, bad);
  c = ReadKittiRawCalibration(dir.path());
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("key 'R_rect_00': 'O' is not a finite number"),
            std::string::npos) << c.status().message();
  // A line without a key.
  WriteText(cam, text + "garbage line\n");
  c = ReadKittiRawCalibration(dir.path());
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("expected 'KEY: values'"), std::string::npos);
  // Missing file.
  WriteText(cam, text);
  std::filesystem::remove(dir / "calib_velo_to_cam.txt");
  c = ReadKittiRawCalibration(dir.path());
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), StatusCode::kNotFound);
  EXPECT_NE(c.status().message().find("calib_velo_to_cam.txt"), std::string::npos);
}

TEST(Velodyne, ProjectionConventionsAndNearestWins) {
  TempDir dir;
  testing::WriteRawCalibration(dir.path());
  const KittiRawCalibration calib = ReadKittiRawCalibration(dir.path()).value();
  // Straight ahead at 10 m and, on the same ray, 20 m: the nearer must win. One point behind.
  std::vector<Eigen::Vector4f> scan = {{10, 0, 0, 0.5}, {20, 0, 0, 0.5}, {-5, 0, 0, 0.5}};
  const cv::Size size(1200, 360);
  cv::Mat published = VelodyneToDepthMap(scan, calib, 2, size);
  // Pixel: u = 700 * 0.06 / 9.73 + 600 = 604.3 -> 604 - 1; v = 700 * -0.08 / 9.73 + 180 = 174.2 -> 173.
  EXPECT_FLOAT_EQ(published.at<float>(173, 603), 10.0f);
  EXPECT_EQ(cv::countNonZero(published), 2);  // the 20 m point lands on another (rounded) pixel
  VelodyneDepthOptions z;
  z.convention = GtDepthConvention::kCameraZ;
  z.published_pixel_offset = false;
  cv::Mat camz = VelodyneToDepthMap(scan, calib, 2, size, z);
  EXPECT_NEAR(camz.at<float>(174, 604), 9.73f, 1e-5);
  // Two points on exactly the same pixel: the nearer wins regardless of order.
  std::vector<Eigen::Vector4f> same = {{20, 0, 0, 0}, {10, 0, 0, 0}};
  const Eigen::Vector3d dir_ray = calib.RectFromVelo(2).inverse() *
                                  (Eigen::Vector3d(0.06, -0.08, 9.73) * (20.27 / 9.73));
  same[0] = Eigen::Vector4f(dir_ray.x(), dir_ray.y(), dir_ray.z(), 0);
  cv::Mat d = VelodyneToDepthMap(same, calib, 2, size);
  double mn, mx;
  cv::minMaxLoc(d, &mn, &mx);
  EXPECT_FLOAT_EQ(static_cast<float>(mx), 10.0f);
  EXPECT_EQ(cv::countNonZero(d), 1);
}

TEST(Velodyne, ScanFileSizeIsChecked) {
  TempDir dir;
  std::ofstream(dir / "s.bin", std::ios::binary).write("0123456789", 10);
  auto s = ReadVelodyneScan(dir / "s.bin");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("not a multiple of 16"), std::string::npos);
}

TEST(Oxts, StraightDriveEastGivesForwardMotion) {
  TempDir dir;
  testing::WriteRawCalibration(dir.path());
  const KittiRawCalibration calib = ReadKittiRawCalibration(dir.path()).value();
  std::vector<OxtsRecord> recs;
  for (int i = 0; i < 11; ++i) {
    WriteText(dir / "o.txt", testing::OxtsLine(49.0, 8.4 + i * 1e-4, 0.0, 7.3));
    auto r = ReadOxtsRecord(dir / "o.txt");
    ASSERT_TRUE(r.ok()) << r.status().message();
    recs.push_back(*r);
  }
  const auto imu = OxtsToImu0FromImu(recs);
  // 1e-4 degrees of longitude at 49 N, Mercator with the scale cos(49 deg).
  const double step = std::cos(49.0 * M_PI / 180) * 1e-4 * M_PI * 6378137.0 / 180.0;
  EXPECT_NEAR(imu.back().translation().x(), 10 * step, 1e-6);
  EXPECT_NEAR(imu.back().translation().y(), 0, 1e-6);
  const auto cam = OxtsToWorldFromCam(recs, calib, 2);
  EXPECT_TRUE(cam.front().isApprox(Pose3::Identity(), 1e-12));
  // Driving east (yaw 0 = IMU x) is camera +z.
  EXPECT_NEAR(cam.back().translation().z(), 10 * step, 1e-6);
  EXPECT_NEAR(cam.back().translation().x(), 0, 1e-6);
  EXPECT_DOUBLE_EQ(recs[3].vf(), 7.3);
  WriteText(dir / "o.txt", "49 8.4 100\n");
  auto bad = ReadOxtsRecord(dir / "o.txt");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find(":1: 3 numbers, expected 30"), std::string::npos);
}

TEST(OdometryCalibration, ParsesAndRejectsTruncated) {
  TempDir dir;
  WriteText(dir / "calib.txt",
            "P0: 700 0 600 0 0 700 180 0 0 0 1 0\nP1: 700 0 600 -378 0 700 180 0 0 0 1 0\n"
            "P2: 700 0 600 42 0 700 180 0.2 0 0 1 0.003\nP3: 700 0 600 -340 0 700 180 2 0 0 1 0.003\n"
            "Tr: 0 -1 0 0 0 0 -1 -0.08 1 0 0 -0.27\n");
  auto c = ReadKittiOdometryCalibration(dir / "calib.txt");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_NEAR(c->CamFromCam0(2).translation().x(), (42 - 600 * 0.003) / 700.0, 1e-12);
  EXPECT_NEAR(c->CamFromCam0(2).translation().z(), 0.003, 1e-12);
  WriteText(dir / "calib.txt", "P0: 700 0 600 0 0 700 180 0\n");
  auto bad = ReadKittiOdometryCalibration(dir / "calib.txt");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("calib.txt:1: key 'P0' has 8 numbers, expected 12"),
            std::string::npos) << bad.status().message();
}

TEST(SplitFile, ReadsAndRejects) {
  TempDir dir;
  WriteText(dir / "s.txt", "2011_09_26/2011_09_26_drive_0002_sync 69 l\n\n2011_09_26/x 5 r\n");
  auto s = ReadSplitFile(dir / "s.txt");
  ASSERT_TRUE(s.ok()) << s.status().message();
  ASSERT_EQ(s->size(), 2u);
  EXPECT_EQ((*s)[0].frame, 69);
  EXPECT_EQ((*s)[0].camera(), 2);
  EXPECT_EQ((*s)[1].camera(), 3);
  WriteText(dir / "s.txt", "2011_09_26/x 5 r\n2011_09_26/x five l\n");
  auto bad = ReadSplitFile(dir / "s.txt");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("s.txt:2: expected 'folder frame side'"), std::string::npos);
  WriteText(dir / "s.txt", "2011_09_26/x 5 q\n");
  EXPECT_FALSE(ReadSplitFile(dir / "s.txt").ok());
}

}  // namespace
}  // namespace movedepth

namespace movedepth {
namespace {

// Found by tests/fuzz (kitti_calibration): an S_rect of 1.3e10 was cast to int (undefined).
TEST(KittiRawCalibration, HugeImageSizeIsAnError) {
  testing::TempDir dir;
  testing::WriteRawCalibration(dir.path());
  const std::string cam = dir / "calib_cam_to_cam.txt";
  std::ifstream in(cam);
  std::string text(std::istreambuf_iterator<char>(in), {});
  const size_t at = text.find("S_rect_02:");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, text.find('\n', at) - at, "S_rect_02: 1.3242e+10 375");
  testing::WriteText(cam, text);
  Result<KittiRawCalibration> c = ReadKittiRawCalibration(dir.path());
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("S_rect_02' is not a positive integer size"), std::string::npos)
      << c.status().message();
}

}  // namespace
}  // namespace movedepth
