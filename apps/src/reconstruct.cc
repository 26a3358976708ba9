// `movedepth reconstruct`: the pipeline's table of contents. Each stage is one call (see
// reconstruct_stages.h); this file only orders them, times them and owns the run log.
// Streaming: per-frame depth goes to disk as it is made and is read back for fusion after the
// pose graph, so memory does not grow with the drive. Every artefact is written under a temporary
// name and renamed when complete; run.log stays run.log.partial unless the run succeeded.
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/ansicolor_sink.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "movedepth/apps/commands.h"
#include "movedepth/core/console.h"
#include "movedepth/core/file_util.h"
#include "movedepth/mapping/alignment.h"
#include "summary_schema.h"

#ifdef MOVEDEPTH_HAVE_TORCH
#include "reconstruct_stages.h"
#endif

namespace movedepth {

#ifdef MOVEDEPTH_HAVE_TORCH
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); }

// run.log.partial while the run goes on: info to the file, warnings also to stderr. Close()
// logs a failure (the one exit path) or renames the log into place on success.
class RunLog {
 public:
  explicit RunLog(const ReconstructLayout& layout)
      : layout_(layout),
        file_(std::make_shared<spdlog::sinks::basic_file_sink_mt>(layout.RunLogPartial(), true)),
        console_(std::make_shared<ConsoleSink>(Console(), spdlog::color_mode::automatic)),
        log_("reconstruct", {console_, file_}),
        file_log_("reconstruct", file_) {
    console_->set_level(spdlog::level::warn);
    // Library chatter (libpng, FFmpeg) lands in the log, not on the console.
    const Status routed = SendLibraryOutputTo(layout.RunLogPartial());
    if (!routed.ok()) log_.warn("{}", routed.message());
    for (spdlog::logger* l : {&log_, &file_log_}) {
      l->set_level(spdlog::level::info);
      l->flush_on(spdlog::level::info);
    }
  }
  ~RunLog() { StopSendingLibraryOutput(); }
  spdlog::logger& log() { return log_; }
  Status Close(const Status& run) {
    StopSendingLibraryOutput();
    if (!run.ok()) {
      file_log_.error("{}", run.message());  // the CLI prints it on stderr
      return run;
    }
    log_.flush();
    std::error_code ec;
    std::filesystem::rename(layout_.RunLogPartial(), layout_.RunLog(), ec);
    if (ec) return IoError(layout_.RunLog() + ": cannot rename log into place (" + ec.message() + ")");
    return Status::Ok();
  }

 private:
  const ReconstructLayout& layout_;
  std::shared_ptr<spdlog::sinks::basic_file_sink_mt> file_;
  using ConsoleSink = spdlog::sinks::ansicolor_sink<spdlog::details::console_mutex>;
  std::shared_ptr<ConsoleSink> console_;
  spdlog::logger log_, file_log_;
};

// How the written depth was scaled: per-frame spread of the motion and depth scales (std / mean)
// and the camera-height / motion ratio.
nlohmann::json DepthScaleSummary(const OdometryResult& od) {
  std::vector<double> motion, depth, ratio;
  int from_height = 0;
  for (const OdometryFrameRecord& r : od.track.frames) {
    motion.push_back(r.metres_per_unit);
    depth.push_back(r.depth_metres_per_unit);
    if (r.height_metres_per_unit > 0) ratio.push_back(r.height_metres_per_unit / r.metres_per_unit);
    from_height += r.depth_from_height;
  }
  auto spread = [](const std::vector<double>& v) {
    if (v.empty()) return 0.0;
    double m = 0, q = 0;
    for (double x : v) m += x;
    m /= v.size();
    for (double x : v) q += (x - m) * (x - m);
    return m > 0 ? std::sqrt(q / v.size()) / m : 0.0;
  };
  std::sort(ratio.begin(), ratio.end());
  return {{"frames_depth_from_camera_height", from_height},
          {"motion_scale_spread", spread(motion)},
          {"depth_scale_spread", spread(depth)},
          {"median_height_over_motion_scale", ratio.empty() ? nlohmann::json(nullptr) : nlohmann::json(ratio[ratio.size() / 2])}};
}

Status RunStages(const ReconstructOptions& o, const ReconstructConfig& config, reconstruct::Inputs& in,
                 const ReconstructLayout& layout, spdlog::logger& log, reconstruct::StageTimes& times, Clock::time_point t_start) {
  using namespace reconstruct;  // NOLINT: the stages
  log.info("input {} -> output {}", o.input, o.out_dir);
  log.info("{}", in.source->Describe());
  log.info("model {} (profile {}, {} parameters)", o.model, in.estimator->profile().name, in.estimator->num_parameters());
  auto t = Clock::now();
  nlohmann::json adaptation = nullptr;
  if (config.adapt) {
    std::error_code ec;
    std::filesystem::create_directories(layout.AdaptDir(), ec);
    if (ec) return IoError(layout.AdaptDir() + ": cannot create folder (" + ec.message() + ")");
    const AdaptFiles files{layout.AdaptedModel(), layout.AdaptLog(), layout.AdaptLossCurve()};
    MOVEDEPTH_ASSIGN_OR_RETURN(adaptation, AdaptToInput(in, o.model, config, files, o.progress, log));
    times.Add("adapt", Seconds(t));
    t = Clock::now();
  }
  in.mono_depth = config.depth_output == DepthOutput::kMono;
  if (in.mono_depth) log.info("network.depth_output: mono (the monocular depth is written and mapped)");
  SparseDepthFrames tracks;
  // The calibration needs the feature tracks: without geometry it is skipped (summary says so).
  const bool calibrate = config.depth_calibration.enabled && config.geometry;
  MOVEDEPTH_ASSIGN_OR_RETURN(FrontEndResult fe,
                             RunFrontEnd(in, config, &layout, o.progress, log, calibrate ? &tracks : nullptr));
  times.Add("depth_and_odometry", Seconds(t));
  nlohmann::json calibration = nullptr;
  if (config.depth_calibration.enabled && !config.geometry) {
    log.info("depth_calibration: skipped, it needs geometry.enabled (the feature tracks)");
    calibration = {{"applied", false}, {"note", "skipped: geometry.enabled is false (no feature tracks)"}};
  }
  if (calibrate) {
    t = Clock::now();
    MOVEDEPTH_ASSIGN_OR_RETURN(calibration, CalibrateWrittenDepth(in, fe, tracks, config, layout, log));
    times.Add("depth_calibration", Seconds(t));
  }
  MOVEDEPTH_RETURN_IF_ERROR(WriteTrajectory(fe, layout));
  t = Clock::now();
  MOVEDEPTH_ASSIGN_OR_RETURN(MapOutcome map, FuseMap(in, fe, config, layout, log));
  times.Add("fusion_and_depth_video", Seconds(t), map.breakdown);
  t = Clock::now();
  MOVEDEPTH_RETURN_IF_ERROR(RenderFlythrough(map, fe, config, layout));
  times.Add("flythrough", Seconds(t));
  const nlohmann::json traj = TrajectoryError(in, fe, log);
  MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(layout.ConfigEffective(), ReconstructConfigToYaml(config)));

  const OdometryResult& od = fe.odometry;
  const int n = static_cast<int>(fe.source_indices.size());
  const double total_s = Seconds(t_start);
  SummaryInput input{o.input, o.calib, in.source->Describe(), in.source->kind(), config.input.camera, fe.source_indices,
                     OutputFps(fe)};
  nlohmann::json pg = nullptr;
  if (od.pose_graph) {
    pg = {{"initial_cost", od.pose_graph->initial_cost}, {"final_cost", od.pose_graph->final_cost},
          {"iterations", od.pose_graph->iterations}, {"seconds", od.pose_graph->seconds},
          {"edges", od.track.edges.size()}, {"skip_edges", od.track.skip_edges}};
  }
  const nlohmann::json summary = {
      {"input", SummaryInputToJson(input)},
      {"source_indices", input.source_indices},
      {"fps", input.fps},
      {"model", {{"path", o.model}, {"profile", in.estimator->profile().name}}},
      {"adaptation", adaptation},
      {"depth_output", in.mono_depth ? "mono" : "fused"},
      {"depth_calibration", calibration},
      {"frames", n},
      {"frames_skipped", fe.skipped},
      {"distance_m", PathLengthM(od.track.world_from_cam)},
      {"scale_source", od.scale_source},
      {"depth_scale", DepthScaleSummary(od)},
      {"static_frames", od.static_frames()},
      {"map_points", map.summary.points},
      {"map_outliers_removed", map.summary.outliers_removed},
      {"map_consistency_checked_pixels", map.consistency.checked},
      {"map_consistency_kept_pixels", map.consistency.kept},
      {"pose_graph", pg},
      {"geometry", config.geometry ? nlohmann::json{{"frames_from_geometry", fe.geometry_frames},
                                                    {"cost_volumes_with_geometric_pose", fe.geometric_cost_volumes},
                                                    {"steps_from_depth", fe.step_from_depth_frames},
                                                    {"steps_from_depth_median_factor", fe.step_from_depth_median_factor},
                                                    {"seconds", fe.geometry_seconds},
                                                    {"ms_per_frame", n > 0 ? 1000.0 * fe.geometry_seconds / n : 0.0}}
                                   : nlohmann::json(nullptr)},
      {"trajectory_error", traj},
      {"stages", times.json()},
      {"total_seconds", total_s},
      {"frames_per_second", total_s > 0 ? n / total_s : 0.0},
      {"threads", config.threads},
      {"cpu", CpuToJson(DescribeCpu())},
      {"units", "metres; depth PNGs uint16 metres*256; uncertainty PNGs uint16 U*65535 (U = weight of mono depth)"},
  };
  MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(layout.Summary(), summary.dump(2) + "\n"));
  const std::string table = times.Table(total_s, n, config.threads);
  log.info("{}", table);
  if (o.progress) std::fprintf(Console(), "%s\n", table.c_str());
  return Status::Ok();
}

}  // namespace
#endif

Status RunReconstruct(const ReconstructOptions& o) {
#ifndef MOVEDEPTH_HAVE_TORCH
  return Unimplemented("this build has no depth network (MOVEDEPTH_WITH_TORCH=OFF)");
#else
  const auto t_start = Clock::now();
  reconstruct::StageTimes times;
  // Settings, input and model first: a bad one leaves the output folder untouched.
  MOVEDEPTH_ASSIGN_OR_RETURN(ReconstructConfig config, reconstruct::EffectiveConfig(o));
  MOVEDEPTH_ASSIGN_OR_RETURN(reconstruct::Inputs in, reconstruct::OpenInputs(o, config));
  times.Add("open", Seconds(t_start));
  const ReconstructLayout layout(o.out_dir);
  MOVEDEPTH_RETURN_IF_ERROR(layout.Create(o.overwrite));
  RunLog run_log(layout);
  return run_log.Close(GuardExceptions("reconstruct", [&] {
    return RunStages(o, config, in, layout, run_log.log(), times, t_start);
  }));
#endif
}

}  // namespace movedepth
