// `movedepth synth`: the synthetic driving world as a KITTI-raw-layout sequence.
#include <cstdio>

#include "movedepth/core/console.h"
#include "movedepth/apps/commands.h"
#include "movedepth/apps/output_dir.h"
#include "movedepth/core/progress.h"
#include "movedepth/viz/synthetic_world.h"

namespace movedepth {

Status RunSynth(const SynthOptions& o) {
  SynthConfig config;
  if (!o.config_path.empty()) {
    MOVEDEPTH_ASSIGN_OR_RETURN(config, LoadSynthConfig(o.config_path));
  }
  if (o.width) config.width = *o.width;
  if (o.height) config.height = *o.height;
  MOVEDEPTH_RETURN_IF_ERROR(ValidateSynthConfig(config, "--width/--height"));
  if (o.frames < 1) return InvalidArgument("--frames must be >= 1");
  MOVEDEPTH_RETURN_IF_ERROR(PrepareOutputDir(o.out_dir, o.overwrite));
  Progress progress("synth", o.frames);
  progress.set_enabled(o.progress);
  MOVEDEPTH_ASSIGN_OR_RETURN(
      SynthResult result,
      GenerateSyntheticSequence(config, o.seed, o.frames, o.out_dir,
                                [&](int done, int) { progress.Update(done); }));
  progress.Finish();
  if (o.progress) {
    std::fprintf(Console(), "synth: %d frames %dx%d, render %.2f s, write %.2f s -> %s\n",
                 static_cast<int>(result.frames.size()), result.intrinsics.width,
                 result.intrinsics.height, result.render_seconds, result.write_seconds,
                 result.drive_dir.c_str());
    std::fprintf(Console(), "synth: GT warp check (t-1 into t): static %.2f, moving objects %.2f grey levels\n",
                 result.warp_error_static, result.warp_error_moving);
  }
  return Status::Ok();
}

}  // namespace movedepth
