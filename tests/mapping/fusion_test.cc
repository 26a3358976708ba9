// Voxel fusion, streaming and outlier removal (mapping/fusion.h).
#include "mapping/mapping_fixtures.h"

namespace movedepth {
namespace {

using namespace mapping_test;  // NOLINT
using testing::TempDir;

// Projects map points into the GT depth of a frame and measures |z_point - z_gt|.
double MedianSurfaceError(const std::vector<MapPoint>& pts, const cv::Mat& gt, const Intrinsics& k, const Pose3& world_from_cam) {
  std::vector<double> err;
  const Pose3 cam_from_world = world_from_cam.inverse();
  for (const MapPoint& p : pts) {
    const Eigen::Vector3d x = cam_from_world * p.position.cast<double>();
    if (x.z() < 1.0 || x.z() > 30.0) continue;
    const Eigen::Vector2d uv = k.Project(x);
    const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
    if (u < 0 || v < 0 || u >= gt.cols || v >= gt.rows) continue;
    const float z = gt.at<float>(v, u);
    if (z > 0 && std::abs(z - x.z()) < 1.0) err.push_back(std::abs(z - x.z()));  // visible surface
  }
  if (err.empty()) return 1e9;
  std::nth_element(err.begin(), err.begin() + err.size() / 2, err.end());
  return err[err.size() / 2];
}

TEST(Fusion, GroundTruthDepthLandsOnTheSurfacesAndConfidenceHelps) {
  auto src = KittiRawSource::Open(SampleDrive(), 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  const Intrinsics k = (*src)->intrinsics();
  FusionOptions fo;
  fo.voxel_m = 0.05;
  MapFuser exact(fo), weighted(fo);
  FusionOptions flat = fo;
  flat.confidence_weighting = false;
  flat.max_uncertainty = 1.0;
  MapFuser unweighted(flat);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u01(0, 1);
  cv::Mat gt_last;
  for (int i = 0; i < 12; ++i) {
    const SampleFrame f = LoadSampleFrame(**src, i);
    ASSERT_TRUE(exact.AddFrame(f.gt, cv::Mat(), f.image, k, f.pose).ok());
    // Noisy depth: 30% of pixels get a large error and a matching high uncertainty.
    cv::Mat noisy = f.gt.clone(), unc(f.gt.size(), CV_32F, cv::Scalar(0.05f));
    for (int r = 0; r < noisy.rows; ++r)
      for (int c = 0; c < noisy.cols; ++c)
        if (u01(rng) < 0.3f) {
          noisy.at<float>(r, c) *= 1.0f + 0.3f * (u01(rng) - 0.5f);
          unc.at<float>(r, c) = 0.9f;
        }
    ASSERT_TRUE(weighted.AddFrame(noisy, unc, f.image, k, f.pose).ok());
    ASSERT_TRUE(unweighted.AddFrame(noisy, unc, f.image, k, f.pose).ok());
    if (i == 11) gt_last = f.gt;
  }
  const Pose3 last = *(*src)->GroundTruthWorldFromCam(11);
  const std::vector<MapPoint> e = Finish(exact), w = Finish(weighted), uw = Finish(unweighted);
  const double err_exact = MedianSurfaceError(e, gt_last, k, last);
  const double err_w = MedianSurfaceError(w, gt_last, k, last);
  const double err_uw = MedianSurfaceError(uw, gt_last, k, last);
  std::printf("fusion: %zu points; median surface error GT %.4f m, noisy+confidence %.4f m, noisy unweighted %.4f m\n",
              e.size(), err_exact, err_w, err_uw);
  EXPECT_LT(err_exact, 0.02);
  EXPECT_LT(err_w, err_uw);
}

TEST(Fusion, TiledOutlierRemovalMatchesPcl) {
  auto src = KittiRawSource::Open(SampleDrive(), 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  const Intrinsics k = (*src)->intrinsics();
  FusionOptions whole, tiled;
  whole.outlier_tile_m = 0;
  tiled.outlier_tile_m = 4.0;  // small tiles: many borders
  tiled.outlier_margin_m = 1.0;
  MapFuser a(whole), b(tiled);
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u01(0, 1);
  for (int i = 0; i < 8; ++i) {
    const SampleFrame f = LoadSampleFrame(**src, i);
    cv::Mat noisy = f.gt.clone();  // 5% of pixels flung along their ray: outliers to remove
    for (int r = 0; r < noisy.rows; ++r)
      for (int c = 0; c < noisy.cols; ++c)
        if (u01(rng) < 0.05f) noisy.at<float>(r, c) *= 0.5f + u01(rng);
    ASSERT_TRUE(a.AddFrame(noisy, cv::Mat(), f.image, k, f.pose).ok());
    ASSERT_TRUE(b.AddFrame(noisy, cv::Mat(), f.image, k, f.pose).ok());
  }
  const std::vector<MapPoint> pa = Finish(a), pb = Finish(b);
  auto key = [](const MapPoint& p) { return std::make_tuple(p.position.x(), p.position.y(), p.position.z()); };
  std::set<std::tuple<float, float, float>> sa, sb;
  for (const MapPoint& p : pa) sa.insert(key(p));
  for (const MapPoint& p : pb) sb.insert(key(p));
  size_t common = 0;
  for (const auto& p : sb) common += sa.count(p);
  std::printf("outlier removal: PCL kept %zu, tiled kept %zu, %zu in both\n", pa.size(), pb.size(), common);
  ASSERT_GT(pa.size(), 10000u);
  EXPECT_GT(common, 0.999 * pa.size());
  EXPECT_GT(common, 0.999 * pb.size());
}

// Spilling finished tiles to disk and streaming them into PLY/PCD gives exactly the map the
// in-memory fuser gives, leaves no spill files behind, and the thinned sample is every k-th point.

TEST(Fusion, SpilledStreamingEqualsInMemory) {
  auto src = KittiRawSource::Open(SampleDrive(), 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  const Intrinsics k = (*src)->intrinsics();
  TempDir dir;
  FusionOptions mem;
  mem.outlier_tile_m = 3.0;  // many tiles and borders
  mem.outlier_margin_m = 1.0;
  mem.flush_distance_m = 6.0;  // tiles finish (and spill) during the drive
  FusionOptions spill = mem;
  spill.spill_dir = (dir / "spill");
  // What a killed run leaves behind must not leak into a new map.
  testing::WriteText(dir / "spill/.movedepth_fusion_stale/0_0.own", std::string(20000, 'x'));
  std::vector<MapPoint> from_mem, sample, second;
  MapSummary summary;
  {
    MapFuser a(mem), b(spill), c(spill);  // b and c share the spill root
    cv::Mat last_gt, last_image;
    for (int i = 0; i < 20; ++i) {
      const SampleFrame f = LoadSampleFrame(**src, i);
      for (MapFuser* fuser : {&a, &b, &c}) ASSERT_TRUE(fuser->AddFrame(f.gt, cv::Mat(), f.image, k, f.pose).ok());
      last_gt = f.gt;
      last_image = f.image;
    }
    size_t spilled = 0;
    for (const auto& e : std::filesystem::recursive_directory_iterator(dir / "spill"))
      if (e.is_regular_file()) spilled += e.file_size();
    EXPECT_GT(spilled, 200000u) << "finished tiles should be on disk before the end";
    from_mem = Finish(a);
    auto s = b.FinalizeToFiles({(dir / "m.ply"), (dir / "m.pcd")}, &sample, 1000);
    ASSERT_TRUE(s.ok()) << s.status().message();
    summary = *s;
    second = Finish(c);
    auto again = b.Finalize();
    ASSERT_FALSE(again.ok());
    EXPECT_NE(again.status().message().find("already finalized"), std::string::npos) << again.status().message();
    const Status late = b.AddFrame(last_gt, cv::Mat(), last_image, k, Pose3::Identity());
    ASSERT_FALSE(late.ok());
    EXPECT_NE(late.message().find("already finalized"), std::string::npos) << late.message();
  }
  for (const auto& e : std::filesystem::directory_iterator(dir / "spill")) {
    EXPECT_EQ(e.path().filename(), ".movedepth_fusion_stale") << "the fusers remove their own spill folders only";
  }
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path() << " left behind";
  }
  EXPECT_EQ(second.size(), from_mem.size());
  std::printf("streaming fusion: %zu points in %d tiles, %zu outliers removed\n", summary.points, summary.tiles,
              summary.outliers_removed);
  ASSERT_GT(from_mem.size(), 20000u);
  EXPECT_GT(summary.tiles, 4);
  EXPECT_GT(summary.outliers_removed, 0u);
  ASSERT_EQ(summary.points, from_mem.size());
  for (auto back : {ReadPly((dir / "m.ply")), ReadPcd((dir / "m.pcd"))}) {
    ASSERT_TRUE(back.ok()) << back.status().message();
    ASSERT_EQ(back->size(), from_mem.size());
    for (size_t i = 0; i < from_mem.size(); i += 97) {
      EXPECT_EQ((*back)[i].position, from_mem[i].position) << i;
      EXPECT_EQ((*back)[i].r, from_mem[i].r) << i;
      EXPECT_EQ((*back)[i].g, from_mem[i].g) << i;
      EXPECT_EQ((*back)[i].b, from_mem[i].b) << i;
      EXPECT_EQ((*back)[i].confidence, from_mem[i].confidence) << i;
    }
  }
  const size_t every = (from_mem.size() + 999) / 1000;
  ASSERT_EQ(sample.size(), (from_mem.size() + every - 1) / every);
  EXPECT_LE(sample.size(), 1000u);
  EXPECT_EQ(sample[1].position, from_mem[every].position);
}

TEST(Fusion, SpillAndOutputErrorsNameThePath) {
  TempDir dir;
  testing::WriteText(dir / "file", "x");
  FusionOptions o;
  o.spill_dir = (dir / "file/sub");  // under a regular file: cannot be created
  MapFuser f(o);
  auto r = f.Finalize();
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find((dir / "file")), std::string::npos) << r.status().message();
  MapFuser g{FusionOptions{}};
  auto bad = g.FinalizeToFiles({(dir / "map.xyz")});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("map.xyz"), std::string::npos) << bad.status().message();
  EXPECT_FALSE(WritePly((dir / "m.pcd"), {}).ok());
  auto missing = MapFuser{FusionOptions{}}.FinalizeToFiles({(dir / "no/such/map.ply")});
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("map.ply"), std::string::npos) << missing.status().message();
  // Invalid options come back from the first call.
  FusionOptions bad_margin;
  bad_margin.outlier_margin_m = bad_margin.outlier_tile_m;
  auto m = MapFuser(bad_margin).Finalize();
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find("outlier_margin_m"), std::string::npos) << m.status().message();
  FusionOptions bad_voxel;
  bad_voxel.voxel_m = 0;
  EXPECT_NE(ValidateFusionOptions(bad_voxel).message().find("voxel_m"), std::string::npos);
  // An empty map is a valid file with no points.
  auto empty = MapFuser{FusionOptions{}}.FinalizeToFiles({(dir / "e.ply"), (dir / "e.pcd")});
  ASSERT_TRUE(empty.ok()) << empty.status().message();
  EXPECT_EQ(empty->points, 0u);
  for (auto back : {ReadPly(dir / "e.ply"), ReadPcd(dir / "e.pcd")}) {
    ASSERT_TRUE(back.ok()) << back.status().message();
    EXPECT_TRUE(back->empty());
  }
}

}  // namespace
}  // namespace movedepth
