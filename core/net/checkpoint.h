// Internal: the movedepth checkpoint format (a LibTorch archive).
//   format = "movedepth-checkpoint", version = kCheckpointVersion, kind = "inference"|"training",
//   profile = the ModelProfile as YAML, model/<name> = every parameter and buffer
//   (float32, or float16 parameters when saved with half; buffers always float32), plus whatever `extra` writes (training state).
#pragma once

#include <torch/torch.h>

#include <functional>

#include "movedepth/core/status.h"
#include "movedepth_model.h"

namespace movedepth::net {

constexpr int64_t kCheckpointVersion = 1;

using ArchiveWriter = std::function<void(torch::serialize::OutputArchive&)>;
using ArchiveReader = std::function<Status(torch::serialize::InputArchive&)>;

Status SaveCheckpoint(const std::string& path, MoveDepthModelImpl& model, bool half,
                      const std::string& kind = "inference", const ArchiveWriter& extra = {});

// Reads the profile, builds the model and loads the weights. A checkpoint whose profile name is
// not `expected_profile` (when non-empty) is an error naming both.
Result<MoveDepthModel> LoadCheckpoint(const std::string& path, const std::string& expected_profile = "",
                                      const ArchiveReader& extra = {});

}  // namespace movedepth::net
