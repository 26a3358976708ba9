// The network commands: import-official, export-model, train, eval (need LibTorch).
#include <algorithm>
#include <cstdio>

#include "movedepth/core/console.h"
#include "movedepth/apps/commands.h"

#ifdef MOVEDEPTH_HAVE_TORCH
#include "movedepth/net/depth_estimator.h"
#include "movedepth/net/evaluation.h"
#include "movedepth/core/file_util.h"
#include "movedepth/net/training.h"
#endif

namespace movedepth {

Status RunImportOfficial(const ImportOfficialOptions& o) {
#ifdef MOVEDEPTH_HAVE_TORCH
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<DepthEstimator> est, DepthEstimator::ImportOfficial(o.dir));
  MOVEDEPTH_RETURN_IF_ERROR(est->Save(o.out, o.half));
  std::fprintf(Console(), "import-official: %lld parameters from %s -> %s (profile official)\n",
               static_cast<long long>(est->num_parameters()), o.dir.c_str(), o.out.c_str());
  return Status::Ok();
#else
  return Unimplemented("this build has no LibTorch (MOVEDEPTH_WITH_TORCH=OFF)");
#endif
}

Status RunExportModel(const ExportModelOptions& o) {
#ifdef MOVEDEPTH_HAVE_TORCH
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<DepthEstimator> est, DepthEstimator::Load(o.in));
  MOVEDEPTH_RETURN_IF_ERROR(est->Save(o.out, o.half));
  std::fprintf(Console(), "export-model: %s (profile %s, %lld parameters) -> %s%s\n", o.in.c_str(), est->profile().name.c_str(),
               static_cast<long long>(est->num_parameters()), o.out.c_str(), o.half ? " (float16)" : "");
  return Status::Ok();
#else
  return Unimplemented("this build has no LibTorch (MOVEDEPTH_WITH_TORCH=OFF)");
#endif
}

Status RunTrain(const TrainOptions& o) {
#ifdef MOVEDEPTH_HAVE_TORCH
  MOVEDEPTH_ASSIGN_OR_RETURN(TrainConfig config, LoadTrainConfig(o.config_path));
  if (!o.out_dir.empty()) config.out_dir = o.out_dir;
  if (o.threads) {
    if (*o.threads < 1 || *o.threads > 1024) return InvalidArgument("--threads must be in [1, 1024], got " + std::to_string(*o.threads));
    config.threads = *o.threads;
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(DistributedOptions d, DistributedOptionsFromEnvironment());
  if (o.world_size) d.world_size = *o.world_size;
  if (o.rank) d.rank = *o.rank;
  if (!o.master.empty()) d.master = o.master;
  d.backend = o.backend;
  d.timeout_s = o.dist_timeout_s;
  MOVEDEPTH_ASSIGN_OR_RETURN(TrainSummary s, RunTraining(config, o.resume, o.max_steps, o.progress, d));
  if (s.world_size > 1) {
    const int n = std::max(1, s.steps_this_run);
    std::fprintf(Console(),
                 "train: rank %d of %d at step %d, mean loss %.4f, weights fingerprint %.17g (same on every rank); "
                 "%.3f s/step, gradient all-reduce %.1f ms/step%s%s\n",
                 s.rank, s.world_size, s.steps_done, s.last_loss, s.weights_fingerprint, s.step_seconds / n,
                 1000 * s.allreduce_seconds / n, s.checkpoint.empty() ? "" : ", checkpoint ", s.checkpoint.c_str());
  } else {
    std::fprintf(Console(), "train: at step %d of %d after %.0f s (%.3f s/step), loss %.4f, checkpoint %s\n",
                 s.steps_done, config.steps, s.seconds, s.step_seconds / std::max(1, s.steps_this_run), s.last_loss,
                 s.checkpoint.c_str());
  }
  return Status::Ok();
#else
  return Unimplemented("this build has no LibTorch (MOVEDEPTH_WITH_TORCH=OFF)");
#endif
}

Status RunEval(const EvalCommandOptions& o) {
#ifdef MOVEDEPTH_HAVE_TORCH
  if (o.stride < 1) return InvalidArgument("--stride must be >= 1, got " + std::to_string(o.stride));
  if (o.threads < 1 || o.threads > 1024) return InvalidArgument("--threads must be in [1, 1024], got " + std::to_string(o.threads));
  if (o.source_gap < 1 || o.source_gap > 1000) {
    return InvalidArgument("--source-gap must be in [1, 1000], got " + std::to_string(o.source_gap));
  }
  EvalOptions e;
  e.model = o.model;
  e.input = o.input;
  e.split = o.split;
  e.gt = o.gt;
  MOVEDEPTH_ASSIGN_OR_RETURN(e.convention, ParseGtDepthConvention(o.convention));
  e.crop = o.crop;
  e.median_scaling = o.median_scaling;
  e.stride = o.stride;
  e.source_gap = o.source_gap;
  e.known_speed = o.known_speed;
  e.truth_pose = o.truth_pose;
  e.cost_volume_poses = o.cost_volume_poses;
  e.wrong_source = o.wrong_source;
  e.two_sided = o.two_sided;
  e.flip_average = o.flip_average;
  e.min_baseline_m = o.min_baseline_m;
  e.threads = o.threads;
  e.progress = o.progress;
  e.command_line = o.command_line;
  MOVEDEPTH_ASSIGN_OR_RETURN(EvalReport r, EvaluateDepth(e));
  if (!o.out.empty()) MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(o.out, r.json));
  std::printf("%s", r.table.c_str());
  return Status::Ok();
#else
  return Unimplemented("this build has no LibTorch (MOVEDEPTH_WITH_TORCH=OFF)");
#endif
}

}  // namespace movedepth
