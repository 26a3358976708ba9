// `movedepth reconstruct`: front end -> metric scale -> pose graph -> fusion -> rendering.
// Streaming: per-frame depth goes to disk as it is made and is read back for fusion after the
// pose graph, so memory does not grow with the drive. Every artefact is written under a temporary
// name and renamed when complete.
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "movedepth/apps/commands.h"
#include "map_video.h"
#include "movedepth/apps/output_dir.h"
#include "movedepth/core/config.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/progress.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/alignment.h"
#include "movedepth/mapping/fusion.h"
#include "movedepth/mapping/pose_graph.h"
#include "movedepth/mapping/scale.h"
#include "movedepth/viz/colormap.h"
#include "movedepth/viz/video.h"

#ifdef MOVEDEPTH_HAVE_TORCH
#include "movedepth/core/depth_estimator.h"
#endif

namespace movedepth {
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); }
namespace fs = std::filesystem;

Result<ReconstructConfig> EffectiveConfig(const ReconstructOptions& o) {
  ReconstructConfig c;
  if (!o.config_path.empty()) {
    MOVEDEPTH_ASSIGN_OR_RETURN(c, LoadReconstructConfig(o.config_path));
  }
  if (o.kind) c.input.kind = *o.kind;
  if (o.camera) c.input.camera = *o.camera;
  if (o.max_frames) c.input.max_frames = *o.max_frames;
  if (o.threads) c.threads = *o.threads;
  if (o.speed_csv) c.scale.speed_csv = *o.speed_csv;
  MOVEDEPTH_RETURN_IF_ERROR(ParseSourceKind(c.input.kind).status());
  if (c.input.camera < 0 || c.input.camera > 3) return InvalidArgument("--camera must be 0..3");
  if (c.input.max_frames < 0) return InvalidArgument("--max-frames must be >= 0");
  if (c.threads < 1) return InvalidArgument("--threads must be >= 1");
  return c;
}


}  // namespace

Status RunReconstruct(const ReconstructOptions& o) {
#ifndef MOVEDEPTH_HAVE_TORCH
  return Unimplemented("this build has no depth network (MOVEDEPTH_WITH_TORCH=OFF)");
#else
  const auto t_start = Clock::now();
  if (o.input.empty()) return InvalidArgument("--input: no input given");
  MOVEDEPTH_ASSIGN_OR_RETURN(ReconstructConfig config, EffectiveConfig(o));
  nlohmann::json stages = nlohmann::json::array();
  auto stage_done = [&](const char* name, Clock::time_point t) { stages.push_back({{"stage", name}, {"seconds", Seconds(t)}}); };

  // ---- Open input and model before the output folder is touched (bad input leaves nothing).
  auto t = Clock::now();
  FrameSourceOptions so;
  so.path = o.input;
  so.kind = ParseSourceKind(config.input.kind).value();
  so.calib_path = o.calib;
  so.camera = config.input.camera;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<FrameSource> opened, OpenFrameSource(so));
  FrameSource& source = *opened;
  if (o.model.empty()) return InvalidArgument("--model: no network checkpoint given (the sample model is data_samples/model_lite.ckpt)");
  EstimatorOptions eo;
  eo.threads = config.threads;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<DepthEstimator> est, DepthEstimator::Load(o.model, eo, o.expected_profile));
  std::optional<SpeedLog> speed_log;
  if (!config.scale.speed_csv.empty()) {
    Result<SpeedLog> sl = SpeedLog::Load(config.scale.speed_csv);
    if (!sl.ok()) return sl.status().WithContext("scale.speed_csv");
    speed_log = std::move(sl).value();
  }
  stage_done("open", t);
  MOVEDEPTH_RETURN_IF_ERROR(PrepareOutputDir(o.out_dir, o.overwrite));
  for (const char* sub : {"/depth", "/uncertainty", "/videos"}) fs::create_directories(o.out_dir + sub);

  const std::string log_tmp = o.out_dir + "/run.log.partial";
  auto file_sink = std::make_shared<spdlog::sinks::basic_file_sink_mt>(log_tmp, true);
  auto console = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
  console->set_level(spdlog::level::warn);
  spdlog::logger log("reconstruct", {console, file_sink});
  spdlog::logger file_log("reconstruct", file_sink);
  for (spdlog::logger* l : {&log, &file_log}) {
    l->set_level(spdlog::level::info);
    l->flush_on(spdlog::level::info);
  }
  log.info("input {} -> output {}", o.input, o.out_dir);
  log.info("{}", source.Describe());
  log.info("model {} (profile {}, {} parameters)", o.model, est->profile().name, est->num_parameters());
  auto fail = [&](const Status& s) {
    file_log.error("{}", s.message());
    return s;
  };

  // ---- Front end + metric scale, streaming.
  t = Clock::now();
  const int first = config.input.first_frame;
  if (first >= source.NumFrames()) {
    return fail(InvalidArgument("input.first_frame = " + std::to_string(first) + " but " + o.input + " has " +
                                std::to_string(source.NumFrames()) + " frames"));
  }
  int end = source.NumFrames();
  if (config.input.max_frames > 0) end = std::min(end, first + config.input.max_frames);
  const Intrinsics k = source.intrinsics();
  Progress progress("depth", end - first);
  progress.set_enabled(o.progress);
  ScaleSmoother smoother(config.scale.smoothing_window);
  std::vector<int> indices;          // source indices of the frames kept
  std::vector<double> timestamps;
  std::vector<Pose3> world_from_cam;  // chained odometry, metres
  std::vector<PoseGraphEdge> edges;
  std::vector<bool> is_static;
  struct FrameRecord {
    std::optional<double> known_speed_mps;
    double front_end_speed_mps = 0, metres_per_unit = 0, mean_uncertainty = 0, range_half_width = 0;
  };
  std::vector<FrameRecord> records;
  nlohmann::json skipped = nlohmann::json::array();
  std::string scale_source_used = "fallback";
  std::optional<Frame> prev, prev2;
  bool prev_edge_static = true;
  double prev_edge_m = 0.0;  // metric length of the last consecutive edge
  int speed_estimates = 0, height_estimates = 0, skip_edges = 0;
  for (int i = first; i < end; ++i) {
    Result<Frame> fr = source.Read(i);
    if (!fr.ok()) {
      if (fr.status().code() == StatusCode::kOutOfRange) break;
      if (config.input.on_bad_frame == BadFramePolicy::kStop) return fail(fr.status().WithContext("input.on_bad_frame = stop"));
      log.warn("skipping bad frame: {}", fr.status().message());
      skipped.push_back({{"index", i}, {"error", fr.status().message()}});
      continue;
    }
    Frame& f = *fr;
    if (speed_log) f.speed_mps = speed_log->At(f.timestamp_s);  // the user's log replaces the input's
    const double dt = prev ? f.timestamp_s - prev->timestamp_s : 0.0;
    const bool use_speed = config.scale.source != "camera_height" && f.speed_mps.has_value();
    EstimateOptions opts;
    if (use_speed && prev) opts.metric_translation_m = *f.speed_mps * dt;
    Result<DepthEstimate> r = est->Estimate(prev ? &prev->image : nullptr, f.image, k, opts);
    if (!r.ok()) return fail(r.status().WithContext("frame " + std::to_string(i)));
    const double t_norm = r->cam_prev_from_cam_cur.translation().norm();
    // Scale: known speed, else camera height over the fitted ground plane.
    std::optional<double> s_frame;
    if (use_speed && prev) s_frame = ScaleFromSpeed(*f.speed_mps, dt, t_norm);
    if (s_frame) {
      ++speed_estimates;
    } else if (config.scale.source != "speed") {
      cv::Mat small;
      cv::resize(r->depth_fused, small, cv::Size(), 0.5, 0.5, cv::INTER_NEAREST);
      auto g = FitGroundPlane(small, k.Resized(small.cols, small.rows));
      if (g.ok() && g->height > 0) {
        s_frame = config.scale.camera_height_m / g->height;
        ++height_estimates;
      }
    }
    if (s_frame) smoother.Add(*s_frame);
    const double scale = smoother.Current(config.scale.fallback_ratio);
    // Relative motion in metres; static frames (slow known speed, or tiny motion) are zero motion.
    Pose3 prev_from_cur = r->cam_prev_from_cam_cur;
    if (use_speed && prev && t_norm > 1e-9) {
      // Velocity-scaled: the network gives the direction, the known speed the length.
      prev_from_cur.translation() *= (*f.speed_mps * dt) / t_norm;
    } else {
      prev_from_cur.translation() *= scale;
    }
    const double speed_est = dt > 0 ? prev_from_cur.translation().norm() / dt : 0.0;
    const bool stat = prev && (f.speed_mps ? *f.speed_mps < config.scale.static_speed_mps
                                           : speed_est < config.scale.static_speed_mps);
    if (stat) prev_from_cur = Pose3::Identity();
    const int n = static_cast<int>(indices.size());
    world_from_cam.push_back(n == 0 ? Pose3::Identity() : world_from_cam.back() * prev_from_cur);
    const double mean_u = cv::mean(r->uncertainty)[0];
    const double step_m = prev_from_cur.translation().norm();
    if (n > 0) {
      edges.push_back({n - 1, n, prev_from_cur, stat ? 0.002 : 0.02 + 0.1 * step_m * (0.5 + mean_u), stat ? 0.0005 : 0.004});
    }
    if (config.mapping.skip_edges && n > 1 && prev2 && !stat && !prev_edge_static) {
      // Skip edge (t-2, t): rotation and direction from the pose network on that pair, length the
      // sum of the two metric steps (the network never saw two-frame gaps in training).
      Result<Pose3> skip = est->EstimatePose(prev2->image, f.image);
      if (!skip.ok()) return fail(skip.status().WithContext("frame " + std::to_string(i)));
      Pose3 p2_from_cur = *skip;
      const double norm = p2_from_cur.translation().norm();
      if (norm > 1e-9) {
        const double len = prev_edge_m + step_m;
        p2_from_cur.translation() *= len / norm;
        edges.push_back({n - 2, n, p2_from_cur, 0.03 + 0.1 * len * (0.5 + mean_u), 0.006});
        ++skip_edges;
      }
    }
    prev_edge_static = stat || n == 0;
    prev_edge_m = step_m;
    is_static.push_back(stat);
    records.push_back({f.speed_mps, speed_est, scale, mean_u, r->range_half_width});
    indices.push_back(i);
    timestamps.push_back(f.timestamp_s);
    MOVEDEPTH_RETURN_IF_ERROR(WriteDepthPng(o.out_dir + "/depth/" + FrameFileName(n, "png"), r->depth_fused * scale));
    MOVEDEPTH_RETURN_IF_ERROR(WriteUnitPng(o.out_dir + "/uncertainty/" + FrameFileName(n, "png"), r->uncertainty));
    prev2 = std::move(prev);
    prev = std::move(f);
    progress.Update(i - first + 1);
  }
  progress.Finish();
  stage_done("depth_and_scale", t);
  const int n = static_cast<int>(indices.size());
  if (n == 0) return fail(InvalidArgument(o.input + ": no frame could be read"));
  scale_source_used = speed_estimates > 0 ? "speed" : height_estimates > 0 ? "camera_height" : "fallback_ratio";
  log.info("{} frames; scale from {} ({} speed, {} camera-height estimates); {} pose-graph edges ({} skip)", n,
           scale_source_used, speed_estimates, height_estimates, edges.size(), skip_edges);

  // ---- Pose graph.
  t = Clock::now();
  nlohmann::json pg = nullptr;
  if (config.mapping.pose_graph && n > 2) {
    MOVEDEPTH_ASSIGN_OR_RETURN(PoseGraphSummary s, OptimizePoseGraph(world_from_cam, edges));
    pg = {{"initial_cost", s.initial_cost}, {"final_cost", s.final_cost}, {"iterations", s.iterations},
          {"seconds", s.seconds}, {"edges", edges.size()}, {"skip_edges", skip_edges}};
    log.info("pose graph: cost {:.3f} -> {:.3f}, {} iterations", s.initial_cost, s.final_cost, s.iterations);
  }
  stage_done("pose_graph", t);
  // Per-frame velocity and scale: what the front end measured and the optimised trajectory's speed.
  std::string csv =
      "# movedepth reconstruct: one row per frame. speeds m/s; metres_per_unit = metric scale of the network depth;\n"
      "# known_speed_mps empty where the input has none; velocity_mps from the written trajectory (after the pose graph)\n"
      "frame,source_index,timestamp_s,known_speed_mps,front_end_speed_mps,velocity_mps,metres_per_unit,static,"
      "mean_uncertainty,range_half_width\n";
  for (int j = 0; j < n; ++j) {
    const double dt = j > 0 ? timestamps[j] - timestamps[j - 1] : 0.0;
    const double v = dt > 0 ? (world_from_cam[j].translation() - world_from_cam[j - 1].translation()).norm() / dt : 0.0;
    const FrameRecord& rec = records[j];
    char row[320];
    std::snprintf(row, sizeof(row), "%d,%d,%.6f,%s,%.4f,%.4f,%.6g,%d,%.4f,%.4f\n", j, indices[j], timestamps[j],
                  rec.known_speed_mps ? std::to_string(*rec.known_speed_mps).c_str() : "", rec.front_end_speed_mps, v,
                  rec.metres_per_unit, is_static[j] ? 1 : 0, rec.mean_uncertainty, rec.range_half_width);
    csv += row;
  }
  MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(o.out_dir + "/frames.csv", csv));
  std::vector<TimedPose> timed;
  for (int i = 0; i < n; ++i) timed.push_back({timestamps[i], world_from_cam[i]});
  MOVEDEPTH_RETURN_IF_ERROR(WriteKittiTrajectory(o.out_dir + "/trajectory_kitti.txt", world_from_cam));
  MOVEDEPTH_RETURN_IF_ERROR(WriteTumTrajectory(o.out_dir + "/trajectory_tum.txt", timed,
      "movedepth reconstruct: world_from_cam of every frame\nunits: seconds, metres; world = the camera at the first frame "
      "(x right, y down, z forward)\nformat: timestamp tx ty tz qx qy qz qw (Hamilton, x y z w)\nscale source: " + scale_source_used));

  // ---- Fusion and the depth video in one pass (depth read back from disk, optimised poses).
  t = Clock::now();
  FusionOptions fo;
  fo.voxel_m = config.mapping.voxel_m;
  fo.min_depth_m = config.mapping.min_depth_m;
  fo.max_depth_m = config.mapping.max_depth_m;
  fo.max_uncertainty = config.mapping.max_uncertainty;
  fo.pixel_stride = config.mapping.pixel_stride;
  fo.outlier_neighbours = config.mapping.outlier_neighbours;
  fo.outlier_std = config.mapping.outlier_std;
  fo.outlier_tile_m = config.mapping.outlier_tile_m;
  fo.threads = config.threads;
  fo.spill_dir = o.out_dir;  // finished map tiles wait on disk (removed when fusion ends)
  MapFuser fuser(fo);
  const double fps = n > 1 && timestamps.back() > timestamps.front() ? (n - 1) / (timestamps.back() - timestamps.front()) : 10.0;
  std::unique_ptr<Mp4Writer> depth_video;
  double read_s = 0, add_s = 0, video_s = 0;
  for (int j = 0; j < n; ++j) {
    auto tj = Clock::now();
    MOVEDEPTH_ASSIGN_OR_RETURN(Frame f, source.Read(indices[j]));
    MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat d, ReadDepthPng(o.out_dir + "/depth/" + FrameFileName(j, "png")));
    MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat u, ReadUnitPng(o.out_dir + "/uncertainty/" + FrameFileName(j, "png")));
    read_s += Seconds(tj);
    tj = Clock::now();
    MOVEDEPTH_RETURN_IF_ERROR(fuser.AddFrame(d, u, f.image, k, world_from_cam[j]));
    add_s += Seconds(tj);
    tj = Clock::now();
    if (config.render.depth_video) {
      const cv::Mat panel = SideBySide({f.image, ColorizeDepth(d), ColorizeScalar(u, 0.0, 1.0)}, config.render.video_height);
      if (!depth_video) {
        MOVEDEPTH_ASSIGN_OR_RETURN(depth_video, Mp4Writer::Open(o.out_dir + "/videos/depth.mp4", fps, panel.size()));
      }
      MOVEDEPTH_RETURN_IF_ERROR(depth_video->Write(panel));
    }
    video_s += Seconds(tj);
  }
  if (depth_video) MOVEDEPTH_RETURN_IF_ERROR(depth_video->Close());
  auto tf = Clock::now();
  // The map streams from the fuser's tile files into PLY and PCD; only a thinned copy (at most
  // the fly-through's point budget) stays in memory for the rendering.
  MapVideoOptions mv;
  mv.width = config.render.flythrough_width;
  mv.height = config.render.flythrough_height;
  mv.point_size = config.render.point_size;
  std::vector<MapPoint> map;
  MOVEDEPTH_ASSIGN_OR_RETURN(MapSummary ms, fuser.FinalizeToFiles({o.out_dir + "/map.ply", o.out_dir + "/map.pcd"},
                                                                  &map, mv.max_points));
  const double finalize_s = Seconds(tf);
  stage_done("fusion_and_depth_video", t);
  stages.back()["breakdown_seconds"] = {{"read_frames_and_depth", read_s}, {"fuse_frames", add_s},
                                        {"depth_video", video_s}, {"finalize", finalize_s},
                                        {"outlier_statistics", ms.outlier_seconds}, {"filter_and_write_ply_pcd", ms.write_seconds}};
  log.info("fusion: read {:.1f} s, fuse {:.1f} s, depth video {:.1f} s, finalize {:.1f} s (outlier statistics {:.1f} s, "
           "filter + PLY/PCD {:.1f} s)", read_s, add_s, video_s, finalize_s, ms.outlier_seconds, ms.write_seconds);
  log.info("map: {} points ({} outliers removed, {} tiles, largest {} points)", ms.points, ms.outliers_removed, ms.tiles,
           ms.largest_tile_points);

  // ---- Fly-through.
  t = Clock::now();
  if (config.render.flythrough && !map.empty()) {
    MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<Mp4Writer> video,
                               Mp4Writer::Open(o.out_dir + "/videos/map_flythrough.mp4", fps,
                                               cv::Size(mv.width & ~1, mv.height & ~1)));
    MOVEDEPTH_RETURN_IF_ERROR(RenderMapVideo(map, world_from_cam, mv, [&](int, const cv::Mat& img) { return video->Write(img); }));
    MOVEDEPTH_RETURN_IF_ERROR(video->Close());
  }
  stage_done("flythrough", t);

  // ---- Trajectory error against ground truth where the input has it.
  nlohmann::json traj = nullptr;
  std::vector<Pose3> gt;
  for (int idx : indices) {
    if (auto p = source.GroundTruthWorldFromCam(idx)) gt.push_back(*p);
  }
  if (gt.size() == static_cast<size_t>(n) && n > 2) {
    // Ground truth relative to the first kept frame, like ours.
    const Pose3 g0 = gt.front().inverse();
    for (Pose3& p : gt) p = g0 * p;
    auto none = ComputeAte(world_from_cam, gt, AlignmentKind::kNone);
    auto se3 = ComputeAte(world_from_cam, gt, AlignmentKind::kSE3);
    auto sim3 = ComputeAte(world_from_cam, gt, AlignmentKind::kSim3);
    if (none.ok() && se3.ok() && sim3.ok()) {
      traj = {{"ate_rmse_m_no_alignment", none->rmse_m}, {"ate_rmse_m_se3", se3->rmse_m},
              {"ate_rmse_m_sim3", sim3->rmse_m}, {"sim3_scale", sim3->gt_from_est.scale},
              {"scale_error", sim3->gt_from_est.scale - 1.0}, {"gt_distance_m", PathLengthM(gt)}};
      log.info("trajectory vs ground truth: ATE {:.3f} m (no alignment), {:.3f} m (SE3), scale {:.3f}", none->rmse_m,
               se3->rmse_m, sim3->gt_from_est.scale);
    }
  }

  MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(o.out_dir + "/config_effective.yaml", ReconstructConfigToYaml(config)));
  const double total_s = Seconds(t_start);
  const nlohmann::json summary = {
      {"input", {{"path", o.input}, {"kind", SourceKindName(source.kind())}, {"calib", o.calib},
                 {"camera", config.input.camera}, {"description", source.Describe()}}},
      {"source_indices", indices},
      {"fps", fps},
      {"model", {{"path", o.model}, {"profile", est->profile().name}}},
      {"frames", n},
      {"frames_skipped", skipped},
      {"distance_m", PathLengthM(world_from_cam)},
      {"scale_source", scale_source_used},
      {"static_frames", std::count(is_static.begin(), is_static.end(), true)},
      {"map_points", ms.points},
      {"map_outliers_removed", ms.outliers_removed},
      {"pose_graph", pg},
      {"trajectory_error", traj},
      {"stages", stages},
      {"total_seconds", total_s},
      {"frames_per_second", total_s > 0 ? n / total_s : 0.0},
      {"threads", config.threads},
      {"units", "metres; depth PNGs uint16 metres*256; uncertainty PNGs uint16 U*65535 (U = weight of mono depth)"},
  };
  MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(o.out_dir + "/summary.json", summary.dump(2) + "\n"));
  std::string table = "stage timings:";
  for (const auto& s : stages) {
    char line[128];
    std::snprintf(line, sizeof(line), "\n  %-16s %8.2f s", s["stage"].get<std::string>().c_str(), s["seconds"].get<double>());
    table += line;
  }
  char tail[128];
  std::snprintf(tail, sizeof(tail), "\n  %-16s %8.2f s (%.2f frames/s, %d threads)", "total", total_s, n / total_s, config.threads);
  table += tail;
  log.info("{}", table);
  if (o.progress) std::fprintf(stderr, "%s\n", table.c_str());
  log.flush();
  std::error_code ec;
  fs::rename(log_tmp, o.out_dir + "/run.log", ec);
  if (ec) return IoError(o.out_dir + "/run.log: cannot rename log into place (" + ec.message() + ")");
  return Status::Ok();
#endif
}

}  // namespace movedepth
