// Tests on the real KITTI raw drive in ../shared/data (skipped where it is absent).
#include <gtest/gtest.h>

#include <numeric>

#include "movedepth/core/file_util.h"
#include "movedepth/core/sources.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::KittiDriveDir;
using testing::SharedDataDir;

class RealKitti : public ::testing::Test {
 protected:
  void SetUp() override {
    MOVEDEPTH_REQUIRE_SHARED_DATA();
    auto src = KittiRawSource::Open(KittiDriveDir(), 2);
    ASSERT_TRUE(src.ok()) << src.status().message();
    source_ = std::move(src).value();
  }
  std::unique_ptr<KittiRawSource> source_;
};

TEST_F(RealKitti, FramesInOrderWithRealTimestamps) {
  ASSERT_EQ(source_->NumFrames(), 144);
  double prev = -1;
  std::vector<double> steps;
  for (int i = 0; i < source_->NumFrames(); ++i) {
    const ImageEntry& e = source_->images()[i];
    char name[32];
    std::snprintf(name, sizeof(name), "%010d.png", i);
    EXPECT_NE(e.path.find(name), std::string::npos);
    if (prev >= 0) steps.push_back(e.timestamp_s - prev);
    prev = e.timestamp_s;
  }
  const double mean = std::accumulate(steps.begin(), steps.end(), 0.0) / steps.size();
  EXPECT_NEAR(mean, 0.1036, 0.0005);  // not 0.1 s
  EXPECT_NEAR(source_->images()[1].timestamp_s - source_->images()[0].timestamp_s,
              0.272099072 - 0.168593664, 1e-6);
  auto f = source_->Read(143);
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->image.cols, 1242);
  EXPECT_EQ(f->image.rows, 375);
  EXPECT_EQ(f->image.type(), CV_8UC3);
}

TEST_F(RealKitti, CalibrationParsedExactly) {
  const KittiRawCalibration& c = source_->calibration();
  // calib_cam_to_cam.txt P_rect_02 and S_rect_02, R_rect_00.
  const double p2[12] = {7.215377e+02, 0, 6.095593e+02, 4.485728e+01, 0, 7.215377e+02,
                         1.728540e+02, 2.163791e-01, 0, 0, 1, 2.745884e-03};
  for (int i = 0; i < 12; ++i) EXPECT_EQ(c.p_rect[2](i / 4, i % 4), p2[i]) << i;
  EXPECT_EQ(c.s_rect[2], Eigen::Vector2i(1242, 375));
  EXPECT_EQ(c.r_rect_00(0, 1), 9.837760e-03);
  EXPECT_EQ(c.r_rect_00(2, 0), 7.402527e-03);
  // calib_velo_to_cam.txt T and calib_imu_to_velo.txt T.
  EXPECT_EQ(c.cam0_from_velo.translation(), Eigen::Vector3d(-4.069766e-03, -7.631618e-02, -2.717806e-01));
  EXPECT_EQ(c.velo_from_imu.translation(), Eigen::Vector3d(-8.086759e-01, 3.195559e-01, -7.997231e-01));
  // The rotation is the file's up to orthonormalisation (the file is rounded to 7 digits).
  EXPECT_NEAR(c.cam0_from_velo.linear()(0, 1), -9.999714e-01, 1e-6);
  EXPECT_NEAR(c.cam0_from_velo.linear()(2, 0), 9.998621e-01, 1e-6);
  const Intrinsics k = source_->intrinsics();
  EXPECT_EQ(k.fx, 7.215377e+02);
  EXPECT_EQ(k.cx, 6.095593e+02);
  EXPECT_EQ(k.width, 1242);
}

TEST_F(RealKitti, VelodyneGroundTruthOnTheEigenTestFrames) {
  auto split = ReadSplitFile(SharedDataDir() + "/kitti_raw/eigen_test_files_drive_0013.txt");
  ASSERT_TRUE(split.ok()) << split.status().message();
  ASSERT_EQ(split->size(), 25u);
  VelodyneDepthOptions camz;
  camz.convention = GtDepthConvention::kCameraZ;
  double total_points = 0, total_offset = 0;
  int offset_pixels = 0;
  for (const SplitEntry& e : *split) {
    EXPECT_EQ(e.camera(), 2);
    const int index = source_->IndexOfFrameNumber(e.frame);
    ASSERT_GE(index, 0) << e.frame;
    ASSERT_TRUE(FileExists(source_->VelodynePath(index))) << source_->VelodynePath(index);
    auto depth = source_->GroundTruthDepth(index);
    ASSERT_TRUE(depth.ok()) << depth.status().message();
    auto depth_z = source_->GroundTruthDepth(index, camz);
    ASSERT_TRUE(depth_z.ok());
    const int n = cv::countNonZero(*depth);
    EXPECT_GT(n, 15000) << e.frame;
    EXPECT_LT(n, 22000) << e.frame;
    total_points += n;
    double mn, mx;
    cv::minMaxLoc(*depth, &mn, &mx, nullptr, nullptr, *depth > 0);
    EXPECT_GE(mn, 1e-3);
    EXPECT_LE(mx, 80.0);
    for (int r = 0; r < depth->rows; ++r) {
      for (int c = 0; c < depth->cols; ++c) {
        const float a = depth->at<float>(r, c), b = depth_z->at<float>(r, c);
        if (a > 0 && b > 0) {
          total_offset += a - b;
          ++offset_pixels;
        }
      }
    }
  }
  const double mean_points = total_points / split->size();
  EXPECT_NEAR(mean_points, 18500, 1500);
  // The published (LiDAR forward) depth exceeds camera z by about 0.27 m.
  EXPECT_NEAR(total_offset / offset_pixels, 0.27, 0.02);
  std::printf("velodyne GT: %.0f points per frame (mean of 25), lidar_forward - camera_z = %.4f m\n",
              mean_points, total_offset / offset_pixels);
}

TEST_F(RealKitti, OxtsPosesDistanceAndSpeeds) {
  ASSERT_TRUE(source_->has_oxts());
  std::vector<Pose3> poses;
  for (int i = 0; i < source_->NumFrames(); ++i) poses.push_back(*source_->GroundTruthWorldFromCam(i));
  double distance = 0, speed_err = 0;
  for (int i = 1; i < source_->NumFrames(); ++i) {
    const double step = (poses[i].translation() - poses[i - 1].translation()).norm();
    distance += step;
    const double dt = source_->oxts_timestamps_s()[i] - source_->oxts_timestamps_s()[i - 1];
    const double vf = 0.5 * (source_->oxts()[i].vf() + source_->oxts()[i - 1].vf());
    speed_err += std::abs(step / dt - vf);
  }
  EXPECT_NEAR(distance, 173.0, 2.0);
  const double mean_speed_err = speed_err / (source_->NumFrames() - 1);
  // Measured 0.046 m/s; with the image timestamps instead of the OXTS ones it is 0.51 m/s.
  EXPECT_LT(mean_speed_err, 0.1);
  // The camera moves forward (+z) and stays near the ground plane (y is down).
  EXPECT_GT(poses.back().translation().z(), 150.0);
  EXPECT_LT(std::abs(poses.back().translation().y()), 5.0);
  auto f = source_->Read(10);
  ASSERT_TRUE(f.ok());
  ASSERT_TRUE(f->speed_mps.has_value());
  EXPECT_EQ(*f->speed_mps, source_->oxts()[10].vf());
  std::printf("OXTS: %.2f m travelled, mean |step/dt - vf| = %.3f m/s\n", distance, mean_speed_err);
}

}  // namespace
}  // namespace movedepth
