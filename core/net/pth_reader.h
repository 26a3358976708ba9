// Internal: reads a PyTorch `torch.save(module.state_dict())` file (zip format) into named
// tensors, without Python. LibTorch's own pickle_load rejects the OrderedDict `_metadata`
// attribute that every state_dict carries, so the small pickle subset that state dicts use is
// interpreted here; the zip container is read with LibTorch's PyTorchStreamReader.
#pragma once

#include <torch/torch.h>

#include <string>
#include <utility>
#include <vector>

#include "movedepth/core/status.h"

namespace movedepth::net {

using NamedTensors = std::vector<std::pair<std::string, torch::Tensor>>;

// Errors name the file and what could not be understood (not a zip, unknown pickle opcode,
// unsupported storage type).
Result<NamedTensors> ReadStateDictPth(const std::string& path);

}  // namespace movedepth::net
