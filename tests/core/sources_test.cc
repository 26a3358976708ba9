#include <gtest/gtest.h>

#include <fstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "core/kitti_fixtures.h"
#include "movedepth/core/sources.h"
#include "movedepth/core/trajectory_io.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

FrameSourceOptions At(const std::string& path) {
  FrameSourceOptions o;
  o.path = path;
  return o;
}

cv::Mat Pattern(int w, int h, int seed) {
  cv::Mat img(h, w, CV_8UC3);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      img.at<cv::Vec3b>(r, c) = cv::Vec3b((r * 7 + seed * 31) % 256, (c * 5 + seed) % 256,
                                          ((r + c) * 3) % 256);
  return img;
}

void WriteFolder(const std::string& dir, int n, int w = 64, int h = 32) {
  std::filesystem::create_directories(dir);
  for (int i = 0; i < n; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "/%06d.png", i);
    cv::imwrite(dir + name, Pattern(w, h, i));
  }
  WriteText(dir + "/intrinsics.yaml", "fx: 40\nfy: 40\ncx: 31.5\ncy: 15.5\nwidth: " +
                                          std::to_string(w) + "\nheight: " + std::to_string(h) +
                                          "\nfps: 5\n");
}

TEST(ImageFolderSource, ReadsInOrderWithTimestamps) {
  TempDir dir;
  WriteFolder(dir / "seq", 5);
  auto src = OpenFrameSource(At(dir / "seq"));
  ASSERT_TRUE(src.ok()) << src.status().message();
  EXPECT_EQ((*src)->kind(), SourceKind::kImageFolder);
  ASSERT_EQ((*src)->NumFrames(), 5);
  for (int i = 0; i < 5; ++i) {
    auto f = (*src)->Read(i);
    ASSERT_TRUE(f.ok()) << f.status().message();
    EXPECT_EQ(f->index, i);
    EXPECT_DOUBLE_EQ(f->timestamp_s, i / 5.0);
    EXPECT_EQ(cv::norm(f->image, Pattern(64, 32, i), cv::NORM_INF), 0);
    EXPECT_FALSE(f->speed_mps.has_value());
  }
  EXPECT_EQ((*src)->Read(5).status().code(), StatusCode::kOutOfRange);
}

TEST(ImageFolderSource, BadInputsGiveClearErrors) {
  TempDir dir;
  // Missing frame in the middle.
  WriteFolder(dir / "gap", 5);
  std::filesystem::remove(dir / "gap/000002.png");
  auto gap = OpenFrameSource(At(dir / "gap"));
  ASSERT_FALSE(gap.ok());
  EXPECT_NE(gap.status().message().find("frame 2 is missing"), std::string::npos)
      << gap.status().message();
  // Corrupt PNG in the middle: open succeeds, reading that frame names the file.
  WriteFolder(dir / "corrupt", 4);
  WriteText(dir / "corrupt/000002.png", "this is not a png");
  auto corrupt = OpenFrameSource(At(dir / "corrupt"));
  ASSERT_TRUE(corrupt.ok()) << corrupt.status().message();
  EXPECT_TRUE((*corrupt)->Read(1).ok());
  auto bad = (*corrupt)->Read(2);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("000002.png"), std::string::npos) << bad.status().message();
  EXPECT_NE(bad.status().message().find("frame 2"), std::string::npos);
  // Empty folder.
  std::filesystem::create_directories(dir / "empty");
  WriteText(dir / "empty/intrinsics.yaml", "fx: 1\nfy: 1\ncx: 0\ncy: 0\nwidth: 1\nheight: 1\n");
  auto empty = ImageFolderSource::Open(dir / "empty");
  ASSERT_FALSE(empty.ok());
  EXPECT_NE(empty.status().message().find("no .png/.jpg images"), std::string::npos);
  auto detect_empty = OpenFrameSource(At(dir / "empty"));
  EXPECT_FALSE(detect_empty.ok());
  // Missing intrinsics.
  WriteFolder(dir / "nok", 2);
  std::filesystem::remove(dir / "nok/intrinsics.yaml");
  auto nok = OpenFrameSource(At(dir / "nok"));
  ASSERT_FALSE(nok.ok());
  EXPECT_NE(nok.status().message().find("intrinsics.yaml: intrinsics YAML is missing"),
            std::string::npos) << nok.status().message();
  // Frame size not matching the intrinsics.
  WriteFolder(dir / "size", 2);
  cv::imwrite(dir / "size/000001.png", Pattern(50, 32, 1));
  auto size = OpenFrameSource(At(dir / "size"));
  ASSERT_TRUE(size.ok());
  auto wrong = (*size)->Read(1);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("is 50x32 but the intrinsics are for 64x32"),
            std::string::npos) << wrong.status().message();
  // Nothing there.
  EXPECT_EQ(OpenFrameSource(At(dir / "nothing")).status().code(), StatusCode::kNotFound);
}

TEST(VideoSource, ReadsFramesAndRejectsUnopenable) {
  TempDir dir;
  const std::string path = dir / "clip.avi";
  {
    cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(64, 32));
    ASSERT_TRUE(w.isOpened());
    for (int i = 0; i < 6; ++i) w.write(Pattern(64, 32, i));
  }
  WriteText(dir / "clip.yaml", "fx: 40\nfy: 40\ncx: 31.5\ncy: 15.5\nwidth: 64\nheight: 32\n");
  auto src = OpenFrameSource(At(path));
  ASSERT_TRUE(src.ok()) << src.status().message();
  EXPECT_EQ((*src)->kind(), SourceKind::kVideo);
  EXPECT_EQ((*src)->NumFrames(), 6);
  auto f3 = (*src)->Read(3);
  ASSERT_TRUE(f3.ok()) << f3.status().message();
  EXPECT_NEAR(f3->timestamp_s, 0.3, 1e-9);
  // JPEG is lossy: the frame must be close to what was written, and closer than its neighbour.
  const double err3 = cv::norm(f3->image, Pattern(64, 32, 3), cv::NORM_L1);
  EXPECT_LT(err3, cv::norm(f3->image, Pattern(64, 32, 4), cv::NORM_L1));
  auto f1 = (*src)->Read(1);  // backwards: reopens
  ASSERT_TRUE(f1.ok());
  EXPECT_LT(cv::norm(f1->image, Pattern(64, 32, 1), cv::NORM_L1),
            cv::norm(f1->image, Pattern(64, 32, 3), cv::NORM_L1));
  EXPECT_EQ((*src)->Read(40).status().code(), StatusCode::kOutOfRange);

  WriteText(dir / "junk.mp4", "definitely not a video container");
  WriteText(dir / "junk.yaml", "fx: 40\nfy: 40\ncx: 31.5\ncy: 15.5\nwidth: 64\nheight: 32\n");
  auto junk = OpenFrameSource(At(dir / "junk.mp4"));
  ASSERT_FALSE(junk.ok());
  EXPECT_NE(junk.status().message().find("junk.mp4: cannot open video"), std::string::npos)
      << junk.status().message();
  auto noyaml = VideoSource::Open(path, dir / "none.yaml");
  ASSERT_FALSE(noyaml.ok());
  EXPECT_NE(noyaml.status().message().find("none.yaml"), std::string::npos);
}

// A miniature KITTI raw drive with made-up calibration, images and OXTS.
void WriteMiniRawDrive(const std::string& date_dir, int n) {
  testing::WriteRawCalibration(date_dir);
  const std::string drive = date_dir + "/2011_01_01_drive_0001_sync";
  std::filesystem::create_directories(drive + "/image_02/data");
  std::string stamps;
  for (int i = 0; i < n; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "%010d", i);
    cv::imwrite(drive + "/image_02/data/" + name + ".png", Pattern(1200, 360, i));
    stamps += "2011-01-01 10:00:0" + std::to_string(i) + ".500000000\n";
    WriteText(drive + "/oxts/data/" + name + ".txt", testing::OxtsLine(49, 8.4 + i * 1e-5, 0, 1.0 + i));
  }
  WriteText(drive + "/image_02/timestamps.txt", stamps);
}

// An empty velodyne scan is "no ground truth" (NotFound, naming the file), not an all-zero depth map.
TEST(KittiRawSource, EmptyVelodyneScanIsNoGroundTruth) {
  TempDir dir;
  WriteMiniRawDrive(dir / "2011_01_01", 2);
  const std::string drive = dir / "2011_01_01/2011_01_01_drive_0001_sync";
  auto src = KittiRawSource::Open(drive, 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  std::filesystem::create_directories(drive + "/velodyne_points/data");
  WriteText((*src)->VelodynePath(0), "");
  auto gt = (*src)->GroundTruthDepth(0);
  ASSERT_FALSE(gt.ok());
  EXPECT_EQ(gt.status().code(), StatusCode::kNotFound);
  EXPECT_NE(gt.status().message().find("empty"), std::string::npos) << gt.status().message();
  EXPECT_NE(gt.status().message().find((*src)->VelodynePath(0)), std::string::npos);
}

// --calib may name the calib_cam_to_cam.txt file itself, not only its folder (issue 16).
TEST(KittiRawSource, CalibrationGivenAsAFile) {
  TempDir dir;
  WriteMiniRawDrive(dir / "2011_01_01", 2);
  const std::string drive = dir / "2011_01_01/2011_01_01_drive_0001_sync";
  std::filesystem::create_directories(dir / "elsewhere");
  for (const char* f : {"calib_cam_to_cam.txt", "calib_velo_to_cam.txt", "calib_imu_to_velo.txt"}) {
    std::filesystem::rename(dir / "2011_01_01" + "/" + f, dir / "elsewhere" + "/" + f);
  }
  auto by_file = KittiRawSource::Open(drive, 2, dir / "elsewhere/calib_cam_to_cam.txt");
  ASSERT_TRUE(by_file.ok()) << by_file.status().message();
  auto by_dir = KittiRawSource::Open(drive, 2, dir / "elsewhere");
  ASSERT_TRUE(by_dir.ok()) << by_dir.status().message();
  EXPECT_DOUBLE_EQ((*by_file)->intrinsics().fx, (*by_dir)->intrinsics().fx);
  WriteText(dir / "elsewhere/other.txt", "x");
  auto wrong = KittiRawSource::Open(drive, 2, dir / "elsewhere/other.txt");
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("other.txt: a KITTI raw calibration is a folder"), std::string::npos)
      << wrong.status().message();
}

TEST(KittiRawSource, MiniDriveWithOxts) {
  TempDir dir;
  WriteMiniRawDrive(dir / "2011_01_01", 3);
  const std::string drive = dir / "2011_01_01/2011_01_01_drive_0001_sync";
  auto src = KittiRawSource::Open(drive, 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  EXPECT_EQ((*src)->NumFrames(), 3);
  auto f = (*src)->Read(2);
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_DOUBLE_EQ(*f->speed_mps, 3.0);
  EXPECT_NEAR(f->timestamp_s - (*src)->Read(0)->timestamp_s, 2.0, 1e-6);
  ASSERT_TRUE((*src)->GroundTruthWorldFromCam(2).has_value());
  EXPECT_GT((*src)->GroundTruthWorldFromCam(2)->translation().z(), 1.0);
  // Detected automatically, also with a trailing slash.
  auto detected = OpenFrameSource(At(drive + "/"));
  ASSERT_TRUE(detected.ok()) << detected.status().message();
  EXPECT_EQ((*detected)->kind(), SourceKind::kKittiRaw);
  // A calibration whose S_rect_02 is not the images' size is named as such at Open.
  {
    std::ifstream in(dir / "2011_01_01/calib_cam_to_cam.txt");
    std::string cam((std::istreambuf_iterator<char>(in)), {});
    const std::string good = cam;
    const size_t at = cam.find("S_rect_02: 1200 360");
    ASSERT_NE(at, std::string::npos);
    cam.replace(at, 19, "S_rect_02: 1000 300");
    WriteText(dir / "2011_01_01/calib_cam_to_cam.txt", cam);
    auto wrong = KittiRawSource::Open(drive, 2);
    ASSERT_FALSE(wrong.ok());
    EXPECT_NE(wrong.status().message().find("S_rect_02 is 1000x300 but the images are 1200x360"), std::string::npos)
        << wrong.status().message();
    WriteText(dir / "2011_01_01/calib_cam_to_cam.txt", good);
  }
  // Missing calibration.
  std::filesystem::remove(dir / "2011_01_01/calib_cam_to_cam.txt");
  auto nocalib = KittiRawSource::Open(drive, 2);
  ASSERT_FALSE(nocalib.ok());
  EXPECT_NE(nocalib.status().message().find("calib_cam_to_cam.txt: KITTI raw calibration is missing"),
            std::string::npos) << nocalib.status().message();
}

TEST(KittiRawSource, MissingFrameAndTimestampCount) {
  TempDir dir;
  WriteMiniRawDrive(dir / "d", 4);
  const std::string drive = dir / "d/2011_01_01_drive_0001_sync";
  std::filesystem::remove(drive + "/image_02/data/0000000001.png");
  auto gap = KittiRawSource::Open(drive, 2);
  ASSERT_FALSE(gap.ok());
  EXPECT_NE(gap.status().message().find("frame 1 is missing"), std::string::npos)
      << gap.status().message();
  cv::imwrite(drive + "/image_02/data/0000000001.png", Pattern(1200, 360, 1));
  WriteText(drive + "/image_02/timestamps.txt", "2011-01-01 10:00:00.5\n");
  auto stamps = KittiRawSource::Open(drive, 2);
  ASSERT_FALSE(stamps.ok());
  EXPECT_NE(stamps.status().message().find("timestamps.txt: 1 timestamps for 4 frames"),
            std::string::npos) << stamps.status().message();
}

TEST(KittiOdometrySource, ReadsSequenceAndConvertsGroundTruthToCamera) {
  TempDir dir;
  const std::string seq = dir / "dataset/sequences/07";
  std::string times;
  std::vector<Pose3> world_from_cam0;
  for (int i = 0; i < 4; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "/%06d.png", i);
    std::filesystem::create_directories(seq + "/image_2");
    cv::imwrite(seq + "/image_2" + name, Pattern(96, 40, i));
    times += std::to_string(0.1 * i) + "\n";
    Pose3 p = Pose3::Identity();
    p.linear() = Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitY()).matrix();
    p.translation() = Eigen::Vector3d(0, 0, 1.0 * i);
    world_from_cam0.push_back(p);
  }
  WriteText(seq + "/times.txt", times);
  WriteText(seq + "/calib.txt",
            "P0: 70 0 48 0 0 70 20 0 0 0 1 0\nP1: 70 0 48 -37.8 0 70 20 0 0 0 1 0\n"
            "P2: 70 0 48 4.2 0 70 20 0 0 0 1 0\nP3: 70 0 48 -33 0 70 20 0 0 0 1 0\n"
            "Tr: 0 -1 0 0 0 0 -1 -0.08 1 0 0 -0.27\n");
  std::filesystem::create_directories(dir / "dataset/poses");
  ASSERT_TRUE(WriteKittiTrajectory(dir / "dataset/poses/07.txt", world_from_cam0).ok());
  auto src = OpenFrameSource(At(seq));
  ASSERT_TRUE(src.ok()) << src.status().message();
  EXPECT_EQ((*src)->kind(), SourceKind::kKittiOdometry);
  EXPECT_EQ((*src)->NumFrames(), 4);
  EXPECT_EQ((*src)->intrinsics().width, 96);
  EXPECT_DOUBLE_EQ((*src)->intrinsics().fx, 70);
  // Camera 2 sits 0.06 m right of camera 0: its GT is the conjugated cam0 trajectory.
  Pose3 cam2_from_cam0 = Pose3::Identity();
  cam2_from_cam0.translation() = Eigen::Vector3d(0.06, 0, 0);
  for (int i = 0; i < 4; ++i) {
    auto gt = (*src)->GroundTruthWorldFromCam(i);
    ASSERT_TRUE(gt.has_value());
    const Pose3 expect = cam2_from_cam0 * world_from_cam0[i] * cam2_from_cam0.inverse();
    EXPECT_LT((gt->matrix() - expect.matrix()).cwiseAbs().maxCoeff(), 1e-9) << i;
  }
  auto f = (*src)->Read(3);
  ASSERT_TRUE(f.ok());
  EXPECT_NEAR(f->timestamp_s, 0.3, 1e-9);
  // Asking for a camera the sequence lacks names the cameras it has.
  auto cam0 = KittiOdometrySource::Open(seq, 0);
  ASSERT_FALSE(cam0.ok());
  EXPECT_NE(cam0.status().message().find("camera 0 is not in this sequence (it has camera 2: pass --camera 2)"),
            std::string::npos)
      << cam0.status().message();
}

}  // namespace
}  // namespace movedepth
