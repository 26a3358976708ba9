// Point-cloud files and map editing: PLY/PCD, downsample, crop (mapping/fusion.h, map_io).
#include "mapping/mapping_fixtures.h"

namespace movedepth {
namespace {

using namespace mapping_test;  // NOLINT
using testing::TempDir;

TEST(Export, PlyAndPcdRoundTripAndPlyHeader) {
  TempDir dir;
  std::vector<MapPoint> pts;
  for (int i = 0; i < 100; ++i) pts.push_back({Eigen::Vector3f(i * 0.1f, -i * 0.2f, 3.0f + i), static_cast<uint8_t>(i), 7, 200, 0.5f * i});
  ASSERT_TRUE(WritePly(dir / "m.ply", pts).ok());
  ASSERT_TRUE(WritePcd(dir / "m.pcd", pts).ok());
  for (auto back : {ReadPly(dir / "m.ply"), ReadPcd(dir / "m.pcd")}) {
    ASSERT_TRUE(back.ok()) << back.status().message();
    ASSERT_EQ(back->size(), pts.size());
    for (size_t i = 0; i < pts.size(); ++i) {
      EXPECT_EQ((*back)[i].position, pts[i].position);
      EXPECT_EQ((*back)[i].r, pts[i].r);
      EXPECT_EQ((*back)[i].b, pts[i].b);
      EXPECT_FLOAT_EQ((*back)[i].confidence, pts[i].confidence);
    }
  }
  std::ifstream in(dir / "m.ply", std::ios::binary);
  std::string header, line;
  while (std::getline(in, line) && line != "end_header") header += line + "\n";
  EXPECT_EQ(header.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u) << header;
  EXPECT_NE(header.find("element vertex 100"), std::string::npos) << header;
  for (const char* p : {"property float x", "property float y", "property float z", "property uchar red",
                        "property uchar green", "property uchar blue", "property float confidence"}) {
    EXPECT_NE(header.find(p), std::string::npos) << p << "\n" << header;
  }
}

TEST(Fusion, DownsampleAndCrop) {
  std::vector<MapPoint> pts;
  // Two points per 1 m voxel: (i + 0.25, 0.5, 0.5) with confidence 1 and (i + 0.75, ...) with 3.
  for (int i = 0; i < 10; ++i) {
    pts.push_back({Eigen::Vector3f(i + 0.25f, 0.5f, 0.5f), 0, 0, 0, 1.0f});
    pts.push_back({Eigen::Vector3f(i + 0.75f, 0.5f, 0.5f), 200, 100, 40, 3.0f});
  }
  auto d = DownsampleMap(pts, 1.0);
  ASSERT_TRUE(d.ok());
  ASSERT_EQ(d->size(), 10u);
  for (int i = 0; i < 10; ++i) {
    EXPECT_NEAR((*d)[i].position.x(), i + 0.625f, 1e-5);  // confidence-weighted mean
    EXPECT_EQ((*d)[i].r, 150);
    EXPECT_FLOAT_EQ((*d)[i].confidence, 4.0f);
  }
  EXPECT_FALSE(DownsampleMap(pts, 0.0).ok());
  const auto c = CropMap(pts, Eigen::Vector3f(2, 0, 0), Eigen::Vector3f(4, 1, 1));
  EXPECT_EQ(c.size(), 4u);  // 2.25, 2.75, 3.25, 3.75
  for (const MapPoint& p : c) EXPECT_TRUE(p.position.x() >= 2 && p.position.x() <= 4);
}

}  // namespace
}  // namespace movedepth

namespace movedepth {
namespace {

// Issue: a PLY header claiming 10^12 (or -1) vertices aborted export/render with bad_alloc.
TEST(Export, PlyWithACorruptVertexCountIsAClearError) {
  testing::TempDir dir;
  std::vector<MapPoint> pts(10);
  ASSERT_TRUE(WritePly(dir / "good.ply", pts).ok());
  std::ifstream in(dir / "good.ply", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_NE(bytes.find("element vertex 10\n"), std::string::npos);
  for (const char* count : {"1000000000000", "-1", "100000000", "abc"}) {
    std::string bad = bytes;
    bad.replace(bad.find("element vertex 10\n"), 18, std::string("element vertex ") + count + "\n");
    testing::WriteText(dir / "bad.ply", bad);
    Result<std::vector<MapPoint>> r = ReadPly(dir / "bad.ply");
    ASSERT_FALSE(r.ok()) << count;
    EXPECT_EQ(r.status().code(), StatusCode::kParseError) << count;
    EXPECT_NE(r.status().message().find("bad.ply"), std::string::npos) << r.status().message();
  }
  // Truncated data: also named.
  testing::WriteText(dir / "cut.ply", bytes.substr(0, bytes.size() - 20));
  Result<std::vector<MapPoint>> cut = ReadPly(dir / "cut.ply");
  ASSERT_FALSE(cut.ok());
  EXPECT_NE(cut.status().message().find("truncated"), std::string::npos) << cut.status().message();
  ASSERT_TRUE(ReadPly(dir / "good.ply").ok());
}

}  // namespace
}  // namespace movedepth
