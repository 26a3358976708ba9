// `movedepth reconstruct`: the main job. Stages present in this build: input (open, decode and
// validate every frame, streaming). The network, scale, pose graph, fusion and rendering stages
// join here as they land; the summary lists which stages ran.
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "movedepth/apps/commands.h"
#include "movedepth/apps/output_dir.h"
#include "movedepth/core/config.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/progress.h"

namespace movedepth {
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); }

Result<ReconstructConfig> EffectiveConfig(const ReconstructOptions& o) {
  ReconstructConfig c;
  if (!o.config_path.empty()) {
    MOVEDEPTH_ASSIGN_OR_RETURN(c, LoadReconstructConfig(o.config_path));
  }
  if (o.kind) c.input.kind = *o.kind;
  if (o.camera) c.input.camera = *o.camera;
  if (o.max_frames) c.input.max_frames = *o.max_frames;
  if (o.threads) c.threads = *o.threads;
  MOVEDEPTH_ASSIGN_OR_RETURN(SourceKind kind, ParseSourceKind(c.input.kind));
  (void)kind;
  if (c.input.camera < 0 || c.input.camera > 3) return InvalidArgument("--camera must be 0..3");
  if (c.input.max_frames < 0) return InvalidArgument("--max-frames must be >= 0");
  if (c.threads < 1) return InvalidArgument("--threads must be >= 1");
  return c;
}

}  // namespace

Status RunReconstruct(const ReconstructOptions& o) {
  const auto t_start = Clock::now();
  if (o.input.empty()) return InvalidArgument("--input: no input given");
  MOVEDEPTH_ASSIGN_OR_RETURN(ReconstructConfig config, EffectiveConfig(o));
  if (!o.model.empty()) {
    return Unimplemented(o.model +
                         ": this build has no depth network yet (model loading is not available)");
  }
  // ---- Stage: open (before the output folder is touched, so bad input leaves nothing behind)
  auto t = Clock::now();
  FrameSourceOptions so;
  so.path = o.input;
  so.kind = ParseSourceKind(config.input.kind).value();
  so.calib_path = o.calib;
  so.camera = config.input.camera;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<FrameSource> opened, OpenFrameSource(so));
  FrameSource& source = *opened;
  nlohmann::json stages = nlohmann::json::array();
  stages.push_back({{"stage", "open"}, {"seconds", Seconds(t)}});
  MOVEDEPTH_RETURN_IF_ERROR(PrepareOutputDir(o.out_dir, o.overwrite));

  // The log is written under a temporary name and renamed at the end, so an interrupted run
  // leaves no run.log that looks complete. Warnings also go to stderr; errors are returned (the
  // CLI prints them once) and only logged to the file.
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
  auto fail = [&](const Status& s) {
    file_log.error("{}", s.message());
    return s;
  };

  // ---- Stage: input (decode and validate every frame, streaming)
  t = Clock::now();
  const int first = config.input.first_frame;
  if (first >= source.NumFrames()) {
    return fail(InvalidArgument("input.first_frame = " + std::to_string(first) + " but " +
                                o.input + " has " + std::to_string(source.NumFrames()) +
                                " frames"));
  }
  int end = source.NumFrames();
  if (config.input.max_frames > 0) end = std::min(end, first + config.input.max_frames);
  Progress progress("input", end - first);
  progress.set_enabled(o.progress);
  int read = 0, skipped = 0;
  double t_first = 0, t_last = 0;
  nlohmann::json skipped_frames = nlohmann::json::array();
  for (int i = first; i < end; ++i) {
    Result<Frame> frame = source.Read(i);
    if (!frame.ok()) {
      if (frame.status().code() == StatusCode::kOutOfRange) break;  // a video shorter than stated
      if (config.input.on_bad_frame == BadFramePolicy::kStop) {
        return fail(frame.status().WithContext("input.on_bad_frame = stop"));
      }
      log.warn("skipping bad frame: {}", frame.status().message());
      skipped_frames.push_back({{"index", i}, {"error", frame.status().message()}});
      ++skipped;
      continue;
    }
    if (read == 0) t_first = frame->timestamp_s;
    t_last = frame->timestamp_s;
    ++read;
    progress.Update(i - first + 1);
  }
  progress.Finish();
  const double input_s = Seconds(t);
  stages.push_back({{"stage", "input"}, {"seconds", input_s}});
  if (read == 0) return fail(InvalidArgument(o.input + ": no frame could be read"));
  log.info("read {} frames ({} skipped) in {:.2f} s", read, skipped, input_s);

  // ---- Outputs
  MOVEDEPTH_RETURN_IF_ERROR(
      WriteFileAtomically(o.out_dir + "/config_effective.yaml", ReconstructConfigToYaml(config)));
  const double total_s = Seconds(t_start);
  nlohmann::json summary = {
      {"input", {{"path", o.input},
                 {"kind", SourceKindName(source.kind())},
                 {"description", source.Describe()},
                 {"frames_in_source", source.NumFrames()}}},
      {"frames", read},
      {"frames_skipped", skipped_frames},
      {"time_span_s", t_last - t_first},
      {"mean_frame_interval_s", read > 1 ? (t_last - t_first) / (read - 1) : 0.0},
      {"stages", stages},
      {"stages_run", {"open", "input"}},
      {"stages_not_in_this_build",
       {"depth_network", "metric_scale", "pose_graph", "fusion", "rendering"}},
      {"total_seconds", total_s},
      {"frames_per_second", total_s > 0 ? read / total_s : 0.0},
      {"threads", config.threads},
  };
  MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(o.out_dir + "/summary.json", summary.dump(2) + "\n"));

  std::string table = "stage timings:";
  for (const auto& s : stages) {
    char line[128];
    std::snprintf(line, sizeof(line), "\n  %-8s %8.3f s", s["stage"].get<std::string>().c_str(),
                  s["seconds"].get<double>());
    table += line;
  }
  log.info("{}", table);
  if (o.progress) std::fprintf(stderr, "%s\n", table.c_str());
  log.info("done: {} frames in {:.2f} s; not in this build yet: depth network, scale, pose graph, "
           "fusion, rendering", read, total_s);
  log.flush();
  file_sink->flush();
  std::error_code ec;
  std::filesystem::rename(log_tmp, o.out_dir + "/run.log", ec);
  if (ec) return IoError(o.out_dir + "/run.log: cannot rename log into place (" + ec.message() + ")");
  return Status::Ok();
}

}  // namespace movedepth
