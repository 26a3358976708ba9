// The synthetic world: loader round trip, ground-truth consistency, determinism, bad configs.
#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "movedepth/core/sources.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/viz/synthetic_world.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

SynthConfig Small() {
  SynthConfig c;
  c.width = 320;
  c.height = 96;
  c.moving_cars = 14;
  c.speed_profile = {{10.0, 0.0, 0.5}, {0.0, 0.5, 0.4}, {4.0, 0.3, 2.0}};
  return c;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(Synth, KittiLoaderReadsItAndGroundTruthIsConsistent) {
  TempDir dir;
  auto res = GenerateSyntheticSequence(Small(), 11, 16, dir.path());
  ASSERT_TRUE(res.ok()) << res.status().message();
  FrameSourceOptions o;
  o.path = res->drive_dir;
  auto opened = OpenFrameSource(o);
  ASSERT_TRUE(opened.ok()) << opened.status().message();
  auto* src = dynamic_cast<KittiRawSource*>(opened->get());
  ASSERT_NE(src, nullptr);
  ASSERT_EQ(src->NumFrames(), 16);
  EXPECT_DOUBLE_EQ(src->intrinsics().fx, 0.58 * 320);
  EXPECT_DOUBLE_EQ(src->intrinsics().fy, 1.92 * 96);
  EXPECT_DOUBLE_EQ(src->intrinsics().cx, 159.5);
  auto poses = ReadKittiTrajectory(res->drive_dir + "/poses.txt");
  ASSERT_TRUE(poses.ok());
  double max_diff = 0;
  for (int i = 0; i < 16; ++i) {
    // OXTS (via lat/lon and the devkit conversion) reproduces the exact poses.
    const Pose3 from_oxts = *src->GroundTruthWorldFromCam(i);
    max_diff = std::max(max_diff, ((*poses)[i].translation() - from_oxts.translation()).norm());
    EXPECT_LT(RotationAngleRad((*poses)[i].inverse() * from_oxts), 1e-6);
    auto f = src->Read(i);
    ASSERT_TRUE(f.ok()) << f.status().message();
    EXPECT_EQ(f->image.cols, 320);
    EXPECT_NEAR(*f->speed_mps, res->frames[i].speed_mps, 1e-6);
    if (i > 0) {
      // Distance between consecutive poses = speed x dt (trapezoid over the frame interval).
      const double step = ((*poses)[i].translation() - (*poses)[i - 1].translation()).norm();
      const double dt = src->images()[i].timestamp_s - src->images()[i - 1].timestamp_s;
      EXPECT_NEAR(dt, 0.1, 1e-6);
      const double expect = 0.5 * (res->frames[i].speed_mps + res->frames[i - 1].speed_mps) * dt;
      EXPECT_NEAR(step, expect, 0.01 * expect + 2e-3) << i;
    }
  }
  EXPECT_LT(max_diff, 1e-3);
  // The stop: speed 0 frames do not move.
  int stopped = 0;
  for (int i = 1; i < 16; ++i) {
    if (res->frames[i].speed_mps == 0.0 && res->frames[i - 1].speed_mps == 0.0) {
      ++stopped;
      EXPECT_LT(((*poses)[i].translation() - (*poses)[i - 1].translation()).norm(), 1e-9);
    }
  }
  EXPECT_GE(stopped, 2);
  // Dense depth and masks exist for every frame.
  cv::Mat d = cv::imread(res->drive_dir + "/proj_depth/groundtruth/image_02/0000000005.png", cv::IMREAD_ANYDEPTH);
  ASSERT_EQ(d.type(), CV_16U);
  EXPECT_EQ(cv::countNonZero(d), 320 * 96);  // every pixel sees geometry (the backdrop included)
}

TEST(Synth, WarpWithGroundTruthLinesUpOnStaticPixels) {
  TempDir dir;
  auto res = GenerateSyntheticSequence(Small(), 5, 12, dir.path());
  ASSERT_TRUE(res.ok()) << res.status().message();
  std::printf("GT warp error: static %.2f, moving %.2f grey levels\n", res->warp_error_static,
              res->warp_error_moving);
  ASSERT_GT(res->warp_error_moving, 0) << "no moving-object pixels in the test sequence";
  EXPECT_LT(res->warp_error_static, 8.0);
  EXPECT_GT(res->warp_error_moving, 2.0 * res->warp_error_static);
}

TEST(Synth, SameSeedSameBytesOtherSeedOtherWorld) {
  TempDir a, b, c;
  ASSERT_TRUE(GenerateSyntheticSequence(Small(), 21, 3, a.path()).ok());
  ASSERT_TRUE(GenerateSyntheticSequence(Small(), 21, 3, b.path()).ok());
  ASSERT_TRUE(GenerateSyntheticSequence(Small(), 22, 3, c.path()).ok());
  int files = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(a.path())) {
    if (!e.is_regular_file()) continue;
    const std::string rel = std::filesystem::relative(e.path(), a.path()).string();
    EXPECT_EQ(Slurp(e.path().string()), Slurp(b / rel)) << rel;
    ++files;
  }
  EXPECT_GT(files, 12);
  const std::string img = "synth_sync/image_02/data/0000000002.png";
  EXPECT_NE(Slurp(a / img), Slurp(c / img));
}

// No car drives through (or parks on) the ego car: across several seeds of the default world (lane
// changes into the oncoming lane, a full stop, creeping) no frame has more than 1 % of its pixels
// nearer than 1.5 m. Seed 2001 is the drive where, before traffic was planned around the ego car,
// an oncoming car filled the bottom third of frames 80-103 at 0.4-0.5 m.
TEST(Synth, NoCarComesInsideTheEgoCar) {
  auto loaded = LoadSynthConfig(std::string(MOVEDEPTH_SOURCE_DIR) + "/configs/synth_default.yaml");
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  SynthConfig c = *loaded;
  c.width = 320;
  c.height = 96;
  int placed = 0, moving_frames = 0;
  for (uint64_t seed : {2001u, 2002u, 31u, 47u}) {
    TempDir dir;
    auto res = GenerateSyntheticSequence(c, seed, 120, dir.path());
    ASSERT_TRUE(res.ok()) << res.status().message();
    placed += res->moving_cars_placed;
    double worst = 0;
    int worst_frame = -1;
    for (int i = 0; i < 120; ++i) {
      const cv::Mat d = cv::imread(res->drive_dir + "/proj_depth/groundtruth/image_02/" +
                                       cv::format("%010d.png", i), cv::IMREAD_ANYDEPTH);
      ASSERT_EQ(d.type(), CV_16U) << seed << " frame " << i;
      const double near = cv::countNonZero(d < static_cast<uint16_t>(1.5 * 256)) / double(d.total());
      if (near > worst) worst = near, worst_frame = i;
      if (res->frames[i].moving_pixels > 0) ++moving_frames;
    }
    std::printf("seed %llu: %d of %d moving cars placed; nearest-1.5 m share worst %.4f (frame %d)\n",
                static_cast<unsigned long long>(seed), res->moving_cars_placed, c.moving_cars, worst,
                worst_frame);
    EXPECT_LE(worst, 0.01) << "seed " << seed << " frame " << worst_frame;
    EXPECT_LE(res->moving_cars_placed, c.moving_cars);
  }
  // Traffic is still there: most cars find a plan and are seen.
  EXPECT_GE(placed, 4 * c.moving_cars / 2);
  EXPECT_GT(moving_frames, 4 * 120 / 4);
}

TEST(Synth, BadConfigsNameTheKey) {
  TempDir dir;
  struct Case {
    std::string yaml, expect;
  } cases[] = {
      {"speed_profile:\n  - {speed_mps: -3}\n", "'speed_profile[0].speed_mps' = -3 is out of range"},
      {"camera:\n  widht: 640\n", "unknown key 'camera.widht'"},
      {"world:\n  moving_cars: -1\n", "'world.moving_cars' = -1"},
      {"speed_profile:\n  - {speed_mps: 0, ramp_s: 0, hold_s: 0}\n", "zero total duration"},
      {"lane_changes:\n  - {at_m: 5}\n", "'lane_changes[0].to_offset_m' is required"},
      {"world:\n  curve_min_deg: 80\n  curve_max_deg: 60\n", "'world.curve_min_deg/curve_max_deg'"},
      {"world:\n  traffic_min_gap_m: 0\n", "'world.traffic_min_gap_m' = 0"},
  };
  for (const Case& c : cases) {
    WriteText(dir / "s.yaml", c.yaml);
    auto cfg = LoadSynthConfig(dir / "s.yaml");
    ASSERT_FALSE(cfg.ok()) << c.yaml;
    EXPECT_NE(cfg.status().message().find(c.expect), std::string::npos) << cfg.status().message();
    EXPECT_NE(cfg.status().message().find(dir / "s.yaml"), std::string::npos);
  }
  auto zero = GenerateSyntheticSequence(Small(), 1, 0, dir / "out");
  ASSERT_FALSE(zero.ok());
  EXPECT_NE(zero.status().message().find("--frames"), std::string::npos);
  for (const char* f : {"synth_default.yaml", "synth_sample.yaml"}) {
    auto shipped = LoadSynthConfig(std::string(MOVEDEPTH_SOURCE_DIR) + "/configs/" + f);
    EXPECT_TRUE(shipped.ok()) << shipped.status().message();
  }
}

}  // namespace
}  // namespace movedepth
