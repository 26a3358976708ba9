// `movedepth adapt`: fine-tune a model on one input's frames (the first half of reconstruct --adapt).
#include <cstdio>
#include <filesystem>

#include "movedepth/core/console.h"
#include "movedepth/apps/commands.h"
#include "movedepth/core/file_util.h"

#ifdef MOVEDEPTH_HAVE_TORCH
#include <spdlog/sinks/stdout_color_sinks.h>

#include "reconstruct_stages.h"
#endif

namespace movedepth {

Status RunAdapt(const AdaptCommandOptions& o) {
#ifndef MOVEDEPTH_HAVE_TORCH
  return Unimplemented("this build has no depth network (MOVEDEPTH_WITH_TORCH=OFF)");
#else
  if (o.out.empty()) return InvalidArgument("--out: no output checkpoint given");
  MOVEDEPTH_ASSIGN_OR_RETURN(ReconstructConfig config, LoadReconstructConfig(o.config_path, o.overrides));
  ReconstructOptions ro;
  ro.input = o.input;
  ro.calib = o.calib;
  ro.model = o.model;
  MOVEDEPTH_ASSIGN_OR_RETURN(reconstruct::Inputs in, reconstruct::OpenInputs(ro, config));
  const std::filesystem::path out(o.out);
  if (std::filesystem::exists(out) && !o.overwrite) return InvalidArgument(o.out + ": exists (use --overwrite to replace it)");
  if (std::filesystem::absolute(out) == std::filesystem::absolute(o.model)) {
    return InvalidArgument("--out " + o.out + " is the base model: the base model is never overwritten");
  }
  const std::filesystem::path parent = std::filesystem::absolute(out).parent_path();
  std::error_code ec;
  std::filesystem::create_directories(parent, ec);
  if (ec) return IoError(parent.string() + ": cannot create folder (" + ec.message() + ")");
  const std::string stem = (parent / out.stem()).string();
  const AdaptFiles files{o.out, stem + "_log.csv", stem + "_loss_curve.png"};
  AdaptOptions ao = config.adapt_options;
  ao.threads = config.threads;
  SpeedAtTime speed_at;
  if (in.speed_log) speed_at = [&](double t) { return in.speed_log->At(t); };
  SparseDepthFrames sparse;
  std::vector<std::optional<Pose3>> poses;
  if (ao.UsesPrePass()) {
    // The pre-pass's own log lines stay quiet here (warnings only); one line says what it found.
    std::shared_ptr<spdlog::logger> log = spdlog::get("adapt");
    if (!log) log = spdlog::stderr_color_mt("adapt");
    log->set_level(spdlog::level::warn);
    MOVEDEPTH_ASSIGN_OR_RETURN(sparse, reconstruct::TriangulateForAdaptation(in, config, o.progress, *log, &poses));
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(AdaptReport rep, AdaptModel(o.model, *in.source, in.first, in.end, speed_at, ao, files,
                                                         o.progress, sparse.empty() ? nullptr : &sparse,
                                                         poses.empty() ? nullptr : &poses));
  if (!rep.skipped_reason.empty()) return InvalidArgument(o.input + ": adaptation skipped: " + rep.skipped_reason);
  MOVEDEPTH_RETURN_IF_ERROR(
      WriteFileAtomically(stem + "_report.json", reconstruct::AdaptReportToJson(rep, files).dump(2) + "\n"));
  std::fprintf(Console(), "adapt: %d steps in %.1f s (%.2f s/step); held-out loss %.4f -> %.4f (kept step %d%s)%s\n",
               rep.steps, rep.seconds, rep.steps > 0 ? rep.train_seconds / rep.steps : 0.0, rep.before.loss,
               rep.after.loss, rep.best_step, rep.best_is_average ? ", the weights' moving average" : "",
               rep.rolled_back ? "; rolled back: the base weights were kept" : "");
  if (ao.UsesPrePass()) {
    std::fprintf(Console(), "adapt: %d triangulated points from the feature tracks in %d frames\n",
                 rep.sparse_depth_points, rep.sparse_depth_frames);
  }
  if (rep.before.track_error_fused && rep.after.track_error_fused) {
    std::fprintf(Console(), "adapt: held-out tracks (%d points): fused depth error %.4f -> %.4f\n",
                 rep.after.track_points, *rep.before.track_error_fused, *rep.after.track_error_fused);
  }
  for (const std::string& n : rep.notes) std::fprintf(Console(), "adapt: note: %s\n", n.c_str());
  std::fprintf(Console(), "adapt: wrote %s\n", o.out.c_str());
  return Status::Ok();
#endif
}

}  // namespace movedepth
