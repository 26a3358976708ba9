// Mapping benchmarks: pose-graph solve time against the number of frames, fusion throughput, and
// fusion memory against the sequence length (streaming: the working set must stay flat).
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "movedepth/mapping/fusion.h"
#include "movedepth/mapping/geometric_refinement.h"
#include "movedepth/mapping/odometry.h"
#include "movedepth/mapping/pose_graph.h"

namespace {

using movedepth::Pose3;

// A noisy odometry chain (1 m steps, a slow turn) with consecutive and skip edges.
void BuildGraph(int n, std::vector<Pose3>* poses, std::vector<movedepth::PoseGraphEdge>* edges) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n01(0, 1);
  std::vector<Pose3> gt(1, Pose3::Identity());
  for (int i = 1; i < n; ++i) {
    Pose3 step = Pose3::Identity();
    step.translation() = Eigen::Vector3d(0, 0, 1.0);
    step.linear() = Eigen::AngleAxisd(0.01 * std::sin(0.01 * i), Eigen::Vector3d::UnitY()).matrix();
    gt.push_back(gt.back() * step);
  }
  auto noisy = [&](const Pose3& rel) {
    Pose3 r = rel;
    r.translation() += 0.05 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    r.linear() = r.linear() * Eigen::AngleAxisd(0.005 * n01(rng), Eigen::Vector3d::UnitY()).matrix();
    return r;
  };
  poses->assign(1, Pose3::Identity());
  edges->clear();
  for (int i = 1; i < n; ++i) {
    const Pose3 rel = noisy(gt[i - 1].inverse() * gt[i]);
    poses->push_back(poses->back() * rel);
    edges->push_back({i - 1, i, rel, 0.05, 0.005});
    if (i >= 2) edges->push_back({i - 2, i, noisy(gt[i - 2].inverse() * gt[i]), 0.07, 0.007});
  }
}

void BM_PoseGraph(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  std::vector<Pose3> init;
  std::vector<movedepth::PoseGraphEdge> edges;
  BuildGraph(n, &init, &edges);
  int iterations = 0;
  for (auto _ : state) {
    std::vector<Pose3> poses = init;
    auto s = movedepth::OptimizePoseGraph(poses, edges);
    if (!s.ok()) {
      state.SkipWithError(s.status().message().c_str());
      break;
    }
    iterations = s->iterations;
  }
  state.counters["edges"] = static_cast<double>(edges.size());
  state.counters["solver_iterations"] = iterations;
}
BENCHMARK(BM_PoseGraph)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond)->UseRealTime();

// A 640x192 frame looking down a street: ground below, walls either side, far plane ahead.
void StreetFrame(cv::Mat* depth, cv::Mat* unc, cv::Mat* bgr, movedepth::Intrinsics* k) {
  *k = movedepth::Intrinsics{360, 360, 319.5, 95.5, 640, 192};
  *depth = cv::Mat(192, 640, CV_32F);
  *unc = cv::Mat(192, 640, CV_32F, cv::Scalar(0.2f));
  *bgr = cv::Mat(192, 640, CV_8UC3, cv::Scalar(90, 120, 150));
  for (int v = 0; v < 192; ++v) {
    for (int u = 0; u < 640; ++u) {
      const double x = (u - k->cx) / k->fx, y = (v - k->cy) / k->fy;
      double z = 40.0;
      if (y > 1e-3) z = std::min(z, 1.65 / y);                   // ground
      if (std::abs(x) > 1e-3) z = std::min(z, 6.0 / std::abs(x));  // walls 6 m either side
      depth->at<float>(v, u) = static_cast<float>(z);
    }
  }
}

void BM_Fusion(benchmark::State& state) {
  cv::Mat depth, unc, bgr;
  movedepth::Intrinsics k;
  StreetFrame(&depth, &unc, &bgr, &k);
  movedepth::FusionOptions o;
  o.outlier_neighbours = 0;  // AddFrame alone; Finalize is timed in BM_FusionMemory
  double pixels = 0;
  int frame = 0;
  movedepth::MapFuser fuser(o);
  for (auto _ : state) {
    Pose3 p = Pose3::Identity();
    p.translation() = Eigen::Vector3d(0, 0, 1.2 * frame++);
    if (!fuser.AddFrame(depth, unc, bgr, k, p).ok()) state.SkipWithError("AddFrame failed");
    pixels += (640 / o.pixel_stride) * (192 / o.pixel_stride);
  }
  state.counters["input_points_per_s"] = benchmark::Counter(pixels, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Fusion)->Unit(benchmark::kMillisecond)->UseRealTime();

// kB from /proc/self/status, e.g. "VmHWM" (peak resident set) or "VmRSS".
double ProcStatusKb(const std::string& key) {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(key + ":", 0) == 0) return std::stod(line.substr(key.size() + 1));
  }
  return 0;
}

// Fuses N frames of a straight drive (1.2 m per frame), finished tiles spilled to disk, and
// streams the map (outlier removal included) into a PLY file; reports the peak resident memory
// the whole run added (the kernel's high-water mark is reset first), the active (not yet
// flushed) voxels, and the map points written (the output, which grows with the drive).
void BM_FusionMemory(benchmark::State& state) {
  const int frames = static_cast<int>(state.range(0));
  cv::Mat depth, unc, bgr;
  movedepth::Intrinsics k;
  StreetFrame(&depth, &unc, &bgr, &k);
  double peak_mb = 0, active = 0, points = 0, outlier_s = 0, write_s = 0;
  for (auto _ : state) {
    std::ofstream("/proc/self/clear_refs") << "5";  // resets VmHWM to the current RSS
    const double base = ProcStatusKb("VmRSS");
    movedepth::FusionOptions o;
    o.spill_dir = "/tmp";
    movedepth::MapFuser fuser(o);
    for (int f = 0; f < frames; ++f) {
      Pose3 p = Pose3::Identity();
      p.translation() = Eigen::Vector3d(0, 0, 1.2 * f);
      if (!fuser.AddFrame(depth, unc, bgr, k, p).ok()) state.SkipWithError("AddFrame failed");
    }
    active = static_cast<double>(fuser.active_voxels());
    const std::string ply = "/tmp/movedepth_bench_map_" + std::to_string(::getpid()) + ".ply";
    auto written = fuser.FinalizeToFiles({ply});
    if (!written.ok()) state.SkipWithError(written.status().message().c_str());
    points = written.ok() ? static_cast<double>(written->points) : 0.0;
    outlier_s = written.ok() ? written->outlier_seconds : 0.0;
    write_s = written.ok() ? written->write_seconds : 0.0;
    std::remove(ply.c_str());
    peak_mb = (ProcStatusKb("VmHWM") - base) / 1024.0;
  }
  state.counters["peak_added_rss_mb"] = peak_mb;
  state.counters["active_voxels_at_end"] = active;
  state.counters["map_points"] = points;
  state.counters["outlier_statistics_s"] = outlier_s;
  state.counters["filter_and_write_s"] = write_s;
  state.counters["map_mb_at_20_bytes_per_point"] = points * 20 / 1e6;
}
BENCHMARK(BM_FusionMemory)->Arg(100)->Arg(400)->Arg(1600)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

// Tracking + two-view refinement (+ windowed bundle adjustment) per frame on the real KITTI drive (1242 x 375); the code is
// single-threaded (OpenCV may use its own threads inside): corners, KLT both ways, RANSAC, Ceres refinement.
// Skips (with a message) where ../shared/data is absent.
void BM_GeometricRefinement(benchmark::State& state) {
  const std::string dir = std::string(MOVEDEPTH_SHARED_DATA_DIR) + "/kitti_raw/2011_09_26/2011_09_26_drive_0013_sync/image_02/data/";
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 20; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "%010d.png", i);
    cv::Mat img = cv::imread(dir + name);
    if (img.empty()) break;
    frames.push_back(img);
  }
  if (frames.size() < 2) {
    state.SkipWithError("the real KITTI drive in ../shared/data is absent");
    return;
  }
  const movedepth::Intrinsics k{721.5377, 721.5377, 609.5593, 172.854, frames[0].cols, frames[0].rows};
  int64_t done = 0;
  for (auto _ : state) {
    auto odo = movedepth::MetricOdometry::Create(movedepth::OdometryOptions{}).value();
    movedepth::GeometricRefinementOptions go;
    go.ba_window = static_cast<int>(state.range(0));
    odo->AddRefinement(std::make_unique<movedepth::GeometricRefinement>(go));
    for (size_t i = 0; i < frames.size(); ++i) {
      movedepth::OdometryFrame f;
      f.timestamp_s = 0.1 * i;
      f.known_speed_mps = 12.0;
      f.image = frames[i];
      f.intrinsics = k;
      f.cam_prev_from_cam_cur_units.translation() = Eigen::Vector3d(0, 0, 0.04);
      if (!odo->AddFrame(f).ok()) state.SkipWithError("AddFrame failed");
    }
    benchmark::DoNotOptimize(odo->Finish());
    done += static_cast<int64_t>(frames.size());
  }
  state.SetItemsProcessed(done);
  // seconds per frame (the inverse rate), shown as e.g. "20.1m" = 20.1 ms
  state.counters["s_per_frame"] =
      benchmark::Counter(static_cast<double>(done), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
// Arg: the bundle-adjustment window (0 = pairwise only).
BENCHMARK(BM_GeometricRefinement)->Arg(0)->Arg(7)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_MAIN();
