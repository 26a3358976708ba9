// Internal: the movedepth checkpoint format (a LibTorch archive).
//   format = "movedepth-checkpoint", version = kCheckpointVersion, kind = "inference"|"training",
//   profile = the ModelProfile as YAML, model/<name> = every parameter and buffer
//   (float32, or float16 parameters when saved with half; buffers always float32), plus whatever `extra` writes (training state).
#pragma once

#include <torch/torch.h>

#include <functional>
#include <string_view>

#include "movedepth/core/status.h"
#include "movedepth_model.h"

namespace movedepth::net {

constexpr int64_t kCheckpointVersion = 1;

using ArchiveWriter = std::function<void(torch::serialize::OutputArchive&)>;
using ArchiveReader = std::function<Status(torch::serialize::InputArchive&)>;

Status SaveCheckpoint(const std::string& path, MoveDepthModelImpl& model, bool half,
                      const std::string& kind = "inference", const ArchiveWriter& extra = {});

// Every entry of the archive read through and checked against its zip CRC (minizip): flipped
// bytes anywhere are an error naming the entry. `bytes` is the whole file, `name` names it in errors.
Status VerifyArchiveBytes(std::string_view bytes, const std::string& name);

// Reads the file once, verifies those bytes (VerifyArchiveBytes), reads the profile, builds the model and loads the
// weights; a missing, misshapen or non-finite weight is an error naming it. A checkpoint whose profile name is
// not `expected_profile` (when non-empty) is an error naming both.
Result<MoveDepthModel> LoadCheckpoint(const std::string& path, const std::string& expected_profile = "",
                                      const ArchiveReader& extra = {});
// LoadCheckpoint on a file's bytes already in memory (not copied; `path` names them in errors).
Result<MoveDepthModel> LoadCheckpointBytes(std::string_view bytes, const std::string& path,
                                           const std::string& expected_profile = "", const ArchiveReader& extra = {});

}  // namespace movedepth::net
