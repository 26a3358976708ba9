// Pose graph, scale, fusion and point-cloud export.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <set>
#include <tuple>

#include "movedepth/core/file_util.h"
#include "movedepth/core/sources.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/alignment.h"
#include "movedepth/mapping/fusion.h"
#include "movedepth/mapping/pose_graph.h"
#include "movedepth/mapping/scale.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;

std::string SampleDrive() { return std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync"; }

// The sample's dense ground-truth depth of frame i (metres).
Result<cv::Mat> SampleGtDepth(int i) {
  char name[32];
  std::snprintf(name, sizeof(name), "/%010d.png", i);
  return ReadDepthPng(SampleDrive() + "/proj_depth/groundtruth/image_02" + name);
}

// Frame i of the sample: its colour image, dense GT depth (metres) and GT world_from_cam.
struct SampleFrame {
  cv::Mat image, gt;
  Pose3 pose = Pose3::Identity();
};
SampleFrame LoadSampleFrame(FrameSource& src, int i) {
  SampleFrame s;
  auto f = src.Read(i);
  auto gt = SampleGtDepth(i);
  auto pose = src.GroundTruthWorldFromCam(i);
  EXPECT_TRUE(f.ok() && gt.ok() && pose.has_value()) << "sample frame " << i;
  if (f.ok()) s.image = f->image;
  if (gt.ok()) s.gt = *gt;
  if (pose) s.pose = *pose;
  return s;
}

std::vector<MapPoint> Finish(MapFuser& f) {
  Result<std::vector<MapPoint>> r = f.Finalize();
  EXPECT_TRUE(r.ok()) << r.status().message();
  return r.ok() ? *std::move(r) : std::vector<MapPoint>{};
}

TEST(PoseGraph, LowersAteOfNoisyOdometryAndKeepsStopsStill) {
  // Ground truth: drive 40 frames forward with a gentle turn, standing still for frames 15..24.
  std::vector<Pose3> gt(1, Pose3::Identity());
  for (int i = 1; i < 40; ++i) {
    Pose3 step = Pose3::Identity();
    const bool stopped = i >= 15 && i < 25;
    step.translation() = Eigen::Vector3d(0, 0, stopped ? 0.0 : 1.0);
    step.linear() = Eigen::AngleAxisd(stopped ? 0.0 : 0.01, Eigen::Vector3d::UnitY()).matrix();
    gt.push_back(gt.back() * step);
  }
  std::mt19937 rng(3);
  std::normal_distribution<double> n01(0, 1);
  auto noisy = [&](const Pose3& rel, double st, double sr) {
    Pose3 r = rel;
    r.translation() += st * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    r.linear() = r.linear() * Eigen::AngleAxisd(sr * n01(rng), Eigen::Vector3d(n01(rng), n01(rng), n01(rng)).normalized()).matrix();
    return r;
  };
  std::vector<PoseGraphEdge> edges;
  std::vector<Pose3> odom(1, Pose3::Identity());
  for (int i = 1; i < 40; ++i) {
    const Pose3 rel = noisy(gt[i - 1].inverse() * gt[i], 0.08, 0.01);
    odom.push_back(odom.back() * rel);
    edges.push_back({i - 1, i, rel, 0.08, 0.01});
    if (i >= 2) edges.push_back({i - 2, i, noisy(gt[i - 2].inverse() * gt[i], 0.08, 0.01), 0.08, 0.01});
    const bool stopped = i >= 15 && i < 25;
    if (stopped && i > 15) edges.push_back({i - 1, i, Pose3::Identity(), 0.002, 0.0005});
  }
  const double before = ComputeAte(odom, gt, AlignmentKind::kNone)->rmse_m;
  std::vector<Pose3> opt = odom;
  auto s = OptimizePoseGraph(opt, edges);
  ASSERT_TRUE(s.ok()) << s.status().message();
  const double after = ComputeAte(opt, gt, AlignmentKind::kNone)->rmse_m;
  std::printf("pose graph: ATE %.3f m -> %.3f m, cost %.2f -> %.2f in %d iterations\n", before, after,
              s->initial_cost, s->final_cost, s->iterations);
  EXPECT_LT(after, before);
  EXPECT_LT(s->final_cost, s->initial_cost);
  double creep = 0;
  for (int i = 16; i < 25; ++i) creep = std::max(creep, (opt[i].translation() - opt[15].translation()).norm());
  EXPECT_LT(creep, 0.02);
  EXPECT_TRUE(opt[0].isApprox(Pose3::Identity(), 1e-12));  // the first pose is fixed
  EXPECT_FALSE(OptimizePoseGraph(opt, {{0, 99, Pose3::Identity(), 1, 1}}).ok());
}

TEST(Scale, GroundPlaneAndSpeed) {
  const Intrinsics k{371.2, 368.6, 319.5, 95.5, 640, 192};
  // A flat road 1.65 units below the camera (y down): depth z = 1.65 fy / (v - cy).
  cv::Mat depth(192, 640, CV_32F, cv::Scalar(0));
  for (int v = 100; v < 192; ++v)
    for (int u = 0; u < 640; ++u) depth.at<float>(v, u) = static_cast<float>(1.65 * k.fy / (v - k.cy));
  auto g = FitGroundPlane(depth, k);
  ASSERT_TRUE(g.ok()) << g.status().message();
  EXPECT_NEAR(g->height, 1.65, 1e-3);
  EXPECT_NEAR(g->normal.y(), -1.0, 1e-3);
  EXPECT_FALSE(FitGroundPlane(cv::Mat(192, 640, CV_32F, cv::Scalar(0)), k).ok());
  EXPECT_NEAR(*ScaleFromSpeed(10.0, 0.1, 0.05), 20.0, 1e-12);
  EXPECT_FALSE(ScaleFromSpeed(10.0, 0.1, 0.0).has_value());
  ScaleSmoother sm(5);
  for (double v : {2.0, 2.1, 50.0, 1.9, 2.0}) sm.Add(v);
  EXPECT_DOUBLE_EQ(sm.Current(1.0), 2.0);  // the outlier does not move the median
}

// Camera-height scaling on a whole synthetic sequence: its dense GT depth divided by an unknown
// factor plays the network's depth; the smoothed scale must recover the factor within 2%.
TEST(Scale, CameraHeightRecoversTheScaleOfASyntheticSequence) {
  auto src = KittiRawSource::Open(SampleDrive(), 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  const Intrinsics k = (*src)->intrinsics();
  const double truth = 7.3;  // metres per "network unit"
  ScaleSmoother smoother(15);
  std::vector<double> per_frame;
  for (int i = 0; i < (*src)->NumFrames(); ++i) {
    auto d = SampleGtDepth(i);
    ASSERT_TRUE(d.ok()) << d.status().message();
    auto g = FitGroundPlane(*d / truth, k);
    if (!g.ok()) continue;
    per_frame.push_back(1.65 / g->height);
    smoother.Add(per_frame.back());
  }
  ASSERT_GE(per_frame.size(), 30u);
  const double est = smoother.Current(0);
  std::sort(per_frame.begin(), per_frame.end());
  std::printf("camera-height scale: %.4f (true %.1f, error %.2f%%), per frame %.3f..%.3f over %zu frames\n", est,
              truth, 100 * (est / truth - 1), per_frame.front(), per_frame.back(), per_frame.size());
  EXPECT_NEAR(est / truth, 1.0, 0.02);
}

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

TEST(Scale, SpeedLogInterpolatesAndRejectsBadLines) {
  TempDir dir;
  testing::WriteText(dir / "s.csv", "timestamp_s,speed_mps\n# a comment\n10.0,2.0\n10.5, 4.0\n11.0\t4.0\n");
  auto log = SpeedLog::Load(dir / "s.csv");
  ASSERT_TRUE(log.ok()) << log.status().message();
  EXPECT_EQ(log->size(), 3u);
  EXPECT_DOUBLE_EQ(*log->At(10.0), 2.0);
  EXPECT_DOUBLE_EQ(*log->At(10.25), 3.0);
  EXPECT_DOUBLE_EQ(*log->At(11.0), 4.0);
  EXPECT_FALSE(log->At(9.99).has_value());   // outside the logged span: unknown
  EXPECT_FALSE(log->At(11.01).has_value());
  struct Case {
    std::string text, expect;
  } cases[] = {{"0,1\n1,x\n", "s.csv:2: expected 'timestamp_s,speed_mps'"},
               {"0,1\n0,2\n", "s.csv:2: timestamps must increase"},
               {"0,1\n1,-2\n", "s.csv:2: speed -2 m/s is negative"},
               {"0,1\n1,nan\n", "s.csv:2:"},
               {"0,1,2\n1,1\n", "s.csv:1:"},
               {"0,1\n1,,2\n", "s.csv:2: empty field"},
               {"0,1\n1,2,\n", "s.csv:2: empty field"},
               {"0,1\n", "at least 2 samples"},
               {"", "at least 2 samples"}};
  for (const Case& c : cases) {
    testing::WriteText(dir / "s.csv", c.text);
    auto bad = SpeedLog::Load(dir / "s.csv");
    ASSERT_FALSE(bad.ok()) << c.text;
    EXPECT_NE(bad.status().message().find(c.expect), std::string::npos) << bad.status().message();
  }
  EXPECT_EQ(SpeedLog::Load(dir / "none.csv").status().code(), StatusCode::kNotFound);
}

// The tiled, parallel outlier removal keeps what PCL's StatisticalOutlierRemoval over the whole
// map keeps (the same rule; tiles with a margin only bound the neighbour search).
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
