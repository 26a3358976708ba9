// The network commands: import-official, export-model, train, eval (need LibTorch).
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
  MOVEDEPTH_ASSIGN_OR_RETURN(TrainSummary s, RunTraining(config, o.resume, o.max_steps, o.progress));
  std::fprintf(Console(), "train: at step %d of %d after %.0f s, loss %.4f, checkpoint %s\n", s.steps_done,
               config.steps, s.seconds, s.last_loss, s.checkpoint.c_str());
  return Status::Ok();
#else
  return Unimplemented("this build has no LibTorch (MOVEDEPTH_WITH_TORCH=OFF)");
#endif
}

Status RunEval(const EvalCommandOptions& o) {
#ifdef MOVEDEPTH_HAVE_TORCH
  if (o.stride < 1) return InvalidArgument("--stride must be >= 1, got " + std::to_string(o.stride));
  if (o.threads < 1 || o.threads > 1024) return InvalidArgument("--threads must be in [1, 1024], got " + std::to_string(o.threads));
  EvalOptions e;
  e.model = o.model;
  e.input = o.input;
  e.split = o.split;
  e.gt = o.gt;
  MOVEDEPTH_ASSIGN_OR_RETURN(e.convention, ParseGtDepthConvention(o.convention));
  e.crop = o.crop;
  e.median_scaling = o.median_scaling;
  e.stride = o.stride;
  e.known_speed = o.known_speed;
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
