#include <gtest/gtest.h>

#include "movedepth/core/trajectory_io.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

std::vector<Pose3> SomePoses() {
  std::vector<Pose3> poses;
  for (int i = 0; i < 20; ++i) {
    Pose3 p = Pose3::Identity();
    p.linear() = Eigen::AngleAxisd(0.03 * i, Eigen::Vector3d(0.2, 1, 0.1).normalized()).matrix();
    p.translation() = Eigen::Vector3d(0.1 * i, -0.01 * i * i, 1.3 * i + 1e-7);
    poses.push_back(p);
  }
  return poses;
}

TEST(TrajectoryIo, KittiRoundTrip) {
  TempDir dir;
  const auto poses = SomePoses();
  ASSERT_TRUE(WriteKittiTrajectory(dir / "t.txt", poses).ok());
  auto back = ReadKittiTrajectory(dir / "t.txt");
  ASSERT_TRUE(back.ok()) << back.status().message();
  ASSERT_EQ(back->size(), poses.size());
  for (size_t i = 0; i < poses.size(); ++i) {
    EXPECT_LT(((*back)[i].matrix() - poses[i].matrix()).cwiseAbs().maxCoeff(), 1e-11);
  }
  // Exactly 12 numbers a line.
  std::ifstream in(dir / "t.txt");
  std::string line;
  std::getline(in, line);
  std::istringstream s(line);
  int n = 0;
  for (double v; s >> v;) ++n;
  EXPECT_EQ(n, 12);
}

TEST(TrajectoryIo, TumRoundTripWithHeader) {
  TempDir dir;
  std::vector<TimedPose> poses;
  int i = 0;
  for (const Pose3& p : SomePoses()) poses.push_back({1317000000.0 + 0.1036 * i++, p});
  ASSERT_TRUE(WriteTumTrajectory(dir / "t.tum", poses, "units: metres\nline two").ok());
  auto back = ReadTumTrajectory(dir / "t.tum");
  ASSERT_TRUE(back.ok()) << back.status().message();
  ASSERT_EQ(back->size(), poses.size());
  for (size_t k = 0; k < poses.size(); ++k) {
    EXPECT_NEAR((*back)[k].timestamp_s, poses[k].timestamp_s, 1e-6);
    EXPECT_LT(((*back)[k].world_from_cam.matrix() - poses[k].world_from_cam.matrix())
                  .cwiseAbs().maxCoeff(), 1e-11);
  }
  std::ifstream in(dir / "t.tum");
  std::string first;
  std::getline(in, first);
  EXPECT_EQ(first, "# units: metres");
}

TEST(TrajectoryIo, BadLinesNameFileAndLine) {
  TempDir dir;
  WriteText(dir / "k.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1\n");
  auto k = ReadKittiTrajectory(dir / "k.txt");
  ASSERT_FALSE(k.ok());
  EXPECT_NE(k.status().message().find(dir / "k.txt" + ":2: 11 numbers, expected 12"),
            std::string::npos) << k.status().message();
  WriteText(dir / "k.txt", "1 0 0 0 0 1 0 0 0 0 1 x\n");
  k = ReadKittiTrajectory(dir / "k.txt");
  ASSERT_FALSE(k.ok());
  EXPECT_NE(k.status().message().find(":1: 'x' is not a finite number"), std::string::npos);
  WriteText(dir / "k.txt", "2 0 0 0 0 1 0 0 0 0 1 0\n");
  EXPECT_FALSE(ReadKittiTrajectory(dir / "k.txt").ok());  // not a rotation
  WriteText(dir / "t.tum", "# c\n0.0 1 2 3 0 0 0 2\n");
  auto t = ReadTumTrajectory(dir / "t.tum");
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.status().message().find(":2: quaternion norm"), std::string::npos);
  WriteText(dir / "t.tum", "1.0 1 2 3 0 0 0 1\n0.5 1 2 3 0 0 0 1\n");
  EXPECT_FALSE(ReadTumTrajectory(dir / "t.tum").ok());  // time goes back
  EXPECT_EQ(ReadTumTrajectory(dir / "missing.tum").status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace movedepth
