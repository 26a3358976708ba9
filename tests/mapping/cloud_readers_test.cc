// The PLY / PCD readers: what PCL writes reads back, what we write PCL reads, and the inputs the
// fuzzers found (tests/fuzz/regressions) are errors, not crashes.
#include <gtest/gtest.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <filesystem>
#include <fstream>

#include "movedepth/mapping/fusion.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;

pcl::PointCloud<pcl::PointXYZRGB> SomePclPoints() {
  pcl::PointCloud<pcl::PointXYZRGB> c;
  for (int i = 0; i < 7; ++i) {
    pcl::PointXYZRGB p;
    p.x = 0.5f * i;
    p.y = -1.25f + i;
    p.z = 3.0f + 0.125f * i;
    p.r = static_cast<uint8_t>(30 * i);
    p.g = static_cast<uint8_t>(255 - 20 * i);
    p.b = static_cast<uint8_t>(7 * i);
    c.push_back(p);
  }
  return c;
}

void ExpectSame(const pcl::PointCloud<pcl::PointXYZRGB>& want, const std::vector<MapPoint>& got, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_NEAR(got[i].position.x(), want[i].x, 1e-5) << what << " point " << i;
    EXPECT_NEAR(got[i].position.y(), want[i].y, 1e-5) << what << " point " << i;
    EXPECT_NEAR(got[i].position.z(), want[i].z, 1e-5) << what << " point " << i;
    EXPECT_EQ(got[i].r, want[i].r) << what << " point " << i;
    EXPECT_EQ(got[i].g, want[i].g) << what << " point " << i;
    EXPECT_EQ(got[i].b, want[i].b) << what << " point " << i;
  }
}

TEST(CloudReaders, ReadEveryEncodingPclWrites) {
  TempDir dir;
  const auto c = SomePclPoints();
  ASSERT_EQ(pcl::io::savePCDFileASCII(dir / "a.pcd", c), 0);
  ASSERT_EQ(pcl::io::savePCDFileBinary(dir / "b.pcd", c), 0);
  ASSERT_EQ(pcl::io::savePCDFileBinaryCompressed(dir / "c.pcd", c), 0);
  ASSERT_EQ(pcl::io::savePLYFileASCII(dir / "a.ply", c), 0);
  ASSERT_EQ(pcl::io::savePLYFileBinary(dir / "b.ply", c), 0);
  for (const char* f : {"a.pcd", "b.pcd", "c.pcd"}) {
    Result<std::vector<MapPoint>> r = ReadPcd(dir / f);
    ASSERT_TRUE(r.ok()) << f << ": " << r.status().message();
    ExpectSame(c, *r, f);
  }
  for (const char* f : {"a.ply", "b.ply"}) {
    Result<std::vector<MapPoint>> r = ReadPly(dir / f);
    ASSERT_TRUE(r.ok()) << f << ": " << r.status().message();
    ExpectSame(c, *r, f);
  }
}

TEST(CloudReaders, PclReadsWhatWeWrite) {
  TempDir dir;
  const auto c = SomePclPoints();
  std::vector<MapPoint> pts;
  for (const auto& p : c) pts.push_back({Eigen::Vector3f(p.x, p.y, p.z), p.r, p.g, p.b, 2.5f});
  ASSERT_TRUE(WritePly(dir / "m.ply", pts).ok());
  ASSERT_TRUE(WritePcd(dir / "m.pcd", pts).ok());
  for (const char* f : {"m.ply", "m.pcd"}) {
    pcl::PointCloud<pcl::PointXYZRGB> back;
    const std::string path = dir / f;
    ASSERT_EQ(path.back() == 'y' ? pcl::io::loadPLYFile(path, back) : pcl::io::loadPCDFile(path, back), 0) << f;
    ASSERT_EQ(back.size(), c.size()) << f;
    for (size_t i = 0; i < c.size(); ++i) {
      EXPECT_FLOAT_EQ(back[i].x, c[i].x) << f;
      EXPECT_EQ(back[i].g, c[i].g) << f;
    }
    Result<std::vector<MapPoint>> ours = f[2] == 'p' && f[3] == 'l' ? ReadPly(path) : ReadPcd(path);
    ASSERT_TRUE(ours.ok()) << ours.status().message();
    ExpectSame(c, *ours, f);
    for (const MapPoint& p : *ours) EXPECT_FLOAT_EQ(p.confidence, 2.5f);
  }
}

TEST(CloudReaders, OtherToolsPlyVariants) {
  TempDir dir;
  // Big-endian doubles, float colours in [0, 1], a face list and an extra element after the vertices.
  std::string h =
      "ply\nformat binary_big_endian 1.0\ncomment other tool\nelement vertex 2\nproperty double x\n"
      "property double y\nproperty double z\nproperty float red\nproperty float green\nproperty float blue\n"
      "property float nx\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  auto be = [](auto v) {
    std::string b(sizeof v, '\0');
    std::memcpy(b.data(), &v, sizeof v);
    return std::string(b.rbegin(), b.rend());
  };
  std::string body;
  for (int i = 0; i < 2; ++i) {
    body += be(1.0 + i) + be(2.0) + be(-3.5) + be(1.0f) + be(0.5f) + be(0.0f) + be(0.0f);
  }
  body += std::string(1, '\3') + be(int32_t{0}) + be(int32_t{1}) + be(int32_t{0});
  testing::WriteText(dir / "be.ply", h + body);
  Result<std::vector<MapPoint>> r = ReadPly(dir / "be.ply");
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->size(), 2u);
  EXPECT_DOUBLE_EQ((*r)[1].position.x(), 2.0);
  EXPECT_DOUBLE_EQ((*r)[1].position.z(), -3.5);
  EXPECT_EQ((*r)[0].r, 255);
  EXPECT_EQ((*r)[0].g, 128);
  // Vertices without x/y/z, lists in vertices and unknown header lines are named errors.
  const std::pair<const char*, const char*> bad[] = {
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n", "no x, y, z"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
       "property list uchar float n\nend_header\n1 2 3 1 0\n", "is a list"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nbogus line\nend_header\n", ":5: unexpected"},
      {"ply\nformat ascii 2.0\nend_header\n", ":2: expected 'format"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 q\n",
       "'q' is not a number"},
  };
  for (const auto& [text, message] : bad) {
    testing::WriteText(dir / "bad.ply", text);
    Result<std::vector<MapPoint>> b = ReadPly(dir / "bad.ply");
    ASSERT_FALSE(b.ok()) << text;
    EXPECT_NE(b.status().message().find(message), std::string::npos) << b.status().message();
    EXPECT_NE(b.status().message().find("bad.ply"), std::string::npos) << b.status().message();
  }
}

TEST(CloudReaders, PcdHeaderProblemsAreNamed) {
  TempDir dir;
  const std::string ok_head =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n";
  testing::WriteText(dir / "ok.pcd", ok_head + "1 2 3\n4 5 6\n");
  Result<std::vector<MapPoint>> ok = ReadPcd(dir / "ok.pcd");
  ASSERT_TRUE(ok.ok()) << ok.status().message();
  EXPECT_EQ(ok->size(), 2u);
  const std::pair<std::string, const char*> bad[] = {
      {"", "no DATA line"},
      {"VERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n", "different lengths"},
      {"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 9\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\n", "is not POINTS"},
      {"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1000000000\nHEIGHT 1\nPOINTS 1000000000\nDATA binary\n", "truncated"},
      {ok_head + "1 2 3\n4 5      \n", "data ends early"},
      {"VERSION 0.7\nFIELDS a b c\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n", "no x, y, z"},
  };
  for (const auto& [text, message] : bad) {
    testing::WriteText(dir / "bad.pcd", text);
    Result<std::vector<MapPoint>> b = ReadPcd(dir / "bad.pcd");
    ASSERT_FALSE(b.ok()) << text;
    EXPECT_NE(b.status().message().find(message), std::string::npos) << b.status().message();
  }
}

// Inputs the fuzzers found (PCL asserted or crashed on them) stay errors.
TEST(CloudReaders, FuzzFindingsAreErrors) {
  const std::filesystem::path root = std::filesystem::path(MOVEDEPTH_SOURCE_DIR) / "tests/fuzz/regressions";
  int n = 0;
  for (const char* kind : {"ply", "pcd"}) {
    for (const auto& e : std::filesystem::directory_iterator(root / kind)) {
      Result<std::vector<MapPoint>> r = std::string(kind) == "ply" ? ReadPly(e.path()) : ReadPcd(e.path());
      EXPECT_FALSE(r.ok()) << e.path();
      if (!r.ok()) {
        EXPECT_EQ(r.status().code(), StatusCode::kParseError) << r.status().message();
      }
      ++n;
    }
  }
  EXPECT_GE(n, 4);
}

}  // namespace
}  // namespace movedepth
